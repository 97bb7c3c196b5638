//! Seeded generator of plausible booms and tip paths, for testing the
//! planner and the pipeline on many problems.
//!
//! A boom: 3 to 6 sections, 15 to 60 m in total, built by editing the
//! embedded default boom (`src/config/default_boom.toml`) and validated as a
//! boom file is. Scaling laws, with `L` the total length (m) and `L_0 =
//! 39.6 m` the default's:
//!
//! * section lengths: the first longest, falling about 5 % per section, +-8 %;
//! * mass per metre `mu_i = 261 (L / L_0)^0.7 * 0.25^(i / (n-1))` kg/m
//!   (the default falls from 261 to 62 kg/m base to tip), +-10 %;
//! * `EI_i = 4e8 (L / L_0)^3 * 0.03^(i / (n-1))` N m^2, +-15 %;
//! * cylinder pins and stroke: the default's section of the same role
//!   (joint 1, or a fold joint) scaled by the section length, so the joint
//!   range the stroke allows is the default's (model.md 6: a uniformly
//!   scaled two-pin cylinder has the same angles); `joint_limits` the
//!   default's;
//! * bores: each cylinder holds the straight horizontal boom (all
//!   `alpha = 0`) and [`SIZING_POSES`] seeded poses in the joint box clear
//!   of the ground at [`SIZING_RATIO`] of its available force (`p_S A_A - p_T A_B`
//!   extending, `p_S A_B - p_T A_A` retracting, model.md 7b), rod 0.62 of the
//!   bore; valve flow, friction and dead volumes scale with the piston area.
//! * a counterbalance (load-holding) valve on every cylinder (interface.md
//!   `counterbalance`): setting [`COUNTERBALANCE_FACTOR`] times the highest
//!   holding pressure over the sizing poses (the load chamber's, the other
//!   at tank: `(F + p_T A_B) / A_A` pushing, `(|F| + p_T A_A) / A_B`
//!   pulling), pilot ratio 3 to 8 (drawn from
//!   the boom's seed apart from the stream that draws the boom and path, so
//!   the valves do not change the problems), the default pilot damping
//!   ([`crate::config::DEFAULT_PILOT_DAMPING`]).
//!
//! A path: a line, a column, a diagonal, a polyline with corners, an arc
//! about the base or a low path near the ground, inside the annulus
//! `0.35 R .. 0.85 R` about joint 1 (`R` the reach, the sum of the section
//! lengths) and above the clearance; or an infeasible one: out of reach,
//! unholdable (a heavy tip mass or a low supply pressure), below ground.
//!
//! Each feasible-looking problem is certified independently of the path-wide
//! SQP: at [`CERT_POINTS`] points along the path the previous point's pose
//! projected onto the point ([`crate::plan::ik::nearest_pose`]) or, where
//! that does not hold, the per-sample least-ratio search
//! ([`crate::plan::ik::least_ratio_pose`]) finds a pose with the static
//! tip on the point, inside every joint limit and the clearance, every
//! holding ratio within `limits.force_margin`, and each pose within
//! [`CERT_STEP`] of the previous one. Where that walk dead-ends (the branch
//! of the redundancy the first pose starts on runs into the joint box, a
//! jump or a pose past the margin), it backs up: the walk is retried from
//! [`BRANCH_STARTS`] other first poses on distinct branches (seeded starts
//! each polished by the least-ratio search alone), then backwards from as
//! many at the last point. Problems that fail the certificate are
//! [`Expect::Uncertified`]: neither feasible nor infeasible.

use crate::config::{BoomSpec, PerJoint, PointMass, default_boom};
use crate::model::Model;
use crate::plan::ik::{PlannerKind, PlannerSettings, least_ratio_pose, plan, walk_backed_up};
use crate::plan::path::{PathSpec, condition, resample_rounded};

/// Holding ratio each cylinder is sized for in the straight horizontal pose.
pub const SIZING_RATIO: f64 = 0.6;
/// Seeded poses (besides the straight horizontal one) the bores are sized over.
pub const SIZING_POSES: usize = 40;
/// Points along the path at which a problem is certified.
pub const CERT_POINTS: usize = 30;
/// rad, largest joint change between consecutive certified poses.
pub use crate::plan::ik::WALK_STEP as CERT_STEP;
/// Counterbalance setting over the highest holding pressure (1.3 is the
/// usual rule for load-holding valves).
pub const COUNTERBALANCE_FACTOR: f64 = 1.3;
/// Default boom's total section length (m).
const L0: f64 = 39.6;

/// What a path asks of the boom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A straight line in the workspace.
    Line,
    /// A vertical line (a wall or column pour).
    Column,
    /// A line at 30-60 degrees.
    Diagonal,
    /// Three or four waypoints with corners.
    Polyline,
    /// An arc about joint 1.
    Arc,
    /// A horizontal line near the ground.
    Low,
    /// Ends beyond the reach (infeasible).
    OutOfReach,
    /// A heavy tip mass or a low supply pressure (infeasible).
    Unholdable,
    /// Dips below the ground (infeasible).
    BelowGround,
}

