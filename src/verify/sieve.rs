//! The termination check: SIEVE (Srivastava, Zilberstein, Immerman & Geffner, AAAI 2011) on the
//! closed loop's cycles, with each transition labelled by the quantities it decreases and those it
//! may increase.
//!
//! Within each strongly connected component, a quantity that some edge decreases and no edge
//! increases cannot be decreased forever, so its decreasing edges cannot all lie on an infinite
//! path: they are removed, and the components recomputed. The loop terminates iff no cycle is
//! left. When a component has no such quantity, a closed walk through it on which every decreased
//! quantity is also increased is the counterexample: it can be followed forever.

use crate::bitset::Bitset;
use crate::model::{EdgeLabel, Model, QuantityIndex, RuleKernel, RuleLabel};
use crate::ran::Ran;
use rayon::prelude::*;

/// One SIEVE step: in the component `states` (valuations), no edge increases any quantity of the
/// mask `quantities`, and the edges that decrease one of them were removed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SieveStep {
    pub states: Vec<u64>,
    pub quantities: u64,
}

/// A closed walk that no quantity breaks: `states[0] -> states[1] -> ... -> states[0]`, with each
/// edge's label.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Livelock {
    pub states: Vec<u64>,
    pub labels: Vec<EdgeLabel>,
    /// How many states the component holds.
    pub component_states: u64,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Termination {
    /// Every cycle is broken; the steps, in the order SIEVE took them, are the certificate.
    Terminates(Vec<SieveStep>),
    Livelock(Livelock),
    /// Not checked, and why (the verdict stays `fair`).
    Unchecked(String),
    /// The spec has no numeric sensor and no measure: every cycle of the loop runs forever.
    NoQuantities,
}

/// The labelled closed loop restricted to a set of states, in compressed rows over local indices.
pub struct LabelledGraph {
    /// The valuation of each local node.
    pub nodes: Vec<u64>,
    off: Vec<usize>,
    dst: Vec<u32>,
    /// Per edge, its label's index in `labels`: the distinct labels are few, the edges many.
    label: Vec<u32>,
    labels: Vec<EdgeLabel>,
}

impl LabelledGraph {
    /// The transitions of the network's firing behaviours between the states of `within`, one edge
    /// per (successor, label) pair: a successor two rules reach with different labels gets two
    /// edges, since either may be what happens. `firing(s)` is the action that runs in `s`.
    pub fn build(
        model: &Model,
        qi: &QuantityIndex,
        within: &Bitset,
        in_space: impl Fn(u64) -> bool + Copy + Sync,
        firing: impl Fn(u64) -> Option<usize> + Sync,
    ) -> LabelledGraph {
        let (nodes, local) = local_index(model, within);
        let kernels = rule_kernels(model, qi);
        const CHUNK: usize = 1 << 12;
        // Rows in parallel, by chunks of nodes, concatenated in node order (deterministic).
        type Chunk = (Vec<usize>, Vec<u32>, Vec<u32>, Vec<EdgeLabel>);
        let chunks: Vec<Chunk> = nodes
            .par_chunks(CHUNK)
            .map(|part| {
                let (mut lens, mut dst, mut label) = (Vec::with_capacity(part.len()), Vec::new(), Vec::new());
                let mut table: Vec<EdgeLabel> = Vec::new();
                let mut index: std::collections::BTreeMap<EdgeLabel, u32> = Default::default();
                let mut scratch = Vec::new();
                let mut row: Vec<(u32, EdgeLabel)> = Vec::new();
                for &s in part {
                    row.clear();
                    if let Some(a) = firing(s) {
                        labelled_row(model, qi, &kernels[a], &local, in_space, s, &mut scratch, &mut row);
                    }
                    lens.push(row.len());
                    for &(j, l) in &row {
                        dst.push(j);
                        let k = *index.entry(l).or_insert_with(|| {
                            table.push(l);
                            (table.len() - 1) as u32
                        });
                        label.push(k);
                    }
                }
                (lens, dst, label, table)
            })
            .collect();
        let mut off = Vec::with_capacity(nodes.len() + 1);
        off.push(0);
        let n_edges: usize = chunks.iter().map(|c| c.1.len()).sum();
        let (mut dst, mut label) = (Vec::with_capacity(n_edges), Vec::with_capacity(n_edges));
        let mut labels: Vec<EdgeLabel> = Vec::new();
        let mut index: std::collections::BTreeMap<EdgeLabel, u32> = Default::default();
        for (lens, d, l, table) in chunks {
            for len in lens {
                off.push(off.last().copied().unwrap_or(0) + len);
            }
            dst.extend_from_slice(&d);
            drop(d);
            let remap: Vec<u32> = table
                .iter()
                .map(|t| {
                    *index.entry(*t).or_insert_with(|| {
                        labels.push(*t);
                        (labels.len() - 1) as u32
                    })
                })
                .collect();
            label.extend(l.into_iter().map(|k| remap[k as usize]));
        }
        LabelledGraph {
            nodes,
            off,
            dst,
            label,
            labels,
        }
    }

