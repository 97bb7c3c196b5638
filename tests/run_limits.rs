//! A simulated run judged against the boom's own limits (interface.md
//! `check`): whatever tolerances are given, a run whose tip leaves the plan
//! by more than 1 % of the reach fails with exit 1, the failure named in
//! `check.failures` and every result still written; a chamber at the vapour
//! floor for long is a warning whose time agrees with `sim.csv`; the energy
//! over the motion is reported.

mod common;

use std::path::Path;
use std::process::Command;

fn solve(dir: &Path, extra: &[&str], out: &str) -> (std::process::Output, serde_json::Value) {
    let boom = common::boom_without_check(dir, "pump-42m5-slab");
    let out_dir = dir.join(out);
    let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", "problems/pump-42m5-slab/path.csv", "--boom"])
        .arg(&boom)
        .args(extra)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    let rep = std::fs::read_to_string(out_dir.join("report.json")).unwrap();
    (o, serde_json::from_str(&rep).unwrap())
}

fn sim_columns(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let h = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    (h, rows)
}

#[test]
fn a_run_that_leaves_the_plan_fails_without_tolerances_and_keeps_its_results() {
    let tmp = tempfile::tempdir().unwrap();
    // static feed-forward on the 42 m boom: the tip falls metres behind
    let (o, rep) = solve(tmp.path(), &["--feedforward", "static"], "static");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let failures = rep["check"]["failures"].as_array().unwrap();
    assert_eq!(rep["check"]["passed"], false);
    assert!(
        failures
            .iter()
            .any(|f| f.as_str().unwrap().starts_with("tip error")
                && f.as_str().unwrap().contains("1 % of the reach (39.60 m)")),
        "{failures:?}"
    );
    for f in ["plan.csv", "sim.csv", "tip.svg", "error.svg"] {
        assert!(tmp.path().join("static").join(f).is_file(), "{f}");
    }
    // the failure agrees with sim.csv: its largest tip error is above 0.396 m
    let (h, rows) = sim_columns(&tmp.path().join("static/sim.csv"));
    let c = h.iter().position(|x| x == "tip_error").unwrap();
    let worst = rows.iter().map(|r| r[c]).fold(0.0, f64::max);
    assert!(worst > 0.396, "{worst}");
}

#[test]
fn a_tracked_run_passes_with_its_vapour_warning_and_energy() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, rep) = solve(tmp.path(), &[], "dynamic");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert_eq!(rep["check"]["passed"], true);
    // time below 0.5 bar per joint from sim.csv's pressures (bar): intervals
    // whose both ends are low, as the judge counts them
    let (h, rows) = sim_columns(&tmp.path().join("dynamic/sim.csv"));
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let warnings: Vec<&str> = rep["check"]["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let mut warned = 0;
    for i in 1..=5 {
        let (a, b) = (col(&format!("p_a_{i}")), col(&format!("p_b_{i}")));
        let low = |r: &Vec<f64>| r[a].min(r[b]) < 0.5;
        let secs: f64 = rows
            .windows(2)
            .filter(|w| low(&w[0]) && low(&w[1]))
            .map(|w| w[1][0] - w[0][0])
            .sum();
        let w = warnings.iter().find(|w| w.contains(&format!("link {i} ")));
        if secs > 0.5 {
            warned += 1;
            let w = w.unwrap_or_else(|| panic!("joint {i}: {secs} s low, no warning"));
            assert!(w.contains(&format!("{secs:.2} s")), "{w} vs {secs}");
        } else {
            assert!(w.is_none(), "{w:?} vs {secs} s");
        }
    }
    assert_eq!(warned, warnings.len());
    // energy over the motion: the pump delivers more than the cylinders take
    let (pump, cyl) = (
        rep["energy"]["pump_j"].as_f64().unwrap(),
        rep["energy"]["cylinders_j"].as_f64().unwrap(),
    );
    assert!(cyl > 0.0 && pump > cyl, "{pump} {cyl}");
    // the least clearance is the simulated one, next to the planned
    let (sim_c, plan_c) = (
        rep["limits"]["min_clearance_m"].as_f64().unwrap(),
        rep["limits"]["planned_min_clearance_m"].as_f64().unwrap(),
    );
    assert!(
        sim_c != plan_c && (sim_c - plan_c).abs() < 0.05,
        "{sim_c} {plan_c}"
    );
}
