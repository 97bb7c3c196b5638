//! The time-law profiles: `optimal`, `fixed`, `given`, `shaped`
//! (interface.md `--profile`), each checked against every constraint
//! before it is returned.

use std::borrow::Cow;

use super::check::{
    ConstraintUse, LimitUse, VIOLATION_TOLERANCE, Violation, evaluate, excesses,
    interval_speed_use, validate_law,
};
use super::constraints::Constraints;
use super::law::TimeLaw;
use super::shaper::{RESIDUAL_TARGET, Shaper};
use super::spline::{CubicSpline, EndCondition};
use super::toppra::{self, Failure};
use crate::Error;

/// Which profile produced a law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileKind {
    /// Time-optimal (TOPP-RA).
    Optimal,
    /// Minimum-jerk law of a given duration.
    Fixed,
    /// Timing given per path sample.
    Given,
    /// Optimal law convolved with a robust input shaper.
    Shaped,
}

/// How a profile succeeded. Serialises as its `Debug` text
/// (`"Converged"`, `"OverBudget { ratio: 1.2 }"`), report.json's
/// `timing.status`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// A law meeting every constraint.
    Converged,
    /// `shaped` only: a law meeting every constraint, but longer than
    /// `(1 + budget)` times the optimal one; `ratio = T_shaped / T_optimal`.
    OverBudget {
        /// `T_shaped / T_optimal`.
        ratio: f64,
    },
}

impl serde::Serialize for Status {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{self:?}"))
    }
}

/// Why a profile produced no law.
#[derive(Debug, Clone, PartialEq)]
pub enum FailureReason {
    /// No admissible speed at grid point `index` (`s` in m); `constraint`
    /// names the limit(s) responsible.
    Infeasible {
        /// Grid index.
        index: usize,
        /// m, path parameter there.
        s: f64,
        /// Name(s) of the constraint(s).
        constraint: String,
    },
    /// The law breaks a constraint (fixed / given timing).
    Violated(Violation),
    /// Bad input (duration, times, frequencies...).
    Invalid(String),
    /// A numerical failure.
    Numerical(String),
}

/// Options of the `shaped` profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedOptions {
    /// Modal damping ratio the shaper is designed for (model.md 4, default
    /// [`crate::config::defaults::DAMPING_RATIO`], the boom file's).
    pub damping_ratio: f64,
    /// Relative frequency error the shaper must tolerate (default 0.2: a
    /// real boom's bending frequencies differ from the model's by that
    /// much with the hose full or empty and the box sections' stiffness).
    pub robustness: f64,
    /// Allowed extra time over the optimal law (default 0.15 = 15 %).
    pub budget: f64,
    /// Modes of the linearised closed loop at the end pose (`pose`'s
    /// `closed_loop`, [`crate::sim::linear`]) on the nominal boom and on
    /// the booms of the stated uncertainty; when given, the shaper is scored
    /// on these instead of the joints-held modes at `damping_ratio`
    /// (see [`shaped`]).
    pub closed_loop: Option<ClosedLoopPoles>,
}

/// Most closed-loop modes [`ClosedLoopPoles`] holds.
pub const MAX_CLOSED_LOOP_POLES: usize = 8;

/// Relative frequency band `+-` about each closed-loop mode over which a
/// shaper is scored: what the linearisation about the end pose leaves out
/// (the modes drift over the final deceleration, which ends in the
/// shaper's span before the stop).
pub const CLOSED_LOOP_BAND: f64 = 0.05;

/// Worst residual ratio a shaper should reach on the nominal boom's
/// closed-loop modes and on the lightly damped ones of the booms at the
/// ends of the stated uncertainty (`closed_loop_score`): 0.2. The
/// simulated ringing falls much further than the linear ratio on these
/// modes (the slab's EI3 at a ratio of 0.19 rings 21x below `optimal`,
/// the column's 16x, the wall's 16x); held at 0.1 the shortest candidate
/// took 17.7 / 18.7 % of the optimal time on the slab and the column,
/// against the 15 % budget, for 36x / 51x.
pub const NOMINAL_TARGET: f64 = 0.2;

/// Worst residual ratio a shaper should reach on the well-damped
/// closed-loop modes of the booms at the ends of the stated uncertainty
/// (first frequency 20 % off): 0.3, as the targets ask half the nominal
/// cut there (fivefold against tenfold).
pub const OFF_NOMINAL_TARGET: f64 = 0.3;

/// Damping ratio below which an off-nominal closed-loop mode is held at
/// [`NOMINAL_TARGET`] all the same: 0.3. Measured with the ramped stop at
/// `EI` x 0.64, `shaped` over the ramped `optimal` ringing against the
/// chosen shaper's worst linear ratio on the softer boom's first
/// closed-loop mode: slab (`zeta` 0.52) 0.15 against 0.21, column (0.47)
/// 0.17 against 0.23, 28 m (0.46) 0.06 against 0.18, but the wall (0.26)
/// 0.34 against 0.23: there the simulated ringing does not fall further
/// than the linear ratio. At 0.2 the wall's 0.26 mode was scored against
/// [`OFF_NOMINAL_TARGET`], its EI3 at 1.040 Hz left 0.23 on it (its band
/// did not cover 0.8 of the first frequency) and rang 7.6 mm, 2.9x below
/// `optimal` against the fivefold target; held at 0.2 it takes the EI3 at
/// 0.850 Hz (0.13 there): 4.4 mm, 5.1x, for 17.7 % over the optimal time
/// against 14.2 % (`OverBudget`). The ringing there follows that ratio
/// (EI3 at 1.160 / 1.040 / 0.959 / 0.850 Hz: 0.29 / 0.23 / 0.19 / 0.13,
/// 9.4 / 7.6 / 6.3 / 4.4 mm; the first and third picked from 36
/// closed-loop design frequencies instead of [`CLOSED_LOOP_FREQUENCIES`]).
/// Every off-nominal mode at 0.2 did the same on the wall and moved the
/// slab and the column to an EI at 0.51 / 0.68 Hz whose first impulse
/// (0.45) raised their tip RMS error from 11.7 / 10.7 to 15.8 / 18.7 mm.
pub const LIGHTLY_DAMPED: f64 = 0.3;

/// Score of `sh` on the closed-loop `poles`: the worst
/// [`Shaper::worst_residual`] over `+-CLOSED_LOOP_BAND` of each mode, each
/// scaled by `RESIDUAL_TARGET` over its own target ([`NOMINAL_TARGET`],
/// or [`OFF_NOMINAL_TARGET`] for an off-nominal mode damped at
/// [`LIGHTLY_DAMPED`] or more): the score reaches [`RESIDUAL_TARGET`] when
/// every mode reaches its own target.
#[cfg(test)]
fn closed_loop_score(sh: &Shaper, poles: &ClosedLoopPoles) -> f64 {
    closed_loop_score_within(sh, poles, f64::INFINITY).unwrap_or(f64::INFINITY)
}

/// [`closed_loop_score`], or `None` as soon as one mode's scaled residual
/// exceeds `limit` ([`Shaper::worst_residual_within`]): the same value
/// where it is at most `limit`.
fn closed_loop_score_within(sh: &Shaper, poles: &ClosedLoopPoles, limit: f64) -> Option<f64> {
    let band = CLOSED_LOOP_BAND;
    let mut worst = 0.0f64;
    for &(f, z) in poles.nominal() {
        let w =
            sh.worst_residual_within(f, band, z, |r| r * RESIDUAL_TARGET / NOMINAL_TARGET, limit)?;
        worst = worst.max(w);
    }
    for &(f, z) in poles.off_nominal() {
        let own = if z < LIGHTLY_DAMPED {
            NOMINAL_TARGET
        } else {
            OFF_NOMINAL_TARGET
        };
        let w = sh.worst_residual_within(f, band, z, |r| r * RESIDUAL_TARGET / own, limit)?;
        worst = worst.max(w);
    }
    Some(worst)
}

/// Closed-loop modes `(Hz, damping ratio)` a shaper is scored on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopPoles {
    count: usize,
    /// The first `nominal` poles are the nominal boom's, the rest those of
    /// the booms at the ends of the stated uncertainty.
    nominal: usize,
    poles: [(f64, f64); MAX_CLOSED_LOOP_POLES],
}

impl ClosedLoopPoles {
    /// The first [`MAX_CLOSED_LOOP_POLES`] of `poles` (`(Hz, zeta)`);
    /// `None` when there is none or one is not a decaying oscillation
    /// (`f > 0`, `zeta` in `[0, 1)`, finite).
    pub fn new(poles: &[(f64, f64)]) -> Option<Self> {
        let ok = |&(f, z): &(f64, f64)| {
            f.is_finite() && f > 0.0 && z.is_finite() && (0.0..1.0).contains(&z)
        };
        if poles.is_empty() || !poles.iter().all(ok) {
            return None;
        }
        let count = poles.len().min(MAX_CLOSED_LOOP_POLES);
        let mut out = Self {
            count,
            nominal: count,
            poles: [(0.0, 0.0); MAX_CLOSED_LOOP_POLES],
        };
        out.poles[..count].copy_from_slice(&poles[..count]);
        Some(out)
    }

    /// The nominal boom's modes `nominal` followed by those of the booms at
    /// the ends of the stated uncertainty `off` (scored against
    /// [`OFF_NOMINAL_TARGET`] instead of [`RESIDUAL_TARGET`]); checked and
    /// capped as [`ClosedLoopPoles::new`].
    pub fn with_off_nominal(nominal: &[(f64, f64)], off: &[(f64, f64)]) -> Option<Self> {
        let all: Vec<(f64, f64)> = nominal.iter().chain(off).copied().collect();
        let mut out = Self::new(&all)?;
        out.nominal = nominal.len().min(out.count);
        Some(out)
    }

    /// The modes `(Hz, zeta)`.
    pub fn poles(&self) -> &[(f64, f64)] {
        &self.poles[..self.count]
    }

    /// The nominal boom's modes (all of them unless given with
    /// [`ClosedLoopPoles::with_off_nominal`]).
    pub fn nominal(&self) -> &[(f64, f64)] {
        &self.poles[..self.nominal]
    }

    /// The modes of the booms at the ends of the stated uncertainty.
    pub fn off_nominal(&self) -> &[(f64, f64)] {
        &self.poles[self.nominal..self.count]
    }
}

impl Default for ShapedOptions {
    fn default() -> Self {
        Self {
            damping_ratio: crate::config::defaults::DAMPING_RATIO,
            robustness: 0.2,
            budget: 0.15,
            closed_loop: None,
        }
    }
}

impl ShapedOptions {
    /// Check the options: `damping_ratio` and `robustness` finite fractions
    /// in `[0, 1)`, `budget` finite and `>= 0`.
    ///
    /// # Errors
    /// [`crate::Error::Usage`] naming the options when one is out of range.
    pub fn validate(&self) -> crate::Result<()> {
        let ok_frac = |v: f64| v.is_finite() && (0.0..1.0).contains(&v);
        let poles_ok = self.closed_loop.is_none_or(|p| {
            p.poles()
                .iter()
                .all(|&(f, z)| f.is_finite() && f > 0.0 && ok_frac(z))
        });
        if ok_frac(self.damping_ratio)
            && ok_frac(self.robustness)
            && poles_ok
            && self.budget.is_finite()
            && self.budget >= 0.0
        {
            Ok(())
        } else {
            Err(crate::Error::Usage(format!("bad shaping options {self:?}")))
        }
    }
}

/// What a profile did.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// The profile.
    pub profile: ProfileKind,
    /// [`Status::Converged`] or [`Status::OverBudget`].
    pub status: Status,
    /// s, duration of the law.
    pub duration: f64,
    /// s, duration of the time-optimal law, where it was computed.
    pub optimal_duration: Option<f64>,
    /// `duration / optimal_duration`.
    pub ratio_to_optimal: Option<f64>,
    /// Factor by which all limits were tightened so that the continuous law
    /// meets the original ones (1 = none).
    pub tightening: f64,
    /// Number of TOPP-RA solves.
    pub solves: usize,
    /// Use of every constraint by the returned law.
    pub limit_use: LimitUse,
    /// The input shaper of a `shaped` law.
    pub shaper: Option<Shaper>,
    /// Free-text remarks.
    pub notes: Vec<String>,
}

