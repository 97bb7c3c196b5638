//! Per-cylinder actuator physics (model.md sections 5c, 6, 7, 7b).
//!
//! Everything here is a plain function of `(parameters, state, inputs)`
//! without allocation, so the coupled simulator can call it inside its
//! right-hand side.
//!
//! # Hydraulic cylinder (model.md 7, `actuator = "hydraulic"`)
//!
//! State per cylinder: [`ActuatorState`] `= [p_A, p_B, u]`, the piston-side
//! and rod-side chamber pressures (Pa, absolute in the sense that `0 Pa` is
//! the vapour pressure floor) and the spool position `u` in `[-1, 1]`
//! (dimensionless, `u > 0` extends). The stroke `y` (pin-to-pin length, m)
//! and its rate `y'` (m/s) come from the joint through
//! [`CylinderGeometry`](crate::geometry::CylinderGeometry) (model.md 6):
//! `y = y(alpha)`, `y' = r alpha'`.
//!
//! ```text
//! V_A = V_A0 + A_A (y - y_min)          V_B = V_B0 + A_B (y_max - y)
//! p_A' = beta / V_A (Q_A + X_A - A_A y' - Q_L)
//! p_B' = beta / V_B (A_B y' - Q_B + X_B + Q_L)   Q_L = C_L (p_A - p_B)
//! u'   = (sat(u_cmd) - u) / T_v
//! F    = A_A p_A - A_B p_B - c_v y' - F_c tanh(y' / v_s) + F_stop(y, y')
//! ```
//!
//! `Q_A` is the valve flow *into* chamber A, `Q_B` the valve flow *out of*
//! chamber B (both m^3/s), see [`valve_flows`]; `X_A`, `X_B` the flows of
//! the make-up and port relief valves into each chamber ([`CircuitValves`]). `F` (N) is the force the
//! cylinder exerts along its axis, positive pushing the pins apart; the joint
//! torque is `tau = r F` (model.md 6).
//!
//! # Seed actuator (model.md 7, `actuator = "seed"`)
//!
//! The paper's force element (eq. 9, 11, 12) is a control law: see
//! [`crate::control::seed`].

use crate::config::{CylinderSpec, HydraulicsSpec};
use crate::units::{bar_to_pa, litre_to_m3, lpm_to_m3s};
use crate::{Error, Result};

/// `[p_A, p_B, u]`: chamber pressures (Pa) and spool position (-).
pub type ActuatorState = [f64; 3];

/// Pa, below this pressure drop an orifice edge flows laminar (linear in
/// `dp`) instead of turbulent (`sqrt(dp)`): 1 bar. See [`signed_sqrt`].
pub const DP_LAMINAR: f64 = 1.0e5;

/// Pa, vapour pressure: the floor the chamber pressures are held at.
pub const P_VAPOUR: f64 = 0.0;

/// Pa, width of the band above [`P_VAPOUR`] in which a falling chamber
/// pressure is slowed down to a stop (cavitation, see [`derivatives`]).
pub const CAVITATION_BAND: f64 = 0.5e5;

/// m, end-stop penetration under the full extending force
/// `p_S A_A - p_T A_B`; sets the stop stiffness `k_stop`.
pub const END_STOP_PENETRATION: f64 = 1.0e-3;

/// s, ratio `c_stop / k_stop` of the end-stop damper to its spring.
pub const END_STOP_TIME: f64 = 2.0e-3;

/// m, penetration over which the end-stop damper builds up linearly from 0
/// (keeps the stop force continuous at contact).
pub const END_STOP_DAMPING_RAMP: f64 = 1.0e-4;

/// Smallest chamber volume, as a fraction of the dead volume, that the
/// volume formulas return when the stroke runs past its limits (into the end
/// stops). Inside `[y_min, y_max]` this never applies.
pub const MIN_VOLUME_FRACTION: f64 = 0.1;

/// Default fraction of the setting `p_set` over which a counterbalance
/// valve goes from closed to fully open ([`Counterbalance::opening`]; the
/// boom file's `counterbalance.opening_band`).
pub const COUNTERBALANCE_OPENING_BAND: f64 = crate::config::DEFAULT_OPENING_BAND;

/// Conductance of a fully open counterbalance valve as a multiple of the
/// spool edge's `K_v`: sized so that, fully open, it takes a quarter of the
/// drop the spool edge takes at the same flow (`(K_v / K_cb)^2 = 1/4`).
pub const COUNTERBALANCE_CAPACITY: f64 = 2.0;

/// Pa, pressure drop at which a fully open make-up (anti-cavitation) check
/// valve passes the spool edge's nominal flow `Q_N`: `K_mu = Q_N /
/// sqrt(MAKEUP_FULL_FLOW_DP)` (section-valve make-up checks are sized to
/// refill a chamber at the full port flow with a drop of a few bar).
pub const MAKEUP_FULL_FLOW_DP: f64 = 2.0e5;

/// Pa, overpressure over the cracking pressure across which a check valve
/// (make-up or load check) goes from closed to open, see [`check_sqrt`].
pub const CHECK_ONSET: f64 = 0.2e5;

/// Port relief override: the valve goes from cracking at `p_rel` to fully
/// open at `(1 + RELIEF_OVERRIDE) p_rel` ([`CircuitValves`]).
pub const RELIEF_OVERRIDE: f64 = 0.1;

/// Conductance of a fully open port relief valve as a multiple of the spool
/// edge's `K_v` (at a 300 bar drop it passes about three times `Q_N` on a
/// 35 bar rated edge, more than the piston can push into it).
pub const RELIEF_CAPACITY: f64 = 1.0;

/// The section valve's check and relief valves around the spool (mobile
/// boom section valves carry all three; interface.md extras
/// `[hydraulics] load_check`, `makeup_valves`, `makeup_cracking_bar`,
/// `port_relief_bar`).
///
/// * Load check in the supply channel: the inflow edge passes flow only
///   from the supply into the chamber, `Q_in = K_v |u| c(p_S - p)` with the
///   one-way law [`check_sqrt`] `c` in place of the signed root; a chamber
///   above the supply (a load held by an oil column compressed past `p_S`)
///   stays sealed when the spool opens it to the supply instead of
///   discharging into the pump line.
/// * Make-up (anti-cavitation) check from tank into each chamber, cracking
///   at `p_cr`: `Q_mu = K_mu c(p_T - p_cr - p)` into the chamber, `K_mu =
///   Q_N / sqrt(MAKEUP_FULL_FLOW_DP)`. An expanding chamber the spool does
///   not fill (an overrunning load) is refilled from the tank line and held
///   near `p_T - p_cr` instead of at the vapour floor.
/// * Port (shock) relief from each chamber to tank, cracking at `p_rel`:
///   `Q_rel = K_rel x s(p - p_T)` out of the chamber, `x = S(clamp((p -
///   p_rel) / (RELIEF_OVERRIDE p_rel), 0, 1))` (`S` the smoothstep of
///   [`Counterbalance`]), `K_rel = RELIEF_CAPACITY K_v`; a chamber
///   compressed by the load is capped near `p_rel` within the override.
///
/// All pressures Pa, flows m^3/s, conductances m^3/(s Pa^0.5).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CircuitValves {
    /// Load check in the supply channel.
    pub load_check: bool,
    /// Make-up cracking pressure `p_cr` (Pa) and conductance `K_mu`.
    pub makeup: Option<(f64, f64)>,
    /// Port relief setting `p_rel` (Pa) and conductance `K_rel`.
    pub relief: Option<(f64, f64)>,
}

/// One-way orifice law of a check valve, `Pa^0.5`: `c(dp) = s(dp) S(clamp(dp
/// / CHECK_ONSET, 0, 1))` with `s` the [`signed_sqrt`] of laminar band
/// `dp_l`, `S(x) = x^2 (3 - 2 x)`. Zero for `dp <= 0` (closed), `sqrt(dp)`
/// above `max(dp_l, CHECK_ONSET)`, C^1 throughout.
#[inline]
pub fn check_sqrt(dp: f64, dp_l: f64) -> f64 {
    if dp <= 0.0 {
        return 0.0;
    }
    let x = (dp / CHECK_ONSET).min(1.0);
    signed_sqrt(dp, dp_l) * x * x * (3.0 - 2.0 * x)
}

/// Pa, the pressure an expanding chamber the spool does not fill is held
/// at: the make-up valve's cracking point `max(p_T - p_cr, 0)` with one
/// fitted (its drop at the flow neglected), else [`P_VAPOUR`].
#[inline]
pub fn makeup_floor(p: &HydraulicParams) -> f64 {
    p.circuit
        .makeup
        .map_or(P_VAPOUR, |(p_cr, _)| (p.p_t - p_cr).max(P_VAPOUR))
}

/// Flows of the [`CircuitValves`]' make-up and relief valves, m^3/s, net
/// *into* `(A, B)`: `Q_mu - Q_rel` of each chamber at `(p_A, p_B)` (Pa).
/// The load check acts inside [`valve_flows_piloted`].
#[inline]
pub fn auxiliary_flows(p: &HydraulicParams, pa: f64, pb: f64) -> (f64, f64) {
    let v = &p.circuit;
    let one = |pc: f64| {
        let mut q = 0.0;
        if let Some((p_cr, k_mu)) = v.makeup {
            q += k_mu * check_sqrt(p.p_t - p_cr - pc, p.dp_laminar.min(CHECK_ONSET));
        }
        if let Some((p_rel, k_rel)) = v.relief {
            let s = ((pc - p_rel) / (RELIEF_OVERRIDE * p_rel)).clamp(0.0, 1.0);
            if s > 0.0 {
                q -= k_rel * s * s * (3.0 - 2.0 * s) * signed_sqrt(pc - p.p_t, p.dp_laminar);
            }
        }
        q
    };
    (one(pa), one(pb))
}

