//! Whole-or-nothing file output (interface.md "Exit codes": output files are
//! written whole or not at all; an error never leaves a half-written results
//! folder and never clobbers a previous good result).
//!
//! Every file is first written under a temporary name in the target's own
//! folder (so the final `rename` stays on one file system and is atomic),
//! flushed to disk with `fsync`, and only then renamed over the target.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::{Error, Result};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Canonical paths of this run's input files: no output may replace them.
static PROTECTED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Declare `paths` inputs of this run: [`OutputDir::write_all`] then refuses
/// (before touching any file) to write over any of them, compared by
/// canonical path (so `--out .` beside an input named `plan.csv`, or a link
/// to it, is caught).
pub fn protect_inputs(paths: &[&Path]) {
    let mut v = PROTECTED.lock().unwrap_or_else(|e| e.into_inner());
    v.extend(paths.iter().filter_map(|p| p.canonicalize().ok()));
}

/// Whether `target` is a declared input.
fn is_protected(target: &Path) -> bool {
    let Ok(c) = target.canonicalize() else {
        return false;
    };
    PROTECTED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .contains(&c)
}

/// Whether a file name is one of ours left behind by a killed run
/// (`.<name>.tmp-<pid>-<n>`).
fn is_leftover(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// A fresh temporary name beside `target`: `.<name>.tmp-<pid>-<n>`.
fn temp_path(target: &Path) -> Result<PathBuf> {
    let name = target
        .file_name()
        .ok_or_else(|| Error::io(target, "not a file name"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp = std::ffi::OsString::from(".");
    tmp.push(name);
    tmp.push(format!(".tmp-{}-{n}", std::process::id()));
    Ok(target.with_file_name(tmp))
}

/// Write `target`'s content to a new temporary file with `fill`, fsync it;
/// returns the temporary path. On error the temporary file is removed.
fn write_temp<F>(target: &Path, fill: F) -> Result<PathBuf>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let tmp = temp_path(target)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| Error::io(target, format!("cannot create a temporary file: {e}")))?;
    let mut w = BufWriter::new(file);
    let res = fill(&mut w)
        .and_then(|()| w.flush())
        .and_then(|()| w.get_ref().sync_all());
    drop(w);
    match res {
        Ok(()) => Ok(tmp),
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            Err(Error::io(target, e))
        }
    }
}

/// Flush the folder entry of a rename to disk (best effort; not all
/// platforms can open a folder for syncing).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder,
/// fsync, rename into place. Readers see the old content or the new, never a
/// part; on error the old content is untouched.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic_write_with(path, |w| w.write_all(bytes))
}

/// Like [`atomic_write`], the content produced by `fill`; if `fill` fails,
/// nothing is renamed and the temporary file is removed.
pub fn atomic_write_with<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let tmp = write_temp(path, fill)?;
    if let Err(e) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    sync_dir(parent_of(path));
    Ok(())
}

/// An output folder whose files are replaced as a group, held under an
/// advisory lock (`flock` on the folder) while this value lives: a second
/// run writing the same folder at the same time is refused.
#[derive(Debug, Clone)]
pub struct OutputDir {
    dir: PathBuf,
    _lock: Arc<File>,
}

