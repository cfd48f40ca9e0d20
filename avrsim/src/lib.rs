//! The simavr AVR simulator, embedded through a small C shim
//! (`csrc/shim.c`), with a safe API for processor-in-the-loop runs: load an
//! AVR ELF, drive input pins at exact cycles, record the firmware's output
//! pin changes (port writes and timer compare outputs alike), capture UART0
//! bytes and measure external-interrupt latency.
//!
//! The simulator is behind the `simavr` cargo feature (off by default).
//! Without it the crate still builds and [`Avr::load`] returns
//! [`AvrError::NoSimavr`].
//!
//! ```no_run
//! use avrsim::{Avr, Pin, PinEdge, RunState};
//! let mut avr = Avr::load("fw.elf".as_ref(), "atmega328p", 16_000_000)?;
//! avr.watch_output(Pin::new('B', 1))?;
//! let edges = [PinEdge { cycle: 1000, pin: Pin::new('D', 2), high: false }];
//! let state = avr.run_until(32_000, &edges);
//! assert_eq!(state, RunState::Running);
//! let mut changes = Vec::new();
//! avr.drain_pin_changes(&mut changes);
//! # Ok::<(), avrsim::AvrError>(())
//! ```

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

mod sys;

pub(crate) const NO_FEATURE: &str =
    "built without the `simavr` feature: rebuild with --features avrsim/simavr (needs libsimavr-dev and libelf)";

/// A pin: port letter and bit, e.g. `Pin::new('D', 2)` is PD2 (Arduino D2).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pin {
    port: u8,
    bit: u8,
}

impl Pin {
    /// PD2 = INT0 on the ATmega328P.
    pub const PD2: Pin = Pin { port: b'D', bit: 2 };
    /// PD3 = INT1 on the ATmega328P.
    pub const PD3: Pin = Pin { port: b'D', bit: 3 };
    /// PB0 (Arduino D8).
    pub const PB0: Pin = Pin { port: b'B', bit: 0 };
    /// PB1 = OC1A (Arduino D9).
    pub const PB1: Pin = Pin { port: b'B', bit: 1 };

    /// The pin `port` (an ASCII letter, either case) bit `bit` (0..=7).
    /// Panics on anything else; use [`Pin::try_new`] for input you do not control.
    pub const fn new(port: char, bit: u8) -> Pin {
        match Pin::try_new(port, bit) {
            Some(p) => p,
            None => panic!("a pin is a port letter A..Z and a bit 0..=7"),
        }
    }

    /// `None` unless `port` is an ASCII letter and `bit` is 0..=7.
    pub const fn try_new(port: char, bit: u8) -> Option<Pin> {
        if !port.is_ascii_alphabetic() || bit > 7 {
            return None;
        }
        Some(Pin { port: (port as u8).to_ascii_uppercase(), bit })
    }

    /// The port letter, upper case.
    pub fn port(self) -> char {
        self.port as char
    }

    pub fn bit(self) -> u8 {
        self.bit
    }
}

impl fmt::Display for Pin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "P{}{}", self.port as char, self.bit)
    }
}

impl fmt::Debug for Pin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

/// An input edge the host applies: `pin` becomes `high` when the core's cycle
/// counter reaches `cycle`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PinEdge {
    pub cycle: u64,
    pub pin: Pin,
    pub high: bool,
}

/// A level change of a watched pin, seen from outside the chip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PinChange {
    pub cycle: u64,
    pub pin: Pin,
    pub high: bool,
}

/// The core's state after a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Still running (or sleeping with interrupts enabled, waiting for one).
    Running,
    /// The firmware slept with interrupts disabled: it has ended. The data
    /// space stays readable (a copy made when simavr tore the core down).
    Done,
    /// simavr stopped the core (bad opcode, jump outside flash, …).
    Crashed,
}

