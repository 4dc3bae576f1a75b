//! A learning session, as `ranc learn` runs it on any plant: explore, learn
//! the actions declared without rules, write the completed spec, read it
//! back, and (when asked) score it on held-out transitions and draw the
//! learning curve. The CLI only parses arguments and prints.

use super::explore::{self, ExploreOptions};
use super::gate::{self, GateOptions, GateReport};
use super::invariants::{learn_invariants, InvariantTuning, LearnedInvariant};
use super::render::{self, CurvePoint};
use super::{Accuracy, LearnError, LearnedAction, Sample, Tuning};
use crate::exec::Explorable;
use crate::model::{ActionId, Model};
use crate::spec::{self, CheckOptions};
use std::time::Instant;

/// What to learn from how much data; each with its default and range.
#[derive(Clone, Debug)]
pub struct LearnOptions {
    /// Transitions to record in exploration, over all actions. Default
    /// 40 000 ([`explore::DEFAULT_SAMPLES`]); range 1 up.
    pub samples: u64,
    /// Seeds the start states and the choice of actions. Default 1.
    pub seed: u64,
    /// How the learned spec names its origin in its header comment
    /// (default: `ranc learn`).
    pub command: String,
    /// The name the learned spec is checked under (its output file).
    pub file_name: String,
    /// What was explored, for the header (default `plant`; the CLI says
    /// `rover simulator`).
    pub plant_name: String,
    pub tuning: Tuning,
    /// Invariants learned from the recorded states and written into the spec, with these
    /// thresholds (`None`: none). Default on: with rules widened only where there is evidence,
    /// the rover's invariant `obj_dist = 0 => obj_heading = 0` gives a network of 25 behaviours
    /// instead of 63 at the same success (docs/learning.md).
    pub invariants: Option<InvariantTuning>,
    /// Rounds of on-policy data after the first learning: compile what was learned, run it on
    /// missions with random actions mixed in, add those samples, learn again. Default 3; range 0
    /// up.
    pub rounds: u32,
    /// Each round's missions and their random actions ([`explore::OnPolicyOptions`]).
    pub on_policy: explore::OnPolicyOptions,
    /// Each round's probes ([`explore::probe`]): before its missions, the (state, action) pairs
    /// where the gate's compile could not build a terminating policy are tried from starts the
    /// plant is put in, where the data has too few samples of them.
    pub probe: explore::ProbeOptions,
    /// The validation gate after each round and at the end (`None`: no gate, no rounds).
    pub gate: Option<GateOptions>,
    /// The success rate below which the learned spec fails the gate. Default 0.95.
    pub min_success: f64,
    /// When no round passes the gate (or, with [`SecondTryWhen::NotTerminating`], none passes with
    /// a `terminating` network and no livelocked mission), the session runs again from the same
    /// exploration with this tuning (its own rounds and gates), and the better kept round of the two
    /// is kept ([`better_round`]): model selection by the held-out gate. Default
    /// [`Tuning::stricter`]; `None`: no second try.
    pub second_try: Option<Tuning>,
    /// When the second try runs. Default [`SecondTryWhen::Failed`].
    pub second_try_when: SecondTryWhen,
}

/// When [`LearnOptions::second_try`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SecondTryWhen {
    /// No round passes the gate.
    Failed,
    /// No round passes the gate with a `terminating` network: on 20 seeds of
    /// specs/learn/rover-all.bnet, 13 `terminating` instead of 11, at about twice the learning time
    /// for the 10 seeds whose first session is `fair` (docs/learning.md, session 23).
    NotTerminating,
}

/// The first on-policy mission: far from the gate's held-out missions (from
/// [`gate::GATE_FIRST_MISSION`] on) and from the worlds `ranc simulate` runs by default, so that no
/// world the gate or a user's test runs was explored.
pub const ON_POLICY_FIRST_MISSION: u64 = 1_000_000_000;

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        LearnOptions {
            samples: explore::DEFAULT_SAMPLES,
            seed: 1,
            command: "ranc learn".into(),
            file_name: "learned.bnet".into(),
            plant_name: "plant".into(),
            tuning: Tuning::default(),
            invariants: Some(InvariantTuning::default()),
            rounds: 3,
            on_policy: explore::OnPolicyOptions::default(),
            probe: explore::ProbeOptions::default(),
            gate: Some(GateOptions::default()),
            min_success: 0.95,
            second_try: Some(Tuning::stricter()),
            second_try_when: SecondTryWhen::Failed,
        }
    }
}

