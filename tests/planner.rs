//! Planner (path to joint angles) against independent computations: the
//! model's own statics and kinematics, closed-form two-link inverse
//! kinematics, the cylinder geometry.
#![allow(clippy::needless_range_loop)]

mod common;

use boomplan::Error;
use boomplan::geometry::CylinderGeometry;
use boomplan::model::{Model, Workspace, dynamics, kinematics, statics};
use boomplan::plan::ik::{PlannerKind, PlannerSettings, SolveStatus, plan};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// Five sections, 42.5 m, two modes each, a cylinder on joint 1 (stroke
/// limits), joint limits elsewhere, ground at 0 with 0.5 m clearance.
const BOOM5: &str = r#"
name = "test-42m5"
gravity = 9.81
base = [0.0, 3.2]
ground_y = 0.0
clearance = 0.5
[[links]]
name = "A"
length = 9.5
mass = 2400.0
ei = 2.0e9
point_masses = [{ x = 9.5, mass = 200.0 }]
joint_limits = [-0.2, 1.6]
  [links.cylinder]
  parent_point = [0.6, -1.2]
  link_point = [2.6, -0.35]
  length_range = [2.2, 3.7]
  bore_mm = 220.0
  rod_mm = 140.0
  valve_flow_lpm = 120.0
[[links]]
name = "B"
length = 8.8
mass = 1800.0
ei = 1.0e9
point_masses = [{ x = 8.8, mass = 150.0 }]
joint_limits = [-2.8, 0.3]
[[links]]
name = "C"
length = 8.4
mass = 1300.0
ei = 5.0e8
point_masses = [{ x = 8.4, mass = 120.0 }]
joint_limits = [-0.3, 2.8]
[[links]]
name = "D"
length = 8.0
mass = 900.0
ei = 2.5e8
point_masses = [{ x = 8.0, mass = 90.0 }]
joint_limits = [-2.8, 2.8]
[[links]]
name = "E"
length = 7.8
mass = 600.0
ei = 1.2e8
point_masses = [{ x = 7.8, mass = 250.0 }]
joint_limits = [-2.8, 2.8]
"#;

fn boom5() -> common::Boom {
    common::Boom::new(&common::spec(BOOM5))
}

/// Points every `h` m along the polyline `wp`, and the waypoint index of the
/// samples that sit on a waypoint.
fn resample(wp: &[[f64; 2]], h: f64) -> (Vec<[f64; 2]>, Vec<Option<usize>>) {
    let mut pts = vec![wp[0]];
    let mut idx = vec![Some(0)];
    for (w, s) in wp.windows(2).enumerate() {
        let len = (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]);
        let m = (len / h).ceil().max(1.0) as usize;
        for j in 1..=m {
            let t = j as f64 / m as f64;
            pts.push([
                s[0][0] + t * (s[1][0] - s[0][0]),
                s[0][1] + t * (s[1][1] - s[0][1]),
            ]);
            idx.push(if j == m { Some(w + 1) } else { None });
        }
    }
    (pts, idx)
}

/// The static tip and joint positions by the model's own statics.
fn static_pose(m: &Model, alpha: &[f64]) -> (Vec<f64>, Vec<[f64; 2]>) {
    let mut ws = Workspace::new(m);
    let st = statics::equilibrium(m, &mut ws, alpha).unwrap();
    let pts = kinematics::joint_positions(m, &st.z);
    (st.z, pts)
}

fn path5() -> Vec<[f64; 2]> {
    vec![[22.0, 18.0], [30.0, 12.0], [34.0, 4.0], [26.0, 2.0]]
}

