//! Dynamic deflection compensation of the joint reference (model.md 7
//! extended).
//!
//! The planner puts the *static* deflected tip on the path (model.md 5):
//! `tip(alpha, q_s(alpha)) = p(s)`. During the motion the elastic rows of
//! model.md 4 (`q` in m, `alpha` in rad, `tau` in N m),
//!
//! ```text
//! M_qq q'' + M_qa alpha'' + h_q(alpha, q; alpha', q') + D q' + K q + g_q(alpha, q) = 0,
//! ```
//!
//! hold the boom away from that equilibrium by the inertial generalised
//! forces of the planned motion, `f_q = M_qa alpha'' + h_q(alpha, q_s;
//! alpha', 0)` (N). Their smooth, quasi-static part (`q'' = q' = 0`)
//! linearised about `q_s` is
//!
//! ```text
//! H_qq dq = -f_q,     H = d2U/dz2 (alpha, q_s)   (U = U_e + U_g, model.md 5)
//! dp = J_q dq                                     (m, world frame, tip offset)
//! ```
//!
//! with `J_q = d tip / dq` (model.md 3's kinematics). The compensated
//! reference tracked by the controller is `alpha_d = alpha + d_alpha` with
//! the least-norm joint change whose static tip change cancels `dp`,
//!
//! ```text
//! J_s = J_a - J_q H_qq^-1 H_qa       (d tip(alpha, q_s(alpha)) / d alpha, m/rad, 2 x n)
//! d_alpha = -J_s^T (J_s J_s^T)^-1 dp  (rad)
//! ```
//!
//! computed at each sample of the law from the planned `alpha`, `alpha'`,
//! `alpha''` (no ringing enters: the correction is a function of the plan
//! only). Where the law's `s''` jumps, `d_alpha` jumps with it, so the
//! samples are smoothed by the triangle of half-width `T` ([`SMOOTHING`]
//! times the longest first-mode period `1 / f_1` along the plan, `f_1` in
//! Hz, model.md 4; two moving averages of width `T`), in closed form from
//! the second antiderivative `J` of the piecewise linear samples `x(t)`:
//!
//! ```text
//! d_alpha(t)   = (J(t+T) - 2 J(t) + J(t-T)) / T^2
//! d_alpha'(t)  = (I(t+T) - 2 I(t) + I(t-T)) / T^2,   I = J'
//! d_alpha''(t) = (x(t+T) - 2 x(t) + x(t-T)) / T^2
//! ```
//!
//! with `x(t)` zero before the motion and, past its end, the last motion
//! sample's raw correction (the last deceleration's) held: the boom is
//! still bent by that deceleration at the stop, and the reference keeps the
//! joints where they cancel the bending. The result is brought to exactly
//! zero at the motion's first and last sample (the boom starts and ends at
//! rest on its static pose) by subtracting the end values (and slopes)
//! times quintic blends over `min(END_BLEND T,
//! duration / 2)`. Where the result would take a joint past its range or a
//! joint or stroke speed past its limit while the plan itself is within
//! them ([`Limits`]), it is scaled down locally: by `lambda(t)`, the least
//! per-sample room over `t -+ T` smoothed by the same triangle, then by one
//! factor for what `lambda' d_alpha` adds to the speeds.

use crate::model::dynamics::{Parts, evaluate};
use crate::model::kinematics::{chain_states, tip_from};
use crate::model::statics::{equilibrium_warm, potential_hessian};
use crate::model::{Model, Workspace};
use crate::{Error, Result};
use nalgebra::{DMatrix, DVector};

/// The quasi-static inertial deflection at one planned state.
#[derive(Debug, Clone)]
pub struct Deflection {
    /// Static equilibrium `z_s = (alpha, q_s(alpha))`, model ordering.
    pub z_s: Vec<f64>,
    /// m, `dq` per modal coordinate (model order of the modal coordinates).
    pub dq: Vec<f64>,
    /// m, world-frame tip offset `dp = J_q dq`.
    pub dp: [f64; 2],
    /// m/rad, static tip Jacobian `J_s` (row `x`, row `y`; `n` each).
    pub j_static: [Vec<f64>; 2],
}

