//! Static pose analysis (`boomplan pose`, interface.md): rigid and static
//! tip, sag, static deflection, holding torques, cylinder lengths, moment
//! arms and forces, natural frequencies locked / free / hydraulic
//! (model.md sections 5, 5c, 6).

use crate::control::Actuators;
use crate::hydraulics::actuator::force_ratio;
use crate::hydraulics::{JointCylinder, oil_joint_stiffness};
use crate::model::kinematics::{frames, tip};
use crate::model::modal::{JointCondition, frequencies};
use crate::model::statics::equilibrium;
use crate::model::{Model, Workspace};
use crate::sim::coupled::SimSettings;
use serde::Serialize;

/// One cylinder at the pose.
#[derive(Debug, Clone, Serialize)]
pub struct CylinderAtPose {
    /// 1-based joint number.
    pub joint: usize,
    /// m, pin-to-pin length `y_i`.
    pub length_m: f64,
    /// m, moment arm `r_i = dy_i/dalpha_i`.
    pub moment_arm_m: f64,
    /// N, static holding force `F_i = tau_s,i / r_i` (positive pushes).
    pub force_n: f64,
    /// Signed fraction of the available force in that direction.
    pub force_ratio: f64,
}

/// Natural frequencies (Hz, ascending).
#[derive(Debug, Clone, Serialize)]
pub struct Frequencies {
    /// Joints locked (model.md 5a).
    pub locked: Vec<f64>,
    /// Joints free, rigid-body modes dropped (5b).
    pub free: Vec<f64>,
    /// Joints held by their oil columns (5c); empty without cylinders.
    pub hydraulic: Vec<f64>,
}

/// The whole pose report (`pose --json`).
#[derive(Debug, Clone, Serialize)]
pub struct PoseReport {
    /// rad, the relative joint angles analysed.
    pub alpha: Vec<f64>,
    /// rad, absolute angle of each link's base frame at the static pose.
    pub theta: Vec<f64>,
    /// m, tip with `q = 0`.
    pub rigid_tip: [f64; 2],
    /// m, tip at the static equilibrium `q_s`.
    pub static_tip: [f64; 2],
    /// m, vertical sag `rigid_y - static_y`.
    pub sag_m: f64,
    /// m, distance between rigid and static tip.
    pub tip_offset_m: f64,
    /// m, `q_s` per link (tip deflection of each mode).
    pub q_static: Vec<Vec<f64>>,
    /// N m, `tau_s = dU/dalpha` per joint.
    pub holding_torques_nm: Vec<f64>,
    /// Cylinders at the pose.
    pub cylinders: Vec<CylinderAtPose>,
    /// Natural frequencies.
    pub frequencies_hz: Frequencies,
    /// The first two modes of the linearised closed loop holding the pose
    /// (the file's actuator, gains and pressure feedback;
    /// [`crate::sim::linear`]); empty without cylinders.
    pub closed_loop: Vec<crate::sim::linear::ClosedLoopMode>,
    /// The least-damped eigenvalue of the whole linearised closed loop (every
    /// mode and real pole, [`crate::sim::linear::least_damped`]); absent
    /// where the closed loop is not analysed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop_least: Option<crate::sim::linear::ClosedLoopMode>,
    /// Why the closed loop could not be linearised at the pose (e.g. a
    /// seed-actuated loop that is statically unstable there), if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop_error: Option<String>,
}

/// Analyse the pose `alpha` (rad, relative) of `model` driven by `act`; the
/// closed loop with the simulation settings `sim`.
pub fn analyse(
    model: &Model,
    act: &Actuators,
    sim: &SimSettings,
    alpha: &[f64],
) -> crate::Result<PoseReport> {
    if alpha.len() != model.n {
        return Err(crate::Error::Usage(format!(
            "--alpha: {} angles given, the boom has {} joints",
            alpha.len(),
            model.n
        )));
    }
    let mut ws = Workspace::new(model);
    let st = equilibrium(model, &mut ws, alpha)?;
    let rigid_tip = tip(model, &model.pack(alpha, &[]));
    let static_tip = tip(model, &st.z);
    let mut fr = vec![Default::default(); model.n + 1];
    frames(model, &st.z, &mut fr);
    let mut cylinders = Vec::new();
    for (i, c) in act.cylinders.iter().enumerate() {
        if let Some(JointCylinder {
            geometry: g,
            params: p,
        }) = c
        {
            let r = g.moment_arm(alpha[i]);
            let f = st.torques[i] / r;
            cylinders.push(CylinderAtPose {
                joint: i + 1,
                length_m: g.length(alpha[i]),
                moment_arm_m: r,
                force_n: f,
                force_ratio: force_ratio(p, f),
            });
        }
    }
    // With the joints locked the stiffness about the equilibrium is H_qq
    // (model.md 5a); a negative eigenvalue (reported as a negative
    // frequency) means the Newton solve found an unstable equilibrium: the
    // boom buckles under its own weight and has no static pose to report.
    let locked = frequencies(model, &mut ws, &st, &JointCondition::Locked);
    if let Some(&f) = locked.first()
        && (f.is_nan() || f <= 0.0)
    {
        return Err(crate::Error::Infeasible(format!(
            "pose alpha = {alpha:?} rad: the static stiffness H_qq with the joints locked is not \
             positive definite (lowest locked frequency {f:.3} Hz): the boom buckles under its \
             own weight (raise `ei`)"
        )));
    }
    let hydraulic = match oil_joint_stiffness(model, &act.cylinders, alpha) {
        Some(k) => frequencies(model, &mut ws, &st, &JointCondition::Hydraulic(k)),
        None => vec![],
    };
    let (closed_loop, closed_loop_least, closed_loop_error) = if hydraulic.is_empty() {
        (vec![], None, None)
    } else {
        match crate::sim::linear::closed_loop_analysis(model, act, alpha, sim, 2) {
            Ok((m, least)) => (m, least, None),
            Err(e) => (vec![], None, Some(e.to_string())),
        }
    };
    Ok(PoseReport {
        alpha: alpha.to_vec(),
        theta: fr[..model.n].iter().map(|f| f.theta).collect(),
        rigid_tip,
        static_tip,
        sag_m: rigid_tip[1] - static_tip[1],
        tip_offset_m: (rigid_tip[0] - static_tip[0]).hypot(rigid_tip[1] - static_tip[1]),
        q_static: model.modal(&st.z),
        holding_torques_nm: st.torques.clone(),
        cylinders,
        frequencies_hz: Frequencies {
            locked,
            free: frequencies(model, &mut ws, &st, &JointCondition::Free),
            hydraulic,
        },
        closed_loop,
        closed_loop_least,
        closed_loop_error,
    })
}
