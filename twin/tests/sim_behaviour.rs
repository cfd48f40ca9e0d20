//! What the whole twin does on the seed rig: it balances, the kill rules
//! fire, the start-up sequence reaches RUNNING, the metrics say what the
//! samples say, gains for another rig are flagged, and the firmware's duty
//! truncation shows as a dead band.

use std::path::{Path, PathBuf};

use controllers::{Gains, StateEstimate};
use model::Rig;
use twin::scenario::{DEFAULT_SCENARIO, Scenario};
use twin::sim::{self, Observer, RunOutcome, SimSetup, Sample};

fn scenario_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios").join(name)
}

#[derive(Default)]
struct Trace {
    samples: Vec<Sample>,
    events: Vec<(f64, String)>,
}
impl Observer for Trace {
    fn sample(&mut self, s: &Sample) {
        self.samples.push(*s);
    }
    fn event(&mut self, e: &twin::sim::SimEvent) {
        self.events.push((e.t_s, e.to_string()));
    }
}

fn run(sc: &Scenario, path: &Path) -> (SimSetup, RunOutcome, Trace) {
    let setup = SimSetup::prepare(sc, path, &Rig::seed(), None).unwrap_or_else(|e| panic!("{e}"));
    let mut trace = Trace::default();
    let out = sim::run(&setup, &mut [&mut trace]).unwrap_or_else(|e| panic!("{e}"));
    (setup, out, trace)
}

fn default_scenario() -> Scenario {
    Scenario::parse(Path::new("default.toml"), DEFAULT_SCENARIO).unwrap()
}

#[test]
fn the_default_scenario_balances_its_whole_duration() {
    let sc = default_scenario();
    let (setup, out, trace) = run(&sc, Path::new("default.toml"));
    assert!(out.pass, "{:?}", out.criteria);
    assert!(out.metrics.killed_at_s.is_none() && out.metrics.kill_reason.is_none());
    assert!(setup.warnings.is_empty(), "{:?}", setup.warnings);
    assert_eq!(out.steps, (sc.duration_s / setup.physics_dt_s).round() as u64);
    assert!((out.simulated_s - sc.duration_s).abs() < 1e-9);
    assert!((out.metrics.balancing_s - sc.duration_s).abs() < 1e-6, "{}", out.metrics.balancing_s);
    assert!(trace.samples.iter().all(|s| s.balancing && s.kill_reason.is_none()));
    assert!(trace.samples.iter().all(|s| s.mode.map(|m| m.as_str()) == Some("running")));
    // It really balanced: upright and near the centre at the end.
    let last = trace.samples.last().unwrap();
    assert!(last.state.theta_rad.abs() < 0.02 && last.state.x_m.abs() < 0.05, "{:?}", last.state);
    // The motor did work (a run with the motor off would also "not be killed" for a while).
    assert!(trace.samples.iter().any(|s| s.duty != 0) && out.metrics.max_abs_force_n > 0.1);
}

fn check_kill(file: &str, reason: &str) {
    let path = scenario_file(file);
    let sc = Scenario::load(&path).unwrap();
    assert_eq!(sc.criteria.must_be_killed.as_deref(), Some(reason));
    let (setup, out, trace) = run(&sc, &path);
    assert_eq!(out.metrics.kill_reason.as_deref(), Some(reason), "{file}: {:?}", out.events);
    assert!(out.pass, "{file}: {:?}", out.criteria);
    let killed_at = out.metrics.killed_at_s.unwrap();
    assert!(out.events.iter().any(|e| e.to_string().contains(&format!("KILLED ({reason})"))), "{file}: {:?}", out.events);
    // The motor is off for good once the kill has gone through the latency.
    let off_from = killed_at + setup.latency_s + setup.physics_dt_s + 1e-9;
    assert!(trace.samples.iter().filter(|s| s.t_s > off_from).all(|s| s.duty == 0), "{file}");
    // The run goes on for 1 s after the kill, then stops.
    let end = trace.samples.last().unwrap().t_s;
    assert!(end <= killed_at + 1.0 + 1e-9 && (end >= killed_at + 1.0 - 2.0 * setup.physics_dt_s || (end - sc.duration_s).abs() < 1e-9), "{file}: killed at {killed_at}, ended at {end}");
}

#[test]
fn the_angle_rule_fires() {
    check_kill("kill-angle.toml", "angle");
}

#[test]
fn the_track_end_rule_fires() {
    check_kill("kill-track-end.toml", "track_end");
}

#[test]
fn the_limit_switch_rule_fires() {
    check_kill("kill-limit-switch.toml", "limit_switch");
}

#[test]
fn a_tap_beyond_the_duty_cap_ends_by_the_angle_rule() {
    check_kill("saturation-kill.toml", "angle");
    // The cap was hit on the way down.
    let path = scenario_file("saturation-kill.toml");
    let (_, out, trace) = run(&Scenario::load(&path).unwrap(), &path);
    assert!(out.metrics.saturated_s > 0.0);
    assert!(trace.samples.iter().any(|s| s.saturated && s.duty.abs() == 100));
}

