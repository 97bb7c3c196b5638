//! Force limits of the plan (model.md 7b, interface.md exit 3): a pose whose
//! holding force alone exceeds `limits.force_margin` is infeasible, and the
//! message names the sample, the cylinder and the ratio; with the margin
//! restored the same problem solves and every sampled force ratio of
//! `plan.csv` stays within it.

use std::path::Path;
use std::process::Command;

/// The crane's boom file with `force_margin` replaced and its `[check]`
/// table dropped (these runs use other settings than `check`).
fn boom_with_margin(margin: f64) -> String {
    let text = std::fs::read_to_string("problems/knuckle-crane-3/boom.toml").unwrap();
    let body = text.split("\n[check]").next().unwrap();
    body.lines()
        .map(|l| {
            if l.starts_with("force_margin") {
                format!("force_margin = {margin}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn solve(dir: &Path, margin: f64) -> std::process::Output {
    let boom = dir.join(format!("boom_{margin}.toml"));
    std::fs::write(&boom, boom_with_margin(margin)).unwrap();
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", "problems/knuckle-crane-3/path.csv", "--boom"])
        .arg(&boom)
        .args(["--profile", "optimal", "--settle", "0.5", "--out"])
        .arg(dir.join(format!("out_{margin}")))
        .output()
        .unwrap()
}

#[test]
fn holding_load_beyond_the_margin_is_infeasible_and_names_the_cylinder() {
    let tmp = tempfile::tempdir().unwrap();
    // the crane's holding load reaches about 36 % of cylinder 1's force
    let out = solve(tmp.path(), 0.30);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("holding cylinder 1") && err.contains("% of its available force"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(
        !tmp.path().join("out_0.3").exists(),
        "no results on an infeasible plan"
    );
}

#[test]
fn sampled_force_ratios_stay_within_the_margin() {
    let tmp = tempfile::tempdir().unwrap();
    let margin = 0.6;
    let out = solve(tmp.path(), margin);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan = std::fs::read_to_string(tmp.path().join("out_0.6/plan.csv")).unwrap();
    let mut lines = plan.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..header.len())
        .filter(|&k| header[k].starts_with("force_ratio_"))
        .collect();
    assert_eq!(cols.len(), 3);
    let mut peak: f64 = 0.0;
    for l in lines {
        let v: Vec<f64> = l
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        for &c in &cols {
            if v[c].is_finite() {
                peak = peak.max(v[c].abs());
            }
        }
    }
    assert!(peak > 0.2, "the crane loads its cylinders ({peak})");
    assert!(
        peak <= margin * 1.001,
        "peak force ratio {peak} above {margin}"
    );
}

/// `solve --profile optimal` of problems/paper-2arm with `force_margin`
/// replaced and the `[check]` table dropped; returns (motion duration s,
/// largest sampled |force_ratio| of plan.csv).
fn paper_duration_and_peak(dir: &Path, margin: f64) -> (f64, f64) {
    let text = std::fs::read_to_string("problems/paper-2arm/boom.toml").unwrap();
    let body = text.split("\n[check]").next().unwrap();
    let boom: String = body
        .lines()
        .map(|l| {
            if l.starts_with("force_margin") {
                format!("force_margin = {margin}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let file = dir.join(format!("paper_{margin}.toml"));
    std::fs::write(&file, boom).unwrap();
    let out_dir = dir.join(format!("paper_out_{margin}"));
    let out = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", "problems/paper-2arm/path.csv", "--boom"])
        .arg(&file)
        .args(["--profile", "optimal", "--settle", "0.5", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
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
    let plan = std::fs::read_to_string(out_dir.join("plan.csv")).unwrap();
    let mut lines = plan.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..header.len())
        .filter(|&k| header[k].starts_with("force_ratio_"))
        .collect();
    assert_eq!(cols.len(), 2);
    let peak = lines
        .flat_map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            cols.iter().map(move |&c| v[c].abs()).collect::<Vec<_>>()
        })
        .fold(0.0, f64::max);
    (duration, peak)
}

/// On the paper's two-arm boom the time-optimal law uses some 27 % of a
/// cylinder's force unconstrained (holding alone about 15 %), so margins of
/// 0.20-0.25 bind: every sampled ratio stays within the margin (0.1 %), a
/// tighter margin gives a longer motion and a looser one a shorter, and
/// the unconstrained law (margin 0.85) is the shortest.
#[test]
fn binding_force_margin_lengthens_the_motion_when_tightened() {
    let tmp = tempfile::tempdir().unwrap();
    let margins = [0.20, 0.22, 0.25, 0.85];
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
