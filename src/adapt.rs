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
use crate::exec::{Monitor, Outcome, Plant, Run, Tick};
use crate::gen::Rng;
use crate::learn::{self, Sample, Tuning};
use crate::model::{ActionId, Model, Origin};
use crate::ran::Ran;
use crate::verify::{self, VerifyOptions};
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
    /// `write_obstacle`, `plan_path`, as in the paper.
    pub designer_actions: Vec<String>,
    /// Actions that act at once, held `hold_ticks_instant` in exploration.
    /// Default `pick_up`, `write_obstacle`, `plan_path`.
    pub instant_actions: Vec<String>,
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
            designer_actions: vec!["write_obstacle".into(), "plan_path".into()],
            instant_actions: vec!["pick_up".into(), "write_obstacle".into(), "plan_path".into()],
            max_adaptations: 4,
            seed: 1,
            compile: adapt_compile_options(),
        }
    }
}

/// The compiler's budget when adapting: the mission waits for it, so the
/// first phase stops at 40 000 nodes (the rover needs 9 065) and takes the
/// best network found, verified as always.
pub fn adapt_compile_options() -> CompileOptions {
    let mut o = CompileOptions::default();
    o.search.max_nodes = 40_000;
    o.search.max_second_phase_nodes = 5_000;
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
    /// The new network's verdict, or why there is none.
    pub verdict: String,
}

pub struct AdaptiveRun {
    pub run: Run,
    pub adaptations: Vec<Adaptation>,
    /// Why the rover stopped, when no network exists any more.
    pub gave_up: Option<String>,
    /// The model and network in use at the end.
    pub model: Model,
    pub ran: Ran,
}

/// A compile result: the network, whether the old one was reused.
pub struct Recompiled {
    pub ran: Ran,
    pub reused: bool,
    pub verdict: String,
}

/// Recompiles after rules changed, reusing the old network when it still
/// verifies against the new model (a verification costs milliseconds, a
/// compile of the rover about a second); else compiles from scratch.
pub fn recompile(model: &Model, old: &Ran, opts: &CompileOptions) -> Result<Recompiled, Failure> {
    if let Ok(report) = verify::verify(model, old, &VerifyOptions::default()) {
        if report.verdict.is_pass() {
            return Ok(Recompiled {
                ran: old.clone(),
                reused: true,
                verdict: report.verdict.as_str().to_string(),
            });
        }
    }
    let c = compile::compile(model, opts)?;
    Ok(Recompiled {
        verdict: c.report.verdict.as_str().to_string(),
        ran: c.ran,
        reused: false,
    })
}

/// The compiler's explanation of a failure, in one line.
pub fn failure_text(f: &Failure) -> String {
    match f {
        Failure::NoPolicy { n_states, region } => format!(
            "no network exists: from {n_states} states no policy keeps the goal reachable (from: {})",
            region.join("; ")
        ),
        Failure::NoNetworkInSpace { detail, .. } => format!("no network found in the search space: {detail}"),
        Failure::Stopped { reason, .. } => format!("the search stopped ({reason:?}) before any network was found"),
        Failure::Verify(r) => format!("the verifier stopped: {r:?}"),
        Failure::Unsupported(m) => m.clone(),
    }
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
                model.effects_text(&r.effects)
            )
        })
        .collect()
}

