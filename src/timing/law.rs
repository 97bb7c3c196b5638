//! Time laws `s(t)` along the path and their uniform sampling.

use super::spline::CubicSpline;
use crate::{Error, Result};

/// One sample of a time law: `t` (s), `s` (m, tip arc length), `sdot`
/// (m/s), `sddot` (m/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeSample {
    /// s.
    pub t: f64,
    /// m.
    pub s: f64,
    /// m/s.
    pub sdot: f64,
    /// m/s^2.
    pub sddot: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Repr {
    /// Constant `s_ddot = acc[k]` on `[t[k], t[k+1]]` (the TOPP-RA law: `x`
    /// piecewise linear in `s`): `s = s[k] + v[k] tau + acc[k] tau^2 / 2`.
    Segments {
        t: Vec<f64>,
        s: Vec<f64>,
        v: Vec<f64>,
        acc: Vec<f64>,
    },
    /// `s = s0 + L (10 tau^3 - 15 tau^4 + 6 tau^5)`, `tau = t / T`.
    MinJerk,
    /// A cubic in time through given `(t_k, s_k)`.
    Cubic(CubicSpline),
    /// `s(t) = sum_j A_j s_base(t - t_j)` (input shaping; `sum A_j = 1`).
    /// `flat`: the same law as constant-`s_ddot` segments when the innermost
    /// base is [`Repr::Segments`] (see [`Flat::convolve`]), which `state`
    /// and `time_at` read instead of summing the base over the impulses.
    Shaped {
        base: Box<TimeLaw>,
        impulses: Vec<(f64, f64)>,
        flat: Option<Box<Flat>>,
    },
}

/// Constant `s_ddot = acc[k]` on `[t[k], t[k+1])`, `s = s[k] + v[k] tau +
/// acc[k] tau^2 / 2`, `tau = t - t[k]`; `t` ascending from 0, one more
/// entry than `acc`.
#[derive(Debug, Clone, PartialEq)]
struct Flat {
    t: Vec<f64>,
    s: Vec<f64>,
    v: Vec<f64>,
    acc: Vec<f64>,
}

impl Flat {
    /// `(s, s_dot, s_ddot)` at `t` in `[0, t_N]`, right-continuous.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        seg_eval(&self.t, &self.s, &self.v, &self.acc, t)
    }

    /// The time at which `s` is reached (the stable root in its segment).
    fn time_at(&self, s: f64) -> f64 {
        seg_time_at(&self.t, &self.s, &self.v, &self.acc, s)
    }

    /// The convolution `sum_j A_j b(t - t_j)` of a constant-`s_ddot` law
    /// `b` (at rest at `s0` before 0, at `s1` after its end) with the
    /// impulses `(t_j >= 0, A_j)`: again constant `s_ddot` between the
    /// times `t_k + t_j` (coincident ones merged), whose states are the
    /// weighted sums of the base states there and whose `s_ddot` is the
    /// weighted sum at each segment's midpoint (so no rounding of
    /// `t_k + t_j - t_j` picks a neighbouring base segment).
    fn convolve(b: &Flat, s0: f64, s1: f64, impulses: &[(f64, f64)]) -> Flat {
        let tb = b.t[b.t.len() - 1];
        let mut times: Vec<f64> = Vec::with_capacity(b.t.len() * impulses.len() + 1);
        times.push(0.0);
        for &(tj, _) in impulses {
            times.extend(b.t.iter().map(|&tk| tk + tj));
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        times.retain(|&t| t >= 0.0);
        // the base state at u, right-continuous, at rest outside [0, tb]
        let base = |u: f64, k: &mut usize| -> (f64, f64, f64) {
            if u.is_nan() || u < 0.0 {
                return (s0, 0.0, 0.0);
            }
            if u >= tb {
                return (s1, 0.0, 0.0);
            }
            while *k + 2 < b.t.len() && b.t[*k + 1] <= u {
                *k += 1;
            }
            let tau = u - b.t[*k];
            (
                b.s[*k] + tau * (b.v[*k] + 0.5 * b.acc[*k] * tau),
                b.v[*k] + b.acc[*k] * tau,
                b.acc[*k],
            )
        };
        let m = times.len();
        let (mut s, mut v) = (Vec::with_capacity(m), Vec::with_capacity(m));
        let mut acc = Vec::with_capacity(m - 1);
        // one cursor per impulse into the base's segments for the states at
        // the breakpoints, one for the midpoints (both times ascend)
        let mut ks = vec![0usize; impulses.len()];
        let mut km = vec![0usize; impulses.len()];
        for i in 0..m {
            let (mut si, mut vi) = (0.0, 0.0);
            for (&(tj, aj), k) in impulses.iter().zip(ks.iter_mut()) {
                let (bs, bv, _) = base(times[i] - tj, k);
                si += aj * bs;
                vi += aj * bv;
            }
            s.push(si);
            v.push(vi);
            if i + 1 < m {
                let mid = 0.5 * (times[i] + times[i + 1]);
                let mut ai = 0.0;
                for (&(tj, aj), k) in impulses.iter().zip(km.iter_mut()) {
                    ai += aj * base(mid - tj, k).2;
                }
                acc.push(ai);
            }
        }
        Flat {
            t: times,
            s,
            v,
            acc,
        }
    }
}

