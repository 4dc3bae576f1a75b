use super::*;
use crate::exec::SpecPlant;
use crate::spec::{check_text, CheckOptions};

fn model(text: &str) -> Model {
    let c = check_text("t.bnet", text, &CheckOptions::default());
    assert!(!c.has_errors(), "{:?}", c.diags);
    c.model.unwrap()
}

/// Encodes a state given as (sensor name, value) pairs; other sensors 0.
fn st(m: &Model, vals: &[(&str, u32)]) -> u64 {
    let mut d = vec![0u32; m.sensors.len()];
    for (n, v) in vals {
        d[m.sensor_by_name(n).unwrap().idx()] = *v;
    }
    m.encode(&d)
}

fn rules_of(m: &Model, la: &LearnedAction) -> Vec<String> {
    la.rules
        .iter()
        .map(|r| {
            let rule = r.hyp.to_rule(Origin::Action);
            format!("{} -> {}", m.formula_text(&rule.cond), m.effects_text(&rule.effects))
        })
        .collect()
}

const TURN: &str = "spec t
sensor goal_heading: real
sensor obj_heading: real
sensor touch: 0..2
sensor carrying: bool
goal goal_heading = 0
action turn_right
";

/// The paper's Fig. 4 in this notation: raw transitions of `turn_right`,
/// their abstract form, and the generalised rule.
#[test]
fn fig4_turning_right_generalises_to_one_rule_per_sign() {
    let m = model(TURN);
    let a = m.action_by_name("turn_right").unwrap();
    let mut samples = Vec::new();
    // Every start state with the goal to the right (+, digit 2), several
    // times: turning right brings it dead ahead (0, digit 1).
    for oh in 0..3 {
        for touch in 0..3 {
            for carrying in 0..2 {
                let from = st(
                    &m,
                    &[
                        ("goal_heading", 2),
                        ("obj_heading", oh),
                        ("touch", touch),
                        ("carrying", carrying),
                    ],
                );
                let to = st(
                    &m,
                    &[
                        ("goal_heading", 1),
                        ("obj_heading", oh),
                        ("touch", touch),
                        ("carrying", carrying),
                    ],
                );
                for _ in 0..3 {
                    samples.push(Sample::new(a, from, to));
                }
                // From dead ahead it goes to the left.
                let from0 = st(
                    &m,
                    &[
                        ("goal_heading", 1),
                        ("obj_heading", oh),
                        ("touch", touch),
                        ("carrying", carrying),
                    ],
                );
                let to0 = st(
                    &m,
                    &[
                        ("goal_heading", 0),
                        ("obj_heading", oh),
                        ("touch", touch),
                        ("carrying", carrying),
                    ],
                );
                for _ in 0..3 {
                    samples.push(Sample::new(a, from0, to0));
                }
            }
        }
    }
    // The abstract form of one raw transition: the whole state is the
    // condition; only the changed sensor is in the effect (the rest `**`).
    let sizes: Vec<u64> = m.sensors.iter().map(|s| s.domain.size()).collect();
    let mut f = Vec::new();
    let mut t = Vec::new();
    m.decode(samples[0].from, &mut f);
    m.decode(samples[0].to, &mut t);
    let exact = Hypothesis::exact(&f, &t, &sizes).to_rule(Origin::Action);
    assert_eq!(
        m.formula_text(&exact.cond),
        "goal_heading > 0 & obj_heading < 0 & touch = 0 & !carrying"
    );
    assert_eq!(m.effects_text(&exact.effects), "goal_heading = 0");
    // Generalised: the constraints on the other sensors are deleted.
    let la = learn_action(&m, a, &samples, &[], &Tuning::default());
    let mut got = rules_of(&m, &la);
    got.sort();
    assert_eq!(
        got,
        vec![
            "goal_heading = 0 -> goal_heading < 0",
            "goal_heading > 0 -> goal_heading = 0"
        ]
    );
    assert_eq!(la.unexplained, 0);
    assert!(la.rules.iter().all(|r| r.support == 54));
}

#[test]
fn constraint_deletion_stops_where_the_data_refutes_it() {
    let m = model(TURN);
    let a = m.action_by_name("turn_right").unwrap();
    let mut samples = Vec::new();
    for oh in 0..3 {
        for touch in 0..3 {
            let from = st(&m, &[("goal_heading", 2), ("obj_heading", oh), ("touch", touch)]);
            // Without contact the goal comes ahead; in contact (touch > 0)
            // the rover cannot turn: nothing changes, many times.
            let to = if touch == 0 {
                st(&m, &[("goal_heading", 1), ("obj_heading", oh), ("touch", touch)])
            } else {
                from
            };
            for _ in 0..6 {
                samples.push(Sample::new(a, from, to));
            }
        }
    }
    let la = learn_action(&m, a, &samples, &[], &Tuning::default());
    // `carrying` was never true in the data: the rule is not widened to it.
    assert_eq!(
        rules_of(&m, &la),
        vec!["goal_heading > 0 & touch = 0 & !carrying -> goal_heading = 0"]
    );
    let lenient = Tuning {
        evidence_per_value: false,
        ..Tuning::default()
    };
    let la_lenient = learn_action(&m, a, &samples, &[], &lenient);
    assert_eq!(
        rules_of(&m, &la_lenient),
        vec!["goal_heading > 0 & touch = 0 -> goal_heading = 0"]
    );
    assert_eq!(la.no_change, 36);
}

#[test]
fn constants_become_variables_in_conditions_and_effects() {
    let m = model(
        "spec t
sensor touch: 0..3
sensor pushed: bool
goal touch = 0
action push
",
    );
    let a = m.action_by_name("push").unwrap();
    let mut samples = Vec::new();
    // From touch 0, pushing gives touch 1 or 2 (a variable over two
    // values); from touch 1 and 2 (a variable in the condition) it sets
    // `pushed`; from touch 3 nothing happens.
    for pushed in 0..2 {
        let from = st(&m, &[("touch", 0), ("pushed", pushed)]);
        for v in 1..3 {
            for _ in 0..4 {
                samples.push(Sample::new(a, from, st(&m, &[("touch", v), ("pushed", pushed)])));
            }
        }
    }
    for touch in 1..4 {
        let from = st(&m, &[("touch", touch)]);
        let to = if touch < 3 {
            st(&m, &[("touch", touch), ("pushed", 1)])
        } else {
            from
        };
        for _ in 0..8 {
            samples.push(Sample::new(a, from, to));
        }
    }
    let la = learn_action(&m, a, &samples, &[], &Tuning::default());
    let mut got = rules_of(&m, &la);
    got.sort();
    assert_eq!(
        got,
        vec!["touch = 0 -> touch in 1..2", "touch in 1..2 & !pushed -> pushed"]
    );
}

