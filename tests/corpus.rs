//! The spec corpus: valid specs in specs/ (and their networks), failing
//! specs in tests/specs/fail/ with the expected diagnostics in a header,
//! and snapshots of the rendered diagnostics beside them.
//!
//! A header line reads `// expect: error E0012 @ 6:35` (severity, code,
//! line:column of the primary label). Set RANC_BLESS=1 to rewrite the
//! `.stderr` snapshots after a deliberate change.

use ranc::diag::{render_plain, Severity};
use ranc::spec::{self, CheckOptions};
use std::fs;
use std::path::{Path, PathBuf};

fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {dir}: {e}"))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.to_string_lossy().ends_with(ext))
        .collect();
    v.sort();
    v
}

fn check_file(path: &Path) -> spec::Checked {
    let name = path.to_string_lossy().replace('\\', "/");
    let bytes = fs::read(path).expect("readable");
    let (src, diags) = spec::source_from_bytes(&name, bytes);
    spec::check_source(src, diags, &CheckOptions::default())
}

#[test]
fn valid_specs_check_without_errors() {
    let specs = files("specs", ".bnet");
    assert!(
        specs.len() >= 3,
        "the corpus has the rover and at least two more domains"
    );
    for p in specs {
        let c = check_file(&p);
        let errors: Vec<_> = c.diags.iter().filter(|d| d.is_error()).collect();
        assert!(
            errors.is_empty(),
            "{}: {}",
            p.display(),
            render_plain(&c.source, &c.diags)
        );
        assert!(c.model.is_some());
        // Valid specs are kept free of warnings too.
        assert!(
            c.diags.is_empty(),
            "{}: {}",
            p.display(),
            render_plain(&c.source, &c.diags)
        );
    }
}

#[test]
fn networks_in_specs_verify_as_their_header_says() {
    for p in files("specs", ".ran.json") {
        let fname = p.file_name().unwrap().to_string_lossy().to_string();
        let stem = fname.split('.').next().unwrap();
        let spec_path = p.with_file_name(format!("{stem}.bnet"));
        let model = check_file(&spec_path).model.expect("spec checks");
        let text = fs::read_to_string(&p).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let expect = json["expect"]
            .as_str()
            .unwrap_or_else(|| panic!("{fname} has an `expect` field"));
        let ran = ranc::ran::load(&model, &ranc::Source::new(fname.clone(), text)).expect("network loads");
        let report = ranc::verify::verify(&model, &ran, &Default::default()).expect("verifies");
        assert_eq!(report.verdict.as_str(), expect, "{fname}");
    }
}

struct Expect {
    severity: Severity,
    code: String,
    line: usize,
    col: usize,
}

fn expectations(text: &str) -> Vec<Expect> {
    text.lines()
        .filter_map(|l| l.strip_prefix("// expect: "))
        .map(|rest| {
            let parts: Vec<&str> = rest.split_whitespace().collect();
            assert_eq!(parts.len(), 4, "bad expect line: {rest}");
            let severity = match parts[0] {
                "error" => Severity::Error,
                "warning" => Severity::Warning,
                s => panic!("bad severity {s}"),
            };
            let (l, c) = parts[3].split_once(':').expect("line:col");
            Expect {
                severity,
                code: parts[1].to_string(),
                line: l.parse().unwrap(),
                col: c.parse().unwrap(),
            }
        })
        .collect()
}

#[test]
fn failing_specs_report_the_expected_diagnostics() {
    let specs = files("tests/specs/fail", ".bnet");
    assert!(specs.len() >= 15);
    for p in specs {
        let text = String::from_utf8_lossy(&fs::read(&p).unwrap()).into_owned();
        let expected = expectations(&text);
        assert!(!expected.is_empty(), "{} has no expect header", p.display());
        let c = check_file(&p);
        let got: Vec<(Severity, String, usize, usize)> = c
            .diags
            .iter()
            .map(|d| {
                let (l, col) = d.primary_span().map(|s| c.source.line_col(s.start)).unwrap_or((0, 0));
                (d.severity, d.code.as_str().to_string(), l, col)
            })
            .collect();
        for e in &expected {
            assert!(
                got.iter()
                    .any(|g| g.0 == e.severity && g.1 == e.code && g.2 == e.line && g.3 == e.col),
                "{}: expected {:?} {} at {}:{}, got {:?}\n{}",
                p.display(),
                e.severity,
                e.code,
                e.line,
                e.col,
                got,
                render_plain(&c.source, &c.diags)
            );
        }
        // Every error is one the header expects.
        for g in got.iter().filter(|g| g.0 == Severity::Error) {
            assert!(
                expected.iter().any(|e| e.code == g.1 && e.line == g.2 && e.col == g.3),
                "{}: unexpected error {:?}\n{}",
                p.display(),
                g,
                render_plain(&c.source, &c.diags)
            );
        }
        let expects_error = expected.iter().any(|e| e.severity == Severity::Error);
        assert_eq!(c.has_errors(), expects_error, "{}", p.display());
    }
}

