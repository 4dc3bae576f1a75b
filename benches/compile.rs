//! Compile time: the rover (with and without the covering bounds), the chain family up to 18
//! sensors, the learned rover spec as the learner wrote it on 2026-12-14 (benches/rover.learned-2026-12-14.bnet, kept fixed so that the figures stay comparable: the current docs/rover.learned.bnet takes 31 s), and the recompile an adaptation runs
//! (the model a reverse-turn mission relearned, compiled with the adaptation's budgets).
//! Run: `cargo bench --bench compile`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use ranc::adapt::{adapt_compile_options, AdaptOptions, Adapter};
use ranc::compile::{compile, search::SearchOptions, CompileOptions};
use ranc::exec::Supervisor;
use ranc::gen::{chain, Chain};
use ranc::sim::{self, world::GenParams, world::World, SimOptions};
use ranc::spec::{check_text, CheckOptions};
use ranc::Model;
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

fn model_of(name: &str, text: &str) -> Model {
    check_text(name, text, &CheckOptions::default()).model.expect("checks")
}

/// The model the adaptation of a reverse-turn mission ends with (the first seed from 1 whose
/// mission adapts and recompiles from scratch).
fn adapted_rover(rover: &Model) -> Model {
    let ran = compile(rover, &CompileOptions::default()).expect("compiles").ran;
    let opts = SimOptions {
        max_ticks: 20_000,
        keep_trace: false,
        fault: Some("reverse-turn@200".parse().expect("fault")),
        faults: Vec::new(),
    };
    for seed in 1..50 {
        let world = World::generate(seed, &GenParams::default());
        let mut adapter = Adapter::new(&AdaptOptions {
            seed,
            designer_actions: sim::DESIGNER_ACTIONS.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        });
        sim::simulate_with(rover, &ran, &world, &opts, Some(&mut adapter as &mut dyn Supervisor)).expect("runs");
        if adapter.log.iter().any(|a| !a.reused_network && a.verdict.is_some()) {
            if let Some(m) = adapter.model {
                return m;
            }
        }
    }
    panic!("no mission of seeds 1 to 49 recompiled")
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("compile");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    let rover = model_of(
        "rover.bnet",
        &std::fs::read_to_string("specs/rover.bnet").expect("rover spec"),
    );
    for (label, bound) in [("bound", true), ("no-bound", false)] {
        g.bench_with_input(BenchmarkId::new(format!("rover/{label}"), 2592), &bound, |b, &bound| {
            b.iter(|| compile(&rover, &options(bound)).expect("compiles"))
        });
    }
    // The fair chain is left out: from 6 sensors on, no network of the
    // search space realises its optimal policy (see docs/performance.md).
    for n in [6usize, 8, 10, 12, 14, 16, 18] {
        let (spec, _) = chain(n, Chain::Strong);
        let model = model_of("chain.bnet", &spec);
        let bounds: &[(&str, bool)] = if n <= 12 {
            &[("bound", true), ("no-bound", false)]
        } else {
            &[("bound", true)]
        };
        for &(label, bound) in bounds {
            let id = BenchmarkId::new(format!("chain-strong/{label}"), 1u64 << n);
            g.bench_with_input(id, &bound, |b, &bound| {
                b.iter(|| compile(&model, &options(bound)).expect("compiles"))
            });
        }
    }
    let learned = model_of(
        "rover.learned-2026-12-14.bnet",
        &std::fs::read_to_string("benches/rover.learned-2026-12-14.bnet").expect("learned spec"),
    );
    g.bench_function("learned-rover", |b| {
        b.iter(|| compile(&learned, &CompileOptions::default()).expect("compiles"))
    });
    // The same learner with `--rates` (2026-12-18): every rule with `rate K of N` and `ticks T`, so the
    // expected objective is weighed.
    let rated = model_of(
        "rover.learned-rates-2026-12-18.bnet",
        &std::fs::read_to_string("benches/rover.learned-rates-2026-12-18.bnet").expect("learned spec"),
    );
    g.bench_function("learned-rover-rates", |b| {
        b.iter(|| compile(&rated, &CompileOptions::default()).expect("compiles"))
    });
    // All five motor actions learned (`ranc learn specs/learn/rover-all.bnet`, seed 1, 2026-12-18): a
    // fair network with one race taken out (docs/compiler.md, "Races"), and the same without the repair.
    let all = model_of(
        "rover-all.learned-2026-12-18.bnet",
        &std::fs::read_to_string("benches/rover-all.learned-2026-12-18.bnet").expect("learned spec"),
    );
    g.bench_function("learned-rover-all", |b| {
        b.iter(|| compile(&all, &CompileOptions::default()).expect("compiles"))
    });
    let keep_races = CompileOptions {
        repair_races: false,
        ..Default::default()
    };
    g.bench_function("learned-rover-all-keep-races", |b| {
        b.iter(|| compile(&all, &keep_races).expect("compiles"))
    });
    // Seed 1's spec of session 14 (the defaults of then): its first phase's bound proves 12 behaviours
    // and the lists found have 48, so the search ends by the stall limit (`--max-stall-nodes`);
    // without it the search ran its whole 200 000 nodes (about 30 s). Then the race repair, with
    // the races through `possible` outcomes.
    let stalled = model_of(
        "rover-all.seed1-2026-12-18.bnet",
        &std::fs::read_to_string("benches/rover-all.seed1-2026-12-18.bnet").expect("learned spec"),
    );
    g.bench_function("learned-rover-all-seed1-stall", |b| {
        b.iter(|| compile(&stalled, &CompileOptions::default()).expect("compiles"))
    });
    // The spec `ranc learn specs/learn/rover-all.bnet --seed 3` writes after its first round: no state
    // away from the object has a firm way to it, and the network exists by forced progress alone.
    let forced = model_of(
        "rover-all.round1-seed3-2026-12-18.bnet",
        &std::fs::read_to_string("benches/rover-all.round1-seed3-2026-12-18.bnet").expect("round spec"),
    );
    g.bench_function("learned-rover-all-round1-forced", |b| {
        b.iter(|| compile(&forced, &CompileOptions::default()).expect("compiles"))
    });
    // `ranc learn specs/learn/rover-all.bnet --seed 17` of session 24 before its last change: the
    // layers build a terminating policy that no network of stimuli of 2 literals realises, and the
    // compile builds a decision list for it (`compile::exact`; partial: the lander without the
    // object has no policy). Before, the widened compile took about 40 s and found none.
    let listed = model_of(
        "rover-all.seed17-2026-12-25.bnet",
        &std::fs::read_to_string("benches/rover-all.seed17-2026-12-25.bnet").expect("learned spec"),
    );
    let partial = CompileOptions {
        partial: true,
        ..Default::default()
    };
    g.bench_function("learned-rover-all-decision-list", |b| {
        b.iter(|| compile(&listed, &partial).expect("compiles"))
    });
    let adapted = adapted_rover(&rover);
    g.bench_function("adaptation-recompile", |b| {
        b.iter(|| compile(&adapted, &adapt_compile_options()).expect("compiles"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
