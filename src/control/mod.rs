//! Decentralised joint control (model.md 7): one PD loop per joint, fed back
//! from that joint only (no decoupling, as in the seed paper), plus a
//! feed-forward from the plan ([`feedforward`]).
//!
//! # Sign convention (correction to model.md 7)
//!
//! model.md 7 defines the error `e = alpha - alpha_d` and writes the spool
//! law `u = sat(u_ff + K_p e + K_d e')`. With `u > 0` extending the cylinder
//! and a moment arm `r = dy/dalpha > 0`, a positive error would then extend
//! the cylinder and *increase* `alpha` further: positive feedback. The law
//! implemented here is the stabilising one,
//!
//! ```text
//! u = sat(u_ff - sgn(r) (K_p e + K_d e'))
//! ```
//!
//! where `sgn(r)` maps the joint direction to the stroke direction (a joint
//! whose cylinder shortens as the angle grows, `r < 0`, needs the opposite
//! spool). The seed actuator's force law has the same issue and is handled the
//! same way ([`seed::force`]).
//!
//! The whole law a simulation applies lives here: the gains
//! ([`Controller::for_run`]), the spool law with its gain schedule, pressure
//! feedback and feed-forward ([`spool`], [`feedforward`]), the active damping
//! from the pressures ([`damping`]) and the seed force
//! law with its gain derivation ([`seed`]).

pub mod chamber;
pub mod damping;
pub mod deflection;
pub mod feedforward;
pub mod gains;
pub mod seed;
pub mod spool;

use crate::config::{ActuatorKind, BoomSpec, LinkSpec};
use crate::geometry::CylinderGeometry;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::sat_spool;
use crate::model::Model;
use crate::{Error, Result};

/// `+1`, `-1`, or `0` for `x = 0` or NaN.
#[inline]
pub(crate) fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Spool command of one joint (dimensionless, in `[-1, 1]`), model.md 7 with
/// the sign correction of the module docs:
///
/// `u = sat(u_ff - sgn(r) (K_p e + K_d e'))`
///
/// - `kp` (1/rad), `kd` (s/rad): gains;
/// - `e = alpha - alpha_d` (rad), `edot = alpha' - alpha_d'` (rad/s): joint
///   errors (relative joint angle, model.md 1);
/// - `r` (m): moment arm `dy/dalpha` at the current angle (only its sign is
///   used; `r = 0` switches the feedback off);
/// - `u_ff`: feed-forward spool ([`feedforward`]).
#[inline]
pub fn spool_command(kp: f64, kd: f64, e: f64, edot: f64, r: f64, u_ff: f64) -> f64 {
    sat_spool(u_ff - sign(r) * (kp * e + kd * edot))
}

/// Joint `l`'s gains from its `[links.control]` table, if it has one.
fn file_gains(l: &LinkSpec) -> Option<JointGains> {
    l.control.map(|c| JointGains { kp: c.kp, kd: c.kd })
}

/// The boom file's actuation, built once from it and handed to the
/// simulation and the controller (model.md 6, 7): per joint, base to tip,
/// its cylinder (pin geometry and hydraulic parameters), its joint range
/// and the gains of its `[links.control]`, with the actuator those gains are
/// tuned for.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuators {
    /// Each joint's cylinder ([`crate::hydraulics::cylinders`]; `None`
    /// without one).
    pub cylinders: Vec<Option<JointCylinder>>,
    /// rad, each joint's range (`None` without one): the gain schedule's
    /// reference arm is taken at its middle ([`spool::reference_arm`]).
    pub joint_ranges: Vec<Option<[f64; 2]>>,
    /// Each joint's `[links.control]` gains (`None` without the table).
    pub gains: Vec<Option<JointGains>>,
    /// The file's `[simulation] actuator`: what [`Self::gains`] are meant for.
    pub tuned_for: ActuatorKind,
}

impl Actuators {
    /// From a validated boom file.
    ///
    /// # Errors
    /// [`Error::Input`] from [`crate::hydraulics::cylinders`] for an invalid
    /// cylinder.
    pub fn from_spec(spec: &BoomSpec) -> Result<Self> {
        Ok(Self {
            cylinders: crate::hydraulics::cylinders(spec)?,
            joint_ranges: spec.links.iter().map(|l| l.joint_range()).collect(),
            gains: spec.links.iter().map(file_gains).collect(),
            tuned_for: spec.simulation.actuator,
        })
    }

