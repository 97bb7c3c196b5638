//! Linearly implicit integrators behind [`Integrator`]: one Rosenbrock–W
//! stepper, [`RosenbrockW`], for the methods of [`super::tableau`] in their
//! W-free form ([`WFreeTableau`]),
//!
//! ```text
//! (I - g h W) k_i = f(t + c_i h, y + h sum_{j<i} a_ij k_j) + sum_{j<i} c_ij k_j + d_i h f_t
//! y+ = y + h sum_i m_i k_i,   err = h sum_i e_i k_i
//! ```
//!
//! with `W` a reused approximation of the Jacobian: ROS2 (Verwer, Spee,
//! Blom & Hundsdorfer, SIAM J. Sci. Comput. 20, 1999; two stages, order 2)
//! and ROS34PW2 for the stiff coupled hydraulics, the free swing and the
//! inverse dynamics' elastic rows (Rang & Angermann 2005; four stages,
//! order 3, stiffly accurate). Both are
//! L-stable and keep their order for *any* `W`, so a finite-difference
//! Jacobian can be reused over many steps. For ROS2 the form reads
//!
//! ```text
//! (I - g h J) k1 = f(t, y) + g h f_t                    g = 1 + 1/sqrt(2)
//! (I - g h J) k2 = f(t + h, y + h k1) - 2 k1 - g h f_t
//! y+ = y + 3/2 h k1 + 1/2 h k2,   err = y+ - (y + h k1) = h (k1 + k2) / 2
//! ```
//!
//! `f_t` is a forward difference on the first step only; after that the
//! secant `f_t ~ (f(t + h, y+) - f(t, y) - J (y+ - y)) / h` of the accepted
//! step (the change of `f` the Jacobian does not explain: the plan's
//! forcing), which saves one evaluation of three per ROS2 step with the tip
//! of the slab pour within 13 um of a `rtol = 1e-7` reference either way.
//!
//! Why not an explicit method: the oil columns, valve edges and the second
//! bending modes of the short tip sections put eigenvalues at 1-2 kHz, and
//! DOP853 needs about 74 000 steps (1.1 M right-hand sides) for 40 s of the
//! default boom holding still, where the motion itself needs a few
//! thousand. No registry ODE crate offered a dense-matrix Rosenbrock-W with
//! Jacobian reuse without pulling in a BLAS system library, so the stepper
//! is written here.
//!
//! Output: ROS2 (and ROS34PW2 with [`RosenbrockW::with_dense`], as the
//! coupled run takes it) steps freely when `h_max` exceeds the output step
//! and fills the output times by cubic Hermite interpolation of `(y, f)` at
//! the step ends; otherwise the steps land exactly on the output times (the rest of an output interval split into equal steps no
//! longer than the controller's step). The output times are evenly spaced
//! ([`Integrator::integrate`]) or given ([`Integrator::integrate_at`]: the
//! inverse dynamics' plan samples).

use super::integrator::{
    Failure, FailureKind, FnSystem, Integrator, IntegratorSettings, Method, OdeSystem, Output,
    Span, Stats,
};
use super::schur::{Factored, SchurLu};
use super::tableau::{ROS2, ROS34PW2, WFreeTableau};
use nalgebra::{DMatrix, DVector};

/// Finite-difference Jacobian `df/dy` column by column (forward
/// differences, `d = 1e-7 max(scale_c, |y_c|)`), unless the system gives
/// one; returns the evaluations it cost.
#[allow(clippy::too_many_arguments)]
fn jacobian(
    sys: &mut dyn OdeSystem,
    t: f64,
    y: &[f64],
    f0: &[f64],
    scale: &[f64],
    ytmp: &mut [f64],
    f1: &mut [f64],
    jac: &mut DMatrix<f64>,
) -> usize {
    if let Some(n_eval) = sys.jacobian(t, y, f0, jac) {
        return n_eval;
    }
    let n = y.len();
    for c in 0..n {
        let d = 1e-7 * scale[c].max(y[c].abs());
        ytmp.copy_from_slice(y);
        ytmp[c] += d;
        sys.rhs(t, ytmp, f1);
        for r in 0..n {
            jac[(r, c)] = (f1[r] - f0[r]) / d;
        }
    }
    n
}

fn ones_if_empty(scale: &[f64], n: usize) -> std::borrow::Cow<'_, [f64]> {
    if scale.is_empty() {
        std::borrow::Cow::Owned(vec![1.0; n])
    } else {
        std::borrow::Cow::Borrowed(scale)
    }
}

fn bad(v: &[f64]) -> bool {
    v.iter().any(|x| !x.is_finite())
}

