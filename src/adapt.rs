//! Run-time adaptation (the paper's third enhancement): when the monitor
//! finds an action's outcomes inconsistent with its rules, the rover stops,
//! relearns that action by local exploration, recompiles, verifies, and
//! resumes with the new network.
//!
//! An alarm needs `alarm_after` contradictions of the same action since its
//! last relearning (default 2): the rover simulator shows about one
//! unpredicted transition per thousand fault-free missions (two sensors
//! crossing their thresholds inside one sub-step), so a single odd reading
//! is noise, while a changed action contradicts its rules again within a few
//! uses.

use crate::compile::{self, CompileOptions, Failure};
use crate::exec::{self, Context, Decision, Event, Plant, Run, Supervisor};
use crate::learn::{self, Sample, Tuning};
use crate::model::{ActionId, Effect, Formula, Model, Origin, Rule, SensorId, ValueSet};
use crate::ran::Ran;
use crate::rng::Rng;
use crate::verify::{self, Verdict, VerifyOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Options of adaptation; each with its default and range.
#[derive(Clone, Debug)]
pub struct AdaptOptions {
    /// Contradictions of one action that raise the alarm. Default 2;
    /// range 1 up.
    pub alarm_after: u32,
    /// Tries of the action in local exploration. Default 80; range 1 up.
    pub explore_samples: u64,
    /// Transitions of the action kept from the mission since its first
    /// contradiction. Default 400.
    pub history: usize,
    /// Ticks an explored action is held without change. Default 300 for
    /// motions, 5 for actions that act at once.
    pub hold_ticks: u32,
    pub hold_ticks_instant: u32,
    /// Ticks an action may run without any change, where its rules predict
    /// one, before that counts as a contradiction. Default 600 (twice the
    /// longest a turn or a drive to a threshold takes in the simulator).
    pub stall_ticks: u64,
    /// Ticks each other action is held between two tries of the action
    /// being relearned (or until it changes the state). Default 20.
    pub nudge_ticks: u32,
    /// The designer's higher-level actions: never relearned, and their
    /// contradictions (a plan that cannot be made) raise no alarm. Default
    /// none; the rover's are `sim::DESIGNER_ACTIONS` (`write_obstacle`,
    /// `plan_path`, as in the paper). Which actions act at once (held
    /// `hold_ticks_instant`) the plant says ([`Plant::is_instant`]).
    pub designer_actions: Vec<String>,
    /// Adaptations per run at most. Default 4.
    pub max_adaptations: u32,
    pub seed: u64,
    pub compile: CompileOptions,
}

impl Default for AdaptOptions {
    fn default() -> AdaptOptions {
        AdaptOptions {
            alarm_after: 2,
            explore_samples: 80,
            history: 400,
            hold_ticks: 300,
            hold_ticks_instant: 5,
            nudge_ticks: 20,
            stall_ticks: 600,
            designer_actions: Vec::new(),
            max_adaptations: 4,
            seed: 1,
            compile: adapt_compile_options(),
        }
    }
}

/// Wall-clock budget of one recompile during adaptation, in seconds. The node budgets below end the
/// rover's recompiles well before it; the deadline bounds a mutated or unlucky model whose nodes are
/// expensive (a result cut by it depends on the machine's speed, and the adaptation log says so by its
/// stop reason).
pub const ADAPT_COMPILE_SECONDS: u64 = 10;

/// The compiler's budget when adapting: the mission waits for it, so the
/// first phase stops at 40 000 nodes (the rover needs 123) or after
/// [`ADAPT_COMPILE_SECONDS`], and takes the best network found, verified as always.
pub fn adapt_compile_options() -> CompileOptions {
    let mut o = CompileOptions::default();
    o.search.max_nodes = 40_000;
    o.search.max_second_phase_nodes = 5_000;
    o.search.time_limit = Some(std::time::Duration::from_secs(ADAPT_COMPILE_SECONDS));
    o
}

/// The rules of `old` that `samples` do not refute: a rule is refuted when
/// at least `min_evidence` samples come from states where it predicts
/// something and none shows its outcome. What the new data does not speak
/// about is kept (a pick-up that failed twice has not been seen to succeed
/// yet, but that does not make success impossible).
pub fn unrefuted(
    model: &Model,
    old: &[crate::model::Rule],
    samples: &[Sample],
    min_evidence: f64,
) -> Vec<crate::model::Rule> {
    let space = model.space_set();
    let mut digits = Vec::new();
    old.iter()
        .filter(|r| {
            let (mut relevant, mut hits) = (0u64, 0u64);
            for s in samples {
                model.decode(s.from, &mut digits);
                if !r.cond.eval(&digits) {
                    continue;
                }
                let mut out = Vec::new();
                model.rule_successors(r, s.from, |t| space.get(t), &mut out);
                if out.is_empty() {
                    continue;
                }
                relevant += 1;
                hits += u64::from(out.contains(&s.to));
            }
            (relevant as f64) < min_evidence || hits > 0
        })
        .cloned()
        .collect()
}

/// One adaptation, for the log.
#[derive(Clone, Debug, Serialize)]
pub struct Adaptation {
    /// The tick of the alarm.
    pub tick: u64,
    pub action: String,
    /// The transition that raised the alarm, and the rules it contradicts.
    pub contradiction: String,
    pub rules_before: Vec<String>,
    pub rules_after: Vec<String>,
    /// Transitions of the action learned from (mission and exploration).
    pub samples: u64,
    /// Ticks spent exploring.
    pub exploration_ticks: u64,
    pub compile_ms: f64,
    /// The old network still verified against the new rules and was kept.
    pub reused_network: bool,
    /// The new network's verdict, when there is one.
    pub verdict: Option<Verdict>,
    /// Why there is no new network (the old one was kept, or the robot
    /// stopped), in the compiler's words; or the repair that was made.
    pub note: Option<String>,
    /// The repair of the model, when one fitted and no relearning was needed (for example
    /// `turn_right and turn_left swapped`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub repair: Option<String>,
    /// The repairs considered and ruled out, each with the transition that ruled it out
    /// (`move_forward: ruled out by ... -> ...`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ruled_out: Vec<String>,
    /// CPU time of the whole adaptation on the mission's thread (repair, probes, exploration of the
    /// simulated plant, compile), in ms; `None` where the platform cannot tell.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu_ms: Option<f64>,
}

/// The CPU time the calling thread has used, in ms (Unix; `None` elsewhere). Missions run in
/// parallel, so the process's time would mix them.
fn thread_cpu_ms() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `clock_gettime` writes only into the `timespec` it is given.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
        (rc == 0).then(|| t.tv_sec as f64 * 1000.0 + t.tv_nsec as f64 / 1e6)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

impl Adaptation {
    /// The verdict, or why there is none.
    pub fn outcome_text(&self) -> String {
        match (&self.verdict, &self.note) {
            (Some(v), _) => v.as_str().to_string(),
            (None, Some(n)) => n.clone(),
            (None, None) => "none".to_string(),
        }
    }
}

pub struct AdaptiveRun {
    pub run: Run,
    pub adaptations: Vec<Adaptation>,
    /// The model and network in use at the end.
    pub model: Model,
    pub ran: Ran,
}

/// A compile result: the network, whether the old one was reused.
pub struct Recompiled {
    pub ran: Ran,
    pub reused: bool,
    pub verdict: Verdict,
}

/// Recompiles after rules changed, reusing the old network when it still
/// verifies against the new model (a verification costs milliseconds, a
/// compile of the rover 0.03 to 0.1 s); else compiles from scratch.
pub fn recompile(model: &Model, old: &Ran, opts: &CompileOptions) -> Result<Recompiled, Failure> {
    if let Ok(report) = verify::verify(model, old, &VerifyOptions::default()) {
        if report.verdict.is_pass() {
            return Ok(Recompiled {
                ran: old.clone(),
                reused: true,
                verdict: report.verdict,
            });
        }
    }
    let c = compile::compile(model, opts)?;
    Ok(Recompiled {
        verdict: c.report.verdict,
        ran: c.ran,
        reused: false,
    })
}

fn rules_text(model: &Model, a: ActionId) -> Vec<String> {
    model
        .action(a)
        .rules
        .iter()
        .filter(|r| r.origin == Origin::Action)
        .map(|r| model.rule_text(r))
        .collect()
}

/// The rules of each target, as `action: when ... then ...` lines.
fn rules_of(model: &Model, targets: &[ActionId]) -> Vec<String> {
    targets
        .iter()
        .flat_map(|&t| rules_text(model, t).into_iter().map(move |r| (t, r)))
        .map(|(t, r)| format!("{}: {r}", model.action(t).name))
        .collect()
}

/// Run-time adaptation as a supervisor of the executor's one loop
/// ([`exec::run_supervised`]): it counts contradictions per action, keeps
/// each action's transitions since its first contradiction, and on an alarm
/// relearns, recompiles and switches the network, or stops the robot.
pub struct Adapter {
    opts: AdaptOptions,
    contradictions: BTreeMap<ActionId, u32>,
    history: BTreeMap<ActionId, Vec<Sample>>,
    rng: Rng,
    /// The adaptations so far.
    pub log: Vec<Adaptation>,
    /// The model the last adaptation produced (also when it gave up).
    pub model: Option<Model>,
}

impl Adapter {
    pub fn new(opts: &AdaptOptions) -> Adapter {
        Adapter {
            opts: opts.clone(),
            contradictions: BTreeMap::new(),
            history: BTreeMap::new(),
            rng: Rng::new(opts.seed ^ 0xada9),
            log: Vec::new(),
            model: None,
        }
    }

    fn is_designer(&self, model: &Model, a: ActionId) -> bool {
        self.opts.designer_actions.contains(&model.action(a).name)
    }

    /// Counts a contradiction of `a`; whether it raises the alarm.
    fn contradicted(&mut self, a: ActionId) -> bool {
        let n = self.contradictions.entry(a).or_insert(0);
        *n += 1;
        *n >= self.opts.alarm_after && (self.log.len() as u32) < self.opts.max_adaptations
    }

    /// Stops, repairs or relearns where the robot stands, and says what to run next; the
    /// adaptation's log entry gets the CPU time it took.
    fn adapt(&mut self, cx: &mut Context<'_>, a: ActionId, ev: &Event) -> Decision {
        let (cpu0, n_logged) = (thread_cpu_ms(), self.log.len());
        let decision = self.repair_or_relearn(cx, a, ev);
        if let (Some(t0), Some(t1), true) = (cpu0, thread_cpu_ms(), self.log.len() > n_logged) {
            if let Some(event) = self.log.last_mut() {
                event.cpu_ms = Some(t1 - t0);
            }
        }
        decision
    }

    /// Tries the repairs, cheapest first (a swap, added rules), then relearns where the robot
    /// stands and recompiles.
    fn repair_or_relearn(&mut self, cx: &mut Context<'_>, a: ActionId, ev: &Event) -> Decision {
        let model = cx.model;
        // The alarmed action, and every other action contradicted since the
        // last adaptation (a fault seldom touches one action alone: a
        // reversed drive reverses both turns).
        let mut targets = vec![a];
        targets.extend(
            self.contradictions
                .iter()
                .filter(|(b, n)| **b != a && **n > 0)
                .map(|(b, _)| *b),
        );
        let rules_before = rules_of(model, &targets);
        let t0 = cx.tick;
        // Repair before relearning: the transitions fit another action's rules.
        let mut ruled_out = match self.swap_repair(cx, a, ev, rules_before.clone()) {
            Ok(d) => return d,
            Err(ruled_out) => ruled_out,
        };
        // Next: the outcomes seen are new ones, and the old rules still hold elsewhere.
        match self.add_rule_repair(cx, a, ev, rules_before.clone()) {
            Ok(d) => {
                if let Some(event) = self.log.last_mut() {
                    event.ruled_out = ruled_out;
                }
                return d;
            }
            Err(Some(why)) => ruled_out.push(why),
            Err(None) => {}
        }
        let (mut new_model, mut n_samples) = self.relearn(cx, &targets);
        let started_compile = Instant::now();
        let mut result = recompile(&new_model, cx.ran, &self.opts.compile);
        let mut compile_ms = started_compile.elapsed().as_secs_f64() * 1000.0;
        // Before concluding that no network exists, relearn every action
        // where the robot stands: the ones the network never used may have
        // changed too.
        if matches!(result, Err(Failure::NoPolicy { .. })) {
            targets = (0..model.actions.len())
                .map(|i| ActionId(i as u32))
                .filter(|&b| !self.is_designer(model, b))
                .collect();
            let (m, n) = self.relearn(cx, &targets);
            new_model = m;
            n_samples += n;
            let started_compile = Instant::now();
            result = recompile(&new_model, cx.ran, &self.opts.compile);
            compile_ms += started_compile.elapsed().as_secs_f64() * 1000.0;
        }
        let mut event = Adaptation {
            tick: t0,
            action: targets
                .iter()
                .map(|&t| model.action(t).name.clone())
                .collect::<Vec<_>>()
                .join(", "),
            contradiction: format!("{} -> {}", model.state_text(ev.from), model.state_text(ev.to)),
            rules_before,
            rules_after: rules_of(&new_model, &targets),
            samples: n_samples,
            exploration_ticks: cx.tick - t0,
            compile_ms,
            reused_network: false,
            verdict: None,
            note: None,
            repair: None,
            ruled_out,
            cpu_ms: None,
        };
        self.contradictions.clear();
        self.history.clear();
        let decision = match result {
            Ok(r) => {
                event.reused_network = r.reused;
                event.verdict = Some(r.verdict);
                Decision::Switch {
                    model: Box::new(new_model.clone()),
                    ran: Some(r.ran),
                }
            }
            // A budget, not the world: keep the old network, with the new
            // rules, and let more data try again later.
            Err(f) if !matches!(f, Failure::NoPolicy { .. }) => {
                event.note = Some(format!("kept the old network: {}", f.one_line()));
                Decision::Switch {
                    model: Box::new(new_model.clone()),
                    ran: None,
                }
            }
            Err(f) => {
                let why = f.one_line();
                event.note = Some(why.clone());
                Decision::Stop(why)
            }
        };
        self.log.push(event);
        self.model = Some(new_model);
        decision
    }
}

impl Supervisor for Adapter {
    fn stall_ticks(&self, model: &Model, action: ActionId) -> Option<u64> {
        (!self.is_designer(model, action)).then_some(self.opts.stall_ticks)
    }

    fn on_transition(&mut self, cx: &mut Context<'_>, ev: &Event) -> Decision {
        let a = ev.action;
        let contradicted = ev.unpredicted && !self.is_designer(cx.model, a);
        let first = self.contradictions.get(&a).copied().unwrap_or(0) == 0;
        let h = self.history.entry(a).or_default();
        // What the action did before its first contradiction is what may
        // have changed: relearning starts from there.
        if contradicted && first {
            h.clear();
        }
        h.push(Sample::new(a, ev.from, ev.to));
        if h.len() > self.opts.history {
            h.remove(0);
        }
        if contradicted && self.contradicted(a) {
            return self.adapt(cx, a, ev);
        }
        Decision::Continue
    }

    /// The action runs and runs, and nothing changes, where the rules say
    /// something must: that contradicts them too.
    fn on_stall(&mut self, cx: &mut Context<'_>, ev: &Event) -> Decision {
        let a = ev.action;
        if self.contradictions.get(&a).copied().unwrap_or(0) == 0 {
            self.history.entry(a).or_default().clear();
        }
        if self.contradicted(a) {
            return self.adapt(cx, a, ev);
        }
        Decision::Continue
    }
}

/// Runs `ran` on `plant` like [`exec::run`], adapting on alarms.
pub fn run_adaptive(
    model: &Model,
    ran: &Ran,
    plant: &mut dyn Plant,
    max_ticks: u64,
    opts: &AdaptOptions,
    keep_trace: bool,
) -> AdaptiveRun {
    let mut adapter = Adapter::new(opts);
    let s = exec::run_supervised(model, ran, plant, max_ticks, keep_trace, Some(&mut adapter));
    AdaptiveRun {
        model: adapter.model.unwrap_or(s.model),
        run: s.run,
        adaptations: adapter.log,
        ran: s.ran,
    }
}

/// Transitions of the alarmed action that its rules fail to predict, at least, before a swap is
/// considered (a stall that raised the alarm counts as one); and the share of the transitions since
/// the first contradiction that must contradict them for a swap taken without a probe: a fault that
/// makes one action run another's motion contradicts nearly every transition, where a flaky action
/// (a pick-up that fails half the time) does not. Below that share only a probe can confirm a swap.
pub const SWAP_MIN_SAMPLES: usize = 2;
pub const SWAP_MIN_CONTRADICTED: f64 = 0.8;
/// Probing actions a swap repair may try before it commits, at most: where the transitions since
/// the first contradiction cannot tell the candidates apart (another action's rules say nothing
/// where they happened), running a candidate once shows whether it now does what the alarmed
/// action's rules predict.
pub const SWAP_MAX_PROBES: usize = 3;

/// How one observed transition of the alarmed action bears on "it runs `b`'s motion".
#[derive(Clone, Copy, PartialEq, Eq)]
enum Bearing {
    /// `b`'s rules predict it.
    Fits,
    /// `b`'s rules say nothing in the state it started from.
    Silent,
    /// `b`'s rules predict something else there.
    Refutes,
}

/// A candidate of the swap repair: the other action, and how many transitions its rules predict.
struct SwapCandidate {
    b: ActionId,
    fits: usize,
    silent: usize,
}

impl Adapter {
    /// The repair "action `a` runs another action's motion, and the other runs `a`'s": the two
    /// actions' rules are swapped and the network relabelled (what ran `a` runs `b`, and the other
    /// way round); the relabelled network is verified against the swapped model, with no
    /// exploration and no compile. A candidate `b` must fit every change `a` made since its first
    /// contradiction where `b`'s rules speak, and most of the changes must contradict `a`'s own
    /// rules. When exactly one candidate predicts all of them, it is taken; otherwise (where `b`'s
    /// rules are silent, as the rover's `move_backward` is away from a contact) up to
    /// [`SWAP_MAX_PROBES`] candidates are probed: run once where the rover stands, the candidate
    /// must do what `a`'s rules predict there, magnitudes included.
    fn swap_repair(
        &mut self,
        cx: &mut Context<'_>,
        a: ActionId,
        ev: &Event,
        rules_before: Vec<String>,
    ) -> Result<Decision, Vec<String>> {
        let model = cx.model;
        let started = Instant::now();
        let t0 = cx.tick;
        let space = model.space_set();
        let mut evidence: Vec<Sample> = self
            .history
            .get(&a)
            .map(|h| h.iter().filter(|s| s.from != s.to).cloned().collect())
            .unwrap_or_default();
        // A stall is evidence too: `a` did nothing where its rules predict a change.
        if ev.from == ev.to {
            evidence.push(Sample::new(a, ev.from, ev.from));
        }
        if evidence.len() < SWAP_MIN_SAMPLES {
            return Err(Vec::new());
        }
        let bearing = |b: ActionId, s: &Sample| {
            let succ = model.action_successors(b, s.from, |t| space.get(t));
            if succ.binary_search(&s.to).is_ok() {
                Bearing::Fits
            } else if succ.is_empty() {
                Bearing::Silent
            } else {
                Bearing::Refutes
            }
        };
        let contradicted = evidence
            .iter()
            .filter(|s| s.from == s.to || bearing(a, s) != Bearing::Fits)
            .count();
        if contradicted < SWAP_MIN_SAMPLES {
            return Err(Vec::new());
        }
        // Without a probe the evidence alone must speak: most of it contradicts `a`.
        let mostly_contradicted = contradicted as f64 >= SWAP_MIN_CONTRADICTED * evidence.len() as f64;
        let (name_a, n_evidence) = (model.action(a).name.clone(), evidence.len());
        let mut candidates: Vec<SwapCandidate> = Vec::new();
        let mut ruled_out: Vec<String> = Vec::new();
        for b in (0..model.actions.len()).map(|i| ActionId(i as u32)) {
            if b == a || self.is_designer(model, b) {
                continue;
            }
            let bearings: Vec<Bearing> = evidence.iter().map(|s| bearing(b, s)).collect();
            match bearings.iter().position(|&x| x == Bearing::Refutes) {
                None => candidates.push(SwapCandidate {
                    b,
                    fits: bearings.iter().filter(|&&x| x == Bearing::Fits).count(),
                    silent: bearings.iter().filter(|&&x| x == Bearing::Silent).count(),
                }),
                Some(k) => ruled_out.push(format!(
                    "{name_a} runs {}'s motion: ruled out by {} -> {}",
                    model.action(b).name,
                    model.state_text(evidence[k].from),
                    model.state_text(evidence[k].to)
                )),
            }
        }
        // Candidates that predict more of the evidence first (the sort is stable: then by action).
        candidates.sort_by_key(|c| std::cmp::Reverse(c.fits));
        let exact: Vec<&SwapCandidate> = candidates.iter().filter(|c| c.silent == 0).collect();
        let (b, why) = if let ([only], true) = (&exact[..], mostly_contradicted) {
            let b = only.b;
            (
                b,
                format!(
                    "all {n_evidence} changes since the first contradiction fit {}'s rules and no other action's; {contradicted} contradict {name_a}'s",
                    model.action(b).name
                ),
            )
        } else {
            // Several fit, or none fits everywhere: the data cannot tell; probes may.
            let to_probe: Vec<(ActionId, usize)> = if exact.len() >= 2 {
                exact.iter().map(|c| (c.b, c.fits)).collect()
            } else {
                candidates.iter().map(|c| (c.b, c.fits)).collect()
            };
            let mut confirmed = None;
            for &(b, fits) in to_probe.iter().take(SWAP_MAX_PROBES) {
                match self.probe(cx, a, b) {
                    Ok(seen) => {
                        confirmed = Some((
                            b,
                            format!(
                                "of {n_evidence} transitions since the first contradiction {fits} fit {}'s rules and none contradicts them; a probe did what the other action's rules predict: {seen}",
                                model.action(b).name
                            ),
                        ));
                        break;
                    }
                    Err(why) => ruled_out.push(format!("{name_a} runs {}'s motion: {why}", model.action(b).name)),
                }
            }
            match confirmed {
                Some(c) => c,
                None => return Err(ruled_out),
            }
        };
        let mut swapped = model.clone();
        let rules_a = std::mem::take(&mut swapped.actions[a.idx()].rules);
        let rules_b = std::mem::replace(&mut swapped.actions[b.idx()].rules, rules_a);
        swapped.actions[a.idx()].rules = rules_b;
        let mut ran = cx.ran.clone();
        let name_b = model.action(b).name.clone();
        for beh in &mut ran.behaviours {
            let (other, from, to) = match beh.action {
                x if x == a => (b, &name_a, &name_b),
                x if x == b => (a, &name_b, &name_a),
                _ => continue,
            };
            beh.action = other;
            if let Some(rest) = beh.name.strip_prefix(from.as_str()) {
                beh.name = format!("{to}{rest}");
            }
        }
        let report = match verify::verify(&swapped, &ran, &VerifyOptions::default()) {
            Ok(report) if report.verdict.is_pass() => report,
            _ => {
                ruled_out.push(format!(
                    "{name_a} runs {name_b}'s motion: the relabelled network does not verify against the swapped rules"
                ));
                return Err(ruled_out);
            }
        };
        let repair = format!("{name_a} runs {name_b}'s motion: their rules swapped, the network relabelled ({why})");
        self.log.push(Adaptation {
            tick: t0,
            action: format!("{name_a}, {name_b}"),
            contradiction: format!("{} -> {}", model.state_text(ev.from), model.state_text(ev.to)),
            rules_before,
            rules_after: rules_of(&swapped, &[a, b]),
            samples: n_evidence as u64,
            exploration_ticks: cx.tick - t0,
            compile_ms: started.elapsed().as_secs_f64() * 1000.0,
            reused_network: false,
            verdict: Some(report.verdict),
            note: None,
            repair: Some(repair),
            ruled_out,
            cpu_ms: None,
        });
        self.contradictions.clear();
        self.history.clear();
        self.model = Some(swapped.clone());
        Ok(Decision::Switch {
            model: Box::new(swapped),
            ran: Some(ran),
        })
    }

    /// The repair "`a` has outcomes its rules lack": each outcome `a` showed since its first
    /// contradiction that no rule of it predicts becomes a rule of its own, whose condition is the
    /// least general one that covers the states it was seen from (per sensor, the values seen) and
    /// whose effect is the change seen; the old rules stay. Taken only when the alarm is not a
    /// stall (a stall says an old rule is wrong, which an added rule cannot mend) and the network,
    /// reused where it still verifies or else recompiled, passes. `Err(Some(..))` says why it was
    /// ruled out; `Err(None)`: not applicable.
    fn add_rule_repair(
        &mut self,
        cx: &mut Context<'_>,
        a: ActionId,
        ev: &Event,
        rules_before: Vec<String>,
    ) -> Result<Decision, Option<String>> {
        let model = cx.model;
        if ev.from == ev.to {
            return Err(None);
        }
        let started = Instant::now();
        let space = model.space_set();
        let unpredicted: Vec<&Sample> = self
            .history
            .get(&a)
            .map(|h| {
                h.iter()
                    .filter(|s| s.from != s.to)
                    .filter(|s| {
                        model
                            .action_successors(a, s.from, |t| space.get(t))
                            .binary_search(&s.to)
                            .is_err()
                    })
                    .collect()
            })
            .unwrap_or_default();
        if unpredicted.is_empty() {
            return Err(None);
        }
        // Group the outcomes by the change (sensor, value) they made, in the order first seen.
        let (mut from_digits, mut to_digits) = (Vec::new(), Vec::new());
        // (the change as (sensor, new value) pairs, the values seen per sensor where it started)
        type Group = (Vec<(usize, u32)>, Vec<ValueSet>);
        let mut groups: Vec<Group> = Vec::new();
        for s in &unpredicted {
            model.decode(s.from, &mut from_digits);
            model.decode(s.to, &mut to_digits);
            let change: Vec<(usize, u32)> = (0..from_digits.len())
                .filter(|&i| from_digits[i] != to_digits[i])
                .map(|i| (i, to_digits[i]))
                .collect();
            let k = match groups.iter().position(|(c, _)| *c == change) {
                Some(k) => k,
                None => {
                    let empty = model.sensors.iter().map(|x| ValueSet::empty(x.domain.size())).collect();
                    groups.push((change, empty));
                    groups.len() - 1
                }
            };
            for (i, &v) in from_digits.iter().enumerate() {
                groups[k].1[i].insert(v);
            }
        }
        let mut repaired = model.clone();
        let rules = &mut repaired.actions[a.idx()].rules;
        let first_at = rules.iter().filter(|r| r.origin == Origin::Action).count();
        let mut added = Vec::new();
        for (at, (change, seen)) in (first_at..).zip(groups) {
            let cond = Formula::and(
                seen.into_iter()
                    .enumerate()
                    .filter(|(_, vs)| !vs.is_full())
                    .map(|(i, vs)| Formula::In(SensorId(i as u32), vs))
                    .collect(),
            );
            let effects = change
                .into_iter()
                .map(|(i, v)| {
                    let mut values = ValueSet::empty(model.sensors[i].domain.size());
                    values.insert(v);
                    Effect {
                        sensor: SensorId(i as u32),
                        values,
                    }
                })
                .collect();
            let rule = Rule {
                possible: false,
                rate: None,
                ticks: None,
                cond,
                effects,
                magnitudes: Vec::new(),
                origin: Origin::Action,
                span: Default::default(),
            };
            added.push(format!(
                "when {} then {}",
                model.formula_text(&rule.cond),
                model.rule_effects_text(&rule)
            ));
            rules.insert(at, rule);
        }
        let name_a = model.action(a).name.clone();
        let r = match recompile(&repaired, cx.ran, &self.opts.compile) {
            Ok(r) if r.verdict.is_pass() => r,
            Ok(_) => {
                return Err(Some(format!(
                    "{name_a} gains {}: no passing network",
                    crate::text::count(added.len() as u64, "rule", "rules")
                )))
            }
            Err(f) => {
                let n = crate::text::count(added.len() as u64, "rule", "rules");
                return Err(Some(format!("{name_a} gains {n}: {}", f.one_line())));
            }
        };
        let repair = format!(
            "{name_a} has outcomes its rules lacked: {} added for the {} no rule predicted, the old rules kept ({}){}",
            crate::text::count(added.len() as u64, "rule", "rules"),
            crate::text::count(unpredicted.len() as u64, "transition", "transitions"),
            added.join("; "),
            if r.reused {
                "; the old network still verifies"
            } else {
                "; recompiled"
            }
        );
        self.log.push(Adaptation {
            tick: cx.tick,
            action: name_a,
            contradiction: format!("{} -> {}", model.state_text(ev.from), model.state_text(ev.to)),
            rules_before,
            rules_after: rules_of(&repaired, &[a]),
            samples: unpredicted.len() as u64,
            exploration_ticks: 0,
            compile_ms: started.elapsed().as_secs_f64() * 1000.0,
            reused_network: r.reused,
            verdict: Some(r.verdict),
            note: None,
            repair: Some(repair),
            ruled_out: Vec::new(),
            cpu_ms: None,
        });
        self.contradictions.clear();
        self.history.clear();
        self.model = Some(repaired.clone());
        Ok(Decision::Switch {
            model: Box::new(repaired),
            ran: (!r.reused).then_some(r.ran),
        })
    }

    /// Tests the swap of `a` and `b` once where the plant stands: runs `b` and checks that it does
    /// what `a`'s rules predict there, or, where they predict nothing, runs `a` and checks it against
    /// `b`'s rules (each half of the swap is a prediction). The action is held until a change, at most
    /// as long as a stall takes to be noticed; magnitude claims are checked where the plant reports
    /// readings. `Ok` has the transition seen; `Err` says why the probe rules the candidate out.
    fn probe(&self, cx: &mut Context<'_>, a: ActionId, b: ActionId) -> Result<String, String> {
        let model = cx.model;
        let space = model.space_set();
        let from = model.encode(&cx.plant.observe());
        let predicted = |x: ActionId| model.action_successors(x, from, |t| space.get(t));
        let (run, rules_of, expected) = match (predicted(a), predicted(b)) {
            (e, _) if !e.is_empty() => (b, a, e),
            (_, e) if !e.is_empty() => (a, b, e),
            _ => {
                return Err(format!(
                    "not probed: neither action's rules predict anything in {}",
                    model.state_text(from)
                ))
            }
        };
        let hold = if cx.plant.is_instant(run) {
            u64::from(self.opts.hold_ticks_instant)
        } else {
            self.opts.stall_ticks
        };
        let hold = hold.min(cx.max_ticks.saturating_sub(cx.tick)).min(u64::from(u32::MAX)) as u32;
        let start = exec::Readings::of(&*cx.plant, model);
        let (s, used) = learn::explore::sample_once(model, &mut *cx.plant, run, hold);
        cx.tick += u64::from(used);
        let seen = format!(
            "{} from {} -> {}",
            model.action(run).name,
            model.state_text(s.from),
            model.state_text(s.to)
        );
        if expected.binary_search(&s.to).is_err() {
            return Err(format!("ruled out by a probe, {seen}"));
        }
        if let (Some(start), Some(end)) = (start, exec::Readings::of(&*cx.plant, model)) {
            let mut monitor = exec::Monitor::default();
            monitor.check_magnitudes(model, &space, rules_of, (s.from, s.to), (&start, &end));
            if monitor.magnitude_contradictions > 0 {
                return Err(format!(
                    "ruled out by a probe whose readings contradict {}'s magnitude claims, {seen}",
                    model.action(rules_of).name
                ));
            }
        }
        Ok(seen)
    }

    /// Relearns `targets` by local exploration on `plant` (the mission's
    /// transitions of each since its first contradiction, in `history`, come
    /// first), and returns the model with their new rules and the number of
    /// samples used. `tick` counts the exploration's ticks.
    fn relearn(&mut self, cx: &mut Context<'_>, targets: &[ActionId]) -> (Model, u64) {
        let (model, opts, history) = (cx.model, &self.opts, &self.history);
        let mut samples: BTreeMap<ActionId, Vec<Sample>> = targets
            .iter()
            .map(|&t| (t, history.get(&t).cloned().unwrap_or_default()))
            .collect();
        let n_actions = model.actions.len() as u64;
        // Local exploration: each relearned action in turn, held until a
        // change, alternating with a random other action held only a few
        // ticks to move the state a little (so the rover stays near).
        for k in 0..2 * opts.explore_samples * targets.len() as u64 {
            let trying = k % 2 == 0;
            let act = if trying {
                targets[(k / 2) as usize % targets.len()]
            } else {
                ActionId(self.rng.below(n_actions) as u32)
            };
            let hold = if !trying {
                opts.nudge_ticks
            } else if cx.plant.is_instant(act) {
                opts.hold_ticks_instant
            } else {
                opts.hold_ticks
            };
            // Never past the run's tick budget.
            let hold = hold.min(cx.max_ticks.saturating_sub(cx.tick).min(u64::from(u32::MAX)) as u32);
            let (sample, used) = learn::explore::sample_once(model, &mut *cx.plant, act, hold);
            cx.tick += u64::from(used);
            if let Some(v) = samples.get_mut(&act) {
                v.push(sample);
            }
        }
        // Few samples: keep every rule, and ask for more evidence before
        // the data may refute a generalisation.
        // Local data is thin and from one spot: the generalisation of the learner before evidence
        // was required per value, and no magnitude claims (a claim read off a few transitions at one
        // spot would be contradicted elsewhere and raise the next alarm).
        let tuning = Tuning {
            min_support: 1,
            min_evidence: 6.0,
            evidence_per_value: false,
            min_magnitude_support: u64::MAX,
            ..Tuning::default()
        };
        let mut new_model = model.clone();
        let mut n_samples = 0;
        for &t in targets {
            let data = &samples[&t];
            n_samples += data.len() as u64;
            let designer: Vec<_> = model
                .action(t)
                .rules
                .iter()
                .filter(|r| r.origin != Origin::Action)
                .cloned()
                .collect();
            let la = learn::learn_action(model, t, data, &designer, &tuning);
            let old_rules: Vec<_> = model
                .action(t)
                .rules
                .iter()
                .filter(|r| r.origin == Origin::Action)
                .cloned()
                .collect();
            let kept = unrefuted(model, &old_rules, data, tuning.min_evidence);
            new_model = learn::with_rules(&new_model, std::slice::from_ref(&la));
            // Old rules the data does not refute stay, after the learned ones.
            let rules = &mut new_model.actions[t.idx()].rules;
            let n_learned = rules.iter().filter(|r| r.origin == Origin::Action).count();
            for (k, r) in kept.into_iter().enumerate() {
                rules.insert(n_learned + k, r);
            }
        }
        (new_model, n_samples)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::{Outcome, SpecPlant};
    use crate::spec::{check_text, CheckOptions};

    const LIFT: &str = "spec lift
sensor floor: 0..3
goal floor = 3
action up {
  when floor = 0 then floor = 1
  when floor = 1 then floor = 2
  when floor = 2 then floor = 3
}
action down {
  when floor = 3 then floor = 2
  when floor = 2 then floor = 1
  when floor = 1 then floor = 0
}
";

    /// The lift's `up` and `down` swap after the first tick: the network (up until floor 3) goes
    /// down. Both changes fit `down`'s rules and contradict `up`'s, so the rules are swapped and
    /// the network relabelled, with no exploration; the goal is reached.
    #[test]
    fn an_action_that_changes_mid_run_is_repaired_exactly_and_the_goal_is_reached() {
        let model = check_text("lift.bnet", LIFT, &CheckOptions::default()).model.unwrap();
        let up = model.action_by_name("up").unwrap();
        let down = model.action_by_name("down").unwrap();
        let ran = compile::compile(&model, &CompileOptions::default())
            .expect("the lift compiles")
            .ran;
        let space = model.space_set();
        let start = 1;
        let m = &model;
        let sp = &space;
        // After the first tick `up` and `down` swap.
        let mut plant = SpecPlant::new(&model, start, 3, 0);
        plant.misbehave = vec![
            (
                up,
                Box::new(move |s: u64| m.action_successors(down, s, |t| sp.get(t)).first().copied()),
            ),
            (
                down,
                Box::new(move |s: u64| m.action_successors(up, s, |t| sp.get(t)).first().copied()),
            ),
        ];
        plant.misbehave_from = 1;
        let r = run_adaptive(&model, &ran, &mut plant, 20_000, &AdaptOptions::default(), false);
        assert_eq!(r.run.outcome, Outcome::Success, "{:?}", r.adaptations);
        let repair = r.adaptations[0].repair.as_deref().unwrap_or_default();
        assert!(repair.contains("up runs down's motion"), "{repair}");
        assert_eq!(r.adaptations[0].exploration_ticks, 0);
        // `up` is learned exactly: in every state it now does what `down` does.
        for s in space.ones() {
            assert_eq!(
                r.model.action_successors(up, s, |t| space.get(t)),
                model.action_successors(down, s, |t| space.get(t)),
                "up in {}",
                model.state_text(s)
            );
        }
    }

    /// `up` from floor 0 now skips a floor: a new outcome, which an added rule states (its
    /// condition the floor it was seen from); the old rules stay, the old network still verifies,
    /// and nothing is explored.
    #[test]
    fn a_new_outcome_is_repaired_by_an_added_rule_without_exploring() {
        let model = check_text("lift.bnet", LIFT, &CheckOptions::default()).model.unwrap();
        let up = model.action_by_name("up").unwrap();
        let ran = compile::compile(&model, &CompileOptions::default())
            .expect("the lift compiles")
            .ran;
        let m = &model;
        let mut plant = SpecPlant::new(&model, 0, 3, 0);
        plant.misbehave = vec![(
            up,
            Box::new(move |s: u64| {
                let mut d = Vec::new();
                m.decode(s, &mut d);
                if d[0] == 0 {
                    Some(m.encode(&[2]))
                } else {
                    m.action_successors(up, s, |_| true).first().copied()
                }
            }),
        )];
        let opts = AdaptOptions {
            alarm_after: 1,
            ..AdaptOptions::default()
        };
        let r = run_adaptive(&model, &ran, &mut plant, 1_000, &opts, false);
        assert_eq!(r.run.outcome, Outcome::Success, "{:?}", r.adaptations);
        let [a] = &r.adaptations[..] else {
            panic!("{:?}", r.adaptations)
        };
        let repair = a.repair.as_deref().unwrap_or_default();
        assert!(repair.contains("when floor = 0 then floor = 2"), "{repair}");
        assert!(repair.contains("the old network still verifies"), "{repair}");
        assert_eq!(a.exploration_ticks, 0);
        // The old rules stay beside the new one.
        assert_eq!(r.model.action(up).rules.len(), model.action(up).rules.len() + 1);
    }

    #[test]
    fn one_odd_reading_does_not_raise_the_alarm() {
        let model = check_text("lift.bnet", LIFT, &CheckOptions::default()).model.unwrap();
        let up = model.action_by_name("up").unwrap();
        let ran = compile::compile(&model, &CompileOptions::default())
            .expect("the lift compiles")
            .ran;
        let m = &model;
        let mut plant = SpecPlant::new(&model, 0, 3, 0);
        // A single wrong transition: from floor 1, `up` once lands on 3.
        let once = std::cell::Cell::new(true);
        plant.misbehave = vec![(
            up,
            Box::new(move |s: u64| {
                let mut d = Vec::new();
                m.decode(s, &mut d);
                if d[0] == 1 && once.replace(false) {
                    Some(m.encode(&[3]))
                } else {
                    m.action_successors(up, s, |_| true).first().copied()
                }
            }),
        )];
        let r = run_adaptive(&model, &ran, &mut plant, 100, &AdaptOptions::default(), false);
        assert_eq!(r.run.outcome, Outcome::Success);
        assert_eq!(r.run.monitor.unpredicted.len(), 1);
        assert!(r.adaptations.is_empty());
    }

    #[test]
    fn a_fault_that_leaves_no_policy_stops_the_rover_with_the_reason() {
        let model = check_text("lift.bnet", LIFT, &CheckOptions::default()).model.unwrap();
        let up = model.action_by_name("up").unwrap();
        let ran = compile::compile(&model, &CompileOptions::default())
            .expect("the lift compiles")
            .ran;
        let mut plant = SpecPlant::new(&model, 0, 3, 0);
        // `up` now always falls back to floor 0.
        plant.misbehave = vec![(up, Box::new(|s: u64| (s != 0).then_some(0)))];
        plant.misbehave_from = 1;
        let r = run_adaptive(&model, &ran, &mut plant, 2_000, &AdaptOptions::default(), false);
        assert_eq!(r.run.outcome, Outcome::GaveUp, "{:?}", r.adaptations);
        assert!(r.run.stopped.unwrap().contains("no network exists"));
    }
}
