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

use std::cell::Cell;

use crate::hydraulics::actuator::{
    ActuatorState, HydraulicParams, derivatives_piloted, friction_force, holding_state,
    pilot_rates, pressure_force,
};

/// s, step of the planned chamber state's integration (explicit Euler on
/// the pressures, the force constraint solved at every step). The
/// chambers' own time constant `V / (beta dQ/dp)` is tens of milliseconds
/// over most of the stroke; the force constraint holds the differential
/// mode, so the step only has to resolve the common mode's build-up and
/// the opening's course, which the spool's lag smooths further.
pub const STEP: f64 = 2.0e-3;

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

/// The chambers `(p_A, p_B)` (Pa) and the counterbalance valve's pilot
/// pressures `[p_fA, p_fB]` (Pa: the chamber pressures without pilot
/// damping, [`crate::hydraulics::actuator::Counterbalance`]).
#[derive(Debug, Clone, Copy)]
struct Chambers {
    pa: f64,
    pb: f64,
    pilot: [f64; 2],
}

impl Chambers {
    #[cfg(test)]
    fn unlagged(pa: f64, pb: f64) -> Self {
        Self {
            pa,
            pb,
            pilot: [pa, pb],
        }
    }
}

/// Rate of the pressure force `A_A p_A' - A_B p_B'` (N/s) of the chambers
/// `c` with the spool at `u`, the stroke at `y` moving at `y'`.
#[cfg(test)]
fn force_rate(p: &HydraulicParams, c: &Chambers, y: f64, ydot: f64, u: f64) -> f64 {
    force_rate_kept(p, c, y, ydot, u, &Cell::new(NO_RATES))
}

/// [`force_rate`], keeping the spool `u` and the state rates `p_A', p_B',
/// u'` (Pa/s, 1/s) it was found from in `last`: the Euler step after the
/// opening solve takes the rates at the root found from there instead of
/// evaluating them once more (the same arguments, the same numbers).
fn force_rate_kept(
    p: &HydraulicParams,
    c: &Chambers,
    y: f64,
    ydot: f64,
    u: f64,
    last: &Cell<(f64, [f64; 3])>,
) -> f64 {
    let d = derivatives_piloted(p, &[c.pa, c.pb, u], c.pilot, y, ydot, u);
    last.set((u, d));
    p.area_a * d[0] - p.area_b * d[1]
}

/// No kept evaluation ([`force_rate_kept`]).
const NO_RATES: (f64, [f64; 3]) = (f64::NAN, [f64::NAN; 3]);

/// What one step's opening solve hands the next: the opening found, the
/// slope `d(force rate)/du` (N/s per spool unit) of the last secant there
/// and the spread `force_rate(1) - force_rate(-1)` (N/s) that scales the
/// tolerance. The chamber state moves little in one step, so the next root
/// lies close by on a nearly unchanged slope.
#[derive(Debug, Clone, Copy, Default)]
struct Warm {
    u: f64,
    slope: f64,
    span: f64,
}

/// Secant steps from the warm start before the bracketing search takes
/// over.
const SECANT_STEPS: usize = 6;

