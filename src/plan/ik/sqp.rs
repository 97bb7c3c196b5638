//! The path-wide SQP: per-sample projection onto the path (damped
//! minimum-`W`-norm Newton with joint limits and clearance held), the sparse
//! banded QP solved by Clarabel, and the line search.

// Dense index arithmetic over joints, modes and rows reads clearer with
// explicit indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

use super::CylinderLoad;
use super::qp::{self, QpFailure, STEP_CAP};
use crate::geometry::CylinderGeometry;
use crate::model::linalg::{cholesky_in_place, cholesky_solve};
use crate::model::statics::{Eval, Reduced, Scratch};
use rayon::prelude::*;
use std::time::Instant;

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
    /// rad, remaining `|theta_n - phi|` where the target gives `phi`
    /// (the tip distance alone does not say how far the pose is off).
    pub phi_residual: Option<f64>,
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
    /// Cylinders with holding-ratio rows.
    pub cyl: &'a [CylinderLoad],
    /// Largest holding force ratio (infinite: no rows).
    pub load_limit: f64,
    /// Holding force ratio above which a point is refused (`>= load_limit`).
    pub force_margin: f64,
}

/// Moment arm `r = (A x Rot(alpha) B) / y` (m, model.md 6) and its slope
/// `dr/dalpha = (A . Rot(alpha) B - r^2) / y` (m/rad, from `dy/dalpha = r`).
pub(crate) fn arm_and_slope(g: &CylinderGeometry, alpha: f64) -> (f64, f64) {
    let (sn, cs) = alpha.sin_cos();
    let rb = [cs * g.b[0] - sn * g.b[1], sn * g.b[0] + cs * g.b[1]];
    let y = (rb[0] - g.a[0]).hypot(rb[1] - g.a[1]);
    let r = (g.a[0] * rb[1] - g.a[1] * rb[0]) / y;
    (r, (g.a[0] * rb[0] + g.a[1] * rb[1] - r * r) / y)
}

/// Holding force `F = tau_s,i / r_i` (N, positive pushes) of cylinder `c`
/// at sample `s` and `dF/dalpha = (dtau_s,i/dalpha) / r_i - tau_s,i r_i' /
/// r_i^2 e_i` (N/rad) into `df`.
pub(crate) fn holding_force(ctx: &Ctx, s: &Sample, c: usize, df: &mut [f64]) -> f64 {
    let n = ctx.red.n;
    let cy = &ctx.cyl[c];
    let i = cy.joint;
    let (r, dr) = arm_and_slope(&cy.geometry, s.alpha[i]);
    let tau = s.ev.tau[i];
    for j in 0..n {
        df[j] = s.ev.jtau[i * n + j] / r;
    }
    df[i] -= tau * dr / (r * r);
    tau / r
}

/// Signed holding ratio `F / extend` (`F >= 0`) or `F / retract` (`F < 0`)
/// of cylinder `c` and its available force in that direction.
pub(crate) fn signed_ratio(cy: &CylinderLoad, f: f64) -> (f64, f64) {
    let avail = if f >= 0.0 { cy.extend_n } else { cy.retract_n };
    (f / avail, avail)
}

/// Largest holding ratio `|F_c| / available_c` over the cylinders at `s`
/// and the cylinder (index into `ctx.cyl`) that has it (0 and `None` without
/// cylinders).
pub(crate) fn worst_ratio(ctx: &Ctx, s: &Sample) -> (f64, Option<usize>) {
    let n = ctx.red.n;
    let mut df = vec![0.0; n];
    let mut worst = (0.0, None);
    for c in 0..ctx.cyl.len() {
        let f = holding_force(ctx, s, c, &mut df);
        let rho = signed_ratio(&ctx.cyl[c], f).0.abs();
        if worst.1.is_none() || rho > worst.0 {
            worst = (rho, Some(c));
        }
    }
    worst
}

/// Target of one sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Target {
    pub p: [f64; 2],
    pub phi: Option<f64>,
}

pub(crate) fn residual(ev: &Eval, t: &Target) -> (f64, f64, f64) {
    let tip = ev.pts[ev.pts.len() - 1];
    let rphi = t.phi.map(|p| p - ev.theta).unwrap_or(0.0);
    (t.p[0] - tip[0], t.p[1] - tip[1], rphi)
}

