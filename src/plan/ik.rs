//! Flexure-aware inverse kinematics along a path (the seed paper's "dynamic
//! converse problem"): joint angles for every resampled tip point at once.
//!
//! ## Problem
//!
//! Samples `k = 0 .. N-1` with targets `p_k` (m, inertial frame, model.md
//! section 1), uniform spacing `h` (m, mean spacing of the given points),
//! boom length `L` (m), characteristic energy `E_c = m_total g l_total` (J,
//! model.md section 8). With `alpha_0` fixed (the initial pose) the planner
//! solves
//!
//! ```text
//! min  w_m L/h   sum_{k>=1} (alpha_k - alpha_{k-1})^T W (alpha_k - alpha_{k-1})
//!    + w_s L^3/h^3 sum_k |alpha_{k+1} - 2 alpha_k + alpha_{k-1}|^2
//!    + w_f h/E_c  sum_{k>=1} E_flex(alpha_k)
//! s.t. tip(alpha_k) = p_k                                   (within tol_position)
//!      theta_n(alpha_k) = phi_k                             where phi_k is given
//!      lo_i <= alpha_k,i <= hi_i                            (joint limits intersected with stroke limits)
//!      Y(o_j(alpha_k)) >= ground_y + clearance, j = 2 .. n   (joints; o_1 is the fixed base,
//!                                                          the tip is on the path, above ground_y)
//! ```
//!
//! The scale factors make the three terms discretisations of
//! `L int |alpha'|_W^2 ds`, `L^3 int |alpha''|^2 ds` and `int E_flex ds / E_c`
//! (dimensionless, independent of the resample spacing).
//!
//! - [`PlannerKind::Flex`] (default): `tip`, `o_j` and `theta_n` are those of
//!   the static deflected boom `(alpha, q_s(alpha))` (model.md section 5) and
//!   `E_flex = 1/2 q_s^T K q_s`; their derivatives go through the implicit
//!   function theorem `dq_s/dalpha = -H_qq^{-1} H_qalpha` (closed-form
//!   potential Hessian, see `reduced`).
//! - [`PlannerKind::Rigid`]: the rigid boom (`q = 0`), no flexure term.
//! - `phi` is `theta_n`, the absolute angle of the last link's base frame
//!   (model.md section 1: `sum_k alpha_k + sum_{k<n} psi_k`; for the rigid
//!   planner `sum_k alpha_k`), not the tip tangent.
//! - `W` (diagonal) weights proximal joints more: `W_i` is the moment of
//!   inertia about joint `i` of every mass point distal of it on the
//!   straightened boom, `W_i = sum_{P beyond joint i} m_P d_iP^2`, normalised
//!   so that `max_i W_i = 1` (see [`joint_weights`]).
//!
//! ## Method
//!
//! 1. Initial pose: `alpha_start` projected onto `p_0`, or the best of three
//!    starts around the neutral pose (mid-range of the limits), each projected
//!    onto `p_0` and then minimising `neutral_weight |alpha - alpha_N|_W^2 +
//!    w_f E_flex / E_c` (the same SQP with one sample).
//! 2. Warm start: sample by sample, the pose nearest (in `W`) to the previous
//!    one with the tip on `p_k` (damped minimum-norm Newton, limits and
//!    clearance held). A sample that cannot be reached this way is reported
//!    as [`crate::Error::Infeasible`] with what binds. Paths of at least 81
//!    samples without `phi` are first solved on up to 51 evenly spaced points
//!    and interpolated (see [`coarse_start`]); samples the interpolation does
//!    not reach fall back to the previous sample's pose, with the same
//!    report.
//! 3. SQP (Nocedal & Wright, Numerical Optimization, 2nd ed., ch. 18):
//!    each iteration solves the whole path's QP (tip and `phi` rows
//!    linearised, exact Hessian of the quadratic terms, Gauss-Newton Hessian
//!    `X^T K X` of `E_flex`, multiplier-weighted rigid-chain curvature of the
//!    constraints) reduced to the per-sample null space of the equality rows
//!    and solved by Clarabel (see `qp`); the reduced Hessian is kept
//!    positive definite, so every step is a descent direction. A
//!    backtracking (Armijo) line search follows in which every trial is
//!    projected back onto the path, so iterates stay feasible; the merit is
//!    `f + lambda^T c` (`c` the tip residuals of the projections).
//!    Converged when the QP's predicted decrease `-(g^T d + 1/2 d^T H d)` is
//!    below `tol_objective |f|` or its step below `tol_step`, each only when
//!    the QP was solved with every row (a KKT point of the path problem to
//!    that tolerance).

mod qp;
mod search;
mod sqp;
mod walk;

use crate::config::{BoomSpec, PlannerWeights};
use crate::geometry::CylinderGeometry;
use crate::model::Model;
use rayon::prelude::*;
use sqp::{Binding, Costs, Ctx, Duals, Outcome, Sample, Stats, Target};
use std::time::Instant;
pub use walk::{Dead, WALK_STEP, branch_poses, step, walk, walk_backed_up, walk_branches};

/// Which tip the planner puts on the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlannerKind {
    /// The static deflected tip (model.md section 5), flexure energy in the cost.
    #[default]
    Flex,
    /// The rigid tip (`q = 0`), no flexure term (the baseline).
    Rigid,
}

impl PlannerKind {
    /// `"flex"` or `"rigid"` (the `--planner` values of interface.md).
    pub fn name(&self) -> &'static str {
        match self {
            PlannerKind::Flex => "flex",
            PlannerKind::Rigid => "rigid",
        }
    }
}

/// How the SQP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    /// The QP's step below `tol_step` or its predicted decrease below
    /// `tol_objective |f|` (a KKT point to that tolerance), every sample on
    /// the path.
    Converged,
    /// `max_iterations` reached; the samples are still on the path (feasible).
    MaxIterations,
    /// A QP's linearised constraints had no solution; the last feasible
    /// iterate is returned.
    Infeasible,
    /// The QP solver failed numerically, or no step along a descent
    /// direction decreased the merit; the last feasible iterate is
    /// returned.
    NumericalError,
}

/// Planner settings. Defaults ([`PlannerSettings::new`]): weights
/// `motion = 1, flexure = 1, smooth = 0.1`, no joint limits, `ground_y =
/// -inf` (no clearance constraint), `clearance = 0`, `tol_position = 1e-4`
/// m, `tol_phi = 1e-6` rad, `tol_step = 1e-6` rad, `tol_objective = 1e-8`,
/// `max_iterations = 50`,
/// `neutral_weight = 0.1`, `W` from [`joint_weights`], neutral pose at the
/// middle of the joint ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    /// Cost weights `w_m`, `w_f`, `w_s` (>= 0, `motion > 0`).
    pub weights: PlannerWeights,
    /// rad, `[lo, hi]` per joint (relative angles), already intersected with
    /// the stroke-implied ranges and shrunk by `joint_margin`; infinite
    /// bounds allowed. Every planned sample, the first-pose search and the
    /// continuation keep within these.
    pub joint_limits: Vec<[f64; 2]>,
    /// rad, how far `joint_limits` lie inside the boom's own ranges
    /// (`[planner] joint_margin`): the room left to the tracking's
    /// overshoot past a planned pose. An `alpha_start` in that band is
    /// moved onto `joint_limits`.
    pub joint_margin: f64,
    /// m, ground height.
    pub ground_y: f64,
    /// m, least height above `ground_y` of the joints `o_2 .. o_n`.
    pub clearance: f64,
    /// m, largest distance of the planned tip from its path point (< 1 mm).
    pub tol_position: f64,
    /// rad, largest `|theta_n - phi|` where `phi` is given.
    pub tol_phi: f64,
    /// rad, SQP stops when the largest component of the QP's step falls
    /// below this.
    pub tol_step: f64,
    /// SQP also stops when the QP predicts a relative decrease of the
    /// objective, `-(g^T d + 1/2 d^T H d) / |f|`, below this.
    pub tol_objective: f64,
    /// SQP iteration limit.
    pub max_iterations: usize,
    /// rad, optional initial joint angles (projected onto the first point).
    pub alpha_start: Option<Vec<f64>>,
    /// rad, optional neutral pose for the initial-pose solve.
    pub neutral: Option<Vec<f64>>,
    /// Weight of `|alpha_0 - alpha_N|_W^2` in the initial-pose solve.
    pub neutral_weight: f64,
    /// Optional joint weights `W` (> 0) replacing [`joint_weights`].
    pub joint_weights: Option<Vec<f64>>,
    /// Cylinders whose holding force ratios the plan keeps within
    /// `load_limit` (empty: no load rows).
    pub cylinders: Vec<CylinderLoad>,
    /// Largest holding force ratio of a planned pose,
    /// `limits.force_margin - planner.load_headroom` (infinite: none).
    pub load_limit: f64,
    /// Holding force ratio above which a point is refused
    /// (`limits.force_margin`; infinite: none). Where no pose meets
    /// `load_limit` but one meets this, the plan uses it.
    pub force_margin: f64,
}

