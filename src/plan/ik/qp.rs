//! The path-wide QP of one SQP iteration, reduced to the per-sample null
//! space of the equality rows and solved by Clarabel.
//!
//! ## Reduction
//!
//! Sample `k` has `m_k = 2` equality rows (the tip) or `3` (tip and `phi`),
//! `J_k d_k = r_k` with `r_k` the residual (m, rad; about `1e-8` since every
//! iterate is projected onto the path). With an orthonormal basis `Z_k` (`n x
//! r_k`, `r_k = n - m_k` unless `J_k` is rank deficient) of the null space of
//! `J_k` and the minimum-norm step `d_p,k = J_k^+ r_k`, every step that meets
//! the linearised rows is `d_k = d_p,k + Z_k u_k`, and the QP becomes
//!
//! ```text
//! min_u  1/2 u^T B u + q^T u      s.t.  C u <= e         (bounds and clearance rows near activity)
//! B_kl = Z_k^T H_kl Z_l,   q_k = Z_k^T (g + H d_p)_k
//! ```
//!
//! in `sum_k r_k` variables (three per sample on a five-joint boom instead of
//! five plus two equality rows). `H` is block banded: `H_kl = a_kl W + b_kl I`
//! for `|k - l| <= 2` (motion and smoothing terms, exact) plus, on the
//! diagonal, the Gauss-Newton Hessian `cf X_k^T K X_k` of the flexure energy
//! and the constraint curvature `C_k` (below). The inequality rows are the
//! joint limits and clearance rows that a step of the screening radius can
//! reach (see [`SCREEN`]); a row left out that the step would violate is
//! added and the QP solved again. Rows at zero slack whose multiplier was
//! positive in the previous QP are held active: eliminated like the
//! equality rows (appended to `J_k`), their multipliers recovered below and
//! the row released (and the QP solved again) when one comes out negative,
//! so that the step solves the QP with every row.
//!
//! Dropping the equality rows matters for the interior-point solver: the
//! objective's curvature spans about ten decades (smoothing `~16 c_s` at the
//! sample spacing against `~c_m W (pi/N)^2` for the path-long motion), and
//! Clarabel's static regularisation (`1e-8` on every diagonal entry of the
//! scaled KKT matrix, needed for the zero block of equality rows) then
//! swamps the path-long directions: the full-space QP returned steps that
//! captured only a third of the available decrease (default boom, slab line:
//! the SQP stopped at objective 6.25 where 1.7 is reachable). Without
//! equality rows the KKT matrix is quasi-definite by itself and the static
//! regularisation is switched off.
//!
//! ## Curvature and positive definiteness
//!
//! `C_k = Z_t,k^T (sum_c lambda_c d2 tip_c + sum_j mu_j d2 (-y_j)) Z_t,k`
//! on the null space `Z_t,k` of the path's equality rows alone (so that
//! every QP of an iteration, whatever rows it holds active, has the same
//! Hessian), with the rigid-chain second derivatives `d2 p / d alpha_i d
//! alpha_j = -(p - o_max(i,j))` and the multipliers `lambda` (tip rows)
//! and `mu` (clearance rows) of the previous QP. The curvature used is `C +
//! delta I` with the first `delta` of [`SHIFTS`] for which `B` on `Z_t` is
//! positive definite (profile Cholesky factorisation); the last always is.
//! A positive definite `B` makes every QP step a descent
//! direction: with the QP's multipliers `nu >= 0`, `q^T u = -u^T B u -
//! nu^T e <= -u^T B u` (`e >= 0` at a feasible iterate), and its predicted
//! decrease `-(g^T d + 1/2 d^T H d)` vanishes only at a KKT point (Nocedal &
//! Wright, Numerical Optimization, 2nd ed., sections 3.4, 18.1, 18.4).
//!
//! ## Multipliers
//!
//! From the full-space stationarity `g + H d + J^T lambda + A^T nu = 0`:
//! `lambda_k = -(J_k J_k^T)^+ J_k (g + H d + A^T nu)_k`.

// Dense index arithmetic over joints, samples and rows reads clearer with
// explicit indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

use super::sqp::{Costs, Ctx, Duals, Sample, Stats, Target, holding_force, residual, work_term};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use std::time::Instant;

/// rad, largest component of a step the line search starts from.
pub(crate) const STEP_CAP: f64 = 1.0;

/// Inertia correction: the null-space curvature is `C + delta I` with
/// `delta` the first of these multiples of `delta_max` (the largest
/// magnitude of a negative eigenvalue of any sample's `C`) that makes `B`
/// positive definite; `delta_max` always does, since then every `C +
/// delta I` is positive semidefinite and the motion term positive definite
/// (Nocedal & Wright section 3.4; IPOPT raises its `delta_w` the same way).
/// Scaling each sample's negative curvature instead (`C + tau (C_+ - C)`,
/// `tau` = 0, 0.01, 0.1, 1) overcorrected where large negative and positive
/// parts nearly cancel: the 5-section polyline bench crawled through 30 SQP
/// iterations on the samples, 11 with this shift; pump-42m5-wall 14 either
/// way.
const SHIFTS: [f64; 6] = [0.0, 1e-4, 1e-3, 1e-2, 1e-1, 1.0];

