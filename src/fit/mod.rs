//! Calibration of a boom file from measured runs (interface.md `fit`):
//! weighted least squares of simulated against measured signals over chosen
//! parameters ([`params`]), solved by a bounded Levenberg-Marquardt on
//! argmin ([`solver`]) with finite-difference derivatives of the simulation
//! evaluated in parallel.
//!
//! Residual of signal `s` at row `k`: `(x_sim,s(t_k) - x_meas,s(t_k)) /
//! sigma_s`, `sigma_s` its noise level (given with `--noise`, else estimated
//! from the log, [`log::estimate_noise`]); a frequency log adds `(f_model -
//! f_meas) / sigma_f` per pose and mode, `f_model` the hydraulic natural
//! frequencies (joints held by their oil columns, model.md 5c). Cost
//! `c = sum r^2 / 2`.
//!
//! Standard errors from the Gauss-Newton Hessian at the optimum:
//! `Cov(theta) = s^2 (J^T J)^-1`, `s^2 = 2 c / (m - p)` (m residuals, p
//! parameters), mapped to the reported values by the delta method. A
//! direction `v` of `J^T J` with eigenvalue `lambda` is not determined by
//! the data when `lambda < 1e-10 lambda_max` or its standard error
//! `s / sqrt(lambda)` exceeds 1 (the parameters uncertain by a factor `e`
//! along it): the fit then ends `ill_conditioned` naming `v`'s parameters.
//! The start pose of a replay is measured too (the mean of the leading rows
//! at rest); its error shifts the whole open-loop run, and its share of the
//! covariance is added (`start_pose_covariance`).

pub mod log;
pub mod output;
pub mod params;
pub mod replay;
pub mod solver;
pub mod synth;

use std::collections::BTreeMap;
use std::time::Instant;

use argmin::core::{Error as ArgminError, Executor, Operator, State, TerminationReason};
use nalgebra::DMatrix;

use crate::config::BoomSpec;
use crate::model::Model;
use crate::{Error, Result};
use log::{Run, SignalKind};
use params::Param;
use replay::Stepping;
use solver::{LevenbergMarquardt, fd_jacobian, half_sq};

/// Relative eigenvalue below which a direction of `J^T J` counts as
/// undetermined whatever the noise.
pub const RANK_TOLERANCE: f64 = 1e-10;
/// Standard error (in `theta`, a log factor) above which a direction is
/// undetermined.
pub const MAX_DIRECTION_ERROR: f64 = 1.0;
/// A parameter takes part in an undetermined direction `v` (is named, and
/// gets no standard error) when `|v_i| >= NAME_THRESHOLD max |v|`.
pub const NAME_THRESHOLD: f64 = 0.01;
/// Noise level of a measured frequency when not given: 0.5 % of it.
pub const FREQUENCY_NOISE_FRACTION: f64 = 0.005;

/// Default integrator tolerance of the fit's simulations (adaptive ROS2).
/// The integration error `d` of the weighted residuals shifts the fitted
/// `theta` by `(J^T J)^-1 J^T d`, at most `||d||` standard errors, and with
/// thousands of rows `||d||` is far from small: the file's default 1e-4
/// leaves a fitted bulk modulus 12 standard errors off on the two-arm
/// boom's 6 s runs; at 3e-6 the shift [`integration_shift`] reports at the
/// optimum stays under 0.1 standard errors on the default boom's 30 s run,
/// at about 60 % of the cost of 1e-6.
pub const FIT_RTOL: f64 = 3e-6;

/// Largest fixed step (s) of `--step`: the coupled run's `h_max`.
pub const STEP_MAX: f64 = 0.01;

/// Fit settings.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Most solver iterations (default 50).
    pub max_iterations: u64,
    /// How the simulations are integrated (default adaptive at
    /// [`FIT_RTOL`]).
    pub stepping: Stepping,
    /// Given noise levels by group (`alpha` rad, `stroke` m, `p` bar,
    /// `tip` m, `f` Hz); the others are estimated.
    pub noise: BTreeMap<String, f64>,
    /// Forward-difference step in `theta` (default 1e-3).
    pub fd_step: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            stepping: Stepping::Adaptive(FIT_RTOL),
            noise: BTreeMap::new(),
            fd_step: 1e-3,
        }
    }
}

