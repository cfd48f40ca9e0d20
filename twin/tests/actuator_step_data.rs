//! The Coulomb estimate of docs/motor-model.md from the real step tests.
//!
//! The data are read at run time from the shared folder (never copied into
//! the repository): `$SEED_STEP_TESTS_DIR`, or ../shared/data/seed-step-tests
//! next to the workspace. Without the data the test says so and passes.

use std::path::PathBuf;

use model::Rig;
use twin::actuator::{DcMotor, DcMotorParams};

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SEED_STEP_TESTS_DIR").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/seed-step-tests")
    });
    dir.join("l20.csv").is_file().then_some(dir)
}

/// (t_s, pulley angle rad) of one run.
fn read_run(dir: &PathBuf, name: &str) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(dir.join(format!("{name}.csv"))).unwrap();
    let mut rows = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        assert_eq!(cols.len(), 3, "{name}: {line}");
        rows.push((cols[1].parse::<f64>().unwrap() * 1e-6, cols[2].parse::<f64>().unwrap()));
    }
    let t0 = rows[0].0;
    rows.iter().map(|&(t, a)| (t - t0, a)).collect()
}

/// Least-squares slope of cart position against time over the second half
/// of the run's duration (the transient, 1/b = 30 ms, is long over by then).
fn steady_speed_m_s(run: &[(f64, f64)], pulley_radius_m: f64) -> f64 {
    let t_end = run.last().unwrap().0;
    let tail: Vec<(f64, f64)> = run.iter().filter(|(t, _)| *t >= 0.5 * t_end).map(|&(t, a)| (t, a * pulley_radius_m)).collect();
    let n = tail.len() as f64;
    let mt = tail.iter().map(|p| p.0).sum::<f64>() / n;
    let mx = tail.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = tail.iter().map(|p| (p.0 - mt) * (p.1 - mx)).sum();
    let sxx: f64 = tail.iter().map(|p| (p.0 - mt) * (p.0 - mt)).sum();
    (sxy / sxx).abs()
}

/// Line v = slope·V + intercept through the points.
fn line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let mv = points.iter().map(|p| p.0).sum::<f64>() / n;
    let ms = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mv) * (p.1 - ms)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mv) * (p.0 - mv)).sum();
    let slope = sxy / sxx;
    (slope, ms - slope * mv)
}

#[test]
fn coulomb_estimate_from_the_intercept_of_the_steady_speeds() {
    let rig = Rig::seed();
    let h = rig.hardware.as_ref().unwrap();
    let model = rig.actuator_model().unwrap();
    let r = h.transmission.pulley_radius_m.value;
    let m_eff = rig.mechanics.cart_mass_kg + model.reflected_inertia_kg;
    let volts = |duty: f64| duty / 255.0 * h.supply.voltage_v.value;
    let coulomb_from = |speeds: &[(f64, f64)]| {
        let (_, intercept) = line(speeds);
        // Steady state: m_eff (c V + d ẋ) = F_c  ⇒  ẋ = a V − F_c/(m_eff |d|).
        -intercept * m_eff * -model.d_per_s
    };

    // The figures the brief quotes (its own steady-speed method).
    let quoted = [(volts(20.0), 0.3605), (volts(40.0), 0.7497), (volts(60.0), 1.1180)];
    let a = model.c_m_s2_per_v / -model.d_per_s;
    for (v, _) in quoted {
        // The identified fit's speeds a·V: 0.3708, 0.7416, 1.1124 m/s.
        let fit = a * v;
        assert!([0.3708, 0.7416, 1.1124].iter().any(|q| (fit - q).abs() < 6e-5), "{fit}");
    }
    let fc_quoted = coulomb_from(&quoted);
    eprintln!("Coulomb from the quoted steady speeds: {fc_quoted:.4} N");
    assert!((fc_quoted - 0.0633).abs() < 5e-4, "{fc_quoted}");

    let Some(dir) = data_dir() else {
        test_support::skip("the step tests' data part", "no step tests at ../shared/data/seed-step-tests (set SEED_STEP_TESTS_DIR)");
        return;
    };
    let mut measured = Vec::new();
    for (name, duty, q) in [("l20", 20.0, 0.3605), ("l40", 40.0, 0.7497), ("l60", 60.0, 1.1180)] {
        let run = read_run(&dir, name);
        let v = steady_speed_m_s(&run, r);
        eprintln!("{name}: steady speed {v:.4} m/s (quoted {q})");
        assert!((v / q - 1.0).abs() < 5e-3, "{name}: {v} vs {q}");
        measured.push((volts(duty), v));
    }
    let fc = coulomb_from(&measured);
    eprintln!("Coulomb from this test's steady speeds: {fc:.4} N");
    // Both estimates lie inside the rig's 0.06 ± 0.04 N.
    let tol = h.urdf_tolerances.cart_coulomb_n.tol;
    for f in [fc, fc_quoted] {
        assert!((f - rig.mechanics.cart_coulomb_n).abs() < tol, "{f} vs {} ± {tol}", rig.mechanics.cart_coulomb_n);
    }
}

#[test]
fn the_motor_with_coulomb_friction_settles_at_the_offset_speed() {
    // The relation the estimate rests on, checked on the twin's own motor:
    // integrate m_eff ẍ = F_motor − F_c·sign(ẋ) to steady state.
    let rig = Rig::seed();
    let model = rig.actuator_model().unwrap();
    let mut p = DcMotorParams::from_profile(rig.hardware.as_ref().unwrap());
    p.inductance_h = 0.0;
    let mut motor = DcMotor::new(p);
    let m_eff = rig.mechanics.cart_mass_kg + motor.reflected_inertia_kg();
    let fc = rig.mechanics.cart_coulomb_n;
    for duty in [20i16, 40, 60] {
        let mut x_dot: f64 = 0.0;
        for _ in 0..5000 {
            let f = motor.step(duty, x_dot, 1e-4).force_n;
            x_dot += (f - fc * x_dot.signum()) / m_eff * 1e-4;
        }
        let v = motor.terminal_voltage_v(duty);
        let expected = (model.c_m_s2_per_v * v - fc / m_eff) / -model.d_per_s;
        assert!((x_dot - expected).abs() < 1e-6, "duty {duty}: {x_dot} vs {expected}");
    }
}