impl Kind {
    /// Short name.
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Line => "line",
            Kind::Column => "column",
            Kind::Diagonal => "diagonal",
            Kind::Polyline => "polyline",
            Kind::Arc => "arc",
            Kind::Low => "low",
            Kind::OutOfReach => "out-of-reach",
            Kind::Unholdable => "unholdable",
            Kind::BelowGround => "below-ground",
        }
    }

    /// Whether the kind is meant to be refused.
    pub fn infeasible(&self) -> bool {
        matches!(
            self,
            Kind::OutOfReach | Kind::Unholdable | Kind::BelowGround
        )
    }
}

/// What the certificate says of a problem.
#[derive(Debug, Clone, PartialEq)]
pub enum Expect {
    /// A pose sequence holds the whole path (rad, one per certified point).
    Feasible(Vec<Vec<f64>>),
    /// Refused for a stated reason (geometry, or no pose the search found
    /// holds a point).
    Infeasible(String),
    /// Neither shown.
    Uncertified(String),
}

/// One generated problem.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Seed it was generated from.
    pub seed: u64,
    /// Path kind.
    pub kind: Kind,
    /// The boom (validated).
    pub spec: BoomSpec,
    /// m, tip waypoints (world frame).
    pub waypoints: Vec<[f64; 2]>,
    /// The certificate.
    pub expect: Expect,
    /// For a digitised problem ([`digitised`]): the clean waypoints the
    /// certificate holds for, and the digitiser's spacing and noise (m).
    pub digitiser: Option<Digitiser>,
}

/// How a digitised problem's waypoints were drawn from the clean path.
#[derive(Debug, Clone, PartialEq)]
pub struct Digitiser {
    /// m, the clean path's waypoints.
    pub clean: Vec<[f64; 2]>,
    /// m, spacing of the digitised points along the clean path.
    pub spacing: f64,
    /// m, standard deviation of the gaussian noise on x and on y.
    pub sigma: f64,
}

