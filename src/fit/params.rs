//! Fitted parameters (interface.md "fit"): `ei`, `damping`, `bulk_modulus`,
//! `valve_flow`, `friction`, `tip_mass`; per link as `ei.2` (1-based), or
//! all links scaled together by one factor as `ei`.
//!
//! Parameters stay physical: each is fitted as `theta`, the logarithm of the
//! factor applied to the file's value (`v = v_0 e^theta`, always positive),
//! bounded to `theta in [ln 0.05, ln 20]`; `tip_mass` (an added point mass at
//! the last link's tip, kg, which may start at 0) as `m = theta m_ref` with
//! `m_ref` the last link's own mass and `theta in [0, 5]`.

use crate::config::{BoomSpec, PointMass};
use crate::{Error, Result};

/// Bounds of a log factor: the file's value divided or multiplied by 20.
pub const LOG_FACTOR_BOUND: f64 = 2.995_732_273_553_991; // ln 20

/// Largest added tip mass, in units of the last link's mass.
pub const TIP_MASS_MAX: f64 = 5.0;

/// What a parameter changes in the boom file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// `links.ei` (N m^2).
    Ei,
    /// `links.damping_ratio` (-).
    Damping,
    /// `hydraulics.bulk_modulus_bar` (bar).
    BulkModulus,
    /// `links.cylinder.valve_flow_lpm` (L/min).
    ValveFlow,
    /// `links.cylinder.friction_viscous` (N s/m) and `friction_coulomb` (N),
    /// scaled together.
    Friction,
    /// Added point mass at the last link's tip (kg).
    TipMass,
}

impl ParamKind {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "ei" => ParamKind::Ei,
            "damping" => ParamKind::Damping,
            "bulk_modulus" => ParamKind::BulkModulus,
            "valve_flow" => ParamKind::ValveFlow,
            "friction" => ParamKind::Friction,
            "tip_mass" => ParamKind::TipMass,
            _ => return None,
        })
    }

    /// Name in `--params`.
    pub fn name(self) -> &'static str {
        match self {
            ParamKind::Ei => "ei",
            ParamKind::Damping => "damping",
            ParamKind::BulkModulus => "bulk_modulus",
            ParamKind::ValveFlow => "valve_flow",
            ParamKind::Friction => "friction",
            ParamKind::TipMass => "tip_mass",
        }
    }

    /// Unit of the reported value of a per-link (or single) parameter.
    pub fn unit(self) -> &'static str {
        match self {
            ParamKind::Ei => "N m^2",
            ParamKind::Damping => "-",
            ParamKind::BulkModulus => "bar",
            ParamKind::ValveFlow => "L/min",
            ParamKind::Friction => "N s/m",
            ParamKind::TipMass => "kg",
        }
    }

    fn per_link(self) -> bool {
        matches!(
            self,
            ParamKind::Ei | ParamKind::Damping | ParamKind::ValveFlow | ParamKind::Friction
        )
    }

    fn needs_cylinder(self) -> bool {
        matches!(self, ParamKind::ValveFlow | ParamKind::Friction)
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// As given (`ei`, `ei.2`, `bulk_modulus`).
    pub name: String,
    /// What it changes.
    pub kind: ParamKind,
    /// 0-based link for a per-link parameter; `None`: one factor for all
    /// links (or the single quantity).
    pub link: Option<usize>,
    /// kg, `m_ref` of `tip_mass` (1 otherwise).
    pub scale: f64,
}

impl Param {
    /// Bounds of `theta`.
    pub fn bounds(&self) -> (f64, f64) {
        match self.kind {
            ParamKind::TipMass => (0.0, TIP_MASS_MAX),
            _ => (-LOG_FACTOR_BOUND, LOG_FACTOR_BOUND),
        }
    }

    /// Whether the reported value is a factor on the file's values (a
    /// scale for all links) rather than a physical value.
    pub fn is_factor(&self) -> bool {
        self.link.is_none() && self.kind.per_link()
    }

    /// The reported value at `theta` for the boom `base` (the file's): the
    /// factor `e^theta` for all-link scales, the physical value otherwise.
    pub fn value(&self, base: &BoomSpec, theta: f64) -> f64 {
        match (self.kind, self.link) {
            (ParamKind::TipMass, _) => theta * self.scale,
            (_, None) if self.is_factor() => theta.exp(),
            (ParamKind::BulkModulus, _) => base.hydraulics.bulk_modulus_bar * theta.exp(),
            (k, Some(i)) => base_value(base, k, i) * theta.exp(),
            _ => theta.exp(),
        }
    }

    /// Derivative of [`Param::value`] by `theta` (standard errors by the
    /// delta method).
    pub fn value_slope(&self, base: &BoomSpec, theta: f64) -> f64 {
        match self.kind {
            ParamKind::TipMass => self.scale,
            _ => self.value(base, theta),
        }
    }

    /// Unit of the reported value.
    pub fn unit(&self) -> &'static str {
        if self.is_factor() {
            "factor"
        } else {
            self.kind.unit()
        }
    }
}

fn base_value(spec: &BoomSpec, kind: ParamKind, i: usize) -> f64 {
    let l = &spec.links[i];
    match kind {
        ParamKind::Ei => l.ei,
        ParamKind::Damping => l.damping_ratio,
        ParamKind::ValveFlow => l.cylinder.as_ref().map_or(0.0, |c| c.valve_flow_lpm),
        ParamKind::Friction => l.cylinder.as_ref().map_or(0.0, |c| c.friction_viscous),
        ParamKind::BulkModulus => spec.hydraulics.bulk_modulus_bar,
        ParamKind::TipMass => 0.0,
    }
}

