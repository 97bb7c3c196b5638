//! Robust input shapers (Singer & Seering 1990, "Preshaping command inputs
//! to reduce system vibration"; Singhose et al. for the sensitivity curves).
//!
//! A shaper is a train of impulses `(t_j, A_j)`, `A_j > 0`, `sum A_j = 1`;
//! convolved with a command it leaves, on a mode of natural frequency `f`
//! (`w = 2 pi f`) and damping ratio `zeta`, the residual vibration times
//! `V = exp(-zeta w t_last) |sum_j A_j exp(zeta w t_j) exp(i w_d t_j)|`,
//! `w_d = w sqrt(1 - zeta^2)`, of the unshaped command.
//!
//! ZVD (zero vibration and derivative), designed at `f`, `zeta`:
//! `K = exp(-zeta pi / sqrt(1 - zeta^2))`, `T_d = 1 / (f sqrt(1 - zeta^2))`,
//! impulses `[1, 2K, K^2] / (1 + K)^2` at `[0, T_d / 2, T_d]`. Undamped,
//! `V = cos^2(pi f_true / (2 f))`: 5.4 % at a 15 % frequency error.

/// An impulse train `(t_j` in s`, A_j)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaper {
    /// `(t_j, A_j)`, `t_0 = 0`, sorted, `sum A_j = 1`.
    pub impulses: Vec<(f64, f64)>,
    /// Hz, the frequencies of the ZVD stages.
    pub design_hz: Vec<f64>,
    /// Damping ratio designed for.
    pub damping_ratio: f64,
}

impl Shaper {
    /// ZVD shaper at `f_hz` (> 0) and damping ratio `zeta` (in `[0, 1)`).
    pub fn zvd(f_hz: f64, zeta: f64) -> Self {
        let r = (1.0 - zeta * zeta).sqrt();
        let k = (-zeta * std::f64::consts::PI / r).exp();
        let td = 1.0 / (f_hz * r);
        let n = (1.0 + k) * (1.0 + k);
        Self {
            impulses: vec![(0.0, 1.0 / n), (0.5 * td, 2.0 * k / n), (td, k * k / n)],
            design_hz: vec![f_hz],
            damping_ratio: zeta,
        }
    }

    /// ZV (zero vibration) shaper at `f_hz` (> 0), damping ratio `zeta`:
    /// impulses `[1, K] / (1 + K)` at `[0, T_d / 2]` (half the ZVD's span;
    /// undamped `V = |cos(pi f_true / (2 f))|`, 23 % at a 15 % error).
    pub fn zv(f_hz: f64, zeta: f64) -> Self {
        let r = (1.0 - zeta * zeta).sqrt();
        let k = (-zeta * std::f64::consts::PI / r).exp();
        let td = 1.0 / (f_hz * r);
        Self {
            impulses: vec![(0.0, 1.0 / (1.0 + k)), (0.5 * td, k / (1.0 + k))],
            design_hz: vec![f_hz],
            damping_ratio: zeta,
        }
    }

    /// Largest [`Shaper::residual`] over `[f_hz (1 - rob), f_hz (1 + rob)]`
    /// (41 points), damping `zeta`: the shaper's worst case on a mode
    /// known to within `+-rob`.
    pub fn worst_residual(&self, f_hz: f64, rob: f64, zeta: f64) -> f64 {
        (0..=40)
            .map(|k| self.residual(f_hz * (1.0 - rob + 2.0 * rob * k as f64 / 40.0), zeta))
            .fold(0.0, f64::max)
    }

    /// Cascade of ZVD stages covering `[f_lo (1 - rob), f_hi (1 + rob)]`:
    /// `m` stages (at most `max_stages`), stage `j` centred on the band
    /// `[E rho^j, E rho^(j+1)]`, `E = f_lo (1 - rob)`, `rho` the `m`-th root
    /// of the whole ratio; one stage when `f_lo = f_hi` (then exactly
    /// `zvd(f_lo)`).
    pub fn covering(f_lo: f64, f_hi: f64, rob: f64, zeta: f64, max_stages: usize) -> Self {
        let band = (1.0 + rob) / (1.0 - rob);
        let e = f_lo * (1.0 - rob);
        let ratio = f_hi * (1.0 + rob) / e;
        let m = ((ratio.ln() / band.ln() - 1e-9).ceil() as usize).clamp(1, max_stages.max(1));
        let rho = ratio.powf(1.0 / m as f64);
        let mut out = Self::zvd(e * 0.5 * (1.0 + rho), zeta);
        for j in 1..m {
            out = out.cascade(&Self::zvd(e * rho.powi(j as i32) * 0.5 * (1.0 + rho), zeta));
        }
        out
    }

