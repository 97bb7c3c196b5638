//! Coefficients of the Rosenbrock–W methods, as data.
//!
//! Classical form (Hairer & Wanner, Solving ODEs II, IV.7), with `W` any
//! approximation of the Jacobian and `f_t` the time derivative of `f`:
//!
//! ```text
//! (I - g h W) k_i = f(t + c_i h, y + h sum_{j<i} a_ij k_j) + h W sum_{j<i} g_ij k_j + g_i h f_t
//! c_i = sum_j a_ij,   g_i = g + sum_j g_ij
//! y+  = y + h sum_i b_i k_i,        err = h sum_i (b_i - bh_i) k_i
//! ```

/// A Rosenbrock–W tableau of at most four stages (unused entries zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RosenbrockTableau {
    /// Name (lower case).
    pub name: &'static str,
    /// Stages.
    pub stages: usize,
    /// Order of `b` (the embedded `bh` is one lower).
    pub order: u32,
    /// Diagonal coefficient `g`.
    pub gamma: f64,
    /// `a_ij` (`j < i`).
    pub a: [[f64; 3]; 4],
    /// `g_ij` (`j < i`).
    pub g: [[f64; 3]; 4],
    /// Weights of the solution.
    pub b: [f64; 4],
    /// Weights of the embedded solution.
    pub bh: [f64; 4],
}

impl RosenbrockTableau {
    /// `c_i = sum_j a_ij`.
    pub fn c(&self, i: usize) -> f64 {
        self.a[i].iter().sum()
    }

    /// `g_i = g + sum_j g_ij`.
    pub fn g_sum(&self, i: usize) -> f64 {
        self.gamma + self.g[i].iter().sum::<f64>()
    }
}

/// ROS34PW2 (Rang & Angermann, BIT Numer. Math. 45, 2005): 4 stages, order 3
/// for *any* `W` (a W-method), L-stable and stiffly accurate
/// (`b_i = a_4i + g_4i`, `b_4 = g`), with an embedded order-2 solution.
#[allow(clippy::excessive_precision)] // the published 17-digit values
pub const ROS34PW2: RosenbrockTableau = RosenbrockTableau {
    name: "ros34pw2",
    stages: 4,
    order: 3,
    gamma: 4.358_665_215_084_590e-1,
    a: [
        [0.0, 0.0, 0.0],
        [8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0],
        [0.0, 0.0, 1.0],
    ],
    g: [
        [0.0, 0.0, 0.0],
        [-8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, 0.0],
        [
            2.421_238_070_609_534_6e-1,
            -1.223_250_583_904_514_7,
            5.452_602_553_351_021_4e-1,
        ],
    ],
    b: [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        1.545_260_255_335_102_0,
        4.358_665_215_084_590_0e-1,
    ],
    bh: [
        3.781_090_314_581_936_9e-1,
        -9.604_229_221_242_317_8e-2,
        5.0e-1,
        2.179_332_607_542_295_0e-1,
    ],
};

/// A Rosenbrock–W method in the form that needs no product with `W`
/// (Hairer & Wanner IV.7, (7.25), scaled so that the stage increments keep
/// the units of `f`):
///
/// ```text
/// (I - g h W) k_i = f(t + c_i h, y + h sum_{j<i} a_ij k_j) + sum_{j<i} c_ij k_j + d_i h f_t
/// y+  = y + h sum_i m_i k_i,        err = h sum_i e_i k_i
/// ```
///
/// From the classical form ([`RosenbrockTableau::w_free`]) with `G` the
/// lower triangle of `g_ij` and `g` on the diagonal: `a = g A G^-1`,
/// `c = -g G^-1` below the diagonal, `d_i = g_i`, `m = g b G^-1`,
/// `e = g (b - bh) G^-1`; the stage times `c_i` stay those of `A`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WFreeTableau {
    /// Name (lower case).
    pub name: &'static str,
    /// Stages.
    pub stages: usize,
    /// Order of the solution (the error estimate is one lower).
    pub order: u32,
    /// Diagonal coefficient `g`.
    pub gamma: f64,
    /// Stage times `c_i` (fractions of the step).
    pub c_time: [f64; 4],
    /// Stage points `a_ij` (`j < i`).
    pub a: [[f64; 3]; 4],
    /// Couplings `c_ij` (`j < i`).
    pub c: [[f64; 3]; 4],
    /// Weights `d_i` of `h f_t`.
    pub d: [f64; 4],
    /// Solution weights `m_i`.
    pub m: [f64; 4],
    /// Error weights `e_i` (the solution minus the embedded one).
    pub e: [f64; 4],
}

impl RosenbrockTableau {
    /// The same method in the W-free form of [`WFreeTableau`].
    pub fn w_free(&self) -> WFreeTableau {
        let s = self.stages;
        let gam = self.gamma;
        // G^-1 by forward substitution (G lower triangular, g on the diagonal)
        let mut gi = [[0.0f64; 4]; 4];
        for i in 0..s {
            gi[i][i] = 1.0 / gam;
            for j in 0..i {
                let mut acc = 0.0;
                for l in j..i {
                    acc += self.g[i][l] * gi[l][j];
                }
                gi[i][j] = -acc / gam;
            }
        }
        let mut out = WFreeTableau {
            name: self.name,
            stages: s,
            order: self.order,
            gamma: gam,
            c_time: [0.0; 4],
            a: [[0.0; 3]; 4],
            c: [[0.0; 3]; 4],
            d: [0.0; 4],
            m: [0.0; 4],
            e: [0.0; 4],
        };
        for i in 0..s {
            out.c_time[i] = self.c(i);
            out.d[i] = self.g_sum(i);
            for j in 0..i {
                out.a[i][j] = gam * (j..i).map(|l| self.a[i][l] * gi[l][j]).sum::<f64>();
                out.c[i][j] = -gam * gi[i][j];
            }
        }
        for j in 0..s {
            out.m[j] = gam * (j..s).map(|l| self.b[l] * gi[l][j]).sum::<f64>();
            out.e[j] = gam
                * (j..s)
                    .map(|l| (self.b[l] - self.bh[l]) * gi[l][j])
                    .sum::<f64>();
        }
        out
    }
}

