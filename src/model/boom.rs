//! The boom file (`boom.toml`, interface.md "boom.toml"): serde structures
//! whose field names are the file's keys, and their validation.
//!
//! Units are SI unless the key names another (`_mm`, `_l`, `_lpm`, `_bar`).

use serde::{Deserialize, Serialize};

/// Beam kinematics of model.md section 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BeamKinematics {
    /// Axially inextensible links: foreshortening `u_i = -1/2 int (v')^2`
    /// (geometric stiffening). The default.
    #[default]
    Inextensible,
    /// Linear assumed modes: `u_i = 0` (deflection and tip slope are still
    /// carried into the distal links).
    Linear,
    /// The seed paper's eq. 1 literally: `u_i = 0` and joint `i+1` at the
    /// *undeflected* tip of link `i` with link `i`'s tip slope not carried on.
    Paper,
}

/// One point mass on a link (`point_masses = [{ x, mass }]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointMass {
    /// m, distance from the link's base along the link.
    pub x: f64,
    /// kg.
    pub mass: f64,
}

/// `[links.cylinder]`: the cylinder acting across this link's joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSpec {
    /// m, point A in the parent frame (origin at the joint, axes along the
    /// parent's tip tangent; inertial axes for joint 1).
    pub parent_point: [f64; 2],
    /// m, point B in this link's base frame.
    pub link_point: [f64; 2],
    /// m, pin-to-pin length range `[y_min, y_max]`.
    pub length_range: [f64; 2],
    /// mm, piston diameter.
    pub bore_mm: f64,
    /// mm, rod diameter.
    pub rod_mm: f64,
    /// l, dead volumes `[V_A0, V_B0]` (hoses included).
    #[serde(default = "default_dead_volume")]
    pub dead_volume_l: [f64; 2],
    /// L/min per edge at `valve_dp_bar`.
    pub valve_flow_lpm: f64,
    /// bar, pressure drop per edge at which `valve_flow_lpm` is rated.
    #[serde(default = "default_valve_dp")]
    pub valve_dp_bar: f64,
    /// s, spool first-order lag `T_v`.
    #[serde(default = "default_valve_tc")]
    pub valve_time_constant: f64,
    /// N s/m, viscous friction `c_v` (hydraulic) / `c` (seed).
    #[serde(default = "default_visc")]
    pub friction_viscous: f64,
    /// N, Coulomb friction level `F_c` (hydraulic actuator).
    #[serde(default)]
    pub friction_coulomb: f64,
    /// m/s, smoothing speed `v_s` of the Coulomb term `F_c tanh(y'/v_s)`.
    #[serde(default = "default_vs")]
    pub friction_smoothing_speed: f64,
    /// m^3/(s Pa) internal leakage coefficient `C_L`.
    #[serde(default)]
    pub leakage: f64,
    /// kg, moving mass of rod and piston (`m_v` of the seed actuator).
    #[serde(default)]
    pub moving_mass: f64,
    /// m/s, optional explicit stroke-speed limit (both directions).
    #[serde(default)]
    pub max_speed: Option<f64>,
}

fn default_dead_volume() -> [f64; 2] {
    [1.0, 1.0]
}
fn default_valve_dp() -> f64 {
    10.0
}
fn default_valve_tc() -> f64 {
    0.05
}
fn default_visc() -> f64 {
    1.0e4
}
fn default_vs() -> f64 {
    0.005
}

/// `[links.control]`: PD gains of this joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// 1/rad (hydraulic actuator: spool per rad of error) or N/rad (seed).
    pub kp: f64,
    /// s/rad (hydraulic) or N s/rad (seed).
    pub kd: f64,
}