/// `(s, s_dot, s_ddot)` of constant-`s_ddot` segments at `t`.
fn seg_eval(tk: &[f64], s: &[f64], v: &[f64], acc: &[f64], t: f64) -> (f64, f64, f64) {
    let n = acc.len();
    let k = tk.partition_point(|&x| x <= t).clamp(1, n) - 1;
    let tau = t - tk[k];
    (
        s[k] + tau * (v[k] + 0.5 * acc[k] * tau),
        v[k] + acc[k] * tau,
        acc[k],
    )
}

/// The time at which constant-`s_ddot` segments reach `s`.
fn seg_time_at(t: &[f64], sk: &[f64], v: &[f64], acc: &[f64], s: f64) -> f64 {
    let n = acc.len();
    let k = sk.partition_point(|&x| x <= s).clamp(1, n) - 1;
    let ds = (s - sk[k]).max(0.0);
    // s = s_k + v tau + a tau^2 / 2: the stable root.
    let disc = (v[k] * v[k] + 2.0 * acc[k] * ds).max(0.0).sqrt();
    let denom = v[k] + disc;
    let tau = if denom > 0.0 { 2.0 * ds / denom } else { 0.0 };
    t[k] + tau
}

/// A rest-to-rest time law `s(t)` on `[0, T]`, from `s_start` to `s_end`.
///
/// Outside `[0, T]` the law holds still (`s_start` before, `s_end` after).
/// `s_ddot` may jump (the time-optimal law is bang-bang in places); inside
/// `(0, T)` it is right-continuous, at `t = T` its left limit is returned.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeLaw {
    s_start: f64,
    s_end: f64,
    duration: f64,
    grid: Vec<f64>,
    grid_sdot: Vec<f64>,
    repr: Repr,
}

/// `10 tau^3 - 15 tau^4 + 6 tau^5` and its first two derivatives in `tau`.
fn min_jerk(tau: f64) -> (f64, f64, f64) {
    let t2 = tau * tau;
    (
        t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau)),
    )
}

impl TimeLaw {
    /// The law of a grid `s_k` (m) with `x_k = s_dot_k^2` (m^2/s^2): `x`
    /// linear in `s` on each interval, i.e. constant `s_ddot = (x_{k+1} -
    /// x_k) / (2 (s_{k+1} - s_k))`, interval time
    /// `2 (s_{k+1} - s_k) / (s_dot_k + s_dot_{k+1})`. Needs `x_0 = x_N = 0`
    /// and no two consecutive zero speeds.
    pub fn from_grid(grid: &[f64], x: &[f64]) -> Result<Self> {
        let n = grid.len();
        if n < 2 || x.len() != n {
            return Err(Error::Numerical(
                "time law: grid and x differ in length".into(),
            ));
        }
        let v: Vec<f64> = x.iter().map(|&x| x.max(0.0).sqrt()).collect();
        if v[0] != 0.0 || v[n - 1] != 0.0 {
            return Err(Error::Numerical("time law: not at rest at the ends".into()));
        }
        let mut t = Vec::with_capacity(n);
        let mut acc = Vec::with_capacity(n - 1);
        t.push(0.0);
        for k in 0..n - 1 {
            let vs = v[k] + v[k + 1];
            if vs.is_nan() || vs <= 0.0 || !vs.is_finite() {
                return Err(Error::Numerical(format!(
                    "time law: speed zero on [{}, {}] m",
                    grid[k],
                    grid[k + 1]
                )));
            }
            let dt = 2.0 * (grid[k + 1] - grid[k]) / vs;
            acc.push((v[k + 1] - v[k]) / dt);
            t.push(t[k] + dt);
        }
        Ok(Self {
            s_start: grid[0],
            s_end: grid[n - 1],
            duration: t[n - 1],
            grid: grid.to_vec(),
            grid_sdot: v.clone(),
            repr: Repr::Segments {
                t,
                s: grid.to_vec(),
                v,
                acc,
            },
        })
    }

