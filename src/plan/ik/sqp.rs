//! The path-wide SQP: per-sample projection onto the path (damped
//! minimum-`W`-norm Newton with joint limits and clearance held), the sparse
//! banded QP solved by Clarabel, and the line search.

// Dense index arithmetic over joints, modes and rows reads clearer with
// explicit indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

use super::reduced::{Eval, Reduced, Scratch};
use crate::model::linalg::{cholesky_in_place, cholesky_solve};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use rayon::prelude::*;

/// One path sample: joint angles, full coordinates (warm start of the
/// statics), pose data and scratch.
#[derive(Debug, Clone)]
pub(crate) struct Sample {
    pub alpha: Vec<f64>,
    pub z: Vec<f64>,
    pub ev: Eval,
    pub sc: Scratch,
}

impl Sample {
    pub fn new(red: &Reduced, alpha: &[f64]) -> Self {
        Self {
            alpha: alpha.to_vec(),
            z: vec![0.0; red.ndof],
            ev: red.eval_buffers(),
            sc: red.scratch(),
        }
    }
}

/// What held a sample off the path when its projection failed.
#[derive(Debug, Clone, Default)]
pub(crate) struct Binding {
    /// Joints (0-based) held at a limit: `(joint, at_upper)`.
    pub limits: Vec<(usize, bool)>,
    /// Points (0-based index into `o_2 .. tip`) held at the clearance height.
    pub clearance: Vec<usize>,
    /// m, remaining distance from the path.
    pub residual: f64,
    /// Statics failure text, if that is what stopped it.
    pub statics: Option<String>,
}

/// Constant data of a problem.
pub(crate) struct Ctx<'a> {
    pub red: &'a Reduced,
    pub flex: bool,
    /// Joint weights `W` (diagonal).
    pub w: &'a [f64],
    pub lo: &'a [f64],
    pub hi: &'a [f64],
    /// m, least height of `o_2 .. tip`.
    pub ymin: f64,
    /// m, projection tolerance on the tip.
    pub tol: f64,
    /// rad, projection tolerance on `phi`.
    pub tol_phi: f64,
}

/// Target of one sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Target {
    pub p: [f64; 2],
    pub phi: Option<f64>,
}

fn residual(ev: &Eval, t: &Target) -> (f64, f64, f64) {
    let tip = ev.pts[ev.pts.len() - 1];
    let rphi = t.phi.map(|p| p - ev.theta).unwrap_or(0.0);
    (t.p[0] - tip[0], t.p[1] - tip[1], rphi)
}

/// Evaluate a sample at its `alpha`.
pub(crate) fn evaluate(ctx: &Ctx, s: &mut Sample) -> Result<(), String> {
    ctx.red
        .evaluate(&s.alpha, ctx.flex, &mut s.z, &mut s.sc, &mut s.ev)
}

