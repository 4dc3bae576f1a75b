//! Learning behaviour networks from exploration (the paper's first
//! enhancement): recorded transitions are abstracted, then generalised by
//! inductive learning into the rules of the spec language.
//!
//! The data of one action is a multiset of abstract transitions
//! `(state, next)` where `next` is the first different state, or the state
//! itself when nothing changed within the time limit. Each transition is
//! first written in the paper's abstract form (its condition is the whole
//! state, its effect names the changed sensors, every other sensor is
//! `**`), then generalised greedily, one operator at a time:
//!
//! - **constraint deletion**: a sensor's test is dropped from the condition;
//! - **turning a constant into a variable**: a constant in the condition
//!   (`touch = 2`) or in an effect (`goal_heading = +`) is widened to the
//!   values the data supports (`touch in 1..4`, `goal_heading = *`), and an
//!   unchanged `**` sensor can become a variable of the effect (`= *`).
//!
//! A step is kept only while the data does not refute it (see [`Tuning`]);
//! when none can be taken, the rule is finished and the transitions it does
//! not explain seed further rules: the paper's disjunctive generalisation,
//! several disjunctive rules per action.

pub mod explore;
pub mod gate;
pub mod invariants;
pub mod render;
pub mod session;

use crate::bitset::Bitset;
use crate::exec::Readings;
use crate::model::{
    ActionId, Direction, Effect, Formula, Magnitude, Model, Origin, Quantity, QuantityIndex, Rule, RuleKernel,
    SensorId, ValueSet,
};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Why learning cannot run.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("no action to explore")]
    NoActionToExplore,
    #[error("the spec declares no action to learn")]
    NothingToLearn,
    #[error("--samples must be at least 1")]
    NoSamples,
    /// The learned spec does not check: a bug of the learner.
    #[error("internal error: the learned spec does not check; please report this")]
    LearnedSpecInvalid {
        text: String,
        errors: Vec<crate::diag::Diagnostic>,
    },
    #[error("the two specs must declare the same sensors with the same types, in the same order")]
    DifferentSensors,
}

/// One recorded transition: `to == from` when nothing changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct Sample {
    pub action: ActionId,
    pub from: u64,
    pub to: u64,
    /// Ticks the action ran (0 where unknown).
    pub ticks: u32,
    /// What the transition did to each quantity, as the plant's readings tell.
    pub progress: Progress,
    /// The episode or mission the sample was recorded in ([`NO_EPISODE`] where unknown: each such
    /// sample counts as its own world in the evidence for relying on a rule).
    pub episode: u64,
    /// The action started in the state the plant drew for the episode, before any action: a start
    /// no mission need ever produce, so its outcome is no evidence that a network can rely on it.
    pub drawn: bool,
    /// Recorded on a mission of the rounds (a network running from a user's start), not in
    /// random exploration: the evidence of what a network meets ([`Evidence::unmet_on_missions`]).
    pub mission: bool,
}

/// [`Sample::episode`] when the episode is unknown.
pub const NO_EPISODE: u64 = u64::MAX;

impl Sample {
    /// A transition without progress information (a plant without readings, or a test).
    pub fn new(action: ActionId, from: u64, to: u64) -> Sample {
        Sample {
            action,
            from,
            to,
            ticks: 0,
            progress: Progress::default(),
            episode: NO_EPISODE,
            drawn: false,
            mission: false,
        }
    }
}

/// What one transition did to the magnitude of each quantity of the spec (its numeric sensors,
/// then its measures; the positions of [`crate::model::QuantityIndex`]): one bit per quantity in at
/// most one of the three masks. A quantity in none is unknown: the plant did not report it, or
/// the change is not one a rule could state from that value class (a reading that shrinks inside
/// the zero band: the spec's `dec` from 0 is impossible).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct Progress {
    pub dec: u64,
    pub keep: u64,
    pub inc: u64,
}

impl Progress {
    /// The direction recorded for quantity position `pos`, if any.
    pub fn dir(&self, pos: usize) -> Option<Direction> {
        let b = 1u64.checked_shl(pos as u32)?;
        if self.dec & b != 0 {
            Some(Direction::Dec)
        } else if self.keep & b != 0 {
            Some(Direction::Keep)
        } else if self.inc & b != 0 {
            Some(Direction::Inc)
        } else {
            None
        }
    }

    /// The progress of a transition from `from` to `to` (digits) with the plant's readings at
    /// its start and end. A sensor's direction must be one the spec's semantics allow between the
    /// two value classes (`Domain::magnitude_successors`), else it is left unknown; a change
    /// within [`crate::exec::MAGNITUDE_TOLERANCE`] is `keep` only when the class stayed.
    pub fn of(
        model: &Model,
        index: &QuantityIndex,
        (from, to): (&[u32], &[u32]),
        (start, end): (&Readings, &Readings),
    ) -> Progress {
        let tol = crate::exec::MAGNITUDE_TOLERANCE;
        let mut p = Progress::default();
        for (pos, &q) in index.quantities.iter().enumerate() {
            let (Some(a), Some(b)) = (start.magnitude(q), end.magnitude(q)) else {
                continue;
            };
            let Some(bit) = 1u64.checked_shl(pos as u32) else {
                continue;
            };
            let dir = if (b - a).abs() <= tol {
                Direction::Keep
            } else if b < a {
                Direction::Dec
            } else {
                Direction::Inc
            };
            let allowed = match q {
                Quantity::Sensor(s) => {
                    let (f, t) = (from[s.idx()], to[s.idx()]);
                    let domain = &model.sensors[s.idx()].domain;
                    match dir {
                        Direction::Keep => f == t,
                        d => domain.magnitude_successors(f, d).contains(&t),
                    }
                }
                Quantity::Measure(_) => true,
            };
            if allowed {
                match dir {
                    Direction::Dec => p.dec |= bit,
                    Direction::Keep => p.keep |= bit,
                    Direction::Inc => p.inc |= bit,
                }
            }
        }
        p
    }
}

/// The thresholds of generalisation; each with its default and range.
#[derive(Clone, Debug)]
pub struct Tuning {
    /// A step must keep the rate at which the newly predicted outcomes are
    /// observed at least this share of the rule's rate so far. Default 0.2;
    /// range 0 (anything goes) to 1 (never lose rate).
    pub min_rate_share: f64,
    /// Evidence (samples times the rule's rate) below which the data cannot
    /// refute a step. Default 3; range 1 to 100.
    pub min_evidence: f64,
    /// A single state refutes a step when its samples times the rule's
    /// rate reach this and it never showed a newly predicted outcome.
    /// Default 10; range 1 to 100.
    pub state_evidence: f64,
    /// Rules supported by fewer samples are dropped as noise. Default 2;
    /// range 1 (keep everything) up.
    pub min_support: u64,
    /// A magnitude effect (`dec obj_dist`) is stated only when at least this many of the rule's
    /// samples showed it, and none showed otherwise. Default 5; range 1 up.
    pub min_magnitude_support: u64,
    /// A condition is widened only to values where some sampled state showed one of the rule's
    /// outcomes (a rule is never widened into a value without evidence). Default on.
    pub evidence_per_value: bool,
    /// Magnitude claims take part in generalisation (a rule's samples must agree on every claim, so
    /// rules split where the readings differ) rather than being read off each finished rule.
    /// Default off.
    pub claims_in_generalisation: bool,
    /// The measures' directions take part in generalisation (the sensors' do not, unless
    /// `claims_in_generalisation`): a rule seeded by a transition that shrank `contact_overlap` is not
    /// widened into states where the same change kept it, since a rule that names no measure says
    /// the measure stays (docs/semantics.md), and a rule over both would claim that of transitions
    /// that shrank it or, worse, grew it. Default on (off: session 15's learner).
    pub measure_claims_in_generalisation: bool,
    /// Transitions the designer's rules (events) predict are no evidence for a learned rule. Default on.
    pub designer_outcomes_apart: bool,
    /// A rule is split by the values of one sensor where the missions refute it at some values and
    /// not at others ([`split_unmet_values`]); needs `mission_evidence`. Default on.
    pub split_unmet_values: bool,
    /// A magnitude claim is dropped in generalisation only when the samples it leaves out reach this
    /// share of the rule's samples (and `min_evidence`). Default 0.1; range 0 (drop at the first
    /// exception) to 1.
    pub claim_refutation: f64,
    /// Rules whose outcomes were seen in fewer than this share of the
    /// samples where they apply are dropped: outcomes that rare depend on
    /// something the abstract state does not show (a wall behind the
    /// rover), and a network that waits for them can wait for ever.
    /// Default 0 (off: on the rover, distance-closing rules have rates of
    /// a few percent and are the ones that matter); range 0 to 1.
    pub min_rate: f64,
    /// A rule is firm (a network may rely on its outcomes) only when the lower 95% confidence
    /// bound (Wilson) of its rate, counted over distinct (episode, state) pairs from states reached
    /// by acting (not drawn starts), is at least this; otherwise it is written `possible`.
    /// Default 0.02 (0.05 until session 14: docs/learning.md); range 0 (every rule with evidence
    /// from a reached state is firm) to 1.
    pub min_firm_rate: f64,
    /// A rule is `possible`, not firm, when in more than this share of the (episode, state) pairs
    /// that could tell (and at least 3) it was tried again and again without its outcome
    /// ([`Evidence::unfair`]): fairness is refuted for it. Default 0.25; range 0 to 1 (1: off).
    pub max_unfair_share: f64,
    /// Judge a rule by the missions of the rounds where they met it often enough
    /// ([`Evidence::unmet_on_missions`], [`MIN_MISSION_PAIRS`]). Default on; off: every sample
    /// counts alike, as before.
    pub mission_evidence: bool,
    /// Write each rule's `rate K of N` and mean `ticks T` into the spec, so that the compiler's
    /// expected objective weighs outcomes by how often they were seen and counts ticks (docs/
    /// learning.md, "Rates and ticks"). Default off: measured on the rover it changed no mission
    /// and made the rounds' compiles slower.
    pub write_rates: bool,
    /// A magnitude effect is stated when the lower 95% confidence bound (Wilson) of the share of the
    /// rule's samples that showed it is at least this (and `min_magnitude_support` showed it); the
    /// samples that showed otherwise are written in the rule's comment, and the monitor reports
    /// them when they happen. Default 0.9; range 0 to 1 (1: every sample must show it, as before).
    pub claim_confidence: f64,
    /// A finished rule is split, by the values of one sensor in its condition or its effect, where
    /// the parts state magnitude effects the whole cannot (backing off a contact shrinks the
    /// overlap, backing off in free space does not): at most this many splits deep. Default 2;
    /// range 0 (off) to 4.
    pub claim_split_depth: u32,
    /// A condition is widened only where each value of a several-valued effect is borne out, at
    /// a rate near its rate in the rule so far, wherever the data is enough to tell (the test
    /// `min_rate_share` and `min_evidence` make of the rule as a whole, made of each outcome
    /// value): otherwise a rare outcome merged with a common one (a back-off that met a second
    /// contact in a corner, `touch in {0, 5}`) rides on it into every state the common one was
    /// seen in, and the compiler must count on the flip wherever the rule applies. Default on
    /// (off: session 18's learner).
    pub evidence_per_effect_value: bool,
    /// An effect is widened by one more value only when, in the states the rule covers so far, the
    /// outcomes it already predicts and the ones the value adds are each at least this share of
    /// the other (in samples): a rare outcome beside a common one keeps a rule of its own, widened
    /// only where it was seen, instead of starting as a share too small for
    /// `evidence_per_effect_value` to test. Default 0.2; range 0 (off: session 18's learner) to 1.
    pub min_merge_share: f64,
    /// Where the action's claims at a sensor's value disagree over all its states, a rule takes
    /// the claims the action's samples agree on within the rule's own condition (and that value):
    /// a drive whose first change is the goal's bearing, from states with the target dead ahead
    /// and the object not carried, states `dec obj_dist`, which the action as a whole cannot say at
    /// `obj_heading = 0` (carrying, the distance stays 0). Default on (off: session 18's learner).
    pub action_claims_within: bool,
    /// A rule that is not firm is split to leave out a corner of its condition (one value of a
    /// sensor, or one value each of two) where its samples never showed its outcome, when the
    /// chance of that, were the rule's outcomes spread over its samples at random, is below this
    /// (all of them falling outside the corner: hypergeometric). The widening was judged one
    /// sensor at a time, and a drive that reaches the lander off the band or with a stale plan,
    /// widened over both, claims it too where the plan is valid and the waypoint ahead, which the
    /// data (and the planner) rules out. The parts are judged again, each on its own evidence.
    /// Default 0.05; range 0 (off: session 22's learner) to 1.
    pub corner_chance: f64,
    /// A rule whose fairness the data refutes stays firm where its outcome came more often than
    /// every firm outcome left in the state together ([`dominant_at`]), not only where no other
    /// firm outcome is left: otherwise the action's main outcome is `possible` beside a rare firm
    /// one, and the network waits for the rare one. Default on (off: session 22's learner).
    pub unfair_needs_dominance: bool,
    /// Every value of a finished rule's condition must still show one of its outcomes, with the
    /// claims it ends with ([`drop_values_without_evidence`]); values that do not are taken out.
    /// Default on (off: session 22's learner).
    pub final_evidence_per_value: bool,
    /// Firm rules too are split to leave out corners their samples never showed them in
    /// ([`split_unsupported_corners`]); a part stays firm only if its own evidence says so.
    /// Default off: measured on 20 seeds of specs/learn/rover-all.bnet it mends one seed whose
    /// learning collapses and makes another collapse (docs/learning.md, session 23); the learner's
    /// second try ([`session::LearnOptions::second_try`]) uses it.
    pub corners_of_firm_rules: bool,
    /// A rule is split between the zero class of a real sensor and its other classes where the
    /// parts state magnitude effects the whole cannot ([`split_by_action_claims`]): a drive with
    /// the waypoint dead ahead that is written for states at the object too says nothing of the
    /// distance it shortens away from it, and SIEVE cannot break the loop it is on. Default on
    /// (off: session 23's learner).
    pub zero_class_split: bool,
    /// A rule is `possible`, not firm, where the action was seen stuck in the states it covers
    /// (no abstract change and no reading moved, within the sample's ticks) at least as often as
    /// the rule's outcome came: the semantics' "do A until a sensor changes" takes a change for
    /// granted, and a network that waits there for a rare outcome (driving on at a front contact
    /// for the rear one seen twice) waits for ever. Default on (off: session 23's learner).
    pub stuck_not_firm: bool,
    /// A rule is kept whole where its own claims, counted over the sampled states it covers, say
    /// more than the split by one sensor that the action's claims suggest
    /// ([`split_by_action_claims`]): a part of such a split may lose what the whole's samples
    /// state. Default on (off: the split whenever the action's claims add to a part).
    pub unsplit_when_it_says_more: bool,
}

