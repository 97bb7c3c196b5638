//! Primal active-set solver for the path-wide QP of `sqp`, exploiting its
//! structure: variables `d_k` (n joint steps per sample `k = 1 .. M`),
//! Hessian block-pentadiagonal (`H_{k,l} = 0` for `|k - l| > 2`: motion and
//! smoothing terms couple neighbours only), constraints local to a sample.
//!
//! ```text
//! min 1/2 d^T H d + q^T d
//! s.t. A_k d_k = r_k                        (tip, phi rows)
//!      d_{k,i} <= u_{k,i},  -d_{k,i} <= l_{k,i}   (limits / trust box)
//!      c^T d_k <= b_c                       (clearance rows)
//! ```
//!
//! With a working set `W` (inequalities held as equalities) each sample's
//! rows `A_k^W` are factorised `A_k^{W T} = Q_k R_k` (Householder), `d_k =
//! d^p_k + Z_k u_k` (`Z_k` the last columns of `Q_k`, `d^p_k` the minimum
//! norm solution), and the reduced system `Z^T H Z u = -Z^T (q + H d^p)` is
//! banded; it is solved by a band Cholesky factorisation (failure: the
//! reduced Hessian is not positive definite). Multipliers follow per sample
//! from `A_k^{W T} y_k = -(H d + q)_k`, so the QP's KKT conditions
//! (stationarity, primal feasibility, `y >= 0` on inequalities) are checked
//! exactly. Rows are added when violated and dropped when their multiplier
//! is negative; a working set that does not settle, or dependent rows, is
//! reported as failure (the caller then uses the general solver).

// Dense index arithmetic over joints and rows reads clearer with explicit
// indices than with iterator chains.
#![allow(clippy::needless_range_loop)]

/// One clearance row `a^T d_k <= b` of sample `k` (0-based among the variables).
#[derive(Debug, Clone)]
pub(crate) struct ClearRow {
    pub k: usize,
    /// Index into [`Working::clear`] (stable between calls).
    pub key: usize,
    pub a: Vec<f64>,
    pub b: f64,
}

/// The QP (see the module doc); `k` runs over `0 .. ms` here.
pub(crate) struct Qp<'a> {
    pub n: usize,
    pub ms: usize,
    /// `H_{k,k+o}`, `o = 0, 1, 2`, row-major `n x n`, at `((k * 3 + o) * n * n)`.
    pub h: &'a [f64],
    pub q: &'a [f64],
    /// Equality rows per sample: `neq[k]` rows, row `r` at `(k * 3 + r) * n`.
    pub eq_a: &'a [f64],
    pub eq_b: &'a [f64],
    pub neq: &'a [usize],
    /// Bounds `d <= ub`, `-d <= lb`.
    pub ub: &'a [f64],
    pub lb: &'a [f64],
    pub clear: &'a [ClearRow],
}

/// Working set kept between calls: per variable 0 free, 1 upper, 2 lower;
/// per clearance row key whether it is held.
#[derive(Debug, Clone, Default)]
pub(crate) struct Working {
    pub bound: Vec<u8>,
    pub clear: Vec<bool>,
}

/// Solution: step, multipliers of the equality rows (per sample, 3 slots)
/// and of the clearance rows.
pub(crate) struct Solution {
    pub d: Vec<f64>,
    pub y_eq: Vec<f64>,
    pub y_clear: Vec<f64>,
}

/// Why the structured solve gave up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fail {
    /// Reduced Hessian not positive definite.
    NotConvex,
    /// Dependent rows or a working set that did not settle.
    ActiveSet,
}

/// Per-sample factorisation of the working rows.
struct Local {
    /// rows `r` (<= n), their coefficients (row-major `r x n`) and right sides.
    r: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    /// Full orthogonal `Q` (row-major `n x n`, columns are the basis) and `R`
    /// (`r x r` upper, row-major `n x n` storage).
    qm: Vec<f64>,
    rm: Vec<f64>,
    dp: Vec<f64>,
    /// Row kinds: 0 equality, 1 upper bound (var), 2 lower bound (var),
    /// 3 clearance (index).
    kind: Vec<(u8, usize)>,
}

impl Local {
    fn new(n: usize) -> Self {
        Self {
            r: 0,
            a: vec![0.0; n * n],
            b: vec![0.0; n],
            qm: vec![0.0; n * n],
            rm: vec![0.0; n * n],
            dp: vec![0.0; n],
            kind: Vec::with_capacity(n),
        }
    }

