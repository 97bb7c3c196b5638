//! DOP853 (Hairer's explicit Runge–Kutta 8(5,3) with step control and
//! dense output), from the `ode_solvers` crate, behind [`Integrator`].
//!
//! An explicit method's step is bounded by the stiffest eigenvalue, so it
//! suits non-stiff problems and tight-tolerance references (the free swing's
//! energy check of model.md 8, `--integrator dop853`).

use super::integrator::{
    Failure, FailureKind, Integrator, IntegratorSettings, Method, OdeSystem, Output, Span, Stats,
};
use nalgebra::DVector;
use ode_solvers::dop_shared::{IntegrationError, System};
use std::cell::RefCell;

/// DOP853 with its settings (`h_min` and `jacobian_every` unused).
#[derive(Debug, Clone)]
pub struct Dop853 {
    settings: IntegratorSettings,
}

impl Dop853 {
    /// With `settings`.
    pub fn new(settings: IntegratorSettings) -> Self {
        Self { settings }
    }
}

struct Rhs<'s> {
    sys: RefCell<&'s mut dyn OdeSystem>,
    bad: RefCell<Option<f64>>,
}

impl System<f64, DVector<f64>> for Rhs<'_> {
    fn system(&self, t: f64, y: &DVector<f64>, dy: &mut DVector<f64>) {
        self.sys
            .borrow_mut()
            .rhs(t, y.as_slice(), dy.as_mut_slice());
        if self.bad.borrow().is_none() && dy.iter().any(|v| !v.is_finite()) {
            *self.bad.borrow_mut() = Some(t);
        }
    }

    fn solout(&mut self, _t: f64, _y: &DVector<f64>, _dy: &DVector<f64>) -> bool {
        self.bad.borrow().is_some()
    }
}

impl Integrator for Dop853 {
    fn method(&self) -> Method {
        Method::Dop853
    }

    fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    /// The crate's dense output at the output times; `scale` is not used
    /// (the crate takes one absolute tolerance). The crate's errors are
    /// translated: step budget -> [`FailureKind::MaxSteps`], step-size
    /// underflow -> [`FailureKind::StepFloor`], stiffness detected ->
    /// [`FailureKind::Stiff`].
    fn integrate(
        &mut self,
        sys: &mut dyn OdeSystem,
        span: Span,
        y0: &[f64],
        _scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        let s = &self.settings;
        let Span { t0, t1, dt_out } = span;
        let rhs = Rhs {
            sys: RefCell::new(sys),
            bad: RefCell::new(None),
        };
        // ode_solvers 0.6.2 mishandles a dense-output point that falls
        // exactly on `x_end` (it extrapolates with a stale step, seen as
        // garbage in the last sample): integrate half an output step past
        // `t1` and cut there.
        let t_run = t1 + 0.5 * dt_out;
        let mut solver = ode_solvers::dop853::Dop853::from_param(
            rhs,
            t0,
            t_run,
            dt_out,
            DVector::from_column_slice(y0),
            s.rtol,
            s.atol,
            0.9,
            0.0,
            0.333,
            6.0,
            s.h_max,
            0.0,
            u32::try_from(s.max_steps).unwrap_or(u32::MAX),
            u32::MAX,
            ode_solvers::dop_shared::OutputType::Dense,
        );
        let res = solver.integrate();
        let stats = match res {
            Ok(st) => Stats {
                steps: st.accepted_steps as usize,
                rejected: st.rejected_steps as usize,
                evaluations: st.num_eval as usize,
                ..Stats::default()
            },
            Err(e) => {
                let (kind, t) = match e {
                    IntegrationError::MaxNumStepReached { x, .. } => (FailureKind::MaxSteps, x),
                    IntegrationError::StepSizeUnderflow { x } => (FailureKind::StepFloor, x),
                    IntegrationError::StiffnessDetected { x } => (FailureKind::Stiff, x),
                };
                let y = solver
                    .y_out()
                    .last()
                    .map(|v| v.as_slice().to_vec())
                    .unwrap_or_default();
                return Err(Failure {
                    kind,
                    t,
                    y,
                    stats: Stats::default(),
                });
            }
        };
        let (ts, ys) = solver.results().get();
        let keep = ts
            .iter()
            .take_while(|&&t| t <= t1 + 1e-9 * (1.0 + t1.abs()))
            .count();
        let t_last = ts[..keep].last().copied().unwrap_or(t0);
        let fail = |kind, k: usize| Failure {
            kind,
            t: ts[k],
            y: ys[k].as_slice().to_vec(),
            stats,
        };
        if t_last < t1 - 1e-9 * (1.0 + t1.abs()) - 0.5 * dt_out {
            // solout stopped the run: the right-hand side went non-finite
            return Err(match keep {
                0 => Failure {
                    kind: FailureKind::NonFinite,
                    t: t0,
                    y: vec![],
                    stats,
                },
                _ => fail(FailureKind::NonFinite, keep - 1),
            });
        }
        if let Some(k) = ys[..keep]
            .iter()
            .position(|y| y.iter().any(|v| !v.is_finite()))
        {
            return Err(fail(FailureKind::NonFinite, k));
        }
        for k in 0..keep {
            if !out(ts[k], ys[k].as_slice()) {
                return Err(fail(FailureKind::Stopped, k));
            }
        }
        Ok(stats)
    }
}