/// Counterbalance (load-holding) valve of a cylinder, on the return side in
/// series with the spool's metering-out edge (interface.md
/// `counterbalance = { setting_bar, pilot_ratio }`).
///
/// The chamber that empties (B for `u >= 0`, A for `u < 0`) drains through
/// the valve, piloted by the other chamber's pressure. Its opening
///
/// ```text
/// s = (p_out + k_pi p_pilot - p_set) / (b p_set)
/// x = S(clamp(s, 0, 1)),   S(s) = s^2 (3 - 2 s)      (C^1, x in [0, 1])
/// ```
///
/// (`p_out`, `p_pilot`, `p_set` in Pa, `k_pi` and the opening band `b`,
/// `opening_band`, default [`COUNTERBALANCE_OPENING_BAND`], dimensionless:
/// the valve's pressure override from cracking to full opening as a
/// fraction of its setting, so its flow gain on the pilot pressure is
/// proportional to `k_pi / (b p_set)`) passes the
/// return flow through the conductance `K_cb x` (m^3/(s Pa^0.5), `K_cb =
/// COUNTERBALANCE_CAPACITY K_v`) in series with the spool edge `K_v |u|`:
///
/// ```text
/// Q_out = G s(p_out - p_T),   1/G^2 = 1/(K_v u)^2 + 1/(K_cb x)^2
/// ```
///
/// A load that pulls in the direction of motion then cannot drain its
/// chamber faster than the pilot pressure allows: the inflow chamber must be
/// pressurised to `(p_set - p_out) / k_pi` before the valve opens, so it
/// never falls to the vapour floor. Flow into a chamber passes the valve's
/// check valve freely; with the spool centred the edges are closed anyway
/// (the valve's load holding is then the zero-lap spool's).
///
/// Pilot damping (`pilot_damping_s`, `tau_p`): the pilot pressure acts on
/// the poppet through a damping orifice, so the pressure `p_pilot` in the
/// opening law is the line pressure through a first-order lag,
/// `p_f' = (p_line - p_f) / tau_p`, one such state per pilot line
/// (the valve of B is piloted by A's line, the valve of A by B's; see
/// [`pilot_rates`]). `tau_p = 0` pilots with the line pressure itself.
/// Without the lag a valve of pilot ratio 3-8 on an overrunning load is an
/// unstable loop (a small fall of the inflow chamber closes it, which
/// raises the inflow chamber, which opens it `k_pi` times harder) and
/// slams between closed and open at several Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counterbalance {
    /// Pa, setting `p_set`.
    pub p_set: f64,
    /// Pilot ratio `k_pi` (dimensionless).
    pub pilot_ratio: f64,
    /// m^3/(s Pa^0.5), fully open conductance `K_cb`.
    pub k_cb: f64,
    /// s, pilot-line time constant `tau_p` (0: no lag).
    pub pilot_damping: f64,
    /// Opening band `b` (dimensionless, > 0): the fraction of `p_set` from
    /// cracking to fully open.
    pub band: f64,
}

impl Counterbalance {
    /// Opening `x` in `[0, 1]` at the draining chamber's pressure `p_out`
    /// and the pilot (other chamber's) pressure `p_pilot`, both Pa.
    #[inline]
    pub fn opening(&self, p_out: f64, p_pilot: f64) -> f64 {
        let s = ((p_out + self.pilot_ratio * p_pilot - self.p_set) / (self.band * self.p_set))
            .clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }

    /// Series conductance `G` (signed like `g_spool = K_v u`) of the spool
    /// edge and the valve at opening `x`.
    #[inline]
    pub fn series(&self, g_spool: f64, x: f64) -> f64 {
        let gc = self.k_cb * x;
        if g_spool == 0.0 || gc == 0.0 {
            return 0.0;
        }
        g_spool * gc / (g_spool * g_spool + gc * gc).sqrt()
    }
}

/// Parameters of one hydraulic cylinder with its valve, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicParams {
    /// m^2, piston area `A_A = pi/4 d_bore^2`.
    pub area_a: f64,
    /// m^2, annulus (rod side) area `A_B = pi/4 (d_bore^2 - d_rod^2)`.
    pub area_b: f64,
    /// m^3, dead volume of chamber A at `y = y_min` (hoses included).
    pub v_a0: f64,
    /// m^3, dead volume of chamber B at `y = y_max` (hoses included).
    pub v_b0: f64,
    /// m, shortest pin-to-pin length.
    pub y_min: f64,
    /// m, longest pin-to-pin length.
    pub y_max: f64,
    /// Pa, effective bulk modulus `beta`.
    pub beta: f64,
    /// Pa, supply pressure `p_S`.
    pub p_s: f64,
    /// Pa, tank pressure `p_T`.
    pub p_t: f64,
    /// m^3/s, nominal flow per valve edge `Q_N` at `dp_N`.
    pub q_n: f64,
    /// m^3/(s Pa^0.5), valve coefficient `K_v = Q_N / sqrt(dp_N)`.
    pub k_v: f64,
    /// s, spool time constant `T_v`.
    pub t_v: f64,
    /// m^3/(s Pa), internal leakage coefficient `C_L`.
    pub c_l: f64,
    /// N s/m, viscous friction `c_v`.
    pub c_v: f64,
    /// N, Coulomb friction level `F_c`.
    pub f_c: f64,
    /// m/s, smoothing speed `v_s` of the Coulomb term.
    pub v_s: f64,
    /// kg, moving mass of rod and piston (`m_v` of the seed actuator).
    pub moving_mass: f64,
    /// Pa, laminar transition pressure drop of the valve edges.
    pub dp_laminar: f64,
    /// N/m, end-stop spring stiffness `k_stop`.
    pub k_stop: f64,
    /// N s/m, end-stop damping `c_stop`.
    pub c_stop: f64,
    /// Counterbalance valve on the return side, if fitted.
    pub counterbalance: Option<Counterbalance>,
    /// Load check, make-up and port relief valves ([`CircuitValves`]).
    pub circuit: CircuitValves,
}

fn check(ok: bool, link: &str, key: &str, what: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::input(
            "boom.toml",
            format!("{link}: cylinder key `{key}` {what}"),
        ))
    }
}

impl HydraulicParams {
    /// Build from the boom file's `[links.cylinder]` and `[hydraulics]`
    /// tables, converting units (mm -> m, l -> m^3, L/min -> m^3/s,
    /// bar -> Pa). `link` names the link in error messages (e.g.
    /// `link 2 "B"`, [`LinkSpec::display_name`](crate::config::LinkSpec::display_name)).
    ///
    /// End stops: `k_stop = (p_S A_A - p_T A_B) / END_STOP_PENETRATION`, i.e.
    /// the full extending force pushes 1 mm into the stop (about 16 times the
    /// oil column of a 220/140 mm cylinder at mid stroke), and
    /// `c_stop = END_STOP_TIME k_stop` (2 ms; for a reflected mass of 10 t
    /// on a 1e9 N/m stop that is a damping ratio of about 0.3).
    ///
    /// # Errors
    /// [`Error::Input`] naming the key when a value is not finite, not
    /// positive where physical, or inconsistent (rod >= bore,
    /// `y_max <= y_min`, `p_S <= p_T`, a direction with no available force).
    pub fn from_spec(cyl: &CylinderSpec, hyd: &HydraulicsSpec, link: &str) -> Result<Self> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let must_pos = "must be finite and > 0";
        let must_nonneg = "must be finite and >= 0";
        check(pos(cyl.bore_mm), link, "bore_mm", must_pos)?;
        check(pos(cyl.rod_mm), link, "rod_mm", must_pos)?;
        check(
            cyl.rod_mm < cyl.bore_mm,
            link,
            "rod_mm",
            "must be smaller than bore_mm",
        )?;
        let [y_min, y_max] = cyl.length_range;
        check(
            pos(y_min),
            link,
            "length_range",
            "[0] must be finite and > 0",
        )?;
        check(
            y_max.is_finite() && y_max > y_min,
            link,
            "length_range",
            "[1] must be finite and > length_range[0]",
        )?;
        check(
            pos(cyl.dead_volume_l[0]) && pos(cyl.dead_volume_l[1]),
            link,
            "dead_volume_l",
            "entries must be finite and > 0",
        )?;
        check(pos(cyl.valve_flow_lpm), link, "valve_flow_lpm", must_pos)?;
        check(pos(cyl.valve_dp_bar), link, "valve_dp_bar", must_pos)?;
        check(
            pos(cyl.valve_time_constant),
            link,
            "valve_time_constant",
            must_pos,
        )?;
        check(
            nonneg(cyl.friction_viscous),
            link,
            "friction_viscous",
            must_nonneg,
        )?;
        check(
            nonneg(cyl.friction_coulomb),
            link,
            "friction_coulomb",
            must_nonneg,
        )?;
        check(
            pos(cyl.friction_smoothing_speed),
            link,
            "friction_smoothing_speed",
            must_pos,
        )?;
        check(nonneg(cyl.leakage), link, "leakage", must_nonneg)?;
        check(nonneg(cyl.moving_mass), link, "moving_mass", must_nonneg)?;
        let hyd_err = |key: &str, what: &str| {
            Error::input("boom.toml", format!("[hydraulics] key `{key}` {what}"))
        };
        if !pos(hyd.supply_bar) {
            return Err(hyd_err("supply_bar", must_pos));
        }
        if !nonneg(hyd.tank_bar) || hyd.tank_bar >= hyd.supply_bar {
            return Err(hyd_err(
                "tank_bar",
                "must be finite, >= 0 and below supply_bar",
            ));
        }
        if !pos(hyd.bulk_modulus_bar) {
            return Err(hyd_err("bulk_modulus_bar", must_pos));
        }