/// rad, largest screening radius: a row enters the QP from the start when
/// its slack is below the last step's largest component (at most this);
/// rows left out that the step violates are added and the QP solved again.
/// Default boom, 500-sample slab line: 0.02 rad keeps about 450 of 5000
/// limit rows in the first QPs (13 interior-point iterations instead of 16
/// with 4000 rows at 1 rad) and costs one extra QP per plan.
pub(crate) const SCREEN: f64 = 0.02;

/// Null-space data of one sample.
struct Local {
    /// Equality rows of the path: tip, and `phi` where given.
    mt: usize,
    /// All equality rows: `mt` and the inequality rows held active.
    m: usize,
    /// Null-space dimension.
    r: usize,
    /// `Z`, `n x r` row-major, orthonormal columns.
    z: Vec<f64>,
    /// Minimum-norm step onto the linearised rows, `n`.
    dp: Vec<f64>,
    /// `J`, `m x n` row-major.
    j: Vec<f64>,
    /// `(J J^T)^+`, `m x m`.
    jjt_pinv: Vec<f64>,
}

/// Constraint curvature of one sample in the full space, restricted to the
/// null space `Z_t` of the path's equality rows: `Z_t C Z_t^T` with `C =
/// Z_t^T M Z_t`. Independent of the rows held active, so that every QP of
/// an SQP iteration has the same Hessian.
struct Curv {
    full: Vec<f64>,
    /// Magnitude of the most negative eigenvalue of `C` (0 if none).
    neg: f64,
}

/// Scalar coefficients of the motion (`a`, times `W`) and smoothing (`b`,
/// times `I`) Hessian blocks `H_{k,k+o}`, `o = 0, 1, 2`, indexed by `k`.
struct Band {
    a: [Vec<f64>; 2],
    b: [Vec<f64>; 3],
}

fn band(c: &Costs, ms: usize) -> Band {
    let mut a = [vec![0.0; ms + 1], vec![0.0; ms + 1]];
    let mut b = [vec![0.0; ms + 1], vec![0.0; ms + 1], vec![0.0; ms + 1]];
    for k in 1..=ms {
        a[0][k] = 2.0 * c.cm * if k < ms { 2.0 } else { 1.0 };
        if k < ms {
            a[1][k] = -2.0 * c.cm;
        }
    }
    if c.cs > 0.0 {
        let co = [1.0, -2.0, 1.0];
        for j in 1..ms {
            let idx = [j - 1, j, j + 1];
            for p in 0..3 {
                if idx[p] == 0 {
                    continue;
                }
                for q in p..3 {
                    b[q - p][idx[p]] += 2.0 * c.cs * co[p] * co[q];
                }
            }
        }
    }
    Band { a, b }
}

/// Gradient of the objective (variables of samples `1..`, joint-major).
pub(crate) fn gradient(ctx: &Ctx, c: &Costs, samples: &[Sample]) -> Vec<f64> {
    let n = ctx.red.n;
    let ms = samples.len() - 1;
    let var = |k: usize, i: usize| (k - 1) * n + i;
    let mut g = vec![0.0; ms * n];
    for k in 1..=ms {
        for i in 0..n {
            let d = samples[k].alpha[i] - samples[k - 1].alpha[i];
            let h = 2.0 * c.cm * ctx.w[i];
            g[var(k, i)] += h * d;
            if k >= 2 {
                g[var(k - 1, i)] -= h * d;
            }
            if c.cf > 0.0 {
                g[var(k, i)] += c.cf * samples[k].ev.genergy[i];
            }
        }
        if c.cl > 0.0 {
            let (before, at) = g.split_at_mut(var(k, 0));
            let ga = (k >= 2).then(|| &mut before[var(k - 1, 0)..var(k - 1, 0) + n]);
            work_term(
                ctx,
                c,
                &samples[k - 1],
                &samples[k],
                c.cl,
                ga,
                Some(&mut at[..n]),
                None,
                None,
            );
        }
    }
    if c.cs > 0.0 {
        let co = [1.0, -2.0, 1.0];
        for j in 1..ms {
            let idx = [j - 1, j, j + 1];
            for i in 0..n {
                let d2 =
                    samples[j + 1].alpha[i] - 2.0 * samples[j].alpha[i] + samples[j - 1].alpha[i];
                for p in 0..3 {
                    if idx[p] != 0 {
                        g[var(idx[p], i)] += 2.0 * c.cs * co[p] * d2;
                    }
                }
            }
        }
    }
    g
}

