//! Whole-or-nothing file output (interface.md "Exit codes": output files are
//! written whole or not at all; an error never leaves a half-written results
//! folder and never clobbers a previous good result).
//!
//! A single file is first written under a temporary name in the target's own
//! folder (so the final `rename` stays on one file system and is atomic),
//! flushed to disk with `fsync`, and only then renamed over the target.
//!
//! An output folder's set of files ([`OutputDir::write_all`]) is replaced as
//! one group: the whole set is written into a fresh sibling folder
//! `.<name>.tmp-<pid>-<n>` and exchanged with the target in one
//! `renameat2(RENAME_EXCHANGE)`; the old set, now under the temporary name,
//! is then removed. A reader holding the folder open sees one run's set or
//! the next one's, never a mix. Where the folder holds anything that is not
//! part of the set being written (a user's file, a subfolder, files of
//! another command), or is `.`, a symbolic link, or on a file system without
//! the exchange, the set is still rendered and fsynced first and then
//! renamed in file by file, so nothing else in the folder is touched. That
//! commit is a transaction ([`OutputDir::write_all`]): the previous files
//! are kept as backups and listed in a journal first, a failed rename puts
//! them back, and a run killed half-way is rolled back by the next run into
//! the folder, so the folder never keeps a mix of two runs' files (a reader
//! may see one while the renames run).

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::os::unix::fs::MetadataExt;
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

/// The journal of a file-by-file commit in an output folder (see
/// [`OutputDir::commit_by_file`]): one line `target<TAB>backup` (or `-`)
/// per file of the set.
const JOURNAL: &str = ".boomplan-commit.tmp-journal";

/// Whether a file name is one of ours left behind by a killed run
/// (`.<name>.tmp-<pid>-<n>`, backups `.<name>.tmp-<pid>-<n>.old`, the
/// [`JOURNAL`]).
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
/// run writing the same folder at the same time is refused. When the set is
/// swapped in, the lock moves with it: the new folder is locked before the
/// exchange and the old one is unlocked only after its removal.
#[derive(Debug, Clone)]
pub struct OutputDir {
    dir: PathBuf,
    lock: Arc<Mutex<File>>,
}