/// The iteration matrix `I - g h W` of one step size, factorised, in one
/// of two layouts:
///
/// - full: `W` the `n x n` Jacobian, one `n x n` LU;
/// - mechanical ([`OdeSystem::second_order`]): `y = (z, z', x)` with `nd`
///   coordinates `z`, `f`'s first `nd` components `z'` exactly and `x`
///   any further states (the actuators'), so `W`'s first `nd` rows are
///   `[0 I 0]` and only the rows below, `[A B C]` (`(n - nd) x n`, `A` the
///   `z` columns), are kept. With `k = (k_z, k_r)`, `k_r` the velocity and
///   further components,
///
///   ```text
///   (I - g h W) k = r   <=>   (I - g h [B C] - g^2 h^2 [A 0]) k_r = r_r + g h A r_z,
///                             k_z = r_z + g h k_v
///   ```
///
///   one `(n - nd)`-square LU (for the free swing, `n = 2 nd`, an eighth
///   of the full one's work; for the coupled run of the default boom, 30
///   of 45 states, about 30 %) and solves to match. The same method and
///   `W` to round-off. When the further states' block of that matrix
///   splits into small diagonal blocks (the cylinders' own states), it is
///   factorised by its Schur complement on the velocities instead
///   ([`super::schur`]: a 15-square LU and 3-square blocks for the
///   default boom's 30), the same solution to round-off.
struct IterMatrix {
    /// `nd` in the mechanical layout, `None` for the full one.
    nd: Option<usize>,
    /// `W` (full) or its rows below the first `nd` (mechanical).
    jac: DMatrix<f64>,
    /// `jac` row by row (row-major, `jac.ncols()` a row): the products
    /// `W x` of every stage's solve and of the `f_t` secant read rows.
    rows: Vec<f64>,
    /// Scratch for the matrix to factorise.
    w: DMatrix<f64>,
    lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    /// The block factorisation (mechanical layout with further states),
    /// used instead of `lu` when `blocks` is `Factored::Blocks`.
    schur: SchurLu,
    blocks: Factored,
    /// Whether `lu` or `schur` holds the factorisation of step size `h`.
    factored: bool,
    /// Step size of the factorisation.
    h: f64,
    /// Scratch of the mechanical solve.
    tmp: DVector<f64>,
    /// Scratch: the whole `n x n` `W` of the mechanical layout (empty in
    /// the full one).
    full: DMatrix<f64>,
}

impl IterMatrix {
    fn new(n: usize, nd: Option<usize>) -> Self {
        let rows = n - nd.unwrap_or(0);
        Self {
            nd,
            jac: DMatrix::zeros(rows, n),
            rows: vec![0.0; rows * n],
            w: DMatrix::zeros(rows, rows),
            lu: None,
            schur: SchurLu::default(),
            blocks: Factored::Unstructured,
            factored: false,
            h: 0.0,
            tmp: DVector::zeros(rows),
            full: if nd.is_some() {
                DMatrix::zeros(n, n)
            } else {
                DMatrix::zeros(0, 0)
            },
        }
    }

