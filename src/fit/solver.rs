//! Levenberg-Marquardt (damped Gauss-Newton) as an argmin [`Solver`], with
//! bounds by projection and the finite-difference Jacobian evaluated through
//! argmin's [`Problem::bulk_apply`] (in parallel with rayon).
//!
//! Residuals `r(theta)` (weighted, dimensionless), cost `c = r.r / 2`,
//! Jacobian `J = dr/dtheta` by forward differences `h = fd_step` (reversed
//! at an upper bound). Each iteration solves
//! `(J^T J + mu d I) delta = -J^T r`, `d = max diag(J^T J)` (Levenberg's
//! damping: the parameters are dimensionless log factors, so the identity is
//! their natural scale; Marquardt's `diag(J^T J)` would move a parameter the
//! data hardly sees the most, along a direction the data cannot fix), projects `theta + delta` on the bounds and
//! accepts it when the cost falls; `mu` follows Nielsen's rule (gain ratio
//! `rho` of the actual to the predicted decrease: `mu *= max(1/3, 1 -
//! (2 rho - 1)^3)` on success, `mu *= nu, nu *= 2` on failure).
//!
//! Between finite-difference Jacobians `J` is carried by secant updates
//! (Broyden's rank one, Madsen, Nielsen & Tingleff, "Methods for
//! non-linear least squares problems", 2004, sec. 3.4): after every trial
//! point `theta + s`, `J += (r(theta + s) - r(theta) - J s) s^T / (s^T s)`,
//! so `J s` matches the residuals' change along `s`; and one column, in
//! turn, is refreshed by a forward difference, evaluated in parallel with
//! the iteration's first trial point. An iteration then costs one parallel
//! pair of simulations instead of `p + 1`. The fit is declared converged
//! only on a step computed from a fresh finite-difference `J` (a secant
//! iteration that would stop, or finds no step lowering the cost, forms
//! one for the next iteration instead).
//!
//! argmin's own `GaussNewtonLS` has neither bounds nor damping, and a
//! rank-deficient `J^T J` (parameters the data cannot separate, which the
//! fit must name, not fail on) breaks its normal equations; hence this
//! solver on argmin's executor, state and counting.

use argmin::core::{
    CostFunction, Error as ArgminError, IterState, KV, Operator, Problem, Solver, State,
    TerminationReason, TerminationStatus,
};
use nalgebra::{DMatrix, DVector};

/// Parameter vector.
pub type Theta = Vec<f64>;
/// The solver's state: parameters, Jacobian, residuals, cost.
pub type LmState = IterState<Theta, (), DMatrix<f64>, (), Vec<f64>, f64>;

/// Anything whose weighted residuals can be evaluated.
pub trait Residuals: Operator<Param = Theta, Output = Vec<f64>> + Sync {}
impl<T: Operator<Param = Theta, Output = Vec<f64>> + Sync> Residuals for T {}

/// Half the sum of squares; `inf` for a non-finite residual (a failed
/// simulation at a trial point is a rejected step).
pub fn half_sq(r: &[f64]) -> f64 {
    let c = 0.5 * r.iter().map(|v| v * v).sum::<f64>();
    if c.is_finite() { c } else { f64::INFINITY }
}

/// Initial damping `mu` (relative to `max diag(J^T J)`), and its ceiling
/// when a fresh finite-difference Jacobian is formed (so that a step kept
/// short by damping grown on a stale secant `J` does not pass for
/// convergence).
pub const MU0: f64 = 1e-3;

/// The damped Gauss-Newton solver.
#[derive(Debug, Clone)]
pub struct LevenbergMarquardt {
    /// Bounds `(lower, upper)` per parameter.
    pub bounds: Vec<(f64, f64)>,
    /// Forward-difference step in `theta`.
    pub fd_step: f64,
    /// Converged when an accepted step lowers the cost by less than this
    /// fraction ...
    pub tol_cost: f64,
    /// ... or moves no parameter by more than this (in `theta`).
    pub tol_step: f64,
    /// Carry `J` by secant updates between finite-difference Jacobians
    /// (module doc; default on). Off: a finite-difference `J` every
    /// iteration.
    pub secant: bool,
    mu: f64,
    nu: f64,
    converged: Option<String>,
    /// `J` at the current parameters when secant-updated.
    jac: Option<DMatrix<f64>>,
    /// Next column to refresh by a forward difference.
    column: usize,
}