/// What the planner needs of a cylinder: its joint, pin geometry and
/// available forces (model.md 6, 7b).
#[derive(Debug, Clone, PartialEq)]
pub struct CylinderLoad {
    /// 0-based joint the cylinder drives.
    pub joint: usize,
    /// Pin geometry.
    pub geometry: CylinderGeometry,
    /// N, available extending force `p_S A_A - p_T A_B` (> 0).
    pub extend_n: f64,
    /// N, available retracting force `p_S A_B - p_T A_A` (> 0).
    pub retract_n: f64,
}

impl PlannerSettings {
    /// Defaults for a boom with `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            weights: PlannerWeights::default(),
            joint_limits: vec![[f64::NEG_INFINITY, f64::INFINITY]; n],
            joint_margin: 0.0,
            ground_y: f64::NEG_INFINITY,
            clearance: 0.0,
            tol_position: 1e-4,
            tol_phi: 1e-6,
            tol_step: 1e-6,
            tol_objective: 1e-8,
            max_iterations: 50,
            alpha_start: None,
            neutral: None,
            neutral_weight: 0.1,
            joint_weights: None,
            cylinders: Vec::new(),
            load_limit: f64::INFINITY,
            force_margin: f64::INFINITY,
        }
    }

    /// From the boom file: `[planner]` weights and `alpha_start`, `ground_y`,
    /// `clearance`, and per joint the `joint_limits` key intersected with the
    /// range the cylinder's stroke allows ([`CylinderGeometry::joint_range`],
    /// on the branch containing the middle of `joint_limits`, else
    /// `alpha_start`, else 0), each finite bound moved `[planner]
    /// joint_margin` inwards.
    ///
    /// [`CylinderGeometry::joint_range`]: crate::geometry::CylinderGeometry::joint_range
    pub fn from_spec(spec: &BoomSpec) -> crate::Result<Self> {
        use crate::hydraulics::actuator::available_force;
        let cyls = crate::hydraulics::cylinders(spec)?;
        let n = spec.links.len();
        let mut s = Self::new(n);
        s.weights = spec.planner.weights;
        s.alpha_start = spec.planner.alpha_start.clone();
        s.ground_y = spec.ground_y;
        s.clearance = spec.clearance;
        s.load_limit = spec.limits.force_margin - spec.planner.load_headroom;
        s.force_margin = spec.limits.force_margin;
        if s.load_limit <= 0.0 {
            return Err(crate::Error::input(
                "boom",
                format!(
                    "key planner.load_headroom = {} leaves no holding force under limits.force_margin = {}",
                    spec.planner.load_headroom, spec.limits.force_margin
                ),
            ));
        }
        for (i, l) in spec.links.iter().enumerate() {
            let mut lim = l.joint_limits.unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
            if let Some(c) = &l.cylinder {
                let jc = cyls[i]
                    .as_ref()
                    .expect("a cylinder table gives a joint cylinder");
                let (extend_n, retract_n) = available_force(&jc.params);
                s.cylinders.push(CylinderLoad {
                    joint: i,
                    geometry: jc.geometry,
                    extend_n,
                    retract_n,
                });
                let geo = c.geometry();
                let aref = match l.joint_limits {
                    Some([a, b]) => 0.5 * (a + b),
                    None => s
                        .alpha_start
                        .as_ref()
                        .and_then(|v| v.get(i).copied())
                        .unwrap_or(0.0),
                };
                let r = geo.joint_range(aref).ok_or_else(|| {
                    crate::Error::input(
                        "boom",
                        format!(
                            "{}: key cylinder.length_range {:?} is not reached on a monotonic branch near alpha = {aref:.4} rad",
                            l.display_name(i),
                            c.length_range
                        ),
                    )
                })?;
                lim = [lim[0].max(r[0]), lim[1].min(r[1])];
                if lim[0] > lim[1] {
                    return Err(crate::Error::input(
                        "boom",
                        format!(
                            "{}: joint_limits {:?} and the cylinder's stroke range [{:.4}, {:.4}] rad do not overlap",
                            l.display_name(i),
                            l.joint_limits,
                            r[0],
                            r[1]
                        ),
                    ));
                }
            }
            let m = spec.planner.joint_margin;
            if m > 0.0 {
                // an infinite bound stays infinite
                let kept = [lim[0] + m, lim[1] - m];
                if kept[0] > kept[1] {
                    return Err(crate::Error::input(
                        "boom",
                        format!(
                            "{}: key planner.joint_margin = {m} rad leaves nothing of the joint's range [{:.4}, {:.4}] rad",
                            l.display_name(i),
                            lim[0],
                            lim[1]
                        ),
                    ));
                }
                lim = kept;
            }
            s.joint_limits[i] = lim;
        }
        s.joint_margin = spec.planner.joint_margin;
        Ok(s)
    }

    /// Check the settings for a boom with `n` joints.
    pub fn validate(&self, n: usize) -> crate::Result<()> {
        let bad = |k: &str, m: String| Err(crate::Error::input("planner", format!("{k}: {m}")));
        let w = &self.weights;
        if !(w.motion.is_finite() && w.motion > 0.0) {
            return bad(
                "weights.motion",
                format!("{} must be finite and > 0", w.motion),
            );
        }
        for (k, v) in [
            ("weights.flexure", w.flexure),
            ("weights.smooth", w.smooth),
            ("weights.load", w.load),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, format!("{v} must be finite and >= 0"));
            }
        }
        if !(self.joint_margin.is_finite() && self.joint_margin >= 0.0) {
            return bad(
                "joint_margin",
                format!("{} must be finite and >= 0", self.joint_margin),
            );
        }
        if self.joint_limits.len() != n {
            return bad(
                "joint_limits",
                format!("{} ranges for {n} joints", self.joint_limits.len()),
            );
        }
        for (i, l) in self.joint_limits.iter().enumerate() {
            if l[0].is_nan() || l[1].is_nan() || l[0] > l[1] {
                return bad(
                    "joint_limits",
                    format!("joint {}: {:?} is not a range", i + 1, l),
                );
            }
        }
        if self.ground_y.is_nan() || self.ground_y == f64::INFINITY {
            return bad("ground_y", format!("{}", self.ground_y));
        }
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return bad(
                "clearance",
                format!("{} must be finite and >= 0", self.clearance),
            );
        }
        if !(self.tol_position > 0.0 && self.tol_position < 1e-3) {
            return bad(
                "tol_position",
                format!("{} m must be in (0, 1 mm)", self.tol_position),
            );
        }
        if !(self.tol_phi > 0.0 && self.tol_phi.is_finite()) {
            return bad("tol_phi", format!("{} must be > 0", self.tol_phi));
        }
        if !(self.tol_objective > 0.0 && self.tol_objective < 1.0) {
            return bad(
                "tol_objective",
                format!("{} must be in (0, 1)", self.tol_objective),
            );
        }
        if !(self.tol_step > 0.0 && self.tol_step.is_finite()) {
            return bad("tol_step", format!("{} must be > 0", self.tol_step));
        }
        if !(self.neutral_weight.is_finite() && self.neutral_weight > 0.0) {
            return bad(
                "neutral_weight",
                format!("{} must be > 0", self.neutral_weight),
            );
        }
        for (k, v) in [
            ("alpha_start", &self.alpha_start),
            ("neutral", &self.neutral),
            ("joint_weights", &self.joint_weights),
        ] {
            if let Some(v) = v {
                if v.len() != n {
                    return bad(k, format!("{} values for {n} joints", v.len()));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return bad(k, "values must be finite".into());
                }
            }
        }
        if let Some(w) = &self.joint_weights
            && w.iter().any(|&x| x <= 0.0)
        {
            return bad("joint_weights", "values must be > 0".into());
        }
        if self.load_limit.is_nan() || self.load_limit <= 0.0 {
            return bad("load_limit", format!("{} must be > 0", self.load_limit));
        }
        for c in &self.cylinders {
            if c.joint >= n || !(c.extend_n > 0.0 && c.retract_n > 0.0) {
                return bad(
                    "cylinders",
                    format!(
                        "joint {}: needs a joint of the boom and forces > 0",
                        c.joint + 1
                    ),
                );
            }
        }
        Ok(())
    }
}