    fn edges(&self, v: usize) -> std::ops::Range<usize> {
        self.off[v]..self.off[v + 1]
    }

    fn lab(&self, e: usize) -> EdgeLabel {
        self.labels[self.label[e] as usize]
    }

    pub fn n_edges(&self) -> usize {
        self.dst.len()
    }
}

/// The states of `within` as local nodes, and a dense index from valuation to node (`u32::MAX`
/// outside): one look-up per successor.
fn local_index(model: &Model, within: &Bitset) -> (Vec<u64>, Vec<u32>) {
    let nodes: Vec<u64> = within.ones().collect();
    let mut local = vec![u32::MAX; model.n_valuations as usize];
    for (i, &s) in nodes.iter().enumerate() {
        local[s as usize] = i as u32;
    }
    (nodes, local)
}

/// Per action, per rule: where it applies (a bitset, so no state is decoded), its kernel and its
/// label.
type RuleKernels = Vec<Vec<(Bitset, RuleKernel, RuleLabel)>>;

fn rule_kernels(model: &Model, qi: &QuantityIndex) -> RuleKernels {
    model
        .actions
        .iter()
        .map(|a| {
            a.rules
                .iter()
                .map(|r| (model.eval_set(&r.cond), RuleKernel::new(model, r), qi.rule_label(r)))
                .collect()
        })
        .collect()
}

/// The labelled successors of `s` under one action's rules, as (local node, label) pairs, sorted
/// and without repeats; successors without a local node are left out.
#[allow(clippy::too_many_arguments)]
fn labelled_row(
    model: &Model,
    qi: &QuantityIndex,
    rules: &[(Bitset, RuleKernel, RuleLabel)],
    local: &[u32],
    in_space: impl Fn(u64) -> bool + Copy,
    s: u64,
    scratch: &mut Vec<usize>,
    row: &mut Vec<(u32, EdgeLabel)>,
) {
    for (cond, k, rl) in rules {
        if !cond.get(s) {
            continue;
        }
        k.successors(s, in_space, scratch, &mut |t| {
            let j = local[t as usize];
            if j != u32::MAX {
                row.push((j, qi.label_states(model, rl, s, t)));
            }
        });
    }
    row.sort_unstable();
    row.dedup();
}

/// Every state's labelled successors under every action, within a set of states, built once: the
/// compiler's search asks the termination of many networks over the same states, and each then
/// costs only picking its rows ([`ActionLabels::graph`]) and SIEVE.
pub struct ActionLabels {
    nodes: Vec<u64>,
    n_actions: usize,
    /// Rows by `node * n_actions + action`.
    off: Vec<usize>,
    dst: Vec<u32>,
    label: Vec<u32>,
    labels: Vec<EdgeLabel>,
}

impl ActionLabels {
    pub fn build(
        model: &Model,
        qi: &QuantityIndex,
        within: &Bitset,
        in_space: impl Fn(u64) -> bool + Copy,
    ) -> ActionLabels {
        let (nodes, local) = local_index(model, within);
        let kernels = rule_kernels(model, qi);
        let n_actions = model.actions.len();
        let (mut off, mut dst, mut label) = (vec![0], Vec::new(), Vec::new());
        let mut labels: Vec<EdgeLabel> = Vec::new();
        let mut index: std::collections::BTreeMap<EdgeLabel, u32> = Default::default();
        let (mut scratch, mut row) = (Vec::new(), Vec::new());
        for &s in &nodes {
            for rules in &kernels {
                row.clear();
                labelled_row(model, qi, rules, &local, in_space, s, &mut scratch, &mut row);
                for &(j, l) in &row {
                    dst.push(j);
                    label.push(*index.entry(l).or_insert_with(|| {
                        labels.push(l);
                        (labels.len() - 1) as u32
                    }));
                }
                off.push(dst.len());
            }
        }
        ActionLabels {
            nodes,
            n_actions,
            off,
            dst,
            label,
            labels,
        }
    }

    /// The states, in local order.
    pub fn nodes(&self) -> &[u64] {
        &self.nodes
    }

