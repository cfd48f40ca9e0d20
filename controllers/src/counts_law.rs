//! The balancing law in integer arithmetic: LQR state feedback, the force
//! limit and force → duty computed from encoder counts with i32 products.
//!
//! Why: on the ATmega328P one f32 multiply or add costs ≈ 100–130 cycles
//! and the float law (positions, backward differences, K·state, force →
//! duty) is ≈ 2 450 of the ≈ 3 740 cycles of a RUNNING step (measured with
//! avrsim's profiler, docs/firmware.md), while an i32 multiply is ≈ 28.
//! The builder's law stays f32 operation for operation (its golden tests
//! reproduce what the builder saw); this is the second form for designs
//! that ask for it. Integral action and the dead-band feed-forward fold
//! onto the same scale (`counts_additions.rs`).
//!
//! The model. With p the pendulum's signed counts from upright, c the
//! cart's from its zero, Δp and Δc their changes over the backward
//! difference's window of n periods T, rθ and rx the radians and metres per
//! count, the float law is
//!
//! F = −(kθ·p·rθ + kθ̇·Δp·rθ/(nT) + kx·(x₀ + c·rx − x_ref) + kẋ·Δc·rx/(nT)),
//! duty = trunc(clamp(clamp(F, ±F_lim)·d_F − (Δc·rx/(nT))·d_v, ±cap)),
//!
//! and every constant factor folds into one integer gain in units of
//! 2⁻¹⁶ duty counts ([`CountsLaw::fold`]). The cart's term is re-centred on
//! the count nearest the set-point ([`CartBias`]) so the large offset after
//! homing does not cancel against a large product. The window is whole
//! periods: the firmware stamps each sample with its tick's instant, so its
//! span is n·T exactly, and the law needs no time stamp at all. Right
//! after a refill the window holds k < n intervals; the differences are
//! then scaled by n/k in 2⁻¹² counts (the n − 1 steps after a catch), in
//! i32: an i64 product there cost 3 824 cycles per step in simavr, against
//! ≈ 1 000 for the whole integer law in steady state (docs/firmware.md).
//!
//! Overflow: the fold proves from the kill rules (|θ| ≤ kill angle, |x| ≤
//! the track's kill limit while balancing) that no i32 sum can overflow,
//! and refuses the design when it cannot. The step clamps its inputs to the
//! same bounds, so no input, however wrong, can overflow: outside them the
//! supervisor has already killed the run.

use crate::config::{ControllerConfig, VelocityEstimatorKind};
use crate::counts_additions::{CountsDeadBand, CountsIntegral, SUM_FRACTION_BITS};
use crate::counts_catch::{CatchPhase, CountsCatch, blend, blend_gains};
pub use crate::counts_gains::{CountsFoldError, CountsGains, MAX_BLEND_SPAN};
use crate::counts_gains::{BLEND_ROUNDING, gain};
pub use crate::fixed::DUTY_FRACTION_BITS;
use crate::fixed::{ONE, abs_f64, round_i64, tri};
use crate::encoder::{m_per_count, rad_per_count};
use crate::estimator::{BACKWARD_DIFFERENCE_SAMPLES, backward_difference_span, next_slot, slot_back};

/// The law's gains folded into per-count integers (units 2⁻¹⁶ duty), and
/// the input bounds its overflow proof covers. Integers only: on the AVR
/// the configuration lives in RAM, and the law's constants with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsLaw {
    /// K on the counts.
    pub gains: CountsGains,
    /// The back-EMF term of force → duty, per cart count over the full
    /// window: (rx/(nT))·d_v; subtracted after the force limit.
    pub back_emf_per_x_window_count: i32,
    /// The force limit as fixed-point duty: F_lim·d_F.
    pub force_limit: i32,
    /// The duty cap (counts).
    pub duty_cap: i16,
    /// n: the window's intervals (samples − 1).
    pub window_intervals: u8,
    /// Bounds of p, Δp, c − centre and Δc the proof covers; the step
    /// clamps its inputs to them.
    pub theta_counts_max: i32,
    pub theta_window_counts_max: i32,
    pub x_counts_max: i32,
    pub x_window_counts_max: i32,
    /// The integral action and the dead-band feed-forward, when the
    /// configuration has them (`counts_additions.rs`).
    pub integral: Option<CountsIntegral>,
    pub dead_band: Option<CountsDeadBand>,
    /// The catch's gains and timing, when the configuration has a
    /// `[balance.catch]` (`counts_catch.rs`).
    pub catch: Option<CountsCatch>,
    /// The cart bias before homing (cart zero at x = 0) and after (at
    /// +half-travel): the supervisor's only two cart zeros.
    pub cart_biases: [CartBias; 2],
}

