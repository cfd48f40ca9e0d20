//! simavr through avrsim, on the fixtures in tests/fixtures/ (compiled with
//! avr-gcc at test time; without avr-gcc these tests print SKIPPED).
#![cfg(feature = "simavr")]

mod common;

use avrsim::{Avr, AvrError, Pin, PinChange, PinEdge, RunState};
use common::{F_CPU, fixture};

// ATmega328P data addresses
const GPIOR0: u16 = 0x3E;
const GPIOR1: u16 = 0x4A;
const GPIOR2: u16 = 0x4B;
const UCSR0A: u16 = 0xC0;
const UBRR0L: u16 = 0xC4;
const PD4: Pin = Pin::new('D', 4);
const PD5: Pin = Pin::new('D', 5);

fn load(name: &str) -> Option<Avr> {
    let elf = fixture(name)?;
    Some(Avr::load(&elf, "atmega328p", F_CPU).expect("load fixture"))
}

fn changes_of(avr: &mut Avr, pin: Pin) -> Vec<PinChange> {
    let mut all = Vec::new();
    avr.drain_pin_changes(&mut all);
    all.into_iter().filter(|c| c.pin == pin).collect()
}

fn int0_count(avr: &Avr) -> u16 {
    u16::from_le_bytes([avr.read_data(GPIOR1), avr.read_data(GPIOR2)])
}

/// Pairs of (rise, fall) cycles of a pin's changes.
fn pulses(ch: &[PinChange]) -> Vec<(u64, u64)> {
    let mut out = Vec::new();
    let mut rise = None;
    for c in ch {
        match (c.high, rise) {
            (true, _) => rise = Some(c.cycle),
            (false, Some(r)) => {
                out.push((r, c.cycle));
                rise = None;
            }
            (false, None) => {}
        }
    }
    out
}

#[test]
fn int0_isr_counts_every_edge_and_toggles_pb0_with_plausible_latency() {
    let Some(mut avr) = load("pil") else { return };
    avr.watch_output(Pin::PB0).unwrap();
    // 50 edges at 20 kHz (one every 800 cycles) on PD2 = INT0, any change
    let edges: Vec<PinEdge> =
        (0..50u64).map(|i| PinEdge { cycle: 100_000 + i * 800, pin: Pin::PD2, high: i % 2 == 1 }).collect();
    assert_eq!(avr.run_until(150_000, &edges), RunState::Running);
    assert_eq!(int0_count(&avr), 50);

    let pb0 = changes_of(&mut avr, Pin::PB0);
    assert_eq!(pb0.len(), 50, "{pb0:?}");
    for (i, (c, e)) in pb0.iter().zip(&edges).enumerate() {
        assert_eq!(c.high, i % 2 == 0, "PB0 alternates, starting high");
        let d = c.cycle - e.cycle;
        assert!((5..100).contains(&d), "PB0 toggled {d} cycles after edge {i}");
    }

    let l = avr.irq_latency_at(0x0004).expect("INT0");
    assert_eq!((l.vector, l.pin, l.count, l.missed), (1, Pin::PD2, 50, 0), "{l:?}");
    assert!(l.max_cycles >= 1 && l.max_cycles <= 20, "{l:?}");
    assert!(l.mean_cycles >= 1.0 && l.mean_cycles <= l.max_cycles as f64, "{l:?}");
    let l1 = avr.irq_latency_at(0x0008).expect("INT1");
    assert_eq!((l1.vector, l1.pin, l1.count), (2, Pin::PD3, 0));
    println!("INT0 latency: {l:?}");
}

#[test]
fn an_edge_superseded_while_the_isr_runs_is_counted_as_missed() {
    let Some(mut avr) = load("pil") else { return };
    avr.set_input(Pin::PD2, true).unwrap();
    assert_eq!(avr.run_until(100_000, &[]), RunState::Running);
    // 3 edges 10 cycles apart: the 2nd arrives inside the ISR (I = 0) and
    // sets INTF0; the 3rd finds INTF0 still set and replaces it.
    let edges: Vec<PinEdge> =
        (0..3u64).map(|i| PinEdge { cycle: 100_100 + i * 10, pin: Pin::PD2, high: i % 2 == 1 }).collect();
    avr.run_until(110_000, &edges);
    let l = avr.irq_latency_at(0x0004).unwrap();
    assert_eq!((l.count, l.missed), (2, 1), "{l:?}");
    assert_eq!(int0_count(&avr), 2, "two ISR runs for three edges");
    assert!(l.max_cycles > 10, "the 3rd edge waited for the ISR to return: {l:?}");
}