/// Problem `index` of seed `seed` ([`problem`]) with its path redigitised:
/// points every 0.05-0.5 m along the clean polyline (its corners included),
/// each moved by gaussian noise of 1-10 mm on x and y, drawn from a stream
/// of its own so the boom, the clean path and the certificate (on the clean
/// path) are those of [`problem`].
pub fn digitised(seed: u64, index: usize) -> crate::Result<Problem> {
    let mut p = problem(seed, index)?;
    let mut rng = Rng(p.seed ^ 0xd161_7153_0a15_e5ed);
    let spacing = rng.uniform(0.05, 0.5);
    let sigma = rng.uniform(0.001, 0.01);
    let mut gauss = || {
        let (u1, u2) = (rng.uniform(0.0, 1.0).max(1e-300), rng.uniform(0.0, 1.0));
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let clean = p.waypoints.clone();
    let mut w = Vec::new();
    for (k, seg) in clean.windows(2).enumerate() {
        let (a, b) = (seg[0], seg[1]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / spacing)
            .round()
            .max(1.0) as usize;
        for j in usize::from(k > 0)..=n {
            let f = j as f64 / n as f64;
            w.push([
                a[0] + f * (b[0] - a[0]) + sigma * gauss(),
                a[1] + f * (b[1] - a[1]) + sigma * gauss(),
            ]);
        }
    }
    p.waypoints = w;
    p.digitiser = Some(Digitiser {
        clean,
        spacing,
        sigma,
    });
    Ok(p)
}

/// splitmix64: a ten-line seeded generator keeps the problems reproducible
/// from their seed across versions without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[a, b)`.
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A boom from `seed` (module doc), validated as a boom file.
pub fn boom(seed: u64) -> crate::Result<BoomSpec> {
    let mut rng = Rng(seed ^ 0x5eed_b00e);
    boom_from(&mut rng, seed)
}

fn boom_from(rng: &mut Rng, seed: u64) -> crate::Result<BoomSpec> {
    let base = default_boom();
    let n = 3 + rng.below(4);
    let total = rng.uniform(15.0, 60.0);
    let s = total / L0;
    let w: Vec<f64> = (0..n)
        .map(|i| (1.0 - 0.05 * i as f64) * rng.uniform(0.92, 1.08))
        .collect();
    let wsum: f64 = w.iter().sum();
    let mut spec = base.clone();
    spec.name = format!("gen-{seed}-{n}x{total:.0}m");
    spec.base = [0.0, 3.0 * s.sqrt()];
    spec.links.clear();
    let names = ["A", "B", "C", "D", "E", "F"];
    for i in 0..n {
        let t = i as f64 / (n - 1) as f64;
        let len = total * w[i] / wsum;
        // Template: joint 1 from section A, fold joints from B.
        let tpl = &base.links[if i == 0 { 0 } else { 1 }];
        let mut l = tpl.clone();
        let k = len / tpl.length;
        l.name = names[i].to_string();
        l.length = len;
        // no [links.control]: the simulation derives the gains from this
        // boom (control::gains), as it does for a user's file without them
        l.control = None;
        l.mass = 261.0 * s.powf(0.7) * 0.25f64.powf(t) * rng.uniform(0.9, 1.1) * len;
        l.ei = 4.0e8 * s.powi(3) * 0.03f64.powf(t) * rng.uniform(0.85, 1.15);
        let hw = 0.12 * l.mass;
        l.point_masses = vec![
            PointMass {
                x: 0.04 * len,
                mass: 0.08 * l.mass,
            },
            PointMass {
                x: 0.85 * len,
                mass: 0.06 * l.mass,
            },
            PointMass { x: len, mass: hw },
        ];
        if i == n - 1 {
            l.point_masses.push(PointMass {
                x: len,
                mass: 180.0 * s,
            });
        }
        if let Some(c) = l.cylinder.as_mut() {
            c.parent_point = [k * c.parent_point[0], k * c.parent_point[1]];
            c.link_point = [k * c.link_point[0], k * c.link_point[1]];
            c.length_range = [k * c.length_range[0], k * c.length_range[1]];
        }
        spec.links.push(l);
    }
    spec.limits.joint_acceleration = PerJoint::List(
        (0..n)
            .map(|i| 0.1 + 0.2 * i as f64 / (n - 1) as f64)
            .collect(),
    );
    // Tolerances in proportion to the reach: RMS tip error 0.1 %, largest
    // 0.5 %, residual vibration 0.3 %.
    spec.check.max_rms_error = Some(1e-3 * total);
    spec.check.max_tip_error = Some(5e-3 * total);
    spec.check.max_residual = Some(3e-3 * total);
    size_bores(&mut spec, rng)?;
    spec.validate("generated boom")?;
    Ok(spec)
}

/// Size every bore so its cylinder holds the boom at [`SIZING_RATIO`] over
/// the stated part of the workspace: the straight horizontal boom and
/// [`SIZING_POSES`] seeded poses in the joint box with every joint above the
/// clearance (module doc). With `k = d_rod / d`, the piston area `A_A = |F|
/// / (rho (p_S - p_T (1 - k^2)))` pushing, `|F| / (rho (p_S (1 - k^2) -
/// p_T))` pulling, `F = tau_s,i / r_i(alpha_i)` (model.md 5, 6), the largest
/// over the poses.
fn size_bores(spec: &mut BoomSpec, rng: &mut Rng) -> crate::Result<()> {
    let model = Model::new(spec)?;
    let mut ws = crate::model::Workspace::new(&model);
    // the boom's own joint box (the bores do not depend on the planner's
    // joint margin)
    let mut set = PlannerSettings::from_spec(spec)?;
    let m = set.joint_margin;
    for l in &mut set.joint_limits {
        *l = [l[0] - m, l[1] + m];
    }
    let n = spec.links.len();
    let ps = spec.hydraulics.supply_bar * 1e5;
    let pt = spec.hydraulics.tank_bar * 1e5;
    let k = 0.62;
    let ymin = spec.ground_y + spec.clearance;
    let mut need = vec![0.0f64; n];
    // holding forces over the sizing poses (N, signed)
    let mut loads: Vec<Vec<f64>> = vec![Vec::new(); n];
    let mut poses = vec![vec![0.0; n]];
    for _ in 0..SIZING_POSES {
        poses.push(
            set.joint_limits
                .iter()
                .map(|l| rng.uniform(l[0], l[1]))
                .collect(),
        );
    }
    for a in &poses {
        let st = crate::model::statics::equilibrium(&model, &mut ws, a)?;
        let pts = crate::model::kinematics::joint_positions(&model, &st.z);
        if pts.iter().skip(1).any(|p| p[1] < ymin) {
            continue;
        }
        for (i, l) in spec.links.iter().enumerate() {
            let Some(c) = l.cylinder.as_ref() else {
                continue;
            };
            let f = st.torques[i] / c.geometry().moment_arm(a[i]);
            let per_area = if f >= 0.0 {
                ps - pt * (1.0 - k * k)
            } else {
                ps * (1.0 - k * k) - pt
            };
            need[i] = need[i].max(f.abs() / (SIZING_RATIO * per_area));
            loads[i].push(f);
        }
    }
    let mut valves = Rng(rng.0 ^ 0xcb_0a1e);
    let mut max_flow: f64 = 0.0;
    for (i, l) in spec.links.iter_mut().enumerate() {
        let Some(c) = l.cylinder.as_mut() else {
            continue;
        };
        let bore = (4.0 * need[i] / std::f64::consts::PI).sqrt().max(0.04);
        let a_ratio = (bore / (c.bore_mm * 1e-3)).powi(2);
        c.bore_mm = 1e3 * bore;
        c.rod_mm = 1e3 * k * bore;
        c.valve_flow_lpm *= a_ratio;
        c.friction_viscous *= a_ratio;
        c.friction_coulomb *= a_ratio;
        c.moving_mass *= a_ratio;
        c.dead_volume_l = [c.dead_volume_l[0] * a_ratio, c.dead_volume_l[1] * a_ratio];
        // Load chamber's holding pressure (model.md 7b), the other at tank.
        let aa = std::f64::consts::PI / 4.0 * bore * bore;
        let ab = aa * (1.0 - k * k);
        let p_hold = loads[i]
            .iter()
            .map(|&f| {
                if f >= 0.0 {
                    (f + pt * ab) / aa
                } else {
                    (-f + pt * aa) / ab
                }
            })
            .fold(pt, f64::max);
        c.counterbalance = Some(crate::config::CounterbalanceSpec {
            setting_bar: COUNTERBALANCE_FACTOR * p_hold * 1e-5,
            pilot_ratio: valves.uniform(3.0, 8.0),
            pilot_damping_s: crate::config::DEFAULT_PILOT_DAMPING,
            opening_band: crate::config::DEFAULT_OPENING_BAND,
        });
        max_flow = max_flow.max(c.valve_flow_lpm);
    }
    spec.hydraulics.pump_flow_lpm = max_flow;
    Ok(())
}

/// Path kinds in the order the generator cycles through them (every tenth
/// problem one of the infeasible kinds).
const FEASIBLE: [Kind; 6] = [
    Kind::Line,
    Kind::Column,
    Kind::Diagonal,
    Kind::Polyline,
    Kind::Arc,
    Kind::Low,
];
const INFEASIBLE: [Kind; 3] = [Kind::OutOfReach, Kind::Unholdable, Kind::BelowGround];

/// Problem number `index` of the set seeded by `seed`: a boom, a path and
/// its certificate (module doc). Every tenth is one of the infeasible kinds.
pub fn problem(seed: u64, index: usize) -> crate::Result<Problem> {
    let pseed = seed
        .wrapping_mul(0x1000_0000_01b3)
        .wrapping_add(index as u64);
    let mut rng = Rng(pseed);
    let kind = if index % 10 == 9 {
        INFEASIBLE[(index / 10) % 3]
    } else {
        FEASIBLE[rng.below(FEASIBLE.len())]
    };
    let mut spec = boom_from(&mut rng, pseed)?;
    let reach: f64 = spec.links.iter().map(|l| l.length).sum();
    let b = spec.base;
    let ymin = spec.ground_y + spec.clearance + 0.3;
    let inside = |p: [f64; 2]| {
        let d = (p[0] - b[0]).hypot(p[1] - b[1]);
        (0.35 * reach..=0.85 * reach).contains(&d) && p[1] >= ymin && p[0] > 0.0
    };
    let mut waypoints = Vec::new();
    for _ in 0..200 {
        waypoints = path_of(&mut rng, kind, b, reach, spec.ground_y + spec.clearance);
        let ok = match kind {
            Kind::OutOfReach | Kind::BelowGround => inside(waypoints[0]),
            _ => {
                waypoints.iter().all(|&p| inside(p))
                    && densified(&waypoints).iter().all(|&p| inside(p))
            }
        };
        if ok {
            break;
        }
        waypoints.clear();
    }
    if waypoints.is_empty() {
        return Err(crate::Error::input(
            "generator",
            format!(
                "problem {index} of seed {seed}: no {} path found inside the workspace",
                kind.name()
            ),
        ));
    }
    if kind == Kind::Unholdable {
        if rng.below(2) == 0 {
            let m: f64 = spec.links.iter().map(|l| l.mass).sum();
            let last = spec.links.last_mut().expect("at least three links");
            last.point_masses.push(PointMass {
                x: last.length,
                mass: 1.5 * m,
            });
        } else {
            spec.hydraulics.supply_bar *= 0.3;
        }
        spec.validate("generated boom")?;
    }
    let expect = certify(&spec, &waypoints, kind)?;
    Ok(Problem {
        seed: pseed,
        kind,
        spec,
        waypoints,
        expect,
        digitiser: None,
    })
}

/// Points every `R / 100` along the polyline (for the inside test).
fn densified(w: &[[f64; 2]]) -> Vec<[f64; 2]> {
    along(w, 60)
}

/// `count` points evenly spaced in arc length along the polyline `w`.
fn along(w: &[[f64; 2]], count: usize) -> Vec<[f64; 2]> {
    let seg: Vec<f64> = w
        .windows(2)
        .map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]))
        .collect();
    let total: f64 = seg.iter().sum();
    (0..count)
        .map(|j| {
            let mut s = total * j as f64 / (count - 1) as f64;
            for (i, &l) in seg.iter().enumerate() {
                if s <= l || i == seg.len() - 1 {
                    let u = if l > 0.0 { (s / l).min(1.0) } else { 0.0 };
                    return [
                        w[i][0] + u * (w[i + 1][0] - w[i][0]),
                        w[i][1] + u * (w[i + 1][1] - w[i][1]),
                    ];
                }
                s -= l;
            }
            w[w.len() - 1]
        })
        .collect()
}

