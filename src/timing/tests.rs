//! Tests of the whole time-law stage against closed forms and independent
//! computations.

use super::shaper::RESIDUAL_TARGET;
use super::*;
use crate::geometry::CylinderGeometry;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};

/// One joint with `alpha = s` (so `alpha' = 1`, `alpha'' = 0`) on `[0, L]`.
fn unit_path(l: f64) -> JointPath {
    let s: Vec<f64> = (0..=10).map(|k| l * k as f64 / 10.0).collect();
    let a: Vec<[f64; 1]> = s.iter().map(|&v| [v]).collect();
    JointPath::new(&s, &a).unwrap()
}

/// Joint speed `v` and joint acceleration `a` on a 500-point grid.
fn unit_problem(l: f64, v: f64, a: f64) -> (JointPath, Constraints) {
    let p = unit_path(l);
    let grid = p.uniform_grid(500);
    let lim = TimingLimits {
        joint_speed: vec![Some(v)],
        joint_acceleration: vec![Some(a)],
        ..TimingLimits::default()
    };
    let c = Constraints::from_limits(&p, Some(&grid), &lim, None).unwrap();
    (p, c)
}

/// Pushes `|s''| <= a(s)` at every grid point as the row "joint
/// acceleration 1" of a joint with `alpha' = 1`, `alpha'' = 0`
/// (`1 s'' + 0 s'^2 + 0`).
pub(super) fn push_unit_acceleration(c: &mut Constraints, a: impl Fn(f64) -> f64) {
    let n = c.grid().len();
    let hi: Vec<f64> = c.grid().iter().map(|&s| a(s)).collect();
    let lo: Vec<f64> = hi.iter().map(|a| -a).collect();
    c.push_second_order(
        ConstraintKind::Acceleration,
        "joint acceleration 1",
        &vec![1.0; n],
        &vec![0.0; n],
        &vec![0.0; n],
        &lo,
        &hi,
    )
    .unwrap();
}

/// The constraints of one joint with `alpha = s` on `grid`: the row "joint
/// speed 1", `|s'| <= v`, then [`push_unit_acceleration`] with `a(s)`.
pub(super) fn unit_rows(grid: Vec<f64>, v: f64, a: impl Fn(f64) -> f64) -> Constraints {
    let n = grid.len();
    let mut c = Constraints::new(grid).unwrap();
    c.push_first_order(
        ConstraintKind::JointSpeed,
        "joint speed 1",
        &vec![1.0; n],
        &vec![-v; n],
        &vec![v; n],
    )
    .unwrap();
    push_unit_acceleration(&mut c, a);
    c
}

/// Trapezoid / triangle time of a rest-to-rest move of length `l`.
fn bang_coast_bang(l: f64, v: f64, a: f64) -> f64 {
    if l >= v * v / a {
        l / v + v / a
    } else {
        2.0 * (l / a).sqrt()
    }
}

#[test]
fn optimal_is_the_trapezoid_and_the_triangle() {
    for (l, v, a) in [(9.3, 1.0, 0.4), (2.0, 1.0, 0.4), (30.0, 0.7, 0.15)] {
        let (p, c) = unit_problem(l, v, a);
        let timed = optimal(&c).unwrap();
        let want = bang_coast_bang(l, v, a);
        let got = timed.law.duration();
        assert!((got / want - 1.0).abs() < 0.01, "L {l}: {got} vs {want}");
        assert_eq!(timed.diagnostics.status, Status::Converged);
        // The sampled law, judged independently of `check`.
        let smp = sample(&timed.law, 0.01).unwrap();
        assert_eq!(smp[0].t, 0.0);
        assert_eq!(smp[smp.len() - 1].t, got);
        assert_eq!((smp[0].sdot, smp[smp.len() - 1].sdot), (0.0, 0.0));
        assert!((smp[smp.len() - 1].s - l).abs() < 1e-12);
        for x in &smp {
            assert!(x.sdot <= v * 1.001 && x.sddot.abs() <= a * 1.001, "{x:?}");
        }
        let u = check(&c, &p, &smp).unwrap();
        assert!(u.max() <= 1.001);
        // Both limits are reached (bang-bang), the speed only on the trapezoid.
        assert!(u.acceleration().unwrap() > 0.999);
        if l > v * v / a {
            assert!(u.get("joint speed 1").unwrap().ratio > 0.999);
        }
    }
}