/// `y = H x` (full space) with the dense diagonal blocks `dense` (`n x n`
/// per sample `1..`).
fn hmul(ctx: &Ctx, bd: &Band, dense: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    let n = ctx.red.n;
    let ms = x.len() / n;
    let mut y = vec![0.0; x.len()];
    for k in 1..=ms {
        for o in 0..=2 {
            let l = k + o;
            if l > ms {
                break;
            }
            let cw = if o < 2 { bd.a[o][k] } else { 0.0 };
            let ci = bd.b[o][k];
            for i in 0..n {
                let h = cw * ctx.w[i] + ci;
                y[(k - 1) * n + i] += h * x[(l - 1) * n + i];
                if o > 0 {
                    y[(l - 1) * n + i] += h * x[(k - 1) * n + i];
                }
            }
        }
        let dk = &dense[k - 1];
        for i in 0..n {
            let mut v = 0.0;
            for j in 0..n {
                v += dk[i * n + j] * x[(k - 1) * n + j];
            }
            y[(k - 1) * n + i] += v;
        }
    }
    y
}

/// Rigid-chain curvature of the multiplier-weighted constraints at sample
/// `k`, `n x n` (zero without multipliers).
fn curvature(ctx: &Ctx, ev: &crate::model::statics::Eval, lt: [f64; 2], lc: &[f64]) -> Vec<f64> {
    let n = ctx.red.n;
    let mut m = vec![0.0; n * n];
    if lt == [0.0, 0.0] && lc.iter().all(|&v| v == 0.0) {
        return m;
    }
    let joint = |j: usize| if j == 0 { ctx.red.base } else { ev.pts[j - 1] };
    let tip = ev.pts[n - 1];
    for i in 0..n {
        for j in i..n {
            let o = joint(j);
            let mut v = -(lt[0] * (tip[0] - o[0]) + lt[1] * (tip[1] - o[1]));
            // point pt is o_{pt+2}: it depends on joints 0..=pt
            for (pt, &l) in lc.iter().enumerate() {
                if l != 0.0 && j <= pt {
                    v += l * (ev.pts[pt][1] - o[1]);
                }
            }
            m[i * n + j] = v;
            m[j * n + i] = v;
        }
    }
    m
}

/// A row `a^T d_k <= rhs` of sample `k`: a joint's upper or lower limit,
/// the clearance of point `o_{j+2}`, or the holding ratio of cylinder `c`
/// pushing (`Load(c, true)`: `F / extend <= L`) or pulling (`-F / retract
/// <= L`), linearised with `dF/dalpha` (exact: `dtau_s/dalpha = H_aa + H_aq
/// X`, `dr/dalpha` of the pin geometry).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Row {
    Upper(usize),
    Lower(usize),
    Clear(usize),
    Load(usize, bool),
}

/// Coefficients and right-hand side (the current slack) of `row` at `s`.
fn row_data(ctx: &Ctx, s: &Sample, row: Row) -> (Vec<f64>, f64) {
    let n = ctx.red.n;
    let mut a = vec![0.0; n];
    match row {
        Row::Upper(i) => {
            a[i] = 1.0;
            (a, ctx.hi[i] - s.alpha[i])
        }
        Row::Lower(i) => {
            a[i] = -1.0;
            (a, s.alpha[i] - ctx.lo[i])
        }
        Row::Clear(j) => {
            let jr = &s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n];
            for i in 0..n {
                a[i] = -jr[i];
            }
            (a, s.ev.pts[j][1] - ctx.ymin)
        }
        Row::Load(c, push) => {
            let f = holding_force(ctx, s, c, &mut a);
            let cy = &ctx.cyl[c];
            let (sg, avail) = if push {
                (1.0, cy.extend_n)
            } else {
                (-1.0, cy.retract_n)
            };
            for v in a.iter_mut() {
                *v *= sg / avail;
            }
            (a, ctx.load_limit - sg * f / avail)
        }
    }
}

