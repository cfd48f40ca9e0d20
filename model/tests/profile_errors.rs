//! rig.toml errors: each edit of the seed profile must be rejected with the
//! file, the key, the line and column, and what was expected.

use std::path::Path;

use model::error::{ModelError, TextPos};
use model::profile::HardwareProfile;
use model::rig::{RigOrigin, SEED_PROFILE, SEED_URDF};
use model::Rig;

const FILE: &str = "rigs/test/rig.toml";

/// The seed profile with the one occurrence of `from` replaced by `to`.
fn edit(from: &str, to: &str) -> String {
    assert_eq!(SEED_PROFILE.matches(from).count(), 1, "expected exactly one {from:?} in the seed profile");
    SEED_PROFILE.replacen(from, to, 1)
}

/// 1-based position of the last `sub` inside the one fragment `context` of `text`.
fn pos_in(text: &str, context: &str, sub: &str) -> TextPos {
    assert_eq!(text.matches(context).count(), 1, "expected exactly one {context:?} in the edited text");
    let at = text.find(context).unwrap() + context.rfind(sub).unwrap_or_else(|| panic!("{sub:?} not in {context:?}"));
    let line = text[..at].matches('\n').count() + 1;
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    TextPos { line, column: text[line_start..at].chars().count() + 1 }
}

fn fail(text: &str) -> ModelError {
    match HardwareProfile::parse(Path::new(FILE), text) {
        Ok(_) => panic!("the edited profile should be rejected"),
        Err(e) => e,
    }
}

/// Variant, key, position; the message shows `file:line:column`, the key
/// and what was expected, plus any fragments in `has`.
#[track_caller]
fn check(e: &ModelError, key: &str, pos: TextPos, has: &[&str]) {
    let ModelError::Profile { file, pos: p, key: k, message } = e else {
        panic!("expected ModelError::Profile, got {e:?}");
    };
    assert_eq!(file, Path::new(FILE));
    assert_eq!(k, key, "key of {e}");
    assert_eq!(*p, Some(pos), "position of {e}");
    assert!(message.contains("expected"), "should say what was expected: {message}");
    let s = e.to_string();
    assert!(s.starts_with(&format!("{FILE}:{}:{}: ", pos.line, pos.column)), "{s}");
    if !key.is_empty() {
        assert!(s.contains(&format!("`{key}`")), "{s}");
    }
    for h in has {
        assert!(s.contains(h), "{s:?} should contain {h:?}");
    }
}

#[test]
fn the_seed_profile_parses() {
    let p = HardwareProfile::parse(Path::new(FILE), SEED_PROFILE).expect("the seed profile is valid");
    assert_eq!(p.id, "seed");
}

#[test]
fn missing_field_in_a_table() {
    let line = "resistance_ohm = { value = 6.01059, tol = 0.6, source = \"identified\", note = \"from c with the assumed rotor inertia\" }\n";
    let text = edit(line, "");
    let e = fail(&text);
    // Reported at the table that lacks it.
    check(&e, "motor", pos_in(&text, "[motor]\n", "[motor]"), &["missing field `resistance_ohm`", "`motor.resistance_ohm`"]);
}