/// Parse `--params` (comma separated) for the boom `spec`.
///
/// # Errors
/// [`Error::Usage`] naming the entry: unknown name, link out of range, a
/// link without a cylinder for `valve_flow`/`friction`, a parameter given
/// twice (`ei` with `ei.2`), or a file value of 0 that a factor cannot move.
pub fn parse_params(text: &str, spec: &BoomSpec) -> Result<Vec<Param>> {
    let n = spec.links.len();
    let mut out: Vec<Param> = Vec::new();
    let usage = |m: String| Error::Usage(format!("--params: {m}"));
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (kname, link) = match item.split_once('.') {
            Some((k, l)) => {
                let j: usize = l
                    .parse()
                    .ok()
                    .filter(|j| (1..=n).contains(j))
                    .ok_or_else(|| usage(format!("`{item}`: link `{l}` is not one of 1..{n}")))?;
                (k, Some(j - 1))
            }
            None => (item, None),
        };
        let kind = ParamKind::parse(kname).ok_or_else(|| {
            usage(format!(
                "`{item}` is not a parameter (ei, damping, bulk_modulus, valve_flow, friction, \
                 tip_mass; per link as ei.2)"
            ))
        })?;
        if link.is_some() && !kind.per_link() {
            return Err(usage(format!("`{item}`: {kname} is not per link")));
        }
        if out
            .iter()
            .any(|p| p.kind == kind && (p.link.is_none() || link.is_none() || p.link == link))
        {
            return Err(usage(format!("`{item}` overlaps another entry of {kname}")));
        }
        let links: Vec<usize> = match link {
            Some(j) => vec![j],
            None if kind.per_link() => (0..n)
                .filter(|&j| !kind.needs_cylinder() || spec.links[j].cylinder.is_some())
                .collect(),
            None => vec![],
        };
        for &j in &links {
            if kind.needs_cylinder() && spec.links[j].cylinder.is_none() {
                return Err(usage(format!("`{item}`: link {} has no cylinder", j + 1)));
            }
        }
        let zero = match kind {
            ParamKind::TipMass => false,
            ParamKind::BulkModulus => spec.hydraulics.bulk_modulus_bar <= 0.0,
            _ => links.is_empty() || links.iter().all(|&j| base_value(spec, kind, j) <= 0.0),
        };
        if zero {
            return Err(usage(format!(
                "`{item}`: the boom file's value is 0; the fit scales it, so give a start \
                 value > 0 in the file"
            )));
        }
        let scale = if kind == ParamKind::TipMass {
            spec.links[n - 1].mass.max(1.0)
        } else {
            1.0
        };
        out.push(Param {
            name: item.to_string(),
            kind,
            link,
            scale,
        });
    }
    if out.is_empty() {
        return Err(usage("no parameter named".into()));
    }
    Ok(out)
}

/// The boom `base` with the parameters set to `theta`.
pub fn apply(base: &BoomSpec, params: &[Param], theta: &[f64]) -> BoomSpec {
    let mut s = base.clone();
    let n = s.links.len();
    for (p, &th) in params.iter().zip(theta) {
        let f = th.exp();
        let links: Vec<usize> = match p.link {
            Some(j) => vec![j],
            None => (0..n).collect(),
        };
        match p.kind {
            ParamKind::BulkModulus => s.hydraulics.bulk_modulus_bar *= f,
            ParamKind::TipMass => {
                let m = th * p.scale;
                if m > 0.0 {
                    let l = &mut s.links[n - 1];
                    l.point_masses.push(PointMass {
                        x: l.length,
                        mass: m,
                    });
                }
            }
            kind => {
                for j in links {
                    let l = &mut s.links[j];
                    match kind {
                        ParamKind::Ei => l.ei *= f,
                        ParamKind::Damping => l.damping_ratio *= f,
                        ParamKind::ValveFlow => {
                            if let Some(c) = l.cylinder.as_mut() {
                                c.valve_flow_lpm *= f;
                            }
                        }
                        ParamKind::Friction => {
                            if let Some(c) = l.cylinder.as_mut() {
                                c.friction_viscous *= f;
                                c.friction_coulomb *= f;
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::default_boom;

    #[test]
    fn parses_and_applies() {
        let b = default_boom();
        let p = parse_params("ei.2, damping,bulk_modulus,tip_mass", &b).unwrap();
        assert_eq!(p.len(), 4);
        assert_eq!(p[0].link, Some(1));
        let s = apply(&b, &p, &[0.1f64.ln_1p(), 2f64.ln(), 0.0, 0.5]);
        assert!((s.links[1].ei / b.links[1].ei - 1.1).abs() < 1e-12);
        assert_eq!(s.links[0].ei, b.links[0].ei);
        assert!((s.links[3].damping_ratio / b.links[3].damping_ratio - 2.0).abs() < 1e-12);
        let last = s.links.last().unwrap().point_masses.last().unwrap();
        assert!((last.mass - 0.5 * b.links.last().unwrap().mass).abs() < 1e-9);
        assert!((p[0].value(&b, 0.0) - b.links[1].ei).abs() < 1e-6);
        assert!(!p[0].is_factor() && p[1].is_factor());
    }

    #[test]
    fn refuses_bad_lists() {
        let b = default_boom();
        for bad in ["ei,ei.2", "ei.9", "stiffness", "bulk_modulus.1", "", "ei.0"] {
            let e = parse_params(bad, &b).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad}");
        }
    }
}
