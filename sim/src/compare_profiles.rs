//! Motion profiles side by side: the paper's five stages vs `direct`, against the
//! zero-sway time bound, on seeded simulated plants (in-process, simulated time).
//!
//! Each case commissions the planner on its nominal plant (braking table + drive
//! delay, as on site), then per seed varies the laser noise, the chatter phase and the
//! brake slides. Every measured move follows a 6 m warm-up move of the same planner
//! (a crane that has been working: the speed ratio of the last move is known), the
//! measured one starting with the load at rest.
//!
//! The planner sees the crane through a PLC link as over Modbus ([`PLC_CYCLE_S`]: the
//! laser sampled at the PLC's scans, at a phase that varies with the seed, the
//! reference taken at the next scan), and is commissioned as the daemon sees the crane
//! through it ([`through_plc_link`]).

use std::fmt;

use crate::compare::{commissioned_planner_params, CompareError};
use crate::plant::commissioning::through_plc_link;
use crate::plant::{Plant, PlantParams};
use crate::runner::{run_move, PlcLink, RunOptions};
use crane_core::planner::{sway_period_s, BrakingTable, MotionProfile, Planner, PlannerParams};

/// The PLC's exchange cycle between the simulated crane and the planner, s.
pub const PLC_CYCLE_S: f64 = 0.01;

/// The PLC link of run `seed`: 10 ms scans at a phase that varies with the seed.
fn plc_link(seed: u64) -> PlcLink {
    PlcLink {
        period_s: PLC_CYCLE_S,
        phase_s: (0.0037 * seed as f64) % PLC_CYCLE_S,
        latency_s: 0.0,
        jitter_s: 0.0,
        seed,
        reference_at_scan: true,
        stall: None,
    }
}

/// One point of the envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileCase {
    pub distance_m: f64,
    pub rope_length_m: f64,
    /// Drive dead time of the plant, s.
    pub dead_time_s: f64,
    /// First-order lag of the plant, s.
    pub lag_s: f64,
    /// Load slip fraction of the plant.
    pub slip: f64,
}

/// Figures of one profile over the seeds of one case.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProfileFigures {
    pub mean_time_s: f64,
    pub max_time_s: f64,
    pub max_abs_error_m: f64,
    pub max_residual_deg: f64,
    pub max_sway_deg: f64,
    pub arrived: usize,
    pub runs: usize,
}

/// One row: a case, its bound and both profiles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileRow {
    pub case: ProfileCase,
    /// Issue 10's bound: `d/v_max + T + delay` when a one-period ramp reaches v_max
    /// (`d ≥ v_max·T`), else the ZV-shaped `2·sqrt(d/a0) + T/2 + delay`, a0 = v_max/T.
    pub bound_s: f64,
    pub paper: ProfileFigures,
    pub direct: ProfileFigures,
}

/// The bound of [`ProfileRow::bound_s`] (delay = dead time + lag).
pub fn time_bound_s(distance_m: f64, rope_length_m: f64, v_max_mps: f64, delay_s: f64) -> f64 {
    let t = sway_period_s(rope_length_m);
    if distance_m >= v_max_mps * t {
        distance_m / v_max_mps + t + delay_s
    } else {
        2.0 * (distance_m * t / v_max_mps).sqrt() + 0.5 * t + delay_s
    }
}

/// The default envelope: distances 0.2–25 m, ropes 1–12 m, dead time and slip varied
/// around issue 10's crane (0.15 s dead + 0.05 s lag, 1.5 % slip).
pub fn default_envelope() -> Vec<ProfileCase> {
    let c = |distance_m, rope_length_m, dead_time_s, slip| ProfileCase {
        distance_m,
        rope_length_m,
        dead_time_s,
        lag_s: 0.05,
        slip,
    };
    vec![
        c(0.2, 4.0, 0.15, 0.015),
        c(0.5, 4.0, 0.15, 0.015),
        c(1.0, 2.0, 0.15, 0.015),
        c(2.0, 1.0, 0.15, 0.015),
        c(4.0, 4.0, 0.15, 0.015),
        c(8.0, 4.0, 0.15, 0.015),
        c(8.0, 8.0, 0.15, 0.015),
        c(8.0, 12.0, 0.15, 0.015),
        c(25.0, 6.0, 0.15, 0.015),
        c(8.0, 4.0, 0.10, 0.03),
        c(8.0, 4.0, 0.25, 0.005),
        c(0.5, 4.0, 0.25, 0.03),
        c(0.2, 12.0, 0.10, 0.03),
        c(3.0, 1.0, 0.25, 0.015),
    ]
}