#[test]
fn optimal_is_never_longer_than_a_feasible_fixed_law() {
    let (p, c) = unit_problem(9.3, 1.0, 0.4);
    let t_opt = optimal(&c).unwrap().law.duration();
    let mut feasible = 0;
    for f in [0.8, 1.0, 1.2, 1.5, 1.7, 2.0, 3.0] {
        match fixed(&c, f * t_opt) {
            Ok(t) => {
                feasible += 1;
                assert!(t.law.duration() >= t_opt);
                check(&c, &p, &sample(&t.law, 0.02).unwrap()).unwrap();
            }
            Err(e) => assert!(matches!(e.reason, FailureReason::Violated(_)), "{e}"),
        }
    }
    // Min-jerk peaks: speed 1.875 L/T, acceleration 5.7735 L/T^2, so
    // T >= max(17.44, 11.58) s is feasible: 1.5, 1.7, 2, 3 x 11.8 s.
    assert_eq!(feasible, 4);
}

#[test]
fn fixed_too_short_names_the_constraint_time_and_excess() {
    let (_, c) = unit_problem(9.3, 1.0, 0.4);
    let tt = 5.9;
    let e = fixed(&c, tt).unwrap_err();
    let FailureReason::Violated(v) = &e.reason else {
        panic!("expected a violation, got {e}");
    };
    // Worst excess: acceleration 5.7735 L / T^2 against 0.4 at
    // tau = 1/2 -+ sqrt(3)/6 (the speed excess, 1.875 L / T, is smaller).
    assert_eq!(v.constraint, "joint acceleration 1");
    let want = (10.0 / 3f64.sqrt() * 9.3 / (tt * tt) / 0.4 - 1.0) * 100.0;
    assert!(
        (v.percent() - want).abs() < 0.01 * want,
        "{} vs {want}",
        v.percent()
    );
    let t1 = tt * (0.5 - 3f64.sqrt() / 6.0);
    let t2 = tt * (0.5 + 3f64.sqrt() / 6.0);
    assert!(
        (v.t - t1).abs() < 0.01 || (v.t - t2).abs() < 0.01,
        "t {}",
        v.t
    );
    assert!((v.bound.abs() - 0.4).abs() < 1e-12);
    assert!((v.value.abs() / 0.4 - 1.0 - v.percent() / 100.0).abs() < 1e-9);
    let err: crate::Error = e.into();
    assert_eq!(err.exit_code(), 3);
    let msg = err.to_string();
    assert!(
        msg.contains("joint acceleration 1") && msg.contains('%'),
        "{msg}"
    );
    assert!(fixed(&c, -1.0).is_err() && fixed(&c, f64::NAN).is_err());
}