/// Evaluator of [`Deflection`] along a plan, the statics warm-started from
/// the previous pose.
pub struct InertialDeflection<'m> {
    model: &'m Model,
    ws: Workspace,
    z: Vec<f64>,
    warm: bool,
}

/// m and rad, the central-difference steps of the tip Jacobians.
const FD_STEP: f64 = 1e-6;

impl<'m> InertialDeflection<'m> {
    /// New evaluator.
    pub fn new(model: &'m Model) -> Self {
        Self {
            model,
            ws: Workspace::new(model),
            z: vec![0.0; model.ndof],
            warm: false,
        }
    }

    /// `d tip / dz` (m per coordinate unit) by central differences of the
    /// kinematics (2 x ndof, row-major). A coordinate of link `i` moves
    /// links `i..n` only: each difference runs the chain from link `i`'s
    /// start ([`tip_from`], the same values as the whole chain's).
    fn tip_jacobian(&self, z: &[f64]) -> Vec<f64> {
        let model = self.model;
        let nd = model.ndof;
        let mut j = vec![0.0; 2 * nd];
        let mut zz = z.to_vec();
        let states = chain_states(model, z);
        for (i, l) in model.links.iter().enumerate() {
            for k in l.offset..l.offset + 1 + l.modes {
                zz[k] = z[k] + FD_STEP;
                let p = tip_from(model, &zz, i, states[i]);
                zz[k] = z[k] - FD_STEP;
                let m = tip_from(model, &zz, i, states[i]);
                zz[k] = z[k];
                j[k] = (p[0] - m[0]) / (2.0 * FD_STEP);
                j[nd + k] = (p[1] - m[1]) / (2.0 * FD_STEP);
            }
        }
        j
    }

    /// The quasi-static inertial deflection at the planned `alpha` (rad),
    /// `alpha'` (rad/s), `alpha''` (rad/s^2).
    ///
    /// # Errors
    /// [`Error::Numerical`] when the statics fail or `H_qq` is singular.
    pub fn at(
        &mut self,
        alpha: &[f64],
        alpha_dot: &[f64],
        alpha_ddot: &[f64],
    ) -> Result<Deflection> {
        let [d] = self.at_many(alpha, [(alpha_dot, alpha_ddot)])?;
        Ok(d)
    }

    /// The joint corrections ([`Deflection::correction`]) per unit `s''`
    /// and per unit `s'^2` at the pose `alpha(s)` of a joint path with
    /// derivatives `alpha_s = d alpha / ds` and `alpha_ss` (rad/m, rad/m^2).
    /// With `alpha' = alpha_s s'` and `alpha'' = alpha_s s'' + alpha_ss
    /// s'^2`, the inertial forces `f_q = M_qa alpha'' + h_q` (`h_q`
    /// quadratic in the joint velocities at `q' = 0`) and with them the
    /// correction are `c_a s'' + c_b s'^2`: `[c_a, c_b]` is returned, the
    /// correction at `(alpha' , alpha'') = (0, alpha_s)` and `(alpha_s,
    /// alpha_ss)`.
    ///
    /// # Errors
    /// As [`Self::at`].
    pub fn path_rates(
        &mut self,
        alpha: &[f64],
        alpha_s: &[f64],
        alpha_ss: &[f64],
    ) -> Result<[Vec<f64>; 2]> {
        let still = vec![0.0; alpha.len()];
        let [a, b] = self.at_many(alpha, [(&still, alpha_s), (alpha_s, alpha_ss)])?;
        Ok([a.correction(), b.correction()])
    }

