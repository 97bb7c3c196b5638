//! Constraints of the time law on a grid of the path parameter
//! (model.md sections 6, 7b; Pham & Pham 2018, section III).
//!
//! With the time law `s(t)`, `s_dot = ds/dt` (m/s), `s_ddot` (m/s^2) and
//! `x = s_dot^2` (m^2/s^2), every limit of the boom is written, at each grid
//! point `s_k`, in one of two forms:
//!
//! - **first order** (speeds, flows): `lo_k <= d_k s_dot <= hi_k`, with
//!   `lo_k <= 0 <= hi_k` (rest is always allowed). As `s_dot >= 0` this is
//!   the bound `x <= x_max,k = (hi_k / d_k)^2` if `d_k > 0`,
//!   `(lo_k / d_k)^2` if `d_k < 0`, none if `d_k = 0`.
//! - **second order** (accelerations, forces):
//!   `lo_k <= a_k s_ddot + b_k s_dot^2 + c_k <= hi_k`, linear in `(s_ddot, x)`.
//!
//! Bounds may be infinite (one-sided limits). Each constraint has a name used
//! in every report and error ("stroke speed joint 3 (extend)", "pump flow",
//! "joint acceleration 2", "tip speed", "force cylinder 1") and a
//! [`ConstraintKind`], given by the caller, for the per-kind summaries of [`super::LimitUse`].

use super::path::JointPath;
use crate::geometry::CylinderGeometry;
use crate::{Error, Result};

/// What a constraint limits; used to summarise use ratios per kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ConstraintKind {
    /// Cylinder stroke speed `y' = r(alpha) alpha' s_dot` (m/s).
    StrokeSpeed,
    /// Joint speed `alpha' s_dot` (rad/s).
    JointSpeed,
    /// Shared pump flow (m^3/s).
    Flow,
    /// Joint acceleration `alpha' s_ddot + alpha'' s_dot^2` (rad/s^2).
    Acceleration,
    /// Tip speed `|d tip / ds| s_dot` (m/s).
    TipSpeed,
    /// Cylinder force (N), from the inverse dynamics (model.md 7b).
    Force,
    /// Anything else a caller pushes.
    Other,
}

/// Name of joint `joint`'s (0-based) stroke-speed row of
/// [`Constraints::from_limits`]: "stroke speed joint 3 (extend)" or
/// "(retract)".
pub fn stroke_speed_name(joint: usize, extend: bool) -> String {
    let dir = if extend { "extend" } else { "retract" };
    format!("stroke speed joint {} ({dir})", joint + 1)
}

/// `lo_k <= d_k s_dot <= hi_k` at every grid point `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrder {
    /// Name used in reports.
    pub name: String,
    /// Kind for the summaries.
    pub kind: ConstraintKind,
    /// Coefficient `d_k` (unit of the limited quantity per m/s).
    pub d: Vec<f64>,
    /// Lower bound (`<= 0`, may be `-inf`).
    pub lo: Vec<f64>,
    /// Upper bound (`>= 0`, may be `+inf`).
    pub hi: Vec<f64>,
}

impl FirstOrder {
    /// Upper bound on `x = s_dot^2` at grid point `k` (m^2/s^2; `+inf` when
    /// unbounded).
    pub fn x_max(&self, k: usize) -> f64 {
        let d = self.d[k];
        let v = if d > 0.0 {
            self.hi[k] / d
        } else if d < 0.0 {
            self.lo[k] / d
        } else {
            f64::INFINITY
        };
        v * v
    }
}

/// `lo_k <= a_k s_ddot + b_k s_dot^2 + c_k <= hi_k` at every grid point `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrder {
    /// Name used in reports.
    pub name: String,
    /// Kind for the summaries.
    pub kind: ConstraintKind,
    /// Coefficient of `s_ddot`.
    pub a: Vec<f64>,
    /// Coefficient of `s_dot^2`.
    pub b: Vec<f64>,
    /// Constant term (e.g. the static holding force).
    pub c: Vec<f64>,
    /// Lower bound (may be `-inf`).
    pub lo: Vec<f64>,
    /// Upper bound (may be `+inf`).
    pub hi: Vec<f64>,
}

