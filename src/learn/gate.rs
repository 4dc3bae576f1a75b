//! The validation gate and the learning rounds' compile: a learned spec is compiled as `ranc
//! compile --partial` would compile it, and its network run on held-out missions of the plant
//! (not the exploration's), so that what `ranc learn` reports is what the network does in closed
//! loop, not what the rules claim.

use crate::compile::{self, CompileOptions};
use crate::exec::{self, Explorable, Outcome, Plant};
use crate::model::Model;
use crate::ran::Ran;
use crate::rng::Rng;
use serde::Serialize;

/// The first mission of the validation gate: far from the worlds `ranc simulate` runs by default.
pub const GATE_FIRST_MISSION: u64 = 1_000_001;

/// The gate's options; each with its default and range.
#[derive(Clone, Debug)]
pub struct GateOptions {
    /// Held-out missions to run. Default 200; range 1 up.
    pub missions: u64,
    /// The first held-out mission (for the rover, the world seed, as `ranc simulate --seed`).
    /// Default [`GATE_FIRST_MISSION`]: a validation set, apart from the worlds `ranc simulate
    /// --runs` tests by default (1, 2, ...), since the learner keeps the round that does best here.
    pub first_mission: u64,
    /// The tick budget of one mission. Default 20 000.
    pub max_ticks: u64,
    /// The compile's search budgets (seconds in all, nodes per search). Defaults 20 s, 20 000 nodes.
    pub compile_seconds: f64,
    pub compile_nodes: u64,
    /// Compile with forced progress (`compile::forced`). Default on (`ranc learn
    /// --no-forced-progress`: off, the gate's networks then partial where no firm way is left).
    pub forced_progress: bool,
    /// Where the gate's compiles report their search's progress (`ranc learn` on a terminal).
    /// Default none.
    pub progress: Option<std::sync::Arc<crate::compile::search::SearchProgress>>,
}

impl Default for GateOptions {
    fn default() -> GateOptions {
        GateOptions {
            missions: 200,
            first_mission: GATE_FIRST_MISSION,
            max_ticks: 20_000,
            compile_seconds: 20.0,
            compile_nodes: 20_000,
            forced_progress: true,
            progress: None,
        }
    }
}

/// What the gate saw.
#[derive(Clone, Debug, Default, Serialize)]
pub struct GateReport {
    /// The compiled network's verdict (`strong`, `terminating`, `fair`), or why none compiled.
    pub verdict: String,
    pub behaviours: usize,
    /// The network covers only part of the states (some had no policy).
    pub partial: bool,
    pub missions: u64,
    pub successes: u64,
    pub success_rate: f64,
    pub timeouts: u64,
    pub stuck: u64,
    pub livelocks: u64,
    pub unpredicted: u64,
    pub magnitude_checked: u64,
    pub magnitude_contradictions: u64,
    /// The rule whose claims the readings contradicted most often (as `action: rule`), and how
    /// often: a claim the plant does not keep (the designer's, too) is where to look first.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub most_contradicted: Option<(String, u64)>,
    /// The loop most livelocked missions came back on ([`exec::Run::livelock_loop`]), and how
    /// many did: where the network goes round, to read beside the rules it relies on there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub most_frequent_loop: Option<LivelockLoop>,
    /// For a network that is not `terminating`: the verifier's loop that no decreasing quantity
    /// breaks (SIEVE's counterexample), what keeps the verdict at `fair`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unbroken_loop: Option<UnbrokenLoop>,
    pub compile_seconds: f64,
    pub run_seconds: f64,
    /// Where the compile's layers left states undecided on the way to a terminating network: each
    /// such state with its preferred action, in state order (the learner's probes,
    /// [`crate::learn::explore::ProbeOptions`]). Not in the report.
    #[serde(skip)]
    pub undecided: Vec<(u64, crate::model::ActionId)>,
}

/// A loop livelocked missions came back on: its steps in order (from the least state), and the
/// missions.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LivelockLoop {
    /// (behaviour, the state it fired in, as `name=value` pairs).
    pub steps: Vec<(String, String)>,
    pub missions: u64,
    /// The livelocked missions whose loop was recorded, on this loop or another.
    pub livelocked: u64,
}

