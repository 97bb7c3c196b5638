//! Measured runs (interface.md "log.csv"): the time form `t` with any of
//! `alpha_1..n` (rad), `stroke_1..n` (m), `p_a_1..n`, `p_b_1..n` (bar),
//! `u_1..n` (spool command, -1..1), `tip_x`, `tip_y` (m); the frequency form
//! `alpha_1..n, f1, f2` (Hz), one measured pose a row.

use std::path::Path;

use crate::io::csv_read::NumericCsv;
use crate::{Error, Result};

/// Most data rows read from one log.
pub const MAX_ROWS: usize = 2_000_000;

/// Most leading rows at rest averaged for the start pose.
pub const START_ROWS: usize = 50;

/// What a measured signal is (its noise group and unit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SignalKind {
    /// Joint angle `alpha_i` (rad, relative, model.md 1).
    Alpha,
    /// Cylinder pin-to-pin length `y_i` (m, model.md 6).
    Stroke,
    /// Piston-side chamber pressure `p_A,i` (bar).
    PressureA,
    /// Rod-side chamber pressure `p_B,i` (bar).
    PressureB,
    /// Tip `x` (m, world frame).
    TipX,
    /// Tip `y` (m, world frame).
    TipY,
}

impl SignalKind {
    /// Noise group named by `--noise` (`alpha`, `stroke`, `p`, `tip`).
    pub fn group(self) -> &'static str {
        match self {
            SignalKind::Alpha => "alpha",
            SignalKind::Stroke => "stroke",
            SignalKind::PressureA | SignalKind::PressureB => "p",
            SignalKind::TipX | SignalKind::TipY => "tip",
        }
    }

    /// Unit of the signal in log.csv.
    pub fn unit(self) -> &'static str {
        match self {
            SignalKind::Alpha => "rad",
            SignalKind::PressureA | SignalKind::PressureB => "bar",
            _ => "m",
        }
    }

    /// Least noise level assumed when estimating it (the resolution of a
    /// good sensor): 1 urad, 1 um, 1 mbar, 0.1 mm. It keeps a noiseless
    /// (simulated) signal from getting an unbounded weight.
    pub fn noise_floor(self) -> f64 {
        match self {
            SignalKind::Alpha => 1e-6,
            SignalKind::Stroke => 1e-6,
            SignalKind::PressureA | SignalKind::PressureB => 1e-3,
            SignalKind::TipX | SignalKind::TipY => 1e-4,
        }
    }
}

/// One measured signal of a time run.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Column name in log.csv (`alpha_2`, `p_a_1`, `tip_x`, ..).
    pub name: String,
    /// What it is.
    pub kind: SignalKind,
    /// 0-based joint for per-joint signals.
    pub joint: Option<usize>,
    /// One value per row, in the log's unit.
    pub values: Vec<f64>,
}

/// A measured run in time: replayed through the recorded spool commands,
/// or, with a plan, the plan driven by the controller.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeRun {
    /// The file, for messages.
    pub file: String,
    /// s, strictly increasing.
    pub t: Vec<f64>,
    /// Spool command per row, per joint (0 for joints without a cylinder).
    pub u: Vec<Vec<f64>>,
    /// rad, the start pose: the first row's joint angles, averaged over the
    /// leading rows at rest (all `|u_i| < 1e-3`, at most [`START_ROWS`]).
    pub alpha0: Vec<f64>,
    /// The measured signals (u excluded).
    pub signals: Vec<Signal>,
    /// Rows averaged for `alpha0`.
    pub start_rows: usize,
    /// The plan (plan.csv) of a closed-loop run: simulated under the
    /// controller from its first pose, the spool commands `u` unused.
    pub plan: Option<std::sync::Arc<crate::sim::trajectory::PlanSamples>>,
}

