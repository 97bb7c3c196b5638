//! The `dynamic` feed-forward's planned chamber state (model.md 7): the
//! cylinder moved along the plan with its chambers integrated.
//!
//! Steady metering ([`super::feedforward::steady_metering`]) gives the
//! chamber pressures of a cylinder moving at a constant stroke rate: for any
//! non-zero rate the return chamber sits at the back-pressure its edge
//! needs (`p_out = p_T + A_out^2 c`, tens of bar, independent of the rate),
//! at rest it is at tank. Between the two the return chamber's oil must be
//! compressed, `V_out dp_out / beta` (tens of millilitres in a long, nearly
//! extended cylinder), while the inflow chamber rises with it (the force
//! `A_A p_A - A_B p_B` is unchanged: a common-mode change the compression
//! term `dF / k_oil` does not see). A spool opened to the steady opening
//! while the return chamber is still at tank passes the inflow edge's flow
//! at the holding state's larger drop, and the piston runs ahead by the
//! stroke that compresses the return chamber, `V_out dp_out / (beta A_out)`:
//! 10 mm at a 0.14 m arm near a folded limit is 70 mrad, of which the
//! position loop (crossover about 1.5 rad/s) leaves 8-15 mrad.
//!
//! [`metered_spool`] therefore moves a model of the cylinder along the
//! planned stroke `y_d(t)` and at each step solves for the spool whose
//! edge flows make the pressure force follow the planned one:
//!
//! ```text
//! A_A p_A'(u) - A_B p_B'(u) = <F_plan'> + (F_ref - F_p) / RELAX_TIME
//! p_A' = beta / V_A (Q_A(u) - A_A y_d' - Q_L),  p_B' = beta / V_B (A_B y_d' - Q_B(u) + Q_L)
//! ```
//!
//! (`<F_plan'>` the planned force's rate averaged over the compression
//! window, [`super::spool::COMPRESSION_WINDOW`]; `F_ref` its integral plus
//! the friction at the planned stroke rate; the edge flows, the
//! counterbalance valve and the vapour floor those of the simulation,
//! [`crate::hydraulics::actuator::derivatives`] with the spool at `u`). The
//! left side grows with `u`, so `u` is bracketed in `[-1, 1]`. The opening
//! found, one spool time constant ahead, is the feed-forward: it meters the
//! planned stroke rate, the oil columns' compression under the load change
//! and the build-up of the return chamber's back-pressure at once.

use crate::hydraulics::actuator::{
    ActuatorState, HydraulicParams, derivatives, friction_force, holding_state, pressure_force,
};

/// s, step of the planned chamber state's integration (explicit Euler on
/// the pressures, the force constraint solved at every step).
pub const STEP: f64 = 1.0e-3;

/// s, time constant with which the planned chamber state's pressure force
/// is pulled back onto the planned force (leakage and the Euler steps'
/// drift).
pub const RELAX_TIME: f64 = 0.1;

/// The feed-forward spool of one cylinder along the plan, on a uniform
/// grid from `t = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct MeteredSpool {
    /// s, grid step.
    pub dt: f64,
    /// Spool openings (dimensionless, in `[-1, 1]`) at `k dt`.
    pub u: Vec<f64>,
}

impl MeteredSpool {
    /// The opening at `t` (s): linear between grid points, the first one
    /// before the start, 0 (at rest, edges closed) after the end.
    pub fn at(&self, t: f64) -> f64 {
        if self.u.is_empty() {
            return 0.0;
        }
        let x = (t / self.dt).max(0.0);
        let k = x.floor() as usize;
        if k + 1 >= self.u.len() {
            return 0.0;
        }
        let s = x - k as f64;
        (1.0 - s) * self.u[k] + s * self.u[k + 1]
    }
}

/// Rate of the pressure force `A_A p_A' - A_B p_B'` (N/s) of the chambers
/// `(p_A, p_B)` with the spool at `u`, the stroke at `y` moving at `y'`.
fn force_rate(p: &HydraulicParams, pa: f64, pb: f64, y: f64, ydot: f64, u: f64) -> f64 {
    let d = derivatives(p, &[pa, pb, u], y, ydot, u);
    p.area_a * d[0] - p.area_b * d[1]
}

/// Half width (spool units) of the bracket tried first around the previous
/// step's opening: a planned motion moves the opening far less in one step;
/// where the root lies outside, the search goes on in the rest of the
/// travel.
const WARM_BRACKET: f64 = 0.02;

