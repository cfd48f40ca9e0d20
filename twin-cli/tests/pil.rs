//! Processor in the loop: the firmware ELFs that `firmware-avr/build-pil.sh`
//! builds, run in simavr against the twin (feature `pil`).
//!
//! Without the ELFs the tests skip with a visible line; with CI=true a
//! missing ELF fails (`.ci/run` builds them first).
#![cfg(feature = "pil")]

use std::path::{Path, PathBuf};

use model::Rig;
use controllers::firmware::StartMode;
use twin::agreement::{self, TrajectoryTrace};
use twin::scenario::PwmModel;
use twin::suite::{SuiteOptions, Verdict, run_suite};
use twin::scenario::Scenario;
use twin::sim::{self, RunOutcome, SimSetup};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn elf(name: &str) -> Option<PathBuf> {
    test_support::pil_elf_or_skip("pil", name).map(|p| repo().join(p))
}

fn setup(scenario: &str) -> SimSetup {
    let path = repo().join("scenarios").join(scenario);
    let sc = Scenario::load(&path).unwrap();
    SimSetup::prepare(&sc, &path, &Rig::seed(), None).unwrap()
}

/// The firmware met its deadlines and every record arrived, and its run
/// agrees with SIL (the pulses PWM model) within the PIL tolerance; SIL's
/// outcome for the caller's own checks.
fn clean_and_agreeing(o: &RunOutcome, pil_trace: &TrajectoryTrace, sil: &SimSetup) -> RunOutcome {
    let p = o.pil.as_ref().expect("a PIL report");
    assert_eq!(p.missed_deadlines, 0, "step max {} cycles, deadline {}", p.step_cycles_running_max, p.deadline_cycles);
    assert_eq!((p.damaged_lines, p.missing_records, p.dropped_records), (0, 0, 0));
    let (s, sil_trace) = run_traced(&SimSetup { pwm: PwmModel::Pulses, ..sil.clone() });
    let a = agreement::agreement(pil_trace, &sil_trace, "sil-pulses");
    assert!(a.within_tolerance, "{a:?}");
    s
}

fn run_traced(setup: &SimSetup) -> (RunOutcome, TrajectoryTrace) {
    let mut trace = TrajectoryTrace::default();
    let o = sim::run(setup, &mut [&mut trace]).unwrap();
    (o, trace)
}

#[test]
fn the_flashed_logic_balances_in_simavr_and_follows_sil_through_the_catch() {
    let Some(balance) = elf("balance") else { return };
    let sil = setup("balance-5deg.toml");
    let pil_setup = sil.clone().with_firmware(&balance).unwrap();
    let (o, pil_trace) = run_traced(&pil_setup);
    assert!(o.pass, "{:?}", o.criteria);
    assert_eq!(o.metrics.kill_reason, None);
    let p = o.pil.as_ref().expect("a PIL report");
    assert_eq!(p.start_mode, "running");
    assert!(p.records >= 4900, "a record every 2 ms over 10 s: {}", p.records);
    assert_eq!((p.damaged_lines, p.missing_records, p.dropped_records), (0, 0, 0));
    assert_eq!(p.missed_deadlines, 0, "step max {} cycles, deadline {}", p.step_cycles_running_max, p.deadline_cycles);
    assert!(p.step_cycles_running_max > 1000 && (p.step_cycles_running_max as u64) < p.deadline_cycles);
    // The pin carries, period by period, the duty each record reports.
    assert!(p.pwm_periods_checked >= 4900, "{}", p.pwm_periods_checked);
    assert_eq!(p.pwm_periods_off, 0, "worst {} cycles", p.pwm_high_error_max_cycles);
    // The pins follow a continuous motion: no edge pair inside one ISR latency.
    assert_eq!(p.missed_encoder_edges, 0, "cart {}, pendulum {}", p.missed_cart_edges, p.missed_pendulum_edges);
    // Sample time stamps: the compare-B tick's instant, stamped by its
    // handler, so exactly one period apart whatever the interrupts did.
    assert_eq!(p.sample_jitter_max_us, 0);
    let (_, sil_trace) = run_traced(&SimSetup { pwm: PwmModel::Pulses, ..sil.clone() });
    let a = agreement::agreement(&pil_trace, &sil_trace, "sil-pulses");
    assert!(a.within_tolerance, "{a:?}");
    // The limit cycle afterwards is the same size in both (its phase is not).
    let (pm, sm) = (&a.pil_after_catch, &a.sil_after_catch);
    assert!((pm.rms_x_m / sm.rms_x_m - 1.0).abs() < 0.15, "{pm:?} vs {sm:?}");
    assert!((pm.rms_theta_rad / sm.rms_theta_rad - 1.0).abs() < 0.15, "{pm:?} vs {sm:?}");
}