impl TimeRun {
    /// The run with its start pose set from its angles: the mean of the
    /// leading rows at rest (every spool command below 1e-3, at most
    /// [`START_ROWS`]), the first row alone when the commands move at once.
    /// Averaging keeps the angle sensors' noise out of the start pose, which
    /// the open-loop replay would carry through the whole run.
    pub fn with_start_pose(mut self) -> Self {
        let rest = self
            .u
            .iter()
            .take(START_ROWS)
            .take_while(|r| r.iter().all(|v| v.abs() < 1e-3))
            .count()
            .max(1);
        for i in 0..self.alpha0.len() {
            if let Some(s) = self
                .signals
                .iter()
                .find(|s| s.kind == SignalKind::Alpha && s.joint == Some(i))
            {
                self.alpha0[i] = s.values[..rest].iter().sum::<f64>() / rest as f64;
            }
        }
        self.start_rows = rest;
        self
    }
}

/// Measured natural frequencies at given poses.
#[derive(Debug, Clone, PartialEq)]
pub struct FreqRun {
    /// The file, for messages.
    pub file: String,
    /// rad, one pose per row.
    pub poses: Vec<Vec<f64>>,
    /// Hz, `f1` and `f2` per row (`None` where the column is absent).
    pub f: Vec<[Option<f64>; 2]>,
}

/// A measured run of either form.
#[derive(Debug, Clone, PartialEq)]
pub enum Run {
    /// Time form.
    Time(TimeRun),
    /// Frequency form.
    Freq(FreqRun),
}

impl Run {
    /// The file, for messages.
    pub fn file(&self) -> &str {
        match self {
            Run::Time(r) => &r.file,
            Run::Freq(r) => &r.file,
        }
    }
}

/// Read a log of a boom with `n` joints; `has_cylinder[i]` says which joints
/// need a `u_i` column.
pub fn read_run(path: &Path, n: usize, has_cylinder: &[bool]) -> Result<Run> {
    read_run_with(path, n, has_cylinder, true)
}

/// [`read_run`]; `require_u` false reads a time log without spool commands
/// (a closed-loop run, simulated from its plan; `u` then reads 0).
pub fn read_run_with(path: &Path, n: usize, has_cylinder: &[bool], require_u: bool) -> Result<Run> {
    let file = path.display().to_string();
    if !path.is_file() {
        return Err(Error::io(path, "not a readable file"));
    }
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    parse_run_with(f, &file, n, has_cylinder, require_u)
}

/// [`read_run`] from any reader, `file` naming it in messages.
pub fn parse_run<R: std::io::Read>(
    reader: R,
    file: &str,
    n: usize,
    has_cylinder: &[bool],
) -> Result<Run> {
    parse_run_with(reader, file, n, has_cylinder, true)
}

