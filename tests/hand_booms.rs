//! Hand-written booms unlike the generator's and the problems' (tests/hand_booms/),
//! run through the real binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// `tests/hand_booms/<name>`.
fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/hand_booms")
        .join(name)
}

/// `boomplan solve PATH --boom BOOM --out OUT` (panics when the binary
/// cannot be started; the exit status is the caller's to check).
fn solve(path: &Path, boom: &Path, out: &Path) -> std::process::Output {
    Command::new(common::bin())
        .arg("solve")
        .arg(path)
        .arg("--boom")
        .arg(boom)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The number before `unit` in `text` after `after` (e.g. "the tip stays 0.06 m").
fn number_after(text: &str, after: &str) -> Option<f64> {
    let i = text.find(after)? + after.len();
    text[i..].split_whitespace().next()?.parse().ok()
}

/// A `phi` the boom cannot hold at the point: the refusal's certificate says
/// how far the last link's angle is off, not only the tip. With the last link
/// (5.2 m) hanging straight down from (7.56, 7.24) m, joint 3 would sit at
/// (7.56, 12.44) m, 12.73 m from the base: links 1-2 reach 11.6 m, so any pose
/// holding phi leaves the tip >= 1.1 m off, and any pose on the point misses
/// phi by far more than 0.05 rad (the best rigid pose on the point has
/// theta_3 = -1.18 rad against -1.571).
#[test]
fn phi_out_of_reach_refusal_names_the_angle_miss() {
    let tmp = tempfile::TempDir::new().unwrap();
    let path = tmp.path().join("path.csv");
    std::fs::write(
        &path,
        "x,y,phi\n7.56,7.24,-1.5708\n8.56,7.24,-1.5708\n9.56,7.24,-1.5708\n",
    )
    .unwrap();
    let out = solve(&path, &fixture("truck17m3.toml"), &tmp.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !tmp.path().join("out").exists(),
        "no output folder on a refusal"
    );
    let tip = number_after(&err, "the tip stays ").expect("tip miss in the message");
    let phi = number_after(&err, "the last link ");
    // the certificate must show a miss the geometry forces: 1.1 m of tip or
    // 0.05 rad of phi (the tip alone was reported, 0.066 m)
    assert!(
        tip >= 1.0 || phi.is_some_and(|p| p >= 0.05),
        "tip {tip} m, phi miss {phi:?} rad: {err}"
    );
}

/// The peak-to-peak of column `name` of `csv` over rows with `t >= from`.
fn peak_to_peak(csv: &str, name: &str, from: f64) -> f64 {
    let t = common::csv_column(csv, "t");
    let v = common::csv_column(csv, name);
    let w: Vec<f64> = t
        .iter()
        .zip(&v)
        .filter(|(t, _)| **t >= from)
        .map(|(_, v)| *v)
        .collect();
    w.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - w.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// An aerial platform whose jib cylinder (small bore, heavy basket, high
/// gain) limit-cycles: the simulated spool keeps swinging through the settle
/// window, and `pose` at the rest pose warns that the closed loop is unstable
/// (its least-damped mode grows) though its first two modes are damped.
#[test]
fn pose_warns_of_an_unstable_closed_loop_mode_above_the_first_two() {
    let tmp = tempfile::TempDir::new().unwrap();
    let path = tmp.path().join("path.csv");
    std::fs::write(&path, "x,y\n13.32,6.44\n13.82,6.44\n").unwrap();
    let boom = fixture("aerial3.toml");
    let out = tmp.path().join("out");
    let run = solve(&path, &boom, &out);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(matches!(run.status.code(), Some(0 | 1)), "{err}");
    let sim = std::fs::read_to_string(out.join("sim.csv")).unwrap();
    let t = common::csv_column(&sim, "t");
    let end = *t.last().unwrap();
    // the ringing the warning is about: the jib's spool swings by more than
    // 0.2 (of -1..1) over the last 3 s of the settle window, at rest
    let swing = peak_to_peak(&sim, "u_3", end - 3.0);
    assert!(
        swing > 0.2,
        "u_3 swings {swing} at rest: no limit cycle to warn of"
    );
    let a: Vec<String> = (1..=3)
        .map(|i| {
            format!(
                "{}",
                common::csv_column(&sim, &format!("alpha_{i}"))
                    .last()
                    .unwrap()
            )
        })
        .collect();
    let pose = Command::new(common::bin())
        .args(["pose", "--json", "--boom"])
        .arg(&boom)
        .arg("--alpha")
        .arg(a.join(","))
        .output()
        .unwrap();
    assert_eq!(pose.status.code(), Some(0));
    let j: serde_json::Value = serde_json::from_slice(&pose.stdout).unwrap();
    let listed = j["closed_loop"].as_array().unwrap();
    assert!(
        listed
            .iter()
            .all(|m| m["damping_ratio"].as_f64().unwrap() > 0.0),
        "the first two modes are damped here: {listed:?}"
    );
    let least = j["closed_loop_least"]["damping_ratio"].as_f64().unwrap();
    assert!(least < 0.0, "the least-damped mode grows here: {least}");
    let warned = j["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("unstable"));
    assert!(warned, "no instability warning: {}", j["warnings"]);
}

/// A 59 m 6-section pump boom (tests/hand_booms/pump59m6.toml) on a slab
/// line at 0.3 m height from 22.2 to 44.4 m, the tip below `ground_y +
/// clearance` (the clearance holds the joints, not the tip): the
/// continuation sample by sample reaches a pose needing 86.3 % of cylinder
/// 6 at sample 132 where poses needing 47 % exist, and the least-ratio walk
/// behind it judged the tip against the clearance, so it stopped at its
/// first point and the path was refused (exit 3, "none joins the path's
/// start without a jump"). Walked with the joints alone held to the
/// clearance it solves (exit 0), every sampled force ratio of plan.csv
/// within the margin.
#[test]
fn a_low_slab_line_is_walked_with_the_joints_held_clear() {
    let tmp = tempfile::TempDir::new().unwrap();
    let path = tmp.path().join("path.csv");
    std::fs::write(&path, "x,y\n22.2,0.3\n44.4,0.3\n").unwrap();
    let out = solve(&path, &fixture("pump59m6.toml"), &tmp.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let worst = common::peak_force_ratio(&tmp.path().join("out").join("plan.csv"), 6);
    assert!(worst <= 0.85 * (1.0 + 1e-3), "plan.csv force ratio {worst}");
}
