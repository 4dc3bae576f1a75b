//! Recompile time after one action's rules change, as in run-time
//! adaptation: incremental (`adapt::recompile`, which keeps the old network
//! when it still verifies) against compiling from scratch.
//! Run: `cargo bench --bench recompile`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use ranc::adapt::recompile;
use ranc::compile::{compile, CompileOptions};
use ranc::spec::{check_text, CheckOptions};
use std::time::Duration;

fn model(text: &str) -> ranc::Model {
    check_text("rover.bnet", text, &CheckOptions::default())
        .model
        .expect("checks")
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("recompile");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    let rover = std::fs::read_to_string("specs/rover.bnet").expect("rover spec");
    let base = model(&rover);
    let old = compile(&base, &CompileOptions::default()).expect("compiles").ran;
    // pick_up relearned under flaky-pickup: it may knock the object away.
    let flaky = model(&rover.replace(
        "action pick_up {",
        "action pick_up {\n  when obj_dist = 0 & !carrying then obj_dist > 0",
    ));
    // turn_right relearned under reverse-turn: it now turns left.
    let tr = rover.find("action turn_right {").expect("turn_right");
    let tl = rover.find("action turn_left {").expect("turn_left");
    let end = rover[tl..].find("\n}\n").expect("end") + tl + 3;
    let left_rules = rover[tl..end].replace("action turn_left {", "action turn_right {");
    let reversed = model(&format!("{}{}{}", &rover[..tr], left_rules, &rover[tl..]));
    for (label, m) in [("pick_up-relearned", &flaky), ("turn_right-relearned", &reversed)] {
        g.bench_with_input(BenchmarkId::new("incremental", label), m, |b, m| {
            b.iter(|| recompile(m, &old, &CompileOptions::default()).expect("compiles"))
        });
        g.bench_with_input(BenchmarkId::new("scratch", label), m, |b, m| {
            b.iter(|| compile(m, &CompileOptions::default()).expect("compiles"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