/// Project sample `s` onto its target: Newton steps
/// `delta = argmin delta^T W delta` s.t. `J delta = r` (tip, `phi`, and every
/// joint at or below its clearance height held there), joints that would
/// leave their range fixed at the bound, damped (`+ mu I` on `J W^-1 J^T`)
/// against singular poses, step at most 0.3 rad. Ends evaluated at the
/// result.
pub(crate) fn project(ctx: &Ctx, s: &mut Sample, t: &Target) -> Result<(), Binding> {
    let n = ctx.red.n;
    let nrmax = 3 + n;
    let mut a = vec![0.0; nrmax * n];
    let mut b = vec![0.0; nrmax];
    let mut gm = vec![0.0; nrmax * nrmax];
    let mut y = vec![0.0; nrmax];
    let mut delta = vec![0.0; n];
    let mut fixed = vec![0u8; n];
    let mut bind = Binding::default();
    for _ in 0..60 {
        if let Err(e) = evaluate(ctx, s) {
            bind.statics = Some(e);
            return Err(bind);
        }
        let (rx, ry, rphi) = residual(&s.ev, t);
        let rr = rx.hypot(ry);
        bind.residual = rr;
        bind.clearance.clear();
        // rows
        let mut nr = 0;
        let tipj = n - 1;
        for (c, rc) in [rx, ry].into_iter().enumerate() {
            a[nr * n..nr * n + n]
                .copy_from_slice(&s.ev.jpts[(tipj * 2 + c) * n..(tipj * 2 + c) * n + n]);
            b[nr] = rc;
            nr += 1;
        }
        if t.phi.is_some() {
            a[nr * n..nr * n + n].copy_from_slice(&s.ev.jtheta);
            b[nr] = rphi;
            nr += 1;
        }
        let mut clear_bad = false;
        for j in 0..n - 1 {
            let yj = s.ev.pts[j][1];
            if yj < ctx.ymin + 1e-9 {
                if yj < ctx.ymin - 1e-9 {
                    clear_bad = true;
                }
                a[nr * n..nr * n + n]
                    .copy_from_slice(&s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n]);
                b[nr] = ctx.ymin - yj;
                nr += 1;
                bind.clearance.push(j);
            }
        }
        if rr < ctx.tol && rphi.abs() < ctx.tol_phi && !clear_bad {
            return Ok(());
        }
        // active set on the bounds
        fixed.iter_mut().for_each(|f| *f = 0);
        delta.iter_mut().for_each(|d| *d = 0.0);
        for _pass in 0..=n {
            // G = A_F W^-1 A_F^T + mu I
            let mut dmax: f64 = 0.0;
            for r in 0..nr {
                for c in 0..=r {
                    let mut v = 0.0;
                    for i in 0..n {
                        if fixed[i] == 0 {
                            v += a[r * n + i] * a[c * n + i] / ctx.w[i];
                        }
                    }
                    gm[r * nr + c] = v;
                    gm[c * nr + r] = v;
                }
                dmax = dmax.max(gm[r * nr + r]);
            }
            let mu = 1e-10 * dmax + 1e-14;
            for r in 0..nr {
                gm[r * nr + r] += mu;
                let mut v = b[r];
                for i in 0..n {
                    if fixed[i] != 0 {
                        v -= a[r * n + i] * delta[i];
                    }
                }
                y[r] = v;
            }
            if !cholesky_in_place(&mut gm[..nr * nr], nr) {
                break;
            }
            cholesky_solve(&gm[..nr * nr], nr, &mut y[..nr]);
            let mut worst: Option<(usize, f64, bool)> = None;
            for i in 0..n {
                if fixed[i] != 0 {
                    continue;
                }
                let mut v = 0.0;
                for r in 0..nr {
                    v += a[r * n + i] * y[r];
                }
                delta[i] = v / ctx.w[i];
                let na = s.alpha[i] + delta[i];
                let over = if na > ctx.hi[i] {
                    Some((na - ctx.hi[i], true))
                } else if na < ctx.lo[i] {
                    Some((ctx.lo[i] - na, false))
                } else {
                    None
                };
                if let Some((o, up)) = over
                    && worst.is_none_or(|w| o > w.1)
                {
                    worst = Some((i, o, up));
                }
            }
            match worst {
                None => break,
                Some((i, _, up)) => {
                    fixed[i] = if up { 2 } else { 1 };
                    delta[i] = if up { ctx.hi[i] } else { ctx.lo[i] } - s.alpha[i];
                }
            }
        }
        bind.limits = (0..n)
            .filter(|&i| fixed[i] != 0)
            .map(|i| (i, fixed[i] == 2))
            .collect();
        let step = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let scale = if step > 0.3 { 0.3 / step } else { 1.0 };
        if !(step * scale).is_finite() {
            return Err(bind);
        }
        for i in 0..n {
            s.alpha[i] = (s.alpha[i] + scale * delta[i]).clamp(ctx.lo[i], ctx.hi[i]);
        }
        if step * scale < 1e-15 {
            break;
        }
    }
    if let Err(e) = evaluate(ctx, s) {
        bind.statics = Some(e);
        return Err(bind);
    }
    let (rx, ry, rphi) = residual(&s.ev, t);
    bind.residual = rx.hypot(ry);
    if bind.residual < ctx.tol && rphi.abs() < ctx.tol_phi {
        Ok(())
    } else {
        Err(bind)
    }
}