#[test]
fn given_timing_is_interpolated_and_checked() {
    // Timing of a slow trapezoid (v = 0.5, a = 0.1 on L = 9.3) given at 32
    // samples, judged against v = 1, a = 0.4.
    let (l, v, a) = (9.3, 0.5, 0.1);
    let ta = v / a;
    let tt = l / v + ta;
    let s_of = |t: f64| {
        if t < ta {
            0.5 * a * t * t
        } else if t < tt - ta {
            0.5 * a * ta * ta + v * (t - ta)
        } else {
            l - 0.5 * a * (tt - t) * (tt - t)
        }
    };
    let t: Vec<f64> = (0..32).map(|k| 3.0 + tt * k as f64 / 31.0).collect();
    let s: Vec<f64> = t.iter().map(|&x| s_of(x - 3.0)).collect();
    let (p, c) = unit_problem(l, 1.0, 0.4);
    let timed = given(&c, &s, &t).unwrap();
    assert!((timed.law.duration() - tt).abs() < 1e-12);
    for (k, &tk) in t.iter().enumerate() {
        assert!((timed.law.s(tk - 3.0) - s[k]).abs() < 1e-9);
    }
    check(&c, &p, &sample(&timed.law, 0.05).unwrap()).unwrap();
    // 2.5 times as fast: 1.25 m/s against the 1 m/s joint speed limit.
    let fast: Vec<f64> = t.iter().map(|x| x / 2.5).collect();
    let e = given(&c, &s, &fast).unwrap_err();
    assert!(matches!(&e.reason, FailureReason::Violated(v) if v.constraint.starts_with("joint")));
    // Bad inputs.
    assert!(given(&c, &s[..5], &t[..5]).is_err());
    let mut back = t.clone();
    back[4] = back[3];
    assert!(given(&c, &s, &back).is_err());
}

#[test]
fn given_timing_that_would_run_backwards_uses_the_monotone_cubic() {
    // A long pause then a quick step: the C2 spline overshoots backwards.
    let (p, c) = unit_problem(1.0, 10.0, 100.0);
    let s = [0.0, 0.01, 0.02, 0.98, 1.0];
    let t = [0.0, 5.0, 10.0, 10.5, 20.0];
    let timed = given(&c, &s, &t).unwrap();
    assert!(!timed.diagnostics.notes.is_empty());
    let smp = sample(&timed.law, 0.01).unwrap();
    assert!(smp.iter().all(|x| x.sdot >= 0.0));
    assert!(smp.windows(2).all(|w| w[1].s >= w[0].s - 1e-12));
    check(&c, &p, &smp).unwrap();
}

/// Two joints driven by cylinders; flow limit `q` (m^3/s).
fn flow_problem(q: f64) -> (JointPath, Constraints) {
    let s: Vec<f64> = (0..=20).map(|k| 0.5 * k as f64).collect();
    let a: Vec<[f64; 2]> = s
        .iter()
        .map(|&v| [0.3 + 0.06 * v, 0.6 - 0.04 * v + 0.002 * v * v])
        .collect();
    let p = JointPath::new(&s, &a).unwrap();
    let geometry = CylinderGeometry {
        a: [0.6, -1.2],
        b: [2.6, -0.35],
        y_min: 2.2,
        y_max: 3.7,
    };
    let cyl = CylinderLimit {
        geometry,
        area_a: 0.038,
        area_b: 0.023,
        max_extend_speed: 0.2,
        max_retract_speed: 0.3,
    };
    let lim = TimingLimits {
        cylinders: vec![Some(cyl), Some(cyl)],
        joint_acceleration: vec![Some(0.5), Some(0.5)],
        pump_flow: Some(q),
        tip_speed: Some(2.0),
        ..TimingLimits::default()
    };
    let grid = p.uniform_grid(400);
    let c = Constraints::from_limits(&p, Some(&grid), &lim, None).unwrap();
    (p, c)
}

#[test]
fn pump_flow_binds_and_moves_the_duration() {
    let q = 180.0 / 60_000.0; // 180 l/min
    let (p, c) = flow_problem(q);
    let base = optimal(&c).unwrap();
    let u = check(&c, &p, &sample(&base.law, 0.01).unwrap()).unwrap();
    assert!(u.flow().unwrap() > 0.999, "flow use {:?}", u.flow());
    assert!(u.stroke_speed().unwrap() < 0.999);
    assert!(u.tip_speed().unwrap() < 0.999);
    // Flow-bound cruise: T ~ integral of sum A |r alpha'| / Q ds, so
    // 20 % more flow is faster, 20 % less is slower.
    let t0 = base.law.duration();
    let t_more = optimal(&flow_problem(1.2 * q).1).unwrap().law.duration();
    let t_less = optimal(&flow_problem(0.8 * q).1).unwrap().law.duration();
    assert!(
        t_more < 0.95 * t0 && t_less > 1.05 * t0,
        "{t_more} {t0} {t_less}"
    );
    // The cruise time alone, independently: int d(s) / Q ds, is a lower bound.
    let flow = c
        .first_order()
        .iter()
        .find(|f| f.name == "pump flow")
        .unwrap();
    let g = c.grid();
    let cruise: f64 = (0..g.len() - 1)
        .map(|k| 0.5 * (flow.d[k] + flow.d[k + 1]) / q * (g[k + 1] - g[k]))
        .sum();
    assert!(t0 > cruise && t0 < 1.3 * cruise, "{t0} vs cruise {cruise}");
}