impl OutputDir {
    /// Create the folder `dir` (and its parents) if needed and check that
    /// files can be written in it.
    pub fn create(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::io(dir, "the output path is not a folder"));
        }
        fs::create_dir_all(dir)
            .map_err(|e| Error::io(dir, format!("cannot create the output folder: {e}")))?;
        let probe = temp_path(&dir.join("write-probe"))?;
        OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&probe)
            .map_err(|e| Error::io(dir, format!("cannot write in the output folder: {e}")))?;
        let _ = fs::remove_file(&probe);
        let lock = File::open(dir).map_err(|e| Error::io(dir, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => {
                return Err(Error::io(
                    dir,
                    "another boomplan run is writing this output folder (it holds the \
                     folder's lock); wait for it to end or choose another --out",
                ));
            }
            Err(fs::TryLockError::Error(e)) => {
                return Err(Error::io(
                    dir,
                    format!("cannot lock the output folder: {e}"),
                ));
            }
        }
        // Under the lock no other run is writing here: temporary files are
        // leftovers of a killed run.
        if let Ok(rd) = fs::read_dir(dir) {
            for e in rd.flatten() {
                if e.file_type().is_ok_and(|t| t.is_file())
                    && is_leftover(&e.file_name().to_string_lossy())
                {
                    let _ = fs::remove_file(e.path());
                }
            }
        }
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            _lock: Arc::new(lock),
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Write one file `name` (a plain file name) atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf> {
        let mut out = self.write_all(&[(name, bytes)])?;
        Ok(out.remove(0))
    }

    /// Write several files as a group: all are written to temporary names
    /// and fsynced first; only when every one succeeded are they renamed
    /// into place. On an error before the renames, no target is touched and
    /// the temporary files are removed. (A rename itself failing midway, on
    /// a healthy local file system, is not expected after the checks made
    /// here; the targets then hold a mix of old and new whole files, never a
    /// partial one.) Returns the written paths, in order.
    pub fn write_all(&self, files: &[(&str, &[u8])]) -> Result<Vec<PathBuf>> {
        let mut targets = Vec::with_capacity(files.len());
        for (name, _) in files {
            let p = Path::new(name);
            let plain = p.components().count() == 1
                && matches!(p.components().next(), Some(std::path::Component::Normal(_)));
            if !plain {
                return Err(Error::io(
                    self.dir.join(name),
                    "an output file name must be a plain file name",
                ));
            }
            let target = self.dir.join(name);
            if target.is_dir() {
                return Err(Error::io(&target, "a folder of this name is in the way"));
            }
            if is_protected(&target) {
                return Err(Error::io(
                    &target,
                    "the output would replace an input file of this run; choose another --out",
                ));
            }
            if targets.contains(&target) {
                return Err(Error::io(&target, "named twice in one output group"));
            }
            targets.push(target);
        }
        let mut temps: Vec<PathBuf> = Vec::with_capacity(files.len());
        for ((_, bytes), target) in files.iter().zip(&targets) {
            match write_temp(target, |w| w.write_all(bytes)) {
                Ok(t) => temps.push(t),
                Err(e) => {
                    for t in &temps {
                        let _ = fs::remove_file(t);
                    }
                    return Err(e);
                }
            }
        }
        for (k, (tmp, target)) in temps.iter().zip(&targets).enumerate() {
            if let Err(e) = fs::rename(tmp, target) {
                for t in &temps[k..] {
                    let _ = fs::remove_file(t);
                }
                return Err(Error::io(target, e));
            }
        }
        sync_dir(&self.dir);
        Ok(targets)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces_whole() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.csv");
        atomic_write(&p, b"first").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"first");
        atomic_write(&p, b"second, longer").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second, longer");
        assert_eq!(names(d.path()), vec!["a.csv"]);
    }

    #[test]
    fn failing_writer_leaves_previous_content_and_no_temp() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("plan.csv");
        atomic_write(&p, b"good old result").unwrap();
        let err = atomic_write_with(&p, |w| {
            // Half the content goes out (and is flushed to the temporary
            // file) before the failure.
            w.write_all(&[b'x'; 100_000])?;
            w.flush()?;
            Err(std::io::Error::other("simulated failure"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("simulated failure"));
        assert_eq!(err.exit_code(), 2);
        assert_eq!(fs::read(&p).unwrap(), b"good old result");
        assert_eq!(names(d.path()), vec!["plan.csv"]);
    }

    #[test]
    fn target_is_never_seen_partial() {
        // While a large file is written, the target still holds the old
        // content: checked from inside the writer, after most bytes are out.
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("sim.csv");
        atomic_write(&p, b"old").unwrap();
        let seen = std::cell::Cell::new(Vec::new());
        atomic_write_with(&p, |w| {
            w.write_all(&vec![b'n'; 1 << 20])?;
            w.flush()?;
            seen.set(fs::read(&p)?);
            w.write_all(b"end")
        })
        .unwrap();
        assert_eq!(seen.take(), b"old");
        let new = fs::read(&p).unwrap();
        assert_eq!(new.len(), (1 << 20) + 3);
        assert!(new.ends_with(b"end"));
    }

    #[test]
    fn output_dir_group_is_all_or_nothing() {
        let d = tempfile::tempdir().unwrap();
        let out = OutputDir::create(&d.path().join("results").join("p1")).unwrap();
        out.write_all(&[("a.csv", b"a1"), ("b.json", b"b1")])
            .unwrap();
        // A folder named like the second file blocks the group: neither file
        // may change.
        fs::create_dir(out.path().join("c.svg")).unwrap();
        let e = out
            .write_all(&[("a.csv", b"a2"), ("c.svg", b"c2")])
            .unwrap_err();
        assert!(e.to_string().contains("c.svg"), "{e}");
        assert_eq!(fs::read(out.path().join("a.csv")).unwrap(), b"a1");
        assert_eq!(names(out.path()), vec!["a.csv", "b.json", "c.svg"]);
        // Bad names are refused before anything is written.
        for bad in ["../x.csv", "sub/x.csv", "", ".."] {
            assert!(out.write_all(&[("a.csv", b"a3"), (bad, b"x")]).is_err());
        }
        assert_eq!(fs::read(out.path().join("a.csv")).unwrap(), b"a1");
        let written = out
            .write_all(&[("a.csv", b"a4"), ("b.json", b"b4")])
            .unwrap();
        assert_eq!(written.len(), 2);
        assert_eq!(fs::read(&written[0]).unwrap(), b"a4");
        assert_eq!(fs::read(&written[1]).unwrap(), b"b4");
        assert_eq!(names(out.path()), vec!["a.csv", "b.json", "c.svg"]);
    }

    #[test]
    fn output_dir_that_cannot_be_created_is_an_io_error() {
        let d = tempfile::tempdir().unwrap();
        let file = d.path().join("plain-file");
        fs::write(&file, b"x").unwrap();
        let e = OutputDir::create(&file.join("sub")).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().contains("cannot create the output folder"),
            "{e}"
        );
        let e = OutputDir::create(&file).unwrap_err();
        assert!(e.to_string().contains("not a folder"), "{e}");
    }
}
