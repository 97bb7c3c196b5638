//! Time-optimal path parameterisation by reachability analysis (TOPP-RA,
//! Pham & Pham 2018, IEEE T-RO 34(3)).
//!
//! Unknowns per grid interval `i` (`s_i -> s_{i+1}`, `D_i = s_{i+1} - s_i`):
//! `x_i = s_dot^2` at `s_i` and a constant path acceleration `u_i`, so
//! `x_{i+1} = x_i + 2 D_i u_i`. At stage `i` the pair `(u, x)` must meet
//! - every second-order constraint at `s_i` (collocation) **and** at
//!   `s_{i+1}` with `x_{i+1}` (the paper's first-order interpolation scheme),
//!   so the law meets them at both ends of each interval:
//!   `lo - c <= a u + b x <= hi - c` and
//!   `lo' - c' <= (a' + 2 D b') u + b' x <= hi' - c'`;
//! - `0 <= x <= x_max,i` (first-order constraints);
//! - `x + 2 D u` in `K_{i+1}`, the controllable set of the next point.
//!
//! Backward pass: `K_N = {0}` (rest at the end), `K_i` = projection of the
//! stage polygon on `x`, an interval. Forward pass from `x_0 = 0`: greedily
//! the largest `u` that keeps `x_{i+1}` in `K_{i+1}`. Both 2-variable LPs are
//! solved in closed form: each row gives a lower or an upper bound on `u`
//! linear in `x`; `K_i` is where every lower line lies below every upper
//! line (Fourier-Motzkin over the pairs), the greedy `u` the lowest upper
//! line at `x_i`. No allocation per stage.

use super::constraints::Constraints;

/// One stage row `lo <= alpha u + beta x <= hi`.
#[derive(Debug, Clone, Copy)]
struct Row {
    alpha: f64,
    beta: f64,
    lo: f64,
    hi: f64,
}

/// Reusable buffers of the solver.
#[derive(Debug, Default)]
struct Work {
    rows: Vec<Row>,
    /// Lines `u = p + q x` bounding `u` from below / above.
    lower: Vec<(f64, f64)>,
    upper: Vec<(f64, f64)>,
}

/// Why the backward pass failed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Failure {
    /// `K_i` is empty: no admissible speed at grid point `index`; names of
    /// the constraints whose removal alone would make it non-empty (empty
    /// when only several together cause it).
    Empty { index: usize, culprits: Vec<String> },
    /// No constraint bounds the speed at grid point `index`.
    Unbounded { index: usize },
}

/// Share of its controllable set's upper bound an interior grid point's
/// `x` is kept above when the plain passes bring the law to rest there next
/// to another point at rest ([`solve`]).
pub(crate) const INTERIOR_REST_FLOOR: f64 = 0.1;

/// `x_k = s_dot^2` at every grid point of the time-optimal law.
///
/// The controllable sets contain `x = 0` at interior points, and the
/// greedy forward pass may take it: from the upper bound of `K_i` the only
/// step may be the one to rest at `i + 1` (a row whose `b s'^2` needs the
/// whole deceleration, generated heavy seed 6 problem 23: cylinder 1's
/// `b_20 x_20` left `u <= -x_20 / (2 D)` one interval before the path's end).
/// Two neighbouring points at rest leave no finite time between them. The
/// passes are then run again with every interior `K_i`'s lower bound
/// raised to [`INTERIOR_REST_FLOOR`] of its upper bound (which keeps the
/// step before off that edge), and that solution is taken when it exists
/// and has no such rest; otherwise the plain one.
pub(crate) fn solve(c: &Constraints) -> Result<Vec<f64>, Failure> {
    let x = solve_floored(c, 0.0)?;
    // at rest: within round-off of 0 (a tightened re-solve lands at 1e-17)
    let rests = |x: &[f64]| {
        let tiny = 1e-12 * x.iter().copied().fold(0.0, f64::max);
        x.windows(2).any(|w| w[0] <= tiny && w[1] <= tiny)
    };
    if x.len() > 2
        && rests(&x)
        && let Ok(y) = solve_floored(c, INTERIOR_REST_FLOOR)
        && !rests(&y)
    {
        return Ok(y);
    }
    Ok(x)
}

