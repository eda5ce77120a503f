//! crane-sim's report read against the injections: each fault and each move
//! is expected (an injection explains it) or not.

use std::collections::BTreeMap;
use std::time::Instant;

use serde_json::Value;

use crate::inject::{Done, Inject};
use crate::{AXES, HEARTBEAT_EFFECT_S, SLOT_S};

/// One commanded move as crane-sim's report and the injections explain it.
#[derive(Debug, Clone)]
pub struct MoveOutcome {
    axis: usize,
    t_s: f64,
    target_m: f64,
    /// "arrived", "faulted", "refused", "not acknowledged", or another final stage.
    outcome: String,
    code: Option<u16>,
    error_mm: Option<f64>,
    expected: bool,
    why: String,
}

/// The moves of the soak, summed up for its report and its assertions.
#[derive(Debug)]
pub struct MoveTally {
    pub commanded: usize,
    pub arrived: usize,
    /// The largest |error| of an arrived move, mm.
    pub max_error_mm: f64,
    /// How many ended each way ("arrived", "faulted 1", "refused 7", …).
    pub by_outcome: BTreeMap<String, usize>,
    /// The moves no injection explains, described.
    pub unexpected: Vec<String>,
}

impl MoveTally {
    pub fn of(moves: &[MoveOutcome]) -> MoveTally {
        let arrived = || moves.iter().filter(|m| m.outcome == "arrived");
        let mut by_outcome = BTreeMap::new();
        for m in moves {
            let k = match m.code {
                Some(c) => format!("{} {c}", m.outcome),
                None => m.outcome.clone(),
            };
            *by_outcome.entry(k).or_default() += 1;
        }
        MoveTally {
            commanded: moves.len(),
            arrived: arrived().count(),
            max_error_mm: arrived().filter_map(|m| m.error_mm).fold(0.0, f64::max),
            by_outcome,
            unexpected: moves
                .iter()
                .filter(|m| !m.expected)
                .map(|m| {
                    format!(
                        "{:.1} s {} → {:.1} m: {} {:?} ({})",
                        m.t_s, AXES[m.axis], m.target_m, m.outcome, m.code, m.why
                    )
                })
                .collect(),
        }
    }
}

pub fn heartbeat_injection(done: &[Done], t: f64, after_s: f64) -> Option<&Done> {
    done.iter().find(|d| {
        let hits = match d.what {
            Inject::KillLong | Inject::Stop => true,
            // A short kill the PLC could not get through at once.
            Inject::KillShort => d.gap_s.is_some_and(|g| g >= 0.4),
            _ => false,
        };
        hits && t >= d.t_s && t - d.t_s <= after_s
    })
}

pub fn link_injection(done: &[Done], t: f64) -> Option<&Done> {
    done.iter().find(|d| {
        matches!(d.what, Inject::KillLong | Inject::KillShort | Inject::Stop)
            && t >= d.t_s - 0.5
            && t - d.t_s <= HEARTBEAT_EFFECT_S
    })
}

pub fn describe(d: &Done) -> String {
    format!("{:?} at {:.1} s", d.what, d.t_s)
}

/// Fault events of crane-sim's report: (t_s, axis, code).
pub fn fault_events(report: &Value) -> Vec<(f64, usize, u16)> {
    let mut v = Vec::new();
    for e in report["events"].as_array().into_iter().flatten() {
        let what = e["what"].as_str().unwrap_or("");
        let t = e["t_s"].as_f64().unwrap_or(0.0);
        for (i, a) in AXES.iter().enumerate() {
            if let Some(rest) = what.strip_prefix(&format!("{a}: fault ")) {
                if let Some(code) = rest.split_whitespace().next().and_then(|c| c.parse().ok()) {
                    v.push((t, i, code));
                }
            }
        }
    }
    v
}

/// Classify each fault onset: (t_s, axis, code, expected, why).
pub fn classify_faults(
    faults: &[(f64, usize, u16)],
    done: &[Done],
) -> Vec<(f64, usize, u16, bool, String)> {
    faults
        .iter()
        .map(|&(t, a, code)| {
            let (ok, why) = match (code, heartbeat_injection(done, t, HEARTBEAT_EFFECT_S)) {
                (1, Some(d)) => (true, format!("heartbeat lost after {}", describe(d))),
                (1, None) => (false, "heartbeat lost with no link injection before".into()),
                (_, d) => (
                    false,
                    format!(
                        "fault {code}{}",
                        d.map(|d| format!(" near {}", describe(d)))
                            .unwrap_or_default()
                    ),
                ),
            };
            (t, a, code, ok, why)
        })
        .collect()
}

