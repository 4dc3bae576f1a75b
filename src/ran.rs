//! Reflex action networks: the RAN file format (`ran/1`) and the meaning of
//! a network. A RAN is a list of behaviours in priority order, highest
//! first; a behaviour "does its action until its `until` formula holds",
//! and is active where its stimulus holds and its `until` does not. In a
//! non-goal state the first active behaviour fires. docs/semantics.md is
//! the reference.

use crate::diag::{Code, Diagnostic, Source, Span};
use crate::model::{fnv1a, ActionId, Formula, Model};
use petgraph::graphmap::DiGraphMap;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub const RAN_FORMAT: &str = "ran/1";

/// A RAN file as written to disk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RanFile {
    pub format: String,
    pub spec: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_hash: Option<String>,
    /// Optional start states (a formula): when present, the network is
    /// only required to work from these states and the states it reaches
    /// from them. `ranc compile --partial` writes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<String>,
    pub behaviours: Vec<BehaviourEntry>,
    /// Other fields are kept as they are (tools may add their own).
    #[serde(flatten)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BehaviourEntry {
    pub name: String,
    pub action: String,
    pub until: String,
    pub stimulus: String,
    #[serde(flatten)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

/// A behaviour resolved against a model.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Behaviour {
    pub name: String,
    pub action: ActionId,
    pub until: Formula,
    pub stimulus: Formula,
}

/// The suppression hierarchy of a network (see [`Ran::suppression_graph`]).
pub struct Suppressions {
    pub graph: DiGraphMap<usize, ()>,
}

impl Suppressions {
    /// The edges (higher, lower), in the order they were found.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.graph.all_edges().map(|(h, l, _)| (h, l))
    }

    /// The behaviours `b` suppresses, lowest index first.
    pub fn suppressed_by(&self, b: usize) -> Vec<usize> {
        let mut v: Vec<usize> = self.graph.neighbors(b).collect();
        v.sort_unstable();
        v
    }

    pub fn suppresses(&self, higher: usize, lower: usize) -> bool {
        self.graph.contains_edge(higher, lower)
    }

    /// The paper's first criterion for a plan network, "no loops": the
    /// hierarchy is acyclic. A priority list makes it so by construction
    /// (edges only run from higher to lower priority); this checks it, and
    /// returns an order in which every suppressor comes before what it
    /// suppresses.
    pub fn topological_order(&self) -> Option<Vec<usize>> {
        petgraph::algo::toposort(&self.graph, None).ok()
    }
}

/// A network resolved against a model.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ran {
    pub behaviours: Vec<Behaviour>,
    /// The start states, when the network is partial (see [`RanFile::domain`]).
    pub domain: Option<Formula>,
}

impl Ran {
    /// Whether behaviour `b` is active in the state with these digits.
    pub fn active(&self, b: usize, digits: &[u32]) -> bool {
        let b = &self.behaviours[b];
        b.stimulus.eval(digits) && !b.until.eval(digits)
    }

    /// The behaviour that fires in a state: the first active one. The
    /// caller decides goal states (they are terminal). This is the one
    /// per-state implementation of "which behaviour fires"; the executor
    /// and the certificate checker use it.
    pub fn firing(&self, digits: &[u32]) -> Option<usize> {
        (0..self.behaviours.len()).find(|&b| self.active(b, digits))
    }

    /// The suppression hierarchy: behaviours as nodes (by index), an edge
    /// (higher, lower) when some state of the space makes both active, so
    /// that the higher one suppresses the lower one there. Edges are added
    /// in (higher, lower) order.
    pub fn suppression_graph(&self, model: &Model) -> Suppressions {
        let space = model.space_set();
        let active: Vec<_> = self
            .behaviours
            .iter()
            .map(|b| {
                let mut s = model.eval_set(&b.stimulus);
                let mut u = model.eval_set(&b.until);
                u.negate();
                s.and_with(&u);
                s.and_with(&space);
                s
            })
            .collect();
        let mut graph = DiGraphMap::new();
        for i in 0..active.len() {
            graph.add_node(i);
        }
        for i in 0..active.len() {
            for j in i + 1..active.len() {
                if active[i].intersects(&active[j]) {
                    graph.add_edge(i, j, ());
                }
            }
        }
        Suppressions { graph }
    }