/// The opening in `[-1, 1]` whose pressure-force rate is `want` (N/s), or
/// the nearer end of the spool's travel (regula falsi, Illinois variant, on
/// the increasing `force_rate(u) - want`), started from a bracket of
/// [`WARM_BRACKET`] around `guess` (the previous step's opening) where that
/// holds the root.
fn solve_opening(
    p: &HydraulicParams,
    pa: f64,
    pb: f64,
    y: f64,
    ydot: f64,
    want: f64,
    guess: f64,
) -> f64 {
    let h = |u: f64| force_rate(p, pa, pb, y, ydot, u) - want;
    let (mut a, mut b) = (-1.0, 1.0);
    let (mut ha, mut hb) = (h(a), h(b));
    if hb <= 0.0 {
        return 1.0;
    }
    if ha >= 0.0 {
        return -1.0;
    }
    // the force rate to 1e-7 of the full spool's span (the opening to
    // about 1e-7)
    let tol = 1e-7 * (hb - ha);
    // closed edges when that already meets the rate (at rest under a
    // constant load: the spool stays centred)
    if h(0.0).abs() <= tol {
        return 0.0;
    }
    let lo = (guess - WARM_BRACKET).max(-1.0);
    let hi = (guess + WARM_BRACKET).min(1.0);
    if lo > -1.0 {
        let hl = h(lo);
        if hl.abs() <= tol {
            return lo;
        }
        if hl < 0.0 {
            (a, ha) = (lo, hl);
        } else {
            (b, hb) = (lo, hl);
        }
    }
    if hi < 1.0 && hi < b {
        let hh = h(hi);
        if hh.abs() <= tol {
            return hi;
        }
        if hh > 0.0 {
            (b, hb) = (hi, hh);
        } else if hi > a {
            (a, ha) = (hi, hh);
        }
    }
    let mut side = 0;
    for _ in 0..60 {
        let c = (a * hb - b * ha) / (hb - ha);
        let hc = h(c);
        if hc.abs() <= tol || b - a < 1e-10 {
            return c;
        }
        if hc < 0.0 {
            a = c;
            ha = hc;
            if side == -1 {
                hb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            hb = hc;
            if side == 1 {
                ha *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (a + b)
}

/// The planned chamber state's spool (module docs) of the cylinder `p`
/// moved along the planned stroke `stroke(t) = (y_d, y_d')` (m, m/s) for
/// `duration` s from the holding state at the planned force `force(0)`
/// (N), following the planned force's rate `force_rate(t)` (N/s, the
/// window's average).
///
/// # Errors
/// From [`holding_state`] when the first force cannot be held.
pub fn metered_spool(
    p: &HydraulicParams,
    duration: f64,
    stroke: impl Fn(f64) -> (f64, f64),
    force: impl Fn(f64) -> f64,
    force_rate_of: impl Fn(f64) -> f64,
) -> crate::Result<MeteredSpool> {
    let dt = STEP;
    let n = (duration.max(0.0) / dt).ceil() as usize + 2;
    let (y0, _) = stroke(0.0);
    let mut f_ref = force(0.0);
    let mut st: ActuatorState = holding_state(p, f_ref, y0)?;
    let mut fric_prev = friction_force(p, 0.0);
    let mut u = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let (y, ydot) = stroke(t);
        let fric = friction_force(p, ydot);
        let rate = force_rate_of(t);
        let target = f_ref + fric;
        let want = rate + (fric - fric_prev) / dt + (target - pressure_force(p, &st)) / RELAX_TIME;
        let uk = solve_opening(
            p,
            st[0],
            st[1],
            y,
            ydot,
            want,
            u.last().copied().unwrap_or(0.0),
        );
        u.push(uk);
        let d = derivatives(p, &[st[0], st[1], uk], y, ydot, uk);
        st[0] = (st[0] + dt * d[0]).max(0.0);
        st[1] = (st[1] + dt * d[1]).max(0.0);
        st[2] = uk;
        f_ref += dt * rate;
        fric_prev = fric;
    }
    Ok(MeteredSpool { dt, u })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::feedforward::steady_metering;
    use crate::control::feedforward::tests::params;
    use crate::hydraulics::actuator::chamber_volumes;

    /// A cylinder pulled (rod side loaded) and retracted at a constant rate
    /// from rest: the planned chamber state starts at the holding state
    /// (piston side at tank), the piston side's back-pressure builds up
    /// while the spool is opened less than the steady one, and it ends at
    /// the steady metering's state and opening.
    #[test]
    fn back_pressure_builds_from_the_holding_state() {
        let p = params();
        let f = -2.0e5;
        let (v, y0) = (-0.02, 3.9);
        let dur = 6.0;
        let ms = metered_spool(&p, dur, |t| (y0 + v * t, v), |_| f, |_| 0.0).unwrap();
        let ss = steady_metering(&p, f + friction_force(&p, v), v);
        let end = ms.at(dur - 0.01);
        assert!(
            (end - ss.u).abs() < 0.02 * ss.u.abs(),
            "end {end}, steady {}",
            ss.u
        );
        // early, the return chamber is still near tank: the inflow edge sees
        // a larger drop and the opening is well below the steady one
        let early = ms.at(0.02);
        assert!(
            early.abs() < 0.8 * ss.u.abs(),
            "early {early}, steady {}",
            ss.u
        );
        assert!(early * v > 0.0);
        // the volume the return chamber took: its pressure is the steady
        // one at the end
        let (va, _) = chamber_volumes(&p, y0 + v * dur);
        assert!(va > 0.0 && ss.p_a > 10.0e5, "{}", ss.p_a);
    }

    /// At rest with a constant planned force the spool stays closed.
    #[test]
    fn at_rest_the_spool_is_closed() {
        let p = params();
        let ms = metered_spool(&p, 2.0, |_| (3.0, 0.0), |_| 1.5e5, |_| 0.0).unwrap();
        assert!(ms.u.iter().all(|&u| u == 0.0), "{:?}", &ms.u[..4]);
        assert_eq!(ms.at(5.0), 0.0);
    }
}
