//! Re-evaluation of every constraint on a sampled time law.

use super::constraints::{ConstraintKind, Constraints, interval_center, use_ratio};
use super::law::TimeSample;
use super::path::JointPath;

/// Relative excess over a bound that counts as a violation (0.1 %).
pub const VIOLATION_TOLERANCE: f64 = 1e-3;

/// Largest use of one named constraint over the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintUse {
    /// Constraint name.
    pub name: String,
    /// Its kind.
    pub kind: ConstraintKind,
    /// Largest use ratio ([`super::constraints::use_ratio`], 1 = on the limit).
    pub ratio: f64,
    /// s, time of the largest use.
    pub t: f64,
    /// m, path parameter there.
    pub s: f64,
    /// The constrained quantity there.
    pub value: f64,
    /// The bound it is measured against there.
    pub bound: f64,
}

impl ConstraintUse {
    /// The use at its largest as a [`Violation`] (whether or not it exceeds).
    pub fn violation(&self) -> Violation {
        Violation {
            constraint: self.name.clone(),
            t: self.t,
            s: self.s,
            value: self.value,
            bound: self.bound,
            ratio: self.ratio,
        }
    }
}

/// Use of every constraint by a time law.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LimitUse {
    /// One entry per constraint, first-order ones first, in push order.
    pub constraints: Vec<ConstraintUse>,
}

impl LimitUse {
    /// Largest use ratio of the constraints of `kind` (`None` if there are none).
    pub fn of_kind(&self, kind: ConstraintKind) -> Option<f64> {
        self.constraints
            .iter()
            .filter(|c| c.kind == kind)
            .map(|c| c.ratio)
            .reduce(f64::max)
    }
    /// Largest stroke-speed use.
    pub fn stroke_speed(&self) -> Option<f64> {
        self.of_kind(ConstraintKind::StrokeSpeed)
    }
    /// Pump-flow use.
    pub fn flow(&self) -> Option<f64> {
        self.of_kind(ConstraintKind::Flow)
    }
    /// Largest joint-acceleration use.
    pub fn acceleration(&self) -> Option<f64> {
        self.of_kind(ConstraintKind::Acceleration)
    }
    /// Tip-speed use.
    pub fn tip_speed(&self) -> Option<f64> {
        self.of_kind(ConstraintKind::TipSpeed)
    }
    /// Largest force use.
    pub fn force(&self) -> Option<f64> {
        self.of_kind(ConstraintKind::Force)
    }
    /// Largest use of any constraint (0 when there are none).
    pub fn max(&self) -> f64 {
        self.constraints.iter().map(|c| c.ratio).fold(0.0, f64::max)
    }
    /// The use of the constraint called `name`.
    pub fn get(&self, name: &str) -> Option<&ConstraintUse> {
        self.constraints.iter().find(|c| c.name == name)
    }

    /// The most used constraint as a [`Violation`] if its use exceeds
    /// `1 + VIOLATION_TOLERANCE` (the worst excess, where the first-in-time
    /// violation of [`check`] may be smaller).
    pub fn worst_violation(&self) -> Option<Violation> {
        let w = self
            .constraints
            .iter()
            .max_by(|a, b| a.ratio.total_cmp(&b.ratio))?;
        (w.ratio > 1.0 + VIOLATION_TOLERANCE).then(|| w.violation())
    }
}

/// A limit broken by more than [`VIOLATION_TOLERANCE`] (or a sample that is
/// not a valid rest-to-rest law on the path).
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// Constraint name (or "rest at start", "rest at end", "path range",
    /// "time order", "finite values").
    pub constraint: String,
    /// s, time of the violation.
    pub t: f64,
    /// m, path parameter there.
    pub s: f64,
    /// The constrained quantity there.
    pub value: f64,
    /// The bound it broke.
    pub bound: f64,
    /// Use ratio (> 1 + tolerance).
    pub ratio: f64,
}