/// Runs `ran` on `plant` like [`crate::exec::run`], adapting on alarms.
pub fn run_adaptive(
    model: &Model,
    ran: &Ran,
    plant: &mut dyn Plant,
    max_ticks: u64,
    opts: &AdaptOptions,
    keep_trace: bool,
) -> AdaptiveRun {
    let mut model = model.clone();
    let mut ran = ran.clone();
    let mut space = model.space_set();
    let mut monitor = Monitor::default();
    let mut trace = Vec::new();
    let mut adaptations = Vec::new();
    let mut switches = 0;
    let mut last_behaviour: Option<usize> = None;
    let mut started: Option<(u64, ActionId)> = None;
    let mut started_tick = 0u64;
    let mut contradictions: BTreeMap<ActionId, u32> = BTreeMap::new();
    let mut history: BTreeMap<ActionId, Vec<Sample>> = BTreeMap::new();
    let mut rng = Rng::new(opts.seed ^ 0xada9);
    let mut tick = 0u64;
    let finish = |outcome, tick, switches, monitor, trace, adaptations, gave_up, model, ran| AdaptiveRun {
        run: Run {
            outcome,
            ticks: tick,
            switches,
            monitor,
            trace,
        },
        adaptations,
        gave_up,
        model,
        ran,
    };
    while tick < max_ticks {
        let digits = plant.observe();
        let state = model.encode(&digits);
        let mut alarm: Option<(ActionId, u64)> = None;
        if let Some((from, a)) = started {
            if from != state {
                let before = monitor.unpredicted.len();
                monitor.observe(&model, &space, tick, a, from, state);
                let contradicted =
                    monitor.unpredicted.len() > before && !opts.designer_actions.contains(&model.action(a).name);
                let h = history.entry(a).or_default();
                // What the action did before its first contradiction is
                // what may have changed: relearning starts from there.
                if contradicted && contradictions.get(&a).copied().unwrap_or(0) == 0 {
                    h.clear();
                }
                h.push(Sample {
                    action: a,
                    from,
                    to: state,
                });
                if h.len() > opts.history {
                    h.remove(0);
                }
                if contradicted {
                    let n = contradictions.entry(a).or_insert(0);
                    *n += 1;
                    if *n >= opts.alarm_after && (adaptations.len() as u32) < opts.max_adaptations {
                        alarm = Some((a, from));
                    }
                }
                started = None;
            } else if tick - started_tick >= opts.stall_ticks
                && !opts.designer_actions.contains(&model.action(a).name)
                && !model.action_successors(a, from, |t| space.get(t)).is_empty()
            {
                // The action runs and runs, and nothing changes, where the
                // rules say something must: that contradicts them too.
                let name = model.action(a).name.clone();
                *monitor.per_action.entry(name.clone()).or_insert(0) += 1;
                monitor.unpredicted.push(crate::exec::Unpredicted {
                    tick,
                    action: name,
                    from,
                    to: from,
                });
                if contradictions.get(&a).copied().unwrap_or(0) == 0 {
                    history.entry(a).or_default().clear();
                }
                let n = contradictions.entry(a).or_insert(0);
                *n += 1;
                if *n >= opts.alarm_after && (adaptations.len() as u32) < opts.max_adaptations {
                    alarm = Some((a, from));
                }
                started_tick = tick;
            }
        }
        if model.goal.eval(&digits) {
            if keep_trace {
                trace.push(Tick {
                    tick,
                    state,
                    behaviour: None,
                });
            }
            return finish(
                Outcome::Success,
                tick,
                switches,
                monitor,
                trace,
                adaptations,
                None,
                model,
                ran,
            );
        }
        if let Some((a, from)) = alarm {
            // Stop, relearn `a` where the rover stands, recompile.
            // The alarmed action, and every other action contradicted since
            // the last adaptation (a fault seldom touches one action alone:
            // a reversed drive reverses both turns).
            let mut targets = vec![a];
            targets.extend(
                contradictions
                    .iter()
                    .filter(|(b, n)| **b != a && **n > 0)
                    .map(|(b, _)| *b),
            );
            let rules_before: Vec<String> = targets
                .iter()
                .flat_map(|&t| rules_text(&model, t).into_iter().map(move |r| (t, r)))
                .map(|(t, r)| format!("{}: {r}", model.action(t).name))
                .collect();
            let t0 = tick;
            let (mut new_model, mut n_samples) =
                relearn(&model, plant, &targets, &history, opts, &mut rng, &mut tick, max_ticks);
            let started_compile = Instant::now();
            let mut result = recompile(&new_model, &ran, &opts.compile);
            let mut compile_ms = started_compile.elapsed().as_secs_f64() * 1000.0;
            // Before concluding that no network exists, relearn every action
            // where the rover stands: the ones the network never used may
            // have changed too.
            if matches!(result, Err(Failure::NoPolicy { .. })) {
                targets = (0..model.actions.len())
                    .map(|i| ActionId(i as u32))
                    .filter(|&b| !opts.designer_actions.contains(&model.action(b).name))
                    .collect();
                let (m, n) = relearn(&model, plant, &targets, &history, opts, &mut rng, &mut tick, max_ticks);
                new_model = m;
                n_samples += n;
                let started_compile = Instant::now();
                result = recompile(&new_model, &ran, &opts.compile);
                compile_ms += started_compile.elapsed().as_secs_f64() * 1000.0;
            }
            let mut event = Adaptation {
                tick: t0,
                action: targets
                    .iter()
                    .map(|&t| model.action(t).name.clone())
                    .collect::<Vec<_>>()
                    .join(", "),
                contradiction: format!("{} -> {}", model.state_text(from), model.state_text(state)),
                rules_before,
                rules_after: targets
                    .iter()
                    .flat_map(|&t| rules_text(&new_model, t).into_iter().map(move |r| (t, r)))
                    .map(|(t, r)| format!("{}: {r}", new_model.action(t).name))
                    .collect(),
                samples: n_samples,
                exploration_ticks: tick - t0,
                compile_ms,
                reused_network: false,
                verdict: String::new(),
            };
            match result {
                Ok(r) => {
                    event.reused_network = r.reused;
                    event.verdict = r.verdict;
                    adaptations.push(event);
                    model = new_model;
                    space = model.space_set();
                    ran = r.ran;
                    contradictions.clear();
                    history.clear();
                    started = None;
                    last_behaviour = None;
                    continue;
                }
                Err(f) if !matches!(f, Failure::NoPolicy { .. }) => {
                    // A budget, not the world: keep the old network, with
                    // the new rules, and let more data try again later.
                    event.verdict = format!("kept the old network: {}", failure_text(&f));
                    adaptations.push(event);
                    model = new_model;
                    space = model.space_set();
                    contradictions.clear();
                    history.clear();
                    started = None;
                    continue;
                }
                Err(f) => {
                    let why = failure_text(&f);
                    event.verdict = why.clone();
                    adaptations.push(event);
                    return finish(
                        Outcome::GaveUp,
                        tick,
                        switches,
                        monitor,
                        trace,
                        adaptations,
                        Some(why),
                        new_model,
                        ran,
                    );
                }
            }
        }
        let Some(b) = ran.firing(&digits) else {
            return finish(
                Outcome::Stuck,
                tick,
                switches,
                monitor,
                trace,
                adaptations,
                None,
                model,
                ran,
            );
        };
        if keep_trace {
            trace.push(Tick {
                tick,
                state,
                behaviour: Some(b),
            });
        }
        if last_behaviour.is_some_and(|l| l != b) {
            switches += 1;
        }
        last_behaviour = Some(b);
        let action = ran.behaviours[b].action;
        match started {
            Some((_, a)) if a == action => {}
            _ => {
                started = Some((state, action));
                started_tick = tick;
            }
        }
        plant.apply(action);
        tick += 1;
    }
    finish(
        Outcome::Timeout,
        max_ticks,
        switches,
        monitor,
        trace,
        adaptations,
        None,
        model,
        ran,
    )
}