/// The opening in `[-1, 1]` whose pressure-force rate is `want` (N/s), or
/// the nearer end of the spool's travel, to a force rate within `1e-7` of
/// the spool's span `force_rate(1) - force_rate(-1)`; closed edges (`0`)
/// when those already meet the rate.
///
/// `force_rate(u) - want` increases with `u`. From a warm start (`warm`,
/// the previous step's opening, slope and span) secant steps from the
/// previous opening on the previous slope find the root in one or two
/// evaluations; the span is the previous step's (the tolerance's scale,
/// refreshed whenever the ends are evaluated), the ends are evaluated only
/// when an iterate leaves the travel. Without a warm start, or when the
/// secant does not settle, the ends are evaluated and regula falsi
/// (Illinois variant) runs on the bracket found.
#[allow(clippy::too_many_arguments)]
fn solve_opening(
    p: &HydraulicParams,
    c: &Chambers,
    y: f64,
    ydot: f64,
    want: f64,
    warm: &mut Warm,
    last: &Cell<(f64, [f64; 3])>,
) -> f64 {
    let h = |u: f64| force_rate_kept(p, c, y, ydot, u, last) - want;
    // the bracket known so far: h(a) < 0 < h(b)
    let (mut a, mut b) = (-1.0, 1.0);
    let (mut ha, mut hb) = (f64::NAN, f64::NAN);
    if warm.span > 0.0 && warm.slope > 0.0 {
        let tol = 1e-7 * warm.span;
        let (mut u0, mut h0) = (warm.u, h(warm.u));
        let mut s = warm.slope;
        for _ in 0..SECANT_STEPS {
            if h0.abs() <= tol {
                return closed_or(u0, &h, tol, warm, s);
            }
            if h0 < 0.0 {
                (a, ha) = (u0, h0);
            } else {
                (b, hb) = (u0, h0);
            }
            let u1 = u0 - h0 / s;
            if !(u1 > a && u1 < b) {
                break;
            }
            let h1 = h(u1);
            let s1 = (h1 - h0) / (u1 - u0);
            if s1 > 0.0 && s1.is_finite() {
                s = s1;
            }
            (u0, h0) = (u1, h1);
        }
        warm.slope = s;
    }
    // the ends: saturation, and the tolerance's scale
    let (h_lo, h_hi) = (h(-1.0), h(1.0));
    warm.span = h_hi - h_lo;
    if h_hi <= 0.0 {
        warm.u = 1.0;
        return 1.0;
    }
    if h_lo >= 0.0 {
        warm.u = -1.0;
        return -1.0;
    }
    if !ha.is_finite() {
        (a, ha) = (-1.0, h_lo);
    }
    if !hb.is_finite() {
        (b, hb) = (1.0, h_hi);
    }
    let tol = 1e-7 * warm.span;
    if warm.slope <= 0.0 || !warm.slope.is_finite() {
        warm.slope = 0.5 * warm.span;
    }
    let mut side = 0;
    for _ in 0..60 {
        let c = (a * hb - b * ha) / (hb - ha);
        let hc = h(c);
        if hc.abs() <= tol || b - a < 1e-10 {
            let s = warm.slope;
            return closed_or(c, &h, tol, warm, s);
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
    let c = 0.5 * (a + b);
    let s = warm.slope;
    closed_or(c, &h, tol, warm, s)
}

/// The root `c` found, or closed edges (`0`) when `c` lies near the centre
/// and the rate at `0` is within `tol` (at rest under a constant load the
/// spool stays exactly centred); records the warm start of the next step.
fn closed_or(c: f64, h: &impl Fn(f64) -> f64, tol: f64, warm: &mut Warm, slope: f64) -> f64 {
    // |h(0) - h(c)| <= 2 tol needs |c| <= 2 tol / slope; the margin covers
    // a slope smaller near the centre than the secant's
    let near = 20.0 * tol / slope.max(1e-300);
    let u = if c != 0.0 && c.abs() <= near.max(1e-9) && h(0.0).abs() <= tol {
        0.0
    } else {
        c
    };
    warm.u = u;
    warm.slope = slope;
    u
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
    // the counterbalance valve's pilot lines, settled at the start
    let mut pilot = [st[0], st[1]];
    let lag = p.counterbalance.map_or(0.0, |cb| cb.pilot_damping);
    // the lag's exact step over dt (stable for any tau_p)
    let lag_step = if lag > 0.0 {
        1.0 - (-dt / lag).exp()
    } else {
        1.0
    };
    let mut fric_prev = friction_force(p, 0.0);
    let mut u = Vec::with_capacity(n);
    let mut warm = Warm::default();
    let last = Cell::new(NO_RATES);
    for k in 0..n {
        let t = k as f64 * dt;
        let (y, ydot) = stroke(t);
        let fric = friction_force(p, ydot);
        let rate = force_rate_of(t);
        let target = f_ref + fric;
        let want = rate + (fric - fric_prev) / dt + (target - pressure_force(p, &st)) / RELAX_TIME;
        let c = Chambers {
            pa: st[0],
            pb: st[1],
            pilot: if lag > 0.0 { pilot } else { [st[0], st[1]] },
        };
        let uk = solve_opening(p, &c, y, ydot, want, &mut warm, &last);
        u.push(uk);
        // the rates at the opening found: the solve's last evaluation when
        // it was at `uk` (bit for bit the same call)
        let d = match last.get() {
            (ul, d) if ul.to_bits() == uk.to_bits() => d,
            _ => derivatives_piloted(p, &[st[0], st[1], uk], c.pilot, y, ydot, uk),
        };
        if lag > 0.0 {
            // pilot_rates' lag, stepped exactly
            let r = pilot_rates(p, &st, pilot);
            for j in 0..2 {
                pilot[j] += lag_step * lag * r[j];
            }
        }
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

    /// The warm-started secant finds the same opening as a plain bisection
    /// of the increasing force rate, to the solve's tolerance, from a cold
    /// start and from the previous root of a nearby state, and the ends
    /// of the travel where the rate asked for lies beyond them.
    #[test]
    fn warm_secant_finds_the_bisection_root() {
        let p = params();
        let bisect = |pa: f64, pb: f64, y: f64, yd: f64, want: f64| {
            let c = Chambers::unlagged(pa, pb);
            let h = |u: f64| force_rate(&p, &c, y, yd, u) - want;
            let (mut a, mut b) = (-1.0f64, 1.0f64);
            if h(b) <= 0.0 {
                return 1.0;
            }
            if h(a) >= 0.0 {
                return -1.0;
            }
            for _ in 0..200 {
                let c = 0.5 * (a + b);
                if h(c) < 0.0 {
                    a = c;
                } else {
                    b = c;
                }
            }
            0.5 * (a + b)
        };
        let mut warm = Warm::default();
        let mut checked = 0;
        for k in 0..400 {
            let x = f64::from(k) / 400.0;
            // pressures, stroke and rate drifting along, the wanted rate
            // sweeping through both edges' ranges and past the ends
            let (pa, pb) = (40e5 + 120e5 * x, 150e5 - 100e5 * x);
            let (y, yd) = (3.2 + 0.5 * x, 0.05 * (6.0 * x).sin());
            let c = Chambers::unlagged(pa, pb);
            let lo = force_rate(&p, &c, y, yd, -1.0);
            let span = force_rate(&p, &c, y, yd, 1.0) - lo;
            let want = lo + span * (0.5 + 0.6 * (9.0 * x).sin());
            let reference = bisect(pa, pb, y, yd, want);
            for start in [None, Some(warm)] {
                let mut w = start.unwrap_or_default();
                let last = Cell::new(NO_RATES);
                let u = solve_opening(&p, &c, y, yd, want, &mut w, &last);
                // the kept rates are those at the spool they name
                let (ul, dl) = last.get();
                let fresh = derivatives_piloted(&p, &[pa, pb, ul], [pa, pb], y, yd, ul);
                assert_eq!(dl.map(f64::to_bits), fresh.map(f64::to_bits), "k {k}");
                let r = force_rate(&p, &c, y, yd, u) - want;
                if reference.abs() < 1.0 {
                    assert!(
                        r.abs() <= 2e-7 * span,
                        "k {k}: rate off by {r} (span {span})"
                    );
                    assert!((u - reference).abs() < 1e-4, "k {k}: {u} vs {reference}");
                    checked += 1;
                } else {
                    assert_eq!(u, reference, "k {k}: saturated");
                }
                if start.is_some() {
                    warm = w;
                }
            }
        }
        assert!(checked > 200, "{checked} interior roots");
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
