//! The reference plant: the analytic equations of motion (`model::dynamics`)
//! integrated with classical RK4 at a fixed internal step, with the end stops
//! as hard, perfectly inelastic limits.

use model::dynamics::{self, PlantParams, State};
use model::Rig;

use super::{Plant, PlantInput};

/// State components smaller than this in magnitude are flushed to 0 after
/// every step: a settled closed loop otherwise decays into subnormal floats,
/// and arithmetic on those is ~20× slower. Nothing physical is that small.
pub const FLUSH_BELOW: f64 = 1e-150;

/// The analytic cart-pole, stepped with RK4.
#[derive(Debug, Clone)]
pub struct AnalyticPlant {
    params: PlantParams,
    travel_half_m: f64,
    max_substep_s: f64,
    flush_below: f64,
    state: State,
}

impl AnalyticPlant {
    /// `params` as given (add any reflected rotor mass to `cart_mass_kg`
    /// beforehand); the cart stops hard at ±`travel_half_m`; each `step(dt)`
    /// is split into ⌈dt / max_substep_s⌉ equal RK4 steps.
    pub fn new(params: PlantParams, travel_half_m: f64, max_substep_s: f64) -> AnalyticPlant {
        assert!(max_substep_s > 0.0 && max_substep_s.is_finite(), "the RK4 step must be positive, got {max_substep_s}");
        assert!(travel_half_m > 0.0, "the travel must be positive, got {travel_half_m}");
        AnalyticPlant { params, travel_half_m, max_substep_s, flush_below: FLUSH_BELOW, state: State::default() }
    }

    /// From the rig: its plant parameters (frictionless unless `friction`),
    /// `extra_cart_mass_kg` added to the cart, its travel as the end stops.
    pub fn from_rig(rig: &Rig, friction: bool, extra_cart_mass_kg: f64, max_substep_s: f64) -> AnalyticPlant {
        let mut p = rig.plant();
        if !friction {
            p = p.frictionless();
        }
        p.cart_mass_kg += extra_cart_mass_kg;
        AnalyticPlant::new(p, rig.mechanics.travel_half_m, max_substep_s)
    }

    /// Flush state components below `eps` to 0 after each step (default
    /// [`FLUSH_BELOW`]; 0 disables, to measure the subnormal slowdown).
    pub fn with_flush_below(mut self, eps: f64) -> AnalyticPlant {
        self.flush_below = eps;
        self
    }

    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn travel_half_m(&self) -> f64 {
        self.travel_half_m
    }

    pub fn max_substep_s(&self) -> f64 {
        self.max_substep_s
    }

    /// Mechanical energy of the current state, J (see `model::dynamics::energy_j`).
    pub fn energy_j(&self) -> f64 {
        dynamics::energy_j(&self.params, &self.state)
    }

    /// Whether the cart rests against an end stop and the net force holds it
    /// there.
    fn held_at_stop(&self, s: &State, force_n: f64, torque_n_m: f64) -> bool {
        if s.x_m.abs() < self.travel_half_m || s.x_dot_m_s * s.x_m.signum() > 0.0 {
            return false;
        }
        let (_, x_dd) = dynamics::accelerations_with_torque(&self.params, s, force_n, torque_n_m);
        x_dd * s.x_m.signum() >= 0.0
    }

    /// One RK4 step of the pendulum alone with the cart held still.
    fn rk4_held(&self, s: &State, torque_n_m: f64, h: f64) -> State {
        let p = &self.params;
        let (m, l, i) = (p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2);
        let m22 = m * l * l + i;
        let acc = |th: f64, w: f64| {
            let pivot = -p.pivot_damping_n_m_s_rad * w - p.pivot_coulomb_n_m * sign(w);
            (m * l * p.gravity_m_s2 * th.sin() + pivot + torque_n_m) / m22
        };
        let (th, w) = (s.theta_rad, s.theta_dot_rad_s);
        let (k1t, k1w) = (w, acc(th, w));
        let (k2t, k2w) = (w + 0.5 * h * k1w, acc(th + 0.5 * h * k1t, w + 0.5 * h * k1w));
        let (k3t, k3w) = (w + 0.5 * h * k2w, acc(th + 0.5 * h * k2t, w + 0.5 * h * k2w));
        let (k4t, k4w) = (w + h * k3w, acc(th + h * k3t, w + h * k3w));
        State {
            theta_rad: th + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
            theta_dot_rad_s: w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
            x_m: s.x_m.signum() * self.travel_half_m,
            x_dot_m_s: 0.0,
        }
    }

