//! Start-up: read the state file, decide per axis, log, start the writer.
//! Runs on the daemon's main thread before the control thread starts. Never
//! fails: anything wrong with the file is a warning and the axes start from
//! the config.

use std::path::Path;
use std::thread::JoinHandle;

use super::file;
use super::lock::{DirLock, LockError};
use super::store::{AxisRestore, Fingerprint, StateFile};
use super::writer::{self, StateWriter, WriterAxis, WriterSummary};
use crane_core::config::{Config, StateDirSource};
use crane_core::planner::learn::LearnedState;

/// What the control thread gets.
pub struct Learning {
    /// Per axis (config order): the state to restore.
    pub restore: Vec<Option<LearnedState>>,
    /// `None`: learning off, or kept in memory only.
    pub writer: Option<(StateWriter, JoinHandle<WriterSummary>)>,
}

/// Lock the state directory when learning uses one (`None`: learning off or
/// in memory only, nothing to share). Another holder refuses the start; a
/// directory that cannot hold a lock file is a warning (the writer will then
/// fail and say so too): the daemon never refuses to start over its state file.
/// The error is always [`LockError::Held`] (the daemon refuses to start on it).
pub fn lock_state_dir(cfg: &Config) -> Result<Option<DirLock>, LockError> {
    let l = &cfg.learning;
    let Some(dir) = l.state_dir.as_deref().filter(|_| l.enabled) else {
        return Ok(None);
    };
    match DirLock::acquire(dir) {
        Ok(lock) => {
            tracing::debug!(lock = %lock.path().display(), "state directory locked");
            Ok(Some(lock))
        }
        Err(e @ LockError::Held { .. }) => Err(e),
        Err(e) => {
            tracing::warn!(error = %e, "state directory not locked: another daemon on it would not be detected");
            Ok(None)
        }
    }
}

/// Load what was learned before (logging every decision) and start the writer.
pub fn start(cfg: &Config) -> Learning {
    let none = || Learning {
        restore: vec![None; cfg.axes.len()],
        writer: None,
    };
    let l = &cfg.learning;
    if !l.enabled {
        tracing::info!("learning disabled (learning.enabled = false): the configured values only");
        if let Some(d) = &l.state_dir {
            tracing::info!(state_dir = %d.display(), "learning disabled: the state directory is neither read nor written");
        }
        return none();
    }
    let Some(dir) = l.state_dir.as_deref() else {
        tracing::info!(
            "learning on; what is learned is kept in memory only and lost at a restart \
             (set learning.state_dir or --state-dir, or run under systemd with StateDirectory=)"
        );
        return none();
    };
    let source = match l.state_dir_source {
        StateDirSource::Config => "learning.state_dir",
        StateDirSource::StateDirectoryEnv => "$STATE_DIRECTORY",
        StateDirSource::CommandLine => "--state-dir",
        StateDirSource::None => "?",
    };
    let path = file::state_path(dir);
    tracing::info!(path = %path.display(), from = source, "learning on; learned state kept in {}", path.display());

    let loaded = load(dir, cfg);
    let writer_axes = cfg
        .axes
        .iter()
        .zip(&loaded)
        .map(|(a, s)| WriterAxis {
            name: a.name.clone(),
            learned_against: Fingerprint::of(&a.planner),
            state: s.clone(),
        })
        .collect();
    let writer = match writer::spawn(dir.to_path_buf(), writer_axes) {
        Ok(w) => Some(w),
        Err(e) => {
            tracing::warn!(error = %e, "cannot start the state writer: learned state kept in memory only");
            None
        }
    };
    Learning {
        restore: loaded,
        writer,
    }
}

/// Per axis: the state to restore, with a log line for every decision.
fn load(dir: &Path, cfg: &Config) -> Vec<Option<LearnedState>> {
    let path = file::state_path(dir);
    let none = vec![None; cfg.axes.len()];
    let text = match file::read(dir) {
        Ok(Some(t)) => t,
        Ok(None) => {
            tracing::info!(path = %path.display(), "no learned state yet: starting from the config");
            return none;
        }
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
            reject(dir, &format!("not a state file ({e})"));
            return none;
        }
        Err(e) => {
            tracing::warn!(path = %path.display(), error = %e, "cannot read the learned state: starting from the config");
            return none;
        }
    };
    let file = match StateFile::parse(&text) {
        Ok(f) => f,
        Err(e) => {
            reject(dir, &e.to_string());
            return none;
        }
    };
    for name in file.unknown_axes(&cfg.axes) {
        tracing::warn!(
            axis = name,
            "the learned state has an axis the config does not: dropped at the next write"
        );
    }
    cfg.axes
        .iter()
        .zip(file.decide(&cfg.axes))
        .map(|(a, d)| match d {
            AxisRestore::Restore(s) => {
                let entry = file.axes.get(&a.name);
                if let Some(v) = entry.and_then(|e| e.braking_dropped_from_version) {
                    tracing::warn!(
                        axis = a.name.as_str(),
                        from_version = v,
                        "learned braking model discarded: it was written in format version {v}, \
                         whose braking model has no ramp term; braking starts from the configured \
                         table (delay, speed ratio and moves are kept)"
                    );
                }
                tracing::info!(
                    axis = a.name.as_str(),
                    delay_s = s.delay_s,
                    speed_ratio = s.speed_ratio,
                    braking_learned = s.braking.is_some(),
                    moves = s.moves,
                    "learned state loaded"
                );
                Some(s)
            }
            AxisRestore::Missing => {
                tracing::info!(axis = a.name.as_str(), "nothing learned yet: starting from the config");
                None
            }
            AxisRestore::Discard { changed } => {
                tracing::warn!(
                    axis = a.name.as_str(),
                    changed = changed.join(", "),
                    "learned state discarded: it was learned against other configured values; starting from the config"
                );
                None
            }
        })
        .collect()
}

/// A file that cannot be used: warn, keep it aside for diagnosis.
fn reject(dir: &Path, why: &str) {
    let path = file::state_path(dir);
    match file::set_aside(dir) {
        Ok(kept) => tracing::warn!(
            path = %path.display(),
            problem = why,
            kept_as = %kept.display(),
            "learned state unusable: starting from the config"
        ),
        Err(e) => tracing::warn!(
            path = %path.display(),
            problem = why,
            error = %e,
            "learned state unusable (and could not be set aside): starting from the config"
        ),
    }
}
