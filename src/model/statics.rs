//! Statics (model.md section 5): the potential `U = U_e + U_g`, its
//! gradient and Hessian in closed form, the static equilibrium `q_s(alpha)`
//! (`dU/dq = K q + g_q(alpha, q) = 0`, Newton) with its sensitivity
//! `dq_s/dalpha`, and the holding torques `tau_s = dU/dalpha` at
//! `(alpha, q_s)` with theirs, `dtau_s/dalpha = H_aa + H_aq dq_s/dalpha`.
//! One implementation serves the planner, `pose`, the quasi-static inverse
//! dynamics and the modal analysis.
//!
//! ## Closed form
//!
//! The gravity potential of model.md section 4 collapses link by link. With
//! `o_{k+1} = o_k + A(theta_k) r_k(l_k)` (section 3) the height of a mass
//! point `P` of link `k` is `Y_P = y_b + sum_{j<k} [A(theta_j) r_j(l_j)]_y +
//! [A(theta_k) r_P]_y`, so
//!
//! ```text
//! U = sum_k 1/2 q_k^T K_k q_k + g sum_k [ sin(theta_k) S_kx(q_k) + cos(theta_k) S_ky(q_k) ] + g M y_b
//! S_k(q) = [ s0_k - 1/2 q^T Gs_k q ,  b_k^T q ]                   (kg m, link-k frame)
//! s0_k = sum_P m_P x_P + D_k l_k,  Gs_k = sum_P m_P G_P + D_k G_k(l_k),  b_k = sum_P m_P phi_P + D_k phi(l_k)
//! theta_k = sum_{j<=k} alpha_j + sum_{j<k} psi_j^T q_j = c_k^T z
//! ```
//!
//! (`D_k` the mass distal of link `k`, `M` the total mass; the sums run over
//! the same quadrature points and point masses as the model, so this is the
//! model's `U_g` to round-off.) Gradient and Hessian follow in closed form
//! (`a_k = sin S_x + cos S_y`, `a'_k = cos S_x - sin S_y`):
//!
//! ```text
//! dU/dz   = K q + g sum_k [ a'_k c_k + E_k^T (-sin Gs_k q_k + cos b_k) ]
//! d2U/dz2 = K + g sum_k [ -a_k c_k c_k^T + c_k w_k^T E_k + E_k^T w_k c_k^T - sin(theta_k) E_k^T Gs_k E_k ]
//! w_k     = -cos Gs_k q_k - sin b_k
//! ```
//!
//! (one `O(n N^2)` assembly instead of `2N` gradient evaluations of a
//! finite-difference Hessian). The static
//! deflection `q_s(alpha)` solves `dU/dq = 0` by Newton, warm-started from the
//! previous `q`; its sensitivity is the implicit-function-theorem result
//! `dq_s/dalpha = -H_qq^{-1} H_qalpha`, using the last Newton factorisation.

// Dense index arithmetic over joints, modes and rows reads clearer with
// explicit indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

use super::linalg::{cholesky_in_place, cholesky_solve};
use super::shapes::MAX_MODES;
use super::{Model, Workspace};
use crate::config::BeamKinematics;
use nalgebra::{DMatrix, DVector};

const MM: usize = MAX_MODES;

/// Per-link constants of the reduced potential.
#[derive(Debug, Clone)]
pub(crate) struct RLink {
    /// Index of `alpha_k` in `z`.
    pub off: usize,
    /// Modes.
    pub m: usize,
    /// Index of the link's first modal coordinate among all modal ones.
    pub qoff: usize,
    /// m, length.
    pub l: f64,
    /// kg m.
    pub s0: f64,
    /// kg/m, `Gs_k`, row-major `MM x MM`.
    pub gs: [f64; MM * MM],
    /// kg, `b_k`.
    pub b: [f64; MM],
    /// 1/m, `G_k(l_k)` of the link tip (zero for paper kinematics).
    pub gt: [f64; MM * MM],
    /// `phi_p(1)` at the tip (zero for paper kinematics).
    pub phit: [f64; MM],
    /// 1/m, tip slope `psi_p` (zero for paper kinematics).
    pub tau: [f64; MM],
    /// N/m, modal stiffness.
    pub k: [f64; MM],
}

/// The reduced model.
#[derive(Debug, Clone)]
pub(crate) struct Reduced {
    pub n: usize,
    pub ndof: usize,
    pub nq: usize,
    /// `z` indices of the modal coordinates, in order.
    pub qidx: Vec<usize>,
    pub links: Vec<RLink>,
    pub g: f64,
    pub base: [f64; 2],
    /// m, undeformed length.
    pub length: f64,
    /// N, `E_c / L`: the force scale of the residual test.
    pub force_scale: f64,
    /// Per coordinate of `z`: its coefficient `c_i` in the absolute angles
    /// `theta_k` (1 for a joint angle, the tip slope `psi_p` for a modal
    /// coordinate), its entry link `e(i)` (the first `k` whose `theta_k`
    /// holds it; `n` for the last link's modes) and whether it is a joint
    /// angle ([`Reduced::grad_hess`]).
    pub zc: Vec<f64>,
    pub ze: Vec<usize>,
    pub ze_joint: Vec<bool>,
}

/// Scratch of one sample (no allocation during evaluation).
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    pub grad: Vec<f64>,
    pub hess: Vec<f64>,
    pub chol: Vec<f64>,
    pub rhs: Vec<f64>,
    dth: Vec<f64>,
    /// Per link: `a_k`, `a'_k`, `sin(theta_k)` ([`Reduced::grad_hess`]).
    av: Vec<f64>,
    apv: Vec<f64>,
    sn: Vec<f64>,
    /// Per modal coordinate: `w_k` ([`Reduced::grad_hess`]).
    wv: Vec<f64>,
    /// Suffix sums `A_k`, `A'_k`, `n + 1` entries.
    asuf: Vec<f64>,
    psuf: Vec<f64>,
}

