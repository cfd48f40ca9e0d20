//! Velocity estimation from quantised, time-stamped positions.
//!
//! Positions arrive once per control period as exact multiples of the count
//! size (θ: 6.136 mrad, x: 59.2 µm on the seed rig) with `now_us` from
//! micros(). Quantisation is the dominant noise: uniform, σ = q/√12 per sample
//! (1.77 mrad for θ), white-ish when the signal moves more than a count or so
//! between samples. Time differences use `wrapping_sub`, so the 71.6 min wrap
//! of micros() is invisible as long as one gap is below it.
//!
//! The figures quoted below are for θ, q = 6.136 mrad, T = 2 ms; the numbers
//! from the synthetic test (1 Hz, 0.2 rad sinusoid) are in
//! `tests/core_estimator.rs`.

/// Which velocity estimator the controller runs for both encoders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityEstimatorKind {
    /// A backward difference over the last `samples` samples (2..=10; the
    /// seed firmware's spans 10).
    BackwardDifference { samples: u8 },
    /// A steady-state α-β-γ tracking filter (see `estimator.rs`).
    Tracking(TrackingGains),
}

/// The controller's estimate of the state (θ, θ̇, x, ẋ).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateEstimate {
    pub theta_rad: f32,
    pub theta_dot_rad_s: f32,
    pub x_m: f32,
    pub x_dot_m_s: f32,
}

/// Number of samples the seed's backward difference spans (9 intervals),
/// and the most any backward difference here spans (its ring's size).
pub const BACKWARD_DIFFERENCE_SAMPLES: usize = 10;

/// Microseconds → seconds. Division by the exactly representable 1e6 (not a
/// multiplication by the inexact 1e-6) keeps the one rounding IEEE-defined.
#[inline]
fn us_to_s(dt_us: u32) -> f32 {
    dt_us as f32 / 1_000_000.0
}

/// 1/span in 1/s for a span in µs: 1e6 / span, one IEEE rounding.
#[inline]
fn per_s(span_us: u32) -> f32 {
    1_000_000.0 / span_us as f32
}

/// The reciprocal of the backward difference's span, remembered for the
/// last span it was asked for.
///
/// Both of the controller's estimators sample at the same instants, so they
/// span the same interval: one of these, shared, gives both their 1/span for
/// one division per step — and for none while the span repeats (it does to
/// the microsecond on the firmware's timer-driven loop). The value is a pure
/// function of the span, so remembering it changes no result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpanReciprocal {
    span_us: u32,
    per_s: f32,
}

impl SpanReciprocal {
    /// Nothing computed yet (the entry for span 0 is 1e6/0 = +∞, exact).
    pub const fn new() -> Self {
        Self { span_us: 0, per_s: f32::INFINITY }
    }

    /// 1e6 / `span_us`, in 1/s.
    #[inline]
    pub fn per_s(&mut self, span_us: u32) -> f32 {
        if span_us != self.span_us {
            self.span_us = span_us;
            self.per_s = per_s(span_us);
        }
        self.per_s
    }
}

impl Default for SpanReciprocal {
    fn default() -> Self {
        Self::new()
    }
}

/// The tracking filter's interval in seconds, its reciprocal and the
/// reciprocal's square, remembered for the last interval (shared by both
/// estimators like [`SpanReciprocal`]; a pure function of the interval).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntervalScales {
    dt_us: u32,
    dt_s: f32,
    per_s: f32,
    per_s2: f32,
}

impl IntervalScales {
    pub const fn new() -> Self {
        Self { dt_us: 0, dt_s: 0.0, per_s: f32::INFINITY, per_s2: f32::INFINITY }
    }

    /// (dt in s, 1/dt in 1/s, 1/dt² in 1/s²) for `dt_us`.
    #[inline]
    pub fn get(&mut self, dt_us: u32) -> (f32, f32, f32) {
        if dt_us != self.dt_us {
            self.dt_us = dt_us;
            self.dt_s = us_to_s(dt_us);
            self.per_s = per_s(dt_us);
            self.per_s2 = self.per_s * self.per_s;
        }
        (self.dt_s, self.per_s, self.per_s2)
    }
}

