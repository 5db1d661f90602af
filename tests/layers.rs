//! The crate's layer map, enforced: every `crate::…` path in `src/` must point to the file's own layer
//! or a lower one, a stage must not reach into another stage, and no two modules may import each other
//! in a circle. `docs/ARCHITECTURE.md` draws the same map; this test is what keeps it true.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Bottom to top. A module may import from its own layer or any layer listed before it.
const LAYERS: [&str; 7] = [
    "base", "model", "stage", "episode", "output", "run", "tools",
];

/// The roots above every layer: the library's `lib.rs`, the binary's `main.rs` and its arguments.
const ROOTS: [&str; 3] = ["lib", "main", "cli"];

fn rank(layer: &str) -> Option<usize> {
    LAYERS.iter().position(|l| *l == layer)
}

/// The module a source file belongs to, as path segments under `src/` (`stage/sensor/cloud.rs` →
/// `["stage", "sensor", "cloud"]`; a `mod.rs` names its folder).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("file under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// Every `crate::a::b` path outside comments, as its first two segments.
fn crate_paths(text: &str) -> Vec<(usize, Vec<String>)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            let before = rest[..at].chars().last();
            rest = &rest[at + "crate::".len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // `partgrasp_crate::` or similar: not ours
            }
            let segs: Vec<String> = rest
                .split("::")
                .take(2)
                .map(|s| {
                    s.chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect::<String>()
                })
                .take_while(|s| !s.is_empty())
                .collect();
            out.push((n + 1, segs));
        }
    }
    out
}

/// The unit a path points to: `Error`/`Result` re-exported at the root belong to `base`.
fn target_of(segs: &[String]) -> Vec<String> {
    match segs.first().map(String::as_str) {
        Some("Error" | "Result") | None => vec!["base".into()],
        _ => segs.to_vec(),
    }
}

#[derive(Debug, PartialEq)]
struct Violation {
    file: PathBuf,
    line: usize,
    why: String,
}

/// The layer rule for one file's paths.
fn check_file(file: &Path, module: &[String], text: &str) -> Vec<Violation> {
    let Some(layer) = module.first() else {
        return Vec::new();
    };
    let Some(own) = rank(layer) else {
        return Vec::new(); // lib.rs / main.rs: the roots, above every layer
    };
    let mut out = Vec::new();
    for (line, segs) in crate_paths(text) {
        let target = target_of(&segs);
        let Some(their) = rank(&target[0]) else {
            out.push(Violation {
                file: file.into(),
                line,
                why: format!("`crate::{}` is in no layer", target.join("::")),
            });
            continue;
        };
        if their > own {
            out.push(Violation {
                file: file.into(),
                line,
                why: format!(
                    "layer `{layer}` imports `crate::{}` from the higher layer `{}`",
                    target.join("::"),
                    target[0]
                ),
            });
        }
        let stage_of = |m: &[String]| {
            (m.first().map(String::as_str) == Some("stage"))
                .then(|| m.get(1).cloned())
                .flatten()
        };
        if let (Some(mine), Some(theirs)) = (stage_of(module), stage_of(&target)) {
            if mine != theirs {
                out.push(Violation {
                    file: file.into(),
                    line,
                    why: format!(
                        "stage `{mine}` imports stage `{theirs}`; pass a model value instead"
                    ),
                });
            }
        }
    }
    out
}

/// Modules (the first two segments) that import each other, directly or through others.
fn circles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    // Tarjan's strongly connected components; a component of two or more is a circle.
    struct State<'a> {
        edges: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on_stack.insert(v);
        if let Some(next) = s.edges.get(v) {
            for w in next {
                if !s.index.contains_key(w.as_str()) {
                    visit(s, w);
                    let lw = s.low[w.as_str()];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(lw));
                } else if s.on_stack.contains(w.as_str()) {
                    let iw = s.index[w.as_str()];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(iw));
                }
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("readable src") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn unit(module: &[String]) -> String {
    module
        .iter()
        .take(2)
        .cloned()
        .collect::<Vec<_>>()
        .join("::")
}

#[test]
fn no_module_imports_upward_or_across_stages_or_in_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let module = module_of(&src, file);
        let top = module.first().map_or("", String::as_str);
        assert!(
            rank(top).is_some() || ROOTS.contains(&top),
            "{}: `{top}` is neither a layer ({LAYERS:?}) nor a root ({ROOTS:?})",
            file.display()
        );
        let text = std::fs::read_to_string(file).expect("readable source");
        violations.extend(check_file(file, &module, &text));
        if rank(module.first().map_or("", String::as_str)).is_none() {
            continue;
        }
        let from = unit(&module);
        for (_, segs) in crate_paths(&text) {
            let to = unit(&target_of(&segs));
            // A folder's mod.rs reaching into its own children is how Rust modules are built.
            if to != from && !to.starts_with(&format!("{from}::")) {
                edges.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    let report: Vec<String> = violations
        .iter()
        .map(|v| format!("{}:{}: {}", v.file.display(), v.line, v.why))
        .collect();
    assert!(
        report.is_empty(),
        "layer violations:\n{}",
        report.join("\n")
    );
    let found = circles(&edges);
    assert!(found.is_empty(), "import circles: {found:?}");
}

#[test]
fn the_checker_flags_an_upward_import_a_cross_stage_import_and_a_circle() {
    let file = Path::new("src/stage/grasp/mod.rs");
    let module = vec!["stage".to_string(), "grasp".to_string()];
    let upward = check_file(file, &module, "use crate::run::scenario::Scenario;\n");
    assert_eq!(upward.len(), 1, "{upward:?}");
    assert!(upward[0].why.contains("higher layer `run`"));
    let across = check_file(file, &module, "use crate::stage::segment::Prompt;\n");
    assert_eq!(across.len(), 1, "{across:?}");
    assert!(across[0]
        .why
        .contains("stage `grasp` imports stage `segment`"));
    let fine = check_file(
        file,
        &module,
        "use crate::model::grasp::GraspCandidate; // crate::run::x in a comment\nuse crate::Error;\n",
    );
    assert!(fine.is_empty(), "{fine:?}");
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    edges
        .entry("model::a".into())
        .or_default()
        .insert("model::b".into());
    edges
        .entry("model::b".into())
        .or_default()
        .insert("model::a".into());
    edges
        .entry("model::c".into())
        .or_default()
        .insert("model::a".into());
    assert_eq!(
        circles(&edges),
        vec![vec!["model::a".to_string(), "model::b".to_string()]]
    );
}