        let area_a = cyl.area_a();
        let area_b = cyl.area_b();
        let p_s = bar_to_pa(hyd.supply_bar);
        let p_t = bar_to_pa(hyd.tank_bar);
        let q_n = lpm_to_m3s(cyl.valve_flow_lpm);
        let dp_n = bar_to_pa(cyl.valve_dp_bar);
        let extend = p_s * area_a - p_t * area_b;
        let retract = p_s * area_b - p_t * area_a;
        check(
            retract > 0.0,
            link,
            "rod_mm",
            "leaves no retracting force (p_S A_B <= p_T A_A)",
        )?;
        let k_stop = extend / END_STOP_PENETRATION;
        let k_v = q_n / dp_n.sqrt();
        let counterbalance = match cyl.counterbalance {
            None => None,
            Some(cb) => {
                check(
                    pos(cb.setting_bar),
                    link,
                    "counterbalance.setting_bar",
                    must_pos,
                )?;
                check(
                    pos(cb.pilot_ratio),
                    link,
                    "counterbalance.pilot_ratio",
                    must_pos,
                )?;
                check(
                    cb.pilot_damping_s.is_finite() && cb.pilot_damping_s >= 0.0,
                    link,
                    "counterbalance.pilot_damping_s",
                    "must be finite and >= 0",
                )?;
                check(
                    pos(cb.opening_band),
                    link,
                    "counterbalance.opening_band",
                    must_pos,
                )?;
                Some(Counterbalance {
                    p_set: bar_to_pa(cb.setting_bar),
                    pilot_ratio: cb.pilot_ratio,
                    k_cb: COUNTERBALANCE_CAPACITY * k_v,
                    pilot_damping: cb.pilot_damping_s,
                    band: cb.opening_band,
                })
            }
        };
        let makeup_cr = bar_to_pa(hyd.makeup_cracking_bar);
        if !(makeup_cr.is_finite() && makeup_cr >= 0.0) {
            return Err(hyd_err("makeup_cracking_bar", must_nonneg));
        }
        let relief_bar = hyd
            .port_relief_bar
            .unwrap_or(crate::config::DEFAULT_PORT_RELIEF_FACTOR * hyd.supply_bar);
        if !(relief_bar.is_finite() && relief_bar >= 0.0) {
            return Err(hyd_err("port_relief_bar", must_nonneg));
        }
        if relief_bar > 0.0 && relief_bar <= hyd.supply_bar {
            return Err(hyd_err(
                "port_relief_bar",
                "must be 0 (none) or above supply_bar",
            ));
        }
        let circuit = CircuitValves {
            load_check: hyd.load_check,
            makeup: hyd
                .makeup_valves
                .then(|| (makeup_cr, q_n / MAKEUP_FULL_FLOW_DP.sqrt())),
            relief: (relief_bar > 0.0).then(|| (bar_to_pa(relief_bar), RELIEF_CAPACITY * k_v)),
        };
        Ok(Self {
            area_a,
            area_b,
            v_a0: litre_to_m3(cyl.dead_volume_l[0]),
            v_b0: litre_to_m3(cyl.dead_volume_l[1]),
            y_min,
            y_max,
            beta: bar_to_pa(hyd.bulk_modulus_bar),
            p_s,
            p_t,
            q_n,
            k_v,
            t_v: cyl.valve_time_constant,
            c_l: cyl.leakage,
            c_v: cyl.friction_viscous,
            f_c: cyl.friction_coulomb,
            v_s: cyl.friction_smoothing_speed,
            moving_mass: cyl.moving_mass,
            dp_laminar: DP_LAMINAR,
            k_stop,
            c_stop: END_STOP_TIME * k_stop,
            counterbalance,
            circuit,
        })
    }
}

/// Chamber volumes `(V_A, V_B)` in m^3 at stroke `y` (m), model.md 7:
/// `V_A = V_A0 + A_A (y - y_min)`, `V_B = V_B0 + A_B (y_max - y)`.
///
/// Past the stroke limits (inside an end stop) each volume is floored at
/// `MIN_VOLUME_FRACTION` of its dead volume so that it stays positive
/// whatever stroke an integrator tries.
#[inline]
pub fn chamber_volumes(p: &HydraulicParams, y: f64) -> (f64, f64) {
    let va = p.v_a0 + p.area_a * (y - p.y_min);
    let vb = p.v_b0 + p.area_b * (p.y_max - y);
    (
        va.max(MIN_VOLUME_FRACTION * p.v_a0),
        vb.max(MIN_VOLUME_FRACTION * p.v_b0),
    )
}

/// Regularised signed square root of a pressure drop, `Pa^0.5`:
///
/// ```text
/// s(dp) = sgn(dp) sqrt(|dp|)                          |dp| >= dp_l
/// s(dp) = dp / sqrt(dp_l) (5/4 - dp^2 / (4 dp_l^2))   |dp| <  dp_l
/// ```
///
/// The inner cubic is the odd polynomial that matches value and slope of
/// `sqrt` at `|dp| = dp_l`, so `s` is C^1, odd, strictly increasing, and its
/// slope is bounded by `5 / (4 sqrt(dp_l))` (the laminar flow of a nearly
/// closed edge; it keeps the right-hand side Lipschitz at `dp = 0`).
/// A non-positive `dp_l` gives the plain signed square root.
#[inline]
pub fn signed_sqrt(dp: f64, dp_l: f64) -> f64 {
    let a = dp.abs();
    if a >= dp_l || dp_l <= 0.0 {
        a.sqrt().copysign(dp)
    } else {
        let x = dp / dp_l;
        dp / dp_l.sqrt() * (1.25 - 0.25 * x * x)
    }
}

/// Spool saturation to `[-1, 1]`; NaN passes through (the simulator detects
/// it as a numerical failure).
#[inline]
pub fn sat_spool(u: f64) -> f64 {
    u.clamp(-1.0, 1.0)
}

/// Valve flows `(Q_A, Q_B)` in m^3/s of the critical-centre proportional 4/3
/// valve (model.md 7) at pressures `state[0..2]` and spool `u = state[2]`
/// (saturated to `[-1, 1]`):
///
/// ```text
/// u >= 0:  Q_A = K_v u s(p_S - p_A)   (P -> A)    Q_B = K_v u s(p_B - p_T)   (B -> T)
/// u <  0:  Q_A = K_v u s(p_A - p_T)   (A -> T)    Q_B = K_v u s(p_S - p_B)   (P -> B)
/// ```
///
/// `Q_A` is the flow *into* chamber A, `Q_B` the flow *out of* chamber B, `s`
/// the regularised signed square root [`signed_sqrt`]; both flows vanish at
/// `u = 0` (zero lap, no flow in centre). A reversed pressure drop reverses
/// the return edge's flow; the supply edge's only without the load check
/// ([`CircuitValves`]: with it `s` is [`check_sqrt`] there, no flow from a
/// chamber above `p_S` back into the supply). With a [`Counterbalance`] the draining
/// edge (B -> T for `u >= 0`, A -> T for `u < 0`) has the series conductance
/// of [`Counterbalance::series`] in place of `K_v u` while its chamber is
/// above tank pressure.
#[inline]
pub fn valve_flows(p: &HydraulicParams, state: &ActuatorState) -> (f64, f64) {
    valve_flows_piloted(p, state, [state[0], state[1]])
}

/// [`valve_flows`] with the counterbalance valve's pilot pressures given
/// (Pa): `pilot[0]` the pressure of A's line acting on B's valve,
/// `pilot[1]` that of B's line acting on A's valve (the chamber pressures
/// themselves without pilot damping, the lagged ones with it,
/// [`Counterbalance`]).
#[inline]
pub fn valve_flows_piloted(
    p: &HydraulicParams,
    state: &ActuatorState,
    pilot: [f64; 2],
) -> (f64, f64) {
    let [pa, pb, u] = *state;
    let u = sat_spool(u);
    let g = p.k_v * u;
    let supply = |dp: f64| {
        if p.circuit.load_check {
            check_sqrt(dp, p.dp_laminar)
        } else {
            signed_sqrt(dp, p.dp_laminar)
        }
    };
    if u >= 0.0 {
        (
            g * supply(p.p_s - pa),
            return_conductance(p, g, pb, pilot[0]) * signed_sqrt(pb - p.p_t, p.dp_laminar),
        )
    } else {
        (
            return_conductance(p, g, pa, pilot[1]) * signed_sqrt(pa - p.p_t, p.dp_laminar),
            g * supply(p.p_s - pb),
        )
    }
}

/// Whether the cylinder carries pilot-line states (a counterbalance valve
/// with `tau_p > 0`, [`Counterbalance`]).
#[inline]
pub fn has_pilot_lag(p: &HydraulicParams) -> bool {
    p.counterbalance.is_some_and(|cb| cb.pilot_damping > 0.0)
}

/// Rates (Pa/s) of the lagged pilot pressures `pilot = [p_fA, p_fB]`
/// (Pa): `p_f' = (p_line - p_f) / tau_p` with the chamber pressures of
/// `state` as the lines' ([`Counterbalance`]); zero without pilot damping.
#[inline]
pub fn pilot_rates(p: &HydraulicParams, state: &ActuatorState, pilot: [f64; 2]) -> [f64; 2] {
    match &p.counterbalance {
        Some(cb) if cb.pilot_damping > 0.0 => [
            (state[0] - pilot[0]) / cb.pilot_damping,
            (state[1] - pilot[1]) / cb.pilot_damping,
        ],
        _ => [0.0, 0.0],
    }
}

/// Conductance of the draining edge (m^3/(s Pa^0.5), signed like
/// `g_spool = K_v u`) with the draining chamber at `p_out` and the other at
/// `p_pilot` (Pa): `g_spool` without a counterbalance valve or while the flow
/// runs into the chamber (`p_out <= p_T`, through the check valve), else the
/// series conductance of [`Counterbalance`].
#[inline]
pub fn return_conductance(p: &HydraulicParams, g_spool: f64, p_out: f64, p_pilot: f64) -> f64 {
    match &p.counterbalance {
        Some(cb) if p_out > p.p_t => cb.series(g_spool, cb.opening(p_out, p_pilot)),
        _ => g_spool,
    }
}

/// Internal leakage `Q_L = C_L (p_A - p_B)`, m^3/s, from A to B.
#[inline]
pub fn leakage_flow(p: &HydraulicParams, state: &ActuatorState) -> f64 {
    p.c_l * (state[0] - state[1])
}

/// Limit a pressure rate near the vapour pressure: falling rates are scaled
/// by `w = clamp((p - P_VAPOUR) / CAVITATION_BAND, 0, 1)`, rising rates are
/// kept. A chamber pressure therefore approaches `P_VAPOUR` at most
/// exponentially and never crosses it (the chamber fills with vapour instead;
/// refilling re-pressurises at the full rate). Continuous and Lipschitz in
/// `(p, rate)`.
#[inline]
fn cavitation_limited(pressure: f64, rate: f64) -> f64 {
    if rate >= 0.0 {
        rate
    } else {
        let w = ((pressure - P_VAPOUR) / CAVITATION_BAND).clamp(0.0, 1.0);
        rate * w
    }
}

