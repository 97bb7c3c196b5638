//! Output files of interface.md ("Output files"): `plan.csv` of a solve,
//! `sim.csv` of a coupled or free simulation, and `report.json` of a solve
//! ([`SolveReport`]).

use super::Table;
use super::metrics::{Energy, Residual, TipError};
use crate::model::Model;
use crate::model::kinematics::tip;
use crate::plan::ik::SolveStatus;
use crate::sim::coupled::SimResult;
use crate::sim::free::FreeSwing;
use crate::timing::Status;
use serde::Serialize;

/// Column names of the joint and modal states: `alpha_i, alpha_dot_i,
/// q_i_p, q_dot_i_p` (1-based).
fn state_headers(model: &Model) -> Vec<String> {
    let n = model.n;
    let mut h: Vec<String> = (1..=n).map(|i| format!("alpha_{i}")).collect();
    h.extend((1..=n).map(|i| format!("alpha_dot_{i}")));
    for (i, l) in model.links.iter().enumerate() {
        h.extend((1..=l.modes).map(|p| format!("q_{}_{p}", i + 1)));
    }
    for (i, l) in model.links.iter().enumerate() {
        h.extend((1..=l.modes).map(|p| format!("q_dot_{}_{p}", i + 1)));
    }
    h
}

fn state_values(model: &Model, y: &[f64], row: &mut Vec<f64>) {
    let nd = model.ndof;
    row.extend(model.links.iter().map(|l| y[l.offset]));
    row.extend(model.links.iter().map(|l| y[nd + l.offset]));
    for l in &model.links {
        row.extend((0..l.modes).map(|p| y[l.offset + 1 + p]));
    }
    for l in &model.links {
        row.extend((0..l.modes).map(|p| y[nd + l.offset + 1 + p]));
    }
}

/// One output sample of the planned motion (a row of `plan.csv`), joint
/// vectors of length `n` (NaN where a joint has no cylinder).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSample {
    /// s.
    pub t: f64,
    /// m, tip arc length.
    pub s: f64,
    /// m, planned tip (world frame).
    pub tip: [f64; 2],
    /// rad, `alpha_i`.
    pub alpha: Vec<f64>,
    /// rad/s.
    pub alpha_dot: Vec<f64>,
    /// rad/s^2.
    pub alpha_ddot: Vec<f64>,
    /// m, cylinder length `y_i(alpha_i)` (model.md 6).
    pub stroke: Vec<f64>,
    /// m/s, `r_i alpha_dot_i`.
    pub stroke_speed: Vec<f64>,
    /// m, static modal coordinates `q_i_p` (model order).
    pub q: Vec<f64>,
    /// m^3/s, total pump flow needed.
    pub flow: f64,
    /// N (N m without a cylinder), required force by the inverse dynamics
    /// (model.md 7b).
    pub force: Vec<f64>,
    /// Force over the available force in its direction.
    pub force_ratio: Vec<f64>,
}

/// `plan.csv`: `t, s, tip_x, tip_y, alpha_i, alpha_dot_i, alpha_ddot_i,
/// stroke_i, stroke_speed_i, q_i_p, flow_lpm, force_i, force_ratio_i`.
pub fn plan_table(model: &Model, samples: &[PlanSample]) -> Table {
    let n = model.n;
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
    let mut t = Table::new(h);
    for p in samples {
        let mut row = vec![p.t, p.s, p.tip[0], p.tip[1]];
        row.extend(&p.alpha);
        row.extend(&p.alpha_dot);
        row.extend(&p.alpha_ddot);
        row.extend(&p.stroke);
        row.extend(&p.stroke_speed);
        row.extend(&p.q);
        row.push(crate::units::m3s_to_lpm(p.flow));
        row.extend(&p.force);
        row.extend(&p.force_ratio);
        t.rows.push(row);
    }
    t
}

