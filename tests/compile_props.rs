//! The compiler against brute force: on random small specs, every network
//! of the compiler's search space (lists of at most three candidates) is
//! evaluated by the reference, and the best is compared with what the
//! compiler returns. Also the compiler's search against an exact integer
//! program, and the compiled rover against the paper's Fig. 5.

mod common;
use common::evaluate;
use proptest::prelude::*;
use ranc::bitset::Bitset;
use ranc::compile::candidates::{self, Candidate};
use ranc::compile::policy::{self, ActionGraph, Class};
use ranc::compile::search::{self, Found, SearchOptions};
use ranc::compile::{compile, correct_set, CompileOptions, Failure, Optimality};
use ranc::gen::{random_spec, RandomSize};
use ranc::model::Model;
use ranc::ran::{Behaviour, Ran};
use ranc::spec::{check_text, CheckOptions};
use ranc::verify::Verdict;

const MAX_LEN: usize = 3;

fn small_model(seed: u64) -> Option<Model> {
    small_model_with(seed, false)
}

fn small_model_with(seed: u64, magnitudes: bool) -> Option<Model> {
    small_model_of(seed, magnitudes, false)
}

fn small_model_of(seed: u64, magnitudes: bool, possible: bool) -> Option<Model> {
    let text = random_spec(
        seed,
        RandomSize {
            max_sensors: 3,
            max_actions: 3,
            max_rules: 2,
            magnitudes,
            possible,
        },
    );
    check_text("r.bnet", &text, &CheckOptions::default()).model
}

