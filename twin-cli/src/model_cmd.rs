//! `twin model`: what the linear model of the rig says.

use std::process::ExitCode;

use clap::Args;
use model::linear::{self, Analysis, Equilibrium, LinearModel};
use model::Rig;
use serde_json::json;

use crate::RigArgs;
use twin::error::TwinError;

#[derive(Args, Debug)]
pub struct ModelArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// One JSON object on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &ModelArgs) -> Result<ExitCode, TwinError> {
    let rig = args.rig.load()?;
    let plant = rig.plant();
    let upright = linear::linearise(&plant, Equilibrium::Upright);
    let an = linear::analyse(&upright);
    let hanging = linear::linearise(&plant, Equilibrium::Hanging);
    let an_hanging = linear::analyse(&hanging);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&to_json(&rig, &upright, &an, &an_hanging)).map_err(|e| TwinError::Input(e.to_string()))?);
    } else {
        print_human(&rig, &upright, &an, &an_hanging);
    }
    Ok(ExitCode::SUCCESS)
}

fn rows(m: &nalgebra::Matrix4<f64>) -> Vec<Vec<f64>> {
    (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect()).collect()
}

fn eig_pairs(an: &Analysis) -> Vec<[f64; 2]> {
    an.eigenvalues.iter().map(|e| [e.re, e.im]).collect()
}

fn to_json(rig: &Rig, lin: &LinearModel, an: &Analysis, hanging: &Analysis) -> serde_json::Value {
    let p = rig.plant();
    let m = &rig.mechanics;
    json!({
        "rig": rig.id,
        "params": {
            "cart_mass": p.cart_mass_kg,
            "pendulum_mass": p.pendulum_mass_kg,
            "com_distance": p.com_distance_m,
            "inertia_com": p.inertia_com_kg_m2,
            "gravity": p.gravity_m_s2,
            "travel_half": m.travel_half_m,
            "cart_viscous": p.cart_viscous_n_s_m,
            "cart_coulomb": p.cart_coulomb_n,
            "pivot_damping": p.pivot_damping_n_m_s_rad,
            "effort_limit": m.effort_limit_n,
        },
        "units": {
            "cart_mass": "kg", "pendulum_mass": "kg", "com_distance": "m", "inertia_com": "kg m^2",
            "gravity": "m/s^2", "travel_half": "m", "cart_viscous": "N s/m", "cart_coulomb": "N",
            "pivot_damping": "N m s/rad", "effort_limit": "N"
        },
        "state_order": ["theta", "theta_dot", "x", "x_dot"],
        "A": rows(&lin.a),
        "B": lin.b.iter().copied().collect::<Vec<f64>>(),
        "eigenvalues": eig_pairs(an),
        "stable": an.stability == model::Stability::AsymptoticallyStable,
        "stability": an.stability.describe(),
        "stability_reason": an.reason,
        "controllability_rank": an.controllability_rank,
        "controllability_singular_values": an.controllability_singular_values,
        "hanging": {
            "eigenvalues": eig_pairs(hanging),
            "stable": hanging.stability == model::Stability::AsymptoticallyStable,
            "stability": hanging.stability.describe(),
            "stability_reason": hanging.reason,
            "controllability_rank": hanging.controllability_rank,
        },
        "fingerprint": rig.fingerprint(),
    })
}

fn print_human(rig: &Rig, lin: &LinearModel, an: &Analysis, hanging: &Analysis) {
    let p = rig.plant();
    let m = &rig.mechanics;
    let origin = match &rig.origin {
        model::RigOrigin::Embedded => "embedded default".to_string(),
        model::RigOrigin::Directory(d) => d.display().to_string(),
        model::RigOrigin::Urdf(f) => format!("{} (URDF only)", f.display()),
    };
    println!("rig {} ({origin})", rig.id);
    println!("  cart mass          {:>12.6} kg", p.cart_mass_kg);
    println!("  pendulum mass      {:>12.6} kg", p.pendulum_mass_kg);
    println!("  pivot to COM       {:>12.6} m", p.com_distance_m);
    println!("  inertia about COM  {:>12.3e} kg·m²", p.inertia_com_kg_m2);
    println!("  gravity            {:>12.6} m/s²", p.gravity_m_s2);
    println!("  travel             ±{:>11.6} m", m.travel_half_m);
    println!("  belt friction      {:>12.6} N dry, {:.6} N·s/m viscous", p.cart_coulomb_n, p.cart_viscous_n_s_m);
    println!("  pivot damping      {:>12.3e} N·m·s/rad", p.pivot_damping_n_m_s_rad);
    match m.effort_limit_n {
        Some(f) => println!("  force limit        {f:>12.6} N"),
        None => println!("  force limit               none"),
    }
    if let Some(a) = rig.actuator_model() {
        println!("  actuator model     ẍ = {:.6}·V + ({:.6})·ẋ", a.c_m_s2_per_v, a.d_per_s);
    }
    println!();
    println!("linearised about the upright, state (θ, θ̇, x, ẋ), input F [N]:");
    for r in 0..4 {
        let row: Vec<String> = (0..4).map(|c| format!("{:>12.6}", lin.a[(r, c)])).collect();
        println!("  A[{r}] = [{}]   B[{r}] = {:>10.6}", row.join(" "), lin.b[r]);
    }
    println!();
    let fmt = |an: &Analysis| {
        an.eigenvalues
            .iter()
            .map(|e| if e.im == 0.0 { format!("{:.5}", e.re) } else { format!("{:.5}{:+.5}i", e.re, e.im) })
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("upright eigenvalues [rad/s]: {}", fmt(an));
    println!("  stability: {}: {}", an.stability.describe(), an.reason);
    println!("  controllability rank: {} of 4", an.controllability_rank);
    println!("hanging eigenvalues [rad/s]: {}", fmt(hanging));
    println!("  stability: {}: {}", hanging.stability.describe(), hanging.reason);
}
