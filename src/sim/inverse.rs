//! Inverse dynamics along a planned joint motion (model.md section 7b).
//!
//! Split the equations of motion of model.md section 4,
//! `M(z) z'' + h(z, z') + D z' + K z + g(z) = Q`, into the joint rows `a`
//! (the relative joint angles `alpha`, rad) and the elastic rows `q` (the
//! modal coordinates, m):
//!
//! ```text
//! M_qq q'' = -M_qa alpha'' - h_q - D q' - K q - g_q         (elastic rows, Q_q = 0)
//! tau      =  M_aa alpha'' + M_aq q'' + h_a + g_a            (joint rows, N m)
//! ```
//!
//! With the joint motion `alpha(t)` prescribed, the first line is a causal
//! ODE in `(q, q')`, integrated from the static equilibrium
//! `q_s(alpha(0))` at rest ([`inverse_dynamics`]); the second line then gives
//! the joint torques at every sample. Cylinder `i` supplies them as the force
//! `F_i = tau_i / r_i(alpha_i)` (model.md 6, `r_i` the moment arm), which the
//! chamber pressures give with the return side at tank pressure, and whose
//! share of the available force is the signed force ratio (model.md 7b).
//!
//! The quasi-static form used by the time law is in [`super::quasi_static`].
//!
//! ## Joint motion between samples
//!
//! On `[t_k, t_k+1]` each joint angle is the quintic Hermite polynomial that
//! matches `alpha`, `alpha'` and `alpha''` at both samples, so the prescribed
//! motion is C2 (its `alpha''`, which drives the elastic rows, is continuous)
//! and reproduces the samples exactly.
//!
//! ## Integrator
//!
//! The elastic rows are stiff-ish: the default boom's locked modes reach
//! 56 Hz with two modes per link, and a short stiff link or more modes per
//! link put them in the kHz. They are integrated in first-order form,
//! `y = (q, q')`, `y' = (q', M_qq^-1 F_q)`, by the Rosenbrock–W method
//! ROS34PW2 of [`super::rosenbrock::RosenbrockW`] (Rang & Angermann 2005;
//! order 3 and L-stable for *any* Jacobian approximation `W`), with `W` the
//! structural linear part of the elastic rows, supplied by the system
//! ([`OdeSystem::jacobian`]) at each refresh,
//!
//! ```text
//! W = [[0, I], [-M_qq^-1 K, -M_qq^-1 D]]
//! ```
//!
//! and no finite differences: the stiff modes are exactly what `K` and `D`
//! carry (the gravity, centrifugal and gyroscopic parts left out of `W` are
//! slow). Output is at the plan's samples ([`Integrator::integrate_at`]),
//! every one a step end, where the Hermite motion has its only kinks (in
//! the third derivative), so every step sees a smooth right-hand side. The
//! evaluation at a step's end is the next step's first stage and, at a
//! sample, gives the torques.
//!
//! Measured on the default 5-section boom (15 coordinates), a 10 s
//! rest-to-rest plan of 500 samples, against a reference at `rtol = 1e-9`
//! (evaluations of the equations of motion; worst torque error relative to
//! each joint's peak torque, worst modal-coordinate error):
//!
//! | integrator | tolerance (rtol / atol) | evaluations | torque error | q error |
//! |---|---|---|---|---|
//! | ROS34PW2, structural `W` | 1e-4 / 1e-6 | 2 400 | 2.0e-4 | 2.0e-6 m |
//! | ROS34PW2, structural `W` | 1e-6 / 1e-8 | 9 100 | 4.1e-6 | 4.1e-8 m |
//! | ROS2, structural `W`, secant `f_t` | 1e-4 / 1e-6 | 8 300 | 1.3e-3 | 1.5e-5 m |
//! | ROS2, structural `W`, `f_t = 0` | 1e-6 / 1e-8 | 341 000 | | |
//! | ROS2, finite-difference Jacobian ([`super::rosenbrock`]) | 1e-4 / 1e-6 | 17 700 | | 1.6e-5 m |
//! | DOP853 ([`super::dop853`]) | 1e-6 / 1e-8 | 227 000 | | 4.1e-7 m |
//!
//! (The ROS34PW2 rows were measured with a stepper of the mass-matrix form
//! `M_qq`-scaled, `W` rebuilt every step; [`RosenbrockW`] reuses `W` and
//! takes about the same steps: on the slab pour 2 290 against 2 350, the
//! forces within 1.1e-4 of their peaks of it on the seven problems.)
//!
//! The default is `rtol = 1e-4, atol = 1e-5`
//! ([`IntegratorSettings::inverse`]): on the slab pour's 16.7 s plan (1 667
//! samples) it needs 9 357 evaluations (2 290 steps).
//!
//! DOP853's steps do not end on the samples, so it keeps meeting the kinks of
//! the interpolated motion; ROS2 without `f_t` loses accuracy on the stiff
//! modes that follow the moving load. The cost is that of the evaluations
//! (about 5 per sample at the defaults; one takes 11-14 us for this boom on
//! a busy 2-core machine, where the 500-sample plan took 13-27 ms).