/// Interrupt latency figures for one external interrupt (INT0, INT1, …).
/// A timer's present period, in CPU cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimerPeriod {
    pub start_cycle: u64,
    pub period_cycles: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IrqLatency {
    /// The vector number (INT0 = 1, INT1 = 2 on the ATmega328P).
    pub vector: u8,
    /// The vector's byte address in flash (INT0 = 0x0004, INT1 = 0x0008).
    pub vector_addr: u32,
    /// The pin whose edges trigger it.
    pub pin: Pin,
    /// Edges measured: applied while the interrupt was enabled and matched
    /// its sense control (EICRA), and then serviced.
    pub count: u64,
    /// Largest cycles from an edge's cycle to the PC reaching the vector.
    pub max_cycles: u64,
    /// Mean of the same (0 when `count` is 0).
    pub mean_cycles: f64,
    /// Edges superseded before being serviced: a second triggering edge on
    /// the same pin arrived while the first one still waited for the vector.
    pub missed: u64,
}

/// Why loading or using the simulator failed. Each names what went wrong.
#[derive(Debug)]
pub enum AvrError {
    /// The crate was built without the `simavr` feature.
    NoSimavr,
    /// The firmware file could not be read.
    Io { path: PathBuf, source: std::io::Error },
    /// The file is not a 32-bit AVR ELF executable.
    NotElf { path: PathBuf, why: String },
    /// simavr does not know this MCU name.
    UnknownMcu { mcu: String },
    /// simavr refused the firmware.
    Load { path: PathBuf, why: String },
    /// The frequency is zero.
    BadFrequency(u32),
    /// The MCU has no such pin.
    NoSuchPin(Pin),
    /// Too many watched pins (the shim keeps at most 32).
    TooManyWatches,
    /// The profile's counters (16 bytes per flash word) could not be allocated.
    Profile,
}

impl fmt::Display for AvrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AvrError::NoSimavr => f.write_str(NO_FEATURE),
            AvrError::Io { path, source } => write!(f, "{}: cannot read the firmware: {source}", path.display()),
            AvrError::NotElf { path, why } => write!(f, "{}: not an AVR ELF file: {why}", path.display()),
            AvrError::UnknownMcu { mcu } => write!(f, "unknown mcu '{mcu}': simavr does not model it (e.g. \"atmega328p\")"),
            AvrError::Load { path, why } => write!(f, "{}: simavr could not load it: {why}", path.display()),
            AvrError::BadFrequency(h) => write!(f, "bad clock frequency {h} Hz"),
            AvrError::NoSuchPin(p) => write!(f, "this MCU has no pin {p}"),
            AvrError::TooManyWatches => f.write_str("too many watched pins (at most 32)"),
            AvrError::Profile => f.write_str("out of memory for the profile's counters"),
        }
    }
}

