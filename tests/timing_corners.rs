//! A zigzag path with sharp corners on the 42 m five-section boom (39.6 m
//! reach), for both the time-optimal and the shaped law: the time law finds
//! a law within every limit (it used to refuse the path: "force cylinder 1
//! exceeded by 0.70 %"), and `plan.csv` keeps every joint inside its range
//! and every force ratio within `limits.force_margin`.

mod common;

use boomplan::config::parse_boom;
use std::process::Command;

const ZIGZAG: &str = "x,y\n16,8\n19,11\n22,8\n25,11\n28,8\n";

#[test]
fn zigzag_corners_are_timed_within_every_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let boom = common::boom_without_check(tmp.path(), "pump-42m5-slab");
    let spec = parse_boom(
        &common::boom_text_without_check("pump-42m5-slab"),
        "boom.toml",
    )
    .unwrap();
    let path = tmp.path().join("path.csv");
    std::fs::write(&path, ZIGZAG).unwrap();
    for profile in ["optimal", "shaped"] {
        let out = tmp.path().join(profile);
        let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
            .arg("solve")
            .arg(&path)
            .arg("--boom")
            .arg(&boom)
            .args(["--profile", profile, "--settle", "0.5", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{profile}: {err}");
        let rep: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap())
                .unwrap();
        let t = &rep["timing"];
        eprintln!(
            "{profile}: {:.2} s (time-optimal {:.2} s), {} laws, {} TOPP-RA solves",
            t["duration_s"].as_f64().unwrap(),
            t["time_optimal_duration_s"].as_f64().unwrap(),
            t["laws"],
            t["solves"]
        );
        assert!(t["laws"].as_u64().unwrap() <= 8);
        // plan.csv on its own: joints in range, forces within the margin
        let plan = std::fs::read_to_string(out.join("plan.csv")).unwrap();
        let mut lines = plan.lines();
        let h: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| h.iter().position(|x| *x == n).unwrap();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() > 100);
        for (i, l) in spec.links.iter().enumerate() {
            let [lo, hi] = l.joint_range().unwrap();
            let (a, f) = (
                col(&format!("alpha_{}", i + 1)),
                col(&format!("force_ratio_{}", i + 1)),
            );
            for r in &rows {
                assert!(
                    r[a] >= lo - 1e-9 && r[a] <= hi + 1e-9,
                    "{profile} joint {}: {}",
                    i + 1,
                    r[a]
                );
                assert!(
                    r[f].abs() <= spec.limits.force_margin * (1.0 + 1e-3),
                    "{profile} cylinder {}: {}",
                    i + 1,
                    r[f]
                );
            }
        }
    }
}
