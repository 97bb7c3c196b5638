//! `boomplan fit` on synthetic measured runs of the paper's two-arm boom
//! (problems/paper-2arm/boom.toml): data made by the model with perturbed
//! parameters plus noise, fitted back from the file's values through the
//! real binary.

mod common;
use common::{bin, json, replay};

use std::path::{Path, PathBuf};
use std::process::Command;

use boomplan::config::{BoomSpec, load_boom};
use boomplan::fit::log::{SignalKind, TimeRun};
use boomplan::fit::params::{apply, parse_params};
use boomplan::fit::synth::{pulse_commands, synthesize};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn boom_path() -> PathBuf {
    common::problem_boom("paper-2arm")
}

/// Noise of the issue: 0.5 mrad angles, 2 bar pressures, 5 mm tip.
fn sigma(kind: SignalKind) -> f64 {
    match kind {
        SignalKind::Alpha | SignalKind::Stroke => 5e-4,
        SignalKind::PressureA | SignalKind::PressureB => 2.0,
        SignalKind::TipX | SignalKind::TipY => 5e-3,
    }
}

/// [`sigma`] of the signal named `name` (`alpha_i`, `p_a_i` / `p_b_i`,
/// `tip_x` / `tip_y`).
fn sigma_of(name: &str) -> f64 {
    if name.starts_with("alpha") {
        sigma(SignalKind::Alpha)
    } else if name.starts_with('p') {
        sigma(SignalKind::PressureA)
    } else {
        sigma(SignalKind::TipX)
    }
}

fn add_noise(run: &mut TimeRun, seed: u64) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    for s in &mut run.signals {
        let d = Normal::new(0.0, sigma(s.kind)).unwrap();
        s.values.iter_mut().for_each(|v| *v += d.sample(&mut rng));
    }
}

/// A noisy run of `truth` written to `dir/name`.
fn write_run(truth: &BoomSpec, dir: &Path, name: &str, dur: f64, amp: f64, shift: f64, seed: u64) {
    let has: Vec<bool> = truth.links.iter().map(|l| l.cylinder.is_some()).collect();
    let (t, u) = pulse_commands(&has, dur, 0.01, amp, shift);
    let alpha0 = truth.planner.alpha_start.clone().unwrap();
    let mut run = synthesize(truth, &alpha0, t, u, Some(1e-6)).unwrap();
    add_noise(&mut run, seed);
    std::fs::write(dir.join(name), run.to_table(&has).to_csv().unwrap()).unwrap();
}