/// Pose data of one sample at its joint angles: positions, Jacobians with
/// respect to `alpha` (total derivatives through `q_s(alpha)` for the flex
/// planner), elastic energy and its derivatives.
#[derive(Debug, Clone)]
pub(crate) struct Eval {
    /// m, `o_2 .. o_n` and the tip (`n` points).
    pub pts: Vec<[f64; 2]>,
    /// Jacobians of `pts`: entry `(j * 2 + c) * n + i` is `d pts[j][c] / d alpha_i`.
    pub jpts: Vec<f64>,
    /// rad, `theta_n` (absolute angle of the last link's base frame).
    pub theta: f64,
    /// `d theta_n / d alpha`.
    pub jtheta: Vec<f64>,
    /// J, `1/2 q^T K q`.
    pub energy: f64,
    /// J/rad, gradient of `energy` in `alpha`.
    pub genergy: Vec<f64>,
    /// Gauss-Newton Hessian `X^T K X` (`X = dq_s/dalpha`), row-major `n x n`.
    pub henergy: Vec<f64>,
    /// `X = dq_s/dalpha`, row-major `nq x n`.
    pub x: Vec<f64>,
    /// N m, holding torques `tau_s,i = dU/dalpha_i` at `(alpha, q)`.
    pub tau: Vec<f64>,
    /// `d tau_s / d alpha = H_aa + H_aq X`, row-major `n x n` (entry
    /// `i * n + j` is `d tau_i / d alpha_j`).
    pub jtau: Vec<f64>,
}

impl Reduced {
    /// A placeholder of no links (replaced in [`Model::new`]).
    pub(crate) fn empty() -> Self {
        Self {
            n: 0,
            ndof: 0,
            nq: 0,
            qidx: Vec::new(),
            links: Vec::new(),
            g: 0.0,
            base: [0.0; 2],
            length: 0.0,
            force_scale: 0.0,
            zc: Vec::new(),
            ze: Vec::new(),
            ze_joint: Vec::new(),
        }
    }

    /// The closed-form constants of `model`'s links.
    pub fn new(model: &Model) -> Self {
        let paper = model.kinematics == BeamKinematics::Paper;
        let masses: Vec<f64> = model
            .links
            .iter()
            .map(|l| l.points.iter().map(|p| p.mass).sum())
            .collect();
        let mut links = Vec::with_capacity(model.n);
        let mut qoff = 0;
        for (i, l) in model.links.iter().enumerate() {
            let m = l.modes;
            let distal: f64 = masses[i + 1..].iter().sum();
            let mut s0 = distal * l.length;
            let mut gs = [0.0; MM * MM];
            let mut b = [0.0; MM];
            for p in &l.points {
                s0 += p.mass * p.x;
                for a in 0..m {
                    b[a] += p.mass * p.phi[a];
                    for c in 0..m {
                        gs[a * MM + c] += p.mass * p.g[a * MM + c];
                    }
                }
            }
            let (mut gt, mut phit, mut tau) = ([0.0; MM * MM], [0.0; MM], [0.0; MM]);
            if !paper {
                for a in 0..m {
                    phit[a] = l.tip.phi[a];
                    tau[a] = l.tip_slope[a];
                    b[a] += distal * l.tip.phi[a];
                    for c in 0..m {
                        gt[a * MM + c] = l.tip.g[a * MM + c];
                        gs[a * MM + c] += distal * l.tip.g[a * MM + c];
                    }
                }
            }
            let mut k = [0.0; MM];
            k[..m].copy_from_slice(&l.stiffness[..m]);
            links.push(RLink {
                off: l.offset,
                m,
                qoff,
                l: l.length,
                s0,
                gs,
                b,
                gt,
                phit,
                tau,
                k,
            });
            qoff += m;
        }
        let qidx = (0..model.ndof).filter(|&k| !model.is_joint(k)).collect();
        let mut zc = vec![0.0; model.ndof];
        let mut ze = vec![0; model.ndof];
        let mut ze_joint = vec![false; model.ndof];
        for (k, l) in links.iter().enumerate() {
            zc[l.off] = 1.0;
            ze[l.off] = k;
            ze_joint[l.off] = true;
            for a in 0..l.m {
                zc[l.off + 1 + a] = l.tau[a];
                ze[l.off + 1 + a] = k + 1;
            }
        }
        Self {
            n: model.n,
            ndof: model.ndof,
            nq: qoff,
            qidx,
            links,
            g: model.gravity,
            base: model.base,
            length: model.total_length(),
            force_scale: model.characteristic_energy() / model.total_length(),
            zc,
            ze,
            ze_joint,
        }
    }

    pub fn scratch(&self) -> Scratch {
        let nd = self.ndof;
        Scratch {
            grad: vec![0.0; nd],
            hess: vec![0.0; nd * nd],
            chol: vec![0.0; self.nq * self.nq],
            rhs: vec![0.0; self.nq],
            dth: vec![0.0; self.n],
            av: vec![0.0; self.n],
            apv: vec![0.0; self.n],
            sn: vec![0.0; self.n],
            wv: vec![0.0; self.nq],
            asuf: vec![0.0; self.n + 1],
            psuf: vec![0.0; self.n + 1],
        }
    }

    pub fn eval_buffers(&self) -> Eval {
        let n = self.n;
        Eval {
            pts: vec![[0.0; 2]; n],
            jpts: vec![0.0; 2 * n * n],
            theta: 0.0,
            jtheta: vec![0.0; n],
            energy: 0.0,
            genergy: vec![0.0; n],
            henergy: vec![0.0; n * n],
            x: vec![0.0; self.nq * n],
            tau: vec![0.0; n],
            jtau: vec![0.0; n * n],
        }
    }

