//! SPIN as a second opinion on `ranc verify`: the Promela export of a closed loop, checked by SPIN
//! (Debian's `spin` package, installed by .ci/run), must agree with ranc's verdict under the mapping
//! of docs/interop.md:
//! - `uncovered` or `stuck` <=> the safety run (`./pan`) reports errors (an assertion);
//! - otherwise `strong` <=> the non-progress run (`cc -DNP`, `./pan -l`) finds no cycle, and
//!   `terminating`, `fair` and `trap` <=> it finds one.
//!
//! Without `spin` or `cc` on PATH the test says so and passes, unless `RANC_REQUIRE_SPIN` is set
//! (CI sets it), when it fails.

use ranc::gen::{random_ran, random_spec, RandomSize};
use ranc::spec::{check_text, CheckOptions};
use ranc::verify::{verify, Verdict, VerifyOptions};
use ranc::{Model, Source};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn have(program: &str) -> bool {
    Command::new(program)
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success() || !o.stdout.is_empty())
}

fn spin_available() -> bool {
    let ok = have("spin") && Command::new("cc").arg("--version").output().is_ok();
    if !ok {
        assert!(
            std::env::var_os("RANC_REQUIRE_SPIN").is_none(),
            "RANC_REQUIRE_SPIN is set but `spin` or `cc` is not on PATH (apt-get install spin gcc)"
        );
        eprintln!("SKIPPED: `spin` or `cc` is not on PATH; install Debian's `spin` package to run this test");
    }
    ok
}

/// What SPIN says about a closed loop.
#[derive(Debug, PartialEq, Eq)]
struct SpinAnswer {
    safety_errors: bool,
    /// `None` when the safety run already failed (the cycle run is not needed).
    cycle: Option<bool>,
}

fn run(dir: &Path, program: &str, args: &[&str]) -> String {
    let out = Command::new(program)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() || program == "./pan",
        "{program} {args:?} failed in {}:\n{text}",
        dir.display()
    );
    text
}

fn errors(pan_output: &str) -> bool {
    assert!(
        !pan_output.contains("max search depth too small"),
        "the search was cut short:\n{pan_output}"
    );
    let n = pan_output
        .split("errors: ")
        .nth(1)
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no error count in pan's output:\n{pan_output}"));
    n > 0
}

/// Exports, compiles and runs both checks in a fresh directory.
fn ask_spin(model: &Model, ran: &ranc::ran::Ran, dir: &Path) -> SpinAnswer {
    std::fs::create_dir_all(dir).unwrap();
    let pml = ranc::export::promela::model_text(model, ran).expect("small enough to export");
    std::fs::write(dir.join("loop.pml"), pml).unwrap();
    run(dir, "spin", &["-a", "loop.pml"]);
    run(dir, "cc", &["-O0", "-w", "-o", "pan", "pan.c"]);
    let safety_errors = errors(&run(dir, "./pan", &["-m1000000"]));
    let cycle = if safety_errors {
        None
    } else {
        run(dir, "cc", &["-O0", "-w", "-DNP", "-o", "pan", "pan.c"]);
        Some(errors(&run(dir, "./pan", &["-l", "-m1000000"])))
    };
    let _ = std::fs::remove_dir_all(dir);
    SpinAnswer { safety_errors, cycle }
}

/// What SPIN must say, given ranc's verdict.
fn expected(v: Verdict) -> SpinAnswer {
    match v {
        Verdict::Uncovered | Verdict::Stuck => SpinAnswer {
            safety_errors: true,
            cycle: None,
        },
        Verdict::Strong => SpinAnswer {
            safety_errors: false,
            cycle: Some(false),
        },
        Verdict::Terminating | Verdict::Fair | Verdict::Trap => SpinAnswer {
            safety_errors: false,
            cycle: Some(true),
        },
    }
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("ranc-spin-{}-{name}", std::process::id()))
}

