//! Output directories of `windload run` and `windload merge`: the lock the writer holds,
//! what a writer that did not finish leaves, and the temporary files of dead writers.
//!
//! A writer holds an advisory `flock` on [`LOCK`] in its directory while it works and
//! removes the file, still holding it, once its outputs are all written. A lock file that
//! nobody holds is therefore the mark of a run or merge that was killed or failed (a full
//! disk): the same command may write there again without `--force`.

use std::fs::File;
use std::path::Path;

use crate::error::{Error, Result};

/// The lock file of an output directory.
pub const LOCK: &str = ".windload-run.lock";

/// The checkpoint of a whole run in its output directory.
pub const CHECKPOINT: &str = ".windload-run.part";

/// The lock of an output directory, held until dropped.
pub struct Lock {
    file: File,
    /// Whether the lock file was there, unheld, when it was taken: left by a writer that
    /// did not finish.
    pub unfinished: bool,
}

impl Lock {
    /// Take the lock of `out` (made if need be), or say that another writer holds it.
    pub fn take(out: &Path) -> Result<Lock> {
        std::fs::create_dir_all(out).map_err(|e| Error::writing(out, e))?;
        let path = out.join(LOCK);
        let busy = || {
            Error::Input(format!(
                "output directory {}: another windload run is writing there (it holds {LOCK}); wait for it to \
                 finish or choose another --out",
                out.display()
            ))
        };
        let unfinished = path.exists();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| Error::writing(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Err(busy()),
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::writing(&path, e)),
        }
        // A writer that finished removed the file under its lock: if it did so after this
        // one opened it, the lock taken is of a file no longer in the directory.
        use std::os::unix::fs::MetadataExt;
        let held = file.metadata().map_err(|e| Error::writing(&path, e))?;
        match std::fs::metadata(&path) {
            Ok(now) if (now.dev(), now.ino()) == (held.dev(), held.ino()) => Ok(Lock { file, unfinished }),
            _ => Err(busy()),
        }
    }

    /// The writer finished: the lock file goes (while still held), so that the directory
    /// holds its outputs alone.
    pub fn release(self, out: &Path) {
        let _ = std::fs::remove_file(out.join(LOCK));
        drop(self.file);
    }
}

/// Refuse an `--out` that is a file: the outputs are a directory's files.
pub fn refuse_a_file(out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(Error::Input(format!(
            "--out {} is a file, not a directory: choose a directory for the output files",
            out.display()
        )));
    }
    Ok(())
}

/// Whether `dir` holds anything but a lock file and temporary files: results that only
/// `--force` replaces (unless the lock says their writer did not finish).
pub fn holds_results(dir: &Path) -> Result<bool> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::writing(dir, e))?;
    for entry in entries {
        let name = entry.map_err(|e| Error::writing(dir, e))?.file_name();
        let name = name.to_string_lossy();
        if name != LOCK && temporary_writer(&name).is_none() {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Whose temporary files [`remove_temporaries`] removes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Writers {
    /// Every one: only under the directory's lock, when no live writer can own them.
    Any,
    /// Those of processes no longer alive on this machine.
    Dead,
}

/// Remove the temporary files ([`super::temporary_path`]) of `writers` in `dir`, left by
/// writers killed between writing and renaming; the number removed. A folder that cannot
/// be listed has none to remove.
pub fn remove_temporaries(dir: &Path, writers: Writers) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .filter_map(|e| e.ok())
        .filter(|e| {
            temporary_writer(&e.file_name().to_string_lossy())
                .is_some_and(|pid| writers == Writers::Any || !is_alive(pid))
        })
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// The process that wrote a temporary file named `.NAME.tmp-PID`.
fn temporary_writer(name: &str) -> Option<u32> {
    let (stem, pid) = name.rsplit_once(".tmp-")?;
    if !stem.starts_with('.') || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether process `pid` is alive on this machine (a process of another user counts).
fn is_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    // SAFETY: signal 0 sends nothing; `kill` only checks that the process exists.
    let sent = unsafe { libc::kill(pid, 0) };
    sent == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_files_name_their_writer() {
        assert_eq!(temporary_writer(".peaks.parquet.tmp-4242"), Some(4242));
        assert_eq!(temporary_writer(".windload-run.part.tmp-1"), Some(1));
        for other in ["peaks.parquet", "peaks.parquet.tmp-12", ".x.tmp-", ".x.tmp-12a", LOCK] {
            assert_eq!(temporary_writer(other), None, "{other}");
        }
    }

    /// A dead process's temporary file goes; a live one's (this process's) stays unless
    /// every writer's files are removed (under a lock); other files always stay.
    #[test]
    fn only_dead_writers_temporary_files_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        // The largest PID Linux gives is below 2^22.
        let dead = dir.path().join(".plan.json.tmp-4194305");
        let live = dir.path().join(format!(".index.csv.tmp-{}", std::process::id()));
        let kept = dir.path().join("index.csv");
        for f in [&dead, &live, &kept] {
            std::fs::write(f, "x").unwrap();
        }
        assert!(is_alive(std::process::id()) && !is_alive(4_194_305));
        assert_eq!(remove_temporaries(dir.path(), Writers::Dead), 1);
        assert!(!dead.exists() && live.exists() && kept.exists());
        assert!(holds_results(dir.path()).unwrap());
        assert_eq!(remove_temporaries(dir.path(), Writers::Any), 1);
        assert!(!live.exists() && kept.exists());
        std::fs::remove_file(&kept).unwrap();
        assert!(!holds_results(dir.path()).unwrap());
    }

    #[test]
    fn a_lock_left_behind_marks_an_unfinished_writer() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let first = Lock::take(&out).unwrap();
        assert!(!first.unfinished);
        assert!(Lock::take(&out).is_err(), "a held lock is refused");
        drop(first);
        let again = Lock::take(&out).unwrap();
        assert!(again.unfinished, "the file of a writer that did not release it");
        again.release(&out);
        assert!(!out.join(LOCK).exists());
        assert!(!Lock::take(&out).unwrap().unfinished);
    }
}
