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

/// ROS2 (Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20, 1999)
/// in the form its authors give, which needs no product with `W`:
///
/// ```text
/// (I - g h J) k1 = f(t, y) + g h f_t
/// (I - g h J) k2 = f(t + h, y + a21 h k1) + c21 k1 - g h f_t
/// y+ = y + h (m1 k1 + m2 k2),   err = h (e1 k1 + e2 k2)   (against y + h k1)
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ros2Tableau {
    /// `g = 1 + 1/sqrt(2)`.
    pub gamma: f64,
    /// Stage point of `k2`: `a21 = 1`.
    pub a21: f64,
    /// `c21 = -2`.
    pub c21: f64,
    /// Solution weights `(3/2, 1/2)`.
    pub m: [f64; 2],
    /// Error weights `(1/2, 1/2)`: the difference from the first-order
    /// `y + h k1`.
    pub e: [f64; 2],
}

/// The ROS2 coefficients.
pub const ROS2: Ros2Tableau = Ros2Tableau {
    gamma: 1.0 + std::f64::consts::FRAC_1_SQRT_2,
    a21: 1.0,
    c21: -2.0,
    m: [1.5, 0.5],
    e: [0.5, 0.5],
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
}