#[test]
fn flex_static_tip_on_path_limits_clearance_and_continuity() {
    let m = boom5();
    let mut s = PlannerSettings::from_spec(&m.spec).unwrap();
    // ground_y = 0, clearance 0.5 from the boom file; lift the ground to
    // tighten the clearance near the last (2 m high) waypoint.
    s.ground_y = 1.0;
    // Joint 1's cylinder would need 0.95 of its force on this path; the
    // holding rows (tests below) would bend the plan, so this test plans
    // without them.
    s.cylinders.clear();
    let (pts, wi) = resample(&path5(), 0.25);
    let p = plan(&m, &pts, None, &wi, &s, PlannerKind::Flex).unwrap();
    assert_eq!(p.status, SolveStatus::Converged, "{:?}", p.status);
    assert!(p.max_position_residual_m < s.tol_position);
    let cyl = m.spec.links[0].cylinder.as_ref().unwrap();
    let geo = CylinderGeometry {
        a: cyl.parent_point,
        b: cyl.link_point,
        y_min: cyl.length_range[0],
        y_max: cyl.length_range[1],
    };
    let ymin = s.ground_y + s.clearance;
    let mut worst: f64 = 0.0;
    let mut min_y = f64::INFINITY;
    for (k, a) in p.alpha.iter().enumerate() {
        let (z, jp) = static_pose(&m, a);
        let tip = jp[m.n];
        let d = (tip[0] - pts[k][0]).hypot(tip[1] - pts[k][1]);
        worst = worst.max(d);
        for (i, l) in m.spec.links.iter().enumerate() {
            let lim = l.joint_limits.unwrap();
            assert!(
                a[i] >= lim[0] - 1e-12 && a[i] <= lim[1] + 1e-12,
                "joint {i} at sample {k}"
            );
        }
        let y = geo.length(a[0]);
        assert!(
            y >= cyl.length_range[0] - 1e-9 && y <= cyl.length_range[1] + 1e-9,
            "stroke {y}"
        );
        for q in &jp[1..] {
            min_y = min_y.min(q[1]);
        }
        // reported statics agree with the model's
        for (zi, zr) in z.iter().zip(&p.z_static[k]) {
            assert!((zi - zr).abs() < 1e-9);
        }
    }
    assert!(worst < 1e-3, "static tip off the path by {worst} m");
    assert!(min_y >= ymin - 1e-6, "clearance: lowest joint at {min_y} m");
    eprintln!(
        "lowest joint {:.4} m above ground (least allowed {:.4} m)",
        min_y - s.ground_y,
        s.clearance
    );
    // Continuity: joint steps bounded by a multiple of the spacing.
    let h = 0.25;
    let lmin = 7.8;
    for k in 1..p.alpha.len() {
        for i in 0..m.n {
            let d = (p.alpha[k][i] - p.alpha[k - 1][i]).abs();
            assert!(d <= 2.0 * h / lmin, "jump {d} rad at sample {k}, joint {i}");
        }
    }
    eprintln!(
        "flex: {} samples, {} SQP iterations, {} QP iterations, residual {:.2e} m, independent {:.2e} m, {:.3} s",
        pts.len(),
        p.iterations,
        p.qp_iterations,
        p.max_position_residual_m,
        worst,
        p.wall_time_s
    );
}

#[test]
fn two_link_rigid_equals_closed_form_ik() {
    let m = common::chain(2, 2, 9.81, "inextensible", 1e8);
    let (l1, l2) = (m.links[0].length, m.links[1].length);
    let mut s = PlannerSettings::new(2);
    s.joint_limits = vec![[-3.0, 3.0], [-3.0, 3.0]];
    // 71 samples (solved directly) and 234 (through the coarse level); the
    // tip rows leave no freedom at any sample.
    for spacing in [0.1, 0.03] {
        let (pts, wi) = resample(&[[5.0, 3.0], [3.0, 5.5], [1.5, 2.0]], spacing);
        let p = plan(&m, &pts, None, &wi, &s, PlannerKind::Rigid).unwrap();
        assert_eq!(p.status, SolveStatus::Converged);
        assert_eq!(
            p.coarse_iterations > 0,
            pts.len() > 100,
            "{} samples",
            pts.len()
        );
        let branch = p.alpha[0][1].signum();
        for (k, a) in p.alpha.iter().enumerate() {
            let (x, y) = (pts[k][0] - m.base[0], pts[k][1] - m.base[1]);
            let c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
            let a2 = branch * c2.acos();
            let a1 = y.atan2(x) - (l2 * a2.sin()).atan2(l1 + l2 * a2.cos());
            assert!((a[0] - a1).abs() < 1e-6, "sample {k}: {} vs {a1}", a[0]);
            assert!((a[1] - a2).abs() < 1e-6, "sample {k}: {} vs {a2}", a[1]);
        }
    }
}

