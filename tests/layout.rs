//! The source layout keeps its promises: no module of a crate imports, through any chain, a
//! module that imports it back, and `ARCHITECTURE.md` names every source file there is, and
//! only files that are.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The crates whose module graphs are checked (their `src` folders).
const CRATES: [&str; 5] = [
    "crates/spec-lang",
    "crates/morl-env",
    "crates/agent",
    "crates/experiments",
    "python",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file relative to its crate's `src` (`grid/nav.rs` → `grid::nav`,
/// `grid/mod.rs` → `grid`); `None` for the crate root.
fn module_of(rel: &Path) -> Option<String> {
    let mut parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    if parts.len() == 1 && (parts[0] == "lib" || parts[0] == "main") {
        return None;
    }
    Some(parts.join("::"))
}

/// The non-test code of a source file: everything before its `#[cfg(test)]` module, with line
/// comments (doc links included) removed.
fn code(src: &str) -> String {
    let body = src.split("#[cfg(test)]").next().unwrap_or("");
    body.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The `crate::a::b::…` paths a piece of code names.
fn crate_paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let mut path = Vec::new();
        let mut s = rest;
        loop {
            let end = s
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(s.len());
            if end == 0 {
                break;
            }
            path.push(s[..end].to_string());
            if s[end..].starts_with("::") {
                s = &s[end + 2..];
            } else {
                break;
            }
        }
        if !path.is_empty() {
            out.push(path);
        }
    }
    out
}

/// The module graph of one crate: each module and the modules of the crate it names.
fn graph(krate: &str) -> BTreeMap<String, BTreeSet<String>> {
    let src = root().join(krate).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut sources = BTreeMap::new();
    for f in &files {
        if let Some(m) = module_of(f.strip_prefix(&src).unwrap()) {
            sources.insert(m, fs::read_to_string(f).unwrap());
        }
    }
    let mut g = BTreeMap::new();
    for (m, s) in &sources {
        let mut deps = BTreeSet::new();
        for path in crate_paths(&code(s)) {
            // The longest prefix of the path that is a module of the crate.
            let target = (1..=path.len())
                .rev()
                .map(|k| path[..k].join("::"))
                .find(|p| sources.contains_key(p));
            if let Some(t) = target {
                let inside = m == &t || m.starts_with(&format!("{t}::"));
                if !inside {
                    deps.insert(t);
                }
            }
        }
        g.insert(m.clone(), deps);
    }
    g
}

/// A circle of `g` if there is one (depth-first search for a back edge).
fn circle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        v: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        stack.push(v.to_string());
        for w in g.get(v).into_iter().flatten() {
            match state.get(w.as_str()).copied().unwrap_or(0) {
                0 => {
                    if let Some(c) = visit(w, g, state, stack) {
                        return Some(c);
                    }
                }
                1 => {
                    let at = stack.iter().position(|x| x == w).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in g.keys() {
        if state.get(v.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(v, g, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_module_imports_itself_through_others() {
    for krate in CRATES {
        let g = graph(krate);
        assert!(!g.is_empty(), "{krate} has modules");
        if let Some(c) = circle(&g) {
            panic!("{krate}: an import circle: {}", c.join(" -> "));
        }
    }
}

#[test]
fn the_circle_check_finds_a_circle() {
    let mut g = BTreeMap::new();
    let code_a = code("use crate::b::X;\n// crate::c in a comment\n");
    let code_b = code("fn f() { crate::a::y(); }\n#[cfg(test)]\nmod tests { use crate::c; }");
    let paths = |c: &str| {
        crate_paths(c)
            .into_iter()
            .map(|p| p[0].clone())
            .collect::<BTreeSet<_>>()
    };
    g.insert("a".to_string(), paths(&code_a));
    g.insert("b".to_string(), paths(&code_b));
    g.insert("c".to_string(), BTreeSet::new());
    assert_eq!(g["a"], BTreeSet::from(["b".to_string()]));
    assert_eq!(g["b"], BTreeSet::from(["a".to_string()]));
    assert_eq!(circle(&g).unwrap(), ["a", "b", "a"]);
    g.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    assert_eq!(circle(&g), None);
}

/// The backquoted source paths (`…rs`) that `ARCHITECTURE.md` names under each crate's heading
/// (`### \`crates/agent\``), relative to that crate's `src`.
fn named_in_architecture() -> BTreeMap<String, BTreeSet<String>> {
    let text = fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut named: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("### ") {
            current = CRATES
                .iter()
                .find(|c| h.contains(&format!("`{c}`")))
                .map(|c| c.to_string());
            continue;
        }
        if line.starts_with("## ") {
            current = None;
        }
        let Some(krate) = &current else { continue };
        for (i, piece) in line.split('`').enumerate() {
            if i % 2 == 1 && piece.ends_with(".rs") && !piece.contains(' ') {
                named
                    .entry(krate.clone())
                    .or_default()
                    .insert(piece.to_string());
            }
        }
    }
    named
}

#[test]
fn architecture_names_every_source_file_and_no_other() {
    let named = named_in_architecture();
    for krate in CRATES {
        let src = root().join(krate).join("src");
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        let have: BTreeSet<String> = files
            .iter()
            .map(|f| {
                f.strip_prefix(&src)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/")
            })
            .filter(|f| {
                let name = f.rsplit('/').next().unwrap();
                name != "mod.rs" && f != "lib.rs" && f != "main.rs"
            })
            .collect();
        // The crate roots (`lib.rs`, `main.rs`) and folders' `mod.rs` may be named or not.
        let said: BTreeSet<String> = named
            .get(krate)
            .cloned()
            .unwrap_or_default()
            .into_iter()
            .filter(|f| f != "lib.rs" && f != "main.rs" && f.rsplit('/').next() != Some("mod.rs"))
            .collect();
        let missing: Vec<_> = have.difference(&said).collect();
        let stale: Vec<_> = said.difference(&have).collect();
        assert!(
            missing.is_empty() && stale.is_empty(),
            "ARCHITECTURE.md, section `{krate}`: files it does not describe {missing:?}; files it \
             names that do not exist {stale:?} (paths are relative to {krate}/src)"
        );
    }
}
