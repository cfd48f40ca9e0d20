//! Streaming reader of the firmware's telemetry log: any size, constant
//! memory, never panics, and every kind of damage counted with line numbers.
//!
//! Two layers:
//!
//! - [`LineSplitter`]: bytes in (any chunking), lines out. A line is kept
//!   in a buffer of at most [`MAX_LINE_LEN`] + 2 bytes; a longer one is
//!   reported as over-long with its length and its bytes are dropped as they
//!   come, so a file without a single `\n` costs no memory.
//! - [`LogAnalyzer`]: lines in, typed items out ([`Item`]), with the state
//!   that follows the log from line to line: segments (a header starts one;
//!   a repeated header is a reboot), the wrap-around of `t_us` and `seq`
//!   (unwrapped to 64 bits), gaps in `seq` and the firmware's dropped-line
//!   counter. What it refuses or notices goes to a [`DamageReport`].
//!
//! [`read_log`] ties them to any `Read` with a fixed 64 KiB read buffer.

use std::collections::BTreeMap;
use std::io::Read;

use controllers::telemetry::{EventLine, Record};
use serde::Serialize;

use crate::line::{HeaderLine, Line, LineError, MAX_LINE_LEN, parse_line};

/// Line numbers kept per damage kind unless told otherwise.
pub const DEFAULT_FIRST_LINES: usize = 10;

