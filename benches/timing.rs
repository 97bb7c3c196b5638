//! Time-law benchmark: TOPP-RA `optimal` on a 5-joint path, 500 grid points
//! (target: at most 2 ms), with the standard limits and with five extra
//! force-like second-order constraints as the inverse dynamics adds them.

use boomplan::timing::optimal;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "shared/timing_problem.rs"]
mod timing_problem;
use timing_problem::problem;

fn bench(cr: &mut Criterion) {
    for (name, forces) in [
        ("optimal 500 pts standard", false),
        ("optimal 500 pts + forces", true),
    ] {
        let c = problem(forces);
        let t = optimal(&c).unwrap();
        eprintln!(
            "{name}: T = {:.3} s, tightening {:.4}, solves {}",
            t.law.duration(),
            t.diagnostics.tightening,
            t.diagnostics.solves
        );
        cr.bench_function(name, |b| b.iter(|| optimal(black_box(&c)).unwrap()));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