    /// Refresh `W` at `(t, y)` (`f0 = f(t, y)`); returns the evaluations.
    #[allow(clippy::too_many_arguments)]
    fn refresh(
        &mut self,
        sys: &mut dyn OdeSystem,
        t: f64,
        y: &[f64],
        f0: &[f64],
        scale: &[f64],
        ytmp: &mut [f64],
        f1: &mut [f64],
    ) -> usize {
        self.lu = None;
        self.factored = false;
        let n_eval = match self.nd {
            None => jacobian(sys, t, y, f0, scale, ytmp, f1, &mut self.jac),
            Some(nd) => {
                let n = y.len();
                // the system's Jacobian may fill only its nonzero blocks
                self.full.fill(0.0);
                let n_eval = jacobian(sys, t, y, f0, scale, ytmp, f1, &mut self.full);
                self.jac.copy_from(&self.full.rows(nd, n - nd));
                n_eval
            }
        };
        let n = self.jac.ncols();
        for (r, row) in self.rows.chunks_exact_mut(n).enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = self.jac[(r, c)];
            }
        }
        n_eval
    }

    /// Factorise for step size `h` unless `lu` already is for it; returns
    /// whether it factorised.
    fn factor(&mut self, gamma: f64, h: f64) -> bool {
        if self.factored && (h - self.h).abs() <= 1e-12 * h {
            return false;
        }
        let gh = gamma * h;
        let nd = self.nd.unwrap_or(0);
        let m = self.w.nrows();
        // column by column on the column-major storage (plain slices:
        // nalgebra's matrix index checks the shape per access)
        let jac = self.jac.as_slice();
        let w = self.w.as_mut_slice();
        for c in 0..m {
            let wc = &mut w[c * m..(c + 1) * m];
            let jc = &jac[(nd + c) * m..(nd + c + 1) * m];
            for (wv, jv) in wc.iter_mut().zip(jc) {
                *wv = -gh * jv;
            }
            if c < nd {
                let ja = &jac[c * m..(c + 1) * m];
                for (wv, jv) in wc.iter_mut().zip(ja) {
                    *wv -= gh * gh * jv;
                }
            }
            wc[c] += 1.0;
        }
        self.blocks = if nd > 0 {
            self.schur.factor(self.w.as_slice(), m, nd)
        } else {
            Factored::Unstructured
        };
        self.lu = match self.blocks {
            Factored::Unstructured => Some(self.w.clone().lu()),
            Factored::Blocks | Factored::Singular => None,
        };
        self.factored = true;
        self.h = h;
        true
    }

    /// `k <- (I - g h W)^-1 k` with the factorisation of [`Self::factor`];
    /// `false` when it is singular.
    fn solve(&mut self, gamma: f64, k: &mut DVector<f64>) -> bool {
        if self.blocks == Factored::Singular {
            return false;
        }
        let Some(nd) = self.nd else {
            let lu = self.lu.as_ref().expect("factorised before solving");
            return lu.solve_mut(k);
        };
        let gh = gamma * self.h;
        let n = self.jac.ncols();
        // plain slices: nalgebra's vector indexing checks its shape per access
        let (kz, kr) = k.as_mut_slice().split_at_mut(nd);
        let tmp = self.tmp.as_mut_slice();
        for ((row, t), kv) in self.rows.chunks_exact(n).zip(tmp.iter_mut()).zip(kr.iter()) {
            let mut v = 0.0;
            for (a, b) in row[..nd].iter().zip(kz.iter()) {
                v += a * b;
            }
            *t = kv + gh * v;
        }
        match &self.lu {
            Some(lu) => {
                if !lu.solve_mut(&mut self.tmp) {
                    return false;
                }
            }
            None => self.schur.solve(self.tmp.as_mut_slice()),
        }
        let tmp = self.tmp.as_slice();
        for (kc, t) in kz.iter_mut().zip(tmp) {
            *kc += gh * t;
        }
        kr.copy_from_slice(tmp);
        true
    }

    /// `out_r <- (a_r - b_r - (W x)_r) / h` for every row `r` (the secant
    /// `f_t` of a step), `(W x)_r = x_{nd + r}` in the mechanical layout's
    /// first `nd` rows.
    fn secant(&self, a: &[f64], b: &[f64], x: &[f64], h: f64, out: &mut [f64]) {
        let n = x.len();
        let nd = self.nd.unwrap_or(0);
        for r in 0..nd {
            out[r] = (a[r] - b[r] - x[nd + r]) / h;
        }
        for (r, row) in (nd..n).zip(self.rows.chunks_exact(n)) {
            let wx: f64 = row.iter().zip(x).map(|(a, b)| a * b).sum();
            out[r] = (a[r] - b[r] - wx) / h;
        }
    }
}

/// A Rosenbrock–W method of a [`WFreeTableau`] with its settings: ROS2
/// ([`RosenbrockW::ros2`]) or ROS34PW2 ([`RosenbrockW::ros34pw2`]), one
/// stage loop for both.
///
/// The Jacobian (the system's own, or forward differences) is reused for
/// `jacobian_every` steps and refreshed after two rejections in a row (a
/// first one is the step size's business: the methods keep their order for
/// any `W`); one LU factorisation of `I - g h W` per new step size or
/// Jacobian. Step control `h_new = h min(2, max(0.2, 0.9 err^(-1/p)))`
/// (`p` the order), the step kept (and its factorisation) when the factor is
/// within `[0.9, 1.3]`; a rejection shrinks it by `max(0.1, min(0.5, ..))`.
/// The time derivative `f_t` is a forward difference on the first step and
/// the secant of the last accepted step after it.
#[derive(Debug, Clone)]
pub struct RosenbrockW {
    settings: IntegratorSettings,
    method: Method,
    tableau: WFreeTableau,
    /// Whether the steps may run past output times (cubic Hermite output
    /// between step ends) when `h_max` exceeds the output step; otherwise
    /// every output time is a step end.
    dense: bool,
}

impl RosenbrockW {
    /// ROS2 ([`ROS2`]), with dense output when `h_max` exceeds the output
    /// step.
    pub fn ros2(settings: IntegratorSettings) -> Self {
        Self {
            settings,
            method: Method::Ros2,
            tableau: ROS2,
            dense: true,
        }
    }

    /// ROS34PW2 ([`ROS34PW2`] in its W-free form), every output time a
    /// step end: on the free swing, steps free of the output times were
    /// less accurate at the same tolerance (the lightly damped bending modes
    /// between outputs) than the few extra steps the landing costs.
    pub fn ros34pw2(settings: IntegratorSettings) -> Self {
        Self {
            settings,
            method: Method::Ros34pw2,
            tableau: ROS34PW2.w_free(),
            dense: false,
        }
    }

