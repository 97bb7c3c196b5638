//! Unit tests of the boom file: parsing, error locations and validation.

use super::locate::line_col;
use super::validate::Checker;
use super::*;
use crate::Error;
use std::f64::consts::FRAC_PI_4;

fn msg(e: Error) -> String {
    match e {
        Error::Input { file, msg } => format!("{file}: {msg}"),
        other => panic!("expected an input error, got {other:?}"),
    }
}

/// A cylinder with `A = (1, 0)`, `B = (2, 0)`: `y^2 = 5 - 4 cos(alpha)`,
/// monotonic on `(0, pi)`, `y(alpha)` known in closed form.
fn simple_cylinder(lo: f64, hi: f64) -> CylinderSpec {
    let y = |a: f64| (5.0 - 4.0 * a.cos()).sqrt();
    let mut c = default_boom().links[0].cylinder.clone().unwrap();
    c.parent_point = [1.0, 0.0];
    c.link_point = [2.0, 0.0];
    c.length_range = [y(lo), y(hi)];
    c
}

#[test]
fn line_col_counts_lines_and_characters() {
    let t = "a = 1\nbé = 2\n  c = x\n";
    assert_eq!(line_col(t, 0), (1, 1));
    assert_eq!(line_col(t, 4), (1, 5));
    // "bé = 2": 'é' is two bytes; byte 6 is 'b', "=" at byte 10, char column 4.
    assert_eq!(line_col(t, 10), (2, 4));
    let x = t.find('x').unwrap();
    assert_eq!(line_col(t, x), (3, 7));
    assert_eq!(line_col(t, 10_000).0, 4);
}

#[test]
fn areas_are_circle_and_annulus() {
    let mut c = simple_cylinder(0.5, 2.0);
    c.bore_mm = 200.0;
    c.rod_mm = 100.0;
    assert!((c.area_a() - FRAC_PI_4 * 0.04).abs() < 1e-15);
    assert!((c.area_b() - FRAC_PI_4 * 0.03).abs() < 1e-15);
    let g = c.geometry();
    assert_eq!(g.a, [1.0, 0.0]);
    assert_eq!(g.b, [2.0, 0.0]);
    assert_eq!([g.y_min, g.y_max], c.length_range);
}

#[test]
fn display_name_is_one_based() {
    let mut l = LinkSpec::placeholder();
    assert_eq!(l.display_name(0), "link 1");
    l.name = "B".into();
    assert_eq!(l.display_name(1), "link 2 \"B\"");
}

#[test]
fn joint_range_from_limits_cylinder_and_both() {
    let mut l = LinkSpec::placeholder();
    assert_eq!(l.joint_range(), None);
    l.joint_limits = Some([-0.2, 0.3]);
    assert_eq!(l.joint_range(), Some([-0.2, 0.3]));
    // Cylinder alone: y(alpha) = y_min at 0.5, y_max at 2.0 (closed form);
    // the branch on the positive side of 0 is taken (scan order).
    l.joint_limits = None;
    l.cylinder = Some(simple_cylinder(0.5, 2.0));
    let r = l.joint_range().unwrap();
    assert!(
        (r[0] - 0.5).abs() < 1e-9 && (r[1] - 2.0).abs() < 1e-9,
        "{r:?}"
    );
    // Both: the intersection.
    l.joint_limits = Some([0.0, 1.0]);
    let r = l.joint_range().unwrap();
    assert!((r[0] - 0.5).abs() < 1e-9 && r[1] == 1.0, "{r:?}");
    // Disjoint: none.
    l.joint_limits = Some([2.5, 3.0]);
    assert_eq!(l.joint_range(), None);
}

#[test]
fn checker_rules() {
    let c = Checker { file: "f.toml" };
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(c.finite("k", v).is_err());
        assert!(c.positive("k", v).is_err());
        assert!(c.non_negative("k", v).is_err());
    }
    assert!(c.positive("k", 0.0).is_err());
    assert!(c.positive("k", 1e-300).is_ok());
    assert!(c.non_negative("k", 0.0).is_ok());
    assert!(c.non_negative("k", -1e-300).is_err());
    assert!(c.ordered("k", [1.0, 1.0]).is_err());
    assert!(c.ordered("k", [2.0, 1.0]).is_err());
    assert!(c.ordered("k", [1.0, f64::NAN]).is_err());
    assert!(c.ordered("k", [1.0, 2.0]).is_ok());
    let m = msg(c.positive("link 2 \"B\": key ei", -3.0).unwrap_err());
    assert_eq!(
        m,
        "f.toml: link 2 \"B\": key ei: expected a finite number > 0, got -3"
    );
    let pj = PerJoint::List(vec![1.0, 2.0]);
    assert!(c.per_joint_positive("k", &pj, 2).is_ok());
    assert!(msg(c.per_joint_positive("k", &pj, 3).unwrap_err()).contains("one value per link (3)"));
    let pj = PerJoint::List(vec![1.0, 0.0]);
    assert!(msg(c.per_joint_positive("k", &pj, 2).unwrap_err()).contains("k[1] (joint 2)"));
}