use crate::geometry::CylinderGeometry;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::{
    HydraulicParams, force_ratio, friction_force, pressures_for_force,
};
use crate::model::dynamics::{Parts, evaluate};
use crate::model::linalg::{cholesky_in_place, cholesky_solve};
use crate::model::statics::equilibrium;
use crate::model::{Model, Workspace};
use crate::sim::coupled::JointTrajectory;
use crate::sim::integrator::{FailureKind, Integrator, IntegratorSettings, OdeSystem, Stats};
/// The quasi-static form moved to [`super::quasi_static`]; re-exported here
/// for the time law's callers.
pub use crate::sim::quasi_static::{
    QuasiStatic, QuasiStaticCoefficients, quasi_static, quasi_static_coefficients,
};
use crate::sim::rosenbrock::RosenbrockW;
use crate::{Error, Result};
use nalgebra::DMatrix;
use std::cell::RefCell;

/// A planned joint motion sampled in time: the input of
/// [`inverse_dynamics`]. Per sample `k` and joint `i` (0-based, base to tip):
/// `alpha[k][i]` (rad, relative joint angle, model.md 1), `alpha_dot[k][i]`
/// (rad/s), `alpha_ddot[k][i]` (rad/s^2), at times `t[k]` (s, strictly
/// increasing, not necessarily uniform).
#[derive(Debug, Clone, Copy)]
pub struct JointMotion<'a> {
    /// s.
    pub t: &'a [f64],
    /// rad.
    pub alpha: &'a [Vec<f64>],
    /// rad/s.
    pub alpha_dot: &'a [Vec<f64>],
    /// rad/s^2.
    pub alpha_ddot: &'a [Vec<f64>],
}

impl<'a> From<&'a JointTrajectory> for JointMotion<'a> {
    fn from(p: &'a JointTrajectory) -> Self {
        Self {
            t: &p.t,
            alpha: &p.alpha,
            alpha_dot: &p.alpha_dot,
            alpha_ddot: &p.alpha_ddot,
        }
    }
}

impl JointMotion<'_> {
    /// Check shapes (one value per joint per sample, at least one sample),
    /// finiteness and strictly increasing times.
    ///
    /// # Errors
    /// [`Error::Input`] (file `"plan"`) naming the first offending sample.
    pub fn validate(&self, n_joints: usize) -> Result<()> {
        let bad = |msg: String| Err(Error::input("plan", msg));
        let ns = self.t.len();
        if ns == 0 {
            return bad("the joint motion has no samples".into());
        }
        if self.alpha.len() != ns || self.alpha_dot.len() != ns || self.alpha_ddot.len() != ns {
            return bad(format!(
                "{ns} times but {} / {} / {} samples of alpha / alpha_dot / alpha_ddot",
                self.alpha.len(),
                self.alpha_dot.len(),
                self.alpha_ddot.len()
            ));
        }
        for k in 0..ns {
            for (name, v) in [
                ("alpha", &self.alpha[k]),
                ("alpha_dot", &self.alpha_dot[k]),
                ("alpha_ddot", &self.alpha_ddot[k]),
            ] {
                if v.len() != n_joints {
                    return bad(format!(
                        "sample {k}: {name} has {} values, the boom has {n_joints} joints",
                        v.len()
                    ));
                }
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return bad(format!(
                        "sample {k}: {name}_{} = {} is not finite",
                        i + 1,
                        v[i]
                    ));
                }
            }
            if !self.t[k].is_finite() {
                return bad(format!("sample {k}: t = {} is not finite", self.t[k]));
            }
            if k > 0 && self.t[k] <= self.t[k - 1] {
                return bad(format!(
                    "sample {k}: t = {} s does not follow t = {} s (times must increase)",
                    self.t[k],
                    self.t[k - 1]
                ));
            }
        }
        Ok(())
    }

    /// Joint motion at `t` in `[t_k, t_k+1]` (sample interval `k`, `k + 1 <
    /// len`): the quintic Hermite interpolant of model.md 7b's C2 motion,
    /// matching `alpha`, `alpha'`, `alpha''` at both ends. With `h = t_k+1 -
    /// t_k`, `s = (t - t_k) / h`:
    ///
    /// ```text
    /// alpha(s) = c0 + c1 s + ... + c5 s^5,   c0 = a_k, c1 = h a'_k, c2 = h^2 a''_k / 2,
    /// P = a_k+1 - c0 - c1 - c2,  V = h a'_k+1 - c1 - 2 c2,  A = h^2 a''_k+1 - 2 c2,
    /// c3 = 10 P - 4 V + A/2,     c4 = -15 P + 7 V - A,      c5 = 6 P - 3 V + A/2
    /// ```
    ///
    /// `t` at either end returns that sample exactly.
    pub fn eval_interval(&self, k: usize, t: f64, a: &mut [f64], ad: &mut [f64], add: &mut [f64]) {
        let (t0, t1) = (self.t[k], self.t[k + 1]);
        if t <= t0 || t >= t1 {
            let j = if t <= t0 { k } else { k + 1 };
            a.copy_from_slice(&self.alpha[j]);
            ad.copy_from_slice(&self.alpha_dot[j]);
            add.copy_from_slice(&self.alpha_ddot[j]);
            return;
        }
        let h = t1 - t0;
        let s = (t - t0) / h;
        for i in 0..a.len() {
            let c0 = self.alpha[k][i];
            let c1 = h * self.alpha_dot[k][i];
            let c2 = 0.5 * h * h * self.alpha_ddot[k][i];
            let p = self.alpha[k + 1][i] - c0 - c1 - c2;
            let v = h * self.alpha_dot[k + 1][i] - c1 - 2.0 * c2;
            let aa = h * h * self.alpha_ddot[k + 1][i] - 2.0 * c2;
            let c3 = 10.0 * p - 4.0 * v + 0.5 * aa;
            let c4 = -15.0 * p + 7.0 * v - aa;
            let c5 = 6.0 * p - 3.0 * v + 0.5 * aa;
            a[i] = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))));
            ad[i] = (c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))) / h;
            add[i] = (2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))) / (h * h);
        }
    }
}