impl Default for IntervalScales {
    fn default() -> Self {
        Self::new()
    }
}

/// The time scales the estimators of one controller share (see
/// [`SpanReciprocal`] and [`IntervalScales`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SharedTiming {
    pub span: SpanReciprocal,
    pub interval: IntervalScales,
}

impl SharedTiming {
    pub const fn new() -> Self {
        Self { span: SpanReciprocal::new(), interval: IntervalScales::new() }
    }
}

/// The seed firmware's estimator: (newest − oldest) / (t_newest − t_oldest)
/// over the last 10 samples.
///
/// Lag: a boxcar of 9 intervals delays the estimate by half its span, 9 ms
/// at 2 ms (0.057 rad of phase at 1 Hz). Noise: the output is quantised in
/// steps of q/18 ms = 0.34 rad/s for θ; with white quantisation noise its
/// standard deviation is √2·σ/18 ms ≈ 79·σ ≈ 0.14 rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackwardDifference {
    positions: [f32; BACKWARD_DIFFERENCE_SAMPLES],
    times_us: [u32; BACKWARD_DIFFERENCE_SAMPLES],
    /// Index of the newest sample; always < BACKWARD_DIFFERENCE_SAMPLES.
    newest: usize,
    /// Intervals between the newest and the oldest sample used, 1..=9.
    span: usize,
    velocity: f32,
}

impl BackwardDifference {
    /// The seed's: over 10 samples.
    pub const fn new() -> Self {
        Self::with_samples(BACKWARD_DIFFERENCE_SAMPLES as u8)
    }

    /// Over the last `samples` samples, held within 2..=10 (a rig with a
    /// slower loop needs a shorter window for the same lag).
    pub const fn with_samples(samples: u8) -> Self {
        Self {
            positions: [0.0; BACKWARD_DIFFERENCE_SAMPLES],
            times_us: [0; BACKWARD_DIFFERENCE_SAMPLES],
            newest: 0,
            span: backward_difference_span(samples),
            velocity: 0.0,
        }
    }

    /// Fills the whole buffer with one sample (velocity 0), as the seed does
    /// after a zero shift so the jump is not seen as motion.
    pub fn refill(&mut self, position: f32, now_us: u32) {
        self.positions = [position; BACKWARD_DIFFERENCE_SAMPLES];
        self.times_us = [now_us; BACKWARD_DIFFERENCE_SAMPLES];
        self.newest = 0;
        self.velocity = 0.0;
    }

    /// Moves every stored sample by `delta`: the zero moved by a whole
    /// number of turns, which is not motion, and the velocity is kept.
    pub fn shift(&mut self, delta: f32) {
        for p in self.positions.iter_mut() {
            *p += delta;
        }
    }

    /// Adds a sample (overwriting the oldest) and returns the new estimate.
    pub fn update(&mut self, position: f32, now_us: u32) -> f32 {
        self.update_shared(position, now_us, &mut SpanReciprocal::new())
    }

    /// [`BackwardDifference::update`] taking 1/span from `span`, which the
    /// caller shares between estimators sampled at the same instants. The
    /// estimate is (newest − oldest) · (1e6 / span_µs).
    pub fn update_shared(&mut self, position: f32, now_us: u32, span: &mut SpanReciprocal) -> f32 {
        // A conditional wrap instead of `% N` (a 16-bit division on AVR);
        // both branches give an index the compiler sees is < N, so there is
        // no panic path.
        let slot = next_slot(self.newest);
        self.positions[slot] = position;
        self.times_us[slot] = now_us;
        self.newest = slot;
        let oldest = slot_back(slot, self.span);
        let dt_us = now_us.wrapping_sub(self.times_us[oldest]);
        // Right after a refill the span can be 0: keep the last estimate
        // rather than divide by zero.
        if dt_us != 0 {
            let v = (position - self.positions[oldest]) * span.per_s(dt_us);
            if v.is_finite() {
                self.velocity = v;
            }
        }
        self.velocity
    }

    pub fn velocity(&self) -> f32 {
        self.velocity
    }
}

