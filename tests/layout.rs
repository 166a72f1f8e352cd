//! The shape of the code as a promise: each folder of src/ imports only the layers below
//! it (cli -> results -> study -> engine, protocol, io -> physics, analysis -> numeric),
//! the engine imports nothing of the science, no two files import each other round a
//! cycle, and no file grows past what a reader takes in at once.
//!
//! Imports are read from the text: every `crate::a::b` and `super::b` path (groups
//! `crate::{a::b, c::{d, e}}` over any lines, `super::super::` climbing), resolved to
//! the longest prefix that names a file of src/. A module's own tests are not scanned.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The folders of src/ from the bottom up: a folder may import its own and lower ranks.
const RANKS: [(&str, u32); 11] = [
    ("error", 0),
    ("numeric", 0),
    ("physics", 1),
    ("analysis", 1),
    ("protocol", 2),
    ("io", 2),
    ("report", 2),
    ("engine", 2),
    ("study", 3),
    ("results", 4),
    ("cli", 5),
];

/// Lines past which a file is too long to read as one piece.
const MAX_LINES: usize = 500;

fn rank(folder: &str) -> u32 {
    RANKS
        .iter()
        .find(|(f, _)| *f == folder)
        .unwrap_or_else(|| panic!("src/{folder} has no rank in tests/layout.rs"))
        .1
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file: src/a/b.rs -> [a, b], src/a/mod.rs -> [a].
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut m: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
    if m.last().is_some_and(|s| s == "mod") {
        m.pop();
    }
    m
}

/// The paths (as segments from the crate root) a file's code names, with whether they
/// are declarations (`mod`, `pub use`) rather than dependencies.
fn referenced(module: &[String], text: &str) -> Vec<(Vec<String>, bool)> {
    let code = text.split("#[cfg(test)]").next().unwrap();
    let mut out = Vec::new();
    for start in ["crate::", "super::"] {
        for (i, _) in code.match_indices(start) {
            if code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let line = code[..i].rsplit('\n').next().unwrap().trim_start();
            if line.starts_with("//") || line.starts_with("//!") {
                continue;
            }
            // A module's own `mod` and `pub use` lines declare its children, not dependencies.
            let declares = line.starts_with("pub use") || line.starts_with("mod ") || line.starts_with("pub mod ");
            for tail in paths_at(&code[i + start.len()..]) {
                let mut path = if start == "crate::" { Vec::new() } else { parent(module) };
                // super::super:: climbs once more per `super`.
                let climbs = tail.iter().take_while(|s| *s == "super").count();
                path.truncate(path.len().saturating_sub(climbs));
                path.extend(tail.into_iter().skip(climbs));
                out.push((path, declares));
            }
        }
    }
    out
}

/// The paths named at the start of `rest` (what follows `crate::` or `super::`): `a::b`,
/// or a group `{a::b, c::{d, e}}`, possibly over several lines.
fn paths_at(rest: &str) -> Vec<Vec<String>> {
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut head = Vec::new();
    let mut s = rest;
    loop {
        let t = s.trim_start();
        if let Some(inner) = t.strip_prefix('{') {
            let mut out = Vec::new();
            for item in group_items(inner) {
                for tail in paths_at(item) {
                    out.push(head.iter().cloned().chain(tail).collect());
                }
            }
            return out;
        }
        let id = ident(t);
        if id.is_empty() {
            break;
        }
        let after = &t[id.len()..];
        head.push(id);
        match after.strip_prefix("::") {
            Some(r) => s = r,
            None => break,
        }
    }
    if head.is_empty() { Vec::new() } else { vec![head] }
}

/// The items of a `{...}` group (after its `{`), split at its own commas.
fn group_items(inner: &str) -> Vec<&str> {
    let (mut depth, mut from, mut items) = (0, 0, Vec::new());
    for (k, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                items.push(&inner[from..k]);
                break;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&inner[from..k]);
                from = k + 1;
            }
            _ => {}
        }
    }
    items
}