    /// The labelled successors of node `i` under `action`, as (local node, label) pairs: successors
    /// without a local node (goal states) are left out.
    pub fn row(&self, i: usize, action: usize) -> impl Iterator<Item = (u32, EdgeLabel)> + '_ {
        let r = i * self.n_actions + action;
        (self.off[r]..self.off[r + 1]).map(move |k| (self.dst[k], self.labels[self.label[k] as usize]))
    }

    /// The labelled loop when state `nodes[i]` runs action `action_of(state)` (none: no edges).
    pub fn graph(&self, action_of: impl Fn(u64) -> Option<usize>) -> LabelledGraph {
        let (mut off, mut dst, mut label) = (vec![0], Vec::new(), Vec::new());
        for (i, &s) in self.nodes.iter().enumerate() {
            if let Some(a) = action_of(s) {
                let r = i * self.n_actions + a;
                let (from, to) = (self.off[r], self.off[r + 1]);
                dst.extend_from_slice(&self.dst[from..to]);
                label.extend_from_slice(&self.label[from..to]);
            }
            off.push(dst.len());
        }
        LabelledGraph {
            nodes: self.nodes.clone(),
            off,
            dst,
            label,
            labels: self.labels.clone(),
        }
    }
}

/// SIEVE on the labelled graph.
pub fn sieve(g: &LabelledGraph) -> Termination {
    match run(g, true) {
        Run::Terminates(steps) => Termination::Terminates(steps),
        Run::Livelock(l) => Termination::Livelock(l),
        Run::Residual(..) => unreachable!("run stops at the first component when asked to"),
    }
}

/// Cycles of at most this many steps are looked for by [`idle_cycle_nodes`]. Default 4: the
/// livelocks measured on the learned rovers are cycles of 2 to 4 behaviours.
pub const IDLE_CYCLE_MAX_LEN: usize = 4;

/// Search steps [`idle_cycle_nodes`] takes at most; past them it stops, with what it found.
pub const IDLE_CYCLE_MAX_STEPS: u64 = 20_000_000;

/// The local nodes on *idle* cycles of at most `max_len` steps: cycles on which every quantity that
/// some step may decrease some other step may increase, so that nothing on them changes for good.
/// SIEVE asks whether a whole component can run for ever; this asks something narrower and more
/// telling for a deterministic plant, whose next outcome is set by its continuous state: an idle
/// cycle can bring that state back to where it was (turning left and right again in place), and
/// then the run repeats it for ever, whatever the rates of the outcomes say. A cycle that some
/// quantity only decreases (a drive that shortens a distance, turns that keep it) cannot. Each
/// simple cycle is looked at once, from its least node, with every choice of the edges' labels;
/// the search stops after [`IDLE_CYCLE_MAX_STEPS`] steps (the second value is then `false`).
pub fn idle_cycle_nodes(g: &LabelledGraph, max_len: usize) -> (Vec<u32>, bool) {
    struct Walk<'a> {
        g: &'a LabelledGraph,
        max_len: usize,
        start: usize,
        path: Vec<u32>,
        on_path: Vec<bool>,
        idle: Vec<bool>,
        steps: u64,
    }
    impl Walk<'_> {
        fn go(&mut self, v: usize, dec: u64, inc: u64) {
            for e in self.g.edges(v) {
                self.steps += 1;
                if self.steps > IDLE_CYCLE_MAX_STEPS {
                    return;
                }
                let j = self.g.dst[e] as usize;
                let l = self.g.lab(e);
                let (d, i) = (dec | l.dec, inc | l.inc);
                if j == self.start {
                    if d & !i == 0 {
                        for &k in &self.path {
                            self.idle[k as usize] = true;
                        }
                    }
                } else if j > self.start && !self.on_path[j] && self.path.len() < self.max_len {
                    self.path.push(j as u32);
                    self.on_path[j] = true;
                    self.go(j, d, i);
                    self.on_path[j] = false;
                    self.path.pop();
                }
            }
        }
    }
    let n = g.nodes.len();
    let mut w = Walk {
        g,
        max_len,
        start: 0,
        path: Vec::new(),
        on_path: vec![false; n],
        idle: vec![false; n],
        steps: 0,
    };
    for v in 0..n {
        w.start = v;
        w.path.clear();
        w.path.push(v as u32);
        w.on_path[v] = true;
        w.go(v, 0, 0);
        w.on_path[v] = false;
    }
    let complete = w.steps <= IDLE_CYCLE_MAX_STEPS;
    ((0..n as u32).filter(|&v| w.idle[v as usize]).collect(), complete)
}

