//! Linearly implicit integrators behind [`Integrator`]: the general
//! Rosenbrock–W stepper for a [`RosenbrockTableau`] ([`Ros34pw2`], used for
//! the free swing) and, for the stiff coupled hydraulics, the two-stage
//! Rosenbrock–W method ROS2 ([`Ros2`]) (Verwer, Spee, Blom & Hundsdorfer,
//! SIAM J. Sci. Comput. 20, 1999), L-stable and second order for *any*
//! approximation `W` of the Jacobian, so a finite-difference Jacobian can be
//! reused over many steps:
//!
//! ```text
//! (I - g h J) k1 = f(t, y) + g h f_t          (coefficients: tableau::ROS2)
//! (I - g h J) k2 = f(t + h, y + h k1) - 2 k1 - g h f_t
//! y+ = y + 3/2 h k1 + 1/2 h k2,            g = 1 + 1/sqrt(2)
//! err = y+ - (y + h k1) = h (k1 + k2) / 2   (embedded first-order estimate)
//! ```
//!
//! `f_t` is a forward difference on the first step only; after that the
//! secant `f_t ~ (f(t + h, y+) - f(t, y) - J (y+ - y)) / h` of the accepted
//! step (the change of `f` the Jacobian does not explain: the plan's
//! forcing), which saves one evaluation of three per step. On the slab
//! pour: 0.16 s -> 0.10 s with the tip within 13 um of a `rtol = 1e-7`
//! reference either way.
//!
//! Why not an explicit method: the oil columns, valve edges and the second
//! bending modes of the short tip sections put eigenvalues at 1-2 kHz, and
//! DOP853 needs about 74 000 steps (1.1 M right-hand sides, 21 s) for 40 s
//! of the default boom holding still, where the motion itself needs a few
//! thousand. No registry ODE crate offered a dense-matrix Rosenbrock-W with
//! Jacobian reuse without pulling in a BLAS system library, so these methods
//! are written here.
//!
//! Both steppers land exactly on the output times (the rest of an output
//! interval is split into equal steps no longer than the controller's step),
//! so no interpolation is needed, which for stiff components would be poor.

use super::integrator::{
    Failure, FailureKind, FnSystem, Integrator, IntegratorSettings, Method, OdeSystem, Output,
    Span, Stats,
};
use super::tableau::{ROS2, ROS34PW2, RosenbrockTableau};
use nalgebra::{DMatrix, DVector};

/// Finite-difference Jacobian `df/dy` column by column (forward
/// differences, `d = 1e-7 max(scale_c, |y_c|)`), unless the system gives
/// one; returns the evaluations it cost.
#[allow(clippy::too_many_arguments)]
fn jacobian(
    sys: &mut dyn OdeSystem,
    t: f64,
    y: &[f64],
    f0: &[f64],
    scale: &[f64],
    ytmp: &mut [f64],
    f1: &mut [f64],
    jac: &mut DMatrix<f64>,
) -> usize {
    if let Some(n_eval) = sys.jacobian(t, y, f0, jac) {
        return n_eval;
    }
    let n = y.len();
    for c in 0..n {
        let d = 1e-7 * scale[c].max(y[c].abs());
        ytmp.copy_from_slice(y);
        ytmp[c] += d;
        sys.rhs(t, ytmp, f1);
        for r in 0..n {
            jac[(r, c)] = (f1[r] - f0[r]) / d;
        }
    }
    n
}

fn ones_if_empty(scale: &[f64], n: usize) -> std::borrow::Cow<'_, [f64]> {
    if scale.is_empty() {
        std::borrow::Cow::Owned(vec![1.0; n])
    } else {
        std::borrow::Cow::Borrowed(scale)
    }
}

fn bad(v: &[f64]) -> bool {
    v.iter().any(|x| !x.is_finite())
}

