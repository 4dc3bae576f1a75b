//! Hostile input and limits, command by command: each case found by the
//! fuzzing campaign of the hostile-input issue ends with a clear error, never
//! a panic (exit 101), an abort, or a file of the user's lost.

use std::process::{Command, Stdio};

mod common;
use common::ranc;

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ranc-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, text: &str) -> String {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn numeric_flags_out_of_range_are_usage_errors() {
    for t in ["1e20", "NaN", "-1", "0", "inf", "ten"] {
        for cmd in [
            vec!["compile", "specs/arm.bnet", &format!("--timeout={t}")],
            vec![
                "verify",
                "specs/arm.bnet",
                "specs/arm.ran.json",
                &format!("--timeout={t}"),
            ],
        ] {
            let (code, _, err) = ranc(&cmd);
            assert_eq!(code, 2, "{cmd:?}: {err}");
            assert!(err.contains("--timeout"), "{err}");
        }
    }
    for cmd in [
        vec!["learn", "specs/learn/rover.bnet", "--samples", "4294967296"],
        vec!["learn", "specs/learn/rover.bnet", "--samples", "18446744073709551615"],
        vec!["simulate", "specs/rover.bnet", "--runs", "4294967296"],
        vec!["simulate", "specs/rover.bnet", "--max-ticks", "0"],
        vec!["check", "specs/rover.bnet", "--max-states", "4294967297"],
        vec!["compile", "specs/rover.bnet", "--max-nodes", "0"],
    ] {
        let (code, _, err) = ranc(&cmd);
        assert_eq!(code, 2, "{cmd:?}: {err}");
        assert!(err.contains("is not in"), "{err}");
    }
}

#[test]
fn a_spec_without_actions_is_a_warning_and_no_network() {
    let spec = write("noact.bnet", "spec empty\nsensor x: bool\ngoal x\n");
    let (code, _, err) = ranc(&["check", &spec]);
    assert_eq!(code, 0);
    assert!(err.contains("W0106") && err.contains("no actions"), "{err}");
    let (code, out, _) = ranc(&["compile", &spec]);
    assert_eq!(code, 1);
    assert!(out.contains("no network exists"), "{out}");
}

#[test]
fn names_of_any_length_are_shortened_for_display_and_kept_in_json() {
    let name = "a".repeat(70_000);
    let spec = write(
        "long.bnet",
        &format!("spec t\nsensor x: bool\ngoal x\naction {name} {{ when !x then x }}\n"),
    );
    let (code, out, _) = ranc(&["compile", &spec]);
    assert_eq!(code, 0);
    assert!(
        out.contains("...") && out.lines().all(|l| l.len() < 400),
        "a table line is too long"
    );
    let (code, out, _) = ranc(&["compile", &spec, "--json"]);
    assert_eq!(code, 0);
    assert!(out.contains(&name));
}

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    // More output than a pipe buffers, so that the write meets the closed
    // pipe whenever the reader goes.
    let mut text = String::from("spec big\nsensor x: 0..9\ngoal x = 9\naction a {\n");
    for _ in 0..20_000 {
        text.push_str("  when x = 0 then x = 1\n");
    }
    text.push_str("}\n");
    let spec = write("pipe.bnet", &text);
    let mut child = Command::new(env!("CARGO_BIN_EXE_ranc"))
        .args(["fmt", &spec])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101));
}

#[test]
fn no_output_overwrites_an_input_or_another_output() {
    let spec = write("guard.bnet", &std::fs::read_to_string("specs/arm.bnet").unwrap());
    let ran = write(
        "guard.ran.json",
        &std::fs::read_to_string("specs/arm.ran.json").unwrap(),
    );
    let before = std::fs::read(&spec).unwrap();
    let hard = dir().join("guard-hard.bnet");
    let _ = std::fs::remove_file(&hard);
    std::fs::hard_link(&spec, &hard).unwrap();
    let hard = hard.to_str().unwrap().to_string();
    let out = dir().join("guard-out.json").to_str().unwrap().to_string();
    for cmd in [
        vec!["compile", &spec, "-o", &spec],
        vec!["compile", &spec, "--dot", &hard],
        vec!["compile", &spec, "--certificate", &spec],
        vec!["compile", &spec, "-o", &out, "--certificate", &out],
        vec!["verify", &spec, &ran, "--certificate", &ran],
        vec!["check", &spec, "--emit-model", &spec],
        vec!["simulate", "specs/rover.bnet", "--trace", "specs/rover.bnet"],
        vec![
            "learn",
            "specs/learn/rover.bnet",
            "-o",
            "specs/learn/rover.bnet",
            "--force",
        ],
    ] {
        let (code, _, err) = ranc(&cmd);
        assert_eq!(code, 2, "{cmd:?}: {err}");
        assert!(
            err.contains("would be overwritten") || err.contains("same file"),
            "{err}"
        );
    }
    assert_eq!(std::fs::read(&spec).unwrap(), before);
}

