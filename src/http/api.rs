//! `/api/status`, `/api/moves` (JSON) and `/api/moves/<id>.csv`. Pure: values
//! in, bodies out.

use std::fmt::Write;

use serde::Serialize;

use super::record::{FinishedMove, LiveSnapshot};
use crane_core::planner::{MotionProfile, ProfileKind};

/// What the console knows about an axis from the configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisInfo {
    pub name: String,
    pub position_min_m: f64,
    pub position_max_m: f64,
    pub v_max_mps: f64,
    /// `[[destinations]]` with a coordinate on this axis: (coordinate m, name).
    pub destinations: Vec<(f64, String)>,
}

impl AxisInfo {
    /// The name of the destination at `target_m` on this axis (within 0.5 mm).
    fn destination_at(&self, target_m: f64) -> Option<&str> {
        self.destinations
            .iter()
            .find(|(x, _)| (x - target_m).abs() <= 5e-4)
            .map(|(_, n)| n.as_str())
    }
}

#[derive(Serialize)]
struct Status<'a> {
    /// `http.crane`, `null` when not set.
    crane: Option<&'a str>,
    uptime_s: f64,
    /// Unix time of the daemon's start, s.
    started_unix_s: f64,
    cycles: u64,
    cycle_s: f64,
    controller_heartbeat: u16,
    status: u16,
    mode: &'static str,
    plc_alive: bool,
    rope_length_m: Option<f64>,
    overruns: u32,
    cycle_max_us: u32,
    connections: u64,
    axes: Vec<AxisStatus<'a>>,
}

#[derive(Serialize)]
struct AxisStatus<'a> {
    name: &'a str,
    position_min_m: f64,
    position_max_m: f64,
    v_max_mps: f64,
    stage: u16,
    stage_name: &'static str,
    position_m: Option<f64>,
    target_m: Option<f64>,
    /// The `[[destinations]]` name of `target_m` on this axis, if any.
    destination: Option<&'a str>,
    remaining_m: Option<f64>,
    speed_ref_mps: Option<f64>,
    sway_deg: Option<f64>,
    fault: u16,
    fault_value: Option<f64>,
    moves_total: u64,
    learned: Learned,
}

#[derive(Serialize)]
struct Learned {
    delay_s: Option<f64>,
    speed_ratio: Option<f64>,
    moves: u16,
    /// When the learned values last changed (a lesson, command 4) since the
    /// daemon started, Unix s; `null`: not since the start.
    changed_unix_s: Option<f64>,
    braking: Braking,
}

/// The braking distances the next move would use.
#[derive(Serialize)]
struct Braking {
    /// `learned` (the learned model) or `table` (the configured braking table).
    source: &'static str,
    speeds_mps: [Option<f64>; 3],
    ropes_m: [Option<f64>; 3],
    /// `[speed][rope]`, m.
    distance_m: [[Option<f64>; 3]; 3],
}

/// JSON has no NaN: non-finite values become `null`.
fn num(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

pub fn stage_name(stage: u16) -> &'static str {
    crane_core::contract::Stage::from_code(stage)
        .map_or("unknown", crane_core::contract::Stage::name)
}

/// `/api/status`.
pub fn status_json(
    axes: &[AxisInfo],
    crane: Option<&str>,
    live: &LiveSnapshot,
    cycle_s: f64,
    started_unix_s: f64,
    connections: u64,
) -> String {
    let c = &live.controller;
    let status = Status {
        crane,
        uptime_s: c.uptime_s,
        started_unix_s,
        cycles: c.cycles,
        cycle_s,
        controller_heartbeat: c.heartbeat,
        status: c.status,
        mode: if c.cycles == 0 {
            "starting"
        } else if c.shutting_down {
            "shutting_down"
        } else {
            "running"
        },
        plc_alive: c.plc_alive,
        rope_length_m: num(c.rope_length_m),
        overruns: c.overruns,
        cycle_max_us: c.cycle_max_us,
        connections,
        axes: axes
            .iter()
            .enumerate()
            .map(|(i, info)| {
                let a = live.axes.get(i).copied().unwrap_or_default();
                let v = a.values;
                AxisStatus {
                    name: &info.name,
                    position_min_m: info.position_min_m,
                    position_max_m: info.position_max_m,
                    v_max_mps: info.v_max_mps,
                    stage: v.stage,
                    stage_name: stage_name(v.stage),
                    position_m: num(v.position_m),
                    target_m: num(a.target_m),
                    destination: num(a.target_m).and_then(|t| info.destination_at(t)),
                    remaining_m: num(v.remaining_m),
                    speed_ref_mps: num(v.speed_ref_mps),
                    sway_deg: num(v.sway_deg),
                    fault: v.fault,
                    fault_value: num(v.fault_value),
                    moves_total: a.moves_total,
                    learned: {
                        let b = v.learned.braking;
                        Learned {
                            delay_s: num(v.learned.delay_s),
                            speed_ratio: num(v.learned.speed_ratio),
                            moves: v.learned.moves,
                            changed_unix_s: a.learned_changed_s.map(|t| started_unix_s + t),
                            braking: Braking {
                                source: if b.learned { "learned" } else { "table" },
                                speeds_mps: b.speeds_mps.map(num),
                                ropes_m: b.ropes_m.map(num),
                                distance_m: b.distance_m.map(|row| row.map(num)),
                            },
                        }
                    },
                }
            })
            .collect(),
    };
    serde_json::to_string(&status).unwrap_or_else(|_| "{}".into())
}