/// The largest `|force_ratio|` along a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakRatio {
    /// Signed force ratio at the peak (model.md 7b); 0 when no joint has a
    /// cylinder.
    pub ratio: f64,
    /// Sample index.
    pub sample: usize,
    /// Joint (0-based).
    pub joint: usize,
}

/// Result of [`inverse_dynamics`], per sample `k` of the plan and joint `i`.
#[derive(Debug, Clone)]
pub struct InverseDynamics {
    /// s, the plan's sample times.
    pub t: Vec<f64>,
    /// m, modal coordinates `q[k]` in model order (link by link, mode by
    /// mode: link `i`'s modes start at the sum of the earlier links' mode
    /// counts; see [`Model::modal`] for the same layout per link).
    pub q: Vec<Vec<f64>>,
    /// m/s, `q'`.
    pub q_dot: Vec<Vec<f64>>,
    /// m/s^2, `q''`.
    pub q_ddot: Vec<Vec<f64>>,
    /// N m, joint torque `tau_i = M_aa alpha'' + M_aq q'' + h_a + g_a`.
    pub torque: Vec<Vec<f64>>,
    /// N, cylinder force `F_i = tau_i / r_i(alpha_i)` (positive pushes the
    /// pins apart); N m (the torque) for a joint without a cylinder.
    pub force: Vec<Vec<f64>>,
    /// Pa, piston-side pressure that gives `F_i + friction(y_i')` with the
    /// return side at tank pressure (`pressures_for_force`); NaN without a
    /// cylinder.
    pub p_a: Vec<Vec<f64>>,
    /// Pa, rod-side pressure; NaN without a cylinder.
    pub p_b: Vec<Vec<f64>>,
    /// Signed force ratio `F_i / available` in the force's direction
    /// (`force_ratio`, friction aside as in model.md 7b); NaN without a
    /// cylinder.
    pub ratio: Vec<Vec<f64>>,
    /// True for the joints that have a cylinder.
    pub has_cylinder: Vec<bool>,
    /// The largest `|ratio|` over samples and joints.
    pub peak_ratio: PeakRatio,
    /// Integration statistics.
    pub stats: Stats,
}

/// The elastic rows of the equations of motion under a prescribed joint
/// motion, with the scratch they need (no allocation per evaluation).
struct ElasticRows<'m> {
    model: &'m Model,
    ws: Workspace,
    /// Indices of `alpha_i` in `z`.
    aidx: Vec<usize>,
    /// Indices of the modal coordinates in `z`.
    qidx: Vec<usize>,
    /// Diagonal modal stiffness and damping per modal coordinate.
    kq: Vec<f64>,
    dq: Vec<f64>,
    z: Vec<f64>,
    zd: Vec<f64>,
    /// Joint motion at the evaluation time.
    a: Vec<f64>,
    ad: Vec<f64>,
    add: Vec<f64>,
    /// `M_qq` (row-major m x m) and its Cholesky factor.
    mqq: Vec<f64>,
    chol: Vec<f64>,
    /// Elastic force `F_q = -M_qa alpha'' - h_q - D q' - K q - g_q` (N).
    force: Vec<f64>,
    /// `q'' = M_qq^-1 F_q`.
    acc: Vec<f64>,
    evaluations: usize,
    /// The point `(t, (q, q'))` of the last evaluation and whether it
    /// succeeded; the first time one failed.
    at_t: f64,
    at_y: Vec<f64>,
    ok: bool,
    bad_t: Option<f64>,
}

