//! Robust input shapers (Singer & Seering 1990, "Preshaping command inputs
//! to reduce system vibration", ASME J. Dyn. Syst. Meas. Control 112;
//! Singhose, Seering & Singer 1994, "Residual vibration reduction using
//! vector diagrams to generate shaped inputs", ASME J. Mech. Des. 116;
//! Singhose, Porter, Tuttle & Singer 1997, "Vibration reduction using
//! multi-hump input shapers", ASME J. Dyn. Syst. Meas. Control 119).
//!
//! A shaper is a train of impulses `(t_j, A_j)`, `A_j > 0`, `sum A_j = 1`;
//! convolved with a command it leaves, on a mode of natural frequency `f`
//! (`w = 2 pi f`) and damping ratio `zeta`, the residual vibration times
//! `V = exp(-zeta w t_last) |sum_j A_j exp(zeta w t_j) exp(i w_d t_j)|`,
//! `w_d = w sqrt(1 - zeta^2)`, of the unshaped command.
//!
//! Every shaper here puts its impulses at multiples of half the damped
//! period, `t_j = j T_d / 2`, `T_d = 1 / (f sqrt(1 - zeta^2))`, with
//! amplitudes `A_j = a_j K^j / sum_k a_k K^k`,
//! `K = exp(-zeta pi / sqrt(1 - zeta^2))`, where `a_j` are the undamped
//! weights: at the design frequency `exp(zeta w t_j) K^j = 1`, so there
//! `V = exp(-zeta w t_last) |sum_j a_j (-1)^j| / sum_j a_j K^j`, zero where
//! the undamped shaper's `|sum_j a_j (-1)^j| / sum_j a_j` is zero and
//! slightly below it elsewhere.
//!
//! | shaper | `a_j` | span | undamped `V(r)`, `r = f_true / f` |
//! |---|---|---|---|
//! | ZV | `1, 1` | `T_d / 2` | `|cos(pi r / 2)|`: 23 % at `r = 0.85`, 31 % at 0.8 |
//! | ZVD | `1, 2, 1` | `T_d` | `cos^2(pi r / 2)`: 5.4 % at 0.85, 9.5 % at 0.8 |
//! | ZVDD | `1, 3, 3, 1` | `3 T_d / 2` | `|cos^3(pi r / 2)|`: 2.9 % at 0.8 |
//! | EI | `(1 + V), 2 (1 - V), (1 + V)` | `T_d` | `V` at `r = 1`, `<= V` over about `+-20 %` (`V = 0.05`) |
//! | two-hump EI | `a_1, 1/2 - a_1, 1/2 - a_1, a_1` | `3 T_d / 2` | 0 at `r = 1`, `<= V` over about `+-35 %` |
//! | three-hump EI | `b_1, (1 - V)/4, (1 + V)/2 - 2 b_1, (1 - V)/4, b_1` | `2 T_d` | `V` at `r = 1`, `<= V` over about `+-45 %` |
//!
//! with, for the EI shapers' tolerance `V` (Singhose et al. 1994, 1997):
//! two-hump `X = (V^2 (sqrt(1 - V^2) + 1))^(1/3)`,
//! `a_1 = (3 X^2 + 2 X + 3 V^2) / (16 X)`; three-hump
//! `b_1 = (1 + 3 V + 2 sqrt(2 V (V + 1))) / 16`. The EI shapers trade the
//! exact zero at the design frequency (EI, three-hump EI: `V` there) for a
//! band where the residual stays below `V`, wider than a ZVD's or ZVDD's of
//! the same span.
/// An impulse train `(t_j` in s`, A_j)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaper {
    /// `(t_j, A_j)`, `t_0 = 0`, sorted, `sum A_j = 1`.
    pub impulses: Vec<(f64, f64)>,
    /// Hz, the frequencies of the ZVD stages.
    pub design_hz: Vec<f64>,
    /// The stages' kinds (`"ZV"`, `"ZVD"`, `"ZVDD"`, `"EI"`, `"EI2"`,
    /// `"EI3"`), beside `design_hz`.
    pub kinds: Vec<&'static str>,
    /// Damping ratio designed for.
    pub damping_ratio: f64,
}

/// Vibration tolerance `V` of the EI shapers (5 %, Singhose et al. 1994).
pub const EI_TOLERANCE: f64 = 0.05;

