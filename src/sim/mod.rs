//! Time integration of the boom (model.md section 8).
//!
//! The integrator is `ode_solvers`' DOP853 (Hairer's explicit Runge–Kutta
//! 8(5,3) with step control and dense output): the free swing needs
//! `|Delta E| < 1e-6 m g l` over 10 s, which an 8th-order method reaches with
//! a few thousand steps.

pub mod coupled;
pub mod free;
pub mod inverse;
pub mod rosenbrock;
pub mod trajectory;

use nalgebra::DVector;
use ode_solvers::dop_shared::{IntegrationError, System};
use ode_solvers::dop853::Dop853;
use std::cell::RefCell;

/// Integrator settings (Clarabel-style: documented defaults and `validate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Relative tolerance (default 1e-8).
    pub rtol: f64,
    /// Absolute tolerance (default 1e-9; states are m, rad, m/s, rad/s, and
    /// scaled pressures).
    pub atol: f64,
    /// Largest step (s, default 0.05).
    pub h_max: f64,
    /// Step budget (default 2 000 000).
    pub max_steps: u32,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 1e-9,
            h_max: 0.05,
            max_steps: 2_000_000,
        }
    }
}

impl IntegratorSettings {
    /// Check the settings.
    pub fn validate(&self) -> crate::Result<()> {
        let ok = self.rtol > 0.0
            && self.rtol < 1.0
            && self.atol > 0.0
            && self.h_max > 0.0
            && self.max_steps > 0
            && self.rtol.is_finite()
            && self.atol.is_finite()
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

/// Outcome of an integration (dense output at the requested step).
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// s, output times.
    pub t: Vec<f64>,
    /// States at the output times.
    pub y: Vec<Vec<f64>>,
    /// Accepted steps.
    pub steps: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
    /// Rejected steps.
    pub rejected: u32,
}

struct Rhs<F> {
    f: RefCell<F>,
    bad: RefCell<Option<f64>>,
}

impl<F: FnMut(f64, &[f64], &mut [f64])> System<f64, DVector<f64>> for Rhs<F> {
    fn system(&self, t: f64, y: &DVector<f64>, dy: &mut DVector<f64>) {
        (self.f.borrow_mut())(t, y.as_slice(), dy.as_mut_slice());
        if self.bad.borrow().is_none() && dy.iter().any(|v| !v.is_finite()) {
            *self.bad.borrow_mut() = Some(t);
        }
    }

    fn solout(&mut self, _t: f64, _y: &DVector<f64>, _dy: &DVector<f64>) -> bool {
        self.bad.borrow().is_some()
    }
}

/// Integrate `y' = f(t, y)` from `t0` to `t1` with output every `dt_out`.
/// `names` labels the state components for error messages.
pub fn integrate<F>(
    f: F,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    settings: &IntegratorSettings,
    names: &dyn Fn(usize) -> String,
) -> crate::Result<Trajectory>
where
    F: FnMut(f64, &[f64], &mut [f64]),
{
    settings.validate()?;
    let sys = Rhs {
        f: RefCell::new(f),
        bad: RefCell::new(None),
    };
    // ode_solvers 0.6.2 mishandles a dense-output point that falls exactly
    // on `x_end` (it extrapolates with a stale step, seen as garbage in the
    // last sample): integrate half an output step past `t1` and cut there.
    let t_run = t1 + 0.5 * dt_out;
    let mut solver = Dop853::from_param(
        sys,
        t0,
        t_run,
        dt_out,
        DVector::from_column_slice(y0),
        settings.rtol,
        settings.atol,
        0.9,
        0.0,
        0.333,
        6.0,
        settings.h_max,
        0.0,
        settings.max_steps,
        u32::MAX,
        ode_solvers::dop_shared::OutputType::Dense,
    );
    let res = solver.integrate();
    let stats = match res {
        Ok(s) => s,
        Err(e) => {
            let t = match e {
                IntegrationError::MaxNumStepReached { x, .. } => x,
                IntegrationError::StepSizeUnderflow { x } => x,
                IntegrationError::StiffnessDetected { x } => x,
            };
            let y = solver.y_out().last().cloned();
            return Err(numerical_failure(
                &format!("{e}"),
                t,
                y.as_ref().map(|v| v.as_slice()),
                names,
            ));
        }
    };
    let (ts, ys) = solver.results().get();
    let keep = ts
        .iter()
        .take_while(|&&t| t <= t1 + 1e-9 * (1.0 + t1.abs()))
        .count();
    let ts: Vec<f64> = ts[..keep].to_vec();
    let ys: Vec<Vec<f64>> = ys[..keep].iter().map(|v| v.as_slice().to_vec()).collect();
    let t_last = ts.last().copied().unwrap_or(t0);
    if t_last < t1 - 1e-9 * (1.0 + t1.abs()) - 0.5 * dt_out {
        // solout stopped the run: the right-hand side went non-finite
        return Err(numerical_failure(
            "the right-hand side became non-finite",
            t_last,
            ys.last().map(|v| v.as_slice()),
            names,
        ));
    }
    if let Some((k, y)) = ys
        .iter()
        .enumerate()
        .find(|(_, y)| y.iter().any(|v| !v.is_finite()))
    {
        return Err(numerical_failure(
            "the state became non-finite",
            ts[k],
            Some(y),
            names,
        ));
    }
    Ok(Trajectory {
        t: ts,
        y: ys,
        steps: stats.accepted_steps,
        evaluations: stats.num_eval,
        rejected: stats.rejected_steps,
    })
}

/// Message of a numerical failure naming the time and the state (exit 4).
pub fn numerical_failure(
    what: &str,
    t: f64,
    y: Option<&[f64]>,
    names: &dyn Fn(usize) -> String,
) -> crate::Error {
    let state = match y {
        Some(y) => {
            let bad: Vec<String> = y
                .iter()
                .enumerate()
                .filter(|(_, v)| !v.is_finite() || v.abs() > 1e12)
                .take(6)
                .map(|(k, v)| format!("{} = {v:e}", names(k)))
                .collect();
            if bad.is_empty() {
                let show: Vec<String> = y
                    .iter()
                    .take(8)
                    .enumerate()
                    .map(|(k, v)| format!("{} = {v:.6e}", names(k)))
                    .collect();
                format!("state: {}", show.join(", "))
            } else {
                format!("state: {}", bad.join(", "))
            }
        }
        None => "state unavailable".to_string(),
    };
    crate::Error::Numerical(format!("at t = {t:.4} s: {what}; {state}"))
}