/// Reference value of a bound interval `[lo, hi]` from which use ratios and
/// tightening are measured: 0 when `lo <= 0 <= hi`; otherwise the midpoint,
/// or, with one bound infinite, twice the finite bound.
pub fn interval_center(lo: f64, hi: f64) -> f64 {
    if lo <= 0.0 && hi >= 0.0 {
        0.0
    } else if lo.is_finite() && hi.is_finite() {
        0.5 * (lo + hi)
    } else if lo.is_finite() {
        2.0 * lo
    } else {
        2.0 * hi
    }
}

/// Use ratio of `value` against `[lo, hi]`: `(value - m) / (bound - m)` with
/// `m` = [`interval_center`] and `bound` the side `value` lies on; 1 on the
/// bound, above 1 outside, 0 at `m` (and 0 towards an infinite bound).
pub fn use_ratio(value: f64, lo: f64, hi: f64) -> f64 {
    let m = interval_center(lo, hi);
    let bound = if value >= m { hi } else { lo };
    if !bound.is_finite() {
        return 0.0;
    }
    let span = bound - m;
    let dv = value - m;
    if span == 0.0 {
        if dv == 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        dv / span
    }
}

/// All constraints of one time-law problem, on a grid `s_0 < ... < s_N` (m).
/// The law starts and ends at rest (`s_dot = 0` at `s_0` and `s_N`).
#[derive(Debug, Clone, PartialEq)]
pub struct Constraints {
    grid: Vec<f64>,
    first: Vec<FirstOrder>,
    second: Vec<SecondOrder>,
    /// Bound on `x = s_dot^2` per grid point that the solver keeps and the
    /// re-check does not ([`Constraints::cap_speed`]; empty: none).
    x_cap: Vec<f64>,
    /// s, the duration of the jerk-limited end of the last deceleration
    /// ([`Constraints::ramp_stop`]; `None`: the law may stop with a step of
    /// `s_ddot`).
    stop_ramp: Option<f64>,
}

fn check_len(name: &str, what: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::input(
            "time-law constraints",
            format!("{name}: {what} has {} values, grid has {n}", v.len()),
        ));
    }
    if v.iter().any(|x| x.is_nan()) {
        return Err(Error::Numerical(format!("{name}: {what} has NaN")));
    }
    Ok(())
}

impl Constraints {
    /// An empty set on `grid` (m, strictly increasing, finite, >= 2 points).
    pub fn new(grid: Vec<f64>) -> Result<Self> {
        if grid.len() < 2 || grid.iter().any(|v| !v.is_finite()) {
            return Err(Error::input(
                "time-law constraints",
                "grid needs >= 2 finite points",
            ));
        }
        if let Some(k) = (1..grid.len()).find(|&k| grid[k] <= grid[k - 1]) {
            return Err(Error::input(
                "time-law constraints",
                format!("grid not strictly increasing at point {k}"),
            ));
        }
        Ok(Self {
            grid,
            first: Vec::new(),
            second: Vec::new(),
            x_cap: Vec::new(),
            stop_ramp: None,
        })
    }

    /// The grid `s_k` (m).
    pub fn grid(&self) -> &[f64] {
        &self.grid
    }

    /// Path length covered by the grid (m).
    pub fn length(&self) -> f64 {
        self.grid[self.grid.len() - 1] - self.grid[0]
    }

    /// The first-order constraints.
    pub fn first_order(&self) -> &[FirstOrder] {
        &self.first
    }

    /// The second-order constraints.
    pub fn second_order(&self) -> &[SecondOrder] {
        &self.second
    }

