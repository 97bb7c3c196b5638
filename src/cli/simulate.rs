//! `boomplan simulate --boom BOOM.toml (--plan plan.csv | --free --alpha A1,.. --duration S)`.

use crate::config::{ActuatorKind, Feedforward};
use crate::control::Actuators;
use crate::model::Model;
use crate::report::OutputDir;
use crate::report::metrics::{residual, tip_error};
use crate::report::outputs::{free_table, sim_table};
use crate::sim::coupled::{SimSettings, simulate_plan};
use crate::sim::free::free_swing_with;
use crate::sim::integrator::integrator;
use crate::sim::trajectory::{build_trajectory, read_plan};
use crate::sim::{IntegratorSettings, Method};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Boom file (default: the embedded default boom).
    #[arg(long)]
    pub boom: Option<PathBuf>,
    /// Joint-space plan (`t, alpha_1..alpha_n`, derivative columns optional).
    #[arg(long, conflicts_with_all = ["free", "alpha", "replay"], required_unless_present_any = ["free", "replay"])]
    pub plan: Option<PathBuf>,
    /// Measured run (log.csv) replayed open loop through its recorded spool
    /// commands `u_i`, from static equilibrium at its first row's angles.
    #[arg(long, conflicts_with_all = ["free", "alpha"])]
    pub replay: Option<PathBuf>,
    /// Free swing: no actuator, joints free, from rest with straight links.
    #[arg(long, requires_all = ["alpha", "duration"])]
    pub free: bool,
    /// Joint angles (rad) for `--free`, comma separated.
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<String>,
    /// Duration (s) of the free swing.
    #[arg(long, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Free swing with structural damping off (`zeta = 0` on every link):
    /// the energy-conservation check of model.md section 8.
    #[arg(long, requires = "free")]
    pub undamped: bool,
    /// Actuator model (default: the boom file's `simulation.actuator`).
    #[arg(long, value_enum)]
    pub actuator: Option<ActuatorArg>,
    /// Feed-forward (default: the boom file's `simulation.feedforward`).
    #[arg(long, value_enum)]
    pub feedforward: Option<FeedforwardArg>,
    /// Settle window after the plan (s; default: the boom file's).
    #[arg(long, allow_hyphen_values = true)]
    pub settle: Option<f64>,
    /// Relative tolerance of the integrator (default: the boom file's
    /// `simulation.rtol`; `atol = rtol / 100`).
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Integrator of the free swing (default ros34pw2).
    #[arg(long, value_enum, requires = "free")]
    pub integrator: Option<IntegratorArg>,
    /// Wall-time limit (s) of the simulation (default 3600): a longer run
    /// stops with exit 4 saying how far it got.
    #[arg(long, allow_hyphen_values = true)]
    pub max_wall: Option<f64>,
    /// Output folder (default `results/simulate/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `--integrator` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum IntegratorArg {
    /// Rosenbrock–W, order 3, L-stable (finite-difference Jacobian).
    Ros34pw2,
    /// Rosenbrock–W, order 2, L-stable.
    Ros2,
    /// Explicit Runge–Kutta 8(5,3).
    Dop853,
}

impl From<IntegratorArg> for Method {
    fn from(a: IntegratorArg) -> Self {
        match a {
            IntegratorArg::Ros34pw2 => Method::Ros34pw2,
            IntegratorArg::Ros2 => Method::Ros2,
            IntegratorArg::Dop853 => Method::Dop853,
        }
    }
}

/// `--actuator` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ActuatorArg {
    /// Full hydraulics.
    Hydraulic,
    /// The seed paper's force element.
    Seed,
}

impl From<ActuatorArg> for ActuatorKind {
    fn from(a: ActuatorArg) -> Self {
        match a {
            ActuatorArg::Hydraulic => ActuatorKind::Hydraulic,
            ActuatorArg::Seed => ActuatorKind::Seed,
        }
    }
}

/// `--feedforward` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum FeedforwardArg {
    /// From the inverse dynamics along the plan.
    Dynamic,
    /// Static holding force / nominal-flow spool.
    Static,
}