impl<'m> ElasticRows<'m> {
    fn new(model: &'m Model) -> Self {
        let nd = model.ndof;
        let aidx: Vec<usize> = (0..model.n).map(|i| model.alpha_index(i)).collect();
        let mut qidx = Vec::with_capacity(model.n_modal());
        let mut kq = Vec::with_capacity(model.n_modal());
        let mut dq = Vec::with_capacity(model.n_modal());
        for (i, l) in model.links.iter().enumerate() {
            for p in 0..l.modes {
                qidx.push(model.q_index(i, p));
                kq.push(l.stiffness[p]);
                dq.push(l.damping[p]);
            }
        }
        let m = qidx.len();
        let n = model.n;
        Self {
            model,
            ws: Workspace::new(model),
            aidx,
            qidx,
            kq,
            dq,
            z: vec![0.0; nd],
            zd: vec![0.0; nd],
            a: vec![0.0; n],
            ad: vec![0.0; n],
            add: vec![0.0; n],
            mqq: vec![0.0; m * m],
            chol: vec![0.0; m * m],
            force: vec![0.0; m],
            acc: vec![0.0; m],
            evaluations: 0,
            at_t: f64::NAN,
            at_y: vec![0.0; 2 * m],
            ok: false,
            bad_t: None,
        }
    }

    /// Evaluate at the joint motion in `self.a/ad/add` and `(q, v)`: fills
    /// `ws` (mass matrix, velocity terms, gravity), `mqq`, its factor,
    /// `force` and `acc`. `false` when `M_qq` is not positive definite or a
    /// value is not finite.
    fn eval(&mut self, q: &[f64], v: &[f64]) -> bool {
        let model = self.model;
        let nd = model.ndof;
        for (i, &k) in self.aidx.iter().enumerate() {
            self.z[k] = self.a[i];
            self.zd[k] = self.ad[i];
        }
        for (j, &k) in self.qidx.iter().enumerate() {
            self.z[k] = q[j];
            self.zd[k] = v[j];
        }
        evaluate(model, &mut self.ws, &self.z, &self.zd, Parts::All);
        self.evaluations += 1;
        let m = self.qidx.len();
        let mass = &self.ws.mass;
        for (r, &kr) in self.qidx.iter().enumerate() {
            let row = &mass[kr * nd..(kr + 1) * nd];
            let mut f = -self.ws.h[kr] - self.ws.grav[kr] - self.kq[r] * q[r] - self.dq[r] * v[r];
            for (j, &kj) in self.aidx.iter().enumerate() {
                f -= row[kj] * self.add[j];
            }
            self.force[r] = f;
            for (c, &kc) in self.qidx.iter().enumerate() {
                self.mqq[r * m + c] = row[kc];
            }
        }
        self.chol.copy_from_slice(&self.mqq);
        if m > 0 && !cholesky_in_place(&mut self.chol, m) {
            return false;
        }
        self.acc.copy_from_slice(&self.force);
        cholesky_solve(&self.chol, m, &mut self.acc);
        self.acc.iter().all(|x| x.is_finite())
    }

    /// Joint torques `tau = M_aa alpha'' + M_aq q'' + h_a + g_a` (N m) from
    /// the last [`Self::eval`].
    fn torques(&self, out: &mut [f64]) {
        let nd = self.model.ndof;
        let mass = &self.ws.mass;
        for (i, &ki) in self.aidx.iter().enumerate() {
            let row = &mass[ki * nd..(ki + 1) * nd];
            let mut t = self.ws.h[ki] + self.ws.grav[ki];
            for (j, &kj) in self.aidx.iter().enumerate() {
                t += row[kj] * self.add[j];
            }
            for (p, &kp) in self.qidx.iter().enumerate() {
                t += row[kp] * self.acc[p];
            }
            out[i] = t;
        }
    }
}

/// Inverse dynamics along a plan with the default settings,
/// [`IntegratorSettings::inverse`].
/// See [`inverse_dynamics_with`].
pub fn inverse_dynamics(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    plan: JointMotion<'_>,
) -> Result<InverseDynamics> {
    inverse_dynamics_with(model, cylinders, plan, &IntegratorSettings::inverse())
}

