//! Equations of motion of the cart-pole, from the Lagrangian (docs/equations-of-motion.md).
//!
//! Generalised coordinates (x, θ); the pendulum's centre of mass is at
//! X = x − l·sinθ, Y = l·cosθ, with mass m and inertia I about it; the cart
//! has mass M. With the cart force F, the belt friction F_f and the pivot
//! torque τ_p (damping and dry friction):
//!
//! ```text
//! (M + m)·ẍ − m·l·cosθ·θ̈            = F + F_f − m·l·sinθ·θ̇²
//! −m·l·cosθ·ẍ + (m·l² + I)·θ̈        = m·g·l·sinθ + τ_p
//! ```

/// Plant parameters in SI units, plain numbers for fast stepping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    pub cart_mass_kg: f64,
    pub pendulum_mass_kg: f64,
    pub com_distance_m: f64,
    pub inertia_com_kg_m2: f64,
    pub gravity_m_s2: f64,
    /// Belt viscous friction, N per m/s.
    pub cart_viscous_n_s_m: f64,
    /// Belt dry (Coulomb) friction level, N.
    pub cart_coulomb_n: f64,
    /// Pivot viscous damping, N·m per rad/s.
    pub pivot_damping_n_m_s_rad: f64,
    /// Pivot dry friction, N·m.
    pub pivot_coulomb_n_m: f64,
}

impl PlantParams {
    /// The same plant without any friction or damping.
    pub fn frictionless(&self) -> PlantParams {
        PlantParams {
            cart_viscous_n_s_m: 0.0,
            cart_coulomb_n: 0.0,
            pivot_damping_n_m_s_rad: 0.0,
            pivot_coulomb_n_m: 0.0,
            ..*self
        }
    }
}

/// The state (θ, θ̇, x, ẋ) in the project's order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    pub theta_rad: f64,
    pub theta_dot_rad_s: f64,
    pub x_m: f64,
    pub x_dot_m_s: f64,
}

impl State {
    pub fn to_array(&self) -> [f64; 4] {
        [self.theta_rad, self.theta_dot_rad_s, self.x_m, self.x_dot_m_s]
    }
    pub fn from_array(s: [f64; 4]) -> State {
        State { theta_rad: s[0], theta_dot_rad_s: s[1], x_m: s[2], x_dot_m_s: s[3] }
    }
}

/// Below this speed the cart counts as stopped for dry friction (Karnopp's
/// stick band): it stays stuck while the friction needed to hold it is within
/// the Coulomb level.
pub const STICK_SPEED_M_S: f64 = 1e-6;

/// Accelerations (θ̈, ẍ) for the applied cart force `force_n`.
pub fn accelerations(p: &PlantParams, s: &State, force_n: f64) -> (f64, f64) {
    accelerations_with_torque(p, s, force_n, 0.0)
}

/// Accelerations with an external torque on the pendulum as well (N·m, in
/// the direction of increasing θ), e.g. a hand lifting it.
pub fn accelerations_with_torque(p: &PlantParams, s: &State, force_n: f64, pendulum_torque_n_m: f64) -> (f64, f64) {
    let (m_c, m, l, i) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2);
    let (sin, cos) = s.theta_rad.sin_cos();
    let ml = m * l;
    let m11 = m_c + m;
    let m12 = -ml * cos;
    let m22 = ml * l + i;
    let pivot = -p.pivot_damping_n_m_s_rad * s.theta_dot_rad_s - p.pivot_coulomb_n_m * sign(s.theta_dot_rad_s);
    let r2 = ml * p.gravity_m_s2 * sin + pivot + pendulum_torque_n_m;
    // Everything on the cart except dry friction.
    let r1_free = force_n - p.cart_viscous_n_s_m * s.x_dot_m_s - ml * sin * s.theta_dot_rad_s * s.theta_dot_rad_s;
    let det = m11 * m22 - m12 * m12;
    let solve = |r1: f64| ((m11 * r2 - m12 * r1) / det, (m22 * r1 - m12 * r2) / det);

    let fc = p.cart_coulomb_n;
    if fc > 0.0 && s.x_dot_m_s.abs() < STICK_SPEED_M_S {
        // Stuck: ẍ = 0, so θ̈ = r2 / m22; the friction that holds the cart is
        // what the first equation then lacks.
        let theta_dd = r2 / m22;
        let hold = -(r1_free - m12 * theta_dd);
        if hold.abs() <= fc {
            return (theta_dd, 0.0);
        }
        return solve(r1_free - fc * sign(-hold));
    }
    solve(r1_free - fc * sign(s.x_dot_m_s))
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