/// One round of learning: the data it learned from and what its network did at the gate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Round {
    pub samples: u64,
    /// Of `samples`, those the probes before this round recorded ([`explore::probe`]), the
    /// (state, action) pairs they were for, and the pairs the plant could not be put in.
    pub probes: Probes,
    pub gate: GateReport,
    /// The spec this round learned, as it would be written (`ranc learn --round-specs`).
    #[serde(skip)]
    pub text: String,
}

/// What one round's probes did ([`explore::probe`]).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Probes {
    pub samples: u64,
    pub pairs: u64,
    pub unplaced: u64,
}

/// A finished session.
pub struct Session {
    /// The exploration data, in order.
    pub samples: Vec<Sample>,
    pub learned: Vec<LearnedAction>,
    /// The invariants learned from the recorded states (written into the spec).
    pub invariants: Vec<LearnedInvariant>,
    /// The completed spec, as text, and the model read back from it.
    pub text: String,
    pub model: Model,
    pub explore_seconds: f64,
    pub learn_seconds: f64,
    /// The actions learned.
    pub targets: Vec<ActionId>,
    /// Each round's gate, the first after the random exploration (the closed-loop learning
    /// curve); empty without a gate.
    pub rounds: Vec<Round>,
    /// The round whose rules were kept (the first with the best success at the gate).
    pub kept_round: usize,
    /// The kept spec's network (as the gate compiled it), if one compiled.
    pub ran: Option<crate::ran::Ran>,
    /// Where a second session ran ([`LearnOptions::second_try`]): the other session's rounds, and
    /// whether the second's kept round was the better one (the session's own rounds are then the
    /// second's).
    pub second_try: Option<SecondTry>,
    /// How many of `samples` (the first ones) the random exploration recorded.
    pub n_explored: usize,
}

impl Session {
    /// The kept round's gate, if one ran.
    pub fn gate(&self) -> Option<&GateReport> {
        self.rounds.get(self.kept_round).map(|r| &r.gate)
    }
}

/// The actions a spec leaves to learning: those declared without rules.
pub fn targets(model: &Model) -> Vec<ActionId> {
    (0..model.actions.len())
        .map(|i| ActionId(i as u32))
        .filter(|&a| model.action(a).to_learn)
        .collect()
}

/// Where a second try ran ([`LearnOptions::second_try`]): the rounds of the session not kept (the
/// first when the second is taken, else the second), and its kept round.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SecondTry {
    pub other_rounds: Vec<Round>,
    pub other_kept_round: usize,
    /// The second session's kept round did better at the gate, and is the one written.
    pub taken: bool,
}