/// A checked law and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// The law.
    pub law: TimeLaw,
    /// What was done.
    pub diagnostics: Diagnostics,
}

/// Why a profile produced no law.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingFailure {
    /// The profile.
    pub profile: ProfileKind,
    /// What went wrong.
    pub reason: FailureReason,
}

/// Result of a profile.
pub type TimingResult<T> = std::result::Result<T, Box<TimingFailure>>;

impl std::fmt::Display for TimingFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = match self.profile {
            ProfileKind::Optimal => "optimal",
            ProfileKind::Fixed => "fixed",
            ProfileKind::Given => "given",
            ProfileKind::Shaped => "shaped",
        };
        match &self.reason {
            FailureReason::Infeasible {
                index,
                s,
                constraint,
            } => write!(
                f,
                "{p} time law: no admissible speed at grid point {index} (s = {s:.3} m): {constraint}"
            ),
            FailureReason::Violated(v) => write!(f, "{p} time law: {v}"),
            FailureReason::Invalid(m) | FailureReason::Numerical(m) => {
                write!(f, "{p} time law: {m}")
            }
        }
    }
}

impl From<Box<TimingFailure>> for Error {
    fn from(f: Box<TimingFailure>) -> Self {
        let msg = f.to_string();
        match f.reason {
            FailureReason::Invalid(_) => Error::input("time law", msg),
            FailureReason::Numerical(_) => Error::Numerical(msg),
            _ => Error::Infeasible(msg),
        }
    }
}

fn fail<T>(profile: ProfileKind, reason: FailureReason) -> TimingResult<T> {
    Err(Box::new(TimingFailure { profile, reason }))
}

/// Most re-solves with tightened limits.
const MAX_SOLVES: usize = 8;

/// Equal constant-`s_ddot` steps of the stop ramp
/// ([`TimeLaw::with_ramped_stop`]): the last one is `1 / (2 STOP_RAMP_STEPS)`
/// of the ramp's start, the step between two `1 / STOP_RAMP_STEPS`.
pub const STOP_RAMP_STEPS: usize = 32;

/// The speed cap (m/s per grid point) that makes a law's last
/// deceleration end by a linear ramp of `s_ddot` to zero
/// ([`Constraints::ramp_stop`], duration `tau`, s): with `a_stop` (m/s^2)
/// the deceleration the law has at the stop without it (its last grid
/// segment's), the jerk bound `j = a_stop / tau` and the ramp ending at rest
/// `tau_e` (s) before the end, `s_ddot = -j tau_e`,
///
/// ```text
/// s_dot = j tau_e^2 / 2,   u = L - s = j tau_e^3 / 6
/// s_dot_cap(u) = (j / 2) (6 u / j)^(2/3)      (u <= u_r = a_stop tau^2 / 6)
/// ```
///
/// (beyond `u_r` the ramp would need more than `a_stop`: no cap). `None`
/// without a ramp or a deceleration at the stop.
pub(crate) fn stop_ramp_cap(c: &Constraints, a_stop: f64) -> Option<Vec<f64>> {
    let tau = c.stop_ramp()?;
    if !(a_stop.is_finite() && a_stop > 0.0) {
        return None;
    }
    let g = c.grid();
    let k = g.len() - 1;
    let j = a_stop / tau;
    let u_r = a_stop * tau * tau / 6.0;
    let end = g[k];
    let cap = g
        .iter()
        .map(|&s| {
            let u = (end - s).max(0.0);
            if u > u_r {
                f64::INFINITY
            } else {
                // s_dot = (j / 2) (6 u / j)^(2/3)
                0.5 * j * (6.0 * u / j).powf(2.0 / 3.0)
            }
        })
        .collect();
    Some(cap)
}
/// Target use after a tightening step (just inside the limit).
const TARGET_USE: f64 = 1.0 - 2e-4;

/// The factor by which to tighten after the violation `v` of the untightened
/// `c`: tightening scales a second-order bound around the holding value `c`
/// ([`Constraints::tightened`]), so the step is measured on the part above
/// it, `TARGET_USE (bound - c) / (value - c)` (first-order: `c = 0`), not on
/// the whole value.
fn excess_step(c: &Constraints, v: &Violation) -> f64 {
    let grid = c.grid();
    let m = c
        .second_order()
        .iter()
        .find(|f| f.name == v.constraint)
        .map_or(0.0, |f| {
            let k = grid.partition_point(|&g| g <= v.s).clamp(1, grid.len() - 1) - 1;
            let w = ((v.s - grid[k]) / (grid[k + 1] - grid[k])).clamp(0.0, 1.0);
            let ck = f.c[k] + w * (f.c[k + 1] - f.c[k]);
            let (lo, hi) = (
                f.lo[k] + w * (f.lo[k + 1] - f.lo[k]),
                f.hi[k] + w * (f.hi[k + 1] - f.hi[k]),
            );
            if lo <= ck && ck <= hi { ck } else { 0.0 }
        });
    let step = TARGET_USE * (v.bound - m) / (v.value - m);
    if step.is_finite() && step > 0.0 && step < 1.0 {
        step
    } else {
        TARGET_USE / v.ratio
    }
}

/// Relative excess of a first-order row inside a grid interval
/// ([`interval_speed_use`]) above which [`solve_checked`] caps the speed at
/// that interval's ends: half the re-check's tolerance, so that the output
/// samples, wherever they fall, stay within it.
const SPEED_CAP_TRIGGER: f64 = 0.5 * VIOLATION_TOLERANCE;

/// TOPP-RA on `c` tightened by `gamma`, re-solved with tighter limits until
/// the continuous law meets the original `c`. Returns the law, the final
/// factor, the number of solves and the limit use.
///
/// Two kinds of excess are answered differently:
/// - a first-order row (a stroke or joint speed, the flow, the tip speed)
///   exceeded inside a grid interval ([`interval_speed_use`], the whole
///   interval, not only the re-check's samples): the row's value is
///   `d(s) sqrt(x(s))` with `x` linear on the interval, so capping `s_dot`
///   at both of its ends to `TARGET_USE / u` of the law's own (`u` the
///   interval's largest use) scales `x` there, hence the value at every
///   point of the interval, by `(TARGET_USE / u)^2`: one re-solve removes
///   it, and the law is slower only about that interval (the caps are the
///   solver's, [`Constraints::cap_speed`]; a capped law is no faster
///   anywhere, so no other interval's use grows);
/// - a second-order row (an acceleration, a force): every limit tightened
///   by [`excess_step`] of the worst such excess.
///
/// With a stop ramp ([`Constraints::ramp_stop`]) each solve is run twice,
/// the second time with the cap of [`stop_ramp_cap`] at the first one's
/// deceleration at the stop, and the law's end is the cap's ramp
/// ([`TimeLaw::with_ramped_stop`]).
fn solve_checked(
    c: &Constraints,
    gamma0: f64,
    profile: ProfileKind,
) -> TimingResult<(TimeLaw, f64, usize, LimitUse)> {
    let n = c.grid().len();
    let nf = c.first_order().len();
    let mut gamma = gamma0;
    let mut last = None;
    // m/s, the speed caps of the intervals whose interior broke a first-order row
    let mut cap = vec![f64::INFINITY; n];
    let mut capped = 0usize;
    for it in 0..MAX_SOLVES {
        let mut cc = if gamma == 1.0 {
            Cow::Borrowed(c)
        } else {
            Cow::Owned(c.tightened(gamma))
        };
        if capped > 0
            && let Err(e) = cc.to_mut().cap_speed(&cap)
        {
            return fail(profile, FailureReason::Numerical(e.to_string()));
        }
        // with the stop ramp: solved again with its cap, at the first law's
        // own deceleration at the stop
        let solved = toppra::solve(&cc).and_then(|x| {
            let g = cc.grid();
            let n = g.len();
            let a_stop = (x[n - 2] - x[n - 1]) / (2.0 * (g[n - 1] - g[n - 2]));
            let Some(ramp) = stop_ramp_cap(&cc, a_stop) else {
                return Ok((x, None));
            };
            let mut with_ramp = cc.clone().into_owned();
            if with_ramp.cap_speed(&ramp).is_err() {
                return Ok((x, None));
            }
            toppra::solve(&with_ramp).map(|x| (x, Some(ramp)))
        });
        let (x, ramp) = match solved {
            Ok(x) => x,
            Err(Failure::Empty { index, culprits }) => {
                let mut constraint = if culprits.is_empty() {
                    "several limits together".to_string()
                } else {
                    culprits.join(", ")
                };
                if gamma < 1.0 {
                    constraint.push_str(&format!(" (limits tightened to {:.2} %)", 100.0 * gamma));
                }
                return fail(
                    profile,
                    FailureReason::Infeasible {
                        index,
                        s: c.grid()[index],
                        constraint,
                    },
                );
            }
            Err(Failure::Unbounded { index }) => {
                return fail(
                    profile,
                    FailureReason::Invalid(format!(
                        "no constraint bounds the speed at s = {:.3} m",
                        c.grid()[index]
                    )),
                );
            }
        };
        let law = match TimeLaw::from_grid(c.grid(), &x) {
            Ok(l) => match &ramp {
                Some(ramp) => l.with_ramped_stop(ramp, STOP_RAMP_STEPS),
                None => l,
            },
            Err(e) => return fail(profile, FailureReason::Numerical(e.to_string())),
        };
        let (use_, v) = evaluate(c, &law.check_samples());
        // first-order excesses inside the intervals: capped there
        let mut local = false;
        for (k, &u) in interval_speed_use(c, &x).iter().enumerate() {
            if u > 1.0 + SPEED_CAP_TRIGGER && u.is_finite() {
                let f = TARGET_USE / u;
                for j in [k, k + 1] {
                    cap[j] = cap[j].min(f * x[j].max(0.0).sqrt());
                }
                capped += 1;
                local = true;
            }
        }
        // second-order excesses (and a first-order one the scan missed):
        // every limit tightened
        let worst_second = use_.constraints[nf..]
            .iter()
            .filter(|u| u.ratio > 1.0 + VIOLATION_TOLERANCE)
            .max_by(|a, b| a.ratio.total_cmp(&b.ratio))
            .map(ConstraintUse::violation);
        match (v, worst_second) {
            (None, _) if !local => return Ok((law, gamma, it + 1, use_)),
            (_, Some(w)) => {
                gamma *= excess_step(c, &w);
                last = Some(w);
            }
            (Some(v), None) if !local => {
                gamma *= excess_step(c, &use_.worst_violation().unwrap_or_else(|| v.clone()));
                last = Some(v);
            }
            (v, None) => {
                last = v.or(last).or_else(|| use_.worst_violation());
            }
        }
    }
    let v = last.unwrap_or_else(|| Violation {
        constraint: format!("a speed inside a grid interval ({capped} capped)"),
        t: 0.0,
        s: 0.0,
        value: f64::NAN,
        bound: f64::NAN,
        ratio: f64::NAN,
    });
    fail(profile, FailureReason::Violated(v))
}

/// The time-optimal law under all constraints `c` (TOPP-RA, see
/// [`super::toppra`]), from rest to rest. The grid solution meets the
/// constraints at every grid point; if between grid points the continuous
/// law exceeds one by more than 0.1 %, all limits are tightened uniformly
/// and the problem solved again (reported as `tightening`).
pub fn optimal(c: &Constraints) -> TimingResult<Timed> {
    let (law, gamma, solves, limit_use) = solve_checked(c, 1.0, ProfileKind::Optimal)?;
    let duration = law.duration();
    Ok(Timed {
        law,
        diagnostics: Diagnostics {
            profile: ProfileKind::Optimal,
            status: Status::Converged,
            duration,
            optimal_duration: Some(duration),
            ratio_to_optimal: Some(1.0),
            tightening: gamma,
            solves,
            limit_use,
            shaper: None,
            notes: Vec::new(),
        },
    })
}