/// `report.json` of a solve (interface.md "Output files"); written with
/// sorted keys.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// The boom.
    pub boom: BoomInfo,
    /// The path.
    pub path: PathInfo,
    /// The planner stage.
    pub planner: PlannerInfo,
    /// The time-law stage.
    pub timing: TimingInfo,
    /// The simulation.
    pub simulation: SimulationInfo,
    /// Tip error over the run.
    pub tip_error: TipError,
    /// Residual vibration in the settle window.
    pub residual_vibration: Residual,
    /// First and second natural frequencies at the ends of the path.
    pub modes: ModesInfo,
    /// Use of the limits by the plan.
    pub limits: LimitsInfo,
    /// Hydraulic energy over the motion (null for the seed actuator).
    pub energy: Energy,
    /// The run's verdict.
    pub check: CheckInfo,
    /// s, wall time per stage.
    pub wall_time_s: WallTimes,
}

/// `report.json` `boom`.
#[derive(Debug, Clone, Serialize)]
pub struct BoomInfo {
    /// The boom file's name.
    pub name: String,
    /// Where the boom came from.
    pub source: String,
    /// Number of links `n`.
    pub links: usize,
    /// Degrees of freedom (joints and modes).
    pub dof: usize,
}

/// `report.json` `path`.
#[derive(Debug, Clone, Serialize)]
pub struct PathInfo {
    /// The path file.
    pub file: String,
    /// Waypoints in the file.
    pub waypoints: usize,
    /// Waypoints kept by the conditioning (`[planner] path_tolerance`).
    pub conditioned_waypoints: usize,
    /// Resampled points.
    pub samples: usize,
    /// m, polyline length.
    pub length_m: f64,
    /// m, the largest distance from a waypoint of the file to the planned
    /// (conditioned, resampled) path.
    pub max_deviation_m: f64,
}

/// `report.json` `planner`.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerInfo {
    /// `flex` or `rigid`.
    pub kind: &'static str,
    /// How the SQP ended (its `Debug` text).
    #[serde(serialize_with = "debug_text")]
    pub status: SolveStatus,
    /// SQP iterations.
    pub iterations: usize,
    /// m.
    pub max_position_residual_m: f64,
    /// s.
    pub wall_time_s: f64,
}

/// `report.json` `timing`.
#[derive(Debug, Clone, Serialize)]
pub struct TimingInfo {
    /// `optimal`, `shaped`, `fixed` or `given`.
    pub profile: String,
    /// s.
    pub duration_s: f64,
    /// s.
    pub time_optimal_duration_s: f64,
    /// `duration_s / time_optimal_duration_s`.
    pub ratio_to_optimal: f64,
    /// Whether the law met its budget.
    pub status: Status,
    /// Hz, the shaper's design frequencies.
    pub shaper_hz: Option<Vec<f64>>,
    /// Remarks of the profile.
    pub notes: Vec<String>,
    /// Laws the force re-timing produced (1: the first one was kept).
    pub laws: usize,
    /// TOPP-RA solves of the kept law.
    pub solves: usize,
    /// s.
    pub wall_time_s: f64,
}

/// `report.json` `simulation`.
#[derive(Debug, Clone, Serialize)]
pub struct SimulationInfo {
    /// `hydraulic` or `seed`.
    pub actuator: String,
    /// `dynamic` or `static`.
    pub feedforward: String,
    /// Integrator steps.
    pub steps: u32,
    /// Right-hand-side evaluations (those of the Jacobians included).
    pub evaluations: u32,
    /// Rejected integrator steps.
    pub rejected: u32,
    /// Jacobian evaluations.
    pub jacobians: u32,
    /// LU factorisations of the integrator's iteration matrix.
    pub factorisations: u32,
    /// s, simulated time.
    pub simulated_s: f64,
    /// s.
    pub wall_time_s: f64,
}

/// `report.json` `modes` (Hz).
#[derive(Debug, Clone, Serialize)]
pub struct ModesInfo {
    /// Hz.
    pub first_hz_start: Option<f64>,
    /// Hz.
    pub first_hz_end: Option<f64>,
    /// Hz.
    pub second_hz_start: Option<f64>,
    /// Hz.
    pub second_hz_end: Option<f64>,
}