impl Tuning {
    /// The default with firm rules' unsupported corners left out too ([`Tuning::corners_of_firm_rules`]):
    /// the learner's second try.
    pub fn stricter() -> Tuning {
        Tuning {
            corners_of_firm_rules: true,
            ..Tuning::default()
        }
    }
}

impl Default for Tuning {
    fn default() -> Tuning {
        Tuning {
            min_rate_share: 0.2,
            min_evidence: 3.0,
            state_evidence: 10.0,
            min_support: 2,
            min_magnitude_support: 5,
            evidence_per_value: true,
            claims_in_generalisation: false,
            measure_claims_in_generalisation: true,
            designer_outcomes_apart: true,
            split_unmet_values: true,
            claim_refutation: 1.0,
            min_rate: 0.0,
            min_firm_rate: DEFAULT_MIN_FIRM_RATE,
            write_rates: false,
            max_unfair_share: DEFAULT_MAX_UNFAIR_SHARE,
            mission_evidence: true,
            claim_confidence: 0.9,
            claim_split_depth: 2,
            evidence_per_effect_value: true,
            min_merge_share: 0.2,
            action_claims_within: true,
            corner_chance: DEFAULT_CORNER_CHANCE,
            unfair_needs_dominance: true,
            final_evidence_per_value: true,
            corners_of_firm_rules: false,
            zero_class_split: true,
            stuck_not_firm: true,
            unsplit_when_it_says_more: true,
        }
    }
}

/// How many zero classes [`split_by_action_claims`] takes apart, one within another.
const ZERO_SPLIT_DEPTH: u32 = 2;

/// The default of [`Tuning::corner_chance`].
pub const DEFAULT_CORNER_CHANCE: f64 = 0.05;

/// The default of [`Tuning::max_unfair_share`].
pub const DEFAULT_MAX_UNFAIR_SHARE: f64 = 0.25;

/// The default of [`Tuning::min_firm_rate`].
pub const DEFAULT_MIN_FIRM_RATE: f64 = 0.02;

/// The lower bound of the Wilson score interval at 95% for `hits` successes in `n` trials (0 when
/// `n` is 0): the rate the data makes likely at the least.
pub fn wilson_lower(hits: u64, n: u64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let z = 1.96f64;
    let n = n as f64;
    let p = hits as f64 / n;
    let centre = p + z * z / (2.0 * n);
    let spread = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - spread) / (1.0 + z * z / n)).max(0.0)
}

/// What the data says about relying on one rule: over distinct (episode, state) pairs from states
/// reached by acting, the pairs where the rule predicts something and those where one of its
/// outcomes was seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Evidence {
    pub pairs: u64,
    pub hits: u64,
    /// Samples from drawn starts where the rule's outcome was seen (not counted above).
    pub drawn_hits: u64,
    /// The ticks the samples that showed the outcome took, summed, and how many of them the plant
    /// timed (every sample that showed it, drawn starts included: the time is the plant's physics).
    pub hit_ticks: u64,
    pub timed_hits: u64,
    /// Pairs where the rule was tried so often that, were its outcome a matter of chance at the
    /// rule's rate per try, missing it every time would have had a chance below
    /// [`UNFAIR_MISS_CHANCE`]; and those of them where it was indeed never seen.
    pub testable: u64,
    pub refuted: u64,
    /// Of `pairs` and `hits`, those from missions of the rounds ([`Sample::mission`]).
    pub mission_pairs: u64,
    pub mission_hits: u64,
}

/// Missions must have met a rule in at least this many (mission, state) pairs before their rate
/// alone decides whether a network may rely on it ([`Evidence::unmet_on_missions`]). Default 10.
pub const MIN_MISSION_PAIRS: u64 = 10;

/// A pair (episode, state) refutes that a rule's outcome is a matter of chance when the rule was
/// tried there so often that missing it every time had a chance below this, and it was missed.
/// Default 1e-3.
pub const UNFAIR_MISS_CHANCE: f64 = 1e-3;

impl Evidence {
    /// Enough evidence to rely on the rule by its rate: a pair at least, and the lower bound of
    /// the rate at least `min_firm_rate` ([`Tuning::min_firm_rate`]).
    pub fn enough(&self, min_firm_rate: f64) -> bool {
        self.pairs > 0 && self.lower_rate() >= min_firm_rate
    }

    /// The outcome is not a matter of chance: in at least 3 pairs, and in more than `share` of the
    /// pairs that could tell, the rule was tried again and again and its outcome never came. Its
    /// chance depends on something the abstract state does not show (where a rock or the object
    /// is), so fairness, "tried often enough, it happens", does not hold for it.
    pub fn unfair(&self, share: f64) -> bool {
        self.refuted >= 3 && self.refuted as f64 > share * self.testable as f64
    }

    /// Missions met the rule in at least `MIN_MISSION_PAIRS` (mission, state) pairs, and the lower
    /// bound of its rate there is below `min_firm_rate`: exploration may show the outcome often
    /// (from a start near the lander, passing over it), but where a network meets the rule it does
    /// not come often enough to rely on.
    pub fn unmet_on_missions(&self, min_firm_rate: f64) -> bool {
        refuted_by_missions(self.mission_pairs, self.mission_hits, min_firm_rate)
    }

    /// The lower confidence bound of the rate (see [`wilson_lower`]).
    pub fn lower_rate(&self) -> f64 {
        wilson_lower(self.hits, self.pairs)
    }

    /// The mean ticks the outcome took, rounded (at least 1), where the plant timed it.
    pub fn mean_ticks(&self) -> Option<u64> {
        (self.timed_hits > 0).then(|| ((self.hit_ticks as f64 / self.timed_hits as f64).round() as u64).max(1))
    }
}

/// Whether missions that met a rule in `pairs` (mission, state) pairs and saw its outcome in `hits`
/// of them refute it: enough pairs to judge ([`MIN_MISSION_PAIRS`]), and the lower confidence
/// bound of the rate below `min_firm_rate`.
fn refuted_by_missions(pairs: u64, hits: u64, min_firm_rate: f64) -> bool {
    pairs >= MIN_MISSION_PAIRS && wilson_lower(hits, pairs) < min_firm_rate
}

/// Splits a rule by the values of one sensor where the rounds' missions met it at some values
/// often enough to judge ([`MIN_MISSION_PAIRS`] (mission, state) pairs) and saw its outcome too
/// seldom to rely on there ([`Evidence::unmet_on_missions`], value by value), while other values
/// are not so refuted: the part at those values is then judged alone (and written `possible`),
/// the rest as before. A rule of a contact clearing as the rover drives on, widened from the rear
/// sensors to a front one (where, pushing into the rock, it clears only if the rock lies at the
/// side), is refuted by the missions pushing there, and only there; judged whole, its rear
/// contacts' pairs hid that. The first sensor in order whose values split so is taken.
fn split_unmet_values(
    model: &Model,
    space: &Bitset,
    h: Hypothesis,
    samples: &[&Sample],
    sizes: &[u64],
    t: &Tuning,
) -> Vec<Hypothesis> {
    // Per (mission, state): whether the rule's outcome was seen there.
    let mut pairs: BTreeMap<(u64, u64), bool> = BTreeMap::new();
    for (k, hit) in tries_of(model, space, &h, samples, |s| s.mission && !s.drawn) {
        let smp = samples[k];
        *pairs.entry((smp.episode, smp.from)).or_insert(false) |= hit;
    }
    if (pairs.len() as u64) < MIN_MISSION_PAIRS {
        return vec![h];
    }
    let mut digits = Vec::new();
    for i in 0..h.cond.len() {
        if h.cond[i].len() < 2 {
            continue;
        }
        let mut by_value: BTreeMap<u32, (u64, u64)> = BTreeMap::new();
        for (&(_, state), &hit) in &pairs {
            model.decode(state, &mut digits);
            let c = by_value.entry(digits[i]).or_insert((0, 0));
            c.0 += 1;
            c.1 += u64::from(hit);
        }
        let unmet = |&(n, k): &(u64, u64)| refuted_by_missions(n, k, t.min_firm_rate);
        let bad: Vec<u32> = by_value.iter().filter(|(_, c)| unmet(c)).map(|(&v, _)| v).collect();
        if bad.is_empty() || bad.len() == h.cond[i].len() as usize {
            continue;
        }
        let narrowed = |at_bad: bool| {
            let mut part = h.clone();
            part.cond[i] = ValueSet::from_fn(sizes[i], |v| h.cond[i].contains(v) && bad.contains(&v) == at_bad);
            part
        };
        return vec![narrowed(false), narrowed(true)];
    }
    vec![h]
}

