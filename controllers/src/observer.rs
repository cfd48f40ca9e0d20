//! A steady-state Kalman filter on the rig's discretised linear model about
//! the upright: the state estimate from both encoders and the force the
//! controller actually commanded.
//!
//! The model is the one the LQR was designed on, sampled at the control
//! period T with the loop's latency τ: the force decided at sample k acts
//! from t_k + τ, so over one period the force of the step before still acts
//! for τ. With s = (θ, θ̇, x, ẋ) and the measurement y = (θ, x):
//!
//! ```text
//! prior:      s⁻ₖ₊₁ = Φ·ŝₖ + Γ_old·Fₖ₋₁ + Γ_new·Fₖ
//! correction: ŝₖ   = s⁻ₖ + M·(yₖ − C·s⁻ₖ)
//! ```
//!
//! Φ = e^{AT}, Γ_new = ∫₀^{T−τ} e^{As}B ds, Γ_old = e^{A(T−τ)}∫₀^τ e^{As}B ds,
//! and M the steady-state gain of the filter's Riccati equation
//! (`design::observer`, from the encoder quantisation and the rig's force
//! disturbance). Nothing in the model depends on where the cart is, so Φ's
//! x column is exactly (0, 0, 1, 0) and is not stored.
//!
//! Optionally a fifth state d, a force on the cart the model does not have
//! (friction, an actuator gain error), drifts as a random walk and enters
//! like the motor's force, s⁻ += Γ(T)·d with Γ(T) = Γ_old + Γ_new; the
//! law then cancels it (F −= d̂).
//! Without it, the Coulomb friction that holds a nearly still cart biases
//! x̂ and θ̂ and the cart parks off centre (measured: docs/quiet-balance.md);
//! with it, d̂ is the force the friction is holding, and the law overcomes
//! it. Its row of M is zero when the design has no such state.
//!
//! Only the correction lies between the sample and the duty; the prior for
//! the next sample is computed after the duty is out
//! ([`crate::Controller::finish_step`]), so it costs the loop no latency.
//! The filter runs only while balancing: far from upright its linear model
//! is wrong, so outside Running the controller's per-axis estimator stands in
//! and the first balancing step starts the filter from it.

use crate::estimator::StateEstimate;
use crate::fbits;

/// The filter's matrices, computed on the host (`design::observer`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverGains {
    /// Φ's rows, columns (θ, θ̇, ẋ); the x column is (0, 0, 1, 0).
    pub phi: [[f32; 3]; 4],
    /// Γ of the force decided this sample (acts for T − τ), per newton.
    pub gamma_new: [f32; 4],
    /// Γ of the force decided at the sample before (acts for τ), per newton.
    pub gamma_old: [f32; 4],
    /// M's rows (θ, θ̇, x, ẋ, d): the correction per unit innovation in
    /// (θ, x).
    pub correction: [[f32; 2]; 5],
    /// The force a duty count gives through the actuator model (the inverse
    /// of force → duty): F = duty·this + ẋ·`force_per_m_s`, N.
    pub force_per_duty_n: f32,
    /// See `force_per_duty_n`, N per m/s.
    pub force_per_m_s: f32,
}

impl ObserverGains {
    /// The force the model says `duty` gives at cart speed `x_dot_m_s`: what
    /// the filter is told was applied (the cap and the truncation
    /// included, unlike the law's request).
    #[inline]
    pub fn applied_force_n(&self, duty: i16, x_dot_m_s: f32) -> f32 {
        duty as f32 * self.force_per_duty_n + x_dot_m_s * self.force_per_m_s
    }
}

/// The filter's state between steps. The gains stay in the configuration
/// (the controller passes them in): on the ATmega328P every byte of a
/// second copy would come out of the stack's headroom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observer {
    /// After a correction, that sample's estimate; after [`Observer::predict`],
    /// the prior for the next sample (`has_prior`). States θ, θ̇, x, ẋ and
    /// the disturbance d.
    state: [f32; 5],
    /// `state` holds a prior: false while not balancing, and until the
    /// first balancing sample has been predicted from.
    has_prior: bool,
    /// The force decided at the last sample (the `F_old` of the next prior).
    last_force_n: f32,
}

impl Observer {
    pub const fn new() -> Self {
        Self { state: [0.0; 5], has_prior: false, last_force_n: 0.0 }
    }

    /// The balancing estimate for this sample: the prior corrected by the
    /// measured θ and x, or `fallback` when there is no prior (the first
    /// balancing step). Sums run left to right with separate multiplies.
    pub fn correct(&mut self, gains: &ObserverGains, theta_rad: f32, x_m: f32, fallback: StateEstimate) -> StateEstimate {
        // In place, row by row: each state's correction needs only its own
        // prior and the two innovations, and no second array of five sits
        // on the ATmega328P's stack.
        let mut finite = self.has_prior;
        if self.has_prior {
            let innovation_theta = theta_rad - self.state[0];
            let innovation_x = x_m - self.state[2];
            let m = &gains.correction;
            for i in 0..5 {
                let v = self.state[i] + m[i][0] * innovation_theta + m[i][1] * innovation_x;
                finite &= fbits::is_finite(v);
                self.state[i] = v;
            }
        }
        // Without a prior (or after non-finite input, which must not reach
        // the law) the filter starts from the fallback, with no disturbance:
        // what held the cart before balancing says nothing about now.
        if !finite {
            self.state = [fallback.theta_rad, fallback.theta_dot_rad_s, fallback.x_m, fallback.x_dot_m_s, 0.0];
        }
        self.has_prior = false;
        let s = &self.state;
        StateEstimate { theta_rad: s[0], theta_dot_rad_s: s[1], x_m: s[2], x_dot_m_s: s[3] }
    }