#[test]
fn disjoint_regions_give_disjunctive_rules_and_noise_is_dropped() {
    let m = model(TURN);
    let a = m.action_by_name("turn_right").unwrap();
    let mut samples = Vec::new();
    for touch in 0..3 {
        for carrying in 0..2 {
            let base = [("touch", touch), ("carrying", carrying)];
            let with = |gh: u32, oh: u32| {
                let mut v = base.to_vec();
                v.push(("goal_heading", gh));
                v.push(("obj_heading", oh));
                st(&m, &v)
            };
            for _ in 0..4 {
                samples.push(Sample::new(a, with(2, 0), with(1, 0)));
                samples.push(Sample::new(a, with(0, 2), with(0, 1)));
            }
        }
    }
    // One odd reading.
    samples.push(Sample::new(
        a,
        st(&m, &[("goal_heading", 1), ("obj_heading", 1)]),
        st(&m, &[("goal_heading", 1), ("obj_heading", 1), ("touch", 2)]),
    ));
    let la = learn_action(&m, a, &samples, &[], &Tuning::default());
    assert_eq!(la.rules.len(), 2, "{:?}", rules_of(&m, &la));
    assert_eq!(la.unexplained, 1, "the single odd reading is below min_support");
}

#[test]
fn the_designers_event_rules_explain_their_changes() {
    let m = model(
        "spec t
sensor d: real >= 0
sensor hit: bool
goal d = 0
action go
event bump during go {
  when !hit then hit
}
",
    );
    let a = m.action_by_name("go").unwrap();
    let far = st(&m, &[("d", 1)]);
    let mut samples = Vec::new();
    for _ in 0..10 {
        samples.push(Sample::new(a, far, st(&m, &[("d", 0)])));
        samples.push(Sample::new(a, far, st(&m, &[("d", 1), ("hit", 1)])));
    }
    let (learned, las) = learn(&m, &samples, None, &Tuning::default());
    assert_eq!(las[0].by_designer, 10);
    // No sample started with `hit`: the rule is not widened to it.
    assert_eq!(rules_of(&m, &las[0]), vec!["d > 0 & !hit -> d = 0"]);
    // The event's rule is still there, after the learned one.
    assert_eq!(learned.action(a).rules.len(), 2);
    assert!(!learned.action(a).to_learn);
}

/// The toy door plant: its sensors, and its rules from the goal on.
const DOOR_HEAD: &str = "spec door\nsensor at_door: bool\nsensor door: 0..2\nsensor dist: real >= 0\n";
const DOOR_RULES: &str = "goal door = 2 & !at_door
action push {
  when at_door & door < 2 then door in 1..2
}
action approach {
  when !at_door & dist > 0 then dist = 0
  when !at_door & dist = 0 then at_door
}
action leave {
  when at_door then !at_door
  when !at_door & dist = 0 then dist > 0
}
";

/// Twelve samples of every action from every state of the plant's space.
fn record_everywhere(plant_model: &Model, seed: u64) -> Vec<Sample> {
    let mut samples = Vec::new();
    let mut rng = crate::rng::Rng::new(seed);
    for s in plant_model.space_set().ones() {
        for a in 0..3 {
            for k in 0..12 {
                let mut plant = SpecPlant::new(plant_model, s, rng.next_u64() ^ k, 0);
                samples.push(explore::sample_once(plant_model, &mut plant, ActionId(a), 3).0);
            }
        }
    }
    samples
}

/// A toy plant whose true rules are known: explored exhaustively, the
/// learned model predicts exactly the plant's successors in every state.
#[test]
fn a_toy_plant_is_learned_exactly() {
    let truth = model(&format!("{DOOR_HEAD}invariant at_door => dist = 0\n{DOOR_RULES}"));
    let blank = model(
        "spec door
sensor at_door: bool
sensor door: 0..2
sensor dist: real >= 0
invariant at_door => dist = 0
goal door = 2 & !at_door
action push
action approach
action leave
",
    );
    let space = truth.space_set();
    let states: Vec<u64> = space.ones().collect();
    let samples = record_everywhere(&truth, 7);
    let (learned, _) = learn(&blank, &samples, None, &Tuning::default());
    for &s in &states {
        for a in 0..3 {
            let a = ActionId(a);
            assert_eq!(
                learned.action_successors(a, s, |t| space.get(t)),
                truth.action_successors(a, s, |t| space.get(t)),
                "{} in {}",
                truth.action(a).name,
                truth.state_text(s)
            );
        }
    }
    // The learned spec text checks as it is and means the same.
    let text = "spec door\nsensor at_door: bool\nsensor door: 0..2\nsensor dist: real >= 0\ninvariant at_door => dist = 0\ngoal door = 2 & !at_door\naction push\naction approach\naction leave\n";
    let (_, las) = learn(&blank, &samples, None, &Tuning::default());
    let out = render::learned_spec(&blank, text, &las, "test");
    let again = model(&out);
    for &s in &states {
        for a in 0..3 {
            let a = ActionId(a);
            assert_eq!(
                again.action_successors(a, s, |t| space.get(t)),
                truth.action_successors(a, s, |t| space.get(t))
            );
        }
    }
}

#[test]
fn accuracy_counts_predicted_transitions_and_confirmed_successors() {
    let m = model(TURN);
    let a = m.action_by_name("turn_right").unwrap();
    let from = st(&m, &[("goal_heading", 2)]);
    let samples = vec![
        Sample::new(a, from, st(&m, &[("goal_heading", 1)])),
        Sample::new(a, from, st(&m, &[("goal_heading", 1), ("touch", 1)])),
    ];
    let (learned, _) = learn(
        &m,
        &samples[..1],
        None,
        &Tuning {
            min_support: 1,
            ..Tuning::default()
        },
    );
    let acc = accuracy(&learned, a, &samples);
    assert_eq!((acc.transitions, acc.predicted), (2, 1));
    assert_eq!((acc.predicted_pairs, acc.confirmed_pairs), (1, 1));
    assert!((acc.recall() - 0.5).abs() < 1e-9 && (acc.precision() - 1.0).abs() < 1e-9);
}