    /// A hash of the network's meaning, tying certificates to it.
    pub fn hash(&self, model: &Model) -> String {
        let mut text = String::new();
        if let Some(d) = &self.domain {
            text.push_str(&format!("domain|{}\n", model.formula_text(d)));
        }
        for b in &self.behaviours {
            text.push_str(&format!(
                "{}|{}|{}|{}\n",
                b.name,
                model.action(b.action).name,
                model.formula_text(&b.until),
                model.formula_text(&b.stimulus)
            ));
        }
        format!("fnv1a64:{:016x}", fnv1a(text.as_bytes()))
    }

    pub fn to_file(&self, model: &Model) -> RanFile {
        RanFile {
            format: RAN_FORMAT.to_string(),
            spec: model.name.clone(),
            spec_hash: Some(model.spec_hash()),
            domain: self.domain.as_ref().map(|d| model.formula_text(d)),
            behaviours: self
                .behaviours
                .iter()
                .map(|b| BehaviourEntry {
                    name: b.name.clone(),
                    action: model.action(b.action).name.clone(),
                    until: model.formula_text(&b.until),
                    stimulus: model.formula_text(&b.stimulus),
                    extra: BTreeMap::new(),
                })
                .collect(),
            extra: BTreeMap::new(),
        }
    }
}

/// Reads a RAN file and resolves it against a model. Diagnostics point into
/// the JSON text, at the formula's own characters where they can be found.
pub fn load(model: &Model, src: &Source) -> Result<Ran, Vec<Diagnostic>> {
    let file: RanFile = match serde_json::from_str(&src.text) {
        Ok(f) => f,
        Err(e) => {
            let offset = offset_of(&src.text, e.line(), e.column());
            let msg = e.to_string();
            let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
            return Err(vec![Diagnostic::error(Code::Syntax, format!("invalid RAN file: {msg}"))
                .with_label(Span::new(offset, offset + 1), "here")
                .with_note(format!(
                    "a RAN file is JSON: {{\"format\": \"{RAN_FORMAT}\", \"spec\": NAME, \"behaviours\": [{{\"name\", \"action\", \"until\", \"stimulus\"}}, ...]}}"
                ))]);
        }
    };
    let whole = Span::new(0, src.text.len().min(1));
    let mut strings = StringIndex::new(&src.text);
    let mut diags = Vec::new();
    if file.format != RAN_FORMAT {
        diags.push(
            Diagnostic::error(Code::Syntax, format!("unsupported RAN format `{}`", file.format)).with_label(
                strings.nth(&file.format, 0).unwrap_or(whole),
                format!("expected `{RAN_FORMAT}`"),
            ),
        );
        return Err(diags);
    }
    if file.spec != model.name {
        diags.push(
            Diagnostic::error(
                Code::Unknown,
                format!("this network is for spec `{}`, not `{}`", file.spec, model.name),
            )
            .with_label(strings.nth(&file.spec, 0).unwrap_or(whole), "spec name"),
        );
        return Err(diags);
    }
    if let Some(h) = &file.spec_hash {
        let now = model.spec_hash();
        if *h != now {
            diags.push(
                Diagnostic::error(Code::StaleNetwork, "the spec has changed since this network was made")
                    .with_label(strings.nth(h, 0).unwrap_or(whole), format!("the spec's hash is now `{now}`"))
                    .with_note("help: compile the spec again, or delete `spec_hash` to verify the network against the spec as it is"),
            );
            return Err(diags);
        }
    }
    let mut behaviours = Vec::new();
    let mut ok = true;
    for entry in &file.behaviours {
        let action_span = strings.next(&entry.action).unwrap_or(whole);
        let action = crate::spec::check::resolve_action(model, &entry.action, action_span, &mut diags);
        let context = format!("in behaviour `{}`", entry.name);
        let mut formula =
            |text: &str, diags: &mut Vec<Diagnostic>| formula_in_file(model, src, text, &context, &mut strings, diags);
        let until = formula(&entry.until, &mut diags);
        let stimulus = formula(&entry.stimulus, &mut diags);
        match (action, until, stimulus) {
            (Some(action), Some(until), Some(stimulus)) => behaviours.push(Behaviour {
                name: entry.name.clone(),
                action,
                until,
                stimulus,
            }),
            _ => ok = false,
        }
    }
    if file.behaviours.len() > usize::from(u16::MAX) - 1 {
        diags.push(Diagnostic::error(Code::TooLarge, "more than 65534 behaviours").with_label(whole, "too many"));
        ok = false;
    }
    let domain = match &file.domain {
        Some(text) => {
            let f = formula_in_file(model, src, text, "in the domain", &mut strings, &mut diags);
            ok &= f.is_some();
            // A domain without states makes every verdict vacuous.
            if let Some(formula) = &f {
                let mut states = model.eval_set(formula);
                states.and_with(&model.space_set());
                if states.is_empty() {
                    let span = strings.nth(text, 0).unwrap_or(whole);
                    diags.push(
                        Diagnostic::error(Code::EmptyDomain, "the network's domain holds no state")
                            .with_label(span, "no state of the spec satisfies this")
                            .with_note("a network for no state proves nothing; remove `domain` to require every state"),
                    );
                    ok = false;
                }
            }
            f
        }
        None => None,
    };
    if ok && !diags.iter().any(|d| d.is_error()) {
        Ok(Ran { behaviours, domain })
    } else {
        Err(diags)
    }
}