fn local(ctx: &Ctx, s: &Sample, t: &Target, fixed: &[Row]) -> Local {
    let n = ctx.red.n;
    let ev = &s.ev;
    let mt = 2 + usize::from(t.phi.is_some());
    let m = mt + fixed.len();
    let mut j = vec![0.0; m * n];
    let mut res = vec![0.0; m];
    let tipj = n - 1;
    for c in 0..2 {
        j[c * n..c * n + n].copy_from_slice(&ev.jpts[(tipj * 2 + c) * n..(tipj * 2 + c) * n + n]);
    }
    let (rx, ry, rphi) = residual(ev, t);
    res[0] = rx;
    res[1] = ry;
    if mt == 3 {
        j[2 * n..3 * n].copy_from_slice(&ev.jtheta);
        res[2] = rphi;
    }
    for (f, &row) in fixed.iter().enumerate() {
        let (a, rhs) = row_data(ctx, s, row);
        j[(mt + f) * n..(mt + f + 1) * n].copy_from_slice(&a);
        res[mt + f] = rhs.max(0.0);
    }
    // Null space from the eigenvectors of J^T J.
    let jtj = DMatrix::from_fn(n, n, |a, b| {
        (0..m).map(|r| j[r * n + a] * j[r * n + b]).sum::<f64>()
    });
    let eig = SymmetricEigen::new(jtj);
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b));
    let null: Vec<usize> = (0..n)
        .filter(|&e| eig.eigenvalues[e] <= 1e-10 * lmax)
        .collect();
    let r = null.len();
    let mut z = vec![0.0; n * r];
    for i in 0..n {
        for (a, &e) in null.iter().enumerate() {
            z[i * r + a] = eig.eigenvectors[(i, e)];
        }
    }
    // (J J^T)^+ and d_p = J^T (J J^T)^+ res.
    let jjt = DMatrix::from_fn(m, m, |a, b| {
        (0..n).map(|i| j[a * n + i] * j[b * n + i]).sum::<f64>()
    });
    let e2 = SymmetricEigen::new(jjt);
    let l2 = e2.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b));
    let mut jjt_pinv = vec![0.0; m * m];
    for (e, &lam) in e2.eigenvalues.iter().enumerate() {
        if lam > 1e-10 * l2 {
            let v = e2.eigenvectors.column(e);
            for a in 0..m {
                for b in 0..m {
                    jjt_pinv[a * m + b] += v[a] * v[b] / lam;
                }
            }
        }
    }
    let mut y = vec![0.0; m];
    for a in 0..m {
        for b in 0..m {
            y[a] += jjt_pinv[a * m + b] * res[b];
        }
    }
    let mut dp = vec![0.0; n];
    for i in 0..n {
        for a in 0..m {
            dp[i] += j[a * n + i] * y[a];
        }
    }
    Local {
        mt,
        m,
        r,
        z,
        dp,
        j,
        jjt_pinv,
    }
}

/// [`Curv`] of sample `s` (zero without multipliers).
fn curv(ctx: &Ctx, s: &Sample, base: &Local, lt: [f64; 2], lc: &[f64]) -> Curv {
    let n = ctx.red.n;
    let mut full = vec![0.0; n * n];
    let mf = curvature(ctx, &s.ev, lt, lc);
    if mf.iter().all(|&v| v == 0.0) {
        return Curv { full, neg: 0.0 };
    }
    let (z, r) = (&base.z, base.r);
    if r == 0 {
        return Curv { full, neg: 0.0 };
    }
    let mut cz = DMatrix::<f64>::zeros(r, r);
    for a in 0..r {
        for b in 0..r {
            let mut v = 0.0;
            for i in 0..n {
                for l in 0..n {
                    v += z[i * r + a] * mf[i * n + l] * z[l * r + b];
                }
            }
            cz[(a, b)] = v;
        }
    }
    let ce = SymmetricEigen::new(cz);
    let neg = ce.eigenvalues.iter().fold(0.0f64, |m, &l| m.max(-l));
    for (e, &lam) in ce.eigenvalues.iter().enumerate() {
        // Z v, the eigenvector in the full space
        let v = ce.eigenvectors.column(e);
        let zv: Vec<f64> = (0..n)
            .map(|i| (0..r).map(|a| z[i * r + a] * v[a]).sum::<f64>())
            .collect();
        for i in 0..n {
            for j in 0..n {
                full[i * n + j] += lam * zv[i] * zv[j];
            }
        }
    }
    Curv { full, neg }
}

/// Profile Cholesky test of positive definiteness of the reduced Hessian
/// given as blocks `blk[l][o] = B_{l-o, l}` (`r_{l-o} x r_l`, row-major),
/// plus `shift` on the diagonal.
fn positive_definite(loc: &[&Local], off: &[usize], blk: &[[Vec<f64>; 3]], shift: f64) -> bool {
    let nv = *off.last().expect("offsets");
    let ms = loc.len();
    // first column of each row's profile and the row's sample
    let mut first = vec![0usize; nv];
    let mut samp = vec![0usize; nv];
    for k in 1..=ms {
        for a in 0..loc[k - 1].r {
            let row = off[k - 1] + a;
            first[row] = off[k.saturating_sub(2).max(1) - 1];
            samp[row] = k;
        }
    }
    let mut start = vec![0usize; nv + 1];
    for i in 0..nv {
        start[i + 1] = start[i] + (i - first[i] + 1);
    }
    let mut l = vec![0.0; start[nv]];
    let at = |i: usize, j: usize| start[i] + (j - first[i]);
    // fill the lower triangle: entry (i, j), j <= i, is B_{samp j, samp i}[.., ..]^T
    for i in 0..nv {
        let ki = samp[i];
        let ai = i - off[ki - 1];
        for j in first[i]..=i {
            let kj = samp[j];
            let aj = j - off[kj - 1];
            let o = ki - kj;
            let b = &blk[ki - 1][o];
            l[at(i, j)] = b[aj * loc[ki - 1].r + ai] + if i == j { shift } else { 0.0 };
        }
    }
    for i in 0..nv {
        for j in first[i]..=i {
            let lo = first[i].max(first[j]);
            let mut s = l[at(i, j)];
            for p in lo..j {
                s -= l[at(i, p)] * l[at(j, p)];
            }
            if j < i {
                l[at(i, j)] = s / l[at(j, j)];
            } else {
                if !(s > 0.0 && s.is_finite()) {
                    return false;
                }
                l[at(i, i)] = s.sqrt();
            }
        }
    }
    true
}