fn checked(
    c: &Constraints,
    law: TimeLaw,
    profile: ProfileKind,
    notes: Vec<String>,
) -> TimingResult<Timed> {
    let samples = law.check_samples();
    let (s0, s1) = (c.grid()[0], c.grid()[c.grid().len() - 1]);
    if let Err(v) = validate_law(&samples, s0, s1) {
        return fail(profile, FailureReason::Violated(v));
    }
    let (limit_use, v) = evaluate(c, &samples);
    if let Some(v) = v {
        // report the worst excess, not just the first one in time
        return fail(
            profile,
            FailureReason::Violated(limit_use.worst_violation().unwrap_or(v)),
        );
    }
    let duration = law.duration();
    Ok(Timed {
        law,
        diagnostics: Diagnostics {
            profile,
            status: Status::Converged,
            duration,
            optimal_duration: None,
            ratio_to_optimal: None,
            tightening: 1.0,
            solves: 0,
            limit_use,
            shaper: None,
            notes,
        },
    })
}

/// Minimum-jerk law of `duration` (s) over the grid of `c`:
/// `s(t) = s_0 + L (10 tau^3 - 15 tau^4 + 6 tau^5)`, `tau = t / T`. If it
/// breaks a constraint by more than 0.1 %, the failure
/// ([`FailureReason::Violated`]) names the most exceeded constraint, the time of
/// its worst excess and the excess in percent.
pub fn fixed(c: &Constraints, duration: f64) -> TimingResult<Timed> {
    let g = c.grid();
    let law = match TimeLaw::min_jerk(g[0], g[g.len() - 1], duration, g) {
        Ok(l) => l,
        Err(e) => return fail(ProfileKind::Fixed, FailureReason::Invalid(e.to_string())),
    };
    checked(c, law, ProfileKind::Fixed, Vec::new())
}

/// A timing given per path sample (path.csv `t` column): `s[k]` (m,
/// strictly increasing, from the first to the last grid point of `c`) is
/// reached at `t[k]` (s, strictly increasing; the law is shifted to start at
/// 0). `s(t)` is the C2 cubic spline with `s_dot = 0` at both ends; where
/// that spline would run backwards, the monotone (Fritsch-Carlson, C1)
/// cubic with zero end slopes is used instead (noted in the diagnostics).
/// Checked like [`fixed`].
pub fn given(c: &Constraints, s: &[f64], t: &[f64]) -> TimingResult<Timed> {
    let p = ProfileKind::Given;
    let bad = |m: String| fail(p, FailureReason::Invalid(m));
    if s.len() < 2 || t.len() != s.len() {
        return bad(format!(
            "need >= 2 timed samples with one time each (s {}, t {})",
            s.len(),
            t.len()
        ));
    }
    if s.iter().chain(t).any(|v| !v.is_finite()) {
        return bad("non-finite sample".into());
    }
    if let Some(k) = (1..t.len()).find(|&k| t[k] <= t[k - 1]) {
        return bad(format!("t not strictly increasing at sample {k}"));
    }
    if let Some(k) = (1..s.len()).find(|&k| s[k] <= s[k - 1]) {
        return bad(format!("s not strictly increasing at sample {k}"));
    }
    let g = c.grid();
    let tol = 1e-6 * (1.0 + c.length());
    if (s[0] - g[0]).abs() > tol || (s[s.len() - 1] - g[g.len() - 1]).abs() > tol {
        return bad(format!(
            "timed samples span [{}, {}] m, the path [{}, {}] m",
            s[0],
            s[s.len() - 1],
            g[0],
            g[g.len() - 1]
        ));
    }
    let tt: Vec<f64> = t.iter().map(|v| v - t[0]).collect();
    let mut ss = s.to_vec();
    ss[0] = g[0];
    *ss.last_mut().expect("len >= 2") = g[g.len() - 1];
    let mut notes = Vec::new();
    let spline = match CubicSpline::new(&tt, &ss, EndCondition::Clamped(0.0, 0.0)) {
        Ok(sp) => sp,
        Err(e) => return fail(p, FailureReason::Numerical(e.to_string())),
    };
    // Slowest and fastest s_dot of the spline, 8 points per interval.
    let (mut vmin, mut vmax) = (f64::INFINITY, 0.0_f64);
    for k in 0..tt.len() - 1 {
        for j in 0..8 {
            let x = tt[k] + (tt[k + 1] - tt[k]) * j as f64 / 8.0;
            let v = spline.eval_in(k, x).1;
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
    }
    let law = if vmin < -1e-9 * vmax.max(1e-12) {
        notes.push(
            "C2 spline through the given times runs backwards; monotone C1 cubic used".into(),
        );
        match CubicSpline::monotone(&tt, &ss, 0.0, 0.0) {
            Ok(sp) => TimeLaw::cubic(sp, g),
            Err(e) => return fail(p, FailureReason::Numerical(e.to_string())),
        }
    } else {
        TimeLaw::cubic(spline, g)
    };
    checked(c, law, p, notes)
}

/// Frequency range `[min, max]` (Hz) of `f` over the grid.
fn freq_range(c: &Constraints, f: &dyn Fn(f64) -> f64, what: &str) -> Result<(f64, f64), String> {
    let mut lo = f64::INFINITY;
    let mut hi: f64 = 0.0;
    for &s in c.grid() {
        let v = f(s);
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "{what} natural frequency {v} Hz at s = {s:.3} m must be > 0"
            ));
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    Ok((lo, hi))
}

/// A low-residual-vibration law: the optimal law convolved with a robust
/// input shaper, `s(t) = sum_j A_j s_opt(t - t_j)` (ZV, ZVD, ZVDD and EI
/// shapers, Singer & Seering 1990, Singhose et al. 1994, 1997, see
/// [`Shaper`]).
///
/// `first_hz(s)` is the boom's first natural frequency (Hz) at path
/// parameter `s` (m), `second_hz` optionally the second. The residual
/// vibration is what the final deceleration leaves at the end pose, so the
/// shaper is judged on the end pose's modes: its score is the largest
/// residual ratio [`Shaper::worst_residual`] over `f_k(s_end) (1 +- robustness)`
/// for the first and (if given) second mode, at `damping_ratio`.
///
/// With `closed_loop` poles given, the score is instead the largest
/// residual ratio over `f (1 +- CLOSED_LOOP_BAND)` at each pole's own
/// damping ratio: the tip follows its command through the tracking loop,
/// whose modes (the bending modes on the oil columns with the valve's
/// pressure feedback: on the default boom's column pose 0.43 Hz at
/// `zeta` 0.65 and 0.96 Hz at 0.48, against 0.57 and 0.91 Hz at the
/// structural 2 % with the valves shut) are what the command excites; the
/// uncertainty is in the poles given (the caller's closed loops of the
/// booms at the ends of the stated uncertainty, given with
/// [`ClosedLoopPoles::with_off_nominal`]: those damped at
/// [`LIGHTLY_DAMPED`] or more are scored against [`OFF_NOMINAL_TARGET`],
/// `closed_loop_score`). The candidates then also
/// include [`closed_loop_candidates`], and only the single stages of
/// [`CLOSED_LOOP_KINDS`] among them all are kept. Candidates
/// (`shaper_candidates`): every kind at the first end frequency, alone or
/// cascaded with every kind at the second; every kind alone at design
/// frequencies between the two modes' bands (one two- or three-hump EI
/// between close modes covers both for less time than a cascade); ZVD
/// stages covering the first frequency's range along the path.
///
/// Selection ([`selection_order`], [`pick_shortest`]): residual first,
/// time second. Among the candidates that reach the residual target
/// [`RESIDUAL_TARGET`], the one whose law, re-checked, is the shortest
/// within twice the budget, reported [`Status::OverBudget`] with the ratio
/// where it takes more than `budget`; if none does, the best score within
/// twice the budget; if no span fits even that, the shortest. The shaped
/// law is re-checked against every
/// constraint; if broken, the optimal law is recomputed with tightened
/// limits and shaped again until it holds, and a candidate whose law then
/// exceeds its allowed time gives way to the next.
pub fn shaped(
    c: &Constraints,
    first_hz: &dyn Fn(f64) -> f64,
    second_hz: Option<&dyn Fn(f64) -> f64>,
    opts: &ShapedOptions,
) -> TimingResult<Timed> {
    shaped_with(c, first_hz, second_hz, opts, None, None)
}

