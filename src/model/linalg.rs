//! Small dense kernels on row-major slices, in place and allocation-free.
//!
//! nalgebra's `Cholesky::new` takes ownership of a matrix (a clone and an
//! allocation per call); for the 10-60 DOF mass matrices solved at every
//! right-hand-side evaluation that allocation and copy cost more than the
//! factorisation itself, so the hot loop uses this in-place version.
//! nalgebra is used everywhere else (eigenproblems, statics).

/// In-place Cholesky `A = L L^T` of the symmetric positive definite `n x n`
/// row-major `a` (lower triangle overwritten by `L`). Returns `false` if `A`
/// is not positive definite.
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    let a = &mut a[..n * n];
    for j in 0..n {
        let (_, rest) = a.split_at_mut(j * n);
        let (rj, below) = rest.split_at_mut(n);
        let mut d = rj[j];
        for &v in &rj[..j] {
            d -= v * v;
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        rj[j] = d;
        let inv = 1.0 / d;
        let lj = &rj[..j];
        for ri in below.chunks_exact_mut(n) {
            let mut s = ri[j];
            for (&x, &y) in ri[..j].iter().zip(lj) {
                s -= x * y;
            }
            ri[j] = s * inv;
        }
    }
    true
}

/// Solve `L L^T x = b` in place (`b` becomes `x`), `l` from
/// [`cholesky_in_place`]: forward substitution by rows of `L`, back
/// substitution by columns of `L^T` (the rows of `L` again, so both sweeps
/// read `L` contiguously).
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    // The sizes of the free swing and of short chains get a copy with the
    // loop bounds known (unrolled, no bounds checks); same operations in
    // the same order as the general one. (The factorisation itself measured
    // no faster that way.)
    macro_rules! fixed {
        ($($k:literal)*) => {
            match n {
                // nothing to solve (a rigid chain's elastic rows, say)
                0 => {}
                $($k => substitute::<$k>(l, b),)*
                _ => substitute_n(l, n, b),
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

fn substitute<const N: usize>(l: &[f64], b: &mut [f64]) {
    substitute_n(l, N, b);
}

#[inline(always)]
fn substitute_n(l: &[f64], n: usize, b: &mut [f64]) {
    let (l, b) = (&l[..n * n], &mut b[..n]);
    for (i, row) in l.chunks_exact(n).enumerate() {
        let (done, rest) = b.split_at_mut(i);
        let mut s = rest[0];
        for (&x, &y) in row[..i].iter().zip(done.iter()) {
            s -= x * y;
        }
        rest[0] = s / row[i];
    }
    for (i, row) in l.chunks_exact(n).enumerate().rev() {
        let (head, rest) = b.split_at_mut(i);
        let x = rest[0] / row[i];
        rest[0] = x;
        for (h, &v) in head.iter_mut().zip(&row[..i]) {
            *h -= v * x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_spd_system() {
        let n = 4;
        // A = B B^T + I
        let b = [
            1.0, 2.0, 0.5, -1.0, 0.3, 1.0, 2.0, 0.1, -0.7, 0.2, 1.5, 0.4, 0.9, -0.3, 0.2, 2.0,
        ];
        let mut a = vec![0.0; 16];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x = [1.0, -2.0, 3.0, 0.5];
        let mut rhs: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[i * n + j] * x[j]).sum())
            .collect();
        let mut l = a.clone();
        assert!(cholesky_in_place(&mut l, n));
        cholesky_solve(&l, n, &mut rhs);
        for i in 0..n {
            assert!((rhs[i] - x[i]).abs() < 1e-12);
        }
        let mut neg = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut neg, 2));
        // the empty system is solved (a rigid chain has no elastic rows)
        let mut empty: Vec<f64> = vec![];
        assert!(cholesky_in_place(&mut empty, 0));
        cholesky_solve(&empty, 0, &mut []);
    }

    /// The size-specific copies of the substitution against the general
    /// loop, bit for bit, and the solution against the system, over sizes
    /// on both sides of the largest copy (16).
    #[test]
    fn fixed_size_solves_match_the_general_one() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=20 {
            let b: Vec<f64> = (0..n * n).map(|_| next()).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                        + if i == j { 0.5 } else { 0.0 };
                }
            }
            let x: Vec<f64> = (0..n).map(|_| next()).collect();
            let rhs: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a[i * n + j] * x[j]).sum())
                .collect();
            let mut l = a.clone();
            assert!(cholesky_in_place(&mut l, n), "n = {n}");
            let mut got = rhs.clone();
            cholesky_solve(&l, n, &mut got);
            let mut general = rhs.clone();
            substitute_n(&l, n, &mut general);
            for i in 0..n {
                assert_eq!(got[i].to_bits(), general[i].to_bits(), "n = {n}, x[{i}]");
                assert!(
                    (got[i] - x[i]).abs() < 1e-9,
                    "n = {n}: x[{i}] {} vs {}",
                    got[i],
                    x[i]
                );
            }
        }
    }
}