/// `[[links]]`: one boom section, base to tip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Section name used in messages and reports.
    #[serde(default)]
    pub name: String,
    /// m.
    pub length: f64,
    /// kg, spread uniformly.
    pub mass: f64,
    /// N m^2, bending stiffness.
    pub ei: f64,
    /// Number of cantilever modes, 0 (rigid) ..= 6.
    #[serde(default = "default_modes")]
    pub modes: usize,
    /// Modal damping ratio `zeta_i`.
    #[serde(default = "default_zeta")]
    pub damping_ratio: f64,
    /// Point masses along the link.
    #[serde(default)]
    pub point_masses: Vec<PointMass>,
    /// rad, relative joint range; optional where the cylinder sets it.
    #[serde(default)]
    pub joint_limits: Option<[f64; 2]>,
    /// The cylinder at this link's joint.
    #[serde(default)]
    pub cylinder: Option<CylinderSpec>,
    /// PD gains of this joint.
    #[serde(default)]
    pub control: Option<ControlSpec>,
}

fn default_modes() -> usize {
    2
}
fn default_zeta() -> f64 {
    0.02
}

/// `[hydraulics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydraulicsSpec {
    /// bar, supply pressure `p_S`.
    #[serde(default = "default_supply")]
    pub supply_bar: f64,
    /// bar, tank pressure `p_T`.
    #[serde(default = "default_tank")]
    pub tank_bar: f64,
    /// bar, effective bulk modulus `beta`.
    #[serde(default = "default_bulk")]
    pub bulk_modulus_bar: f64,
    /// L/min, pump flow shared by all cylinders.
    #[serde(default = "default_pump")]
    pub pump_flow_lpm: f64,
}

fn default_supply() -> f64 {
    320.0
}
fn default_tank() -> f64 {
    3.0
}
fn default_bulk() -> f64 {
    12000.0
}
fn default_pump() -> f64 {
    180.0
}

impl Default for HydraulicsSpec {
    fn default() -> Self {
        Self {
            supply_bar: default_supply(),
            tank_bar: default_tank(),
            bulk_modulus_bar: default_bulk(),
            pump_flow_lpm: default_pump(),
        }
    }
}

/// A scalar or one value per joint (`joint_acceleration = 0.3` or `[..]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// Same for every joint.
    Scalar(f64),
    /// One per joint, base to tip.
    List(Vec<f64>),
}

impl PerJoint {
    /// Value for joint `i` (0-based).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            PerJoint::Scalar(v) => *v,
            PerJoint::List(v) => v.get(i).copied().unwrap_or(f64::NAN),
        }
    }
}

/// `[limits]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// m/s, tip speed limit.
    #[serde(default = "default_tip_speed")]
    pub tip_speed: f64,
    /// rad/s^2, joint acceleration limit.
    #[serde(default = "default_joint_acc")]
    pub joint_acceleration: PerJoint,
    /// Fraction of each cylinder's available force a plan may use.
    #[serde(default = "default_force_margin")]
    pub force_margin: f64,
    /// rad/s, optional joint speed limit (in addition to stroke speeds).
    #[serde(default)]
    pub joint_speed: Option<PerJoint>,
}

fn default_tip_speed() -> f64 {
    1.0
}
fn default_joint_acc() -> PerJoint {
    PerJoint::Scalar(0.3)
}
fn default_force_margin() -> f64 {
    0.85
}

impl Default for LimitsSpec {
    fn default() -> Self {
        Self {
            tip_speed: default_tip_speed(),
            joint_acceleration: default_joint_acc(),
            force_margin: default_force_margin(),
            joint_speed: None,
        }
    }
}

/// `[planner] weights = { motion, flexure, smooth }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerWeights {
    /// Weight of joint motion between samples.
    #[serde(default = "one")]
    pub motion: f64,
    /// Weight of the static elastic energy.
    #[serde(default = "one")]
    pub flexure: f64,
    /// Weight of the second difference of the joint angles.
    #[serde(default = "default_smooth")]
    pub smooth: f64,
}

fn one() -> f64 {
    1.0
}
fn default_smooth() -> f64 {
    0.1
}

impl Default for PlannerWeights {
    fn default() -> Self {
        Self {
            motion: 1.0,
            flexure: 1.0,
            smooth: 0.1,
        }
    }
}