impl LevenbergMarquardt {
    /// A solver for these bounds with the default settings (`fd_step`
    /// 1e-3, `tol_cost` 1e-6, `tol_step` 1e-4, initial `mu` 1e-3, secant
    /// updates on).
    pub fn new(bounds: Vec<(f64, f64)>) -> Self {
        Self {
            bounds,
            fd_step: 1e-3,
            tol_cost: 1e-6,
            tol_step: 1e-4,
            secant: true,
            mu: MU0,
            nu: 2.0,
            converged: None,
            jac: None,
            column: 0,
        }
    }

    /// Forward-difference step of parameter `k` at `th` (reversed at an
    /// upper bound).
    fn fd_h(&self, th: &[f64], k: usize) -> f64 {
        if th[k] + self.fd_step > self.bounds[k].1 {
            -self.fd_step
        } else {
            self.fd_step
        }
    }

    fn project(&self, th: &mut [f64]) {
        for (v, (lo, hi)) in th.iter_mut().zip(&self.bounds) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

/// Broyden's rank-one update of `j` for the step `s` that changed the
/// residuals from `r0` to `r1`: `j += (r1 - r0 - j s) s^T / (s^T s)`.
pub fn broyden_update(j: &mut DMatrix<f64>, s: &DVector<f64>, r0: &[f64], r1: &[f64]) {
    let ss = s.dot(s);
    if ss <= 0.0 || ss.is_nan() || r1.iter().any(|v| !v.is_finite()) {
        return;
    }
    let js = &*j * s;
    let u = DVector::from_iterator(
        r0.len(),
        (0..r0.len()).map(|i| (r1[i] - r0[i] - js[i]) / ss),
    );
    *j += u * s.transpose();
}

/// Forward-difference Jacobian of `r` at `theta` (`r0 = r(theta)`), the
/// `p` shifted points evaluated by `bulk` (argmin's parallel `bulk_apply`).
pub fn fd_jacobian<F>(
    theta: &[f64],
    r0: &[f64],
    h: f64,
    bounds: &[(f64, f64)],
    bulk: F,
) -> Result<DMatrix<f64>, ArgminError>
where
    F: FnOnce(&[Theta]) -> Result<Vec<Vec<f64>>, ArgminError>,
{
    let p = theta.len();
    let steps: Vec<f64> = (0..p)
        .map(|k| if theta[k] + h > bounds[k].1 { -h } else { h })
        .collect();
    let points: Vec<Theta> = (0..p)
        .map(|k| {
            let mut t = theta.to_vec();
            t[k] += steps[k];
            t
        })
        .collect();
    let rs = bulk(&points)?;
    let m = r0.len();
    let mut j = DMatrix::zeros(m, p);
    for k in 0..p {
        if rs[k].iter().any(|v| !v.is_finite()) {
            return Err(ArgminError::msg(format!(
                "the simulation failed when parameter {} was shifted by {:e} for its derivative",
                k + 1,
                steps[k]
            )));
        }
        for i in 0..m {
            j[(i, k)] = (rs[k][i] - r0[i]) / steps[k];
        }
    }
    Ok(j)
}

impl<O: Residuals> Solver<O, LmState> for LevenbergMarquardt {
    fn name(&self) -> &str {
        "Levenberg-Marquardt (bounded, finite differences)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), ArgminError> {
        let mut th = state
            .get_param()
            .cloned()
            .ok_or_else(|| ArgminError::msg("no initial parameters"))?;
        self.project(&mut th);
        let r = problem.apply(&th)?;
        let c = half_sq(&r);
        if !c.is_finite() {
            return Err(ArgminError::msg(
                "the simulation at the initial parameters failed",
            ));
        }
        Ok((state.param(th).residuals(r).cost(c), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), ArgminError> {
        let th = state
            .take_param()
            .ok_or_else(|| ArgminError::msg("no parameters"))?;
        let r = state
            .take_residuals()
            .ok_or_else(|| ArgminError::msg("no residuals"))?;
        let c = state.get_cost();
        let p = th.len();
        let (mut j, fresh) = match self.jac.take() {
            Some(j) if self.secant => (j, false),
            _ => (
                fd_jacobian(&th, &r, self.fd_step, &self.bounds, |pts| {
                    problem.bulk_apply(pts)
                })?,
                true,
            ),
        };
        if fresh {
            // the damping grown on a stale secant J says nothing of this one
            self.mu = self.mu.min(MU0);
            self.nu = 2.0;
        }
        // a secant J gets one column refreshed, beside the first trial point
        let mut refresh = (!fresh).then(|| {
            let k = self.column % p;
            self.column += 1;
            k
        });
        let rv = DVector::from_column_slice(&r);
        let mut best: Option<(Theta, Vec<f64>, f64, f64)> = None;
        for _ in 0..12 {
            let a = j.transpose() * &j;
            let g = j.transpose() * &rv;
            let dmax = (0..p).map(|k| a[(k, k)]).fold(0.0f64, f64::max);
            let mut m = a.clone();
            for k in 0..p {
                m[(k, k)] += self.mu * dmax.max(1e-300);
            }
            let Some(ch) = m.cholesky() else {
                self.mu *= self.nu;
                self.nu *= 2.0;
                continue;
            };
            let delta = ch.solve(&(-&g));
            let mut trial: Theta = th.iter().zip(delta.iter()).map(|(t, d)| t + d).collect();
            self.project(&mut trial);
            let step = DVector::from_iterator(p, trial.iter().zip(&th).map(|(a, b)| a - b));
            // predicted decrease of the Gauss-Newton model for the projected step
            let jr = &j * &step;
            let pred = -(g.dot(&step) + 0.5 * jr.dot(&jr));
            let rt = match refresh.take() {
                Some(k) => {
                    let h = self.fd_h(&th, k);
                    let mut pt = th.clone();
                    pt[k] += h;
                    let mut out = problem.bulk_apply(&[trial.clone(), pt])?;
                    let rc = out.pop().unwrap_or_default();
                    if rc.len() == r.len() && rc.iter().all(|v| v.is_finite()) {
                        for i in 0..r.len() {
                            j[(i, k)] = (rc[i] - r[i]) / h;
                        }
                    }
                    out.pop().unwrap_or_default()
                }
                None => problem.apply(&trial)?,
            };
            let ct = if rt.len() == r.len() {
                half_sq(&rt)
            } else {
                f64::INFINITY
            };
            if self.secant && ct.is_finite() {
                broyden_update(&mut j, &step, &r, &rt);
            }
            let rho = if pred > 0.0 { (c - ct) / pred } else { -1.0 };
            if ct < c && rho > 0.0 {
                self.mu *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                self.nu = 2.0;
                let smax = step.amax();
                best = Some((trial, rt, ct, smax));
                break;
            }
            self.mu *= self.nu;
            self.nu *= 2.0;
        }
        let state = state.jacobian(j.clone());
        match best {
            Some((trial, rt, ct, smax)) => {
                let small = (c - ct) <= self.tol_cost * c || smax <= self.tol_step;
                if small && fresh {
                    self.converged = Some("cost and step below tolerance".into());
                } else if !small && self.secant {
                    // carried to the new point by the secant update
                    self.jac = Some(j);
                }
                // else: a finite-difference J at the new point next
                Ok((state.param(trial).residuals(rt).cost(ct), None))
            }
            None => {
                if fresh {
                    // no damping lowers the cost: at a minimum (to the
                    // accuracy of the finite differences)
                    self.converged = Some("no step lowers the cost".into());
                } else {
                    // the secant J may be stale: retry with a fresh one
                }
                Ok((state.param(th).residuals(r).cost(c), None))
            }
        }
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        match &self.converged {
            Some(_) => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            None => TerminationStatus::NotTerminated,
        }
    }
}

/// The cost of any residual operator (argmin's [`CostFunction`]), e.g. for
/// a line search or another argmin solver on the same problem.
#[derive(Debug, Clone)]
pub struct SumOfSquares<O>(pub O);

impl<O: Residuals> CostFunction for SumOfSquares<O> {
    type Param = Theta;
    type Output = f64;
    fn cost(&self, p: &Theta) -> Result<f64, ArgminError> {
        Ok(half_sq(&self.0.apply(p)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::Executor;

    /// `y = a e^{-b t}` sampled, fitted for `(a, b)`: a small nonlinear
    /// least-squares problem with a known minimum.
    struct Decay {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl Operator for Decay {
        type Param = Theta;
        type Output = Vec<f64>;
        fn apply(&self, p: &Theta) -> Result<Vec<f64>, ArgminError> {
            Ok(self
                .t
                .iter()
                .zip(&self.y)
                .map(|(t, y)| p[0] * (-p[1] * t).exp() - y)
                .collect())
        }
    }

    #[test]
    fn fits_an_exponential_decay_and_respects_bounds() {
        let t: Vec<f64> = (0..40).map(|k| k as f64 * 0.1).collect();
        let y = t.iter().map(|t| 2.5 * (-0.7 * t).exp()).collect();
        let op = Decay { t, y };
        let solver = LevenbergMarquardt::new(vec![(0.0, 10.0), (0.0, 5.0)]);
        let res = Executor::new(op, solver)
            .configure(|s| s.param(vec![1.0, 2.0]).max_iters(100))
            .run()
            .unwrap();
        let p = res.state.get_best_param().unwrap();
        assert!(
            (p[0] - 2.5).abs() < 1e-4 && (p[1] - 0.7).abs() < 1e-4,
            "{p:?}"
        );
        assert_eq!(
            res.state.get_termination_reason(),
            Some(&TerminationReason::SolverConverged)
        );
        // the same with b bounded below its optimum: ends on the bound
        let t: Vec<f64> = (0..40).map(|k| k as f64 * 0.1).collect();
        let y = t.iter().map(|t| 2.5 * (-0.7 * t).exp()).collect();
        let solver = LevenbergMarquardt::new(vec![(0.0, 10.0), (0.0, 0.5)]);
        let res = Executor::new(Decay { t, y }, solver)
            .configure(|s| s.param(vec![1.0, 0.2]).max_iters(100))
            .run()
            .unwrap();
        let p = res.state.get_best_param().unwrap();
        assert!(p[1] <= 0.5 && p[1] > 0.49, "{p:?}");
    }

    /// `y = a e^{-b t} + c cos(w t)` in four parameters, counting the
    /// residual evaluations.
    struct Counted {
        t: Vec<f64>,
        y: Vec<f64>,
        calls: std::sync::atomic::AtomicUsize,
    }
    fn model(p: &[f64], t: f64) -> f64 {
        p[0] * (-p[1] * t).exp() + p[2] * (p[3] * t).cos()
    }
    impl Operator for Counted {
        type Param = Theta;
        type Output = Vec<f64>;
        fn apply(&self, p: &Theta) -> Result<Vec<f64>, ArgminError> {
            self.calls
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Ok(self
                .t
                .iter()
                .zip(&self.y)
                .map(|(t, y)| model(p, *t) - y)
                .collect())
        }
    }

    #[test]
    fn secant_updates_reach_the_same_minimum_with_fewer_evaluations() {
        let truth = [2.5, 0.7, 0.8, 3.0];
        let run = |secant: bool| {
            let t: Vec<f64> = (0..80).map(|k| k as f64 * 0.05).collect();
            let y = t.iter().map(|t| model(&truth, *t)).collect();
            let op = Counted {
                t,
                y,
                calls: std::sync::atomic::AtomicUsize::new(0),
            };
            let mut solver = LevenbergMarquardt::new(vec![(0.0, 10.0); 4]);
            solver.secant = secant;
            solver.fd_step = 1e-6;
            let res = Executor::new(op, solver)
                .configure(|s| s.param(vec![2.0, 1.0, 0.5, 2.8]).max_iters(200))
                .run()
                .unwrap();
            assert_eq!(
                res.state.get_termination_reason(),
                Some(&TerminationReason::SolverConverged),
                "secant {secant}"
            );
            let p = res.state.get_best_param().unwrap().clone();
            for (v, w) in p.iter().zip(truth) {
                assert!((v - w).abs() < 1e-4, "secant {secant}: {p:?}");
            }
            res.problem
                .problem
                .as_ref()
                .unwrap()
                .calls
                .load(std::sync::atomic::Ordering::Relaxed)
        };
        let (with, without) = (run(true), run(false));
        assert!(
            with < without,
            "{with} evaluations with secant updates, {without} without"
        );
    }
}
