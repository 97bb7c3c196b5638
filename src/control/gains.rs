//! Hydraulic PD gains derived from the boom, for joints whose boom file gives
//! none (`[links.control]` absent) or whose gains are meant for the seed
//! actuator.
//!
//! The spool drives the stroke, `y' ~ (Q_N / A_A) u`, and the spool law
//! (model.md 7, [`super::spool`]) scales the joint errors by `|r| / r_ref`,
//! so the joint's position loop is, to first order,
//!
//! ```text
//! alpha' = y' / r ~ -(Q_N / A_A) (|r| / r_ref) K_p e / |r| = -w_c e,
//! w_c = K_p v_N / r_ref,         v_N = Q_N / A_A
//! ```
//!
//! (rad/s; `Q_N` m^3/s the valve's nominal flow per edge, `A_A` m^2 the piston
//! area, `r_ref` m the arm at the middle of the joint range). A gain in 1/rad
//! therefore means a different loop on every boom: `K_p = 8` is a 0.4 rad/s
//! loop on a 42 m pump boom and a 0.18 rad/s one on a 53 m boom with larger
//! arms, whose joints then lag the plan by tens of mrad. Derived gains set
//! the crossover as a fixed fraction of the boom's lowest natural frequency
//! with the oil columns (model.md 5c, the least along the plan):
//!
//! ```text
//! K_p,i = CROSSOVER_RATIO w_1 r_ref,i / v_N,i        K_d,i = DERIVATIVE_TIME K_p,i
//! ```
//!
//! so the position loop stays well below the first boom mode (which the
//! decentralised loop must not excite) on any boom and valve size.

use super::spool::reference_arm;
use super::{Actuators, JointGains};
use crate::hydraulics::{JointCylinder, first_frequencies};
use crate::model::statics::equilibrium;
use crate::model::{Model, Workspace};

/// Position-loop crossover of derived gains as a fraction of the lowest
/// natural frequency with the oil columns, `w_c / w_1`. The hand-tuned
/// problem booms sit at 0.1-0.2 on their first joints and lower outboard;
/// on generated booms of 15-60 m the tracking error falls with the ratio up
/// to about 0.4, and beyond it the loop starts to excite the first mode
/// (docs/decisions.md).
pub const CROSSOVER_RATIO: f64 = 0.4;

/// s, derivative time `K_d / K_p` of derived gains: the problem booms'
/// ratio (a phase lead well above the crossover).
pub const DERIVATIVE_TIME: f64 = 0.1;

/// rad/s, `w_1` used where the modal analysis gives no finite first
/// frequency (a boom without bending modes): 2 Hz.
const FALLBACK_W1: f64 = 2.0 * std::f64::consts::TAU;

/// Least first natural frequency (rad/s) with the oil columns of
/// `cylinders` ([`crate::hydraulics::cylinders`]) over the poses `poses`
/// (rad), each at its static equilibrium.
///
/// # Errors
/// From the static equilibrium.
pub fn least_first_frequency(
    model: &Model,
    cylinders: &[Option<JointCylinder>],
    poses: &[&[f64]],
) -> crate::Result<f64> {
    let mut ws = Workspace::new(model);
    let mut w1 = f64::INFINITY;
    for alpha in poses {
        let st = equilibrium(model, &mut ws, alpha)?;
        let (f1, _) = first_frequencies(model, cylinders, &mut ws, &st.z);
        if f1.is_finite() && f1 > 0.0 {
            w1 = w1.min(std::f64::consts::TAU * f1);
        }
    }
    Ok(if w1.is_finite() { w1 } else { FALLBACK_W1 })
}

/// Derived hydraulic gains of every joint (module docs) for the crossover
/// `w_c = CROSSOVER_RATIO * w1` (`w1` rad/s) of the actuators `act`
/// (zero gains for a joint without a cylinder).
pub fn derived(act: &Actuators, w1: f64) -> Vec<JointGains> {
    let wc = CROSSOVER_RATIO * w1;
    act.cylinders
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Some(c) if c.params.q_n > 0.0 && c.params.area_a > 0.0 => {
                let v_n = c.params.q_n / c.params.area_a;
                let kp = wc * reference_arm(act.joint_ranges[i], &c.geometry) / v_n;
                JointGains {
                    kp,
                    kd: DERIVATIVE_TIME * kp,
                }
            }
            _ => JointGains { kp: 0.0, kd: 0.0 },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::default_boom;

    /// The derived gains give every joint the same first-order loop
    /// `w_c = K_p v_N / r_ref` (module docs), and the law's linearised joint
    /// rate `alpha' = (Q_N / A_A) u / r` at the reference arm returns it.
    #[test]
    fn derived_gains_set_the_crossover() {
        let act = Actuators::from_spec(&default_boom()).unwrap();
        let w1 = 3.0;
        let g = derived(&act, w1);
        for (i, c) in act.cylinders.iter().enumerate() {
            let c = c.as_ref().unwrap();
            let r = reference_arm(act.joint_ranges[i], &c.geometry);
            // spool for a 1 mrad error at the reference arm, and the joint
            // rate the nominal valve flow gives it
            let u = g[i].kp * 1e-3;
            let rate = c.params.q_n / c.params.area_a * u / r;
            assert!(
                (rate / 1e-3 - CROSSOVER_RATIO * w1).abs() < 1e-12,
                "joint {i}: {rate}"
            );
            assert!((g[i].kd - DERIVATIVE_TIME * g[i].kp).abs() < 1e-15);
        }
    }

    /// The least first frequency over poses is the modal analysis' own
    /// first frequency at the worst pose.
    #[test]
    fn least_first_frequency_is_the_minimum() {
        let spec = default_boom();
        let model = Model::new(&spec).unwrap();
        let cyl = Actuators::from_spec(&spec).unwrap().cylinders;
        let a: Vec<f64> = spec
            .links
            .iter()
            .map(|l| l.joint_range().map(|r| 0.5 * (r[0] + r[1])).unwrap_or(0.0))
            .collect();
        let mut b = a.clone();
        b[0] += 0.3;
        let wa = least_first_frequency(&model, &cyl, &[&a]).unwrap();
        let wb = least_first_frequency(&model, &cyl, &[&b]).unwrap();
        let both = least_first_frequency(&model, &cyl, &[&a, &b]).unwrap();
        assert_eq!(both, wa.min(wb));
        assert!(wa > 0.5 && wa < 60.0, "{wa}");
    }
}
