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
///
/// The tip's deviation in the window is split into a slow trend (the
/// tracking error creeping to rest) and the ringing about it; see
/// [`detrend`] for the low-pass that separates them.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Residual {
    /// m, half the peak-to-peak tip deviation in the settle window, the
    /// larger of the x and y components.
    pub amplitude_m: f64,
    /// m, half the peak-to-peak of `tip - trend` in the settle window, the
    /// larger of the x and y components: the ringing with the creep removed.
    pub ringing_m: f64,
    /// m, how far the trend moves in the settle window: `max - min` of each
    /// component of the trend, the larger of x and y.
    pub creep_m: f64,
    /// Hz, the first natural frequency the trend's low-pass is set from.
    pub first_hz: f64,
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

/// Cut-off of the trend's low-pass as a fraction of the first frequency:
/// `f_c = f_1 / 4`. Forward and backward, the second-order Butterworth
/// passes `|H(f)|^2 = 1 / (1 + (f / f_c)^4)`: 0.4 % at `f_1`, 0.9 % at
/// `0.8 f_1`, and a time constant `sqrt(2) / (2 pi f_c) = 0.9 / f_1`.
pub const TREND_CUTOFF_RATIO: f64 = 0.3333333333333333;

/// The settle window's tip split into trend and ringing: `tip = trend +
/// ringing` sample by sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detrended {
    /// s, the window's sample times.
    pub t: Vec<f64>,
    /// m, the slow trend of the tip (world frame, x and y).
    pub trend: Vec<[f64; 2]>,
    /// m, `tip - trend`.
    pub ringing: Vec<[f64; 2]>,
}

/// Second-order Butterworth low-pass (bilinear transform, pre-warped) at
/// `fc_hz` for a sample step `dt`, run once forward over `x` from a
/// steady state at `x[0]`.
///
/// Hand-rolled: none of the project's dependencies filters signals, and the
/// biquad is the closed form `H(z) = b (1 + z^-1)^2 / (1 + a1 z^-1 + a2
/// z^-2)` with `K = tan(pi f_c dt)`, `b = K^2 / (1 + sqrt2 K + K^2)`,
/// `a1 = 2 (K^2 - 1) / (1 + sqrt2 K + K^2)`, `a2 = (1 - sqrt2 K + K^2) /
/// (1 + sqrt2 K + K^2)`; its magnitude is tested against the analytic one.
fn butter2(x: &[f64], fc_hz: f64, dt: f64) -> Vec<f64> {
    let k = (std::f64::consts::PI * fc_hz * dt).tan();
    let r2 = std::f64::consts::SQRT_2;
    let n = 1.0 + r2 * k + k * k;
    let b0 = k * k / n;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) / n;
    let a2 = (1.0 - r2 * k + k * k) / n;
    let x0 = x.first().copied().unwrap_or(0.0);
    let (mut x1, mut x2, mut y1, mut y2) = (x0, x0, x0, x0);
    x.iter()
        .map(|&v| {
            let y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1, y2, y1) = (x1, v, y1, y);
            y
        })
        .collect()
}

/// Mean of `x[a..b]`.
fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// Zero-phase (forward-backward) [`butter2`] of `x` padded with `pad`
/// samples at each end: `left[j]` is sample `-j`, `right[j]` sample
/// `n - 1 + j` (`j = 1..=pad`, index 0 unused).
fn filtfilt_padded(x: &[f64], left: &[f64], right: &[f64], fc_hz: f64, dt: f64) -> Vec<f64> {
    let (n, pad) = (x.len(), left.len() - 1);
    let mut y: Vec<f64> = left[1..].iter().rev().copied().collect();
    y.extend_from_slice(x);
    y.extend_from_slice(&right[1..]);
    let f = butter2(&y, fc_hz, dt);
    let mut b: Vec<f64> = butter2(&f.into_iter().rev().collect::<Vec<_>>(), fc_hz, dt);
    b.reverse();
    b[pad..pad + n].to_vec()
}