    /// Householder QR of `A^T` (`n x r`); false when the rows are dependent.
    fn factor(&mut self, n: usize) -> bool {
        let r = self.r;
        // work = A^T, column-major per row of A: work[c][i] = a[c*n+i]
        let mut w = self.a[..r * n].to_vec();
        self.qm.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n {
            self.qm[i * n + i] = 1.0;
        }
        let scale = w.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let mut v = vec![0.0; n];
        for c in 0..r {
            // reflect column c below row c
            let norm: f64 = (c..n).map(|i| w[c * n + i].powi(2)).sum::<f64>().sqrt();
            if norm < 1e-11 * scale {
                return false;
            }
            let alpha = if w[c * n + c] > 0.0 { -norm } else { norm };
            v.iter_mut().for_each(|x| *x = 0.0);
            for i in c..n {
                v[i] = w[c * n + i];
            }
            v[c] -= alpha;
            let vn: f64 = v[c..].iter().map(|x| x * x).sum();
            if vn > 0.0 {
                for cc in c..r {
                    let s: f64 = (c..n).map(|i| v[i] * w[cc * n + i]).sum::<f64>() * 2.0 / vn;
                    for i in c..n {
                        w[cc * n + i] -= s * v[i];
                    }
                }
                // Q <- Q H (H = I - 2 v v^T / vn)
                for row in 0..n {
                    let s: f64 =
                        (c..n).map(|i| self.qm[row * n + i] * v[i]).sum::<f64>() * 2.0 / vn;
                    for i in c..n {
                        self.qm[row * n + i] -= s * v[i];
                    }
                }
            }
            for i in 0..=c {
                self.rm[i * n + c] = w[c * n + i];
            }
        }
        // d^p = Q_1 R^{-T} b
        let mut y = self.b[..r].to_vec();
        for i in 0..r {
            let mut s = y[i];
            for j in 0..i {
                s -= self.rm[j * n + i] * y[j];
            }
            y[i] = s / self.rm[i * n + i];
        }
        for i in 0..n {
            self.dp[i] = (0..r).map(|c| self.qm[i * n + c] * y[c]).sum();
        }
        true
    }
}

fn hblock<'a>(qp: &'a Qp, k: usize, o: usize) -> &'a [f64] {
    let nn = qp.n * qp.n;
    &qp.h[(k * 3 + o) * nn..(k * 3 + o + 1) * nn]
}

/// `out_k = sum_l H_{k,l} x_l` for all `k`.
fn hmul(qp: &Qp, x: &[f64], out: &mut [f64]) {
    let n = qp.n;
    out.iter_mut().for_each(|v| *v = 0.0);
    for k in 0..qp.ms {
        for o in 0..3 {
            let l = k + o;
            if l >= qp.ms {
                break;
            }
            let hb = hblock(qp, k, o);
            for i in 0..n {
                for j in 0..n {
                    let v = hb[i * n + j];
                    if v != 0.0 {
                        out[k * n + i] += v * x[l * n + j];
                        if o > 0 {
                            out[l * n + j] += v * x[k * n + i];
                        }
                    }
                }
            }
        }
    }
}

