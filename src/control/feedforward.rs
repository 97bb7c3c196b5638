//! Spool feed-forward from the plan (model.md 7, `--feedforward`).
//!
//! - `static`: velocity feed-forward `u_ff = A_in y_d' / Q_N`
//!   ([`velocity_feedforward`]), the spool that passes the planned stroke
//!   speed's flow if the inflow edge saw its rated pressure drop `dp_N`.
//! - `dynamic`: load-compensated ([`load_feedforward`]): the spool that passes
//!   that flow at the pressure drops the inverse-dynamics load (model.md 7b)
//!   actually leaves across the valve edges, `u_ff = A_in y_d' / (K_v
//!   sqrt(dp_edge))`.
//!
//! Both are per cylinder; `y_d' = r(alpha_d) alpha_d'` (m/s) is the planned
//! stroke rate.

use crate::hydraulics::actuator::{
    Counterbalance, HydraulicParams, available_force, friction_force, makeup_floor,
    pressures_for_force, sat_spool, signed_sqrt,
};

/// Static velocity feed-forward (model.md 7): `u_ff = A_in y_d' / Q_N`,
/// `A_in = A_A` when extending (`y_d' > 0`), `A_B` when retracting; `Q_N`
/// (m^3/s) the valve's nominal flow per edge. Saturated to `[-1, 1]`.
#[inline]
pub fn velocity_feedforward(p: &HydraulicParams, yd_dot: f64) -> f64 {
    let a_in = if yd_dot >= 0.0 { p.area_a } else { p.area_b };
    sat_spool(a_in * yd_dot / p.q_n)
}

/// Steady metering state of a cylinder moving at constant stroke rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metering {
    /// Pa, piston-side pressure.
    pub p_a: f64,
    /// Pa, rod-side pressure.
    pub p_b: f64,
    /// Spool position, saturated to `[-1, 1]`.
    pub u: f64,
    /// False when the load cannot be moved at this speed by the valve (the
    /// unsaturated spool would exceed 1, or the load is at or beyond the
    /// available force); `u` is then saturated and the pressures are those
    /// of the guarded edge pressure drop.
    pub feasible: bool,
}

