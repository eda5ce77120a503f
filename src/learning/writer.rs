//! The writer thread: persists learned states handed over by the control
//! thread. The control thread only calls [`StateWriter::request`], a
//! non-blocking `try_send` on a bounded channel; it never waits for a disk.
//!
//! Every request carries one axis's whole state, so requests that pile up are
//! coalesced (the latest per axis wins) and one file is written for all of
//! them. A full channel drops the request with a warning: the next lesson
//! carries the whole state again. A failed write is logged (at most once a
//! minute while it keeps failing) and retried every [`RETRY_EVERY`] until it
//! succeeds, and once more when the writer ends (shutdown): lessons learned
//! while the disk was full reach the file as soon as it has room, not only
//! after the next lesson (a daemon stopped before that lost them).

use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::file;
use super::store::{Fingerprint, StateFile};
use crane_core::planner::learn::LearnedState;

/// Requests that may wait for the writer; moves take seconds, so a full
/// queue means the disk has been stuck for a long time.
pub const QUEUE_LEN: usize = 16;
const FAILURE_LOG_EVERY: Duration = Duration::from_secs(60);
/// How often a failed write is tried again while no new request comes.
pub const RETRY_EVERY: Duration = Duration::from_secs(2);

/// One axis's new state, to persist.
#[derive(Debug, Clone, PartialEq)]
pub struct PersistRequest {
    /// Axis index in config order.
    pub axis: usize,
    pub state: LearnedState,
}

/// Why a request was not queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    #[error("the state writer is busy (queue full): this state is not persisted")]
    Full,
    #[error("the state writer has ended")]
    Gone,
}

/// The control thread's handle on the writer.
#[derive(Debug, Clone)]
pub struct StateWriter {
    tx: SyncSender<PersistRequest>,
}

impl StateWriter {
    /// Hand a state over without blocking.
    pub fn request(&self, r: PersistRequest) -> Result<(), RequestError> {
        self.tx.try_send(r).map_err(|e| match e {
            TrySendError::Full(_) => RequestError::Full,
            TrySendError::Disconnected(_) => RequestError::Gone,
        })
    }
}

/// What the writer thread knows about each axis.
pub struct WriterAxis {
    pub name: String,
    pub learned_against: Fingerprint,
    /// The state loaded at start (`None`: not in the file, or discarded).
    pub state: Option<LearnedState>,
}

/// Start the writer for `<dir>/learned.json`. It ends when every
/// [`StateWriter`] is dropped, after writing what was queued.
pub fn spawn(
    dir: PathBuf,
    axes: Vec<WriterAxis>,
) -> std::io::Result<(StateWriter, JoinHandle<WriterSummary>)> {
    let (tx, rx) = sync_channel(QUEUE_LEN);
    let handle = std::thread::Builder::new()
        .name("state-writer".into())
        .spawn(move || run(dir, axes, rx))?;
    Ok((StateWriter { tx }, handle))
}

/// What the writer did (logged at shutdown, checked by tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriterSummary {
    pub writes: u64,
    pub failures: u64,
}

fn run(dir: PathBuf, mut axes: Vec<WriterAxis>, rx: Receiver<PersistRequest>) -> WriterSummary {
    let mut summary = WriterSummary::default();
    let mut last_failure_log: Option<Instant> = None;
    // The last write failed: what is in memory is not in the file yet.
    let mut unsaved = false;
    loop {
        let next = if unsaved {
            match rx.recv_timeout(RETRY_EVERY) {
                Ok(r) => Some(r),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            }
        } else {
            match rx.recv() {
                Ok(r) => Some(r),
                Err(_) => break,
            }
        };
        if let Some(first) = next {
            apply(&mut axes, first);
            while let Ok(more) = rx.try_recv() {
                apply(&mut axes, more);
            }
        }
        unsaved = !write(&dir, &axes, &mut summary, &mut last_failure_log);
    }
    if unsaved {
        // Shutdown: the last chance for what the disk refused.
        write(&dir, &axes, &mut summary, &mut last_failure_log);
    }
    summary
}

/// Write every axis's state to the file; `false` when it failed (counted and
/// logged at most once a [`FAILURE_LOG_EVERY`]).
fn write(
    dir: &std::path::Path,
    axes: &[WriterAxis],
    summary: &mut WriterSummary,
    last_failure_log: &mut Option<Instant>,
) -> bool {
    let file = StateFile::new(axes.iter().filter_map(|a| {
        a.state
            .clone()
            .map(|s| (a.name.clone(), a.learned_against.clone(), s))
    }));
    let result = file
        .render()
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
        .and_then(|text| file::write_atomic(dir, &text));
    match result {
        Ok(()) => {
            if summary.failures > 0 && last_failure_log.is_some() {
                tracing::info!(path = %file::state_path(dir).display(), "learned state written again");
                *last_failure_log = None;
            }
            summary.writes += 1;
            tracing::debug!(path = %file::state_path(dir).display(), "learned state written");
            true
        }
        Err(e) => {
            summary.failures += 1;
            if last_failure_log.is_none_or(|t| t.elapsed() >= FAILURE_LOG_EVERY) {
                tracing::warn!(
                    path = %file::state_path(dir).display(),
                    error = %e,
                    failures = summary.failures,
                    "cannot write the learned state (kept in memory; retried every 2 s and at shutdown)"
                );
                *last_failure_log = Some(Instant::now());
            }
            false
        }
    }
}