/// Inverse dynamics along a plan (model.md 7b).
///
/// 1. Elastic coordinates under the prescribed joint motion (quintic Hermite
///    between the samples, see [`JointMotion::eval_interval`]), from the
///    static equilibrium `q_s(alpha(t_0))` at rest (`q'(t_0) = 0`):
///    `M_qq q'' = -M_qa alpha'' - h_q - D q' - K q - g_q`, integrated with
///    the structural ROS34PW2 method of the module documentation.
/// 2. At every sample: `tau = M_aa alpha'' + M_aq q'' + h_a + g_a` (N m).
/// 3. Cylinder force `F_i = tau_i / r_i(alpha_i)` (N, model.md 6); chamber
///    pressures `(p_A, p_B)` (Pa) that give the pressure force
///    `F_i + c_v y' + F_c tanh(y' / v_s)` (`y' = r_i alpha_i'`) with the
///    return side at tank pressure `p_T`; signed force ratio
///    `F_i / (p_S A_A - p_T A_B)` for `F_i >= 0`, `F_i / (p_S A_B - p_T A_A)`
///    otherwise. Joints without a cylinder report the torque as their force
///    and NaN pressures and ratio.
///
/// The cylinder parameters are those of the hydraulic actuator,
/// `cylinders[i]` joint `i`'s ([`crate::hydraulics::cylinders`] of
/// `[links.cylinder]`, `[hydraulics]`); the rod's moving mass of the seed
/// actuator is not part of the boom's equations and is not included.
///
/// # Errors
/// [`Error::Input`] for a malformed plan, [`Error::Usage`] for bad settings,
/// [`Error::Numerical`] when the statics fail, `M_qq` loses definiteness or
/// the step size collapses, [`Error::Infeasible`] when a planned pose puts a
/// cylinder at a dead point (`|r_i| < 1e-9` m).
pub fn inverse_dynamics_with(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    plan: JointMotion<'_>,
    settings: &IntegratorSettings,
) -> Result<InverseDynamics> {
    settings.validate()?;
    plan.validate(model.n)?;
    let n = model.n;
    let ns = plan.t.len();
    let cyl: Vec<Option<(CylinderGeometry, HydraulicParams)>> = cylinders
        .iter()
        .map(|c| c.map(|c| (c.geometry, c.params)))
        .collect();

    let mut rows = ElasticRows::new(model);
    let m = rows.qidx.len();
    // initial state: static equilibrium at alpha(t_0), at rest
    let st = equilibrium(model, &mut rows.ws, &plan.alpha[0])?;
    let q: Vec<f64> = rows.qidx.iter().map(|&k| st.z[k]).collect();
    let mut v = vec![0.0; m];

    let mut out = InverseDynamics {
        t: plan.t.to_vec(),
        q: Vec::with_capacity(ns),
        q_dot: Vec::with_capacity(ns),
        q_ddot: Vec::with_capacity(ns),
        torque: Vec::with_capacity(ns),
        force: Vec::with_capacity(ns),
        p_a: Vec::with_capacity(ns),
        p_b: Vec::with_capacity(ns),
        ratio: Vec::with_capacity(ns),
        has_cylinder: cyl.iter().map(|c| c.is_some()).collect(),
        peak_ratio: PeakRatio {
            ratio: 0.0,
            sample: 0,
            joint: 0,
        },
        stats: Stats::default(),
    };

    let mut tau = vec![0.0; n];
    if m == 0 {
        // a rigid boom: the joint rows alone, sample by sample
        for k in 0..ns {
            rows.a.copy_from_slice(&plan.alpha[k]);
            rows.ad.copy_from_slice(&plan.alpha_dot[k]);
            rows.add.copy_from_slice(&plan.alpha_ddot[k]);
            if !rows.eval(&q, &v) {
                return Err(not_definite(model, plan.t[k], &rows));
            }
            rows.torques(&mut tau);
            record_sample(model, &plan, k, &q, &v, &rows.acc, &tau, &cyl, &mut out)?;
        }
        out.stats.evaluations = rows.evaluations;
        return Ok(out);
    }

    // the elastic rows in first-order form, ROS34PW2 with output at the samples
    let rows = RefCell::new(rows);
    let mut y0 = q;
    y0.append(&mut v);
    let mut sys = ElasticSystem {
        rows: &rows,
        plan: &plan,
        k: 0,
    };
    let mut stop: Option<Error> = None;
    let mut record = |t: f64, y: &[f64]| -> bool {
        let mut guard = rows.borrow_mut();
        let r = &mut *guard;
        let k = out.q.len();
        let (q, v) = y.split_at(m);
        // the integrator's last evaluation is normally this point (the
        // step's end, also the next step's first stage); else evaluate
        let fresh = r.ok && r.at_y == y && (r.at_t - t).abs() <= 1e-12 * (1.0 + t.abs());
        if !fresh {
            r.a.copy_from_slice(&plan.alpha[k]);
            r.ad.copy_from_slice(&plan.alpha_dot[k]);
            r.add.copy_from_slice(&plan.alpha_ddot[k]);
            if !r.eval(q, v) {
                stop = Some(not_definite(model, plan.t[k], r));
                return false;
            }
        }
        r.torques(&mut tau);
        match record_sample(model, &plan, k, q, v, &r.acc, &tau, &cyl, &mut out) {
            Ok(()) => true,
            Err(e) => {
                stop = Some(e);
                false
            }
        }
    };
    let run =
        RosenbrockW::ros34pw2(*settings).integrate_at(&mut sys, plan.t, &y0, &[], &mut record);
    let stats = match run {
        Ok(st) => st,
        Err(_) if stop.is_some() => return Err(stop.take().expect("checked")),
        Err(f) => {
            let r = rows.borrow();
            if let Some(t) = r.bad_t.filter(|_| f.kind == FailureKind::NonFinite) {
                return Err(not_definite(model, t, &r));
            }
            return Err(Error::Numerical(format!(
                "inverse dynamics at t = {:.4} s: {} (elastic coordinates {:?}, {} steps, {} rejected)",
                f.t,
                f.kind.describe(),
                &f.y[..m.min(f.y.len())],
                f.stats.steps,
                f.stats.rejected
            )));
        }
    };
    out.stats = Stats {
        evaluations: rows.borrow().evaluations,
        ..stats
    };
    Ok(out)
}

