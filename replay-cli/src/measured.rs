//! `replay identify --out rig.toml`: the identification written into the
//! profile's `[measured]` table, the rest of the file left as it was.
//!
//! The table is built from the identification and what the file's table
//! held before (values of other keys, their provenance), written as TOML
//! text, and put in place of the old table's lines (or after the file's
//! end). The result is checked before anything is written: parsed again, it
//! must equal the old document with only `measured` changed, so a file laid
//! out in a way the splice does not expect (the table written inline, or
//! with dotted keys elsewhere) is refused with a message and left as it was,
//! never rewritten wrongly.

use toml::{Table, Value};

use replay::identify::{Fitted, Identification, LATENCY_KEY};

/// Keys of `[measured]` an identification writes; other keys stay.
const WRITTEN: [&str; 5] = ["source", "identified", "values", "standard_errors", "correlations"];
/// Keys of older layouts, dropped (their content moved into `identified`).
const STALE: [&str; 2] = ["command", "files"];

/// An ordered TOML table (the order it is written in).
type Entries = Vec<(String, Value)>;

fn inline(entries: &Entries) -> Value {
    Value::Table(entries.iter().cloned().collect())
}

fn set(entries: &mut Entries, key: &str, v: Value) {
    match entries.iter_mut().find(|(k, _)| k == key) {
        Some(e) => e.1 = v,
        None => entries.push((key.to_string(), v)),
    }
}

/// The new `[measured]` table: `old` (the file's, if any) merged with `r`
/// (`fitted`: the rig the fit ran with, for the followers' values;
/// `files`: the logs; `command`: the arguments that reproduce it).
pub fn measured_table(old: Option<&Table>, r: &Identification, fitted: &model::Rig, files: &[String], command: &[String]) -> Entries {
    let fitted_key = |k: &str| r.params.iter().any(|p| p.key == k);
    let old_table = |name: &str| old.and_then(|t| t.get(name)).and_then(Value::as_table);
    let mut values: Entries = Vec::new();
    let mut errors: Entries = Vec::new();
    // Keep values identified earlier for other keys; replace what was fitted now.
    if let Some(t) = old_table("values") {
        values.extend(t.iter().filter(|(k, _)| !fitted_key(k)).map(|(k, v)| (k.clone(), v.clone())));
    }
    if let Some(t) = old_table("standard_errors") {
        errors.extend(t.iter().filter(|(k, _)| !fitted_key(k) && values.iter().any(|(v, _)| v == *k)).map(|(k, v)| (k.clone(), v.clone())));
    }
    // The logs' latency is not the rig's: it is reported for the mappings.
    let rig_params: Vec<&Fitted> = r.params.iter().filter(|p| p.key != LATENCY_KEY).collect();
    for p in &rig_params {
        set(&mut values, p.key, Value::Float(p.value));
        set(&mut errors, p.key, Value::Float(p.uncertainty()));
        // What moves with it (the back-EMF constant with the torque
        // constant), at the value the fit ran with.
        for f in model::params::followers_of(&[p.key]) {
            if fitted_key(f) {
                continue;
            }
            if let Some((v, _)) = fitted.nominal_and_tol(f) {
                set(&mut values, f, Value::Float(v));
                set(&mut errors, f, Value::Float(p.uncertainty() * v / p.value));
            }
        }
    }
    // What this identification wrote: the fitted keys and their followers.
    let keys: Vec<&str> = rig_params.iter().map(|p| p.key).collect();
    let followers = model::params::followers_of(&keys);
    let fitted_now: Vec<String> = values.iter().map(|(k, _)| k.clone()).filter(|k| keys.contains(&k.as_str()) || followers.contains(&k.as_str())).collect();
    let now = |k: &str| fitted_now.iter().any(|f| f == k);
    // The uncertainty's correlations, each pair once (the campaign draws
    // the identified values jointly: model::spread); an earlier
    // identification's pairs stay for the keys it still holds.
    let mut correlations: Entries = Vec::new();
    if let Some(t) = old_table("correlations") {
        for (a, row) in t.iter().filter(|(a, _)| !now(a)) {
            if let Some(row) = row.as_table() {
                let kept: Table = row.iter().filter(|(b, _)| !now(b)).map(|(b, v)| (b.clone(), v.clone())).collect();
                if !kept.is_empty() {
                    correlations.push((a.clone(), Value::Table(kept)));
                }
            }
        }
    }
    for (a, pa) in r.params.iter().enumerate().filter(|(_, p)| p.key != LATENCY_KEY) {
        let row: Table = r.params.iter().enumerate().skip(a + 1).filter(|(_, p)| p.key != LATENCY_KEY).map(|(b, pb)| (pb.key.to_string(), Value::Float(r.uncertainty_correlation[a][b]))).collect();
        if !row.is_empty() {
            correlations.push((pa.key.to_string(), Value::Table(row)));
        }
    }
    // Provenance: earlier identifications keep the keys not fitted now.
    let strings = |v: &[String]| Value::Array(v.iter().cloned().map(Value::String).collect());
    let mut provenance: Vec<Value> = Vec::new();
    for entry in old.and_then(|t| t.get("identified")).and_then(Value::as_array).into_iter().flatten().filter_map(Value::as_table) {
        let keys: Vec<String> = entry.get("keys").and_then(Value::as_array).map_or(Vec::new(), |a| a.iter().filter_map(Value::as_str).filter(|k| !now(k)).map(str::to_string).collect());
        if !keys.is_empty() {
            let mut e = entry.clone();
            e.insert("keys".into(), strings(&keys));
            provenance.push(Value::Table(e));
        }
    }
    let entry: Entries = vec![("keys".into(), strings(&fitted_now)), ("files".into(), strings(files)), ("command".into(), Value::String(format!("replay {}", command.join(" "))))];
    provenance.push(inline(&entry));
    let mut table: Entries = old.into_iter().flatten().filter(|(k, _)| !WRITTEN.contains(&k.as_str()) && !STALE.contains(&k.as_str())).map(|(k, v)| (k.clone(), v.clone())).collect();
    let source = format!("replay identify, output error through the twin's plant; uncertainty: the larger of the Jacobian's and the jackknife's ({})", r.cross_validation);
    table.insert(0, ("source".into(), Value::String(source)));
    table.extend([
        ("values".into(), inline(&values)),
        ("standard_errors".into(), inline(&errors)),
        ("correlations".into(), inline(&correlations)),
        ("identified".into(), Value::Array(provenance)),
    ]);
    table
}

