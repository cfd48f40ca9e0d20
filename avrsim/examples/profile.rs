//! Where a firmware's cycles go: runs an AVR ELF in simavr (no input edges)
//! and prints the cycles spent per function (self time, by the ELF's
//! symbols) and, with `--lines`, per source line of the innermost inlined
//! frame (needs the ELF's debug line tables and `avr-addr2line`).
//!
//!     cargo run -p avrsim --release --features simavr --example profile -- \
//!         firmware-avr/target/sim/running.elf [--from CYCLE] [--until CYCLE] \
//!         [--between ON,OFF] [--lines] [--top N]
//!
//! `--from` skips the start-up (default 0: from reset); the run ends at
//! `--until` (default 64 000 000, 4 s) or when the firmware halts.
//! `--between 0x1a2c,0x1b40` counts only from each time the core reaches
//! the first byte address until it reaches the second (interrupts inside
//! included). Call counts are the executions of a function's first
//! instruction. Cycles in a sleeping core count on the `sleep` instruction.
//! With `--lines`, cycles are also summed per source file.
use avrsim::{Avr, Profile, RunState};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, ExitCode};

struct Args {
    elf: PathBuf,
    from: u64,
    until: u64,
    lines: bool,
    top: usize,
    between: Option<(u32, u32)>,
}

fn address(s: &str) -> Result<u32, String> {
    let t = s.trim();
    let parsed = match t.strip_prefix("0x") {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => t.parse(),
    };
    parsed.map_err(|_| format!("--between: expected a byte address (0x1a2c or 6700), got '{t}'"))
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut elf = None;
    let (mut from, mut until, mut lines, mut top) = (0u64, 64_000_000u64, false, 25usize);
    let mut between = None;
    while let Some(a) = it.next() {
        let mut number = |name: &str| -> Result<u64, String> {
            let v = it.next().ok_or_else(|| format!("{name} needs a number"))?;
            v.parse().map_err(|_| format!("{name}: expected a whole number, got '{v}'"))
        };
        match a.as_str() {
            "--from" => from = number("--from")?,
            "--until" => until = number("--until")?,
            "--top" => top = number("--top")? as usize,
            "--lines" => lines = true,
            "--between" => {
                let v = it.next().ok_or("--between needs ON,OFF")?;
                let (on, off) = v.split_once(',').ok_or_else(|| format!("--between: expected ON,OFF, got '{v}'"))?;
                between = Some((address(on)?, address(off)?));
            }
            s if s.starts_with('-') => return Err(format!("unknown option '{s}'")),
            s => elf = Some(PathBuf::from(s)),
        }
    }
    let elf = elf.ok_or("usage: profile ELF [--from CYCLE] [--until CYCLE] [--between ON,OFF] [--lines] [--top N]")?;
    if until <= from {
        return Err(format!("--until ({until}) must be after --from ({from})"));
    }
    Ok(Args { elf, from, until, lines, top, between })
}

/// (start byte address, size, name) of the ELF's function symbols, by address.
fn functions(elf: &PathBuf) -> Result<Vec<(u32, u32, String)>, String> {
    let out = Command::new("avr-nm")
        .args(["-n", "-S", "-C", "--defined-only"])
        .arg(elf)
        .output()
        .map_err(|e| format!("avr-nm: {e} (install binutils-avr)"))?;
    if !out.status.success() {
        return Err(format!("avr-nm failed on {}: {}", elf.display(), String::from_utf8_lossy(&out.stderr)));
    }
    let mut f = Vec::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut parts = line.splitn(4, ' ');
        let (Some(addr), Some(size), Some(kind), Some(name)) = (parts.next(), parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        if !matches!(kind, "T" | "t" | "W" | "w") {
            continue;
        }
        if let (Ok(a), Ok(s)) = (u32::from_str_radix(addr, 16), u32::from_str_radix(size, 16)) {
            f.push((a, s, name.to_string()));
        }
    }
    Ok(f)
}

