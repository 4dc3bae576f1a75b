//! A learning session, as `ranc learn` runs it on any plant: explore, learn
//! the actions declared without rules, write the completed spec, read it
//! back, and (when asked) score it on held-out transitions and draw the
//! learning curve. The CLI only parses arguments and prints.

use super::explore::{self, ExploreOptions};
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
    /// thresholds. Default `None` (off): with today's rules, which may claim outcomes in states
    /// where none was seen, the rover's true invariant `obj_dist = 0 => obj_heading = 0` makes the
    /// compiled network of the learned turns and pick-up fail in every world (docs/learning.md).
    pub invariants: Option<InvariantTuning>,
}

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        LearnOptions {
            samples: explore::DEFAULT_SAMPLES,
            seed: 1,
            command: "ranc learn".into(),
            file_name: "learned.bnet".into(),
            plant_name: "plant".into(),
            tuning: Tuning::default(),
            invariants: None,
        }
    }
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
}

/// The actions a spec leaves to learning: those declared without rules.
pub fn targets(model: &Model) -> Vec<ActionId> {
    (0..model.actions.len())
        .map(|i| ActionId(i as u32))
        .filter(|&a| model.action(a).to_learn)
        .collect()
}

/// Explores `plant`, learns, and returns the completed spec read back. The
/// spec text `text` is the input the learned rules are written into.
pub fn learn_spec(
    model: &Model,
    text: &str,
    plant: &dyn Explorable,
    opts: &LearnOptions,
    progress: &(dyn Fn(u64) + Sync),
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
    let samples = explore::explore(model, plant, &eopts, progress)?;
    let explore_seconds = started.elapsed().as_secs_f64();
    let (_, learned) = super::learn(model, &samples, None, &opts.tuning);
    let learn_seconds = started.elapsed().as_secs_f64() - explore_seconds;
    let header = format!(
        "Learned by `{}`: {} transitions recorded in the {}.\nEvery rule of a learned action below says how many recorded transitions support it.",
        opts.command,
        samples.len(),
        opts.plant_name
    );
    let invariants = opts
        .invariants
        .as_ref()
        .map(|t| learn_invariants(model, &samples, t))
        .unwrap_or_default();
    let out_text = render::learned_spec(model, text, &learned, &header) + &render::invariants_text(model, &invariants);
    // The learned spec must check as it is: re-read it like a user would.
    let checked = spec::check_text(&opts.file_name, &out_text, &CheckOptions::default());
    let Some(learned_model) = checked.model.clone().filter(|_| !checked.has_errors()) else {
        let errors = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
        return Err(LearnError::LearnedSpecInvalid { text: out_text, errors });
    };
    Ok(Session {
        samples,
        learned,
        invariants,
        text: out_text,
        model: learned_model,
        explore_seconds,
        learn_seconds,
        targets,
    })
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