/// The ROS2 method of the module documentation with its settings.
#[derive(Debug, Clone)]
pub struct Ros2 {
    settings: IntegratorSettings,
}

impl Ros2 {
    /// With `settings`.
    pub fn new(settings: IntegratorSettings) -> Self {
        Self { settings }
    }
}

impl Integrator for Ros2 {
    fn method(&self) -> Method {
        Method::Ros2
    }

    fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    fn integrate(
        &mut self,
        sys: &mut dyn OdeSystem,
        span: Span,
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        let s = &self.settings;
        let Span { t0, t1, dt_out } = span;
        let n = y0.len();
        let scale = ones_if_empty(scale, n);
        let scale = &scale[..];
        let gamma = ROS2.gamma;
        let mut st = Stats::default();
        let mut y = y0.to_vec();
        let mut t = t0;
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut ytmp = vec![0.0; n];
        let mut ynew = vec![0.0; n];
        let mut fnew = vec![0.0; n];
        let mut ftt = vec![0.0; n];
        let mut jac = DMatrix::<f64>::zeros(n, n);
        let mut lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>> = None;
        let mut lu_h = 0.0;
        let mut since_jac = usize::MAX;
        let mut ft_known = false;
        let mut rejects_in_row = 0usize;
        let mut h = s.h_max.min(1e-3);
        let mut k1 = DVector::<f64>::zeros(n);
        let mut k2 = DVector::<f64>::zeros(n);
        let mut n_out = 0usize;
        // Dense output when the step may exceed the output step: steps run
        // freely and the outputs between step ends are the cubic Hermite
        // interpolant of (y, f) at both ends (third order; the stiff
        // components sit on their slow manifold after a transient, where it
        // is smooth). Otherwise steps land on the output times.
        let dense = dt_out < s.h_max;
        let mut yout = vec![0.0; if dense { n } else { 0 }];
        let mut finished = false;
        let fail = |kind, t, y: &[f64], st| Failure {
            kind,
            t,
            y: y.to_vec(),
            stats: st,
        };
        sys.rhs(t, &y, &mut f0);
        st.evaluations += 1;
        if bad(&f0) || bad(&y) {
            return Err(fail(FailureKind::NonFinite, t, &y, st));
        }
        if !out(t, &y) {
            return Err(fail(FailureKind::Stopped, t, &y, st));
        }
        n_out += 1;
        let t_final = t1;
        while t < t_final - 1e-12 * (1.0 + t_final.abs()) {
            if st.steps >= s.max_steps {
                return Err(fail(FailureKind::MaxSteps, t, &y, st));
            }
            // Steps land exactly on the output times: the remaining part of
            // the output interval is split into equal steps no longer than
            // the controller's step, so a steady step size keeps the
            // factorisation.
            let to = (t0 + n_out as f64 * dt_out).min(t_final);
            let h_nom = h.min(s.h_max);
            let (pieces, h_step) = if dense {
                // the last step stretches up to 1.5 h to end on t1
                let rem = t_final - t;
                (1.0, if rem <= 1.5 * h_nom { rem } else { h_nom })
            } else {
                let rem = to - t;
                let pieces = (rem / h_nom * (1.0 - 1e-9)).ceil().max(1.0);
                (pieces, rem / pieces)
            };
            let hn_prev = h;
            h = h_step;
            if since_jac >= s.jacobian_every {
                st.evaluations += jacobian(sys, t, &y, &f0, scale, &mut ytmp, &mut f1, &mut jac);
                st.jacobians += 1;
                since_jac = 0;
                lu = None;
            }
            if lu.is_none() || (h - lu_h).abs() > 1e-12 * h {
                let mut w = -&jac * (gamma * h);
                for k in 0..n {
                    w[(k, k)] += 1.0;
                }
                lu = Some(w.lu());
                lu_h = h;
                st.factorisations += 1;
            }
            let luw = lu.as_ref().expect("factorised above");
            // time derivative f_t (non-autonomous form): a forward
            // difference when no estimate is at hand, else the secant from
            // the last step
            if !ft_known {
                let dt_fd = 1e-7 * (1.0 + t.abs());
                sys.rhs(t + dt_fd, &y, &mut ftt);
                st.evaluations += 1;
                for k in 0..n {
                    ftt[k] = (ftt[k] - f0[k]) / dt_fd;
                }
            }
            for k in 0..n {
                k1[k] = f0[k] + gamma * h * ftt[k];
            }
            if !luw.solve_mut(&mut k1) {
                return Err(fail(FailureKind::NonFinite, t, &y, st));
            }
            for k in 0..n {
                ytmp[k] = y[k] + ROS2.a21 * h * k1[k];
            }
            sys.rhs(t + h, &ytmp, &mut f1);
            st.evaluations += 1;
            for k in 0..n {
                k2[k] = f1[k] + ROS2.c21 * k1[k] - gamma * h * ftt[k];
            }
            if !luw.solve_mut(&mut k2) {
                return Err(fail(FailureKind::NonFinite, t, &y, st));
            }
            let mut err: f64 = 0.0;
            for k in 0..n {
                ynew[k] = y[k] + ROS2.m[0] * h * k1[k] + ROS2.m[1] * h * k2[k];
                let e = ROS2.e[0] * h * (k1[k] + k2[k]);
                let sc = s.atol * scale[k] + s.rtol * y[k].abs().max(ynew[k].abs());
                err = err.max((e / sc).abs());
            }
            if !err.is_finite() || bad(&ynew) {
                err = f64::INFINITY;
            }
            if err <= 1.0 {
                sys.rhs(t + h, &ynew, &mut fnew);
                st.evaluations += 1;
                if bad(&fnew) {
                    return Err(fail(FailureKind::NonFinite, t + h, &ynew, st));
                }
                if dense {
                    let t_new = t + h;
                    while !finished {
                        let to = (t0 + n_out as f64 * dt_out).min(t_final);
                        if to > t_new + 1e-12 * (1.0 + t_new.abs()) {
                            break;
                        }
                        finished = to >= t_final;
                        let th = ((to - t) / h).clamp(0.0, 1.0);
                        let yo: &[f64] = if (t_new - to).abs() <= 1e-12 * (1.0 + to.abs()) {
                            &ynew
                        } else {
                            let (t2, t3) = (th * th, th * th * th);
                            let (h00, h10) = (2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + th);
                            let (h01, h11) = (3.0 * t2 - 2.0 * t3, t3 - t2);
                            for k in 0..n {
                                yout[k] = h00 * y[k]
                                    + h10 * h * f0[k]
                                    + h01 * ynew[k]
                                    + h11 * h * fnew[k];
                            }
                            &yout
                        };
                        if !out(to, yo) {
                            return Err(fail(FailureKind::Stopped, to, yo, st));
                        }
                        n_out += 1;
                    }
                } else if pieces <= 1.0 {
                    if !out(to, &ynew) {
                        return Err(fail(FailureKind::Stopped, to, &ynew, st));
                    }
                    n_out += 1;
                }
                {
                    // f_t ~ (f(t + h, y+) - f(t, y) - J (y+ - y)) / h: the
                    // change of f the Jacobian does not explain
                    for k in 0..n {
                        ytmp[k] = ynew[k] - y[k];
                    }
                    for k in 0..n {
                        let mut jd = 0.0;
                        for c in 0..n {
                            jd += jac[(k, c)] * ytmp[c];
                        }
                        ftt[k] = (fnew[k] - f0[k] - jd) / h;
                    }
                    ft_known = true;
                }
                t += h;
                y.copy_from_slice(&ynew);
                f0.copy_from_slice(&fnew);
                st.steps += 1;
                since_jac += 1;
                rejects_in_row = 0;
                let fac = (0.9 / err.max(1e-10).sqrt()).clamp(0.2, 2.0);
                // keep the step (and the factorisation) when the change is
                // small (a step shortened to land on an output time does not
                // shrink the nominal step unless its error asks for it)
                h = if (0.9..=1.3).contains(&fac) {
                    hn_prev
                } else if fac > 1.3 {
                    (h_step * fac).max(hn_prev)
                } else {
                    h_step * fac
                };
            } else {
                st.rejected += 1;
                // a second rejection in a row refreshes the Jacobian (a first
                // one is the step size's business: the method is second
                // order for any W)
                rejects_in_row += 1;
                if rejects_in_row >= 2 {
                    since_jac = usize::MAX;
                }
                h = h_step * (0.9 / err.max(1e-10).sqrt()).clamp(0.1, 0.5);
                if h < s.h_min {
                    return Err(fail(FailureKind::StepFloor, t, &y, st));
                }
            }
        }
        Ok(st)
    }
}