fn path_of(rng: &mut Rng, kind: Kind, b: [f64; 2], reach: f64, floor: f64) -> Vec<[f64; 2]> {
    let polar = |rng: &mut Rng, r0: f64, r1: f64| {
        let r = rng.uniform(r0, r1) * reach;
        let a = rng.uniform(-0.6, 1.3);
        [b[0] + r * a.cos(), b[1] + r * a.sin()]
    };
    let line = |p: [f64; 2], ang: f64, len: f64| [p[0] + len * ang.cos(), p[1] + len * ang.sin()];
    match kind {
        Kind::Line => {
            let p = polar(rng, 0.4, 0.8);
            let ang = rng.uniform(0.0, std::f64::consts::TAU);
            vec![p, line(p, ang, rng.uniform(0.1, 0.4) * reach)]
        }
        Kind::Column => {
            let p = polar(rng, 0.4, 0.8);
            let len = rng.uniform(0.1, 0.35) * reach;
            vec![
                p,
                [
                    p[0],
                    p[1] + len * if rng.below(2) == 0 { 1.0 } else { -1.0 },
                ],
            ]
        }
        Kind::Diagonal => {
            let p = polar(rng, 0.4, 0.8);
            let ang = rng.uniform(0.52, 1.05) + if rng.below(2) == 0 { 0.0 } else { 1.57 };
            vec![p, line(p, ang, rng.uniform(0.1, 0.35) * reach)]
        }
        Kind::Polyline => {
            let mut w = vec![polar(rng, 0.4, 0.8)];
            for _ in 0..2 + rng.below(2) {
                let ang = rng.uniform(0.0, std::f64::consts::TAU);
                let p = line(w[w.len() - 1], ang, rng.uniform(0.08, 0.2) * reach);
                w.push(p);
            }
            w
        }
        Kind::Arc => {
            let r = rng.uniform(0.45, 0.8) * reach;
            let a0 = rng.uniform(-0.3, 0.9);
            let span = rng.uniform(0.3, 0.8) * if rng.below(2) == 0 { 1.0 } else { -1.0 };
            (0..13)
                .map(|j| {
                    let a = a0 + span * j as f64 / 12.0;
                    [b[0] + r * a.cos(), b[1] + r * a.sin()]
                })
                .collect()
        }
        Kind::Low => {
            let y = floor + rng.uniform(0.5, 1.5);
            let x0 = rng.uniform(0.4, 0.6) * reach;
            let x1 =
                x0 + rng.uniform(0.1, 0.25) * reach * if rng.below(2) == 0 { 1.0 } else { -1.0 };
            vec![[x0, y], [x1, y]]
        }
        Kind::OutOfReach => {
            let p = polar(rng, 0.5, 0.7);
            let a = (p[1] - b[1]).atan2(p[0] - b[0]);
            vec![
                p,
                [b[0] + 1.1 * reach * a.cos(), b[1] + 1.1 * reach * a.sin()],
            ]
        }
        Kind::BelowGround => {
            let p = polar(rng, 0.4, 0.7);
            vec![
                p,
                [
                    p[0] + rng.uniform(-0.1, 0.1) * reach,
                    -1.0 - rng.uniform(0.0, 2.0),
                ],
            ]
        }
        Kind::Unholdable => {
            let p = polar(rng, 0.5, 0.8);
            vec![
                p,
                line(p, rng.uniform(0.0, std::f64::consts::TAU), 0.2 * reach),
            ]
        }
    }
}

