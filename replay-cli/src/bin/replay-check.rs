//! `replay-check FILE [--min-records N] [--mode CODE]... [--max-cycles N]`: checks a captured
//! telemetry log (e.g. simavr's UART output with the colour codes stripped)
//! and prints a summary with the step-cycle figures per mode.
//!
//! Exit 0 when the log has a header, at least N records (default 100),
//! every line after the header parses, the sequence is unbroken or its gaps
//! are counted as dropped, and every `--mode` code (H, B, C, S, L, R, l, t,
//! a) occurs in the records, and no record's `step_cycles` is above
//! `--max-cycles` (a cycle budget: simavr counts cycles exactly, so this is
//! deterministic, not a timing); 1 when a check fails; 2 on bad usage.

use std::process::ExitCode;

use replay::capture::summarize;

fn usage(message: &str) -> ExitCode {
    eprintln!("replay-check: {message}\nusage: replay-check FILE|- [--min-records N] [--mode CODE]... [--max-cycles N]");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut file = None;
    let mut min_records: usize = 100;
    let mut modes: Vec<char> = Vec::new();
    let mut max_cycles: Option<u32> = None;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--min-records" => match args.next().and_then(|v| v.parse().ok()) {
                Some(n) => min_records = n,
                None => return usage("--min-records needs a whole number"),
            },
            "--max-cycles" => match args.next().and_then(|v| v.parse().ok()) {
                Some(n) => max_cycles = Some(n),
                None => return usage("--max-cycles needs a whole number"),
            },
            "--mode" => match args.next().map(|v| v.chars().collect::<Vec<_>>()) {
                Some(c) if c.len() == 1 => modes.push(c[0]),
                _ => return usage("--mode needs one mode code character"),
            },
            _ if file.is_none() => file = Some(arg),
            _ => return usage(&format!("unexpected argument '{arg}'")),
        }
    }
    let Some(file) = file else { return usage("no capture file given") };
    let bytes = if file == "-" {
        let mut v = Vec::new();
        if let Err(e) = std::io::Read::read_to_end(&mut std::io::stdin(), &mut v) {
            return usage(&format!("reading stdin: {e}"));
        }
        v
    } else {
        match std::fs::read(&file) {
            Ok(b) => b,
            Err(e) => return usage(&format!("{file}: {e}")),
        }
    };

    let s = summarize(&bytes);
    let mut failures: Vec<String> = Vec::new();
    match &s.header {
        Some(h) => println!(
            "header: proto {} fw {} rig {} (fingerprint {}) gains {} period {} us latency {} us baud {} start {} reset flags {}",
            h.protocol, h.firmware, h.rig_id, h.rig_fingerprint, h.gains_hash, h.period_us, h.latency_us, h.baud,
            h.start_mode.as_str(), h.reset_flags),
        None => failures.push("no valid header line".to_string()),
    }
    println!("lines skipped before the header: {}", s.skipped_before_header);
    println!("records: {} (seq gaps {}, dropped counter at the end {})", s.records, s.seq_gaps, s.dropped_last);
    if let (Some(lo), Some(hi)) = (s.dt_us_min, s.dt_us_max) {
        println!("t_us step between records: {lo}..={hi} us");
    }
    for e in &s.events {
        println!("event: seq {:x} t {:x} us {:?}", e.seq, e.t_us, e.event);
    }
    for (code, c) in &s.cycles {
        println!("mode {code}: {} records, step cycles min {} mean {:.0} max {}", c.records, c.min, c.mean(), c.max);
    }
    for (line, e) in &s.errors {
        failures.push(format!("line {line}: {e}"));
    }
    for (line, p) in &s.sequence_problems {
        failures.push(format!("line {line}: {p}"));
    }
    if s.records < min_records {
        failures.push(format!("{} records: expected at least {min_records}", s.records));
    }
    for m in modes {
        if !s.cycles.iter().any(|(c, _)| *c == m) {
            failures.push(format!("no record in mode '{m}'"));
        }
    }
    if let Some(budget) = max_cycles {
        for (code, c) in &s.cycles {
            if u32::from(c.max) > budget {
                failures.push(format!("mode {code}: step cycles up to {}, above --max-cycles {budget}", c.max));
            }
        }
    }
    if let (Some(h), Some(lo), Some(hi)) = (&s.header, s.dt_us_min, s.dt_us_max) {
        // The sample instants are one timer period apart; micros() is read
        // a few µs after the tick, so allow a little jitter.
        let tol = h.period_us / 50;
        if lo + tol < h.period_us || hi > h.period_us + tol {
            failures.push(format!("record spacing {lo}..={hi} us: expected {} us ± {tol}", h.period_us));
        }
    }
    if failures.is_empty() {
        println!("replay-check: OK");
        ExitCode::SUCCESS
    } else {
        for f in &failures {
            eprintln!("replay-check: FAIL: {f}");
        }
        ExitCode::from(1)
    }
}