    /// The same method with the steps free of the output times when
    /// `h_max` exceeds the output step (`dense`: the outputs between step
    /// ends the cubic Hermite interpolant of `(y, f)`, third order, the
    /// order of ROS34PW2's solution), or landing on every output time.
    /// The coupled run takes ROS34PW2 with dense output
    /// ([`super::coupled::simulate_plan`]).
    pub fn with_dense(mut self, dense: bool) -> Self {
        self.dense = dense;
        self
    }
}

/// The step-size factor `0.9 err^(-1/order)` (a square root for order 2).
fn step_factor(err: f64, order: u32) -> f64 {
    let e = err.max(1e-10);
    if order == 2 {
        0.9 / e.sqrt()
    } else {
        0.9 * e.powf(-1.0 / f64::from(order))
    }
}

impl Integrator for RosenbrockW {
    fn method(&self) -> Method {
        self.method
    }

    fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    fn integrate(
        &mut self,
        sys: &mut dyn OdeSystem,
        span: Span,
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        self.run(sys, Grid::Even(span), y0, scale, out)
    }

    fn integrate_at(
        &mut self,
        sys: &mut dyn OdeSystem,
        times: &[f64],
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        if times.is_empty() {
            return Ok(Stats::default());
        }
        self.run(sys, Grid::At(times), y0, scale, out)
    }
}

/// The output times of a run: evenly spaced over a [`Span`], or given.
#[derive(Clone, Copy)]
enum Grid<'a> {
    Even(Span),
    At(&'a [f64]),
}

impl Grid<'_> {
    fn start(&self) -> f64 {
        match self {
            Grid::Even(s) => s.t0,
            Grid::At(ts) => ts[0],
        }
    }

    fn end(&self) -> f64 {
        match self {
            Grid::Even(s) => s.t1,
            Grid::At(ts) => ts[ts.len() - 1],
        }
    }

    /// Output time number `i` (the first is the start).
    fn time(&self, i: usize) -> f64 {
        match self {
            Grid::Even(s) => (s.t0 + i as f64 * s.dt_out).min(s.t1),
            Grid::At(ts) => ts[i.min(ts.len() - 1)],
        }
    }

    /// The shortest output interval.
    fn shortest(&self) -> f64 {
        match self {
            Grid::Even(s) => s.dt_out,
            Grid::At(ts) => ts
                .windows(2)
                .map(|w| w[1] - w[0])
                .fold(f64::INFINITY, f64::min),
        }
    }
}

