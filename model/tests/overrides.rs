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
        let r = rig.overridden(k, 1.5).unwrap_or_else(|e| panic!("{k}: {e}"));
        let v = r.hardware.as_ref().unwrap().params().into_iter().find(|(kk, _)| *kk == k).unwrap().1.value;
        assert_eq!(v, 1.5, "{k}");
    }
}

#[test]
fn bad_overrides_say_what_was_expected() {
    let rig = Rig::seed();
    let e = rig.overridden("pendulum_mass", 1.0).unwrap_err();
    assert!(e.contains("unknown parameter") && e.contains("pendulum_mass_kg") && e.contains("motor.resistance_ohm"), "{e}");
    let e = rig.overridden("cart_mass_kg", -1.0).unwrap_err();
    assert!(e.contains("expected a value > 0"), "{e}");
    let bare = Rig::from_urdf_file(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/seed/cartpole.urdf")), 9.81).unwrap();
    let e = bare.overridden("motor.resistance_ohm", 1.0).unwrap_err();
    assert!(e.contains("no hardware profile"), "{e}");
}
