//! One case's planner set-up and moves: the planner parameters per profile
//! ([`Setup`]), the seeded plants, the warm-up, single moves and chains.

use crane_core::planner::{BrakingTable, MotionProfile, Planner, PlannerParams, SpeedController};

use super::{case_plant, Moves, ProfileCase, Setup, PLC_CYCLE_S, WARM_UP_M};
use crate::compare::{commissioned_planner_params, CompareError, RunFigures};
use crate::plant::commissioning::through_plc_link;
use crate::plant::{Plant, PlantParams};
use crate::runner::{run_move, PlcLink, RunError, RunOptions, RunResult, TraceRow};

/// Rope length every case's braking table is measured at, m: commissioning on site
/// measures one table at one rope, and the planner scales it to the rope of a move.
const TABLE_ROPE_M: f64 = 4.0;

/// Where a single measured move starts, m: far enough from 0 that the warm-up before
/// it fits.
const START_M: f64 = 30.0;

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

/// The case's crane and its planner parameters, once per profile: paper, direct.
///
/// Both set-ups use the same braking table — the one commissioning measures on the
/// plant, as the daemon sees it through the PLC link (each `d_b` plus `v_b`·cycle) —
/// so that they differ only in the delay: commissioned, the measured one (plus the
/// cycle); by the book, the configured one, kept as `--commission-keep-dead-time`
/// keeps it.
pub(super) fn configured_per_profile(
    case: &ProfileCase,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<(PlantParams, [PlannerParams; 2]), CompareError> {
    let nominal = case_plant(template, case);
    let (params, table) =
        commissioned_planner_params(&nominal, TABLE_ROPE_M, v_max_mps, v_min_mps)?;
    let (table, seen_dead_time_s) = through_plc_link(&table, params.dead_time_s(), PLC_CYCLE_S);
    let dead_time_s = case.configured_dead_time_s().unwrap_or(seen_dead_time_s);
    let params = params
        .with_dead_time_s(dead_time_s)?
        .with_braking_table(BrakingTable::new(table)?);
    let with = |profile| params.clone().with_profile(profile);
    Ok((
        nominal,
        [with(MotionProfile::Paper)?, with(MotionProfile::Direct)?],
    ))
}

/// The nominal plant of seed `seed`, at rest at `position_m`: its own noise, chatter
/// phases and slides, the laser σ varied ×0.6–1.4.
fn seeded_plant(nominal: &PlantParams, seed: u64, position_m: f64) -> Result<Plant, CompareError> {
    Ok(Plant::new(PlantParams {
        seed: nominal.seed.wrapping_add(seed.wrapping_mul(7919)),
        laser_noise_sigma_m: nominal.laser_noise_sigma_m * (0.6 + 0.8 * ((seed % 5) as f64 / 4.0)),
        initial_position_m: position_m,
        ..nominal.clone()
    })?)
}

/// Where the measured moves of `case` start, and their targets.
fn start_and_targets(case: &ProfileCase) -> (f64, Vec<f64>) {
    match case.moves {
        Moves::One => (START_M, vec![START_M + case.distance_m]),
        Moves::Chain { count, from_m, .. } => {
            let targets = (0..count)
                .map(|k| {
                    if k % 2 == 0 {
                        from_m + case.distance_m
                    } else {
                        from_m
                    }
                })
                .collect();
            (from_m, targets)
        }
    }
}

/// The measured moves of `case` on seed `seed` with the planner `params`: one result
/// per move (a chain's up to its first move that did not arrive). A commissioned case
/// first runs the warm-up to the start on a plant of its own, so that the measured
/// move starts with the load at rest.
pub(super) fn case_runs(
    params: &PlannerParams,
    nominal: &PlantParams,
    case: &ProfileCase,
    seed: u64,
    opts: &RunOptions,
) -> Result<Vec<RunResult>, CompareError> {
    let opts = RunOptions {
        plc_link: Some(plc_link(seed)),
        jitter_seed: seed,
        ..opts.clone()
    };
    let (start_m, targets_m) = start_and_targets(case);
    let rope_m = case.rope_length_m;
    let mut planner = Planner::new(params.clone());
    if matches!(case.setup, Setup::Commissioned) {
        let mut warm = seeded_plant(nominal, seed, start_m - WARM_UP_M)?;
        run_move(&mut planner, &mut warm, start_m, rope_m, &opts)?;
    }
    let mut plant = seeded_plant(nominal, seed, start_m)?;
    Ok(match case.moves {
        Moves::One => vec![run_move(
            &mut planner,
            &mut plant,
            targets_m[0],
            rope_m,
            &opts,
        )?],
        Moves::Chain { gap_s, .. } => {
            run_chain(&mut planner, &mut plant, &targets_m, rope_m, gap_s, &opts)?
        }
    })
}

/// Consecutive moves to `targets_m` on the same plant and controller, each started
/// `gap_s` after the previous one arrived: [`run_move`] with `gap_s` as its settle
/// time, during which the plant runs on under the controller, so the next move starts
/// with the load still swinging from the last. Each move's error and residual sway are
/// therefore taken as the next move starts.
///
/// Stops after the first move that did not arrive (a controller that has not arrived
/// takes no new move). The PLC link's scans stay on one grid across the moves (each
/// move's phase is the grid's, seen from its start) and the cycle jitter's seed
/// changes per move; a recorded trace's times run from the chain's start.
pub fn run_chain(
    controller: &mut dyn SpeedController,
    plant: &mut Plant,
    targets_m: &[f64],
    rope_length_m: f64,
    gap_s: f64,
    opts: &RunOptions,
) -> Result<Vec<RunResult>, RunError> {
    let t0_s = plant.time_s();
    let mut out = Vec::with_capacity(targets_m.len());
    for (k, &target_m) in targets_m.iter().enumerate() {
        let since_s = plant.time_s() - t0_s;
        let move_opts = RunOptions {
            settle_s: gap_s,
            jitter_seed: opts.jitter_seed.wrapping_add(k as u64),
            plc_link: opts.plc_link.map(|l| PlcLink {
                phase_s: (l.phase_s - since_s).rem_euclid(l.period_s),
                ..l
            }),
            ..opts.clone()
        };
        let mut r = run_move(controller, plant, target_m, rope_length_m, &move_opts)?;
        if let Some(rows) = r.trace.as_mut() {
            rows.iter_mut().for_each(|row| row.t_s += since_s);
        }
        let arrived = r.arrived;
        out.push(r);
        if !arrived {
            break;
        }
    }
    Ok(out)
}

/// The worst of a case's measured moves (one, or a chain's): the longest time, the
/// largest error (signed), sway and residual sway, arrived only if every move did.
pub(super) fn worst_move(runs: &[RunResult]) -> RunFigures {
    let first = RunFigures {
        error_m: 0.0,
        move_time_s: 0.0,
        max_sway_deg: 0.0,
        residual_sway_deg: 0.0,
        arrived: !runs.is_empty(),
    };
    runs.iter()
        .map(RunFigures::from)
        .fold(first, |w, r| RunFigures {
            error_m: if r.error_m.abs() > w.error_m.abs() || r.error_m.is_nan() {
                r.error_m
            } else {
                w.error_m
            },
            move_time_s: super::worst(w.move_time_s, r.move_time_s),
            max_sway_deg: super::worst(w.max_sway_deg, r.max_sway_deg),
            residual_sway_deg: super::worst(w.residual_sway_deg, r.residual_sway_deg),
            arrived: w.arrived && r.arrived,
        })
}

/// One traced run per profile (paper, direct) of `case`, seed 0, set up as the case
/// says (a chain's moves one after the other, times from its start).
pub fn profile_traces(
    case: &ProfileCase,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<[Vec<TraceRow>; 2], CompareError> {
    let (nominal, per_profile) = configured_per_profile(case, template, v_max_mps, v_min_mps)?;
    let opts = RunOptions {
        record_trace: true,
        timeout_s: 200.0,
        ..RunOptions::default()
    };
    let mut out = [Vec::new(), Vec::new()];
    for (slot, params) in out.iter_mut().zip(&per_profile) {
        *slot = case_runs(params, &nominal, case, 0, &opts)?
            .into_iter()
            .flat_map(|r| r.trace.unwrap_or_default())
            .collect();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare_profiles::chained_case;

    /// Two moves of a chain: the second starts where and as the first left the plant
    /// (one cycle later, same position and sway), a gap after the first arrived.
    #[test]
    fn a_chain_runs_on_one_plant_each_move_a_gap_after_the_last() {
        let case = ProfileCase {
            distance_m: 2.0,
            moves: Moves::Chain {
                count: 2,
                from_m: 0.5,
                gap_s: 1.0,
            },
            ..chained_case()
        };
        let (nominal, [_, direct]) =
            configured_per_profile(&case, &PlantParams::default(), 1.0, 0.1).expect("set up");
        let opts = RunOptions {
            record_trace: true,
            ..RunOptions::default()
        };
        let runs = case_runs(&direct, &nominal, &case, 1, &opts).expect("chain");
        assert_eq!(runs.len(), 2);
        assert!(runs.iter().all(|r| r.arrived));
        let trace = |k: usize| runs[k].trace.as_deref().expect("trace");
        let (last, next) = (trace(0).last().expect("row"), trace(1)[0]);
        let gap_s = next.t_s - runs[0].move_time_s;
        assert!(
            (gap_s - 1.0).abs() < 0.02,
            "next move {gap_s} s after arrival"
        );
        assert!(next.t_s - last.t_s < 0.012, "{} → {}", last.t_s, next.t_s);
        assert!((next.position_m - last.position_m).abs() < 1e-3);
        assert!((next.sway_deg - last.sway_deg).abs() < 0.01);
        assert!(
            next.position_m > 2.0,
            "the second move starts at the first's target"
        );
        let w = worst_move(&runs);
        assert_eq!(w.move_time_s, runs[0].move_time_s.max(runs[1].move_time_s));
        assert!(w.arrived);
    }
}
