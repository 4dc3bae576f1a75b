//! The command line end to end: exit codes, outputs, and files it writes.

use std::process::Command;

mod common;
use common::ranc;

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ranc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn check_exit_codes() {
    assert_eq!(ranc(&["check", "specs/rover.bnet"]).0, 0);
    let (code, _, err) = ranc(&["check", "tests/specs/fail/out_of_domain.bnet"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("E0012") && err.contains("out_of_domain.bnet:6:35"),
        "{err}"
    );
    assert_eq!(ranc(&["check", "no/such/file.bnet"]).0, 2);
    assert_eq!(ranc(&["check"]).0, 2);
    // Warnings alone exit 0.
    assert_eq!(ranc(&["check", "tests/specs/fail/warnings.bnet"]).0, 0);
}

#[test]
fn check_json_is_one_object_per_line() {
    let (code, out, _) = ranc(&["check", "--format", "json", "tests/specs/fail/type_mismatch.bnet"]);
    assert_eq!(code, 1);
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["code"], "E0014");
    assert_eq!(lines[0]["line"], 5);
}

#[test]
fn emit_model_writes_json() {
    let p = tmp("model.json");
    assert_eq!(
        ranc(&["check", "specs/rover.bnet", "--emit-model", p.to_str().unwrap()]).0,
        0
    );
    let m: ranc::Model = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    assert_eq!(m.n_valuations, 2592);
    assert_eq!(m.sensors.len(), 8);
}

