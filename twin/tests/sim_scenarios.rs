//! Scenario files: what a bad file is told, what `prepare` refuses, and a
//! scenario that needs nothing but a bare URDF.

use std::path::{Path, PathBuf};

use model::Rig;
use twin::scenario::{Scenario, ScenarioError};
use twin::sim::{self, Observer, Sample, SimSetup};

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
fn an_rk4_step_is_refused_on_rapier_and_out_of_range_at_its_line() {
    let text = "name = \"x\"\nduration_s = 2.0\n[plant]\nrk4_step_s = 0.001\n";
    let e = parse_err(text);
    assert_at(&e, text, "rk4_step_s");
    assert!(e.message.contains("engine = \"analytic\" only"), "{e}");
    let text = "name = \"x\"\nduration_s = 2.0\n[plant]\nengine = \"analytic\"\nrk4_step_s = 0.0\n";
    let e = parse_err(text);
    assert_at(&e, text, "rk4_step_s");
    assert!(e.message.contains("expected a step"), "{e}");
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
fn the_integer_law_without_encoders_is_refused_at_the_arithmetic() {
    // The ideal board has no counts to fold the law onto.
    let text = "name = \"x\"\nduration_s = 2.0\n[controller]\nkind = \"lqr\"\narithmetic = \"integer\"\n[sensors]\nkind = \"ideal\"\n";
    let e = parse_err(text);
    assert_at(&e, text, "arithmetic");
    assert!(e.message.contains("controller.arithmetic") && e.message.contains("encoder counts"), "{e}");
    let text = "name = \"x\"\nduration_s = 2.0\n[controller]\nkind = \"lqr\"\narithmetic = \"fixed\"\n";
    assert!(parse_err(text).message.contains("integer"), "an unknown arithmetic names the ones there are");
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
    let e = SimSetup::prepare(&sc, path, &rig, None).expect_err("a motor needs the hardware profile").to_string();
    assert!(e.contains("motor-on-urdf.toml") && e.contains("actuator = \"motor\"") && e.contains("hardware profile"), "{e}");
    // Encoders need it too.
    let sc = Scenario::parse(path, "name = \"m\"\nduration_s = 1.0\n[plant]\nactuator = \"ideal-force\"\n[controller]\nk = [1.0, 1.0, 1.0, 1.0]\n").unwrap();
    let e = SimSetup::prepare(&sc, path, &rig, None).expect_err("encoders need the hardware profile").to_string();
    assert!(e.contains("encoders") && e.contains("hardware profile"), "{e}");
    // And an LQR without any gains on a bare URDF says where gains come from.
    let sc = Scenario::parse(path, "name = \"m\"\nduration_s = 1.0\n[plant]\nactuator = \"ideal-force\"\n[sensors]\nkind = \"ideal\"\n").unwrap();
    let e = SimSetup::prepare(&sc, path, &rig, None).expect_err("no gains anywhere").to_string();
    assert!(e.contains("needs gains") && e.contains("--gains"), "{e}");
}

#[test]
fn periods_and_latencies_off_the_physics_grid_run_at_their_own_times() {
    // A 2.5 ms period and a 1.3 ms latency on 1 ms physics steps: ticks and
    // command switches fall inside steps. The same run on 0.1 ms steps puts
    // every event on the grid. Within a step a tick samples the state
    // extrapolated from the step's start (second order) and a switch splits
    // the actuator's impulse exactly, so the two runs agree to a fraction of
    // the twin's accuracy budget (1e-4 rad closed loop, docs/fidelity.md;
    // measured 5e-6 rad) — far closer than the latency itself moves the run.
    let path = Path::new("off-grid.toml");
    let text = |dt: f64, iterations: usize| format!(
        "name = \"g\"\nduration_s = 3.0\n[initial]\ntheta_rad = 0.1\n[plant]\nactuator = \"ideal-force\"\nfriction = false\nengine = \"analytic\"\n\
         physics_dt_s = {dt}\nsolver_iterations = {iterations}\n[controller]\nk = [9.58986, 2.10880, -1.0, -1.61837]\nperiod_s = 0.0025\nlatency_s = 0.0013\n[sensors]\nkind = \"ideal\"\n");
    let run = |dt: f64, it: usize| {
        let sc = Scenario::parse(path, &text(dt, it)).unwrap();
        let setup = SimSetup::prepare(&sc, path, &Rig::seed(), None).unwrap();
        assert_eq!(setup.control_period_s, 0.0025);
        assert_eq!(setup.latency_s, 0.0013);
        let mut trace = Trace::default();
        sim::run(&setup, &mut [&mut trace]).unwrap();
        trace.0
    };
    let coarse = run(0.001, 4);
    let fine = run(0.0001, 1);
    assert_eq!(coarse.len() * 10, fine.len());
    let worst = coarse.iter().enumerate().map(|(i, c)| (c.state.theta_rad - fine[i * 10 + 9].state.theta_rad).abs()).fold(0.0, f64::max);
    assert!(worst < 2e-5, "θ differs by {worst} rad between 1 ms and 0.1 ms physics steps");
    // And the latency is really there: without it the run differs visibly.
    println!("coarse vs fine: {worst:.3e} rad");
    let no_latency = {
        let sc = Scenario::parse(path, &text(0.001, 4).replace("latency_s = 0.0013", "latency_s = 0.0")).unwrap();
        let setup = SimSetup::prepare(&sc, path, &Rig::seed(), None).unwrap();
        let mut trace = Trace::default();
        sim::run(&setup, &mut [&mut trace]).unwrap();
        trace.0
    };
    let shift = coarse.iter().zip(&no_latency).map(|(a, b)| (a.state.theta_rad - b.state.theta_rad).abs()).fold(0.0, f64::max);
    assert!(shift > 5.0 * worst, "1.3 ms of latency moves θ by {shift} rad, the grid error is {worst}");
    // The default physics step is the chosen accuracy: 1 ms × 4 iterations.
    let sc = Scenario::parse(Path::new("d.toml"), twin::scenario::DEFAULT_SCENARIO).unwrap();
    let s = SimSetup::prepare(&sc, Path::new("d.toml"), &Rig::seed(), None).unwrap();
    assert_eq!(s.latency_s, 0.0005);
    assert_eq!(s.control_period_s, 0.002);
    assert_eq!((s.physics_dt_s, s.solver_iterations), (0.001, 4));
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
    let setup = SimSetup::prepare(&sc, path, &rig, None).unwrap();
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
