//! The `solve` pipeline (interface.md "Commands"): read the path, resample,
//! plan the joint angles, give the motion a time law, re-check every limit on
//! the sampled plan, compute the required cylinder forces, simulate with PD
//! tracking through the motion and a settle window, and collect the report.
//! Nothing here writes files: [`SolveOutcome::write`] does, whole or not at
//! all.

use crate::hydraulics::actuator::{HydraulicParams, force_ratio};
use crate::hydraulics::oil_joint_stiffness;
use crate::model::boom::{ActuatorKind, BoomSpec, Feedforward, Profile};
use crate::model::dynamics::potential_gradient;
use crate::model::kinematics::joint_positions;
use crate::model::modal::{JointCondition, frequencies};
use crate::model::statics::Statics;
use crate::model::{Model, Workspace};
use crate::plan::ik::{PlannerKind, PlannerSettings, plan};
use crate::plan::path::{PathSpec, read_path, resample};
use crate::report::metrics::{Residual, TipError, residual, tip_error};
use crate::report::outputs::sim_table;
use crate::report::{BoomSnapshot, ErrorPlot, OutputDir, Table, TipPlot};
use crate::sim::coupled::{JointTrajectory, SimResult, SimSettings, simulate_plan};
use crate::sim::inverse::{JointMotion, QuasiStatic, inverse_dynamics};
use crate::timing::{self, Constraints, CylinderLimit, JointPath, ShapedOptions, TimingLimits};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of one solve (the command line's flags over the boom file's).
#[derive(Debug, Clone)]
pub struct SolveOptions {
    /// Which tip the planner puts on the path.
    pub planner: PlannerKind,
    /// Time-law profile.
    pub profile: Profile,
    /// s, duration of the `fixed` profile.
    pub duration: f64,
    /// Actuator model of the simulation.
    pub actuator: ActuatorKind,
    /// Feed-forward of the controller.
    pub feedforward: Feedforward,
    /// s, output step.
    pub dt: f64,
    /// s, settle window.
    pub settle: f64,
    /// m, tolerances (exit 1 when exceeded).
    pub max_tip_error: Option<f64>,
    /// m.
    pub max_rms_error: Option<f64>,
    /// m.
    pub max_residual: Option<f64>,
}

impl SolveOptions {
    /// The boom file's settings.
    pub fn from_spec(spec: &BoomSpec) -> Self {
        Self {
            planner: PlannerKind::Flex,
            profile: spec.timing.profile,
            duration: spec.timing.duration,
            actuator: spec.simulation.actuator,
            feedforward: spec.simulation.feedforward,
            dt: spec.simulation.dt_output,
            settle: spec.simulation.settle,
            max_tip_error: spec.check.max_tip_error,
            max_rms_error: spec.check.max_rms_error,
            max_residual: spec.check.max_residual,
        }
    }
}

/// Everything a solve produced.
#[derive(Debug)]
pub struct SolveOutcome {
    /// `plan.csv`.
    pub plan_table: Table,
    /// `sim.csv`.
    pub sim_table: Table,
    /// `report.json`.
    pub report: Value,
    /// `tip.svg` content.
    pub tip_plot: TipPlot,
    /// `error.svg` content.
    pub error_plot: ErrorPlot,
    /// Tip error statistics.
    pub tip_error: TipError,
    /// Residual vibration.
    pub residual: Residual,
    /// s, motion duration.
    pub duration_s: f64,
    /// s, time-optimal duration.
    pub optimal_duration_s: f64,
    /// Tolerance failures (empty: passed).
    pub failures: Vec<String>,
    /// Short summary for stdout.
    pub summary: String,
}

