//! The gains file: round trip, and errors that name the file, line and column.

use controllers::design::{GainsFile, GainsFileError, Method, RigStamp, sampled_data_lqr};
use nalgebra::DMatrix;

fn identity_rows() -> Vec<Vec<f64>> {
    (0..4)
        .map(|i| (0..4).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect()
}

fn sample() -> GainsFile {
    GainsFile {
        k: [
            9.35776604068786,
            2.0523757232793485,
            -0.9687949709740215,
            -1.5688420634463065,
        ],
        method: Method::Sampled,
        period_s: Some(0.002),
        q: identity_rows(),
        r: 1.0,
        designed_with: "controllers::design 0.1.0".to_string(),
        rig: RigStamp {
            id: "seed".to_string(),
            fingerprint: "00ff3a9c".to_string(),
            cart_mass_kg: 0.103,
            pendulum_mass_kg: 0.066,
            com_distance_m: 0.43,
            inertia_com_kg_m2: 0.0,
            gravity_m_s2: 9.8,
        },
        swing_up: None,
        balance: Default::default(),
    }
}

fn swing_up() -> controllers::design::SwingUpParams {
    controllers::design::SwingUpParams {
        energy_target: 2.064,
        energy_gain_m_s: 2.598,
        pump_speed_m_s: 0.4847,
        cart_band_m: 0.1505,
        cart_gain_per_s: 0.9323,
        wall_gain_per_s: 22.59,
        speed_loop_per_s: 19.65,
        catch_window_rad: 0.3513,
        catch_energy_band: 0.5284,
        catch_grace_s: 1.0,
        max_duty: 100.0,
    }
}

#[test]
fn a_swing_up_table_round_trips_and_a_bad_value_is_placed() {
    let g = GainsFile { swing_up: Some(swing_up()), ..sample() };
    let text = g.to_toml_string().unwrap();
    assert!(text.contains("[swing_up]"), "{text}");
    assert_eq!(GainsFile::from_toml_str(&text, "g.toml").unwrap(), g);
    // Without the table the file is as before (no empty table written).
    assert!(!sample().to_toml_string().unwrap().contains("swing_up"));
    // A target above 4 units of m·g·l, a zero gain, a negative band: each
    // named with its line and column.
    for (key, bad) in [("energy_target", "5.0"), ("energy_gain_m_s", "0.0"), ("cart_band_m", "-0.1"), ("catch_window_rad", "2.0"), ("max_duty", "99.5")] {
        let edited: String = text
            .lines()
            .map(|l| if l.starts_with(&format!("{key} = ")) { format!("{key} = {bad}\n") } else { format!("{l}\n") })
            .collect();
        let e = GainsFile::from_toml_str(&edited, "g.toml").unwrap_err().to_string();
        let line = edited.lines().position(|l| l.starts_with(&format!("{key} = "))).unwrap() + 1;
        assert!(e.starts_with(&format!("g.toml:{line}:1: invalid `swing_up.{key}`")), "{key}: {e}");
    }
    // A negative gain is a sign to validate, not a number to refuse.
    let flipped = GainsFile { swing_up: Some(controllers::design::SwingUpParams { energy_gain_m_s: -2.598, ..swing_up() }), ..sample() };
    assert!(GainsFile::from_toml_str(&flipped.to_toml_string().unwrap(), "g.toml").is_ok());
}

#[test]
fn round_trip_is_exact() {
    let g = sample();
    let text = g.to_toml_string().unwrap();
    println!("{text}");
    assert!(text.contains("method = \"sampled\""), "{text}");
    assert!(text.contains("[rig]"), "{text}");
    let back = GainsFile::from_toml_str(&text, "gains.toml").unwrap();
    assert_eq!(back, g);
    // Bit-exact floats.
    for (a, b) in back.k.iter().zip(&g.k) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

#[test]
fn round_trip_of_a_designed_gain() {
    let (m1, m2, l, grav) = (0.103, 0.066, 0.43, 9.8);
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        grav * (m1 + m2) / (l * m1), 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        grav * m2 / m1, 0.0, 0.0, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 1.0 / (l * m1), 0.0, 1.0 / m1]);
    let d = sampled_data_lqr(
        &a,
        &b,
        &DMatrix::identity(4, 4),
        &DMatrix::from_element(1, 1, 1.0),
        0.002,
    )
    .unwrap();
    let mut g = sample();
    g.k = [d.k[(0, 0)], d.k[(0, 1)], d.k[(0, 2)], d.k[(0, 3)]];
    let back = GainsFile::from_toml_str(&g.to_toml_string().unwrap(), "designed.toml").unwrap();
    assert_eq!(back.k, g.k);
}

