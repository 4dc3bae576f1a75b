//! Compile time: the rover and the chain family of growing size, with and
//! without the covering bounds. Run: `cargo bench --bench compile`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use ranc::compile::{compile, search::SearchOptions, CompileOptions};
use ranc::gen::{chain, Chain};
use ranc::spec::{check_text, CheckOptions};
use std::time::Duration;

fn options(use_bound: bool) -> CompileOptions {
    CompileOptions {
        search: SearchOptions {
            use_bound,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("compile");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    let rover = std::fs::read_to_string("specs/rover.bnet").expect("rover spec");
    let model = check_text("rover.bnet", &rover, &CheckOptions::default())
        .model
        .expect("checks");
    for (label, bound) in [("bound", true), ("no-bound", false)] {
        g.bench_with_input(BenchmarkId::new(format!("rover/{label}"), 2592), &bound, |b, &bound| {
            b.iter(|| compile(&model, &options(bound)).expect("compiles"))
        });
    }
    // The fair chain is left out: from 6 sensors on, no network of the
    // search space realises its optimal policy (see docs/performance.md).
    for variant in [Chain::Strong] {
        for n in [6usize, 8, 10, 12] {
            let (spec, _) = chain(n, variant);
            let model = check_text("chain.bnet", &spec, &CheckOptions::default())
                .model
                .expect("checks");
            for (label, bound) in [("bound", true), ("no-bound", false)] {
                let id = BenchmarkId::new(format!("chain-{variant:?}/{label}").to_lowercase(), 1u64 << n);
                g.bench_with_input(id, &bound, |b, &bound| {
                    b.iter(|| compile(&model, &options(bound)).expect("compiles"))
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