    /// The estimated disturbance force on the cart after this sample's
    /// correction, N (0 when the design has no disturbance state).
    pub fn disturbance_n(&self) -> f32 {
        self.state[4]
    }

    /// The prior for the next sample, after this sample's correction, with
    /// `force_n` the force this sample decided.
    pub fn predict(&mut self, gains: &ObserverGains, force_n: f32) {
        let g = gains;
        let s = self.state;
        let mut finite = true;
        for i in 0..4 {
            let phi = &g.phi[i];
            let v = phi[0] * s[0] + phi[1] * s[1] + phi[2] * s[3]
                + g.gamma_old[i] * self.last_force_n
                + g.gamma_new[i] * force_n
                // d acts over the whole period: Γ(T) = Γ_old + Γ_new.
                + (g.gamma_old[i] + g.gamma_new[i]) * s[4];
            finite &= fbits::is_finite(v);
            self.state[i] = v;
        }
        // x's column of Φ is (0, 0, 1, 0); d is a random walk (kept).
        self.state[2] += s[2];
        // A non-finite prior is no prior: the next sample starts afresh.
        self.has_prior = finite && fbits::is_finite(self.state[2]);
        self.last_force_n = if fbits::is_finite(force_n) { force_n } else { 0.0 };
    }

    /// Not balancing this sample: no prior, and `force_n` (what the
    /// sample decided) is remembered for the first balancing prior.
    pub fn idle(&mut self, force_n: f32) {
        self.has_prior = false;
        self.last_force_n = if fbits::is_finite(force_n) { force_n } else { 0.0 };
    }

    /// Moves the filter's θ by `delta_rad` (a zero moved by whole turns).
    pub fn shift_theta(&mut self, delta_rad: f32) {
        self.state[0] += delta_rad;
    }

    /// Forgets the prior (a zero moved: the next sample starts afresh).
    pub fn restart(&mut self) {
        self.has_prior = false;
    }

    /// The prior for the coming sample, if there is one (for tests).
    pub fn prior(&self) -> Option<[f32; 5]> {
        self.has_prior.then_some(self.state)
    }
}

impl Default for Observer {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double integrator in θ alone, x pinned: Φ, Γ by hand.
    fn integrator() -> ObserverGains {
        let t = 0.01f32;
        ObserverGains {
            phi: [[1.0, t, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            gamma_new: [0.5 * t * t, t, 0.0, 0.0],
            gamma_old: [0.0; 4],
            correction: [[0.5, 0.0], [10.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
            force_per_duty_n: 0.1,
            force_per_m_s: -1.0,
        }
    }

    #[test]
    fn without_a_prior_the_fallback_is_the_estimate() {
        let mut o = Observer::new();
        let fb = StateEstimate { theta_rad: 0.1, theta_dot_rad_s: 2.0, x_m: 0.3, x_dot_m_s: -1.0 };
        assert_eq!(o.correct(&integrator(), 0.5, 0.5, fb), fb);
    }

    #[test]
    fn the_filter_converges_to_a_constant_velocity_and_keeps_x_from_its_column() {
        let g = integrator();
        let mut o = Observer::new();
        let fb = StateEstimate { theta_rad: 0.0, theta_dot_rad_s: 0.0, x_m: 0.2, x_dot_m_s: 0.0 };
        o.correct(&g, 0.0, 0.2, fb);
        let mut last = fb;
        for k in 1..400 {
            o.predict(&g, 0.0);
            let theta = 0.5 * k as f32 * 0.01;
            last = o.correct(&g, theta, 0.2, fb);
        }
        assert!((last.theta_dot_rad_s - 0.5).abs() < 1e-3, "{last:?}");
        assert!((last.x_m - 0.2).abs() < 1e-6, "{last:?}");
    }

    #[test]
    fn a_force_moves_the_prior_by_gamma() {
        let g = integrator();
        let mut o = Observer::new();
        o.correct(&g, 0.0, 0.0, StateEstimate::default());
        o.predict(&g, 2.0);
        let prior = o.prior().unwrap();
        assert_eq!(prior[1], 2.0 * 0.01);
        assert_eq!(prior[0], 2.0 * 0.5 * 0.01 * 0.01);
    }

    #[test]
    fn non_finite_input_never_reaches_the_estimate() {
        let g = integrator();
        let mut o = Observer::new();
        let fb = StateEstimate { theta_rad: 0.0, theta_dot_rad_s: 0.0, x_m: 0.0, x_dot_m_s: 0.0 };
        o.correct(&g, 0.0, 0.0, fb);
        o.predict(&g, f32::NAN);
        assert_eq!(o.correct(&g, 0.1, 0.0, fb), fb);
        o.idle(f32::INFINITY);
        o.correct(&g, 0.0, 0.0, fb);
        o.predict(&g, 0.0);
        let e = o.correct(&g, f32::NAN, 0.0, fb);
        assert_eq!(e, fb);
    }
}