/// The certificate of a problem (module doc).
fn certify(spec: &BoomSpec, waypoints: &[[f64; 2]], kind: Kind) -> crate::Result<Expect> {
    let reach: f64 = spec.links.iter().map(|l| l.length).sum();
    let b = spec.base;
    match kind {
        Kind::OutOfReach => {
            let d = waypoints
                .iter()
                .map(|p| (p[0] - b[0]).hypot(p[1] - b[1]))
                .fold(0.0, f64::max);
            return Ok(Expect::Infeasible(format!(
                "{d:.3} m from the base, the boom is {reach:.3} m long"
            )));
        }
        Kind::BelowGround => {
            let y = waypoints.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
            return Ok(Expect::Infeasible(format!(
                "the path reaches y = {y:.3} m, ground_y = {:.3} m",
                spec.ground_y
            )));
        }
        _ => {}
    }
    let model = Model::new(spec)?;
    let set = PlannerSettings::from_spec(spec)?;
    let pts = along(waypoints, CERT_POINTS);
    // Forward from the least-ratio pose at the first point (the search the
    // planner's first pose uses); where that dead-ends on the branch it
    // started on, backed up to other branches of the redundancy, forwards
    // from other first poses, then backwards from poses at the far end. An
    // unholdable kind stops at its first unholdable point.
    let first = least_ratio_pose(&model, &set, pts[0], &[], 24, 0);
    let poses = walk_backed_up(
        &model,
        &set,
        &pts,
        first,
        |pass| branch_starts(&set, pass),
        |d| d.unholdable.is_some() && kind == Kind::Unholdable,
        set.force_margin,
    );
    match poses {
        Ok(poses) => Ok(finish(kind, poses)),
        Err(dead) => match &dead.unholdable {
            Some(why) if kind == Kind::Unholdable => Ok(Expect::Infeasible(why.clone())),
            _ => Ok(Expect::Uncertified(format!(
                "{} (and from {} other starts at either end)",
                dead.why,
                2 * BRANCH_STARTS
            ))),
        },
    }
}

/// Other starts of a certificate that dead-ended: seeded starts in the
/// joint box at the back-up pass `pass`.
const BRANCH_STARTS: usize = 8;

