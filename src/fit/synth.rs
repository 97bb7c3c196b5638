//! Synthetic measured runs from the model itself (tests, the sample logs in
//! `problems/`, the fit example): smooth spool pulses replayed open loop
//! through a boom with known parameters, sampled as a log.csv would be.

use std::sync::Arc;

use super::log::{Signal, SignalKind, TimeRun};
use super::replay::simulate_run;
use crate::config::BoomSpec;
use crate::io::Table;
use crate::model::Model;
use crate::sim::trajectory::PlanSamples;

/// Raised-cosine pulse on `s in [0, 1]`, 0 outside: `(1 - cos 2 pi s) / 2`.
fn bump(s: f64) -> f64 {
    if (0.0..=1.0).contains(&s) {
        0.5 * (1.0 - (2.0 * std::f64::consts::PI * s).cos())
    } else {
        0.0
    }
}

/// Spool commands of a test motion of `duration` s sampled every `dt` s:
/// for the `c`-th of `nc` cylinders, a pulse of height `amplitude` and
/// width `0.1 duration` (sharp enough to set the boom ringing) starting at `(0.05 + 0.1 c / nc + 0.05 shift)
/// duration`, and the opposite pulse `0.4 duration` later (back near the
/// start pose); the last quarter is left to free ringing. `shift` in
/// `[0, 1]` staggers a second run.
pub fn pulse_commands(
    has_cylinder: &[bool],
    duration: f64,
    dt: f64,
    amplitude: f64,
    shift: f64,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let nc = has_cylinder.iter().filter(|c| **c).count().max(1);
    let rows = (duration / dt).round() as usize + 1;
    let t: Vec<f64> = (0..rows).map(|k| k as f64 * dt).collect();
    let w = 0.1 * duration;
    let u = t
        .iter()
        .map(|&tk| {
            let mut c = 0;
            has_cylinder
                .iter()
                .map(|&h| {
                    if !h {
                        return 0.0;
                    }
                    let t1 = (0.05 + 0.1 * c as f64 / nc as f64 + 0.05 * shift) * duration;
                    let t2 = t1 + 0.4 * duration;
                    c += 1;
                    amplitude * (bump((tk - t1) / w) - bump((tk - t2) / w))
                })
                .collect()
        })
        .collect();
    (t, u)
}

/// The noise-free log of replaying `(t, u)` from `alpha0` through `spec`:
/// `alpha_i` of every joint, `p_a_i`, `p_b_i` of every cylinder, the tip.
pub fn synthesize(
    spec: &BoomSpec,
    alpha0: &[f64],
    t: Vec<f64>,
    u: Vec<Vec<f64>>,
    rtol: Option<f64>,
) -> crate::Result<TimeRun> {
    let run = template(spec, alpha0.to_vec(), t, u, None);
    let model = Model::new(spec)?;
    let run = fill(spec, &model, run, rtol)?;
    // the first row's angles as simulated (static equilibrium at alpha0)
    debug_assert!(
        run.signals
            .iter()
            .filter(|s| s.kind == SignalKind::Alpha)
            .all(|s| { (s.values[0] - alpha0[s.joint.unwrap_or(0)]).abs() < 1e-9 })
    );
    Ok(run)
}

/// The noise-free log of a closed-loop run: `plan` driven by the controller
/// through `spec` (as `simulate --plan`), sampled at `t` (s, from the plan's
/// start); the signals of [`synthesize`], no spool commands.
pub fn synthesize_plan(
    spec: &BoomSpec,
    plan: PlanSamples,
    t: Vec<f64>,
    rtol: Option<f64>,
) -> crate::Result<TimeRun> {
    let alpha0 = plan.alpha[0].clone();
    let u = vec![vec![0.0; alpha0.len()]; t.len()];
    let run = template(spec, alpha0, t, u, Some(Arc::new(plan)));
    fill(spec, &Model::new(spec)?, run, rtol)
}

fn template(
    spec: &BoomSpec,
    alpha0: Vec<f64>,
    t: Vec<f64>,
    u: Vec<Vec<f64>>,
    plan: Option<Arc<PlanSamples>>,
) -> TimeRun {
    let n = spec.links.len();
    let mut signals = Vec::new();
    for i in 0..n {
        signals.push((format!("alpha_{}", i + 1), SignalKind::Alpha, Some(i)));
    }
    for (prefix, kind) in [
        ("p_a", SignalKind::PressureA),
        ("p_b", SignalKind::PressureB),
    ] {
        for i in 0..n {
            if spec.links[i].cylinder.is_some() {
                signals.push((format!("{prefix}_{}", i + 1), kind, Some(i)));
            }
        }
    }
    signals.push(("tip_x".into(), SignalKind::TipX, None));
    signals.push(("tip_y".into(), SignalKind::TipY, None));
    TimeRun {
        file: "synthetic".into(),
        t,
        u,
        alpha0,
        start_rows: 1,
        plan,
        signals: signals
            .into_iter()
            .map(|(name, kind, joint)| Signal {
                name,
                kind,
                joint,
                values: Vec::new(),
            })
            .collect(),
    }
}

fn fill(
    spec: &BoomSpec,
    model: &Model,
    mut run: TimeRun,
    rtol: Option<f64>,
) -> crate::Result<TimeRun> {
    let r = simulate_run(spec, model, &run, rtol.into())?;
    let sim = super::replay::simulated_signals(model, &run, &r);
    for (s, v) in run.signals.iter_mut().zip(sim) {
        s.values = v;
    }
    Ok(run)
}

impl TimeRun {
    /// The run as a log.csv table: `t`, the signals, `u_i` of every joint
    /// with a cylinder (`has_cylinder`) for a replayed run (none for a
    /// closed-loop one).
    pub fn to_table(&self, has_cylinder: &[bool]) -> Table {
        let mut h = vec!["t".to_string()];
        h.extend(self.signals.iter().map(|s| s.name.clone()));
        let uj: Vec<usize> = (0..has_cylinder.len())
            .filter(|&i| has_cylinder[i] && self.plan.is_none())
            .collect();
        h.extend(uj.iter().map(|i| format!("u_{}", i + 1)));
        let mut tab = Table::new(h);
        for (k, &t) in self.t.iter().enumerate() {
            let mut row = vec![t];
            row.extend(self.signals.iter().map(|s| s.values[k]));
            row.extend(uj.iter().map(|&i| self.u[k][i]));
            tab.rows.push(row);
        }
        tab
    }
}