#[test]
fn the_start_up_sequence_reaches_running_and_balances() {
    let path = scenario_file("startup-sequence.toml");
    let sc = Scenario::load(&path).unwrap();
    let (_, out, trace) = run(&sc, &path);
    assert!(out.pass, "{:?}", out.criteria);
    let texts: Vec<String> = out.events.iter().map(|e| e.to_string()).collect();
    let modes: Vec<&str> = texts.iter().filter_map(|e| e.strip_prefix("mode ")).collect();
    assert_eq!(
        modes,
        ["homing → backing_off", "backing_off → centring", "centring → waiting_still", "waiting_still → waiting_lift", "waiting_lift → running"],
        "{:?}",
        out.events
    );
    let running_at = out.metrics.balancing_from_s.expect("reached running");
    assert!(running_at <= sc.criteria.running_by_s.unwrap());
    // The hand let go after the catch: from the release on, only the controller holds it up.
    let release = sc.hand.unwrap().release_s;
    assert!(release > running_at);
    let after: Vec<&Sample> = trace.samples.iter().filter(|s| s.t_s > release + 1e-9).collect();
    assert!(after.iter().all(|s| s.hand_torque_n_m == 0.0 && s.balancing));
    assert!(after.iter().all(|s| s.state.theta_rad.abs() < 0.15), "θ (upright is 0 or 2π·n) stayed near upright");
    let last = trace.samples.last().unwrap();
    assert!((last.t_s - sc.duration_s).abs() < 1e-9 && last.state.theta_rad.abs() < 0.05 && last.state.x_m.abs() < 0.1, "{:?}", last.state);
    // The homing found the switch on the +x side.
    assert!(trace.samples.iter().any(|s| s.limit_switch && s.state.x_m > 0.4));
}

/// The last time the samples were outside the band, recomputed here.
fn last_outside(samples: &[Sample], band_theta: f64, band_x: f64) -> Option<f64> {
    samples.iter().filter(|s| s.state.theta_rad.abs() > band_theta || s.state.x_m.abs() > band_x).map(|s| s.t_s).last()
}

#[test]
fn the_settle_time_is_none_when_the_run_ends_outside_the_band() {
    // The default scenario limit-cycles around the band's edge (dead band,
    // friction, quantisation), so settle a clean loop: ideal force, ideal
    // sensors, no friction, the seed gains, from 5°.
    let text = "name = \"settle\"\nduration_s = 15.0\n[initial]\ntheta_rad = 0.08726646259971647\n\
                [plant]\nactuator = \"ideal-force\"\nfriction = false\n[controller]\nkind = \"lqr\"\n\
                [sensors]\nkind = \"ideal\"\n[criteria]\nsettle_time_s = 30.0\n";
    let mut sc = Scenario::parse(Path::new("settle.toml"), text).unwrap();
    let band = twin::metrics::DEFAULT_SETTLE_BAND_THETA_RAD;
    let band_x = twin::metrics::DEFAULT_SETTLE_BAND_X_M;
    // The full run settles: the settle time is when it last left the band.
    let (_, out, trace) = run(&sc, Path::new("default.toml"));
    let t = last_outside(&trace.samples, band, band_x).expect("it starts outside the band (5°)");
    assert!(t < sc.duration_s - 1.0, "the full run must settle for this test to mean anything ({t})");
    assert_eq!(out.metrics.settle_time_s(), Some(t));
    assert!(out.criteria.iter().any(|c| c.name == "settle_time_s" && c.pass));

    // Cut short while still outside the band: no settle time, and the criterion fails.
    sc.duration_s = 1.0;
    let (_, out, trace) = run(&sc, Path::new("default.toml"));
    let last = trace.samples.last().unwrap();
    assert!(last.state.theta_rad.abs() > band || last.state.x_m.abs() > band_x, "precondition: the short run ends outside the band");
    assert_eq!(out.metrics.settle_time_s(), None);
    let c = out.criteria.iter().find(|c| c.name == "settle_time_s").unwrap();
    assert!(!c.pass && c.value.is_null(), "{c:?}");
    assert!(!out.pass);
}

