//! `replay capture`: raw bytes from a serial port to a file, crash-safe,
//! with live statistics and a clean stop on Ctrl-C.
//!
//! The bytes go to the file unchanged (the file is the evidence; parsing is
//! for the statistics only). The file is flushed and `fsync`ed at least
//! once a second, so a capture that is killed loses at most the last second.
//!
//! An existing file is never overwritten: the capture refuses it unless told
//! to append (`--append`, e.g. to go on after a capture that was killed).
//! With `--reconnect` a port that vanishes (a USB adapter pulled, a board
//! re-enumerated behind a `/dev/serial/by-id/` link) is waited for and
//! reopened, and the capture goes on into the same file; the soak test
//! (`replay/tests/capture_soak.rs`, docs/replay.md) measures what each kind
//! of fault costs.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use replay::ReplayError;
use replay::stream::{DamageKind, Item, LineSplitter, LogAnalyzer};

use crate::tty::{Port, catch_stop_signals};
pub use crate::tty::{request_stop, stop_requested};

/// Makes Ctrl-C (and SIGTERM, SIGHUP) end a capture cleanly: the signal
/// sets a flag the capture loop reads (`tty::catch_stop_signals`).
pub fn install_stop_handler() -> Result<(), ReplayError> {
    catch_stop_signals().map_err(|e| ReplayError::Input(format!("cannot catch Ctrl-C: {e}")))
}

#[derive(Debug, Clone)]
pub struct CaptureOptions {
    pub port: String,
    pub baud: u32,
    pub out: PathBuf,
    /// Stop after this long, s.
    pub duration_s: Option<f64>,
    /// Statistics on stderr once a second.
    pub live: bool,
    /// Add to an existing file instead of refusing it.
    pub append: bool,
    /// When the port closes or vanishes, wait for it and go on.
    pub reconnect: bool,
}

/// What a capture saw.
#[derive(Debug, Clone, Default)]
pub struct CaptureStats {
    pub bytes: u64,
    pub lines: u64,
    pub records: u64,
    pub headers: u64,
    pub checksum_errors: u64,
    /// Every kind of damage (see [`DamageKind`]).
    pub damage: u64,
    /// The firmware's dropped-lines counter in the last record.
    pub dropped_counter: Option<u32>,
    pub seconds: f64,
    /// Why it stopped: `signal`, `duration`, `port closed`.
    pub stopped_by: String,
    /// fsyncs made.
    pub syncs: u64,
    /// Times the port closed or vanished and was opened again.
    pub reconnects: u64,
    /// Time without a port, s (from the read that found it gone to the
    /// open that found it back).
    pub port_lost_s: f64,
}

impl CaptureStats {
    pub fn line(&self, records_per_s: f64) -> String {
        format!(
            "capture: {:.1} s, {} bytes, {} records ({:.0}/s), checksum errors {}, damaged lines {}, firmware dropped counter {}",
            self.seconds,
            self.bytes,
            self.records,
            records_per_s,
            self.checksum_errors,
            self.damage,
            self.dropped_counter.map_or("-".to_string(), |d| d.to_string())
        ) + &if self.reconnects > 0 { format!(", reconnects {} ({:.1} s without the port)", self.reconnects, self.port_lost_s) } else { String::new() }
    }
}

fn open_port(opts: &CaptureOptions) -> std::io::Result<Port> {
    Port::open(&opts.port, opts.baud)
}

/// Opens the output: a new file, or the end of an existing one with
/// `append`; an existing file without it is refused (it may be the only
/// copy of a run).
fn open_output(opts: &CaptureOptions) -> Result<std::fs::File, ReplayError> {
    let mut o = std::fs::OpenOptions::new();
    if opts.append {
        o.append(true).create(true);
    } else {
        o.write(true).create_new(true);
    }
    o.open(&opts.out).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            ReplayError::Input(format!(
                "{}: exists; a capture never overwrites a file: give --append to add to it, or another --out",
                opts.out.display()
            ))
        } else {
            ReplayError::io(&opts.out, e)
        }
    })
}

/// What a read that ended the port means: stop, or (with `reconnect`) wait
/// for the port to come back.
fn port_lost(opts: &CaptureOptions, stats: &mut CaptureStats, why: String) -> Option<Instant> {
    if opts.reconnect {
        if opts.live {
            eprintln!("capture: {} {why}; waiting for it to come back", opts.port);
        }
        Some(Instant::now())
    } else {
        stats.stopped_by = why;
        None
    }
}