/// Integrate `y' = f(t, y)` with [`Ros2`] from `t0` to `t1`, calling
/// `out(t, y)` at `t0` and every multiple of `dt_out`. `scale[k]` is a
/// typical magnitude of component `k` (errors are measured on `y / scale`).
#[allow(clippy::too_many_arguments)]
pub fn integrate_ros2<F, O>(
    f: F,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    scale: &[f64],
    s: &IntegratorSettings,
    mut out: O,
) -> Result<Stats, Failure>
where
    F: FnMut(f64, &[f64], &mut [f64]),
    O: FnMut(f64, &[f64]),
{
    Ros2::new(*s).integrate(
        &mut FnSystem(f),
        Span { t0, t1, dt_out },
        y0,
        scale,
        &mut |t, y| {
            out(t, y);
            true
        },
    )
}

/// The general Rosenbrock–W stepper (classical form of
/// [`super::tableau`]) for [`ROS34PW2`]: order 3 for any `W`, so the
/// Jacobian (the system's own, or forward differences) is reused for
/// `jacobian_every` steps and refreshed after two rejections in a row; one
/// LU factorisation of `I - g h W` per new step size or Jacobian. Step
/// control `h_new = h min(2, max(0.2, 0.9 err^(-1/3)))`, the step kept (and
/// its factorisation) when the factor is within `[0.9, 1.3]`. The time
/// derivative `f_t` is a forward difference on the first step and the
/// secant of the last accepted step after it (as for ROS2).
#[derive(Debug, Clone)]
pub struct Ros34pw2 {
    settings: IntegratorSettings,
    tableau: RosenbrockTableau,
}

