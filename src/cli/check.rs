//! `boomplan check [DIR ...]` (interface.md): solve every problem folder
//! (holding `boom.toml` and `path.csv`) below the given folders (default
//! `problems/`) with the settings of its boom file, judge it against its
//! `[check]` table, write its results to `results/<name>/`, print a table,
//! and exit 1 if any falls short. Problems are solved in parallel over the
//! available cores (rayon); each problem's computation is serial and
//! deterministic, so the results are those of a serial run.

use crate::config::load_boom;
use crate::pipeline::{SolveOptions, solve};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Folders to search for problems (default: problems/).
    pub dirs: Vec<PathBuf>,
    /// Where each problem's results go (default results/).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
}

/// Whether `p` is a regular file itself (a symbolic link is not followed).
fn plain_file(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_file())
}

/// Every folder at or below `dir` holding `boom.toml` and `path.csv`, sorted.
/// Symbolic links are never followed (a link to `.` would solve the same
/// problems again, two such links would never end), and each folder is
/// visited once (by canonical path).
pub fn find_problems(dir: &Path) -> crate::Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Err(crate::Error::io(dir, "not a folder"));
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if !seen.insert(d.canonicalize().map_err(|e| crate::Error::io(&d, e))?) {
            continue;
        }
        if plain_file(&d.join("boom.toml")) && plain_file(&d.join("path.csv")) {
            out.push(d.clone());
        }
        let rd = std::fs::read_dir(&d).map_err(|e| crate::Error::io(&d, e))?;
        for e in rd.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Output name of problem folder `p` found under `root`: its path relative
/// to `root` (`a/p1`, `b/p1`), or its folder name when it is `root` itself.
fn problem_name(root: &Path, p: &Path) -> String {
    match p.strip_prefix(root) {
        Ok(rel) if !rel.as_os_str().is_empty() => rel.to_string_lossy().to_string(),
        _ => p
            .canonicalize()
            .ok()
            .and_then(|c| c.file_name().map(|s| s.to_string_lossy().to_string()))
            .unwrap_or_else(|| "problem".into()),
    }
}

/// Verdict of one problem: its row of the summary table and of
/// `index.html` (`has_page` is set once the results are written).
pub type Verdict = crate::report::html::IndexRow;

fn check_one(dir: &Path, name: &str, out_root: &Path) -> Verdict {
    let name = name.to_string();
    let run = || -> crate::Result<Verdict> {
        let boom = dir.join("boom.toml");
        let spec = load_boom(&boom)?;
        let o = SolveOptions::from_spec(&spec);
        let r = solve(
            &spec,
            &boom.display().to_string(),
            &dir.join("path.csv"),
            &o,
        )?;
        r.write(&out_root.join(&name))?;
        Ok(Verdict {
            name: name.clone(),
            motion_s: r.duration_s,
            max_m: r.tip_error.max_m,
            rms_m: r.tip_error.rms_m,
            residual_m: r.residual.amplitude_m,
            failure: (!r.failures.is_empty()).then(|| r.failures.join("; ")),
            invalid: false,
            has_page: false,
        })
    };
    run().unwrap_or_else(|e| Verdict {
        name: name.clone(),
        motion_s: f64::NAN,
        max_m: f64::NAN,
        rms_m: f64::NAN,
        residual_m: f64::NAN,
        failure: Some(format!("error (exit {}): {e}", e.exit_code())),
        invalid: e.exit_code() == 2,
        has_page: false,
    })
}

/// Run `check`.
pub fn run(a: &CheckArgs) -> crate::Result<()> {
    let dirs = if a.dirs.is_empty() {
        vec![PathBuf::from("problems")]
    } else {
        a.dirs.clone()
    };
    let mut problems: Vec<(PathBuf, String)> = Vec::new();
    for d in &dirs {
        for p in find_problems(d)? {
            let name = problem_name(d, &p);
            if let Some((q, _)) = problems.iter().find(|(_, n)| *n == name) {
                return Err(crate::Error::Usage(format!(
                    "problems {} and {} would both write {}; check them separately or \
                     give them different folder names",
                    q.display(),
                    p.display(),
                    a.out.join(&name).display()
                )));
            }
            problems.push((p, name));
        }
    }
    for (p, _) in &problems {
        crate::io::atomic::protect_inputs(&[&p.join("boom.toml"), &p.join("path.csv")]);
    }
    if problems.is_empty() {
        return Err(crate::Error::Usage(format!(
            "no problem folders (boom.toml + path.csv) under {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let bar = indicatif::ProgressBar::new(problems.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} problems {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut verdicts: Vec<Verdict> = problems
        .par_iter()
        .map(|(p, name)| {
            let v = check_one(p, name, &a.out);
            bar.inc(1);
            bar.set_message(v.name.clone());
            v
        })
        .collect();
    bar.finish_and_clear();
    for v in &mut verdicts {
        v.has_page = a.out.join(&v.name).join("report.html").is_file();
    }
    crate::report::html::write_index(&a.out, &verdicts)?;
    let mut s = format!(
        "{:<22} {:>9} {:>10} {:>10} {:>11}  verdict\n",
        "problem", "motion[s]", "max err[m]", "RMS err[m]", "residual[m]"
    );
    for v in &verdicts {
        s += &format!(
            "{:<22} {:>9.2} {:>10.4} {:>10.4} {:>11.4}  {}\n",
            v.name,
            v.motion_s,
            v.max_m,
            v.rms_m,
            v.residual_m,
            v.verdict()
        );
    }
    let failed = verdicts.iter().filter(|v| v.failure.is_some()).count();
    let invalid = verdicts.iter().filter(|v| v.invalid).count();
    let total = verdicts.len();
    s += &crate::report::html::index_summary(&verdicts);
    s += "\n";
    super::say(&s);
    if invalid == total {
        // Nothing could be judged: the input itself is wrong (exit 2).
        Err(crate::Error::Usage(format!(
            "every problem is invalid ({invalid} of {total}); nothing was judged"
        )))
    } else if failed > invalid {
        Err(crate::Error::Tolerance(format!(
            "{} of {total} problems fell short{}",
            failed - invalid,
            if invalid > 0 {
                format!(", {invalid} invalid")
            } else {
                String::new()
            }
        )))
    } else if invalid > 0 {
        Err(crate::Error::Tolerance(format!(
            "{invalid} of {total} problems invalid (none fell short)"
        )))
    } else {
        Ok(())
    }
}