    /// The mass matrix M(θ) = [[M + m, −m·l·cosθ], [−m·l·cosθ, m·l² + I]].
    fn mass_matrix(&self, theta: f64) -> (f64, f64, f64) {
        let p = &self.params;
        let ml = p.pendulum_mass_kg * p.com_distance_m;
        (p.cart_mass_kg + p.pendulum_mass_kg, -ml * theta.cos(), ml * p.com_distance_m + p.inertia_com_kg_m2)
    }

    /// Δq̇ = M⁻¹ · g for a generalised impulse g = (g_x, g_θ).
    fn velocity_change(&self, theta: f64, g_x: f64, g_theta: f64) -> (f64, f64) {
        let (m11, m12, m22) = self.mass_matrix(theta);
        let det = m11 * m22 - m12 * m12;
        ((m22 * g_x - m12 * g_theta) / det, (m11 * g_theta - m12 * g_x) / det)
    }

    /// The cart met a stop: a perfectly inelastic impact. The stop's impulse
    /// acts on the cart coordinate only, so it cancels ẋ and, through the
    /// mass matrix's coupling, changes θ̇ as well (the bob keeps moving).
    fn hit_stop(&self, s: &mut State) {
        let (m11, m12, m22) = self.mass_matrix(s.theta_rad);
        let det = m11 * m22 - m12 * m12;
        // Δẋ = m22·P/det = −ẋ.
        let impulse = -s.x_dot_m_s * det / m22;
        let (dx, dth) = self.velocity_change(s.theta_rad, impulse, 0.0);
        s.x_dot_m_s += dx;
        s.theta_dot_rad_s += dth;
        s.x_dot_m_s = 0.0; // exactly, not to rounding
        s.x_m = s.x_m.signum() * self.travel_half_m;
    }
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}


impl Plant for AnalyticPlant {
    fn state(&self) -> State {
        self.state
    }

    fn set_state(&mut self, s: &State) {
        let mut s = *s;
        if s.x_m.abs() >= self.travel_half_m {
            s.x_m = s.x_m.signum() * self.travel_half_m;
            if s.x_dot_m_s * s.x_m > 0.0 {
                s.x_dot_m_s = 0.0;
            }
        }
        self.state = s;
    }

    fn step(&mut self, input: &PlantInput, dt_s: f64) {
        if !(dt_s > 0.0) {
            return;
        }
        let n = (dt_s / self.max_substep_s - 1e-9).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let force = input.cart_force_n + input.cart_disturbance_n;
        let torque = input.pendulum_torque_n_m;
        let mut s = self.state;
        for _ in 0..n {
            if self.held_at_stop(&s, force, torque) {
                s = self.rk4_held(&s, torque, h);
            } else {
                s = dynamics::rk4_step_with_torque(&self.params, &s, force, torque, h);
                if s.x_m.abs() >= self.travel_half_m {
                    self.hit_stop(&mut s);
                }
            }
        }
        let eps = self.flush_below;
        let f = |v: f64| if v.abs() < eps { 0.0 } else { v };
        self.state = State { theta_rad: f(s.theta_rad), theta_dot_rad_s: f(s.theta_dot_rad_s), x_m: f(s.x_m), x_dot_m_s: f(s.x_dot_m_s) };
    }

    fn apply_pendulum_impulse(&mut self, impulse_n_s: f64) {
        // The COM's horizontal velocity is ẋ − l·cosθ·θ̇: Jᵀ = (1, −l·cosθ).
        let l = self.params.com_distance_m;
        let th = self.state.theta_rad;
        let (dx, dth) = self.velocity_change(th, impulse_n_s, -l * th.cos() * impulse_n_s);
        self.state.x_dot_m_s += dx;
        self.state.theta_dot_rad_s += dth;
        // Against a stop the cart cannot move outward: the stop absorbs that part.
        if self.state.x_m.abs() >= self.travel_half_m && self.state.x_dot_m_s * self.state.x_m > 0.0 {
            let mut s = self.state;
            self.hit_stop(&mut s);
            self.state = s;
        }
    }
}