fn apply(axes: &mut [WriterAxis], r: PersistRequest) {
    if let Some(a) = axes.get_mut(r.axis) {
        a.state = Some(r.state);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::test_state;
    use crane_core::config::Config;

    fn axes(cfg: &Config) -> Vec<WriterAxis> {
        cfg.axes
            .iter()
            .map(|a| WriterAxis {
                name: a.name.clone(),
                learned_against: Fingerprint::of(&a.planner),
                state: None,
            })
            .collect()
    }

    #[test]
    fn requests_end_up_in_the_file_the_latest_per_axis() {
        let cfg = Config::default();
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = spawn(dir.path().to_path_buf(), axes(&cfg)).unwrap();
        for moves in 1..=5 {
            w.request(PersistRequest {
                axis: 1,
                state: test_state(moves),
            })
            .unwrap();
        }
        // An index the config does not have is ignored, not a panic.
        w.request(PersistRequest {
            axis: 9,
            state: test_state(1),
        })
        .unwrap();
        drop(w);
        let summary = h.join().unwrap();
        assert!(summary.writes >= 1 && summary.failures == 0, "{summary:?}");
        let text = file::read(dir.path()).unwrap().unwrap();
        let f = StateFile::parse(&text).unwrap();
        assert_eq!(f.axes.len(), 1, "only the axis that learned: {text}");
        assert_eq!(f.axes["trolley"].state, test_state(5));
        assert_eq!(
            f.axes["trolley"].learned_against,
            Fingerprint::of(&cfg.axes[1].planner)
        );
    }

    #[test]
    fn a_failing_disk_is_counted_and_the_writer_goes_on() {
        let cfg = Config::default();
        let dir = tempfile::tempdir().unwrap();
        let not_a_dir = dir.path().join("file");
        std::fs::write(&not_a_dir, "x").unwrap();
        let (w, h) = spawn(not_a_dir, axes(&cfg)).unwrap();
        w.request(PersistRequest {
            axis: 0,
            state: test_state(1),
        })
        .unwrap();
        drop(w);
        let summary = h.join().unwrap();
        assert_eq!(summary.writes, 0);
        assert!(summary.failures >= 1);
    }

    /// A disk that refuses a write and later has room again: the state reaches
    /// the file without another lesson, by the writer's own retry.
    /// A writer whose state directory is a file (every write fails), after it
    /// refused one request for `axis`; the directory's room given back.
    fn refused_then_room(
        dir: &tempfile::TempDir,
        axis: usize,
        moves: u16,
    ) -> (StateWriter, JoinHandle<WriterSummary>, PathBuf) {
        let state_dir = dir.path().join("state");
        std::fs::write(&state_dir, "x").unwrap();
        let (w, h) = spawn(state_dir.clone(), axes(&Config::default())).unwrap();
        w.request(PersistRequest {
            axis,
            state: test_state(moves),
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        assert!(file::read(&state_dir).is_err(), "nothing written yet");
        std::fs::remove_file(&state_dir).unwrap();
        (w, h, state_dir)
    }

    #[test]
    fn a_refused_write_is_retried_until_the_disk_takes_it() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h, state_dir) = refused_then_room(&dir, 1, 3);
        let deadline = Instant::now() + RETRY_EVERY * 3;
        let text = loop {
            if let Ok(Some(text)) = file::read(&state_dir) {
                break text;
            }
            assert!(
                Instant::now() < deadline,
                "not retried within {:?}",
                RETRY_EVERY * 3
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        let f = StateFile::parse(&text).unwrap();
        assert_eq!(f.axes["trolley"].state, test_state(3));
        drop(w);
        let summary = h.join().unwrap();
        assert!(summary.failures >= 1 && summary.writes == 1, "{summary:?}");
    }

    /// Stopped while the last write had failed: one more try at shutdown.
    #[test]
    fn a_refused_write_is_tried_once_more_at_shutdown() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h, state_dir) = refused_then_room(&dir, 0, 2);
        drop(w);
        let summary = h.join().unwrap();
        assert_eq!(summary.writes, 1, "{summary:?}");
        let f = StateFile::parse(&file::read(&state_dir).unwrap().unwrap()).unwrap();
        assert_eq!(f.axes["bridge"].state, test_state(2));
    }

    #[test]
    fn a_full_queue_refuses_without_blocking() {
        let (tx, _rx) = sync_channel(1);
        let w = StateWriter { tx };
        let r = PersistRequest {
            axis: 0,
            state: test_state(1),
        };
        assert_eq!(w.request(r.clone()), Ok(()));
        assert_eq!(w.request(r.clone()), Err(RequestError::Full));
        drop(_rx);
        assert_eq!(w.request(r), Err(RequestError::Gone));
    }
}
