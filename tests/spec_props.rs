//! Properties of the front end: formatting keeps the model, and no input
//! panics or hangs the checker.

use proptest::prelude::*;
use ranc::gen::{random_spec, RandomSize};
use ranc::spec::{check_source, check_text, format_text, source_from_bytes, CheckOptions};

fn model_of(text: &str) -> Option<ranc::Model> {
    check_text("x.bnet", text, &CheckOptions::default()).model
}

/// Models compared without their spans (formatting moves text around).
fn meaning(m: &ranc::Model) -> String {
    let mut m = m.clone();
    for s in &mut m.sensors {
        s.span = Default::default();
    }
    for a in &mut m.actions {
        a.span = Default::default();
        for r in &mut a.rules {
            r.span = Default::default();
        }
    }
    serde_json::to_string(&m).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        max_global_rejects: 20_000,
        // Failing cases are kept here and committed, so that they run first next time.
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/spec_props.txt"
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn formatting_keeps_the_model_and_is_idempotent(seed in any::<u64>()) {
        let text = random_spec(seed, RandomSize { max_sensors: 5, max_actions: 4, max_rules: 4, magnitudes: seed % 2 == 0, possible: seed % 3 == 0 });
        let formatted = format_text(&text).expect("generated specs parse");
        prop_assert_eq!(format_text(&formatted).unwrap(), formatted.clone());
        match (model_of(&text), model_of(&formatted)) {
            (Some(a), Some(b)) => prop_assert_eq!(meaning(&a), meaning(&b)),
            (None, None) => {}
            _ => prop_assert!(false, "formatting changed whether the spec checks"),
        }
    }

    /// Comments with arbitrary characters (control characters, any Unicode)
    /// at the ends of random lines: formatting is idempotent.
    #[test]
    fn formatting_is_idempotent_with_arbitrary_comment_text(
        seed in any::<u64>(),
        comments in proptest::collection::vec((any::<u16>(), proptest::collection::vec(any::<char>(), 0..12)), 1..6),
    ) {
        let text = random_spec(seed, RandomSize { max_sensors: 4, max_actions: 3, max_rules: 3, magnitudes: seed % 2 == 0, possible: seed % 3 == 0 });
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        for (at, chars) in &comments {
            let body: String = chars.iter().filter(|c| **c != '\n' && **c != '\r').collect();
            let k = usize::from(*at) % lines.len();
            lines[k].push_str(&format!(" // {body}"));
        }
        let commented = lines.join("\n") + "\n";
        let once = format_text(&commented);
        prop_assume!(once.is_ok(), "a comment character the lexer rejects");
        let once = once.unwrap();
        let twice = format_text(&once);
        prop_assert!(twice.is_ok(), "the formatted text does not parse:\n{}", once);
        prop_assert_eq!(twice.unwrap(), once);
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let (src, diags) = source_from_bytes("x.bnet", bytes);
        let c = check_source(src, diags, &CheckOptions::default());
        // Garbage is never accepted silently: it is a spec or has errors.
        prop_assert!(c.model.is_some() || c.has_errors());
    }

    #[test]
    fn token_soup_never_panics(toks in proptest::collection::vec(proptest::sample::select(vec![
        "spec", "s", "sensor", "virtual", "x", "y", ":", "bool", "real", ">=", "0", "1", "..", "8", "invariant",
        "goal", "action", "a", "event", "during", "{", "}", "when", "then", "&", "|", "!", "=>", "(", ")", "=",
        "!=", "<", ">", "<=", "in", "*", ",", "true", "false", "-1", "\n", "// c\n",
    ]), 0..80)) {
        let text = toks.join(" ");
        let _ = check_text("x.bnet", &text, &CheckOptions::default());
        let _ = format_text(&text);
    }
}

