//! Commissioning the simulated crane, as an engineer does on site: measure
//! each axis's braking table (paper Table 1) and drive delay on its plant
//! and write them into the daemon's config.
//!
//! The embedded default config carries the paper's Table 1, measured on the
//! paper's crane; the simulated drive (delay, lag, ramp, slip) brakes
//! differently, so a daemon left with the paper's table overshoots by
//! centimetres. When the sim starts the daemon itself it therefore
//! commissions first (unless `--no-commission`); with `--connect` the
//! operator's config is used as it is.
//!
//! The daemon sees the drive through the PLC: the laser value it reads was sampled at
//! the PLC's last exchange, and the reference it answers with reaches the drive at the
//! next one. Whatever the phase between the two cycles, that is one PLC cycle more
//! between a reference and the laser's answer than at the PLC itself
//! ([`through_plc_link`]).
//! The delay and the braking distances are therefore written as the daemon sees them:
//! measured on the plant, plus that one PLC cycle (docs/PLC.md, "Commissioning", steps
//! 4–5). Left out, the `direct` profile (no creep to absorb it) overshot by 3 mm on
//! average and up to 8 mm at a 10 ms PLC cycle.

use std::path::{Path, PathBuf};

use anyhow::Context;
use crane_core::config::Config;
use crane_sim::plant::commissioning::{measure_braking_table, measure_dead_time, through_plc_link};

use crate::scenario::Scenario;

/// Braking speeds measured: the paper's Table 1 rows.
pub const SPEEDS_MPS: [f64; 4] = [0.08, 0.10, 0.12, 0.15];

/// What was measured on one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisCommissioning {
    pub axis: String,
    pub braking_table: Vec<(f64, f64)>,
    pub dead_time_s: f64,
    /// Margin for the daemon's position-jump check, m (see [`jump_margin_m`]).
    pub position_noise_m: f64,
}

/// The daemon's jump check allows `1.5 v_max dt + position_noise_m` between
/// two values it sees `dt` apart. The PLC and the daemon cycle independently,
/// so now and then one daemon cycle sees two PLC updates (up to one extra PLC
/// cycle of travel) — the margin must cover that plus the laser's noise
/// (6 σ of two readings plus quantisation), or a normal move at v_max trips
/// fault 2. Never below the configured margin.
pub fn jump_margin_m(
    configured_m: f64,
    v_max_mps: f64,
    plc_cycle_s: f64,
    laser_sigma_m: f64,
    resolution_m: f64,
) -> f64 {
    let needed =
        v_max_mps * plc_cycle_s + 6.0 * laser_sigma_m * std::f64::consts::SQRT_2 + resolution_m;
    configured_m.max(needed)
}

/// Measure every axis of `cfg` on the scenario's plants, as the daemon sees them
/// through a PLC exchanging every `plc_cycle_s` ([`through_plc_link`]).
pub fn measure(
    cfg: &Config,
    scenario: &Scenario,
    plc_cycle_s: f64,
) -> anyhow::Result<Vec<AxisCommissioning>> {
    cfg.axes
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let params = scenario.plant_params(i, &a.name);
            let table = measure_braking_table(
                &params,
                &SPEEDS_MPS,
                scenario.rope_length_m,
                a.planner.v_max_mps(),
            )
            .map_err(|e| anyhow::anyhow!("commissioning {}: braking table: {e}", a.name))?;
            let dead_time_s = measure_dead_time(&params)
                .map_err(|e| anyhow::anyhow!("commissioning {}: dead time: {e}", a.name))?;
            let (table, dead_time_s) = through_plc_link(&table, dead_time_s, plc_cycle_s);
            Ok(AxisCommissioning {
                axis: a.name.clone(),
                braking_table: table,
                dead_time_s,
                position_noise_m: jump_margin_m(
                    a.position_noise_m,
                    a.planner.v_max_mps(),
                    plc_cycle_s,
                    params.laser_noise_sigma_m,
                    params.laser_resolution_m,
                ),
            })
        })
        .collect()
}

/// The `[axes.*]` tables of a config with the measured values, every other
/// axis key kept from `cfg` (a config file's `[axes]` replaces the default's
/// entirely, so each axis is written whole).
fn axes_table(
    cfg: &Config,
    measured: &[AxisCommissioning],
    rope_length_m: f64,
    keep_dead_time: bool,
) -> toml::Table {
    let mut axes = toml::Table::new();
    for a in &cfg.axes {
        let mut t = toml::Table::new();
        let m = measured.iter().find(|m| m.axis == a.name);
        let table: Vec<(f64, f64)> = m
            .map(|m| m.braking_table.clone())
            .unwrap_or_else(|| a.planner.braking_table().points().to_vec());
        let dead = m
            .filter(|_| !keep_dead_time)
            .map(|m| m.dead_time_s)
            .unwrap_or(a.planner.dead_time_s());
        let rope = if m.is_some() {
            rope_length_m
        } else {
            a.planner.braking_table_rope_length_m()
        };
        let round = |x: f64| (x * 1e5).round() / 1e5;
        t.insert("v_max".into(), a.planner.v_max_mps().into());
        t.insert("v_min".into(), a.planner.v_min_mps().into());
        t.insert("dead_time_s".into(), round(dead).into());
        t.insert(
            "braking_table".into(),
            toml::Value::Array(
                table
                    .iter()
                    .map(|&(v, d)| toml::Value::Array(vec![round(v).into(), round(d).into()]))
                    .collect(),
            ),
        );
        t.insert("braking_table_rope_length".into(), rope.into());
        if a.planner.profile() != crane_core::planner::MotionProfile::Paper {
            t.insert("profile".into(), a.planner.profile().name().into());
        }
        if let Some(a_max) = a.planner.a_max_mps2() {
            t.insert("a_max".into(), a_max.into());
        }
        t.insert(
            "position_limits".into(),
            toml::Value::Array(vec![a.position_min_m.into(), a.position_max_m.into()]),
        );
        let noise = m.map(|m| m.position_noise_m).unwrap_or(a.position_noise_m);
        t.insert("position_noise_m".into(), round(noise).into());
        t.insert(
            "position_frozen_timeout_ms".into(),
            i64::try_from(a.position_frozen_timeout.as_millis())
                .unwrap_or(i64::MAX)
                .into(),
        );
        axes.insert(a.name.clone(), toml::Value::Table(t));
    }
    axes
}