/// The local nodes of every component SIEVE cannot break (empty: the loop terminates). Unlike
/// [`sieve`] it goes on past the first such component, so that the compiler can tell a policy
/// that is nearly terminating from one that is far from it.
pub fn residual(g: &LabelledGraph) -> Vec<u32> {
    match run(g, false) {
        Run::Terminates(_) => Vec::new(),
        Run::Residual(_, comps) => {
            let mut nodes: Vec<u32> = comps.concat();
            nodes.sort_unstable();
            nodes
        }
        Run::Livelock(_) => unreachable!("run goes on past a component when asked to"),
    }
}

enum Run {
    Terminates(Vec<SieveStep>),
    Livelock(Livelock),
    /// The steps SIEVE took, and the components it could not break (local nodes).
    Residual(Vec<SieveStep>, Vec<Vec<u32>>),
}

/// SIEVE taken as far as it goes: its steps, and the components it cannot break, each as
/// valuations in ascending order (in the order SIEVE met them). No component: the loop terminates.
pub fn sieve_parts(g: &LabelledGraph) -> (Vec<SieveStep>, Vec<Vec<u64>>) {
    match run(g, false) {
        Run::Terminates(steps) => (steps, Vec::new()),
        Run::Residual(steps, comps) => {
            let comps = comps
                .into_iter()
                .map(|c| {
                    let mut c: Vec<u64> = c.into_iter().map(|v| g.nodes[v as usize]).collect();
                    c.sort_unstable();
                    c
                })
                .collect();
            (steps, comps)
        }
        Run::Livelock(_) => unreachable!("run goes on past a component when asked to"),
    }
}

fn run(g: &LabelledGraph, stop_at_first: bool) -> Run {
    let n = g.nodes.len();
    let mut alive = vec![true; g.n_edges()];
    // `member[v] == stamp` marks the component being looked at.
    let mut member = vec![0u32; n];
    let mut stamp = 1u32;
    let all: Vec<u32> = (0..n as u32).collect();
    let mut tarjan = Tarjan {
        index: vec![UNSEEN; n],
        low: vec![0; n],
        on_stack: vec![false; n],
    };
    let mut stack = components(g, &alive, &all, &mut member, &mut stamp, &mut tarjan);
    let mut steps = Vec::new();
    let mut stuck: Vec<Vec<u32>> = Vec::new();
    while let Some(comp) = stack.pop() {
        stamp += 1;
        for &v in &comp {
            member[v as usize] = stamp;
        }
        let internal = |e: usize| member[g.dst[e] as usize] == stamp;
        let (mut dec, mut inc) = (0u64, 0u64);
        for &v in &comp {
            for e in g.edges(v as usize).filter(|&e| alive[e] && internal(e)) {
                dec |= g.lab(e).dec;
                inc |= g.lab(e).inc;
            }
        }
        let cand = dec & !inc;
        if cand == 0 {
            if stop_at_first {
                return Run::Livelock(livelock(g, &alive, &comp, &member, stamp));
            }
            stuck.push(comp);
            continue;
        }
        for &v in &comp {
            for e in g.edges(v as usize) {
                if alive[e] && internal(e) && g.lab(e).dec & cand != 0 {
                    alive[e] = false;
                }
            }
        }
        steps.push(SieveStep {
            states: comp.iter().map(|&v| g.nodes[v as usize]).collect(),
            quantities: cand,
        });
        let sub = components(g, &alive, &comp, &mut member, &mut stamp, &mut tarjan);
        stack.extend(sub);
    }
    if stuck.is_empty() {
        Run::Terminates(steps)
    } else {
        Run::Residual(steps, stuck)
    }
}

/// Scratch arrays of Tarjan's algorithm, sized once for the whole graph and reset per call only on
/// the nodes looked at, so that recomputing the components of many small parts stays linear.
struct Tarjan {
    index: Vec<u32>,
    low: Vec<u32>,
    on_stack: Vec<bool>,
}

const UNSEEN: u32 = u32::MAX;

