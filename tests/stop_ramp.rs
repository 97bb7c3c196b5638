//! `[timing] stop_ramp_periods`: the ramp of `s''` by which the `optimal`
//! and `shaped` laws end, through the binary.

use std::process::{Command, Output};

fn solve(dir: &std::path::Path, periods: &str, out: &str) -> Output {
    let nominal = std::fs::read_to_string("problems/pump-42m5-slab/boom.toml").unwrap();
    let boom = nominal.replacen(
        "\n[timing]\n",
        &format!("\n[timing]\nstop_ramp_periods = {periods}\n"),
        1,
    );
    let b = dir.join(format!("{out}.toml"));
    std::fs::write(&b, boom).unwrap();
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args([
            "solve",
            "problems/pump-42m5-slab/path.csv",
            "--profile",
            "optimal",
        ])
        .arg("--boom")
        .arg(&b)
        .arg("--out")
        .arg(dir.join(out))
        .output()
        .unwrap()
}

/// The slab pour's `optimal` law without the ramp (0) and with one and two
/// first periods of the end pose (0.560 Hz, `tau` 1.79 / 3.57 s): the ramp
/// costs time, at most about `tau / 2` (it gives up half the speed a full
/// deceleration over `tau` would), and its stop moves the boom less.
#[test]
fn the_ramp_costs_at_most_half_its_length_and_quiets_the_stop() {
    let d = tempfile::tempdir().unwrap();
    let run = |p: &str| {
        let o = solve(d.path(), p, &format!("r{p}"));
        // the optimal law misses the slab's tolerances (exit 1, results written)
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{p}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let r: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.path().join(format!("r{p}")).join("report.json")).unwrap(),
        )
        .unwrap();
        (
            r["timing"]["duration_s"].as_f64().unwrap(),
            r["residual_vibration"]["ringing_m"].as_f64().unwrap(),
        )
    };
    let (t0, r0) = run("0.0");
    let (t1, r1) = run("1.0");
    let (t2, _) = run("2.0");
    let tau = 1.0 / 0.56;
    assert!(t1 > t0 && t1 < t0 + 0.5 * tau + 0.1, "{t0} -> {t1} s");
    assert!(t2 > t1 && t2 < t0 + tau + 0.1, "{t1} -> {t2} s");
    assert!(r1 < 0.5 * r0, "ringing {r0} without, {r1} with the ramp");
}

#[test]
fn a_negative_ramp_is_refused_naming_the_key() {
    let d = tempfile::tempdir().unwrap();
    let o = solve(d.path(), "-1.0", "bad");
    assert_eq!(o.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("timing.stop_ramp_periods"), "{msg}");
    assert!(!d.path().join("bad").join("report.json").exists());
}
