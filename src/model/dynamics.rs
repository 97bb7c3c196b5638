//! Equations of motion (model.md section 4, paper eq. 13-14):
//!
//! ```text
//! M(z) z'' + h(z, z') + D z' + K z + g(z) = Q,   Q_alpha_i = tau_i,  Q_q = 0
//! ```
//!
//! Computed as for a system of particles (the Gauss points of each link's
//! distributed mass with weights `rho_i l_i w_k`, plus the point masses): with
//! the point velocity `R' = J_P z'` and the convective acceleration
//! `c_P = J_P' z'`,
//!
//! ```text
//! M = sum_P m_P J_P^T J_P,  h = sum_P m_P J_P^T c_P,  g = sum_P m_P g J_P^T e_Y
//! ```
//!
//! which is Lagrange's equations for `T = 1/2 sum_P m_P |R_P'|^2` and
//! `U_g = sum_P m_P g Y_P` exactly (the quadrature is the only approximation,
//! and it is the same in `T`, `U` and the equations, so energy is conserved to
//! the integrator's accuracy). Per link, the point sums are taken in the link
//! frame (`L_P = [I_2 | B r | dr/dq]`, `B` the 90-degree rotation) into a
//! `(3 + m_i)`-square link matrix that is mapped once through the link's frame
//! Jacobian `[A^T J_o; J_theta; E_q]`. The frame Jacobians follow the chain
//! recursively:
//!
//! ```text
//! J_theta,i+1 = J_theta,i + e_alpha,i+1 + phi'(l)^T E_q,i
//! J_o,i+1     = J_o,i + A_i (B r_i(l) J_theta,i + dr_i/dq(l) E_q,i)
//! c_o,i+1     = c_o,i + A_i (-r_i(l) theta_i'^2 + 2 B r_i'(l) theta_i' - [q'^T G(l) q', 0])
//! ```
//! (`theta_i` is linear in `z`, so its convective acceleration is zero.)
//! Cost: `O(n N^2)` for the assembly (`n` links, `N` coordinates) plus the
//! `O(N^3)` Cholesky solve; for booms up to ~40 DOF the assembly dominates.

use super::boom::BeamKinematics;
use super::kinematics::{local_position, rotate};
use super::linalg::{cholesky_in_place, cholesky_solve};
use super::shapes::MAX_MODES;
use super::{Model, Workspace};

const W: usize = 3 + MAX_MODES;

/// Which parts of the equations [`evaluate`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parts {
    /// Mass matrix, velocity terms and gravity.
    All,
    /// Gravity force only (statics): `ws.grav`.
    Gravity,
}

