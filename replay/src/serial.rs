//! `replay capture`: raw bytes from a serial port to a file, crash-safe,
//! with live statistics and a clean stop on Ctrl-C.
//!
//! The bytes go to the file unchanged (the file is the evidence; parsing is
//! for the statistics only). The file is flushed and `fsync`ed at least
//! once a second, so a capture that is killed loses at most the last second.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::error::ReplayError;
use crate::stream::{DamageKind, Item, LineSplitter, LogAnalyzer};

/// Set by Ctrl-C (SIGINT) and SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C (and SIGTERM) handler that ends a capture cleanly
/// (the ctrlc crate's, on a thread of its own: nothing runs in the signal
/// handler itself).
pub fn install_stop_handler() -> Result<(), ReplayError> {
    ctrlc::set_handler(request_stop).map_err(|e| ReplayError::Input(format!("cannot install the Ctrl-C handler: {e}")))
}

/// Whether a stop was requested (signal or [`request_stop`]).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Asks a running capture to stop (as Ctrl-C does).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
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
        )
    }
}

/// Captures until Ctrl-C, the duration, or the port closing.
pub fn capture(opts: &CaptureOptions) -> Result<CaptureStats, ReplayError> {
    let mut port = serialport::new(&opts.port, opts.baud)
        .timeout(Duration::from_millis(100))
        .open_native()
        .map_err(|e| ReplayError::Input(format!("{}: cannot open the serial port at {} baud: {e}", opts.port, opts.baud)))?;
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&opts.out)
        .map_err(|e| ReplayError::io(&opts.out, e))?;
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
    loop {
        if stop_requested() {
            stats.stopped_by = "signal".into();
            break;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            stats.stopped_by = "duration".into();
            break;
        }
        match port.read(&mut buf) {
            Ok(0) => {
                stats.stopped_by = "port closed".into();
                break;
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
                stats.stopped_by = format!("port closed ({e})");
                break;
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
