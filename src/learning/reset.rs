//! `crane-planner learned reset`: forget what was learned, with no daemon running.
//!
//! Takes the state directory's lock (`super::lock`) for the time it edits the
//! file: while a daemon holds it the reset is refused (that daemon has the
//! state in memory and would write it back after its next lesson; command 4
//! forgets in the running daemon instead). Every axis: the file is removed.
//! One axis: its entry is removed and the file written atomically again.

use std::path::{Path, PathBuf};

use super::file;
use super::lock::{DirLock, LockError};
use super::store::StateFile;

/// What the reset did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reset {
    /// The whole file was removed.
    Removed(PathBuf),
    /// This axis's entry was removed from the file.
    AxisRemoved(String),
    /// There was nothing to forget (no file, or no entry for the axis).
    NothingLearned,
}

#[derive(Debug, thiserror::Error)]
pub enum ResetError {
    #[error(
        "refused: a running crane-planner holds {} ({}); it keeps what it learned in memory \
         and would write it back. Send command 4 to the axis instead (at standstill), \
         or stop the daemon first",
        dir.display(),
        holder_pid.map_or_else(|| "PID unknown".to_string(), |p| format!("PID {p}"))
    )]
    DaemonRunning {
        dir: PathBuf,
        holder_pid: Option<u32>,
    },
    #[error(transparent)]
    Lock(LockError),
    #[error(
        "{} is not a usable state file ({why}): reset without --axis removes it",
        path.display()
    )]
    Unusable { path: PathBuf, why: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Forget every axis (`axis = None`) or one.
pub fn reset(dir: &Path, axis: Option<&str>) -> Result<Reset, ResetError> {
    let path = file::state_path(dir);
    if !dir.exists() {
        return Ok(Reset::NothingLearned);
    }
    let _lock = DirLock::acquire(dir).map_err(|e| match e {
        LockError::Held { dir, holder_pid } => ResetError::DaemonRunning { dir, holder_pid },
        e => ResetError::Lock(e),
    })?;
    let io = |source| ResetError::Io {
        path: path.clone(),
        source,
    };
    let Some(name) = axis else {
        return match std::fs::remove_file(&path) {
            Ok(()) => {
                file::sync_dir(dir).map_err(io)?;
                Ok(Reset::Removed(path))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Reset::NothingLearned),
            Err(e) => Err(io(e)),
        };
    };
    let text = match file::read(dir) {
        Ok(Some(t)) => t,
        Ok(None) => return Ok(Reset::NothingLearned),
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
            return Err(ResetError::Unusable {
                path,
                why: e.to_string(),
            })
        }
        Err(e) => return Err(io(e)),
    };
    let mut state = StateFile::parse(&text).map_err(|e| ResetError::Unusable {
        path: path.clone(),
        why: e.to_string(),
    })?;
    if state.axes.remove(name).is_none() {
        return Ok(Reset::NothingLearned);
    }
    let text = state.render().map_err(|e| ResetError::Unusable {
        path: path.clone(),
        why: e.to_string(),
    })?;
    file::write_atomic(dir, &text).map_err(io)?;
    Ok(Reset::AxisRemoved(name.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::store::Fingerprint;
    use crate::learning::test_state;
    use crane_core::config::Config;

    fn write_both(dir: &Path) {
        let cfg = Config::default();
        let f = StateFile::new(
            cfg.axes
                .iter()
                .map(|a| (a.name.clone(), Fingerprint::of(&a.planner), test_state(2))),
        );
        file::write_atomic(dir, &f.render().unwrap()).unwrap();
    }

    #[test]
    fn one_axis_then_all_then_nothing() {
        let dir = tempfile::tempdir().unwrap();
        write_both(dir.path());
        assert_eq!(
            reset(dir.path(), Some("trolley")).unwrap(),
            Reset::AxisRemoved("trolley".into())
        );
        let left = StateFile::parse(&file::read(dir.path()).unwrap().unwrap()).unwrap();
        assert_eq!(left.axes.keys().collect::<Vec<_>>(), vec!["bridge"]);
        assert_eq!(
            reset(dir.path(), Some("trolley")).unwrap(),
            Reset::NothingLearned
        );
        assert_eq!(
            reset(dir.path(), None).unwrap(),
            Reset::Removed(file::state_path(dir.path()))
        );
        assert_eq!(file::read(dir.path()).unwrap(), None);
        assert_eq!(reset(dir.path(), None).unwrap(), Reset::NothingLearned);
        let gone = dir.path().join("never");
        assert_eq!(reset(&gone, None).unwrap(), Reset::NothingLearned);
        assert!(!gone.exists(), "reset must not create a directory");
    }

    #[test]
    fn refused_while_locked_and_the_file_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        write_both(dir.path());
        let held = DirLock::acquire(dir.path()).unwrap();
        let e = reset(dir.path(), None).unwrap_err();
        assert!(matches!(e, ResetError::DaemonRunning { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains("command 4"), "{msg}");
        assert!(
            msg.contains(&format!("PID {}", std::process::id())),
            "{msg}"
        );
        assert!(file::read(dir.path()).unwrap().is_some());
        drop(held);
        assert!(matches!(reset(dir.path(), None), Ok(Reset::Removed(_))));
    }

    #[test]
    fn one_axis_of_an_unusable_file_is_refused_all_removes_it() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(file::state_path(dir.path()), "{ not json").unwrap();
        let e = reset(dir.path(), Some("trolley")).unwrap_err();
        assert!(e.to_string().contains("without --axis"), "{e}");
        assert!(matches!(reset(dir.path(), None), Ok(Reset::Removed(_))));
    }
}
