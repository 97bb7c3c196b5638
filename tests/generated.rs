//! Generated problems (`boomplan::generate`): certified feasible ones plan
//! within the bar (checked from recomputed statics at the planned poses),
//! a few run `solve` through the binary, the infeasible kinds are refused
//! with the certificate's numbers.

mod common;

use boomplan::generate::{Expect, Kind, Problem, problem};
use boomplan::hydraulics::actuator::available_force;
use boomplan::model::Model;
use boomplan::model::kinematics::{joint_positions, tip};
use boomplan::model::statics::equilibrium;
use boomplan::plan::ik::PlannerSettings;
use std::process::Command;

/// Seed of the set the test draws from.
const SEED: u64 = 1;

/// The first `count` problems of [`SEED`] whose certificate matches `want`.
fn first(count: usize, want: impl Fn(&Problem) -> bool) -> Vec<(usize, Problem)> {
    let mut out = Vec::new();
    for i in 0..400 {
        let p = problem(SEED, i).expect("generator");
        if want(&p) {
            out.push((i, p));
            if out.len() == count {
                break;
            }
        }
    }
    assert_eq!(out.len(), count, "too few problems of the wanted kind");
    out
}

fn feasible(p: &Problem) -> bool {
    matches!(p.expect, Expect::Feasible(_))
}

#[test]
fn certified_problems_plan_within_the_bar() {
    for (i, p) in first(20, feasible) {
        plans_within_the_bar(i, &p);
    }
}

/// Seed 1 problem 158 (a diagonal): the continuation from the planner's
/// first pose dead-ends with joints 3-5 on their lower limits at sample 35;
/// the certificate walks it from another branch, and so must the planner
/// (it refused it as "none joins the path's start without a jump").
#[test]
fn a_dead_end_from_the_first_pose_is_backed_up() {
    let p = problem(SEED, 158).expect("generator");
    assert!(feasible(&p), "problem 158 is certified");
    plans_within_the_bar(158, &p);
}

/// Plan `p` and check every sample from recomputed statics: static tip
/// within 2 mm of its point, joints, strokes, clearance and holding ratios
/// within their limits.
fn plans_within_the_bar(i: usize, p: &Problem) {
    {
        let (pts, pl) = p
            .plan()
            .unwrap_or_else(|e| panic!("problem {i} (seed {}): {e}", p.seed));
        let model = Model::new(&p.spec).unwrap();
        let mut ws = boomplan::model::Workspace::new(&model);
        let set = PlannerSettings::from_spec(&p.spec).unwrap();
        let cyl = boomplan::hydraulics::cylinders(&p.spec).unwrap();
        let ymin = p.spec.ground_y + p.spec.clearance;
        for (k, a) in pl.alpha.iter().enumerate() {
            let st = equilibrium(&model, &mut ws, a).unwrap();
            let t = tip(&model, &st.z);
            let e = (t[0] - pts[k][0]).hypot(t[1] - pts[k][1]);
            assert!(e <= 2e-3, "problem {i} sample {k}: static tip {e} m off");
            for (j, lim) in set.joint_limits.iter().enumerate() {
                assert!(
                    a[j] >= lim[0] - 1e-9 && a[j] <= lim[1] + 1e-9,
                    "problem {i} sample {k}: joint {j} at {} outside {lim:?}",
                    a[j]
                );
            }
            for o in joint_positions(&model, &st.z).iter().skip(1) {
                assert!(
                    o[1] >= ymin - 1e-6,
                    "problem {i} sample {k}: clearance {o:?}"
                );
            }
            for (j, c) in cyl.iter().enumerate() {
                let Some(c) = c else { continue };
                let y = c.geometry.length(a[j]);
                let r = p.spec.links[j].cylinder.as_ref().unwrap().length_range;
                assert!(
                    y >= r[0] - 1e-9 && y <= r[1] + 1e-9,
                    "problem {i} sample {k}: stroke {y} outside {r:?}"
                );
                let f = st.torques[j] / c.geometry.moment_arm(a[j]);
                let (ext, ret) = available_force(&c.params);
                let ratio = if f >= 0.0 { f / ext } else { -f / ret };
                assert!(
                    ratio <= p.spec.limits.force_margin + 1e-6,
                    "problem {i} sample {k}: cylinder {} at {ratio}",
                    j + 1
                );
            }
        }
    }
}

