//! Bad inputs through the real binary (interface.md "Exit codes"): every
//! case file `tests/bad_inputs/cli_<name>.case` is run in a fresh temporary
//! folder and must end with its exit code and a message fragment on stderr,
//! and never show a Rust panic.
//!
//! # Case file format
//!
//! One directive per line; `#` lines and blank lines between directives are
//! comments.
//!
//! - `args: ARG ARG ..` the command line after `boomplan`, split on
//!   whitespace (no quoting). `{cases}` is replaced by the absolute path of
//!   `tests/bad_inputs`, `{repo}` by the crate root. The working folder is
//!   the temporary folder. `args:` with nothing after it runs `boomplan`
//!   without arguments.
//! - `file: NAME` then the content lines, up to a line `end`: a file in the
//!   temporary folder (parents created). A line `\n` alone in the content
//!   stands for an empty line; `file: NAME` directly followed by `end` makes
//!   an empty file.
//! - `copy: NAME = SRC` copies `SRC` (relative to `tests/bad_inputs`, or
//!   absolute after `{repo}` / `{cases}` substitution) to `NAME`.
//! - `edit: NAME: OLD => NEW` replaces the first occurrence of `OLD` in the
//!   already created `NAME` (the text must occur; a test fixture error
//!   otherwise).
//! - `gen: NAME = rows N` writes a valid path file with `N` data rows;
//!   `gen: NAME = links N` a boom of `N` links (the embedded default boom's
//!   last link repeated); `gen: NAME = bytes HEX` raw bytes.
//! - `exit: N` the expected exit code (required).
//! - `stderr: FRAGMENT` a text stderr must contain (one or more; at least one
//!   required).
//! - `stdout: FRAGMENT` a text stdout must contain (optional).
//! - `exists: NAME` a file that must exist after the run (optional; stands
//!   in for `stderr:` where a run prints nothing there).
//!
//! For every case the test also asserts that neither stdout nor stderr
//! contains `panicked`, `RUST_BACKTRACE` or `internal error`, and that no
//! case runs longer than [`TIMEOUT`].

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest time one case may take (the debug binary; the slowest case, the
/// 1,000,001-row path, takes a few seconds).
const TIMEOUT: Duration = Duration::from_secs(120);

/// Texts that betray a panic or an unhandled error.
const FORBIDDEN: [&str; 3] = ["panicked", "RUST_BACKTRACE", "internal error"];

fn cases_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs")
}

/// One parsed case file.
#[derive(Debug, Default)]
struct Case {
    name: String,
    args: Option<Vec<String>>,
    setup: Vec<Setup>,
    exit: Option<i32>,
    stderr: Vec<String>,
    stdout: Vec<String>,
    exists: Vec<String>,
}

#[derive(Debug)]
enum Setup {
    File(String, Vec<u8>),
    Copy(String, PathBuf),
    Edit(String, String, String),
    Rows(String, usize),
    Links(String, usize),
}

fn subst(s: &str) -> String {
    s.replace("{cases}", &cases_dir().display().to_string())
        .replace("{repo}", env!("CARGO_MANIFEST_DIR"))
}

fn parse_case(path: &Path) -> Result<Case, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let mut c = Case {
        name: path.file_name().unwrap().to_string_lossy().to_string(),
        ..Default::default()
    };
    let mut lines = text.lines().enumerate();
    while let Some((k, line)) = lines.next() {
        let at = |m: &str| format!("{}:{}: {m}", c.name, k + 1);
        let line = line.trim_end();
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let (key, rest) = line
            .split_once(':')
            .ok_or_else(|| at("expected `directive: ...`"))?;
        let rest = rest.trim();
        match key {
            "args" => c.args = Some(subst(rest).split_whitespace().map(String::from).collect()),
            "exit" => c.exit = Some(rest.parse().map_err(|_| at("exit: not a number"))?),
            "stderr" => c.stderr.push(rest.to_string()),
            "stdout" => c.stdout.push(rest.to_string()),
            "exists" => c.exists.push(rest.to_string()),
            "file" => {
                let mut body = String::new();
                loop {
                    let (_, l) = lines.next().ok_or_else(|| at("file: no `end` line"))?;
                    if l == "end" {
                        break;
                    }
                    if l != "\\n" {
                        body.push_str(l);
                    }
                    body.push('\n');
                }
                c.setup
                    .push(Setup::File(rest.to_string(), body.into_bytes()));
            }
            "copy" => {
                let (n, src) = rest.split_once('=').ok_or_else(|| at("copy: NAME = SRC"))?;
                let src = PathBuf::from(subst(src.trim()));
                let src = if src.is_absolute() {
                    src
                } else {
                    cases_dir().join(src)
                };
                c.setup.push(Setup::Copy(n.trim().to_string(), src));
            }
            "edit" => {
                let (n, change) = rest
                    .split_once(": ")
                    .ok_or_else(|| at("edit: NAME: OLD => NEW"))?;
                let (old, new) = change
                    .split_once(" => ")
                    .ok_or_else(|| at("edit: NAME: OLD => NEW"))?;
                c.setup
                    .push(Setup::Edit(n.to_string(), old.to_string(), new.to_string()));
            }
            "gen" => {
                let (n, what) = rest.split_once('=').ok_or_else(|| at("gen: NAME = ..."))?;
                let n = n.trim().to_string();
                let mut w = what.split_whitespace();
                let kind = w.next().unwrap_or_default();
                let arg = w.next().unwrap_or_default();
                match kind {
                    "rows" => c
                        .setup
                        .push(Setup::Rows(n, arg.parse().map_err(|_| at("gen rows: N"))?)),
                    "links" => c.setup.push(Setup::Links(
                        n,
                        arg.parse().map_err(|_| at("gen links: N"))?,
                    )),
                    "bytes" => {
                        let hex: Vec<u8> = (0..arg.len())
                            .step_by(2)
                            .map(|i| u8::from_str_radix(&arg[i..(i + 2).min(arg.len())], 16))
                            .collect::<Result<_, _>>()
                            .map_err(|_| at("gen bytes: HEX"))?;
                        c.setup.push(Setup::File(n, hex));
                    }
                    _ => return Err(at("gen: rows | links | bytes")),
                }
            }
            _ => return Err(at(&format!("unknown directive `{key}`"))),
        }
    }
    if c.args.is_none() {
        return Err(format!("{}: no `args:` line", c.name));
    }
    if c.exit.is_none() {
        return Err(format!("{}: no `exit:` line", c.name));
    }
    if c.stderr.is_empty() && c.exists.is_empty() {
        return Err(format!("{}: no `stderr:` (or `exists:`) line", c.name));
    }
    Ok(c)
}

