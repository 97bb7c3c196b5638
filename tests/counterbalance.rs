//! Overrunning loads metered by a counterbalance valve (model.md 7,
//! interface.md `counterbalance = { setting_bar, pilot_ratio }`, README
//! `pilot_damping_s`, `opening_band`).
//!
//! One rigid arm hanging below its joint, its cylinder above the arm
//! (`A = (1.0, 0.8)` m, `B = (2.0, 0)` m: `y^2 = 5.64 - 4 cos(alpha) - 3.2
//! sin(alpha)`, moment arm `r < 0` over the stroke range `[1.4, 2.6]` m,
//! `alpha` in about `[-1.117, -0.091]` rad). Gravity pulls the arm down, so
//! the cylinder holds it in tension (rod side B loaded); lowering the arm
//! extends the cylinder with the load pulling the same way: an overrunning
//! load. Without a valve on the return side the spool's B -> T edge alone
//! meters the motion and the piston chamber A, fed through P -> A, empties to
//! the vapour floor; with the valve the draining chamber B only opens
//! against the pilot pressure of A, which must therefore stay up.

mod common;
use common::{Boom, CylinderArm};

use boomplan::config::{BoomSpec, Feedforward};
use boomplan::sim::coupled::{JointTrajectory, SimSettings, simulate_plan};
use boomplan::sim::trajectory::{PlanSamples, build_trajectory};

/// The hanging arm of the module docs ([`CylinderArm`], 2000 kg at the tip,
/// viscous friction 2e4 N s/m, gains 8 /rad and 0.5 s/rad) with the
/// `[links.cylinder]` line `valve` (a counterbalance valve or nothing).
fn hanging_arm(valve: &str) -> String {
    CylinderArm {
        name: "hanging-arm",
        ei: 1.0e9,
        modes: 0,
        tip_mass: 2000.0,
        pin_a: [1.0, 0.8],
        friction_viscous: 2.0e4,
        cylinder_extra: valve,
        kp: 8.0,
        kd: 0.5,
    }
    .toml()
}

/// The arm with the section's make-up (anti-cavitation) checks off, so that
/// the counterbalance valve alone keeps chamber A up.
fn model(valve: &str) -> Boom {
    model_with(valve, false)
}

fn model_with(valve: &str, makeup: bool) -> Boom {
    let mut spec: BoomSpec = toml::from_str(&hanging_arm(valve)).unwrap();
    spec.hydraulics.makeup_valves = makeup;
    Boom::new(&spec)
}

/// Rest at -0.3 rad for 0.5 s, a quintic lowering to -0.9 rad over 3 s,
/// rest (samples every 10 ms); feed-forward forces from the inverse
/// dynamics.
fn lowering(model: &Boom) -> JointTrajectory {
    let (a0, step, t0, ramp, t_end, dt) = (-0.3, -0.6, 0.5, 3.0, 4.0, 0.01);
    let m = (t_end / dt) as usize;
    let (mut t, mut a, mut ad, mut add) = (vec![], vec![], vec![], vec![]);
    for k in 0..=m {
        let tk = k as f64 * dt;
        let x = ((tk - t0) / ramp).clamp(0.0, 1.0);
        t.push(tk);
        a.push(vec![
            a0 + step * x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
        ]);
        ad.push(vec![step * 30.0 * x * x * (1.0 - x) * (1.0 - x) / ramp]);
        add.push(vec![
            step * 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (ramp * ramp),
        ]);
    }
    let p = PlanSamples {
        t,
        alpha: a,
        alpha_dot: Some(ad),
        alpha_ddot: Some(add),
    };
    build_trajectory(model, &model.act, &p, Feedforward::Dynamic).unwrap()
}

/// (least p_A in bar, time in s with p_A below 0.5 bar, max joint error in
/// mrad) of the lowering with the default settings (dynamic feed-forward).
fn run(valve: &str) -> (f64, f64, f64) {
    run_with(valve, false)
}

fn run_with(valve: &str, makeup: bool) -> (f64, f64, f64) {
    let model = model_with(valve, makeup);
    let plan = lowering(&model);
    let s = SimSettings {
        settle: 2.0,
        ..Default::default()
    };
    let r = simulate_plan(&model, &model.act, &plan, &s).unwrap();
    let least = r
        .samples
        .iter()
        .map(|x| x.p_a[0])
        .fold(f64::INFINITY, f64::min);
    let dt = r.samples[1].t - r.samples[0].t;
    let floor = r.samples.iter().filter(|x| x.p_a[0] < 0.5e5).count() as f64 * dt;
    let mut des = plan.alpha[0].clone();
    let mut err: f64 = 0.0;
    for x in &r.samples {
        let (a, _) = plan.joint_at(x.t, 0);
        des[0] = a;
        err = err.max((x.y[0] - des[0]).abs());
    }
    (least / 1e5, floor, 1e3 * err)
}