pub fn classify_moves(
    report: &Value,
    faults: &[(f64, usize, u16, bool, String)],
    done: &[Done],
) -> Vec<MoveOutcome> {
    let mut out = Vec::new();
    for (ai, name) in AXES.iter().enumerate() {
        let axis = report["axes"]
            .as_array()
            .and_then(|a| a.iter().find(|x| x["axis"] == *name))
            .unwrap_or_else(|| panic!("no axis {name} in the report"));
        let records: Vec<&Value> = axis["moves"].as_array().into_iter().flatten().collect();
        let commands: Vec<&Value> = axis["commands"].as_array().into_iter().flatten().collect();
        let mut accepted = 0usize;
        for (ci, c) in commands.iter().enumerate() {
            if c["command"].as_u64() != Some(1) {
                continue;
            }
            let t = c["t_s"].as_f64().unwrap_or(0.0);
            let target = c["target_m"].as_f64().unwrap_or(f64::NAN);
            let result = c["result"].as_u64().map(|r| r as u16);
            // The fault latched on this axis when the move was issued (its reset refused).
            let latched = faults
                .iter()
                .rev()
                .find(|f| f.1 == ai && f.0 <= t)
                .filter(|_| {
                    ci > 0
                        && commands[ci - 1]["command"].as_u64() == Some(3)
                        && commands[ci - 1]["result"].as_u64() != Some(0)
                });
            let mut m = MoveOutcome {
                axis: ai,
                t_s: t,
                target_m: target,
                outcome: String::new(),
                code: None,
                error_mm: None,
                expected: false,
                why: String::new(),
            };
            match result {
                Some(0) => {
                    let rec = records.get(accepted);
                    accepted += 1;
                    let Some(rec) = rec else {
                        m.outcome = "never came to rest".into();
                        m.why = "no record of its end".into();
                        out.push(m);
                        continue;
                    };
                    let stage = rec["final_stage"].as_u64().unwrap_or(0);
                    let end = t + rec["time_s"].as_f64().unwrap_or(0.0);
                    m.error_mm = rec["error_mm"].as_f64();
                    match stage {
                        6 => {
                            m.outcome = "arrived".into();
                            m.expected = true;
                        }
                        8 => {
                            m.outcome = "faulted".into();
                            let f = faults
                                .iter()
                                .find(|f| f.1 == ai && f.0 >= t - 0.05 && f.0 <= end + 0.1);
                            m.code = f.map(|f| f.2);
                            m.expected = f.is_some_and(|f| f.3);
                            m.why = f.map(|f| f.4.clone()).unwrap_or("no fault seen".into());
                        }
                        s => {
                            m.outcome = format!("at rest in stage {s}");
                            m.why = "neither arrived nor faulted".into();
                        }
                    }
                }
                Some(code) => {
                    m.outcome = "refused".into();
                    m.code = Some(code);
                    if let Some(f) = latched.filter(|f| f.2 == code) {
                        m.expected = f.3;
                        m.why = format!("fault {code} still latched ({})", f.4);
                    } else if code == 1 {
                        let d = heartbeat_injection(done, t, HEARTBEAT_EFFECT_S);
                        m.expected = d.is_some();
                        m.why = d
                            .map(|d| format!("heartbeat not alive after {}", describe(d)))
                            .unwrap_or("heartbeat not alive, no injection".into());
                    } else if code == 6 {
                        // docs/PLC.md (fault 6): a move while faulted is refused with 6,
                        // e.g. when a long kill's fault 1 latched between the slot's
                        // reset and its move.
                        let f = faults
                            .iter()
                            .rev()
                            .find(|f| f.1 == ai && f.0 <= t + 0.05 && f.0 >= t - SLOT_S);
                        m.expected = f.is_some_and(|f| f.3);
                        m.why = f
                            .map(|f| format!("faulted: fault {} latched ({})", f.2, f.4))
                            .unwrap_or("refused with 6, no fault latched".into());
                    } else if code == 7 {
                        let d = link_injection(done, t);
                        m.expected = d.is_some();
                        m.why = d
                            .map(|d| {
                                format!("seq changed as the link came up after {}", describe(d))
                            })
                            .unwrap_or("not run, no link injection".into());
                    } else {
                        m.why = format!("refused with {code}");
                    }
                }
                None => {
                    m.outcome = "not acknowledged".into();
                    let d = link_injection(done, t);
                    m.expected = d.is_some();
                    m.why = d
                        .map(|d| format!("link down after {}", describe(d)))
                        .unwrap_or("no ack, no link injection".into());
                }
            }
            out.push(m);
        }
    }
    out
}

/// The fault onsets reader 0 saw (wall clock) that crane-sim did not: how
/// many are fault 1 after the script ended (the PLC gone, expected), and the
/// rest, described. `t0`: the script's first command on the wall clock;
/// `t_ack_sim`: the same on crane-sim's clock; `sim_end_s`: when crane-sim
/// ended, on the script's clock.
pub fn unmatched_onsets(
    onsets: &[(Instant, usize, u16)],
    t0: Instant,
    t_ack_sim: f64,
    sim_end_s: f64,
    faults: &[(f64, usize, u16, bool, String)],
) -> (usize, Vec<String>) {
    let mut after_end = 0usize;
    let mut unmatched = Vec::new();
    for &(w, a, code) in onsets {
        let t = w.saturating_duration_since(t0).as_secs_f64() + t_ack_sim;
        if faults
            .iter()
            .any(|f| f.1 == a && f.2 == code && (f.0 - t).abs() <= 1.5)
        {
            continue;
        }
        if code == 1 && t >= sim_end_s + t_ack_sim - 0.5 {
            after_end += 1;
        } else {
            unmatched.push(format!("{t:.1} s {} fault {code}", AXES[a]));
        }
    }
    (after_end, unmatched)
}