/// Random small (spec, network) pairs, from seeds in order: a random network on every spec that
/// checks and, on every third, the compiled one (so that passing verdicts are common too).
fn pairs(n_wanted: usize) -> Vec<(String, Model, ranc::ran::Ran)> {
    let mut out = Vec::new();
    for seed in 0u64.. {
        if out.len() >= n_wanted {
            break;
        }
        let size = RandomSize {
            magnitudes: seed % 2 == 1,
            ..RandomSize::default()
        };
        let text = random_spec(seed, size);
        let Some(model) = check_text("random.bnet", &text, &CheckOptions::default()).model else {
            continue;
        };
        let file = random_ran(&model, seed, 5);
        let json = serde_json::to_string(&file).unwrap();
        if let Ok(ran) = ranc::ran::load(&model, &Source::new("random.ran.json", json)) {
            out.push((format!("random spec {seed}, random network"), model.clone(), ran));
        }
        if seed % 3 == 0 {
            if let Ok(c) = ranc::compile::compile(&model, &Default::default()) {
                out.push((format!("random spec {seed}, compiled network"), model, c.ran));
            }
        }
    }
    out
}

#[test]
fn spin_agrees_with_ranc_verify_on_random_pairs() {
    if !spin_available() {
        return;
    }
    let pairs = pairs(120);
    let results: Vec<(String, Verdict, SpinAnswer)> = pairs
        .par_iter()
        .enumerate()
        .map(|(k, (name, model, ran))| {
            let verdict = verify(model, ran, &VerifyOptions::default()).expect("small").verdict;
            let answer = ask_spin(model, ran, &scratch(&k.to_string()));
            (name.clone(), verdict, answer)
        })
        .collect();
    let disagreements: Vec<String> = results
        .iter()
        .filter(|(_, v, a)| *a != expected(*v))
        .map(|(name, v, a)| format!("{name}: ranc says {}, SPIN {a:?}", v.as_str()))
        .collect();
    assert!(disagreements.is_empty(), "{disagreements:#?}");
    // Every kind of answer occurs, so that the agreement means something.
    let count = |f: &dyn Fn(Verdict) -> bool| results.iter().filter(|(_, v, _)| f(*v)).count();
    let strong = count(&|v| v == Verdict::Strong);
    let cyclic = count(&|v| matches!(v, Verdict::Terminating | Verdict::Fair));
    let unsafe_ = count(&|v| matches!(v, Verdict::Uncovered | Verdict::Stuck));
    let trap = count(&|v| v == Verdict::Trap);
    eprintln!(
        "{} pairs agree: {strong} strong, {cyclic} terminating or fair, {unsafe_} uncovered or stuck, {trap} trap",
        results.len()
    );
    assert!(results.len() >= 100);
    assert!(
        strong >= 5 && cyclic >= 5 && unsafe_ >= 5 && trap >= 1,
        "{strong} {cyclic} {unsafe_} {trap}"
    );
}

#[test]
fn spin_agrees_with_ranc_verify_on_every_network_in_specs() {
    if !spin_available() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs");
    let mut checked = 0;
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".ran.json"))
        .collect();
    entries.sort();
    for ran_path in entries {
        let spec_path = PathBuf::from(ran_path.to_string_lossy().replace(".ran.json", ".bnet"));
        let text = std::fs::read_to_string(&spec_path).unwrap();
        let model = check_text(&spec_path.to_string_lossy(), &text, &CheckOptions::default())
            .model
            .expect("the spec checks");
        let json = std::fs::read_to_string(&ran_path).unwrap();
        let ran = ranc::ran::load(&model, &Source::new("x.ran.json", json)).expect("the network loads");
        let verdict = verify(&model, &ran, &VerifyOptions::default()).unwrap().verdict;
        let name = ran_path.file_name().unwrap().to_string_lossy().to_string();
        let answer = ask_spin(&model, &ran, &scratch(&name));
        assert_eq!(answer, expected(verdict), "{name}: ranc says {}", verdict.as_str());
        checked += 1;
    }
    assert!(checked >= 3, "{checked} networks in specs/");
}
