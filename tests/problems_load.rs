//! The problem folders under `problems/` (interface.md "Commands", `check`):
//! every folder holding a `boom.toml` loads and validates, its `path.csv`
//! reads with at least two waypoints that lie within the boom's rigid reach
//! and above the ground, and it has a `README.md`.

mod common;
use common::{name_of, problems_dir};

use std::path::{Path, PathBuf};

use boomplan::config::{BoomSpec, default_boom, load_boom};
use boomplan::model::kinematics::tip;
use boomplan::model::statics::equilibrium;
use boomplan::model::{Model, Workspace};
use boomplan::plan::path::read_path;

/// The problems the project ships; more may be added.
const REQUIRED: [&str; 6] = [
    "paper-2arm",
    "pump-28m4",
    "pump-42m5-slab",
    "pump-42m5-wall",
    "pump-42m5-column",
    "knuckle-crane-3",
];

/// Problems whose tip goes, on purpose, below the joints' clearance level
/// `ground_y + clearance` (interface.md: the clearance bounds the joints, not
/// the tip). Their tip must still stay above `ground_y`.
const TIP_BELOW_JOINT_CLEARANCE: [&str; 1] = ["pump-42m5-wall"];

/// Problems that use the embedded default boom unchanged in its links,
/// hydraulics, limits and planner settings.
const DEFAULT_BOOM_COPIES: [&str; 3] = ["pump-42m5-slab", "pump-42m5-wall", "pump-42m5-column"];

/// Every folder under `problems/` holding a `boom.toml`, sorted.
fn problem_folders() -> Vec<PathBuf> {
    common::problem_folders(&["boom.toml"])
}

fn load(dir: &Path) -> BoomSpec {
    load_boom(&dir.join("boom.toml")).unwrap_or_else(|e| panic!("{}: {e}", name_of(dir)))
}

#[test]
fn required_problems_exist() {
    let names: Vec<String> = problem_folders().iter().map(|d| name_of(d)).collect();
    for r in REQUIRED {
        assert!(
            names.iter().any(|n| n == r),
            "problem {r} missing: {names:?}"
        );
    }
}

#[test]
fn every_problem_has_boom_path_and_readme() {
    for dir in problem_folders() {
        let name = name_of(&dir);
        let spec = load(&dir);
        Model::new(&spec).unwrap_or_else(|e| panic!("{name}: model: {e}"));
        let path = read_path(&dir.join("path.csv")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(path.waypoints.len() >= 2, "{name}: fewer than 2 waypoints");
        let readme = std::fs::read_to_string(dir.join("README.md"))
            .unwrap_or_else(|e| panic!("{name}: README.md: {e}"));
        assert!(
            readme.trim().len() > 100,
            "{name}: README.md is nearly empty"
        );
    }
}

#[test]
fn waypoints_within_rigid_reach_and_above_ground() {
    for dir in problem_folders() {
        let name = name_of(&dir);
        let spec = load(&dir);
        let path = read_path(&dir.join("path.csv")).unwrap();
        let reach: f64 = spec.links.iter().map(|l| l.length).sum();
        let bound = spec.ground_y + spec.clearance;
        let exempt = TIP_BELOW_JOINT_CLEARANCE.contains(&name.as_str());
        for (k, w) in path.waypoints.iter().enumerate() {
            let d = (w[0] - spec.base[0]).hypot(w[1] - spec.base[1]);
            assert!(
                d < reach,
                "{name}: waypoint {k} {w:?} is {d:.3} m from the base, beyond the reach {reach} m"
            );
            assert!(
                w[1] > spec.ground_y,
                "{name}: waypoint {k} {w:?} below ground_y = {}",
                spec.ground_y
            );
            if !exempt {
                assert!(
                    w[1] >= bound,
                    "{name}: waypoint {k} {w:?} below ground_y + clearance = {bound}"
                );
            }
        }
        if exempt {
            // The exemption must mean something: some waypoint is below it,
            // and the boom foot itself is above it.
            assert!(
                path.waypoints.iter().any(|w| w[1] < bound),
                "{name}: listed as going below the clearance level but never does"
            );
            assert!(
                spec.base[1] > bound,
                "{name}: boom foot below the clearance level"
            );
        }
    }
}

/// Where a problem gives its start pose (`planner.alpha_start`), the static
/// (deflected) tip of that pose is the path's first waypoint (the `flex`
/// planner puts the static tip on the path), within 1 mm.
#[test]
fn alpha_start_static_tip_is_first_waypoint() {
    let mut seen = 0;
    for dir in problem_folders() {
        let name = name_of(&dir);
        let spec = load(&dir);
        let Some(a0) = spec.planner.alpha_start.clone() else {
            continue;
        };
        seen += 1;
        let model = Model::new(&spec).unwrap();
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &a0).unwrap();
        let t = tip(&model, &st.z);
        let w = read_path(&dir.join("path.csv")).unwrap().waypoints[0];
        let e = (t[0] - w[0]).hypot(t[1] - w[1]);
        assert!(e < 1e-3, "{name}: static tip {t:?} is {e:.4} m from {w:?}");
    }
    assert!(seen >= 1, "paper-2arm gives alpha_start");
}

/// The seed paper's example: l = 5, 4 m; m = 1000, 800 kg; initial absolute
/// angles 1.48, 1.05 rad (relative 1.48, -0.43); gains 76, 45 read as kN/rad.
#[test]
fn paper_example_values() {
    let spec = load(&problems_dir().join("paper-2arm"));
    assert_eq!(spec.links.len(), 2);
    assert_eq!(spec.links[0].length, 5.0);
    assert_eq!(spec.links[1].length, 4.0);
    assert_eq!(spec.links[0].mass, 1000.0);
    assert_eq!(spec.links[1].mass, 800.0);
    assert!(spec.links.iter().all(|l| l.point_masses.is_empty()));
    let a0 = spec.planner.alpha_start.clone().unwrap();
    assert!((a0[0] - 1.48).abs() < 1e-12);
    assert!((a0[0] + a0[1] - 1.05).abs() < 1e-12);
    for l in &spec.links {
        let c = l.control.unwrap();
        assert_eq!((c.kp, c.kd), (76_000.0, 45_000.0));
    }
    assert_eq!(spec.timing.duration, 5.0);
    assert_eq!(spec.simulation.dt_output, 0.005);
}

/// The 42 m problems use the default boom: only ground_y / clearance (the
/// wall problem), [timing], [simulation] and [check] may differ.
#[test]
fn pump_42m5_problems_use_the_default_boom() {
    let d = default_boom();
    for name in DEFAULT_BOOM_COPIES {
        let s = load(&problems_dir().join(name));
        assert_eq!(
            s.links, d.links,
            "{name}: links differ from the default boom"
        );
        assert_eq!(s.base, d.base, "{name}");
        assert_eq!(s.gravity, d.gravity, "{name}");
        assert_eq!(s.beam_kinematics, d.beam_kinematics, "{name}");
        assert_eq!(s.hydraulics, d.hydraulics, "{name}");
        assert_eq!(s.limits, d.limits, "{name}");
        assert_eq!(s.planner, d.planner, "{name}");
    }
}
