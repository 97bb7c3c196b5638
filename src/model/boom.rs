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
    /// Optional counterbalance (load-holding) valve on the return side,
    /// `counterbalance = { setting_bar, pilot_ratio }` (model.md 7; the law
    /// is [`crate::hydraulics::actuator::Counterbalance`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance: Option<CounterbalanceSpec>,
}

/// `counterbalance = { setting_bar, pilot_ratio }` of a `[links.cylinder]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CounterbalanceSpec {
    /// bar, setting `p_set`: the return-chamber pressure at which the valve
    /// starts to open with no pilot pressure.
    pub setting_bar: f64,
    /// Pilot ratio `k_pi` (dimensionless): the inflow chamber's pressure
    /// counts `k_pi` times towards the opening.
    pub pilot_ratio: f64,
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
    /// Weight of the squared holding force ratios (0: loads only as limits).
    #[serde(default)]
    pub load: f64,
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
            load: 0.0,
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
    /// Holding force ratios are planned within `limits.force_margin` less
    /// this (the time law's dynamic share).
    #[serde(default = "default_load_headroom")]
    pub load_headroom: f64,
    /// m, corners of the path are rounded over this length on each side of
    /// the waypoint (at most half of each adjacent segment; corners turning
    /// by more than 120 deg stay sharp); 0 keeps them sharp
    /// ([`crate::plan::path::resample_rounded`]).
    #[serde(default)]
    pub corner_blend: f64,
    /// m, a jog (corners joined by segments shorter than twice this, whose
    /// directions before and after differ by at most 120 deg) is smoothed as
    /// one curve reaching this far along the segments around it; 0 leaves
    /// jogs to `corner_blend`.
    #[serde(default = "default_jog_blend")]
    pub jog_blend: f64,
}

impl PlannerSpec {
    /// How the path's corners are rounded (`corner_blend`, `jog_blend`).
    pub fn rounding(&self) -> crate::plan::path::Rounding {
        crate::plan::path::Rounding {
            corner_m: self.corner_blend,
            jog_m: self.jog_blend,
        }
    }
}

fn default_jog_blend() -> f64 {
    crate::plan::path::JOG_M
}

fn default_load_headroom() -> f64 {
    0.05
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
            load_headroom: default_load_headroom(),
            corner_blend: 0.0,
            jog_blend: default_jog_blend(),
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
    /// Relative tolerance of the integrator (default 1e-4, `atol = rtol / 100`).
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    /// Load-pressure feedback gain `K_F` of the hydraulic controller (spool
    /// per unit of available force), model.md 7 extended; default 1.
    #[serde(default = "default_pressure_feedback")]
    pub pressure_feedback: f64,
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
    #[serde(default = "default_ei_factor")]
    pub ei: f64,
    /// kg, point mass added at the last link's tip (default 0).
    #[serde(default)]
    pub tip_mass: f64,
}

fn default_ei_factor() -> f64 {
    1.0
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

fn default_pressure_feedback() -> f64 {
    1.0
}

fn default_dt_output() -> f64 {
    0.01
}
fn default_settle() -> f64 {
    8.0
}
fn default_rtol() -> f64 {
    1e-4
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            actuator: ActuatorKind::default(),
            dt_output: default_dt_output(),
            settle: default_settle(),
            feedforward: Feedforward::default(),
            rtol: default_rtol(),
            pressure_feedback: default_pressure_feedback(),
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

// ---------------------------------------------------------------------------
// Helpers on the file structures
// ---------------------------------------------------------------------------

use crate::model::cylinder::CylinderGeometry;
use crate::{Error, Result};

/// Largest number of links a boom file may have.
pub const MAX_LINKS: usize = 100;
/// Largest number of cantilever modes per link (model.md section 1).
pub const MAX_MODES: usize = 6;
/// m, tolerance when comparing a stroke at a joint limit with `length_range`.
pub const STROKE_TOLERANCE: f64 = 1e-9;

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

    /// m^2, annulus (rod side) area `A_B = pi/4 (D^2 - d^2)`, `d = rod_mm / 1000`.
    pub fn area_b(&self) -> f64 {
        let d = crate::units::mm_to_m(self.rod_mm);
        self.area_a() - std::f64::consts::FRAC_PI_4 * d * d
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

// ---------------------------------------------------------------------------
// Parsing
// ---------------------------------------------------------------------------

/// 1-based line and column (in characters) of byte offset `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    // Step back to a char boundary (spans are byte offsets from the parser).
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |p| p + 1);
    let col = before[line_start..].chars().count() + 1;
    (line, col)
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq)]
enum PathStep {
    Key(String),
    Index(usize),
}