const fn max3(a: f64, b: f64, c: f64) -> f64 {
    let ab = if a > b { a } else { b };
    if ab > c { ab } else { c }
}

/// The largest |g·d| of a velocity term for |d| ≤ `bound`, steady or
/// after a refill (mul_q12's rounding adds under |g| + 16).
const fn refill_term(g: i32, bound: i32) -> f64 {
    let g = abs_f64(g as f64);
    g * bound as f64 + g + 16.0
}

/// ⌈v⌉ for v ≥ 0, as i32 (saturating; the proof then refuses).
const fn ceil_i32(v: f64) -> i32 {
    let t = v as i64;
    let c = if (t as f64) < v { t + 1 } else { t };
    if c > i32::MAX as i64 { i32::MAX } else { c as i32 }
}


impl CountsLaw {
    /// Folds `config`'s gains, scales and limits (f64 products of its f32
    /// values, each rounded once), and proves the sums fit an i32.
    pub const fn fold(config: &ControllerConfig) -> Result<Self, CountsFoldError> {
        if config.balance.observer.is_some() {
            return Err(CountsFoldError::Observer);
        }
        let samples = match config.velocity_estimator {
            VelocityEstimatorKind::BackwardDifference { samples } => samples,
            VelocityEstimatorKind::Tracking(_) => return Err(CountsFoldError::NotBackwardDifference),
        };
        let n = backward_difference_span(samples) as u8;
        let r_theta = rad_per_count(&config.pendulum_encoder) as f64;
        let r_x = m_per_count(&config.cart_encoder, config.pulley_radius_m) as f64;
        let period_s = config.control_period_s as f64;
        let mass = config.cart_mass_kg as f64;
        let c_gain = config.actuator_c_m_s2_per_v as f64;
        let supply = config.supply_v as f64;
        let all_positive = r_theta > 0.0 && r_x > 0.0 && period_s > 0.0 && mass > 0.0 && c_gain > 0.0 && supply > 0.0;
        // `x < ∞` is false for NaN as well.
        let all_finite = r_theta < f64::INFINITY && r_x < f64::INFINITY && period_s < f64::INFINITY && mass < f64::INFINITY && c_gain < f64::INFINITY && supply < f64::INFINITY;
        if !all_positive || !all_finite || config.pwm_max <= 0 {
            return Err(CountsFoldError::BadScales);
        }
        let duty_per_volt = config.pwm_max as f64 / supply;
        let duty_per_n = duty_per_volt / c_gain / mass;
        let duty_per_m_s = duty_per_volt / c_gain * config.actuator_d_per_s as f64;
        let window_s = n as f64 * period_s;
        let gains = tri!(CountsGains::fold(config.gains.k, r_theta, r_x, window_s, duty_per_n));
        // With a catch the step runs the catch's K, the law's, or a blend:
        // the proof covers the larger magnitude of each pair.
        let (catch, bound) = match &config.balance.catch {
            Some(c) => {
                let catch_gains = tri!(CountsGains::fold(c.k, r_theta, r_x, window_s, duty_per_n));
                let span = gains.widest_span(&catch_gains);
                if span > MAX_BLEND_SPAN {
                    return Err(CountsFoldError::CatchTooFar { span });
                }
                let biases = [cart_bias_at(catch_gains.per_x_count, config, 0.0).bias, cart_bias_at(catch_gains.per_x_count, config, config.half_travel_m).bias];
                (Some(CountsCatch::new(c, catch_gains, biases, period_s)), gains.bound_with(&catch_gains))
            }
            None => (None, gains),
        };
        let k_x_max = match &config.balance.catch {
            Some(c) => {
                let (a, b) = (abs_f64(config.gains.k[2] as f64), abs_f64(c.k[2] as f64));
                if a > b { a } else { b }
            }
            None => abs_f64(config.gains.k[2] as f64),
        };
        let back_emf_per_x_window_count = tri!(gain(r_x / window_s * duty_per_m_s * ONE));
        let limit_n = config.force_limit_n as f64;
        if !(limit_n >= 0.0) {
            return Err(CountsFoldError::BadScales);
        }
        let force_limit = tri!(gain(limit_n * duty_per_n * ONE));
        let duty_cap = crate::actuator::effective_duty_cap(config);
        let integral = match &config.balance.integral {
            Some(a) => match CountsIntegral::fold(a.k_i as f64, a.z_limit_m_s as f64, a.period_s as f64, r_x, duty_per_n) {
                Ok(i) => Some(i),
                Err(e) => return Err(CountsFoldError::Addition(e)),
            },
            None => None,
        };
        let dead_band = match &config.balance.dead_band {
            Some(ff) => match CountsDeadBand::fold(ff.offset_n as f64, ff.per_band_n as f64, duty_per_n) {
                Ok(d) => Some(d),
                Err(e) => return Err(CountsFoldError::Addition(e)),
            },
            None => None,
        };

        // While balancing, |θ| ≤ the kill angle and |x| ≤ the track's kill
        // limit at every sample in the window (a zero change refills it).
        let theta_counts_max = ceil_i32(config.kill_angle_rad as f64 / r_theta) + 1;
        let track_m = config.track_kill_m() as f64;
        let x_ref = config.gains.x_ref_m as f64;
        let x_counts_max = ceil_i32((track_m + abs_f64(x_ref)) / r_x) + 1;
        let x_window_counts_max = ceil_i32(2.0 * track_m / r_x) + 1;
        let theta_window_counts_max = 2 * theta_counts_max;
        let bias_max = k_x_max * r_x * duty_per_n * ONE + 1.0 + if catch.is_some() { BLEND_ROUNDING as f64 } else { 0.0 };
        // After a refill a velocity term is g·s·2⁻¹² with |s| ≤ bound·2¹²
        // (mul_q12): within |g|·bound + |g| + 16.
        let stage_one = abs_f64(bound.per_theta_count as f64) * theta_counts_max as f64
            + refill_term(bound.per_theta_window_count, theta_window_counts_max)
            + abs_f64(bound.per_x_count as f64) * x_counts_max as f64
            + refill_term(bound.per_x_window_count, x_window_counts_max)
            + bias_max
            + match &integral {
                Some(i) => i.force_max(),
                None => 0.0,
            }
            + match &dead_band {
                Some(d) => d.offset as f64,
                None => 0.0,
            };
        let stage_two = force_limit as f64 + refill_term(back_emf_per_x_window_count, x_window_counts_max);
        // The refill's scaled differences (up to 9·2¹² times a bound), and
        // the fraction's products in mul_q12 (|g|/16 · 2¹²).
        let widest = if theta_window_counts_max > x_window_counts_max { theta_window_counts_max } else { x_window_counts_max };
        let scaled_difference = 36864.0 * widest as f64;
        let largest_gain = max3(abs_f64(bound.per_theta_window_count as f64), abs_f64(bound.per_x_window_count as f64), abs_f64(back_emf_per_x_window_count as f64));
        let fraction_product = largest_gain / 16.0 * 4096.0;
        let refill_products = if scaled_difference > fraction_product { scaled_difference } else { fraction_product };
        // The integral's sum plus one sample's error (quarters of a count).
        let sum_step = match &integral {
            Some(i) => i.sum_max as f64 + (x_counts_max as f64 + 1.0) * (1u32 << SUM_FRACTION_BITS) as f64,
            None => 0.0,
        };
        let worst = max3(stage_one, stage_two, if refill_products > sum_step { refill_products } else { sum_step });
        if !(worst < i32::MAX as f64) {
            return Err(CountsFoldError::Overflow { worst, with_catch: catch.is_some() });
        }
        Ok(Self {
            gains,
            back_emf_per_x_window_count,
            force_limit,
            duty_cap,
            window_intervals: n,
            theta_counts_max,
            theta_window_counts_max,
            x_counts_max,
            x_window_counts_max,
            integral,
            dead_band,
            catch,
            cart_biases: [cart_bias_at(gains.per_x_count, config, 0.0), cart_bias_at(gains.per_x_count, config, config.half_travel_m)],
        })
    }

