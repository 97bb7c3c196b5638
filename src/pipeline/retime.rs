//! The force re-timing loop of the time-law stage (model.md 7b): a law is
//! produced on the time-law constraints plus the quasi-static cylinder force
//! rows, sampled at the output step, re-checked against every limit on those
//! samples and against the flexible inverse dynamics' forces; where either
//! is exceeded the law is made slower and produced again.

use super::stages::JointSeries;
use crate::config::{BoomSpec, Profile};
use crate::control::feedforward::steady_metering;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::HydraulicParams;
use crate::model::Model;
use crate::model::Workspace;
use crate::model::modal::{JointCondition, frequencies};
use crate::model::statics::equilibrium;
use crate::plan::path::Resampled;
use crate::sim::inverse::{InverseDynamics, JointMotion, QuasiStatic, inverse_dynamics};
use crate::timing::{
    self, ConstraintKind, Constraints, JointPath, LimitUse, ProfileKind, ShapedOptions, Shaper,
    Status, TimeLaw, TimeSample, Timed, stroke_speed_name,
};

/// Most laws produced (the first one and its slower re-timings) before the
/// stage gives up with the last excess.
pub const ATTEMPTS: usize = 8;

/// A flexible force peak counts as an excess above `force_margin (1 +
/// FORCE_TOLERANCE)` (the quasi-static rows hold the margin exactly; the
/// flexible inverse dynamics differ from them by its elastic part).
pub const FORCE_TOLERANCE: f64 = 1e-3;

/// After a sampled re-check finds a limit exceeded by the ratio `u > 1`,
/// every limit is tightened to `min(RECHECK_TARGET / u, RECHECK_TARGET)` of
/// what it was.
pub const RECHECK_TARGET: f64 = 0.98;

/// After a flexible force excess with peak ratio `p`, the dynamic share of
/// every force row is scaled by `FLEX_STEP min(force_margin / p,
/// FLEX_STEP_CAP)`.
pub const FLEX_STEP: f64 = 0.9;

/// Upper bound of the factor `force_margin / p` of [`FLEX_STEP`] (each
/// re-timing shrinks the dynamic share by at least 1 %).
pub const FLEX_STEP_CAP: f64 = 0.99;

/// The dynamic share is not scaled below this fraction: a smaller one leaves
/// the law crawling without removing the elastic part of the excess.
pub const MIN_FORCE_SCALE: f64 = 0.05;

/// A flexible force peak within this many periods of the first mode from
/// the start is the onset's transient (the law's first acceleration steps
/// ringing the boom's modes, model.md 7b): it is answered by slowing the
/// onset alone ([`onset_slowdown`]).
pub const ONSET_PERIODS: f64 = 1.0;

/// Share of the onset slow-down's estimate kept as a margin: the onset's
/// acceleration is capped at `ONSET_STEP (margin - h) / (p - h)` of what it
/// was.
pub const ONSET_STEP: f64 = 0.95;

/// Name of the onset's acceleration row ([`onset_slowdown`]).
pub const ONSET_ROW: &str = "onset acceleration";

/// The local answer to a flexible force excess at the motion's onset: the
/// peak ratio `peak` (`> margin`) of a cylinder whose holding ratio there
/// is `holding` (in the peak's direction, model.md 7b) at `t_peak`, within
/// [`ONSET_PERIODS`] of the first mode's `period` (s) from the start. The
/// elastic ringing the joints' motion excites grows with the steps of the
/// law's acceleration `s''` (the quasi-static force rows see only its rigid
/// part, often a small share of the ringing), so `|s''|` is capped at
/// `ONSET_STEP (margin - holding) / (peak - holding)` (at most
/// [`FLEX_STEP_CAP`]) of the largest `|s''|` the law `samples` used up to
/// a quarter period after the peak, at the grid points `grid` (m) the law
/// reaches by then, and nowhere else (`cap`, m/s^2 per grid point, only
/// lowered). Returns false (nothing changed) for a peak outside the onset.
#[allow(clippy::too_many_arguments)]
pub fn onset_slowdown(
    grid: &[f64],
    samples: &[TimeSample],
    t_peak: f64,
    period: f64,
    peak: f64,
    holding: f64,
    margin: f64,
    cap: &mut [f64],
) -> bool {
    if !(period.is_finite() && period > 0.0) || t_peak > ONSET_PERIODS * period || peak <= margin {
        return false;
    }
    let gamma = (ONSET_STEP * (margin - holding) / (peak - holding)).min(FLEX_STEP_CAP);
    let until = t_peak + 0.25 * period;
    let within: Vec<&TimeSample> = samples.iter().take_while(|x| x.t <= until).collect();
    let used = within.iter().map(|x| x.sddot.abs()).fold(0.0, f64::max);
    let Some(last) = within.last() else {
        return false;
    };
    if !(gamma > 0.0 && used > 0.0) {
        return false;
    }
    for (c, _) in cap.iter_mut().zip(grid).filter(|(_, g)| **g <= last.s) {
        *c = c.min(gamma * used);
    }
    true
}

/// Most modes a law is smoothed for ([`smoother`], one cascaded stage
/// each) before a flexible force excess is answered by slowing the force
/// rows.
pub const SMOOTHED_MODES: usize = 1;

/// Impulses of the [`smoother`]: the law's `s''` changes in this many equal
/// steps spread over one period of the mode, each `1 / SMOOTHER_IMPULSES`
/// of the unsmoothed law's step.
pub const SMOOTHER_IMPULSES: usize = 16;

/// The smoother answering a flexible force excess after the onset (model.md
/// 7b): [`SMOOTHER_IMPULSES`] equal impulses `1 / N` at `t_j = j T_1 / N`,
/// `T_1 = 1 / f_hz` the period of the joints-held mode that rings at the
/// excess. Convolved with a law, it averages the law's states over the
/// window `[t - T_1 (N - 1) / N, t]`: each step of `s''` becomes a
/// staircase of `N` steps over one period (the moving average of `s''`,
/// continuous in the limit of many impulses, its jerk bounded by the step
/// over `T_1`), which leaves no vibration of that mode behind (the impulses'
/// sum `sum_j e^{-i w t_j} / N` vanishes at `w = 2 pi / T_1`, and falls as
/// `1 / (pi f T_1)` above it), where the slow-downs of the force rows
/// keep their own steps of `s''` and ring the mode anew at their edges.
/// It adds `T_1 (N - 1) / N` to the motion.
pub fn smoother(f_hz: f64) -> Shaper {
    let n = SMOOTHER_IMPULSES;
    let step = 1.0 / (f_hz * n as f64);
    Shaper {
        impulses: (0..n).map(|j| (j as f64 * step, 1.0 / n as f64)).collect(),
        design_hz: vec![f_hz],
        kinds: vec!["moving average"],
        damping_ratio: 0.0,
    }
}