/// `[planner]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSpec {
    /// Cost weights.
    #[serde(default)]
    pub weights: PlannerWeights,
    /// m between planned points along the path.
    #[serde(default = "default_resample")]
    pub resample: f64,
    /// rad, optional initial joint angles (relative).
    #[serde(default)]
    pub alpha_start: Option<Vec<f64>>,
}

fn default_resample() -> f64 {
    0.1
}

impl Default for PlannerSpec {
    fn default() -> Self {
        Self {
            weights: PlannerWeights::default(),
            resample: default_resample(),
            alpha_start: None,
        }
    }
}

/// Time-law profile (`[timing] profile`, `--profile`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Time-optimal under all limits.
    Optimal,
    /// Low residual vibration.
    #[default]
    Shaped,
    /// A smooth law of the given duration.
    Fixed,
}

/// `[timing]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSpec {
    /// Profile of the time law.
    #[serde(default)]
    pub profile: Profile,
    /// s, duration of the `fixed` law.
    #[serde(default = "default_duration")]
    pub duration: f64,
}

fn default_duration() -> f64 {
    5.0
}

impl Default for TimingSpec {
    fn default() -> Self {
        Self {
            profile: Profile::default(),
            duration: default_duration(),
        }
    }
}

/// Actuator model (`[simulation] actuator`, `--actuator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActuatorKind {
    /// Full two-chamber hydraulics with valve (model.md section 7).
    #[default]
    Hydraulic,
    /// The seed paper's force element (eq. 9, 11, 12).
    Seed,
}

/// Feed-forward of the controller (`--feedforward`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Feedforward {
    /// From the inverse dynamics along the plan (model.md 7b).
    #[default]
    Dynamic,
    /// Static holding force / nominal-flow spool ratio.
    Static,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Actuator model.
    #[serde(default)]
    pub actuator: ActuatorKind,
    /// s, output sample step.
    #[serde(default = "default_dt_output")]
    pub dt_output: f64,
    /// s, settle window after the motion.
    #[serde(default = "default_settle")]
    pub settle: f64,
    /// Feed-forward kind.
    #[serde(default)]
    pub feedforward: Feedforward,
    /// Relative tolerance of the integrator.
    #[serde(default = "default_rtol")]
    pub rtol: f64,
}

fn default_dt_output() -> f64 {
    0.01
}
fn default_settle() -> f64 {
    8.0
}
fn default_rtol() -> f64 {
    1e-6
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            actuator: ActuatorKind::default(),
            dt_output: default_dt_output(),
            settle: default_settle(),
            feedforward: Feedforward::default(),
            rtol: default_rtol(),
        }
    }
}

/// `[check]`: tolerances used by `boomplan check` and as `--max-*` defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CheckSpec {
    /// m, largest tip error.
    #[serde(default)]
    pub max_tip_error: Option<f64>,
    /// m, RMS tip error.
    #[serde(default)]
    pub max_rms_error: Option<f64>,
    /// m, residual vibration amplitude.
    #[serde(default)]
    pub max_residual: Option<f64>,
}

/// The whole boom file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoomSpec {
    /// Boom name.
    #[serde(default)]
    pub name: String,
    /// m/s^2, >= 0.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// m, joint 1 position `(x_b, y_b)`.
    #[serde(default)]
    pub base: [f64; 2],
    /// m, ground height.
    #[serde(default)]
    pub ground_y: f64,
    /// m, least height of every joint above `ground_y`.
    #[serde(default)]
    pub clearance: f64,
    /// Beam kinematics (model.md section 3).
    #[serde(default)]
    pub beam_kinematics: BeamKinematics,
    /// Sections, base to tip.
    pub links: Vec<LinkSpec>,
    /// Hydraulic supply.
    #[serde(default)]
    pub hydraulics: HydraulicsSpec,
    /// Motion limits.
    #[serde(default)]
    pub limits: LimitsSpec,
    /// Planner settings.
    #[serde(default)]
    pub planner: PlannerSpec,
    /// Time law settings.
    #[serde(default)]
    pub timing: TimingSpec,
    /// Simulation settings.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Tolerances.
    #[serde(default)]
    pub check: CheckSpec,
}

fn default_gravity() -> f64 {
    9.81
}
