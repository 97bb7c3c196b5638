//! Equations of motion (model.md section 4, paper eq. 13-14):
//!
//! ```text
//! M(z) z'' + h(z, z') + D z' + K z + g(z) = Q,   Q_alpha_i = tau_i,  Q_q = 0
//! ```
//!
//! The boom is treated as a system of particles `P` (the Gauss points of each
//! link's distributed mass with weights `rho_i l_i w_k`, plus the point
//! masses): with the point velocity `R' = J_P z'` and the convective
//! acceleration `c_P = J_P' z'`,
//!
//! ```text
//! M = sum_P m_P J_P^T J_P,  h = sum_P m_P J_P^T c_P,  g = sum_P m_P g J_P^T e_Y
//! ```
//!
//! which is Lagrange's equations for `T = 1/2 sum_P m_P |R_P'|^2` and
//! `U_g = sum_P m_P g Y_P` exactly (the quadrature is the only approximation,
//! and it is the same in `T`, `U` and the equations, so energy is conserved to
//! the integrator's accuracy).
//!
//! ## Link level
//! A point of link `i` is `R = o + A(theta) r`, `r = [x + u, v]`,
//! `u = -1/2 q^T G(x) q`, `v = phi(x)^T q` (model.md section 3). In the link
//! frame `R' = A L_P [A^T o'; theta'; q']` with
//! `L_P = [I_2 | B r | dr/dq]`, `B` the 90-degree rotation and
//! `dr/dq = [-(G q)^T; phi^T]`. The point sums collapse into the
//! `(3 + m)`-square link matrix `Ml = sum w L^T L` and the link force
//! vectors, whose entries are polynomials in `q, q'` with the precomputed
//! modal integrals of [`LinkIntegrals`] (`s0, sx, sxx, sphi, sxphi, spp, sg,
//! sxg, t3` and `t4` in its pair forms `t4g, t4h`). Writing `a = sg q`, `X = sxg q`, `K_ab = t3_abc q_c`
//! (`= sum w phi_a (G q)_b`), `H_ab = t4_abcd q_c q_d` (`= sum w (Gq)_a
//! (Gq)_b`), and `K2, H2, a', X'` for the same with one `q` replaced by `q'`:
//!
//! ```text
//! Ml_00 = Ml_11 = s0,  Ml_01 = 0,   Ml_02 = -sphi.q,  Ml_12 = sx - 1/2 q.a
//! Ml_22 = q.spp q + sxx - q.X + 1/4 q^T H q
//! Ml_0,a = -a_a,  Ml_1,a = sphi_a,  Ml_2,a = (K^T q)_a + sxphi_a - 1/2 (K q)_a
//! Ml_a,b = H_ab + spp_ab
//! ```
//!
//! With the link-frame origin acceleration `A^T c_o` and `theta'`, the local
//! point acceleration terms are `A^T c_o - r theta'^2 + w_P`,
//! `w_P = [-2 theta' phi.q' - q'^T G q',  -2 theta' q^T G q']`, so
//! `fh = Ml_{0,1 rows}^T A^T c_o - theta'^2 sum w L^T r + sum w L^T w_P`:
//!
//! ```text
//! sum w L^T r   = [sx - 1/2 q.a,  sphi.q,  0,  -X + 1/2 H q + spp q]
//! sum w L^T w_P = [-2 theta' sphi.q' - q'.a',  -2 theta' q.a',
//!                  2 theta' q.spp q' + q^T K2 q' - 2 theta' q.X' + theta' q^T H2 q,
//!                  2 theta' K^T q' + H2 q' - 2 theta' K q']
//! fg = g Ml_{0,1 rows}^T A^T e_Y
//! ```
//!
//! These are the point sums regrouped (same quadrature, same equations, to
//! round-off), at `O(m^4)` per link instead of `O((10 + 4m) m^2)`. With
//! linear and paper kinematics `G = 0` and the `a, X, K, H` terms vanish.
//!
//! ## Chain level
//! The frame Jacobians follow the chain recursively:
//!
//! ```text
//! J_theta,i+1 = J_theta,i + e_alpha,i+1 + phi'(l)^T E_q,i
//! J_o,i+1     = J_o,i + A_i (B r_i(l) J_theta,i + dr_i/dq(l) E_q,i)
//! c_o,i+1     = c_o,i + A_i (-r_i(l) theta_i'^2 + 2 B r_i'(l) theta_i' - [q'^T G(l) q', 0])
//! ```
//! (`theta_i` is linear in `z`, so its convective acceleration is zero.)
//! Every column `k` of `[J_o; J_theta]` beyond the link that owns it is
//! therefore a planar twist `S_k = (v_k, w_k)`, constant along the chain:
//! `J_o,i[k] = v_k + w_k B o_i` (`o_i` measured from the base), with
//! `S = (-B o_i, 1)` for the joint `alpha_i` and
//! `S = (A_i dr_i/dq_a(l) - phi_a'(l) B o_i+1, phi_a'(l))` for `q_ia`
//! (zero with paper kinematics, whose tip does not move with `q`). With
//! `v_o = v + w B o`, the rigid rows of link `i`,
//! `[[s0, 0, b_0], [0, s0, b_1], [b_0, b_1, Ml_22]]` on `(v_o, w)`
//! (`b = A [Ml_02, Ml_12]`), are the planar inertia about the base
//!
//! ```text
//! I_i = [[s0, 0, c_x], [0, s0, c_y], [c_x, c_y, J]],  c = s0 B o + b,
//! J = s0 |o|^2 + 2 b . B o + Ml_22
//! ```
//!
//! and the link's velocity and gravity forces are wrenches about the base
//! (force `f` at `o` and moment `m` about it become `(f, m + B o . f)`).
//! With the composite `I^c_i = sum_{j >= i} I_j` and `W^c_i` (wrenches) of a
//! backward pass (the composite-rigid-body algorithm in the world frame,
//! as Featherstone's and Pinocchio's):
//!
//! ```text
//! M[k, alpha_i] = S_k . I^c_i S_alpha_i                        (k <= alpha_i)
//! M[k, q_ia]    = S_k . (I^c_i+1 S_q_ia + F_ia)                (k < q_i1)
//! M[q_ib, q_ia] = Ml_ab + S_q_ib . I^c_i+1 S_q_ia
//! h_alpha_i = S_alpha_i . W^c_i,   h_q_ia = c_o . e_a + d_a + S_q_ia . W^c_i+1
//! ```
//!
//! with the own-link coupling `F_ia = (e_a, Ml_2a + B o_i . e_a)`,
//! `e_a = A [Ml_0a, Ml_1a]` (and gravity as `h`). Only the lower half is
//! formed, row by row, then mirrored. Cost: `O(n m^4)` for the link terms
//! plus `3 N^2 / 2` multiply-adds for `M` (`N` coordinates), `O(N)` for
//! the forces, then the `N^3 / 6` of the Cholesky factorisation in
//! [`solve_accelerations`]. (The earlier form added each link's
//! `J_i^T Ml J_i` on the rows and columns `0..=alpha_i`, about
//! `N^3 / (2 (1 + m))` multiply-adds: on the default boom, 5 links of 2
//! modes, 15.0k instructions an evaluation against 10.3k.)

