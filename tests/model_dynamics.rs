//! Dynamics checks: energy conservation (model.md 8), geometric stiffening
//! (section 9, Southwell), the rigid limit against independently written
//! double-pendulum equations.
#![allow(clippy::needless_range_loop)]

mod common;

use boomplan::model::dynamics::{Parts, evaluate, forward};
use boomplan::model::{Model, Workspace};
use boomplan::sim::IntegratorSettings;
use boomplan::sim::free::free_swing;
use nalgebra::DMatrix;

/// Tolerances tight enough for the energy and rigid-limit checks.
fn tight() -> IntegratorSettings {
    IntegratorSettings {
        rtol: 1e-9,
        atol: 1e-10,
        ..Default::default()
    }
}

#[test]
fn energy_is_conserved_on_free_swings() {
    for kin in ["inextensible", "linear"] {
        for (n, modes) in [(1, 2), (2, 2), (5, 2)] {
            let model = common::chain(n, modes, 9.81, kin, 3e6);
            let alpha: Vec<f64> = (0..n)
                .map(|i| if i == 0 { 0.9 } else { -0.4 + 0.2 * i as f64 })
                .collect();
            let run = free_swing(&model, &alpha, 10.0, 0.01, &tight()).unwrap();
            eprintln!(
                "{kin} {n} links: energy drift {:.2e} of m g l, {} steps",
                run.relative_drift, run.traj.stats.steps
            );
            assert!(
                run.relative_drift < 1e-6,
                "{kin} {n} links: drift {:e}",
                run.relative_drift
            );
            // it really moved
            let a_end = run.traj.y.last().unwrap()[0];
            assert!((a_end - alpha[0]).abs() > 1e-3);
        }
    }
}

/// First in-plane bending frequency of a cantilever spun at constant rate:
/// `w1^2 = w0^2 + (1.193 - 1) Omega^2` with foreshortening, and
/// `w0^2 - Omega^2` (softening) with linear kinematics.
#[test]
fn spinning_cantilever_stiffens_by_southwell() {
    let omega: f64 = 4.0;
    for (kin, coeff, tol) in [("inextensible", 0.193, 0.01), ("linear", -1.0, 1e-6)] {
        for modes in [2, 4] {
            let model = common::one_link(6.0, 600.0, 4.0e6, modes, 0.0, kin, 0.0);
            let nd = model.ndof;
            let mut ws = Workspace::new(&model);
            // linearise the q rows about q = 0 with alpha' = Omega, alpha'' = 0
            let z = vec![0.0; nd];
            let mut zd = vec![0.0; nd];
            zd[0] = omega;
            let nq = nd - 1;
            let eps = 1e-6;
            let mut keff = DMatrix::zeros(nq, nq);
            for c in 0..nq {
                let mut zp = z.clone();
                zp[1 + c] = eps;
                evaluate(&model, &mut ws, &zp, &zd, Parts::All);
                let hp = ws.h.clone();
                zp[1 + c] = -eps;
                evaluate(&model, &mut ws, &zp, &zd, Parts::All);
                for r in 0..nq {
                    keff[(r, c)] = (hp[1 + r] - ws.h[1 + r]) / (2.0 * eps);
                }
                keff[(c, c)] += model.links[0].stiffness[c];
            }
            let keff = (&keff + keff.transpose()) * 0.5;
            evaluate(&model, &mut ws, &z, &zd, Parts::All);
            let m = DMatrix::from_fn(nq, nq, |r, c| ws.mass[(1 + r) * nd + 1 + c]);
            let ev = boomplan::model::modal::generalized_eigenvalues(&keff, &m).unwrap();
            let w0sq = model.links[0].stiffness[0] / model.links[0].clamped_mass[0];
            let measured = (ev[0] - w0sq) / (omega * omega);
            eprintln!("{kin} {modes} modes: (w1^2 - w0^2)/Omega^2 = {measured:.5}");
            assert!(
                (measured - coeff).abs() < tol * coeff.abs().max(1.0) + 1e-9,
                "{kin}: {measured} vs {coeff}"
            );
        }
    }
}

