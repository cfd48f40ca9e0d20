//! Shared by the capture tests: a pseudo-terminal pair made in-process.
#![allow(dead_code)]

use std::os::fd::FromRawFd;

use serde_json::{Value, json};
use test_support::golden;

/// A raw pty pair; dropping it closes both ends (the port vanishes).
pub struct Pty {
    pub master: std::fs::File,
    pub slave: std::os::fd::OwnedFd,
    pub path: std::path::PathBuf,
}

/// A pty pair in raw mode, both ends close-on-exec (a capture the test
/// starts must not inherit the master: it would keep the port alive).
pub fn open_pty_pair() -> Option<Pty> {
    let mut master: libc::c_int = -1;
    let mut slave: libc::c_int = -1;
    // SAFETY: openpty writes two descriptors into the given ints; the name,
    // termios and winsize pointers may be null.
    let rc = unsafe { libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), std::ptr::null()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: fcntl on two valid descriptors.
    unsafe {
        libc::fcntl(master, libc::F_SETFD, libc::FD_CLOEXEC);
        libc::fcntl(slave, libc::F_SETFD, libc::FD_CLOEXEC);
    }
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: the buffer is 128 bytes and its length is passed.
    let rc = unsafe { libc::ttyname_r(slave, name.as_mut_ptr(), name.len()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: ttyname_r wrote a NUL-terminated string into name.
    let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }.to_string_lossy().into_owned();
    // The raw mode keeps the line discipline from rewriting the bytes.
    // SAFETY: slave is a valid descriptor from openpty.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        libc::tcgetattr(slave, &mut t);
        libc::cfmakeraw(&mut t);
        libc::tcsetattr(slave, libc::TCSANOW, &t);
    }
    // SAFETY: both descriptors are ours from here on.
    Some(Pty {
        master: unsafe { std::fs::File::from_raw_fd(master) },
        slave: unsafe { std::os::fd::OwnedFd::from_raw_fd(slave) },
        path: path.into(),
    })
}

/// (master fd, slave path). The slave stays open in this process for the
/// test's life, so the master never sees a hang-up between the capture's
/// open and close.
pub fn open_pty() -> Option<(std::fs::File, String)> {
    let p = open_pty_pair()?;
    std::mem::forget(p.slave);
    Some((p.master, p.path.to_string_lossy().into_owned()))
}

/// Waits until `path` exists (the capture created its output, so its port
/// is open), failing after `bound`.
#[allow(dead_code)]
pub fn wait_for_file(path: &std::path::Path, bound: std::time::Duration) {
    let deadline = std::time::Instant::now() + bound;
    while !path.exists() {
        assert!(std::time::Instant::now() < deadline, "{} did not appear within {bound:?}", path.display());
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// `replay` with `args`, CSV and JSON outputs in `dir`: the exit code, the
/// CSV's digest and the summary.
pub fn replay_digest(args: &[&str], dir: &std::path::Path) -> Value {
    let csv = dir.join("replay.csv");
    let json = dir.join("replay.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend_from_slice(&["--quiet", "--csv", csv.to_str().unwrap(), "--json", json.to_str().unwrap()]);
    let (code, _, stderr) = golden::run(env!("CARGO_BIN_EXE_replay"), &all);
    assert!(code == 0 || code == 1, "replay {args:?}: exit {code}: {stderr}");
    json!({ "exit": code, "csv": golden::file_digest(&csv), "summary": golden::read_json(&json) })
}