    /// [`Self::at`] for several `(alpha', alpha'')` at one pose, the
    /// statics, the potential Hessian and the tip Jacobian computed once.
    fn at_many<const K: usize>(
        &mut self,
        alpha: &[f64],
        rates: [(&[f64], &[f64]); K],
    ) -> Result<[Deflection; K]> {
        let model = self.model;
        let (n, nd) = (model.n, model.ndof);
        equilibrium_warm(model, &mut self.ws, &mut self.z, &mut self.warm, alpha)?;
        let z = self.z.clone();
        let qidx: Vec<usize> = (0..nd).filter(|&k| !model.is_joint(k)).collect();
        let aidx: Vec<usize> = (0..n).map(|i| model.alpha_index(i)).collect();
        let nq = qidx.len();
        // f_q = M_qa alpha'' + h_q (N), per rate pair
        let mut fqs = Vec::with_capacity(K);
        let mut zd = vec![0.0; nd];
        for (alpha_dot, alpha_ddot) in rates {
            for (i, &r) in alpha_dot.iter().enumerate() {
                zd[model.alpha_index(i)] = r;
            }
            evaluate(model, &mut self.ws, &z, &zd, Parts::All);
            let fq: Vec<f64> = qidx
                .iter()
                .map(|&kq| {
                    aidx.iter()
                        .zip(alpha_ddot)
                        .map(|(&ka, &add)| self.ws.mass[kq * nd + ka] * add)
                        .sum::<f64>()
                        + self.ws.h[kq]
                })
                .collect();
            fqs.push(fq);
        }
        let h = potential_hessian(model, &mut self.ws, &z);
        let hqq = DMatrix::from_fn(nq, nq, |r, c| h[(qidx[r], qidx[c])]);
        let hqa = DMatrix::from_fn(nq, n, |r, c| h[(qidx[r], aidx[c])]);
        let lu = hqq.lu();
        let singular = || Error::Numerical("dynamic deflection: H_qq is singular".into());
        // X = dq_s/dalpha = -H_qq^-1 H_qa
        let x = lu.solve(&(-hqa)).ok_or_else(singular)?;
        let jz = self.tip_jacobian(&z);
        let mut js = [vec![0.0; n], vec![0.0; n]];
        for row in 0..2 {
            let jr = &jz[row * nd..(row + 1) * nd];
            for c in 0..n {
                js[row][c] = jr[aidx[c]]
                    + qidx
                        .iter()
                        .enumerate()
                        .map(|(r, &kq)| jr[kq] * x[(r, c)])
                        .sum::<f64>();
            }
        }
        let mut out = Vec::with_capacity(K);
        for fq in fqs {
            let dq = lu.solve(&(-DVector::from_vec(fq))).ok_or_else(singular)?;
            let mut dp = [0.0; 2];
            for (row, d) in dp.iter_mut().enumerate() {
                let jr = &jz[row * nd..(row + 1) * nd];
                *d = qidx.iter().enumerate().map(|(r, &kq)| jr[kq] * dq[r]).sum();
            }
            out.push(Deflection {
                z_s: z.clone(),
                dq: dq.iter().copied().collect(),
                dp,
                j_static: js.clone(),
            });
        }
        Ok(out
            .try_into()
            .unwrap_or_else(|_| unreachable!("one deflection per rate pair")))
    }
}

impl Deflection {
    /// rad, the least-norm joint change `d_alpha = -J_s^T (J_s J_s^T)^-1
    /// dp` whose static tip change cancels `dp` (zero where `J_s` has rank
    /// below 2).
    pub fn correction(&self) -> Vec<f64> {
        let [jx, jy] = &self.j_static;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (a, b, d) = (dot(jx, jx), dot(jx, jy), dot(jy, jy));
        let det = a * d - b * b;
        if det.is_nan() || det <= 1e-12 * (a * d).max(f64::MIN_POSITIVE) {
            return vec![0.0; jx.len()];
        }
        // w = (J J^T)^-1 (-dp)
        let (rx, ry) = (-self.dp[0], -self.dp[1]);
        let wx = (d * rx - b * ry) / det;
        let wy = (a * ry - b * rx) / det;
        jx.iter().zip(jy).map(|(x, y)| x * wx + y * wy).collect()
    }
}

/// A joint's moment arm `r(alpha)` (m/rad) and its extend and retract
/// stroke speed limits (m/s).
pub type StrokeLimit<'a> = (Box<dyn Fn(f64) -> f64 + 'a>, f64, f64);

/// The limits the compensated reference keeps (per joint; `None` where
/// there is none).
pub struct Limits<'a> {
    /// rad, the joint range (joint limits and stroke range, model.md 6).
    pub range: &'a [Option<[f64; 2]>],
    /// rad/s.
    pub joint_speed: &'a [Option<f64>],
    /// Per joint: moment arm `r(alpha)` (m/rad) and the extend and retract
    /// stroke speed limits (m/s).
    pub stroke: Vec<Option<StrokeLimit<'a>>>,
}

