//! `replay capture` against the firmware as flashed, running in simavr: its
//! UART bytes go, as the simulator produces them, into one side of a
//! pseudo-terminal pair and the capture reads the other (feature `pil`,
//! needs libsimavr-dev and firmware-avr/build-pil.sh's startup.elf).
#![cfg(feature = "pil")]

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use avrsim::{Avr, Pin};
use serial_log::stream::{LineSplitter, RawLine};
use serial_log::{Line, parse_line};

fn startup_elf() -> Option<PathBuf> {
    test_support::pil_elf_or_skip("capture_from_the_firmware_in_simavr", "startup").map(|p| test_support::repo_root().join(p))
}

mod common;
use common::open_pty;

#[test]
fn capture_from_the_firmware_in_simavr_keeps_every_byte_it_sent() {
    let Some(elf) = startup_elf() else { return };
    let Some((mut master, slave)) = open_pty() else {
        test_support::skip("capture_from_the_firmware_in_simavr", "openpty is not available here");
        return;
    };
    let dir = std::env::temp_dir().join(format!("replay-capture-simavr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("fw.log");
    let child = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(["capture", "--port", &slave, "--baud", "1000000", "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .expect("replay capture starts");
    common::wait_for_file(&out, Duration::from_secs(10));

    // One simulated second of the firmware as flashed, the limit switch open:
    // it sends its header and homes (a record every 2 ms).
    let mut avr = Avr::load(&elf, "atmega328p", 16_000_000).unwrap();
    avr.set_input(Pin::new('D', 6), false).unwrap();
    let mut sent = Vec::new();
    let mut chunk = Vec::new();
    while avr.cycle() < 16_000_000 {
        let to = avr.cycle() + 160_000;
        avr.run_until(to, &[]);
        chunk.clear();
        avr.drain_uart(&mut chunk);
        master.write_all(&chunk).unwrap();
        sent.extend_from_slice(&chunk);
    }
    master.flush().unwrap();

    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let len = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
        if len == sent.len() as u64 {
            break;
        }
        assert!(Instant::now() < deadline, "after 10 s the file has {len} of {} bytes", sent.len());
        std::thread::sleep(Duration::from_millis(100));
    }
    // SAFETY: a valid child pid; SIGINT is Ctrl-C.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "exit {:?}: {stderr}", o.status);
    let captured = std::fs::read(&out).unwrap();
    assert_eq!(captured, sent, "the file holds the firmware's bytes unchanged");

    // What was captured is a clean log: one header, a record per period.
    let (mut headers, mut records, mut damaged) = (0, 0, 0);
    let mut splitter = LineSplitter::new();
    splitter.push(&captured, |_, raw| match raw {
        RawLine::Complete(l) => match parse_line(l) {
            Ok(Line::Header(h)) => {
                assert_eq!(h.start_mode, controllers::Mode::Homing);
                headers += 1;
            }
            Ok(Line::Record(_)) => records += 1,
            Ok(Line::Event(_)) => {}
            Err(_) => damaged += 1,
        },
        _ => damaged += 1,
    });
    eprintln!("captured {} bytes: {headers} header, {records} records, {damaged} damaged", captured.len());
    assert_eq!((headers, damaged), (1, 0));
    assert!((495..=500).contains(&records), "a record every 2 ms for ≈1 s: {records}");
    assert!(stderr.contains(&format!("{records} records")), "{stderr}");
    assert!(stderr.contains("checksum errors 0"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
