//! hydraulics stage: per-cylinder actuator physics (model.md 5c, 7, 7b)
//! and the per-joint cylinder data built once from the boom file.
pub mod actuator;

use crate::config::BoomSpec;
use crate::geometry::CylinderGeometry;
use crate::model::dynamics::potential_gradient;
use crate::model::modal::{JointCondition, frequencies};
use crate::model::statics::Statics;
use crate::model::{Model, Workspace};
use actuator::HydraulicParams;

/// One joint's cylinder: its pin geometry (model.md 6) and its cylinder and
/// valve parameters in SI units (model.md 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCylinder {
    /// Pin geometry `A`, `B`, `[y_min, y_max]` (m).
    pub geometry: CylinderGeometry,
    /// Areas, volumes, valve, friction and end stops.
    pub params: HydraulicParams,
}

/// Every joint's cylinder, base to tip (`None` for a joint without one),
/// from the boom file's `[links.cylinder]` and `[hydraulics]` tables: the
/// one place the per-joint actuator data is built.
///
/// # Errors
/// [`crate::Error::Input`] from [`HydraulicParams::from_spec`], naming the
/// first link (as [`LinkSpec::display_name`](crate::config::LinkSpec::display_name)
/// does) whose cylinder is invalid.
pub fn cylinders(spec: &BoomSpec) -> crate::Result<Vec<Option<JointCylinder>>> {
    spec.links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            l.cylinder
                .as_ref()
                .map(|c| {
                    Ok(JointCylinder {
                        geometry: c.geometry(),
                        params: HydraulicParams::from_spec(
                            c,
                            &spec.hydraulics,
                            &l.display_name(i),
                        )?,
                    })
                })
                .transpose()
        })
        .collect()
}

/// Oil-column joint stiffness `k_alpha_i = r_i^2 beta (A_A^2 / V_A + A_B^2 / V_B)`
/// (N m/rad, model.md 5c) of every joint at joint angles `alpha`; 0 for a
/// joint without a cylinder (`cylinders[i]`, [`cylinders`]). `None` when no
/// joint has a cylinder.
pub fn oil_joint_stiffness(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    alpha: &[f64],
) -> Option<Vec<f64>> {
    let mut any = false;
    let mut k = vec![0.0; model.n];
    for (i, c) in cylinders.iter().enumerate() {
        if let Some(JointCylinder {
            geometry: g,
            params: p,
        }) = c
        {
            any = true;
            k[i] = actuator::joint_stiffness(p, g.length(alpha[i]), g.moment_arm(alpha[i]));
        }
    }
    any.then_some(k)
}

/// First (and second) natural frequency in Hz at the static pose `z`:
/// with the oil-column joint stiffness where the boom has cylinders, joints
/// locked otherwise (`cylinders[i]`, [`cylinders`]).
pub fn first_frequencies(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    ws: &mut Workspace,
    z: &[f64],
) -> (f64, f64) {
    let alpha = model.alphas(z);
    let mut grad = vec![0.0; model.ndof];
    potential_gradient(model, ws, z, &mut grad);
    let st = Statics {
        z: z.to_vec(),
        torques: model.links.iter().map(|l| grad[l.offset]).collect(),
        iterations: 0,
        residual: 0.0,
    };
    let f = match oil_joint_stiffness(model, cylinders, &alpha) {
        Some(k) => frequencies(model, ws, &st, &JointCondition::Hydraulic(k)),
        None => frequencies(model, ws, &st, &JointCondition::Locked),
    };
    (
        f.first().copied().unwrap_or(f64::NAN),
        f.get(1).copied().unwrap_or(f64::NAN),
    )
}