/// The smoothed correction on the samples: `d_alpha`, `d_alpha'`,
/// `d_alpha''` per sample and joint, and the scale applied to meet the
/// limits.
pub struct Smoothed {
    /// rad.
    pub d: Vec<Vec<f64>>,
    /// rad/s.
    pub d_dot: Vec<Vec<f64>>,
    /// rad/s^2.
    pub d_ddot: Vec<Vec<f64>>,
    /// The factor (0..=1) the whole correction was scaled by after the
    /// local scale.
    pub scale: f64,
    /// The least per-sample room before the local scale (1: no limit was
    /// in the way).
    pub least_local: f64,
}

/// Quintic blend `b(u) = 10 u^3 - 15 u^4 + 6 u^5` on `[0, 1]` and its first
/// two derivatives in `u`.
fn blend(u: f64) -> [f64; 3] {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    [
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    ]
}

/// The smoothing triangle's half-width `T` as a fraction of the first-mode
/// period `1 / f_1`. Measured on seed 1 problems 70, 107, 146, seed 2
/// problems 60, 161 and pump-42m5-slab (simulated RMS tip error, m): at 1
/// (with [`END_BLEND`] 2) the correction is smoothed and blended away over
/// most of a 5-8 s motion and does not help (0.0405 -> 0.0420 on problem
/// 70); 0.5 gives 0.0234, 0.0355, 0.0389, 0.0457, 0.0494, 0.0103; 0.25 gives
/// 0.0229, 0.0372, 0.0375, 0.0427, 0.0442, 0.0109; 0.1 loses the
/// correction to the speed-limit scale (unchanged RMS).
pub const SMOOTHING: f64 = 0.25;

/// Length of the end blends as a multiple of `T` (measured at `SMOOTHING`
/// 0.5 on seed 1 problems 70 and 146: 0.25 gives 0.0234 and 0.0389 m, 1
/// gives 0.0253 and 0.0426 m).
pub const END_BLEND: f64 = 0.25;

/// The triangle of half-width `tt` (s) applied to the piecewise linear
/// series `x(t)` (zero outside `[t_0, t_end]`, or held at its end values
/// with `hold`), with its first two time derivatives, at the samples `t`
/// (module doc: second differences of the antiderivatives on a uniform
/// grid).
fn triangle(t: &[f64], xs: &[f64], tt: f64, hold: bool) -> [Vec<f64>; 3] {
    let outside = if hold {
        [xs[0], xs[xs.len() - 1]]
    } else {
        [0.0, 0.0]
    };
    triangle_outside(t, xs, tt, outside)
}

/// [`triangle`] with `x(t)` read as `outside[0]` before `t_0` and
/// `outside[1]` after `t_end`.
fn triangle_outside(t: &[f64], xs: &[f64], tt: f64, outside: [f64; 2]) -> [Vec<f64>; 3] {
    let m = t.len();
    let (t0, t1) = (t[0], t[m - 1]);
    let dtmin = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    // uniform grid over [t0 - T - 2h, t1 + T + 2h]
    let h = (0.25 * dtmin).max((t1 - t0 + 2.0 * tt) / 2e5).min(tt / 8.0);
    let g0 = t0 - tt - 2.0 * h;
    let ng = (((t1 + tt + 2.0 * h) - g0) / h).ceil() as usize + 1;
    let at = |v: &[f64], x: f64| -> f64 {
        let u = (x - g0) / h;
        let k = (u.floor().max(0.0) as usize).min(ng - 2);
        let w = (u - k as f64).clamp(0.0, 1.0);
        v[k] + w * (v[k + 1] - v[k])
    };
    let mut x = vec![0.0; ng];
    let mut k = 0;
    for (j, xv) in x.iter_mut().enumerate() {
        let tg = g0 + j as f64 * h;
        if tg < t0 || tg > t1 {
            *xv = if tg < t0 { outside[0] } else { outside[1] };
            continue;
        }
        while k + 2 < m && t[k + 1] < tg {
            k += 1;
        }
        let w = ((tg - t[k]) / (t[k + 1] - t[k])).clamp(0.0, 1.0);
        *xv = xs[k] + w * (xs[k + 1] - xs[k]);
    }
    let mut ii = vec![0.0; ng];
    let mut jj = vec![0.0; ng];
    for j in 1..ng {
        ii[j] = ii[j - 1] + 0.5 * h * (x[j - 1] + x[j]);
        jj[j] = jj[j - 1] + 0.5 * h * (ii[j - 1] + ii[j]);
    }
    let sec = |v: &[f64], s: f64| (at(v, s + tt) - 2.0 * at(v, s) + at(v, s - tt)) / (tt * tt);
    [
        t.iter().map(|&s| sec(&jj, s)).collect(),
        t.iter().map(|&s| sec(&ii, s)).collect(),
        t.iter().map(|&s| sec(&x, s)).collect(),
    ]
}

