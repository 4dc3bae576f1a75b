//! Verifier throughput: states per second on the chain family (2^n states)
//! and on the rover. Run: `cargo bench --bench verify`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use ranc::gen::{chain, Chain};
use ranc::spec::{check_text, CheckOptions};
use ranc::verify::{verify, VerifyOptions};
use ranc::Source;
use std::time::Duration;

fn load(spec: &str, ran: &str) -> (ranc::Model, ranc::ran::Ran) {
    let model = check_text(
        "bench.bnet",
        spec,
        &CheckOptions {
            max_states: 1 << 28,
            ..Default::default()
        },
    )
    .model
    .expect("checks");
    let ran = ranc::ran::load(&model, &Source::new("bench.json", ran.to_string())).expect("loads");
    (model, ran)
}

/// The spec with `measure work` and `dec work` on every rule.
fn with_measure(spec: &str) -> String {
    spec.lines()
        .map(|l| {
            if l.starts_with("goal ") {
                format!("measure work\n{l}")
            } else if l.trim_start().starts_with("when ") {
                format!("{l}, dec work")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn bench_chain(c: &mut Criterion) {
    let mut g = c.benchmark_group("verify_chain");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(2));
    let opts = VerifyOptions {
        max_states: 1 << 28,
        ..Default::default()
    };
    for (variant, label, measure) in [
        (Chain::Strong, "strong", false),
        (Chain::Fair, "fair", false),
        // The fair chain with a measure every rule decreases: terminating, so the termination check
        // (labelled loop and SIEVE) runs in full.
        (Chain::Fair, "fair_measure", true),
    ] {
        for n in [12usize, 16, 20, 24] {
            let (spec, ran) = chain(n, variant);
            let spec = if measure { with_measure(&spec) } else { spec };
            let (model, ran) = load(&spec, &ran);
            g.throughput(Throughput::Elements(1 << n));
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter(|| verify(&model, &ran, &opts).expect("verdict"))
            });
        }
    }
    g.finish();
}

fn bench_rover(c: &mut Criterion) {
    let spec = std::fs::read_to_string("specs/rover.bnet").expect("rover spec");
    let ran = std::fs::read_to_string("specs/rover.ran.json").expect("rover network");
    let (model, ran) = load(&spec, &ran);
    c.bench_function("verify_rover", |b| {
        b.iter(|| verify(&model, &ran, &VerifyOptions::default()).expect("verdict"))
    });
}

criterion_group!(benches, bench_chain, bench_rover);
criterion_main!(benches);
