//! The seed paper's force law (paper eq. 9, 11, 12; model.md 7) and the
//! derivation of its gains from the boom's inertia.
//!
//! ```text
//! F_i = F_ff,i - sgn(r_i) (k_p,i e_i + k_d,i e_i') - c_i y_i' - m_v,i y_i''
//! ```
//!
//! `e_i = alpha_i - alpha_d,i` (rad), `k_p` (N/rad), `k_d` (N s/rad), `c` the
//! cylinder's viscous friction (N s/m), `y'` the stroke rate (m/s). The sign
//! makes the joint torque `r F` restoring whichever way the moment arm
//! points. The `m_v y''` part is carried by the simulator as `m_v r^2` on the
//! joint's mass-matrix diagonal and `m_v r r' alpha'^2` in its velocity
//! terms (it keeps the right-hand side explicit in the accelerations).

use super::{JointGains, sign};
use crate::model::dynamics::{Parts, evaluate};
use crate::model::statics::equilibrium;
use crate::model::{Model, Workspace};

/// rad/s, joint bandwidth `w_c` of the seed force law when its gains are
/// derived from the boom's inertia ([`gains_from_inertia`]): well below the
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

/// Seed gains from the boom's inertia at the pose `alpha`, for a boom file
/// whose gains are meant for another actuator.
///
/// Each joint is tuned as a critically damped second-order loop of
/// bandwidth `w_c = SEED_BANDWIDTH` about the inertia it sees with the
/// distal joints locked, `J_i = M_ii(alpha, q_s(alpha))` (model.md 4, the
/// joint's diagonal mass-matrix entry at the static equilibrium): joint
/// stiffness `k = J_i w_c^2` (N m/rad) and damping `d = 2 zeta J_i w_c`
/// (N m s/rad), `zeta = 1`; as cylinder gains `k_p = k / |r_i|` (N/rad),
/// `k_d = d / |r_i|` (N s/rad). `arms[i]` is `|r_i(alpha_i)|` (m), `None`
/// for a joint without a cylinder (gains then in N m/rad); arms are floored
/// at 1 mm.
///
/// # Errors
/// From the static equilibrium at `alpha`.
pub fn gains_from_inertia(
    model: &Model,
    alpha: &[f64],
    arms: &[Option<f64>],
) -> crate::Result<Vec<JointGains>> {
    let mut ws = Workspace::new(model);
    let st = equilibrium(model, &mut ws, alpha)?;
    let zero = vec![0.0; model.ndof];
    evaluate(model, &mut ws, &st.z, &zero, Parts::All);
    Ok(arms
        .iter()
        .enumerate()
        .map(|(i, arm)| {
            let k = model.links[i].offset;
            let j = ws.mass[k * model.ndof + k];
            let r = arm.unwrap_or(1.0).max(1e-3);
            let w = SEED_BANDWIDTH;
            JointGains {
                kp: j * w * w / r,
                kd: 2.0 * j * w / r,
            }
        })
        .collect())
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
}
