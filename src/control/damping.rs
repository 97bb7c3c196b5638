//! Active damping from the cylinder pressures (model.md 7, `[simulation]
//! active_damping`): each hydraulic joint's load-pressure deviation from the
//! plan, band-passed around the pose's first frequencies, fed into its spool
//! command.
//!
//! ```text
//! p_L   = (F_p - F_plan) / A_A                  load-pressure deviation (Pa), F_p = A_A p_A - A_B p_B
//! w'    = w_h (p_L - w)                         slow trend: static load and manoeuvre
//! v'    = w_l ((p_L - w) - v)                   band-passed load pressure
//! s     = v + (LEAD / w_1) v'                  band-passed load pressure with phase lead at w_1
//! u_ad  = -g (|r| / r_ref)^2 A_A s / F_ext      spool added to the law of [`super::spool`]
//! ```
//!
//! - `F_plan` (N): the planned cylinder force plus the friction at the
//!   planned stroke rate (what the load-pressure feedback compares with,
//!   [`super::spool`]). Filtering `F_p` itself let the planned manoeuvre's
//!   load changes near `f_1` through the band-pass, and the term fought the
//!   feed-forward (the `optimal` column's creep 50 -> 206 mm at `g = 2`;
//!   with the deviation 70 mm);
//! - `w`, `v` (Pa): two filter states per hydraulic joint, ODE states of the
//!   coupled system (appended after the mechanical and hydraulic ones,
//!   [`crate::sim::coupled`]); `v = H(s) p_L` with the band-pass
//!   `H(s) = s w_l / ((s + w_h)(s + w_l))`, unit gain and zero phase at
//!   `sqrt(w_h w_l)`;
//! - corners scheduled with the pose: `w_h = 2 pi f_1 / HIGH_PASS_RATIO`
//!   (well below the first frequency: the static load and the slow
//!   manoeuvre pass into `w`, not `v`) and `w_l = LOW_PASS_RATIO 2 pi f_2`
//!   (above the second), `f_1, f_2` (Hz) the first two natural frequencies of
//!   the planned pose with the oil-column joint stiffness (model.md 5c),
//!   taken at [`SCHEDULE_POSES`] poses along the plan and interpolated in
//!   time;
//! - lead: `s = (1 + s LEAD / w_1) v`, `w_1 = 2 pi f_1 = HIGH_PASS_RATIO
//!   w_h`, with `v'` the low-pass state's own rate (no further state): `atan
//!   LEAD` (27 deg) ahead of the band-pass at the first mode, flat at
//!   `LEAD w_l / w_1` (about 2.6 with `f_2 ~ 3.5 f_1`) above `w_l`. The
//!   spool, the oil column and the position loop lag the term at the first
//!   mode; the lead puts the cylinder's yielding back on the mode's
//!   velocity;
//! - `g` (dimensionless, `[simulation] active_damping`, 0 = off): scaled by
//!   the extending force available `F_ext = p_S A_A - p_T A_B` like the
//!   load-pressure feedback `K_F`, and by `(|r| / r_ref)^2` with the pose
//!   (`r` the moment arm, `r_ref` the gain schedule's, [`super::spool`]): the
//!   spool drives the stroke, `y' ~ u`, so a stroke rate `y' = -G F` is a
//!   joint rate `alpha' = -(G / r^2) tau`; the square keeps that rotational
//!   damper the same at every pose.
//!
//! Sign: a force above the planned one's trend retracts the cylinder (`F y' < 0` on
//! average over a cycle of the mode): the cylinder yields to the boom's
//! elastic swing and takes energy out of it, as a damper in series with the
//! oil column and the structure. The band-pass has about zero phase at the
//! first mode (+18 deg from the high-pass, -14 deg from the low-pass with the
//! default ratios and `f_2 ~ 3.5 f_1`), the lead adds 27 deg; the closed
//! loop's damping ratio with and without it is `pose`'s `closed_loop`
//! ([`crate::sim::linear`]).
//!
//! What limits the gain: a cylinder that yields to its load also yields to
//! the rigid boom's inertia under the position loop's own corrections, `y' =
//! -K y - G m y''` below the first mode, a pair at `sqrt(K / (G m))` with
//! damping `1 / (2 sqrt(K G m))`: the closed loop's first mode moves down
//! from the first frequency towards the high-pass corner and loses damping
//! as `g` grows (docs/decisions.md), and that slow pair, not the oil column
//! or the valve, is the one that runs off at large gains.

