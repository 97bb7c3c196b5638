//! Inverse dynamics along a plan (model.md 7b): the rigid limit against
//! independently written double-pendulum equations, an open-loop round trip
//! through the forward dynamics, holding still, and the quasi-static form.

mod common;
use common::Boom;

use boomplan::model::Workspace;
use boomplan::model::dynamics::forward;
use boomplan::model::statics::equilibrium;
use boomplan::sim::IntegratorSettings;
use boomplan::sim::inverse::{JointMotion, inverse_dynamics, inverse_dynamics_with};
use boomplan::sim::quasi_static::{QuasiStatic, quasi_static, quasi_static_coefficients};

/// Deterministic uniform numbers in `[lo, hi)` (64-bit LCG).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A sampled joint motion.
struct Samples {
    t: Vec<f64>,
    a: Vec<Vec<f64>>,
    ad: Vec<Vec<f64>>,
    add: Vec<Vec<f64>>,
}

impl Samples {
    fn motion(&self) -> JointMotion<'_> {
        JointMotion {
            t: &self.t,
            alpha: &self.a,
            alpha_dot: &self.ad,
            alpha_ddot: &self.add,
        }
    }
}

/// Rest-to-rest minimum-jerk motion `alpha0 -> alpha1` over `[0, dur]`,
/// sampled every `dt`, then held until `t_end`.
fn min_jerk(alpha0: &[f64], alpha1: &[f64], dur: f64, t_end: f64, dt: f64) -> Samples {
    let ns = (t_end / dt).round() as usize + 1;
    let mut s = Samples {
        t: vec![],
        a: vec![],
        ad: vec![],
        add: vec![],
    };
    for k in 0..ns {
        let t = k as f64 * dt;
        let x = (t / dur).min(1.0);
        let p = 10.0 * x.powi(3) - 15.0 * x.powi(4) + 6.0 * x.powi(5);
        let (pd, pdd) = if t < dur {
            (
                (30.0 * x * x - 60.0 * x.powi(3) + 30.0 * x.powi(4)) / dur,
                (60.0 * x - 180.0 * x * x + 120.0 * x.powi(3)) / (dur * dur),
            )
        } else {
            (0.0, 0.0)
        };
        s.t.push(t);
        s.a.push(
            alpha0
                .iter()
                .zip(alpha1)
                .map(|(a, b)| a + (b - a) * p)
                .collect(),
        );
        s.ad.push(
            alpha0
                .iter()
                .zip(alpha1)
                .map(|(a, b)| (b - a) * pd)
                .collect(),
        );
        s.add.push(
            alpha0
                .iter()
                .zip(alpha1)
                .map(|(a, b)| (b - a) * pdd)
                .collect(),
        );
    }
    s
}

/// Two uniform bars with point masses (`(x, m)` per link).
const L: [f64; 2] = [2.5, 1.8];
const MASS: [f64; 2] = [40.0, 25.0];
const PM: [(f64, f64); 2] = [(1.0, 7.0), (1.8, 4.0)];
const G: f64 = 9.81;

fn rigid_double_pendulum() -> Boom {
    let mut t = format!("gravity = {G}\nbase = [0.3, -0.2]\n");
    for i in 0..2 {
        t += &format!(
            "[[links]]\nlength = {}\nmass = {}\nei = 1.0e6\nmodes = 0\n\
             point_masses = [{{ x = {}, mass = {} }}]\n",
            L[i], MASS[i], PM[i].0, PM[i].1
        );
    }
    Boom::new(&common::spec(&t))
}