impl Shaper {
    /// A shaper of undamped weights `a` (> 0) at half-period steps,
    /// designed at `f_hz` (> 0) and damping ratio `zeta` (in `[0, 1)`):
    /// `t_j = j T_d / 2`, `A_j = a_j K^j / sum_k a_k K^k` (module docs).
    pub fn half_period(kind: &'static str, a: &[f64], f_hz: f64, zeta: f64) -> Self {
        let r = (1.0 - zeta * zeta).sqrt();
        let k = (-zeta * std::f64::consts::PI / r).exp();
        let td = 1.0 / (f_hz * r);
        let w: Vec<f64> = a.iter().zip(0..).map(|(&a, j)| a * k.powi(j)).collect();
        let sum: f64 = w.iter().sum();
        Self {
            impulses: w
                .iter()
                .zip(0..)
                .map(|(&w, j)| (0.5 * td * f64::from(j), w / sum))
                .collect(),
            design_hz: vec![f_hz],
            kinds: vec![kind],
            damping_ratio: zeta,
        }
    }

    /// ZVD shaper at `f_hz` (> 0) and damping ratio `zeta` (in `[0, 1)`):
    /// impulses `[1, 2K, K^2] / (1 + K)^2` at `[0, T_d / 2, T_d]`.
    pub fn zvd(f_hz: f64, zeta: f64) -> Self {
        Self::half_period("ZVD", &[1.0, 2.0, 1.0], f_hz, zeta)
    }

    /// ZV (zero vibration) shaper at `f_hz` (> 0), damping ratio `zeta`:
    /// impulses `[1, K] / (1 + K)` at `[0, T_d / 2]` (half the ZVD's span;
    /// undamped `V = |cos(pi f_true / (2 f))|`, 23 % at a 15 % error).
    pub fn zv(f_hz: f64, zeta: f64) -> Self {
        Self::half_period("ZV", &[1.0, 1.0], f_hz, zeta)
    }

    /// ZVDD (zero vibration, first and second derivative; Singer & Seering
    /// 1990) at `f_hz`, `zeta`: impulses `[1, 3K, 3K^2, K^3] / (1 + K)^3`
    /// at `[0, T_d / 2, T_d, 3 T_d / 2]`; undamped
    /// `V = |cos^3(pi f_true / (2 f))|`.
    pub fn zvdd(f_hz: f64, zeta: f64) -> Self {
        Self::half_period("ZVDD", &[1.0, 3.0, 3.0, 1.0], f_hz, zeta)
    }

    /// Extra-insensitive shaper (Singhose et al. 1994) at `f_hz`, `zeta`,
    /// tolerance `v` (in `(0, 1)`): undamped weights
    /// `[(1 + v) / 4, (1 - v) / 2, (1 + v) / 4]` at `[0, T_d / 2, T_d]`;
    /// residual `v` at `f_hz`, zero either side, `<= v` over about `+-20 %`
    /// at `v = 0.05`.
    pub fn ei(f_hz: f64, zeta: f64, v: f64) -> Self {
        let a = [0.25 * (1.0 + v), 0.5 * (1.0 - v), 0.25 * (1.0 + v)];
        Self::half_period("EI", &a, f_hz, zeta)
    }

    /// Two-hump EI shaper (Singhose et al. 1994, 1997) at `f_hz`, `zeta`,
    /// tolerance `v` (in `(0, 1)`): undamped weights
    /// `[a_1, 1/2 - a_1, 1/2 - a_1, a_1]` at `j T_d / 2`, `j = 0..3`,
    /// `a_1 = (3 X^2 + 2 X + 3 v^2) / (16 X)`,
    /// `X = (v^2 (sqrt(1 - v^2) + 1))^(1/3)`; zero at `f_hz`, two humps of
    /// height `v`, `<= v` over about `+-35 %` at `v = 0.05`.
    pub fn ei2(f_hz: f64, zeta: f64, v: f64) -> Self {
        let v2 = v * v;
        let x = (v2 * ((1.0 - v2).sqrt() + 1.0)).cbrt();
        let a1 = (3.0 * x * x + 2.0 * x + 3.0 * v2) / (16.0 * x);
        Self::half_period("EI2", &[a1, 0.5 - a1, 0.5 - a1, a1], f_hz, zeta)
    }

