//! The seed paper's force law (paper eq. 9, 11, 12; model.md 7) and the
//! derivation of its gains from the boom's inertia.
//!
//! ```text
//! F_i = F_ff,i - sgn(r_i) (k_p,i e_i + k_d,i e_i') - c_i y_i' - m_v,i y_i''
//! ```
//!
//! The feed-forward is the planned joint torque `tau_ff,i` (holding, or
//! inverse dynamics, model.md 7b) turned into force at the actual arm,
//! `F_ff,i = tau_ff,i / r_i(alpha_i)`: a force fixed at the planned arm would
//! add the stiffness `-r_i' F_ff,i`, negative for a pulling cylinder whose arm
//! grows with the angle. The gains come from the poses along the plan
//! ([`gains_along_plan`]) and the linearised closed loop is checked stable
//! along it before a simulation ([`check_closed_loop`]).
//!
//! `e_i = alpha_i - alpha_d,i` (rad), `k_p` (N/rad), `k_d` (N s/rad), `c` the
//! cylinder's viscous friction (N s/m), `y'` the stroke rate (m/s). The sign
//! makes the joint torque `r F` restoring whichever way the moment arm
//! points. The `m_v y''` part is carried by the simulator as `m_v r^2` on the
//! joint's mass-matrix diagonal and `m_v r r' alpha'^2` in its velocity
//! terms (it keeps the right-hand side explicit in the accelerations).

use super::{JointGains, sign};
use crate::geometry::CylinderGeometry;
use crate::hydraulics::actuator::{HydraulicParams, oil_stiffness};
use crate::model::dynamics::{Parts, evaluate};
use crate::model::statics::{equilibrium, potential_hessian};
use crate::model::{Model, Workspace};

/// rad/s, joint bandwidth `w_c` of the seed force law when its gains are
/// derived from the boom's inertia ([`gains_along_plan`]): well below the
/// first bending mode of large booms (0.4-1 Hz, 2.5-6 rad/s).
pub const SEED_BANDWIDTH: f64 = 1.5;

/// What the seed law of one joint reads at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedInputs {
    /// rad, joint error `e = alpha - alpha_d`.
    pub e: f64,
    /// rad/s, `e' = alpha' - alpha_d'`.
    pub edot: f64,
    /// m, moment arm `r(alpha)` at the actual angle (only its sign is used).
    pub r: f64,
    /// m/s, stroke rate `y' = r alpha'`.
    pub stroke_rate: f64,
    /// N, feed-forward force `F_ff`.
    pub f_ff: f64,
}

/// Seed-law cylinder force (N), model.md 7 without the `m_v y''` part:
/// `F = F_ff - k_p sgn(r) e - k_d sgn(r) e' - c y'`, with the gains `g`
/// (N/rad, N s/rad) and viscous friction `c` (N s/m). The joint torque
/// `r F = r F_ff - |r| (k_p e + k_d e') - r c y'` opposes the error for
/// either sign of the arm; at `r = 0` the feedback is off.
#[inline]
pub fn force(g: JointGains, c: f64, x: &SeedInputs) -> f64 {
    let s = sign(x.r);
    x.f_ff - g.kp * (s * x.e) - g.kd * (s * x.edot) - c * x.stroke_rate
}

/// PD torque (N m) of a joint without a cylinder, with the gains read as
/// N m/rad and N m s/rad: `tau = tau_ff - k_p e - k_d e'`.
#[inline]
pub fn torque(g: JointGains, e: f64, edot: f64, tau_ff: f64) -> f64 {
    tau_ff - g.kp * e - g.kd * edot
}

/// Number of poses along the plan at which the seed gains are derived
/// ([`gains_along_plan`]) and the closed loop is checked
/// ([`check_closed_loop`]).
pub const PLAN_POSES: usize = 48;

/// Up to [`PLAN_POSES`] sample indices spread evenly over `n` plan samples
/// (first and last included, no repeats).
pub fn pose_indices(n: usize) -> Vec<usize> {
    if n == 0 {
        return vec![];
    }
    let m = PLAN_POSES.min(n);
    let mut out: Vec<usize> = (0..m)
        .map(|j| {
            if m == 1 {
                0
            } else {
                (j * (n - 1) + (m - 1) / 2) / (m - 1)
            }
        })
        .collect();
    out.dedup();
    out
}

