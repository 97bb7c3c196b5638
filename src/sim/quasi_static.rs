//! The quasi-static form of the inverse dynamics (model.md 7b), for the
//! time law's constraints that are linear in `(s'', s'^2)`: the elastic
//! coordinates sit at their static equilibrium, `q = q_s(alpha)`, `q' = 0`,
//! and `tau = M_aa(alpha, q_s) alpha'' + h_a(alpha, alpha') + tau_s(alpha)`
//! (N m).

use crate::model::dynamics::{Parts, evaluate};
use crate::model::statics::equilibrium_warm;
use crate::model::{Model, Workspace};
use crate::{Error, Result};

/// Quasi-static joint torques and time-law coefficients (model.md 7b) with
/// the statics warm-started from the previous call (consecutive poses of a
/// path are close, so Newton needs one or two iterations).
///
/// At joint angles `alpha` the elastic coordinates sit at their static
/// equilibrium `q = q_s(alpha)` with `q' = 0`, and
///
/// ```text
/// tau = M_aa(alpha, q_s) alpha'' + h_a(alpha, q_s; alpha', 0) + tau_s(alpha)     (N m)
/// ```
///
/// with `tau_s = dU/dalpha (alpha, q_s) = g_a(alpha, q_s)` the static holding
/// torques (model.md 5; `K` acts on the elastic rows only).
#[derive(Debug, Clone)]
pub struct QuasiStatic<'m> {
    model: &'m Model,
    ws: Workspace,
    /// Last equilibrium `(alpha, q_s)`.
    z: Vec<f64>,
    zd: Vec<f64>,
    warm: bool,
}

/// Per-joint coefficients of the quasi-static torque along a path
/// `alpha(s)`: `tau_i = a_i s'' + b_i s'^2 + c_i` (N m per unit of `s''`,
/// of `s'^2`, and N m), model.md 7b.
#[derive(Debug, Clone, PartialEq)]
pub struct QuasiStaticCoefficients {
    /// `a = M_aa dalpha/ds`.
    pub a: Vec<f64>,
    /// `b = M_aa d2alpha/ds2 + h_a(alpha, dalpha/ds)`.
    pub b: Vec<f64>,
    /// `c = tau_s(alpha)`.
    pub c: Vec<f64>,
}

impl<'m> QuasiStatic<'m> {
    /// New evaluator (the first call solves the statics from `q = 0`).
    pub fn new(model: &'m Model) -> Self {
        Self {
            model,
            ws: Workspace::new(model),
            z: vec![0.0; model.ndof],
            zd: vec![0.0; model.ndof],
            warm: false,
        }
    }

