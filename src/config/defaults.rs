//! The default of every optional key of the boom file (interface.md
//! "boom.toml"): one named constant each, the single definition that the
//! serde default functions below, the `Default` impls of [`super::schema`]
//! and the stages' settings (`SimSettings`, `ShapedOptions`) read.
//!
//! The functions exist because `#[serde(default = "..")]` names a function.

use super::schema::PerJoint;

/// l, `[links.cylinder] dead_volume_l`: `[V_A0, V_B0]`, hoses included.
pub const DEAD_VOLUME_L: [f64; 2] = [1.0, 1.0];
/// bar, `[links.cylinder] valve_dp_bar`: pressure drop per edge at which
/// `valve_flow_lpm` is rated.
pub const VALVE_DP_BAR: f64 = 10.0;
/// s, `[links.cylinder] valve_time_constant`: spool lag `T_v` (model.md 6).
pub const VALVE_TIME_CONSTANT: f64 = 0.05;
/// N s/m, `[links.cylinder] friction_viscous`: `c_v` / `c`.
pub const FRICTION_VISCOUS: f64 = 1.0e4;
/// m/s, `[links.cylinder] friction_smoothing_speed`: `v_s` of
/// `F_c tanh(y'/v_s)`.
pub const FRICTION_SMOOTHING_SPEED: f64 = 0.005;
/// `[[links]] modes`: cantilever modes per link (model.md 1).
pub const MODES: usize = 2;
/// `[[links]] damping_ratio`: modal damping ratio `zeta_i` (model.md 4),
/// also the damping the `shaped` profile's shaper is designed for.
pub const DAMPING_RATIO: f64 = 0.02;
/// bar, `[hydraulics] supply_bar`: supply pressure `p_S`.
pub const SUPPLY_BAR: f64 = 320.0;
/// bar, `[hydraulics] tank_bar`: tank pressure `p_T`.
pub const TANK_BAR: f64 = 3.0;
/// bar, `[hydraulics] bulk_modulus_bar`: effective bulk modulus `beta`.
pub const BULK_MODULUS_BAR: f64 = 12000.0;
/// L/min, `[hydraulics] pump_flow_lpm`: pump flow shared by all cylinders.
pub const PUMP_FLOW_LPM: f64 = 180.0;
/// m/s, `[limits] tip_speed`.
pub const TIP_SPEED: f64 = 1.0;
/// rad/s^2, `[limits] joint_acceleration` (every joint).
pub const JOINT_ACCELERATION: f64 = 0.3;
/// `[limits] force_margin`: fraction of each cylinder's available force a
/// plan may use.
pub const FORCE_MARGIN: f64 = 0.85;
/// `[limits] flow_margin`: fraction of each valve's flow at the planned
/// holding load (its spool travel, the pressures fixed) a plan may meter;
/// the rest is the position loop's authority. 0.8: the usual sizing rule
/// of a servo-proportional valve (the largest working flow at about 80 %
/// of what the valve passes fully open at the working load). At 0.9 the
/// feedback's tenth of the spool left a 38 m boom's first mode undamped
/// for the 2.5 s its middle cylinder was at the cap (docs/decisions.md).
pub const FLOW_MARGIN: f64 = 0.8;
/// `[planner] weights.motion`.
pub const WEIGHT_MOTION: f64 = 1.0;
/// `[planner] weights.flexure`.
pub const WEIGHT_FLEXURE: f64 = 1.0;
/// `[planner] weights.smooth`.
pub const WEIGHT_SMOOTH: f64 = 0.1;
/// `[planner] weights.load` (0: loads only as limits).
pub const WEIGHT_LOAD: f64 = 0.0;
/// `[planner] load_headroom`: share of the force margin left to the time
/// law's dynamics.
pub const LOAD_HEADROOM: f64 = 0.05;
/// rad, `[planner] joint_margin`: the planner keeps every joint this far
/// inside its range (the tracking's overshoot past a planned pose).
pub const JOINT_MARGIN: f64 = 0.01;
/// m, `[planner] corner_blend`: corners stay sharp.
pub const CORNER_BLEND: f64 = 0.0;
/// m, `[planner] jog_blend`: corners joined by segments shorter than twice
/// this are a jog, smoothed as one curve reaching this far along the
/// segments around it.
pub const JOG_BLEND: f64 = 0.05;
/// m, `[planner] path_tolerance`: digitiser noise removed within this
/// distance of every waypoint.
pub const PATH_TOLERANCE: f64 = 0.02;
/// m, `[planner] resample`: spacing of the planned points along the path.
pub const RESAMPLE: f64 = 0.1;
/// s, `[timing] duration` of the `fixed` law.
pub const DURATION: f64 = 5.0;
/// `[timing] stop_ramp_periods`: first-mode periods `1 / f_1` (the end
/// pose's first natural frequency, Hz) of the ramp by which every optimal
/// and shaped law ends its last deceleration
/// ([`crate::timing::Constraints::ramp_stop`]). The law's inertial load on
/// the boom's first mode then falls to zero at the stop as a linear ramp of
/// duration `tau` instead of a step; the mode's residual amplitude against
/// the step's is
///
/// ```text
/// R(f) = |sin(pi f tau) / (pi f tau)|        (undamped, f in Hz)
/// ```
///
/// zero at `f = f_1` for `tau = 1 / f_1`, 0.23 at `0.8 f_1` and 0.16 at
/// `1.2 f_1` (a first frequency 20 % off the model's). It costs at most about
/// `tau / 2` (the ramp loses half the speed a full deceleration would).
pub const STOP_RAMP_PERIODS: f64 = 1.0;
/// `[simulation] model_error.ei`: factor on every link's `EI`.
pub const MODEL_ERROR_EI: f64 = 1.0;
/// `[simulation] pressure_feedback`: load-pressure feedback gain `K_F` of
/// the hydraulic controller (spool per unit of available force, model.md
/// 7). A zero-lap valve without leakage has no flow-pressure coefficient at
/// null, so nothing but friction damps the oil columns and decentralised PD
/// tracking of a long boom grows into an oscillation; with `K_F = 1` (a load
/// deviation of the whole available force opens the spool fully against
/// it) the 42 m problems settle within a second and track to a few cm RMS
/// (0 reproduces the bare PD law).
pub const PRESSURE_FEEDBACK: f64 = 1.0;
/// `[simulation] pressure_feedback_washout`: ratio `N` of the least first
/// frequency `w_1` along the plan to the washout corner of the load-pressure
/// feedback, `w_wo = w_1 / N` ([`crate::control::spool`]); 0 (the default)
/// feeds back the whole (static) load-pressure deviation. Off: at every
/// corner below the first frequency the washed-out feedback turned the held
/// pose's slow divergence near a folded limit into a growing slow pair, and
/// on the problems it gave back tracking the static part had bought
/// (`pump-42m5-column` max tip error 0.042 -> 0.106 m at `N = 3`;
/// docs/decisions.md).
pub const PRESSURE_FEEDBACK_WASHOUT: f64 = 0.0;
/// `[simulation] pressure_feedback_schedule`: share `beta` of the position
/// gain `K_p / r_ref` the load-pressure feedback's static stroke stiffness
/// may take back where the held pose's holding force has an adverse stroke
/// stiffness, `K_F,eff = min(K_F, beta (K_p / r_ref) F_ext / max(0,
/// -k_F))` ([`crate::control::spool::scheduled_pressure_feedback`]); 0 is
/// off. 0.5 keeps half the position gain's static stiffness at a held pose.
/// On: heavy seed 6 p122's held joint near its folded limit no longer
/// creeps (RMS 1.7 mm, was an exit 1 at 0.239 m), and `problems/` and the
/// generated sets measured are unchanged (docs/decisions.md).
pub const PRESSURE_FEEDBACK_SCHEDULE: f64 = 0.5;
/// `[simulation] active_damping`: gain of the active damping term from the
/// band-passed load pressure ([`crate::control::damping`]); off.
pub const ACTIVE_DAMPING: f64 = 0.0;
/// `[simulation] compression_feedforward`: the feed-forward meters the flow
/// that compresses the oil columns as the planned force changes (model.md
/// 7, [`crate::control::spool`]); without it the stroke springs out of
/// place where the planned force falls at the stop and creeps back at the
/// position loop's crossover (docs/decisions.md).
pub const COMPRESSION_FEEDFORWARD: bool = true;
/// `[simulation] deflection_compensation`: the joint reference is corrected
/// by the least joint change that cancels the planned motion's
/// quasi-static inertial tip deflection ([`crate::control::deflection`]).
pub const DEFLECTION_COMPENSATION: bool = true;
/// s, `[simulation] dt_output`: output sample step.
pub const DT_OUTPUT: f64 = 0.01;
/// s, `[simulation] settle`: window simulated after the motion.
pub const SETTLE: f64 = 8.0;
/// `[simulation] rtol`: relative tolerance of the integrator
/// (`atol = rtol / 100`).
pub const RTOL: f64 = 1e-4;
/// m/s^2, `gravity`.
pub const GRAVITY: f64 = 9.81;