impl Ros34pw2 {
    /// With `settings`.
    pub fn new(settings: IntegratorSettings) -> Self {
        Self {
            settings,
            tableau: ROS34PW2,
        }
    }
}

impl Integrator for Ros34pw2 {
    fn method(&self) -> Method {
        Method::Ros34pw2
    }

    fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    fn integrate(
        &mut self,
        sys: &mut dyn OdeSystem,
        span: Span,
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        let s = &self.settings;
        let tb = &self.tableau;
        let ns = tb.stages;
        let order = f64::from(tb.order);
        let Span { t0, t1, dt_out } = span;
        let n = y0.len();
        let scale = ones_if_empty(scale, n);
        let scale = &scale[..];
        let mut st = Stats::default();
        let mut y = y0.to_vec();
        let mut t = t0;
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut ytmp = vec![0.0; n];
        let mut ynew = vec![0.0; n];
        let mut fnew = vec![0.0; n];
        let mut ftt = vec![0.0; n];
        let mut gk = vec![0.0; n];
        let mut jac = DMatrix::<f64>::zeros(n, n);
        let mut w = DMatrix::<f64>::zeros(n, n);
        let mut lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>> = None;
        let mut lu_h = 0.0;
        let mut since_jac = usize::MAX;
        let mut ft_known = false;
        let mut rejects_in_row = 0usize;
        let mut h = s.h_max.min(1e-3);
        let mut k: Vec<DVector<f64>> = (0..ns).map(|_| DVector::zeros(n)).collect();
        let mut n_out = 0usize;
        let fail = |kind, t, y: &[f64], st| Failure {
            kind,
            t,
            y: y.to_vec(),
            stats: st,
        };
        sys.rhs(t, &y, &mut f0);
        st.evaluations += 1;
        if bad(&f0) || bad(&y) {
            return Err(fail(FailureKind::NonFinite, t, &y, st));
        }
        if !out(t, &y) {
            return Err(fail(FailureKind::Stopped, t, &y, st));
        }
        n_out += 1;
        while t < t1 - 1e-12 * (1.0 + t1.abs()) {
            if st.steps >= s.max_steps {
                return Err(fail(FailureKind::MaxSteps, t, &y, st));
            }
            let to = (t0 + n_out as f64 * dt_out).min(t1);
            let rem = to - t;
            let h_nom = h.min(s.h_max);
            let pieces = (rem / h_nom * (1.0 - 1e-9)).ceil().max(1.0);
            let h_step = rem / pieces;
            let hn_prev = h;
            h = h_step;
            if since_jac >= s.jacobian_every {
                st.evaluations += jacobian(sys, t, &y, &f0, scale, &mut ytmp, &mut f1, &mut jac);
                st.jacobians += 1;
                since_jac = 0;
                lu = None;
            }
            if lu.is_none() || (h - lu_h).abs() > 1e-12 * h {
                let gh = tb.gamma * h;
                for c in 0..n {
                    for r in 0..n {
                        w[(r, c)] = -gh * jac[(r, c)];
                    }
                    w[(c, c)] += 1.0;
                }
                lu = Some(w.clone().lu());
                lu_h = h;
                st.factorisations += 1;
            }
            let luw = lu.as_ref().expect("factorised above");
            if !ft_known {
                let dt_fd = 1e-7 * (1.0 + t.abs());
                sys.rhs(t + dt_fd, &y, &mut ftt);
                st.evaluations += 1;
                for j in 0..n {
                    ftt[j] = (ftt[j] - f0[j]) / dt_fd;
                }
            }
            let mut solved = true;
            for i in 0..ns {
                // stage value f(t + c_i h, y + h sum a_ij k_j)
                if i == 0 {
                    f1.copy_from_slice(&f0);
                } else {
                    for j in 0..n {
                        let mut d = 0.0;
                        for (l, a) in tb.a[i][..i].iter().enumerate() {
                            d += a * k[l][j];
                        }
                        ytmp[j] = y[j] + h * d;
                    }
                    sys.rhs(t + tb.c(i) * h, &ytmp, &mut f1);
                    st.evaluations += 1;
                }
                // + h W sum g_ij k_j + g_i h f_t
                for j in 0..n {
                    let mut d = 0.0;
                    for (l, g) in tb.g[i][..i].iter().enumerate() {
                        d += g * k[l][j];
                    }
                    gk[j] = d;
                }
                let gi = tb.g_sum(i);
                let ki = &mut k[i];
                for r in 0..n {
                    let mut wg = 0.0;
                    if i > 0 {
                        for c in 0..n {
                            wg += jac[(r, c)] * gk[c];
                        }
                    }
                    ki[r] = f1[r] + h * wg + gi * h * ftt[r];
                }
                if !luw.solve_mut(ki) {
                    solved = false;
                    break;
                }
            }
            let mut err: f64 = if solved { 0.0 } else { f64::INFINITY };
            if solved {
                for j in 0..n {
                    let (mut dy, mut de) = (0.0, 0.0);
                    for i in 0..ns {
                        dy += tb.b[i] * k[i][j];
                        de += (tb.b[i] - tb.bh[i]) * k[i][j];
                    }
                    ynew[j] = y[j] + h * dy;
                    let sc = s.atol * scale[j] + s.rtol * y[j].abs().max(ynew[j].abs());
                    err = err.max((h * de / sc).abs());
                }
            }
            if !err.is_finite() || bad(&ynew) {
                err = f64::INFINITY;
            }
            if err <= 1.0 {
                sys.rhs(t + h, &ynew, &mut fnew);
                st.evaluations += 1;
                if bad(&fnew) {
                    return Err(fail(FailureKind::NonFinite, t + h, &ynew, st));
                }
                if pieces <= 1.0 {
                    if !out(to, &ynew) {
                        return Err(fail(FailureKind::Stopped, to, &ynew, st));
                    }
                    n_out += 1;
                }
                // secant f_t: the change of f the Jacobian does not explain
                for j in 0..n {
                    ytmp[j] = ynew[j] - y[j];
                }
                for r in 0..n {
                    let mut jd = 0.0;
                    for c in 0..n {
                        jd += jac[(r, c)] * ytmp[c];
                    }
                    ftt[r] = (fnew[r] - f0[r] - jd) / h;
                }
                ft_known = true;
                t += h;
                y.copy_from_slice(&ynew);
                f0.copy_from_slice(&fnew);
                st.steps += 1;
                since_jac += 1;
                rejects_in_row = 0;
                let fac = (0.9 * err.max(1e-10).powf(-1.0 / order)).clamp(0.2, 2.0);
                h = if (0.9..=1.3).contains(&fac) {
                    hn_prev
                } else if fac > 1.3 {
                    (h_step * fac).max(hn_prev)
                } else {
                    h_step * fac
                };
            } else {
                st.rejected += 1;
                rejects_in_row += 1;
                if rejects_in_row >= 2 {
                    since_jac = usize::MAX;
                }
                h = h_step * (0.9 * err.max(1e-10).powf(-1.0 / order)).clamp(0.1, 0.5);
                if h < s.h_min {
                    return Err(fail(FailureKind::StepFloor, t, &y, st));
                }
            }
        }
        Ok(st)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stiff linear test: y1' = -1e5 (y1 - cos t), y2' = -0.5 y2; exact
    /// y2 = e^{-t/2}; y1 tracks cos t with lag ~1e-5.
    #[test]
    fn stiff_linear_system_is_accurate_with_large_steps() {
        let mut outs = vec![];
        let st = integrate_ros2(
            |t, y, dy| {
                dy[0] = -1e5 * (y[0] - t.cos());
                dy[1] = -0.5 * y[1];
            },
            0.0,
            5.0,
            0.5,
            &[1.0, 1.0],
            &[1.0, 1.0],
            &IntegratorSettings {
                rtol: 1e-6,
                atol: 1e-8,
                h_max: 0.1,
                ..Default::default()
            },
            |t, y| outs.push((t, y.to_vec())),
        )
        .unwrap();
        assert_eq!(outs.len(), 11);
        for (t, y) in &outs {
            assert!((y[1] - (-t / 2.0).exp()).abs() < 1e-5, "t {t}: {}", y[1]);
            // quasi-steady y1 = cos t + sin t / 1e5 (to first order)
            if *t > 0.1 {
                assert!((y[0] - (t.cos() + t.sin() / 1e5)).abs() < 1e-5);
            }
        }
        // an explicit method would need h < 3e-5 (150 000 steps) for stability
        assert!(st.steps < 5000, "steps {}", st.steps);
    }

    #[test]
    fn harmonic_oscillator_second_order_convergence() {
        let run = |rtol: f64| {
            let mut last = vec![];
            integrate_ros2(
                |_, y, dy| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                },
                0.0,
                2.0 * std::f64::consts::PI,
                std::f64::consts::PI / 10.0,
                &[1.0, 0.0],
                &[1.0, 1.0],
                &IntegratorSettings {
                    rtol,
                    atol: rtol,
                    h_max: 0.1,
                    ..Default::default()
                },
                |_, y| last = y.to_vec(),
            )
            .unwrap();
            ((last[0] - 1.0).powi(2) + last[1].powi(2)).sqrt()
        };
        let e1 = run(1e-5);
        let e2 = run(1e-7);
        assert!(e1 < 1e-2 && e2 < e1 / 5.0, "{e1} {e2}");
    }