/// Open and lock the folder now at `dir`. The folder may be swapped between
/// the open and the lock (the lock then sits on the old, outgoing folder),
/// so the locked handle is checked to still be the folder at `dir`.
fn lock_dir(dir: &Path) -> Result<File> {
    for _ in 0..16 {
        let f = File::open(dir).map_err(|e| Error::io(dir, e))?;
        match f.try_lock() {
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
        let held = f.metadata().map_err(|e| Error::io(dir, e))?;
        let now = fs::metadata(dir).map_err(|e| Error::io(dir, e))?;
        if (held.dev(), held.ino()) == (now.dev(), now.ino()) {
            return Ok(f);
        }
    }
    Err(Error::io(
        dir,
        "another boomplan run keeps replacing this output folder; choose another --out",
    ))
}

/// Undo renames over `targets`: each backup is renamed back over its
/// target, a target without one (it did not exist) is removed.
fn roll_back(targets: &[PathBuf], backups: &[Option<PathBuf>]) {
    for (t, b) in targets.iter().zip(backups) {
        match b {
            Some(b) => {
                let _ = fs::rename(b, t);
            }
            None => {
                let _ = fs::remove_file(t);
            }
        }
    }
}

/// Whether `entry` (a name in the folder beside an output folder named
/// `name`) is a sibling temporary folder `.<name>.tmp-<pid>-<n>`.
fn is_sibling_temp(entry: &str, name: &str) -> bool {
    entry
        .strip_prefix('.')
        .and_then(|r| r.strip_prefix(name))
        .and_then(|r| r.strip_prefix(".tmp-"))
        .is_some_and(|r| !r.is_empty() && r.bytes().all(|b| b.is_ascii_digit() || b == b'-'))
}

/// Remove a set folder: its plain files and links, then the folder itself
/// (left in place if it holds anything else). Links are removed, never
/// followed.
fn remove_set(dir: &Path) {
    if let Ok(rd) = fs::read_dir(dir) {
        for e in rd.flatten() {
            if e.file_type().is_ok_and(|t| !t.is_dir()) {
                let _ = fs::remove_file(e.path());
            }
        }
    }
    let _ = fs::remove_dir(dir);
}

/// The folder holding `dir` and `dir`'s own name, when `dir` can be swapped
/// as a whole: its last component is a plain name and it is a real folder,
/// not a link to one.
fn swap_place(dir: &Path) -> Option<(&Path, &std::ffi::OsStr)> {
    let Some(std::path::Component::Normal(name)) = dir.components().next_back() else {
        return None;
    };
    let meta = fs::symlink_metadata(dir).ok()?;
    meta.is_dir().then_some((parent_of(dir), name))
}

/// Check that files can be created in `dir`, leaving nothing behind even
/// when the run is killed at that moment: an unnamed `O_TMPFILE` file in
/// `dir` (gone when closed), or on a file system without `O_TMPFILE` a
/// named probe `.write-probe.tmp-<pid>-<n>` created and removed (a killed
/// run's probe is a leftover the next run removes).
fn probe_writable(dir: &Path) -> Result<()> {
    use rustix::fs::{Mode, OFlags};
    let cannot = |e: &dyn std::fmt::Display| {
        Error::io(dir, format!("cannot write in the output folder: {e}"))
    };
    match rustix::fs::open(
        dir,
        OFlags::WRONLY | OFlags::TMPFILE | OFlags::CLOEXEC,
        Mode::from_raw_mode(0o600),
    ) {
        Ok(_) => return Ok(()),
        // no O_TMPFILE on this file system (or kernel): the named probe
        Err(e)
            if e == rustix::io::Errno::OPNOTSUPP
                || e == rustix::io::Errno::ISDIR
                || e == rustix::io::Errno::INVAL => {}
        Err(e) => return Err(cannot(&std::io::Error::from(e))),
    }
    let probe = temp_path(&dir.join("write-probe"))?;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| cannot(&e))?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

impl OutputDir {
    /// Create the folder `dir` (and its parents) if needed, check that files
    /// can be written in it, lock it, and remove what a killed run left
    /// behind: temporary files in it and sibling temporary folders beside it.
    pub fn create(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::io(dir, "the output path is not a folder"));
        }
        fs::create_dir_all(dir)
            .map_err(|e| Error::io(dir, format!("cannot create the output folder: {e}")))?;
        probe_writable(dir)?;
        let lock = lock_dir(dir)?;
        // Under the lock no other run is writing here: an unfinished commit
        // is rolled back, then temporary files (and backups) and sibling
        // temporary folders are leftovers of a killed run.
        Self::recover(dir);
        if let Ok(rd) = fs::read_dir(dir) {
            for e in rd.flatten() {
                if e.file_type().is_ok_and(|t| t.is_file())
                    && is_leftover(&e.file_name().to_string_lossy())
                {
                    let _ = fs::remove_file(e.path());
                }
            }
        }
        if let Some((parent, name)) = swap_place(dir)
            && let Ok(rd) = fs::read_dir(parent)
        {
            let name = name.to_string_lossy();
            for e in rd.flatten() {
                if e.file_type().is_ok_and(|t| t.is_dir())
                    && is_sibling_temp(&e.file_name().to_string_lossy(), &name)
                {
                    remove_set(&e.path());
                }
            }
        }
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            lock: Arc::new(Mutex::new(lock)),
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

    /// Write several files as a group. When the folder holds nothing but
    /// files of this group (a previous run of the same command), the whole
    /// set is written and fsynced in a sibling folder which is exchanged
    /// with this one in one rename; the old set is then removed. Otherwise
    /// (see the module notes) all files are written to temporary names and
    /// fsynced first and only then renamed into place one by one. On an
    /// error before the exchange or the renames, no target is touched and
    /// the temporary files are removed. Returns the written paths, in order.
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
        if self.only_holds(files) && self.swap_in(files)? {
            return Ok(targets);
        }
        // The temporary files are written and fsynced concurrently (see
        // `swap_in`); the renames start only when all of them are on disk.
        let written: Vec<Result<PathBuf>> = std::thread::scope(|sc| {
            let jobs: Vec<_> = files
                .iter()
                .zip(&targets)
                .map(|((_, bytes), target)| {
                    sc.spawn(move || write_temp(target, |w| w.write_all(bytes)))
                })
                .collect();
            jobs.into_iter()
                .zip(&targets)
                .map(|(j, target)| {
                    j.join()
                        .unwrap_or_else(|_| Err(Error::io(target, "a writer panicked")))
                })
                .collect()
        });
        if let Some(k) = written.iter().position(Result::is_err) {
            let mut written = written;
            for t in written.iter().flatten() {
                let _ = fs::remove_file(t);
            }
            return Err(written.swap_remove(k).expect_err("an error at k"));
        }
        let temps: Vec<PathBuf> = written.into_iter().flatten().collect();
        self.commit_by_file(&temps, &targets)?;
        Ok(targets)
    }

    /// Rename the fsynced temporary files `temps` over `targets` one by one,
    /// as one transaction: every existing target is first kept as a backup
    /// (a hard link, or a copy where links are not available) and the
    /// journal [`JOURNAL`] lists each target with its backup (or none).
    /// A failed rename rolls back the renames made so far (the backups are
    /// renamed back, targets that did not exist are removed), so the old set
    /// stays whole; a run killed before the journal is removed is rolled
    /// back the same way by the next [`OutputDir::create`]. Once every file
    /// is in place the journal is removed (the commit point) and then the
    /// backups. A reader may see a mix while the renames run (no exchange
    /// here); no mix is ever left behind.
    fn commit_by_file(&self, temps: &[PathBuf], targets: &[PathBuf]) -> Result<()> {
        let cleanup = |backups: &[Option<PathBuf>]| {
            for t in temps {
                let _ = fs::remove_file(t);
            }
            for b in backups.iter().flatten() {
                let _ = fs::remove_file(b);
            }
        };
        let mut backups: Vec<Option<PathBuf>> = Vec::with_capacity(targets.len());
        for target in targets {
            if fs::symlink_metadata(target).is_err() {
                backups.push(None);
                continue;
            }
            let made = temp_path(target).and_then(|mut b| {
                b.as_mut_os_string().push(".old");
                fs::hard_link(target, &b)
                    .or_else(|_| fs::copy(target, &b).map(|_| ()))
                    .map(|()| b)
                    .map_err(|e| Error::io(target, format!("cannot keep the previous file: {e}")))
            });
            match made {
                Ok(b) => backups.push(Some(b)),
                Err(e) => {
                    cleanup(&backups);
                    return Err(e);
                }
            }
        }
        let mut journal = String::new();
        for (t, b) in targets.iter().zip(&backups) {
            let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
            journal += &format!(
                "{}\t{}\n",
                name(t).unwrap_or_default(),
                b.as_deref().and_then(name).unwrap_or_else(|| "-".into())
            );
        }
        let journal_path = self.dir.join(JOURNAL);
        if let Err(e) = atomic_write(&journal_path, journal.as_bytes()) {
            cleanup(&backups);
            return Err(e);
        }
        for (k, (tmp, target)) in temps.iter().zip(targets).enumerate() {
            #[cfg(test)]
            match test_hook::at(k) {
                Some(test_hook::Fault::Fail) => {
                    let e = std::io::Error::other("simulated rename failure");
                    roll_back(&targets[..k], &backups[..k]);
                    let _ = fs::remove_file(&journal_path);
                    cleanup(&backups);
                    sync_dir(&self.dir);
                    return Err(Error::io(target, e));
                }
                Some(test_hook::Fault::Kill) => {
                    return Err(Error::io(target, "simulated kill"));
                }
                None => {}
            }
            if let Err(e) = fs::rename(tmp, target) {
                roll_back(&targets[..k], &backups[..k]);
                let _ = fs::remove_file(&journal_path);
                cleanup(&backups);
                sync_dir(&self.dir);
                return Err(Error::io(
                    target,
                    format!("{e}; the previous files were put back"),
                ));
            }
        }
        sync_dir(&self.dir);
        let _ = fs::remove_file(&journal_path);
        sync_dir(&self.dir);
        cleanup(&backups);
        Ok(())
    }

    /// Roll back a file-by-file commit a killed run left unfinished (its
    /// journal is still there); see [`OutputDir::commit_by_file`].
    fn recover(dir: &Path) {
        let journal = dir.join(JOURNAL);
        let Ok(text) = fs::read_to_string(&journal) else {
            return;
        };
        let mut targets = Vec::new();
        let mut backups = Vec::new();
        for line in text.lines() {
            let Some((t, b)) = line.split_once('\t') else {
                continue;
            };
            // Only plain names of this folder (the journal is ours, but a
            // damaged one must not reach outside it).
            let plain = |n: &str| {
                let p = Path::new(n);
                p.components().count() == 1
                    && matches!(p.components().next(), Some(std::path::Component::Normal(_)))
            };
            if !plain(t) || (b != "-" && !plain(b)) {
                continue;
            }
            let backup = (b != "-").then(|| dir.join(b));
            if let Some(bp) = &backup
                && fs::symlink_metadata(bp).is_err()
            {
                // Already renamed back or never made: leave the target.
                continue;
            }
            targets.push(dir.join(t));
            backups.push(backup);
        }
        roll_back(&targets, &backups);
        sync_dir(dir);
        let _ = fs::remove_file(&journal);
        sync_dir(dir);
    }

    /// Whether every entry of the folder is a plain file named in `files`
    /// (so swapping the folder loses nothing but the files being replaced).
    fn only_holds(&self, files: &[(&str, &[u8])]) -> bool {
        let Ok(rd) = fs::read_dir(&self.dir) else {
            return false;
        };
        rd.into_iter().all(|e| {
            e.is_ok_and(|e| {
                e.file_type().is_ok_and(|t| t.is_file())
                    && files.iter().any(|(n, _)| e.file_name() == *n)
            })
        })
    }

    /// Write the set into a fresh sibling folder and exchange it with this
    /// one. `Ok(false)`: the folder cannot be swapped here (not a plain
    /// folder name, or the file system refuses the exchange), nothing was
    /// changed; the caller renames file by file.
    fn swap_in(&self, files: &[(&str, &[u8])]) -> Result<bool> {
        let Some((parent, name)) = swap_place(&self.dir) else {
            return Ok(false);
        };
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(
            ".tmp-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let tmp = parent.join(tmp_name);
        fs::create_dir(&tmp)
            .map_err(|e| Error::io(&tmp, format!("cannot create a temporary folder: {e}")))?;
        let filled = (|| -> Result<File> {
            if let Ok(m) = fs::metadata(&self.dir) {
                let _ = fs::set_permissions(&tmp, m.permissions());
            }
            // Locked before it becomes the output folder, so the lock never
            // lapses across the exchange.
            let lock = File::open(&tmp).map_err(|e| Error::io(&tmp, e))?;
            lock.try_lock()
                .map_err(|e| Error::io(&tmp, format!("cannot lock a temporary folder: {e}")))?;
            // The files are created in order, then written and fsynced
            // concurrently beside the folder's own fsync: the device gets
            // all the flushes at once instead of one after the other. The
            // exchange below waits for every one of them.
            let mut handles = Vec::with_capacity(files.len());
            for (n, _) in files {
                let p = tmp.join(n);
                let f = OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(&p)
                    .map_err(|e| Error::io(&p, e))?;
                handles.push(f);
            }
            std::thread::scope(|sc| {
                let jobs: Vec<_> = handles
                    .into_iter()
                    .zip(files)
                    .map(|(mut f, (n, bytes))| {
                        sc.spawn(move || {
                            f.write_all(bytes)
                                .and_then(|()| f.sync_all())
                                .map_err(|e| Error::io(self.dir.join(n), e))
                        })
                    })
                    .collect();
                sync_dir(&tmp);
                jobs.into_iter()
                    .map(|j| {
                        j.join()
                            .unwrap_or_else(|_| Err(Error::io(&tmp, "a writer panicked")))
                    })
                    .collect::<Result<Vec<()>>>()
            })?;
            Ok(lock)
        })();
        let new_lock = match filled {
            Ok(l) => l,
            Err(e) => {
                remove_set(&tmp);
                return Err(e);
            }
        };
        if rustix::fs::renameat_with(
            rustix::fs::CWD,
            &tmp,
            rustix::fs::CWD,
            &self.dir,
            rustix::fs::RenameFlags::EXCHANGE,
        )
        .is_err()
        {
            remove_set(&tmp);
            return Ok(false);
        }
        // `tmp` now holds the old set, still locked by the old handle. It is
        // removed only after the exchange is on disk: removed while the
        // exchange was still being flushed, a crash could leave the output
        // folder's name on the old, emptied set on a file system that does
        // not keep the two in order.
        let old_lock = std::mem::replace(
            &mut *self.lock.lock().unwrap_or_else(|e| e.into_inner()),
            new_lock,
        );
        sync_dir(parent);
        remove_set(&tmp);
        drop(old_lock);
        Ok(true)
    }
}

