//! Tracking metrics of a simulated run (interface.md "report.json").

use crate::hydraulics::actuator::{HydraulicParams, sat_spool, valve_flows};
use serde::Serialize;

/// Hydraulic energy over the motion (interface.md `energy`), J.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Energy {
    /// J, `p_S integral Q_P dt`: what a constant-pressure supply delivers,
    /// `Q_P` the total flow out of the supply into the valves' P edges.
    pub pump_j: Option<f64>,
    /// J, `sum_i integral p_in,i Q_in,i dt`: the work of the flows into the
    /// inflow chambers at their pressures (what a load-sensing pump must
    /// deliver at least).
    pub cylinders_j: Option<f64>,
}

/// [`Energy`] from output samples `(t_k, p_A, p_B, u)` per cylinder joint
/// (`None` for a joint without hydraulics) over `t <= t_end`, trapezoidal
/// in time. Per cylinder the valve's P edge feeds chamber A when `u >= 0`
/// (`Q_P = Q_A`, `p_in = p_A`) and chamber B otherwise (`Q_P = -Q_B`,
/// `p_in = p_B`), the flows of [`valve_flows`] (model.md 7); a reversed edge
/// flow (into the supply) counts as zero: the pump takes no power back.
/// `None` fields when no joint is hydraulic.
pub fn hydraulic_energy(
    t: &[f64],
    states: &[Vec<[f64; 3]>],
    params: &[Option<HydraulicParams>],
    t_end: f64,
) -> Energy {
    if params.iter().all(Option::is_none) {
        return Energy {
            pump_j: None,
            cylinders_j: None,
        };
    }
    let power = |k: usize| -> (f64, f64) {
        let (mut pump, mut cyl) = (0.0, 0.0);
        for (i, p) in params.iter().enumerate() {
            let Some(p) = p else { continue };
            let st = states[k][i];
            let (qa, qb) = valve_flows(p, &st);
            let (q_in, p_in) = if sat_spool(st[2]) >= 0.0 {
                (qa, st[0])
            } else {
                (-qb, st[1])
            };
            let q_in = q_in.max(0.0);
            pump += p.p_s * q_in;
            cyl += p_in * q_in;
        }
        (pump, cyl)
    };
    let (mut pump_j, mut cylinders_j) = (0.0, 0.0);
    for k in 1..t.len() {
        if t[k] > t_end + 1e-12 {
            break;
        }
        let dt = t[k] - t[k - 1];
        let (a0, b0) = power(k - 1);
        let (a1, b1) = power(k);
        pump_j += 0.5 * dt * (a0 + a1);
        cylinders_j += 0.5 * dt * (b0 + b1);
    }
    Energy {
        pump_j: Some(pump_j),
        cylinders_j: Some(cylinders_j),
    }
}

/// Tip error statistics over the whole simulated time (motion and settle
/// window), `e(t) = |tip(t) - plan_tip(t)|` in m.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TipError {
    /// m, largest error.
    pub max_m: f64,
    /// m, root mean square over the output samples.
    pub rms_m: f64,
    /// m, error at the last sample.
    pub final_m: f64,
    /// s, time of the largest error.
    pub t_of_max_s: f64,
}

/// Residual vibration in the settle window after the motion.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Residual {
    /// m, half the peak-to-peak tip deviation in the settle window, the
    /// larger of the x and y components.
    pub amplitude_m: f64,
    /// s, from the end of the motion until the tip stays within
    /// [`SETTLE_BAND_M`] of its final rest (the last sample); `null` when it
    /// never does within the window.
    pub settling_time_s: Option<f64>,
    /// s, length of the settle window.
    pub window_s: f64,
}

/// m, the settling band of `settling_time_s` (interface.md).
pub const SETTLE_BAND_M: f64 = 0.02;

/// Tip error statistics from `(t, tip, plan_tip)` samples.
pub fn tip_error(t: &[f64], tip: &[[f64; 2]], plan: &[[f64; 2]]) -> TipError {
    let mut max_m: f64 = 0.0;
    let mut t_of_max_s = 0.0;
    let mut sum = 0.0;
    let mut last = 0.0;
    for k in 0..t.len() {
        let e = (tip[k][0] - plan[k][0]).hypot(tip[k][1] - plan[k][1]);
        if e > max_m {
            max_m = e;
            t_of_max_s = t[k];
        }
        sum += e * e;
        last = e;
    }
    TipError {
        max_m,
        rms_m: (sum / t.len().max(1) as f64).sqrt(),
        final_m: last,
        t_of_max_s,
    }
}