/// Residual vibration of `x'' + 2 zeta w x' + w^2 x = w^2 s(t)` (RK4,
/// 1 ms) after the law ends: largest `|x - s_end|` over `settle` s.
fn residual(law: &TimeLaw, f_hz: f64, zeta: f64, settle: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let acc = |t: f64, x: f64, v: f64| w * w * (law.s(t) - x) - 2.0 * zeta * w * v;
    let dt = 1e-3;
    let (mut x, mut v) = (law.s(0.0), 0.0);
    let end = law.s_range().1;
    let steps = ((law.duration() + settle) / dt).ceil() as usize;
    let mut amp: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let (k1x, k1v) = (v, acc(t, x, v));
        let (k2x, k2v) = (
            v + 0.5 * dt * k1v,
            acc(t + 0.5 * dt, x + 0.5 * dt * k1x, v + 0.5 * dt * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * dt * k2v,
            acc(t + 0.5 * dt, x + 0.5 * dt * k2x, v + 0.5 * dt * k2v),
        );
        let (k4x, k4v) = (v + dt * k3v, acc(t + dt, x + dt * k3x, v + dt * k3v));
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if t + dt >= law.duration() {
            amp = amp.max((x - end).abs());
        }
    }
    amp
}

#[test]
fn shaped_law_leaves_little_residual_vibration_within_budget() {
    let (p, c) = unit_problem(9.3, 1.0, 0.4);
    let opt = optimal(&c).unwrap();
    let f = 1.0;
    let sh = shaped(&c, &|_| f, None, &ShapedOptions::default()).unwrap();
    let d = &sh.diagnostics;
    assert_eq!(d.status, Status::Converged);
    let ratio = sh.law.duration() / opt.law.duration();
    assert!(ratio <= 1.15 && ratio > 1.0, "ratio {ratio}");
    assert_eq!(d.ratio_to_optimal, Some(ratio));
    check(&c, &p, &sample(&sh.law, 0.01).unwrap()).unwrap();
    for f_true in [f, 0.85 * f, 1.15 * f] {
        let r_opt = residual(&opt.law, f_true, 0.02, 8.0);
        let r_sh = residual(&sh.law, f_true, 0.02, 8.0);
        assert!(r_opt > 1e-3, "optimal residual {r_opt} at {f_true} Hz");
        assert!(
            r_sh * 5.0 <= r_opt,
            "{f_true} Hz: shaped {r_sh} vs optimal {r_opt}"
        );
    }
}

#[test]
fn shaped_reports_over_budget_on_a_short_move() {
    // 2 s move, 0.3 Hz boom: the ZVD alone adds 3.3 s.
    let (p, c) = unit_problem(1.0, 1.0, 1.0);
    let sh = shaped(
        &c,
        &|s| 0.3 + 0.01 * s,
        Some(&|_| 1.5),
        &ShapedOptions::default(),
    )
    .unwrap();
    let Status::OverBudget { ratio } = sh.diagnostics.status else {
        panic!("expected over budget: {:?}", sh.diagnostics.status);
    };
    assert!((ratio - sh.law.duration() / 2.0).abs() < 1e-2, "{ratio}");
    // The shortest candidate, one ZVD at the first frequency, was used.
    assert_eq!(sh.diagnostics.shaper.as_ref().unwrap().design_hz.len(), 1);
    check(&c, &p, &sample(&sh.law, 0.01).unwrap()).unwrap();
    assert!(shaped(&c, &|_| -1.0, None, &ShapedOptions::default()).is_err());
}