/// [`BRANCH_STARTS`] seeded starts (rad) in the joint box for the back-up
/// pass `pass` (infinite bounds read as `[-pi, pi]`); the walk keeps those
/// whose least-ratio pose is within the margin on a branch of its own.
fn branch_starts(set: &PlannerSettings, pass: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng(0x5eed_0000 + pass);
    (0..BRANCH_STARTS)
        .map(|_| {
            set.joint_limits
                .iter()
                .map(|l| {
                    let lo = if l[0].is_finite() {
                        l[0]
                    } else {
                        -std::f64::consts::PI
                    };
                    let hi = if l[1].is_finite() {
                        l[1]
                    } else {
                        std::f64::consts::PI
                    };
                    rng.uniform(lo, hi)
                })
                .collect()
        })
        .collect()
}

/// The certificate's verdict on a complete pose sequence.
fn finish(kind: Kind, poses: Vec<Vec<f64>>) -> Expect {
    if kind == Kind::Unholdable {
        return Expect::Uncertified(
            "unholdable kind, but every point has a pose within the margin".into(),
        );
    }
    Expect::Feasible(poses)
}

/// The heavy variant's band of the bottleneck ratio: the largest over the
/// path of the least worst-cylinder holding ratio any pose reaches there
/// ([`heavy_problem`]), below `limits.force_margin` (0.85).
pub const HEAVY_RATIO: [f64; 2] = [0.70, 0.84];

/// Problem `index` of seed `seed` with its loads near the cylinders'
/// limits: the same boom and path as [`problem`] (infeasible kinds are
/// returned unchanged), then, from a stream of their own (so [`problem`]'s
/// problems do not change), in half the problems a tip mass of 5-30 % of
/// the boom's, and the supply pressure set so the path's bottleneck (at
/// each of [`CERT_POINTS`] points the least worst-cylinder ratio any pose
/// reaches, [`least_ratio_pose`] from the certificate's pose and 12 seeded
/// starts; the largest over the points) is a target drawn in
/// [`HEAVY_RATIO`] (by bisection between the tank pressure and the boom's
/// own supply: the variant never raises the supply; a tip mass whose
/// bottleneck at the boom's supply is above the target is halved, at most
/// three times, then dropped). The counterbalance settings are raised to
/// [`COUNTERBALANCE_FACTOR`] times the holding pressure of those poses
/// where that is higher, and the problem certified again.
pub fn heavy_problem(seed: u64, index: usize) -> crate::Result<Problem> {
    let mut p = problem(seed, index)?;
    if p.kind.infeasible() {
        return Ok(p);
    }
    let mut rng = Rng(p.seed ^ 0x4ea5_1ead);
    let target = rng.uniform(HEAVY_RATIO[0], HEAVY_RATIO[1]);
    if rng.below(2) == 0 {
        let m: f64 = p.spec.links.iter().map(|l| l.mass).sum();
        let frac = rng.uniform(0.05, 0.3);
        let last = p.spec.links.last_mut().expect("at least three links");
        last.point_masses.push(PointMass {
            x: last.length,
            mass: frac * m,
        });
        p.spec.name.push_str("-tip");
    }
    p.spec.name.push_str("-heavy");
    let pts = along(&p.waypoints, CERT_POINTS);
    let mut seeds: Vec<Vec<f64>> = match certify(&p.spec, &p.waypoints, p.kind)? {
        Expect::Feasible(poses) => poses,
        _ => Vec::new(),
    };
    let supply = p.spec.hydraulics.supply_bar;
    let mut forces = least_forces(&p.spec, &pts, &mut seeds)?;
    // A tip mass that alone needs more than the target is halved (at most
    // three times, then dropped): the variant lowers the supply pressure,
    // never raises it.
    for pass in 0..4 {
        if forces.is_empty()
            || bottleneck(&p.spec, &forces)? <= target
            || !p.spec.name.contains("-tip")
        {
            break;
        }
        let last = p.spec.links.last_mut().expect("at least three links");
        if pass == 3 {
            last.point_masses.pop();
            p.spec.name = p.spec.name.replace("-tip", "");
        } else {
            last.point_masses.last_mut().expect("the tip mass").mass *= 0.5;
        }
        forces = least_forces(&p.spec, &pts, &mut seeds)?;
    }
    if !forces.is_empty() && bottleneck(&p.spec, &forces)? < target {
        // The ratio falls monotonically with the supply pressure: bisect
        // between the tank pressure and the boom's own supply.
        let tank = p.spec.hydraulics.tank_bar;
        let (mut lo, mut hi) = (tank + 1.0, supply);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            p.spec.hydraulics.supply_bar = mid;
            if bottleneck(&p.spec, &forces)? > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        p.spec.hydraulics.supply_bar = hi;
    }
    // Counterbalance settings above the holding pressures of those poses.
    let pt = p.spec.hydraulics.tank_bar * 1e5;
    for fs in &forces {
        for &(i, f) in fs {
            let Some(c) = p.spec.links[i].cylinder.as_mut() else {
                continue;
            };
            let aa = std::f64::consts::PI / 4.0 * (c.bore_mm * 1e-3).powi(2);
            let ab = aa - std::f64::consts::PI / 4.0 * (c.rod_mm * 1e-3).powi(2);
            let hold = if f >= 0.0 {
                (f + pt * ab) / aa
            } else {
                (-f + pt * aa) / ab
            };
            if let Some(cb) = c.counterbalance.as_mut() {
                cb.setting_bar = cb.setting_bar.max(COUNTERBALANCE_FACTOR * hold * 1e-5);
            }
        }
    }
    p.spec.validate("generated boom")?;
    p.expect = certify(&p.spec, &p.waypoints, p.kind)?;
    Ok(p)
}

