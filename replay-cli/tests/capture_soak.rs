//! Soak of the capture path: a synthesised firmware log (500 records/s, as
//! the firmware sends them) streamed through a pseudo-terminal into
//! `replay capture --reconnect`, with faults injected on a fixed schedule:
//!
//! - a byte dropped from a line, a bit flipped in a line (line noise);
//! - a reboot mid-line (the line cut, a new header, the sequence from 0);
//! - the port vanishing and coming back (the pty closed, its link removed,
//!   a new pty behind the same link 0.3 s later: a USB adapter pulled and
//!   plugged in again behind `/dev/serial/by-id/`);
//! - the capture killed with SIGKILL and started again with `--append`.
//!
//! It measures the records lost to each kind of fault (a lost record is
//! charged to the fault before it, within 5 s of data; any other loss fails
//! the test), the data lost on SIGKILL (goal ≤ 1 s, the fsync interval),
//! and the capture's resident memory over time.
//!
//! The stream runs `CAPTURE_SOAK_SPEED` times faster than real time (default
//! 20), except the two seconds before the kill, which run at 1× so that the
//! SIGKILL loss is in real seconds. `CAPTURE_SOAK_DATA_S` seconds of data
//! (default 600: 30 s of wall time); docs/replay.md has the figures of the
//! long run (`CAPTURE_SOAK_DATA_S=14400`). The figures are printed as one
//! JSON line (`soak: {...}`).

use std::fs::File;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use controllers::Mode;
use controllers::telemetry::{Header, Record, encode_header, encode_record};
use replay::stream::{Item, LogAnalyzer, read_log};

const RATE_HZ: u64 = 500;
/// One fault every this many records (10 s of data).
const FAULT_EVERY: u64 = 5_000;
/// A lost record is charged to the last fault at most this many records
/// before it (5 s of data).
const CHARGE_WINDOW: u64 = 2_500;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Fault {
    DropByte,
    FlipBit,
    Reboot,
    Vanish,
    Kill,
}

impl Fault {
    const ALL: [Fault; 5] = [Fault::DropByte, Fault::FlipBit, Fault::Reboot, Fault::Vanish, Fault::Kill];

    fn name(self) -> &'static str {
        match self {
            Fault::DropByte => "byte_dropped",
            Fault::FlipBit => "bit_flipped",
            Fault::Reboot => "reboot_mid_line",
            Fault::Vanish => "port_vanished",
            Fault::Kill => "sigkill",
        }
    }
}

mod common;
use common::{Pty, open_pty_pair as open_pty};

/// Points `link` at the pty, atomically (a rename over the old link).
fn link_port(pty: &Pty, link: &Path) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&pty.path, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