/// [`solve`]'s passes with every interior controllable set's lower bound
/// raised to `floor` times its upper bound.
fn solve_floored(c: &Constraints, floor: f64) -> Result<Vec<f64>, Failure> {
    let n = c.grid().len();
    let mut w = Work {
        rows: Vec::with_capacity(2 * c.second_order().len() + 1),
        lower: Vec::with_capacity(2 * c.second_order().len() + 1),
        upper: Vec::with_capacity(2 * c.second_order().len() + 1),
    };
    // Controllable sets K_i = [kl, kh].
    let mut kset = vec![(0.0, 0.0); n];
    // K_N = {0}: at rest at the end (first-order bounds allow x = 0).
    kset[n - 1] = (0.0, 0.0);
    for i in (0..n - 1).rev() {
        stage_rows(c, i, kset[i + 1], None, &mut w.rows);
        let xm = c.x_max(i, None);
        match project(&w.rows, 0.0, xm, &mut w.lower, &mut w.upper) {
            Some(k) if k.1.is_finite() => {
                kset[i] = if i > 0 {
                    (k.0.max(floor * k.1), k.1)
                } else {
                    k
                }
            }
            Some(_) => return Err(Failure::Unbounded { index: i }),
            None => return Err(diagnose(c, i, kset[i + 1], &mut w)),
        }
    }
    if kset[0].0 > 1e-12 * (1.0 + kset[0].1) {
        // cannot start at rest
        return Err(diagnose_start(c, kset[1], &mut w));
    }
    // Forward greedy pass.
    let mut x = vec![0.0; n];
    for i in 0..n - 1 {
        stage_rows(c, i, kset[i + 1], None, &mut w.rows);
        let d = c.grid()[i + 1] - c.grid()[i];
        let u = max_u(&w.rows, x[i], &mut w.lower, &mut w.upper);
        let (kl, kh) = kset[i + 1];
        let xn = (x[i] + 2.0 * d * u).clamp(kl, kh);
        x[i + 1] = if i + 1 == n - 1 { 0.0 } else { xn.max(0.0) };
    }
    Ok(x)
}

/// Rows of stage `i` into `rows`, leaving out constraint `skip` (an index
/// into the second-order constraints).
fn stage_rows(
    c: &Constraints,
    i: usize,
    next: (f64, f64),
    skip: Option<usize>,
    rows: &mut Vec<Row>,
) {
    rows.clear();
    let d = c.grid()[i + 1] - c.grid()[i];
    for (j, f) in c.second_order().iter().enumerate() {
        if Some(j) == skip {
            continue;
        }
        rows.push(Row {
            alpha: f.a[i],
            beta: f.b[i],
            lo: f.lo[i] - f.c[i],
            hi: f.hi[i] - f.c[i],
        });
        let k = i + 1;
        rows.push(Row {
            alpha: f.a[k] + 2.0 * d * f.b[k],
            beta: f.b[k],
            lo: f.lo[k] - f.c[k],
            hi: f.hi[k] - f.c[k],
        });
    }
    rows.push(Row {
        alpha: 2.0 * d,
        beta: 1.0,
        lo: next.0,
        hi: next.1,
    });
}

/// Splits rows into lines bounding `u` and tightens `[xl, xh]` with the
/// rows free of `u`; `false` if a row without `u` and `x` is violated.
fn lines(
    rows: &[Row],
    xl: &mut f64,
    xh: &mut f64,
    lower: &mut Vec<(f64, f64)>,
    upper: &mut Vec<(f64, f64)>,
) -> bool {
    lower.clear();
    upper.clear();
    for r in rows {
        if r.alpha == 0.0 {
            if r.beta > 0.0 {
                *xl = xl.max(r.lo / r.beta);
                *xh = xh.min(r.hi / r.beta);
            } else if r.beta < 0.0 {
                *xl = xl.max(r.hi / r.beta);
                *xh = xh.min(r.lo / r.beta);
            } else if r.lo > 0.0 || r.hi < 0.0 {
                return false;
            }
            continue;
        }
        let q = -r.beta / r.alpha;
        let (l, h) = if r.alpha > 0.0 {
            (r.lo, r.hi)
        } else {
            (r.hi, r.lo)
        };
        if l.is_finite() {
            lower.push((l / r.alpha, q));
        }
        if h.is_finite() {
            upper.push((h / r.alpha, q));
        }
    }
    true
}

