//! The tip's creep after the stop (`residual_vibration.creep_m`, how far
//! the slow trend of the tip moves in the settle window) with and without
//! the compression feed-forward (model.md 7, `control::spool`): the flow
//! that compresses the oil columns as the planned force changes. Without
//! it the stroke is left behind at every change of the planned load and the
//! position loop gives it back in the settle window.
//!
//! Run with `--nocapture` to see the measured values.

use std::path::Path;

use boomplan::config::{Profile, load_boom};
use boomplan::pipeline::{SolveOptions, solve};

fn creep_m(problem: &str, compression: bool, deflection: bool) -> f64 {
    creep_of(problem, compression, deflection, Profile::Shaped)
}

fn creep_of(problem: &str, compression: bool, deflection: bool, profile: Profile) -> f64 {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(problem);
    let mut spec = load_boom(&dir.join("boom.toml")).unwrap();
    spec.simulation.compression_feedforward = compression;
    spec.simulation.deflection_compensation = deflection;
    let mut o = SolveOptions::from_spec(&spec);
    o.profile = profile;
    let out = solve(&spec, "boom.toml", &dir.join("path.csv"), &o).unwrap();
    eprintln!(
        "{problem} {profile:?}, compression feed-forward {compression}: creep {:.4} m, ringing {:.4} m, RMS error {:.4} m",
        out.residual.creep_m, out.residual.ringing_m, out.tip_error.rms_m
    );
    out.residual.creep_m
}

/// On the four-section boom the creep is mostly the oil columns' lost
/// stroke: smaller with the term (measured 1.8 mm without, 1.5 mm with
/// the planned chamber state's feed-forward, which the term switches on
/// too, on the EI3 1.087 Hz the shortest re-checked law takes; 2.2 / 1.3
/// mm on the EI 0.564 Hz kept before; 0.26 mm with the steady-metering
/// feed-forward alone, 6.8 / 1.1 mm with the joints-held three-hump EI,
/// which stopped more abruptly; 6.6 / 3.3 mm with the 1.81 s ZVD of the
/// 15 % budget, against 2.71 s for the EI2 before). The `optimal` law,
/// whose planned load changes most abruptly at the stop, 7.4 / 2.2 mm.
/// Measured without the dynamic deflection compensation, which takes most
/// of the lost stroke away by itself (0.87 mm without the term, 0.2 mm
/// with, measured before; with both the ZVD leaves 0.6 mm).
#[test]
fn compression_feedforward_removes_the_creep_of_the_28m_boom() {
    let off = creep_m("pump-28m4", false, false);
    let on = creep_m("pump-28m4", true, false);
    assert!(off > 0.0015, "without the term the tip creeps ({off} m)");
    assert!(on < 0.004, "with it the creep is small ({on} m)");
    assert!(1.1 * on < off, "{on} m vs {off} m");
    let off = creep_of("pump-28m4", false, false, Profile::Optimal);
    let on = creep_of("pump-28m4", true, false, Profile::Optimal);
    assert!(2.0 * on < off, "optimal: {on} m vs {off} m");
}

/// The target of every five-section problem: creep at most 5 mm (measured
/// 1.6-3.0 mm).
#[test]
fn five_section_problems_creep_at_most_5_mm() {
    for p in ["pump-42m5-slab", "pump-42m5-column", "pump-42m5-wall"] {
        let c = creep_m(p, true, true);
        assert!(c <= 0.005, "{p}: creep {c} m");
    }
}

/// The time-optimal law stops on a step of the deceleration: the joints
/// cannot follow the deflection compensation's end blend and stand where
/// the reference was before it, which is the last deceleration's whole
/// correction now that the smoothing reads it past the stop (half of it
/// when it read zero there; `control::deflection`). Measured creep slab /
/// column / wall 3.7 / 15.6 / 6.3 mm, 7.9 / 23.3 / 17.3 mm reading zero.
#[test]
fn the_optimal_stop_creeps_less_with_the_last_deceleration_held() {
    for (p, most) in [
        ("pump-42m5-slab", 0.0055),
        ("pump-42m5-column", 0.019),
        ("pump-42m5-wall", 0.011),
    ] {
        let c = creep_of(p, true, true, Profile::Optimal);
        assert!(c <= most, "{p}: optimal creep {c} m > {most} m");
    }
}
