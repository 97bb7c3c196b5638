//! The value checks of a parsed boom file (interface.md "boom.toml"):
//! every number finite and in its range, per-joint lists complete, and every
//! cylinder able to drive its joint (model.md section 6).

use super::schema::{BoomSpec, CylinderSpec, LinkSpec, PerJoint};
use super::{MAX_LINKS, MAX_MODES, STROKE_TOLERANCE};
use crate::{Error, Result};

/// Checks of single values; each returns the `expected ..., got ...` text of
/// a failure. `ctx` is what the message names (`link 2 "B": key ei`).
pub(super) struct Checker<'a> {
    pub(super) file: &'a str,
}

impl Checker<'_> {
    pub(super) fn fail(&self, ctx: &str, what: impl std::fmt::Display) -> Error {
        Error::input(self.file, format!("{ctx}: {what}"))
    }

    /// `v` finite.
    pub(super) fn finite(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number, got {v}")))
        }
    }

    /// `v` finite and `> 0`.
    pub(super) fn positive(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number > 0, got {v}")))
        }
    }

    /// `v` finite and `>= 0`.
    pub(super) fn non_negative(&self, ctx: &str, v: f64) -> Result<()> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(ctx, format!("expected a finite number >= 0, got {v}")))
        }
    }

    /// `r = [lo, hi]` finite with `lo < hi`.
    pub(super) fn ordered(&self, ctx: &str, r: [f64; 2]) -> Result<()> {
        for v in r {
            self.finite(ctx, v)?;
        }
        if r[0] < r[1] {
            Ok(())
        } else {
            Err(self.fail(
                ctx,
                format!(
                    "expected an ordered range [lo, hi] with lo < hi, got [{}, {}]",
                    r[0], r[1]
                ),
            ))
        }
    }

    /// A scalar or per-joint list of `n` values, each finite and `> 0`.
    pub(super) fn per_joint_positive(&self, ctx: &str, v: &PerJoint, n: usize) -> Result<()> {
        match v {
            PerJoint::Scalar(x) => self.positive(ctx, *x),
            PerJoint::List(xs) => {
                if xs.len() != n {
                    return Err(self.fail(
                        ctx,
                        format!(
                            "expected one value per link ({n}) or a single number, got {} values",
                            xs.len()
                        ),
                    ));
                }
                for (i, x) in xs.iter().enumerate() {
                    self.positive(&format!("{ctx}[{}] (joint {})", i, i + 1), *x)?;
                }
                Ok(())
            }
        }
    }
}

