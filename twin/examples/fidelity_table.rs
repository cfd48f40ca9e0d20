//! The table of docs/fidelity.md: the rapier plant against the RK4
//! reference for each physics step and solver iteration count.
//! `cargo run --release -p twin --example fidelity_table`

use model::Rig;
use twin::plant::PlantOptions;
use twin::plant::fidelity::{closed_loop, default_frictionless, free_swing_hanging, free_swing_upright, swing_energy_j};

fn main() {
    let rig = Rig::seed();
    let base = default_frictionless();
    let swing_e = swing_energy_j(&rig);
    println!("| physics dt (ms) | iterations | LQR max |Δθ| (rad) | LQR max |Δx| (m) | swing-from-hanging max |Δθ| (rad) | max |Δx| (m) | max |ΔE|/E_swing | fall-from-upright max |Δθ| (rad) | max |Δx| (m) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for dt_ms in [4.0, 2.0, 1.0, 0.5, 0.25] {
        for it in [1usize, 2, 4, 8, 16] {
            let opts = PlantOptions { physics_dt_s: dt_ms * 1e-3, solver_iterations: it, ..base };
            let c = closed_loop(&rig, opts);
            let h = free_swing_hanging(&rig, opts);
            let u = free_swing_upright(&rig, opts);
            println!(
                "| {dt_ms} | {it} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
                c.theta_rad, c.x_m, h.theta_rad, h.x_m, h.energy_j / swing_e, u.theta_rad, u.x_m
            );
        }
    }
}