/// The default boom along the slab line of `benches/planner.rs` (500
/// samples, through the coarse level): a KKT point to the default
/// tolerance, on the path, at the objective the converged SQP reaches
/// (flex 1.2876, rigid 1.2422; the SQP whose stopping rule fired on
/// non-descent steps stopped at 6.25 and 5.53).
#[test]
fn default_boom_slab_line_reaches_a_kkt_point() {
    let spec = boomplan::config::default_boom();
    let m = Model::new(&spec).unwrap();
    let s = PlannerSettings::from_spec(&spec).unwrap();
    let n = 500;
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|k| [32.0 - 14.0 * k as f64 / (n - 1) as f64, 4.5])
        .collect();
    let wi: Vec<Option<usize>> = (0..n).map(|k| (k == 0).then_some(0)).collect();
    for (kind, bound) in [(PlannerKind::Flex, 1.30), (PlannerKind::Rigid, 1.26)] {
        let p = plan(&m, &pts, None, &wi, &s, kind).unwrap();
        eprintln!(
            "slab line {}: {:?}, {} SQP iterations after {} coarse, objective {:.6}, predicted decrease {:.2e}",
            kind.name(),
            p.status,
            p.iterations,
            p.coarse_iterations,
            p.objective,
            p.predicted_decrease
        );
        assert_eq!(p.status, SolveStatus::Converged);
        assert!(p.coarse_iterations > 0);
        assert!(p.predicted_decrease <= s.tol_objective * p.objective);
        assert!(p.max_position_residual_m < s.tol_position);
        assert!(
            p.objective < bound,
            "{} objective {}",
            kind.name(),
            p.objective
        );
        for a in &p.alpha {
            for (i, v) in a.iter().enumerate() {
                let [lo, hi] = s.joint_limits[i];
                assert!(*v >= lo && *v <= hi, "joint {i} at {v}");
            }
        }
    }
}

#[test]
fn flexure_weight_lowers_energy_and_rigid_plan_sags() {
    let m = boom5();
    let mut s = PlannerSettings::from_spec(&m.spec).unwrap();
    let (pts, wi) = resample(&[[24.0, 16.0], [32.0, 10.0]], 0.2);
    s.weights.flexure = 0.01;
    let lo = plan(&m, &pts, None, &wi, &s, PlannerKind::Flex).unwrap();
    s.weights.flexure = 100.0;
    let hi = plan(&m, &pts, None, &wi, &s, PlannerKind::Flex).unwrap();
    let rigid = plan(&m, &pts, None, &wi, &s, PlannerKind::Rigid).unwrap();
    // summed static elastic energy by the model's own statics
    let energy = |p: &boomplan::plan::ik::Plan| -> f64 {
        p.alpha
            .iter()
            .map(|a| dynamics::elastic_energy(&m, &static_pose(&m, a).0))
            .sum()
    };
    let (e_lo, e_hi) = (energy(&lo), energy(&hi));
    assert!(
        e_hi < 0.98 * e_lo,
        "energy {e_hi} J (w_f = 100) vs {e_lo} J (w_f = 0.01)"
    );
    let mut max_flex: f64 = 0.0;
    let mut min_drop = f64::INFINITY;
    let mut max_sag_err: f64 = 0.0;
    for k in 0..pts.len() {
        let (_, jr) = static_pose(&m, &rigid.alpha[k]);
        let rtip_static = jr[m.n];
        let rtip_rigid = kinematics::tip(&m, &m.pack(&rigid.alpha[k], &[]));
        let sag = (rtip_static[0] - rtip_rigid[0]).hypot(rtip_static[1] - rtip_rigid[1]);
        let off = (rtip_static[0] - pts[k][0]).hypot(rtip_static[1] - pts[k][1]);
        min_drop = min_drop.min(pts[k][1] - rtip_static[1]);
        max_sag_err = max_sag_err.max((off - sag).abs());
        let (_, jf) = static_pose(&m, &hi.alpha[k]);
        max_flex = max_flex.max((jf[m.n][0] - pts[k][0]).hypot(jf[m.n][1] - pts[k][1]));
    }
    assert!(
        min_drop > 0.05,
        "rigid plan's static tip only {min_drop} m below the path"
    );
    assert!(max_sag_err < 1e-3);
    assert!(max_flex < 1e-3);
    eprintln!(
        "energy sum {e_lo:.4e} J -> {e_hi:.4e} J; rigid static tip at least {min_drop:.3} m below the path; flex within {max_flex:.2e} m"
    );
}

