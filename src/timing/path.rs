//! The geometric joint path `alpha(s)` the time law runs along.

use super::spline::{CubicSpline, EndCondition};
use crate::{Error, Result};

/// Joint angles along the path, `alpha(s)`, as one C2 not-a-knot cubic
/// spline per joint (see [`super::spline`]).
///
/// `s` is the path parameter, the tip arc length in m along the planned
/// path (strictly increasing); `alpha_i` the relative joint angles of
/// model.md section 1, rad. Derivatives are with respect to `s`:
/// `alpha' = d alpha / ds` (rad/m), `alpha'' = d^2 alpha / ds^2` (rad/m^2).
/// With a time law `s(t)`: `alpha_dot = alpha' s_dot`,
/// `alpha_ddot = alpha' s_ddot + alpha'' s_dot^2`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPath {
    s: Vec<f64>,
    joints: Vec<CubicSpline>,
}

impl JointPath {
    /// Interpolates the samples `alpha[k][i]` (sample `k`, joint `i`) given at
    /// `s[k]`. Needs at least 2 samples, the same number of joints (>= 1) in
    /// each, finite values and strictly increasing `s`.
    pub fn new<A: AsRef<[f64]>>(s: &[f64], alpha: &[A]) -> Result<Self> {
        if s.len() < 2 || alpha.len() != s.len() {
            return Err(Error::input(
                "joint path",
                format!(
                    "need >= 2 samples and one joint vector per sample (s {}, alpha {})",
                    s.len(),
                    alpha.len()
                ),
            ));
        }
        let n = alpha[0].as_ref().len();
        if n == 0 {
            return Err(Error::input("joint path", "no joints"));
        }
        if let Some(k) = alpha.iter().position(|a| a.as_ref().len() != n) {
            return Err(Error::input(
                "joint path",
                format!(
                    "sample {k} has {} joints, expected {n}",
                    alpha[k].as_ref().len()
                ),
            ));
        }
        if let Some(k) = (1..s.len()).find(|&k| s[k].is_nan() || s[k] <= s[k - 1]) {
            return Err(Error::input(
                "joint path",
                format!("s not strictly increasing at sample {k}"),
            ));
        }
        let mut joints = Vec::with_capacity(n);
        let mut col = vec![0.0; s.len()];
        for i in 0..n {
            for (c, a) in col.iter_mut().zip(alpha) {
                *c = a.as_ref()[i];
            }
            let sp = CubicSpline::new(s, &col, EndCondition::NotAKnot)
                .map_err(|e| Error::input("joint path", format!("joint {}: {e}", i + 1)))?;
            joints.push(sp);
        }
        Ok(Self {
            s: s.to_vec(),
            joints,
        })
    }

    /// [`new`](Self::new), kept within the joint ranges `ranges[i] = [lo,
    /// hi]` (rad; `None`: no range): where the C2 spline of a joint would
    /// leave its range between two samples (a corner of the path makes it
    /// overshoot), the slopes at that interval's knots are replaced by
    /// shape-preserving ones ([`CubicSpline::limit_slopes`]), repeated until
    /// no interval leaves the range or every knot was limited. Samples
    /// inside the range then give a path inside it.
    pub fn within<A: AsRef<[f64]>>(
        s: &[f64],
        alpha: &[A],
        ranges: &[Option<[f64; 2]>],
    ) -> Result<Self> {
        let mut p = Self::new(s, alpha)?;
        for (sp, r) in p.joints.iter_mut().zip(ranges) {
            let Some([lo, hi]) = *r else { continue };
            for _ in 0..s.len() {
                let bad: Vec<usize> = (0..s.len() - 1)
                    .filter(|&k| {
                        let (a, b) = sp.interval_extremes(k);
                        a < lo || b > hi
                    })
                    .collect();
                if bad.is_empty() {
                    break;
                }
                for k in bad {
                    sp.limit_slopes(k);
                }
            }
        }
        Ok(p)
    }

    /// Number of joints `n`.
    pub fn joints(&self) -> usize {
        self.joints.len()
    }

    /// The sample abscissae `s_k` (m).
    pub fn samples(&self) -> &[f64] {
        &self.s
    }

    /// First and last `s` (m).
    pub fn range(&self) -> (f64, f64) {
        (self.s[0], self.s[self.s.len() - 1])
    }

    /// Path length `L = s_last - s_first` (m).
    pub fn length(&self) -> f64 {
        self.s[self.s.len() - 1] - self.s[0]
    }

