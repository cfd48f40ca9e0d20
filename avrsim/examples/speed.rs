//! Simulated AVR cycles per wall-clock second of `run_until`, on the `pil`
//! test fixture (Timer1 PWM running, main loop polling PIND):
//! 1. no input edges (busy loop), 2. a 20 kHz edge stream on PD2 = INT0
//! (one edge every 800 cycles, each running the ISR), in 2 ms chunks as a
//! processor-in-the-loop run would. Real time is 16e6 cycles/s.
//!
//!     cargo run -p avrsim --release --features simavr --example speed
use avrsim::{Avr, Pin, PinEdge};
use std::process::Command;
use std::time::Instant;

fn main() {
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/pil.c");
    let elf = std::env::temp_dir().join(format!("avrsim-speed-{}.elf", std::process::id()));
    let ok = Command::new("avr-gcc").args(["-mmcu=atmega328p", "-Os", "-o"]).arg(&elf).arg(src).status();
    if !matches!(ok, Ok(s) if s.success()) {
        eprintln!("SKIPPED: avr-gcc could not build {src}");
        return;
    }
    let seconds = 4u64; // simulated
    let total = seconds * 16_000_000;
    let chunk = 32_000u64; // 2 ms

    for (name, period) in [("busy loop, no edges", 0u64), ("20 kHz edge stream on INT0", 800)] {
        let mut avr = Avr::load(&elf, "atmega328p", 16_000_000).expect("load");
        avr.watch_output(Pin::PB1).unwrap();
        avr.watch_output(Pin::PB0).unwrap();
        let mut edges = Vec::new();
        let mut changes = Vec::new();
        let mut level = true;
        let mut next = 1000u64;
        let t0 = Instant::now();
        let mut now = 0;
        while now < total {
            now += chunk;
            edges.clear();
            if period > 0 {
                while next < now {
                    level = !level;
                    edges.push(PinEdge { cycle: next, pin: Pin::PD2, high: level });
                    next += period;
                }
            }
            avr.run_until(now, &edges);
            changes.clear();
            avr.drain_pin_changes(&mut changes);
        }
        let wall = t0.elapsed().as_secs_f64();
        let rate = avr.cycle() as f64 / wall;
        let lat = avr.irq_latency_at(0x0004).unwrap();
        println!(
            "{name}: {:.1} M cycles/s = {:.2}x real time ({} cycles in {:.3} s wall; INT0 serviced {}, missed {})",
            rate / 1e6,
            rate / 16e6,
            avr.cycle(),
            wall,
            lat.count,
            lat.missed
        );
    }
    std::fs::remove_file(&elf).ok();
}
