//! Clamped-free Euler–Bernoulli cantilever mode shapes (model.md section 2)
//! and Gauss–Legendre quadrature.
//!
//! ```text
//! phi_p(xi) = [cosh(b xi) - cos(b xi) - s_p (sinh(b xi) - sin(b xi))] / N_p
//! s_p = (cosh b + cos b) / (sinh b + sin b),   1 + cos b cosh b = 0
//! ```
//! normalised so that `phi_p(1) = 1`. The hyperbolic terms are evaluated in
//! the cancellation-free form
//! `cosh(bx) - s sinh(bx) = e^{-bx} + (1 - s) sinh(bx)` with
//! `(1 - s) = (sin b - cos b - e^{-b}) / (sinh b + sin b)` and
//! `sinh(bx) / (sinh b + sin b)` written with decaying exponentials only, so
//! modes up to p = 6 (and beyond) keep full precision.

/// Maximum number of modes per link supported.
pub const MAX_MODES: usize = 6;

/// The `p`-th root (1-based) of `1 + cos b cosh b = 0`, by Newton on the
/// equivalent, well-scaled `f(b) = cos b + 1 / cosh b`.
pub fn cantilever_root(p: usize) -> f64 {
    let mut b = (2.0 * p as f64 - 1.0) * std::f64::consts::FRAC_PI_2;
    if p == 1 {
        b = 1.875;
    }
    for _ in 0..100 {
        let f = b.cos() + 1.0 / b.cosh();
        let df = -b.sin() - b.tanh() / b.cosh();
        let step = f / df;
        b -= step;
        if step.abs() < 1e-15 * b {
            break;
        }
    }
    b
}

/// One cantilever mode `phi(xi)` on the unit interval, with derivatives in `xi`.
#[derive(Debug, Clone, Copy)]
pub struct CantileverMode {
    /// Eigenvalue `b_p`.
    pub b: f64,
    /// `sigma = s_p`.
    s: f64,
    /// `c1 = (1 - s_p)(sinh b + sin b) = sin b - cos b - e^{-b}`, bounded.
    c1: f64,
    /// `1 / (1 - e^{-2b} + 2 sin b e^{-b})`: `sinh(b xi) / (sinh b + sin b)`
    /// is `(e^{b(xi-1)} - e^{-b(xi+1)}) * den_inv`.
    den_inv: f64,
    /// Normalisation `1/N_p` (so that `phi(1) = 1`).
    norm_inv: f64,
}

impl CantileverMode {
    /// Mode `p` (1-based).
    pub fn new(p: usize) -> Self {
        let b = cantilever_root(p);
        let eb = (-b).exp();
        let sinh_plus_sin = 0.5 * (b.exp() - eb) + b.sin();
        let s = (b.cosh() + b.cos()) / sinh_plus_sin;
        let c1 = b.sin() - b.cos() - eb;
        let den_inv = 1.0 / (1.0 - eb * eb + 2.0 * b.sin() * eb);
        let mut m = Self {
            b,
            s,
            c1,
            den_inv,
            norm_inv: 1.0,
        };
        let n = m.raw(1.0)[0];
        m.norm_inv = 1.0 / n;
        m
    }

    /// Unnormalised `[phi, phi', phi'', phi''']` (derivatives in `xi`).
    fn raw(&self, xi: f64) -> [f64; 4] {
        let b = self.b;
        let bx = b * xi;
        let e_m = (-bx).exp();
        let (sn, cs) = bx.sin_cos();
        // (1 - s) sinh(bx) = c1 * den_inv * (e^{b(xi-1)} - e^{-b(xi+1)}),
        // (1 - s) cosh(bx) = c1 * den_inv * (e^{b(xi-1)} + e^{-b(xi+1)}).
        let c = self.c1 * self.den_inv;
        let ep = (b * (xi - 1.0)).exp();
        let en = (-b * (xi + 1.0)).exp();
        let sh = c * (ep - en);
        let ch = c * (ep + en);
        let s = self.s;
        [
            e_m - cs + s * sn + sh,
            b * (-e_m + sn + s * cs + ch),
            b * b * (e_m + cs - s * sn + sh),
            b * b * b * (-e_m - sn - s * cs + ch),
        ]
    }