/// Seed gains from the boom's inertia and stiffness along the plan, for a
/// boom file whose gains are meant for another actuator.
///
/// Each joint is tuned as a critically damped second-order loop of
/// bandwidth `w_c = SEED_BANDWIDTH` about the inertia it sees with the
/// distal joints locked, `J_i = M_ii(alpha, q_s(alpha))` (model.md 4, the
/// joint's diagonal mass-matrix entry at the static equilibrium), on top of
/// the destabilising part of the joint's own stiffness `H_ii = d2U/dalpha_i^2`
/// (gravity and the elastic links, model.md 5a, at the same equilibrium):
///
/// ```text
/// |r_i| k_p,i >= J_i w_c^2 + max(0, -H_ii)      |r_i| k_d,i >= 2 zeta J_i w_c,   zeta = 1
/// ```
///
/// (N m/rad and N m s/rad at the joint), each taken at its worst over the
/// poses `poses` (rad, e.g. [`pose_indices`] of the plan): the joint inertia
/// of a boom that unfolds grows several times along the path, so gains
/// from the first pose alone can be far too weak later. `k_p` in N/rad, `k_d`
/// in N s/rad; `geometry[i]` is joint `i`'s cylinder, `None` for a joint
/// without one (gains then in N m/rad, `|r| = 1`); arms floored at 1 mm.
///
/// # Errors
/// From the static equilibrium at a pose.
pub fn gains_along_plan(
    model: &Model,
    poses: &[&[f64]],
    geometry: &[Option<CylinderGeometry>],
) -> crate::Result<Vec<JointGains>> {
    let mut ws = Workspace::new(model);
    let zero = vec![0.0; model.ndof];
    let w = SEED_BANDWIDTH;
    let mut gains = vec![JointGains { kp: 0.0, kd: 0.0 }; model.n];
    for alpha in poses {
        let st = equilibrium(model, &mut ws, alpha)?;
        let h = potential_hessian(model, &mut ws, &st.z);
        evaluate(model, &mut ws, &st.z, &zero, Parts::All);
        for (i, g) in gains.iter_mut().enumerate() {
            let k = model.links[i].offset;
            let j = ws.mass[k * model.ndof + k];
            let r = geometry[i]
                .map(|g| g.moment_arm(alpha[i]).abs())
                .unwrap_or(1.0)
                .max(1e-3);
            g.kp = g.kp.max((j * w * w + (-h[(k, k)]).max(0.0)) / r);
            g.kd = g.kd.max(2.0 * j * w / r);
        }
    }
    Ok(gains)
}

/// Where the seed-actuated closed loop is not stable.
#[derive(Debug, Clone, PartialEq)]
pub struct Unstable {
    /// Index of the pose in the list checked.
    pub pose: usize,
    /// 0-based joint with the largest share of the unstable direction.
    pub joint: usize,
    /// N m/rad (or N/m), least eigenvalue of the linearised stiffness.
    pub least: f64,
}

/// Linearised static stiffness of the seed-actuated boom at the pose
/// `alpha` (model.md 5a, 7): with the feed-forward torque fixed (it is turned
/// into force at the actual arm), the joint law adds `|r_i| k_p,i` to the
/// potential's Hessian at joint `i`, and the paper's cylinder spring
/// (`springs[i]`, `[simulation] seed_spring`) adds `r_i^2 k_oil(y_i)`:
///
/// ```text
/// K = H(alpha, q_s) + diag_joints(|r_i| k_p,i + r_i^2 k_oil,i)
/// ```
///
/// The damping terms only dissipate, so the held pose is stable if and only
/// if `K` is positive definite. Returns the least eigenvalue and the joint
/// (0-based) with the largest component of its eigenvector.
///
/// # Errors
/// From the static equilibrium.
pub fn closed_loop_stiffness(
    model: &Model,
    alpha: &[f64],
    geometry: &[Option<CylinderGeometry>],
    springs: &[Option<HydraulicParams>],
    gains: &[JointGains],
) -> crate::Result<(f64, usize)> {
    let mut ws = Workspace::new(model);
    let st = equilibrium(model, &mut ws, alpha)?;
    let mut k = potential_hessian(model, &mut ws, &st.z);
    for i in 0..model.n {
        let o = model.links[i].offset;
        let kp = gains.get(i).map_or(0.0, |g| g.kp);
        k[(o, o)] += match geometry[i] {
            Some(g) => {
                let r = g.moment_arm(alpha[i]);
                let spring = springs
                    .get(i)
                    .copied()
                    .flatten()
                    .map_or(0.0, |p| r * r * oil_stiffness(&p, g.length(alpha[i])));
                r.abs() * kp + spring
            }
            None => kp,
        };
    }
    let eig = k.symmetric_eigen();
    let (imin, least) =
        eig.eigenvalues
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |m, (i, &v)| if v < m.1 { (i, v) } else { m },
            );
    let v = eig.eigenvectors.column(imin);
    let joint = (0..model.n)
        .max_by(|&a, &b| {
            v[model.links[a].offset]
                .abs()
                .total_cmp(&v[model.links[b].offset].abs())
        })
        .unwrap_or(0);
    Ok((least, joint))
}