/// The deepest key path in `table` whose key or value span covers `span`.
///
/// Every node is visited: the span of an array-of-tables item or a `[table]`
/// is only its header, so a parent need not cover its children.
fn locate(table: &toml::de::DeTable<'_>, span: &std::ops::Range<usize>) -> Vec<PathStep> {
    let mut best = Vec::new();
    let mut path = Vec::new();
    locate_in_table(table, span, &mut path, &mut best);
    best
}

fn covers(outer: &std::ops::Range<usize>, inner: &std::ops::Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end && outer.start < outer.end
}

fn locate_in_table(
    table: &toml::de::DeTable<'_>,
    span: &std::ops::Range<usize>,
    path: &mut Vec<PathStep>,
    best: &mut Vec<PathStep>,
) {
    for (k, v) in table.iter() {
        path.push(PathStep::Key(k.get_ref().to_string()));
        if (covers(&k.span(), span) || covers(&v.span(), span)) && path.len() > best.len() {
            *best = path.clone();
        }
        locate_in_value(v.get_ref(), span, path, best);
        path.pop();
    }
}

fn locate_in_value(
    value: &toml::de::DeValue<'_>,
    span: &std::ops::Range<usize>,
    path: &mut Vec<PathStep>,
    best: &mut Vec<PathStep>,
) {
    match value {
        toml::de::DeValue::Table(t) => locate_in_table(t, span, path, best),
        toml::de::DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                path.push(PathStep::Index(i));
                if covers(&item.span(), span) && path.len() > best.len() {
                    *best = path.clone();
                }
                locate_in_value(item.get_ref(), span, path, best);
                path.pop();
            }
        }
        _ => {}
    }
}

/// The `name` of `links[index]` in the raw table, if it is a string.
fn raw_link_name(table: &toml::de::DeTable<'_>, index: usize) -> Option<String> {
    let links = table.iter().find(|(k, _)| k.get_ref() == "links")?.1;
    let link = links.get_ref().as_array()?.get(index)?;
    let t = link.get_ref().as_table()?;
    let name = t.iter().find(|(k, _)| k.get_ref() == "name")?.1;
    name.get_ref().as_str().map(str::to_string)
}

/// `link 3 "C": key cylinder.bore_mm` or `key hydraulics.supply_bar`, from a
/// key path (the link named as [`LinkSpec::display_name`] does).
fn describe_path(table: &toml::de::DeTable<'_>, path: &[PathStep]) -> String {
    let mut out = String::new();
    let mut rest = path;
    if let [PathStep::Key(k), PathStep::Index(i), tail @ ..] = path
        && k == "links"
    {
        let name = raw_link_name(table, *i).unwrap_or_default();
        out = LinkSpec {
            name,
            ..LinkSpec::placeholder()
        }
        .display_name(*i);
        rest = tail;
    }
    let mut key = String::new();
    for step in rest {
        match step {
            PathStep::Key(k) => {
                if !key.is_empty() {
                    key.push('.');
                }
                key.push_str(k);
            }
            PathStep::Index(i) => key.push_str(&format!("[{i}]")),
        }
    }
    match (out.is_empty(), key.is_empty()) {
        (true, true) => String::new(),
        (true, false) => format!("key {key}"),
        (false, true) => out,
        (false, false) => format!("{out}: key {key}"),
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

/// Rewrites serde's wording into the boom file's (keys, not fields), and
/// moves a missing or unknown key's name into the key path.
fn reword(msg: &str, path: &mut Vec<PathStep>) -> String {
    let msg = msg.trim();
    let backticked = |s: &str| -> Option<String> {
        let start = s.find('`')? + 1;
        let end = start + s[start..].find('`')?;
        Some(s[start..end].to_string())
    };
    if let Some(rest) = msg.strip_prefix("missing field ") {
        if let Some(k) = backticked(rest) {
            path.push(PathStep::Key(k));
        }
        return "required key is missing".to_string();
    }
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let key = backticked(rest);
        if let Some(k) = &key
            && path.last() != Some(&PathStep::Key(k.clone()))
        {
            path.push(PathStep::Key(k.clone()));
        }
        let expected = rest.split_once(", expected ").map(|x| x.1).unwrap_or("");
        return format!(
            "unknown key (expected {})",
            expected.replace("one of ", "one of: ")
        );
    }
    if msg.contains("untagged enum PerJoint") {
        return "expected a number or an array of numbers (one per link)".to_string();
    }
    msg.replace("invalid type: ", "wrong type: found ")
        .replace("expected f64", "expected a number")
        .replace("expected usize", "expected a whole number >= 0")
}

/// Reads a boom file's text (interface.md "boom.toml") and validates it
/// ([`BoomSpec::validate`]). `file` names the source in messages.
///
/// Errors are [`Error::Input`] (exit code 2): TOML syntax errors carry the
/// line and column; wrong types, missing and unknown keys carry the line and
/// column and the key path (`link 3 "C": key ei: ...`).
pub fn parse_boom(text: &str, file: &str) -> Result<BoomSpec> {
    let spec = parse_boom_unvalidated(text, file)?;
    spec.validate(file)?;
    Ok(spec)
}

/// [`parse_boom`] without the validation: syntax, types and keys only.
pub fn parse_boom_unvalidated(text: &str, file: &str) -> Result<BoomSpec> {
    let table = toml::de::DeTable::parse(text).map_err(|e| {
        let (l, c) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        Error::input(
            file,
            format!(
                "line {l}, column {c}: TOML syntax error: {}",
                e.message().trim()
            ),
        )
    })?;
    let de = toml::de::Deserializer::from(table.clone());
    <BoomSpec as Deserialize>::deserialize(de).map_err(|e| {
        let span = e.span();
        let mut path = span
            .as_ref()
            .map(|s| locate(table.get_ref(), s))
            .unwrap_or_default();
        let msg = reword(e.message(), &mut path);
        let mut where_ = String::new();
        if let Some(s) = &span {
            let (l, c) = line_col(text, s.start);
            where_ = format!("line {l}, column {c}: ");
        }
        let key = describe_path(table.get_ref(), &path);
        if key.is_empty() {
            Error::input(file, format!("{where_}{msg}"))
        } else {
            Error::input(file, format!("{where_}{key}: {msg}"))
        }
    })
}

/// Reads, parses and validates the boom file at `path` ([`parse_boom`]); the
/// file is named by its path in messages. A file that cannot be read is an
/// [`Error::Io`] (exit code 2).
pub fn load_boom(path: &std::path::Path) -> Result<BoomSpec> {
    let text = crate::io::read_regular_to_string(path)?;
    parse_boom(&text, &path.display().to_string())
}

/// The embedded default boom: a five-section, 42 m class concrete-pump boom
/// (`pump-42m5`), annotated with the source or estimate of every value.
pub const DEFAULT_BOOM_TOML: &str = include_str!("default_boom.toml");

/// The embedded default boom, parsed and validated.
pub fn default_boom() -> BoomSpec {
    // The embedded text is a constant of the program, not user input; the
    // unit test `default_boom_is_valid` keeps it valid.
    parse_boom(DEFAULT_BOOM_TOML, "<default boom>").expect("the embedded default boom is valid")
}

/// The annotated default boom text printed by `boomplan example-boom`.
pub fn annotated_example() -> &'static str {
    DEFAULT_BOOM_TOML
}

