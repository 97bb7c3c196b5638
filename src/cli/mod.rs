//! Command-line layer (interface.md "Commands"): one module per subcommand;
//! every failure is a [`crate::Error`] mapped to the exit codes.

pub mod check;
pub mod compare;
pub mod example_boom;
pub mod fit;
pub mod pose;
pub mod simulate;
pub mod solve;

use crate::config::{BoomSpec, default_boom, load_boom};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

/// boomplan: plan, time and simulate large flexible hydraulic booms.
#[derive(Debug, Parser)]
#[command(name = "boomplan", version, about, long_about = None)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan, time and simulate a tip path (the whole pipeline).
    Solve(solve::SolveArgs),
    /// Static pose: tips, sag, deflection, holding torques, cylinders, modes.
    Pose(pose::PoseArgs),
    /// Simulate a joint-space plan (or a free swing) through the full model.
    Simulate(simulate::SimulateArgs),
    /// Solve every problem folder and judge it against its [check] table.
    Check(check::CheckArgs),
    /// Compare two tip tracks (t, tip_x, tip_y or t, x, y).
    Compare(compare::CompareArgs),
    /// Print the embedded default boom, annotated.
    ExampleBoom,
    /// Calibrate boom parameters from measured runs (least squares).
    Fit(fit::FitArgs),
}

/// Load `--boom`, or the embedded default when `None`; returns the spec and
/// a description of where it came from.
pub fn resolve_boom(path: Option<&Path>) -> crate::Result<(BoomSpec, String)> {
    match path {
        Some(p) => Ok((load_boom(p)?, p.display().to_string())),
        None => Ok((default_boom(), "embedded default boom".to_string())),
    }
}

/// Parse a comma-separated list of numbers for flag `flag`.
pub fn parse_list(text: &str, flag: &str) -> crate::Result<Vec<f64>> {
    text.split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| crate::Error::Usage(format!("{flag}: `{s}` is not a finite number")))
        })
        .collect()
}

/// Joints of `alpha` (rad, relative) outside the boom's joint ranges by more
/// than `tol` (rad), one message each (`joint 2: alpha_2 = -0.9 rad is
/// outside the joint's range [-0.84, 0.5] rad`).
pub fn outside_limits(spec: &BoomSpec, alpha: &[f64], tol: f64) -> Vec<String> {
    use crate::error::fmt_num;
    spec.links
        .iter()
        .zip(alpha)
        .enumerate()
        .filter_map(|(i, (link, &a))| {
            let [lo, hi] = link.joint_range()?;
            (a < lo - tol || a > hi + tol).then(|| {
                format!(
                    "joint {}: alpha_{} = {} rad is outside the joint's range [{}, {}] rad",
                    i + 1,
                    i + 1,
                    fmt_num(a),
                    fmt_num(lo),
                    fmt_num(hi)
                )
            })
        })
        .collect()
}

pub use crate::io::budget::{MAX_OUTPUT_BYTES, bound_output, bytes_per_sample};

/// Default output folder `results/<name>/`.
pub fn default_out(name: &str) -> PathBuf {
    PathBuf::from("results").join(name)
}

/// `--max-wall S`: the wall-time limit (s) of the simulations of this
/// command (exit 4 beyond it).
pub fn set_max_wall(seconds: f64) -> crate::Result<()> {
    if seconds.is_nan() || seconds <= 0.0 {
        return Err(crate::Error::Usage(format!(
            "--max-wall: expected a time > 0 s, got {seconds}"
        )));
    }
    crate::sim::set_default_max_wall(seconds);
    Ok(())
}

/// Write `text` to stdout; a closed pipe (`| head`) is not an error.
pub fn say(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes());
    let _ = out.flush();
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> crate::Result<()> {
    match cli.command {
        Command::Solve(a) => solve::run(&a),
        Command::Pose(a) => pose::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Compare(a) => compare::run(&a),
        Command::Check(a) => check::run(&a),
        Command::ExampleBoom => example_boom::run(),
        Command::Fit(a) => fit::run(&a),
    }
}

/// Parse the command line, run, and map the result to an exit code.
pub fn main_exit_code() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = match e.kind() {
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => 0,
                _ => 2,
            };
            let _ = e.print();
            return code;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("boomplan: {e}");
            e.exit_code()
        }
    }
}