#[test]
fn infeasible_inputs_name_the_waypoint_and_what_binds() {
    let m = boom5();
    let s = PlannerSettings::from_spec(&m.spec).unwrap();
    // out of reach
    let (pts, wi) = resample(&[[20.0, 10.0], [60.0, 10.0]], 1.0);
    match plan(&m, &pts, None, &wi, &s, PlannerKind::Flex) {
        Err(Error::Infeasible(msg)) => assert!(msg.contains("out of reach"), "{msg}"),
        other => panic!("expected infeasible, got {other:?}"),
    }
    // a tip this low forces joints below their clearance (the tip itself,
    // being on the path, is not held to it): with joints held 9 m above the
    // ground the last 7.8 m link cannot reach 0.2 m (at 0.5 m clearance the
    // per-sample search finds poses that hold the whole line)
    let (pts, wi) = resample(&[[20.0, 10.0], [25.0, 0.2]], 1.0);
    let mut s9 = s.clone();
    s9.clearance = 9.0;
    match plan(&m, &pts, None, &wi, &s9, PlannerKind::Flex) {
        Err(Error::Infeasible(msg)) => {
            assert!(
                msg.contains("waypoint") && msg.contains("clearance of joint"),
                "{msg}"
            )
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
    // a point within reach that narrow joint limits do not allow
    let mut s3 = s.clone();
    s3.joint_limits = vec![
        [0.3, 0.5],
        [-0.6, -0.4],
        [0.2, 0.4],
        [-0.1, 0.1],
        [-0.1, 0.1],
    ];
    let (pts, wi) = resample(&[[30.0, 20.0], [20.0, 25.0]], 0.5);
    match plan(&m, &pts, None, &wi, &s3, PlannerKind::Rigid) {
        Err(Error::Infeasible(msg)) => assert!(msg.contains("limit"), "{msg}"),
        other => panic!("expected infeasible, got {other:?}"),
    }
    // alpha_start outside a joint limit
    let mut s2 = s.clone();
    s2.alpha_start = Some(vec![1.7, -1.0, 1.0, 0.0, 0.0]);
    match plan(
        &m,
        &[[20.0, 10.0]],
        None,
        &[Some(0)],
        &s2,
        PlannerKind::Flex,
    ) {
        Err(Error::Infeasible(msg)) => assert!(msg.contains("joint 1"), "{msg}"),
        other => panic!("expected infeasible, got {other:?}"),
    }
}

#[test]
fn phi_constrains_the_last_link_angle() {
    let m = boom5();
    let s = PlannerSettings::from_spec(&m.spec).unwrap();
    let (pts, wi) = resample(&[[24.0, 14.0], [28.0, 10.0]], 0.25);
    let phi: Vec<Option<f64>> = (0..pts.len())
        .map(|k| if k % 4 == 0 { Some(-1.2) } else { None })
        .collect();
    let p = plan(&m, &pts, Some(&phi), &wi, &s, PlannerKind::Flex).unwrap();
    for (k, ph) in phi.iter().enumerate() {
        if let Some(ph) = ph {
            let (z, _) = static_pose(&m, &p.alpha[k]);
            let mut f = vec![kinematics::Frame::default(); m.n + 1];
            kinematics::frames(&m, &z, &mut f);
            assert!(
                (f[m.n - 1].theta - ph).abs() < 1e-5,
                "sample {k}: {}",
                f[m.n - 1].theta
            );
        }
    }
}

#[test]
fn random_reachable_paths_converge_within_limits() {
    let mut runner = TestRunner::new(Config {
        cases: 12,
        rng_seed: RngSeed::Fixed(20240611),
        failure_persistence: None,
        ..Config::default()
    });
    let strat = (3usize..=6, any::<u64>());
    // (plans, most SQP iterations)
    let counts = std::cell::RefCell::new((0usize, 0usize));
    runner
        .run(&strat, |(n, seed)| {
            // a deterministic boom and joint motion from the seed
            let mut r = seed;
            let mut rnd = || {
                r ^= r << 13;
                r ^= r >> 7;
                r ^= r << 17;
                (r >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut t = String::from("gravity = 9.81\nbase = [0.0, 2.0]\nground_y = -1000.0\n");
            for i in 0..n {
                let l = 3.0 + 6.0 * rnd();
                t += &format!(
                    "[[links]]\nlength = {l}\nmass = {}\nei = {}\nmodes = {}\njoint_limits = [-2.5, 2.5]\n",
                    (1500.0 - 200.0 * i as f64) * (0.5 + rnd()),
                    (2e9 / (1.0 + i as f64)) * (0.5 + rnd()),
                    i % 3,
                );
            }
            let m = common::Boom::new(&common::spec(&t));
            let s = PlannerSettings::from_spec(&m.spec).unwrap();
            let a0: Vec<f64> = (0..n).map(|_| -1.2 + 2.4 * rnd()).collect();
            let a1: Vec<f64> = a0.iter().map(|a| (a + 0.6 * (rnd() - 0.5)).clamp(-2.4, 2.4)).collect();
            let mut pts = Vec::new();
            for k in 0..=25 {
                let u = k as f64 / 25.0;
                let a: Vec<f64> = a0.iter().zip(&a1).map(|(x, y)| x + u * (y - x)).collect();
                pts.push(static_pose(&m, &a).1[n]);
            }
            let wi: Vec<Option<usize>> = (0..pts.len()).map(Some).collect();
            for kind in [PlannerKind::Rigid, PlannerKind::Flex] {
                let p = plan(&m, &pts, None, &wi, &s, kind)
                    .map_err(|e| TestCaseError::fail(format!("n = {n}: {e}")))?;
                // Every output is on the path and within limits, converged or not.
                prop_assert!(p.max_position_residual_m < 1e-4);
                for a in &p.alpha {
                    for v in a {
                        prop_assert!(*v >= -2.5 && *v <= 2.5);
                    }
                }
                eprintln!(
                    "n = {n} {}: {:?}, {} SQP iterations, {} QP iterations, objective {:.6e}",
                    kind.name(),
                    p.status,
                    p.iterations,
                    p.qp_iterations,
                    p.objective
                );
                prop_assert_eq!(p.status, SolveStatus::Converged, "n = {}, {}", n, kind.name());
                let mut c = counts.borrow_mut();
                c.0 += 1;
                c.1 = c.1.max(p.iterations);
            }
            Ok(())
        })
        .unwrap();
    let (runs, most) = *counts.borrow();
    eprintln!("random paths: {runs} plans converged, at most {most} SQP iterations");
    assert_eq!(runs, 24);
}

/// The 42 m pump boom of `problems/` with its supply pressure at `supply`
/// bar.
fn pump42(supply: f64) -> boomplan::config::BoomSpec {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/pump-42m5-slab/boom.toml"
    ))
    .unwrap();
    let mut spec = common::spec(&text);
    spec.hydraulics.supply_bar = supply;
    spec
}

/// Largest holding ratio `|tau_s,i / r_i| / available_i` of the plan's
/// samples, by the model's statics and the hydraulic parameters
/// (independently of the planner's own rows).
fn worst_holding_ratio(spec: &boomplan::config::BoomSpec, m: &Model, alpha: &[Vec<f64>]) -> f64 {
    use boomplan::hydraulics::actuator::{HydraulicParams, force_ratio};
    let mut ws = Workspace::new(m);
    let mut worst: f64 = 0.0;
    for a in alpha {
        let st = statics::equilibrium(m, &mut ws, a).unwrap();
        for (i, l) in spec.links.iter().enumerate() {
            if let Some(c) = &l.cylinder {
                let p = HydraulicParams::from_spec(c, &spec.hydraulics, "l").unwrap();
                let f = st.torques[i] / c.geometry().moment_arm(a[i]);
                worst = worst.max(force_ratio(&p, f).abs());
            }
        }
    }
    worst
}

#[test]
fn holding_ratios_are_planned_within_the_margin() {
    // At 290 bar the slab line's plan without load rows needs more than
    // force_margin - load_headroom = 0.80 of a cylinder; with them it stays
    // within, the static tip on the path.
    let spec = pump42(290.0);
    let m = Model::new(&spec).unwrap();
    let (pts, idx) = resample(&[[32.0, 4.5], [18.0, 4.5]], 0.1);
    let s = PlannerSettings::from_spec(&spec).unwrap();
    assert!((s.load_limit - 0.80).abs() < 1e-12);
    let mut free = s.clone();
    free.cylinders.clear();
    let p0 = plan(&m, &pts, None, &idx, &free, PlannerKind::Flex).unwrap();
    let w0 = worst_holding_ratio(&spec, &m, &p0.alpha);
    let p1 = plan(&m, &pts, None, &idx, &s, PlannerKind::Flex).unwrap();
    let w1 = worst_holding_ratio(&spec, &m, &p1.alpha);
    eprintln!(
        "worst ratio without rows {w0:.4}, with {w1:.4}; status {:?} {:?}, iters {} {}, resid {:.2e}",
        p0.status, p1.status, p0.iterations, p1.iterations, p1.max_position_residual_m
    );
    assert!(w0 > 0.81, "{w0}");
    assert!(w1 <= 0.80 + 1e-6, "{w1}");
    assert!(p1.max_position_residual_m < 1e-4);
}

#[test]
fn unholdable_point_is_refused_with_the_least_ratio() {
    // At 200 bar no pose holds the slab line's far end within 0.80; the
    // refusal names the point, the cylinder and the least ratio found, which
    // no pose of the plan without load rows beats at that point.
    let spec = pump42(200.0);
    let m = Model::new(&spec).unwrap();
    let (pts, idx) = resample(&[[32.0, 4.5], [18.0, 4.5]], 0.1);
    let s = PlannerSettings::from_spec(&spec).unwrap();
    let e = plan(&m, &pts, None, &idx, &s, PlannerKind::Flex).unwrap_err();
    let msg = e.to_string();
    eprintln!("{msg}");
    assert!(matches!(e, Error::Infeasible(_)), "{msg}");
    let pct: f64 = msg
        .split("the least any pose needs is ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no certificate in: {msg}"));
    assert!(
        msg.contains("no pose holds") && msg.contains("of cylinder "),
        "{msg}"
    );
    assert!(pct > 80.0, "{pct}");
    let mut free = s.clone();
    free.cylinders.clear();
    let p0 = plan(&m, &pts, None, &idx, &free, PlannerKind::Flex).unwrap();
    let at: usize = if msg.contains("waypoint 0") {
        0
    } else {
        msg.split("path sample ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no sample in: {msg}"))
    };
    let w = worst_holding_ratio(&spec, &m, &p0.alpha[at..=at]);
    assert!(
        pct <= 100.0 * w + 0.05,
        "certificate {pct} % vs a plan's pose {w}"
    );
}

