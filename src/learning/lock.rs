//! One state directory, one daemon: an exclusive lock on `<dir>/daemon.lock`.
//!
//! Two daemons on one directory would both write `learned.json`, each with its
//! own crane's lessons, and each would restore the other's at its next start.
//! The lock is an OS file lock (`flock(LOCK_EX | LOCK_NB)`, through rustix): the
//! kernel releases it when the holder's process ends, however it ends (kill -9,
//! power loss), so a stale lock file never blocks a restart. The holder writes
//! its PID into the file so the refusal can name it; the file itself is left
//! in place (removing it would race with a new holder).
//!
//! `crane-planner learned reset` takes the same lock for the time it edits the
//! file, so it cannot change the state under a running daemon.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use rustix::fs::{flock, FlockOperation};
use rustix::io::Errno;

/// The lock file's name inside the state directory.
pub const LOCK_FILE: &str = "daemon.lock";

/// `<dir>/daemon.lock`.
pub fn lock_path(dir: &Path) -> PathBuf {
    dir.join(LOCK_FILE)
}

/// Why the directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error(
        "state directory {} is in use by another crane-planner ({}; lock {}): \
         two daemons must not share one learned state — give each its own \
         learning.state_dir / --state-dir",
        dir.display(),
        holder_text(*holder_pid),
        lock_path(dir).display()
    )]
    Held {
        dir: PathBuf,
        /// The PID the holder wrote, if it could be read.
        holder_pid: Option<u32>,
    },
    /// The lock file cannot be created or locked (permissions, no such filesystem …).
    #[error("cannot lock state directory {}: {source}", dir.display())]
    Io { dir: PathBuf, source: io::Error },
}

fn holder_text(pid: Option<u32>) -> String {
    match pid {
        Some(p) => format!("PID {p}"),
        None => "PID unknown".to_string(),
    }
}

/// Held while the value lives; the OS releases it when the process ends.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
    path: PathBuf,
}

impl DirLock {
    /// Lock `dir` (created if missing) for this process and write our PID.
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        let io_err = |source| LockError::Io {
            dir: dir.to_path_buf(),
            source,
        };
        fs::create_dir_all(dir).map_err(io_err)?;
        let path = lock_path(dir);
        // Not truncated on open: the holder's PID must stay readable to us.
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err)?;
        match flock(&file, FlockOperation::NonBlockingLockExclusive) {
            Ok(()) => {}
            Err(Errno::WOULDBLOCK) => {
                return Err(LockError::Held {
                    dir: dir.to_path_buf(),
                    holder_pid: read_pid(&mut file),
                })
            }
            Err(e) => return Err(io_err(e.into())),
        }
        let pid = std::process::id();
        file.set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)))
            .and_then(|_| writeln!(file, "{pid}"))
            .and_then(|()| file.sync_all())
            .map_err(io_err)?;
        Ok(DirLock { _file: file, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The PID in a lock file another process holds (`None`: empty or not a number,
/// e.g. the holder has not written it yet).
fn read_pid(file: &mut File) -> Option<u32> {
    let mut s = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.take(64).read_to_string(&mut s).ok()?;
    s.trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_directory_is_refused_naming_it_and_the_pid() {
        let dir = tempfile::tempdir().unwrap();
        let first = DirLock::acquire(dir.path()).unwrap();
        let pid = std::process::id();
        assert_eq!(
            fs::read_to_string(first.path()).unwrap().trim(),
            pid.to_string()
        );
        // Another open file description of the same file: flock refuses it
        // even within one process.
        let e = DirLock::acquire(dir.path()).unwrap_err();
        assert!(
            matches!(&e, LockError::Held { holder_pid: Some(p), .. } if *p == pid),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains(&dir.path().display().to_string()), "{msg}");
        assert!(msg.contains(&format!("PID {pid}")), "{msg}");
        drop(first);
        // Released: the next holder gets it, the old PID file content is no obstacle.
        let again = DirLock::acquire(dir.path()).unwrap();
        assert_eq!(
            fs::read_to_string(again.path()).unwrap().trim(),
            pid.to_string()
        );
    }

    #[test]
    fn a_missing_directory_is_created_and_a_file_in_the_way_is_an_io_error() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("a/b");
        let _l = DirLock::acquire(&sub).unwrap();
        assert!(lock_path(&sub).exists());
        let f = dir.path().join("file");
        fs::write(&f, "x").unwrap();
        assert!(matches!(DirLock::acquire(&f), Err(LockError::Io { .. })));
    }
}