    /// `[phi, dphi/dxi, d2phi/dxi2]` at `xi` in `[0, 1]`, normalised.
    pub fn eval(&self, xi: f64) -> [f64; 3] {
        let r = self.raw(xi);
        [
            r[0] * self.norm_inv,
            r[1] * self.norm_inv,
            r[2] * self.norm_inv,
        ]
    }
}

/// Gauss–Legendre nodes and weights on `[0, 1]` with `n` points (Newton on
/// the Legendre recurrence; exact for polynomials of degree `2n - 1`).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut t = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, t);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * t * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            if n == 1 {
                p1 = t;
                p0 = 1.0;
            }
            dp = n as f64 * (t * p1 - p0) / (t * t - 1.0);
            let dt = p1 / dp;
            t -= dt;
            if dt.abs() < 1e-16 {
                break;
            }
        }
        x[i] = 0.5 * (1.0 - t);
        w[i] = 1.0 / ((1.0 - t * t) * dp * dp);
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_match_published_values() {
        let pub_b = [
            1.8751040687,
            4.6940911330,
            7.8547574382,
            10.9955407349,
            14.1371683910,
            17.2787595320,
        ];
        for (p, b) in pub_b.iter().enumerate() {
            let r = cantilever_root(p + 1);
            assert!((r - b).abs() < 1e-9, "root {p}: {r} vs {b}");
            assert!((1.0 + r.cos() * r.cosh()).abs() < 1e-9 * r.cosh());
        }
    }

    /// Naive closed form (fine for small b) agrees with the stable form.
    #[test]
    fn stable_form_matches_textbook_form() {
        for p in 1..=3 {
            let m = CantileverMode::new(p);
            let b = m.b;
            let s = (b.cosh() + b.cos()) / (b.sinh() + b.sin());
            let f = |x: f64| (b * x).cosh() - (b * x).cos() - s * ((b * x).sinh() - (b * x).sin());
            let n = f(1.0);
            for k in 0..=10 {
                let x = k as f64 / 10.0;
                assert!((m.eval(x)[0] - f(x) / n).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn boundary_conditions_and_orthogonality_all_six_modes() {
        let (x, w) = gauss_legendre(60);
        let modes: Vec<_> = (1..=MAX_MODES).map(CantileverMode::new).collect();
        for (p, m) in modes.iter().enumerate() {
            let e0 = m.eval(0.0);
            assert!(
                e0[0].abs() < 1e-12 && e0[1].abs() < 1e-10,
                "clamped end, mode {p}"
            );
            let e1 = m.eval(1.0);
            assert!((e1[0] - 1.0).abs() < 1e-12);
            assert!(e1[2].abs() < 1e-9 * m.b * m.b, "free end moment, mode {p}");
            assert!(
                m.raw(1.0)[3].abs() * m.norm_inv < 1e-8 * m.b.powi(3),
                "free end shear"
            );
        }
        for p in 0..MAX_MODES {
            for r in 0..MAX_MODES {
                let mass: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(&xi, &wi)| wi * modes[p].eval(xi)[0] * modes[r].eval(xi)[0])
                    .sum();
                let stiff: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(&xi, &wi)| wi * modes[p].eval(xi)[2] * modes[r].eval(xi)[2])
                    .sum();
                if p == r {
                    // int phi''^2 = b^4 int phi^2
                    assert!((stiff / mass - modes[p].b.powi(4)).abs() < 1e-8 * stiff / mass);
                    // phi(1) = 1 normalisation makes int phi^2 = 1/4 exactly
                    assert!((mass - 0.25).abs() < 1e-10, "int phi^2 = {mass}");
                } else {
                    assert!(mass.abs() < 1e-10, "orthogonality {p} {r}: {mass}");
                }
            }
        }
    }

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let (x, w) = gauss_legendre(7);
        for d in 0..14 {
            let i: f64 = x.iter().zip(&w).map(|(xi, wi)| wi * xi.powi(d)).sum();
            assert!((i - 1.0 / (d as f64 + 1.0)).abs() < 1e-14, "degree {d}");
        }
    }
}