impl Violation {
    /// Excess over the limit, percent of the limit's span (`(ratio - 1) 100`).
    pub fn percent(&self) -> f64 {
        (self.ratio - 1.0) * 100.0
    }
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Bounded precision whatever the magnitude (a limit near zero gives
        // percentages of 1e9 and more).
        let pct = self.percent();
        let pct = if pct.abs() < 1e4 {
            format!("{pct:.2}")
        } else {
            crate::error::fmt_num(pct)
        };
        write!(
            f,
            "{} exceeded by {pct} % at t = {} s (s = {} m): {} against limit {}",
            self.constraint,
            crate::error::fmt_num(self.t),
            crate::error::fmt_num(self.s),
            crate::error::fmt_num(self.value),
            crate::error::fmt_num(self.bound)
        )
    }
}

/// Re-evaluates every constraint on `samples` (a rest-to-rest law on `path`):
/// at each sample the coefficients are interpolated linearly in `s` between
/// grid points, and `d s_dot` / `a s_ddot + b s_dot^2 + c` compared with the
/// bounds. Returns the largest use ratio per constraint, or the first (in
/// time) violation beyond 0.1 %. Also checked: finite values, increasing
/// time, `s` within the path (0.1 % of its length), `s_dot = 0` at the first
/// and last samples (within 0.1 % of the largest `s_dot`).
pub fn check(
    constraints: &Constraints,
    path: &JointPath,
    samples: &[TimeSample],
) -> Result<LimitUse, Violation> {
    let (s0, s1) = path.range();
    validate_law(samples, s0, s1)?;
    let (use_, first) = evaluate(constraints, samples);
    match first {
        Some(v) => Err(v),
        None => Ok(use_),
    }
}

/// Finite values, increasing time, `s` within `[s0, s1]`, rest at both ends.
pub(crate) fn validate_law(samples: &[TimeSample], s0: f64, s1: f64) -> Result<(), Violation> {
    let v = |name: &str, x: &TimeSample, value: f64, bound: f64| Violation {
        constraint: name.to_string(),
        t: x.t,
        s: x.s,
        value,
        bound,
        ratio: f64::INFINITY,
    };
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Err(Violation {
            constraint: "finite values".into(),
            t: 0.0,
            s: 0.0,
            value: 0.0,
            bound: 0.0,
            ratio: f64::INFINITY,
        });
    };
    let tol = VIOLATION_TOLERANCE * (s1 - s0).abs().max(1e-9);
    let mut vmax: f64 = 0.0;
    for (k, x) in samples.iter().enumerate() {
        if !(x.t.is_finite() && x.s.is_finite() && x.sdot.is_finite() && x.sddot.is_finite()) {
            return Err(v("finite values", x, f64::NAN, 0.0));
        }
        if k > 0 && x.t <= samples[k - 1].t {
            return Err(v("time order", x, x.t, samples[k - 1].t));
        }
        if x.s < s0 - tol || x.s > s1 + tol {
            return Err(v("path range", x, x.s, if x.s < s0 { s0 } else { s1 }));
        }
        vmax = vmax.max(x.sdot.abs());
    }
    let vt = VIOLATION_TOLERANCE * vmax.max(1e-12);
    if first.sdot.abs() > vt {
        return Err(v("rest at start", first, first.sdot, 0.0));
    }
    if last.sdot.abs() > vt {
        return Err(v("rest at end", last, last.sdot, 0.0));
    }
    Ok(())
}

/// `v` between grid points `k` and `k + 1` at the fraction `w` of the
/// interval, as the re-check takes it: linear, except towards an infinite
/// bound (a one-sided limit), where the nearer end's value is kept.
pub(crate) fn lerp(v: &[f64], k: usize, w: f64) -> f64 {
    let (p, q) = (v[k], v[k + 1]);
    if w == 0.0 {
        p
    } else if w == 1.0 || p == q {
        q
    } else if !(p.is_finite() && q.is_finite()) {
        // one-sided limits: no interpolation towards infinity
        if w < 0.5 { p } else { q }
    } else {
        p + w * (q - p)
    }
}

/// Points per grid interval at which [`interval_speed_use`] scans a row
/// before refining its largest value.
const SPEED_SCAN_POINTS: usize = 16;