/// [`closed_loop_stiffness`] at every pose of `poses`: the first pose whose
/// stiffness is not positive definite, or `None` when the loop is stable
/// along the whole plan.
///
/// # Errors
/// From the static equilibrium.
pub fn check_closed_loop(
    model: &Model,
    poses: &[&[f64]],
    geometry: &[Option<CylinderGeometry>],
    springs: &[Option<HydraulicParams>],
    gains: &[JointGains],
) -> crate::Result<Option<Unstable>> {
    for (pose, alpha) in poses.iter().enumerate() {
        let (least, joint) = closed_loop_stiffness(model, alpha, geometry, springs, gains)?;
        if least <= 0.0 {
            return Ok(Some(Unstable { pose, joint, least }));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed law opposes the angle error for either sign of the arm.
    #[test]
    fn seed_force_sign() {
        let g = JointGains {
            kp: 7.6e4,
            kd: 4.5e4,
        };
        let x = SeedInputs {
            e: 0.01,
            edot: 0.02,
            r: 0.4,
            stroke_rate: 0.03,
            f_ff: 1e5,
        };
        assert_eq!(force(g, 2.0e4, &x), 1e5 - 760.0 - 900.0 - 600.0);
        for r in [0.4, -0.4] {
            let f0 = 2e5;
            let at = |e: f64, edot: f64| {
                force(
                    g,
                    0.0,
                    &SeedInputs {
                        e,
                        edot,
                        r,
                        stroke_rate: 0.0,
                        f_ff: f0,
                    },
                )
            };
            // Torque relative to the feed-forward torque opposes e > 0.
            assert!(r * (at(0.01, 0.0) - f0) < 0.0);
            assert!(r * (at(0.0, -0.05) - f0) > 0.0);
        }
        let singular = SeedInputs {
            e: 0.3,
            edot: 0.3,
            r: 0.0,
            stroke_rate: 0.0,
            f_ff: 5.0,
        };
        assert_eq!(force(g, 0.0, &singular), 5.0);
        assert_eq!(torque(g, 0.01, 0.0, 1e3), 1e3 - 760.0);
    }

    /// Along poses from folded to stretched on the default boom, the derived
    /// gains meet their rule at every pose and joint, and the closed loop is
    /// stable; without gains it is not, and the check names a joint.
    #[test]
    fn gains_along_plan_meet_the_rule_and_stabilise() {
        let spec = crate::config::default_boom();
        let model = Model::new(&spec).unwrap();
        let ranges: Vec<[f64; 2]> = spec
            .links
            .iter()
            .map(|l| l.joint_range().unwrap())
            .collect();
        let poses: Vec<Vec<f64>> = (0..5)
            .map(|k| {
                let f = 0.2 + 0.15 * k as f64;
                ranges.iter().map(|r| r[0] + f * (r[1] - r[0])).collect()
            })
            .collect();
        let refs: Vec<&[f64]> = poses.iter().map(|p| p.as_slice()).collect();
        let geometry: Vec<_> = spec
            .links
            .iter()
            .map(|l| l.cylinder.as_ref().map(|c| c.geometry()))
            .collect();
        let gains = gains_along_plan(&model, &refs, &geometry).unwrap();
        let mut ws = Workspace::new(&model);
        let zero = vec![0.0; model.ndof];
        let w = SEED_BANDWIDTH;
        for alpha in &refs {
            let st = equilibrium(&model, &mut ws, alpha).unwrap();
            let h = potential_hessian(&model, &mut ws, &st.z);
            evaluate(&model, &mut ws, &st.z, &zero, Parts::All);
            for (i, g) in gains.iter().enumerate() {
                let k = model.links[i].offset;
                let j = ws.mass[k * model.ndof + k];
                let r = geometry[i].unwrap().moment_arm(alpha[i]).abs();
                assert!(r * g.kp >= (j * w * w + (-h[(k, k)]).max(0.0)) * (1.0 - 1e-12));
                assert!(r * g.kd >= 2.0 * j * w * (1.0 - 1e-12));
            }
        }
        let springs = vec![None; model.n];
        assert_eq!(
            check_closed_loop(&model, &refs, &geometry, &springs, &gains).unwrap(),
            None
        );
        let none = vec![JointGains { kp: 0.0, kd: 0.0 }; model.n];
        let u = check_closed_loop(&model, &refs, &geometry, &springs, &none)
            .unwrap()
            .expect("no gains: unstable");
        assert!(u.least < 0.0 && u.pose == 0 && u.joint < model.n, "{u:?}");
    }

    #[test]
    fn pose_indices_spread_over_the_plan() {
        assert_eq!(pose_indices(0), Vec::<usize>::new());
        assert_eq!(pose_indices(2), vec![0, 1]);
        let p = pose_indices(1000);
        assert_eq!(p.len(), PLAN_POSES);
        assert_eq!((p[0], p[PLAN_POSES - 1]), (0, 999));
        assert!(p.windows(2).all(|w| w[1] > w[0]));
    }
}