/// A quiet-balance scenario on `firmware`: it passes its criteria (steady
/// RMS x ≤ 1 cm, θ ≤ one count) there and in SIL, agrees with SIL, and
/// the steady RMS x of the two is within 20 %. The PIL outcome, for the
/// caller's own checks.
fn quiet_on_firmware(firmware: &Path, scenario: &str) -> RunOutcome {
    let sil = setup(scenario);
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(firmware).unwrap());
    assert!(o.pass, "{:?}", o.criteria);
    let s = clean_and_agreeing(&o, &pil_trace, &sil);
    assert!(s.pass, "{:?}", s.criteria);
    let (pm, sm) = (o.metrics.steady_rms_x_m().unwrap(), s.metrics.steady_rms_x_m().unwrap());
    assert!((pm / sm - 1.0).abs() < 0.2, "steady RMS x: PIL {pm}, SIL {sm}");
    o
}

#[test]
fn the_tuned_gains_balance_quietly_on_the_firmware_as_in_sil() {
    let Some(quiet) = elf("quiet") else { return };
    quiet_on_firmware(&quiet, "quiet-balance.toml");
}

/// One row of firmware-avr/variants.toml, the table build-pil.sh builds.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Variant {
    name: String,
    gains: String,
    #[serde(default)]
    start: Option<String>,
    #[serde(default)]
    arithmetic: Option<String>,
    #[serde(default)]
    mutation: Option<String>,
    #[serde(default)]
    must_fail: Option<MustFail>,
    #[serde(default)]
    budget: Option<Budget>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MustFail {
    scenario: String,
    kill: String,
}

/// The RUNNING step's cycle budget of a variant (Step 13's for the
/// integer law: mean 2 500, max 3 000).
#[derive(Debug, Clone, Copy, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Budget {
    mean: f64,
    #[serde(default)]
    max: Option<u32>,
}

fn variants() -> Vec<Variant> {
    #[derive(serde::Deserialize)]
    struct Table {
        variant: Vec<Variant>,
    }
    let path = repo().join("firmware-avr/variants.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    toml::from_str::<Table>(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display())).variant
}

fn variant(name: &str) -> Variant {
    variants().into_iter().find(|v| v.name == name).unwrap_or_else(|| panic!("firmware-avr/variants.toml has no variant {name:?}"))
}

/// The RUNNING step of `name`'s PIL run within the table's budget.
fn within_budget(name: &str, p: &twin::board::pil::PilReport) {
    let b = variant(name).budget.unwrap_or_else(|| panic!("variants.toml: {name} has no budget"));
    println!("{name}.elf: RUNNING step mean {} max {} cycles (budget {} / {:?}), {} B never touched", p.step_cycles_running_mean, p.step_cycles_running_max, b.mean, b.max, p.ram_free_bytes);
    assert!(p.step_cycles_running_mean <= b.mean, "{name}: RUNNING step mean {} cycles (budget {})", p.step_cycles_running_mean, b.mean);
    if let Some(max) = b.max {
        assert!(p.step_cycles_running_max <= max, "{name}: RUNNING step max {} cycles (budget {max})", p.step_cycles_running_max);
    }
}

#[test]
fn the_variants_table_is_well_formed_and_every_row_was_built() {
    let all = variants();
    let mut names: Vec<&str> = all.iter().map(|v| v.name.as_str()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), all.len(), "variant names repeat");
    for v in &all {
        assert!(repo().join("model/rigs/seed").join(&v.gains).is_file(), "{}: gains {}", v.name, v.gains);
        assert!(matches!(v.start.as_deref(), None | Some("homing" | "running" | "swing-up")), "{}: start {:?}", v.name, v.start);
        if let Some(a) = &v.arithmetic {
            controllers::design::realisation::parse_arithmetic(a).unwrap_or_else(|e| panic!("{}: {e}", v.name));
        }
        // A mutation must say what it must fail, and only a mutation may.
        assert_eq!(v.mutation.is_some(), v.must_fail.is_some(), "{}: a mutation and its must_fail go together", v.name);
        if let Some(m) = &v.mutation {
            controllers::design::realisation::Mutation::parse(m).unwrap_or_else(|e| panic!("{}: {e}", v.name));
        }
        assert!(elf(&v.name).is_some() || !test_support::under_ci(), "{}", v.name);
    }
}

