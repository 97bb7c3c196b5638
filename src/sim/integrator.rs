//! The integrators' common shape (model.md section 8): one settings struct,
//! one statistics record, one failure, and one trait, [`Integrator`], in the
//! manner of diffsol's `OdeSolverMethod`: a method is built from its
//! settings and integrates an [`OdeSystem`] over a span with output at fixed
//! times ([`Integrator::integrate`]) or at given, unevenly spaced ones
//! ([`Integrator::integrate_at`]).
//!
//! The methods:
//!
//! | [`Method`] | kind | where |
//! |---|---|---|
//! | `Dop853` | explicit Runge–Kutta 8(5,3), dense output (`ode_solvers`) | [`super::dop853`] |
//! | `Ros2` | Rosenbrock–W, order 2, L-stable, Jacobian reused | [`super::rosenbrock`] |
//! | `Ros34pw2` | Rosenbrock–W, order 3, L-stable, stiffly accurate | [`super::rosenbrock`] |
//!
//! The inverse dynamics ([`super::inverse`]) run ROS34PW2 on the elastic
//! rows in first-order form with output at the plan's samples, the system
//! supplying the structural Jacobian.

use crate::config::defaults;
use nalgebra::DMatrix;

/// Integrator settings (Clarabel-style: documented defaults and
/// `validate`). Errors are measured per component against
/// `atol * scale_k + rtol * |y_k|` (`scale_k` given by the caller, 1 where
/// it gives none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Relative tolerance (default 1e-8).
    pub rtol: f64,
    /// Absolute tolerance, applied to the scaled state (default 1e-9).
    pub atol: f64,
    /// s, largest step (default 0.05).
    pub h_max: f64,
    /// s, smallest step before giving up (default 1e-9; implicit methods).
    pub h_min: f64,
    /// Step budget (default 2 000 000).
    pub max_steps: usize,
    /// Steps between Jacobian refreshes of the Rosenbrock–W methods
    /// (default 100; refreshed also after two rejections in a row).
    /// Measured on the slab pour (24.7 s simulated, against `rtol = 1e-7`):
    /// 25 / 50 / 100 steps take 0.157 / 0.120 / 0.101 s with the same 12-13
    /// um tip deviation.
    pub jacobian_every: usize,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 1e-9,
            h_max: 0.05,
            h_min: 1e-9,
            max_steps: 2_000_000,
            jacobian_every: 100,
        }
    }
}

impl IntegratorSettings {
    /// The coupled hydraulic run's defaults (ROS34PW2 with dense output):
    /// `rtol` the boom file's default `[simulation] rtol`
    /// ([`defaults::RTOL`], 1e-4), `atol = rtol / 100` as the file's,
    /// `h_max = 0.2` s. The step is set by the error estimate, not by
    /// `h_max` or the output step (the dense output fills the output times
    /// between steps): a cap at the 0.01 s output step took up to 2x the
    /// steps (ROS2, 0.05 s cap then), and with ROS34PW2 a cap of 0.05 s
    /// left a gentle 40 s run at the cap's 800 steps where 0.2 s takes 249
    /// (docs/decisions.md).
    pub fn coupled() -> Self {
        Self {
            rtol: defaults::RTOL,
            atol: defaults::RTOL / 100.0,
            h_max: 0.2,
            ..Self::default()
        }
    }

    /// The inverse dynamics' defaults (ROS34PW2, structural `W`): `rtol =
    /// 1e-4`, `atol = 1e-5` (m, m/s), `h_max = 0.05` s, a budget of
    /// 10 000 000 steps for the whole plan. On the slab pour (1 667 samples)
    /// `atol = 1e-5` took 2 350 steps and 9 551 evaluations where `1e-6`
    /// took 3 585 and 14 791, with every cylinder force within 3.5e-4 of its
    /// peak of a `rtol = 1e-6, atol = 1e-8` reference (2.1e-4 at `1e-6`)
    /// and the peak force ratio within 1.0e-4 (6e-5), a tenth of the
    /// re-timing's force tolerance (measured with the mass-matrix-form
    /// stepper before [`super::rosenbrock::RosenbrockW`]; it now takes 2 290
    /// steps and 9 357 evaluations, the forces within 1.1e-4 of their peaks
    /// of the earlier ones).
    pub fn inverse() -> Self {
        Self {
            rtol: 1e-4,
            atol: 1e-5,
            max_steps: 10_000_000,
            ..Self::default()
        }
    }

