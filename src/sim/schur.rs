//! The iteration matrix of the coupled run by its Schur complement: with
//! the reduced unknowns `k = (k_v, k_x)` (`n_v` velocities, `n_x` actuator
//! states, [`super::rosenbrock`]'s mechanical layout),
//!
//! ```text
//! [ A  B ] [k_v]   [r_v]        A = W_vv (n_v x n_v), B = W_vx,
//! [ C  D ] [k_x] = [r_x],       C = W_xv, D = W_xx block-diagonal
//! ```
//!
//! `D` is block-diagonal when every actuator's states drive only their own
//! rates (model.md 8: a cylinder's `p_A, p_B, u` and its damping filter's
//! states), so
//!
//! ```text
//! Y = D^-1 C,   S = A - B Y   (n_v x n_v),
//! k_v = S^-1 (r_v - B D^-1 r_x),   k_x = D^-1 r_x - Y k_v
//! ```
//!
//! one small inverse a block, one `n_v`-square LU and the products,
//! instead of one `(n_v + n_x)`-square LU. The blocks are read off `D`'s
//! zero pattern (the sets of states joined by entries either way, which
//! need not be consecutive: a cylinder's damping filter and pilot states
//! sit after every cylinder's `p_A, p_B, u`), and `C`'s zero pattern is kept per block: a hydraulic
//! block's rows depend on its own joint's angle and rate only, so `Y` has
//! one non-zero column a block and `B Y` updates one column of `A` each.
//! The same linear system as the dense LU, solved in another order: the
//! same solution to round-off (partial pivoting in every LU).

/// Largest diagonal block of `D` the split is used for; a larger one (or
/// no split) is left to the dense LU.
pub const MAX_BLOCK: usize = 8;

/// `a` (column-major `n x n`) overwritten by its LU factors with partial
/// pivoting (`L` unit lower, below the diagonal; `U` on and above it),
/// `piv[k]` the row swapped into row `k`; `false` when a pivot is zero or
/// not finite (singular). Column operations (`axpy` on contiguous columns)
/// throughout.
pub fn lu_in_place(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    let a = &mut a[..n * n];
    for k in 0..n {
        let col = &a[k * n..(k + 1) * n];
        let mut p = k;
        let mut best = col[k].abs();
        for (r, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                p = r;
            }
        }
        piv[k] = p;
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if p != k {
            for c in a.chunks_exact_mut(n) {
                c.swap(k, p);
            }
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let ck = &mut left[k * n..];
        let inv = 1.0 / ck[k];
        for v in &mut ck[k + 1..] {
            *v *= inv;
        }
        let lk = &ck[k + 1..];
        for cj in right.chunks_exact_mut(n) {
            let u = cj[k];
            if u != 0.0 {
                for (x, &l) in cj[k + 1..].iter_mut().zip(lk) {
                    *x -= l * u;
                }
            }
        }
    }
    true
}

/// `b <- A^-1 b` with the factors of [`lu_in_place`] (by columns: both
/// substitutions are `axpy`s on the factors' columns).
pub fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    let (a, b) = (&a[..n * n], &mut b[..n]);
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for (k, col) in a.chunks_exact(n).enumerate() {
        let x = b[k];
        if x != 0.0 {
            let (_, below) = b.split_at_mut(k + 1);
            for (v, &l) in below.iter_mut().zip(&col[k + 1..]) {
                *v -= l * x;
            }
        }
    }
    for (k, col) in a.chunks_exact(n).enumerate().rev() {
        let x = b[k] / col[k];
        b[k] = x;
        if x != 0.0 {
            for (v, &u) in b[..k].iter_mut().zip(&col[..k]) {
                *v -= u * x;
            }
        }
    }
}

/// `out += sign * M x` for `M` column-major `rows x x.len()` (one
/// contiguous column a component of `x`).
#[inline]
fn mul_add(m: &[f64], rows: usize, x: &[f64], sign: f64, out: &mut [f64]) {
    for (col, &xc) in m.chunks_exact(rows).zip(x) {
        let v = sign * xc;
        if v != 0.0 {
            for (o, &mv) in out[..rows].iter_mut().zip(col) {
                *o += mv * v;
            }
        }
    }
}

/// What [`SchurLu::factor`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Factored {
    /// Factorised by blocks; [`SchurLu::solve`] may be used.
    Blocks,
    /// A zero pivot of `S` (`det W = det D det S`): the matrix is singular.
    Singular,
    /// `D` has no split into blocks of at most [`MAX_BLOCK`] (or `n_x = 0`),
    /// or a block is singular: nothing was factorised.
    Unstructured,
}

