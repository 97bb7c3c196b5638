//! `report.html` through the real binary: the embedded data parses and
//! matches the run's tables, and the page's geometry (the same as
//! `report::html::geometry`) is the model's: links end on the joints, bend
//! by the cantilever shape's closed form, cylinders are as long as their
//! strokes, and the last frame's tip is `sim.csv`'s. `check` links every
//! problem's page from `index.html`.

use std::path::{Path, PathBuf};
use std::process::Command;

use boomplan::config::load_boom;
use boomplan::model::Model;
use boomplan::model::kinematics::joint_positions;
use boomplan::report::html::{MAX_FRAMES, MAX_POINTS, PageData, SEGMENTS, extract, geometry};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn boomplan(dir: &Path, args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run boomplan");
    assert!(
        out.status.success(),
        "boomplan {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Header and rows of a numeric CSV file.
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let h: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (h, rows)
}

fn col(h: &[String], name: &str) -> usize {
    h.iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// Solve the knuckle crane (3 links, 2 modes each, foreshortening, a
/// cylinder on every joint) into a temporary folder.
fn crane() -> (tempfile::TempDir, PathBuf, Model) {
    let d = tempfile::TempDir::new().unwrap();
    let p = root().join("problems/knuckle-crane-3");
    let out = d.path().join("out");
    boomplan(
        d.path(),
        &[
            "solve",
            p.join("path.csv").to_str().unwrap(),
            "--boom",
            p.join("boom.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let spec = load_boom(&p.join("boom.toml")).unwrap();
    (d, out, Model::new(&spec).unwrap())
}

fn page(dir: &Path) -> (String, PageData) {
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let data = extract(&html).expect("embedded JSON parses");
    (html, data)
}

#[test]
fn embedded_data_round_trips_with_the_run_tables() {
    let (_d, out, model) = crane();
    let (html, data) = page(&out);
    let (_, plan) = read_csv(&out.join("plan.csv"));
    let (sh, sim) = read_csv(&out.join("sim.csv"));
    assert_eq!(data.samples.plan, plan.len());
    assert_eq!(data.samples.sim, sim.len());
    assert!(html.len() < 2_000_000, "page {} bytes", html.len());
    assert!(
        !html.contains("<script src") && !html.contains("<link "),
        "self-contained"
    );
    let fr = &data.frames;
    assert!(fr.t.len() <= MAX_FRAMES && fr.t.len() > 10);
    assert_eq!(
        *fr.row.last().unwrap(),
        sim.len() - 1,
        "last frame is the last sample"
    );
    let t = col(&sh, "t");
    for (k, &r) in fr.row.iter().enumerate() {
        assert_eq!(fr.t[k], sim[r][t]);
        assert_eq!(fr.sim[k].len(), model.ndof);
    }
    assert_eq!(data.boom.links.len(), model.n);
    assert!(data.boom.links.iter().all(|l| l.x.len() == SEGMENTS + 1));
    assert!(data.plots.len() >= 6, "{} plots", data.plots.len());
    for p in &data.plots {
        for c in &p.curves {
            assert!(
                c.t.len() <= MAX_POINTS,
                "{} {}: {}",
                p.id,
                c.label,
                c.t.len()
            );
            assert_eq!(c.t.len(), c.y.len());
        }
    }
    assert_eq!(data.passed, Some(true));
    // the planned force ratio keeps its peak through the decimation
    let (ph, _) = read_csv(&out.join("plan.csv"));
    let fc = col(&ph, "force_ratio_1");
    let peak = plan.iter().map(|r| r[fc]).fold(f64::NEG_INFINITY, f64::max);
    let fp = data.plots.iter().find(|p| p.id == "force-ratio").unwrap();
    let shown = fp.curves[0]
        .y
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (shown - peak).abs() <= 1e-4 * peak.abs(),
        "{shown} vs {peak}"
    );
}

#[test]
fn drawn_geometry_is_the_model_kinematics() {
    let (_d, out, model) = crane();
    let (_, data) = page(&out);
    let (sh, sim) = read_csv(&out.join("sim.csv"));
    let boom = &data.boom;
    let fr = &data.frames;
    let mut worst_joint = 0.0f64;
    let mut worst_stroke = 0.0f64;
    for (k, z) in fr.sim.iter().enumerate() {
        let g = geometry(boom, z, 1.0);
        let want = joint_positions(&model, z);
        // every link polyline starts on joint i and ends on joint i+1
        for (i, pts) in g.links.iter().enumerate() {
            for (a, b) in [(pts[0], want[i]), (*pts.last().unwrap(), want[i + 1])] {
                worst_joint = worst_joint.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        // pin-to-pin length equals the simulated stroke
        for (c, pins) in boom.cylinders.iter().zip(&g.cylinders) {
            let y = (pins[1][0] - pins[0][0]).hypot(pins[1][1] - pins[0][1]);
            let s = sim[fr.row[k]][col(&sh, &format!("stroke_{}", c.joint + 1))];
            worst_stroke = worst_stroke.max((y - s).abs());
        }
    }
    assert!(
        worst_joint < 1e-12,
        "links miss the joints by {worst_joint:e} m"
    );
    assert!(
        worst_stroke < 1e-9,
        "cylinders differ from strokes by {worst_stroke:e} m"
    );
    assert_eq!(boom.cylinders.len(), 3);
    // the last frame's tip is sim.csv's final tip
    let last = sim.last().unwrap();
    let g = geometry(boom, fr.sim.last().unwrap(), 1.0);
    let tip = g.joints.last().unwrap();
    let (tx, ty) = (last[col(&sh, "tip_x")], last[col(&sh, "tip_y")]);
    assert!(
        (tip[0] - tx).hypot(tip[1] - ty) < 1e-9,
        "{tip:?} vs ({tx}, {ty})"
    );
    // magnification 0 is the rigid boom: joints a link length apart
    let r = geometry(boom, fr.sim.last().unwrap(), 0.0);
    for (i, l) in boom.links.iter().enumerate() {
        let (a, b) = (r.joints[i], r.joints[i + 1]);
        assert!(((b[0] - a[0]).hypot(b[1] - a[1]) - l.length).abs() < 1e-12);
    }
}

/// `phi_1(xi)` from model.md 2's closed form, normalised to `phi_1(1) = 1`.
fn phi1(xi: f64) -> f64 {
    let b: f64 = 1.875_104_068_711_961;
    let s = (b.cosh() + b.cos()) / (b.sinh() + b.sin());
    let raw = |x: f64| (b * x).cosh() - (b * x).cos() - s * ((b * x).sinh() - (b * x).sin());
    raw(xi) / raw(1.0)
}

#[test]
fn a_bent_link_follows_the_first_cantilever_mode() {
    let spec = load_boom(&root().join("problems/knuckle-crane-3/boom.toml")).unwrap();
    let model = Model::new(&spec).unwrap();
    let boom = boomplan::report::html::boom_draw(&spec, &model);
    let mut z = vec![0.0; model.ndof];
    z[model.links[0].offset] = 0.4;
    let q = 0.3;
    z[model.links[0].offset + 1] = q;
    let g = geometry(&boom, &z, 1.0);
    let (o, th) = (g.joints[0], g.theta[0]);
    let l = model.links[0].length;
    for (k, p) in g.links[0].iter().enumerate() {
        // back into link 1's frame
        let d = [p[0] - o[0], p[1] - o[1]];
        let local = [
            th.cos() * d[0] + th.sin() * d[1],
            -th.sin() * d[0] + th.cos() * d[1],
        ];
        let xi = k as f64 / SEGMENTS as f64;
        assert!((local[1] - q * phi1(xi)).abs() < 1e-9, "v at xi {xi}");
        // foreshortened: never past the undeformed point, never by more than
        // 1/2 int v'^2 <= 1/2 q^2 max(phi_xi')^2 / l (max phi_xi' = 2.75)
        assert!(local[0] <= xi * l + 1e-12 && local[0] > xi * l - 0.5 * q * q * 8.0 / l);
    }
    // the mid-chord bend v(l/2) - v(l)/2 (link frame) of the closed form
    let v = |p: [f64; 2]| -th.sin() * (p[0] - o[0]) + th.cos() * (p[1] - o[1]);
    let bend = v(g.links[0][SEGMENTS / 2]) - 0.5 * v(*g.links[0].last().unwrap());
    let want = q * (phi1(0.5) - 0.5);
    assert!((bend - want).abs() < 1e-9, "bend {bend} vs {want}");
    assert!(want.abs() > 0.04, "a visible bend: {want}");
}

#[test]
fn simulate_plan_and_check_write_their_pages() {
    let (d, out, _) = crane();
    let p = root().join("problems/knuckle-crane-3");
    let sim_out = d.path().join("sim");
    boomplan(
        d.path(),
        &[
            "simulate",
            "--boom",
            p.join("boom.toml").to_str().unwrap(),
            "--plan",
            out.join("plan.csv").to_str().unwrap(),
            "--settle",
            "1",
            "--out",
            sim_out.to_str().unwrap(),
        ],
    );
    let (_, data) = page(&sim_out);
    let (_, plan) = read_csv(&out.join("plan.csv"));
    let (_, sim) = read_csv(&sim_out.join("sim.csv"));
    assert_eq!(
        (data.samples.plan, data.samples.sim),
        (plan.len(), sim.len())
    );
    assert_eq!(data.passed, None);

    // check: index.html with one linked row per problem
    let probs = d.path().join("problems");
    for name in ["a", "b"] {
        std::fs::create_dir_all(probs.join(name)).unwrap();
        for f in ["boom.toml", "path.csv"] {
            std::fs::copy(p.join(f), probs.join(name).join(f)).unwrap();
        }
    }
    let res = d.path().join("res");
    boomplan(
        d.path(),
        &[
            "check",
            probs.to_str().unwrap(),
            "--out",
            res.to_str().unwrap(),
        ],
    );
    let index = std::fs::read_to_string(res.join("index.html")).unwrap();
    for name in ["a", "b"] {
        assert!(
            index.contains(&format!("href=\"{name}/report.html\"")),
            "{index}"
        );
        assert!(res.join(name).join("report.html").is_file());
    }
    assert_eq!(index.matches("<tr><td>").count(), 2);
    assert!(index.contains("2 of 2 problems passed"));
}
