//! The verifier against a deliberately simple reference: a naive BFS over an
//! explicitly built graph, with its own formula evaluation and successor
//! function (no bitsets, no shared code beyond the model's data).

use proptest::prelude::*;
use ranc::gen::{random_ran, random_spec, RandomSize};
mod common;
use common::reference;
use ranc::model::Model;
use ranc::ran::Ran;
use ranc::spec::{check_text, CheckOptions};
use ranc::verify::{cert, verify, Verdict, VerifyOptions};
use ranc::Source;

// ---- Generators ----

fn model_and_ran(seed: u64, ran_seed: u64) -> Option<(Model, Ran)> {
    model_and_ran_with(seed, ran_seed, false)
}

/// A random spec, with measures and magnitude effects when `magnitudes`, and a random network on it.
fn model_and_ran_with(seed: u64, ran_seed: u64, magnitudes: bool) -> Option<(Model, Ran)> {
    model_and_ran_of(seed, ran_seed, magnitudes, false)
}

/// As [`model_and_ran_with`], with `possible` rules when `possible`.
fn model_and_ran_of(seed: u64, ran_seed: u64, magnitudes: bool, possible: bool) -> Option<(Model, Ran)> {
    let size = RandomSize {
        magnitudes,
        possible,
        ..RandomSize::default()
    };
    let text = random_spec(seed, size);
    let checked = check_text("random.bnet", &text, &CheckOptions::default());
    let model = checked.model?;
    let file = random_ran(&model, ran_seed, 5);
    let json = serde_json::to_string(&file).unwrap();
    let ran = ranc::ran::load(&model, &Source::new("random.ran.json", json)).ok()?;
    Some((model, ran))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 400,
        // Cases the generator rules out are rejected (`prop_assume!`), not
        // passed: 400 cases are really checked.
        max_global_rejects: 20_000,
        // Failing cases are kept here and committed, so that they run first next time.
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/verify_ref.txt"
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn verifier_agrees_with_the_reference(seed in any::<u64>(), ran_seed in any::<u64>()) {
        let pair = model_and_ran(seed, ran_seed);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        prop_assert_eq!(report.verdict, reference(&model, &ran));
    }

    /// With measures and `dec`/`inc`/`keep` effects: the verdicts agree, `terminating` included.
    #[test]
    fn verifier_agrees_with_the_reference_on_magnitudes(seed in any::<u64>(), ran_seed in any::<u64>()) {
        let pair = model_and_ran_with(seed, ran_seed, true);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        prop_assert_eq!(report.verdict, reference(&model, &ran));
    }

    /// With `possible` rules (and magnitudes): the verdicts agree, and a passing verdict's
    /// certificate is accepted with that verdict.
    #[test]
    fn verifier_agrees_with_the_reference_on_possible_rules(seed in any::<u64>(), ran_seed in any::<u64>()) {
        let pair = model_and_ran_of(seed, ran_seed, true, true);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        prop_assert_eq!(report.verdict, reference(&model, &ran));
        if let Some(c) = cert::Certificate::from_report(&model, &ran, &report) {
            prop_assert_eq!(cert::check(&model, &ran, &c), Ok(report.verdict));
        }
    }

    #[test]
    fn certificates_are_accepted_exactly_when_the_verdict_passes(seed in any::<u64>(), ran_seed in any::<u64>()) {
        let pair = model_and_ran(seed, ran_seed);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        match cert::Certificate::from_report(&model, &ran, &report) {
            Some(c) => {
                prop_assert!(report.verdict.is_pass());
                prop_assert_eq!(cert::check(&model, &ran, &c), Ok(report.verdict));
            }
            None => prop_assert!(!report.verdict.is_pass()),
        }
    }

    #[test]
    fn a_mutated_certificate_is_rejected(seed in any::<u64>(), ran_seed in any::<u64>(), pick in any::<u64>(), delta in 1u32..4) {
        let pair = model_and_ran(seed, ran_seed);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        let c = cert::Certificate::from_report(&model, &ran, &report);
        prop_assume!(c.is_some(), "a failing network has no certificate");
        let mut c = c.unwrap();
        // Change one state's rank so that it breaks the proof: raise a goal
        // state's rank, or set a non-goal state's rank to 0 or to more than
        // the ranks of the states that lead into it allow.
        let ranked: Vec<usize> = (0..c.ranks.len()).filter(|&i| c.ranks[i].is_some()).collect();
        let i = ranked[(pick % ranked.len() as u64) as usize];
        let r = c.ranks[i].unwrap();
        c.ranks[i] = Some(if r == 0 { delta } else { 0 });
        prop_assert!(cert::check(&model, &ran, &c).is_err());
    }
}