/// Time-law limits from the boom file: stroke speeds from the rated valve
/// flow over the inflow area (`Q_N / A_A` extending, `Q_N / A_B`
/// retracting) or `max_speed`, whichever is lower; the shared pump flow; the
/// joint accelerations and the tip speed.
pub fn timing_limits(spec: &BoomSpec) -> TimingLimits {
    let cylinders = spec
        .links
        .iter()
        .map(|l| {
            l.cylinder.as_ref().map(|c| {
                let q_n = c.valve_flow_lpm / 60_000.0;
                let (aa, ab) = (c.area_a(), c.area_b());
                let cap = c.max_speed.unwrap_or(f64::INFINITY);
                CylinderLimit {
                    geometry: c.geometry(),
                    area_a: aa,
                    area_b: ab,
                    max_extend_speed: (q_n / aa).min(cap),
                    max_retract_speed: (q_n / ab).min(cap),
                }
            })
        })
        .collect();
    let n = spec.links.len();
    TimingLimits {
        cylinders,
        joint_speed: match &spec.limits.joint_speed {
            Some(js) => (0..n).map(|i| Some(js.get(i))).collect(),
            None => vec![],
        },
        joint_acceleration: (0..n)
            .map(|i| Some(spec.limits.joint_acceleration.get(i)))
            .collect(),
        pump_flow: Some(spec.hydraulics.pump_flow_lpm / 60_000.0),
        tip_speed: Some(spec.limits.tip_speed),
    }
}

/// First (and second) natural frequency in Hz at the static pose `z`:
/// with the oil-column joint stiffness where the boom has cylinders, joints
/// locked otherwise.
pub fn first_frequencies(
    model: &Model,
    ws: &mut Workspace,
    z: &[f64],
) -> crate::Result<(f64, f64)> {
    let alpha = model.alphas(z);
    let mut grad = vec![0.0; model.ndof];
    potential_gradient(model, ws, z, &mut grad);
    let st = Statics {
        z: z.to_vec(),
        torques: model.links.iter().map(|l| grad[l.offset]).collect(),
        iterations: 0,
        residual: 0.0,
    };
    let f = match oil_joint_stiffness(model, &alpha)? {
        Some(k) => frequencies(model, ws, &st, &JointCondition::Hydraulic(k)),
        None => frequencies(model, ws, &st, &JointCondition::Locked),
    };
    Ok((
        f.first().copied().unwrap_or(f64::NAN),
        f.get(1).copied().unwrap_or(f64::NAN),
    ))
}

/// Quasi-static force rows per cylinder joint at the grid points `s`:
/// `(joint, a/r, b/r, c/r, lo, hi)` with `tau = a s'' + b s'^2 + c`
/// (model.md 7b) and the available force in each direction.
/// Per-sample, per-joint series.
type Series = Vec<Vec<f64>>;

type ForceRow = (usize, Vec<f64>, Vec<f64>, Vec<f64>, f64, f64);

fn force_coefficients(
    model: &Model,
    spec: &BoomSpec,
    jp: &JointPath,
    s: &[f64],
) -> crate::Result<Vec<ForceRow>> {
    let n = model.n;
    let mut qs = QuasiStatic::new(model);
    let mut rows: Vec<ForceRow> = Vec::new();
    let mut cyl = Vec::new();
    for (i, l) in spec.links.iter().enumerate() {
        if let Some(c) = &l.cylinder {
            let p = HydraulicParams::from_spec(c, &spec.hydraulics, &l.display_name(i))?;
            let (ext, ret) = crate::hydraulics::actuator::available_force(&p);
            cyl.push((i, c.geometry()));
            rows.push((
                i,
                Vec::with_capacity(s.len()),
                Vec::with_capacity(s.len()),
                Vec::with_capacity(s.len()),
                -ret,
                ext,
            ));
        }
    }
    let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for &sk in s {
        jp.eval_into(sk, &mut a, &mut d1, &mut d2);
        let co = qs.coefficients(&a, &d1, &d2)?;
        for (row, (i, g)) in rows.iter_mut().zip(&cyl) {
            let r = g.moment_arm(a[*i]);
            row.1.push(co.a[*i] / r);
            row.2.push(co.b[*i] / r);
            row.3.push(co.c[*i] / r);
        }
    }
    Ok(rows)
}