/// `M(alpha) alpha'' + h(alpha, alpha') + g(alpha)` of the rigid double
/// pendulum in relative angles, written from its Lagrangian in absolute
/// angles `theta_1 = alpha_1`, `theta_2 = alpha_1 + alpha_2`:
/// `T = 1/2 (I_1 + m_2 l_1^2) th1'^2 + l_1 S_2 cos(th2 - th1) th1' th2' +
/// 1/2 I_2 th2'^2`, `U = g ((S_1 + m_2 l_1) sin th1 + S_2 sin th2)`, with
/// `I_i`, `S_i`, `m_i` the second and first moments about joint `i` and the
/// mass of link `i` (bar plus point mass); `tau_alpha = T^T tau_theta`.
fn pendulum_torques(a: &[f64], ad: &[f64], add: &[f64]) -> [f64; 2] {
    let i1 = MASS[0] * L[0] * L[0] / 3.0 + PM[0].1 * PM[0].0 * PM[0].0;
    let s1 = MASS[0] * L[0] / 2.0 + PM[0].1 * PM[0].0;
    let i2 = MASS[1] * L[1] * L[1] / 3.0 + PM[1].1 * PM[1].0 * PM[1].0;
    let s2 = MASS[1] * L[1] / 2.0 + PM[1].1 * PM[1].0;
    let m2 = MASS[1] + PM[1].1;
    let th1 = a[0];
    let th2 = a[0] + a[1];
    let (w1, w2) = (ad[0], ad[0] + ad[1]);
    let (e1, e2) = (add[0], add[0] + add[1]);
    let c = (th2 - th1).cos();
    let sn = (th2 - th1).sin();
    let tau1 = (i1 + m2 * L[0] * L[0]) * e1 + L[0] * s2 * c * e2 - L[0] * s2 * sn * w2 * w2
        + G * (s1 + m2 * L[0]) * th1.cos();
    let tau2 = L[0] * s2 * c * e1 + i2 * e2 + L[0] * s2 * sn * w1 * w1 + G * s2 * th2.cos();
    [tau1 + tau2, tau2]
}

#[test]
fn rigid_boom_torques_match_the_double_pendulum() {
    let model = rigid_double_pendulum();
    let mut rng = Lcg(7);
    let ns = 40;
    let mut s = Samples {
        t: vec![],
        a: vec![],
        ad: vec![],
        add: vec![],
    };
    for k in 0..ns {
        s.t.push(0.05 * k as f64 + rng.next(0.0, 0.01));
        s.a.push(vec![rng.next(-3.0, 3.0), rng.next(-3.0, 3.0)]);
        s.ad.push(vec![rng.next(-2.0, 2.0), rng.next(-2.0, 2.0)]);
        s.add.push(vec![rng.next(-5.0, 5.0), rng.next(-5.0, 5.0)]);
    }
    let id = inverse_dynamics(&model, &model.act.cylinders, s.motion()).unwrap();
    assert_eq!(id.torque.len(), ns);
    let mut worst: f64 = 0.0;
    for k in 0..ns {
        let want = pendulum_torques(&s.a[k], &s.ad[k], &s.add[k]);
        let scale = want[0].abs().max(want[1].abs()).max(1.0);
        for (i, w) in want.iter().enumerate() {
            let e = (id.torque[k][i] - w).abs() / scale;
            worst = worst.max(e);
            assert!(e < 1e-9, "sample {k} joint {i}: {} vs {w}", id.torque[k][i]);
            // no cylinder: the force is the torque, no pressures or ratio
            assert_eq!(id.force[k][i], id.torque[k][i]);
            assert!(id.ratio[k][i].is_nan() && id.p_a[k][i].is_nan());
        }
        assert!(id.q[k].is_empty());
    }
    eprintln!("rigid double pendulum: worst relative torque error {worst:.2e}");
}

/// A flexible boom of `n` links (two modes each, 2 % damping).
fn flexible_boom(n: usize) -> Boom {
    let mut t = String::from("gravity = 9.81\nbase = [0.0, 1.0]\n");
    for i in 0..n {
        let l = [4.0, 3.5, 3.0][i];
        let m = [200.0, 140.0, 90.0][i];
        let ei = [2.0e6, 1.2e6, 6.0e5][i];
        t += &format!(
            "[[links]]\nlength = {l}\nmass = {m}\nei = {ei}\nmodes = 2\ndamping_ratio = 0.02\n\
             point_masses = [{{ x = {l}, mass = 15.0 }}]\n"
        );
    }
    Boom::new(&common::spec(&t))
}