    /// The cart's constant term for a cart zero whose position is
    /// `offset_m` (0 before homing, +half-travel after), for the
    /// configuration this law was folded from (the fold keeps both:
    /// [`CountsLaw::cart_biases`]).
    pub const fn cart_bias(&self, config: &ControllerConfig, offset_m: f32) -> CartBias {
        cart_bias_at(self.gains.per_x_count, config, offset_m)
    }
    /// The signed duty for one step. `theta_counts` and `x_counts` are the
    /// signed counts from the pendulum's upright zero and the cart's zero;
    /// `d_theta`, `d_x` their changes over `intervals` periods of the window
    /// ([`CountsWindow::update`]; 0 right after a refill).
    /// `integral_force` is the integral's force for its sum
    /// ([`CountsIntegral::force`], 2⁻¹⁶ duty; 0 without one).
    pub fn duty(&self, bias: &CartBias, theta_counts: i32, d_theta: i32, x_counts: i32, d_x: i32, intervals: u8, integral_force: i32) -> i16 {
        self.duty_and_force(bias, theta_counts, d_theta, x_counts, d_x, intervals, integral_force).0
    }

    /// This sample's error for the integral's sum, quarters of a count
    /// from the set-point (the cart's counts held to the proof's bounds).
    #[inline]
    pub fn integral_error(&self, bias: &CartBias, x_counts: i32) -> i32 {
        let c = clamp(x_counts.wrapping_sub(bias.centre_counts), self.x_counts_max);
        (c << SUM_FRACTION_BITS) + bias.residual_quarters
    }