/// A planned path.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Planner used.
    pub kind: PlannerKind,
    /// rad, joint angles per sample.
    pub alpha: Vec<Vec<f64>>,
    /// Static coordinates `(alpha, q_s)` per sample (model ordering), for
    /// both planners.
    pub z_static: Vec<Vec<f64>>,
    /// m, static (deflected) tip per sample.
    pub tip_static: Vec<[f64; 2]>,
    /// m, rigid tip per sample.
    pub tip_rigid: Vec<[f64; 2]>,
    /// J, static elastic energy `1/2 q_s^T K q_s` per sample.
    pub elastic_energy: Vec<f64>,
    /// How the SQP ended.
    pub status: SolveStatus,
    /// SQP iterations (path-wide QPs solved).
    pub iterations: usize,
    /// Interior-point iterations of all QPs.
    pub qp_iterations: usize,
    /// m, largest distance of the planned tip (static for `flex`, rigid for
    /// `rigid`) from its path point.
    pub max_position_residual_m: f64,
    /// m, least height above `ground_y` of the joints `o_2 .. o_n` (planned
    /// model's positions) over all samples; infinite for a one-link boom.
    pub min_clearance_m: f64,
    /// s.
    pub wall_time_s: f64,
    /// Final objective value (dimensionless).
    pub objective: f64,
    /// Decrease of the objective the last QP predicted, `-(g^T d + 1/2 d^T
    /// H d)` (dimensionless, `>= 0`): the stationarity measure of the
    /// stopping rule.
    pub predicted_decrease: f64,
    /// QPs solved by Clarabel (an SQP iteration solves more than one when
    /// a row left out of the QP or held active has to be revised).
    pub qp_solves: usize,
    /// QPs whose multiplier-weighted constraint curvature made the reduced
    /// Hessian indefinite, so that it was shifted towards its positive
    /// part (inertia correction).
    pub inertia_corrections: usize,
    /// s, initial pose and warm start (before the path-wide SQP), the
    /// coarse level included.
    pub warm_start_time_s: f64,
    /// SQP iterations of the coarse level (0 when the path is too short
    /// for one).
    pub coarse_iterations: usize,
    /// s, building and solving the path-wide QPs, including
    /// `clarabel_time_s`.
    pub qp_time_s: f64,
    /// s, inside Clarabel (setup and interior-point iterations).
    pub clarabel_time_s: f64,
    /// What the caller should be told (the joint margin given up, say).
    pub warnings: Vec<String>,
    /// s, line searches (projections onto the path, objective).
    pub line_search_time_s: f64,
    /// Joint weights `W` used.
    pub joint_weights: Vec<f64>,
}

/// Joint weights `W_i = sum_{P beyond joint i} m_P d_iP^2 / max_j W_j`:
/// the moment of inertia (kg m^2) about joint `i` of every mass point of
/// links `i .. n` on the straightened boom (`d_iP` the distance along it),
/// normalised to a largest weight of 1 (floored at `1e-6`).
pub fn joint_weights(model: &Model) -> Vec<f64> {
    let n = model.n;
    let mut w = vec![0.0; n];
    for (i, wi) in w.iter_mut().enumerate() {
        let mut start = 0.0;
        for l in &model.links[i..] {
            for p in &l.points {
                let d = start + p.x;
                *wi += p.mass * d * d;
            }
            start += l.length;
        }
    }
    let m = w.iter().fold(0.0f64, |a, &b| a.max(b));
    if m > 0.0 {
        w.iter_mut().for_each(|v| *v = (*v / m).max(1e-6));
    } else {
        w.iter_mut().for_each(|v| *v = 1.0);
    }
    w
}

/// Where sample `k` is, for messages: the waypoint it sits on, or the
/// waypoints it lies between (0-based waypoint indices of path.csv's data rows).
fn location(k: usize, points: &[[f64; 2]], wpt: &[Option<usize>]) -> String {
    let p = points[k];
    if let Some(Some(w)) = wpt.get(k) {
        return format!("waypoint {w} ({:.3}, {:.3}) m", p[0], p[1]);
    }
    let before = (0..k).rev().find_map(|j| wpt.get(j).copied().flatten());
    let after = (k + 1..points.len()).find_map(|j| wpt.get(j).copied().flatten());
    match (before, after) {
        (Some(a), Some(b)) => format!(
            "path sample {k} ({:.3}, {:.3}) m between waypoints {a} and {b}",
            p[0], p[1]
        ),
        (Some(a), None) => format!(
            "path sample {k} ({:.3}, {:.3}) m after waypoint {a}",
            p[0], p[1]
        ),
        (None, Some(b)) => format!(
            "path sample {k} ({:.3}, {:.3}) m before waypoint {b}",
            p[0], p[1]
        ),
        (None, None) => format!("path sample {k} ({:.3}, {:.3}) m", p[0], p[1]),
    }
}

fn describe(b: &Binding, ctx: &Ctx, reach_note: &str) -> String {
    if let Some(e) = &b.statics {
        return format!("statics failed: {e}");
    }
    let mut parts = Vec::new();
    for &(i, up) in &b.limits {
        parts.push(format!(
            "joint {} at its {} limit {:.4} rad",
            i + 1,
            if up { "upper" } else { "lower" },
            if up { ctx.hi[i] } else { ctx.lo[i] }
        ));
    }
    for &j in &b.clearance {
        parts.push(format!(
            "clearance of joint {} (height held at {:.3} m)",
            j + 2,
            ctx.ymin
        ));
    }
    // with `phi` given the projection trades the tip against the last
    // link's angle: both misses are the certificate
    let stays = match b.phi_residual {
        Some(e) => format!(
            "the tip stays {:.4} m from the point and the last link {:.4} rad from phi",
            b.residual, e
        ),
        None => format!("the tip stays {:.4} m from the point", b.residual),
    };
    if parts.is_empty() {
        format!("out of reach{reach_note} ({stays})")
    } else {
        format!(
            "{} bind{} ({stays})",
            parts.join(", "),
            if parts.len() == 1 { "s" } else { "" },
        )
    }
}

/// Seeded starts of the per-sample search (besides the neutral variants
/// or the previous sample's pose).
const SEARCH_STARTS: usize = 16;

/// Seeded starts of the first pose's search before a refusal (the first
/// [`SEARCH_STARTS`] of them the same).
const WIDE_STARTS: usize = 64;

/// Whether sample `s` is within the holding-ratio limit (to 1e-6).
fn holds(ctx: &Ctx, s: &Sample) -> bool {
    ctx.cyl.is_empty()
        || !ctx.load_limit.is_finite()
        || sqp::worst_ratio(ctx, s).0 <= ctx.load_limit + 1e-6
}

/// The refusal with its certificate: no pose found by the per-sample
/// search holds sample `k` within the load limit.
fn no_pose_holds(
    k: usize,
    points: &[[f64; 2]],
    wpt: &[Option<usize>],
    least: &search::Least,
    ctx: &Ctx,
) -> crate::Error {
    let c = least.cylinder.map_or(0, |c| ctx.cyl[c].joint + 1);
    crate::Error::Infeasible(format!(
        "{}: no pose holds: the least any pose needs is {:.1} % of cylinder {c} \
         (holding cylinder {c} needs {:.1} % of its available force, above \
         limits.force_margin = {:.2})",
        location(k, points, wpt),
        100.0 * least.ratio,
        100.0 * least.ratio,
        ctx.force_margin
    ))
}

/// Warm start sample by sample from `first`: each sample projected from the
/// previous one; where that fails or the pose needs more than the load
/// limit, repaired by the per-sample search (seeded with the previous pose).
/// Errors name the sample and, for loads, the certificate.
fn continuation(
    ctx: &Ctx,
    first: Sample,
    targets: &[Target],
    points: &[[f64; 2]],
    wpt: &[Option<usize>],
) -> crate::Result<Vec<Sample>> {
    let np = targets.len();
    let mut samples = Vec::with_capacity(np);
    samples.push(first);
    for k in 1..np {
        let mut s = samples[k - 1].clone();
        let projected = sqp::project(ctx, &mut s, &targets[k]);
        if projected.is_err() || !holds(ctx, &s) {
            let mut seeds = vec![samples[k - 1].alpha.clone()];
            seeds.extend(search::starts(ctx, &[], SEARCH_STARTS, k as u64));
            match search::least_ratio(ctx, &targets[k], &seeds) {
                Ok(l) if l.ratio <= ctx.force_margin => {
                    // Join the pose found to the start by continuation
                    // backwards (the boom cannot jump between samples).
                    let mut back = vec![l.sample];
                    for j in (0..k).rev() {
                        let mut b = back[back.len() - 1].clone();
                        let ok = sqp::project(ctx, &mut b, &targets[j]).is_ok()
                            && sqp::worst_ratio(ctx, &b).0 <= ctx.force_margin + 1e-6;
                        if !ok
                            && projected.is_ok()
                            && sqp::worst_ratio(ctx, &s).0 <= ctx.force_margin
                        {
                            // The pose reached forwards is within the margin:
                            // keep it when the repair cannot be joined.
                            back.clear();
                            break;
                        }
                        if !ok {
                            let why = match &projected {
                                Err(b) => describe(b, ctx, " from the previous sample's pose"),
                                Ok(()) => {
                                    let (r, c) = sqp::worst_ratio(ctx, &s);
                                    format!(
                                        "the pose reached from the previous sample needs {:.1} % of cylinder {}",
                                        100.0 * r,
                                        c.map_or(0, |c| ctx.cyl[c].joint + 1)
                                    )
                                }
                            };
                            let (r, c) = sqp::worst_ratio(ctx, &back[0]);
                            let found = match c {
                                Some(c) => format!(
                                    "poses that hold it exist (the least needs {:.1} % of cylinder {})",
                                    100.0 * r,
                                    ctx.cyl[c].joint + 1
                                ),
                                None => "poses on the point exist".to_string(),
                            };
                            return Err(crate::Error::Infeasible(format!(
                                "{}: {why}; {found} but none joins the path's start without a jump",
                                location(k, points, wpt),
                            )));
                        }
                        back.push(b);
                    }
                    if !back.is_empty() {
                        back.reverse();
                        s = back.pop().expect("sample k");
                        samples.clear();
                        samples.extend(back);
                    }
                }
                Ok(_) if projected.is_ok() && sqp::worst_ratio(ctx, &s).0 <= ctx.force_margin => {}
                Ok(l) => return Err(no_pose_holds(k, points, wpt, &l, ctx)),
                Err(b) => {
                    return Err(crate::Error::Infeasible(format!(
                        "{}: {}",
                        location(k, points, wpt),
                        describe(
                            &projected.err().unwrap_or(b),
                            ctx,
                            " from the previous sample's pose"
                        )
                    )));
                }
            }
        }
        samples.push(s);
    }
    Ok(samples)
}

