//! The dependency rule of docs/architecture.md, checked on the source:
//! which top-level module of the library may use which. The layers, bottom
//! up: the front end (bitset, diag, rng, svg, text, model, spec, ran, gen), then
//! verify, compile, exec and export (side by side), then sim and learn (side by side), then adapt, then
//! the CLI. No module uses one above it; verify never uses compile; nothing
//! below `sim` names a rover sensor or action; sim and learn do not use each other. The module graph has no
//! cycle.

use petgraph::algo::toposort;
use petgraph::graphmap::DiGraphMap;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Each module's layer; a module may use modules of lower layers and of its
/// own layer (for the front end, whose modules use one another freely
/// without cycles).
const LAYERS: [(&str, u32); 18] = [
    ("bitset", 0),
    ("diag", 0),
    ("rng", 0),
    ("svg", 0),
    ("text", 0),
    ("model", 0),
    ("spec", 0),
    ("ran", 0),
    ("gen", 0),
    ("verify", 1),
    ("compile", 2),
    ("exec", 3),
    ("export", 3),
    ("sim", 4),
    ("learn", 4),
    ("spec_plant", 4),
    ("adapt", 5),
    ("cli", 6),
];

/// Names only the rover's module (and the CLI that wires it) may use.
const ROVER_NAMES: [&str; 15] = [
    "goal_heading",
    "goal_dist",
    "obj_heading",
    "obj_dist",
    "touch",
    "carrying",
    "path_clear",
    "map_updated",
    "turn_right",
    "turn_left",
    "move_forward",
    "move_backward",
    "pick_up",
    "write_obstacle",
    "plan_path",
];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file belongs to (`cli` for the binary).
fn module_of(path: &Path) -> String {
    let rel = path.strip_prefix("src").unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy()
        .to_string();
    match first.as_str() {
        "main.rs" => "cli".into(),
        f => f.trim_end_matches(".rs").to_string(),
    }
}

/// The code of a file without its unit tests and comments.
fn code_of(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a file's code names (`crate::x`, `ranc::x`, and
/// the items of `use crate::{x, y}`).
fn uses(code: &str, known: &BTreeSet<&str>) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for prefix in ["crate::", "ranc::"] {
        for (i, _) in code.match_indices(prefix) {
            let rest = &code[i + prefix.len()..];
            let names: Vec<String> = if let Some(group) = rest.strip_prefix('{') {
                let end = group.find('}').unwrap_or(group.len());
                group[..end]
                    .split(',')
                    .map(|s| s.trim().split("::").next().unwrap_or("").to_string())
                    .collect()
            } else {
                vec![rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect()]
            };
            found.extend(names.into_iter().filter(|n| known.contains(n.as_str())));
        }
    }
    found
}

#[test]
fn modules_use_only_lower_layers_and_the_graph_has_no_cycle() {
    let layer: BTreeMap<&str, u32> = LAYERS.into_iter().collect();
    let known: BTreeSet<&str> = layer.keys().copied().collect();
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    let mut graph = DiGraphMap::<&str, ()>::new();
    let mut violations = Vec::new();
    let mut n_edges = 0;
    for f in files.iter().filter(|f| !f.ends_with("lib.rs")) {
        let m = module_of(f);
        let from = *known
            .get(m.as_str())
            .unwrap_or_else(|| panic!("{}: module `{m}` has no layer", f.display()));
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        for to in uses(&code, &known) {
            let to = *known.get(to.as_str()).unwrap();
            if to == from {
                continue;
            }
            graph.add_edge(from, to, ());
            n_edges += 1;
            let forbidden = matches!((from, to), ("verify", "compile") | ("sim", "learn") | ("learn", "sim"));
            if layer[to] > layer[from] || forbidden {
                violations.push(format!("{}: `{from}` uses `{to}`", f.display()));
            }
        }
    }
    assert!(n_edges > 20, "the scan found only {n_edges} uses: it is broken");
    assert!(violations.is_empty(), "{violations:#?}");
    assert!(toposort(&graph, None).is_ok(), "the module graph has a cycle");
    // The scan sees what it must: the CLI uses adapt, adapt uses exec.
    assert!(graph.contains_edge("cli", "adapt") && graph.contains_edge("adapt", "exec"));
}

#[test]
fn nothing_below_the_rover_names_a_rover_sensor_or_action() {
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    let mut found = Vec::new();
    for f in &files {
        let m = module_of(f);
        if m == "sim" || m == "cli" || f.ends_with("tests.rs") {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        // String literals only: the rover is named in data, not in
        // identifiers of other modules.
        for (k, lit) in code.split('"').enumerate() {
            if k % 2 == 1
                && ROVER_NAMES
                    .iter()
                    .any(|n| lit.split(|c: char| !c.is_alphanumeric() && c != '_').any(|w| w == *n))
            {
                found.push(format!("{}: \"{lit}\"", f.display()));
            }
        }
    }
    assert!(found.is_empty(), "{found:#?}");
}
