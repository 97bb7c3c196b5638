//! Time-law stage: how fast the tip runs along the planned path
//! (model.md sections 6, 7b; interface.md `--profile optimal|shaped|fixed`
//! and the path.csv `t` column).
//!
//! The stage knows nothing of the boom's dynamics. It receives
//! - a geometric joint path `alpha(s)` ([`JointPath`]), `s` the tip arc
//!   length (m), and
//! - constraints on a grid `s_k` ([`Constraints`]): first order
//!   `lo <= d(s) s_dot <= hi` (stroke speeds, joint speeds, pump flow, tip
//!   speed) and second order `lo <= a(s) s_ddot + b(s) s_dot^2 + c(s) <= hi`
//!   (joint accelerations; cylinder forces of the quasi-static inverse
//!   dynamics of model.md 7b are pushed by the caller with
//!   [`Constraints::push_second_order`]). [`Constraints::from_limits`]
//!   builds the standard ones from [`TimingLimits`].
//!
//! and returns a rest-to-rest [`TimeLaw`] `s(t)`:
//! - [`optimal`]: time-optimal (TOPP-RA, Pham & Pham 2018, [`toppra`]);
//! - [`fixed`]: minimum jerk of a given duration;
//! - [`given`]: a timing given per path sample;
//! - [`shaped`]: the optimal law convolved with a robust input shaper at the
//!   boom's natural frequencies, for low residual vibration.
//!
//! Every law is checked against every constraint ([`check`]) before it is
//! returned; [`sample`] gives it at a uniform step. The joint motion follows
//! as `alpha(s(t))`, `alpha_dot = alpha' s_dot`,
//! `alpha_ddot = alpha' s_ddot + alpha'' s_dot^2`.

pub mod check;
pub mod constraints;
pub mod law;
pub mod limits;
pub mod path;
pub mod profiles;
pub mod shaper;
pub mod spline;
pub mod toppra;

pub use check::{ConstraintUse, LimitUse, VIOLATION_TOLERANCE, Violation, check};
pub use constraints::{
    ConstraintKind, Constraints, CylinderLimit, FirstOrder, SecondOrder, TimingLimits,
    stroke_speed_name,
};
pub use law::{TimeLaw, TimeSample, sample};
pub use limits::timing_limits;
pub use path::JointPath;
pub use profiles::{
    Diagnostics, FailureReason, ProfileKind, ShapedOptions, Status, Timed, TimingFailure,
    TimingResult, fixed, given, optimal, shaped, shaped_with,
};
pub use shaper::Shaper;

#[cfg(test)]
mod tests;