/// Points of the walked warm start ([`walked_start`]), as the generated
/// problems' certificate has.
const WALK_POINTS: usize = 30;

/// Longest tip travel between the walked start's points as a share of the
/// reach: more points than [`WALK_POINTS`] on long paths, so consecutive
/// poses can stay within [`WALK_STEP`]. 59 m 6-section boom, 127 m path:
/// at 30 points (4.4 m apart) the projection from one point to the next
/// jumps 0.78 rad and no walk goes on; at 116 (1.1 m) the walk over
/// several branches joins the whole path.
const WALK_SPACING: f64 = 0.02;

/// Most points of the walked start: with [`walk::BRANCHES`] poses and
/// [`BRANCH_SEARCH_STARTS`] seeded starts a point costs at most 20
/// least-ratio searches, so the walk over several branches is bounded at
/// 3000 searches (about 0.1 s a point on the 59 m boom).
const WALK_POINTS_MAX: usize = 150;

/// The last warm start, for when the continuation sample by sample and its
/// back-up both dead-end: the least-ratio walk ([`walk_backed_up`]) over
/// [`WALK_POINTS`] points or more ([`WALK_SPACING`], at most
/// [`WALK_POINTS_MAX`]) evenly spaced along the samples (from `first` when
/// it is fixed, else from the least-ratio pose at the first point, with the
/// back-up to other branches; where that dead-ends too, the walk over
/// several branches at once, [`walk_branches`]: a greedy walk drifts to
/// the edge of the poses that hold and can close there while another
/// branch goes on), its poses interpolated linearly onto every
/// sample and projected onto the sample's point (from the previous sample's
/// pose where that fails). The walk keeps consecutive poses within
/// [`WALK_STEP`] and each within the holding margin, within the load limit
/// wherever its searches find a pose there (the SQP keeps a sample's ratio
/// from growing, but does not lower one started above the limit), so the
/// start is continuous and near poses that hold; the path-wide SQP does
/// the rest. Where the walk over several branches ends, it walks again
/// backwards from the last point (a first point whose searches find only
/// poses past the margin is reached from the far end, as the certificate's
/// back-up does).
/// The walk's dead end (the certificate of a refusal) when it or a
/// projection fails; an empty message when the path has `phi`.
fn walked_start(
    model: &Model,
    settings: &PlannerSettings,
    ctx: &Ctx,
    targets: &[Target],
    first: Option<&Sample>,
) -> Result<Vec<Sample>, String> {
    let np = targets.len();
    if np < 2 || targets.iter().any(|t| t.phi.is_some()) {
        return Err(String::new());
    }
    let plen: f64 = targets
        .windows(2)
        .map(|w| (w[1].p[0] - w[0].p[0]).hypot(w[1].p[1] - w[0].p[1]))
        .sum();
    let fine = (plen / (WALK_SPACING * model.total_length())).ceil() as usize;
    let mc = fine.clamp(WALK_POINTS - 1, WALK_POINTS_MAX - 1).min(np - 1);
    let spacing = (np - 1) as f64 / mc as f64;
    let pts: Vec<[f64; 2]> = (0..=mc)
        .map(|j| {
            let x = j as f64 * spacing;
            let k = (x.floor() as usize).min(np - 2);
            let u = x - k as f64;
            let (a, b) = (targets[k].p, targets[k + 1].p);
            [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
        })
        .collect();
    let first_pose = match first {
        Some(f) => nearest_pose(model, settings, pts[0], &f.alpha),
        None => least_ratio_pose(model, settings, pts[0], &[], 24, 0),
    };
    let greedy = match first {
        Some(_) => walk(
            model,
            settings,
            &pts,
            first_pose.clone(),
            settings.load_limit,
        ),
        None => walk_backed_up(
            model,
            settings,
            &pts,
            first_pose.clone(),
            |pass| search::starts(ctx, &[], WALK_BACKUP_STARTS, 0x5eed_0000 + pass),
            |_| false,
            settings.load_limit,
        ),
    };
    let poses = match greedy {
        Ok(p) => p,
        Err(_) => {
            let fixed = first.is_some();
            let r = walk_branches(
                model,
                settings,
                &pts,
                first_pose.into_iter().collect(),
                |k| {
                    if fixed && k == 0 {
                        Vec::new()
                    } else {
                        search::starts(ctx, &[], BRANCH_SEARCH_STARTS, 0x5eed_1000 + k as u64)
                    }
                },
                settings.load_limit,
            );
            // The walk is symmetric in the direction of travel: where the
            // forward one ends (also at the first point, when the searches
            // there find no pose that holds), backwards from the poses
            // at the last point, unless the first pose is fixed.
            let r = match r {
                Err(d) if !fixed => {
                    let mut rev = pts.clone();
                    rev.reverse();
                    let last = least_ratio_pose(model, settings, rev[0], &[], 24, 0);
                    walk_branches(
                        model,
                        settings,
                        &rev,
                        last.into_iter().collect(),
                        |k| search::starts(ctx, &[], BRANCH_SEARCH_STARTS, 0x5eed_2000 + k as u64),
                        settings.load_limit,
                    )
                    .map(|mut p| {
                        p.reverse();
                        p
                    })
                    .map_err(|_| d)
                }
                r => r,
            };
            r.map_err(|d| {
                format!(
                    "the least-ratio walk over {} points, {} branches at once, ends at {}",
                    pts.len(),
                    walk::BRANCHES,
                    d.why
                )
            })?
        }
    };
    let mut samples: Vec<Sample> = Vec::with_capacity(np);
    for (k, t) in targets.iter().enumerate() {
        let x = k as f64 / spacing;
        let j = (x.floor() as usize).min(mc - 1);
        let u = x - j as f64;
        let a: Vec<f64> = (0..ctx.red.n)
            .map(|i| ((1.0 - u) * poses[j][i] + u * poses[j + 1][i]).clamp(ctx.lo[i], ctx.hi[i]))
            .collect();
        let mut s = Sample::new(ctx.red, &a);
        if sqp::project(ctx, &mut s, t).is_err() {
            let unjoined = || format!("the walked poses do not project onto sample {k}");
            s = samples.last().ok_or_else(unjoined)?.clone();
            sqp::project(ctx, &mut s, t).map_err(|_| unjoined())?;
        }
        // Between the walk's points the interpolated pose can need more
        // than the load limit where a pose nearby does not: the least-ratio
        // search from it, kept when within the step of the previous sample.
        if !holds(ctx, &s)
            && let Ok(l) = search::least_ratio(ctx, t, std::slice::from_ref(&s.alpha))
            && l.ratio < sqp::worst_ratio(ctx, &s).0
            && samples
                .last()
                .is_none_or(|p| step(&p.alpha, &l.sample.alpha) <= WALK_STEP)
        {
            s = l.sample;
        }
        samples.push(s);
    }
    Ok(samples)
}

/// First poses tried on other branches of the redundancy when the
/// continuation from the chosen one dead-ends (and as many last poses for
/// the backward walk).
const BACKUP_STARTS: usize = 8;

/// Seeded starts at either end of the walked start's back-up
/// ([`walk_backed_up`]), each polished into a first (last) pose on a
/// branch of its own: three times the certificate's 8, whose seeds differ,
/// so the branches the planner tries include more than the certificate
/// samples. Heavy seed 13 p131 (a line on a 6-section boom, certified at
/// 0.850): at 8 none of the walks got through and the walk over several
/// branches ended at point 27 both ways (least ratio 0.881); at 24 it plans
/// within the bar. Only reached where the continuation dead-ends.
const WALK_BACKUP_STARTS: usize = 24;

/// Seeded starts per point of the walk over several branches
/// ([`walk_branches`]) in the walked start.
const BRANCH_SEARCH_STARTS: usize = 8;

/// Two poses closer than this in every joint (rad) are the same branch.
const SAME_BRANCH: f64 = 0.05;

/// [`continuation`] from `first`; where that dead-ends (joints on their
/// limits with no continuous way on), again from up to [`BACKUP_STARTS`]
/// first poses on other branches of the redundancy (each the least-ratio
/// pose of a seeded start, within the holding margin, [`SAME_BRANCH`]
/// apart), then backwards from as many poses at the last point. The first
/// walk's error is returned when none joins the whole path; with
/// `first_fixed` (`planner.alpha_start` given) no other start is tried.
fn backed_up_continuation(
    ctx: &Ctx,
    first: Sample,
    targets: &[Target],
    points: &[[f64; 2]],
    wpt: &[Option<usize>],
    first_fixed: bool,
) -> crate::Result<Vec<Sample>> {
    let first_alpha = first.alpha.clone();
    let err = match continuation(ctx, first, targets, points, wpt) {
        Ok(s) => return Ok(s),
        Err(e) => e,
    };
    if first_fixed || targets.len() < 2 {
        return Err(err);
    }
    let branches = |k: usize, avoid: &[Vec<f64>]| -> Vec<Sample> {
        let mut out: Vec<Sample> = Vec::new();
        for a in search::starts(ctx, &[], 4 * BACKUP_STARTS, 1000 + k as u64) {
            if out.len() >= BACKUP_STARTS {
                break;
            }
            let Ok(l) = search::least_ratio(ctx, &targets[k], &[a]) else {
                continue;
            };
            let same = |b: &Vec<f64>| {
                b.iter()
                    .zip(&l.sample.alpha)
                    .all(|(x, y)| (x - y).abs() < SAME_BRANCH)
            };
            if l.ratio <= ctx.force_margin
                && !avoid.iter().any(same)
                && !out.iter().any(|s| same(&s.alpha))
            {
                out.push(l.sample);
            }
        }
        out
    };
    for s0 in branches(0, std::slice::from_ref(&first_alpha)) {
        if let Ok(s) = continuation(ctx, s0, targets, points, wpt) {
            return Ok(s);
        }
    }
    let rt: Vec<Target> = targets.iter().rev().copied().collect();
    let rp: Vec<[f64; 2]> = points.iter().rev().copied().collect();
    let rw: Vec<Option<usize>> = wpt.iter().rev().copied().collect();
    for sl in branches(targets.len() - 1, &[]) {
        if let Ok(mut s) = continuation(ctx, sl, &rt, &rp, &rw) {
            s.reverse();
            return Ok(s);
        }
    }
    Err(err)
}

/// Smoothing width of the positive part of the cylinders' work per interval
/// ([`sqp::work_term`]), as a share of `E_c h / L` (about the work of one
/// joint's holding torque over one interval).
const WORK_EPS: f64 = 1e-2;

/// Intervals of the coarse level (see [`coarse_start`]).
const COARSE_INTERVALS: usize = 50;

/// Fewest intervals of a coarse level (so paths of at least 81 samples get
/// one). Default boom, slab line, flex / rigid: 100 samples 17 / 15 ms
/// without, 8.5 / 5.8 ms with one of 24 intervals; 200 samples 38 / 18 ms
/// without, 18-23 / 13 ms with 49.
const COARSE_MIN_INTERVALS: usize = 20;

/// Coarse-to-fine start for paths without `phi` (`M` from
/// [`coarse_intervals`]): the same problem on `M + 1` points at
/// uniform spacing `h_c = h (N - 1) / M` along the polyline of the samples
/// (with the cost scales of `h_c`, so the same integrals), warm started
/// point by point and solved by the SQP; then every sample from the
/// piecewise cubic Hermite interpolation (Catmull-Rom tangents) of the
/// coarse joint angles, projected onto its point, and the multipliers
/// interpolated and scaled by `h / h_c` (a sample's multipliers are
/// integrals over its share of the path). The SQP on the samples then
/// starts within the discretisation error of the coarse solution, with its
/// curvature, and the large first steps, which meet hundreds of joint
/// limits, are taken on 51 points. Default boom, 500-sample slab line: 3 SQP
/// iterations on the samples after 6 on the coarse points, instead of 7 on
/// the samples; 25 intervals were too coarse (6 iterations on the samples).
/// The points are not a subset of the samples: 80 intervals of 499 samples
/// would mix strides of 6 and 7, which the smoothing term reads as
/// acceleration (the coarse level then stopped at 110 times its proper
/// objective).
///
/// `Ok(None)` when the path is too short, has `phi`, or a coarse point
/// cannot be reached point by point (the caller falls back to the warm
/// start sample by sample, which names what binds); `Err((k, binding))`
/// when sample `k` cannot be projected, neither from the interpolation nor
/// from sample `k - 1`.
#[allow(clippy::too_many_arguments)]
fn coarse_start(
    ctx: &Ctx,
    costs_c: &Costs,
    mc: usize,
    first: &Sample,
    targets: &[Target],
    settings: &PlannerSettings,
    duals: &mut Duals,
    stats: &mut Stats,
) -> Result<Option<Vec<Sample>>, (usize, Binding)> {
    let n = ctx.red.n;
    let np = targets.len();
    let spacing = (np - 1) as f64 / mc as f64;
    let ct: Vec<Target> = (0..=mc)
        .map(|j| {
            let x = j as f64 * spacing;
            let k = (x.floor() as usize).min(np - 2);
            let u = x - k as f64;
            let (a, b) = (targets[k].p, targets[k + 1].p);
            Target {
                p: [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])],
                phi: None,
            }
        })
        .collect();
    let mut cs = Vec::with_capacity(mc + 1);
    cs.push(first.clone());
    for j in 1..=mc {
        let mut s = cs[j - 1].clone();
        if sqp::project(ctx, &mut s, &ct[j]).is_err() {
            return Ok(None);
        }
        cs.push(s);
    }
    let mut cd = Duals::new(mc + 1, n);
    let _ = sqp::sqp(
        ctx,
        costs_c,
        &mut cs,
        &ct,
        settings.max_iterations,
        settings.tol_step,
        settings.tol_objective,
        &mut cd,
        stats,
    );
    // Prolongation.
    let tangent = |j: usize, i: usize| -> f64 {
        let (a, b) = (j.saturating_sub(1), (j + 1).min(mc));
        (cs[b].alpha[i] - cs[a].alpha[i]) / (b - a) as f64
    };
    let ratio = 1.0 / spacing;
    let mut fine: Vec<Sample> = Vec::with_capacity(np);
    fine.push(first.clone());
    for k in 1..np {
        let x = k as f64 / spacing;
        let j = (x.floor() as usize).min(mc - 1);
        let u = x - j as f64;
        let (h00, h10) = ((1.0 + 2.0 * u) * (1.0 - u).powi(2), u * (1.0 - u).powi(2));
        let (h01, h11) = (u * u * (3.0 - 2.0 * u), u * u * (u - 1.0));
        let near = if u < 0.5 { j } else { j + 1 };
        let mut s = cs[near].clone();
        let mut da = vec![0.0; n];
        for i in 0..n {
            let a = h00 * cs[j].alpha[i]
                + h10 * tangent(j, i)
                + h01 * cs[j + 1].alpha[i]
                + h11 * tangent(j + 1, i);
            s.alpha[i] = a.clamp(ctx.lo[i], ctx.hi[i]);
            da[i] = s.alpha[i] - cs[near].alpha[i];
        }
        sqp::predict_q(ctx, &mut s, &da);
        for c in 0..2 {
            duals.tip[k][c] = ratio * ((1.0 - u) * cd.tip[j][c] + u * cd.tip[j + 1][c]);
        }
        for i in 0..n {
            duals.clear[k * n + i] = ratio * cd.clear[near * n + i];
            duals.hi[k * n + i] = ratio * cd.hi[near * n + i];
            duals.lo[k * n + i] = ratio * cd.lo[near * n + i];
        }
        fine.push(s);
    }
    duals.valid = cd.valid;
    let tol_phi = 1e-3 * ctx.tol_phi;
    let ok: Vec<bool> = fine
        .par_iter_mut()
        .zip(targets.par_iter())
        .enumerate()
        .map(|(k, (s, t))| {
            k == 0 || sqp::project_to(ctx, s, t, sqp::TOL_LINE_SEARCH, tol_phi).is_ok()
        })
        .collect();
    for k in 1..np {
        if !ok[k] {
            let mut s = fine[k - 1].clone();
            sqp::project_to(ctx, &mut s, &targets[k], sqp::TOL_LINE_SEARCH, tol_phi)
                .map_err(|b| (k, b))?;
            fine[k] = s;
        }
    }
    Ok(Some(fine))
}