impl std::error::Error for AvrError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AvrError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Checks the ELF header: magic, 32-bit, machine EM_AVR (83).
fn check_elf(path: &Path) -> Result<(), AvrError> {
    let mut f = std::fs::File::open(path).map_err(|source| AvrError::Io { path: path.to_owned(), source })?;
    let mut h = [0u8; 20];
    let mut n = 0;
    while n < h.len() {
        match f.read(&mut h[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(source) => return Err(AvrError::Io { path: path.to_owned(), source }),
        }
    }
    let not = |why: &str| Err(AvrError::NotElf { path: path.to_owned(), why: why.to_string() });
    if n < 4 || &h[..4] != b"\x7fELF" {
        return not("no ELF magic at the start (is it a .hex or a text file?)");
    }
    if n < 20 {
        return not("truncated ELF header");
    }
    if h[4] != 1 {
        return not("not a 32-bit ELF (AVR ELF files are 32-bit)");
    }
    let machine = if h[5] == 2 { u16::from_be_bytes([h[18], h[19]]) } else { u16::from_le_bytes([h[18], h[19]]) };
    if machine != 83 {
        return not(&format!("ELF machine is {machine}, not AVR (83)"));
    }
    Ok(())
}

/// One simulated AVR. `Send` (run one per thread), not `Sync`. Dropping it
/// frees the simulator.
pub struct Avr {
    raw: sys::Raw,
    changes: Vec<sys::CChange>,
    cedges: Vec<sys::CEdge>,
}

impl Avr {
    /// Loads `elf` into a new `mcu` (simavr's name, e.g. "atmega328p") clocked
    /// at `freq_hz`, out of reset. The frequency given wins over any `.mmcu`
    /// section in the ELF. UART0 console printing is off, and the core never
    /// sleeps in real time.
    pub fn load(elf: &Path, mcu: &str, freq_hz: u32) -> Result<Avr, AvrError> {
        if cfg!(not(feature = "simavr")) {
            return Err(AvrError::NoSimavr);
        }
        if freq_hz == 0 {
            return Err(AvrError::BadFrequency(freq_hz));
        }
        check_elf(elf)?;
        let path = elf.to_str().ok_or_else(|| AvrError::Load { path: elf.to_owned(), why: "the path is not UTF-8".into() })?;
        match sys::Raw::new(path, mcu, freq_hz) {
            Ok(raw) => Ok(Avr { raw, changes: Vec::new(), cedges: Vec::new() }),
            Err(why) if why.starts_with("unknown mcu") => Err(AvrError::UnknownMcu { mcu: mcu.to_string() }),
            Err(why) if why == NO_FEATURE => Err(AvrError::NoSimavr),
            Err(why) => Err(AvrError::Load { path: elf.to_owned(), why }),
        }
    }

    /// The core's cycle counter (cycles since reset).
    pub fn cycle(&self) -> u64 {
        self.raw.cycle()
    }

    pub fn freq_hz(&self) -> u32 {
        self.raw.freq()
    }

    /// The program counter, as a byte address.
    pub fn pc(&self) -> u32 {
        self.raw.pc()
    }

    pub fn state(&self) -> RunState {
        to_state(self.raw.state())
    }

    /// Drives the input pin `pin` to `high` now (at the current cycle). The
    /// level stays driven: simavr's pull-up (a PORT bit written while the pin
    /// is an input) does not override it. Ignored once the core is Done.
    pub fn set_input(&mut self, pin: Pin, high: bool) -> Result<(), AvrError> {
        self.check_pin(pin)?;
        self.raw.set_input(pin.port, pin.bit, high);
        Ok(())
    }

    /// Runs until the cycle counter reaches `cycle` (it may pass it by the
    /// rest of the last instruction, ≤ 4 cycles) or the core ends. Each
    /// edge is applied as soon as the counter reaches its cycle, before the
    /// next instruction; edges with a cycle already past are applied at once.
    /// Edges are sorted by cycle here if they are not; edges on pins the MCU
    /// does not have are ignored. Edges later than where the run stops are
    /// not applied (see [`Avr::run_until_counted`]).
    pub fn run_until(&mut self, cycle: u64, edges: &[PinEdge]) -> RunState {
        self.run_until_counted(cycle, edges).0
    }

    /// [`Avr::run_until`], also returning how many of `edges` (in cycle
    /// order) were applied.
    pub fn run_until_counted(&mut self, cycle: u64, edges: &[PinEdge]) -> (RunState, usize) {
        self.cedges.clear();
        self.cedges.extend(edges.iter().map(|e| sys::CEdge {
            cycle: e.cycle,
            port: e.pin.port,
            bit: e.pin.bit,
            high: e.high as u8,
            _pad: [0; 5],
        }));
        if !self.cedges.windows(2).all(|w| w[0].cycle <= w[1].cycle) {
            self.cedges.sort_by_key(|e| e.cycle);
        }
        let (st, n) = self.raw.run_until(cycle, &self.cedges);
        (to_state(st), n)
    }

    /// Records every level change of `pin` from now on, as seen from outside
    /// the chip: PORT writes, DDR changes, and the timer compare output
    /// (OC1A on PB1, …) while its COM bits connect it.
    pub fn watch_output(&mut self, pin: Pin) -> Result<(), AvrError> {
        self.check_pin(pin)?;
        match self.raw.watch(pin.port, pin.bit) {
            0 => Ok(()),
            -2 => Err(AvrError::TooManyWatches),
            _ => Err(AvrError::NoSuchPin(pin)),
        }
    }

    /// Moves the recorded changes of watched pins into `out`, in the order
    /// they were recorded (cycle order per pin).
    pub fn drain_pin_changes(&mut self, out: &mut Vec<PinChange>) {
        self.changes.clear();
        self.raw.take_changes(&mut self.changes);
        out.extend(self.changes.iter().map(|c| PinChange {
            cycle: c.cycle,
            pin: Pin { port: c.port, bit: c.bit },
            high: c.high != 0,
        }));
    }

    /// The pin's level now: for an output its driven level (PORT bit, or the
    /// timer compare output when connected), for an input its PIN bit.
    /// `None` for a pin the MCU lacks, or an unwatched pin after the end.
    pub fn output_level(&self, pin: Pin) -> Option<bool> {
        match self.raw.level(pin.port, pin.bit) {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        }
    }

    /// Moves the bytes the firmware sent on UART0 into `out`.
    pub fn drain_uart(&mut self, out: &mut Vec<u8>) {
        self.raw.take_uart(out);
    }

    /// A byte of the data space (registers, IO, SRAM; data addresses, e.g.
    /// PORTB = 0x25 on the ATmega328P); 0 beyond its end.
    pub fn read_data(&self, addr: u16) -> u8 {
        self.raw.read_data(addr).unwrap_or(0)
    }

    /// How much of the RAM the stack has reached since reset. The RAM above
    /// `.data` + `.bss` is painted at load (as a firmware's own `.init1`
    /// painter would); the lowest address the stack has overwritten is its
    /// high-water mark. A frame that reserves bytes it never writes, or a
    /// write of the paint value itself at the very edge, reads as unused:
    /// the figure is a lower bound on the peak, exact to those bytes.
    pub fn stack_usage(&self) -> StackUsage {
        let static_end = u32::from(self.raw.static_end());
        let ram_end = self.raw.data_len();
        let low = self.raw.stack_low().clamp(static_end, ram_end);
        StackUsage { static_end, ram_end, stack_low: low }
    }

    /// Latency figures of every external interrupt the MCU has.
    pub fn irq_latency(&self) -> Vec<IrqLatency> {
        self.raw
            .eint_stats()
            .into_iter()
            .map(|s| IrqLatency {
                vector: s.vector,
                vector_addr: s.byte_addr,
                pin: Pin { port: s.port, bit: s.bit },
                count: s.count,
                max_cycles: s.max,
                mean_cycles: if s.count > 0 { s.sum as f64 / s.count as f64 } else { 0.0 },
                missed: s.missed,
            })
            .collect()
    }

    /// The figures of the interrupt whose vector is at byte address `addr`
    /// (0x0004 = INT0, 0x0008 = INT1 on the ATmega328P).
    pub fn irq_latency_at(&self, addr: u32) -> Option<IrqLatency> {
        self.irq_latency().into_iter().find(|l| l.vector_addr == addr)
    }

    /// The timer whose compare output drives `pin` (OC1A = PB1): the
    /// cycle its present period began (its last overflow) and the period's
    /// length in cycles. `None` when no timer output is on that pin.
    pub fn timer_period(&self, pin: Pin) -> Option<TimerPeriod> {
        self.raw.timer_period(pin.port, pin.bit).map(|(start_cycle, period_cycles)| TimerPeriod { start_cycle, period_cycles })
    }

    /// Starts counting, from zero, the cycles spent in and the executions
    /// of every instruction (by the flash word it starts at) in the runs
    /// that follow. An interrupt's entry counts on the instruction before
    /// it. Costs the simulation about two memory writes per instruction.
    pub fn start_profile(&mut self) -> Result<(), AvrError> {
        // No instruction starts at u32::MAX: the gate stays open.
        self.start_profile_between(u32::MAX, u32::MAX)
    }

    /// [`Avr::start_profile`], counting only from each time the core reaches
    /// byte address `on` until it reaches `off` (e.g. the first and the last
    /// instruction of a loop's step): interrupts taken inside count, the
    /// rest of the program does not. `on` = `u32::MAX` opens the gate at once.
    pub fn start_profile_between(&mut self, on: u32, off: u32) -> Result<(), AvrError> {
        if self.raw.profile_start(on, off) == 0 { Err(AvrError::Profile) } else { Ok(()) }
    }

    /// The profile since [`Avr::start_profile`] (empty when it never ran).
    pub fn profile(&self) -> Profile {
        let (cycles, visits) = self.raw.profile_read();
        Profile { cycles, visits }
    }

    fn check_pin(&self, pin: Pin) -> Result<(), AvrError> {
        if self.raw.has_pin(pin.port, pin.bit) { Ok(()) } else { Err(AvrError::NoSuchPin(pin)) }
    }
}

/// Cycles and executions per flash word (index = byte address / 2).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Profile {
    pub cycles: Vec<u64>,
    pub visits: Vec<u64>,
}