#[test]
fn continuous_needs_no_period() {
    let mut g = sample();
    g.method = Method::Continuous;
    g.period_s = None;
    let text = g.to_toml_string().unwrap();
    assert!(!text.contains("period_s"), "{text}");
    assert!(text.contains("method = \"continuous\""));
    assert_eq!(GainsFile::from_toml_str(&text, "c.toml").unwrap(), g);
}

#[test]
fn method_names_are_lowercase() {
    for (m, name) in [
        (Method::Continuous, "continuous"),
        (Method::Discrete, "discrete"),
        (Method::Sampled, "sampled"),
    ] {
        let mut g = sample();
        g.method = m;
        let text = g.to_toml_string().unwrap();
        assert!(text.contains(&format!("method = \"{name}\"")), "{text}");
        assert_eq!(m.name(), name);
    }
    let text = sample()
        .to_toml_string()
        .unwrap()
        .replace("\"sampled\"", "\"Sampled\"");
    let err = GainsFile::from_toml_str(&text, "m.toml").unwrap_err();
    assert!(err.to_string().contains("m.toml:"), "{err}");
}

/// The 1-based line on which `needle` first appears.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn unknown_field_names_file_and_line() {
    let text = sample().to_toml_string().unwrap();
    let text = text.replacen("r = 1.0\n", "r = 1.0\ngain_typo = 3.0\n", 1);
    let line = line_of(&text, "gain_typo");
    let err = GainsFile::from_toml_str(&text, "rigs/seed/gains.toml").unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    match &err {
        GainsFileError::Parse {
            file,
            line: l,
            column,
            message,
        } => {
            assert_eq!(file, "rigs/seed/gains.toml");
            assert_eq!(*l, Some(line));
            assert_eq!(*column, Some(1));
            assert!(message.contains("unknown field `gain_typo`"), "{message}");
        }
        other => panic!("wrong variant {other:?}"),
    }
    assert!(
        msg.starts_with(&format!("rigs/seed/gains.toml:{line}:1: ")),
        "{msg}"
    );

    // Inside the [rig] table too.
    let text =
        sample()
            .to_toml_string()
            .unwrap()
            .replacen("[rig]\n", "[rig]\ncolour = \"red\"\n", 1);
    let line = line_of(&text, "colour");
    let err = GainsFile::from_toml_str(&text, "g.toml").unwrap_err();
    assert!(
        err.to_string().starts_with(&format!("g.toml:{line}:")),
        "{err}"
    );
    assert!(err.to_string().contains("unknown field `colour`"), "{err}");
}

#[test]
fn missing_field_is_reported() {
    let text = sample().to_toml_string().unwrap();
    let without_r: String = text
        .lines()
        .filter(|l| !l.starts_with("r = "))
        .map(|l| format!("{l}\n"))
        .collect();
    let err = GainsFile::from_toml_str(&without_r, "short.toml").unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, GainsFileError::Parse { .. }), "{err:?}");
    assert!(msg.starts_with("short.toml"), "{msg}");
    assert!(msg.contains("missing field `r`"), "{msg}");

    let without_fp: String = text
        .lines()
        .filter(|l| !l.starts_with("fingerprint"))
        .map(|l| format!("{l}\n"))
        .collect();
    let err = GainsFile::from_toml_str(&without_fp, "short.toml").unwrap_err();
    assert!(
        err.to_string().contains("missing field `fingerprint`"),
        "{err}"
    );
}