    /// Gradient (and, if `with_hess`, Hessian into `sc.hess`, row-major) of
    /// the potential `U` at `z` (module doc); gradient into `sc.grad`.
    ///
    /// The coefficient of coordinate `i` in `theta_k` is the same `c_i` (1
    /// for a joint angle, `psi_p` for a modal coordinate) in every link `k`
    /// from its entry link `e(i)` on (`e(alpha_k) = k`, `e(q_k) = k + 1`),
    /// so the chain sums collapse into suffix sums of the links' `a_k` and
    /// `a'_k`, `A_k = sum_{j >= k} a_j`, `A'_k = sum_{j >= k} a'_j`:
    ///
    /// ```text
    /// g sum_k a'_k c_k,i          = g c_i A'_{e(i)}
    /// -g sum_k a_k c_k,i c_k,j     = -g c_i c_j A_{max(e(i), e(j))}
    /// ```
    ///
    /// (`e` is non-decreasing along `z`, so for `i <= j` the max is `e(j)`):
    /// one pass over the lower triangle instead of a `|c_k|^2` update per
    /// link. The own-link terms `c_k w_k^T E_k` and `-sin(theta_k) Gs_k`
    /// are added on the rows of link `k`'s modes, then the lower triangle
    /// is mirrored.
    pub fn grad_hess(&self, z: &[f64], sc: &mut Scratch, with_hess: bool) {
        let nd = self.ndof;
        let n = self.n;
        let g = self.g;
        let mut theta = 0.0;
        // forward: theta_k, a_k, a'_k, the own-mode gradient and w_k
        for (k, l) in self.links.iter().enumerate() {
            let m = l.m;
            theta += z[l.off];
            let q = &z[l.off + 1..l.off + 1 + m];
            let mut gq = [0.0; MM];
            let (mut sx, mut sy) = (l.s0, 0.0);
            for a in 0..m {
                let mut t = 0.0;
                for c in 0..m {
                    t += l.gs[a * MM + c] * q[c];
                }
                gq[a] = t;
                sx -= 0.5 * t * q[a];
                sy += l.b[a] * q[a];
            }
            let (s, c) = theta.sin_cos();
            sc.av[k] = s * sx + c * sy;
            sc.apv[k] = c * sx - s * sy;
            sc.sn[k] = s;
            for a in 0..m {
                sc.grad[l.off + 1 + a] = l.k[a] * q[a] + g * (-s * gq[a] + c * l.b[a]);
                sc.wv[l.qoff + a] = -c * gq[a] - s * l.b[a];
                theta += l.tau[a] * q[a];
            }
        }
        // suffix sums A_k, A'_k (A_n = A'_n = 0)
        sc.asuf[n] = 0.0;
        sc.psuf[n] = 0.0;
        for k in (0..n).rev() {
            sc.asuf[k] = sc.asuf[k + 1] + sc.av[k];
            sc.psuf[k] = sc.psuf[k + 1] + sc.apv[k];
        }
        for (i, (&ci, &ei)) in self.zc.iter().zip(&self.ze).enumerate() {
            let t = g * ci * sc.psuf[ei];
            if self.ze_joint[i] {
                sc.grad[i] = t;
            } else {
                sc.grad[i] += t;
            }
        }
        if !with_hess {
            return;
        }
        let hess = &mut sc.hess[..nd * nd];
        // lower triangle of -g c_i c_j A_{e(j)}
        for (j, row) in hess.chunks_exact_mut(nd).enumerate() {
            let f = -g * self.zc[j] * sc.asuf[self.ze[j]];
            for (h, &ci) in row[..=j].iter_mut().zip(&self.zc) {
                *h = f * ci;
            }
        }
        // own-link terms on the rows of link k's modes: g w_ka c_i for the
        // coordinates i <= alpha_k (those in c_k), -g sin(theta_k) Gs_k on
        // the own block (lower half), K on the diagonal
        for (k, l) in self.links.iter().enumerate() {
            let s = sc.sn[k];
            for a in 0..l.m {
                let ka = l.off + 1 + a;
                let row = &mut hess[ka * nd..ka * nd + ka + 1];
                let gw = g * sc.wv[l.qoff + a];
                for (h, &ci) in row[..=l.off].iter_mut().zip(&self.zc) {
                    *h += gw * ci;
                }
                for cc in 0..=a {
                    row[l.off + 1 + cc] -= g * s * l.gs[a * MM + cc];
                }
                row[ka] += l.k[a];
            }
        }
        // the upper half from the lower
        for r in 0..nd {
            let (top, bottom) = hess.split_at_mut((r + 1) * nd);
            let upper = &mut top[r * nd + r + 1..];
            for (u, row) in upper.iter_mut().zip(bottom.chunks_exact(nd)) {
                *u = row[r];
            }
        }
    }

    /// Gradient of `U` at `z` into `sc.grad` and the lower triangle of the
    /// elastic block `H_qq` (row-major `nq x nq`, modal coordinates in
    /// order) into `sc.chol`: the entries of [`Reduced::grad_hess`]'s
    /// Hessian at the modal rows and columns, by the same operations in the
    /// same order (so the same bits), without the joint rows and columns
    /// nor the upper half. For row `q_ka` (mode `a` of link `k`) and column
    /// `q_i`, `i <= ka`:
    ///
    /// ```text
    /// H_qq[ka, i] = -g c_ka c_i A_{k+1} + g w_ka c_i            (i of an earlier link)
    /// H_qq[ka, i] = -g c_ka c_i A_{k+1} - g sin(theta_k) Gs_k[a, i] (+ K_a on the diagonal)  (i of link k)
    /// ```
    pub fn grad_hqq(&self, z: &[f64], sc: &mut Scratch) {
        self.grad_hess(z, sc, false);
        let nq = self.nq;
        let g = self.g;
        for (k, l) in self.links.iter().enumerate() {
            let s = sc.sn[k];
            for a in 0..l.m {
                let ka = l.off + 1 + a;
                let ra = l.qoff + a;
                let f = -g * self.zc[ka] * sc.asuf[self.ze[ka]];
                let gw = g * sc.wv[ra];
                let row = &mut sc.chol[ra * nq..ra * nq + ra + 1];
                for (h, &zi) in row[..l.qoff].iter_mut().zip(&self.qidx) {
                    let ci = self.zc[zi];
                    *h = f * ci + gw * ci;
                }
                for cc in 0..=a {
                    let ci = self.zc[l.off + 1 + cc];
                    row[l.qoff + cc] = f * ci - g * s * l.gs[a * MM + cc];
                }
                row[ra] += l.k[a];
            }
        }
    }

    /// Static equilibrium `dU/dq = 0` at the joint angles of `z` by Newton
    /// from the `q` in `z` (updated in place), to the planner's tolerance
    /// ([`Newton::PLANNER`]). Leaves the Cholesky factor of `H_qq` at (within
    /// the step tolerance of) the solution in `sc.chol`, the full Hessian in
    /// `sc.hess`, the gradient in `sc.grad` and the last Newton step in
    /// `sc.rhs`. Returns the Newton iterations.
    pub fn statics(&self, z: &mut [f64], sc: &mut Scratch) -> Result<usize, StaticsFailure> {
        self.newton(z, sc, &Newton::PLANNER)
    }

