//! A digitised slab path through the binary: pump-42m5-slab's 14 m line
//! (32 -> 18 m at y 4.5 m) redigitised every 0.2 m with 3 mm of gaussian
//! noise on x and y (before `[planner] path_tolerance`: exit 0 but a 32.9 s
//! motion for the clean line's 16.6 s).

mod common;

use std::process::Command;

/// The noisy line as path.csv text (splitmix64, Box-Muller; seeded).
fn noisy_line(sp: f64, sigma: f64, seed: u64) -> String {
    let mut state = seed;
    let mut uniform = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = || {
        let (u1, u2) = (uniform().max(1e-300), uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let n = (14.0 / sp).round() as usize;
    let mut s = String::from("x,y\n");
    for k in 0..=n {
        let x = 32.0 - 14.0 * k as f64 / n as f64;
        s.push_str(&format!(
            "{:.5},{:.5}\n",
            x + sigma * gauss(),
            4.5 + sigma * gauss()
        ));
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
        dur(&noisy) <= 1.2 * dur(&clean),
        "noisy {} s, clean {} s",
        dur(&noisy),
        dur(&clean)
    );
    let dev = noisy["path"]["max_deviation_m"].as_f64().unwrap();
    assert!(dev > 0.0 && dev <= 0.02, "deviation {dev}");
    // Of the 71 rows (some within 1 mm of a chord and dropped on reading)
    // a handful are kept.
    let n = |k: &str| noisy["path"][k].as_u64().unwrap();
    assert!(
        n("waypoints") > 40 && n("conditioned_waypoints") < 10,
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