/// A line as the splitter hands it over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawLine<'a> {
    /// The bytes before the `\n` (a trailing `\r` kept; the parser drops it).
    Complete(&'a [u8]),
    /// More than [`MAX_LINE_LEN`] + 1 bytes before the `\n` (or the end).
    TooLong { len: usize },
    /// The last bytes of the input, without a `\n`: the capture stopped
    /// mid-line.
    Unterminated(&'a [u8]),
}

/// Cuts a byte stream into lines with a bounded buffer.
#[derive(Debug, Clone)]
pub struct LineSplitter {
    buf: Vec<u8>,
    /// Bytes of the current line seen so far (also past the buffer).
    len: usize,
    /// 1-based number of the line being assembled.
    line_no: u64,
}

impl Default for LineSplitter {
    fn default() -> Self {
        Self::new()
    }
}

impl LineSplitter {
    /// The largest line kept whole: the parser's limit plus `\r`.
    pub const CAPACITY: usize = MAX_LINE_LEN + 1;

    pub fn new() -> LineSplitter {
        LineSplitter { buf: Vec::with_capacity(Self::CAPACITY), len: 0, line_no: 1 }
    }

    /// Number of the line now being assembled (1-based).
    pub fn line_no(&self) -> u64 {
        self.line_no
    }

    /// Feeds bytes; calls `f(line_number, line)` for every line they end.
    pub fn push(&mut self, bytes: &[u8], mut f: impl FnMut(u64, RawLine<'_>)) {
        let mut rest = bytes;
        while !rest.is_empty() {
            match rest.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    self.take(&rest[..i]);
                    self.emit(false, &mut f);
                    rest = &rest[i + 1..];
                }
                None => {
                    self.take(rest);
                    rest = &[];
                }
            }
        }
    }

    /// The end of the input: a last line without `\n`, if any.
    pub fn finish(&mut self, mut f: impl FnMut(u64, RawLine<'_>)) {
        if self.len > 0 {
            self.emit(true, &mut f);
        }
    }

    fn take(&mut self, part: &[u8]) {
        let room = Self::CAPACITY.saturating_sub(self.buf.len());
        self.buf.extend_from_slice(&part[..part.len().min(room)]);
        self.len = self.len.saturating_add(part.len());
    }

    fn emit(&mut self, at_end: bool, f: &mut impl FnMut(u64, RawLine<'_>)) {
        let line = if self.len > Self::CAPACITY {
            RawLine::TooLong { len: self.len }
        } else if at_end {
            RawLine::Unterminated(&self.buf)
        } else {
            RawLine::Complete(&self.buf)
        };
        f(self.line_no, line);
        self.buf.clear();
        self.len = 0;
        self.line_no += 1;
    }
}

/// The kinds of damage (and of notable but legal events) a log can show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DamageKind {
    /// A line before the first header (boot noise, capture started mid-run).
    BeforeHeader,
    /// A line longer than the parser's limit (lost line ends, merged lines).
    TooLong,
    /// A line with a byte that is not printable ASCII (line noise, a wrong
    /// baud rate, binary garbage).
    Garbage,
    /// A line without its `*XX` at the end: cut short (lost bytes, a capture
    /// that stopped mid-line).
    Partial,
    /// The CRC-8 does not match.
    BadChecksum,
    /// The CRC matches but the fields do not (wrong count, non-canonical hex,
    /// unknown tag or mode, a broken header).
    BadFields,
    /// An empty line (not written by the firmware).
    Empty,
    /// A header after the first: the board reset, a new segment begins.
    Reboot,
    /// A jump in `seq`: records missing (the line's number is the first
    /// record after the gap).
    SeqGap,
    /// Records missing that the firmware's dropped counter does not account
    /// for: lost between the UART and the file, or damaged lines.
    UnaccountedGap,
    /// `seq` did not advance (a repeat) or went back without a header.
    SeqBackwards,
    /// The firmware's `dropped_lines` counter rose: it could not send lines.
    DroppedLines,
    /// `t_us` stepped by something other than the records' seq gap times the
    /// period (±25 %). A record at the previous one's instant is skipped, so
    /// a segment's times always increase.
    TimeJump,
    /// `seq` wrapped past 2³² (legal, noted).
    SeqWrap,
    /// `t_us` wrapped past 2³² µs (legal, noted: every 71.6 min).
    TimeWrap,
    /// Rows of a CSV log that could not be read (wrong column count, not a
    /// number, time not increasing).
    BadRow,
}

impl DamageKind {
    pub const ALL: [DamageKind; 16] = [
        DamageKind::BeforeHeader,
        DamageKind::TooLong,
        DamageKind::Garbage,
        DamageKind::Partial,
        DamageKind::BadChecksum,
        DamageKind::BadFields,
        DamageKind::Empty,
        DamageKind::Reboot,
        DamageKind::SeqGap,
        DamageKind::UnaccountedGap,
        DamageKind::SeqBackwards,
        DamageKind::DroppedLines,
        DamageKind::TimeJump,
        DamageKind::SeqWrap,
        DamageKind::TimeWrap,
        DamageKind::BadRow,
    ];

    /// Stable name (JSON keys, the report).
    pub const fn name(self) -> &'static str {
        match self {
            DamageKind::BeforeHeader => "before_header",
            DamageKind::TooLong => "too_long",
            DamageKind::Garbage => "garbage",
            DamageKind::Partial => "partial",
            DamageKind::BadChecksum => "bad_checksum",
            DamageKind::BadFields => "bad_fields",
            DamageKind::Empty => "empty",
            DamageKind::Reboot => "reboot",
            DamageKind::SeqGap => "seq_gap",
            DamageKind::UnaccountedGap => "unaccounted_gap",
            DamageKind::SeqBackwards => "seq_backwards",
            DamageKind::DroppedLines => "dropped_lines",
            DamageKind::TimeJump => "time_jump",
            DamageKind::SeqWrap => "seq_wrap",
            DamageKind::TimeWrap => "time_wrap",
            DamageKind::BadRow => "bad_row",
        }
    }

    /// Legal events that are noted but are not damage.
    pub const fn is_benign(self) -> bool {
        matches!(self, DamageKind::Reboot | DamageKind::SeqWrap | DamageKind::TimeWrap)
    }

    /// The kind of a line the parser refused.
    pub fn of_error(e: &LineError) -> DamageKind {
        match e {
            LineError::Empty => DamageKind::Empty,
            LineError::TooLong { .. } => DamageKind::TooLong,
            LineError::BadByte { .. } => DamageKind::Garbage,
            LineError::MissingChecksum | LineError::MalformedChecksum => DamageKind::Partial,
            LineError::BadChecksum { .. } => DamageKind::BadChecksum,
            _ => DamageKind::BadFields,
        }
    }
}

