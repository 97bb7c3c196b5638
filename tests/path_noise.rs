//! A digitised slab path through the binary: pump-42m5-slab's 14 m line
//! (32 -> 18 m at y 4.5 m) redigitised every 0.2 m with 3 mm of gaussian
//! noise on x and y (before `[planner] path_tolerance`: exit 0 but a 32.9 s
//! motion for the clean line's 16.6 s), and every 0.02 m / 0.01 m with
//! 5 mm / 3 mm, waypoints about as far apart as the noise.

mod common;

use std::process::Command;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// The noisy line as path.csv text (seeded gaussian noise on x and y).
fn noisy_line(sp: f64, sigma: f64, seed: u64) -> String {
    let mut rng = StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0, sigma).unwrap();
    let mut gauss = || normal.sample(&mut rng);
    let n = (14.0 / sp).round() as usize;
    let mut s = String::from("x,y\n");
    for k in 0..=n {
        let x = 32.0 - 14.0 * k as f64 / n as f64;
        s.push_str(&format!("{:.5},{:.5}\n", x + gauss(), 4.5 + gauss()));
    }
    s
}

fn solve(dir: &std::path::Path, name: &str, csv: &str) -> (serde_json::Value, String) {
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, csv).unwrap();
    let out = Command::new(common::bin())
        .arg("solve")
        .arg(&path)
        .arg("--boom")
        .arg(common::problem_boom("pump-42m5-slab"))
        .arg("--out")
        .arg(dir.join(name))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep = std::fs::read_to_string(dir.join(name).join("report.json")).unwrap();
    (
        serde_json::from_str(&rep).unwrap(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn a_digitised_slab_line_moves_like_the_clean_one() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, clean_out) = solve(dir.path(), "clean", "x,y\n32,4.5\n18,4.5\n");
    let (noisy, noisy_out) = solve(dir.path(), "noisy", &noisy_line(0.2, 0.003, 3));
    let dur = |r: &serde_json::Value| r["timing"]["duration_s"].as_f64().unwrap();
    assert!(
        dur(&noisy) <= 1.05 * dur(&clean),
        "noisy {} s, clean {} s",
        dur(&noisy),
        dur(&clean)
    );
    let dev = noisy["path"]["max_deviation_m"].as_f64().unwrap();
    assert!(dev > 0.0 && dev <= 0.02, "deviation {dev}");
    // Of the 71 rows (57 left: some within 1 mm of a chord are dropped on
    // reading) a handful are kept (2).
    let n = |k: &str| noisy["path"][k].as_u64().unwrap();
    assert!(
        n("waypoints") > 40 && n("conditioned_waypoints") <= 4,
        "{}",
        noisy["path"]
    );
    assert!(noisy["check"]["passed"].as_bool().unwrap());
    // The summary says how far the conditioned path strays; the clean
    // line's has no such line.
    assert!(noisy_out.contains("within 0.0"), "{noisy_out}");
    assert!(!clean_out.contains("conditioned to"), "{clean_out}");
    assert_eq!(clean["path"]["max_deviation_m"].as_f64(), Some(0.0));
}

#[test]
fn waypoints_about_as_far_apart_as_the_noise_move_like_the_clean_line() {
    // Every 0.02 m with 5 mm noise and every 0.01 m with 3 mm: nearly every
    // waypoint turns by more than 30 deg (judged waypoint by waypoint they
    // were corners: 141.6 s and 60.1 s of motion for the clean 16.6 s).
    let dir = tempfile::tempdir().unwrap();
    let (clean, _) = solve(dir.path(), "clean", "x,y\n32,4.5\n18,4.5\n");
    let dur = |r: &serde_json::Value| r["timing"]["duration_s"].as_f64().unwrap();
    for (name, sp, sigma, seed) in [("sp20", 0.02, 0.005, 5), ("sp10", 0.01, 0.003, 6)] {
        let (noisy, _) = solve(dir.path(), name, &noisy_line(sp, sigma, seed));
        // 16.60 s for both (2-4 waypoints kept of 606 and 1122; 8 and 2
        // when an outlier smoothed by at most 8 mm was kept 10 mm off the
        // line, its tilted segments leaving the next outliers outside the
        // band in turn).
        assert!(
            dur(&noisy) <= 1.05 * dur(&clean),
            "{name}: noisy {} s, clean {} s",
            dur(&noisy),
            dur(&clean)
        );
        let dev = noisy["path"]["max_deviation_m"].as_f64().unwrap();
        assert!(dev > 2.0 * sigma && dev <= 0.02, "{name}: deviation {dev}");
        let n = |k: &str| noisy["path"][k].as_u64().unwrap();
        assert!(
            n("waypoints") > 500 && n("conditioned_waypoints") <= 4,
            "{name}: {}",
            noisy["path"]
        );
        // No small bend of the noise slows the time law down: its first
        // law holds (the clean line's one law).
        assert_eq!(
            noisy["timing"]["laws"].as_u64(),
            clean["timing"]["laws"].as_u64(),
            "{name}: {}",
            noisy["timing"]
        );
        assert!(noisy["check"]["passed"].as_bool().unwrap(), "{name}");
    }
}
