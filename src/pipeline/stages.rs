//! The stages of [`super::solve`], each a function from the values the
//! stage before it handed on to the values the next one needs (interface.md
//! "Commands"): read and resample the path, plan the joint angles, give the
//! motion a time law, sample the plan with its forces, simulate, and report.

use super::SolveOptions;
use super::retime::{self, ForceRow, LawMaker, Retimed};
use crate::config::{ActuatorKind, BoomSpec, Feedforward, Profile};
use crate::control::Actuators;
use crate::hydraulics::actuator::{HydraulicParams, force_ratio};
use crate::hydraulics::{JointCylinder, first_frequencies};
use crate::model::dynamics::potential_gradient;
use crate::model::{Model, Workspace};
use crate::plan::ik::{Plan, PlannerSettings, SolveStatus, plan};
use crate::plan::path::{
    BLEND_MAX_TURN, PathSpec, Resampled, condition, max_deviation, read_path, resample_rounded,
};
use crate::report::judge::{RunLimits, run_limits};
use crate::report::metrics::{
    Energy, Residual, TipError, detrend, hydraulic_energy, residual, tip_error,
};
use crate::report::outputs::{
    BoomInfo, CheckInfo, LimitsInfo, ModesInfo, PathInfo, PlanSample, PlannerInfo, SimulationInfo,
    SolveReport, TimingInfo, WallTimes,
};
use crate::report::{BoomSnapshot, ErrorPlot, TipPlot};
use crate::sim::coupled::{JointTrajectory, SimResult, SimSettings, simulate_plan_unless};
use crate::timing::timing_limits;
use crate::timing::{
    self, Constraints, JointPath, LimitUse, ShapedOptions, Status, TimeSample, Timed, TimingLimits,
};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Hz, the first natural frequency at the simulated run's last state (the
/// boom at rest; NaN when it cannot be computed): the residual metric's
/// trend filter is set from it.
pub fn rest_first_hz(model: &Model, cylinders: &[Option<JointCylinder>], sim: &SimResult) -> f64 {
    let Some(last) = sim.samples.last() else {
        return f64::NAN;
    };
    let mut ws = Workspace::new(model);
    first_frequencies(model, cylinders, &mut ws, &last.y[..model.ndof]).0
}

/// Linear interpolation of `ys(xs)` at `x`, clamped to the ends.
pub(crate) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let k = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1);
    let (a, b) = (k - 1, k);
    if xs[b] == xs[a] {
        return ys[a];
    }
    let w = ((x - xs[a]) / (xs[b] - xs[a])).clamp(0.0, 1.0);
    ys[a] + w * (ys[b] - ys[a])
}

fn interp2(xs: &[f64], ps: &[[f64; 2]], x: f64) -> [f64; 2] {
    let k = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1);
    let (a, b) = (k - 1, k);
    let w = if xs[b] > xs[a] {
        ((x - xs[a]) / (xs[b] - xs[a])).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [
        ps[a][0] + w * (ps[b][0] - ps[a][0]),
        ps[a][1] + w * (ps[b][1] - ps[a][1]),
    ]
}

/// Joint motion `alpha(s(t))`, `alpha_dot = alpha' s_dot`, `alpha_ddot =
/// alpha' s_ddot + alpha'' s_dot^2` on time samples, per sample and joint.
#[derive(Clone)]
pub struct JointSeries {
    /// rad.
    pub alpha: Vec<Vec<f64>>,
    /// rad/s.
    pub alpha_dot: Vec<Vec<f64>>,
    /// rad/s^2.
    pub alpha_ddot: Vec<Vec<f64>>,
}

impl JointSeries {
    /// The joint motion of `jp` (`n` joints) on `samples`.
    pub fn sample(jp: &JointPath, n: usize, samples: &[TimeSample]) -> Self {
        let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut out = Self {
            alpha: Vec::with_capacity(samples.len()),
            alpha_dot: Vec::with_capacity(samples.len()),
            alpha_ddot: Vec::with_capacity(samples.len()),
        };
        for smp in samples {
            jp.eval_into(smp.s, &mut a, &mut d1, &mut d2);
            out.alpha.push(a.clone());
            out.alpha_dot
                .push((0..n).map(|i| d1[i] * smp.sdot).collect());
            out.alpha_ddot.push(
                (0..n)
                    .map(|i| d1[i] * smp.sddot + d2[i] * smp.sdot * smp.sdot)
                    .collect(),
            );
        }
        out
    }
}

/// Stage 1's result: the path file and its resampling.
pub struct PathStage {
    /// The file's waypoints.
    pub path: PathSpec,
    /// The waypoints kept by [`condition`] (`[planner] path_tolerance`).
    pub conditioned: PathSpec,
    /// The planner's samples.
    pub rs: Resampled,
    /// m, the largest distance from a waypoint of the file to the
    /// resampled path ([`max_deviation`]).
    pub max_deviation_m: f64,
    /// s.
    pub wall_s: f64,
}