/// Residual vibration of the tip for samples with `t >= motion_end`.
pub fn residual(t: &[f64], tip: &[[f64; 2]], motion_end: f64) -> Residual {
    let idx: Vec<usize> = (0..t.len())
        .filter(|&k| t[k] >= motion_end - 1e-9)
        .collect();
    let window_s = match (idx.first(), idx.last()) {
        (Some(&a), Some(&b)) => t[b] - t[a],
        _ => 0.0,
    };
    if idx.len() < 2 {
        return Residual {
            amplitude_m: 0.0,
            settling_time_s: Some(0.0),
            window_s,
        };
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for &k in &idx {
        for c in 0..2 {
            lo[c] = lo[c].min(tip[k][c]);
            hi[c] = hi[c].max(tip[k][c]);
        }
    }
    let amplitude_m = 0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let rest = tip[*idx.last().expect("non-empty")];
    let outside = idx
        .iter()
        .rev()
        .find(|&&k| (tip[k][0] - rest[0]).hypot(tip[k][1] - rest[1]) > SETTLE_BAND_M);
    let settling_time_s = match outside {
        None => Some(0.0),
        Some(&k) if k == *idx.last().expect("non-empty") => None,
        Some(&k) => Some(t[k + 1] - motion_end),
    };
    Residual {
        amplitude_m,
        settling_time_s,
        window_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_of_a_steady_valve_opening_is_its_closed_form() {
        // one cylinder, spool u at constant chamber pressures: Q_A = K_v u
        // sqrt(p_S - p_A) (turbulent, dp >> 1 bar), pump_j = p_S Q_A T,
        // cylinders_j = p_A Q_A T; a second, retracting one: Q_P = -Q_B =
        // K_v |u| sqrt(p_S - p_B), p_in = p_B.
        let b = crate::model::boom::default_boom();
        let p = HydraulicParams::from_spec(
            b.links[0].cylinder.as_ref().unwrap(),
            &b.hydraulics,
            "links[1]",
        )
        .unwrap();
        let (pa, pb, u) = (120e5, 30e5, 0.4);
        let t: Vec<f64> = (0..=100).map(|k| 0.05 * k as f64).collect();
        let states = vec![vec![[pa, pb, u], [pa, pb, -u]]; t.len()];
        let e = hydraulic_energy(&t, &states, &[Some(p), Some(p)], 4.0);
        let qa = p.k_v * u * (p.p_s - pa).sqrt();
        let qb = p.k_v * u * (p.p_s - pb).sqrt();
        let want_pump = p.p_s * (qa + qb) * 4.0;
        let want_cyl = (pa * qa + pb * qb) * 4.0;
        assert!((e.pump_j.unwrap() / want_pump - 1.0).abs() < 1e-3, "{e:?}");
        assert!(
            (e.cylinders_j.unwrap() / want_cyl - 1.0).abs() < 1e-3,
            "{e:?}"
        );
        // no hydraulic joint: no energy
        let none = hydraulic_energy(&t, &states, &[None, None], 4.0);
        assert_eq!(none.pump_j, None);
    }

    #[test]
    fn residual_of_a_decaying_oscillation() {
        // x = 0.1 e^{-t} cos(2 pi t) after t = 1 (motion end)
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let tip: Vec<[f64; 2]> = t
            .iter()
            .map(|&t| {
                let a = if t < 1.0 {
                    0.0
                } else {
                    0.1 * (-(t - 1.0)).exp() * (2.0 * std::f64::consts::PI * (t - 1.0)).cos()
                };
                [a, 0.0]
            })
            .collect();
        let r = residual(&t, &tip, 1.0);
        // peak +0.1 at t' = 0; trough where tan(2 pi t') = -1/(2 pi)
        let pi = std::f64::consts::PI;
        let tt = (pi - (1.0 / (2.0 * pi)).atan()) / (2.0 * pi);
        let expect = 0.5 * (0.1 - 0.1 * (-tt).exp() * (2.0 * pi * tt).cos());
        assert!((r.amplitude_m - expect).abs() < 2e-4, "{}", r.amplitude_m);
        // envelope 0.1 e^{-t'} < 0.02 after t' = ln 5 = 1.609; the last exceedance is near a peak
        let ts = r.settling_time_s.unwrap();
        assert!(ts > 0.9 && ts < 1.62, "{ts}");
        assert!((r.window_s - 9.0).abs() < 1e-9);
    }

    #[test]
    fn tip_error_of_constant_offset() {
        let t = [0.0, 1.0, 2.0];
        let a = [[0.0, 0.0]; 3];
        let b = [[0.03, 0.04]; 3];
        let e = tip_error(&t, &a, &b);
        assert!(
            (e.max_m - 0.05).abs() < 1e-15
                && (e.rms_m - 0.05).abs() < 1e-15
                && (e.final_m - 0.05).abs() < 1e-15
        );
    }
}