    /// Each joint's cylinder pin geometry (`None` without a cylinder).
    pub fn geometry(&self) -> Vec<Option<CylinderGeometry>> {
        self.cylinders
            .iter()
            .map(|c| c.as_ref().map(|c| c.geometry))
            .collect()
    }
}

/// PD gains of one joint. Units depend on the actuator: hydraulic `kp` in
/// 1/rad (spool per rad), `kd` in s/rad; seed `kp` in N/rad, `kd` in N s/rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointGains {
    /// Proportional gain.
    pub kp: f64,
    /// Derivative gain.
    pub kd: f64,
}

/// The decentralised controller: per-joint gains and the spool limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    /// Actuator model the gains are meant for.
    pub actuator: ActuatorKind,
    /// One entry per joint, base to tip.
    pub gains: Vec<JointGains>,
    /// Spool saturation `|u| <= spool_limit`, in `(0, 1]` (hydraulic only).
    pub spool_limit: f64,
}

impl Controller {
    /// Hydraulic gains (1/rad, s/rad) of interface.md's example boom, the
    /// placeholder [`Self::from_spec`] fills in for a joint without
    /// `[links.control]`; a run replaces it with derived gains
    /// ([`Self::for_run`], [`gains`]).
    /// 1 % of spool per 1.25 mrad of error; with a 120 L/min valve on a
    /// 220 mm bore this is a position loop of roughly 1-2 rad/s bandwidth,
    /// well below the first boom modes.
    pub const DEFAULT_HYDRAULIC: JointGains = JointGains { kp: 8.0, kd: 0.5 };
    /// Default seed gains (N/rad, N s/rad): the paper's `k_p = 76`,
    /// `k_d = 45` (given there without units) read as kN/rad and kN s/rad.
    pub const DEFAULT_SEED: JointGains = JointGains {
        kp: 76.0e3,
        kd: 45.0e3,
    };
    /// Default spool limit: the full stroke of the valve.
    pub const DEFAULT_SPOOL_LIMIT: f64 = 1.0;

    /// Gains from each link's `[links.control]`, the defaults above where a
    /// link has none, for the given actuator model; then [`Self::validate`].
    ///
    /// # Errors
    /// [`Error::Input`] naming the link and key of a bad gain.
    pub fn from_spec(boom: &BoomSpec, actuator: ActuatorKind) -> Result<Self> {
        let file: Vec<Option<JointGains>> = boom.links.iter().map(file_gains).collect();
        Self::from_file_gains(&file, actuator, |i| match boom.links.get(i) {
            Some(l) => l.display_name(i),
            None => LinkSpec::placeholder().display_name(i),
        })
    }

    /// [`Self::from_spec`] from the file's gains `file[i]` (joint `i`'s
    /// `[links.control]`), naming joint `i` in messages as `name(i)`.
    fn from_file_gains(
        file: &[Option<JointGains>],
        actuator: ActuatorKind,
        name: impl Fn(usize) -> String,
    ) -> Result<Self> {
        let default = match actuator {
            ActuatorKind::Hydraulic => Self::DEFAULT_HYDRAULIC,
            ActuatorKind::Seed => Self::DEFAULT_SEED,
        };
        let gains = file.iter().map(|g| g.unwrap_or(default)).collect();
        let c = Self {
            actuator,
            gains,
            spool_limit: Self::DEFAULT_SPOOL_LIMIT,
        };
        c.validate_named(name)?;
        Ok(c)
    }