/// The valve state that moves the cylinder at stroke rate `y_d'` (m/s)
/// against the required cylinder force `f` (N, from inverse dynamics,
/// model.md 7b) in steady state, leakage neglected.
///
/// The oil must provide `f_p = f + c_v y' + F_c tanh(y'/v_s)`. Both valve
/// edges carry the chamber flows at one spool position, so for `y' > 0`
/// (`u > 0`: P->A, B->T)
///
/// ```text
/// A_A y' = K_v u sqrt(p_S - p_A),   A_B y' = K_v u sqrt(p_B - p_T),   A_A p_A - A_B p_B = f_p
/// => c = (y' / (K_v u))^2 = (p_S A_A - p_T A_B - f_p) / (A_A^3 + A_B^3)
///    p_A = p_S - A_A^2 c,  p_B = p_T + A_B^2 c,  u = y' / (K_v sqrt(c))
/// ```
///
/// and for `y' < 0` (`u < 0`: A->T, P->B) `c = (p_S A_B - p_T A_A + f_p) /
/// (A_A^3 + A_B^3)`, `p_A = p_T + A_A^2 c`, `p_B = p_S - A_B^2 c`. The
/// inflow edge then sees `dp_edge = A_in^2 c`, so `u = A_in y' / (K_v
/// sqrt(dp_edge))` is model.md's form with the return side at the
/// back-pressure its own edge needs (rather than at `p_T`, which would let no
/// flow out). Guard: `c` is floored at `dp_laminar / A_B^2`, which keeps both
/// edges at least at the laminar transition (in the `sqrt` law, and away from
/// a division by zero near the force limit). At `y' = 0` the result is the
/// holding pressures with the unloaded side at `p_T` and `u = 0`. With the
/// load at or beyond the available force the spool is fully open
/// (`u = sgn(y')`) and the state is flagged infeasible.
pub fn steady_metering(p: &HydraulicParams, f: f64, yd_dot: f64) -> Metering {
    let fp = f + friction_force(p, yd_dot);
    if yd_dot == 0.0 || !yd_dot.is_finite() {
        let (p_a, p_b) = pressures_for_force(p, fp, p.p_t);
        let (ext, ret) = available_force(p);
        return Metering {
            p_a,
            p_b,
            u: 0.0,
            feasible: yd_dot == 0.0 && fp < ext && -fp < ret,
        };
    }
    if let Some(cb) = &p.counterbalance {
        return metering_through_counterbalance(p, cb, fp, yd_dot);
    }
    let (ext, ret) = available_force(p);
    let cubes = p.area_a.powi(3) + p.area_b.powi(3);
    let margin = if yd_dot > 0.0 { ext - fp } else { ret + fp };
    let c_floor = p.dp_laminar / (p.area_b * p.area_b);
    let c = (margin / cubes).max(c_floor);
    let (p_a, p_b) = if yd_dot > 0.0 {
        (
            p.p_s - p.area_a * p.area_a * c,
            p.p_t + p.area_b * p.area_b * c,
        )
    } else {
        (
            p.p_t + p.area_a * p.area_a * c,
            p.p_s - p.area_b * p.area_b * c,
        )
    };
    // Overrunning load: where the two-edge solution would need an
    // inflow-chamber pressure below the make-up floor (`p_T - p_cr` with
    // make-up valves, else the vapour floor 0, model.md 7), that chamber is
    // refilled from tank (or cavitates) and the return edge alone meters the
    // motion (`A_out |y'| = K_v |u| sqrt(p_out - p_T)`, `p_out` from the force
    // with the inflow side at the floor). Metering with the two-edge spool would
    // let the load run ahead by the difference (some 25 % on the default
    // boom's retracting-side loads).
    let inflow_p = if yd_dot > 0.0 { p_a } else { p_b };
    let floor = makeup_floor(p);
    if margin > 0.0 && inflow_p < floor {
        let (p_a, p_b, a_out, p_out) = if yd_dot > 0.0 {
            let p_b = (p.area_a * floor - fp) / p.area_b;
            (floor, p_b, p.area_b, p_b)
        } else {
            let p_a = (fp + p.area_b * floor) / p.area_a;
            (p_a, floor, p.area_a, p_a)
        };
        let dp = (p_out - p.p_t).max(p.dp_laminar);
        let u = a_out * yd_dot / (p.k_v * dp.sqrt());
        return Metering {
            p_a,
            p_b,
            u: sat_spool(u),
            feasible: u.abs() <= 1.0,
        };
    }
    // At or beyond the force limit the valve opens fully (best effort).
    let u = if margin > 0.0 {
        yd_dot / (p.k_v * c.sqrt())
    } else {
        yd_dot.signum()
    };
    Metering {
        p_a,
        p_b,
        u: sat_spool(u),
        feasible: margin > 0.0 && u.abs() <= 1.0,
    }
}

