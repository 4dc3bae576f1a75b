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
use crate::model::{ActionId, Model, Origin};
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
        .map(|r| {
            format!(
                "when {} then {}",
                model.formula_text(&r.cond),
                model.rule_effects_text(r)
            )
        })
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

    /// Stops, relearns where the robot stands, recompiles, and says what
    /// to run next.
    fn adapt(&mut self, cx: &mut Context<'_>, a: ActionId, ev: &Event) -> Decision {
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
        if let Some(d) = self.swap_repair(cx, a, ev, rules_before.clone()) {
            return d;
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
            ruled_out: Vec::new(),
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

/// Relearns `targets` by local exploration on `plant` (the mission's
/// transitions of each since its first contradiction, in `history`, come
/// first), and returns the model with their new rules and the number of
/// samples used. `tick` counts the exploration's ticks.
/// Transitions of the alarmed action a swap needs at least, and the share of them its own rules
/// must fail to predict: a fault that makes one action run another's motion contradicts nearly
/// every transition, where a flaky action (a pick-up that fails half the time) does not.
pub const SWAP_MIN_SAMPLES: usize = 2;
pub const SWAP_MIN_CONTRADICTED: f64 = 0.8;

impl Adapter {
    /// The repair "action `a` runs another action's motion": when every change `a` made since its
    /// first contradiction is one exactly one other (non-designer) action `b`'s rules predict, and
    /// most are ones `a`'s own rules do not, the two actions' rules are swapped and the network
    /// relabelled (what ran `a` runs `b`, and the other way round); the relabelled network is
    /// verified against the swapped model, with no exploration and no compile.
    fn swap_repair(
        &mut self,
        cx: &mut Context<'_>,
        a: ActionId,
        ev: &Event,
        rules_before: Vec<String>,
    ) -> Option<Decision> {
        let model = cx.model;
        let started = Instant::now();
        let space = model.space_set();
        let changes: Vec<&Sample> = self.history.get(&a)?.iter().filter(|s| s.from != s.to).collect();
        if changes.len() < SWAP_MIN_SAMPLES {
            return None;
        }
        let predicts = |b: ActionId, s: &Sample| {
            model
                .action_successors(b, s.from, |t| space.get(t))
                .binary_search(&s.to)
                .is_ok()
        };
        let contradicted = changes.iter().filter(|s| !predicts(a, s)).count();
        if (contradicted as f64) < SWAP_MIN_CONTRADICTED * changes.len() as f64 {
            return None;
        }
        let mut fitting: Vec<ActionId> = Vec::new();
        let mut ruled_out: Vec<String> = Vec::new();
        for b in (0..model.actions.len()).map(|i| ActionId(i as u32)) {
            if b == a || self.is_designer(model, b) {
                continue;
            }
            match changes.iter().find(|s| !predicts(b, s)) {
                None => fitting.push(b),
                Some(s) => ruled_out.push(format!(
                    "{} runs {}'s motion: ruled out by {} -> {}",
                    model.action(a).name,
                    model.action(b).name,
                    model.state_text(s.from),
                    model.state_text(s.to)
                )),
            }
        }
        // Two or more fit: the data cannot tell them apart; relearning decides.
        let [b] = fitting[..] else { return None };
        let mut swapped = model.clone();
        let rules_a = std::mem::take(&mut swapped.actions[a.idx()].rules);
        let rules_b = std::mem::replace(&mut swapped.actions[b.idx()].rules, rules_a);
        swapped.actions[a.idx()].rules = rules_b;
        let mut ran = cx.ran.clone();
        let (name_a, name_b) = (model.action(a).name.clone(), model.action(b).name.clone());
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
        let report = verify::verify(&swapped, &ran, &VerifyOptions::default()).ok()?;
        if !report.verdict.is_pass() {
            return None;
        }
        let repair = format!(
            "{name_a} runs {name_b}'s motion: their rules swapped, the network relabelled (all {} changes since the first contradiction fit {name_b}'s rules and no other action's; {contradicted} contradict {name_a}'s)",
            changes.len()
        );
        self.log.push(Adaptation {
            tick: cx.tick,
            action: format!("{name_a}, {name_b}"),
            contradiction: format!("{} -> {}", model.state_text(ev.from), model.state_text(ev.to)),
            rules_before,
            rules_after: rules_of(&swapped, &[a, b]),
            samples: changes.len() as u64,
            exploration_ticks: 0,
            compile_ms: started.elapsed().as_secs_f64() * 1000.0,
            reused_network: false,
            verdict: Some(report.verdict),
            note: None,
            repair: Some(repair),
            ruled_out,
        });
        self.contradictions.clear();
        self.history.clear();
        self.model = Some(swapped.clone());
        Some(Decision::Switch {
            model: Box::new(swapped),
            ran: Some(ran),
        })
    }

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

    /// The lift's `up` and `down` swap after the first tick: the network
    /// (up until floor 3) goes down and then stalls at floor 0; the rover
    /// relearns `up` exactly (it now does what `down` did), finds no network
    /// with the old `down`, relearns every action where it stands, and reaches
    /// the goal with `down`.
    #[test]
    fn an_action_that_changes_mid_run_is_relearned_exactly_and_the_goal_is_reached() {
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
        assert!(!r.adaptations.is_empty());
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