fn opts() -> CompileOptions {
    CompileOptions {
        max_literals: 1,
        search: SearchOptions {
            max_behaviours: MAX_LEN,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Whether the compile's network lies outside the search space of `opts()`: its stimuli widened,
/// or a decision list built for a terminating policy (`compile::exact`).
fn outside_the_space(c: &ranc::compile::Compiled) -> bool {
    c.literals_widened.is_some() || c.decision_list.is_some()
}

fn ran_of(model: &Model, cands: &[Candidate], list: &[usize]) -> Ran {
    Ran {
        behaviours: list
            .iter()
            .map(|&b| Behaviour {
                name: cands[b].name(model),
                action: cands[b].variant.action,
                until: cands[b].until_formula(model),
                stimulus: cands[b].stimulus_formula(),
            })
            .collect(),
        domain: None,
    }
}

/// The lexicographic objective: class, steps, behaviours, literals.
type Obj = (u8, f64, usize, usize);

fn better(a: &Obj, b: &Obj) -> bool {
    if a.0 != b.0 {
        return a.0 < b.0;
    }
    if (a.1 - b.1).abs() > 1e-6 {
        return a.1 < b.1;
    }
    (a.2, a.3) < (b.2, b.3)
}

/// Every list of distinct candidates up to MAX_LEN whose decisions respect
/// the space (each behaviour decides only where it can progress).
fn brute_force(model: &Model, cands: &[Candidate]) -> Option<(Obj, Vec<usize>)> {
    brute_force_by(model, cands, |v| match v {
        Verdict::Strong => Some(0),
        Verdict::Terminating | Verdict::Fair => Some(1),
        _ => None,
    })
}

/// [`brute_force`] with the class order of the termination issue: strong, terminating, fair.
fn brute_force_three(model: &Model, cands: &[Candidate]) -> Option<(Obj, Vec<usize>)> {
    brute_force_by(model, cands, |v| match v {
        Verdict::Strong => Some(0),
        Verdict::Terminating => Some(1),
        Verdict::Fair => Some(2),
        _ => None,
    })
}

fn brute_force_by(
    model: &Model,
    cands: &[Candidate],
    class_of: impl Fn(Verdict) -> Option<u8>,
) -> Option<(Obj, Vec<usize>)> {
    let mut best: Option<(Obj, Vec<usize>)> = None;
    let mut lists: Vec<Vec<usize>> = vec![vec![]];
    for _ in 0..MAX_LEN {
        let mut next = Vec::new();
        for l in &lists {
            for b in 0..cands.len() {
                if !l.contains(&b) {
                    let mut m = l.clone();
                    m.push(b);
                    next.push(m);
                }
            }
        }
        lists.extend(next.iter().cloned());
        if lists.len() > 200_000 {
            return None;
        }
        lists = lists
            .into_iter()
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
    }
    for l in lists {
        let ran = ran_of(model, cands, &l);
        let e = evaluate(model, &ran);
        let Some(class) = class_of(e.verdict) else { continue };
        if !e.decided_by.iter().all(|&(s, b)| cands[l[b]].progress.get(s)) {
            continue;
        }
        let lits = l.iter().map(|&b| cands[b].n_literals()).sum();
        let obj = (class, e.steps, l.len(), lits);
        if best.as_ref().is_none_or(|(o, _)| better(&obj, o)) {
            best = Some((obj, l));
        }
    }
    best
}

/// Where the compiler says it left no race (no repair failed, none left), the verifier finds no
/// firm race in the network it emitted.
fn no_race_left_unless_reported(model: &Model) -> Result<(), TestCaseError> {
    let Ok(c) = compile(model, &opts()) else { return Ok(()) };
    let Some(u) = &c.report.unbroken else { return Ok(()) };
    let clean = match &c.races {
        None => true,
        Some(r) => r.not_taken.is_none() && r.left == 0,
    };
    if clean {
        prop_assert_eq!(u.n_races, 0, "{:?} {:?}", c.races, u.races_where);
    }
    Ok(())
}

fn setup(model: &Model) -> (Bitset, Bitset, Vec<Candidate>) {
    let space = model.space_set();
    let mut goal = model.eval_set(&model.goal);
    goal.and_with(&space);
    let cands = candidates::candidates(model, &space, &goal, 1, 16, &ranc::compile::Budget::unlimited()).unwrap();
    (space, goal, cands)
}

/// The compiled network verifies, and is as good as brute force's best wherever the compiler
/// claims optimality; no network at all exactly when brute force finds none.
fn agrees_with_brute_force(model: &Model) -> Result<(), TestCaseError> {
    let model = model.clone();
    let (_, _, cands) = setup(&model);
    prop_assume!(cands.len() <= 14, "too many candidates for brute force");
    let Some(brute) = brute_force(&model, &cands) else {
        // No network of the space passes: the compiler must not claim one.
        prop_assert!(compile(&model, &opts()).is_err());
        return Ok(());
    };
    match compile(&model, &opts()) {
        Ok(c) => {
            // The compiled network verifies, and is as good as the best
            // wherever the compiler claims optimality.
            prop_assert!(c.report.verdict.is_pass());
            let e = evaluate(&model, &c.ran);
            prop_assert_eq!(e.verdict, c.report.verdict);
            let got: Obj = (
                if c.class == Class::Strong { 0 } else { 1 },
                e.steps,
                c.n_behaviours,
                c.n_literals,
            );
            if outside_the_space(&c) {
                // The compile went outside brute force's space (stimuli of more literals, or a
                // decision list, for a terminating policy the space cannot realise), so brute
                // force's best bounds it only from one side: its class is at least as good. The
                // committed seed of 2026-12-22 is a case where the wider space holds a strong
                // network.
                prop_assert!(
                    got.0 <= brute.0 .0,
                    "outside the space ({:?}, {:?}), yet worse than brute force",
                    c.literals_widened,
                    c.optimality
                );
                return Ok(());
            }
            prop_assert_eq!(got.0, brute.0 .0, "class");
            prop_assert!((got.1 - c.steps).abs() < 1e-6);
            prop_assert!(
                c.steps >= c.optimal_steps - 1e-6,
                "the Bellman optimum bounds every network"
            );
            prop_assert!(got.1 >= brute.0 .1 - 1e-6, "brute force has the best steps");
            if let Optimality::Relaxed { .. }
            | Optimality::FoundByFairSearch { .. }
            | Optimality::Unproven { .. }
            | Optimality::RaceFree { .. } = c.optimality
            {
                // Not proven: a limit stopped the search (the relaxed list is kept only when the
                // second phase run from it was stopped; it used to be returned as it was, and the
                // committed regression seed is a case where its steps were not the best), or the
                // race repair traded steps for a network that waits on no race (compile::race;
                // the two committed seeds of 2026-12-18 are such cases).
                return Ok(());
            }
            prop_assert!(
                (got.1 - brute.0 .1).abs() < 1e-6,
                "steps {} vs {} ({:?})",
                got.1,
                brute.0 .1,
                c.optimality
            );
            prop_assert_eq!((got.2, got.3), (brute.0 .2, brute.0 .3), "size");
        }
        Err(Failure::NoNetworkInSpace { detail, .. }) => {
            prop_assert!(
                false,
                "the compiler found nothing ({}), but brute force found {:?}",
                detail,
                brute
            );
        }
        Err(Failure::NoPolicy { .. }) => prop_assert!(false, "brute force found a network, so a policy exists"),
        Err(_) => prop_assert!(false, "unexpected failure"),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        // 2 000 by default (a few seconds); `RANC_COMPILE_CASES=N` for a campaign.
        cases: std::env::var("RANC_COMPILE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000),
        // Cases the generator or the size limits rule out are rejected
        // (`prop_assume!`), not passed: the cases counted are really checked.
        max_global_rejects: 1_000_000,
        // Failing cases are kept here and committed, so that they run first next time.
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/compile_props.txt"
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn compile_agrees_with_brute_force(seed in any::<u64>()) {
        let model = small_model(seed);
        prop_assume!(model.is_some(), "the generator gave no spec");
        agrees_with_brute_force(&model.unwrap())?;
    }

    /// With `possible` rules: the compiler never relies on a `possible` outcome (brute force
    /// evaluates each network with the reference, which reaches the goal through firm outcomes only
    /// and counts their mean), and its network is as good as the best.
    #[test]
    fn compile_agrees_with_brute_force_with_possible_rules(seed in any::<u64>()) {
        let model = small_model_of(seed, false, true);
        prop_assume!(model.is_some(), "the generator gave no spec");
        let model = model.unwrap();
        prop_assume!(model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible)), "no possible rule");
        agrees_with_brute_force(&model)?;
    }

    /// With magnitudes and measures: the compiler's verdict is the best class (strong >
    /// terminating > fair) any network of the space reaches, and a terminating network replacing
    /// a fair one has the fewest expected steps among the terminating networks.
    #[test]
    fn compile_prefers_the_best_class_like_brute_force(seed in any::<u64>()) {
        let model = small_model_with(seed, true);
        prop_assume!(model.is_some(), "the generator gave no spec");
        let model = model.unwrap();
        let (_, _, cands) = setup(&model);
        prop_assume!(cands.len() <= 14, "too many candidates for brute force");
        let brute = brute_force_three(&model, &cands);
        prop_assume!(brute.is_some(), "no network of the space passes");
        let brute = brute.unwrap();
        let Ok(c) = compile(&model, &opts()) else {
            prop_assert!(false, "brute force found {:?}, the compiler nothing", brute);
            unreachable!()
        };
        let class = match c.report.verdict {
            Verdict::Strong => 0,
            Verdict::Terminating => 1,
            _ => 2,
        };
        if outside_the_space(&c) {
            // Outside brute force's space (more literals per stimulus, or a decision list): at
            // least as good.
            prop_assert!(class <= brute.0.0, "class: {:?} vs brute force {:?}", c.report.verdict, brute);
            return Ok(());
        }
        prop_assert_eq!(class, brute.0.0, "class: {:?} vs brute force {:?}", c.report.verdict, brute);
        if let Optimality::Terminating { proven: true, .. } = c.optimality {
            prop_assert!((c.steps - brute.0.1).abs() < 1e-6, "steps {} vs {}", c.steps, brute.0.1);
        }
    }

    /// The compiler's race test (policy level, by expected steps) and the verifier's (network level,
    /// by the behaviours' `until`) are written apart; where the compiler says it left no race, the
    /// verifier finds none in the network it emitted.
    #[test]
    fn a_network_compiled_without_races_has_none_by_the_verifier(seed in any::<u64>()) {
        let model = small_model_with(seed, true);
        prop_assume!(model.is_some(), "the generator gave no spec");
        no_race_left_unless_reported(&model.unwrap())?;
    }

    /// The same with `possible` rules, whose races the compiler repairs by changing the decision
    /// that undoes them: a repair of those alone must not leave a firm race the verifier finds
    /// (session 22: on a learned rover it made one, and 41% of the missions livelocked there).
    #[test]
    fn a_network_compiled_without_races_has_none_by_the_verifier_with_possible_rules(seed in any::<u64>()) {
        let model = small_model_of(seed, true, true);
        prop_assume!(model.is_some(), "the generator gave no spec");
        no_race_left_unless_reported(&model.unwrap())?;
    }

    #[test]
    fn search_agrees_with_the_integer_program(seed in any::<u64>()) {
        let model = small_model(seed);
        prop_assume!(model.is_some(), "the generator gave no spec");
        let model = model.unwrap();
        let (space, goal, cands) = setup(&model);
        prop_assume!(cands.len() <= 12 && space.count() <= 24, "too large for the integer program");
        let g = ActionGraph::build(&model, &space, &goal, &ranc::compile::Budget::unlimited()).unwrap();
        let f = policy::fair(&model, &g, &space, &goal);
        prop_assume!(space.ones().all(|s| f.solvable(s as usize)), "some state has no policy");
        let corr: Vec<Bitset> = cands.iter().map(|c| correct_set(c, &f, &model)).collect();
        let mut live = space.clone();
        live.and_not_with(&goal);
        let o = SearchOptions { max_behaviours: MAX_LEN, ..Default::default() };
        let (found, _, _) = search::search(&cands, &corr, &live, &o);
        let ilp = search::ilp_optimum(&cands, &corr, &live, MAX_LEN);
        match found {
            Found::Optimal(list) => prop_assert_eq!(ilp, Some(search::cost(&cands, &list))),
            Found::None => prop_assert_eq!(ilp, None),
            Found::Stopped { .. } => prop_assert!(false, "no limit should stop a small search"),
        }
        // And the same optimum without the bounds.
        let nb = SearchOptions { use_bound: false, ..o };
        let (found_nb, _, _) = search::search(&cands, &corr, &live, &nb);
        let cost_of = |f: &Found| match f { Found::Optimal(l) => Some(search::cost(&cands, l)), _ => None };
        prop_assert_eq!(cost_of(&found_nb), ilp);
    }
}

proptest! {
    // Random specs compiled by forced progress: about 30 per second here; 300 by default,
    // `RANC_FORCED_CASES=N` for a campaign.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("RANC_FORCED_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(300),
        max_global_rejects: 1_000_000,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/compile_props.txt"
        ))),
        ..ProptestConfig::default()
    })]

    /// Forced progress (`possible` rules with magnitudes): a network the compiler emits by forced
    /// progress verifies, and the reference, with its own naive SIEVE and its own search for the
    /// firm ways out, gives the same verdict.
    #[test]
    fn a_network_compiled_by_forced_progress_passes_by_the_reference(seed in any::<u64>()) {
        let model = small_model_of(seed, true, true);
        prop_assume!(model.is_some(), "the generator gave no spec");
        let model = model.unwrap();
        let c = compile(&model, &opts());
        prop_assume!(c.as_ref().is_ok_and(|c| c.forced.is_some()), "no forced progress");
        let c = c.unwrap();
        prop_assert!(c.report.verdict.is_pass(), "{:?}", c.report.verdict);
        prop_assert!(c.report.n_forced > 0);
        prop_assert_eq!(evaluate(&model, &c.ran).verdict, c.report.verdict);
    }
}

