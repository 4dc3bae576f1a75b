//! The BehaviorTree.CPP v4 export, checked against the real library: tests/interop/btcpp_check.py
//! loads each exported tree into BehaviorTree.CPP (the `behaviortreepy` wheel, installed by
//! .ci/run) and checks that the action it runs equals the one ranc's executor fires, in every state
//! and along closed-loop runs of a toy plant that follows the spec: for the networks in specs/ and
//! 100 random networks from `ranc gen random SEED --ran FILE`.
//!
//! Where the wheel cannot be imported the test says so and passes, unless `RANC_REQUIRE_BTCPP`
//! is set (.ci/run sets it when the wheel installed), when it fails.

use std::path::Path;
use std::process::Command;

#[test]
fn behaviortree_cpp_runs_the_action_ranc_fires_in_every_state() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut args: Vec<String> = vec![
        root.join("tests/interop/btcpp_check.py").to_string_lossy().into(),
        env!("CARGO_BIN_EXE_ranc").into(),
    ];
    for name in ["rover", "arm", "vacuum"] {
        args.push(root.join(format!("specs/{name}.bnet")).to_string_lossy().into());
        args.push(root.join(format!("specs/{name}.ran.json")).to_string_lossy().into());
    }
    args.extend(["--random".to_string(), "100".to_string()]);
    let out = match Command::new("python3").args(&args).output() {
        Ok(out) => out,
        Err(e) => {
            assert!(
                std::env::var_os("RANC_REQUIRE_BTCPP").is_none(),
                "RANC_REQUIRE_BTCPP is set but python3 cannot run: {e}"
            );
            eprintln!("SKIPPED: python3 cannot run ({e})");
            return;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(77) {
        assert!(
            std::env::var_os("RANC_REQUIRE_BTCPP").is_none(),
            "RANC_REQUIRE_BTCPP is set but behaviortreepy cannot be imported:\n{text}"
        );
        eprintln!("SKIPPED: {text}(pip install behaviortreepy==0.1.4 to run this test)");
        return;
    }
    assert!(out.status.success(), "{text}");
    eprintln!("{text}");
    assert!(text.contains("agrees with ranc on 103 networks"), "{text}");
}