    /// `n_points` equally spaced values of `s` from the first to the last
    /// sample, ends included exactly (`n_points >= 2`).
    pub fn uniform_grid(&self, n_points: usize) -> Vec<f64> {
        let n = n_points.max(2);
        let (a, b) = self.range();
        (0..n)
            .map(|k| {
                if k == n - 1 {
                    b
                } else {
                    a + (b - a) * k as f64 / (n - 1) as f64
                }
            })
            .collect()
    }

    /// Evaluates `alpha(s)`, `alpha'(s)`, `alpha''(s)` into the slices (each
    /// of length [`joints`](Self::joints)); no allocation. Outside the range
    /// the end cubics are extrapolated.
    pub fn eval_into(&self, s: f64, alpha: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        let k = self.joints[0].interval(s);
        for (i, sp) in self.joints.iter().enumerate() {
            let (a, b, c) = sp.eval_in(k, s);
            alpha[i] = a;
            d1[i] = b;
            d2[i] = c;
        }
    }

    /// `alpha(s)` (rad).
    pub fn alpha(&self, s: f64) -> Vec<f64> {
        self.joints.iter().map(|sp| sp.eval(s).0).collect()
    }

    /// `alpha'(s)` (rad/m).
    pub fn alpha_d1(&self, s: f64) -> Vec<f64> {
        self.joints.iter().map(|sp| sp.eval(s).1).collect()
    }

    /// `alpha''(s)` (rad/m^2).
    pub fn alpha_d2(&self, s: f64) -> Vec<f64> {
        self.joints.iter().map(|sp| sp.eval(s).2).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_differentiates_a_smooth_path() {
        // alpha_1 = sin(s), alpha_2 = 0.3 s^2 on s in [0, 2], 41 samples.
        let s: Vec<f64> = (0..41).map(|k| 0.05 * k as f64).collect();
        let a: Vec<[f64; 2]> = s.iter().map(|&v| [v.sin(), 0.3 * v * v]).collect();
        let p = JointPath::new(&s, &a).unwrap();
        assert_eq!(p.joints(), 2);
        assert!((p.length() - 2.0).abs() < 1e-12);
        let (mut x, mut d1, mut d2) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for k in 0..=100 {
            let v = 0.02 * k as f64;
            p.eval_into(v, &mut x, &mut d1, &mut d2);
            assert!((x[0] - v.sin()).abs() < 1e-6);
            assert!((d1[0] - v.cos()).abs() < 1e-4);
            assert!((d2[0] + v.sin()).abs() < 2e-2);
            assert!((x[1] - 0.3 * v * v).abs() < 1e-12);
            assert!((d1[1] - 0.6 * v).abs() < 1e-11);
            assert!((d2[1] - 0.6).abs() < 1e-9);
        }
    }

    #[test]
    fn within_keeps_a_corner_inside_the_range_and_leaves_a_smooth_path_alone() {
        // two samples on the upper limit: the C2 spline bulges above it
        let s = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let a = [[0.0], [0.6], [1.0], [1.0], [0.4], [0.0]];
        let free = JointPath::new(&s, &a).unwrap();
        let peak = (0..=400)
            .map(|k| free.alpha(5.0 * k as f64 / 400.0)[0])
            .fold(f64::MIN, f64::max);
        assert!(peak > 1.0 + 1e-3, "{peak}");
        let kept = JointPath::within(&s, &a, &[Some([-0.1, 1.0])]).unwrap();
        for k in 0..=400 {
            let v = kept.alpha(5.0 * k as f64 / 400.0)[0];
            assert!((-0.1..=1.0 + 1e-12).contains(&v), "{v}");
        }
        // still through the samples
        assert!((kept.alpha(2.0)[0] - 1.0).abs() < 1e-12);
        // far from the range: the C2 spline unchanged
        let wide = JointPath::within(&s, &a, &[Some([-1.0, 2.0])]).unwrap();
        assert_eq!(wide, free);
    }

    #[test]
    fn rejects_bad_samples() {
        assert!(JointPath::new(&[0.0, 1.0], &[[0.0], [1.0], [2.0]]).is_err());
        assert!(JointPath::new(&[0.0, 0.0], &[[0.0], [1.0]]).is_err());
        assert!(JointPath::new(&[0.0, 1.0], &[vec![0.0], vec![1.0, 2.0]]).is_err());
        assert!(JointPath::new(&[0.0, 1.0], &[[0.0], [f64::INFINITY]]).is_err());
        let empty: [[f64; 0]; 2] = [[], []];
        assert!(JointPath::new(&[0.0, 1.0], &empty).is_err());
    }
}