/// Intervals of the coarse level for `np` samples: `COARSE_INTERVALS`, at
/// most a quarter of the sample intervals, and none below
/// `COARSE_MIN_INTERVALS`.
fn coarse_intervals(np: usize) -> Option<usize> {
    let m = COARSE_INTERVALS.min(np.saturating_sub(1) / 4);
    (m >= COARSE_MIN_INTERVALS).then_some(m)
}

/// Plan joint angles for the resampled tip points `points` (m).
///
/// `phi[k]` (rad) optionally prescribes `theta_n` at sample `k` (see the
/// module doc); `waypoint_index[k]` is `Some(w)` when sample `k` is waypoint
/// `w` of the path file (used in messages; may be empty). Errors:
/// [`crate::Error::Input`] for inconsistent arguments or settings,
/// [`crate::Error::Infeasible`] naming the waypoint (index and coordinates)
/// and what binds (reach, a joint limit, a joint's clearance),
/// [`crate::Error::Numerical`] when the statics fail (buckling).
///
/// The plan keeps `settings.joint_limits` (the boom's ranges
/// `joint_margin` inside). Where no plan within them exists the path is
/// planned again on the boom's own ranges, and the plan carries a warning
/// naming where the kept ranges failed ([`Plan::warnings`]); a refusal then
/// is the one on the boom's own ranges.
pub fn plan(
    model: &Model,
    points: &[[f64; 2]],
    phi: Option<&[Option<f64>]>,
    waypoint_index: &[Option<usize>],
    settings: &PlannerSettings,
    kind: PlannerKind,
) -> crate::Result<Plan> {
    let m = settings.joint_margin;
    match plan_within(model, points, phi, waypoint_index, settings, kind) {
        Err(crate::Error::Infeasible(why)) if m > 0.0 => {
            let own = PlannerSettings {
                joint_limits: settings
                    .joint_limits
                    .iter()
                    .map(|l| [l[0] - m, l[1] + m])
                    .collect(),
                joint_margin: 0.0,
                ..settings.clone()
            };
            let mut pl = plan_within(model, points, phi, waypoint_index, &own, kind)?;
            pl.warnings.push(format!(
                "the joints cannot keep planner.joint_margin = {m} rad inside their ranges ({why}); planned on the ranges themselves"
            ));
            Ok(pl)
        }
        r => r,
    }
}