/// How often one kind occurred and where first.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct KindCount {
    /// Occurrences (lines, or gaps/jumps for the sequence kinds).
    pub count: u64,
    /// For `seq_gap`, `unaccounted_gap`: records missing; for
    /// `dropped_lines`: the counter's total rise; else equal to `count`.
    pub amount: u64,
    /// The first line numbers (1-based), at most the report's limit.
    pub first_lines: Vec<u64>,
}

/// Every kind's count, in a fixed order; bounded memory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DamageReport {
    /// How many line numbers each kind keeps.
    pub first_lines_limit: usize,
    pub kinds: BTreeMap<&'static str, KindCount>,
}

impl Default for DamageReport {
    fn default() -> Self {
        Self::new(DEFAULT_FIRST_LINES)
    }
}

impl DamageReport {
    pub fn new(first_lines_limit: usize) -> DamageReport {
        let kinds = DamageKind::ALL.iter().map(|k| (k.name(), KindCount::default())).collect();
        DamageReport { first_lines_limit, kinds }
    }

    pub fn note(&mut self, kind: DamageKind, line: u64, amount: u64) {
        let limit = self.first_lines_limit;
        let k = self.kinds.entry(kind.name()).or_default();
        k.count += 1;
        k.amount = k.amount.saturating_add(amount);
        if k.first_lines.len() < limit {
            k.first_lines.push(line);
        }
    }

    pub fn get(&self, kind: DamageKind) -> &KindCount {
        static NONE: KindCount = KindCount { count: 0, amount: 0, first_lines: Vec::new() };
        self.kinds.get(kind.name()).unwrap_or(&NONE)
    }

    pub fn count(&self, kind: DamageKind) -> u64 {
        self.get(kind).count
    }

    /// Occurrences of every kind that is damage (not the benign ones).
    pub fn total_damage(&self) -> u64 {
        DamageKind::ALL.iter().filter(|k| !k.is_benign()).map(|k| self.count(*k)).sum()
    }

    /// One line per kind that occurred: `name: count (amount) at lines a, b, ...`.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for kind in DamageKind::ALL {
            let k = self.get(kind);
            if k.count == 0 {
                continue;
            }
            let where_ = k.first_lines.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
            let more = if k.count as usize > k.first_lines.len() { ", ..." } else { "" };
            let amount = if k.amount != k.count { format!(" (amount {})", k.amount) } else { String::new() };
            out.push(format!("{}: {}{} at line{} {}{}", kind.name(), k.count, amount, if k.count == 1 { "" } else { "s" }, where_, more));
        }
        out
    }
}

/// A record with its place in the log and its unwrapped counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordItem {
    pub line: u64,
    /// 0-based segment (one per header).
    pub segment: usize,
    pub record: Record,
    /// `seq` unwrapped over the segment (continues past 2³²).
    pub seq: u64,
    /// `t_us` unwrapped over the segment, µs.
    pub t_us: u64,
}

/// One item of the log.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// A header: a new segment begins (`segment` is its index).
    Header { line: u64, segment: usize, header: Box<HeaderLine> },
    Record(RecordItem),
    Event { line: u64, segment: usize, event: EventLine },
}

/// What is known of one segment, kept for the summary (small: no records).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentInfo {
    pub index: usize,
    pub header_line: u64,
    pub start_mode: String,
    pub firmware: String,
    pub rig_id: String,
    pub period_us: u32,
    pub records: u64,
    pub events: u64,
    pub first_record_line: Option<u64>,
    pub last_record_line: Option<u64>,
    /// From the first to the last record, s (unwrapped time).
    pub duration_s: f64,
    /// Records in the RUNNING mode.
    pub running_records: u64,
    /// Records missing by the seq gaps.
    pub missing_records: u64,
}