#[test]
fn shaped_spends_time_over_budget_to_reach_the_residual_target() {
    // 9.3 m at 1 m/s, 0.4 m/s^2: t_opt 11.8 s. Modes 0.45 and 0.63 Hz:
    // within 15 % (1.8 s) no candidate reaches a worst ratio of 0.1 over
    // +-20 % of both; a two-hump EI between them does in about 2.5 s.
    let (p, c) = unit_problem(9.3, 1.0, 0.4);
    let opt = optimal(&c).unwrap();
    let t_opt = opt.law.duration();
    let (f1, f2) = (0.45, 0.63);
    let o = ShapedOptions::default();
    let sh = shaped(&c, &|_| f1, Some(&|_| f2), &o).unwrap();
    let Status::OverBudget { ratio } = sh.diagnostics.status else {
        panic!("expected over budget: {:?}", sh.diagnostics);
    };
    assert!(ratio > 1.15 && ratio <= 1.3 + 1e-9, "ratio {ratio}");
    assert!((ratio - sh.law.duration() / t_opt).abs() < 1e-9);
    check(&c, &p, &sample(&sh.law, 0.01).unwrap()).unwrap();
    let shaper = sh.diagnostics.shaper.as_ref().unwrap();
    let (z, rob) = (o.damping_ratio, o.robustness);
    let score = shaper
        .worst_residual(f1, rob, z)
        .max(shaper.worst_residual(f2, rob, z));
    assert!(score <= RESIDUAL_TARGET, "score {score}");
    // on single modes 20 % off either way, at least fivefold below optimal
    for f_true in [0.8 * f1, f1, 1.2 * f1, 0.8 * f2, 1.2 * f2] {
        let r_opt = residual(&opt.law, f_true, z, 8.0);
        let r_sh = residual(&sh.law, f_true, z, 8.0);
        assert!(
            r_sh * 5.0 <= r_opt,
            "{f_true} Hz: shaped {r_sh} vs optimal {r_opt}"
        );
    }
    // with the time granted, the same suppression within budget
    let wide = ShapedOptions { budget: 0.3, ..o };
    let sw = shaped(&c, &|_| f1, Some(&|_| f2), &wide).unwrap();
    assert_eq!(sw.diagnostics.status, Status::Converged);
    let sws = sw.diagnostics.shaper.as_ref().unwrap();
    assert!(
        sws.worst_residual(f1, rob, z)
            .max(sws.worst_residual(f2, rob, z))
            <= score + 1e-12
    );
}

#[test]
fn shaped_law_is_retightened_where_limits_vary() {
    // Speed limit dropping from 1 to 0.5 m/s over s in [3, 3.2] m: the
    // shaped speed there averages the optimal law's speeds before and after
    // the drop and exceeds the limit, so the base law must be slowed down.
    let p = unit_path(6.0);
    let grid = p.uniform_grid(300);
    let mut c = Constraints::new(grid.clone()).unwrap();
    let n = grid.len();
    let hi: Vec<f64> = grid
        .iter()
        .map(|&s| (1.0 - 2.5 * (s - 3.0).max(0.0)).max(0.5))
        .collect();
    c.push_first_order(
        ConstraintKind::TipSpeed,
        "tip speed",
        &vec![1.0; n],
        &vec![f64::NEG_INFINITY; n],
        &hi,
    )
    .unwrap();
    push_unit_acceleration(&mut c, |_| 0.5);
    // Shaping the optimal law as it is breaks the speed limit...
    let opt = optimal(&c).unwrap().law;
    let naive = TimeLaw::shaped(opt, Shaper::zvd(0.8, 0.02).impulses);
    let v = check(&c, &p, &sample(&naive, 0.005).unwrap()).unwrap_err();
    assert_eq!(v.constraint, "tip speed");
    assert!(v.s > 3.0 && v.s < 3.6, "{v}");
    // ...so `shaped` tightens the limits and shapes again.
    let sh = shaped(&c, &|_| 0.8, None, &ShapedOptions::default()).unwrap();
    assert!(sh.diagnostics.tightening < 1.0, "{:?}", sh.diagnostics);
    assert!(sh.diagnostics.solves >= 2);
    let u = check(&c, &p, &sample(&sh.law, 0.005).unwrap()).unwrap();
    assert!(u.tip_speed().unwrap() <= 1.001);
}