#[test]
fn timer1_fast_pwm_mode14_oc1a_is_high_for_ocr1a_plus_one_cycles() {
    let Some(mut avr) = load("pil") else { return };
    avr.watch_output(Pin::PB1).unwrap();
    assert_eq!(avr.run_until(400_000, &[]), RunState::Running);
    let ch = changes_of(&mut avr, Pin::PB1);
    let p = pulses(&ch);
    assert!(p.len() >= 12, "{ch:?}");
    for w in p.windows(2) {
        assert_eq!(w[0].1 - w[0].0, 8000, "high time = OCR1A + 1 = 7999 + 1: {p:?}");
        assert_eq!(w[1].0 - w[0].0, 32_000, "period = ICR1 + 1: {p:?}");
    }
    // exact, even while the core executes 1- and 2-cycle instructions
    // around the event: the change cycle is the timer event's cycle
    let start = p[0].0;
    assert!(p.iter().enumerate().all(|(i, &(r, _))| r == start + 32_000 * i as u64));
    assert_eq!(avr.output_level(Pin::PB1), Some(ch.last().unwrap().high));
}

#[test]
fn timer_period_gives_the_pwm_timers_period_start_and_length() {
    let Some(mut avr) = load("pil") else { return };
    avr.watch_output(Pin::PB1).unwrap();
    assert_eq!(avr.run_until(400_000, &[]), RunState::Running);
    let p = pulses(&changes_of(&mut avr, Pin::PB1));
    let tp = avr.timer_period(Pin::PB1).expect("OC1A is on PB1");
    assert_eq!(tp.period_cycles, 32_000);
    let last_rise = p.last().unwrap().0;
    // the last period began at or after the last rise seen, on the same grid
    assert_eq!((tp.start_cycle - last_rise) % 32_000, 0, "{tp:?}, rises {p:?}");
    assert!(tp.start_cycle <= avr.cycle() && avr.cycle() - tp.start_cycle < 32_000, "{tp:?} at {}", avr.cycle());
    assert_eq!(avr.timer_period(Pin::PD2), None, "no timer output on PD2");
}

#[test]
fn uart0_at_1_mbaud_sends_the_exact_string() {
    let Some(mut avr) = load("pil") else { return };
    avr.run_until(50_000, &[]);
    let mut u = Vec::new();
    avr.drain_uart(&mut u);
    assert_eq!(u, b"hello avrsim\n");
    assert_eq!(avr.read_data(UBRR0L), 1);
    assert_ne!(avr.read_data(UCSR0A) & 0x02, 0, "U2X0");
    u.clear();
    avr.drain_uart(&mut u);
    assert!(u.is_empty(), "drained");
}

#[test]
fn a_pulled_up_input_the_host_drives_low_reads_low() {
    let Some(mut avr) = load("pil") else { return };
    // driven low from reset; the firmware then enables the pull-up (PORTD4 = 1)
    avr.set_input(PD4, false).unwrap();
    avr.run_until(20_000, &[]);
    assert_eq!(avr.read_data(0x2B) & 0x10, 0x10, "PORTD4 = 1: pull-up on");
    assert_eq!(avr.read_data(GPIOR0) & 0x10, 0, "the firmware reads PD4 low");
    avr.run_until(30_000, &[PinEdge { cycle: 25_000, pin: PD4, high: true }]);
    assert_eq!(avr.read_data(GPIOR0) & 0x10, 0x10);
    avr.run_until(40_000, &[PinEdge { cycle: 35_000, pin: PD4, high: false }]);
    assert_eq!(avr.read_data(GPIOR0) & 0x10, 0);
    // an undriven input with the pull-up reads high (PD2, never driven here)
    assert_eq!(avr.read_data(GPIOR0) & 0x04, 0x04);
    // and an undriven input without pull-up reads low (PD5)
    assert_eq!(avr.read_data(GPIOR0) & 0x20, 0);
}

#[test]
fn sleeping_with_interrupts_off_ends_the_run_as_done() {
    let Some(mut avr) = load("pil") else { return };
    assert_eq!(avr.run_until(50_000, &[]), RunState::Running);
    let (st, n) = avr.run_until_counted(1_000_000, &[PinEdge { cycle: 60_000, pin: PD5, high: true }]);
    assert_eq!((st, n), (RunState::Done, 1));
    let end = avr.cycle();
    assert!(end > 60_000 && end < 60_100, "ended at {end}");
    assert_eq!(avr.state(), RunState::Done);
    // still readable after simavr tore the core down
    assert_eq!(avr.read_data(UBRR0L), 1);
    assert_eq!(avr.read_data(0x2A), 0, "DDRD: all inputs");
    assert_eq!(avr.run_until(2_000_000, &[]), RunState::Done);
    assert_eq!(avr.cycle(), end);
    avr.set_input(PD5, false).unwrap(); // ignored, no crash
}

