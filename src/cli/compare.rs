//! `boomplan compare A.csv B.csv [--json]` (interface.md "Commands"): the
//! distance between two tip tracks over their common time span.

use std::path::PathBuf;

use crate::Result;
use crate::report::compare::{Comparison, compare, read_track};

/// Arguments of `compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// First track: CSV with columns `t, tip_x, tip_y` or `t, x, y`.
    pub a: PathBuf,
    /// Second track, same format.
    pub b: PathBuf,
    /// Print JSON (`max_m`, `rms_m`, `t_of_max_s`, `t_start_s`, `t_end_s`,
    /// `samples`) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The JSON object printed by `compare --json`.
pub fn to_json(c: &Comparison) -> serde_json::Value {
    serde_json::json!({
        "max_m": c.max_m,
        "rms_m": c.rms_m,
        "t_of_max_s": c.t_of_max_s,
        "t_start_s": c.common_span[0],
        "t_end_s": c.common_span[1],
        "samples": c.samples,
    })
}

/// The human-readable table printed by `compare`.
pub fn to_table(args: &CompareArgs, c: &Comparison) -> String {
    format!(
        "compare {} vs {}\n\
         \x20 common span    {:.3} .. {:.3} s ({} samples)\n\
         \x20 max distance   {:.6} m at t = {:.3} s\n\
         \x20 RMS distance   {:.6} m (time-weighted)\n",
        args.a.display(),
        args.b.display(),
        c.common_span[0],
        c.common_span[1],
        c.samples,
        c.max_m,
        c.t_of_max_s,
        c.rms_m,
    )
}

/// Run `compare`: read both tracks, compare, print.
pub fn run(args: &CompareArgs) -> Result<()> {
    let a = read_track(&args.a)?;
    let b = read_track(&args.b)?;
    let c = compare(&a, &b)?;
    if args.json {
        super::say(&format!("{}\n", to_json(&c)));
    } else {
        super::say(&to_table(args, &c));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_keys_and_table_from_files() {
        let d = tempfile::tempdir().unwrap();
        let pa = d.path().join("a.csv");
        let pb = d.path().join("b.csv");
        std::fs::write(&pa, "t,tip_x,tip_y\n0,0,0\n2,2,0\n").unwrap();
        std::fs::write(&pb, "t,x,y\n1,1,0.3\n3,3,0.3\n").unwrap();
        let args = CompareArgs {
            a: pa,
            b: pb,
            json: true,
        };
        run(&args).unwrap();
        let c = compare(&read_track(&args.a).unwrap(), &read_track(&args.b).unwrap()).unwrap();
        let j = to_json(&c);
        assert!((j["max_m"].as_f64().unwrap() - 0.3).abs() < 1e-12);
        assert!((j["rms_m"].as_f64().unwrap() - 0.3).abs() < 1e-12);
        assert_eq!(j["t_start_s"].as_f64(), Some(1.0));
        assert_eq!(j["t_end_s"].as_f64(), Some(2.0));
        assert_eq!(j["samples"].as_u64(), Some(2));
        assert!(j["t_of_max_s"].is_number());
        let table = to_table(&args, &c);
        assert!(table.contains("1.000 .. 2.000 s (2 samples)"), "{table}");
        assert!(table.contains("max distance   0.300000 m"), "{table}");
    }

    #[test]
    fn missing_file_is_exit_2() {
        let args = CompareArgs {
            a: "/nonexistent/a.csv".into(),
            b: "/nonexistent/b.csv".into(),
            json: false,
        };
        let e = run(&args).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("/nonexistent/a.csv"));
    }
}
