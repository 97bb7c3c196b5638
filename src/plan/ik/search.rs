//! The per-sample problem over the redundancy: the pose with the static tip
//! on a point that needs the least of its worst cylinder,
//!
//! ```text
//! min_alpha  max_c |F_c(alpha)| / available_c
//! s.t.       tip(alpha) = p,  lo <= alpha <= hi,  Y(o_j(alpha)) >= ground_y + clearance
//! ```
//!
//! (`F_c = tau_s,i / r_i`, model.md 5 and 6). It finds the first pose, repairs
//! the warm start where continuation reaches a pose that cannot be held, and
//! gives the certificate of a refusal: the least ratio found, and the
//! cylinder that needs it.
//!
//! Method: starts around the neutral pose and seeded uniform starts in the
//! joint box, each projected onto the point ([`sqp::project`]); from the
//! best few, sequential linear programming with a trust region: each step
//! solves the LP `min t` s.t. `rho_c + drho_c d <= t` (both force
//! directions), `J_tip d = r`, the joint bounds and the linearised clearance
//! rows, `|d|_inf <= R` (Clarabel), is projected back onto the point and
//! accepted when the worst ratio falls (`R` doubled, at most 0.5 rad), else
//! `R` halved, down to 1e-5 rad.

// Dense index arithmetic over joints and rows reads clearer with explicit
// indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

use super::sqp::{self, Binding, Ctx, Sample, Target, holding_force, worst_ratio};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

/// Seeded uniform starts in the joint box (infinite bounds read as
/// `[-pi, pi]`), after the given ones. A small linear congruential
/// generator keeps the search reproducible without a dependency.
pub(crate) fn starts(ctx: &Ctx, first: &[Vec<f64>], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let n = ctx.red.n;
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = first.to_vec();
    for _ in 0..count {
        let a = (0..n)
            .map(|i| {
                let lo = if ctx.lo[i].is_finite() {
                    ctx.lo[i]
                } else {
                    -std::f64::consts::PI
                };
                let hi = if ctx.hi[i].is_finite() {
                    ctx.hi[i]
                } else {
                    std::f64::consts::PI
                };
                lo + uniform() * (hi - lo)
            })
            .collect();
        out.push(a);
    }
    out
}

/// The least-ratio pose found.
pub(crate) struct Least {
    pub sample: Sample,
    /// Worst holding ratio of `sample`.
    pub ratio: f64,
    /// Index into `ctx.cyl` of the cylinder that needs it.
    pub cylinder: Option<usize>,
}

/// Starts that reach the point and are polished by the LP steps.
const POLISHED: usize = 4;