/// Projection on `x` of `{(u, x): rows hold, xl <= x <= xh}`: an interval,
/// `None` if empty (with a relative tolerance of 1e-9).
fn project(
    rows: &[Row],
    xl: f64,
    xh: f64,
    lower: &mut Vec<(f64, f64)>,
    upper: &mut Vec<(f64, f64)>,
) -> Option<(f64, f64)> {
    let (mut xl, mut xh) = (xl, xh);
    if !lines(rows, &mut xl, &mut xh, lower, upper) {
        return None;
    }
    for &(p1, q1) in lower.iter() {
        for &(p2, q2) in upper.iter() {
            // p1 + q1 x <= p2 + q2 x
            let dq = q1 - q2;
            let dp = p2 - p1;
            if dq > 0.0 {
                xh = xh.min(dp / dq);
            } else if dq < 0.0 {
                xl = xl.max(dp / dq);
            } else if dp < -1e-9 * (p1.abs() + p2.abs() + 1e-12) {
                return None;
            }
        }
    }
    let tol = 1e-9 * (xl.abs() + xh.abs()) + 1e-14;
    if xl > xh + tol || xl.is_nan() || xh.is_nan() {
        None
    } else {
        Some((xl, xh.max(xl)))
    }
}

/// Largest `u` allowed at `x` by the rows (the lowest upper line).
fn max_u(rows: &[Row], x: f64, lower: &mut Vec<(f64, f64)>, upper: &mut Vec<(f64, f64)>) -> f64 {
    let (mut xl, mut xh) = (f64::NEG_INFINITY, f64::INFINITY);
    lines(rows, &mut xl, &mut xh, lower, upper);
    let u_hi = upper
        .iter()
        .map(|&(p, q)| p + q * x)
        .fold(f64::INFINITY, f64::min);
    let u_lo = lower
        .iter()
        .map(|&(p, q)| p + q * x)
        .fold(f64::NEG_INFINITY, f64::max);
    // x slightly outside K_i (round-off): keep the lower bound.
    if u_hi < u_lo { u_lo } else { u_hi }
}

/// Names the constraints that make stage `i` empty: each one whose removal
/// alone makes the stage feasible.
fn diagnose(c: &Constraints, i: usize, next: (f64, f64), w: &mut Work) -> Failure {
    let mut culprits = Vec::new();
    let feasible = |skip2: Option<usize>, skip1: Option<usize>, w: &mut Work| {
        let xm = c.x_max(i, skip1);
        stage_rows(c, i, next, skip2, &mut w.rows);
        project(&w.rows, 0.0, xm, &mut w.lower, &mut w.upper).is_some()
    };
    for (j, f) in c.second_order().iter().enumerate() {
        if feasible(Some(j), None, w) {
            culprits.push(f.name.clone());
        }
    }
    for (j, f) in c.first_order().iter().enumerate() {
        if feasible(None, Some(j), w) {
            culprits.push(f.name.clone());
        }
    }
    Failure::Empty { index: i, culprits }
}