/// The source line of each address: the innermost inlined frame outside
/// Rust's `core` (a volatile read inside `timer::count` counts on the
/// firmware's line, not on `ptr/mod.rs`); needs the ELF's line tables.
fn source_lines(elf: &PathBuf, addrs: &[u32]) -> Result<Vec<String>, String> {
    use std::io::Write;
    let mut child = Command::new("avr-addr2line")
        .args(["-a", "-i", "-e"])
        .arg(elf)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("avr-addr2line: {e} (install binutils-avr)"))?;
    let mut input = String::new();
    for a in addrs {
        input.push_str(&format!("{a:#x}\n"));
    }
    child.stdin.take().ok_or("avr-addr2line: no stdin")?.write_all(input.as_bytes()).map_err(|e| e.to_string())?;
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&out.stdout);
    // Groups: an "0x…" address line, then its frames, innermost first.
    let mut groups: Vec<Vec<String>> = Vec::new();
    for l in text.lines() {
        if l.starts_with("0x") {
            groups.push(Vec::new());
        } else if let Some(g) = groups.last_mut() {
            g.push(short_path(l));
        }
    }
    if groups.len() != addrs.len() {
        return Err(format!("avr-addr2line gave {} answers for {} addresses", groups.len(), addrs.len()));
    }
    Ok(groups
        .into_iter()
        .map(|g| {
            let own = g.iter().find(|f| !f.starts_with("core/") && !f.starts_with("??"));
            own.or(g.first()).cloned().unwrap_or_else(|| "??:?".into())
        })
        .collect())
}

/// …/controllers/src/x.rs:12 (discriminator 3) → controllers/src/x.rs:12.
fn short_path(l: &str) -> String {
    let l = l.split(" (discriminator").next().unwrap_or(l);
    match l.rfind("/src/") {
        Some(i) => {
            let krate = l[..i].rsplit('/').next().unwrap_or("");
            format!("{krate}{}", &l[i..])
        }
        None => l.to_string(),
    }
}

fn report(args: &Args, profile: &Profile) -> Result<(), String> {
    let total = profile.total_cycles().max(1);
    let funcs = functions(&args.elf)?;
    let mut rows: Vec<(u64, u64, &str)> = funcs
        .iter()
        .map(|(a, s, n)| (profile.cycles_in(*a, a + s.max(&2)), profile.visits_at(*a), n.as_str()))
        .filter(|r| r.0 > 0)
        .collect();
    rows.sort_by(|a, b| b.0.cmp(&a.0));
    println!("{} cycles profiled (cycles {}..{})", total, args.from, args.until);
    println!("{:>12} {:>6} {:>10} {:>9}  function (self time)", "cycles", "%", "calls", "per call");
    for (c, calls, name) in rows.iter().take(args.top) {
        let per = if *calls > 0 { format!("{:.0}", *c as f64 / *calls as f64) } else { "—".into() };
        println!("{:>12} {:>6.2} {:>10} {:>9}  {name}", c, 100.0 * *c as f64 / total as f64, calls, per);
    }
    if args.lines {
        let addrs: Vec<u32> = (0..profile.cycles.len()).filter(|&w| profile.cycles[w] > 0).map(|w| (w * 2) as u32).collect();
        let lines = source_lines(&args.elf, &addrs)?;
        let mut by_line: BTreeMap<&str, u64> = BTreeMap::new();
        let mut by_file: BTreeMap<&str, u64> = BTreeMap::new();
        for (a, l) in addrs.iter().zip(&lines) {
            let c = profile.cycles[(*a / 2) as usize];
            *by_line.entry(l.as_str()).or_default() += c;
            *by_file.entry(l.rsplit_once(':').map_or(l.as_str(), |(f, _)| f)).or_default() += c;
        }
        print_shares("source file (as the lines; ?? = no line table: avr-libc, libgcc)", by_file, args.top, total);
        print_shares("source line (innermost inlined frame outside core)", by_line, args.top, total);
    }
    Ok(())
}

/// The `top` largest of `shares`, with their share of `total`, under `heading`.
fn print_shares(heading: &str, shares: BTreeMap<&str, u64>, top: usize, total: u64) {
    let mut rows: Vec<(&str, u64)> = shares.into_iter().collect();
    rows.sort_by(|a, b| b.1.cmp(&a.1));
    println!();
    println!("{:>12} {:>6}  {heading}", "cycles", "%");
    for (name, c) in rows.iter().take(top) {
        println!("{:>12} {:>6.2}  {name}", c, 100.0 * *c as f64 / total as f64);
    }
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("profile: {e}");
            return ExitCode::from(2);
        }
    };
    let run = || -> Result<(), String> {
        let mut avr = Avr::load(&args.elf, "atmega328p", 16_000_000).map_err(|e| e.to_string())?;
        if avr.run_until(args.from, &[]) != RunState::Running {
            return Err(format!("the firmware stopped before cycle {}", args.from));
        }
        match args.between {
            Some((on, off)) => avr.start_profile_between(on, off),
            None => avr.start_profile(),
        }
        .map_err(|e| e.to_string())?;
        let state = avr.run_until(args.until, &[]);
        if state == RunState::Crashed {
            return Err(format!("the firmware crashed at cycle {} (pc {:#x})", avr.cycle(), avr.pc()));
        }
        report(&args, &avr.profile())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("profile: {}: {e}", args.elf.display());
            ExitCode::FAILURE
        }
    }
}