/// [`steady_metering`] of a cylinder with a counterbalance valve on its
/// return side (`cb`, see [`Counterbalance`]), for the oil force `fp` (N,
/// load plus friction) and the stroke rate `y'` (m/s, non-zero).
///
/// Unknowns: the inflow-chamber pressure `p_in`, the draining chamber's
/// `p_out` and the spool `u`, from
///
/// ```text
/// A_in |y'| = K_v |u| s(p_S - p_in)                       (inflow edge)
/// A_out |y'| = G(u, x(p_out, p_in)) s(p_out - p_T)         (spool edge and valve in series)
/// A_A p_A - A_B p_B = fp                                  (force)
/// ```
///
/// For a given `p_in` the force gives `p_out` and the inflow edge gives `u`;
/// the draining flow's residual then grows with `p_in` (a wider spool, a
/// higher `p_out` and a wider valve), so `p_in` is found by bisection on
/// `[p_floor, p_S - dp_laminar]` (60 halvings: far below a pascal;
/// `p_floor` the make-up floor, [`makeup_floor`]). An overrunning
/// load is thus metered with the inflow chamber pressurised to open the
/// valve. Flagged infeasible when even the highest inflow pressure cannot
/// drain the return chamber fast enough (spool saturated); when the load
/// alone opens the valve at `p_in = p_floor` the inflow chamber is left at
/// the floor as without a valve.
fn metering_through_counterbalance(
    p: &HydraulicParams,
    cb: &Counterbalance,
    fp: f64,
    yd_dot: f64,
) -> Metering {
    let extend = yd_dot > 0.0;
    let v = yd_dot.abs();
    let (a_in, a_out) = if extend {
        (p.area_a, p.area_b)
    } else {
        (p.area_b, p.area_a)
    };
    // (p_out, |u|) at the inflow pressure p_in
    let at = |p_in: f64| {
        let p_out = if extend {
            (p.area_a * p_in - fp) / p.area_b
        } else {
            (fp + p.area_b * p_in) / p.area_a
        };
        let u = a_in * v / (p.k_v * signed_sqrt(p.p_s - p_in, p.dp_laminar));
        (p_out, u)
    };
    let residual = |p_in: f64| {
        let (p_out, u) = at(p_in);
        if p_out <= p.p_t {
            return -a_out * v;
        }
        let g = cb.series(p.k_v * u, cb.opening(p_out, p_in));
        g * signed_sqrt(p_out - p.p_t, p.dp_laminar) - a_out * v
    };
    let (mut lo, mut hi) = (makeup_floor(p), p.p_s - p.dp_laminar);
    let p_in = if residual(hi) < 0.0 {
        hi
    } else if residual(lo) >= 0.0 {
        lo
    } else {
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if residual(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let (p_out, u) = at(p_in);
    let (p_a, p_b) = if extend { (p_in, p_out) } else { (p_out, p_in) };
    Metering {
        p_a,
        p_b,
        u: sat_spool(u.copysign(yd_dot)),
        feasible: u <= 1.0 && residual(p.p_s - p.dp_laminar) >= 0.0,
    }
}

/// Load-compensated feed-forward (`--feedforward dynamic`): the spool of
/// [`steady_metering`] for the planned stroke rate `y_d'` (m/s) and the
/// inverse-dynamics cylinder force `f` (N), in `[-1, 1]`.
#[inline]
pub fn load_feedforward(p: &HydraulicParams, f: f64, yd_dot: f64) -> f64 {
    steady_metering(p, f, yd_dot).u
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::config::{CylinderSpec, HydraulicsSpec};
    use crate::hydraulics::actuator::{derivatives, force, valve_flows};

    /// The cylinder of interface.md's example boom, link A (Coulomb
    /// friction 3 kN); shared by the spool law's tests.
    pub(crate) fn params() -> HydraulicParams {
        let cyl = CylinderSpec {
            parent_point: [0.6, -1.2],
            link_point: [2.6, -0.35],
            length_range: [2.2, 4.1],
            bore_mm: 220.0,
            rod_mm: 140.0,
            dead_volume_l: [1.5, 1.5],
            valve_flow_lpm: 120.0,
            valve_dp_bar: 10.0,
            valve_time_constant: 0.06,
            friction_viscous: 2.0e4,
            friction_coulomb: 3.0e3,
            friction_smoothing_speed: 0.005,
            leakage: 0.0,
            moving_mass: 180.0,
            max_speed: None,
            counterbalance: None,
        };
        HydraulicParams::from_spec(&cyl, &HydraulicsSpec::default(), "link 1").unwrap()
    }

    #[test]
    fn static_feedforward_numbers() {
        let p = params();
        // 0.03 m/s extending: A_A y' = 1.14040e-3 m^3/s of Q_N = 2e-3.
        let u = velocity_feedforward(&p, 0.03);
        assert!((u - 0.038013271108436 * 0.03 / 2.0e-3).abs() < 1e-12);
        let u = velocity_feedforward(&p, -0.03);
        assert!((u + 0.022619467105847 * 0.03 / 2.0e-3).abs() < 1e-12);
        assert_eq!(velocity_feedforward(&p, 5.0), 1.0);
        assert_eq!(velocity_feedforward(&p, 0.0), 0.0);
    }

    /// The metering state is a steady state of the actuator model: the valve
    /// passes exactly the chamber flows (zero pressure rates at u_cmd = u)
    /// and the cylinder delivers the required force.
    #[test]
    fn metering_state_is_steady() {
        let p = params();
        let y = 3.0;
        for (f, yd) in [
            (6.0e5, 0.02),
            (6.0e5, -0.02),
            (-2.0e5, 0.015),
            (-2.0e5, -0.03),
            (0.0, 0.01),
        ] {
            let m = steady_metering(&p, f, yd);
            assert!(m.feasible, "{f} {yd}");
            let s = [m.p_a, m.p_b, m.u];
            let (qa, qb) = valve_flows(&p, &s);
            assert!((qa - p.area_a * yd).abs() < 1e-12, "{qa}");
            assert!((qb - p.area_b * yd).abs() < 1e-12, "{qb}");
            let d = derivatives(&p, &s, y, yd, m.u);
            assert!(d[0].abs() < 1e-3 && d[1].abs() < 1e-3, "{d:?}");
            assert!((force(&p, &s, y, yd) - f).abs() < 1e-6 * f.abs().max(1.0));
            assert_eq!(m.u.signum(), yd.signum());
            assert_eq!(load_feedforward(&p, f, yd), m.u);
        }
    }

    /// An overrunning load (pulling the rod out while extending) strong
    /// enough to empty the piston chamber (with this area ratio the
    /// retracting case would need a push beyond the available force): the
    /// metering state has that chamber at the make-up floor (`p_T - p_cr`
    /// with make-up valves, 0 without), the return edge passes exactly
    /// the outflow, the inflow edge less than the chamber's growth (so it
    /// stays empty, clamped), and the cylinder delivers the force.
    #[test]
    fn overrunning_load_is_metered_by_the_return_edge() {
        let mut bare = params();
        bare.circuit = crate::hydraulics::actuator::CircuitValves::default();
        assert_eq!(makeup_floor(&bare), 0.0);
        assert_eq!(makeup_floor(&params()), 2.5e5);
        for p in [params(), bare] {
            overrunning_metered(&p);
        }
    }

    fn overrunning_metered(p: &HydraulicParams) {
        let p = *p;
        let y = 3.0;
        let (_, ret) = available_force(&p);
        for (f, yd) in [(-0.6 * ret, 0.015), (-0.9 * ret, 0.03)] {
            let m = steady_metering(&p, f, yd);
            assert!(m.feasible, "{f} {yd}");
            let s = [m.p_a, m.p_b, m.u];
            let (qa, qb) = valve_flows(&p, &s);
            if yd > 0.0 {
                assert_eq!(m.p_a, makeup_floor(&p));
                assert!((qb - p.area_b * yd).abs() < 1e-9 * qb.abs(), "{qb}");
                assert!(qa <= p.area_a * yd, "inflow {qa} fills {}", p.area_a * yd);
            } else {
                assert_eq!(m.p_b, makeup_floor(&p));
                assert!((qa - p.area_a * yd).abs() < 1e-9 * qa.abs(), "{qa}");
                assert!(qb >= p.area_b * yd, "inflow {qb} fills {}", p.area_b * yd);
            }
            let d = derivatives(&p, &s, y, yd, m.u);
            let (i_out, i_in) = if yd > 0.0 { (1, 0) } else { (0, 1) };
            assert!(d[i_out].abs() < 1e-3, "{d:?}");
            assert!(d[i_in] <= 1e-3, "the empty chamber must not fill: {d:?}");
            assert!((force(&p, &s, y, yd) - f).abs() < 1e-6 * f.abs());
        }
    }

    /// Where the load leaves the inflow edge exactly its rated drop dp_N,
    /// the load-compensated spool equals the static one.
    #[test]
    fn dynamic_equals_static_at_rated_drop() {
        let p = params();
        let yd = 0.02;
        let dp_n = 10.0e5;
        // Extending: p_S - p_A = dp_N means c = dp_N / A_A^2.
        let c = dp_n / (p.area_a * p.area_a);
        let (ext, _) = available_force(&p);
        let fp = ext - c * (p.area_a.powi(3) + p.area_b.powi(3));
        let f = fp - friction_force(&p, yd);
        let u = load_feedforward(&p, f, yd);
        assert!((u - velocity_feedforward(&p, yd)).abs() < 1e-12);
    }

    /// A heavier load leaves less pressure drop and needs a wider spool;
    /// at the force limit the spool saturates and the state is infeasible.
    #[test]
    fn load_opens_the_valve() {
        let p = params();
        let yd = 0.02;
        let u0 = load_feedforward(&p, 0.0, yd);
        let u1 = load_feedforward(&p, 8.0e5, yd);
        assert!(u1 > u0 && u0 > 0.0);
        let (ext, ret) = available_force(&p);
        let m = steady_metering(&p, ext, yd);
        assert!(!m.feasible && m.u == 1.0);
        let m = steady_metering(&p, -ret, -yd);
        assert!(!m.feasible && m.u == -1.0);
        // Continuity as the speed goes to zero.
        assert!(load_feedforward(&p, 5e5, 1e-9).abs() < 1e-5);
        let m = steady_metering(&p, 5e5, 0.0);
        assert!(m.feasible && m.u == 0.0 && m.p_b == p.p_t);
    }
}