#[derive(Serialize)]
struct MoveJson<'a> {
    id: u64,
    axis: &'a str,
    start_s: f64,
    end_s: f64,
    start_unix_s: f64,
    end_unix_s: f64,
    from_m: Option<f64>,
    to_m: Option<f64>,
    error_m: Option<f64>,
    duration_s: Option<f64>,
    max_sway_deg: Option<f64>,
    residual_sway_deg: Option<f64>,
    /// The motion profile by its config name: `paper` or `direct`.
    profile: &'static str,
    /// The paper profile's plan shape (`full`, `creep_only`, `short`); `null`
    /// for `direct`, which has no creep to shorten.
    plan: Option<&'static str>,
    result: String,
    samples: usize,
    trace_truncated: bool,
    csv: String,
}

pub fn profile_name(p: Option<ProfileKind>) -> &'static str {
    match p {
        Some(ProfileKind::Full) => "full",
        Some(ProfileKind::CreepOnly) => "creep_only",
        Some(ProfileKind::Short) => "short",
        None => "none",
    }
}

/// `/api/moves`: newest first.
pub fn moves_json<'a>(
    names: &[String],
    moves: impl Iterator<Item = &'a FinishedMove>,
    started_unix_s: f64,
) -> String {
    let list: Vec<MoveJson<'_>> = moves
        .map(|m| MoveJson {
            id: m.id,
            axis: names.get(m.axis).map_or("?", String::as_str),
            start_s: m.start_s,
            end_s: m.end_s,
            start_unix_s: started_unix_s + m.start_s,
            end_unix_s: started_unix_s + m.end_s,
            from_m: num(m.from_m),
            to_m: num(m.to_m),
            error_m: num(m.error_m),
            duration_s: num(m.duration_s),
            max_sway_deg: num(m.max_sway_deg),
            residual_sway_deg: num(m.residual_sway_deg),
            profile: m.motion.name(),
            plan: (m.motion == MotionProfile::Paper).then(|| profile_name(m.profile)),
            result: m.result.label(),
            samples: m.trace.len(),
            trace_truncated: m.trace_truncated,
            csv: format!("/api/moves/{}.csv", m.id),
        })
        .collect();
    serde_json::to_string(&list).unwrap_or_else(|_| "[]".into())
}

/// `/api/moves/<id>.csv`: one row per control cycle of the move.
pub fn move_csv(m: &FinishedMove) -> String {
    let mut out = String::with_capacity(48 * (m.trace.len() + 1));
    out.push_str("t_s,position_m,speed_ref_mps,sway_deg,stage\n");
    for s in &m.trace {
        // Writing into a String cannot fail.
        let _ = writeln!(
            out,
            "{:.4},{:.5},{:.5},{:.4},{}",
            s.t_s, s.position_m, s.speed_ref_mps, s.sway_deg, s.stage
        );
    }
    out
}

/// `"17.csv"` → 17; anything else is not a move file.
pub fn parse_move_file(file: &str) -> Option<u64> {
    let id = file.strip_suffix(".csv")?;
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    id.parse().ok()
}

/// One point of the live history: per axis (speed_ref m/s, sway °).
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryPoint {
    pub uptime_s: f64,
    pub axes: Vec<(f64, f64)>,
}

impl HistoryPoint {
    pub fn of(live: &LiveSnapshot) -> Self {
        Self {
            uptime_s: live.controller.uptime_s,
            axes: live
                .axes
                .iter()
                .map(|a| (a.values.speed_ref_mps, a.values.sway_deg))
                .collect(),
        }
    }
}

#[derive(Serialize)]
struct HistoryAxis<'a> {
    name: &'a str,
    speed_ref_mps: Vec<Option<f64>>,
    sway_deg: Vec<Option<f64>>,
}

#[derive(Serialize)]
struct History<'a> {
    uptime_s: Vec<f64>,
    axes: Vec<HistoryAxis<'a>>,
}

/// `/api/live`: the history as columns (oldest first).
pub fn history_json<'a>(
    names: &[String],
    points: impl Iterator<Item = &'a HistoryPoint> + Clone,
) -> String {
    let col = |i: usize, f: fn(&(f64, f64)) -> f64| -> Vec<Option<f64>> {
        points
            .clone()
            .map(|p| p.axes.get(i).and_then(|v| num(f(v))))
            .collect()
    };
    let h = History {
        uptime_s: points.clone().map(|p| p.uptime_s).collect(),
        axes: names
            .iter()
            .enumerate()
            .map(|(i, name)| HistoryAxis {
                name,
                speed_ref_mps: col(i, |v| v.0),
                sway_deg: col(i, |v| v.1),
            })
            .collect(),
    };
    serde_json::to_string(&h).unwrap_or_else(|_| "{}".into())
}