impl LivelockLoop {
    /// The loop most of `runs` came back on (the first in order among equals), rendered.
    pub fn most_frequent(model: &Model, ran: &Ran, runs: &[exec::Run]) -> Option<LivelockLoop> {
        let mut counts: std::collections::BTreeMap<Vec<(u64, usize)>, u64> = Default::default();
        for r in runs.iter().filter(|r| !r.livelock_loop.is_empty()) {
            // The same loop entered at another step is the same loop: start at its least entry.
            let l = &r.livelock_loop;
            let start = (0..l.len()).min_by_key(|&k| l[k]).unwrap_or(0);
            let canonical: Vec<(u64, usize)> = l[start..].iter().chain(&l[..start]).copied().collect();
            *counts.entry(canonical).or_insert(0) += 1;
        }
        let (steps, missions) = most_often(counts.iter().map(|(l, &k)| (l, k)))?;
        Some(LivelockLoop {
            steps: steps
                .iter()
                .map(|&(state, b)| (ran.behaviours[b].name.clone(), model.state_text(state)))
                .collect(),
            missions,
            livelocked: counts.values().sum(),
        })
    }

    /// One line: the missions and the steps.
    pub fn line(&self) -> String {
        let steps: Vec<String> = self.steps.iter().map(|(b, s)| format!("{b} at {s}")).collect();
        format!(
            "{} of the {} came back on this loop of {}: {}",
            self.missions,
            crate::text::count(self.livelocked, "livelocked mission", "livelocked missions"),
            crate::text::count(self.steps.len() as u64, "step", "steps"),
            steps.join("; then ")
        )
    }
}

/// The verifier's loop that keeps a network from `terminating`: its steps, each with what its edge
/// to the next decreases and may increase.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct UnbrokenLoop {
    /// (behaviour, the state it fires in, as `name=value` pairs, the edge's `dec` / `may inc`).
    pub steps: Vec<(String, String, String)>,
    /// The states of the component SIEVE could not break.
    pub component_states: u64,
    /// Whether SIEVE breaks every cycle over the firm outcomes alone (`None`: no `possible` rule;
    /// `verify::sieve::Unbroken::firm_terminating`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firm_terminating: Option<bool>,
}

impl UnbrokenLoop {
    /// The loop of a verifier's report, when it has one (a `fair` verdict whose termination check ran).
    pub fn of_report(model: &Model, ran: &Ran, report: &crate::verify::Report) -> Option<UnbrokenLoop> {
        let cex = report
            .counterexamples
            .iter()
            .find(|c| c.kind == crate::verify::CexKind::Cycle && !c.labels.is_empty())?;
        let names = |v: &[String]| if v.is_empty() { "-".to_string() } else { v.join(" ") };
        // The walk repeats its first state at the end: each edge goes from step i to step i + 1.
        let steps = cex
            .steps
            .iter()
            .zip(&cex.labels)
            .map(|(st, l)| {
                let b = st
                    .behaviour
                    .map_or("(none)".to_string(), |b| ran.behaviours[b].name.clone());
                (
                    b,
                    model.state_text(st.state),
                    format!("dec {} / may inc {}", names(&l.dec), names(&l.inc)),
                )
            })
            .collect();
        Some(UnbrokenLoop {
            steps,
            component_states: cex.region_states,
            firm_terminating: report.unbroken.as_ref().and_then(|u| u.firm_terminating),
        })
    }

    /// One line: why the verdict is not `terminating`.
    pub fn line(&self) -> String {
        let steps: Vec<String> = self.steps.iter().map(|(b, s, l)| format!("{b} at {s} ({l})")).collect();
        let firm = match self.firm_terminating {
            Some(true) => "; over its firm outcomes alone every cycle is broken (only `possible` outcomes keep it from terminating)",
            Some(false) => "; over its firm outcomes alone some cycle is still unbroken",
            None => "",
        };
        format!(
            "not terminating: no decreasing quantity breaks this loop of {} (in a component of {}): {}{firm}",
            crate::text::count(self.steps.len() as u64, "step", "steps"),
            crate::text::count(self.component_states, "state", "states"),
            steps.join("; then ")
        )
    }
}

/// The first of the items counted most often, in the order given (a map's: deterministic).
fn most_often<K>(counted: impl Iterator<Item = (K, u64)>) -> Option<(K, u64)> {
    counted.fold(None, |best, (item, k)| match best {
        Some((_, b)) if b >= k => best,
        _ => Some((item, k)),
    })
}

