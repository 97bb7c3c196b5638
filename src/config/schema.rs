//! The serde structures of the boom file: one per table, field names the
//! file's keys (interface.md "boom.toml"), and the helpers that read them
//! (cylinder areas and geometry, joint ranges, link names, model errors).
//!
//! Units are SI unless the key names another (`_mm`, `_l`, `_lpm`, `_bar`).

use super::defaults;
use crate::geometry::CylinderGeometry;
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
    #[serde(default = "defaults::dead_volume_l")]
    pub dead_volume_l: [f64; 2],
    /// L/min per edge at `valve_dp_bar`.
    pub valve_flow_lpm: f64,
    /// bar, pressure drop per edge at which `valve_flow_lpm` is rated.
    #[serde(default = "defaults::valve_dp_bar")]
    pub valve_dp_bar: f64,
    /// s, spool first-order lag `T_v`.
    #[serde(default = "defaults::valve_time_constant")]
    pub valve_time_constant: f64,
    /// N s/m, viscous friction `c_v` (hydraulic) / `c` (seed).
    #[serde(default = "defaults::friction_viscous")]
    pub friction_viscous: f64,
    /// N, Coulomb friction level `F_c` (hydraulic actuator).
    #[serde(default)]
    pub friction_coulomb: f64,
    /// m/s, smoothing speed `v_s` of the Coulomb term `F_c tanh(y'/v_s)`.
    #[serde(default = "defaults::friction_smoothing_speed")]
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
    /// Optional counterbalance (load-holding) valve on the return side,
    /// `counterbalance = { setting_bar, pilot_ratio }` (model.md 7; the law
    /// is [`crate::hydraulics::actuator::Counterbalance`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance: Option<CounterbalanceSpec>,
}

/// `counterbalance = { setting_bar, pilot_ratio, pilot_damping_s,
/// opening_band }` of a
/// `[links.cylinder]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CounterbalanceSpec {
    /// bar, setting `p_set`: the return-chamber pressure at which the valve
    /// starts to open with no pilot pressure.
    pub setting_bar: f64,
    /// Pilot ratio `k_pi` (dimensionless): the inflow chamber's pressure
    /// counts `k_pi` times towards the opening.
    pub pilot_ratio: f64,
    /// s, pilot damping `tau_p`: the time constant of the pilot line's
    /// damping orifice (the pilot pressure on the poppet lags the line's,
    /// first order); 0 = no lag. Default [`DEFAULT_PILOT_DAMPING`].
    #[serde(default = "default_pilot_damping")]
    pub pilot_damping_s: f64,
    /// Opening band (dimensionless, > 0): the rise of `p_out + k_pi
    /// p_pilot` above the setting, as a fraction of the setting, over which
    /// the valve goes from cracking to fully open (its pressure override).
    /// Default [`DEFAULT_OPENING_BAND`].
    #[serde(default = "default_opening_band")]
    pub opening_band: f64,
}

/// Default `counterbalance.opening_band`: 15 % of the setting from
/// cracking to full opening.
pub const DEFAULT_OPENING_BAND: f64 = 0.15;

fn default_opening_band() -> f64 {
    DEFAULT_OPENING_BAND
}

/// s, default `counterbalance.pilot_damping_s` (docs/decisions.md).
pub const DEFAULT_PILOT_DAMPING: f64 = 0.1;