// ---------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------

/// Checks of single values; each returns the `expected ..., got ...` text of
/// a failure. `ctx` is what the message names (`link 2 "B": key ei`).
struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn fail(&self, ctx: &str, what: impl std::fmt::Display) -> Error {
        Error::input(self.file, format!("{ctx}: {what}"))
    }

    /// `v` finite.
    fn finite(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number, got {v}")))
        }
    }

    /// `v` finite and `> 0`.
    fn positive(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number > 0, got {v}")))
        }
    }

    /// `v` finite and `>= 0`.
    fn non_negative(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number >= 0, got {v}")))
        }
    }

    /// `r = [lo, hi]` finite with `lo < hi`.
    fn ordered(&self, ctx: &str, r: [f64; 2]) -> Result<()> {
        for v in r {
            self.finite(ctx, v)?;
        }
        if r[0] < r[1] {
            Ok(())
        } else {
            Err(self.fail(
                ctx,
                format!(
                    "expected an ordered range [lo, hi] with lo < hi, got [{}, {}]",
                    r[0], r[1]
                ),
            ))
        }
    }

    /// A scalar or per-joint list of `n` values, each finite and `> 0`.
    fn per_joint_positive(&self, ctx: &str, v: &PerJoint, n: usize) -> Result<()> {
        match v {
            PerJoint::Scalar(x) => self.positive(ctx, *x),
            PerJoint::List(xs) => {
                if xs.len() != n {
                    return Err(self.fail(
                        ctx,
                        format!(
                            "expected one value per link ({n}) or a single number, got {} values",
                            xs.len()
                        ),
                    ));
                }
                for (i, x) in xs.iter().enumerate() {
                    self.positive(&format!("{ctx}[{}] (joint {})", i, i + 1), *x)?;
                }
                Ok(())
            }
        }
    }
}