/// Evaluate a sample at its `alpha`.
pub(crate) fn evaluate(ctx: &Ctx, s: &mut Sample) -> Result<(), String> {
    ctx.red
        .evaluate(&s.alpha, ctx.flex, &mut s.z, &mut s.sc, &mut s.ev)
        .map_err(|e| e.to_string())
}

/// First-order prediction of the static deflection after the joint angles
/// moved by `dalpha`: `q += X dalpha` (`X = dq_s/dalpha` of the last
/// evaluation), the warm start of the next statics solve. Default boom,
/// 500-sample slab line: 1.3 instead of 1.7 Newton iterations per statics
/// solve in the line searches.
pub(crate) fn predict_q(ctx: &Ctx, s: &mut Sample, dalpha: &[f64]) {
    if !ctx.flex {
        return;
    }
    let n = ctx.red.n;
    for (a, &qi) in ctx.red.qidx.iter().enumerate() {
        let row = &s.ev.x[a * n..a * n + n];
        s.z[qi] += row.iter().zip(dalpha).map(|(x, d)| x * d).sum::<f64>();
    }
}

/// Project sample `s` onto its target: Newton steps
/// `delta = argmin delta^T W delta` s.t. `J delta = r` (tip, `phi`, and every
/// joint at or below its clearance height held there), joints that would
/// leave their range fixed at the bound, damped (`+ mu I` on `J W^-1 J^T`)
/// against singular poses, step at most 0.3 rad. Ends evaluated at the
/// result.
pub(crate) fn project(ctx: &Ctx, s: &mut Sample, t: &Target) -> Result<(), Binding> {
    project_to(ctx, s, t, ctx.tol, ctx.tol_phi)
}

/// [`project`] to the tolerances `tol` (m) and `tol_phi` (rad).
pub(crate) fn project_to(
    ctx: &Ctx,
    s: &mut Sample,
    t: &Target,
    tol: f64,
    tol_phi: f64,
) -> Result<(), Binding> {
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
        bind.phi_residual = t.phi.map(|_| rphi.abs());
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
        if rr < tol && rphi.abs() < tol_phi && !clear_bad {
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
            let a = (s.alpha[i] + scale * delta[i]).clamp(ctx.lo[i], ctx.hi[i]);
            delta[i] = a - s.alpha[i];
            s.alpha[i] = a;
        }
        predict_q(ctx, s, &delta);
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
    bind.phi_residual = t.phi.map(|_| rphi.abs());
    if bind.residual < tol && rphi.abs() < tol_phi {
        Ok(())
    } else {
        Err(bind)
    }
}

/// Cost coefficients of a problem over samples `s_0` (fixed anchor) and
/// `s_1 .. s_M` (variables):
/// `f = cm sum_{k=1}^M |s_k - s_{k-1}|_W^2 + cs sum_{k=1}^{M-1} |s_{k+1} - 2 s_k + s_{k-1}|^2 + cf sum_{k=1}^M E_k
///    + cl sum_{k=1}^M sum_i p(x_ki)`, the last the cylinders' positive
/// work over each interval (see [`work_term`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Costs {
    pub cm: f64,
    pub cs: f64,
    pub cf: f64,
    pub cl: f64,
    /// J, smoothing width `eps` of the positive part in [`work_term`].
    pub eps: f64,
}

/// Smoothed positive part `p(x) = (x + sqrt(x^2 + eps^2)) / 2` and its
/// first two derivatives.
fn positive_part(x: f64, eps: f64) -> (f64, f64, f64) {
    let r = x.hypot(eps);
    (
        0.5 * (x + r),
        0.5 * (1.0 + x / r),
        0.5 * eps * eps / (r * r * r),
    )
}