// The tensor contractions and Jacobian blocks index several parallel arrays
// with the same mode / coordinate index; explicit index loops read as the
// equations above.
#![allow(clippy::needless_range_loop)]

use super::kinematics::{local_position, rotate};
use super::linalg::{cholesky_in_place, cholesky_solve};
use super::shapes::MAX_MODES;
use super::{LinkIntegrals, LinkModel, Model, Workspace};
use crate::config::BeamKinematics;

const W: usize = 3 + MAX_MODES;
/// Row stride of the `m x m` blocks of [`LinkIntegrals`].
const S: usize = MAX_MODES;
/// Index pairs `a <= b` of `MAX_MODES` modes.
const NP: usize = MAX_MODES * (MAX_MODES + 1) / 2;

/// Which parts of the equations [`evaluate`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parts {
    /// Mass matrix, velocity terms and gravity.
    All,
    /// Gravity force only (statics): `ws.grav`.
    Gravity,
}

/// Link matrix `Ml` (full, symmetric, `W x W` with the first `3 + m` rows
/// and columns used) and the velocity part of the link force,
/// `d = -theta'^2 sum w L^T r + sum w L^T w_P` (module doc).
#[inline(always)]
fn link_terms<const M: usize>(
    li: &LinkIntegrals,
    q: &[f64],
    qd: &[f64],
    thd: f64,
    ml: &mut [f64; W * W],
    d: &mut [f64; W],
) {
    let m = M;
    let (q, qd) = (&q[..M], &qd[..M]);
    let mut phiq = 0.0;
    let mut phiqd = 0.0;
    let mut pq = [0.0; S];
    let mut pqd = [0.0; S];
    for a in 0..m {
        phiq += li.sphi[a] * q[a];
        phiqd += li.sphi[a] * qd[a];
        let (mut x, mut y) = (0.0, 0.0);
        for b in 0..m {
            x += li.spp[a * S + b] * q[b];
            y += li.spp[a * S + b] * qd[b];
        }
        pq[a] = x;
        pqd[a] = y;
    }
    let qpq: f64 = (0..m).map(|a| q[a] * pq[a]).sum();
    let qpqd: f64 = (0..m).map(|a| q[a] * pqd[a]).sum();
    // Foreshortening terms (zero with linear / paper kinematics).
    let mut av = [0.0; S];
    let mut xv = [0.0; S];
    let mut kq = [0.0; S];
    let mut ktq = [0.0; S];
    let mut kqd = [0.0; S];
    let mut ktqd = [0.0; S];
    let mut hq = [0.0; S];
    let mut h2qd = [0.0; S];
    let mut hm = [0.0; S * S];
    let (mut qa, mut qad, mut qdad, mut qx, mut qxd) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut qhq, mut qh2q, mut qk2qd) = (0.0, 0.0, 0.0);
    if li.foreshortening {
        for a in 0..m {
            let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
            for b in 0..m {
                let g = li.sg[a * S + b];
                let gx = li.sxg[a * S + b];
                s1 += g * q[b];
                s2 += g * qd[b];
                s3 += gx * q[b];
                s4 += gx * qd[b];
            }
            av[a] = s1;
            xv[a] = s3;
            qa += q[a] * s1;
            qad += q[a] * s2;
            qdad += qd[a] * s2;
            qx += q[a] * s3;
            qxd += q[a] * s4;
        }
        let t3 = &li.t3[..m * m * m];
        for a in 0..m {
            for b in 0..m {
                let t = &t3[(a * m + b) * m..(a * m + b + 1) * m];
                let (mut k, mut k2) = (0.0, 0.0);
                for c in 0..m {
                    k += t[c] * q[c];
                    k2 += t[c] * qd[c];
                }
                kq[a] += k * q[b];
                kqd[a] += k * qd[b];
                ktq[b] += k * q[a];
                ktqd[b] += k * qd[a];
                qk2qd += q[a] * k2 * qd[b];
            }
        }
        // The t4 terms over index pairs a <= b (LinkIntegrals): with
        // Q = q q^T and Qd = q' q'^T,
        //   H = t4h Q = sum w (Gq)(Gq)^T,
        //   J = t4g Q = sum w G (q^T G q),  Kd = t4g Qd = sum w G (q'^T G q'),
        // and then H q = J q, q^T H2 q = q^T J q', H2 q' = Kd q
        // (H2 = sum w (Gq)(Gq')^T).
        let np = M * (M + 1) / 2;
        let (t4h, t4g) = (&li.t4h[..np * np], &li.t4g[..np * np]);
        let mut qq = [0.0; NP];
        let mut qqd = [0.0; NP];
        let mut p = 0;
        for a in 0..m {
            for b in a..m {
                qq[p] = q[a] * q[b];
                qqd[p] = qd[a] * qd[b];
                p += 1;
            }
        }
        let (qq, qqd) = (&qq[..np], &qqd[..np]);
        let mut jm = [0.0; S * S];
        let mut km = [0.0; S * S];
        let mut p = 0;
        for a in 0..m {
            for b in a..m {
                let rh = &t4h[p * np..(p + 1) * np];
                let rg = &t4g[p * np..(p + 1) * np];
                let (mut h, mut j, mut k) = (0.0, 0.0, 0.0);
                for ((&th, &tg), (&x, &xd)) in rh.iter().zip(rg).zip(qq.iter().zip(qqd)) {
                    h += th * x;
                    j += tg * x;
                    k += tg * xd;
                }
                hm[a * S + b] = h;
                hm[b * S + a] = h;
                jm[a * S + b] = j;
                jm[b * S + a] = j;
                km[a * S + b] = k;
                km[b * S + a] = k;
                p += 1;
            }
        }
        for a in 0..m {
            let (mut jq, mut jqd, mut kq2) = (0.0, 0.0, 0.0);
            for c in 0..m {
                jq += jm[a * S + c] * q[c];
                jqd += jm[a * S + c] * qd[c];
                kq2 += km[a * S + c] * q[c];
            }
            hq[a] = jq;
            h2qd[a] = kq2;
            qhq += q[a] * jq;
            qh2q += q[a] * jqd;
        }
    }
    let nw = 3 + m;
    let m02 = -phiq;
    let m12 = li.sx - 0.5 * qa;
    ml[0] = li.s0;
    ml[1] = 0.0;
    ml[2] = m02;
    ml[W + 1] = li.s0;
    ml[W + 2] = m12;
    ml[2 * W + 2] = qpq + li.sxx - qx + 0.25 * qhq;
    for a in 0..m {
        ml[3 + a] = -av[a];
        ml[W + 3 + a] = li.sphi[a];
        ml[2 * W + 3 + a] = ktq[a] + li.sxphi[a] - 0.5 * kq[a];
        for b in a..m {
            ml[(3 + a) * W + 3 + b] = hm[a * S + b] + li.spp[a * S + b];
        }
    }
    for a in 1..nw {
        for b in 0..a {
            ml[a * W + b] = ml[b * W + a];
        }
    }
    let th2 = thd * thd;
    d[0] = -th2 * m12 - 2.0 * thd * phiqd - qdad;
    d[1] = -th2 * phiq - 2.0 * thd * qad;
    d[2] = 2.0 * thd * qpqd + qk2qd - 2.0 * thd * qxd + thd * qh2q;
    for b in 0..m {
        d[3 + b] = -th2 * (-xv[b] + 0.5 * hq[b] + pq[b]) + 2.0 * thd * (ktqd[b] - kqd[b]) + h2qd[b];
    }
}