/// State derivatives `[p_A', p_B', u']` (Pa/s, Pa/s, 1/s), model.md 7:
///
/// ```text
/// p_A' = beta / V_A (Q_A + X_A - A_A y' - Q_L)
/// p_B' = beta / V_B (A_B y' - Q_B + X_B + Q_L)
/// u'   = (sat(u_cmd) - u) / T_v
/// ```
///
/// with `y` (m) and `y'` (m/s) the stroke and its rate, `u_cmd` the spool
/// command, `X_A`, `X_B` the make-up and relief flows into each chamber
/// ([`auxiliary_flows`], [`CircuitValves`]; zero without them, model.md 7). Pressure rates are limited near the vapour pressure so that the
/// chamber pressures stay `>= P_VAPOUR` (see `cavitation_limited`: falling
/// rates are scaled to zero across `CAVITATION_BAND` above the floor).
#[inline]
pub fn derivatives(
    p: &HydraulicParams,
    state: &ActuatorState,
    y: f64,
    ydot: f64,
    u_cmd: f64,
) -> [f64; 3] {
    derivatives_piloted(p, state, [state[0], state[1]], y, ydot, u_cmd)
}

/// [`derivatives`] with the counterbalance valve piloted by `pilot` (Pa,
/// see [`valve_flows_piloted`]).
#[inline]
pub fn derivatives_piloted(
    p: &HydraulicParams,
    state: &ActuatorState,
    pilot: [f64; 2],
    y: f64,
    ydot: f64,
    u_cmd: f64,
) -> [f64; 3] {
    let (va, vb) = chamber_volumes(p, y);
    let (qa, qb) = valve_flows_piloted(p, state, pilot);
    let (xa, xb) = auxiliary_flows(p, state[0], state[1]);
    let ql = leakage_flow(p, state);
    let dpa = p.beta / va * (qa + xa - p.area_a * ydot - ql);
    let dpb = p.beta / vb * (p.area_b * ydot - qb + xb + ql);
    [
        cavitation_limited(state[0], dpa),
        cavitation_limited(state[1], dpb),
        (sat_spool(u_cmd) - state[2]) / p.t_v,
    ]
}

/// Pressure force `A_A max(p_A, 0) - A_B max(p_B, 0)` in N (no friction, no
/// stops). Pressures below zero (an integrator overshoot) pull nothing.
#[inline]
pub fn pressure_force(p: &HydraulicParams, state: &ActuatorState) -> f64 {
    p.area_a * state[0].max(0.0) - p.area_b * state[1].max(0.0)
}

/// Friction force `c_v y' + F_c tanh(y' / v_s)` in N, opposing `y'` (m/s).
#[inline]
pub fn friction_force(p: &HydraulicParams, ydot: f64) -> f64 {
    p.c_v * ydot + p.f_c * (ydot / p.v_s).tanh()
}

/// End-stop force in N at stroke `y` (m) and rate `y'` (m/s): a stiff
/// spring-damper beyond `[y_min, y_max]`, zero inside.
///
/// With penetration `d = y - y_max > 0` (or `d = y_min - y > 0`) and
/// penetration rate `d'`:
/// `F_n = max(k_stop d + c_stop min(d / END_STOP_DAMPING_RAMP, 1) d', 0)`,
/// pushing back into the stroke range. The damper ramps in over the first
/// 0.1 mm so that the force is continuous at contact, and the stop only
/// pushes (never holds the rod). See [`HydraulicParams::from_spec`] for the
/// stiffness and damping values.
#[inline]
pub fn end_stop_force(p: &HydraulicParams, y: f64, ydot: f64) -> f64 {
    let normal = |d: f64, ddot: f64| {
        let ramp = (d / END_STOP_DAMPING_RAMP).min(1.0);
        (p.k_stop * d + p.c_stop * ramp * ddot).max(0.0)
    };
    if y > p.y_max {
        -normal(y - p.y_max, ydot)
    } else if y < p.y_min {
        normal(p.y_min - y, -ydot)
    } else {
        0.0
    }
}

/// Cylinder force `F` in N along its axis (positive pushes the pins apart),
/// model.md 7:
/// `F = A_A p_A - A_B p_B - c_v y' - F_c tanh(y'/v_s) + F_stop(y, y')`,
/// the pressures taken as `max(p, 0)`. The joint torque is `tau = r F`.
#[inline]
pub fn force(p: &HydraulicParams, state: &ActuatorState, y: f64, ydot: f64) -> f64 {
    pressure_force(p, state) - friction_force(p, ydot) + end_stop_force(p, y, ydot)
}

/// Slope `ds/d(dp)` of [`signed_sqrt`], `Pa^-0.5`: `1 / (2 sqrt(|dp|))`
/// outside the laminar band, `(5/4 - 3/4 (dp/dp_l)^2) / sqrt(dp_l)` inside
/// (at most `5 / (4 sqrt(dp_l))`).
#[inline]
pub fn signed_sqrt_slope(dp: f64, dp_l: f64) -> f64 {
    let a = dp.abs();
    if a >= dp_l || dp_l <= 0.0 {
        0.5 / a.sqrt()
    } else {
        let x = dp / dp_l;
        (1.25 - 0.75 * x * x) / dp_l.sqrt()
    }
}

/// Partial derivatives of [`derivatives`] and [`force`], for an implicit
/// integrator's Jacobian. Rows are `[p_A', p_B', u']`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorJacobian {
    /// `d rate_i / d state_j`, `state = [p_A, p_B, u]`.
    pub d_state: [[f64; 3]; 3],
    /// `d rate_i / d y` (stroke, m).
    pub d_y: [f64; 3],
    /// `d rate_i / d y'` (stroke rate, m/s).
    pub d_ydot: [f64; 3],
    /// `d rate_i / d u_cmd`.
    pub d_ucmd: [f64; 3],
    /// `dF / d state_j` (N/Pa, N/Pa, N).
    pub force_d_state: [f64; 3],
    /// `dF / dy` (N/m): minus the end-stop stiffness (the oil column's
    /// stiffness enters through the pressures).
    pub force_d_y: f64,
    /// `dF / dy'` (N s/m): friction and end-stop damping.
    pub force_d_ydot: f64,
}

/// Analytic partial derivatives of [`derivatives`] and [`force`] at one
/// point (one-sided where those functions have kinks: the `u >= 0` branch at
/// `u = 0`, the open side at the saturation and volume floors). Without a
/// counterbalance valve and [`CircuitValves`] only: the coupled simulation differences its
/// right-hand side, so the valve's terms are not written out here.
pub fn jacobian(
    p: &HydraulicParams,
    state: &ActuatorState,
    y: f64,
    ydot: f64,
    u_cmd: f64,
) -> ActuatorJacobian {
    let [pa, pb, u_raw] = *state;
    let u = sat_spool(u_raw);
    let u_free = if u_raw.abs() <= 1.0 { 1.0 } else { 0.0 };
    let dl = p.dp_laminar;
    let (va, vb) = chamber_volumes(p, y);
    let dva = if p.v_a0 + p.area_a * (y - p.y_min) > MIN_VOLUME_FRACTION * p.v_a0 {
        p.area_a
    } else {
        0.0
    };
    let dvb = if p.v_b0 + p.area_b * (p.y_max - y) > MIN_VOLUME_FRACTION * p.v_b0 {
        -p.area_b
    } else {
        0.0
    };
    // Valve flow partials.
    let (qa_pa, qa_u, qb_pb, qb_u) = if u >= 0.0 {
        (
            -p.k_v * u * signed_sqrt_slope(p.p_s - pa, dl),
            p.k_v * signed_sqrt(p.p_s - pa, dl),
            p.k_v * u * signed_sqrt_slope(pb - p.p_t, dl),
            p.k_v * signed_sqrt(pb - p.p_t, dl),
        )
    } else {
        (
            p.k_v * u * signed_sqrt_slope(pa - p.p_t, dl),
            p.k_v * signed_sqrt(pa - p.p_t, dl),
            -p.k_v * u * signed_sqrt_slope(p.p_s - pb, dl),
            p.k_v * signed_sqrt(p.p_s - pb, dl),
        )
    };
    let (qa, qb) = valve_flows(p, state);
    let ql = leakage_flow(p, state);
    let ka = p.beta / va;
    let kb = p.beta / vb;
    let ra = ka * (qa - p.area_a * ydot - ql);
    let rb = kb * (p.area_b * ydot - qb + ql);
    let mut row_a = [ka * (qa_pa - p.c_l), ka * p.c_l, ka * qa_u * u_free];
    let mut row_b = [kb * p.c_l, kb * (-qb_pb - p.c_l), -kb * qb_u * u_free];
    let mut ya = -ra * dva / va;
    let mut yb = -rb * dvb / vb;
    let mut yda = -ka * p.area_a;
    let mut ydb = kb * p.area_b;
    // Cavitation limit: rate * w(p) for falling rates.
    let limit =
        |rate: f64, pres: f64, row: &mut [f64; 3], dy: &mut f64, dyd: &mut f64, i: usize| {
            if rate < 0.0 {
                let x = (pres - P_VAPOUR) / CAVITATION_BAND;
                let w = x.clamp(0.0, 1.0);
                for v in row.iter_mut() {
                    *v *= w;
                }
                *dy *= w;
                *dyd *= w;
                if x > 0.0 && x < 1.0 {
                    row[i] += rate / CAVITATION_BAND;
                }
            }
        };
    limit(ra, pa, &mut row_a, &mut ya, &mut yda, 0);
    limit(rb, pb, &mut row_b, &mut yb, &mut ydb, 1);
    let cmd_free = if u_cmd.abs() <= 1.0 { 1.0 } else { 0.0 };

    // Force partials.
    let mut f_y = 0.0;
    let mut f_yd = -p.c_v - p.f_c / p.v_s / (ydot / p.v_s).cosh().powi(2);
    let stop = |d: f64, ddot: f64| {
        let ramp = (d / END_STOP_DAMPING_RAMP).min(1.0);
        let n = p.k_stop * d + p.c_stop * ramp * ddot;
        if n <= 0.0 {
            (0.0, 0.0)
        } else {
            let dramp = if d < END_STOP_DAMPING_RAMP {
                1.0 / END_STOP_DAMPING_RAMP
            } else {
                0.0
            };
            (p.k_stop + p.c_stop * dramp * ddot, p.c_stop * ramp)
        }
    };
    if y > p.y_max {
        let (dn_dd, dn_dv) = stop(y - p.y_max, ydot);
        f_y -= dn_dd;
        f_yd -= dn_dv;
    } else if y < p.y_min {
        let (dn_dd, dn_dv) = stop(p.y_min - y, -ydot);
        f_y -= dn_dd;
        f_yd -= dn_dv;
    }
    ActuatorJacobian {
        d_state: [row_a, row_b, [0.0, 0.0, -1.0 / p.t_v]],
        d_y: [ya, yb, 0.0],
        d_ydot: [yda, ydb, 0.0],
        d_ucmd: [0.0, 0.0, cmd_free / p.t_v],
        force_d_state: [
            if pa > 0.0 { p.area_a } else { 0.0 },
            if pb > 0.0 { -p.area_b } else { 0.0 },
            0.0,
        ],
        force_d_y: f_y,
        force_d_ydot: f_yd,
    }
}