/// Search the redundancy at target `t` from `seeds` (module doc). Returns
/// the pose with the least worst ratio, or what held the last start off
/// the point when none reaches it.
pub(crate) fn least_ratio(ctx: &Ctx, t: &Target, seeds: &[Vec<f64>]) -> Result<Least, Binding> {
    let mut found: Vec<(f64, Sample)> = Vec::new();
    let mut last = Binding::default();
    for a in seeds {
        let mut s = Sample::new(ctx.red, a);
        match sqp::project(ctx, &mut s, t) {
            Ok(()) => found.push((worst_ratio(ctx, &s).0, s)),
            Err(b) => last = b,
        }
    }
    if found.is_empty() {
        return Err(last);
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    found.truncate(POLISHED);
    let mut best: Option<Least> = None;
    for (_, s) in found {
        let s = if ctx.cyl.is_empty() {
            s
        } else {
            descend(ctx, t, s)
        };
        let (ratio, cylinder) = worst_ratio(ctx, &s);
        if best.as_ref().is_none_or(|b| ratio < b.ratio) {
            best = Some(Least {
                sample: s,
                ratio,
                cylinder,
            });
        }
    }
    Ok(best.expect("at least one start reached the point"))
}

/// Sequential LP descent of the worst ratio from `s` (on the point).
fn descend(ctx: &Ctx, t: &Target, mut s: Sample) -> Sample {
    let mut radius = 0.2;
    let mut worst = worst_ratio(ctx, &s).0;
    for _ in 0..60 {
        if radius < 1e-5 {
            break;
        }
        let Some(d) = lp_step(ctx, &s, t, radius) else {
            radius *= 0.5;
            continue;
        };
        let mut tr = s.clone();
        for i in 0..ctx.red.n {
            tr.alpha[i] = (s.alpha[i] + d[i]).clamp(ctx.lo[i], ctx.hi[i]);
        }
        let da: Vec<f64> = (0..ctx.red.n).map(|i| tr.alpha[i] - s.alpha[i]).collect();
        sqp::predict_q(ctx, &mut tr, &da);
        if sqp::project(ctx, &mut tr, t).is_ok() {
            let w = worst_ratio(ctx, &tr).0;
            if w < worst - 1e-9 {
                worst = w;
                s = tr;
                radius = (2.0 * radius).min(0.5);
                continue;
            }
        }
        radius *= 0.5;
    }
    s
}

/// The LP of one descent step (module doc); `None` when Clarabel finds no
/// solution.
fn lp_step(ctx: &Ctx, s: &Sample, t: &Target, radius: f64) -> Option<Vec<f64>> {
    let n = ctx.red.n;
    let nv = n + 1;
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut push = |coef: &[(usize, f64)], rhs: f64, b: &mut Vec<f64>| {
        let r = b.len();
        for &(j, v) in coef {
            if v != 0.0 {
                ai.push(r);
                aj.push(j);
                av.push(v);
            }
        }
        b.push(rhs);
    };
    // Tip (and phi) rows: J d = r.
    let (rx, ry, rphi) = sqp::residual(&s.ev, t);
    let tipj = n - 1;
    for (c, rc) in [rx, ry].into_iter().enumerate() {
        let row = &s.ev.jpts[(tipj * 2 + c) * n..(tipj * 2 + c) * n + n];
        let coef: Vec<(usize, f64)> = (0..n).map(|i| (i, row[i])).collect();
        push(&coef, rc, &mut b);
    }
    if t.phi.is_some() {
        let coef: Vec<(usize, f64)> = (0..n).map(|i| (i, s.ev.jtheta[i])).collect();
        push(&coef, rphi, &mut b);
    }
    let neq = b.len();
    // Ratio rows: +-(F + dF d) / available - t <= 0.
    let mut df = vec![0.0; n];
    for c in 0..ctx.cyl.len() {
        let f = holding_force(ctx, s, c, &mut df);
        let cy = &ctx.cyl[c];
        for (sg, avail) in [(1.0, cy.extend_n), (-1.0, cy.retract_n)] {
            let mut coef: Vec<(usize, f64)> = (0..n).map(|i| (i, sg * df[i] / avail)).collect();
            coef.push((n, -1.0));
            push(&coef, -sg * f / avail, &mut b);
        }
    }
    // Bounds and trust region.
    for i in 0..n {
        push(
            &[(i, 1.0)],
            (ctx.hi[i] - s.alpha[i]).min(radius).max(0.0),
            &mut b,
        );
        push(
            &[(i, -1.0)],
            (s.alpha[i] - ctx.lo[i]).min(radius).max(0.0),
            &mut b,
        );
    }
    // Clearance of o_2 .. o_n.
    for j in 0..n - 1 {
        let jr = &s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n];
        let coef: Vec<(usize, f64)> = (0..n).map(|i| (i, -jr[i])).collect();
        push(&coef, (s.ev.pts[j][1] - ctx.ymin).max(0.0), &mut b);
    }
    let nrow = b.len();
    let a = CscMatrix::new_from_triplets(nrow, nv, ai, aj, av);
    let p = CscMatrix::new_from_triplets(nv, nv, vec![], vec![], vec![]);
    let mut q = vec![0.0; nv];
    q[n] = 1.0;
    let cones = [ZeroConeT(neq), NonnegativeConeT(nrow - neq)];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 100,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x[..n].to_vec()),
        _ => None,
    }
}
