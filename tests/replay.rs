//! `simulate --replay`: replaying the spool commands of a closed-loop
//! simulation reproduces its track.

mod common;
use common::{csv_column as column, problem_boom, replay};

use boomplan::config::{ActuatorKind, Feedforward, load_boom};
use boomplan::control::Actuators;
use boomplan::model::Model;
use boomplan::sim::coupled::{JointTrajectory, SimSettings, simulate_plan};

#[test]
fn replay_of_recorded_commands_reproduces_the_closed_loop_track() {
    let boom = problem_boom("paper-2arm");
    let spec = load_boom(&boom).unwrap();
    let model = Model::new(&spec).unwrap();
    let act = Actuators::from_spec(&spec).unwrap();
    // a smooth joint motion from the paper's start pose: +0.12 / -0.15 rad
    // in 3 s (quintic smoothstep), then 2 s of settling
    let a0 = spec.planner.alpha_start.clone().unwrap();
    let d = [0.12, -0.15];
    let hold = JointTrajectory::hold(&model, &act, &a0, 3.0).unwrap();
    let mut plan = hold.clone();
    let (mut t, mut al, mut ad, mut add) = (vec![], vec![], vec![], vec![]);
    for k in 0..=300 {
        let s = k as f64 / 300.0;
        let (p, v, a) = (
            s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
            30.0 * s * s * (1.0 - s) * (1.0 - s) / 3.0,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / 9.0,
        );
        t.push(3.0 * s);
        al.push((0..2).map(|i| a0[i] + d[i] * p).collect::<Vec<_>>());
        ad.push((0..2).map(|i| d[i] * v).collect::<Vec<_>>());
        add.push((0..2).map(|i| d[i] * a).collect::<Vec<_>>());
    }
    plan.tip = vec![hold.tip[0]; t.len()];
    plan.force_ff = vec![hold.force_ff[0].clone(); t.len()];
    plan.t = t;
    plan.alpha = al;
    plan.alpha_dot = ad;
    plan.alpha_ddot = add;
    let s = SimSettings {
        actuator: ActuatorKind::Hydraulic,
        feedforward: Feedforward::Static,
        dt_output: 0.005,
        settle: 2.0,
        ..SimSettings::from_spec(&spec)
    };
    let r = simulate_plan(&model, &act, &plan, &s).unwrap();
    let mut log = String::from("t,alpha_1,alpha_2,u_1,u_2\n");
    for x in &r.samples {
        log += &format!(
            "{},{},{},{},{}\n",
            x.t, x.y[model.links[0].offset], x.y[model.links[1].offset], x.u_cmd[0], x.u_cmd[1]
        );
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("log.csv"), log).unwrap();
    let o = replay(&boom, &dir.path().join("log.csv"), &dir.path().join("out"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("out/sim.csv")).unwrap();
    let (x, y) = (column(&csv, "tip_x"), column(&csv, "tip_y"));
    let rec = column(&csv, "recorded_u_1");
    let ts = column(&csv, "t");
    assert!(x.len() + 1 >= r.samples.len() && x.len() <= r.samples.len() + 1);
    let nk = x.len().min(r.samples.len());
    assert!((rec[150] - r.samples[150].u_cmd[0]).abs() < 1e-12);
    let mut worst: f64 = 0.0;
    let mut travel: f64 = 0.0;
    for (k, smp) in r.samples.iter().take(nk).enumerate() {
        assert!(
            (ts[k] - smp.t).abs() < 1e-9,
            "row {k}: t {} vs {}",
            ts[k],
            smp.t
        );
        worst = worst.max((x[k] - smp.tip[0]).hypot(y[k] - smp.tip[1]));
        travel =
            travel.max((smp.tip[0] - r.samples[0].tip[0]).hypot(smp.tip[1] - r.samples[0].tip[1]));
    }
    assert!(travel > 0.5, "the motion moves the tip ({travel} m)");
    assert!(worst < 2e-3, "replayed tip differs by up to {worst} m");
    // the replay is open loop: the same commands through a different boom
    // (valve flow +20 %) drift away
    let mut stiff = std::fs::read_to_string(&boom).unwrap();
    stiff = stiff.replace("valve_flow_lpm = 40.0", "valve_flow_lpm = 48.0");
    std::fs::write(dir.path().join("b.toml"), stiff).unwrap();
    let o = replay(
        &dir.path().join("b.toml"),
        &dir.path().join("log.csv"),
        &dir.path().join("out2"),
    );
    assert!(o.status.success());
    let csv = std::fs::read_to_string(dir.path().join("out2/sim.csv")).unwrap();
    let x2 = column(&csv, "tip_x");
    let last = nk - 1;
    assert!((x2[last] - r.samples[last].tip[0]).abs() > 10.0 * worst.max(1e-4));
}
