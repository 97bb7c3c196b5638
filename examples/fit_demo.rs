//! Calibration from synthetic measured runs: a boom with known "true"
//! parameters (EI -15 % on two links, damping x2, bulk modulus -30 %, valve
//! flow +10 % against the file) is replayed through smooth spool pulses,
//! noise is added (0.5 mrad angles, 2 bar pressures, 5 mm tip), and `fit`
//! recovers the parameters from the file's values.
//!
//!     cargo run --release --example fit_demo -- [BOOM.toml|default] [DURATION_S] [--write DIR]
//!         [--rtol R | --step H] [--study]
//!
//! `--rtol R` fits with adaptive steps at `R` (default 1e-6), `--step H`
//! with fixed steps of `H` s. `--study` prints, for
//! the noise-free first run at the true parameters, the weighted norm of
//! the integration error (against adaptive steps at 1e-8) and the time of
//! one simulation per integration setting, and stops.
//!
//! With `default` the embedded default (5 sections, 42 m) is used; the
//! target is a five-parameter fit of a 30 s run in under 30 s wall.
//! `--write DIR` writes the two runs as log.csv files (rounded to sensor
//! resolution), e.g. the sample logs of problems/paper-2arm/fit/.

use boomplan::config::{BoomSpec, default_boom, load_boom};
use boomplan::fit::log::{Run, SignalKind, TimeRun};
use boomplan::fit::params::{apply, parse_params};
use boomplan::fit::replay::Stepping;
use boomplan::fit::synth::{pulse_commands, synthesize};
use boomplan::fit::{FitOptions, fit};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn noisy(mut run: TimeRun, seed: u64) -> TimeRun {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    for s in &mut run.signals {
        let sigma = match s.kind {
            SignalKind::Alpha => 5e-4,
            SignalKind::PressureA | SignalKind::PressureB => 2.0,
            SignalKind::TipX | SignalKind::TipY => 5e-3,
            SignalKind::Stroke => 5e-4,
        };
        let d = Normal::new(0.0, sigma).unwrap();
        // rounded to a sensor's resolution (sigma / 50): smaller files
        let q = sigma / 50.0;
        s.values
            .iter_mut()
            .for_each(|v| *v = ((*v + d.sample(&mut rng)) / q).round() * q);
    }
    run.with_start_pose()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|k| args.get(k + 1).cloned())
    };
    let write = opt("--write");
    let stepping = match (opt("--rtol"), opt("--step")) {
        (Some(r), _) => Stepping::Adaptive(r.parse().expect("--rtol")),
        (None, Some(h)) => Stepping::Fixed(h.parse().expect("--step")),
        _ => FitOptions::default().stepping,
    };
    let study = args.iter().any(|a| a == "--study");
    let with_value = ["--write", "--rtol", "--step"];
    let pos: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(k, a)| {
            !a.starts_with("--") && (*k == 0 || !with_value.contains(&args[k - 1].as_str()))
        })
        .map(|(_, a)| a)
        .collect();
    let spec: BoomSpec = match pos.first().filter(|p| p.as_str() != "default") {
        Some(p) => load_boom(std::path::Path::new(p)).expect("boom file"),
        None => default_boom(),
    };
    let duration: f64 = pos.get(1).map_or(30.0, |d| d.parse().expect("duration"));
    let n = spec.links.len();
    let names = format!("ei.{},ei.{},damping,bulk_modulus,valve_flow", n - 1, n);
    let params = parse_params(&names, &spec).expect("params");
    let truth_theta = [
        0.85f64.ln(),
        0.85f64.ln(),
        2f64.ln(),
        0.7f64.ln(),
        1.1f64.ln(),
    ];
    let truth = apply(&spec, &params, &truth_theta);
    let has_cyl: Vec<bool> = spec.links.iter().map(|l| l.cylinder.is_some()).collect();
    let alpha0 = spec.planner.alpha_start.clone().unwrap_or_else(|| {
        spec.links
            .iter()
            .map(|l| l.joint_range().map_or(0.0, |r| 0.5 * (r[0] + r[1])))
            .collect()
    });
    let dt = 0.01;
    let t0 = std::time::Instant::now();
    let mk = |amp: f64, shift: f64, seed: u64, name: &str| {
        let (t, u) = pulse_commands(&has_cyl, duration, dt, amp, shift);
        let mut r = noisy(
            synthesize(&truth, &alpha0, t, u, Some(1e-6)).expect("synthesize"),
            seed,
        );
        r.file = name.to_string();
        r
    };
    let run1 = mk(0.5, 0.0, 1, "run1.csv");
    let run2 = mk(-0.4, 1.0, 2, "run2.csv");
    eprintln!("synthetic runs: {:.2} s", t0.elapsed().as_secs_f64());
    if let Some(dir) = &write {
        std::fs::create_dir_all(dir).expect("folder");
        for r in [&run1, &run2] {
            let csv = r.to_table(&has_cyl).to_csv().expect("csv");
            std::fs::write(std::path::Path::new(dir).join(&r.file), csv).expect("write");
        }
    }
    if study {
        integration_study(&truth, &has_cyl, &alpha0, duration, dt);
        return;
    }
    let runs = vec![Run::Time(run1)];
    let cpu0 = cpu_seconds();
    let o = fit(
        &spec,
        &params,
        &runs,
        &FitOptions {
            stepping,
            ..FitOptions::default()
        },
    )
    .expect("fit");
    println!(
        "{} parameters, {duration} s run, {}: {} iterations, {} simulations, {:?} \
         (finer integration would shift a parameter by {:?} std errors), {:.2} s wall, \
         {:.2} s CPU",
        params.len(),
        o.status.name(),
        o.iterations,
        o.simulations,
        o.stepping,
        o.step_shift,
        o.wall_time_s,
        cpu_seconds() - cpu0
    );
    println!("| parameter | file | true | fitted | std error | error | error / std error |");
    println!("|---|---|---|---|---|---|---|");
    for (k, p) in params.iter().enumerate() {
        let (f, tr, v) = (
            p.value(&spec, 0.0),
            p.value(&spec, truth_theta[k]),
            o.value(&spec, k),
        );
        let se = o.std_error(&spec, k).unwrap_or(f64::NAN);
        println!(
            "| {} | {f:.4e} | {tr:.4e} | {v:.4e} | {se:.2e} | {:+.2} % | {:.2} |",
            p.name,
            100.0 * (v / tr - 1.0),
            (v - tr) / se
        );
    }
    let cal = o.calibrated(&spec);
    let run2 = Run::Time(mk(-0.4, 1.0, 2, "run2.csv"));
    let pred =
        boomplan::fit::simulate_runs(&cal, std::slice::from_ref(&run2), Stepping::Adaptive(1e-6))
            .expect("predict");
    if let (Run::Time(r2), boomplan::fit::RunOutput::Time(v)) = (&run2, &pred[0]) {
        for (s, v) in r2.signals.iter().zip(v) {
            let rms = (s
                .values
                .iter()
                .zip(v)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / v.len() as f64)
                .sqrt();
            println!("second run {}: RMS {rms:.4e} {}", s.name, s.kind.unit());
        }
    }
}