/// Trend of one component `x` (uniform step `dt`) with the first-mode
/// period `p` samples: zero-phase (forward-backward) second-order
/// Butterworth at `f_c` ([`TREND_CUTOFF_RATIO`] `f_1`), the signal padded at
/// each end so that the filter neither starts with a jump nor bends the
/// trend there. With `T` the current trend, the pad before the first sample
/// is `x_pad(-j) = 2 T(0) - T(j) + r(i)`, `r = x - T`, `i = (-j) mod p`:
/// the trend continued by its point reflection (it keeps its slope; no
/// second-order bias at the edge) and the ringing by repeating its first
/// whole period backwards (no jump and no kink, whatever its phase); the
/// same at the last sample. The first
/// `T` is the straight line through the means of the first two whole
/// periods at each end (a whole period's mean holds no ringing at `f_1`);
/// one more pass pads about the filtered trend. Shorter than two periods:
/// the least-squares line.
fn trend_1d(x: &[f64], dt: f64, fc_hz: f64, p: usize) -> Vec<f64> {
    let n = x.len();
    if p == 0 || n < 2 * p + 1 {
        let tm = 0.5 * (n as f64 - 1.0);
        let xm = mean(x);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (k, v) in x.iter().enumerate() {
            sxy += (k as f64 - tm) * (v - xm);
            sxx += (k as f64 - tm).powi(2);
        }
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        return (0..n).map(|k| xm + slope * (k as f64 - tm)).collect();
    }
    // Line at one end of `y`: value at its sample 0 and slope per sample,
    // from the means of y[0..p] (centred at (p - 1) / 2) and y[p..2p].
    let end_line = |y: &[f64]| {
        let (m1, m2) = (mean(&y[..p]), mean(&y[p..2 * p]));
        let slope = (m2 - m1) / p as f64;
        (m1 - slope * 0.5 * (p as f64 - 1.0), slope)
    };
    // About five time constants of the filter (0.225 / f_c each), at most
    // the signal's length (the reflection needs the samples).
    let pad = ((1.2 / (fc_hz * dt)).ceil() as usize).min(n - 1);
    let rev: Vec<f64> = x.iter().rev().copied().collect();
    let reflect = |y: &[f64], tr: &dyn Fn(usize) -> f64| -> Vec<f64> {
        (0..=pad)
            .map(|j| {
                let i = (p - j % p) % p;
                2.0 * tr(0) - tr(j) + y[i] - tr(i)
            })
            .collect()
    };
    let ((c0, s0), (c1, s1)) = (end_line(x), end_line(&rev));
    let trend = filtfilt_padded(
        x,
        &reflect(x, &|j| c0 + s0 * j as f64),
        &reflect(&rev, &|j| c1 + s1 * j as f64),
        fc_hz,
        dt,
    );
    // One refinement: the same reflection about the filtered trend (it
    // keeps a curved trend's bend at the edge).
    let left = reflect(x, &|j| trend[j]);
    let right = reflect(&rev, &|j| trend[n - 1 - j]);
    filtfilt_padded(x, &left, &right, fc_hz, dt)
}

/// Split the tip in the settle window (`t >= motion_end`) into its slow
/// trend and the ringing about it, with the first natural frequency `f1_hz`
/// (Hz) of the pose at rest: see [`trend_1d`]. The window's samples are
/// taken as uniformly spaced at their mean step.
pub fn detrend(t: &[f64], tip: &[[f64; 2]], motion_end: f64, f1_hz: f64) -> Detrended {
    let idx: Vec<usize> = (0..t.len())
        .filter(|&k| t[k] >= motion_end - 1e-9)
        .collect();
    let tw: Vec<f64> = idx.iter().map(|&k| t[k]).collect();
    let n = tw.len();
    if n < 2 {
        return Detrended {
            trend: idx.iter().map(|&k| tip[k]).collect(),
            ringing: vec![[0.0; 2]; n],
            t: tw,
        };
    }
    let dt = (tw[n - 1] - tw[0]) / (n - 1) as f64;
    let (fc, p) = if f1_hz.is_finite() && f1_hz > 0.0 && dt > 0.0 {
        (
            TREND_CUTOFF_RATIO * f1_hz,
            (1.0 / (f1_hz * dt)).round() as usize,
        )
    } else {
        (0.0, 0)
    };
    let comp: Vec<Vec<f64>> = (0..2)
        .map(|c| {
            let x: Vec<f64> = idx.iter().map(|&k| tip[k][c]).collect();
            trend_1d(&x, dt, fc, p)
        })
        .collect();
    let trend: Vec<[f64; 2]> = (0..n).map(|k| [comp[0][k], comp[1][k]]).collect();
    let ringing = idx
        .iter()
        .zip(&trend)
        .map(|(&k, tr)| [tip[k][0] - tr[0], tip[k][1] - tr[1]])
        .collect();
    Detrended {
        t: tw,
        trend,
        ringing,
    }
}

/// Half the peak-to-peak of `p`, the larger of its two components.
fn half_range(p: &[[f64; 2]]) -> f64 {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for v in p {
        for c in 0..2 {
            lo[c] = lo[c].min(v[c]);
            hi[c] = hi[c].max(v[c]);
        }
    }
    if p.is_empty() {
        return 0.0;
    }
    0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1])
}

