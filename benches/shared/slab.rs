//! The slab line of `problems/pump-42m5-slab` on the default boom (shared by
//! `benches/planner.rs` and `examples/cost_curve.rs`).

use boomplan::config::default_boom;
use boomplan::model::Model;
use boomplan::plan::ik::PlannerSettings;

/// The default boom and `n` samples on the slab line (4.5 m high, x from 32
/// m to 18 m), the first sample a waypoint.
pub fn setup_slab(n: usize) -> (Model, PlannerSettings, Vec<[f64; 2]>, Vec<Option<usize>>) {
    let spec = default_boom();
    let m = Model::new(&spec).expect("model");
    let s = PlannerSettings::from_spec(&spec).expect("settings");
    let pts = (0..n)
        .map(|k| [32.0 - 14.0 * k as f64 / (n - 1) as f64, 4.5])
        .collect();
    let wi = (0..n)
        .map(|k| if k == 0 { Some(0) } else { None })
        .collect();
    (m, s, pts, wi)
}