/// [`shaped`] with every candidate cascaded with `extra` (a smoother of
/// the caller's, e.g. against a mode the flexible loads ring at), the first
/// [`MAX_TRIED_WITH_EXTRA`] of the selection order tried: the
/// cascade's residual on any mode is at most the candidate's, its span the
/// candidate's plus `extra`'s, and the local slow-downs of the base law
/// keep the cascade within the limits as they do the candidate alone.
/// `optimal`: [`optimal`]`(c)` where the caller has solved it already (the
/// base law, its tightening, solves and limit use are then taken from it
/// instead of being solved again; the same values).
pub fn shaped_with(
    c: &Constraints,
    first_hz: &dyn Fn(f64) -> f64,
    second_hz: Option<&dyn Fn(f64) -> f64>,
    opts: &ShapedOptions,
    extra: Option<&Shaper>,
    optimal: Option<&Timed>,
) -> TimingResult<Timed> {
    let p = ProfileKind::Shaped;
    if let Err(e) = opts.validate() {
        return fail(p, FailureReason::Invalid(e.to_string()));
    }
    let (f1lo, f1hi) = match freq_range(c, first_hz, "first") {
        Ok(r) => r,
        Err(m) => return fail(p, FailureReason::Invalid(m)),
    };
    // the second frequency must be valid along the whole path
    let _f2_range = match second_hz.map(|f| freq_range(c, f, "second")).transpose() {
        Ok(r) => r,
        Err(m) => return fail(p, FailureReason::Invalid(m)),
    };
    let (opt, gamma0, solves0, opt_use) = match optimal {
        Some(t) => (
            t.law.clone(),
            t.diagnostics.tightening,
            t.diagnostics.solves,
            t.diagnostics.limit_use.clone(),
        ),
        None => solve_checked(c, 1.0, p)?,
    };
    let t_opt = opt.duration();
    let zeta = opts.damping_ratio;
    let rob = opts.robustness;
    let (budget, target) = (opts.budget, RESIDUAL_TARGET);
    let s_end = c.grid()[c.grid().len() - 1];
    let f1e = first_hz(s_end);
    let f2e = second_hz
        .map(|f| f(s_end))
        .filter(|&f| f > 0.0 && f.is_finite());
    let cl_poles = opts.closed_loop.as_ref();
    let cl = cl_poles.map(ClosedLoopPoles::poles);
    let mut candidates = shaper_candidates(f1e, f2e, f1lo, f1hi, rob, zeta);
    if let Some(p) = cl {
        // the single stages alone: `retain(closed_loop_kind)` below drops
        // the cascades of `closed_loop_candidates`
        candidates.extend(closed_loop_singles(p));
    }
    if cl.is_some() {
        candidates.retain(closed_loop_kind);
    }
    // the extra stage after the kinds are chosen (a cascade is not one kind)
    if let Some(x) = extra {
        candidates = candidates.iter().map(|sh| sh.cascade(x)).collect();
    }
    // a candidate's score where it is at most `limit`, else `None`
    // (told after its first scaled residual past `limit`)
    let score_within = |k: usize, limit: f64| -> Option<f64> {
        let sh = &candidates[k];
        if let Some(p) = cl_poles {
            return closed_loop_score_within(sh, p, limit);
        }
        let same = |r: f64| r;
        let w1 = sh.worst_residual_within(f1e, rob, zeta, same, limit)?;
        match f2e {
            Some(f2) => Some(w1.max(sh.worst_residual_within(f2, rob, zeta, same, limit)?)),
            None => Some(w1),
        }
    };
    let spans: Vec<f64> = candidates.iter().map(Shaper::span).collect();
    // each cascade is re-checked on many more impulses: the first few in
    // the selection order only
    let entries = if extra.is_some() {
        MAX_TRIED_WITH_EXTRA
    } else {
        usize::MAX
    };
    let mut order = SelectionOrder::new(&spans, &score_within, t_opt, budget, target, entries);
    let mut solves = solves0;
    let mut results: Vec<Option<Shaped>> = (0..candidates.len()).map(|_| None).collect();
    // candidates the local slow-downs could not hold, and why
    let mut failed: Vec<(usize, String)> = Vec::new();
    let pick = pick_shortest(
        &mut order,
        &spans,
        t_opt,
        &mut |k| match shape_within_limits(
            c,
            &opt,
            gamma0,
            &candidates[k],
            p,
            &mut solves,
            WINDOW_ROWS,
        ) {
            Ok(r) => {
                let d = r.law.duration();
                results[k] = Some(r);
                Some(d)
            }
            Err(why) => {
                failed.push((k, why));
                None
            }
        },
    );
    let (best, tried, stopped) = (pick.best, pick.tried, pick.stopped);
    let describe = |k: usize, score: f64| {
        let sh = &candidates[k];
        format!(
            "first frequency {f1lo:.3}..{f1hi:.3} Hz along the path, {f1e:.3} Hz at the end{}; \
             shaper {} (zeta {:.2}), span {:.3} s, worst residual ratio {:.3} {} \
             (target {target}; candidate {} of {}, {tried} tried)",
            f2e.map_or(String::new(), |f| format!(", second {f:.3} Hz")),
            sh.label(),
            sh.damping_ratio,
            sh.span(),
            score,
            match cl {
                Some(p) => format!(
                    "over the closed-loop modes {} +-{:.0} % (off-nominal modes damped at \
                     {LIGHTLY_DAMPED} or more against {OFF_NOMINAL_TARGET})",
                    p.iter()
                        .map(|(f, z)| format!("{f:.3} Hz zeta {z:.2}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    100.0 * CLOSED_LOOP_BAND
                ),
                None => format!("within +-{:.0} %", 100.0 * rob),
            },
            k + 1,
            candidates.len()
        )
    };
    if let Some((k, Some(r))) = best.map(|k| (k, results[k].take())) {
        let duration = r.law.duration();
        let ratio = duration / t_opt;
        let status = if ratio > 1.0 + budget + 1e-12 {
            Status::OverBudget { ratio }
        } else {
            Status::Converged
        };
        let mut notes = vec![describe(k, order.score(k))];
        if r.retries > 0 {
            notes.push(format!(
                "base law slowed locally {} time(s) to keep the shaped law within its limits",
                r.retries
            ));
        }
        return Ok(Timed {
            law: r.law,
            diagnostics: Diagnostics {
                profile: p,
                status,
                duration,
                optimal_duration: Some(t_opt),
                ratio_to_optimal: Some(ratio),
                tightening: r.tightening,
                solves,
                limit_use: r.limit_use,
                shaper: Some(candidates[k].clone()),
                notes,
            },
        });
    }
    // the law returned is the optimal one, and says so (report.json
    // `timing.profile`): a smoother asked for (`extra`) is not in it
    let first = order.first().unwrap_or(0);
    let mut notes = vec![
        describe(first, order.score(first)),
        format!(
            "the shaped law{} could not be made to meet the limits; the optimal law returned \
             unshaped",
            if extra.is_some() {
                " (cascaded with the smoother asked for)"
            } else {
                ""
            }
        ),
    ];
    if let Some((k, why)) = failed.last() {
        notes.push(format!(
            "{} candidate(s) tried{}; the last ({}): {why}",
            failed.len(),
            if stopped {
                format!(
                    ", none held within the limits: the other {} of the selection order not tried",
                    order.len().saturating_sub(failed.len())
                )
            } else {
                String::new()
            },
            candidates[*k].label()
        ));
    }
    let duration = opt.duration();
    Ok(Timed {
        law: opt,
        diagnostics: Diagnostics {
            profile: ProfileKind::Optimal,
            status: Status::Converged,
            duration,
            optimal_duration: Some(t_opt),
            ratio_to_optimal: Some(1.0),
            tightening: gamma0,
            solves,
            limit_use: opt_use,
            shaper: None,
            notes,
        },
    })
}

/// Most candidates [`shaped_with`] re-checks while none has met the limits:
/// each failed re-check ran `2 MAX_SOLVES` local slow-downs (a solve each),
/// and the selection order holds up to a few hundred candidates. The
/// shortest come first; a longer span averages the same base law over more
/// of the path, so where the first few all leave a limit broken the rest
/// would too (the optimal law is returned, its notes say which limit).
const MAX_FAILED: usize = 6;

/// Most candidates [`shaped_with`] re-checks with its extra stage.
const MAX_TRIED_WITH_EXTRA: usize = 4;

/// Most candidates [`shaped_with`] re-checks once one of them met the
/// limits (the shortest law so far is kept): each re-check runs up to
/// `2 MAX_SOLVES` solves of the base law, and where the local slow-downs
/// push every candidate past the cap of [`selection_order`] the order would
/// otherwise be run to its end, a re-check for each of up to a few hundred
/// candidates.
const MAX_TRIED: usize = 2 * MAX_FAILED;

/// Least share of the optimal time a further re-check of
/// [`pick_shortest`] must be able to save (its lower bound `t_opt + span`
/// that far below the shortest law found): 0.5 %. Candidates of equal or
/// nearly equal span (a ZVD and an EI at one frequency, EIs at close design
/// frequencies) take the same local slow-downs and give laws within
/// 0.01 % of each other, each re-check costing a solve per slow-down:
/// without it, generated seed 1 problems 0-39 took 65 solves instead of
/// 51 for durations within 0.01 %.
const MIN_GAIN: f64 = 0.005;

/// What [`pick_shortest`] kept.
#[derive(Debug, Clone, PartialEq)]
struct Pick {
    /// The candidate whose law is kept, if any law held.
    best: Option<usize>,
    /// Candidates re-checked.
    tried: usize,
    /// Whether it stopped after [`MAX_FAILED`] re-checks in a row held
    /// no law, the rest of the order untried.
    stopped: bool,
}

/// The candidate of `order` ([`SelectionOrder`]: `(k, allowed extra
/// time, whether k reaches the target)`, the entries of
/// [`selection_order`]) whose law `eval(k)` (its duration in s, `None`
/// where it could not be made to meet the limits) is kept: among the
/// candidates reaching the residual target, the shortest law within its
/// allowance `(1 + allowed) t_opt`; else the first other one within its
/// allowance (the order's entries past the reaching ones are by score);
/// else the shortest law that held at all. `spans[k]` (s) bounds candidate
/// `k`'s law from below (`t_opt + spans[k]`: the base law is the optimal
/// one or slower), so the reaching entries, shortest span first, are
/// re-checked only while that bound is [`MIN_GAIN`] of `t_opt` below the
/// shortest law found (the order is told, [`SelectionOrder::stop_at`], and
/// scores no candidate past it). Each candidate is re-checked once; the
/// search stops after [`MAX_FAILED`] re-checks while none held, and after
/// [`MAX_TRIED`] once one did.
fn pick_shortest(
    order: &mut SelectionOrder<'_>,
    spans: &[f64],
    t_opt: f64,
    eval: &mut dyn FnMut(usize) -> Option<f64>,
) -> Pick {
    let mut seen: Vec<(usize, Option<f64>)> = Vec::new();
    // (candidate, duration, reaching): the best within its allowance;
    // (candidate, duration): the shortest
    let mut within: Option<(usize, f64, bool)> = None;
    let mut shortest: Option<(usize, f64)> = None;
    let (mut tried, mut failed, mut stopped) = (0, 0, false);
    while let Some((k, allowed, reaches)) = order.next() {
        if let Some((_, d, reached)) = within {
            // a shorter reaching law is all that can replace a reaching one
            if !(reached && reaches) || t_opt * (1.0 + MIN_GAIN) + spans[k] >= d {
                break;
            }
        }
        let d = match seen.iter().find(|e| e.0 == k) {
            Some(e) => e.1,
            None => {
                if shortest.is_some() && tried >= MAX_TRIED {
                    break;
                }
                if shortest.is_none() && failed >= MAX_FAILED {
                    // the shortest candidates all broke a limit the local
                    // slow-downs could not hold: the longer ones average the
                    // same base law over more of the path
                    stopped = true;
                    break;
                }
                tried += 1;
                let d = eval(k);
                failed += usize::from(d.is_none());
                seen.push((k, d));
                d
            }
        };
        let Some(d) = d else {
            continue;
        };
        if shortest.is_none_or(|s| d < s.1) {
            shortest = Some((k, d));
        }
        if d <= (1.0 + allowed) * t_opt * (1.0 + 1e-12) && within.is_none_or(|w| d < w.1) {
            within = Some((k, d, reaches));
            if !reaches {
                break;
            }
            order.stop_at(d);
        }
    }
    Pick {
        best: within.map(|w| w.0).or(shortest.map(|s| s.0)),
        tried,
        stopped,
    }
}

/// A candidate's score as [`SelectionOrder`] knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Known {
    /// Not scored.
    Unscored,
    /// Above the target (its exact score not computed).
    Above,
    /// The exact score.
    Exact(f64),
}

/// Where [`SelectionOrder`] is.
#[derive(Debug)]
enum Phase {
    /// The reaching candidates, shortest span first: the next span group
    /// starts at this position of `by_span`.
    Reaching(usize),
    /// Every candidate within the cap, best score first: the order and the
    /// next position.
    ByScore(Vec<usize>, usize),
    /// No candidate fits the cap: the shortest alone, not given yet.
    Shortest,
    /// Nothing more.
    Done,
}

/// The entries of [`selection_order`] (`(k, allowed extra time)`, and
/// whether `k` reaches the target) given one at a time, each candidate
/// scored only when an entry needs it: the reaching ones are found in
/// order of span, a span group at a time, each candidate told apart by
/// `score(k, target)` (its exact score where at most `target`, else `None`,
/// known after the first residual past it); the exact scores of the rest
/// only when the entries by score are reached. Where [`pick_shortest`]
/// keeps a reaching law of duration `d`, no later reaching entry can
/// replace it once `t_opt (1 + MIN_GAIN) + span >= d`
/// ([`SelectionOrder::stop_at`]): the order ends there (every entry after
/// it would end the search unscored). At most `entries` entries are
/// given. Realised in full (no `stop_at`) it is [`selection_order`]'s
/// list (`order_tests`).
struct SelectionOrder<'a> {
    spans: &'a [f64],
    score: &'a (dyn Fn(usize, f64) -> Option<f64> + Sync),
    t_opt: f64,
    cap: f64,
    target: f64,
    known: Vec<Known>,
    /// The candidates within the cap, by span (stable: index order within
    /// a span).
    by_span: Vec<usize>,
    /// Reaching entries of the current span group not given yet.
    pending: std::collections::VecDeque<usize>,
    phase: Phase,
    /// The duration of the reaching law kept, if any ([`Self::stop_at`]).
    stop: Option<f64>,
    given: usize,
    entries: usize,
    first: Option<usize>,
}

impl<'a> SelectionOrder<'a> {
    /// The order of candidates of `spans` (s) at the optimal time `t_opt`
    /// (s), `budget` and residual `target` as [`selection_order`]'s; at
    /// most `entries` entries.
    fn new(
        spans: &'a [f64],
        score: &'a (dyn Fn(usize, f64) -> Option<f64> + Sync),
        t_opt: f64,
        budget: f64,
        target: f64,
        entries: usize,
    ) -> Self {
        let cap = 2.0 * budget;
        let mut by_span: Vec<usize> = (0..spans.len())
            .filter(|&k| t_opt + spans[k] <= (1.0 + cap) * t_opt)
            .collect();
        by_span.sort_by(|a, b| spans[*a].total_cmp(&spans[*b]));
        Self {
            spans,
            score,
            t_opt,
            cap,
            target,
            known: vec![Known::Unscored; spans.len()],
            by_span,
            pending: std::collections::VecDeque::new(),
            phase: Phase::Reaching(0),
            stop: None,
            given: 0,
            entries,
            first: None,
        }
    }