/// The strongly connected components with a cycle (two or more nodes: the graph has no self
/// loops) of the subgraph on `nodes` with the alive edges, by Tarjan's algorithm without recursion.
/// Nodes are visited in the order given, so the result is deterministic.
fn components(
    g: &LabelledGraph,
    alive: &[bool],
    nodes: &[u32],
    member: &mut [u32],
    stamp: &mut u32,
    t: &mut Tarjan,
) -> Vec<Vec<u32>> {
    *stamp += 1;
    let inside = *stamp;
    for &v in nodes {
        member[v as usize] = inside;
        t.index[v as usize] = UNSEEN;
        t.on_stack[v as usize] = false;
    }
    let mut scc_stack: Vec<u32> = Vec::new();
    let mut out = Vec::new();
    let mut next_index = 0u32;
    let mut call: Vec<(u32, usize)> = Vec::new(); // (node, next edge position)
    for &root in nodes {
        if t.index[root as usize] != UNSEEN {
            continue;
        }
        let visit = |v: u32, t: &mut Tarjan, next_index: &mut u32, scc_stack: &mut Vec<u32>| {
            t.index[v as usize] = *next_index;
            t.low[v as usize] = *next_index;
            *next_index += 1;
            scc_stack.push(v);
            t.on_stack[v as usize] = true;
        };
        visit(root, t, &mut next_index, &mut scc_stack);
        call.push((root, g.off[root as usize]));
        while let Some(&mut (v, ref mut pos)) = call.last_mut() {
            let end = g.off[v as usize + 1];
            let mut child = None;
            while *pos < end {
                let e = *pos;
                *pos += 1;
                let w = g.dst[e];
                if !alive[e] || member[w as usize] != inside {
                    continue;
                }
                if t.index[w as usize] == UNSEEN {
                    child = Some(w);
                    break;
                }
                if t.on_stack[w as usize] {
                    t.low[v as usize] = t.low[v as usize].min(t.index[w as usize]);
                }
            }
            if let Some(w) = child {
                visit(w, t, &mut next_index, &mut scc_stack);
                call.push((w, g.off[w as usize]));
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                t.low[parent as usize] = t.low[parent as usize].min(t.low[v as usize]);
            }
            if t.low[v as usize] == t.index[v as usize] {
                let mut comp = Vec::new();
                while let Some(w) = scc_stack.pop() {
                    t.on_stack[w as usize] = false;
                    comp.push(w);
                    if w == v {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort_unstable();
                    out.push(comp);
                }
            }
        }
    }
    out
}

/// A closed walk in the component on which every decreased quantity is also increased: a cycle,
/// extended by a detour through an increasing edge for each quantity that only decreases on it.
fn livelock(g: &LabelledGraph, alive: &[bool], comp: &[u32], member: &[u32], stamp: u32) -> Livelock {
    let usable = |e: usize| alive[e] && member[g.dst[e] as usize] == stamp;
    let start = comp[0] as usize;
    let first = g
        .edges(start)
        .find(|&e| usable(e))
        .expect("a component with a cycle has an edge");
    let mut walk: Vec<usize> = vec![first];
    walk.extend(path(g, &usable, g.dst[first] as usize, start));
    loop {
        let dec = walk.iter().fold(0, |m, &e| m | g.lab(e).dec);
        let inc = walk.iter().fold(0, |m, &e| m | g.lab(e).inc);
        let missing = dec & !inc;
        if missing == 0 {
            break;
        }
        let q = missing & missing.wrapping_neg();
        // The component has no quantity that only decreases, so some edge in it increases q.
        let Some((u, e)) = comp
            .iter()
            .flat_map(|&u| g.edges(u as usize).map(move |e| (u as usize, e)))
            .find(|&(_, e)| usable(e) && g.lab(e).inc & q != 0)
        else {
            break;
        };
        walk.extend(path(g, &usable, start, u));
        walk.push(e);
        walk.extend(path(g, &usable, g.dst[e] as usize, start));
    }
    let mut states = vec![g.nodes[start]];
    states.extend(walk.iter().map(|&e| g.nodes[g.dst[e] as usize]));
    Livelock {
        states,
        labels: walk.iter().map(|&e| g.lab(e)).collect(),
        component_states: comp.len() as u64,
    }
}

/// The edges of a shortest path from `from` to `to` over usable edges (empty when they are one node).
fn path(g: &LabelledGraph, usable: &impl Fn(usize) -> bool, from: usize, to: usize) -> Vec<usize> {
    if from == to {
        return Vec::new();
    }
    let mut via: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([from]);
    while let Some(v) = queue.pop_front() {
        for e in g.edges(v).filter(|&e| usable(e)) {
            let w = g.dst[e] as usize;
            if w == from || via.contains_key(&w) {
                continue;
            }
            via.insert(w, e);
            if w == to {
                let mut edges = vec![e];
                let mut at = v;
                while at != from {
                    let back = via[&at];
                    edges.push(back);
                    at = src_of(g, back);
                }
                edges.reverse();
                return edges;
            }
            queue.push_back(w);
        }
    }
    Vec::new()
}

/// The source node of edge `e` (a binary search over the row offsets).
fn src_of(g: &LabelledGraph, e: usize) -> usize {
    g.off.partition_point(|&o| o <= e) - 1
}

/// The termination check of a network over the states that can still avoid the goal (`unsolved`:
/// in scope, not a goal, not strongly solved), and, when a cycle is left that SIEVE cannot break,
/// what [`unbroken`] counts on the same labelled loop.
pub fn check(
    model: &Model,
    ran: &Ran,
    space: &Bitset,
    unsolved: &Bitset,
    firing: &[u16],
) -> (Termination, Option<Unbroken>) {
    let Some(qi) = QuantityIndex::new(model) else {
        return (
            Termination::Unchecked(format!(
                "the spec has more than {} numeric sensors and measures",
                QuantityIndex::MAX
            )),
            None,
        );
    };
    // With nothing to decrease, no cycle can be broken: the caller's cycle is the counterexample.
    if qi.quantities.is_empty() {
        return (Termination::NoQuantities, None);
    }
    let g = loop_graph(model, &qi, ran, space, unsolved, firing);
    match sieve(&g) {
        Termination::Livelock(l) => {
            let mut u = unbroken(&g);
            u.firm_terminating = firm_terminating(model, &qi, ran, space, unsolved, firing);
            u.races = race_states(model, &qi, ran, space, unsolved, firing, false);
            u.n_races = u.races.len() as u64;
            let through_any = race_states(model, &qi, ran, space, unsolved, firing, true);
            u.possible_races = through_any
                .into_iter()
                .filter(|s| u.races.binary_search(s).is_err())
                .collect();
            u.n_possible_races = u.possible_races.len() as u64;
            (Termination::Livelock(l), Some(u))
        }
        t => (t, None),
    }
}

/// Forced progress over the states with no firm way to the goal (`within`): SIEVE's steps, and the
/// components it cannot break (each with a firm way out of it from every state, so that fairness
/// carries a run out of it), or the first component from which some state has no firm way out.
pub struct Forced {
    pub steps: Vec<SieveStep>,
    /// Components SIEVE cannot break, as valuations in ascending order.
    pub fair_parts: Vec<Vec<u64>>,
}

/// Whether no run stays for ever among the states of `within` (each covered, with a firm outcome):
/// SIEVE breaks every cycle there except within components each state of which has a path of firm
/// outcomes out of its component; a run then leaves such a component with probability 1 (every
/// firm outcome keeps a chance), and can come back only finitely often, since the cycles between
/// components are broken. `Err`: the component SIEVE cannot break that some state has no firm way
/// out of (empty when the spec has no quantity at all).
pub fn forced(model: &Model, ran: &Ran, space: &Bitset, within: &Bitset, firing: &[u16]) -> Result<Forced, Vec<u64>> {
    let qi = QuantityIndex::new(model)
        .filter(|q| !q.quantities.is_empty())
        .ok_or_else(Vec::new)?;
    let g = loop_graph(model, &qi, ran, space, within, firing);
    let (steps, fair_parts) = sieve_parts(&g);
    let firm_of = |s: u64| match ran.behaviours.get(firing[s as usize] as usize) {
        Some(b) => model.action_firm_successors(b.action, s, |t| space.get(t)),
        None => Vec::new(),
    };
    for part in &fair_parts {
        if !way_out(part, firm_of) {
            return Err(part.clone());
        }
    }
    Ok(Forced { steps, fair_parts })
}

/// Whether every state of `part` (ascending) has a path, within it, to a state with a successor
/// outside it, by the successors `succ_of` gives (the firm ones, or all).
pub fn way_out(part: &[u64], succ_of: impl Fn(u64) -> Vec<u64>) -> bool {
    let n = part.len();
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut out = vec![false; n];
    let mut queue = std::collections::VecDeque::new();
    for (i, &s) in part.iter().enumerate() {
        for t in succ_of(s) {
            match part.binary_search(&t) {
                Ok(j) => preds[j].push(i),
                Err(_) => out[i] = true,
            }
        }
        if out[i] {
            queue.push_back(i);
        }
    }
    while let Some(j) = queue.pop_front() {
        for &i in &preds[j] {
            if !out[i] {
                out[i] = true;
                queue.push_back(i);
            }
        }
    }
    out.iter().all(|&o| o)
}

/// The states of `unsolved` where the network waits on a **race** (docs/semantics.md): a firm
/// outcome of the firing behaviour's action moves a `real` sensor across a threshold without
/// meeting the behaviour's `until`, the behaviour that fires there runs another action, and that
/// action may bring the state straight back (by any rule, `possible` ones too), the two steps an
/// idle cycle. The motion back stops as soon as the threshold is crossed again, so a deterministic
/// plant is where it was and loses the same way again. Derived here from the network and the spec
/// alone; the compiler has its own test for the networks it chooses (`compile::race`).
/// With `through_possible`, the losing outcome is one of a `possible` rule instead, whether or not it
/// meets the `until` (the race through a `possible` outcome: where the plant's geometry gives it, it
/// gives it every time; the learned rover's drive "until in the lander's reach" is one).
pub fn race_states(
    model: &Model,
    qi: &QuantityIndex,
    ran: &Ran,
    space: &Bitset,
    unsolved: &Bitset,
    firing: &[u16],
    through_possible: bool,
) -> Vec<u64> {
    let kernels = rule_kernels(model, qi);
    let behaviour = |s: u64| ran.behaviours.get(firing[s as usize] as usize);
    let real: Vec<bool> = model
        .sensors
        .iter()
        .map(|x| matches!(x.domain, crate::model::Domain::Real | crate::model::Domain::RealNonNeg))
        .collect();
    let (mut digits, mut to_digits, mut scratch) = (Vec::new(), Vec::new(), Vec::new());
    let mut races = Vec::new();
    for s in unsolved.ones() {
        let Some(b) = behaviour(s) else { continue };
        let a = b.action.idx();
        model.decode(s, &mut digits);
        // The firm outcomes, with their labels.
        let mut out: Vec<(u64, EdgeLabel)> = Vec::new();
        for (r, (cond, k, rl)) in kernels[a].iter().enumerate() {
            if model.actions[a].rules[r].possible != through_possible || !cond.get(s) {
                continue;
            }
            k.successors(s, |t| space.get(t), &mut scratch, &mut |t| {
                out.push((t, qi.label_states(model, rl, s, t)))
            });
        }
        let race = out.iter().any(|&(t, l)| {
            model.decode(t, &mut to_digits);
            let crosses = (0..digits.len()).any(|k| real[k] && digits[k] != to_digits[k]);
            // A firm outcome that meets the `until` is what the behaviour is for; an outcome the
            // rules do not count on is no purpose, even where it meets it.
            if !crosses || (!through_possible && b.until.eval(&to_digits)) || !unsolved.get(t) {
                return false;
            }
            let Some(next) = behaviour(t) else { return false };
            let a2 = next.action.idx();
            if a2 == a {
                return false;
            }
            let mut back = false;
            for (cond, k, rl) in &kernels[a2] {
                if back || !cond.get(t) {
                    continue;
                }
                k.successors(t, |u| space.get(u), &mut scratch, &mut |u| {
                    if u == s {
                        let l2 = qi.label_states(model, rl, t, s);
                        back |= (l.dec | l2.dec) & !(l.inc | l2.inc) == 0;
                    }
                });
            }
            back
        });
        if race {
            races.push(s);
        }
    }
    races
}

/// The network's labelled loop over `unsolved`: each state runs the action of its firing behaviour.
fn loop_graph(
    model: &Model,
    qi: &QuantityIndex,
    ran: &Ran,
    space: &Bitset,
    unsolved: &Bitset,
    firing: &[u16],
) -> LabelledGraph {
    LabelledGraph::build(
        model,
        qi,
        unsolved,
        |t| space.get(t),
        |s| {
            let b = firing[s as usize] as usize;
            ran.behaviours.get(b).map(|b| b.action.idx())
        },
    )
}

/// Whether SIEVE breaks every cycle of the network's loop over its *firm* outcomes alone (`None`
/// when the spec has no `possible` rule). Then every run in which `possible` outcomes happen only
/// finitely often reaches the goal: after the last one the run follows firm outcomes, every state
/// of the loop has one (a state without is stuck, which the verdict rules out), and SIEVE proves
/// that no run of them avoids the goal for ever. `Some(false)` says that the cycles SIEVE cannot
/// break are not all owed to `possible` outcomes.
fn firm_terminating(
    model: &Model,
    qi: &QuantityIndex,
    ran: &Ran,
    space: &Bitset,
    unsolved: &Bitset,
    firing: &[u16],
) -> Option<bool> {
    if !model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible)) {
        return None;
    }
    let mut firm = model.clone();
    for a in &mut firm.actions {
        a.rules.retain(|r| !r.possible);
    }
    let g = loop_graph(&firm, qi, ran, space, unsolved, firing);
    Some(matches!(sieve(&g), Termination::Terminates(_)))
}

