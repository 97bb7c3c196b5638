//! The vibration-shaped time law through the full coupled simulation
//! (hydraulic actuator, dynamic feed-forward): on the default five-section
//! boom's slab pour (problems/pump-42m5-slab) `shaped` leaves at least five
//! times less residual vibration (`residual_vibration.amplitude_m`, half
//! the peak-to-peak tip motion over the 8 s settle window) than `optimal`,
//! for at most 15 % more motion time.
//!
//! Run with `--nocapture` to see the measured values.

use std::path::Path;

use boomplan::config::{Profile, load_boom};
use boomplan::pipeline::{SolveOptions, solve};

#[test]
fn shaped_law_cuts_the_slab_pours_residual_vibration_fivefold_within_budget() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/pump-42m5-slab");
    let spec = load_boom(&dir.join("boom.toml")).unwrap();
    let run = |profile: Profile| {
        let mut o = SolveOptions::from_spec(&spec);
        o.profile = profile;
        solve(&spec, "boom.toml", &dir.join("path.csv"), &o).unwrap()
    };
    let opt = run(Profile::Optimal);
    let sh = run(Profile::Shaped);
    let (r_opt, r_sh) = (opt.residual.amplitude_m, sh.residual.amplitude_m);
    let time_ratio = sh.duration_s / opt.duration_s;
    eprintln!(
        "slab: optimal {:.2} s residual {:.4} m; shaped {:.2} s (+{:.1} %) residual {:.4} m; ratio {:.1}",
        opt.duration_s,
        r_opt,
        sh.duration_s,
        100.0 * (time_ratio - 1.0),
        r_sh,
        r_opt / r_sh
    );
    assert!(
        (sh.optimal_duration_s - opt.optimal_duration_s).abs() < 1e-9 * opt.optimal_duration_s,
        "both report the same time-optimal duration"
    );
    assert!(
        time_ratio <= 1.15 + 1e-9,
        "shaped takes {time_ratio} x optimal"
    );
    assert!(time_ratio > 1.0, "shaping adds time ({time_ratio})");
    assert!(r_opt > 0.02, "the optimal law rings ({r_opt} m)");
    assert!(5.0 * r_sh <= r_opt, "shaped {r_sh} m vs optimal {r_opt} m");
}
