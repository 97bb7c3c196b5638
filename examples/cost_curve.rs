//! Cost curve of boomplan: writes `docs/performance.md` (Markdown) to stdout.
//!
//! ```text
//! cargo build --release --locked && cargo run --release --locked --example cost_curve > docs/performance.md
//! ```
//!
//! (The build step makes `target/release/boomplan`, whose `solve` of the
//! slab pour is timed end to end as a separate process.)
//!
//! * One dynamics evaluation, `dynamics::forward` (M, h, gravity, elastic,
//!   Cholesky solve) at the state of `benches/dynamics.rs`, and the wall time
//!   of 40 s of hydraulic simulation (`sim::coupled::simulate_plan`, default
//!   settings) of a gentle motion, for chains of 1, 2, 3, 5, 8, 12 of the
//!   default boom's sections at 2 and 4 modes; growth exponents in the number
//!   of coordinates (least-squares slope of `ln t` against `ln ndof`).
//! * Planner time (`plan::ik::plan`, flex and rigid) against the number of
//!   samples on the slab line of `benches/planner.rs`, with its exponent.
//! * The targets: dynamics 5x2 and 10x4, planner 500 samples, time law
//!   (`timing::optimal`, the problem of `benches/timing.rs`), 40 s of the
//!   default boom, `solve` of the slab pour.
//!
//! Times are medians of repeated runs; a microsecond-scale call is timed in
//! batches of at least 2 ms. Progress goes to stderr.

#[path = "../benches/shared/chain.rs"]
mod chain;
#[path = "../benches/shared/slab.rs"]
mod slab;
#[path = "../benches/shared/timing_problem.rs"]
mod timing_problem;

use boomplan::config::{ActuatorKind, Feedforward, default_boom};
use boomplan::control::Actuators;
use boomplan::hydraulics::actuator::force_ratio;
use boomplan::model::dynamics::forward;
use boomplan::model::{Model, Workspace};
use boomplan::plan::ik::{PlannerKind, plan};
use boomplan::sim::coupled::{Drive, JointTrajectory, SimSettings, drives, simulate_plan};
use boomplan::sim::free::free_swing_with;
use boomplan::sim::integrator::integrator;
use boomplan::sim::trajectory::{PlanSamples, build_trajectory};
use boomplan::sim::{IntegratorSettings, Method};
use boomplan::timing::optimal;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// Links per chain.
const LINKS: [usize; 6] = [1, 2, 3, 5, 8, 12];
/// Modes per link.
const MODES: [usize; 2] = [2, 4];
/// Planner sample counts.
const SAMPLES: [usize; 5] = [50, 100, 200, 500, 1000];
/// s, simulated span.
const SPAN: f64 = 40.0;
/// s, motion part of [`SPAN`] (the rest is the settle window).
const MOTION: f64 = 30.0;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// s per call of `f`: median over `rounds` batches, each batch as many calls
/// as take at least 2 ms (calibrated once).
fn per_call(rounds: usize, mut f: impl FnMut()) -> f64 {
    let mut batch = 1usize;
    loop {
        let t = Instant::now();
        for _ in 0..batch {
            f();
        }
        if t.elapsed().as_secs_f64() >= 2e-3 {
            break;
        }
        batch *= 2;
    }
    let mut v: Vec<f64> = (0..rounds)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_secs_f64() / batch as f64
        })
        .collect();
    median(&mut v)
}

/// Median wall time (s) of `runs` calls of `f`, and the last result.
fn repeat<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut v = Vec::with_capacity(runs);
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        last = Some(black_box(f()));
        v.push(t.elapsed().as_secs_f64());
    }
    (median(&mut v), last.expect("runs >= 1"))
}