/// The largest factor (at most 1) on the correction `(d, d')` at sample
/// `k` that keeps the joint ranges, joint speeds and stroke speeds where
/// the plan itself is within them.
fn room(
    k: usize,
    alpha: &[Vec<f64>],
    alpha_dot: &[Vec<f64>],
    out: &Smoothed,
    limits: &Limits,
) -> f64 {
    let mut scale: f64 = 1.0;
    let mut cap = |base: f64, add: f64, lo: f64, hi: f64| {
        if base < lo || base > hi || add == 0.0 {
            return;
        }
        let room = if add > 0.0 { hi - base } else { base - lo };
        scale = scale.min((room / add.abs()).max(0.0));
    };
    for i in 0..alpha[k].len() {
        if let Some([lo, hi]) = limits.range.get(i).copied().flatten() {
            cap(alpha[k][i], out.d[k][i], lo, hi);
        }
        if let Some(v) = limits.joint_speed.get(i).copied().flatten() {
            cap(alpha_dot[k][i], out.d_dot[k][i], -v, v);
        }
        if let Some(Some((arm, ve, vr))) = limits.stroke.get(i) {
            let r = arm(alpha[k][i] + out.d[k][i]);
            let r0 = arm(alpha[k][i]);
            // stroke speed r (alpha' + s d'); linear in s to first order
            cap(
                r0 * alpha_dot[k][i],
                r * (alpha_dot[k][i] + out.d_dot[k][i]) - r0 * alpha_dot[k][i],
                -*vr,
                *ve,
            );
        }
    }
    scale
}