    fn check(&self, what: &str, v: &[f64]) -> Result<()> {
        if v.len() != self.model.n {
            return Err(Error::input(
                "plan",
                format!(
                    "{what} has {} values, the boom has {} joints",
                    v.len(),
                    self.model.n
                ),
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::input(
                "plan",
                format!("{what}_{} = {} is not finite", i + 1, v[i]),
            ));
        }
        Ok(())
    }

    /// Static equilibrium `z = (alpha, q_s(alpha))` (model ordering),
    /// Newton warm-started from the previous pose's `q_s` (falling back to
    /// `q = 0` if that fails).
    ///
    /// # Errors
    /// [`Error::Input`] for a wrong length or a non-finite angle,
    /// [`Error::Numerical`] when the statics fail.
    pub fn statics(&mut self, alpha: &[f64]) -> Result<&[f64]> {
        self.check("alpha", alpha)?;
        let model = self.model;
        equilibrium_warm(model, &mut self.ws, &mut self.z, &mut self.warm, alpha)?;
        Ok(&self.z)
    }

    /// Evaluate the equations at `(alpha, q_s)` with joint rates `rate`
    /// (`q' = 0`): `ws.mass`, `ws.h`, `ws.grav`.
    fn evaluate_at(&mut self, alpha: &[f64], rate: &[f64]) -> Result<()> {
        self.statics(alpha)?;
        self.check("alpha rate", rate)?;
        let model = self.model;
        self.zd.iter_mut().for_each(|x| *x = 0.0);
        for (i, &r) in rate.iter().enumerate() {
            self.zd[model.alpha_index(i)] = r;
        }
        evaluate(model, &mut self.ws, &self.z, &self.zd, Parts::All);
        Ok(())
    }

    /// `sum_j M_aa[i][j] x_j` (N m).
    fn maa_times(&self, i: usize, x: &[f64]) -> f64 {
        let model = self.model;
        let nd = model.ndof;
        let ki = model.alpha_index(i);
        (0..model.n)
            .map(|j| self.ws.mass[ki * nd + model.alpha_index(j)] * x[j])
            .sum()
    }

    /// Quasi-static joint torques (N m) at `alpha` (rad), `alpha'` (rad/s),
    /// `alpha''` (rad/s^2): `tau = M_aa alpha'' + h_a(alpha, alpha') +
    /// tau_s(alpha)`.
    ///
    /// # Errors
    /// As [`Self::statics`].
    pub fn torques(
        &mut self,
        alpha: &[f64],
        alpha_dot: &[f64],
        alpha_ddot: &[f64],
    ) -> Result<Vec<f64>> {
        self.check("alpha_ddot", alpha_ddot)?;
        self.evaluate_at(alpha, alpha_dot)?;
        let model = self.model;
        Ok((0..model.n)
            .map(|i| {
                let k = model.alpha_index(i);
                self.maa_times(i, alpha_ddot) + self.ws.h[k] + self.ws.grav[k]
            })
            .collect())
    }

    /// Coefficients `(a, b, c)` of `tau = a s'' + b s'^2 + c` along a path
    /// `alpha(s)` at the point where `alpha = alpha(s)`, `dalpha/ds`,
    /// `d2alpha/ds2` (rad per unit of `s`, and per unit squared). With
    /// `alpha' = dalpha/ds s'` and `alpha'' = dalpha/ds s'' + d2alpha/ds2
    /// s'^2`, and `h_a` quadratic in `alpha'` (so `h_a(alpha, dalpha/ds s') =
    /// s'^2 h_a(alpha, dalpha/ds)`):
    ///
    /// ```text
    /// a = M_aa dalpha/ds,   b = M_aa d2alpha/ds2 + h_a(alpha, dalpha/ds),   c = tau_s(alpha)
    /// ```
    ///
    /// The cylinder force is `F_i = tau_i / r_i(alpha_i)`, so the force
    /// limits of the time law are `|(a_i s'' + b_i s'^2 + c_i) / r_i| <=`
    /// the available force (model.md 7b) in the force's direction.
    ///
    /// # Errors
    /// As [`Self::statics`].
    pub fn coefficients(
        &mut self,
        alpha: &[f64],
        dalpha_ds: &[f64],
        d2alpha_ds2: &[f64],
    ) -> Result<QuasiStaticCoefficients> {
        self.check("d2alpha_ds2", d2alpha_ds2)?;
        self.evaluate_at(alpha, dalpha_ds)?;
        let model = self.model;
        let n = model.n;
        let mut c = QuasiStaticCoefficients {
            a: vec![0.0; n],
            b: vec![0.0; n],
            c: vec![0.0; n],
        };
        for i in 0..n {
            let k = model.alpha_index(i);
            c.a[i] = self.maa_times(i, dalpha_ds);
            c.b[i] = self.maa_times(i, d2alpha_ds2) + self.ws.h[k];
            c.c[i] = self.ws.grav[k];
        }
        Ok(c)
    }
}

/// Quasi-static joint torques at one sample (model.md 7b), statics from
/// `q = 0`: `tau = M_aa(alpha, q_s) alpha'' + h_a(alpha, alpha') +
/// tau_s(alpha)` (N m). Use [`QuasiStatic`] along a path to warm-start the
/// statics.
///
/// # Errors
/// As [`QuasiStatic::statics`].
pub fn quasi_static(
    model: &Model,
    alpha: &[f64],
    alpha_dot: &[f64],
    alpha_ddot: &[f64],
) -> Result<Vec<f64>> {
    QuasiStatic::new(model).torques(alpha, alpha_dot, alpha_ddot)
}

/// Time-law coefficients `tau = a s'' + b s'^2 + c` at one point of a path
/// (model.md 7b), see [`QuasiStatic::coefficients`].
///
/// # Errors
/// As [`QuasiStatic::statics`].
pub fn quasi_static_coefficients(
    model: &Model,
    alpha: &[f64],
    dalpha_ds: &[f64],
    d2alpha_ds2: &[f64],
) -> Result<QuasiStaticCoefficients> {
    QuasiStatic::new(model).coefficients(alpha, dalpha_ds, d2alpha_ds2)
}