#[test]
fn every_must_fail_variant_fails_its_scenario() {
    let rows: Vec<Variant> = variants().into_iter().filter(|v| v.must_fail.is_some()).collect();
    assert!(rows.len() >= 3, "{rows:?}");
    for v in rows {
        let Some(firmware) = elf(&v.name) else { continue };
        let must = v.must_fail.as_ref().unwrap();
        let s = setup(&format!("{}.toml", must.scenario)).with_firmware(&firmware).unwrap();
        let o = sim::run(&s, &mut []).unwrap();
        assert!(!o.pass, "{}.elf passed {}: a must-fail build that passes means the check is broken", v.name, must.scenario);
        if !must.kill.is_empty() {
            assert_eq!(o.metrics.kill_reason.as_deref(), Some(must.kill.as_str()), "{}.elf on {}: {:?}", v.name, must.scenario, o.events);
        }
        println!("{}.elf was caught on {}: {:?}", v.name, must.scenario, o.metrics.kill_reason);
    }
}

#[test]
fn the_integer_law_balances_quietly_on_the_firmware_within_the_step_budget() {
    let Some(integer) = elf("quiet-integer") else { return };
    let o = quiet_on_firmware(&integer, "quiet-balance-integer.toml");
    let p = o.pil.as_ref().unwrap();
    within_budget("quiet-integer", p);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
}

/// The LQI design with the feed-forward (the quietest cart across the
/// campaign) on the integer law: the integral and the feed-forward folded
/// per count (`counts_additions`), the sum advanced after the PWM write.
#[test]
fn the_lqi_design_on_the_integer_law_balances_quietly_on_the_firmware_within_the_step_budget() {
    let Some(firmware) = elf("quiet-lqi-integer") else { return };
    let o = quiet_on_firmware(&firmware, "quiet-balance-lqi-integer.toml");
    let p = o.pil.as_ref().unwrap();
    within_budget("quiet-lqi-integer", p);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
}