#[test]
fn the_rover_compiles_to_the_papers_network() {
    let text = std::fs::read_to_string("specs/rover.bnet").unwrap();
    let model = check_text("specs/rover.bnet", &text, &CheckOptions::default())
        .model
        .unwrap();
    let c = compile(&model, &CompileOptions::default()).expect("the rover compiles");
    // The fair class is searched, and the verifier proves the result terminating: the rover's
    // magnitudes and measures break every cycle.
    assert_eq!(c.report.verdict, Verdict::Terminating);
    assert_eq!(c.class, Class::Fair);
    let names: Vec<String> = c.ran.behaviours.iter().map(|b| b.name.clone()).collect();
    let pos = |n: &str| {
        names
            .iter()
            .position(|x| x == n)
            .unwrap_or_else(|| panic!("{n} missing from {names:?}"))
    };
    // The goal achiever is the lowest move_forward; the object is fetched
    // before; collisions are handled above everything that drives.
    let mf_goal = pos("move_forward(goal_dist = 0)");
    let mf_obj = pos("move_forward(obj_dist = 0)");
    let pick = pos("pick_up(carrying)");
    let mb = pos("move_backward(touch = 0)");
    let wo = pos("write_obstacle(map_updated)");
    let pp = pos("plan_path(path_clear)");
    for turn in [
        "turn_right(goal_heading = 0)",
        "turn_left(goal_heading = 0)",
        "turn_right(obj_heading = 0)",
        "turn_left(obj_heading = 0)",
    ] {
        let t = pos(turn);
        assert!(mb < t && wo < t && pp < t, "{turn} under the collision handling");
    }
    assert!(
        mb < wo && wo < pp,
        "after a collision: back off, write the obstacle, then plan"
    );
    assert!(pp < mf_goal && pp < mf_obj && pick < mf_obj);
    // Turns take the short way: right when the bearing is positive.
    let tr = &c.ran.behaviours[pos("turn_right(goal_heading = 0)")];
    let tl = &c.ran.behaviours[pos("turn_left(goal_heading = 0)")];
    let gh = model.sensor_by_name("goal_heading").unwrap();
    let mut d = vec![0u32; model.sensors.len()];
    d[gh.idx()] = 2; // goal_heading > 0
    let carrying = model.sensor_by_name("carrying").unwrap();
    d[carrying.idx()] = 1;
    assert!(c.ran.firing(&d).is_some());
    assert!(tr.stimulus.eval(&d) || !tl.stimulus.eval(&d));
}

