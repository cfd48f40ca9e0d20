//! The log's items pulled one at a time, for a consumer that cannot take a
//! callback: the twin's board asks for the next sample instant when its
//! run reaches it. The same splitter and analyser as [`read_log`]
//! (crate::stream::read_log), fed 64 KiB at a time; what one chunk yields is
//! queued (at most a chunk's worth of lines), so memory stays constant
//! whatever the log's size.

use std::collections::VecDeque;
use std::io::Read;

use crate::stream::{Item, LineSplitter, LogAnalyzer, RawLine};

/// Read size, bytes (as `read_log`).
const CHUNK: usize = 64 * 1024;

/// An iterator over a log's good items; an I/O error ends it with `Err`.
pub struct LogItems<R> {
    input: R,
    chunk: Vec<u8>,
    splitter: LineSplitter,
    analyzer: LogAnalyzer,
    queue: VecDeque<Item>,
    finished: bool,
}

impl<R: Read> LogItems<R> {
    pub fn new(input: R, first_lines_limit: usize) -> LogItems<R> {
        LogItems { input, chunk: vec![0; CHUNK], splitter: LineSplitter::new(), analyzer: LogAnalyzer::new(first_lines_limit), queue: VecDeque::new(), finished: false }
    }

    /// What was read so far: damage, segments, lines.
    pub fn analyzer(&self) -> &LogAnalyzer {
        &self.analyzer
    }

    /// Reads until an item is queued or the input ends.
    fn fill(&mut self) -> std::io::Result<()> {
        while self.queue.is_empty() && !self.finished {
            let n = match self.input.read(&mut self.chunk) {
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.finished = true;
                    return Err(e);
                }
            };
            let (analyzer, queue) = (&mut self.analyzer, &mut self.queue);
            let on_line = |no: u64, raw: RawLine<'_>| {
                if let Some(item) = analyzer.line(no, raw) {
                    queue.push_back(item);
                }
            };
            if n == 0 {
                self.splitter.finish(on_line);
                self.finished = true;
            } else {
                self.splitter.push(&self.chunk[..n], on_line);
            }
        }
        Ok(())
    }
}

impl<R: Read> Iterator for LogItems<R> {
    type Item = std::io::Result<Item>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.queue.is_empty()
            && let Err(e) = self.fill()
        {
            return Some(Err(e));
        }
        self.queue.pop_front().map(Ok)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stream::read_log;

    /// A reader that hands out at most `n` bytes per call, so items cross
    /// chunk boundaries.
    struct Trickle<'a>(&'a [u8], usize);

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.0.len().min(self.1).min(buf.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    struct Broken;

    impl Read for Broken {
        fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("the port went away"))
        }
    }

    fn sample_log() -> Vec<u8> {
        use controllers::telemetry::{EventLine, Header, encode_event, encode_header, encode_record};
        use controllers::{Event, Mode};
        let mut buf = [0u8; 300];
        let header = |buf: &mut [u8]| {
            let h = Header {
                firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
                gains_hash: controllers::firmware::GainsHash(0x327a_0021), period_us: 2000, latency_us: 1000, baud: 1_000_000, start_mode: Mode::Running, swing_up: false, reset_flags: 1,
            };
            encode_header(&h, buf).unwrap()
        };
        let mut log = Vec::new();
        // Two boots of records (2 ms apart, one seq gap, one garbage line),
        // an event, and a line cut at the end.
        for boot in 0..2 {
            let n = header(&mut buf);
            log.extend_from_slice(&buf[..n]);
            for seq in 0..3000u32 {
                if seq == 1234 {
                    continue;
                }
                let r = crate::Record { seq, t_us: seq * 2000, mode: Mode::Running, cart_counts: seq as i32 % 50 - boot, pendulum_counts: -3, duty: 12, limit_switch: false, dropped: 0, step_cycles: 2100 };
                let n = encode_record(&r, &mut buf).unwrap();
                log.extend_from_slice(&buf[..n]);
                if seq == 700 {
                    log.extend_from_slice(b"garbage\n");
                    let e = EventLine { seq, t_us: seq * 2000, event: Event::Transition { from: Mode::WaitingLift, to: Mode::Running } };
                    let n = encode_event(&e, &mut buf).unwrap();
                    log.extend_from_slice(&buf[..n]);
                }
            }
        }
        log.extend_from_slice(b"R,12,3");
        log
    }

    #[test]
    fn pulled_items_and_damage_are_those_of_the_callback_reader() {
        let log = sample_log();
        let mut pushed = Vec::new();
        let a = read_log(&log[..], 5, |i| pushed.push(i)).unwrap();
        assert!(pushed.len() > 5000 && a.damage.total_damage() > 0, "the sample log has items and damage");
        for step in [1, 7, 4096, usize::MAX] {
            let mut items = LogItems::new(Trickle(&log, step), 5);
            let pulled: Vec<Item> = items.by_ref().map(|i| i.unwrap()).collect();
            assert_eq!(pulled, pushed, "chunks of {step}");
            assert_eq!(items.analyzer().damage, a.damage, "chunks of {step}");
            assert_eq!(items.analyzer().lines, a.lines);
        }
    }

    #[test]
    fn an_io_error_ends_the_items_with_it() {
        let mut items = LogItems::new(Broken, 5);
        assert!(matches!(items.next(), Some(Err(e)) if e.to_string().contains("went away")));
        assert!(items.next().is_none());
    }
}
