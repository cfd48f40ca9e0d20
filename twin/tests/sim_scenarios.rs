//! Scenario files: what a bad file is told, what `prepare` refuses, and a
//! scenario that needs nothing but a bare URDF.

use std::path::{Path, PathBuf};

use model::Rig;
use twin::scenario::{Scenario, ScenarioError};
use twin::sim::{self, Observer, Sample};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn parse_err(text: &str) -> ScenarioError {
    let file = Path::new("somewhere/bad.toml");
    let e = Scenario::parse(file, text).expect_err("the scenario must be refused");
    assert_eq!(e.file, file);
    e
}

/// Line and column (1-based) of the first occurrence of `needle` in `text`.
fn pos_of(text: &str, needle: &str) -> (usize, usize) {
    let off = text.find(needle).unwrap_or_else(|| panic!("{needle:?} not in the text"));
    let before = &text[..off];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().unwrap().chars().count() + 1;
    (line, col)
}

fn assert_at(e: &ScenarioError, text: &str, needle: &str) {
    let (line, col) = pos_of(text, needle);
    assert_eq!((e.line, e.column), (Some(line), Some(col)), "{e}");
    let shown = e.to_string();
    assert!(shown.starts_with(&format!("somewhere/bad.toml:{line}:{col}: ")), "{shown}");
}

#[test]
fn an_unknown_key_is_named_with_its_line_and_column() {
    let text = "name = \"x\"\nduration_s = 1.0\n\n[plant]\nactuator = \"motor\"\nfrction = false\n";
    let e = parse_err(text);
    assert_at(&e, text, "frction");
    assert!(e.message.contains("frction"), "{e}");
    // A misspelt criterion is an error too, not a criterion silently unchecked.
    let text = "name = \"x\"\nduration_s = 1.0\n[criteria]\nmax_abs_theta = 0.1\n";
    let e = parse_err(text);
    assert_at(&e, text, "max_abs_theta");
    assert!(e.message.contains("max_abs_theta"), "{e}");
}

#[test]
fn a_value_of_the_wrong_type_is_named_with_its_line_and_column() {
    let text = "name = \"x\"\nduration_s = \"ten\"\n";
    let e = parse_err(text);
    assert_at(&e, text, "\"ten\"");
    let text = "name = \"x\"\nduration_s = 2.0\n[plant]\nfriction = 1\n";
    let e = parse_err(text);
    assert_at(&e, text, "1\n");
    assert!(e.message.contains("bool"), "{e}");
}

#[test]
fn a_bad_enum_value_lists_what_was_expected() {
    let text = "name = \"x\"\nduration_s = 2.0\n[plant]\nfriction = true\nactuator = \"motorr\"\n";
    let e = parse_err(text);
    assert_at(&e, text, "\"motorr\"");
    assert!(e.message.contains("motorr") && e.message.contains("ideal-force") && e.message.contains("motor"), "{e}");
    let text = "name = \"x\"\nduration_s = 2.0\n[controller]\nkind = \"pid\"\n";
    let e = parse_err(text);
    assert_at(&e, text, "\"pid\"");
    assert!(e.message.contains("supervisor"), "{e}");
}

#[test]
fn a_criterion_with_a_negative_limit_is_refused_at_its_line() {
    let text = "name = \"x\"\nduration_s = 2.0\n[criteria]\nmust_not_be_killed = true\nmax_abs_x_m = 0.3\nmax_abs_theta_rad = -0.1\n";
    let e = parse_err(text);
    assert_at(&e, text, "max_abs_theta_rad");
    assert!(e.message.contains("criteria.max_abs_theta_rad") && e.message.contains("positive"), "{e}");
}

#[test]
fn must_be_killed_with_an_unknown_reason_lists_the_reasons() {
    let text = "name = \"x\"\nduration_s = 2.0\n\n[criteria]\nmust_be_killed = \"falling\"\n";
    let e = parse_err(text);
    assert_at(&e, text, "must_be_killed");
    for r in ["falling", "limit_switch", "track_end", "angle"] {
        assert!(e.message.contains(r), "{e}");
    }
}

#[test]
fn the_supervisor_with_ideal_sensors_is_refused_at_the_sensors_kind() {
    // Both tables have a `kind`: the error must point at the sensors' one.
    let text = "name = \"x\"\nduration_s = 2.0\n[controller]\nkind = \"supervisor\"\n[sensors]\nkind = \"ideal\"\n";
    let e = parse_err(text);
    assert_eq!((e.line, e.column), (Some(6), Some(1)), "{e}");
    assert!(e.message.contains("sensors.kind") && e.message.contains("encoders"), "{e}");
}

#[test]
fn every_scenario_in_the_suite_parses() {
    let mut n = 0;
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 14, "{n} scenarios");
}

fn bare_urdf() -> Rig {
    Rig::from_urdf_file(&repo().join("model/rigs/seed/cartpole.urdf"), model::rig::STANDARD_GRAVITY_M_S2).expect("the seed URDF loads")
}