/// Relearns `targets` by local exploration on `plant` (the mission's
/// transitions of each since its first contradiction, in `history`, come
/// first), and returns the model with their new rules and the number of
/// samples used. `tick` counts the exploration's ticks.
#[allow(clippy::too_many_arguments)]
fn relearn(
    model: &Model,
    plant: &mut dyn Plant,
    targets: &[ActionId],
    history: &BTreeMap<ActionId, Vec<Sample>>,
    opts: &AdaptOptions,
    rng: &mut Rng,
    tick: &mut u64,
    max_ticks: u64,
) -> (Model, u64) {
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
            ActionId(rng.below(n_actions) as u32)
        };
        let hold = if !trying {
            opts.nudge_ticks
        } else if opts.instant_actions.contains(&model.action(act).name) {
            opts.hold_ticks_instant
        } else {
            opts.hold_ticks
        };
        // Never past the run's tick budget.
        let hold = hold.min(max_ticks.saturating_sub(*tick).min(u64::from(u32::MAX)) as u32);
        let (sample, used) = learn::explore::sample_once(model, plant, act, hold);
        *tick += u64::from(used);
        if let Some(v) = samples.get_mut(&act) {
            v.push(sample);
        }
    }
    // Few samples: keep every rule, and ask for more evidence before
    // the data may refute a generalisation.
    let tuning = Tuning {
        min_support: 1,
        min_evidence: 6.0,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::SpecPlant;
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
            .ok()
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
            .ok()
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
            .ok()
            .expect("the lift compiles")
            .ran;
        let mut plant = SpecPlant::new(&model, 0, 3, 0);
        // `up` now always falls back to floor 0.
        plant.misbehave = vec![(up, Box::new(|s: u64| (s != 0).then_some(0)))];
        plant.misbehave_from = 1;
        let r = run_adaptive(&model, &ran, &mut plant, 2_000, &AdaptOptions::default(), false);
        assert_eq!(r.run.outcome, Outcome::GaveUp, "{:?}", r.adaptations);
        assert!(r.gave_up.unwrap().contains("no network exists"));
    }
}