/// [`plan`] within `settings.joint_limits`.
fn plan_within(
    model: &Model,
    points: &[[f64; 2]],
    phi: Option<&[Option<f64>]>,
    waypoint_index: &[Option<usize>],
    settings: &PlannerSettings,
    kind: PlannerKind,
) -> crate::Result<Plan> {
    let start = Instant::now();
    let n = model.n;
    settings.validate(n)?;
    let np = points.len();
    if np == 0 {
        return Err(crate::Error::input("path", "no path points to plan"));
    }
    if let Some(k) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(crate::Error::input(
            "path",
            format!("path sample {k} is not finite"),
        ));
    }
    if let Some(ph) = phi {
        if ph.len() != np {
            return Err(crate::Error::input(
                "path",
                format!("{} phi values for {np} path samples", ph.len()),
            ));
        }
        if let Some(k) = ph.iter().position(|v| v.is_some_and(|x| !x.is_finite())) {
            return Err(crate::Error::input(
                "path",
                format!("phi of path sample {k} is not finite"),
            ));
        }
    }
    if !waypoint_index.is_empty() && waypoint_index.len() != np {
        return Err(crate::Error::input(
            "path",
            format!(
                "{} waypoint indices for {np} path samples",
                waypoint_index.len()
            ),
        ));
    }
    let flex = kind == PlannerKind::Flex && model.n_modal() > 0 && model.gravity > 0.0;
    let red = &model.reduced;
    let bx = SearchBox::new(model, settings);
    let (w, lo, hi) = (&bx.w, &bx.lo, &bx.hi);
    let ctx = bx.ctx(model, settings, flex);
    let targets: Vec<Target> = (0..np)
        .map(|k| Target {
            p: points[k],
            phi: phi.and_then(|ph| ph[k]),
        })
        .collect();
    // Up-front checks with clear messages.
    let reach = model.total_length();
    for (k, p) in points.iter().enumerate() {
        let d = (p[0] - model.base[0]).hypot(p[1] - model.base[1]);
        if d > reach * (1.0 + 1e-12) {
            return Err(crate::Error::Infeasible(format!(
                "{}: out of reach, {d:.3} m from the base, the boom is {reach:.3} m long",
                location(k, points, waypoint_index)
            )));
        }
        if p[1] < settings.ground_y - 1e-9 {
            return Err(crate::Error::Infeasible(format!(
                "{}: the point is below the ground, ground_y = {:.3} m",
                location(k, points, waypoint_index),
                settings.ground_y
            )));
        }
    }
    // Path spacing and cost scales.
    let plen: f64 = points
        .windows(2)
        .map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]))
        .sum();
    let h = if np > 1 && plen > 0.0 {
        plen / (np - 1) as f64
    } else {
        1.0
    };
    let ec = model.characteristic_energy();
    let wts = settings.weights;
    let cf_path = if flex { wts.flexure * h / ec } else { 0.0 };
    let costs = Costs {
        cm: wts.motion * reach / h,
        cs: wts.smooth * reach.powi(3) / h.powi(3),
        cf: cf_path,
        cl: wts.load / ec,
        eps: WORK_EPS * ec * h / reach,
    };
    let mut stats = Stats::default();

    // 1. Initial pose.
    let neutral: Vec<f64> = match &settings.neutral {
        Some(v) => v.clone(),
        None => (0..n)
            .map(|i| {
                if lo[i].is_finite() && hi[i].is_finite() {
                    0.5 * (lo[i] + hi[i])
                } else {
                    0.0f64.clamp(lo[i], hi[i])
                }
            })
            .collect(),
    };
    let first_fixed = settings.alpha_start.is_some();
    let first = if let Some(a0) = &settings.alpha_start {
        // within the boom's own range it is moved onto the kept one
        let m = settings.joint_margin;
        for i in 0..n {
            if a0[i] < lo[i] - m || a0[i] > hi[i] + m {
                return Err(crate::Error::Infeasible(format!(
                    "alpha_start: joint {} = {:.4} rad is outside its limits [{:.4}, {:.4}] rad",
                    i + 1,
                    a0[i],
                    lo[i] - m,
                    hi[i] + m
                )));
            }
        }
        let a0: Vec<f64> = (0..n).map(|i| a0[i].clamp(lo[i], hi[i])).collect();
        let mut s = Sample::new(red, &a0);
        sqp::project(&ctx, &mut s, &targets[0]).map_err(|b| {
            crate::Error::Infeasible(format!(
                "{}: from alpha_start, {}",
                location(0, points, waypoint_index),
                describe(&b, &ctx, "")
            ))
        })?;
        s
    } else {
        let cost0 = Costs {
            cm: settings.neutral_weight,
            cs: 0.0,
            cf: if flex { wts.flexure / ec } else { 0.0 },
            // One pose does no work. Freeing the first pose to the path's
            // work (the plan solved once more backwards, the last pose held,
            // then forwards again) lowered the planned work but raised the
            // simulated `energy.cylinders_j` on the 42 m wall (1142 ->
            // 1254 kJ at weights.load 1, 1047 -> 1394 kJ at 10): the start
            // moves to where lowering the boom, which the counterbalance
            // valves meter at pilot pressure, does the path.
            cl: 0.0,
            eps: 1.0,
        };
        let mut best: Option<(f64, Sample)> = None;
        let mut last_bind = Binding::default();
        let mut variants = Vec::with_capacity(3);
        for variant in 0..3 {
            let a: Vec<f64> = (0..n)
                .map(|i| {
                    let span = if lo[i].is_finite() && hi[i].is_finite() {
                        0.25 * (hi[i] - lo[i])
                    } else {
                        0.5
                    };
                    let sgn = if i % 2 == 0 { 1.0 } else { -1.0 };
                    let off = match variant {
                        0 => 0.0,
                        1 => sgn * span,
                        _ => -sgn * span,
                    };
                    (neutral[i] + off).clamp(lo[i], hi[i])
                })
                .collect();
            variants.push(a.clone());
            let mut s = Sample::new(red, &a);
            if let Err(b) = sqp::project(&ctx, &mut s, &targets[0]) {
                last_bind = b;
                continue;
            }
            let mut pair = vec![Sample::new(red, &neutral), s];
            let mut st = Stats::default();
            let out = sqp::sqp(
                &ctx,
                &cost0,
                &mut pair,
                &targets[..1]
                    .iter()
                    .chain(&targets[..1])
                    .copied()
                    .collect::<Vec<_>>(),
                settings.max_iterations,
                settings.tol_step,
                settings.tol_objective,
                &mut Duals::new(2, n),
                &mut st,
            );
            let _ = out;
            let f = sqp::objective(&ctx, &cost0, &pair);
            let s = pair.pop().expect("two samples");
            // A start that holds beats one that does not.
            let better = match &best {
                None => true,
                Some((bf, bs)) => match (holds(&ctx, &s), holds(&ctx, bs)) {
                    (true, false) => true,
                    (false, true) => false,
                    _ => f < *bf,
                },
            };
            if better {
                best = Some((f, s));
            }
        }
        match best {
            Some((_, s)) if holds(&ctx, &s) => s,
            _ => {
                // Search the redundancy for a pose within every limit and
                // the holding margin; polish it like the starts above.
                let least = search::least_ratio(
                    &ctx,
                    &targets[0],
                    &search::starts(&ctx, &variants, SEARCH_STARTS, 0),
                )
                .map_err(|b| {
                    crate::Error::Infeasible(format!(
                        "{}: no initial pose from {} starts, {}",
                        location(0, points, waypoint_index),
                        variants.len() + SEARCH_STARTS,
                        describe(&b, &ctx, "")
                    ))
                })?;
                // A local search from 19 starts misses the poses that hold
                // on some booms: before refusing, a wider search, then the
                // least-ratio walk from either end of the path (the
                // generated problems' certificate), whose first pose holds.
                let least = if least.ratio > ctx.force_margin {
                    let wide = search::starts(&ctx, &variants, WIDE_STARTS, 0);
                    match search::least_ratio(&ctx, &targets[0], &wide) {
                        Ok(l) if l.ratio < least.ratio => l,
                        _ => least,
                    }
                } else {
                    least
                };
                let start = if least.ratio > ctx.force_margin {
                    match walked_start(model, settings, &ctx, &targets, None) {
                        Ok(mut ws)
                            if sqp::worst_ratio(&ctx, &ws[0]).0 <= ctx.force_margin + 1e-6 =>
                        {
                            ws.swap_remove(0)
                        }
                        _ => return Err(no_pose_holds(0, points, waypoint_index, &least, &ctx)),
                    }
                } else {
                    least.sample
                };
                let mut pair = vec![start.clone(), start];
                let _ = sqp::sqp(
                    &ctx,
                    &cost0,
                    &mut pair,
                    &[targets[0], targets[0]],
                    settings.max_iterations,
                    settings.tol_step,
                    settings.tol_objective,
                    &mut Duals::new(2, n),
                    &mut Stats::default(),
                );
                let _ = last_bind;
                pair.pop().expect("two samples")
            }
        }
    };

    // 2. Warm start: from the coarse level when the path is long, else
    //    sample by sample.
    //    Where that and its back-up dead-end, the walked start.
    let warm = |first: Sample| -> crate::Result<Vec<Sample>> {
        let r = backed_up_continuation(
            &ctx,
            first.clone(),
            &targets,
            points,
            waypoint_index,
            first_fixed,
        );
        r.or_else(|e| {
            walked_start(
                model,
                settings,
                &ctx,
                &targets,
                first_fixed.then_some(&first),
            )
            .map_err(|why| match e {
                crate::Error::Infeasible(m) if !why.is_empty() => {
                    crate::Error::Infeasible(format!("{m}; {why}"))
                }
                e => e,
            })
        })
    };
    let mut duals = Duals::new(np, n);
    let mut coarse_stats = Stats::default();
    let coarse = match coarse_intervals(np) {
        Some(mc) if phi.is_none_or(|ph| ph.iter().all(|v| v.is_none())) => {
            let hc = h * (np - 1) as f64 / mc as f64;
            let costs_c = Costs {
                cm: wts.motion * reach / hc,
                cs: wts.smooth * reach.powi(3) / hc.powi(3),
                cf: if flex { wts.flexure * hc / ec } else { 0.0 },
                cl: wts.load / ec,
                eps: WORK_EPS * ec * hc / reach,
            };
            coarse_start(
                &ctx,
                &costs_c,
                mc,
                &first,
                &targets,
                settings,
                &mut duals,
                &mut coarse_stats,
            )
        }
        _ => Ok(None),
    };
    let mut samples = match coarse {
        Ok(Some(s)) => s,
        Ok(None) => {
            duals = Duals::new(np, n);
            warm(first.clone())?
        }
        Err((k, b)) => {
            return Err(crate::Error::Infeasible(format!(
                "{}: {}",
                location(k, points, waypoint_index),
                describe(&b, &ctx, " from the previous sample's pose")
            )));
        }
    };

    let warm_start_time_s = start.elapsed().as_secs_f64();
    // 3. SQP over the whole path.
    let outcome = sqp::sqp(
        &ctx,
        &costs,
        &mut samples,
        &targets,
        settings.max_iterations,
        settings.tol_step,
        settings.tol_objective,
        &mut duals,
        &mut stats,
    );
    // Refusal only with a certificate: where a sample still needs more than
    // the load limit, search its redundancy; if a pose holds there, restart
    // from the continuation that repairs through it, else refuse with the
    // least ratio found.
    let mut outcome = outcome;
    if let Some(k) = (1..np).find(|&k| !holds(&ctx, &samples[k]))
        && (1..np).any(|k| sqp::worst_ratio(&ctx, &samples[k]).0 > ctx.force_margin)
    {
        let mut seeds = vec![samples[k].alpha.clone()];
        seeds.extend(search::starts(&ctx, &[], SEARCH_STARTS, k as u64));
        let least = search::least_ratio(&ctx, &targets[k], &seeds).map_err(|b| {
            crate::Error::Infeasible(format!(
                "{}: {}",
                location(k, points, waypoint_index),
                describe(&b, &ctx, "")
            ))
        })?;
        if least.ratio > ctx.force_margin {
            return Err(no_pose_holds(k, points, waypoint_index, &least, &ctx));
        }
        samples = warm(first)?;
        duals = Duals::new(np, n);
        outcome = sqp::sqp(
            &ctx,
            &costs,
            &mut samples,
            &targets,
            settings.max_iterations,
            settings.tol_step,
            settings.tol_objective,
            &mut duals,
            &mut stats,
        );
        if let Some(k) =
            (1..np).find(|&k| sqp::worst_ratio(&ctx, &samples[k]).0 > ctx.force_margin + 1e-6)
        {
            let (r, c) = sqp::worst_ratio(&ctx, &samples[k]);
            return Err(crate::Error::Infeasible(format!(
                "{}: the plan needs {:.1} % of cylinder {} where a pose within {:.1} % exists; \
                 the path-wide plan could not be joined through it",
                location(k, points, waypoint_index),
                100.0 * r,
                c.map_or(0, |c| ctx.cyl[c].joint + 1),
                100.0 * ctx.load_limit
            )));
        }
    }
    let status = match outcome {
        Outcome::Converged => SolveStatus::Converged,
        Outcome::MaxIterations => SolveStatus::MaxIterations,
        Outcome::NumericalError => SolveStatus::NumericalError,
        Outcome::QpInfeasible => SolveStatus::Infeasible,
    };

    // Output: static configuration for both planners, in chunks of
    // consecutive samples (the rigid planner's statics warm-start from the
    // previous sample's deflection; the flex planner's samples already hold
    // theirs).
    struct Out {
        alpha: Vec<f64>,
        zs: Vec<f64>,
        tip_static: [f64; 2],
        tip_rigid: [f64; 2],
        energy: f64,
        resid: f64,
        ymin: f64,
    }
    let outs: Vec<crate::Result<Vec<Out>>> = samples
        .par_chunks(32)
        .enumerate()
        .map(|(c, chunk)| {
            let mut sc = red.scratch();
            let mut ev = red.eval_buffers();
            let mut zq = vec![0.0; model.ndof];
            let mut prev: Option<Vec<f64>> = None;
            let mut out = Vec::with_capacity(chunk.len());
            for (j, s) in chunk.iter().enumerate() {
                let k = 32 * c + j;
                // rigid pose
                red.evaluate(&s.alpha, false, &mut zq, &mut sc, &mut ev)
                    .map_err(|e| crate::Error::Numerical(e.to_string()))?;
                let rigid_tip = ev.pts[n - 1];
                let rigid_min = ev.pts[..n.saturating_sub(1)]
                    .iter()
                    .map(|p| p[1])
                    .fold(f64::INFINITY, f64::min);
                // static pose
                let (zs, static_tip, static_min, e) = if flex {
                    let pts = &s.ev.pts;
                    let m = pts[..n.saturating_sub(1)]
                        .iter()
                        .map(|p| p[1])
                        .fold(f64::INFINITY, f64::min);
                    (s.z.clone(), pts[n - 1], m, s.ev.energy)
                } else {
                    let mut zs = zq.clone();
                    if let Some(p) = &prev {
                        for &qi in &red.qidx {
                            zs[qi] = p[qi];
                        }
                    }
                    red.evaluate(&s.alpha, true, &mut zs, &mut sc, &mut ev)
                        .map_err(|e| {
                            crate::Error::Numerical(format!(
                                "{}: statics: {e}",
                                location(k, points, waypoint_index)
                            ))
                        })?;
                    let m = ev.pts[..n.saturating_sub(1)]
                        .iter()
                        .map(|p| p[1])
                        .fold(f64::INFINITY, f64::min);
                    prev = Some(zs.clone());
                    (zs, ev.pts[n - 1], m, ev.energy)
                };
                let (tip, ymn) = if flex {
                    (static_tip, static_min)
                } else {
                    (rigid_tip, rigid_min)
                };
                out.push(Out {
                    alpha: s.alpha.clone(),
                    zs,
                    tip_static: static_tip,
                    tip_rigid: rigid_tip,
                    energy: e,
                    resid: (tip[0] - points[k][0]).hypot(tip[1] - points[k][1]),
                    ymin: ymn,
                });
            }
            Ok(out)
        })
        .collect();
    let mut out_alpha = Vec::with_capacity(np);
    let mut z_static = Vec::with_capacity(np);
    let mut tip_static = Vec::with_capacity(np);
    let mut tip_rigid = Vec::with_capacity(np);
    let mut energy = Vec::with_capacity(np);
    let mut resid: f64 = 0.0;
    let mut minclear = f64::INFINITY;
    for chunk in outs {
        for o in chunk? {
            resid = resid.max(o.resid);
            minclear = minclear.min(o.ymin - settings.ground_y);
            energy.push(o.energy);
            out_alpha.push(o.alpha);
            z_static.push(o.zs);
            tip_static.push(o.tip_static);
            tip_rigid.push(o.tip_rigid);
        }
    }
    Ok(Plan {
        kind,
        alpha: out_alpha,
        z_static,
        tip_static,
        tip_rigid,
        elastic_energy: energy,
        status,
        iterations: stats.iterations,
        qp_iterations: stats.qp_iterations,
        max_position_residual_m: resid,
        min_clearance_m: minclear,
        wall_time_s: start.elapsed().as_secs_f64(),
        objective: stats.objective,
        predicted_decrease: stats.decrease,
        qp_solves: stats.qp_solves,
        inertia_corrections: stats.inertia_corrections,
        warm_start_time_s,
        coarse_iterations: coarse_stats.iterations,
        qp_time_s: stats.qp_s,
        clarabel_time_s: stats.clarabel_s,
        warnings: Vec::new(),
        line_search_time_s: stats.line_search_s,
        joint_weights: w.clone(),
    })
}