impl From<FeedforwardArg> for Feedforward {
    fn from(a: FeedforwardArg) -> Self {
        match a {
            FeedforwardArg::Dynamic => Feedforward::Dynamic,
            FeedforwardArg::Static => Feedforward::Static,
        }
    }
}

fn to_json(v: &serde_json::Value) -> Vec<u8> {
    let mut s = serde_json::to_string_pretty(v).unwrap_or_default();
    s.push('\n');
    s.into_bytes()
}

/// Run `simulate`.
pub fn run(a: &SimulateArgs) -> crate::Result<()> {
    let (mut spec, src) = super::resolve_boom(a.boom.as_deref())?;
    if let Some(b) = &a.boom {
        crate::io::atomic::protect_inputs(&[b]);
    }
    eprintln!("boom: {src}");
    if a.undamped {
        spec.links.iter_mut().for_each(|l| l.damping_ratio = 0.0);
    }
    let model = Model::new(&spec)?;
    if let Some(w) = a.max_wall {
        super::set_max_wall(w)?;
    }
    let rtol = match a.rtol {
        Some(r) if !(r > 0.0 && r < 1.0) => {
            return Err(crate::Error::Usage(format!(
                "--rtol: expected 0 < rtol < 1, got {r}"
            )));
        }
        Some(r) => r,
        None => spec.simulation.rtol,
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out("simulate"));
    if let Some(log) = &a.replay {
        return super::fit::replay(&spec, &model, log, &out);
    }
    if a.free {
        let alpha = super::parse_list(a.alpha.as_deref().unwrap_or(""), "--alpha")?;
        if alpha.len() != model.n {
            return Err(crate::Error::Usage(format!(
                "--alpha: {} angles given, the boom has {} joints",
                alpha.len(),
                model.n
            )));
        }
        let duration = a.duration.unwrap_or(0.0);
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(crate::Error::Usage(format!(
                "--duration must be > 0 (got {})",
                crate::error::fmt_num(duration)
            )));
        }
        super::bound_output(
            duration,
            "--duration",
            spec.simulation.dt_output,
            "[simulation] dt_output",
            model.n,
        )?;
        let method: Method = a.integrator.map(Into::into).unwrap_or(Method::Ros34pw2);
        let settings = IntegratorSettings {
            rtol,
            atol: rtol * 1e-2,
            ..IntegratorSettings::default()
        };
        let start = std::time::Instant::now();
        let run = free_swing_with(
            &model,
            &alpha,
            duration,
            spec.simulation.dt_output,
            integrator(method, settings).as_mut(),
        )?;
        let wall = start.elapsed().as_secs_f64();
        let csv = free_table(&model, &run).to_csv()?;
        let report = json!({
            "boom": spec.name,
            "simulation": {
                "kind": "free",
                "integrator": method.name(),
                "rtol": settings.rtol,
                "atol": settings.atol,
                "steps": run.traj.stats.steps,
                "rejected": run.traj.stats.rejected,
                "evaluations": run.traj.stats.evaluations,
                "jacobians": run.traj.stats.jacobians,
                "factorisations": run.traj.stats.factorisations,
                "simulated_s": duration,
                "wall_time_s": wall,
                "energy_drift_relative": run.relative_drift,
                "energy_initial_j": run.energy[0],
                "characteristic_energy_j": model.characteristic_energy(),
            }
        });
        let dir = OutputDir::create(&out)?;
        dir.write_all(&[("sim.csv", &csv), ("report.json", &to_json(&report))])?;
        super::say(&format!(
            "free swing {duration} s ({}, rtol {rtol:e}): {} steps, {} evaluations, {} Jacobians, \
             {} factorisations, {:.3} s wall, energy drift {:.2e} of m g l -> {}\n",
            method.name(),
            run.traj.stats.steps,
            run.traj.stats.evaluations,
            run.traj.stats.jacobians,
            run.traj.stats.factorisations,
            wall,
            run.relative_drift,
            out.display()
        ));
        return Ok(());
    }
    let plan_path = a
        .plan
        .as_ref()
        .ok_or_else(|| crate::Error::Usage("give --plan FILE or --free".into()))?;
    crate::io::atomic::protect_inputs(&[plan_path]);
    let samples = read_plan(plan_path, model.n)?;
    // 5 mrad: the run-limit tolerance on joints.
    let outside = super::outside_limits(&spec, &samples.alpha[0], 5e-3);
    if !outside.is_empty() {
        return Err(crate::Error::input(
            plan_path.display().to_string(),
            format!(
                "the first pose is outside the boom's joint limits ({src}): {}",
                outside.join("; ")
            ),
        ));
    }
    let settle = a.settle.unwrap_or(spec.simulation.settle);
    if !(settle.is_finite() && settle >= 0.0) {
        return Err(crate::Error::Usage(format!(
            "--settle must be >= 0 (got {})",
            crate::error::fmt_num(settle)
        )));
    }
    let plan_span = samples.t.last().copied().unwrap_or(0.0) - samples.t[0];
    super::bound_output(
        plan_span + settle,
        if a.settle.is_some() {
            "the plan's duration + --settle"
        } else {
            "the plan's duration + [simulation] settle"
        },
        spec.simulation.dt_output,
        "[simulation] dt_output",
        model.n,
    )?;
    let ff: Feedforward = a
        .feedforward
        .map(Into::into)
        .unwrap_or(spec.simulation.feedforward);
    let act = Actuators::from_spec(&spec)?;
    let traj = build_trajectory(&model, &act, &samples, ff)?;
    let s = SimSettings {
        actuator: a
            .actuator
            .map(Into::into)
            .unwrap_or(spec.simulation.actuator),
        feedforward: ff,
        dt_output: spec.simulation.dt_output,
        settle,
        ..SimSettings::from_spec(&spec)
    };
    let s = SimSettings {
        integrator: IntegratorSettings {
            rtol,
            atol: rtol * 1e-2,
            ..s.integrator
        },
        ..s
    };
    let r = simulate_plan(&model, &act, &traj, &s)?;
    let t: Vec<f64> = r.samples.iter().map(|s| s.t).collect();
    let tips: Vec<[f64; 2]> = r.samples.iter().map(|s| s.tip).collect();
    let plan: Vec<[f64; 2]> = r.samples.iter().map(|s| s.plan_tip).collect();
    let te = tip_error(&t, &tips, &plan);
    let rv = residual(
        &t,
        &tips,
        r.motion_end,
        crate::pipeline::stages::rest_first_hz(&model, &act.cylinders, &r),
    );
    let report = json!({
        "boom": spec.name,
        "plan": plan_path.display().to_string(),
        "simulation": {
            "actuator": format!("{:?}", s.actuator).to_lowercase(),
            "feedforward": format!("{:?}", ff).to_lowercase(),
            "rtol": s.integrator.rtol,
            "steps": r.steps,
            "rejected": r.rejected,
            "evaluations": r.evaluations,
            "jacobians": r.jacobians,
            "factorisations": r.factorisations,
            "simulated_s": t.last().copied().unwrap_or(0.0),
            "wall_time_s": r.wall_time_s,
        },
        "tip_error": te,
        "residual_vibration": rv,
    });
    let sim_tab = sim_table(&model, &r);
    let csv = sim_tab.to_csv()?;
    let page = crate::report::html::simulate_page(
        &spec,
        &model,
        &act.cylinders,
        plan_path,
        &sim_tab,
        &report,
    )?;
    let dir = OutputDir::create(&out)?;
    dir.write_all(&[
        ("sim.csv", &csv),
        ("report.json", &to_json(&report)),
        ("report.html", page.as_bytes()),
    ])?;
    super::say(&format!(
        "simulated {:.2} s ({} steps, {:.3} s wall): tip error max {:.4} m, RMS {:.4} m, final {:.4} m; residual {:.4} m -> {}\n",
        t.last().copied().unwrap_or(0.0),
        r.steps,
        r.wall_time_s,
        te.max_m,
        te.rms_m,
        te.final_m,
        rv.amplitude_m,
        out.display()
    ));
    Ok(())
}
