//! `replay capture` against a pseudo-terminal pair made in-process
//! (openpty): the bytes written to the master arrive unchanged in the file,
//! the file is on disk while the capture still runs (fsync every second),
//! the live statistics count records and checksum errors, and SIGINT stops
//! the capture cleanly with exit code 0.

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use controllers::Mode;
use controllers::telemetry::{Header, Record, encode_header, encode_record};

fn log_bytes(records: u32) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 300];
    let h = Header {
        firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: controllers::firmware::GainsHash(0x327a_0021), period_us: 2000, latency_us: 1000, baud: 1_000_000, start_mode: Mode::Running, swing_up: false, reset_flags: 1,
    };
    let n = encode_header(&h, &mut buf).unwrap();
    out.extend_from_slice(&buf[..n]);
    for seq in 0..records {
        let r = Record {
            seq, t_us: seq * 2000, mode: Mode::Running, cart_counts: 3, pendulum_counts: -1, duty: 5,
            limit_switch: false, dropped: seq / 100, step_cycles: 2000,
        };
        let n = encode_record(&r, &mut buf).unwrap();
        out.extend_from_slice(&buf[..n]);
    }
    // One line with a broken checksum.
    out.extend_from_slice(b"D,1,2,R,0,0,0,0,0,0*00\n");
    out
}

mod common;
use common::open_pty;

#[test]
fn capture_from_a_pty_writes_every_byte_and_stops_on_sigint() {
    let Some((mut master, slave)) = open_pty() else {
        test_support::skip("capture_from_a_pty", "openpty is not available here");
        return;
    };
    let dir = std::env::temp_dir().join(format!("replay-capture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("cap.log");
    let mut child = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(["capture", "--port", &slave, "--baud", "1000000", "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .expect("replay capture starts");
    // Once it has opened the port (it creates the file then), send the log
    // in pieces; a full pty buffer blocks the writer until the capture reads.
    common::wait_for_file(&out, Duration::from_secs(10));
    let bytes = log_bytes(3000);
    for chunk in bytes.chunks(4096) {
        master.write_all(chunk).unwrap();
    }
    master.flush().unwrap();
    // Crash safety: the file holds everything within ~1 s, while it runs.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let len = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
        if len == bytes.len() as u64 {
            break;
        }
        assert!(Instant::now() < deadline, "after 5 s the file has {len} of {} bytes", bytes.len());
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(child.try_wait().unwrap().is_none(), "the capture must still be running");
    // SAFETY: the child's pid is valid; SIGINT is what Ctrl-C sends.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "exit {:?}: {stderr}", o.status);
    assert_eq!(std::fs::read(&out).unwrap(), bytes, "the file holds the bytes unchanged");
    assert!(stderr.contains("3000 records"), "{stderr}");
    assert!(stderr.contains("checksum errors 1"), "{stderr}");
    assert!(stderr.contains("firmware dropped counter 29"), "{stderr}");
    assert!(stderr.contains("stopped by signal"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn capture_from_a_missing_port_is_bad_input() {
    let o = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(["capture", "--port", "/dev/does-not-exist", "--out", "/tmp/never-written.log", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn capture_never_overwrites_a_file_it_did_not_make() {
    let Some((_master, slave)) = open_pty() else {
        test_support::skip("capture_never_overwrites_a_file", "openpty is not available here");
        return;
    };
    let dir = std::env::temp_dir().join(format!("replay-capture-keep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("yesterday.log");
    std::fs::write(&out, b"the only copy of yesterday's run\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(["capture", "--port", &slave, "--duration", "0.2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("yesterday.log") && stderr.contains("--append"), "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), b"the only copy of yesterday's run\n");
    // With --append it goes on at the end of the file.
    let o = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(["capture", "--port", &slave, "--duration", "0.2", "--append", "-q", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&out).unwrap(), b"the only copy of yesterday's run\n");
    let _ = std::fs::remove_dir_all(&dir);
}