#[test]
fn infeasible_point_is_named() {
    let (_, mut c) = unit_problem(3.0, 1.0, 0.4);
    let n = c.grid().len();
    let mut cc = vec![100.0; n];
    for v in cc.iter_mut().skip(200).take(5) {
        *v = 2000.0;
    }
    c.push_second_order(
        ConstraintKind::Force,
        "force cylinder 1",
        &vec![10.0; n],
        &vec![0.0; n],
        &cc,
        &vec![-1000.0; n],
        &vec![1000.0; n],
    )
    .unwrap();
    let e = optimal(&c).unwrap_err();
    let FailureReason::Infeasible {
        index,
        s,
        constraint,
    } = &e.reason
    else {
        panic!("{e}");
    };
    assert!((199..=204).contains(index), "{index}");
    assert!((s - c.grid()[*index]).abs() < 1e-15);
    assert_eq!(constraint, "force cylinder 1");
    let err: crate::Error = e.into();
    assert!(err.to_string().contains("force cylinder 1") && err.exit_code() == 3);
}

#[test]
fn check_rejects_laws_that_are_not_rest_to_rest_on_the_path() {
    let (p, c) = unit_problem(2.0, 1.0, 1.0);
    let law = optimal(&c).unwrap().law;
    let mut smp = sample(&law, 0.01).unwrap();
    assert!(check(&c, &p, &smp).is_ok());
    smp.pop();
    assert_eq!(check(&c, &p, &smp).unwrap_err().constraint, "rest at end");
    let mut smp = sample(&law, 0.01).unwrap();
    smp[10].sdot = 1.2;
    let v = check(&c, &p, &smp).unwrap_err();
    assert_eq!(v.constraint, "joint speed 1");
    assert!((v.percent() - 20.0).abs() < 1e-9 && (v.t - 0.1).abs() < 1e-12);
    smp[10].s = 3.0;
    assert_eq!(check(&c, &p, &smp).unwrap_err().constraint, "path range");
    assert!(check(&c, &p, &[]).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 32,
        rng_seed: RngSeed::Fixed(0x7071_2018),
        ..ProptestConfig::default()
    })]

    /// Random monotone paths and limits: the optimal law is finite, passes
    /// `check`, and meets every limit at the grid points when evaluated
    /// with the exact spline derivatives.
    #[test]
    fn random_paths_give_finite_laws_within_limits(
        steps in prop::collection::vec(0.2f64..2.0, 3..12),
        slopes in prop::collection::vec(prop::collection::vec(-0.4f64..0.4, 12), 1..4),
        w in 0.05f64..1.0,
        acc in 0.05f64..1.0,
        vtip in 0.2f64..2.0,
    ) {
        let nj = slopes.len();
        let mut s = vec![0.0];
        for d in &steps {
            s.push(s[s.len() - 1] + d);
        }
        let mut alpha = vec![vec![0.0; nj]; s.len()];
        for k in 1..s.len() {
            for i in 0..nj {
                alpha[k][i] = alpha[k - 1][i] + slopes[i][k - 1] * steps[k - 1];
            }
        }
        let p = JointPath::new(&s, &alpha).unwrap();
        let grid = p.uniform_grid(300);
        let lim = TimingLimits {
            joint_speed: vec![Some(w); nj],
            joint_acceleration: vec![Some(acc); nj],
            tip_speed: Some(vtip),
            ..TimingLimits::default()
        };
        let c = Constraints::from_limits(&p, Some(&grid), &lim, None).unwrap();
        let timed = optimal(&c).unwrap();
        let law = &timed.law;
        prop_assert!(law.duration().is_finite() && law.duration() > 0.0);
        let smp = sample(law, 0.02).unwrap();
        prop_assert!(smp.iter().all(|x| x.s.is_finite() && x.sdot.is_finite() && x.sddot.is_finite()));
        let u = check(&c, &p, &smp);
        prop_assert!(u.is_ok(), "{:?}", u);
        let (mut a, mut d1, mut d2) = (vec![0.0; nj], vec![0.0; nj], vec![0.0; nj]);
        for &sk in &grid {
            let st = law.state(law.time_at(sk));
            prop_assert!(st.sdot <= vtip * 1.001);
            p.eval_into(sk, &mut a, &mut d1, &mut d2);
            for i in 0..nj {
                prop_assert!((d1[i] * st.sdot).abs() <= w * 1.001);
                let ai = d1[i] * st.sddot + d2[i] * st.sdot * st.sdot;
                prop_assert!(ai.abs() <= acc * 1.001, "joint {} at s = {}: {}", i, sk, ai);
            }
        }
    }
}