/// Simulated counterpart of one run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutput {
    /// One vector per signal of the run, at its rows.
    Time(Vec<Vec<f64>>),
    /// Model frequencies (Hz) per pose: first two.
    Freq(Vec<[f64; 2]>),
}

/// Noise level used for one signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    /// Standard deviation in the signal's unit.
    pub sigma: f64,
    /// Given with `--noise` (else estimated).
    pub given: bool,
}

/// Simulate every run with the boom `spec`, integrated as `stepping` says.
pub fn simulate_runs(spec: &BoomSpec, runs: &[Run], stepping: Stepping) -> Result<Vec<RunOutput>> {
    let model = Model::new(spec)?;
    let act = crate::control::Actuators::from_spec(spec)?;
    let settings = crate::sim::coupled::SimSettings::from_spec(spec);
    runs.iter()
        .map(|run| match run {
            Run::Time(r) => {
                let sim = replay::simulate_run(spec, &model, r, stepping)?;
                Ok(RunOutput::Time(replay::simulated_signals(&model, r, &sim)))
            }
            Run::Freq(r) => r
                .poses
                .iter()
                .map(|pose| {
                    let rep = crate::report::pose::analyse(&model, &act, &settings, pose)?;
                    let f = if rep.frequencies_hz.hydraulic.is_empty() {
                        rep.frequencies_hz.locked
                    } else {
                        rep.frequencies_hz.hydraulic
                    };
                    Ok([
                        f.first().copied().unwrap_or(f64::NAN),
                        f.get(1).copied().unwrap_or(f64::NAN),
                    ])
                })
                .collect::<Result<Vec<_>>>()
                .map(RunOutput::Freq),
        })
        .collect()
}

/// Noise levels of every signal of every run (time runs: per signal; a
/// frequency run: per row and mode).
pub fn noise_levels(runs: &[Run], given: &BTreeMap<String, f64>) -> Vec<Vec<Noise>> {
    runs.iter()
        .map(|run| match run {
            Run::Time(r) => r
                .signals
                .iter()
                .map(|s| match given.get(s.kind.group()) {
                    Some(&g) => Noise {
                        sigma: g,
                        given: true,
                    },
                    None => Noise {
                        sigma: log::estimate_noise(&s.values, s.kind.noise_floor()),
                        given: false,
                    },
                })
                .collect(),
            Run::Freq(r) => {
                r.f.iter()
                    .flat_map(|f| f.iter().flatten())
                    .map(|&f| match given.get("f") {
                        Some(&g) => Noise {
                            sigma: g,
                            given: true,
                        },
                        None => Noise {
                            sigma: FREQUENCY_NOISE_FRACTION * f,
                            given: false,
                        },
                    })
                    .collect()
            }
        })
        .collect()
}

/// Weighted residuals of simulated against measured.
pub fn residuals(runs: &[Run], sim: &[RunOutput], noise: &[Vec<Noise>]) -> Vec<f64> {
    let mut r = Vec::new();
    for ((run, out), nz) in runs.iter().zip(sim).zip(noise) {
        match (run, out) {
            (Run::Time(run), RunOutput::Time(v)) => {
                for ((s, v), n) in run.signals.iter().zip(v).zip(nz) {
                    r.extend(s.values.iter().zip(v).map(|(m, x)| (x - m) / n.sigma));
                }
            }
            (Run::Freq(run), RunOutput::Freq(v)) => {
                let mut k = 0;
                for (f, fm) in run.f.iter().zip(v) {
                    for (j, m) in f.iter().enumerate() {
                        if let Some(m) = m {
                            r.push((fm[j] - m) / nz[k].sigma);
                            k += 1;
                        }
                    }
                }
            }
            _ => {}
        }
    }
    r
}