/// Torque at `t` from the samples: cubic Hermite with central-difference
/// (Catmull-Rom) slopes, uniform samples `dt` apart.
fn tau_at(t: f64, dt: f64, tau: &[Vec<f64>], out: &mut [f64]) {
    let ns = tau.len();
    let x = (t / dt).clamp(0.0, (ns - 1) as f64);
    let k = (x.floor() as usize).min(ns - 2);
    let s = x - k as f64;
    let slope = |j: usize, i: usize| {
        let (a, b) = (j.saturating_sub(1), (j + 1).min(ns - 1));
        (tau[b][i] - tau[a][i]) / (b - a) as f64
    };
    let (h00, h10, h01, h11) = (
        2.0 * s.powi(3) - 3.0 * s * s + 1.0,
        s.powi(3) - 2.0 * s * s + s,
        -2.0 * s.powi(3) + 3.0 * s * s,
        s.powi(3) - s * s,
    );
    for (i, o) in out.iter_mut().enumerate() {
        *o = h00 * tau[k][i] + h10 * slope(k, i) + h01 * tau[k + 1][i] + h11 * slope(k + 1, i);
    }
}

#[test]
fn open_loop_round_trip_reproduces_the_plan() {
    for n in [2, 3] {
        let model = flexible_boom(n);
        let nd = model.ndof;
        let a0: Vec<f64> = [0.3, -0.5, -0.4][..n].to_vec();
        let a1: Vec<f64> = [0.9, -1.1, 0.2][..n].to_vec();
        let dt = 2e-3;
        let plan = min_jerk(&a0, &a1, 1.6, 2.0, dt);
        let id = inverse_dynamics(&model, &model.act.cylinders, plan.motion()).unwrap();
        eprintln!(
            "{n} links: {} samples, {} steps, {} rejected, {} evaluations",
            plan.t.len(),
            id.stats.steps,
            id.stats.rejected,
            id.stats.evaluations
        );
        // the elastic coordinates really move (the test would be weak
        // otherwise): their dynamic part is well above the error bound
        let mut ws = Workspace::new(&model);
        let st0 = equilibrium(&model, &mut ws, &a0).unwrap();
        let qmax = id
            .q_dot
            .iter()
            .flat_map(|v| v.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(qmax > 1e-3, "q' peak {qmax}");

        // forward dynamics with the sampled torques, classic RK4 at dt / 2
        let mut z = st0.z.clone();
        let mut zd = vec![0.0; nd];
        let h = dt / 2.0;
        let steps = ((plan.t.last().unwrap() / h).round()) as usize;
        let mut tau = vec![0.0; n];
        let mut k_z = vec![vec![0.0; nd]; 4];
        let mut k_v = vec![vec![0.0; nd]; 4];
        let mut zs = vec![0.0; nd];
        let mut vs = vec![0.0; nd];
        let mut worst: f64 = 0.0;
        for step in 0..steps {
            let t = step as f64 * h;
            for st in 0..4 {
                let (c, tt) = match st {
                    0 => (0.0, t),
                    1 | 2 => (0.5, t + 0.5 * h),
                    _ => (1.0, t + h),
                };
                for j in 0..nd {
                    let (pz, pv) = if st == 0 {
                        (0.0, 0.0)
                    } else {
                        (k_z[st - 1][j], k_v[st - 1][j])
                    };
                    zs[j] = z[j] + c * h * pz;
                    vs[j] = zd[j] + c * h * pv;
                }
                tau_at(tt, dt, &id.torque, &mut tau);
                assert!(forward(&model, &mut ws, &zs, &vs, &tau));
                k_z[st].copy_from_slice(&vs);
                k_v[st].copy_from_slice(&ws.zdd);
            }
            for j in 0..nd {
                z[j] += h / 6.0 * (k_z[0][j] + 2.0 * k_z[1][j] + 2.0 * k_z[2][j] + k_z[3][j]);
                zd[j] += h / 6.0 * (k_v[0][j] + 2.0 * k_v[1][j] + 2.0 * k_v[2][j] + k_v[3][j]);
            }
            if (step + 1) % 2 == 0 {
                let ks = step / 2 + 1;
                for i in 0..n {
                    let e = (z[model.alpha_index(i)] - plan.a[ks][i]).abs();
                    worst = worst.max(e);
                }
                // and the elastic coordinates follow the inverse solution
                let mut j = 0;
                for (i, l) in model.links.iter().enumerate() {
                    for p in 0..l.modes {
                        let e = (z[model.q_index(i, p)] - id.q[ks][j]).abs();
                        assert!(e < 1e-5, "t {} q_{i}_{p}: {e:e}", plan.t[ks]);
                        j += 1;
                    }
                }
            }
        }
        eprintln!("{n} links: open-loop joint error {worst:.2e} rad over 2 s");
        assert!(worst < 1e-4, "{n} links: joint error {worst:e} rad");
    }
}

#[test]
fn holding_still_gives_the_static_torques() {
    for model in [
        flexible_boom(3),
        Boom::new(&boomplan::config::default_boom()),
    ] {
        let n = model.n;
        let alpha: Vec<f64> = (0..n).map(|i| if i == 0 { 0.6 } else { -0.3 }).collect();
        let plan = min_jerk(&alpha, &alpha, 1.0, 3.0, 0.01);
        let id = inverse_dynamics(&model, &model.act.cylinders, plan.motion()).unwrap();
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &alpha).unwrap();
        let qs: Vec<f64> = model.modal(&st.z).concat();
        let scale = st.torques.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..plan.t.len() {
            for i in 0..n {
                let e = (id.torque[k][i] - st.torques[i]).abs();
                assert!(e < 1e-10 * scale, "sample {k} joint {i}: {e:e} N m");
            }
            for (j, q) in id.q[k].iter().enumerate() {
                assert!(
                    (q - qs[j]).abs() < 1e-12,
                    "sample {k} q[{j}]: {q} vs {}",
                    qs[j]
                );
                assert!(id.q_dot[k][j].abs() < 1e-12);
            }
        }
        // default boom: cylinder forces, pressures and ratios are consistent
        // with the cylinder geometry and the available force
        if model.spec.links.iter().all(|l| l.cylinder.is_some()) {
            let hyd = &model.spec.hydraulics;
            let (ps, pt) = (hyd.supply_bar * 1e5, hyd.tank_bar * 1e5);
            for (i, l) in model.spec.links.iter().enumerate() {
                let c = l.cylinder.as_ref().unwrap();
                let geo = boomplan::geometry::CylinderGeometry {
                    a: c.parent_point,
                    b: c.link_point,
                    y_min: c.length_range[0],
                    y_max: c.length_range[1],
                };
                let f = st.torques[i] / geo.moment_arm(alpha[i]);
                let aa = std::f64::consts::PI / 4.0 * (c.bore_mm * 1e-3).powi(2);
                let ab = aa - std::f64::consts::PI / 4.0 * (c.rod_mm * 1e-3).powi(2);
                let (ratio, pa, pb) = if f >= 0.0 {
                    (f / (ps * aa - pt * ab), (f + ab * pt) / aa, pt)
                } else {
                    (f / (ps * ab - pt * aa), pt, (aa * pt - f) / ab)
                };
                let last = plan.t.len() - 1;
                assert!((id.force[last][i] - f).abs() < 1e-9 * f.abs());
                assert!((id.ratio[last][i] - ratio).abs() < 1e-9);
                assert!((id.p_a[last][i] - pa).abs() < 1e-6 * pa.abs().max(1e5));
                assert!((id.p_b[last][i] - pb).abs() < 1e-6 * pb.abs().max(1e5));
            }
            let pk = id.peak_ratio;
            let worst = id.ratio[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!((pk.ratio.abs() - worst).abs() < 1e-9, "{pk:?}");
            assert!((pk.ratio - id.ratio[pk.sample][pk.joint]).abs() < 1e-15);
        }
    }
}

#[test]
fn quasi_static_coefficients_match_the_torques() {
    let model = flexible_boom(3);
    let mut rng = Lcg(11);
    let mut qs = QuasiStatic::new(&model);
    for trial in 0..8 {
        let alpha = vec![rng.next(0.0, 1.2), rng.next(-1.2, 0.3), rng.next(-1.0, 1.0)];
        let da: Vec<f64> = (0..3).map(|_| rng.next(-1.0, 1.0)).collect();
        let d2a: Vec<f64> = (0..3).map(|_| rng.next(-2.0, 2.0)).collect();
        let c = quasi_static_coefficients(&model, &alpha, &da, &d2a).unwrap();
        let cw = qs.coefficients(&alpha, &da, &d2a).unwrap(); // warm-started
        for i in 0..3 {
            for (x, y) in [(c.a[i], cw.a[i]), (c.b[i], cw.b[i]), (c.c[i], cw.c[i])] {
                assert!(
                    (x - y).abs() < 1e-9 * (1.0 + x.abs()),
                    "warm start {x} vs {y}"
                );
            }
        }
        for _ in 0..4 {
            let sd = rng.next(-2.0, 2.0);
            let sdd = rng.next(-3.0, 3.0);
            let ad: Vec<f64> = da.iter().map(|d| d * sd).collect();
            let add: Vec<f64> = (0..3).map(|i| da[i] * sdd + d2a[i] * sd * sd).collect();
            let tau = quasi_static(&model, &alpha, &ad, &add).unwrap();
            let scale = tau.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (i, t) in tau.iter().enumerate() {
                let lin = c.a[i] * sdd + c.b[i] * sd * sd + c.c[i];
                assert!(
                    (lin - t).abs() < 1e-9 * scale,
                    "trial {trial} joint {i}: {lin} vs {t}"
                );
            }
        }
        // c is the static holding torque
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &alpha).unwrap();
        for i in 0..3 {
            assert!((c.c[i] - st.torques[i]).abs() < 1e-9 * st.torques[i].abs().max(1.0));
        }
        // and the dynamic parts are not trivially zero
        assert!(c.a.iter().any(|v| v.abs() > 1.0) && c.b.iter().any(|v| v.abs() > 1.0));
    }
}

