//! The seed paper's example (problems/paper-2arm, seed actuator): the
//! flexible model's tip track shows a repeating fluctuation at the first
//! natural frequency that the rigid model (`modes = 0`) of the same plan
//! lacks.
//!
//! Run with `cargo test --release -- --nocapture` to see the measured values.

mod common;
use common::trajectory_from_plan_table;

use std::path::Path;

use boomplan::config::{StartDeflection, load_boom};
use boomplan::control::Actuators;
use boomplan::model::Model;
use boomplan::pipeline::{SolveOptions, solve};
use boomplan::report::pose::analyse;
use boomplan::sim::coupled::{SimSettings, simulate_plan};

/// Least-squares straight line removed from `x` (samples at `t`).
fn detrend(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = t.len() as f64;
    let (mt, mx) = (t.iter().sum::<f64>() / n, x.iter().sum::<f64>() / n);
    let sxx: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    let sxy: f64 = t.iter().zip(x).map(|(a, b)| (a - mt) * (b - mx)).sum();
    let k = sxy / sxx;
    t.iter()
        .zip(x)
        .map(|(a, b)| b - mx - k * (a - mt))
        .collect()
}

/// Amplitude spectrum of `x` (uniform step `dt`) with a Hann window: plain
/// DFT at frequency `f` (Hz), `|sum w_k x_k e^{-2 pi i f t_k}| / sum w_k * 2`
/// (the amplitude of a sinusoid at `f`).
fn hann_amplitude(x: &[f64], dt: f64, f: f64) -> f64 {
    let n = x.len();
    let (mut re, mut im, mut sw) = (0.0, 0.0, 0.0);
    for (k, v) in x.iter().enumerate() {
        let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / (n - 1) as f64).cos();
        let ph = 2.0 * std::f64::consts::PI * f * k as f64 * dt;
        re += w * v * ph.cos();
        im -= w * v * ph.sin();
        sw += w;
    }
    2.0 * re.hypot(im) / sw
}

/// Tip deviation (simulated minus planned, both components) of a run, and
/// its detrended spectrum's peak over `[f_lo, f_hi]` (0.01 Hz grid) plus its
/// amplitude at `f_ref`.
struct Spectrum {
    peak_hz: f64,
    peak_m: f64,
    at_ref_m: f64,
}