/// CPU seconds (user + system) of this process so far, from
/// /proc/self/stat (0 where unavailable).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// The integration error of one noise-free run at the true parameters,
/// weighted by the noise levels, per integration setting.
fn integration_study(truth: &BoomSpec, has_cyl: &[bool], alpha0: &[f64], duration: f64, dt: f64) {
    let (t, u) = pulse_commands(has_cyl, duration, dt, 0.5, 0.0);
    let reference = synthesize(truth, alpha0, t, u, Some(1e-8)).expect("reference");
    let runs = vec![Run::Time(reference.clone())];
    let sigma = |k: SignalKind| match k {
        SignalKind::Alpha | SignalKind::Stroke => 5e-4,
        SignalKind::PressureA | SignalKind::PressureB => 2.0,
        SignalKind::TipX | SignalKind::TipY => 5e-3,
    };
    println!("| integration | one simulation, s wall | weighted error norm |");
    println!("|---|---|---|");
    let mut settings = vec![Stepping::Adaptive(1e-4), Stepping::Adaptive(1e-6)];
    settings.extend((0..8).map(|k| Stepping::Fixed(0.01 / f64::from(1u32 << k))));
    for s in settings {
        let t0 = std::time::Instant::now();
        let out = boomplan::fit::simulate_runs(truth, &runs, s);
        let wall = t0.elapsed().as_secs_f64();
        let norm = match out.as_deref() {
            Ok([boomplan::fit::RunOutput::Time(v)]) => reference
                .signals
                .iter()
                .zip(v)
                .map(|(sg, x)| {
                    sg.values
                        .iter()
                        .zip(x)
                        .map(|(a, b)| ((a - b) / sigma(sg.kind)).powi(2))
                        .sum::<f64>()
                })
                .sum::<f64>()
                .sqrt(),
            _ => f64::NAN,
        };
        println!("| {s:?} | {wall:.3} | {norm:.3e} |");
    }
}
