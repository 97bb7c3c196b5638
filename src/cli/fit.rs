//! `boomplan fit --boom BOOM.toml RUN.csv [RUN.csv ...] --params P1,P2,..
//! [--plan PLAN.csv ...] [--noise alpha=5e-4,p=2,..] [--step H | --rtol R]
//! [--out DIR]` (interface.md "fit").

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::config::load_boom;
use crate::fit::log::{Run, read_run, read_run_with};
use crate::fit::output::{calibrated_toml, fit_json, fit_svg};
use crate::fit::params::parse_params;
use crate::fit::replay::Stepping;
use crate::fit::{FitOptions, fit, signal_rms};
use crate::report::OutputDir;
use crate::{Error, Result};

/// Arguments of `fit`.
#[derive(Debug, clap::Args)]
pub struct FitArgs {
    /// The boom file to calibrate.
    #[arg(long)]
    pub boom: PathBuf,
    /// Measured runs (log.csv: time form with u_i, or frequency form).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Parameters to fit: ei, damping, bulk_modulus, valve_flow, friction,
    /// tip_mass; per link as ei.2 (all links scaled together without it).
    #[arg(long)]
    pub params: String,
    /// Noise levels by signal group (alpha rad, stroke m, p bar, tip m,
    /// f Hz), e.g. `alpha=5e-4,p=2`; the others are estimated from the logs.
    #[arg(long)]
    pub noise: Option<String>,
    /// Plans (plan.csv) of closed-loop runs, one per time log in order:
    /// each log is then simulated as `simulate --plan` drives its plan
    /// (controller on, from the plan's first pose; no u_i columns needed).
    #[arg(long)]
    pub plan: Vec<PathBuf>,
    /// Most solver iterations.
    #[arg(long, default_value_t = 50)]
    pub max_iterations: u64,
    /// Integrator tolerance of the simulations (adaptive steps).
    #[arg(long, default_value_t = crate::fit::FIT_RTOL, conflicts_with = "step")]
    pub rtol: f64,
    /// Fixed integration steps of at most this (s) instead of adaptive ones
    /// (the same steps for every parameter value).
    #[arg(long)]
    pub step: Option<f64>,
    /// Output folder (default `results/fit/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Parse `--noise`.
pub fn parse_noise(text: &str) -> Result<BTreeMap<String, f64>> {
    let mut out = BTreeMap::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = || {
            Error::Usage(format!(
                "--noise: `{item}` is not GROUP=VALUE with GROUP one of alpha, stroke, p, tip, f \
                 and VALUE > 0"
            ))
        };
        let (k, v) = item.split_once('=').ok_or_else(bad)?;
        let k = k.trim();
        if !["alpha", "stroke", "p", "tip", "f"].contains(&k) {
            return Err(bad());
        }
        let v: f64 = v.trim().parse().map_err(|_| bad())?;
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad());
        }
        out.insert(k.to_string(), v);
    }
    Ok(out)
}

/// Run `fit`.
pub fn run(a: &FitArgs) -> Result<()> {
    let spec = load_boom(&a.boom)?;
    let boom_file = a.boom.display().to_string();
    let text = std::fs::read_to_string(&a.boom).map_err(|e| Error::io(&a.boom, e))?;
    let params = parse_params(&a.params, &spec)?;
    let noise = match &a.noise {
        Some(t) => parse_noise(t)?,
        None => BTreeMap::new(),
    };
    let stepping = match a.step {
        Some(h) if !(1e-6..=crate::fit::STEP_MAX).contains(&h) => {
            return Err(Error::Usage(format!(
                "--step must be in [1e-6, {}] s (got {h})",
                crate::fit::STEP_MAX
            )));
        }
        Some(h) => Stepping::Fixed(h),
        None if !(a.rtol > 0.0 && a.rtol < 1.0) => {
            return Err(Error::Usage(format!(
                "--rtol must be in (0, 1) (got {})",
                a.rtol
            )));
        }
        None => Stepping::Adaptive(a.rtol),
    };
    if a.max_iterations == 0 {
        return Err(Error::Usage("--max-iterations must be >= 1".into()));
    }
    let has_cyl: Vec<bool> = spec.links.iter().map(|l| l.cylinder.is_some()).collect();
    let closed_loop = !a.plan.is_empty();
    let mut runs = a
        .runs
        .iter()
        .map(|p| read_run_with(p, spec.links.len(), &has_cyl, !closed_loop))
        .collect::<Result<Vec<_>>>()?;
    if closed_loop {
        let time_runs = runs.iter().filter(|r| matches!(r, Run::Time(_))).count();
        if time_runs != a.plan.len() {
            return Err(Error::Usage(format!(
                "--plan: {} plan(s) given for {time_runs} time log(s); give one plan per time \
                 log, in the logs' order",
                a.plan.len()
            )));
        }
        let mut plans = a.plan.iter();
        for run in &mut runs {
            if let Run::Time(r) = run
                && let Some(p) = plans.next()
            {
                crate::io::atomic::protect_inputs(&[p]);
                let plan = crate::sim::trajectory::read_plan(p, spec.links.len())?;
                r.plan = Some(std::sync::Arc::new(plan));
            }
        }
    }
    let out = a.out.clone().unwrap_or_else(|| super::default_out("fit"));
    let dir = OutputDir::create(&out)?;
    eprintln!(
        "fit: {} parameter(s) of {boom_file} to {} run(s)",
        params.len(),
        runs.len()
    );
    let o = fit(
        &spec,
        &params,
        &runs,
        &FitOptions {
            max_iterations: a.max_iterations,
            stepping,
            noise,
            ..Default::default()
        },
    )?;
    let toml = calibrated_toml(&text, &boom_file, &spec, &o)?;
    let json = fit_json(&spec, &boom_file, &runs, &o);
    let mut js = serde_json::to_string_pretty(&json).unwrap_or_default();
    js.push('\n');
    let svg = fit_svg(&runs, &o)?;
    dir.write_all(&[
        ("boom.toml", toml.as_bytes()),
        ("fit.json", js.as_bytes()),
        ("fit.svg", svg.as_bytes()),
    ])?;
    let integration = match o.stepping {
        Stepping::Fixed(h) => format!("fixed step {h:.3e} s"),
        Stepping::Adaptive(r) => format!("adaptive, rtol {r:e}"),
        Stepping::File => "adaptive, the file's rtol".into(),
    };
    let mut msg = format!(
        "fit {}: {} iterations, {} simulations ({integration}), {:.2} s wall; cost {:.4e} -> \
         {:.4e}\n",
        o.status.name(),
        o.iterations,
        o.simulations,
        o.wall_time_s,
        o.cost_before,
        o.cost_after
    );
    for (k, p) in o.params.iter().enumerate() {
        let se = o
            .std_error(&spec, k)
            .map(|s| format!("{s:.3e}"))
            .unwrap_or_else(|| "undetermined".into());
        msg.push_str(&format!(
            "  {:<14} {:.5e} +- {se} {} (file: {:.5e})\n",
            p.name,
            o.value(&spec, k),
            p.unit(),
            p.value(&spec, 0.0)
        ));
    }
    for (run, name, kind, b, af) in signal_rms(&runs, &o) {
        msg.push_str(&format!(
            "  RMS {:<24} {b:.4e} -> {af:.4e} {}\n",
            format!("{}:{name}", runs[run].file()),
            kind.map_or("Hz", |k| k.unit())
        ));
    }
    for u in &o.undetermined {
        msg.push_str(&format!("  not determined by the data: {u}\n"));
    }
    msg.push_str(&format!("-> {}\n", out.display()));
    super::say(&msg);
    Ok(())
}

