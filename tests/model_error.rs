//! `[simulation] model_error`: the simulated boom differs from the planned
//! one; the plan stays the nominal one.

use std::path::Path;
use std::process::Command;

fn solve(dir: &Path, boom: &str, out: &str) -> std::process::Output {
    let b = dir.join(format!("{out}.toml"));
    std::fs::write(&b, boom).unwrap();
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", "--boom"])
        .arg(&b)
        .arg("problems/pump-42m5-slab/path.csv")
        .arg("--out")
        .arg(dir.join(out))
        .output()
        .unwrap()
}

fn with_error(nominal: &str, key: &str) -> String {
    nominal.replacen(
        "[simulation]",
        &format!("[simulation]\nmodel_error = {key}"),
        1,
    )
}

/// `residual_vibration.ringing_m` of `solve --profile profile` of `path`
/// with the boom file text `boom`, written to `dir/out.toml`, output in
/// `dir/out`.
fn ringing(dir: &Path, boom: &str, path: &str, profile: &str, out: &str) -> f64 {
    let b = dir.join(format!("{out}.toml"));
    std::fs::write(&b, boom).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(["solve", "--profile", profile, "--boom"])
        .arg(&b)
        .arg(path)
        .arg("--out")
        .arg(dir.join(out))
        .output()
        .unwrap();
    let r = std::fs::read_to_string(dir.join(out).join("report.json"))
        .unwrap_or_else(|_| panic!("{out}: {}", String::from_utf8_lossy(&o.stderr)));
    let r: serde_json::Value = serde_json::from_str(&r).unwrap();
    r["residual_vibration"]["ringing_m"].as_f64().unwrap()
}

#[test]
fn model_error_changes_the_simulated_boom_only() {
    let d = tempfile::tempdir().unwrap();
    let nominal = std::fs::read_to_string("problems/pump-42m5-slab/boom.toml").unwrap();
    let a = solve(d.path(), &nominal, "nominal");
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = solve(d.path(), &with_error(&nominal, "{ ei = 0.64 }"), "off");
    // the nominal static sag is planned for: the softer boom sags ~0.7 m
    // more, over the slab's tolerances (exit 1, results written)
    assert_eq!(
        b.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&b.stderr)
    );
    let read = |o: &str, f: &str| std::fs::read_to_string(d.path().join(o).join(f)).unwrap();
    // the plan is made for the nominal boom
    assert_eq!(read("nominal", "plan.csv"), read("off", "plan.csv"));
    let residual = |o: &str| {
        let r: serde_json::Value = serde_json::from_str(&read(o, "report.json")).unwrap();
        r["residual_vibration"]["amplitude_m"].as_f64().unwrap()
    };
    // a softer boom than planned (bending frequencies about 0.8x) moves
    // more after the stop: amplitude 1.9 against 1.2 mm (the robust
    // shaper's ringing alone 1.0 against 0.9 mm, its creep 2.9 against
    // 0.6 mm)
    let (rn, ro) = (residual("nominal"), residual("off"));
    assert!(ro > 1.3 * rn, "amplitude {ro} off vs {rn} nominal");
}

#[test]
fn bad_model_error_is_refused_naming_the_key() {
    let d = tempfile::tempdir().unwrap();
    let nominal = std::fs::read_to_string("problems/pump-42m5-slab/boom.toml").unwrap();
    for (bad, key) in [
        ("{ ei = 0.0 }", "simulation.model_error.ei"),
        ("{ tip_mass = -1.0 }", "simulation.model_error.tip_mass"),
        ("{ stiffness = 0.8 }", "stiffness"),
    ] {
        let o = solve(d.path(), &with_error(&nominal, bad), "bad");
        assert_eq!(o.status.code(), Some(2), "{bad}");
        let msg = String::from_utf8_lossy(&o.stderr);
        assert!(msg.contains(key), "{bad}: {msg}");
        assert!(!d.path().join("bad").join("report.json").exists());
    }
}

/// The column descent with the simulated boom's first frequency about 20 %
/// off the planned one (`EI` x 0.64 and x 1.44): `shaped` still rings at
/// least five times less than `optimal` on the same boom, and at most
/// 2 cm (measured 7.6x / 15x, 6.5 / 1.6 mm with the booms' well-damped
/// closed-loop modes scored against a ratio of 0.2; 18x / 21x, 2.8 /
/// 1.1 mm against 0.1; scored on the joints-held modes the shaper left
/// 3.7x / 4.8x).
#[test]
fn shaped_law_holds_with_the_first_frequency_twenty_percent_off() {
    let d = tempfile::tempdir().unwrap();
    let nominal = std::fs::read_to_string("problems/pump-42m5-column/boom.toml").unwrap();
    let path = "problems/pump-42m5-column/path.csv";
    for ei in ["0.64", "1.44"] {
        let boom = with_error(&nominal, &format!("{{ ei = {ei} }}"));
        let opt = ringing(d.path(), &boom, path, "optimal", &format!("opt{ei}"));
        let sh = ringing(d.path(), &boom, path, "shaped", &format!("sh{ei}"));
        eprintln!(
            "ei x {ei}: optimal {opt:.4} m, shaped {sh:.4} m, {:.1}x",
            opt / sh
        );
        assert!(sh <= 0.02, "ei x {ei}: shaped rings {sh} m");
        assert!(
            5.0 * sh <= opt,
            "ei x {ei}: shaped {sh} m vs optimal {opt} m"
        );
    }
}

/// The wall pour with the simulated boom softer (`EI` x 0.64, first
/// frequency about 0.8x): its closed-loop first mode damps at 0.26 there
/// and is held at the nominal ratio of 0.2, so the shaper's band covers
/// it (EI3 0.850 Hz) and `shaped` rings at least 4.5x less than the ramped
/// `optimal` law (measured 5.1x, 4.4 mm; 2.9x, 7.6 mm with the EI3 at 1.040
/// Hz that the 0.26 mode scored against 0.3 let through).
#[test]
fn the_walls_shaper_covers_the_softer_boom() {
    let d = tempfile::tempdir().unwrap();
    let nominal = std::fs::read_to_string("problems/pump-42m5-wall/boom.toml").unwrap();
    let boom = with_error(&nominal, "{ ei = 0.64 }");
    let path = "problems/pump-42m5-wall/path.csv";
    let opt = ringing(d.path(), &boom, path, "optimal", "optimal");
    let sh = ringing(d.path(), &boom, path, "shaped", "shaped");
    assert!(sh <= 0.02, "shaped rings {sh} m");
    assert!(4.5 * sh <= opt, "shaped {sh} m vs optimal {opt} m");
}
