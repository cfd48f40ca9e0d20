//! The firmware's UART as it is sent: every byte to the optional log file
//! (a log `replay` reads like one captured on the rig), and the lines parsed
//! with the same parser a captured log goes through.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use controllers::telemetry::{EventLine, Record};
use serial_log::stream::{LineSplitter, RawLine};
use serial_log::{HeaderLine, Line, parse_line};

use crate::error::TwinError;

/// What one batch of bytes held.
#[derive(Debug, Default)]
pub(super) struct Lines {
    pub header: Option<HeaderLine>,
    pub records: Vec<Record>,
    pub events: Vec<EventLine>,
    pub damaged: u64,
}

#[derive(Default)]
pub(super) struct Uart {
    splitter: LineSplitter,
    log: Option<(PathBuf, BufWriter<File>)>,
    /// Every byte since reset, until a log file takes them over (only the
    /// boot's few kB are kept: `keep_since_reset` ends with the boot).
    since_reset: Vec<u8>,
    keep_since_reset: bool,
    /// The first write error of the log.
    log_error: Option<String>,
    bytes: Vec<u8>,
}

impl Uart {
    pub fn new() -> Uart {
        Uart { keep_since_reset: true, ..Uart::default() }
    }

    /// The boot is over: bytes are no longer kept for a log opened later.
    pub fn boot_done(&mut self) {
        self.keep_since_reset = false;
    }

    /// Writes every byte since reset to `path`, then every byte to come.
    pub fn log_to(&mut self, path: &Path) -> Result<(), TwinError> {
        let io = |e: std::io::Error| TwinError::Io { path: path.to_path_buf(), message: format!("cannot write the UART log: {e}") };
        let mut w = BufWriter::new(File::create(path).map_err(io)?);
        w.write_all(&self.since_reset).map_err(io)?;
        self.since_reset = Vec::new();
        self.log = Some((path.to_path_buf(), w));
        Ok(())
    }

    /// The bytes the firmware sent since the last call, split and parsed.
    pub fn take(&mut self, avr: &mut avrsim::Avr) -> Lines {
        self.bytes.clear();
        avr.drain_uart(&mut self.bytes);
        match &mut self.log {
            Some((path, w)) => {
                if let Err(e) = w.write_all(&self.bytes) {
                    self.log_error.get_or_insert_with(|| format!("{}: cannot write the UART log: {e}", path.display()));
                }
            }
            None if self.keep_since_reset => self.since_reset.extend_from_slice(&self.bytes),
            None => {}
        }
        let mut parsed: Vec<Result<Line, ()>> = Vec::new();
        self.splitter.push(&self.bytes, |_, raw| match raw {
            RawLine::Complete(l) => parsed.push(parse_line(l).map_err(|_| ())),
            _ => parsed.push(Err(())),
        });
        let mut out = Lines::default();
        for l in parsed {
            match l {
                Ok(Line::Header(h)) => out.header = Some(h),
                Ok(Line::Record(r)) => out.records.push(r),
                Ok(Line::Event(e)) => out.events.push(e),
                Err(()) => out.damaged += 1,
            }
        }
        out
    }

    /// Flushes the log; the first write error of the run, if any.
    pub fn finish(&mut self) -> Result<(), TwinError> {
        if let Some((path, w)) = &mut self.log {
            w.flush().map_err(|e| TwinError::Io { path: path.clone(), message: format!("cannot write the UART log: {e}") })?;
            if let Some(e) = self.log_error.take() {
                return Err(TwinError::Io { path: path.clone(), message: e });
            }
        }
        Ok(())
    }
}