    /// [`CountsLaw::duty`], and the limited force it came from (2⁻¹⁶ duty).
    #[allow(clippy::too_many_arguments)]
    pub fn duty_and_force(&self, bias: &CartBias, theta_counts: i32, d_theta: i32, x_counts: i32, d_x: i32, intervals: u8, integral_force: i32) -> (i16, i32) {
        self.duty_and_force_with(&self.gains, true, bias, theta_counts, d_theta, x_counts, d_x, intervals, integral_force)
    }

    /// [`CountsLaw::duty_and_force`] with `gains` for the law's own (a
    /// catch's, or a blend the proof covers: `counts_catch.rs`), and the
    /// integral's force and the feed-forward only with `additions`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn duty_and_force_with(&self, gains: &CountsGains, additions: bool, bias: &CartBias, theta_counts: i32, d_theta: i32, x_counts: i32, d_x: i32, intervals: u8, integral_force: i32) -> (i16, i32) {
        let p = clamp(theta_counts, self.theta_counts_max);
        let dp = clamp(d_theta, self.theta_window_counts_max);
        let c = clamp(x_counts.wrapping_sub(bias.centre_counts), self.x_counts_max);
        let dc = clamp(d_x, self.x_window_counts_max);
        let position = gains.per_theta_count * p + gains.per_x_count * c + bias.bias;
        let n = self.window_intervals;
        let (velocity, back_emf) = if intervals >= n || intervals == 0 {
            (gains.per_theta_window_count * dp + gains.per_x_window_count * dc, self.back_emf_per_x_window_count * dc)
        } else {
            // k < n intervals since a refill: the differences span k·T, so
            // they count n/k times over, in 2⁻¹² counts, held to the
            // bounds the proof covers (a difference beyond them is a
            // velocity the full window could not show).
            let ratio = window_ratio_q12(n, intervals);
            let dp = clamp(dp * ratio, self.theta_window_counts_max << 12);
            let dc = clamp(dc * ratio, self.x_window_counts_max << 12);
            (
                mul_q12(gains.per_theta_window_count, dp) + mul_q12(gains.per_x_window_count, dc),
                mul_q12(self.back_emf_per_x_window_count, dc),
            )
        };
        // The additions as the float law adds them: the integral to the
        // request, the feed-forward on the request, then the limit.
        // (Without an integral `integral_force` is 0; adding it anyway
        // measured 64 cycles more per step of quiet-lqi-integer.elf in
        // simavr: code layout.)
        let request = match &self.integral {
            Some(_) => position + velocity + integral_force,
            None => position + velocity,
        };
        let request = match &self.dead_band {
            Some(d) if additions => request + d.force(request),
            _ => request,
        };
        let force = clamp(request, self.force_limit);
        let cap = (self.duty_cap as i32) << DUTY_FRACTION_BITS;
        let d = clamp(force - back_emf, cap);
        // Truncate toward zero, as the float law's cast does.
        ((if d < 0 { -((-d) >> DUTY_FRACTION_BITS) } else { d >> DUTY_FRACTION_BITS }) as i16, force)
    }
}

