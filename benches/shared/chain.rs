//! Chains of the default boom's sections (shared by `benches/dynamics.rs`
//! and `examples/cost_curve.rs`).

use boomplan::config::{BoomSpec, PerJoint, default_boom};
use boomplan::model::Model;

/// `n` links cycling through the embedded default boom's sections (A, B, C,
/// D, E, A, ..), `modes` modes each; the per-joint lists of `[limits]` and
/// `[planner]` cycle with them, so the file validates
/// ([`BoomSpec::validate`]: cylinders monotonic and within stroke over every
/// joint range).
pub fn boom_spec(n: usize, modes: usize) -> BoomSpec {
    let base = default_boom();
    let k = base.links.len();
    let cycle = |p: &PerJoint| match p {
        PerJoint::Scalar(v) => PerJoint::Scalar(*v),
        PerJoint::List(v) => PerJoint::List((0..n).map(|i| v[i % v.len()]).collect()),
    };
    let mut spec: BoomSpec = base.clone();
    spec.links = (0..n)
        .map(|i| {
            let mut l = base.links[i % k].clone();
            l.modes = modes;
            l
        })
        .collect();
    spec.limits.joint_acceleration = cycle(&base.limits.joint_acceleration);
    spec.limits.joint_speed = base.limits.joint_speed.as_ref().map(cycle);
    spec.planner.alpha_start = base
        .planner
        .alpha_start
        .as_ref()
        .map(|a| (0..n).map(|i| a[i % a.len()]).collect());
    spec
}

/// The model of [`boom_spec`].
pub fn boom(n: usize, modes: usize) -> Model {
    Model::new(&boom_spec(n, modes)).expect("chain of default sections builds")
}

/// A deflected, moving state (every coordinate non-zero) and a joint torque
/// of 10 kN m on every joint: `(z, z', tau)`.
pub fn state(model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let z: Vec<f64> = (0..model.ndof)
        .map(|k| {
            if model.is_joint(k) {
                0.4 - 0.15 * k as f64
            } else {
                0.02 * (1.0 + (k % 3) as f64)
            }
        })
        .collect();
    let zd: Vec<f64> = (0..model.ndof)
        .map(|k| 0.1 * ((k as f64) * 0.7).sin())
        .collect();
    let tau = vec![1.0e4; model.n];
    (z, zd, tau)
}
