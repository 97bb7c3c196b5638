//! Cylinder kinematics (model.md section 6): the pin geometry of a
//! cylinder across a joint, pure plane geometry. It sits at the bottom with
//! [`crate::config`], which validates a boom file's cylinders with it, and
//! [`crate::units`]; the model and everything above build on it.
//!
//! Cylinder `i` acts across joint `i` between `A` (fixed in the parent frame:
//! origin at the joint, axes along the parent's tip tangent, inertial axes for
//! joint 1) and `B` (fixed in link `i`'s base frame). All lengths in m, angles
//! in rad (the relative joint angle `alpha_i`).

/// Pin geometry of one cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderGeometry {
    /// m, point A in the parent frame.
    pub a: [f64; 2],
    /// m, point B in the link frame.
    pub b: [f64; 2],
    /// m, shortest pin-to-pin length.
    pub y_min: f64,
    /// m, longest pin-to-pin length.
    pub y_max: f64,
}

impl CylinderGeometry {
    /// `Rot(alpha) B - A`, the cylinder axis vector in the parent frame.
    fn axis(&self, alpha: f64) -> [f64; 2] {
        let (s, c) = alpha.sin_cos();
        [
            c * self.b[0] - s * self.b[1] - self.a[0],
            s * self.b[0] + c * self.b[1] - self.a[1],
        ]
    }

    /// Pin-to-pin length `y(alpha) = |Rot(alpha) B - A|` (m).
    pub fn length(&self, alpha: f64) -> f64 {
        let d = self.axis(alpha);
        d[0].hypot(d[1])
    }

    /// Moment arm `r(alpha) = dy/dalpha = (A x Rot(alpha) B) / y` (m), the
    /// 2-D cross product; `tau = r F` by virtual work.
    pub fn moment_arm(&self, alpha: f64) -> f64 {
        let (s, c) = alpha.sin_cos();
        let rb = [c * self.b[0] - s * self.b[1], s * self.b[0] + c * self.b[1]];
        let cross = self.a[0] * rb[1] - self.a[1] * rb[0];
        cross / self.length(alpha)
    }

    /// [`Self::length`] and [`Self::moment_arm`] together, `(y, r)`, from one
    /// sine and cosine (the same values as the two calls).
    pub fn length_and_arm(&self, alpha: f64) -> (f64, f64) {
        let (s, c) = alpha.sin_cos();
        let rb = [c * self.b[0] - s * self.b[1], s * self.b[0] + c * self.b[1]];
        let y = (rb[0] - self.a[0]).hypot(rb[1] - self.a[1]);
        let cross = self.a[0] * rb[1] - self.a[1] * rb[0];
        (y, cross / y)
    }

    /// `dr/dalpha` by central difference of the closed-form arm (1/m * m^2);
    /// used for the stroke acceleration `y'' = r alpha'' + r' alpha'^2`.
    pub fn moment_arm_derivative(&self, alpha: f64) -> f64 {
        let h = 1e-6;
        (self.moment_arm(alpha + h) - self.moment_arm(alpha - h)) / (2.0 * h)
    }