/// Use ratio of the first-order row `f` at the fraction `w` of grid
/// interval `k` for a law with `s_dot^2 = x_k + w (x_{k+1} - x_k)` there
/// (a grid law: constant `s_ddot` per interval), as [`check`] measures it.
fn speed_ratio(f: &super::constraints::FirstOrder, x: &[f64], k: usize, w: f64) -> f64 {
    let sdot = (x[k] + w * (x[k + 1] - x[k])).max(0.0).sqrt();
    let value = lerp(&f.d, k, w) * sdot;
    let bound = if value >= 0.0 {
        lerp(&f.hi, k, w)
    } else {
        lerp(&f.lo, k, w)
    };
    if value == 0.0 || bound.is_infinite() {
        0.0
    } else if bound == 0.0 {
        f64::INFINITY
    } else {
        value / bound
    }
}

/// Largest use ratio of any first-order row over the whole of each grid
/// interval `k` (one entry per interval) of the grid law `x = s_dot^2` at
/// the grid points (TOPP-RA's: `x` linear in `s` on each interval).
///
/// The solver bounds `d_k s_dot_k` at the grid points only; in between,
/// `d(s) s_dot(s)` (with `d` linear, `s_dot = sqrt(x)`, the coefficients as
/// [`check`] interpolates them) can be far larger: where `alpha_i'` jumps
/// across an interval (a joint turning round at a corner of its path,
/// `d` from -0.0035 to 2.33 over 0.1 m on generated heavy seed 6 problem
/// 40) the grid point with the small `d` passes at the speed other limits
/// allow and the row's value peaks inside the interval, 3.5 times its
/// bound. Each row is scanned at [`SPEED_SCAN_POINTS`] + 1 points and its
/// largest value refined by golden-section search between the neighbours
/// of the best point (`log(d sqrt(x))` is concave where `d > 0`: one peak
/// per sign of `d`). Where the largest `|d|` at the largest speed over the
/// least bound is at most 1, that bound is given instead (no scan).
pub(crate) fn interval_speed_use(c: &Constraints, x: &[f64]) -> Vec<f64> {
    let n = c.grid().len();
    let mut out = vec![0.0f64; n.saturating_sub(1)];
    let m = SPEED_SCAN_POINTS;
    for (k, o) in out.iter_mut().enumerate() {
        let xm = x[k].max(x[k + 1]).max(0.0).sqrt();
        for f in c.first_order() {
            // an upper bound of the row's use on the interval: the largest
            // |d| at the largest speed over the least bound
            let dm = f.d[k].abs().max(f.d[k + 1].abs());
            let bm = f.hi[k].min(f.hi[k + 1]).min(-f.lo[k]).min(-f.lo[k + 1]);
            if dm * xm <= bm {
                *o = (*o).max(if bm > 0.0 { dm * xm / bm } else { 0.0 });
                continue;
            }
            let r = |w: f64| speed_ratio(f, x, k, w);
            let (mut jb, mut rb) = (0, f64::NEG_INFINITY);
            for j in 0..=m {
                let v = r(j as f64 / m as f64);
                if v > rb {
                    (jb, rb) = (j, v);
                }
            }
            // golden section on [w_{jb-1}, w_{jb+1}]
            let (mut a, mut b) = (
                jb.saturating_sub(1) as f64 / m as f64,
                (jb + 1).min(m) as f64 / m as f64,
            );
            let g = 0.5 * (5f64.sqrt() - 1.0);
            let (mut p, mut q) = (b - g * (b - a), a + g * (b - a));
            let (mut rp, mut rq) = (r(p), r(q));
            for _ in 0..30 {
                if rp > rq {
                    b = q;
                    (q, rq) = (p, rp);
                    p = b - g * (b - a);
                    rp = r(p);
                } else {
                    a = p;
                    (p, rp) = (q, rq);
                    q = a + g * (b - a);
                    rq = r(q);
                }
            }
            *o = (*o).max(rb).max(rp).max(rq);
        }
    }
    out
}

