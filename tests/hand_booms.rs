//! Hand-written booms unlike the generator's and the problems' (tests/hand_booms/),
//! run through the real binary.

mod common;

use std::process::Command;

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/hand_booms")
        .join(name)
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
    let out = Command::new(common::bin())
        .arg("solve")
        .arg(&path)
        .arg("--boom")
        .arg(fixture("truck17m3.toml"))
        .arg("--out")
        .arg(tmp.path().join("out"))
        .output()
        .unwrap();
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
