//! A straight 14 m slab line on the 42 m five-section boom with real small
//! bends (13 waypoints, 11 of them 17..28 mm off the line, some only 7 mm
//! to 10 cm apart), kept by the path conditioning: the shaped law breaks
//! cylinder 1's force at two of the bends, where its static load is most
//! of the bound, and the local slow-downs must hold it in a bounded number
//! of rounds (the whole selection order, 1014 TOPP-RA solves for the kept
//! law, was once run; later 24 candidates and 385 solves).

mod common;

use std::process::Command;

const BENDS: &str = "x,y\n32,4.5\n29.89508,4.48066\n29.81085,4.51382\n28.18417,4.52074\n\
28.09611,4.47828\n26.33739,4.47005\n25.24255,4.52758\n22.61336,4.51903\n22.52330,4.51853\n\
22.51676,4.51743\n21.59572,4.48861\n21.49570,4.51697\n18.41698,4.48218\n18,4.5\n";

/// The local slow-downs of each shaper candidate measure a force row's
/// excess above its static load and slow every place a row breaks in the
/// same round (timing::profiles::shape_within_limits): 12 candidates, 79
/// solves, the shortest re-checked law kept at 1.18 of the optimal time
/// (the first within the budget: 6 candidates, 39 solves, 1.19; before
/// the excess above the static load: every candidate ran out of rounds on
/// cylinder 1's force, 24 candidates and 385 solves, 1.33).
#[test]
fn small_bends_keep_the_shaped_law_to_a_bounded_number_of_solves() {
    let tmp = tempfile::tempdir().unwrap();
    let boom = common::boom_without_check(tmp.path(), "pump-42m5-slab");
    let path = tmp.path().join("path.csv");
    std::fs::write(&path, BENDS).unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .arg("solve")
        .arg(&path)
        .arg("--boom")
        .arg(&boom)
        .args(["--profile", "shaped", "--settle", "0.5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let kept = rep["path"]["conditioned_waypoints"].as_u64().unwrap();
    assert!(kept >= 10, "the bends are kept: {kept} waypoints");
    let t = &rep["timing"];
    let (laws, solves) = (t["laws"].as_u64().unwrap(), t["solves"].as_u64().unwrap());
    eprintln!(
        "{kept} waypoints kept, {:.2} s (time-optimal {:.2} s), {laws} laws, {solves} TOPP-RA solves",
        t["duration_s"].as_f64().unwrap(),
        t["time_optimal_duration_s"].as_f64().unwrap(),
    );
    assert!(laws <= 4, "{laws} laws");
    assert!(solves <= 100, "{solves} TOPP-RA solves for the kept law");
    // within the selection's cap on the extra time (twice the budget)
    let ratio = t["duration_s"].as_f64().unwrap() / t["time_optimal_duration_s"].as_f64().unwrap();
    assert!(ratio <= 1.3, "{ratio} of the optimal time");
}