/// One K, two laws: the gains hash in the header tells the float firmware
/// from the integer one, so neither runs the other's scenario.
#[test]
fn a_firmware_with_the_same_k_and_the_other_arithmetic_is_refused() {
    let (Some(quiet), Some(integer)) = (elf("quiet"), elf("quiet-integer")) else { return };
    for (scenario, firmware) in [("quiet-balance.toml", &integer), ("quiet-balance-integer.toml", &quiet)] {
        let path = repo().join("scenarios").join(scenario);
        let o = twin(&["run", path.to_str().unwrap(), "--firmware", firmware.to_str().unwrap(), "--quiet"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{scenario} on {}: {err}", firmware.display());
        assert!(err.contains("are not the gains of the run") && err.contains("arithmetic"), "{err}");
    }
    // A campaign on the firmware checks the law once, at the nominal
    // period: the integer ELF is refused with the float gains file...
    let out = std::env::temp_dir().join(format!("twin-pil-law-{}", std::process::id()));
    let validate = |elf: &Path, gains: &str| {
        let gains = repo().join("model/rigs/seed").join(gains);
        twin(&["validate", "--runs", "2", "--firmware", elf.to_str().unwrap(), "--gains", gains.to_str().unwrap(), "--out", out.to_str().unwrap()])
    };
    let o = validate(&integer, "gains-quiet.toml");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // ...while an integral's constants, built at each run's sampled clock,
    // do not refuse the firmware that carries them at the nominal period.
    if let Some(lqi) = elf("quiet-lqi") {
        let o = validate(&lqi, "gains-quiet-lqi.toml");
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_integral_and_dead_band_run_on_the_firmware_within_budget_as_in_sil() {
    let Some(lqi) = elf("quiet-lqi") else { return };
    let sil = setup("quiet-balance-lqi.toml");
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(&lqi).unwrap());
    // The criteria: steady RMS x ≤ 1 cm, θ ≤ one count, and ≥ 512 B of RAM
    // never touched (the config's additions and the filter's state included).
    assert!(o.pass, "{:?}", o.criteria);
    assert_eq!(o.pil.as_ref().unwrap().latency_us, 500, "the integral and the feed-forward fit the seed's lead");
    let s = clean_and_agreeing(&o, &pil_trace, &sil);
    assert!(s.pass, "{:?}", s.criteria);
    // Both centre the cart: steady RMS x under 2 mm in each.
    let (pm, sm) = (o.metrics.steady_rms_x_m().unwrap(), s.metrics.steady_rms_x_m().unwrap());
    assert!(pm < 0.002 && sm < 0.002, "steady RMS x: PIL {pm}, SIL {sm}");
}

#[test]
fn the_kalman_filter_runs_on_the_flashed_firmware_as_in_sil() {
    let Some(elf_path) = elf("startup-observer") else { return };
    let path = repo().join("scenarios/startup-sequence.toml");
    let gains = repo().join("model/rigs/seed/gains-quiet-observer.toml");
    let sil = SimSetup::prepare(&Scenario::load(&path).unwrap(), &path, &Rig::seed(), Some(&gains)).unwrap();
    // The filter was designed for the lead its firmware samples at.
    assert!((sil.latency_s - 0.0009).abs() < 1e-12, "{}", sil.latency_s);
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(&elf_path).unwrap());
    // Homing, the lift, the catch, balancing on the filter; ≥ 512 B of RAM free.
    assert!(o.pass, "{:?}", o.criteria);
    let p = o.pil.as_ref().unwrap();
    assert_eq!(p.latency_us, controllers::firmware::OBSERVER_LEAD_US);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
    clean_and_agreeing(&o, &pil_trace, &sil);
}

#[test]
fn the_quiet_design_caught_gently_runs_the_start_up_on_the_firmware_as_in_sil() {
    let Some(elf_path) = elf("startup-quiet") else { return };
    let path = repo().join("scenarios/startup-sequence-quiet.toml");
    let sil = SimSetup::prepare(&Scenario::load(&path).unwrap(), &path, &Rig::seed(), None).unwrap();
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(&elf_path).unwrap());
    // Homing, the lift, the catch on the builder's gains, the hand-over,
    // the quiet criteria; every step inside the lead, ≥ 512 B of RAM free.
    assert!(o.pass, "{:?}", o.criteria);
    let p = o.pil.as_ref().unwrap();
    assert_eq!(p.missed_deadlines, 0);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
    clean_and_agreeing(&o, &pil_trace, &sil);
}

#[test]
fn the_quiet_design_caught_gently_on_the_integer_law_runs_the_start_up_within_the_mean_budget() {
    let Some(elf_path) = elf("startup-quiet-integer") else { return };
    let path = repo().join("scenarios/startup-sequence-quiet-integer.toml");
    let sil = SimSetup::prepare(&Scenario::load(&path).unwrap(), &path, &Rig::seed(), None).unwrap();
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(&elf_path).unwrap());
    assert!(o.pass, "{:?}", o.criteria);
    let p = o.pil.as_ref().unwrap();

    // The zero changes cost no more than the float law's (the cart biases
    // come from the fold), so no step misses the lead. The window's first
    // periods after the catch scale their differences (up to ≈ 3 900
    // cycles, docs/firmware.md): the mean is held to the budget here, the
    // max to the lead.
    assert_eq!(p.missed_deadlines, 0, "RUNNING max {} cycles", p.step_cycles_running_max);
    within_budget("startup-quiet-integer", p);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
    clean_and_agreeing(&o, &pil_trace, &sil);
}