/// Largest gaps along a slow plan of duration `dur`, relative to the holding
/// torque: (quasi-static vs inverse-dynamics torque, the quasi-static
/// torque's own dynamic part `tau - tau_s`, `|q - q_s|` in m).
fn slow_gaps(model: &Boom, dur: f64) -> (f64, f64, f64) {
    let plan = min_jerk(&[0.2, -0.8], &[0.8, -0.2], dur, dur, 0.1);
    let tight = IntegratorSettings {
        rtol: 1e-8,
        atol: 1e-10,
        ..IntegratorSettings::inverse()
    };
    let id = inverse_dynamics_with(model, &model.act.cylinders, plan.motion(), &tight).unwrap();
    let mut qs = QuasiStatic::new(model);
    let (mut gap, mut dyn_part, mut dq): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for k in 0..plan.t.len() {
        let tau = qs.torques(&plan.a[k], &plan.ad[k], &plan.add[k]).unwrap();
        let hold = qs.torques(&plan.a[k], &[0.0; 2], &[0.0; 2]).unwrap();
        for i in 0..2 {
            let scale = hold[i].abs();
            gap = gap.max((id.torque[k][i] - tau[i]).abs() / scale);
            dyn_part = dyn_part.max((tau[i] - hold[i]).abs() / scale);
        }
        let z = qs.statics(&plan.a[k]).unwrap().to_vec();
        for (q, s) in id.q[k].iter().zip(model.modal(&z).concat()) {
            dq = dq.max((q - s).abs());
        }
    }
    (gap, dyn_part, dq)
}

