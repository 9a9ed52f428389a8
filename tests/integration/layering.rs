//! The crate's module layering: which top-level module of `src/` imports which, checked against one
//! declared order, lowest first. An import of a higher layer from a lower one fails the test (a
//! new module must be given its place). Print the graph with
//! `cargo test --release --test integration layering:: -- --nocapture`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Lowest first: a module may import only modules before it.
const LAYERS: &[&str] = &[
    "yaml",
    "config",
    "stats",
    "model",
    "linalg",
    "measure",
    "sim",
    "estimate",
    "aid",
    "forecast",
    "analysis",
    "fusion",
    "evaluate",
    "params",
    "lifecycle",
    "wire",
    "bag",
    "report",
    "ros",
];

/// The top-level modules `source` names through `crate::…` paths (`use crate::a::b`,
/// `crate::{a, b::c}`, `crate::a::f()`), comments ignored.
fn imports(source: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in source.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                // top-level names of the group, up to its closing brace (one line is enough here)
                let mut depth = 0usize;
                let mut item = String::new();
                for c in group.chars() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            push_head(&mut out, &item);
                            item.clear();
                            continue;
                        }
                        _ => {}
                    }
                    if depth == 0 {
                        item.push(c);
                    }
                }
                push_head(&mut out, &item);
            } else {
                push_head(&mut out, rest);
            }
        }
    }
    out
}

fn push_head(out: &mut BTreeSet<String>, path: &str) {
    let head: String = path.trim().chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
    if !head.is_empty() && head != "self" && head != "super" {
        out.insert(head);
    }
}

/// Module → the other top-level modules it imports, from every `.rs` file under `src/` (the binaries
/// and `lib.rs` excepted: they sit above every layer).
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let rel = path.strip_prefix(src).unwrap();
            let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
            if path.extension().is_none_or(|x| x != "rs") || top == "bin" || top == "lib" {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let deps = g.entry(top.clone()).or_default();
            deps.extend(imports(&text).into_iter().filter(|m| *m != top));
        }
    }
    g
}

/// Edges from a module to one of a higher layer (or to a module not in `LAYERS`).
fn back_edges(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<(String, String)> {
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut out = Vec::new();
    for (from, deps) in g {
        for to in deps {
            match (rank(from), rank(to)) {
                (Some(a), Some(b)) if b < a => {}
                _ => out.push((from.clone(), to.clone())),
            }
        }
    }
    out
}

#[test]
fn no_module_imports_a_higher_layer() {
    let g = graph(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    for (from, deps) in &g {
        println!("{from:>12} → {}", deps.iter().cloned().collect::<Vec<_>>().join(" "));
    }
    let unknown: Vec<String> = g.keys().filter(|m| !LAYERS.contains(&m.as_str())).cloned().collect();
    assert!(unknown.is_empty(), "modules not in LAYERS (give each its place): {unknown:?}");
    let found = back_edges(&g);
    println!("back-edges: {found:?}");
    assert!(found.is_empty(), "a lower layer imports a higher one: {found:?} (layers, lowest first: {LAYERS:?})");
}

#[test]
fn a_planted_back_import_is_found() {
    // the checker itself: `model` (near the bottom) importing `fusion` must be reported
    let planted = "use crate::{stats::Mean, fusion::Pipeline};\n// use crate::ros::X is a comment\nfn f() { crate::yaml::load(); }\n";
    let deps = imports(planted);
    assert_eq!(deps, ["fusion", "stats", "yaml"].iter().map(|s| s.to_string()).collect());
    let g: BTreeMap<String, BTreeSet<String>> = [("model".to_string(), deps)].into_iter().collect();
    assert_eq!(back_edges(&g), vec![("model".to_string(), "fusion".to_string())]);
}
