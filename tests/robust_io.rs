//! Robustness through the real binary where a case file cannot say it: near
//! duplicate waypoints on a real problem (the plan must not notice them),
//! FIFOs as inputs, symbolic-link loops under `check`, a second writer into
//! a locked output folder, a killed run's temporary files, and output sets
//! replaced as one group (a reader, a killed writer and two writers never
//! leave or see files of two runs together).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The small boom (`tests/bad_inputs/cli_base_boom.txt`) as `dir/boom.toml`
/// and a two-point path within its reach as `dir/path_file`.
fn small_problem(dir: &Path, path_file: &str) {
    std::fs::copy(
        repo().join("tests/bad_inputs/cli_base_boom.txt"),
        dir.join("boom.toml"),
    )
    .unwrap();
    std::fs::write(dir.join(path_file), "x,y\n2.4726,8.4380\n2.9,8.1\n").unwrap();
}

/// Run boomplan in `dir`, killing it after `limit` (a blocked run fails the
/// test instead of hanging it).
fn run_in<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(
    dir: &Path,
    args: &[S],
    limit: Duration,
) -> Output {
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

/// Write `rows` (under an `x,y` header) to `DIR/<name>.csv` and run
/// `boomplan solve` on it with `boom` into `DIR/<out>`.
fn solve_rows(dir: &Path, boom: &str, name: &str, rows: &str, out: &str) -> Output {
    std::fs::write(dir.join(format!("{name}.csv")), format!("x,y\n{rows}")).unwrap();
    run_in(
        dir,
        &[
            "solve",
            &format!("{name}.csv"),
            "--boom",
            boom,
            "--out",
            out,
        ],
        Duration::from_secs(300),
    )
}

#[test]
fn near_duplicate_waypoints_cost_nothing() {
    let tmp = tempfile::TempDir::new().unwrap();
    let boom = repo().join("problems/pump-28m4/boom.toml");
    let boom = boom.to_str().unwrap();
    let solve = |name: &str, rows: &str| {
        let o = solve_rows(tmp.path(), boom, name, rows, name);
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
        assert_near_clean(name, (t, e), (t0, e0));
        if let Some(w) = warning {
            assert!(err.contains(w), "{name}: stderr lacks `{w}`: {err}");
        }
    }
}

/// A variant of the clean line (motion `t` s, tip error `e` m) within 5 %
/// of its motion time and 10 % of its tip error.
fn assert_near_clean(name: &str, (t, e): (f64, f64), (t0, e0): (f64, f64)) {
    assert!(
        (t - t0).abs() <= 0.05 * t0,
        "{name}: motion {t} s vs {t0} s"
    );
    assert!(
        (e - e0).abs() <= 0.10 * e0,
        "{name}: tip error {e} m vs {e0} m"
    );
}

#[test]
fn jogs_cost_little_and_rounded_corners_plan() {
    // On pump-28m4's boom (its [planner] as given, `jog_blend` at its
    // default): a jog in the straight line costs a small slow-down against
    // the clean line, not a refusal.
    let tmp = tempfile::TempDir::new().unwrap();
    let text = std::fs::read_to_string(repo().join("problems/pump-28m4/boom.toml")).unwrap();
    assert!(text.contains("\n[planner]\n") && !text.contains("blend"));
    let with = |name: &str, keys: &str| {
        let t = text.replacen("\n[planner]\n", &format!("\n[planner]\n{keys}\n"), 1);
        std::fs::write(tmp.path().join(name), t).unwrap();
    };
    with("default.toml", "");
    // the jog blend alone: no digitiser-noise conditioning (a 2 mm step is
    // within `path_tolerance`'s default and would be simplified away)
    with("jog.toml", "path_tolerance = 0.0");
    with("nojog.toml", "jog_blend = 0.0\npath_tolerance = 0.0");
    with(
        "rounded.toml",
        "jog_blend = 0.0\ncorner_blend = 0.1\npath_tolerance = 0.0",
    );
    let solve = |boom: &str, name: &str, rows: &str| {
        let out = format!("{name}-{boom}");
        let o = solve_rows(tmp.path(), boom, name, rows, &out);
        let code = o.status.code();
        assert!(
            matches!(code, Some(0 | 1)),
            "{name} on {boom}: exit {code:?}: {}",
            stderr(&o)
        );
        motion_and_error(&tmp.path().join(out))
    };
    let (t0, e0) = solve("default.toml", "clean", "22,7.5\n15,7.5\n");
    for (name, rows) in [
        ("jog01", "22,7.5\n18.5,7.5001\n15,7.5\n"),
        ("jog2", "22,7.5\n18.5,7.502\n15,7.5\n"),
        ("step01", "22,7.5\n18.5,7.5\n18.5,7.5001\n15,7.5001\n"),
    ] {
        let (t, e) = solve("default.toml", name, rows);
        assert_near_clean(name, (t, e), (t0, e0));
    }
    // A 2 mm sideways step: sharp, the time law must crawl around two
    // corners 2 mm apart; smoothed as one jog it costs a fraction of that
    // (what is left is the planner's choice of poses for the changed path).
    let step = "22,7.5\n18.5,7.5\n18.5,7.502\n15,7.502\n";
    let (t_sharp, _) = solve("nojog.toml", "step2", step);
    let (t, e) = solve("jog.toml", "step2", step);
    assert!(t < 0.5 * t_sharp, "jog smoothed {t} s vs sharp {t_sharp} s");
    assert!(t < 1.6 * t0, "{t} s vs {t0} s for the clean line");
    assert!(e < 1.5 * e0, "tip error {e} m vs {e0} m");
    // With the default `path_tolerance` the step is within the tolerance
    // and the path is the clean line.
    let (t, _) = solve("default.toml", "step2", step);
    assert!(
        (t - t0).abs() <= 0.02 * t0,
        "{t} s vs {t0} s for the clean line"
    );
    // Corners rounded one by one: a 20 mm step (each corner can take only
    // half of the 20 mm between them) is planned, not refused.
    let (t, e) = solve(
        "rounded.toml",
        "step20",
        "22,7.5\n18.5,7.5\n18.5,7.52\n15,7.52\n",
    );
    assert!(t.is_finite() && e.is_finite() && t >= t0, "{t} s, {e} m");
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
    small_problem(&p, "path.csv");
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
    small_problem(d, "path.csv");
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

/// The files of one solve that do not vary from run to run of the same input.
const SET: [&str; 4] = ["plan.csv", "sim.csv", "tip.svg", "error.svg"];
/// Every file a solve writes.
const ALL: [&str; 6] = [
    "error.svg",
    "plan.csv",
    "report.html",
    "report.json",
    "sim.csv",
    "tip.svg",
];

/// A folder with the small boom and two paths `a.csv`, `b.csv` whose plans
/// differ, and the reference outputs of each (`ref-a`, `ref-b`).
fn two_inputs() -> (tempfile::TempDir, [Vec<Vec<u8>>; 2]) {
    let tmp = tempfile::TempDir::new().unwrap();
    let d = tmp.path();
    small_problem(d, "a.csv");
    std::fs::write(d.join("b.csv"), "x,y\n2.4726,8.4380\n2.7,8.3\n2.9,8.1\n").unwrap();
    let refs: [Vec<Vec<u8>>; 2] = ["a", "b"].map(|n| {
        let o = run_in(
            d,
            &solve_args(n, &format!("ref-{n}")),
            Duration::from_secs(60),
        );
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        SET.iter()
            .map(|f| std::fs::read(d.join(format!("ref-{n}")).join(f)).unwrap())
            .collect()
    });
    assert_ne!(refs[0][0], refs[1][0], "the two plans must differ");
    (tmp, refs)
}

fn solve_args(input: &str, out: &str) -> Vec<String> {
    [
        "solve",
        &format!("{input}.csv"),
        "--boom",
        "boom.toml",
        "--out",
        out,
    ]
    .map(String::from)
    .to_vec()
}

fn spawn(dir: &Path, args: &[String]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("boomplan starts")
}

/// Read the set in `dir` (a path that stays on one folder while it is read,
/// e.g. `/proc/self/fd/N`). `None` if a file is missing (the set was swapped
/// out and removed while being read); otherwise which input the report names
/// (0 for `a.csv`, 1 for `b.csv`) and whether every file is that input's.
fn read_set(dir: &Path, refs: &[Vec<Vec<u8>>; 2]) -> Option<(usize, bool)> {
    let report = std::fs::read_to_string(dir.join("report.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&report).expect("report.json is whole");
    let k = match v["path"]["file"].as_str() {
        Some("a.csv") => 0,
        Some("b.csv") => 1,
        other => panic!("report names {other:?}"),
    };
    let mut same = true;
    for (f, want) in SET.iter().zip(&refs[k]) {
        same &= std::fs::read(dir.join(f)).ok()? == *want;
    }
    Some((k, same))
}

/// The names in `dir`, sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

/// The folder `out` holds exactly one run's whole set.
fn assert_one_whole_set(d: &Path, refs: &[Vec<Vec<u8>>; 2], what: &str) {
    let out = d.join("out");
    assert_eq!(names_in(&out), ALL, "{what}");
    let (k, same) = read_set(&out, refs).expect("all files present");
    assert!(same, "{what}: files of two runs (report names input {k})");
}

#[test]
fn a_reader_never_sees_two_runs_files_together() {
    let (tmp, refs) = two_inputs();
    let d = tmp.path().to_path_buf();
    let out = d.join("out");
    let o = run_in(&d, &solve_args("a", "out"), Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let done = done.clone();
        let refs = refs.clone();
        std::thread::spawn(move || {
            use std::os::fd::AsRawFd;
            let (mut whole, mut mixed, mut gone, mut seen) = (0, 0, 0, [0; 2]);
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                // One open folder: every file is read from the same set.
                let f = std::fs::File::open(&out).unwrap();
                let at = PathBuf::from(format!("/proc/self/fd/{}", f.as_raw_fd()));
                match read_set(&at, &refs) {
                    Some((k, true)) => {
                        whole += 1;
                        seen[k] += 1;
                    }
                    Some((_, false)) => mixed += 1,
                    None => gone += 1,
                }
            }
            (whole, mixed, gone, seen)
        })
    };
    for i in 0..30 {
        let o = run_in(
            &d,
            &solve_args(["b", "a"][i % 2], "out"),
            Duration::from_secs(60),
        );
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let (whole, mixed, gone, seen) = reader.join().unwrap();
    assert_eq!(
        mixed, 0,
        "mixed sets read: {mixed} (whole {whole}, gone {gone})"
    );
    assert!(
        seen[0] > 0 && seen[1] > 0,
        "whole sets read per input: {seen:?}"
    );
    assert_one_whole_set(&d, &refs, "after the runs");
}

#[test]
fn a_killed_run_leaves_the_previous_set_and_the_next_run_cleans_up() {
    let (tmp, refs) = two_inputs();
    let d = tmp.path();
    let o = run_in(d, &solve_args("a", "out"), Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // A folder a run killed before its exchange left beside the output.
    let left = d.join(".out.tmp-999999-0");
    std::fs::create_dir(&left).unwrap();
    std::fs::write(left.join("plan.csv"), "partial").unwrap();
    // A folder that only looks similar is not ours.
    std::fs::create_dir(d.join(".out.tmp-keep.me")).unwrap();
    for k in 0..16u64 {
        let mut child = spawn(d, &solve_args(["b", "a"][k as usize % 2], "out"));
        std::thread::sleep(Duration::from_millis(8 * k));
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        assert_one_whole_set(d, &refs, &format!("killed after {} ms", 8 * k));
    }
    let o = run_in(d, &solve_args("b", "out"), Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_one_whole_set(d, &refs, "after a whole run");
    assert_eq!(read_set(&d.join("out"), &refs), Some((1, true)));
    let siblings: Vec<String> = names_in(d)
        .into_iter()
        .filter(|n| n.starts_with(".out."))
        .collect();
    assert_eq!(siblings, [".out.tmp-keep.me"]);
}

#[test]
fn two_writers_into_one_folder_leave_one_runs_set() {
    let (tmp, refs) = two_inputs();
    let d = tmp.path();
    let (mut ok, mut refused) = (0, 0);
    for round in 0..10 {
        let mut a = spawn(d, &solve_args("a", "out"));
        let mut b = spawn(d, &solve_args("b", "out"));
        for c in [&mut a, &mut b] {
            let status = c.wait().unwrap();
            let mut err = String::new();
            std::io::Read::read_to_string(c.stderr.as_mut().unwrap(), &mut err).unwrap();
            match status.code() {
                Some(0) => ok += 1,
                Some(2) => {
                    assert!(err.contains("another boomplan run"), "{err}");
                    refused += 1;
                }
                other => panic!("round {round}: exit {other:?}: {err}"),
            }
        }
        assert_one_whole_set(d, &refs, &format!("round {round}"));
    }
    assert!(
        ok >= 10,
        "at least one writer per round ends the job: {ok} ok, {refused} refused"
    );
}
