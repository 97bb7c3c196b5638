//! The linearised closed loop at a held pose (`pose`'s `closed_loop`,
//! interface.md): the coupled system of model.md 4-7 (mechanics, oil
//! columns, valve lag, the spool law with its pressure feedback and gain
//! schedule) holding the pose `alpha`, linearised about its static
//! equilibrium,
//!
//! ```text
//! x' = f(x)  ->  dx' = A dx,   A = df/dx (x_s)
//! ```
//!
//! with `A` by central differences of [`CoupledSystem::rhs`]. Each complex
//! pair `lambda = -zeta w +- i w sqrt(1 - zeta^2)` of `A` is a mode of the
//! closed loop with undamped frequency `w = |lambda|` (rad/s) and damping
//! ratio `zeta = -Re(lambda) / |lambda|`; a pair with `Re(lambda) > 0` grows.
//!
//! Coulomb friction `F_c tanh(y' / v_s)` is left out of the linearisation:
//! about rest its slope `F_c / v_s` is a stiction damper that holds only
//! while the stroke moves slower than `v_s` (mm/s); a vibration of the boom
//! slides through it, so the modes are those of the viscous friction alone
//! (a conservative damping figure).

use super::coupled::{CoupledSystem, JointTrajectory, SimSettings};
use crate::model::Model;
use nalgebra::DMatrix;

/// One oscillatory mode of the linearised closed loop.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClosedLoopMode {
    /// Hz, undamped frequency `|lambda| / 2 pi`.
    pub frequency_hz: f64,
    /// Damping ratio `-Re(lambda) / |lambda|` (negative: the mode grows).
    pub damping_ratio: f64,
}

/// rad/s: eigenvalues smaller than this are the loop's neutral directions,
/// not modes (a zero-lap valve at null without leakage leaves the two
/// chambers' common pressure level free: an eigenvalue 0 that the
/// differences resolve to about 1e-3).
const NEUTRAL: f64 = 0.05;

/// Pairs damped at least this much are not vibration modes: the position
/// loops' real poles, split into a pair by rounding where two of them meet.
const OVERDAMPED: f64 = 0.95;

/// Relative step of the central differences (of `max(|x_k|, floor_k)`).
const FD_STEP: f64 = 1e-6;

/// The closed loop holding `alpha` (rad) with the simulation settings `s`,
/// linearised (module docs, Coulomb friction left out): the Jacobian `A`
/// of the state rate and the held state `x_s` it is taken at (the state
/// of [`CoupledSystem`]: `z, z'`, then `p_A, p_B, u` per hydraulic joint).
///
/// # Errors
/// From the static equilibrium or the controller's construction.
pub fn closed_loop_matrix(
    model: &Model,
    alpha: &[f64],
    s: &SimSettings,
) -> crate::Result<(DMatrix<f64>, Vec<f64>)> {
    let (mut a, x0) = jacobians(model, alpha, s, &[FD_STEP])?;
    Ok((a.remove(0), x0))
}

/// [`closed_loop_matrix`] for each relative difference step of `steps`,
/// from one linearised system.
fn jacobians(
    model: &Model,
    alpha: &[f64],
    s: &SimSettings,
    steps: &[f64],
) -> crate::Result<(Vec<DMatrix<f64>>, Vec<f64>)> {
    let mut spec = model.spec.clone();
    for l in &mut spec.links {
        if let Some(c) = l.cylinder.as_mut() {
            c.friction_coulomb = 0.0;
        }
    }
    let lin = Model::new(&spec)?;
    let plan = JointTrajectory::hold(&lin, alpha, 10.0)?;
    let mut settings = s.clone();
    settings.start = crate::config::StartDeflection::Static;
    settings.spool = None;
    let mut sys = CoupledSystem::new(&lin, &plan, &settings)?;
    let x0 = sys.initial_state()?;
    let n = x0.len();
    let nd = lin.ndof;
    let t = 1.0;
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut x = x0.clone();
    let mut out = Vec::with_capacity(steps.len());
    for &step in steps {
        let mut a = DMatrix::<f64>::zeros(n, n);
        for k in 0..n {
            // floors: positions and velocities 1e-3 (rad, m, 1/s), pressures
            // and spool 1 (Pa, -)
            let floor = if k < 2 * nd { 1e-3 } else { 1.0 };
            let h = step * x0[k].abs().max(floor);
            x[k] = x0[k] + h;
            sys.rhs(t, &x, &mut fp);
            x[k] = x0[k] - h;
            sys.rhs(t, &x, &mut fm);
            x[k] = x0[k];
            for r in 0..n {
                a[(r, k)] = (fp[r] - fm[r]) / (2.0 * h);
            }
        }
        out.push(a);
    }
    Ok((out, x0))
}

