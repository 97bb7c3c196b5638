//! `boomplan solve PATH.csv [...]` (interface.md): the whole pipeline.

use super::simulate::{ActuatorArg, FeedforwardArg};
use crate::config::{BoomSpec, Profile};
use crate::pipeline::{SolveOptions, SolveOutcome, solve};
use crate::plan::ik::PlannerKind;
use std::path::{Path, PathBuf};

/// Arguments of `solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// Tip path (CSV: x, y [, t] [, phi]).
    pub path: PathBuf,
    /// Boom file (default: boom.toml beside the path, else the embedded default).
    #[arg(long)]
    pub boom: Option<PathBuf>,
    /// Output folder (default results/<name>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Which tip is put on the path.
    #[arg(long, value_enum, default_value = "flex")]
    pub planner: PlannerArg,
    /// Time-law profile (default: the boom file's `timing.profile`).
    #[arg(long, value_enum)]
    pub profile: Option<ProfileArg>,
    /// Duration of the `fixed` profile (s).
    #[arg(long, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Actuator model (default: the boom file's).
    #[arg(long, value_enum)]
    pub actuator: Option<ActuatorArg>,
    /// Output sample step (s).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Settle window after the motion (s).
    #[arg(long, allow_hyphen_values = true)]
    pub settle: Option<f64>,
    /// Tolerance on the largest tip error (m): exit 1 when exceeded.
    #[arg(long, allow_hyphen_values = true)]
    pub max_tip_error: Option<f64>,
    /// Tolerance on the RMS tip error (m).
    #[arg(long, allow_hyphen_values = true)]
    pub max_rms_error: Option<f64>,
    /// Tolerance on the residual vibration amplitude (m).
    #[arg(long, allow_hyphen_values = true)]
    pub max_residual: Option<f64>,
    /// Feed-forward (default: the boom file's).
    #[arg(long, value_enum)]
    pub feedforward: Option<FeedforwardArg>,
    /// Wall-time limit (s) of the simulation (default 3600): a longer run
    /// stops with exit 4 saying how far it got.
    #[arg(long, allow_hyphen_values = true)]
    pub max_wall: Option<f64>,
}

/// `--planner` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PlannerArg {
    /// The static deflected tip on the path.
    Flex,
    /// The rigid tip on the path.
    Rigid,
}

/// `--profile` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ProfileArg {
    /// Time-optimal under all limits.
    Optimal,
    /// Low residual vibration.
    Shaped,
    /// A smooth law of `--duration`.
    Fixed,
}

fn positive(flag: &str, v: Option<f64>) -> crate::Result<()> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(crate::Error::Usage(format!(
            "{flag} must be a positive number (got {})",
            crate::error::fmt_num(x)
        ))),
        _ => Ok(()),
    }
}

/// Boom resolution of `solve`: `--boom`, else `boom.toml` beside the path,
/// else the embedded default.
pub fn resolve_solve_boom(boom: Option<&Path>, path: &Path) -> crate::Result<(BoomSpec, String)> {
    if boom.is_some() {
        return super::resolve_boom(boom);
    }
    let beside = path.parent().map(|p| p.join("boom.toml"));
    match beside {
        Some(b) if b.is_file() => super::resolve_boom(Some(&b)),
        _ => super::resolve_boom(None),
    }
}

/// `results/<name>/`: the path file's folder name when that folder is a
/// problem folder (holds `boom.toml`), else the file stem.
pub fn default_out_for(path: &Path) -> PathBuf {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    let name = match parent {
        Some(p) if p.join("boom.toml").is_file() => p
            .canonicalize()
            .ok()
            .and_then(|c| c.file_name().map(|s| s.to_string_lossy().to_string()))
            .unwrap_or_else(|| "solve".into()),
        _ => path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "solve".into()),
    };
    super::default_out(&name)
}

/// Options from the boom file, overridden by the flags.
pub fn options(a: &SolveArgs, spec: &BoomSpec) -> crate::Result<SolveOptions> {
    positive("--duration", a.duration)?;
    positive("--dt", a.dt)?;
    positive("--max-tip-error", a.max_tip_error)?;
    positive("--max-rms-error", a.max_rms_error)?;
    positive("--max-residual", a.max_residual)?;
    if let Some(s) = a.settle
        && !(s.is_finite() && s >= 0.0)
    {
        return Err(crate::Error::Usage(format!(
            "--settle must be >= 0 (got {})",
            crate::error::fmt_num(s)
        )));
    }
    let mut o = SolveOptions::from_spec(spec);
    o.planner = match a.planner {
        PlannerArg::Flex => PlannerKind::Flex,
        PlannerArg::Rigid => PlannerKind::Rigid,
    };
    if let Some(p) = a.profile {
        o.profile = match p {
            ProfileArg::Optimal => Profile::Optimal,
            ProfileArg::Shaped => Profile::Shaped,
            ProfileArg::Fixed => Profile::Fixed,
        };
    }
    if a.duration.is_some() && o.profile != Profile::Fixed {
        return Err(crate::Error::Usage(
            "--duration goes with --profile fixed".into(),
        ));
    }
    o.duration = a.duration.unwrap_or(o.duration);
    o.actuator = a.actuator.map(Into::into).unwrap_or(o.actuator);
    o.feedforward = a.feedforward.map(Into::into).unwrap_or(o.feedforward);
    o.dt = a.dt.unwrap_or(o.dt);
    o.settle = a.settle.unwrap_or(o.settle);
    o.max_tip_error = a.max_tip_error.or(o.max_tip_error);
    o.max_rms_error = a.max_rms_error.or(o.max_rms_error);
    o.max_residual = a.max_residual.or(o.max_residual);
    let settle_name = if a.settle.is_some() {
        "--settle"
    } else {
        "[simulation] settle"
    };
    let dt_name = if a.dt.is_some() {
        "--dt"
    } else {
        "[simulation] dt_output"
    };
    if o.profile == Profile::Fixed && (o.duration.is_nan() || o.duration < 2.0 * o.dt) {
        return Err(crate::Error::Usage(format!(
            "{} = {} s is shorter than two output steps ({dt_name} = {} s)",
            if a.duration.is_some() {
                "--duration"
            } else {
                "[timing] duration"
            },
            crate::error::fmt_num(o.duration),
            crate::error::fmt_num(o.dt)
        )));
    }
    // The motion's own length is bounded where the time law is sampled.
    super::bound_output(o.settle, settle_name, o.dt, dt_name, spec.links.len())?;
    Ok(o)
}

/// Judge an outcome: `Error::Tolerance` (exit 1) naming what fell short.
pub fn verdict(out: &SolveOutcome) -> crate::Result<()> {
    if out.failures.is_empty() {
        Ok(())
    } else {
        Err(crate::Error::Tolerance(out.failures.join("; ")))
    }
}

/// Run `solve`.
pub fn run(a: &SolveArgs) -> crate::Result<()> {
    if let Some(w) = a.max_wall {
        super::set_max_wall(w)?;
    }
    crate::io::check_regular(&a.path)?;
    let (spec, src) = resolve_solve_boom(a.boom.as_deref(), &a.path)?;
    crate::io::atomic::protect_inputs(&[&a.path, Path::new(&src)]);
    eprintln!("boom: {src}");
    let o = options(a, &spec)?;
    let out_dir = a.out.clone().unwrap_or_else(|| default_out_for(&a.path));
    let outcome = solve(&spec, &src, &a.path, &o)?;
    outcome.write(&out_dir)?;
    super::say(&outcome.summary);
    super::say(&format!("results   {}\n", out_dir.display()));
    verdict(&outcome)
}
