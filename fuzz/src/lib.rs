//! What the fuzz targets share: the embedded seed rig (read once), and the
//! conventions for splitting one fuzz input into several files.
//!
//! Every target's rule is the same as the tools': any bytes give either a
//! value or an error that formats; never a panic, an abort, a hang or an
//! unbounded allocation. Where an inverse exists (encode after parse, write
//! after read) the target also checks that the round trip is the identity.

use std::sync::OnceLock;

pub mod targets;

/// The embedded seed rig, loaded once per fuzzing process.
pub fn seed_rig() -> &'static model::Rig {
    static RIG: OnceLock<model::Rig> = OnceLock::new();
    RIG.get_or_init(model::Rig::seed)
}

/// The seed rig's flashed gains, resolved once: resolving them reads and
/// checks its gains file, which would otherwise dominate each input of the
/// stream target (4× slower).
pub fn seed_gains() -> Result<&'static controllers::design::ResolvedGains, &'static str> {
    static GAINS: OnceLock<Result<controllers::design::ResolvedGains, String>> = OnceLock::new();
    GAINS.get_or_init(|| replay::scan::flashed_gains(seed_rig()).map_err(|e| e.to_string())).as_ref().map_err(String::as_str)
}

/// Splits one input into two files at the first NUL byte (text files never
/// hold one): `(first, rest)`, or `(everything, empty)` without a NUL.
pub fn split_at_nul(data: &[u8]) -> (&[u8], &[u8]) {
    match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[]),
    }
}

/// Formats an error the way the command lines print it, so a panic in a
/// `Display` impl (a bad span, a slice past a line end) is found too.
pub fn exercise_message(e: &dyn std::fmt::Display) {
    let message = e.to_string();
    assert!(!message.is_empty(), "an error with an empty message");
}

/// What every trace a reader accepts promises its users (the replay, the
/// metrics, the fits): one value per sample in every column, finite numbers
/// and strictly increasing times from 0.
pub fn check_trace(trace: &replay::trace::Trace) {
    let n = trace.len();
    assert_eq!(trace.x_m.len(), n, "x_m length");
    assert_eq!(trace.duty.len(), n, "duty length");
    for (name, column) in [("theta_rad", &trace.theta_rad), ("command_raw", &trace.command_raw)] {
        if let Some(c) = column {
            assert_eq!(c.len(), n, "{name} length");
            assert!(c.iter().all(|v| v.is_finite()), "{name} not finite");
        }
    }
    if let Some(k) = &trace.segment_key {
        assert_eq!(k.len(), n, "segment_key length");
    }
    if let Some(f) = &trace.error_flag {
        assert_eq!(f.len(), n, "error_flag length");
    }
    if let Some(m) = &trace.modes {
        assert_eq!(m.len(), n, "modes length");
    }
    assert!(trace.x_m.iter().all(|v| v.is_finite()), "x_m not finite");
    assert!(trace.t_s.iter().all(|v| v.is_finite()), "t_s not finite");
    if let Some(&t0) = trace.t_s.first() {
        assert_eq!(t0, 0.0, "the first sample is not at t = 0");
    }
    assert!(trace.t_s.windows(2).all(|w| w[1] > w[0]), "times not strictly increasing");
}

/// What every rig the loader accepts promises the twin and the design
/// tools: positive finite masses and lengths, finite friction and gravity,
/// and a linearisation about both equilibria with finite entries.
pub fn check_rig(rig: &model::Rig) {
    let p = rig.plant();
    for (name, v) in [("cart_mass_kg", p.cart_mass_kg), ("pendulum_mass_kg", p.pendulum_mass_kg), ("com_distance_m", p.com_distance_m)] {
        assert!(v.is_finite() && v > 0.0, "{name} = {v} accepted");
    }
    // A point mass (inertia 0 about its centre of mass) is a valid pendulum;
    // what the dynamics divide by is the inertia about the pivot.
    assert!(p.inertia_com_kg_m2.is_finite() && p.inertia_com_kg_m2 >= 0.0, "inertia_com_kg_m2 = {} accepted", p.inertia_com_kg_m2);
    let pivot = p.inertia_com_kg_m2 + p.pendulum_mass_kg * p.com_distance_m * p.com_distance_m;
    assert!(pivot.is_finite() && pivot > 0.0, "inertia about the pivot {pivot} accepted");
    for (name, v) in [
        ("gravity_m_s2", p.gravity_m_s2),
        ("cart_viscous_n_s_m", p.cart_viscous_n_s_m),
        ("cart_coulomb_n", p.cart_coulomb_n),
        ("pivot_damping_n_m_s_rad", p.pivot_damping_n_m_s_rad),
        ("pivot_coulomb_n_m", p.pivot_coulomb_n_m),
    ] {
        assert!(v.is_finite(), "{name} = {v} accepted");
    }
    for eq in [model::Equilibrium::Upright, model::Equilibrium::Hanging] {
        let lin = model::linear::linearise(&p, eq);
        assert!(lin.a.iter().chain(lin.b.iter()).all(|v| v.is_finite()), "a non-finite linearisation about {eq:?}");
    }
    assert!(!rig.fingerprint().is_empty());
}