    /// Check the settings.
    ///
    /// # Errors
    /// [`crate::Error::Usage`] when a value is not finite or not positive,
    /// `rtol >= 1` or `h_max <= h_min`.
    pub fn validate(&self) -> crate::Result<()> {
        let ok = self.rtol > 0.0
            && self.rtol < 1.0
            && self.atol > 0.0
            && self.atol.is_finite()
            && self.h_min > 0.0
            && self.h_max > self.h_min
            && self.h_max.is_finite()
            && self.max_steps > 0
            && self.jacobian_every > 0;
        if ok {
            Ok(())
        } else {
            Err(crate::Error::Usage(format!(
                "invalid integrator settings {self:?}"
            )))
        }
    }
}

/// Statistics of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations (those of finite-difference Jacobians
    /// included).
    pub evaluations: usize,
    /// Jacobian evaluations.
    pub jacobians: usize,
    /// LU or Cholesky factorisations of the iteration matrix `I - g h W`.
    pub factorisations: usize,
}

/// Why an integration stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// The step fell below `h_min`.
    StepFloor,
    /// The right-hand side or the state became non-finite.
    NonFinite,
    /// The step budget ran out.
    MaxSteps,
    /// An explicit method found the problem stiff.
    Stiff,
    /// The output callback asked to stop (a wall-time limit, say).
    Stopped,
}

impl FailureKind {
    /// The project's wording (used in exit-4 messages).
    pub fn describe(self) -> &'static str {
        match self {
            FailureKind::StepFloor => "the step size fell below its floor",
            FailureKind::NonFinite => "the state became non-finite",
            FailureKind::MaxSteps => "the step budget ran out",
            FailureKind::Stiff => {
                "the explicit integrator found the problem stiff (use an implicit one)"
            }
            FailureKind::Stopped => "the run was stopped",
        }
    }
}

/// An integration that stopped early: why, where, and the state there.
#[derive(Debug, Clone)]
pub struct Failure {
    /// Why.
    pub kind: FailureKind,
    /// s, the time reached.
    pub t: f64,
    /// The state at `t` (empty when unavailable).
    pub y: Vec<f64>,
    /// Statistics up to the failure.
    pub stats: Stats,
}

impl Failure {
    /// The project's error (exit 4) naming the time and the state; `names`
    /// labels the state components.
    pub fn to_error(&self, names: &dyn Fn(usize) -> String) -> crate::Error {
        let y = (!self.y.is_empty()).then_some(self.y.as_slice());
        super::numerical_failure(self.kind.describe(), self.t, y, names)
    }
}

/// The integration methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Explicit Runge–Kutta 8(5,3) of Dormand & Prince (Hairer's DOP853).
    Dop853,
    /// Two-stage Rosenbrock–W method ROS2 (order 2).
    Ros2,
    /// Four-stage Rosenbrock–W method ROS34PW2 (order 3).
    Ros34pw2,
}

impl Method {
    /// Lower-case name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Dop853 => "dop853",
            Method::Ros2 => "ros2",
            Method::Ros34pw2 => "ros34pw2",
        }
    }
}

/// A first-order system `y' = f(t, y)`.
pub trait OdeSystem {
    /// `dy = f(t, y)`.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]);

    /// The Jacobian `df/dy` at `(t, y)` (with `f0 = f(t, y)`) into `jac`,
    /// returning the right-hand-side evaluations it cost; `None` (the
    /// default) lets the integrator difference it column by column.
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _f0: &[f64],
        _jac: &mut DMatrix<f64>,
    ) -> Option<usize> {
        None
    }

    /// `Some(nd)` when the system is mechanical in first-order form:
    /// `y = (z, z', x)` with `nd` coordinates `z`, the first `nd`
    /// components of `f` equal to `z'` exactly, and `x` any further states
    /// (`2 nd <= n`). The Rosenbrock–W methods then keep only the Jacobian
    /// rows below the first `nd` and solve an `(n - nd)`-square iteration
    /// matrix (the same method to round-off). `None` (the default): a
    /// general system.
    fn second_order(&self) -> Option<usize> {
        None
    }
}