/// Least-squares slope of `ln y` against `ln x`.
fn exponent(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// rad, joint 1 at the start of the gentle motion.
const A1_START: f64 = 1.45;
/// rad, joint 1 at its end.
const A1_END: f64 = 1.40;
/// rad, the last joint at its end (from 0).
const LAST_END: f64 = -0.2;

/// Start and end pose of the gentle motion of an `n`-link chain: joint 1
/// from [`A1_START`] to [`A1_END`] (the chain standing steep, so that the
/// holding torques stay small), the other joints straight, the last one
/// (n > 1) folding from 0 to [`LAST_END`].
fn poses(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a0 = vec![0.0; n];
    a0[0] = A1_START;
    let mut a1 = a0.clone();
    a1[0] = A1_END;
    if n > 1 {
        a1[n - 1] = LAST_END;
    }
    (a0, a1)
}

/// The gentle motion: quintic rest-to-rest blend `s = 10 u^3 - 15 u^4 + 6
/// u^5`, `u = t / MOTION`, sampled every 0.1 s, with dynamic feed-forward.
fn gentle(model: &Model, act: &Actuators) -> boomplan::Result<JointTrajectory> {
    let (a0, a1) = poses(model.n);
    let m = (MOTION / 0.1).round() as usize;
    let mut p = PlanSamples {
        t: Vec::new(),
        alpha: Vec::new(),
        alpha_dot: Some(Vec::new()),
        alpha_ddot: Some(Vec::new()),
    };
    for k in 0..=m {
        let t = MOTION * k as f64 / m as f64;
        let u = t / MOTION;
        let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        let sd = 30.0 * u * u * (1.0 - u) * (1.0 - u) / MOTION;
        let sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (MOTION * MOTION);
        let d: Vec<f64> = a0.iter().zip(&a1).map(|(x, y)| y - x).collect();
        p.t.push(t);
        p.alpha
            .push(a0.iter().zip(&d).map(|(x, d)| x + s * d).collect());
        p.alpha_dot
            .as_mut()
            .unwrap()
            .push(d.iter().map(|d| sd * d).collect());
        p.alpha_ddot
            .as_mut()
            .unwrap()
            .push(d.iter().map(|d| sdd * d).collect());
    }
    build_trajectory(model, act, &p, Feedforward::Dynamic)
}

/// `|F_ff| / F_available` of a trajectory's feed-forward forces.
#[derive(Debug, Clone, Copy)]
struct Ratio {
    /// Largest along the motion, its joint (1-based) and time (s).
    peak: (f64, usize, f64),
    /// Largest at the start pose and its joint.
    start: (f64, usize),
}

fn force_ratios(model: &Model, act: &Actuators, tr: &JointTrajectory) -> Ratio {
    let d = drives(model, act, ActuatorKind::Hydraulic);
    let mut out = Ratio {
        peak: (0.0, 0, 0.0),
        start: (0.0, 0),
    };
    for (k, (f, &t)) in tr.force_ff.iter().zip(&tr.t).enumerate() {
        for (i, dr) in d.iter().enumerate() {
            if let Drive::Hydraulic { params, .. } = dr {
                let r = force_ratio(params, f[i]).abs();
                if r > out.peak.0 {
                    out.peak = (r, i + 1, t);
                }
                if k == 0 && r > out.start.0 {
                    out.start = (r, i + 1);
                }
            }
        }
    }
    out
}

/// Simulation repetitions (median).
const SIM_RUNS: usize = 5;
/// `solve` repetitions (median).
const SOLVE_RUNS: usize = 7;

/// Sweeps over the chains timing `forward` (median of the sweeps).
const FORWARD_SWEEPS: usize = 3;

/// s per `forward` at the state of [`chain::state`]: median of 31 batches.
fn forward_time(model: &Model) -> f64 {
    let mut ws = Workspace::new(model);
    let (z, zd, tau) = chain::state(model);
    per_call(31, || {
        black_box(forward(model, &mut ws, black_box(&z), black_box(&zd), &tau));
    })
}

/// One row of the chain table.
struct ChainRow {
    links: usize,
    modes: usize,
    ndof: usize,
    /// s per `forward`.
    forward: f64,
    /// Feed-forward force ratios of the gentle motion.
    ratio: Ratio,
    /// Simulation: (median wall s, steps, right-hand sides, LU
    /// factorisations), or why not.
    sim: Result<(f64, u32, u32, u32), String>,
}

fn chain_row(links: usize, modes: usize) -> ChainRow {
    let spec = chain::boom_spec(links, modes);
    spec.validate("chain")
        .unwrap_or_else(|e| panic!("{links}x{modes} chain does not validate: {e}"));
    let model = Model::new(&spec).expect("chain builds");
    let act = Actuators::from_spec(&spec).expect("chain's actuators");
    let (a0, a1) = poses(links);
    for (i, l) in spec.links.iter().enumerate() {
        let r = l.joint_range().expect("every section has a joint range");
        for a in [a0[i], a1[i]] {
            assert!(
                (r[0]..=r[1]).contains(&a),
                "{links}x{modes}: joint {} at {a} outside {r:?}",
                i + 1
            );
        }
    }
    let t_fwd = forward_time(&model);
    let tr = gentle(&model, &act).expect("gentle motion builds");
    let ratio = force_ratios(&model, &act, &tr);
    let sim = if ratio.peak.0 > 1.0 {
        Err("not simulated".to_string())
    } else {
        let s = SimSettings {
            settle: SPAN - MOTION,
            ..Default::default()
        };
        let (t, r) = repeat(SIM_RUNS, || simulate_plan(&model, &act, &tr, &s));
        r.map(|r| (t, r.steps, r.evaluations, r.factorisations))
            .map_err(|e| format!("failed: {e}"))
    };
    eprintln!(
        "{links}x{modes}: forward {:.2} us, sim {:?}",
        1e6 * t_fwd,
        sim
    );
    ChainRow {
        links,
        modes,
        ndof: model.ndof,
        forward: t_fwd,
        ratio,
        sim,
    }
}

/// One planner measurement: median s, SQP iterations, residual m.
type PlannerRun = (f64, usize, f64);
/// Samples, flex run, rigid run.
type PlannerRow = (usize, PlannerRun, PlannerRun);

/// Planner on `n` slab samples.
fn planner_time(n: usize, kind: PlannerKind, runs: usize) -> PlannerRun {
    let (m, s, pts, wi) = slab::setup_slab(n);
    let (t, p) = repeat(runs, || plan(&m, &pts, None, &wi, &s, kind).expect("plan"));
    (t, p.iterations, p.max_position_residual_m)
}

/// `boomplan solve problems/pump-42m5-slab/path.csv --out DIR` as a
/// process, `SOLVE_RUNS` times: median wall time (s) and the median phase
/// times of its `report.json` (`wall_time_s`: plan, timing, simulate), the
/// simulated span and the motion's duration (s).
fn solve_slab(exe: &Path) -> Result<(f64, [f64; 3], f64, f64), String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().map_err(|e| e.to_string())?;
    let mut wall = Vec::new();
    let mut phases = [Vec::new(), Vec::new(), Vec::new()];
    let (mut simulated, mut motion) = (0.0, 0.0);
    for _ in 0..SOLVE_RUNS {
        let t = Instant::now();
        let st = Command::new(exe)
            .current_dir(root)
            .args(["solve", "problems/pump-42m5-slab/path.csv", "--out"])
            .arg(out.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map_err(|e| format!("{}: {e}", exe.display()))?;
        wall.push(t.elapsed().as_secs_f64());
        if !st.success() {
            return Err(format!("{} solve exited with {st}", exe.display()));
        }
        let rep: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("report.json")).map_err(|e| e.to_string())?,
        )
        .map_err(|e| e.to_string())?;
        for (v, k) in phases.iter_mut().zip(["plan", "timing", "simulate"]) {
            v.push(rep["wall_time_s"][k].as_f64().unwrap_or(f64::NAN));
        }
        simulated = rep["simulation"]["simulated_s"]
            .as_f64()
            .unwrap_or(f64::NAN);
        motion = rep["timing"]["duration_s"].as_f64().unwrap_or(f64::NAN);
    }
    let [a, b, c] = &mut phases;
    Ok((
        median(&mut wall),
        [median(a), median(b), median(c)],
        simulated,
        motion,
    ))
}