    /// Adds `lo_k <= d_k s_dot <= hi_k` of the given kind. Slices have one
    /// value per grid point; `lo <= 0 <= hi` is required. Returns the
    /// constraint's index.
    pub fn push_first_order(
        &mut self,
        kind: ConstraintKind,
        name: &str,
        d: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<usize> {
        let n = self.grid.len();
        check_len(name, "d", d, n)?;
        check_len(name, "lo", lo, n)?;
        check_len(name, "hi", hi, n)?;
        if let Some(k) = (0..n).find(|&k| !d[k].is_finite()) {
            return Err(Error::Numerical(format!(
                "{name}: coefficient not finite at grid point {k}"
            )));
        }
        if let Some(k) = (0..n).find(|&k| lo[k] > 0.0 || hi[k] < 0.0) {
            return Err(Error::input(
                "time-law constraints",
                format!(
                    "{name}: bounds [{}, {}] at grid point {k} exclude rest",
                    lo[k], hi[k]
                ),
            ));
        }
        self.first.push(FirstOrder {
            name: name.to_string(),
            kind,
            d: d.to_vec(),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
        });
        Ok(self.first.len() - 1)
    }

    /// Tightens first-order constraint `index` to `max(lo_k, lo_new_k) <= d_k
    /// s_dot <= min(hi_k, hi_new_k)` (one value per grid point, `lo_new <=
    /// 0 <= hi_new`, rest stays feasible).
    pub fn tighten_first_order(
        &mut self,
        index: usize,
        lo_new: &[f64],
        hi_new: &[f64],
    ) -> Result<()> {
        let n = self.grid.len();
        let row = self.first.get_mut(index).ok_or_else(|| {
            Error::Numerical(format!("first-order constraint {index} does not exist"))
        })?;
        check_len(&row.name, "lo", lo_new, n)?;
        check_len(&row.name, "hi", hi_new, n)?;
        if let Some(k) = (0..n).find(|&k| lo_new[k] > 0.0 || hi_new[k] < 0.0) {
            return Err(Error::input(
                "time-law constraints",
                format!(
                    "{}: bounds [{}, {}] at grid point {k} exclude rest",
                    row.name, lo_new[k], hi_new[k]
                ),
            ));
        }
        for k in 0..n {
            row.lo[k] = row.lo[k].max(lo_new[k]);
            row.hi[k] = row.hi[k].min(hi_new[k]);
        }
        Ok(())
    }

    /// Adds `lo_k <= a_k s_ddot + b_k s_dot^2 + c_k <= hi_k` of the given
    /// kind (e.g. [`ConstraintKind::Force`], cylinder forces from the
    /// quasi-static inverse dynamics of model.md 7b: `F = a s_ddot + b
    /// s_dot^2 + c`). Slices have one value per grid point, `lo <= hi`.
    /// Returns the constraint's index.
    #[allow(clippy::too_many_arguments)]
    pub fn push_second_order(
        &mut self,
        kind: ConstraintKind,
        name: &str,
        a: &[f64],
        b: &[f64],
        c: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<usize> {
        let n = self.grid.len();
        for (what, v) in [("a", a), ("b", b), ("c", c), ("lo", lo), ("hi", hi)] {
            check_len(name, what, v, n)?;
        }
        if let Some(k) =
            (0..n).find(|&k| !a[k].is_finite() || !b[k].is_finite() || !c[k].is_finite())
        {
            return Err(Error::Numerical(format!(
                "{name}: coefficient not finite at grid point {k}"
            )));
        }
        if let Some(k) = (0..n).find(|&k| lo[k] > hi[k]) {
            return Err(Error::input(
                "time-law constraints",
                format!("{name}: lo > hi at grid point {k}"),
            ));
        }
        self.second.push(SecondOrder {
            name: name.to_string(),
            kind,
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
        });
        Ok(self.second.len() - 1)
    }

    /// Upper bound on `x = s_dot^2` at grid point `k` from all first-order
    /// constraints, leaving out first-order constraint `skip` if given.
    pub(crate) fn x_max(&self, k: usize, skip: Option<usize>) -> f64 {
        self.first
            .iter()
            .enumerate()
            .filter(|(j, _)| Some(*j) != skip)
            .map(|(_, f)| f.x_max(k))
            .fold(
                self.x_cap.get(k).copied().unwrap_or(f64::INFINITY),
                f64::min,
            )
    }

    /// Caps the law's speed at the grid points, `s_dot(s_k) <= sdot_max[k]`
    /// (m/s, infinite: no cap), for the solver only: the law is built with
    /// it at every grid point, but it is a design choice, not a limit, so
    /// the re-check of the continuous law (between grid points, and a shaped
    /// law's convolution) does not test it and a law passing the grid point
    /// a little faster is not slowed down elsewhere. Caps given twice keep
    /// the lower one; tightened copies keep the caps.
    ///
    /// # Errors
    /// [`Error::Input`] if `sdot_max` does not have one value per grid point
    /// or has a negative or NaN value.
    pub fn cap_speed(&mut self, sdot_max: &[f64]) -> Result<()> {
        check_len("speed cap", "sdot_max", sdot_max, self.grid.len())?;
        if sdot_max.iter().any(|v| *v < 0.0) {
            return Err(Error::input(
                "time-law constraints",
                "speed cap: sdot_max must be >= 0",
            ));
        }
        if self.x_cap.is_empty() {
            self.x_cap = vec![f64::INFINITY; self.grid.len()];
        }
        for (x, v) in self.x_cap.iter_mut().zip(sdot_max) {
            *x = x.min(v * v);
        }
        Ok(())
    }

    /// Makes the laws built on these constraints end their last
    /// deceleration by a linear ramp of `s_ddot` to zero, at most `tau`
    /// (s) long at the deceleration the law has at the stop without it
    /// (`super::profiles::stop_ramp_cap`): `s_ddot` is then
    /// continuous at the stop. A design choice like [`Self::cap_speed`]
    /// (solver only, kept by tightened copies); `tau` not finite or not
    /// positive removes it.
    pub fn ramp_stop(&mut self, tau: f64) {
        self.stop_ramp = (tau.is_finite() && tau > 0.0).then_some(tau);
    }

    /// s, the stop ramp's duration ([`Self::ramp_stop`]).
    pub fn stop_ramp(&self) -> Option<f64> {
        self.stop_ramp
    }

    /// The same constraints with every bound pulled towards a reference `m`
    /// by the factor `gamma` (0 < gamma <= 1): `bound' = m + gamma (bound - m)`.
    /// Uniform tightening for re-solves. For first-order rows and for
    /// second-order rows whose rest value `c` is outside the bounds, `m` is
    /// the [`interval_center`]; for second-order rows with `lo <= c <= hi`
    /// it is `c`, the value at rest (a holding force), so tightening takes
    /// from the dynamic margin only and never makes a holdable pose
    /// infeasible.
    pub fn tightened(&self, gamma: f64) -> Self {
        self.tightened_per_point(&vec![gamma; self.grid.len()])
    }

    /// [`Constraints::tightened`] with a factor per grid point, `gamma[k]`
    /// at `grid[k]` (local tightening where a shaped law broke a limit).
    ///
    /// # Panics
    /// If `gamma` does not have one entry per grid point.
    pub fn tightened_per_point(&self, gamma: &[f64]) -> Self {
        self.tightened_per_point_by_order(gamma, gamma)
    }

    /// [`Constraints::tightened_per_point`] with one factor per grid point
    /// for the first-order rows (`first`) and another for the second-order
    /// rows (`second`).
    ///
    /// # Panics
    /// If `first` or `second` does not have one entry per grid point.
    pub fn tightened_per_point_by_order(&self, first: &[f64], second: &[f64]) -> Self {
        let gamma = second;
        assert_eq!(first.len(), self.grid.len(), "one factor per grid point");
        assert_eq!(gamma.len(), self.grid.len(), "one factor per grid point");
        let mut out = self.clone();
        for f in &mut out.first {
            for k in 0..f.lo.len() {
                f.lo[k] *= first[k];
                f.hi[k] *= first[k];
            }
        }
        for s in &mut out.second {
            for k in 0..s.lo.len() {
                let gamma = gamma[k];
                let m = if s.lo[k] <= s.c[k] && s.c[k] <= s.hi[k] {
                    s.c[k]
                } else {
                    interval_center(s.lo[k], s.hi[k])
                };
                s.lo[k] = m + gamma * (s.lo[k] - m);
                s.hi[k] = m + gamma * (s.hi[k] - m);
            }
        }
        out
    }

    /// The same constraints with, per second-order row, two one-sided rows
    /// "<name> (shaper window)" that make each grid point `k` meet the row
    /// as it stands at the grid points `windows[k] = (j_lo, j_hi)`
    /// (inclusive): a base law of a shaped one passes its state at `s_k`
    /// on to the shaped positions whose impulse window contains it, and
    /// the shaped `s_ddot` is a weighted mean of those base `s_ddot`, so a
    /// base law meeting every row of every such position meets them shaped
    /// (up to the spread of `s_dot^2` over the window). Of the window's
    /// positions, the one whose row gives the least upper and the one
    /// giving the greatest lower bound on `s_ddot` at `x[k]` (the base
    /// law's `s_dot^2` there) are kept; where that is `k` itself, or a row
    /// has no `s_ddot` term there, the added row is unbounded at `k`.
    ///
    /// # Panics
    /// If `windows` or `x` do not have one entry per grid point.
    pub fn with_window_rows(&self, windows: &[(usize, usize)], x: &[f64]) -> Self {
        let n = self.grid.len();
        assert_eq!(windows.len(), n, "one window per grid point");
        assert_eq!(x.len(), n, "one speed per grid point");
        let mut out = self.clone();
        for r in &self.second {
            // `s_ddot` bounds of row `r` at grid point `j` applied at `s_dot^2 = x`
            let bounds = |j: usize, x: f64| -> Option<(f64, f64)> {
                let a = r.a[j];
                if a == 0.0 {
                    return None;
                }
                let (l, h) = (
                    (r.lo[j] - r.c[j] - r.b[j] * x) / a,
                    (r.hi[j] - r.c[j] - r.b[j] * x) / a,
                );
                Some(if a > 0.0 { (l, h) } else { (h, l) })
            };
            let mut up = SecondOrder {
                name: format!("{} (shaper window)", r.name),
                kind: r.kind,
                a: r.a.clone(),
                b: r.b.clone(),
                c: r.c.clone(),
                lo: vec![f64::NEG_INFINITY; n],
                hi: vec![f64::INFINITY; n],
            };
            let mut down = up.clone();
            down.name = format!("{} (shaper window, lower)", r.name);
            for k in 0..n {
                let (jlo, jhi) = windows[k];
                let (mut best_hi, mut best_lo) = (None::<(f64, usize)>, None::<(f64, usize)>);
                for j in jlo.min(n - 1)..=jhi.min(n - 1) {
                    let Some((l, h)) = bounds(j, x[k]) else {
                        continue;
                    };
                    if h.is_finite() && best_hi.is_none_or(|(v, _)| h < v) {
                        best_hi = Some((h, j));
                    }
                    if l.is_finite() && best_lo.is_none_or(|(v, _)| l > v) {
                        best_lo = Some((l, j));
                    }
                }
                for (row, best, upper) in [(&mut up, best_hi, true), (&mut down, best_lo, false)] {
                    let Some((_, j)) = best.filter(|&(_, j)| j != k) else {
                        continue;
                    };
                    row.a[k] = r.a[j];
                    row.b[k] = r.b[j];
                    row.c[k] = r.c[j];
                    // the side of the row that bounds s_ddot from above
                    // (a > 0: hi) or from below
                    if (r.a[j] > 0.0) == upper {
                        row.hi[k] = r.hi[j];
                    } else {
                        row.lo[k] = r.lo[j];
                    }
                }
            }
            out.second.push(up);
            out.second.push(down);
        }
        out
    }

    /// Builds the standard limits of [`TimingLimits`] along `path` on `grid`
    /// (m; `None`: the path's sample points). `tip_ds` is `|d tip / ds|` per
    /// grid point (1 when `None`, as `s` is the tip arc length).
    ///
    /// Per joint `i` (1-based in the names), with `alpha_i(s)` and
    /// `r_i = dy_i/dalpha_i` (model.md 6):
    /// - "stroke speed joint i (extend)": `r_i alpha_i' s_dot <= v_ext,i`;
    ///   "stroke speed joint i (retract)": `r_i alpha_i' s_dot >= -v_ret,i`;
    /// - "joint speed i": `|alpha_i' s_dot| <= w_i`;
    /// - "joint acceleration i": `|alpha_i' s_ddot + alpha_i'' s_dot^2| <= acc_i`;
    /// - "pump flow": `sum_i A_in,i |r_i alpha_i'| s_dot <= Q_pump`, `A_in = A_A`
    ///   where `r_i alpha_i' > 0` (extending), `A_B` where retracting;
    /// - "tip speed": `|d tip/ds| s_dot <= v_tip`.
    pub fn from_limits(
        path: &JointPath,
        grid: Option<&[f64]>,
        limits: &TimingLimits,
        tip_ds: Option<&[f64]>,
    ) -> Result<Self> {
        let grid = grid.map_or_else(|| path.samples().to_vec(), <[f64]>::to_vec);
        let mut c = Self::new(grid)?;
        let n = path.joints();
        limits.validate(n)?;
        let npts = c.grid.len();
        let (s0, s1) = path.range();
        let tol = 1e-9 * (1.0 + path.length());
        if c.grid[0] < s0 - tol || c.grid[npts - 1] > s1 + tol {
            return Err(Error::input(
                "time-law constraints",
                format!(
                    "grid [{}, {}] leaves the path [{s0}, {s1}]",
                    c.grid[0],
                    c.grid[npts - 1]
                ),
            ));
        }
        // alpha, alpha', alpha'' per joint and grid point.
        let mut al = vec![vec![0.0; npts]; n];
        let mut d1 = vec![vec![0.0; npts]; n];
        let mut d2 = vec![vec![0.0; npts]; n];
        let (mut a, mut b, mut e) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (k, &s) in c.grid.iter().enumerate() {
            path.eval_into(s, &mut a, &mut b, &mut e);
            for i in 0..n {
                al[i][k] = a[i];
                d1[i][k] = b[i];
                d2[i][k] = e[i];
            }
        }
        let ninf = vec![f64::NEG_INFINITY; npts];
        let pinf = vec![f64::INFINITY; npts];
        let zeros = vec![0.0; npts];
        let mut flow = vec![0.0; npts];
        for i in 0..n {
            if let Some(Some(cyl)) = limits.cylinders.get(i) {
                let stroke: Vec<f64> = (0..npts)
                    .map(|k| cyl.geometry.moment_arm(al[i][k]) * d1[i][k])
                    .collect();
                c.push_first_order(
                    ConstraintKind::StrokeSpeed,
                    &stroke_speed_name(i, true),
                    &stroke,
                    &ninf,
                    &vec![cyl.max_extend_speed; npts],
                )?;
                c.push_first_order(
                    ConstraintKind::StrokeSpeed,
                    &stroke_speed_name(i, false),
                    &stroke,
                    &vec![-cyl.max_retract_speed; npts],
                    &pinf,
                )?;
                for (q, &y) in flow.iter_mut().zip(&stroke) {
                    *q += if y > 0.0 {
                        cyl.area_a * y
                    } else {
                        -cyl.area_b * y
                    };
                }
            }
            if let Some(Some(w)) = limits.joint_speed.get(i) {
                c.push_first_order(
                    ConstraintKind::JointSpeed,
                    &format!("joint speed {}", i + 1),
                    &d1[i],
                    &vec![-w; npts],
                    &vec![*w; npts],
                )?;
            }
        }
        if let Some(q) = limits.pump_flow
            && limits.cylinders.iter().any(Option::is_some)
        {
            c.push_first_order(
                ConstraintKind::Flow,
                "pump flow",
                &flow,
                &ninf,
                &vec![q; npts],
            )?;
        }
        if let Some(v) = limits.tip_speed {
            let ones = vec![1.0; npts];
            let ds = tip_ds.unwrap_or(&ones);
            if ds.len() != npts || ds.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(Error::input(
                    "time-law constraints",
                    "tip_ds needs one finite value >= 0 per grid point",
                ));
            }
            c.push_first_order(
                ConstraintKind::TipSpeed,
                "tip speed",
                ds,
                &ninf,
                &vec![v; npts],
            )?;
        }
        for i in 0..n {
            if let Some(Some(acc)) = limits.joint_acceleration.get(i) {
                c.push_second_order(
                    ConstraintKind::Acceleration,
                    &format!("joint acceleration {}", i + 1),
                    &d1[i],
                    &d2[i],
                    &zeros,
                    &vec![-acc; npts],
                    &vec![*acc; npts],
                )?;
            }
        }
        Ok(c)
    }
}

/// Cylinder data for the stroke-speed and pump-flow limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderLimit {
    /// Pin geometry (model.md 6), gives `r(alpha)`.
    pub geometry: CylinderGeometry,
    /// m^2, piston area `A_A` (inflow side when extending).
    pub area_a: f64,
    /// m^2, annulus area `A_B` (inflow side when retracting).
    pub area_b: f64,
    /// m/s, largest extending stroke speed.
    pub max_extend_speed: f64,
    /// m/s, largest retracting stroke speed (a positive number).
    pub max_retract_speed: f64,
}