/// Fill `ws.mass` (`M(z)`), `ws.h` (`h(z, z')`) and `ws.grav` (`dU_g/dz`).
/// Elastic and damping forces are added by [`elastic_damping_force`].
pub fn evaluate(model: &Model, ws: &mut Workspace, z: &[f64], zd: &[f64], parts: Parts) {
    let nd = model.ndof;
    let all = parts == Parts::All;
    if all {
        ws.mass.iter_mut().for_each(|v| *v = 0.0);
        ws.h.iter_mut().for_each(|v| *v = 0.0);
    }
    ws.grav.iter_mut().for_each(|v| *v = 0.0);
    let g = model.gravity;
    let paper = model.kinematics == BeamKinematics::Paper;
    // Running frame Jacobian rows jo_x, jo_y, jth (length nd each) in ws.jac[0..3nd].
    let (jrow, _) = ws.jac.split_at_mut(3 * nd);
    jrow.iter_mut().for_each(|v| *v = 0.0);
    let mut theta = 0.0;
    let mut c_o = [0.0f64; 2];
    for l in &model.links {
        let m = l.modes;
        let off = l.offset;
        let ci = off + 1 + m; // columns that can be non-zero
        // theta_i += alpha_i
        theta += z[off];
        jrow[2 * nd + off] += 1.0;
        let (c, s) = (theta.cos(), theta.sin());
        let mut thd = 0.0;
        for k in 0..ci {
            thd += jrow[2 * nd + k] * zd[k];
        }
        let q = &z[off + 1..ci];
        let qd = &zd[off + 1..ci];
        // local convective acceleration of the frame origin: A^T c_o
        let co_l = [c * c_o[0] + s * c_o[1], -s * c_o[0] + c * c_o[1]];
        // gravity in the link frame: g A^T e_Y = g [sin, cos]
        let gl = [g * s, g * c];
        // link-level accumulators: Ml (W x W, first 3+m used), fh, fg
        let mut ml = [0.0f64; W * W];
        let mut fh = [0.0f64; W];
        let mut fg = [0.0f64; W];
        for p in &l.points {
            let (r, gq) = local_position(p, q, m);
            let w = p.mass;
            // L = [e_x e_y | B r | dr/dq], dr/dq columns: (-(Gq)_a, phi_a)
            let br = [-r[1], r[0]];
            if all {
                // rdot = dr/dq qd
                let mut rd = [0.0f64; 2];
                let mut qgq = 0.0;
                for a in 0..m {
                    rd[0] -= gq[a] * qd[a];
                    rd[1] += p.phi[a] * qd[a];
                    let mut t = 0.0;
                    for b in 0..m {
                        t += p.g[a * MAX_MODES + b] * qd[b];
                    }
                    qgq += t * qd[a];
                }
                // local convective acceleration
                let ac = [
                    co_l[0] - r[0] * thd * thd - 2.0 * rd[1] * thd - qgq,
                    co_l[1] - r[1] * thd * thd + 2.0 * rd[0] * thd,
                ];
                // columns of L as 2-vectors
                let mut cols = [[0.0f64; 2]; W];
                cols[0] = [1.0, 0.0];
                cols[1] = [0.0, 1.0];
                cols[2] = br;
                for a in 0..m {
                    cols[3 + a] = [-gq[a], p.phi[a]];
                }
                let nw = 3 + m;
                for a in 0..nw {
                    let ca = cols[a];
                    fh[a] += w * (ca[0] * ac[0] + ca[1] * ac[1]);
                    fg[a] += w * (ca[0] * gl[0] + ca[1] * gl[1]);
                    for b in a..nw {
                        let cb = cols[b];
                        ml[a * W + b] += w * (ca[0] * cb[0] + ca[1] * cb[1]);
                    }
                }
            } else {
                fg[0] += w * gl[0];
                fg[1] += w * gl[1];
                fg[2] += w * (br[0] * gl[0] + br[1] * gl[1]);
                for a in 0..m {
                    fg[3 + a] += w * (-gq[a] * gl[0] + p.phi[a] * gl[1]);
                }
            }
        }
        let nw = 3 + m;
        // Local link Jacobian Jl (nw x ci): rows A^T Jo (2), Jth, E_q
        let jl = &mut ws.jl;
        for k in 0..ci {
            let (jx, jy) = (jrow[k], jrow[nd + k]);
            jl[k] = c * jx + s * jy;
            jl[nd + k] = -s * jx + c * jy;
            jl[2 * nd + k] = jrow[2 * nd + k];
        }
        for a in 0..m {
            let row = &mut jl[(3 + a) * nd..(3 + a) * nd + ci];
            row.iter_mut().for_each(|v| *v = 0.0);
            row[off + 1 + a] = 1.0;
        }
        // generalised forces: F += Jl^T f
        for k in 0..ci {
            ws.grav[k] += fg[0] * jl[k] + fg[1] * jl[nd + k] + fg[2] * jl[2 * nd + k];
            if all {
                ws.h[k] += fh[0] * jl[k] + fh[1] * jl[nd + k] + fh[2] * jl[2 * nd + k];
            }
        }
        for a in 0..m {
            ws.grav[off + 1 + a] += fg[3 + a];
            if all {
                ws.h[off + 1 + a] += fh[3 + a];
            }
        }
        if all {
            // symmetric Ml
            for a in 0..nw {
                for b in 0..a {
                    ml[a * W + b] = ml[b * W + a];
                }
            }
            // tmp = Ml Jl (nw x ci), using the sparsity of the E_q rows
            let tmp = &mut ws.tmp;
            for a in 0..nw {
                let trow = &mut tmp[a * nd..a * nd + ci];
                for (k, t) in trow.iter_mut().enumerate() {
                    *t = ml[a * W] * jl[k]
                        + ml[a * W + 1] * jl[nd + k]
                        + ml[a * W + 2] * jl[2 * nd + k];
                }
                for b in 0..m {
                    trow[off + 1 + b] += ml[a * W + 3 + b];
                }
            }
            // M[0..ci, 0..ci] += Jl^T tmp (upper triangle)
            for r in 0..ci {
                let (j0, j1, j2) = (jl[r], jl[nd + r], jl[2 * nd + r]);
                let mrow = &mut ws.mass[r * nd..r * nd + ci];
                if j0 != 0.0 || j1 != 0.0 || j2 != 0.0 {
                    for k in r..ci {
                        mrow[k] += j0 * tmp[k] + j1 * tmp[nd + k] + j2 * tmp[2 * nd + k];
                    }
                }
            }
            for a in 0..m {
                let r = off + 1 + a;
                let mrow = &mut ws.mass[r * nd..r * nd + ci];
                let trow = &tmp[(3 + a) * nd..(3 + a) * nd + ci];
                for k in r..ci {
                    mrow[k] += trow[k];
                }
            }
        }
        // Propagate to the next joint.
        let (rt, gqt) = if paper {
            ([l.length, 0.0], [0.0; MAX_MODES])
        } else {
            local_position(&l.tip, q, m)
        };
        if all {
            let mut rd = [0.0f64; 2];
            let mut qgq = 0.0;
            if !paper {
                for a in 0..m {
                    rd[0] -= gqt[a] * qd[a];
                    rd[1] += l.tip.phi[a] * qd[a];
                    let mut t = 0.0;
                    for b in 0..m {
                        t += l.tip.g[a * MAX_MODES + b] * qd[b];
                    }
                    qgq += t * qd[a];
                }
            }
            let acl = [
                -rt[0] * thd * thd - 2.0 * rd[1] * thd - qgq,
                -rt[1] * thd * thd + 2.0 * rd[0] * thd,
            ];
            let acw = rotate(c, s, acl);
            c_o = [c_o[0] + acw[0], c_o[1] + acw[1]];
        }
        // Jo += A (B rt Jth + dr/dq(l) E_q)
        let brw = rotate(c, s, [-rt[1], rt[0]]);
        for k in 0..ci {
            let jt = jrow[2 * nd + k];
            jrow[k] += brw[0] * jt;
            jrow[nd + k] += brw[1] * jt;
        }
        if !paper {
            for a in 0..m {
                let col = rotate(c, s, [-gqt[a], l.tip.phi[a]]);
                jrow[off + 1 + a] += col[0];
                jrow[nd + off + 1 + a] += col[1];
                jrow[2 * nd + off + 1 + a] += l.tip_slope[a];
                theta += l.tip_slope[a] * q[a];
            }
        }
    }
    if all {
        for r in 0..nd {
            for k in 0..r {
                ws.mass[r * nd + k] = ws.mass[k * nd + r];
            }
        }
    }
}