/// Write a config = `base` (a file, or the embedded default) with the
/// commissioned axes, into `out`. Returns what was measured. With
/// `keep_dead_time` only the braking table (and jump margin) are written and
/// each axis keeps the base config's `dead_time_s`: an engineer who measured
/// the table but entered the drive's nominal delay (learning finds the rest).
pub fn write_config(
    base: Option<&Path>,
    scenario: &Scenario,
    plc_cycle_s: f64,
    out: &Path,
    keep_dead_time: bool,
) -> anyhow::Result<Vec<AxisCommissioning>> {
    let cfg = crane_core::config::load(base).map_err(|e| anyhow::anyhow!("{e}"))?;
    let measured = measure(&cfg, scenario, plc_cycle_s)?;
    let mut doc = match base {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            text.parse::<toml::Table>()
                .with_context(|| format!("parsing {}", p.display()))?
        }
        None => toml::Table::new(),
    };
    doc.insert(
        "axes".into(),
        toml::Value::Table(axes_table(
            &cfg,
            &measured,
            scenario.rope_length_m,
            keep_dead_time,
        )),
    );
    let mut text = format!(
        "# Written by crane-sim: the daemon config with each axis commissioned on the\n\
         # simulated plant of scenario {:?} (rope {} m).\n",
        scenario.name, scenario.rope_length_m
    );
    text.push_str(&toml::to_string(&doc).context("serialising the config")?);
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    // The daemon will refuse a bad config; refuse it here first, with the same loader.
    crane_core::config::load(Some(out))
        .map_err(|e| anyhow::anyhow!("commissioned config {}: {e}", out.display()))?;
    Ok(measured)
}

/// A fresh path in the temp dir for a generated config.
pub fn temp_config_path(tag: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    std::env::temp_dir().join(format!(
        "crane-sim-{}-{}-{tag}.toml",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

pub fn describe(measured: &[AxisCommissioning]) -> String {
    measured
        .iter()
        .map(|m| {
            let rows: Vec<String> = m
                .braking_table
                .iter()
                .map(|(v, d)| format!("{v:.2}→{:.1} mm", d * 1000.0))
                .collect();
            format!(
                "{}: dead time {:.0} ms, braking table {}, jump margin {:.1} mm",
                m.axis,
                m.dead_time_s * 1000.0,
                rows.join(", "),
                m.position_noise_m * 1000.0
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Commission the default scenario crane (rope 4 m, 10 ms PLC): what was
    /// measured and the config written, loaded back.
    fn commission_default_crane(
        keep_dead_time: bool,
    ) -> (Vec<AxisCommissioning>, crane_core::config::Config) {
        let s = Scenario::from_toml("name = \"c\"\nrope_length_m = 4.0\n").expect("scenario");
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("c.toml");
        let m = write_config(None, &s, 0.01, &out, keep_dead_time).expect("commission");
        let cfg = crane_core::config::load(Some(&out)).expect("valid config");
        (m, cfg)
    }

    #[test]
    fn commissioned_config_loads_and_carries_the_measured_table() {
        let (m, cfg) = commission_default_crane(false);
        assert_eq!(m.len(), 2);
        let t = cfg.axes[1].planner.braking_table().points();
        assert_eq!(t.len(), SPEEDS_MPS.len());
        // The simulated drive's delay and lag make braking longer than the paper's 20 mm.
        let d_01 = cfg.axes[1].planner.braking_table().distance_m(0.1);
        assert!(d_01 > 0.02 && d_01 < 0.2, "d_b(0.1) = {d_01}");
        assert!(m[1].dead_time_s > 0.05 && m[1].dead_time_s < 0.5);
        // One PLC cycle at v_max (10 mm) plus laser noise.
        let margin = cfg.axes[1].position_noise_m;
        assert!(margin > 0.01 && margin < 0.02, "margin {margin}");
        assert_eq!(jump_margin_m(0.05, 1.0, 0.01, 0.0, 0.0), 0.05);
    }

    #[test]
    fn keep_dead_time_writes_the_table_but_not_the_delay() {
        let (m, cfg) = commission_default_crane(true);
        assert_eq!(
            cfg.axes[1].planner.dead_time_s(),
            0.15,
            "the default's dead time"
        );
        assert_ne!(m[1].dead_time_s, 0.15);
        for (got, want) in cfg.axes[1]
            .planner
            .braking_table()
            .points()
            .iter()
            .zip(&m[1].braking_table)
        {
            assert!((got.1 - want.1).abs() < 1e-5, "{got:?} vs {want:?}");
        }
    }
}