/// The module `super` names: the parent of a file's module (for a mod.rs, whose module
/// is its folder, the folder's parent).
fn parent(module: &[String]) -> Vec<String> {
    module[..module.len().saturating_sub(1)].to_vec()
}

/// The file a path refers to: its longest prefix that is a module of src/.
fn resolve<'a>(path: &[String], modules: &'a BTreeMap<Vec<String>, PathBuf>) -> Option<&'a Vec<String>> {
    (1..=path.len())
        .rev()
        .find_map(|k| modules.get_key_value(&path[..k]).map(|(m, _)| m))
}

#[test]
fn layers_point_one_way_with_no_cycles() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    let modules: BTreeMap<Vec<String>, PathBuf> = all
        .iter()
        .map(|f| (module_of(&src, f), f.clone()))
        .filter(|(m, _)| !m.is_empty())
        .collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let mut wrong = Vec::new();
    let mut long = Vec::new();
    for (module, file) in &modules {
        if module == &["main".to_string()] || module == &["lib".to_string()] {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        if text.lines().count() > MAX_LINES {
            long.push(format!("{} ({} lines)", file.display(), text.lines().count()));
        }
        for (path, declares) in referenced(module, &text) {
            let Some(target) = resolve(&path, &modules) else {
                continue;
            };
            if target == module || (declares && target.starts_with(module)) {
                continue;
            }
            let (from, to) = (&module[0], &target[0]);
            if from != to && rank(to) >= rank(from) {
                wrong.push(format!("{} imports {}", module.join("::"), path.join("::")));
            }
            if from == "engine" && !["engine", "error"].contains(&to.as_str()) {
                wrong.push(format!(
                    "the engine knows the science: {} imports {}",
                    module.join("::"),
                    path.join("::")
                ));
            }
            edges.entry(module.clone()).or_default().insert(target.clone());
        }
    }
    assert!(wrong.is_empty(), "imports against the layers:\n{}", wrong.join("\n"));
    if let Some(cycle) = find_cycle(&edges) {
        let names: Vec<String> = cycle.iter().map(|m| m.join("::")).collect();
        panic!("an import cycle: {}", names.join(" -> "));
    }
    assert!(long.is_empty(), "files over {MAX_LINES} lines:\n{}", long.join("\n"));
}

/// A cycle of the graph, if any (depth-first search).
fn find_cycle(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Option<Vec<Vec<String>>> {
    fn visit(
        m: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        done: &mut BTreeSet<Vec<String>>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        if let Some(at) = stack.iter().position(|s| s == m) {
            let mut cycle = stack[at..].to_vec();
            cycle.push(m.clone());
            return Some(cycle);
        }
        if !done.insert(m.clone()) {
            return None;
        }
        stack.push(m.clone());
        for next in edges.get(m).into_iter().flatten() {
            if let Some(c) = visit(next, edges, done, stack) {
                return Some(c);
            }
        }
        stack.pop();
        None
    }
    let mut done = BTreeSet::new();
    edges.keys().find_map(|m| visit(m, edges, &mut done, &mut Vec::new()))
}

#[test]
fn grouped_and_nested_imports_are_read() {
    let v = |p: &[&str]| p.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    assert_eq!(
        paths_at("{physics::State,\n    study::{spec, graph::Graph}, error::io_err};"),
        vec![
            v(&["physics", "State"]),
            v(&["study", "spec"]),
            v(&["study", "graph", "Graph"]),
            v(&["error", "io_err"])
        ]
    );
    assert_eq!(paths_at("engine::Key;"), vec![v(&["engine", "Key"])]);
    let module = v(&["engine", "store", "files"]);
    let found: Vec<Vec<String>> = referenced(&module, "use super::super::key::Key;\n")
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    assert_eq!(found, vec![v(&["engine", "key", "Key"])]);
}