/// The block factorisation of the module documentation, with its scratch
/// (no allocation once the sizes are set). The blocks' inverses are formed
/// (a block's solve is then a product) and `S` is kept as its LU: a solve
/// is `n_v^2 + n_v n_x` multiply-adds and the blocks' against the dense
/// LU's `(n_v + n_x)^2`. (`S^-1` formed as well cost more at the
/// factorisation, `n_v^3` against `n_v^3 / 3`, than it saved over the
/// about six solves a factorisation of the coupled run.)
#[derive(Debug, Clone, Default)]
pub struct SchurLu {
    nv: usize,
    nx: usize,
    /// The states of the diagonal blocks of `D` (indices in `0..n_x`,
    /// ascending within a block), block `b` at `idx[at[b]..at[b + 1]]`.
    idx: Vec<usize>,
    at: Vec<usize>,
    /// Each block's inverse (column-major), at `inv_at[b]`.
    binv: Vec<f64>,
    inv_at: Vec<usize>,
    /// The velocity columns where a block's rows of `C` are not all zero,
    /// `cols[cols_at[b]..cols_at[b + 1]]`, and `Y`'s entries of those
    /// columns (row-major `size x ncols` a block, at `y_at[b]`).
    cols: Vec<usize>,
    cols_at: Vec<usize>,
    y: Vec<f64>,
    y_at: Vec<usize>,
    /// `B` (column-major `n_v x n_x`).
    b: Vec<f64>,
    /// `S`'s LU (column-major) and pivots (also the blocks' scratch).
    s: Vec<f64>,
    piv: Vec<usize>,
    /// Scratch of the block split: a union-find forest over the states.
    parent: Vec<usize>,
}

fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl SchurLu {
    /// Factorise `w` (column-major `m x m`, `m = n_v + n_x`, the unknowns
    /// ordered `(k_v, k_x)`) when its `D` splits into blocks.
    pub fn factor(&mut self, w: &[f64], m: usize, nv: usize) -> Factored {
        debug_assert_eq!(w.len(), m * m);
        let nx = m.saturating_sub(nv);
        if nx == 0 || nv == 0 {
            return Factored::Unstructured;
        }
        let at = |r: usize, c: usize| w[c * m + r];
        // D's blocks: the connected states (an entry either way joins two)
        self.parent.clear();
        self.parent.extend(0..nx);
        for c in 0..nx {
            let col = &w[(nv + c) * m + nv..(nv + c + 1) * m];
            for (r, &v) in col.iter().enumerate() {
                if v != 0.0 && r != c {
                    let (a, b) = (root(&mut self.parent, r), root(&mut self.parent, c));
                    if a != b {
                        self.parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        // blocks in the order of their first state, states ascending
        self.idx.clear();
        self.at.clear();
        for i in 0..nx {
            if root(&mut self.parent, i) == i {
                self.at.push(self.idx.len());
                let first = self.idx.len();
                for j in i..nx {
                    if root(&mut self.parent, j) == i {
                        self.idx.push(j);
                    }
                }
                if self.idx.len() - first > MAX_BLOCK {
                    return Factored::Unstructured;
                }
            }
        }
        self.at.push(self.idx.len());
        self.nv = nv;
        self.nx = nx;
        // B: rows 0..nv of the columns nv..m
        self.b.resize(nx * nv, 0.0);
        for c in 0..nx {
            self.b[c * nv..(c + 1) * nv].copy_from_slice(&w[(nv + c) * m..(nv + c) * m + nv]);
        }
        // S starts as A (column-major)
        self.s.resize(nv * nv, 0.0);
        for c in 0..nv {
            self.s[c * nv..(c + 1) * nv].copy_from_slice(&w[c * m..c * m + nv]);
        }
        self.piv.resize(nv.max(MAX_BLOCK), 0);
        self.binv.clear();
        self.inv_at.clear();
        self.cols.clear();
        self.cols_at.clear();
        self.y.clear();
        self.y_at.clear();
        let mut blk = [0.0f64; MAX_BLOCK * MAX_BLOCK];
        for b in 0..self.at.len() - 1 {
            let ix = &self.idx[self.at[b]..self.at[b + 1]];
            let k = ix.len();
            // the block's inverse: its LU, then one solve a unit column
            for (c, &ic) in ix.iter().enumerate() {
                for (r, &ir) in ix.iter().enumerate() {
                    blk[c * k + r] = at(nv + ir, nv + ic);
                }
            }
            let off = self.binv.len();
            self.inv_at.push(off);
            self.binv.resize(off + k * k, 0.0);
            if !lu_in_place(&mut blk[..k * k], k, &mut self.piv) {
                // a singular block of a matrix that may be regular: the
                // dense LU decides
                return Factored::Unstructured;
            }
            for (c, col) in self.binv[off..].chunks_exact_mut(k).enumerate() {
                col.fill(0.0);
                col[c] = 1.0;
                lu_solve(&blk[..k * k], k, &self.piv, col);
            }
            let dinv = &self.binv[off..off + k * k];
            // C's non-zero columns of the block and Y = D_b^-1 C_b there
            let c0 = self.cols.len();
            self.cols_at.push(c0);
            for c in 0..nv {
                if ix.iter().any(|&r| at(nv + r, c) != 0.0) {
                    self.cols.push(c);
                }
            }
            let nc = self.cols.len() - c0;
            let y0 = self.y.len();
            self.y_at.push(y0);
            self.y.resize(y0 + k * nc, 0.0);
            for j in 0..nc {
                let c = self.cols[c0 + j];
                let mut yc = [0.0f64; MAX_BLOCK];
                for (t, &it) in ix.iter().enumerate() {
                    let v = at(nv + it, c);
                    for (yr, &dv) in yc[..k].iter_mut().zip(&dinv[t * k..(t + 1) * k]) {
                        *yr += dv * v;
                    }
                }
                // S[:, c] -= B_b Y_b[:, c]
                let sc = &mut self.s[c * nv..(c + 1) * nv];
                for (r, &ir) in ix.iter().enumerate() {
                    self.y[y0 + r * nc + j] = yc[r];
                    if yc[r] != 0.0 {
                        let bcol = &self.b[ir * nv..(ir + 1) * nv];
                        for (sv, &bv) in sc.iter_mut().zip(bcol) {
                            *sv -= bv * yc[r];
                        }
                    }
                }
            }
        }
        self.cols_at.push(self.cols.len());
        if !lu_in_place(&mut self.s, nv, &mut self.piv) {
            return Factored::Singular;
        }
        Factored::Blocks
    }

    /// `k <- W^-1 k` (`k = (k_v, k_x)`) with the last [`Factored::Blocks`]
    /// factorisation.
    pub fn solve(&self, k: &mut [f64]) {
        let (nv, nx) = (self.nv, self.nx);
        let (kv, kx) = k.split_at_mut(nv);
        let kx = &mut kx[..nx];
        let nb = self.at.len().saturating_sub(1);
        // u_x = D^-1 r_x
        for b in 0..nb {
            let ix = &self.idx[self.at[b]..self.at[b + 1]];
            let n = ix.len();
            let (mut r, mut u) = ([0.0f64; MAX_BLOCK], [0.0f64; MAX_BLOCK]);
            for (rv, &i) in r.iter_mut().zip(ix) {
                *rv = kx[i];
            }
            let off = self.inv_at[b];
            mul_add(&self.binv[off..off + n * n], n, &r[..n], 1.0, &mut u);
            for (&uv, &i) in u.iter().zip(ix) {
                kx[i] = uv;
            }
        }
        // k_v = S^-1 (r_v - B u_x)
        mul_add(&self.b, nv, kx, -1.0, kv);
        lu_solve(&self.s, nv, &self.piv, kv);
        // k_x = u_x - Y k_v
        for b in 0..nb {
            let ix = &self.idx[self.at[b]..self.at[b + 1]];
            let cols = &self.cols[self.cols_at[b]..self.cols_at[b + 1]];
            let nc = cols.len();
            let y = &self.y[self.y_at[b]..self.y_at[b] + ix.len() * nc];
            for (r, &i) in ix.iter().enumerate() {
                let s: f64 = cols
                    .iter()
                    .zip(&y[r * nc..(r + 1) * nc])
                    .map(|(&c, yv)| yv * kv[c])
                    .sum();
                kx[i] -= s;
            }
        }
    }

    /// The diagonal blocks of `D` of the last factorisation: their states
    /// (indices in `0..n_x`), one slice a block.
    pub fn blocks(&self) -> Vec<&[usize]> {
        self.at.windows(2).map(|w| &self.idx[w[0]..w[1]]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// xorshift64* in [-1, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
            (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// A matrix of the coupled run's shape: dense `A` and `B` (plus the
    /// identity), `D` block-diagonal with the given sizes, `C` with
    /// `c_cols` non-zero columns a block (all when `None`).
    fn structured(
        rng: &mut Rng,
        nv: usize,
        sizes: &[usize],
        c_cols: Option<usize>,
    ) -> (DMatrix<f64>, usize) {
        let nx: usize = sizes.iter().sum();
        let m = nv + nx;
        let mut w = DMatrix::zeros(m, m);
        for r in 0..nv {
            for c in 0..m {
                w[(r, c)] = rng.next();
            }
            w[(r, r)] += 4.0;
        }
        let mut s0 = nv;
        for (b, &k) in sizes.iter().enumerate() {
            for r in s0..s0 + k {
                for c in s0..s0 + k {
                    w[(r, c)] = rng.next();
                }
                w[(r, r)] += 3.0;
                match c_cols {
                    Some(nc) => {
                        for j in 0..nc {
                            w[(r, (b * 3 + j * 5) % nv)] = rng.next();
                        }
                    }
                    None => {
                        for c in 0..nv {
                            w[(r, c)] = rng.next();
                        }
                    }
                }
            }
            s0 += k;
        }
        (w, m)
    }

    fn max_rel_diff(a: &DVector<f64>, b: &[f64]) -> f64 {
        let scale = a.amax().max(1e-300);
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs() / scale)
            .fold(0.0, f64::max)
    }

    /// `w` with its actuator states reordered: state `i` of the result is
    /// state `perm[i]` of `w` (rows and columns alike).
    fn permuted(w: &DMatrix<f64>, nv: usize, perm: &[usize]) -> DMatrix<f64> {
        let m = w.nrows();
        let p = |i: usize| if i < nv { i } else { nv + perm[i - nv] };
        DMatrix::from_fn(m, m, |r, c| w[(p(r), p(c))])
    }

    fn check_solve(rng: &mut Rng, w: &DMatrix<f64>, sl: &SchurLu) {
        let m = w.nrows();
        let r = DVector::from_fn(m, |_, _| rng.next());
        let dense = w.clone().lu().solve(&r).expect("regular");
        let mut k = r.as_slice().to_vec();
        sl.solve(&mut k);
        let d = max_rel_diff(&dense, &k);
        assert!(d < 1e-12, "against the dense LU: {d:e}");
        // and the residual of the block solution itself
        let res = w * DVector::from_column_slice(&k) - &r;
        assert!(res.amax() < 1e-12 * (1.0 + r.amax()), "{}", res.amax());
    }

    #[test]
    fn block_solve_matches_the_dense_lu_on_random_blocks() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let cases: [(usize, &[usize], Option<usize>); 6] = [
            (15, &[3, 3, 3, 3, 3], Some(1)),
            (15, &[5, 3, 5, 3, 3], Some(2)),
            (10, &[3, 3, 3], None),
            (4, &[1, 2, 8], Some(1)),
            (1, &[2, 2], None),
            (20, &[3; 6], Some(3)),
        ];
        for (nv, sizes, c_cols) in cases {
            for _ in 0..20 {
                let (w, m) = structured(&mut rng, nv, sizes, c_cols);
                let mut sl = SchurLu::default();
                assert_eq!(sl.factor(w.as_slice(), m, nv), Factored::Blocks);
                let mut want = Vec::new();
                let mut s0 = 0;
                for &k in sizes {
                    want.push((s0..s0 + k).collect::<Vec<_>>());
                    s0 += k;
                }
                let got: Vec<Vec<usize>> = sl.blocks().iter().map(|b| b.to_vec()).collect();
                assert_eq!(got, want, "nv {nv} blocks {sizes:?}");
                check_solve(&mut rng, &w, &sl);
            }
        }
    }

    #[test]
    fn interleaved_block_states_are_found() {
        // three cylinders' (p_A, p_B, u) and then each one's two filter
        // states: block i is {3i, 3i+1, 3i+2, 9+2i, 10+2i}
        let mut rng = Rng(3);
        let (w, m) = structured(&mut rng, 6, &[5, 5, 5], Some(1));
        let mut perm = vec![0; 15];
        for b in 0..3 {
            for j in 0..3 {
                perm[3 * b + j] = 5 * b + j;
            }
            perm[9 + 2 * b] = 5 * b + 3;
            perm[10 + 2 * b] = 5 * b + 4;
        }
        let w = permuted(&w, 6, &perm);
        let mut sl = SchurLu::default();
        assert_eq!(sl.factor(w.as_slice(), m, 6), Factored::Blocks);
        let got: Vec<Vec<usize>> = sl.blocks().iter().map(|b| b.to_vec()).collect();
        assert_eq!(
            got,
            vec![
                vec![0, 1, 2, 9, 10],
                vec![3, 4, 5, 11, 12],
                vec![6, 7, 8, 13, 14]
            ]
        );
        check_solve(&mut rng, &w, &sl);
    }

    #[test]
    fn coupled_blocks_merge_and_large_ones_are_refused() {
        let mut rng = Rng(7);
        let (mut w, m) = structured(&mut rng, 6, &[3, 3, 3], Some(1));
        // entries joining the first block to the second and the second to
        // the third make one block of 9
        w[(6 + 1, 6 + 4)] = 0.5;
        w[(6 + 7, 6 + 5)] = 0.5;
        let mut sl = SchurLu::default();
        assert_eq!(sl.factor(w.as_slice(), m, 6), Factored::Unstructured);
        // joining the first and the third only gives a block of 6 and one
        // of 3
        let (mut w, m) = structured(&mut rng, 6, &[3, 3, 3], Some(1));
        w[(6 + 8, 6 + 2)] = 0.5;
        assert_eq!(sl.factor(w.as_slice(), m, 6), Factored::Blocks);
        let got: Vec<Vec<usize>> = sl.blocks().iter().map(|b| b.to_vec()).collect();
        assert_eq!(got, vec![vec![0, 1, 2, 6, 7, 8], vec![3, 4, 5]]);
        check_solve(&mut rng, &w, &sl);
        // no actuator states: nothing to split
        let (w, m) = structured(&mut rng, 6, &[], None);
        assert_eq!(sl.factor(w.as_slice(), m, 6), Factored::Unstructured);
    }

    #[test]
    fn singular_blocks_fall_back_and_a_singular_matrix_is_reported() {
        let mut rng = Rng(11);
        let (mut w, m) = structured(&mut rng, 5, &[2, 3], Some(1));
        // the second block's middle column zero within the block (still
        // joined to it by its row): the block is singular, W need not be
        for r in 2..5 {
            w[(5 + r, 5 + 3)] = 0.0;
        }
        let mut sl = SchurLu::default();
        assert_eq!(sl.factor(w.as_slice(), m, 5), Factored::Unstructured);
        assert!(
            w.clone()
                .lu()
                .solve(&DVector::from_element(m, 1.0))
                .is_some()
        );
        // a zero velocity column: W is singular and so is S
        let (mut w, m) = structured(&mut rng, 5, &[2, 3], Some(1));
        let c = (0..5)
            .find(|&c| (5..m).all(|r| w[(r, c)] == 0.0))
            .expect("a velocity column without C entries");
        for r in 0..m {
            w[(r, c)] = 0.0;
        }
        assert_eq!(sl.factor(w.as_slice(), m, 5), Factored::Singular);
    }

    #[test]
    fn dense_lu_kernel_solves_with_pivoting() {
        // column-major; a zero leading entry needs the row swap
        let a0 = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0]);
        let mut a = a0.as_slice().to_vec();
        let mut piv = [0; 3];
        assert!(lu_in_place(&mut a, 3, &mut piv));
        let b0 = [5.0, 3.0, 7.0];
        let mut b = b0;
        lu_solve(&a, 3, &piv, &mut b);
        let back = &a0 * DVector::from_column_slice(&b);
        for r in 0..3 {
            assert!(
                (back[r] - b0[r]).abs() < 1e-14,
                "row {r}: {} vs {}",
                back[r],
                b0[r]
            );
        }
        // random 12 x 12 against nalgebra's LU
        let mut rng = Rng(5);
        let a0 = DMatrix::from_fn(12, 12, |_, _| rng.next());
        let r = DVector::from_fn(12, |_, _| rng.next());
        let mut a = a0.as_slice().to_vec();
        let mut piv = [0; 12];
        assert!(lu_in_place(&mut a, 12, &mut piv));
        let mut x = r.as_slice().to_vec();
        lu_solve(&a, 12, &piv, &mut x);
        let want = a0.lu().solve(&r).expect("regular");
        assert!(max_rel_diff(&want, &x) < 1e-12);
        let mut s = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!lu_in_place(&mut s, 2, &mut [0; 2]));
    }
}
