//! What `boomplan solve` and `boomplan check` leave behind, through the real
//! binary (interface.md "Commands", "Exit codes", "Output files"): exit
//! codes, boom resolution, the documented columns and report keys, the
//! verdict table of `check`, no lost results after a failed run, and
//! byte-identical results for the same input.
//!
//! Every test uses the small two-link base boom of the command-line cases
//! (`tests/bad_inputs/cli_base_boom.txt`: the paper-2arm boom with a 0.5 s
//! settle window) on a two-waypoint path, so each solve takes well under a
//! second even in a debug build.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The base boom (paper-2arm, no `[check]` table, settle 0.5 s).
fn base_boom() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs/cli_base_boom.txt");
    std::fs::read_to_string(p).expect("base boom")
}

/// A 0.54 m move from the base boom's start pose (its static tip).
const PATH: &str = "x,y\n2.4726,8.4380\n2.9,8.1\n";

/// Texts that betray a panic.
const FORBIDDEN: [&str; 3] = ["panicked", "RUST_BACKTRACE", "internal error"];

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

/// Run the binary in `dir`.
fn run(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .current_dir(dir)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("run boomplan");
    let (so, se) = (text(&out.stdout), text(&out.stderr));
    for bad in FORBIDDEN {
        assert!(
            !so.contains(bad) && !se.contains(bad),
            "boomplan {}: output contains `{bad}`:\n{se}\n{so}",
            args.join(" ")
        );
    }
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

/// A folder with `boom.toml` (the base boom) and `path.csv`.
fn problem(dir: &Path) {
    write(dir, "boom.toml", &base_boom());
    write(dir, "path.csv", PATH);
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Header and numeric rows of a CSV file; every cell must be a number (NaN
/// allowed, e.g. the stroke of a joint without a cylinder).
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = std::fs::read_to_string(p).unwrap();
    let mut lines = t.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(k, l)| {
            let r: Vec<f64> = l
                .split(',')
                .map(|c| {
                    c.trim().parse::<f64>().unwrap_or_else(|_| {
                        panic!("{}: line {}: `{c}` is not a number", p.display(), k + 2)
                    })
                })
                .collect();
            assert_eq!(r.len(), header.len(), "{}: line {}", p.display(), k + 2);
            r
        })
        .collect();
    assert!(!rows.is_empty(), "{}: no rows", p.display());
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

/// `name_1 .. name_n`.
fn numbered(name: &str, n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("{name}_{i}")).collect()
}

/// `name_i_p` for two links of two modes each.
fn modal(name: &str) -> Vec<String> {
    let mut v = Vec::new();
    for i in 1..=2 {
        for p in 1..=2 {
            v.push(format!("{name}_{i}_{p}"));
        }
    }
    v
}

/// The dotted key `a.b` of `v`.
fn key<'a>(v: &'a Value, dotted: &str) -> &'a Value {
    let mut cur = v;
    for k in dotted.split('.') {
        cur = cur
            .get(k)
            .unwrap_or_else(|| panic!("report.json lacks `{dotted}`"));
    }
    cur
}

/// Drop every object key containing `wall_time`, recursively.
fn without_wall_time(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !k.contains("wall_time"))
                .map(|(k, v)| (k.clone(), without_wall_time(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_wall_time).collect()),
        other => other.clone(),
    }
}

const OUTPUTS: [&str; 6] = [
    "plan.csv",
    "sim.csv",
    "report.json",
    "tip.svg",
    "error.svg",
    "report.html",
];