/// Checks a formula written as a JSON string of the RAN file, with its
/// diagnostics pointing at the formula's characters in the file when the
/// string is there verbatim (else at the file's start).
fn formula_in_file(
    model: &Model,
    src: &Source,
    text: &str,
    context: &str,
    strings: &mut StringIndex,
    diags: &mut Vec<Diagnostic>,
) -> Option<Formula> {
    let at = strings.next(text);
    let mut local = Vec::new();
    let f = crate::spec::formula_for(model, text, &mut local);
    for mut d in local {
        for l in &mut d.labels {
            l.span = match at {
                Some(s) => Span::new(s.start + l.span.start, s.start + l.span.end),
                None => Span::new(0, src.text.len().min(1)),
            };
        }
        d.message = format!("{context}: {}", d.message);
        diags.push(d);
    }
    f
}

fn offset_of(text: &str, line: usize, column: usize) -> usize {
    let mut off = 0;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            return (off + column.saturating_sub(1)).min(text.len());
        }
        off += l.len();
    }
    text.len()
}

/// Where every JSON string literal of a RAN file starts, by its raw content, built in one pass so that
/// pointing a diagnostic at the `n`-th literal of a repeated formula does not rescan the text (which made
/// loading quadratic in the number of behaviours).
struct StringIndex {
    starts: BTreeMap<String, Vec<usize>>,
    used: BTreeMap<String, usize>,
}

impl StringIndex {
    fn new(text: &str) -> StringIndex {
        let bytes = text.as_bytes();
        let mut starts: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        let mut i = 0;
        while i < bytes.len() {
            if bytes[i] != b'"' {
                i += 1;
                continue;
            }
            let start = i + 1;
            let mut j = start;
            while j < bytes.len() && bytes[j] != b'"' {
                j += if bytes[j] == b'\\' { 2 } else { 1 };
            }
            let end = j.min(bytes.len());
            // Quotes are ASCII, so both ends are character boundaries.
            starts.entry(text[start..end].to_string()).or_default().push(start);
            i = end + 1;
        }
        StringIndex {
            starts,
            used: BTreeMap::new(),
        }
    }

    /// The span of the `n`-th string literal whose content is `s` written verbatim (no escapes), pointing
    /// at the content.
    fn nth(&self, s: &str, n: usize) -> Option<Span> {
        if serde_json::to_string(s).ok()?.len() != s.len() + 2 {
            return None;
        }
        let start = *self.starts.get(s)?.get(n)?;
        Some(Span::new(start, start + s.len()))
    }

    /// The span of the next literal `s` not yet handed out.
    fn next(&mut self, s: &str) -> Option<Span> {
        let n = self.used.entry(s.to_string()).or_insert(0);
        let at = *n;
        *n += 1;
        self.nth(s, at)
    }
}

#[cfg(test)]
mod tests {
    use crate::spec::{check_text, CheckOptions};

    #[test]
    fn the_rover_hierarchy_has_no_loops_and_its_order_respects_every_suppression() {
        let model = check_text(
            "rover.bnet",
            include_str!("../specs/rover.bnet"),
            &CheckOptions::default(),
        )
        .model
        .unwrap();
        let src = crate::Source::new("rover.ran.json", include_str!("../specs/rover.ran.json"));
        let ran = super::load(&model, &src).unwrap();
        let sup = ran.suppression_graph(&model);
        let order = sup.topological_order().expect("a priority list has no loops");
        assert_eq!(order.len(), ran.behaviours.len());
        let pos = |b: usize| order.iter().position(|&x| x == b).unwrap();
        let edges: Vec<_> = sup.edges().collect();
        assert!(!edges.is_empty());
        for (h, l) in edges {
            assert!(h < l, "suppression runs from higher to lower priority");
            assert!(pos(h) < pos(l));
        }
    }
}