/// `timed` convolved with the smoother `sm` ([`smoother`]): the law, its
/// duration, its ratio to the time-optimal one and its shaper (the law's
/// own cascaded with `sm`) updated, and a note.
pub fn smoothed(timed: Timed, sm: &Shaper) -> Timed {
    let Timed {
        law,
        mut diagnostics,
    } = timed;
    let law = TimeLaw::shaped(law, sm.impulses.clone());
    let d = &mut diagnostics;
    d.duration = law.duration();
    if let Some(t_opt) = d.optimal_duration {
        let ratio = d.duration / t_opt;
        d.ratio_to_optimal = Some(ratio);
        if let Status::OverBudget { .. } = d.status {
            d.status = Status::OverBudget { ratio };
        }
    }
    d.shaper = Some(match d.shaper.take() {
        Some(sh) => sh.cascade(sm),
        None => sm.clone(),
    });
    d.notes.push(smoothing_note(sm));
    Timed { law, diagnostics }
}

/// The diagnostics' note on the smoother `sm`.
fn smoothing_note(sm: &Shaper) -> String {
    let stages: Vec<String> = sm
        .design_hz
        .iter()
        .map(|f| format!("{:.3} s ({f:.3} Hz)", 1.0 / f))
        .collect();
    format!(
        "law smoothed over one period of each joints-held mode ringing at a flexible force \
         excess: {}",
        stages.join(", ")
    )
}

/// s, the period of the ringing at the force peak `k` of the force ratio
/// series `r` (samples at times `t`): the time between the troughs of `|r|`
/// either side of the peak (the nearest samples where `|r|` stops falling
/// away from it); `None` when either side runs to the end of the series.
pub fn ringing_period(t: &[f64], r: &[f64], k: usize) -> Option<f64> {
    let m = |j: usize| r[j].abs();
    let mut a = k;
    while a > 0 && m(a - 1) <= m(a) {
        a -= 1;
    }
    let mut b = k;
    while b + 1 < r.len() && m(b + 1) <= m(b) {
        b += 1;
    }
    (a > 0 && b + 1 < r.len() && b > a).then(|| t[b] - t[a])
}

/// Hz, the frequency a law is smoothed for ([`smoother`]) after its
/// simulation found a cylinder force excess the plan's flexible inverse
/// dynamics did not (model.md 7b): `ratio` the simulated `|force ratio|`
/// series of the cylinder with the largest one (samples at times `t`),
/// `plan_peak` the plan's largest `|force ratio|`, `margin` the force
/// margin. The inverse dynamics hold the joints on the plan; in the
/// simulation a cylinder near its margin has little of the supply pressure
/// left across its inflow edge, meters the ringing of a joints-held mode
/// poorly and lets its joint swing with it, so the simulated force swing
/// can exceed the plan's (seed 3 problem 125: 41-77 kN against 53-66 kN
/// about a 60 kN hold, at the 2.0 Hz joints-held second mode, the rod
/// chamber at 320-374 bar against a 350 bar supply). That ringing is read
/// at the simulated peak ([`ringing_period`]); `None` when the simulated
/// peak is within `margin (1 + FORCE_TOLERANCE)` or when no period is read
/// there. The plan's own peak `plan_peak` may exceed the margin as well:
/// the re-timing loop lets an excess of elastic ringing through to be
/// judged in the simulation, and when that simulation exceeds the margin
/// too the smoothing is tried (seed 6 problem 80: plan.csv 85.6 %,
/// simulated 86.6 % in the final stop).
pub fn simulated_excess_hz(t: &[f64], ratio: &[f64], plan_peak: f64, margin: f64) -> Option<f64> {
    let limit = margin * (1.0 + FORCE_TOLERANCE);
    let (k, peak) = ratio
        .iter()
        .map(|r| r.abs())
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if !(peak > limit && plan_peak.is_finite()) {
        return None;
    }
    ringing_period(t, ratio, k)
        .filter(|p| *p > 0.0)
        .map(|p| 1.0 / p)
}

/// Hz, the natural frequency with the joints held (the modes the flexible
/// inverse dynamics ring at, model.md 7b) at the pose `alpha` nearest (in
/// ratio) to `hz`, the frequency the ringing shows; `hz` itself when no
/// mode is within a factor 1.5 of it or the statics or the eigenproblem
/// fail.
pub fn held_mode_near(model: &Model, alpha: &[f64], hz: f64) -> f64 {
    let mut ws = Workspace::new(model);
    let Ok(st) = equilibrium(model, &mut ws, alpha) else {
        return hz;
    };
    frequencies(model, &mut ws, &st, &JointCondition::Locked)
        .into_iter()
        .filter(|f| f.is_finite() && *f > 0.0)
        .map(|f| (f, (f / hz).ln().abs()))
        .filter(|(_, d)| *d < 1.5f64.ln())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(hz, |(f, _)| f)
}

/// The force rows of [`with_force_limits`] and, where `cap` is finite, the
/// onset's acceleration row `|s''| <= cap_k` ([`onset_slowdown`]).
pub fn with_onset_cap(
    base: &Constraints,
    rows: &[ForceRow],
    margin: f64,
    scale: Option<&[Vec<f64>]>,
    cap: &[f64],
) -> crate::Result<Constraints> {
    let mut out = with_force_limits(base, rows, margin, scale)?;
    if cap.iter().any(|c| c.is_finite()) {
        let n = cap.len();
        let lo: Vec<f64> = cap.iter().map(|c| -c).collect();
        out.push_second_order(
            ConstraintKind::Other,
            ONSET_ROW,
            &vec![1.0; n],
            &vec![0.0; n],
            &vec![0.0; n],
            &lo,
            cap,
        )?;
    }
    Ok(out)
}