#[test]
fn solve_exit_codes_0_1_2_3() {
    let d = tempfile::TempDir::new().unwrap();
    problem(d.path());
    // 0: no tolerances in the base boom
    let o = run(d.path(), &["solve", "path.csv", "--out", "r0"]);
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("results   r0"));
    // 1: a tolerance no simulation can hold; the results are still written
    // and say why
    let o = run(
        d.path(),
        &[
            "solve",
            "path.csv",
            "--out",
            "r1",
            "--max-tip-error",
            "1e-9",
        ],
    );
    assert_eq!(code(&o), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("tolerance exceeded: max tip error"),
        "{}",
        text(&o.stderr)
    );
    let rep = read_json(&d.path().join("r1/report.json"));
    assert_eq!(key(&rep, "check.passed"), &Value::Bool(false));
    let fails = key(&rep, "check.failures").as_array().unwrap();
    assert_eq!(fails.len(), 1, "{fails:?}");
    assert!(fails[0].as_str().unwrap().starts_with("max tip error"));
    // 2: invalid input
    write(d.path(), "bad.csv", "x,y\n2.4726,8.4380\n2.9,NaN\n");
    let o = run(
        d.path(),
        &["solve", "bad.csv", "--boom", "boom.toml", "--out", "r2"],
    );
    assert_eq!(code(&o), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("bad.csv: line 3, column `y`"));
    assert!(!d.path().join("r2").exists(), "an input error wrote r2/");
    // 3: infeasible
    write(d.path(), "far.csv", "x,y\n2.4726,8.4380\n30,8.1\n");
    let o = run(
        d.path(),
        &["solve", "far.csv", "--boom", "boom.toml", "--out", "r3"],
    );
    assert_eq!(code(&o), Some(3), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("infeasible: "));
    assert!(
        !d.path().join("r3").exists(),
        "an infeasible solve wrote r3/"
    );
}

#[test]
fn boom_resolution_order() {
    let d = tempfile::TempDir::new().unwrap();
    let p = d.path();
    let named =
        |n: &str| base_boom().replacen("name = \"paper-2arm\"", &format!("name = \"{n}\""), 1);
    write(p, "prob/boom.toml", &named("beside"));
    write(p, "prob/path.csv", PATH);
    write(p, "flag.toml", &named("by-flag"));
    write(p, "lone/path.csv", PATH);
    write(p, "lone/bad.csv", "x,y\n0,0\n1,nan\n");

    // --boom wins over boom.toml beside the path
    let o = run(
        p,
        &[
            "solve",
            "prob/path.csv",
            "--boom",
            "flag.toml",
            "--out",
            "a",
        ],
    );
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stderr).lines().any(|l| l == "boom: flag.toml"));
    let rep = read_json(&p.join("a/report.json"));
    assert_eq!(key(&rep, "boom.name"), "by-flag");

    // else boom.toml beside the path
    let o = run(p, &["solve", "prob/path.csv", "--out", "b"]);
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).lines().any(|l| l == "boom: prob/boom.toml"),
        "{}",
        text(&o.stderr)
    );
    let rep = read_json(&p.join("b/report.json"));
    assert_eq!(key(&rep, "boom.name"), "beside");

    // else the embedded default (a bad path keeps the run short: the boom
    // line comes first)
    let o = run(p, &["solve", "lone/bad.csv", "--out", "c"]);
    assert_eq!(code(&o), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr)
            .lines()
            .any(|l| l == "boom: embedded default boom"),
        "{}",
        text(&o.stderr)
    );

    // default --out: results/<problem folder name>/ for a problem folder
    let o = run(p, &["solve", "prob/path.csv"]);
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    assert!(p.join("results/prob/report.json").is_file());
}