/// What [`unbroken`] counts.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Unbroken {
    /// States in cycles SIEVE cannot break.
    pub n_states: u64,
    /// The states (valuations, ascending) on idle cycles of at most [`IDLE_CYCLE_MAX_LEN`] steps
    /// ([`idle_cycle_nodes`]).
    #[serde(skip)]
    pub idle: Vec<u64>,
    /// How many they are.
    pub n_idle: u64,
    /// Whether the idle-cycle search finished within its step budget.
    pub idle_complete: bool,
    /// Those states described as formulas (at most a few; filled in by the verifier).
    pub idle_where: Vec<String>,
    /// The states (valuations, ascending) where the network waits on a race ([`race_states`]),
    /// how many, and where (filled in by the verifier).
    #[serde(skip)]
    pub races: Vec<u64>,
    pub n_races: u64,
    pub races_where: Vec<String>,
    /// The states that wait on a race only through a `possible` outcome, how many, and where.
    #[serde(skip)]
    pub possible_races: Vec<u64>,
    pub n_possible_races: u64,
    pub possible_races_where: Vec<String>,
    /// Whether SIEVE breaks every cycle over the firm outcomes alone ([`firm_terminating`]); `None`
    /// when the spec has no `possible` rule.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firm_terminating: Option<bool>,
}