/// The tries of rule `h` among the `samples` that `counted` keeps: the samples from a state it covers
/// and predicts some successor in, each by its index with whether its outcome was one of the rule's.
fn tries_of(
    model: &Model,
    space: &Bitset,
    h: &Hypothesis,
    samples: &[&Sample],
    counted: impl Fn(&Sample) -> bool,
) -> Vec<(usize, bool)> {
    let rule = h.to_rule(Origin::Action);
    let kernel = RuleKernel::new(model, &rule);
    let mut scratch = Vec::new();
    let (mut digits, mut to_digits) = (Vec::new(), Vec::new());
    let mut predicts_any: BTreeMap<u64, bool> = BTreeMap::new();
    let mut out = Vec::new();
    for (k, smp) in samples.iter().enumerate().filter(|(_, smp)| counted(smp)) {
        model.decode(smp.from, &mut digits);
        if !h.covers(&digits) {
            continue;
        }
        let any = *predicts_any.entry(smp.from).or_insert_with(|| {
            let mut n = 0;
            kernel.successors(smp.from, |t| space.get(t), &mut scratch, &mut |_| n += 1);
            n > 0
        });
        if any {
            model.decode(smp.to, &mut to_digits);
            out.push((k, h.predicts(&digits, &to_digits) && h.fits(&smp.progress)));
        }
    }
    out
}

/// The evidence for rule `h` in the samples of one action.
fn evidence(model: &Model, space: &Bitset, h: &Hypothesis, samples: &[&Sample]) -> Evidence {
    // Per (episode, state): the tries, the hits, and whether the episode is a mission of the rounds
    // (their numbers never meet exploration's). An unknown episode is its own.
    let mut pairs: BTreeMap<(u64, u64, usize), (u64, u64, bool)> = BTreeMap::new();
    let mut drawn_hits = 0;
    let (mut hit_ticks, mut timed_hits) = (0u64, 0u64);
    for (k, hit) in tries_of(model, space, h, samples, |_| true) {
        let smp = samples[k];
        if hit && smp.ticks > 0 {
            hit_ticks += u64::from(smp.ticks);
            timed_hits += 1;
        }
        if smp.drawn {
            drawn_hits += u64::from(hit);
            continue;
        }
        let unit = if smp.episode == NO_EPISODE { k } else { 0 };
        let pair = pairs
            .entry((smp.episode, smp.from, unit))
            .or_insert((0, 0, smp.mission));
        pair.0 += 1;
        pair.1 += u64::from(hit);
    }
    // The rule's chance per try, were its outcome a matter of chance, and the pairs that refute it.
    let tries: u64 = pairs.values().map(|p| p.0).sum();
    let hit_tries: u64 = pairs.values().map(|p| p.1).sum();
    let per_try = if tries == 0 {
        0.0
    } else {
        hit_tries as f64 / tries as f64
    };
    let (mut testable, mut refuted) = (0, 0);
    if per_try > 0.0 {
        for &(n, hits, _) in pairs.values() {
            if (1.0 - per_try).powf(n as f64) < UNFAIR_MISS_CHANCE {
                testable += 1;
                refuted += u64::from(hits == 0);
            }
        }
    }
    Evidence {
        pairs: pairs.len() as u64,
        hits: pairs.values().filter(|p| p.1 > 0).count() as u64,
        drawn_hits,
        hit_ticks,
        timed_hits,
        testable,
        refuted,
        mission_pairs: pairs.values().filter(|p| p.2).count() as u64,
        mission_hits: pairs.values().filter(|p| p.2 && p.1 > 0).count() as u64,
    }
}

/// A rule as the learner holds it: per sensor, the condition's values and
/// the effect (`None`: the value is kept, the paper's `**`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Hypothesis {
    pub cond: Vec<ValueSet>,
    pub effect: Vec<Option<ValueSet>>,
    /// Per quantity (the positions of [`QuantityIndex`]), what every transition the rule predicts
    /// showed of its direction: `Some(Some(d))` the direction `d`, `Some(None)` that it was unknown
    /// (a reading that moved inside the zero band), `None` no claim. Claims narrow what the rule
    /// predicts: a transition that showed otherwise is not one of its outcomes. (An unknown
    /// direction is a claim too, so that a rule seeded where the readings say nothing cannot
    /// absorb transitions that do.)
    pub mags: Vec<Option<Option<Direction>>>,
}

impl Hypothesis {
    /// The paper's abstract form of one transition, without magnitude claims.
    pub fn exact(from: &[u32], to: &[u32], sizes: &[u64]) -> Hypothesis {
        Hypothesis {
            cond: from.iter().zip(sizes).map(|(&v, &n)| ValueSet::single(n, v)).collect(),
            effect: from
                .iter()
                .zip(to)
                .zip(sizes)
                .map(|((&f, &t), &n)| (f != t).then(|| ValueSet::single(n, t)))
                .collect(),
            mags: Vec::new(),
        }
    }

    /// The abstract form of one transition with the directions its readings showed for the
    /// first `n_quantities` quantities.
    pub fn exact_with(from: &[u32], to: &[u32], progress: &Progress, n_quantities: usize, sizes: &[u64]) -> Hypothesis {
        Hypothesis {
            mags: (0..n_quantities).map(|p| Some(progress.dir(p))).collect(),
            ..Hypothesis::exact(from, to, sizes)
        }
    }

    /// Whether a transition with this progress fits every magnitude claim.
    pub fn fits(&self, progress: &Progress) -> bool {
        self.mags
            .iter()
            .enumerate()
            .all(|(p, m)| m.is_none_or(|d| progress.dir(p) == d))
    }

    pub fn covers(&self, digits: &[u32]) -> bool {
        self.cond.iter().zip(digits).all(|(c, &v)| c.contains(v))
    }

    /// Whether `to` is an outcome this rule predicts from `from` (which it
    /// covers), `to != from`.
    pub fn predicts(&self, from: &[u32], to: &[u32]) -> bool {
        from != to
            && self
                .effect
                .iter()
                .zip(from.iter().zip(to))
                .all(|(e, (&f, &t))| match e {
                    None => f == t,
                    Some(vs) => vs.contains(t),
                })
    }

    /// The rule in the model's form.
    pub fn to_rule(&self, origin: Origin) -> Rule {
        let atoms: Vec<Formula> = self
            .cond
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.is_full())
            .map(|(i, c)| Formula::In(SensorId(i as u32), c.clone()))
            .collect();
        Rule {
            possible: false,
            rate: None,
            ticks: None,
            cond: Formula::and(atoms),
            effects: self
                .effect
                .iter()
                .enumerate()
                .filter_map(|(i, e)| {
                    e.as_ref().map(|vs| Effect {
                        sensor: SensorId(i as u32),
                        values: vs.clone(),
                    })
                })
                .collect(),
            magnitudes: Vec::new(),
            origin,
            span: Default::default(),
        }
    }

    /// Whether every outcome of `self` is one of `other`'s.
    fn subsumed_by(&self, other: &Hypothesis) -> bool {
        let cond = self
            .cond
            .iter()
            .zip(&other.cond)
            .all(|(a, b)| a.iter().all(|v| b.contains(v)));
        let eff = self.effect.iter().zip(&other.effect).all(|(a, b)| match (a, b) {
            (None, None) => true,
            (None, Some(b)) => b.is_full(),
            (Some(_), None) => false,
            (Some(a), Some(b)) => a.iter().all(|v| b.contains(v)),
        });
        // `other` predicts at least as much only when it claims no more.
        let claims = other
            .mags
            .iter()
            .enumerate()
            .all(|(p, m)| m.is_none() || self.mags.get(p) == Some(m));
        cond && eff && claims
    }
}

/// One learned rule with its support.
#[derive(Clone, Debug)]
pub struct LearnedRule {
    pub hyp: Hypothesis,
    /// Training samples whose outcome the rule predicts.
    pub support: u64,
    /// Training samples from states where the rule predicts something.
    pub relevant: u64,
    /// The magnitude effects the rule states, each with the samples that showed it and the rule's
    /// samples (see [`Tuning::claim_confidence`]).
    pub magnitudes: Vec<(Magnitude, u64, u64)>,
    /// The evidence for relying on the rule.
    pub evidence: Evidence,
    /// Whether a network may rely on it ([`Tuning::min_firm_rate`]); else it is `possible`.
    pub firm: bool,
    /// Written with its rate and ticks ([`Tuning::write_rates`]).
    pub rated: bool,
    /// Fairness refuted for it ([`Evidence::unfair`]): `possible` whatever its rate.
    pub unfair: bool,
    /// Missions met it often and seldom saw its outcome ([`Evidence::unmet_on_missions`]):
    /// `possible` whatever its rate in exploration.
    pub unmet: bool,
    /// Samples in the states it covers in which the action changed nothing and moved no reading
    /// (the rover pushing at a rock), when they are at least as many as its own
    /// ([`Tuning::stuck_not_firm`]): `possible` whatever its rate. `None` where it is not.
    pub stuck: Option<u64>,
}

impl LearnedRule {
    /// The rule in the model's form, magnitude effects included. A `dec`/`inc` on a sensor whose
    /// value the rule keeps comes with a value effect that keeps it nonzero (`obj_dist > 0, dec
    /// obj_dist`): the samples showed the magnitude change inside its class, never a reach of 0.
    pub fn to_rule(&self, model: &Model, origin: Origin) -> Rule {
        let mut rule = self.hyp.to_rule(origin);
        rule.possible = !self.firm;
        if self.rated {
            rule.rate = (self.support > 0 && self.support <= self.relevant).then_some((self.support, self.relevant));
            rule.ticks = self.evidence.mean_ticks();
        }
        for (m, _, _) in &self.magnitudes {
            if let (Quantity::Sensor(s), Direction::Dec | Direction::Inc) = (m.quantity, m.dir) {
                if self.hyp.effect[s.idx()].is_none() {
                    let domain = &model.sensors[s.idx()].domain;
                    let cond = &self.hyp.cond[s.idx()];
                    let values = ValueSet::from_fn(domain.size(), |v| cond.contains(v) && !domain.is_zero(v));
                    rule.effects.push(Effect { sensor: s, values });
                    rule.effects.sort_by_key(|e| e.sensor);
                }
            }
            rule.magnitudes.push(*m);
        }
        rule
    }

    /// How often the rule's outcomes were seen where it applies.
    pub fn rate(&self) -> f64 {
        ratio(self.support, self.relevant)
    }
}

/// The result for one action.
#[derive(Clone, Debug)]
pub struct LearnedAction {
    pub action: ActionId,
    pub rules: Vec<LearnedRule>,
    /// Samples of the action, in all.
    pub samples: u64,
    /// Samples in which nothing changed within the time limit.
    pub no_change: u64,
    /// Changes already predicted by the designer's rules (its events).
    pub by_designer: u64,
    /// Changes no kept rule predicts (noise below `min_support`).
    pub unexplained: u64,
}

/// The samples of one action, grouped by start state.
struct Data {
    states: Vec<StateData>,
    sizes: Vec<u64>,
}

struct StateData {
    state: u64,
    digits: Vec<u32>,
    n: u64,
    /// (next, its digits, progress, count), by next then progress; `next == state` for no change.
    outcomes: Vec<(u64, Vec<u32>, Progress, u64)>,
}