#[test]
fn default_boom_is_valid() {
    let b = default_boom();
    assert_eq!(b.name, "pump-42m5");
    assert_eq!(b.links.len(), 5);
    assert_eq!(annotated_example(), DEFAULT_BOOM_TOML);
}

/// The default boom's figures the file comments promise, recomputed in
/// closed form: total mass, reach, bores, and the rigid holding force
/// ratios `|tau_j / r_j| / F_avail <= 0.7` with
/// `tau_j = g sum_{distal} m (x - x_j)` in the horizontal pose and with
/// joint 1 raised 30 and 45 deg (all other angles 0).
#[test]
fn default_boom_capacity_and_size() {
    let b = default_boom();
    let point: f64 = b
        .links
        .iter()
        .flat_map(|l| &l.point_masses)
        .map(|p| p.mass)
        .sum();
    let total = b.links.iter().map(|l| l.mass).sum::<f64>() + point;
    assert!((8000.0..=12000.0).contains(&total), "{total}");
    let reach: f64 = b.links.iter().map(|l| l.length).sum();
    assert!((38.0..=43.0).contains(&(reach + b.base[1])), "{reach}");
    let (ps, pt) = (b.hydraulics.supply_bar * 1e5, b.hydraulics.tank_bar * 1e5);
    for a1 in [0.0_f64, 30f64.to_radians(), 45f64.to_radians()] {
        let cos = a1.cos();
        // Distance of joint j from joint 1 along the (straight) boom.
        let mut s0 = 0.0;
        for (j, lj) in b.links.iter().enumerate() {
            let mut moment = 0.0; // kg m about joint j, horizontal lever
            let mut s = 0.0; // start of link k relative to joint j
            for lk in &b.links[j..] {
                moment += lk.mass * (s + 0.5 * lk.length) * cos;
                for p in &lk.point_masses {
                    moment += p.mass * (s + p.x) * cos;
                }
                s += lk.length;
            }
            let tau = b.gravity * moment;
            let cyl = lj.cylinder.as_ref().unwrap();
            let alpha = if j == 0 { a1 } else { 0.0 };
            let r = cyl.geometry().moment_arm(alpha);
            let f = tau / r;
            let avail = if f > 0.0 {
                ps * cyl.area_a() - pt * cyl.area_b()
            } else {
                ps * cyl.area_b() - pt * cyl.area_a()
            };
            let ratio = f.abs() / avail;
            assert!(
                ratio <= 0.7,
                "joint {} at alpha_1 = {a1}: ratio {ratio}",
                j + 1
            );
            assert!((150.0..=250.0).contains(&cyl.bore_mm));
            s0 += lj.length;
        }
        assert!((s0 - reach).abs() < 1e-12);
    }
}

fn err_of(b: &BoomSpec) -> String {
    msg(b.validate("t.toml").unwrap_err())
}

#[test]
fn validation_names_link_and_key() {
    let mut b = default_boom();
    b.links[1].ei = -1.0;
    let m = err_of(&b);
    assert!(
        m.starts_with("t.toml: link 2 \"B\": key ei: expected"),
        "{m}"
    );

    let mut b = default_boom();
    b.links[2].point_masses[0].x = 100.0;
    assert!(err_of(&b).contains("link 3 \"C\": key point_masses[0].x"));

    let mut b = default_boom();
    b.links[0].modes = 7;
    assert!(err_of(&b).contains("link 1 \"A\": key modes: expected 0 (rigid) to 6"));

    let mut b = default_boom();
    b.links[3].cylinder.as_mut().unwrap().rod_mm = 160.0;
    assert!(err_of(&b).contains("link 4 \"D\": key cylinder.rod_mm: expected rod_mm < bore_mm"));

    let mut b = default_boom();
    b.hydraulics.tank_bar = 400.0;
    assert!(err_of(&b).contains("key hydraulics.supply_bar: expected supply_bar > tank_bar"));

    let mut b = default_boom();
    b.limits.force_margin = 1.0;
    assert!(b.validate("t").is_ok());
    b.limits.force_margin = 1.01;
    assert!(err_of(&b).contains("key limits.force_margin"));

    let mut b = default_boom();
    b.limits.flow_margin = 1.0;
    assert!(b.validate("t").is_ok());
    for bad in [0.0, 1.01, f64::NAN] {
        b.limits.flow_margin = bad;
        assert!(err_of(&b).contains("key limits.flow_margin"), "{bad}");
    }

    let mut b = default_boom();
    b.limits.joint_acceleration = PerJoint::List(vec![0.1; 4]);
    assert!(err_of(&b).contains("key limits.joint_acceleration: expected one value per link (5)"));

    let mut b = default_boom();
    b.planner.alpha_start = Some(vec![0.0, 0.0, 0.0, 0.0, 0.5]);
    assert!(err_of(&b).contains("key planner.alpha_start[4] (link 5 \"E\")"));

    let mut b = default_boom();
    b.simulation.pressure_feedback_washout = -1.0;
    assert!(
        err_of(&b)
            .contains("key simulation.pressure_feedback_washout: expected a finite value >= 0")
    );
    b.simulation.pressure_feedback_washout = 3.0;
    assert!(b.validate("t").is_ok());
    b.simulation.active_damping = 0.5;
    assert!(b.validate("t").is_ok());
    b.simulation.active_damping = -0.1;
    assert!(err_of(&b).contains("key simulation.active_damping: expected a finite value >= 0"));

    let mut b = default_boom();
    b.links.clear();
    assert!(err_of(&b).contains("at least one link"));
    let mut b = default_boom();
    let l = b.links[4].clone();
    b.links = vec![l; MAX_LINKS + 1];
    b.limits.joint_acceleration = PerJoint::Scalar(0.1);
    assert!(err_of(&b).contains("at most 100 links"));
}