/// How many states of a network's labelled loop lie in cycles SIEVE cannot break (0: the loop
/// terminates), and which lie on idle cycles. It tells a network that relies on fairness in a few
/// states from one that relies on it nearly everywhere, and names the short cycles a deterministic
/// plant can repeat for ever.
pub fn unbroken(g: &LabelledGraph) -> Unbroken {
    let (idle, complete) = idle_cycle_nodes(g, IDLE_CYCLE_MAX_LEN);
    Unbroken {
        n_states: residual(g).len() as u64,
        n_idle: idle.len() as u64,
        idle: idle.iter().map(|&v| g.nodes[v as usize]).collect(),
        idle_complete: complete,
        idle_where: Vec::new(),
        races: Vec::new(),
        n_races: 0,
        races_where: Vec::new(),
        possible_races: Vec::new(),
        n_possible_races: 0,
        possible_races_where: Vec::new(),
        firm_terminating: None,
    }
}

/// For unit tests: a spec's model, space, quantities and labelled rows over its non-goal states.
#[cfg(test)]
pub(crate) fn labelled_rows(name: &str, text: &str) -> (Model, Bitset, QuantityIndex, ActionLabels) {
    let m = crate::spec::check_text(name, text, &crate::spec::CheckOptions::default())
        .model
        .expect("checks");
    let space = m.space_set();
    let mut live = space.clone();
    live.and_not_with(&m.eval_set(&m.goal));
    let qi = QuantityIndex::new(&m).unwrap();
    let labels = ActionLabels::build(&m, &qi, &live, |t| space.get(t));
    (m, space, qi, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lamp blinks while a distance `d` stays (`wait`), swings down and up again (`swing`), or
    /// shrinks each time (`step`).
    const SWING: &str = "spec swing
sensor d: real >= 0
sensor lamp: bool
goal d = 0
action wait {
  when d > 0 & !lamp then lamp, keep d
  when d > 0 & lamp then !lamp, keep d
}
action swing {
  when d > 0 & !lamp then lamp, dec d
  when d > 0 & lamp then !lamp, inc d
}
action step {
  when d > 0 & !lamp then lamp, dec d
  when d > 0 & lamp then !lamp, dec d
  when d > 0 then d = 0
}
";

    /// The loop over the two non-goal states when both run `action`: its idle nodes with cycles
    /// of at most `max_len` steps.
    fn idle_under(action: &str, max_len: usize) -> Vec<u32> {
        let (m, _, _, labels) = labelled_rows("swing.bnet", SWING);
        assert_eq!(labels.nodes().len(), 2);
        let a = m.action_by_name(action).unwrap().idx();
        let (idle, complete) = idle_cycle_nodes(&labels.graph(|_| Some(a)), max_len);
        assert!(complete);
        idle
    }

    #[test]
    fn a_cycle_that_changes_nothing_for_good_is_idle_and_one_that_shrinks_a_distance_is_not() {
        assert_eq!(idle_under("wait", IDLE_CYCLE_MAX_LEN), vec![0, 1]);
        // Down and up again: SIEVE cannot break it either, and it can come back to where it was.
        assert_eq!(idle_under("swing", IDLE_CYCLE_MAX_LEN), vec![0, 1]);
        assert_eq!(idle_under("step", IDLE_CYCLE_MAX_LEN), Vec::<u32>::new());
        // The blinking takes two steps: no cycle of one.
        assert_eq!(idle_under("wait", 1), Vec::<u32>::new());
    }
}