proptest! {
    // About 1 random network in 60 is terminating: 60 of them, found among up to 20 000 tries.
    #![proptest_config(ProptestConfig {
        cases: 60,
        max_global_rejects: 20_000,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/verify_ref.txt"
        ))),
        ..ProptestConfig::default()
    })]

    /// A terminating network's certificate is accepted, and rejected without any one of its
    /// SIEVE steps.
    #[test]
    fn termination_certificates_are_checked(seed in any::<u64>(), ran_seed in any::<u64>(), pick in any::<u64>()) {
        let pair = model_and_ran_with(seed, ran_seed, true);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        prop_assume!(report.verdict == Verdict::Terminating, "not a terminating network");
        let mut c = cert::Certificate::from_report(&model, &ran, &report).unwrap();
        prop_assert_eq!(cert::check(&model, &ran, &c), Ok(Verdict::Terminating));
        prop_assert!(!c.sieve.is_empty());
        let k = (pick % c.sieve.len() as u64) as usize;
        c.sieve.remove(k);
        prop_assert!(cert::check(&model, &ran, &c).is_err(), "accepted without step {}", k);
    }

    /// The compiler's termination check (every state's labelled rows built once, then a
    /// network's rows picked) gives SIEVE the same graph, so the same answer, as the verifier's
    /// graph built for that network.
    #[test]
    fn labelled_rows_picked_per_network_give_the_verifiers_graph(seed in any::<u64>(), ran_seed in any::<u64>()) {
        use ranc::verify::sieve::{sieve, ActionLabels, LabelledGraph, Termination};
        let pair = model_and_ran_with(seed, ran_seed, true);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let qi = ranc::model::QuantityIndex::new(&model).unwrap();
        let space = model.space_set();
        let mut within = space.clone();
        within.and_not_with(&model.eval_set(&model.goal));
        let mut digits = Vec::new();
        let action_of = |s: u64, digits: &mut Vec<u32>| {
            model.decode(s, digits);
            ran.firing(digits).map(|b| ran.behaviours[b].action.idx())
        };
        let firing: Vec<Option<usize>> = (0..model.n_valuations).map(|s| action_of(s, &mut digits)).collect();
        let direct = LabelledGraph::build(&model, &qi, &within, |t| space.get(t), |s| firing[s as usize]);
        let rows = ActionLabels::build(&model, &qi, &within, |t| space.get(t));
        let picked = rows.graph(|s| firing[s as usize]);
        prop_assert_eq!(direct.n_edges(), picked.n_edges());
        let kind = |t: Termination| match t {
            Termination::Terminates(steps) => format!("terminates in {} steps", steps.len()),
            Termination::Livelock(l) => format!("livelock of {} states", l.states.len()),
            other => format!("{other:?}"),
        };
        prop_assert_eq!(kind(sieve(&direct)), kind(sieve(&picked)));
    }
}

