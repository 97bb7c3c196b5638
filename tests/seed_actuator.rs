//! The seed actuator (model.md 7) on booms whose file gains are not its own:
//! gains derived along the plan, the feed-forward torque turned into force at
//! the actual arm, and the linearised closed loop checked stable along the
//! plan before simulating.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn problems() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("problems")
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run boomplan")
}

/// A slab line at 3 m from 10 m to 34 m reach with the 42 m pump boom: the
/// boom starts folded and unfolds, so the joint inertias grow several times
/// along the path. With `--actuator seed` the boom file's spool gains are
/// replaced by gains derived along the plan: the boom must follow the plan
/// (the simulated tip within 1 % of the reach of the planned one, the
/// run's own limit) and the RMS error stays at the centimetre level.
#[test]
fn seed_actuator_holds_a_boom_that_starts_folded() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        problems().join("pump-42m5-slab/boom.toml"),
        dir.path().join("boom.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("path.csv"),
        "x,y\n10.0,3.0\n18.0,3.0\n26.0,3.0\n34.0,3.0\n",
    )
    .unwrap();
    let out = run(
        dir.path(),
        &["solve", "path.csv", "--actuator", "seed", "--out", "out"],
    );
    // exit 0, or 1 for the residual-vibration tolerance of the hydraulic
    // tuning; never a collapse (4) or a refusal (3)
    let code = out.status.code().unwrap();
    assert!(
        code == 0 || code == 1,
        "exit {code}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    let max = rep["tip_error"]["max_m"].as_f64().unwrap();
    let rms = rep["tip_error"]["rms_m"].as_f64().unwrap();
    eprintln!("folded start, seed actuator: tip error max {max:.4} m, RMS {rms:.4} m");
    assert!(max < 0.42, "max tip error {max} m");
    assert!(rms < 0.015, "RMS tip error {rms} m");
}

/// A boom file that asks for the seed actuator with the 42 m boom's spool
/// gains (`kp = 8`, read as 8 N/rad): the PD spring is far weaker than
/// gravity's negative stiffness, so the run is refused before simulating
/// (exit 3) with the plan sample and the link whose joint is unstable.
#[test]
fn weak_seed_gains_are_refused_before_simulating() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(problems().join("pump-42m5-slab/boom.toml")).unwrap();
    let text = text.replace("actuator = \"hydraulic\"", "actuator = \"seed\"");
    assert!(text.contains("actuator = \"seed\""));
    std::fs::write(dir.path().join("boom.toml"), text).unwrap();
    std::fs::copy(
        problems().join("pump-42m5-slab/path.csv"),
        dir.path().join("path.csv"),
    )
    .unwrap();
    let out = run(dir.path(), &["solve", "path.csv", "--out", "out"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("closed loop is unstable at plan sample") && err.contains("link "),
        "{err}"
    );
    assert!(!dir.path().join("out/sim.csv").exists());
}