/// The elastic rows as the first-order system `y = (q, q')`,
/// `y' = (q', M_qq^-1 F_q)` under the prescribed joint motion (quintic
/// Hermite on the sample interval that holds `t`). Mechanical
/// ([`OdeSystem::second_order`]), with the structural Jacobian
///
/// ```text
/// W = [[0, I], [-M_qq^-1 K, -M_qq^-1 D]]
/// ```
///
/// at the refresh point: the stiff modes are exactly what `K` and `D`
/// carry (the gravity, centrifugal and gyroscopic parts left out are slow),
/// and a W-method keeps its order for any `W`.
struct ElasticSystem<'a, 'm, 'p> {
    rows: &'a RefCell<ElasticRows<'m>>,
    plan: &'a JointMotion<'p>,
    /// The sample interval of the last evaluation.
    k: usize,
}

impl OdeSystem for ElasticSystem<'_, '_, '_> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        let plan = self.plan;
        let last = plan.t.len().saturating_sub(2);
        while self.k < last && t > plan.t[self.k + 1] {
            self.k += 1;
        }
        while self.k > 0 && t < plan.t[self.k] {
            self.k -= 1;
        }
        let mut guard = self.rows.borrow_mut();
        let r = &mut *guard;
        if plan.t.len() < 2 {
            r.a.copy_from_slice(&plan.alpha[0]);
            r.ad.copy_from_slice(&plan.alpha_dot[0]);
            r.add.copy_from_slice(&plan.alpha_ddot[0]);
        } else {
            plan.eval_interval(self.k, t, &mut r.a, &mut r.ad, &mut r.add);
        }
        let m = r.qidx.len();
        let (q, v) = y.split_at(m);
        r.ok = r.eval(q, v);
        r.at_t = t;
        r.at_y.copy_from_slice(y);
        if !r.ok {
            r.bad_t.get_or_insert(t);
            dy.fill(f64::NAN);
            return;
        }
        dy[..m].copy_from_slice(v);
        dy[m..].copy_from_slice(&r.acc);
    }

    fn jacobian(&mut self, t: f64, y: &[f64], f0: &[f64], jac: &mut DMatrix<f64>) -> Option<usize> {
        let m = y.len() / 2;
        let fresh = {
            let r = self.rows.borrow();
            r.ok && r.at_y == y && r.at_t == t
        };
        let mut n_eval = 0;
        if !fresh {
            let mut f = f0.to_vec();
            self.rhs(t, y, &mut f);
            n_eval = 1;
        }
        let r = self.rows.borrow();
        let mut col = vec![0.0; m];
        for c in 0..m {
            jac[(c, m + c)] = 1.0;
            col.fill(0.0);
            col[c] = 1.0;
            cholesky_solve(&r.chol, m, &mut col);
            for (row, x) in col.iter().enumerate() {
                jac[(m + row, c)] = -r.kq[c] * x;
                jac[(m + row, m + c)] = -r.dq[c] * x;
            }
        }
        Some(n_eval)
    }

    fn second_order(&self) -> Option<usize> {
        Some(self.rows.borrow().qidx.len())
    }
}

fn not_definite(model: &Model, t: f64, rows: &ElasticRows<'_>) -> Error {
    Error::Numerical(format!(
        "inverse dynamics at t = {t:.4} s: the elastic mass matrix is not positive \
         definite or a value is not finite (alpha = {:?}, q = {:?})",
        rows.a,
        model.modal(&rows.z)
    ))
}