/// Cost coefficients of a problem over samples `s_0` (fixed anchor) and
/// `s_1 .. s_M` (variables):
/// `f = cm sum_{k=1}^M |s_k - s_{k-1}|_W^2 + cs sum_{k=1}^{M-1} |s_{k+1} - 2 s_k + s_{k-1}|^2 + cf sum_{k=1}^M E_k`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Costs {
    pub cm: f64,
    pub cs: f64,
    pub cf: f64,
}

/// Objective value of the samples (`samples[0]` the anchor).
pub(crate) fn objective(ctx: &Ctx, c: &Costs, samples: &[Sample]) -> f64 {
    let n = ctx.red.n;
    let mut f = 0.0;
    for k in 1..samples.len() {
        for i in 0..n {
            let d = samples[k].alpha[i] - samples[k - 1].alpha[i];
            f += c.cm * ctx.w[i] * d * d;
        }
        if k + 1 < samples.len() {
            for i in 0..n {
                let d2 =
                    samples[k + 1].alpha[i] - 2.0 * samples[k].alpha[i] + samples[k - 1].alpha[i];
                f += c.cs * d2 * d2;
            }
        }
        f += c.cf * samples[k].ev.energy;
    }
    f
}

/// Result of the SQP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    Converged,
    MaxIterations,
    NumericalError,
    /// The QP's linearised constraints had no solution.
    QpInfeasible,
}

/// Per-iteration diagnostics.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Stats {
    pub iterations: usize,
    pub qp_iterations: usize,
    pub objective: f64,
}

/// QP multipliers kept between SQP iterations (per sample: tip rows, and
/// clearance rows per point; zero where a row was not in the QP).
pub(crate) struct Duals {
    pub valid: bool,
    pub tip: Vec<[f64; 2]>,
    pub clear: Vec<f64>,
}

/// Trust region half-width (rad) merged into the QP's bound rows.
const TRUST: f64 = 0.3;

