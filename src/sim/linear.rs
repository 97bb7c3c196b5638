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
//! with `A` by central differences of [`CoupledSystem::rhs`] (with the
//! active damping on, its filter states are states of `x` like the others).
//! Each complex
//! pair `lambda = -zeta w +- i w sqrt(1 - zeta^2)` of `A` is a mode of the
//! closed loop with undamped frequency `w = |lambda|` (rad/s) and damping
//! ratio `zeta = -Re(lambda) / |lambda|`; a pair with `Re(lambda) > 0` grows.
//!
//! Coulomb friction `F_c tanh(y' / v_s)` is left out of the linearisation:
//! about rest its slope `F_c / v_s` is a stiction damper that holds only
//! while the stroke moves slower than `v_s` (mm/s); a vibration of the boom
//! slides through it, so the modes are those of the viscous friction alone
//! (a conservative damping figure).
//!
//! # The valve at null
//!
//! Holding a pose, the zero-lap spool sits at null, `u_s = 0` without
//! leakage, where the valve's flow gain switches between the two edges,
//! `dQ_A/du = K_v s(p_S - p_A)` for `u > 0` and `K_v s(p_A - p_T)` for
//! `u < 0` (model.md 7): the right-hand side is piecewise linear in `u`
//! there. A small symmetric oscillation of the spool about null sees the
//! mean of the two slopes, and that is what a central difference straddling
//! null returns, whatever its step; the spool's columns are therefore
//! differenced over at least `SPOOL_NULL` times the held opening (a leaking
//! cylinder holds at a small `u_s != 0`), so that they straddle null too.
//!
//! # Balancing
//!
//! The state mixes pressures (`1e7` Pa) with angles and spool openings of
//! order 1, so the entries of `A` span some fifteen decades; the
//! eigenvalues are taken of the balanced `D^-1 A D` (`D` diagonal, powers of
//! two, row and column norms equalised: LAPACK's `gebal`), which has the
//! same eigenvalues but lets the QR iteration resolve the small ones. On the
//! straight default boom without it the first mode came out at 0.45 Hz
//! with `zeta` 0.21 or 0.24 depending on the difference step, and the
//! zero-lap valve's neutral directions (the two chambers' common pressure
//! level, free at null) as a spurious slow pair growing at 0.02 Hz;
//! balanced, both steps give 0.448 Hz, `zeta` 0.391, to four digits.

use super::coupled::{CoupledSystem, JointTrajectory, SimSettings};
use crate::control::Actuators;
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

/// The spool's columns are differenced over at least this many times the
/// held opening `|u_s|` (module docs: the valve at null).
const SPOOL_NULL: f64 = 10.0;

/// The closed loop of `model` driven by `act` holding `alpha` (rad) with
/// the simulation settings `s`, linearised (module docs, Coulomb friction
/// left out): the Jacobian `A`
/// of the state rate and the held state `x_s` it is taken at (the state
/// of [`CoupledSystem`]: `z, z'`, then `p_A, p_B, u` per hydraulic joint,
/// then the active damping's filter states `w, v` per hydraulic joint when
/// it is on).
///
/// # Errors
/// From the static equilibrium or the controller's construction.
pub fn closed_loop_matrix(
    model: &Model,
    act: &Actuators,
    alpha: &[f64],
    s: &SimSettings,
) -> crate::Result<(DMatrix<f64>, Vec<f64>)> {
    let (mut a, x0) = jacobians(model, act, alpha, s, &[FD_STEP])?;
    Ok((a.remove(0), x0))
}

