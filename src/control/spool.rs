//! The applied spool law of the hydraulic actuator (model.md 7):
//!
//! ```text
//! u_i = sat(u_ff,i - sgn(r_i) (|r_i| / r_ref,i) (K_p,i e_i + K_d,i e_i')
//!           - K_F (d_i - d_lp,i) / F_ext,i)
//! d_i = F_p,i - F_plan,i,   d_lp,i' = w_wo (d_i - d_lp,i)
//! ```
//!
//! with the feed-forward `u_ff,i` metering the stroke rate
//! `y_d,i' + y_c,i'`, `y_c' = <F_plan'> / k_oil(y_d)` (the oil column's
//! compression, below).
//!
//! - gain schedule `|r| / r_ref`: the spool drives the stroke, `y' ~ u`, so
//!   the joint loop gain is `K_p / |r|`; scaling the joint errors by
//!   `|r| / r_ref` keeps the position-loop bandwidth of the file's gains
//!   (tuned at `r_ref`, the arm at the middle of the joint range) at every
//!   pose, where near a folded limit (small `r`) it would otherwise rise past
//!   the oil-column resonance;
//! - load-pressure feedback `K_F` (dimensionless, `[simulation]
//!   pressure_feedback`, default [`crate::config::defaults::PRESSURE_FEEDBACK`]
//!   and why): the pressure force `F_p = A_A p_A - A_B p_B` (N)
//!   against the plan's, `F_plan = F_ff + c_v y_d' + F_c tanh(y_d'/v_s)` (the
//!   planned load plus the friction at the planned stroke rate, what the
//!   feed-forward meters for), normalised by the extending force available
//!   `F_ext = p_S A_A - p_T A_B`. It plays the part of the zero-lap valve's
//!   missing flow-pressure coefficient at null (active damping of the oil
//!   columns);
//! - schedule of the pressure feedback (`[simulation]
//!   pressure_feedback_schedule = beta`, default
//!   [`crate::config::defaults::PRESSURE_FEEDBACK_SCHEDULE`]): `K_F` lowered
//!   to [`scheduled_pressure_feedback`] where the held pose's holding force
//!   has an adverse stroke stiffness `k_F < 0`
//!   ([`holding_stroke_stiffness`]; from the statics at the plan's samples,
//!   linear in time between them as the planned force). On the linearised
//!   held joint (stroke error `x`, force deviation `f`, moving mass `m`,
//!   oil-column stiffness `k_oil`, `y' = c u`, `a = K_p / r_ref`, `b = K_F /
//!   F_ext`): `m x''' + c b k_oil m x'' + (k_oil + k_F) x' + c k_oil (a + b
//!   k_F) x = 0`, stable (Routh) for `a + b k_F > 0` (the held pose's
//!   static margin, which an adverse `k_F` takes away) and `b k_oil > a`
//!   (the oil column's damping: `K_F = 0` is unstable). `beta = 0.5` keeps
//!   half the position gain's static stiffness (the held pose's slowest
//!   closed-loop pole at no less than half its nominal rate) while
//!   lowering `K_F` no more than that asks, so the oil column keeps as much
//!   damping as the pose allows (both conditions hold while `|k_F| < beta
//!   k_oil`);
//! - washout of the pressure feedback (`[simulation]
//!   pressure_feedback_washout = N`, default
//!   [`crate::config::defaults::PRESSURE_FEEDBACK_WASHOUT`]): only the
//!   deviation's dynamic part `d - d_lp` is fed back, `d_lp` its first-order
//!   low-pass with the corner `w_wo = w_1 / N` (rad/s; `w_1` the least first
//!   frequency along the plan with the oil-column joints, model.md 5c), one
//!   filter state per hydraulic joint (kept in Pa, `d_lp / A_A`,
//!   [`washout_rate`]). The feedback is then the high-pass `K_F s / (s +
//!   w_wo)` of the deviation: at the first mode gain `N / sqrt(1 + N^2)`
//!   (0.95 at `N = 3`) and `atan(1 / N)` of lead (18 deg), at the oil
//!   column's higher frequencies the static law's; below `w_wo` nothing. The
//!   static law's stroke stiffness `K_F (dF/dy) / F_ext` (the holding force
//!   changes with the stroke as gravity's torque over a moment arm that
//!   shrinks towards a folded limit, `1 / r^2`) can outweigh the position
//!   gain's `K_p / r_ref` there and walk a held joint off its pose; washed
//!   out, the held pose's static stiffness is the position loop's alone.
//!   `N = 0` (the default): no filter state, `d_lp = 0`, the static law.
//!   Off by default: measured on the linearised closed loop at a held pose
//!   the static law walks off (docs/decisions.md), every corner below the
//!   first frequency turned the slow divergence into a growing slow pair
//!   (the pressure feedback's compliance against the boom's inertia under
//!   the position loop, [`super::damping`]'s limit), and the problems
//!   tracked worse;
//! - active damping `u_ad` ([`super::damping`], `[simulation]
//!   active_damping`, off by default): the band-passed load pressure, added
//!   inside the saturation beside the pressure feedback;
//! - feed-forward `u_ff` ([`super::feedforward`]): `static`, the nominal-flow
//!   ratio of the planned stroke rate; `dynamic`, the opening that meters the
//!   planned flow at the planned load, taken one spool time constant `T_v`
//!   ahead (the spool follows its command with that lag);
//! - compression feed-forward (`[simulation] compression_feedforward`,
//!   default on): the oil column (stiffness `k_oil = beta (A_A^2 / V_A +
//!   A_B^2 / V_B)`, model.md 5c) shortens by `dF / k_oil` when the load
//!   grows by `dF`; a feed-forward that passes only `A y_d'` leaves the rod
//!   behind by that much at every change of the planned load, and the
//!   position loop gives it back only at its crossover `w_c` (seconds):
//!   where the law stops decelerating, the planned force falls to the
//!   holding force, the stroke springs out of place and the tip creeps
//!   through the settle window. The feed-forward therefore meters `y_d' +
//!   y_c'` with `y_c' = <F_plan'> / k_oil(y_d)`, `<F_plan'>` the planned
//!   force's rate averaged over [`COMPRESSION_WINDOW`] of the least first
//!   period along the plan (the elastic boom takes a load step up in about
//!   that time, so the plan's quasi-static steps are not metered faster
//!   than the boom's force can follow them).

