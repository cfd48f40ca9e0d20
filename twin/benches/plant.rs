//! Throughput of the plants in the closed loop: LQR every 2 ms, ideal force,
//! from 10° off upright. Plain `Instant` timing, one thread.
//!
//! `cargo bench -p twin --bench plant` (add `-- --quick` for shorter runs,
//! `-- --sweep` for the cost of other step/iteration settings,
//! `-- --subnormal` for the settled-loop slowdown without the flush).

use std::hint::black_box;
use std::time::Instant;

use model::{Rig, State};
use twin::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};

const K: [f64; 4] = [9.58986, 2.10880, -1.0, -1.61837];
const CONTROL_PERIOD_S: f64 = 0.002;
/// The settled loop's states pass 1e-154 (squares go subnormal) near 350 s
/// and 1e-308 near 700 s (closed-loop decay ≈ 1/s): time the window after this.
const SETTLE_S: f64 = 1100.0;

fn lqr(s: &State) -> f64 {
    -(K[0] * s.theta_rad + K[1] * s.theta_dot_rad_s + K[2] * s.x_m + K[3] * s.x_dot_m_s)
}

/// Run the loop for `sim_s` simulated seconds (restarting from 10° every
/// 10 s so the loop never settles into tiny numbers); wall seconds taken.
fn run<P: Plant>(plant: &mut P, sim_s: f64) -> f64 {
    let start = State { theta_rad: 0.1745, ..State::default() };
    let periods = (sim_s / CONTROL_PERIOD_S).round() as usize;
    let restart_every = (10.0 / CONTROL_PERIOD_S).round() as usize;
    plant.set_state(&start);
    let t0 = Instant::now();
    for k in 0..periods {
        if k % restart_every == 0 {
            plant.set_state(&start);
        }
        let s = plant.state();
        plant.step(&PlantInput { cart_force_n: lqr(&s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }, CONTROL_PERIOD_S);
    }
    black_box(plant.state());
    t0.elapsed().as_secs_f64()
}

fn physics_steps(dt_s: f64, sim_s: f64) -> f64 {
    let per_period = (CONTROL_PERIOD_S / dt_s - 1e-9).ceil().max(1.0);
    per_period * (sim_s / CONTROL_PERIOD_S).round()
}

fn report(name: &str, wall_s: f64, steps: f64, sim_s: f64) -> f64 {
    let rate = steps / wall_s;
    println!("{name:<58} {rate:>12.3e} steps/s  {:>9.1}× real time  ({wall_s:.3} s wall)", sim_s / wall_s);
    rate
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let sweep = args.iter().any(|a| a == "--sweep");
    let subnormal = args.iter().any(|a| a == "--subnormal");
    let sim_s = if quick { 20.0 } else { 100.0 };
    let rig = Rig::seed();
    let def = PlantOptions::default();
    println!(
        "closed loop, LQR every {} ms, ideal force; default: physics dt {} ms, {} solver iterations; {sim_s} s simulated per run",
        CONTROL_PERIOD_S * 1e3,
        def.physics_dt_s * 1e3,
        def.solver_iterations
    );

    let steps = physics_steps(def.physics_dt_s, sim_s);
    let mut r = RapierPlant::new(&rig, def);
    run(&mut r, 2.0); // warm up
    let rapier = report("RapierPlant, default (friction on)", run(&mut r, sim_s), steps, sim_s);
    let mut r = RapierPlant::new(&rig, def.frictionless());
    run(&mut r, 2.0);
    let rapier_nf = report("RapierPlant, default, frictionless", run(&mut r, sim_s), steps, sim_s);

    let mut a = AnalyticPlant::from_rig(&rig, true, 0.0, def.physics_dt_s);
    run(&mut a, 2.0);
    let analytic = report("AnalyticPlant, RK4 at the same physics dt", run(&mut a, sim_s), steps, sim_s);
    let fine = 1e-5;
    let mut a = AnalyticPlant::from_rig(&rig, true, 0.0, fine);
    let fine_sim = sim_s / 10.0;
    report("AnalyticPlant, RK4 at 1e-5 s (the reference)", run(&mut a, fine_sim), physics_steps(fine, fine_sim), fine_sim);
    println!("ratio AnalyticPlant / RapierPlant, same physics steps: {:.1} (friction on), {:.1} (frictionless)", analytic / rapier, analytic / rapier_nf);

    if sweep {
        println!("\nsweep (friction on): physics dt, iterations");
        for (dt_ms, it) in [(2.0, 4), (2.0, 8), (2.0, 16), (1.0, 1), (1.0, 2), (1.0, 4), (1.0, 8), (0.5, 4), (0.25, 1)] {
            let o = PlantOptions { physics_dt_s: dt_ms * 1e-3, solver_iterations: it, ..def };
            let mut r = RapierPlant::new(&rig, o);
            run(&mut r, 1.0);
            let s = sim_s / 2.0;
            report(&format!("RapierPlant dt {dt_ms} ms, {it} iterations"), run(&mut r, s), physics_steps(o.physics_dt_s, s), s);
        }
    }

    if subnormal {
        // Let the frictionless loop settle for a long time, then time the
        // last stretch, with and without the flush.
        println!("\nsettled loop (frictionless), time per simulated second over {SETTLE_S}..{} s:", SETTLE_S + 100.0);
        for flush in [true, false] {
            let o = PlantOptions { flush_below: if flush { def.flush_below } else { 0.0 }, ..def.frictionless() };
            let mut r = RapierPlant::new(&rig, o);
            r.set_state(&State { theta_rad: 0.1745, ..State::default() });
            let step = |r: &mut RapierPlant| {
                let s = r.state();
                r.step(&PlantInput { cart_force_n: lqr(&s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }, CONTROL_PERIOD_S);
            };
            let t0 = Instant::now();
            for _ in 0..(10.0 / CONTROL_PERIOD_S) as usize {
                step(&mut r);
            }
            let early = t0.elapsed().as_secs_f64() / 10.0;
            for _ in 0..((SETTLE_S - 10.0) / CONTROL_PERIOD_S) as usize {
                step(&mut r);
            }
            let t0 = Instant::now();
            for _ in 0..(100.0 / CONTROL_PERIOD_S) as usize {
                step(&mut r);
            }
            let late = t0.elapsed().as_secs_f64() / 100.0;
            println!(
                "  flush {}: first 10 s {:.2} ms wall per simulated s, late {:.2} ms ({:.1}×); final state {:?}",
                if flush { "on " } else { "off" },
                early * 1e3,
                late * 1e3,
                late / early,
                r.state()
            );
        }
        for flush in [true, false] {
            let mut a = AnalyticPlant::from_rig(&rig, false, 0.0, def.physics_dt_s).with_flush_below(if flush { def.flush_below } else { 0.0 });
            a.set_state(&State { theta_rad: 0.1745, ..State::default() });
            let mut times = [0.0; 2];
            let t0 = Instant::now();
            for _ in 0..(10.0 / CONTROL_PERIOD_S) as usize {
                let s = a.state();
                a.step(&PlantInput { cart_force_n: lqr(&s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }, CONTROL_PERIOD_S);
            }
            times[0] = t0.elapsed().as_secs_f64() / 10.0;
            for _ in 0..((SETTLE_S - 10.0) / CONTROL_PERIOD_S) as usize {
                let s = a.state();
                a.step(&PlantInput { cart_force_n: lqr(&s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }, CONTROL_PERIOD_S);
            }
            let t0 = Instant::now();
            for _ in 0..(100.0 / CONTROL_PERIOD_S) as usize {
                let s = a.state();
                a.step(&PlantInput { cart_force_n: lqr(&s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }, CONTROL_PERIOD_S);
            }
            times[1] = t0.elapsed().as_secs_f64() / 100.0;
            println!(
                "  AnalyticPlant flush {}: first 10 s {:.3} ms wall per simulated s, late {:.3} ms ({:.1}×); final state {:?}",
                if flush { "on " } else { "off" },
                times[0] * 1e3,
                times[1] * 1e3,
                times[1] / times[0],
                a.state()
            );
        }
    }
}