#[test]
fn shaped_options_are_validated() {
    assert!(ShapedOptions::default().validate().is_ok());
    let d = ShapedOptions::default();
    let bad = [
        ShapedOptions {
            damping_ratio: 1.0,
            ..d
        },
        ShapedOptions {
            damping_ratio: -0.01,
            ..d
        },
        ShapedOptions {
            robustness: f64::NAN,
            ..d
        },
        ShapedOptions { budget: -0.1, ..d },
        ShapedOptions {
            budget: f64::INFINITY,
            ..d
        },
    ];
    let (_, c) = unit_problem(1.0, 1.0, 1.0);
    for o in bad {
        let e = o.validate().expect_err("out-of-range options accepted");
        assert_eq!(e.exit_code(), 2, "{e}");
        // shaped() refuses them before any solve
        assert!(shaped(&c, &|_| 1.0, None, &o).is_err(), "{o:?}");
    }
}

/// A stroke speed row whose coefficient jumps across one grid interval
/// (`d = r alpha'` from -0.0035 to 2.33 over 0.1 m, a joint turning round
/// at a corner of its path, as on generated heavy seed 6 problem 40): the
/// grid point before the jump passes at the speed the acceleration allows
/// (`d` is small there), the one after at the row's own bound, and inside
/// the interval `d(s) s_dot(s)` reaches 7 times the bound. Tightening every
/// limit by the excess shrinks it slowly (the speed before the jump is set
/// by the deceleration, `x = 2 gamma a h`; on problem 40 8 solves left it
/// 0.8 % over with every limit at 9 %) and slows the whole law; here it
/// ends with every limit tightened. The speed capped at that interval's
/// ends takes it within the row in one more solve, no limit tightened.
#[test]
fn a_speed_excess_inside_one_interval_is_capped_there() {
    let n = 41;
    let grid: Vec<f64> = (0..n).map(|k| 0.1 * k as f64).collect();
    let mut c = unit_rows(grid, 1.0, |_| 0.5);
    let (dj, v) = (2.33, 0.04);
    let d: Vec<f64> = (0..n)
        .map(|k| match k {
            0..20 => 0.0,
            20 => -0.0035,
            _ => dj,
        })
        .collect();
    c.push_first_order(
        ConstraintKind::StrokeSpeed,
        "stroke speed joint 2 (extend)",
        &d,
        &vec![-v; n],
        &vec![v; n],
    )
    .unwrap();
    let timed = optimal(&c).expect("a slower law meets every limit");
    let dg = &timed.diagnostics;
    assert_eq!(dg.tightening, 1.0, "no limit tightened");
    assert!(dg.solves <= 3, "{} solves", dg.solves);
    // from 2.1 m on the row holds s_dot to v / dj: 110.7 s, and 5.8 s more
    // for the stop over the last interval; the first 2 m at up to 1 m/s
    // take 3.9 s, the two intervals about the jump (s_dot capped at 0.0445
    // and 0.0024 m/s at their ends, 0.0172 after) 4.3 and 10.2 s (129.1 s
    // in all); every limit tightened by gamma would take cruise / gamma
    let vc = v / dj;
    let cruise = (4.0 - 2.1) / vc + 0.1 / vc;
    let t = timed.law.duration();
    assert!(t > cruise && t < cruise + 16.0, "{t} s against {cruise} s");
    // every output sample within the row, judged on its own
    for x in sample(&timed.law, 0.005).unwrap() {
        let k = ((x.s / 0.1).floor() as usize).min(n - 2);
        let w = x.s / 0.1 - k as f64;
        let dv = (d[k] + w * (d[k + 1] - d[k])) * x.sdot;
        assert!(dv <= v * (1.0 + 1e-3), "{dv} at s = {} m", x.s);
    }
}