/// Learns the actions `model` leaves to learning, as [`LearnOptions`] say: one session, and where no
/// round of it passes the gate (or none with a `terminating` network: [`SecondTryWhen`]), a second
/// with [`LearnOptions::second_try`]'s tuning from the same exploration, the better kept.
pub fn learn_spec(
    model: &Model,
    text: &str,
    plant: &dyn Explorable,
    opts: &LearnOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Session, LearnError> {
    let first = learn_session(model, text, plant, opts, progress, None)?;
    let (Some(first_gate), Some(tuning)) = (first.gate(), &opts.second_try) else {
        return Ok(first);
    };
    // `better_round` keeps the second only where its gate ranks higher.
    let good_enough = match opts.second_try_when {
        SecondTryWhen::Failed => first_gate.passed(opts.min_success),
        SecondTryWhen::NotTerminating => first_gate.passed(opts.min_success) && terminating_at(first_gate),
    };
    if good_enough {
        return Ok(first);
    }
    let again = LearnOptions {
        tuning: tuning.clone(),
        ..opts.clone()
    };
    // The exploration is the same (the same seed): the second session starts from its samples.
    let explored = first.samples[..first.n_explored].to_vec();
    let mut second = learn_session(model, text, plant, &again, progress, Some((first_gate, explored)))?;
    let taken = second
        .gate()
        .is_some_and(|g| better_round(g, first_gate, opts.min_success));
    let kept = if taken {
        second.explore_seconds += first.explore_seconds;
        second.learn_seconds += first.learn_seconds;
        second.second_try = Some(SecondTry {
            other_rounds: first.rounds.clone(),
            other_kept_round: first.kept_round,
            taken: true,
        });
        second
    } else {
        let mut first = first;
        first.explore_seconds += second.explore_seconds;
        first.learn_seconds += second.learn_seconds;
        first.second_try = Some(SecondTry {
            other_rounds: std::mem::take(&mut second.rounds),
            other_kept_round: second.kept_round,
            taken: false,
        });
        first
    };
    Ok(kept)
}

/// One session: explores `plant` (or takes `first`'s exploration samples), learns, runs the rounds
/// and gates with `opts.tuning`, and returns the completed spec read back; the spec text `text` is
/// the input the learned rules are written into. `first` is the kept round's gate of a first
/// session and its exploration, when this one is the second try (the header says so).
fn learn_session(
    model: &Model,
    text: &str,
    plant: &dyn Explorable,
    opts: &LearnOptions,
    progress: &(dyn Fn(u64) + Sync),
    first: Option<(&GateReport, Vec<Sample>)>,
) -> Result<Session, LearnError> {
    let targets = targets(model);
    if targets.is_empty() {
        return Err(LearnError::NothingToLearn);
    }
    if opts.samples == 0 {
        return Err(LearnError::NoSamples);
    }
    let started = Instant::now();
    let eopts = ExploreOptions {
        samples: opts.samples,
        seed: opts.seed,
        ..Default::default()
    };
    let (first, explored) = match first {
        Some((g, samples)) => (Some(g), Some(samples)),
        None => (None, None),
    };
    let mut samples = match explored {
        Some(samples) => samples,
        None => explore::explore(model, plant, &eopts, progress)?,
    };
    let n_explored = samples.len();
    let mut explore_seconds = started.elapsed().as_secs_f64();
    let mut learn_seconds = 0.0;
    let mut rounds: Vec<Round> = Vec::new();
    // The round kept: the first with the best success at the gate (without a gate, the only one).
    let mut kept: Option<Kept> = None;
    let mut last_ran: Option<crate::ran::Ran>;
    let mut r = 0;
    // The probes before the next round.
    let mut probes = Probes::default();
    loop {
        let t0 = Instant::now();
        let (_, learned) = super::learn(model, &samples, None, &opts.tuning);
        let invariants = opts
            .invariants
            .as_ref()
            .map(|t| learn_invariants(model, &samples, t))
            .unwrap_or_default();
        let header = header_text(opts, samples.len(), None);
        let text = render::learned_spec(model, text, &learned, &header) + &render::invariants_text(model, &invariants);
        let learned_model = check_learned(opts, &text)?;
        learn_seconds += t0.elapsed().as_secs_f64();
        let this = Kept {
            round: rounds.len(),
            n_samples: samples.len(),
            learned,
            invariants,
            model: learned_model,
            ran: None,
        };
        let Some(g) = &opts.gate else {
            kept = Some(this);
            break;
        };
        let (report, network) = gate::validate(&this.model, plant, g);
        let better = kept
            .as_ref()
            .is_none_or(|k| better_round(&report, &rounds[k.round].gate, opts.min_success));
        rounds.push(Round {
            samples: samples.len() as u64,
            probes: std::mem::take(&mut probes),
            gate: report,
            text: text.clone(),
        });
        last_ran = network;
        let round_model = this.model.clone();
        if better {
            kept = Some(Kept {
                ran: last_ran.clone(),
                ..this
            });
        }
        if r == opts.rounds {
            break;
        }
        let Some(net) = &last_ran else { break };
        let t1 = Instant::now();
        // Probes where the layers could not decide a terminating policy: what the data says too
        // little about there is what the proof needs.
        let report = &rounds.last().expect("pushed above").gate;
        let (probed, n_pairs, unplaced) = explore::probe(
            &round_model,
            plant,
            &report.undecided,
            &explore::Tried::of(&samples, &targets),
            &opts.probe,
            (opts.seed, u64::from(r)),
        );
        probes = Probes {
            samples: probed.len() as u64,
            pairs: n_pairs as u64,
            unplaced: unplaced as u64,
        };
        samples.extend(probed);
        // The next round's data: missions run by this round's network.
        let on = explore::OnPolicyOptions {
            first_mission: ON_POLICY_FIRST_MISSION + u64::from(r) * opts.on_policy.missions,
            seed: opts.seed,
            ..opts.on_policy.clone()
        };
        let tried = explore::Tried::of(&samples, &targets);
        samples.extend(explore::explore_on_policy(
            &round_model,
            net,
            plant,
            &on,
            Some(&tried),
            &|_| {},
        ));
        explore_seconds += t1.elapsed().as_secs_f64();
        r += 1;
    }
    let k = kept.expect("one round at least");
    let gate = (!rounds.is_empty()).then(|| {
        let g = &rounds[k.round].gate;
        (g, g.passed(opts.min_success), opts.min_success)
    });
    // The header says where the kept rules come from and what the gate saw, a failure as a failure.
    let mut header = header_text(
        opts,
        k.n_samples,
        gate.map(|(g, p, m)| (g, p, m, k.round, rounds.len())),
    );
    if let Some(f) = first {
        header.push_str(&format!(
            "\nSecond try: no round of a first session passed the gate{} (its best: {}); these rules were learned again, from the same exploration, with firm rules' unsupported corners left out too (docs/learning.md).",
            if opts.second_try_when == SecondTryWhen::NotTerminating { " with a terminating network" } else { "" },
            f.line()
        ));
    }
    let out_text =
        render::learned_spec(model, text, &k.learned, &header) + &render::invariants_text(model, &k.invariants);
    let learned_model = check_learned(opts, &out_text)?;
    Ok(Session {
        samples,
        learned: k.learned,
        invariants: k.invariants,
        text: out_text,
        model: learned_model,
        explore_seconds,
        learn_seconds,
        targets,
        kept_round: k.round,
        rounds,
        ran: k.ran,
        second_try: None,
        n_explored,
    })
}

/// Whether a round whose gate saw `new` is better than the one kept so far (`old`): one that passes
/// the gate first, then one whose network verifies `terminating` (or `strong`), then the higher
/// success rate. A terminating network that passes is what the learner is for, and success a few
/// missions above it in a `fair` one comes from missions that no proof covers. A terminating
/// network whose missions livelocked is not counted as one: a proof that every run ends, met by a
/// run that does not, shows the rules wrong where it went round.
pub fn better_round(new: &GateReport, old: &GateReport, min_success: f64) -> bool {
    let rank = |g: &GateReport| (g.passed(min_success), terminating_at(g), g.success_rate);
    rank(new) > rank(old)
}

/// Whether the gate's network verifies `terminating` (or `strong`) and none of its missions
/// livelocked (see [`better_round`]).
fn terminating_at(g: &GateReport) -> bool {
    matches!(g.verdict.as_str(), "strong" | "terminating") && g.livelocks == 0
}

/// A round's result, while the rounds run.
struct Kept {
    round: usize,
    n_samples: usize,
    learned: Vec<LearnedAction>,
    invariants: Vec<LearnedInvariant>,
    model: Model,
    ran: Option<crate::ran::Ran>,
}

/// The learned spec's header: where its data comes from and, once the gate ran, what it saw.
fn header_text(opts: &LearnOptions, n_samples: usize, gate: Option<(&GateReport, bool, f64, usize, usize)>) -> String {
    let mut h = format!(
        "Learned by `{}`: {} transitions recorded in the {}.\nEvery rule of a learned action below says how many recorded transitions support it.",
        opts.command, n_samples, opts.plant_name,
    );
    if let Some((g, passed, min, round, n_rounds)) = gate {
        let verdict = if passed {
            "passed".to_string()
        } else {
            format!("FAILED (below {:.0}% success)", 100.0 * min)
        };
        let which = if round == 0 {
            "the rules learned from random exploration".to_string()
        } else {
            format!("the rules of round {round}")
        };
        let ran = match n_rounds - 1 {
            0 => "no round of on-policy missions ran".to_string(),
            1 => "after 1 round of on-policy missions".to_string(),
            k => format!("after {k} rounds of on-policy missions"),
        };
        h.push_str(&format!(
            "\nKept: {which}, the best at the validation gate ({ran}; the gate runs held-out missions no round explored).\nValidation gate {verdict}: {}.",
            g.line()
        ));
        if g.partial {
            // `ranc compile` without `--partial` refuses such a spec (it says from which states
            // no policy works); the header says how to get the gate's network back.
            h.push_str(
                "\nThe gate's network is partial (some states have no policy in these rules): `ranc compile --partial` gives it.",
            );
        }
        if let (false, Some(l)) = (passed, &g.most_frequent_loop) {
            h.push_str(&format!("\nAt the gate, {}.", l.line()));
        }
        if let Some(l) = &g.unbroken_loop {
            // The acceptance asks `terminating`: say what stops it, not only that it is `fair`.
            h.push_str(&format!("\nThe gate's network is {}.", l.line()));
        }
    }
    h
}

/// The learned spec must check as it is: re-read it like a user would.
fn check_learned(opts: &LearnOptions, text: &str) -> Result<Model, LearnError> {
    let checked = spec::check_text(&opts.file_name, text, &CheckOptions::default());
    match checked.model.clone().filter(|_| !checked.has_errors()) {
        Some(m) => Ok(m),
        None => Err(LearnError::LearnedSpecInvalid {
            text: text.to_string(),
            errors: checked.diags.iter().filter(|d| d.is_error()).cloned().collect(),
        }),
    }
}

/// Held-out transitions for a session: a quarter of its budget (at least
/// one), from another seed.
pub fn held_out(
    model: &Model,
    plant: &dyn Explorable,
    opts: &LearnOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<Sample>, u64), LearnError> {
    let eopts = ExploreOptions {
        samples: (opts.samples / 4).max(1),
        seed: opts.seed ^ 0x00c0_ffee_0000_0000,
        ..Default::default()
    };
    Ok((explore::explore(model, plant, &eopts, progress)?, eopts.seed))
}

/// The score of `m` on held-out transitions of `targets` (actions of
/// `model`, matched to `m`'s by name): per action, and in all.
pub fn score(model: &Model, targets: &[ActionId], m: &Model, held: &[Sample]) -> (Vec<(String, Accuracy)>, Accuracy) {
    let mut total = Accuracy::default();
    let mut per = Vec::new();
    for &a in targets {
        let name = &model.action(a).name;
        let Some(b) = m.action_by_name(name) else { continue };
        let mapped: Vec<Sample> = held
            .iter()
            .filter(|s| s.action == a)
            .map(|s| Sample { action: b, ..*s })
            .collect();
        let acc = super::accuracy(m, b, &mapped);
        total.add(&acc);
        per.push((name.clone(), acc));
    }
    (per, total)
}

/// The learning curve: the session's data cut to budgets halving from the
/// full one (at least 100 samples, at most 8 points), each learned anew and
/// scored on `held`.
pub fn curve(model: &Model, session: &Session, held: &[Sample], tuning: &Tuning) -> Vec<CurvePoint> {
    let mut budget = session.samples.len() as u64;
    let mut budgets = Vec::new();
    while budget >= 100 && budgets.len() < 8 {
        budgets.push(budget);
        budget /= 2;
    }
    budgets.reverse();
    budgets
        .iter()
        .map(|&n| {
            let (m, _) = super::learn(model, &session.samples[..n as usize], None, tuning);
            let (_, acc) = score(model, &session.targets, &m, held);
            CurvePoint {
                samples: n,
                recall: acc.recall(),
                precision: acc.precision(),
            }
        })
        .collect()
}

/// Two specs over the same sensors (names, types, order): the condition
/// for scoring one on the other's data.
pub fn same_sensors(a: &Model, b: &Model) -> Result<(), LearnError> {
    let names = |m: &Model| -> Vec<(String, String)> {
        m.sensors
            .iter()
            .map(|s| (s.name.clone(), s.domain.type_text()))
            .collect()
    };
    if names(a) == names(b) {
        Ok(())
    } else {
        Err(LearnError::DifferentSensors)
    }
}

#[cfg(test)]
mod header_tests {
    use super::*;

    /// Passing comes first, then `terminating`, then success; equal rounds keep the first.
    #[test]
    fn a_terminating_round_that_passes_beats_a_fair_one_with_more_success() {
        let gate = |verdict: &str, successes: u64| GateReport {
            verdict: verdict.into(),
            missions: 200,
            successes,
            success_rate: successes as f64 / 200.0,
            ..Default::default()
        };
        let (fair_99, term_96, term_90, fair_96) = (
            gate("fair", 198),
            gate("terminating", 192),
            gate("terminating", 180),
            gate("fair", 192),
        );
        assert!(better_round(&term_96, &fair_99, 0.95));
        assert!(!better_round(&fair_99, &term_96, 0.95));
        assert!(
            !better_round(&term_90, &fair_99, 0.95),
            "failing the gate is worse whatever the verdict"
        );
        assert!(better_round(&fair_99, &fair_96, 0.95));
        assert!(!better_round(&fair_96, &fair_96.clone(), 0.95));
        assert!(better_round(&gate("strong", 192), &fair_99, 0.95));
        let livelocked = GateReport {
            livelocks: 4,
            ..gate("terminating", 196)
        };
        assert!(
            better_round(&fair_99, &livelocked, 0.95),
            "a terminating network whose missions livelocked counts as fair"
        );
    }

    #[test]
    fn a_partial_gate_network_says_how_to_compile_it_again() {
        let opts = LearnOptions::default();
        let mut g = GateReport {
            verdict: "fair".into(),
            behaviours: 12,
            missions: 200,
            successes: 198,
            success_rate: 0.99,
            ..Default::default()
        };
        let whole = header_text(&opts, 10, Some((&g, true, 0.95, 0, 4)));
        assert!(!whole.contains("partial"), "{whole}");
        g.partial = true;
        let partial = header_text(&opts, 10, Some((&g, true, 0.95, 0, 4)));
        assert!(partial.contains("network: 12 behaviours, fair (partial)."), "{partial}");
        assert!(
            partial.contains("The gate's network is partial (some states have no policy in these rules): `ranc compile --partial` gives it."),
            "{partial}"
        );
    }
}
