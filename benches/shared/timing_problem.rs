//! The time-law problem of `benches/timing.rs` (shared with
//! `examples/cost_curve.rs`): a 5-joint path, 500 grid points, cylinder,
//! joint speed and acceleration, pump flow and tip speed limits, optionally
//! five extra force-like second-order constraints as the inverse dynamics
//! adds them.

use boomplan::geometry::CylinderGeometry;
use boomplan::timing::{Constraints, CylinderLimit, JointPath, TimingLimits};

/// The constraints (`forces`: with the five force rows).
pub fn problem(forces: bool) -> Constraints {
    let s: Vec<f64> = (0..=40).map(|k| 0.75 * k as f64).collect();
    let alpha: Vec<Vec<f64>> = s
        .iter()
        .map(|&v| {
            (0..5)
                .map(|i| {
                    let f = 1.0 + i as f64;
                    0.4 + 0.02 * f * v + 0.1 * (0.2 * f * v).sin() / f
                })
                .collect()
        })
        .collect();
    let path = JointPath::new(&s, &alpha).unwrap();
    let geometry = CylinderGeometry {
        a: [0.6, -1.2],
        b: [2.6, -0.35],
        y_min: 2.2,
        y_max: 3.7,
    };
    let cyl = CylinderLimit {
        geometry,
        area_a: 0.038,
        area_b: 0.023,
        max_extend_speed: 0.25,
        max_retract_speed: 0.35,
    };
    let lim = TimingLimits {
        cylinders: vec![Some(cyl); 5],
        joint_speed: vec![Some(0.3); 5],
        joint_acceleration: vec![Some(0.3); 5],
        pump_flow: Some(0.003),
        tip_speed: Some(1.0),
    };
    let grid = path.uniform_grid(500);
    let mut c = Constraints::from_limits(&path, Some(&grid), &lim, None).unwrap();
    if forces {
        let n = grid.len();
        let (mut a, mut d1, mut d2) = ([0.0; 5], [0.0; 5], [0.0; 5]);
        let mut rows = vec![(vec![0.0; n], vec![0.0; n]); 5];
        for (k, &g) in grid.iter().enumerate() {
            path.eval_into(g, &mut a, &mut d1, &mut d2);
            for i in 0..5 {
                rows[i].0[k] = 2.0e5 * d1[i];
                rows[i].1[k] = 2.0e5 * d2[i];
            }
        }
        for (i, (fa, fb)) in rows.iter().enumerate() {
            c.push_second_order(
                boomplan::timing::ConstraintKind::Force,
                &format!("force cylinder {}", i + 1),
                fa,
                fb,
                &vec![1.0e5; n],
                &vec![-4.0e5; n],
                &vec![6.0e5; n],
            )
            .unwrap();
        }
    }
    c
}