/// Positive work of the cylinders over the interval from `a = s_{k-1}` to
/// `b = s_k` (J): `sum_i p(x_i)`, `x_i = (tau_s,i(a) + tau_s,i(b)) / 2
/// (alpha_b,i - alpha_a,i)`, the trapezoidal work of joint `i`'s holding
/// torque (`tau_s,i = dU/dalpha_i`, model.md 5: the work the cylinder
/// does quasi-statically, `F_i dy_i = tau_s,i dalpha_i`). A hydraulic
/// cylinder pays for the work it does (`p_in Q_in >= F v`) and recovers
/// nothing of the work done on it (the counterbalance valve throttles the
/// outflow), so this is what `energy.cylinders_j` measures at least.
/// With `grad_a` / `grad_b` given, `scale dp/dalpha` of `a` / `b` is added to
/// them (`dx_i/dalpha_b = (dtau_s,i/dalpha (a or b) (alpha_b,i - alpha_a,i) / 2 + tau-bar_i e_i)`,
/// the exact sensitivities `dtau_s/dalpha` of the statics); with `hess_a`
/// / `hess_b`, the curvature of the positive part `scale p''(x_i) dx_i dx_i^T`
/// (`n x n`) of `a` / `b` (the coupling block between them is left out).
#[allow(clippy::too_many_arguments)]
pub(crate) fn work_term(
    ctx: &Ctx,
    c: &Costs,
    a: &Sample,
    b: &Sample,
    scale: f64,
    mut grad_a: Option<&mut [f64]>,
    mut grad_b: Option<&mut [f64]>,
    mut hess_a: Option<&mut [f64]>,
    mut hess_b: Option<&mut [f64]>,
) -> f64 {
    let n = ctx.red.n;
    let mut sum = 0.0;
    let mut ga = vec![0.0; n];
    let mut gb = vec![0.0; n];
    for i in 0..n {
        let d = b.alpha[i] - a.alpha[i];
        let tbar = 0.5 * (a.ev.tau[i] + b.ev.tau[i]);
        let x = tbar * d;
        let (p, dp, ddp) = positive_part(x, c.eps);
        sum += p;
        if grad_a.is_none() && grad_b.is_none() && hess_a.is_none() && hess_b.is_none() {
            continue;
        }
        for j in 0..n {
            ga[j] = 0.5 * d * a.ev.jtau[i * n + j];
            gb[j] = 0.5 * d * b.ev.jtau[i * n + j];
        }
        ga[i] -= tbar;
        gb[i] += tbar;
        for (g, dx) in [(grad_a.as_deref_mut(), &ga), (grad_b.as_deref_mut(), &gb)] {
            if let Some(g) = g {
                for j in 0..n {
                    g[j] += scale * dp * dx[j];
                }
            }
        }
        for (h, dx) in [(hess_a.as_deref_mut(), &ga), (hess_b.as_deref_mut(), &gb)] {
            if let Some(h) = h {
                for p in 0..n {
                    for q in 0..n {
                        h[p * n + q] += scale * ddp * dx[p] * dx[q];
                    }
                }
            }
        }
    }
    sum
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
        if c.cl > 0.0 {
            f += c.cl
                * work_term(
                    ctx,
                    c,
                    &samples[k - 1],
                    &samples[k],
                    1.0,
                    None,
                    None,
                    None,
                    None,
                );
        }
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
    /// Predicted decrease of the last QP step.
    pub decrease: f64,
    /// QPs handed to Clarabel (one SQP iteration may need several).
    pub qp_solves: usize,
    /// QPs whose constraint curvature needed the inertia correction.
    pub inertia_corrections: usize,
    /// s, in Clarabel (setup and solve).
    pub clarabel_s: f64,
    /// s, building the QPs (null spaces, blocks, rows, multipliers)
    /// including `clarabel_s`.
    pub qp_s: f64,
    /// s, line searches (projections and objective).
    pub line_search_s: f64,
}

/// QP multipliers kept between SQP iterations (per sample: tip rows, and
/// clearance rows per point; zero where a row was not in the QP).
pub(crate) struct Duals {
    pub valid: bool,
    pub tip: Vec<[f64; 2]>,
    pub clear: Vec<f64>,
    /// Joint limit rows (upper, lower) per sample and joint.
    pub hi: Vec<f64>,
    pub lo: Vec<f64>,
}

impl Duals {
    /// No multipliers yet, for `ns` samples (anchor included) of `n` joints.
    pub fn new(ns: usize, n: usize) -> Self {
        Self {
            valid: false,
            tip: vec![[0.0, 0.0]; ns],
            clear: vec![0.0; ns * n],
            hi: vec![0.0; ns * n],
            lo: vec![0.0; ns * n],
        }
    }
}

/// m, tip tolerance of the projections inside the line search: far below
/// the path tolerance, so that the objective's dependence on where a
/// projection stops (the smoothing term weights per-sample angle noise by
/// `~16 c_s`) stays below the decreases the line search compares.
pub(crate) const TOL_LINE_SEARCH: f64 = 1e-10;

