//! Cost of one dynamics evaluation (model.md section 4).
//!
//! * `forward/5x2`: `dynamics::forward` (M, h, gravity, elastic, Cholesky
//!   solve) of the embedded default boom (5 links, 2 modes each);
//! * `forward/10x4`: the same for a 10-link, 4-mode boom made from the default
//!   boom's sections;
//! * `gravity/5x2`: the gravity-only `evaluate(.., Parts::Gravity)` used by
//!   statics;
//! * `energies/5x2`: `dynamics::energies` (kinetic link by link, elastic,
//!   gravity), what every simulated output sample computes;
//! * `scaling/<links>x<modes>`: `forward` for 1, 2, 3, 5, 8 and 12 links at
//!   2 and 4 modes (cost against the number of coordinates).

use boomplan::config::default_boom;
use boomplan::model::dynamics::{Parts, energies, evaluate, forward};
use boomplan::model::{Model, Workspace};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "shared/chain.rs"]
mod chain;
use chain::{boom, state};

fn bench_forward(c: &mut Criterion) {
    let mut g = c.benchmark_group("forward");
    for (name, model) in [
        (
            "5x2",
            Model::new(&default_boom()).expect("default boom builds"),
        ),
        ("10x4", boom(10, 4)),
    ] {
        let mut ws = Workspace::new(&model);
        let (z, zd, tau) = state(&model);
        g.bench_function(name, |b| {
            b.iter(|| forward(&model, &mut ws, black_box(&z), black_box(&zd), &tau))
        });
    }
    g.finish();
    let mut g = c.benchmark_group("gravity");
    let model = Model::new(&default_boom()).expect("default boom builds");
    let mut ws = Workspace::new(&model);
    let (z, zd, _) = state(&model);
    g.bench_function("5x2", |b| {
        b.iter(|| evaluate(&model, &mut ws, black_box(&z), &zd, Parts::Gravity))
    });
    g.finish();
    let mut g = c.benchmark_group("energies");
    g.bench_function("5x2", |b| {
        b.iter(|| energies(&model, &mut ws, black_box(&z), black_box(&zd)))
    });
    g.finish();
}

fn bench_scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    for modes in [2, 4] {
        for n in [1, 2, 3, 5, 8, 12] {
            let model = boom(n, modes);
            let mut ws = Workspace::new(&model);
            let (z, zd, tau) = state(&model);
            let id = BenchmarkId::from_parameter(format!("{n}x{modes}_ndof{}", model.ndof));
            g.bench_function(id, |b| {
                b.iter(|| forward(&model, &mut ws, black_box(&z), black_box(&zd), &tau))
            });
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2))
        .sample_size(40);
    targets = bench_forward, bench_scaling
}
criterion_main!(benches);