/// [`read_run_with`] from any reader.
pub fn parse_run_with<R: std::io::Read>(
    reader: R,
    file: &str,
    n: usize,
    has_cylinder: &[bool],
    require_u: bool,
) -> Result<Run> {
    let mut csv = NumericCsv::open(reader, file, MAX_ROWS)?;
    let hl = csv.header_line();
    let known = |h: &str| {
        let per_joint = ["alpha_", "stroke_", "p_a_", "p_b_", "u_"];
        h == "t"
            || h == "tip_x"
            || h == "tip_y"
            || h == "f1"
            || h == "f2"
            || per_joint.iter().any(|p| {
                h.strip_prefix(p)
                    .and_then(|k| k.parse::<usize>().ok())
                    .is_some_and(|k| (1..=n).contains(&k))
            })
    };
    if let Some(h) = csv.header().iter().find(|h| !known(h)) {
        return Err(csv.err(format!(
            "line {hl}: column `{h}` is not a log.csv column for a boom of {n} joints \
             (t, alpha_i, stroke_i, p_a_i, p_b_i, u_i, tip_x, tip_y; or alpha_i, f1, f2)"
        )));
    }
    let alpha_cols: Vec<Option<usize>> = (1..=n)
        .map(|i| csv.column(&format!("alpha_{i}")))
        .collect::<Result<_>>()?;
    let (f1, f2) = (csv.column("f1")?, csv.column("f2")?);
    if f1.is_some() || f2.is_some() {
        let mut cols: Vec<(usize, String)> = Vec::new();
        for (i, c) in alpha_cols.iter().enumerate() {
            let c = c.ok_or_else(|| {
                csv.err(format!(
                    "line {hl}: a frequency log needs alpha_1..alpha_{n}; alpha_{} is missing",
                    i + 1
                ))
            })?;
            cols.push((c, format!("alpha_{}", i + 1)));
        }
        let fc: Vec<(usize, String)> = [(f1, "f1"), (f2, "f2")]
            .iter()
            .filter_map(|(c, s)| c.map(|c| (c, s.to_string())))
            .collect();
        cols.extend(fc.iter().cloned());
        let spec: Vec<(usize, &str)> = cols.iter().map(|(c, s)| (*c, s.as_str())).collect();
        let mut row = vec![0.0; spec.len()];
        let mut poses = Vec::new();
        let mut fs = Vec::new();
        while let Some(line) = csv.next_row(&spec, &mut row)? {
            let mut f = [None, None];
            for (k, (_, name)) in fc.iter().enumerate() {
                let v = row[n + k];
                if v.is_nan() || v <= 0.0 {
                    return Err(csv.err(format!("line {line}: {name} must be > 0 Hz (got {v})")));
                }
                f[if name == "f1" { 0 } else { 1 }] = Some(v);
            }
            poses.push(row[..n].to_vec());
            fs.push(f);
        }
        if poses.is_empty() {
            return Err(csv.err("no data rows"));
        }
        return Ok(Run::Freq(FreqRun {
            file: file.to_string(),
            poses,
            f: fs,
        }));
    }
    let tc = csv.require(
        "t",
        "the time of each row (s), or f1/f2 for a frequency log",
    )?;
    let mut spec: Vec<(usize, String)> = vec![(tc, "t".into())];
    let mut u_cols = vec![None; n];
    for i in 0..n {
        let name = format!("u_{}", i + 1);
        match csv.column(&name)? {
            Some(c) => {
                u_cols[i] = Some(spec.len());
                spec.push((c, name));
            }
            None if require_u && has_cylinder.get(i).copied().unwrap_or(false) => {
                return Err(csv.err(format!(
                    "line {hl}: column `{name}` (the recorded spool command of joint {}) is \
                     missing: a replayed run needs u_i for every joint with a cylinder (a \
                     closed-loop run gives its plan instead: fit --plan plan.csv)",
                    i + 1
                )));
            }
            None => {}
        }
    }
    for (i, c) in alpha_cols.iter().enumerate() {
        if c.is_none() {
            return Err(csv.err(format!(
                "line {hl}: column `alpha_{}` is missing: the first row's angles give the \
                 start pose",
                i + 1
            )));
        }
    }
    let mut sigs: Vec<(usize, SignalKind, Option<usize>, String)> = Vec::new();
    for (prefix, kind) in [
        ("alpha", SignalKind::Alpha),
        ("stroke", SignalKind::Stroke),
        ("p_a", SignalKind::PressureA),
        ("p_b", SignalKind::PressureB),
    ] {
        for i in 0..n {
            let name = format!("{prefix}_{}", i + 1);
            if let Some(c) = csv.column(&name)? {
                if kind != SignalKind::Alpha && !has_cylinder.get(i).copied().unwrap_or(false) {
                    return Err(csv.err(format!(
                        "line {hl}: column `{name}`: joint {} has no cylinder",
                        i + 1
                    )));
                }
                sigs.push((c, kind, Some(i), name));
            }
        }
    }
    for (name, kind) in [("tip_x", SignalKind::TipX), ("tip_y", SignalKind::TipY)] {
        if let Some(c) = csv.column(name)? {
            sigs.push((c, kind, None, name.to_string()));
        }
    }
    let first_sig = spec.len();
    spec.extend(sigs.iter().map(|(c, _, _, s)| (*c, s.clone())));
    let cols: Vec<(usize, &str)> = spec.iter().map(|(c, s)| (*c, s.as_str())).collect();
    let mut row = vec![0.0; cols.len()];
    let mut t = Vec::new();
    let mut u = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); sigs.len()];
    while let Some(line) = csv.next_row(&cols, &mut row)? {
        if let Some(&last) = t.last()
            && (row[0].is_nan() || row[0] <= last)
        {
            return Err(csv.err(format!(
                "line {line}: t = {} is not after the previous row's {last}",
                row[0]
            )));
        }
        t.push(row[0]);
        let mut ur = vec![0.0; n];
        for i in 0..n {
            if let Some(k) = u_cols[i] {
                let v = row[k];
                if !(-1.0..=1.0).contains(&v) {
                    return Err(csv.err(format!(
                        "line {line}: u_{} = {v} is outside the spool range -1..1",
                        i + 1
                    )));
                }
                ur[i] = v;
            }
        }
        u.push(ur);
        for (k, vs) in values.iter_mut().enumerate() {
            vs.push(row[first_sig + k]);
        }
    }
    if t.len() < 3 {
        return Err(csv.err(format!(
            "{} data rows: a time log needs at least 3",
            t.len()
        )));
    }
    let signals: Vec<Signal> = sigs
        .into_iter()
        .zip(values)
        .map(|((_, kind, joint, name), values)| Signal {
            name,
            kind,
            joint,
            values,
        })
        .collect();
    Ok(Run::Time(
        TimeRun {
            file: file.to_string(),
            t,
            u,
            alpha0: vec![0.0; n],
            signals,
            start_rows: 1,
            plan: None,
        }
        .with_start_pose(),
    ))
}

