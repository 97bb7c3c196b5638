//! Cubic interpolating splines (C2) in Hermite form.
//!
//! Written here rather than taken from a crate: the kept crates offer no
//! cubic spline with a not-a-knot or clamped end condition and first and
//! second derivatives, and the whole thing is one tridiagonal solve
//! (de Boor, *A Practical Guide to Splines*, ch. IV).
//!
//! On `[x_k, x_{k+1}]`, `h_k = x_{k+1} - x_k`, `d_k = (y_{k+1} - y_k) / h_k`,
//! `t = x - x_k`, the spline is
//! `S(x) = y_k + m_k t + c2_k t^2 + c3_k t^3` with the knot slopes `m_k` from
//! the C2 conditions
//! `h_k m_{k-1} + 2 (h_{k-1} + h_k) m_k + h_{k-1} m_{k+1} = 3 (h_k d_{k-1} + h_{k-1} d_k)`,
//! `c2_k = (3 d_k - 2 m_k - m_{k+1}) / h_k`, `c3_k = (m_k + m_{k+1} - 2 d_k) / h_k^2`.

use crate::{Error, Result};

/// End conditions of a [`CubicSpline`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EndCondition {
    /// Third derivative continuous at the second and last-but-one knots
    /// (the default of most libraries; a parabola through 3 points).
    NotAKnot,
    /// `S'' = 0` at both ends.
    Natural,
    /// Given first derivatives at the first and last knot.
    Clamped(f64, f64),
}

/// A C2 cubic spline through `(x_k, y_k)`, `x` strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Knot slopes `m_k = S'(x_k)`.
    m: Vec<f64>,
}

impl CubicSpline {
    /// Interpolates `y(x)`. Needs at least 2 points, finite values and
    /// strictly increasing `x`.
    pub fn new(x: &[f64], y: &[f64], end: EndCondition) -> Result<Self> {
        let n = x.len();
        if n < 2 || y.len() != n {
            return Err(Error::input(
                "spline",
                format!("need >= 2 points and equal lengths (x {n}, y {})", y.len()),
            ));
        }
        if x.iter().chain(y).any(|v| !v.is_finite()) {
            return Err(Error::input("spline", "non-finite sample"));
        }
        if let Some(k) = (1..n).find(|&k| x[k] <= x[k - 1]) {
            return Err(Error::input(
                "spline",
                format!("abscissae not strictly increasing at sample {k}"),
            ));
        }
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let d: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
        let mut m = vec![0.0; n];
        let end = match end {
            EndCondition::NotAKnot if n < 4 => None,
            e => Some(e),
        };
        match end {
            None if n == 2 => m.fill(d[0]),
            None => {
                // n == 3 not-a-knot: the parabola through the three points.
                let c = (d[1] - d[0]) / (x[2] - x[0]);
                m[0] = d[0] - c * h[0];
                m[1] = d[0] + c * h[0];
                m[2] = d[1] + c * h[1];
            }
            Some(e) => {
                // Tridiagonal system: sub[k] m[k-1] + dia[k] m[k] + sup[k] m[k+1] = rhs[k].
                let mut sub = vec![0.0; n];
                let mut dia = vec![0.0; n];
                let mut sup = vec![0.0; n];
                let mut rhs = vec![0.0; n];
                for k in 1..n - 1 {
                    sub[k] = h[k];
                    dia[k] = 2.0 * (h[k - 1] + h[k]);
                    sup[k] = h[k - 1];
                    rhs[k] = 3.0 * (h[k] * d[k - 1] + h[k - 1] * d[k]);
                }
                match e {
                    EndCondition::Clamped(a, b) => {
                        dia[0] = 1.0;
                        rhs[0] = a;
                        dia[n - 1] = 1.0;
                        rhs[n - 1] = b;
                    }
                    EndCondition::Natural => {
                        dia[0] = 2.0;
                        sup[0] = 1.0;
                        rhs[0] = 3.0 * d[0];
                        sub[n - 1] = 1.0;
                        dia[n - 1] = 2.0;
                        rhs[n - 1] = 3.0 * d[n - 2];
                    }
                    EndCondition::NotAKnot => {
                        let w = h[0] + h[1];
                        dia[0] = h[1];
                        sup[0] = w;
                        rhs[0] = ((h[0] + 2.0 * w) * h[1] * d[0] + h[0] * h[0] * d[1]) / w;
                        let (ha, hb) = (h[n - 2], h[n - 3]);
                        let w = ha + hb;
                        sub[n - 1] = w;
                        dia[n - 1] = hb;
                        rhs[n - 1] = (ha * ha * d[n - 3] + (2.0 * w + ha) * hb * d[n - 2]) / w;
                    }
                }
                // Thomas algorithm (the systems are diagonally dominant
                // except the not-a-knot end rows, which stay well posed).
                for k in 1..n {
                    let f = sub[k] / dia[k - 1];
                    dia[k] -= f * sup[k - 1];
                    rhs[k] -= f * rhs[k - 1];
                }
                m[n - 1] = rhs[n - 1] / dia[n - 1];
                for k in (0..n - 1).rev() {
                    m[k] = (rhs[k] - sup[k] * m[k + 1]) / dia[k];
                }
                if m.iter().any(|v| !v.is_finite()) {
                    return Err(Error::Numerical("spline: singular system".into()));
                }
            }
        }
        Ok(Self {
            x: x.to_vec(),
            y: y.to_vec(),
            m,
        })
    }