/// The same command under `hyperfine` (if installed): median and
/// standard deviation (s) of `SOLVE_RUNS` runs after one warm-up.
fn solve_slab_hyperfine(exe: &Path) -> Option<(f64, f64)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().ok()?;
    let json = dir.path().join("hyperfine.json");
    let cmd = format!(
        "{} solve problems/pump-42m5-slab/path.csv --out {}",
        exe.display(),
        dir.path().join("out").display()
    );
    let st = Command::new("hyperfine")
        .current_dir(root)
        .args(["-N", "--warmup", "1", "--runs"])
        .arg(SOLVE_RUNS.to_string())
        .arg("--export-json")
        .arg(&json)
        .arg(&cmd)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .ok()?;
    if !st.success() {
        return None;
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).ok()?).ok()?;
    let r = &v["results"][0];
    Some((r["median"].as_f64()?, r["stddev"].as_f64()?))
}

/// `YYYY-MM-DD` (UTC) of the system clock (civil from days, H. Hinnant).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// First line of a command's stdout, if it runs.
fn first_line(cmd: &str, args: &[&str]) -> Option<String> {
    let o = Command::new(cmd)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let s = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()?
        .trim()
        .to_string();
    (o.status.success() && !s.is_empty()).then_some(s)
}

/// 1-minute load average (`/proc/loadavg`).
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn yes(met: bool) -> &'static str {
    if met { "met" } else { "**not met**" }
}