impl RosenbrockW {
    fn run(
        &mut self,
        sys: &mut dyn OdeSystem,
        grid: Grid<'_>,
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        let s = &self.settings;
        let tb = &self.tableau;
        let ns = tb.stages;
        let gamma = tb.gamma;
        let (t0, t1) = (grid.start(), grid.end());
        let n = y0.len();
        let scale = ones_if_empty(scale, n);
        let scale = &scale[..];
        let mut st = Stats::default();
        let mut y = y0.to_vec();
        let mut t = t0;
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut ytmp = vec![0.0; n];
        let mut ynew = vec![0.0; n];
        let mut fnew = vec![0.0; n];
        let mut ftt = vec![0.0; n];
        let nd = sys.second_order().filter(|&nd| nd > 0 && 2 * nd <= n);
        let mut im = IterMatrix::new(n, nd);
        let mut since_jac = usize::MAX;
        let mut ft_known = false;
        let mut rejects_in_row = 0usize;
        let mut h = s.h_max.min(1e-3);
        let mut k: Vec<DVector<f64>> = (0..ns).map(|_| DVector::zeros(n)).collect();
        let mut n_out = 0usize;
        // Dense output when the step may exceed the output step: steps run
        // freely and the outputs between step ends are the cubic Hermite
        // interpolant of (y, f) at both ends (third order; the stiff
        // components sit on their slow manifold after a transient, where it
        // is smooth). Otherwise steps land on the output times.
        let dense = self.dense && grid.shortest() < s.h_max;
        let mut yout = vec![0.0; if dense { n } else { 0 }];
        let mut finished = false;
        let fail = |kind, t, y: &[f64], st| Failure {
            kind,
            t,
            y: y.to_vec(),
            stats: st,
        };
        sys.rhs(t, &y, &mut f0);
        st.evaluations += 1;
        if bad(&f0) || bad(&y) {
            return Err(fail(FailureKind::NonFinite, t, &y, st));
        }
        if !out(t, &y) {
            return Err(fail(FailureKind::Stopped, t, &y, st));
        }
        n_out += 1;
        while t < t1 - 1e-12 * (1.0 + t1.abs()) {
            if st.steps >= s.max_steps {
                return Err(fail(FailureKind::MaxSteps, t, &y, st));
            }
            // Landing on the output times: the remaining part of the output
            // interval is split into equal steps no longer than the
            // controller's step, so a steady step size keeps the
            // factorisation.
            let to = grid.time(n_out);
            let h_nom = h.min(s.h_max);
            let (pieces, h_step) = if dense {
                // the last step stretches up to 1.5 h to end on t1
                let rem = t1 - t;
                (1.0, if rem <= 1.5 * h_nom { rem } else { h_nom })
            } else {
                let rem = to - t;
                let pieces = (rem / h_nom * (1.0 - 1e-9)).ceil().max(1.0);
                (pieces, rem / pieces)
            };
            let hn_prev = h;
            h = h_step;
            if since_jac >= s.jacobian_every {
                st.evaluations += im.refresh(sys, t, &y, &f0, scale, &mut ytmp, &mut f1);
                st.jacobians += 1;
                since_jac = 0;
            }
            if im.factor(gamma, h) {
                st.factorisations += 1;
            }
            // time derivative f_t (non-autonomous form): a forward
            // difference when no estimate is at hand, else the secant from
            // the last step
            if !ft_known {
                let dt_fd = 1e-7 * (1.0 + t.abs());
                sys.rhs(t + dt_fd, &y, &mut ftt);
                st.evaluations += 1;
                for j in 0..n {
                    ftt[j] = (ftt[j] - f0[j]) / dt_fd;
                }
            }
            let mut solved = true;
            for i in 0..ns {
                // stage value f(t + c_i h, y + h sum a_ij k_j)
                // (the sums run stage by stage over whole vectors, each
                // component's terms added in the same order as one
                // component at a time: the same bits, in loops that
                // vectorise)
                if i == 0 {
                    f1.copy_from_slice(&f0);
                } else {
                    ytmp.copy_from_slice(&y);
                    for (l, a) in tb.a[i][..i].iter().enumerate() {
                        let ah = a * h;
                        for (v, kl) in ytmp.iter_mut().zip(k[l].as_slice()) {
                            *v += ah * kl;
                        }
                    }
                    sys.rhs(t + tb.c_time[i] * h, &ytmp, &mut f1);
                    st.evaluations += 1;
                }
                // + sum c_ij k_j + d_i h f_t
                let (done, rest) = k.split_at_mut(i);
                let ki = &mut rest[0];
                let kis = ki.as_mut_slice();
                kis.copy_from_slice(&f1);
                for (l, c) in tb.c[i][..i].iter().enumerate() {
                    for (v, kl) in kis.iter_mut().zip(done[l].as_slice()) {
                        *v += c * kl;
                    }
                }
                let dh = tb.d[i] * h;
                for (v, f) in kis.iter_mut().zip(&ftt) {
                    *v += dh * f;
                }
                if !im.solve(gamma, ki) {
                    solved = false;
                    break;
                }
            }
            let mut err: f64 = if solved { 0.0 } else { f64::INFINITY };
            if solved {
                // y+ = y + h sum m_i k_i and the estimate sum e_i k_i
                // (`ytmp`), stage by stage as above
                ynew.copy_from_slice(&y);
                ytmp.fill(0.0);
                for i in 0..ns {
                    let (mh, e) = (tb.m[i] * h, tb.e[i]);
                    for ((v, est), kij) in ynew.iter_mut().zip(ytmp.iter_mut()).zip(k[i].as_slice())
                    {
                        *v += mh * kij;
                        *est += e * kij;
                    }
                }
                for j in 0..n {
                    let sc = s.atol * scale[j] + s.rtol * y[j].abs().max(ynew[j].abs());
                    err = err.max((h * ytmp[j] / sc).abs());
                }
            }
            if !err.is_finite() || bad(&ynew) {
                err = f64::INFINITY;
            }
            if err <= 1.0 {
                sys.rhs(t + h, &ynew, &mut fnew);
                st.evaluations += 1;
                if bad(&fnew) {
                    return Err(fail(FailureKind::NonFinite, t + h, &ynew, st));
                }
                if dense {
                    let t_new = t + h;
                    while !finished {
                        let to = grid.time(n_out);
                        if to > t_new + 1e-12 * (1.0 + t_new.abs()) {
                            break;
                        }
                        finished = to >= t1;
                        let th = ((to - t) / h).clamp(0.0, 1.0);
                        let yo: &[f64] = if (t_new - to).abs() <= 1e-12 * (1.0 + to.abs()) {
                            &ynew
                        } else {
                            let (t2, t3) = (th * th, th * th * th);
                            let (h00, h10) = (2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + th);
                            let (h01, h11) = (3.0 * t2 - 2.0 * t3, t3 - t2);
                            for j in 0..n {
                                yout[j] = h00 * y[j]
                                    + h10 * h * f0[j]
                                    + h01 * ynew[j]
                                    + h11 * h * fnew[j];
                            }
                            &yout
                        };
                        if !out(to, yo) {
                            return Err(fail(FailureKind::Stopped, to, yo, st));
                        }
                        n_out += 1;
                    }
                } else if pieces <= 1.0 {
                    if !out(to, &ynew) {
                        return Err(fail(FailureKind::Stopped, to, &ynew, st));
                    }
                    n_out += 1;
                }
                // secant f_t ~ (f(t + h, y+) - f(t, y) - J (y+ - y)) / h:
                // the change of f the Jacobian does not explain (the
                // forcing), which saves the forward difference's evaluation
                for j in 0..n {
                    ytmp[j] = ynew[j] - y[j];
                }
                im.secant(&fnew, &f0, &ytmp, h, &mut ftt);
                ft_known = true;
                t += h;
                y.copy_from_slice(&ynew);
                f0.copy_from_slice(&fnew);
                st.steps += 1;
                since_jac += 1;
                rejects_in_row = 0;
                let fac = step_factor(err, tb.order).clamp(0.2, 2.0);
                // keep the step (and the factorisation) when the change is
                // small (a step shortened to land on an output time does not
                // shrink the nominal step unless its error asks for it)
                h = if (0.9..=1.3).contains(&fac) {
                    hn_prev
                } else if fac > 1.3 {
                    (h_step * fac).max(hn_prev)
                } else {
                    h_step * fac
                };
            } else {
                st.rejected += 1;
                rejects_in_row += 1;
                if rejects_in_row >= 2 {
                    since_jac = usize::MAX;
                }
                h = h_step * step_factor(err, tb.order).clamp(0.1, 0.5);
                if h < s.h_min {
                    return Err(fail(FailureKind::StepFloor, t, &y, st));
                }
            }
        }
        Ok(st)
    }
}

