//! A mutation-fuzzing harness on proptest (cargo-fuzz needs a nightly
//! compiler, which this machine does not have): the corpus files with bytes
//! flipped, inserted and deleted, fed to each loader. No input may panic;
//! every input ends as a value or as diagnostics. CI runs a few hundred
//! cases per target; `RANC_FUZZ_CASES=N` runs a longer campaign (the
//! figures are in docs/reliability.md).

use proptest::prelude::*;
use ranc::spec::{check_source, check_text, format_text, source_from_bytes, CheckOptions};
use ranc::Source;

fn cases() -> u32 {
    std::env::var("RANC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

/// One edit of a byte string: flip, insert or delete at a position.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..16)).prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        // Tokens that stress the loaders: huge numbers, deep nesting, long names.
        (
            any::<usize>(),
            proptest::sample::select(vec![
                "99999999999999999999999",
                "-9223372036854775808",
                "1e309",
                "NaN",
                "((((((((((((((((",
                "\"domain\": \"false\",",
                "null",
                "[]",
                "{}",
                "\u{0}",
                "\u{feff}",
                "..",
                "=>",
                "*",
                // Magnitude effects and measures, where they fit and where they do not.
                ", dec obj_dist",
                ", inc touch, dec touch",
                " keep ",
                "dec ",
                "\nmeasure m\n",
                "measure ",
            ])
        )
            .prop_map(|(i, t)| Edit::Insert(i, t.as_bytes().to_vec())),
    ];
    proptest::collection::vec(edit, 1..8)
}

fn mutate(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = base.to_vec();
    for e in edits {
        let n = b.len().max(1);
        match e {
            Edit::Flip(i, x) if !b.is_empty() => b[i % n] ^= x | 1,
            Edit::Flip(..) => {}
            Edit::Insert(i, bytes) => {
                let at = i % (b.len() + 1);
                b.splice(at..at, bytes.iter().copied());
            }
            Edit::Delete(i, k) if !b.is_empty() => {
                let at = i % n;
                let end = (at + k).min(b.len());
                b.drain(at..end);
            }
            Edit::Delete(..) => {}
        }
    }
    b
}

const SPECS: [&str; 5] = [
    "specs/rover.bnet",
    "specs/arm.bnet",
    "specs/vacuum.bnet",
    "specs/learn/rover.bnet",
    "tests/specs/compile/progress_measure.bnet",
];

fn rover() -> ranc::Model {
    let text = std::fs::read_to_string("specs/rover.bnet").unwrap();
    check_text("rover.bnet", &text, &CheckOptions::default()).model.unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/fuzz.txt"
        ))),
        ..ProptestConfig::default()
    })]

    /// The spec front end (lexer, parser, checker) and the formatter.
    #[test]
    fn mutated_specs_get_diagnostics_not_panics(pick in 0usize..5, e in edits()) {
        let base = std::fs::read(SPECS[pick]).unwrap();
        let bytes = mutate(&base, &e);
        let (src, diags) = source_from_bytes("m.bnet", bytes);
        let text = src.text.clone();
        let c = check_source(src, diags, &CheckOptions::default());
        prop_assert!(c.model.is_some() || c.has_errors());
        // The formatter is idempotent wherever it accepts the text.
        if let Ok(once) = format_text(&text) {
            prop_assert_eq!(format_text(&once).ok(), Some(once));
        }
    }

    /// The RAN loader, against the rover spec.
    #[test]
    fn mutated_networks_get_diagnostics_not_panics(e in edits()) {
        let model = rover();
        let base = std::fs::read("specs/rover.ran.json").unwrap();
        let text = String::from_utf8_lossy(&mutate(&base, &e)).into_owned();
        if let Ok(ran) = ranc::ran::load(&model, &Source::new("m.ran.json", text)) {
            // Whatever loads can be verified.
            let _ = ranc::verify::verify(&model, &ran, &Default::default());
        }
    }

    /// The certificate reader and checker: a mutated certificate is refused
    /// or, if it still parses, checked without a panic.
    #[test]
    fn mutated_certificates_never_panic(e in edits()) {
        let model = rover();
        let ran_text = std::fs::read_to_string("specs/rover.ran.json").unwrap();
        let ran = ranc::ran::load(&model, &Source::new("rover.ran.json", ran_text)).unwrap();
        let report = ranc::verify::verify(&model, &ran, &Default::default()).unwrap();
        let cert = ranc::verify::cert::Certificate::from_report(&model, &ran, &report).unwrap();
        let base = serde_json::to_vec(&cert).unwrap();
        // The ranks are most of the file: edit the head, where the fields are.
        let head = base.len().min(400);
        let mut bytes = mutate(&base[..head], &e);
        bytes.extend_from_slice(&base[head..]);
        if let Ok(c) = serde_json::from_slice::<ranc::verify::cert::Certificate>(&bytes) {
            let _ = ranc::verify::cert::check(&model, &ran, &c);
        }
    }

    /// A certificate with forced states (the small forced_contact spec, so the edits reach every
    /// field): refused or checked without a panic.
    #[test]
    fn mutated_forced_certificates_never_panic(e in edits()) {
        let path = "tests/specs/compile/forced_contact.bnet";
        let text = std::fs::read_to_string(path).unwrap();
        let model = ranc::spec::check_text(path, &text, &Default::default()).model.unwrap();
        let c = ranc::compile::compile(&model, &Default::default()).unwrap();
        let report = ranc::verify::verify(&model, &c.ran, &Default::default()).unwrap();
        let cert = ranc::verify::cert::Certificate::from_report(&model, &c.ran, &report).unwrap();
        assert!(!cert.forced.is_empty());
        let base = serde_json::to_vec(&cert).unwrap();
        let bytes = mutate(&base, &e);
        if let Ok(c2) = serde_json::from_slice::<ranc::verify::cert::Certificate>(&bytes) {
            let _ = ranc::verify::cert::check(&model, &c.ran, &c2);
        }
    }

    /// The world-file loader.
    #[test]
    fn mutated_worlds_get_errors_not_panics(pick in 0usize..2, e in edits()) {
        let path = ["specs/worlds/corridor.toml", "specs/worlds/seed7.toml"][pick];
        let base = std::fs::read(path).unwrap();
        let text = String::from_utf8_lossy(&mutate(&base, &e)).into_owned();
        if let Ok(w) = ranc::sim::world::World::from_toml(&text) {
            prop_assert!(w.validate().is_ok());
        }
    }
}