    /// A reaching law of duration `d` (s) was kept: reaching entries of
    /// span `t_opt (1 + MIN_GAIN) + span >= d` end the order.
    fn stop_at(&mut self, d: f64) {
        self.stop = Some(d);
    }

    /// Candidate `k`'s exact score.
    fn score(&mut self, k: usize) -> f64 {
        match self.known[k] {
            Known::Exact(x) => x,
            _ => {
                let x = (self.score)(k, f64::INFINITY).unwrap_or(f64::INFINITY);
                self.known[k] = Known::Exact(x);
                x
            }
        }
    }

    /// Whether `k` reaches the target.
    fn reaches(&mut self, k: usize) -> bool {
        match self.known[k] {
            Known::Exact(x) => x <= self.target,
            Known::Above => false,
            Known::Unscored => match (self.score)(k, self.target) {
                Some(x) => {
                    self.known[k] = Known::Exact(x);
                    x <= self.target
                }
                None => {
                    self.known[k] = Known::Above;
                    false
                }
            },
        }
    }

    /// The exact scores of `ks` not known yet, on the thread pool (each
    /// candidate's score is its own: the same values).
    fn score_all(&mut self, ks: &[usize]) {
        use rayon::prelude::*;
        let missing: Vec<usize> = ks
            .iter()
            .copied()
            .filter(|&k| !matches!(self.known[k], Known::Exact(_)))
            .collect();
        let score = self.score;
        let xs: Vec<f64> = missing
            .par_iter()
            .map(|&k| score(k, f64::INFINITY).unwrap_or(f64::INFINITY))
            .collect();
        for (&k, x) in missing.iter().zip(xs) {
            self.known[k] = Known::Exact(x);
        }
    }

    /// The first entry given (the first of the order where none was).
    fn first(&mut self) -> Option<usize> {
        if self.first.is_none() {
            self.next();
        }
        self.first
    }

    /// Number of entries of the whole order (every candidate scored that
    /// counting needs): #reaching + #within the cap, or 1, at most
    /// `entries`.
    fn len(&mut self) -> usize {
        let fit = self.by_span.clone();
        let reaching = fit.iter().filter(|&&k| self.reaches(k)).count();
        let all = if fit.is_empty() {
            usize::from(!self.spans.is_empty())
        } else {
            reaching + fit.len()
        };
        all.min(self.entries)
    }

    /// The next entry.
    fn next(&mut self) -> Option<(usize, f64, bool)> {
        if self.given >= self.entries {
            return None;
        }
        let e = self.next_entry()?;
        self.given += 1;
        self.first.get_or_insert(e.0);
        Some(e)
    }

    fn next_entry(&mut self) -> Option<(usize, f64, bool)> {
        loop {
            match &mut self.phase {
                Phase::Reaching(at) => {
                    let at = *at;
                    if let Some(k) = self.pending.pop_front() {
                        return Some((k, self.cap, true));
                    }
                    if at >= self.by_span.len() {
                        self.phase = if self.by_span.is_empty() {
                            Phase::Shortest
                        } else {
                            let mut fit = self.by_span.clone();
                            fit.sort_unstable();
                            self.score_all(&fit);
                            let known = &self.known;
                            let x = |k: usize| match known[k] {
                                Known::Exact(x) => x,
                                _ => f64::INFINITY,
                            };
                            let spans = self.spans;
                            fit.sort_by(|a, b| {
                                x(*a)
                                    .total_cmp(&x(*b))
                                    .then(spans[*a].total_cmp(&spans[*b]))
                            });
                            Phase::ByScore(fit, 0)
                        };
                        continue;
                    }
                    let span = self.spans[self.by_span[at]];
                    if self
                        .stop
                        .is_some_and(|d| self.t_opt * (1.0 + MIN_GAIN) + span >= d)
                    {
                        self.phase = Phase::Done;
                        continue;
                    }
                    let end = at
                        + self.by_span[at..]
                            .iter()
                            .take_while(|&&k| self.spans[k].total_cmp(&span).is_eq())
                            .count();
                    let group: Vec<usize> = self.by_span[at..end].to_vec();
                    let mut reaching: Vec<usize> =
                        group.into_iter().filter(|&k| self.reaches(k)).collect();
                    let known = &self.known;
                    let x = |k: usize| match known[k] {
                        Known::Exact(x) => x,
                        _ => f64::INFINITY,
                    };
                    reaching.sort_by(|a, b| x(*a).total_cmp(&x(*b)));
                    self.pending.extend(reaching);
                    self.phase = Phase::Reaching(end);
                }
                Phase::ByScore(fit, at) => {
                    let Some(&k) = fit.get(*at) else {
                        self.phase = Phase::Done;
                        continue;
                    };
                    *at += 1;
                    let r = self.reaches(k);
                    return Some((k, self.cap, r));
                }
                Phase::Shortest => {
                    self.phase = Phase::Done;
                    let all: Vec<usize> = (0..self.spans.len()).collect();
                    self.score_all(&all);
                    let known = &self.known;
                    let x = |k: usize| match known[k] {
                        Known::Exact(x) => x,
                        _ => f64::INFINITY,
                    };
                    let spans = self.spans;
                    let k = all.into_iter().min_by(|a, b| {
                        spans[*a]
                            .total_cmp(&spans[*b])
                            .then(x(*a).total_cmp(&x(*b)))
                    })?;
                    let r = self.reaches(k);
                    return Some((k, f64::INFINITY, r));
                }
                Phase::Done => return None,
            }
        }
    }
}

/// Number of design frequencies of the single-stage candidates of
/// [`shaper_candidates`].
const DESIGN_FREQUENCIES: usize = 33;

/// Candidate shapers of `shaped`: every kind of [`Shaper::family`] at the
/// first end frequency `f1e` (Hz), alone and (with a second end frequency
/// `f2e`) cascaded with every kind at `f2e`; every kind alone at
/// [`DESIGN_FREQUENCIES`] frequencies spaced geometrically over
/// `[f1e (1 - rob), f2e (1 + rob)]` (or `f1e (1 + rob)`), where one robust
/// stage between two close modes may cover both; and ZVD stages covering
/// the first frequency's range along the path `[f1lo, f1hi]`
/// ([`Shaper::covering`], at most 3), alone and with a ZV or a ZVD at
/// `f2e`.
fn shaper_candidates(
    f1e: f64,
    f2e: Option<f64>,
    f1lo: f64,
    f1hi: f64,
    rob: f64,
    zeta: f64,
) -> Vec<Shaper> {
    let mut out: Vec<Shaper> = Vec::new();
    for s1 in Shaper::family(f1e, zeta) {
        if let Some(f2) = f2e {
            for s2 in Shaper::family(f2, zeta) {
                out.push(s1.cascade(&s2));
            }
        }
        out.push(s1);
    }
    let lo = f1e * (1.0 - rob);
    let hi = f2e.unwrap_or(f1e).max(f1e) * (1.0 + rob);
    for j in 0..DESIGN_FREQUENCIES {
        let f = lo * (hi / lo).powf(j as f64 / (DESIGN_FREQUENCIES - 1) as f64);
        out.extend(Shaper::family(f, zeta));
    }
    let cover = Shaper::covering(f1lo, f1hi, rob, zeta, 3);
    if let Some(f2) = f2e {
        out.push(cover.cascade(&Shaper::zv(f2, zeta)));
        out.push(cover.cascade(&Shaper::zvd(f2, zeta)));
    }
    out.push(cover);
    out
}

/// Design damping ratios of [`closed_loop_candidates`] (the closed loops'
/// modes damp at 0.1..0.75 on the problems' booms).
const CLOSED_LOOP_ZETAS: [f64; 3] = [0.2, 0.4, 0.6];

/// Frequencies per design damping ratio of [`closed_loop_candidates`].
const CLOSED_LOOP_FREQUENCIES: usize = 12;

/// Candidates of `shaped` for the closed-loop `poles` (`(Hz, zeta)`): at
/// each of [`CLOSED_LOOP_ZETAS`] and [`CLOSED_LOOP_FREQUENCIES`] design
/// frequencies spaced geometrically over `[0.7 f_min, 1.3 f_max]`, every
/// kind of [`Shaper::family`], and every cascade of two ZVs of those
/// (a ZV per mode: a well-damped mode needs little more, and two ZVs are
/// the shortest pair); those whose largest impulse is at most
/// [`MAX_IMPULSE`].
#[cfg(test)]
fn closed_loop_candidates(poles: &[(f64, f64)]) -> Vec<Shaper> {
    let mut out = closed_loop_singles(poles);
    let zvs = closed_loop_designs(poles).map(|(f, z)| Shaper::zv(f, z));
    let zvs: Vec<Shaper> = zvs.collect();
    for (a, s1) in zvs.iter().enumerate() {
        for s2 in &zvs[a + 1..] {
            out.push(s1.cascade(s2));
        }
    }
    out.retain(|s| largest_impulse(s) <= MAX_IMPULSE);
    out
}

