//! Simulation of a measured run. A replay (interface.md `simulate
//! --replay`): the coupled model (model.md 4, 6) driven by the recorded
//! spool commands `u_i(t)` through the valve lag, the controller off, from
//! static equilibrium at the first row's angles (the pressures that hold it,
//! spool centred). A closed-loop run (`fit --plan`): the plan driven by the
//! controller as `simulate --plan --actuator hydraulic` does (the file's
//! feed-forward and gains), from static equilibrium at the plan's first
//! pose, the log's first row at the plan's `t = 0`.

use std::sync::Arc;

use super::log::{Signal, SignalKind, TimeRun};
use crate::config::{ActuatorKind, BoomSpec, Feedforward};
use crate::control::Actuators;
use crate::model::Model;
use crate::sim::coupled::{
    JointTrajectory, SimResult, SimSample, SimSettings, SpoolRecord, simulate_plan,
};
use crate::sim::trajectory::build_trajectory;

/// How the simulations of a fit are integrated (ROS2, model.md 8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stepping {
    /// Adaptive steps at the boom file's `[simulation] rtol`.
    File,
    /// Adaptive steps at this `rtol` (`atol = rtol / 100` on the scaled
    /// state).
    Adaptive(f64),
    /// Fixed steps of at most `h` s, placed by the output times alone (each
    /// output interval split into equal steps no longer than `h`), the same
    /// for every parameter value: the simulated signals are then a smooth
    /// function of the parameters (adaptive steps make them jump by about
    /// the tolerance). Error control is off (every step accepted).
    Fixed(f64),
}

impl Stepping {
    /// The integrator settings replacing a run's `base` settings.
    pub fn settings(self, base: crate::sim::IntegratorSettings) -> crate::sim::IntegratorSettings {
        match self {
            Stepping::File => base,
            Stepping::Adaptive(r) => crate::sim::IntegratorSettings {
                rtol: r,
                atol: r * 1e-2,
                ..base
            },
            // an error norm below 1 accepts the step: with tolerances this
            // wide every step passes and grows back to `h_max` at once
            Stepping::Fixed(h) => crate::sim::IntegratorSettings {
                rtol: 0.5,
                atol: 1e300,
                h_max: h,
                ..base
            },
        }
    }
}

impl Stepping {
    /// The same integration made finer: half the fixed step, a tenth of the
    /// tolerance (`file_rtol`: the boom file's).
    pub fn refined(self, file_rtol: f64) -> Self {
        match self {
            Stepping::File => Stepping::Adaptive(0.1 * file_rtol),
            Stepping::Adaptive(r) => Stepping::Adaptive(0.1 * r),
            Stepping::Fixed(h) => Stepping::Fixed(0.5 * h),
        }
    }
}

impl From<Option<f64>> for Stepping {
    fn from(rtol: Option<f64>) -> Self {
        rtol.map_or(Stepping::File, Stepping::Adaptive)
    }
}

/// Output step of a replay: the log's median row spacing (s), so the
/// simulated samples fall on the log's rows where it is uniform.
pub fn output_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(|a, b| a.total_cmp(b));
    d[d.len() / 2]
}

/// Replay `run` through `model`, built from the boom file `spec`; `rtol`
/// overrides the file's `[simulation] rtol`. Sample times start at 0 at the
/// log's first row.
pub fn replay(
    spec: &BoomSpec,
    model: &Model,
    run: &TimeRun,
    rtol: Option<f64>,
) -> crate::Result<SimResult> {
    simulate_run(spec, model, run, rtol.into())
}

/// Simulate `run` through `model`, built from the boom file `spec` (its
/// actuators and `[simulation]` settings), integrated as `stepping` says: its plan
/// under the controller with the hydraulic actuator when it has one (over
/// the log's span, the rest after the plan's end settling), else a replay
/// of its spool commands.
/// Sample times start at 0 at the log's first row.
pub fn simulate_run(
    spec: &BoomSpec,
    model: &Model,
    run: &TimeRun,
    stepping: Stepping,
) -> crate::Result<SimResult> {
    let t0 = run.t[0];
    let duration = run.t[run.t.len() - 1] - t0;
    let act = Actuators::from_spec(spec)?;
    if let Some(plan) = &run.plan {
        let base = SimSettings::from_spec(spec);
        let traj = build_trajectory(model, &act, plan, base.feedforward)?;
        let s = SimSettings {
            actuator: ActuatorKind::Hydraulic,
            dt_output: output_step(&run.t),
            settle: (duration - traj.duration()).max(0.0),
            integrator: stepping.settings(base.integrator),
            ..base
        };
        return simulate_plan(model, &act, &traj, &s);
    }
    let rec = SpoolRecord {
        t: run.t.iter().map(|t| t - t0).collect(),
        u: run.u.clone(),
    };
    let hold = JointTrajectory::hold(model, &act, &run.alpha0, duration)?;
    let mut s = SimSettings {
        actuator: ActuatorKind::Hydraulic,
        feedforward: Feedforward::Static,
        dt_output: output_step(&run.t),
        settle: 0.0,
        spool: Some(Arc::new(rec)),
        ..SimSettings::from_spec(spec)
    };
    s.integrator = stepping.settings(s.integrator);
    simulate_plan(model, &act, &hold, &s)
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