impl BoomSpec {
    /// Checks every value of the file (interface.md "boom.toml"): numbers
    /// finite, positive where physical, ranges ordered, one entry per link in
    /// per-joint lists, `1..=100` links, `0..=6` modes, point masses on their
    /// link, and every cylinder able to drive its joint over the joint range
    /// (model.md section 6): `y(alpha)` strictly monotonic over the range and,
    /// with `joint_limits` given, `y` at both limits inside `length_range`
    /// (within [`STROKE_TOLERANCE`]). Returns the first failure as an
    /// [`Error::Input`] naming `file`, the link (`link 2 "B"`) and the key.
    pub fn validate(&self, file: &str) -> Result<()> {
        let c = Checker { file };
        let n = self.links.len();
        if n == 0 {
            return Err(c.fail(
                "key links",
                "expected at least one link ([[links]] table), got 0",
            ));
        }
        if n > MAX_LINKS {
            return Err(c.fail(
                "key links",
                format!("expected at most {MAX_LINKS} links (the limit), got {n}"),
            ));
        }
        c.non_negative("key gravity", self.gravity)?;
        c.finite("key base[0]", self.base[0])?;
        c.finite("key base[1]", self.base[1])?;
        c.finite("key ground_y", self.ground_y)?;
        c.non_negative("key clearance", self.clearance)?;

        for (i, link) in self.links.iter().enumerate() {
            validate_link(&c, link, i)?;
        }

        let h = &self.hydraulics;
        c.non_negative("key hydraulics.tank_bar", h.tank_bar)?;
        c.positive("key hydraulics.supply_bar", h.supply_bar)?;
        if h.supply_bar <= h.tank_bar {
            return Err(c.fail(
                "key hydraulics.supply_bar",
                format!(
                    "expected supply_bar > tank_bar (= {}), got {}",
                    h.tank_bar, h.supply_bar
                ),
            ));
        }
        c.positive("key hydraulics.bulk_modulus_bar", h.bulk_modulus_bar)?;
        c.positive("key hydraulics.pump_flow_lpm", h.pump_flow_lpm)?;
        c.non_negative("key hydraulics.makeup_cracking_bar", h.makeup_cracking_bar)?;
        if let Some(r) = h.port_relief_bar {
            c.non_negative("key hydraulics.port_relief_bar", r)?;
        }

        let l = &self.limits;
        c.positive("key limits.tip_speed", l.tip_speed)?;
        c.per_joint_positive("key limits.joint_acceleration", &l.joint_acceleration, n)?;
        if let Some(js) = &l.joint_speed {
            c.per_joint_positive("key limits.joint_speed", js, n)?;
        }
        if !(l.force_margin.is_finite() && l.force_margin > 0.0 && l.force_margin <= 1.0) {
            return Err(c.fail(
                "key limits.force_margin",
                format!(
                    "expected a fraction 0 < force_margin <= 1, got {}",
                    l.force_margin
                ),
            ));
        }
        if !(l.flow_margin.is_finite() && l.flow_margin > 0.0 && l.flow_margin <= 1.0) {
            return Err(c.fail(
                "key limits.flow_margin",
                format!(
                    "expected a fraction 0 < flow_margin <= 1, got {}",
                    l.flow_margin
                ),
            ));
        }

        let p = &self.planner;
        c.non_negative("key planner.weights.motion", p.weights.motion)?;
        c.non_negative("key planner.weights.flexure", p.weights.flexure)?;
        c.non_negative("key planner.weights.smooth", p.weights.smooth)?;
        c.non_negative("key planner.weights.load", p.weights.load)?;
        c.non_negative("key planner.load_headroom", p.load_headroom)?;
        c.non_negative("key planner.joint_margin", p.joint_margin)?;
        c.positive("key planner.resample", p.resample)?;
        c.non_negative("key planner.corner_blend", p.corner_blend)?;
        c.non_negative("key planner.jog_blend", p.jog_blend)?;
        c.non_negative("key planner.path_tolerance", p.path_tolerance)?;
        if let Some(a0) = &p.alpha_start {
            if a0.len() != n {
                return Err(c.fail(
                    "key planner.alpha_start",
                    format!("expected one angle per link ({n}), got {}", a0.len()),
                ));
            }
            for (i, (&a, link)) in a0.iter().zip(&self.links).enumerate() {
                let ctx = format!("key planner.alpha_start[{i}] ({})", link.display_name(i));
                c.finite(&ctx, a)?;
                if let Some(r) = link.joint_range()
                    && (a < r[0] - STROKE_TOLERANCE || a > r[1] + STROKE_TOLERANCE)
                {
                    return Err(c.fail(
                        &ctx,
                        format!(
                            "expected an angle within the joint range [{}, {}] rad, got {a}",
                            r[0], r[1]
                        ),
                    ));
                }
            }
        }

        c.positive("key timing.duration", self.timing.duration)?;
        c.non_negative(
            "key timing.stop_ramp_periods",
            self.timing.stop_ramp_periods,
        )?;

        let s = &self.simulation;
        c.positive("key simulation.dt_output", s.dt_output)?;
        c.non_negative("key simulation.settle", s.settle)?;
        if let Some(me) = &s.model_error {
            c.positive("key simulation.model_error.ei", me.ei)?;
            c.non_negative("key simulation.model_error.tip_mass", me.tip_mass)?;
        }
        if !(s.rtol.is_finite() && s.rtol > 0.0 && s.rtol < 1.0) {
            return Err(c.fail(
                "key simulation.rtol",
                format!("expected 0 < rtol < 1, got {}", s.rtol),
            ));
        }
        if !(s.pressure_feedback.is_finite() && s.pressure_feedback >= 0.0) {
            return Err(c.fail(
                "key simulation.pressure_feedback",
                format!("expected a finite value >= 0, got {}", s.pressure_feedback),
            ));
        }
        if !(s.pressure_feedback_washout.is_finite() && s.pressure_feedback_washout >= 0.0) {
            return Err(c.fail(
                "key simulation.pressure_feedback_washout",
                format!(
                    "expected a finite value >= 0, got {}",
                    s.pressure_feedback_washout
                ),
            ));
        }
        if !(s.pressure_feedback_schedule >= 0.0 && s.pressure_feedback_schedule < 1.0) {
            return Err(c.fail(
                "key simulation.pressure_feedback_schedule",
                format!(
                    "expected 0 <= beta < 1, got {}",
                    s.pressure_feedback_schedule
                ),
            ));
        }
        if !(s.active_damping.is_finite() && s.active_damping >= 0.0) {
            return Err(c.fail(
                "key simulation.active_damping",
                format!("expected a finite value >= 0, got {}", s.active_damping),
            ));
        }

        let k = &self.check;
        for (key, v) in [
            ("key check.max_tip_error", k.max_tip_error),
            ("key check.max_rms_error", k.max_rms_error),
            ("key check.max_residual", k.max_residual),
        ] {
            if let Some(v) = v {
                c.positive(key, v)?;
            }
        }
        Ok(())
    }
}

