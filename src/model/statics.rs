//! Statics (model.md section 5): the static equilibrium `q_s(alpha)` with
//! `dU/dq = K q + g_q(alpha, q) = 0` (Newton; the deflection-dependent gravity
//! makes it mildly nonlinear) and the holding torques `tau_s = dU/dalpha` at
//! `(alpha, q_s)`.

use super::dynamics::potential_gradient;
use super::{Model, Workspace};
use nalgebra::{DMatrix, DVector};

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

/// Hessian of the potential `U = U_e + U_g` with respect to all coordinates
/// (central differences of the analytic gradient, step 1e-6), row-major.
pub fn potential_hessian(model: &Model, ws: &mut Workspace, z: &[f64]) -> DMatrix<f64> {
    let n = model.ndof;
    let mut h = DMatrix::zeros(n, n);
    let mut zp = z.to_vec();
    let mut gp = vec![0.0; n];
    let mut gm = vec![0.0; n];
    let step = 1e-6;
    for k in 0..n {
        zp[k] = z[k] + step;
        potential_gradient(model, ws, &zp, &mut gp);
        zp[k] = z[k] - step;
        potential_gradient(model, ws, &zp, &mut gm);
        zp[k] = z[k];
        for r in 0..n {
            h[(r, k)] = (gp[r] - gm[r]) / (2.0 * step);
        }
    }
    (&h + h.transpose()) * 0.5
}

/// Static equilibrium at joint angles `alpha` (rad), starting from `q = 0`.
pub fn equilibrium(model: &Model, ws: &mut Workspace, alpha: &[f64]) -> crate::Result<Statics> {
    let z0 = model.pack(alpha, &[]);
    equilibrium_from(model, ws, &z0)
}

/// Static equilibrium at the joint angles of `z_start`, Newton from its `q`.
pub fn equilibrium_from(
    model: &Model,
    ws: &mut Workspace,
    z_start: &[f64],
) -> crate::Result<Statics> {
    let n = model.ndof;
    let qidx: Vec<usize> = (0..n).filter(|&k| !model.is_joint(k)).collect();
    let mut z = z_start.to_vec();
    let mut grad = vec![0.0; n];
    let nq = qidx.len();
    let scale = model.characteristic_energy() / model.total_length();
    let mut iterations = 0;
    let mut residual = 0.0;
    if nq > 0 {
        for it in 0..50 {
            iterations = it + 1;
            potential_gradient(model, ws, &z, &mut grad);
            residual = qidx.iter().map(|&k| grad[k].abs()).fold(0.0, f64::max);
            let hess = potential_hessian(model, ws, &z);
            let hq = DMatrix::from_fn(nq, nq, |a, b| hess[(qidx[a], qidx[b])]);
            let rq = DVector::from_fn(nq, |a, _| -grad[qidx[a]]);
            let dq = match hq.clone().cholesky() {
                Some(ch) => ch.solve(&rq),
                None => hq.lu().solve(&rq).ok_or_else(|| {
                    crate::Error::Numerical(format!(
                        "statics at alpha = {:?}: singular stiffness (buckling?)",
                        model.alphas(&z)
                    ))
                })?,
            };
            let mut dmax: f64 = 0.0;
            for (a, &k) in qidx.iter().enumerate() {
                z[k] += dq[a];
                dmax = dmax.max(dq[a].abs());
            }
            if !dmax.is_finite() {
                return Err(crate::Error::Numerical(format!(
                    "statics at alpha = {:?} diverged",
                    model.alphas(z_start)
                )));
            }
            if dmax < 1e-13 * (1.0 + model.total_length()) || residual < 1e-12 * scale {
                break;
            }
        }
    }
    potential_gradient(model, ws, &z, &mut grad);
    if nq > 0 {
        residual = qidx.iter().map(|&k| grad[k].abs()).fold(0.0, f64::max);
    }
    let torques = model.links.iter().map(|l| grad[l.offset]).collect();
    Ok(Statics {
        z,
        torques,
        iterations,
        residual,
    })
}