#[test]
fn cylinder_reach_is_checked() {
    // Limits [0.5, 2.0] exactly reached by the stroke range: valid.
    let mut b = default_boom();
    b.links[0].cylinder = Some(simple_cylinder(0.5, 2.0));
    b.links[0].joint_limits = Some([0.5, 2.0]);
    assert!(b.validate("t").is_ok(), "{:?}", b.validate("t"));
    // A limit 0.01 rad beyond the stroke range: y(2.01) > y_max.
    b.links[0].joint_limits = Some([0.5, 2.01]);
    let m = err_of(&b);
    assert!(
        m.contains("link 1 \"A\": key cylinder.length_range: cylinder cannot reach"),
        "{m}"
    );
    // A range across alpha = 0, where the arm vanishes: not monotonic.
    b.links[0].joint_limits = Some([-0.3, 1.0]);
    b.links[0].cylinder = Some(simple_cylinder(0.5, 2.0));
    assert!(err_of(&b).contains("monotonic"));
    // No limits: the implied range exists for this cylinder ...
    b.links[0].joint_limits = None;
    assert!(b.validate("t").is_ok());
    // ... but not once y_max is beyond the largest length |A| + |B| = 3.
    b.links[0].cylinder.as_mut().unwrap().length_range[1] = 3.5;
    assert!(err_of(&b).contains("cannot set a joint range"));
}

#[test]
fn parse_errors_carry_position_and_key() {
    let m = msg(parse_boom("name = \"x\"\nlinks = [\n", "s.toml").unwrap_err());
    assert!(m.starts_with("s.toml: line "), "{m}");
    assert!(m.contains("column"), "{m}");

    let text = "[[links]]\nname = \"A\"\nlength = 9.0\nmass = 1.0\nei = 1.0\n\
                    [[links]]\nname = \"B\"\nlength = 9.0\nmass = 1.0\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
        m.contains("link 2 \"B\": key ei: required key is missing"),
        "{m}"
    );

    let text = "[[links]]\nname = \"A\"\nlength = \"long\"\nmass = 1.0\nei = 1.0\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
            m.contains(
                "line 3, column 10: link 1 \"A\": key length: wrong type: found string \"long\", expected a number"
            ),
            "{m}"
        );

    let text = "[[links]]\nname = \"A\"\nlength = 1.0\nmass = 1.0\nei = 1.0\nstiffness = 2\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
        m.contains("line 6, column 1: link 1 \"A\": key stiffness: unknown key"),
        "{m}"
    );

    let text = "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n[hydraulics]\nsupply_bar = true\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
        m.contains("line 6, column 14: key hydraulics.supply_bar: wrong type"),
        "{m}"
    );

    let text =
        "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n[limits]\njoint_acceleration = \"x\"\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
        m.contains("key limits.joint_acceleration: expected a number or an array"),
        "{m}"
    );

    let text = "[[links]]\nlength = 1.0\nmass = 1.0\nei = 1.0\n\
                    [links.cylinder]\nparent_point = [1.0, 0.0]\nlink_point = [2.0, 0.0]\n\
                    length_range = [1.5, 2.5]\nbore_mm = 100.0\nrod_mm = 50\n";
    let m = msg(parse_boom(text, "s.toml").unwrap_err());
    assert!(
        m.contains("link 1: key cylinder.valve_flow_lpm: required key is missing"),
        "{m}"
    );
}