/// The state derivative.
pub fn derivative(p: &PlantParams, s: &State, force_n: f64) -> State {
    derivative_with_torque(p, s, force_n, 0.0)
}

/// The state derivative with an external pendulum torque.
pub fn derivative_with_torque(p: &PlantParams, s: &State, force_n: f64, pendulum_torque_n_m: f64) -> State {
    let (theta_dd, x_dd) = accelerations_with_torque(p, s, force_n, pendulum_torque_n_m);
    State { theta_rad: s.theta_dot_rad_s, theta_dot_rad_s: theta_dd, x_m: s.x_dot_m_s, x_dot_m_s: x_dd }
}

fn axpy(s: &State, h: f64, d: &State) -> State {
    State {
        theta_rad: s.theta_rad + h * d.theta_rad,
        theta_dot_rad_s: s.theta_dot_rad_s + h * d.theta_dot_rad_s,
        x_m: s.x_m + h * d.x_m,
        x_dot_m_s: s.x_dot_m_s + h * d.x_dot_m_s,
    }
}

/// One classical Runge–Kutta step of `h` seconds with the force held constant.
pub fn rk4_step(p: &PlantParams, s: &State, force_n: f64, h: f64) -> State {
    rk4_step_with_torque(p, s, force_n, 0.0, h)
}

/// One RK4 step with a constant external pendulum torque as well.
pub fn rk4_step_with_torque(p: &PlantParams, s: &State, force_n: f64, pendulum_torque_n_m: f64, h: f64) -> State {
    let d = |st: &State| derivative_with_torque(p, st, force_n, pendulum_torque_n_m);
    let k1 = d(s);
    let k2 = d(&axpy(s, 0.5 * h, &k1));
    let k3 = d(&axpy(s, 0.5 * h, &k2));
    let k4 = d(&axpy(s, h, &k3));
    let a = s.to_array();
    let (d1, d2, d3, d4) = (k1.to_array(), k2.to_array(), k3.to_array(), k4.to_array());
    let mut out = [0.0; 4];
    for j in 0..4 {
        out[j] = a[j] + h / 6.0 * (d1[j] + 2.0 * d2[j] + 2.0 * d3[j] + d4[j]);
    }
    State::from_array(out)
}

/// Kinetic plus potential energy, J (potential zero at the pivot height).
pub fn energy_j(p: &PlantParams, s: &State) -> f64 {
    let (m_c, m, l, i) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2);
    let (sin, cos) = s.theta_rad.sin_cos();
    let vx = s.x_dot_m_s - l * cos * s.theta_dot_rad_s;
    let vy = -l * sin * s.theta_dot_rad_s;
    let kinetic = 0.5 * m_c * s.x_dot_m_s * s.x_dot_m_s + 0.5 * m * (vx * vx + vy * vy) + 0.5 * i * s.theta_dot_rad_s * s.theta_dot_rad_s;
    kinetic + m * p.gravity_m_s2 * l * cos
}

/// Horizontal momentum of cart and pendulum, kg·m/s; conserved when F = 0
/// and the belt has no friction.
pub fn horizontal_momentum(p: &PlantParams, s: &State) -> f64 {
    let (m_c, m, l) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m);
    (m_c + m) * s.x_dot_m_s - m * l * s.theta_rad.cos() * s.theta_dot_rad_s
}
