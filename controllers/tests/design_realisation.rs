//! Rig + design + realisation → what is flashed: one resolution, the
//! arithmetic and the must-fail faults chosen outside the gains file.

use std::path::{Path, PathBuf};

use controllers::Arithmetic;
use controllers::design::realisation::{Mutation, STEP_ROOM_US};
use controllers::design::{GainsChoice, GainsFile, GainsFileError, Realisation, controller_config, resolve_gains, resolve_realisation};
use controllers::firmware::{GainsHash, StartMode};
use model::Rig;

fn rigs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../model/rigs")
}

fn seed_gains(file: &str) -> controllers::design::ResolvedGains {
    let rig = Rig::seed();
    let path = rigs_dir().join("seed").join(file);
    resolve_gains(&rig, &[GainsChoice::File(Some(&path))]).unwrap()
}

#[test]
fn every_shipped_gains_file_is_a_design_without_realisation_keys() {
    let mut files = 0;
    for rig in std::fs::read_dir(rigs_dir()).unwrap() {
        let rig = rig.unwrap().path();
        for entry in std::fs::read_dir(&rig).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if !(name.starts_with("gains") && name.ends_with(".toml")) {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            GainsFile::from_toml_str(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
            files += 1;
        }
    }
    assert!(files >= 10, "{files} gains files");
}

#[test]
fn a_gains_file_naming_the_arithmetic_is_refused_at_the_key_saying_where_it_went() {
    let path = rigs_dir().join("seed/gains-quiet.toml");
    let text = format!("{}\n[balance]\narithmetic = \"integer\"\n", std::fs::read_to_string(&path).unwrap());
    let line = text.lines().position(|l| l.starts_with("arithmetic")).unwrap() + 1;
    match GainsFile::from_toml_str(&text, "g.toml").unwrap_err() {
        GainsFileError::Invalid { file, key, line: Some(l), message, .. } => {
            assert_eq!((file.as_str(), key.as_str(), l), ("g.toml", "balance.arithmetic", line));
            assert!(message.contains("FIRMWARE_ARITHMETIC=integer") && message.contains("[controller]"), "{message}");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn the_seed_resolves_to_the_rigs_loop_and_the_constants_of_its_design() {
    let rig = Rig::seed();
    let gains = seed_gains("gains.toml");
    let r = resolve_realisation(&rig, &gains, &Realisation::FLASHED).unwrap();
    assert_eq!((r.period_s, r.latency_s), (0.002, 0.0005));
    let plain = controller_config(&rig, gains.k, 0.002, controllers::design::EstimatorChoice::BackwardDifference).unwrap();
    assert_eq!(r.config, plain);
    assert_eq!(r.gains_hash, GainsHash::of_config(&plain));
    assert!(r.notes.is_empty(), "{:?}", r.notes);
}

#[test]
fn the_realisation_chooses_the_arithmetic_the_start_and_the_lead() {
    let rig = Rig::seed();
    let quiet = seed_gains("gains-quiet.toml");
    let float = resolve_realisation(&rig, &quiet, &Realisation::FLASHED).unwrap();
    let integer = resolve_realisation(&rig, &quiet, &Realisation { arithmetic: Arithmetic::Integer, ..Realisation::FLASHED }).unwrap();
    assert_eq!(integer.config.balance.arithmetic, Arithmetic::Integer);
    assert_ne!(integer.gains_hash, float.gains_hash, "the header tells the two laws apart");
    // Everything but the arithmetic is the same design.
    let mut as_float = integer.config;
    as_float.balance.arithmetic = Arithmetic::Float;
    assert_eq!(as_float, float.config);

    let swing = seed_gains("gains-swingup.toml");
    let s = resolve_realisation(&rig, &swing, &Realisation { start: StartMode::SwingUp, ..Realisation::FLASHED }).unwrap();
    assert!(s.config.swing_up.is_some());
    assert!((s.latency_s - 0.0007).abs() < 1e-12, "the swing-up's longer lead: {}", s.latency_s);
    let e = resolve_realisation(&rig, &quiet, &Realisation { start: StartMode::SwingUp, ..Realisation::FLASHED }).unwrap_err();
    assert!(e.contains("[swing_up]"), "{e}");

    let fixed = resolve_realisation(&rig, &quiet, &Realisation { lead_us: Some(STEP_ROOM_US + 100), ..Realisation::FLASHED }).unwrap();
    assert!((fixed.latency_s - 0.0005).abs() < 1e-12);

    // A 1 kHz design runs a 1 kHz loop, and says so.
    let fast = resolve_realisation(&rig, &seed_gains("gains-quiet-1khz.toml"), &Realisation::FLASHED).unwrap();
    assert_eq!(fast.period_s, 0.001);
    assert!(fast.notes.iter().any(|n| n.contains("0.001 s period")), "{:?}", fast.notes);
}

#[test]
fn a_design_the_integer_law_cannot_hold_is_refused_with_the_reason() {
    let rig = Rig::seed();
    let observer = seed_gains("gains-quiet-observer.toml");
    let e = resolve_realisation(&rig, &observer, &Realisation { arithmetic: Arithmetic::Integer, ..Realisation::FLASHED }).unwrap_err();
    assert!(e.contains("gains-quiet-observer.toml") && e.contains("no Kalman filter"), "{e}");
}

#[test]
fn mutations_put_their_fault_into_the_design_and_name_it() {
    let base = seed_gains("gains-swingup.toml");
    let mut negated = base.clone();
    Mutation::parse("negate-k").unwrap().apply(&mut negated).unwrap();
    assert_eq!(negated.k, base.k.map(|v| -v));
    assert!(negated.source.ends_with("(negate-k)"), "{}", negated.source);
    let mut flipped = base.clone();
    Mutation::FlipEnergyGain.apply(&mut flipped).unwrap();
    let (b, f) = (base.swing_up.unwrap(), flipped.swing_up.unwrap());
    assert_eq!(f.energy_gain_m_s, -b.energy_gain_m_s);
    let mut low = base.clone();
    Mutation::LowEnergyTarget.apply(&mut low).unwrap();
    assert!((low.swing_up.unwrap().energy_target - 0.7 * b.energy_target).abs() < 1e-12);
    // A swing-up fault needs a swing-up.
    let mut plain = seed_gains("gains.toml");
    assert!(Mutation::FlipEnergyGain.apply(&mut plain).unwrap_err().contains("[swing_up]"));
    assert!(Mutation::parse("half-k").unwrap_err().contains("negate-k, flip-energy-gain, low-energy-target"));
}