/// Samples of one action counted by (from, to, progress).
type Counts = BTreeMap<(u64, u64, Progress), u64>;

impl Data {
    fn new(model: &Model, counts: &Counts) -> Data {
        let mut states: Vec<StateData> = Vec::new();
        let mut digits = Vec::new();
        for (&(from, to, progress), &n) in counts {
            if states.last().is_none_or(|s| s.state != from) {
                model.decode(from, &mut digits);
                states.push(StateData {
                    state: from,
                    digits: digits.clone(),
                    n: 0,
                    outcomes: Vec::new(),
                });
            }
            model.decode(to, &mut digits);
            let s = states.last_mut().expect("pushed above");
            s.n += n;
            s.outcomes.push((to, digits.clone(), progress, n));
        }
        Data {
            states,
            sizes: model.sensors.iter().map(|s| s.domain.size()).collect(),
        }
    }
}

/// Per state: how many outcomes the rule predicts there (0 when it does not
/// cover the state), and how many samples showed one of them.
#[derive(Clone)]
struct Eval {
    predicted: Vec<u32>,
    hits: Vec<u64>,
    relevant: u64,
    total_hits: u64,
}

impl Eval {
    fn rate(&self) -> f64 {
        if self.relevant == 0 {
            0.0
        } else {
            self.total_hits as f64 / self.relevant as f64
        }
    }
}

fn evaluate(model: &Model, space: &Bitset, data: &Data, h: &Hypothesis) -> Eval {
    let rule = h.to_rule(Origin::Action);
    let kernel = RuleKernel::new(model, &rule);
    let mut scratch = Vec::new();
    let mut e = Eval {
        predicted: vec![0; data.states.len()],
        hits: vec![0; data.states.len()],
        relevant: 0,
        total_hits: 0,
    };
    for (k, s) in data.states.iter().enumerate() {
        if !h.covers(&s.digits) {
            continue;
        }
        let mut n = 0u32;
        kernel.successors(s.state, |t| space.get(t), &mut scratch, &mut |_| n += 1);
        if n == 0 {
            continue;
        }
        e.predicted[k] = n;
        e.relevant += s.n;
        let hits: u64 = s
            .outcomes
            .iter()
            .filter(|(_, to, p, _)| h.predicts(&s.digits, to) && h.fits(p))
            .map(|(_, _, _, c)| c)
            .sum();
        e.hits[k] = hits;
        e.total_hits += hits;
    }
    e
}

/// What one generalisation step widens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Step {
    /// The condition on this sensor: a test deleted, or one more value allowed.
    Cond(usize),
    /// This sensor's effect allows one more value.
    Effect(usize),
    /// A magnitude claim dropped.
    Claim,
}

/// What the data says about a step from `old` to `new` (a generalisation of it): `None` when it
/// refutes the step or does not support it, else the number of samples that show one of the newly
/// predicted outcomes (the step's positive evidence).
///
/// A step is taken only with evidence: every value a condition step newly allows must show one of
/// the rule's outcomes in some sampled state (a rule is never widened into a value nobody saw it
/// work in), and any other step must gain at least one sample. Against it: the states the step
/// adds predictions to are judged in groups by the value of the widened sensor, since deleting the
/// test on `touch` claims the outcome for every touch value, so each value must bear it out at a
/// rate near the rule's wherever the data is enough to tell, and a single state with many samples
/// and no new outcome refutes it.
fn judge(
    data: &Data,
    (old_h, old): (&Hypothesis, &Eval),
    (new_h, new): (&Hypothesis, &Eval),
    step: Step,
    t: &Tuning,
) -> Option<u64> {
    let rate = old.rate();
    let key = match step {
        Step::Cond(i) | Step::Effect(i) => Some(i),
        Step::Claim => None,
    };
    // Per value of the key sensor: samples, and samples with a new outcome.
    let mut groups: BTreeMap<u32, (u64, u64)> = BTreeMap::new();
    for (k, s) in data.states.iter().enumerate() {
        if new.predicted[k] <= old.predicted[k] {
            continue;
        }
        let gained = new.hits[k] - old.hits[k];
        if gained == 0 && s.n as f64 * rate >= t.state_evidence {
            return None;
        }
        if let Some(i) = key {
            let g = groups.entry(s.digits[i]).or_insert((0, 0));
            g.0 += s.n;
            g.1 += gained;
        }
    }
    for (relevant, gained) in groups.values() {
        let expected = *relevant as f64 * rate;
        if expected >= t.min_evidence && (*gained as f64) < t.min_rate_share * expected {
            return None;
        }
    }
    if let (Step::Cond(i), true) = (step, t.evidence_per_value) {
        let mut widened = new_h.cond[i].iter().filter(|&v| !old_h.cond[i].contains(v));
        if !widened.all(|v| groups.get(&v).is_some_and(|g| g.1 > 0)) {
            return None;
        }
    }
    let hits = new.total_hits - old.total_hits;
    if let Step::Effect(_) = step {
        let (small, large) = (hits.min(old.total_hits), hits.max(old.total_hits));
        if (small as f64) < t.min_merge_share * large as f64 {
            return None;
        }
    }
    if let (Step::Cond(i), true) = (step, t.evidence_per_effect_value) {
        if effect_value_refuted(data, (old_h, old), (new_h, new), i, t) {
            return None;
        }
    }
    // A claim is dropped only when the data refutes it: the samples it leaves out are many, not a
    // few odd ones (those stay unexplained, or seed rules of their own).
    if step == Step::Claim && (hits as f64) < (t.claim_refutation * old.total_hits as f64).max(t.min_evidence) {
        return None;
    }
    // Without evidence per value (the older, lenient learner), a step the data says nothing for
    // may still be taken when nothing better is left (hits 0), so that the rule grows until the
    // data can judge it; with it, never.
    (hits > 0 || !t.evidence_per_value).then_some(hits)
}

/// Whether widening the condition on sensor `i` (from `old_h` to `new_h`) claims some value of a
/// several-valued effect where the data says it does not happen: per value `v` of such an effect,
/// the share of the old rule's samples that showed `v` is its rate, and each newly allowed value of
/// sensor `i` whose samples would show `v` at least `t.min_evidence` times at that rate must show it
/// at `t.min_rate_share` of that at least.
fn effect_value_refuted(
    data: &Data,
    (old_h, old): (&Hypothesis, &Eval),
    (new_h, new): (&Hypothesis, &Eval),
    i: usize,
    t: &Tuning,
) -> bool {
    if old.relevant == 0 {
        return false;
    }
    let shown = |h: &Hypothesis, s: &StateData, e: usize, v: u32| -> u64 {
        s.outcomes
            .iter()
            .filter(|(_, to, p, _)| to[e] == v && h.predicts(&s.digits, to) && h.fits(p))
            .map(|(_, _, _, c)| c)
            .sum()
    };
    for (e, vs) in new_h.effect.iter().enumerate() {
        let Some(vs) = vs else { continue };
        if vs.len() < 2 {
            continue;
        }
        for v in vs.iter() {
            let old_v: u64 = (data.states.iter().enumerate())
                .filter(|(k, _)| old.predicted[*k] > 0)
                .map(|(_, s)| shown(old_h, s, e, v))
                .sum();
            let rate_v = old_v as f64 / old.relevant as f64;
            // Per newly allowed value of sensor `i`: samples, and samples that showed `v`.
            let mut groups: BTreeMap<u32, (u64, u64)> = BTreeMap::new();
            for (k, s) in data.states.iter().enumerate() {
                if old.predicted[k] > 0 || new.predicted[k] == 0 {
                    continue;
                }
                let g = groups.entry(s.digits[i]).or_insert((0, 0));
                g.0 += s.n;
                g.1 += shown(new_h, s, e, v);
            }
            let refuted = groups.values().any(|&(n, seen)| {
                let expected = n as f64 * rate_v;
                expected >= t.min_evidence && (seen as f64) < t.min_rate_share * expected
            });
            if refuted {
                return true;
            }
        }
    }
    false
}

/// The steps that generalise `h` by one operator.
#[allow(clippy::needless_range_loop)] // a sensor index into cond, effect and sizes
fn steps(h: &Hypothesis, sizes: &[u64]) -> Vec<(Hypothesis, Step)> {
    // An effect's values never meet the condition's values of the same
    // sensor: a rule says what changes, and an outcome that may or may not
    // change a sensor is two outcomes, each with its own evidence. (Merging
    // them lets a rare joint change ride on a common single one.)
    let changes_only = |i: usize, v: u32| h.effect[i].as_ref().is_none_or(|e| !e.contains(v));
    let mut out = Vec::new();
    for i in 0..h.cond.len() {
        if h.cond[i].is_full() {
            continue;
        }
        // Constraint deletion.
        if h.effect[i].is_none() {
            let mut cand = h.clone();
            cand.cond[i] = ValueSet::full(sizes[i]);
            out.push((cand, Step::Cond(i)));
        }
        // A constant of the condition turned into a variable over one
        // more value.
        for v in 0..sizes[i] as u32 {
            if !h.cond[i].contains(v) && changes_only(i, v) {
                let mut cand = h.clone();
                cand.cond[i].insert(v);
                out.push((cand, Step::Cond(i)));
            }
        }
    }
    // A constant of an effect turned into a variable over one more value
    // (never one the condition allows, as above). Sensors the transitions
    // did not change stay `**`: widening them would predict joint changes
    // that were never seen.
    for i in 0..h.effect.len() {
        let Some(vs) = &h.effect[i] else { continue };
        for v in 0..sizes[i] as u32 {
            if !vs.contains(v) && !h.cond[i].contains(v) {
                let mut cand = h.clone();
                let mut w = vs.clone();
                w.insert(v);
                cand.effect[i] = Some(w);
                out.push((cand, Step::Effect(i)));
            }
        }
    }
    // A magnitude claim dropped: the outcome with any direction of that quantity.
    for p in 0..h.mags.len() {
        if h.mags[p].is_some() {
            let mut cand = h.clone();
            cand.mags[p] = None;
            out.push((cand, Step::Claim));
        }
    }
    out
}

/// Generalises `h` as far as the data allows, best-supported step first, so that the steps the
/// data says most for are taken while the rule is small (and, with `evidence_per_value` off, a
/// constraint deletion the data says nothing for last, when nothing else is left).
fn generalise(model: &Model, space: &Bitset, data: &Data, mut h: Hypothesis, t: &Tuning) -> Hypothesis {
    let mut cur = evaluate(model, space, data, &h);
    loop {
        let mut best: Option<(u64, Hypothesis, Eval)> = None;
        let mut unjudged: Option<(Hypothesis, Eval)> = None;
        for (cand, step) in steps(&h, &data.sizes) {
            // The measures' claims alone (`measure_claims_in_generalisation`) are never dropped: a
            // rule over transitions that grew a measure and ones that kept it would say neither.
            if step == Step::Claim && !t.claims_in_generalisation {
                continue;
            }
            let e = evaluate(model, space, data, &cand);
            let Some(hits) = judge(data, (&h, &cur), (&cand, &e), step, t) else {
                continue;
            };
            if hits > 0 {
                if best.as_ref().is_none_or(|b| hits > b.0) {
                    best = Some((hits, cand, e));
                }
            } else if matches!(step, Step::Cond(i) if cand.cond[i].is_full()) && unjudged.is_none() {
                unjudged = Some((cand, e));
            }
        }
        match (best, unjudged) {
            (Some((_, c, e)), _) | (None, Some((c, e))) => (h, cur) = (c, e),
            (None, None) => return h,
        }
    }
}