/// `w_h = 2 pi f_1 / HIGH_PASS_RATIO`.
pub const HIGH_PASS_RATIO: f64 = 3.0;

/// `w_l = LOW_PASS_RATIO 2 pi f_2`.
pub const LOW_PASS_RATIO: f64 = 1.5;

/// Lead of the term at the first mode: `s = v + (LEAD / w_1) v'`.
pub const LEAD: f64 = 0.5;

/// Poses along the plan (evenly in time) where `f_1, f_2` are taken.
pub const SCHEDULE_POSES: usize = 12;

/// Filter states of one joint: `[w, v]` (Pa).
pub type FilterState = [f64; 2];

/// The pose's filter corners over a plan: `(t, w_h, w_l)` (s, rad/s, rad/s)
/// at increasing `t`, linear between, held outside.
#[derive(Debug, Clone, PartialEq)]
pub struct Corners {
    /// `(t, w_h, w_l)`.
    pub at: Vec<(f64, f64, f64)>,
}

impl Corners {
    /// From the first two frequencies `(t, f_1, f_2)` (s, Hz, Hz) of the
    /// planned poses.
    pub fn from_frequencies(f: &[(f64, f64, f64)]) -> Self {
        Self {
            at: f
                .iter()
                .map(|&(t, f1, f2)| {
                    let tau = std::f64::consts::TAU;
                    (t, tau * f1 / HIGH_PASS_RATIO, LOW_PASS_RATIO * tau * f2)
                })
                .collect(),
        }
    }

    /// `(w_h, w_l)` (rad/s) at time `t` (s).
    pub fn at(&self, t: f64) -> (f64, f64) {
        let a = &self.at;
        let k = a.partition_point(|p| p.0 <= t);
        if k == 0 {
            return (a[0].1, a[0].2);
        }
        if k >= a.len() {
            let l = a[a.len() - 1];
            return (l.1, l.2);
        }
        let (p, q) = (a[k - 1], a[k]);
        let s = (t - p.0) / (q.0 - p.0);
        (p.1 + s * (q.1 - p.1), p.2 + s * (q.2 - p.2))
    }
}

/// Rates `[w', v']` (Pa/s) of the filter states `x` with the load pressure
/// `p_l` (Pa) and the corners `(w_h, w_l)` (rad/s): the module's equations.
#[inline]
pub fn filter_rates(x: &FilterState, p_l: f64, corners: (f64, f64)) -> FilterState {
    let (wh, wl) = corners;
    let hp = p_l - x[0];
    [wh * hp, wl * (hp - x[1])]
}

/// The term's signal `s = v + (LEAD / w_1) v'` (Pa) from the filter states
/// `x`, their rates `rates` ([`filter_rates`]) and the corners `(w_h, w_l)`
/// (rad/s): the band-passed load pressure with the lead at `w_1 =
/// HIGH_PASS_RATIO w_h`.
#[inline]
pub fn signal(x: &FilterState, rates: &FilterState, corners: (f64, f64)) -> f64 {
    x[1] + LEAD / (HIGH_PASS_RATIO * corners.0) * rates[1]
}

/// Filter states at rest under a steady load pressure `p_l` (Pa): the trend
/// at `p_l`, nothing band-passed.
pub fn rest_state(p_l: f64) -> FilterState {
    [p_l, 0.0]
}

