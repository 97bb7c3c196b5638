//! Linearly implicit integrator for the stiff coupled hydraulics: the
//! two-stage Rosenbrock–W method ROS2 (Verwer, Spee, Blom & Hundsdorfer,
//! SIAM J. Sci. Comput. 20, 1999), L-stable and second order for *any*
//! approximation `W` of the Jacobian, so a finite-difference Jacobian can be
//! reused over many steps:
//!
//! ```text
//! (I - g h J) k1 = f(t, y) + g h f_t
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
//! Jacobian reuse without pulling in a BLAS system library, so this ~150-line
//! method is written here.

use nalgebra::{DMatrix, DVector};

/// Settings of [`integrate_ros2`] (documented defaults; `validate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ros2Settings {
    /// Relative tolerance (default 1e-4).
    pub rtol: f64,
    /// Absolute tolerance, applied to the scaled state (default 1e-6).
    pub atol: f64,
    /// s, largest step (default 0.01).
    pub h_max: f64,
    /// s, smallest step before giving up (default 1e-9).
    pub h_min: f64,
    /// Steps between Jacobian refreshes (default 100; refreshed also after
    /// two rejections in a row). Measured on the slab pour (24.7 s
    /// simulated, against `rtol = 1e-7`): 25 / 50 / 100 steps take
    /// 0.157 / 0.120 / 0.101 s with the same 12-13 um tip deviation.
    pub jacobian_every: usize,
    /// Step budget (default 2 000 000).
    pub max_steps: usize,
}

impl Default for Ros2Settings {
    fn default() -> Self {
        Self {
            rtol: 1e-4,
            atol: 1e-6,
            h_max: 0.01,
            h_min: 1e-9,
            jacobian_every: 100,
            max_steps: 2_000_000,
        }
    }
}

impl Ros2Settings {
    /// Check the settings.
    pub fn validate(&self) -> crate::Result<()> {
        let ok = self.rtol > 0.0
            && self.atol > 0.0
            && self.h_max > self.h_min
            && self.h_min > 0.0
            && self.jacobian_every > 0
            && self.max_steps > 0
            && self.rtol.is_finite()
            && self.h_max.is_finite();
        if ok {
            Ok(())
        } else {
            Err(crate::Error::Usage(format!(
                "invalid integrator settings {self:?}"
            )))
        }
    }
}

/// Why an integration stopped early.
#[derive(Debug, Clone)]
pub enum Ros2Failure {
    /// The step fell below `h_min` at time `t`.
    StepFloor {
        /// s.
        t: f64,
        /// State when it happened.
        y: Vec<f64>,
    },
    /// The right-hand side or the state became non-finite.
    NonFinite {
        /// s.
        t: f64,
        /// State when it happened.
        y: Vec<f64>,
    },
    /// Step budget exhausted.
    MaxSteps {
        /// s.
        t: f64,
        /// State when it happened.
        y: Vec<f64>,
    },
}

/// Statistics of a run.
#[derive(Debug, Clone, Copy, Default)]
pub struct Ros2Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations (Jacobians included).
    pub evaluations: usize,
    /// LU factorisations of `I - g h J` (a new step size or Jacobian).
    pub factorisations: usize,
    /// Jacobian evaluations.
    pub jacobians: usize,
}

