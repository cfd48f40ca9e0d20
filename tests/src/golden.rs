//! Golden files: what the twin and replay produced before the Step 9
//! restructuring, pinned so that every move after it is shown to change
//! nothing (or changes only what a commit names as a deliberate fix).
//!
//! Each golden is one JSON file in `tests/golden/`. A check compares a fresh
//! result with it: every key the golden holds must be there with the same
//! value (numbers bit for bit, through serde_json's float round trip); keys
//! the fresh result adds are allowed, so a report may grow. Timings, which
//! no run can repeat, are removed before comparing and before writing.
//!
//! `GOLDEN_BLESS=1` writes the fresh results instead of comparing: run it
//! only on a commit whose behaviour is the reference, and commit the files.
//!

use std::path::Path;

use serde_json::Value;

/// Keys whose values are wall-clock measurements.
pub const VOLATILE: [&str; 4] = ["wall_time_s", "real_time_factor", "avr_cycles_per_s", "wall_s"];


/// 64-bit FNV-1a of a file's bytes, as hex: a trajectory written with
/// shortest round-trip floats changes its hash when any bit of any value does.
pub fn fnv64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// `value` without the [`VOLATILE`] keys, at any depth.
pub fn strip(value: &Value) -> Value {
    match value {
        Value::Object(m) => Value::Object(m.iter().filter(|(k, _)| !VOLATILE.contains(&k.as_str())).map(|(k, v)| (k.clone(), strip(v))).collect()),
        Value::Array(a) => Value::Array(a.iter().map(strip).collect()),
        v => v.clone(),
    }
}

/// Where `fresh` differs from `golden`: paths and both values (at most 30).
fn differences(golden: &Value, fresh: &Value, path: &str, out: &mut Vec<String>) {
    if out.len() >= 30 {
        return;
    }
    match (golden, fresh) {
        (Value::Object(g), Value::Object(f)) => {
            for (k, gv) in g {
                match f.get(k) {
                    Some(fv) => differences(gv, fv, &format!("{path}.{k}"), out),
                    None => out.push(format!("{path}.{k}: missing (golden {gv})")),
                }
            }
        }
        (Value::Array(g), Value::Array(f)) if g.len() == f.len() => {
            for (i, (gv, fv)) in g.iter().zip(f).enumerate() {
                differences(gv, fv, &format!("{path}[{i}]"), out);
            }
        }
        (g, f) if g == f => {}
        (g, f) => out.push(format!("{path}: golden {g}, now {f}")),
    }
}

pub fn blessing() -> bool {
    std::env::var_os("GOLDEN_BLESS").is_some_and(|v| v == "1")
}

/// `tests/golden/NAME.json`'s value; under `GOLDEN_BLESS=1` `fresh`
/// (volatile keys removed) is written there first. For goldens a test
/// compares with tolerances of its own; [`check`] compares exactly.
pub fn pinned(name: &str, fresh: &Value) -> Value {
    let path = crate::repo_root().join("tests/golden").join(format!("{name}.json"));
    if blessing() {
        let text = serde_json::to_string_pretty(&strip(fresh)).expect("JSON") + "\n";
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        eprintln!("golden {name}: written to {}", path.display());
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e} (GOLDEN_BLESS=1 writes it)", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Where `fresh` differs from `golden` by [`check`]'s rule (every key of
/// the golden there, with the same value), as readable lines under `name`.
pub fn diff(golden: &Value, fresh: &Value, name: &str) -> Vec<String> {
    let mut diffs = Vec::new();
    differences(golden, &strip(fresh), name, &mut diffs);
    diffs
}

/// Compares `fresh` (volatile keys removed) with `tests/golden/NAME.json`,
/// or writes it there under `GOLDEN_BLESS=1`.
pub fn check(name: &str, fresh: &Value) {
    let golden = pinned(name, fresh);
    let path = crate::repo_root().join("tests/golden").join(format!("{name}.json"));
    let diffs = diff(&golden, fresh, name);
    assert!(diffs.is_empty(), "{name} differs from {}:\n  {}", path.display(), diffs.join("\n  "));
}


/// Runs `exe` with `args` from the repository root; (exit code, stdout, stderr).
pub fn run(exe: &str, args: &[&str]) -> (i32, String, String) {
    let out = crate::run(exe, args);
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A JSON file's value.
pub fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A file's size and FNV-1a hash as a JSON object.
pub fn file_digest(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::json!({ "bytes": bytes.len(), "fnv1a64": fnv64(&bytes) })
}