fn main() {
    let t_all = Instant::now();
    let load_start = load();
    let mut md = String::new();
    let cmd = "cargo build --release --locked && cargo run --release --locked --example cost_curve > docs/performance.md";

    // (a), (b): chains
    let mut rows: Vec<ChainRow> = MODES
        .iter()
        .flat_map(|&m| LINKS.iter().map(move |&n| (n, m)))
        .map(|(n, m)| chain_row(n, m))
        .collect();
    let fwd_10x4 = {
        let m = chain::boom(10, 4);
        median(
            &mut (0..FORWARD_SWEEPS)
                .map(|_| forward_time(&m))
                .collect::<Vec<_>>(),
        )
    };
    // Two more sweeps over the chains, interleaved with the others, so a
    // burst of load on the shared machine hits one sweep, not a whole row.
    let mut sweeps: Vec<Vec<f64>> = rows.iter().map(|r| vec![r.forward]).collect();
    for _ in 0..FORWARD_SWEEPS - 1 {
        for (r, v) in rows.iter().zip(sweeps.iter_mut()) {
            v.push(forward_time(&chain::boom(r.links, r.modes)));
        }
    }
    for (r, v) in rows.iter_mut().zip(sweeps.iter_mut()) {
        r.forward = median(v);
    }

    // (c): planner
    let planner: Vec<PlannerRow> = SAMPLES
        .iter()
        .map(|&n| {
            let runs = 9;
            let f = planner_time(n, PlannerKind::Flex, runs);
            let r = planner_time(n, PlannerKind::Rigid, runs);
            eprintln!(
                "planner {n}: flex {:.1} ms, rigid {:.1} ms",
                1e3 * f.0,
                1e3 * r.0
            );
            (n, f, r)
        })
        .collect();

    // targets
    let law = {
        let c = timing_problem::problem(false);
        per_call(21, || {
            black_box(optimal(black_box(&c)).expect("time law"));
        })
    };
    let hold = {
        let model = Model::new(&default_boom()).expect("default boom");
        let act = Actuators::from_spec(&default_boom()).expect("default boom's actuators");
        let (a0, _) = poses(model.n);
        let tr = JointTrajectory::hold(&model, &act, &a0, 0.0).expect("hold");
        let s = SimSettings {
            settle: SPAN,
            ..Default::default()
        };
        let (t, r) = repeat(SIM_RUNS, || {
            simulate_plan(&model, &act, &tr, &s).expect("hold simulates")
        });
        (t, r.steps)
    };
    let exe: PathBuf = std::env::current_exe()
        .ok()
        .and_then(|p| Some(p.parent()?.parent()?.join("boomplan")))
        .unwrap_or_else(|| PathBuf::from("target/release/boomplan"));
    let solve = if exe.exists() {
        solve_slab(&exe)
    } else {
        Err(format!("{} not built", exe.display()))
    };
    let hyper = exe.exists().then(|| solve_slab_hyperfine(&exe)).flatten();
    eprintln!("solve: {solve:?}, hyperfine {hyper:?}");

    // ---- document ----
    let w = &mut md;
    let _ = writeln!(w, "# Performance\n");
    let _ = writeln!(
        w,
        "Cost of boomplan's main operations against problem size. Generated by\n\
         `examples/cost_curve.rs`; do not edit by hand. Regenerate with\n\n    {cmd}\n"
    );
    let _ = writeln!(
        w,
        "- Machine: {} logical CPUs (`nproc`), {} (`/proc/cpuinfo`), shared with other builds: \
         1-minute load average {load_start} at the start, {} at the end.",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0),
        cpu_model(),
        load()
    );
    let _ = writeln!(w, "- Date: {} (UTC).", today());
    if let Some(v) = first_line("rustc", &["--version"]) {
        let _ = writeln!(w, "- Compiler: {v}, release profile.");
    }
    if let Some(v) = first_line("git", &["rev-parse", "--short", "HEAD"]) {
        // tracked changes other than this file (which the shell has just
        // truncated when regenerating it)
        let dirty = first_line(
            "git",
            &[
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                ".",
                ":!docs/performance.md",
            ],
        )
        .is_some();
        let _ = writeln!(
            w,
            "- Source: commit `{v}`{}.",
            if dirty { " with local changes" } else { "" }
        );
    }
    let _ = writeln!(
        w,
        "- Method: medians. One dynamics evaluation: median over {FORWARD_SWEEPS} sweeps over the \
         chains of the median of 31 batches of at least 2 ms each. \
         Simulation: {SIM_RUNS} runs. Planner: 9 runs. `solve`: \
         {SOLVE_RUNS} runs of the release binary as a process.\n"
    );

    let _ = writeln!(w, "## Dynamics and simulation against chain size\n");
    let _ = writeln!(
        w,
        "Chains of `n` links cycling the default boom's sections (A, B, C, D, E, A, ..; \
         `benches/shared/chain.rs`, as `benches/dynamics.rs`), 2 or 4 modes per link; \
         DOF = `n (1 + modes)`. Every chain passes the boom-file validation (cylinders \
         monotonic and inside their stroke over every joint range).\n"
    );
    let _ = writeln!(
        w,
        "- *forward*: one `model::dynamics::forward` (M, h, gravity and elastic forces, \
         Cholesky solve) at the deflected, moving state of `benches/dynamics.rs`.\n\
         - *40 s sim*: `sim::coupled::simulate_plan` with the default settings (hydraulic \
         actuator, dynamic feed-forward, rtol {:e}, output every {} s) of a gentle \
         motion: {MOTION:.0} s quintic rest-to-rest blend of joint 1 from {A1_START:.2} to {A1_END:.2} rad \
         and of the last joint from 0 to {LAST_END} rad (the chain standing steep, so that \
         the holding torques stay small), then {:.0} s settle. *peak F/F_avail* is the \
         largest feed-forward cylinder force over the cylinder's available force along \
         the motion; above 1 no cylinder can hold the chain and it is not simulated.\n",
        SimSettings::default().integrator.rtol,
        SimSettings::default().dt_output,
        SPAN - MOTION
    );
    let _ = writeln!(
        w,
        "| links x modes | DOF | forward [us] | peak F/F_avail | 40 s sim [s] | steps | RHS evaluations | LU factorisations | per step [us] |"
    );
    let _ = writeln!(w, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        let sim = match &r.sim {
            Ok((t, st, ev, lu)) => {
                format!("{t:.3} | {st} | {ev} | {lu} | {:.1}", 1e6 * t / *st as f64)
            }
            Err(e) => format!("{e} | | | |"),
        };
        let _ = writeln!(
            w,
            "| {}x{} | {} | {:.2} | {:.2} | {sim} |",
            r.links,
            r.modes,
            r.ndof,
            1e6 * r.forward,
            r.ratio.peak.0
        );
    }
    let _ = writeln!(
        w,
        "\nGrowth exponents `p` of `time ~ DOF^p` (least-squares slope of ln time against ln DOF):\n"
    );
    let _ = writeln!(
        w,
        "| modes | forward (all chains) | 40 s sim (simulated chains) | sim per step |"
    );
    let _ = writeln!(w, "|---:|---:|---:|---:|");
    for &m in &MODES {
        let sel: Vec<&ChainRow> = rows.iter().filter(|r| r.modes == m).collect();
        let x: Vec<f64> = sel.iter().map(|r| r.ndof as f64).collect();
        let y: Vec<f64> = sel.iter().map(|r| r.forward).collect();
        let sims: Vec<(f64, f64, f64, usize)> = sel
            .iter()
            .filter_map(|r| {
                r.sim
                    .as_ref()
                    .ok()
                    .map(|(t, st, ..)| (r.ndof as f64, *t, t / *st as f64, r.links))
            })
            .collect();
        let sx: Vec<f64> = sims.iter().map(|s| s.0).collect();
        let st: Vec<f64> = sims.iter().map(|s| s.1).collect();
        let sp: Vec<f64> = sims.iter().map(|s| s.2).collect();
        let which: Vec<String> = sims.iter().map(|s| s.3.to_string()).collect();
        let _ = writeln!(
            w,
            "| {m} | {:.2} | {:.2} ({} links) | {:.2} |",
            exponent(&x, &y),
            exponent(&sx, &st),
            which.join(", "),
            exponent(&sx, &sp)
        );
    }
    let ros = SimSettings::default().integrator;
    let _ = writeln!(
        w,
        "\nThe step of these 40 s simulations is set by ROS34PW2's error estimate (`h_max` = {} s, \
         the output times filled by its dense output): the steps column is what the motion \
         and the settling need, and the cost of one step is the ROS34PW2 stages' right-hand \
         sides, a Jacobian every {} steps and after two rejections in a row (forward \
         differences in the mechanical states, the hydraulic columns from the per-cylinder \
         structure) and the LU factorisations of the `2 DOF + 3 n` state's iteration matrix.\n",
        ros.h_max, ros.jacobian_every
    );
    let skipped: Vec<&ChainRow> = rows.iter().filter(|r| r.sim.is_err()).collect();
    if !skipped.is_empty() {
        let _ = writeln!(
            w,
            "Long chains of these sections are not meaningful booms: sections, cylinders and \
             valves are sized for the 42 m boom, and cycling them puts the heavy A and B \
             sections on the slender E section 40 m up, so the standing chain bends far out \
             and its holding forces outgrow the cylinders. Their dynamics-evaluation times \
             above stand; their 40 s simulations are not meaningful and are not run:\n"
        );
        for r in &skipped {
            let ((q, j, t), (q0, j0)) = (r.ratio.peak, r.ratio.start);
            let _ = writeln!(
                w,
                "- {}x{}: feed-forward force {:.0} % of cylinder {j}'s available force at \
                 t = {t:.1} s; at the start pose {:.0} % (cylinder {j0}).",
                r.links,
                r.modes,
                100.0 * q,
                100.0 * q0
            );
        }
        let _ = writeln!(
            w,
            "\nWhen this generator was written (integrator rtol 1e-5 then), the 12-link chains were simulated regardless: \
             they collapsed (tip below the ground at 40 s) and took 45 s (2 modes) and 246 s \
             (4 modes) of wall time, the cost of a collapse, not of a boom simulation.\n"
        );
    }

    let _ = writeln!(w, "## Planner against the number of samples\n");
    let _ = writeln!(
        w,
        "`plan::ik::plan` on the default boom along the slab line of `benches/planner.rs` \
         (`benches/shared/slab.rs`: 4.5 m high, x from 32 m to 18 m, 14 m), the samples \
         evenly spaced, default planner settings of the boom file.\n"
    );
    let _ = writeln!(
        w,
        "| samples | flex [ms] | SQP iterations | per iteration [ms] | residual [m] | rigid [ms] | SQP iterations | per iteration [ms] |"
    );
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (n, f, r) in &planner {
        let _ = writeln!(
            w,
            "| {n} | {:.1} | {} | {:.1} | {:.1e} | {:.1} | {} | {:.1} |",
            1e3 * f.0,
            f.1,
            1e3 * f.0 / f.1.max(1) as f64,
            f.2,
            1e3 * r.0,
            r.1,
            1e3 * r.0 / r.1.max(1) as f64
        );
    }
    let x: Vec<f64> = planner.iter().map(|p| p.0 as f64).collect();
    let yf: Vec<f64> = planner.iter().map(|p| p.1.0).collect();
    let yr: Vec<f64> = planner.iter().map(|p| p.2.0).collect();
    let per = |v: &[PlannerRow], flex: bool| -> Vec<f64> {
        v.iter()
            .map(|p| {
                let q = if flex { p.1 } else { p.2 };
                q.0 / q.1.max(1) as f64
            })
            .collect()
    };
    let _ = writeln!(
        w,
        "\nGrowth exponents in the number of samples (least-squares slope of ln time against \
         ln samples): total time flex {:.2}, rigid {:.2}; time per SQP iteration flex {:.2}, \
         rigid {:.2}. The number of SQP iterations is not monotonic in the sample count, so \
         the per-iteration exponent is the cleaner measure of how one iteration scales.\n",
        exponent(&x, &yf),
        exponent(&x, &yr),
        exponent(&x, &per(&planner, true)),
        exponent(&x, &per(&planner, false))
    );

    let _ = writeln!(w, "## Targets\n");
    let _ = writeln!(w, "| quantity | target | measured | |");
    let _ = writeln!(w, "|---|---:|---:|---|");
    let d5 = rows
        .iter()
        .find(|r| r.links == 5 && r.modes == 2)
        .expect("5x2 row");
    let _ = writeln!(
        w,
        "| one dynamics evaluation, 5 links x 2 modes | <= 5 us | {:.2} us | {} |",
        1e6 * d5.forward,
        yes(d5.forward <= 5e-6)
    );
    let _ = writeln!(
        w,
        "| one dynamics evaluation, 10 links x 4 modes | (reported) | {:.2} us | |",
        1e6 * fwd_10x4
    );
    let p500 = planner.iter().find(|p| p.0 == 500).expect("500 samples");
    let _ = writeln!(
        w,
        "| planner (flex), 500 samples, slab line | <= 50 ms | {:.1} ms | {} |",
        1e3 * p500.1.0,
        yes(p500.1.0 <= 0.05)
    );
    let _ = writeln!(
        w,
        "| time law `optimal`, 500 grid points (`benches/timing.rs`) | <= 2 ms | {:.2} ms | {} |",
        1e3 * law,
        yes(law <= 2e-3)
    );
    if let Ok((t, ..)) = &d5.sim {
        let _ = writeln!(
            w,
            "| 40 s hydraulic simulation, default boom, gentle motion (table above) | <= 0.1 s | {t:.3} s | {} |",
            yes(*t <= 0.1)
        );
    }
    let _ = writeln!(
        w,
        "| 40 s hydraulic simulation, default boom holding still at {A1_START:.2} rad | <= 0.1 s | {:.3} s ({} steps) | {} |",
        hold.0,
        hold.1,
        yes(hold.0 <= 0.1)
    );
    match &solve {
        Ok((t, [pl, ti, si], simulated, motion)) => {
            let per40 = si * SPAN / simulated;
            let _ = writeln!(
                w,
                "| simulation inside `solve` of the slab pour ({simulated:.1} s: {motion:.1} s of motion and {:.1} s settle), scaled to 40 s | <= 0.1 s | {si:.3} s, {per40:.3} s per 40 s | {} |",
                simulated - motion,
                yes(per40 <= 0.1)
            );
            let _ = writeln!(
                w,
                "| `./target/release/boomplan solve problems/pump-42m5-slab/path.csv --out DIR`, end to end | <= 0.2 s | {t:.3} s (planner {:.0} ms, time law {:.0} ms, simulation {:.0} ms) | {} |",
                1e3 * pl,
                1e3 * ti,
                1e3 * si,
                yes(*t <= 0.2)
            );
            if let Some((m, sd)) = hyper {
                let _ = writeln!(
                    w,
                    "| the same under `hyperfine -N --warmup 1 --runs {SOLVE_RUNS}` | <= 0.2 s | median {m:.3} s (sigma {sd:.3} s) | {} |",
                    yes(m <= 0.2)
                );
            }
        }
        Err(e) => {
            let _ = writeln!(
                w,
                "| `boomplan solve` of the slab pour, end to end | <= 0.2 s | not measured: {e} | |"
            );
        }
    }
    free_swing_section(w);
    let _ = writeln!(
        w,
        "\nWhole generation: {:.0} s of wall time.",
        t_all.elapsed().as_secs_f64()
    );
    print!("{md}");
}