pub(super) fn dead_volume_l() -> [f64; 2] {
    DEAD_VOLUME_L
}
pub(super) fn valve_dp_bar() -> f64 {
    VALVE_DP_BAR
}
pub(super) fn valve_time_constant() -> f64 {
    VALVE_TIME_CONSTANT
}
pub(super) fn friction_viscous() -> f64 {
    FRICTION_VISCOUS
}
pub(super) fn friction_smoothing_speed() -> f64 {
    FRICTION_SMOOTHING_SPEED
}
pub(super) fn modes() -> usize {
    MODES
}
pub(super) fn damping_ratio() -> f64 {
    DAMPING_RATIO
}
pub(super) fn supply_bar() -> f64 {
    SUPPLY_BAR
}
pub(super) fn tank_bar() -> f64 {
    TANK_BAR
}
pub(super) fn bulk_modulus_bar() -> f64 {
    BULK_MODULUS_BAR
}
pub(super) fn pump_flow_lpm() -> f64 {
    PUMP_FLOW_LPM
}
pub(super) fn tip_speed() -> f64 {
    TIP_SPEED
}
pub(super) fn joint_acceleration() -> PerJoint {
    PerJoint::Scalar(JOINT_ACCELERATION)
}
pub(super) fn force_margin() -> f64 {
    FORCE_MARGIN
}
pub(super) fn flow_margin() -> f64 {
    FLOW_MARGIN
}
pub(super) fn weight_motion() -> f64 {
    WEIGHT_MOTION
}
pub(super) fn weight_flexure() -> f64 {
    WEIGHT_FLEXURE
}
pub(super) fn weight_smooth() -> f64 {
    WEIGHT_SMOOTH
}
pub(super) fn weight_load() -> f64 {
    WEIGHT_LOAD
}
pub(super) fn load_headroom() -> f64 {
    LOAD_HEADROOM
}
pub(super) fn joint_margin() -> f64 {
    JOINT_MARGIN
}
pub(super) fn corner_blend() -> f64 {
    CORNER_BLEND
}
pub(super) fn jog_blend() -> f64 {
    JOG_BLEND
}
pub(super) fn path_tolerance() -> f64 {
    PATH_TOLERANCE
}
pub(super) fn resample() -> f64 {
    RESAMPLE
}
pub(super) fn stop_ramp_periods() -> f64 {
    STOP_RAMP_PERIODS
}

pub(super) fn duration() -> f64 {
    DURATION
}
pub(super) fn model_error_ei() -> f64 {
    MODEL_ERROR_EI
}
pub(super) fn pressure_feedback() -> f64 {
    PRESSURE_FEEDBACK
}
pub(super) fn pressure_feedback_washout() -> f64 {
    PRESSURE_FEEDBACK_WASHOUT
}
pub(super) fn pressure_feedback_schedule() -> f64 {
    PRESSURE_FEEDBACK_SCHEDULE
}
pub(super) fn active_damping() -> f64 {
    ACTIVE_DAMPING
}
pub(super) fn compression_feedforward() -> bool {
    COMPRESSION_FEEDFORWARD
}
pub(super) fn deflection_compensation() -> bool {
    DEFLECTION_COMPENSATION
}
pub(super) fn dt_output() -> f64 {
    DT_OUTPUT
}
pub(super) fn settle() -> f64 {
    SETTLE
}
pub(super) fn rtol() -> f64 {
    RTOL
}
pub(super) fn gravity() -> f64 {
    GRAVITY
}