#[test]
fn missing_period_for_a_sampled_method_is_refused() {
    for method in ["sampled", "discrete"] {
        let text = sample()
            .to_toml_string()
            .unwrap()
            .replace("\"sampled\"", &format!("\"{method}\""));
        let text: String = text
            .lines()
            .filter(|l| !l.starts_with("period_s"))
            .map(|l| format!("{l}\n"))
            .collect();
        let err = GainsFile::from_toml_str(&text, "p.toml").unwrap_err();
        println!("{err}");
        match &err {
            GainsFileError::Invalid { key, message, .. } => {
                assert_eq!(key, "period_s");
                assert!(message.contains("needs a sample period"), "{message}");
            }
            other => panic!("wrong variant {other:?}"),
        }
        // It points at the method that needs the period.
        let line = line_of(&text, "method = ");
        assert!(
            err.to_string().starts_with(&format!("p.toml:{line}:1: ")),
            "{err}"
        );
    }
}

#[test]
fn bad_period_is_refused_with_its_line() {
    for bad in ["0.0", "-0.002", "nan", "inf"] {
        let text = sample()
            .to_toml_string()
            .unwrap()
            .replace("period_s = 0.002", &format!("period_s = {bad}"));
        let line = line_of(&text, "period_s");
        let err = GainsFile::from_toml_str(&text, "p.toml").unwrap_err();
        println!("{err}");
        assert!(
            matches!(&err, GainsFileError::Invalid { key, .. } if key == "period_s"),
            "{err:?}"
        );
        assert!(
            err.to_string().starts_with(&format!("p.toml:{line}:1: ")),
            "{err}"
        );
    }
    let mut g = sample();
    g.period_s = Some(-1.0);
    assert!(g.to_toml_string().is_err());
}

#[test]
fn non_finite_gain_is_refused() {
    let text = sample().to_toml_string().unwrap();
    let k_line = text
        .lines()
        .find(|l| l.starts_with("k = "))
        .unwrap()
        .to_string();
    for bad in ["nan", "inf", "-inf"] {
        let text = text.replace(&k_line, &format!("k = [1.0, {bad}, 3.0, 4.0]"));
        let line = line_of(&text, "k = ");
        let err = GainsFile::from_toml_str(&text, "k.toml").unwrap_err();
        println!("{err}");
        match &err {
            GainsFileError::Invalid {
                key,
                line: l,
                message,
                ..
            } => {
                assert_eq!(key, "k");
                assert_eq!(*l, Some(line));
                assert!(message.contains("K[1]"), "{message}");
                assert!(message.contains("not finite"), "{message}");
            }
            other => panic!("wrong variant {other:?}"),
        }
    }
    let mut g = sample();
    g.k[3] = f64::NAN;
    assert!(matches!(
        g.to_toml_string().unwrap_err(),
        GainsFileError::Invalid { .. }
    ));
}

#[test]
fn wrong_length_gain_and_bad_values_are_refused() {
    let text = sample().to_toml_string().unwrap();
    let k_line = text
        .lines()
        .find(|l| l.starts_with("k = "))
        .unwrap()
        .to_string();
    let short = text.replace(&k_line, "k = [1.0, 2.0, 3.0]");
    let err = GainsFile::from_toml_str(&short, "k.toml").unwrap_err();
    assert!(
        matches!(err, GainsFileError::Parse { line: Some(_), .. }),
        "{err:?}"
    );

    let mut g = sample();
    g.rig.fingerprint = "xyz".to_string();
    let err = g.to_toml_string().unwrap_err();
    assert!(err.to_string().contains("rig.fingerprint"), "{err}");

    let text = sample()
        .to_toml_string()
        .unwrap()
        .replace("r = 1.0", "r = 0.0");
    let err = GainsFile::from_toml_str(&text, "r.toml").unwrap_err();
    assert!(err.to_string().contains("invalid `r`"), "{err}");

    let text = sample()
        .to_toml_string()
        .unwrap()
        .replace("\"00ff3a9c\"", "\"zz\"");
    let line = line_of(&text, "fingerprint");
    let err = GainsFile::from_toml_str(&text, "f.toml").unwrap_err();
    assert!(
        err.to_string().starts_with(&format!("f.toml:{line}:1: ")),
        "{err}"
    );
}

#[test]
fn not_toml_at_all_names_the_file() {
    let err = GainsFile::from_toml_str("k = [1.0,\n", "broken.toml").unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("broken.toml:"), "{msg}");
    assert!(
        matches!(err, GainsFileError::Parse { line: Some(_), .. }),
        "{err:?}"
    );
}