/// The free swing of `problems/paper-2arm` with four modes a link (10
/// coordinates), 1.5 s from rest at `(1.48, -0.43)`, output every 5 ms, per
/// integrator and tolerance: cost and the largest tip distance from DOP853 at
/// `rtol = 1e-12`.
fn free_swing_section(w: &mut String) {
    let text = include_str!("../problems/paper-2arm/boom.toml");
    let mut spec: boomplan::config::BoomSpec = toml::from_str(text).expect("paper-2arm");
    spec.links.iter_mut().for_each(|l| l.modes = 4);
    let alpha = [1.48, -0.43];
    let cases = [
        (Method::Dop853, 1e-12),
        (Method::Dop853, 1e-10),
        (Method::Ros2, 1e-4),
        (Method::Ros34pw2, 1e-3),
        (Method::Ros34pw2, 1e-4),
        (Method::Ros34pw2, 5e-5),
    ];
    let _ = writeln!(w, "\n## Free swing\n");
    let _ = writeln!(
        w,
        "`simulate --free` of `problems/paper-2arm` with four modes a link (10 coordinates), \
         1.5 s from rest at alpha = (1.48, -0.43) rad, output every 5 ms; `atol = rtol / 100`. \
         *tip error*: the largest tip distance from DOP853 at `rtol = 1e-12`. Wall time: median \
         of {SIM_RUNS} runs in process. The default is ROS34PW2 at the boom file's `rtol` (1e-4).\n"
    );
    for undamped in [false, true] {
        let mut sp = spec.clone();
        if undamped {
            sp.links.iter_mut().for_each(|l| l.damping_ratio = 0.0);
        }
        let model = Model::new(&sp).expect("2x4 chain");
        let _ = writeln!(
            w,
            "{}:\n\n| integrator | rtol | steps | evaluations | Jacobians | factorisations | wall [ms] | tip error [mm] | energy drift / (m g l) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|",
            if undamped {
                "Undamped (`--undamped`)"
            } else {
                "With the file's structural damping"
            }
        );
        let mut reference: Option<Vec<[f64; 2]>> = None;
        for (m, rtol) in cases {
            let s = IntegratorSettings {
                rtol,
                atol: rtol * 1e-2,
                ..IntegratorSettings::default()
            };
            let (t, r) = repeat(SIM_RUNS, || {
                free_swing_with(&model, &alpha, 1.5, 0.005, integrator(m, s).as_mut())
                    .expect("free swing")
            });
            let tips: Vec<[f64; 2]> = r
                .traj
                .y
                .iter()
                .map(|y| boomplan::model::kinematics::tip(&model, &y[..model.ndof]))
                .collect();
            let err = reference.as_ref().map_or(0.0, |rf| {
                rf.iter()
                    .zip(&tips)
                    .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
                    .fold(0.0, f64::max)
            });
            if reference.is_none() {
                reference = Some(tips);
            }
            let st = r.traj.stats;
            let _ = writeln!(
                w,
                "| {} | {rtol:e} | {} | {} | {} | {} | {:.1} | {:.4} | {:.1e} |",
                m.name(),
                st.steps,
                st.evaluations,
                st.jacobians,
                st.factorisations,
                1e3 * t,
                1e3 * err,
                r.relative_drift
            );
        }
        let _ = writeln!(w);
    }
}
