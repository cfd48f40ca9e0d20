//! The crate's modules form layers: nothing imports, directly or through
//! others, a module that imports it, and the `no_std` core never reaches
//! into the host-only `design` tree or the test fixtures.
//!
//! Read from the sources: every `crate::…` and `super::…` path outside
//! comments is an edge from the module that writes it to the module it
//! names (the longest module prefix of the path). A circle is reported with
//! the files and lines that close it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module of `src/` by its path (`counts_law`, `design::lqr`, `telemetry::crc_table`).
type Module = String;

struct Source {
    module: Module,
    file: PathBuf,
    text: String,
}

fn sources(dir: &Path, prefix: &[String], out: &mut Vec<Source>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).map(|e| e.expect("a directory entry").path()).collect();
    entries.sort();
    for path in entries {
        let name = path.file_stem().and_then(|s| s.to_str()).expect("a UTF-8 file name").to_string();
        if path.is_dir() {
            let mut next = prefix.to_vec();
            next.push(name);
            sources(&path, &next, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let mut parts = prefix.to_vec();
            if name != "mod" && name != "lib" {
                parts.push(name);
            }
            let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            out.push(Source { module: parts.join("::"), file: path, text });
        }
    }
}

/// The text with `//` and `/* */` comments blanked (line numbers kept);
/// string literals are skipped so a `//` inside one is not a comment.
fn without_comments(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let mut in_string = false;
    while i < bytes.len() {
        let c = bytes[i];
        if in_string {
            out.push(c as char);
            if c == b'\\' && i + 1 < bytes.len() {
                out.push(bytes[i + 1] as char);
                i += 2;
                continue;
            }
            if c == b'"' {
                in_string = false;
            }
            i += 1;
        } else if c == b'"' {
            in_string = true;
            out.push('"');
            i += 1;
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < bytes.len() && !(bytes[i] == b'*' && bytes[i + 1] == b'/') {
                if bytes[i] == b'\n' {
                    out.push('\n');
                }
                i += 1;
            }
            i += 2;
        } else {
            // Non-ASCII only appears in comments and strings here; keep it whole.
            let ch = text[i..].chars().next().expect("a character");
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The module paths a source names: `crate::a::b`, `crate::{a, b::c}`,
/// `super::x`, each with its line.
fn named_paths(source: &Source) -> Vec<(Vec<String>, usize)> {
    let code = without_comments(&source.text);
    let mut found = Vec::new();
    for (n, line) in code.lines().enumerate() {
        for root in ["crate::", "super::"] {
            let mut from = 0;
            while let Some(at) = line[from..].find(root) {
                let start = from + at;
                from = start + root.len();
                if start > 0 && line[..start].chars().next_back().is_some_and(is_ident) {
                    continue;
                }
                let base: Vec<String> = if root == "crate::" {
                    Vec::new()
                } else {
                    let mut parent: Vec<String> = source.module.split("::").filter(|s| !s.is_empty()).map(String::from).collect();
                    // `super` of a `mod.rs` file is the parent of its folder;
                    // of `a/b.rs` it is `a`.
                    parent.pop();
                    parent
                };
                let rest = &line[from..];
                if let Some(group) = rest.strip_prefix('{') {
                    let inner = group.split('}').next().unwrap_or("");
                    for item in inner.split(',') {
                        let mut path = base.clone();
                        path.extend(item.trim().split("::").map(|s| s.trim().split_whitespace().next().unwrap_or("").to_string()).filter(|s| !s.is_empty() && s != "self"));
                        found.push((path, n + 1));
                    }
                } else {
                    let mut path = base.clone();
                    let mut rest = rest;
                    loop {
                        let ident: String = rest.chars().take_while(|c| is_ident(*c)).collect();
                        if ident.is_empty() {
                            break;
                        }
                        path.push(ident.clone());
                        rest = &rest[ident.len()..];
                        match rest.strip_prefix("::") {
                            Some(r) => rest = r,
                            None => break,
                        }
                    }
                    found.push((path, n + 1));
                }
            }
        }
    }
    found
}

struct Graph {
    /// module → (module it names → where, first occurrence).
    edges: BTreeMap<Module, BTreeMap<Module, String>>,
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    sources(&src, &[], &mut all);
    let modules: BTreeSet<Module> = all.iter().map(|s| s.module.clone()).collect();
    // `crate::Name` reaches whatever lib.rs re-exports as Name.
    let root = all.iter().find(|s| s.module.is_empty()).expect("lib.rs");
    let mut reexports: BTreeMap<String, Module> = BTreeMap::new();
    for line in without_comments(&root.text).lines() {
        let Some(rest) = line.trim().strip_prefix("pub use ") else { continue };
        let (module, items) = match rest.split_once("::{") {
            Some((m, items)) => (m.to_string(), items.trim_end_matches(['}', ';']).split(',').map(|i| i.trim().to_string()).collect::<Vec<_>>()),
            None => match rest.trim_end_matches(';').rsplit_once("::") {
                Some((m, item)) => (m.to_string(), vec![item.to_string()]),
                None => continue,
            },
        };
        for item in items.into_iter().filter(|i| !i.is_empty()) {
            reexports.insert(item, module.clone());
        }
    }
    let mut edges: BTreeMap<Module, BTreeMap<Module, String>> = BTreeMap::new();
    for source in &all {
        let entry = edges.entry(source.module.clone()).or_default();
        for (path, line) in named_paths(source) {
            // The longest prefix of the path that is a module.
            let target = (1..=path.len()).rev().map(|k| path[..k].join("::")).find(|m| modules.contains(m));
            let target = target.or_else(|| (path.len() == 1).then(|| reexports.get(&path[0]).cloned()).flatten());
            let Some(target) = target else { continue };
            // A module's own items, and its own children, are not imports.
            if target == source.module || target.starts_with(&format!("{}::", source.module)) || source.module.is_empty() {
                continue;
            }
            let rel = source.file.strip_prefix(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap_or(&source.file).display().to_string();
            entry.entry(target).or_insert_with(|| format!("{rel}:{line}"));
        }
    }
    Graph { edges }
}

/// The strongly connected components with more than one module (Tarjan).
fn circles(graph: &Graph) -> Vec<Vec<Module>> {
    struct State<'g> {
        graph: &'g Graph,
        index: BTreeMap<&'g str, usize>,
        low: BTreeMap<&'g str, usize>,
        stack: Vec<&'g str>,
        on_stack: BTreeSet<&'g str>,
        next: usize,
        found: Vec<Vec<Module>>,
    }
    fn visit<'g>(s: &mut State<'g>, v: &'g str) {
        s.index.insert(v, s.next);
        s.low.insert(v, s.next);
        s.next += 1;
        s.stack.push(v);
        s.on_stack.insert(v);
        let graph = s.graph;
        if let Some(out) = graph.edges.get(v) {
            for w in out.keys() {
                let w = w.as_str();
                if !s.index.contains_key(w) {
                    visit(s, w);
                    let lw = s.low[w];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(lw));
                } else if s.on_stack.contains(w) {
                    let iw = s.index[w];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(iw));
                }
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                component.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.found.push(component);
            }
        }
    }
    let mut state = State { graph, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on_stack: BTreeSet::new(), next: 0, found: Vec::new() };
    for v in graph.edges.keys() {
        if !state.index.contains_key(v.as_str()) {
            visit(&mut state, v.as_str());
        }
    }
    state.found
}