fn default_pilot_damping() -> f64 {
    DEFAULT_PILOT_DAMPING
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
    #[serde(default = "defaults::modes")]
    pub modes: usize,
    /// Modal damping ratio `zeta_i`.
    #[serde(default = "defaults::damping_ratio")]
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

/// `[hydraulics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydraulicsSpec {
    /// bar, supply pressure `p_S`.
    #[serde(default = "defaults::supply_bar")]
    pub supply_bar: f64,
    /// bar, tank pressure `p_T`.
    #[serde(default = "defaults::tank_bar")]
    pub tank_bar: f64,
    /// bar, effective bulk modulus `beta`.
    #[serde(default = "defaults::bulk_modulus_bar")]
    pub bulk_modulus_bar: f64,
    /// L/min, pump flow shared by all cylinders.
    #[serde(default = "defaults::pump_flow_lpm")]
    pub pump_flow_lpm: f64,
    /// Load check valve in every section's supply channel: no flow from a
    /// chamber back into the supply line when its pressure is above `p_S`
    /// (default true; [`crate::hydraulics::actuator::CircuitValves`]).
    #[serde(default = "default_true")]
    pub load_check: bool,
    /// Anti-cavitation (make-up) check valves from tank into each chamber
    /// (default true).
    #[serde(default = "default_true")]
    pub makeup_valves: bool,
    /// bar, cracking pressure of the make-up check valves (default
    /// [`DEFAULT_MAKEUP_CRACKING_BAR`]).
    #[serde(default = "default_makeup_cracking")]
    pub makeup_cracking_bar: f64,
    /// bar, port (shock) relief setting of each chamber; absent:
    /// [`DEFAULT_PORT_RELIEF_FACTOR`] times `supply_bar`; `0`: none.
    #[serde(default)]
    pub port_relief_bar: Option<f64>,
}

/// bar, default `hydraulics.makeup_cracking_bar` (docs/decisions.md).
pub const DEFAULT_MAKEUP_CRACKING_BAR: f64 = 0.5;

/// Default `hydraulics.port_relief_bar` over `supply_bar` (docs/decisions.md).
pub const DEFAULT_PORT_RELIEF_FACTOR: f64 = 1.25;

fn default_true() -> bool {
    true
}

fn default_makeup_cracking() -> f64 {
    DEFAULT_MAKEUP_CRACKING_BAR
}

impl Default for HydraulicsSpec {
    fn default() -> Self {
        Self {
            supply_bar: defaults::supply_bar(),
            tank_bar: defaults::tank_bar(),
            bulk_modulus_bar: defaults::bulk_modulus_bar(),
            pump_flow_lpm: defaults::pump_flow_lpm(),
            load_check: true,
            makeup_valves: true,
            makeup_cracking_bar: DEFAULT_MAKEUP_CRACKING_BAR,
            port_relief_bar: None,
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
    #[serde(default = "defaults::tip_speed")]
    pub tip_speed: f64,
    /// rad/s^2, joint acceleration limit.
    #[serde(default = "defaults::joint_acceleration")]
    pub joint_acceleration: PerJoint,
    /// Fraction of each cylinder's available force a plan may use.
    #[serde(default = "defaults::force_margin")]
    pub force_margin: f64,
    /// Fraction of each valve's flow at the planned holding load (its spool
    /// travel) a plan may meter; the rest is the position loop's.
    #[serde(default = "defaults::flow_margin")]
    pub flow_margin: f64,
    /// rad/s, optional joint speed limit (in addition to stroke speeds).
    #[serde(default)]
    pub joint_speed: Option<PerJoint>,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        Self {
            tip_speed: defaults::tip_speed(),
            joint_acceleration: defaults::joint_acceleration(),
            force_margin: defaults::force_margin(),
            flow_margin: defaults::flow_margin(),
            joint_speed: None,
        }
    }
}

/// `[planner] weights = { motion, flexure, smooth }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerWeights {
    /// Weight of joint motion between samples.
    #[serde(default = "defaults::weight_motion")]
    pub motion: f64,
    /// Weight of the static elastic energy.
    #[serde(default = "defaults::weight_flexure")]
    pub flexure: f64,
    /// Weight of the second difference of the joint angles.
    #[serde(default = "defaults::weight_smooth")]
    pub smooth: f64,
    /// Weight of the cylinders' positive work along the path, over `m_total g
    /// l_total` (0: loads only as limits).
    #[serde(default = "defaults::weight_load")]
    pub load: f64,
}

