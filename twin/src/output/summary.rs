//! A run's summary: as JSON (the `--json` file) and as text.

use controllers::firmware::F_CPU_HZ;
use serde_json::{Value, json};

use crate::agreement::Agreement;
use crate::board::pil::PilReport;
use crate::sim::{RunOutcome, SimSetup};

/// The JSON summary of one run.
pub fn summary_json(setup: &SimSetup, o: &RunOutcome) -> Value {
    let m = &o.metrics;
    let mut summary = json!({
        "scenario": setup.scenario.name,
        "scenario_file": setup.scenario_path.display().to_string(),
        "rig": setup.rig.id,
        "pass": o.pass,
        "criteria": o.criteria,
        "settle_time_s": m.settle_time_s(),
        "max_abs_x_m": m.max_abs_x_m,
        "max_abs_theta_rad": m.max_abs_theta_rad,
        "max_abs_force_n": m.max_abs_force_n,
        "steady_rms_x_m": m.steady_rms_x_m(),
        "steady_rms_theta_rad": m.steady_rms_theta_rad(),
        "steady_s": m.steady_s(),
        "time_in_saturation_s": m.saturated_s,
        "balancing_from_s": m.balancing_from_s,
        "track_used_m": m.track_used_m,
        "catches": m.catches,
        "last_catch_s": m.last_catch_s,
        "balanced_to_end_s": m.balanced_to_end_s(),
        "time_at_cap_swinging_s": m.swing_saturated_s,
        "killed": m.killed_at_s.is_some(),
        "killed_at_s": m.killed_at_s,
        "kill_reason": m.kill_reason,
        "final_theta_rad": m.final_theta_rad,
        "final_x_m": m.final_x_m,
        "steps": o.steps,
        "simulated_s": o.simulated_s,
        "wall_time_s": o.wall_time_s,
        "real_time_factor": o.real_time_factor(),
        "physics_dt_s": setup.physics_dt_s,
        "solver_iterations": setup.solver_iterations,
        "control_period_s": setup.control_period_s,
        "latency_s": setup.latency_s,
        "gains": { "k": setup.k, "source": setup.gains_source, "balance": balance_names(setup) },
        "warnings": setup.warnings,
        "plant_measured": setup.measured.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "pil": o.pil,
        "events": o.events.iter().map(|e| json!({"t_s": e.t_s, "text": e.to_string()})).collect::<Vec<_>>(),
    });
    // What the scenario states it gives, and whether it did.
    summary["expect"] = json!(setup.scenario.expect);
    summary["as_expected"] = json!(setup.scenario.expect.map(|e| e.check(o).is_ok()));
    summary
}

/// Which balancing additions the controller runs (`observer`, `integral`,
/// `dead_band`), for the JSON summary.
fn balance_names(setup: &SimSetup) -> Vec<&'static str> {
    let Some(b) = setup.config.as_ref().map(|c| c.balance) else { return Vec::new() };
    [(b.observer.is_some(), "observer"), (b.integral.is_some(), "integral"), (b.dead_band.is_some(), "dead_band")]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
}

/// The human summary.
pub fn print_summary(setup: &SimSetup, o: &RunOutcome) {
    let m = &o.metrics;
    println!("scenario: {} ({})", setup.scenario.name, setup.scenario_path.display());
    println!(
        "  rig {}, physics {} s × {} iterations, control every {} s, latency {} s",
        setup.rig.id, setup.physics_dt_s, setup.solver_iterations, setup.control_period_s, setup.latency_s
    );
    if !setup.measured.is_empty() {
        let list: Vec<String> = setup.measured.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        println!("  plant as measured (rig.toml [measured]): {}", list.join(", "));
    }
    if let Some(k) = setup.k {
        println!("  gains K = [{}] from {}", k.map(|v| format!("{v:.6}")).join(", "), setup.gains_source);
    }
    if let Some(c) = setup.config.as_ref() {
        let b = &c.balance;
        let mut parts = Vec::new();
        if b.observer.is_some() {
            parts.push("the Kalman filter estimates the state".to_string());
        }
        if let Some(i) = b.integral {
            parts.push(format!("integral action k_i {:.4} N/(m·s) (≤ {:.3} N)", i.k_i, i.k_i.abs() * i.z_limit_m_s));
        }
        if let Some(d) = b.dead_band {
            parts.push(format!("dead-band feed-forward {:.4} N over {:.3} N", d.offset_n, 1.0 / d.per_band_n));
        }
        if !parts.is_empty() {
            println!("  balancing adds: {}", parts.join("; "));
        }
        if b.arithmetic == controllers::Arithmetic::Integer {
            println!("  the law runs in integers per encoder count ([controller] arithmetic = \"integer\")");
        }
    }
    for w in &setup.warnings {
        println!("  {w}");
    }
    for e in &o.events {
        println!("  t = {:7.3} s  {e}", e.t_s);
    }
    let opt = |v: Option<f64>, unit: &str| v.map_or("—".to_string(), |x| format!("{x:.4} {unit}"));
    println!("  balancing from {}", opt(m.balancing_from_s, "s"));
    println!("  settle time    {}", opt(m.settle_time_s(), "s"));
    println!("  max |x|        {:.4} m", m.max_abs_x_m);
    if m.catches > 1 || m.track_used_m > m.max_abs_x_m {
        println!("  track used     {:.4} m (whole run), {} catch(es), balanced {:.3} s to the end; {:.3} s at the duty cap swinging up", m.track_used_m, m.catches, m.balanced_to_end_s(), m.swing_saturated_s);
    }
    println!("  max |θ|        {:.4} rad ({:.2}°)", m.max_abs_theta_rad, m.max_abs_theta_rad.to_degrees());
    println!("  max |F|        {:.4} N", m.max_abs_force_n);
    if let (Some(x), Some(th)) = (m.steady_rms_x_m(), m.steady_rms_theta_rad()) {
        println!("  steady RMS     x {:.2} mm, θ {:.2} mrad (the last {:.1} s, from {} s after the catch)", x * 1e3, th * 1e3, m.steady_s(), crate::metrics::STEADY_FROM_CATCH_S);
    }
    println!("  at the duty cap {:.3} s", m.saturated_s);
    println!("  final x {:+.4} m, θ {:+.4} rad", m.final_x_m, m.final_theta_rad);
    match (&m.kill_reason, m.killed_at_s) {
        (Some(r), Some(t)) => println!("  KILLED at {t:.3} s: {r}"),
        _ => println!("  not killed"),
    }
    for c in &o.criteria {
        println!("  [{}] {} = {} (limit {})", if c.pass { "pass" } else { "FAIL" }, c.name, c.value, c.limit);
    }
    println!(
        "  {} steps, {:.3} s simulated in {:.3} s wall: {:.1}× real time",
        o.steps, o.simulated_s, o.wall_time_s, o.real_time_factor()
    );
    if let Some(p) = &o.pil {
        print_pil(p);
    }
    println!("  verdict: {}", if o.pass { "PASS" } else { "FAIL" });
    if let Some(e) = &setup.scenario.expect {
        match e.check(o) {
            Ok(()) => println!("  as the scenario expects ([expect])"),
            Err(why) => println!("  NOT AS THE SCENARIO EXPECTS ([expect]): {why}"),
        }
    }
}