/// [`closed_loop_matrix`] for each relative difference step of `steps`,
/// from one linearised system.
fn jacobians(
    model: &Model,
    act: &Actuators,
    alpha: &[f64],
    s: &SimSettings,
    steps: &[f64],
) -> crate::Result<(Vec<DMatrix<f64>>, Vec<f64>)> {
    let mut lin = act.clone();
    for c in lin.cylinders.iter_mut().flatten() {
        c.params.f_c = 0.0;
        // Held, the spool sits at null where the counterbalance valve
        // passes no flow: its lagged pilot pressures only follow the
        // chambers (real eigenvalues -1/tau_p, not modes) and move nothing,
        // so they are left out (ten equal eigenvalues stalled the QR
        // iteration).
        if let Some(cb) = c.params.counterbalance.as_mut() {
            cb.pilot_damping = 0.0;
        }
    }
    let plan = JointTrajectory::hold(model, &lin, alpha, 10.0)?;
    let mut settings = s.clone();
    settings.start = crate::config::StartDeflection::Static;
    settings.spool = None;
    // A held plan's planned force does not change: the compression term is
    // zero and the planned chamber state stays at the holding state with
    // the spool closed (control::chamber), so neither is built.
    settings.compression_feedforward = false;
    let mut sys = CoupledSystem::new(model, &lin, &plan, &settings)?;
    let x0 = sys.initial_state()?;
    let n = x0.len();
    let nd = model.ndof;
    let t = 1.0;
    let spool: Vec<usize> = sys
        .drives()
        .iter()
        .filter_map(|d| match d {
            crate::sim::coupled::Drive::Hydraulic { state_offset, .. } => Some(state_offset + 2),
            _ => None,
        })
        .collect();
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut x = x0.clone();
    let mut out = Vec::with_capacity(steps.len());
    for &step in steps {
        let mut a = DMatrix::<f64>::zeros(n, n);
        for k in 0..n {
            // floors: positions and velocities 1e-3 (rad, m, 1/s), pressures
            // and spool 1 (Pa, -)
            let floor = if k < 2 * nd { 1e-3 } else { 1.0 };
            let mut h = step * x0[k].abs().max(floor);
            if spool.contains(&k) {
                h = h.max(SPOOL_NULL * x0[k].abs());
            }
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
/// of `model` driven by `act` holding `alpha` (rad) with the simulation
/// settings `s`: the complex
/// pairs of [`closed_loop_matrix`]'s `A` (module docs).
///
/// # Errors
/// From [`closed_loop_matrix`].
pub fn closed_loop_modes(
    model: &Model,
    act: &Actuators,
    alpha: &[f64],
    s: &SimSettings,
    count: usize,
) -> crate::Result<Vec<ClosedLoopMode>> {
    Ok(closed_loop_analysis(model, act, alpha, s, count)?.0)
}

/// [`closed_loop_modes`] and the least-damped eigenvalue of the whole
/// closed loop ([`least_damped`]: every mode, the oil columns' and the
/// valves' among them, and the real poles), of `model` driven by `act`
/// holding `alpha` (rad) with the simulation settings `s`.
///
/// # Errors
/// From [`closed_loop_modes`].
pub fn closed_loop_analysis(
    model: &Model,
    act: &Actuators,
    alpha: &[f64],
    s: &SimSettings,
    count: usize,
) -> crate::Result<(Vec<ClosedLoopMode>, Option<ClosedLoopMode>)> {
    let (a, _) = jacobians(model, act, alpha, s, &[FD_STEP, 10.0 * FD_STEP])?;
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
    Ok((modes, least_damped(&a[0])))
}

/// The least-damped eigenvalue `lambda` of `a` (from the balanced `a`) as a
/// mode: `|lambda| / 2 pi` and `-Re(lambda) / |lambda|`, over every
/// eigenvalue but the neutral directions (`|lambda| <` [`NEUTRAL`]): the
/// vibration modes of [`closed_loop_modes`], the oil columns' and the
/// valves' modes above them, the overdamped pairs and the real poles (a
/// real pole has `zeta = 1`, or `-1` when it grows). A negative `zeta`: the
/// closed loop is unstable. `None` when every eigenvalue is neutral.
pub fn least_damped(a: &DMatrix<f64>) -> Option<ClosedLoopMode> {
    balance(a)
        .0
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im >= 0.0 && l.norm() > NEUTRAL && l.re.is_finite())
        .map(|l| ClosedLoopMode {
            frequency_hz: l.norm() / std::f64::consts::TAU,
            damping_ratio: -l.re / l.norm(),
        })
        .min_by(|p, q| p.damping_ratio.total_cmp(&q.damping_ratio))
}

/// The modes of the two difference steps must agree this well (relative
/// frequency, absolute damping ratio).
const STEP_AGREEMENT: f64 = 0.05;

/// `(D^-1 A D, diag D)`: `a` balanced by a diagonal similarity of powers of
/// two until no row and column norm (off the diagonal) differ by more than
/// a factor of two (Parlett and Reinsch; LAPACK `gebal` without the
/// permutations): same eigenvalues, better conditioned for the QR iteration.
pub fn balance(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let n = a.nrows();
    let mut b = a.clone();
    let mut d = vec![1.0; n];
    for _sweep in 0..200 {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in (0..n).filter(|&j| j != i) {
                c += b[(j, i)].abs();
                r += b[(i, j)].abs();
            }
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let total = c + r;
            let mut f = 1.0;
            let (mut cc, mut rr) = (c, r);
            while cc < 0.5 * rr {
                cc *= 2.0;
                rr *= 0.5;
                f *= 2.0;
            }
            while cc >= 2.0 * rr {
                cc *= 0.5;
                rr *= 2.0;
                f *= 0.5;
            }
            if cc + rr < 0.95 * total {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    b[(i, j)] /= f;
                    b[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (b, d)
}

/// The lowest `count` oscillatory modes of `a` (module docs), from the
/// eigenvalues of the balanced `a`.
fn modes_of(a: &DMatrix<f64>, count: usize) -> Vec<ClosedLoopMode> {
    let mut modes: Vec<ClosedLoopMode> = balance(a)
        .0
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
        let act = Actuators::from_spec(&spec).unwrap();
        let alpha: Vec<f64> = spec
            .links
            .iter()
            .map(|l| l.joint_range().map(|r| 0.5 * (r[0] + r[1])).unwrap())
            .collect();
        let s = SimSettings::from_spec(&spec);
        let modes = closed_loop_modes(&model, &act, &alpha, &s, 2).unwrap();
        assert_eq!(modes.len(), 2, "{modes:?}");
        assert!(modes.iter().all(|m| m.damping_ratio > 0.0), "{modes:?}");
        let mut ws = crate::model::Workspace::new(&model);
        let st = crate::model::statics::equilibrium(&model, &mut ws, &alpha).unwrap();
        let (f1, _) = crate::hydraulics::first_frequencies(&model, &act.cylinders, &mut ws, &st.z);
        assert!(
            (modes[0].frequency_hz / f1 - 1.0).abs() < 0.3,
            "closed loop {modes:?} against hydraulic {f1} Hz"
        );
        // the release: simulated, and by the linear model from the same
        // initial state
        let (a, xs) = closed_loop_matrix(&model, &act, &alpha, &s).unwrap();
        let plan = JointTrajectory::hold(&model, &act, &alpha, 0.0).unwrap();
        let mut sim = s.clone();
        sim.start = StartDeflection::Straight;
        sim.settle = 4.0;
        let x0 = CoupledSystem::new(&model, &act, &plan, &sim)
            .unwrap()
            .initial_state()
            .unwrap();
        let run = simulate_plan(&model, &act, &plan, &sim).unwrap();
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

    /// The first mode of the linearised loop holding `alpha` with the
    /// active damping gain `g`, and the damping ratio of the simulated
    /// (nonlinear, Coulomb friction off as in the linearisation) decay of a
    /// released 1 cm tip deflection along that mode's shape: the logarithmic
    /// decrement of the tip's successive extremes along the mode's tip
    /// direction ([`decay_of`]), checked on the linear model's response to
    /// the same release first (within 2 %).
    fn simulated_decay(alpha: &[f64], g: f64) -> (ClosedLoopMode, f64) {
        use nalgebra::{Complex, DVector};
        let mut spec = default_boom();
        for l in &mut spec.links {
            if let Some(c) = l.cylinder.as_mut() {
                c.friction_coulomb = 0.0;
            }
        }
        spec.simulation.active_damping = g;
        let model = Model::new(&spec).unwrap();
        let act = Actuators::from_spec(&spec).unwrap();
        let s = SimSettings::from_spec(&spec);
        let first = closed_loop_modes(&model, &act, alpha, &s, 1).unwrap()[0];
        let (a, xs) = closed_loop_matrix(&model, &act, alpha, &s).unwrap();
        let (b, d) = balance(&a);
        let w1 = first.frequency_hz * std::f64::consts::TAU;
        let lam = b
            .complex_eigenvalues()
            .iter()
            .copied()
            .filter(|l| l.im > 0.0)
            .min_by(|p, q| (p.norm() - w1).abs().total_cmp(&(q.norm() - w1).abs()))
            .unwrap();
        // the mode's shape by inverse iteration on the balanced matrix
        let n = b.nrows();
        let shift = lam * Complex::new(1.0 + 1e-9, 1e-9);
        let m = DMatrix::from_fn(n, n, |i, j| {
            Complex::new(b[(i, j)], 0.0)
                - if i == j {
                    shift
                } else {
                    Complex::new(0.0, 0.0)
                }
        });
        let lu = m.lu();
        let mut v = DVector::from_element(n, Complex::new(1.0, 0.0));
        for _ in 0..4 {
            v = lu.solve(&v).unwrap();
            let norm = v.norm();
            v /= Complex::new(norm, 0.0);
        }
        let v: Vec<Complex<f64>> = (0..n).map(|k| v[k] * d[k]).collect();
        // the tip's motion in the mode (complex, by differences), turned
        // real
        let nd = model.ndof;
        let tip_of = |x: &[f64]| crate::model::kinematics::tip(&model, &x[..nd]);
        let t0 = tip_of(&xs);
        let h = 1e-6 / v.iter().take(nd).map(|c| c.norm()).fold(0.0, f64::max);
        let shifted = |part: fn(&Complex<f64>) -> f64| {
            let x: Vec<f64> = xs.iter().zip(&v).map(|(x, c)| x + h * part(c)).collect();
            let t = tip_of(&x);
            [(t[0] - t0[0]) / h, (t[1] - t0[1]) / h]
        };
        let (re, im) = (shifted(|c| c.re), shifted(|c| c.im));
        let tx = Complex::new(re[0], im[0]);
        let ty = Complex::new(re[1], im[1]);
        let size = (tx.norm_sqr() + ty.norm_sqr()).sqrt();
        let rot = if ty.norm() > tx.norm() {
            ty.conj() / ty.norm()
        } else {
            tx.conj() / tx.norm()
        };
        let dir = [(tx * rot).re / size, (ty * rot).re / size];
        let eps = 0.01 / size;
        let x0: Vec<f64> = xs
            .iter()
            .zip(&v)
            .map(|(x, c)| x + eps * (c * rot).re)
            .collect();
        // simulate the release
        let plan = JointTrajectory::hold(&model, &act, alpha, 10.0).unwrap();
        let mut sys = CoupledSystem::new(&model, &act, &plan, &s).unwrap();
        let scale: Vec<f64> = (0..x0.len())
            .map(|k| {
                if k < nd {
                    if model.is_joint(k) { 1.0 } else { 100.0 }
                } else if k < 2 * nd {
                    100.0
                } else {
                    x0[k].abs().max(1e5)
                }
            })
            .collect();
        let settings = crate::sim::IntegratorSettings {
            rtol: 1e-7,
            atol: 1e-9,
            h_max: 0.05,
            ..crate::sim::IntegratorSettings::coupled()
        };
        let mut dev = vec![];
        let t_end = 4.0 / first.frequency_hz;
        crate::sim::rosenbrock::integrate_ros2(
            |t, y, dy| sys.rhs(t, y, dy),
            0.0,
            t_end,
            2e-3,
            &x0,
            &scale,
            &settings,
            |t, y| {
                let p = tip_of(y);
                dev.push((t, (p[0] - t0[0]) * dir[0] + (p[1] - t0[1]) * dir[1]));
            },
        )
        .unwrap();
        // the linear model's own response through the same estimate
        let step = (a.clone() * 2e-3).exp();
        let mut dx = nalgebra::DVector::from_iterator(n, x0.iter().zip(&xs).map(|(p, q)| p - q));
        let mut lin = vec![];
        for k in 0..dev.len() {
            let x: Vec<f64> = (0..n).map(|j| xs[j] + dx[j]).collect();
            let p = tip_of(&x);
            lin.push((
                k as f64 * 2e-3,
                (p[0] - t0[0]) * dir[0] + (p[1] - t0[1]) * dir[1],
            ));
            dx = &step * dx;
        }
        let z_lin = decay_of(&lin);
        assert!(
            (z_lin / first.damping_ratio - 1.0).abs() < 0.02,
            "the estimate on the linear model's response: {z_lin} against {first:?}"
        );
        (first, decay_of(&dev))
    }

    /// Damping ratio of the decaying oscillation `dev` (`(t, value)` every
    /// 2 ms): the logarithmic decrement of its first two extremes, the
    /// swing of a spool that still crosses null symmetrically, which the
    /// linearisation's mean edge slope is for (module docs). The smaller
    /// swings after them decay slower in the simulation (at the middle of
    /// the joint ranges: zeta 0.26 from the swings down to 5 % of the first
    /// against 0.33 from the first decrement, where the linear model's own
    /// response gives 0.33 either way): the valve's nonlinearity at null.
    fn decay_of(dev: &[(f64, f64)]) -> f64 {
        // successive extremes (parabolic refinement)
        let mut ext: Vec<(f64, f64)> = vec![];
        for k in 1..dev.len() - 1 {
            let (a, b, c) = (dev[k - 1].1, dev[k].1, dev[k + 1].1);
            if (b - a) * (c - b) < 0.0 {
                let den = a - 2.0 * b + c;
                let off = if den != 0.0 { 0.5 * (a - c) / den } else { 0.0 };
                ext.push((dev[k].0 + off * 2e-3, b - 0.25 * (a - c) * off));
            }
        }
        assert!(ext.len() >= 2, "too few extremes {ext:?}");
        ext.truncate(2);
        let (p, q) = (ext[0], ext[ext.len() - 1]);
        let halves = (ext.len() - 1) as f64;
        let sigma = (p.1.abs() / q.1.abs()).ln() / (q.0 - p.0);
        let wd = std::f64::consts::PI * halves / (q.0 - p.0);
        sigma / sigma.hypot(wd)
    }

    /// `pose`'s damping ratio against the simulated decay of a released
    /// deflection along the first mode (the requirement: within 10 %) at the
    /// middle of the joint ranges, without the active damping and with it;
    /// the term adds damping to the first mode in both. Measured: 0.326
    /// against 0.332 simulated without, 0.609 against 0.664 with the gain
    /// 0.5 before the term's lead (0.497 linearised with it). Not so on the straight boom, where the held chambers are at tank
    /// pressure and the valve's two edges at null differ most: 0.391
    /// linearised against 0.468 simulated without the term, and with it the
    /// simulated decay slows (0.393 at 0.1, 0.360 at 0.25) where the
    /// linearised loop's speeds up (0.474, 0.520).
    #[test]
    fn the_closed_loop_damping_ratio_is_the_simulated_decay_rate() {
        let mid: Vec<f64> = default_boom()
            .links
            .iter()
            .map(|l| l.joint_range().map(|r| 0.5 * (r[0] + r[1])).unwrap())
            .collect();
        let mut zeta = vec![];
        for g in [0.0, TEST_GAIN] {
            let (m, z_sim) = simulated_decay(&mid, g);
            assert!(
                (z_sim / m.damping_ratio - 1.0).abs() < 0.1,
                "active damping {g}: closed loop {m:?}, simulated decay zeta {z_sim}"
            );
            zeta.push(z_sim);
        }
        assert!(zeta[1] > zeta[0] + 0.1, "simulated damping ratios {zeta:?}");
    }

    /// The active damping gain of the test above.
    const TEST_GAIN: f64 = 0.5;

    /// A block-diagonal `A` (rows scaled by 1e7 against the others, as the
    /// pressures are, and mixed by a similarity) with a slow well-damped
    /// pair (0.4 Hz, zeta 0.3), a fast pair that grows (40 Hz, zeta -0.01,
    /// above the first two modes where `closed_loop_modes` looks), a real
    /// pole and a neutral direction: `least_damped` finds the fast pair, and
    /// with it damped at 0.05 instead the slow pair's 0.3 loses to it; a
    /// growing real pole reads as `zeta = -1`.
    #[test]
    fn the_least_damped_eigenvalue_is_found_among_all_of_them() {
        let pair = |f: f64, z: f64| {
            let w = std::f64::consts::TAU * f;
            [[0.0, 1.0], [-w * w, -2.0 * z * w]]
        };
        let build = |fast_zeta: f64, real: f64| {
            let mut a = DMatrix::<f64>::zeros(6, 6);
            for (o, p) in [(0, pair(0.4, 0.3)), (2, pair(40.0, fast_zeta))] {
                for i in 0..2 {
                    for j in 0..2 {
                        a[(o + i, o + j)] = p[i][j];
                    }
                }
            }
            a[(4, 4)] = real;
            a[(5, 5)] = -1e-3;
            // a similarity: scale states 2 and 3 (the "pressures") by 1e7
            // and shear state 0 into state 4
            let mut t = DMatrix::<f64>::identity(6, 6);
            t[(2, 2)] = 1e7;
            t[(3, 3)] = 1e7;
            t[(4, 0)] = 0.5;
            let ti = t.clone().try_inverse().unwrap();
            &t * a * ti
        };
        let m = least_damped(&build(-0.01, -3.0)).unwrap();
        assert!((m.frequency_hz - 40.0).abs() < 0.01, "{m:?}");
        assert!((m.damping_ratio + 0.01).abs() < 1e-4, "{m:?}");
        let m = least_damped(&build(0.05, -3.0)).unwrap();
        assert!((m.frequency_hz - 40.0).abs() < 0.01, "{m:?}");
        assert!((m.damping_ratio - 0.05).abs() < 1e-4, "{m:?}");
        let m = least_damped(&build(0.5, 2.0)).unwrap();
        assert!((m.damping_ratio + 1.0).abs() < 1e-9, "{m:?}");
        assert!((m.frequency_hz - 2.0 / std::f64::consts::TAU).abs() < 1e-6);
    }
}
