//! Rates and ticks (docs/semantics.md, "Rates and ticks"): they weigh the compiler's expected
//! objective, and change no verdict.

use ranc::compile::{compile, CompileOptions};
use ranc::spec::{check_text, format_text, CheckOptions};

const ROUTE: &str = include_str!("specs/compile/rates_route.bnet");

fn actions_used(text: &str) -> (Vec<String>, String) {
    let model = check_text("rates_route.bnet", text, &CheckOptions::default())
        .model
        .expect("checks");
    let c = compile(&model, &CompileOptions::default()).expect("compiles");
    let mut used: Vec<String> = c
        .ran
        .behaviours
        .iter()
        .map(|b| model.action(b.action).name.clone())
        .collect();
    used.sort();
    used.dedup();
    (used, c.report.verdict.as_str().to_string())
}

/// With the rates the network only steps; the same rules without them make gambling look best
/// off the start.
#[test]
fn rates_decide_between_a_steady_and_a_lucky_route() {
    let (weighed, verdict) = actions_used(ROUTE);
    assert_eq!(weighed, vec!["step"], "with rates");
    let bare = ROUTE
        .lines()
        .map(|l| match l.find(" rate ") {
            Some(i) if !l.trim_start().starts_with("//") => &l[..i],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let (uniform, bare_verdict) = actions_used(&bare);
    assert!(
        uniform.contains(&"gamble".to_string()),
        "without rates the network gambles: {uniform:?}"
    );
    assert_eq!(verdict, bare_verdict, "rates change no verdict");
}

/// Rates and ticks take no part in the spec's hash (a network stays valid when they change), and
/// the formatter keeps them.
#[test]
fn rates_are_kept_by_the_formatter_and_left_out_of_the_hash() {
    let model = |t: &str| check_text("r.bnet", t, &CheckOptions::default()).model.unwrap();
    let changed = ROUTE.replace("rate 9 of 10 ticks 2", "rate 7 of 10 ticks 5");
    assert_eq!(model(ROUTE).spec_hash(), model(&changed).spec_hash());
    let formatted = format_text(ROUTE).unwrap();
    assert!(formatted.contains("then pos = 1 rate 9 of 10 ticks 2"), "{formatted}");
    let m = model(&formatted);
    assert_eq!(
        m.rule_text(&m.actions[0].rules[0]),
        "when pos = 0 then pos = 1 rate 9 of 10 ticks 2"
    );
}