/// The least-squares problem handed to argmin: `theta -> r(theta)`.
pub struct FitProblem<'a> {
    /// The boom file as read.
    pub base: &'a BoomSpec,
    /// Fitted parameters.
    pub params: &'a [Param],
    /// Measured runs.
    pub runs: &'a [Run],
    /// Noise per run and signal.
    pub noise: &'a [Vec<Noise>],
    /// How the runs are integrated.
    pub stepping: Stepping,
    /// Residual count (a failed simulation gives this many NaN).
    pub m: usize,
}

impl FitProblem<'_> {
    /// Simulated runs at `theta`.
    pub fn simulate(&self, theta: &[f64]) -> Result<Vec<RunOutput>> {
        simulate_runs(
            &params::apply(self.base, self.params, theta),
            self.runs,
            self.stepping,
        )
    }
}

impl Operator for FitProblem<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    fn apply(&self, theta: &Vec<f64>) -> std::result::Result<Vec<f64>, ArgminError> {
        Ok(match self.simulate(theta) {
            Ok(sim) => residuals(self.runs, &sim, self.noise),
            // a trial point where the model fails is a rejected step
            Err(_) => vec![f64::NAN; self.m],
        })
    }
}

/// How the fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Converged, every parameter determined.
    Converged,
    /// Stopped at the iteration limit.
    MaxIterations,
    /// Some parameter combinations are not determined by the data.
    IllConditioned,
}

impl Status {
    /// Name in fit.json.
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "max_iterations",
            Status::IllConditioned => "ill_conditioned",
        }
    }
}

/// Result of a fit.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// The fitted parameters.
    pub params: Vec<Param>,
    /// `theta` at the start (0: the file's values) and at the end.
    pub theta0: Vec<f64>,
    /// Fitted `theta`.
    pub theta: Vec<f64>,
    /// Standard error of `theta` (`None` on an undetermined direction).
    pub se_theta: Vec<Option<f64>>,
    /// Correlation matrix of the parameters.
    pub correlations: DMatrix<f64>,
    /// Cost `sum r^2 / 2` before and after.
    pub cost_before: f64,
    /// Cost after.
    pub cost_after: f64,
    /// `s^2 = 2 c / (m - p)`.
    pub residual_variance: f64,
    /// Residual count.
    pub m: usize,
    /// Noise used per run and signal.
    pub noise: Vec<Vec<Noise>>,
    /// Simulated runs before and after.
    pub before: Vec<RunOutput>,
    /// After.
    pub after: Vec<RunOutput>,
    /// How it ended.
    pub status: Status,
    /// Undetermined parameter combinations (`ei.1 - 0.98 ei.2`).
    pub undetermined: Vec<String>,
    /// Solver iterations.
    pub iterations: u64,
    /// Simulations of the whole set of runs.
    pub simulations: u64,
    /// How the runs were integrated.
    pub stepping: Stepping,
    /// [`integration_shift`]: the largest parameter shift, in standard
    /// errors, from integrating more finely ([`Stepping::refined`]) at the
    /// optimum.
    pub step_shift: Option<f64>,
    /// s.
    pub wall_time_s: f64,
}

impl FitOutcome {
    /// Reported value of parameter `k` (see [`Param::value`]).
    pub fn value(&self, base: &BoomSpec, k: usize) -> f64 {
        self.params[k].value(base, self.theta[k])
    }

    /// Its standard error (delta method), `None` where undetermined.
    pub fn std_error(&self, base: &BoomSpec, k: usize) -> Option<f64> {
        self.se_theta[k].map(|s| s * self.params[k].value_slope(base, self.theta[k]).abs())
    }

    /// The calibrated boom.
    pub fn calibrated(&self, base: &BoomSpec) -> BoomSpec {
        params::apply(base, &self.params, &self.theta)
    }
}