/// Per quantity, the direction every sample `h` predicts showed (a claim), or no claim where they
/// differ or one is unknown.
fn shared_directions(data: &Data, h: &Hypothesis, n_quantities: usize) -> Vec<Option<Option<Direction>>> {
    let mut shared: Vec<Option<Option<Direction>>> = Vec::new();
    let mut first = true;
    for s in data.states.iter().filter(|s| h.covers(&s.digits)) {
        for (_, to, progress, _) in &s.outcomes {
            if !h.predicts(&s.digits, to) {
                continue;
            }
            let dirs = (0..n_quantities).map(|p| progress.dir(p));
            if first {
                shared = dirs.map(|d| d.map(Some)).collect();
                first = false;
            } else {
                for (m, d) in shared.iter_mut().zip(dirs) {
                    if *m != Some(d) {
                        *m = None;
                    }
                }
            }
        }
    }
    shared
}

/// Per quantity, the direction a rule's samples show, with tolerance: `(direction, samples that
/// showed it, samples)` where at least `t.min_magnitude_support` samples showed it, and either all
/// did or the lower confidence bound of their share reaches `t.claim_confidence` (an unknown
/// direction counts against).
type Claims = Vec<Option<(Direction, u64, u64)>>;

fn tolerant_directions(data: &Data, h: &Hypothesis, n_quantities: usize, t: &Tuning) -> Claims {
    let mut counts = vec![[0u64; 3]; n_quantities];
    let mut n = 0;
    for s in data.states.iter().filter(|s| h.covers(&s.digits)) {
        for (_, to, progress, c) in &s.outcomes {
            if !h.predicts(&s.digits, to) || !h.fits(progress) {
                continue;
            }
            n += c;
            add_directions(&mut counts, progress, *c);
        }
    }
    claims_of_counts(&counts, n, t)
}

/// Adds `c` samples with `progress` to per-quantity direction counts (dec, keep, inc).
fn add_directions(counts: &mut [[u64; 3]], progress: &Progress, c: u64) {
    for (p, slot) in counts.iter_mut().enumerate() {
        match progress.dir(p) {
            Some(Direction::Dec) => slot[0] += c,
            Some(Direction::Keep) => slot[1] += c,
            Some(Direction::Inc) => slot[2] += c,
            None => {}
        }
    }
}

/// The claims of per-quantity direction counts (dec, keep, inc) over `n` samples.
fn claims_of_counts(counts: &[[u64; 3]], n: u64, t: &Tuning) -> Claims {
    counts
        .iter()
        .map(|c| {
            let (k, &agree) = c.iter().enumerate().max_by_key(|&(k, v)| (*v, std::cmp::Reverse(k)))?;
            let dir = [Direction::Dec, Direction::Keep, Direction::Inc][k];
            // Every sample, or a share the data makes certain enough.
            let certain = agree == n || wilson_lower(agree, n) >= t.claim_confidence;
            (agree >= t.min_magnitude_support && certain).then_some((dir, agree, n))
        })
        .collect()
}

/// Whether a claim says what the value effects do not: on a sensor, only where the rule keeps a
/// real sensor's class, and for `dec`/`inc` only where its condition excludes the zero class too (a
/// reach of 0 is a decrease by itself, a change from 0 may be an increase, and an integer is
/// compared exactly); on a measure, `dec` and `inc` (a measure no rule names is kept).
fn says_more(model: &Model, h: &Hypothesis, quantity: Quantity, dir: Direction) -> bool {
    match quantity {
        Quantity::Sensor(s) => {
            let domain = &model.sensors[s.idx()].domain;
            let real = matches!(domain, crate::model::Domain::Real | crate::model::Domain::RealNonNeg);
            // `keep` holds from 0 as well; `dec`/`inc` inside a class need it nonzero.
            let nonzero = dir == Direction::Keep || h.cond[s.idx()].iter().all(|v| !domain.is_zero(v));
            real && nonzero && h.effect[s.idx()].is_none()
        }
        Quantity::Measure(_) => dir != Direction::Keep,
    }
}