#[inline]
fn clamp(v: i32, max: i32) -> i32 {
    if v > max { max } else if v < -max { -max } else { v }
}

/// n/k in 2⁻¹², rounded down (under 2⁻¹² from it): one 16-bit division
/// (n·2¹² ≤ 36 864), run only in the k < n steps after a refill. (A table
/// of 2²⁰/k did it without a division but cost 28 B of RAM in every
/// build: the AVR keeps constants in RAM.)
#[inline]
fn window_ratio_q12(n: u8, k: u8) -> i32 {
    if k <= 1 { (n as i32) << 12 } else { (((n as u16) << 12) / k as u16) as i32 }
}

/// g·s·2⁻¹² in i32: s split into whole counts and a 12-bit fraction, the
/// fraction's product taken with g's low 4 bits dropped (an error under 16
/// units of 2⁻¹⁶ duty). The proof bounds |g| for it.
#[inline]
fn mul_q12(g: i32, s: i32) -> i32 {
    g * (s >> 12) + (((g >> 4) * (s & 0xfff)) >> 8)
}

/// The cart's zero re-centred on the set-point: c − centre_counts is the
/// cart's counts from the count nearest x_ref, and `bias` (2⁻¹⁶ duty) is
/// −kx·d_F times the rest of the distance, under a count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CartBias {
    pub centre_counts: i32,
    pub bias: i32,
    /// The same rest of the distance in quarters of a count: the
    /// integral's error is 4·(c − centre_counts) + this.
    pub residual_quarters: i32,
}

/// The cart bias for the cart gain `per_x_count` and a cart zero at
/// `offset_m`: the count nearest the set-point, and the part of a count
/// from it. f32 as the configuration is; a `const fn`, so the fold works
/// it out when it is built (at compile time on the firmware). Worked out
/// in the step at each zero change it cost ≈ 5 700 cycles on the AVR
/// (libm's roundf and an f32 division; the first balancing step took
/// 9 810 cycles of the 8 000 the loop allows, measured in simavr).
pub const fn cart_bias_at(per_x_count: i32, config: &ControllerConfig, offset_m: f32) -> CartBias {
    let m_per_count = m_per_count(&config.cart_encoder, config.pulley_radius_m);
    let from_zero = (config.gains.x_ref_m - offset_m) / m_per_count;
    let centre_counts = round_f32(from_zero);
    let residual_counts = centre_counts as f32 - from_zero;
    CartBias {
        centre_counts,
        bias: round_f32(per_x_count as f32 * residual_counts),
        residual_quarters: round_f32(residual_counts * (1u32 << SUM_FRACTION_BITS) as f32),
    }
}

/// Round half away from zero (as libm's roundf), saturating, for f32
/// values in a `const fn` (f32 → f64 is exact).
const fn round_f32(v: f32) -> i32 {
    let r = round_i64(v as f64);
    if r > i32::MAX as i64 { i32::MAX } else if r < i32::MIN as i64 { i32::MIN } else { r as i32 }
}

/// The backward difference's window in counts: the change of a counter
/// over the last n periods (fewer right after a refill). The same ring as
/// the float estimator's, of counts instead of positions and times.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsWindow {
    ring: [i32; BACKWARD_DIFFERENCE_SAMPLES],
    newest: usize,
    intervals: u8,
    since_refill: u8,
}

impl CountsWindow {
    /// A window of `intervals` periods, held within 1..=9 as the float
    /// estimator holds its span.
    pub const fn new(intervals: u8) -> Self {
        let intervals = backward_difference_span(intervals.saturating_add(1)) as u8;
        Self { ring: [0; BACKWARD_DIFFERENCE_SAMPLES], newest: 0, intervals, since_refill: 0 }
    }

    /// Starts again at `counts`: a zero moved, or the first sample.
    pub fn refill(&mut self, counts: i32) {
        self.ring = [counts; BACKWARD_DIFFERENCE_SAMPLES];
        self.since_refill = 0;
    }

    /// Moves every stored sample by `delta` counts (a zero moved by whole
    /// turns, which is not motion).
    pub fn shift(&mut self, delta: i32) {
        for c in self.ring.iter_mut() {
            *c = c.wrapping_add(delta);
        }
    }