#[test]
fn output_files_have_the_documented_columns_and_keys() {
    let d = tempfile::TempDir::new().unwrap();
    problem(d.path());
    let o = run(d.path(), &["solve", "path.csv", "--out", "out"]);
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    let out = d.path().join("out");
    // Exactly the five documented files, no temporary leftovers.
    let names: BTreeSet<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    let want: BTreeSet<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
    assert_eq!(names, want);

    // plan.csv: the documented columns in the documented order
    let (h, rows) = read_csv(&out.join("plan.csv"));
    let mut expect: Vec<String> = ["t", "s", "tip_x", "tip_y"].map(String::from).to_vec();
    for nm in ["alpha", "alpha_dot", "alpha_ddot", "stroke", "stroke_speed"] {
        expect.extend(numbered(nm, 2));
    }
    expect.extend(modal("q"));
    expect.push("flow_lpm".into());
    expect.extend(numbered("force", 2));
    expect.extend(numbered("force_ratio", 2));
    assert_eq!(h, expect);
    let (it, is) = (col(&h, "t"), col(&h, "s"));
    assert_eq!(rows[0][it], 0.0);
    assert!(rows.windows(2).all(|w| w[1][it] > w[0][it]), "t increases");
    assert!(
        rows.windows(2).all(|w| w[1][is] >= w[0][is]),
        "s never decreases"
    );
    // from rest to rest, along the whole path (0.5449 m)
    let last = rows.last().unwrap();
    assert!((last[is] - 0.544_898_85).abs() < 1e-6, "s end {}", last[is]);
    for r in [&rows[0], last] {
        for nm in numbered("alpha_dot", 2) {
            assert!(
                r[col(&h, &nm)].abs() < 1e-9,
                "{nm} = {} at an end",
                r[col(&h, &nm)]
            );
        }
    }
    assert!((rows[0][col(&h, "tip_x")] - 2.4726).abs() < 1e-9);
    assert!((last[col(&h, "tip_y")] - 8.1).abs() < 1e-9);
    assert!(
        rows.iter().flatten().all(|v| v.is_finite()),
        "plan.csv is finite"
    );

    // sim.csv: every documented column (per joint / mode), finite
    let (h, srows) = read_csv(&out.join("sim.csv"));
    let mut want: Vec<String> = [
        "t",
        "tip_x",
        "tip_y",
        "plan_tip_x",
        "plan_tip_y",
        "tip_error",
        "energy",
    ]
    .map(String::from)
    .to_vec();
    for nm in ["alpha", "alpha_dot", "stroke", "force", "p_a", "p_b", "u"] {
        want.extend(numbered(nm, 2));
    }
    want.extend(modal("q"));
    want.extend(modal("q_dot"));
    for w in &want {
        col(&h, w);
    }
    let it = col(&h, "t");
    assert!(
        srows.windows(2).all(|w| w[1][it] > w[0][it]),
        "sim t increases"
    );
    // finite, except the valve and pressure columns: the seed actuator (the
    // base boom's) has no valve or oil, those are NaN
    let hydraulic_only: Vec<usize> = ["p_a", "p_b", "u"]
        .iter()
        .flat_map(|nm| numbered(nm, 2))
        .map(|nm| col(&h, &nm))
        .collect();
    for r in &srows {
        for (k, v) in r.iter().enumerate() {
            assert!(
                v.is_finite() || (hydraulic_only.contains(&k) && v.is_nan()),
                "sim.csv: {} = {v}",
                h[k]
            );
        }
    }
    // tip_error is the distance between the simulated and the planned tip
    let c = |n: &str| col(&h, n);
    for r in &srows {
        let e = (r[c("tip_x")] - r[c("plan_tip_x")]).hypot(r[c("tip_y")] - r[c("plan_tip_y")]);
        assert!(
            (e - r[c("tip_error")]).abs() < 1e-6 * (1.0 + e),
            "{e} vs {}",
            r[c("tip_error")]
        );
    }

    // report.json: the documented keys
    let rep = read_json(&out.join("report.json"));
    assert!(rep.get("boom").is_some() && rep.get("path").is_some());
    let numbers = [
        "planner.iterations",
        "planner.max_position_residual_m",
        "planner.wall_time_s",
        "timing.duration_s",
        "timing.time_optimal_duration_s",
        "simulation.steps",
        "simulation.simulated_s",
        "simulation.wall_time_s",
        "tip_error.max_m",
        "tip_error.rms_m",
        "tip_error.final_m",
        "residual_vibration.amplitude_m",
        "residual_vibration.window_s",
        "modes.first_hz_start",
        "modes.first_hz_end",
        "limits.max_stroke_speed_ratio",
        "limits.max_flow_ratio",
        "limits.max_force_ratio",
        "limits.min_clearance_m",
    ];
    for k in numbers {
        assert!(key(&rep, k).is_number(), "{k} = {}", key(&rep, k));
    }
    // settling_time_s: a number, or null when the tip never settles
    let st = key(&rep, "residual_vibration.settling_time_s");
    assert!(st.is_number() || st.is_null(), "{st}");
    assert_eq!(key(&rep, "planner.kind"), "flex");
    assert_eq!(key(&rep, "timing.profile"), "fixed");
    assert_eq!(key(&rep, "timing.duration_s").as_f64(), Some(5.0));
    assert_eq!(key(&rep, "simulation.actuator"), "seed");
    assert_eq!(key(&rep, "residual_vibration.window_s").as_f64(), Some(0.5));
    assert_eq!(key(&rep, "check.passed"), &Value::Bool(true));
    assert!(key(&rep, "check.failures").as_array().unwrap().is_empty());
    // the simulated span is the motion plus the settle window, and the
    // report's statistics are those of sim.csv
    let sim_end = srows.last().unwrap()[it];
    assert!((key(&rep, "simulation.simulated_s").as_f64().unwrap() - sim_end).abs() < 1e-9);
    assert!((sim_end - 5.5).abs() < 0.011, "simulated to {sim_end} s");
    let max_e = srows.iter().map(|r| r[c("tip_error")]).fold(0.0, f64::max);
    let rep_max = key(&rep, "tip_error.max_m").as_f64().unwrap();
    assert!((rep_max - max_e).abs() < 1e-6, "{rep_max} vs {max_e}");

    // the plots
    for svg in ["tip.svg", "error.svg"] {
        let t = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(t.starts_with("<svg"), "{svg}: {}", &t[..t.len().min(40)]);
        assert!(t.trim_end().ends_with("</svg>"), "{svg} is cut short");
    }
}