impl Profile {
    /// Cycles spent in instructions starting at byte addresses `start..end`.
    pub fn cycles_in(&self, start: u32, end: u32) -> u64 {
        let (a, b) = ((start / 2) as usize, (end.div_ceil(2) as usize).min(self.cycles.len()));
        if a >= b { 0 } else { self.cycles[a..b].iter().sum() }
    }

    /// How often the instruction at byte address `addr` ran.
    pub fn visits_at(&self, addr: u32) -> u64 {
        self.visits.get((addr / 2) as usize).copied().unwrap_or(0)
    }

    pub fn total_cycles(&self) -> u64 {
        self.cycles.iter().sum()
    }
}

/// The RAM's high-water mark (data addresses; the ATmega328P's SRAM is
/// 0x100..=0x8ff).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StackUsage {
    /// First address above `.data` + `.bss`.
    pub static_end: u32,
    /// One past the last RAM address (ramend + 1).
    pub ram_end: u32,
    /// The lowest address the stack has written.
    pub stack_low: u32,
}

impl StackUsage {
    /// Bytes of stack used at the peak.
    pub fn peak_bytes(&self) -> u32 {
        self.ram_end - self.stack_low
    }

    /// Bytes between the static data and the deepest stack: what is left.
    pub fn free_bytes(&self) -> u32 {
        self.stack_low - self.static_end
    }
}

impl fmt::Debug for Avr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Avr").field("cycle", &self.cycle()).field("pc", &self.pc()).field("state", &self.state()).finish()
    }
}

fn to_state(s: i32) -> RunState {
    match s {
        sys::STATE_RUNNING => RunState::Running,
        sys::STATE_DONE => RunState::Done,
        _ => RunState::Crashed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pins() {
        assert_eq!(Pin::new('d', 2), Pin::PD2);
        assert_eq!(Pin::PB1.to_string(), "PB1");
        assert!(Pin::try_new('D', 8).is_none());
        assert!(Pin::try_new('1', 0).is_none());
    }

    fn assert_send<T: Send>() {}

    #[test]
    fn avr_is_send() {
        assert_send::<Avr>();
    }

    #[cfg(not(feature = "simavr"))]
    #[test]
    fn without_feature_load_says_so() {
        let e = Avr::load(Path::new("x.elf"), "atmega328p", 16_000_000).unwrap_err();
        assert!(e.to_string().contains("--features"), "{e}");
    }
}
