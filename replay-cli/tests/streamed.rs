//! `replay run` on a firmware log streams it (replay::logfile): the same
//! numbers, notes and CSV as the whole-trace replay, bit for bit, in both
//! loop modes and for either segment of a log with two boots and damage;
//! and its memory does not grow with the log.

use controllers::Mode;
use controllers::telemetry::{Header, Record, encode_header, encode_record};
use model::Rig;
use replay::fwlog::{SegmentChoice, read_firmware_log};
use replay::logfile::replay_log_file;
use replay::output::write_csv;
use replay::rows::{CsvRows, RowSink};
use replay::run::{LoopMode, ReplayOptions, replay};

fn header(start: Mode, buf: &mut Vec<u8>) {
    let h = Header {
        firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: controllers::firmware::GainsHash(0x327a_0021), period_us: 2000, latency_us: 500, baud: 1_000_000, start_mode: start, swing_up: false, reset_flags: 1,
    };
    let mut line = [0u8; 300];
    let n = encode_header(&h, &mut line).unwrap();
    buf.extend_from_slice(&line[..n]);
}

/// `n` records 2 ms apart: a cart swinging ±`amp` counts, the pendulum
/// wobbling, a duty that follows; RUNNING from record `running_from`.
fn records(n: u32, amp: f64, running_from: u32, buf: &mut Vec<u8>) {
    let mut line = [0u8; 128];
    for seq in 0..n {
        let ph = seq as f64 * std::f64::consts::TAU / 1500.0;
        let r = Record {
            seq, t_us: seq.wrapping_mul(2000).wrapping_add(7), mode: if seq >= running_from { Mode::Running } else { Mode::WaitingLift },
            cart_counts: (amp * ph.sin()) as i32, pendulum_counts: (8.0 * (3.0 * ph).cos()) as i32, duty: (40.0 * (5.0 * ph).sin()) as i16,
            limit_switch: false, dropped: 0, step_cycles: 3000,
        };
        let k = encode_record(&r, &mut line).unwrap();
        buf.extend_from_slice(&line[..k]);
    }
}

/// Two boots (the second longer), a garbage line and a cut line between.
fn two_boot_log() -> Vec<u8> {
    let mut log = Vec::new();
    header(Mode::Running, &mut log);
    records(1500, 120.0, 0, &mut log);
    log.extend_from_slice(b"#### noise on the line\nD,12,3");
    log.push(b'\n');
    header(Mode::Homing, &mut log);
    records(4000, 200.0, 900, &mut log);
    log
}

fn check_equal(path: &std::path::Path, rig: &Rig, opts: &ReplayOptions, choice: SegmentChoice, dir: &std::path::Path, name: &str) -> LoopMode {
    let (trace, _) = read_firmware_log(std::fs::File::open(path).unwrap(), rig, &path.display().to_string(), choice, 10).unwrap();
    let whole = replay(&trace, rig, opts).unwrap();
    let whole_csv = dir.join(format!("{name}-whole.csv"));
    write_csv(&whole_csv, &whole).unwrap();
    let streamed_csv = dir.join(format!("{name}-streamed.csv"));
    let mut rows = CsvRows::create(&streamed_csv, true).unwrap();
    let (streamed, analyzer) = replay_log_file(path, rig, opts, choice, 10, &mut rows as &mut dyn RowSink).unwrap();
    assert!(streamed.traces.is_none(), "{name}: a streamed replay keeps no traces");
    assert_eq!(analyzer.damage, trace.damage, "{name}");
    assert_eq!(analyzer.lines, trace.lines, "{name}");
    assert_eq!(format!("{:?}", streamed.twin), format!("{:?}", whole.twin), "{name}: the twin's scores");
    assert_eq!(format!("{:?}", streamed.fit), format!("{:?}", whole.fit), "{name}: the fit's scores");
    assert_eq!(streamed.notes, whole.notes, "{name}");
    assert_eq!((streamed.mode, streamed.first, streamed.samples, streamed.duration_s), (whole.mode, whole.first, whole.samples, whole.duration_s), "{name}");
    assert_eq!(format!("{:?}", streamed.initial), format!("{:?}", whole.initial), "{name}");
    assert_eq!(streamed.controller_mismatches, whole.controller_mismatches, "{name}");
    let (a, b) = (std::fs::read(&whole_csv).unwrap(), std::fs::read(&streamed_csv).unwrap());
    assert!(a.len() > 1000 && a == b, "{name}: the CSVs differ ({} and {} bytes)", a.len(), b.len());
    assert!(whole.twin.x.lag_s.is_some(), "{name}: long enough for the lag search");
    streamed.mode
}

#[test]
fn a_streamed_replay_is_the_whole_trace_replay() {
    let dir = test_support::scratch("replay-streamed");
    let path = dir.join("two-boots.log");
    std::fs::write(&path, two_boot_log()).unwrap();
    let rig = Rig::seed();
    let auto = ReplayOptions::default();
    let open = ReplayOptions { mode: Some(LoopMode::OpenLoop), ..ReplayOptions::default() };
    assert_eq!(check_equal(&path, &rig, &auto, SegmentChoice::Longest, &dir, "longest"), LoopMode::ClosedLoop);
    assert_eq!(check_equal(&path, &rig, &open, SegmentChoice::Longest, &dir, "longest-open"), LoopMode::OpenLoop);
    assert_eq!(check_equal(&path, &rig, &auto, SegmentChoice::Index(0), &dir, "first"), LoopMode::ClosedLoop);
    let latency = ReplayOptions { latency_s: Some(0.0013), mode: Some(LoopMode::OpenLoop), ..ReplayOptions::default() };
    check_equal(&path, &rig, &latency, SegmentChoice::Index(0), &dir, "first-open-latency");
}