/// The magnitude effects a rule states in the spec, from its claims, where they say more than its
/// value effects ([`says_more`]); none for a rule with fewer than `t.min_magnitude_support`
/// samples. Each comes with the samples that showed it and the rule's samples.
fn stated(
    model: &Model,
    index: &QuantityIndex,
    h: &Hypothesis,
    claims: &Claims,
    support: u64,
    t: &Tuning,
) -> Vec<StatedClaim> {
    if support < t.min_magnitude_support {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (pos, c) in claims.iter().enumerate() {
        let Some((dir, agree, n)) = *c else { continue };
        let quantity = index.quantities[pos];
        if says_more(model, h, quantity, dir) {
            out.push((Magnitude { quantity, dir }, agree, n));
        }
    }
    out
}

/// The measures' claims `stated` leaves out, from the rule's samples: `inc` for each measure they
/// grew, however few (a rule that names no measure says it stays, so a growth must be said: `inc`
/// narrows no successor, and it is what SIEVE must not miss), and `dec` where every one of them
/// shrank it (with `measure_claims_in_generalisation` they all moved it alike: the rule was
/// never widened over another direction, so `min_magnitude_support` is not asked of it; the
/// rule's own `min_support` is). A stated `dec` keeps its tolerance (`Tuning::claim_confidence`).
fn unstated_measure_claims(
    index: &QuantityIndex,
    data: &Data,
    h: &Hypothesis,
    stated: &[StatedClaim],
) -> Vec<StatedClaim> {
    let n_q = index.quantities.len();
    let shares = direction_shares(data, h, n_q);
    (0..n_q)
        .filter(|&p| matches!(index.quantities[p], Quantity::Measure(_)))
        .filter(|&p| stated.iter().all(|(m, _, _)| index.pos(m.quantity) != p))
        .filter_map(|p| {
            let count = |d: Direction| shares[p].get(&d).copied().unwrap_or(0);
            let shown: u64 = shares[p].values().sum();
            let quantity = index.quantities[p];
            let (grew, shrank) = (count(Direction::Inc), count(Direction::Dec));
            let (dir, n) = if grew > 0 {
                (Direction::Inc, grew)
            } else if shrank > 0 && shrank == shown {
                (Direction::Dec, shrank)
            } else {
                return None;
            };
            Some((Magnitude { quantity, dir }, n, shown))
        })
        .collect()
}

/// A stated magnitude effect: the samples that showed it, of the rule's samples.
type StatedClaim = (Magnitude, u64, u64);

/// How much a rule's claims say: for every stated claim, the samples it covers.
fn claim_score(model: &Model, index: &QuantityIndex, h: &Hypothesis, claims: &Claims) -> u64 {
    claims
        .iter()
        .enumerate()
        .filter_map(|(p, c)| c.map(|(d, _, n)| (p, d, n)))
        .filter(|&(p, d, _)| says_more(model, h, index.quantities[p], d))
        .map(|(_, _, n)| n)
        .sum()
}

/// Splits a finished rule by the values of one sensor, in its condition or its effect, where the
/// parts together state more magnitude claims (by the samples they cover) than the whole: values
/// whose samples show the same stated claims form one part, and values with fewer than
/// `t.min_magnitude_support` samples one more. Recursive, `depth` deep; the parts cover exactly
/// the states and outcomes of `h`.
fn split_for_claims(
    model: &Model,
    index: &QuantityIndex,
    data: &Data,
    h: Hypothesis,
    t: &Tuning,
    depth: u32,
) -> Vec<Hypothesis> {
    let n_q = index.quantities.len();
    if depth == 0 {
        return vec![h];
    }
    let base = claim_score(model, index, &h, &tolerant_directions(data, &h, n_q, t));
    let mut best: Option<(u64, Vec<Hypothesis>)> = None;
    for (i, in_effect) in (0..h.cond.len()).flat_map(|i| [(i, false), (i, true)]) {
        let values: Vec<u32> = if in_effect {
            match &h.effect[i] {
                Some(vs) if vs.len() > 1 => vs.iter().collect(),
                _ => continue,
            }
        } else if h.cond[i].len() > 1 {
            h.cond[i].iter().collect()
        } else {
            continue;
        };
        let narrowed = |vs: &[u32]| {
            let mut part = h.clone();
            let set = ValueSet::from_fn(data.sizes[i], |v| vs.contains(&v));
            if in_effect {
                part.effect[i] = Some(set);
            } else {
                part.cond[i] = set;
            }
            part
        };
        // Values grouped by the claims their samples state; thin values join the largest group, so
        // that the parts still cover every state the rule covers (a combination of values with
        // no sample of its own included).
        let mut groups: Vec<(Vec<StatedClaim>, Vec<u32>, u64)> = Vec::new();
        let mut thin: Vec<u32> = Vec::new();
        for &v in &values {
            let part = narrowed(&[v]);
            let claims = tolerant_directions(data, &part, n_q, t);
            let samples = samples_of(data, &part);
            if samples < t.min_magnitude_support {
                thin.push(v);
                continue;
            }
            let sig: Vec<StatedClaim> = stated(model, index, &part, &claims, samples, t)
                .into_iter()
                .map(|(m, _, _)| (m, 0, 0))
                .collect();
            match groups.iter_mut().find(|(g, _, _)| *g == sig) {
                Some((_, vs, n)) => {
                    vs.push(v);
                    *n += samples;
                }
                None => groups.push((sig, vec![v], samples)),
            }
        }
        if groups.len() < 2 {
            continue;
        }
        if let Some(largest) = groups
            .iter_mut()
            .max_by_key(|(_, vs, n)| (*n, std::cmp::Reverse(vs[0])))
        {
            largest.1.extend(thin);
            largest.1.sort_unstable();
        }
        let parts: Vec<Hypothesis> = groups.iter().map(|(_, vs, _)| narrowed(vs)).collect();
        let score: u64 = parts
            .iter()
            .map(|p| claim_score(model, index, p, &tolerant_directions(data, p, n_q, t)))
            .sum();
        if score > base && best.as_ref().is_none_or(|(b, _)| score > *b) {
            best = Some((score, parts));
        }
    }
    match best {
        None => vec![h],
        Some((_, parts)) => parts
            .into_iter()
            .flat_map(|p| split_for_claims(model, index, data, p, t, depth - 1))
            .collect(),
    }
}

/// What an action does to each quantity wherever one sensor has one value, whatever else changes:
/// per sensor and value, the claims of all the action's changing samples from such states (with
/// the tolerance of [`tolerant_directions`]). Backing off a front contact shrinks the overlap
/// whether the contact clears or moves to another sensor, and a rule of one rare outcome, with
/// too few samples of its own, can take the claim from here.
fn action_claims(data: &Data, n_quantities: usize, t: &Tuning) -> Vec<Vec<Claims>> {
    let everywhere = Hypothesis {
        cond: data.sizes.iter().map(|&n| ValueSet::full(n)).collect(),
        effect: vec![None; data.sizes.len()],
        mags: Vec::new(),
    };
    action_claims_within(data, &everywhere, n_quantities, t)
}

/// [`action_claims`] within the states `h`'s condition covers: per sensor and value, the
/// directions all the action's changing samples from those states showed there, whatever the
/// outcome. Where the action as a whole says nothing at a value (driving with the target dead ahead
/// shortens the distance to it, but not where the object is carried and the distance stays 0), the
/// rule's own condition may already exclude what disagrees.
fn action_claims_within(data: &Data, h: &Hypothesis, n_quantities: usize, t: &Tuning) -> Vec<Vec<Claims>> {
    let n_sensors = data.sizes.len();
    let mut counts: Vec<Vec<(Vec<[u64; 3]>, u64)>> = (0..n_sensors)
        .map(|i| vec![(vec![[0u64; 3]; n_quantities], 0); data.sizes[i] as usize])
        .collect();
    for s in data.states.iter().filter(|s| h.covers(&s.digits)) {
        for (to, _, progress, c) in &s.outcomes {
            if *to == s.state {
                continue;
            }
            for (i, row) in counts.iter_mut().enumerate() {
                let (cell, n) = &mut row[s.digits[i] as usize];
                *n += c;
                add_directions(cell, progress, *c);
            }
        }
    }
    counts
        .iter()
        .map(|row| row.iter().map(|(cell, n)| claims_of_counts(cell, *n, t)).collect())
        .collect()
}

/// Splits `h` where the action's claims state more than `h`'s own samples do
/// ([`split_by_action_claims_at_one_sensor`]), first taking apart, where that states more, the
/// zero class of a real sensor from its other classes (`Tuning::zero_class_split`): a `dec` or
/// `inc` of a real sensor is said only where the condition leaves out its zero class
/// ([`says_more`]), so a drive whose first change is the goal's bearing, written for states at the
/// object and away from it alike, could say nothing of the distance it shortens away from it.
/// Each part keeps the claims the whole states where its own samples do not contradict them; the
/// split is taken where the parts' claims, each counted over the sampled states it covers, cover
/// more than the unsplit rule's. The parts cover exactly the states and outcomes of `h`.
fn split_by_action_claims(
    model: &Model,
    index: &QuantityIndex,
    data: &Data,
    h: Hypothesis,
    by_value: &[Vec<Claims>],
    t: &Tuning,
    depth: u32,
) -> Vec<(Hypothesis, Vec<StatedClaim>)> {
    let plain = split_by_action_claims_at_one_sensor(model, index, data, h.clone(), by_value, t);
    if !t.zero_class_split && !t.unsplit_when_it_says_more {
        return plain;
    }
    let n_q = index.quantities.len();
    let own_stated = |p: &Hypothesis| {
        let claims = tolerant_directions(data, p, n_q, t);
        stated(model, index, p, &claims, samples_of(data, p), t)
    };
    // Every quantity a part states, by its own samples or the action's, once per sampled state.
    let score = |parts: &[(Hypothesis, Vec<StatedClaim>)]| -> u64 {
        parts
            .iter()
            .map(|(p, from_action)| {
                let mut said: BTreeSet<usize> = own_stated(p).iter().map(|c| index.pos(c.0.quantity)).collect();
                said.extend(from_action.iter().map(|c| index.pos(c.0.quantity)));
                let n_states = data.states.iter().filter(|s| p.covers(&s.digits)).count() as u64;
                said.len() as u64 * n_states
            })
            .sum()
    };
    let mut best = (score(&plain), plain);
    // The rule as it stands: a split by one sensor is taken where the action's claims add to a
    // part, and a part may then lose what the whole's own samples state (seed 12 of rover-all: a
    // drive with the waypoint ahead split by `map_updated`, whose larger part no longer said
    // `dec obj_dist`, and the race repair then drove away from the waypoint).
    if t.unsplit_when_it_says_more {
        let unsplit = vec![(h.clone(), Vec::new())];
        let unsplit_score = score(&unsplit);
        if unsplit_score > best.0 {
            best = (unsplit_score, unsplit);
        }
    }
    if !t.zero_class_split || depth == 0 {
        return best.1;
    }
    let whole = own_stated(&h);
    for s in 0..h.cond.len() {
        let domain = &model.sensors[s].domain;
        if !matches!(domain, crate::model::Domain::Real | crate::model::Domain::RealNonNeg) {
            continue;
        }
        let (zero, other): (Vec<u32>, Vec<u32>) = h.cond[s].iter().partition(|&v| domain.is_zero(v));
        if zero.is_empty() || other.is_empty() {
            continue;
        }
        let narrowed = |vs: &[u32]| {
            let mut part = h.clone();
            part.cond[s] = ValueSet::from_fn(data.sizes[s], |v| vs.contains(&v));
            part
        };
        let mut parts = split_by_action_claims(model, index, data, narrowed(&zero), by_value, t, depth - 1);
        parts.extend(split_by_action_claims(
            model,
            index,
            data,
            narrowed(&other),
            by_value,
            t,
            depth - 1,
        ));
        for (part, from_action) in &mut parts {
            let own = own_stated(part);
            let shares = direction_shares(data, part, n_q);
            for &(m, agree, n) in &whole {
                let p = index.pos(m.quantity);
                let said = own
                    .iter()
                    .chain(from_action.iter())
                    .any(|c| index.pos(c.0.quantity) == p);
                let shown: u64 = shares[p].values().sum();
                let with_d = shares[p].get(&m.dir).copied().unwrap_or(0);
                let consistent = shown == 0 || with_d as f64 >= t.claim_confidence * shown as f64;
                if !said && consistent && says_more(model, part, m.quantity, m.dir) {
                    from_action.push((m, agree, n));
                }
            }
        }
        let split_score = score(&parts);
        if split_score > best.0 {
            best = (split_score, parts);
        }
    }
    best.1
}

/// Splits `h` by the values of one sensor where the action's claims there ([`action_claims`])
/// state more than `h`'s own samples do, and gives each part those claims its own samples do not
/// contradict (at least `claim_confidence` of them, as a share, show the claimed direction where
/// they show one). Returns the parts with the claims each takes from the action.
fn split_by_action_claims_at_one_sensor(
    model: &Model,
    index: &QuantityIndex,
    data: &Data,
    h: Hypothesis,
    by_value: &[Vec<Claims>],
    t: &Tuning,
) -> Vec<(Hypothesis, Vec<StatedClaim>)> {
    let n_q = index.quantities.len();
    // The action's claims within the rule's own condition: the fallback where the action's claims
    // over all its states disagree.
    let global = by_value;
    let merged: Vec<Vec<Claims>>;
    let by_value: &[Vec<Claims>] = if t.action_claims_within {
        let within = action_claims_within(data, &h, n_q, t);
        merged = (by_value.iter().zip(within))
            .map(|(row, wrow)| {
                (row.iter().zip(wrow))
                    .map(|(c, w)| {
                        (c.iter().zip(w))
                            .map(|(c, w)| c.or(w.filter(|w| w.0 != Direction::Keep)))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        &merged
    } else {
        by_value
    };
    // Where every value of sensor `i` in `part` agrees on a claim of `by_value`, that claim.
    let agreed_in = |part: &Hypothesis, i: usize, p: usize| {
        let mut agreed: Option<(Direction, u64, u64)> = None;
        for v in part.cond[i].iter() {
            let c = by_value[i][v as usize][p]?;
            match agreed {
                None => agreed = Some(c),
                Some((d, a, n)) if d == c.0 => agreed = Some((d, a + c.1, n + c.2)),
                Some(_) => return None,
            }
        }
        agreed
    };
    // What the action's claims add to `part` where every value of sensor `i` in it agrees.
    let extra = |part: &Hypothesis, i: usize| -> Vec<StatedClaim> {
        let own = tolerant_directions(data, part, n_q, t);
        let shares = direction_shares(data, part, n_q);
        (0..n_q)
            .filter(|&p| own[p].is_none())
            .filter_map(|p| {
                let (d, a, n) = agreed_in(part, i, p)?;
                // A `keep` read off the action's other outcomes is too fine a claim: a bearing
                // that stayed put where the rover was held by a contact drifts inside its band
                // where it drives (seed 3 of rover-all: `keep obj_heading` on pulling away from a
                // rear contact, 3912 of the action's 4263 samples, contradicted by 1 mission check in
                // 100).
                if d == Direction::Keep && t.action_claims_within {
                    return None;
                }
                let quantity = index.quantities[p];
                let shown: u64 = shares[p].values().sum();
                let with_d = shares[p].get(&d).copied().unwrap_or(0);
                let consistent = shown == 0 || with_d as f64 >= t.claim_confidence * shown as f64;
                (consistent && says_more(model, part, quantity, d)).then_some((Magnitude { quantity, dir: d }, a, n))
            })
            .collect()
    };
    let mut best: (usize, Vec<(Hypothesis, Vec<StatedClaim>)>) = (0, vec![(h.clone(), Vec::new())]);
    // Unsplit: the claims every value agrees on, over each sensor.
    for i in 0..h.cond.len() {
        let e = extra(&h, i);
        if e.len() > best.0 {
            best = (e.len(), vec![(h.clone(), e)]);
        }
    }
    // Splits by the action's claims over all its states, then by those within the rule's condition
    // too; a split the second adds is taken only where each part has samples of its own to keep
    // it (a part below `min_support` would be dropped as noise, and its states left unpredicted).
    let mut tables: Vec<(&[Vec<Claims>], bool)> = vec![(global, false)];
    if t.action_claims_within {
        tables.push((by_value, true));
    }
    for (i, &(table, own_support)) in (0..h.cond.len()).flat_map(|i| tables.iter().map(move |t| (i, t))) {
        let values = &table[i];
        if h.cond[i].len() < 2 {
            continue;
        }
        // Values grouped by the action's claims there.
        let mut groups: Vec<(Vec<Option<Direction>>, Vec<u32>)> = Vec::new();
        for v in h.cond[i].iter() {
            let sig: Vec<Option<Direction>> = values[v as usize].iter().map(|c| c.map(|c| c.0)).collect();
            match groups.iter_mut().find(|(g, _)| *g == sig) {
                Some((_, vs)) => vs.push(v),
                None => groups.push((sig, vec![v])),
            }
        }
        if groups.len() < 2 {
            continue;
        }
        let split: Vec<Hypothesis> = groups
            .iter()
            .map(|(_, vs)| {
                let mut part = h.clone();
                part.cond[i] = ValueSet::from_fn(data.sizes[i], |v| vs.contains(&v));
                part
            })
            .collect();
        if own_support && split.iter().any(|part| samples_of(data, part) < t.min_support) {
            continue;
        }
        let parts: Vec<(Hypothesis, Vec<StatedClaim>)> = split
            .into_iter()
            .map(|part| {
                let e = extra(&part, i);
                (part, e)
            })
            .collect();
        // The claims the parts gain (a part with no sample of its own takes the action's: the rule
        // covers it by generalisation, and what the action does there is known).
        let gained = parts.iter().map(|(_, e)| e.len()).sum::<usize>();
        if gained > best.0 {
            best = (gained, parts);
        }
    }
    best.1
}

/// Per quantity, how many of `h`'s samples showed each direction.
fn direction_shares(data: &Data, h: &Hypothesis, n_quantities: usize) -> Vec<BTreeMap<Direction, u64>> {
    let mut out = vec![BTreeMap::new(); n_quantities];
    for s in data.states.iter().filter(|s| h.covers(&s.digits)) {
        for (_, to, progress, c) in &s.outcomes {
            if !h.predicts(&s.digits, to) || !h.fits(progress) {
                continue;
            }
            for (p, m) in out.iter_mut().enumerate() {
                if let Some(d) = progress.dir(p) {
                    *m.entry(d).or_insert(0) += c;
                }
            }
        }
    }
    out
}

/// The samples in the states `h` covers in which the action changed nothing and moved no reading
/// (every quantity's direction `keep` or unknown): the action was stuck there.
fn stuck_samples(data: &Data, h: &Hypothesis) -> u64 {
    data.states
        .iter()
        .filter(|s| h.covers(&s.digits))
        .flat_map(|s| s.outcomes.iter().filter(move |o| o.0 == s.state))
        .filter(|(_, _, progress, _)| progress.dec == 0 && progress.inc == 0)
        .map(|(_, _, _, c)| c)
        .sum()
}

/// The chance that, of `total` samples `hits` of which showed an outcome, none of those in a
/// part of `part` samples did, were the hits spread over the samples at random (hypergeometric).
fn all_outside(total: u64, part: u64, hits: u64) -> f64 {
    (0..hits).fold(1.0, |p, k| {
        if total - k == 0 || part + k >= total {
            0.0
        } else {
            p * (total - part - k) as f64 / (total - k) as f64
        }
    })
}

/// Narrows rule `h` to the values where its samples show its outcome, as the rule now stands: the
/// values of a condition were each borne out when they were allowed, but the magnitude claims read
/// off the finished rule (and the splits) may leave a value whose only outcomes showed another
/// direction (a drive that reached the lander with the waypoint ahead, its goal bearing shrinking,
/// under a rule that says it grows). Values of a sensor the condition allows several of that no
/// sample of the rule bears out are taken out, sensor by sensor, until every value left has one.
fn drop_values_without_evidence(model: &Model, space: &Bitset, data: &Data, mut h: Hypothesis) -> Hypothesis {
    loop {
        let e = evaluate(model, space, data, &h);
        if e.total_hits == 0 {
            return h;
        }
        let mut changed = false;
        for i in 0..h.cond.len() {
            if h.cond[i].len() < 2 {
                continue;
            }
            let shown: BTreeSet<u32> = (data.states.iter().zip(&e.hits))
                .filter(|(_, &hits)| hits > 0)
                .map(|(s, _)| s.digits[i])
                .collect();
            if h.cond[i].iter().any(|v| !shown.contains(&v)) {
                h.cond[i] = ValueSet::from_fn(data.sizes[i], |v| shown.contains(&v) && h.cond[i].contains(v));
                changed = true;
                break;
            }
        }
        if !changed {
            return h;
        }
    }
}

/// How many times [`split_unsupported_corners`] splits a rule at most, one corner each time.
const CORNER_SPLIT_DEPTH: u32 = 3;

/// Splits rule `h` so that it leaves out a corner of its condition where its samples never showed
/// its outcome, though by chance that was unlikely ([`Tuning::corner_chance`]): a corner is one
/// value `v` of a sensor the condition allows several values of, or one such value each of two
/// sensors (`i = v & j = w`). Of the corners so refuted, the least likely goes first (ties in
/// sensor and value order); the parts, `h & i != v` and (for two) `h & i = v & j != w`, are
/// disjoint, cover the rest of the rule, and are split again up to `depth` times. A part where no
/// sample showed the outcome is dropped. Returns `h` alone when no corner is refuted.
fn split_unsupported_corners(
    model: &Model,
    space: &Bitset,
    data: &Data,
    h: &Hypothesis,
    t: &Tuning,
    depth: u32,
) -> Vec<Hypothesis> {
    if depth == 0 || t.corner_chance <= 0.0 {
        return vec![h.clone()];
    }
    let e = evaluate(model, space, data, h);
    if e.total_hits == 0 {
        return vec![h.clone()];
    }
    let wide: Vec<usize> = (0..h.cond.len()).filter(|&i| h.cond[i].len() >= 2).collect();
    // Per corner, keyed (i, v, j, w) with `j == usize::MAX` for one sensor: samples and hits.
    let mut corners: BTreeMap<(usize, u32, usize, u32), (u64, u64)> = BTreeMap::new();
    for (k, s) in data.states.iter().enumerate() {
        if e.predicted[k] == 0 {
            continue;
        }
        for (a, &i) in wide.iter().enumerate() {
            let mut add = |key| {
                let c = corners.entry(key).or_insert((0, 0));
                c.0 += s.n;
                c.1 += e.hits[k];
            };
            add((i, s.digits[i], usize::MAX, 0));
            for &j in &wide[a + 1..] {
                add((i, s.digits[i], j, s.digits[j]));
            }
        }
    }
    let mut best: Option<((usize, u32, usize, u32), f64)> = None;
    for (&key, &(n, hits)) in &corners {
        if hits > 0 {
            continue;
        }
        let chance = all_outside(e.relevant, n, e.total_hits);
        if chance < t.corner_chance && best.is_none_or(|(_, b)| chance < b) {
            best = Some((key, chance));
        }
    }
    let Some(((i, v, j, w), _)) = best else {
        return vec![h.clone()];
    };
    let without = |h: &Hypothesis, i: usize, v: u32| {
        let mut part = h.clone();
        part.cond[i] = ValueSet::from_fn(data.sizes[i], |x| x != v && h.cond[i].contains(x));
        part
    };
    let mut parts = vec![without(h, i, v)];
    if j != usize::MAX {
        let mut at_v = h.clone();
        at_v.cond[i] = ValueSet::from_fn(data.sizes[i], |x| x == v);
        parts.push(without(&at_v, j, w));
    }
    parts
        .into_iter()
        .filter(|p| evaluate(model, space, data, p).total_hits > 0)
        .flat_map(|p| split_unsupported_corners(model, space, data, &p, t, depth - 1))
        .collect()
}

fn samples_of(data: &Data, h: &Hypothesis) -> u64 {
    data.states
        .iter()
        .filter(|s| h.covers(&s.digits))
        .flat_map(|s| s.outcomes.iter().map(move |o| (s, o)))
        .filter(|(s, (_, to, progress, _))| h.predicts(&s.digits, to) && h.fits(progress))
        .map(|(_, (_, _, _, c))| c)
        .sum()
}

/// Learns the rules of one action from its samples. `designer` are the
/// rules the designer gave for it (events), whose changes need no rule.
pub fn learn_action(
    model: &Model,
    action: ActionId,
    samples: &[Sample],
    designer: &[Rule],
    t: &Tuning,
) -> LearnedAction {
    let space = model.space_set();
    let mut counts: Counts = BTreeMap::new();
    let own: Vec<&Sample> = samples.iter().filter(|s| s.action == action).collect();
    for s in &own {
        *counts.entry((s.from, s.to, s.progress)).or_insert(0) += 1;
    }
    let mut data = Data::new(model, &counts);
    let index = QuantityIndex::new(model);
    let total: u64 = counts.values().sum();
    let no_change: u64 = counts.iter().filter(|((f, t, _), _)| f == t).map(|(_, n)| n).sum();
    // Changes the designer's rules already predict.
    let designer_predicts = |state: u64, digits: &[u32], to: u64| {
        designer.iter().any(|r| {
            r.cond.eval(digits) && {
                let mut out = Vec::new();
                model.rule_successors(r, state, |x| space.get(x), &mut out);
                out.contains(&to)
            }
        })
    };
    let mut by_designer = 0;
    if t.designer_outcomes_apart {
        // The designer's outcomes are no evidence for a learned rule: an event is an outcome of its
        // own (docs/semantics.md, "Events"), and a rule widened on a bump's transitions would claim
        // the bump's change without the event's other effects (a contact behind with the plan
        // still valid). They stay among the state's tries (`n`), as tries without the rule's outcome.
        for st in data.states.iter_mut() {
            let (state, digits) = (st.state, st.digits.clone());
            st.outcomes.retain(|(to, _, _, n)| {
                let theirs = *to != state && designer_predicts(state, &digits, *to);
                if theirs {
                    by_designer += n;
                }
                !theirs
            });
        }
    }
    let data = data;
    let by_designer_rule = |s: &StateData, to: u64| designer_predicts(s.state, &s.digits, to);
    let mut seeds: Vec<(u64, usize, usize)> = Vec::new();
    for (k, s) in data.states.iter().enumerate() {
        for (j, (to, _, _, n)) in s.outcomes.iter().enumerate() {
            if *to == s.state {
                continue;
            }
            if by_designer_rule(s, *to) {
                by_designer += n;
            } else {
                seeds.push((*n, k, j));
            }
        }
    }
    // The most frequent transitions seed rules first; ties in state order.
    seeds.sort_by(|a, b| b.0.cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut rules: Vec<LearnedRule> = Vec::new();
    let explained = |rules: &[LearnedRule], s: &StateData, j: usize| {
        let (_, to, progress, _) = &s.outcomes[j];
        rules
            .iter()
            .any(|r| r.hyp.covers(&s.digits) && r.hyp.predicts(&s.digits, to) && r.hyp.fits(progress))
    };
    let n_quantities = index.as_ref().map_or(0, |i| i.quantities.len());
    // The quantities' positions: the sensors' first, then the measures' (`QuantityIndex`).
    let n_sensor_q = index.as_ref().map_or(0, |i| {
        i.quantities.iter().filter(|q| matches!(q, Quantity::Sensor(_))).count()
    });
    let by_value = (t.claim_split_depth > 0 && index.is_some()).then(|| action_claims(&data, n_quantities, t));
    for &(_, k, j) in &seeds {
        let s = &data.states[k];
        if explained(&rules, s, j) {
            continue;
        }
        let (_, to, progress, _) = &s.outcomes[j];
        let seed = if t.claims_in_generalisation {
            Hypothesis::exact_with(&s.digits, to, progress, n_quantities, &data.sizes)
        } else if t.measure_claims_in_generalisation && n_quantities > n_sensor_q {
            let mut h = Hypothesis::exact_with(&s.digits, to, progress, n_quantities, &data.sizes);
            h.mags[..n_sensor_q].iter_mut().for_each(|m| *m = None);
            h
        } else {
            Hypothesis::exact(&s.digits, to, &data.sizes)
        };
        let mut h = generalise(model, &space, &data, seed, t);
        if !t.claims_in_generalisation {
            let kept = h.mags.clone();
            h.mags = shared_directions(&data, &h, n_quantities);
            for (p, m) in kept.into_iter().enumerate().skip(n_sensor_q) {
                if m.is_some() && p < h.mags.len() {
                    h.mags[p] = m;
                }
            }
        }
        let parts: Vec<(Hypothesis, Vec<StatedClaim>)> = match &index {
            Some(index) if !t.claims_in_generalisation => {
                split_for_claims(model, index, &data, h, t, t.claim_split_depth)
                    .into_iter()
                    .flat_map(|h| match &by_value {
                        Some(bv) => split_by_action_claims(model, index, &data, h, bv, t, ZERO_SPLIT_DEPTH),
                        None => vec![(h, Vec::new())],
                    })
                    .collect()
            }
            _ => vec![(h, Vec::new())],
        };
        let parts: Vec<(Hypothesis, Vec<StatedClaim>)> = if t.mission_evidence && t.split_unmet_values {
            parts
                .into_iter()
                .flat_map(|(h, c)| {
                    split_unmet_values(model, &space, h, &own, &data.sizes, t)
                        .into_iter()
                        .map(move |p| (p, c.clone()))
                })
                .collect()
        } else {
            parts
        };
        let make = |h: Hypothesis, from_action: &[StatedClaim]| {
            let e = evaluate(model, &space, &data, &h);
            let magnitudes = index
                .as_ref()
                .map(|index| {
                    let claims: Claims = if t.claims_in_generalisation {
                        h.mags
                            .iter()
                            .map(|m| m.flatten().map(|d| (d, e.total_hits, e.total_hits)))
                            .collect()
                    } else {
                        tolerant_directions(&data, &h, n_quantities, t)
                    };
                    let mut out = stated(model, index, &h, &claims, e.total_hits, t);
                    // A part split off later (`split_unmet_values`) may state on its own what it
                    // took from the action: each quantity once.
                    for c in from_action.iter().copied() {
                        if out.iter().all(|(m, _, _)| m.quantity != c.0.quantity) {
                            out.push(c);
                        }
                    }
                    if t.measure_claims_in_generalisation {
                        out.extend(unstated_measure_claims(index, &data, &h, &out));
                    }
                    out.sort_by_key(|(m, _, _)| index.pos(m.quantity));
                    out
                })
                .unwrap_or_default();
            let evidence = evidence(model, &space, &h, &own);
            let unfair = evidence.unfair(t.max_unfair_share);
            let unmet = t.mission_evidence && evidence.unmet_on_missions(t.min_firm_rate);
            let stuck = if t.stuck_not_firm {
                Some(stuck_samples(&data, &h)).filter(|&n| n > 0 && n >= e.total_hits)
            } else {
                None
            };
            LearnedRule {
                rated: t.write_rates,
                firm: evidence.enough(t.min_firm_rate) && !unfair && !unmet && stuck.is_none(),
                unfair,
                unmet,
                stuck,
                hyp: h,
                support: e.total_hits,
                relevant: e.relevant,
                magnitudes,
                evidence,
            }
        };
        for (h, from_action) in parts {
            let rule = make(h, &from_action);
            // A rule the compiler may rely on keeps its condition (but in the learner's second
            // try, `corners_of_firm_rules`): leaving out a corner there takes away an outcome a
            // network counts on, which a test of the whole rule's rate (its evidence) already
            // stood for. One that is only `possible` is what the compiler must defend against
            // wherever it applies, so it should apply only where the data has it.
            let parts = if rule.firm && !t.corners_of_firm_rules {
                vec![rule.hyp.clone()]
            } else if rule.firm {
                split_unsupported_corners(model, &space, &data, &rule.hyp, t, CORNER_SPLIT_DEPTH)
            } else {
                let h = if t.final_evidence_per_value {
                    drop_values_without_evidence(model, &space, &data, rule.hyp.clone())
                } else {
                    rule.hyp.clone()
                };
                split_unsupported_corners(model, &space, &data, &h, t, CORNER_SPLIT_DEPTH)
            };
            if parts.len() == 1 && parts[0] == rule.hyp {
                rules.push(rule);
            } else {
                // A part chosen where the outcome was not seen has a rate that choice inflated: it
                // is no firmer than the whole was.
                let whole_firm = rule.firm;
                rules.extend(parts.into_iter().map(|h| {
                    let part = make(h, &from_action);
                    LearnedRule {
                        firm: whole_firm && part.firm,
                        ..part
                    }
                }));
            }
        }
    }
    // Drop rules another rule subsumes, then the ones with too little support.
    let mut kept: Vec<LearnedRule> = Vec::new();
    for (i, r) in rules.iter().enumerate() {
        let subsumed = rules
            .iter()
            .enumerate()
            .any(|(j, o)| j != i && r.hyp.subsumed_by(&o.hyp) && (!o.hyp.subsumed_by(&r.hyp) || j < i));
        if !subsumed && r.support >= t.min_support && r.rate() >= t.min_rate {
            kept.push(r.clone());
        }
    }
    // A rule every outcome of which, wherever the data shows it, one of the designer's events
    // predicts only says the event again (backing up until a rear sensor touches): an anomaly is
    // no purpose, and the compiler takes an action's own rules as what it is for.
    kept.retain(|r| {
        let mut hits = 0;
        let restates = data.states.iter().filter(|st| r.hyp.covers(&st.digits)).all(|st| {
            st.outcomes
                .iter()
                .filter(|(to, digits, progress, _)| {
                    *to != st.state && r.hyp.predicts(&st.digits, digits) && r.hyp.fits(progress)
                })
                .all(|(to, _, _, _)| {
                    hits += 1;
                    by_designer_rule(st, *to)
                })
        });
        !(restates && hits > 0)
    });
    keep_needed_unfair_rules(model, &space, &data, designer, &mut kept, t);
    let mut unexplained = 0;
    for &(n, k, j) in &seeds {
        let s = &data.states[k];
        if !explained(&kept, s, j) {
            unexplained += n;
        }
    }
    LearnedAction {
        action,
        rules: kept,
        samples: total,
        no_change,
        by_designer,
        unexplained,
    }
}

/// A rule whose fairness the data refutes ([`Evidence::unfair`]) is `possible` only where that
/// leaves the action another firm outcome: in every sampled state where it predicts something,
/// another firm rule whose fairness is not refuted, or one of the designer's, predicts something
/// too. Where every outcome is refuted (which of two bearings crosses 0 first is set by the pose,
/// so each episode sees one of them only), they stay firm: the action does end in one of them,
/// and a network that copes with each (strong, terminating) may rely on that. A rule the missions
/// did not bear out ([`LearnedRule::unmet`]) is not kept so: what they saw instead, another outcome
/// or none, is the evidence that the action need not end in it.
fn keep_needed_unfair_rules(
    model: &Model,
    space: &Bitset,
    data: &Data,
    designer: &[Rule],
    kept: &mut [LearnedRule],
    t: &Tuning,
) {
    let kernels: Vec<RuleKernel> = kept
        .iter()
        .map(|r| RuleKernel::new(model, &r.hyp.to_rule(Origin::Action)))
        .collect();
    let designer_kernels: Vec<RuleKernel> = designer.iter().map(|r| RuleKernel::new(model, r)).collect();
    let mut scratch = Vec::new();
    let mut predicts = |k: &RuleKernel, state: u64| {
        let mut n = 0;
        k.successors(state, |x| space.get(x), &mut scratch, &mut |_| n += 1);
        n > 0
    };
    let mut needed = Vec::new();
    for (i, r) in kept.iter().enumerate() {
        if !r.unfair || r.unmet || !r.evidence.enough(t.min_firm_rate) {
            continue;
        }
        let firm_others: Vec<usize> = (0..kept.len()).filter(|&j| j != i && kept[j].firm).collect();
        let needed_somewhere = data.states.iter().any(|s| {
            if !(r.hyp.covers(&s.digits) && predicts(&kernels[i], s.state)) {
                return false;
            }
            let others = |j: &&usize| kept[**j].hyp.covers(&s.digits);
            let others: Vec<usize> = firm_others.iter().filter(others).copied().collect();
            let designer_firm = designer
                .iter()
                .zip(&designer_kernels)
                .any(|(d, k)| !d.possible && d.cond.eval(&s.digits) && predicts(k, s.state));
            let alone = !designer_firm && !others.iter().any(|&j| predicts(&kernels[j], s.state));
            alone || (t.unfair_needs_dominance && !designer_firm && dominant_at(s, r, &others, kept))
        });
        if needed_somewhere {
            needed.push(i);
        }
    }
    for i in needed {
        kept[i].firm = true;
        kept[i].unfair = false;
    }
}

/// Whether, in the samples of state `s`, rule `r`'s outcomes came more often than those of every
/// firm rule in `others` together: the action there ends mostly in `r`'s outcome, and the firm
/// ones left are the rare ones (a drive whose bearing, as the pose decides, drifts one way, beside
/// a rule seen in 22 of 4 591 samples), which a network relying on them waits for.
fn dominant_at(s: &StateData, r: &LearnedRule, others: &[usize], kept: &[LearnedRule]) -> bool {
    let (mut own, mut theirs) = (0u64, 0u64);
    for (to, digits, progress, n) in &s.outcomes {
        if *to == s.state {
            continue;
        }
        if r.hyp.predicts(&s.digits, digits) && r.hyp.fits(progress) {
            own += n;
        }
        let by_other = |j: &usize| kept[*j].hyp.predicts(&s.digits, digits) && kept[*j].hyp.fits(progress);
        if others.iter().any(by_other) {
            theirs += n;
        }
    }
    own > theirs
}

/// Learns every action marked `to_learn` (or those in `only`), and returns
/// the model with the learned rules in place (an action's event rules kept).
pub fn learn(model: &Model, samples: &[Sample], only: Option<&[ActionId]>, t: &Tuning) -> (Model, Vec<LearnedAction>) {
    let targets: Vec<ActionId> = match only {
        Some(a) => a.to_vec(),
        None => (0..model.actions.len())
            .map(|i| ActionId(i as u32))
            .filter(|&a| model.action(a).to_learn)
            .collect(),
    };
    let results: Vec<LearnedAction> = {
        use rayon::prelude::*;
        targets
            .par_iter()
            .map(|&a| {
                let designer: Vec<Rule> = model
                    .action(a)
                    .rules
                    .iter()
                    .filter(|r| matches!(r.origin, Origin::Event(_)))
                    .cloned()
                    .collect();
                learn_action(model, a, samples, &designer, t)
            })
            .collect()
    };
    (with_rules(model, &results), results)
}

/// The model with each learned action's own rules replaced by the learned
/// ones; event rules stay.
pub fn with_rules(model: &Model, learned: &[LearnedAction]) -> Model {
    let mut m = model.clone();
    for la in learned {
        let act = &mut m.actions[la.action.idx()];
        act.rules.retain(|r| matches!(r.origin, Origin::Event(_)));
        let mut new: Vec<Rule> = la.rules.iter().map(|r| r.to_rule(model, Origin::Action)).collect();
        new.append(&mut act.rules);
        act.rules = new;
        act.to_learn = false;
    }
    m
}

/// Precision and recall of a model's predicted successor sets against
/// observed transitions, for one action.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Accuracy {
    /// Observed changes.
    pub transitions: u64,
    /// Of them, predicted (the monitor would not flag them).
    pub predicted: u64,
    /// Distinct (state, next) pairs observed, and of them predicted.
    pub observed_pairs: u64,
    /// Predicted successors of the observed start states, and of them
    /// observed at least once.
    pub predicted_pairs: u64,
    pub confirmed_pairs: u64,
}

impl Accuracy {
    /// Share of observed transitions the model predicts.
    pub fn recall(&self) -> f64 {
        ratio(self.predicted, self.transitions)
    }
    /// Share of predicted successors that were observed: a lower bound of
    /// the true precision, as held-out data shows only some outcomes.
    pub fn precision(&self) -> f64 {
        ratio(self.confirmed_pairs, self.predicted_pairs)
    }
    pub fn add(&mut self, o: &Accuracy) {
        self.transitions += o.transitions;
        self.predicted += o.predicted;
        self.observed_pairs += o.observed_pairs;
        self.predicted_pairs += o.predicted_pairs;
        self.confirmed_pairs += o.confirmed_pairs;
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        1.0
    } else {
        a as f64 / b as f64
    }
}

/// Scores `model`'s action `a` on `samples` (given in `model`'s encoding).
pub fn accuracy(model: &Model, a: ActionId, samples: &[Sample]) -> Accuracy {
    let space = model.space_set();
    let mut by_state: BTreeMap<u64, BTreeMap<u64, u64>> = BTreeMap::new();
    for s in samples.iter().filter(|s| s.action == a && s.from != s.to) {
        *by_state.entry(s.from).or_default().entry(s.to).or_insert(0) += 1;
    }
    let mut acc = Accuracy::default();
    for (from, outs) in &by_state {
        let pred = model.action_successors(a, *from, |t| space.get(t));
        for (to, n) in outs {
            acc.transitions += n;
            acc.observed_pairs += 1;
            if pred.binary_search(to).is_ok() {
                acc.predicted += n;
            }
        }
        acc.predicted_pairs += pred.len() as u64;
        acc.confirmed_pairs += pred.iter().filter(|t| outs.contains_key(t)).count() as u64;
    }
    acc
}

#[cfg(test)]
mod tests;