use super::Controller;
use super::feedforward::{load_feedforward, velocity_feedforward};
use crate::config::Feedforward;
use crate::geometry::CylinderGeometry;
use crate::hydraulics::JointCylinder;
use crate::hydraulics::actuator::{HydraulicParams, available_force, friction_force};

/// Per-joint constants of the spool law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpoolJoint {
    /// m, reference arm `r_ref` of the gain schedule: `|r|` at the middle of
    /// the joint range (floored at 1 mm).
    pub r_ref: f64,
    /// N, extending force available `F_ext = p_S A_A - p_T A_B`.
    pub f_ext: f64,
}

impl SpoolJoint {
    /// From the link's joint range `joint_range` (model.md 6: `r_ref =
    /// |r(mid range)|`, at 0 when the link has no range) and its cylinder.
    pub fn new(joint_range: Option<[f64; 2]>, cyl: &JointCylinder) -> Self {
        Self {
            r_ref: reference_arm(joint_range, &cyl.geometry),
            f_ext: available_force(&cyl.params).0,
        }
    }
}

/// m, reference arm `r_ref` of a joint's gain schedule: `|r|` of its
/// cylinder `geometry` at the middle of the joint range `joint_range` (rad;
/// at 0 when the link has no range), floored at 1 mm.
pub fn reference_arm(joint_range: Option<[f64; 2]>, geometry: &CylinderGeometry) -> f64 {
    let mid = joint_range.map(|r| 0.5 * (r[0] + r[1])).unwrap_or(0.0);
    geometry.moment_arm(mid).abs().max(1e-3)
}