    /// Adds a sample; returns its change over the window and the window's
    /// intervals (k < n for the first n − 1 samples after a refill).
    pub fn update(&mut self, counts: i32) -> (i32, u8) {
        let slot = next_slot(self.newest);
        self.ring[slot] = counts;
        self.newest = slot;
        let oldest = slot_back(slot, self.intervals as usize);
        if self.since_refill < self.intervals {
            self.since_refill += 1;
        }
        (counts.wrapping_sub(self.ring[oldest]), self.since_refill)
    }
}

/// The integer law's whole state in the controller: the folded law, the
/// two count windows, the cart's bias and the latest differences, and the
/// catch's state. It takes the place of the float estimators (the
/// controller holds one or the other); with the catch it is the larger of
/// the two, so every build pays its excess (82 B of static RAM on the AVR,
/// docs/firmware.md "The catch on the integer law").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CountsEstimator {
    law: CountsLaw,
    theta: CountsWindow,
    x: CountsWindow,
    bias: CartBias,
    /// The latest sample's counts, their changes over the window and its
    /// intervals (0: just refilled).
    theta_counts: i32,
    x_counts: i32,
    d_theta: i32,
    d_x: i32,
    intervals: u8,
    /// The integral's sum (quarters of a count × periods; 0 without
    /// one, and outside Running), and its force (2⁻¹⁶ duty), worked out
    /// after the duty is out so that the step only adds it.
    integral_sum: i32,
    integral_force: i32,
    /// Whether the last balancing step's duty sat at the cap (±1, 0), for
    /// the integral's or the catch's advance still to come
    /// ([`CountsEstimator::finish`]).
    pending_at_cap: Option<i8>,
    /// Newtons per 2⁻¹⁶ duty of the law's force: 1/(d_F·2¹⁶).
    newton_per_unit: f32,
    /// The K the step multiplies: the law's, or while a catch holds and
    /// blends, the catch's and the blend (with `bias.bias` to match).
    active: CountsGains,
    catch_phase: CatchPhase,
    /// The two ends of the cart bias's blend: the law's K's and the
    /// catch's (equal without a catch).
    own_bias: i32,
    catch_bias: i32,
}

impl CountsEstimator {
    /// For `law` folded from `config`.
    pub const fn new(law: CountsLaw, config: &ControllerConfig) -> Self {
        let duty_per_n = crate::actuator::ActuatorScales::new(config).duty_per_n;
        Self {
            law,
            newton_per_unit: 1.0 / (duty_per_n * ONE as f32),
            theta: CountsWindow::new(law.window_intervals),
            x: CountsWindow::new(law.window_intervals),
            bias: CartBias { centre_counts: 0, bias: 0, residual_quarters: 0 },
            theta_counts: 0,
            x_counts: 0,
            d_theta: 0,
            d_x: 0,
            intervals: 0,
            integral_sum: 0,
            integral_force: 0,
            pending_at_cap: None,
            active: match &law.catch {
                Some(c) => c.gains,
                None => law.gains,
            },
            catch_phase: CatchPhase::start(law.catch.as_ref()),
            own_bias: 0,
            catch_bias: 0,
        }
    }

    pub fn law(&self) -> &CountsLaw {
        &self.law
    }

    /// Starts again at these signed counts (the first sample, or a zero
    /// moved), with the cart re-centred for the cart zero before homing or
    /// after it (`homed`).
    pub fn refill(&mut self, theta_counts: i32, x_counts: i32, homed: bool) {
        self.theta.refill(theta_counts);
        self.x.refill(x_counts);
        let zero = usize::from(homed);
        self.bias = self.law.cart_biases[zero];
        (self.theta_counts, self.x_counts) = (theta_counts, x_counts);
        (self.d_theta, self.d_x, self.intervals) = (0, 0, 0);
        // A restart is the catch's clock's zero (the catch's zero shift).
        self.own_bias = self.bias.bias;
        self.catch_phase = CatchPhase::start(self.law.catch.as_ref());
        match &self.law.catch {
            Some(c) => {
                self.catch_bias = c.biases[zero];
                self.active = c.gains;
                self.bias.bias = self.catch_bias;
            }
            None => {
                self.catch_bias = self.own_bias;
                self.active = self.law.gains;
            }
        }
    }