/// The intervals a backward difference over `samples` samples spans, with
/// `samples` held within 2..=10: 1..=9. The integer law's count window
/// (`counts_law`) spans the same.
pub const fn backward_difference_span(samples: u8) -> usize {
    if samples < 2 {
        1
    } else if samples as usize > BACKWARD_DIFFERENCE_SAMPLES {
        BACKWARD_DIFFERENCE_SAMPLES - 1
    } else {
        samples as usize - 1
    }
}

/// The ring index after `slot`, wrapping at [`BACKWARD_DIFFERENCE_SAMPLES`].
#[inline]
pub(crate) fn next_slot(slot: usize) -> usize {
    if slot + 1 < BACKWARD_DIFFERENCE_SAMPLES { slot + 1 } else { 0 }
}

/// The ring index `span` (< the ring's size) samples before `slot`; for the
/// full span (9) it is the slot after `slot`, the oldest.
#[inline]
pub(crate) fn slot_back(slot: usize, span: usize) -> usize {
    if slot >= span { slot - span } else { slot + BACKWARD_DIFFERENCE_SAMPLES - span }
}

impl Default for BackwardDifference {
    fn default() -> Self {
        Self::new()
    }
}

/// Gains of the α-β-γ tracking filter. The update per sample, with r the
/// innovation z − x̂⁻ and dt the measured interval, is
/// x̂ += α·r, v̂ += β/dt·r, â += 2γ/dt²·r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingGains {
    pub alpha: f32,
    pub beta: f32,
    pub gamma: f32,
}

/// The seed's bandwidth for the tracking filter: triple pole at 60 rad/s.
pub const TRACKING_SEED_BANDWIDTH_RAD_S: f32 = 60.0;

impl TrackingGains {
    /// Places all three closed-loop poles of the filter at z = `pole`.
    ///
    /// The filter's characteristic polynomial is
    /// z³ + (α+β+γ−3)z² + (3−2α−β+γ)z + (α−1); matching (z − p)³ gives
    /// α = 1 − p³, β = 1.5(1−p)²(1+p), γ = 0.5(1−p)³. A triple real pole gives
    /// a critically damped, overshoot-free response to steps in the signal.
    pub const fn triple_pole(pole: f32) -> Self {
        let q = 1.0 - pole;
        Self {
            alpha: 1.0 - pole * pole * pole,
            beta: 1.5 * q * q * (1.0 + pole),
            gamma: 0.5 * q * q * q,
        }
    }

    /// Triple pole at s = −ω (z = e^(−ω·T)).
    pub fn from_bandwidth(bandwidth_rad_s: f32, period_s: f32) -> Self {
        Self::triple_pole(libm::expf(-bandwidth_rad_s * period_s))
    }

    /// 60 rad/s at 2 ms: z = e^(−0.12) = 0.88692044 (written out so this can
    /// be a `const`; equal to `from_bandwidth(60.0, 0.002)` up to rounding).
    pub const SEED_2MS: Self = Self::triple_pole(0.886_920_4);
}

/// A steady-state α-β-γ tracking filter (the fixed-gain Kalman filter of a
/// constant-acceleration model), using the measured interval each step.
///
/// Its velocity follows the true velocity through
/// (3ω²s + ω³)/(s + ω)³, which has no first-order lag: the error on a
/// sinusoid of frequency f is ≈ 3(2πf/ω)² of its amplitude (3.3 % at 1 Hz
/// with ω = 60 rad/s) instead of the boxcar's 2πf·9 ms (5.7 %). Its white
/// noise gain is √(1.75·ω³·T)·σ ≈ 27·σ ≈ 0.05 rad/s at ω = 60 rad/s, against
/// the boxcar's 79·σ. It reacts to a step in the measured position with a
/// velocity transient that settles in ≈ 5/ω (≈ 80 ms), so the controller
/// refills it at every zero shift.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingFilter {
    gains: TrackingGains,
    /// 2γ, the acceleration gain's numerator (doubling is exact).
    two_gamma: f32,
    position: f32,
    velocity: f32,
    acceleration: f32,
    last_us: u32,
}

impl TrackingFilter {
    pub const fn new(gains: TrackingGains) -> Self {
        Self { gains, two_gamma: 2.0 * gains.gamma, position: 0.0, velocity: 0.0, acceleration: 0.0, last_us: 0 }
    }

