//! Throughput of the whole twin: `sim::prepare` + `sim::run` on the default
//! scenario (seed rig, RapierPlant, DC motor, both encoders, the SIL board
//! with the firmware's logic, friction on), against the same loop on the
//! analytic plant, and the cost of friction. Plain `Instant` timing, one
//! thread, no observers (so no CSV or recording cost).
//!
//! `cargo bench -p twin --bench closed_loop` (`-- --quick` for shorter runs).

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use model::Rig;
use twin::scenario::{DEFAULT_SCENARIO, Engine, Scenario};
use twin::sim::{self, SimSetup};

/// Median of `repeats` runs: (physics steps per wall second, simulated s per wall s).
fn measure(setup: &SimSetup, repeats: usize) -> (f64, f64, u64) {
    // Warm up (caches, page faults of a first world).
    black_box(sim::run(setup, &mut []).expect("runs"));
    let mut rates = Vec::new();
    let mut steps = 0;
    for _ in 0..repeats {
        let t0 = Instant::now();
        let out = sim::run(setup, &mut []).expect("runs");
        let wall = t0.elapsed().as_secs_f64();
        steps = out.steps;
        rates.push((out.steps as f64 / wall, out.simulated_s / wall));
        black_box(out);
    }
    rates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (s, r) = rates[rates.len() / 2];
    (s, r, steps)
}

fn setup(engine: Engine, friction: bool, duration_s: f64) -> SimSetup {
    let path = Path::new(twin::scenario::DEFAULT_SCENARIO_NAME);
    let mut sc = Scenario::parse(path, DEFAULT_SCENARIO).expect("the default scenario parses");
    sc.plant.engine = engine;
    sc.plant.friction = friction;
    sc.duration_s = duration_s;
    SimSetup::prepare(&sc, path, &Rig::seed(), None).expect("prepares")
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (duration_s, repeats) = if quick { (10.0, 3) } else { (60.0, 5) };
    let base = setup(Engine::Rapier, true, duration_s);
    println!(
        "closed loop, default scenario (seed rig, motor, encoders, SIL board, LQR every {} ms, latency {} ms), physics {} ms × {} iterations; {duration_s} s simulated per run, median of {repeats}",
        base.control_period_s * 1e3,
        base.latency_s * 1e3,
        base.physics_dt_s * 1e3,
        base.solver_iterations
    );
    let rows = [
        ("rapier, friction on (the default twin)", Engine::Rapier, true),
        ("rapier, friction off", Engine::Rapier, false),
        ("analytic (RK4), friction on", Engine::Analytic, true),
        ("analytic (RK4), friction off", Engine::Analytic, false),
    ];
    let mut results = Vec::new();
    for (name, engine, friction) in rows {
        let s = setup(engine, friction, duration_s);
        let (steps_s, rtf, steps) = measure(&s, repeats);
        println!("{name:<42} {steps_s:>11.3e} physics steps/s  {rtf:>9.1}× real time  ({steps} steps per run)");
        results.push(steps_s);
    }
    println!("analytic / rapier (friction on):  {:.1}×", results[2] / results[0]);
    println!("analytic / rapier (friction off): {:.1}×", results[3] / results[1]);
    println!("rapier friction on / off:         {:.3}", results[0] / results[1]);
    println!("analytic friction on / off:       {:.3}", results[2] / results[3]);
}
