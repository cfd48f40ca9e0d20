//! Identification on logs the twin wrote itself with known parameters: it
//! must find them again (within their standard errors), warn about what
//! the logs cannot separate, and refuse what they cannot determine.

use model::Rig;
use replay::identify::{IdentifyOptions, identify, rig_with};
use replay::piecewise::{Cut, PieceOptions, replay_pieces};
use twin::scenario::Engine;

mod synthetic;
use synthetic::synthetic;

#[test]
fn known_motor_constants_are_found_again() {
    let seed = Rig::seed().as_measured().unwrap();
    // The truth: torque constant 4 % up, resistance 10 % down.
    let keys = ["motor.torque_constant_n_m_a", "motor.resistance_ohm"];
    let (kt0, _) = seed.nominal_and_tol(keys[0]).unwrap();
    let (r0, _) = seed.nominal_and_tol(keys[1]).unwrap();
    let truth = [kt0 * 1.04, r0 * 0.90];
    let rig_true = rig_with(&seed, &keys, &truth).unwrap();
    let cases = vec![synthetic(&rig_true, 40, "d40"), synthetic(&rig_true, -60, "d-60")];
    let mut opts = IdentifyOptions::new(keys.to_vec());
    opts.cross_validate = false;
    let r = identify(&cases, &Rig::seed(), &opts).unwrap();
    for (p, t) in r.params.iter().zip(truth) {
        let rel = (p.value - t).abs() / t;
        assert!(rel < 2e-3, "{}: identified {} against the truth {t} ({:.3} %); {}", p.key, p.value, 100.0 * rel, r.optimiser);
        assert!(p.standard_error.is_finite() && p.standard_error >= 0.0);
    }
    assert!(r.held_in.x.unwrap() < 1e-4, "a model-consistent log is fitted to {:?} m", r.held_in.x);
}

#[test]
fn a_command_that_never_moves_the_cart_is_not_identifiable() {
    let seed = Rig::seed().as_measured().unwrap();
    // Below the Coulomb level the cart never moves: nothing about the motor
    // can be learnt from it.
    let still = synthetic(&seed, 0, "still");
    assert!(still.trace.x_m.iter().all(|x| *x == 0.0));
    let mut opts = IdentifyOptions::new(vec!["motor.torque_constant_n_m_a", "motor.resistance_ohm"]);
    opts.cross_validate = false;
    let e = identify(&[still], &Rig::seed(), &opts).unwrap_err().to_string();
    assert!(e.contains("not identifiable") && e.contains("motor.torque_constant_n_m_a"), "{e}");
}

#[test]
fn a_cart_only_log_says_nothing_about_the_pendulum() {
    // The cart moves well, but with the pendulum off the predictions hardly
    // depend on its inertia and damping: refused, not a made-up number.
    let seed = Rig::seed().as_measured().unwrap();
    let mut opts = IdentifyOptions::new(vec!["inertia_com_kg_m2", "pivot_damping_n_m_s_rad"]);
    opts.cross_validate = false;
    let e = identify(&[synthetic(&seed, 40, "d40")], &Rig::seed(), &opts).unwrap_err().to_string();
    assert!(e.contains("not identifiable") && e.contains("inertia_com_kg_m2"), "{e}");
}

#[test]
fn relative_weights_ask_as_much_of_every_log_relative_to_the_reference() {
    let w = replay::identify::relative_weights(&[1.0, 2.0, 4.0]).unwrap();
    // Inverse to the reference error, mean square 1.
    assert!((w[0] / w[1] - 2.0).abs() < 1e-12 && (w[1] / w[2] - 2.0).abs() < 1e-12, "{w:?}");
    assert!((w.iter().map(|v| v * v).sum::<f64>() / 3.0 - 1.0).abs() < 1e-12);
    assert!(replay::identify::relative_weights(&[1.0, 0.0]).unwrap_err().to_string().contains("expected > 0"));
}

#[test]
fn a_log_too_short_for_its_parameters_is_refused() {
    let seed = Rig::seed().as_measured().unwrap();
    let mut c = synthetic(&seed, 40, "short");
    for v in [&mut c.trace.t_s, &mut c.trace.x_m] {
        v.truncate(8);
    }
    c.trace.duty.truncate(8);
    let mut opts = IdentifyOptions::new(vec!["motor.torque_constant_n_m_a", "motor.resistance_ohm", "cart_coulomb_n"]);
    opts.cross_validate = false;
    let e = identify(&[c], &Rig::seed(), &opts).unwrap_err().to_string();
    assert!(e.contains("too short"), "{e}");
}

#[test]
fn fit_sets_name_groups_and_keys_and_refuse_the_rest() {
    use replay::identify::parse_fit;
    assert_eq!(parse_fit("pendulum").unwrap(), vec!["inertia_com_kg_m2", "pivot_damping_n_m_s_rad"]);
    // A key and a group that holds it: once, in the order first named.
    assert_eq!(
        parse_fit("cart_coulomb_n,cart").unwrap(),
        vec!["cart_coulomb_n", "motor.torque_constant_n_m_a", "motor.resistance_ohm", "cart_viscous_n_s_m", "track.bias_force_n"]
    );
    assert!(parse_fit("motor.resistance").unwrap_err().to_string().contains("expected cart, pendulum, all, latency or a parameter key"));
    assert!(parse_fit("pwm.resolution_counts").unwrap_err().to_string().contains("whole-number"));
}

#[test]
fn a_known_command_latency_is_found_again_and_not_written_as_a_rig_value() {
    let seed = Rig::seed().as_measured().unwrap();
    // Logs the twin wrote with its commands taking effect 6 ms after their stamps.
    let delayed = |duty: i16, name: &str| {
        let mut c = synthetic(&seed, duty, name);
        let opts = PieceOptions { detached: true, engine: Engine::Analytic, latency_s: Some(0.006) };
        c.trace.x_m = replay_pieces(&c.trace, &seed, Cut::Segments { on_command: false }, None, opts).unwrap().series.x_true;
        c
    };
    let cases = vec![delayed(40, "d40"), delayed(-60, "d-60")];
    let fit = replay::identify::parse_fit("motor.torque_constant_n_m_a,latency").unwrap();
    assert_eq!(fit, vec!["motor.torque_constant_n_m_a", replay::identify::LATENCY_KEY]);
    let mut opts = IdentifyOptions::new(fit);
    opts.cross_validate = false;
    let r = identify(&cases, &Rig::seed(), &opts).unwrap();
    let lat = r.params.iter().find(|p| p.key == replay::identify::LATENCY_KEY).unwrap();
    assert!((lat.value / 0.006 - 1.0).abs() < 0.02, "latency {} s, truth 0.006 s", lat.value);
    let (kt0, _) = seed.nominal_and_tol("motor.torque_constant_n_m_a").unwrap();
    let kt = r.params.iter().find(|p| p.key == "motor.torque_constant_n_m_a").unwrap().value;
    assert!((kt / kt0 - 1.0).abs() < 0.002, "torque constant {kt} against {kt0}");
    // The latency is the logs', not the rig's.
    let rig = rig_with(&seed, &[replay::identify::LATENCY_KEY], &[0.006]).unwrap();
    assert_eq!(rig.fingerprint(), seed.fingerprint());
    assert_eq!(replay::identify::latency_in(&[replay::identify::LATENCY_KEY], &[0.006]), Some(0.006));
}