    /// The law of [`Self::from_grid`] (on the grid it was built on) with
    /// its end from grid point `k_c` replaced by a linear ramp of `s_ddot`
    /// from `-c` to 0: `k_c` is the first grid point of the run of them,
    /// up to the last interior one, at which the law is on the speed cap
    /// `sdot_cap` (m/s, per grid point; at least the last segment is
    /// replaced). The ramp is `steps` equal constant-`s_ddot` steps of
    /// `delta` (s) at its midpoint values `-c (steps - i - 1/2) / steps`:
    /// from the state `(u_c, v_c)` at `k_c` (distance to the end, speed) it
    /// ends at rest exactly at the end when
    ///
    /// ```text
    /// v_c = c delta W_1,   u_c = c delta^2 W_2
    /// delta = (u_c / v_c) (W_1 / W_2),   c = v_c / (delta W_1)
    /// ```
    ///
    /// (`W_1 = steps / 2`, `W_2 -> steps^2 / 6` the staircase's sums; the
    /// continuous ramp's `v_c = c tau / 2`, `u_c = c tau^2 / 6`, `tau =
    /// steps delta = 3 u_c / v_c`). On the cap of
    /// [`super::profiles::stop_ramp_cap`] this is the cap's own ramp. Other
    /// laws and a law too short for it come back unchanged.
    pub(crate) fn with_ramped_stop(self, sdot_cap: &[f64], steps: usize) -> Self {
        let Repr::Segments { t, s, v, acc } = &self.repr else {
            return self;
        };
        let n = t.len();
        if n < 3 || steps == 0 || sdot_cap.len() != n {
            return self;
        }
        let end = self.s_end;
        let on_cap = |k: usize| v[k] >= (1.0 - 1e-3) * sdot_cap[k];
        let mut kc = n - 2;
        while kc > 1 && on_cap(kc - 1) {
            kc -= 1;
        }
        let (uc, vc) = (end - s[kc], v[kc]);
        if !(uc > 0.0 && vc > 0.0) {
            return self;
        }
        // the staircase's sums at c = delta = 1: the speed it takes off
        // (w1) and the distance it runs from that speed to rest (w2)
        let nf = steps as f64;
        let step_acc = |i: usize| (nf - i as f64 - 0.5) / nf;
        let w1: f64 = (0..steps).map(step_acc).sum();
        let (mut vv, mut w2) = (w1, 0.0);
        for i in 0..steps {
            let a = step_acc(i);
            w2 += vv - 0.5 * a;
            vv -= a;
        }
        let delta = (uc / vc) * (w1 / w2);
        let c = vc / (delta * w1);
        let (mut t2, mut s2, mut v2, mut a2) = (
            t[..=kc].to_vec(),
            s[..=kc].to_vec(),
            v[..=kc].to_vec(),
            acc[..kc].to_vec(),
        );
        let (mut tk, mut sk, mut vk) = (t[kc], s[kc], vc);
        for i in 0..steps {
            let a = -c * step_acc(i);
            tk += delta;
            sk += delta * (vk + 0.5 * a * delta);
            vk += a * delta;
            a2.push(a);
            if i + 1 == steps {
                // exactly at rest at the end (rounding of the sums)
                (sk, vk) = (end, 0.0);
            }
            t2.push(tk);
            s2.push(sk.min(end));
            v2.push(vk.max(0.0));
        }
        let grid = self.grid.clone();
        let mut law = Self {
            s_start: self.s_start,
            s_end: end,
            duration: tk,
            grid: Vec::new(),
            grid_sdot: Vec::new(),
            repr: Repr::Segments {
                t: t2,
                s: s2,
                v: v2,
                acc: a2,
            },
        };
        law.set_grid(&grid);
        law
    }

