//! Linearised, undamped modes about the static equilibrium (model.md
//! section 5): `K_lin x = w^2 M x`, frequencies in Hz, ascending.

use super::dynamics::{Parts, evaluate};
use super::statics::{Statics, potential_hessian};
use super::{Model, Workspace};
use nalgebra::{DMatrix, SymmetricEigen};

/// Which joint condition the modes are taken with.
#[derive(Debug, Clone)]
pub enum JointCondition {
    /// (a) joints locked: `q` only, `K_lin = d2(U_e + U_g)/dq2` at `q_s`.
    Locked,
    /// (b) joints free: all coordinates, `K_lin` = elastic stiffness only;
    /// the `n` rigid-body (zero) modes are dropped.
    Free,
    /// (c) each joint held by its oil column, `k_alpha_i` (N m/rad, one per
    /// joint; 0 where a joint has no cylinder), plus the full gravity
    /// stiffness.
    Hydraulic(Vec<f64>),
}

/// Generalised symmetric eigenvalues `K x = lambda M x` (ascending), by
/// Cholesky of `M`: `L^{-1} K L^{-T}`.
pub fn generalized_eigenvalues(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<Vec<f64>> {
    let ch = m.clone().cholesky()?;
    let l = ch.l();
    let linv = l.clone().try_inverse()?;
    let c = &linv * k * linv.transpose();
    let c = (&c + c.transpose()) * 0.5;
    let mut ev: Vec<f64> = SymmetricEigen::new(c).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    Some(ev)
}

/// `lambda = w^2` to Hz; a negative `lambda` (unstable) maps to a negative
/// frequency `-sqrt(-lambda)/(2 pi)`.
pub fn to_hz(lambda: f64) -> f64 {
    lambda.signum() * lambda.abs().sqrt() / (2.0 * std::f64::consts::PI)
}

/// Natural frequencies (Hz, ascending) about the static equilibrium `st`.
pub fn frequencies(
    model: &Model,
    ws: &mut Workspace,
    st: &Statics,
    cond: &JointCondition,
) -> Vec<f64> {
    let n = model.ndof;
    let zero = vec![0.0; n];
    evaluate(model, ws, &st.z, &zero, Parts::All);
    let mfull = DMatrix::from_row_slice(n, n, &ws.mass);
    let qidx: Vec<usize> = (0..n).filter(|&k| !model.is_joint(k)).collect();
    match cond {
        JointCondition::Locked => {
            if qidx.is_empty() {
                return vec![];
            }
            let h = potential_hessian(model, ws, &st.z);
            let nq = qidx.len();
            let k = DMatrix::from_fn(nq, nq, |a, b| h[(qidx[a], qidx[b])]);
            let m = DMatrix::from_fn(nq, nq, |a, b| mfull[(qidx[a], qidx[b])]);
            generalized_eigenvalues(&k, &m)
                .map(|v| v.into_iter().map(to_hz).collect())
                .unwrap_or_default()
        }
        JointCondition::Free => {
            let mut k = DMatrix::zeros(n, n);
            for l in &model.links {
                for p in 0..l.modes {
                    let i = l.offset + 1 + p;
                    k[(i, i)] = l.stiffness[p];
                }
            }
            generalized_eigenvalues(&k, &mfull)
                .map(|v| v.into_iter().skip(model.n).map(to_hz).collect())
                .unwrap_or_default()
        }
        JointCondition::Hydraulic(kalpha) => {
            let mut k = potential_hessian(model, ws, &st.z);
            for (i, l) in model.links.iter().enumerate() {
                k[(l.offset, l.offset)] += kalpha.get(i).copied().unwrap_or(0.0);
            }
            generalized_eigenvalues(&k, &mfull)
                .map(|v| v.into_iter().map(to_hz).collect())
                .unwrap_or_default()
        }
    }
}
