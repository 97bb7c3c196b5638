//! Time-law benchmark: TOPP-RA `optimal` on a 5-joint path, 500 grid points
//! (target: at most 2 ms), with the standard limits and with five extra
//! force-like second-order constraints as the inverse dynamics adds them;
//! and the `shaped` law on the standard limits scored on closed-loop modes
//! (those of the slab pour's end pose, nominal and `EI` x 0.64 / x 1.44),
//! as `solve` times the slab: its candidates' scoring, selection and the
//! chosen candidate's re-check.

use boomplan::timing::profiles::ClosedLoopPoles;
use boomplan::timing::{ShapedOptions, optimal, shaped};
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

/// Closed-loop modes `(Hz, zeta)` of the slab pour's end pose (its
/// `report.json` note): nominal, then the booms at `EI` x 0.64 and x 1.44.
const SLAB_NOMINAL: [(f64, f64); 2] = [(0.304, 0.57), (0.812, 0.47)];
const SLAB_OFF: [(f64, f64); 4] = [(0.308, 0.52), (0.697, 0.39), (0.301, 0.60), (0.782, 0.73)];

fn bench_shaped(cr: &mut Criterion) {
    let c = problem(false);
    let opts = ShapedOptions {
        closed_loop: ClosedLoopPoles::with_off_nominal(&SLAB_NOMINAL, &SLAB_OFF),
        ..Default::default()
    };
    let (f1, f2) = (|_: f64| 0.56, |_: f64| 0.85);
    let t = shaped(&c, &f1, Some(&f2), &opts).unwrap();
    eprintln!(
        "shaped 500 pts closed-loop: T = {:.3} s ({:.3} x optimal), solves {}, {}",
        t.law.duration(),
        t.diagnostics.ratio_to_optimal.unwrap_or(f64::NAN),
        t.diagnostics.solves,
        t.diagnostics
            .shaper
            .as_ref()
            .map_or("no shaper".into(), |s| s.label())
    );
    cr.bench_function("shaped 500 pts closed-loop", |b| {
        b.iter(|| shaped(black_box(&c), &f1, Some(&f2), black_box(&opts)).unwrap())
    });
}

criterion_group!(benches, bench, bench_shaped);
criterion_main!(benches);