/// The checks of one `[[links]]` table (`i` 0-based).
fn validate_link(c: &Checker<'_>, link: &LinkSpec, i: usize) -> Result<()> {
    let who = link.display_name(i);
    let key = |k: &str| format!("{who}: key {k}");
    c.positive(&key("length"), link.length)?;
    c.positive(&key("mass"), link.mass)?;
    c.positive(&key("ei"), link.ei)?;
    if link.modes > MAX_MODES {
        return Err(c.fail(
            &key("modes"),
            format!(
                "expected 0 (rigid) to {MAX_MODES} modes, got {}",
                link.modes
            ),
        ));
    }
    c.non_negative(&key("damping_ratio"), link.damping_ratio)?;
    for (j, pm) in link.point_masses.iter().enumerate() {
        let k = key(&format!("point_masses[{j}]"));
        c.non_negative(&format!("{k}.mass"), pm.mass)?;
        if !(pm.x.is_finite() && pm.x >= 0.0 && pm.x <= link.length) {
            return Err(c.fail(
                &format!("{k}.x"),
                format!(
                    "expected a position on the link, 0 <= x <= length (= {} m), got {}",
                    link.length, pm.x
                ),
            ));
        }
    }
    if let Some(lim) = link.joint_limits {
        c.ordered(&key("joint_limits"), lim)?;
    }
    if let Some(ctl) = &link.control {
        c.positive(&key("control.kp"), ctl.kp)?;
        c.non_negative(&key("control.kd"), ctl.kd)?;
    }
    if let Some(cyl) = &link.cylinder {
        validate_cylinder(c, link, cyl, &who)?;
    }
    Ok(())
}