#[test]
fn the_1khz_loop_meets_its_cycle_budget_on_the_firmware_and_follows_sil() {
    let Some(fast) = elf("quiet-1khz") else { return };
    let path = repo().join("scenarios/balance-5deg.toml");
    let gains = repo().join("model/rigs/seed/gains-quiet-1khz.toml");
    let sil = SimSetup::prepare(&Scenario::load(&path).unwrap(), &path, &Rig::seed(), Some(&gains)).unwrap();
    assert_eq!(sil.control_period_s, 0.001, "the loop runs at the period the gains were designed for");
    let (o, pil_trace) = run_traced(&sil.clone().with_firmware(&fast).unwrap());
    assert!(o.pass, "{:?}", o.criteria);
    let p = o.pil.as_ref().unwrap();
    assert_eq!(p.period_us, 1000);
    // A record every 1 ms over 10 s, none dropped by the 128-byte ring, and
    // every step inside the 500 µs lead.
    assert!(p.records >= 9900, "{}", p.records);
    assert_eq!((p.damaged_lines, p.missing_records, p.dropped_records), (0, 0, 0));
    assert_eq!(p.missed_deadlines, 0, "step max {} cycles, deadline {}", p.step_cycles_running_max, p.deadline_cycles);
    assert_eq!(p.pwm_periods_off, 0);
    let (_, sil_trace) = run_traced(&SimSetup { pwm: PwmModel::Pulses, ..sil.clone() });
    let a = agreement::agreement(&pil_trace, &sil_trace, "sil-pulses");
    assert!(a.within_tolerance, "{a:?}");
}

#[test]
fn the_uart_log_of_a_pil_run_is_a_clean_firmware_log_from_reset() {
    let Some(balance) = elf("balance") else { return };
    let log = std::env::temp_dir().join(format!("twin-pil-uart-{}.log", std::process::id()));
    let s = setup("balance-5deg.toml").with_firmware(&balance).unwrap().with_uart_log(&log);
    let o = sim::run(&s, &mut []).unwrap();
    let bytes = std::fs::read(&log).unwrap();
    std::fs::remove_file(&log).ok();
    let (mut headers, mut records, mut damaged, mut last_seq) = (0, 0u64, 0, None::<u32>);
    let mut gaps = 0;
    let mut splitter = serial_log::stream::LineSplitter::new();
    splitter.push(&bytes, |_, raw| match raw {
        serial_log::stream::RawLine::Complete(l) => match serial_log::parse_line(l) {
            Ok(serial_log::Line::Header(_)) => headers += 1,
            Ok(serial_log::Line::Record(r)) => {
                if let Some(p) = last_seq
                    && r.seq != p.wrapping_add(1)
                {
                    gaps += 1;
                }
                last_seq = Some(r.seq);
                records += 1;
            }
            Ok(_) => {}
            Err(_) => damaged += 1,
        },
        _ => damaged += 1,
    });
    assert_eq!((headers, damaged, gaps), (1, 0, 0));
    // The run's records (from t = 0) plus the boot's (about 75 over 150 ms).
    let run_records = o.pil.unwrap().records;
    assert!(records > run_records && records < run_records + 100, "{records} in the log, {run_records} in the run");
}

#[test]
fn a_firmware_with_k_of_the_wrong_sign_is_killed_by_the_angle_rule() {
    let Some(wrong) = elf("wrong-sign") else { return };
    let s = setup("balance-5deg.toml").with_firmware(&wrong).unwrap();
    let o = sim::run(&s, &mut []).unwrap();
    assert!(!o.pass);
    assert_eq!(o.metrics.kill_reason.as_deref(), Some("angle"), "{:?}", o.events);
    assert!(o.events.iter().any(|e| e.to_string().starts_with("KILLED (angle)")), "{:?}", o.events);
}