impl GateReport {
    /// The gate passes when every held-out mission reached the goal share `min_success` or more.
    pub fn passed(&self, min_success: f64) -> bool {
        self.missions > 0 && self.success_rate >= min_success
    }

    /// One line for the learned spec's header and the report.
    pub fn line(&self) -> String {
        if self.missions == 0 {
            return format!("no network: {}", self.verdict);
        }
        let n = |k: u64, one: &str, many: &str| format!("{k} {}", if k == 1 { one } else { many });
        format!(
            "{} of {} held-out missions reached the goal ({:.1}%; {}, {} stuck, {}); {}, {} of {} magnitude claims contradicted{}; network: {}, {}{}",
            self.successes,
            self.missions,
            100.0 * self.success_rate,
            n(self.timeouts, "timeout", "timeouts"),
            self.stuck,
            n(self.livelocks, "livelock", "livelocks"),
            n(self.unpredicted, "unpredicted transition", "unpredicted transitions"),
            self.magnitude_contradictions,
            self.magnitude_checked,
            match &self.most_contradicted {
                Some((rule, k)) => format!(" (most often, {}: {rule})", n(*k, "time", "times")),
                None => String::new(),
            },
            n(self.behaviours as u64, "behaviour", "behaviours"),
            self.verdict,
            if self.partial { " (partial)" } else { "" }
        )
    }
}

/// The options the learner compiles with: partial (a learned model may leave states without any
/// policy: those it has no evidence for), within the gate's budgets.
pub fn compile_options(g: &GateOptions) -> CompileOptions {
    let mut o = CompileOptions {
        partial: true,
        forced_progress: g.forced_progress,
        // The rounds learn from the missions the gate's networks run, and they are sensitive to
        // which network that is: with races through `possible` outcomes repaired too, seed 20's
        // rounds never recovered from its exploration's 7.5% (best gate 92 of 200, where they
        // reached 199 without), and seeds 10 and 14 kept worse rounds (docs/learning.md, session
        // 15). `ranc compile` of the written spec repairs them.
        repair_possible_races: false,
        // A widened compile takes several times as long, once per round.
        max_literals_for_termination: 0,
        ..Default::default()
    };
    o.search.max_nodes = g.compile_nodes;
    o.search.time_limit = Some(std::time::Duration::from_secs_f64(g.compile_seconds));
    o.search.progress = g.progress.clone();
    o
}

/// Compiles `model` for the learner: the network, or why there is none.
pub fn compile_learned(model: &Model, g: &GateOptions) -> Result<compile::Compiled, String> {
    compile::compile(model, &compile_options(g)).map_err(|f| f.one_line())
}

/// Runs `ran` on the gate's held-out missions of `plant`, in parallel, joined in mission order.
pub fn run_missions(model: &Model, ran: &Ran, plant: &dyn Explorable, g: &GateOptions) -> GateReport {
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    let runs: Vec<exec::Run> = (0..g.missions)
        .into_par_iter()
        .map(|k| {
            let mission = g.first_mission.wrapping_add(k);
            let mut rng = Rng::new(mission ^ 0x6a7e);
            let mut out = None;
            plant.mission(mission, &mut rng, &mut |p: &mut dyn Plant, _| {
                out = Some(exec::run(model, ran, p, g.max_ticks, false));
            });
            out.expect("the plant ran the mission")
        })
        .collect();
    let count = |o: Outcome| runs.iter().filter(|r| r.outcome == o).count() as u64;
    let successes = count(Outcome::Success);
    let mut per_rule: std::collections::BTreeMap<&str, u64> = Default::default();
    for r in &runs {
        for (rule, k) in &r.monitor.magnitude_per_rule {
            *per_rule.entry(rule.as_str()).or_insert(0) += k;
        }
    }
    // The first of the most contradicted, in the map's (text) order: deterministic.
    let most_contradicted =
        most_often(per_rule.iter().map(|(&rule, &k)| (rule, k))).map(|(rule, k)| (rule.to_string(), k));
    GateReport {
        missions: g.missions,
        successes,
        success_rate: successes as f64 / g.missions.max(1) as f64,
        timeouts: count(Outcome::Timeout),
        stuck: count(Outcome::Stuck),
        livelocks: count(Outcome::Livelock),
        unpredicted: runs.iter().map(|r| r.monitor.unpredicted.len() as u64).sum(),
        magnitude_checked: runs.iter().map(|r| r.monitor.magnitude_checked).sum(),
        magnitude_contradictions: runs.iter().map(|r| r.monitor.magnitude_contradictions).sum(),
        most_contradicted,
        most_frequent_loop: LivelockLoop::most_frequent(model, ran, &runs),
        run_seconds: started.elapsed().as_secs_f64(),
        ..Default::default()
    }
}