/// Follows the log line by line.
#[derive(Debug, Clone)]
pub struct LogAnalyzer {
    pub damage: DamageReport,
    pub segments: Vec<SegmentInfo>,
    pub lines: u64,
    pub records: u64,
    pub events: u64,
    /// The previous record in the current segment.
    previous: Option<RecordItem>,
    first_t_us: Option<u64>,
    period_us: u32,
}

impl Default for LogAnalyzer {
    fn default() -> Self {
        Self::new(DEFAULT_FIRST_LINES)
    }
}

impl LogAnalyzer {
    pub fn new(first_lines_limit: usize) -> LogAnalyzer {
        LogAnalyzer {
            damage: DamageReport::new(first_lines_limit),
            segments: Vec::new(),
            lines: 0,
            records: 0,
            events: 0,
            previous: None,
            first_t_us: None,
            period_us: 0,
        }
    }

    /// One line; the item it holds, if it is good.
    pub fn line(&mut self, line_no: u64, raw: RawLine<'_>) -> Option<Item> {
        self.lines += 1;
        let parsed = match raw {
            RawLine::TooLong { .. } => Err(DamageKind::TooLong),
            RawLine::Complete(bytes) => parse_line(bytes).map_err(|e| DamageKind::of_error(&e)),
            // A cut line can still be whole when only the `\n` is missing.
            RawLine::Unterminated(bytes) => match parse_line(bytes) {
                Ok(l) => Ok(l),
                Err(LineError::Empty) => Err(DamageKind::Empty),
                Err(_) => Err(DamageKind::Partial),
            },
        };
        // A reset mid-line glues the cut line to the new header (the firmware
        // starts the header without a line end). The header's own CRC says
        // whether the tail is one; if so only the cut line is lost, not the
        // whole segment that follows.
        if let (Err(kind), Some(h)) = (&parsed, embedded_header(&raw)) {
            let kind = if self.segments.is_empty() { DamageKind::BeforeHeader } else { *kind };
            self.damage.note(kind, line_no, 1);
            if !self.segments.is_empty() {
                self.damage.note(DamageKind::Reboot, line_no, 1);
            }
            return Some(self.header(line_no, h));
        }
        if self.segments.is_empty() {
            return match parsed {
                Ok(Line::Header(h)) => Some(self.header(line_no, h)),
                Err(DamageKind::Empty) => None,
                _ => {
                    self.damage.note(DamageKind::BeforeHeader, line_no, 1);
                    None
                }
            };
        }
        match parsed {
            Err(kind) => {
                self.damage.note(kind, line_no, 1);
                None
            }
            Ok(Line::Header(h)) => {
                self.damage.note(DamageKind::Reboot, line_no, 1);
                Some(self.header(line_no, h))
            }
            Ok(Line::Event(event)) => {
                self.events += 1;
                let segment = self.segments.len() - 1;
                if let Some(s) = self.segments.last_mut() {
                    s.events += 1;
                }
                Some(Item::Event { line: line_no, segment, event })
            }
            Ok(Line::Record(r)) => self.record(line_no, r),
        }
    }

    fn header(&mut self, line_no: u64, h: HeaderLine) -> Item {
        let index = self.segments.len();
        self.segments.push(SegmentInfo {
            index,
            header_line: line_no,
            start_mode: h.start_mode.as_str().to_string(),
            firmware: h.firmware.clone(),
            rig_id: h.rig_id.clone(),
            period_us: h.period_us,
            records: 0,
            events: 0,
            first_record_line: None,
            last_record_line: None,
            duration_s: 0.0,
            running_records: 0,
            missing_records: 0,
        });
        self.previous = None;
        self.first_t_us = None;
        self.period_us = h.period_us;
        Item::Header { line: line_no, segment: index, header: Box::new(h) }
    }

