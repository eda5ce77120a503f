//! `crane-planner learned show`: what the daemon would start with, per axis.
//!
//! Built the way the daemon's start-up builds it (the state file read, decided
//! per axis against the config, restored into a planner of that config), so
//! the figures are the ones the next move would use: the delay in use, the
//! speed ratio, and the braking distance at a few speeds and rope lengths.
//! Pure apart from [`report`]'s reading of the file and its mtime.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use serde::Serialize;

use super::file;
use super::store::{AxisRestore, StateFile};
use crane_core::config::{AxisConfig, Config};
use crane_core::planner::Planner;

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub state_file: PathBuf,
    /// `missing`, `read`, or why the daemon would set it aside.
    pub file: String,
    /// The file's modification time (the last write: the last lesson or reset), Unix s.
    pub written_unix_s: Option<f64>,
    pub learning_enabled: bool,
    pub axes: Vec<AxisReport>,
    /// Axes in the file that the config does not have (dropped at the next write).
    pub unknown_axes: Vec<String>,
}

/// One axis as the daemon would start it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisReport {
    pub name: String,
    /// `restored`, `nothing learned`, `discarded: …` or `refused: …`.
    pub state: String,
    /// The stored state fits the config (or there is none): nothing is discarded.
    pub fits_config: bool,
    pub dead_time_s: f64,
    pub delay_in_use_s: f64,
    /// How the delay in use was decided.
    pub delay_source: String,
    pub speed_ratio: f64,
    pub speed_ratio_learned: bool,
    pub braking_learned: bool,
    pub moves: u16,
    pub braking: Vec<BrakingPoint>,
}

/// The braking distance for one speed and rope length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BrakingPoint {
    pub v_mps: f64,
    pub rope_m: f64,
    /// What the next move uses, m.
    pub distance_m: f64,
    /// What the configured table alone predicts, m.
    pub table_m: f64,
}