/// The quasi-static force of one cylinder along the grid `s_k` (model.md
/// 7b): `F_i = a_k s'' + b_k s'^2 + c_k` (N), with the available force
/// `lo <= F <= hi` (N, retracting negative).
#[derive(Debug, Clone)]
pub struct ForceRow {
    /// Joint (0-based).
    pub joint: usize,
    /// N s^2/m, `a_i / r_i` per grid point.
    pub a: Vec<f64>,
    /// N s^2/m^2, `b_i / r_i`.
    pub b: Vec<f64>,
    /// N, the holding force `c_i / r_i`.
    pub c: Vec<f64>,
    /// N, available retracting force (negative).
    pub lo: f64,
    /// N, available extending force.
    pub hi: f64,
}

/// The quasi-static force rows of every cylinder joint at the grid points
/// `s` (model.md 7b): the joint torque `tau = a s'' + b s'^2 + c` of
/// [`QuasiStatic`] over the moment arm `r(alpha)`, and the available force
/// in each direction; `cylinders[i]` is joint `i`'s cylinder.
pub fn force_rows(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    jp: &JointPath,
    s: &[f64],
) -> crate::Result<Vec<ForceRow>> {
    let n = model.n;
    let mut qs = QuasiStatic::new(model);
    let mut rows = Vec::new();
    let mut geos = Vec::new();
    for (i, c) in cylinders.iter().enumerate() {
        if let Some(c) = c {
            let (ext, ret) = crate::hydraulics::actuator::available_force(&c.params);
            geos.push(c.geometry);
            rows.push(ForceRow {
                joint: i,
                a: Vec::with_capacity(s.len()),
                b: Vec::with_capacity(s.len()),
                c: Vec::with_capacity(s.len()),
                lo: -ret,
                hi: ext,
            });
        }
    }
    let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for &sk in s {
        jp.eval_into(sk, &mut a, &mut d1, &mut d2);
        let co = qs.coefficients(&a, &d1, &d2)?;
        for (row, g) in rows.iter_mut().zip(&geos) {
            let i = row.joint;
            let r = g.moment_arm(a[i]);
            row.a.push(co.a[i] / r);
            row.b.push(co.b[i] / r);
            row.c.push(co.c[i] / r);
        }
    }
    Ok(rows)
}

/// m/s, the largest stroke speed `|y'| <= cap` in direction `sign` (+1
/// extending, -1 retracting) at which steady metering against the force `f`
/// (N) opens the spool at most `share` of its travel (`[limits]
/// flow_margin`); `cap` when that opening suffices for `cap` itself
/// (bisection, 40 halvings).
pub fn loaded_stroke_speed(p: &HydraulicParams, f: f64, cap: f64, sign: f64, share: f64) -> f64 {
    let opening_ok = |v: f64| {
        let m = steady_metering(p, f, v);
        m.feasible && m.u.abs() <= share
    };
    if !cap.is_finite() || cap <= 0.0 || opening_ok(sign * cap) {
        return cap;
    }
    let (mut lo, mut hi) = (0.0, cap);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if opening_ok(sign * mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Stroke-speed limits under load (model.md 6, 7): the rated speed `Q_N /
/// A_in` assumes the rated pressure drop `dp_N` across the edge, but a
/// cylinder near its force limit leaves the valve little of `p_S`: in steady
/// metering (`control::feedforward::steady_metering`, both edges and the
/// counterbalance valve) the spool that moves it at `y'` against the
/// holding force `F = c_k` grows as `c = (p_S A_A - p_T A_B - F) / (A_A^3 +
/// A_B^3)` falls. Each stroke-speed row of `cons` is tightened at grid
/// point `k` to the largest `y'` (m/s, each direction, by bisection) whose
/// opening is at most `share` of the spool's travel (`[limits]
/// flow_margin`, [`crate::config::defaults::FLOW_MARGIN`]): at fixed
/// chamber pressures the edge flow is proportional to the opening, so the
/// plan meters at most that fraction of what the valve passes fully open
/// at the load, and the rest of the travel is the feedback's authority
/// (PD and pressure feedback, model.md 7).
pub fn limit_loaded_stroke_speeds(
    cons: &mut Constraints,
    cylinders: &[Option<JointCylinder>],
    rows: &[ForceRow],
    share: f64,
) -> crate::Result<()> {
    for row in rows {
        let Some(Some(cyl)) = cylinders.get(row.joint) else {
            continue;
        };
        let p = &cyl.params;
        for (extend, sign) in [(true, 1.0), (false, -1.0)] {
            let name = stroke_speed_name(row.joint, extend);
            let Some(index) = cons.first_order().iter().position(|c| c.name == name) else {
                continue;
            };
            let fo = &cons.first_order()[index];
            let npts = fo.d.len();
            let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; npts], vec![f64::INFINITY; npts]);
            for k in 0..npts {
                if sign > 0.0 {
                    hi[k] = loaded_stroke_speed(p, row.c[k], fo.hi[k], 1.0, share);
                } else {
                    lo[k] = -loaded_stroke_speed(p, row.c[k], -fo.lo[k], -1.0, share);
                }
            }
            cons.tighten_first_order(index, &lo, &hi)?;
        }
    }
    Ok(())
}

/// The time-law constraints plus one "force cylinder i" row per cylinder:
/// the force within the fraction `margin` of the available force, the
/// dynamic part (`a s'' + b s'^2`) scaled by `scale[row][k]` around the
/// holding force `c` at grid point `k`: `c + scale (margin lo - c) <= F <=
/// c + scale (margin hi - c)` (`scale < 1` slows the law where the flexible
/// loads exceed the quasi-static ones); `None`: 1 everywhere.
pub fn with_force_limits(
    base: &Constraints,
    rows: &[ForceRow],
    margin: f64,
    scale: Option<&[Vec<f64>]>,
) -> crate::Result<Constraints> {
    let mut out = base.clone();
    for (j, r) in rows.iter().enumerate() {
        let sc = |k: usize| scale.map_or(1.0, |s| s[j][k]);
        let lo: Vec<f64> =
            r.c.iter()
                .enumerate()
                .map(|(k, &ck)| ck + sc(k) * (r.lo * margin - ck))
                .collect();
        let hi: Vec<f64> =
            r.c.iter()
                .enumerate()
                .map(|(k, &ck)| ck + sc(k) * (r.hi * margin - ck))
                .collect();
        out.push_second_order(
            ConstraintKind::Force,
            &format!("force cylinder {}", r.joint + 1),
            &r.a,
            &r.b,
            &r.c,
            &lo,
            &hi,
        )?;
    }
    Ok(out)
}