#[test]
fn counterbalance_keeps_the_piston_chamber_off_the_vapour_floor() {
    let (least0, floor0, err0) = run("");
    let (least1, floor1, err1) = run("counterbalance = { setting_bar = 250.0, pilot_ratio = 3.0 }");
    eprintln!(
        "lowering an overrunning load: without valve least p_A {least0:.2} bar, {floor0:.2} s below 0.5 bar, \
         joint error {err0:.2} mrad; with 250 bar 3:1 valve least p_A {least1:.2} bar, {floor1:.2} s, {err1:.2} mrad"
    );
    // without the valve the inflow chamber empties for most of the lowering
    assert!(floor0 > 1.0, "without valve: {floor0} s at the floor");
    // with it, never below the tank pressure the held start leaves in A
    // (3 bar)
    assert!(least1 > 2.9, "with valve: least p_A {least1} bar");
    assert_eq!(floor1, 0.0);
    // and the motion is still tracked (joint error within 10 mrad)
    assert!(err1 < 10.0, "with valve: joint error {err1} mrad");
    // without the valve but with the default make-up checks (0.5 bar on a
    // 3 bar tank line) A is refilled from tank: below the cracking point
    // 2.5 bar by the valve's drop at the refill flow (1.2 bar: 0.77 of the
    // rated flow at 2 bar full flow), never at the floor
    let (least2, floor2, err2) = run_with("", true);
    eprintln!(
        "without valve, make-up checks: least p_A {least2:.2} bar, {floor2:.2} s, {err2:.2} mrad"
    );
    assert!(
        least2 > 1.0 && least2 < 2.5,
        "make-up: least p_A {least2} bar"
    );
    assert_eq!(floor2, 0.0);
}

/// The valve's keys are validated with the cylinder's and named.
#[test]
fn counterbalance_keys_are_checked() {
    let text = hanging_arm("counterbalance = { setting_bar = -5.0, pilot_ratio = 3.0 }");
    let spec: Result<BoomSpec, _> = toml::from_str(&text);
    let err = match spec {
        Ok(s) => boomplan::hydraulics::cylinders(&s).unwrap_err().to_string(),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("counterbalance.setting_bar"), "{err}");
    let text = hanging_arm("counterbalance = { setting_bar = 100.0 }");
    assert!(toml::from_str::<BoomSpec>(&text).is_err());
    // pilot damping: finite and >= 0 (0 pilots with the line pressure)
    for bad in ["-0.01", "nan", "inf"] {
        let text = hanging_arm(&format!(
            "counterbalance = {{ setting_bar = 250.0, pilot_ratio = 3.0, pilot_damping_s = {bad} }}"
        ));
        let spec: BoomSpec = toml::from_str(&text).unwrap();
        let err = boomplan::hydraulics::cylinders(&spec)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("counterbalance.pilot_damping_s"),
            "{bad}: {err}"
        );
    }
    let text = hanging_arm(
        "counterbalance = { setting_bar = 250.0, pilot_ratio = 3.0, pilot_damping_s = 0.0 }",
    );
    let spec: BoomSpec = toml::from_str(&text).unwrap();
    assert!(boomplan::hydraulics::cylinders(&spec).is_ok());
}

/// Chatter measures of the lowering with `valve`: (opening swings, the
/// number of times the valve's opening went from below 0.1 to above 0.9 or
/// back during the lowering; cylinder force peak-to-peak in kN over the
/// lowering's steady middle, t in [1.5, 2.5] s, less the planned force's
/// own change there).
fn chatter(valve: &str) -> (usize, f64, f64) {
    let model = model(valve);
    let plan = lowering(&model);
    let s = SimSettings {
        settle: 0.5,
        dt_output: 1e-3,
        ..Default::default()
    };
    let r = simulate_plan(&model, &model.act, &plan, &s).unwrap();
    let p = model.act.cylinders[0].unwrap().params;
    let cb = p.counterbalance.unwrap();
    let lagged = cb.pilot_damping > 0.0;
    let (mut swings, mut side) = (0, 0i8);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut x_max: f64 = 0.0;
    for x in r.samples.iter().filter(|x| x.t > 0.6 && x.t < 3.4) {
        // lowering extends the cylinder: B drains, piloted by A
        let pilot = if lagged { x.y[x.y.len() - 2] } else { x.p_a[0] };
        let open = cb.opening(x.p_b[0], pilot);
        x_max = x_max.max(open);
        let now = if open < 0.1 {
            -1
        } else if open > 0.9 {
            1
        } else {
            side
        };
        if side != 0 && now != side {
            swings += 1;
        }
        side = now;
        if x.t > 1.5 && x.t < 2.5 {
            lo = lo.min(x.force[0] - plan.force_at(x.t, 0));
            hi = hi.max(x.force[0] - plan.force_at(x.t, 0));
        }
    }
    (swings, 1e-3 * (hi - lo), x_max)
}

