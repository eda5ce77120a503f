//! The paper's Table 2, reproduced in simulation: online five-stage planner vs the
//! offline three-stage plan vs a tuned PID, on the same seeded plants.
//!
//! Commissioning is done once on the nominal plant (braking table and drive delay, as an
//! engineer would); each seed then varies the plant within realistic ranges (laser noise,
//! load slip, brake slide, dead time) without re-commissioning, so the planner must
//! cope with a crane that differs a little from its table.

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::plant::commissioning::{measure_braking_table, measure_dead_time};
use crate::plant::{Plant, PlantError, PlantParams};
use crate::runner::{run_move, RunError, RunOptions, RunResult};
use crane_core::planner::{
    BrakingTable, BrakingTableError, OfflinePlanner, PidController, PidGains, Planner,
    PlannerParams, SpeedController,
};

/// Braking speeds commissioned (around the paper's Table 1 and v_min), m/s.
pub const COMMISSIONING_SPEEDS_MPS: [f64; 6] = [0.08, 0.1, 0.12, 0.15, 0.2, 0.3];

/// The paper's Table 2: (travel, online errors, offline errors), m.
pub const PAPER_TABLE2: [(f64, [f64; 3], [f64; 3]); 2] = [
    (6.0, [0.002, 0.004, 0.003], [0.165, 0.120, 0.138]),
    (8.0, [0.005, 0.003, 0.005], [0.131, 0.095, 0.118]),
];

/// What to compare.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareConfig {
    /// Travels, m (each move starts at the template's initial position).
    pub travels_m: Vec<f64>,
    pub rope_length_m: f64,
    /// Plants (seeds) per travel.
    pub seeds: u64,
    /// Nominal plant: commissioned once, then varied per seed.
    pub plant: PlantParams,
    pub v_max_mps: f64,
    pub v_min_mps: f64,
    /// PID gains; `None` tunes them on the nominal plant with [`tune_pid`].
    pub pid_gains: Option<PidGains>,
    pub run: RunOptions,
}

impl Default for CompareConfig {
    fn default() -> Self {
        Self {
            travels_m: vec![6.0, 8.0],
            rope_length_m: 4.0,
            seeds: 20,
            plant: PlantParams::default(),
            v_max_mps: 1.0,
            v_min_mps: 0.1,
            pid_gains: None,
            run: RunOptions {
                timeout_s: 120.0,
                settle_s: 2.0,
                ..RunOptions::default()
            },
        }
    }
}