/// How a law is produced on given constraints (one per profile; a path
/// with a `t` column gives its times instead).
pub struct LawMaker<'a> {
    /// The resampled path (its `t` column, if any, replaces the profile).
    pub rs: &'a Resampled,
    /// The profile.
    pub profile: Profile,
    /// s, duration of the `fixed` profile.
    pub duration: f64,
    /// The shaped law's options.
    pub shaped: &'a ShapedOptions,
    /// Hz, first and second natural frequency along the path.
    pub modes: &'a super::stages::Modes,
}

impl LawMaker<'_> {
    /// Whether a re-timing may replace the law (given and fixed timings are
    /// reported as they are).
    fn may_retime(&self) -> bool {
        self.rs.t.is_none() && self.profile != Profile::Fixed
    }

    /// The law on `cons` (`solved`: the optimal law where it was already
    /// solved on exactly `cons`, the optimal profile's law and the shaped
    /// profile's base law), smoothed
    /// by `smooth` when given: the shaped profile cascades it into its
    /// shaper (its local slow-downs then keep the smoothed law within the
    /// limits), the optimal profile's law is convolved with it.
    fn make(
        &self,
        cons: &Constraints,
        solved: Option<&Timed>,
        smooth: Option<&Shaper>,
    ) -> crate::Result<Timed> {
        let mut timed = self.make_unsmoothed(cons, solved, smooth)?;
        if let Some(sm) = smooth {
            // a shaped law has the smoother in its shaper; the optimal law
            // `shaped` falls back to (its profile `Optimal`) is convolved
            // with it as the optimal profile's is
            if self.profile == Profile::Shaped
                && self.rs.t.is_none()
                && timed.diagnostics.profile == ProfileKind::Shaped
            {
                timed.diagnostics.notes.push(smoothing_note(sm));
            } else {
                timed = smoothed(timed, sm);
            }
        }
        Ok(timed)
    }

    fn make_unsmoothed(
        &self,
        cons: &Constraints,
        solved: Option<&Timed>,
        smooth: Option<&Shaper>,
    ) -> crate::Result<Timed> {
        if let Some(tg) = &self.rs.t {
            // path.csv `t` column: times at the waypoints replace the time law
            let (ss, tt): (Vec<f64>, Vec<f64>) = self
                .rs
                .waypoint_index
                .iter()
                .enumerate()
                .filter(|(_, w)| w.is_some())
                .map(|(k, _)| (self.rs.s[k], tg[k]))
                .unzip();
            return Ok(timing::given(cons, &ss, &tt)?);
        }
        Ok(match self.profile {
            // the law already solved is `cons`'s only when nothing was
            // added to the constraints it was solved on (an onset or
            // simulated slow-down's acceleration cap is a row of `cons`)
            Profile::Optimal => match solved {
                Some(t) => t.clone(),
                None => timing::optimal(cons)?,
            },
            Profile::Fixed => timing::fixed(cons, self.duration)?,
            Profile::Shaped => {
                let m = self.modes;
                let fa = |s: f64| super::stages::interp(&m.s, &m.first, s);
                let fb = |s: f64| super::stages::interp(&m.s, &m.second, s);
                timing::shaped_with(cons, &fa, Some(&fb), self.shaped, smooth, solved)?
            }
        })
    }
}

/// A law that met every limit on its output samples and whose flexible
/// inverse dynamics stay within the force margin.
pub struct Retimed {
    /// The law.
    pub timed: Timed,
    /// Its output samples.
    pub samples: Vec<TimeSample>,
    /// Use of every limit on the samples.
    pub limit_use: LimitUse,
    /// The joint motion on the samples.
    pub motion: JointSeries,
    /// The flexible inverse dynamics on the samples (model.md 7b).
    pub inverse: InverseDynamics,
    /// Laws produced (1: the first one was kept).
    pub laws: usize,
}

