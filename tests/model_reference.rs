//! The model against the closed forms of model.md section 9.

mod common;

use boomplan::model::Workspace;
use boomplan::model::modal::{JointCondition, frequencies};
use boomplan::model::statics::equilibrium;
use std::f64::consts::PI;

const L: f64 = 6.0;
const M: f64 = 600.0;
const EI: f64 = 4.0e6;

fn f_beam(b: f64) -> f64 {
    b * b / (2.0 * PI * L * L) * (EI / (M / L)).sqrt()
}

/// Roots of a scalar function by scanning and bisection.
fn roots(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let mut out = vec![];
    let steps = 20000;
    let mut a = lo;
    for k in 1..=steps {
        let b = lo + (hi - lo) * k as f64 / steps as f64;
        if f(a) * f(b) < 0.0 {
            let (mut x0, mut x1) = (a, b);
            for _ in 0..200 {
                let m = 0.5 * (x0 + x1);
                if f(x0) * f(m) <= 0.0 { x1 = m } else { x0 = m }
            }
            out.push(0.5 * (x0 + x1));
            if out.len() == n {
                break;
            }
        }
        a = b;
    }
    out
}

#[test]
fn clamped_cantilever_frequencies_to_round_off() {
    for modes in [2, 4] {
        let model = common::one_link(L, M, EI, modes, 0.0, "inextensible", 0.0);
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &[0.3]).unwrap();
        let f = frequencies(&model, &mut ws, &st, &JointCondition::Locked);
        for (p, b) in [1.8751040687119611, 4.694091132974175].iter().enumerate() {
            let rel = (f[p] - f_beam(*b)).abs() / f_beam(*b);
            assert!(
                rel < 1e-9,
                "{modes} modes, f{}: {} vs {} ({rel:e})",
                p + 1,
                f[p],
                f_beam(*b)
            );
        }
    }
}

#[test]
fn clamped_cantilever_with_tip_mass_against_characteristic_equation() {
    let tip = 150.0;
    let mu = tip / M;
    // 1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) = 0, scaled by cosh
    let ch = |b: f64| 1.0 / b.cosh() + b.cos() + mu * b * (b.cos() * b.tanh() - b.sin());
    let exact: Vec<f64> = roots(ch, 0.5, 10.0, 2).into_iter().map(f_beam).collect();
    let mut prev_err = [f64::INFINITY; 2];
    for (modes, tol) in [(2, [2e-3, 5e-2]), (4, [1e-4, 2e-3])] {
        let model = common::one_link(L, M, EI, modes, 0.0, "inextensible", tip);
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &[0.0]).unwrap();
        let f = frequencies(&model, &mut ws, &st, &JointCondition::Locked);
        for p in 0..2 {
            let err = (f[p] - exact[p]) / exact[p];
            eprintln!("tip mass {modes} modes f{}: rel error {err:.2e}", p + 1);
            // Ritz: an upper bound that converges
            assert!(
                err > -1e-9,
                "{modes} modes f{}: {} below exact {}",
                p + 1,
                f[p],
                exact[p]
            );
            assert!(err < tol[p], "{modes} modes f{}: rel error {err:e}", p + 1);
            assert!(err < prev_err[p]);
            prev_err[p] = err;
        }
    }
}

#[test]
fn pinned_free_beam_frequencies() {
    // first two flexible modes of a pinned-free beam: b = 3.9266, 7.0686
    let exact = [f_beam(3.926602312047919), f_beam(7.068582745628732)];
    for (modes, tol) in [(2, [1.2e-3, 1.0]), (4, [5e-4, 5e-4])] {
        let model = common::one_link(L, M, EI, modes, 0.0, "inextensible", 0.0);
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &[0.0]).unwrap();
        let f = frequencies(&model, &mut ws, &st, &JointCondition::Free);
        for p in 0..2 {
            let err = (f[p] - exact[p]) / exact[p];
            eprintln!("pinned-free {modes} modes f{}: rel error {err:.2e}", p + 1);
            assert!(
                err > -1e-9 && err < tol[p],
                "{modes} modes, mode {}: {} vs {} ({err:e})",
                p + 1,
                f[p],
                exact[p]
            );
        }
    }
}

#[test]
fn cantilever_sag_under_own_weight_and_tip_mass() {
    let g = 9.81;
    let rho = M / L;
    let tip = 150.0;
    for (modes, tip_mass, tol) in [
        (2, 0.0, 1e-3),
        (2, tip, 4e-3),
        (4, 0.0, 5e-4),
        (4, tip, 5e-4),
    ] {
        let model = common::one_link(L, M, EI, modes, g, "inextensible", tip_mass);
        let mut ws = Workspace::new(&model);
        let st = equilibrium(&model, &mut ws, &[0.0]).unwrap();
        let rigid = boomplan::model::kinematics::tip(&model, &model.pack(&[0.0], &[]));
        let stat = boomplan::model::kinematics::tip(&model, &st.z);
        let sag = rigid[1] - stat[1];
        let exact = rho * g * L.powi(4) / (8.0 * EI) + tip_mass * g * L.powi(3) / (3.0 * EI);
        let err = (sag - exact).abs() / exact;
        assert!(
            err < tol,
            "{modes} modes tip {tip_mass}: sag {sag} vs {exact} ({err:e})"
        );
        // holding torque = weight moment about the pin
        let torque = (M * L / 2.0 + tip_mass * L) * g;
        assert!(
            (st.torques[0] - torque).abs() < 1e-3 * torque,
            "torque {} vs {}",
            st.torques[0],
            torque
        );
        eprintln!("sag {modes} modes, tip mass {tip_mass}: rel error {err:.2e}");
    }
}
