//! Time integration of the boom (model.md section 8).
//!
//! The integrators share one shape ([`integrator`]: settings, statistics,
//! failure, the [`integrator::Integrator`] trait) and their tableaus are
//! data ([`tableau`]):
//!
//! - the coupled hydraulic run ([`coupled`]) on the Rosenbrock–W method
//!   ROS2 ([`rosenbrock::Ros2`]): the oil columns and valve edges are stiff;
//! - the free swing ([`free`]) on DOP853 ([`dop853`], `ode_solvers`' explicit
//!   Runge–Kutta 8(5,3));
//! - the inverse dynamics along a plan ([`inverse`]) on ROS34PW2 with the
//!   structural `W` of the elastic rows, and their quasi-static form for the
//!   time law ([`quasi_static`]).

pub mod coupled;
pub mod dop853;
pub mod free;
pub mod integrator;
pub mod inverse;
pub mod quasi_static;
pub mod rosenbrock;
pub mod tableau;
pub mod trajectory;

pub use integrator::{Failure, FailureKind, Integrator, IntegratorSettings, Method, Stats};

/// Outcome of an integration with output at fixed times.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// s, output times.
    pub t: Vec<f64>,
    /// States at the output times.
    pub y: Vec<Vec<f64>>,
    /// Which method.
    pub method: Method,
    /// Its settings.
    pub settings: IntegratorSettings,
    /// Integration statistics.
    pub stats: Stats,
}

/// Integrate `sys` from `t0` to `t1` with `integrator`, keeping the state
/// at `t0` and every `dt_out` (and `t1`). `names` labels the state
/// components in messages.
///
/// # Errors
/// [`crate::Error::Numerical`] (exit 4) naming the reason, the time and the
/// state.
#[allow(clippy::too_many_arguments)]
pub fn integrate(
    integrator: &mut dyn Integrator,
    sys: &mut dyn integrator::OdeSystem,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    scale: &[f64],
    names: &dyn Fn(usize) -> String,
) -> crate::Result<Trajectory> {
    integrator.settings().validate()?;
    let mut t = Vec::new();
    let mut y = Vec::new();
    let stats = integrator
        .integrate(
            sys,
            integrator::Span { t0, t1, dt_out },
            y0,
            scale,
            &mut |tk, yk| {
                t.push(tk);
                y.push(yk.to_vec());
                true
            },
        )
        .map_err(|f| f.to_error(names))?;
    Ok(Trajectory {
        t,
        y,
        method: integrator.method(),
        settings: *integrator.settings(),
        stats,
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
