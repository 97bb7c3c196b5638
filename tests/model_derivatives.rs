//! The equations of motion against the Lagrangian, by finite differences of
//! independently computed energies (seeded proptest, random states).

mod common;

use boomplan::model::dynamics::{Parts, evaluate, gravity_energy};
use boomplan::model::kinematics::mass_point_positions;
use boomplan::model::{Model, Workspace};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn cfg() -> Config {
    Config {
        cases: 24,
        rng_seed: RngSeed::Fixed(0x5eed_b00e),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Kinetic energy from point velocities by central differences of the
/// world positions: independent of the mass-matrix code.
fn kinetic_energy_indep(model: &Model, z: &[f64], zd: &[f64]) -> f64 {
    let eps = 1e-5;
    let zp: Vec<f64> = z.iter().zip(zd).map(|(a, b)| a + eps * b).collect();
    let zm: Vec<f64> = z.iter().zip(zd).map(|(a, b)| a - eps * b).collect();
    let pp = mass_point_positions(model, &zp);
    let pm = mass_point_positions(model, &zm);
    let masses: Vec<f64> = model
        .links
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.mass))
        .collect();
    masses
        .iter()
        .zip(pp.iter().zip(&pm))
        .map(|(m, (a, b))| {
            let v = [(a[0] - b[0]) / (2.0 * eps), (a[1] - b[1]) / (2.0 * eps)];
            0.5 * m * (v[0] * v[0] + v[1] * v[1])
        })
        .sum()
}

fn quad(m: &[f64], n: usize, x: &[f64]) -> f64 {
    (0..n)
        .map(|r| x[r] * (0..n).map(|k| m[r * n + k] * x[k]).sum::<f64>())
        .sum()
}

fn state(model: &Model, seed: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = model.ndof;
    let mut z = vec![0.0; n];
    let mut zd = vec![0.0; n];
    for k in 0..n {
        let a = seed[k % seed.len()] * (1.0 + 0.37 * k as f64).sin();
        let b = seed[(k + 3) % seed.len()] * (0.5 + 0.71 * k as f64).cos();
        if model.is_joint(k) {
            z[k] = 1.5 * a;
            zd[k] = b;
        } else {
            z[k] = 0.3 * a;
            zd[k] = 0.5 * b;
        }
    }
    (z, zd)
}

fn models() -> Vec<Model> {
    vec![
        common::chain(3, 2, 9.81, "inextensible", 2e5),
        common::chain(2, 4, 9.81, "linear", 1e5),
        common::chain(3, 1, 9.81, "paper", 1e5),
        common::chain(2, 6, 9.81, "inextensible", 1e6),
    ]
}

proptest! {
    #![proptest_config(cfg())]

    /// `1/2 z'^T M z'` equals the kinetic energy of the particles, and `M`
    /// is symmetric positive definite.
    #[test]
    fn mass_matrix_is_kinetic_energy_hessian(seed in prop::collection::vec(-1.0f64..1.0, 8)) {
        for model in models() {
            let (z, zd) = state(&model, &seed);
            let mut ws = Workspace::new(&model);
            evaluate(&model, &mut ws, &z, &zd, Parts::All);
            let n = model.ndof;
            let t_m = 0.5 * quad(&ws.mass, n, &zd);
            let t_i = kinetic_energy_indep(&model, &z, &zd);
            prop_assert!((t_m - t_i).abs() <= 1e-7 * t_i.abs().max(1.0), "T {t_m} vs {t_i}");
            for r in 0..n {
                for k in 0..n {
                    prop_assert!((ws.mass[r * n + k] - ws.mass[k * n + r]).abs() < 1e-9);
                }
            }
            let mut l = ws.mass.clone();
            prop_assert!(boomplan::model::linalg::cholesky_in_place(&mut l, n));
        }
    }

    /// `h = M' z' - dT/dz` (Lagrange's equations with `T = 1/2 z'^T M z'`).
    #[test]
    fn velocity_terms_follow_from_lagrangian(seed in prop::collection::vec(-1.0f64..1.0, 8)) {
        for model in models() {
            let (z, zd) = state(&model, &seed);
            let n = model.ndof;
            let mut ws = Workspace::new(&model);
            evaluate(&model, &mut ws, &z, &zd, Parts::All);
            let h = ws.h.clone();
            let eps = 1e-6;
            let mass_at = |ws: &mut Workspace, zz: &[f64]| {
                evaluate(&model, ws, zz, &zd, Parts::All);
                ws.mass.clone()
            };
            let zp: Vec<f64> = z.iter().zip(&zd).map(|(a, b)| a + eps * b).collect();
            let zm: Vec<f64> = z.iter().zip(&zd).map(|(a, b)| a - eps * b).collect();
            let mp = mass_at(&mut ws, &zp);
            let mm = mass_at(&mut ws, &zm);
            let mut expected = vec![0.0; n];
            for r in 0..n {
                expected[r] = (0..n).map(|k| (mp[r * n + k] - mm[r * n + k]) / (2.0 * eps) * zd[k]).sum();
            }
            for i in 0..n {
                let mut zi = z.clone();
                zi[i] += eps;
                let a = mass_at(&mut ws, &zi);
                zi[i] -= 2.0 * eps;
                let b = mass_at(&mut ws, &zi);
                let dm: Vec<f64> = a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * eps)).collect();
                expected[i] -= 0.5 * quad(&dm, n, &zd);
            }
            let scale = h.iter().chain(&expected).fold(1.0f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                prop_assert!((h[i] - expected[i]).abs() < 1e-6 * scale, "h[{i}] {} vs {}", h[i], expected[i]);
            }
        }
    }

    /// The generalised gravity force is the gradient of `U_g`.
    #[test]
    fn gravity_is_potential_gradient(seed in prop::collection::vec(-1.0f64..1.0, 8)) {
        for model in models() {
            let (z, zd) = state(&model, &seed);
            let n = model.ndof;
            let mut ws = Workspace::new(&model);
            evaluate(&model, &mut ws, &z, &zd, Parts::All);
            let g_all = ws.grav.clone();
            evaluate(&model, &mut ws, &z, &zd, Parts::Gravity);
            let eps = 1e-6;
            for i in 0..n {
                let mut zi = z.clone();
                zi[i] += eps;
                let up = gravity_energy(&model, &zi);
                zi[i] -= 2.0 * eps;
                let um = gravity_energy(&model, &zi);
                let fd = (up - um) / (2.0 * eps);
                let scale = model.characteristic_energy();
                prop_assert!((ws.grav[i] - fd).abs() < 1e-7 * scale, "g[{i}] {} vs {fd}", ws.grav[i]);
                prop_assert!((ws.grav[i] - g_all[i]).abs() < 1e-9 * scale);
            }
        }
    }
}