/// The time-law constraints plus "force cylinder i" rows: the force within
/// the fraction `margin` of the available force, the dynamic part
/// (`a s'' + b s'^2`) scaled by `scale` around the holding force `c`
/// (`scale < 1` slows the law where the flexible loads exceed the
/// quasi-static ones).
fn with_force_limits(
    base: &Constraints,
    rows: &[ForceRow],
    margin: f64,
    scale: f64,
) -> crate::Result<Constraints> {
    let mut c = base.clone();
    for (i, a, b, cc, lo, hi) in rows {
        let lo_v: Vec<f64> = cc
            .iter()
            .map(|&ck| ck + scale * (lo * margin - ck))
            .collect();
        let hi_v: Vec<f64> = cc
            .iter()
            .map(|&ck| ck + scale * (hi * margin - ck))
            .collect();
        c.push_second_order(&format!("force cylinder {}", i + 1), a, b, cc, &lo_v, &hi_v)?;
    }
    Ok(c)
}

/// A pose whose holding force alone exceeds the margin is infeasible:
/// names the sample (waypoint), the cylinder and the ratio.
fn check_holding(
    rows: &[ForceRow],
    margin: f64,
    rs: &crate::plan::path::Resampled,
    model: &Model,
) -> crate::Result<()> {
    for (i, _, _, cc, lo, hi) in rows {
        for (k, &ck) in cc.iter().enumerate() {
            let ratio = if ck >= 0.0 { ck / hi } else { ck / -lo };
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
                    i + 1,
                    model.links[*i].name,
                    100.0 * ratio.abs(),
                    margin
                )));
            }
        }
    }
    Ok(())
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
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

