//! End-to-end `solve` benchmark (the pipeline of interface.md "Commands" in
//! process): `problems/pump-42m5-slab` (the default boom, 14 m slab pour,
//! shaped law, hydraulic actuator, 17.3 s of motion and 8 s settle) with
//! the boom file's settings, as `boomplan solve` runs it.
//!
//! * `solve/pump-42m5-slab`: path to outcome (everything rendered, nothing
//!   written); the stage wall times of `report.json` are printed once;
//! * `solve/pump-42m5-slab+write`: the same and the six output files
//!   written to a temporary folder (`SolveOutcome::write`).
//!
//! The `boomplan solve` process of the same problem is timed by
//! `examples/cost_curve.rs` (target 0.1 s median, issue 15).

use boomplan::config::load_boom;
use boomplan::pipeline::{SolveOptions, solve};
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::Path;

fn bench(cr: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/pump-42m5-slab");
    let boom = dir.join("boom.toml");
    let path = dir.join("path.csv");
    let spec = load_boom(&boom).expect("the slab problem's boom file loads");
    let o = SolveOptions::from_spec(&spec);
    let src = boom.display().to_string();
    let first = solve(&spec, &src, &path, &o).expect("the slab problem solves");
    let w = &first.report.wall_time_s;
    eprintln!(
        "pump-42m5-slab: motion {:.2} s, {} simulation steps; wall read {:.1} ms, plan {:.1} ms, time law {:.1} ms, sampled plan {:.1} ms, simulation {:.1} ms, before output {:.1} ms",
        first.duration_s,
        first.report.simulation.steps,
        1e3 * w.read,
        1e3 * w.plan,
        1e3 * w.timing,
        1e3 * w.forces,
        1e3 * w.simulate,
        1e3 * w.total_before_output
    );
    let mut g = cr.benchmark_group("solve");
    g.sample_size(20);
    g.bench_function("pump-42m5-slab", |b| {
        b.iter(|| solve(&spec, &src, &path, &o).expect("solves"))
    });
    let out = tempfile::tempdir().expect("a temporary folder");
    let out_dir = out.path().join("slab");
    g.bench_function("pump-42m5-slab+write", |b| {
        b.iter(|| {
            solve(&spec, &src, &path, &o)
                .expect("solves")
                .write(&out_dir)
                .expect("writes")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
