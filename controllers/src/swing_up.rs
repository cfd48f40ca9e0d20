//! Energy-based swing-up: pump the pendulum's energy to the upright energy,
//! keep the cart inside a band, hand over to the LQR near upright.
//!
//! The model. With θ from upright (θ > 0 bob toward −x), the pendulum's
//! equation with the cart's acceleration a as its input is
//! J·θ̈ = m·g·l·sin θ + m·l·a·cos θ (J about the pivot, l to the centre of
//! mass). Its energy above hanging at rest, in units of m·g·l,
//!
//! ε = θ̇² / (2·ω₀²) + 1 + cos θ,   ω₀² = m·g·l / J,
//!
//! is 0 hanging still and 2 upright still, and changes only through the
//! cart: dε/dt = a·θ̇·cos θ / g, whatever J and m are.
//!
//! The law sets the cart's *velocity*. With v = K·sin θ the cart's
//! acceleration is a = K·θ̇·cos θ, so dε/dt = K·(θ̇·cos θ)² / g ≥ 0: the
//! energy only grows, fastest where the pendulum swings fastest, at the
//! bottom. Written on the energy error and limited to the pumping speed V,
//!
//! v_pump = clamp(k_E·(ε* − ε)·sin θ, −V, V)
//!
//! Saturated, this is a square wave in velocity that reverses exactly at
//! the bottom of each swing, where a reversal adds the most energy
//! (Δε ≈ 2·V·θ̇/g). The first form tried, a = clamp(k_E·(ε* − ε)·θ̇·cos θ),
//! reversed the cart at the turning points instead once the motor's speed
//! limit bound, and left the seed's pendulum stuck at a quarter of the
//! energy it needed in the twin (the seed's back-EMF, d = −33 /s, makes
//! its cart a velocity source). From near rest sin θ is too small to start
//! anything: below [`START_ENERGY`] the law pumps at ±V by the sign of
//! sin θ (+ at exactly 0), which starts the swing from rest.
//!
//! The cart is held near the centre by a position loop on the same
//! velocity, and by a stiff wall once it leaves the band |x| ≤ band:
//!
//! v_ref = v_pump − k_x·x − k_w·(|x| − band)·sgn(x)
//!
//! with the outward pumping dropped outside the band. A velocity loop
//! turns it into the acceleration asked: a = k_t·(v_ref − ẋ). As the
//! energy reaches the target the pumping fades, and the same loop brings
//! the cart to rest for the catch (the LQR cannot catch a pendulum over a
//! running cart: it must first push the cart further to tilt the pendulum
//! back).
//!
//! The cart must really accelerate at a: the pendulum pulls on it (at the
//! bottom of a fast swing with about the cart's own weight), and the
//! firmware's actuator inverse is for the bare cart. So the force asked of
//! the motor is the whole system's, from the rigid model with the bob at
//! X = x − l·sin θ:
//!
//! F = (m1 + m2 − m2²·l²·cos²θ / J)·a − m2·l·sin θ·(ω₀²·cos θ − θ̇²)
//!
//! with the carried mass taken at cos²θ = 1, its value at the bottom and
//! the top where the pumping and the catch happen (it is m1 + m2 only when
//! the rod is level, where sin θ·cos θ and the pumping's force are small),
//! which saves three AVR float operations. F goes through the same inverse
//! as the LQR force, capped at `max_duty`. Without the pendulum's pull the
//! pendulum lost a third of its energy to the cart on the way up in the
//! twin (with the earlier acceleration form of the law).
//!
//! sin θ and cos θ are f32 polynomials on the count-exact, wrapped angle
//! (no libm call, whose f64 internals cost thousands of AVR cycles): host
//! and AVR compute the same bits.

use crate::fbits;