/// Solve a path file with a boom: the whole pipeline, no file output.
pub fn solve(
    spec: &BoomSpec,
    boom_source: &str,
    path_file: &Path,
    o: &SolveOptions,
) -> crate::Result<SolveOutcome> {
    let t_all = Instant::now();
    let model = Model::new(spec)?;
    let n = model.n;
    let mut ws = Workspace::new(&model);
    // 1. path
    let t0 = Instant::now();
    let path: PathSpec = read_path(path_file)?;
    for w in &path.warnings {
        eprintln!("warning: {w}");
    }
    let mut rs = resample(&path, spec.planner.resample)?;
    if rs.points.len() < 3 {
        // A rest-to-rest time law needs two grid intervals at least (zero
        // speed at both ends, motion in between): a path shorter than one
        // resample step is split in two halves instead.
        let len = rs.s.last().copied().unwrap_or(0.0);
        rs = resample(&path, 0.5 * len)?;
    }
    let t_read = t0.elapsed().as_secs_f64();
    // 2. plan
    let t0 = Instant::now();
    let settings = PlannerSettings::from_spec(spec)?;
    let phi: Option<Vec<Option<f64>>> = rs
        .phi
        .as_ref()
        .map(|v| v.iter().map(|&p| Some(p)).collect());
    let pl = plan(
        &model,
        &rs.points,
        phi.as_deref(),
        &rs.waypoint_index,
        &settings,
        o.planner,
    )?;
    let t_plan = t0.elapsed().as_secs_f64();
    // 3. time law
    let t0 = Instant::now();
    let jp = JointPath::new(&rs.s, &pl.alpha)?;
    let limits = timing_limits(spec);
    let base_cons = Constraints::from_limits(&jp, None, &limits, None)?;
    // quasi-static cylinder forces along the path (model.md 7b):
    // F_i = (a_i s'' + b_i s'^2 + c_i) / r_i, within the force margin
    let force_rows = force_coefficients(&model, spec, &jp, &rs.s)?;
    let mut force_scale = 1.0;
    check_holding(&force_rows, spec.limits.force_margin, &rs, &model)?;
    // the limits themselves (every sampled trajectory is checked against
    // these; `cons` may be tightened to meet them)
    let limits_cons = with_force_limits(&base_cons, &force_rows, spec.limits.force_margin, 1.0)?;
    let mut cons = with_force_limits(
        &base_cons,
        &force_rows,
        spec.limits.force_margin,
        force_scale,
    )?;
    let optimal = timing::optimal(&cons).map_err(crate::Error::from)?;
    let optimal_duration = optimal.law.duration();
    // modes along the path (for the shaped law and the report)
    let nmodes = 7.min(rs.s.len());
    let mut ms = Vec::with_capacity(nmodes);
    let mut f1 = Vec::with_capacity(nmodes);
    let mut f2 = Vec::with_capacity(nmodes);
    for j in 0..nmodes {
        let k = if nmodes == 1 {
            0
        } else {
            j * (rs.s.len() - 1) / (nmodes - 1)
        };
        let (a, b) = first_frequencies(&model, &mut ws, &pl.z_static[k])?;
        ms.push(rs.s[k]);
        f1.push(a);
        f2.push(b);
    }
    let mut timed_opt = None;
    let mut id_result = None;
    // (|ratio|, t, joint) of the last flexible inverse-dynamics peak that
    // exceeded the margin, for the message when every attempt fails
    let mut last_excess: Option<(f64, f64, usize)> = None;
    const ATTEMPTS: usize = 8;
    let shaped_opts = ShapedOptions {
        damping_ratio: spec.links[0].damping_ratio.clamp(0.0, 0.5),
        ..Default::default()
    };
    for attempt in 0..ATTEMPTS {
        let timed = if let Some(tg) = &rs.t {
            // path.csv `t` column: times at the waypoints replace the time law
            let (ss, tt): (Vec<f64>, Vec<f64>) = rs
                .waypoint_index
                .iter()
                .enumerate()
                .filter(|(_, w)| w.is_some())
                .map(|(k, _)| (rs.s[k], tg[k]))
                .unzip();
            timing::given(&cons, &ss, &tt).map_err(crate::Error::from)?
        } else {
            match o.profile {
                // the first attempt times with the constraints `optimal` was
                // solved on; later ones with tightened constraints
                Profile::Optimal if attempt == 0 => optimal.clone(),
                Profile::Optimal => timing::optimal(&cons).map_err(crate::Error::from)?,
                Profile::Fixed => timing::fixed(&cons, o.duration).map_err(crate::Error::from)?,
                Profile::Shaped => {
                    let fa = |s: f64| interp(&ms, &f1, s);
                    let fb = |s: f64| interp(&ms, &f2, s);
                    timing::shaped(&cons, &fa, Some(&fb), &shaped_opts)
                        .map_err(crate::Error::from)?
                }
            }
        };
        let samples = timing::sample(&timed.law, o.dt)?;
        // every produced trajectory is checked again against its limits on
        // the output samples; an excess between grid points tightens all
        // limits and re-times (a given or fixed timing is reported instead)
        let lu = match timing::check(&limits_cons, &jp, &samples) {
            Ok(u) => u,
            Err(v) if rs.t.is_none() && o.profile != Profile::Fixed && attempt + 1 < ATTEMPTS => {
                cons = cons.tightened((0.98 / v.ratio.max(1.0)).min(0.98));
                continue;
            }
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
        let (ja, jad, jadd): (Series, Series, Series) = {
            let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut xa = Vec::with_capacity(samples.len());
            let mut xd = Vec::with_capacity(samples.len());
            let mut xdd = Vec::with_capacity(samples.len());
            for smp in &samples {
                jp.eval_into(smp.s, &mut a, &mut d1, &mut d2);
                xa.push(a.clone());
                xd.push((0..n).map(|i| d1[i] * smp.sdot).collect::<Vec<f64>>());
                xdd.push(
                    (0..n)
                        .map(|i| d1[i] * smp.sddot + d2[i] * smp.sdot * smp.sdot)
                        .collect::<Vec<f64>>(),
                );
            }
            (xa, xd, xdd)
        };
        let tt: Vec<f64> = samples.iter().map(|s| s.t).collect();
        let id = inverse_dynamics(
            &model,
            JointMotion {
                t: &tt,
                alpha: &ja,
                alpha_dot: &jad,
                alpha_ddot: &jadd,
            },
        )?;
        let peak = id.peak_ratio.ratio.abs();
        let over = peak > spec.limits.force_margin * (1.0 + 1e-3);
        if over {
            last_excess = Some((peak, samples[id.peak_ratio.sample].t, id.peak_ratio.joint));
        }
        if over
            && rs.t.is_none()
            && o.profile != Profile::Fixed
            && force_scale > 0.05
            && attempt + 1 < ATTEMPTS
        {
            // the flexible loads exceed the quasi-static ones: slow the law
            // shrink the dynamic share by the excess of the flexible peak
            force_scale *= 0.9 * (spec.limits.force_margin / peak).min(0.99);
            cons = with_force_limits(
                &base_cons,
                &force_rows,
                spec.limits.force_margin,
                force_scale,
            )?;
            continue;
        }
        timed_opt = Some((timed, samples, lu));
        id_result = Some(id);
        break;
    }
    let (timed, samples, limit_use) = timed_opt.ok_or_else(|| {
        let margin = spec.limits.force_margin;
        crate::Error::Infeasible(match last_excess {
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
        })
    })?;
    let id = id_result.expect("set with timed");

    let t_timing = t0.elapsed().as_secs_f64();
    // 4. sampled plan: joint motion, static deflection, strokes, flow, forces
    let t0 = Instant::now();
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
    // holding torques along the planner samples
    let mut grad = vec![0.0; model.ndof];
    let tau_s: Vec<Vec<f64>> = pl
        .z_static
        .iter()
        .map(|z| {
            potential_gradient(&model, &mut ws, z, &mut grad);
            model.links.iter().map(|l| grad[l.offset]).collect()
        })
        .collect();
    let taupath = JointPath::new(&rs.s, &tau_s)?;
    let hyd: Vec<Option<HydraulicParams>> = spec
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            l.cylinder
                .as_ref()
                .map(|c| HydraulicParams::from_spec(c, &spec.hydraulics, &l.display_name(i)))
                .transpose()
        })
        .collect::<crate::Result<_>>()?;
    let geos: Vec<_> = spec
        .links
        .iter()
        .map(|l| l.cylinder.as_ref().map(|c| c.geometry()))
        .collect();
    let m = samples.len();
    let mut tr = JointTrajectory {
        t: Vec::with_capacity(m),
        alpha: Vec::with_capacity(m),
        alpha_dot: Vec::with_capacity(m),
        alpha_ddot: Vec::with_capacity(m),
        tip: Vec::with_capacity(m),
        force_ff: Vec::with_capacity(m),
    };
    let mut h: Vec<String> = ["t", "s", "tip_x", "tip_y"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for nm in ["alpha", "alpha_dot", "alpha_ddot", "stroke", "stroke_speed"] {
        h.extend((1..=n).map(|i| format!("{nm}_{i}")));
    }
    for (i, l) in model.links.iter().enumerate() {
        h.extend((1..=l.modes).map(|p| format!("q_{}_{p}", i + 1)));
    }
    h.push("flow_lpm".into());
    h.extend((1..=n).map(|i| format!("force_{i}")));
    h.extend((1..=n).map(|i| format!("force_ratio_{i}")));
    let mut plan_table = Table::new(h);
    let (mut a, mut d1, mut d2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut q, mut qd1, mut qd2) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let (mut ta, mut td1, mut td2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut max_force_ratio: f64 = 0.0;
    let mut max_flow: f64 = 0.0;
    let mut max_stroke_ratio: f64 = 0.0;
    for (kk, smp) in samples.iter().enumerate() {
        jp.eval_into(smp.s, &mut a, &mut d1, &mut d2);
        let ad: Vec<f64> = (0..n).map(|i| d1[i] * smp.sdot).collect();
        let add: Vec<f64> = (0..n)
            .map(|i| d1[i] * smp.sddot + d2[i] * smp.sdot * smp.sdot)
            .collect();
        if let Some(qp) = &qpath {
            qp.eval_into(smp.s, &mut q, &mut qd1, &mut qd2);
        }
        taupath.eval_into(smp.s, &mut ta, &mut td1, &mut td2);
        let tip = interp2(&rs.s, &rs.points, smp.s);
        let mut row = vec![smp.t, smp.s, tip[0], tip[1]];
        row.extend(&a);
        row.extend(&ad);
        row.extend(&add);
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
                    if let Some(Some(cl)) = limits.cylinders.get(i) {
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
        row.extend(&strokes);
        row.extend(&speeds);
        row.extend(&q);
        row.push(flow * 60_000.0);
        row.extend(&forces);
        row.extend(&ratios);
        plan_table.rows.push(row);
        tr.t.push(smp.t);
        tr.alpha.push(a.clone());
        tr.alpha_dot.push(ad);
        tr.alpha_ddot.push(add);
        tr.tip.push(tip);
        // feed-forward: inverse-dynamics force (dynamic) or static holding force
        // The law ends at rest, s'' jumping to 0: the last sample carries the
        // right-hand value, the static holding force, which the controller
        // then holds for the settle window.
        let last = kk + 1 == samples.len();
        let ff: Vec<f64> = match o.feedforward {
            Feedforward::Dynamic if !last => {
                // quasi-static inverse dynamics (model.md 7b): smooth and
                // ending exactly on the holding force; the flexible
                // inverse dynamics' elastic ringing is not in phase with the
                // real boom's and would be fed in as a disturbance
                let mut f = forces.clone();
                for (i, a2, b2, c2, _, _) in &force_rows {
                    f[*i] = interp(&rs.s, a2, smp.s) * smp.sddot
                        + interp(&rs.s, b2, smp.s) * smp.sdot * smp.sdot
                        + interp(&rs.s, c2, smp.s);
                }
                f
            }
            _ => (0..n)
                .map(|i| match &geos[i] {
                    Some(g) if hyd[i].is_some() => ta[i] / g.moment_arm(a[i]),
                    _ => ta[i],
                })
                .collect(),
        };
        tr.force_ff.push(ff);
    }
    if max_force_ratio > spec.limits.force_margin * (1.0 + 1e-3) {
        let (k, i) = plan_table
            .rows
            .iter()
            .enumerate()
            .flat_map(|(k, r)| (0..n).map(move |i| (k, i, r)))
            .filter(|(_, i, r)| r[r.len() - n + i].abs() >= max_force_ratio * (1.0 - 1e-12))
            .map(|(k, i, _)| (k, i))
            .next()
            .unwrap_or((0, 0));
        return Err(crate::Error::Infeasible(format!(
            "cylinder {} ({}) needs {:.1} % of its available force at t = {:.2} s (limits.force_margin = {:.2})",
            i + 1,
            model.links[i].name,
            100.0 * max_force_ratio,
            samples[k].t,
            spec.limits.force_margin
        )));
    }
    let t_forces = t0.elapsed().as_secs_f64();
    // 5. simulate
    let sim_settings = SimSettings {
        actuator: o.actuator,
        feedforward: o.feedforward,
        dt_output: o.dt,
        settle: o.settle,
        ..SimSettings::from_spec(spec)
    };
    let sim: SimResult = simulate_plan(&model, &tr, &sim_settings)?;
    // 6. report
    let t0 = Instant::now();
    let ts: Vec<f64> = sim.samples.iter().map(|s| s.t).collect();
    let tips: Vec<[f64; 2]> = sim.samples.iter().map(|s| s.tip).collect();
    let ptips: Vec<[f64; 2]> = sim.samples.iter().map(|s| s.plan_tip).collect();
    let te = tip_error(&ts, &tips, &ptips);
    let rv = residual(&ts, &tips, sim.motion_end);
    let mut failures = Vec::new();
    let mut judge = |name: &str, value: f64, tol: Option<f64>| {
        if let Some(tol) = tol
            && value > tol
        {
            failures.push(format!("{name} {value:.4} m > {tol} m"));
        }
    };
    judge("max tip error", te.max_m, o.max_tip_error);
    judge("RMS tip error", te.rms_m, o.max_rms_error);
    judge("residual vibration", rv.amplitude_m, o.max_residual);
    let min_clear = pl.min_clearance_m;
    let stroke_use = limit_use.stroke_speed().unwrap_or(max_stroke_ratio);
    let flow_use = limit_use
        .flow()
        .unwrap_or(max_flow / limits.pump_flow.unwrap_or(f64::INFINITY));
    let d = &timed.diagnostics;
    let report = json!({
        "boom": {"name": spec.name, "source": boom_source, "links": n, "dof": model.ndof},
        "path": {"file": path_file.display().to_string(), "waypoints": path.waypoints.len(), "samples": rs.points.len(), "length_m": rs.s.last().copied().unwrap_or(0.0)},
        "planner": {
            "kind": o.planner.name(),
            "status": format!("{:?}", pl.status),
            "iterations": pl.iterations,
            "max_position_residual_m": pl.max_position_residual_m,
            "wall_time_s": t_plan,
        },
        "timing": {
            "profile": if rs.t.is_some() { "given".to_string() } else { format!("{:?}", o.profile).to_lowercase() },
            "duration_s": timed.law.duration(),
            "time_optimal_duration_s": optimal_duration,
            "ratio_to_optimal": timed.law.duration() / optimal_duration,
            // re-timing after a sampled re-check shapes the law on tightened
            // limits: judge the budget against the untightened optimal law
            "status": match d.status {
                timing::Status::Converged
                    if o.profile == Profile::Shaped
                        && timed.law.duration() > (1.0 + shaped_opts.budget) * optimal_duration * (1.0 + 1e-9) =>
                {
                    format!("{:?}", timing::Status::OverBudget { ratio: timed.law.duration() / optimal_duration })
                }
                ref st => format!("{st:?}"),
            },
            "shaper_hz": d.shaper.as_ref().map(|sh| sh.design_hz.clone()),
            "notes": d.notes,
            "wall_time_s": t_timing,
        },
        "simulation": {
            "actuator": format!("{:?}", o.actuator).to_lowercase(),
            "feedforward": format!("{:?}", o.feedforward).to_lowercase(),
            "steps": sim.steps,
            "evaluations": sim.evaluations,
            "simulated_s": ts.last().copied().unwrap_or(0.0),
            "wall_time_s": sim.wall_time_s,
        },
        "tip_error": te,
        "residual_vibration": rv,
        "modes": {"first_hz_start": f1.first(), "first_hz_end": f1.last(), "second_hz_start": f2.first(), "second_hz_end": f2.last()},
        "limits": {
            "max_stroke_speed_ratio": stroke_use,
            "max_flow_ratio": flow_use,
            "max_force_ratio": max_force_ratio,
            "max_acceleration_ratio": limit_use.acceleration(),
            "max_tip_speed_ratio": limit_use.tip_speed(),
            "min_clearance_m": min_clear,
        },
        "check": {"passed": failures.is_empty(), "failures": failures},
        "wall_time_s": {
            "read": t_read, "plan": t_plan, "timing": t_timing, "forces": t_forces,
            "simulate": sim.wall_time_s, "total_before_output": t_all.elapsed().as_secs_f64(),
        },
    });
    let sim_tab = sim_table(&model, &sim);
    // plots
    let nd = model.ndof;
    let snaps: Vec<BoomSnapshot> = {
        let picks = [0.0, 0.25, 0.5, 0.75, 1.0];
        picks
            .iter()
            .map(|f| {
                let tt = f * sim.motion_end;
                let k = ts.partition_point(|&v| v < tt).min(ts.len() - 1);
                BoomSnapshot {
                    t_s: ts[k],
                    points: joint_positions(&model, &sim.samples[k].y[..nd]),
                }
            })
            .collect()
    };
    let tip_plot = TipPlot {
        title: format!(
            "{}: planned vs simulated tip ({} planner, {} law, {} actuator)",
            spec.name,
            o.planner.name(),
            format!("{:?}", o.profile).to_lowercase(),
            format!("{:?}", o.actuator).to_lowercase()
        ),
        planned: tr.tip.clone(),
        simulated: tips.clone(),
        waypoints: path.waypoints.clone(),
        ground_y: spec.ground_y,
        snapshots: snaps,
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
        max_tip_error: o.max_tip_error,
        max_residual: o.max_residual,
    };
    let _ = t0;
    let summary = format!(
        "boom      {} ({})\npath      {} ({} waypoints, {:.2} m, {} samples)\nplanner   {} {:?}, {} iterations, residual {:.2e} m\nmotion    {:.2} s ({} law; time-optimal {:.2} s)\ntip error max {:.4} m  RMS {:.4} m  final {:.4} m\nresidual  {:.4} m, settles in {} (window {:.1} s)\nmodes     first {:.3} Hz at start, {:.3} Hz at end\nlimits    stroke speed {:.0} %, pump flow {:.0} %, force {:.0} %, least clearance {:.2} m\n",
        spec.name,
        boom_source,
        path_file.display(),
        path.waypoints.len(),
        rs.s.last().copied().unwrap_or(0.0),
        rs.points.len(),
        o.planner.name(),
        pl.status,
        pl.iterations,
        pl.max_position_residual_m,
        timed.law.duration(),
        if rs.t.is_some() {
            "given".to_string()
        } else {
            format!("{:?}", o.profile).to_lowercase()
        },
        optimal_duration,
        te.max_m,
        te.rms_m,
        te.final_m,
        rv.amplitude_m,
        rv.settling_time_s
            .map(|v| format!("{v:.2} s"))
            .unwrap_or_else(|| "never".into()),
        rv.window_s,
        f1.first().copied().unwrap_or(f64::NAN),
        f1.last().copied().unwrap_or(f64::NAN),
        100.0 * stroke_use,
        100.0 * flow_use,
        100.0 * max_force_ratio,
        min_clear
    );
    let failures: Vec<String> = report["check"]["failures"]
        .as_array()
        .map(|v| {
            v.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    Ok(SolveOutcome {
        plan_table,
        sim_table: sim_tab,
        report,
        tip_plot,
        error_plot,
        tip_error: te,
        residual: rv,
        duration_s: timed.law.duration(),
        optimal_duration_s: optimal_duration,
        failures,
        summary,
    })
}

impl SolveOutcome {
    /// Write `plan.csv`, `sim.csv`, `report.json`, `tip.svg`, `error.svg`
    /// into `dir`: all rendered first, then written to temporary names and
    /// renamed together (a failure leaves a previous result untouched).
    pub fn write(&self, dir: &Path) -> crate::Result<PathBuf> {
        let plan = self.plan_table.to_csv()?;
        let sim = self.sim_table.to_csv()?;
        let mut rep = serde_json::to_string_pretty(&self.report)
            .map_err(|e| crate::Error::Numerical(e.to_string()))?;
        rep.push('\n');
        let tip = crate::report::plot::render_tip_svg(&self.tip_plot)?;
        let err = crate::report::plot::render_error_svg(&self.error_plot)?;
        let out = OutputDir::create(dir)?;
        out.write_all(&[
            ("plan.csv", &plan),
            ("sim.csv", &sim),
            ("report.json", rep.as_bytes()),
            ("tip.svg", tip.as_bytes()),
            ("error.svg", err.as_bytes()),
        ])?;
        Ok(dir.to_path_buf())
    }
}