/// Available forces `(extend, retract)` in N, both positive, model.md 7b
/// (friction aside): `extend = p_S A_A - p_T A_B`,
/// `retract = p_S A_B - p_T A_A`.
#[inline]
pub fn available_force(p: &HydraulicParams) -> (f64, f64) {
    (
        p.p_s * p.area_a - p.p_t * p.area_b,
        p.p_s * p.area_b - p.p_t * p.area_a,
    )
}

/// Signed force ratio (model.md 7b): `F / extend` for `F >= 0`,
/// `F / retract` for `F < 0` (negative), so `|ratio| <= 1` is feasible and a
/// plan keeps `|ratio| <= limits.force_margin`.
#[inline]
pub fn force_ratio(p: &HydraulicParams, f: f64) -> f64 {
    let (ext, ret) = available_force(p);
    if f >= 0.0 { f / ext } else { f / ret }
}

/// Chamber pressures `(p_A, p_B)` in Pa that give the pressure force
/// `f_pressure = A_A p_A - A_B p_B` (N) with the return side at
/// `back_pressure` (Pa), model.md 7b: for `f >= 0` chamber A carries the
/// load, `p_B = back_pressure`, `p_A = (f + A_B p_back) / A_A`; for `f < 0`
/// chamber B does, `p_A = back_pressure`, `p_B = (A_A p_back - f) / A_B`.
///
/// `f_pressure` is the force the oil must provide: a required cylinder force
/// `F` at stroke rate `y'` needs `F + friction_force(y')`.
#[inline]
pub fn pressures_for_force(p: &HydraulicParams, f_pressure: f64, back_pressure: f64) -> (f64, f64) {
    if f_pressure >= 0.0 {
        (
            (f_pressure + p.area_b * back_pressure) / p.area_a,
            back_pressure,
        )
    } else {
        (
            back_pressure,
            (p.area_a * back_pressure - f_pressure) / p.area_b,
        )
    }
}

/// The state `[p_A, p_B, u]` that holds the static force `f` (N) at stroke
/// `y` (m) at rest (`y' = 0`, `u_cmd = u`), with all derivatives zero.
///
/// The pressures provide `f - F_stop(y, 0)` (no friction at rest).
///
/// - No leakage (`C_L = 0`): the valve is centred (`u = 0`), the loaded
///   chamber carries the load and the other sits at tank pressure `p_T`
///   ([`pressures_for_force`] with `back_pressure = p_T`): the trapped state
///   of a centred zero-lap valve after a load-holding stop.
/// - With leakage (`C_L > 0`): the leak `Q_L = C_L (p_A - p_B)` must be fed
///   through both edges at one spool offset `u`. Equal edge flows need equal
///   edge pressure drops, so the chambers settle at the bridge pressures
///   `p_A + p_B = p_S + p_T`, `A_A p_A - A_B p_B = f`, and
///   `u = Q_L / (K_v s(dp_edge))`, `dp_edge = p_S - p_A` (for `p_A >= p_B`)
///   or `p_S - p_B`. A PD loop can hold this only with `u` as feed-forward.
///
/// # Errors
/// [`Error::Infeasible`] when `f` is not holdable (`|force_ratio| >= 1` or,
/// with leakage, a spool offset beyond `[-1, 1]`), [`Error::Numerical`] for a
/// non-finite `f` or `y`.
pub fn holding_state(p: &HydraulicParams, f: f64, y: f64) -> Result<ActuatorState> {
    if !f.is_finite() || !y.is_finite() {
        return Err(Error::Numerical(format!(
            "holding state for force {f} N at stroke {y} m"
        )));
    }
    let fp = f - end_stop_force(p, y, 0.0);
    let ratio = force_ratio(p, fp);
    if ratio.abs() >= 1.0 {
        return Err(Error::Infeasible(format!(
            "holding force {fp:.0} N is {:.1} % of the cylinder's available force",
            100.0 * ratio.abs()
        )));
    }
    if p.c_l == 0.0 {
        let (pa, pb) = pressures_for_force(p, fp, p.p_t);
        return Ok([pa, pb, 0.0]);
    }
    let sum = p.p_s + p.p_t;
    let pa = (fp + p.area_b * sum) / (p.area_a + p.area_b);
    let pb = sum - pa;
    let ql = p.c_l * (pa - pb);
    let edge = if pa >= pb { p.p_s - pa } else { p.p_s - pb };
    let u = ql / (p.k_v * signed_sqrt(edge, p.dp_laminar));
    if !u.is_finite() || u.abs() > 1.0 {
        return Err(Error::Infeasible(format!(
            "holding force {fp:.0} N needs spool {u:.3} to feed the leakage"
        )));
    }
    Ok([pa, pb, u])
}

/// Oil-column stiffness of the cylinder in N/m at stroke `y` (model.md 5c):
/// `k_oil = beta (A_A^2 / V_A + A_B^2 / V_B)` (both chambers sealed, spool
/// closed, adiabatic: `dp = -beta dV / V`).
#[inline]
pub fn oil_stiffness(p: &HydraulicParams, y: f64) -> f64 {
    let (va, vb) = chamber_volumes(p, y);
    p.beta * (p.area_a * p.area_a / va + p.area_b * p.area_b / vb)
}

/// Joint stiffness in N m/rad that the oil column gives joint `i` (model.md
/// 5c): `k_alpha = r^2 k_oil(y)`, `r` the moment arm (m) at the pose.
#[inline]
pub fn joint_stiffness(p: &HydraulicParams, y: f64, r: f64) -> f64 {
    r * r * oil_stiffness(p, y)
}

/// Hydraulic power balance of one cylinder at one instant, all in W.
///
/// With `Q_P` the flow from the supply line (through P->A for `u >= 0`,
/// P->B for `u < 0`) and `Q_T` the flow to tank, the identity
/// `pump - tank = throttle + leakage + mechanical + compression` holds, where
/// `compression = sum_c p_c V_c p_c' / beta` is the rate of work done on the
/// oil by compressing it (use the unlimited pressure rates; the cavitation
/// limit of [`derivatives`] is not part of it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerFlows {
    /// `p_S Q_P`, supplied by the pump.
    pub pump: f64,
    /// `p_T Q_T`, returned to tank.
    pub tank: f64,
    /// `sum_edges Q dp >= 0`, dissipated in the two open valve edges.
    pub throttle: f64,
    /// `Q_L (p_A - p_B) >= 0`, dissipated in the internal leak.
    pub leakage: f64,
    /// `(A_A p_A - A_B p_B) y'`, delivered to the piston by the oil.
    pub mechanical: f64,
}