/// The swing-up law's parameters; all SI, f32, fixed at build time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingUpConfig {
    /// 1 / (2·ω₀²), s²/rad²: turns θ̇² into energy in units of m·g·l.
    pub half_inv_natural_freq_sq_s2: f32,
    /// m1 + m2 − m2²·l²/J, kg: the mass the cart carries along with the
    /// rod vertical, times k_t (the velocity loop's force per m/s).
    pub loop_force_per_m_s: f32,
    /// m2·l, kg·m.
    pub pendulum_moment_kg_m: f32,
    /// m2·l·ω₀², N: the gravity part of the pendulum's pull.
    pub gravity_pull_n: f32,
    /// ε* in units of m·g·l above hanging: 2 is upright at rest.
    pub energy_target: f32,
    /// k_E, m/s of cart speed per unit of energy short of the target.
    pub energy_gain_m_s: f32,
    /// V: the cart speed of full pumping, m/s.
    pub pump_speed_m_s: f32,
    /// Half-width of the band the cart is free to use, m.
    pub cart_band_m: f32,
    /// k_x of the centring, (m/s) per m.
    pub cart_gain_per_s: f32,
    /// k_w of the wall outside the band, (m/s) per m.
    pub wall_gain_per_s: f32,
    /// The catch: |θ| from upright below this...
    pub catch_window_rad: f32,
    /// ...and |ε − ε*| below this: then the LQR takes over.
    pub catch_energy_band: f32,
    /// For this long after a catch, leaving the kill angle returns to
    /// pumping (a lost catch) instead of killing.
    pub catch_grace_us: u32,
    /// The largest |duty| the swing-up commands (≤ the rig's cap).
    pub max_duty: i16,
}

/// One step of the swing-up law: the cart acceleration it asks for, the
/// motor force that gives it, and the energy it saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingUpCommand {
    /// v_ref − ẋ, m/s: the velocity loop asks k_t times this of the cart.
    pub speed_error_m_s: f32,
    /// The motor force for k_t·`speed_error_m_s` of the cart's
    /// acceleration, N.
    pub force_n: f32,
    /// ε, units of m·g·l above hanging.
    pub energy: f32,
}

/// Pendulum counts from upright wrapped into (−cpr/2, cpr/2]: the angle
/// from upright the short way, in counts, whatever turns were made.
///
/// By whole turns, not `%`: a 32-bit remainder is a ≈600-cycle library
/// call on the AVR, and the count is rarely more than a turn or two away.
#[inline]
pub fn wrap_counts(signed_counts: i32, counts_per_rev: i32) -> i32 {
    if counts_per_rev <= 0 {
        return signed_counts;
    }
    let half = counts_per_rev / 2;
    let mut c = signed_counts;
    // Far away (a counter that wrapped, a broken encoder): one remainder.
    let far = counts_per_rev.saturating_mul(4);
    if c > far || c < -far {
        c %= counts_per_rev;
    }
    while c > half {
        c -= counts_per_rev;
    }
    while c <= -half {
        c += counts_per_rev;
    }
    c
}

/// (sin θ, cos θ) for θ in [−π, π] (beyond it the error grows): one
/// reduction to r in [0, π/2] (|θ| or π − |θ|), one r², then
/// sin r ≈ r·(1 − 0.166079·r² + 0.0076337·r⁴) and
/// cos r ≈ 1 − 0.496604·r² + 0.0371315·r⁴, minimax fits made for this on
/// [0, π/2] (Lawson's iteration on 4001 points; max error 1.2e-4 and
/// 7.4e-4, checked against libm in the tests): 5 multiplications in all.
/// On the AVR every f32 operation is a library call of 100 to 200 cycles
/// and the swing-up's step must fit its lead; the errors are far below
/// what the swing-up needs (its catch band is 0.37 of m·g·l). sin 0 = 0
/// and cos 0 = 1 exactly.
pub fn sin_cos_wrapped(theta_rad: f32) -> (f32, f32) {
    let a = f32::from_bits(fbits::abs_bits(theta_rad));
    let far = fbits::abs_bits(a) > fbits::abs_bits(core::f32::consts::FRAC_PI_2);
    let r = if far { core::f32::consts::PI - a } else { a };
    let r2 = r * r;
    let sin = r * (1.0 - r2 * (0.166_079 - 0.007_633_7 * r2));
    let cos = 1.0 - r2 * (0.496_604 - 0.037_131_5 * r2);
    (if theta_rad.is_sign_negative() { -sin } else { sin }, if far { -cos } else { cos })
}

/// cos θ by [`sin_cos_wrapped`].
pub fn cos_wrapped(theta_rad: f32) -> f32 {
    sin_cos_wrapped(theta_rad).1
}

/// sin θ by [`sin_cos_wrapped`].
pub fn sin_wrapped(theta_rad: f32) -> f32 {
    sin_cos_wrapped(theta_rad).0
}

/// ε for θ (wrapped, from upright) and θ̇.
#[inline]
pub fn energy(config: &SwingUpConfig, theta_rad: f32, theta_dot_rad_s: f32) -> f32 {
    energy_with_cos(config, cos_wrapped(theta_rad), theta_dot_rad_s)
}