/// The running state of [`assemble`]'s forward pass (module doc, "Chain
/// level"): the column twists `(v_x, v_y, w)` and the own-link parts
/// of the column wrenches `(f_x, f_y, m)` (one entry per coordinate), the
/// outputs, the per-link rigid inertias and wrenches for the backward pass,
/// and the frame's absolute angle `theta`, its rate, the origin `o` (m,
/// from the base) and its convective acceleration `c_o`.
struct Chain<'a> {
    nd: usize,
    twist: &'a mut [[f64; 3]],
    own: &'a mut [[f64; 3]],
    mass: &'a mut [f64],
    h: &'a mut [f64],
    grav: &'a mut [f64],
    links: &'a mut [[f64; LINK_SUMS]],
    theta: f64,
    thd: f64,
    o: [f64; 2],
    c_o: [f64; 2],
}

/// Per-link entries of [`Workspace::links`]: the rigid inertia about the
/// base `[s0, c_x, c_y, J]` (kg, kg m, kg m, kg m^2), the velocity wrench
/// `[f_x, f_y, m]` and the gravity wrench `[f_x, f_y, m]` (N, N, N m about
/// the base).
pub(crate) const LINK_SUMS: usize = 10;

/// `S . F` of a twist `(v_x, v_y, w)` and a wrench `(f_x, f_y, m)`.
#[inline(always)]
fn dot3(v: [f64; 3], f: [f64; 3]) -> f64 {
    v[0] * f[0] + v[1] * f[1] + v[2] * f[2]
}

/// The wrench `I S` of the planar inertia `I = [s0, c_x, c_y, J]` (about
/// the base) moving with the twist `S = (v_x, v_y, w)`:
/// `[s0 v_x + c_x w, s0 v_y + c_y w, c_x v_x + c_y v_y + J w]`.
#[inline(always)]
fn inertia_times(i: &[f64; 4], s: [f64; 3]) -> [f64; 3] {
    [
        i[0] * s[0] + i[1] * s[2],
        i[0] * s[1] + i[2] * s[2],
        i[1] * s[0] + i[2] * s[1] + i[3] * s[2],
    ]
}