/// A valid path of `n` data rows: small steps along x from the base boom's
/// start point.
fn rows_file(n: usize) -> Vec<u8> {
    let mut s = String::with_capacity(16 * n + 8);
    s.push_str("x,y\n");
    for i in 0..n {
        s.push_str(&format!("{:.7},8.438\n", 2.4726 + i as f64 * 1e-6));
    }
    s.into_bytes()
}

/// A boom of `n` links: the embedded default boom's last link repeated.
fn links_file(n: usize) -> Vec<u8> {
    let text = boomplan::config::DEFAULT_BOOM_TOML;
    let start = text.rfind("[[links]]").expect("a [[links]] table");
    let end = text.find("[hydraulics]").expect("a [hydraulics] table");
    let mut big = String::from("name = \"long\"\n");
    for _ in 0..n {
        big.push_str(&text[start..end]);
    }
    big.push_str("[limits]\njoint_acceleration = 0.2\n");
    big.into_bytes()
}

fn set_up(c: &Case, dir: &Path) -> Result<(), String> {
    let write = |name: &str, bytes: &[u8]| -> Result<(), String> {
        let p = dir.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", c.name))?;
        }
        std::fs::write(&p, bytes).map_err(|e| format!("{}: {name}: {e}", c.name))
    };
    for s in &c.setup {
        match s {
            Setup::File(n, b) => write(n, b)?,
            Setup::Copy(n, src) => {
                let b = std::fs::read(src)
                    .map_err(|e| format!("{}: copy {}: {e}", c.name, src.display()))?;
                write(n, &b)?;
            }
            Setup::Edit(n, old, new) => {
                let p = dir.join(n);
                let t = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", c.name))?;
                if !t.contains(old.as_str()) {
                    return Err(format!("{}: edit: `{old}` not in {n}", c.name));
                }
                write(n, t.replacen(old.as_str(), new, 1).as_bytes())?;
            }
            Setup::Rows(n, k) => write(n, &rows_file(*k))?,
            Setup::Links(n, k) => write(n, &links_file(*k))?,
        }
    }
    Ok(())
}

/// Run the binary with `args` in `dir`; (exit code, stdout, stderr, time).
fn run(args: &[String], dir: &Path) -> Result<(Option<i32>, String, String, Duration), String> {
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .args(args)
        .current_dir(dir)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    // Drain both pipes on threads so a chatty child cannot block.
    let mut so = child.stdout.take().unwrap();
    let mut se = child.stderr.take().unwrap();
    let h_out = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = so.read_to_end(&mut s);
        s
    });
    let h_err = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = se.read_to_end(&mut s);
        s
    });
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            break st;
        }
        if t0.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("timed out after {TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let out = String::from_utf8_lossy(&h_out.join().unwrap()).to_string();
    let err = String::from_utf8_lossy(&h_err.join().unwrap()).to_string();
    Ok((status.code(), out, err, t0.elapsed()))
}