    /// ROS34PW2 on the stiff linear test: accurate with steps far above the
    /// explicit stability bound, and third order on the harmonic oscillator
    /// (a tolerance 1000x tighter cuts the error by about 1000^(3/4)).
    #[test]
    fn ros34pw2_is_stable_and_third_order() {
        let mut outs = vec![];
        let st = Ros34pw2::new(IntegratorSettings {
            rtol: 1e-6,
            atol: 1e-8,
            h_max: 0.1,
            ..Default::default()
        })
        .integrate(
            &mut FnSystem(|t: f64, y: &[f64], dy: &mut [f64]| {
                dy[0] = -1e5 * (y[0] - t.cos());
                dy[1] = -0.5 * y[1];
            }),
            Span {
                t0: 0.0,
                t1: 5.0,
                dt_out: 0.5,
            },
            &[1.0, 1.0],
            &[],
            &mut |t, y| {
                outs.push((t, y.to_vec()));
                true
            },
        )
        .unwrap();
        assert_eq!(outs.len(), 11);
        for (t, y) in &outs {
            assert!((y[1] - (-t / 2.0).exp()).abs() < 1e-5, "t {t}: {}", y[1]);
            if *t > 0.1 {
                assert!((y[0] - (t.cos() + t.sin() / 1e5)).abs() < 1e-5);
            }
        }
        assert!(st.steps < 500 && st.factorisations > 0, "{st:?}");
        let run = |rtol: f64| {
            let mut last = vec![];
            Ros34pw2::new(IntegratorSettings {
                rtol,
                atol: rtol,
                h_max: 0.1,
                ..Default::default()
            })
            .integrate(
                &mut FnSystem(|_: f64, y: &[f64], dy: &mut [f64]| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                }),
                Span {
                    t0: 0.0,
                    t1: 2.0 * std::f64::consts::PI,
                    dt_out: std::f64::consts::PI / 10.0,
                },
                &[1.0, 0.0],
                &[],
                &mut |_, y| {
                    last = y.to_vec();
                    true
                },
            )
            .unwrap();
            ((last[0] - 1.0).powi(2) + last[1].powi(2)).sqrt()
        };
        let (e1, e2) = (run(1e-4), run(1e-7));
        assert!(e1 < 1e-2 && e2 < e1 / 50.0, "{e1} {e2}");
    }

    /// With `h_max` above the output step, ROS2 steps freely and
    /// interpolates the outputs (cubic Hermite): every output time is
    /// reported once, in order, and the values stay on the oscillator's
    /// exact solution to the tolerance's order.
    #[test]
    fn ros2_dense_output_between_steps() {
        let mut outs = vec![];
        let st = integrate_ros2(
            |_, y, dy| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            0.0,
            3.0,
            0.001,
            &[1.0, 0.0],
            &[1.0, 1.0],
            &IntegratorSettings {
                rtol: 1e-5,
                atol: 1e-5,
                h_max: 0.2,
                ..Default::default()
            },
            |t, y| outs.push((t, y.to_vec())),
        )
        .unwrap();
        assert_eq!(outs.len(), 3001);
        for (k, (t, y)) in outs.iter().enumerate() {
            assert!((t - 0.001 * k as f64).abs() < 1e-12, "output {k} at {t}");
            assert!((y[0] - t.cos()).abs() < 1e-2, "t {t}: {}", y[0]);
        }
        assert!(
            st.steps < 1500,
            "{st:?}: the steps are not tied to the outputs"
        );
    }
}