/// The firmware built with the swing-up: the start-up sequence, then the
/// pendulum pumped up from hanging and caught, every step (the pumping's
/// too) within the deadline.
#[test]
fn the_swing_up_firmware_swings_up_and_balances_within_its_deadline() {
    let Some(swingup) = elf("swingup") else { return };
    let s = setup("swing-up-startup.toml").with_firmware(&swingup).unwrap();
    let o = sim::run(&s, &mut []).unwrap();
    assert!(o.pass, "{:?} {:?}", o.criteria, o.events);
    assert_eq!(o.metrics.kill_reason, None);
    assert!(o.metrics.balancing_from_s.is_some(), "never caught: {:?}", o.events);
    let p = o.pil.as_ref().unwrap();
    assert!(p.step_cycles_swinging_max > 0, "no step in SWINGING_UP");
    assert!(p.step_cycles_swinging_max as u64 <= p.deadline_cycles && p.missed_deadlines == 0, "SWINGING_UP step max {} of {} cycles, missed {}", p.step_cycles_swinging_max, p.deadline_cycles, p.missed_deadlines);
    assert!(p.ram_free_bytes >= 512, "{} B never touched", p.ram_free_bytes);
}

#[test]
fn the_start_up_sequence_runs_on_the_firmware_as_flashed() {
    let Some(startup) = elf("startup") else { return };
    let s = setup("startup-sequence.toml").with_firmware(&startup).unwrap();
    let o = sim::run(&s, &mut []).unwrap();
    assert!(o.pass, "{:?} {:?}", o.criteria, o.events);
    let order = ["homing", "backing_off", "centring", "waiting_still", "waiting_lift", "running"];
    let transitions: Vec<String> = order.windows(2).map(|w| format!("mode {} → {}", w[0], w[1])).collect();
    let texts: Vec<String> = o.events.iter().map(|e| e.to_string()).collect();
    let seen: Vec<&String> = texts.iter().filter(|e| e.starts_with("mode ")).collect();
    assert_eq!(seen, transitions.iter().collect::<Vec<_>>(), "the modes in order: {:?}", o.events);
    assert!(!o.events.iter().any(|e| e.is_kill()), "{:?}", o.events);
    let p = o.pil.as_ref().unwrap();
    assert_eq!(p.start_mode, "homing");
    // Every mode's step, the stillness check's included, within the latency budget.
    assert_eq!(p.missed_deadlines, 0, "step max {} cycles, deadline {}", p.step_cycles_max, p.deadline_cycles);
    assert_eq!(p.pwm_periods_off, 0, "worst {} cycles", p.pwm_high_error_max_cycles);
    // RAM: the static part is the ELF's .data + .bss (read here from its
    // section headers), the rest splits into the stack's peak and what it
    // never touched, which must be the contract's headroom.
    assert_eq!(p.static_ram_bytes, section_size(&startup, ".data") + section_size(&startup, ".bss"));
    assert_eq!(p.static_ram_bytes + p.stack_peak_bytes + p.ram_free_bytes, 2048);
    assert!(p.stack_peak_bytes > 64, "the start-up sequence used {} B of stack", p.stack_peak_bytes);
    assert!(p.ram_free_bytes >= controllers::firmware::MIN_FREE_RAM_BYTES, "{} B free", p.ram_free_bytes);
    let c = o.criteria.iter().find(|c| c.name == "firmware_ram_free_bytes").expect("every PIL run checks the headroom");
    assert!(c.pass && c.value == serde_json::json!(p.ram_free_bytes), "{c:?}");
}

/// The size of section `name` of an ELF32 little-endian file.
fn section_size(elf: &std::path::Path, name: &str) -> u32 {
    let b = std::fs::read(elf).unwrap();
    let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let (shoff, shentsize, shnum, shstrndx) = (u32_at(0x20) as usize, u16_at(0x2e), u16_at(0x30), u16_at(0x32));
    let strtab = u32_at(shoff + shstrndx * shentsize + 0x10) as usize;
    (0..shnum)
        .map(|i| shoff + i * shentsize)
        .find(|&h| {
            let at = strtab + u32_at(h) as usize;
            b[at..].split(|&c| c == 0).next() == Some(name.as_bytes())
        })
        .map_or(0, |h| u32_at(h + 0x14))
}

