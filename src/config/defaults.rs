//! The default of every optional key of the boom file (interface.md
//! "boom.toml"), as the functions serde's `#[serde(default = ..)]` names.

use super::schema::PerJoint;

pub(super) fn dead_volume_l() -> [f64; 2] {
    [1.0, 1.0]
}
pub(super) fn valve_dp_bar() -> f64 {
    10.0
}
pub(super) fn valve_time_constant() -> f64 {
    0.05
}
pub(super) fn friction_viscous() -> f64 {
    1.0e4
}
pub(super) fn friction_smoothing_speed() -> f64 {
    0.005
}

pub(super) fn modes() -> usize {
    2
}
pub(super) fn damping_ratio() -> f64 {
    0.02
}

pub(super) fn supply_bar() -> f64 {
    320.0
}
pub(super) fn tank_bar() -> f64 {
    3.0
}
pub(super) fn bulk_modulus_bar() -> f64 {
    12000.0
}
pub(super) fn pump_flow_lpm() -> f64 {
    180.0
}

pub(super) fn tip_speed() -> f64 {
    1.0
}
pub(super) fn joint_acceleration() -> PerJoint {
    PerJoint::Scalar(0.3)
}
pub(super) fn force_margin() -> f64 {
    0.85
}

pub(super) fn one() -> f64 {
    1.0
}
pub(super) fn smooth() -> f64 {
    0.1
}

pub(super) fn load_headroom() -> f64 {
    0.05
}

pub(super) fn jog_blend() -> f64 {
    crate::plan::path::JOG_M
}

pub(super) fn resample() -> f64 {
    0.1
}

pub(super) fn duration() -> f64 {
    5.0
}

pub(super) fn model_error_ei() -> f64 {
    1.0
}

pub(super) fn pressure_feedback() -> f64 {
    1.0
}

pub(super) fn dt_output() -> f64 {
    0.01
}
pub(super) fn settle() -> f64 {
    8.0
}
pub(super) fn rtol() -> f64 {
    1e-4
}

pub(super) fn gravity() -> f64 {
    9.81
}