#[test]
fn recovers_perturbed_parameters_and_predicts_a_second_run() {
    let dir = tempfile::tempdir().unwrap();
    let spec = load_boom(&boom_path()).unwrap();
    let params = parse_params("ei.1,ei.2,damping,bulk_modulus,valve_flow", &spec).unwrap();
    // EI -15 % on both links, damping x2, bulk modulus -30 %, valve flow +10 %
    let truth_theta = [
        0.85f64.ln(),
        0.85f64.ln(),
        2f64.ln(),
        0.7f64.ln(),
        1.1f64.ln(),
    ];
    let truth = apply(&spec, &params, &truth_theta);
    write_run(&truth, dir.path(), "run1.csv", 6.0, 0.9, 0.0, 1);
    write_run(&truth, dir.path(), "run2.csv", 6.0, -0.9, 1.0, 2);
    write_run(&truth, dir.path(), "run3.csv", 6.0, 0.4, 0.5, 3);
    let out = dir.path().join("fit");
    let o = Command::new(bin())
        .arg("fit")
        .arg("--boom")
        .arg(boom_path())
        .arg(dir.path().join("run1.csv"))
        .arg(dir.path().join("run2.csv"))
        .args(["--params", "ei.1,ei.2,damping,bulk_modulus,valve_flow"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&out.join("fit.json"));
    assert_eq!(j["status"], "converged", "{j:#}");
    let cost_after = j["cost_after"].as_f64().unwrap();
    assert!(cost_after < j["cost_before"].as_f64().unwrap());
    let mut identified = Vec::new();
    for (k, p) in params.iter().enumerate() {
        let e = &j["parameters"][&p.name];
        let v = e["value"].as_f64().unwrap();
        let se = e["std_error"].as_f64().unwrap();
        let tr = p.value(&spec, truth_theta[k]);
        let tol = if p.name == "damping" { 0.20 } else { 0.03 };
        assert!(
            (v - tr).abs() <= 3.0 * se,
            "{}: fitted {v}, true {tr}, std error {se}",
            p.name
        );
        // identified to the tolerance: three standard errors within it
        // (the 4 m arm's EI, ei.2, comes out at 2-4 % from these runs)
        if 3.0 * se <= tol * tr {
            identified.push(p.name.clone());
            assert!(
                (v / tr - 1.0).abs() <= tol,
                "{}: fitted {v}, true {tr}, std error {se} (more than {tol} off)",
                p.name
            );
        }
    }
    for must in ["ei.1", "damping", "bulk_modulus", "valve_flow"] {
        assert!(
            identified.iter().any(|n| n == must),
            "{must} not identified: {j:#}"
        );
    }
    // the estimated noise levels are close to the true ones
    for s in j["signals"].as_array().unwrap() {
        let name = s["signal"].as_str().unwrap();
        let want = sigma_of(name);
        let got = s["noise"].as_f64().unwrap();
        assert!(
            (got / want - 1.0).abs() < 0.1,
            "{name}: noise {got} vs {want}"
        );
    }
    // the calibrated boom.toml loads, keeps the file's comments, and
    // predicts a third run (not fitted) within the noise
    let cal = std::fs::read_to_string(out.join("boom.toml")).unwrap();
    assert!(cal.contains("[paper, l_1]"), "comments kept");
    assert!(cal.contains("fit `bulk_modulus`"), "{cal}");
    let rep = dir.path().join("replay");
    let o = replay(&out.join("boom.toml"), &dir.path().join("run3.csv"), &rep);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = json(&rep.join("report.json"));
    let rms = r["simulated_minus_recorded"].as_object().unwrap();
    assert!(rms.len() >= 8);
    for (name, v) in rms {
        let want = sigma_of(name);
        let got = v["rms"].as_f64().unwrap();
        assert!(
            got < 1.1 * want,
            "{name}: prediction RMS {got} vs noise {want}"
        );
    }
    // and the file's values do not (the test can fail)
    let o = replay(
        &boom_path(),
        &dir.path().join("run3.csv"),
        &dir.path().join("replay0"),
    );
    assert!(o.status.success());
    let r0 = json(&dir.path().join("replay0/report.json"));
    let p0 = r0["simulated_minus_recorded"]["p_a_1"]["rms"]
        .as_f64()
        .unwrap();
    assert!(p0 > 2.0 * 2.0, "uncalibrated p_a_1 RMS {p0}");
}

#[test]
fn one_frequency_cannot_separate_two_stiffnesses() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("freq.csv");
    // one pose, one measured frequency (5 % above the file's model)
    let spec = load_boom(&boom_path()).unwrap();
    let model = boomplan::model::Model::new(&spec).unwrap();
    let act = boomplan::control::Actuators::from_spec(&spec).unwrap();
    let sim = boomplan::sim::coupled::SimSettings::from_spec(&spec);
    let rep = boomplan::report::pose::analyse(&model, &act, &sim, &[1.48, -0.43]).unwrap();
    let f1 = rep.frequencies_hz.hydraulic[0] * 1.05;
    std::fs::write(&f, format!("alpha_1,alpha_2,f1\n1.48,-0.43,{f1}\n")).unwrap();
    let out = dir.path().join("fit");
    let o = Command::new(bin())
        .arg("fit")
        .arg("--boom")
        .arg(boom_path())
        .arg(&f)
        .args(["--params", "ei.1,ei.2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&out.join("fit.json"));
    assert_eq!(j["status"], "ill_conditioned", "{j:#}");
    let und = j["undetermined"].as_array().unwrap();
    assert_eq!(und.len(), 1, "{und:?}");
    let text = und[0].as_str().unwrap();
    assert!(text.contains("ei.1") && text.contains("ei.2"), "{text}");
    // the one frequency itself is matched
    assert!(j["rms"]["f1"]["after"].as_f64().unwrap() < 1e-3 * f1);
    // the same data fitted for one scale of both links is determined
    let o = Command::new(bin())
        .arg("fit")
        .arg("--boom")
        .arg(boom_path())
        .arg(&f)
        .args(["--params", "ei", "--out"])
        .arg(dir.path().join("fit1"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&dir.path().join("fit1/fit.json"));
    assert_eq!(j["status"], "converged", "{j:#}");
    let v = j["parameters"]["ei"]["value"].as_f64().unwrap();
    // f ~ sqrt(EI): a 5 % higher frequency needs ~10 % more stiffness
    assert!((v - 1.1025).abs() < 0.02, "ei factor {v}");
}

#[test]
fn bad_fit_inputs_are_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.csv");
    std::fs::write(
        &log,
        "t,alpha_1,alpha_2\n0,1.48,-0.43\n0.1,1.48,-0.43\n0.2,1.48,-0.43\n",
    )
    .unwrap();
    for (params, file, needle) in [
        ("ei.1", &log, "u_1"),
        ("stiffness", &log, "stiffness"),
        ("ei.3", &log, "ei.3"),
    ] {
        let o = Command::new(bin())
            .arg("fit")
            .arg("--boom")
            .arg(boom_path())
            .arg(file)
            .args(["--params", params, "--out"])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{params}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{params}: {err}");
        assert!(!dir.path().join("out/fit.json").exists());
    }
}

/// A plan of the two-arm boom from its start pose: both joints move by a
/// quintic smoothstep over `move_s` s and stop, sampled every 10 ms
/// (`t, alpha_1, alpha_2`, as plan.csv).
fn write_plan(path: &Path, alpha0: &[f64], delta: &[f64], move_s: f64) {
    let mut csv = String::from("t,alpha_1,alpha_2\n");
    let rows = (move_s / 0.01).round() as usize;
    for k in 0..=rows {
        let t = k as f64 * 0.01;
        let s = t / move_s;
        let w = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        csv.push_str(&format!(
            "{t},{},{}\n",
            alpha0[0] + delta[0] * w,
            alpha0[1] + delta[1] * w
        ));
    }
    std::fs::write(path, csv).unwrap();
}

#[test]
fn closed_loop_run_from_a_plan_is_fitted_back() {
    let dir = tempfile::tempdir().unwrap();
    let spec = load_boom(&boom_path()).unwrap();
    let names = "ei.1,ei.2,damping,bulk_modulus";
    let params = parse_params(names, &spec).unwrap();
    // EI -15 % on both links, damping x2, bulk modulus -30 %
    let truth_theta = [0.85f64.ln(), 0.85f64.ln(), 2f64.ln(), 0.7f64.ln()];
    let truth = apply(&spec, &params, &truth_theta);
    let alpha0 = truth.planner.alpha_start.clone().unwrap();
    let plan = dir.path().join("plan.csv");
    write_plan(&plan, &alpha0, &[0.25, -0.3], 2.0);
    // the measured run: 5 s (the move and 3 s of ringing) under the
    // controller, as `simulate --plan` runs it with the true boom, noisy
    let samples = boomplan::sim::trajectory::read_plan(&plan, 2).unwrap();
    let t: Vec<f64> = (0..=500).map(|k| k as f64 * 0.01).collect();
    let mut run = boomplan::fit::synth::synthesize_plan(&truth, samples, t, Some(1e-7)).unwrap();
    add_noise(&mut run, 7);
    let has: Vec<bool> = truth.links.iter().map(|l| l.cylinder.is_some()).collect();
    let csv = run.to_table(&has).to_csv().unwrap();
    let text = String::from_utf8_lossy(&csv).to_string();
    assert!(
        !text.lines().next().unwrap().contains("u_1"),
        "no spool column"
    );
    let log = dir.path().join("log.csv");
    std::fs::write(&log, &csv).unwrap();
    let fit = |extra: &[&str], out: &Path| {
        Command::new(bin())
            .arg("fit")
            .arg("--boom")
            .arg(boom_path())
            .args(extra)
            .arg(&log)
            .args(["--params", names])
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    // without its plan the log cannot be replayed (no u_i)
    let o = fit(&[], &dir.path().join("no_plan"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plan"));
    let out = dir.path().join("fit");
    let plan_arg = plan.to_str().unwrap();
    let o = fit(&["--plan", plan_arg], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    let j = json(&out.join("fit.json"));
    assert_eq!(j["status"], "converged", "{said}\n{j:#}");
    assert!(j["cost_after"].as_f64().unwrap() < 0.1 * j["cost_before"].as_f64().unwrap());
    for (k, p) in params.iter().enumerate() {
        let e = &j["parameters"][&p.name];
        let v = e["value"].as_f64().unwrap();
        let se = e["std_error"].as_f64().unwrap();
        let tr = p.value(&spec, truth_theta[k]);
        let file = p.value(&spec, 0.0);
        assert!(
            (v - tr).abs() <= 2.0 * se,
            "{}: fitted {v}, true {tr}, std error {se}\n{said}",
            p.name
        );
        // the data moved it: the file's value is far outside its error
        assert!(
            (file - tr).abs() > 10.0 * se,
            "{}: file {file}, true {tr}, std error {se}",
            p.name
        );
    }
    // a plan for each time log, no more
    let o = fit(
        &["--plan", plan_arg, "--plan", plan_arg],
        &dir.path().join("two"),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("one plan per time log"));
}