/// Elastic and damping force `K q + D q'` added into `out` (q rows only).
pub fn elastic_damping_force(model: &Model, z: &[f64], zd: &[f64], out: &mut [f64]) {
    for l in &model.links {
        for p in 0..l.modes {
            let k = l.offset + 1 + p;
            out[k] += l.stiffness[p] * z[k] + l.damping[p] * zd[k];
        }
    }
}

/// Forward dynamics: `z'' = M^{-1} (Q - h - g - K q - D q')` with
/// `Q_alpha = tau` (N m, one per joint) and optional extra generalised forces.
/// Call [`evaluate`] with [`Parts::All`] first (the mass matrix may be
/// modified in between, e.g. by actuator inertia). Result in `ws.zdd`.
/// Returns `false` when `M` is not positive definite.
pub fn solve_accelerations(
    model: &Model,
    ws: &mut Workspace,
    z: &[f64],
    zd: &[f64],
    tau: &[f64],
) -> bool {
    let nd = model.ndof;
    for k in 0..nd {
        ws.rhs[k] = -ws.h[k] - ws.grav[k];
    }
    for l in &model.links {
        for p in 0..l.modes {
            let k = l.offset + 1 + p;
            ws.rhs[k] -= l.stiffness[p] * z[k] + l.damping[p] * zd[k];
        }
    }
    for (i, l) in model.links.iter().enumerate() {
        ws.rhs[l.offset] += tau[i];
    }
    ws.chol.copy_from_slice(&ws.mass);
    if !cholesky_in_place(&mut ws.chol, nd) {
        return false;
    }
    ws.zdd.copy_from_slice(&ws.rhs);
    cholesky_solve(&ws.chol, nd, &mut ws.zdd);
    true
}

/// One full forward-dynamics evaluation (`evaluate` + `solve_accelerations`).
pub fn forward(model: &Model, ws: &mut Workspace, z: &[f64], zd: &[f64], tau: &[f64]) -> bool {
    evaluate(model, ws, z, zd, Parts::All);
    solve_accelerations(model, ws, z, zd, tau)
}

/// Energies `(T, U_elastic, U_gravity)` in J at `(z, z')`; `T = 1/2 z'^T M z'`.
pub fn energies(model: &Model, ws: &mut Workspace, z: &[f64], zd: &[f64]) -> (f64, f64, f64) {
    evaluate(model, ws, z, zd, Parts::All);
    let nd = model.ndof;
    let mut t = 0.0;
    for r in 0..nd {
        let mut s = 0.0;
        for k in 0..nd {
            s += ws.mass[r * nd + k] * zd[k];
        }
        t += 0.5 * zd[r] * s;
    }
    (t, elastic_energy(model, z), gravity_energy(model, z))
}

/// `U_e = 1/2 sum_i q_i^T K_i q_i` (J).
pub fn elastic_energy(model: &Model, z: &[f64]) -> f64 {
    model
        .links
        .iter()
        .map(|l| {
            (0..l.modes)
                .map(|p| 0.5 * l.stiffness[p] * z[l.offset + 1 + p].powi(2))
                .sum::<f64>()
        })
        .sum()
}

/// `U_g = sum_P m_P g Y_P` (J), deflection included (model.md section 4).
pub fn gravity_energy(model: &Model, z: &[f64]) -> f64 {
    let pos = super::kinematics::mass_point_positions(model, z);
    let mut k = 0;
    let mut u = 0.0;
    for l in &model.links {
        for p in &l.points {
            u += p.mass * model.gravity * pos[k][1];
            k += 1;
        }
    }
    u
}

/// Gradient of the potential `dU/dz = g(z) + K q` into `out` (length ndof).
pub fn potential_gradient(model: &Model, ws: &mut Workspace, z: &[f64], out: &mut [f64]) {
    let zero = vec![0.0; model.ndof];
    evaluate(model, ws, z, &zero, Parts::Gravity);
    out.copy_from_slice(&ws.grav);
    elastic_damping_force(model, z, &zero, out);
}