#[test]
fn gains_designed_for_another_rig_give_a_warning() {
    let seed = Rig::seed();
    let (_, text) = seed.default_gains.clone().expect("the seed rig names its gains");
    let mut g = controllers::design::GainsFile::from_toml_str(&text, "seed gains").unwrap();
    let other = seed.overridden("pendulum_mass_kg", 0.1).unwrap().overridden("cart_mass_kg", 0.2).unwrap();
    g.rig = controllers::design::rig_stamp(&other);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sim_behaviour_other_rig");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("other-rig-gains.toml");
    std::fs::write(&file, g.to_toml_string().unwrap()).unwrap();

    let sc = default_scenario();
    let setup = SimSetup::prepare(&sc, Path::new("default.toml"), &seed, Some(&file)).unwrap();
    assert_eq!(setup.k, Some(g.k));
    assert_eq!(setup.gains_source, file.display().to_string());
    assert_eq!(setup.warnings.len(), 1, "{:?}", setup.warnings);
    let w = &setup.warnings[0];
    assert!(w.contains("other-rig-gains.toml") && w.contains("another rig") && w.contains("pendulum_mass_kg 0.1 vs 0.066") && w.contains("cart_mass_kg 0.2 vs 0.103"), "{w}");

    // The same file named by the scenario (relative to it) warns the same way.
    let mut sc = default_scenario();
    sc.controller.gains = Some(PathBuf::from("other-rig-gains.toml"));
    let setup = SimSetup::prepare(&sc, &dir.join("scenario.toml"), &seed, None).unwrap();
    assert_eq!(setup.k, Some(g.k));
    assert!(setup.warnings.iter().any(|w| w.contains("pendulum_mass_kg 0.1 vs 0.066")), "{:?}", setup.warnings);

    // The rig's own gains: no warning.
    let setup = SimSetup::prepare(&default_scenario(), Path::new("default.toml"), &seed, None).unwrap();
    assert!(setup.warnings.is_empty(), "{:?}", setup.warnings);
}

/// Ideal sensors (the controller sees the true θ, no quantisation) and the
/// motor: what duty does the first tick command from `theta`?
fn first_tick(theta: f64) -> (SimSetup, Sample, f32, i16) {
    let text = format!(
        "name = \"dead band\"\nduration_s = 0.02\n[initial]\ntheta_rad = {theta}\n[plant]\nactuator = \"motor\"\n\
         [controller]\nkind = \"lqr\"\n[sensors]\nkind = \"ideal\"\n"
    );
    let sc = Scenario::parse(Path::new("dead-band.toml"), &text).unwrap();
    let (setup, _, trace) = run(&sc, Path::new("dead-band.toml"));
    let cfg = setup.config.expect("the seed rig has a hardware profile");
    let k = setup.k.unwrap();
    // The firmware's law on the state the first tick sampled (the initial one).
    let est = StateEstimate { theta_rad: theta as f32, theta_dot_rad_s: 0.0, x_m: 0.0, x_dot_m_s: 0.0 };
    let gains = Gains { k: k.map(|v| v as f32), x_ref_m: 0.0 };
    let force = controllers::lqr::lqr_force_n(&gains, &est, cfg.force_limit_n);
    let expected = controllers::actuator::force_to_duty(force, 0.0, &cfg);
    let unrounded = controllers::actuator::force_to_volts(force, 0.0, &cfg) / cfg.supply_v * cfg.pwm_max as f32;
    // The first tick's command reaches the motor after the latency, inside
    // the physics step that covers that moment; a sample shows the duty
    // active at the end of its step.
    let latency_steps = (setup.latency_s / setup.physics_dt_s).floor() as usize;
    let s = trace.samples[latency_steps];
    assert_eq!(s.estimate, Some(est));
    // Before it arrives the motor is off.
    assert!(trace.samples[..latency_steps].iter().all(|s| s.duty == 0 && s.force_n == 0.0));
    assert_eq!(s.duty, expected, "the twin commands what the firmware law gives");
    (setup, s, unrounded, expected)
}

#[test]
fn duty_truncation_makes_a_dead_band_around_upright() {
    // The band's edge: |duty| reaches 1 when K_θ·θ = m1·c·V_supply/PWM_max.
    let cfg = controllers::fixtures::seed_config();
    let k_theta = Rig::seed().default_gains.map(|(_, t)| controllers::design::GainsFile::from_toml_str(&t, "g").unwrap().k[0]).unwrap();
    let edge = cfg.cart_mass_kg as f64 * cfg.actuator_c_m_s2_per_v as f64 * cfg.supply_v as f64 / cfg.pwm_max as f64 / k_theta;
    assert!(0.003 < edge && edge < 0.01, "edge {edge} rad");

    // Inside: the law asks for a force, the truncated duty is 0, the motor stays off.
    let (setup, s, unrounded, duty) = first_tick(0.003);
    assert!(unrounded.abs() > 0.0 && unrounded.abs() < 1.0, "{unrounded}");
    assert_eq!(duty, 0);
    // Duty 0 shorts the motor through the driver: only back-EMF braking of
    // the barely moving cart is left (force ∝ ẋ, ẋ ~ 1e-10 m/s here).
    assert!(s.force_n.abs() < 1e-6, "{}", s.force_n);
    let control_steps = (setup.control_period_s / setup.physics_dt_s).round() as usize;
    assert!(control_steps >= 2);

    // Outside: the same law gives a duty of at least one count, and the motor pushes.
    let (_, s, unrounded, duty) = first_tick(0.01);
    assert!(unrounded.abs() >= 1.0, "{unrounded}");
    assert_eq!(duty, unrounded.trunc() as i16);
    assert!(duty < 0, "θ > 0 (bob toward −x) needs the cart to move toward −x");
    assert!(s.force_n < 0.0);
}
