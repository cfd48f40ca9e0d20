//! An incremental encoder on a shaft: a count per edge of its decoding,
//! counted from a power-on offset, with optional noise.

use crate::rng::Rng;

/// How an angle becomes a count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantisation {
    /// The real decoder: edges fixed to the disc at multiples of 2π/cpr,
    /// counted from the power-on angle: floor(φ·n) − floor(φ₀·n), n = cpr/2π.
    /// The decoded angle lags the true one by 0..1 count depending on the
    /// direction of the last edge crossed.
    Edges,
    /// The best a count can do: round((φ − φ₀)·n), the nearest count to the
    /// true displacement since power-on (|error| ≤ half a count, unbiased).
    /// Still counts (the controller only takes counts), so still quantised.
    Nearest,
}

/// Encoder imperfections, all off by default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EncoderNoise {
    /// σ of a Gaussian error added to the shaft angle before quantisation,
    /// rad (edge-position error of the disc and the electronics). Drawn anew
    /// at every reading.
    pub angle_jitter_rad: f64,
    /// Probability that one count (one edge) is missed by the interrupt; a
    /// missed count is lost for good, as on the real counter.
    pub missed_count_probability: f64,
}

impl EncoderNoise {
    pub const NONE: EncoderNoise = EncoderNoise { angle_jitter_rad: 0.0, missed_count_probability: 0.0 };

    pub fn is_none(&self) -> bool {
        self.angle_jitter_rad == 0.0 && self.missed_count_probability <= 0.0
    }
}

/// An incremental encoder on a shaft.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    counts_per_rev: u32,
    /// +1 when the counter increases with the shaft angle, −1 otherwise.
    sign: i64,
    quantisation: Quantisation,
    power_on_angle_rad: f64,
    /// The quantised index at power-on (Edges) or 0 (Nearest).
    origin_index: i64,
    /// The index at the previous reading (for missed counts).
    last_index: i64,
    /// Net counts missed, in the shaft's direction.
    missed_net: i64,
    noise: EncoderNoise,
    rng: Option<Rng>,
}

impl Encoder {
    /// An ideal-electronics encoder (edges at exact multiples, nothing missed)
    /// switched on with the shaft at `power_on_angle_rad`; its counter starts at 0 there.
    pub fn new(power_on_angle_rad: f64, counts_per_rev: u32, counts_increase_with_angle: bool) -> Encoder {
        Self::with_quantisation(power_on_angle_rad, counts_per_rev, counts_increase_with_angle, Quantisation::Edges)
    }

    pub fn with_quantisation(power_on_angle_rad: f64, counts_per_rev: u32, counts_increase_with_angle: bool, quantisation: Quantisation) -> Encoder {
        let counts_per_rev = counts_per_rev.max(1);
        let mut e = Encoder {
            counts_per_rev,
            sign: if counts_increase_with_angle { 1 } else { -1 },
            quantisation,
            power_on_angle_rad,
            origin_index: 0,
            last_index: 0,
            missed_net: 0,
            noise: EncoderNoise::NONE,
            rng: None,
        };
        e.origin_index = match quantisation {
            Quantisation::Edges => e.edge_index(power_on_angle_rad),
            Quantisation::Nearest => 0,
        };
        e.last_index = e.index(power_on_angle_rad);
        e
    }

    /// Adds noise drawn from `rng` (give each encoder its own stream).
    pub fn with_noise(mut self, noise: EncoderNoise, rng: Rng) -> Encoder {
        self.noise = noise;
        self.rng = if noise.is_none() { None } else { Some(rng) };
        self
    }

    pub fn counts_per_rev(&self) -> u32 {
        self.counts_per_rev
    }

    /// Shaft angle per count, rad (6.136 mrad on the seed).
    pub fn rad_per_count(&self) -> f64 {
        core::f64::consts::TAU / self.counts_per_rev as f64
    }

    pub fn power_on_angle_rad(&self) -> f64 {
        self.power_on_angle_rad
    }

    pub fn quantisation(&self) -> Quantisation {
        self.quantisation
    }

    /// One draw of the angle jitter, rad (`None` without jitter). Each
    /// reading draws once; a processor-in-the-loop board draws once per
    /// control period and puts it on the pins.
    pub fn draw_jitter_rad(&mut self) -> Option<f64> {
        match (&mut self.rng, self.noise.angle_jitter_rad) {
            (Some(rng), sigma) if sigma > 0.0 => Some(sigma * rng.gaussian()),
            _ => None,
        }
    }

    pub fn has_jitter(&self) -> bool {
        self.rng.is_some() && self.noise.angle_jitter_rad > 0.0
    }

    /// Whether the counter increases with the shaft angle.
    pub fn counts_increase_with_angle(&self) -> bool {
        self.sign > 0
    }

    /// Number of edges at or below `angle` counted from angle 0: floor(φ·cpr/2π).
    pub fn edge_index(&self, angle_rad: f64) -> i64 {
        (angle_rad * self.counts_per_rev as f64 / core::f64::consts::TAU).floor() as i64
    }

    fn index(&self, angle_rad: f64) -> i64 {
        match self.quantisation {
            Quantisation::Edges => self.edge_index(angle_rad),
            Quantisation::Nearest => {
                ((angle_rad - self.power_on_angle_rad) * self.counts_per_rev as f64 / core::f64::consts::TAU).round() as i64
            }
        }
    }

    /// The counter for the shaft at `angle_rad`. Wraps like the firmware's
    /// 32-bit counter. Stateful only through the noise (missed counts).
    pub fn counts(&mut self, angle_rad: f64) -> i32 {
        let angle = match self.draw_jitter_rad() {
            Some(j) => angle_rad + j,
            None => angle_rad,
        };
        let index = self.index(angle);
        let p = self.noise.missed_count_probability;
        if p > 0.0
            && let Some(rng) = &mut self.rng
        {
            let delta = index - self.last_index;
            let step = delta.signum();
            for _ in 0..delta.unsigned_abs() {
                if rng.bernoulli(p) {
                    self.missed_net += step;
                }
            }
        }
        self.last_index = index;
        let net = index - self.origin_index - self.missed_net;
        (self.sign * net) as i32
    }
}