/// Store sample `k`: state, torques, forces, pressures, ratios and the peak.
#[allow(clippy::too_many_arguments)]
fn record_sample(
    model: &Model,
    plan: &JointMotion<'_>,
    k: usize,
    q: &[f64],
    v: &[f64],
    acc: &[f64],
    tau: &[f64],
    cyl: &[Option<(CylinderGeometry, HydraulicParams)>],
    out: &mut InverseDynamics,
) -> Result<()> {
    let n = tau.len();
    let mut force = vec![0.0; n];
    let mut p_a = vec![f64::NAN; n];
    let mut p_b = vec![f64::NAN; n];
    let mut ratio = vec![f64::NAN; n];
    for i in 0..n {
        match &cyl[i] {
            None => force[i] = tau[i],
            Some((geo, par)) => {
                let a = plan.alpha[k][i];
                let r = geo.moment_arm(a);
                if r.is_nan() || r.abs() < 1e-9 {
                    return Err(Error::Infeasible(format!(
                        "sample {k} (t = {:.4} s): cylinder of joint {} ({}) has no moment arm \
                         at alpha = {a:.6} rad",
                        plan.t[k],
                        i + 1,
                        model.links[i].name
                    )));
                }
                let f = tau[i] / r;
                let ydot = r * plan.alpha_dot[k][i];
                let (pa, pb) = pressures_for_force(par, f + friction_force(par, ydot), par.p_t);
                force[i] = f;
                p_a[i] = pa;
                p_b[i] = pb;
                ratio[i] = force_ratio(par, f);
                if ratio[i].abs() > out.peak_ratio.ratio.abs() {
                    out.peak_ratio = PeakRatio {
                        ratio: ratio[i],
                        sample: k,
                        joint: i,
                    };
                }
            }
        }
    }
    out.q.push(q.to_vec());
    out.q_dot.push(v.to_vec());
    out.q_ddot.push(acc.to_vec());
    out.torque.push(tau.to_vec());
    out.force.push(force);
    out.p_a.push(p_a);
    out.p_b.push(p_b);
    out.ratio.push(ratio);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoomSpec;

    /// The model of a boom file and its cylinders.
    fn model(text: &str) -> (Model, Vec<Option<JointCylinder>>) {
        let spec = toml::from_str::<BoomSpec>(text).expect("test boom parses");
        (
            Model::new(&spec).expect("model"),
            crate::hydraulics::cylinders(&spec).expect("cylinders"),
        )
    }

    /// Per sample, per joint.
    type Table = Vec<Vec<f64>>;

    /// Samples of a quintic polynomial per joint (and its derivatives).
    fn poly_samples(t: &[f64]) -> (Table, Table, Table) {
        let c = [
            [0.3, -1.0, 0.5, 2.0, -0.7, 0.2],
            [-0.1, 0.4, -2.0, 0.3, 0.9, -0.4],
        ];
        let f = |i: usize, x: f64, d: usize| -> f64 {
            (0..6)
                .filter(|&p| p >= d)
                .map(|p| {
                    let fall: f64 = (0..d).map(|j| (p - j) as f64).product();
                    c[i][p] * fall * x.powi((p - d) as i32)
                })
                .sum()
        };
        let s = |d: usize| {
            t.iter()
                .map(|&x| (0..2).map(|i| f(i, x, d)).collect())
                .collect()
        };
        (s(0), s(1), s(2))
    }

    #[test]
    fn hermite_reproduces_quintics_exactly() {
        let t = [0.0, 0.13, 0.4, 0.45, 1.1];
        let (a, ad, add) = poly_samples(&t);
        let m = JointMotion {
            t: &t,
            alpha: &a,
            alpha_dot: &ad,
            alpha_ddot: &add,
        };
        m.validate(2).unwrap();
        let dense: Vec<f64> = (0..=110).map(|k| k as f64 * 0.01).collect();
        let (pa, pad, padd) = poly_samples(&dense);
        let (mut x, mut xd, mut xdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for (j, &tj) in dense.iter().enumerate() {
            let k = t.partition_point(|&s| s <= tj).clamp(1, t.len() - 1) - 1;
            m.eval_interval(k, tj, &mut x, &mut xd, &mut xdd);
            for i in 0..2 {
                assert!((x[i] - pa[j][i]).abs() < 1e-12, "t {tj}");
                assert!((xd[i] - pad[j][i]).abs() < 1e-10, "t {tj}");
                assert!((xdd[i] - padd[j][i]).abs() < 1e-8, "t {tj}");
            }
        }
    }

    const ONE_LINK: &str = "gravity = 9.81\n[[links]]\nlength = 3.0\nmass = 100.0\nei = 2.0e5\nmodes = 1\ndamping_ratio = 0.02\n";

    #[test]
    fn malformed_plans_and_settings_are_rejected() {
        let (mdl, cyl) = model(ONE_LINK);
        let t = vec![0.0, 0.1, 0.1];
        let a = vec![vec![0.0]; 3];
        let plan = JointMotion {
            t: &t,
            alpha: &a,
            alpha_dot: &a,
            alpha_ddot: &a,
        };
        let e = inverse_dynamics(&mdl, &cyl, plan).unwrap_err();
        assert!(
            matches!(e, Error::Input { .. }) && e.to_string().contains("sample 2"),
            "{e}"
        );
        let t = vec![0.0, 0.1];
        let short = vec![vec![0.0]; 2];
        let wide = vec![vec![0.0, 1.0]; 2];
        let nan = vec![vec![0.0], vec![f64::NAN]];
        for (al, ad) in [(&a, &short), (&wide, &short), (&short, &nan)] {
            let plan = JointMotion {
                t: &t,
                alpha: al,
                alpha_dot: ad,
                alpha_ddot: &short,
            };
            assert!(matches!(
                inverse_dynamics(&mdl, &cyl, plan),
                Err(Error::Input { .. })
            ));
        }
        let plan = JointMotion {
            t: &[],
            alpha: &[],
            alpha_dot: &[],
            alpha_ddot: &[],
        };
        assert!(matches!(
            inverse_dynamics(&mdl, &cyl, plan),
            Err(Error::Input { .. })
        ));
        let plan = JointMotion {
            t: &t,
            alpha: &short,
            alpha_dot: &short,
            alpha_ddot: &short,
        };
        for bad in [
            IntegratorSettings {
                rtol: 0.0,
                ..IntegratorSettings::inverse()
            },
            IntegratorSettings {
                atol: f64::NAN,
                ..IntegratorSettings::inverse()
            },
            IntegratorSettings {
                h_max: 1e-10,
                ..IntegratorSettings::inverse()
            },
        ] {
            assert!(matches!(
                inverse_dynamics_with(&mdl, &cyl, plan, &bad),
                Err(Error::Usage(_))
            ));
        }
        assert!(matches!(
            quasi_static(&mdl, &[0.0, 1.0], &[0.0], &[0.0]),
            Err(Error::Input { .. })
        ));
        assert!(matches!(
            quasi_static_coefficients(&mdl, &[0.0], &[f64::INFINITY], &[0.0]),
            Err(Error::Input { .. })
        ));
        // a single sample is a valid (static) plan
        let one = JointMotion {
            t: &t[..1],
            alpha: &short[..1],
            alpha_dot: &short[..1],
            alpha_ddot: &short[..1],
        };
        let id = inverse_dynamics(&mdl, &cyl, one).unwrap();
        assert_eq!(id.torque.len(), 1);
    }

    /// With one step per sample interval (loose tolerances), halving the
    /// spacing of a quintic plan (interpolated exactly) divides the error of
    /// the elastic coordinate by about 2^3: ROS34PW2 is third order with the
    /// structural `W` and the secant `f_t`.
    #[test]
    fn elastic_rows_converge_at_third_order() {
        let (mdl, cyl) = model(ONE_LINK);
        let run = |dt: f64, s: &IntegratorSettings| {
            let ns = (1.0 / dt).round() as usize + 1;
            let t: Vec<f64> = (0..ns).map(|k| k as f64 * dt).collect();
            let (mut a, mut ad, mut add) = (vec![], vec![], vec![]);
            for &x in &t {
                a.push(vec![
                    1.2 * (10.0 * x.powi(3) - 15.0 * x.powi(4) + 6.0 * x.powi(5)),
                ]);
                ad.push(vec![
                    1.2 * (30.0 * x * x - 60.0 * x.powi(3) + 30.0 * x.powi(4)),
                ]);
                add.push(vec![1.2 * (60.0 * x - 180.0 * x * x + 120.0 * x.powi(3))]);
            }
            let plan = JointMotion {
                t: &t,
                alpha: &a,
                alpha_dot: &ad,
                alpha_ddot: &add,
            };
            let id = inverse_dynamics_with(&mdl, &cyl, plan, s).unwrap();
            // q at t = 0, 0.02, .., 1
            let every = (0.02 / dt).round() as usize;
            let q: Vec<f64> = id.q.iter().step_by(every).map(|q| q[0]).collect();
            (q, id.stats)
        };
        let loose = IntegratorSettings {
            rtol: 0.5,
            atol: 1.0,
            ..IntegratorSettings::inverse()
        };
        let tight = IntegratorSettings {
            rtol: 1e-11,
            atol: 1e-13,
            ..IntegratorSettings::inverse()
        };
        let (q_ref, _) = run(0.00125, &tight);
        let mut errs = vec![];
        for dt in [0.02, 0.01, 0.005, 0.0025] {
            let (q, st) = run(dt, &loose);
            // one step per sample after the start-up (the first step 1 ms,
            // then growing by at most 2x a step)
            let n = (1.0 / dt).round() as usize;
            assert!(st.steps >= n && st.steps <= n + 8, "{st:?} for {n} samples");
            let e = q
                .iter()
                .zip(&q_ref)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            errs.push(e);
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(ratio > 5.5 && ratio < 10.0, "errors {errs:?}");
        }
    }

    /// A cylinder whose pins line up with the joint has no moment arm: the
    /// force `tau / r` is undefined and the plan is infeasible.
    #[test]
    fn dead_point_is_infeasible() {
        let text = format!(
            "{ONE_LINK}  [links.cylinder]\n  parent_point = [1.0, 0.0]\n  link_point = [2.0, 0.0]\n  \
             length_range = [0.9, 2.5]\n  bore_mm = 100.0\n  rod_mm = 60.0\n  valve_flow_lpm = 60.0\n"
        );
        let (mdl, cyl) = model(&text);
        let t = [0.0, 0.1];
        let a = vec![vec![0.0]; 2];
        let plan = JointMotion {
            t: &t,
            alpha: &a,
            alpha_dot: &a,
            alpha_ddot: &a,
        };
        let e = inverse_dynamics(&mdl, &cyl, plan).unwrap_err();
        assert!(
            matches!(e, Error::Infeasible(_)) && e.to_string().contains("joint 1"),
            "{e}"
        );
        // away from the dead point the force is tau / r (r = 2 sin(a) / y)
        let a = vec![vec![0.5]; 2];
        let plan = JointMotion {
            t: &t,
            alpha: &a,
            alpha_dot: &[vec![0.0], vec![0.0]],
            alpha_ddot: &[vec![0.0], vec![0.0]],
        };
        let id = inverse_dynamics(&mdl, &cyl, plan).unwrap();
        let y = (5.0f64 - 4.0 * 0.5f64.cos()).sqrt();
        let r = 2.0 * 0.5f64.sin() / y;
        assert!((id.force[0][0] - id.torque[0][0] / r).abs() < 1e-9 * id.force[0][0].abs());
        assert!(id.has_cylinder[0] && id.ratio[0][0] > 0.0);
        // a plan at rest: both samples carry the same ratio (to round-off)
        assert_eq!(id.peak_ratio.joint, 0);
        let k = id.peak_ratio.sample;
        assert!(k < 2 && (id.peak_ratio.ratio.abs() - id.ratio[k][0].abs()).abs() < 1e-12);
        assert!((id.ratio[0][0] - id.ratio[1][0]).abs() < 1e-9 * id.ratio[0][0].abs());
    }
}