/// Cylinder forces (N, signed; joint, force) of the least-ratio pose at
/// every point of `pts` (from `seeds[k]` where given, and 12 seeded starts;
/// `seeds` is updated to the poses found). The statics do not depend on
/// the supply pressure.
fn least_forces(
    spec: &BoomSpec,
    pts: &[[f64; 2]],
    seeds: &mut Vec<Vec<f64>>,
) -> crate::Result<Vec<Vec<(usize, f64)>>> {
    let model = Model::new(spec)?;
    let set = PlannerSettings::from_spec(spec)?;
    let mut ws = crate::model::Workspace::new(&model);
    let cyl = crate::hydraulics::cylinders(spec)?;
    seeds.resize(pts.len(), Vec::new());
    let mut out = Vec::with_capacity(pts.len());
    for (k, &pt) in pts.iter().enumerate() {
        let from: Vec<Vec<f64>> = Some(seeds[k].clone())
            .filter(|a| !a.is_empty())
            .into_iter()
            .collect();
        let Some(l) = least_ratio_pose(&model, &set, pt, &from, 12, k as u64) else {
            continue;
        };
        let st = crate::model::statics::equilibrium(&model, &mut ws, &l.alpha)?;
        out.push(
            cyl.iter()
                .enumerate()
                .filter_map(|(i, c)| {
                    let c = c.as_ref()?;
                    Some((i, st.torques[i] / c.geometry.moment_arm(l.alpha[i])))
                })
                .collect(),
        );
        seeds[k] = l.alpha;
    }
    Ok(out)
}