#[test]
fn rendered_diagnostics_match_snapshots() {
    let outputs = files("tests/specs/fail", ".bnet").into_iter().map(|p| {
        let c = check_file(&p);
        (p.with_extension("stderr"), render_plain(&c.source, &c.diags))
    });
    match_snapshots(outputs);
}

/// Compares each output with the snapshot file beside it (or writes it, under `RANC_BLESS=1`),
/// and fails with every mismatch.
fn match_snapshots(outputs: impl IntoIterator<Item = (PathBuf, String)>) {
    let bless = std::env::var_os("RANC_BLESS").is_some();
    let mut mismatches = Vec::new();
    for (snap, got) in outputs {
        if bless {
            fs::write(&snap, &got).unwrap();
            continue;
        }
        let want = fs::read_to_string(&snap)
            .unwrap_or_else(|_| panic!("missing snapshot {}; run with RANC_BLESS=1", snap.display()));
        if want != got {
            mismatches.push(format!("{}:\n--- want\n{want}\n--- got\n{got}", snap.display()));
        }
    }
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
}

/// The expected compile outcome of a spec: a `// expect: strong|terminating|fair|
/// infeasible` header line, or a sidecar file `NAME.expect` (the rover's
/// spec is kept exactly as the paper's example is written).
fn compile_expectation(path: &Path, text: &str) -> Option<String> {
    let header = text
        .lines()
        .filter_map(|l| l.strip_prefix("// expect: "))
        .map(|s| s.trim().to_string())
        .find(|s| matches!(s.as_str(), "strong" | "terminating" | "fair" | "infeasible"));
    header.or_else(|| {
        fs::read_to_string(path.with_extension("expect"))
            .ok()
            .map(|s| s.trim().to_string())
    })
}

/// The compiled network's counterexamples as `ranc compile` prints them.
fn cycle_table(model: &ranc::Model, c: &ranc::compile::Compiled) -> String {
    c.report
        .counterexamples
        .iter()
        .enumerate()
        .map(|(i, cex)| ranc::verify::render::counterexample(model, &c.ran, i + 1, cex))
        .collect()
}

#[test]
fn specs_compile_as_their_header_says() {
    let mut checked = 0;
    // A fair network's cycle that no quantity breaks, snapshot beside the spec (`NAME.cycle`).
    let mut fair_snapshots = Vec::new();
    for p in files("specs", ".bnet")
        .into_iter()
        .chain(files("tests/specs/compile", ".bnet"))
    {
        let text = fs::read_to_string(&p).unwrap();
        let expect =
            compile_expectation(&p, &text).unwrap_or_else(|| panic!("{} has no expected outcome", p.display()));
        let model = check_file(&p).model.expect("checks");
        let got = match ranc::compile::compile(&model, &Default::default()) {
            Ok(c) => {
                assert!(
                    c.report.verdict.is_pass(),
                    "{}: the compiled network must verify",
                    p.display()
                );
                if c.report.verdict == ranc::verify::Verdict::Fair {
                    fair_snapshots.push((p.clone(), cycle_table(&model, &c)));
                }
                c.report.verdict.as_str().to_string()
            }
            Err(ranc::compile::Failure::NoPolicy { .. }) => "infeasible".to_string(),
            Err(_) => "no network in the search space".to_string(),
        };
        assert_eq!(got, expect, "{}", p.display());
        checked += 1;
    }
    assert!(checked >= 7);
    match_snapshots(
        fair_snapshots
            .into_iter()
            .map(|(p, table)| (p.with_extension("cycle"), table)),
    );
}
