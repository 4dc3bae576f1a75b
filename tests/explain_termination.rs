//! `compile::explain`: the `possible` rules whose removal lets the compiler build a terminating
//! policy, against a spec where one is known to be in the way and one is known not to be.

use ranc::compile::explain::{possible_rules_in_the_way, InTheWay, DEFAULT_MAX_COMPILES};
use ranc::compile::CompileOptions;
use ranc::spec::{check_text, CheckOptions};

fn model(text: &str) -> ranc::Model {
    let checked = check_text("t.bnet", text, &CheckOptions::default());
    checked.model.expect("the spec checks")
}

/// Stepping shortens the distance, but a `possible` slip may lengthen it: no quantity breaks the
/// cycle, so no policy is `terminating` (the network is `fair`). A second `possible` outcome, a
/// lucky jump to the goal, is in nobody's way. The explanation names the slip, and only it.
const SLIP: &str = "spec slip
sensor d: real >= 0
sensor foot: bool   // which foot steps next
sensor lamp: bool
goal d = 0
action step {
  when d > 0 then foot = *, d > 0, dec d
  when d > 0 then d = 0
  possible when d > 0 & foot then !foot, d > 0, inc d
  possible when d > 0 then d = 0, lamp
}
";

#[test]
fn the_possible_rule_in_the_way_of_termination_is_named() {
    let m = model(SLIP);
    let opts = CompileOptions {
        partial: true,
        ..Default::default()
    };
    let found = possible_rules_in_the_way(&m, &opts, DEFAULT_MAX_COMPILES, None);
    let step = m.actions.iter().position(|a| a.name == "step").unwrap();
    assert_eq!(found, InTheWay::Rules(vec![(step, 2)]));
}

#[test]
fn nothing_is_in_the_way_of_a_spec_that_terminates() {
    let text = SLIP.replace("  possible when d > 0 & foot then !foot, d > 0, inc d\n", "");
    let found = possible_rules_in_the_way(&model(&text), &CompileOptions::default(), DEFAULT_MAX_COMPILES, None);
    assert_eq!(found, InTheWay::Nothing);
}

#[test]
fn a_firm_rule_in_the_way_is_said_to_be_one() {
    // The slip made firm: taking every `possible` rule out does not help.
    let text = SLIP.replace(
        "  possible when d > 0 & foot then !foot, d > 0, inc d\n",
        "  when d > 0 & foot then !foot, d > 0, inc d\n",
    );
    let opts = CompileOptions {
        partial: true,
        ..Default::default()
    };
    let found = possible_rules_in_the_way(&model(&text), &opts, DEFAULT_MAX_COMPILES, None);
    assert_eq!(found, InTheWay::NotOnlyPossible);
}

#[test]
fn the_budget_of_compiles_is_a_stop_reason() {
    let found = possible_rules_in_the_way(&model(SLIP), &CompileOptions::default(), 1, None);
    assert!(
        matches!(found, InTheWay::Stopped(ref why) if why.contains("1 compiles")),
        "{found:?}"
    );
}