/// The standard limits of the time law. Per-joint vectors are either empty
/// (no such limit) or have one entry per joint (`None`: no limit there).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimingLimits {
    /// Cylinder per joint: stroke speeds and pump flow.
    pub cylinders: Vec<Option<CylinderLimit>>,
    /// rad/s, joint speed limits.
    pub joint_speed: Vec<Option<f64>>,
    /// rad/s^2, joint acceleration limits.
    pub joint_acceleration: Vec<Option<f64>>,
    /// m^3/s, pump flow shared by all cylinders.
    pub pump_flow: Option<f64>,
    /// m/s, tip speed limit.
    pub tip_speed: Option<f64>,
}

impl TimingLimits {
    fn validate(&self, n: usize) -> Result<()> {
        let bad =
            |what: &str, msg: String| Err(Error::input("timing limits", format!("{what}: {msg}")));
        for (what, len) in [
            ("cylinders", self.cylinders.len()),
            ("joint_speed", self.joint_speed.len()),
            ("joint_acceleration", self.joint_acceleration.len()),
        ] {
            if len != 0 && len != n {
                return bad(what, format!("{len} entries for {n} joints"));
            }
        }
        let pos = |v: f64| v.is_finite() && v > 0.0;
        for (i, c) in self.cylinders.iter().enumerate() {
            if let Some(c) = c
                && !(pos(c.area_a)
                    && pos(c.area_b)
                    && pos(c.max_extend_speed)
                    && pos(c.max_retract_speed))
            {
                return bad(
                    "cylinders",
                    format!("joint {}: areas and speeds must be finite and > 0", i + 1),
                );
            }
        }
        for (what, v) in [
            ("joint_speed", &self.joint_speed),
            ("joint_acceleration", &self.joint_acceleration),
        ] {
            if let Some(i) = v.iter().position(|x| x.is_some_and(|x| !pos(x))) {
                return bad(what, format!("joint {}: must be finite and > 0", i + 1));
            }
        }
        if self.pump_flow.is_some_and(|x| !pos(x)) {
            return bad("pump_flow", "must be finite and > 0".into());
        }
        if self.tip_speed.is_some_and(|x| !pos(x)) {
            return bad("tip_speed", "must be finite and > 0".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn use_ratio_and_center() {
        assert_eq!(use_ratio(0.5, -1.0, 2.0), 0.25);
        assert_eq!(use_ratio(-0.5, -1.0, 2.0), 0.5);
        assert_eq!(use_ratio(-5.0, f64::NEG_INFINITY, 2.0), 0.0);
        // Interval away from zero: [2, 4], centre 3.
        assert_eq!(use_ratio(4.5, 2.0, 4.0), 1.5);
        assert_eq!(use_ratio(2.0, 2.0, 4.0), 1.0);
        assert_eq!(use_ratio(1.0, 2.0, f64::INFINITY), 1.5);
    }

    /// A speed cap bounds `x` at its grid points for the solver (the lower
    /// of two caps, kept by a tightened copy), is not a row the re-check
    /// evaluates, and is validated.
    #[test]
    fn speed_cap_bounds_x_for_the_solver_only() {
        let mut c = Constraints::new(vec![0.0, 1.0, 2.0]).unwrap();
        c.push_first_order(
            ConstraintKind::TipSpeed,
            "tip speed",
            &[1.0; 3],
            &[f64::NEG_INFINITY; 3],
            &[2.0; 3],
        )
        .unwrap();
        c.cap_speed(&[f64::INFINITY, 0.5, 3.0]).unwrap();
        c.cap_speed(&[f64::INFINITY, 0.7, 1.0]).unwrap();
        assert_eq!(c.x_max(0, None), 4.0);
        assert_eq!(c.x_max(1, None), 0.25);
        assert_eq!(c.x_max(2, None), 1.0);
        // leaving the row out leaves the cap
        assert_eq!(c.x_max(1, Some(0)), 0.25);
        assert_eq!(c.x_max(0, Some(0)), f64::INFINITY);
        let t = c.tightened(0.5);
        assert_eq!(t.x_max(1, None), 0.25);
        assert_eq!(t.x_max(0, None), 1.0);
        assert_eq!(c.first_order().len(), 1, "no row added");
        assert!(c.cap_speed(&[1.0; 2]).is_err());
        assert!(c.cap_speed(&[1.0, -0.1, 1.0]).is_err());
        assert!(c.cap_speed(&[1.0, f64::NAN, 1.0]).is_err());
    }

    #[test]
    fn pushes_validate_and_first_order_bounds_x() {
        let mut c = Constraints::new(vec![0.0, 1.0, 2.0]).unwrap();
        assert!(
            c.push_first_order(
                ConstraintKind::TipSpeed,
                "tip speed",
                &[1.0; 2],
                &[0.0; 3],
                &[1.0; 3]
            )
            .is_err()
        );
        assert!(
            c.push_first_order(
                ConstraintKind::TipSpeed,
                "tip speed",
                &[1.0; 3],
                &[0.1; 3],
                &[1.0; 3]
            )
            .is_err()
        );
        let j = c
            .push_first_order(
                ConstraintKind::StrokeSpeed,
                "stroke",
                &[2.0, -0.5, 0.0],
                &[-1.0; 3],
                &[3.0; 3],
            )
            .unwrap();
        let f = &c.first_order()[j];
        assert_eq!(f.x_max(0), 2.25);
        assert_eq!(f.x_max(1), 4.0);
        assert_eq!(f.x_max(2), f64::INFINITY);
        assert!(
            c.push_second_order(
                ConstraintKind::Force,
                "force cylinder 1",
                &[1.0; 3],
                &[0.0; 3],
                &[0.0; 3],
                &[1.0; 3],
                &[0.0; 3]
            )
            .is_err()
        );
        c.push_second_order(
            ConstraintKind::Force,
            "force cylinder 1",
            &[1.0; 3],
            &[0.0; 3],
            &[0.0; 3],
            &[-1.0; 3],
            &[1.0; 3],
        )
        .unwrap();
        assert_eq!(c.second_order()[0].kind, ConstraintKind::Force);
        let t = c.tightened(0.5);
        assert_eq!(t.first_order()[0].hi[0], 1.5);
        assert_eq!(t.second_order()[0].lo[2], -0.5);
        assert!(Constraints::new(vec![0.0, 0.0]).is_err());
    }

    #[test]
    fn standard_limits_from_a_path() {
        // Two joints: alpha_1 = 0.5 + 0.2 s, alpha_2 = -0.1 s, s in [0, 2].
        let s: Vec<f64> = (0..5).map(|k| 0.5 * k as f64).collect();
        let a: Vec<[f64; 2]> = s.iter().map(|&v| [0.5 + 0.2 * v, -0.1 * v]).collect();
        let p = JointPath::new(&s, &a).unwrap();
        let g = CylinderGeometry {
            a: [0.6, -1.2],
            b: [2.6, -0.35],
            y_min: 2.2,
            y_max: 3.7,
        };
        let cyl = CylinderLimit {
            geometry: g,
            area_a: 0.02,
            area_b: 0.01,
            max_extend_speed: 0.1,
            max_retract_speed: 0.2,
        };
        let lim = TimingLimits {
            cylinders: vec![Some(cyl), Some(cyl)],
            joint_speed: vec![None, Some(0.3)],
            joint_acceleration: vec![Some(0.2), Some(0.2)],
            pump_flow: Some(1e-3),
            tip_speed: Some(1.0),
        };
        let c = Constraints::from_limits(&p, None, &lim, None).unwrap();
        let names: Vec<&str> = c.first_order().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "stroke speed joint 1 (extend)",
                "stroke speed joint 1 (retract)",
                "stroke speed joint 2 (extend)",
                "stroke speed joint 2 (retract)",
                "joint speed 2",
                "pump flow",
                "tip speed"
            ]
        );
        let k = 2;
        let r1 = g.moment_arm(0.5 + 0.2 * s[k]);
        let r2 = g.moment_arm(-0.1 * s[k]);
        assert!((c.first_order()[0].d[k] - 0.2 * r1).abs() < 1e-12);
        assert!((c.first_order()[2].d[k] + 0.1 * r2).abs() < 1e-12);
        // joint 1 extends (r1 > 0, alpha_1' > 0), joint 2 retracts.
        assert!(r1 > 0.0 && r2 > 0.0);
        let q = 0.02 * 0.2 * r1 + 0.01 * 0.1 * r2;
        assert!((c.first_order()[5].d[k] - q).abs() < 1e-12);
        assert_eq!(c.second_order().len(), 2);
        assert!((c.second_order()[1].a[k] + 0.1).abs() < 1e-12);
        assert!(c.second_order()[1].b[k].abs() < 1e-10);
        let bad = TimingLimits {
            joint_acceleration: vec![Some(-1.0), None],
            ..TimingLimits::default()
        };
        assert!(Constraints::from_limits(&p, None, &bad, None).is_err());
    }
}