/// Noise level (standard deviation) of a sampled signal estimated from its
/// second differences: for a signal smooth on the sampling scale plus white
/// noise of deviation `sigma`, `d_k = x_{k+1} - 2 x_k + x_{k-1}` has
/// deviation `sqrt(6) sigma`; the median absolute value (robust to the few
/// samples where the motion itself bends sharply) gives
/// `sigma = 1.4826 median|d_k| / sqrt(6)`. Never below `floor`.
pub fn estimate_noise(values: &[f64], floor: f64) -> f64 {
    if values.len() < 3 {
        return floor;
    }
    let mut d: Vec<f64> = values
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    d.sort_by(|a, b| a.total_cmp(b));
    let m = d.len();
    let med = if m % 2 == 1 {
        d[m / 2]
    } else {
        0.5 * (d[m / 2 - 1] + d[m / 2])
    };
    (1.4826 * med / 6f64.sqrt()).max(floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_estimate_recovers_white_noise_on_a_smooth_signal() {
        // deterministic pseudo-normal noise: sum of 12 uniforms minus 6
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut uni = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let sigma = 2.0;
        let v: Vec<f64> = (0..20_000)
            .map(|k| {
                let g: f64 = (0..12).map(|_| uni()).sum::<f64>() - 6.0;
                150.0 + 40.0 * (k as f64 * 0.003).sin() + sigma * g
            })
            .collect();
        let est = estimate_noise(&v, 1e-3);
        assert!((est / sigma - 1.0).abs() < 0.05, "estimated {est}");
        // noiseless: the floor
        let smooth: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.001).sin()).collect();
        assert_eq!(estimate_noise(&smooth, 1e-3), 1e-3);
    }

    #[test]
    fn time_log_needs_u_for_cylinders_and_increasing_t() {
        let ok = "t,alpha_1,u_1,p_a_1\n0,1.0,0,100\n0.1,1.0,0.1,101\n0.2,1.01,0.2,102\n";
        let r = parse_run(ok.as_bytes(), "log.csv", 1, &[true]).unwrap();
        let Run::Time(r) = r else { panic!() };
        assert_eq!(r.alpha0, vec![1.0]);
        assert_eq!(r.signals.len(), 2);
        let e = parse_run(
            "t,alpha_1\n0,1\n1,1\n2,1\n".as_bytes(),
            "log.csv",
            1,
            &[true],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("u_1"), "{e}");
        let e = parse_run(
            "t,alpha_1,u_1\n0,1,0\n1,1,0\n1,1,0\n".as_bytes(),
            "log.csv",
            1,
            &[true],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 4"), "{e}");
        let e = parse_run("t,alpha_1,u_1,bogus\n".as_bytes(), "log.csv", 1, &[true])
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
    }

    #[test]
    fn frequency_log() {
        let r = parse_run(
            "alpha_1,alpha_2,f1\n0.5,-0.2,1.25\n".as_bytes(),
            "freq.csv",
            2,
            &[true, true],
        )
        .unwrap();
        let Run::Freq(r) = r else { panic!() };
        assert_eq!(r.f, vec![[Some(1.25), None]]);
    }
}
