//! Kinematics of the flexible chain (model.md section 3, paper eq. 1-3).
//!
//! ```text
//! R_i(x)  = o_i + A(theta_i) [x + u_i(x), v_i(x)]^T     point x on link i
//! u_i(x)  = -1/2 q_i^T G_i(x) q_i                         foreshortening
//! v_i(x)  = sum_p phi_p(x / l_i) q_ip                     deflection
//! theta_i = sum_{k<=i} alpha_k + sum_{k<i} psi_k,  psi_k = v_k'(l_k)
//! o_1 = base,  o_{i+1} = R_i(l_i),  tip = R_n(l_n)
//! ```
//! Frames: inertial `OXY` (X horizontal, Y up); link `i`'s frame at `o_i`,
//! rotated by `theta_i` (counter-clockwise). With
//! [`BeamKinematics::Linear`] `u_i = 0`; with [`BeamKinematics::Paper`] also
//! `o_{i+1} = o_i + A(theta_i) [l_i, 0]` and `psi_k = 0` (paper eq. 1).

use super::shapes::MAX_MODES;
use super::{MassPoint, Model};
use crate::config::BeamKinematics;

/// Position data of one link frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct Frame {
    /// rad, absolute orientation `theta_i`.
    pub theta: f64,
    /// m, origin `o_i` (joint `i`).
    pub o: [f64; 2],
}

/// Local position `r(x) = [x + u(x), v(x)]` of a mass point of a link with
/// modal coordinates `q` (model.md section 3), and `G q` (needed by the
/// Jacobian: `dr/dq = [-(G q)^T; phi^T]`).
#[inline]
pub fn local_position(p: &MassPoint, q: &[f64], m: usize) -> ([f64; 2], [f64; MAX_MODES]) {
    let mut gq = [0.0; MAX_MODES];
    let mut u = 0.0;
    let mut v = 0.0;
    for a in 0..m {
        let s: f64 = p.g[a * MAX_MODES..a * MAX_MODES + m]
            .iter()
            .zip(q)
            .map(|(g, qb)| g * qb)
            .sum();
        gq[a] = s;
        u -= 0.5 * s * q[a];
        v += p.phi[a] * q[a];
    }
    ([p.x + u, v], gq)
}

/// Planar rotation `A(theta) r`.
#[inline]
pub fn rotate(c: f64, s: f64, r: [f64; 2]) -> [f64; 2] {
    [c * r[0] - s * r[1], s * r[0] + c * r[1]]
}

/// Link frames for `z` (`frames.len() >= n + 1`; entry `n` holds the tip as
/// its origin and the tip tangent angle as `theta`).
pub fn frames(model: &Model, z: &[f64], frames: &mut [Frame]) {
    let mut o = model.base;
    let mut theta = 0.0;
    for (i, l) in model.links.iter().enumerate() {
        theta += z[l.offset];
        frames[i] = Frame { theta, o };
        let q = &z[l.offset + 1..l.offset + 1 + l.modes];
        let (c, s) = (theta.cos(), theta.sin());
        let r = if model.kinematics == BeamKinematics::Paper {
            [l.length, 0.0]
        } else {
            local_position(&l.tip, q, l.modes).0
        };
        let d = rotate(c, s, r);
        o = [o[0] + d[0], o[1] + d[1]];
        if model.kinematics != BeamKinematics::Paper {
            for (p, &qp) in q.iter().enumerate() {
                theta += l.tip_slope[p] * qp;
            }
        }
    }
    frames[model.n] = Frame { theta, o };
}

/// Deflected tip position `R_n(l_n)` (m). With `q = 0` in `z` this is the
/// rigid tip; with the static `q_s` the static tip.
pub fn tip(model: &Model, z: &[f64]) -> [f64; 2] {
    let mut f = vec![Frame::default(); model.n + 1];
    frames(model, z, &mut f);
    f[model.n].o
}

/// Joint positions `o_1 .. o_n` and the tip (m), `n + 1` points.
pub fn joint_positions(model: &Model, z: &[f64]) -> Vec<[f64; 2]> {
    let mut f = vec![Frame::default(); model.n + 1];
    frames(model, z, &mut f);
    f.iter().map(|fr| fr.o).collect()
}

/// World position of every mass point of every link (m), in link order.
/// Used by energy checks and drawings.
pub fn mass_point_positions(model: &Model, z: &[f64]) -> Vec<[f64; 2]> {
    let mut f = vec![Frame::default(); model.n + 1];
    frames(model, z, &mut f);
    let mut out = Vec::new();
    for (i, l) in model.links.iter().enumerate() {
        let q = &z[l.offset + 1..l.offset + 1 + l.modes];
        let (c, s) = (f[i].theta.cos(), f[i].theta.sin());
        for p in &l.points {
            let r = local_position(p, q, l.modes).0;
            let d = rotate(c, s, r);
            out.push([f[i].o[0] + d[0], f[i].o[1] + d[1]]);
        }
    }
    out
}

/// Deflected shape of link `i` at `k + 1` evenly spaced points (m), for plots.
pub fn link_shape(model: &Model, z: &[f64], i: usize, k: usize) -> Vec<[f64; 2]> {
    let mut f = vec![Frame::default(); model.n + 1];
    frames(model, z, &mut f);
    let l = &model.links[i];
    let q = &z[l.offset + 1..l.offset + 1 + l.modes];
    let modes: Vec<_> = (1..=l.modes)
        .map(super::shapes::CantileverMode::new)
        .collect();
    let (c, s) = (f[i].theta.cos(), f[i].theta.sin());
    (0..=k)
        .map(|j| {
            let xi = j as f64 / k as f64;
            let v: f64 = modes
                .iter()
                .zip(q)
                .map(|(md, qp)| md.eval(xi)[0] * qp)
                .sum();
            let d = rotate(c, s, [xi * l.length, v]);
            [f[i].o[0] + d[0], f[i].o[1] + d[1]]
        })
        .collect()
}