/// Residual vibration of the tip for samples with `t >= motion_end`;
/// `f1_hz` is the first natural frequency at rest (the trend's low-pass,
/// [`detrend`]).
pub fn residual(t: &[f64], tip: &[[f64; 2]], motion_end: f64, f1_hz: f64) -> Residual {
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
            ringing_m: 0.0,
            creep_m: 0.0,
            first_hz: f1_hz,
            settling_time_s: Some(0.0),
            window_s,
        };
    }
    let window: Vec<[f64; 2]> = idx.iter().map(|&k| tip[k]).collect();
    let amplitude_m = half_range(&window);
    let d = detrend(t, tip, motion_end, f1_hz);
    let ringing_m = half_range(&d.ringing);
    let creep_m = 2.0 * half_range(&d.trend);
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
        ringing_m,
        creep_m,
        first_hz: f1_hz,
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
        let b = crate::config::default_boom();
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
        let r = residual(&t, &tip, 1.0, 1.0);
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

    /// Half peak-to-peak of a sampled scalar.
    fn half_pp(x: &[f64]) -> f64 {
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        0.5 * (hi - lo)
    }

    #[test]
    fn butterworth_has_the_analytic_magnitude() {
        // forward-backward: |H|^2 = 1 / (1 + (f / fc)^4) (bilinear: f warped)
        let (dt, fc) = (0.01, 0.125);
        for f in [0.0625, 0.125, 0.5] {
            let x: Vec<f64> = (0..20000)
                .map(|k| (2.0 * std::f64::consts::PI * f * k as f64 * dt).sin())
                .collect();
            let y = butter2(&x, fc, dt);
            let mut z = butter2(&y.into_iter().rev().collect::<Vec<_>>(), fc, dt);
            z.reverse();
            let got = half_pp(&z[8000..12000]);
            let warp = |f: f64| (std::f64::consts::PI * f * dt).tan();
            let want = 1.0 / (1.0 + (warp(f) / warp(fc)).powi(4));
            assert!(
                (got - want).abs() < 2e-3 * want.max(0.01),
                "f {f}: {got} vs {want}"
            );
        }
    }

    /// Ringing `a e^{-zeta w t} cos(w_d t + phase)` at the first frequency
    /// on a creep `c (1 - e^{-t / tau})`, in y after a motion ending at 2 s.
    fn synthetic(a: f64, phase: f64, c: f64, tau: f64) -> (Vec<f64>, Vec<[f64; 2]>, Vec<f64>) {
        let (f1, zeta) = (0.5, 0.02);
        let w = 2.0 * std::f64::consts::PI * f1;
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let ring: Vec<f64> = t
            .iter()
            .map(|&t| {
                let s = (t - 2.0).max(0.0);
                a * (-zeta * w * s).exp() * (w * (1.0 - zeta * zeta).sqrt() * s + phase).cos()
            })
            .collect();
        let tip = t
            .iter()
            .zip(&ring)
            .map(|(&t, r)| {
                let s = (t - 2.0).max(0.0);
                [12.0 + 0.0004 * s, 4.0 + c * (1.0 - (-s / tau).exp()) + r]
            })
            .collect();
        (t, tip, ring)
    }

    const TAU: f64 = 5.0;

    #[test]
    fn detrending_separates_known_ringing_and_creep() {
        // creep 10 mm (tau 5 s, 2.5 first-mode periods: corner f_1 / 16)
        // under 4 mm of ringing, at phases from cosine to sine at the start
        for phase in [0.0, 0.8, 1.6, 2.4] {
            let (t, tip, ring) = synthetic(0.004, phase, 0.010, TAU);
            let r = residual(&t, &tip, 2.0, 0.5);
            let want_ring = half_pp(&ring[200..]);
            let want_creep = 0.010 * (1.0 - (-8.0f64 / TAU).exp());
            assert!(
                (r.ringing_m - want_ring).abs() < 0.08 * want_ring,
                "phase {phase}: ringing {} vs {want_ring}",
                r.ringing_m
            );
            assert!(
                (r.creep_m - want_creep).abs() < 0.05 * want_creep,
                "phase {phase}: creep {} vs {want_creep}",
                r.creep_m
            );
            // the amplitude mixes both: more than either half
            assert!(r.amplitude_m > r.ringing_m && r.amplitude_m > 0.5 * r.creep_m);
        }
    }

    #[test]
    fn pure_ringing_has_no_creep_and_pure_creep_no_ringing() {
        let (t, tip, ring) = synthetic(0.004, 0.8, 0.0, 1.0);
        let r = residual(&t, &tip, 2.0, 0.5);
        // x creeps 3.2 mm linearly: the trend keeps a ramp exactly
        assert!((r.creep_m - 0.0032).abs() < 1e-4, "{}", r.creep_m);
        assert!((r.ringing_m - half_pp(&ring[200..])).abs() < 0.03 * 0.004);
        let (t, tip, _) = synthetic(0.0, 0.0, 0.010, TAU);
        let r = residual(&t, &tip, 2.0, 0.5);
        assert!(
            r.ringing_m < 0.05 * r.creep_m,
            "{} {}",
            r.ringing_m,
            r.creep_m
        );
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
