//! The free swing's integrators through the binary (`simulate --free
//! --integrator --rtol`, interface.md) and the wall-time limit
//! (`--max-wall`, exit 4).

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

/// `problems/paper-2arm` with four modes a link (10 coordinates).
fn chain_2x4(dir: &Path) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/paper-2arm/boom.toml"),
    )
    .expect("paper-2arm boom");
    let text: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("modes = 2") {
                "modes = 4".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(
        text.matches("\nmodes = 4").count(),
        2,
        "two links, four modes"
    );
    let p = dir.join("boom.toml");
    std::fs::write(&p, text).expect("write boom");
    p.display().to_string()
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("boomplan runs")
}

/// Tip track `(t, x, y)` of a free swing's `sim.csv`.
fn tips(dir: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(dir.join("sim.csv")).expect("sim.csv");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let c = |n: &str| head.iter().position(|h| *h == n).expect(n);
    let (ct, cx, cy) = (c("t"), c("tip_x"), c("tip_y"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            [v[ct], v[cx], v[cy]]
        })
        .collect()
}

fn report(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("report"))
        .expect("report parses")
}

fn swing(dir: &Path, boom: &str, out: &str, extra: &[&str]) -> (Vec<[f64; 3]>, Value) {
    let mut args = vec![
        "simulate",
        "--boom",
        boom,
        "--free",
        "--alpha",
        "1.48,-0.43",
        "--duration",
        "1.5",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let o = run(dir, &args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let d = dir.join(out);
    (tips(&d), report(&d))
}

/// The default integrator (ROS34PW2 at the boom file's `rtol = 1e-4`) keeps
/// the tip within 0.1 mm of DOP853 at `rtol = 1e-11` over the 1.5 s swing,
/// with a fraction of its evaluations, and the report states what it did.
#[test]
fn free_swing_default_integrator_is_accurate_and_cheap() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let boom = chain_2x4(dir);
    let (fast, rf) = swing(dir, &boom, "fast", &[]);
    let (refr, rr) = swing(
        dir,
        &boom,
        "ref",
        &["--integrator", "dop853", "--rtol", "1e-11"],
    );
    assert_eq!(fast.len(), refr.len());
    let worst = fast
        .iter()
        .zip(&refr)
        .map(|(a, b)| {
            assert!((a[0] - b[0]).abs() < 1e-12, "same output times");
            (a[1] - b[1]).hypot(a[2] - b[2])
        })
        .fold(0.0f64, f64::max);
    assert!(worst < 1e-4, "tip {worst} m from the reference");
    let s = &rf["simulation"];
    assert_eq!(s["integrator"], "ros34pw2");
    assert_eq!(s["rtol"], 1e-4);
    assert_eq!(rr["simulation"]["integrator"], "dop853");
    let ev = |r: &Value| {
        r["simulation"]["evaluations"]
            .as_u64()
            .expect("evaluations")
    };
    assert!(ev(&rf) * 5 < ev(&rr), "{} vs {}", ev(&rf), ev(&rr));
    assert!(s["jacobians"].as_u64().expect("jacobians") >= 1);
    assert!(s["factorisations"].as_u64().expect("factorisations") >= 1);
    assert!(s["energy_drift_relative"].as_f64().expect("drift") < 1e-4);
}

/// Bad `--rtol` is a usage error; a wall-time limit the run cannot meet
/// ends it with exit 4 saying how far it got.
#[test]
fn rtol_is_checked_and_max_wall_stops_the_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let boom = chain_2x4(dir);
    let base = [
        "simulate",
        "--boom",
        boom.as_str(),
        "--free",
        "--alpha",
        "1.48,-0.43",
        "--duration",
        "50",
    ];
    for bad in ["0", "-1e-3", "1.5"] {
        let mut a = base.to_vec();
        a.extend(["--rtol", bad, "--out", "bad"]);
        let o = run(dir, &a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "--rtol {bad}: {err}");
        assert!(err.contains("--rtol"), "{err}");
    }
    let mut a = base.to_vec();
    a.extend(["--max-wall", "1e-6", "--out", "slow"]);
    let o = run(dir, &a);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("wall-time limit") && err.contains("of 50.0000 s simulated"),
        "{err}"
    );
    assert!(!dir.join("slow").join("sim.csv").exists());
}