    /// Joint angle for a pin-to-pin length `y`, on the branch where `y` is
    /// monotonic around `guess` (Newton with bisection safeguard inside
    /// `[lo, hi]`). `None` when `y` is not reached in `[lo, hi]`.
    pub fn angle_for_length(&self, y: f64, lo: f64, hi: f64) -> Option<f64> {
        let f = |a: f64| self.length(a) - y;
        let (mut a, mut b) = (lo, hi);
        let (fa, fb) = (f(a), f(b));
        if fa * fb > 0.0 {
            return None;
        }
        let increasing = fb > fa;
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            let fm = f(m);
            if fm == 0.0 || (b - a) < 1e-14 {
                return Some(m);
            }
            if (fm > 0.0) == increasing {
                b = m;
            } else {
                a = m;
            }
        }
        Some(0.5 * (a + b))
    }

    /// Joint range implied by the stroke range, searched on the monotonic
    /// branch of `y(alpha)` that contains `alpha_ref`: the angles where
    /// `y = y_min` and `y = y_max`, ordered; where the branch ends before a
    /// stroke limit is reached, the branch end (the limit cannot bind).
    /// `None` when the moment arm vanishes at `alpha_ref`.
    pub fn joint_range(&self, alpha_ref: f64) -> Option<[f64; 2]> {
        // Walk outward from alpha_ref while y stays monotonic.
        let step = 1e-3;
        let dir = self.moment_arm(alpha_ref).signum();
        if dir == 0.0 {
            return None;
        }
        let find = |target: f64| -> Option<f64> {
            // direction in alpha that moves y towards target
            let sgn = if target > self.length(alpha_ref) {
                dir
            } else {
                -dir
            };
            let mut a = alpha_ref;
            for _ in 0..((2.0 * std::f64::consts::PI / step) as usize) {
                let an = a + sgn * step;
                let (y0, y1) = (self.length(a), self.length(an));
                if (y0 - target) * (y1 - target) <= 0.0 {
                    return self.angle_for_length(target, a.min(an), a.max(an));
                }
                if (y1 - y0) * sgn * dir <= 0.0 {
                    // the monotonic branch ends before the stroke limit: the
                    // limit cannot bind, the branch end bounds the joint
                    return Some(a);
                }
                a = an;
            }
            None
        };
        let a1 = find(self.y_min)?;
        let a2 = find(self.y_max)?;
        Some([a1.min(a2), a1.max(a2)])
    }

    /// True when `y(alpha)` is strictly monotonic on `[lo, hi]` (sampled at
    /// 1 mrad and checked through the moment arm's sign).
    pub fn is_monotonic_on(&self, lo: f64, hi: f64) -> bool {
        let n = (((hi - lo) / 1e-3).ceil() as usize).max(2);
        let s0 = self.moment_arm(lo).signum();
        if s0 == 0.0 {
            return false;
        }
        (0..=n).all(|k| {
            let a = lo + (hi - lo) * k as f64 / n as f64;
            let r = self.moment_arm(a);
            r.signum() == s0 && r.abs() > 1e-6
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geo() -> CylinderGeometry {
        CylinderGeometry {
            a: [0.6, -1.2],
            b: [2.6, -0.35],
            y_min: 2.2,
            y_max: 3.7,
        }
    }

    /// The combined evaluation gives the separate calls' values exactly
    /// (the simulation's outputs do not depend on which one it uses).
    #[test]
    fn length_and_arm_is_length_and_moment_arm() {
        let g = geo();
        for k in -40..=40 {
            let alpha = 0.05 * f64::from(k) + 0.013;
            let (y, r) = g.length_and_arm(alpha);
            assert_eq!(y.to_bits(), g.length(alpha).to_bits(), "y at {alpha}");
            assert_eq!(r.to_bits(), g.moment_arm(alpha).to_bits(), "r at {alpha}");
        }
    }

    #[test]
    fn moment_arm_is_derivative_of_length() {
        let g = geo();
        for k in 0..20 {
            let a = -0.5 + 0.1 * k as f64;
            let h = 1e-6;
            let fd = (g.length(a + h) - g.length(a - h)) / (2.0 * h);
            assert!((fd - g.moment_arm(a)).abs() < 1e-8, "alpha {a}");
        }
    }

    #[test]
    fn angle_for_length_inverts_length() {
        let g = geo();
        let r = g.joint_range(0.5).expect("range");
        for k in 0..=10 {
            let a = r[0] + (r[1] - r[0]) * k as f64 / 10.0;
            let y = g.length(a);
            let back = g.angle_for_length(y, r[0], r[1]).unwrap();
            assert!((back - a).abs() < 1e-10);
        }
        assert!((g.length(r[0]) - 2.2).abs() < 1e-9 || (g.length(r[0]) - 3.7).abs() < 1e-9);
        assert!(g.is_monotonic_on(r[0], r[1]));
    }
}
