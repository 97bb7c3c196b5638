//! Open-loop replay of a measured run (interface.md `simulate --replay`):
//! the coupled model (model.md 4, 6) driven by the recorded spool commands
//! `u_i(t)` through the valve lag, the controller off, from static
//! equilibrium at the first row's angles (the pressures that hold it, spool
//! centred).

use std::sync::Arc;

use super::log::{Signal, SignalKind, TimeRun};
use crate::model::Model;
use crate::model::boom::{ActuatorKind, Feedforward};
use crate::sim::coupled::{
    JointTrajectory, SimResult, SimSample, SimSettings, SpoolRecord, simulate_plan,
};

/// Output step of a replay: the log's median row spacing (s), so the
/// simulated samples fall on the log's rows where it is uniform.
pub fn output_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(|a, b| a.total_cmp(b));
    d[d.len() / 2]
}

/// Replay `run` through `model`; `rtol` overrides the boom file's
/// `[simulation] rtol`. Sample times start at 0 at the log's first row.
pub fn replay(model: &Model, run: &TimeRun, rtol: Option<f64>) -> crate::Result<SimResult> {
    let t0 = run.t[0];
    let duration = run.t[run.t.len() - 1] - t0;
    let rec = SpoolRecord {
        t: run.t.iter().map(|t| t - t0).collect(),
        u: run.u.clone(),
    };
    let hold = JointTrajectory::hold(model, &run.alpha0, duration)?;
    let mut s = SimSettings {
        actuator: ActuatorKind::Hydraulic,
        feedforward: Feedforward::Static,
        dt_output: output_step(&run.t),
        settle: 0.0,
        spool: Some(Arc::new(rec)),
        ..SimSettings::from_spec(&model.spec)
    };
    if let Some(r) = rtol {
        s.integrator.rtol = r;
        s.integrator.atol = r * 1e-2;
    }
    simulate_plan(model, &hold, &s)
}

/// The value of signal `sig` in a simulated sample, in the log's unit.
pub fn simulated_value(model: &Model, sig: &Signal, s: &SimSample) -> f64 {
    let j = sig.joint.unwrap_or(0);
    match sig.kind {
        SignalKind::Alpha => s.y[model.links[j].offset],
        SignalKind::Stroke => s.stroke[j],
        SignalKind::PressureA => s.p_a[j] / 1e5,
        SignalKind::PressureB => s.p_b[j] / 1e5,
        SignalKind::TipX => s.tip[0],
        SignalKind::TipY => s.tip[1],
    }
}

/// Every signal of `run` as simulated, at the log's rows (linear between
/// the simulated samples): one vector per signal.
pub fn simulated_signals(model: &Model, run: &TimeRun, r: &SimResult) -> Vec<Vec<f64>> {
    let t0 = run.t[0];
    let ts: Vec<f64> = r.samples.iter().map(|s| s.t).collect();
    run.signals
        .iter()
        .map(|sig| {
            let v: Vec<f64> = r
                .samples
                .iter()
                .map(|s| simulated_value(model, sig, s))
                .collect();
            run.t.iter().map(|&t| interp(&ts, &v, t - t0)).collect()
        })
        .collect()
}

/// Linear interpolation of `(x, y)` at `t`, held outside.
pub fn interp(x: &[f64], y: &[f64], t: f64) -> f64 {
    let k = x.partition_point(|&v| v <= t);
    if k == 0 {
        return y[0];
    }
    if k >= x.len() {
        return y[x.len() - 1];
    }
    let s = (t - x[k - 1]) / (x[k] - x[k - 1]);
    (1.0 - s) * y[k - 1] + s * y[k]
}