/// Starts a capture; its live statistics go to `stderr` (a file: a pipe
/// nobody reads would fill and block it).
fn start_capture(link: &Path, out: &Path, append: bool, stderr: &Path) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_replay"));
    c.args(["capture", "--baud", "1000000", "--reconnect", "--port"]).arg(link).arg("--out").arg(out);
    if append {
        c.arg("--append");
    }
    c.stderr(Stdio::from(File::create(stderr).unwrap())).stdout(Stdio::null());
    // Its own session: a pty it opens can never become its controlling
    // terminal, so closing one (the vanish) sends it no SIGHUP.
    // SAFETY: setsid is async-signal-safe and touches no memory.
    unsafe {
        c.pre_exec(|| if libc::setsid() < 0 { Err(std::io::Error::last_os_error()) } else { Ok(()) });
    }
    c.spawn().expect("replay capture starts")
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn header_line(reset_flags: u8) -> Vec<u8> {
    let h = Header {
        firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: controllers::firmware::GainsHash(0x327a_0021), period_us: 2000, latency_us: 500, baud: 1_000_000,
        start_mode: Mode::Running, swing_up: false, reset_flags,
    };
    let mut buf = [0u8; 300];
    let n = encode_header(&h, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn record_line(seq: u32, i: u64) -> Vec<u8> {
    let phase = i as f64 * 2.0 * std::f64::consts::PI / 1500.0;
    let r = Record {
        seq, t_us: seq.wrapping_mul(2000), mode: Mode::Running,
        cart_counts: (200.0 * phase.sin()) as i32, pendulum_counts: (8.0 * (3.0 * phase).cos()) as i32,
        duty: (40.0 * (5.0 * phase).sin()) as i16, limit_switch: false, dropped: 0, step_cycles: 3700,
    };
    let mut buf = [0u8; 128];
    let n = encode_record(&r, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// (segment, seq) of every good record in a captured file.
fn captured(file: &Path) -> (Vec<(usize, u64)>, LogAnalyzer) {
    let mut got = Vec::new();
    let analyzer = read_log(File::open(file).unwrap(), 8, |item| {
        if let Item::Record(r) = item {
            got.push((r.segment, u64::from(r.record.seq)));
        }
    })
    .unwrap();
    (got, analyzer)
}

fn env_or(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
#[ignore = "long tier (.ci/long): a soak of the capture under faults, 39 s"]
fn capture_soak_with_faults() {
    let data_s = env_or("CAPTURE_SOAK_DATA_S", 600.0);
    let speed = env_or("CAPTURE_SOAK_SPEED", 20.0);
    // The ptys this test opens may become its controlling terminal (openpty
    // opens the slave without O_NOCTTY): closing one must not hang it up.
    // SAFETY: setting a signal's disposition to SIG_IGN.
    unsafe { libc::signal(libc::SIGHUP, libc::SIG_IGN) };
    let Some(first) = open_pty() else {
        test_support::skip("capture_soak_with_faults", "openpty is not available here");
        return;
    };
    let dir = std::env::temp_dir().join(format!("replay-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("ttyACM-by-id");
    let out = dir.join("soak.log");
    link_port(&first, &link);
    let mut pty = Some(first);
    let stderr_files = [dir.join("capture-1.stderr"), dir.join("capture-2.stderr")];
    let mut child = start_capture(&link, &out, false, &stderr_files[0]);
    let deadline = Instant::now() + Duration::from_secs(10);
    while !out.exists() {
        assert!(Instant::now() < deadline, "the capture did not open its port");
        std::thread::sleep(Duration::from_millis(10));
    }

    let total = (data_s * RATE_HZ as f64) as u64;
    let mut rng = Rng(0x5eed_cafe_f00d_0001);
    // The kill lands in the middle of one fault slot chosen in advance, in
    // the first half (the capture started after it is the one whose memory
    // is watched longest).
    let slots = total / FAULT_EVERY;
    assert!(slots >= 10, "CAPTURE_SOAK_DATA_S too short: at least 100 s of data for one fault of each kind");
    let kill_slot = 3 + 4 * rng.below((slots / 8).max(1));
    // Sent records: (global index, segment, seq); and the faults, by index.
    let mut sent: Vec<(u64, usize, u64)> = Vec::with_capacity(total as usize);
    let mut faults: Vec<(u64, Fault)> = Vec::new();
    let mut absent_records = 0u64;
    let mut segment = 0usize;
    let mut seq: u32 = 0;
    let mut rss: Vec<(f64, u32, u64)> = Vec::new();
    let t0 = Instant::now();
    let mut last_rss = Instant::now();
    let mut kills = 0u64;

    let mut pending = header_line(1);
    let mut real_time_until = 0u64;
    for i in 0..total {
        // The fault of this slot, at its start (the kill: mid-slot).
        let slot = i / FAULT_EVERY;
        let kind = if slot == kill_slot { None } else { Some(Fault::ALL[(slot % 4) as usize]) };
        if i % FAULT_EVERY == FAULT_EVERY / 2 && slot == kill_slot {
            real_time_until = i + 2 * RATE_HZ;
        }
        let mut line = record_line(seq, i);
        if i % FAULT_EVERY == 0 && i > 0 {
            match kind {
                Some(Fault::DropByte) => {
                    let at = rng.below(line.len() as u64) as usize;
                    line.remove(at);
                    faults.push((i, Fault::DropByte));
                }
                Some(Fault::FlipBit) => {
                    let at = rng.below(line.len() as u64) as usize;
                    line[at] ^= 1 << rng.below(8);
                    faults.push((i, Fault::FlipBit));
                }
                Some(Fault::Reboot) => {
                    // The line cut where the reset hit, then the new header.
                    let cut = 1 + rng.below(line.len() as u64 - 1) as usize;
                    pending.extend_from_slice(&line[..cut]);
                    pending.extend_from_slice(&header_line(2));
                    segment += 1;
                    seq = 0;
                    line = record_line(seq, i);
                    faults.push((i, Fault::Reboot));
                }
                Some(Fault::Vanish) => {
                    // Whatever the capture has not read yet goes with the port.
                    let _ = pty.as_mut().unwrap().master.write_all(&pending);
                    pending.clear();
                    drop(pty.take());
                    let _ = std::fs::remove_file(&link);
                    faults.push((i, Fault::Vanish));
                    // The firmware goes on sending into nothing meanwhile.
                    let gone = Duration::from_millis(300);
                    let records_gone = (gone.as_secs_f64() * RATE_HZ as f64 * speed) as u64;
                    std::thread::sleep(gone);
                    absent_records += records_gone;
                    seq = seq.wrapping_add(records_gone as u32);
                    let p = open_pty().expect("a new pty");
                    link_port(&p, &link);
                    pty = Some(p);
                    line = record_line(seq, i);
                }
                _ => {}
            }
        }
        if i == real_time_until.saturating_sub(1) && real_time_until > 0 {
            // The stream has run at 1x for two seconds: kill the capture.
            let _ = pty.as_mut().unwrap().master.write_all(&pending);
            pending.clear();
            // SAFETY: the child's pid is valid.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGKILL) };
            child.wait().unwrap();
            faults.push((i + 1, Fault::Kill));
            kills += 1;
            child = start_capture(&link, &out, true, &stderr_files[1]);
            real_time_until = 0;
        }
        pending.extend_from_slice(&line);
        sent.push((i, segment, u64::from(seq)));
        seq = seq.wrapping_add(1);

        // Pace: write every 10 ms of wall time's worth of records.
        let rate = if real_time_until > 0 { 1.0 } else { speed };
        let chunk = ((RATE_HZ as f64 * rate) / 100.0).max(1.0) as usize;
        if sent.len() % chunk == 0 {
            pty.as_mut().unwrap().master.write_all(&pending).unwrap();
            pending.clear();
            std::thread::sleep(Duration::from_millis(10));
        }
        if last_rss.elapsed() >= Duration::from_secs(1) {
            if let Some(k) = rss_kib(child.id()) {
                rss.push((t0.elapsed().as_secs_f64(), child.id(), k));
            }
            last_rss = Instant::now();
        }
    }
    pty.as_mut().unwrap().master.write_all(&pending).unwrap();
    pty.as_mut().unwrap().master.flush().unwrap();
    // Let the capture read and sync the tail, then stop it as Ctrl-C does.
    let written = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
    let settle = Instant::now();
    let mut last_len = written;
    loop {
        std::thread::sleep(Duration::from_millis(700));
        let len = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
        if len == last_len || settle.elapsed() > Duration::from_secs(10) {
            break;
        }
        last_len = len;
    }
    // SAFETY: the child's pid is valid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let status = child.wait().unwrap();
    let stderr = std::fs::read_to_string(&stderr_files[1]).unwrap_or_default();
    assert!(status.success(), "the capture failed: {stderr}");

    // What arrived, and what each fault cost.
    let (got, analyzer) = captured(&out);
    let got: std::collections::HashSet<(usize, u64)> = got.into_iter().collect();
    let mut lost_by: std::collections::BTreeMap<Fault, u64> = Fault::ALL.iter().map(|&f| (f, 0)).collect();
    let mut unexplained = Vec::new();
    for &(i, seg, s) in &sent {
        if got.contains(&(seg, s)) {
            continue;
        }
        // The nearest fault: line noise and reboots hit the records at and
        // after them, a kill the ones it had not flushed before it.
        match faults.iter().filter(|&&(at, _)| at.abs_diff(i) <= CHARGE_WINDOW).min_by_key(|&&(at, _)| at.abs_diff(i)) {
            Some(&(_, f)) => *lost_by.get_mut(&f).unwrap() += 1,
            None => unexplained.push(i),
        }
    }
    let count = |f: Fault| faults.iter().filter(|&&(_, g)| g == f).count() as u64;
    let per_fault: serde_json::Map<String, serde_json::Value> = Fault::ALL
        .iter()
        .map(|&f| (f.name().to_string(), serde_json::json!({ "faults": count(f), "records_lost": lost_by[&f] })))
        .collect();
    // Memory per capture process: its first sample, its largest, its last.
    let mut pids: Vec<u32> = rss.iter().map(|r| r.1).collect();
    pids.dedup();
    let per_process: Vec<(u64, u64, u64, usize)> = pids
        .iter()
        .map(|&pid| {
            let k: Vec<u64> = rss.iter().filter(|r| r.1 == pid).map(|r| r.2).collect();
            (k[0], *k.iter().max().unwrap(), *k.last().unwrap(), k.len())
        })
        .collect();
    let figures = serde_json::json!({
        "data_s": data_s, "speed": speed, "wall_s": t0.elapsed().as_secs_f64(),
        "records_generated": sent.len() as u64 + absent_records, "records_written": sent.len(),
        "records_while_port_absent": absent_records, "records_captured": got.len(),
        "faults": per_fault, "unexplained_losses": unexplained.len(),
        "sigkill_data_lost_s": lost_by[&Fault::Kill] as f64 / kills.max(1) as f64 / RATE_HZ as f64,
        "rss_kib_first_max_last_samples": per_process,
        "segments": analyzer.segments.len(), "damaged_lines": analyzer.damage.total_damage(),
    });
    println!("soak: {figures}");
    eprintln!("soak: {figures}");

    assert!(unexplained.is_empty(), "records lost with no fault before them (first at record {:?}): {figures}", unexplained.first());
    // Every vanish is a reconnect of one of the two captures.
    let before = std::fs::read_to_string(&stderr_files[0]).unwrap_or_default();
    let back = before.matches(" is back; going on").count() + stderr.matches(" is back; going on").count();
    assert_eq!(back as u64, count(Fault::Vanish), "the capture did not come back after every vanish: {stderr}");
    // Line noise costs the line it hits (two when it hits the newline).
    assert!(lost_by[&Fault::DropByte] <= 2 * count(Fault::DropByte), "{figures}");
    assert!(lost_by[&Fault::FlipBit] <= 2 * count(Fault::FlipBit), "{figures}");
    // A reboot costs the line it cut and nothing after the new header.
    assert!(lost_by[&Fault::Reboot] <= count(Fault::Reboot), "{figures}");
    // The goal: a killed capture loses at most the last second.
    assert_eq!(kills, 1);
    assert!(lost_by[&Fault::Kill] <= RATE_HZ, "SIGKILL lost {} records (> 1 s): {figures}", lost_by[&Fault::Kill]);
    // A vanished port loses at most what was in flight: a pty's buffer.
    assert!(lost_by[&Fault::Vanish] <= count(Fault::Vanish) * 4096 / 40, "{figures}");
    // Memory is flat: each capture stays within 1 MiB of its first sample
    // (it keeps no records; the stream buffers are fixed).
    assert!(per_process.iter().map(|p| p.3).sum::<usize>() >= 10, "too few memory samples: {figures}");
    for &(first, max, _, _) in &per_process {
        assert!(max <= first + 1024, "a capture's memory grew: {figures}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
