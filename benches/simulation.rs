//! Simulation speed (model.md section 8).
//!
//! * `free_swing/2x4_1.5s/<method>`: `simulate --free`'s integration of the
//!   two-link chain of `problems/paper-2arm` with four modes a link (10
//!   coordinates), from rest at `alpha = (1.48, -0.43)` for 1.5 s, output
//!   every `[simulation] dt_output` (0.005 s), at the boom file's
//!   `rtol = 1e-4` as `simulate --free` runs it (ROS34PW2, and ROS2 for
//!   comparison) and at the reference tolerance `rtol = 1e-10` (DOP853);
//! * `coupled/default_boom_10s_motion`: `simulate_plan` of the embedded
//!   default boom (5 sections, 2 modes each, hydraulic actuator, dynamic
//!   feed-forward) on a 10 s quintic rest-to-rest joint motion plus 2 s
//!   settle, at the boom file's default tolerance: standing steep (joint 1
//!   at 1.45 rad, the others straight), joint 1 to 1.40 rad and the last
//!   joint folding to -0.2 rad (the gentle motion of `examples/cost_curve.rs`
//!   in 10 s).
//!
//! Each case's counts (steps, evaluations, Jacobians, factorisations) are
//! printed once before it is timed.

use boomplan::config::{BoomSpec, Feedforward, default_boom};
use boomplan::control::Actuators;
use boomplan::model::Model;
use boomplan::sim::coupled::{JointTrajectory, SimSettings, simulate_plan};
use boomplan::sim::free::free_swing_with;
use boomplan::sim::integrator::integrator;
use boomplan::sim::trajectory::{PlanSamples, build_trajectory};
use boomplan::sim::{IntegratorSettings, Method};
use criterion::{Criterion, criterion_group, criterion_main};

/// The free-swing boom: `problems/paper-2arm` with four modes a link, its
/// `rtol` and output step.
fn chain_2x4() -> (Model, f64, f64) {
    let text = include_str!("../problems/paper-2arm/boom.toml");
    let mut spec: BoomSpec = toml::from_str(text).expect("paper-2arm parses");
    spec.links.iter_mut().for_each(|l| l.modes = 4);
    let model = Model::new(&spec).expect("2x4 chain builds");
    (model, spec.simulation.rtol, spec.simulation.dt_output)
}

/// A 10 s quintic rest-to-rest joint motion of the default boom from `a0`
/// to `a1`, sampled every 0.1 s.
fn motion(model: &Model, act: &Actuators, a0: &[f64], a1: &[f64]) -> JointTrajectory {
    const T: f64 = 10.0;
    let mut p = PlanSamples {
        t: Vec::new(),
        alpha: Vec::new(),
        alpha_dot: Some(Vec::new()),
        alpha_ddot: Some(Vec::new()),
    };
    let d: Vec<f64> = a0.iter().zip(a1).map(|(x, y)| y - x).collect();
    for k in 0..=100 {
        let t = T * k as f64 / 100.0;
        let u = t / T;
        let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        let sd = 30.0 * u * u * (1.0 - u) * (1.0 - u) / T;
        let sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T);
        p.t.push(t);
        p.alpha
            .push(a0.iter().zip(&d).map(|(a, d)| a + s * d).collect());
        if let Some(v) = p.alpha_dot.as_mut() {
            v.push(d.iter().map(|d| sd * d).collect());
        }
        if let Some(v) = p.alpha_ddot.as_mut() {
            v.push(d.iter().map(|d| sdd * d).collect());
        }
    }
    build_trajectory(model, act, &p, Feedforward::Dynamic).expect("motion builds")
}

fn bench_free(c: &mut Criterion) {
    let (model, rtol_default, dt_out) = chain_2x4();
    let alpha = [1.48, -0.43];
    let mut g = c.benchmark_group("free_swing/2x4_1.5s");
    for (method, rtol) in [
        (Method::Ros34pw2, rtol_default),
        (Method::Ros2, rtol_default),
        (Method::Dop853, 1e-10),
    ] {
        let s = IntegratorSettings {
            rtol,
            atol: rtol * 1e-2,
            ..IntegratorSettings::default()
        };
        let run = || {
            free_swing_with(&model, &alpha, 1.5, dt_out, integrator(method, s).as_mut())
                .expect("free swing runs")
        };
        let r = run();
        eprintln!(
            "free swing 2x4 1.5 s, {} rtol {rtol:e}: {:?}, energy drift {:.2e}",
            method.name(),
            r.traj.stats,
            r.relative_drift
        );
        g.bench_function(method.name(), |b| b.iter(run));
    }
    g.finish();
}

fn bench_coupled(c: &mut Criterion) {
    let spec = default_boom();
    let model = Model::new(&spec).expect("default boom builds");
    let act = Actuators::from_spec(&spec).expect("default boom's actuators");
    let mut a0 = vec![0.0; model.n];
    a0[0] = 1.45;
    let mut a1 = a0.clone();
    a1[0] = 1.40;
    a1[model.n - 1] = -0.2;
    let tr = motion(&model, &act, &a0, &a1);
    let s = SimSettings {
        settle: 2.0,
        ..SimSettings::from_spec(&spec)
    };
    let r = simulate_plan(&model, &act, &tr, &s).expect("coupled run");
    eprintln!(
        "coupled default boom 12 s: {} steps, {} evaluations, {} Jacobians, {} factorisations, \
         {} rejected",
        r.steps, r.evaluations, r.jacobians, r.factorisations, r.rejected
    );
    let mut g = c.benchmark_group("coupled");
    g.sample_size(10);
    g.bench_function("default_boom_10s_motion", |b| {
        b.iter(|| simulate_plan(&model, &act, &tr, &s).expect("coupled run"))
    });
    g.finish();
}

criterion_group!(benches, bench_free, bench_coupled);
criterion_main!(benches);