#[test]
fn fmt_write_keeps_a_broken_file_intact() {
    let p = tmp("broken.bnet");
    let text = "spec s\nsensor x: bool\ngoal x &\n";
    std::fs::write(&p, text).unwrap();
    let (code, _, err) = ranc(&["fmt", "--write", p.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text);
    let ok = tmp("ok.bnet");
    std::fs::write(&ok, "spec s sensor x: bool goal x action a { when !x then x }").unwrap();
    assert_eq!(ranc(&["fmt", "--check", ok.to_str().unwrap()]).0, 1);
    assert_eq!(ranc(&["fmt", "--write", ok.to_str().unwrap()]).0, 0);
    assert_eq!(ranc(&["fmt", "--check", ok.to_str().unwrap()]).0, 0);
}

#[test]
fn verify_and_check_cert() {
    let cert = tmp("cert.json");
    let (code, out, _) = ranc(&[
        "verify",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--certificate",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    // The rover's progress (magnitudes and measures) breaks every cycle.
    assert!(out.contains("verdict: terminating"), "{out}");
    let (code, out, _) = ranc(&[
        "check-cert",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("accepted: the network is terminating"), "{out}");
    // A strong requirement fails a terminating network.
    let (code, out, _) = ranc(&[
        "verify",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--require",
        "strong",
    ]);
    assert_eq!(code, 1);
    assert!(
        out.contains("fail: --require strong, and the network is only terminating"),
        "{out}"
    );
    // A failing network exits 1 and shows its counterexample.
    let (code, out, _) = ranc(&["verify", "specs/arm.bnet", "specs/arm.ran.json", "--json"]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["report"]["verdict"], "uncovered");
    assert_eq!(v["report"]["counterexamples"][0]["region"][0], "fallen");
    // Bad input exits 2.
    assert_eq!(ranc(&["verify", "specs/rover.bnet", "specs/arm.ran.json"]).0, 2);
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let a = ranc(&["verify", "specs/vacuum.bnet", "specs/vacuum.ran.json", "--all"]);
    let b = ranc(&["verify", "specs/vacuum.bnet", "specs/vacuum.ran.json", "--all"]);
    assert_eq!(a, b);
    let c1 = tmp("c1.json");
    let c2 = tmp("c2.json");
    ranc(&[
        "verify",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--certificate",
        c1.to_str().unwrap(),
    ]);
    ranc(&[
        "verify",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--certificate",
        c2.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read(c1).unwrap(), std::fs::read(c2).unwrap());
}

#[test]
fn output_does_not_depend_on_the_number_of_threads() {
    let dir = tmp("threads");
    std::fs::create_dir_all(&dir).unwrap();
    let _ = std::fs::remove_file(dir.join("chain10.bnet"));
    let _ = std::fs::remove_file(dir.join("chain10.ran.json"));
    let d = dir.to_str().unwrap();
    assert_eq!(ranc(&["gen", "chain", "10", "--variant", "fair", "--out-dir", d]).0, 0);
    // Writing over existing files is refused.
    assert_eq!(ranc(&["gen", "chain", "10", "--out-dir", d]).0, 2);
    let spec = dir.join("chain10.bnet");
    let ran = dir.join("chain10.ran.json");
    let run = |threads: &str, cert: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_ranc"))
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "verify",
                spec.to_str().unwrap(),
                ran.to_str().unwrap(),
                "--all",
                "--certificate",
                cert,
            ])
            .output()
            .unwrap();
        (out.stdout.clone(), std::fs::read(cert).unwrap())
    };
    let one = run("1", dir.join("c1.json").to_str().unwrap());
    let two = run("2", dir.join("c2.json").to_str().unwrap());
    let four = run("4", dir.join("c4.json").to_str().unwrap());
    // Standard error says where the certificate went; compare the rest.
    let strip = |b: &[u8]| {
        String::from_utf8_lossy(b)
            .lines()
            .filter(|l| !l.starts_with("wrote "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&one.0), strip(&two.0));
    assert_eq!(strip(&one.0), strip(&four.0));
    assert_eq!(one.1, two.1);
    assert_eq!(one.1, four.1);
}

#[test]
fn compile_writes_a_network_that_verifies() {
    let out = tmp("rover.compiled.json");
    let dot = tmp("rover.dot");
    let cert = tmp("rover.cert.json");
    let (code, text, err) = ranc(&[
        "compile",
        "specs/rover.bnet",
        "-o",
        out.to_str().unwrap(),
        "--dot",
        dot.to_str().unwrap(),
        "--certificate",
        cert.to_str().unwrap(),
        "--stats",
    ]);
    assert_eq!(code, 0, "{text}{err}");
    assert!(
        text.contains("verdict: terminating") && text.contains("optimal:") && text.contains("LP solves"),
        "{text}"
    );
    let (code, v, _) = ranc(&["verify", "specs/rover.bnet", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{v}");
    let (code, c, _) = ranc(&[
        "check-cert",
        "specs/rover.bnet",
        out.to_str().unwrap(),
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{c}");
    let d = std::fs::read_to_string(&dot).unwrap();
    assert!(d.starts_with("digraph") && d.contains("move_forward(goal_dist = 0)"));
    // Same input, same bytes.
    let again = tmp("rover.compiled2.json");
    ranc(&["compile", "specs/rover.bnet", "-o", again.to_str().unwrap()]);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn compile_exit_codes() {
    let (code, text, _) = ranc(&["compile", "specs/arm.bnet"]);
    assert_eq!(code, 1);
    assert!(
        text.contains("no network exists") && text.contains("from: fallen"),
        "{text}"
    );
    // Spec errors exit 1, as `check` does.
    assert_eq!(ranc(&["compile", "tests/specs/fail/out_of_domain.bnet"]).0, 1);
    let (code, text, _) = ranc(&["compile", "tests/specs/compile/door.bnet", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["class"], "strong");
    assert_eq!(v["verdict"], "strong");
    assert_eq!(v["optimality"]["status"], "proven");
}

#[test]
fn no_bound_gives_the_same_network_with_more_nodes() {
    let nodes = |t: &str| -> u64 {
        let v: serde_json::Value = serde_json::from_str(t).unwrap();
        v["stats"]["search"]["nodes"].as_u64().unwrap()
    };
    let (_, with, _) = ranc(&["compile", "specs/rover.bnet", "--json"]);
    let (_, without, _) = ranc(&["compile", "specs/rover.bnet", "--json", "--no-bound"]);
    let a: serde_json::Value = serde_json::from_str(&with).unwrap();
    let b: serde_json::Value = serde_json::from_str(&without).unwrap();
    assert_eq!(a["behaviours"], b["behaviours"]);
    assert_eq!(a["literals"], b["literals"]);
    assert!(
        nodes(&with) < nodes(&without),
        "{} vs {}",
        nodes(&with),
        nodes(&without)
    );
}

#[test]
fn a_node_limit_labels_the_result() {
    let (code, text, _) = ranc(&["compile", "specs/rover.bnet", "--max-nodes", "40"]);
    // Either a network labelled as not proven, or no network yet: never a
    // silent claim of optimality.
    if code == 0 {
        assert!(text.contains("NOT PROVEN OPTIMAL"), "{text}");
    } else {
        assert_eq!(code, 1);
        assert!(text.contains("stopped"), "{text}");
    }
}

#[test]
fn a_stall_limit_labels_the_result_and_the_default_still_proves_the_rover() {
    // The rover's search finds its last better list early and needs more nodes to prove it; a
    // stall budget shorter than that stops it, and says so.
    let (code, text, _) = ranc(&["compile", "specs/rover.bnet", "--max-stall-nodes", "10", "--stats"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("NOT PROVEN OPTIMAL: stopped by the stall limit (nodes in a row without a better network)"),
        "{text}"
    );
    let (code, text, _) = ranc(&["compile", "specs/rover.bnet"]);
    assert_eq!(code, 0, "{text}");
    assert!(!text.contains("NOT PROVEN"), "{text}");
}

#[test]
fn partial_compiles_for_the_solvable_states() {
    let out = tmp("arm.partial.json");
    let cert = tmp("arm.partial.cert.json");
    let (code, text, _) = ranc(&[
        "compile",
        "specs/arm.bnet",
        "--partial",
        "-o",
        out.to_str().unwrap(),
        "--certificate",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("partial: for the states where some policy works: !fallen"),
        "{text}"
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["domain"], "!fallen");
    let (code, text, _) = ranc(&["verify", "specs/arm.bnet", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("partial network"));
    assert_eq!(
        ranc(&[
            "check-cert",
            "specs/arm.bnet",
            out.to_str().unwrap(),
            cert.to_str().unwrap()
        ])
        .0,
        0
    );
    // Without its domain the same network fails: the fallen states.
    let mut f: serde_json::Value = v.clone();
    f.as_object_mut().unwrap().remove("domain");
    let whole = tmp("arm.whole.json");
    std::fs::write(&whole, serde_json::to_string(&f).unwrap()).unwrap();
    assert_eq!(ranc(&["verify", "specs/arm.bnet", whole.to_str().unwrap()]).0, 1);
}

#[test]
fn simulate_runs_are_the_same_on_any_number_of_threads() {
    let net = tmp("rover.sim.json");
    assert_eq!(ranc(&["compile", "specs/rover.bnet", "-o", net.to_str().unwrap()]).0, 0);
    let run = |threads: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_ranc"))
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "simulate",
                "specs/rover.bnet",
                "--ran",
                net.to_str().unwrap(),
                "--runs",
                "24",
                "--seed",
                "5",
                "--json",
            ])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let one = run("1");
    assert_eq!(one, run("2"));
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    assert_eq!(v["runs"], 24);
    assert!(v["success_rate"].as_f64().unwrap() > 0.8);
    // A trace is written line by line, byte for byte the same each time.
    let t1 = tmp("t1.jsonl");
    let t2 = tmp("t2.jsonl");
    for t in [&t1, &t2] {
        ranc(&[
            "simulate",
            "specs/rover.bnet",
            "--ran",
            net.to_str().unwrap(),
            "--seed",
            "9",
            "--trace",
            t.to_str().unwrap(),
        ]);
    }
    assert_eq!(std::fs::read(&t1).unwrap(), std::fs::read(&t2).unwrap());
    // A bad world file is an input error.
    let bad = tmp("bad.toml");
    std::fs::write(&bad, "size = [10.0, 10.0]\nobject = [2.0, 8.0]\n").unwrap();
    let (code, _, err) = ranc(&[
        "simulate",
        "specs/rover.bnet",
        "--ran",
        net.to_str().unwrap(),
        "--world",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("missing field"), "{err}");
}

#[test]
fn learn_writes_a_spec_that_checks_and_is_deterministic() {
    let a = tmp("learned-a.bnet");
    let b = tmp("learned-b.bnet");
    for p in [&a, &b] {
        let _ = std::fs::remove_file(p);
        let (code, out, err) = ranc(&[
            "learn",
            "specs/learn/rover.bnet",
            "--samples",
            "3000",
            "--seed",
            "5",
            "--no-gate",
            "-o",
            p.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{out}{err}");
        assert!(out.contains("turn_right:") && err.contains("wrote"), "{out}{err}");
    }
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(text, std::fs::read_to_string(&b).unwrap(), "same seed, same spec");
    assert!(text.contains("action turn_right {") && text.contains("// support: "));
    assert_eq!(ranc(&["check", a.to_str().unwrap()]).0, 0);
    // An existing file is not overwritten without --force.
    let (code, _, err) = ranc(&[
        "learn",
        "specs/learn/rover.bnet",
        "--samples",
        "100",
        "-o",
        a.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&a).unwrap(), text);
}

#[test]
fn learn_rejects_a_sensor_the_simulator_lacks() {
    let p = tmp("sonar.bnet");
    std::fs::write(
        &p,
        "spec s\nsensor sonar: real >= 0\ngoal sonar = 0\naction turn_right\n",
    )
    .unwrap();
    let (code, _, err) = ranc(&["learn", p.to_str().unwrap(), "--samples", "10"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no sensor `sonar`") && err.contains("goal_heading"),
        "{err}"
    );
}

#[test]
fn simulate_faults_are_checked_and_adaptation_is_logged() {
    let (code, _, err) = ranc(&["simulate", "specs/rover.bnet", "--fault", "wobble@3"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown fault `wobble`"), "{err}");
    // World 9 with a gripper that fails half the time: pick_up contradicts
    // its rules twice, is relearned, and the mission completes.
    let (code, out, _) = ranc(&[
        "simulate",
        "specs/rover.bnet",
        "--seed",
        "9",
        "--fault",
        "flaky-pickup@0",
        "--adapt",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["summary"]["outcome"], "success", "{out}");
    assert_eq!(code, 0);
    let adaptations = v["adaptations"].as_array().expect("adaptations");
    assert_eq!(adaptations.len() as u64, v["summary"]["adaptations"].as_u64().unwrap());
    assert!(!adaptations.is_empty(), "{out}");
    assert_eq!(adaptations[0]["action"], "pick_up");
    assert_eq!(adaptations[0]["verdict"], "fair");
    assert!(!adaptations[0]["rules_after"].as_array().unwrap().is_empty());
}

/// The compiler issue's finding 1 (tests/specs/compile/strong_by_fair_search.bnet): with the strong
/// class's second phase cut short, the fair class's search finds the network and it is reported
/// strong, not proven; with the default budget the strong class's own search now proves it (7 958
/// second-phase nodes, where 900 362 were needed before the partial minimax bound).
#[test]
fn a_strong_network_found_by_the_fair_search_is_reported_strong() {
    let spec = "tests/specs/compile/strong_by_fair_search.bnet";
    let out = tmp("strong_by_fair.ran.json");
    let out = out.to_str().unwrap();
    let (code, text, err) = ranc(&["compile", spec, "-o", out, "--max-second-phase-nodes", "100"]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("found by the fair class's search"), "{text}");
    assert!(text.contains("verdict: strong"), "{text}");
    let (code, text, err) = ranc(&["compile", spec, "-o", out]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("optimal within the search space: strong network"),
        "{text}"
    );
    assert!(text.contains("3 behaviours, 0 stimulus literals"), "{text}");
}

/// `ranc learn` finds the simulator's invariant between the object's distance and bearing and
/// writes it into a spec that checks; with `--no-invariants` no invariant is written.
#[test]
fn learn_with_invariants_writes_the_simulators_invariant() {
    let with = tmp("learned-inv.bnet");
    let without = tmp("learned-noinv.bnet");
    for (p, flag) in [(&with, true), (&without, false)] {
        let _ = std::fs::remove_file(p);
        let mut args = vec![
            "learn",
            "specs/learn/rover.bnet",
            "--samples",
            "5000",
            "--no-gate",
            "-o",
            p.to_str().unwrap(),
        ];
        if !flag {
            args.push("--no-invariants");
        }
        let (code, out, err) = ranc(&args);
        assert_eq!(code, 0, "{out}{err}");
        assert_eq!(out.contains("invariants:"), flag, "{out}");
    }
    let text = std::fs::read_to_string(&with).unwrap();
    assert!(
        text.contains("\ninvariant obj_dist = 0 => obj_heading = 0  // learned:"),
        "{text}"
    );
    assert_eq!(ranc(&["check", with.to_str().unwrap()]).0, 0);
    assert!(!std::fs::read_to_string(&without).unwrap().contains("// learned: holds"));
}

/// The validation gate of `ranc learn`: after the random exploration and after each round the
/// learned spec is compiled and run on held-out missions, and a spec whose network fails there is
/// written with its failure in the output and in its header, never as a success. (3000 samples
/// leave the learned turns too sparse for any network: the failure path, in a second.)
#[test]
fn learn_reports_the_validation_gate_and_writes_a_failure_as_a_failure() {
    let p = tmp("learned-gate.bnet");
    let _ = std::fs::remove_file(&p);
    let (code, out, err) = ranc(&[
        "learn",
        "specs/learn/rover.bnet",
        "--samples",
        "3000",
        "--rounds",
        "1",
        "--round-missions",
        "10",
        "--gate-missions",
        "10",
        "--json",
        "-o",
        p.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["gate_passed"], false, "{out}");
    let rounds = v["rounds"].as_array().expect("rounds");
    assert!(!rounds.is_empty() && rounds[0]["samples"] == 3000, "{out}");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("// Validation gate FAILED (below 95% success)"), "{text}");
    assert_eq!(ranc(&["check", p.to_str().unwrap()]).0, 0);
    // Without forced progress the gate compiles as before it existed, and the header says so.
    let q = tmp("learned-gate-unforced.bnet");
    let _ = std::fs::remove_file(&q);
    let (code, out, err) = ranc(&[
        "learn",
        "specs/learn/rover.bnet",
        "--samples",
        "3000",
        "--rounds",
        "0",
        "--gate-missions",
        "10",
        "--no-forced-progress",
        "-o",
        q.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(&q).unwrap();
    assert!(
        text.lines()
            .next()
            .unwrap()
            .ends_with("--no-forced-progress`: 3000 transitions recorded in the rover simulator."),
        "{text}"
    );
    let (code, out, _) = ranc(&[
        "learn",
        "specs/learn/rover.bnet",
        "--samples",
        "3000",
        "--gate-missions",
        "10",
        "--rounds",
        "0",
    ]);
    assert_eq!(code, 0);
    assert!(
        out.contains("// Validation gate FAILED"),
        "the spec on standard output says it too"
    );
}

/// `--fault-file`: faults described by what they change. The built-in `reverse-turn` is two
/// `behaves_as` entries, so the file and the flag run the same mission; a bad file is an input
/// error that says where and what.
#[test]
fn a_fault_file_describes_faults_by_what_they_change() {
    let file = tmp("reverse-turn.toml");
    std::fs::write(
        &file,
        "[[fault]]\ntick = 200\naction = \"turn_right\"\nbehaves_as = \"turn_left\"\n\n[[fault]]\ntick = 200\naction = \"turn_left\"\nbehaves_as = \"turn_right\"\n",
    )
    .unwrap();
    let by_file = ranc(&[
        "simulate",
        "specs/rover.bnet",
        "--seed",
        "3",
        "--fault-file",
        file.to_str().unwrap(),
        "--json",
    ]);
    let by_flag = ranc(&[
        "simulate",
        "specs/rover.bnet",
        "--seed",
        "3",
        "--fault",
        "reverse-turn@200",
        "--json",
    ]);
    assert_eq!(by_file.1, by_flag.1);
    assert!(by_file.1.contains("\"outcome\""), "{}", by_file.1);
    let bad = tmp("bad-fault.toml");
    std::fs::write(
        &bad,
        "[[fault]]\ntick = 200\nsensor = \"sonar\"\nreads = \"inverted\"\n",
    )
    .unwrap();
    let (code, _, err) = ranc(&["simulate", "specs/rover.bnet", "--fault-file", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("fault 1: `sensor`: the plant has no sensor `sonar`"),
        "{err}"
    );
}

/// `ranc export`: every format from one command; the rover's tree and Promela model are the files
/// in docs/ byte for byte (docs/interop.md shows them; a change to either export shows up here).
#[test]
fn export_writes_each_format_and_the_rover_files_in_docs() {
    let (code, xml, err) = ranc(&[
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "btcpp",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(xml, std::fs::read_to_string("docs/rover.btcpp.xml").unwrap());
    let (code, pml, _) = ranc(&[
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "promela",
    ]);
    assert_eq!(code, 0);
    assert_eq!(pml, std::fs::read_to_string("docs/rover.pml").unwrap());
    let (code, json, _) = ranc(&["export", "specs/rover.bnet", "specs/rover.ran.json", "--format", "json"]);
    assert_eq!(code, 0);
    let file: ranc::ran::RanFile = serde_json::from_str(&json).unwrap();
    assert_eq!(file.behaviours.len(), 11);
    let (code, dot, _) = ranc(&["export", "specs/rover.bnet", "specs/rover.ran.json", "--format", "dot"]);
    assert_eq!(code, 0);
    assert!(dot.starts_with("digraph \"rover\""), "{dot}");
    let (code, states, _) = ranc(&[
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "states",
    ]);
    assert_eq!(code, 0);
    let rows: Vec<serde_json::Value> = states.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows.len(), 1512, "one row per state of the space");
    let fired = rows.iter().find(|r| !r["fires"].is_null()).unwrap();
    assert!(fired["fires"]["behaviour"].as_u64().unwrap() >= 1, "1-based: {fired}");
    assert!(fired["blackboard"]["goal_heading"].is_i64());
    // -o writes, says so, and does not overwrite without --force; never an input.
    let out = tmp("tree.xml");
    let out_s = out.to_str().unwrap();
    let _ = std::fs::remove_file(&out);
    let args = [
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "btcpp",
        "-o",
        out_s,
    ];
    let (code, _, err) = ranc(&args);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("verifies as `terminating`"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), xml);
    let (code, _, err) = ranc(&args);
    assert_eq!(code, 2);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    let mut forced = args.to_vec();
    forced.push("--force");
    assert_eq!(ranc(&forced).0, 0);
    let (code, _, err) = ranc(&[
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "dot",
        "-o",
        "specs/rover.ran.json",
        "--force",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("would be overwritten"), "{err}");
    // A failing network is exported with a warning: the export says what it does, not that it works.
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("specs/rover.ran.json").unwrap()).unwrap();
    file["behaviours"].as_array_mut().unwrap().remove(0);
    let broken = tmp("no-recovery.ran.json");
    std::fs::write(&broken, file.to_string()).unwrap();
    let (code, _, err) = ranc(&[
        "export",
        "specs/rover.bnet",
        broken.to_str().unwrap(),
        "--format",
        "promela",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("fails verification"), "{err}");
}

/// `ranc gen random SEED --ran FILE` also writes a random network (of any verdict) for the spec.
#[test]
fn gen_random_writes_a_network_on_request() {
    let ran = tmp("random1.ran.json");
    let _ = std::fs::remove_file(&ran);
    let (code, spec, err) = ranc(&["gen", "random", "1", "--ran", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(spec.starts_with("spec "), "{spec}");
    let file: ranc::ran::RanFile = serde_json::from_str(&std::fs::read_to_string(&ran).unwrap()).unwrap();
    assert!(!file.behaviours.is_empty());
    let (code, _, err) = ranc(&["gen", "random", "1", "--ran", ran.to_str().unwrap()]);
    assert_eq!(code, 2, "an existing file is not overwritten");
    assert!(err.contains("exists"), "{err}");
}

/// A robot that is not the rover, through every command: the warehouse picker of
/// specs/warehouse.bnet is checked, compiled, run 1000 times against a plant that follows its spec,
/// learned (its motions) from that plant, and exported.
#[test]
fn a_non_rover_spec_runs_through_every_command() {
    assert_eq!(ranc(&["check", "specs/warehouse.bnet"]).0, 0);
    let ran = tmp("warehouse.ran.json");
    let ran_s = ran.to_str().unwrap();
    let (code, out, err) = ranc(&["compile", "specs/warehouse.bnet", "-o", ran_s]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("verdict: fair"), "{out}");
    let (code, out, err) = ranc(&[
        "simulate",
        "specs/warehouse.bnet",
        "--ran",
        ran_s,
        "--plant",
        "spec",
        "--runs",
        "1000",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("runs: 1000; successes: 1000 (100.0%)"), "{out}");
    assert!(!out.contains("collisions"), "no rover statistics: {out}");
    // One run, with its trace: states as objects of sensor values, behaviours by name and 1-based index.
    let trace = tmp("warehouse.trace");
    let (code, out, _) = ranc(&[
        "simulate",
        "specs/warehouse.bnet",
        "--plant",
        "spec",
        "--seed",
        "4",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert!(out.contains("outcome: success;"), "{out}");
    let first: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&trace).unwrap().lines().next().unwrap()).unwrap();
    assert!(first["state"]["target_bearing"].is_string(), "{first}");
    // The rover simulator refuses it, and says what to do instead.
    let (code, _, err) = ranc(&["simulate", "specs/warehouse.bnet"]);
    assert_eq!(code, 2);
    assert!(err.contains("--plant spec"), "{err}");
    // Learning the motions from a plant that follows the full spec.
    let learned = tmp("warehouse.learned.bnet");
    let _ = std::fs::remove_file(&learned);
    let rounds_dir = tmp("warehouse-rounds");
    let _ = std::fs::remove_dir_all(&rounds_dir);
    let network = tmp("warehouse.learned.ran.json");
    let _ = std::fs::remove_file(&network);
    // The motions learned from 5000 transitions and one round, with `extra` options.
    let learn_with = |extra: &[&str]| -> Vec<String> {
        let base = [
            "learn",
            "specs/learn/warehouse.bnet",
            "--plant",
            "spec",
            "--plant-spec",
            "specs/warehouse.bnet",
            "--samples",
            "5000",
            "--rounds",
            "1",
        ];
        base.iter().chain(extra).map(|a| a.to_string()).collect()
    };
    let learn = learn_with(&[
        "--round-specs",
        rounds_dir.to_str().unwrap(),
        "--network",
        network.to_str().unwrap(),
        "-o",
        learned.to_str().unwrap(),
    ]);
    let learn: Vec<&str> = learn.iter().map(String::as_str).collect();
    let (code, out, err) = ranc(&learn);
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(&learned).unwrap();
    assert!(text.contains("Validation gate passed: 200 of 200"), "{text}");
    assert!(text.contains("action drive {"), "{text}");
    // The gate's network is written beside: it verifies against the written spec, and runs the
    // gate's missions as the header says.
    let (learned_s, network_s) = (learned.to_str().unwrap(), network.to_str().unwrap());
    let (code, out, err) = ranc(&["verify", learned_s, network_s]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = ranc(&[
        "simulate",
        learned_s,
        "--plant",
        "spec",
        "--plant-spec",
        "specs/warehouse.bnet",
        "--ran",
        network_s,
        "--seed",
        "1000001",
        "--runs",
        "200",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("successes: 200 (100.0%)"), "{out}");
    // Every round's spec is written beside, and checks; a second run does not overwrite them.
    for k in 0..2 {
        let round = rounds_dir.join(format!("round{k}.bnet"));
        assert_eq!(ranc(&["check", round.to_str().unwrap()]).0, 0, "{}", round.display());
    }
    let _ = std::fs::remove_file(&learned);
    let (code, _, err) = ranc(&learn);
    assert_eq!(code, 2);
    assert!(
        err.contains("warehouse.learned.ran.json") && err.contains("--force"),
        "{err}"
    );
    let _ = std::fs::remove_file(&network);
    let (code, _, err) = ranc(&learn);
    assert_eq!(code, 2);
    assert!(err.contains("round0.bnet") && err.contains("--force"), "{err}");
    // Judging every sample alike is an option, and the header names it.
    let alike = tmp("warehouse.alike.bnet");
    let _ = std::fs::remove_file(&alike);
    let alike_args = learn_with(&["--no-mission-evidence", "-o", alike.to_str().unwrap()]);
    let (code, out, err) = ranc(&alike_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(&alike).unwrap();
    assert!(text.lines().next().unwrap().contains("--no-mission-evidence"), "{text}");
    // Without the truth to follow, learning says what is missing.
    let (code, _, err) = ranc(&["learn", "specs/learn/warehouse.bnet", "--plant", "spec"]);
    assert_eq!(code, 2);
    assert!(err.contains("--plant-spec"), "{err}");
    // And the export for BehaviorTree.CPP.
    let (code, xml, _) = ranc(&["export", "specs/warehouse.bnet", ran_s, "--format", "btcpp"]);
    assert_eq!(code, 0);
    assert!(xml.contains("<grip name=\"grip\"/>"), "{xml}");
}

/// Faults from a file apply to the spec plant too: `turn_left` runs `turn_right`'s rules.
#[test]
fn a_fault_file_applies_to_the_spec_plant() {
    let faults = tmp("warehouse-faults.toml");
    std::fs::write(
        &faults,
        "[[fault]]\ntick = 0\naction = \"turn_left\"\nbehaves_as = \"turn_right\"\n",
    )
    .unwrap();
    let (code, out, err) = ranc(&[
        "simulate",
        "specs/warehouse.bnet",
        "--plant",
        "spec",
        "--runs",
        "200",
        "--fault-file",
        faults.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // Turning left now turns right: the network still gets there (the bearing sweeps round), but the
    // monitor sees transitions the spec does not predict.
    assert!(out.contains("unpredicted by action: turn_left"), "{out}");
}

/// A fair network that relies on fairness: `verify` says in how many states, and names the states on
/// idle cycles (the drive that may not shorten the distance, and the align after it).
#[test]
fn verify_counts_the_states_that_rely_on_fairness_and_names_the_idle_cycles() {
    let ran = tmp("progress_fair.ran.json");
    let spec = "tests/specs/compile/progress_fair.bnet";
    assert_eq!(ranc(&["compile", spec, "-o", ran.to_str().unwrap()]).0, 0);
    let (code, out, _) = ranc(&["verify", spec, ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("relies on fairness (every outcome eventually happens) in 2 states\n"),
        "{out}"
    );
    assert!(out.contains("2 states lie on idle cycles of at most 4 steps"), "{out}");
    assert!(out.contains("  idle cycles pass through: dist > 0\n"), "{out}");
    let (_, json, _) = ranc(&["verify", spec, ran.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["report"]["unbroken"]["n_states"], 2);
    assert_eq!(v["report"]["unbroken"]["n_idle"], 2);
    // The same spec with the drive's progress stated terminates: nothing of the kind is said.
    let ran2 = tmp("progress_dec.ran.json");
    let spec2 = "tests/specs/compile/progress_dec.bnet";
    assert_eq!(ranc(&["compile", spec2, "-o", ran2.to_str().unwrap()]).0, 0);
    let (_, out2, _) = ranc(&["verify", spec2, ran2.to_str().unwrap()]);
    assert!(
        out2.contains("verdict: terminating") && !out2.contains("idle cycles"),
        "{out2}"
    );
}

/// Where no terminating network exists, `compile` names the rules in the way: the drive that may
/// not shorten the distance and the align after it, each where the layers left a state undecided.
#[test]
fn compile_names_the_rules_in_the_way_of_termination() {
    let spec = "tests/specs/compile/progress_fair.bnet";
    let ran = tmp("progress_fair.blockers.ran.json");
    let (code, out, _) = ranc(&["compile", spec, "-o", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    let expected = "  in the way: of the 2 states the layers left undecided, the rules of each one's preferred action that lead to another of them (2 rules in all):
    tests/specs/compile/progress_fair.bnet:14: drive in 1 state (may increase dist; decreases nothing in 1): when aligned & dist > 0 then !aligned
    tests/specs/compile/progress_fair.bnet:18: align in 1 state (may increase dist; decreases nothing in 1): when !aligned then aligned
";
    assert!(out.contains(expected), "{out}");
    let (_, json, _) = ranc(&["compile", spec, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let b = &v["termination_blockers"];
    assert_eq!(b["undecided_states"], 2);
    assert_eq!(b["rules"], 2);
    assert_eq!(b["top"][0]["action"], "drive");
    assert_eq!(b["top"][0]["line"], 14);
    assert_eq!(b["top"][1]["may_increase"][0], "dist");
    // A spec whose network terminates has nothing in the way.
    let (_, json2, _) = ranc(&["compile", "tests/specs/compile/progress_dec.bnet", "--json"]);
    let v2: serde_json::Value = serde_json::from_str(&json2).unwrap();
    assert!(v2["termination_blockers"].is_null(), "{json2}");
}

/// A terminating policy that no network of the allowed stimuli realises: the compile builds a
/// decision list for it, says so, and the verifier finds it terminating; without the decision list
/// the compile runs again with one literal more, says so, and gets a terminating network too; with
/// both off the network is `fair` and the note says why.
#[test]
fn compile_widens_the_stimuli_to_realise_a_terminating_policy() {
    let spec = "tests/specs/compile/widen_literals.bnet";
    let ran = tmp("widen_literals.ran.json");
    let (code, out, _) = ranc(&["compile", spec, "--max-literals", "0", "-o", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("(no network of the search space realises it; this network is a decision list built for it, 3 behaviours with stimuli of up to 1 literal, beyond --max-literals)"),
        "{out}"
    );
    assert!(out.contains("verdict: terminating"), "{out}");
    let (_, json, _) = ranc(&["compile", spec, "--max-literals", "0", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["literals_widened"].is_null(), "{json}");
    assert_eq!(v["optimality"]["status"], "layered", "{json}");
    assert_eq!(v["optimality"]["exact"]["most_literals"], 1, "{json}");
    assert_eq!(v["decision_list"]["most_literals"], 1, "{json}");
    let (code, out, _) = ranc(&["compile", spec, "--max-literals", "0", "--no-exact-realisation"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("stimuli of up to 1 literal: with 0 (--max-literals) no network realised the terminating policy"),
        "{out}"
    );
    assert!(out.contains("verdict: terminating"), "{out}");
    let (_, json, _) = ranc(&[
        "compile",
        spec,
        "--max-literals",
        "0",
        "--no-exact-realisation",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["literals_widened"]["from"], 0);
    assert_eq!(v["literals_widened"]["to"], 1);
    let (code, off, _) = ranc(&[
        "compile",
        spec,
        "--max-literals",
        "0",
        "--max-literals-for-termination",
        "0",
        "--no-exact-realisation",
        "--json",
    ]);
    assert_eq!(code, 0, "{off}");
    let v: serde_json::Value = serde_json::from_str(&off).unwrap();
    assert_eq!(v["verdict"], "fair");
    assert!(v["literals_widened"].is_null());
    assert!(
        v["termination_note"].as_str().unwrap().contains(
            "a terminating policy built layer by layer exists, but no network of the search space realises it"
        ),
        "{off}"
    );
    let (code, _, err) = ranc(&["compile", spec, "--max-literals-for-termination", "7"]);
    assert_eq!(code, 2, "{err}");
}

/// A network that is `fair` only through a `possible` outcome: `verify` says that over the firm
/// outcomes alone every cycle is broken; where a firm cycle stays unbroken it says that instead,
/// and a spec without `possible` rules gets neither line.
#[test]
fn verify_says_whether_only_possible_outcomes_keep_a_network_from_terminating() {
    // Compiles `spec` to `ran`, then verifies it: the exit code, the text, and the JSON report.
    let compile_and_verify = |spec: &str, ran: &str| {
        let ran = tmp(ran);
        let ran = ran.to_str().unwrap();
        assert_eq!(ranc(&["compile", spec, "-o", ran]).0, 0, "{spec}");
        let (code, out, _) = ranc(&["verify", spec, ran]);
        let (_, json, _) = ranc(&["verify", spec, ran, "--json"]);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        (code, out, v)
    };
    let (code, out, v) = compile_and_verify(
        "tests/specs/compile/progress_possible.bnet",
        "progress_possible.ran.json",
    );
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("verdict: fair"), "{out}");
    assert!(
        out.contains("over its firm outcomes alone every cycle is broken: each cycle no quantity breaks passes through a `possible` outcome"),
        "{out}"
    );
    assert_eq!(v["report"]["unbroken"]["firm_terminating"], true, "{v}");
    // The drive of progress_fair.bnet states no progress: the firm cycle stays, whatever a
    // `possible` rule elsewhere adds.
    let fair = std::fs::read_to_string("tests/specs/compile/progress_fair.bnet").unwrap();
    let with_possible = tmp("progress_fair_possible.bnet");
    std::fs::write(
        &with_possible,
        fair.replace(
            "  when !aligned then aligned\n",
            "  when !aligned then aligned\n  possible when !aligned then dist = 0\n",
        ),
    )
    .unwrap();
    let (_, out2, v2) = compile_and_verify(with_possible.to_str().unwrap(), "progress_fair_possible.ran.json");
    assert!(
        out2.contains("over its firm outcomes alone some cycle is still unbroken"),
        "{out2}"
    );
    assert_eq!(v2["report"]["unbroken"]["firm_terminating"], false, "{v2}");
    // No `possible` rule: nothing said.
    let (_, out3, _) = compile_and_verify("tests/specs/compile/progress_fair.bnet", "progress_fair.firm.ran.json");
    assert!(!out3.contains("firm outcomes alone"), "{out3}");
}

#[test]
fn compile_takes_out_a_race_and_keep_races_keeps_it() {
    let spec = "tests/specs/compile/race_dead_ahead.bnet";
    let ran = tmp("race_dead_ahead.ran.json");
    let (code, out, _) = ranc(&["compile", spec, "-o", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("races: the fair network waited in 2 states on a race a deterministic plant can lose for ever"),
        "{out}"
    );
    assert!(out.contains("2 decisions changed in 1 round"), "{out}");
    assert!(out.contains("  races at: gh = 0 & oh <= 0 & od > 0 & !jam\n"), "{out}");
    assert!(out.contains("(NOT PROVEN the best network without races)"), "{out}");
    // The repaired network drives where both bearings are in the band; the verifier has checked it.
    let file = std::fs::read_to_string(&ran).unwrap();
    assert!(!file.contains("turn_left"), "{file}");
    let (_, json, _) = ranc(&["compile", spec, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["races"]["races"], 2);
    assert_eq!(v["races"]["changes"], 2);
    assert_eq!(v["optimality"]["status"], "race_free");
    // `--keep-races`: the fair objective's network, which turns left there and waits.
    let kept_ran = tmp("race_dead_ahead.kept.ran.json");
    let (code, kept, _) = ranc(&["compile", spec, "--keep-races", "-o", kept_ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{kept}");
    assert!(!kept.contains("races:"), "{kept}");
    assert!(kept.contains("turn_left(gh > 0)"), "{kept}");
    // The verifier finds the same races by itself, from the network and the spec (by the
    // behaviours' `until`, not the compiler's expected steps), and none in the repaired network.
    let (code, v, _) = ranc(&["verify", spec, kept_ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{v}");
    assert!(v.contains("2 states wait on a race"), "{v}");
    assert!(v.contains("  races at: gh = 0 & oh <= 0 & od > 0 & !jam\n"), "{v}");
    let (_, v, _) = ranc(&["verify", spec, ran.to_str().unwrap()]);
    assert!(v.contains("verdict: fair") && !v.contains("on a race"), "{v}");
    let (_, json, _) = ranc(&["verify", spec, kept_ran.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["report"]["unbroken"]["n_races"], 2);
}

/// A race through a `possible` outcome (the lander's reach on the way to the object): the compiler
/// changes the decision that undoes it and says so; `--keep-possible-races` keeps it; the verifier
/// finds it by itself in the kept network and not in the repaired one.
#[test]
fn compile_repairs_a_race_through_a_possible_outcome_and_verify_names_it() {
    let spec = "tests/specs/compile/race_possible_lander.bnet";
    let ran = tmp("race_possible_lander.ran.json");
    let kept_ran = tmp("race_possible_lander.kept.ran.json");
    let (code, out, _) = ranc(&["compile", spec, "-o", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("races: the fair network waited in 1 state on a race through a `possible` outcome"),
        "{out}"
    );
    assert!(out.contains("1 decision changed in 1 round"), "{out}");
    assert!(out.contains("  races at: lander > 0 & od > 0 & !dust\n"), "{out}");
    let (code, kept, _) = ranc(&[
        "compile",
        spec,
        "--keep-possible-races",
        "-o",
        kept_ran.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{kept}");
    assert!(!kept.contains("races:"), "{kept}");
    assert!(kept.contains("back(lander > 0)"), "{kept}");
    let (_, v, _) = ranc(&["verify", spec, kept_ran.to_str().unwrap()]);
    assert!(
        v.contains("1 state waits on a race through a `possible` outcome"),
        "{v}"
    );
    assert!(
        v.contains("  races through a possible outcome at: lander > 0 & od > 0 & !dust\n"),
        "{v}"
    );
    let (_, v, _) = ranc(&["verify", spec, ran.to_str().unwrap()]);
    assert!(v.contains("verdict: fair") && !v.contains("on a race"), "{v}");
    let (_, json, _) = ranc(&["verify", spec, kept_ran.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["report"]["unbroken"]["n_possible_races"], 1);
    assert_eq!(v["report"]["unbroken"]["n_races"], 0);
}

/// Forced progress: the arrival is only `possible`, so no state away from the goal has a firm way
/// to it; the compiler decides them so that no run can stay there (`--no-forced-progress`: no
/// network), the verifier finds the same states by itself, and its certificate is checked.
#[test]
fn compile_and_verify_forced_progress() {
    let spec = "tests/specs/compile/forced_contact.bnet";
    let ran = tmp("forced_contact.ran.json");
    let (code, out, _) = ranc(&["compile", spec, "-o", ran.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("forced progress: 6 states have no firm way to the goal; the network decides all of them"),
        "{out}"
    );
    assert!(out.contains("  forced at: d > 0\n"), "{out}");
    let (_, json, _) = ranc(&["compile", spec, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["forced"]["n_states"], 6);
    assert_eq!(v["forced"]["n_left"], 0);
    let (code, off, err) = ranc(&["compile", spec, "--no-forced-progress"]);
    assert_ne!(code, 0, "{off}");
    assert!(
        format!("{off}{err}").contains("no network exists: from 6 states"),
        "{off}{err}"
    );
    let cert = tmp("forced_contact.cert.json");
    let (code, v, _) = ranc(&[
        "verify",
        spec,
        ran.to_str().unwrap(),
        "--certificate",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{v}");
    assert!(v.contains("verdict: fair"), "{v}");
    assert!(
        v.contains("6 states have no firm way to the goal")
            && v.contains("cycles through 4 states that fairness carries a run out of"),
        "{v}"
    );
    let (_, json, _) = ranc(&["verify", spec, ran.to_str().unwrap(), "--json"]);
    let j: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(j["report"]["n_forced"], 6);
    let (code, checked, _) = ranc(&["check-cert", spec, ran.to_str().unwrap(), cert.to_str().unwrap()]);
    assert_eq!(code, 0, "{checked}");
    // Without its forced states the certificate proves nothing.
    let mut c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    c["forced"] = serde_json::json!([]);
    c["forced_sieve"] = serde_json::json!([]);
    let forged = tmp("forced_contact.forged.json");
    std::fs::write(&forged, c.to_string()).unwrap();
    let (code, _, _) = ranc(&["check-cert", spec, ran.to_str().unwrap(), forged.to_str().unwrap()]);
    assert_ne!(code, 0);
}

/// A livelocked run says on which loop the plant came back, one row per step with the state's
/// values, so that a user sees where the network goes round.
#[test]
fn simulate_prints_the_loop_of_a_livelock() {
    let net = tmp("rover.noplan.json");
    assert_eq!(ranc(&["compile", "specs/rover.bnet", "-o", net.to_str().unwrap()]).0, 0);
    // The network without its planning and mapping behaviours drives into the corridor's rock
    // again and again.
    let mut ran: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&net).unwrap()).unwrap();
    ran["behaviours"]
        .as_array_mut()
        .unwrap()
        .retain(|b| b["action"] != "plan_path" && b["action"] != "write_obstacle");
    std::fs::write(&net, serde_json::to_string_pretty(&ran).unwrap()).unwrap();
    let (code, out, err) = ranc(&[
        "simulate",
        "specs/rover.bnet",
        "--ran",
        net.to_str().unwrap(),
        "--world",
        "specs/worlds/corridor.toml",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("outcome: livelock"), "{out}");
    assert!(
        out.contains("livelock: the plant came back to the same readings on this loop of "),
        "{out}"
    );
    // The table's head: the behaviour, then every sensor.
    assert!(
        out.lines()
            .any(|l| l.starts_with("  behaviour ") && l.contains(" goal_heading ") && l.ends_with(" map_updated")),
        "{out}"
    );
}

/// The acceptance of learning all five motor actions, as far as one seed shows it: with the
/// defaults (seed 1) the learned rover-all spec's network passes the validation gate (95% of 200
/// held-out missions) and verifies `terminating`, and `ranc compile` of the written spec gives the
/// gate's network back, `terminating` too.
#[test]
fn learning_all_five_motor_actions_passes_the_gate() {
    let spec = tmp("rover-all.learned.bnet");
    let net = tmp("rover-all.gate.ran.json");
    let again = tmp("rover-all.compiled.ran.json");
    for p in [&spec, &net, &again] {
        let _ = std::fs::remove_file(p);
    }
    let (code, out, err) = ranc(&[
        "learn",
        "specs/learn/rover-all.bnet",
        "--json",
        "-o",
        spec.to_str().unwrap(),
        "--network",
        net.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["gate_passed"], true, "{out}");
    let kept = &v["rounds"][v["kept_round"].as_u64().unwrap() as usize]["gate"];
    assert!(kept["success_rate"].as_f64().unwrap() >= 0.95, "{kept}");
    // A learned claim tolerates a tenth of its own samples against it, so a held-out mission may
    // contradict one now and then; never more than one check in a thousand.
    let contradicted = kept["magnitude_contradictions"].as_u64().unwrap();
    assert!(
        contradicted * 1000 <= kept["magnitude_checked"].as_u64().unwrap(),
        "{kept}"
    );
    // Since the planner keeps a rover without the object out of the lander's reach (session 22),
    // seed 1's network is `terminating`, and no header line says otherwise.
    assert_eq!(kept["verdict"], "terminating", "{kept}");
    assert_eq!(kept["livelocks"], 0, "{kept}");
    let text = std::fs::read_to_string(&spec).unwrap();
    assert!(
        !text
            .lines()
            .any(|l| l.starts_with("// The gate's network is not terminating")),
        "{text}"
    );
    // The gate compiles without repairing races through `possible` outcomes, within its budget of
    // 20 000 nodes, without widening the stimuli, and partially: so does this (with the default
    // 200 000 nodes the search may find a list it did not).
    let (code, out, err) = ranc(&[
        "compile",
        spec.to_str().unwrap(),
        "--keep-possible-races",
        "--max-literals-for-termination",
        "0",
        "--partial",
        "--max-nodes",
        "20000",
        "-o",
        again.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(std::fs::read(&net).unwrap(), std::fs::read(&again).unwrap());
    // And the acceptance's `ranc compile --partial` (races repaired, the full budget). Since the
    // learner splits rules at a distance's zero class (session 24), seed 1's rules give a policy
    // on the lander without the object too, where valid plans seldom bring the rover, and the
    // network is whole: no domain left out.
    let (code, out, err) = ranc(&[
        "compile",
        spec.to_str().unwrap(),
        "--partial",
        "--require",
        "terminating",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(!out.contains("partial network"), "{out}");
}

/// `--explain-termination` names the `possible` rule without which the layers build a terminating
/// policy, by its line, in the text and in the JSON.
#[test]
fn compile_explains_what_keeps_a_network_from_terminating() {
    let spec = tmp("slip.bnet");
    std::fs::write(
        &spec,
        "spec slip\nsensor d: real >= 0\nsensor foot: bool\nsensor lamp: bool\ngoal d = 0\naction step {\n  when d > 0 then foot = *, d > 0, dec d\n  when d > 0 then d = 0\n  possible when d > 0 & foot then !foot, d > 0, inc d\n  possible when d > 0 then d = 0, lamp\n}\n",
    )
    .unwrap();
    let path = spec.to_str().unwrap();
    let (code, text, _) = ranc(&["compile", path, "--explain-termination"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("explained: without this `possible` rule the layers decide every state:")
            && text.contains(&format!("{path}:9: step: possible when d > 0 & foot then")),
        "{text}"
    );
    let (_, json, _) = ranc(&["compile", path, "--explain-termination", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["possible_rules_in_the_way"]["found"], "rules");
    assert_eq!(v["possible_rules_in_the_way"]["rules"][0]["line"], 9);
    // Without the flag, nothing of it.
    let (_, plain, _) = ranc(&["compile", path]);
    assert!(!plain.contains("explained:"), "{plain}");
}