#[test]
fn hostile_inputs_get_errors_not_panics() {
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", vec![], "E0002"),
        ("binary", (0u8..=255).cycle().take(5000).collect(), "E0001"),
        (
            "invalid utf-8",
            b"spec s\nsensor x: bool\ngoal \xff\xfe x\n".to_vec(),
            "E0001",
        ),
        (
            "huge integer",
            b"spec s\nsensor x: 0..184467440737095516160\ngoal x = 0\n".to_vec(),
            "E0003",
        ),
        (
            "deep parentheses",
            format!(
                "spec s\nsensor x: bool\ngoal {}x{}\n",
                "(".repeat(100_000),
                ")".repeat(100_000)
            )
            .into_bytes(),
            "E0004",
        ),
        (
            "deep negation",
            format!("spec s\nsensor x: bool\ngoal {}x\n", "!".repeat(100_000)).into_bytes(),
            "E0004",
        ),
        (
            "64 booleans",
            {
                let mut t = String::from("spec s\n");
                for i in 0..64 {
                    t.push_str(&format!("sensor b{i}: bool\n"));
                }
                t.push_str("goal b0\naction a { when !b0 then b0 }\n");
                t.into_bytes()
            },
            "E0019",
        ),
    ];
    for (what, bytes, code) in cases {
        let (src, diags) = source_from_bytes("x.bnet", bytes);
        let c = check_source(src, diags, &CheckOptions::default());
        assert!(c.diags.iter().any(|d| d.code.as_str() == code), "{what}: {:?}", c.diags);
    }
}

#[test]
fn a_ten_megabyte_file_is_checked_in_linear_time() {
    // 10 MB of valid rules: one action with many rules over a small space.
    let mut text = String::from("spec big\nsensor x: 0..3\nsensor y: bool\ngoal x = 3\naction a {\n");
    while text.len() < 10_000_000 {
        text.push_str("  when x = 0 & !y | x = 1 & y then x = 2, y = *\n");
    }
    text.push_str("}\n");
    let c = check_text("big.bnet", &text, &CheckOptions::default());
    assert!(!c.has_errors());
    // And 10 MB of garbage ends with a capped list of diagnostics.
    let garbage = "sensor ".repeat(1_500_000);
    let c = check_text("garbage.bnet", &garbage, &CheckOptions::default());
    assert!(c.has_errors());
    assert!(c.diags.len() <= ranc::spec::MAX_DIAGNOSTICS + 1);
}

#[test]
fn a_raised_limit_admits_a_larger_space() {
    let text = "spec s\nsensor big: 0..99999\ngoal big = 0\naction a { when big > 0 then big = 0 }\n";
    let small = check_text(
        "x.bnet",
        text,
        &CheckOptions {
            max_states: 1000,
            ..Default::default()
        },
    );
    assert!(small.diags.iter().any(|d| d.code.as_str() == "E0019"));
    let large = check_text(
        "x.bnet",
        text,
        &CheckOptions {
            max_states: 1_000_000,
            ..Default::default()
        },
    );
    assert!(large.model.is_some());
}

#[test]
fn formatter_keeps_comments_and_canonical_layout() {
    let text = "// head\nspec s // name\nsensor x: bool // the x\n\n\n// before goal\ngoal x\naction a { when !x then x // set\n // inner\n}\n// tail\n";
    let f = format_text(text).unwrap();
    assert_eq!(
        f,
        "// head\nspec s  // name\n\nsensor x: bool  // the x\n\n// before goal\ngoal x\n\naction a {\n  when !x then x  // set\n  // inner\n}\n// tail\n"
    );
    assert_eq!(format_text(&f).unwrap(), f);
}

/// Found by tests/fuzz.rs: a control character (here U+0001, the
/// formatter's old in-band marker) in a comment made formatting change the
/// comment and not be idempotent.
#[test]
fn a_control_character_in_a_comment_is_kept_and_formatting_is_idempotent() {
    for text in [
        "spec t // a\u{1}b\nsensor x: bool\ngoal x\n",
        "// carry it ove\u{1}\nspec t\nsensor x: bool // c\u{1}\ngoal x\n// \u{1} top\n",
    ] {
        let once = format_text(text).unwrap();
        assert_eq!(once.matches('\u{1}').count(), text.matches('\u{1}').count(), "{once:?}");
        assert_eq!(format_text(&once).unwrap(), once);
    }
}