proptest! {
    // Random networks that pass by forced progress are rare (the 20 below are found within 60 000
    // tries).
    #![proptest_config(ProptestConfig {
        cases: 20,
        max_global_rejects: 60_000,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/verify_ref.txt"
        ))),
        ..ProptestConfig::default()
    })]

    /// A network that passes by forced progress (states with no firm way to the goal that every
    /// run leaves): its certificate is accepted, and rejected without the forced states or with a
    /// ranked state declared forced too. (Without one of its SIEVE steps it may still hold: what is
    /// left may be components that fairness carries a run out of.)
    #[test]
    fn forced_progress_certificates_are_checked(seed in any::<u64>(), ran_seed in any::<u64>(), pick in any::<u64>()) {
        let pair = model_and_ran_of(seed, ran_seed, true, true);
        prop_assume!(pair.is_some(), "the generator gave no spec");
        let (model, ran) = pair.unwrap();
        let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
        prop_assume!(report.n_forced > 0, "no forced progress");
        prop_assert!(report.verdict.is_pass());
        prop_assert_eq!(reference(&model, &ran), report.verdict);
        let c = cert::Certificate::from_report(&model, &ran, &report).unwrap();
        prop_assert_eq!(cert::check(&model, &ran, &c), Ok(report.verdict));
        let mut without = c.clone();
        without.forced.clear();
        without.forced_sieve.clear();
        prop_assert!(cert::check(&model, &ran, &without).is_err());
        // A ranked non-goal state declared forced as well: it has a rank, so it is refused.
        let ranked: Vec<u64> = (0..c.ranks.len() as u64).filter(|&s| c.ranks[s as usize].is_some_and(|r| r > 0)).collect();
        if !ranked.is_empty() {
            let mut more = c.clone();
            more.forced.push(ranked[(pick % ranked.len() as u64) as usize]);
            more.forced.sort_unstable();
            prop_assert!(cert::check(&model, &ran, &more).is_err());
        }
    }

}

// ---- The rover ----

fn rover() -> (Model, String) {
    let text = std::fs::read_to_string("specs/rover.bnet").unwrap();
    let model = check_text("specs/rover.bnet", &text, &CheckOptions::default())
        .model
        .unwrap();
    (model, std::fs::read_to_string("specs/rover.ran.json").unwrap())
}