#[allow(clippy::too_many_arguments)]
/// Build and solve the QP at the current samples; returns the step `d`
/// (variables of samples `1..`, joint-major per sample) or `None`.
fn qp_step(
    ctx: &Ctx,
    c: &Costs,
    samples: &[Sample],
    targets: &[Target],
    trust: f64,
    duals: &mut Duals,
    full_curvature: bool,
    stats: &mut Stats,
) -> Result<Vec<f64>, SolverStatus> {
    let n = ctx.red.n;
    let ms = samples.len() - 1;
    let nv = ms * n;
    let var = |k: usize, i: usize| (k - 1) * n + i;
    // Objective: P (upper triangle) and q.
    let mut pi = Vec::with_capacity(nv * (3 * n + 4));
    let mut pj = Vec::with_capacity(nv * (3 * n + 4));
    let mut pv = Vec::with_capacity(nv * (3 * n + 4));
    let mut q = vec![0.0; nv];
    let mut push = |r: usize, col: usize, v: f64| {
        let (r, col) = if r <= col { (r, col) } else { (col, r) };
        pi.push(r);
        pj.push(col);
        pv.push(v);
    };
    for k in 1..=ms {
        for i in 0..n {
            let d = samples[k].alpha[i] - samples[k - 1].alpha[i];
            let h = 2.0 * c.cm * ctx.w[i];
            push(var(k, i), var(k, i), h);
            q[var(k, i)] += h * d;
            if k >= 2 {
                push(var(k - 1, i), var(k - 1, i), h);
                push(var(k - 1, i), var(k, i), -h);
                q[var(k - 1, i)] -= h * d;
            }
        }
        if c.cf > 0.0 {
            let ev = &samples[k].ev;
            for i in 0..n {
                q[var(k, i)] += c.cf * ev.genergy[i];
                for j in i..n {
                    push(var(k, i), var(k, j), c.cf * ev.henergy[i * n + j]);
                }
            }
        }
    }
    // Curvature of the constraints, weighted by the last QP's multipliers
    // (Lagrangian Hessian, rigid-chain form): d2 p / dalpha_i dalpha_j =
    // -(p - o_max(i,j)), o_0 the base; clamped to its positive semidefinite
    // part per sample.
    if duals.valid {
        let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
        for k in 1..=ms {
            let ev = &samples[k].ev;
            let joint = |j: usize| if j == 0 { ctx.red.base } else { ev.pts[j - 1] };
            let tip = ev.pts[n - 1];
            let lt = duals.tip[k];
            let lc = &duals.clear[k * n..k * n + n];
            if lt == [0.0, 0.0] && lc.iter().all(|&v| v == 0.0) {
                continue;
            }
            for i in 0..n {
                for j in i..n {
                    let o = joint(j);
                    let mut v = -(lt[0] * (tip[0] - o[0]) + lt[1] * (tip[1] - o[1]));
                    for (pt, &l) in lc.iter().enumerate() {
                        // point pt is o_{pt+1}: depends on joints 0..=pt
                        if l != 0.0 && j <= pt {
                            v += l * (ev.pts[pt][1] - o[1]);
                        }
                    }
                    m[(i, j)] = v;
                    m[(j, i)] = v;
                }
            }
            // Only the curvature in the null space of the equality rows
            // matters; project there before clamping so that positive range
            // space curvature does not mask negative null-space curvature.
            let nr = 2 + usize::from(targets[k].phi.is_some());
            let jm = nalgebra::DMatrix::<f64>::from_fn(nr, n, |r, i| {
                if r < 2 {
                    ev.jpts[((n - 1) * 2 + r) * n + i]
                } else {
                    ev.jtheta[i]
                }
            });
            let mut jjt = &jm * jm.transpose();
            let reg = 1e-12 * jjt.trace().max(1e-300);
            for r in 0..nr {
                jjt[(r, r)] += reg;
            }
            let Some(jinv) = jjt.try_inverse() else {
                continue;
            };
            let proj = nalgebra::DMatrix::<f64>::identity(n, n) - jm.transpose() * jinv * &jm;
            let m_null = &proj * &m * &proj;
            let eig = nalgebra::SymmetricEigen::new(m_null);
            let mut mp = nalgebra::DMatrix::<f64>::zeros(n, n);
            for (e, &lam) in eig.eigenvalues.iter().enumerate() {
                if lam > 0.0 || full_curvature {
                    let v = eig.eigenvectors.column(e);
                    mp += (v * v.transpose()) * lam;
                }
            }
            for i in 0..n {
                for j in i..n {
                    if mp[(i, j)] != 0.0 {
                        push(var(k, i), var(k, j), mp[(i, j)]);
                    }
                }
            }
        }
    }
    if c.cs > 0.0 {
        for k in 1..ms {
            let ks = [k - 1, k, k + 1];
            let co = [1.0, -2.0, 1.0];
            for i in 0..n {
                let d2 =
                    samples[k + 1].alpha[i] - 2.0 * samples[k].alpha[i] + samples[k - 1].alpha[i];
                for a in 0..3 {
                    if ks[a] == 0 {
                        continue;
                    }
                    q[var(ks[a], i)] += 2.0 * c.cs * co[a] * d2;
                    for bb in a..3 {
                        if ks[bb] == 0 {
                            continue;
                        }
                        push(var(ks[a], i), var(ks[bb], i), 2.0 * c.cs * co[a] * co[bb]);
                    }
                }
            }
        }
    }
    // Scale the objective to O(1).
    let scale = pv.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    pv.iter_mut().for_each(|v| *v /= scale);
    q.iter_mut().for_each(|v| *v /= scale);
    let p = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
    // Constraints: equalities first, then inequalities.
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    let tipj = n - 1;
    for k in 1..=ms {
        let ev = &samples[k].ev;
        let (rx, ry, rphi) = residual(ev, &targets[k]);
        for (cc, rc) in [rx, ry].into_iter().enumerate() {
            for i in 0..n {
                ai.push(row);
                aj.push(var(k, i));
                av.push(ev.jpts[(tipj * 2 + cc) * n + i]);
            }
            b.push(rc);
            row += 1;
        }
        if targets[k].phi.is_some() {
            for i in 0..n {
                ai.push(row);
                aj.push(var(k, i));
                av.push(ev.jtheta[i]);
            }
            b.push(rphi);
            row += 1;
        }
    }
    let neq = row;
    let mut clear_rows: Vec<(usize, usize, usize)> = Vec::new();
    for k in 1..=ms {
        let s = &samples[k];
        for i in 0..n {
            ai.push(row);
            aj.push(var(k, i));
            av.push(1.0);
            b.push((ctx.hi[i] - s.alpha[i]).min(trust).max(0.0));
            row += 1;
            ai.push(row);
            aj.push(var(k, i));
            av.push(-1.0);
            b.push((s.alpha[i] - ctx.lo[i]).min(trust).max(0.0));
            row += 1;
        }
        // joints o_2 .. o_n only: the tip is on the path, not a joint
        for j in 0..n - 1 {
            let jr = &s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n];
            let reach: f64 = jr.iter().map(|v| v.abs() * trust).sum();
            let margin = s.ev.pts[j][1] - ctx.ymin;
            if margin - reach > 0.0 {
                continue; // cannot bind within the trust box
            }
            for (i, &v) in jr.iter().enumerate() {
                ai.push(row);
                aj.push(var(k, i));
                av.push(-v);
            }
            b.push(margin.max(0.0));
            clear_rows.push((row, k, j));
            row += 1;
        }
    }
    let nrow = row;
    let a = CscMatrix::new_from_triplets(nrow, nv, ai, aj, av);
    let _ = &clear_rows;
    let cones = [ZeroConeT(neq), NonnegativeConeT(nrow - neq)];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 100,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|_| SolverStatus::NumericalError)?;
    solver.solve();
    stats.qp_iterations += solver.solution.iterations as usize;
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            // Multipliers of the unscaled problem.
            let z = &solver.solution.z;
            duals.tip.iter_mut().for_each(|v| *v = [0.0, 0.0]);
            duals.clear.iter_mut().for_each(|v| *v = 0.0);
            let mut r = 0;
            for k in 1..=ms {
                duals.tip[k] = [z[r] * scale, z[r + 1] * scale];
                r += 2 + usize::from(targets[k].phi.is_some());
            }
            for &(row, k, j) in &clear_rows {
                duals.clear[k * n + j] = z[row] * scale;
            }
            duals.valid = true;
            Ok(solver.solution.x.clone())
        }
        st => Err(st),
    }
}