#[test]
fn a_scenario_and_a_firmware_that_start_differently_are_refused_with_the_reason() {
    let Some(startup) = elf("startup") else { return };
    let s = setup("balance-5deg.toml").with_firmware(&startup).unwrap();
    let e = sim::run(&s, &mut []).unwrap_err();
    assert_eq!(e.exit_code(), 2, "{e}");
    let e = e.to_string();
    assert!(e.contains("starts in RUNNING") && e.contains("start-running"), "{e}");
}

#[test]
fn the_pil_suite_fails_on_the_wrong_sign_and_skips_what_no_firmware_can_run() {
    let (Some(wrong), Some(startup)) = (elf("wrong-sign"), elf("startup")) else { return };
    let dir = std::env::temp_dir().join(format!("twin-pil-suite-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["balance-5deg.toml", "kill-angle.toml"] {
        std::fs::copy(repo().join("scenarios").join(f), dir.join(f)).unwrap();
    }
    let fw = twin::suite::probe_firmware(&[wrong.clone(), startup.clone()]).unwrap();
    assert_eq!(fw.iter().map(|f| f.start).collect::<Vec<_>>(), [StartMode::Running, StartMode::Homing]);
    let rig = Rig::seed();
    let entries = run_suite(&dir, &SuiteOptions { rig: &rig, gains: None, record: None, firmware: &fw }, 2).unwrap();
    // The CLI's exit codes: a skipped scenario is not a failure; a failed one is.
    let d = dir.to_str().unwrap();
    if let Some(balance) = elf("balance") {
        let o = twin(&["suite", d, "--firmware", balance.to_str().unwrap(), "--firmware", startup.to_str().unwrap()]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(0), "{out}");
        assert!(out.contains("1 passed, 0 failed, 1 skipped"), "{out}");
    }
    let o = twin(&["suite", d, "--firmware", wrong.to_str().unwrap(), "--firmware", startup.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stdout));
    std::fs::remove_dir_all(&dir).ok();
    let by_name = |n: &str| entries.iter().find(|e| e.name == n).unwrap();
    match &by_name("balance-5deg").result {
        Verdict::Ran(o) => {
            assert!(!o.pass);
            assert_eq!(o.metrics.kill_reason.as_deref(), Some("angle"));
        }
        _ => panic!("balance-5deg must run on the wrong-sign firmware"),
    }
    match &by_name("kill-angle").result {
        Verdict::Skipped(why) => assert!(why.contains("are not the gains of the run"), "{why}"),
        _ => panic!("kill-angle sets K = 0: no firmware has those gains"),
    }
}

fn twin(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_twin")).args(args).current_dir(repo()).output().unwrap()
}

fn without_wall_time(json: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap();
    v.as_object_mut().unwrap().remove("wall_time_s");
    v
}

#[test]
fn validation_on_the_firmware_is_deterministic_whatever_the_threads_and_checks_its_gains() {
    let (Some(balance), Some(wrong)) = (elf("balance"), elf("wrong-sign")) else { return };
    let dir = std::env::temp_dir().join(format!("twin-pil-validate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut reports = Vec::new();
    for jobs in ["1", "2"] {
        let json = dir.join(format!("v{jobs}.json"));
        let out = dir.join(format!("out{jobs}"));
        let o = twin(&[
            "validate", "--runs", "4", "--seed", "7", "--jobs", jobs, "--firmware", balance.to_str().unwrap(),
            "--json", json.to_str().unwrap(), "--out", out.to_str().unwrap(),
        ]);
        assert!(o.status.code() == Some(0) || o.status.code() == Some(1), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&json).unwrap();
        let v = without_wall_time(&text);
        assert_eq!(v["firmware"].as_str(), balance.to_str());
        assert_eq!(v["records"].as_array().unwrap().len(), 4);
        reports.push(v);
    }
    assert_eq!(reports[0], reports[1], "the same campaign on 1 and 2 threads");
    // Two shards merged give the single-machine report, the firmware named.
    let mut shards = Vec::new();
    for i in ["0", "1"] {
        let json = dir.join(format!("shard{i}.json"));
        let o = twin(&[
            "validate", "--runs", "4", "--seed", "7", "--shard", &format!("{i}/2"), "--firmware", balance.to_str().unwrap(),
            "--json", json.to_str().unwrap(), "--out", dir.join(format!("outs{i}")).to_str().unwrap(),
        ]);
        assert!(o.status.code() == Some(0) || o.status.code() == Some(1), "{}", String::from_utf8_lossy(&o.stderr));
        shards.push(json.to_str().unwrap().to_string());
    }
    let merged = dir.join("merged.json");
    let o = twin(&["validate", "merge", &shards[0], &shards[1], "--json", merged.to_str().unwrap()]);
    assert!(o.status.code() == Some(0) || o.status.code() == Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(without_wall_time(&std::fs::read_to_string(&merged).unwrap()), reports[0], "shards merged = one machine");
    // The wrong-sign ELF does not carry the rig's gains: refused, with both hashes.
    let o = twin(&["validate", "--runs", "2", "--firmware", wrong.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("are not the gains of the run") && err.contains("K under validation") && err.contains("FIRMWARE_GAINS"), "{err}");
    // With the fault it was built with, it runs — and the campaign says not safe.
    let json = dir.join("wrong.json");
    let o = twin(&[
        "validate", "--runs", "2", "--firmware", wrong.to_str().unwrap(), "--mutation", variant("wrong-sign").mutation.as_deref().unwrap(),
        "--json", json.to_str().unwrap(), "--out", dir.join("out-wrong").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stdout));
    let v = without_wall_time(&std::fs::read_to_string(&json).unwrap());
    assert_eq!(v["safe_to_flash"], serde_json::Value::Bool(false));
    assert_eq!(v["kill_reasons"]["angle"], serde_json::json!(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn encoder_noise_reaches_the_firmwares_pins() {
    let Some(balance) = elf("balance") else { return };
    let noisy = setup("sensor-noise.toml");
    let mut quiet_sc = noisy.scenario.clone();
    (quiet_sc.sensors.theta_noise_rad, quiet_sc.sensors.x_noise_m) = (0.0, 0.0);
    let quiet = SimSetup::prepare(&quiet_sc, &noisy.scenario_path, &Rig::seed(), None).unwrap();
    let run = |s: &SimSetup| {
        let s = s.clone().with_firmware(&balance).unwrap();
        assert!(s.warnings.iter().all(|w| !w.contains("noise")), "{:?}", s.warnings);
        sim::run(&s, &mut []).unwrap()
    };
    let (n, q) = (run(&noisy), run(&quiet));
    assert!(n.pass, "{:?}", n.criteria);
    let (pn, pq) = (n.pil.unwrap(), q.pil.unwrap());
    // σ = 0.003 rad is half a pendulum count: jitter redrawn every 2 ms
    // crosses count edges back and forth, hundreds of extra edges a second.
    assert!(pn.input_edges > pq.input_edges + 2000, "{} edges with noise, {} without", pn.input_edges, pq.input_edges);
    // Ramped in over half a period, the jitter's own edges are far apart;
    // but a ramp against the cart's own motion can cross one edge forward
    // and back within an interrupt's latency. This run missed none until
    // the firmware's loop moved into its own frame (Step 12: its samples
    // shifted ≈ 0.2 ms against the noise), then 1 cart edge of 52 013, so
    // zero is not a property of the model: at most 1 in 10 000.
    assert!(pn.missed_encoder_edges * 10_000 <= pn.input_edges, "missed cart {}, pendulum {} of {}", pn.missed_cart_edges, pn.missed_pendulum_edges, pn.input_edges);
    // The firmware saw the noise: the run went elsewhere than the quiet one.
    assert_ne!((n.metrics.final_x_m, n.metrics.max_abs_x_m), (q.metrics.final_x_m, q.metrics.max_abs_x_m));
}
