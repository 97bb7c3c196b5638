//! Robustness through the real binary where a case file cannot say it: near
//! duplicate waypoints on a real problem (the plan must not notice them),
//! FIFOs as inputs, symbolic-link loops under `check`, a second writer into
//! a locked output folder, and a killed run's temporary files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run boomplan in `dir`, killing it after `limit` (a blocked run fails the
/// test instead of hanging it).
fn run_in(dir: &Path, args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("boomplan starts");
    let t0 = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("boomplan {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn mkfifo(p: &Path) {
    let ok = Command::new("mkfifo").arg(p).status().expect("mkfifo runs");
    assert!(ok.success());
}

/// Motion time (s) and largest tip error (m) of a solve's report.json.
fn motion_and_error(dir: &Path) -> (f64, f64) {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    (
        v["timing"]["duration_s"].as_f64().expect("duration_s"),
        v["tip_error"]["max_m"].as_f64().expect("max_m"),
    )
}

#[test]
fn near_duplicate_waypoints_cost_nothing() {
    let tmp = tempfile::TempDir::new().unwrap();
    let boom = repo().join("problems/pump-28m4/boom.toml");
    let boom = boom.to_str().unwrap();
    let solve = |name: &str, rows: &str| {
        std::fs::write(
            tmp.path().join(format!("{name}.csv")),
            format!("x,y\n{rows}"),
        )
        .unwrap();
        let o = run_in(
            tmp.path(),
            &[
                "solve",
                &format!("{name}.csv"),
                "--boom",
                boom,
                "--out",
                name,
            ],
            Duration::from_secs(300),
        );
        (
            o.status.code(),
            stderr(&o),
            motion_and_error(&tmp.path().join(name)),
        )
    };
    let (code0, _, (t0, e0)) = solve("plain", "22,7.5\n15,7.5\n");
    assert!(matches!(code0, Some(0 | 1)), "plain line: exit {code0:?}");
    let variants = [
        ("mm1", "22,7.5\n21.999,7.5\n15,7.5\n", None),
        (
            "mm01",
            "22,7.5\n21.9999,7.5\n15,7.5\n",
            Some("line 3 merged into line 2"),
        ),
        (
            "nm10",
            "22,7.5\n21.99999999,7.5\n15,7.5\n",
            Some("line 3 merged into line 2"),
        ),
        ("jog", "22,7.5\n18.5,7.5001\n15,7.5\n", None),
        (
            "step",
            "22,7.5\n18.5,7.5\n18.5,7.5001\n15,7.5\n",
            Some("line 4 merged into line 3"),
        ),
    ];
    for (name, rows, warning) in variants {
        let (code, err, (t, e)) = solve(name, rows);
        assert_eq!(code, code0, "{name}: exit {code:?}: {err}");
        assert!(
            (t - t0).abs() <= 0.05 * t0,
            "{name}: motion {t} s vs {t0} s"
        );
        assert!(
            (e - e0).abs() <= 0.10 * e0,
            "{name}: tip error {e} m vs {e0} m"
        );
        if let Some(w) = warning {
            assert!(err.contains(w), "{name}: stderr lacks `{w}`: {err}");
        }
    }
}

#[test]
fn fifo_inputs_are_refused_not_waited_on() {
    let tmp = tempfile::TempDir::new().unwrap();
    let d = tmp.path();
    mkfifo(&d.join("boom.fifo"));
    mkfifo(&d.join("track.fifo"));
    std::fs::write(d.join("path.csv"), "x,y\n2.4726,8.4380\n2.9,8.1\n").unwrap();
    std::fs::write(d.join("t.csv"), "t,x,y\n0,0,0\n1,1,1\n").unwrap();
    let limit = Duration::from_secs(20);
    let o = run_in(
        d,
        &["solve", "path.csv", "--boom", "boom.fifo", "--out", "out"],
        limit,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("boom.fifo: is a FIFO (named pipe), not a regular file"));
    let o = run_in(d, &["compare", "track.fifo", "t.csv"], limit);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("track.fifo: is a FIFO"),
        "{}",
        stderr(&o)
    );
    let o = run_in(d, &["solve", "boom.fifo", "--out", "out"], limit);
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.join("out").exists());
}

#[test]
fn check_never_follows_links() {
    let tmp = tempfile::TempDir::new().unwrap();
    let p = tmp.path().join("probs/p1");
    std::fs::create_dir_all(&p).unwrap();
    std::fs::copy(
        repo().join("tests/bad_inputs/cli_base_boom.txt"),
        p.join("boom.toml"),
    )
    .unwrap();
    std::fs::write(p.join("path.csv"), "x,y\n2.4726,8.4380\n2.9,8.1\n").unwrap();
    // A link to its own folder and one to the parent: a loop either way.
    std::os::unix::fs::symlink(".", p.join("again")).unwrap();
    std::os::unix::fs::symlink("..", p.join("up")).unwrap();
    let o = run_in(
        tmp.path(),
        &["check", "probs", "--out", "out"],
        Duration::from_secs(120),
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    assert!(out.contains("1 of 1 problems passed"), "{out}");
    assert!(tmp.path().join("out/p1/plan.csv").is_file());
}

#[test]
fn second_writer_is_refused_and_leftovers_are_removed() {
    let tmp = tempfile::TempDir::new().unwrap();
    let d = tmp.path();
    std::fs::copy(
        repo().join("tests/bad_inputs/cli_base_boom.txt"),
        d.join("boom.toml"),
    )
    .unwrap();
    std::fs::write(d.join("path.csv"), "x,y\n2.4726,8.4380\n2.9,8.1\n").unwrap();
    let out = d.join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("plan.csv"), "old").unwrap();
    // A run killed between writing and renaming leaves this behind.
    std::fs::write(out.join(".plan.csv.tmp-999999-0"), "partial").unwrap();
    let args = ["solve", "path.csv", "--boom", "boom.toml", "--out", "out"];
    let limit = Duration::from_secs(120);
    {
        // Another writer holds the folder.
        let held = std::fs::File::open(&out).unwrap();
        held.lock().unwrap();
        let o = run_in(d, &args, limit);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("another boomplan run is writing this output folder"));
        assert_eq!(std::fs::read(out.join("plan.csv")).unwrap(), b"old");
    }
    let o = run_in(d, &args, limit);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_ne!(std::fs::read(out.join("plan.csv")).unwrap(), b"old");
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp-")), "{names:?}");
}
