//! Planner speed: 500 path samples on a five-section, 42.5 m boom (two
//! modes per section), and on the default boom along the slab line of
//! `problems/pump-42m5-slab` (tip at 4.5 m from 32 m out back to 18 m),
//! flex and rigid planners.

use boomplan::config::BoomSpec;
use boomplan::model::Model;
use boomplan::plan::ik::{PlannerKind, PlannerSettings, plan};
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "shared/slab.rs"]
mod slab;
use slab::setup_slab;

const BOOM5: &str = r#"
gravity = 9.81
base = [0.0, 3.2]
ground_y = 0.0
clearance = 0.5
[[links]]
length = 9.5
mass = 2400.0
ei = 2.0e9
point_masses = [{ x = 9.5, mass = 200.0 }]
joint_limits = [-0.2, 1.6]
[[links]]
length = 8.8
mass = 1800.0
ei = 1.0e9
point_masses = [{ x = 8.8, mass = 150.0 }]
joint_limits = [-2.8, 0.3]
[[links]]
length = 8.4
mass = 1300.0
ei = 5.0e8
point_masses = [{ x = 8.4, mass = 120.0 }]
joint_limits = [-0.3, 2.8]
[[links]]
length = 8.0
mass = 900.0
ei = 2.5e8
point_masses = [{ x = 8.0, mass = 90.0 }]
joint_limits = [-2.8, 2.8]
[[links]]
length = 7.8
mass = 600.0
ei = 1.2e8
point_masses = [{ x = 7.8, mass = 250.0 }]
joint_limits = [-2.8, 2.8]
"#;

fn setup() -> (Model, PlannerSettings, Vec<[f64; 2]>, Vec<Option<usize>>) {
    let spec: BoomSpec = toml::from_str(BOOM5).expect("boom");
    let m = Model::new(&spec).expect("model");
    let s = PlannerSettings::from_spec(&spec).expect("settings");
    // 500 samples 0.06 m apart on a 30 m polyline.
    let wp: [[f64; 2]; 3] = [[22.0, 18.0], [30.0, 12.0], [34.0, 4.0]];
    let total: f64 = wp
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let n = 500;
    let mut pts = Vec::with_capacity(n);
    for k in 0..n {
        let mut d = total * k as f64 / (n - 1) as f64;
        let mut p = wp[wp.len() - 1];
        for w in wp.windows(2) {
            let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if d <= l {
                let t = d / l;
                p = [
                    w[0][0] + t * (w[1][0] - w[0][0]),
                    w[0][1] + t * (w[1][1] - w[0][1]),
                ];
                break;
            }
            d -= l;
        }
        pts.push(p);
    }
    let wi = (0..n)
        .map(|k| if k == 0 { Some(0) } else { None })
        .collect();
    (m, s, pts, wi)
}

fn report(name: &str, m: &Model, s: &PlannerSettings, pts: &[[f64; 2]], wi: &[Option<usize>]) {
    for kind in [PlannerKind::Flex, PlannerKind::Rigid] {
        let p = plan(m, pts, None, wi, s, kind).expect("plan");
        eprintln!(
            "{name} {}: {:?}, {} SQP iterations (after {} on the coarse level), {} QPs, {} QP iterations, objective {:.6e}, residual {:.2e} m, {:.1} ms (warm start {:.1}, QPs {:.1} of which Clarabel {:.1}, line searches {:.1})",
            kind.name(),
            p.status,
            p.iterations,
            p.coarse_iterations,
            p.qp_solves,
            p.qp_iterations,
            p.objective,
            p.max_position_residual_m,
            1e3 * p.wall_time_s,
            1e3 * p.warm_start_time_s,
            1e3 * p.qp_time_s,
            1e3 * p.clarabel_time_s,
            1e3 * p.line_search_time_s
        );
    }
}

fn bench(c: &mut Criterion) {
    let (m, s, pts, wi) = setup_slab(500);
    report("default boom, slab line", &m, &s, &pts, &wi);
    let mut g = c.benchmark_group("planner_500_samples_default_boom_slab");
    g.sample_size(10);
    g.bench_function("flex", |b| {
        b.iter(|| plan(&m, &pts, None, &wi, &s, PlannerKind::Flex).expect("plan"))
    });
    g.bench_function("rigid", |b| {
        b.iter(|| plan(&m, &pts, None, &wi, &s, PlannerKind::Rigid).expect("plan"))
    });
    g.finish();

    let (m, s, pts, wi) = setup();
    report("5 sections, polyline", &m, &s, &pts, &wi);
    let mut g = c.benchmark_group("planner_500_samples_5_sections");
    g.sample_size(10);
    g.bench_function("flex", |b| {
        b.iter(|| plan(&m, &pts, None, &wi, &s, PlannerKind::Flex).expect("plan"))
    });
    g.bench_function("rigid", |b| {
        b.iter(|| plan(&m, &pts, None, &wi, &s, PlannerKind::Rigid).expect("plan"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
