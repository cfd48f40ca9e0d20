//! Places in TOML text, from the toml crate's own spans (its `DeTable`
//! keeps the byte range of every key and value): where a dotted key is
//! written, and which dotted key a byte offset lies in. Every file this
//! project reads in TOML (rig.toml, scenarios, gains files) points its
//! errors at a line and column this way.

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The byte range of the key `path` (segments; an array index as its
/// number) in `text`: the key itself, so an error points at the line that
/// names it. `None` when the text does not parse or has no such key.
pub fn key_span(text: &str, path: &[&str]) -> Option<Range<usize>> {
    let doc = DeTable::parse(text).ok()?;
    let (first, rest) = path.split_first()?;
    let (key, value) = doc.get_ref().iter().find(|(k, _)| k.get_ref().as_ref() == *first)?;
    let mut span = key.span();
    let mut value = value;
    for seg in rest {
        match value.get_ref() {
            DeValue::Table(t) => {
                let (k, v) = t.iter().find(|(k, _)| k.get_ref().as_ref() == *seg)?;
                span = k.span();
                value = v;
            }
            DeValue::Array(a) => {
                let v = a.get(seg.parse::<usize>().ok()?)?;
                span = v.span();
                value = v;
            }
            _ => return None,
        }
    }
    Some(span)
}

/// The dotted key whose key or value holds byte `offset` (the innermost;
/// array elements by index), or "" at the top level. A `[table]`'s span is
/// its header only, so every entry is searched, not just those whose span
/// holds the offset.
pub fn key_at(text: &str, offset: usize) -> String {
    let Ok(doc) = DeTable::parse(text) else { return String::new() };
    let mut best: Vec<String> = Vec::new();
    let mut path: Vec<String> = Vec::new();
    search_table(doc.get_ref(), offset, &mut path, &mut best);
    best.join(".")
}

fn search_table(t: &DeTable, offset: usize, path: &mut Vec<String>, best: &mut Vec<String>) {
    for (k, v) in t.iter() {
        path.push(k.get_ref().to_string());
        if contains(&k.span(), offset) || contains(&v.span(), offset) {
            if path.len() > best.len() {
                *best = path.clone();
            }
        }
        search_value(v, offset, path, best);
        path.pop();
    }
}

fn search_value(v: &Spanned<DeValue>, offset: usize, path: &mut Vec<String>, best: &mut Vec<String>) {
    match v.get_ref() {
        DeValue::Table(t) => search_table(t, offset, path, best),
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                path.push(i.to_string());
                if contains(&e.span(), offset) && path.len() > best.len() {
                    *best = path.clone();
                }
                search_value(e, offset, path, best);
                path.pop();
            }
        }
        _ => {}
    }
}

fn contains(span: &Range<usize>, offset: usize) -> bool {
    span.start <= offset && offset < span.end.max(span.start + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "a = 1\n[motor]\nresistance_ohm = { value = 6.0, tol = 0.5 }\n[[disturbance]]\nkind = \"x\"\n[[disturbance]]\nkind = \"y\"\n";

    #[test]
    fn keys_are_found_where_they_are_written() {
        let at = |path: &[&str]| key_span(TEXT, path).map(|s| &TEXT[s]);
        assert_eq!(at(&["a"]), Some("a"));
        assert_eq!(at(&["motor", "resistance_ohm"]), Some("resistance_ohm"));
        assert_eq!(at(&["motor", "resistance_ohm", "tol"]), Some("tol"));
        assert_eq!(at(&["motor", "inductance_h"]), None);
        assert_eq!(key_span(TEXT, &["disturbance", "1", "kind"]).map(|s| TEXT[..s.start].matches('\n').count() + 1), Some(7));
    }

    #[test]
    fn an_offset_names_the_key_it_lies_in() {
        let off = TEXT.find("0.5").unwrap();
        assert_eq!(key_at(TEXT, off), "motor.resistance_ohm.tol");
        assert_eq!(key_at(TEXT, TEXT.find("\"y\"").unwrap()), "disturbance.1.kind");
        assert_eq!(key_at(TEXT, 0), "a");
    }
}