#[inline]
fn energy_with_cos(config: &SwingUpConfig, cos_theta: f32, theta_dot_rad_s: f32) -> f32 {
    energy_with_rate_sq(config, cos_theta, theta_dot_rad_s * theta_dot_rad_s)
}

#[inline]
fn energy_with_rate_sq(config: &SwingUpConfig, cos_theta: f32, rate_sq: f32) -> f32 {
    rate_sq * config.half_inv_natural_freq_sq_s2 + 1.0 + cos_theta
}

/// `v` limited to ±`limit` (limit ≥ 0); NaN gives 0.
#[inline]
fn clamp_sym(v: f32, limit: f32) -> f32 {
    if fbits::is_nan(v) {
        return 0.0;
    }
    if fbits::abs_bits(v) > fbits::abs_bits(limit) {
        if v.is_sign_negative() { -limit } else { limit }
    } else {
        v
    }
}

/// Below this energy (units of m·g·l; a swing of ±0.3 rad) the law pumps
/// at full speed by the sign of sin θ: it starts the swing from rest.
pub const START_ENERGY: f32 = 0.045;

/// |sin θ| at or below this counts as 0 (a pendulum count is 6e-3 rad on
/// the seed's encoder).
const SIN_ZERO: f32 = 1e-4;

/// The swing-up law for one sample (see the module docs). `theta_rad` is
/// the wrapped angle from upright.
pub fn swing_up_accel(config: &SwingUpConfig, theta_rad: f32, theta_dot_rad_s: f32, x_m: f32, x_dot_m_s: f32) -> SwingUpCommand {
    let (sin_theta, cos_theta) = sin_cos_wrapped(theta_rad);
    let rate_sq = theta_dot_rad_s * theta_dot_rad_s;
    let energy = energy_with_rate_sq(config, cos_theta, rate_sq);
    let short = config.energy_target - energy;
    let starting = fbits::abs_le(energy, START_ENERGY) && !fbits::is_negative(short);
    let pump = if starting {
        // Exactly hanging reads sin θ ≈ ±1e-7 (π in f32): + then, not a
        // sign picked by rounding.
        if fbits::is_negative(sin_theta) && !fbits::abs_le(sin_theta, SIN_ZERO) { -config.pump_speed_m_s } else { config.pump_speed_m_s }
    } else {
        clamp_sym(config.energy_gain_m_s * short * sin_theta, config.pump_speed_m_s)
    };
    let outside = f32::from_bits(fbits::abs_bits(x_m)) - config.cart_band_m;
    let beyond = !(fbits::is_negative(outside) || fbits::abs_bits(outside) == 0);
    let (wall, pump) = if !beyond {
        (0.0, pump)
    } else {
        let outward = pump.is_sign_negative() == x_m.is_sign_negative();
        let wall = if x_m.is_sign_negative() { config.wall_gain_per_s * outside } else { -config.wall_gain_per_s * outside };
        (wall, if outward { 0.0 } else { pump })
    };
    let v_ref = pump - config.cart_gain_per_s * x_m + wall;
    let speed_error = v_ref - x_dot_m_s;
    if !fbits::is_finite(speed_error) {
        return SwingUpCommand { speed_error_m_s: 0.0, force_n: 0.0, energy };
    }
    let pull_n = sin_theta * (config.gravity_pull_n * cos_theta - config.pendulum_moment_kg_m * rate_sq);
    let force = config.loop_force_per_m_s * speed_error - pull_n;
    SwingUpCommand { speed_error_m_s: speed_error, force_n: if fbits::is_finite(force) { force } else { 0.0 }, energy }
}