    /// Convolution of two shapers (impulses at equal times merged).
    pub fn cascade(&self, other: &Shaper) -> Self {
        let mut imp: Vec<(f64, f64)> =
            Vec::with_capacity(self.impulses.len() * other.impulses.len());
        for &(t1, a1) in &self.impulses {
            for &(t2, a2) in &other.impulses {
                imp.push((t1 + t2, a1 * a2));
            }
        }
        imp.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(imp.len());
        for (t, a) in imp {
            match merged.last_mut() {
                Some(last) if (t - last.0).abs() < 1e-9 => last.1 += a,
                _ => merged.push((t, a)),
            }
        }
        let mut design_hz = self.design_hz.clone();
        design_hz.extend_from_slice(&other.design_hz);
        Self {
            impulses: merged,
            design_hz,
            damping_ratio: self.damping_ratio,
        }
    }

    /// s, time from the first to the last impulse (the time it adds).
    pub fn span(&self) -> f64 {
        self.impulses.last().map_or(0.0, |p| p.0)
    }

    /// Residual vibration ratio `V` on a mode of `f_hz`, damping `zeta`
    /// (module docs): 0 = none left, 1 = as much as without shaping.
    pub fn residual(&self, f_hz: f64, zeta: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let tl = self.span();
        let (mut c, mut s) = (0.0, 0.0);
        for &(t, a) in &self.impulses {
            let e = a * (zeta * w * (t - tl)).exp();
            c += e * (wd * t).cos();
            s += e * (wd * t).sin();
        }
        c.hypot(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zvd_cancels_its_mode_and_is_robust() {
        for zeta in [0.0, 0.02, 0.1] {
            let z = Shaper::zvd(0.8, zeta);
            let sum: f64 = z.impulses.iter().map(|p| p.1).sum();
            assert!((sum - 1.0).abs() < 1e-14);
            assert!(z.residual(0.8, zeta) < 1e-12);
        }
        // Undamped closed form cos^2(pi r / 2) at r = 0.85 and 1.15.
        let z = Shaper::zvd(1.0, 0.0);
        for r in [0.85, 1.15] {
            let want = (std::f64::consts::FRAC_PI_2 * r).cos().powi(2);
            assert!((z.residual(r, 0.0) - want).abs() < 1e-12);
            assert!(want < 0.055);
        }
        assert!((z.span() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn zv_cancels_its_mode_with_half_the_span() {
        for zeta in [0.0, 0.02, 0.1] {
            let z = Shaper::zv(0.8, zeta);
            let sum: f64 = z.impulses.iter().map(|p| p.1).sum();
            assert!((sum - 1.0).abs() < 1e-14);
            assert!(z.residual(0.8, zeta) < 1e-12);
            assert!((2.0 * z.span() - Shaper::zvd(0.8, zeta).span()).abs() < 1e-12);
        }
        // undamped closed form |cos(pi r / 2)|, worst at the band's edge
        let z = Shaper::zv(1.0, 0.0);
        let want = (std::f64::consts::FRAC_PI_2 * 0.85).cos();
        assert!((z.residual(0.85, 0.0) - want).abs() < 1e-12);
        assert!((z.worst_residual(1.0, 0.15, 0.0) - want).abs() < 1e-12);
        // a ZVD at f leaves a mode at 2 f untouched; a ZV at 2 f cancels it
        let zvd = Shaper::zvd(0.5, 0.0);
        assert!(zvd.residual(1.0, 0.0) > 0.999);
        assert!(zvd.cascade(&Shaper::zv(1.0, 0.0)).residual(1.0, 0.0) < 1e-12);
    }

    #[test]
    fn covering_cascade_covers_the_band() {
        let one = Shaper::covering(0.5, 0.5, 0.15, 0.02, 3);
        assert_eq!(one.design_hz.len(), 1);
        assert!((one.design_hz[0] - 0.5).abs() < 1e-12);
        let c = Shaper::covering(0.5, 0.8, 0.15, 0.02, 3);
        assert_eq!(c.design_hz.len(), 3);
        for k in 0..=40 {
            let f = 0.5 * 0.85 + (0.8 * 1.15 - 0.5 * 0.85) * k as f64 / 40.0;
            assert!(c.residual(f, 0.02) < 0.06, "f {f}: {}", c.residual(f, 0.02));
        }
        let sum: f64 = c.impulses.iter().map(|p| p.1).sum();
        assert!((sum - 1.0).abs() < 1e-13);
    }
}