/// One link of [`assemble`]'s forward pass, `M = l.modes`, link number
/// `li`: its twists, own-link terms and rigid inertia and wrenches stored,
/// and the recursion carried to the next joint.
#[inline]
fn link_step<const M: usize>(
    ch: &mut Chain<'_>,
    l: &LinkModel,
    link: usize,
    g: f64,
    paper: bool,
    z: &[f64],
    zd: Option<&[f64]>,
) {
    let nd = ch.nd;
    let (mut theta, mut thd, mut c_o, o) = (ch.theta, ch.thd, ch.c_o, ch.o);
    let mut ml = [0.0f64; W * W];
    let mut dv = [0.0f64; W];
    let m = M;
    let off = l.offset;
    let c3 = off + 1;
    let ci = c3 + m;
    theta += z[off];
    let (s, c) = theta.sin_cos();
    let q = &z[c3..ci];
    let li = &l.integrals;
    // p = B o: a twist (v, w) moves the point o with v + w p.
    let p = [-o[1], o[0]];
    // The joint's own twist: rotation about o.
    ch.twist[off] = [-p[0], -p[1], 1.0];
    // b = A [Ml_02, Ml_12] and e_a = A [Ml_0a, Ml_1a]: Ml's first two
    // rows in the world frame.
    let b;
    let mut e = [[0.0f64; 2]; MAX_MODES];
    let mut sums = [0.0f64; LINK_SUMS];
    if let Some(zd) = zd {
        let qd = &zd[c3..ci];
        thd += zd[off];
        link_terms::<M>(li, q, qd, thd, &mut ml, &mut dv);
        b = rotate(c, s, [ml[2], ml[W + 2]]);
        for (a, ea) in e.iter_mut().enumerate().take(m) {
            *ea = rotate(c, s, [ml[3 + a], ml[W + 3 + a]]);
        }
        // Rigid inertia about the base: with v_o = v + w p,
        // s0 |v_o|^2 + 2 w b.v_o + Ml_22 w^2 = v^T I v (module doc).
        let bp = b[0] * p[0] + b[1] * p[1];
        sums[0] = li.s0;
        sums[1] = li.s0 * p[0] + b[0];
        sums[2] = li.s0 * p[1] + b[1];
        sums[3] = li.s0 * (p[0] * p[0] + p[1] * p[1]) + 2.0 * bp + ml[2 * W + 2];
        // Velocity wrench: force Ml_{01}^T A^T c_o + A d_01 at o, moment
        // c_o . b + d_2 about o, then about the base.
        let dw = rotate(c, s, [dv[0], dv[1]]);
        let hw = [li.s0 * c_o[0] + dw[0], li.s0 * c_o[1] + dw[1]];
        sums[4] = hw[0];
        sums[5] = hw[1];
        sums[6] = c_o[0] * b[0] + c_o[1] * b[1] + dv[2] + p[0] * hw[0] + p[1] * hw[1];
        // Own modal columns: the coupling wrench (e_a, Ml_2a) at o about
        // the base, the velocity term, and the Ml_ab block (lower half).
        for a in 0..m {
            let k = c3 + a;
            ch.own[k] = [
                e[a][0],
                e[a][1],
                ml[2 * W + 3 + a] + p[0] * e[a][0] + p[1] * e[a][1],
            ];
            ch.h[k] = c_o[0] * e[a][0] + c_o[1] * e[a][1] + dv[3 + a];
            let row = &mut ch.mass[k * nd + c3..k * nd + k + 1];
            for (bb, v) in row.iter_mut().enumerate() {
                *v = ml[(3 + bb) * W + 3 + a];
            }
        }
    } else {
        let mut qa = 0.0;
        let mut phiq = 0.0;
        for a in 0..m {
            let mut av = 0.0;
            if li.foreshortening {
                for bb in 0..m {
                    av += li.sg[a * S + bb] * q[bb];
                }
            }
            qa += q[a] * av;
            phiq += li.sphi[a] * q[a];
            e[a] = rotate(c, s, [-av, li.sphi[a]]);
        }
        b = rotate(c, s, [-phiq, li.sx - 0.5 * qa]);
    }
    // Gravity wrench: force (0, g s0) at o, moment g b_1 about o.
    sums[8] = g * li.s0;
    sums[9] = g * b[1] + p[1] * sums[8];
    for a in 0..m {
        ch.grav[c3 + a] = g * e[a][1];
    }
    ch.links[link] = sums;
    // Propagate to the next joint.
    let (rt, gqt) = if paper {
        ([l.length, 0.0], [0.0; MAX_MODES])
    } else {
        local_position(&l.tip, q, M)
    };
    if let Some(zd) = zd {
        let qd = &zd[c3..ci];
        let mut rd = [0.0f64; 2];
        let mut qgq = 0.0;
        if !paper {
            for a in 0..m {
                rd[0] -= gqt[a] * qd[a];
                rd[1] += l.tip.phi[a] * qd[a];
                if li.foreshortening {
                    let mut t = 0.0;
                    for bb in 0..m {
                        t += l.tip.g[a * MAX_MODES + bb] * qd[bb];
                    }
                    qgq += t * qd[a];
                }
            }
        }
        let acl = [
            -rt[0] * thd * thd - 2.0 * rd[1] * thd - qgq,
            -rt[1] * thd * thd + 2.0 * rd[0] * thd,
        ];
        let acw = rotate(c, s, acl);
        c_o = [c_o[0] + acw[0], c_o[1] + acw[1]];
        if !paper {
            for a in 0..m {
                thd += l.tip_slope[a] * qd[a];
            }
        }
    }
    let rw = rotate(c, s, rt);
    let on = [o[0] + rw[0], o[1] + rw[1]];
    // The modal columns' twists: the tip moves with A dr/dq(l) and turns
    // with phi'(l), so v = A dr/dq(l) - phi'(l) B o_next.
    let pn = [-on[1], on[0]];
    for a in 0..m {
        let k = c3 + a;
        if paper {
            ch.twist[k] = [0.0; 3];
        } else {
            let col = rotate(c, s, [-gqt[a], l.tip.phi[a]]);
            let w = l.tip_slope[a];
            ch.twist[k] = [col[0] - w * pn[0], col[1] - w * pn[1], w];
            theta += w * q[a];
        }
    }
    ch.theta = theta;
    ch.thd = thd;
    ch.o = on;
    ch.c_o = c_o;
}