/// Power flows of one cylinder at `state` and stroke rate `y'` (m/s), see
/// [`PowerFlows`].
#[inline]
pub fn power_flows(p: &HydraulicParams, state: &ActuatorState, ydot: f64) -> PowerFlows {
    let [pa, pb, u] = *state;
    let (qa, qb) = valve_flows(p, state);
    let (q_pump, q_tank, throttle) = if sat_spool(u) >= 0.0 {
        (qa, qb, qa * (p.p_s - pa) + qb * (pb - p.p_t))
    } else {
        (-qb, -qa, -qb * (p.p_s - pb) - qa * (pa - p.p_t))
    };
    let ql = leakage_flow(p, state);
    // make-up (X > 0) draws from the tank, relief (X < 0) returns to it;
    // either dissipates |X (p_T - p)| in its valve
    let (xa, xb) = auxiliary_flows(p, pa, pb);
    let q_tank = q_tank - xa - xb;
    let throttle = throttle + xa * (p.p_t - pa) + xb * (p.p_t - pb);
    PowerFlows {
        pump: p.p_s * q_pump,
        tank: p.p_t * q_tank,
        throttle,
        leakage: ql * (pa - pb),
        mechanical: (p.area_a * pa - p.area_b * pb) * ydot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cylinder of interface.md's example boom, link A.
    fn spec() -> (CylinderSpec, HydraulicsSpec) {
        let cyl = CylinderSpec {
            parent_point: [0.6, -1.2],
            link_point: [2.6, -0.35],
            length_range: [2.2, 4.1],
            bore_mm: 220.0,
            rod_mm: 140.0,
            dead_volume_l: [1.5, 1.5],
            valve_flow_lpm: 120.0,
            valve_dp_bar: 10.0,
            valve_time_constant: 0.06,
            friction_viscous: 2.0e4,
            friction_coulomb: 0.0,
            friction_smoothing_speed: 0.005,
            leakage: 0.0,
            moving_mass: 180.0,
            max_speed: None,
            counterbalance: None,
        };
        (cyl, HydraulicsSpec::default())
    }

    /// The cylinder with the spool alone (no [`CircuitValves`]).
    fn params() -> HydraulicParams {
        let mut p = with_circuit();
        p.circuit = CircuitValves::default();
        p
    }

    /// The cylinder with the default load check, make-up and relief valves.
    fn with_circuit() -> HydraulicParams {
        let (c, h) = spec();
        HydraulicParams::from_spec(&c, &h, "link 1 \"A\"").unwrap()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    #[test]
    fn unit_conversion() {
        let p = params();
        let pi = std::f64::consts::PI;
        assert!(rel(p.area_a, pi * 0.11 * 0.11) < 1e-14);
        assert!(rel(p.area_b, pi * (0.11 * 0.11 - 0.07 * 0.07)) < 1e-14);
        assert!(rel(p.v_a0, 1.5e-3) < 1e-14);
        assert!(rel(p.q_n, 2.0e-3) < 1e-14);
        assert!(rel(p.k_v, 2.0e-3 / 1.0e6_f64.sqrt()) < 1e-14);
        assert_eq!(p.p_s, 320.0e5);
        assert_eq!(p.p_t, 3.0e5);
        assert_eq!(p.beta, 1.2e9);
        assert_eq!((p.y_min, p.y_max), (2.2, 4.1));
    }

    #[test]
    fn bad_spec_is_an_input_error() {
        let (mut c, h) = spec();
        c.rod_mm = 230.0;
        let e = HydraulicParams::from_spec(&c, &h, "link 1 \"A\"").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("rod_mm") && e.to_string().contains("link 1"));
        let (mut c, h) = spec();
        c.length_range = [3.0, 2.0];
        assert!(HydraulicParams::from_spec(&c, &h, "x").is_err());
        let (mut c, h) = spec();
        c.valve_time_constant = f64::NAN;
        assert!(HydraulicParams::from_spec(&c, &h, "x").is_err());
        let (c, mut h) = spec();
        h.tank_bar = 400.0;
        let e = HydraulicParams::from_spec(&c, &h, "x").unwrap_err();
        assert!(e.to_string().contains("tank_bar"));
    }

    #[test]
    fn volumes_follow_stroke() {
        let p = params();
        let (va, vb) = chamber_volumes(&p, 3.0);
        assert!(rel(va, 1.5e-3 + p.area_a * 0.8) < 1e-14);
        assert!(rel(vb, 1.5e-3 + p.area_b * 1.1) < 1e-14);
        // Far into the stops the volumes stay positive.
        let (va, _) = chamber_volumes(&p, 1.0);
        assert!(rel(va, 0.1 * p.v_a0) < 1e-14);
    }

    /// Blocked cylinder (u = 0, no leakage): p_A' = -beta A_A y' / V_A,
    /// p_B' = beta A_B y' / V_B.
    #[test]
    fn blocked_cylinder_pressure_rate() {
        let p = params();
        let (y, yd) = (3.1, 0.07);
        let s = [150e5, 40e5, 0.0];
        let d = derivatives(&p, &s, y, yd, 0.0);
        let va = 1.5e-3 + p.area_a * (y - 2.2);
        let vb = 1.5e-3 + p.area_b * (4.1 - y);
        assert!(rel(d[0], -1.2e9 * p.area_a * yd / va) < 1e-12);
        assert!(rel(d[1], 1.2e9 * p.area_b * yd / vb) < 1e-12);
        assert_eq!(d[2], 0.0);
    }

    /// Fixed stroke, open valve: p' = beta Q / V with Q the orifice flow.
    #[test]
    fn inflow_at_fixed_stroke() {
        let p = params();
        let y = 2.9;
        let s = [100e5, 50e5, 0.4];
        let d = derivatives(&p, &s, y, 0.0, 0.4);
        let qa = p.k_v * 0.4 * (320e5_f64 - 100e5).sqrt();
        let qb = p.k_v * 0.4 * (50e5_f64 - 3e5).sqrt();
        let va = 1.5e-3 + p.area_a * 0.7;
        let vb = 1.5e-3 + p.area_b * 1.2;
        assert!(rel(d[0], 1.2e9 * qa / va) < 1e-12);
        assert!(rel(d[1], -1.2e9 * qb / vb) < 1e-12);
        assert_eq!(d[2], 0.0);
        // Retracting spool: A drains to tank, B fills from supply.
        let s = [100e5, 50e5, -0.3];
        let d = derivatives(&p, &s, y, 0.0, -0.3);
        let qa = -p.k_v * 0.3 * (100e5_f64 - 3e5).sqrt();
        let qb = -p.k_v * 0.3 * (320e5_f64 - 50e5).sqrt();
        assert!(rel(d[0], 1.2e9 * qa / va) < 1e-12);
        assert!(rel(d[1], -1.2e9 * qb / vb) < 1e-12);
    }

    #[test]
    fn spool_lag() {
        let p = params();
        let d = derivatives(&p, &[1e6, 1e6, 0.2], 3.0, 0.0, 0.8);
        assert!(rel(d[2], 0.6 / 0.06) < 1e-12);
        // Saturated command.
        let d = derivatives(&p, &[1e6, 1e6, 0.2], 3.0, 0.0, 7.0);
        assert!(rel(d[2], 0.8 / 0.06) < 1e-12);
        assert!(sat_spool(f64::NAN).is_nan());
        assert_eq!(sat_spool(-3.0), -1.0);
    }

    /// Turbulent law away from dp = 0, continuous C^1 transition at
    /// dp = dp_l and through dp = 0.
    #[test]
    fn valve_law_and_regularisation() {
        let dl = DP_LAMINAR;
        for dp in [1.0e5, 2.0e5, 10e5, 317e5] {
            assert!(rel(signed_sqrt(dp, dl), dp.sqrt()) < 1e-15);
            assert!(rel(signed_sqrt(-dp, dl), -dp.sqrt()) < 1e-15);
        }
        // Continuity and slope at the transition.
        let h = 1e-3;
        let (lo, hi) = (signed_sqrt(dl - h, dl), signed_sqrt(dl + h, dl));
        assert!((hi - lo).abs() < 1.01 * 2.0 * h * 0.5 / dl.sqrt());
        let slope_in = (signed_sqrt(dl, dl) - signed_sqrt(dl - 1.0, dl)) / 1.0;
        assert!(rel(slope_in, 0.5 / dl.sqrt()) < 1e-4);
        // Through zero: odd, continuous, finite slope 5 / (4 sqrt(dp_l)).
        assert_eq!(signed_sqrt(0.0, dl), 0.0);
        let e = 1e-3;
        let s = signed_sqrt(e, dl);
        assert!(rel(s, 1.25 * e / dl.sqrt()) < 1e-9);
        assert_eq!(signed_sqrt(-e, dl), -s);
        // Monotonic across the band.
        let mut prev = f64::NEG_INFINITY;
        for k in -300..=300 {
            let v = signed_sqrt(k as f64 * 1e3, dl);
            assert!(v > prev);
            prev = v;
        }

        // Valve flows: Q = K_v u sqrt(dp) away from the band.
        let p = params();
        let (qa, qb) = valve_flows(&p, &[200e5, 80e5, 0.6]);
        assert!(rel(qa, p.k_v * 0.6 * 120e5_f64.sqrt()) < 1e-14);
        assert!(rel(qb, p.k_v * 0.6 * 77e5_f64.sqrt()) < 1e-14);
        // Continuous through p_A = p_S.
        let (q1, _) = valve_flows(&p, &[320e5 - 1.0, 80e5, 0.6]);
        let (q2, _) = valve_flows(&p, &[320e5 + 1.0, 80e5, 0.6]);
        assert!(q1 > 0.0 && q2 < 0.0 && (q1 - q2).abs() < 2.0 * 0.6 * p.k_v * 1.25 / 316.0);
        // Continuous through u = 0.
        let (a1, b1) = valve_flows(&p, &[200e5, 80e5, 1e-9]);
        let (a2, b2) = valve_flows(&p, &[200e5, 80e5, -1e-9]);
        // |Q| <= K_v |u| sqrt(p_S) on either side of u = 0.
        let bound = p.k_v * 1e-9 * 320e5_f64.sqrt();
        assert!([a1, a2, b1, b2].iter().all(|q| q.abs() < bound));
        assert!(a1 > 0.0 && a2 < 0.0 && b1 > 0.0 && b2 < 0.0);
        assert_eq!(valve_flows(&p, &[200e5, 80e5, 0.0]), (0.0, 0.0));
    }

    /// Holding state: force exactly F, all derivatives zero.
    #[test]
    fn holding_state_is_equilibrium() {
        let p = params();
        let y = 3.3;
        for f in [8.0e5, 1.0, 0.0, -2.5e5, 0.8 * available_force(&p).0] {
            let s = holding_state(&p, f, y).unwrap();
            assert!((force(&p, &s, y, 0.0) - f).abs() < 1e-9 * f.abs().max(1.0));
            assert_eq!(s[2], 0.0);
            assert_eq!(derivatives(&p, &s, y, 0.0, 0.0), [0.0, 0.0, 0.0]);
            // The unloaded chamber is at tank pressure.
            if f >= 0.0 {
                assert_eq!(s[1], p.p_t);
            } else {
                assert_eq!(s[0], p.p_t);
            }
        }
        assert_eq!(
            holding_state(&p, 1.01 * available_force(&p).0, y)
                .unwrap_err()
                .exit_code(),
            3
        );
        assert_eq!(
            holding_state(&p, -1.01 * available_force(&p).1, y)
                .unwrap_err()
                .exit_code(),
            3
        );
        assert_eq!(holding_state(&p, f64::NAN, y).unwrap_err().exit_code(), 4);
    }

    /// With leakage the holding spool offset feeds the leak exactly.
    #[test]
    fn holding_state_with_leakage() {
        let mut p = params();
        p.c_l = 1.0e-12; // 0.06 l/min per 10 bar
        let y = 3.0;
        for f in [9.0e5, -3.0e5, 0.0] {
            let s = holding_state(&p, f, y).unwrap();
            assert!((force(&p, &s, y, 0.0) - f).abs() < 1e-9 * f.abs().max(1.0));
            assert!(rel(s[0] + s[1], p.p_s + p.p_t) < 1e-14);
            let d = derivatives(&p, &s, y, 0.0, s[2]);
            let scale = p.beta / 1e-3 * p.c_l * 1e7; // rate of a 100 bar leak
            assert!(
                d[0].abs() < 1e-9 * scale && d[1].abs() < 1e-9 * scale,
                "{d:?}"
            );
            assert_eq!(d[2], 0.0);
            assert_eq!(s[2].signum(), (s[0] - s[1]).signum());
        }
    }

    /// Oil stiffness = -dF/dy of a sealed cylinder. The pressures of the
    /// sealed chambers follow from dp = -beta dV/V in closed form,
    /// p(V) = p0 - beta ln(V/V0); F is differenced over y.
    #[test]
    fn oil_stiffness_is_sealed_force_gradient() {
        let p = params();
        let (pa0, pb0) = (150e5, 30e5);
        for y0 in [2.3, 2.9, 3.6, 4.0] {
            let (va0, vb0) = chamber_volumes(&p, y0);
            let f = |y: f64| {
                let (va, vb) = chamber_volumes(&p, y);
                let pa = pa0 - p.beta * (va / va0).ln();
                let pb = pb0 - p.beta * (vb / vb0).ln();
                force(&p, &[pa, pb, 0.0], y, 0.0)
            };
            let h = 1e-6;
            let k_fd = -(f(y0 + h) - f(y0 - h)) / (2.0 * h);
            assert!(rel(k_fd, oil_stiffness(&p, y0)) < 1e-6, "y {y0}");
            assert!(rel(joint_stiffness(&p, y0, -0.7), 0.49 * oil_stiffness(&p, y0)) < 1e-14);
        }
    }

    /// Same stiffness from the actuator's own pressure rates: integrate the
    /// blocked cylinder over a small stroke (RK4) and difference the force.
    #[test]
    fn oil_stiffness_from_integrated_rates() {
        let p = params();
        let y0 = 3.2;
        let s0 = [150e5, 30e5, 0.0];
        let (yd, dt, n) = (0.01, 1e-5, 100); // 10 um stroke
        let mut s = s0;
        let mut y = y0;
        for _ in 0..n {
            let k1 = derivatives(&p, &s, y, yd, 0.0);
            let s2 = [s[0] + 0.5 * dt * k1[0], s[1] + 0.5 * dt * k1[1], 0.0];
            let k2 = derivatives(&p, &s2, y + 0.5 * dt * yd, yd, 0.0);
            let s3 = [s[0] + 0.5 * dt * k2[0], s[1] + 0.5 * dt * k2[1], 0.0];
            let k3 = derivatives(&p, &s3, y + 0.5 * dt * yd, yd, 0.0);
            let s4 = [s[0] + dt * k3[0], s[1] + dt * k3[1], 0.0];
            let k4 = derivatives(&p, &s4, y + dt * yd, yd, 0.0);
            for i in 0..2 {
                s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            y += dt * yd;
        }
        let dy = y - y0;
        let k = -(pressure_force(&p, &s) - pressure_force(&p, &s0)) / dy;
        assert!(rel(k, oil_stiffness(&p, y0 + 0.5 * dy)) < 1e-5);
    }

    /// A chamber emptied hard never goes below vapour pressure, and the
    /// force uses max(p, 0).
    #[test]
    fn vapour_pressure_clamp() {
        let p = params();
        // Blocked valve, rod pulled out at 0.5 m/s: chamber A expands.
        let mut s = [20e5, 20e5, 0.0];
        let mut y = 2.5;
        let (yd, dt) = (0.5, 1e-6);
        let mut min_pa = f64::INFINITY;
        for _ in 0..20_000 {
            let d = derivatives(&p, &s, y, yd, 0.0);
            s[0] += dt * d[0];
            s[1] += dt * d[1];
            y += dt * yd;
            min_pa = min_pa.min(s[0]);
        }
        assert!(min_pa >= 0.0, "p_A went to {min_pa}");
        assert!(s[0] < 0.01e5, "p_A {}", s[0]);
        // Retracting spool also cannot pull B below zero, and an overshoot
        // below zero is pushed back up and exerts no pull.
        let d = derivatives(&p, &[-1e4, -2e4, -1.0], 3.0, 0.8, -1.0);
        assert!(d[0] >= 0.0 && d[1] >= 0.0);
        assert_eq!(pressure_force(&p, &[-1e4, -2e4, 0.0]), 0.0);
        assert_eq!(force(&p, &[-1e4, 10e5, 0.0], 3.0, 0.0), -p.area_b * 10e5);
    }

    /// Blocked spool, chamber A expanding at the stroke rate `yd` (m/s) for
    /// `n` steps of `dt`: the least and the last `p_A` (Pa), explicit Euler
    /// on the actuator's own rates.
    fn expand_blocked(
        p: &HydraulicParams,
        s0: ActuatorState,
        yd: f64,
        dt: f64,
        n: usize,
    ) -> (f64, f64, f64) {
        let (mut s, mut y) = (s0, 2.5);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..n {
            let d = derivatives(p, &s, y, yd, 0.0);
            s[0] += dt * d[0];
            s[1] += dt * d[1];
            y += dt * yd;
            lo = lo.min(s[0]);
            hi = hi.max(s[0]);
        }
        (lo, hi, s[0])
    }

    /// A closed chamber expanding at half the nominal flow is refilled by
    /// its make-up check from the 3 bar tank line: it never falls below
    /// `p_T - p_cr - dp(Q)` and settles where `K_mu sqrt(dp) = A_A y'`
    /// (`dp = MAKEUP_FULL_FLOW_DP / 4` at half of `Q_N`); without the valve
    /// it empties to the vapour floor.
    #[test]
    fn makeup_check_holds_an_expanding_chamber_near_tank() {
        let p = with_circuit();
        let (p_cr, k_mu) = p.circuit.makeup.unwrap();
        assert!(rel(p_cr, 0.5e5) < 1e-12 && rel(k_mu, p.q_n / 2e5_f64.sqrt()) < 1e-12);
        let yd = 0.5 * p.q_n / p.area_a;
        let (lo, _, last) = expand_blocked(&p, [20e5, 20e5, 0.0], yd, 1e-6, 400_000);
        let dp = (p.area_a * yd / k_mu).powi(2);
        assert!(rel(dp, 0.25 * MAKEUP_FULL_FLOW_DP) < 1e-12);
        let steady = p.p_t - p_cr - dp;
        assert!(lo > steady - 1e3, "least p_A {lo}, steady {steady}");
        assert!((last - steady).abs() < 1e3, "p_A {last}, steady {steady}");
        // the same without the make-up valve: at the floor
        let (lo, _, _) = expand_blocked(&params(), [20e5, 20e5, 0.0], yd, 1e-6, 400_000);
        assert!(lo < 0.01e5, "{lo}");
    }

    /// A closed chamber compressed at the nominal flow is capped by its port
    /// relief within the override: it cracks (rises past `p_rel`), never
    /// passes `(1 + RELIEF_OVERRIDE) p_rel`, and settles where the relief
    /// passes `A_A |y'|`.
    #[test]
    fn port_relief_caps_a_compressed_chamber() {
        let p = with_circuit();
        let (p_rel, k_rel) = p.circuit.relief.unwrap();
        assert!(rel(p_rel, 1.25 * p.p_s) < 1e-12 && rel(k_rel, p.k_v) < 1e-12);
        let yd = -p.q_n / p.area_a;
        let (_, hi, last) = expand_blocked(&p, [300e5, 20e5, 0.0], yd, 1e-6, 200_000);
        assert!(
            hi > p_rel && hi < (1.0 + RELIEF_OVERRIDE) * p_rel,
            "{hi} {p_rel}"
        );
        let (xa, _) = auxiliary_flows(&p, last, 20e5);
        assert!(rel(-xa, p.q_n) < 1e-3, "relief flow {xa} against {}", p.q_n);
        // without it the oil column takes the whole stroke
        let (_, hi, _) = expand_blocked(&params(), [300e5, 20e5, 0.0], yd, 1e-6, 200_000);
        assert!(hi > 1.5 * p_rel, "{hi}");
    }

    /// The load check: a chamber above the supply does not discharge into
    /// it when the spool opens it there; below the supply (past the check's
    /// onset) the edge flows as without it.
    #[test]
    fn load_check_blocks_flow_back_into_the_supply() {
        let (p, bare) = (with_circuit(), params());
        assert!(p.circuit.load_check);
        // retracting spool, B at 400 bar against a 320 bar supply
        let s = [50e5, 400e5, -0.5];
        assert_eq!(valve_flows(&p, &s).1, 0.0);
        assert!(valve_flows(&bare, &s).1 > 0.0);
        // extending, A above the supply
        let s = [330e5, 40e5, 0.5];
        assert_eq!(valve_flows(&p, &s).0, 0.0);
        assert!(valve_flows(&bare, &s).0 < 0.0);
        // below the supply by more than the onset: unchanged
        for s in [[200e5, 80e5, 0.6], [90e5, 140e5, -0.4]] {
            assert_eq!(valve_flows(&p, &s), valve_flows(&bare, &s));
        }
        // C^1 through dp = 0 and at the onset
        let f = |dp: f64| check_sqrt(dp, DP_LAMINAR);
        assert_eq!(f(0.0), 0.0);
        assert!(f(1.0) < 1e-9 && f(1.0) > 0.0);
        for x in [0.5 * CHECK_ONSET, CHECK_ONSET, DP_LAMINAR] {
            let h = 1.0;
            let (l, r) = ((f(x) - f(x - h)) / h, (f(x + h) - f(x)) / h);
            assert!(
                (l - r).abs() < 1e-3 * l.abs().max(r.abs()),
                "slope at {x}: {l} {r}"
            );
        }
        assert!(rel(f(2.0 * DP_LAMINAR), (2.0 * DP_LAMINAR).sqrt()) < 1e-15);
    }

    /// Keys: `port_relief_bar = 0` and `makeup_valves = false` remove the
    /// valves, a relief at or below the supply is refused.
    #[test]
    fn circuit_valve_keys() {
        let (c, mut h) = spec();
        h.port_relief_bar = Some(0.0);
        h.makeup_valves = false;
        h.load_check = false;
        let p = HydraulicParams::from_spec(&c, &h, "l").unwrap();
        assert_eq!(p.circuit, CircuitValves::default());
        h.port_relief_bar = Some(400.0);
        h.makeup_cracking_bar = 1.0;
        h.makeup_valves = true;
        let p = HydraulicParams::from_spec(&c, &h, "l").unwrap();
        assert_eq!(p.circuit.relief.unwrap().0, 400e5);
        assert_eq!(p.circuit.makeup.unwrap().0, 1e5);
        h.port_relief_bar = Some(h.supply_bar);
        let e = HydraulicParams::from_spec(&c, &h, "l").unwrap_err();
        assert!(e.to_string().contains("port_relief_bar"), "{e}");
    }

    #[test]
    fn friction_and_end_stops() {
        let mut p = params();
        p.f_c = 5000.0;
        let s = [100e5, 20e5, 0.0];
        let fp = p.area_a * 100e5 - p.area_b * 20e5;
        let yd = 0.01;
        let expect = fp - 2.0e4 * yd - 5000.0 * (yd / 0.005_f64).tanh();
        assert!(rel(force(&p, &s, 3.0, yd), expect) < 1e-14);
        // Inside the range no stop force; continuous at contact.
        assert_eq!(end_stop_force(&p, 4.1, 0.3), 0.0);
        assert!(end_stop_force(&p, 4.1 + 1e-12, 0.3).abs() < 1.0);
        // Deep in the top stop: spring + damper push back.
        let d = 2e-3;
        let f = end_stop_force(&p, 4.1 + d, 0.05);
        assert!(rel(f, -(p.k_stop * d + p.c_stop * 0.05)) < 1e-9);
        // Bottom stop pushes outwards; a separating stop never pulls.
        assert!(rel(end_stop_force(&p, 2.2 - d, 0.0), p.k_stop * d) < 1e-9);
        assert!(end_stop_force(&p, 2.2 - 1e-5, 10.0) >= 0.0);
        // Full extending force holds the stop at 1 mm.
        assert!(rel(p.k_stop * END_STOP_PENETRATION, available_force(&p).0) < 1e-14);
    }

    /// Hand-computed: A_A = pi 0.11^2 = 0.03801327 m^2,
    /// A_B = pi (0.11^2 - 0.07^2) = 0.02261947 m^2,
    /// extend = 320e5 A_A - 3e5 A_B = 1,209,638.8 N,
    /// retract = 320e5 A_B - 3e5 A_A = 712,419.0 N.
    #[test]
    fn available_force_and_ratio() {
        let p = params();
        let (ext, ret) = available_force(&p);
        assert!((ext - 1_209_638.8).abs() < 0.1, "{ext}");
        assert!((ret - 712_419.0).abs() < 0.1, "{ret}");
        assert!((force_ratio(&p, 604_819.4) - 0.5).abs() < 1e-6);
        assert!((force_ratio(&p, -356_209.5) + 0.5).abs() < 1e-6);
        assert!((force_ratio(&p, -712_419.0) + 1.0).abs() < 1e-6);
        assert_eq!(force_ratio(&p, 0.0), 0.0);
    }

    #[test]
    fn pressures_for_force_give_force() {
        let p = params();
        let (pa, pb) = pressures_for_force(&p, 5.0e5, 8e5);
        assert_eq!(pb, 8e5);
        assert!(rel(p.area_a * pa - p.area_b * pb, 5.0e5) < 1e-14);
        let (pa, pb) = pressures_for_force(&p, -4.0e5, 8e5);
        assert_eq!(pa, 8e5);
        assert!(rel(p.area_a * pa - p.area_b * pb, -4.0e5) < 1e-14);
    }

    /// pump - tank = throttle + leakage + mechanical + compression, with the
    /// compression term from the actuator's own pressure rates (with and
    /// without the make-up and relief valves: a chamber below tank, one
    /// above the relief setting).
    #[test]
    fn power_balance() {
        power_balance_of(params());
        let p = with_circuit();
        let s = [1.0e5, 420e5, 0.3];
        let (xa, xb) = auxiliary_flows(&p, s[0], s[1]);
        assert!(xa > 0.0 && xb < 0.0, "{xa} {xb}");
        let pf = power_flows(&p, &s, 0.02);
        let d = derivatives(&p, &s, 3.0, 0.02, s[2]);
        let (va, vb) = chamber_volumes(&p, 3.0);
        let comp = s[0] * va * d[0] / p.beta + s[1] * vb * d[1] / p.beta;
        let rhs = pf.throttle + pf.leakage + pf.mechanical + comp;
        assert!(
            (pf.pump - pf.tank - rhs).abs() < 1e-9 * pf.pump.abs(),
            "{pf:?} {rhs}"
        );
        power_balance_of(p);
    }

    fn power_balance_of(mut p: HydraulicParams) {
        p.c_l = 2e-12;
        let cases = [
            ([180e5, 60e5, 0.7], 3.0, 0.05),
            ([90e5, 140e5, -0.4], 2.6, -0.08),
            ([250e5, 10e5, 0.2], 3.9, -0.02),
            ([330e5, 20e5, 0.5], 3.0, 0.01), // reversed P->A edge
        ];
        for (s, y, yd) in cases {
            let pf = power_flows(&p, &s, yd);
            let d = derivatives(&p, &s, y, yd, s[2]);
            let (va, vb) = chamber_volumes(&p, y);
            let comp = s[0] * va * d[0] / p.beta + s[1] * vb * d[1] / p.beta;
            let lhs = pf.pump - pf.tank;
            let rhs = pf.throttle + pf.leakage + pf.mechanical + comp;
            assert!(
                (lhs - rhs).abs() < 1e-9 * pf.pump.abs().max(1.0),
                "{lhs} {rhs}"
            );
            assert!(pf.throttle >= 0.0 && pf.leakage >= 0.0);
        }
        // Extending at u > 0 the pump delivers p_S * K_v u sqrt(p_S - p_A).
        let pf = power_flows(&p, &[180e5, 60e5, 0.7], 0.05);
        assert!(rel(pf.pump, 320e5 * p.k_v * 0.7 * 140e5_f64.sqrt()) < 1e-14);
        assert!(rel(pf.tank, 3e5 * p.k_v * 0.7 * 57e5_f64.sqrt()) < 1e-14);
    }

    /// The analytic Jacobian matches central differences of `derivatives`
    /// and `force`, including the laminar band, the cavitation band and an
    /// end stop.
    #[test]
    fn jacobian_matches_finite_differences() {
        let mut p = params();
        p.c_l = 3e-12;
        p.f_c = 4000.0;
        let cases: [(ActuatorState, f64, f64, f64); 6] = [
            ([180e5, 60e5, 0.7], 3.0, 0.05, 0.2),
            ([90e5, 140e5, -0.4], 2.6, -0.08, -0.9),
            ([319.6e5, 3.3e5, 0.3], 3.5, 0.01, 0.5), // both edges laminar
            ([0.3e5, 40e5, 0.0001], 3.0, 0.4, 0.0),  // A cavitating
            ([50e5, 20e5, 0.2], 4.1015, 0.02, 0.3),  // in the top stop, ramp done
            ([50e5, 20e5, -0.2], 2.19995, -0.01, 0.3), // bottom stop, damper ramp
        ];
        for (s, y, yd, uc) in cases {
            let j = jacobian(&p, &s, y, yd, uc);
            let d0 = |s: &ActuatorState, y: f64, yd: f64, uc: f64| derivatives(&p, s, y, yd, uc);
            let check = |name: &str, fd: f64, an: f64, scale: f64| {
                assert!(
                    (fd - an).abs() <= 1e-5 * scale.max(an.abs()),
                    "{name}: fd {fd} analytic {an} at {s:?}"
                );
            };
            let hs = [10.0, 10.0, 1e-7];
            for k in 0..3 {
                let (mut sp, mut sm) = (s, s);
                sp[k] += hs[k];
                sm[k] -= hs[k];
                let (a, b) = (d0(&sp, y, yd, uc), d0(&sm, y, yd, uc));
                for i in 0..3 {
                    let fd = (a[i] - b[i]) / (2.0 * hs[k]);
                    let scale = j.d_state[i].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                    check(&format!("d{i}/ds{k}"), fd, j.d_state[i][k], scale);
                }
                let fd = (force(&p, &sp, y, yd) - force(&p, &sm, y, yd)) / (2.0 * hs[k]);
                check(&format!("dF/ds{k}"), fd, j.force_d_state[k], 1.0);
            }
            let (hy, hv) = (1e-8, 1e-7);
            let (a, b) = (d0(&s, y + hy, yd, uc), d0(&s, y - hy, yd, uc));
            let (c, d) = (d0(&s, y, yd + hv, uc), d0(&s, y, yd - hv, uc));
            for i in 0..2 {
                check("d/dy", (a[i] - b[i]) / (2.0 * hy), j.d_y[i], j.d_y[i].abs());
                check(
                    "d/dyd",
                    (c[i] - d[i]) / (2.0 * hv),
                    j.d_ydot[i],
                    j.d_ydot[i].abs(),
                );
            }
            let fy = (force(&p, &s, y + hy, yd) - force(&p, &s, y - hy, yd)) / (2.0 * hy);
            let fv = (force(&p, &s, y, yd + hv) - force(&p, &s, y, yd - hv)) / (2.0 * hv);
            check("dF/dy", fy, j.force_d_y, p.k_stop * 1e-3);
            check("dF/dyd", fv, j.force_d_ydot, p.c_v);
            let e = d0(&s, y, yd, uc + 1e-7)[2] - d0(&s, y, yd, uc - 1e-7)[2];
            check("d/ducmd", e / 2e-7, j.d_ucmd[2], 1.0);
        }
        assert!(rel(signed_sqrt_slope(0.0, DP_LAMINAR), 1.25 / DP_LAMINAR.sqrt()) < 1e-15);
    }
}