/// `boomplan solve` of `problems/<name>` with `weights.load = w` in a temp
/// dir: `(energy.cylinders_j, tip_error.rms_m, limits.max_force_ratio)`.
fn solve_with_load_weight(name: &str, w: f64) -> (f64, f64, f64) {
    let d = tempfile::tempdir().unwrap();
    let src = common::problems_dir().join(name);
    let boom = std::fs::read_to_string(src.join("boom.toml")).unwrap();
    let line = "weights = { motion = 1.0, flexure = 1.0, smooth = 0.1 }";
    assert!(boom.contains(line), "{name}: planner weights line");
    let boom = boom.replace(
        line,
        &format!("weights = {{ motion = 1.0, flexure = 1.0, smooth = 0.1, load = {w} }}"),
    );
    std::fs::write(d.path().join("boom.toml"), boom).unwrap();
    std::fs::copy(src.join("path.csv"), d.path().join("path.csv")).unwrap();
    let out = d.path().join("out");
    let st = std::process::Command::new(common::bin())
        .arg("solve")
        .arg(d.path().join("path.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{name} load {w}: {st:?}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    (
        r["energy"]["cylinders_j"].as_f64().unwrap(),
        r["tip_error"]["rms_m"].as_f64().unwrap(),
        r["limits"]["max_force_ratio"].as_f64().unwrap(),
    )
}

#[test]
fn load_weight_saves_cylinder_energy_on_the_42m_slab() {
    // The cylinders' positive work in the objective: measured 383 -> 285 kJ
    // (-26 %) at weights.load = 10, worst holding ratio 0.83 -> 0.76, RMS
    // tip error 13.8 -> 18.1 mm (16.6 -> 16.4 mm before the planned chamber
    // state's feed-forward, which tracks the weight-0 plan better than the
    // load-weighted one; the bar is 0.1 % of the 42 m reach). The worst
    // force ratio of the sampled plan: 0.83 -> 0.76 under the shaped law
    // of a 2.59 s EI3; under the 1.94 s EI3 of the 15 % budget the
    // weight-0 plan's dynamic peak falls to 0.745 and both peak alike
    // (0.745 -> 0.746).
    let (e0, rms0, r0) = solve_with_load_weight("pump-42m5-slab", 0.0);
    let (e1, rms1, r1) = solve_with_load_weight("pump-42m5-slab", 10.0);
    assert!(e1 < 0.85 * e0, "cylinders_j {e0} -> {e1} J");
    assert!(rms1 < 1.4 * rms0, "RMS {rms0} -> {rms1} m");
    assert!(r1 < r0 + 0.005 && r1 < 0.77, "worst ratio {r0} -> {r1}");
}