/// Every row's value over `samples`: `f(j, sample, value, bound, ratio)`
/// for row `j` (first-order rows first, in push order) at each sample, in
/// sample order, the coefficients interpolated as [`lerp`] does.
fn scan(
    c: &Constraints,
    samples: &[TimeSample],
    mut f: impl FnMut(usize, &TimeSample, f64, f64, f64),
) {
    let grid = c.grid();
    let n = grid.len();
    let nf = c.first_order().len();
    let mut k = 0;
    for x in samples {
        // interval of x.s: samples of a law come in order, so look nearby first
        if x.s < grid[k] || x.s >= grid[k + 1] {
            k = if k + 2 < n && grid[k + 1] <= x.s && x.s < grid[k + 2] {
                k + 1
            } else {
                grid.partition_point(|&g| g <= x.s).clamp(1, n - 1) - 1
            };
        }
        let w = ((x.s - grid[k]) / (grid[k + 1] - grid[k])).clamp(0.0, 1.0);
        let sd2 = x.sdot * x.sdot;
        for (j, r) in c.first_order().iter().enumerate() {
            // lo <= 0 <= hi: the centre is 0, only the bound on value's side matters
            let value = lerp(&r.d, k, w) * x.sdot;
            let bound = if value >= 0.0 {
                lerp(&r.hi, k, w)
            } else {
                lerp(&r.lo, k, w)
            };
            let u = if value == 0.0 || bound.is_infinite() {
                0.0
            } else if bound == 0.0 {
                f64::INFINITY
            } else {
                value / bound
            };
            f(j, x, value, bound, u);
        }
        for (j, r) in c.second_order().iter().enumerate() {
            let value = lerp(&r.a, k, w) * x.sddot + lerp(&r.b, k, w) * sd2 + lerp(&r.c, k, w);
            let (lo, hi) = (lerp(&r.lo, k, w), lerp(&r.hi, k, w));
            let bound = if value >= interval_center(lo, hi) {
                hi
            } else {
                lo
            };
            f(nf + j, x, value, bound, use_ratio(value, lo, hi));
        }
    }
}

/// Every separate excess of every row over `samples`: for each row, each
/// maximal run of consecutive samples above `1 + VIOLATION_TOLERANCE` of
/// its bound gives its worst sample (a row broken at two corners of the
/// path gives two entries; [`evaluate`] keeps the worse alone). In row
/// order, each row's runs in time order.
pub(crate) fn excesses(c: &Constraints, samples: &[TimeSample]) -> Vec<ConstraintUse> {
    let rows: Vec<(String, ConstraintKind)> = c
        .first_order()
        .iter()
        .map(|f| (f.name.clone(), f.kind))
        .chain(c.second_order().iter().map(|f| (f.name.clone(), f.kind)))
        .collect();
    let mut open: Vec<Option<ConstraintUse>> = vec![None; rows.len()];
    let mut runs: Vec<Vec<ConstraintUse>> = vec![Vec::new(); rows.len()];
    scan(c, samples, |j, x, value, bound, r| {
        if r > 1.0 + VIOLATION_TOLERANCE {
            let o = open[j].get_or_insert_with(|| ConstraintUse {
                name: rows[j].0.clone(),
                kind: rows[j].1,
                ratio: 0.0,
                t: x.t,
                s: x.s,
                value,
                bound,
            });
            if r > o.ratio {
                (o.ratio, o.t, o.s, o.value, o.bound) = (r, x.t, x.s, value, bound);
            }
        } else if let Some(o) = open[j].take() {
            runs[j].push(o);
        }
    });
    for (j, o) in open.into_iter().enumerate() {
        if let Some(o) = o {
            runs[j].push(o);
        }
    }
    runs.into_iter().flatten().collect()
}

/// Use ratios of every constraint over `samples` and the first violation.
pub(crate) fn evaluate(c: &Constraints, samples: &[TimeSample]) -> (LimitUse, Option<Violation>) {
    let mut uses: Vec<ConstraintUse> = c
        .first_order()
        .iter()
        .map(|f| (f.name.clone(), f.kind))
        .chain(c.second_order().iter().map(|f| (f.name.clone(), f.kind)))
        .map(|(name, kind)| ConstraintUse {
            name,
            kind,
            ratio: 0.0,
            t: 0.0,
            s: 0.0,
            value: 0.0,
            bound: 0.0,
        })
        .collect();
    let mut first: Option<Violation> = None;
    scan(c, samples, |j, x, value, bound, r| {
        let u = &mut uses[j];
        if r > u.ratio {
            u.ratio = r;
            u.t = x.t;
            u.s = x.s;
            u.value = value;
            u.bound = bound;
            if r > 1.0 + VIOLATION_TOLERANCE && first.is_none() {
                first = Some(u.violation());
            }
        }
    });
    (LimitUse { constraints: uses }, first)
}