/// What the spool law of one joint reads at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpoolInputs {
    /// rad, joint error `e = alpha - alpha_d`.
    pub e: f64,
    /// rad/s, `e' = alpha' - alpha_d'`.
    pub edot: f64,
    /// m, moment arm `r(alpha)` at the actual angle.
    pub r: f64,
    /// N, pressure force `F_p = A_A p_A - A_B p_B` of the cylinder's state.
    pub pressure_force: f64,
    /// N, planned cylinder force `F_ff` (holding or inverse dynamics).
    pub planned_force: f64,
    /// m/s, planned stroke rate `y_d' = r(alpha_d) alpha_d'`.
    pub planned_stroke_rate: f64,
    /// m/s, planned stroke rate one spool time constant ahead (used by the
    /// `dynamic` feed-forward only).
    pub lead_stroke_rate: f64,
    /// N, the washout's low-passed deviation `d_lp` (module docs; 0
    /// without the washout: the whole deviation is fed back).
    pub pressure_trend: f64,
    /// Spool `u_ad` of the active damping term ([`super::damping::spool`]; 0
    /// when it is off).
    pub damping: f64,
    /// m/s, the compression feed-forward's stroke rate `y_c' = <F_plan'> /
    /// k_oil(y_d)` at the instant the feed-forward reads (one `T_v` ahead
    /// for `dynamic`); 0 without it (module docs).
    pub compression_rate: f64,
    /// The planned chamber state's opening one `T_v` ahead
    /// ([`super::chamber`]), read by the `dynamic` feed-forward in place of
    /// the steady metering of the lead and compression rates; `None`
    /// without it.
    pub metered: Option<f64>,
}

/// Window of the compression feed-forward's force-rate average as a
/// fraction of the least first period along the plan (module docs): a
/// quarter period, about the time the elastic boom's load takes to follow
/// a step; metered at the plan's own rate, the quasi-static force's steps
/// are followed faster than the boom's force can (docs/decisions.md).
pub const COMPRESSION_WINDOW: f64 = 0.25;

/// The spool law of every hydraulic joint of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SpoolLaw {
    /// Feed-forward kind.
    pub feedforward: Feedforward,
    /// Load-pressure feedback gain `K_F` (dimensionless).
    pub pressure_feedback: f64,
}

impl SpoolLaw {
    /// True when [`SpoolInputs::lead_stroke_rate`] is read.
    pub fn needs_lead(&self) -> bool {
        self.feedforward == Feedforward::Dynamic
    }

    /// Spool command of joint `joint` (in `[-spool_limit, spool_limit]`) with
    /// the gains of `ctrl`, the cylinder parameters `p` and the joint's
    /// constants `j`: the law of the module docs.
    #[inline]
    pub fn command(
        &self,
        ctrl: &Controller,
        joint: usize,
        p: &HydraulicParams,
        j: &SpoolJoint,
        x: &SpoolInputs,
    ) -> f64 {
        self.command_with_feedback(ctrl, joint, p, j, x, self.pressure_feedback)
    }

    /// [`SpoolLaw::command`] with the load-pressure feedback gain `k_feedback`
    /// in place of [`SpoolLaw::pressure_feedback`] (the scheduled gain,
    /// [`scheduled_pressure_feedback`]).
    #[inline]
    pub fn command_with_feedback(
        &self,
        ctrl: &Controller,
        joint: usize,
        p: &HydraulicParams,
        j: &SpoolJoint,
        x: &SpoolInputs,
        k_feedback: f64,
    ) -> f64 {
        let u_ff = match self.feedforward {
            Feedforward::Static => {
                velocity_feedforward(p, x.planned_stroke_rate + x.compression_rate)
            }
            Feedforward::Dynamic => x.metered.unwrap_or_else(|| {
                load_feedforward(p, x.planned_force, x.lead_stroke_rate + x.compression_rate)
            }),
        };
        let sched = x.r.abs() / j.r_ref;
        let f_p_plan = x.planned_force + friction_force(p, x.planned_stroke_rate);
        let u_pf = -k_feedback * (x.pressure_force - f_p_plan - x.pressure_trend) / j.f_ext;
        ctrl.spool(
            joint,
            x.e * sched,
            x.edot * sched,
            x.r,
            u_ff + u_pf + x.damping,
        )
    }
}