    /// Newton on `dU/dq = 0` with `opts` (see [`Reduced::statics`]).
    pub fn newton(
        &self,
        z: &mut [f64],
        sc: &mut Scratch,
        opts: &Newton,
    ) -> Result<usize, StaticsFailure> {
        self.newton_with(z, sc, opts, true)
    }

    /// [`Reduced::newton`] building only the elastic block `H_qq` of the
    /// Hessian ([`Reduced::grad_hqq`]) where the Cholesky factor succeeds:
    /// the same iterates (bit for bit), but `sc.hess` is left stale (the
    /// full Hessian is built only for the LU step of an indefinite `H_qq`).
    /// What a caller needing only `q_s` and the gradient uses.
    pub fn newton_elastic(
        &self,
        z: &mut [f64],
        sc: &mut Scratch,
        opts: &Newton,
    ) -> Result<usize, StaticsFailure> {
        self.newton_with(z, sc, opts, false)
    }

    fn newton_with(
        &self,
        z: &mut [f64],
        sc: &mut Scratch,
        opts: &Newton,
        full: bool,
    ) -> Result<usize, StaticsFailure> {
        let nq = self.nq;
        if nq == 0 {
            self.grad_hess(z, sc, full);
            return Ok(0);
        }
        let nd = self.ndof;
        let tol = opts.step_tol * (1.0 + self.length);
        let rtol = opts.residual_tol * self.force_scale;
        let mut step = f64::INFINITY;
        for it in 1..=opts.max_iterations {
            if full {
                self.grad_hess(z, sc, true);
                for a in 0..nq {
                    for b in 0..nq {
                        sc.chol[a * nq + b] = sc.hess[self.qidx[a] * nd + self.qidx[b]];
                    }
                }
            } else {
                self.grad_hqq(z, sc);
            }
            let mut residual: f64 = 0.0;
            for a in 0..nq {
                sc.rhs[a] = -sc.grad[self.qidx[a]];
                residual = residual.max(sc.rhs[a].abs());
            }
            if cholesky_in_place(&mut sc.chol, nq) {
                cholesky_solve(&sc.chol, nq, &mut sc.rhs);
            } else if opts.stable_only {
                return Err(StaticsFailure::NotPositiveDefinite);
            } else {
                if !full {
                    self.grad_hess(z, sc, true);
                }
                let hq = DMatrix::from_fn(nq, nq, |a, b| sc.hess[self.qidx[a] * nd + self.qidx[b]]);
                let rq = DVector::from_column_slice(&sc.rhs);
                let dq = hq.lu().solve(&rq).ok_or(StaticsFailure::Singular)?;
                sc.rhs.copy_from_slice(dq.as_slice());
            }
            step = 0.0;
            for a in 0..nq {
                z[self.qidx[a]] += sc.rhs[a];
                step = step.max(sc.rhs[a].abs());
            }
            if !step.is_finite() {
                return Err(StaticsFailure::Diverged);
            }
            if step < tol || residual < rtol {
                return Ok(it);
            }
        }
        Err(StaticsFailure::NotConverged {
            iterations: opts.max_iterations,
            step,
        })
    }

    /// Holding torques `tau_s = dU/dalpha` at the `z` [`Reduced::newton`]
    /// ended at and `d tau_s/d alpha = H_aa + H_aq X` into `ev.tau`,
    /// `ev.jtau` (needs `ev.x`). The gradient and Hessian in `sc` are those
    /// before the last Newton step `dq` (`sc.rhs`), so the torques are
    /// carried over it to first order, `tau += H_aq dq` (the remaining error
    /// is `O(|dq|^2)`, below 1e-18 of the force scale at the tolerance).
    pub fn holding(&self, sc: &Scratch, ev: &mut Eval, stepped: bool) {
        let (n, nd, nq) = (self.n, self.ndof, self.nq);
        for (i, li) in self.links.iter().enumerate() {
            let row = li.off * nd;
            let mut t = sc.grad[li.off];
            if stepped {
                for a in 0..nq {
                    t += sc.hess[row + self.qidx[a]] * sc.rhs[a];
                }
            }
            ev.tau[i] = t;
            for (j, lj) in self.links.iter().enumerate() {
                let mut v = sc.hess[row + lj.off];
                for a in 0..nq {
                    v += sc.hess[row + self.qidx[a]] * ev.x[a * n + j];
                }
                ev.jtau[i * n + j] = v;
            }
        }
    }

    /// `X = dq_s/dalpha = -H_qq^{-1} H_qalpha` from the factor and Hessian
    /// left by [`Reduced::statics`]; row-major `nq x n` into `ev.x`.
    /// All `n` right-hand sides at once (rows of `X` contiguous), which
    /// halves the cost of `n` separate solves.
    pub fn sensitivity(&self, sc: &mut Scratch, ev: &mut Eval) {
        let (nq, nd, n) = (self.nq, self.ndof, self.n);
        let l = &sc.chol;
        let x = &mut ev.x;
        for a in 0..nq {
            let row = self.qidx[a] * nd;
            for (i, lk) in self.links.iter().enumerate() {
                x[a * n + i] = -sc.hess[row + lk.off];
            }
        }
        // L Y = B, then L^T X = Y, row by row of X.
        for a in 0..nq {
            for k in 0..a {
                let f = l[a * nq + k];
                if f != 0.0 {
                    for i in 0..n {
                        x[a * n + i] -= f * x[k * n + i];
                    }
                }
            }
            let d = 1.0 / l[a * nq + a];
            for i in 0..n {
                x[a * n + i] *= d;
            }
        }
        for a in (0..nq).rev() {
            for k in a + 1..nq {
                let f = l[k * nq + a];
                if f != 0.0 {
                    for i in 0..n {
                        x[a * n + i] -= f * x[k * n + i];
                    }
                }
            }
            let d = 1.0 / l[a * nq + a];
            for i in 0..n {
                x[a * n + i] *= d;
            }
        }
    }