impl Default for PlannerWeights {
    fn default() -> Self {
        Self {
            motion: defaults::WEIGHT_MOTION,
            flexure: defaults::WEIGHT_FLEXURE,
            smooth: defaults::WEIGHT_SMOOTH,
            load: defaults::WEIGHT_LOAD,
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
    #[serde(default = "defaults::resample")]
    pub resample: f64,
    /// rad, optional initial joint angles (relative).
    #[serde(default)]
    pub alpha_start: Option<Vec<f64>>,
    /// Holding force ratios are planned within `limits.force_margin` less
    /// this (the time law's dynamic share).
    #[serde(default = "defaults::load_headroom")]
    pub load_headroom: f64,
    /// rad, every planned joint angle is kept this far inside its range
    /// (the joint limits intersected with the stroke's); 0 plans on the
    /// limits.
    #[serde(default = "defaults::joint_margin")]
    pub joint_margin: f64,
    /// m, corners of the path are rounded over this length on each side of
    /// the waypoint (at most half of each adjacent segment; corners turning
    /// by more than 120 deg stay sharp); 0 keeps them sharp
    /// ([`crate::plan::path::resample_rounded`]).
    #[serde(default = "defaults::corner_blend")]
    pub corner_blend: f64,
    /// m, a jog (corners joined by segments shorter than twice this, whose
    /// directions before and after differ by at most 120 deg) is smoothed as
    /// one curve reaching this far along the segments around it; 0 leaves
    /// jogs to `corner_blend`.
    #[serde(default = "defaults::jog_blend")]
    pub jog_blend: f64,
    /// m, digitiser noise is removed within this distance of every waypoint
    /// ([`crate::plan::path::condition`]): the path is simplified within half
    /// of it and its small turns rounded within the other half; 0 takes the
    /// waypoints as they are.
    #[serde(default = "defaults::path_tolerance")]
    pub path_tolerance: f64,
}

impl Default for PlannerSpec {
    fn default() -> Self {
        Self {
            weights: PlannerWeights::default(),
            resample: defaults::resample(),
            alpha_start: None,
            load_headroom: defaults::load_headroom(),
            joint_margin: defaults::joint_margin(),
            corner_blend: defaults::corner_blend(),
            jog_blend: defaults::jog_blend(),
            path_tolerance: defaults::path_tolerance(),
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
    #[serde(default = "defaults::duration")]
    pub duration: f64,
    /// First-mode periods of the ramp of `s''` to zero by which the
    /// `optimal` and `shaped` laws end their last deceleration
    /// (`config::defaults::STOP_RAMP_PERIODS`, default 1; 0: the law stops
    /// with a step of `s''`, the time-optimal stop).
    #[serde(default = "defaults::stop_ramp_periods")]
    pub stop_ramp_periods: f64,
}

impl Default for TimingSpec {
    fn default() -> Self {
        Self {
            profile: Profile::default(),
            duration: defaults::duration(),
            stop_ramp_periods: defaults::stop_ramp_periods(),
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
    #[serde(default = "defaults::dt_output")]
    pub dt_output: f64,
    /// s, settle window after the motion.
    #[serde(default = "defaults::settle")]
    pub settle: f64,
    /// Feed-forward kind.
    #[serde(default)]
    pub feedforward: Feedforward,
    /// Relative tolerance of the integrator (default 1e-4, `atol = rtol / 100`).
    #[serde(default = "defaults::rtol")]
    pub rtol: f64,
    /// Load-pressure feedback gain `K_F` of the hydraulic controller (spool
    /// per unit of available force), model.md 7 extended; default 1.
    #[serde(default = "defaults::pressure_feedback")]
    pub pressure_feedback: f64,
    /// Ratio `N` of the least first frequency to the washout corner of the
    /// load-pressure feedback (`w_wo = w_1 / N`, [`crate::control::spool`]);
    /// 0 feeds back the static deviation too (the law without a washout).
    #[serde(default = "defaults::pressure_feedback_washout")]
    pub pressure_feedback_washout: f64,
    /// Share `beta` in `[0, 1)` of the position gain the load-pressure
    /// feedback may take back at a held pose whose holding force has an
    /// adverse stroke stiffness ([`crate::control::spool::scheduled_pressure_feedback`]);
    /// default 0.5; 0 is off: `K_F` everywhere.
    #[serde(default = "defaults::pressure_feedback_schedule")]
    pub pressure_feedback_schedule: f64,
    /// Gain `g` of the active damping term from the band-passed load
    /// pressure (dimensionless, [`crate::control::damping`]); 0 (the
    /// default) is off.
    #[serde(default = "defaults::active_damping")]
    pub active_damping: f64,
    /// Meter the oil columns' compression under the planned force's change
    /// in the feed-forward (model.md 7, [`crate::control::spool`]); default
    /// true.
    #[serde(default = "defaults::compression_feedforward")]
    pub compression_feedforward: bool,
    /// Correct the joint reference the controller tracks by the least joint
    /// change that cancels the planned motion's quasi-static inertial tip
    /// deflection ([`crate::control::deflection`]); default true.
    #[serde(default = "defaults::deflection_compensation")]
    pub deflection_compensation: bool,
    /// Initial deflection of the simulation: `static` (the static
    /// equilibrium at the first pose, the default) or `straight` (`q = 0`,
    /// the seed paper's example: it gives angles and zero velocities only).
    #[serde(default)]
    pub start: StartDeflection,
    /// Seed actuator only: add the seed paper's cylinder spring (eq. 12,
    /// `F = m y'' + c y' + k y + f_0`) as `-k_oil (y - y_d)`, `k_oil` the
    /// cylinder's oil-column stiffness at the planned stroke (model.md 5c),
    /// so the joints are held as stiffly as by a closed valve. Default
    /// false (model.md 7's force law, which leaves the spring out).
    #[serde(default)]
    pub seed_spring: bool,
    /// How the simulated boom differs from the nominal one the plan, the
    /// shaper and the feed-forward are made for; none by default.
    #[serde(default)]
    pub model_error: Option<ModelError>,
}

/// `[simulation] model_error = { ei = 0.8, tip_mass = 300.0 }`: applied to
/// the simulated boom only. The first bending frequency scales about as
/// `sqrt(ei)` (model.md 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelError {
    /// Factor on every link's bending stiffness `EI` (default 1).
    #[serde(default = "defaults::model_error_ei")]
    pub ei: f64,
    /// kg, point mass added at the last link's tip (default 0).
    #[serde(default)]
    pub tip_mass: f64,
}

impl ModelError {
    /// The boom as simulated: `spec` with every `EI` times `ei` and
    /// `tip_mass` added at the last link's tip.
    pub fn apply(&self, spec: &BoomSpec) -> BoomSpec {
        let mut out = spec.clone();
        for l in &mut out.links {
            l.ei *= self.ei;
        }
        if self.tip_mass > 0.0
            && let Some(l) = out.links.last_mut()
        {
            l.point_masses.push(PointMass {
                x: l.length,
                mass: self.tip_mass,
            });
        }
        out.simulation.model_error = None;
        out
    }
}

/// Initial deflection of a plan simulation (`[simulation] start`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum StartDeflection {
    /// Static equilibrium `q_s` at the first pose, at rest.
    #[default]
    Static,
    /// Straight links `q = 0`, at rest (the boom then sags and rings).
    Straight,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            actuator: ActuatorKind::default(),
            dt_output: defaults::dt_output(),
            settle: defaults::settle(),
            feedforward: Feedforward::default(),
            rtol: defaults::rtol(),
            pressure_feedback: defaults::pressure_feedback(),
            pressure_feedback_washout: defaults::pressure_feedback_washout(),
            pressure_feedback_schedule: defaults::pressure_feedback_schedule(),
            active_damping: defaults::ACTIVE_DAMPING,
            compression_feedforward: defaults::compression_feedforward(),
            deflection_compensation: defaults::deflection_compensation(),
            start: StartDeflection::Static,
            seed_spring: false,
            model_error: None,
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
    #[serde(default = "defaults::gravity")]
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

impl CylinderSpec {
    /// Pin geometry of model.md section 6: `A` = `parent_point` (parent
    /// frame), `B` = `link_point` (link frame), stroke range `length_range`
    /// (m).
    pub fn geometry(&self) -> CylinderGeometry {
        CylinderGeometry {
            a: self.parent_point,
            b: self.link_point,
            y_min: self.length_range[0],
            y_max: self.length_range[1],
        }
    }

    /// m^2, piston area `A_A = pi/4 D^2`, `D = bore_mm / 1000`.
    pub fn area_a(&self) -> f64 {
        let d = crate::units::mm_to_m(self.bore_mm);
        std::f64::consts::FRAC_PI_4 * d * d
    }

    /// m^2, annulus (rod side) area `A_B = pi/4 (D^2 - d^2)`, `D = bore_mm /
    /// 1000`, `d = rod_mm / 1000`. The one area formula: the time law's flow
    /// limits and [`crate::hydraulics::actuator::HydraulicParams`] read it.
    pub fn area_b(&self) -> f64 {
        let bore = crate::units::mm_to_m(self.bore_mm);
        let rod = crate::units::mm_to_m(self.rod_mm);
        std::f64::consts::FRAC_PI_4 * (bore * bore - rod * rod)
    }

    /// rad, the joint range the stroke range implies without joint limits:
    /// the monotonic branch of `y(alpha)` (model.md section 6) nearest to
    /// `alpha = 0` whose ends are `y = y_min` and `y = y_max`. The reference
    /// angle is the first `alpha` in the scan `0, +-h, +-2h, ..` (`h` = 1 mrad,
    /// up to `|alpha| = pi`) with `y_min < y(alpha) < y_max` and a non-zero
    /// moment arm. `None` when no such branch exists.
    pub fn implied_joint_range(&self) -> Option<[f64; 2]> {
        let g = self.geometry();
        let h = 1e-3;
        let n = (std::f64::consts::PI / h) as usize;
        let inside = |a: f64| {
            let y = g.length(a);
            y > g.y_min && y < g.y_max && g.moment_arm(a).abs() > 1e-6
        };
        (0..=n)
            .flat_map(|k| {
                let a = k as f64 * h;
                [a, -a]
            })
            .find(|&a| inside(a))
            .and_then(|a| g.joint_range(a))
    }
}

impl LinkSpec {
    /// How messages name this link: `link 2 "B"` (1-based from the 0-based
    /// `index`), or `link 2` when the link has no name.
    pub fn display_name(&self, index: usize) -> String {
        if self.name.is_empty() {
            format!("link {}", index + 1)
        } else {
            format!("link {} \"{}\"", index + 1, self.name)
        }
    }

    /// rad, the relative joint range `[lo, hi]` of this link's joint:
    /// `joint_limits` if given, else the range the cylinder's stroke implies
    /// ([`CylinderSpec::implied_joint_range`]); the intersection when both are
    /// given (the branch then taken is the one through the middle of
    /// `joint_limits`). `None` when neither is given or the intersection is
    /// empty.
    pub fn joint_range(&self) -> Option<[f64; 2]> {
        match (self.joint_limits, &self.cylinder) {
            (Some(l), None) => Some(l),
            (None, Some(c)) => c.implied_joint_range(),
            (None, None) => None,
            (Some(l), Some(c)) => {
                let g = c.geometry();
                let mid = 0.5 * (l[0] + l[1]);
                let lo_hi = if g.moment_arm(mid) != 0.0 {
                    g.joint_range(mid)
                } else {
                    None
                };
                match lo_hi {
                    // The stroke range is not reached on this branch: the
                    // cylinder does not restrict the limits further.
                    None => Some(l),
                    Some(r) => {
                        let lo = l[0].max(r[0]);
                        let hi = l[1].min(r[1]);
                        (lo < hi).then_some([lo, hi])
                    }
                }
            }
        }
    }
}

impl LinkSpec {
    /// A link with every field at its zero value; used to name links.
    pub(crate) fn placeholder() -> Self {
        LinkSpec {
            name: String::new(),
            length: 0.0,
            mass: 0.0,
            ei: 0.0,
            modes: 0,
            damping_ratio: 0.0,
            point_masses: Vec::new(),
            joint_limits: None,
            cylinder: None,
            control: None,
        }
    }
}