/// Stage 1: read the path file (warnings on stderr) and resample it at
/// `planner.resample`, corners and jogs rounded as `[planner] corner_blend` and
/// `jog_blend` say.
pub fn read_and_resample(spec: &BoomSpec, path_file: &Path) -> crate::Result<PathStage> {
    let t0 = Instant::now();
    let path: PathSpec = read_path(path_file)?;
    for w in &path.warnings {
        eprintln!("warning: {w}");
    }
    let blend = crate::plan::path::Rounding::from_spec(&spec.planner);
    let conditioned = condition(&path, spec.planner.path_tolerance);
    let mut rs = resample_rounded(&conditioned, spec.planner.resample, blend)?;
    if rs.points.len() < 3 {
        // A rest-to-rest time law needs two grid intervals at least (zero
        // speed at both ends, motion in between): a path shorter than one
        // resample step is split in two halves instead.
        let len = rs.s.last().copied().unwrap_or(0.0);
        rs = resample_rounded(&conditioned, 0.5 * len, blend)?;
    }
    let max_deviation_m = max_deviation(&path.waypoints, &rs.points);
    Ok(PathStage {
        path,
        conditioned,
        rs,
        max_deviation_m,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Stage 2's result.
pub struct PlanStage {
    /// The planned joint angles and static poses.
    pub plan: Plan,
    /// s.
    pub wall_s: f64,
}

/// Largest rise of a pose's holding force ratio between two planner
/// samples above both samples' ratios and the load limit that
/// [`plan_joints`] lets stand.
pub const HOLDING_RISE_TOLERANCE: f64 = 2e-3;

/// Times [`plan_joints`] inserts samples and solves again.
pub const HOLDING_ROUNDS: usize = 4;

/// Poses judged per interval by [`holding_rise`].
const HOLDING_POINTS: usize = 8;

/// Per interval `k` of the planner's samples, the largest rise of the
/// worst holding ratio `max_c |F_c| / available_c` (the time law's
/// `|c_i / r_i|` over the available force in its direction, model.md 7b)
/// of the joint path between samples `k`, `k+1` ([`JointPath::within`],
/// judged at [`HOLDING_POINTS`] interior points) above `max(load_limit,
/// ratio_k, ratio_k+1)`; 0 where it stays below. The planner's load rows
/// hold at its samples only. `s` (m) are the samples' arc lengths, `alpha`
/// (rad) their planned joint angles.
pub fn holding_rises(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    ranges: &[Option<[f64; 2]>],
    load_limit: f64,
    s: &[f64],
    alpha: &[Vec<f64>],
) -> crate::Result<Vec<f64>> {
    let m = s.len().saturating_sub(1);
    if cylinders.iter().all(Option::is_none) || m == 0 || !load_limit.is_finite() {
        return Ok(vec![0.0; m]);
    }
    let jp = JointPath::within(s, alpha, ranges)?;
    let mut qs = crate::sim::quasi_static::QuasiStatic::new(model);
    let zero = vec![0.0; model.n];
    let mut worst = |a: &[f64]| -> crate::Result<f64> {
        let co = qs.coefficients(a, &zero, &zero)?;
        Ok(cylinders
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_ref().map(|c| (i, c)))
            .map(|(i, c)| force_ratio(&c.params, co.c[i] / c.geometry.moment_arm(a[i])).abs())
            .fold(0.0, f64::max))
    };
    let mut rises = vec![0.0f64; m];
    let mut prev = worst(&jp.alpha(s[0]))?;
    for (k, rise) in rises.iter_mut().enumerate() {
        let next = worst(&jp.alpha(s[k + 1]))?;
        let floor = load_limit.max(prev).max(next);
        for j in 1..=HOLDING_POINTS {
            let x = s[k] + (s[k + 1] - s[k]) * j as f64 / (HOLDING_POINTS + 1) as f64;
            *rise = rise.max(worst(&jp.alpha(x))? - floor);
        }
        prev = next;
    }
    Ok(rises)
}

/// `rs` with a sample inserted at the middle of each interval `k` in
/// `intervals` (ascending): at `s = (s_k + s_k+1) / 2`, the path's own point
/// there ([`PathCurve::at`](crate::plan::path::PathCurve::at), on a rounded
/// corner's curve, not on the chord, which passes `h^2 kappa / 8` inside
/// it for a spacing `h` and curvature `kappa`), and the given time and
/// last-link angle halfway (both linear in `s` between samples of one
/// segment).
pub fn with_midpoints(rs: &Resampled, intervals: &[usize]) -> Resampled {
    let mut out = Resampled {
        points: Vec::new(),
        s: Vec::new(),
        waypoint_index: Vec::new(),
        t: rs.t.as_ref().map(|_| Vec::new()),
        phi: rs.phi.as_ref().map(|_| Vec::new()),
        curve: Arc::clone(&rs.curve),
    };
    let mid = |a: f64, b: f64| 0.5 * (a + b);
    let mut next = intervals.iter().peekable();
    for k in 0..rs.s.len() {
        out.points.push(rs.points[k]);
        out.s.push(rs.s[k]);
        out.waypoint_index.push(rs.waypoint_index[k]);
        if let (Some(o), Some(v)) = (out.t.as_mut(), rs.t.as_ref()) {
            o.push(v[k]);
        }
        if let (Some(o), Some(v)) = (out.phi.as_mut(), rs.phi.as_ref()) {
            o.push(v[k]);
        }
        if next.next_if(|&&j| j == k).is_some() && k + 1 < rs.s.len() {
            let s = mid(rs.s[k], rs.s[k + 1]);
            out.points.push(rs.curve.at(s));
            out.s.push(s);
            out.waypoint_index.push(None);
            if let (Some(o), Some(v)) = (out.t.as_mut(), rs.t.as_ref()) {
                o.push(mid(v[k], v[k + 1]));
            }
            if let (Some(o), Some(v)) = (out.phi.as_mut(), rs.phi.as_ref()) {
                o.push(mid(v[k], v[k + 1]));
            }
        }
    }
    out
}

/// Stage 2: plan the joint angles along the samples. A planner that ended
/// `Infeasible` stops the run (exit 3), one that ended `NumericalError`
/// too (exit 4), naming the planner's status.
pub fn plan_joints(
    model: &Model,
    spec: &BoomSpec,
    o: &SolveOptions,
    rs: &mut Resampled,
) -> crate::Result<PlanStage> {
    let t0 = Instant::now();
    let settings = PlannerSettings::from_spec(spec)?;
    let solve = |rs: &Resampled| {
        let phi: Option<Vec<Option<f64>>> = rs
            .phi
            .as_ref()
            .map(|v| v.iter().map(|&p| Some(p)).collect());
        plan(
            model,
            &rs.points,
            phi.as_deref(),
            &rs.waypoint_index,
            &settings,
            o.planner,
        )
    };
    let mut pl = solve(rs)?;
    // the load rows hold at the samples; where the joint path between two
    // of them carries a holding ratio past them, a sample is inserted there
    // and the plan solved again, kept while its largest rise falls
    let cylinders = crate::hydraulics::cylinders(spec)?;
    let ranges: Vec<_> = spec.links.iter().map(|l| l.joint_range()).collect();
    let most = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let mut rises = holding_rises(
        model,
        &cylinders,
        &ranges,
        settings.load_limit,
        &rs.s,
        &pl.alpha,
    )?;
    let mut at = (rs.clone(), rises.clone());
    for _ in 0..HOLDING_ROUNDS {
        let bad: Vec<usize> = (0..at.1.len())
            .filter(|&k| at.1[k] > HOLDING_RISE_TOLERANCE)
            .collect();
        if bad.is_empty() {
            break;
        }
        let finer = with_midpoints(&at.0, &bad);
        let Ok(next) = solve(&finer) else { break };
        if !matches!(
            next.status,
            SolveStatus::Converged | SolveStatus::MaxIterations
        ) {
            break;
        }
        let r = holding_rises(
            model,
            &cylinders,
            &ranges,
            settings.load_limit,
            &finer.s,
            &next.alpha,
        )?;
        if most(&r) < most(&rises) {
            (*rs, pl, rises) = (finer.clone(), next, r.clone());
        }
        at = (finer, r);
    }
    for w in &pl.warnings {
        eprintln!("warning: {w}");
    }
    let what = || {
        format!(
            "the {} planner after {} iterations (largest tip residual {:.3e} m)",
            o.planner.name(),
            pl.iterations,
            pl.max_position_residual_m
        )
    };
    match pl.status {
        SolveStatus::Infeasible => {
            return Err(crate::Error::Infeasible(format!(
                "{}: the linearised path constraints have no solution (a pose on the path within every limit was not found)",
                what()
            )));
        }
        SolveStatus::NumericalError => {
            return Err(crate::Error::Numerical(format!(
                "{}: the QP solver failed or no step decreased the merit",
                what()
            )));
        }
        SolveStatus::Converged | SolveStatus::MaxIterations => {}
    }
    Ok(PlanStage {
        plan: pl,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// First and second natural frequency (Hz) at a few path parameters `s`.
pub struct Modes {
    /// m.
    pub s: Vec<f64>,
    /// Hz.
    pub first: Vec<f64>,
    /// Hz.
    pub second: Vec<f64>,
}

impl Modes {
    /// At 7 planner samples evenly spread (all of them when fewer), at the
    /// static poses.
    pub fn along(
        model: &Model,
        cylinders: &[Option<JointCylinder>],
        ws: &mut Workspace,
        rs: &Resampled,
        pl: &Plan,
    ) -> crate::Result<Self> {
        let nmodes = 7.min(rs.s.len());
        let mut m = Self {
            s: Vec::with_capacity(nmodes),
            first: Vec::with_capacity(nmodes),
            second: Vec::with_capacity(nmodes),
        };
        for j in 0..nmodes {
            let k = if nmodes == 1 {
                0
            } else {
                j * (rs.s.len() - 1) / (nmodes - 1)
            };
            let (a, b) = first_frequencies(model, cylinders, ws, &pl.z_static[k]);
            m.s.push(rs.s[k]);
            m.first.push(a);
            m.second.push(b);
        }
        Ok(m)
    }
}

/// A pose whose holding force alone exceeds the margin is infeasible:
/// names the sample (waypoint), the cylinder and the ratio.
fn check_holding(
    rows: &[ForceRow],
    margin: f64,
    rs: &Resampled,
    model: &Model,
) -> crate::Result<()> {
    for r in rows {
        for (k, &ck) in r.c.iter().enumerate() {
            let ratio = if ck >= 0.0 { ck / r.hi } else { ck / -r.lo };
            if ratio.abs() > margin {
                let wp = match rs.waypoint_index[k] {
                    Some(w) => format!("waypoint {w}"),
                    None => {
                        let prev = rs.waypoint_index[..k]
                            .iter()
                            .rev()
                            .flatten()
                            .next()
                            .copied()
                            .unwrap_or(0);
                        format!("path sample {k} after waypoint {prev}")
                    }
                };
                return Err(crate::Error::Infeasible(format!(
                    "{wp} ({:.3}, {:.3}) m: holding cylinder {} ({}) needs {:.1} % of its available force, above limits.force_margin = {:.2}",
                    rs.points[k][0],
                    rs.points[k][1],
                    r.joint + 1,
                    model.links[r.joint].name,
                    100.0 * ratio.abs(),
                    margin
                )));
            }
        }
    }
    Ok(())
}

/// Stage 3's result: the law, its samples and everything the later stages
/// read from the time-law stage.
pub struct TimeStage {
    /// The joint path `alpha(s)`.
    pub jp: JointPath,
    /// The limits the law was built on.
    pub limits: TimingLimits,
    /// The quasi-static force rows (model.md 7b).
    pub force_rows: Vec<ForceRow>,
    /// The law, its samples, limit use and flexible inverse dynamics.
    pub law: Retimed,
    /// s, duration of the time-optimal law on the untightened limits.
    pub optimal_duration: f64,
    /// `OverBudget` when a shaped law exceeds its budget over that optimal law.
    pub status: Status,
    /// `optimal`, `shaped`, `fixed` or `given`.
    pub profile_name: String,
    /// Natural frequencies along the path.
    pub modes: Modes,
    /// s.
    pub wall_s: f64,
}

/// What every stage after the path reads: the boom's physics, its
/// actuation (built once from the file), the file itself and the run's
/// options.
#[derive(Clone, Copy)]
pub struct Run<'a> {
    /// The boom's physics (model.md 2-5).
    pub model: &'a Model,
    /// Each joint's cylinder and controller data.
    pub act: &'a Actuators,
    /// The boom file.
    pub spec: &'a BoomSpec,
    /// The command line's options over the file's.
    pub o: &'a SolveOptions,
}

impl Run<'_> {
    /// The simulation's settings: the file's `[simulation]` with the run's
    /// actuator, feed-forward, output step and settle time.
    fn sim_settings(&self) -> SimSettings {
        SimSettings {
            actuator: self.o.actuator,
            feedforward: self.o.feedforward,
            dt_output: self.o.dt,
            settle: self.o.settle,
            ..SimSettings::from_spec(self.spec)
        }
    }
}

/// What [`time_law`] hands the first law that meets the sampled limits
/// to: the force rows, its samples and its joint motion.
pub type Speculate<'a, H> = dyn FnMut(&[ForceRow], &[TimeSample], &JointSeries) -> Option<H> + 'a;

/// The closed-loop modes the `shaped` law is scored on
/// ([`ShapedOptions::closed_loop`]): the two lowest of the linearised
/// closed loop holding the end pose `alpha` (`pose`'s `closed_loop`) on the
/// nominal boom and on the booms with every `EI` times `(1 - rob)^2` and
/// `(1 + rob)^2` (first frequency `1 -+ rob` of the planned one, model.md
/// 4), the latter as the off-nominal ones
/// ([`timing::profiles::ClosedLoopPoles::with_off_nominal`]). `None` (the
/// joints-held modes are used) without hydraulics or where
/// a linearisation is not well defined.
fn shaper_poles(run: &Run, alpha: &[f64], rob: f64) -> Option<timing::profiles::ClosedLoopPoles> {
    let Run {
        model,
        act,
        spec,
        o,
    } = *run;
    if o.actuator != ActuatorKind::Hydraulic {
        return None;
    }
    let settings = run.sim_settings();
    let (mut nominal, mut off) = (Vec::new(), Vec::new());
    // the nominal boom is the run's; the actuation (cylinders, joint ranges,
    // file gains) does not depend on `EI` and is the run's for all three
    for ei in [1.0, (1.0 - rob).powi(2), (1.0 + rob).powi(2)] {
        let built;
        let model = if ei == 1.0 {
            model
        } else {
            built =
                Model::new(&crate::config::ModelError { ei, tip_mass: 0.0 }.apply(spec)).ok()?;
            &built
        };
        let modes = crate::sim::linear::closed_loop_modes(model, act, alpha, &settings, 2).ok()?;
        let to = if ei == 1.0 { &mut nominal } else { &mut off };
        to.extend(modes.iter().map(|m| (m.frequency_hz, m.damping_ratio)));
    }
    timing::profiles::ClosedLoopPoles::with_off_nominal(&nominal, &off)
}

/// Periods of the second natural frequency the law takes at least to cross
/// the bend of a sharp corner ([`sharp_corner_speed_cap`]).
pub const CORNER_CROSSING_PERIODS: f64 = 3.0;

/// Half-width of a sharp corner's slow zone, in sample spacings on each
/// side of the corner: the joint path `alpha(s)`, a spline through the
/// planned samples, bends over about one spacing each side of the corner
/// (its `alpha''` pulse), the zone covers twice that
/// ([`sharp_corner_speed_cap`]), plus [`CORNER_HOLD_PERIODS`].
pub const CORNER_ZONE_SPACINGS: f64 = 2.0;

/// Periods of the first natural frequency the slow zone extends on each
/// side of a sharp corner beyond [`CORNER_ZONE_SPACINGS`]: the `shaped` law
/// is the base law convolved with a shaper one to two first periods long,
/// and passes the corner at the base law's speeds averaged over that span,
/// so the base law must dwell at the cap over about half of it each side.
pub const CORNER_HOLD_PERIODS: f64 = 1.5;

/// The speed cap (m/s, [`Constraints::cap_speed`]) per path sample around
/// the sharp corners (infinite elsewhere), or `None` where the path has
/// none or the cap would not bind below `tip_speed` (m/s; infinite where
/// the boom file sets no tip speed limit).
///
/// A corner turning by more than [`BLEND_MAX_TURN`] is not rounded
/// ([`resample_rounded`]): the path nearly reverses there, the joint path
/// bends within about one sample spacing `h` each side, and a law crossing
/// it at speed `v` reverses the joints' rates through a pulse of
/// `alpha_ss s'^2` some `2 h / v` long. At the speeds the other limits
/// allow that is close to the period of the boom's second mode (seed 1
/// problem 134: 0.34 m/s through a 125 deg corner at 0.1 m spacing, a
/// 0.4 s pulse that rang the 1.1-2 Hz modes until cylinder 6 reached 111 %
/// of its force). The law is therefore built with its speed held to `v_c =
/// 2 h f_2 / CORNER_CROSSING_PERIODS` within `CORNER_ZONE_SPACINGS h +
/// CORNER_HOLD_PERIODS v_c / f_1` of the corner (`f_1`, `f_2` the least
/// first and second natural frequencies along the path, Hz; `s` is the
/// tip's arc length, so `s'` is the tip speed): the bend then takes three
/// periods of the second mode and its joint accelerations shrink with
/// `v_c^2`, and a shaped law's averaging over its shaper's span stays
/// near the cap.
pub fn sharp_corner_speed_cap(
    rs: &Resampled,
    tip_speed: f64,
    first_hz: f64,
    second_hz: f64,
) -> Option<Vec<f64>> {
    let n = rs.points.len();
    let ok = |f: f64| f.is_finite() && f > 0.0;
    if n < 3 || !(ok(first_hz) && ok(second_hz)) {
        return None;
    }
    let mut cap: Vec<f64> = vec![f64::INFINITY; n];
    let mut any = false;
    for k in 1..n - 1 {
        if rs.waypoint_index[k].is_none() {
            continue;
        }
        let (a, b, c) = (rs.points[k - 1], rs.points[k], rs.points[k + 1]);
        let u = [b[0] - a[0], b[1] - a[1]];
        let w = [c[0] - b[0], c[1] - b[1]];
        let (lu, lw) = (u[0].hypot(u[1]), w[0].hypot(w[1]));
        if lu <= 0.0 || lw <= 0.0 {
            continue;
        }
        let cos = ((u[0] * w[0] + u[1] * w[1]) / (lu * lw)).clamp(-1.0, 1.0);
        if cos.acos() <= BLEND_MAX_TURN {
            continue;
        }
        let h = 0.5 * (lu + lw);
        let v_c = 2.0 * h * second_hz / CORNER_CROSSING_PERIODS;
        if v_c >= tip_speed {
            continue;
        }
        let zone = (CORNER_ZONE_SPACINGS * h + v_c * CORNER_HOLD_PERIODS / first_hz) * (1.0 + 1e-9);
        for (c, &s) in cap.iter_mut().zip(&rs.s) {
            if (s - rs.s[k]).abs() <= zone {
                *c = c.min(v_c);
                any = true;
            }
        }
    }
    any.then_some(cap)
}

/// Stage 3: the time law within every limit and the force margin
/// ([`retime::retime`]). `speculate` is handed the force rows with the
/// samples and joint motion of the first law that meets the sampled limits
/// (see [`retime::retime`]); its value comes back when that law is kept.
/// `smooth_hz`: the mode every law is smoothed for from the first one on
/// ([`simulated_smoothing`]).
pub fn time_law<H>(
    run: &Run,
    ws: &mut Workspace,
    rs: &Resampled,
    pl: &Plan,
    smooth_hz: Option<f64>,
    slow: Option<&LocalSlowdown>,
    speculate: &mut Speculate<'_, H>,
) -> crate::Result<(TimeStage, Option<H>)> {
    let Run {
        model,
        act,
        spec,
        o,
    } = *run;
    let t0 = Instant::now();
    let mut shaped = ShapedOptions {
        damping_ratio: spec.links[0].damping_ratio.clamp(0.0, 0.5),
        ..Default::default()
    };
    // the shaper's closed-loop poles (three linearised closed loops at the
    // plan's end) on a thread of their own while the limits, force rows and
    // optimal law are computed here
    let rob = shaped.robustness;
    let end = pl.alpha.last().filter(|_| o.profile == Profile::Shaped);
    let (pre, poles) = std::thread::scope(|sc| {
        let poles = end.map(|end| (end, sc.spawn(move || shaper_poles(run, end, rob))));
        let pre = (|| -> crate::Result<_> {
            let jp = JointPath::within(&rs.s, &pl.alpha, &act.joint_ranges)?;
            let limits = timing_limits(spec);
            let modes = Modes::along(model, &act.cylinders, ws, rs, pl)?;
            let least = |f: &[f64]| f.iter().copied().fold(f64::INFINITY, f64::min);
            let (first_hz, second_hz) = (least(&modes.first), least(&modes.second));
            let mut base = Constraints::from_limits(&jp, None, &limits, None)?;
            // without a tip speed limit the cap binds wherever it is finite
            let top = limits.tip_speed.unwrap_or(f64::INFINITY);
            if let Some(cap) = sharp_corner_speed_cap(rs, top, first_hz, second_hz) {
                base.cap_speed(&cap)?;
            }
            // where a simulation of an earlier law exceeded the force margin
            if let Some(sl) = slow {
                base.cap_speed(&sl.speed)?;
            }
            // the last deceleration ends by a ramp of s'' `timing.
            // stop_ramp_periods` first periods of the end pose long
            // (`config::defaults::STOP_RAMP_PERIODS` by default; 0: no ramp)
            if let Some(&f_end) = modes.first.last() {
                base.ramp_stop(spec.timing.stop_ramp_periods / f_end);
            }
            // quasi-static cylinder forces along the path (model.md 7b):
            // F_i = (a_i s'' + b_i s'^2 + c_i) / r_i, within the force margin
            let margin = spec.limits.force_margin;
            let force_rows = retime::force_rows(model, &act.cylinders, &jp, &rs.s)?;
            check_holding(&force_rows, margin, rs, model)?;
            // stroke speeds the valve can meter at the holding loads within
            // the flow margin (the rest of the spool is the feedback's)
            retime::limit_loaded_stroke_speeds(
                &mut base,
                &act.cylinders,
                &force_rows,
                spec.limits.flow_margin,
            )?;
            // the limits themselves (every sampled trajectory is checked against
            // these; the law's constraints may be tightened to meet them)
            let limits_cons = retime::with_force_limits(&base, &force_rows, margin, None)?;
            let optimal: Timed = timing::optimal(&limits_cons)?;
            Ok((jp, limits, modes, base, force_rows, limits_cons, optimal))
        })();
        // a panic there is one here (the same function)
        let poles = poles.map(|(end, h)| h.join().unwrap_or_else(|_| shaper_poles(run, end, rob)));
        (pre, poles)
    });
    let (jp, limits, modes, base, force_rows, limits_cons, optimal) = pre?;
    let optimal_duration = optimal.law.duration();
    if let Some(poles) = poles {
        shaped.closed_loop = poles;
    }
    let maker = LawMaker {
        rs,
        profile: o.profile,
        duration: o.duration,
        shaped: &shaped,
        modes: &modes,
    };
    let (law, speculated) = retime::retime(
        model,
        spec,
        &act.cylinders,
        &maker,
        &jp,
        &base,
        &force_rows,
        &limits_cons,
        &optimal,
        o.dt,
        smooth_hz,
        slow.map(|sl| sl.accel.as_slice()),
        &mut |samples, motion| speculate(&force_rows, samples, motion),
    )?;
    let duration = law.timed.law.duration();
    // re-timing after a sampled re-check shapes the law on tightened
    // limits: judge the budget against the untightened optimal law
    let status = match law.timed.diagnostics.status {
        Status::Converged
            if o.profile == Profile::Shaped
                && duration > (1.0 + shaped.budget) * optimal_duration * (1.0 + 1e-9) =>
        {
            Status::OverBudget {
                ratio: duration / optimal_duration,
            }
        }
        st => st,
    };
    // the profile of the law kept: `shaped` falls back to the optimal law
    // when no shaped one meets the limits (its notes say so)
    let profile_name = if rs.t.is_some() {
        "given".to_string()
    } else {
        match law.timed.diagnostics.profile {
            timing::ProfileKind::Optimal => "optimal",
            timing::ProfileKind::Fixed => "fixed",
            timing::ProfileKind::Given => "given",
            timing::ProfileKind::Shaped => "shaped",
        }
        .to_string()
    };
    Ok((
        TimeStage {
            jp,
            limits,
            force_rows,
            law,
            optimal_duration,
            status,
            profile_name,
            modes,
            wall_s: t0.elapsed().as_secs_f64(),
        },
        speculated,
    ))
}

/// rad, how far an output sample's joint angle may round past its range.
pub const JOINT_RANGE_SLACK: f64 = 1e-9;

/// Stage 4's result: `plan.csv`'s samples, the trajectory the controller
/// tracks, and the plan's largest use ratios.
pub struct SampledPlan {
    /// One per output sample.
    pub samples: Vec<PlanSample>,
    /// The reference and feed-forward of the simulation ([`reference`]).
    pub trajectory: Arc<JointTrajectory>,
    /// Largest `|force ratio|`.
    pub max_force_ratio: f64,
    /// m^3/s, largest pump flow.
    pub max_flow: f64,
    /// Largest stroke speed over its limit.
    pub max_stroke_ratio: f64,
    /// What the plan's own checks flag without refusing it.
    pub warnings: Vec<String>,
    /// s.
    pub wall_s: f64,
}

/// Whether [`reference`] needs the flexible inverse dynamics' forces: the
/// dynamic feed-forward of a joint without a cylinder is its flexible
/// torque; every other feed-forward comes from the quasi-static force rows
/// or the holding torques (`force_rows` has one row per cylinder).
pub fn reference_needs_flexible(o: &SolveOptions, model: &Model, force_rows: &[ForceRow]) -> bool {
    o.feedforward == Feedforward::Dynamic && force_rows.len() < model.n
}

/// The trajectory the controller tracks (model.md 7): the joint motion on
/// the law's samples, the planned tip, and the feed-forward cylinder forces,
/// the quasi-static inverse dynamics of the force rows (dynamic
/// feed-forward; smooth and ending exactly on the holding force: the
/// flexible inverse dynamics' elastic ringing is not in phase with the real
/// boom's and would be fed in as a disturbance) or the static holding force
/// (static feed-forward, and at the last sample, where the law ends at rest
/// with `s''` jumping to 0 and the controller holds the boom for the settle
/// window). A joint without a cylinder gets its torque: the flexible one,
/// `flexible[k][i]`, under the dynamic feed-forward
/// ([`reference_needs_flexible`]; `None` is an internal error there).
#[allow(clippy::too_many_arguments)]
pub fn reference(
    run: &Run,
    ws: &mut Workspace,
    rs: &Resampled,
    pl: &Plan,
    force_rows: &[ForceRow],
    samples: &[TimeSample],
    motion: &JointSeries,
    flexible: Option<&[Vec<f64>]>,
) -> crate::Result<JointTrajectory> {
    let Run { model, act, o, .. } = *run;
    let n = model.n;
    if flexible.is_none() && reference_needs_flexible(o, model, force_rows) {
        return Err(crate::Error::Numerical(
            "internal: the dynamic feed-forward of a joint without a cylinder needs the flexible inverse dynamics".into(),
        ));
    }
    // holding torques along the planner samples
    let mut grad = vec![0.0; model.ndof];
    let tau_s: Vec<Vec<f64>> = pl
        .z_static
        .iter()
        .map(|z| {
            potential_gradient(model, ws, z, &mut grad);
            model.links.iter().map(|l| grad[l.offset]).collect()
        })
        .collect();
    let taupath = JointPath::new(&rs.s, &tau_s)?;
    let arm: Vec<Option<&crate::geometry::CylinderGeometry>> = act
        .cylinders
        .iter()
        .map(|c| c.as_ref().map(|c| &c.geometry))
        .collect();
    let m = samples.len();
    let mut force_ff = Vec::with_capacity(m);
    let mut tip = Vec::with_capacity(m);
    let (mut ta, mut td1, mut td2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for (kk, smp) in samples.iter().enumerate() {
        let a = &motion.alpha[kk];
        taupath.eval_into(smp.s, &mut ta, &mut td1, &mut td2);
        tip.push(interp2(&rs.s, &rs.points, smp.s));
        let last = kk + 1 == m;
        let ff: Vec<f64> = match o.feedforward {
            Feedforward::Dynamic if !last => {
                let mut f = match flexible {
                    Some(fl) => fl[kk].clone(),
                    None => vec![0.0; n],
                };
                for r in force_rows {
                    f[r.joint] = interp(&rs.s, &r.a, smp.s) * smp.sddot
                        + interp(&rs.s, &r.b, smp.s) * smp.sdot * smp.sdot
                        + interp(&rs.s, &r.c, smp.s);
                }
                f
            }
            _ => (0..n)
                .map(|i| match arm[i] {
                    Some(g) => ta[i] / g.moment_arm(a[i]),
                    None => ta[i],
                })
                .collect(),
        };
        force_ff.push(ff);
    }
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let (mut alpha, mut alpha_dot, mut alpha_ddot) = (
        motion.alpha.clone(),
        motion.alpha_dot.clone(),
        motion.alpha_ddot.clone(),
    );
    if let Some(c) = deflection_correction(run, ws, rs, pl, samples, motion, &t)? {
        for k in 0..m {
            for i in 0..n {
                alpha[k][i] += c.d[k][i];
                alpha_dot[k][i] += c.d_dot[k][i];
                alpha_ddot[k][i] += c.d_ddot[k][i];
            }
        }
    }
    Ok(JointTrajectory {
        t,
        alpha,
        alpha_dot,
        alpha_ddot,
        tip,
        force_ff,
    })
}

/// s, the largest time between the samples at which the raw deflection
/// correction's path rates are evaluated ([`deflection_correction`]).
/// Measured on `problems/pump-42m5-slab` (1,661 samples, triangle
/// half-width 0.53 s): at 0.1 s (with the knot nodes of
/// `raw_deflection_correction`, about 340 of 1,661 samples) the raw
/// correction moves by 2.5e-7 rad, 1.9e-4 of its peak, against every
/// sample evaluated.
pub const DEFLECTION_NODE_SPACING: f64 = 0.1;

/// The dynamic deflection compensation of the reference
/// ([`crate::control::deflection`], `[simulation] deflection_compensation`):
/// the smoothed least-norm joint change cancelling the planned motion's
/// quasi-static inertial tip deflection on the law's samples, scaled to the
/// joint ranges and the joint and stroke speed limits. `None` when it is
/// off, the boom is rigid, or the first frequency is not defined.
///
/// The raw correction on the joint path `alpha(s)` is `c_a(s) s'' + c_b(s)
/// s'^2` ([`crate::control::deflection::InertialDeflection::path_rates`]):
/// `c_a` and `c_b` depend on the pose alone and are evaluated at samples at
/// most [`DEFLECTION_NODE_SPACING`] apart (the first and the last motion
/// sample among them), linear in time between them, while `s''` and `s'`
/// are every sample's own (the jumps of the law's `s''` stay exact).
fn deflection_correction(
    run: &Run,
    ws: &mut Workspace,
    rs: &Resampled,
    pl: &Plan,
    samples: &[TimeSample],
    motion: &JointSeries,
    t: &[f64],
) -> crate::Result<Option<crate::control::deflection::Smoothed>> {
    use crate::control::deflection::{Limits, smooth};
    let Run {
        model, act, spec, ..
    } = *run;
    let m = t.len();
    if !spec.simulation.deflection_compensation || model.n_modal() == 0 || m < 3 {
        return Ok(None);
    }
    // the triangle's half-width: the longest first-mode period along the plan
    let nz = pl.z_static.len();
    let f1 = [0, nz / 2, nz.saturating_sub(1)]
        .iter()
        .filter_map(|&k| pl.z_static.get(k))
        .map(|z| first_frequencies(model, &act.cylinders, ws, z).0)
        .fold(f64::INFINITY, f64::min);
    if !(f1.is_finite() && f1 > 0.0) {
        return Ok(None);
    }
    let jp = JointPath::within(&rs.s, &pl.alpha, &act.joint_ranges)?;
    let raw = raw_deflection_correction(model, &jp, &rs.s, samples, t, DEFLECTION_NODE_SPACING)?;
    let range = &act.joint_ranges;
    let tl = timing_limits(spec);
    let stroke = (0..model.n)
        .map(|i| {
            tl.cylinders.get(i).copied().flatten().map(|c| {
                let g = c.geometry;
                let arm: Box<dyn Fn(f64) -> f64> = Box::new(move |a| g.moment_arm(a));
                (arm, c.max_extend_speed, c.max_retract_speed)
            })
        })
        .collect();
    let limits = Limits {
        range,
        joint_speed: &tl.joint_speed,
        stroke,
    };
    Ok(Some(smooth(
        t,
        &raw,
        1.0 / f1,
        &motion.alpha,
        &motion.alpha_dot,
        &limits,
    )))
}

/// The raw (unsmoothed) deflection correction per sample and joint
/// ([`deflection_correction`]), its path rates evaluated at samples at
/// most `spacing` (s) apart (0: at every sample) and on both sides of every
/// knot `knots` of the joint path's spline (where `alpha_ss`, linear in `s`
/// between knots, kinks); zero at the last sample.
fn raw_deflection_correction(
    model: &Model,
    jp: &JointPath,
    knots: &[f64],
    samples: &[TimeSample],
    t: &[f64],
    spacing: f64,
) -> crate::Result<Vec<Vec<f64>>> {
    use crate::control::deflection::InertialDeflection;
    let (m, n) = (t.len(), model.n);
    // the nodes: samples 0 and m - 2 (the last motion sample; the last
    // sample's correction is zero) and between them no two nodes more than
    // `spacing` apart nor a knot between them and no sample between
    let last = m - 2;
    let knot = |k: usize| knots.partition_point(|&x| x <= samples[k].s);
    let mut nodes = vec![0];
    for k in 1..last {
        let prev = *nodes.last().unwrap_or(&0);
        if t[k + 1] - t[prev] > spacing * (1.0 + 1e-9) || knot(k + 1) != knot(prev) {
            nodes.push(k);
        }
    }
    nodes.push(last);
    let mut ev = InertialDeflection::new(model);
    let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut rates = Vec::with_capacity(nodes.len());
    for &k in &nodes {
        jp.eval_into(samples[k].s, &mut a, &mut d1, &mut d2);
        rates.push(ev.path_rates(&a, &d1, &d2)?);
    }
    let mut raw = Vec::with_capacity(m);
    let mut j = 0;
    for (k, smp) in samples.iter().enumerate() {
        if k + 1 == m {
            raw.push(vec![0.0; n]);
            continue;
        }
        while j + 2 < nodes.len() && nodes[j + 1] <= k {
            j += 1;
        }
        let (k0, k1) = (nodes[j], nodes[(j + 1).min(nodes.len() - 1)]);
        let w = if k1 > k0 {
            ((t[k] - t[k0]) / (t[k1] - t[k0])).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (r0, r1) = (&rates[j], &rates[(j + 1).min(nodes.len() - 1)]);
        let sq = smp.sdot * smp.sdot;
        raw.push(
            (0..n)
                .map(|i| {
                    let ca = r0[0][i] + w * (r1[0][i] - r0[0][i]);
                    let cb = r0[1][i] + w * (r1[1][i] - r0[1][i]);
                    ca * smp.sddot + cb * sq
                })
                .collect(),
        );
    }
    Ok(raw)
}

/// Stage 4: the sampled plan: joint motion, static deflection, strokes,
/// flow, the flexible inverse dynamics' forces (model.md 7b), and the
/// controller's trajectory ([`reference`]; `trajectory` when it was built
/// already, for the simulation run beside the time law). A force past the
/// margin on the samples is reported as a warning naming the cylinder and
/// the time.
pub fn sample_plan(
    run: &Run,
    ws: &mut Workspace,
    rs: &Resampled,
    pl: &Plan,
    ts: &TimeStage,
    trajectory: Option<Arc<JointTrajectory>>,
) -> crate::Result<SampledPlan> {
    let Run {
        model, act, spec, ..
    } = *run;
    let t0 = Instant::now();
    let n = model.n;
    let samples = &ts.law.samples;
    let id = &ts.law.inverse;
    let tr = match trajectory {
        Some(tr) => tr,
        None => Arc::new(reference(
            run,
            ws,
            rs,
            pl,
            &ts.force_rows,
            samples,
            &ts.law.motion,
            Some(&id.force),
        )?),
    };
    let qs: Vec<Vec<f64>> = pl
        .z_static
        .iter()
        .map(|z| {
            (0..model.ndof)
                .filter(|&k| !model.is_joint(k))
                .map(|k| z[k])
                .collect()
        })
        .collect();
    let nq = model.n_modal();
    let qpath = if nq > 0 {
        Some(JointPath::new(&rs.s, &qs)?)
    } else {
        None
    };
    let cyls = &act.cylinders;
    let hyd: Vec<Option<HydraulicParams>> = cyls.iter().map(|c| c.map(|c| c.params)).collect();
    let geos: Vec<_> = cyls.iter().map(|c| c.map(|c| c.geometry)).collect();
    let mut out = Vec::with_capacity(samples.len());
    let (mut q, mut qd1, mut qd2) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut max_force_ratio: f64 = 0.0;
    let mut max_flow: f64 = 0.0;
    let mut max_stroke_ratio: f64 = 0.0;
    for (kk, smp) in samples.iter().enumerate() {
        let a = &tr.alpha[kk];
        let ad = &tr.alpha_dot[kk];
        if let Some(qp) = &qpath {
            qp.eval_into(smp.s, &mut q, &mut qd1, &mut qd2);
        }
        let mut strokes = vec![f64::NAN; n];
        let mut speeds = vec![f64::NAN; n];
        let mut flow = 0.0;
        let mut forces = vec![0.0; n];
        let mut ratios = vec![f64::NAN; n];
        for i in 0..n {
            match (&geos[i], &hyd[i]) {
                (Some(g), Some(p)) => {
                    let r = g.moment_arm(a[i]);
                    strokes[i] = g.length(a[i]);
                    speeds[i] = r * ad[i];
                    flow += if speeds[i] > 0.0 { p.area_a } else { p.area_b } * speeds[i].abs();
                    forces[i] = id.force[kk][i];
                    ratios[i] = force_ratio(p, forces[i]);
                    max_force_ratio = max_force_ratio.max(ratios[i].abs());
                    if let Some(Some(cl)) = ts.limits.cylinders.get(i) {
                        let vmax = if speeds[i] > 0.0 {
                            cl.max_extend_speed
                        } else {
                            cl.max_retract_speed
                        };
                        max_stroke_ratio = max_stroke_ratio.max(speeds[i].abs() / vmax);
                    }
                }
                _ => forces[i] = id.force[kk][i],
            }
        }
        max_flow = max_flow.max(flow);
        out.push(PlanSample {
            t: smp.t,
            s: smp.s,
            tip: tr.tip[kk],
            alpha: a.clone(),
            alpha_dot: ad.clone(),
            alpha_ddot: tr.alpha_ddot[kk].clone(),
            stroke: strokes,
            stroke_speed: speeds,
            q: q.clone(),
            flow,
            force: forces,
            force_ratio: ratios,
        });
    }
    // the joint ranges hold on every output sample, not only on the
    // planner's grid (the joint path's spline could leave them in between)
    for (i, l) in spec.links.iter().enumerate() {
        let Some([lo, hi]) = act.joint_ranges[i] else {
            continue;
        };
        if let Some(p) = out
            .iter()
            .find(|p| p.alpha[i] < lo - JOINT_RANGE_SLACK || p.alpha[i] > hi + JOINT_RANGE_SLACK)
        {
            return Err(crate::Error::Numerical(format!(
                "plan.csv would put the joint of {} at {:.6} rad at t = {:.3} s, outside its range [{lo:.6}, {hi:.6}] rad",
                l.display_name(i),
                p.alpha[i],
                p.t
            )));
        }
    }
    // The quasi-static force rows hold on every sample (the time law's
    // re-check). A flexible peak above the margin that re-timing could not
    // remove is elastic ringing of the inverse dynamics with the joints held
    // exactly on the plan (model.md 7b): the oil columns of the simulated
    // boom let the joints give, so the simulated cylinder forces, judged by
    // `report::judge::run_limits` against the same margin, decide; the
    // peak is reported as a warning.
    let mut warnings = Vec::new();
    if max_force_ratio > spec.limits.force_margin * (1.0 + retime::FORCE_TOLERANCE) {
        let (k, i) = out
            .iter()
            .enumerate()
            .flat_map(|(k, p)| (0..n).map(move |i| (k, i, p)))
            .filter(|(_, i, p)| p.force_ratio[*i].abs() >= max_force_ratio * (1.0 - 1e-12))
            .map(|(k, i, _)| (k, i))
            .next()
            .unwrap_or((0, 0));
        warnings.push(format!(
            "the inverse dynamics with the joints held on the plan (plan.csv force_ratio) need {:.1} % of cylinder {} ({}) at t = {:.2} s, above limits.force_margin = {:.2}: \
             elastic ringing the joints' oil columns let through; the simulated cylinder forces are judged against the margin",
            100.0 * max_force_ratio,
            i + 1,
            model.links[i].name,
            samples[k].t,
            spec.limits.force_margin
        ));
    }
    Ok(SampledPlan {
        samples: out,
        trajectory: tr,
        max_force_ratio,
        max_flow,
        max_stroke_ratio,
        warnings,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Stage 5: simulate the plan with PD tracking through the motion and the
/// settle window (model.md 7), on the boom with `[simulation] model_error`
/// applied when the file names one.
pub fn simulate(run: &Run, trajectory: &JointTrajectory) -> crate::Result<SimResult> {
    simulate_unless(run, trajectory, None)
}

/// [`simulate`], given up once `cancel` is set
/// ([`crate::sim::coupled::simulate_plan_unless`]).
pub fn simulate_unless(
    run: &Run,
    trajectory: &JointTrajectory,
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> crate::Result<SimResult> {
    let Run {
        model, act, spec, ..
    } = *run;
    let settings = run.sim_settings();
    match &spec.simulation.model_error {
        // The boom as built differs from the one planned for: only the
        // simulated plant changes; the plan, shaper and feed-forward stay.
        Some(me) => {
            let built = me.apply(spec);
            let plant = Model::new(&built)?;
            simulate_plan_unless(
                &plant,
                &Actuators::from_spec(&built)?,
                trajectory,
                &settings,
                cancel,
            )
        }
        None => simulate_plan_unless(model, act, trajectory, &settings, cancel),
    }
}

/// A cylinder force excess the simulation `sim` of the law `time` found
/// where the law's flexible inverse dynamics did not
/// ([`retime::simulated_excess_hz`]): the joints-held mode nearest the
/// simulated ringing at the pose of the simulated peak (Hz, the one
/// [`time_law`] is then asked to smooth every law for), the cylinder's
/// joint (0-based) and its simulated peak ratio. `None` without one, for
/// a law the re-timing may not replace (a `fixed` profile or a path with
/// a `t` column).
pub fn simulated_smoothing(
    run: &Run,
    rs: &Resampled,
    time: &TimeStage,
    sim: &SimResult,
) -> Option<(f64, usize, f64)> {
    let Run {
        model,
        act,
        spec,
        o,
        ..
    } = *run;
    if o.profile == Profile::Fixed || rs.t.is_some() {
        return None;
    }
    let (joint, series) = simulated_force_ratios(&act.cylinders, sim)
        .into_iter()
        .max_by(|a, b| {
            a.1.iter()
                .fold(0.0, |m: f64, r| m.max(*r))
                .total_cmp(&b.1.iter().fold(0.0, |m: f64, r| m.max(*r)))
        })?;
    let t: Vec<f64> = sim.samples.iter().map(|s| s.t).collect();
    let plan_peak = time.law.inverse.peak_ratio.ratio;
    let hz = retime::simulated_excess_hz(&t, &series, plan_peak, spec.limits.force_margin)?;
    let (k, peak) = series
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let off = |i: usize| model.links[i].offset;
    let alpha: Vec<f64> = (0..model.n).map(|i| sim.samples[k].y[off(i)]).collect();
    let f = retime::held_mode_near(model, &alpha, hz).min(hz);
    (f.is_finite() && f > 0.0).then_some((f, joint, peak))
}

/// Per cylinder joint (0-based), the simulated `|force ratio|` of every
/// sample of `sim` against the available force in its direction
/// (`report::judge::run_limits` judges these against the margin).
fn simulated_force_ratios(
    cylinders: &[Option<JointCylinder>],
    sim: &SimResult,
) -> Vec<(usize, Vec<f64>)> {
    cylinders
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let c = c.as_ref()?;
            let (ext, ret) = crate::hydraulics::actuator::available_force(&c.params);
            let r = sim
                .samples
                .iter()
                .map(|s| {
                    let f = s.force[i];
                    if !s.p_a[i].is_finite() {
                        0.0
                    } else if f >= 0.0 {
                        f / ext
                    } else {
                        -f / ret
                    }
                })
                .collect();
            Some((i, r))
        })
        .collect()
}

/// The largest simulated `|force ratio|` of any cylinder in `sim`.
pub fn simulated_force_peak(cylinders: &[Option<JointCylinder>], sim: &SimResult) -> f64 {
    simulated_force_ratios(cylinders, sim)
        .iter()
        .flat_map(|(_, r)| r.iter().copied())
        .fold(0.0, f64::max)
}

/// Rounds of [`simulated_slowdown`] after the first simulation (and its
/// smoothing): each one a law, its sampled plan and its simulation.
pub const SIMULATED_SLOWDOWN_ROUNDS: usize = 4;

/// Bounds of the share `(margin - h) / (peak - h)` of the dynamic force
/// swing a round of [`simulated_slowdown`] aims for (the speed is scaled by
/// its square root, the acceleration by the share itself).
pub const SLOWDOWN_SHARE: (f64, f64) = (0.3, 0.9);

/// Periods of the least first natural frequency along the path the slow
/// zone of [`simulated_slowdown`] reaches before the first sample of a
/// simulated excess and after its last one.
pub const SLOWDOWN_PERIODS: f64 = 1.5;

/// The law's speed and acceleration caps where the simulation of an earlier
/// law exceeded the force margin ([`simulated_slowdown`]), per path sample
/// (infinite elsewhere).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalSlowdown {
    /// m/s, `s' <= speed[k]`.
    pub speed: Vec<f64>,
    /// m/s^2, `|s''| <= accel[k]`.
    pub accel: Vec<f64>,
}

/// A local slow-down for a simulated cylinder force excess: where a
/// simulated `|force ratio|` (`sim`, of the law `time` sampled as `sp`)
/// exceeds `force_margin (1 + FORCE_TOLERANCE)`, the law's speed is capped
/// at `sqrt(share)` and its acceleration at `share` of the largest the law
/// used there, `share = (margin - h) / (peak - h)` (within
/// [`SLOWDOWN_SHARE`]), `h` the plan's `|force ratio|` at the simulated peak
/// (what the simulated swing is about); "there" is the path the law covers
/// from [`SLOWDOWN_PERIODS`] first periods before the excess to as long
/// after it (to the path's end for an excess in the settle window). The
/// caps are combined (least) with `prev`, the previous round's. `None`
/// without an excess, for a law the re-timing may not replace, or when the
/// caps would not bind.
///
/// The simulated excess the plan's flexible inverse dynamics do not show
/// has three causes in the generated heavy sets (docs/decisions.md): a
/// joint near its force limit that barely moves while the boom moves (its
/// chambers closed by the zero-lap spool, the load chamber above the
/// supply), ringing a mode with that joint swinging that the joints-held
/// inverse dynamics do not have; a cylinder near its limit whose inflow
/// chamber is at the supply pressure in the final stop, so the valve
/// cannot meter the ringing; and a counterbalance valve chattering on an
/// overrunning load with the inflow chamber at the vapour floor. All three
/// grow with the law's speed and acceleration where they occur.
pub fn simulated_slowdown(
    run: &Run,
    rs: &Resampled,
    time: &TimeStage,
    sp: &SampledPlan,
    sim: &SimResult,
    prev: Option<&LocalSlowdown>,
) -> Option<(LocalSlowdown, usize, f64)> {
    let Run { act, spec, o, .. } = *run;
    if o.profile == Profile::Fixed || rs.t.is_some() {
        return None;
    }
    let margin = spec.limits.force_margin;
    let limit = margin * (1.0 + retime::FORCE_TOLERANCE);
    let samples = &time.law.samples;
    if samples.len() < 2 || sim.samples.is_empty() {
        return None;
    }
    let duration = samples.last().map_or(0.0, |s| s.t);
    let f1 = time
        .modes
        .first
        .iter()
        .copied()
        .filter(|f| f.is_finite() && *f > 0.0)
        .fold(f64::INFINITY, f64::min);
    let reach = if f1.is_finite() {
        SLOWDOWN_PERIODS / f1
    } else {
        2.0
    };
    // the law's s at time t (the path's end after the motion)
    let s_at = |t: f64| {
        let k = samples.partition_point(|x| x.t < t).min(samples.len() - 1);
        samples[k].s
    };
    let n = rs.s.len();
    let mut speed = prev.map_or_else(|| vec![f64::INFINITY; n], |p| p.speed.clone());
    let mut accel = prev.map_or_else(|| vec![f64::INFINITY; n], |p| p.accel.clone());
    if speed.len() != n || accel.len() != n {
        return None;
    }
    let mut worst: Option<(usize, f64)> = None;
    let mut binds = false;
    for (joint, series) in simulated_force_ratios(&act.cylinders, sim) {
        let mut k = 0;
        while k < series.len() {
            if series[k] <= limit {
                k += 1;
                continue;
            }
            // one run of samples above the limit
            let start = k;
            while k < series.len() && series[k] > limit {
                k += 1;
            }
            let (kp, peak) = (start..k)
                .map(|j| (j, series[j]))
                .max_by(|a, b| a.1.total_cmp(&b.1))?;
            if worst.is_none_or(|w| peak > w.1) {
                worst = Some((joint, peak));
            }
            let (t0, t1) = (sim.samples[start].t, sim.samples[k - 1].t);
            let tp = sim.samples[kp].t.min(duration);
            let ks = sp
                .samples
                .partition_point(|x| x.t < tp)
                .min(sp.samples.len() - 1);
            let h = sp.samples[ks]
                .force_ratio
                .get(joint)
                .map_or(0.0, |r| r.abs())
                .min(0.95 * margin);
            let share = ((margin - h) / (peak - h)).clamp(SLOWDOWN_SHARE.0, SLOWDOWN_SHARE.1);
            let (ta, tb) = (
                (t0.min(duration) - reach).max(0.0),
                (t1 + reach).min(duration),
            );
            let (sa, sb) = (s_at(ta), s_at(t1 + reach));
            let used = samples.iter().filter(|x| x.t >= ta && x.t <= tb);
            let (v, a) = used.fold((0.0f64, 0.0f64), |(v, a), x| {
                (v.max(x.sdot.abs()), a.max(x.sddot.abs()))
            });
            if v <= 0.0 || v.is_nan() {
                continue;
            }
            for (j, &s) in rs.s.iter().enumerate() {
                if s >= sa - 1e-9 && s <= sb + 1e-9 {
                    let (vc, ac) = (share.sqrt() * v, share * a);
                    if vc < speed[j] {
                        speed[j] = vc;
                        binds = true;
                    }
                    if a > 0.0 && ac < accel[j] {
                        accel[j] = ac;
                        binds = true;
                    }
                }
            }
        }
    }
    let (joint, peak) = worst?;
    binds.then_some((LocalSlowdown { speed, accel }, joint, peak))
}

/// Stage 6's result: what the run is judged on and the plots.
pub struct Judged {
    /// Tip error statistics.
    pub tip_error: TipError,
    /// Residual vibration.
    pub residual: Residual,
    /// Tolerance failures and the boom's own limits broken by the run
    /// (empty: passed).
    pub failures: Vec<String>,
    /// The run against the boom's own limits.
    pub run: RunLimits,
    /// Hydraulic energy over the motion.
    pub energy: Energy,
    /// `tip.svg`.
    pub tip_plot: TipPlot,
    /// `error.svg`.
    pub error_plot: ErrorPlot,
}

/// Stage 6: tip error and residual vibration of the simulated run, judged
/// against the given tolerances and against the boom's own limits
/// ([`run_limits`]); the hydraulic energy over the motion; the plots.
pub fn judge(
    run: &Run,
    path: &PathSpec,
    sp: &SampledPlan,
    sim: &SimResult,
) -> crate::Result<Judged> {
    let Run {
        model,
        act,
        spec,
        o,
    } = *run;
    let ts: Vec<f64> = sim.samples.iter().map(|s| s.t).collect();
    let tips: Vec<[f64; 2]> = sim.samples.iter().map(|s| s.tip).collect();
    let ptips: Vec<[f64; 2]> = sim.samples.iter().map(|s| s.plan_tip).collect();
    let te = tip_error(&ts, &tips, &ptips);
    let f1_rest = rest_first_hz(model, &act.cylinders, sim);
    let rv = residual(&ts, &tips, sim.motion_end, f1_rest);
    let d = detrend(&ts, &tips, sim.motion_end, f1_rest);
    let trend_rest = d.trend.last().copied().unwrap_or([0.0, 0.0]);
    let mut failures = Vec::new();
    let mut tolerance = |name: &str, value: f64, tol: Option<f64>| {
        if let Some(tol) = tol
            && value > tol
        {
            failures.push(format!("{name} {value:.4} m > {tol} m"));
        }
    };
    tolerance("max tip error", te.max_m, o.max_tip_error);
    tolerance("RMS tip error", te.rms_m, o.max_rms_error);
    tolerance("residual vibration", rv.amplitude_m, o.max_residual);
    let run = run_limits(model, spec, &act.cylinders, &sim.samples);
    failures.extend(run.failures.iter().cloned());
    for w in sp.warnings.iter().chain(&run.warnings) {
        eprintln!("warning: {w}");
    }
    // the hydraulic energy needs the chamber states: hydraulic actuator only
    let params: Vec<Option<HydraulicParams>> = act
        .cylinders
        .iter()
        .map(|c| match o.actuator {
            ActuatorKind::Hydraulic => c.map(|c| c.params),
            ActuatorKind::Seed => None,
        })
        .collect();
    let states: Vec<Vec<[f64; 3]>> = sim
        .samples
        .iter()
        .map(|s| (0..model.n).map(|i| [s.p_a[i], s.p_b[i], s.u[i]]).collect())
        .collect();
    let energy = hydraulic_energy(&ts, &states, &params, sim.motion_end);
    let nd = model.ndof;
    let snapshots: Vec<BoomSnapshot> = [0.0, 0.25, 0.5, 0.75, 1.0]
        .iter()
        .map(|f| {
            let tt = f * sim.motion_end;
            let k = ts.partition_point(|&v| v < tt).min(ts.len() - 1);
            BoomSnapshot::deflected(spec, model, ts[k], &sim.samples[k].y[..nd])
        })
        .collect();
    let tip_plot = TipPlot {
        title: format!(
            "{}: planned vs simulated tip ({} planner, {} law, {} actuator)",
            spec.name,
            o.planner.name(),
            format!("{:?}", o.profile).to_lowercase(),
            format!("{:?}", o.actuator).to_lowercase()
        ),
        planned: sp.trajectory.tip.clone(),
        simulated: tips.clone(),
        waypoints: path.waypoints.clone(),
        ground_y: spec.ground_y,
        snapshots,
    };
    let rest = *tips.last().unwrap_or(&[0.0, 0.0]);
    let error_plot = ErrorPlot {
        title: format!("{}: tip error and residual vibration", spec.name),
        tip_error: ts
            .iter()
            .zip(tips.iter().zip(&ptips))
            .map(|(t, (a, b))| [*t, (a[0] - b[0]).hypot(a[1] - b[1])])
            .collect(),
        settle_start_s: Some(sim.motion_end),
        residual: ts
            .iter()
            .zip(&tips)
            .filter(|(t, _)| **t >= sim.motion_end)
            .map(|(t, p)| [*t, (p[0] - rest[0]).hypot(p[1] - rest[1])])
            .collect(),
        ringing: d
            .t
            .iter()
            .zip(&d.ringing)
            .map(|(t, r)| [*t, r[0].hypot(r[1])])
            .collect(),
        creep: d
            .t
            .iter()
            .zip(&d.trend)
            .map(|(t, p)| [*t, (p[0] - trend_rest[0]).hypot(p[1] - trend_rest[1])])
            .collect(),
        ringing_creep_m: Some([rv.ringing_m, rv.creep_m]),
        max_tip_error: o.max_tip_error,
        max_residual: o.max_residual,
    };
    Ok(Judged {
        tip_error: te,
        residual: rv,
        failures,
        run,
        energy,
        tip_plot,
        error_plot,
    })
}

/// Everything `report.json` and the summary are made of.
pub struct Stages<'a> {
    /// The boom file.
    pub spec: &'a BoomSpec,
    /// Where it came from.
    pub boom_source: &'a str,
    /// The path file.
    pub path_file: &'a Path,
    /// The run's options.
    pub o: &'a SolveOptions,
    /// The model.
    pub model: &'a Model,
    /// Stage 1.
    pub path: &'a PathStage,
    /// Stage 2.
    pub plan: &'a PlanStage,
    /// Stage 3.
    pub time: &'a TimeStage,
    /// Stage 4.
    pub sampled: &'a SampledPlan,
    /// Stage 5.
    pub sim: &'a SimResult,
    /// Stage 6.
    pub judged: &'a Judged,
}

impl Stages<'_> {
    fn stroke_use(&self) -> f64 {
        let lu: &LimitUse = &self.time.law.limit_use;
        lu.stroke_speed().unwrap_or(self.sampled.max_stroke_ratio)
    }

    fn flow_use(&self) -> f64 {
        self.time
            .law
            .limit_use
            .flow()
            .unwrap_or(self.sampled.max_flow / self.time.limits.pump_flow.unwrap_or(f64::INFINITY))
    }

    /// `report.json`. `total_s` is the wall time before the output.
    pub fn report(&self, total_s: f64) -> SolveReport {
        let (o, pl, tl, sim) = (self.o, &self.plan.plan, self.time, self.sim);
        let law = &tl.law.timed;
        let d = &law.diagnostics;
        let rs = &self.path.rs;
        let m = &tl.modes;
        let forces_s = self.sampled.wall_s;
        SolveReport {
            boom: BoomInfo {
                name: self.spec.name.clone(),
                source: self.boom_source.to_string(),
                links: self.model.n,
                dof: self.model.ndof,
            },
            path: PathInfo {
                file: self.path_file.display().to_string(),
                waypoints: self.path.path.waypoints.len(),
                conditioned_waypoints: self.path.conditioned.waypoints.len(),
                samples: rs.points.len(),
                length_m: rs.s.last().copied().unwrap_or(0.0),
                max_deviation_m: self.path.max_deviation_m,
            },
            planner: PlannerInfo {
                kind: o.planner.name(),
                status: pl.status,
                iterations: pl.iterations,
                max_position_residual_m: pl.max_position_residual_m,
                wall_time_s: self.plan.wall_s,
            },
            timing: TimingInfo {
                profile: tl.profile_name.clone(),
                duration_s: law.law.duration(),
                time_optimal_duration_s: tl.optimal_duration,
                ratio_to_optimal: law.law.duration() / tl.optimal_duration,
                status: tl.status,
                shaper_hz: d.shaper.as_ref().map(|sh| sh.design_hz.clone()),
                notes: d.notes.clone(),
                laws: tl.law.laws,
                solves: d.solves,
                wall_time_s: tl.wall_s,
            },
            simulation: SimulationInfo {
                actuator: format!("{:?}", o.actuator).to_lowercase(),
                feedforward: format!("{:?}", o.feedforward).to_lowercase(),
                steps: sim.steps,
                evaluations: sim.evaluations,
                rejected: sim.rejected,
                jacobians: sim.jacobians,
                factorisations: sim.factorisations,
                simulated_s: sim.samples.last().map_or(0.0, |s| s.t),
                wall_time_s: sim.wall_time_s,
            },
            tip_error: self.judged.tip_error,
            residual_vibration: self.judged.residual,
            modes: ModesInfo {
                first_hz_start: m.first.first().copied(),
                first_hz_end: m.first.last().copied(),
                second_hz_start: m.second.first().copied(),
                second_hz_end: m.second.last().copied(),
            },
            limits: LimitsInfo {
                max_stroke_speed_ratio: self.stroke_use(),
                max_flow_ratio: self.flow_use(),
                max_force_ratio: self.sampled.max_force_ratio,
                max_acceleration_ratio: tl.law.limit_use.acceleration(),
                max_tip_speed_ratio: tl.law.limit_use.tip_speed(),
                min_clearance_m: self.judged.run.min_clearance_m,
                planned_min_clearance_m: pl.min_clearance_m,
            },
            energy: self.judged.energy,
            check: CheckInfo {
                passed: self.judged.failures.is_empty(),
                failures: self.judged.failures.clone(),
                warnings: self
                    .sampled
                    .warnings
                    .iter()
                    .chain(&self.judged.run.warnings)
                    .cloned()
                    .collect(),
            },
            wall_time_s: WallTimes {
                read: self.path.wall_s,
                plan: self.plan.wall_s,
                timing: tl.wall_s,
                forces: forces_s,
                simulate: sim.wall_time_s,
                total_before_output: total_s,
            },
        }
    }

    /// The summary printed on stdout.
    pub fn summary(&self) -> String {
        let (pl, tl) = (&self.plan.plan, self.time);
        let (te, rv) = (&self.judged.tip_error, &self.judged.residual);
        let rs = &self.path.rs;
        let dev = self.path.max_deviation_m;
        // Shown where the conditioning (or a blend) moved the path off a
        // waypoint by more than a micrometre.
        let conditioned = if dev > 1e-6 {
            format!(
                "          conditioned to {} waypoints, within {:.4} m of every waypoint (path_tolerance {} m)\n",
                self.path.conditioned.waypoints.len(),
                dev,
                crate::plan::path::fmt_num(self.spec.planner.path_tolerance)
            )
        } else {
            String::new()
        };
        format!(
            "boom      {} ({})\npath      {} ({} waypoints, {:.2} m, {} samples)\n{conditioned}planner   {} {:?}, {} iterations, residual {:.2e} m\nmotion    {:.2} s ({} law; time-optimal {:.2} s)\ntip error max {:.4} m  RMS {:.4} m  final {:.4} m\nresidual  {:.4} m, settles in {} (window {:.1} s)\nmodes     first {:.3} Hz at start, {:.3} Hz at end\nlimits    stroke speed {:.0} %, pump flow {:.0} %, force {:.0} %, least clearance {:.2} m\n",
            self.spec.name,
            self.boom_source,
            self.path_file.display(),
            self.path.path.waypoints.len(),
            rs.s.last().copied().unwrap_or(0.0),
            rs.points.len(),
            self.o.planner.name(),
            pl.status,
            pl.iterations,
            pl.max_position_residual_m,
            tl.law.timed.law.duration(),
            tl.profile_name,
            tl.optimal_duration,
            te.max_m,
            te.rms_m,
            te.final_m,
            rv.amplitude_m,
            rv.settling_time_s
                .map(|v| format!("{v:.2} s"))
                .unwrap_or_else(|| "never".into()),
            rv.window_s,
            tl.modes.first.first().copied().unwrap_or(f64::NAN),
            tl.modes.first.last().copied().unwrap_or(f64::NAN),
            100.0 * self.stroke_use(),
            100.0 * self.flow_use(),
            100.0 * self.sampled.max_force_ratio,
            self.judged.run.min_clearance_m
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A problem of `problems/` through the stages before the time law: its
    /// boom file, model and actuators, the file's options (edited by the
    /// test), its resampled path and its joint plan.
    struct Planned {
        spec: BoomSpec,
        model: Model,
        act: Actuators,
        o: SolveOptions,
        path: PathStage,
        pl: Plan,
    }

    impl Planned {
        /// `problems/<name>`, planned with the file's options edited by `edit`.
        fn new(name: &str, edit: impl FnOnce(&mut SolveOptions)) -> Self {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("problems")
                .join(name);
            let spec = crate::config::load_boom(&dir.join("boom.toml")).unwrap();
            let model = Model::new(&spec).unwrap();
            let act = Actuators::from_spec(&spec).unwrap();
            let mut o = SolveOptions::from_spec(&spec);
            edit(&mut o);
            let mut path = read_and_resample(&spec, &dir.join("path.csv")).unwrap();
            let pl = plan_joints(&model, &spec, &o, &mut path.rs).unwrap().plan;
            Self {
                spec,
                model,
                act,
                o,
                path,
                pl,
            }
        }

        /// What the stages after the plan read.
        fn run(&self) -> Run<'_> {
            Run {
                model: &self.model,
                act: &self.act,
                spec: &self.spec,
                o: &self.o,
            }
        }
    }

    /// A 90 deg corner from (0, 0) over (2, 0) to (2, 2), rounded over
    /// `d = 0.5 m` and resampled at 0.1 m, a sample inserted in every
    /// interval: each lies on the path, within 1e-9 m of the two straight
    /// pieces or of the quintic blend written out from its definition
    /// (`p(u) = h0 A + h5 C + m (h1 u_in + h4 u_out)`, `A = (1.5, 0)`,
    /// `C = (2, 0.5)`, `m = 2 d`), the nearest point of the blend found
    /// by golden section; and halfway along the interval by arc length (the
    /// two halves' chords equal within 2e-3 of the spacing: the blend's
    /// arc length is its 64-chord table's, interpolated in `u`). The chord's
    /// midpoint is `h^2 kappa / 8` (about 2 mm here) off the blend.
    #[test]
    fn inserted_samples_lie_on_the_rounded_path() {
        use crate::plan::path::{Rounding, parse_path, resample_rounded};
        let path = parse_path("x,y\n0,0\n2,0\n2,2\n".as_bytes(), "path.csv").unwrap();
        let rounding = Rounding {
            corner_m: 0.5,
            jog_m: 0.0,
            small_turn_m: 0.0,
        };
        let rs = resample_rounded(&path, 0.1, rounding).unwrap();
        let all: Vec<usize> = (0..rs.s.len() - 1).collect();
        let f = with_midpoints(&rs, &all);
        assert_eq!(f.s.len(), 2 * rs.s.len() - 1);
        let blend = |u: f64| {
            let (u3, u4, u5) = (u.powi(3), u.powi(4), u.powi(5));
            let h0 = 1.0 - 10.0 * u3 + 15.0 * u4 - 6.0 * u5;
            let h1 = u - 6.0 * u3 + 8.0 * u4 - 3.0 * u5;
            let h4 = -4.0 * u3 + 7.0 * u4 - 3.0 * u5;
            let h5 = 1.0 - h0;
            [h0 * 1.5 + h5 * 2.0 + h1, h5 * 0.5 + h4]
        };
        let dist = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        let to_blend = |p: [f64; 2]| {
            let k = (0..=1000)
                .min_by(|&a, &b| {
                    let (a, b) = (a as f64 / 1000.0, b as f64 / 1000.0);
                    dist(blend(a), p).total_cmp(&dist(blend(b), p))
                })
                .unwrap();
            let (mut lo, mut hi) = ((k as f64 - 1.0) / 1000.0, (k as f64 + 1.0) / 1000.0);
            let (lo0, hi0) = (lo.max(0.0), hi.min(1.0));
            (lo, hi) = (lo0, hi0);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..100 {
                let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
                if dist(blend(x1), p) < dist(blend(x2), p) {
                    hi = x2;
                } else {
                    lo = x1;
                }
            }
            dist(blend(0.5 * (lo + hi)), p)
        };
        let to_path = |p: [f64; 2]| {
            let first = if p[0] <= 1.5 {
                p[1].abs()
            } else {
                f64::INFINITY
            };
            let second = if p[1] >= 0.5 {
                (p[0] - 2.0).abs()
            } else {
                f64::INFINITY
            };
            first.min(second).min(to_blend(p))
        };
        let mut on_blend = 0;
        for j in (1..f.s.len()).step_by(2) {
            let p = f.points[j];
            let d = to_path(p);
            assert!(
                d < 1e-9,
                "inserted sample {j} at {p:?} is {d:e} m off the path"
            );
            let halves = (dist(f.points[j - 1], p), dist(p, f.points[j + 1]));
            assert!(
                (halves.0 - halves.1).abs() < 1e-3 * (halves.0 + halves.1),
                "sample {j}: halves {halves:?}"
            );
            on_blend += usize::from(p[0] > 1.5 && p[1] < 0.5);
        }
        assert!(on_blend >= 8, "{on_blend} inserted samples on the blend");
    }

    /// `holding_rises` on one rigid link (10 m, 1000 kg, 500 kg at the
    /// tip) held by one cylinder from `A = (2, -1.5)` m below the joint to
    /// `B = (2.5, 0.8)` m on the link: its holding force is, in closed form,
    /// `F(alpha) = g (m L / 2 + M L) cos(alpha) / r(alpha)` with the arm
    /// `r = (A x R(alpha) B) / |R(alpha) B - A|`, and the ratio `F /
    /// available` peaks at `alpha*` (found on a fine grid over -0.6..1.2
    /// rad, where the arm stays above 0.3 m). Five samples
    /// with `alpha` linear in `s` (the joint path is then that line), the
    /// peak at the 4th of the 8 judged points of interval 1: the rise
    /// there is `rho(alpha*) - max(limit, rho_1, rho_2)`, 0 in the other
    /// (monotone) intervals, `rho(alpha*) - limit` for a limit between the
    /// samples' ratios and the peak, and 0 everywhere for a limit above it.
    #[test]
    fn holding_rise_is_the_closed_form_peak_above_the_samples() {
        let text = "gravity = 9.81\nbase = [0.0, 0.0]\nground_y = -50.0\nclearance = 0.0\n\
            [[links]]\nlength = 10.0\nmass = 1000.0\nei = 1.0e9\nmodes = 0\n\
            point_masses = [{ x = 10.0, mass = 500.0 }]\njoint_limits = [-1.0, 1.5]\n\
            [links.cylinder]\nparent_point = [2.0, -1.5]\nlink_point = [2.5, 0.8]\n\
            length_range = [0.5, 6.0]\nbore_mm = 63.0\nrod_mm = 36.0\nvalve_flow_lpm = 100.0\n";
        let spec: BoomSpec = toml::from_str(text).unwrap();
        let model = Model::new(&spec).unwrap();
        let cylinders = crate::hydraulics::cylinders(&spec).unwrap();
        let params = &cylinders[0].as_ref().unwrap().params;
        let (a, b) = ([2.0, -1.5], [2.5, 0.8]);
        let rho = |al: f64| {
            let (sn, cs) = al.sin_cos();
            let rb = [cs * b[0] - sn * b[1], sn * b[0] + cs * b[1]];
            let r = (a[0] * rb[1] - a[1] * rb[0]) / (rb[0] - a[0]).hypot(rb[1] - a[1]);
            let tau = 9.81 * (1000.0 * 5.0 + 500.0 * 10.0) * cs;
            force_ratio(params, tau / r).abs()
        };
        let peak = (0..=250_000)
            .map(|k| -0.6 + 1.8 * k as f64 / 250_000.0)
            .max_by(|x, y| rho(*x).total_cmp(&rho(*y)))
            .unwrap();
        assert!(peak > 0.2 && peak < 0.5, "peak at {peak} rad");
        let d = 0.4;
        let s: Vec<f64> = (0..5).map(f64::from).collect();
        let at = |x: f64| peak + d * (x - 1.0 - 4.0 / 9.0);
        let alpha: Vec<Vec<f64>> = s.iter().map(|&x| vec![at(x)]).collect();
        let ranges = [spec.links[0].joint_range()];
        let rises = |limit| holding_rises(&model, &cylinders, &ranges, limit, &s, &alpha).unwrap();
        let (r1, r2) = (rho(at(1.0)), rho(at(2.0)));
        let want = rho(peak) - r1.max(r2);
        assert!(
            want > 2.0 * HOLDING_RISE_TOLERANCE,
            "constructed rise {want}"
        );
        let got = rises(0.1);
        assert!((got[1] - want).abs() < 1e-9, "{got:?} vs {want}");
        for k in [0, 2, 3] {
            assert_eq!(got[k], 0.0, "{got:?}");
        }
        let limit = r1.max(r2) + 0.5 * want;
        let got = rises(limit);
        assert!((got[1] - (rho(peak) - limit)).abs() < 1e-9, "{got:?}");
        assert_eq!(rises(rho(peak) + 1e-6), vec![0.0; 4]);
    }

    /// `with_midpoints` inserts a sample in the named intervals only, its
    /// `s`, time and last-link angle halfway; with none named it returns
    /// the samples unchanged.
    #[test]
    fn midpoints_are_inserted_in_the_named_intervals_only() {
        let rs = Resampled {
            points: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [1.0, 3.0]],
            s: vec![0.0, 1.0, 3.0, 4.0],
            waypoint_index: vec![Some(0), None, Some(1), Some(2)],
            t: Some(vec![0.0, 2.0, 6.0, 8.0]),
            phi: Some(vec![0.0, 0.1, 0.3, 0.4]),
            curve: Arc::new(crate::plan::path::PathCurve::polyline(&[
                [0.0, 0.0],
                [1.0, 0.0],
                [1.0, 2.0],
                [1.0, 3.0],
            ])),
        };
        let f = with_midpoints(&rs, &[1, 2]);
        assert_eq!(f.s, vec![0.0, 1.0, 2.0, 3.0, 3.5, 4.0]);
        assert_eq!(
            f.points,
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [1.0, 1.0],
                [1.0, 2.0],
                [1.0, 2.5],
                [1.0, 3.0]
            ]
        );
        assert_eq!(
            f.waypoint_index,
            vec![Some(0), None, None, Some(1), None, Some(2)]
        );
        assert_eq!(f.t, Some(vec![0.0, 2.0, 4.0, 6.0, 7.0, 8.0]));
        let phi = f.phi.unwrap();
        for (a, b) in phi.iter().zip([0.0, 0.1, 0.2, 0.3, 0.35, 0.4]) {
            assert!((a - b).abs() < 1e-15, "{phi:?}");
        }
        assert_eq!(with_midpoints(&rs, &[]), rs);
    }

    /// The speed cap around sharp corners: on a polyline resampled at 0.1 m
    /// with a 125 deg corner, the samples within two spacings and 1.5 first
    /// periods at `v_c` of it get `v_c = 2 h f_2 / 3`, every other sample
    /// none (infinite); a path whose only
    /// corner turns by 90 deg, or a tip speed limit already below `v_c`,
    /// gets `None`.
    #[test]
    fn sharp_corners_hold_the_tip_to_a_crawl() {
        let turn = 125f64.to_radians();
        let (a, b) = ([0.0, 0.0], [1.0, 0.0]);
        let c = [b[0] + turn.cos(), b[1] + turn.sin()];
        let d = [c[0] + turn.sin(), c[1] - turn.cos()];
        let text = format!(
            "x,y\n{},{}\n{},{}\n{},{}\n{},{}\n",
            a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]
        );
        let p = crate::plan::path::parse_path(text.as_bytes(), "path.csv").unwrap();
        let rs = crate::plan::path::resample(&p, 0.1).unwrap();
        let (v, f1, f2) = (1.0, 0.5, 1.2);
        let cap = sharp_corner_speed_cap(&rs, v, f1, f2).expect("a sharp corner");
        let v_c = 2.0 * 0.1 * f2 / CORNER_CROSSING_PERIODS;
        let zone = 0.2 + CORNER_HOLD_PERIODS * v_c / f1;
        let k = rs
            .waypoint_index
            .iter()
            .position(|w| *w == Some(1))
            .unwrap();
        let mut slow = 0;
        for (j, (&x, &s)) in cap.iter().zip(&rs.s).enumerate() {
            if (s - rs.s[k]).abs() < zone + 1e-6 {
                assert!((x - v_c).abs() < 1e-9 * v_c, "sample {j}: {x}");
                slow += 1;
            } else {
                assert_eq!(x, f64::INFINITY, "sample {j} at s = {s}");
            }
        }
        assert_eq!(slow, 9, "the corner and four samples each side");
        // the 90 deg corner alone (a square's side), and a law already
        // slower than v_c: nothing to hold
        let sq = crate::plan::path::parse_path("x,y\n0,0\n1,0\n1,1\n".as_bytes(), "p").unwrap();
        let rs_sq = crate::plan::path::resample(&sq, 0.1).unwrap();
        assert!(sharp_corner_speed_cap(&rs_sq, v, f1, f2).is_none());
        assert!(sharp_corner_speed_cap(&rs, 0.5 * v_c, f1, f2).is_none());
        // a boom without a tip speed limit (time_law passes infinity) is
        // held the same
        let free = sharp_corner_speed_cap(&rs, f64::INFINITY, f1, f2).expect("no tip limit");
        assert_eq!(free, cap);
    }

    /// The simulation started beside the time law tracks the reference
    /// built without the flexible inverse dynamics: with a cylinder on every
    /// joint it is the one built with them, bit for bit, and without one the
    /// dynamic feed-forward cannot be built without them.
    #[test]
    fn reference_without_the_flexible_forces_is_the_same() {
        let p = Planned::new("paper-2arm", |o| o.feedforward = Feedforward::Dynamic);
        let (model, o, path, pl, run) = (&p.model, &p.o, &p.path, &p.pl, p.run());
        assert!(p.act.cylinders.iter().all(Option::is_some));
        let mut ws = Workspace::new(model);
        let mut ws_ref = Workspace::new(model);
        let mut calls = 0;
        let (ts, early) = time_law(
            &run,
            &mut ws,
            &path.rs,
            pl,
            None,
            None,
            &mut |rows, samples, motion| {
                calls += 1;
                assert!(!reference_needs_flexible(o, model, rows));
                Some(
                    reference(&run, &mut ws_ref, &path.rs, pl, rows, samples, motion, None)
                        .unwrap(),
                )
            },
        )
        .unwrap();
        assert_eq!((calls, ts.law.laws), (1, 1));
        let early = early.expect("the first law is kept and its reference handed back");
        let id = &ts.law.inverse;
        let full = reference(
            &run,
            &mut ws,
            &path.rs,
            pl,
            &ts.force_rows,
            &ts.law.samples,
            &ts.law.motion,
            Some(&id.force),
        )
        .unwrap();
        let bits =
            |v: &[Vec<f64>]| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        assert_eq!(bits(&early.force_ff), bits(&full.force_ff));
        assert_eq!(bits(&early.alpha_ddot), bits(&full.alpha_ddot));
        assert_eq!(early.t, full.t);
        // the feed-forward differs from the flexible forces (they are not
        // what either reference carries during the motion)
        let k = ts.law.samples.len() / 2;
        assert!((full.force_ff[k][0] - id.force[k][0]).abs() > 1e-9 * id.force[k][0].abs());
        // a joint without a force row needs the flexible torque
        let rows = &ts.force_rows[..1];
        assert!(reference_needs_flexible(o, model, rows));
        let e = reference(
            &run,
            &mut ws,
            &path.rs,
            pl,
            rows,
            &ts.law.samples,
            &ts.law.motion,
            None,
        );
        assert!(matches!(e, Err(crate::Error::Numerical(_))));
        let o_static = SolveOptions {
            feedforward: Feedforward::Static,
            ..o.clone()
        };
        assert!(!reference_needs_flexible(&o_static, model, rows));
    }

    /// The raw deflection correction from path rates at nodes
    /// [`DEFLECTION_NODE_SPACING`] apart stays close to the correction
    /// evaluated at every sample from the sampled joint motion, and is that
    /// correction (to rounding) with a node at every sample.
    #[test]
    fn raw_deflection_correction_from_nodes_matches_every_sample() {
        use crate::control::deflection::InertialDeflection;
        let p = Planned::new("pump-42m5-slab", |_| ());
        let (model, path, pl, run) = (&p.model, &p.path, &p.pl, p.run());
        let mut ws = Workspace::new(model);
        let (ts, _) = time_law(&run, &mut ws, &path.rs, pl, None, None, &mut |_, _, _| {
            None::<()>
        })
        .unwrap();
        let (samples, motion) = (&ts.law.samples, &ts.law.motion);
        let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
        let m = t.len();
        let mut ev = InertialDeflection::new(model);
        let exact: Vec<Vec<f64>> = (0..m)
            .map(|k| {
                if k + 1 == m {
                    return vec![0.0; model.n];
                }
                ev.at(
                    &motion.alpha[k],
                    &motion.alpha_dot[k],
                    &motion.alpha_ddot[k],
                )
                .unwrap()
                .correction()
            })
            .collect();
        let worst = |raw: &[Vec<f64>]| -> (f64, f64) {
            let (mut err, mut peak) = (0.0_f64, 0.0_f64);
            for (r, e) in raw.iter().zip(&exact) {
                for (x, y) in r.iter().zip(e) {
                    err = err.max((x - y).abs());
                    peak = peak.max(y.abs());
                }
            }
            (err, peak)
        };
        let every = raw_deflection_correction(model, &ts.jp, &path.rs.s, samples, &t, 0.0).unwrap();
        let (e0, peak) = worst(&every);
        assert!(peak > 1e-5, "a correction to compare: peak {peak:e} rad");
        assert!(e0 <= 1e-9 * peak, "every sample: {e0:e} of {peak:e} rad");
        let nodes = raw_deflection_correction(
            model,
            &ts.jp,
            &path.rs.s,
            samples,
            &t,
            DEFLECTION_NODE_SPACING,
        )
        .unwrap();
        let (e1, _) = worst(&nodes);
        eprintln!("node spacing {DEFLECTION_NODE_SPACING} s: {e1:e} of {peak:e} rad");
        assert!(e1 <= 1e-3 * peak, "nodes: {e1:e} of {peak:e} rad");
        // a spacing far too coarse is seen
        let coarse =
            raw_deflection_correction(model, &ts.jp, &path.rs.s, samples, &t, 3.0).unwrap();
        assert!(worst(&coarse).0 > e1);
    }
}