/// The checks of one `[links.cylinder]` table, reach included.
fn validate_cylinder(
    c: &Checker<'_>,
    link: &LinkSpec,
    cyl: &CylinderSpec,
    who: &str,
) -> Result<()> {
    let key = |k: &str| format!("{who}: key cylinder.{k}");
    for (name, p) in [
        ("parent_point", cyl.parent_point),
        ("link_point", cyl.link_point),
    ] {
        c.finite(&format!("{}[0]", key(name)), p[0])?;
        c.finite(&format!("{}[1]", key(name)), p[1])?;
    }
    c.ordered(&key("length_range"), cyl.length_range)?;
    c.positive(&format!("{}[0]", key("length_range")), cyl.length_range[0])?;
    c.positive(&key("rod_mm"), cyl.rod_mm)?;
    c.positive(&key("bore_mm"), cyl.bore_mm)?;
    if cyl.rod_mm >= cyl.bore_mm {
        return Err(c.fail(
            &key("rod_mm"),
            format!(
                "expected rod_mm < bore_mm (= {} mm), got {}",
                cyl.bore_mm, cyl.rod_mm
            ),
        ));
    }
    // The chamber's hydraulic capacitance needs V > 0 even at the stroke's
    // end (model.md 6).
    c.positive(
        &format!("{}[0]", key("dead_volume_l")),
        cyl.dead_volume_l[0],
    )?;
    c.positive(
        &format!("{}[1]", key("dead_volume_l")),
        cyl.dead_volume_l[1],
    )?;
    c.positive(&key("valve_flow_lpm"), cyl.valve_flow_lpm)?;
    c.positive(&key("valve_dp_bar"), cyl.valve_dp_bar)?;
    c.positive(&key("valve_time_constant"), cyl.valve_time_constant)?;
    c.non_negative(&key("friction_viscous"), cyl.friction_viscous)?;
    c.non_negative(&key("friction_coulomb"), cyl.friction_coulomb)?;
    c.positive(
        &key("friction_smoothing_speed"),
        cyl.friction_smoothing_speed,
    )?;
    c.non_negative(&key("leakage"), cyl.leakage)?;
    c.non_negative(&key("moving_mass"), cyl.moving_mass)?;
    if let Some(v) = cyl.max_speed {
        c.positive(&key("max_speed"), v)?;
    }
    if let Some(cb) = &cyl.counterbalance {
        c.positive(&key("counterbalance.setting_bar"), cb.setting_bar)?;
        c.positive(&key("counterbalance.pilot_ratio"), cb.pilot_ratio)?;
        c.non_negative(&key("counterbalance.pilot_damping_s"), cb.pilot_damping_s)?;
        c.positive(&key("counterbalance.opening_band"), cb.opening_band)?;
    }
    check_reach(c, link, cyl, who)
}

/// Whether the cylinder drives the joint over its whole range (model.md
/// section 6): `y(alpha) = |Rot(alpha) B - A|` strictly monotonic over the
/// range (moment arm `r = dy/dalpha` of one sign, never ~0) and, with
/// `joint_limits`, `y_min - tol <= y(lo), y(hi) <= y_max + tol`.
fn check_reach(c: &Checker<'_>, link: &LinkSpec, cyl: &CylinderSpec, who: &str) -> Result<()> {
    let g = cyl.geometry();
    let [y_min, y_max] = cyl.length_range;
    match link.joint_limits {
        Some([lo, hi]) => {
            if !g.is_monotonic_on(lo, hi) {
                return Err(c.fail(
                    &format!("{who}: key cylinder"),
                    format!(
                        "cannot drive joint_limits [{lo}, {hi}] rad: expected the stroke y(alpha) \
                         to be monotonic over the range, but the moment arm changes sign or \
                         vanishes (r({lo}) = {:.4} m, r({hi}) = {:.4} m)",
                        g.moment_arm(lo),
                        g.moment_arm(hi)
                    ),
                ));
            }
            for a in [lo, hi] {
                let y = g.length(a);
                if y < y_min - STROKE_TOLERANCE || y > y_max + STROKE_TOLERANCE {
                    return Err(c.fail(
                        &format!("{who}: key cylinder.length_range"),
                        format!(
                            "cylinder cannot reach joint_limits [{lo}, {hi}] rad: expected the \
                             stroke at alpha = {a} rad (y = {y:.6} m) within length_range \
                             [{y_min}, {y_max}] m"
                        ),
                    ));
                }
            }
            Ok(())
        }
        None => match cyl.implied_joint_range() {
            Some([lo, hi]) if g.is_monotonic_on(lo, hi) => Ok(()),
            _ => Err(c.fail(
                &format!("{who}: key cylinder.length_range"),
                format!(
                    "cylinder cannot set a joint range: expected y(alpha) to pass from \
                     y_min = {y_min} m to y_max = {y_max} m on one monotonic branch \
                     (no joint_limits given)"
                ),
            )),
        },
    }
}