    /// Three-hump EI shaper (Singhose et al. 1997) at `f_hz`, `zeta`,
    /// tolerance `v` (in `(0, 1)`): undamped weights
    /// `[b_1, (1 - v)/4, (1 + v)/2 - 2 b_1, (1 - v)/4, b_1]` at
    /// `j T_d / 2`, `j = 0..4`, `b_1 = (1 + 3 v + 2 sqrt(2 v (v + 1))) / 16`;
    /// residual `v` at `f_hz`, three humps of height `v`, `<= v` over about
    /// `+-45 %` at `v = 0.05`.
    pub fn ei3(f_hz: f64, zeta: f64, v: f64) -> Self {
        let b1 = (1.0 + 3.0 * v + 2.0 * (2.0 * v * (v + 1.0)).sqrt()) / 16.0;
        let a2 = 0.25 * (1.0 - v);
        let a3 = 0.5 * (1.0 + v) - 2.0 * b1;
        Self::half_period("EI3", &[b1, a2, a3, a2, b1], f_hz, zeta)
    }

    /// The single-stage shapers of every kind at `f_hz`, `zeta`, shortest
    /// first within equal spans: ZV, ZVD, EI, ZVDD, two-hump EI,
    /// three-hump EI (EI tolerance [`EI_TOLERANCE`]).
    pub fn family(f_hz: f64, zeta: f64) -> [Self; 6] {
        let v = EI_TOLERANCE;
        [
            Self::zv(f_hz, zeta),
            Self::zvd(f_hz, zeta),
            Self::ei(f_hz, zeta, v),
            Self::zvdd(f_hz, zeta),
            Self::ei2(f_hz, zeta, v),
            Self::ei3(f_hz, zeta, v),
        ]
    }

    /// Largest [`Shaper::residual`] over `[f_hz (1 - rob), f_hz (1 + rob)]`
    /// (41 points), damping `zeta`: the shaper's worst case on a mode
    /// known to within `+-rob`.
    pub fn worst_residual(&self, f_hz: f64, rob: f64, zeta: f64) -> f64 {
        (0..=40)
            .map(|k| self.residual(f_hz * (1.0 - rob + 2.0 * rob * k as f64 / 40.0), zeta))
            .fold(0.0, f64::max)
    }

    /// [`Shaper::worst_residual`] scaled by `scale` (`> 0`), or `None` as
    /// soon as one of its 41 points, scaled, exceeds `limit`: the value is
    /// the same as `scale * worst_residual` rounded (rounding is monotone,
    /// so the largest scaled point is the scaled largest point), and a
    /// candidate that cannot reach a target is told so after the first
    /// point past it.
    pub fn worst_residual_within(
        &self,
        f_hz: f64,
        rob: f64,
        zeta: f64,
        scale: impl Fn(f64) -> f64,
        limit: f64,
    ) -> Option<f64> {
        let mut worst = 0.0f64;
        for k in 0..=40 {
            let r = scale(self.residual(f_hz * (1.0 - rob + 2.0 * rob * k as f64 / 40.0), zeta));
            if r > limit {
                return None;
            }
            worst = worst.max(r);
        }
        Some(worst)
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
        let mut kinds = self.kinds.clone();
        kinds.extend_from_slice(&other.kinds);
        Self {
            impulses: merged,
            design_hz,
            kinds,
            damping_ratio: self.damping_ratio,
        }
    }