    /// Positions, Jacobians (through `ev.x`, which must be zero for the
    /// rigid model), `theta_n` and the elastic energy at `z` (model.md
    /// section 3: `o_{k+1} = o_k + A(theta_k) [l_k + u_k(l_k), v_k(l_k)]`).
    pub fn kinematics(&self, z: &[f64], sc: &mut Scratch, ev: &mut Eval) {
        let n = self.n;
        let mut theta = 0.0;
        sc.dth.iter_mut().for_each(|v| *v = 0.0);
        let mut o = self.base;
        let mut jo = [0.0f64; 64];
        let use_stack = 2 * n <= jo.len();
        let mut jo_heap = if use_stack {
            Vec::new()
        } else {
            vec![0.0; 2 * n]
        };
        let jo: &mut [f64] = if use_stack {
            &mut jo[..2 * n]
        } else {
            &mut jo_heap[..]
        };
        ev.energy = 0.0;
        for (k, l) in self.links.iter().enumerate() {
            let m = l.m;
            theta += z[l.off];
            sc.dth[k] += 1.0;
            let q = &z[l.off + 1..l.off + 1 + m];
            let (s, c) = theta.sin_cos();
            let mut r = [l.l, 0.0];
            let mut cols = [[0.0f64; 2]; MM];
            for a in 0..m {
                let mut t = 0.0;
                for b in 0..m {
                    t += l.gt[a * MM + b] * q[b];
                }
                r[0] -= 0.5 * t * q[a];
                r[1] += l.phit[a] * q[a];
                cols[a] = [c * -t - s * l.phit[a], s * -t + c * l.phit[a]];
                ev.energy += 0.5 * l.k[a] * q[a] * q[a];
            }
            let d = [c * r[0] - s * r[1], s * r[0] + c * r[1]];
            for i in 0..n {
                let mut dx = -d[1] * sc.dth[i];
                let mut dy = d[0] * sc.dth[i];
                for (a, col) in cols.iter().enumerate().take(m) {
                    let xa = ev.x[(l.qoff + a) * n + i];
                    dx += col[0] * xa;
                    dy += col[1] * xa;
                }
                jo[i] += dx;
                jo[n + i] += dy;
            }
            o = [o[0] + d[0], o[1] + d[1]];
            ev.pts[k] = o;
            ev.jpts[2 * k * n..2 * k * n + 2 * n].copy_from_slice(jo);
            if k + 1 == n {
                ev.theta = theta;
                ev.jtheta.copy_from_slice(&sc.dth);
            }
            for a in 0..m {
                theta += l.tau[a] * q[a];
                for i in 0..n {
                    sc.dth[i] += l.tau[a] * ev.x[(l.qoff + a) * n + i];
                }
            }
        }
        // Energy derivatives through X.
        ev.genergy.iter_mut().for_each(|v| *v = 0.0);
        ev.henergy.iter_mut().for_each(|v| *v = 0.0);
        for l in &self.links {
            for a in 0..l.m {
                let row = (l.qoff + a) * n;
                let kq = l.k[a] * z[l.off + 1 + a];
                for i in 0..n {
                    let xi = ev.x[row + i];
                    ev.genergy[i] += kq * xi;
                    for j in 0..n {
                        ev.henergy[i * n + j] += l.k[a] * xi * ev.x[row + j];
                    }
                }
            }
        }
    }

    /// Evaluate one sample: set `alpha` into `z`; for `flex` solve the statics
    /// from the `q` already in `z` and the sensitivity, else `q = 0`; then the
    /// kinematics and the holding torques with their derivatives.
    pub fn evaluate(
        &self,
        alpha: &[f64],
        flex: bool,
        z: &mut [f64],
        sc: &mut Scratch,
        ev: &mut Eval,
    ) -> Result<(), StaticsFailure> {
        for (l, &a) in self.links.iter().zip(alpha) {
            z[l.off] = a;
        }
        if flex && self.nq > 0 {
            self.statics(z, sc)?;
            self.sensitivity(sc, ev);
            self.holding(sc, ev, true);
        } else {
            for &k in &self.qidx {
                z[k] = 0.0;
            }
            ev.x.iter_mut().for_each(|v| *v = 0.0);
            self.grad_hess(z, sc, true);
            self.holding(sc, ev, false);
        }
        self.kinematics(z, sc, ev);
        Ok(())
    }
}

/// Options of the static Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Newton {
    /// Converged when the largest step component is below this times
    /// `1 + L` (m, `L` the boom length) ...
    pub step_tol: f64,
    /// ... or the largest `|dU/dq|` below this times `E_c / L` (N).
    pub residual_tol: f64,
    /// Iteration limit; reaching it is [`StaticsFailure::NotConverged`].
    pub max_iterations: usize,
    /// Refuse an `H_qq` that is not positive definite (an unstable
    /// equilibrium); otherwise step with an LU factorisation.
    pub stable_only: bool,
}

impl Newton {
    /// The planner's: 1e-9 (1 + L) m, stable equilibria only.
    pub const PLANNER: Newton = Newton {
        step_tol: 1e-9,
        residual_tol: 0.0,
        max_iterations: 40,
        stable_only: true,
    };
    /// [`equilibrium`]'s: 1e-13 (1 + L) m or 1e-12 E_c / L, any equilibrium
    /// (`pose` reports an unstable one as buckling).
    pub const TIGHT: Newton = Newton {
        step_tol: 1e-13,
        residual_tol: 1e-12,
        max_iterations: 50,
        stable_only: false,
    };
}

/// Why the static Newton iteration found no equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticsFailure {
    /// `H_qq` is not positive definite (the boom buckles under its weight).
    NotPositiveDefinite,
    /// `H_qq` is singular.
    Singular,
    /// A step was not finite.
    Diverged,
    /// The iteration limit was reached; `step` (m) the last step's largest
    /// component.
    NotConverged { iterations: usize, step: f64 },
}

impl std::fmt::Display for StaticsFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotPositiveDefinite => write!(
                f,
                "the static stiffness H_qq is not positive definite (buckling)"
            ),
            Self::Singular => write!(f, "the static stiffness H_qq is singular (buckling?)"),
            Self::Diverged => write!(f, "the static Newton iteration diverged"),
            Self::NotConverged { iterations, step } => write!(
                f,
                "the static Newton iteration did not converge in {iterations} steps (last step {step:.3e} m)"
            ),
        }
    }
}