/// `report.json` `limits`: largest use ratios and the least clearance.
#[derive(Debug, Clone, Serialize)]
pub struct LimitsInfo {
    /// Stroke speed over its limit.
    pub max_stroke_speed_ratio: f64,
    /// Pump flow over the pump's.
    pub max_flow_ratio: f64,
    /// Cylinder force over the available force.
    pub max_force_ratio: f64,
    /// Joint acceleration over its limit.
    pub max_acceleration_ratio: Option<f64>,
    /// Tip speed over its limit.
    pub max_tip_speed_ratio: Option<f64>,
    /// m, least height of the joints `o_2 .. o_n` above `ground_y` over
    /// the simulated run.
    pub min_clearance_m: f64,
    /// m, the same over the planned static poses.
    pub planned_min_clearance_m: f64,
}

/// `report.json` `check`.
#[derive(Debug, Clone, Serialize)]
pub struct CheckInfo {
    /// No failure.
    pub passed: bool,
    /// Each failure in words.
    pub failures: Vec<String>,
    /// What is worth knowing but does not fail the run.
    pub warnings: Vec<String>,
}

/// `report.json` `wall_time_s` (s).
#[derive(Debug, Clone, Serialize)]
pub struct WallTimes {
    /// Reading and resampling the path.
    pub read: f64,
    /// Planning.
    pub plan: f64,
    /// The time law.
    pub timing: f64,
    /// The sampled plan's forces.
    pub forces: f64,
    /// The simulation.
    pub simulate: f64,
    /// Everything before the output.
    pub total_before_output: f64,
}

fn debug_text<T: std::fmt::Debug, S: serde::Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&format!("{v:?}"))
}

impl SolveReport {
    /// The pretty JSON text, keys sorted, ending in a newline.
    pub fn to_json(&self) -> crate::Result<String> {
        // through `Value` for sorted keys (serde_json's map is a BTreeMap)
        let v = serde_json::to_value(self).map_err(|e| crate::Error::Numerical(e.to_string()))?;
        let mut s =
            serde_json::to_string_pretty(&v).map_err(|e| crate::Error::Numerical(e.to_string()))?;
        s.push('\n');
        Ok(s)
    }
}

/// `sim.csv` of a coupled simulation: `t, tip_x, tip_y, plan_tip_x,
/// plan_tip_y, tip_error, alpha_i, alpha_dot_i, q_i_p, q_dot_i_p, stroke_i,
/// force_i, p_a_i, p_b_i` (bar), `u_i, energy` (J).
pub fn sim_table(model: &Model, r: &SimResult) -> Table {
    let n = model.n;
    let mut h: Vec<String> = [
        "t",
        "tip_x",
        "tip_y",
        "plan_tip_x",
        "plan_tip_y",
        "tip_error",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    h.extend(state_headers(model));
    for name in ["stroke", "force", "p_a", "p_b", "u"] {
        h.extend((1..=n).map(|i| format!("{name}_{i}")));
    }
    h.push("energy".into());
    let mut t = Table::new(h);
    for s in &r.samples {
        let e = (s.tip[0] - s.plan_tip[0]).hypot(s.tip[1] - s.plan_tip[1]);
        let mut row = vec![s.t, s.tip[0], s.tip[1], s.plan_tip[0], s.plan_tip[1], e];
        state_values(model, &s.y, &mut row);
        row.extend(&s.stroke);
        row.extend(&s.force);
        row.extend(s.p_a.iter().map(|&p| crate::units::pa_to_bar(p)));
        row.extend(s.p_b.iter().map(|&p| crate::units::pa_to_bar(p)));
        row.extend(&s.u);
        row.push(s.energy);
        t.rows.push(row);
    }
    t
}

/// `sim.csv` of `simulate --free`: `t, tip_x, tip_y, alpha_i, alpha_dot_i,
/// q_i_p, q_dot_i_p, energy`.
pub fn free_table(model: &Model, r: &FreeSwing) -> Table {
    let mut h: Vec<String> = ["t", "tip_x", "tip_y"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(state_headers(model));
    h.push("energy".into());
    let mut t = Table::new(h);
    for (k, y) in r.traj.y.iter().enumerate() {
        let p = tip(model, &y[..model.ndof]);
        let mut row = vec![r.traj.t[k], p[0], p[1]];
        state_values(model, y, &mut row);
        row.push(r.energy[k]);
        t.rows.push(row);
    }
    t
}