/// A key as TOML writes it: bare when it can be, else quoted.
fn key(k: &str) -> String {
    if !k.is_empty() && k.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') { k.to_string() } else { Value::String(k.to_string()).to_string() }
}

/// A value on one line (tables inline), `toml`'s rendering of each leaf.
fn one_line(v: &Value) -> String {
    match v {
        Value::Table(t) => {
            let items: Vec<String> = t.iter().map(|(k, v)| format!("{} = {}", key(k), one_line(v))).collect();
            if items.is_empty() { "{}".to_string() } else { format!("{{ {} }}", items.join(", ")) }
        }
        Value::Array(a) => format!("[{}]", a.iter().map(one_line).collect::<Vec<_>>().join(", ")),
        leaf => leaf.to_string(),
    }
}

/// The table as TOML lines: `[measured]`, the kept comments, one line per
/// key (inline tables in key order).
fn render(table: &Entries, comments: &[&str]) -> String {
    let mut out = String::from("[measured]\n");
    for c in comments {
        out.push_str(c);
        out.push('\n');
    }
    for (k, v) in table {
        out.push_str(&format!("{} = {}\n", key(k), one_line(v)));
    }
    out
}

/// The line range `[start, end)` of the `[measured]` table in `lines`: its
/// header to the next table header that is not one of its own sub-tables.
fn section(lines: &[&str]) -> Option<(usize, usize)> {
    let header = |l: &str| {
        let t = l.trim_start();
        t.starts_with('[').then(|| t.split('#').next().unwrap_or("").trim().to_string())
    };
    let start = lines.iter().position(|l| header(l).as_deref() == Some("[measured]"))?;
    let end = lines.iter().enumerate().skip(start + 1).find(|(_, l)| header(l).is_some_and(|h| !h.starts_with("[measured.") && !h.starts_with("[[measured."))).map_or(lines.len(), |(i, _)| i);
    Some((start, end))
}