/// One QP step.
pub(crate) struct Step {
    /// Full-space step (variables of samples `1..`, joint-major).
    pub d: Vec<f64>,
    /// `g^T d`.
    pub slope: f64,
    /// Predicted decrease `-(g^T d + 1/2 d^T H d)`.
    pub decrease: f64,
    /// Largest `|d|`.
    pub dmax: f64,
    /// Whether the step solves the QP (every row held active has a
    /// multiplier `>= 0`); else it is a descent direction only.
    pub solved: bool,
}

/// Why a QP gave no step.
#[derive(Debug, Clone, Copy)]
pub(crate) enum QpFailure {
    Infeasible,
    Numerical,
}

/// Build and solve the reduced QP at `samples`; updates `duals` with the
/// QP's multipliers. Rows whose slack is below `radius` (rad of joint
/// motion) are in the QP from the start; rows at zero slack with a positive
/// multiplier in the previous QP are held active (eliminated with the
/// equality rows) and released when their multiplier comes out negative.
pub(crate) fn step(
    ctx: &Ctx,
    c: &Costs,
    samples: &[Sample],
    targets: &[Target],
    duals: &mut Duals,
    radius: f64,
    stats: &mut Stats,
) -> Result<Step, QpFailure> {
    let n = ctx.red.n;
    let ms = samples.len() - 1;
    let valid = duals.valid;
    // Working set and screened inequality rows per sample.
    let mut fixed: Vec<Vec<Row>> = vec![Vec::new(); ms];
    let mut ineq: Vec<Vec<Row>> = vec![Vec::new(); ms];
    for k in 1..=ms {
        let s = &samples[k];
        for i in 0..n {
            for (row, slack, nu) in [
                (Row::Upper(i), ctx.hi[i] - s.alpha[i], duals.hi[k * n + i]),
                (Row::Lower(i), s.alpha[i] - ctx.lo[i], duals.lo[k * n + i]),
            ] {
                if valid && slack <= 0.0 && nu > 0.0 {
                    fixed[k - 1].push(row);
                } else if slack < radius {
                    ineq[k - 1].push(row);
                }
            }
        }
        for j in 0..n - 1 {
            let margin = s.ev.pts[j][1] - ctx.ymin;
            let jr = &s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n];
            let reach: f64 = jr.iter().map(|v| v.abs() * radius).sum();
            if valid && margin <= 1e-9 && duals.clear[k * n + j] > 0.0 {
                fixed[k - 1].push(Row::Clear(j));
            } else if margin < reach {
                ineq[k - 1].push(Row::Clear(j));
            }
        }
        if ctx.load_limit.is_finite() {
            for c in 0..ctx.cyl.len() {
                for push in [true, false] {
                    let row = Row::Load(c, push);
                    let (a, slack) = row_data(ctx, s, row);
                    let reach: f64 = a.iter().map(|v| v.abs() * radius).sum();
                    if slack < reach {
                        ineq[k - 1].push(row);
                    }
                }
            }
        }
    }
    let bd = band(c, ms);
    let g = gradient(ctx, c, samples);
    let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Null spaces of the path's equality rows, the curvature on them and
    // its inertia correction (so the same for every set of rows held
    // active).
    let base: Vec<Local> = (1..=ms)
        .into_par_iter()
        .map(|k| local(ctx, &samples[k], &targets[k], &[]))
        .collect();
    let cv: Vec<Curv> = (1..=ms)
        .into_par_iter()
        .map(|k| {
            if valid {
                curv(
                    ctx,
                    &samples[k],
                    &base[k - 1],
                    duals.tip[k],
                    &duals.clear[k * n..k * n + n],
                )
            } else {
                Curv {
                    full: vec![0.0; n * n],
                    neg: 0.0,
                }
            }
        })
        .collect();
    let curved = cv.iter().any(|c| c.neg > 0.0);
    let dense0 = dense_blocks(ctx, c, samples, &cv, &base, 0.0);
    let bref: Vec<&Local> = base.iter().collect();
    // B on Z_t without the shift; with it, B + delta I (Z_t orthonormal).
    let blk0 = reduced_blocks(ctx, &bref, &bd, &dense0);
    let mut shift = 0.0;
    if curved {
        let mut boff = vec![0usize; ms + 1];
        for k in 1..=ms {
            boff[k] = boff[k - 1] + bref[k - 1].r;
        }
        let nmax = cv.iter().fold(0.0f64, |m, c| m.max(c.neg));
        for (ti, &t) in SHIFTS.iter().enumerate() {
            shift = t * nmax;
            if ti + 1 == SHIFTS.len() || positive_definite(&bref, &boff, &blk0, shift) {
                break;
            }
        }
        if shift > 0.0 {
            stats.inertia_corrections += 1;
        }
    }
    let dense = if shift > 0.0 {
        dense_blocks(ctx, c, samples, &cv, &base, shift)
    } else {
        dense0.clone()
    };
    // Null spaces with the rows held active (the base where there are none).
    let mut own: Vec<Option<Local>> = (0..ms).map(|_| None).collect();
    let mut dirty: Vec<bool> = fixed.iter().map(|f| !f.is_empty()).collect();
    for round in 0..8 {
        let last = round == 7;
        let fresh: Vec<(usize, Local)> = (1..=ms)
            .into_par_iter()
            .filter(|&k| dirty[k - 1])
            .map(|k| (k, local(ctx, &samples[k], &targets[k], &fixed[k - 1])))
            .collect();
        for (k, l) in fresh {
            own[k - 1] = Some(l);
            dirty[k - 1] = false;
        }
        for k in 1..=ms {
            if fixed[k - 1].is_empty() {
                own[k - 1] = None;
            }
        }
        let lref: Vec<&Local> = own
            .iter()
            .zip(&base)
            .map(|(o, b)| o.as_ref().unwrap_or(b))
            .collect();
        let mut off = vec![0usize; ms + 1];
        for k in 1..=ms {
            off[k] = off[k - 1] + lref[k - 1].r;
        }
        let nv = off[ms];
        let mut blk = if fixed.iter().all(|f| f.is_empty()) {
            blk0.clone()
        } else {
            reduced_blocks(ctx, &lref, &bd, &dense0)
        };
        if shift > 0.0 {
            for (l, b) in blk.iter_mut().enumerate() {
                let r = lref[l].r;
                for a in 0..r {
                    b[0][a * r + a] += shift;
                }
            }
        }
        // Reduced linear term q = Z^T (g + H d_p).
        let mut dpf = vec![0.0; ms * n];
        for k in 1..=ms {
            dpf[(k - 1) * n..k * n].copy_from_slice(&lref[k - 1].dp);
        }
        let hdp = hmul(ctx, &bd, &dense, &dpf);
        let mut q = vec![0.0; nv];
        for k in 1..=ms {
            let lk = lref[k - 1];
            for a in 0..lk.r {
                let mut v = 0.0;
                for i in 0..n {
                    v += lk.z[i * lk.r + a] * (g[(k - 1) * n + i] + hdp[(k - 1) * n + i]);
                }
                q[off[k - 1] + a] = v;
            }
        }
        let scale = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = if scale > 0.0 { scale } else { 1.0 };
        // Inequality rows in the reduced variables.
        let mut ai = Vec::new();
        let mut aj = Vec::new();
        let mut av = Vec::new();
        let mut b = Vec::new();
        let mut rows: Vec<(usize, Row, Vec<f64>)> = Vec::new();
        for k in 1..=ms {
            let lk = lref[k - 1];
            for &row in &ineq[k - 1] {
                let (a, rhs) = row_data(ctx, &samples[k], row);
                let adp: f64 = (0..n).map(|i| a[i] * lk.dp[i]).sum();
                let ri = rows.len();
                for col in 0..lk.r {
                    let v: f64 = (0..n).map(|i| a[i] * lk.z[i * lk.r + col]).sum();
                    if v != 0.0 {
                        ai.push(ri);
                        aj.push(off[k - 1] + col);
                        av.push(v);
                    }
                }
                // A row not met at the iterate (a holding ratio above the
                // load limit where no pose meets it) may not grow; the QP
                // stays feasible with d = 0.
                b.push((rhs - adp).max(0.0));
                rows.push((k, row, a));
            }
        }
        let nrow = rows.len();
        let (u, z): (Vec<f64>, Vec<f64>) = if nv == 0 {
            (Vec::new(), vec![0.0; nrow])
        } else {
            let p = upper_csc(&lref, &off, &blk, scale);
            let qs: Vec<f64> = q.iter().map(|v| v / scale).collect();
            let a = CscMatrix::new_from_triplets(nrow, nv, ai, aj, av);
            let cones = [NonnegativeConeT(nrow)];
            let settings = DefaultSettings::<f64> {
                verbose: false,
                max_iter: 100,
                static_regularization_enable: false,
                equilibrate_enable: false,
                presolve_enable: false,
                // The reduced Hessian spans ten decades; with the gradient
                // scaled to 1 the first solve's dual residual comes out at
                // 1e-8 to 2e-8 (iterative refinement included), and at the
                // default 1e-8 Clarabel then iterates 7 times for nothing
                // on QPs without rows (default boom, slab line: 15
                // interior-point iterations per plan instead of 8).
                tol_feas: 1e-7,

                ..DefaultSettings::default()
            };
            let ts = Instant::now();
            let mut solver =
                DefaultSolver::new(&p, &qs, &a, &b, &cones[..usize::from(nrow > 0)], settings)
                    .map_err(|_| QpFailure::Numerical)?;
            solver.solve();
            stats.clarabel_s += ts.elapsed().as_secs_f64();
            stats.qp_solves += 1;
            stats.qp_iterations += solver.solution.iterations as usize;
            match solver.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {}
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                    return Err(QpFailure::Infeasible);
                }
                _ => return Err(QpFailure::Numerical),
            }
            (
                solver.solution.x.clone(),
                solver.solution.z.iter().map(|v| v * scale).collect(),
            )
        };
        // Full-space step.
        let mut d = dpf;
        for k in 1..=ms {
            let lk = lref[k - 1];
            for i in 0..n {
                let mut v = 0.0;
                for a in 0..lk.r {
                    v += lk.z[i * lk.r + a] * u[off[k - 1] + a];
                }
                d[(k - 1) * n + i] += v;
            }
        }
        // Rows left out that the step violates.
        let mut changed = false;
        for k in 1..=ms {
            let s = &samples[k];
            let dk = &d[(k - 1) * n..k * n];
            let mut cand = Vec::new();
            for i in 0..n {
                let na = s.alpha[i] + dk[i];
                if na > ctx.hi[i] + 1e-12 {
                    cand.push(Row::Upper(i));
                }
                if na < ctx.lo[i] - 1e-12 {
                    cand.push(Row::Lower(i));
                }
            }
            for j in 0..n - 1 {
                let jr = &s.ev.jpts[(j * 2 + 1) * n..(j * 2 + 1) * n + n];
                let dy: f64 = (0..n).map(|i| jr[i] * dk[i]).sum();
                if s.ev.pts[j][1] + dy < ctx.ymin - 1e-12 {
                    cand.push(Row::Clear(j));
                }
            }
            if ctx.load_limit.is_finite() {
                for c in 0..ctx.cyl.len() {
                    for push in [true, false] {
                        let row = Row::Load(c, push);
                        let (a, rhs) = row_data(ctx, s, row);
                        let ad: f64 = (0..n).map(|i| a[i] * dk[i]).sum();
                        if ad > rhs.max(0.0) + 1e-12 {
                            cand.push(row);
                        }
                    }
                }
            }
            for row in cand {
                if !ineq[k - 1].contains(&row) && !fixed[k - 1].contains(&row) {
                    ineq[k - 1].push(row);
                    changed = true;
                }
            }
        }
        if changed && !last {
            continue;
        }
        // Multipliers of every equality row: -(J J^T)^+ J (g + H d + A^T nu)_k.
        let hd = hmul(ctx, &bd, &dense, &d);
        let mut v = g.clone();
        for (x, y) in v.iter_mut().zip(&hd) {
            *x += y;
        }
        for (ri, (k, _, a)) in rows.iter().enumerate() {
            for i in 0..n {
                v[(k - 1) * n + i] += a[i] * z[ri];
            }
        }
        duals.clear.iter_mut().for_each(|x| *x = 0.0);
        duals.hi.iter_mut().for_each(|x| *x = 0.0);
        duals.lo.iter_mut().for_each(|x| *x = 0.0);
        let set = |k: usize, row: Row, nu: f64, duals: &mut Duals| match row {
            Row::Upper(i) => duals.hi[k * n + i] = nu,
            Row::Lower(i) => duals.lo[k * n + i] = nu,
            Row::Clear(j) => duals.clear[k * n + j] = nu,
            Row::Load(..) => {}
        };
        for (ri, (k, row, _)) in rows.iter().enumerate() {
            set(*k, *row, z[ri], duals);
        }
        let mut released = false;
        for k in 1..=ms {
            let lk = lref[k - 1];
            let m = lk.m;
            let mut jv = vec![0.0; m];
            for r in 0..m {
                for i in 0..n {
                    jv[r] += lk.j[r * n + i] * v[(k - 1) * n + i];
                }
            }
            let mut lam = vec![0.0; m];
            for a in 0..m {
                for b in 0..m {
                    lam[a] -= lk.jjt_pinv[a * m + b] * jv[b];
                }
            }
            duals.tip[k] = [lam[0], lam[1]];
            let mut keep = Vec::with_capacity(fixed[k - 1].len());
            for (f, &row) in fixed[k - 1].iter().enumerate() {
                let nu = lam[lk.mt + f];
                if nu < -1e-9 * gmax {
                    // On the last round the row stays held and the step
                    // is a descent direction, not the QP's solution.
                    released = true;
                    if !last {
                        ineq[k - 1].push(row);
                        dirty[k - 1] = true;
                        continue;
                    }
                    keep.push(row);
                } else {
                    keep.push(row);
                    set(k, row, nu.max(0.0), duals);
                }
            }
            fixed[k - 1] = keep;
        }
        duals.valid = true;
        if released && !last {
            continue;
        }
        let slope: f64 = g.iter().zip(&d).map(|(a, b)| a * b).sum();
        let dhd: f64 = hd.iter().zip(&d).map(|(a, b)| a * b).sum();
        let dmax = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        return Ok(Step {
            d,
            slope,
            decrease: -(slope + 0.5 * dhd),
            dmax,
            solved: !changed && !released,
        });
    }
    Err(QpFailure::Numerical)
}

