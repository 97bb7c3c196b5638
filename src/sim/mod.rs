//! Time integration of the boom (model.md section 8).
//!
//! The integrators share one shape ([`integrator`]: settings, statistics,
//! failure, the [`integrator::Integrator`] trait) and their tableaus are
//! data ([`tableau`]):
//!
//! - the coupled hydraulic run ([`coupled`]) on the Rosenbrock–W method
//!   ROS34PW2 with dense output ([`rosenbrock::RosenbrockW::with_dense`]):
//!   the oil columns and valve edges are stiff;
//! - the free swing ([`free`]) on ROS34PW2
//!   ([`rosenbrock::RosenbrockW::ros34pw2`]; the stiff high bending modes),
//!   DOP853 ([`dop853`], `ode_solvers`' explicit Runge–Kutta 8(5,3)) as the
//!   tight explicit reference;
//! - the inverse dynamics along a plan ([`inverse`]) on ROS34PW2 with the
//!   structural `W` of the elastic rows, and their quasi-static form for the
//!   time law ([`quasi_static`]).

pub mod coupled;
pub mod dop853;
pub mod free;
pub mod integrator;
pub mod inverse;
pub mod linear;
pub mod quasi_static;
pub mod rosenbrock;
pub mod schur;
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
/// at `t0` and every `dt_out` (and `t1`), within the wall-time limit
/// [`default_max_wall`] (with a progress bar for long spans, [`RunWatch`]).
/// `names` labels the state components in messages.
///
/// # Errors
/// [`crate::Error::Numerical`] (exit 4) naming the reason, the time and the
/// state, or how far the run got when the wall-time limit stopped it.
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
    integrate_observed(
        integrator,
        sys,
        t0,
        t1,
        dt_out,
        y0,
        scale,
        names,
        &mut |_, _| {},
    )
}

/// [`integrate`], calling `observe(t, y)` at each output time as the
/// integrator reaches it (before its next right-hand side): what a caller
/// derives from the output state can use what the system computed there.
///
/// # Errors
/// As [`integrate`].
#[allow(clippy::too_many_arguments)]
pub fn integrate_observed(
    integrator: &mut dyn Integrator,
    sys: &mut dyn integrator::OdeSystem,
    t0: f64,
    t1: f64,
    dt_out: f64,
    y0: &[f64],
    scale: &[f64],
    names: &dyn Fn(usize) -> String,
    observe: &mut dyn FnMut(f64, &[f64]),
) -> crate::Result<Trajectory> {
    integrator.settings().validate()?;
    let mut t = Vec::new();
    let mut y = Vec::new();
    let mut watch = RunWatch::new(t1, default_max_wall());
    let stats = integrator
        .integrate(
            sys,
            integrator::Span { t0, t1, dt_out },
            y0,
            scale,
            &mut |tk, yk| {
                t.push(tk);
                y.push(yk.to_vec());
                observe(tk, yk);
                watch.tick(tk)
            },
        )
        .map_err(|f| match f.kind {
            FailureKind::Stopped => watch.wall_error(),
            _ => f.to_error(names),
        })?;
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

/// s, the default wall-time limit of one simulation (`--max-wall`).
pub const DEFAULT_MAX_WALL_S: f64 = 3600.0;

/// The process-wide default wall-time limit, in bits of an `f64` (set once
/// by the command line's `--max-wall`; [`DEFAULT_MAX_WALL_S`] otherwise).
static MAX_WALL_BITS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Set the default wall-time limit (s) of the simulations that follow.
pub fn set_default_max_wall(seconds: f64) {
    MAX_WALL_BITS.store(seconds.to_bits(), std::sync::atomic::Ordering::Relaxed);
}

/// The default wall-time limit (s): [`set_default_max_wall`]'s, else
/// [`DEFAULT_MAX_WALL_S`].
pub fn default_max_wall() -> f64 {
    match MAX_WALL_BITS.load(std::sync::atomic::Ordering::Relaxed) {
        0 => DEFAULT_MAX_WALL_S,
        b => f64::from_bits(b),
    }
}

/// s of simulated time above which a run shows a progress bar (when stderr
/// is a terminal).
pub const PROGRESS_SPAN_S: f64 = 60.0;

/// Watches a run from the output callback: the wall-time limit and, for a
/// long span on a terminal, a progress bar on stderr (simulated time).
pub struct RunWatch {
    start: std::time::Instant,
    max_wall: f64,
    t_end: f64,
    bar: Option<indicatif::ProgressBar>,
    /// s, simulated time last seen.
    pub t_reached: f64,
}

impl RunWatch {
    /// A run over `[0, t_end]` s allowed `max_wall` s of wall time.
    pub fn new(t_end: f64, max_wall: f64) -> Self {
        use std::io::IsTerminal;
        let bar = (t_end >= PROGRESS_SPAN_S && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new((t_end * 1e3).ceil() as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {msg} simulated, {elapsed} wall (eta {eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Self {
            start: std::time::Instant::now(),
            max_wall,
            t_end,
            bar,
            t_reached: 0.0,
        }
    }

    /// Record simulated time `t`; `false` once the wall-time limit is
    /// passed.
    pub fn tick(&mut self, t: f64) -> bool {
        self.t_reached = t;
        if let Some(b) = &self.bar {
            b.set_position((t * 1e3) as u64);
            b.set_message(format!("{t:.1} / {:.1} s", self.t_end));
        }
        self.start.elapsed().as_secs_f64() <= self.max_wall
    }

    /// The exit-4 error of a run stopped by the wall-time limit, saying how
    /// far it got.
    pub fn wall_error(&self) -> crate::Error {
        crate::Error::Numerical(format!(
            "the wall-time limit of {} s (--max-wall) was reached at t = {:.4} s of {:.4} s \
             simulated ({:.1} %)",
            self.max_wall,
            self.t_reached,
            self.t_end,
            100.0 * self.t_reached / self.t_end.max(f64::MIN_POSITIVE)
        ))
    }
}

impl Drop for RunWatch {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
