//! Overrides make a new rig and leave the original alone.

use model::Rig;

#[test]
fn an_override_changes_a_copy_only() {
    let rig = Rig::seed();
    let heavier = rig.overridden("pendulum_mass_kg", 0.0792).unwrap();
    assert_eq!(heavier.mechanics.pendulum_mass_kg, 0.0792);
    assert_eq!(rig.mechanics.pendulum_mass_kg, 0.066);
    assert_ne!(heavier.fingerprint(), rig.fingerprint());

    let r = rig.overridden("motor.resistance_ohm", 7.0).unwrap();
    assert_eq!(r.hardware.as_ref().unwrap().motor.resistance_ohm.value, 7.0);
    // The identified actuator model follows the motor constants.
    assert!(r.actuator_model().unwrap().c_m_s2_per_v < rig.actuator_model().unwrap().c_m_s2_per_v);

    let g = rig.overridden("gravity_m_s2", 9.81).unwrap();
    assert_eq!(g.gravity_m_s2, 9.81);
    assert_eq!(g.plant().gravity_m_s2, 9.81);
}

#[test]
fn every_listed_hardware_key_can_be_overridden() {
    let rig = Rig::seed();
    let keys: Vec<&str> = rig.hardware.as_ref().unwrap().params().into_iter().map(|(k, _)| k).collect();
    assert!(keys.len() > 30);
    for k in keys {
        // 2 obeys every rule (whole, positive); 1.5 only the non-count ones.
        let rule = model::params::find(k).unwrap().rule;
        let value = if matches!(rule, model::params::Rule::Count | model::params::Rule::WholeNonNegative) { 2.0 } else { 1.5 };
        let r = rig.overridden(k, value).unwrap_or_else(|e| panic!("{k}: {e}"));
        let v = r.hardware.as_ref().unwrap().params().into_iter().find(|(kk, _)| *kk == k).unwrap().1.value;
        assert_eq!(v, value, "{k}");
    }
}

#[test]
fn an_override_obeys_the_rule_its_key_has_in_rig_toml() {
    let rig = Rig::seed();
    for (key, bad, expected) in [
        ("pwm.resolution_counts", 254.5, "a whole number ≥ 1"),
        ("motor.resistance_ohm", 0.0, "a value > 0"),
        ("motor.inductance_h", -1e-4, "a value ≥ 0"),
        ("safety.jog_duty_counts", -1.0, "a whole number ≥ 0"),
        ("limit_switch.position_m", f64::NAN, "a finite number"),
    ] {
        let e = rig.overridden(key, bad).unwrap_err().to_string();
        assert!(e.contains(&format!("override {key} = {bad}: expected {expected}")), "{e}");
    }
    // The table's rows and the profile's parameters are the same keys.
    let listed: Vec<&str> = rig.hardware.as_ref().unwrap().params().into_iter().map(|(k, _)| k).collect();
    let table: Vec<&str> = model::params::PARAMS.iter().filter(|d| !d.is_urdf()).map(|d| d.key).collect();
    assert_eq!(listed, table);
}

#[test]
fn bad_overrides_say_what_was_expected() {
    let rig = Rig::seed();
    let e = rig.overridden("pendulum_mass", 1.0).unwrap_err().to_string();
    assert!(e.contains("unknown parameter") && e.contains("pendulum_mass_kg") && e.contains("motor.resistance_ohm"), "{e}");
    let e = rig.overridden("cart_mass_kg", -1.0).unwrap_err().to_string();
    assert!(e.contains("expected a value > 0"), "{e}");
    let bare = Rig::from_urdf_file(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/seed/cartpole.urdf")), 9.81).unwrap();
    let e = bare.overridden("motor.resistance_ohm", 1.0).unwrap_err().to_string();
    assert!(e.contains("no hardware profile"), "{e}");
}