/// `dir/<name>/` holding the base boom with a `[check]` table and the path.
fn check_problem(dir: &Path, name: &str, max_tip_error: f64) {
    let boom = format!(
        "{}\n[check]\nmax_tip_error = {max_tip_error}\nmax_rms_error = 10.0\nmax_residual = 10.0\n",
        base_boom()
    );
    write(dir, &format!("{name}/boom.toml"), &boom);
    write(dir, &format!("{name}/path.csv"), PATH);
}

#[test]
fn check_reports_passing_and_failing_problems() {
    let d = tempfile::TempDir::new().unwrap();
    let probs = d.path().join("probs");
    check_problem(&probs, "good", 10.0);
    check_problem(&probs, "bad", 1e-9);
    let o = run(d.path(), &["check", "probs", "--out", "res"]);
    let so = text(&o.stdout);
    assert_eq!(code(&o), Some(1), "{so}\n{}", text(&o.stderr));
    let line = |name: &str| {
        so.lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row for {name}:\n{so}"))
            .to_string()
    };
    assert!(line("good").ends_with("pass"), "{so}");
    assert!(line("bad").contains("FAIL: max tip error"), "{so}");
    assert!(so.contains("1 of 2 problems passed"), "{so}");
    assert!(text(&o.stderr).contains("1 of 2 problems fell short"));
    // both wrote their results
    for n in ["good", "bad"] {
        for f in OUTPUTS {
            assert!(d.path().join("res").join(n).join(f).is_file(), "{n}/{f}");
        }
    }
    // one failing problem's error is a row too, not an abort
    write(&probs, "broken/boom.toml", "name = \n");
    write(&probs, "broken/path.csv", PATH);
    let o = run(d.path(), &["check", "probs", "--out", "res2"]);
    let so = text(&o.stdout);
    assert_eq!(code(&o), Some(1), "{so}");
    assert!(
        line_of(&so, "broken").contains("INVALID: error (exit 2)"),
        "{so}"
    );
    assert!(so.contains("1 of 3 problems passed (1 invalid)"), "{so}");
    // index.html says the same: INVALID with the reason, not FAIL.
    let index = std::fs::read_to_string(d.path().join("res2/index.html")).unwrap();
    let row = index
        .lines()
        .find(|l| l.starts_with("<tr><td>broken</td>"))
        .unwrap_or_else(|| panic!("no index row for broken:\n{index}"));
    assert!(
        row.contains("<td class=\"invalid\">INVALID: error (exit 2)"),
        "{row}"
    );
    assert!(
        row.contains("boom.toml"),
        "the reason names the file: {row}"
    );
    assert!(
        index.contains("1 of 3 problems passed (1 invalid)"),
        "{index}"
    );
    assert!(
        index
            .lines()
            .any(|l| l.starts_with("<tr>") && l.contains("FAIL: max tip error")),
        "{index}"
    );
}