/// Faults injected into the file-by-file commit by the tests.
#[cfg(test)]
mod test_hook {
    use std::cell::Cell;

    #[derive(Debug, Clone, Copy)]
    pub enum Fault {
        /// The rename fails (as on a full or read-only file system).
        Fail,
        /// The run stops here, leaving everything as a kill would.
        Kill,
    }

    thread_local! {
        static AT: Cell<Option<(usize, Fault)>> = const { Cell::new(None) };
    }

    /// Inject `fault` before the rename of file `k` of the next commit.
    pub fn set(k: usize, fault: Fault) {
        AT.with(|a| a.set(Some((k, fault))));
    }

    pub fn at(k: usize) -> Option<Fault> {
        AT.with(|a| match a.get() {
            Some((j, f)) if j == k => {
                a.set(None);
                Some(f)
            }
            _ => None,
        })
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

    /// A folder that forces the file-by-file commit (it holds a user's
    /// file), with a previous set `a.csv = a1`, `b.json = b1`.
    fn shared_folder(root: &Path) -> PathBuf {
        let dir = root.join("out");
        fs::create_dir(&dir).unwrap();
        fs::write(dir.join("notes.txt"), b"mine").unwrap();
        let out = OutputDir::create(&dir).unwrap();
        out.write_all(&[("a.csv", b"a1"), ("b.json", b"b1")])
            .unwrap();
        dir
    }

    fn content(dir: &Path, name: &str) -> Option<Vec<u8>> {
        fs::read(dir.join(name)).ok()
    }

    #[test]
    fn file_by_file_commit_rolls_back_a_failed_rename() {
        let d = tempfile::tempdir().unwrap();
        let dir = shared_folder(d.path());
        let out = OutputDir::create(&dir).unwrap();
        // The third rename fails: the two before it are undone, the new
        // file `c.svg` (no previous one) is removed again.
        test_hook::set(2, test_hook::Fault::Fail);
        let e = out
            .write_all(&[("c.svg", b"c2"), ("a.csv", b"a2"), ("b.json", b"b2")])
            .unwrap_err();
        assert!(e.to_string().contains("simulated rename failure"), "{e}");
        assert_eq!(e.exit_code(), 2);
        assert_eq!(content(&dir, "a.csv").unwrap(), b"a1");
        assert_eq!(content(&dir, "b.json").unwrap(), b"b1");
        assert_eq!(content(&dir, "notes.txt").unwrap(), b"mine");
        assert_eq!(names(&dir), vec!["a.csv", "b.json", "notes.txt"]);
        // And the next commit goes through whole.
        out.write_all(&[("c.svg", b"c3"), ("a.csv", b"a3"), ("b.json", b"b3")])
            .unwrap();
        assert_eq!(content(&dir, "c.svg").unwrap(), b"c3");
        assert_eq!(content(&dir, "a.csv").unwrap(), b"a3");
        assert_eq!(content(&dir, "b.json").unwrap(), b"b3");
        assert_eq!(names(&dir), vec!["a.csv", "b.json", "c.svg", "notes.txt"]);
    }

    #[test]
    fn file_by_file_commit_killed_half_way_is_rolled_back_by_the_next_run() {
        let d = tempfile::tempdir().unwrap();
        let dir = shared_folder(d.path());
        {
            let out = OutputDir::create(&dir).unwrap();
            // Killed after `c.svg` and `a.csv` are in place, before `b.json`.
            test_hook::set(2, test_hook::Fault::Kill);
            out.write_all(&[("c.svg", b"c2"), ("a.csv", b"a2"), ("b.json", b"b2")])
                .unwrap_err();
            // What the killed run leaves: a mix, the journal, the backups.
            assert_eq!(content(&dir, "a.csv").unwrap(), b"a2");
            assert_eq!(content(&dir, "b.json").unwrap(), b"b1");
            assert!(dir.join(JOURNAL).is_file());
        }
        // The next run into the folder puts the previous set back whole and
        // removes what the killed run left.
        let _out = OutputDir::create(&dir).unwrap();
        assert_eq!(content(&dir, "a.csv").unwrap(), b"a1");
        assert_eq!(content(&dir, "b.json").unwrap(), b"b1");
        assert_eq!(content(&dir, "c.svg"), None);
        assert_eq!(names(&dir), vec!["a.csv", "b.json", "notes.txt"]);
    }

    #[test]
    fn file_by_file_commit_leaves_no_journal_or_backup() {
        let d = tempfile::tempdir().unwrap();
        let dir = shared_folder(d.path());
        let out = OutputDir::create(&dir).unwrap();
        out.write_all(&[("a.csv", b"a2"), ("b.json", b"b2")])
            .unwrap();
        drop(out);
        // A later run finds nothing to roll back: the new set stays.
        let _out = OutputDir::create(&dir).unwrap();
        assert_eq!(content(&dir, "a.csv").unwrap(), b"a2");
        assert_eq!(content(&dir, "b.json").unwrap(), b"b2");
        assert_eq!(names(&dir), vec!["a.csv", "b.json", "notes.txt"]);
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