    /// The controller a simulation with `actuator` applies to `model`, driven
    /// by `act`, along the plan poses `poses` (rad, [`seed::pose_indices`] of
    /// the plan); `geometry[i]` is joint `i`'s cylinder (`None` without one).
    ///
    /// The boom file's gains ([`Actuators::gains`]) are meant for the file's
    /// `[simulation] actuator` ([`Actuators::tuned_for`]). Where they are
    /// missing or meant for the other actuator they are derived from the
    /// boom along the plan:
    /// - `hydraulic`: a joint without `[links.control]`, or every joint of a
    ///   file tuned for `seed` (seed force gains as spool gains would
    ///   saturate the valve), gets [`gains::derived`]: the position loop at
    ///   [`gains::CROSSOVER_RATIO`] of the least first frequency along the
    ///   plan;
    /// - `seed`: every joint of a file tuned for `hydraulic` (spool gains as
    ///   force gains would hold nothing) gets [`seed::gains_along_plan`]; a
    ///   joint without `[links.control]` in a file tuned for `seed` keeps
    ///   [`Self::DEFAULT_SEED`].
    ///
    /// `least_w1` gives the least first frequency along the plan (rad/s,
    /// [`gains::least_first_frequency`] over `poses`); it is called only
    /// where gains are derived for `hydraulic`, so a caller that needs the
    /// frequency as well can find it once.
    ///
    /// # Errors
    /// [`Error::Input`] for a bad gain; the static equilibrium's errors.
    pub fn for_run(
        model: &Model,
        act: &Actuators,
        actuator: ActuatorKind,
        poses: &[&[f64]],
        geometry: &[Option<CylinderGeometry>],
        least_w1: impl FnOnce() -> Result<f64>,
    ) -> Result<Self> {
        let mut ctrl = Self::from_file_gains(&act.gains, actuator, |i| {
            if i < model.n {
                model.link_name(i).to_string()
            } else {
                LinkSpec::placeholder().display_name(i)
            }
        })?;
        let tuned_for = act.tuned_for;
        if actuator == ActuatorKind::Hydraulic {
            let derive: Vec<bool> = act
                .gains
                .iter()
                .map(|g| tuned_for == ActuatorKind::Seed || g.is_none())
                .collect();
            if derive.iter().any(|&d| d) && !poses.is_empty() {
                let g = gains::derived(act, least_w1()?);
                for (i, d) in derive.iter().enumerate() {
                    if *d {
                        ctrl.gains[i] = g[i];
                    }
                }
            }
        }
        if actuator == ActuatorKind::Seed && tuned_for != ActuatorKind::Seed {
            ctrl.gains = seed::gains_along_plan(model, poses, geometry)?;
        }
        Ok(ctrl)
    }

    /// Gains of joint `joint`; zero gains for an index without any.
    #[inline]
    pub fn gains_of(&self, joint: usize) -> JointGains {
        self.gains
            .get(joint)
            .copied()
            .unwrap_or(JointGains { kp: 0.0, kd: 0.0 })
    }

    /// Check every gain is finite and `>= 0`, and `0 < spool_limit <= 1`.
    ///
    /// # Errors
    /// [`Error::Input`] naming the joint and key.
    pub fn validate(&self) -> Result<()> {
        self.validate_named(|i| LinkSpec::placeholder().display_name(i))
    }