/// A valve of high pilot ratio on the overrunning load is an unstable
/// loop without pilot damping: lowering the arm through a 250 bar 10:1
/// valve piloted by the line pressure, its opening slams between below 0.1
/// and above 0.9 again and again (7 swings measured); with the default
/// pilot damping (`pilot_damping_s` 0.1 s) it opens once and closes at the
/// end (2 swings) and the force follows the plan (0.8 kN peak-to-peak over
/// the lowering's middle, 17 kN undamped). Across pilot ratios 3-8 the
/// damped valve opens once, keeps the piston chamber off the floor and
/// tracks the lowering.
#[test]
fn pilot_damping_stops_the_valve_chattering() {
    let valve = |k: f64, tau: Option<f64>| {
        let lag = tau.map_or(String::new(), |t| format!(", pilot_damping_s = {t}"));
        format!("counterbalance = {{ setting_bar = 250.0, pilot_ratio = {k}{lag} }}")
    };
    let (swings0, pp0, _) = chatter(&valve(10.0, Some(0.0)));
    let (swings1, pp1, _) = chatter(&valve(10.0, None));
    eprintln!(
        "10:1 valve lowering: without pilot damping {swings0} swings, force p-p {pp0:.2} kN; \
         with the default {swings1} swings, {pp1:.2} kN"
    );
    assert!(swings0 >= 5, "undamped: {swings0} swings");
    assert!(swings1 <= 2, "damped: {swings1} swings");
    assert!(pp1 < 3.0 && pp0 > 3.0 * pp1, "force p-p {pp0} -> {pp1} kN");
    for k in [3.0, 6.0, 8.0] {
        let (swings, pp, _) = chatter(&valve(k, None));
        let (least, floor, err) = run(&valve(k, None));
        eprintln!(
            "{k}:1 damped: {swings} swings, {pp:.2} kN, least p_A {least:.2} bar, {err:.2} mrad"
        );
        assert!(swings <= 2, "{k}:1: {swings} swings");
        assert!(least > 2.9 && floor == 0.0, "{k}:1: least p_A {least} bar");
        assert!(err < 10.0, "{k}:1: joint error {err} mrad");
    }
}

/// The opening band sets the valve's flow gain on the pilot pressure,
/// `k_pi / (b p_set)` per Pa (`counterbalance.opening_band`, `b`): the
/// undamped 10:1 valve of [`pilot_damping_stops_the_valve_chattering`]
/// chatters with the default 15 % band; with a band four times as wide
/// (its loop gain a quarter) the same lowering meters without slamming:
/// measured 7 swings and 17.3 kN peak-to-peak at 0.15, none and 10.1 kN at
/// 0.6 (the valve then opens to 0.71 at most).
#[test]
fn a_wider_opening_band_lowers_the_valve_loop_gain() {
    let valve = |b: f64| {
        format!(
            "counterbalance = {{ setting_bar = 250.0, pilot_ratio = 10.0, \
             pilot_damping_s = 0.0, opening_band = {b} }}"
        )
    };
    let (swings0, pp0, _) = chatter(&valve(0.15));
    let (swings1, pp1, x1) = chatter(&valve(0.6));
    eprintln!(
        "undamped 10:1 valve lowering: band 0.15 {swings0} swings, {pp0:.2} kN; \
         band 0.6 {swings1} swings, {pp1:.2} kN, largest opening {x1:.3}"
    );
    assert!(swings0 >= 5, "band 0.15: {swings0} swings");
    assert_eq!(swings1, 0, "band 0.6: {swings1} swings");
    assert!(pp1 < 0.7 * pp0, "force p-p {pp0} -> {pp1} kN");
    assert!(x1 < 0.9, "band 0.6 opens to {x1}");
}