    /// The pendulum's zero moved by whole turns: `delta` signed counts
    /// that are not motion.
    pub fn shift_theta(&mut self, delta: i32) {
        self.theta.shift(delta);
    }

    /// Adds one sample's signed counts from the zeros.
    pub fn update(&mut self, theta_counts: i32, x_counts: i32) {
        let (d_theta, intervals) = self.theta.update(theta_counts);
        let (d_x, _) = self.x.update(x_counts);
        (self.theta_counts, self.x_counts) = (theta_counts, x_counts);
        (self.d_theta, self.d_x, self.intervals) = (d_theta, d_x, intervals);
    }

    /// The balancing duty for the latest sample, and the limited force it
    /// came from in newtons (for the twin: nothing on the AVR reads it).
    /// The integral's sum takes this sample's error in
    /// [`CountsEstimator::finish`], as the float law's does after its duty.
    pub fn balance(&mut self) -> (i16, f32) {
        let law = &self.law;
        let handed_over = self.catch_phase.handed_over();
        let (duty, force) = law.duty_and_force_with(&self.active, handed_over, &self.bias, self.theta_counts, self.d_theta, self.x_counts, self.d_x, self.intervals, self.integral_force);
        // What `finish` has to do after this duty: the integral's advance,
        // or the catch's (the integral waits for the hand-over).
        if law.integral.is_some() || !handed_over {
            let cap = law.duty_cap;
            self.pending_at_cap = Some(if duty >= cap { 1 } else if duty <= -cap { -1 } else { 0 });
        }
        (duty, force as f32 * self.newton_per_unit)
    }

    /// The work of the last balancing step that can wait until its duty is
    /// out: the integral's sum takes that sample's error, and its force for
    /// the next step is worked out (the firmware runs this after the PWM
    /// write, so it adds no latency; the next step runs it first if nobody
    /// did). Measured in simavr: with the integral's product in the step,
    /// the step's mean was 79 cycles more (2 505 against 2 426).
    #[inline]
    pub fn finish(&mut self) {
        // The step runs this first as well: only the check inline.
        if let Some(at_cap) = self.pending_at_cap.take() {
            self.finish_balancing_step(at_cap);
        }
    }

    /// [`CountsEstimator::finish`]'s work, out of line: measured in
    /// simavr, inlined into the step it cost ≈ 80 cycles per step (the
    /// catch's blend is most of its code).
    #[inline(never)]
    fn finish_balancing_step(&mut self, at_cap: i8) {
        let law = &self.law;
        match (&law.catch, self.catch_phase.handed_over()) {
            (Some(c), false) => {
                let (phase, share) = self.catch_phase.advance(c);
                self.catch_phase = phase;
                (self.active, self.bias.bias) = match share {
                    Some(s) => (blend_gains(&law.gains, &c.gains, s), blend(self.own_bias, self.catch_bias, s)),
                    None => (law.gains, self.own_bias),
                };
            }
            _ => {
                if let Some(i) = law.integral.as_ref() {
                    self.integral_sum = i.advance(self.integral_sum, law.integral_error(&self.bias, self.x_counts), at_cap);
                    self.integral_force = i.force(self.integral_sum);
                }
            }
        }
    }

    /// Not balancing: the integral starts again from 0.
    pub fn reset_integral(&mut self) {
        self.integral_sum = 0;
        self.integral_force = 0;
        self.pending_at_cap = None;
    }

    /// The integral's sum as the float law's z, m·s.
    pub fn integral_m_s(&self, x_m_per_count: f32, period_s: f32) -> f32 {
        self.integral_sum as f32 * x_m_per_count * period_s / (1u32 << SUM_FRACTION_BITS) as f32
    }

    /// θ̇ and ẋ as the float backward difference over the same window
    /// would give them (within rounding), from the per-count scales and the
    /// period: what the twin plots and the swing-up uses.
    pub fn velocities(&self, theta_rad_per_count: f32, x_m_per_count: f32, period_s: f32) -> (f32, f32) {
        if self.intervals == 0 {
            return (0.0, 0.0);
        }
        let span_s = self.intervals as f32 * period_s;
        (self.d_theta as f32 * theta_rad_per_count / span_s, self.d_x as f32 * x_m_per_count / span_s)
    }
}