/// The design points `(Hz, zeta)` of the closed-loop candidates
/// ([`closed_loop_singles`]), damping ratio by damping ratio.
fn closed_loop_designs(poles: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> {
    let fmin = poles.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let fmax = poles.iter().map(|p| p.0).fold(0.0, f64::max);
    let (lo, hi) = (0.7 * fmin, 1.3 * fmax);
    CLOSED_LOOP_ZETAS.into_iter().flat_map(move |z| {
        (0..CLOSED_LOOP_FREQUENCIES).map(move |j| {
            (
                lo * (hi / lo).powf(j as f64 / (CLOSED_LOOP_FREQUENCIES - 1) as f64),
                z,
            )
        })
    })
}

/// The single stages of `closed_loop_candidates` (every kind of
/// [`Shaper::family`] at each design point, those whose largest impulse is
/// at most [`MAX_IMPULSE`]), in its order: what `shaped` keeps of them.
fn closed_loop_singles(poles: &[(f64, f64)]) -> Vec<Shaper> {
    let mut out: Vec<Shaper> = closed_loop_designs(poles)
        .flat_map(|(f, z)| Shaper::family(f, z))
        .collect();
    out.retain(|s| largest_impulse(s) <= MAX_IMPULSE);
    out
}

/// The largest impulse of `s`.
fn largest_impulse(s: &Shaper) -> f64 {
    s.impulses.iter().map(|p| p.1).fold(0.0, f64::max)
}

/// Largest impulse of a [`closed_loop_candidates`] shaper. A well-damped
/// mode's ZV puts most of the command in its first impulse (`1 / (1 + K)`,
/// 0.80 at `zeta` 0.4), so the shaped law starts and stops nearly as
/// abruptly as the optimal one and the tip lags as far behind during the
/// motion: on the slab pour a cascade of two ZVs at `zeta` 0.4 (first
/// impulse 0.63) left 0.130 m of tip error in the first second against
/// 0.068 m for the joints-held EI2 (and 0.167 m unshaped).
const MAX_IMPULSE: f64 = 0.5;

/// Exponent of [`shape_within_limits`]'s first local step, doubling on
/// every retry. An eighth of the excess first: the shaped law passes a
/// corner of the path faster than the base law (it averages the base law's
/// speed over the shaper's span), so a joint acceleration there can be
/// twice its bound; the whole step at once slowed the pump-28m4 base law
/// over the span before its corner to 0.54 of its acceleration limit
/// (26 % over the optimal time, 15.4 % with a fourth). With the local
/// step on the second-order rows alone ([`LOCAL_BY_ORDER`]) an eighth
/// against a fourth: wall 14.6 against 14.8 %, 28 m boom 14.9 against
/// 15.2 % (its EI 0.564 Hz; ZVD 0.564 Hz 14.9 against 15.1 %).
const FIRST_STEP_EXPONENT: f64 = 0.125;

/// Whether a broken row tightens the base law locally only on the rows of
/// its own order (an acceleration or a force: the second-order rows; a
/// speed or a flow: the first-order ones) rather than on every row. At a
/// corner the shaped law breaks joint accelerations and cylinder forces
/// (the mean of the base law's braking and accelerating `s_ddot` meets
/// the corner's `alpha'`); slowing the speeds there too cost the wall
/// (EI3 1.040 Hz, span 1.963 s = 11.3 %) 17.8 % of the optimal time
/// against 14.6 %, the 28 m boom 17.1 against 14.9 %.
const LOCAL_BY_ORDER: bool = true;

/// Whether [`shape_within_limits`] first solves the base law on
/// [`shaper_window_rows`] (every shaped position's acceleration and force
/// rows carried to the base states its impulses take, so that the
/// convolution meets them without a re-check). Measured (plain local
/// slow-down otherwise): it took no retry, but the mean over the window
/// cancels the base law's braking against its accelerating at a corner
/// and the rows do not see that: wall 22.48 against 22.31 s, 28 m boom
/// 21.77 against 20.79 s (the shapers of before), wall 18.9 against
/// 17.5 %, 28 m 24.1 against 17.4 % (EI3 / EI), slab and column within
/// 0.1 %. Off.
const WINDOW_ROWS: bool = false;

/// Kinds of shaper `shaped` chooses from when it scores on closed-loop
/// modes: single stages of every kind but the ZV. Cascades of two ZVs (and
/// of joint-held stages) scored within the targets rang several times more
/// in simulation than a single robust stage of the same span: at a ratio
/// of 0.2 nominal / 0.3 off-nominal the column's ZV 0.680 Hz * ZV 0.788
/// Hz (1.40 s) 3.5 mm, its EI3 1.421 Hz (1.44 s) 1.6 mm; the wall's ZV
/// 0.465 * ZV 1.901 Hz 3.1 mm and 11.9 mm at `EI` x 0.64, its EI3
/// 1.040 Hz 1.4 / 8.4 mm.
const CLOSED_LOOP_KINDS: [&str; 5] = ["ZVD", "EI", "ZVDD", "EI2", "EI3"];

/// Whether `sh` is a single stage of one of [`CLOSED_LOOP_KINDS`].
fn closed_loop_kind(sh: &Shaper) -> bool {
    sh.kinds.len() == 1 && CLOSED_LOOP_KINDS.contains(&sh.kinds[0])
}

/// A shaped law that meets its limits, from [`shape_within_limits`].
struct Shaped {
    law: TimeLaw,
    limit_use: LimitUse,
    /// Smallest tightening factor applied to the base law.
    tightening: f64,
    /// Local slow-downs it took.
    retries: usize,
}

/// `c` with [`Constraints::with_window_rows`] over the windows of the law
/// `base` shaped by `shaper`: the base state at `s_k`, reached at
/// `t_k`, enters the shaped law at `t_k + t_j` for every impulse `j`, at
/// the shaped positions `s(t_k) .. s(t_k + span)` (the shaped law is
/// monotone), one grid cell more either side.
fn shaper_window_rows(c: &Constraints, base: &TimeLaw, shaper: &Shaper) -> Constraints {
    let grid = c.grid();
    let n = grid.len();
    let law = TimeLaw::shaped(base.clone(), shaper.impulses.clone());
    let span = shaper.span();
    let windows: Vec<(usize, usize)> = grid
        .iter()
        .map(|&g| {
            let t = base.time_at(g);
            let (a, b) = (law.s(t), law.s(t + span));
            let lo = grid.partition_point(|&x| x < a).saturating_sub(1);
            let hi = grid.partition_point(|&x| x <= b).min(n - 1);
            (lo, hi)
        })
        .collect();
    let x: Vec<f64> = base.grid_sdot().iter().map(|v| v * v).collect();
    c.with_window_rows(&windows, &x)
}

/// `opt` convolved with `shaper`, re-checked against every constraint of
/// `c`; where the shaped law breaks one, the base law is re-solved with
/// limits tightened per grid point and shaped again (at most `2 MAX_SOLVES`
/// times). The shaped state at time `t` averages the base law's states at
/// `t - t_j` over the impulses, so a constraint broken at `t` tightens the
/// base law over the path it covers in `[t - span, t]` (one grid cell more
/// either side), by that constraint's own excess, with the step's exponent
/// starting at [`FIRST_STEP_EXPONENT`] and doubling on every retry. The
/// excess is measured as [`excess_step`] measures it, on the part of the
/// value above the row's holding value `c`, about which the bounds are
/// scaled ([`Constraints::tightened_per_point_by_order`]): measured on the
/// whole value, a force row at a heavy pose (the static load 90 % of its
/// bound) read a 20 % dynamic excess as 2 % and took 14 rounds instead of
/// 5 (`local_slowdown_tests`). Every separate place a row breaks is
/// slowed in the same round ([`excesses`]), not only its worst (a row
/// broken at two corners alternated between them). A broken second-order
/// row (an acceleration, a force) tightens the second-order rows alone
/// there, a broken speed row the first-order ones ([`LOCAL_BY_ORDER`]).
/// Elsewhere the base law stays time-optimal. With `window_rows` the base
/// law is first solved on [`shaper_window_rows`] (the rows of every shaped
/// position carried to the base states its impulses take). `Err` (the
/// limit left broken, where and by how much) if it cannot be made to
/// hold.
fn shape_within_limits(
    c: &Constraints,
    opt: &TimeLaw,
    gamma0: f64,
    shaper: &Shaper,
    p: ProfileKind,
    solves: &mut usize,
    window_rows: bool,
) -> Result<Shaped, String> {
    let grid = c.grid();
    let n = grid.len();
    let mut base = opt.clone();
    let mut gamma = gamma0;
    // local factors of the first-order and of the second-order rows
    let (mut local1, mut local2) = (vec![1.0; n], vec![1.0; n]);
    let span = shaper.span();
    let cb = if window_rows {
        let cw = shaper_window_rows(c, opt, shaper);
        match solve_checked(&cw, gamma0, p) {
            Ok((l, g, k, _)) => {
                base = l;
                gamma = g;
                *solves += k;
                Cow::Owned(cw)
            }
            Err(_) => Cow::Borrowed(c),
        }
    } else {
        Cow::Borrowed(c)
    };
    let least = |v: &[f64]| v.iter().copied().fold(1.0, f64::min);
    let mut last = String::new();
    for retry in 0..2 * MAX_SOLVES {
        let law = TimeLaw::shaped(base.clone(), shaper.impulses.clone());
        let samples = law.check_samples();
        let (limit_use, v) = evaluate(c, &samples);
        let valid = validate_law(&samples, grid[0], grid[n - 1]).is_ok();
        if v.is_none() && valid {
            return Ok(Shaped {
                law,
                limit_use,
                tightening: gamma * least(&local1).min(least(&local2)),
                retries: retry,
            });
        }
        last = match limit_use.worst_violation() {
            Some(w) if valid => format!(
                "{} at {:.1} % of its bound at s = {:.3} m after {} local slow-down(s)",
                w.constraint,
                100.0 * w.ratio,
                w.s,
                retry
            ),
            _ => format!("not a rest-to-rest law after {retry} local slow-down(s)"),
        };
        let power = FIRST_STEP_EXPONENT * f64::from(1u32 << retry.min(5));
        if v.is_some() && valid {
            let (mut f1, mut f2) = (vec![1.0f64; n], vec![1.0f64; n]);
            // every place a row breaks, not only its worst
            for u in &excesses(c, &samples) {
                if u.ratio > 1.0 + crate::timing::check::VIOLATION_TOLERANCE {
                    // the step on the part of the excess above the holding
                    // value, about which the row's bounds are scaled
                    let f = excess_step(c, &u.violation()).powf(power);
                    let a = base.state((u.t - span).max(0.0)).s;
                    let b = base.state(u.t.min(base.duration())).s;
                    let (lo, hi) = (a.min(b).min(u.s), a.max(b).max(u.s));
                    let klo = grid.partition_point(|&g| g < lo).saturating_sub(1);
                    let khi = grid.partition_point(|&g| g <= hi).min(n - 1);
                    let first = c.first_order().iter().any(|r| r.name == u.name);
                    let second = c.second_order().iter().any(|r| r.name == u.name);
                    let (t1, t2) = if LOCAL_BY_ORDER && first != second {
                        (first, second)
                    } else {
                        (true, true)
                    };
                    for k in klo..=khi {
                        if t1 {
                            f1[k] = f1[k].min(f);
                        }
                        if t2 {
                            f2[k] = f2[k].min(f);
                        }
                    }
                }
            }
            local1.iter_mut().zip(&f1).for_each(|(g, f)| *g *= f);
            local2.iter_mut().zip(&f2).for_each(|(g, f)| *g *= f);
        } else {
            let step = (TARGET_USE / limit_use.max().max(1.0 + 1e-3)).powf(power);
            local1.iter_mut().for_each(|g| *g *= step);
            local2.iter_mut().for_each(|g| *g *= step);
        }
        let cl = cb.tightened_per_point_by_order(&local1, &local2);
        match solve_checked(&cl, gamma, p) {
            Ok((l, g, k, _)) => {
                base = l;
                gamma = g;
                *solves += k;
            }
            Err(e) => return Err(format!("{last}; the base law slowed again gave none ({e})")),
        }
    }
    Err(last)
}

#[cfg(test)]
mod closed_loop_tests {
    use super::*;

    /// The default boom's column end pose: closed-loop modes of the
    /// nominal boom and of `EI` x 0.64 and x 1.44 (`pose`).
    const COLUMN: [(f64, f64); 6] = [
        (0.427, 0.649),
        (0.958, 0.476),
        (0.408, 0.475),
        (0.809, 0.394),
        (0.399, 0.729),
        (1.090, 0.547),
    ];

    fn worst(sh: &Shaper, poles: &[(f64, f64)]) -> f64 {
        poles
            .iter()
            .map(|&(f, z)| sh.worst_residual(f, CLOSED_LOOP_BAND, z))
            .fold(0.0, f64::max)
    }

    #[test]
    fn poles_are_checked_and_capped() {
        assert!(ClosedLoopPoles::new(&[]).is_none());
        assert!(ClosedLoopPoles::new(&[(0.4, 0.5), (0.0, 0.5)]).is_none());
        assert!(ClosedLoopPoles::new(&[(0.4, 1.0)]).is_none());
        assert!(ClosedLoopPoles::new(&[(0.4, -0.1)]).is_none());
        assert!(ClosedLoopPoles::new(&[(f64::NAN, 0.1)]).is_none());
        let p = ClosedLoopPoles::new(&COLUMN).unwrap();
        assert_eq!(p.poles(), &COLUMN[..]);
        let many = vec![(0.5, 0.1); MAX_CLOSED_LOOP_POLES + 3];
        assert_eq!(
            ClosedLoopPoles::new(&many).unwrap().poles().len(),
            MAX_CLOSED_LOOP_POLES
        );
        let o = ShapedOptions {
            closed_loop: Some(p),
            ..Default::default()
        };
        assert!(o.validate().is_ok());
    }

    /// The default boom's wall end pose (`pose`, as [`COLUMN`]): the
    /// second modes damp at 0.10-0.12, the first off-nominal one at 0.26.
    const WALL: [(f64, f64); 6] = [
        (0.435, 0.35),
        (1.538, 0.11),
        (0.363, 0.26),
        (1.260, 0.10),
        (0.505, 0.44),
        (1.789, 0.12),
    ];

    /// Shortest span among `cands` whose [`closed_loop_score`] on `p`
    /// reaches [`RESIDUAL_TARGET`].
    fn shortest(cands: &[Shaper], p: &ClosedLoopPoles) -> f64 {
        cands
            .iter()
            .filter(|s| closed_loop_score(s, p) <= RESIDUAL_TARGET)
            .map(Shaper::span)
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn off_nominal_well_damped_modes_are_scored_against_their_own_target() {
        let cands = |poles: &[(f64, f64)], f1e: f64, f2e: f64, f1lo: f64| {
            let mut c = shaper_candidates(f1e, Some(f2e), f1lo, f1e, 0.2, 0.02);
            c.extend(closed_loop_candidates(poles));
            c
        };
        // column: every mode damps at 0.39 or more, so the booms 20 % off
        // need a ratio of 0.3, the nominal one 0.2 (`shaped`'s kinds):
        // 1.44 s instead of 1.51 s with all at 0.2
        let mut c = cands(&COLUMN, 0.570, 0.910, 0.500);
        c.retain(closed_loop_kind);
        let all = ClosedLoopPoles::new(&COLUMN).unwrap();
        let split = ClosedLoopPoles::with_off_nominal(&COLUMN[..2], &COLUMN[2..]).unwrap();
        assert_eq!(split.poles(), all.poles());
        assert_eq!(split.nominal(), &COLUMN[..2]);
        assert_eq!(split.off_nominal(), &COLUMN[2..]);
        assert!(all.off_nominal().is_empty());
        let (a, b) = (shortest(&c, &all), shortest(&c, &split));
        assert!(b < 1.45 && a > b + 0.05, "all nominal {a} s, split {b} s");
        // a score of the split never exceeds the all-nominal one, and is
        // at least the nominal modes' worst
        let to_nominal = RESIDUAL_TARGET / NOMINAL_TARGET;
        for s in c.iter().step_by(7) {
            let nom = to_nominal * worst(s, &COLUMN[..2]);
            let sc = closed_loop_score(s, &split);
            assert!(sc <= closed_loop_score(s, &all) + 1e-15 && sc >= nom - 1e-15);
        }
        // wall: the lightly damped off-nominal modes (the second ones, at
        // 0.10 and 0.12, and the softer boom's first, at 0.26) keep the
        // nominal target, the stiffer boom's first (0.44) is scored
        // against the off-nominal one
        let mut w = cands(&WALL, 0.475, 1.454, 0.475);
        let split = ClosedLoopPoles::with_off_nominal(&WALL[..2], &WALL[2..]).unwrap();
        let light = [WALL[0], WALL[1], WALL[2], WALL[3], WALL[5]];
        let damped = [WALL[4]];
        for s in w.iter().step_by(5) {
            let want = (to_nominal * worst(s, &light))
                .max(RESIDUAL_TARGET / OFF_NOMINAL_TARGET * worst(s, &damped));
            let sc = closed_loop_score(s, &split);
            assert!((sc - want).abs() <= 1e-12 * want, "{sc} vs {want}");
        }
        // the EI3 at 1.040 Hz the wall took with the 0.26 mode against the
        // off-nominal target leaves more than 0.2 on it and no longer
        // reaches the target; the shortest that does holds it at 0.2
        let soft = WALL[2];
        let ei3 = Shaper::ei3(1.040, 0.2, super::super::shaper::EI_TOLERANCE);
        assert!(ei3.worst_residual(soft.0, CLOSED_LOOP_BAND, soft.1) > 0.22);
        assert!(closed_loop_score(&ei3, &split) > RESIDUAL_TARGET);
        w.retain(closed_loop_kind);
        let span = shortest(&w, &split);
        assert!(span > ei3.span(), "{span} s");
        let best = w
            .iter()
            .find(|s| s.span() == span && closed_loop_score(s, &split) <= RESIDUAL_TARGET)
            .unwrap();
        assert!(best.worst_residual(soft.0, CLOSED_LOOP_BAND, soft.1) <= NOMINAL_TARGET);
    }

    /// The score as it was computed before the scoring could stop early:
    /// each mode's whole worst residual, scaled, the largest kept.
    fn score_in_full(sh: &Shaper, p: &ClosedLoopPoles) -> f64 {
        let nominal = p.nominal().iter().map(|&(f, z)| {
            sh.worst_residual(f, CLOSED_LOOP_BAND, z) * RESIDUAL_TARGET / NOMINAL_TARGET
        });
        let off = p.off_nominal().iter().map(|&(f, z)| {
            let own = if z < LIGHTLY_DAMPED {
                NOMINAL_TARGET
            } else {
                OFF_NOMINAL_TARGET
            };
            sh.worst_residual(f, CLOSED_LOOP_BAND, z) * RESIDUAL_TARGET / own
        });
        nominal.chain(off).fold(0.0, f64::max)
    }

    #[test]
    fn a_score_stopped_early_is_the_full_one_or_none() {
        for (poles, f1e, f2e) in [(&COLUMN, 0.570, 0.910), (&WALL, 0.475, 1.454)] {
            let p = ClosedLoopPoles::with_off_nominal(&poles[..2], &poles[2..]).unwrap();
            let mut c = shaper_candidates(f1e, Some(f2e), f1e, f1e, 0.2, 0.02);
            c.extend(closed_loop_candidates(poles));
            let (mut none, mut some) = (0, 0);
            for sh in &c {
                let full = score_in_full(sh, &p);
                // the same bits
                assert_eq!(closed_loop_score(sh, &p).to_bits(), full.to_bits());
                for limit in [0.05, RESIDUAL_TARGET, 0.3] {
                    match closed_loop_score_within(sh, &p, limit) {
                        Some(x) => {
                            assert_eq!(x.to_bits(), full.to_bits());
                            assert!(x <= limit);
                            some += 1;
                        }
                        None => {
                            assert!(full > limit, "{} {full} {limit}", sh.label());
                            none += 1;
                        }
                    }
                }
            }
            assert!(none > 0 && some > 0, "{none} {some}");
        }
    }

    #[test]
    fn closed_loop_candidates_reach_the_target_in_less_time() {
        // shortest span reaching the target on the closed-loop modes, from
        // the joints-held candidates alone and with the closed-loop ones
        let shortest = |c: &[Shaper]| {
            c.iter()
                .filter(|s| worst(s, &COLUMN) <= RESIDUAL_TARGET)
                .map(Shaper::span)
                .fold(f64::INFINITY, f64::min)
        };
        let held = shaper_candidates(0.570, Some(0.910), 0.500, 0.570, 0.2, 0.02);
        let mut both = held.clone();
        both.extend(closed_loop_candidates(&COLUMN));
        let (a, b) = (shortest(&held), shortest(&both));
        // 3.08 s (ZV 0.570 Hz * EI3 0.910 Hz) against 2.24 s (EI3 0.91 Hz
        // at zeta 0.2)
        assert!(
            b < 2.3 && a > 2.5,
            "joints-held {a} s, with closed-loop {b} s"
        );
        let cl = closed_loop_candidates(&COLUMN);
        assert!(cl.len() > 100);
        assert!(
            cl.iter()
                .all(|s| s.impulses.iter().all(|p| p.1 <= MAX_IMPULSE))
        );
        // the joints-held choice scored on the joints-held modes (EI3 at
        // 0.927 Hz), scored on the closed loop, falls short of the target
        let ei3 = Shaper::ei3(0.927, 0.02, super::super::shaper::EI_TOLERANCE);
        assert!(worst(&ei3, &COLUMN) > 1.3 * RESIDUAL_TARGET);
    }
}

#[cfg(test)]
mod window_rows_tests {
    use super::*;

    /// 4 m at speed 1 and acceleration 0.5, the acceleration bound dipping
    /// to `dip` over `s` in [0.5, 0.7] m, where the law still accelerates.
    fn dipping(dip: f64) -> Constraints {
        let n = 201;
        let grid: Vec<f64> = (0..n).map(|k| 4.0 * k as f64 / (n - 1) as f64).collect();
        crate::timing::tests::unit_rows(
            grid,
            1.0,
            |s| {
                if (0.5..=0.7).contains(&s) { dip } else { 0.5 }
            },
        )
    }

    #[test]
    fn window_rows_meet_a_dipping_acceleration_bound_without_a_retry() {
        let c = dipping(0.1);
        let (opt, gamma, _, _) = solve_checked(&c, 1.0, ProfileKind::Shaped).unwrap();
        let sh = Shaper::zvd(1.0, 0.02);
        // shaped as it is, the law breaks the dip: the mean of the base
        // law's s_ddot over the span takes in its 0.5 either side
        let naive = TimeLaw::shaped(opt.clone(), sh.impulses.clone());
        let (u, v) = evaluate(&c, &naive.check_samples());
        let v = v.expect("the naive shaped law breaks the dip");
        assert_eq!(v.constraint, "joint acceleration 1");
        assert!(u.max() > 2.0, "{}", u.max());
        let mut solves = 0;
        let plain = shape_within_limits(
            &c,
            &opt,
            gamma,
            &sh,
            ProfileKind::Shaped,
            &mut solves,
            false,
        )
        .expect("the local slow-down holds");
        assert!(plain.retries >= 1, "{}", plain.retries);
        let mut solves_w = 0;
        let windowed = shape_within_limits(
            &c,
            &opt,
            gamma,
            &sh,
            ProfileKind::Shaped,
            &mut solves_w,
            true,
        )
        .expect("the window rows hold");
        assert_eq!(windowed.retries, 0);
        assert!(windowed.limit_use.max() <= 1.0 + crate::timing::check::VIOLATION_TOLERANCE);
        // the window rows hold the base law to the dip's bound over the
        // span around it, so the law is no faster than the plain one's
        // first try and at most the whole span's worth of the dip slower
        let t_opt = opt.duration() + sh.span();
        assert!(
            windowed.law.duration() > t_opt,
            "{}",
            windowed.law.duration()
        );
        assert!(
            windowed.law.duration() < t_opt + 4.0,
            "{}",
            windowed.law.duration()
        );
    }
}

#[cfg(test)]
mod local_slowdown_tests {
    use super::*;
    use crate::timing::ConstraintKind;

    /// 4 m at speed 1 on a 201-point grid, one second-order row
    /// `s_ddot + hold` within `[hold - dec(s), hold + acc(s)]`: `acc` 0.5,
    /// dipping to 0.1 over each of `dips` (m), where the law still
    /// accelerates or already brakes; `dec` the given one or `acc`. With
    /// `hold = 0` the row is a joint acceleration; with `hold > 0` a force
    /// row holding a static load `hold` (its bounds scaled about it,
    /// [`Constraints::tightened`], its use measured from 0 as
    /// `lo <= 0 <= hi`): the same limits on `s_ddot`.
    fn dipping(hold: f64, dec: Option<f64>, dips: &[(f64, f64)]) -> Constraints {
        let n = 201;
        let grid: Vec<f64> = (0..n).map(|k| 4.0 * k as f64 / (n - 1) as f64).collect();
        let acc: Vec<f64> = grid
            .iter()
            .map(|&s| {
                if dips.iter().any(|d| (d.0..=d.1).contains(&s)) {
                    0.1
                } else {
                    0.5
                }
            })
            .collect();
        let mut c = Constraints::new(grid).unwrap();
        c.push_first_order(
            ConstraintKind::JointSpeed,
            "joint speed 1",
            &vec![1.0; n],
            &vec![-1.0; n],
            &vec![1.0; n],
        )
        .unwrap();
        let hi: Vec<f64> = acc.iter().map(|a| hold + a).collect();
        let lo: Vec<f64> = acc.iter().map(|a| hold - dec.unwrap_or(*a)).collect();
        c.push_second_order(
            ConstraintKind::Force,
            "force cylinder 1",
            &vec![1.0; n],
            &vec![0.0; n],
            &vec![hold; n],
            &lo,
            &hi,
        )
        .unwrap();
        c
    }

    /// The shaped law of `c` (ZVD at 1 Hz, span 1 s) kept within its
    /// limits by the local slow-downs: (retries, duration in s).
    fn local(c: &Constraints) -> (usize, f64) {
        let p = ProfileKind::Shaped;
        let (opt, gamma, _, _) = solve_checked(c, 1.0, p).unwrap();
        let sh = Shaper::zvd(1.0, 0.02);
        let mut solves = 0;
        let r = shape_within_limits(c, &opt, gamma, &sh, p, &mut solves, false)
            .expect("the local slow-down holds");
        let (u, v) = evaluate(c, &r.law.check_samples());
        assert!(v.is_none(), "{:?}", u.worst_violation());
        (r.retries, r.law.duration())
    }

    /// A static load on the row (90 % of its bound at the dip) changes
    /// nothing of its limit on `s_ddot`, and the local slow-down takes the
    /// same rounds to the same law: the step is measured on the part of
    /// the excess above the holding value, about which the row's bounds
    /// are scaled (measured on the whole value, a 20 % excess of the
    /// dynamic part read as 2 %, and the rounds to hold it grew from 2 to
    /// 5).
    #[test]
    fn a_held_static_load_does_not_slow_the_local_slow_down() {
        let dip = [(0.5, 0.7)];
        let (r0, t0) = local(&dipping(0.0, Some(1.0), &dip));
        let (r1, t1) = local(&dipping(0.9, Some(1.0), &dip));
        assert!(r0 >= 1, "the shaped law breaks the dip: {r0}");
        assert_eq!(r1, r0, "rounds with the static load against without");
        // no slower (its use, measured from 0, takes the re-check's
        // tolerance on the whole load)
        assert!(t1 <= t0 * (1.0 + 1e-9), "{t1} s against {t0} s");
    }

    /// A row broken at two places far apart (more than the shaper's span)
    /// is slowed at both in each round: no more rounds than the worse
    /// alone (one excess per row, the worse, alternated between them).
    #[test]
    fn every_place_a_row_breaks_is_slowed_in_the_same_round() {
        let (a, b) = ((0.5, 0.7), (3.2, 3.4));
        let (ra, _) = local(&dipping(0.0, None, &[a]));
        let (rb, _) = local(&dipping(0.0, None, &[b]));
        let (r2, _) = local(&dipping(0.0, None, &[a, b]));
        assert!(ra >= 1 && rb >= 1, "each dip alone is broken: {ra}, {rb}");
        assert!(r2 <= ra.max(rb), "both {r2} rounds, alone {ra} and {rb}");
        // the two excesses are seen apart
        let c = dipping(0.0, None, &[a, b]);
        let (opt, _, _, _) = solve_checked(&c, 1.0, ProfileKind::Shaped).unwrap();
        let law = TimeLaw::shaped(opt, Shaper::zvd(1.0, 0.02).impulses);
        let samples = law.check_samples();
        let e = excesses(&c, &samples);
        let at = |d: (f64, f64)| {
            e.iter()
                .filter(|u| u.s > d.0 - 1.0 && u.s < d.1 + 1.0)
                .count()
        };
        assert!(at(a) >= 1 && at(b) >= 1, "{e:?}");
        let (u, _) = evaluate(&c, &samples);
        let worst = u.constraints.iter().map(|u| u.ratio).fold(0.0, f64::max);
        let most = e.iter().map(|u| u.ratio).fold(0.0, f64::max);
        assert_eq!(most, worst);
    }
}

#[cfg(test)]
mod pick_tests {
    use super::super::shaper::selection_order;
    use super::*;

    /// `pick_shortest` over `selection_order(spans, scores)` at `t_opt` 10 s,
    /// budget 15 %, target 0.1, the laws' durations `laws[k]` (`None`: the
    /// limits not held); the pick and the candidates re-checked, in order.
    fn pick(spans: &[f64], scores: &[f64], laws: &[Option<f64>]) -> (Pick, Vec<usize>) {
        pick_counted(spans, scores, laws, usize::MAX).0
    }

    /// [`pick`] with at most `entries` entries of the order, and the
    /// candidates scored (each scoring once).
    fn pick_counted(
        spans: &[f64],
        scores: &[f64],
        laws: &[Option<f64>],
        entries: usize,
    ) -> ((Pick, Vec<usize>), usize) {
        let scored = std::sync::atomic::AtomicUsize::new(0);
        let score = |k: usize, limit: f64| {
            scored.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            (scores[k] <= limit).then_some(scores[k])
        };
        let mut order = SelectionOrder::new(spans, &score, 10.0, 0.15, 0.1, entries);
        let mut asked = Vec::new();
        let p = pick_shortest(&mut order, spans, 10.0, &mut |k| {
            asked.push(k);
            laws[k]
        });
        ((p, asked), scored.into_inner())
    }

    /// The search as it ran over the whole of [`selection_order`], every
    /// candidate scored first: the reference [`pick_counted`] must match.
    fn pick_reference(
        spans: &[f64],
        scores: &[f64],
        laws: &[Option<f64>],
        entries: usize,
    ) -> (Pick, Vec<usize>) {
        let mut order = selection_order(spans, scores, 10.0, 0.15, 0.1);
        order.truncate(entries);
        let reaching = |k: usize| scores[k] <= 0.1;
        let t_opt = 10.0;
        let mut asked = Vec::new();
        let mut seen: Vec<(usize, Option<f64>)> = Vec::new();
        let mut within: Option<(usize, f64)> = None;
        let mut shortest: Option<(usize, f64)> = None;
        let (mut tried, mut failed, mut stopped) = (0, 0, false);
        for &(k, allowed) in &order {
            if let Some((b, d)) = within
                && (!(reaching(b) && reaching(k)) || t_opt * (1.0 + MIN_GAIN) + spans[k] >= d)
            {
                break;
            }
            let d = match seen.iter().find(|e| e.0 == k) {
                Some(e) => e.1,
                None => {
                    if shortest.is_some() && tried >= MAX_TRIED {
                        break;
                    }
                    if shortest.is_none() && failed >= MAX_FAILED {
                        stopped = true;
                        break;
                    }
                    tried += 1;
                    asked.push(k);
                    let d = laws[k];
                    failed += usize::from(d.is_none());
                    seen.push((k, d));
                    d
                }
            };
            let Some(d) = d else {
                continue;
            };
            if shortest.is_none_or(|s| d < s.1) {
                shortest = Some((k, d));
            }
            if d <= (1.0 + allowed) * t_opt * (1.0 + 1e-12) && within.is_none_or(|w| d < w.1) {
                within = Some((k, d));
                if !reaching(k) {
                    break;
                }
            }
        }
        let p = Pick {
            best: within.or(shortest).map(|b| b.0),
            tried,
            stopped,
        };
        (p, asked)
    }

    /// Random problems with equal spans, scores either side of the target,
    /// laws that fail, fit or exceed the cap: the lazily scored order picks
    /// as the fully scored one did, asks for the same re-checks, and gives
    /// [`selection_order`]'s entries when realised in full.
    #[test]
    fn the_lazy_order_picks_as_the_full_one() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut fewer, mut cases) = (0, 0);
        for case in 0..400 {
            let n = 1 + (next() * 40.0) as usize;
            // spans on a 0.1 s lattice (ties), some past the 3 s cap
            let spans: Vec<f64> = (0..n).map(|_| 0.1 * (next() * 40.0).floor()).collect();
            let scores: Vec<f64> = (0..n).map(|_| 0.2 * next()).collect();
            let laws: Vec<Option<f64>> = spans
                .iter()
                .map(|&sp| {
                    let u = next();
                    (u > 0.2).then(|| 10.0 + sp + 4.0 * (u - 0.2) * next())
                })
                .collect();
            let entries = if case % 5 == 0 { 4 } else { usize::MAX };
            let (lazy, scored) = pick_counted(&spans, &scores, &laws, entries);
            assert_eq!(
                lazy,
                pick_reference(&spans, &scores, &laws, entries),
                "case {case}"
            );
            cases += 1;
            fewer += usize::from(scored < n);
            // realised in full: the entries of `selection_order`
            let score = |k: usize, limit: f64| (scores[k] <= limit).then_some(scores[k]);
            let mut order = SelectionOrder::new(&spans, &score, 10.0, 0.15, 0.1, usize::MAX);
            let mut all = Vec::new();
            while let Some(e) = order.next() {
                all.push(e);
            }
            let want: Vec<(usize, f64, bool)> = selection_order(&spans, &scores, 10.0, 0.15, 0.1)
                .into_iter()
                .map(|(k, a)| (k, a, scores[k] <= 0.1))
                .collect();
            assert_eq!(all, want, "case {case}");
            let mut order = SelectionOrder::new(&spans, &score, 10.0, 0.15, 0.1, entries);
            assert_eq!(order.len(), want.len().min(entries), "case {case}");
            assert_eq!(order.first(), want.first().map(|e| e.0), "case {case}");
        }
        // the point of it: most searches score fewer than all candidates
        assert!(2 * fewer > cases, "{fewer} of {cases}");
    }

    #[test]
    fn the_shortest_law_reaching_the_target_is_kept() {
        // 0 (span 1.0) is slowed to 11.45 s, within the budget (11.5 s);
        // 1 (span 1.2) holds unslowed, 11.2 s: the shorter law. 2 and 3
        // cannot beat it (at least 10 + span), 4 does not reach the target
        let spans = [1.0, 1.2, 1.3, 2.0, 0.2];
        let scores = [0.09, 0.08, 0.05, 0.01, 0.5];
        let laws = [Some(11.45), Some(11.2), Some(11.3), Some(12.0), Some(10.2)];
        let (p, asked) = pick(&spans, &scores, &laws);
        assert_eq!(p.best, Some(1));
        assert_eq!(asked, vec![0, 1]);
        assert!(!p.stopped);
        // over the budget: 0 slowed to 12.0 s (within the 30 % cap), 3
        // (span 1.6, past the budget's 1.5 s) to 11.8 s, kept, over budget
        let spans = [1.0, 2.5, 2.2, 1.6];
        let scores = [0.09; 4];
        let laws = [Some(12.0), Some(12.5), Some(12.2), Some(11.8)];
        let (p, asked) = pick(&spans, &scores, &laws);
        assert_eq!(p.best, Some(3));
        assert_eq!(asked, vec![0, 3]);
        // none reaching holds: the best score within the cap that does
        let spans = [1.0, 1.2, 0.5, 0.8];
        let scores = [0.09, 0.08, 0.3, 0.2];
        let laws = [None, None, Some(10.5), Some(10.8)];
        let (p, asked) = pick(&spans, &scores, &laws);
        assert_eq!(p.best, Some(3));
        assert_eq!(asked, vec![0, 1, 3]);
    }

    #[test]
    fn the_search_stops_after_six_candidates_none_of_which_holds() {
        let spans: Vec<f64> = (0..20).map(|k| 0.5 + 0.05 * k as f64).collect();
        let scores = vec![0.05; 20];
        let (p, asked) = pick(&spans, &scores, &[None; 20]);
        assert_eq!(p.best, None);
        assert!(p.stopped);
        assert_eq!(p.tried, MAX_FAILED);
        assert_eq!(asked, (0..MAX_FAILED).collect::<Vec<_>>());
        // the sixth holds unslowed (10 s + its span 0.75 s): kept, nothing
        // stopped, no longer span re-checked
        let mut laws = [None; 20];
        laws[MAX_FAILED - 1] = Some(10.75);
        let (p, asked) = pick(&spans, &scores, &laws);
        assert_eq!(p.best, Some(MAX_FAILED - 1));
        assert!(!p.stopped);
        assert_eq!(asked.len(), MAX_FAILED);
        // every law over the cap, each shorter than the last: at most
        // MAX_TRIED re-checked, the shortest of them kept
        let laws: Vec<Option<f64>> = (0..20).map(|k| Some(20.0 - 0.1 * k as f64)).collect();
        let (p, asked) = pick(&spans, &scores, &laws);
        assert_eq!(p.tried, MAX_TRIED);
        assert_eq!(p.best, Some(MAX_TRIED - 1));
        assert_eq!(asked.len(), MAX_TRIED);
    }
}
