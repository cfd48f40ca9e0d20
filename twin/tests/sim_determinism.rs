//! The closed loop is a pure function of its setup: the same scenario run
//! twice gives the same bits in every sample, and the sensor seed is the only
//! thing that picks the noise.

use std::path::{Path, PathBuf};

use model::Rig;
use twin::scenario::Scenario;
use twin::sim::{self, Observer, RunOutcome, Sample, SimSetup};

fn scenario_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios").join(name)
}

/// Every sample as raw bits: time, the true state, the force on the cart, the
/// duty being executed, the motor current and the board's estimate.
#[derive(Default)]
struct Bits {
    rows: Vec<[u64; 12]>,
    events: Vec<(u64, String)>,
}

impl Observer for Bits {
    fn sample(&mut self, s: &Sample) {
        let e = s.estimate.map_or([u32::MAX; 4], |e| {
            [e.theta_rad.to_bits(), e.theta_dot_rad_s.to_bits(), e.x_m.to_bits(), e.x_dot_m_s.to_bits()]
        });
        self.rows.push([
            s.t_s.to_bits(),
            s.state.theta_rad.to_bits(),
            s.state.theta_dot_rad_s.to_bits(),
            s.state.x_m.to_bits(),
            s.state.x_dot_m_s.to_bits(),
            s.force_n.to_bits(),
            s.duty as u16 as u64,
            s.current_a.to_bits(),
            (e[0] as u64) << 32 | e[1] as u64,
            (e[2] as u64) << 32 | e[3] as u64,
            (s.cart_counts as u32 as u64) << 32 | s.pendulum_counts as u32 as u64,
            s.limit_switch as u64,
        ]);
    }
    fn event(&mut self, e: &twin::sim::SimEvent) {
        self.events.push((e.t_s.to_bits(), e.to_string()));
    }
}

fn run_bits(scenario: &Scenario, path: &Path) -> (Bits, RunOutcome) {
    let setup = SimSetup::prepare(scenario, path, &Rig::seed(), None).expect("prepares");
    let mut bits = Bits::default();
    let outcome = sim::run(&setup, &mut [&mut bits]).expect("runs");
    (bits, outcome)
}

fn first_difference(a: &Bits, b: &Bits) -> Option<usize> {
    a.rows.iter().zip(&b.rows).position(|(x, y)| x != y)
}

#[test]
fn the_noisy_scenario_repeats_bit_for_bit() {
    let path = scenario_file("sensor-noise.toml");
    let sc = Scenario::load(&path).unwrap();
    assert!(sc.sensors.theta_noise_rad > 0.0 && sc.sensors.x_noise_m > 0.0, "the scenario must be noisy for this test to mean anything");
    let (a, oa) = run_bits(&sc, &path);
    let (b, ob) = run_bits(&sc, &path);
    assert_eq!(oa.steps, ob.steps);
    assert_eq!(a.rows.len() as u64, oa.steps, "one sample per physics step");
    assert!(a.rows.len() > 1000);
    assert_eq!(first_difference(&a, &b), None, "the two runs part at that sample");
    assert!(a.rows == b.rows);
    assert_eq!(a.events, b.events);
    // The metrics are a function of the same stream.
    assert_eq!(oa.metrics.max_abs_theta_rad.to_bits(), ob.metrics.max_abs_theta_rad.to_bits());
    assert_eq!(oa.metrics.max_abs_x_m.to_bits(), ob.metrics.max_abs_x_m.to_bits());
    assert_eq!(oa.metrics.settle_time_s().map(f64::to_bits), ob.metrics.settle_time_s().map(f64::to_bits));
}

#[test]
fn another_sensor_seed_changes_the_noisy_run_and_no_noise_ignores_the_seed() {
    let path = scenario_file("sensor-noise.toml");
    let sc = Scenario::load(&path).unwrap();
    let (a, _) = run_bits(&sc, &path);
    let mut other = sc.clone();
    other.sensors.seed = sc.sensors.seed + 1;
    let (b, _) = run_bits(&other, &path);
    assert_eq!(a.rows.len(), b.rows.len());
    let first = first_difference(&a, &b).expect("a different seed must give a different noisy run");
    // The noise enters through the readings, so the true state parts only
    // after the first control tick has acted.
    assert!(first < a.rows.len() / 2, "the runs part late (sample {first})");

    // Without noise the seed must not matter at all.
    let mut quiet = sc.clone();
    quiet.sensors.theta_noise_rad = 0.0;
    quiet.sensors.x_noise_m = 0.0;
    let (c, _) = run_bits(&quiet, &path);
    quiet.sensors.seed = 12345;
    let (d, _) = run_bits(&quiet, &path);
    assert_eq!(first_difference(&c, &d), None);
    // ...and the noisy run is not the quiet one.
    assert!(first_difference(&a, &c).is_some());
}

#[test]
fn the_start_up_sequence_repeats_bit_for_bit() {
    let path = scenario_file("startup-sequence.toml");
    let sc = Scenario::load(&path).unwrap();
    let (a, oa) = run_bits(&sc, &path);
    let (b, ob) = run_bits(&sc, &path);
    assert_eq!(oa.steps, ob.steps);
    assert_eq!(first_difference(&a, &b), None, "the two runs part at that sample");
    assert!(a.rows == b.rows);
    // The whole supervisor sequence happened, the same way, at the same times.
    assert!(a.events.iter().any(|(_, e)| e.contains("→ running")), "{:?}", a.events);
    assert_eq!(a.events, b.events);
}