/// Result of a static solve.
#[derive(Debug, Clone)]
pub struct Statics {
    /// Full coordinate vector `(alpha, q_s)` (model ordering).
    pub z: Vec<f64>,
    /// N m, holding torque of each joint `tau_s,i = dU/dalpha_i`.
    pub torques: Vec<f64>,
    /// Newton iterations used.
    pub iterations: usize,
    /// Largest remaining `|dU/dq|` (N).
    pub residual: f64,
}

/// Hessian `d2U/dz2` of the potential `U = U_e + U_g` (closed form, module
/// doc) at `z`. The workspace is not needed by the closed form; the
/// argument keeps the callers' signature.
pub fn potential_hessian(model: &Model, _ws: &mut Workspace, z: &[f64]) -> DMatrix<f64> {
    let r = &model.reduced;
    let mut sc = r.scratch();
    r.grad_hess(z, &mut sc, true);
    DMatrix::from_row_slice(r.ndof, r.ndof, &sc.hess)
}

/// Static equilibrium at joint angles `alpha` (rad), starting from `q = 0`.
pub fn equilibrium(model: &Model, ws: &mut Workspace, alpha: &[f64]) -> crate::Result<Statics> {
    let z0 = model.pack(alpha, &[]);
    equilibrium_from(model, ws, &z0)
}

/// Static equilibrium at `alpha` Newton-started from the previous pose's
/// `z = (alpha, q_s)` when `warm` (falling back to `q = 0` if that fails),
/// from `q = 0` otherwise; `z` (model ordering) receives the equilibrium and
/// `warm` is set. What a walk along a path of nearby poses uses.
///
/// # Errors
/// [`crate::Error::Numerical`] when the statics fail from both starts.
pub fn equilibrium_warm(
    model: &Model,
    ws: &mut Workspace,
    z: &mut [f64],
    warm: &mut bool,
    alpha: &[f64],
) -> crate::Result<()> {
    for (i, &a) in alpha.iter().enumerate() {
        z[model.alpha_index(i)] = a;
    }
    let st = if *warm {
        equilibrium_from(model, ws, z).or_else(|_| equilibrium(model, ws, alpha))?
    } else {
        equilibrium(model, ws, alpha)?
    };
    z.copy_from_slice(&st.z);
    *warm = true;
    Ok(())
}

