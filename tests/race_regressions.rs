//! Races on learned specs that the small random specs of tests/compile_props.rs do not produce.

use ranc::compile::{compile, CompileOptions};
use ranc::spec::{check_text, CheckOptions};

/// Seed 14 of session 22's twenty learned rover-all specs: the repair that changes the decisions
/// undoing races through `possible` outcomes (and nothing else) made a firm race on the turns
/// beside the lander, which the verifier found and no round of that repair looked for; 411 of the
/// 1000 test worlds livelocked there. The repaired network is no longer taken: the compiled
/// network has no firm race by the verifier, and the report says why nothing was repaired.
#[test]
fn a_repair_of_possible_races_alone_leaves_no_firm_race() {
    let path = "benches/rover-all.seed14-2026-12-25.bnet";
    let text = std::fs::read_to_string(path).unwrap();
    let model = check_text(path, &text, &CheckOptions::default()).model.expect("checks");
    let opts = CompileOptions {
        partial: true,
        ..Default::default()
    };
    let c = compile(&model, &opts).expect("compiles");
    let u = c
        .report
        .unbroken
        .as_ref()
        .expect("a fair network's loop is checked for termination");
    assert_eq!(u.n_races, 0, "firm races at {:?}", u.races_where);
    let races = c.races.expect("a race report");
    assert_eq!(races.on_possible, 2, "{races:?}");
    assert!(races.not_taken.is_some(), "{races:?}");
}