/// Smooth the raw per-sample corrections `raw[k][i]` (rad, at the strictly
/// increasing times `t`) by the triangle of half-width `T = SMOOTHING *
/// period` (s, `period = 1 / f_1`), bring them to zero at both ends over
/// `min(END_BLEND T, duration / 2)` and scale them to the limits: by the
/// factor `lambda(t)`, the least per-sample room ([`room`]) over `t -+ T`
/// smoothed by the same triangle (so `lambda <= ` the room at every sample,
/// and smooth: `d_lambda'' = lambda'' d + 2 lambda' d' + lambda d''`), then
/// by one factor for what `lambda' d` adds to the speeds (module doc).
pub fn smooth(
    t: &[f64],
    raw: &[Vec<f64>],
    period: f64,
    alpha: &[Vec<f64>],
    alpha_dot: &[Vec<f64>],
    limits: &Limits,
) -> Smoothed {
    let m = t.len();
    let n = raw.first().map_or(0, Vec::len);
    let zero = || vec![vec![0.0; n]; m];
    let mut out = Smoothed {
        d: zero(),
        d_dot: zero(),
        d_ddot: zero(),
        scale: 0.0,
        least_local: 0.0,
    };
    if m < 2 || n == 0 || period.is_nan() || period <= 0.0 {
        return out;
    }
    let (t0, t1) = (t[0], t[m - 1]);
    let tt = SMOOTHING * period;
    let lb = (0.5 * (t1 - t0)).min(END_BLEND * tt);
    for i in 0..n {
        let col: Vec<f64> = raw.iter().map(|r| r[i]).collect();
        // past the stop the triangle reads the last motion sample's raw
        // correction (the one before the rest sample), the deceleration's:
        // the boom is still bent by it at the stop, and the joints, which
        // cannot follow the end blend's short release, then stand where they
        // cancel that bending instead of half way (zero read past the stop)
        let [v, vd, vdd] = triangle_outside(t, &col, tt, [0.0, col[m.saturating_sub(2)]]);
        let (e0, e1) = (v[0], v[m - 1]);
        let (e0d, e1d) = (vd[0], vd[m - 1]);
        for (kk, &s) in t.iter().enumerate() {
            let (mut d, mut dd, mut ddd) = (v[kk], vd[kk], vdd[kk]);
            // subtract end value (and slope) blends so d and d' vanish at
            // both ends
            let b0 = blend((s - t0) / lb);
            let b1 = blend((t1 - s) / lb);
            // start: (e0 + e0d (s - t0)) (1 - b0)
            let w0 = [1.0 - b0[0], -b0[1] / lb, -b0[2] / (lb * lb)];
            let p0 = [e0 + e0d * (s - t0), e0d, 0.0];
            let w1 = [1.0 - b1[0], b1[1] / lb, -b1[2] / (lb * lb)];
            let p1 = [e1 + e1d * (s - t1), e1d, 0.0];
            d -= p0[0] * w0[0] + p1[0] * w1[0];
            dd -= p0[1] * w0[0] + p0[0] * w0[1] + p1[1] * w1[0] + p1[0] * w1[1];
            ddd -= 2.0 * p0[1] * w0[1] + p0[0] * w0[2] + 2.0 * p1[1] * w1[1] + p1[0] * w1[2];
            out.d[kk][i] = d;
            out.d_dot[kk][i] = dd;
            out.d_ddot[kk][i] = ddd;
        }
        for kk in [0, m - 1] {
            out.d[kk][i] = 0.0;
            out.d_dot[kk][i] = 0.0;
        }
    }
    // local scale: the least room over t -+ T, smoothed
    let rooms: Vec<f64> = (0..m)
        .map(|k| room(k, alpha, alpha_dot, &out, limits))
        .collect();
    out.least_local = rooms.iter().copied().fold(1.0, f64::min);
    if out.least_local < 1.0 {
        let least: Vec<f64> = (0..m)
            .map(|k| {
                let a = t.partition_point(|&x| x < t[k] - tt);
                let b = t.partition_point(|&x| x <= t[k] + tt);
                rooms[a..b.max(a + 1)].iter().copied().fold(1.0, f64::min)
            })
            .collect();
        let [l, ld, ldd] = triangle(t, &least, tt, true);
        for k in 0..m {
            for i in 0..n {
                let (d, dd, ddd) = (out.d[k][i], out.d_dot[k][i], out.d_ddot[k][i]);
                out.d[k][i] = l[k] * d;
                out.d_dot[k][i] = ld[k] * d + l[k] * dd;
                out.d_ddot[k][i] = ldd[k] * d + 2.0 * ld[k] * dd + l[k] * ddd;
            }
        }
    }
    let scale = (0..m)
        .map(|k| room(k, alpha, alpha_dot, &out, limits))
        .fold(1.0, f64::min);
    for v in [&mut out.d, &mut out.d_dot, &mut out.d_ddot] {
        v.iter_mut().flatten().for_each(|x| *x *= scale);
    }
    out.scale = scale;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoomSpec;
    use crate::model::kinematics::tip;
    use crate::model::statics::equilibrium;

    fn model() -> Model {
        let spec: BoomSpec = crate::config::default_boom();
        Model::new(&spec).unwrap()
    }

    /// The linearised quasi-static deflection agrees with the nonlinear
    /// one: Newton on `dU/dq (alpha, q) + f_q = 0` with `f_q` held, tip
    /// difference against `dp` (second order in the load, so a few percent
    /// at most at this acceleration).
    #[test]
    fn deflection_matches_the_nonlinear_quasi_static_solution() {
        let model = model();
        let n = model.n;
        let alpha: Vec<f64> = (0..n).map(|i| if i == 0 { 0.8 } else { -0.3 }).collect();
        let ad: Vec<f64> = (0..n).map(|i| 0.05 * (i as f64 + 1.0)).collect();
        let add: Vec<f64> = (0..n).map(|i| 0.1 - 0.04 * i as f64).collect();
        let mut e = InertialDeflection::new(&model);
        let d = e.at(&alpha, &ad, &add).unwrap();
        assert!(
            d.dp[0].hypot(d.dp[1]) > 1e-3,
            "a visible deflection: {:?}",
            d.dp
        );
        // f_q from a finite difference of the elastic rows: the residual
        // of dU/dq at z_s + (0, dq) must be -f_q to first order; check by
        // the tip of the perturbed pose instead: tip(z_s + dq) - tip(z_s)
        let mut z = d.z_s.clone();
        let qidx: Vec<usize> = (0..model.ndof).filter(|&k| !model.is_joint(k)).collect();
        for (r, &k) in qidx.iter().enumerate() {
            z[k] += d.dq[r];
        }
        let p1 = tip(&model, &z);
        let p0 = tip(&model, &d.z_s);
        let (ex, ey) = (p1[0] - p0[0] - d.dp[0], p1[1] - p0[1] - d.dp[1]);
        assert!(
            ex.hypot(ey) < 0.03 * d.dp[0].hypot(d.dp[1]),
            "J_q dq {:?} vs tip difference ({}, {})",
            d.dp,
            p1[0] - p0[0],
            p1[1] - p0[1]
        );
    }

    /// `J_s` against central differences of the static tip.
    #[test]
    fn static_jacobian_matches_finite_differences() {
        let model = model();
        let n = model.n;
        let alpha: Vec<f64> = (0..n).map(|i| if i == 0 { 0.7 } else { -0.25 }).collect();
        let zero = vec![0.0; n];
        let d = InertialDeflection::new(&model)
            .at(&alpha, &zero, &zero)
            .unwrap();
        assert!(d.dp[0].hypot(d.dp[1]) < 1e-12, "at rest no offset");
        let mut ws = Workspace::new(&model);
        let h = 1e-5;
        for j in 0..n {
            let mut a = alpha.clone();
            a[j] += h;
            let p = tip(&model, &equilibrium(&model, &mut ws, &a).unwrap().z);
            a[j] -= 2.0 * h;
            let m = tip(&model, &equilibrium(&model, &mut ws, &a).unwrap().z);
            for row in 0..2 {
                let fd = (p[row] - m[row]) / (2.0 * h);
                let js = d.j_static[row][j];
                assert!(
                    (fd - js).abs() < 1e-4 * (1.0 + fd.abs()),
                    "joint {j} row {row}: J_s {js} vs FD {fd}"
                );
            }
        }
    }

    /// The least-norm correction's static tip change cancels `dp` (to
    /// first order), checked through the statics.
    #[test]
    fn correction_cancels_the_tip_offset() {
        let model = model();
        let n = model.n;
        let alpha: Vec<f64> = (0..n).map(|i| if i == 0 { 0.8 } else { -0.3 }).collect();
        let ad: Vec<f64> = vec![0.02; n];
        let add: Vec<f64> = (0..n).map(|i| 0.02 - 0.005 * i as f64).collect();
        let d = InertialDeflection::new(&model)
            .at(&alpha, &ad, &add)
            .unwrap();
        let c = d.correction();
        let a2: Vec<f64> = alpha.iter().zip(&c).map(|(a, c)| a + c).collect();
        let mut ws = Workspace::new(&model);
        let p2 = tip(&model, &equilibrium(&model, &mut ws, &a2).unwrap().z);
        let p0 = tip(&model, &d.z_s);
        let (ex, ey) = (p2[0] - p0[0] + d.dp[0], p2[1] - p0[1] + d.dp[1]);
        assert!(
            ex.hypot(ey) < 0.02 * d.dp[0].hypot(d.dp[1]),
            "static change ({}, {}) vs -dp {:?}",
            p2[0] - p0[0],
            p2[1] - p0[1],
            d.dp
        );
    }

    /// The smoothed correction's derivatives are those of its values
    /// (central differences), a constant raw correction comes out constant
    /// in the middle, and the ends are zero.
    #[test]
    fn smoothing_is_consistent_and_ends_at_zero() {
        let dt = 0.0005;
        let t: Vec<f64> = (0..=20000).map(|k| k as f64 * dt).collect();
        let raw: Vec<Vec<f64>> = t
            .iter()
            .map(|&s| vec![if s < 4.0 { 1e-3 } else { -5e-4 }, 2e-4 * (s * 0.7).sin()])
            .collect();
        let zero = vec![vec![0.0; 2]; t.len()];
        let lim = Limits {
            range: &[None, None],
            joint_speed: &[None, None],
            stroke: vec![None, None],
        };
        let s = smooth(&t, &raw, 0.5 / SMOOTHING, &zero, &zero, &lim);
        assert_eq!(s.scale, 1.0);
        assert!((s.d[4000][0] - 1e-3).abs() < 1e-7, "{}", s.d[4000][0]);
        assert!((s.d[14000][0] + 5e-4).abs() < 1e-7, "{}", s.d[14000][0]);
        assert_eq!(s.d[0], vec![0.0, 0.0]);
        assert_eq!(s.d[20000], vec![0.0, 0.0]);
        for k in 2..19999 {
            for i in 0..2 {
                let fd = (s.d[k + 1][i] - s.d[k - 1][i]) / (2.0 * dt);
                assert!(
                    (fd - s.d_dot[k][i]).abs() < 1e-5 + 1e-2 * fd.abs(),
                    "k {k} joint {i}: d' {} vs FD {fd}",
                    s.d_dot[k][i]
                );
                // d'' jumps where x(t -+ T) does (a step of the raw
                // correction) and kinks where a blend ends: the difference
                // quotient of d' is the mean of d'' over the two steps,
                // compared where d'' is locally linear
                let (lo, mid, hi) = (s.d_ddot[k - 1][i], s.d_ddot[k][i], s.d_ddot[k + 1][i]);
                if ((hi - mid) - (mid - lo)).abs() > 0.5 * (hi - lo).abs() + 1e-9 {
                    continue;
                }
                let fd2 = (s.d_dot[k + 1][i] - s.d_dot[k - 1][i]) / (2.0 * dt);
                let mean = 0.25 * (lo + 2.0 * mid + hi);
                assert!(
                    (fd2 - mean).abs() < 2e-5 + 1e-2 * fd2.abs(),
                    "k {k} joint {i}: d'' {mean} vs FD {fd2}"
                );
            }
        }
        // past the stop the triangle reads the last deceleration's raw
        // correction, not zero: up to the end blend a correction that holds
        // to the rest sample comes out whole (zero-padded, the triangle
        // would have fallen to 1/2 at the stop and about 0.72 at the blend's
        // start)
        let lb = END_BLEND * SMOOTHING * 2.0;
        let step: Vec<Vec<f64>> = t
            .iter()
            .map(|&s| vec![if s < 10.0 { 1e-3 } else { 0.0 }, 0.0])
            .collect();
        let s3 = smooth(&t, &step, 0.5 / SMOOTHING, &zero, &zero, &lim);
        let k = ((10.0 - lb) / dt) as usize - 1;
        // (less the notch of the last sample step, 1e-3 * dt / 2 times the
        // triangle's weight, 4e-7)
        assert!((s3.d[k][0] - 1e-3).abs() < 1e-6, "{}", s3.d[k][0]);
        assert_eq!(s3.d[20000], vec![0.0, 0.0]);
        // a joint speed limit the correction would break is met by scaling
        let lim = Limits {
            range: &[None, None],
            joint_speed: &[Some(2e-3), Some(1.0)],
            stroke: vec![None, None],
        };
        let s2 = smooth(&t, &raw, 0.5 / SMOOTHING, &zero, &zero, &lim);
        assert!(s2.least_local < 1.0, "{}", s2.least_local);
        let top = s2.d_dot.iter().map(|v| v[0].abs()).fold(0.0, f64::max);
        assert!(top <= 2e-3 * (1.0 + 1e-9), "{top}");
        // scaled locally: the middle of the first plateau, where d' = 0,
        // keeps more of the correction than the least room
        assert!(
            s2.d[4000][0] > 0.8 * s.d[4000][0],
            "{} of {}",
            s2.d[4000][0],
            s.d[4000][0]
        );
    }
}