/// Dense diagonal blocks of `H` in the full space, `cf X^T K X` + the
/// positive work's curvature of the two intervals at the sample
/// ([`work_term`]) `+ Z_t (C + shift I) Z_t^T` per sample.
fn dense_blocks(
    ctx: &Ctx,
    c: &Costs,
    samples: &[Sample],
    cv: &[Curv],
    base: &[Local],
    shift: f64,
) -> Vec<Vec<f64>> {
    (1..samples.len())
        .map(|k| {
            let mut d: Vec<f64> = cv[k - 1]
                .full
                .iter()
                .zip(&samples[k].ev.henergy)
                .map(|(e, h)| c.cf * h + e)
                .collect();
            if c.cl > 0.0 {
                // The interval ending at sample k and the one starting there.
                work_term(
                    ctx,
                    c,
                    &samples[k - 1],
                    &samples[k],
                    c.cl,
                    None,
                    None,
                    None,
                    Some(&mut d),
                );
                if k + 1 < samples.len() {
                    work_term(
                        ctx,
                        c,
                        &samples[k],
                        &samples[k + 1],
                        c.cl,
                        None,
                        None,
                        Some(&mut d),
                        None,
                    );
                }
            }
            let (z, r) = (&base[k - 1].z, base[k - 1].r);
            if shift > 0.0 && r > 0 {
                let n = z.len() / r;
                for i in 0..n {
                    for j in 0..n {
                        d[i * n + j] +=
                            shift * (0..r).map(|a| z[i * r + a] * z[j * r + a]).sum::<f64>();
                    }
                }
            }
            d
        })
        .collect()
}