impl BoomSpec {
    /// Checks every value of the file (interface.md "boom.toml"): numbers
    /// finite, positive where physical, ranges ordered, one entry per link in
    /// per-joint lists, `1..=100` links, `0..=6` modes, point masses on their
    /// link, and every cylinder able to drive its joint over the joint range
    /// (model.md section 6): `y(alpha)` strictly monotonic over the range and,
    /// with `joint_limits` given, `y` at both limits inside `length_range`
    /// (within [`STROKE_TOLERANCE`]). Returns the first failure as an
    /// [`Error::Input`] naming `file`, the link (`link 2 "B"`) and the key.
    pub fn validate(&self, file: &str) -> Result<()> {
        let c = Checker { file };
        let n = self.links.len();
        if n == 0 {
            return Err(c.fail(
                "key links",
                "expected at least one link ([[links]] table), got 0",
            ));
        }
        if n > MAX_LINKS {
            return Err(c.fail(
                "key links",
                format!("expected at most {MAX_LINKS} links (the limit), got {n}"),
            ));
        }
        c.non_negative("key gravity", self.gravity)?;
        c.finite("key base[0]", self.base[0])?;
        c.finite("key base[1]", self.base[1])?;
        c.finite("key ground_y", self.ground_y)?;
        c.non_negative("key clearance", self.clearance)?;

        for (i, link) in self.links.iter().enumerate() {
            validate_link(&c, link, i)?;
        }

        let h = &self.hydraulics;
        c.non_negative("key hydraulics.tank_bar", h.tank_bar)?;
        c.positive("key hydraulics.supply_bar", h.supply_bar)?;
        if h.supply_bar <= h.tank_bar {
            return Err(c.fail(
                "key hydraulics.supply_bar",
                format!(
                    "expected supply_bar > tank_bar (= {}), got {}",
                    h.tank_bar, h.supply_bar
                ),
            ));
        }
        c.positive("key hydraulics.bulk_modulus_bar", h.bulk_modulus_bar)?;
        c.positive("key hydraulics.pump_flow_lpm", h.pump_flow_lpm)?;

        let l = &self.limits;
        c.positive("key limits.tip_speed", l.tip_speed)?;
        c.per_joint_positive("key limits.joint_acceleration", &l.joint_acceleration, n)?;
        if let Some(js) = &l.joint_speed {
            c.per_joint_positive("key limits.joint_speed", js, n)?;
        }
        if !(l.force_margin.is_finite() && l.force_margin > 0.0 && l.force_margin <= 1.0) {
            return Err(c.fail(
                "key limits.force_margin",
                format!(
                    "expected a fraction 0 < force_margin <= 1, got {}",
                    l.force_margin
                ),
            ));
        }

        let p = &self.planner;
        c.non_negative("key planner.weights.motion", p.weights.motion)?;
        c.non_negative("key planner.weights.flexure", p.weights.flexure)?;
        c.non_negative("key planner.weights.smooth", p.weights.smooth)?;
        c.non_negative("key planner.weights.load", p.weights.load)?;
        c.non_negative("key planner.load_headroom", p.load_headroom)?;
        c.positive("key planner.resample", p.resample)?;
        c.non_negative("key planner.corner_blend", p.corner_blend)?;
        c.non_negative("key planner.jog_blend", p.jog_blend)?;
        if let Some(a0) = &p.alpha_start {
            if a0.len() != n {
                return Err(c.fail(
                    "key planner.alpha_start",
                    format!("expected one angle per link ({n}), got {}", a0.len()),
                ));
            }
            for (i, (&a, link)) in a0.iter().zip(&self.links).enumerate() {
                let ctx = format!("key planner.alpha_start[{i}] ({})", link.display_name(i));
                c.finite(&ctx, a)?;
                if let Some(r) = link.joint_range()
                    && (a < r[0] - STROKE_TOLERANCE || a > r[1] + STROKE_TOLERANCE)
                {
                    return Err(c.fail(
                        &ctx,
                        format!(
                            "expected an angle within the joint range [{}, {}] rad, got {a}",
                            r[0], r[1]
                        ),
                    ));
                }
            }
        }

        c.positive("key timing.duration", self.timing.duration)?;

        let s = &self.simulation;
        c.positive("key simulation.dt_output", s.dt_output)?;
        c.non_negative("key simulation.settle", s.settle)?;
        if let Some(me) = &s.model_error {
            c.positive("key simulation.model_error.ei", me.ei)?;
            c.non_negative("key simulation.model_error.tip_mass", me.tip_mass)?;
        }
        if !(s.rtol.is_finite() && s.rtol > 0.0 && s.rtol < 1.0) {
            return Err(c.fail(
                "key simulation.rtol",
                format!("expected 0 < rtol < 1, got {}", s.rtol),
            ));
        }
        if !(s.pressure_feedback.is_finite() && s.pressure_feedback >= 0.0) {
            return Err(c.fail(
                "key simulation.pressure_feedback",
                format!("expected a finite value >= 0, got {}", s.pressure_feedback),
            ));
        }

        let k = &self.check;
        for (key, v) in [
            ("key check.max_tip_error", k.max_tip_error),
            ("key check.max_rms_error", k.max_rms_error),
            ("key check.max_residual", k.max_residual),
        ] {
            if let Some(v) = v {
                c.positive(key, v)?;
            }
        }
        Ok(())
    }
}