/// Solve the QP from the working set `ws` (updated in place).
pub(crate) fn solve(qp: &Qp, ws: &mut Working, max_changes: usize) -> Result<Solution, Fail> {
    let n = qp.n;
    let ms = qp.ms;
    let nv = n * ms;
    if ws.bound.len() != nv {
        ws.bound = vec![0; nv];
    }
    let nkey = qp.clear.iter().map(|c| c.key + 1).max().unwrap_or(0);
    if ws.clear.len() < nkey {
        ws.clear.resize(nkey, false);
    }
    // clearance rows per sample
    let mut clear_of: Vec<Vec<usize>> = vec![Vec::new(); ms];
    for (c, row) in qp.clear.iter().enumerate() {
        clear_of[row.k].push(c);
    }
    let mut loc: Vec<Local> = (0..ms).map(|_| Local::new(n)).collect();
    let mut d = vec![0.0; nv];
    let mut t = vec![0.0; nv];
    let mut dp = vec![0.0; nv];
    let mut y_eq = vec![0.0; ms * 3];
    let mut y_clear = vec![0.0; qp.clear.len()];
    let tol_v = 1e-10;
    for _round in 0..max_changes {
        // 1. Per-sample rows and factorisations.
        for k in 0..ms {
            let l = &mut loc[k];
            l.kind.clear();
            let mut r = 0;
            let mut push = |l: &mut Local, row: &[f64], b: f64, kind: (u8, usize)| -> bool {
                if r >= n {
                    return false;
                }
                l.a[r * n..r * n + n].copy_from_slice(row);
                l.b[r] = b;
                l.kind.push(kind);
                r += 1;
                true
            };
            let mut e = vec![0.0; n];
            for rr in 0..qp.neq[k] {
                let o = (k * 3 + rr) * n;
                if !push(l, &qp.eq_a[o..o + n], qp.eq_b[k * 3 + rr], (0, rr)) {
                    return Err(Fail::ActiveSet);
                }
            }
            for i in 0..n {
                let s = ws.bound[k * n + i];
                if s != 0 {
                    e.iter_mut().for_each(|v| *v = 0.0);
                    let (sg, b) = if s == 1 {
                        (1.0, qp.ub[k * n + i])
                    } else {
                        (-1.0, qp.lb[k * n + i])
                    };
                    e[i] = sg;
                    if !push(l, &e, b, (s, i)) {
                        return Err(Fail::ActiveSet);
                    }
                }
            }
            for &c in &clear_of[k] {
                if ws.clear[qp.clear[c].key] && !push(l, &qp.clear[c].a, qp.clear[c].b, (3, c)) {
                    return Err(Fail::ActiveSet);
                }
            }
            l.r = r;
            if !l.factor(n) {
                return Err(Fail::ActiveSet);
            }
            dp[k * n..k * n + n].copy_from_slice(&l.dp);
        }
        // 2. Reduced banded system.
        let m: Vec<usize> = loc.iter().map(|l| n - l.r).collect();
        let mut off = vec![0usize; ms + 1];
        for k in 0..ms {
            off[k + 1] = off[k] + m[k];
        }
        let nu = off[ms];
        let mut bw = 0;
        for k in 0..ms {
            for o in 0..3 {
                let l = k + o;
                if l < ms && m[l] > 0 && m[k] > 0 {
                    bw = bw.max(off[l] + m[l] - 1 - off[k]);
                }
            }
        }
        let w1 = bw + 1;
        // lower band: entry (i, j), i >= j, at i * w1 + (i - j)
        let mut band = vec![0.0; nu * w1];
        hmul(qp, &dp, &mut t);
        let mut rhs = vec![0.0; nu];
        let mut hz = vec![0.0; n * n];
        for k in 0..ms {
            let zk = |i: usize, a: usize| loc[k].qm[i * n + loc[k].r + a];
            for a in 0..m[k] {
                rhs[off[k] + a] = -(0..n)
                    .map(|i| zk(i, a) * (qp.q[k * n + i] + t[k * n + i]))
                    .sum::<f64>();
            }
            for o in 0..3 {
                let l = k + o;
                if l >= ms {
                    break;
                }
                let hb = hblock(qp, k, o);
                let (rl, ml) = (loc[l].r, m[l]);
                // hz = H_{k,l} Z_l  (n x ml)
                for i in 0..n {
                    for b in 0..ml {
                        hz[i * n + b] = (0..n)
                            .map(|j| hb[i * n + j] * loc[l].qm[j * n + rl + b])
                            .sum();
                    }
                }
                for a in 0..m[k] {
                    for b in 0..ml {
                        let v: f64 = (0..n).map(|i| zk(i, a) * hz[i * n + b]).sum();
                        let (ri, ci) = (off[l] + b, off[k] + a);
                        if ri >= ci {
                            band[ri * w1 + (ri - ci)] += v;
                        }
                    }
                }
            }
        }
        // 3. Band Cholesky and solve.
        let scale = (0..nu).fold(0.0f64, |s, i| s.max(band[i * w1].abs()));
        for i in 0..nu {
            let jmin = i.saturating_sub(bw);
            for j in jmin..=i {
                let mut s = band[i * w1 + (i - j)];
                let kmin = jmin.max(j.saturating_sub(bw));
                for kk in kmin..j {
                    s -= band[i * w1 + (i - kk)] * band[j * w1 + (j - kk)];
                }
                if i == j {
                    if s.is_nan() || s <= 1e-12 * scale {
                        return Err(Fail::NotConvex);
                    }
                    band[i * w1] = s.sqrt();
                } else {
                    band[i * w1 + (i - j)] = s / band[j * w1];
                }
            }
        }
        for i in 0..nu {
            let jmin = i.saturating_sub(bw);
            let mut s = rhs[i];
            for j in jmin..i {
                s -= band[i * w1 + (i - j)] * rhs[j];
            }
            rhs[i] = s / band[i * w1];
        }
        for i in (0..nu).rev() {
            let mut s = rhs[i];
            for j in i + 1..(i + w1).min(nu) {
                s -= band[j * w1 + (j - i)] * rhs[j];
            }
            rhs[i] = s / band[i * w1];
        }
        for k in 0..ms {
            let l = &loc[k];
            for i in 0..n {
                d[k * n + i] = l.dp[i]
                    + (0..m[k])
                        .map(|a| l.qm[i * n + l.r + a] * rhs[off[k] + a])
                        .sum::<f64>();
            }
        }
        // 4. Multipliers: y_k = -R^{-1} Q_1^T (H d + q)_k.
        hmul(qp, &d, &mut t);
        let mut ymin: Vec<(f64, usize)> = vec![(0.0, usize::MAX); ms];
        let mut ymax: f64 = 0.0;
        let mut ys = vec![0.0; n];
        for k in 0..ms {
            let l = &loc[k];
            let r = l.r;
            for c in 0..r {
                ys[c] = -(0..n)
                    .map(|i| l.qm[i * n + c] * (t[k * n + i] + qp.q[k * n + i]))
                    .sum::<f64>();
            }
            for i in (0..r).rev() {
                let mut s = ys[i];
                for j in i + 1..r {
                    s -= l.rm[i * n + j] * ys[j];
                }
                ys[i] = s / l.rm[i * n + i];
            }
            for c in 0..r {
                ymax = ymax.max(ys[c].abs());
                match l.kind[c] {
                    (0, rr) => y_eq[k * 3 + rr] = ys[c],
                    (3, cc) => {
                        y_clear[cc] = ys[c];
                        if ys[c] < ymin[k].0 {
                            ymin[k] = (ys[c], c);
                        }
                    }
                    _ => {
                        if ys[c] < ymin[k].0 {
                            ymin[k] = (ys[c], c);
                        }
                    }
                }
            }
        }
        // 5. Violations: per sample, the most violated row joins.
        let mut changed = false;
        for k in 0..ms {
            let mut worst: Option<(f64, u8, usize)> = None;
            for i in 0..n {
                let v = k * n + i;
                if ws.bound[v] == 0 {
                    let (e, s) = if d[v] - qp.ub[v] > -d[v] - qp.lb[v] {
                        (d[v] - qp.ub[v], 1)
                    } else {
                        (-d[v] - qp.lb[v], 2)
                    };
                    if e > tol_v && worst.is_none_or(|w| e > w.0) {
                        worst = Some((e, s, i));
                    }
                }
            }
            for &c in &clear_of[k] {
                let row = &qp.clear[c];
                if !ws.clear[row.key] {
                    let v: f64 = (0..n).map(|i| row.a[i] * d[k * n + i]).sum();
                    let e = (v - row.b) / (1.0 + row.b.abs());
                    if e > tol_v && worst.is_none_or(|w| e > w.0) {
                        worst = Some((e, 3, c));
                    }
                }
            }
            if let Some((_, s, i)) = worst {
                if loc[k].r >= n {
                    return Err(Fail::ActiveSet);
                }
                if s == 3 {
                    ws.clear[qp.clear[i].key] = true;
                } else {
                    ws.bound[k * n + i] = s;
                }
                changed = true;
            }
        }
        if !changed {
            let tol_y = 1e-9 * ymax.max(1e-300);
            for k in 0..ms {
                let (yv, c) = ymin[k];
                if yv < -tol_y {
                    match loc[k].kind[c] {
                        (3, cc) => ws.clear[qp.clear[cc].key] = false,
                        (_, i) => ws.bound[k * n + i] = 0,
                    }
                    changed = true;
                }
            }
        }
        if !changed {
            for (c, y) in y_clear.iter_mut().enumerate() {
                if !ws.clear[qp.clear[c].key] {
                    *y = 0.0;
                }
            }
            return Ok(Solution { d, y_eq, y_clear });
        }
    }
    Err(Fail::ActiveSet)
}