    /// Minimum-jerk law of duration `T` (s) from `s_start` to `s_end` (m):
    /// `s(t) = s_start + L (10 tau^3 - 15 tau^4 + 6 tau^5)`, `tau = t/T`.
    pub fn min_jerk(s_start: f64, s_end: f64, duration: f64, grid: &[f64]) -> Result<Self> {
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(Error::input(
                "time law",
                format!("duration {duration} s must be > 0"),
            ));
        }
        let mut law = Self {
            s_start,
            s_end,
            duration,
            grid: Vec::new(),
            grid_sdot: Vec::new(),
            repr: Repr::MinJerk,
        };
        law.set_grid(grid);
        Ok(law)
    }

    /// A cubic spline law through `(t_k, s_k)` (t from 0), see
    /// [`super::given`].
    pub(crate) fn cubic(spline: CubicSpline, grid: &[f64]) -> Self {
        let kn = spline.knots();
        let duration = kn[kn.len() - 1];
        let s_start = spline.eval(0.0).0;
        let s_end = spline.eval(duration).0;
        let mut law = Self {
            s_start,
            s_end,
            duration,
            grid: Vec::new(),
            grid_sdot: Vec::new(),
            repr: Repr::Cubic(spline),
        };
        law.set_grid(grid);
        law
    }

    /// `base` convolved with the impulses `(t_j >= 0, A_j)`, `sum A_j = 1`:
    /// `s(t) = sum_j A_j s_base(t - t_j)`, duration `T_base + max t_j`.
    pub(crate) fn shaped(base: TimeLaw, impulses: Vec<(f64, f64)>) -> Self {
        let span = impulses.iter().map(|p| p.0).fold(0.0, f64::max);
        let grid = base.grid.clone();
        // a shaped base's own flat form already holds its impulses: the
        // trains' convolution is one train over the innermost segments
        let inner = match &base.repr {
            Repr::Segments { t, s, v, acc } => Some(Flat {
                t: t.clone(),
                s: s.clone(),
                v: v.clone(),
                acc: acc.clone(),
            }),
            Repr::Shaped { flat, .. } => flat.as_deref().cloned(),
            _ => None,
        };
        let flat = inner
            .filter(|_| impulses.iter().all(|p| p.0 >= 0.0 && p.0.is_finite()))
            .map(|b| Box::new(Flat::convolve(&b, base.s_start, base.s_end, &impulses)));
        let mut law = Self {
            s_start: base.s_start,
            s_end: base.s_end,
            duration: base.duration + span,
            grid: Vec::new(),
            grid_sdot: Vec::new(),
            repr: Repr::Shaped {
                base: Box::new(base),
                impulses,
                flat,
            },
        };
        law.set_grid(&grid);
        law
    }

    fn set_grid(&mut self, grid: &[f64]) {
        self.grid = grid.to_vec();
        self.grid_sdot = grid
            .iter()
            .map(|&s| self.state(self.time_at(s)).sdot)
            .collect();
    }

    /// s, total duration `T`.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// m, `s` at `t = 0` and at `t = T`.
    pub fn s_range(&self) -> (f64, f64) {
        (self.s_start, self.s_end)
    }

    /// The grid `s_k` (m) the law was built on.
    pub fn grid(&self) -> &[f64] {
        &self.grid
    }

    /// `s_dot` (m/s) at each grid point of [`grid`](Self::grid).
    pub fn grid_sdot(&self) -> &[f64] {
        &self.grid_sdot
    }

    /// `s(t)` (m).
    pub fn s(&self, t: f64) -> f64 {
        self.state(t).s
    }

    /// `s_dot(t)` (m/s).
    pub fn sdot(&self, t: f64) -> f64 {
        self.state(t).sdot
    }

    /// `s_ddot(t)` (m/s^2).
    pub fn sddot(&self, t: f64) -> f64 {
        self.state(t).sddot
    }

    /// `(t, s, s_dot, s_ddot)` at time `t`.
    pub fn state(&self, t: f64) -> TimeSample {
        self.state_with(t, true)
    }

    /// [`state`](Self::state); with `use_flat` false a shaped law sums its
    /// base over the impulses as the definition reads.
    fn state_with(&self, t: f64, use_flat: bool) -> TimeSample {
        let rest = |s| TimeSample {
            t,
            s,
            sdot: 0.0,
            sddot: 0.0,
        };
        if t.is_nan() || t < 0.0 {
            return rest(self.s_start);
        }
        if t > self.duration {
            return rest(self.s_end);
        }
        let (s, sdot, sddot) = match &self.repr {
            Repr::Segments { t: tk, s, v, acc } => seg_eval(tk, s, v, acc, t),
            Repr::MinJerk => {
                let l = self.s_end - self.s_start;
                let tt = self.duration;
                let (p, dp, ddp) = min_jerk(t / tt);
                (self.s_start + l * p, l * dp / tt, l * ddp / (tt * tt))
            }
            Repr::Cubic(sp) => sp.eval(t),
            Repr::Shaped { flat: Some(f), .. } if use_flat => f.eval(t),
            Repr::Shaped { base, impulses, .. } => {
                let (mut s, mut v, mut a) = (0.0, 0.0, 0.0);
                for &(tj, aj) in impulses {
                    let b = base.state_with(t - tj, use_flat);
                    s += aj * b.s;
                    v += aj * b.sdot;
                    a += aj * b.sddot;
                }
                (s, v, a)
            }
        };
        if t == self.duration {
            // exact rest at the end; sddot keeps its left limit
            return TimeSample {
                t,
                s: self.s_end,
                sdot: 0.0,
                sddot,
            };
        }
        TimeSample {
            t,
            s: s.clamp(self.s_start.min(self.s_end), self.s_start.max(self.s_end)),
            sdot: sdot.max(0.0),
            sddot,
        }
    }

    /// The time at which the law reaches `s` (bisection on the monotone
    /// `s(t)`; clamped to `[0, T]`).
    pub fn time_at(&self, s: f64) -> f64 {
        match &self.repr {
            Repr::Segments { t, s: sk, v, acc } => {
                return seg_time_at(t, sk, v, acc, s).clamp(0.0, self.duration);
            }
            Repr::Shaped { flat: Some(f), .. } => {
                return f.time_at(s).clamp(0.0, self.duration);
            }
            _ => {}
        }
        let (mut a, mut b) = (0.0, self.duration);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if self.state(m).s < s {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// Times at which to check a law: every kink of `s_ddot` from both
    /// sides and the midpoints between (for the min-jerk law
    /// `max(4 N, 2000)` uniform points; for a shaped law the base law's
    /// times shifted by every impulse plus `max(4 N, 4000)` uniform points),
    /// ends included, sorted.
    pub(crate) fn check_times(&self) -> Vec<f64> {
        const FRACTIONS: [f64; 3] = [0.0, 0.5, 1.0 - 1e-9];
        let mut out = match &self.repr {
            Repr::Segments { t, .. } => {
                let mut out = Vec::with_capacity(3 * t.len());
                for w in t.windows(2) {
                    out.extend(FRACTIONS.iter().map(|f| w[0] + f * (w[1] - w[0])));
                }
                out
            }
            Repr::MinJerk => {
                let n = (4 * self.grid.len()).max(2000);
                (0..n)
                    .map(|k| self.duration * k as f64 / n as f64)
                    .collect()
            }
            Repr::Cubic(sp) => {
                let kn = sp.knots();
                let mut out = Vec::with_capacity(3 * kn.len());
                for w in kn.windows(2) {
                    out.extend(FRACTIONS.iter().map(|f| w[0] + f * (w[1] - w[0])));
                }
                out
            }
            Repr::Shaped { base, impulses, .. } => {
                let bt = base.check_times();
                let mut out = Vec::with_capacity(bt.len() * impulses.len());
                for &(tj, _) in impulses {
                    out.extend(bt.iter().map(|&t| t + tj));
                }
                // the shifted copies cross the grid's points (where the
                // constraints' coefficients kink) at times of their own:
                // uniform points as for the min-jerk law on top
                let n = (4 * self.grid.len()).max(4000);
                out.extend((0..n).map(|k| self.duration * k as f64 / n as f64));
                out.sort_by(f64::total_cmp);
                out
            }
        };
        out.push(self.duration);
        out.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        out.retain(|&t| (0.0..=self.duration).contains(&t));
        out
    }

    /// The law at [`check_times`](Self::check_times).
    pub(crate) fn check_samples(&self) -> Vec<TimeSample> {
        self.check_times()
            .into_iter()
            .map(|t| self.state(t))
            .collect()
    }
}

/// Samples `law` at `t = 0, dt, 2 dt, ...` and at `T` exactly (the last
/// uniform sample is dropped when closer than `dt / 1000` to `T`), from rest
/// to rest. `dt` in s, finite and > 0.
pub fn sample(law: &TimeLaw, dt: f64) -> Result<Vec<TimeSample>> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(Error::Usage(format!(
            "sampling step dt = {} s must be > 0",
            crate::error::fmt_num(dt)
        )));
    }
    let tt = law.duration();
    let n = (tt / dt).floor();
    if n > 1e8 {
        return Err(Error::Usage(format!(
            "sampling step dt = {} s gives more than 1e8 samples over the motion's {} s \
             (a slow limit? see [limits] tip_speed and [hydraulics] pump_flow_lpm)",
            crate::error::fmt_num(dt),
            crate::error::fmt_num(tt)
        )));
    }
    let n = n as usize;
    let mut out = Vec::with_capacity(n + 2);
    for k in 0..=n {
        let t = k as f64 * dt;
        if t < tt - 1e-3 * dt {
            out.push(law.state(t));
        }
    }
    out.push(law.state(tt));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_law_is_constant_acceleration_per_interval() {
        // Triangle: accelerate at 1 m/s^2 over 1 m, decelerate over 1 m.
        let grid = [0.0, 0.5, 1.0, 1.5, 2.0];
        let x: Vec<f64> = grid.iter().map(|&s: &f64| 2.0 * s.min(2.0 - s)).collect();
        let law = TimeLaw::from_grid(&grid, &x).unwrap();
        assert!((law.duration() - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        for k in 0..=40 {
            let t = law.duration() * k as f64 / 40.0;
            let st = law.state(t);
            let tm = 2f64.sqrt();
            let (s, v, a) = if t <= tm {
                (0.5 * t * t, t, 1.0)
            } else {
                let r = 2.0 * tm - t;
                (2.0 - 0.5 * r * r, r, -1.0)
            };
            assert!((st.s - s).abs() < 1e-12 && (st.sdot - v).abs() < 1e-12);
            if (t - tm).abs() > 1e-9 {
                assert!((st.sddot - a).abs() < 1e-12);
            }
            assert!((law.time_at(s) - t).abs() < 1e-9);
        }
        assert!((law.grid_sdot()[2] - 2f64.sqrt()).abs() < 1e-12);
        assert!(TimeLaw::from_grid(&grid, &[0.0, 1.0, 1.0, 1.0, 1.0]).is_err());
    }

    #[test]
    fn min_jerk_matches_its_closed_form_and_samples_end_exactly() {
        let law = TimeLaw::min_jerk(1.0, 4.0, 2.0, &[1.0, 2.5, 4.0]).unwrap();
        // Peak speed 15 L / (8 T) at mid-time.
        assert!((law.sdot(1.0) - 15.0 * 3.0 / 16.0).abs() < 1e-12);
        assert!((law.s(1.0) - 2.5).abs() < 1e-12);
        assert!((law.grid_sdot()[1] - 15.0 * 3.0 / 16.0).abs() < 1e-9);
        let smp = sample(&law, 0.3).unwrap();
        assert_eq!(smp.len(), 8);
        let last = smp[smp.len() - 1];
        assert_eq!((last.t, last.s, last.sdot), (2.0, 4.0, 0.0));
        assert!((smp[6].t - 1.8).abs() < 1e-12);
        assert_eq!(sample(&law, 0.5).unwrap().len(), 5);
        assert!(sample(&law, 0.0).is_err() && sample(&law, f64::NAN).is_err());
        assert!(TimeLaw::min_jerk(0.0, 1.0, -1.0, &[0.0, 1.0]).is_err());
    }

    #[test]
    fn shaped_law_is_the_weighted_sum() {
        let law = TimeLaw::min_jerk(0.0, 2.0, 3.0, &[0.0, 2.0]).unwrap();
        let sh = TimeLaw::shaped(law.clone(), vec![(0.0, 0.25), (0.5, 0.5), (1.0, 0.25)]);
        assert!((sh.duration() - 4.0).abs() < 1e-12);
        let t = 1.7;
        let want = 0.25 * law.s(t) + 0.5 * law.s(t - 0.5) + 0.25 * law.s(t - 1.0);
        assert!((sh.s(t) - want).abs() < 1e-12);
        assert_eq!(sh.s(10.0), 2.0);
    }

    /// A law shaped over constant-`s_ddot` segments (once, and twice: a
    /// smoother's train over a shaper's) is evaluated on its flat form:
    /// the same `s`, `s_dot`, `s_ddot` as the weighted sum of the base
    /// states, to 1e-12 of each one's scale, at random times, just either
    /// side of every breakpoint, and for random grids and trains (times on
    /// a coarse lattice too, so that `t_k + t_j` coincide); `time_at`
    /// inverts `s`.
    #[test]
    fn flat_shaped_law_matches_the_weighted_sum_of_its_base() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let train = |rng: &mut rand::rngs::StdRng, lattice: bool| {
            let m = rng.random_range(1..=12);
            let w: Vec<f64> = (0..m).map(|_| rng.random_range(0.05..1.0)).collect();
            let sum: f64 = w.iter().sum();
            (0..m)
                .map(|j| {
                    let t = if j == 0 {
                        0.0
                    } else if lattice {
                        0.125 * f64::from(rng.random_range(0..8u32))
                    } else {
                        rng.random_range(0.0..1.5)
                    };
                    (t, w[j] / sum)
                })
                .collect::<Vec<_>>()
        };
        for case in 0..40 {
            let n = rng.random_range(3..40);
            let mut grid = vec![rng.random_range(-2.0..2.0)];
            for _ in 1..n {
                let last = grid[grid.len() - 1];
                grid.push(last + rng.random_range(0.01..0.5));
            }
            let mut x: Vec<f64> = (0..n).map(|_| rng.random_range(0.01..4.0)).collect();
            x[0] = 0.0;
            x[n - 1] = 0.0;
            let base = TimeLaw::from_grid(&grid, &x).unwrap();
            let lattice = case % 2 == 0;
            let once = TimeLaw::shaped(base.clone(), train(&mut rng, lattice));
            let twice = TimeLaw::shaped(once.clone(), train(&mut rng, lattice));
            for law in [&once, &twice] {
                let Repr::Shaped { flat: Some(f), .. } = &law.repr else {
                    panic!("no flat form");
                };
                let tt = law.duration();
                assert_eq!(f.t[f.t.len() - 1], tt);
                let mut times: Vec<f64> =
                    (0..400).map(|_| rng.random_range(-0.1..tt + 0.1)).collect();
                for &tk in &f.t {
                    times.extend([tk - 1e-7, tk + 1e-7]);
                }
                let (sc, mut vc, mut ac) = ((grid[n - 1] - grid[0]).abs(), 0.0f64, 0.0f64);
                let pairs: Vec<_> = times
                    .iter()
                    .map(|&t| (law.state(t), law.state_with(t, false)))
                    .collect();
                for (_, b) in &pairs {
                    vc = vc.max(b.sdot.abs());
                    ac = ac.max(b.sddot.abs());
                }
                for (a, b) in &pairs {
                    let t = a.t;
                    assert!((a.s - b.s).abs() <= 1e-12 * sc, "case {case} s at {t}");
                    assert!(
                        (a.sdot - b.sdot).abs() <= 1e-12 * vc,
                        "case {case} v at {t}"
                    );
                    assert!(
                        (a.sddot - b.sddot).abs() <= 1e-12 * ac,
                        "case {case} a at {t}: {} vs {}",
                        a.sddot,
                        b.sddot
                    );
                }
                for k in 0..=50 {
                    let t = tt * f64::from(k) / 50.0;
                    let s = law.state_with(t, false).s;
                    let back = law.state_with(law.time_at(s), false).s;
                    assert!((back - s).abs() <= 1e-12 * sc, "case {case} time_at {s}");
                }
            }
        }
    }
}