#[test]
fn quasi_static_is_the_slow_limit_of_the_inverse_dynamics() {
    // 0.6 rad in 15 s and in 30 s: far below the first natural frequency
    // (~2 Hz). What the quasi-static form leaves out (the elastic
    // coordinates' inertial deflection and their accelerations) scales with
    // alpha'' ~ 1 / T^2, and is a small part of the dynamic torque.
    let model = flexible_boom(2);
    let (gap15, dyn15, dq15) = slow_gaps(&model, 15.0);
    let (gap30, dyn30, dq30) = slow_gaps(&model, 30.0);
    eprintln!(
        "slow motion: quasi-static vs inverse dynamics {gap15:.2e} / {gap30:.2e} of the holding \
         torque over 15 / 30 s (dynamic part {dyn15:.2e} / {dyn30:.2e}); |q - q_s| {dq15:.2e} / \
         {dq30:.2e} m"
    );
    assert!(gap30 < 2e-4, "{gap30:e}");
    assert!(gap30 < 0.05 * dyn30, "{gap30:e} vs {dyn30:e}");
    // at least quadratic decay (the start-up transient, driven by the
    // jerk ~ 1 / T^3, decays faster still)
    let ratio = gap30 / gap15;
    assert!(ratio < 0.3, "gap ratio {ratio} (at most 1/4 expected)");
    let ratio = dq30 / dq15;
    assert!(
        (0.15..0.35).contains(&ratio),
        "q gap ratio {ratio} (1/4 expected)"
    );
}

