//! A serial port as `replay capture` needs it, on termios directly: opened
//! exclusively, raw, at a standard baud rate, read with a 100 ms timeout;
//! and the stop signals (SIGINT, SIGTERM, SIGHUP) caught into a flag.
//!
//! Why not the serialport and ctrlc crates: they bring nix, which turns on
//! libc features the rest of the workspace does not use, so a build of the
//! workspace and a build of `twin` alone would compile libc, and the Rerun
//! stack above it, twice (`.ci/run` checks that they do not). What capture
//! needs of them is this file.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};

/// How long a read waits for bytes before it reports a timeout, ms.
const READ_TIMEOUT_MS: libc::c_int = 100;

/// The baud rates a port can be set to, with their termios codes.
const BAUD_RATES: &[(u32, libc::speed_t)] = &[
    (1200, libc::B1200),
    (2400, libc::B2400),
    (4800, libc::B4800),
    (9600, libc::B9600),
    (19_200, libc::B19200),
    (38_400, libc::B38400),
    (57_600, libc::B57600),
    (115_200, libc::B115200),
    (230_400, libc::B230400),
    #[cfg(target_os = "linux")]
    (460_800, libc::B460800),
    #[cfg(target_os = "linux")]
    (500_000, libc::B500000),
    #[cfg(target_os = "linux")]
    (921_600, libc::B921600),
    #[cfg(target_os = "linux")]
    (1_000_000, libc::B1000000),
    #[cfg(target_os = "linux")]
    (2_000_000, libc::B2000000),
];

/// The baud rates [`Port::open`] takes, for messages.
pub fn supported_bauds() -> String {
    BAUD_RATES.iter().map(|(b, _)| b.to_string()).collect::<Vec<_>>().join(", ")
}

/// An open serial port (closed on drop).
pub struct Port {
    fd: OwnedFd,
}

fn last_error(what: &str) -> io::Error {
    let e = io::Error::last_os_error();
    io::Error::new(e.kind(), format!("{what}: {e}"))
}

impl Port {
    /// Opens `path` for reading at `baud`, raw (no echo, no line editing, 8N1),
    /// and exclusively: a second capture of the same port is refused.
    pub fn open(path: &str, baud: u32) -> io::Result<Port> {
        let speed = BAUD_RATES.iter().find(|(b, _)| *b == baud).map(|(_, s)| *s).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, format!("{baud} baud is not a rate this build can set: expected one of {}", supported_bauds()))
        })?;
        let c_path = CString::new(path).map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "the port's path holds a NUL byte"))?;
        // Non-blocking for the open only: a port whose modem lines are down
        // would otherwise block it.
        // SAFETY: a NUL-terminated path and plain flags.
        let raw = unsafe { libc::open(c_path.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC) };
        if raw < 0 {
            return Err(last_error("open"));
        }
        // SAFETY: `raw` is a descriptor this function just opened and owns.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        let fd_raw = fd.as_raw_fd();
        // SAFETY: ioctl and fcntl on a valid descriptor with no pointers.
        unsafe {
            if libc::ioctl(fd_raw, libc::TIOCEXCL) != 0 {
                return Err(last_error("exclusive access (TIOCEXCL)"));
            }
            let flags = libc::fcntl(fd_raw, libc::F_GETFL);
            if flags < 0 || libc::fcntl(fd_raw, libc::F_SETFL, flags & !libc::O_NONBLOCK) != 0 {
                return Err(last_error("blocking mode"));
            }
        }
        // SAFETY: termios is plain data; tcgetattr fills it before it is read.
        let mut t: libc::termios = unsafe { std::mem::zeroed() };
        // SAFETY: a valid descriptor and a pointer to a termios of ours.
        unsafe {
            if libc::tcgetattr(fd_raw, &mut t) != 0 {
                return Err(last_error("not a terminal (tcgetattr)"));
            }
            libc::cfmakeraw(&mut t);
            t.c_cflag |= libc::CLOCAL | libc::CREAD;
            // Reads return what is there; the wait is poll's (READ_TIMEOUT_MS).
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = 0;
            if libc::cfsetispeed(&mut t, speed) != 0 || libc::cfsetospeed(&mut t, speed) != 0 {
                return Err(last_error("baud rate"));
            }
            if libc::tcsetattr(fd_raw, libc::TCSANOW, &t) != 0 {
                return Err(last_error("raw mode (tcsetattr)"));
            }
        }
        Ok(Port { fd })
    }
}

impl io::Read for Port {
    /// Bytes as they come; `TimedOut` after [`READ_TIMEOUT_MS`] without any;
    /// `Ok(0)` or an error (EIO) when the other side went away.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut p = libc::pollfd { fd: self.fd.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        // SAFETY: one pollfd of ours.
        let ready = unsafe { libc::poll(&mut p, 1, READ_TIMEOUT_MS) };
        if ready < 0 {
            return Err(io::Error::last_os_error());
        }
        if ready == 0 {
            return Err(io::Error::new(io::ErrorKind::TimedOut, "no bytes within the read timeout"));
        }
        // SAFETY: the buffer is valid for its length.
        let n = unsafe { libc::read(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 { Err(io::Error::last_os_error()) } else { Ok(n as usize) }
    }
}

/// Set by SIGINT, SIGTERM and SIGHUP once [`catch_stop_signals`] ran.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_stop_signal(_: libc::c_int) {
    // An atomic store is all a signal handler may safely do here.
    STOP.store(true, Ordering::SeqCst);
}

/// Makes SIGINT (Ctrl-C), SIGTERM and SIGHUP set the stop flag instead of
/// ending the process. No `SA_RESTART`: a read waiting in poll returns at
/// once (EINTR) and the capture sees the flag.
pub fn catch_stop_signals() -> io::Result<()> {
    for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: sigaction is plain data, filled before use; the handler is
        // async-signal-safe (one atomic store).
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_stop_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            if libc::sigaction(signal, &action, std::ptr::null_mut()) != 0 {
                return Err(last_error("sigaction"));
            }
        }
    }
    Ok(())
}

/// Whether a stop signal came, or [`request_stop`] was called.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Asks a running capture to stop, as a signal does.
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}