/// Write the problem into a temp dir and run `boomplan solve` on it.
fn solve(p: &Problem) -> (tempfile::TempDir, std::process::Output) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("boom.toml"), p.boom_toml().unwrap()).unwrap();
    std::fs::write(dir.path().join("path.csv"), p.path_csv()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .arg("solve")
        .arg(dir.path().join("path.csv"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    (dir, out)
}

/// report.json of a [`solve`] run in `dir`.
fn report(dir: &tempfile::TempDir) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out").join("report.json")).unwrap(),
    )
    .unwrap()
}

/// The peak sampled force ratio of plan.csv of a [`solve`] run in `dir`.
fn plan_force_ratio(dir: &tempfile::TempDir, p: &Problem) -> f64 {
    common::peak_force_ratio(&dir.path().join("out").join("plan.csv"), p.spec.links.len())
}

/// plan.csv's largest |force ratio| within the force margin (to 0.1 %);
/// `what` leads the message.
fn assert_plan_within_margin(dir: &tempfile::TempDir, p: &Problem, what: &str) {
    let worst = plan_force_ratio(dir, p);
    assert!(
        worst <= p.spec.limits.force_margin * (1.0 + 1e-3),
        "{what}plan.csv force ratio {worst}"
    );
}

/// [`solve`], asserting exit 0 (the stderr in the message), with the
/// report.
fn solve_ok(p: &Problem) -> (tempfile::TempDir, serde_json::Value) {
    let (dir, out) = solve(p);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr).trim()
    );
    let rep = report(&dir);
    (dir, rep)
}

