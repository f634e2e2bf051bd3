//! The layout as architecture: no two modules of `src/` import each other, directly or through
//! others (docs/architecture.md, "Layers"). A module is a file; an import is a `crate::a::b` path
//! (the deepest module it names) or a `super::x` path, outside comments and `#[cfg(test)]` code.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Every `.rs` file below `dir`, as (module path, text).
fn modules(dir: &Path, prefix: &str, out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            modules(&path, &format!("{prefix}{name}::"), out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let module = match name.as_str() {
                "mod" => prefix.trim_end_matches("::").to_string(),
                "lib" | "main" if prefix.is_empty() => continue,
                _ => format!("{prefix}{name}"),
            };
            out.insert(module, std::fs::read_to_string(&path).unwrap());
        }
    }
}

/// The modules a file's code imports (the deepest module of each `crate::` path, its parent's
/// sibling for `super::`).
fn imports(me: &str, text: &str, all: &BTreeSet<String>) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap();
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap();
        for (marker, base) in [
            ("crate::", String::new()),
            ("super::", {
                let parent = me.rsplit_once("::").map_or("", |(p, _)| p);
                if parent.is_empty() {
                    String::new()
                } else {
                    format!("{parent}::")
                }
            }),
        ] {
            for (at, _) in line.match_indices(marker) {
                let rest = &line[at + marker.len()..];
                let segments: Vec<&str> = rest
                    .split("::")
                    .map(|s| {
                        s.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                            .next()
                            .unwrap()
                    })
                    .take_while(|s| !s.is_empty())
                    .collect();
                // The deepest prefix of the path that is a module.
                let mut found = None;
                for n in 1..=segments.len() {
                    let candidate = format!("{base}{}", segments[..n].join("::"));
                    if all.contains(&candidate) {
                        found = Some(candidate);
                    }
                }
                if let Some(m) = found.filter(|m| m != me && !me.starts_with(&format!("{m}::"))) {
                    out.insert(m);
                }
            }
        }
    }
    out
}

#[test]
fn no_module_imports_itself_through_others() {
    let mut files = BTreeMap::new();
    modules(Path::new("src"), "", &mut files);
    let all: BTreeSet<String> = files.keys().cloned().collect();
    let graph: BTreeMap<String, BTreeSet<String>> = files
        .iter()
        .map(|(m, text)| (m.clone(), imports(m, text, &all)))
        .collect();
    assert!(graph.len() > 40, "{} modules found", graph.len());
    if let Some(cycle) = find_cycle(&graph) {
        panic!("an import circle: {}", cycle.join(" -> "));
    }
}

/// A cycle of the graph as a path (first module repeated at the end), by depth-first search.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for d in graph.get(m).into_iter().flatten() {
            match state.get(d.as_str()).copied().unwrap_or(0) {
                0 => {
                    if let Some(c) = visit(d, graph, state, stack) {
                        return Some(c);
                    }
                }
                1 => {
                    let from = stack.iter().position(|s| s == d).unwrap();
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(d.clone());
                    return Some(cycle);
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if state.get(m.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// The check itself can fail: imports are read from code only, and a circle through three
/// modules is found.
#[test]
fn an_import_circle_is_found() {
    let edge = |a: &str, b: &[&str]| (a.to_string(), b.iter().map(|s| s.to_string()).collect());
    let graph: BTreeMap<String, BTreeSet<String>> = [
        edge("a", &["b"]),
        edge("b", &["c"]),
        edge("c", &["a"]),
        edge("d", &["a"]),
    ]
    .into();
    assert_eq!(find_cycle(&graph).unwrap().len(), 4);
    let acyclic: BTreeMap<String, BTreeSet<String>> =
        [edge("a", &["b"]), edge("b", &["c"]), edge("d", &["a", "c"])].into();
    assert_eq!(find_cycle(&acyclic), None);
    let all: BTreeSet<String> = ["a", "b", "b::c"].iter().map(|s| s.to_string()).collect();
    assert_eq!(
        imports("a", "use crate::b::c::X;\n// crate::b in a comment\n", &all),
        BTreeSet::from(["b::c".to_string()])
    );
    assert_eq!(
        imports("b::c", "use super::a;\n#[cfg(test)]\nuse crate::b;", &all),
        BTreeSet::new(),
        "super:: of b::c is b::, and b::a is no module; test code is left out"
    );
}