/// `modes = 0`: a rigid double pendulum of uniform bars with a point mass,
/// written out by hand (relative angles, absolute th1 = a1, th2 = a1 + a2).
#[test]
fn rigid_limit_is_the_double_pendulum() {
    let text = "gravity = 9.81\n[[links]]\nlength = 2.0\nmass = 3.0\nei = 1.0\nmodes = 0\npoint_masses = [{ x = 2.0, mass = 1.5 }]\n[[links]]\nlength = 1.5\nmass = 2.0\nei = 1.0\nmodes = 0\npoint_masses = [{ x = 0.5, mass = 0.7 }]\n";
    let model = Model::new(&common::spec(text)).unwrap();
    let (l1, m1, p1, l2, m2, pm2, x2, g) = (2.0, 3.0, 1.5, 1.5, 2.0, 0.7, 0.5, 9.81);
    let mut ws = Workspace::new(&model);
    for k in 0..20 {
        let a = [0.3 + 0.2 * k as f64, -1.0 + 0.13 * k as f64];
        let ad = [0.5 - 0.07 * k as f64, 0.8 * (k as f64).sin()];
        let tau = [3.0 * (k as f64).cos(), -1.0];
        assert!(forward(&model, &mut ws, &a, &ad, &tau));
        // independent: absolute coordinates th1, th2 (th2 = a1 + a2)
        let (t1, t2) = (a[0], a[0] + a[1]);
        let (w1, w2) = (ad[0], ad[0] + ad[1]);
        // link 2 inertia about its base, first moment
        let j2 = m2 * l2 * l2 / 3.0 + pm2 * x2 * x2;
        let s2 = m2 * l2 / 2.0 + pm2 * x2;
        let m2tot = m2 + pm2;
        let j1 = m1 * l1 * l1 / 3.0 + (p1 + m2tot) * l1 * l1;
        let c = (t1 - t2).cos();
        let sn = (t1 - t2).sin();
        // M in absolute coords
        let m11 = j1;
        let m12 = s2 * l1 * c;
        let m22 = j2;
        // gravity and centripetal terms
        let g1 = (m1 * l1 / 2.0 + (p1 + m2tot) * l1) * g * t1.cos();
        let g2 = s2 * g * t2.cos();
        let h1 = s2 * l1 * sn * w2 * w2;
        let h2 = -s2 * l1 * sn * w1 * w1;
        // generalized forces in absolute coords: Q_th1 = tau1 - tau2, Q_th2 = tau2
        let q1 = tau[0] - tau[1] - h1 - g1;
        let q2 = tau[1] - h2 - g2;
        let det = m11 * m22 - m12 * m12;
        let th1dd = (m22 * q1 - m12 * q2) / det;
        let th2dd = (m11 * q2 - m12 * q1) / det;
        let exp = [th1dd, th2dd - th1dd];
        for i in 0..2 {
            assert!(
                (ws.zdd[i] - exp[i]).abs() < 1e-10 * (1.0 + exp[i].abs()),
                "case {k} joint {i}: {} vs {}",
                ws.zdd[i],
                exp[i]
            );
        }
    }
}

/// A link with modes and a huge EI swings like the rigid link.
#[test]
fn stiff_flexible_chain_swings_like_rigid() {
    let flex = common::chain(3, 2, 9.81, "inextensible", 1e10);
    let rigid = common::chain(3, 0, 9.81, "inextensible", 1e10);
    let alpha = [0.8, -0.5, 0.4];
    let a = free_swing(&flex, &alpha, 1.0, 0.1, &tight()).unwrap();
    let b = free_swing(&rigid, &alpha, 1.0, 0.1, &tight()).unwrap();
    let ya = a.traj.y.last().unwrap();
    let yb = b.traj.y.last().unwrap();
    for i in 0..3 {
        let d = (ya[flex.alpha_index(i)] - yb[i]).abs();
        assert!(d < 1e-4, "joint {i}: {d}");
    }
    let drift = b.traj.y.last().unwrap()[0] - alpha[0];
    assert!(drift.abs() > 0.01, "it moved");
}