/// The quick set of issue #14: the first 20 certified-feasible problems of
/// [`SEED`] solve through the binary (exit 0) with every sampled force
/// ratio of plan.csv within `limits.force_margin` and the simulated RMS tip
/// error within 0.1 % of the reach. The static tip is checked on the same
/// problems by [`certified_problems_plan_within_the_bar`].
#[test]
fn certified_problems_solve_through_the_binary() {
    let mut failures = Vec::new();
    for (i, p) in first(20, feasible) {
        let (dir, out) = solve(&p);
        if out.status.code() != Some(0) {
            failures.push(format!(
                "problem {i} (seed {}): exit {:?}: {}",
                p.seed,
                out.status.code(),
                String::from_utf8_lossy(&out.stderr).trim()
            ));
            continue;
        }
        let rep = report(&dir);
        let rms = rep["tip_error"]["rms_m"].as_f64().unwrap();
        if rms > 1e-3 * p.reach() {
            failures.push(format!(
                "problem {i} (seed {}): RMS tip error {rms:.4} m above 0.1 % of {:.3} m",
                p.seed,
                p.reach()
            ));
        }
        let worst = plan_force_ratio(&dir, &p);
        if worst > p.spec.limits.force_margin * (1.0 + 1e-3) {
            failures.push(format!(
                "problem {i} (seed {}): plan.csv force ratio {worst:.4} above the margin {}",
                p.seed, p.spec.limits.force_margin
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Seed 1 problem 70 (a certified-feasible problem whose simulated tip
/// error is mostly the boom's bending under the motion's inertia): without
/// the dynamic deflection compensation its RMS tip error was 0.0405 m
/// against the bar of 0.0320 m (0.1 % of the reach); with it (the default)
/// 0.0229 m. Both runs go through the binary, the one without by
/// `[simulation] deflection_compensation = false` in the boom file.
#[test]
fn dynamic_deflection_compensation_brings_a_miss_within_the_bar() {
    let mut p = problem(SEED, 70).expect("generator");
    // the scenario is the time-optimal stop's (a step of s''): without the
    // stop ramp, which removes it on this problem
    p.spec.timing.stop_ramp_periods = 0.0;
    assert!(feasible(&p), "problem 70 is certified");
    let bar = 1e-3 * p.reach();
    let rms = |p: &Problem| {
        let (dir, out) = solve(p);
        let rep = report(&dir);
        (
            out.status.code(),
            rep["tip_error"]["rms_m"].as_f64().unwrap(),
        )
    };
    let (code, on) = rms(&p);
    assert_eq!(code, Some(0), "solves within its tolerances");
    assert!(on <= 0.85 * bar, "RMS {on:.4} m, bar {bar:.4} m");
    let mut off = p.clone();
    off.spec.simulation.deflection_compensation = false;
    let (_, was) = rms(&off);
    assert!(
        was > bar,
        "without the compensation RMS {was:.4} m, bar {bar:.4} m"
    );
}

#[test]
fn infeasible_kinds_are_refused_with_the_certificate() {
    for kind in [Kind::OutOfReach, Kind::BelowGround, Kind::Unholdable] {
        let (i, p) = first(1, |p| {
            p.kind == kind && matches!(p.expect, Expect::Infeasible(_))
        })
        .remove(0);
        let (_dir, out) = solve(&p);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(3),
            "problem {i} ({}): {err}",
            kind.name()
        );
        let want = match kind {
            Kind::OutOfReach => format!("the boom is {:.3} m long", p.reach()),
            Kind::BelowGround => "below the ground".to_string(),
            _ => "no pose holds: the least any pose needs is".to_string(),
        };
        assert!(err.contains(&want), "problem {i} ({}): {err}", kind.name());
    }
}

/// Simulated joint angles of `sim.csv` (columns `alpha_1..n`) and the
/// farthest any goes past the boom's range `ranges` (rad, negative:
/// inside).
fn farthest_past(sim: &std::path::Path, ranges: &[Option<[f64; 2]>]) -> f64 {
    let text = std::fs::read_to_string(sim).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<(usize, [f64; 2])> = ranges
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let r = (*r)?;
            let c = head.iter().position(|h| *h == format!("alpha_{}", i + 1))?;
            Some((c, r))
        })
        .collect();
    assert_eq!(
        cols.len(),
        ranges.iter().flatten().count(),
        "sim.csv columns"
    );
    let mut past = f64::NEG_INFINITY;
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
        for &(c, [lo, hi]) in &cols {
            past = past.max(lo - v[c]).max(v[c] - hi);
        }
    }
    past
}

/// Generated problems whose plan put a joint on its limit, so that the
/// tracking carried the simulated joint past its range by more than the
/// judge's 5 mrad (`joint_margin = 0`, the planner on the limits): seed 2
/// problem 66 (joint 4 at -1.9568 rad at t = 1.33 s, 6.8 mrad past
/// [-1.95, 0.10]) and seed 1 problem 185 (joint 1, 8.0 mrad past at
/// t = 30.02 s). With the planner's `joint_margin` they solve (exit 0) with
/// every simulated joint inside its range.
#[test]
fn joints_planned_inside_the_margin_stay_in_range_when_simulated() {
    for (seed, i) in [(2, 66), (1, 185)] {
        let p = problem(seed, i).expect("generator");
        let (dir, out) = solve(&p);
        assert_eq!(
            out.status.code(),
            Some(0),
            "problem {i} (seed {seed}): {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
        let ranges: Vec<Option<[f64; 2]>> = p.spec.links.iter().map(|l| l.joint_range()).collect();
        let past = farthest_past(&dir.path().join("out").join("sim.csv"), &ranges);
        assert!(
            past <= 0.0,
            "problem {i} (seed {seed}): a simulated joint {:.2} mrad past its range",
            1e3 * past
        );
    }
}

/// Seed 2 problem 176 (a line whose first pose holds cylinder 4 at 80 % of
/// its retracting force): the onset's acceleration steps rang the boom and
/// the simulated cylinder 4 reached 85.5 % at t = 0.25 s, above the 0.85
/// margin (exit 1, 6.05 s motion). The onset's acceleration capped where
/// the flexible inverse dynamics exceed the margin, it solves (exit 0) with
/// every plan.csv force ratio within the margin and the motion less than
/// 10 % longer.
#[test]
fn an_onset_force_excess_is_answered_at_the_onset() {
    let mut p = problem(2, 176).expect("generator");
    // the scenario is the time-optimal stop's (a step of s''): without the
    // stop ramp, which removes it on this problem
    p.spec.timing.stop_ramp_periods = 0.0;
    let (dir, rep) = solve_ok(&p);
    assert_plan_within_margin(&dir, &p, "");
    let t = rep["timing"]["duration_s"].as_f64().unwrap();
    assert!(t < 1.1 * 6.05, "motion {t} s");
}

/// Seed 1 problem 134 (a polyline with a 125 deg corner at (5.848, 29.742)
/// m, which the resampler leaves sharp): the law crossed it at 0.34 m/s,
/// the joint path's bend became a 0.4 s pulse of joint accelerations near
/// the second mode's period, the boom rang at 1.1-2 Hz and the simulated
/// cylinder 6 reached 111.2 % of its available force at t = 26.87 s (exit
/// 1; plan.csv 60 % there). With the sharp corners crossed at a crawl it
/// solves (exit 0) with the RMS tip error within 0.1 % of the reach, and
/// the planned tip passes the corner below 0.15 m/s (`s'` from plan.csv's
/// `s` column, within 0.05 m of the corner).
#[test]
fn a_sharp_corner_is_crossed_at_a_crawl() {
    let p = problem(1, 134).expect("generator");
    assert!(feasible(&p), "problem 134 is certified");
    let (dir, rep) = solve_ok(&p);
    let rms = rep["tip_error"]["rms_m"].as_f64().unwrap();
    assert!(rms <= 1e-3 * p.reach(), "RMS {rms} m");
    let text = std::fs::read_to_string(dir.path().join("out").join("plan.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (ct, cs, cx, cy) = (col("t"), col("s"), col("tip_x"), col("tip_y"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    let corner = p.waypoints[1];
    assert!(
        (corner[0] - 5.848).abs() < 1e-3 && (corner[1] - 29.742).abs() < 1e-3,
        "the problem is the one described: corner at {corner:?}"
    );
    let mut near = 0;
    let mut fastest: f64 = 0.0;
    for w in rows.windows(2) {
        let d = (w[0][cx] - corner[0]).hypot(w[0][cy] - corner[1]);
        if d < 0.05 {
            near += 1;
            fastest = fastest.max((w[1][cs] - w[0][cs]) / (w[1][ct] - w[0][ct]));
        }
    }
    assert!(near > 10, "{near} samples near the corner");
    assert!(fastest < 0.15, "the tip passes the corner at {fastest} m/s");
}

/// Seed 1 problem 172 (a six-section 51 m boom): the shaped law's steps of
/// `s''` in the final stop rang the joints-held mode near 1.5 Hz, and the
/// inverse dynamics needed 93.2 % of cylinder 6 at t = 17.47 s (the
/// simulated run 88.5 %, exit 1, 20.39 s motion) against the 0.85 margin;
/// the slow-downs of every force row did not remove it. Smoothed over one
/// period of that mode it solves (exit 0) with every plan.csv force ratio
/// within the margin and the motion less than 5 % longer.
#[test]
fn ringing_after_the_onset_is_smoothed_away() {
    let p = problem(SEED, 172).expect("generator");
    assert!(feasible(&p), "problem 172 is certified");
    let (dir, rep) = solve_ok(&p);
    assert_plan_within_margin(&dir, &p, "");
    let t = rep["timing"]["duration_s"].as_f64().unwrap();
    assert!(t < 1.05 * 20.39, "motion {t} s");
}

/// Seed 3 problem 125 (a five-section 28 m boom, cylinder 5 holding 69 %
/// of its retracting force at the end): the shaped law's final stop rang
/// the 2.0 Hz joints-held mode, plan.csv's flexible inverse dynamics
/// swinging cylinder 5 to 77 % (within the 0.85 margin, so the re-timing
/// left the law) but the simulated run to 88.0 % at t = 12.85 s (exit 1,
/// tip error max 68 mm, 13.65 s motion). Timed again with every law
/// smoothed over one period of the mode ringing at the simulated peak, it
/// solves (exit 0) with every simulated force ratio within the margin, the
/// tip error max below 40 mm and the motion less than 10 % longer (14.58 s,
/// 71.8 %, since the off-nominal closed-loop modes damped below 0.3, here
/// 1.21 Hz at `zeta` 0.23, are held at the nominal ratio: EI2 0.539 Hz
/// instead of a shorter stage, the first law longer too; 5 % before).
#[test]
fn a_force_excess_only_the_simulation_shows_is_timed_again() {
    let mut p = problem(3, 125).expect("generator");
    // the scenario is the time-optimal stop's (a step of s''): without the
    // stop ramp, which removes it on this problem
    p.spec.timing.stop_ramp_periods = 0.0;
    assert!(feasible(&p), "problem 125 is certified");
    let (dir, rep) = solve_ok(&p);
    let notes = rep["timing"]["notes"].to_string();
    assert!(notes.contains("timed again"), "{notes}");
    let worst = sim_force_ratio(&dir, &p);
    let margin = p.spec.limits.force_margin;
    assert!(
        worst > 0.5 && worst <= margin * (1.0 + 1e-3),
        "simulated force ratio {worst}"
    );
    let max = rep["tip_error"]["max_m"].as_f64().unwrap();
    assert!(max < 0.04, "tip error max {max} m");
    let t = rep["timing"]["duration_s"].as_f64().unwrap();
    assert!(t < 1.10 * 13.65, "motion {t} s");
}

/// The largest simulated `|force ratio|` in sim.csv of `dir`'s solve of `p`
/// (each cylinder's force against its available force in that direction).
fn sim_force_ratio(dir: &tempfile::TempDir, p: &Problem) -> f64 {
    let cyl = boomplan::hydraulics::cylinders(&p.spec).unwrap();
    let text = std::fs::read_to_string(dir.path().join("out").join("sim.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut worst: f64 = 0.0;
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
        for (j, c) in cyl.iter().enumerate() {
            let Some(c) = c else { continue };
            let k = head
                .iter()
                .position(|h| *h == format!("force_{}", j + 1))
                .unwrap();
            let (ext, ret) = available_force(&c.params);
            let f = v[k];
            worst = worst.max(if f >= 0.0 { f / ext } else { -f / ret });
        }
    }
    worst
}

/// Seed 6 problem 80 (a five-section 33 m boom whose end pose holds cylinder
/// 4 at 83 % of its force, 2 % under the margin): the final stop rang it,
/// plan.csv's flexible inverse dynamics reaching 85.6 % (let through to be
/// judged in the simulation) and the simulated run 86.6 % at t = 8.09 s
/// (exit 1). Timed again from the simulated excess, every law smoothed over
/// one period of the mode ringing there, it solved with every simulated
/// force ratio within the margin. Since the off-nominal closed-loop modes
/// damped below 0.3 (here 0.956 Hz at `zeta` 0.26) are held at the nominal
/// ratio, its shaper (EI3 0.926 Hz, span 2.21 s) keeps the first law's
/// simulated run at 83.6 %, within the margin, and it is not timed again:
/// the test holds the outcome, either way; the re-timing itself is
/// `a_force_excess_only_the_simulation_shows_is_timed_again`'s.
#[test]
fn a_stop_ringing_the_plan_past_the_margin_solves_within_it() {
    let mut p = problem(6, 80).expect("generator");
    // the scenario is the time-optimal stop's (a step of s''): without the
    // stop ramp, which removes it on this problem
    p.spec.timing.stop_ramp_periods = 0.0;
    assert!(feasible(&p), "problem 80 is certified");
    let (dir, _rep) = solve_ok(&p);
    let worst = sim_force_ratio(&dir, &p);
    assert!(
        worst > 0.8 && worst <= p.spec.limits.force_margin * (1.0 + 1e-3),
        "simulated force ratio {worst}"
    );
}

/// Seed 4 problem 133 (a six-section 23 m boom, a column): without pilot
/// damping its counterbalance valves chattered at 8 Hz on joints 3 and 4
/// (cylinder 4 at 102.5 %, RMS 37 mm against a 23 mm bar); with the default
/// `pilot_damping_s` it solves within its tolerances.
#[test]
fn counterbalance_valves_with_pilot_damping_do_not_chatter() {
    let p = problem(4, 133).expect("generator");
    assert!(feasible(&p), "problem 133 is certified");
    let (dir, rep) = solve_ok(&p);
    let worst = sim_force_ratio(&dir, &p);
    assert!(
        worst <= p.spec.limits.force_margin * (1.0 + 1e-3),
        "{worst}"
    );
    let rms = rep["tip_error"]["rms_m"].as_f64().unwrap();
    assert!(rms < 1e-3 * p.reach(), "RMS {rms} m");
}

/// Heavy seed 4 (`generate::heavy_problem`, loads near the cylinders'
/// limits): on problem 166 the continuation sample by sample and its back-up
/// dead-end ("the pose reached from the previous sample needs 85-94 % ...
/// none joins the path's start without a jump", refused with exit 3); on
/// problem 185 the first line search failed on 3.5e-9 of projection noise
/// in a holding ratio (exit 4, "numerical failure after 1 iterations").
/// Both certified: with the walked warm start (the certificate's
/// least-ratio walk) and the line search's ratio noise bound they solve
/// (exit 0) with every sampled force ratio of plan.csv within the margin
/// (0.806 and 0.844 of 0.85).
#[test]
fn heavy_problems_the_continuation_dead_ends_on_are_walked() {
    heavy_problems_solve_within_the_margin(4, &[166, 185]);
}

/// Heavy seed 4 problem 80 (certified; the continuation and its back-up
/// dead-end, so the planner starts from the walked warm start, whose
/// samples are projected to the path tolerance only): the line search's
/// trials, projected to 1e-10 m, came back 1.97e-6 higher in a holding
/// ratio held above the load limit at every step length, and the first
/// line search failed (exit 4, "numerical failure after 1 iterations").
/// With the iterate projected as the trials are it solves (exit 0) with
/// the static tips within the bar and the simulated RMS tip error within
/// 0.1 % of the reach.
#[test]
fn a_walked_start_at_the_path_tolerance_is_stepped_from() {
    let p = boomplan::generate::heavy_problem(4, 80).expect("generator");
    assert!(feasible(&p), "heavy problem 80 is certified");
    plans_within_the_bar(80, &p);
    let (_, rep) = solve_ok(&p);
    let rms = rep["tip_error"]["rms_m"].as_f64().unwrap();
    assert!(rms < 1e-3 * p.reach(), "RMS {rms} m");
}

/// RMS (m) over sim.csv of a [`solve`] run in `dir` of the simulated tip's
/// distance to the polyline `w`.
fn rms_to_polyline(dir: &tempfile::TempDir, w: &[[f64; 2]]) -> f64 {
    let text = std::fs::read_to_string(dir.path().join("out").join("sim.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| h.trim() == n).unwrap();
    let (ix, iy) = (col("tip_x"), col("tip_y"));
    let (mut sum, mut n) = (0.0, 0usize);
    for l in lines {
        let c: Vec<f64> = l.split(',').map(|v| v.trim().parse().unwrap()).collect();
        let p = [c[ix], c[iy]];
        let d = w
            .windows(2)
            .map(|s| {
                let (a, b) = (s[0], s[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let u = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy))
                    .clamp(0.0, 1.0);
                (p[0] - a[0] - u * dx).hypot(p[1] - a[1] - u * dy)
            })
            .fold(f64::INFINITY, f64::min);
        sum += d * d;
        n += 1;
    }
    (sum / n as f64).sqrt()
}

/// Digitised problems (`generate::digitised`: the path redigitised every
/// 0.05-0.5 m with 1-10 mm of noise, the certificate on the clean path):
/// the first 4 certified ones of [`SEED`] solve (exit 0) with the
/// simulated tip within 0.1 % of the reach (RMS) of the CLEAN path, the
/// conditioned path within `planner.path_tolerance` of every waypoint, and
/// the motion within 1.2 times the clean problem's.
#[test]
fn digitised_problems_solve_like_the_clean_ones() {
    let mut failures = Vec::new();
    let mut found = 0;
    for i in 0..100 {
        let p = boomplan::generate::digitised(SEED, i).expect("generator");
        if !feasible(&p) {
            continue;
        }
        found += 1;
        let d = p.digitiser.clone().expect("digitised");
        let (dir, rep) = solve_ok(&p);
        let (_, clean) = solve_ok(&problem(SEED, i).unwrap());
        let rms = rms_to_polyline(&dir, &d.clean);
        let dev = rep["path"]["max_deviation_m"].as_f64().unwrap();
        let ratio = rep["timing"]["duration_s"].as_f64().unwrap()
            / clean["timing"]["duration_s"].as_f64().unwrap();
        let what = format!(
            "problem {i} (every {:.3} m, {:.1} mm noise)",
            d.spacing,
            1e3 * d.sigma
        );
        if rms > 1e-3 * p.reach() {
            failures.push(format!("{what}: RMS to the clean path {rms:.4} m"));
        }
        if dev > p.spec.planner.path_tolerance || dev <= 0.0 {
            failures.push(format!("{what}: conditioned within {dev} m"));
        }
        if ratio > 1.2 {
            failures.push(format!("{what}: motion {ratio:.3} x the clean path's"));
        }
        if found == 4 {
            break;
        }
    }
    assert_eq!(found, 4);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Heavy seed 5 problems 126 (a column, supply 234.3 bar) and 140 (a line,
/// 129.3 bar), certified with worst holding ratios 0.784 and 0.834: the
/// certificate's walk reached point 0 with a pose within the margin, but
/// the first pose's search (3 neutral variants and 16 seeded starts, each a
/// local descent) found none and refused both at waypoint 0 ("the least any
/// pose needs is 93.3 % of cylinder 5" / "94.3 % of cylinder 4"; the least
/// ratio at waypoint 0 is 0.736 / 0.470). With the wider search before a
/// refusal (and the walk behind it) they solve (exit 0) with every sampled
/// force ratio of plan.csv within the margin.
#[test]
fn a_first_pose_the_certificate_holds_is_found_before_a_refusal() {
    heavy_problems_solve_within_the_margin(5, &[126, 140]);
}

/// Heavy seed 5 problem 2 (a line on a 6-section boom, certified with a
/// worst ratio of 0.845): the continuation, its back-up and the greedy
/// least-ratio walk from the first pose all follow the poses nearest the
/// previous one to the edge of those that hold, where at 17 of 30 points
/// the nearest needs 85.8 % and the next within the margin is 0.54 rad
/// away (refused with exit 3, "none joins the path's start without a
/// jump"). The walk over several branches at once keeps the least-ratio
/// search's branch too and solves it (exit 0) within the margin.
#[test]
fn a_walk_that_closes_at_the_edge_of_the_holding_poses_is_branched() {
    heavy_problems_solve_within_the_margin(5, &[2]);
}

/// Heavy problems `problems` of `seed`: certified, planned within the bar,
/// solved (exit 0) with every sampled force ratio of plan.csv within the
/// margin.
fn heavy_problems_solve_within_the_margin(seed: u64, problems: &[usize]) {
    for &i in problems {
        let p = boomplan::generate::heavy_problem(seed, i).expect("generator");
        assert!(feasible(&p), "heavy problem {i} is certified");
        plans_within_the_bar(i, &p);
        let (dir, _) = solve_ok(&p);
        assert_plan_within_margin(&dir, &p, &format!("heavy problem {i}: "));
    }
}

/// Heavy seed 6 problem 122: the planner's load rows held at its samples
/// (holding ratios 0.80), but the joint path between samples s = 1.40 and
/// 1.50 m, where joint 6 reverses, carried the holding ratio to 0.83, and
/// the simulation took cylinder 6 to 85.4 % (exit 1). A sample is now
/// inserted where the path between two rises more than 2e-3 above them
/// and the plan solved again: it solves (exit 0, the simulated forces
/// within the margin; plan.csv's flexible inverse dynamics peak at 0.87,
/// ringing reported as a warning).
///
/// With the shortest shaped law and the insertion on the path's own curve
/// its plan changed and it exited 1 again, for another cause: in the settle
/// window joint 6, held 3 mm from its stroke end at -1.94 rad, crept 0.034
/// rad off the plan with the spool retracting against its error (final tip
/// error 0.239 m against the 0.238 m run limit): there the holding force
/// falls as the stroke grows (an adverse stroke stiffness `k_F`, about
/// `1 / r^2` near a folded limit) and the load-pressure feedback's static
/// part outweighed the position gain (docs/decisions.md, "Load-pressure
/// feedback near a folded limit"). The feedback gain is now scheduled on
/// the plan's holding stiffness (`[simulation] pressure_feedback_schedule`,
/// `K_F,eff = min(K_F, beta (K_p / r_ref) F_ext / max(0, -k_F))`): it
/// solves again (RMS 1.7 mm).
#[test]
fn a_holding_ratio_rising_between_samples_is_planned_at_a_new_sample() {
    let p = boomplan::generate::heavy_problem(6, 122).expect("generator");
    assert!(feasible(&p), "heavy problem 122 is certified");
    plans_within_the_bar(122, &p);
    solve_ok(&p);
}

/// Heavy seed 6 problem 150 (six sections, a line, supply 263.8 bar,
/// certified with a worst holding ratio of 0.820): the plan met the margin
/// (plan.csv 84.3 %) but in the simulation cylinder 5, holding 0.78 of its
/// retracting force in the final stop with its inflow chamber at the supply
/// pressure, swung with the ringing to 97.5 % (exit 1), also after the law
/// was smoothed for the ringing. The law is now slowed where the simulation
/// exceeded the margin and simulated again: it solves (exit 0, the
/// simulated force within the margin).
#[test]
fn a_simulated_force_excess_is_slowed_where_it_occurs() {
    heavy_problems_solve_within_the_margin(6, &[150]);
}

/// Heavy seed 6 problem 23 (six sections, 18 m, a 2.15 m line, supply
/// 147.6 bar): the optimal law's reachability pass came to rest one grid
/// interval before the path's end (cylinder 1's `b s'^2` at the point
/// before needed the whole deceleration into it), two neighbouring points
/// at rest, and `solve` exited 4 ("speed zero on [2.053, 2.151] m"). The
/// passes now keep interior points off rest when that happens: it solves
/// (exit 0) within the margin.
#[test]
fn a_law_that_rests_before_the_end_is_timed_again_off_rest() {
    heavy_problems_solve_within_the_margin(6, &[23]);
}

/// Heavy seed 13 problem 105 (a diagonal, supply 211.5 bar, certified with
/// a worst ratio of 0.829): the continuation dead-ends at sample 27 (85.9 %
/// of cylinder 5), and the walk over several branches ended at its first
/// point: the least-ratio searches there found only poses past the margin
/// (0.976), while the certificate reached that point from the far end. The
/// walk over several branches now also walks backwards from the last
/// point: it plans within the bar.
#[test]
fn a_walk_whose_first_point_the_searches_miss_is_walked_from_the_end() {
    let p = boomplan::generate::heavy_problem(13, 105).expect("generator");
    assert!(feasible(&p), "heavy problem 105 is certified");
    plans_within_the_bar(105, &p);
}

/// Heavy seed 13 problem 18 (a polyline, supply 100.5 bar, certified with a
/// worst ratio of 0.843): the continuation dead-ends at sample 90 (85.2 %
/// of cylinder 5) and the walk over several branches from the first point
/// ended at point 11 (none of its branches went on within the margin and
/// the step, least ratio 0.851). Walked backwards from the last point, the
/// branches join the whole path: it plans within the bar.
#[test]
fn a_walk_that_ends_mid_path_is_walked_from_the_end() {
    let p = boomplan::generate::heavy_problem(13, 18).expect("generator");
    assert!(feasible(&p), "heavy problem 18 is certified");
    plans_within_the_bar(18, &p);
}

/// Heavy seed 13 problem 131 (a line, 6 sections, supply 224.1 bar,
/// certified with a worst ratio of 0.850): the continuation dead-ends at
/// sample 38 (87.3 % of cylinder 6); the walked start's back-up from 8
/// seeded starts at either end found no walk that goes through, and the
/// walk over several branches ended at point 27 both ways (least ratio
/// 0.881). From 24 starts it plans within the bar.
#[test]
fn a_walk_the_certificate_backs_up_from_more_branches_is_found() {
    let p = boomplan::generate::heavy_problem(13, 131).expect("generator");
    assert!(feasible(&p), "heavy problem 131 is certified");
    plans_within_the_bar(131, &p);
}

/// Heavy seed 13 problem 196 (3 sections, 38 m, a tip mass, a low line,
/// supply 303.7 bar, certified with a worst ratio of 0.816): every cylinder
/// retracts, the middle one against 0.4 of its retracting force with its
/// return edge passing 1.6 times the inflow. Planned at the speed whose
/// steady metering opened its spool 90 %, the spool sat at -0.9 for 2.5 s,
/// the first mode rang through the motion undamped (76, 49, 53 mm at 2.5, 3.9, 5.3 s) and
/// the RMS tip error was 42.5 mm against the 38.3 mm bar (exit 1). With the
/// default `[limits] flow_margin` (0.8 of the valve's flow at the load) it
/// solves within the bar (RMS 16.0 mm, motion 9.11 -> 10.05 s).
#[test]
fn a_plan_that_leaves_the_feedback_a_fifth_of_the_spool_damps_its_ringing() {
    heavy_problems_solve_within_the_margin(13, &[196]);
}