/// The checks of one `[[links]]` table (`i` 0-based).
fn validate_link(c: &Checker<'_>, link: &LinkSpec, i: usize) -> Result<()> {
    let who = link.display_name(i);
    let key = |k: &str| format!("{who}: key {k}");
    c.positive(&key("length"), link.length)?;
    c.positive(&key("mass"), link.mass)?;
    c.positive(&key("ei"), link.ei)?;
    if link.modes > MAX_MODES {
        return Err(c.fail(
            &key("modes"),
            format!(
                "expected 0 (rigid) to {MAX_MODES} modes, got {}",
                link.modes
            ),
        ));
    }
    c.non_negative(&key("damping_ratio"), link.damping_ratio)?;
    for (j, pm) in link.point_masses.iter().enumerate() {
        let k = key(&format!("point_masses[{j}]"));
        c.non_negative(&format!("{k}.mass"), pm.mass)?;
        if !(pm.x.is_finite() && pm.x >= 0.0 && pm.x <= link.length) {
            return Err(c.fail(
                &format!("{k}.x"),
                format!(
                    "expected a position on the link, 0 <= x <= length (= {} m), got {}",
                    link.length, pm.x
                ),
            ));
        }
    }
    if let Some(lim) = link.joint_limits {
        c.ordered(&key("joint_limits"), lim)?;
    }
    if let Some(ctl) = &link.control {
        c.positive(&key("control.kp"), ctl.kp)?;
        c.non_negative(&key("control.kd"), ctl.kd)?;
    }
    if let Some(cyl) = &link.cylinder {
        validate_cylinder(c, link, cyl, &who)?;
    }
    Ok(())
}

/// The checks of one `[links.cylinder]` table, reach included.
fn validate_cylinder(
    c: &Checker<'_>,
    link: &LinkSpec,
    cyl: &CylinderSpec,
    who: &str,
) -> Result<()> {
    let key = |k: &str| format!("{who}: key cylinder.{k}");
    for (name, p) in [
        ("parent_point", cyl.parent_point),
        ("link_point", cyl.link_point),
    ] {
        c.finite(&format!("{}[0]", key(name)), p[0])?;
        c.finite(&format!("{}[1]", key(name)), p[1])?;
    }
    c.ordered(&key("length_range"), cyl.length_range)?;
    c.positive(&format!("{}[0]", key("length_range")), cyl.length_range[0])?;
    c.positive(&key("rod_mm"), cyl.rod_mm)?;
    c.positive(&key("bore_mm"), cyl.bore_mm)?;
    if cyl.rod_mm >= cyl.bore_mm {
        return Err(c.fail(
            &key("rod_mm"),
            format!(
                "expected rod_mm < bore_mm (= {} mm), got {}",
                cyl.bore_mm, cyl.rod_mm
            ),
        ));
    }
    // The chamber's hydraulic capacitance needs V > 0 even at the stroke's
    // end (model.md 6).
    c.positive(
        &format!("{}[0]", key("dead_volume_l")),
        cyl.dead_volume_l[0],
    )?;
    c.positive(
        &format!("{}[1]", key("dead_volume_l")),
        cyl.dead_volume_l[1],
    )?;
    c.positive(&key("valve_flow_lpm"), cyl.valve_flow_lpm)?;
    c.positive(&key("valve_dp_bar"), cyl.valve_dp_bar)?;
    c.positive(&key("valve_time_constant"), cyl.valve_time_constant)?;
    c.non_negative(&key("friction_viscous"), cyl.friction_viscous)?;
    c.non_negative(&key("friction_coulomb"), cyl.friction_coulomb)?;
    c.positive(
        &key("friction_smoothing_speed"),
        cyl.friction_smoothing_speed,
    )?;
    c.non_negative(&key("leakage"), cyl.leakage)?;
    c.non_negative(&key("moving_mass"), cyl.moving_mass)?;
    if let Some(v) = cyl.max_speed {
        c.positive(&key("max_speed"), v)?;
    }
    if let Some(cb) = &cyl.counterbalance {
        c.positive(&key("counterbalance.setting_bar"), cb.setting_bar)?;
        c.positive(&key("counterbalance.pilot_ratio"), cb.pilot_ratio)?;
    }
    check_reach(c, link, cyl, who)
}