    /// The stages, e.g. `"ZV 0.570 Hz * EI2 0.910 Hz"`.
    pub fn label(&self) -> String {
        self.kinds
            .iter()
            .zip(&self.design_hz)
            .map(|(k, f)| format!("{k} {f:.3} Hz"))
            .collect::<Vec<_>>()
            .join(" * ")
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

/// Worst residual ratio a shaper should reach over the robustness band of
/// every mode it is scored on ([`selection_order`]): 0.1, a tenth of the
/// unshaped residual, so that the at-least-fivefold cut the plans promise
/// keeps a factor of two for what the linear single-mode residual does not
/// model (the modes' drift along the final deceleration, the hydraulic
/// tracking lag, the tip error's creep to rest).
pub const RESIDUAL_TARGET: f64 = 0.1;

/// Order in which `shaped` tries candidate shapers, each with the largest
/// relative extra time (over the optimal law) it may take once re-checked
/// against the limits. `spans[k]` (s) and `scores[k]` (worst residual
/// ratio over the robustness band) describe candidate `k`; `t_opt` (s) is
/// the optimal law's duration, `budget` the extra time granted (0.15 =
/// 15 %), `target` the residual ratio aimed for ([`RESIDUAL_TARGET`]).
/// Residual suppression first, time second:
///
/// 1. every candidate reaching `target` within the hard cap of
///    `2 budget`, shortest span first (ties: the better score): of these
///    the shortest law once re-checked is kept (a re-check that slows the
///    base law down may make a shorter span the longer law), and the law
///    is reported over budget where it takes more than `budget`;
/// 2. then every candidate within the cap, best score first (ties: the
///    shorter), the first whose law keeps within the cap kept;
/// 3. if no candidate's span fits the cap, the shortest alone.
///
/// Entries of 1 and 2 may take up to the cap. The law a shaped candidate
/// gives lasts at least `t_opt + span` (its base law is the optimal one or
/// slower), so entries of 1 past the shortest law found need no re-check.
pub fn selection_order(
    spans: &[f64],
    scores: &[f64],
    t_opt: f64,
    budget: f64,
    target: f64,
) -> Vec<(usize, f64)> {
    let cap = 2.0 * budget;
    let fits = |k: usize| t_opt + spans[k] <= (1.0 + cap) * t_opt;
    let by_score = |a: &usize, b: &usize| {
        scores[*a]
            .total_cmp(&scores[*b])
            .then(spans[*a].total_cmp(&spans[*b]))
    };
    let by_span = |a: &usize, b: &usize| {
        spans[*a]
            .total_cmp(&spans[*b])
            .then(scores[*a].total_cmp(&scores[*b]))
    };
    let all = 0..spans.len().min(scores.len());
    let mut reaching: Vec<usize> = all
        .clone()
        .filter(|&k| fits(k) && scores[k] <= target)
        .collect();
    reaching.sort_by(by_span);
    let mut within_cap: Vec<usize> = all.clone().filter(|&k| fits(k)).collect();
    within_cap.sort_by(by_score);
    let mut out: Vec<(usize, f64)> = reaching
        .iter()
        .chain(&within_cap)
        .map(|&k| (k, cap))
        .collect();
    if out.is_empty()
        && let Some(k) = all.min_by(by_span)
    {
        out.push((k, f64::INFINITY));
    }
    out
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

    /// Largest residual over `[f (1 - rob), f (1 + rob)]`, 401 points.
    fn dense_worst(sh: &Shaper, f: f64, rob: f64, zeta: f64) -> f64 {
        (0..=400)
            .map(|k| sh.residual(f * (1.0 - rob + 2.0 * rob * k as f64 / 400.0), zeta))
            .fold(0.0, f64::max)
    }

    #[test]
    fn robust_shapers_meet_their_design_residual_and_band() {
        let v = EI_TOLERANCE;
        for zeta in [0.0f64, 0.02, 0.1] {
            let f = 0.7;
            // (shaper, residual at f, half-width of the band, bound there, span in T_d)
            let cases = |z: f64| {
                [
                    (Shaper::zvdd(f, z), 0.0, 0.2, 0.03, 1.5),
                    (Shaper::ei(f, z, v), v, 0.19, v, 1.0),
                    (Shaper::ei2(f, z, v), 0.0, 0.35, v, 1.5),
                    (Shaper::ei3(f, z, v), v, 0.45, v, 2.0),
                ]
            };
            let td = 1.0 / (f * (1.0 - zeta * zeta).sqrt());
            let kk = (-zeta * std::f64::consts::PI * f * td).exp();
            for ((sh, at, rob, bound, span), (sh0, ..)) in cases(zeta).into_iter().zip(cases(0.0)) {
                let k = sh.kinds[0];
                let sum: f64 = sh.impulses.iter().map(|p| p.1).sum();
                assert!((sum - 1.0).abs() < 1e-14, "{k}");
                assert!(sh.impulses.iter().all(|p| p.1 > 0.0), "{k}");
                assert!((sh.span() - span * td).abs() < 1e-12, "{k}");
                // `at` times exp(-zeta w t_last) / sum a_j K^j, `a_j` the
                // undamped shaper's amplitudes (sum 1; module docs)
                let n = sh0.impulses.len() as i32;
                let den: f64 = sh0
                    .impulses
                    .iter()
                    .zip(0..)
                    .map(|(p, j)| p.1 * kk.powi(j))
                    .sum();
                let want = at * kk.powi(n - 1) / den;
                let r = sh.residual(f, zeta);
                assert!(
                    (r - want).abs() < 1e-12,
                    "{k} zeta {zeta}: {r} at its design frequency"
                );
                let w = dense_worst(&sh, f, rob, zeta);
                assert!(
                    w <= bound * (1.0 + 1e-3),
                    "{k} zeta {zeta}: {w} within +-{rob}"
                );
                // the band is the shaper's: twice as wide, it leaves more
                assert!(dense_worst(&sh, f, 2.0 * rob, zeta) > 1.5 * bound, "{k}");
            }
        }
    }

    #[test]
    fn robust_shapers_match_their_undamped_closed_forms() {
        let v = EI_TOLERANCE;
        let (zvdd, ei) = (Shaper::zvdd(1.0, 0.0), Shaper::ei(1.0, 0.0, v));
        for r in [0.6, 0.8, 0.9, 1.1, 1.2, 1.4] {
            let c = (std::f64::consts::FRAC_PI_2 * r).cos();
            assert!((zvdd.residual(r, 0.0) - c.powi(3).abs()).abs() < 1e-12);
            // EI: e^{i pi r} ((1 + v)/2 cos(pi r) + (1 - v)/2)
            let want = (0.5 * (1.0 + v) * (std::f64::consts::PI * r).cos() + 0.5 * (1.0 - v)).abs();
            assert!((ei.residual(r, 0.0) - want).abs() < 1e-12, "{r}");
        }
        // EI's zeros where cos(pi r) = -(1 - v) / (1 + v)
        let r0 = (-(1.0 - v) / (1.0 + v)).acos() / std::f64::consts::PI;
        assert!(ei.residual(r0, 0.0) < 1e-12 && ei.residual(2.0 - r0, 0.0) < 1e-12);
        // two-hump EI's humps reach v exactly (Singhose et al. 1994)
        let ei2 = Shaper::ei2(1.0, 0.0, v);
        assert!((dense_worst(&ei2, 1.0, 0.3, 0.0) - v).abs() < 1e-4);
    }

    #[test]
    fn selection_prefers_the_target_then_time() {
        let t_opt = 10.0;
        // budget 15 % = 1.5 s, cap 30 % = 3 s
        let spans = [0.5, 1.0, 1.4, 2.0, 2.5, 4.0];
        let scores = [0.3, 0.09, 0.05, 0.01, 0.02, 0.0];
        let o = selection_order(&spans, &scores, t_opt, 0.15, 0.1);
        // every one reaching 0.1 within the cap, shortest span first, though
        // better ones fit; then all within the cap by score
        assert_eq!(&o[..4], &[(1, 0.3), (2, 0.3), (3, 0.3), (4, 0.3)]);
        assert_eq!(&o[4..], &[(3, 0.3), (4, 0.3), (2, 0.3), (1, 0.3), (0, 0.3)]);
        assert!(o.iter().all(|&(k, _)| k != 5), "over the cap: {o:?}");
        // none within budget does: the same
        let scores = [0.3, 0.2, 0.15, 0.08, 0.05, 0.0];
        let o = selection_order(&spans, &scores, t_opt, 0.15, 0.1);
        assert_eq!(&o[..3], &[(3, 0.3), (4, 0.3), (4, 0.3)]);
        // none does: the best score within the cap
        let scores = [0.3, 0.2, 0.15, 0.18, 0.5, 0.0];
        let o = selection_order(&spans, &scores, t_opt, 0.15, 0.1);
        assert_eq!(o[0], (2, 0.3));
        assert_eq!(o.len(), 5);
        // nothing fits the cap: the shortest alone
        let o = selection_order(&spans, &scores, 1.0, 0.15, 0.1);
        assert_eq!(o, vec![(0, f64::INFINITY)]);
    }

    #[test]
    fn labels_name_every_stage() {
        let s = Shaper::zv(0.57, 0.02).cascade(&Shaper::ei2(0.91, 0.02, EI_TOLERANCE));
        assert_eq!(s.label(), "ZV 0.570 Hz * EI2 0.910 Hz");
        assert_eq!(s.kinds.len(), s.design_hz.len());
    }
}