/// Run the SQP from feasible (projected, evaluated) `samples`.
/// Each iteration: QP step `d`, then backtracking on `t`: the trial
/// `proj(alpha + t d)` is accepted when `f` falls by at least
/// `1e-4 t grad f . d` (the iterates stay on the path, so the merit is `f`).
/// Converged when a step is below `tol_step` (rad) or the QP's predicted
/// decrease `-grad f . d` is below `tol_objective * f`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sqp(
    ctx: &Ctx,
    c: &Costs,
    samples: &mut Vec<Sample>,
    targets: &[Target],
    max_iterations: usize,
    tol_step: f64,
    tol_objective: f64,
    stats: &mut Stats,
) -> Outcome {
    let n = ctx.red.n;
    let ms = samples.len() - 1;
    if ms == 0 {
        return Outcome::Converged;
    }
    let mut f = objective(ctx, c, samples);
    let mut trial = samples.clone();
    let mut trust = TRUST;
    let mut full = true;
    let mut duals = Duals {
        valid: false,
        tip: vec![[0.0, 0.0]; ms + 1],
        clear: vec![0.0; (ms + 1) * n],
    };
    for it in 0..max_iterations {
        stats.iterations = it + 1;
        // Full null-space curvature unless it failed in the previous
        // iteration (then one convex iteration first).
        let this_full = full;
        full = true;
        let mut res = qp_step(
            ctx, c, samples, targets, trust, &mut duals, this_full, stats,
        );
        if res.is_err() && this_full {
            // The null-space curvature may be indefinite: retry with its
            // positive part only (a convex QP).
            res = qp_step(ctx, c, samples, targets, trust, &mut duals, false, stats);
        }
        let d = match res {
            Ok(d) => d,
            Err(st) => {
                stats.objective = f;
                return match st {
                    SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                        Outcome::QpInfeasible
                    }
                    _ => Outcome::NumericalError,
                };
            }
        };
        let dmax = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // Directional derivative of f along d.
        let mut slope = 0.0;
        {
            let var = |k: usize, i: usize| (k - 1) * n + i;
            let dk = |k: usize, i: usize| if k == 0 { 0.0 } else { d[var(k, i)] };
            for k in 1..=ms {
                for i in 0..n {
                    let diff = samples[k].alpha[i] - samples[k - 1].alpha[i];
                    slope += 2.0 * c.cm * ctx.w[i] * diff * (dk(k, i) - dk(k - 1, i));
                }
                if k < ms {
                    for i in 0..n {
                        let d2 = samples[k + 1].alpha[i] - 2.0 * samples[k].alpha[i]
                            + samples[k - 1].alpha[i];
                        let dd2 = dk(k + 1, i) - 2.0 * dk(k, i) + dk(k - 1, i);
                        slope += 2.0 * c.cs * d2 * dd2;
                    }
                }
                for i in 0..n {
                    slope += c.cf * samples[k].ev.genergy[i] * d[var(k, i)];
                }
            }
        }
        // Stop when the step is negligible or the QP predicts a relative
        // decrease of f below tol_objective.
        if dmax < tol_step || slope >= -tol_objective * f.abs().max(1e-300) {
            stats.objective = f;
            return Outcome::Converged;
        }
        let mut t = 1.0;
        let mut accepted = false;
        while t > 1e-3 {
            let ok = trial
                .par_iter_mut()
                .zip(samples.par_iter())
                .zip(targets.par_iter())
                .enumerate()
                .skip(1)
                .map(|(k, ((tr, s), tg))| {
                    for i in 0..n {
                        tr.alpha[i] =
                            (s.alpha[i] + t * d[(k - 1) * n + i]).clamp(ctx.lo[i], ctx.hi[i]);
                    }
                    tr.z.copy_from_slice(&s.z);
                    project(ctx, tr, tg).is_ok()
                })
                .all(|ok| ok);
            if ok {
                let ft = objective(ctx, c, &trial);
                if ft <= f + 1e-4 * t * slope.min(0.0) {
                    accepted = true;
                    std::mem::swap(samples, &mut trial);
                    let df = f - ft;
                    f = ft;
                    if df.abs() <= 1e-12 * f.abs().max(1e-12) && t == 1.0 {
                        stats.objective = f;
                        return Outcome::Converged;
                    }
                    break;
                }
            }
            t *= 0.5;
        }
        if !accepted && this_full {
            full = false;
            continue;
        }
        if !accepted {
            // No descent left at this resolution: the step is below what the
            // projection can resolve; treat a small step as converged.
            stats.objective = f;
            return if dmax < 1e3 * tol_step || slope >= -1e-6 * f.abs() {
                Outcome::Converged
            } else {
                Outcome::MaxIterations
            };
        }
        trust = if t == 1.0 {
            (trust * 2.0).min(TRUST)
        } else {
            (trust * 0.5).max(1e-3)
        };
        // Keep the anchor sample untouched in `trial` for the next round.
        trial[0].alpha.copy_from_slice(&samples[0].alpha);
    }
    stats.objective = f;
    Outcome::MaxIterations
}