    fn record(&mut self, line_no: u64, r: Record) -> Option<Item> {
        let segment = self.segments.len() - 1;
        let item = match self.previous {
            None => RecordItem { line: line_no, segment, record: r, seq: r.seq as u64, t_us: r.t_us as u64 },
            Some(p) => {
                let gap = r.seq.wrapping_sub(p.record.seq);
                if gap == 0 || gap > 1 << 31 {
                    // A repeat or a step back: not a record of this sequence.
                    self.damage.note(DamageKind::SeqBackwards, line_no, 1);
                    return None;
                }
                let dt = r.t_us.wrapping_sub(p.record.t_us) as u64;
                if dt == 0 {
                    // A later seq at the same instant: not a sample the
                    // firmware took (each cycle's micros() is a period on),
                    // but a damaged line whose CRC still held — found by
                    // fuzzing (a 1-in-256 CRC collision). Kept, it gave the
                    // trace two samples at one time.
                    self.damage.note(DamageKind::TimeJump, line_no, 1);
                    return None;
                }
                if r.seq < p.record.seq {
                    self.damage.note(DamageKind::SeqWrap, line_no, 1);
                }
                if r.t_us < p.record.t_us {
                    self.damage.note(DamageKind::TimeWrap, line_no, 1);
                }
                let missing = (gap - 1) as u64;
                let dropped = r.dropped.wrapping_sub(p.record.dropped) as u64;
                if missing > 0 {
                    self.damage.note(DamageKind::SeqGap, line_no, missing);
                    if let Some(s) = self.segments.last_mut() {
                        s.missing_records += missing;
                    }
                    if dropped < missing {
                        self.damage.note(DamageKind::UnaccountedGap, line_no, missing - dropped);
                    }
                }
                if dropped > 0 {
                    self.damage.note(DamageKind::DroppedLines, line_no, dropped);
                }
                if self.period_us > 0 {
                    let expected = gap as u64 * self.period_us as u64;
                    if dt * 4 < expected * 3 || dt * 4 > expected * 5 {
                        self.damage.note(DamageKind::TimeJump, line_no, 1);
                    }
                }
                RecordItem { line: line_no, segment, record: r, seq: p.seq + gap as u64, t_us: p.t_us + dt }
            }
        };
        self.records += 1;
        let first_t = *self.first_t_us.get_or_insert(item.t_us);
        if let Some(s) = self.segments.last_mut() {
            s.records += 1;
            s.first_record_line.get_or_insert(line_no);
            s.last_record_line = Some(line_no);
            s.duration_s = (item.t_us - first_t) as f64 * 1e-6;
            if r.mode == controllers::Mode::Running {
                s.running_records += 1;
            }
        }
        self.previous = Some(item);
        Some(Item::Record(item))
    }
}

/// A valid header at the end of a damaged line (after a reset cut it).
fn embedded_header(raw: &RawLine<'_>) -> Option<HeaderLine> {
    const START: &[u8] = b"H,proto=";
    let bytes = match raw {
        RawLine::Complete(b) | RawLine::Unterminated(b) => *b,
        RawLine::TooLong { .. } => return None,
    };
    let at = bytes.windows(START.len()).rposition(|w| w == START).filter(|&i| i > 0)?;
    match parse_line(&bytes[at..]) {
        Ok(Line::Header(h)) => Some(h),
        _ => None,
    }
}

/// Reads a whole log from `input` in 64 KiB chunks, handing each good item
/// to `f`. Memory stays constant whatever the size.
pub fn read_log<R: Read>(input: R, first_lines_limit: usize, mut f: impl FnMut(Item)) -> std::io::Result<LogAnalyzer> {
    let mut analyzer = LogAnalyzer::new(first_lines_limit);
    split_lines(input, |no, raw| {
        if let Some(item) = analyzer.line(no, raw) {
            f(item);
        }
    })?;
    Ok(analyzer)
}

/// Splits everything `input` gives into lines, read in 64 KiB chunks (so
/// memory stays constant), handing each to `f` with its 1-based number.
pub fn split_lines<R: Read>(mut input: R, mut f: impl FnMut(u64, RawLine<'_>)) -> std::io::Result<()> {
    let mut splitter = LineSplitter::new();
    let mut chunk = vec![0u8; 64 * 1024];
    loop {
        let n = match input.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        splitter.push(&chunk[..n], &mut f);
    }
    splitter.finish(&mut f);
    Ok(())
}