/// A plant that keeps an invariant the spec does not state (`at_door => dist = 0`): the learner
/// finds it from the recorded states and writes it as a spec line; a plant without it (the same
/// rules, with the distance free at the door) gives no such invariant.
#[test]
fn a_planted_invariant_is_found_and_an_absent_one_is_not() {
    let (head, rules) = (DOOR_HEAD, DOOR_RULES);
    let truth = model(&format!("{head}invariant at_door => dist = 0\n{rules}"));
    let blank = model(&format!("{head}{rules}"));
    let record = |plant_model: &Model| record_everywhere(plant_model, 11);
    let t = super::invariants::InvariantTuning::default();
    let found = super::invariants::learn_invariants(&blank, &record(&truth), &t);
    let lines: Vec<String> = found.iter().map(|i| i.text(&blank)).collect();
    assert!(
        lines.iter().any(|l| l.starts_with("invariant at_door => dist = 0")),
        "{lines:?}"
    );
    // Written into the spec, it checks, and the space loses exactly the states it excludes.
    let text = format!("{head}{rules}") + &render::invariants_text(&blank, &found);
    let again = model(&text);
    assert_eq!(again.space_set(), truth.space_set());
    // Without the invariant in the plant, nothing ties at_door to dist.
    let free = super::invariants::learn_invariants(&blank, &record(&blank), &t);
    assert!(
        free.iter()
            .all(|i| !(i.if_sensor == blank.sensor_by_name("at_door").unwrap()
                && i.then_sensor == blank.sensor_by_name("dist").unwrap())),
        "{:?}",
        free.iter().map(|i| i.text(&blank)).collect::<Vec<_>>()
    );
}

/// A walker that closes in on something (`approach`: the distance reading shrinks every tick) or
/// wanders (the reading moves either way), while a light blinks every third tick: the blink is
/// the abstract change, the distance only a reading.
struct Walker {
    d: f64,
    light: bool,
    ticks: u32,
    rng: crate::rng::Rng,
}

impl crate::exec::Plant for Walker {
    fn observe(&mut self) -> Vec<u32> {
        vec![u32::from(self.light), u32::from(self.d > 0.5)]
    }
    fn apply(&mut self, action: ActionId) {
        self.ticks += 1;
        self.d = if action.0 == 0 {
            (self.d - 0.05).max(0.0)
        } else {
            (self.d + self.rng.uniform(-0.05, 0.05)).max(0.6)
        };
        if self.ticks.is_multiple_of(3) {
            self.light = !self.light;
        }
    }
    fn readings(&self) -> Option<Vec<f64>> {
        Some(vec![f64::from(u8::from(self.light)), self.d])
    }
}

const WALK: &str = "spec walk\nsensor light: bool\nsensor d: real >= 0\ngoal d = 0\naction approach\naction wander\n";

fn walk_samples(m: &Model, n: usize) -> Vec<Sample> {
    let mut rng = crate::rng::Rng::new(7);
    (0..n)
        .map(|k| {
            let mut plant = Walker {
                d: rng.uniform(1.0, 5.0),
                light: rng.chance(1, 2),
                ticks: rng.below(3) as u32,
                rng: crate::rng::Rng::new(k as u64),
            };
            explore::sample_once(m, &mut plant, ActionId((k % 2) as u32), 10).0
        })
        .collect()
}

#[test]
fn progress_is_recorded_and_consistent_directions_become_magnitude_effects() {
    let m = model(WALK);
    let samples = walk_samples(&m, 400);
    // Every sample knows its ticks and what it did to the one quantity, `d`.
    assert!(
        samples.iter().all(|s| (1..=3).contains(&s.ticks)),
        "{:?}",
        &samples[..4]
    );
    let approach: Vec<_> = samples.iter().filter(|s| s.action.0 == 0).collect();
    assert!(approach.iter().all(|s| s.progress.dir(0) == Some(Direction::Dec)));
    let (learned, las) = learn(&m, &samples, None, &Tuning::default());
    // Closing in states its decrease, with the value effect that keeps `d` positive.
    let texts: Vec<String> = learned
        .actions
        .iter()
        .map(|a| {
            a.rules
                .iter()
                .map(|r| format!("{}: {}", a.name, m.rule_effects_text(r)))
                .collect::<Vec<_>>()
                .join("; ")
        })
        .collect();
    assert!(texts[0].contains("d > 0, dec d"), "{texts:?}");
    // Wandering moves it either way: no claim.
    assert!(
        !texts[1].contains("dec d") && !texts[1].contains("inc d") && !texts[1].contains("keep d"),
        "{texts:?}"
    );
    assert!(las[0].rules.iter().all(|r| r
        .magnitudes
        .iter()
        .all(|(_, agree, n)| *agree == r.support && *n == r.support)));
    // With too little support no claim is stated.
    let few = Tuning {
        min_magnitude_support: 10_000,
        ..Tuning::default()
    };
    let (sparse, _) = learn(&m, &samples, None, &few);
    assert!(sparse.actions[0].rules.iter().all(|r| r.magnitudes.is_empty()));
}