/// Compiles `model` and runs the result on the held-out missions: the gate.
pub fn validate(model: &Model, plant: &dyn Explorable, g: &GateOptions) -> (GateReport, Option<Ran>) {
    let started = std::time::Instant::now();
    match compile_learned(model, g) {
        Ok(c) => {
            let compile_seconds = started.elapsed().as_secs_f64();
            let mut r = run_missions(model, &c.ran, plant, g);
            r.verdict = c.report.verdict.as_str().to_string();
            r.unbroken_loop = UnbrokenLoop::of_report(model, &c.ran, &c.report);
            r.behaviours = c.n_behaviours;
            r.partial = c.ran.domain.is_some();
            r.compile_seconds = compile_seconds;
            r.undecided = (c.termination_blockers.iter())
                .flat_map(|b| &b.undecided)
                .map(|&(s, a)| (s, crate::model::ActionId(a as u32)))
                .collect();
            (r, Some(c.ran))
        }
        Err(why) => (
            GateReport {
                verdict: why,
                compile_seconds: started.elapsed().as_secs_f64(),
                ..Default::default()
            },
            None,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loop most livelocked missions came back on, the same loop entered at another step
    /// counted as one, with its steps as behaviours and states.
    #[test]
    fn the_most_frequent_livelock_loop_is_found_whatever_step_it_was_entered_at() {
        let text = "spec t\nsensor a: bool\nsensor b: bool\ngoal a & b\n\
            action x {\n  when !a then a\n}\naction y {\n  when a then !a\n}\n";
        let model = crate::spec::check_text("t.bnet", text, &crate::spec::CheckOptions::default())
            .model
            .expect("checks");
        let behaviour = |name: &str, action: u32| crate::ran::Behaviour {
            name: name.into(),
            action: crate::model::ActionId(action),
            until: crate::model::Formula::Const(false),
            stimulus: crate::model::Formula::Const(true),
        };
        let ran = Ran {
            behaviours: vec![behaviour("x(a)", 0), behaviour("y(!a)", 1)],
            domain: None,
        };
        let (s0, s1) = (model.encode(&[0, 0]), model.encode(&[1, 0]));
        let run = |l: Vec<(u64, usize)>| exec::Run {
            outcome: Outcome::Livelock,
            ticks: 0,
            switches: 0,
            monitor: Default::default(),
            interventions: Vec::new(),
            stopped: None,
            trace: Vec::new(),
            livelock_loop: l,
        };
        let runs = vec![
            run(vec![(s1, 1), (s0, 0)]),
            run(vec![(s0, 0), (s1, 1)]),
            run(vec![(s1, 1)]),
            run(Vec::new()),
        ];
        let l = LivelockLoop::most_frequent(&model, &ran, &runs).expect("a loop");
        assert_eq!((l.missions, l.livelocked), (2, 3));
        assert_eq!(
            l.line(),
            "2 of the 3 livelocked missions came back on this loop of 2 steps: x(a) at a=false b=false; then y(!a) at a=true b=false"
        );
        assert_eq!(LivelockLoop::most_frequent(&model, &ran, &runs[3..]), None);
    }

    /// The gate's line names the rule whose claims the readings contradicted most often, so that a
    /// designer's claim the plant does not keep is seen where the learned spec is read.
    #[test]
    fn the_gate_line_names_the_most_contradicted_rule() {
        let mut r = GateReport {
            verdict: "fair".into(),
            behaviours: 3,
            missions: 10,
            livelocks: 10,
            magnitude_checked: 40,
            magnitude_contradictions: 7,
            ..Default::default()
        };
        assert!(r
            .line()
            .contains("7 of 40 magnitude claims contradicted; network: 3 behaviours"));
        r.most_contradicted = Some(("write: when !mapped then mapped, dec lessons".into(), 6));
        assert!(r
            .line()
            .contains("7 of 40 magnitude claims contradicted (most often, 6 times: write: when !mapped then mapped, dec lessons); network"));
    }
}