/// Cost on the default 5-section boom: a 500-sample plan over 10 s.
#[test]
fn default_boom_plan_cost() {
    let model = Boom::new(&boomplan::config::default_boom());
    let a0 = [0.4, -0.6, -0.6, -0.6, -0.4];
    let a1 = [0.9, -1.0, -0.3, -0.9, -0.2];
    let plan = min_jerk(&a0, &a1, 9.98, 9.98, 0.02);
    assert_eq!(plan.t.len(), 500);
    let t0 = std::time::Instant::now();
    let id = inverse_dynamics(&model, &model.act.cylinders, plan.motion()).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    eprintln!(
        "default boom, 500 samples: {:.2} ms, {} steps, {} rejected, {} evaluations, peak ratio \
         {:.3} (sample {}, joint {})",
        wall * 1e3,
        id.stats.steps,
        id.stats.rejected,
        id.stats.evaluations,
        id.peak_ratio.ratio,
        id.peak_ratio.sample,
        id.peak_ratio.joint + 1
    );
    // accuracy of the default settings
    let tight = inverse_dynamics_with(
        &model,
        &model.act.cylinders,
        plan.motion(),
        &IntegratorSettings {
            rtol: 1e-8,
            atol: 1e-10,
            ..IntegratorSettings::inverse()
        },
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..5 {
        let peak = tight.torque.iter().fold(0.0f64, |m, v| m.max(v[i].abs()));
        for k in 0..500 {
            worst = worst.max((id.torque[k][i] - tight.torque[k][i]).abs() / peak);
        }
    }
    eprintln!("default tolerances vs 1e-8 / 1e-10: {worst:.2e} of the peak torque");
    assert!(worst < 1e-3, "{worst:e}");
    assert!(id.peak_ratio.ratio.abs() > 0.1 && id.peak_ratio.ratio.abs() < 1.0);
}