/// The re-timing loop: up to [`ATTEMPTS`] laws, each sampled at `dt` and
/// checked against `limits` (the untightened constraints with the force
/// rows) and against the flexible inverse dynamics' force peak. A sampled
/// excess tightens every limit ([`RECHECK_TARGET`]); a flexible force
/// excess in the onset caps the onset's acceleration alone
/// ([`onset_slowdown`]), one later on shrinks the dynamic share of every
/// force row ([`FLEX_STEP`]). When a slower law cannot
/// be produced, or every attempt is used, the law of the least peak that met the sampled limits
/// is kept (a force excess left is then reported by the sampled plan, and the
/// simulated cylinder forces are judged against the margin).
/// `optimal` is the law already solved on the unscaled constraints.
/// `smooth_hz`: every law is smoothed over one period of that mode
/// ([`smoother`]) from the first one on, and the first smoothed law that
/// meets the margin is kept ([`simulated_excess_hz`]).
///
/// `speculate` is called with the samples and joint motion of the first
/// law that meets the sampled limits, before its flexible inverse dynamics
/// are computed; what it returns (the simulation of that law started on
/// another thread, say) is handed back when that law is the one kept, and
/// dropped otherwise.
#[allow(clippy::too_many_arguments)]
pub fn retime<H>(
    model: &Model,
    spec: &BoomSpec,
    cylinders: &[Option<JointCylinder>],
    maker: &LawMaker<'_>,
    jp: &JointPath,
    base: &Constraints,
    rows: &[ForceRow],
    limits: &Constraints,
    optimal: &Timed,
    dt: f64,
    smooth_hz: Option<f64>,
    accel_cap0: Option<&[f64]>,
    speculate: &mut dyn FnMut(&[TimeSample], &JointSeries) -> Option<H>,
) -> crate::Result<(Retimed, Option<H>)> {
    let n = model.n;
    let grid = base.grid();
    let margin = spec.limits.force_margin;
    let mut force_scale = 1.0;
    let mut scale: Vec<Vec<f64>> = vec![vec![1.0; grid.len()]; rows.len()];
    // m/s^2, the acceleration cap per grid point (infinite: none): the
    // onset's, and where a simulation of an earlier law exceeded the margin
    let mut accel_cap = accel_cap0
        .filter(|c| c.len() == grid.len())
        .map_or_else(|| vec![f64::INFINITY; grid.len()], <[f64]>::to_vec);
    let mut cons = with_onset_cap(base, rows, margin, None, &accel_cap)?;
    // without an onset cap the first constraints are `limits` themselves
    // (`with_force_limits` of the same rows), on which `optimal` was solved
    let solved_on_first = !accel_cap.iter().any(|c| c.is_finite());
    // (|ratio|, t, joint) of the last flexible inverse-dynamics peak that
    // exceeded the margin, for the message when every attempt fails
    let mut last_excess: Option<(f64, f64, usize)> = None;
    // the law of the least flexible peak so far, with that peak
    let mut last_ok: Option<(f64, Retimed)> = None;
    // what `speculate` returned, with the number of the law it was given
    let mut speculative: Option<(usize, H)> = None;
    // the smoother of a flexible force excess after the onset, once one
    // was found ([`smoother`]), and the last law made before smoothing
    // (taken again when only the smoother changed)
    let mut smooth: Option<Shaper> = smooth_hz.filter(|_| maker.may_retime()).map(smoother);
    // smoothing asked for from outside (`smooth_hz`): the smoothed law is
    // kept once it meets the margin (the plan's inverse dynamics met it
    // unsmoothed as well, so a slow-down of the force rows is no answer)
    let given_smoothing = smooth_hz.is_some() && maker.may_retime();
    // the shortest smoothed law that met the margin, and the peak of the
    // unsmoothed excess smoothing answered (from which the force rows'
    // slow-down is then tried as well, the shorter law kept)
    let mut smoothed_ok: Option<Retimed> = None;
    let mut smoothed_from: Option<f64> = None;
    // laws allowed: ATTEMPTS, and as many again for the force rows'
    // slow-down after a smoothed law met the margin
    let mut budget = ATTEMPTS;
    for attempt in 0.. {
        if attempt >= budget {
            break;
        }
        // the first attempt times with the constraints `optimal` was solved
        // on; later ones with tightened constraints
        let solved = (attempt == 0 && solved_on_first).then_some(optimal);
        let timed = match maker.make(&cons, solved, smooth.as_ref()) {
            Ok(t) => t,
            Err(_) if attempt > 0 && last_ok.is_some() => break,
            Err(e) => return Err(e),
        };
        // the motion's own length is known only now: bound its samples
        // before they (and the inverse dynamics on them) are allocated
        crate::io::bound_output(
            timed.law.duration(),
            "the motion's duration (the time law on [limits] and [hydraulics])",
            dt,
            "the output step (--dt or [simulation] dt_output)",
            n,
        )?;
        let samples = timing::sample(&timed.law, dt)?;
        // every produced trajectory is checked again against its limits on
        // the output samples; an excess between grid points tightens all
        // limits and re-times (a given or fixed timing is reported instead)
        let limit_use = match timing::check(limits, jp, &samples) {
            Ok(u) => u,
            Err(v) if maker.may_retime() && attempt + 1 < budget => {
                cons = cons.tightened((RECHECK_TARGET / v.ratio.max(1.0)).min(RECHECK_TARGET));
                continue;
            }
            Err(_) if last_ok.is_some() => break,
            Err(v) => {
                return Err(crate::Error::Infeasible(format!(
                    "the sampled plan breaks `{}` at t = {:.3} s by {:.2} %",
                    v.constraint,
                    v.t,
                    v.percent()
                )));
            }
        };
        // full flexible inverse dynamics on the sampled law (model.md 7b)
        let motion = JointSeries::sample(jp, n, &samples);
        if speculative.is_none()
            && let Some(h) = speculate(&samples, &motion)
        {
            speculative = Some((attempt + 1, h));
        }
        let tt: Vec<f64> = samples.iter().map(|s| s.t).collect();
        let inverse = inverse_dynamics(
            model,
            cylinders,
            JointMotion {
                t: &tt,
                alpha: &motion.alpha,
                alpha_dot: &motion.alpha_dot,
                alpha_ddot: &motion.alpha_ddot,
            },
        )?;
        let peak = inverse.peak_ratio.ratio.abs();
        let over = peak > margin * (1.0 + FORCE_TOLERANCE);
        let (kp, jpk) = (inverse.peak_ratio.sample, inverse.peak_ratio.joint);
        let signed = inverse.peak_ratio.ratio;
        let done = Retimed {
            timed,
            samples,
            limit_use,
            motion,
            inverse,
            laws: attempt + 1,
        };
        if !over && smooth.is_some() && maker.may_retime() && !given_smoothing {
            // the smoothed law meets the margin: the force rows' slow-down
            // is tried from the unsmoothed excess too, the shorter law kept
            // (smoothing adds a mode's period; a slow-down may cost less)
            smooth = None;
            let from = smoothed_from.take().unwrap_or(peak);
            smoothed_ok = Some(done);
            budget = attempt + ATTEMPTS;
            force_scale *= FLEX_STEP * (margin / from).min(FLEX_STEP_CAP);
            for row in &mut scale {
                row.fill(force_scale);
            }
            cons = with_onset_cap(base, rows, margin, Some(&scale), &accel_cap)?;
            continue;
        }
        if !over {
            let kept = shorter(done, smoothed_ok);
            return Ok(keep(&mut speculative, kept.laws, kept));
        }
        let t_peak = done.samples[kp].t;
        last_excess = Some((peak, t_peak, jpk));
        // an excess in the onset is answered there alone
        let onset = maker.may_retime() && attempt + 1 < budget && {
            let s_peak = done.samples[kp].s;
            let f1 = super::stages::interp(&maker.modes.s, &maker.modes.first, s_peak);
            let holding = rows.iter().find(|r| r.joint == jpk).map_or(0.0, |r| {
                let k = grid.partition_point(|&g| g < s_peak).min(grid.len() - 1);
                if signed >= 0.0 {
                    r.c[k] / r.hi
                } else {
                    r.c[k] / r.lo
                }
            });
            onset_slowdown(
                grid,
                &done.samples,
                t_peak,
                1.0 / f1,
                peak,
                holding,
                margin,
                &mut accel_cap,
            )
        };
        if onset {
            if last_ok.as_ref().is_none_or(|(best, _)| peak < *best) {
                last_ok = Some((peak, done));
            }
            cons = with_onset_cap(base, rows, margin, Some(&scale), &accel_cap)?;
            continue;
        }
        // an excess after the onset is the ringing of the joints-held first
        // mode the law's steps of s'' excite: the law is smoothed over one
        // period of that mode ([`smoother`]) before any slow-down
        // (a mode not yet smoothed; at most SMOOTHED_MODES of them)
        let ringing = ringing_period(
            &done.inverse.t,
            &done
                .inverse
                .ratio
                .iter()
                .map(|r| r[jpk])
                .collect::<Vec<_>>(),
            kp,
        )
        .map(|period| held_mode_near(model, &done.motion.alpha[kp], 1.0 / period).min(1.0 / period))
        .filter(|f| {
            smooth.as_ref().is_none_or(|sm| {
                sm.design_hz.len() < SMOOTHED_MODES
                    && sm.design_hz.iter().all(|g| (f / g).ln().abs() > 0.1)
            })
        });
        if let Some(f) = ringing
            && maker.may_retime()
            && smoothed_ok.is_none()
            && attempt + 1 < budget
        {
            if last_ok.as_ref().is_none_or(|(best, _)| peak < *best) {
                last_ok = Some((peak, done));
            }
            smoothed_from.get_or_insert(peak);
            smooth = Some(match smooth.take() {
                Some(sm) => sm.cascade(&smoother(f)),
                None => smoother(f),
            });
            continue;
        }
        if !(maker.may_retime() && force_scale > MIN_FORCE_SCALE && attempt + 1 < budget) {
            let kept = match (smoothed_ok, last_ok) {
                (Some(ok), _) => ok,
                (None, Some((best, ok))) if best < peak => ok,
                _ => done,
            };
            return Ok(keep(&mut speculative, kept.laws, kept));
        }
        // the flexible loads exceed the quasi-static ones: slow the law,
        // shrinking the dynamic share by the excess of the flexible peak
        // (measured from zero: a step measured above the holding force, or
        // a slow-down of the force rows local to the peak, were tried on a
        // zigzag path of the 42 m boom and left the laws slower or the
        // ringing in place; the onset's excess is answered above)
        force_scale *= FLEX_STEP * (margin / peak).min(FLEX_STEP_CAP);
        for row in &mut scale {
            row.fill(force_scale);
        }
        // keep the law of the least flexible peak (slowing does not always
        // lower ringing excited by the path's geometry)
        if last_ok.as_ref().is_none_or(|(best, _)| peak < *best) {
            last_ok = Some((peak, done));
        }
        cons = with_onset_cap(base, rows, margin, Some(&scale), &accel_cap)?;
    }
    if let Some(ok) = smoothed_ok.or(last_ok.map(|(_, ok)| ok)) {
        return Ok(keep(&mut speculative, ok.laws, ok));
    }
    Err(crate::Error::Infeasible(match last_excess {
        Some((ratio, t, i)) => format!(
            "the time law could not keep the cylinder forces within limits.force_margin = {margin}: \
             after {ATTEMPTS} slower laws cylinder {} ({}) still needs {:.1} % of its available force at t = {t:.2} s \
             (raise the margin, lighten the load or enlarge the cylinder)",
            i + 1,
            spec.links[i].display_name(i),
            100.0 * ratio
        ),
        None => format!(
            "the time law could not keep the sampled plan within its limits after {ATTEMPTS} attempts"
        ),
    }))
}