fn line_of(s: &str, name: &str) -> String {
    s.lines()
        .find(|l| l.split_whitespace().next() == Some(name))
        .unwrap_or_else(|| panic!("no row for {name}:\n{s}"))
        .to_string()
}

fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().to_string(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_failed_run_never_clobbers_good_results() {
    let d = tempfile::TempDir::new().unwrap();
    problem(d.path());
    let o = run(d.path(), &["solve", "path.csv", "--out", "out"]);
    assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    let before = snapshot(&d.path().join("out"));
    assert_eq!(before.len(), OUTPUTS.len());

    // an input error
    write(d.path(), "path.csv", "x,y\n2.4726,8.4380\n2.9,oops\n");
    let o = run(d.path(), &["solve", "path.csv", "--out", "out"]);
    assert_eq!(code(&o), Some(2), "{}", text(&o.stderr));
    assert_eq!(snapshot(&d.path().join("out")), before);

    // an infeasible path
    write(d.path(), "path.csv", "x,y\n2.4726,8.4380\n30,8.1\n");
    let o = run(d.path(), &["solve", "path.csv", "--out", "out"]);
    assert_eq!(code(&o), Some(3), "{}", text(&o.stderr));
    assert_eq!(snapshot(&d.path().join("out")), before);

    // a broken boom file
    write(d.path(), "path.csv", PATH);
    write(d.path(), "boom.toml", "name = \"x\"\nlinks = []\n");
    let o = run(d.path(), &["solve", "path.csv", "--out", "out"]);
    assert_eq!(code(&o), Some(2), "{}", text(&o.stderr));
    assert_eq!(snapshot(&d.path().join("out")), before);
}

/// Compare two result folders: CSV and SVG files byte for byte, report.json
/// apart from the wall times.
fn assert_same_results(a: &Path, b: &Path) {
    for f in ["plan.csv", "sim.csv", "tip.svg", "error.svg"] {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        match (x, y) {
            (Ok(x), Ok(y)) => assert!(x == y, "{f} differs between {a:?} and {b:?}"),
            (Err(_), Err(_)) => {}
            _ => panic!("{f} in one of {a:?}, {b:?} only"),
        }
    }
    let (ra, rb) = (
        read_json(&a.join("report.json")),
        read_json(&b.join("report.json")),
    );
    assert_eq!(without_wall_time(&ra), without_wall_time(&rb));
    // the filter does not hide everything
    assert!(without_wall_time(&ra).get("tip_error").is_some());
}

#[test]
fn same_input_gives_the_same_results() {
    let d = tempfile::TempDir::new().unwrap();
    problem(d.path());
    for out in ["o1", "o2"] {
        let o = run(d.path(), &["solve", "path.csv", "--out", out]);
        assert_eq!(code(&o), Some(0), "{}", text(&o.stderr));
    }
    let (a, b) = (d.path().join("o1"), d.path().join("o2"));
    for f in ["plan.csv", "sim.csv"] {
        assert!(a.join(f).is_file());
    }
    assert_same_results(&a, &b);
    let ra = read_json(&a.join("report.json"));
    assert!(
        ra["planner"].get("wall_time_s").is_some(),
        "wall times are dropped, not absent"
    );

    // check, twice: the same verdict table and the same results per problem
    let probs = d.path().join("probs");
    check_problem(&probs, "first", 10.0);
    check_problem(&probs, "second", 10.0);
    let o1 = run(d.path(), &["check", "probs", "--out", "c1"]);
    let o2 = run(d.path(), &["check", "probs", "--out", "c2"]);
    assert_eq!(code(&o1), Some(0), "{}", text(&o1.stdout));
    assert_eq!(code(&o2), Some(0), "{}", text(&o2.stdout));
    assert_eq!(text(&o1.stdout), text(&o2.stdout));
    for n in ["first", "second"] {
        assert_same_results(&d.path().join("c1").join(n), &d.path().join("c2").join(n));
    }
}