/// With [`Constraints::ramp_stop`] the optimal and the shaped law end their
/// last deceleration by a ramp of `s_ddot` to zero: within one ramp step
/// of `-j (T - t)` (`j = a / tau` at the deceleration `a` the rows allow at
/// rest), so `s_ddot` is continuous at the stop up to the last step's
/// `a / (2 STOP_RAMP_STEPS)`, where without the ramp it steps from `-a`.
/// The law stays within its limits and costs about `tau / 2`.
#[test]
fn stop_ramp_ends_the_deceleration_continuously() {
    let (l, v, a, tau) = (9.3, 1.0, 0.4, 1.5);
    let (p, mut c) = unit_problem(l, v, a);
    let plain = optimal(&c).unwrap();
    let t_plain = plain.law.duration();
    let last = |law: &TimeLaw| law.state(law.duration()).sddot;
    assert!((last(&plain.law) + a).abs() < 1e-6, "{}", last(&plain.law));
    c.ramp_stop(tau);
    let step = a / super::profiles::STOP_RAMP_STEPS as f64;
    let j = a / tau;
    let ramped = optimal(&c).unwrap();
    let law = &ramped.law;
    let tt = law.duration();
    assert!(
        tt - t_plain > 0.4 * tau && tt - t_plain < 0.55 * tau,
        "{tt} vs {t_plain}"
    );
    assert!(
        last(law).abs() <= 0.5 * step * (1.0 + 1e-9),
        "{}",
        last(law)
    );
    let smp = sample(law, 0.002).unwrap();
    check(&c, &p, &smp).unwrap();
    let mut ramp = 0;
    for x in smp.iter().filter(|x| x.t > tt - 2.0 * tau) {
        assert!(
            x.sddot.abs() <= (j * (tt - x.t)).min(a) + step * (1.0 + 1e-9),
            "t {}: s'' {} vs the ramp {}",
            x.t,
            x.sddot,
            -j * (tt - x.t)
        );
        if tt - x.t < 0.9 * tau {
            ramp += 1;
            assert!(
                (x.sddot + j * (tt - x.t)).abs() <= step,
                "t {}: s'' {} off the ramp {}",
                x.t,
                x.sddot,
                -j * (tt - x.t)
            );
        }
    }
    assert!(ramp > 500, "{ramp}");
    // the shaped law is the ramped base law convolved: its end too
    let sh = shaped(&c, &|_| 1.0, None, &ShapedOptions::default()).unwrap();
    assert!(last(&sh.law).abs() <= 0.5 * step, "{}", last(&sh.law));
    let smp = sample(&sh.law, 0.002).unwrap();
    check(&c, &p, &smp).unwrap();
    let jumps = smp
        .windows(2)
        .filter(|w| w[1].t > sh.law.duration() - tau)
        .map(|w| (w[1].sddot - w[0].sddot).abs())
        .fold(0.0, f64::max);
    assert!(jumps <= step * (1.0 + 1e-9), "{jumps}");
}