/// Spool `u_ad` added by the term: `-g (|r| / r_ref)^2 A_A s / F_ext` with
/// the gain `gain` (`g`), the moment arm `r` and reference arm `r_ref` (m),
/// the piston area `area_a` (m^2), the term's signal `v` (Pa, [`signal`])
/// and the available force `f_ext` (N).
#[inline]
pub fn spool(gain: f64, r: f64, r_ref: f64, area_a: f64, v: f64, f_ext: f64) -> f64 {
    let sched = r / r_ref;
    -gain * sched * sched * area_a * v / f_ext
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates the filter over `t_end` s (classic RK4, step `dt`) on the
    /// load pressure `p(t)` from rest at `p(0)`: the band-passed output.
    fn run(p: impl Fn(f64) -> f64, corners: (f64, f64), t_end: f64) -> Vec<(f64, f64)> {
        run_both(p, corners, t_end)
            .into_iter()
            .map(|(t, v, _)| (t, v))
            .collect()
    }

    /// [`run`] with the term's signal: `(t, v, s)`.
    fn run_both(p: impl Fn(f64) -> f64, corners: (f64, f64), t_end: f64) -> Vec<(f64, f64, f64)> {
        let dt = 1e-3;
        let mut x = rest_state(p(0.0));
        let mut out = vec![];
        let mut t = 0.0;
        while t < t_end {
            let f = |t: f64, x: &FilterState| filter_rates(x, p(t), corners);
            let k1 = f(t, &x);
            let step =
                |x: &FilterState, k: &FilterState, h: f64| [x[0] + h * k[0], x[1] + h * k[1]];
            let k2 = f(t + 0.5 * dt, &step(&x, &k1, 0.5 * dt));
            let k3 = f(t + 0.5 * dt, &step(&x, &k2, 0.5 * dt));
            let k4 = f(t + dt, &step(&x, &k3, dt));
            for j in 0..2 {
                x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
            t += dt;
            out.push((t, x[1], signal(&x, &f(t, &x), corners)));
        }
        out
    }

    /// Amplitude and phase (rad) of the component at `w` of `y` over the
    /// samples with `t >= t0` (a whole number of periods).
    fn harmonic(y: &[(f64, f64)], w: f64, t0: f64) -> (f64, f64) {
        let period = std::f64::consts::TAU / w;
        let t_end = y.last().unwrap().0;
        let t1 = t0 + ((t_end - t0) / period).floor() * period;
        let (mut c, mut s, mut n) = (0.0, 0.0, 0.0);
        for &(t, v) in y.iter().filter(|p| p.0 >= t0 && p.0 < t1) {
            c += v * (w * t).cos();
            s += v * (w * t).sin();
            n += 1.0;
        }
        let (c, s) = (2.0 * c / n, 2.0 * s / n);
        (c.hypot(s), c.atan2(s))
    }

    /// On a load pressure made of a static load (200 bar), a slow manoeuvre
    /// (a 20 bar ramp over 10 s), the first mode (1 bar at f_1 = 0.45 Hz) and
    /// the oil column (1 bar at 12 Hz), the band-pass keeps the first mode
    /// (gain within 10 % of one, phase within 25 deg), drops the oil column
    /// (below 30 %) and the static load (below 1 % of the ramp once the ramp
    /// has ended), and passes the ramp while it runs as the first-order
    /// high-pass does, as its rate over `w_h`.
    #[test]
    fn the_band_pass_keeps_the_first_mode_and_drops_the_load_and_the_oil_column() {
        let (f1, f2) = (0.45, 1.6);
        let c = Corners::from_frequencies(&[(0.0, f1, f2)]).at(3.0);
        let w1 = std::f64::consts::TAU * f1;
        let w_oil = std::f64::consts::TAU * 12.0;
        let tone = |w: f64| {
            let y = run(move |t| 1e5 * (w * t).sin(), c, 40.0);
            harmonic(&y, w, 20.0)
        };
        let (g1, ph1) = tone(w1);
        assert!((g1 / 1e5 - 1.0).abs() < 0.1, "first mode gain {}", g1 / 1e5);
        assert!(ph1.abs() < 25f64.to_radians(), "first mode phase {ph1} rad");
        let (g_oil, _) = tone(w_oil);
        assert!(g_oil / 1e5 < 0.3, "oil column gain {}", g_oil / 1e5);
        let y = run(|t| 200e5 + 2e5 * t.min(10.0), c, 25.0);
        let worst = |a: f64, b: f64| {
            y.iter()
                .filter(|p| p.0 > a && p.0 < b)
                .map(|p| p.1.abs())
                .fold(0.0, f64::max)
        };
        let during = worst(8.0, 10.0);
        assert!(
            (during / (2e5 / c.0) - 1.0).abs() < 0.1,
            "ramp passes {during} Pa against a / w_h = {} Pa",
            2e5 / c.0
        );
        let after = worst(20.0, 25.0);
        assert!(after < 0.01 * 20e5, "the static load leaves {after} Pa");
    }

    /// The lead: at the first mode the signal is `atan LEAD` (27 deg) ahead
    /// of the band-passed load pressure and `sqrt(1 + LEAD^2)` larger (within
    /// 3 deg and 5 %); at the oil column (12 Hz) it stays below
    /// `LEAD w_l / w_1` (flat above the low-pass corner, not rising).
    #[test]
    fn the_lead_advances_the_first_mode_and_stays_flat_at_the_oil_column() {
        let (f1, f2) = (0.45, 1.6);
        let c = Corners::from_frequencies(&[(0.0, f1, f2)]).at(3.0);
        let tone = |w: f64| {
            let y = run_both(move |t| 1e5 * (w * t).sin(), c, 40.0);
            let v: Vec<(f64, f64)> = y.iter().map(|p| (p.0, p.1)).collect();
            let s: Vec<(f64, f64)> = y.iter().map(|p| (p.0, p.2)).collect();
            (harmonic(&v, w, 20.0), harmonic(&s, w, 20.0))
        };
        let w1 = std::f64::consts::TAU * f1;
        let ((gv, pv), (gs, ps)) = tone(w1);
        let lead = (ps - pv).to_degrees();
        assert!(
            (lead - LEAD.atan().to_degrees()).abs() < 3.0,
            "lead {lead} deg at f_1"
        );
        assert!(
            (gs / gv / LEAD.hypot(1.0) - 1.0).abs() < 0.05,
            "gain {} of the lead at f_1",
            gs / gv
        );
        let (_, (g_oil, _)) = tone(std::f64::consts::TAU * 12.0);
        let flat = LEAD * c.1 / w1;
        assert!(
            g_oil / 1e5 < flat && g_oil / 1e5 > 0.5 * flat,
            "oil column gain {} against {flat}",
            g_oil / 1e5
        );
    }

    #[test]
    fn the_term_opposes_the_band_passed_load_and_scales_with_the_arm_squared() {
        let u = spool(1.0, 0.5, 1.0, 0.04, 1e5, 1.3e6);
        assert!(u < 0.0);
        assert!((u - -0.25 * 0.04 * 1e5 / 1.3e6).abs() < 1e-12);
        assert_eq!(spool(1.0, -0.5, 1.0, 0.04, 1e5, 1.3e6), u);
        assert_eq!(spool(0.0, 0.5, 1.0, 0.04, 1e5, 1.3e6), 0.0);
    }

    #[test]
    fn corners_interpolate_in_time_and_hold_outside() {
        let c = Corners::from_frequencies(&[(0.0, 0.3, 1.2), (10.0, 0.6, 2.4)]);
        let tau = std::f64::consts::TAU;
        let (h, l) = c.at(5.0);
        assert!((h - tau * 0.45 / HIGH_PASS_RATIO).abs() < 1e-12);
        assert!((l - LOW_PASS_RATIO * tau * 1.8).abs() < 1e-12);
        assert_eq!(c.at(-1.0), c.at(0.0));
        assert_eq!(c.at(20.0), c.at(10.0));
    }
}