#[test]
fn the_hand_written_rover_network_is_terminating_and_agrees_with_the_reference() {
    let (model, json) = rover();
    let ran = ranc::ran::load(&model, &Source::new("rover.ran.json", json)).unwrap();
    let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
    assert_eq!(report.verdict, Verdict::Terminating);
    assert_eq!(reference(&model, &ran), Verdict::Terminating);
    assert_eq!(report.n_states, 1512);
    let c = cert::Certificate::from_report(&model, &ran, &report).unwrap();
    assert_eq!(cert::check(&model, &ran, &c), Ok(ranc::verify::Verdict::Terminating));
    // Without its measures the rover relies on fairness: the bump-and-recover cycle has nothing
    // that only decreases.
    let text = std::fs::read_to_string("specs/rover.bnet").unwrap();
    let bare: String = text
        .lines()
        .filter(|l| !l.starts_with("measure "))
        .map(|l| {
            l.replace(", dec map_lessons_left", "")
                .replace(", dec contact_overlap", "")
                .replace(", inc contact_overlap", "")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let bare_model = check_text("bare.bnet", &bare, &CheckOptions::default()).model.unwrap();
    let json = std::fs::read_to_string("specs/rover.ran.json").unwrap();
    let ran = ranc::ran::load(&bare_model, &Source::new("rover.ran.json", json)).unwrap();
    let report = verify(&bare_model, &ran, &VerifyOptions::default()).unwrap();
    assert_eq!(report.verdict, Verdict::Fair);
    assert_eq!(reference(&bare_model, &ran), Verdict::Fair);
}

#[test]
fn without_collision_recovery_the_rover_fails_at_a_touch() {
    let (model, json) = rover();
    let mut file: ranc::ran::RanFile = serde_json::from_str(&json).unwrap();
    file.behaviours
        .retain(|b| !matches!(b.action.as_str(), "move_backward" | "write_obstacle" | "plan_path"));
    file.behaviours.retain(|b| b.stimulus != "touch in 5..8");
    let ran = ranc::ran::load(&model, &Source::new("x.json", serde_json::to_string(&file).unwrap())).unwrap();
    let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
    assert!(!report.verdict.is_pass());
    assert_eq!(report.verdict, reference(&model, &ran));
    let cex = &report.counterexamples[0];
    let touch = model.sensor_by_name("touch").unwrap();
    let last = cex.steps.last().unwrap().state;
    assert_ne!(model.digit(last, touch), 0, "the counterexample ends at a contact");
}

#[test]
fn a_spec_hash_mismatch_is_refused() {
    let (model, json) = rover();
    let mut file: ranc::ran::RanFile = serde_json::from_str(&json).unwrap();
    file.spec_hash = Some("fnv1a64:0000000000000000".into());
    let err = ranc::ran::load(&model, &Source::new("x.json", serde_json::to_string(&file).unwrap())).unwrap_err();
    assert!(err[0].message.contains("spec has changed"), "{:?}", err[0]);
    assert_eq!(err[0].code.as_str(), "E0026", "a stale network has its own code");
    file.spec_hash = Some(model.spec_hash());
    assert!(ranc::ran::load(&model, &Source::new("x.json", serde_json::to_string(&file).unwrap())).is_ok());
}

#[test]
fn formulas_in_a_ran_get_spec_diagnostics_at_their_place_in_the_file() {
    let (model, _) = rover();
    let json = r#"{"format": "ran/1", "spec": "rover", "behaviours": [
  {"name": "b", "action": "move_forward", "until": "goal_dst = 0", "stimulus": "true"}]}"#;
    let src = Source::new("x.json", json);
    let err = ranc::ran::load(&model, &src).unwrap_err();
    assert_eq!(err[0].code.as_str(), "E0010");
    let at = err[0].primary_span().unwrap();
    assert_eq!(&json[at.start..at.end], "goal_dst");
    assert!(err[0].notes.iter().any(|n| n.contains("goal_dist")));
}

#[test]
fn chain_family_verdicts_by_construction() {
    use ranc::gen::{chain, Chain};
    for (variant, want) in [
        (Chain::Strong, Verdict::Strong),
        (Chain::Fair, Verdict::Fair),
        (Chain::Stuck, Verdict::Stuck),
    ] {
        for n in [2, 3, 6] {
            let (spec, ran_text) = chain(n, variant);
            let model = check_text("chain.bnet", &spec, &CheckOptions::default()).model.unwrap();
            let ran = ranc::ran::load(&model, &Source::new("chain.json", ran_text)).unwrap();
            let report = verify(&model, &ran, &VerifyOptions::default()).unwrap();
            assert_eq!(report.verdict, want, "{variant:?} n={n}");
            assert_eq!(reference(&model, &ran), want);
            if want == Verdict::Strong {
                assert_eq!(report.max_rank, n as u32);
            }
        }
    }
}

#[test]
fn limits_end_with_a_stop_reason() {
    use ranc::gen::{chain, Chain};
    let (spec, ran_text) = chain(12, Chain::Strong);
    let model = check_text("chain.bnet", &spec, &CheckOptions::default()).model.unwrap();
    let ran = ranc::ran::load(&model, &Source::new("chain.json", ran_text)).unwrap();
    let opts = VerifyOptions {
        max_states: 1000,
        ..Default::default()
    };
    let stop = verify(&model, &ran, &opts).unwrap_err();
    assert!(matches!(
        stop,
        ranc::verify::StopReason::StateLimit {
            n_valuations: 4096,
            limit: 1000
        }
    ));
    let opts = VerifyOptions {
        time_limit: Some(std::time::Duration::from_nanos(1)),
        ..Default::default()
    };
    let stop = verify(&model, &ran, &opts).unwrap_err();
    assert!(matches!(stop, ranc::verify::StopReason::TimeLimit { .. }), "{stop:?}");
}