#[test]
fn a_rule_is_never_widened_into_a_value_without_evidence() {
    // The door plant recorded only with the door closed and open, never half open (door = 1):
    // `push` must not claim its outcome there, however general the rest of the data makes it.
    let plant_model = model(&format!("{DOOR_HEAD}{DOOR_RULES}"));
    let samples: Vec<Sample> = record_everywhere(&plant_model, 3)
        .into_iter()
        .filter(|s| {
            let mut d = Vec::new();
            plant_model.decode(s.from, &mut d);
            d[1] != 1
        })
        .collect();
    let learner = model(&format!(
        "{DOOR_HEAD}goal door = 2 & !at_door\naction push\naction approach\naction leave\n"
    ));
    let (m, _) = learn(&learner, &samples, None, &Tuning::default());
    let push = m.action_by_name("push").unwrap();
    let half_open = |at: u32| st(&m, &[("at_door", at), ("door", 1)]);
    for s in [half_open(1), half_open(0)] {
        assert!(
            m.action_successors(push, s, |t| m.space_set().get(t)).is_empty(),
            "push claims an outcome from {} it was never seen in: {:?}",
            m.state_text(s),
            m.action(push)
                .rules
                .iter()
                .map(|r| m.formula_text(&r.cond))
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn progress_records_only_directions_a_rule_could_state() {
    let m = model("spec p\nsensor b: real\nsensor d: real >= 0\nmeasure left\ngoal d = 0\naction go\n");
    let index = QuantityIndex::new(&m).unwrap();
    let readings = |b: f64, d: f64, left: Option<f64>| Readings {
        sensors: vec![b, d],
        measures: vec![left],
    };
    // Classes: b is -, 0, + (values 0, 1, 2); d is 0, + (values 0, 1).
    let p = Progress::of(
        &m,
        &index,
        (&[2, 1], &[1, 1]),
        (&readings(0.3, 2.0, Some(4.0)), &readings(0.01, 2.0, Some(3.0))),
    );
    // b reached its zero class from +: a decrease; d stayed: keep; the measure shrank.
    assert_eq!(
        (p.dir(0), p.dir(1), p.dir(2)),
        (Some(Direction::Dec), Some(Direction::Keep), Some(Direction::Dec))
    );
    // Inside the zero band a shrinking reading is no `dec` a rule could state (from 0 nothing
    // decreases); a reading that grew while its class went from + to 0 is not an `inc` either; an
    // unreported measure is unknown.
    let q = Progress::of(
        &m,
        &index,
        (&[1, 1], &[1, 0]),
        (&readings(0.02, 0.4, None), &readings(0.01, 0.6, None)),
    );
    assert_eq!((q.dir(0), q.dir(1), q.dir(2)), (None, None, None));
}

/// Fairness refuted by repetition: from one state, `a` comes in half the episodes and never in
/// the others, however often the action is tried there (a hidden fact, fixed per episode, decides
/// it), while `c` comes in every episode. The rule for `a` is written `possible`, with the reason;
/// `c`'s stays firm. When every outcome is refuted so (`b` in the other half, and no `c`), they
/// stay firm: the action does end in one of them.
#[test]
fn an_outcome_missed_again_and_again_in_some_episodes_is_not_relied_on() {
    let m = model("spec t\nsensor a: bool\nsensor b: bool\nsensor c: bool\ngoal c\naction go\n");
    let go = m.action_by_name("go").unwrap();
    let from = st(&m, &[]);
    let episodes = |with_c: bool| {
        let mut samples = Vec::new();
        for episode in 0..20u64 {
            for k in 0..40 {
                let hidden_a = episode < 10;
                let to = if with_c && k % 2 == 0 {
                    st(&m, &[("c", 1)])
                } else if hidden_a {
                    st(&m, &[("a", 1)])
                } else {
                    st(&m, &[("b", 1)])
                };
                samples.push(Sample {
                    episode,
                    ..Sample::new(go, from, to)
                });
            }
        }
        samples
    };
    let (_, las) = learn(&m, &episodes(true), None, &Tuning::default());
    let rule = |las: &[LearnedAction], sensor: &str| rule_giving(&m, las, sensor);
    let (a, c) = (rule(&las, "a"), rule(&las, "c"));
    assert!(a.unfair && !a.firm, "{:?}", a.evidence);
    assert_eq!((a.evidence.refuted, a.evidence.testable), (10, 20));
    assert!(c.firm && !c.unfair, "{:?}", c.evidence);
    let text = render::rules_text(&m, &las[0], "");
    assert!(
        text.contains("possible when") && text.contains("tried again and again"),
        "{text}"
    );
    // Off: the same data, every rule firm.
    let off = Tuning {
        max_unfair_share: 1.0,
        ..Tuning::default()
    };
    assert!(learn(&m, &episodes(true), None, &off).1[0].rules.iter().all(|r| r.firm));
    // Every outcome refuted, none left to rely on instead: both stay firm.
    let (_, las) = learn(&m, &episodes(false), None, &Tuning::default());
    assert!(rule(&las, "a").firm && rule(&las, "b").firm);
}

/// Fairness refuted for the action's main outcomes, with a rare firm one beside them: `a` comes
/// in 38 of 40 tries in half the episodes, `b` in the other half, and `c` in 2 of 40 tries in
/// every episode (too seldom for 40 tries to refute it). `a` and `b` stay firm, since in their
/// state each came more often than every firm outcome left: written `possible`, they would leave a
/// network waiting for `c`. Off (`unfair_needs_dominance`), they are `possible` as `c` is there.
#[test]
fn an_unfair_main_outcome_beside_a_rare_firm_one_stays_firm() {
    let m = model("spec t\nsensor a: bool\nsensor b: bool\nsensor c: bool\ngoal c\naction go\n");
    let go = m.action_by_name("go").unwrap();
    let from = st(&m, &[]);
    let mut samples = Vec::new();
    for episode in 0..20u64 {
        for k in 0..40 {
            let to = match (k % 20 == 0, episode < 10) {
                (true, _) => st(&m, &[("c", 1)]),
                (false, true) => st(&m, &[("a", 1)]),
                (false, false) => st(&m, &[("b", 1)]),
            };
            samples.push(Sample {
                episode,
                ..Sample::new(go, from, to)
            });
        }
    }
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    let (a, b, c) = (
        rule_giving(&m, &las, "a"),
        rule_giving(&m, &las, "b"),
        rule_giving(&m, &las, "c"),
    );
    assert!(a.firm && b.firm, "{:?} {:?}", a.evidence, b.evidence);
    assert!(c.firm && !c.unfair, "{:?}", c.evidence);
    let off = Tuning {
        unfair_needs_dominance: false,
        ..Tuning::default()
    };
    let (_, las) = learn(&m, &samples, None, &off);
    let (a, b) = (rule_giving(&m, &las, "a"), rule_giving(&m, &las, "b"));
    assert!(!a.firm && a.unfair && !b.firm && b.unfair);
}

/// A rare outcome seen at `a = 0` (any `b`) and at `b = 0` (any `a`), widened over both sensors one
/// at a time, and never at `a = 1 & b = 1` in 300 samples spread over three states (too few in each
/// for one state to refute it). Its rule is `possible` (from drawn starts only), and the learner
/// leaves that corner out; without the corner split (`corner_chance` 0) the rule covers it.
#[test]
fn a_possible_rule_leaves_out_a_corner_where_it_was_never_seen() {
    let m = model("spec t\nsensor a: bool\nsensor b: bool\nsensor d: 0..2\nsensor c: bool\ngoal c\naction go\n");
    let go = m.action_by_name("go").unwrap();
    let mut samples = Vec::new();
    for (a, b, d) in (0..2).flat_map(|a| (0..2).flat_map(move |b| (0..3).map(move |d| (a, b, d)))) {
        let from = st(&m, &[("a", a), ("b", b), ("d", d)]);
        for k in 0..100 {
            let hit = (a, b) != (1, 1) && k % 20 == 0;
            let to = if hit {
                st(&m, &[("a", a), ("b", b), ("d", d), ("c", 1)])
            } else {
                from
            };
            samples.push(Sample {
                episode: samples.len() as u64,
                drawn: true,
                ..Sample::new(go, from, to)
            });
        }
    }
    let corner: Vec<u64> = (0..3).map(|d| st(&m, &[("a", 1), ("b", 1), ("d", d)])).collect();
    let claims_in_corner = |t: &Tuning| {
        let (learned, las) = learn(&m, &samples, None, t);
        assert!(
            las[0].rules.iter().all(|r| !r.firm),
            "{:?}",
            rules_of(&learned, &las[0])
        );
        corner.iter().any(|&s| {
            !learned
                .action_successors(go, s, |x| learned.space_set().get(x))
                .is_empty()
        })
    };
    assert!(!claims_in_corner(&Tuning::default()));
    let off = Tuning {
        corner_chance: 0.0,
        ..Tuning::default()
    };
    assert!(claims_in_corner(&off));
}

/// A `possible` rule whose condition allows a value where none of its samples shows its outcome
/// as it now stands (here given by hand: `d` in 0..2 where the outcome came only at `d` in
/// {0, 1}) is narrowed to the values that do.
#[test]
fn a_possible_rule_keeps_only_the_values_its_samples_bear_out() {
    let m = model("spec t\nsensor d: 0..2\nsensor c: bool\ngoal c\naction go\n");
    let mut counts: Counts = BTreeMap::new();
    for d in 0..3 {
        let from = st(&m, &[("d", d)]);
        let to = st(&m, &[("d", d), ("c", 1)]);
        *counts.entry((from, from, Progress::default())).or_insert(0) += 50;
        if d < 2 {
            *counts.entry((from, to, Progress::default())).or_insert(0) += 5;
        }
    }
    let data = Data::new(&m, &counts);
    let wide = Hypothesis {
        cond: vec![ValueSet::full(3), ValueSet::single(2, 0)],
        effect: vec![None, Some(ValueSet::single(2, 1))],
        mags: Vec::new(),
    };
    let narrowed = drop_values_without_evidence(&m, &m.space_set(), &data, wide.clone());
    assert_eq!(narrowed.cond[0], ValueSet::from_fn(3, |v| v < 2));
    assert_eq!(narrowed.cond[1], wide.cond[1]);
}

/// Evidence from missions: exploration shows `a` from one state in 40% of its episodes (from
/// starts a mission never has, say), but the rounds' missions meet that state in 20 missions and
/// never see it. The rule for `a` is written `possible`, with the missions' counts; `c`, seen
/// everywhere, stays firm. Fewer than `MIN_MISSION_PAIRS` missions, or the option off, leave the
/// exploration's verdict standing.
#[test]
fn an_outcome_missions_seldom_see_is_not_relied_on() {
    let m = model("spec t\nsensor a: bool\nsensor c: bool\ngoal c\naction go\n");
    let go = m.action_by_name("go").unwrap();
    let from = st(&m, &[]);
    let data = |missions: u64| {
        let mut samples: Vec<Sample> = (0..200u64)
            .map(|episode| Sample {
                episode,
                ..Sample::new(go, from, st(&m, &[(if episode % 5 < 2 { "a" } else { "c" }, 1)]))
            })
            .collect();
        for mission in 0..missions {
            for _ in 0..3 {
                samples.push(Sample {
                    episode: 1_000 + mission,
                    mission: true,
                    ..Sample::new(go, from, st(&m, &[("c", 1)]))
                });
            }
        }
        samples
    };
    let rule_a = |las: &[LearnedAction]| rule_giving(&m, las, "a");
    let (_, las) = learn(&m, &data(20), None, &Tuning::default());
    let a = rule_a(&las);
    assert!(a.unmet && !a.firm, "{:?}", a.evidence);
    assert_eq!((a.evidence.mission_hits, a.evidence.mission_pairs), (0, 20));
    assert!(las[0].rules.iter().filter(|r| !r.unmet).all(|r| r.firm));
    let text = render::rules_text(&m, &las[0], "");
    assert!(
        text.contains("possible: missions met it in 20 (mission, state) pairs"),
        "{text}"
    );
    let (_, few) = learn(&m, &data(MIN_MISSION_PAIRS - 1), None, &Tuning::default());
    assert!(rule_a(&few).firm);
    let off = Tuning {
        mission_evidence: false,
        ..Tuning::default()
    };
    assert!(rule_a(&learn(&m, &data(20), None, &off).1).firm);
}

/// The effects, as text, of the rules learned for `action` from `samples` that apply in `state` and
/// set `sensor`.
fn effects_of_rules_setting(
    m: &Model,
    samples: &[Sample],
    t: &Tuning,
    action: ActionId,
    sensor: &str,
    state: u64,
) -> Vec<String> {
    let (learned, _) = learn(m, samples, None, t);
    let set = learned.sensor_by_name(sensor).unwrap();
    let mut digits = Vec::new();
    learned.decode(state, &mut digits);
    learned
        .action(action)
        .rules
        .iter()
        .filter(|r| r.cond.eval(&digits) && r.effects.iter().any(|e| e.sensor == set))
        .map(|r| learned.rule_effects_text(r))
        .collect()
}

/// The first learned rule of the first action that sets `sensor`.
fn rule_giving(m: &Model, las: &[LearnedAction], sensor: &str) -> LearnedRule {
    las[0]
        .rules
        .iter()
        .find(|r| r.hyp.effect[m.sensor_by_name(sensor).unwrap().idx()].is_some())
        .cloned()
        .unwrap_or_else(|| panic!("a rule giving {sensor}"))
}

#[test]
fn a_rule_that_only_says_a_designers_event_again_is_dropped() {
    // A contact moves from sensor 1 to 2 while `d` shrinks (no event explains that), and the
    // designer's `bump` makes a contact on sensor 2 from none (while `d` grows). Generalising the
    // first over `touch` and splitting it by its claims leaves a part for `touch = 0` every outcome
    // of which the event already predicts: it is dropped, so that `go` is not taken to be for
    // bumping into things where only the anomaly makes the contact.
    let m = model(
        "spec t
sensor d: real >= 0
sensor touch: 0..2
goal d = 0
action go
event bump during go {
  when touch = 0 then touch = 2
}
",
    );
    let a = m.action_by_name("go").unwrap();
    let (one, none) = (st(&m, &[("d", 1), ("touch", 1)]), st(&m, &[("d", 1), ("touch", 0)]));
    let to = st(&m, &[("d", 1), ("touch", 2)]);
    let mut samples = Vec::new();
    for _ in 0..20 {
        let mut s = Sample::new(a, one, to);
        s.progress.dec = 1;
        samples.push(s);
        let mut s = Sample::new(a, none, to);
        s.progress.inc = 1;
        samples.push(s);
    }
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    assert_eq!(las[0].by_designer, 20);
    let mut digits = Vec::new();
    let covers = |state: u64, digits: &mut Vec<u32>| {
        m.decode(state, digits);
        las[0].rules.iter().any(|r| r.hyp.covers(digits))
    };
    assert!(covers(one, &mut digits), "{:?}", rules_of(&m, &las[0]));
    assert!(!covers(none, &mut digits), "{:?}", rules_of(&m, &las[0]));
}

/// The learner's spec for the measure tests: a distance, a contact sensor and a measure.
const OVERLAP: &str = "spec t
sensor d: real >= 0
sensor touch: 0..2
measure overlap
goal d = 0
action go
";

#[test]
fn a_rule_never_spans_transitions_that_moved_a_measure_differently() {
    // Driving reaches the target with or without a contact; with one (touch = 1), the three
    // samples grew the overlap, without one (touch = 0) it stayed. A rule that names no measure
    // says it stays (docs/semantics.md), so one rule over both would claim that of the growth:
    // SIEVE could then break a cycle on which the overlap grows.
    let m = model(OVERLAP);
    let a = m.action_by_name("go").unwrap();
    let index = QuantityIndex::new(&m).unwrap();
    let overlap = index.pos(Quantity::Measure(0));
    let (free, contact) = (st(&m, &[("d", 1), ("touch", 0)]), st(&m, &[("d", 1), ("touch", 1)]));
    let mut samples = Vec::new();
    for k in 0..43 {
        let from = if k < 3 { contact } else { free };
        let mut s = Sample::new(a, from, st(&m, &[("d", 0), ("touch", if k < 3 { 1 } else { 0 })]));
        if k < 3 {
            s.progress.inc |= 1 << overlap;
        } else {
            s.progress.keep |= 1 << overlap;
        }
        samples.push(s);
    }
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    let mut digits = Vec::new();
    m.decode(contact, &mut digits);
    let at_contact: Vec<&LearnedRule> = las[0].rules.iter().filter(|r| r.hyp.covers(&digits)).collect();
    assert!(!at_contact.is_empty(), "{:?}", rules_of(&m, &las[0]));
    for r in &at_contact {
        let mut other = Vec::new();
        m.decode(free, &mut other);
        assert!(!r.hyp.covers(&other), "{:?}", rules_of(&m, &las[0]));
        // Three samples are fewer than a `dec` needs, but a growth is always said.
        assert!(
            r.magnitudes
                .iter()
                .any(|(mg, _, _)| mg.quantity == Quantity::Measure(0) && mg.dir == Direction::Inc),
            "{:?}",
            r.magnitudes
        );
    }
    // Session 15's learner, for contrast: one rule over both, silent on the overlap.
    let old = Tuning {
        measure_claims_in_generalisation: false,
        ..Tuning::default()
    };
    let (_, las) = learn(&m, &samples, None, &old);
    let spans = las[0].rules.iter().any(|r| {
        let mut other = Vec::new();
        m.decode(free, &mut other);
        r.hyp.covers(&digits) && r.hyp.covers(&other) && r.magnitudes.is_empty()
    });
    assert!(spans, "{:?}", rules_of(&m, &las[0]));
}

#[test]
fn transitions_a_designers_event_predicts_are_no_evidence_for_a_learned_rule() {
    // Going with a contact on sensor 1 moves it to sensor 2 (learned); the designer's `bump` makes
    // a contact on sensor 2 from none and clears `plan`. Recorded bumps start where `plan` is
    // already clear, so their successor is the same as the learned rule's would be there. Were
    // they evidence, `touch = 1` would widen to `touch <= 1` and claim, with `plan` set, a contact
    // on sensor 2 that keeps the plan: a change the plant never makes.
    let m = model(
        "spec t
sensor d: real >= 0
sensor touch: 0..2
sensor plan: bool
goal d = 0
action go
event bump during go {
  when touch = 0 then touch = 2, !plan
}
",
    );
    let a = m.action_by_name("go").unwrap();
    let mut samples = Vec::new();
    for plan in 0..2 {
        for _ in 0..10 {
            let from = st(&m, &[("d", 1), ("touch", 1), ("plan", plan)]);
            samples.push(Sample::new(a, from, st(&m, &[("d", 1), ("touch", 2), ("plan", plan)])));
        }
    }
    for _ in 0..20 {
        let from = st(&m, &[("d", 1), ("touch", 0), ("plan", 0)]);
        samples.push(Sample::new(a, from, st(&m, &[("d", 1), ("touch", 2), ("plan", 0)])));
    }
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    assert_eq!(las[0].by_designer, 20);
    let mut digits = Vec::new();
    m.decode(st(&m, &[("d", 1), ("touch", 0), ("plan", 1)]), &mut digits);
    assert!(
        las[0].rules.iter().all(|r| !r.hyp.covers(&digits)),
        "{:?}",
        rules_of(&m, &las[0])
    );
    assert_eq!(rules_of(&m, &las[0]), vec!["d > 0 & touch = 1 -> touch = 2"]);
    let old = Tuning {
        designer_outcomes_apart: false,
        ..Tuning::default()
    };
    let (_, las) = learn(&m, &samples, None, &old);
    assert!(
        las[0].rules.iter().any(|r| r.hyp.covers(&digits)),
        "{:?}",
        rules_of(&m, &las[0])
    );
}

#[test]
fn a_rule_the_missions_refute_at_one_value_is_split_there() {
    // Going reaches the target half the time, with a contact on sensor 1 or 2 alike in
    // exploration; but the missions that met the contact on sensor 2 never saw it (pushing into
    // the rock there goes nowhere). Judged whole, the rule is firm (half of its mission pairs bear
    // it out); value by value, `touch = 2` is refuted, so that part is judged alone: `possible`.
    // Where it does not reach the target with the contact on sensor 1, it still shortens `d`.
    let m = model("spec t\nsensor d: real >= 0\nsensor touch: 0..2\ngoal d = 0\naction go\n");
    let a = m.action_by_name("go").unwrap();
    let bit_d = 1u64
        << QuantityIndex::new(&m)
            .unwrap()
            .pos(Quantity::Sensor(m.sensor_by_name("d").unwrap()));
    let at = |touch: u32, d: u32| st(&m, &[("d", d), ("touch", touch)]);
    let mut samples = Vec::new();
    let mut push = |from: u64, to: u64, episode: u64, mission: bool| {
        let mut s = Sample::new(a, from, to);
        s.episode = episode;
        s.mission = mission;
        if from == at(1, 1) || to != from {
            s.progress.dec = bit_d;
        }
        samples.push(s);
    };
    for k in 0..20 {
        for touch in 1..3 {
            push(at(touch, 1), at(touch, 0), k, false);
            push(at(touch, 1), at(touch, 1), k, false);
        }
    }
    for k in 0..12 {
        push(at(1, 1), at(1, 0), 100 + k, true);
        push(at(1, 1), at(1, 1), 100 + k, true);
        push(at(2, 1), at(2, 1), 200 + k, true);
        push(at(2, 1), at(2, 1), 200 + k, true);
    }
    let firm_at = |las: &[LearnedAction], touch: u32| {
        let mut digits = Vec::new();
        m.decode(at(touch, 1), &mut digits);
        las[0]
            .rules
            .iter()
            .filter(|r| r.hyp.covers(&digits))
            .map(|r| r.firm)
            .collect::<Vec<bool>>()
    };
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    assert_eq!(firm_at(&las, 1), vec![true], "{:?}", rules_of(&m, &las[0]));
    assert_eq!(firm_at(&las, 2), vec![false], "{:?}", rules_of(&m, &las[0]));
    let whole = Tuning {
        split_unmet_values: false,
        ..Tuning::default()
    };
    let (_, las) = learn(&m, &samples, None, &whole);
    assert_eq!(firm_at(&las, 2), vec![true], "{:?}", rules_of(&m, &las[0]));
}

/// A rare outcome seen only in one corner of the space (a back-off that meets a second contact,
/// twice in 300 samples, both in a corner) keeps a rule of its own there: merged into the common
/// outcome's rule, it would be claimed in every state the common one was seen in.
#[test]
fn a_rare_outcome_does_not_ride_on_a_common_one_into_states_without_it() {
    let m = model("spec t\nsensor touch: 0..2\nsensor corner: bool\nsensor x: 0..4\ngoal touch = 0\naction back\n");
    let a = m.action_by_name("back").unwrap();
    let mut samples = Vec::new();
    for x in 0..5 {
        for corner in 0..2 {
            let from = st(&m, &[("touch", 1), ("corner", corner), ("x", x)]);
            let freed = st(&m, &[("touch", 0), ("corner", corner), ("x", x)]);
            for _ in 0..30 {
                samples.push(Sample::new(a, from, freed));
            }
        }
    }
    let cornered = st(&m, &[("touch", 1), ("corner", 1), ("x", 0)]);
    let flipped = st(&m, &[("touch", 2), ("corner", 1), ("x", 0)]);
    samples.push(Sample::new(a, cornered, flipped));
    samples.push(Sample::new(a, cornered, flipped));
    let flips_off_the_corner = |t: &Tuning| {
        let (learned, _) = learn(&m, &samples, None, t);
        (0..5)
            .filter(|&x| {
                let from = st(&learned, &[("touch", 1), ("corner", 0), ("x", x)]);
                let to = st(&learned, &[("touch", 2), ("corner", 0), ("x", x)]);
                learned
                    .action_successors(a, from, |s| learned.space_set().get(s))
                    .contains(&to)
            })
            .count()
    };
    assert_eq!(flips_off_the_corner(&Tuning::default()), 0);
    // Session 18's learner merged them: the flip is claimed off the corner.
    let merging = Tuning {
        evidence_per_effect_value: false,
        min_merge_share: 0.0,
        ..Tuning::default()
    };
    assert!(flips_off_the_corner(&merging) > 0);
    // The flip is still predicted where it was seen (the monitor's complete model).
    let (learned, _) = learn(&m, &samples, None, &Tuning::default());
    assert!(learned
        .action_successors(a, cornered, |s| learned.space_set().get(s))
        .contains(&flipped));
}

/// A drive whose first change is a light blinking, from states with the target ahead, shortens
/// the distance; its own samples there are too few for a claim (3), but every sample of the
/// action there (most of them end when the target leaves the view) shows it. Over all the
/// action's states the target ahead says nothing of the distance (carrying, it stays 0), so the
/// action's claims alone cannot give it; within the rule's condition (not carrying) they do.
#[test]
fn a_rule_takes_what_the_action_does_within_its_own_condition() {
    let m = model(
        "spec t\nsensor carrying: bool\nsensor ahead: bool\nsensor light: bool\nsensor d: real >= 0\n\
         invariant carrying => d = 0\ngoal d = 0\naction drive\n",
    );
    let a = m.action_by_name("drive").unwrap();
    let pos_d = QuantityIndex::new(&m)
        .unwrap()
        .pos(Quantity::Sensor(m.sensor_by_name("d").unwrap()));
    let with = |dir: Direction, from: u64, to: u64| {
        let mut s = Sample::new(a, from, to);
        let bit = 1u64 << pos_d;
        match dir {
            Direction::Dec => s.progress.dec = bit,
            Direction::Keep => s.progress.keep = bit,
            Direction::Inc => s.progress.inc = bit,
        }
        s
    };
    let mut samples = Vec::new();
    for light in 0..2 {
        let at = |carrying, ahead, light, d| {
            st(
                &m,
                &[("carrying", carrying), ("ahead", ahead), ("light", light), ("d", d)],
            )
        };
        // Target ahead, not carrying: the view is lost first (30), or the light blinks (3).
        for _ in 0..30 {
            samples.push(with(Direction::Dec, at(0, 1, light, 1), at(0, 0, light, 1)));
        }
        for _ in 0..3 {
            samples.push(with(Direction::Dec, at(0, 1, light, 1), at(0, 1, 1 - light, 1)));
        }
        // Target not ahead: the light blinks, the distance goes either way.
        for k in 0..30 {
            let dir = if k % 2 == 0 { Direction::Dec } else { Direction::Inc };
            samples.push(with(dir, at(0, 0, light, 1), at(0, 0, 1 - light, 1)));
        }
        // Carrying: the view changes, the distance stays 0.
        for ahead in 0..2 {
            for _ in 0..30 {
                samples.push(with(
                    Direction::Keep,
                    at(1, ahead, light, 0),
                    at(1, 1 - ahead, light, 0),
                ));
            }
        }
    }
    let from = st(&m, &[("ahead", 1), ("d", 1)]);
    let blink_claims = |t: &Tuning| effects_of_rules_setting(&m, &samples, t, a, "light", from);
    let claims = blink_claims(&Tuning::default());
    assert!(
        !claims.is_empty() && claims.iter().all(|c| c.contains("dec d")),
        "{claims:?}"
    );
    let without = Tuning {
        action_claims_within: false,
        ..Tuning::default()
    };
    let claims = blink_claims(&without);
    assert!(claims.iter().all(|c| !c.contains("dec d")), "{claims:?}");
}

#[test]
fn a_rule_over_the_zero_class_is_split_to_say_what_it_does_away_from_it() {
    // A drive at a target: the bearing `b` (0 = dead ahead) and the distance `d`. Dead ahead and
    // away from the target the drive shortens `d`; off the bearing it goes either way; at the
    // target it stays or drives past. A light blinks now and then wherever the rover is, so the
    // rule for the blink spans every bearing and both classes of `d`, and as one rule it can say
    // nothing of `d`. Nor can a split by one sensor: dead ahead `d` grows at the target, and away
    // from it `d` shrinks in only two thirds of the drives. `dec d` holds only where both
    // `b = 0` and `d > 0`: the part away from `d`'s zero class, split again by `b`.
    let m = model("spec t\nsensor b: real\nsensor d: real >= 0\nsensor light: bool\ngoal d = 0\naction drive\n");
    let a = m.action_by_name("drive").unwrap();
    let pos_d = QuantityIndex::new(&m)
        .unwrap()
        .pos(Quantity::Sensor(m.sensor_by_name("d").unwrap()));
    let at = |b, d, light| st(&m, &[("b", b), ("d", d), ("light", light)]);
    let mut samples = Vec::new();
    for light in 0..2 {
        for b in 0..3 {
            for d in 0..2 {
                for k in 0..34 {
                    let dir = match (b, d) {
                        (_, 0) if k % 2 == 0 => Direction::Keep,
                        (_, 0) => Direction::Inc,
                        (1, _) => Direction::Dec,
                        _ if k % 2 == 0 => Direction::Dec,
                        _ => Direction::Inc,
                    };
                    // The bearing changes first (32 of 34), or the light blinks: too seldom for
                    // the blinks' own readings to make a claim in any one state.
                    let to = if k < 32 {
                        at(if b == 1 { 2 } else { 1 }, d, light)
                    } else {
                        at(b, d, 1 - light)
                    };
                    let mut s = Sample::new(a, at(b, d, light), to);
                    let bit = 1u64 << pos_d;
                    match dir {
                        Direction::Dec => s.progress.dec = bit,
                        Direction::Keep => s.progress.keep = bit,
                        Direction::Inc => s.progress.inc = bit,
                    }
                    samples.push(s);
                }
            }
        }
    }
    let blink_claims = |t: &Tuning| effects_of_rules_setting(&m, &samples, t, a, "light", at(1, 1, 0));
    let claims = blink_claims(&Tuning::default());
    assert!(
        !claims.is_empty() && claims.iter().all(|c| c.contains("dec d")),
        "{claims:?}"
    );
    let without = Tuning {
        zero_class_split: false,
        ..Tuning::default()
    };
    let claims = blink_claims(&without);
    assert!(
        !claims.is_empty() && claims.iter().all(|c| !c.contains("dec d")),
        "{claims:?}"
    );
}

/// An action seen stuck where its rule applies: from one state `go` gives `c` in 16 of 40 tries
/// and in the other 24 changes nothing and moves no reading (a rover pressed against a rock). A
/// rate of 40% would make the rule firm, but as many tries as that rate rests on show the action
/// doing nothing at all, so what it does there hangs on what the state does not show: the rule is
/// `possible`, with the count. With `stuck_not_firm` off it is firm.
#[test]
fn a_rule_whose_action_is_seen_stuck_where_it_applies_is_only_possible() {
    let m = model("spec t\nsensor c: bool\ngoal c\naction go\n");
    let go = m.action_by_name("go").unwrap();
    let from = st(&m, &[]);
    let samples: Vec<Sample> = (0..40u64)
        .map(|episode| Sample {
            episode,
            ..Sample::new(go, from, if episode % 5 < 2 { st(&m, &[("c", 1)]) } else { from })
        })
        .collect();
    let (_, las) = learn(&m, &samples, None, &Tuning::default());
    let c = rule_giving(&m, &las, "c");
    assert!(!c.firm && c.stuck == Some(24), "{:?} {:?}", c.stuck, c.evidence);
    let text = render::rules_text(&m, &las[0], "");
    assert!(
        text.contains("possible: the action changed nothing and moved no reading in 24 samples where it applies"),
        "{text}"
    );
    let off = Tuning {
        stuck_not_firm: false,
        ..Tuning::default()
    };
    let c = rule_giving(&m, &learn(&m, &samples, None, &off).1, "c");
    assert!(c.firm && c.stuck.is_none());
}

/// A split by one sensor that loses what the whole rule's own samples state: the light blinks on
/// a drive (six samples, two per value of `m`, each shortening `d`), and the drive's other
/// outcome shortens `d` and lengthens `e` at `m = 0` but goes either way at `m` 1 and 2. The
/// action's claims differ by `m`, so the split gives the part for `m = 0` both claims; but the
/// part for `m` in {1, 2} has too few samples to say anything, while the whole, with six, says
/// `dec d` everywhere. Kept whole, the rule states `dec d` over three states; split, two claims
/// over one. With `unsplit_when_it_says_more` off the split is taken.
#[test]
fn a_rule_is_kept_whole_where_a_split_would_lose_its_own_claims() {
    let m = model(
        "spec t\nsensor m: 0..2\nsensor d: real >= 0\nsensor e: real >= 0\nsensor light: bool\nsensor x: bool\ngoal x\naction drive\n",
    );
    let index = QuantityIndex::new(&m).unwrap();
    let bit = |name: &str| 1u64 << index.pos(Quantity::Sensor(m.sensor_by_name(name).unwrap()));
    let at = |mv: u32, light: u32, x: u32| st(&m, &[("m", mv), ("d", 1), ("e", 1), ("light", light), ("x", x)]);
    let mut counts: Counts = BTreeMap::new();
    for mv in 0..3 {
        let blink = Progress {
            dec: bit("d"),
            ..Progress::default()
        };
        *counts.entry((at(mv, 0, 0), at(mv, 1, 0), blink)).or_insert(0) += 2;
        if mv == 0 {
            let p = Progress {
                dec: bit("d"),
                inc: bit("e"),
                ..Progress::default()
            };
            *counts.entry((at(mv, 0, 0), at(mv, 0, 1), p)).or_insert(0) += 40;
        } else {
            let one = Progress {
                dec: bit("d"),
                inc: bit("e"),
                ..Progress::default()
            };
            let other = Progress {
                dec: bit("e"),
                inc: bit("d"),
                ..Progress::default()
            };
            *counts.entry((at(mv, 0, 0), at(mv, 0, 1), one)).or_insert(0) += 20;
            *counts.entry((at(mv, 0, 0), at(mv, 0, 1), other)).or_insert(0) += 20;
        }
    }
    let data = Data::new(&m, &counts);
    let h = Hypothesis {
        cond: vec![
            ValueSet::full(3),
            ValueSet::single(2, 1),
            ValueSet::single(2, 1),
            ValueSet::single(2, 0),
            ValueSet::single(2, 0),
        ],
        effect: vec![None, None, None, Some(ValueSet::single(2, 1)), None],
        mags: Vec::new(),
    };
    let n_q = index.quantities.len();
    let split = |t: &Tuning| {
        let by_value = action_claims(&data, n_q, t);
        split_by_action_claims(&m, &index, &data, h.clone(), &by_value, t, ZERO_SPLIT_DEPTH)
    };
    let kept = split(&Tuning::default());
    assert_eq!(kept.len(), 1, "{kept:?}");
    assert_eq!(kept[0].0, h);
    let off = Tuning {
        unsplit_when_it_says_more: false,
        ..Tuning::default()
    };
    let parts = split(&off);
    assert_eq!(parts.len(), 2, "{parts:?}");
}