/// Growth of a sample's worst holding ratio the line search accepts as
/// noise of the projection: re-projected to [`TOL_LINE_SEARCH`], a pose whose
/// load row is active at the QP's step comes back up to 3.5e-9 above it
/// even as the step goes to zero (heavy generated problems started from
/// the walked warm start, samples held between the load limit and the force
/// margin), which a 1e-9 bound refused at every step length. Well below
/// the 1e-6 a sample is judged holding by.
const RATIO_NOISE: f64 = 1e-7;

/// Run the SQP from feasible (projected, evaluated) `samples`.
///
/// Each iteration solves the reduced QP ([`qp::step`], positive definite
/// reduced Hessian), so its step `d` is a descent direction with predicted
/// decrease `pred = -(g^T d + 1/2 d^T H d) >= 0`, zero only at a KKT point.
/// Converged when `pred <= tol_objective |f|` or `max |d| <= tol_step`
/// (rad). Otherwise a backtracking line search from `t = min(1, 0.3 /
/// max|d|)`: the trial `proj(alpha + t d)` (every sample projected back onto
/// the path) is accepted when the merit `f + lambda^T c` (`c` the tip
/// residuals, `lambda` the QP's multipliers; it cancels to first order the
/// change of `f` from where a projection stops) falls by at least `1e-4 t
/// g^T d` (Armijo).
#[allow(clippy::too_many_arguments)]
pub(crate) fn sqp(
    ctx: &Ctx,
    c: &Costs,
    samples: &mut Vec<Sample>,
    targets: &[Target],
    max_iterations: usize,
    tol_step: f64,
    tol_objective: f64,
    duals: &mut Duals,
    stats: &mut Stats,
) -> Outcome {
    let n = ctx.red.n;
    let ms = samples.len() - 1;
    if ms == 0 {
        return Outcome::Converged;
    }
    let tol_ls = TOL_LINE_SEARCH.min(ctx.tol);
    let tol_phi_ls = 1e-3 * ctx.tol_phi;
    // The iterate projected as the line search projects its trials: a
    // start projected to the path tolerance only (the warm starts sample by
    // sample and the walked one) is moved by the trial's projection even as
    // the step goes to zero, and a sample held above the load limit then
    // came back up to 2e-6 higher in its holding ratio at every step
    // length (heavy seed 4 problem 80: the first line search failed).
    samples
        .par_iter_mut()
        .zip(targets.par_iter())
        .skip(1)
        .for_each(|(s, tg)| {
            let mut p = s.clone();
            if project_to(ctx, &mut p, tg, tol_ls, tol_phi_ls).is_ok() {
                *s = p;
            }
        });
    let mut f = objective(ctx, c, samples);
    let mut trial = samples.clone();
    let mut radius = qp::SCREEN;
    for it in 0..max_iterations {
        stats.iterations = it + 1;
        let t0 = Instant::now();
        let st = match qp::step(ctx, c, samples, targets, duals, radius, stats) {
            Ok(st) => st,
            Err(e) => {
                stats.objective = f;
                return match e {
                    QpFailure::Infeasible => Outcome::QpInfeasible,
                    QpFailure::Numerical => Outcome::NumericalError,
                };
            }
        };
        stats.qp_s += t0.elapsed().as_secs_f64();
        stats.decrease = st.decrease;
        radius = st.dmax.clamp(1e-3, qp::SCREEN);
        if st.solved && (st.dmax <= tol_step || st.decrease <= tol_objective * f.abs()) {
            stats.objective = f;
            return Outcome::Converged;
        }
        if st.slope.is_nan() || st.slope >= 0.0 {
            // A positive definite reduced Hessian makes every exact QP step
            // a descent direction; this one is not, so the QP solution is
            // not accurate enough to go on.
            stats.objective = f;
            return Outcome::NumericalError;
        }
        let lam = duals.tip.clone();
        let merit = |ss: &[Sample]| -> f64 {
            let mut m = objective(ctx, c, ss);
            for k in 1..=ms {
                let (rx, ry, _) = residual(&ss[k].ev, &targets[k]);
                m -= lam[k][0] * rx + lam[k][1] * ry;
            }
            m
        };
        let m0 = merit(samples);
        let tl = Instant::now();
        let mut t = (STEP_CAP / st.dmax).min(1.0);
        let mut accepted = false;
        while t > 1e-6 {
            let d = &st.d;
            let ok = trial
                .par_iter_mut()
                .zip(samples.par_iter())
                .zip(targets.par_iter())
                .enumerate()
                .skip(1)
                .map(|(k, ((tr, s), tg))| {
                    tr.z.copy_from_slice(&s.z);
                    for i in 0..n {
                        tr.alpha[i] =
                            (s.alpha[i] + t * d[(k - 1) * n + i]).clamp(ctx.lo[i], ctx.hi[i]);
                    }
                    if ctx.flex {
                        // q += X (alpha_trial - alpha), X of the current sample
                        for (a, &qi) in ctx.red.qidx.iter().enumerate() {
                            let row = &s.ev.x[a * n..a * n + n];
                            tr.z[qi] += (0..n)
                                .map(|i| row[i] * (tr.alpha[i] - s.alpha[i]))
                                .sum::<f64>();
                        }
                    }
                    project_to(ctx, tr, tg, tol_ls, tol_phi_ls).is_ok()
                        && (ctx.cyl.is_empty() || !ctx.load_limit.is_finite() || {
                            // Holding ratios stay within the limit (or do not
                            // grow where a sample is still above it), to
                            // [`RATIO_NOISE`].
                            let cap = ctx.load_limit.max(worst_ratio(ctx, s).0);
                            worst_ratio(ctx, tr).0 <= cap + RATIO_NOISE
                        })
                })
                .all(|ok| ok);
            if ok {
                let mt = merit(&trial);
                if mt <= m0 + 1e-4 * t * st.slope {
                    accepted = true;
                    std::mem::swap(samples, &mut trial);
                    f = objective(ctx, c, samples);
                    break;
                }
            }
            t *= 0.5;
        }
        stats.line_search_s += tl.elapsed().as_secs_f64();
        if !accepted {
            stats.objective = f;
            return Outcome::NumericalError;
        }
        // Keep the anchor sample untouched in `trial` for the next round.
        trial[0].alpha.copy_from_slice(&samples[0].alpha);
    }
    stats.objective = f;
    Outcome::MaxIterations
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoomSpec;
    use crate::model::Model;

    const BOOM: &str = r#"
gravity = 9.81
base = [0.0, 2.0]
[[links]]
length = 8.0
mass = 2000.0
ei = 1.0e9
modes = 2
point_masses = [{ x = 8.0, mass = 200.0 }]
  [links.cylinder]
  parent_point = [0.6, -1.2]
  link_point = [2.6, -0.35]
  length_range = [2.2, 3.7]
  bore_mm = 200.0
  rod_mm = 120.0
  valve_flow_lpm = 120.0
[[links]]
length = 7.0
mass = 1200.0
ei = 4.0e8
modes = 2
point_masses = [{ x = 7.0, mass = 150.0 }]
  [links.cylinder]
  parent_point = [-1.2, 0.5]
  link_point = [0.9, 0.45]
  length_range = [1.6, 2.9]
  bore_mm = 160.0
  rod_mm = 100.0
  valve_flow_lpm = 90.0
[hydraulics]
supply_bar = 300.0
tank_bar = 3.0
"#;

    /// The planner's context for the two-joint test boom: unit joint
    /// weights, joints within +-3 rad, no ground, tolerances 1e-9.
    fn two_joint_ctx<'a>(
        red: &'a Reduced,
        cyl: &'a [CylinderLoad],
        load_limit: f64,
        force_margin: f64,
    ) -> Ctx<'a> {
        const W: [f64; 2] = [1.0; 2];
        const LO: [f64; 2] = [-3.0; 2];
        const HI: [f64; 2] = [3.0; 2];
        Ctx {
            red,
            flex: true,
            w: &W,
            lo: &LO,
            hi: &HI,
            ymin: f64::NEG_INFINITY,
            tol: 1e-9,
            tol_phi: 1e-9,
            cyl,
            load_limit,
            force_margin,
        }
    }

    #[test]
    fn holding_force_sensitivity_matches_central_differences() {
        let spec: BoomSpec = toml::from_str(BOOM).unwrap();
        let model = Model::new(&spec).unwrap();
        let set = super::super::PlannerSettings::from_spec(&spec).unwrap();
        let red = &model.reduced;
        let ctx = two_joint_ctx(red, &set.cylinders, 0.8, 0.85);
        let alpha = [0.5, -0.6];
        let mut s = Sample::new(red, &alpha);
        evaluate(&ctx, &mut s).unwrap();
        for c in 0..2 {
            let g = &set.cylinders[c].geometry;
            for a in [-0.4, 0.1, 0.7] {
                let (r, dr) = arm_and_slope(g, a);
                assert!((r - g.moment_arm(a)).abs() < 1e-12);
                let h = 1e-6;
                let fd = (g.moment_arm(a + h) - g.moment_arm(a - h)) / (2.0 * h);
                assert!((dr - fd).abs() < 1e-7 * (1.0 + fd.abs()), "{dr} vs {fd}");
            }
            let mut df = [0.0; 2];
            let f = holding_force(&ctx, &s, c, &mut df);
            for j in 0..2 {
                let h = 1e-6;
                let mut sp = s.clone();
                let mut sm = s.clone();
                sp.alpha[j] += h;
                sm.alpha[j] -= h;
                evaluate(&ctx, &mut sp).unwrap();
                evaluate(&ctx, &mut sm).unwrap();
                let mut tmp = [0.0; 2];
                let fd = (holding_force(&ctx, &sp, c, &mut tmp)
                    - holding_force(&ctx, &sm, c, &mut tmp))
                    / (2.0 * h);
                assert!(
                    (fd - df[j]).abs() < 1e-6 * f.abs().max(1.0),
                    "cyl {c} alpha {j}: {fd} vs {}",
                    df[j]
                );
            }
        }
    }

    #[test]
    fn work_term_gradient_matches_central_differences() {
        let spec: BoomSpec = toml::from_str(BOOM).unwrap();
        let model = Model::new(&spec).unwrap();
        let red = &model.reduced;
        let ctx = two_joint_ctx(red, &[], f64::INFINITY, f64::INFINITY);
        let c = Costs {
            cm: 0.0,
            cs: 0.0,
            cf: 0.0,
            cl: 1.0,
            eps: 50.0,
        };
        let eval = |a: &[f64]| {
            let mut s = Sample::new(red, a);
            evaluate(&ctx, &mut s).unwrap();
            s
        };
        // Joint 1 lifts (positive work), joint 2 lowers (none).
        let (a0, b0) = ([0.3, -0.5], [0.32, -0.52]);
        let (sa, sb) = (eval(&a0), eval(&b0));
        let mut ga = [0.0; 2];
        let mut gb = [0.0; 2];
        let e = work_term(
            &ctx,
            &c,
            &sa,
            &sb,
            1.0,
            Some(&mut ga),
            Some(&mut gb),
            None,
            None,
        );
        // Trapezoidal work against the potential's change: the lifting
        // joint's work is within 1 % of its share, the lowering joint adds
        // only the smoothing.
        let x0 = 0.5 * (sa.ev.tau[0] + sb.ev.tau[0]) * 0.02;
        let x1 = 0.5 * (sa.ev.tau[1] + sb.ev.tau[1]) * -0.02;
        assert!(x0 > 0.0 && x1 < 0.0, "{x0} {x1}");
        assert!((e - x0).abs() < 0.01 * x0 + 50.0, "{e} vs {x0}");
        for j in 0..2 {
            let h = 1e-6;
            for (which, g) in [(0, ga[j]), (1, gb[j])] {
                let mut p = if which == 0 { a0 } else { b0 };
                let mut m = p;
                p[j] += h;
                m[j] -= h;
                let (fp, fm) = if which == 0 {
                    (
                        work_term(&ctx, &c, &eval(&p), &sb, 1.0, None, None, None, None),
                        work_term(&ctx, &c, &eval(&m), &sb, 1.0, None, None, None, None),
                    )
                } else {
                    (
                        work_term(&ctx, &c, &sa, &eval(&p), 1.0, None, None, None, None),
                        work_term(&ctx, &c, &sa, &eval(&m), 1.0, None, None, None, None),
                    )
                };
                let fd = (fp - fm) / (2.0 * h);
                assert!(
                    (fd - g).abs() < 1e-5 * (1.0 + fd.abs()),
                    "sample {which} joint {j}: {fd} vs {g}"
                );
            }
        }
    }
}