/// Like [`diagnose`] for the start: which constraints keep `x = 0` out of `K_0`.
fn diagnose_start(c: &Constraints, next: (f64, f64), w: &mut Work) -> Failure {
    let mut culprits = Vec::new();
    for (j, f) in c.second_order().iter().enumerate() {
        stage_rows(c, 0, next, Some(j), &mut w.rows);
        if project(&w.rows, 0.0, 0.0, &mut w.lower, &mut w.upper).is_some() {
            culprits.push(f.name.clone());
        }
    }
    Failure::Empty { index: 0, culprits }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_problem(n: usize, l: f64, v: f64, a: f64) -> Constraints {
        let grid: Vec<f64> = (0..n).map(|k| l * k as f64 / (n - 1) as f64).collect();
        crate::timing::tests::unit_rows(grid, v, |_| a)
    }

    /// Grid 0..5 m, `|s''| <= 1`, `s' <= 10`, and at 3 m a row `s'' + s'^2
    /// <= 0.5` (a large `b s'^2`): the plain passes reach 3 m at the upper
    /// bound of its controllable set (`x_3 = 1`), from where the only step
    /// is to rest at 4 m (`u = -0.5`), and then rest again at the end: two
    /// neighbouring points at rest, no finite time between them. The
    /// solution kept has every interior point moving and meets every row at
    /// both ends of each interval.
    #[test]
    fn a_law_is_kept_off_rest_at_interior_points() {
        let n = 6;
        let mut c = unit_problem(n, 5.0, 10.0, 1.0);
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        let mut hi = vec![1e9; n];
        (a[3], b[3], hi[3]) = (1.0, 1.0, 0.5);
        c.push_second_order(
            crate::timing::ConstraintKind::Force,
            "force cylinder 1",
            &a,
            &b,
            &vec![0.0; n],
            &vec![-1e9; n],
            &hi,
        )
        .unwrap();
        let plain = solve_floored(&c, 0.0).unwrap();
        assert!(plain[4] == 0.0 && plain[5] == 0.0, "{plain:?}");
        let x = solve(&c).unwrap();
        assert_eq!((x[0], x[n - 1]), (0.0, 0.0));
        assert!(x[1..n - 1].iter().all(|v| *v > 1e-3), "{x:?}");
        // every row at both ends of each interval with its constant s''
        for k in 0..n - 1 {
            let u = (x[k + 1] - x[k]) / 2.0;
            assert!(u.abs() <= 1.0 + 1e-12, "s'' {u} on interval {k}");
            for j in [k, k + 1] {
                assert!(a[j] * u + b[j] * x[j] <= hi[j] + 1e-12, "row at {j}: {x:?}");
            }
        }
        assert!(x.iter().all(|v| *v <= 100.0));
    }

    #[test]
    fn grid_speeds_are_the_trapezoid() {
        // v = 1, a = 0.5, L = 4: sdot^2 = min(2 a s, v^2, 2 a (L - s)) exactly
        // at the grid points.
        let c = unit_problem(101, 4.0, 1.0, 0.5);
        let x = solve(&c).unwrap();
        for (k, &s) in c.grid().iter().enumerate() {
            let want = (2.0 * 0.5 * s).min(1.0).min(2.0 * 0.5 * (4.0 - s));
            assert!((x[k] - want).abs() < 1e-9, "k {k}: {} vs {want}", x[k]);
        }
    }

    #[test]
    fn reports_the_constraint_that_makes_a_point_infeasible() {
        // A force-like row a u + c with c outside the bounds at grid point 7.
        let mut c = unit_problem(21, 1.0, 1.0, 1.0);
        let n = 21;
        let mut cc = vec![0.0; n];
        cc[7] = 5.0;
        c.push_second_order(
            crate::timing::ConstraintKind::Force,
            "force cylinder 1",
            &vec![0.0; n],
            &vec![0.0; n],
            &cc,
            &vec![-1.0; n],
            &vec![1.0; n],
        )
        .unwrap();
        match solve(&c) {
            Err(Failure::Empty { index, culprits }) => {
                assert!(index == 7 || index == 6, "index {index}");
                assert_eq!(culprits, ["force cylinder 1"]);
            }
            other => panic!("expected infeasible, got {other:?}"),
        }
        // No limits at all: unbounded.
        let c = Constraints::new(vec![0.0, 1.0, 2.0]).unwrap();
        assert!(matches!(solve(&c), Err(Failure::Unbounded { .. })));
    }
}