/// The largest over the points of the worst holding ratio of the forces
/// `forces` ([`least_forces`]) at `spec`'s supply pressure.
fn bottleneck(spec: &BoomSpec, forces: &[Vec<(usize, f64)>]) -> crate::Result<f64> {
    let cyl = crate::hydraulics::cylinders(spec)?;
    Ok(forces
        .iter()
        .map(|fs| {
            fs.iter()
                .map(|&(i, f)| {
                    let c = cyl[i].as_ref().expect("a cylinder");
                    let (ext, ret) = crate::hydraulics::actuator::available_force(&c.params);
                    if f >= 0.0 { f / ext } else { -f / ret }
                })
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max))
}

impl Problem {
    /// The boom as a boom file (TOML).
    pub fn boom_toml(&self) -> crate::Result<String> {
        toml::to_string(&self.spec)
            .map_err(|e| crate::Error::input("generator", format!("boom to TOML: {e}")))
    }

    /// The path as a `path.csv` (columns `x,y`, m).
    pub fn path_csv(&self) -> String {
        let mut s = match &self.digitiser {
            None => format!(
                "# generated: seed {}, {}\nx,y\n",
                self.seed,
                self.kind.name()
            ),
            Some(d) => format!(
                "# generated: seed {}, {}, digitised every {:.3} m with {:.1} mm noise\nx,y\n",
                self.seed,
                self.kind.name(),
                d.spacing,
                1e3 * d.sigma
            ),
        };
        for p in &self.waypoints {
            s.push_str(&format!("{:.6},{:.6}\n", p[0], p[1]));
        }
        s
    }

    /// m, the reach (sum of the section lengths).
    pub fn reach(&self) -> f64 {
        self.spec.links.iter().map(|l| l.length).sum()
    }

    /// Condition the path (`planner.path_tolerance`), resample it at
    /// `planner.resample` (as `solve` does) and plan it with the flex
    /// planner.
    pub fn plan(&self) -> crate::Result<(Vec<[f64; 2]>, crate::plan::ik::Plan)> {
        let model = Model::new(&self.spec)?;
        let set = PlannerSettings::from_spec(&self.spec)?;
        let ps = PathSpec {
            waypoints: self.waypoints.clone(),
            t: None,
            phi: None,
            warnings: Vec::new(),
            lines: (0..self.waypoints.len() as u64).map(|i| i + 3).collect(),
        };
        let ps = condition(&ps, self.spec.planner.path_tolerance);
        let rs = resample_rounded(
            &ps,
            self.spec.planner.resample,
            crate::plan::path::Rounding::from_spec(&self.spec.planner),
        )?;
        let pl = plan(
            &model,
            &rs.points,
            None,
            &rs.waypoint_index,
            &set,
            PlannerKind::Flex,
        )?;
        Ok((rs.points, pl))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::ik::{step, walk};

    #[test]
    fn booms_are_valid_and_in_the_stated_ranges() {
        for seed in 0..20 {
            let b = boom(seed).unwrap();
            let n = b.links.len();
            assert!((3..=6).contains(&n));
            let total: f64 = b.links.iter().map(|l| l.length).sum();
            assert!((15.0..=60.0).contains(&total), "{total}");
            let mpm: Vec<f64> = b.links.iter().map(|l| l.mass / l.length).collect();
            assert!(mpm[n - 1] < mpm[0]);
            assert!(b.links[n - 1].ei < b.links[0].ei);
            // Every cylinder has a load-holding valve set above the load
            // chamber's pressure holding the straight boom where that is a
            // sizing pose (clear of the ground; model.md 5, 7b).
            let model = Model::new(&b).unwrap();
            let mut ws = crate::model::Workspace::new(&model);
            let st = crate::model::statics::equilibrium(&model, &mut ws, &vec![0.0; n]).unwrap();
            let sized = crate::model::kinematics::joint_positions(&model, &st.z)
                .iter()
                .skip(1)
                .all(|p| p[1] >= b.ground_y + b.clearance);
            for (i, l) in b.links.iter().enumerate() {
                let c = l.cylinder.as_ref().unwrap();
                let cb = c.counterbalance.expect("a counterbalance valve");
                assert!((3.0..=8.0).contains(&cb.pilot_ratio), "{}", cb.pilot_ratio);
                let f = st.torques[i] / c.geometry().moment_arm(0.0);
                let aa = std::f64::consts::PI / 4.0 * (c.bore_mm * 1e-3).powi(2);
                let ab = aa - std::f64::consts::PI / 4.0 * (c.rod_mm * 1e-3).powi(2);
                let p_hold = if f >= 0.0 { f / aa } else { -f / ab } * 1e-5;
                assert!(
                    (!sized || cb.setting_bar >= 1.3 * p_hold)
                        && cb.setting_bar < 1.3 * b.hydraulics.supply_bar,
                    "seed {seed} cylinder {i}: setting {} bar, holding {p_hold} bar",
                    cb.setting_bar
                );
            }
            // The boom file round-trips through TOML and validates.
            let text = toml::to_string(&b).unwrap();
            let back = crate::config::parse_boom(&text, "gen").unwrap();
            assert_eq!(back.links.len(), n);
        }
    }

    #[test]
    fn certificate_follows_the_path_from_the_previous_pose() {
        // Seed 1, problem 26 (an arc): the least-ratio search from the
        // previous pose jumps to another branch (0.53 rad at point 14),
        // while the previous pose projected onto the point holds; the
        // planner plans it within the bar (worst ratio 0.67, steps of at
        // most 0.005 rad).
        let p = problem(1, 26).unwrap();
        let Expect::Feasible(poses) = &p.expect else {
            panic!("problem 26: {:?}", p.expect);
        };
        assert_eq!(poses.len(), CERT_POINTS);
        assert!(poses.windows(2).all(|w| step(&w[0], &w[1]) <= CERT_STEP));
        assert!(p.plan().is_ok());
    }

    #[test]
    fn certificate_backs_up_from_a_dead_end() {
        // The walk from the least-ratio first pose dead-ends on these; the
        // back-up to other branches certifies them, every step within the
        // bound and every pose inside the joint limits.
        let mut found = Vec::new();
        for i in 0..20 {
            let p = problem(1, i).unwrap();
            let Expect::Feasible(poses) = &p.expect else {
                continue;
            };
            let model = Model::new(&p.spec).unwrap();
            let set = PlannerSettings::from_spec(&p.spec).unwrap();
            let pts = along(&p.waypoints, CERT_POINTS);
            let first = least_ratio_pose(&model, &set, pts[0], &[], 24, 0);
            if walk(&model, &set, &pts, first, set.force_margin).is_ok() {
                continue;
            }
            assert_eq!(poses.len(), CERT_POINTS);
            assert!(poses.windows(2).all(|w| step(&w[0], &w[1]) <= CERT_STEP));
            for a in poses {
                for (x, l) in a.iter().zip(&set.joint_limits) {
                    assert!(*x >= l[0] - 1e-9 && *x <= l[1] + 1e-9);
                }
            }
            found.push(i);
        }
        // Seed 1: problem 18 (and 41, 47, 48, 52, 54 further on).
        assert_eq!(found, [18]);
    }

    #[test]
    fn heavy_variant_puts_the_bottleneck_in_its_band() {
        // Seed 4 problem 0 (a 3-section boom): the supply lowered from 350
        // bar so the least worst-cylinder ratio the path needs is in the
        // band, the problem still certified.
        let plain = problem(4, 0).unwrap();
        let p = heavy_problem(4, 0).unwrap();
        assert_eq!(p.waypoints, plain.waypoints);
        assert!(p.spec.hydraulics.supply_bar < plain.spec.hydraulics.supply_bar);
        let Expect::Feasible(poses) = &p.expect else {
            panic!("{:?}", p.expect);
        };
        let mut seeds = poses.clone();
        let pts = along(&p.waypoints, CERT_POINTS);
        let f = least_forces(&p.spec, &pts, &mut seeds).unwrap();
        let b = bottleneck(&p.spec, &f).unwrap();
        assert!(
            (HEAVY_RATIO[0]..=HEAVY_RATIO[1]).contains(&b),
            "bottleneck {b}"
        );
        // At the boom's own supply the same path needs clearly less.
        assert!(bottleneck(&plain.spec, &f).unwrap() < b - 0.02);
    }

    #[test]
    fn generation_is_reproducible() {
        let a = problem(7, 3).unwrap();
        let b = problem(7, 3).unwrap();
        assert_eq!(a.waypoints, b.waypoints);
        assert_eq!(a.spec, b.spec);
    }
}