/// Why no report could be made.
#[derive(Debug, thiserror::Error)]
pub enum ShowError {
    #[error("no axis {0:?} in the configuration (axes: {1})")]
    UnknownAxis(String, String),
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Read `<dir>/learned.json` and build the report for `cfg` (one axis or all).
pub fn report(cfg: &Config, dir: &Path, axis: Option<&str>) -> Result<Report, ShowError> {
    let path = file::state_path(dir);
    let written_unix_s = std::fs::metadata(&path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.duration_since(SystemTime::UNIX_EPOCH).ok())
        .map(|d| d.as_secs_f64());
    let parsed = match file::read(dir) {
        Ok(None) => None,
        Ok(Some(text)) => Some(StateFile::parse(&text).map_err(|e| e.to_string())),
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => Some(Err(e.to_string())),
        Err(source) => return Err(ShowError::Read { path, source }),
    };
    build(cfg, path, written_unix_s, parsed, axis)
}

/// The report from the parsed file (`None`: there is none; `Err`: unusable).
pub fn build(
    cfg: &Config,
    state_file: PathBuf,
    written_unix_s: Option<f64>,
    parsed: Option<Result<StateFile, String>>,
    axis: Option<&str>,
) -> Result<Report, ShowError> {
    let axes: Vec<&AxisConfig> = match axis {
        None => cfg.axes.iter().collect(),
        Some(n) => vec![cfg.axes.iter().find(|a| a.name == n).ok_or_else(|| {
            let names: Vec<&str> = cfg.axes.iter().map(|a| a.name.as_str()).collect();
            ShowError::UnknownAxis(n.to_string(), names.join(", "))
        })?],
    };
    let (file_status, state) = match parsed {
        None => ("missing".to_string(), None),
        Some(Err(why)) => (
            format!("unusable ({why}): the daemon sets it aside and starts from the config"),
            None,
        ),
        Some(Ok(f)) => ("read".to_string(), Some(f)),
    };
    let unknown_axes = state.as_ref().map_or_else(Vec::new, |f| {
        f.unknown_axes(&cfg.axes).map(str::to_string).collect()
    });
    let axes = axes
        .into_iter()
        .map(|a| {
            let decided = state.as_ref().map_or(AxisRestore::Missing, |f| {
                f.decide(std::slice::from_ref(a))
                    .pop()
                    .unwrap_or(AxisRestore::Missing)
            });
            axis_report(cfg, a, decided)
        })
        .collect();
    Ok(Report {
        state_file,
        file: file_status,
        written_unix_s: written_unix_s.filter(|_| state.is_some()),
        learning_enabled: cfg.learning.enabled,
        axes,
        unknown_axes,
    })
}

fn axis_report(cfg: &Config, a: &AxisConfig, decided: AxisRestore) -> AxisReport {
    let table = Planner::new(a.planner.clone());
    let mut p = Planner::new(a.planner.clone());
    p.set_learning_enabled(cfg.learning.enabled);
    let (state, fits_config, learned_delay) = match decided {
        AxisRestore::Missing => ("nothing learned".to_string(), true, None),
        AxisRestore::Discard { changed } => (
            format!(
                "discarded at start: learned against another {} (the config changed)",
                changed.join(", ")
            ),
            false,
            None,
        ),
        AxisRestore::Restore(s) => {
            let delay = s.delay_s;
            match p.restore_learned(s) {
                Ok(()) => ("restored".to_string(), true, delay),
                Err(e) => (format!("refused at start: {e}"), false, None),
            }
        }
    };
    let dead_time_s = a.planner.dead_time_s();
    let delay_source = match (cfg.learning.enabled, learned_delay) {
        (false, _) => "configured dead_time_s (learning.enabled = false)".to_string(),
        (true, None) => "configured dead_time_s (nothing learned)".to_string(),
        (true, Some(mean_s)) => format!(
            "learned: ramp fits of {} move(s), mean {:.3} s, weighed against dead_time_s",
            p.learned_moves(),
            mean_s
        ),
    };
    let braking = grid(cfg, a)
        .map(|(v_mps, rope_m)| BrakingPoint {
            v_mps,
            rope_m,
            distance_m: p.braking_distance_in_use_m(v_mps, rope_m),
            table_m: table.braking_distance_in_use_m(v_mps, rope_m),
        })
        .collect();
    AxisReport {
        name: a.name.clone(),
        state,
        fits_config,
        dead_time_s,
        delay_in_use_s: p.delay_in_use_s(),
        delay_source,
        speed_ratio: p.speed_ratio_in_use(),
        speed_ratio_learned: cfg.learning.enabled && p.learned_state().speed_ratio.is_some(),
        braking_learned: p.braking_learned(),
        moves: p.learned_moves(),
        braking,
    }
}

/// Speeds (the table's v_b and v_min, 1.25·v_min, 1.5·v_min) × rope lengths (the
/// table's, the shortest and the longest accepted), each ascending, no repeats.
fn grid(cfg: &Config, a: &AxisConfig) -> impl Iterator<Item = (f64, f64)> {
    let v_min = a.planner.v_min_mps();
    let speeds = sorted_unique(
        a.planner
            .braking_table()
            .points()
            .iter()
            .map(|p| p.0)
            .chain([v_min, 1.25 * v_min, 1.5 * v_min])
            .collect(),
    );
    let ropes = sorted_unique(vec![
        cfg.hoist.rope_length_min_m,
        a.planner.braking_table_rope_length_m(),
        cfg.hoist.rope_length_max_m,
    ]);
    speeds
        .into_iter()
        .flat_map(move |v| ropes.clone().into_iter().map(move |r| (v, r)))
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.retain(|x| x.is_finite() && *x > 0.0);
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

/// The report as the terminal shows it.
pub fn render_text(r: &Report, now_unix_s: f64) -> String {
    let mut o = String::new();
    let _ = write!(o, "state file {}: {}", r.state_file.display(), r.file);
    if let Some(t) = r.written_unix_s {
        let _ = write!(o, ", last written {} ({} ago)", utc(t), ago(now_unix_s - t));
    }
    o.push('\n');
    if !r.learning_enabled {
        o.push_str(
            "learning.enabled = false: the daemon uses the configured values only \
             and neither reads nor writes this file\n",
        );
    }
    for name in &r.unknown_axes {
        let _ = writeln!(
            o,
            "axis {name:?} is in the file but not in the config: dropped at the next write"
        );
    }
    for a in &r.axes {
        let _ = writeln!(o, "\naxis {}: {}", a.name, a.state);
        if !a.fits_config {
            o.push_str("  (the daemon starts this axis from the config: figures below)\n");
        }
        let _ = writeln!(
            o,
            "  delay in use     {:.3} s  ({}; dead_time_s = {:.3} s)",
            a.delay_in_use_s, a.delay_source, a.dead_time_s
        );
        let _ = writeln!(
            o,
            "  speed ratio      {:.4}  ({})",
            a.speed_ratio,
            if a.speed_ratio_learned {
                "learned"
            } else {
                "not learned: 1"
            }
        );
        let _ = writeln!(o, "  moves learned    {}", a.moves);
        let _ = writeln!(
            o,
            "  braking          {}",
            if a.braking_learned {
                "learned model (replaces the configured table)"
            } else {
                "configured table"
            }
        );
        render_braking(&mut o, a);
    }
    o
}

fn render_braking(o: &mut String, a: &AxisReport) {
    let mut ropes: Vec<f64> = a.braking.iter().map(|b| b.rope_m).collect();
    ropes = sorted_unique(ropes);
    let both = a.braking_learned;
    let _ = writeln!(
        o,
        "  braking distance d_b from the brake command, m{}:",
        if both {
            " (in use / configured table)"
        } else {
            ""
        }
    );
    let _ = write!(o, "    {:>8}", "v_b m/s");
    for r in &ropes {
        let _ = write!(o, "  {:>17}", format!("rope {r:.2} m"));
    }
    o.push('\n');
    let mut speeds: Vec<f64> = a.braking.iter().map(|b| b.v_mps).collect();
    speeds = sorted_unique(speeds);
    for v in speeds {
        let _ = write!(o, "    {v:>8.3}");
        for r in &ropes {
            let cell = a
                .braking
                .iter()
                .find(|b| b.v_mps == v && b.rope_m == *r)
                .map_or_else(String::new, |b| {
                    if both {
                        format!("{:.4} / {:.4}", b.distance_m, b.table_m)
                    } else {
                        format!("{:.4}", b.distance_m)
                    }
                });
            let _ = write!(o, "  {cell:>17}");
        }
        o.push('\n');
    }
}

/// `2026-12-23 22:30:01 UTC` (civil date from Unix days, proleptic Gregorian).
pub fn utc(unix_s: f64) -> String {
    let secs = unix_s.floor() as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn ago(s: f64) -> String {
    let s = s.max(0.0);
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.0} h", s / 3600.0)
    } else {
        format!("{:.0} days", s / 86_400.0)
    }
}

#[cfg(test)]
#[path = "show_tests.rs"]
mod tests;