/// The shorter of a law that met the margin and a smoothed one that did
/// (the first on a tie).
fn shorter(done: Retimed, smoothed: Option<Retimed>) -> Retimed {
    match smoothed {
        Some(sm) if sm.timed.law.duration() < done.timed.law.duration() => sm,
        _ => done,
    }
}

/// The kept law with what `speculate` returned for it (`None` when that
/// was given another law), `laws` the kept law's number.
fn keep<T, H>(speculative: &mut Option<(usize, H)>, laws: usize, r: T) -> (T, Option<H>) {
    let h = speculative
        .take()
        .filter(|(given, _)| *given == laws)
        .map(|(_, h)| h);
    (r, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::defaults::FLOW_MARGIN;
    use crate::control::feedforward::tests::params;
    use crate::hydraulics::actuator::available_force;

    /// Light loads keep the rated speed; near the force limit the speed is
    /// the one whose steady opening is the stated share of the travel, and
    /// a little faster needs more.
    #[test]
    fn loaded_stroke_speed_meets_the_spool_share() {
        let p = params();
        let (ext, ret) = available_force(&p);
        let rated_ext = p.q_n / p.area_a;
        let rated_ret = p.q_n / p.area_b;
        for share in [0.9, FLOW_MARGIN, 0.6] {
            assert_eq!(
                loaded_stroke_speed(&p, 0.0, rated_ext, 1.0, share),
                rated_ext
            );
            assert_eq!(
                loaded_stroke_speed(&p, 0.0, rated_ret, -1.0, share),
                rated_ret
            );
            for (f, cap, sign) in [(0.97 * ext, rated_ext, 1.0), (-0.97 * ret, rated_ret, -1.0)] {
                let v = loaded_stroke_speed(&p, f, cap, sign, share);
                assert!(v > 0.0 && v < 0.9 * cap, "{f} N: {v} of {cap} m/s");
                let u = steady_metering(&p, f, sign * v).u.abs();
                assert!((u - share).abs() < 1e-6, "opening {u}");
                assert!(steady_metering(&p, f, sign * v * 1.01).u.abs() > share);
            }
        }
    }

    /// The default flow margin leaves the position loop at least a fifth of
    /// the spool's travel (the usual valve sizing: the largest working flow
    /// at about 80 % of the valve's at the load): a heavy boom whose middle
    /// cylinder was planned at 90 % of its opening for 2.5 s rang through
    /// its motion (heavy seed 13 problem 196). At 0.8 of the force available
    /// the loaded speed is the margin's share of the full opening's (to the
    /// friction's speed dependence, about 1 %), not the 0.9 of before.
    #[test]
    fn default_flow_margin_leaves_the_feedback_a_fifth_of_the_spool() {
        // the boom file's default, what a file without the key plans with
        let margin = crate::config::LimitsSpec::default().flow_margin;
        assert!(margin <= 0.8, "flow margin {margin}");
        let p = params();
        let (ext, ret) = available_force(&p);
        // a cap far above what the valve passes at the load
        let cap = 10.0;
        for (f, sign) in [(0.8 * ext, 1.0), (-0.8 * ret, -1.0)] {
            let full = loaded_stroke_speed(&p, f, cap, sign, 1.0);
            let v = loaded_stroke_speed(&p, f, cap, sign, margin);
            assert!(full < cap, "the full opening binds at {f} N");
            assert!(v < 0.85 * full, "{v} of {full} m/s at {f} N");
            assert!(steady_metering(&p, f, sign * v).u.abs() <= 0.8 + 1e-9);
        }
    }

    /// The onset's answer caps `|s''|` where the law runs up to a quarter
    /// period after the peak, by the excess above the holding ratio, and
    /// nowhere else; a peak after the onset changes nothing.
    #[test]
    fn onset_slowdown_caps_the_acceleration_of_the_onset_alone() {
        // constant s'' = 0.2 m/s^2 from rest: s = 0.1 t^2
        let samples: Vec<TimeSample> = (0..=300)
            .map(|k| {
                let t = 0.01 * k as f64;
                TimeSample {
                    t,
                    s: 0.1 * t * t,
                    sdot: 0.2 * t,
                    sddot: 0.2,
                }
            })
            .collect();
        let grid: Vec<f64> = (0..=10).map(|k| 0.1 * k as f64).collect();
        let mut cap = vec![f64::INFINITY; grid.len()];
        // a peak of 0.90 at 0.6 s where the cylinder holds 0.70, period 2 s
        assert!(onset_slowdown(
            &grid, &samples, 0.6, 2.0, 0.90, 0.70, 0.85, &mut cap
        ));
        let want = ONSET_STEP * (0.85 - 0.70) / (0.90 - 0.70) * 0.2;
        // reached by t = 0.6 + 0.5 s: s = 0.121 m, grid points 0 and 0.1
        for (k, c) in cap.iter().enumerate() {
            if k <= 1 {
                assert!((c - want).abs() < 1e-12, "grid {k}: {c}");
            } else {
                assert!(c.is_infinite(), "grid {k}: {c}");
            }
        }
        // a smaller excess on the same law never raises it
        assert!(onset_slowdown(
            &grid, &samples, 0.6, 2.0, 0.86, 0.70, 0.85, &mut cap
        ));
        assert!((cap[0] - want).abs() < 1e-12 && cap[2].is_infinite());
        let before = cap.clone();
        assert!(!onset_slowdown(
            &grid, &samples, 2.5, 2.0, 0.90, 0.70, 0.85, &mut cap
        ));
        assert_eq!(cap, before);
        // the row built from it
        let mut cons = Constraints::new(grid.clone()).unwrap();
        let base = cons.clone();
        cons = with_onset_cap(&base, &[], 0.85, None, &cap).unwrap();
        let row = cons
            .second_order()
            .iter()
            .find(|r| r.name == ONSET_ROW)
            .unwrap();
        assert_eq!(row.hi, cap);
        assert!(
            with_onset_cap(&base, &[], 0.85, None, &[f64::INFINITY; 11])
                .unwrap()
                .second_order()
                .is_empty()
        );
    }

    /// Residual amplitude of a mode of `f_hz` (damping 2 %) after the law
    /// `law` has ended, driven by its `s''` (`x'' + 2 zeta w x' + w^2 x =
    /// -s''`, semi-implicit Euler at 0.1 ms, 2 s after the end).
    fn residual_after(law: &TimeLaw, f_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let (h, zeta) = (1e-4, 0.02);
        let (mut x, mut v) = (0.0f64, 0.0f64);
        let end = law.duration() + 2.0;
        let mut t = 0.0;
        while t < end {
            v += h * (-law.sddot(t) - 2.0 * zeta * w * v - w * w * x);
            x += h * v;
            t += h;
        }
        (x * x + (v / w) * (v / w)).sqrt()
    }

    /// A bang-bang law (`s'' = +1`, then `-1` m/s^2, 1 s each) smoothed over
    /// one period of a 1.5 Hz mode: its `s''` moves in steps of at most
    /// `1 / SMOOTHER_IMPULSES` of the law's largest step (2 m/s^2) and by at
    /// most that step over one period (the jerk bounded by `2 / T_1`),
    /// the motion is longer by `T_1 (N - 1) / N`, and the mode, rung to
    /// `4 m/s^2 / w^2` by the unsmoothed law, is left with under 5 %
    /// of that.
    #[test]
    fn a_smoothed_law_changes_its_acceleration_gradually_and_leaves_the_mode_still() {
        let law = TimeLaw::from_grid(&[0.0, 0.5, 1.0], &[0.0, 1.0, 0.0]).unwrap();
        assert!((law.duration() - 2.0).abs() < 1e-12);
        let f = 1.5;
        let sm = smoother(f);
        let period = 1.0 / f;
        let n = SMOOTHER_IMPULSES as f64;
        assert!((sm.span() - period * (n - 1.0) / n).abs() < 1e-12);
        assert!((sm.impulses.iter().map(|p| p.1).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(sm.residual(f, 0.0) < 1e-9, "{}", sm.residual(f, 0.0));
        let smooth = TimeLaw::shaped(law.clone(), sm.impulses.clone());
        assert!((smooth.duration() - law.duration() - sm.span()).abs() < 1e-12);
        assert_eq!(smooth.s_range(), law.s_range());
        let h = 1e-3;
        let acc: Vec<f64> = (0..=(smooth.duration() / h) as usize)
            .map(|k| smooth.sddot(k as f64 * h))
            .collect();
        let step = acc
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(step <= 2.0 / n + 1e-9, "largest step of s'' {step}");
        let raw_step = (0..2000)
            .map(|k| (law.sddot(k as f64 * h + h) - law.sddot(k as f64 * h)).abs())
            .fold(0.0, f64::max);
        assert!(raw_step > 1.9, "the unsmoothed law jumps by {raw_step}");
        let lag = (period / h).round() as usize;
        let over_period = acc
            .iter()
            .zip(acc.iter().skip(lag))
            .map(|(a, b)| (b - a).abs())
            .fold(0.0, f64::max);
        assert!(
            over_period <= 2.0 + 1e-9,
            "s'' moves {over_period} in a period"
        );
        let (raw, left) = (residual_after(&law, f), residual_after(&smooth, f));
        let w2 = (2.0 * std::f64::consts::PI * f).powi(2);
        assert!(raw > 0.5 / w2, "unsmoothed residual {raw}");
        assert!(left < 0.05 * raw, "smoothed {left} against {raw}");
    }

    /// The ringing's period is read trough to trough around the peak; a
    /// peak with no trough on one side gives none.
    #[test]
    fn ringing_period_is_read_between_the_troughs_around_the_peak() {
        let f = 1.6;
        let t: Vec<f64> = (0..400).map(|k| 0.01 * k as f64).collect();
        let r: Vec<f64> = t
            .iter()
            .map(|t| -(0.7 + 0.1 * (2.0 * std::f64::consts::PI * f * t).sin()))
            .collect();
        // the peak of |r| near t = 1 / (4 f) + 2 / f
        let k = (0.01f64.recip() * (0.25 + 2.0) / f).round() as usize;
        let p = ringing_period(&t, &r, k).unwrap();
        assert!((p - 1.0 / f).abs() <= 0.02, "period {p}");
        // the first crest: |r| only falls towards t = 0
        let k0 = (0.01f64.recip() * 0.25 / f).round() as usize;
        assert!(ringing_period(&t, &r, k0).is_none());
    }

    /// A simulated excess the plan did not show is answered with the
    /// frequency of the simulated ringing at its peak: a stop ringing at
    /// 2 Hz about a 0.69 hold, growing to 0.88 against a 0.85 margin, is
    /// read at 2 Hz; nothing when the simulated peak is within the margin
    /// or when the plan's exceeds it too (the re-timing loop's own case).
    #[test]
    fn a_simulated_excess_is_answered_at_the_simulated_ringing() {
        let f = 2.0;
        let t: Vec<f64> = (0..500).map(|k| 0.01 * k as f64).collect();
        let ring = |amp: f64| -> Vec<f64> {
            t.iter()
                .map(|t| {
                    let grow = (t / 3.0).min(1.0);
                    -(0.69 + amp * grow * (2.0 * std::f64::consts::PI * f * t).sin())
                })
                .collect()
        };
        let r = ring(0.19);
        let hz = simulated_excess_hz(&t, &r, 0.77, 0.85).unwrap();
        assert!((hz - f).abs() <= 0.1, "frequency {hz} Hz");
        // within the margin (0.69 + 0.15)
        assert!(simulated_excess_hz(&t, &ring(0.15), 0.77, 0.85).is_none());
        // the plan exceeds the margin as well: still read
        let also = simulated_excess_hz(&t, &r, -0.86, 0.85).unwrap();
        assert!((also - f).abs() <= 0.1, "frequency {also} Hz");
        // an excess at the end of the series: no period is read
        let rising: Vec<f64> = t.iter().map(|t| 0.5 + 0.1 * t).collect();
        assert!(simulated_excess_hz(&t, &rising, 0.77, 0.85).is_none());
    }

    /// The optimal profile's law on constraints with an acceleration cap
    /// added (a slow-down's onset row) is solved on them, and is the law
    /// handed in only where that law was solved on exactly those
    /// constraints: a 2 m line at up to 1 m/s, `|s''|` within 1 m/s^2, then
    /// capped at 0.25 m/s^2.
    #[test]
    fn the_optimal_law_is_solved_again_on_an_added_acceleration_cap() {
        let path = crate::plan::path::PathSpec {
            waypoints: vec![[0.0, 0.0], [2.0, 0.0]],
            t: None,
            phi: None,
            warnings: Vec::new(),
            lines: vec![2, 3],
        };
        let rs = crate::plan::path::resample(&path, 0.1).unwrap();
        let modes = super::super::stages::Modes {
            s: vec![0.0, 2.0],
            first: vec![1.0, 1.0],
            second: vec![3.0, 3.0],
        };
        let shaped = crate::timing::ShapedOptions::default();
        let maker = LawMaker {
            rs: &rs,
            profile: Profile::Optimal,
            duration: 0.0,
            shaped: &shaped,
            modes: &modes,
        };
        let mut base = Constraints::new(rs.s.clone()).unwrap();
        base.cap_speed(&vec![1.0; rs.s.len()]).unwrap();
        let cap = |a: f64| with_onset_cap(&base, &[], 0.85, None, &vec![a; rs.s.len()]).unwrap();
        let (loose, tight) = (cap(1.0), cap(0.25));
        let optimal = timing::optimal(&loose).unwrap();
        // bang-coast-bang at 1 m/s^2 and 1 m/s: 3 s
        assert!((optimal.law.duration() - 3.0).abs() < 0.05);
        let again = maker.make(&loose, Some(&optimal), None).unwrap();
        assert_eq!(again.law.duration(), optimal.law.duration());
        // at 0.25 m/s^2 the line never reaches 1 m/s: 2 sqrt(2 / 0.25) s
        let capped = maker.make(&tight, None, None).unwrap();
        let want = 2.0 * (2.0f64 / 0.25).sqrt();
        assert!(
            (capped.law.duration() - want).abs() < 0.05 * want,
            "{} s, want {want} s",
            capped.law.duration()
        );
        let peak = (0..=400)
            .map(|k| {
                capped
                    .law
                    .sddot(capped.law.duration() * k as f64 / 400.0)
                    .abs()
            })
            .fold(0.0, f64::max);
        assert!(peak <= 0.25 * 1.02, "|s''| {peak}");
    }

    /// What `speculate` returned comes back only with the law it was given.
    #[test]
    fn speculation_comes_back_with_its_own_law() {
        let mut sp = Some((1, "first"));
        assert_eq!(keep(&mut sp, 2, ()).1, None);
        assert!(sp.is_none());
        let mut sp = Some((2, "second"));
        assert_eq!(keep(&mut sp, 2, ()).1, Some("second"));
    }
}