/// The PIL figures: what the simulator measured about the firmware.
pub fn print_pil(p: &PilReport) {
    println!("  firmware {} ({}), starts in {}, gains {}, period {} µs, latency {} µs", p.firmware, p.elf, p.start_mode, p.gains_hash, p.period_us, p.latency_us);
    println!(
        "  control step: mean {:.0} / max {} cycles in RUNNING (max {} overall); deadline {} cycles, missed {}",
        p.step_cycles_running_mean, p.step_cycles_running_max, p.step_cycles_max, p.deadline_cycles, p.missed_deadlines
    );
    println!(
        "  RAM: {} B static, stack peak {} B, {} B never touched (of 2048; at least {} required)",
        p.static_ram_bytes,
        p.stack_peak_bytes,
        p.ram_free_bytes,
        controllers::firmware::MIN_FREE_RAM_BYTES
    );
    if p.step_cycles_swinging_max > 0 {
        println!("  control step in SWINGING_UP: mean {:.0} / max {} cycles", p.step_cycles_swinging_mean, p.step_cycles_swinging_max);
    }
    println!(
        "  sample jitter max {} µs; encoder IRQ latency INT0 max {} (mean {:.1}), INT1 max {} (mean {:.1}) cycles; {} of {} input edges missed (cart {}, pendulum {})",
        p.sample_jitter_max_us, p.int0_latency_max_cycles, p.int0_latency_mean_cycles, p.int1_latency_max_cycles, p.int1_latency_mean_cycles,
        p.missed_encoder_edges, p.input_edges, p.missed_cart_edges, p.missed_pendulum_edges
    );
    println!(
        "  telemetry: {} records, {} damaged lines, {} missing, firmware dropped {}; PWM: {} pulses, {} of {} periods' high time off the recorded duty by > 1 cycle (worst {} cycles)",
        p.records, p.damaged_lines, p.missing_records, p.dropped_records, p.pwm_pulses, p.pwm_periods_off, p.pwm_periods_checked, p.pwm_high_error_max_cycles
    );
    println!("  simavr: {} cycles ({} before t = 0), {:.1} M cycles/s = {:.2}× real time", p.avr_cycles, p.boot_cycles, p.avr_cycles_per_s / 1e6, p.avr_cycles_per_s / F_CPU_HZ as f64);
    if let Some(e) = &p.ended {
        println!("  {e}");
    }
}

/// PIL against SIL on the same scenario.
pub fn print_agreement(a: &Agreement) {
    let c = &a.catch;
    let w = &a.whole;
    println!(
        "  PIL vs {}: first {:.1} s max |Δθ| {:.5} rad, max |Δx| {:.5} m, max |Δduty| {} (tolerance {:.4} rad, {:.3} m: {}); whole run max |Δθ| {:.5} rad, max |Δx| {:.4} m",
        a.reference, c.to_s, c.max_abs_dtheta_rad, c.max_abs_dx_m, c.max_abs_dduty, a.tolerance_theta_rad, a.tolerance_x_m,
        if a.within_tolerance { "agree" } else { "DISAGREE" }, w.max_abs_dtheta_rad, w.max_abs_dx_m
    );
    let (p, s) = (&a.pil_after_catch, &a.sil_after_catch);
    println!(
        "    after {:.1} s: RMS θ {:.5} / {:.5} rad, RMS x {:.4} / {:.4} m, max |x| {:.4} / {:.4} m, RMS duty {:.1} / {:.1} (PIL / SIL)",
        c.to_s, p.rms_theta_rad, s.rms_theta_rad, p.rms_x_m, s.rms_x_m, p.max_abs_x_m, s.max_abs_x_m, p.rms_duty, s.rms_duty
    );
}