#[test]
fn no_module_imports_what_imports_it() {
    let graph = graph();
    let found = circles(&graph);
    let mut report = String::new();
    for component in &found {
        report.push_str(&format!("circle through {}:\n", component.join(", ")));
        for a in component {
            for (b, at) in &graph.edges[a] {
                if component.contains(b) {
                    report.push_str(&format!("  {a} -> {b} ({at})\n"));
                }
            }
        }
    }
    assert!(found.is_empty(), "{report}");
}

/// The design tree and the test fixtures: behind features, above the core.
fn is_host_only(module: &str) -> bool {
    ["design", "fixtures"].iter().any(|top| module == *top || module.starts_with(&format!("{top}::")))
}

#[test]
fn the_core_never_reaches_into_design_or_the_fixtures() {
    let graph = graph();
    let offending: Vec<String> = graph
        .edges
        .iter()
        .filter(|(m, _)| !is_host_only(m))
        .flat_map(|(m, out)| out.iter().filter(|(t, _)| is_host_only(t)).map(move |(t, at)| format!("{m} -> {t} ({at})")))
        .collect();
    assert!(offending.is_empty(), "the no_std core names the host-only design tree or the test fixtures:\n{}", offending.join("\n"));
}

#[test]
fn the_graph_reader_sees_imports_and_circles() {
    // The reader itself: a known edge is found, and a circle planted in a
    // copy of the graph is reported.
    let mut graph = graph();
    assert!(graph.edges["controller"].contains_key("supervisor"), "controller names supervisor: {:?}", graph.edges["controller"]);
    graph.edges.get_mut("fbits").expect("fbits").insert("controller".into(), "planted".into());
    let found = circles(&graph);
    assert!(found.iter().any(|c| c.contains(&"fbits".to_string()) && c.contains(&"controller".to_string())), "{found:?}");
}