/// Static equilibrium at the joint angles of `z_start`, Newton
/// ([`Newton::TIGHT`]) from its `q`. Errors with
/// [`crate::Error::Numerical`] naming the [`StaticsFailure`] when Newton
/// does not converge.
pub fn equilibrium_from(
    model: &Model,
    _ws: &mut Workspace,
    z_start: &[f64],
) -> crate::Result<Statics> {
    let r = &model.reduced;
    let mut sc = r.scratch();
    let mut z = z_start.to_vec();
    let iterations = r
        .newton_elastic(&mut z, &mut sc, &Newton::TIGHT)
        .map_err(|e| {
            crate::Error::Numerical(format!(
                "statics at alpha = {:?} rad: {e}",
                model.alphas(z_start)
            ))
        })?;
    r.grad_hess(&z, &mut sc, false);
    let residual = r.qidx.iter().map(|&k| sc.grad[k].abs()).fold(0.0, f64::max);
    let torques = r.links.iter().map(|l| sc.grad[l.off]).collect();
    Ok(Statics {
        z,
        torques,
        iterations,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoomSpec;
    use crate::model::{Workspace, dynamics, kinematics, statics};

    fn model(kin: &str) -> Model {
        let mut t = format!("gravity = 9.81\nbeam_kinematics = \"{kin}\"\nbase = [0.5, 2.0]\n");
        for i in 0..4 {
            let l = 7.0 + i as f64;
            t += &format!(
                "[[links]]\nlength = {l}\nmass = {}\nei = {}\nmodes = {}\npoint_masses = [{{ x = {}, mass = 120.0 }}]\n",
                2000.0 - 300.0 * i as f64,
                2.0e8 / (1.0 + i as f64),
                1 + i % 3,
                0.7 * l
            );
        }
        let spec: BoomSpec = toml::from_str(&t).unwrap();
        Model::new(&spec).unwrap()
    }

    fn state(m: &Model) -> Vec<f64> {
        let alpha = [0.7, -0.4, 0.6, -0.9];
        let q: Vec<Vec<f64>> = (0..m.n)
            .map(|i| {
                (0..m.links[i].modes)
                    .map(|p| 0.05 / (1.0 + p as f64) - 0.01 * i as f64)
                    .collect()
            })
            .collect();
        m.pack(&alpha, &q)
    }

    /// Central differences (step 1e-6) of the model's own gradient
    /// (`dynamics::potential_gradient`, independent of the closed form).
    fn fd_hessian(m: &Model, z: &[f64]) -> Vec<f64> {
        let nd = m.ndof;
        let mut ws = Workspace::new(m);
        let (mut gp, mut gm) = (vec![0.0; nd], vec![0.0; nd]);
        let mut h = vec![0.0; nd * nd];
        let mut zp = z.to_vec();
        for k in 0..nd {
            zp[k] = z[k] + 1e-6;
            dynamics::potential_gradient(m, &mut ws, &zp, &mut gp);
            zp[k] = z[k] - 1e-6;
            dynamics::potential_gradient(m, &mut ws, &zp, &mut gm);
            zp[k] = z[k];
            for r in 0..nd {
                h[r * nd + k] = (gp[r] - gm[r]) / 2e-6;
            }
        }
        h
    }

    #[test]
    fn gradient_and_hessian_match_the_model() {
        for kin in ["inextensible", "linear", "paper"] {
            let m = model(kin);
            let r = Reduced::new(&m);
            let mut sc = r.scratch();
            let mut ws = Workspace::new(&m);
            let z = state(&m);
            r.grad_hess(&z, &mut sc, true);
            let mut g = vec![0.0; m.ndof];
            dynamics::potential_gradient(&m, &mut ws, &z, &mut g);
            let gs = g.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for k in 0..m.ndof {
                assert!(
                    (g[k] - sc.grad[k]).abs() < 1e-9 * gs,
                    "{kin} grad {k}: {} vs {}",
                    g[k],
                    sc.grad[k]
                );
            }
            let h = fd_hessian(&m, &z);
            let hs = h.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let hp = statics::potential_hessian(&m, &mut ws, &z);
            for a in 0..m.ndof {
                for b in 0..m.ndof {
                    let d = (h[a * m.ndof + b] - sc.hess[a * m.ndof + b]).abs();
                    assert!(
                        d < 1e-6 * hs,
                        "{kin} hess {a},{b}: {} vs {}",
                        h[a * m.ndof + b],
                        sc.hess[a * m.ndof + b]
                    );
                    assert_eq!(hp[(a, b)], sc.hess[a * m.ndof + b]);
                }
            }
        }
    }

    /// The chain sums of the module doc as written, link by link over the
    /// coordinates of `theta_k` (`O(n N^2)`): the reference of
    /// [`Reduced::grad_hess`]'s suffix-sum form.
    fn chain_sum_grad_hess(r: &Reduced, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let nd = r.ndof;
        let (mut grad, mut hess) = (vec![0.0; nd], vec![0.0; nd * nd]);
        let mut cs: Vec<(usize, f64)> = Vec::new();
        let mut theta = 0.0;
        for l in &r.links {
            theta += z[l.off];
            cs.push((l.off, 1.0));
            let q = &z[l.off + 1..l.off + 1 + l.m];
            let mut gq = [0.0; MM];
            let (mut sx, mut sy) = (l.s0, 0.0);
            for a in 0..l.m {
                gq[a] = (0..l.m).map(|c| l.gs[a * MM + c] * q[c]).sum();
                sx -= 0.5 * gq[a] * q[a];
                sy += l.b[a] * q[a];
            }
            let (s, c) = theta.sin_cos();
            let (av, ap) = (s * sx + c * sy, c * sx - s * sy);
            for &(i, ci) in &cs {
                grad[i] += r.g * ap * ci;
                for &(j, cj) in &cs {
                    hess[i * nd + j] -= r.g * av * ci * cj;
                }
                for a in 0..l.m {
                    let k = l.off + 1 + a;
                    let w = -c * gq[a] - s * l.b[a];
                    hess[i * nd + k] += r.g * w * ci;
                    hess[k * nd + i] += r.g * w * ci;
                }
            }
            for a in 0..l.m {
                let k = l.off + 1 + a;
                grad[k] += l.k[a] * q[a] + r.g * (-s * gq[a] + c * l.b[a]);
                hess[k * nd + k] += l.k[a];
                for cc in 0..l.m {
                    hess[k * nd + l.off + 1 + cc] -= r.g * s * l.gs[a * MM + cc];
                }
            }
            for a in 0..l.m {
                theta += l.tau[a] * q[a];
                cs.push((l.off + 1 + a, l.tau[a]));
            }
        }
        (grad, hess)
    }

    /// 20 states from the xorshift seed `seed`: joint angles uniform over
    /// +-2 rad, modal coordinates over +-0.3.
    fn spread_states(m: &Model, mut seed: u64) -> Vec<Vec<f64>> {
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        (0..20)
            .map(|_| {
                (0..m.ndof)
                    .map(|k| if m.is_joint(k) { 2.0 } else { 0.3 } * next())
                    .collect()
            })
            .collect()
    }

    /// The suffix-sum gradient and Hessian equal the chain sums to
    /// round-off on every kinematics at spread-out states (the joint
    /// angles over +-2 rad, the modal coordinates up to 0.3), and the
    /// gradient alone (`with_hess = false`) is the same.
    #[test]
    fn suffix_sum_grad_hess_matches_the_chain_sums() {
        for kin in ["inextensible", "linear", "paper"] {
            let m = model(kin);
            let r = Reduced::new(&m);
            let mut sc = r.scratch();
            for z in spread_states(&m, 0x9e37_79b9_7f4a_7c15) {
                let (g0, h0) = chain_sum_grad_hess(&r, &z);
                r.grad_hess(&z, &mut sc, true);
                let gs = g0.iter().map(|v| v.abs()).fold(0.0, f64::max);
                let hs = h0.iter().map(|v| v.abs()).fold(0.0, f64::max);
                for k in 0..m.ndof {
                    assert!((g0[k] - sc.grad[k]).abs() <= 1e-12 * gs, "{kin} grad {k}");
                }
                for (k, (a, b)) in h0.iter().zip(&sc.hess).enumerate() {
                    assert!((a - b).abs() <= 1e-12 * hs, "{kin} hess {k}: {a} vs {b}");
                }
                let full = sc.grad.clone();
                r.grad_hess(&z, &mut sc, false);
                assert_eq!(full, sc.grad, "{kin}");
            }
        }
    }

    /// The elastic block alone (`grad_hqq`) is the full Hessian's `H_qq`
    /// lower triangle bit for bit at spread-out states, and Newton on it
    /// (`newton_elastic`) takes the full-Hessian Newton's iterates exactly.
    #[test]
    fn elastic_block_and_its_newton_match_the_full_hessian() {
        for kin in ["inextensible", "linear", "paper"] {
            let m = model(kin);
            let r = Reduced::new(&m);
            let (nd, nq) = (r.ndof, r.nq);
            let (mut sc, mut sq) = (r.scratch(), r.scratch());
            for z in spread_states(&m, 0x2545_f491_4f6c_dd1d) {
                r.grad_hess(&z, &mut sc, true);
                r.grad_hqq(&z, &mut sq);
                assert_eq!(sc.grad, sq.grad, "{kin}");
                for a in 0..nq {
                    for b in 0..=a {
                        let full = sc.hess[r.qidx[a] * nd + r.qidx[b]];
                        assert_eq!(
                            full.to_bits(),
                            sq.chol[a * nq + b].to_bits(),
                            "{kin} {a},{b}"
                        );
                    }
                }
                for opts in [Newton::TIGHT, Newton::PLANNER] {
                    let mut z0: Vec<f64> = z.iter().map(|v| 0.3 * v).collect();
                    let mut z1 = z0.clone();
                    let i0 = r.newton(&mut z0, &mut sc, &opts);
                    let i1 = r.newton_elastic(&mut z1, &mut sq, &opts);
                    assert_eq!(i0, i1, "{kin}");
                    assert_eq!(z0, z1, "{kin}");
                    assert_eq!(sc.grad, sq.grad, "{kin}");
                }
            }
        }
    }

    #[test]
    fn statics_and_tip_match_the_model() {
        for kin in ["inextensible", "linear", "paper"] {
            let m = model(kin);
            let r = Reduced::new(&m);
            let mut sc = r.scratch();
            let mut ev = r.eval_buffers();
            let alpha = [0.9, -0.5, 0.4, -0.7];
            let mut z = vec![0.0; m.ndof];
            r.evaluate(&alpha, true, &mut z, &mut sc, &mut ev).unwrap();
            let mut ws = Workspace::new(&m);
            let st = statics::equilibrium(&m, &mut ws, &alpha).unwrap();
            for k in 0..m.ndof {
                assert!((st.z[k] - z[k]).abs() < 1e-10, "{kin} z {k}");
            }
            // The model's own gradient vanishes in q at the equilibrium and
            // gives the torques in alpha.
            let mut g = vec![0.0; m.ndof];
            dynamics::potential_gradient(&m, &mut ws, &st.z, &mut g);
            let gs = g.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for k in 0..m.ndof {
                if m.is_joint(k) {
                    let i = m.links.iter().position(|l| l.offset == k).unwrap();
                    assert!((g[k] - st.torques[i]).abs() < 1e-9 * gs);
                    assert!((g[k] - ev.tau[i]).abs() < 1e-7 * gs, "{kin} tau {i}");
                } else {
                    assert!(g[k].abs() < 1e-9 * gs, "{kin} dU/dq {k} = {}", g[k]);
                }
            }
            let pts = kinematics::joint_positions(&m, &st.z);
            for j in 0..m.n {
                for c in 0..2 {
                    assert!((pts[j + 1][c] - ev.pts[j][c]).abs() < 1e-10);
                }
            }
            let mut fr = vec![kinematics::Frame::default(); m.n + 1];
            kinematics::frames(&m, &st.z, &mut fr);
            assert!((fr[m.n - 1].theta - ev.theta).abs() < 1e-12);
            assert!((dynamics::elastic_energy(&m, &st.z) - ev.energy).abs() < 1e-9 * ev.energy);
        }
    }

    #[test]
    fn non_convergence_is_an_error() {
        let m = model("inextensible");
        let r = Reduced::new(&m);
        let mut sc = r.scratch();
        let mut z = m.pack(&[0.9, -0.5, 0.4, -0.7], &[]);
        let opts = Newton {
            max_iterations: 1,
            residual_tol: 0.0,
            step_tol: 1e-30,
            stable_only: true,
        };
        let e = r.newton(&mut z, &mut sc, &opts).unwrap_err();
        assert!(
            matches!(e, StaticsFailure::NotConverged { iterations: 1, .. }),
            "{e}"
        );
    }

    #[test]
    fn sensitivities_match_central_differences() {
        // X = dq_s/dalpha and dtau_s/dalpha = H_aa + H_aq X against central
        // differences of converged statics.
        for kin in ["inextensible", "linear"] {
            let m = model(kin);
            let r = Reduced::new(&m);
            let n = m.n;
            let mut sc = r.scratch();
            let (mut ev, mut evp, mut evm) = (r.eval_buffers(), r.eval_buffers(), r.eval_buffers());
            let alpha = [0.9, -0.5, 0.4, -0.7];
            let mut z = vec![0.0; m.ndof];
            r.evaluate(&alpha, true, &mut z, &mut sc, &mut ev).unwrap();
            let h = 1e-5;
            let ts = ev.tau.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for j in 0..n {
                let (mut ap, mut am) = (alpha, alpha);
                ap[j] += h;
                am[j] -= h;
                let (mut zp, mut zm) = (z.clone(), z.clone());
                r.evaluate(&ap, true, &mut zp, &mut sc, &mut evp).unwrap();
                r.evaluate(&am, true, &mut zm, &mut sc, &mut evm).unwrap();
                for (a, &qi) in r.qidx.iter().enumerate() {
                    let fd = (zp[qi] - zm[qi]) / (2.0 * h);
                    let an = ev.x[a * n + j];
                    assert!(
                        (fd - an).abs() < 1e-6 * (1e-3 + an.abs()),
                        "{kin} X {a},{j}: {fd} vs {an}"
                    );
                }
                for i in 0..n {
                    let fd = (evp.tau[i] - evm.tau[i]) / (2.0 * h);
                    let an = ev.jtau[i * n + j];
                    assert!(
                        (fd - an).abs() < 1e-6 * ts,
                        "{kin} dtau {i}/{j}: {fd} vs {an}"
                    );
                }
            }
        }
    }

    #[test]
    fn total_jacobian_matches_central_differences_of_the_statics() {
        let m = model("inextensible");
        let r = Reduced::new(&m);
        let n = m.n;
        let mut sc = r.scratch();
        let mut ev = r.eval_buffers();
        let mut evp = r.eval_buffers();
        let mut evm = r.eval_buffers();
        let alpha = [0.9, -0.5, 0.4, -0.7];
        let mut z = vec![0.0; m.ndof];
        r.evaluate(&alpha, true, &mut z, &mut sc, &mut ev).unwrap();
        let h = 1e-6;
        for i in 0..n {
            let (mut ap, mut am) = (alpha, alpha);
            ap[i] += h;
            am[i] -= h;
            let (mut zp, mut zm) = (z.clone(), z.clone());
            r.evaluate(&ap, true, &mut zp, &mut sc, &mut evp).unwrap();
            r.evaluate(&am, true, &mut zm, &mut sc, &mut evm).unwrap();
            for j in 0..n {
                for c in 0..2 {
                    let fd = (evp.pts[j][c] - evm.pts[j][c]) / (2.0 * h);
                    let an = ev.jpts[(j * 2 + c) * n + i];
                    assert!(
                        (fd - an).abs() < 1e-6 * (1.0 + an.abs()),
                        "pt {j} c {c} a {i}: {fd} vs {an}"
                    );
                }
            }
            let fd = (evp.theta - evm.theta) / (2.0 * h);
            assert!((fd - ev.jtheta[i]).abs() < 1e-7);
            let fd = (evp.energy - evm.energy) / (2.0 * h);
            assert!(
                (fd - ev.genergy[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "energy {fd} vs {}",
                ev.genergy[i]
            );
        }
    }
}