/// ROS2 (Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20, 1999)
/// in the W-free form its authors give, `g = 1 + 1/sqrt(2)`:
///
/// ```text
/// (I - g h J) k1 = f(t, y) + g h f_t
/// (I - g h J) k2 = f(t + h, y + h k1) - 2 k1 - g h f_t
/// y+ = y + h (3/2 k1 + 1/2 k2),   err = h (k1 + k2) / 2   (against y + h k1)
/// ```
pub const ROS2: WFreeTableau = WFreeTableau {
    name: "ros2",
    stages: 2,
    order: 2,
    gamma: 1.0 + std::f64::consts::FRAC_1_SQRT_2,
    c_time: [0.0, 1.0, 0.0, 0.0],
    a: [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]],
    c: [[0.0; 3], [-2.0, 0.0, 0.0], [0.0; 3], [0.0; 3]],
    d: [
        1.0 + std::f64::consts::FRAC_1_SQRT_2,
        -(1.0 + std::f64::consts::FRAC_1_SQRT_2),
        0.0,
        0.0,
    ],
    m: [1.5, 0.5, 0.0, 0.0],
    e: [0.5, 0.5, 0.0, 0.0],
};

#[cfg(test)]
mod tests {
    use super::*;

    /// Order conditions of ROS34PW2 in the W-method sense up to order 3 for
    /// `b` and order 2 for `bh` (Hairer & Wanner IV.7, with `beta_ij = a_ij
    /// + g_ij`, `beta_ii = g`).
    #[test]
    fn ros34pw2_satisfies_its_order_conditions() {
        let t = ROS34PW2;
        let s = t.stages;
        let beta = |i: usize, j: usize| {
            if i == j {
                t.gamma
            } else if j < i {
                t.a[i][j] + t.g[i][j]
            } else {
                0.0
            }
        };
        for w in [t.b, t.bh] {
            let sum: f64 = w[..s].iter().sum();
            assert!((sum - 1.0).abs() < 1e-14, "sum b = {sum}");
            let bb: f64 = (0..s)
                .map(|i| w[i] * (0..i).map(|j| beta(i, j)).sum::<f64>())
                .sum();
            assert!((bb - (0.5 - t.gamma)).abs() < 1e-14, "{bb}");
        }
        let bc2: f64 = (0..s).map(|i| t.b[i] * t.c(i).powi(2)).sum();
        assert!((bc2 - 1.0 / 3.0).abs() < 1e-14, "{bc2}");
        // stiffly accurate: b_i = a_4i + g_4i, b_4 = g
        for j in 0..3 {
            assert!((t.b[j] - beta(3, j)).abs() < 1e-15);
        }
        assert!((t.b[3] - t.gamma).abs() < 1e-15);
    }

    /// The W-free form of ROS2's classical tableau (`a21 = 1`,
    /// `g21 = -2 g`, `b = (1/2, 1/2)`, `bh = (1, 0)`) is Verwer's form,
    /// [`ROS2`].
    #[test]
    fn w_free_form_of_classical_ros2_is_verwers() {
        let g = ROS2.gamma;
        let classical = RosenbrockTableau {
            name: "ros2",
            stages: 2,
            order: 2,
            gamma: g,
            a: [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            g: [[0.0; 3], [-2.0 * g, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            b: [0.5, 0.5, 0.0, 0.0],
            bh: [1.0, 0.0, 0.0, 0.0],
        };
        let w = classical.w_free();
        let close = |x: f64, y: f64| (x - y).abs() < 1e-14 * (1.0 + y.abs());
        for i in 0..2 {
            assert!(close(w.c_time[i], ROS2.c_time[i]), "{w:?}");
            assert!(close(w.d[i], ROS2.d[i]), "{w:?}");
            assert!(close(w.m[i], ROS2.m[i]), "{w:?}");
            assert!(close(w.e[i], ROS2.e[i]), "{w:?}");
            for j in 0..i {
                assert!(close(w.a[i][j], ROS2.a[i][j]), "{w:?}");
                assert!(close(w.c[i][j], ROS2.c[i][j]), "{w:?}");
            }
        }
    }

    /// With `W = 0` and a constant `f` every classical stage is `k_i = f`:
    /// the W-free stages (`k_i = f + sum_j c_ij k_j`) must give the exact
    /// `y+ - y = h f` and a zero error estimate.
    #[test]
    fn ros34pw2_w_free_form_is_consistent() {
        let w = ROS34PW2.w_free();
        let mut k = [0.0f64; 4];
        for i in 0..4 {
            k[i] = 1.0 + (0..i).map(|j| w.c[i][j] * k[j]).sum::<f64>();
        }
        let sol: f64 = (0..4).map(|i| w.m[i] * k[i]).sum();
        let err: f64 = (0..4).map(|i| w.e[i] * k[i]).sum();
        assert!((sol - 1.0).abs() < 1e-14, "{sol}");
        assert!(err.abs() < 1e-14, "{err}");
    }
}