#[test]
fn a_motor_scenario_on_a_bare_urdf_says_it_needs_the_hardware_profile() {
    let rig = bare_urdf();
    assert!(rig.hardware.is_none());
    let path = Path::new("motor-on-urdf.toml");
    let sc = Scenario::parse(path, "name = \"m\"\nduration_s = 1.0\n[plant]\nactuator = \"motor\"\n[controller]\nkind = \"lqr\"\nk = [1.0, 1.0, 1.0, 1.0]\n[sensors]\nkind = \"ideal\"\n").unwrap();
    let e = sim::prepare(&sc, path, &rig, None).expect_err("a motor needs the hardware profile");
    assert!(e.contains("motor-on-urdf.toml") && e.contains("actuator = \"motor\"") && e.contains("hardware profile"), "{e}");
    // Encoders need it too.
    let sc = Scenario::parse(path, "name = \"m\"\nduration_s = 1.0\n[plant]\nactuator = \"ideal-force\"\n[controller]\nk = [1.0, 1.0, 1.0, 1.0]\n").unwrap();
    let e = sim::prepare(&sc, path, &rig, None).expect_err("encoders need the hardware profile");
    assert!(e.contains("encoders") && e.contains("hardware profile"), "{e}");
    // And an LQR without any gains on a bare URDF says where gains come from.
    let sc = Scenario::parse(path, "name = \"m\"\nduration_s = 1.0\n[plant]\nactuator = \"ideal-force\"\n[sensors]\nkind = \"ideal\"\n").unwrap();
    let e = sim::prepare(&sc, path, &rig, None).expect_err("no gains anywhere");
    assert!(e.contains("needs gains") && e.contains("--gains"), "{e}");
}

#[test]
fn a_period_off_the_physics_grid_is_refused_with_a_clear_message() {
    let path = Path::new("off-grid.toml");
    let sc = Scenario::parse(path, "name = \"g\"\nduration_s = 1.0\n[plant]\nphysics_dt_s = 0.001\n[controller]\nperiod_s = 0.0025\n").unwrap();
    let e = sim::prepare(&sc, path, &Rig::seed(), None).expect_err("2.5 ms is not a whole number of 1 ms steps");
    assert!(e.contains("off-grid.toml") && e.contains("control period") && e.contains("0.0025") && e.contains("0.001") && e.contains("physics_dt_s"), "{e}");
    // The latency must be on the grid as well.
    let sc = Scenario::parse(path, "name = \"g\"\nduration_s = 1.0\n[plant]\nphysics_dt_s = 0.001\n[controller]\nlatency_s = 0.0005\n").unwrap();
    let e = sim::prepare(&sc, path, &Rig::seed(), None).expect_err("0.5 ms latency on a 1 ms grid");
    assert!(e.contains("latency") && e.contains("0.0005"), "{e}");
    // Without an explicit step the grid halves from 1 ms until it fits.
    let sc = Scenario::parse(path, "name = \"g\"\nduration_s = 1.0\n[controller]\nperiod_s = 0.0025\nlatency_s = 0.0\n").unwrap();
    let s = sim::prepare(&sc, path, &Rig::seed(), None).unwrap();
    assert_eq!((s.physics_dt_s, s.solver_iterations), (0.0005, 2));
    // The seed's 0.5 ms latency puts the default scenario on a 0.5 ms grid
    // with 2 iterations: dt / iterations stays 0.25 ms.
    let sc = Scenario::parse(Path::new("d.toml"), twin::scenario::DEFAULT_SCENARIO).unwrap();
    let s = sim::prepare(&sc, Path::new("d.toml"), &Rig::seed(), None).unwrap();
    assert_eq!(s.latency_s, 0.0005);
    assert_eq!(s.control_period_s, 0.002);
    assert_eq!((s.physics_dt_s, s.solver_iterations), (0.0005, 2));
}

#[derive(Default)]
struct Trace(Vec<Sample>);
impl Observer for Trace {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

#[test]
fn a_bare_urdf_with_ideal_force_ideal_sensors_and_inline_k_balances_from_5_degrees() {
    let rig = bare_urdf();
    let path = Path::new("bare.toml");
    let text = "name = \"bare\"\nduration_s = 10.0\n[initial]\ntheta_rad = 0.08726646259971647\n\
                [plant]\nactuator = \"ideal-force\"\n[controller]\nkind = \"lqr\"\nk = [9.58986, 2.10880, -1.0, -1.61837]\n\
                [sensors]\nkind = \"ideal\"\n[criteria]\nmax_abs_theta_rad = 0.1\nmax_abs_x_m = 0.3\nsettle_time_s = 8.0\nsettle_band_x_m = 0.07\n";
    let sc = Scenario::parse(path, text).unwrap();
    let setup = sim::prepare(&sc, path, &rig, None).unwrap();
    assert!(setup.config.is_none());
    assert_eq!(setup.gains_source, "inline k");
    // No rig period: the controller acts every physics step.
    assert_eq!(setup.control_period_s, setup.physics_dt_s);
    assert_eq!(setup.latency_s, 0.0);
    let mut trace = Trace::default();
    let out = sim::run(&setup, &mut [&mut trace]).unwrap();
    assert!(out.pass, "{:?}", out.criteria);
    assert!(out.metrics.kill_reason.is_none());
    let last = trace.0.last().unwrap();
    assert!((last.t_s - 10.0).abs() < 1e-9);
    assert!(last.state.theta_rad.abs() < 1e-4, "{:?}", last.state);
    // Friction is on (the URDF's 0.06 N on the cart joint): the cart sticks
    // where the position feedback |K_x·x| = 1 N/m·|x| no longer beats it.
    assert!(last.state.x_dot_m_s.abs() < 1e-3, "{:?}", last.state);
    assert!(last.state.x_m.abs() <= 0.06 / 1.0 + 1e-3, "{:?}", last.state);
    // It balanced: θ never grew past where it started.
    let max_theta = trace.0.iter().map(|s| s.state.theta_rad.abs()).fold(0.0, f64::max);
    assert!(max_theta <= 0.08726646259971647 + 1e-9, "{max_theta}");
}