    fn validate_named(&self, label: impl Fn(usize) -> String) -> Result<()> {
        for (i, g) in self.gains.iter().enumerate() {
            for (key, v) in [("kp", g.kp), ("kd", g.kd)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::input(
                        "boom.toml",
                        format!(
                            "{}: control key `{key}` must be finite and >= 0 (got {v})",
                            label(i)
                        ),
                    ));
                }
            }
        }
        if !(self.spool_limit > 0.0 && self.spool_limit <= 1.0) {
            return Err(Error::input(
                "boom.toml",
                format!("spool limit must be in (0, 1] (got {})", self.spool_limit),
            ));
        }
        Ok(())
    }

    /// Spool command of joint `joint` (0-based): [`spool_command`] with that
    /// joint's gains, then limited to `[-spool_limit, spool_limit]`. A joint
    /// index without gains gives the bare feed-forward.
    #[inline]
    pub fn spool(&self, joint: usize, e: f64, edot: f64, r: f64, u_ff: f64) -> f64 {
        let u = match self.gains.get(joint) {
            Some(g) => spool_command(g.kp, g.kd, e, edot, r, u_ff),
            None => sat_spool(u_ff),
        };
        let l = self.spool_limit;
        if u > l {
            l
        } else if u < -l {
            -l
        } else {
            u
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::CylinderGeometry;

    /// For either sign of the moment arm, a positive angle error gives a
    /// spool whose stroke motion reduces the error: the stroke rate it
    /// causes, `y' ~ u`, maps to `alpha' = y' / r < 0`.
    #[test]
    fn spool_reduces_error_for_both_arm_signs() {
        for r in [0.45, -0.45] {
            for (e, ed) in [(0.01, 0.0), (0.0, 0.02), (0.02, 0.01)] {
                let u = spool_command(8.0, 0.5, e, ed, r, 0.0);
                let alpha_rate = u / r; // sign of the joint motion the spool causes
                assert!(alpha_rate < 0.0, "r {r}, e {e}, u {u}");
                let u = spool_command(8.0, 0.5, -e, -ed, r, 0.0);
                assert!(u / r > 0.0);
            }
        }
        // Magnitude: 8 * 0.01 + 0.5 * 0.02 = 0.09.
        assert!((spool_command(8.0, 0.5, 0.01, 0.02, 0.3, 0.1) - (0.1 - 0.09)).abs() < 1e-15);
        assert!((spool_command(8.0, 0.5, 0.01, 0.02, -0.3, 0.1) - (0.1 + 0.09)).abs() < 1e-15);
        // Saturation and singular arm.
        assert_eq!(spool_command(8.0, 0.5, -1.0, 0.0, 0.3, 0.0), 1.0);
        assert_eq!(spool_command(8.0, 0.5, 1.0, 0.0, 0.0, 0.2), 0.2);
    }

    /// With real geometry: a small angle error closed by the commanded
    /// stroke direction (y' = u * const) through y(alpha).
    #[test]
    fn spool_sign_with_geometry() {
        // Cylinder below the joint pushing up (r > 0), and the mirrored
        // mounting in which extending lowers the link (r < 0).
        let up = CylinderGeometry {
            a: [0.6, -1.2],
            b: [2.6, -0.35],
            y_min: 2.2,
            y_max: 4.1,
        };
        let down = CylinderGeometry {
            a: [0.6, 1.2],
            b: [2.6, 0.35],
            y_min: 2.2,
            y_max: 4.1,
        };
        for g in [up, down] {
            let alpha_d = 0.3;
            let mut alpha = alpha_d + 0.02;
            let r = g.moment_arm(alpha);
            let u = spool_command(8.0, 0.0, alpha - alpha_d, 0.0, r, 0.0);
            // Move the stroke a little in the commanded direction.
            let y = g.length(alpha) + 1e-4 * u.signum();
            alpha = g.angle_for_length(y, alpha - 0.1, alpha + 0.1).unwrap();
            assert!((alpha - alpha_d).abs() < 0.02, "r {r}");
        }
        assert!(up.moment_arm(0.3) > 0.0 && down.moment_arm(0.3) < 0.0);
    }

    #[test]
    fn controller_defaults_and_validation() {
        let toml = r#"
            [[links]]
            name = "A"
            length = 9.8
            mass = 2600.0
            ei = 1.5e8
            [links.control]
            kp = 4.0
            kd = 0.2
            [[links]]
            length = 8.0
            mass = 1500.0
            ei = 8e7
        "#;
        let boom: BoomSpec = toml::from_str(toml).unwrap();
        let c = Controller::from_spec(&boom, ActuatorKind::Hydraulic).unwrap();
        assert_eq!(c.gains[0], JointGains { kp: 4.0, kd: 0.2 });
        assert_eq!(c.gains[1], Controller::DEFAULT_HYDRAULIC);
        let s = Controller::from_spec(&boom, ActuatorKind::Seed).unwrap();
        assert_eq!(s.gains[1], Controller::DEFAULT_SEED);

        let mut bad = c.clone();
        bad.gains[0].kd = -1.0;
        let e = bad.validate().unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("kd") && e.to_string().contains("link 1"));
        let mut bad = c.clone();
        bad.spool_limit = 1.5;
        assert!(bad.validate().is_err());

        let mut bad_boom = boom.clone();
        bad_boom.links[0].control.as_mut().unwrap().kp = f64::NAN;
        let e = Controller::from_spec(&bad_boom, ActuatorKind::Hydraulic).unwrap_err();
        assert!(e.to_string().contains("link 1 \"A\""), "{e}");

        // Spool limit applies after the PD law.
        let mut lim = c.clone();
        lim.spool_limit = 0.5;
        assert_eq!(lim.spool(0, -1.0, 0.0, 0.4, 0.0), 0.5);
        assert_eq!(lim.spool(7, 0.0, 0.0, 0.4, 0.9), 0.5);
        // Seed force with the controller's gains opposes the error.
        let x = seed::SeedInputs {
            e: 0.01,
            edot: 0.0,
            r: -0.4,
            stroke_rate: 0.0,
            f_ff: 1e5,
        };
        let f = seed::force(s.gains_of(1), 0.0, &x);
        assert!((f - (1e5 + 760.0)).abs() < 1e-9);
    }
}
