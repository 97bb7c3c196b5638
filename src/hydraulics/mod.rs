//! hydraulics stage.
pub mod actuator;

use crate::model::Model;

/// Oil-column joint stiffness `k_alpha_i = r_i^2 beta (A_A^2 / V_A + A_B^2 / V_B)`
/// (N m/rad, model.md 5c) of every joint at joint angles `alpha`; 0 for a
/// joint without a cylinder. `None` when no joint has a cylinder.
pub fn oil_joint_stiffness(model: &Model, alpha: &[f64]) -> crate::Result<Option<Vec<f64>>> {
    let mut any = false;
    let mut k = vec![0.0; model.n];
    for (i, l) in model.spec.links.iter().enumerate() {
        if let Some(c) = &l.cylinder {
            any = true;
            let label = l.display_name(i);
            let p = actuator::HydraulicParams::from_spec(c, &model.spec.hydraulics, &label)?;
            let g = c.geometry();
            k[i] = actuator::joint_stiffness(&p, g.length(alpha[i]), g.moment_arm(alpha[i]));
        }
    }
    Ok(any.then_some(k))
}
