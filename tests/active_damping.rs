//! `[simulation] active_damping`: the band-passed load-pressure term of the
//! spool law (control/damping.rs), through the binary.

use std::path::Path;
use std::process::{Command, Output};

fn boom_with(g: Option<&str>) -> String {
    let nominal = std::fs::read_to_string("problems/pump-42m5-slab/boom.toml").unwrap();
    match g {
        None => nominal,
        Some(g) => nominal.replacen(
            "[simulation]",
            &format!("[simulation]\nactive_damping = {g}"),
            1,
        ),
    }
}

fn run(dir: &Path, name: &str, boom: &str, args: &[&str]) -> Output {
    let b = dir.join(format!("{name}.toml"));
    std::fs::write(&b, boom).unwrap();
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .arg("--boom")
        .arg(&b)
        .output()
        .unwrap()
}

/// `pose`'s closed loop at the middle of the joint ranges: the term (gain
/// 0.5) damps the first mode more (measured 0.33 without, 0.61 with).
#[test]
fn pose_shows_the_term_damping_the_first_mode() {
    let d = tempfile::tempdir().unwrap();
    let zeta = |g: Option<&str>| {
        let o = run(
            d.path(),
            "b",
            &boom_with(g),
            &[
                "pose",
                "--alpha",
                "0.725,-0.925,-0.925,-0.925,-0.925",
                "--json",
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        r["closed_loop"][0]["damping_ratio"].as_f64().unwrap()
    };
    let (off, on) = (zeta(None), zeta(Some("0.5")));
    assert!(off > 0.1, "without the term {off}");
    assert!(on > off + 0.1, "with the term {on}, without {off}");
}

/// The `optimal` slab pour with the term: the ringing after the stop drops
/// and the creep does not grow (the deviation from the planned load
/// pressure is filtered, not the load pressure): measured 35.8 / 23.5 mm
/// without, 13.8 / 18.2 mm with the gain 2 (19.2 / 21.6 mm without the
/// lead; filtering the load pressure itself it was 36.5 / 54.9 mm).
/// Measured without the dynamic deflection compensation, which cuts the
/// ringing by itself (19.1 mm without the term, 7.3 mm with), and without
/// the stop ramp (`[timing] stop_ramp_periods = 0`, the time-optimal stop's
/// step of `s''`), which leaves less for the term to damp (12.8 mm without
/// the term, 7.5 mm with).
#[test]
fn the_term_cuts_the_optimal_slabs_ringing_without_creep() {
    let d = tempfile::tempdir().unwrap();
    let residual = |name: &str, g: Option<&str>| {
        let out = d.path().join(name);
        let o = run(
            d.path(),
            name,
            &boom_with(g)
                .replacen(
                    "[simulation]",
                    "[simulation]\ndeflection_compensation = false",
                    1,
                )
                .replacen("\n[timing]\n", "\n[timing]\nstop_ramp_periods = 0.0\n", 1),
            &[
                "solve",
                "problems/pump-42m5-slab/path.csv",
                "--profile",
                "optimal",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        // the optimal law misses the slab's tolerances (exit 1, results written)
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap())
                .unwrap();
        let v = &r["residual_vibration"];
        (
            v["ringing_m"].as_f64().unwrap(),
            v["creep_m"].as_f64().unwrap(),
        )
    };
    let (r0, c0) = residual("off", None);
    let (r1, c1) = residual("on", Some("2.0"));
    assert!(r1 < 0.5 * r0, "ringing {r1} with, {r0} without");
    assert!(c1 < 1.1 * c0, "creep {c1} with, {c0} without");
}

/// Over the default boom's workspace (40 seeded poses inside the joint
/// ranges, those the cylinders can hold), `pose`'s closed-loop first mode
/// keeps a damping ratio of at least 0.1 with the term at the gains 1 and 2
/// (the slow pair of the position loop and the yielding cylinders loses
/// damping as the gain grows; measured at 255 poses: at least 0.161 / 0.151,
/// 0.168 without the term), and every eigenvalue of the closed loop stays
/// damped (`closed_loop_least`: the lead's flat gain above the low-pass
/// corner reaches the oil columns and the structure's higher modes; at
/// these 39 poses the least is 0.0136 / 0.0137, a mode at 33 Hz, 0.0083
/// without the term, a bending mode at 4-8 Hz).
#[test]
fn the_first_mode_stays_damped_over_the_workspace() {
    let d = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .arg("example-boom")
        .output()
        .unwrap();
    assert!(o.status.success());
    let nominal = String::from_utf8(o.stdout).unwrap();
    let limits = [
        (-0.05, 1.5),
        (-1.95, 0.1),
        (-1.95, 0.1),
        (-1.95, 0.1),
        (-1.95, 0.1),
    ];
    let mut seed: u64 = 16;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let poses: Vec<String> = (0..40)
        .map(|_| {
            limits
                .iter()
                .map(|&(a, b)| format!("{:.4}", a + (b - a) * uniform()))
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    for g in ["1", "2"] {
        let boom = nominal.replacen(
            "[simulation]",
            &format!("[simulation]\nactive_damping = {g}"),
            1,
        );
        let mut held = 0;
        for alpha in &poses {
            let o = run(d.path(), "b", &boom, &["pose", "--alpha", alpha, "--json"]);
            if !o.status.success() {
                continue;
            }
            let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            let Some(z) = r["closed_loop"][0]["damping_ratio"].as_f64() else {
                continue;
            };
            held += 1;
            assert!(z >= 0.1, "gain {g} at {alpha}: first mode zeta {z}");
            let least = &r["closed_loop_least"];
            let zl = least["damping_ratio"].as_f64().unwrap();
            assert!(
                zl >= 0.008,
                "gain {g} at {alpha}: the closed loop's least damped eigenvalue, {} Hz, \
                 zeta {zl}",
                least["frequency_hz"]
            );
        }
        assert!(held >= 25, "gain {g}: only {held} of 40 poses held");
    }
}

#[test]
fn a_negative_gain_is_refused_naming_the_key() {
    let d = tempfile::tempdir().unwrap();
    let o = run(
        d.path(),
        "bad",
        &boom_with(Some("-1.0")),
        &["pose", "--alpha", "0,0,0,0,0"],
    );
    assert_eq!(o.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("simulation.active_damping"), "{msg}");
}