fn spectrum(t: &[f64], dev: &[[f64; 2]], f_lo: f64, f_hi: f64, f_ref: f64) -> Spectrum {
    let dt = t[1] - t[0];
    let comps: Vec<Vec<f64>> = (0..2)
        .map(|c| detrend(t, &dev.iter().map(|d| d[c]).collect::<Vec<_>>()))
        .collect();
    let amp = |f: f64| -> f64 {
        comps
            .iter()
            .map(|x| hann_amplitude(x, dt, f).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut best = (f_lo, 0.0);
    let mut f = f_lo;
    while f <= f_hi {
        let a = amp(f);
        if a > best.1 {
            best = (f, a);
        }
        f += 0.01;
    }
    Spectrum {
        peak_hz: best.0,
        peak_m: best.1,
        at_ref_m: amp(f_ref),
    }
}

/// problems/paper-2arm with its own settings (seed actuator with the
/// paper's cylinder spring `k y` of eq. 12, `seed_spring = true`; static
/// feed-forward, 5 s fixed law, 5 s settle, 5 ms output), simulated from the
/// paper's initial condition: the angles 1.48 / 1.05 rad at rest, nothing
/// said of the deflection, so the arms start straight (`start =
/// "straight"`); then the same plan (rebuilt from the pipeline's
/// `plan.csv`) simulated with every link's `modes = 0`. The tip deviation
/// of each run (simulated minus planned tip, x and y, a least-squares line
/// removed, Hann window) is transformed over 1-5 Hz (below 1 Hz the
/// tracking of the 5 s motion dominates both runs alike).
///
/// Which natural frequency applies: the cylinder spring is the oil column
/// (`r^2 k_oil`, some 40 MN m/rad on joint 1, against the PD loop's
/// `|r| k_p` = 107 kN m/rad), so the joints are held as by closed valves and
/// `pose`'s `hydraulic` frequency is the one to look for (1.60 Hz at the
/// start pose, 1.71 Hz at the end, where the settle window rings). The
/// straight arms sag under gravity (31 mm at the start pose) and ring at
/// that mode with 2 % damping through the motion and the settle window: the
/// paper's "repeating fluctuation in the horizontal and vertical
/// displacement" (its Fig. 4). The rigid model has no such mode.
///
/// Asserted: the flexible run's spectral peak lies within 15 % of that
/// frequency, and there its amplitude is at least 10 times the rigid run's
/// (measured: peak 1.70 Hz, +6 %, 20 mm; at 1.60 Hz 10 mm against 9 um,
/// ratio about 1000).
///
/// Without the spring (model.md 7's seed law) the test cannot pass: the
/// PD joints are soft (rigid-body modes at 0.1 and 0.86 Hz), the bending
/// mode with free joints sits at 18 Hz, where the joint dampers `|r| k_d`
/// remove the straight start's drop within some 50 ms, and the smooth 5 s
/// law excites nothing at 1-5 Hz (flexible and rigid spectra alike, ratio
/// 1.0-1.1, also with the time-optimal law). With the hydraulic actuator
/// and the time-optimal law the flexible run peaks at 1.72 Hz with 12 mm,
/// 3.9 times the rigid run's tracking error there.
#[test]
fn flexible_tip_fluctuates_at_the_first_mode_rigid_does_not() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/paper-2arm");
    let spec = load_boom(&dir.join("boom.toml")).unwrap();
    let o = SolveOptions::from_spec(&spec);
    let out = solve(&spec, "boom.toml", &dir.join("path.csv"), &o).unwrap();
    let model = Model::new(&spec).unwrap();
    let act = Actuators::from_spec(&spec).unwrap();
    let tr = trajectory_from_plan_table(&out.plan_table, model.n);
    let rep = analyse(&model, &act, &SimSettings::from_spec(&spec), &tr.alpha[0]).unwrap();
    let f_locked = rep.frequencies_hz.hydraulic[0];
    // PD-sprung modes: joint stiffness |r| k_p, for comparison only
    let pd_k: Vec<f64> = spec
        .links
        .iter()
        .zip(&rep.cylinders)
        .map(|(l, c)| c.moment_arm_m.abs() * l.control.unwrap().kp)
        .collect();
    let f_pd = {
        use boomplan::model::modal::{JointCondition, frequencies};
        use boomplan::model::statics::equilibrium;
        let mut ws = boomplan::model::Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &tr.alpha[0]).unwrap();
        frequencies(&model, &mut ws, &st, &JointCondition::Hydraulic(pd_k))
    };
    // flexible run: the paper's initial condition (angles given, velocities
    // zero, nothing said of the deflection: the arms start straight)
    let s = SimSettings {
        actuator: o.actuator,
        feedforward: o.feedforward,
        dt_output: o.dt,
        settle: o.settle,
        start: StartDeflection::Straight,
        ..SimSettings::from_spec(&spec)
    };
    let fr = simulate_plan(&model, &act, &tr, &s).unwrap();
    let t: Vec<f64> = fr.samples.iter().map(|x| x.t).collect();
    let dev_flex: Vec<[f64; 2]> = fr
        .samples
        .iter()
        .map(|x| [x.tip[0] - x.plan_tip[0], x.tip[1] - x.plan_tip[1]])
        .collect();
    // rigid run of the same plan
    let mut rspec = spec.clone();
    for l in &mut rspec.links {
        l.modes = 0;
    }
    let rigid = Model::new(&rspec).unwrap();
    let rr = simulate_plan(&rigid, &act, &tr, &s).unwrap();
    assert_eq!(rr.samples.len(), t.len());
    let dev_rigid: Vec<[f64; 2]> = rr
        .samples
        .iter()
        .map(|x| [x.tip[0] - x.plan_tip[0], x.tip[1] - x.plan_tip[1]])
        .collect();
    let sf = spectrum(&t, &dev_flex, 1.0, 5.0, f_locked);
    let sr = spectrum(&t, &dev_rigid, 1.0, 5.0, f_locked);
    eprintln!(
        "paper-2arm: hydraulic f1 {f_locked:.3} Hz, free {:?} Hz, PD-sprung {:?} Hz; flexible peak {:.2} Hz ({:+.1} %), {:.3e} m; \
         at f1: flexible {:.3e} m, rigid {:.3e} m (ratio {:.1}); rigid peak {:.2} Hz {:.3e} m; tip error max flexible {:.3} m",
        rep.frequencies_hz.free.iter().take(2).collect::<Vec<_>>(),
        f_pd.iter()
            .take(4)
            .map(|v| (v * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>(),
        sf.peak_hz,
        100.0 * (sf.peak_hz / f_locked - 1.0),
        sf.peak_m,
        sf.at_ref_m,
        sr.at_ref_m,
        sf.at_ref_m / sr.at_ref_m,
        sr.peak_hz,
        sr.peak_m,
        out.tip_error.max_m
    );
    assert!(
        (sf.peak_hz / f_locked - 1.0).abs() < 0.15,
        "flexible peak {} Hz vs locked f1 {f_locked} Hz",
        sf.peak_hz
    );
    assert!(
        sf.at_ref_m >= 10.0 * sr.at_ref_m,
        "flexible {} m vs rigid {} m at f1",
        sf.at_ref_m,
        sr.at_ref_m
    );
}