fn argmin_err(e: ArgminError) -> Error {
    match e.downcast::<Error>() {
        Ok(e) => e,
        Err(e) => Error::Numerical(format!("fit: {e}")),
    }
}

/// Fit `params` of `base` to `runs`.
///
/// # Errors
/// The errors of the simulation at the file's values (the runs must replay
/// with the boom as given); [`Error::Numerical`] when the derivatives cannot
/// be formed.
pub fn fit(base: &BoomSpec, params: &[Param], runs: &[Run], o: &FitOptions) -> Result<FitOutcome> {
    let start = Instant::now();
    let noise = noise_levels(runs, &o.noise);
    let theta0 = vec![0.0; params.len()];
    let stepping = o.stepping;
    let before = simulate_runs(&params::apply(base, params, &theta0), runs, stepping)?;
    let r0 = residuals(runs, &before, &noise);
    let m = r0.len();
    if m == 0 {
        return Err(Error::Usage(
            "the runs hold no measured signal to fit (alpha_i, stroke_i, p_a_i, p_b_i, tip_x, \
             tip_y, or f1/f2)"
                .into(),
        ));
    }
    let cost_before = half_sq(&r0);
    let problem = FitProblem {
        base,
        params,
        runs,
        noise: &noise,
        stepping,
        m,
    };
    let bounds: Vec<(f64, f64)> = params.iter().map(Param::bounds).collect();
    let mut solver = LevenbergMarquardt::new(bounds.clone());
    solver.fd_step = o.fd_step;
    let res = Executor::new(problem, solver)
        .configure(|s| s.param(theta0.clone()).max_iters(o.max_iterations))
        .run()
        .map_err(argmin_err)?;
    let state = res.state();
    let theta = state
        .get_best_param()
        .cloned()
        .unwrap_or_else(|| theta0.clone());
    let iterations = state.get_iter();
    let simulations = res
        .problem()
        .counts
        .values()
        .copied()
        .sum::<u64>()
        .saturating_add(1);
    let reason = state.get_termination_reason().cloned();
    let problem =
        res.problem.problem.as_ref().ok_or_else(|| {
            Error::Numerical("fit: the solver did not hand the problem back".into())
        })?;
    let after = problem.simulate(&theta)?;
    let r = residuals(runs, &after, &noise);
    let cost_after = half_sq(&r);
    // at the optimum, in parallel: the Gauss-Newton Hessian's Jacobian, the
    // start poses' columns, and the runs integrated more finely
    let fine = FitProblem {
        stepping: stepping.refined(base.simulation.rtol),
        ..*problem
    };
    let (j, (ja, check)) = rayon::join(
        || {
            fd_jacobian(&theta, &r, o.fd_step, &bounds, |pts| {
                use rayon::prelude::*;
                pts.par_iter()
                    .map(|p| problem.apply(p))
                    .collect::<std::result::Result<Vec<_>, _>>()
            })
        },
        || {
            rayon::join(
                || start_pose_columns(problem, &theta, &r),
                || {
                    fine.simulate(&theta).ok().map(|sim| {
                        residuals(runs, &sim, &noise)
                            .iter()
                            .zip(&r)
                            .map(|(a, b)| a - b)
                            .collect::<Vec<f64>>()
                    })
                },
            )
        },
    );
    let j = j.map_err(argmin_err)?;
    let start_cov = ja?.map(|(ja, var)| (j.transpose() * ja, var));
    let p = params.len();
    let s2 = if m > p {
        2.0 * cost_after / (m - p) as f64
    } else {
        1.0
    };
    let (se_theta, correlations, undetermined) =
        covariance(&(j.transpose() * &j), s2, params, start_cov.as_ref());
    let step_shift = check.and_then(|d| integration_shift(&j, &d, &se_theta));
    let start_sims = start_cov.as_ref().map_or(0, |c| c.1.len() as u64);
    let status = if !undetermined.is_empty() {
        Status::IllConditioned
    } else if reason == Some(TerminationReason::SolverConverged) {
        Status::Converged
    } else {
        Status::MaxIterations
    };
    Ok(FitOutcome {
        params: params.to_vec(),
        theta0,
        theta,
        se_theta,
        correlations,
        cost_before,
        cost_after,
        residual_variance: s2,
        m,
        noise,
        before,
        after,
        status,
        undetermined,
        iterations,
        simulations: simulations + p as u64 + 2 + start_sims,
        stepping,
        step_shift,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// The largest shift of a fitted parameter, in its standard errors, that
/// integrating more finely would make: `(J^T J)^+ J^T d`, `d = r_fine -
/// r` the change of the weighted residuals at the optimum when the runs are
/// simulated [`Stepping::refined`]. `None` when no parameter has a
/// standard error.
pub fn integration_shift(j: &DMatrix<f64>, d: &[f64], se: &[Option<f64>]) -> Option<f64> {
    let jtj = j.transpose() * j;
    let g = j.transpose() * nalgebra::DVector::from_column_slice(d);
    let eps = 1e-12 * jtj.norm();
    let inv = jtj.pseudo_inverse(eps).ok()?;
    let shift = inv * g;
    se.iter()
        .zip(shift.iter())
        .filter_map(|(s, v)| s.map(|s| (v / s).abs()))
        .reduce(f64::max)
}

/// The start poses' share of the parameters' covariance, as `(J_a,
/// Sigma_a)` (the factor `J^T J_a` is formed by the caller): the start pose
/// of each replayed run is measured (the mean of its leading rows at rest,
/// with variance `sigma_alpha^2 / rows`), and an error in it shifts the
/// whole open-loop replay; `J_a = dr/dalpha_0` by forward differences (1e-5
/// rad), one replay per joint and run, in parallel. `None` without
/// replayed runs.
fn start_pose_columns(
    problem: &FitProblem<'_>,
    theta: &[f64],
    r: &[f64],
) -> Result<Option<(DMatrix<f64>, Vec<f64>)>> {
    use rayon::prelude::*;
    const H: f64 = 1e-5;
    let mut shifts: Vec<(usize, usize, f64)> = Vec::new();
    for (k, run) in problem.runs.iter().enumerate() {
        // a closed-loop run starts at its plan's first pose, not a measured one
        if let Run::Time(t) = run
            && t.plan.is_none()
        {
            for i in 0..t.alpha0.len() {
                let var = t
                    .signals
                    .iter()
                    .position(|s| s.kind == SignalKind::Alpha && s.joint == Some(i))
                    .map(|q| problem.noise[k][q].sigma.powi(2) / t.start_rows.max(1) as f64)
                    .unwrap_or(0.0);
                shifts.push((k, i, var));
            }
        }
    }
    if shifts.is_empty() {
        return Ok(None);
    }
    let spec = params::apply(problem.base, problem.params, theta);
    let cols: Vec<Vec<f64>> = shifts
        .par_iter()
        .map(|&(k, i, _)| {
            let mut runs = problem.runs.to_vec();
            if let Run::Time(t) = &mut runs[k] {
                t.alpha0[i] += H;
            }
            let sim = simulate_runs(&spec, &runs, problem.stepping)?;
            let rk = residuals(&runs, &sim, problem.noise);
            Ok(rk.iter().zip(r).map(|(a, b)| (a - b) / H).collect())
        })
        .collect::<Result<_>>()?;
    let ja = DMatrix::from_fn(r.len(), shifts.len(), |row, c| cols[c][row]);
    Ok(Some((ja, shifts.iter().map(|s| s.2).collect())))
}

/// Standard errors, correlations and undetermined directions from the
/// Gauss-Newton Hessian `a = J^T J` and residual variance `s2` (module doc);
/// `start = (J^T J_a, Sigma_a)` adds the start poses' share
/// `A^+ J^T J_a Sigma_a J_a^T J A^+`.
pub fn covariance(
    a: &DMatrix<f64>,
    s2: f64,
    params: &[Param],
    start: Option<&(DMatrix<f64>, Vec<f64>)>,
) -> (Vec<Option<f64>>, DMatrix<f64>, Vec<String>) {
    let p = a.nrows();
    let eig = a.clone().symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut cov = DMatrix::zeros(p, p);
    let mut pinv = DMatrix::<f64>::zeros(p, p);
    let mut undetermined = Vec::new();
    let mut loose = vec![false; p];
    for k in 0..p {
        let l = eig.eigenvalues[k];
        let v = eig.eigenvectors.column(k);
        let bad = l.is_nan() || l <= RANK_TOLERANCE * lmax || (s2 / l).sqrt() > MAX_DIRECTION_ERROR;
        if bad {
            let vmax = v.amax();
            let mut terms = Vec::new();
            let lead = v.iter().copied().find(|x| x.abs() == vmax).unwrap_or(1.0);
            for i in 0..p {
                let c = v[i] / lead;
                if c.abs() >= NAME_THRESHOLD {
                    loose[i] = true;
                    terms.push((i, c));
                }
            }
            let mut text = String::new();
            for (n, (i, c)) in terms.iter().enumerate() {
                let name = &params[*i].name;
                let mag = c.abs();
                let sign = if *c < 0.0 { "-" } else { "+" };
                let coef = if (mag - 1.0).abs() < 5e-3 {
                    String::new()
                } else {
                    format!("{mag:.3} ")
                };
                if n == 0 {
                    text.push_str(&format!("{}{coef}{name}", if *c < 0.0 { "-" } else { "" }));
                } else {
                    text.push_str(&format!(" {sign} {coef}{name}"));
                }
            }
            undetermined.push(text);
        } else {
            cov += (s2 / l) * v * v.transpose();
            pinv += (1.0 / l) * v * v.transpose();
        }
    }
    if let Some((jtja, var)) = start {
        let g = &pinv * jtja;
        let sa = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(var));
        cov += &g * sa * g.transpose();
    }
    let se: Vec<Option<f64>> = (0..p)
        .map(|i| (!loose[i]).then(|| cov[(i, i)].max(0.0).sqrt()))
        .collect();
    let corr = DMatrix::from_fn(p, p, |i, k| {
        let d = (cov[(i, i)] * cov[(k, k)]).sqrt();
        if i == k {
            1.0
        } else if d > 0.0 {
            cov[(i, k)] / d
        } else {
            f64::NAN
        }
    });
    (se, corr, undetermined)
}

/// RMS (in the signal's unit) of simulated minus measured, per run and
/// signal: `(run index, signal name, kind, before, after)`.
pub fn signal_rms(
    runs: &[Run],
    o: &FitOutcome,
) -> Vec<(usize, String, Option<SignalKind>, f64, f64)> {
    let mut out = Vec::new();
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len().max(1) as f64)
            .sqrt()
    };
    for (k, run) in runs.iter().enumerate() {
        match (run, &o.before[k], &o.after[k]) {
            (Run::Time(r), RunOutput::Time(b), RunOutput::Time(a)) => {
                for (i, s) in r.signals.iter().enumerate() {
                    out.push((
                        k,
                        s.name.clone(),
                        Some(s.kind),
                        rms(&s.values, &b[i]),
                        rms(&s.values, &a[i]),
                    ));
                }
            }
            (Run::Freq(r), RunOutput::Freq(b), RunOutput::Freq(a)) => {
                for j in 0..2 {
                    let (mut m, mut vb, mut va) = (Vec::new(), Vec::new(), Vec::new());
                    for (row, f) in r.f.iter().enumerate() {
                        if let Some(f) = f[j] {
                            m.push(f);
                            vb.push(b[row][j]);
                            va.push(a[row][j]);
                        }
                    }
                    if !m.is_empty() {
                        out.push((k, format!("f{}", j + 1), None, rms(&m, &vb), rms(&m, &va)));
                    }
                }
            }
            _ => {}
        }
    }
    out
}
