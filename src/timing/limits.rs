//! Time-law limits read from the boom file (the one place the time law
//! meets the boom's cylinders: their geometry, rated flow and areas).

use crate::config::BoomSpec;
use crate::timing::{CylinderLimit, TimingLimits};

/// Time-law limits from the boom file: stroke speeds from the rated valve
/// flow over the inflow area (`Q_N / A_A` extending, `Q_N / A_B`
/// retracting) or `max_speed`, whichever is lower; the shared pump flow; the
/// joint accelerations and the tip speed.
pub fn timing_limits(spec: &BoomSpec) -> TimingLimits {
    let cylinders = spec
        .links
        .iter()
        .map(|l| {
            l.cylinder.as_ref().map(|c| {
                let q_n = crate::units::lpm_to_m3s(c.valve_flow_lpm);
                let (aa, ab) = (c.area_a(), c.area_b());
                let cap = c.max_speed.unwrap_or(f64::INFINITY);
                CylinderLimit {
                    geometry: c.geometry(),
                    area_a: aa,
                    area_b: ab,
                    max_extend_speed: (q_n / aa).min(cap),
                    max_retract_speed: (q_n / ab).min(cap),
                }
            })
        })
        .collect();
    let n = spec.links.len();
    TimingLimits {
        cylinders,
        joint_speed: match &spec.limits.joint_speed {
            Some(js) => (0..n).map(|i| Some(js.get(i))).collect(),
            None => vec![],
        },
        joint_acceleration: (0..n)
            .map(|i| Some(spec.limits.joint_acceleration.get(i)))
            .collect(),
        pump_flow: Some(crate::units::lpm_to_m3s(spec.hydraulics.pump_flow_lpm)),
        tip_speed: Some(spec.limits.tip_speed),
    }
}