/// The plant of `case` (issue 10's drive: brake slide ≤ 1.5 mm, chatter below 0.08 m/s).
pub fn case_plant(template: &PlantParams, case: &ProfileCase) -> PlantParams {
    PlantParams {
        rope_length_m: case.rope_length_m,
        dead_time_s: case.dead_time_s,
        lag_time_constant_s: case.lag_s,
        load_slip_fraction: case.slip,
        brake_slide_max_m: 0.0015,
        ..template.clone()
    }
}

/// Run every case with `seeds` plants each, both profiles. `template` is the nominal
/// plant (its rope, dead time, lag and slip are replaced by the case's).
pub fn compare_profiles(
    cases: &[ProfileCase],
    seeds: u64,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<Vec<ProfileRow>, CompareError> {
    if seeds == 0 || seeds > 1000 {
        return Err(CompareError::Bad("seeds"));
    }
    let opts = RunOptions {
        cycle_jitter_s: 0.001,
        timeout_s: 200.0,
        ..RunOptions::default()
    };
    let mut rows = Vec::with_capacity(cases.len());
    for case in cases {
        if !(case.distance_m.is_finite() && case.distance_m > 0.0 && case.rope_length_m > 0.0) {
            return Err(CompareError::Bad("case"));
        }
        let (nominal, per_profile) =
            commissioned_per_profile(case, template, v_max_mps, v_min_mps)?;
        let mut figures = [ProfileFigures::default(); 2];
        for (fig, params) in figures.iter_mut().zip(&per_profile) {
            for seed in 0..seeds {
                let opts = RunOptions {
                    plc_link: Some(plc_link(seed)),
                    jitter_seed: seed,
                    ..opts.clone()
                };
                let r = one_case_run(params, &nominal, case, seed, &opts)?;
                fig.runs += 1;
                fig.arrived += usize::from(r.arrived);
                fig.mean_time_s += r.move_time_s / seeds as f64;
                fig.max_time_s = fig.max_time_s.max(r.move_time_s);
                fig.max_abs_error_m = fig.max_abs_error_m.max(r.final_error_m.abs());
                fig.max_residual_deg = fig.max_residual_deg.max(r.residual_sway_deg);
                fig.max_sway_deg = fig.max_sway_deg.max(r.max_sway_deg);
            }
        }
        rows.push(ProfileRow {
            case: *case,
            bound_s: time_bound_s(
                case.distance_m,
                case.rope_length_m,
                v_max_mps,
                case.dead_time_s + case.lag_s,
            ),
            paper: figures[0],
            direct: figures[1],
        });
    }
    Ok(rows)
}

/// Length of the warm-up move before each measured move, m.
pub const WARM_UP_M: f64 = 6.0;

/// The case's crane and the planner commissioned on it (table at 4 m), once per
/// profile: paper, direct.
fn commissioned_per_profile(
    case: &ProfileCase,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<(PlantParams, [PlannerParams; 2]), CompareError> {
    let nominal = case_plant(template, case);
    let (params, table) = commissioned_planner_params(&nominal, 4.0, v_max_mps, v_min_mps)?;
    let (table, dead_time_s) = through_plc_link(&table, params.dead_time_s(), PLC_CYCLE_S);
    let params = params
        .with_dead_time_s(dead_time_s)?
        .with_braking_table(BrakingTable::new(table)?);
    let with = |profile| params.clone().with_profile(profile);
    Ok((
        nominal,
        [with(MotionProfile::Paper)?, with(MotionProfile::Direct)?],
    ))
}

/// Warm-up move, then the measured move; returns the measured move.
fn one_case_run(
    params: &PlannerParams,
    nominal: &PlantParams,
    case: &ProfileCase,
    seed: u64,
    opts: &RunOptions,
) -> Result<crate::runner::RunResult, CompareError> {
    let start = 30.0;
    let plant_at = |x: f64| {
        Plant::new(PlantParams {
            seed: nominal.seed.wrapping_add(seed.wrapping_mul(7919)),
            laser_noise_sigma_m: nominal.laser_noise_sigma_m
                * (0.6 + 0.8 * ((seed % 5) as f64 / 4.0)),
            initial_position_m: x,
            ..nominal.clone()
        })
    };
    // The warm-up (6 m, so the drive's speed ratio is learned) runs on its own plant
    // so that the measured move starts with the load at rest.
    let mut planner = Planner::new(params.clone());
    let mut warm = plant_at(start - WARM_UP_M)?;
    run_move(&mut planner, &mut warm, start, case.rope_length_m, opts)?;
    let mut plant = plant_at(start)?;
    Ok(run_move(
        &mut planner,
        &mut plant,
        start + case.distance_m,
        case.rope_length_m,
        opts,
    )?)
}

/// One traced run per profile (paper, direct) of `case`, seed 0, after the warm-up.
pub fn profile_traces(
    case: &ProfileCase,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<[Vec<crate::runner::TraceRow>; 2], CompareError> {
    let (nominal, per_profile) = commissioned_per_profile(case, template, v_max_mps, v_min_mps)?;
    let opts = RunOptions {
        record_trace: true,
        timeout_s: 200.0,
        plc_link: Some(plc_link(0)),
        ..RunOptions::default()
    };
    let mut out = [Vec::new(), Vec::new()];
    for (slot, params) in out.iter_mut().zip(&per_profile) {
        let r = one_case_run(params, &nominal, case, 0, &opts)?;
        *slot = r.trace.unwrap_or_default();
    }
    Ok(out)
}

/// Issue 10's headline moves on its crane (0.15 s dead + 0.05 s lag, 1.5 % slip).
pub fn headline_cases() -> Vec<ProfileCase> {
    [(8.0, 4.0), (8.0, 8.0), (25.0, 6.0), (0.5, 4.0), (0.2, 4.0)]
        .map(|(distance_m, rope_length_m)| ProfileCase {
            distance_m,
            rope_length_m,
            dead_time_s: 0.15,
            lag_s: 0.05,
            slip: 0.015,
        })
        .to_vec()
}

/// A Markdown table of `rows`.
pub struct ProfileTable<'a>(pub &'a [ProfileRow]);

impl fmt::Display for ProfileTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| d (m) | rope (m) | dead+lag (s) | slip | bound (s) | paper time (s) | paper max abs(e) (mm) | paper residual (°) | direct time (s) | direct / bound | direct max abs(e) (mm) | direct residual (°) | direct max sway (°) | arrived p/d |"
        )?;
        writeln!(
            f,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )?;
        for r in self.0 {
            let c = &r.case;
            writeln!(
                f,
                "| {} | {} | {:.2}+{:.2} | {:.1} % | {:.2} | {:.2} | {:.1} | {:.3} | {:.2} (max {:.2}) | {:.3} | {:.1} | {:.3} | {:.2} | {}/{} {}/{} |",
                c.distance_m,
                c.rope_length_m,
                c.dead_time_s,
                c.lag_s,
                100.0 * c.slip,
                r.bound_s,
                r.paper.mean_time_s,
                1e3 * r.paper.max_abs_error_m,
                r.paper.max_residual_deg,
                r.direct.mean_time_s,
                r.direct.max_time_s,
                r.direct.mean_time_s / r.bound_s,
                1e3 * r.direct.max_abs_error_m,
                r.direct.max_residual_deg,
                r.direct.max_sway_deg,
                r.paper.arrived,
                r.paper.runs,
                r.direct.arrived,
                r.direct.runs,
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_matches_issue_10() {
        let b = |d, l| time_bound_s(d, l, 1.0, 0.2);
        assert!((b(8.0, 4.0) - 12.21).abs() < 0.01, "{}", b(8.0, 4.0));
        assert!((b(0.5, 4.0) - 5.04).abs() < 0.01, "{}", b(0.5, 4.0));
        assert!((b(0.2, 4.0) - 3.99).abs() < 0.01, "{}", b(0.2, 4.0));
    }
}