/// The reduced blocks `blk[l][o] = B_{l-o, l}` of `H` (band and `dense`).
fn reduced_blocks(ctx: &Ctx, loc: &[&Local], bd: &Band, dense: &[Vec<f64>]) -> Vec<[Vec<f64>; 3]> {
    let n = ctx.red.n;
    let ms = loc.len();
    (1..=ms)
        .into_par_iter()
        .map(|l| {
            let ll = loc[l - 1];
            let rl = ll.r;
            // (dense + band diagonal) Z_l, n x r_l
            let dl = &dense[l - 1];
            let mut dz = vec![0.0; n * rl];
            for i in 0..n {
                for j in 0..n {
                    let dij = dl[i * n + j];
                    if dij != 0.0 {
                        for b in 0..rl {
                            dz[i * rl + b] += dij * ll.z[j * rl + b];
                        }
                    }
                }
            }
            let mut out: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
            for o in 0..=2 {
                if o >= l {
                    break;
                }
                let k = l - o;
                let lk = loc[k - 1];
                let cw = if o < 2 { bd.a[o][k] } else { 0.0 };
                let ci = bd.b[o][k];
                let mut b = vec![0.0; lk.r * rl];
                for i in 0..n {
                    let h = cw * ctx.w[i] + ci;
                    for a in 0..lk.r {
                        let za = lk.z[i * lk.r + a];
                        for bb in 0..rl {
                            let mut v = h * ll.z[i * rl + bb];
                            if o == 0 {
                                v += dz[i * rl + bb];
                            }
                            b[a * rl + bb] += za * v;
                        }
                    }
                }
                out[o] = b;
            }
            out
        })
        .collect()
}

/// The upper triangle of `B / scale` in compressed columns.
fn upper_csc(loc: &[&Local], off: &[usize], blk: &[[Vec<f64>; 3]], scale: f64) -> CscMatrix<f64> {
    let ms = loc.len();
    let nv = off[ms];
    let mut colptr = Vec::with_capacity(nv + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for l in 1..=ms {
        let ll = loc[l - 1];
        for bcol in 0..ll.r {
            for o in (0..=2).rev() {
                if o >= l {
                    continue;
                }
                let k = l - o;
                let lk = loc[k - 1];
                let b = &blk[l - 1][o];
                for a in 0..lk.r {
                    if o == 0 && a > bcol {
                        break;
                    }
                    rowval.push(off[k - 1] + a);
                    nzval.push(b[a * ll.r + bcol] / scale);
                }
            }
            colptr.push(rowval.len());
        }
    }
    CscMatrix::new(nv, nv, colptr, rowval, nzval)
}