/// The joint weights `W` (the file's or [`joint_weights`]) and the joint
/// box `[lo, hi]` (rad) of `settings`: what a [`Ctx`] borrows.
struct SearchBox {
    w: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl SearchBox {
    fn new(model: &Model, settings: &PlannerSettings) -> Self {
        Self {
            w: settings
                .joint_weights
                .clone()
                .unwrap_or_else(|| joint_weights(model)),
            lo: settings.joint_limits.iter().map(|l| l[0]).collect(),
            hi: settings.joint_limits.iter().map(|l| l[1]).collect(),
        }
    }

    /// The planner's context in this box: clearance `ground_y + clearance`,
    /// projection tolerances a hundredth of the planner's, the cylinders'
    /// load rows; `flex`: the static deflection on the tip.
    fn ctx<'a>(&'a self, model: &'a Model, settings: &'a PlannerSettings, flex: bool) -> Ctx<'a> {
        Ctx {
            red: &model.reduced,
            flex,
            w: &self.w,
            lo: &self.lo,
            hi: &self.hi,
            ymin: settings.ground_y + settings.clearance,
            tol: 0.01 * settings.tol_position,
            tol_phi: 0.01 * settings.tol_phi,
            cyl: &settings.cylinders,
            load_limit: settings.load_limit,
            force_margin: settings.force_margin.max(settings.load_limit),
        }
    }
}