/// A one-boot RUNNING log of about `bytes`.
fn big_log(path: &std::path::Path, bytes: usize) {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut head = Vec::new();
    header(Mode::Running, &mut head);
    out.write_all(&head).unwrap();
    let (mut written, mut seq) = (head.len(), 0u32);
    let mut chunk = Vec::new();
    while written < bytes {
        chunk.clear();
        let mut line = [0u8; 128];
        for _ in 0..1000 {
            let ph = seq as f64 * std::f64::consts::TAU / 1500.0;
            let r = Record {
                seq, t_us: seq.wrapping_mul(2000), mode: Mode::Running, cart_counts: (200.0 * ph.sin()) as i32, pendulum_counts: (8.0 * (3.0 * ph).cos()) as i32,
                duty: (40.0 * (5.0 * ph).sin()) as i16, limit_switch: false, dropped: 0, step_cycles: 3000,
            };
            let k = encode_record(&r, &mut line).unwrap();
            chunk.extend_from_slice(&line[..k]);
            seq += 1;
        }
        out.write_all(&chunk).unwrap();
        written += chunk.len();
    }
    out.flush().unwrap();
}

/// The largest resident set of any child waited for so far, KiB.
fn children_peak_rss_kib() -> i64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage fills the struct it is given.
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) }, 0);
    usage.ru_maxrss
}

#[test]
fn memory_does_not_grow_with_the_log() {
    // Two logs ten times apart (1 and 10 MB: 0.5 and 5 minutes at 500 Hz),
    // replayed closed-loop with every output: the larger may not need more
    // than a few MiB above the smaller (the whole-trace replay needed
    // 5.9 bytes per byte of log: +53 MiB here). The peak of all children
    // only grows, so the small one runs first.
    let dir = test_support::scratch("replay-streamed-memory");
    let mut peaks = Vec::new();
    for (name, bytes) in [("small", 1_000_000), ("large", 10_000_000)] {
        let log = dir.join(format!("{name}.log"));
        big_log(&log, bytes);
        let out = |ext: &str| dir.join(format!("{name}.{ext}")).display().to_string();
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_replay"))
            .args(["run", log.to_str().unwrap(), "-q", "--json", &out("json"), "--csv", &out("csv"), "--rrd", &out("rrd")])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success(), "replay run {name}: {status}");
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out("json")).unwrap()).unwrap();
        assert_eq!(summary["mode"], "closed_loop");
        let csv_rows = std::fs::read_to_string(out("csv")).unwrap().lines().count() - 1;
        assert_eq!(csv_rows as u64, summary["samples"].as_u64().unwrap(), "{name}: one CSV row per sample");
        peaks.push(children_peak_rss_kib());
        println!("{name}: {} samples, peak RSS so far {} KiB", summary["samples"], peaks.last().unwrap());
    }
    assert!(peaks[1] <= peaks[0] + 8 * 1024, "peak RSS {} KiB for the 10 MB log against {} KiB for the 1 MB one", peaks[1], peaks[0]);
}

#[test]
fn a_refused_firmware_log_leaves_the_outputs_as_they_were() {
    // The streamed replay writes its CSV and recording as it goes, so it
    // makes them; a log refused in the first pass must not get that far and
    // truncate what the user had there. Two refusals: records without any
    // header, and closed loop asked of a log that never reaches RUNNING.
    let dir = test_support::scratch("replay-streamed-refused");
    let mut no_header = Vec::new();
    records(50, 10.0, 0, &mut no_header);
    let mut never_running = Vec::new();
    header(Mode::Homing, &mut never_running);
    records(200, 10.0, u32::MAX, &mut never_running);
    for (name, log, extra, expected) in [("no-header", no_header, &[][..], "header"), ("never-running", never_running, &["--mode", "closed"][..], "RUNNING")] {
        let path = dir.join(format!("{name}.log"));
        std::fs::write(&path, log).unwrap();
        let csv = dir.join(format!("{name}.csv"));
        let rrd = dir.join(format!("{name}.rrd"));
        std::fs::write(&csv, "the user's earlier CSV\n").unwrap();
        let _ = std::fs::remove_file(&rrd);
        let mut args = vec!["run", path.to_str().unwrap(), "-q", "--csv", csv.to_str().unwrap(), "--rrd", rrd.to_str().unwrap()];
        args.extend_from_slice(extra);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_replay")).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: the log was taken: {err}");
        assert!(err.contains(path.to_str().unwrap()) && err.contains(expected), "{name}: the error names neither the file nor what was missing: {err}");
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "the user's earlier CSV\n", "{name}: the CSV was overwritten");
        assert!(!rrd.exists(), "{name}: a recording was made for a refused log");
    }
}