/// docs/compiler.md: variants come from an action's own rules, literal pools from every rule that
/// gives the value (events included), progress sets from the action's own rules.
#[test]
fn events_give_pool_literals_but_no_variants_and_no_progress() {
    let text = "spec e\nsensor a: bool\nsensor b: bool\nsensor c: bool\ngoal a\n\
        action go {\n  when b then a\n}\n\
        event luck during go {\n  when c then a, b\n}\n";
    let model = check_text("e.bnet", text, &CheckOptions::default()).model.unwrap();
    let a = model.sensor_by_name("a").unwrap();
    let b = model.sensor_by_name("b").unwrap();
    let c = model.sensor_by_name("c").unwrap();
    let variants = candidates::variants(&model);
    assert!(
        variants.iter().all(|v| v.sensor == a),
        "no variant `go until b`: {variants:?}"
    );
    let pools = candidates::regression(&model, 16);
    let (_, pool) = pools.iter().find(|(v, _)| v.sensor == a).unwrap();
    assert!(
        pool.iter().any(|(s, _)| *s == b) && pool.iter().any(|(s, _)| *s == c),
        "{pool:?}"
    );
    let (_, _, cands) = setup(&model);
    // Progress only where the action's own rule applies (b), not where only the event helps.
    for cand in &cands {
        let mut digits = vec![0u32; 3];
        digits[c.idx()] = 1;
        assert!(!cand.progress.get(model.encode(&digits)), "{}", cand.name(&model));
    }
}