/// N/m, the holding force's stroke stiffness `k_F = dF_hold/dy` of a joint
/// held at a pose, `F_hold = tau_s / r` (`tau_s` N m the holding torque,
/// `r = dy/dalpha` m the moment arm): with `dtau` = `dtau_s,i/dalpha_i` (N
/// m/rad, the other joints held, the links' static deflection following,
/// [`crate::model::statics`]) and `dr` = `dr/dalpha` (m/rad),
///
/// `k_F = (dF_hold/dalpha) / r = (dtau / r - tau dr / r^2) / r`.
///
/// Negative is adverse for the load-pressure feedback (module docs,
/// [`scheduled_pressure_feedback`]): the force that holds the joint falls as
/// its stroke grows.
#[inline]
pub fn holding_stroke_stiffness(tau: f64, dtau: f64, r: f64, dr: f64) -> f64 {
    (dtau / r - tau * dr / (r * r)) / r
}

/// The load-pressure feedback gain scheduled on the held pose's stroke
/// stiffness (`[simulation] pressure_feedback_schedule = beta`; module
/// docs): held at a pose the pressure force follows the holding force,
/// `F_p - F_plan ~ k_F dy` (`dy` m the stroke error), so the static loop's
/// spool is `u = -(K_p / r_ref + K_F k_F / F_ext) dy` (the position loop's
/// `sgn(r) (|r| / r_ref) K_p e = (K_p / r_ref) r e`, `r e = dy`; a positive
/// spool extends). With an adverse `k_F < 0` the sum's margin shrinks and
/// at `K_F |k_F| / F_ext >= K_p / r_ref` the held joint walks off (the creep
/// near a folded limit, `k_F ~ 1 / r^2`). The schedule keeps at least `1 -
/// beta` of the position gain:
///
/// `K_F,eff = min(K_F, beta (K_p / r_ref) F_ext / max(0, -k_F))`
///
/// (`K_F` where `k_F >= 0`, or with `beta = 0`: the schedule off). `kp`
/// 1/rad, `r_ref` m, `f_ext` N, `k_f` N/m.
#[inline]
pub fn scheduled_pressure_feedback(
    k_feedback: f64,
    beta: f64,
    kp: f64,
    r_ref: f64,
    f_ext: f64,
    k_f: f64,
) -> f64 {
    let adverse = (-k_f).max(0.0);
    if beta <= 0.0 || adverse == 0.0 {
        return k_feedback;
    }
    k_feedback.min(beta * (kp / r_ref) * f_ext / adverse)
}

/// Rate `p_w'` (Pa/s) of the washout's filter state `p_w = d_lp / A_A` (Pa)
/// under the load-pressure deviation `p_l = (F_p - F_plan) / A_A` (Pa) with
/// the corner `w_wo` (rad/s): `p_w' = w_wo (p_l - p_w)` (module docs).
#[inline]
pub fn washout_rate(p_w: f64, p_l: f64, w_wo: f64) -> f64 {
    w_wo * (p_l - p_w)
}