    /// A C1 cubic Hermite interpolant with the given knot slopes `m` (used
    /// for the monotone Fritsch-Carlson variant); inputs as for
    /// [`new`](Self::new).
    pub fn from_slopes(x: &[f64], y: &[f64], m: &[f64]) -> Result<Self> {
        let mut s = Self::new(x, y, EndCondition::NotAKnot)?;
        if m.len() != x.len() || m.iter().any(|v| !v.is_finite()) {
            return Err(Error::input("spline", "need one finite slope per knot"));
        }
        s.m = m.to_vec();
        Ok(s)
    }

    /// Monotone (Fritsch-Carlson) C1 interpolant of non-decreasing data with
    /// end slopes `m0`, `m1`: no overshoot between knots.
    pub fn monotone(x: &[f64], y: &[f64], m0: f64, m1: f64) -> Result<Self> {
        let n = x.len();
        let mut s = Self::new(x, y, EndCondition::NotAKnot)?;
        let d: Vec<f64> = (0..n - 1)
            .map(|k| (y[k + 1] - y[k]) / (x[k + 1] - x[k]))
            .collect();
        let mut m = vec![0.0; n];
        m[0] = m0;
        m[n - 1] = m1;
        for k in 1..n - 1 {
            m[k] = if d[k - 1] * d[k] <= 0.0 {
                0.0
            } else {
                // weighted harmonic mean (Fritsch & Butland)
                let (h0, h1) = (x[k] - x[k - 1], x[k + 1] - x[k]);
                let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
                (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
            };
        }
        // Fritsch-Carlson limiter: alpha^2 + beta^2 <= 9 per interval.
        for k in 0..n - 1 {
            if d[k] == 0.0 {
                m[k] = 0.0;
                m[k + 1] = 0.0;
                continue;
            }
            let (a, b) = (m[k] / d[k], m[k + 1] / d[k]);
            let r = a * a + b * b;
            if r > 9.0 {
                let t = 3.0 / r.sqrt();
                m[k] = t * a * d[k];
                m[k + 1] = t * b * d[k];
            }
        }
        s.m = m;
        Ok(s)
    }

    /// The extreme values `(min, max)` of the cubic on interval `k`
    /// (its ends and where `S' = 0` inside).
    pub fn interval_extremes(&self, k: usize) -> (f64, f64) {
        let (x0, x1) = (self.x[k], self.x[k + 1]);
        let h = x1 - x0;
        let d = (self.y[k + 1] - self.y[k]) / h;
        let (m0, m1) = (self.m[k], self.m[k + 1]);
        let c2 = (3.0 * d - 2.0 * m0 - m1) / h;
        let c3 = (m0 + m1 - 2.0 * d) / (h * h);
        // S'(t) = m0 + 2 c2 t + 3 c3 t^2
        let (a, b, c) = (3.0 * c3, 2.0 * c2, m0);
        let mut lo = self.y[k].min(self.y[k + 1]);
        let mut hi = self.y[k].max(self.y[k + 1]);
        let mut at = |t: f64| {
            if t > 0.0 && t < h {
                let v = self.eval_in(k, x0 + t).0;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        };
        if a.abs() < 1e-300 {
            if b != 0.0 {
                at(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let r = disc.sqrt();
                at((-b + r) / (2.0 * a));
                at((-b - r) / (2.0 * a));
            }
        }
        (lo, hi)
    }

    /// Replaces the slopes at the two knots of interval `k` by
    /// shape-preserving ones (Fritsch-Carlson: zero at a local extremum of
    /// the data, else at most three times the smaller neighbouring secant,
    /// with its sign): the interpolant then stays between its knot values on
    /// the intervals next to them. The spline is C1 there.
    pub fn limit_slopes(&mut self, k: usize) {
        let n = self.x.len();
        let sec = |j: usize| (self.y[j + 1] - self.y[j]) / (self.x[j + 1] - self.x[j]);
        for j in [k, k + 1] {
            let left = (j > 0).then(|| sec(j - 1));
            let right = (j + 1 < n).then(|| sec(j));
            let m = self.m[j];
            self.m[j] = match (left, right) {
                (Some(l), Some(r)) if l * r <= 0.0 => 0.0,
                (Some(l), Some(r)) => {
                    let cap = 3.0 * l.abs().min(r.abs());
                    if m * l <= 0.0 {
                        0.0
                    } else {
                        m.signum() * m.abs().min(cap)
                    }
                }
                (Some(d), None) | (None, Some(d)) => {
                    if m * d <= 0.0 {
                        0.0
                    } else {
                        m.signum() * m.abs().min(3.0 * d.abs())
                    }
                }
                (None, None) => m,
            };
        }
    }

    /// Knot abscissae.
    pub fn knots(&self) -> &[f64] {
        &self.x
    }

    /// Index `k` of the interval `[x_k, x_{k+1}]` holding `x` (clamped to the
    /// first / last interval outside the range).
    pub fn interval(&self, x: f64) -> usize {
        let n = self.x.len();
        match self.x.partition_point(|&v| v <= x) {
            0 => 0,
            p if p >= n => n - 2,
            p => p - 1,
        }
    }

    /// `(S, S', S'')` at `x`, evaluated on interval `k` (see
    /// [`interval`](Self::interval); outside the range the end cubic is
    /// extrapolated).
    pub fn eval_in(&self, k: usize, x: f64) -> (f64, f64, f64) {
        let h = self.x[k + 1] - self.x[k];
        let d = (self.y[k + 1] - self.y[k]) / h;
        let (m0, m1) = (self.m[k], self.m[k + 1]);
        let c2 = (3.0 * d - 2.0 * m0 - m1) / h;
        let c3 = (m0 + m1 - 2.0 * d) / (h * h);
        let t = x - self.x[k];
        (
            self.y[k] + t * (m0 + t * (c2 + t * c3)),
            m0 + t * (2.0 * c2 + 3.0 * t * c3),
            2.0 * c2 + 6.0 * t * c3,
        )
    }

    /// `(S, S', S'')` at `x`.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        self.eval_in(self.interval(x), x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_cubic_exactly_with_not_a_knot() {
        // Not-a-knot reproduces any cubic polynomial.
        let f = |x: f64| 0.3 - 1.2 * x + 0.7 * x * x - 0.25 * x * x * x;
        let x: Vec<f64> = [0.0, 0.4, 1.1, 1.5, 2.3, 3.0, 3.2].to_vec();
        let y: Vec<f64> = x.iter().map(|&v| f(v)).collect();
        let s = CubicSpline::new(&x, &y, EndCondition::NotAKnot).unwrap();
        for k in 0..=64 {
            let v = 3.2 * k as f64 / 64.0;
            let (a, b, c) = s.eval(v);
            assert!((a - f(v)).abs() < 1e-12);
            assert!((b - (-1.2 + 1.4 * v - 0.75 * v * v)).abs() < 1e-11);
            assert!((c - (1.4 - 1.5 * v)).abs() < 1e-10);
        }
    }

    #[test]
    fn natural_and_clamped_end_conditions_hold() {
        let x = [0.0, 1.0, 2.5, 3.0, 4.0];
        let y = [0.0, 0.8, 0.1, -0.4, 0.3];
        let s = CubicSpline::new(&x, &y, EndCondition::Natural).unwrap();
        assert!(s.eval(0.0).2.abs() < 1e-12 && s.eval_in(3, 4.0).2.abs() < 1e-12);
        let s = CubicSpline::new(&x, &y, EndCondition::Clamped(0.5, -2.0)).unwrap();
        assert!((s.eval(0.0).1 - 0.5).abs() < 1e-12);
        assert!((s.eval_in(3, 4.0).1 + 2.0).abs() < 1e-12);
        // C2 at the inner knots, interpolation at all.
        for k in 1..4 {
            let l = s.eval_in(k - 1, x[k]);
            let r = s.eval_in(k, x[k]);
            assert!((l.0 - y[k]).abs() < 1e-12 && (r.0 - y[k]).abs() < 1e-12);
            assert!((l.1 - r.1).abs() < 1e-10 && (l.2 - r.2).abs() < 1e-9);
        }
    }

    #[test]
    fn short_inputs_and_bad_inputs() {
        let s = CubicSpline::new(&[0.0, 2.0], &[1.0, 2.0], EndCondition::NotAKnot).unwrap();
        assert_eq!(s.eval(1.0), (1.5, 0.5, 0.0));
        let s =
            CubicSpline::new(&[0.0, 1.0, 3.0], &[0.0, 1.0, 9.0], EndCondition::NotAKnot).unwrap();
        let (a, b, c) = s.eval(2.0);
        assert!((a - 4.0).abs() < 1e-12 && (b - 4.0).abs() < 1e-12 && (c - 2.0).abs() < 1e-12);
        assert!(CubicSpline::new(&[0.0, 0.0], &[1.0, 2.0], EndCondition::Natural).is_err());
        assert!(CubicSpline::new(&[0.0, 1.0], &[1.0, f64::NAN], EndCondition::Natural).is_err());
        assert!(CubicSpline::new(&[0.0], &[1.0], EndCondition::Natural).is_err());
    }
}