/// A pose found by the per-sample least-ratio search (`search.rs`).
#[derive(Debug, Clone)]
pub struct LeastPose {
    /// rad, joint angles.
    pub alpha: Vec<f64>,
    /// m, joints `o_2 .. o_n` and the static tip (world frame, model.md 5).
    pub points: Vec<[f64; 2]>,
    /// Worst holding force ratio `max_c |F_c| / available_c` of the pose.
    pub ratio: f64,
    /// 0-based joint of the cylinder that needs `ratio`, if any.
    pub joint: Option<usize>,
}

/// The least-ratio pose with the static tip on `p` (m), searched from
/// `seeds` (rad) and `extra` seeded uniform starts in the joint box, inside
/// the joint limits and the clearance of `settings` (the search the planner
/// uses for its first pose, repairs and refusals). `None` when no start
/// reaches the point.
pub fn least_ratio_pose(
    model: &Model,
    settings: &PlannerSettings,
    p: [f64; 2],
    seeds: &[Vec<f64>],
    extra: usize,
    seed: u64,
) -> Option<LeastPose> {
    let bx = SearchBox::new(model, settings);
    let ctx = bx.ctx(model, settings, model.n_modal() > 0 && model.gravity > 0.0);
    let all = search::starts(&ctx, seeds, extra, seed);
    let l = search::least_ratio(&ctx, &Target { p, phi: None }, &all).ok()?;
    Some(LeastPose {
        alpha: l.sample.alpha.clone(),
        points: l.sample.ev.pts.clone(),
        ratio: l.ratio,
        joint: l.cylinder.map(|c| settings.cylinders[c].joint),
    })
}

/// The pose nearest (in `W`) to `from` (rad) with the static tip on `p`
/// (m), inside the joint limits and the clearance of `settings`: the
/// warm start's projection (module doc, step 2), with its worst holding
/// ratio. `None` when the projection does not reach the point.
pub fn nearest_pose(
    model: &Model,
    settings: &PlannerSettings,
    p: [f64; 2],
    from: &[f64],
) -> Option<LeastPose> {
    let bx = SearchBox::new(model, settings);
    let ctx = bx.ctx(model, settings, model.n_modal() > 0 && model.gravity > 0.0);
    let a: Vec<f64> = (0..from.len())
        .map(|i| from[i].clamp(bx.lo[i], bx.hi[i]))
        .collect();
    let mut s = Sample::new(ctx.red, &a);
    sqp::project(&ctx, &mut s, &Target { p, phi: None }).ok()?;
    let (ratio, c) = sqp::worst_ratio(&ctx, &s);
    Some(LeastPose {
        alpha: s.alpha.clone(),
        points: s.ev.pts.clone(),
        ratio,
        joint: c.map(|c| settings.cylinders[c].joint),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Least distance (rad) of any planned joint angle inside the boom's own
    /// ranges `lim` (negative: past one).
    fn least_inside(pl: &Plan, lim: &[[f64; 2]]) -> f64 {
        pl.alpha
            .iter()
            .flat_map(|a| a.iter().zip(lim))
            .map(|(x, l)| (x - l[0]).min(l[1] - x))
            .fold(f64::INFINITY, f64::min)
    }

    /// `planner.joint_margin` keeps every sample that far inside the boom's
    /// ranges. Seed 1 problem 134 (a line whose far end folds joint 1 up
    /// to its 1.5 rad limit): planned on the limits (margin 0) a sample
    /// sits on one; with the margin none comes within it.
    #[test]
    fn joint_margin_keeps_every_sample_inside_the_limits() {
        let mut p = crate::generate::problem(1, 134).unwrap();
        p.spec.planner.joint_margin = 0.0;
        let own = PlannerSettings::from_spec(&p.spec).unwrap().joint_limits;
        let (_, on) = p.plan().unwrap();
        let d0 = least_inside(&on, &own);
        assert!(d0.abs() < 1e-6, "margin 0: least distance {d0} rad");
        let m = 0.01;
        p.spec.planner.joint_margin = m;
        let kept = PlannerSettings::from_spec(&p.spec).unwrap();
        assert_eq!(kept.joint_margin, m);
        for (k, o) in kept.joint_limits.iter().zip(&own) {
            assert!((k[0] - o[0] - m).abs() < 1e-12 && (o[1] - k[1] - m).abs() < 1e-12);
        }
        let (_, inside) = p.plan().unwrap();
        let d = least_inside(&inside, &own);
        assert!(d >= m - 1e-9, "margin {m}: least distance {d} rad");
    }

    /// A margin that leaves nothing of a joint's range is refused naming
    /// the key.
    #[test]
    fn joint_margin_wider_than_a_range_is_refused() {
        let mut spec = crate::config::default_boom();
        spec.planner.joint_margin = 2.0;
        let e = PlannerSettings::from_spec(&spec).unwrap_err().to_string();
        assert!(e.contains("planner.joint_margin"), "{e}");
    }
}
