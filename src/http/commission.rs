//! Guided commissioning in the shell: the console's view of each axis's run
//! (`GET /api/commission/<axis>` JSON, `GET /api/commission/<axis>.toml` the
//! snippet, a `commission` entry in `/api/status` while one is known) and the
//! snippet file `<learning.state_dir>/commission-<axis>.toml`.
//!
//! The control thread never waits here: [`Feed::observe`] copies an axis's status
//! only when its generation changed (a few dozen times per run) and with
//! `try_lock` (a busy reader makes it retry the next cycle); the file is written
//! by a short-lived thread, once per completed run.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError, TryLockError};

use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::response::Response;
use serde_json::{json, Value};

use crane_core::commission::{Progress, Report};
use crane_core::control::axis::{CommissionState, CommissionStatus};
use crane_core::control::ControlCycle;

use super::{body, not_found, Shared};

/// The last status of every axis, shared with the HTTP handlers.
#[derive(Debug)]
pub struct Board {
    names: Vec<String>,
    slots: Mutex<Vec<CommissionStatus>>,
}

impl Board {
    pub fn new(names: Vec<String>) -> Self {
        let slots = Mutex::new(vec![CommissionStatus::default(); names.len()]);
        Self { names, slots }
    }

    fn read(&self, axis: &str) -> Option<CommissionStatus> {
        let i = self.names.iter().position(|n| n == axis)?;
        let slots = self.slots.lock().unwrap_or_else(PoisonError::into_inner);
        slots.get(i).cloned()
    }

    fn all(&self) -> Vec<(String, CommissionStatus)> {
        let slots = self.slots.lock().unwrap_or_else(PoisonError::into_inner);
        self.names
            .iter()
            .cloned()
            .zip(slots.iter().cloned())
            .collect()
    }
}

/// The control thread's side of the [`Board`].
pub struct Feed {
    board: Arc<Board>,
    seen: Vec<u32>,
}

impl Feed {
    pub fn new(board: Arc<Board>) -> Self {
        let seen = vec![0; board.names.len()];
        Self { board, seen }
    }

    /// After a cycle: copy the statuses that changed (never blocks).
    pub fn observe(&mut self, cycle: &ControlCycle) {
        let axes = cycle.axes();
        if axes
            .iter()
            .zip(&self.seen)
            .all(|(a, s)| a.commission_status().generation == *s)
        {
            return;
        }
        let mut slots = match self.board.slots.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return,
        };
        for ((a, seen), slot) in axes.iter().zip(&mut self.seen).zip(slots.iter_mut()) {
            let st = a.commission_status();
            if st.generation != *seen {
                slot.clone_from(st);
                *seen = st.generation;
            }
        }
    }
}

fn progress_json(p: &Progress) -> Value {
    json!({
        "step": p.step,
        "of": p.of,
        "run": p.kind.name(),
        "direction": p.direction,
    })
}

fn report_json(r: &Report) -> Value {
    json!({
        "dead_time_s": r.dead_time_s,
        "delay_runs_s": r.delay_runs_s,
        "delay_spread_s": r.delay_spread_s,
        "braking_table": r.braking_table.iter().map(|b| json!({
            "v_b_mps": b.v_b_mps,
            "d_b_m": b.d_b_m,
            "runs_m": b.runs_m,
            "spread_m": b.spread_m,
        })).collect::<Vec<_>>(),
        "braking_table_rope_length_m": r.rope_length_m,
        "a0_mps2": r.a0_mps2,
        "config_dead_time_s": r.config_dead_time_s,
        "duration_s": r.duration_s,
        "toml": r.to_toml(),
    })
}

/// The JSON of one axis's status.
pub fn status_json(axis: &str, st: &CommissionStatus) -> Value {
    let mut v = match &st.state {
        CommissionState::Idle => json!({ "state": "idle" }),
        CommissionState::Running(p) => json!({ "state": "running", "progress": progress_json(p) }),
        CommissionState::Ending { progress, why } => json!({
            "state": "ending",
            "progress": progress_json(progress),
            "reason_code": why.code(),
            "reason": why.message(),
        }),
        CommissionState::Failed { progress, why } => json!({
            "state": "failed",
            "progress": progress_json(progress),
            "reason_code": why.code(),
            "reason": why.message(),
        }),
        CommissionState::Finished(r) => json!({ "state": "finished", "report": report_json(r) }),
    };
    v["axis"] = json!(axis);
    v["generation"] = json!(st.generation);
    v
}

/// `GET /api/commission/<axis>` and `/api/commission/<axis>.toml`.
pub async fn get(State(s): Shared, Path(file): Path<String>) -> Response {
    s.hit();
    let (axis, toml) = match file.strip_suffix(".toml") {
        Some(a) => (a, true),
        None => (file.as_str(), false),
    };
    let Some(st) = s.commission.read(axis) else {
        return not_found();
    };
    if toml {
        return match &st.state {
            CommissionState::Finished(r) => body("application/toml; charset=utf-8", r.to_toml()),
            _ => not_found(),
        };
    }
    body("application/json", status_json(axis, &st).to_string())
}

/// `/api/status`'s body with a `commission` object (axis → status) added when some
/// axis's commissioning is known; unchanged otherwise.
pub fn with_status(board: &Board, status: Bytes) -> Bytes {
    let known: Vec<(String, CommissionStatus)> = board
        .all()
        .into_iter()
        .filter(|(_, st)| st.state != CommissionState::Idle)
        .collect();
    if known.is_empty() {
        return status;
    }
    let Ok(mut v) = serde_json::from_slice::<Value>(&status) else {
        return status;
    };
    let mut m = serde_json::Map::new();
    for (axis, st) in &known {
        let mut one = status_json(axis, st);
        if let Some(o) = one.as_object_mut() {
            o.remove("report");
        }
        m.insert(axis.clone(), one);
    }
    v["commission"] = Value::Object(m);
    Bytes::from(v.to_string())
}

/// Write `<dir>/commission-<axis>.toml` (temp file, then rename) on a thread of its
/// own, and log the snippet either way (without a state directory it is the only
/// copy besides the console).
pub fn write_snippet(dir: Option<PathBuf>, axis: &str, report: &Arc<Report>) {
    let text = report.to_toml();
    tracing::info!(
        axis,
        dead_time_s = report.dead_time_s,
        "commissioning finished; config snippet:\n{text}"
    );
    let Some(dir) = dir else {
        return;
    };
    let axis = axis.to_owned();
    let spawned = std::thread::Builder::new()
        .name("commission-file".into())
        .spawn(move || {
            let path = dir.join(format!("commission-{axis}.toml"));
            let tmp = dir.join(format!(".commission-{axis}.toml.tmp"));
            let r = std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, &path));
            match r {
                Ok(()) => tracing::info!(axis, path = %path.display(), "commissioning snippet written"),
                Err(e) => tracing::warn!(axis, path = %path.display(), error = %e, "commissioning snippet not written"),
            }
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "commissioning snippet not written: no thread");
    }
}