/// rad/s, the washout corner `w_wo = w_1 / N` for the least first frequency
/// `w1` (rad/s) and the ratio `n` (`[simulation] pressure_feedback_washout`);
/// `None` for `n = 0` (no washout: the static law).
pub fn washout_corner(w1: f64, n: f64) -> Option<f64> {
    (n > 0.0).then(|| w1 / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::JointGains;
    use crate::control::feedforward::tests::params;
    use crate::hydraulics::actuator::{
        chamber_volumes, derivatives, holding_state, oil_stiffness, pressure_force,
    };

    /// The rod held still while the planned force ramps up by 200 kN over
    /// 0.5 s: the spool law without feedback (zero gains, `K_F = 0`) and
    /// with the compression rate `y_c' = F_plan' / k_oil` passes the oil
    /// that compresses both chambers by `dF / k_oil`. From a holding state
    /// the rod side is at tank and gives no oil back, so the pressure force
    /// grows by the piston chamber's share of `k_oil`, `k_A / (k_A + k_B)`
    /// of the plan's change (in motion, the metering keeps both chambers
    /// above tank); without the term the pressures stay where they were.
    #[test]
    fn compression_rate_builds_the_planned_force_at_a_still_rod() {
        let p = params();
        let ctrl = Controller {
            actuator: crate::config::ActuatorKind::Hydraulic,
            gains: vec![JointGains { kp: 0.0, kd: 0.0 }],
            spool_limit: 1.0,
        };
        let j = SpoolJoint {
            r_ref: 0.4,
            f_ext: available_force(&p).0,
        };
        let y = 3.0;
        let (f0, df, ramp): (f64, f64, f64) = (3.0e5, 2.0e5, 0.5);
        let end_force = |compression: bool, feedforward: Feedforward| {
            let law = SpoolLaw {
                feedforward,
                pressure_feedback: 0.0,
            };
            let mut st = holding_state(&p, f0, y).unwrap();
            let dt = 1e-4;
            let mut t: f64 = 0.0;
            while t < ramp + 0.2 {
                let f_plan = f0 + df * (t / ramp).min(1.0);
                let rate = if t < ramp { df / ramp } else { 0.0 };
                let x = SpoolInputs {
                    e: 0.0,
                    edot: 0.0,
                    r: 0.4,
                    pressure_force: pressure_force(&p, &st),
                    planned_force: f_plan,
                    planned_stroke_rate: 0.0,
                    lead_stroke_rate: 0.0,
                    damping: 0.0,
                    pressure_trend: 0.0,
                    metered: None,
                    compression_rate: if compression {
                        rate / oil_stiffness(&p, y)
                    } else {
                        0.0
                    },
                };
                let u = law.command(&ctrl, 0, &p, &j, &x);
                // the spool at its command (no lag) and the rod still
                st[2] = u;
                let d = derivatives(&p, &st, y, 0.0, u);
                st[0] += dt * d[0];
                st[1] += dt * d[1];
                t += dt;
            }
            pressure_force(&p, &st)
        };
        let (va, vb) = chamber_volumes(&p, y);
        let (ka, kb) = (p.area_a * p.area_a / va, p.area_b * p.area_b / vb);
        let want = df * ka / (ka + kb);
        // `dynamic` meters at the two-edge steady state's inflow drop; with
        // the rod side at tank the edge sees some 10 % more
        let on = end_force(true, Feedforward::Dynamic);
        assert!(
            (on - f0 - want).abs() < 0.15 * want,
            "grew {} N, the piston chamber's share {want} N",
            on - f0
        );
        let off = end_force(false, Feedforward::Dynamic);
        assert!((off - f0).abs() < 0.01 * df, "{off} N");
        // `static` at the rated drop: the right direction, not the amount
        let on = end_force(true, Feedforward::Static);
        assert!(on - f0 > 0.5 * want, "{on} N");
    }

    /// The washout at the law: a joint held `e = 2 mrad` off its pose
    /// (`K_p` 1 / rad) under a load-pressure deviation `d(t)` of a steady
    /// 40 kN (the holding force's change with the stroke) plus 5 kN at the
    /// oil column (8 Hz), the filter state integrated by [`washout_rate`]
    /// at the corner `w_wo = w_1 / 3` of a 0.3 Hz first mode. After ten
    /// corner time constants the static law's command still carries the
    /// whole steady deviation `-K_F 40 kN / F_ext` (here several times the
    /// position loop's `-K_p e`: the stroke stiffness of module docs); washed
    /// out, the steady command is the position loop's alone (within 1 % of
    /// it), and the oil column's part passes with the static law's
    /// amplitude (within 2 %: the high-pass gain `1 / sqrt(1 + (w_wo /
    /// w)^2)` at 8 Hz).
    #[test]
    fn the_washout_drops_the_static_deviation_and_keeps_the_oil_column() {
        let p = params();
        let kp = 1.0;
        let ctrl = Controller {
            actuator: crate::config::ActuatorKind::Hydraulic,
            gains: vec![JointGains { kp, kd: 0.0 }],
            spool_limit: 1.0,
        };
        let j = SpoolJoint {
            r_ref: 0.4,
            f_ext: available_force(&p).0,
        };
        let law = SpoolLaw {
            feedforward: Feedforward::Static,
            pressure_feedback: 1.0,
        };
        let w_wo = washout_corner(std::f64::consts::TAU * 0.3, 3.0).unwrap();
        assert!(washout_corner(1.0, 0.0).is_none());
        let (f_plan, steady, ripple, w_oil) = (2.0e5, 4.0e4, 5.0e3, std::f64::consts::TAU * 8.0);
        let e = 2e-3;
        let u_at = |f_p: f64, trend: f64| {
            let x = SpoolInputs {
                e,
                edot: 0.0,
                r: 0.4,
                pressure_force: f_p,
                planned_force: f_plan,
                planned_stroke_rate: 0.0,
                lead_stroke_rate: 0.0,
                damping: 0.0,
                pressure_trend: trend,
                compression_rate: 0.0,
                metered: None,
            };
            law.command(&ctrl, 0, &p, &j, &x)
        };
        let position = -kp * e;
        // the filter from rest, classic RK4 on p_w' = w_wo (p_l - p_w)
        let d = |t: f64| steady + ripple * (w_oil * t).sin();
        let (dt, t_end) = (1e-4, 10.0 / w_wo);
        let (mut p_w, mut t) = (0.0, 0.0);
        let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
        let (mut hi_static, mut lo_static) = (f64::NEG_INFINITY, f64::INFINITY);
        while t < t_end {
            let f = |t: f64, x: f64| washout_rate(x, d(t) / p.area_a, w_wo);
            let k1 = f(t, p_w);
            let k2 = f(t + 0.5 * dt, p_w + 0.5 * dt * k1);
            let k3 = f(t + 0.5 * dt, p_w + 0.5 * dt * k2);
            let k4 = f(t + dt, p_w + dt * k3);
            p_w += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            t += dt;
            if t > t_end - 1.0 {
                let u = u_at(f_plan + d(t), p.area_a * p_w);
                let u_static = u_at(f_plan + d(t), 0.0);
                (hi, lo) = (hi.max(u), lo.min(u));
                (hi_static, lo_static) = (hi_static.max(u_static), lo_static.min(u_static));
            }
        }
        let static_mean = 0.5 * (hi_static + lo_static);
        let want_static = position - steady / j.f_ext;
        assert!(
            (static_mean / want_static - 1.0).abs() < 0.01 && static_mean < 2.0 * position,
            "static law {static_mean} against {want_static}"
        );
        let mean = 0.5 * (hi + lo);
        assert!(
            (mean / position - 1.0).abs() < 0.01,
            "washed out {mean} against the position loop's {position}"
        );
        let (swing, swing_static) = (hi - lo, hi_static - lo_static);
        assert!(
            (swing / swing_static - 1.0).abs() < 0.02,
            "oil column {swing} against the static law's {swing_static}"
        );
    }
}