/// Run one case; `Err` describes every way it went wrong.
fn check_case(c: &Case) -> Result<Duration, String> {
    let dir = tempfile::TempDir::new().map_err(|e| e.to_string())?;
    set_up(c, dir.path())?;
    let args = c.args.as_ref().unwrap();
    let out_dir = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|k| args.get(k + 1))
        .map_or_else(|| dir.path().join("results"), |o| dir.path().join(o));
    let before = snapshot(dir.path(), &out_dir);
    let (code, out, err, took) = run(args, dir.path()).map_err(|e| format!("{}: {e}", c.name))?;
    let mut problems = Vec::new();
    let after = snapshot(dir.path(), &out_dir);
    if before != after {
        let changed: Vec<&PathBuf> = before
            .keys()
            .chain(after.keys())
            .filter(|k| before.get(*k) != after.get(*k))
            .collect();
        problems.push(format!(
            "files outside the output folder changed: {changed:?}"
        ));
    }
    if code != c.exit {
        problems.push(format!("exit code {code:?}, expected {:?}", c.exit));
    }
    for f in &c.stderr {
        if !err.contains(f.as_str()) {
            problems.push(format!("stderr lacks `{f}`"));
        }
    }
    for f in &c.stdout {
        if !out.contains(f.as_str()) {
            problems.push(format!("stdout lacks `{f}`"));
        }
    }
    for f in &c.exists {
        if !dir.path().join(f).is_file() {
            problems.push(format!("no file `{f}` after the run"));
        }
    }
    for bad in FORBIDDEN {
        if out.contains(bad) || err.contains(bad) {
            problems.push(format!("output contains `{bad}`"));
        }
    }
    if problems.is_empty() {
        Ok(took)
    } else {
        Err(format!(
            "{}: {}\n  args: {}\n  stderr: {}\n  stdout: {}",
            c.name,
            problems.join("; "),
            args.join(" "),
            err.trim_end(),
            out.chars().take(400).collect::<String>().trim_end()
        ))
    }
}

/// Every file under `root` but outside `out` (and not `out` itself), with
/// its bytes: what a run must leave alone.
fn snapshot(root: &Path, out: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.starts_with(out) {
                continue;
            }
            let Ok(ft) = e.file_type() else { continue };
            if ft.is_dir() {
                stack.push(p.clone());
                files.insert(p, Vec::new());
            } else if ft.is_file() {
                files.insert(p.clone(), std::fs::read(&p).unwrap_or_default());
            } else {
                files.insert(p, b"(special)".to_vec());
            }
        }
    }
    files
}

fn case_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(cases_dir())
        .expect("tests/bad_inputs exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "case")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("cli_"))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_bad_input_case_fails_cleanly() {
    let files = case_files();
    assert!(files.len() >= 40, "only {} cases", files.len());
    let mut failures = Vec::new();
    let mut codes = [0usize; 5];
    for f in &files {
        let case = match parse_case(f) {
            Ok(c) => c,
            Err(e) => {
                failures.push(format!("bad case file: {e}"));
                continue;
            }
        };
        match check_case(&case) {
            Ok(took) => {
                if let Some(k) = case.exit.and_then(|e| usize::try_from(e).ok())
                    && k < codes.len()
                {
                    codes[k] += 1;
                }
                eprintln!("ok   {:<45} {:>6.2} s", case.name, took.as_secs_f64());
            }
            Err(e) => failures.push(e),
        }
    }
    eprintln!(
        "{} cases; expected exit codes 0: {}, 1: {}, 2: {}, 3: {}, 4: {}",
        files.len(),
        codes[0],
        codes[1],
        codes[2],
        codes[3],
        codes[4]
    );
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn case_format_parses_every_directive() {
    let dir = tempfile::TempDir::new().unwrap();
    let p = dir.path().join("cli_format.case");
    std::fs::write(
        &p,
        "# comment\nargs: solve {cases}/x.csv\nfile: a/b.csv\nx,y\n\\n\n1,2\nend\n\
         file: empty.csv\nend\ngen: r.csv = rows 3\ngen: g.bin = bytes ff00\n\
         edit: a/b.csv: 1,2 => 3,4\nexit: 2\nstderr: one\nstderr: two\nstdout: three\n",
    )
    .unwrap();
    let c = parse_case(&p).unwrap();
    let args = c.args.as_ref().unwrap();
    assert_eq!(args[0], "solve");
    assert!(args[1].ends_with("tests/bad_inputs/x.csv"), "{}", args[1]);
    assert_eq!(c.exit, Some(2));
    assert_eq!(c.stderr, ["one", "two"]);
    assert_eq!(c.stdout, ["three"]);
    let work = tempfile::TempDir::new().unwrap();
    set_up(&c, work.path()).unwrap();
    let read = |n: &str| std::fs::read(work.path().join(n)).unwrap();
    assert_eq!(read("a/b.csv"), b"x,y\n\n3,4\n");
    assert_eq!(read("empty.csv"), b"");
    assert_eq!(read("g.bin"), [0xff, 0x00]);
    let rows = String::from_utf8(read("r.csv")).unwrap();
    assert_eq!(rows.lines().count(), 4);
    assert!(rows.starts_with("x,y\n2.4726000,8.438\n"));
}