/// The lowest `count` oscillatory modes (by frequency) of the closed loop
/// holding `alpha` (rad) with the simulation settings `s`: the complex
/// pairs of [`closed_loop_matrix`]'s `A` (module docs).
///
/// # Errors
/// From [`closed_loop_matrix`].
pub fn closed_loop_modes(
    model: &Model,
    alpha: &[f64],
    s: &SimSettings,
    count: usize,
) -> crate::Result<Vec<ClosedLoopMode>> {
    let (a, _) = jacobians(model, alpha, s, &[FD_STEP, 10.0 * FD_STEP])?;
    let modes = modes_of(&a[0], count);
    // the same with a ten times coarser step: where a valve edge or a
    // chamber at its pressure floor sits at the held state, the right-hand
    // side has a kink there and the modes move with the step
    let check = modes_of(&a[1], count);
    let agree = modes.len() == check.len()
        && modes.iter().zip(&check).all(|(m, c)| {
            (m.frequency_hz / c.frequency_hz - 1.0).abs() < STEP_AGREEMENT
                && (m.damping_ratio - c.damping_ratio).abs() < STEP_AGREEMENT
        });
    if !agree {
        let first = |m: &[ClosedLoopMode]| {
            m.first().map_or("none".to_string(), |m| {
                format!("{:.3} Hz zeta {:.3}", m.frequency_hz, m.damping_ratio)
            })
        };
        return Err(crate::Error::Numerical(format!(
            "not well defined at this pose: the first mode is {} with one difference step and {} with \
             another (a valve edge or a chamber at its pressure floor sits at the held state)",
            first(&modes),
            first(&check)
        )));
    }
    Ok(modes)
}

/// The modes of the two difference steps must agree this well (relative
/// frequency, absolute damping ratio).
const STEP_AGREEMENT: f64 = 0.05;

/// The lowest `count` oscillatory modes of `a` (module docs).
fn modes_of(a: &DMatrix<f64>, count: usize) -> Vec<ClosedLoopMode> {
    let mut modes: Vec<ClosedLoopMode> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 1e-6 && l.norm() > NEUTRAL && l.re.is_finite())
        .filter(|l| -l.re / l.norm() < OVERDAMPED)
        .map(|l| {
            let w = l.norm();
            ClosedLoopMode {
                frequency_hz: w / std::f64::consts::TAU,
                damping_ratio: -l.re / w,
            }
        })
        .collect();
    modes.sort_by(|p, q| p.frequency_hz.total_cmp(&q.frequency_hz));
    modes.truncate(count);
    modes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{StartDeflection, default_boom};
    use crate::sim::coupled::{CoupledSystem, simulate_plan};

    /// The default boom held at the middle of its joint ranges: a stable
    /// closed loop whose first mode is near the pose's hydraulic first
    /// frequency, and the linear model's response `x_s + exp(A t) dx_0` to
    /// the release from straight links (Coulomb friction off in both) follows
    /// the simulated tip (a 0.26 m swing at 0.6 Hz, damped in three cycles)
    /// within 35 % of its swing: 28 % measured, the rest of the difference
    /// the release's own nonlinearity (it starts 0.26 m from the held pose).
    #[test]
    fn the_linearised_loop_predicts_the_release() {
        let mut spec = default_boom();
        for l in &mut spec.links {
            if let Some(c) = l.cylinder.as_mut() {
                c.friction_coulomb = 0.0;
            }
        }
        let model = Model::new(&spec).unwrap();
        let alpha: Vec<f64> = spec
            .links
            .iter()
            .map(|l| l.joint_range().map(|r| 0.5 * (r[0] + r[1])).unwrap())
            .collect();
        let s = SimSettings::from_spec(&spec);
        let modes = closed_loop_modes(&model, &alpha, &s, 2).unwrap();
        assert_eq!(modes.len(), 2, "{modes:?}");
        assert!(modes.iter().all(|m| m.damping_ratio > 0.0), "{modes:?}");
        let mut ws = crate::model::Workspace::new(&model);
        let st = crate::model::statics::equilibrium(&model, &mut ws, &alpha).unwrap();
        let (f1, _) = crate::hydraulics::first_frequencies(&model, &mut ws, &st.z).unwrap();
        assert!(
            (modes[0].frequency_hz / f1 - 1.0).abs() < 0.3,
            "closed loop {modes:?} against hydraulic {f1} Hz"
        );
        // the release: simulated, and by the linear model from the same
        // initial state
        let (a, xs) = closed_loop_matrix(&model, &alpha, &s).unwrap();
        let plan = JointTrajectory::hold(&model, &alpha, 0.0).unwrap();
        let mut sim = s.clone();
        sim.start = StartDeflection::Straight;
        sim.settle = 4.0;
        let x0 = CoupledSystem::new(&model, &plan, &sim)
            .unwrap()
            .initial_state()
            .unwrap();
        let run = simulate_plan(&model, &plan, &sim).unwrap();
        let dt = sim.dt_output;
        let step = (a * dt).exp();
        let mut dx =
            nalgebra::DVector::from_iterator(x0.len(), x0.iter().zip(&xs).map(|(p, q)| p - q));
        let nd = model.ndof;
        let y_end = run.samples.last().unwrap().tip;
        let (mut worst, mut swing) = (0.0f64, 0.0f64);
        for (k, smp) in run.samples.iter().enumerate() {
            assert!((smp.t - k as f64 * dt).abs() < 1e-9);
            let z: Vec<f64> = (0..nd).map(|j| xs[j] + dx[j]).collect();
            let tl = crate::model::kinematics::tip(&model, &z);
            worst = worst.max((tl[0] - smp.tip[0]).hypot(tl[1] - smp.tip[1]));
            swing = swing.max((smp.tip[0] - y_end[0]).hypot(smp.tip[1] - y_end[1]));
            dx = &step * dx;
        }
        assert!(swing > 0.05, "the release swings the tip ({swing} m)");
        assert!(
            worst < 0.35 * swing,
            "linear prediction off by {worst} m of a {swing} m swing ({modes:?})"
        );
    }
}