/// `text` (a profile) with its `[measured]` table
/// replaced by `table`, or a reason it cannot be done safely.
pub fn splice(text: &str, table: &Entries) -> Result<String, String> {
    let old: Table = toml::from_str(text).map_err(|e| format!("does not parse as TOML: {e}"))?;
    let lines: Vec<&str> = text.lines().collect();
    let range = section(&lines);
    // Comment lines inside the old table are kept, under its header.
    let comments: Vec<&str> = range.map_or(Vec::new(), |(s, e)| lines[s + 1..e].iter().copied().filter(|l| l.trim_start().starts_with('#')).collect());
    let body = render(table, &comments);
    let mut out = String::new();
    match range {
        Some((s, e)) => {
            for l in &lines[..s] {
                out.push_str(l);
                out.push('\n');
            }
            out.push_str(&body);
            if e < lines.len() {
                out.push('\n');
                for l in &lines[e..] {
                    out.push_str(l);
                    out.push('\n');
                }
            }
        }
        None => {
            out.push_str(text);
            if !text.ends_with('\n') {
                out.push('\n');
            }
            out.push('\n');
            out.push_str(&body);
        }
    }
    // The check: only `measured` changed, and it is what was asked for.
    let new: Table = toml::from_str(&out).map_err(|e| format!("the edited file would not parse ({e}): the [measured] table is laid out in a way this edit does not handle"))?;
    let mut expected = old.clone();
    expected.insert("measured".into(), Value::Table(table.iter().cloned().collect()));
    if new != expected {
        return Err("the edit would change more than the [measured] table (is it written inline, or with dotted keys?): write it by hand".to_string());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Entries {
        let values: Table = [("motor.resistance_ohm".to_string(), Value::Float(5.5)), ("cart_coulomb_n".to_string(), Value::Float(0.07))].into_iter().collect();
        vec![("source".into(), Value::String("a test".into())), ("values".into(), Value::Table(values.clone())), ("standard_errors".into(), Value::Table(values))]
    }

    #[test]
    fn the_seeds_measured_table_is_replaced_and_nothing_else_changes() {
        let text = model::rig::SEED_PROFILE;
        let out = splice(text, &table()).unwrap();
        let before: Table = toml::from_str(text).unwrap();
        let mut after: Table = toml::from_str(&out).unwrap();
        assert_eq!(after.remove("measured").unwrap(), Value::Table(table().into_iter().collect()));
        let mut rest = before.clone();
        rest.remove("measured");
        assert_eq!(after, rest);
        // Every line outside the table, comments included, is as it was.
        let kept = |t: &str| t.lines().take_while(|l| l.trim() != "[measured]").map(str::to_string).collect::<Vec<_>>();
        assert_eq!(kept(&out), kept(text));
        assert!(out.contains("\"motor.resistance_ohm\" = 5.5"), "{out}");
    }

    #[test]
    fn a_profile_without_the_table_gets_it_at_its_end() {
        let text = "urdf = \"cartpole.urdf\"\n# a comment\n[track]\nlength_m = 1.0\n";
        let out = splice(text, &table()).unwrap();
        assert!(out.starts_with(text), "{out}");
        assert!(out.trim_end().ends_with("\"motor.resistance_ohm\" = 5.5 }"), "{out}");
    }

    #[test]
    fn the_tables_comments_stay_and_a_following_table_is_untouched() {
        let text = "[measured]\n# why these\nsource = \"old\"\nkept = 1\n\n[other]\nx = 2\n";
        let mut t = table();
        t.insert(1, ("kept".into(), Value::Integer(1)));
        let out = splice(text, &t).unwrap();
        assert!(out.starts_with("[measured]\n# why these\nsource = \"a test\"\nkept = 1\n"), "{out}");
        assert!(out.ends_with("\n[other]\nx = 2\n"), "{out}");
    }

    #[test]
    fn layouts_the_splice_cannot_handle_are_refused_not_rewritten() {
        for text in ["measured = { source = \"inline\" }\n", "measured.source = \"dotted\"\n"] {
            let e = splice(text, &table()).unwrap_err();
            assert!(e.contains("write it by hand") || e.contains("would not parse"), "{text}: {e}");
        }
    }
}
