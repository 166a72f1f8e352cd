//! The shape of the code as a promise: each folder of src/ imports only the layers below
//! it (cli -> results -> study -> engine, protocol, io -> physics, analysis -> numeric),
//! the engine imports nothing of the science, no two files import each other round a
//! cycle, and no file grows past what a reader takes in at once.
//!
//! Imports are read from the text: every `crate::a::b` and `super::b` path, resolved to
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

/// The paths (as segments from the crate root) a file's code names.
fn referenced(module: &[String], text: &str) -> Vec<(Vec<String>, bool)> {
    let code = text.split("#[cfg(test)]").next().unwrap();
    let mut out = Vec::new();
    for line in code.lines() {
        let t = line.trim_start();
        if t.starts_with("//") {
            continue;
        }
        // A module's own `mod` and `pub use` lines declare its children, not dependencies.
        let declares = t.starts_with("pub use") || t.starts_with("mod ") || t.starts_with("pub mod ");
        for (start, base) in [("crate::", Vec::new()), ("super::", parent(module))] {
            for (i, _) in line.match_indices(start) {
                if line[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':') {
                    continue;
                }
                let mut path = base.clone();
                path.extend(
                    line[i + start.len()..]
                        .split("::")
                        .map(|s| {
                            s.chars()
                                .take_while(|c| c.is_alphanumeric() || *c == '_')
                                .collect::<String>()
                        })
                        .take_while(|s| !s.is_empty()),
                );
                out.push((path, declares));
            }
        }
    }
    out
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