/// `simulate --replay log.csv`: `sim.csv` (the simulated columns of a plan
/// simulation, then `recorded_<column>` for every column of the log, at the
/// simulated times) and `report.json` (RMS of simulated minus recorded per
/// signal).
pub fn replay(
    spec: &crate::config::BoomSpec,
    model: &crate::model::Model,
    log: &std::path::Path,
    out: &std::path::Path,
) -> Result<()> {
    use crate::fit::log::Run;
    use crate::fit::replay::{interp, replay as run_replay, simulated_signals};
    let has_cyl: Vec<bool> = spec.links.iter().map(|l| l.cylinder.is_some()).collect();
    let run = match read_run(log, model.n, &has_cyl)? {
        Run::Time(r) => r,
        Run::Freq(_) => {
            return Err(Error::input(
                log.display().to_string(),
                "a frequency log (f1, f2) cannot be replayed: give a time log with t and u_i",
            ));
        }
    };
    let r = run_replay(spec, model, &run, None)?;
    let mut table = crate::report::outputs::sim_table(model, &r);
    let t0 = run.t[0];
    let rel: Vec<f64> = run.t.iter().map(|t| t - t0).collect();
    let mut cols: Vec<(String, Vec<f64>)> = run
        .signals
        .iter()
        .map(|s| (s.name.clone(), s.values.clone()))
        .collect();
    for (i, has) in has_cyl.iter().enumerate() {
        if *has {
            cols.push((format!("u_{}", i + 1), run.u.iter().map(|u| u[i]).collect()));
        }
    }
    for (name, _) in &cols {
        table.headers.push(format!("recorded_{name}"));
    }
    for (row, s) in table.rows.iter_mut().zip(&r.samples) {
        for (_, v) in &cols {
            row.push(interp(&rel, v, s.t));
        }
    }
    let sim = simulated_signals(model, &run, &r);
    let mut rms = serde_json::Map::new();
    for (s, v) in run.signals.iter().zip(&sim) {
        let e = (s
            .values
            .iter()
            .zip(v)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            / s.values.len() as f64)
            .sqrt();
        rms.insert(
            s.name.clone(),
            serde_json::json!({ "rms": e, "unit": s.kind.unit() }),
        );
    }
    let report = serde_json::json!({
        "boom": spec.name,
        "replay": log.display().to_string(),
        "simulation": {
            "kind": "replay",
            "actuator": "hydraulic",
            "steps": r.steps,
            "evaluations": r.evaluations,
            "simulated_s": r.samples.last().map_or(0.0, |s| s.t),
            "wall_time_s": r.wall_time_s,
        },
        "simulated_minus_recorded": rms,
    });
    let mut js = serde_json::to_string_pretty(&report).unwrap_or_default();
    js.push('\n');
    let csv = table.to_csv()?;
    let dir = OutputDir::create(out)?;
    dir.write_all(&[("sim.csv", &csv), ("report.json", js.as_bytes())])?;
    let mut msg = format!(
        "replayed {:.2} s of {} ({} steps, {:.3} s wall)\n",
        r.samples.last().map_or(0.0, |s| s.t),
        log.display(),
        r.steps,
        r.wall_time_s
    );
    for (k, v) in &rms {
        msg.push_str(&format!(
            "  RMS simulated - recorded {k}: {:.4e} {}\n",
            v["rms"].as_f64().unwrap_or(f64::NAN),
            v["unit"].as_str().unwrap_or("")
        ));
    }
    msg.push_str(&format!("-> {}\n", out.display()));
    super::say(&msg);
    Ok(())
}