#[test]
fn missing_field_in_a_parameter() {
    let text = edit(r#"voltage_v = { value = 24.0, tol = 0.5, source = "published" }"#, r#"voltage_v = { value = 24.0, source = "published" }"#);
    let e = fail(&text);
    check(&e, "supply.voltage_v", pos_in(&text, r#"voltage_v = { value = 24.0, source"#, "{"), &["missing field `tol`", "`supply.voltage_v.tol`"]);
}

#[test]
fn missing_top_level_table_and_key() {
    let text = edit("[supply]\nvoltage_v = { value = 24.0, tol = 0.5, source = \"published\" }\n", "");
    let e = fail(&text);
    check(&e, "", TextPos { line: 1, column: 1 }, &["missing field `supply`"]);
    let text = edit("urdf = \"cartpole.urdf\"\n", "");
    let e = fail(&text);
    check(&e, "", TextPos { line: 1, column: 1 }, &["missing field `urdf`"]);
}

#[test]
fn unknown_field_in_a_table() {
    let text = edit("[supply]\n", "[supply]\nbogus = 1\n");
    let e = fail(&text);
    check(&e, "supply", pos_in(&text, "bogus = 1", "bogus"), &["unknown field `bogus`", "`voltage_v`"]);

    let text = edit("[safety]\n", "[safety]\nkill_margin = { value = 0.1, tol = 0.0, source = \"published\" }\n");
    let e = fail(&text);
    check(&e, "safety", pos_in(&text, "kill_margin = {", "kill_margin"), &["unknown field `kill_margin`", "`kill_margin_m`"]);
}

#[test]
fn unknown_field_in_a_parameter() {
    let text = edit(r#"voltage_v = { value = 24.0, tol = 0.5, source = "published" }"#, r#"voltage_v = { value = 24.0, tol = 0.5, source = "published", unit = "V" }"#);
    let e = fail(&text);
    check(&e, "supply.voltage_v", pos_in(&text, r#"unit = "V""#, "unit"), &["unknown field `unit`", "`value`, `tol`, `source`, `note`"]);

    let text = edit(r#"cart_mass_kg = { tol = 0.005, source = "published" }"#, r#"cart_mass_kg = { value = 0.1, tol = 0.005, source = "published" }"#);
    let e = fail(&text);
    check(&e, "urdf_tolerances.cart_mass_kg", pos_in(&text, "cart_mass_kg = { value = 0.1", "value"), &["unknown field `value`"]);
}

#[test]
fn bad_source() {
    let text = edit(r#"voltage_v = { value = 24.0, tol = 0.5, source = "published" }"#, r#"voltage_v = { value = 24.0, tol = 0.5, source = "guessed" }"#);
    let e = fail(&text);
    check(&e, "supply.voltage_v.source", pos_in(&text, r#"source = "guessed""#, "\"guessed\""), &["unknown variant `guessed`", "`published`, `identified`, `assumed`"]);
}

#[test]
fn bad_decoding_and_wrong_type() {
    let text = edit("decoding = \"x2-channel-a\"\ncounts_increase_toward_positive_x", "decoding = \"x3\"\ncounts_increase_toward_positive_x");
    let e = fail(&text);
    check(&e, "cart_encoder.decoding", pos_in(&text, "decoding = \"x3\"", "\"x3\""), &["unknown variant `x3`", "`x4`"]);

    let text = edit("direction_low_is_positive_x = true", "direction_low_is_positive_x = 1");
    let e = fail(&text);
    check(&e, "driver.direction_low_is_positive_x", pos_in(&text, "direction_low_is_positive_x = 1", "1"), &["expected a boolean"]);
}

#[test]
fn toml_syntax_errors() {
    // A missing comma between two keys of an inline table.
    let text = edit(r#"voltage_v = { value = 24.0, tol = 0.5, source = "published" }"#, r#"voltage_v = { value = 24.0, tol = 0.5 source = "published" }"#);
    let e = fail(&text);
    check(&e, "", pos_in(&text, r#"0.5 source = "published" }"#, "="), &["expected `,`"]);

    // The same key twice in a table.
    let text = edit("[supply]\n", "[supply]\nvoltage_v = { value = 12.0, tol = 0.5, source = \"published\" }\n");
    let e = fail(&text);
    let ModelError::Profile { pos: Some(p), .. } = &e else { panic!("{e:?}") };
    assert_eq!(p.line, pos_in(&text, "voltage_v = { value = 24.0", "v").line, "the second definition: {e}");
    assert!(e.to_string().contains(FILE) && e.to_string().contains("duplicate"), "{e}");
}

#[test]
fn wrong_schema() {
    let text = edit("schema = 1\n", "schema = 2\n");
    let e = fail(&text);
    check(&e, "schema", pos_in(&text, "schema = 2", "2"), &["schema = 2", "expected 1"]);
}

#[test]
fn negative_resistance() {
    let text = edit("resistance_ohm = { value = 6.01059,", "resistance_ohm = { value = -6.01059,");
    let e = fail(&text);
    check(&e, "motor.resistance_ohm", pos_in(&text, "value = -6.01059", "-6.01059"), &["value = -6.01059", "expected a value > 0"]);
}

#[test]
fn tolerance_reaching_zero_for_a_positive_quantity() {
    for tol in ["0.00965", "0.01"] {
        let text = edit("pulley_radius_m = { value = 0.00965, tol = 0.0001,", &format!("pulley_radius_m = {{ value = 0.00965, tol = {tol},"));
        let e = fail(&text);
        check(&e, "transmission.pulley_radius_m", pos_in(&text, &format!("value = 0.00965, tol = {tol},"), tol), &["expected tol < value"]);
    }
    // A negative tolerance is wrong anywhere, also in [urdf_tolerances].
    let text = edit("cart_mass_kg = { tol = 0.005,", "cart_mass_kg = { tol = -0.005,");
    let e = fail(&text);
    check(&e, "urdf_tolerances.cart_mass_kg", pos_in(&text, "tol = -0.005", "-0.005"), &["expected a tolerance ≥ 0"]);
}

#[test]
fn non_finite_value() {
    let text = edit("frequency_hz = { value = 490.0,", "frequency_hz = { value = nan,");
    let e = fail(&text);
    check(&e, "pwm.frequency_hz", pos_in(&text, "value = nan", "nan"), &["expected a finite number"]);
}

#[test]
fn non_integer_counts() {
    let text = edit("counts_per_rev = { value = 1024, tol = 0, source = \"published\" }\ndecoding = \"x2-channel-a\"\ncounts_increase_toward_positive_x",
        "counts_per_rev = { value = 1024.5, tol = 0, source = \"published\" }\ndecoding = \"x2-channel-a\"\ncounts_increase_toward_positive_x");
    let e = fail(&text);
    check(&e, "cart_encoder.counts_per_rev", pos_in(&text, "value = 1024.5", "1024.5"), &["value = 1024.5", "expected a whole number ≥ 1"]);

    // A whole-number setting with a tolerance.
    let text = edit("still_samples = { value = 20, tol = 0,", "still_samples = { value = 20, tol = 2,");
    let e = fail(&text);
    check(&e, "safety.still_samples", pos_in(&text, "value = 20, tol = 2,", "2"), &["expected 0 for a whole-number setting"]);
}

#[test]
fn duty_cap_above_resolution() {
    let text = edit("duty_cap_counts = { value = 100,", "duty_cap_counts = { value = 300,");
    let e = fail(&text);
    check(&e, "pwm.duty_cap_counts", pos_in(&text, "value = 300", "300"), &["expected at most pwm.resolution_counts = 255"]);
}

#[test]
fn counts_per_rev_inconsistent_with_pulses_and_decoding() {
    let from = "[pendulum_encoder]\npulses_per_rev = { value = 512, tol = 0, source = \"published\" }\ncounts_per_rev = { value = 1024,";
    let text = edit(from, &from.replace("value = 1024,", "value = 2048,"));
    let e = fail(&text);
    check(&e, "pendulum_encoder.counts_per_rev", pos_in(&text, "value = 2048", "2048"), &["value = 2048", "expected pulses_per_rev × counts per pulse of the decoding = 1024"]);

    // x4 decoding of 512 pulses makes 2048 counts, not the 1024 written.
    let text = edit("decoding = \"x2-channel-a\"\ncounts_increase_with_theta", "decoding = \"x4\"\ncounts_increase_with_theta");
    let e = fail(&text);
    let counts_line = "[pendulum_encoder]\npulses_per_rev = { value = 512, tol = 0, source = \"published\" }\ncounts_per_rev = { value = 1024";
    check(&e, "pendulum_encoder.counts_per_rev", pos_in(&text, counts_line, "1024"), &["= 2048"]);
}

#[test]
fn latency_above_period() {
    let text = edit("latency_s = { value = 0.0005,", "latency_s = { value = 0.003,");
    let e = fail(&text);
    check(&e, "control.latency_s", pos_in(&text, "value = 0.003", "0.003"), &["expected at most control.period_s = 0.002"]);
}

#[test]
fn cart_wider_than_the_track() {
    let text = edit("cart_width_m = { value = 0.035,", "cart_width_m = { value = 1.5,");
    let e = fail(&text);
    check(&e, "track.cart_width_m", pos_in(&text, "value = 1.5", "1.5"), &["expected less than track.length_m = 0.96"]);
}

#[test]
fn urdf_travel_disagrees_with_the_track() {
    let text = edit("length_m = { value = 0.96,", "length_m = { value = 1.0,");
    let profile = Path::new("rigs/x/rig.toml");
    let urdf = Path::new("rigs/x/cartpole.urdf");
    let e = Rig::from_texts(RigOrigin::Embedded, profile, &text, urdf, SEED_URDF).unwrap_err();
    let ModelError::Inconsistent { file, .. } = &e else { panic!("expected Inconsistent, got {e:?}") };
    assert_eq!(file, profile);
    let s = e.to_string();
    // (1.0 − 0.035) / 2 = 0.4825 against the URDF's ±0.4625.
    for h in ["rigs/x/rig.toml", "rigs/x/cartpole.urdf", "track.length_m", "±0.4825", "±0.4625", "'cart_slider'", "expected them to agree"] {
        assert!(s.contains(h), "{s:?} should contain {h:?}");
    }

    // A limit switch beyond the end of travel.
    let text = edit("position_m = { value = 0.4625,", "position_m = { value = 0.5,");
    let e = Rig::from_texts(RigOrigin::Embedded, profile, &text, urdf, SEED_URDF).unwrap_err();
    assert!(matches!(&e, ModelError::Inconsistent { file, .. } if file == profile), "{e:?}");
    let s = e.to_string();
    assert!(s.contains("limit_switch.position_m = 0.5") && s.contains("expected it within the travel"), "{s}");

    // And the unedited texts agree.
    Rig::from_texts(RigOrigin::Embedded, profile, SEED_PROFILE, urdf, SEED_URDF).expect("the seed rig loads");
}

/// The seed profile with `[measured]` edited, loaded as a whole rig (the
/// checks against the URDF's values need both files).
fn rig_fail(text: &str) -> ModelError {
    match Rig::from_texts(RigOrigin::Embedded, Path::new(FILE), text, Path::new("rigs/test/cartpole.urdf"), SEED_URDF) {
        Ok(_) => panic!("the edited profile should be rejected"),
        Err(e) => e,
    }
}

/// The seed profile with its `[measured]` table replaced by `table` (the
/// seed's own is the identification's, with standard errors).
fn with_measured(table: &str) -> String {
    let at = SEED_PROFILE.find("\n[measured]").expect("the seed profile has [measured]");
    format!("{}\n{table}\n", &SEED_PROFILE[..at])
}

const HAND: &str = "[measured]\nsource = \"by hand\"\n";

#[test]
fn a_measured_value_outside_its_tolerance_is_refused_at_its_place() {
    // Kt's tolerance is ±0.0005 about 0.00979762.
    let text = with_measured(&format!("{HAND}values = {{ \"motor.torque_constant_n_m_a\" = 0.0090 }}"));
    let e = rig_fail(&text);
    check(&e, "measured.values.motor.torque_constant_n_m_a", pos_in(&text, "\"motor.torque_constant_n_m_a\" = 0.0090", "0.0090"), &["within the tolerance", "0.00979762 ± 0.0005"]);
}

#[test]
fn a_measured_mechanical_value_is_checked_against_the_urdf_and_its_tolerance() {
    // The URDF's Coulomb level is 0.06 N with ±0.04 from [urdf_tolerances].
    let text = with_measured(&format!("{HAND}values = {{ cart_coulomb_n = 0.11 }}"));
    let e = rig_fail(&text);
    check(&e, "measured.values.cart_coulomb_n", pos_in(&text, "cart_coulomb_n = 0.11", "0.11"), &["0.06 ± 0.04"]);
}

#[test]
fn an_identified_value_carries_its_own_uncertainty_and_may_leave_the_tolerance() {
    // The same 0.11 N with a standard error: an identification that found
    // the builder's tolerance too narrow; the campaign samples around it.
    let text = with_measured(&format!("{HAND}values = {{ cart_coulomb_n = 0.11 }}\nstandard_errors = {{ cart_coulomb_n = 0.01 }}"));
    let rig = Rig::from_texts(RigOrigin::Embedded, Path::new(FILE), &text, Path::new("rigs/test/cartpole.urdf"), SEED_URDF).expect("loads");
    let sp = rig.identified_spread().expect("one identified value");
    assert_eq!((sp.keys.as_slice(), sp.values.as_slice(), sp.sigmas.as_slice()), (&["cart_coulomb_n".to_string()][..], &[0.11][..], &[0.01][..]));
}

#[test]
fn a_correlation_must_pair_identified_keys_and_lie_within_one() {
    let base = format!("{HAND}values = {{ cart_coulomb_n = 0.07, \"motor.resistance_ohm\" = 5.9 }}\nstandard_errors = {{ cart_coulomb_n = 0.01, \"motor.resistance_ohm\" = 0.1 }}\n");
    let text = format!("{}correlations = {{ cart_coulomb_n = {{ \"motor.resistance_ohm\" = 1.5 }} }}", with_measured(&base));
    let e = rig_fail(&text);
    check(&e, "measured.correlations.cart_coulomb_n.motor.resistance_ohm", pos_in(&text, "\"motor.resistance_ohm\" = 1.5", "1.5"), &["within [-1, 1]"]);
    let text = format!("{}correlations = {{ cart_coulomb_n = {{ cart_viscous_n_s_m = 0.5 }} }}", with_measured(&base));
    let e = rig_fail(&text);
    check(&e, "measured.correlations.cart_coulomb_n.cart_viscous_n_s_m", pos_in(&text, "cart_viscous_n_s_m = 0.5", "0.5"), &["both have a standard error"]);
    let text = format!("{}correlations = {{ cart_coulomb_n = {{ \"motor.resistance_ohm\" = -0.9 }} }}", with_measured(&base));
    let rig = Rig::from_texts(RigOrigin::Embedded, Path::new(FILE), &text, Path::new("rigs/test/cartpole.urdf"), SEED_URDF).expect("loads");
    let sp = rig.identified_spread().unwrap();
    assert_eq!(sp.correlation, vec![vec![1.0, -0.9], vec![-0.9, 1.0]]);
}

#[test]
fn an_unknown_measured_parameter_is_refused_with_the_known_ones() {
    let text = with_measured(&format!("{HAND}values = {{ cart_friction = 0.054 }}"));
    let e = rig_fail(&text);
    check(&e, "measured.values.cart_friction", pos_in(&text, "cart_friction = 0.054", "0.054"), &["unknown parameter", "cart_coulomb_n", "motor.resistance_ohm"]);
}

#[test]
fn the_measured_plant_differs_from_the_written_rig_only_in_the_measured_values() {
    let rig = Rig::seed();
    let plant = rig.as_measured().unwrap();
    let (_, values) = rig.measured_values().expect("the seed rig has [measured]");
    assert_eq!(values.len(), 4);
    for (key, v) in values {
        assert_eq!(plant.nominal_and_tol(key).unwrap().0, v, "{key}");
        assert_ne!(rig.nominal_and_tol(key).unwrap().0, v, "{key}: a measured value equal to the written one says nothing");
    }
    // Everything the controller is built from stays: the identified model.
    let a = rig.actuator_model().unwrap();
    assert!((a.c_m_s2_per_v - 6.50454).abs() < 1e-4 && (a.d_per_s + 33.0202).abs() < 1e-3, "{a:?}");
    assert_eq!(plant.measured_values(), None, "as_measured is applied once");
    assert_eq!(plant.mechanics.cart_mass_kg, rig.mechanics.cart_mass_kg);
}