/// Whether the pendulum may be handed to the LQR: near upright with about
/// the upright energy.
#[inline]
pub fn in_catch(config: &SwingUpConfig, theta_rad: f32, energy: f32) -> bool {
    fbits::abs_le(theta_rad, config.catch_window_rad) && fbits::abs_le(energy - config.energy_target, config.catch_energy_band)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> SwingUpConfig {
        // The seed's point mass: J = m2·l², so the coupling is m2.
        SwingUpConfig {
            half_inv_natural_freq_sq_s2: 1.0 / (2.0 * 9.8 / 0.43),
            // (m1 + m2 − m2) · k_t: the point mass leaves m1 = 0.103 kg.
            loop_force_per_m_s: 0.103 * 10.0,
            pendulum_moment_kg_m: 0.066 * 0.43,
            gravity_pull_n: 0.066 * 9.8,
            energy_target: 2.0,
            energy_gain_m_s: 2.0,
            pump_speed_m_s: 0.5,
            cart_band_m: 0.2,
            cart_gain_per_s: 1.0,
            wall_gain_per_s: 20.0,
            catch_window_rad: 0.3,
            catch_energy_band: 0.3,
            catch_grace_us: 1_000_000,
            max_duty: 100,
        }
    }

    #[test]
    fn the_polynomials_match_libm_over_the_circle() {
        let (mut worst_cos, mut worst_sin) = (0.0f32, 0.0f32);
        for i in -1000..=1000 {
            let t = i as f32 * core::f32::consts::PI / 1000.0;
            worst_cos = worst_cos.max((cos_wrapped(t) - libm::cosf(t)).abs());
            worst_sin = worst_sin.max((sin_wrapped(t) - libm::sinf(t)).abs());
        }
        assert!(worst_cos < 8e-4 && worst_sin < 1.3e-4, "cos {worst_cos}, sin {worst_sin}");
        assert_eq!(sin_wrapped(0.0), 0.0);
        assert_eq!(cos_wrapped(0.0), 1.0);
    }

    #[test]
    fn counts_wrap_the_short_way() {
        assert_eq!(wrap_counts(0, 1024), 0);
        assert_eq!(wrap_counts(512, 1024), 512);
        assert_eq!(wrap_counts(513, 1024), -511);
        assert_eq!(wrap_counts(-512, 1024), 512);
        assert_eq!(wrap_counts(1024 * 3 + 5, 1024), 5);
        assert_eq!(wrap_counts(-1024 * 2 - 5, 1024), -5);
        assert_eq!(wrap_counts(i32::MAX, 1024), i32::MAX % 1024 - 1024);
        assert_eq!(wrap_counts(i32::MIN, 1024), 0);
        assert_eq!(wrap_counts(1024 * 4 + 100, 1024), 100);
    }

    #[test]
    fn energy_is_zero_hanging_and_two_upright() {
        let c = config();
        assert!(energy(&c, core::f32::consts::PI, 0.0).abs() < 1e-6);
        assert!((energy(&c, 0.0, 0.0) - 2.0).abs() < 1e-6);
    }

    /// The velocity the law asks for: v_ref = ẋ + (v_ref − ẋ).
    fn v_ref(c: &SwingUpConfig, theta: f32, theta_dot: f32, x: f32, x_dot: f32) -> f32 {
        x_dot + swing_up_accel(c, theta, theta_dot, x, x_dot).speed_error_m_s
    }

    #[test]
    fn from_rest_hanging_the_law_starts_the_swing_at_full_speed() {
        let c = config();
        assert!((v_ref(&c, core::f32::consts::PI, 0.0, 0.0, 0.0) - c.pump_speed_m_s).abs() < 1e-6);
        // A small swing toward −x (θ from upright just below π, sin θ > 0)
        // is pumped at +V; the other way at −V.
        assert!((v_ref(&c, core::f32::consts::PI - 0.05, 0.0, 0.0, 0.0) - c.pump_speed_m_s).abs() < 1e-6);
        assert!((v_ref(&c, -core::f32::consts::PI + 0.05, 0.0, 0.0, 0.0) + c.pump_speed_m_s).abs() < 1e-6);
    }

    #[test]
    fn the_pumping_speed_follows_sin_theta_and_only_adds_energy() {
        let c = SwingUpConfig { cart_gain_per_s: 0.0, pump_speed_m_s: 5.0, ..config() };
        // Proportional inside the speed limit: k_E·(ε* − ε)·sin θ.
        let (theta, rate) = (2.0, 0.3);
        let e = energy(&c, theta, rate);
        assert!(e > START_ENERGY);
        let expected = c.energy_gain_m_s * (c.energy_target - e) * sin_wrapped(theta);
        let expected = expected.clamp(-c.pump_speed_m_s, c.pump_speed_m_s);
        assert!((v_ref(&c, theta, rate, 0.0, 0.0) - expected).abs() < 1e-5);
        // Along a swing, the cart's acceleration d/dt (K·sin θ) = K·θ̇·cos θ
        // has the sign of θ̇·cos θ: dε/dt = a·θ̇·cos θ / g ≥ 0.
        let (t0, t1, dt) = (2.4f32, 2.41f32, 0.01f32);
        let rate = (t1 - t0) / dt;
        let a = (v_ref(&c, t1, rate, 0.0, 0.0) - v_ref(&c, t0, rate, 0.0, 0.0)) / dt;
        assert!(a * rate * libm::cosf(t0) > 0.0);
        // Above the target it drains instead.
        let over = swing_up_accel(&c, 2.0, 12.0, 0.0, 0.0);
        assert!(over.energy > c.energy_target);
        assert!(v_ref(&c, 2.0, 12.0, 0.0, 0.0) < 0.0);
    }

    #[test]
    fn the_cart_is_pulled_back_and_walled_in() {
        let c = config();
        // Upright at rest, ε = ε*: no pumping, only the position loop.
        assert!((v_ref(&c, 0.0, 0.0, 0.1, 0.0) + 0.1).abs() < 1e-5);
        assert!((v_ref(&c, 0.0, 0.0, 0.3, 0.0) + (0.3 + 20.0 * 0.1)).abs() < 1e-4);
        assert_eq!(v_ref(&c, 0.0, 0.0, -0.3, 0.0), -v_ref(&c, 0.0, 0.0, 0.3, 0.0));
        // Beyond the band the outward pumping is dropped, inward kept.
        let theta = 2.0; // sin θ > 0: pumping toward +x
        let c0 = SwingUpConfig { cart_gain_per_s: 0.0, ..c };
        let pumping = v_ref(&c0, theta, 0.3, 0.0, 0.0);
        assert!(pumping > 0.0);
        assert!((v_ref(&c0, theta, 0.3, 0.3, 0.0) + 20.0 * 0.1).abs() < 1e-4);
        assert!((v_ref(&c0, theta, 0.3, -0.3, 0.0) - (pumping + 20.0 * 0.1)).abs() < 1e-4);
        // The velocity loop: v_ref − ẋ.
        let moving = swing_up_accel(&c, 0.0, 0.0, 0.0, 0.4);
        assert!((moving.speed_error_m_s + 0.4).abs() < 1e-5);
    }

    #[test]
    fn the_force_moves_the_cart_and_holds_it_against_the_pendulum() {
        let c = config();
        // Hanging still: the loop's force only, k_t·(m1 + m2 − m2²l²/J)·(v_ref − ẋ).
        let hanging = swing_up_accel(&c, core::f32::consts::PI, 0.0, 0.0, 0.0);
        assert!((hanging.force_n - c.loop_force_per_m_s * hanging.speed_error_m_s).abs() < 1e-4, "{hanging:?}");
        // 30° past the bottom at 8 rad/s with nothing asked of the cart:
        // the motor holds it against the pendulum's pull.
        let theta = core::f32::consts::PI - 0.5;
        let still = SwingUpConfig { energy_gain_m_s: 0.0, cart_gain_per_s: 0.0, ..c };
        let f = swing_up_accel(&still, theta, 8.0, 0.0, 0.0);
        let expected = -libm::sinf(theta) * (c.gravity_pull_n * libm::cosf(theta) - c.pendulum_moment_kg_m * 64.0);
        assert_eq!(f.speed_error_m_s, 0.0);
        assert!((f.force_n - expected).abs() < 2e-3 * expected.abs(), "{f:?} vs {expected}");
        // The bob is on the −x side (sin θ > 0) and its pull, m2·l·θ̇² out
        // along the rod, dominates: the motor pushes toward +x.
        assert!(f.force_n > 0.0);
    }

    #[test]
    fn the_catch_needs_both_the_angle_and_the_energy() {
        let c = config();
        assert!(in_catch(&c, 0.2, 2.1));
        assert!(!in_catch(&c, 0.4, 2.0));
        assert!(!in_catch(&c, 0.1, 1.5));
        assert!(!in_catch(&c, f32::NAN, 2.0));
    }

    #[test]
    fn nan_inputs_never_become_a_command() {
        let c = config();
        assert_eq!(swing_up_accel(&c, 0.0, f32::NAN, 0.0, 0.0).force_n, 0.0);
        assert_eq!(swing_up_accel(&c, 0.0, 0.0, f32::NAN, 0.0).force_n, 0.0);
        assert_eq!(swing_up_accel(&c, 0.0, 0.0, 0.0, f32::NAN).force_n, 0.0);
    }
}