#[test]
fn gen_chain_writes_both_files_or_neither() {
    let d = dir().join("chain");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("chain4.ran.json"), "mine").unwrap();
    let (code, _, err) = ranc(&["gen", "chain", "4", "--out-dir", d.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(!d.join("chain4.bnet").exists(), "half a pair was written");
    assert_eq!(std::fs::read_to_string(d.join("chain4.ran.json")).unwrap(), "mine");
}

#[test]
fn an_empty_domain_is_an_error_not_a_vacuous_pass() {
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("specs/arm.ran.json").unwrap()).unwrap();
    file["domain"] = "false".into();
    let ran = write("empty-domain.ran.json", &serde_json::to_string_pretty(&file).unwrap());
    let (code, _, err) = ranc(&["verify", "specs/arm.bnet", &ran, "--require", "strong"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("E0022"), "{err}");
}

#[test]
fn non_finite_numbers_in_world_files_are_refused() {
    let base = "size = [10.0, 10.0]\nobject = [2.0, 8.0]\ngoal = [8.0, 2.0]\n[start]\nx = 2.0\ny = 2.0\nheading = ";
    for (name, text) in [
        ("nan-heading.toml", format!("{base}nan\n")),
        (
            "inf-rock.toml",
            format!("{base}0.0\n[[rocks]]\nx = inf\ny = 3.0\nr = 0.5\n"),
        ),
    ] {
        let w = write(name, &text);
        let (code, _, err) = ranc(&["simulate", "specs/rover.bnet", "--world", &w]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains("finite"), "{err}");
    }
}

#[test]
fn the_smallest_integer_is_a_valid_literal() {
    let spec = write(
        "min.bnet",
        "spec m\nsensor x: -9223372036854775808..-9223372036854775807\ngoal x = -9223372036854775808\naction a { when x = -9223372036854775807 then x = -9223372036854775808 }\n",
    );
    let (code, _, err) = ranc(&["check", &spec]);
    assert_eq!(code, 0, "{err}");
    let spec = write(
        "min2.bnet",
        "spec m\nsensor x: bool\ngoal x\naction a { when x = -9223372036854775809 then x }\n",
    );
    let (code, _, err) = ranc(&["check", &spec]);
    assert_eq!(code, 1);
    assert!(err.contains("E0003"), "{err}");
}

#[test]
fn exit_codes_follow_the_table() {
    // A limit stops the compiler before any network: 3, with the limit named.
    let (code, out, _) = ranc(&[
        "compile",
        "specs/rover.bnet",
        "--max-nodes",
        "1",
        "--max-second-phase-nodes",
        "1",
    ]);
    assert_eq!(code, 3, "{out}");
    assert!(out.contains("stopped by the node limit"), "{out}");
    // Spec errors: 1 on every command that reads a spec.
    for cmd in ["compile", "simulate", "learn"] {
        assert_eq!(ranc(&[cmd, "tests/specs/fail/out_of_domain.bnet"]).0, 1, "{cmd}");
    }
    assert_eq!(
        ranc(&["verify", "tests/specs/fail/out_of_domain.bnet", "specs/arm.ran.json"]).0,
        1
    );
    // Every run of a batch fails: a negative answer.
    let (code, out, _) = ranc(&["simulate", "specs/rover.bnet", "--runs", "2", "--max-ticks", "1"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("successes: 0"), "{out}");
}

#[cfg(unix)]
#[test]
fn fmt_write_keeps_the_users_file() {
    use std::os::unix::fs::PermissionsExt;
    let messy = "spec  t\nsensor x:bool\ngoal x\naction a {when !x then x}\n";
    let spec = write("keep.bnet", messy);
    std::fs::set_permissions(&spec, std::fs::Permissions::from_mode(0o754)).unwrap();
    let link = dir().join("keep-link.bnet");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&spec, &link).unwrap();
    let hard = dir().join("keep-hard.bnet");
    let _ = std::fs::remove_file(&hard);
    std::fs::hard_link(&spec, &hard).unwrap();
    let users_tmp = format!("{spec}.ranc-fmt.tmp");
    std::fs::write(&users_tmp, "mine").unwrap();
    let (code, _, err) = ranc(&["fmt", "--write", link.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(),
        "the link stays a link"
    );
    let formatted = std::fs::read_to_string(&spec).unwrap();
    assert!(formatted.contains("sensor x: bool"), "{formatted}");
    assert_eq!(
        std::fs::read_to_string(&hard).unwrap(),
        formatted,
        "the hard link sees the change"
    );
    assert_eq!(std::fs::metadata(&spec).unwrap().permissions().mode() & 0o777, 0o754);
    assert_eq!(std::fs::read_to_string(&users_tmp).unwrap(), "mine");
    // A file with check errors is left untouched.
    let bad = write("keep-bad.bnet", "spec  t\nsensor x:bool\ngoal y\n");
    let (code, _, err) = ranc(&["fmt", "--write", &bad]);
    assert_eq!(code, 1);
    assert!(err.contains("not rewritten"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&bad).unwrap(),
        "spec  t\nsensor x:bool\ngoal y\n"
    );
}

#[test]
fn a_timeout_stops_every_phase_of_compile_and_verify() {
    let d = dir().join("timeout");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let (code, _, err) = ranc(&[
        "gen",
        "chain",
        "16",
        "--variant",
        "fair",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let spec = d.join("chain16.bnet");
    let ran = d.join("chain16.ran.json");
    // A millisecond is over before the first phase ends.
    let (code, out, _) = ranc(&["compile", spec.to_str().unwrap(), "--timeout", "0.001"]);
    assert_eq!(code, 3, "{out}");
    assert!(
        out.contains("stopped by the time limit during the policy phase"),
        "{out}"
    );
    let (code, _, err) = ranc(&[
        "verify",
        spec.to_str().unwrap(),
        ran.to_str().unwrap(),
        "--timeout",
        "0.001",
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("time limit"), "{err}");
    // check-cert has a deadline too.
    let cert = d.join("chain16.cert.json");
    let (code, _, err) = ranc(&[
        "verify",
        spec.to_str().unwrap(),
        ran.to_str().unwrap(),
        "--certificate",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let paths = [spec.to_str().unwrap(), ran.to_str().unwrap(), cert.to_str().unwrap()];
    let (code, out, _) = ranc(&["check-cert", paths[0], paths[1], paths[2]]);
    assert_eq!(code, 0, "{out}");
    let (code, _, err) = ranc(&["check-cert", paths[0], paths[1], paths[2], "--timeout", "0.000001"]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("time limit"), "{err}");
    // The memory estimate refuses before allocating.
    let (code, _, err) = ranc(&[
        "verify",
        spec.to_str().unwrap(),
        ran.to_str().unwrap(),
        "--max-memory",
        "1",
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("memory limit"), "{err}");
    let (code, out, _) = ranc(&["compile", spec.to_str().unwrap(), "--max-memory", "1"]);
    assert_eq!(code, 3, "{out}");
    assert!(
        out.contains("stopped by the memory limit during the policy phase"),
        "{out}"
    );
    assert!(out.contains("--max-memory"), "{out}");
}

/// Under a small address-space limit an oversized verification is a clear
/// limit error (exit 3), never an allocation abort: the memory budget never
/// exceeds three quarters of `ulimit -v`.
#[cfg(unix)]
#[test]
fn an_address_space_limit_gives_a_limit_error_not_an_abort() {
    let d = dir().join("ulimit");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let (code, _, err) = ranc(&["gen", "chain", "26", "--out-dir", d.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let script = format!(
        "ulimit -v 1500000; exec '{}' verify --max-states 4294967296 '{}' '{}'",
        env!("CARGO_BIN_EXE_ranc"),
        d.join("chain26.bnet").display(),
        d.join("chain26.ran.json").display()
    );
    let out = Command::new("sh").args(["-c", &script]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("memory limit"), "{err}");
}