#[test]
fn simavr_loads_ocr1a_immediately_in_fast_pwm_not_at_bottom() {
    let Some(mut avr) = load("ocr") else { return };
    avr.watch_output(Pin::PB1).unwrap();
    assert_eq!(avr.run_until(20 * 32_000, &[]), RunState::Done);
    let ch = changes_of(&mut avr, Pin::PB1);
    let p = pulses(&ch);
    let start = p[0].0;
    // (period index from the first rise, rise offset, high time)
    let seen: Vec<(u64, u64, u64)> =
        p.iter().map(|&(r, f)| ((r - start) / 32_000, (r - start) % 32_000, f - r)).collect();
    println!("OC1A pulses (period, rise offset, high): {seen:?}");
    // P1 normal; P2: 15999 written at TCNT1 ~ 4000 (before the match at
    // 8000) takes effect in the same period: high 16000. A double-buffered
    // OCR1A (the hardware) would give 8000 here and 16000 in P3.
    // (pulse periods count from the first rise: P1 of the fixture = 1)
    assert_eq!(seen[0], (0, 0, 8000));
    assert_eq!(seen[1], (1, 0, 8000));
    assert_eq!(seen[2], (2, 0, 16_000), "immediate OCR1A update (hardware: 8000 here, 16000 next)");
    assert_eq!(seen[3], (3, 0, 16_000), "7999 written at ~20000, after the match: no effect this period");
    assert_eq!(seen[4], (4, 0, 8000));
    // P5: 15999 written at ~10000, after the match at 8000: simavr raises
    // OC1A again mid-period (a second pulse) that falls at 16000.
    assert_eq!(seen[5], (5, 0, 8000));
    let (per, off, high) = seen[6];
    assert_eq!(per, 5, "second pulse inside P5");
    assert!((10_000..10_100).contains(&off), "re-raised at the OCR1A write: {off}");
    assert_eq!(off + high, 16_000, "falls at the new match");
    assert_eq!(seen[7], (6, 0, 16_000));
    assert_eq!(seen.len(), 8);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let dir = std::env::temp_dir().join(format!("avrsim-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("missing.elf");
    let e = Avr::load(&missing, "atmega328p", F_CPU).unwrap_err();
    assert!(matches!(e, AvrError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("missing.elf"), "{e}");

    let text = dir.join("notes.elf");
    std::fs::write(&text, "this is not a firmware\n").unwrap();
    let e = Avr::load(&text, "atmega328p", F_CPU).unwrap_err();
    assert!(matches!(e, AvrError::NotElf { .. }), "{e:?}");
    assert!(e.to_string().contains("notes.elf"), "{e}");

    let empty = dir.join("empty.elf");
    std::fs::write(&empty, "").unwrap();
    assert!(matches!(Avr::load(&empty, "atmega328p", F_CPU), Err(AvrError::NotElf { .. })));

    // a host ELF (this test binary): not for the AVR
    let me = std::env::current_exe().unwrap();
    let e = Avr::load(&me, "atmega328p", F_CPU).unwrap_err();
    assert!(matches!(e, AvrError::NotElf { .. }), "{e:?}");

    let Some(elf) = fixture("pil") else { return };
    let e = Avr::load(&elf, "atmega9999", F_CPU).unwrap_err();
    assert!(matches!(e, AvrError::UnknownMcu { .. }), "{e:?}");
    assert!(e.to_string().contains("atmega9999"), "{e}");
    assert!(matches!(Avr::load(&elf, "atmega328p", 0), Err(AvrError::BadFrequency(0))));

    let mut avr = Avr::load(&elf, "atmega328p", F_CPU).unwrap();
    assert!(matches!(avr.set_input(Pin::new('A', 0), true), Err(AvrError::NoSuchPin(_))), "no PORTA on the m328p");
    assert!(matches!(avr.watch_output(Pin::new('E', 1)), Err(AvrError::NoSuchPin(_))));
    assert_eq!(avr.output_level(Pin::new('A', 0)), None);
    assert_eq!(avr.read_data(0xffff), 0);
    // an edge on a missing pin, and edges out of order: no panic
    let edges = [
        PinEdge { cycle: 2000, pin: Pin::PD2, high: false },
        PinEdge { cycle: 1000, pin: Pin::new('A', 3), high: true },
    ];
    assert_eq!(avr.run_until(5000, &edges), RunState::Running);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn instances_run_in_parallel_threads_and_agree() {
    let Some(elf) = fixture("pil") else { return };
    let run = |elf: std::path::PathBuf| {
        std::thread::spawn(move || {
            let mut avr = Avr::load(&elf, "atmega328p", F_CPU).unwrap();
            avr.watch_output(Pin::PB0).unwrap();
            let edges: Vec<PinEdge> =
                (0..200u64).map(|i| PinEdge { cycle: 10_000 + i * 777, pin: Pin::PD2, high: i % 2 == 1 }).collect();
            avr.run_until(200_000, &edges);
            let mut ch = Vec::new();
            avr.drain_pin_changes(&mut ch);
            (int0_count(&avr), ch)
        })
    };
    let a = run(elf.clone());
    let b = run(elf);
    let (a, b) = (a.join().unwrap(), b.join().unwrap());
    assert_eq!(a.0, 200);
    assert_eq!(a, b);
}

#[test]
fn the_stack_high_water_mark_is_the_depth_the_firmware_reached() {
    let Some(mut avr) = load("stack") else { return };
    let before = avr.stack_usage();
    assert_eq!(before.ram_end, 0x900, "the ATmega328P's RAM ends at 0x8ff");
    // .data (depth = 8) and .bss (sink[100]) lie below the paint.
    assert!(before.static_end >= 0x100 + 101 && before.static_end < 0x100 + 140, "{before:?}");
    assert_eq!(before.peak_bytes(), 0, "nothing has run: the paint is intact");
    let state = avr.run_until(2_000_000, &[]);
    assert_eq!(state, RunState::Done, "the fixture sleeps with interrupts off");
    let after = avr.stack_usage();
    // Nine frames (depth 8 down to 0) of a 64-byte buffer, plus the return
    // addresses, saved registers and main's frame.
    assert!(after.peak_bytes() >= 9 * 64 && after.peak_bytes() <= 9 * 64 + 9 * 16 + 32, "{after:?}: peak {} B", after.peak_bytes());
    assert_eq!(after.free_bytes() + after.peak_bytes(), after.ram_end - after.static_end);
}


#[test]
fn the_profile_counts_every_cycle_and_each_interrupt_entry() {
    let Some(mut avr) = load("pil") else { return };
    assert!(avr.profile().cycles.is_empty(), "no profile before it is started");
    avr.run_until(50_000, &[]);
    avr.start_profile().unwrap();
    let from = avr.cycle();
    let edges: Vec<PinEdge> =
        (0..50u64).map(|i| PinEdge { cycle: 100_000 + i * 800, pin: Pin::PD2, high: i % 2 == 1 }).collect();
    assert_eq!(avr.run_until(150_000, &edges), RunState::Running);
    let p = avr.profile();
    assert_eq!(p.cycles.len(), 32 * 1024 / 2, "one counter per flash word of the ATmega328P");
    assert_eq!(p.total_cycles(), avr.cycle() - from, "every cycle run is on some instruction");
    // INT0's vector (byte address 4, a jump to the handler) runs once per
    // serviced edge, and nothing else jumps there.
    assert_eq!(p.visits_at(0x0004), 50);
    assert!(p.cycles_in(0x0004, 0x0008) >= 50 * 3, "a jmp takes 3 cycles");
    // Started again, it counts from zero.
    avr.start_profile().unwrap();
    avr.run_until(160_000, &[]);
    assert_eq!(avr.profile().visits_at(0x0004), 0);
}

#[test]
fn a_gated_profile_counts_from_the_gate_on() {
    let Some(mut avr) = load("pil") else { return };
    // On at INT0's vector, never off: nothing counts before the first edge.
    avr.start_profile_between(0x0004, u32::MAX).unwrap();
    let edges: Vec<PinEdge> = (0..4u64).map(|i| PinEdge { cycle: 100_000 + i * 800, pin: Pin::PD2, high: i % 2 == 1 }).collect();
    avr.run_until(150_000, &edges);
    let p = avr.profile();
    let counted = p.total_cycles();
    assert!((150_000 - 100_000 - 25..=150_000 - 100_000 + 4).contains(&counted), "{counted} cycles counted");
    assert_eq!(p.visits_at(0x0004), 4);
}
