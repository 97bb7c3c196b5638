//! Force limits of the plan (model.md 7b, interface.md exit 3): a pose whose
//! holding force alone exceeds `limits.force_margin` is infeasible, and the
//! message names the sample, the cylinder and the ratio; with the margin
//! restored the same problem solves and every sampled force ratio of
//! `plan.csv` stays within it.

mod common;

use common::peak_force_ratio;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `problems/<problem>/boom.toml` with `force_margin` replaced and its
/// `[check]` table dropped (these runs use other settings than `check`).
fn boom_with_margin(problem: &str, margin: f64) -> String {
    common::boom_text_without_check(problem)
        .lines()
        .map(|l| {
            if l.starts_with("force_margin") {
                format!("force_margin = {margin}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect()
}

/// `solve --profile optimal --settle 0.5` of `problem` with `force_margin`
/// replaced, results in `dir/<problem>_<margin>`.
fn solve(dir: &Path, problem: &str, margin: f64) -> (std::process::Output, PathBuf) {
    let boom = dir.join(format!("{problem}_{margin}.toml"));
    std::fs::write(&boom, boom_with_margin(problem, margin)).unwrap();
    let out_dir = dir.join(format!("{problem}_{margin}"));
    let out = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", &format!("problems/{problem}/path.csv"), "--boom"])
        .arg(&boom)
        .args(["--profile", "optimal", "--settle", "0.5", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    (out, out_dir)
}

#[test]
fn holding_load_beyond_the_margin_is_infeasible_and_names_the_cylinder() {
    let tmp = tempfile::tempdir().unwrap();
    // the crane's holding load reaches about 36 % of cylinder 1's force
    let (out, out_dir) = solve(tmp.path(), "knuckle-crane-3", 0.30);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("holding cylinder 1") && err.contains("% of its available force"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(!out_dir.exists(), "no results on an infeasible plan");
}

#[test]
fn sampled_force_ratios_stay_within_the_margin() {
    let tmp = tempfile::tempdir().unwrap();
    let margin = 0.6;
    let (out, out_dir) = solve(tmp.path(), "knuckle-crane-3", margin);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let peak = peak_force_ratio(&out_dir.join("plan.csv"), 3);
    assert!(peak > 0.2, "the crane loads its cylinders ({peak})");
    assert!(
        peak <= margin * 1.001,
        "peak force ratio {peak} above {margin}"
    );
}

/// problems/paper-2arm solved with `force_margin` replaced: (motion
/// duration s, largest sampled |force_ratio| of plan.csv).
fn paper_duration_and_peak(dir: &Path, margin: f64) -> (f64, f64) {
    let (out, out_dir) = solve(dir, "paper-2arm", margin);
    assert_eq!(
        out.status.code(),
        Some(0),
        "margin {margin}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    let duration = report["timing"]["duration_s"].as_f64().unwrap();
    (duration, peak_force_ratio(&out_dir.join("plan.csv"), 2))
}

/// On the paper's two-arm boom the time-optimal law uses some 25 % of a
/// cylinder's force unconstrained (27 % before its stop was ramped; holding
/// alone about 15 %), so margins of 0.18-0.22 bind: every sampled ratio
/// stays within the margin (0.1 %), a tighter margin gives a longer motion
/// and a looser one a shorter, and the unconstrained law (margin 0.85) is
/// the shortest.
#[test]
fn binding_force_margin_lengthens_the_motion_when_tightened() {
    let tmp = tempfile::tempdir().unwrap();
    let margins = [0.18, 0.20, 0.22, 0.85];
    let runs: Vec<(f64, f64)> = margins
        .iter()
        .map(|&m| paper_duration_and_peak(tmp.path(), m))
        .collect();
    for (m, (t, peak)) in margins.iter().zip(&runs) {
        eprintln!("margin {m}: motion {t:.3} s, peak force ratio {peak:.4}");
        assert!(*peak <= m * 1.001, "margin {m}: peak {peak}");
    }
    // the three tight margins bind: the peak sits at the margin
    for (m, (_, peak)) in margins.iter().zip(&runs).take(3) {
        assert!(*peak >= m * 0.97, "margin {m} does not bind: peak {peak}");
    }
    for w in runs.windows(2) {
        assert!(
            w[0].0 > w[1].0 * 1.005,
            "tightening the margin must lengthen the motion: {runs:?}"
        );
    }
}