/// Integrate `y' = f(t, y)` with ROS2 ([`RosenbrockW::ros2`]) from `t0` to
/// `t1`, calling `out(t, y)` at `t0` and every multiple of `dt_out`.
/// `scale[k]` is a typical magnitude of component `k` (errors are measured
/// on `y / scale`).
#[allow(clippy::too_many_arguments)]
pub fn integrate_ros2<F, O>(
    f: F,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    scale: &[f64],
    s: &IntegratorSettings,
    mut out: O,
) -> Result<Stats, Failure>
where
    F: FnMut(f64, &[f64], &mut [f64]),
    O: FnMut(f64, &[f64]),
{
    RosenbrockW::ros2(*s).integrate(
        &mut FnSystem(f),
        Span { t0, t1, dt_out },
        y0,
        scale,
        &mut |t, y| {
            out(t, y);
            true
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stiff linear test: y1' = -1e5 (y1 - cos t), y2' = -0.5 y2; exact
    /// y2 = e^{-t/2}; y1 tracks cos t with lag ~1e-5.
    #[test]
    fn stiff_linear_system_is_accurate_with_large_steps() {
        let mut outs = vec![];
        let st = integrate_ros2(
            |t, y, dy| {
                dy[0] = -1e5 * (y[0] - t.cos());
                dy[1] = -0.5 * y[1];
            },
            0.0,
            5.0,
            0.5,
            &[1.0, 1.0],
            &[1.0, 1.0],
            &IntegratorSettings {
                rtol: 1e-6,
                atol: 1e-8,
                h_max: 0.1,
                ..Default::default()
            },
            |t, y| outs.push((t, y.to_vec())),
        )
        .unwrap();
        assert_eq!(outs.len(), 11);
        for (t, y) in &outs {
            assert!((y[1] - (-t / 2.0).exp()).abs() < 1e-5, "t {t}: {}", y[1]);
            // quasi-steady y1 = cos t + sin t / 1e5 (to first order)
            if *t > 0.1 {
                assert!((y[0] - (t.cos() + t.sin() / 1e5)).abs() < 1e-5);
            }
        }
        // an explicit method would need h < 3e-5 (150 000 steps) for stability
        assert!(st.steps < 5000, "steps {}", st.steps);
    }

    /// ROS34PW2 with dense output on the stiff linear test: the outputs
    /// between step ends (cubic Hermite) as accurate as the steps, with
    /// fewer steps than output times; landing on every output time takes at
    /// least one step per output.
    #[test]
    fn dense_ros34pw2_fills_outputs_between_long_steps() {
        let run = |dense: bool| {
            let mut outs: Vec<(f64, Vec<f64>)> = vec![];
            let st = RosenbrockW::ros34pw2(IntegratorSettings {
                rtol: 1e-6,
                atol: 1e-8,
                h_max: 0.5,
                ..Default::default()
            })
            .with_dense(dense)
            .integrate(
                &mut FnSystem(|t: f64, y: &[f64], dy: &mut [f64]| {
                    dy[0] = -1e5 * (y[0] - t.cos());
                    dy[1] = -0.5 * y[1];
                }),
                Span {
                    t0: 0.0,
                    t1: 5.0,
                    dt_out: 0.01,
                },
                &[1.0, 1.0],
                &[1.0, 1.0],
                &mut |t, y| {
                    outs.push((t, y.to_vec()));
                    true
                },
            )
            .unwrap();
            (st, outs)
        };
        let (dense, outs) = run(true);
        let (landing, _) = run(false);
        assert_eq!(outs.len(), 501);
        for (t, y) in &outs {
            assert!((y[1] - (-t / 2.0).exp()).abs() < 2e-6, "t {t}: {}", y[1]);
            if *t > 0.1 {
                assert!(
                    (y[0] - (t.cos() + t.sin() / 1e5)).abs() < 2e-6,
                    "t {t}: {}",
                    y[0]
                );
            }
        }
        assert!(dense.steps < 250, "dense: {dense:?}");
        assert!(landing.steps >= 500, "landing: {landing:?}");
    }

    /// A stiff, damped double pendulum-like mechanical system: two
    /// coordinates, a 300 rad/s coupling spring, nonlinear gravity.
    struct TwoMass {
        declared: bool,
    }

    impl OdeSystem for TwoMass {
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
            let (z, v) = (&y[..2], &y[2..]);
            dy[0] = v[0];
            dy[1] = v[1];
            let spring = 9e4 * (z[1] - z[0]) + 2.0 * (v[1] - v[0]);
            dy[2] = -9.81 * z[0].sin() + spring - 0.1 * v[0] * v[0].abs();
            dy[3] = -9.81 * z[1].sin() - spring;
        }

        fn second_order(&self) -> Option<usize> {
            self.declared.then_some(2)
        }
    }

    /// The second-order layout is the full one to round-off: same steps,
    /// Jacobians and factorisations, the same outputs to 1e-9.
    #[test]
    fn second_order_layout_matches_the_full_one() {
        for rw in [RosenbrockW::ros34pw2, RosenbrockW::ros2] {
            let run = |declared: bool| {
                let mut outs: Vec<Vec<f64>> = vec![];
                let st = rw(IntegratorSettings {
                    rtol: 1e-6,
                    atol: 1e-8,
                    h_max: 0.01,
                    jacobian_every: 20,
                    ..Default::default()
                })
                .integrate(
                    &mut TwoMass { declared },
                    Span {
                        t0: 0.0,
                        t1: 2.0,
                        dt_out: 0.05,
                    },
                    &[0.8, 0.79, 0.0, 0.0],
                    &[],
                    &mut |_, y| {
                        outs.push(y.to_vec());
                        true
                    },
                )
                .unwrap();
                (st, outs)
            };
            let (full, a) = run(false);
            let (half, b) = run(true);
            assert_eq!(a.len(), 41);
            assert_eq!((full.steps, full.rejected), (half.steps, half.rejected));
            assert_eq!(full.jacobians, half.jacobians);
            assert_eq!(full.factorisations, half.factorisations);
            assert!(full.steps > 100, "stiff enough to matter: {full:?}");
            for (ya, yb) in a.iter().zip(&b) {
                for (p, q) in ya.iter().zip(yb) {
                    assert!((p - q).abs() <= 1e-9 * (1.0 + p.abs()), "{p} {q}");
                }
            }
        }
    }

    #[test]
    fn harmonic_oscillator_second_order_convergence() {
        let run = |rtol: f64| {
            let mut last = vec![];
            integrate_ros2(
                |_, y, dy| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                },
                0.0,
                2.0 * std::f64::consts::PI,
                std::f64::consts::PI / 10.0,
                &[1.0, 0.0],
                &[1.0, 1.0],
                &IntegratorSettings {
                    rtol,
                    atol: rtol,
                    h_max: 0.1,
                    ..Default::default()
                },
                |_, y| last = y.to_vec(),
            )
            .unwrap();
            ((last[0] - 1.0).powi(2) + last[1].powi(2)).sqrt()
        };
        let e1 = run(1e-5);
        let e2 = run(1e-7);
        assert!(e1 < 1e-2 && e2 < e1 / 5.0, "{e1} {e2}");
    }

    /// ROS34PW2 on the stiff linear test: accurate with steps far above the
    /// explicit stability bound, and third order on the harmonic oscillator
    /// (a tolerance 1000x tighter cuts the error by about 1000^(3/4)).
    #[test]
    fn ros34pw2_is_stable_and_third_order() {
        let mut outs = vec![];
        let st = RosenbrockW::ros34pw2(IntegratorSettings {
            rtol: 1e-6,
            atol: 1e-8,
            h_max: 0.1,
            ..Default::default()
        })
        .integrate(
            &mut FnSystem(|t: f64, y: &[f64], dy: &mut [f64]| {
                dy[0] = -1e5 * (y[0] - t.cos());
                dy[1] = -0.5 * y[1];
            }),
            Span {
                t0: 0.0,
                t1: 5.0,
                dt_out: 0.5,
            },
            &[1.0, 1.0],
            &[],
            &mut |t, y| {
                outs.push((t, y.to_vec()));
                true
            },
        )
        .unwrap();
        assert_eq!(outs.len(), 11);
        for (t, y) in &outs {
            assert!((y[1] - (-t / 2.0).exp()).abs() < 1e-5, "t {t}: {}", y[1]);
            if *t > 0.1 {
                assert!((y[0] - (t.cos() + t.sin() / 1e5)).abs() < 1e-5);
            }
        }
        assert!(st.steps < 500 && st.factorisations > 0, "{st:?}");
        let run = |rtol: f64| {
            let mut last = vec![];
            RosenbrockW::ros34pw2(IntegratorSettings {
                rtol,
                atol: rtol,
                h_max: 0.1,
                ..Default::default()
            })
            .integrate(
                &mut FnSystem(|_: f64, y: &[f64], dy: &mut [f64]| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                }),
                Span {
                    t0: 0.0,
                    t1: 2.0 * std::f64::consts::PI,
                    dt_out: std::f64::consts::PI / 10.0,
                },
                &[1.0, 0.0],
                &[],
                &mut |_, y| {
                    last = y.to_vec();
                    true
                },
            )
            .unwrap();
            ((last[0] - 1.0).powi(2) + last[1].powi(2)).sqrt()
        };
        let (e1, e2) = (run(1e-4), run(1e-7));
        assert!(e1 < 1e-2 && e2 < e1 / 50.0, "{e1} {e2}");
    }

    /// With `h_max` above the output step, ROS2 steps freely and
    /// interpolates the outputs (cubic Hermite): every output time is
    /// reported once, in order, and the values stay on the oscillator's
    /// exact solution to the tolerance's order.
    #[test]
    fn ros2_dense_output_between_steps() {
        let mut outs = vec![];
        let st = integrate_ros2(
            |_, y, dy| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            0.0,
            3.0,
            0.001,
            &[1.0, 0.0],
            &[1.0, 1.0],
            &IntegratorSettings {
                rtol: 1e-5,
                atol: 1e-5,
                h_max: 0.2,
                ..Default::default()
            },
            |t, y| outs.push((t, y.to_vec())),
        )
        .unwrap();
        assert_eq!(outs.len(), 3001);
        for (k, (t, y)) in outs.iter().enumerate() {
            assert!((t - 0.001 * k as f64).abs() < 1e-12, "output {k} at {t}");
            assert!((y[0] - t.cos()).abs() < 1e-2, "t {t}: {}", y[0]);
        }
        assert!(
            st.steps < 1500,
            "{st:?}: the steps are not tied to the outputs"
        );
    }

    /// Output at given, unevenly spaced times: every time reported once, in
    /// order, on the oscillator's exact solution, by the Rosenbrock–W
    /// methods (one run, the steps landing on the times) and by DOP853
    /// (the trait's interval-by-interval default).
    #[test]
    fn output_at_uneven_times() {
        let times = [0.0, 0.1, 0.15, 0.4, 0.41, 1.0, 1.7, 2.0, 3.5];
        for method in [Method::Ros34pw2, Method::Ros2, Method::Dop853] {
            let mut outs = vec![];
            let st = crate::sim::integrator::integrator(
                method,
                IntegratorSettings {
                    rtol: 1e-8,
                    atol: 1e-10,
                    h_max: 0.05,
                    ..Default::default()
                },
            )
            .integrate_at(
                &mut FnSystem(|_: f64, y: &[f64], dy: &mut [f64]| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                }),
                &times,
                &[1.0, 0.0],
                &[],
                &mut |t, y| {
                    outs.push((t, y.to_vec()));
                    true
                },
            )
            .unwrap();
            assert_eq!(outs.len(), times.len(), "{method:?}");
            for ((t, y), &want) in outs.iter().zip(&times) {
                assert!(
                    (t - want).abs() <= 1e-12,
                    "{method:?}: output at {t}, not {want}"
                );
                assert!((y[0] - t.cos()).abs() < 1e-5, "{method:?} t {t}: {}", y[0]);
                assert!((y[1] + t.sin()).abs() < 1e-5, "{method:?} t {t}: {}", y[1]);
            }
            assert!(st.steps >= times.len() - 1, "{method:?}: {st:?}");
        }
    }
}