/// Fill `ws.mass` (`M(z)`), `ws.h` (`h(z, z')`) and `ws.grav` (`dU_g/dz`);
/// with [`Parts::Gravity`] only `ws.grav` (and `zd` is not read).
/// Elastic and damping forces are added by [`elastic_damping_force`].
pub fn evaluate(model: &Model, ws: &mut Workspace, z: &[f64], zd: &[f64], parts: Parts) {
    assemble(model, ws, z, (parts == Parts::All).then_some(zd));
}

/// [`evaluate`]: `zd = None` for gravity only. A forward pass over the
/// links ([`link_step`]) and a backward pass that accumulates the composite
/// inertias and wrenches (module doc, "Chain level").
fn assemble(model: &Model, ws: &mut Workspace, z: &[f64], zd: Option<&[f64]>) {
    let nd = model.ndof;
    let all = zd.is_some();
    let g = model.gravity;
    let paper = model.kinematics == BeamKinematics::Paper;
    let mut ch = Chain {
        nd,
        twist: &mut ws.twist,
        own: &mut ws.own,
        mass: &mut ws.mass,
        h: &mut ws.h,
        grav: &mut ws.grav,
        links: &mut ws.links,
        theta: 0.0,
        thd: 0.0,
        o: [0.0; 2],
        c_o: [0.0; 2],
    };
    for (i, l) in model.links.iter().enumerate() {
        // One copy of the link step per mode count: its mode loops have
        // constant trip counts (unrolled, no bounds checks), the arithmetic
        // and its order the same in every copy.
        match l.modes {
            0 => link_step::<0>(&mut ch, l, i, g, paper, z, zd),
            1 => link_step::<1>(&mut ch, l, i, g, paper, z, zd),
            2 => link_step::<2>(&mut ch, l, i, g, paper, z, zd),
            3 => link_step::<3>(&mut ch, l, i, g, paper, z, zd),
            4 => link_step::<4>(&mut ch, l, i, g, paper, z, zd),
            5 => link_step::<5>(&mut ch, l, i, g, paper, z, zd),
            6 => link_step::<6>(&mut ch, l, i, g, paper, z, zd),
            m => unreachable!("{m} modes: at most MAX_MODES (model validation)"),
        }
    }
    let Chain {
        twist,
        own,
        mass,
        h,
        grav,
        links,
        ..
    } = ch;
    let twist = &*twist;
    // Backward pass: composite inertia `ic` and wrenches `whc`, `wgc` of
    // the links after the current one.
    let mut ic = [0.0f64; 4];
    let mut whc = [0.0f64; 3];
    let mut wgc = [0.0f64; 3];
    // Row `k` of M's lower half: `S_j . f` for the columns `j < c3`, and
    // `S_j . fq` (added to the stored own-link block) for `c3 <= j <= k`.
    let row_dots = |mass: &mut [f64], k: usize, c3: usize, f: [f64; 3], fq: [f64; 3]| {
        let row = &mut mass[k * nd..k * nd + k + 1];
        let (head, block) = row.split_at_mut(c3);
        for (v, &s) in head.iter_mut().zip(twist) {
            *v = dot3(s, f);
        }
        for (v, &s) in block.iter_mut().zip(&twist[c3..]) {
            *v += dot3(s, fq);
        }
    };
    for (i, l) in model.links.iter().enumerate().rev() {
        let off = l.offset;
        let c3 = off + 1;
        for k in c3..c3 + l.modes {
            let sk = twist[k];
            grav[k] += dot3(sk, wgc);
            if all {
                h[k] += dot3(sk, whc);
                let gk = inertia_times(&ic, sk);
                let fo = own[k];
                let fk = [gk[0] + fo[0], gk[1] + fo[1], gk[2] + fo[2]];
                row_dots(mass, k, c3, fk, gk);
            }
        }
        let sums = &links[i];
        for (c, v) in ic.iter_mut().zip(&sums[0..4]) {
            *c += v;
        }
        for (c, v) in whc.iter_mut().zip(&sums[4..7]) {
            *c += v;
        }
        for (c, v) in wgc.iter_mut().zip(&sums[7..10]) {
            *c += v;
        }
        let sa = twist[off];
        grav[off] = dot3(sa, wgc);
        if all {
            h[off] = dot3(sa, whc);
            let fa = inertia_times(&ic, sa);
            row_dots(mass, off, off + 1, fa, fa);
        }
    }
    if all {
        // The upper half from the lower.
        for r in 0..nd {
            let (top, bottom) = mass.split_at_mut((r + 1) * nd);
            let upper = &mut top[r * nd + r + 1..];
            for (u, row) in upper.iter_mut().zip(bottom.chunks_exact(nd)) {
                *u = row[r];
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
    for (i, l) in model.links.iter().enumerate() {
        ws.rhs[l.offset] += tau[i];
        for p in 0..l.modes {
            let k = l.offset + 1 + p;
            ws.rhs[k] -= l.stiffness[p] * z[k] + l.damping[p] * zd[k];
        }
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

/// Energies `(T, U_elastic, U_gravity)` in J at `(z, z')`; `T = 1/2 z'^T M z'`
/// ([`kinetic_energy_of`], without assembling `M`; `ws` is not touched).
pub fn energies(model: &Model, _ws: &mut Workspace, z: &[f64], zd: &[f64]) -> (f64, f64, f64) {
    (
        kinetic_energy_of(model, z, zd),
        elastic_energy(model, z),
        gravity_energy(model, z),
    )
}

/// `T = 1/2 z'^T M(z) z'` (J) link by link: with the link-frame velocity
/// coordinates `u = [A^T o'; theta'; q']` (module doc, `R' = A L_P u`),
/// `T = 1/2 sum_links u^T Ml u`, the same quadrature as `M`. The origin
/// velocity follows the chain as its Jacobian does in [`assemble`],
/// `o'_i+1 = o'_i + A_i (B r_i(l) theta_i' + dr_i/dq(l) q_i')`: `O(n m^4)`
/// instead of the `O(n N^2)` of the assembly and the product.
pub fn kinetic_energy_of(model: &Model, z: &[f64], zd: &[f64]) -> f64 {
    let paper = model.kinematics == BeamKinematics::Paper;
    let (mut theta, mut thd) = (0.0, 0.0);
    let mut od = [0.0f64; 2];
    let mut t = 0.0;
    for l in &model.links {
        t += match l.modes {
            0 => link_kinetic::<0>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            1 => link_kinetic::<1>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            2 => link_kinetic::<2>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            3 => link_kinetic::<3>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            4 => link_kinetic::<4>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            5 => link_kinetic::<5>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            6 => link_kinetic::<6>(l, paper, z, zd, &mut theta, &mut thd, &mut od),
            m => unreachable!("{m} modes: at most MAX_MODES (model validation)"),
        };
    }
    t
}

/// One link of [`kinetic_energy_of`]: its `1/2 u^T Ml u`, and the frame
/// angle, its rate and the origin velocity carried to the next joint.
#[inline]
fn link_kinetic<const M: usize>(
    l: &LinkModel,
    paper: bool,
    z: &[f64],
    zd: &[f64],
    theta: &mut f64,
    thd: &mut f64,
    od: &mut [f64; 2],
) -> f64 {
    let off = l.offset;
    let (c3, ci) = (off + 1, off + 1 + M);
    *theta += z[off];
    *thd += zd[off];
    let (s, c) = theta.sin_cos();
    let (q, qd) = (&z[c3..ci], &zd[c3..ci]);
    let mut ml = [0.0f64; W * W];
    let mut dv = [0.0f64; W];
    link_terms::<M>(&l.integrals, q, qd, *thd, &mut ml, &mut dv);
    let mut u = [0.0f64; W];
    // A^T o'
    u[0] = c * od[0] + s * od[1];
    u[1] = -s * od[0] + c * od[1];
    u[2] = *thd;
    u[3..3 + M].copy_from_slice(qd);
    let nw = 3 + M;
    let mut e = 0.0;
    for a in 0..nw {
        let mut r = 0.0;
        for b in 0..nw {
            r += ml[a * W + b] * u[b];
        }
        e += u[a] * r;
    }
    // the next frame's origin velocity: o' + A (B rt theta' + dr/dq(l) q')
    let (rt, gqt) = if paper {
        ([l.length, 0.0], [0.0; MAX_MODES])
    } else {
        local_position(&l.tip, q, M)
    };
    let mut vl = [-rt[1] * *thd, rt[0] * *thd];
    if !paper {
        for a in 0..M {
            vl[0] -= gqt[a] * qd[a];
            vl[1] += l.tip.phi[a] * qd[a];
            *theta += l.tip_slope[a] * q[a];
            *thd += l.tip_slope[a] * qd[a];
        }
    }
    let vw = rotate(c, s, vl);
    od[0] += vw[0];
    od[1] += vw[1];
    0.5 * e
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
/// Per link `sum_P m_P Y_P = s0 o_Y + [A(theta) sum_P m_P r_P]_Y` with
/// `sum_P m_P r_P = [sx - 1/2 q^T sg q, sphi^T q]` ([`LinkIntegrals`]).
pub fn gravity_energy(model: &Model, z: &[f64]) -> f64 {
    let paper = model.kinematics == BeamKinematics::Paper;
    let mut oy = model.base[1];
    let mut theta = 0.0;
    let mut u = 0.0;
    for l in &model.links {
        let m = l.modes;
        let q = &z[l.offset + 1..l.offset + 1 + m];
        let li = &l.integrals;
        theta += z[l.offset];
        let (s, c) = theta.sin_cos();
        let mut qa = 0.0;
        let mut phiq = 0.0;
        for a in 0..m {
            if li.foreshortening {
                for b in 0..m {
                    qa += q[a] * li.sg[a * S + b] * q[b];
                }
            }
            phiq += li.sphi[a] * q[a];
        }
        u += model.gravity * (li.s0 * oy + s * (li.sx - 0.5 * qa) + c * phiq);
        let rt = if paper {
            [l.length, 0.0]
        } else {
            local_position(&l.tip, q, m).0
        };
        oy += rotate(c, s, rt)[1];
        if !paper {
            for a in 0..m {
                theta += l.tip_slope[a] * q[a];
            }
        }
    }
    u
}

/// Gradient of the potential `dU/dz = g(z) + K q` into `out` (length ndof).
pub fn potential_gradient(model: &Model, ws: &mut Workspace, z: &[f64], out: &mut [f64]) {
    assemble(model, ws, z, None);
    out.copy_from_slice(&ws.grav);
    for l in &model.links {
        for p in 0..l.modes {
            let k = l.offset + 1 + p;
            out[k] += l.stiffness[p] * z[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoomSpec;

    /// The straightforward per-point assembly (sums over every mass point of
    /// `L_P^T L_P`, `L_P^T a_P` and `L_P^T g_P` in the link frame, mapped
    /// through the full local link Jacobian): the reference for the
    /// modal-integral evaluation.
    fn reference_evaluate(model: &Model, ws: &mut Workspace, z: &[f64], zd: &[f64], parts: Parts) {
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

    /// Deterministic pseudo-random numbers in [-1, 1) (64-bit LCG).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// Three links with different lengths, masses, mode counts and point
    /// masses (one at the base, one inside, one at the tip).
    fn model(kin: &str, modes: [usize; 3]) -> Model {
        let mut t = format!("gravity = 9.81\nbeam_kinematics = \"{kin}\"\nbase = [0.3, 1.2]\n");
        for (i, m) in modes.iter().enumerate() {
            let l = 4.0 + 1.5 * i as f64;
            t += &format!(
                "[[links]]\nlength = {l}\nmass = {}\nei = 2e6\nmodes = {m}\ndamping_ratio = 0.03\n\
                 point_masses = [{{ x = 0.0, mass = 15.0 }}, {{ x = {}, mass = 40.0 }}, {{ x = {l}, mass = 25.0 }}]\n",
                500.0 - 90.0 * i as f64,
                0.37 * l
            );
        }
        let spec: BoomSpec = toml::from_str(&t).unwrap();
        Model::new(&spec).unwrap()
    }

    /// A chain of `modes.len()` links (lengths 3-8 m, masses 150-600 kg,
    /// point masses at the base, inside and at the tip) from `rng`.
    fn random_model(kin: &str, modes: &[usize], rng: &mut Lcg) -> Model {
        let mut t = format!("gravity = 9.81\nbeam_kinematics = \"{kin}\"\nbase = [0.3, 1.2]\n");
        for m in modes {
            let l = 5.5 + 2.5 * rng.next();
            t += &format!(
                "[[links]]\nlength = {l}\nmass = {}\nei = {}\nmodes = {m}\ndamping_ratio = 0.03\n\
                 point_masses = [{{ x = 0.0, mass = {} }}, {{ x = {}, mass = {} }}, {{ x = {l}, mass = {} }}]\n",
                375.0 + 225.0 * rng.next(),
                2e6 * (1.5 + rng.next()),
                20.0 + 10.0 * rng.next(),
                l * (0.5 + 0.4 * rng.next()),
                40.0 + 30.0 * rng.next(),
                30.0 + 20.0 * rng.next(),
            );
        }
        let spec: BoomSpec = toml::from_str(&t).unwrap();
        Model::new(&spec).unwrap()
    }

    /// The composite-inertia assembly against the per-point sums
    /// ([`reference_evaluate`]) on random chains of 1-6 links with 1-4 modes
    /// each, every kinematics, at random states: each `M[k, l]` to `1e-12`
    /// of `sqrt(M_kk M_ll)` (its own scale, so a cancellation in the
    /// base-referred twists of a distal link cannot hide behind the large
    /// entries of the base joint), `h` and `g` to `1e-12` of their largest
    /// entry.
    #[test]
    fn composite_assembly_matches_point_sums_on_random_chains() {
        let mut rng = Lcg(2024);
        for kin in ["inextensible", "linear", "paper"] {
            for n in 1..=6 {
                for _ in 0..3 {
                    let modes: Vec<usize> = (0..n)
                        .map(|_| 1 + ((rng.next() + 1.0) * 2.0) as usize % 4)
                        .collect();
                    let model = random_model(kin, &modes, &mut rng);
                    let nd = model.ndof;
                    let (mut ws, mut wr) = (Workspace::new(&model), Workspace::new(&model));
                    for _ in 0..3 {
                        let (z, zd) = random_state(&model, &mut rng);
                        evaluate(&model, &mut ws, &z, &zd, Parts::All);
                        reference_evaluate(&model, &mut wr, &z, &zd, Parts::All);
                        let what = format!("{kin} modes {modes:?}");
                        for r in 0..nd {
                            for k in 0..nd {
                                let (a, b) = (ws.mass[r * nd + k], wr.mass[r * nd + k]);
                                let scale = (wr.mass[r * nd + r] * wr.mass[k * nd + k]).sqrt();
                                assert!(
                                    (a - b).abs() <= 1e-12 * scale,
                                    "{what}: M[{r},{k}] = {a} vs {b} (scale {scale:e})"
                                );
                            }
                        }
                        for (name, a, b) in [("h", &ws.h, &wr.h), ("g", &ws.grav, &wr.grav)] {
                            let scale = max_abs(b);
                            assert!(scale > 0.0, "{what}: {name} vanishes");
                            for k in 0..nd {
                                assert!(
                                    (a[k] - b[k]).abs() <= 1e-12 * scale,
                                    "{what}: {name}[{k}] = {} vs {} (scale {scale:e})",
                                    a[k],
                                    b[k]
                                );
                            }
                        }
                        // gravity only: the same g, M and h untouched
                        let (mass, h) = (ws.mass.clone(), ws.h.clone());
                        ws.grav.fill(f64::NAN);
                        evaluate(&model, &mut ws, &z, &zd, Parts::Gravity);
                        let scale = max_abs(&wr.grav);
                        for k in 0..nd {
                            let (a, b) = (ws.grav[k], wr.grav[k]);
                            assert!((a - b).abs() <= 1e-12 * scale, "{what}: grav-only [{k}]");
                        }
                        assert!(
                            ws.mass == mass && ws.h == h,
                            "{what}: gravity only wrote M, h"
                        );
                    }
                }
            }
        }
    }

    fn max_abs(v: &[f64]) -> f64 {
        v.iter().fold(0.0, |a: f64, b| a.max(b.abs()))
    }

    /// A random state `(z, z')`: angles of order 1, deflections up to 5 %
    /// of a link, rates of order 1.
    fn random_state(model: &Model, rng: &mut Lcg) -> (Vec<f64>, Vec<f64>) {
        let nd = model.ndof;
        let z = (0..nd)
            .map(|k| {
                let r = rng.next();
                if model.is_joint(k) { 2.0 * r } else { 0.25 * r }
            })
            .collect();
        let zd = (0..nd).map(|_| 1.5 * rng.next()).collect();
        (z, zd)
    }

    /// `check(what, model, z, z')` at 4 random states ([`random_state`],
    /// from `Lcg(seed)`) of [`model`] for every kinematics and mode mix:
    /// every link with `m` modes, and links with `m`, `(m + 3) % 7` and
    /// `(m + 5) % 7`, `m = 0..=MAX_MODES`; `what` names the kinematics and
    /// the mix.
    fn at_random_states(seed: u64, mut check: impl FnMut(&str, &Model, &[f64], &[f64])) {
        let mut rng = Lcg(seed);
        for kin in ["inextensible", "linear", "paper"] {
            for m in 0..=MAX_MODES {
                for modes in [[m, m, m], [m, (m + 3) % 7, (m + 5) % 7]] {
                    let model = model(kin, modes);
                    let what = format!("{kin} modes {modes:?}");
                    for _ in 0..4 {
                        let (z, zd) = random_state(&model, &mut rng);
                        check(&what, &model, &z, &zd);
                    }
                }
            }
        }
    }

    #[test]
    fn modal_integrals_match_point_sums() {
        at_random_states(12345, |what, model, z, zd| {
            let nd = model.ndof;
            let (mut ws, mut wr) = (Workspace::new(model), Workspace::new(model));
            evaluate(model, &mut ws, z, zd, Parts::All);
            reference_evaluate(model, &mut wr, z, zd, Parts::All);
            for (name, a, b) in [
                ("M", &ws.mass, &wr.mass),
                ("h", &ws.h, &wr.h),
                ("g", &ws.grav, &wr.grav),
            ] {
                let scale = max_abs(b);
                assert!(scale > 0.0, "{what}: {name} vanishes");
                for k in 0..a.len() {
                    assert!(
                        (a[k] - b[k]).abs() <= 1e-12 * scale,
                        "{what}: {name}[{k}] = {} vs {} (scale {scale:e})",
                        a[k],
                        b[k]
                    );
                }
            }
            // gravity only
            let mut grav = ws.grav.clone();
            evaluate(model, &mut ws, z, zd, Parts::Gravity);
            std::mem::swap(&mut grav, &mut ws.grav);
            reference_evaluate(model, &mut wr, z, zd, Parts::Gravity);
            let scale = max_abs(&wr.grav);
            for k in 0..nd {
                assert!(
                    (grav[k] - wr.grav[k]).abs() <= 1e-12 * scale,
                    "{what}: grav-only [{k}]"
                );
            }
            // potential energy against the per-point sum
            let pos = crate::model::kinematics::mass_point_positions(model, z);
            let pts = model.links.iter().flat_map(|l| l.points.iter());
            let ug: f64 = pts
                .zip(&pos)
                .map(|(p, r)| p.mass * model.gravity * r[1])
                .sum();
            let ue = gravity_energy(model, z);
            let scale = model.characteristic_energy();
            assert!((ue - ug).abs() <= 1e-13 * scale, "{what}: U_g {ue} vs {ug}");
        });
    }

    /// The link-by-link kinetic energy equals `1/2 z'^T M z'` of the
    /// assembled mass matrix, every kinematics and mode mix, with a
    /// rotating base link so the origin velocities are not zero.
    #[test]
    fn kinetic_energy_matches_the_mass_matrix() {
        at_random_states(777, |what, model, z, zd| {
            let nd = model.ndof;
            let mut ws = Workspace::new(model);
            evaluate(model, &mut ws, z, zd, Parts::All);
            let mut t_ref = 0.0;
            for r in 0..nd {
                for k in 0..nd {
                    t_ref += 0.5 * zd[r] * ws.mass[r * nd + k] * zd[k];
                }
            }
            let t = kinetic_energy_of(model, z, zd);
            assert!(t_ref > 0.0);
            assert!(
                (t - t_ref).abs() <= 1e-12 * t_ref,
                "{what}: T {t} vs {t_ref}"
            );
        });
    }
}