/// Integrate `y' = f(t, y)` from `t0` to `t1`, calling `out(t, y)` at `t0`
/// and every multiple of `dt_out` (steps end exactly there: no
/// interpolation, which for stiff components would be poor). `scale[k]`
/// is a typical magnitude of component `k` (errors are measured on
/// `y / scale`).
#[allow(clippy::too_many_arguments)]
pub fn integrate_ros2<F, O>(
    mut f: F,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    scale: &[f64],
    s: &Ros2Settings,
    mut out: O,
) -> Result<Ros2Stats, Ros2Failure>
where
    F: FnMut(f64, &[f64], &mut [f64]),
    O: FnMut(f64, &[f64]),
{
    let n = y0.len();
    let gamma = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
    let mut st = Ros2Stats::default();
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
    f(t, &y, &mut f0);
    st.evaluations += 1;
    let bad = |v: &[f64]| v.iter().any(|x| !x.is_finite());
    if bad(&f0) || bad(&y) {
        return Err(Ros2Failure::NonFinite { t, y });
    }
    out(t, &y);
    n_out += 1;
    let t_final = t1;
    while t < t_final - 1e-12 * (1.0 + t_final.abs()) {
        if st.steps >= s.max_steps {
            return Err(Ros2Failure::MaxSteps { t, y });
        }
        // Steps land exactly on the output times: the remaining part of the
        // output interval is split into equal steps no longer than the
        // controller's step, so a steady step size keeps the factorisation.
        let to = (t0 + n_out as f64 * dt_out).min(t_final);
        let rem = to - t;
        let h_nom = h.min(s.h_max);
        let pieces = (rem / h_nom * (1.0 - 1e-9)).ceil().max(1.0);
        let h_step = rem / pieces;
        let hn_prev = h;
        h = h_step;
        if since_jac >= s.jacobian_every {
            // finite-difference Jacobian, column by column
            for c in 0..n {
                let d = 1e-7 * scale[c].max(y[c].abs());
                ytmp.copy_from_slice(&y);
                ytmp[c] += d;
                f(t, &ytmp, &mut f1);
                for r in 0..n {
                    jac[(r, c)] = (f1[r] - f0[r]) / d;
                }
            }
            st.evaluations += n;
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
        // time derivative f_t (non-autonomous form): a forward difference
        // when no estimate is at hand, else the secant from the last step
        if !ft_known {
            let dt_fd = 1e-7 * (1.0 + t.abs());
            f(t + dt_fd, &y, &mut ftt);
            st.evaluations += 1;
            for k in 0..n {
                ftt[k] = (ftt[k] - f0[k]) / dt_fd;
            }
        }
        for k in 0..n {
            k1[k] = f0[k] + gamma * h * ftt[k];
        }
        if !luw.solve_mut(&mut k1) {
            return Err(Ros2Failure::NonFinite { t, y });
        }
        for k in 0..n {
            ytmp[k] = y[k] + h * k1[k];
        }
        f(t + h, &ytmp, &mut f1);
        st.evaluations += 1;
        for k in 0..n {
            k2[k] = f1[k] - 2.0 * k1[k] - gamma * h * ftt[k];
        }
        if !luw.solve_mut(&mut k2) {
            return Err(Ros2Failure::NonFinite { t, y });
        }
        let mut err: f64 = 0.0;
        for k in 0..n {
            ynew[k] = y[k] + 1.5 * h * k1[k] + 0.5 * h * k2[k];
            let e = 0.5 * h * (k1[k] + k2[k]);
            let sc = s.atol * scale[k] + s.rtol * y[k].abs().max(ynew[k].abs());
            err = err.max((e / sc).abs());
        }
        if !err.is_finite() || bad(&ynew) {
            err = f64::INFINITY;
        }
        if err <= 1.0 {
            f(t + h, &ynew, &mut fnew);
            st.evaluations += 1;
            if bad(&fnew) {
                return Err(Ros2Failure::NonFinite {
                    t: t + h,
                    y: ynew.clone(),
                });
            }
            if pieces <= 1.0 {
                out(to, &ynew);
                n_out += 1;
            }
            {
                // f_t ~ (f(t + h, y+) - f(t, y) - J (y+ - y)) / h: the change
                // of f the Jacobian does not explain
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
            // keep the step (and the factorisation) when the change is small
            // (a step shortened to land on an output time does not shrink
            // the nominal step unless its error asks for it)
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
            // one is the step size's business: the method is second order
            // for any W)
            rejects_in_row += 1;
            if rejects_in_row >= 2 {
                since_jac = usize::MAX;
            }
            h = h_step * (0.9 / err.max(1e-10).sqrt()).clamp(0.1, 0.5);
            if h < s.h_min {
                return Err(Ros2Failure::StepFloor { t, y });
            }
        }
    }
    Ok(st)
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
            &Ros2Settings {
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
                &Ros2Settings {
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
}