/// Captures until Ctrl-C, the duration, or the port closing.
pub fn capture(opts: &CaptureOptions) -> Result<CaptureStats, ReplayError> {
    let mut port = open_port(opts)
        .map_err(|e| ReplayError::Input(format!("{}: cannot open the serial port at {} baud: {e}", opts.port, opts.baud)))?;
    let file = open_output(opts)?;
    let mut out = std::io::BufWriter::with_capacity(64 * 1024, file);
    let io = |e: std::io::Error| ReplayError::io(&opts.out, e);

    let mut splitter = LineSplitter::new();
    let mut analyzer = LogAnalyzer::new(0);
    let mut stats = CaptureStats::default();
    let mut buf = vec![0u8; 16 * 1024];
    let start = Instant::now();
    let mut last_sync = Instant::now();
    let mut records_at_sync = 0u64;
    let deadline = opts.duration_s.map(|s| start + Duration::from_secs_f64(s.max(0.0)));
    // Since when the port has been gone (with `reconnect`).
    let mut lost_since: Option<Instant> = None;
    loop {
        if stop_requested() {
            stats.stopped_by = "signal".into();
            break;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            stats.stopped_by = "duration".into();
            break;
        }
        if lost_since.is_some() {
            // Poll for it: a re-enumerated device reappears within a second
            // or so; 50 ms keeps the gap short without spinning.
            std::thread::sleep(Duration::from_millis(50));
            if let Ok(p) = open_port(opts) {
                port = p;
                if let Some(t) = lost_since.take() {
                    stats.port_lost_s += t.elapsed().as_secs_f64();
                }
                stats.reconnects += 1;
                if opts.live {
                    eprintln!("capture: {} is back; going on", opts.port);
                }
            }
        } else {
            match port.read(&mut buf) {
                Ok(0) => {
                    lost_since = port_lost(opts, &mut stats, "port closed".into());
                    if lost_since.is_none() {
                        break;
                    }
                }
                Ok(n) => {
                    out.write_all(&buf[..n]).map_err(io)?;
                    stats.bytes += n as u64;
                    splitter.push(&buf[..n], |no, raw| {
                        if let Some(item) = analyzer.line(no, raw) {
                            match item {
                                Item::Record(r) => {
                                    stats.records += 1;
                                    stats.dropped_counter = Some(r.record.dropped);
                                }
                                Item::Header { .. } => stats.headers += 1,
                                Item::Event { .. } => {}
                            }
                        }
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut || e.kind() == std::io::ErrorKind::Interrupted || e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(e) => {
                    // A pty whose other side closed, a USB adapter pulled: EIO.
                    lost_since = port_lost(opts, &mut stats, format!("port closed ({e})"));
                    if lost_since.is_none() {
                        break;
                    }
                }
            }
        }
        if last_sync.elapsed() >= Duration::from_millis(500) {
            out.flush().map_err(io)?;
            out.get_ref().sync_data().map_err(io)?;
            stats.syncs += 1;
            let dt = last_sync.elapsed().as_secs_f64();
            last_sync = Instant::now();
            stats.seconds = start.elapsed().as_secs_f64();
            stats.lines = analyzer.lines;
            stats.checksum_errors = analyzer.damage.count(DamageKind::BadChecksum);
            stats.damage = analyzer.damage.total_damage();
            if opts.live {
                eprintln!("{}", stats.line((stats.records - records_at_sync) as f64 / dt));
            }
            records_at_sync = stats.records;
        }
    }
    out.flush().map_err(io)?;
    out.get_ref().sync_all().map_err(io)?;
    stats.syncs += 1;
    splitter.finish(|no, raw| {
        if let Some(Item::Record(r)) = analyzer.line(no, raw) {
            stats.records += 1;
            stats.dropped_counter = Some(r.record.dropped);
        }
    });
    stats.seconds = start.elapsed().as_secs_f64();
    stats.lines = analyzer.lines;
    stats.checksum_errors = analyzer.damage.count(DamageKind::BadChecksum);
    stats.damage = analyzer.damage.total_damage();
    Ok(stats)
}