/// Whether the cylinder drives the joint over its whole range (model.md
/// section 6): `y(alpha) = |Rot(alpha) B - A|` strictly monotonic over the
/// range (moment arm `r = dy/dalpha` of one sign, never ~0) and, with
/// `joint_limits`, `y_min - tol <= y(lo), y(hi) <= y_max + tol`.
fn check_reach(c: &Checker<'_>, link: &LinkSpec, cyl: &CylinderSpec, who: &str) -> Result<()> {
    let g = cyl.geometry();
    let [y_min, y_max] = cyl.length_range;
    match link.joint_limits {
        Some([lo, hi]) => {
            if !g.is_monotonic_on(lo, hi) {
                return Err(c.fail(
                    &format!("{who}: key cylinder"),
                    format!(
                        "cannot drive joint_limits [{lo}, {hi}] rad: expected the stroke y(alpha) \
                         to be monotonic over the range, but the moment arm changes sign or \
                         vanishes (r({lo}) = {:.4} m, r({hi}) = {:.4} m)",
                        g.moment_arm(lo),
                        g.moment_arm(hi)
                    ),
                ));
            }
            for a in [lo, hi] {
                let y = g.length(a);
                if y < y_min - STROKE_TOLERANCE || y > y_max + STROKE_TOLERANCE {
                    return Err(c.fail(
                        &format!("{who}: key cylinder.length_range"),
                        format!(
                            "cylinder cannot reach joint_limits [{lo}, {hi}] rad: expected the \
                             stroke at alpha = {a} rad (y = {y:.6} m) within length_range \
                             [{y_min}, {y_max}] m"
                        ),
                    ));
                }
            }
            Ok(())
        }
        None => match cyl.implied_joint_range() {
            Some([lo, hi]) if g.is_monotonic_on(lo, hi) => Ok(()),
            _ => Err(c.fail(
                &format!("{who}: key cylinder.length_range"),
                format!(
                    "cylinder cannot set a joint range: expected y(alpha) to pass from \
                     y_min = {y_min} m to y_max = {y_max} m on one monotonic branch \
                     (no joint_limits given)"
                ),
            )),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn msg(e: Error) -> String {
        match e {
            Error::Input { file, msg } => format!("{file}: {msg}"),
            other => panic!("expected an input error, got {other:?}"),
        }
    }

    /// A cylinder with `A = (1, 0)`, `B = (2, 0)`: `y^2 = 5 - 4 cos(alpha)`,
    /// monotonic on `(0, pi)`, `y(alpha)` known in closed form.
    fn simple_cylinder(lo: f64, hi: f64) -> CylinderSpec {
        let y = |a: f64| (5.0 - 4.0 * a.cos()).sqrt();
        let mut c = default_boom().links[0].cylinder.clone().unwrap();
        c.parent_point = [1.0, 0.0];
        c.link_point = [2.0, 0.0];
        c.length_range = [y(lo), y(hi)];
        c
    }

    #[test]
    fn line_col_counts_lines_and_characters() {
        let t = "a = 1\nbé = 2\n  c = x\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 4), (1, 5));
        // "bé = 2": 'é' is two bytes; byte 6 is 'b', "=" at byte 10, char column 4.
        assert_eq!(line_col(t, 10), (2, 4));
        let x = t.find('x').unwrap();
        assert_eq!(line_col(t, x), (3, 7));
        assert_eq!(line_col(t, 10_000).0, 4);
    }

    #[test]
    fn areas_are_circle_and_annulus() {
        let mut c = simple_cylinder(0.5, 2.0);
        c.bore_mm = 200.0;
        c.rod_mm = 100.0;
        assert!((c.area_a() - FRAC_PI_4 * 0.04).abs() < 1e-15);
        assert!((c.area_b() - FRAC_PI_4 * 0.03).abs() < 1e-15);
        let g = c.geometry();
        assert_eq!(g.a, [1.0, 0.0]);
        assert_eq!(g.b, [2.0, 0.0]);
        assert_eq!([g.y_min, g.y_max], c.length_range);
    }

    #[test]
    fn display_name_is_one_based() {
        let mut l = LinkSpec::placeholder();
        assert_eq!(l.display_name(0), "link 1");
        l.name = "B".into();
        assert_eq!(l.display_name(1), "link 2 \"B\"");
    }

    #[test]
    fn joint_range_from_limits_cylinder_and_both() {
        let mut l = LinkSpec::placeholder();
        assert_eq!(l.joint_range(), None);
        l.joint_limits = Some([-0.2, 0.3]);
        assert_eq!(l.joint_range(), Some([-0.2, 0.3]));
        // Cylinder alone: y(alpha) = y_min at 0.5, y_max at 2.0 (closed form);
        // the branch on the positive side of 0 is taken (scan order).
        l.joint_limits = None;
        l.cylinder = Some(simple_cylinder(0.5, 2.0));
        let r = l.joint_range().unwrap();
        assert!(
            (r[0] - 0.5).abs() < 1e-9 && (r[1] - 2.0).abs() < 1e-9,
            "{r:?}"
        );
        // Both: the intersection.
        l.joint_limits = Some([0.0, 1.0]);
        let r = l.joint_range().unwrap();
        assert!((r[0] - 0.5).abs() < 1e-9 && r[1] == 1.0, "{r:?}");
        // Disjoint: none.
        l.joint_limits = Some([2.5, 3.0]);
        assert_eq!(l.joint_range(), None);
    }

    #[test]
    fn checker_rules() {
        let c = Checker { file: "f.toml" };
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(c.finite("k", v).is_err());
            assert!(c.positive("k", v).is_err());
            assert!(c.non_negative("k", v).is_err());
        }
        assert!(c.positive("k", 0.0).is_err());
        assert!(c.positive("k", 1e-300).is_ok());
        assert!(c.non_negative("k", 0.0).is_ok());
        assert!(c.non_negative("k", -1e-300).is_err());
        assert!(c.ordered("k", [1.0, 1.0]).is_err());
        assert!(c.ordered("k", [2.0, 1.0]).is_err());
        assert!(c.ordered("k", [1.0, f64::NAN]).is_err());
        assert!(c.ordered("k", [1.0, 2.0]).is_ok());
        let m = msg(c.positive("link 2 \"B\": key ei", -3.0).unwrap_err());
        assert_eq!(
            m,
            "f.toml: link 2 \"B\": key ei: expected a finite number > 0, got -3"
        );
        let pj = PerJoint::List(vec![1.0, 2.0]);
        assert!(c.per_joint_positive("k", &pj, 2).is_ok());
        assert!(
            msg(c.per_joint_positive("k", &pj, 3).unwrap_err()).contains("one value per link (3)")
        );
        let pj = PerJoint::List(vec![1.0, 0.0]);
        assert!(msg(c.per_joint_positive("k", &pj, 2).unwrap_err()).contains("k[1] (joint 2)"));
    }

    #[test]
    fn default_boom_is_valid() {
        let b = default_boom();
        assert_eq!(b.name, "pump-42m5");
        assert_eq!(b.links.len(), 5);
        assert_eq!(annotated_example(), DEFAULT_BOOM_TOML);
    }

    /// The default boom's figures the file comments promise, recomputed in
    /// closed form: total mass, reach, bores, and the rigid holding force
    /// ratios `|tau_j / r_j| / F_avail <= 0.7` with
    /// `tau_j = g sum_{distal} m (x - x_j)` in the horizontal pose and with
    /// joint 1 raised 30 and 45 deg (all other angles 0).
    #[test]
    fn default_boom_capacity_and_size() {
        let b = default_boom();
        let point: f64 = b
            .links
            .iter()
            .flat_map(|l| &l.point_masses)
            .map(|p| p.mass)
            .sum();
        let total = b.links.iter().map(|l| l.mass).sum::<f64>() + point;
        assert!((8000.0..=12000.0).contains(&total), "{total}");
        let reach: f64 = b.links.iter().map(|l| l.length).sum();
        assert!((38.0..=43.0).contains(&(reach + b.base[1])), "{reach}");
        let (ps, pt) = (b.hydraulics.supply_bar * 1e5, b.hydraulics.tank_bar * 1e5);
        for a1 in [0.0_f64, 30f64.to_radians(), 45f64.to_radians()] {
            let cos = a1.cos();
            // Distance of joint j from joint 1 along the (straight) boom.
            let mut s0 = 0.0;
            for (j, lj) in b.links.iter().enumerate() {
                let mut moment = 0.0; // kg m about joint j, horizontal lever
                let mut s = 0.0; // start of link k relative to joint j
                for lk in &b.links[j..] {
                    moment += lk.mass * (s + 0.5 * lk.length) * cos;
                    for p in &lk.point_masses {
                        moment += p.mass * (s + p.x) * cos;
                    }
                    s += lk.length;
                }
                let tau = b.gravity * moment;
                let cyl = lj.cylinder.as_ref().unwrap();
                let alpha = if j == 0 { a1 } else { 0.0 };
                let r = cyl.geometry().moment_arm(alpha);
                let f = tau / r;
                let avail = if f > 0.0 {
                    ps * cyl.area_a() - pt * cyl.area_b()
                } else {
                    ps * cyl.area_b() - pt * cyl.area_a()
                };
                let ratio = f.abs() / avail;
                assert!(
                    ratio <= 0.7,
                    "joint {} at alpha_1 = {a1}: ratio {ratio}",
                    j + 1
                );
                assert!((150.0..=250.0).contains(&cyl.bore_mm));
                s0 += lj.length;
            }
            assert!((s0 - reach).abs() < 1e-12);
        }
    }

    fn err_of(b: &BoomSpec) -> String {
        msg(b.validate("t.toml").unwrap_err())
    }

    #[test]
    fn validation_names_link_and_key() {
        let mut b = default_boom();
        b.links[1].ei = -1.0;
        let m = err_of(&b);
        assert!(
            m.starts_with("t.toml: link 2 \"B\": key ei: expected"),
            "{m}"
        );

        let mut b = default_boom();
        b.links[2].point_masses[0].x = 100.0;
        assert!(err_of(&b).contains("link 3 \"C\": key point_masses[0].x"));

        let mut b = default_boom();
        b.links[0].modes = 7;
        assert!(err_of(&b).contains("link 1 \"A\": key modes: expected 0 (rigid) to 6"));

        let mut b = default_boom();
        b.links[3].cylinder.as_mut().unwrap().rod_mm = 160.0;
        assert!(
            err_of(&b).contains("link 4 \"D\": key cylinder.rod_mm: expected rod_mm < bore_mm")
        );

        let mut b = default_boom();
        b.hydraulics.tank_bar = 400.0;
        assert!(err_of(&b).contains("key hydraulics.supply_bar: expected supply_bar > tank_bar"));

        let mut b = default_boom();
        b.limits.force_margin = 1.0;
        assert!(b.validate("t").is_ok());
        b.limits.force_margin = 1.01;
        assert!(err_of(&b).contains("key limits.force_margin"));

        let mut b = default_boom();
        b.limits.joint_acceleration = PerJoint::List(vec![0.1; 4]);
        assert!(
            err_of(&b).contains("key limits.joint_acceleration: expected one value per link (5)")
        );

        let mut b = default_boom();
        b.planner.alpha_start = Some(vec![0.0, 0.0, 0.0, 0.0, 0.5]);
        assert!(err_of(&b).contains("key planner.alpha_start[4] (link 5 \"E\")"));

        let mut b = default_boom();
        b.links.clear();
        assert!(err_of(&b).contains("at least one link"));
        let mut b = default_boom();
        let l = b.links[4].clone();
        b.links = vec![l; MAX_LINKS + 1];
        b.limits.joint_acceleration = PerJoint::Scalar(0.1);
        assert!(err_of(&b).contains("at most 100 links"));
    }

    #[test]
    fn cylinder_reach_is_checked() {
        // Limits [0.5, 2.0] exactly reached by the stroke range: valid.
        let mut b = default_boom();
        b.links[0].cylinder = Some(simple_cylinder(0.5, 2.0));
        b.links[0].joint_limits = Some([0.5, 2.0]);
        assert!(b.validate("t").is_ok(), "{:?}", b.validate("t"));
        // A limit 0.01 rad beyond the stroke range: y(2.01) > y_max.
        b.links[0].joint_limits = Some([0.5, 2.01]);
        let m = err_of(&b);
        assert!(
            m.contains("link 1 \"A\": key cylinder.length_range: cylinder cannot reach"),
            "{m}"
        );
        // A range across alpha = 0, where the arm vanishes: not monotonic.
        b.links[0].joint_limits = Some([-0.3, 1.0]);
        b.links[0].cylinder = Some(simple_cylinder(0.5, 2.0));
        assert!(err_of(&b).contains("monotonic"));
        // No limits: the implied range exists for this cylinder ...
        b.links[0].joint_limits = None;
        assert!(b.validate("t").is_ok());
        // ... but not once y_max is beyond the largest length |A| + |B| = 3.
        b.links[0].cylinder.as_mut().unwrap().length_range[1] = 3.5;
        assert!(err_of(&b).contains("cannot set a joint range"));
    }

    #[test]
    fn parse_errors_carry_position_and_key() {
        let m = msg(parse_boom("name = \"x\"\nlinks = [\n", "s.toml").unwrap_err());
        assert!(m.starts_with("s.toml: line "), "{m}");
        assert!(m.contains("column"), "{m}");

        let text = "[[links]]\nname = \"A\"\nlength = 9.0\nmass = 1.0\nei = 1.0\n\
                    [[links]]\nname = \"B\"\nlength = 9.0\nmass = 1.0\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains("link 2 \"B\": key ei: required key is missing"),
            "{m}"
        );

        let text = "[[links]]\nname = \"A\"\nlength = \"long\"\nmass = 1.0\nei = 1.0\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains(
                "line 3, column 10: link 1 \"A\": key length: wrong type: found string \"long\", expected a number"
            ),
            "{m}"
        );

        let text = "[[links]]\nname = \"A\"\nlength = 1.0\nmass = 1.0\nei = 1.0\nstiffness = 2\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains("line 6, column 1: link 1 \"A\": key stiffness: unknown key"),
            "{m}"
        );

        let text =
            "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n[hydraulics]\nsupply_bar = true\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains("line 6, column 14: key hydraulics.supply_bar: wrong type"),
            "{m}"
        );

        let text =
            "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n[limits]\njoint_acceleration = \"x\"\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains("key limits.joint_acceleration: expected a number or an array"),
            "{m}"
        );

        let text = "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n\
                    [links.cylinder]\nparent_point = [1.0, 0.0]\nlink_point = [2.0, 0.0]\n\
                    length_range = [1.5, 2.5]\nbore_mm = 100.0\nrod_mm = 50\n";
        let m = msg(parse_boom(text, "s.toml").unwrap_err());
        assert!(
            m.contains("link 1: key cylinder.valve_flow_lpm: required key is missing"),
            "{m}"
        );
    }
}