/// An [`OdeSystem`] from a closure `f(t, y, dy)`.
pub struct FnSystem<F>(pub F);

impl<F: FnMut(f64, &[f64], &mut [f64])> OdeSystem for FnSystem<F> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.0)(t, y, dy)
    }
}

/// The span of an integration: from `t0` to `t1` with output at `t0` and
/// every `dt_out` after it (and at `t1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// s.
    pub t0: f64,
    /// s.
    pub t1: f64,
    /// s.
    pub dt_out: f64,
}

/// Receives the state at the output times; returning `false` stops the run
/// ([`FailureKind::Stopped`]).
pub type Output<'a> = dyn FnMut(f64, &[f64]) -> bool + 'a;

/// One integration method with its settings.
pub trait Integrator {
    /// Which method.
    fn method(&self) -> Method;

    /// Its settings.
    fn settings(&self) -> &IntegratorSettings;

    /// Integrate `sys` over `span` from `y0`, calling `out` at the output
    /// times. `scale[k]` is a typical magnitude of component `k` (absolute
    /// errors are measured on `y / scale`; empty for all ones).
    ///
    /// # Errors
    /// A [`Failure`] naming the kind, the time reached and the state there.
    fn integrate(
        &mut self,
        sys: &mut dyn OdeSystem,
        span: Span,
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure>;

    /// Integrate `sys` from `times[0]` to its last entry with output at
    /// every one of the (increasing, not necessarily evenly spaced)
    /// `times`; otherwise as [`Self::integrate`]. The default runs
    /// [`Self::integrate`] interval by interval (each output a restart);
    /// [`super::rosenbrock::RosenbrockW`] steps through all of them in one
    /// run, every output time a step end unless its dense output applies.
    ///
    /// # Errors
    /// A [`Failure`] naming the kind, the time reached and the state there.
    fn integrate_at(
        &mut self,
        sys: &mut dyn OdeSystem,
        times: &[f64],
        y0: &[f64],
        scale: &[f64],
        out: &mut Output<'_>,
    ) -> Result<Stats, Failure> {
        let mut total = Stats::default();
        let mut y = y0.to_vec();
        if times.len() < 2 {
            if let Some(&t) = times.first()
                && !out(t, &y)
            {
                return Err(Failure {
                    kind: FailureKind::Stopped,
                    t,
                    y,
                    stats: total,
                });
            }
            return Ok(total);
        }
        for (i, w) in times.windows(2).enumerate() {
            let span = Span {
                t0: w[0],
                t1: w[1],
                dt_out: w[1] - w[0],
            };
            let y_start = y.clone();
            let mut piece = |t: f64, yo: &[f64]| {
                y.copy_from_slice(yo);
                // the start of every interval after the first was the end of the one before
                (t == w[0] && i > 0) || out(t, yo)
            };
            let st = self
                .integrate(sys, span, &y_start, scale, &mut piece)
                .map_err(|mut f| {
                    f.stats = add(total, f.stats);
                    f
                })?;
            total = add(total, st);
        }
        Ok(total)
    }
}

fn add(a: Stats, b: Stats) -> Stats {
    Stats {
        steps: a.steps + b.steps,
        rejected: a.rejected + b.rejected,
        evaluations: a.evaluations + b.evaluations,
        jacobians: a.jacobians + b.jacobians,
        factorisations: a.factorisations + b.factorisations,
    }
}

/// The integrator for `method` with `settings`.
pub fn integrator(method: Method, settings: IntegratorSettings) -> Box<dyn Integrator> {
    match method {
        Method::Dop853 => Box::new(super::dop853::Dop853::new(settings)),
        Method::Ros2 => Box::new(super::rosenbrock::RosenbrockW::ros2(settings)),
        Method::Ros34pw2 => Box::new(super::rosenbrock::RosenbrockW::ros34pw2(settings)),
    }
}
