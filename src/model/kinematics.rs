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

/// The chain's running state at the start of link `i` (model.md 3): the
/// angle summed over the links before it, `theta_i - alpha_i` (rad), and
/// its origin `o_i` (m).
#[derive(Debug, Clone, Copy)]
pub struct ChainState {
    /// rad, `sum_{k<i} alpha_k + sum_{k<i} psi_k`.
    pub theta: f64,
    /// m, `o_i`.
    pub o: [f64; 2],
}

impl ChainState {
    /// At the base, before link 1.
    pub fn base(model: &Model) -> Self {
        Self {
            theta: 0.0,
            o: model.base,
        }
    }
}

/// Over link `l` from its start `st`: `theta_i` and the state at the start
/// of the next link (`o_{i+1} = R_i(l_i)`, `theta_i + psi_i`).
#[inline]
fn advance(model: &Model, l: &super::LinkModel, z: &[f64], st: ChainState) -> (f64, ChainState) {
    let theta = st.theta + z[l.offset];
    let q = &z[l.offset + 1..l.offset + 1 + l.modes];
    let (c, s) = (theta.cos(), theta.sin());
    let r = if model.kinematics == BeamKinematics::Paper {
        [l.length, 0.0]
    } else {
        local_position(&l.tip, q, l.modes).0
    };
    let d = rotate(c, s, r);
    let o = [st.o[0] + d[0], st.o[1] + d[1]];
    let mut next = theta;
    if model.kinematics != BeamKinematics::Paper {
        for (p, &qp) in q.iter().enumerate() {
            next += l.tip_slope[p] * qp;
        }
    }
    (theta, ChainState { theta: next, o })
}

/// Link frames for `z` (`frames.len() >= n + 1`; entry `n` holds the tip as
/// its origin and the tip tangent angle as `theta`).
pub fn frames(model: &Model, z: &[f64], frames: &mut [Frame]) {
    let mut st = ChainState::base(model);
    for (i, l) in model.links.iter().enumerate() {
        let (theta, next) = advance(model, l, z, st);
        frames[i] = Frame { theta, o: st.o };
        st = next;
    }
    frames[model.n] = Frame {
        theta: st.theta,
        o: st.o,
    };
}

/// The chain's state at the start of every link for `z` (`n` entries).
pub fn chain_states(model: &Model, z: &[f64]) -> Vec<ChainState> {
    let mut st = ChainState::base(model);
    let mut out = Vec::with_capacity(model.n);
    for l in &model.links {
        out.push(st);
        st = advance(model, l, z, st).1;
    }
    out
}

/// The tip of `z` from link `first`'s start state `st` on (the links
/// before `first` are not read): with `st = chain_states(z')[first]` of a
/// `z'` that agrees with `z` on those links it is [`tip`]`(z)`, bit for
/// bit (the same operations in the same order).
pub fn tip_from(model: &Model, z: &[f64], first: usize, st: ChainState) -> [f64; 2] {
    let mut st = st;
    for l in &model.links[first..] {
        st = advance(model, l, z, st).1;
    }
    st.o
}

/// Deflected tip position `R_n(l_n)` (m). With `q = 0` in `z` this is the
/// rigid tip; with the static `q_s` the static tip.
pub fn tip(model: &Model, z: &[f64]) -> [f64; 2] {
    tip_from(model, z, 0, ChainState::base(model))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The tip run from a link's start state is the whole chain's tip, bit
    /// for bit, for a pose changed in that link or after it, and the start
    /// states are the frames' origins.
    #[test]
    fn tip_from_a_link_start_is_the_whole_chains_tip() {
        let spec = crate::config::default_boom();
        let model = Model::new(&spec).unwrap();
        let z: Vec<f64> = (0..model.ndof)
            .map(|k| {
                let w = if model.is_joint(k) { 0.4 } else { 0.05 };
                w * (1.7 * k as f64 + 0.3).sin()
            })
            .collect();
        let states = chain_states(&model, &z);
        let mut f = vec![Frame::default(); model.n + 1];
        frames(&model, &z, &mut f);
        let t0 = tip(&model, &z);
        assert_eq!(t0, f[model.n].o);
        for (i, l) in model.links.iter().enumerate() {
            assert_eq!(states[i].o, f[i].o);
            for k in l.offset..l.offset + 1 + l.modes {
                let mut zz = z.clone();
                zz[k] += 1e-3;
                let whole = tip(&model, &zz);
                let part = tip_from(&model, &zz, i, states[i]);
                assert_eq!(whole.map(f64::to_bits), part.map(f64::to_bits), "z[{k}]");
                assert!((whole[0] - t0[0]).abs() + (whole[1] - t0[1]).abs() > 1e-9);
            }
        }
    }
}