/// Why a comparison could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompareError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("braking table: {0}")]
    Table(#[from] BrakingTableError),
    #[error("planner parameters: {0}")]
    Params(#[from] crane_core::planner::PlannerParamsError),
    #[error("run: {0}")]
    Run(#[from] RunError),
    #[error("invalid comparison setting `{0}`")]
    Bad(&'static str),
}

/// One controller on one seeded plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunFigures {
    pub error_m: f64,
    pub move_time_s: f64,
    pub max_sway_deg: f64,
    pub residual_sway_deg: f64,
    pub arrived: bool,
}

impl From<&RunResult> for RunFigures {
    fn from(r: &RunResult) -> Self {
        Self {
            error_m: r.final_error_m,
            move_time_s: r.move_time_s,
            max_sway_deg: r.max_sway_deg,
            residual_sway_deg: r.residual_sway_deg,
            arrived: r.arrived,
        }
    }
}

/// All runs for one travel.
#[derive(Debug, Clone, PartialEq)]
pub struct TravelReport {
    pub travel_m: f64,
    pub online: Vec<RunFigures>,
    pub offline: Vec<RunFigures>,
    pub pid: Vec<RunFigures>,
}

/// Summary statistics of one controller's runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub median_abs_error_m: f64,
    pub max_abs_error_m: f64,
    pub mean_time_s: f64,
    pub mean_max_sway_deg: f64,
    pub mean_residual_sway_deg: f64,
    pub arrived: usize,
    pub runs: usize,
}

/// Summarise runs (empty input gives zeros).
pub fn summarise(runs: &[RunFigures]) -> Summary {
    let n = runs.len();
    let mut errs: Vec<f64> = runs.iter().map(|r| r.error_m.abs()).collect();
    errs.sort_by(f64::total_cmp);
    let median = match n {
        0 => 0.0,
        _ if n % 2 == 1 => errs.get(n / 2).copied().unwrap_or(0.0),
        _ => {
            let a = errs.get(n / 2 - 1).copied().unwrap_or(0.0);
            let b = errs.get(n / 2).copied().unwrap_or(0.0);
            0.5 * (a + b)
        }
    };
    let mean = |f: fn(&RunFigures) -> f64| {
        if n == 0 {
            0.0
        } else {
            runs.iter().map(f).sum::<f64>() / n as f64
        }
    };
    Summary {
        median_abs_error_m: median,
        max_abs_error_m: errs.last().copied().unwrap_or(0.0),
        mean_time_s: mean(|r| r.move_time_s),
        mean_max_sway_deg: mean(|r| r.max_sway_deg),
        mean_residual_sway_deg: mean(|r| r.residual_sway_deg),
        arrived: runs.iter().filter(|r| r.arrived).count(),
        runs: n,
    }
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareReport {
    pub rope_length_m: f64,
    pub seeds: u64,
    /// Commissioned braking table (v_b, d_b) of the nominal plant.
    pub braking_table: Vec<(f64, f64)>,
    /// Commissioned drive delay of the nominal plant, s.
    pub dead_time_s: f64,
    /// PID gains used (tuned or given).
    pub pid_gains: PidGains,
    pub travels: Vec<TravelReport>,
}

/// The plant of seed `seed`: the template varied within realistic ranges.
pub fn varied_plant(template: &PlantParams, seed: u64) -> PlantParams {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_C0DE_0000_0000);
    PlantParams {
        seed: template.seed.wrapping_add(seed.wrapping_mul(7919)),
        laser_noise_sigma_m: template.laser_noise_sigma_m * rng.random_range(0.6..=1.4),
        load_slip_fraction: rng.random_range(0.01..=0.03),
        dead_time_s: template.dead_time_s + rng.random_range(-0.01..=0.01),
        ..template.clone()
    }
}

/// Configure the planner from commissioning on `nominal`.
pub fn commissioned_planner_params(
    nominal: &PlantParams,
    rope_length_m: f64,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<(PlannerParams, Vec<(f64, f64)>), CompareError> {
    let table =
        measure_braking_table(nominal, &COMMISSIONING_SPEEDS_MPS, rope_length_m, v_max_mps)?;
    let dead_time_s = measure_dead_time(nominal)?;
    let settings = crane_core::planner::PlannerSettings::paper_defaults()
        .with_v_max_mps(v_max_mps)
        .with_v_min_mps(v_min_mps)
        .with_dead_time_s(dead_time_s)
        .with_braking_table_rope_length_m(rope_length_m);
    let params = PlannerParams::new(settings, BrakingTable::new(table.clone())?)?;
    Ok((params, table))
}

/// Travel of the paper's PID comparison, m.
pub const PID_TUNING_TRAVEL_M: f64 = 4.0;

/// "A tuned PID": the gains from a small grid that give the fastest 4 m move on the
/// nominal plant that arrives within 5 mm (the paper's PID comparison). Tuning is for
/// time and accuracy only, as a PID knows nothing of the sway.
pub fn tune_pid(
    nominal: &PlantParams,
    rope_length_m: f64,
    v_max_mps: f64,
    run: &RunOptions,
) -> Result<PidGains, CompareError> {
    let mut best: Option<(f64, PidGains)> = None;
    for kp in [0.3, 0.4, 0.55, 0.7, 0.85] {
        for ki in [0.0, 0.005] {
            for kd in [0.0, 0.1, 0.2, 0.3] {
                let gains = PidGains {
                    kp,
                    ki,
                    kd,
                    ..PidGains::default()
                };
                let mut plant = Plant::new(nominal.clone())?;
                let target_m = nominal.initial_position_m + PID_TUNING_TRAVEL_M;
                let mut pid = PidController::new(v_max_mps, gains);
                let r = run_move(&mut pid, &mut plant, target_m, rope_length_m, run)?;
                if r.arrived
                    && r.final_error_m.abs() <= 0.005
                    && best.is_none_or(|(t, _)| r.move_time_s < t)
                {
                    best = Some((r.move_time_s, gains));
                }
            }
        }
    }
    Ok(best.map_or_else(PidGains::default, |b| b.1))
}

/// Table 2 with defaults: `travels_m` at `rope_length_m`, `seeds` plants each.
pub fn compare(
    travels_m: &[f64],
    rope_length_m: f64,
    seeds: u64,
    template: &PlantParams,
) -> Result<CompareReport, CompareError> {
    compare_with(&CompareConfig {
        travels_m: travels_m.to_vec(),
        rope_length_m,
        seeds,
        plant: template.clone(),
        ..CompareConfig::default()
    })
}

/// Table 2 with every setting explicit.
pub fn compare_with(cfg: &CompareConfig) -> Result<CompareReport, CompareError> {
    if cfg.travels_m.iter().any(|t| !t.is_finite() || *t == 0.0) {
        return Err(CompareError::Bad("travels_m"));
    }
    if cfg.seeds == 0 || cfg.seeds > 10_000 {
        return Err(CompareError::Bad("seeds"));
    }
    let mut nominal = cfg.plant.clone();
    nominal.rope_length_m = cfg.rope_length_m;
    let (params, table) =
        commissioned_planner_params(&nominal, cfg.rope_length_m, cfg.v_max_mps, cfg.v_min_mps)?;
    let pid_gains = match cfg.pid_gains {
        Some(g) => g,
        None => tune_pid(&nominal, cfg.rope_length_m, cfg.v_max_mps, &cfg.run)?,
    };
    let mut travels = Vec::with_capacity(cfg.travels_m.len());
    for &travel_m in &cfg.travels_m {
        let mut rep = TravelReport {
            travel_m,
            online: Vec::new(),
            offline: Vec::new(),
            pid: Vec::new(),
        };
        for seed in 0..cfg.seeds {
            let plant_params = varied_plant(&nominal, seed);
            let target_m = plant_params.initial_position_m + travel_m;
            let one = |c: &mut dyn SpeedController| -> Result<RunFigures, CompareError> {
                let mut plant = Plant::new(plant_params.clone())?;
                let r = run_move(c, &mut plant, target_m, cfg.rope_length_m, &cfg.run)?;
                Ok(RunFigures::from(&r))
            };
            rep.online.push(one(&mut Planner::new(params.clone()))?);
            rep.offline
                .push(one(&mut OfflinePlanner::new(cfg.v_max_mps))?);
            rep.pid
                .push(one(&mut PidController::new(cfg.v_max_mps, pid_gains))?);
        }
        travels.push(rep);
    }
    Ok(CompareReport {
        rope_length_m: cfg.rope_length_m,
        seeds: cfg.seeds,
        braking_table: table,
        dead_time_s: params.dead_time_s(),
        pid_gains,
        travels,
    })
}

fn first_three(runs: &[RunFigures]) -> String {
    runs.iter()
        .take(3)
        .map(|r| format!("{:.3}", r.error_m.abs()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A blank line, then a Markdown table's header row and rule.
fn table_head(f: &mut fmt::Formatter<'_>, columns: &[&str]) -> fmt::Result {
    writeln!(f)?;
    writeln!(f, "| {} |", columns.join(" | "))?;
    writeln!(f, "|{}", "---|".repeat(columns.len()))
}

impl fmt::Display for CompareReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Commissioned on the nominal plant at l = {} m: drive delay {:.3} s; braking table {}",
            self.rope_length_m,
            self.dead_time_s,
            self.braking_table
                .iter()
                .map(|(v, d)| format!("{v:.2}→{d:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "Positioning error abs(e) (m), paper Table 2 beside ours (first 3 seeds; median / max over {} seeds):",
            self.seeds
        )?;
        table_head(
            f,
            &[
                "travel",
                "paper online e1",
                "ours online (first 3)",
                "ours online median / max",
                "paper offline e2",
                "ours offline (first 3)",
                "ours offline median / max",
            ],
        )?;
        for t in &self.travels {
            let paper = PAPER_TABLE2
                .iter()
                .find(|p| (p.0 - t.travel_m.abs()).abs() < 1e-9);
            let fmt3 = |v: &[f64; 3]| format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2]);
            let (po, pf) = paper.map_or(("—".to_string(), "—".to_string()), |p| {
                (fmt3(&p.1), fmt3(&p.2))
            });
            let on = summarise(&t.online);
            let off = summarise(&t.offline);
            writeln!(
                f,
                "| {} m | {} | {} | {:.4} / {:.4} | {} | {} | {:.3} / {:.3} |",
                t.travel_m,
                po,
                first_three(&t.online),
                on.median_abs_error_m,
                on.max_abs_error_m,
                pf,
                first_three(&t.offline),
                off.median_abs_error_m,
                off.max_abs_error_m
            )?;
        }
        writeln!(f)?;
        let g = self.pid_gains;
        writeln!(
            f,
            "Time and sway (means over seeds; PID kp {} ki {} kd {}):",
            g.kp, g.ki, g.kd
        )?;
        table_head(
            f,
            &[
                "travel",
                "controller",
                "arrived",
                "median abs(e) (m)",
                "max abs(e) (m)",
                "move time (s)",
                "max sway (°)",
                "residual sway (°)",
            ],
        )?;
        for t in &self.travels {
            for (name, runs) in [
                ("online", &t.online),
                ("offline", &t.offline),
                ("PID", &t.pid),
            ] {
                let s = summarise(runs);
                writeln!(
                    f,
                    "| {} m | {} | {}/{} | {:.4} | {:.4} | {:.2} | {:.2} | {:.3} |",
                    t.travel_m,
                    name,
                    s.arrived,
                    s.runs,
                    s.median_abs_error_m,
                    s.max_abs_error_m,
                    s.mean_time_s,
                    s.mean_max_sway_deg,
                    s.mean_residual_sway_deg
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    /// One 20-seed comparison shared by the tests (it takes a few seconds).
    fn report() -> &'static CompareReport {
        static R: OnceLock<CompareReport> = OnceLock::new();
        R.get_or_init(|| compare(&[6.0, 8.0], 4.0, 20, &PlantParams::default()).expect("compare"))
    }

    fn travel(t: f64) -> &'static TravelReport {
        report()
            .travels
            .iter()
            .find(|r| r.travel_m == t)
            .expect("travel")
    }

    #[test]
    fn online_error_within_5_mm_every_run() {
        for t in [6.0, 8.0] {
            let r = travel(t);
            assert_eq!(r.online.len(), 20);
            for (seed, run) in r.online.iter().enumerate() {
                assert!(run.arrived, "{t} m seed {seed} did not arrive");
                assert!(
                    run.error_m.abs() <= 0.005,
                    "{t} m seed {seed}: error {:.4} m",
                    run.error_m
                );
            }
        }
    }

    #[test]
    fn offline_misses_by_centimetres() {
        for t in [6.0, 8.0] {
            let s = summarise(&travel(t).offline);
            assert!(s.median_abs_error_m >= 0.05, "{t} m: {s:?}");
            assert!(s.median_abs_error_m <= 0.4, "{t} m: {s:?}");
        }
    }

    #[test]
    fn pid_takes_similar_time_with_clearly_more_residual_sway() {
        for t in [6.0, 8.0] {
            let r = travel(t);
            let on = summarise(&r.online);
            let pid = summarise(&r.pid);
            assert!(
                pid.mean_time_s < 1.5 * on.mean_time_s && pid.mean_time_s > 0.5 * on.mean_time_s,
                "{t} m: PID {pid:?} vs online {on:?}"
            );
            assert!(
                pid.mean_residual_sway_deg > 2.0 * on.mean_residual_sway_deg,
                "{t} m: PID {pid:?} vs online {on:?}"
            );
            assert!(pid.mean_max_sway_deg >= 0.95 * on.mean_max_sway_deg);
        }
    }

    #[test]
    fn display_shows_paper_figures_beside_ours() {
        let text = report().to_string();
        assert!(text.contains("0.002, 0.004, 0.003"));
        assert!(text.contains("0.131, 0.095, 0.118"));
        assert!(text.contains("| 8 m | PID |"));
    }

    #[test]
    fn varied_plants_stay_in_range_and_differ() {
        let t = PlantParams::default();
        let a = varied_plant(&t, 1);
        let b = varied_plant(&t, 2);
        assert_ne!(a, b);
        for p in [&a, &b] {
            assert!((0.01..=0.03).contains(&p.load_slip_fraction));
            assert!((p.dead_time_s - t.dead_time_s).abs() <= 0.01);
            assert!(p.validate().is_ok());
        }
        assert_eq!(varied_plant(&t, 3), varied_plant(&t, 3));
    }

    #[test]
    fn bad_settings_are_refused() {
        let p = PlantParams::default();
        assert_eq!(compare(&[6.0], 4.0, 0, &p), Err(CompareError::Bad("seeds")));
        assert_eq!(
            compare(&[f64::NAN], 4.0, 1, &p),
            Err(CompareError::Bad("travels_m"))
        );
    }
}