    /// Restarts at rest at `position`.
    pub fn refill(&mut self, position: f32, now_us: u32) {
        self.position = position;
        self.velocity = 0.0;
        self.acceleration = 0.0;
        self.last_us = now_us;
    }

    /// Moves the filter's position by `delta` (a zero moved by whole turns),
    /// keeping its velocity and acceleration.
    pub fn shift(&mut self, delta: f32) {
        self.position += delta;
    }

    /// Predicts to `now_us`, corrects with the measured `position` and returns
    /// the velocity estimate.
    pub fn update(&mut self, position: f32, now_us: u32) -> f32 {
        self.update_shared(position, now_us, &mut IntervalScales::new())
    }

    /// [`TrackingFilter::update`] taking dt, 1/dt and 1/dt² from `interval`,
    /// which the caller shares between filters sampled at the same instants:
    /// the corrections are β·r·(1/dt) and 2γ·r·(1/dt²).
    pub fn update_shared(&mut self, position: f32, now_us: u32, interval: &mut IntervalScales) -> f32 {
        let dt_us = now_us.wrapping_sub(self.last_us);
        if dt_us == 0 {
            return self.velocity;
        }
        let (dt_s, per_s, per_s2) = interval.get(dt_us);
        let predicted_position =
            self.position + self.velocity * dt_s + 0.5 * self.acceleration * dt_s * dt_s;
        let predicted_velocity = self.velocity + self.acceleration * dt_s;
        let innovation = position - predicted_position;
        let new_position = predicted_position + self.gains.alpha * innovation;
        let new_velocity = predicted_velocity + self.gains.beta * innovation * per_s;
        let new_acceleration = self.acceleration + self.two_gamma * innovation * per_s2;
        if new_position.is_finite() && new_velocity.is_finite() && new_acceleration.is_finite() {
            self.position = new_position;
            self.velocity = new_velocity;
            self.acceleration = new_acceleration;
            self.last_us = now_us;
        } else {
            // A non-finite input or a pathological gap: start again at rest
            // rather than let NaN reach the control law.
            let restart = if position.is_finite() { position } else { 0.0 };
            self.refill(restart, now_us);
        }
        self.velocity
    }

    pub fn velocity(&self) -> f32 {
        self.velocity
    }

    /// The filter's smoothed position (the controller uses the raw one).
    pub fn position(&self) -> f32 {
        self.position
    }
}

/// Either estimator behind one interface, chosen by the configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityEstimator {
    BackwardDifference(BackwardDifference),
    Tracking(TrackingFilter),
}

impl VelocityEstimator {
    pub const fn new(kind: VelocityEstimatorKind) -> Self {
        match kind {
            VelocityEstimatorKind::BackwardDifference { samples } => {
                Self::BackwardDifference(BackwardDifference::with_samples(samples))
            }
            VelocityEstimatorKind::Tracking(gains) => Self::Tracking(TrackingFilter::new(gains)),
        }
    }

    pub fn refill(&mut self, position: f32, now_us: u32) {
        match self {
            Self::BackwardDifference(e) => e.refill(position, now_us),
            Self::Tracking(e) => e.refill(position, now_us),
        }
    }

    pub fn update(&mut self, position: f32, now_us: u32) -> f32 {
        self.update_shared(position, now_us, &mut SharedTiming::new())
    }

    /// Moves the estimator's history by `delta` without a velocity transient.
    pub fn shift(&mut self, delta: f32) {
        match self {
            Self::BackwardDifference(e) => e.shift(delta),
            Self::Tracking(e) => e.shift(delta),
        }
    }

    /// [`VelocityEstimator::update`] with time scales shared between the
    /// estimators of one controller (both sample at the same instants).
    #[inline]
    pub fn update_shared(&mut self, position: f32, now_us: u32, timing: &mut SharedTiming) -> f32 {
        match self {
            Self::BackwardDifference(e) => e.update_shared(position, now_us, &mut timing.span),
            Self::Tracking(e) => e.update_shared(position, now_us, &mut timing.interval),
        }
    }

    pub fn velocity(&self) -> f32 {
        match self {
            Self::BackwardDifference(e) => e.velocity(),
            Self::Tracking(e) => e.velocity(),
        }
    }
}
