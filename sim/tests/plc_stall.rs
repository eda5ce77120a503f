//! The first move's delay estimate when the PLC's cycle stalls (issue 9): a stall
//! resumes the PLC's cycle at a new phase against the controller's. Timed by the
//! cycle that read it, the laser value's age stepped by up to a cycle in the middle of
//! stage 1's fit window, and one parabola fitted across that step read the vertex
//! 20–60 ms off (crane-sim's first moves that missed 0.3° each had such a stall). Each
//! value is now stamped with when it landed (the runner's PLC link, as the daemon
//! stamps a Modbus write's arrival), so a stall leaves the fit's time axis as it was.
//! In-process, simulated time, fixed seeds: deterministic.

use crane_core::planner::{MotionProfile, Planner};
use crane_sim::plant::PlantParams;
use crane_sim::runner::{PlcLink, PlcStall, RunOptions};

use crane_testkit::closed_loop::{drive, jittered, run_with, table_params};

/// What one first move showed.
#[derive(Debug)]
#[allow(dead_code)] // `stall_s` is read through Debug, in the failure message.
struct FirstMove {
    /// When the stall started, s after the command, and how long it lasted, s.
    stall_s: (f64, f64),
    /// The move's own stage-1 and stage-3 fits (its lesson), s.
    fits_s: (Option<f64>, Option<f64>),
    /// The delay in use after the move, s.
    learned_s: f64,
    error_mm: f64,
    sway_deg: f64,
}

/// The paper's 8 m move at rope 4 m on 0.15 s dead time + 0.05 s lag + 1.5 % slip,
/// configured with the right table but 0.15 s, through a 10 ms PLC link (0.5 ms
/// delivery, reference read at the scans) that stalls `len_s`, `count` times 0.41 s
/// apart, from 1.6–3.6 s (one stall) or 1.5–1.9 s (several; spread over the seeds);
/// seeds 0..10.
fn first_moves(len_s: f64, count: u32) -> Vec<FirstMove> {
    let pp: PlantParams = drive(0.15, 0.05, 0.015, 94);
    let configured = {
        let mut p = Planner::new(table_params(&pp, 0.15, MotionProfile::Paper));
        p.set_learning_enabled(true);
        p
    };
    (0..10u64)
        .map(|seed| {
            let mut planner = configured.clone();
            let at_s = if count > 1 {
                1.5 + 0.0383 * seed as f64
            } else {
                1.6 + 0.2013 * seed as f64
            };
            let stall = PlcStall {
                at_s,
                len_s,
                count,
                every_s: 0.4137,
            };
            let opts = RunOptions {
                plc_link: Some(PlcLink {
                    period_s: 0.01,
                    phase_s: 0.0037 * seed as f64 % 0.01,
                    latency_s: 0.0005,
                    jitter_s: 0.0,
                    seed,
                    reference_at_scan: true,
                    stall: Some(stall),
                }),
                // The daemon's cycles keep a fixed grid (start + k·period).
                cycle_jitter_s: 0.0,
                ..jittered(seed)
            };
            let r = run_with(&mut planner, &pp, (1.0, 9.0), 4.0, 400 + seed, &opts);
            assert!(r.arrived, "seed {seed}: arrived");
            let lesson = planner.take_lesson();
            let m = FirstMove {
                stall_s: (stall.at_s, stall.len_s),
                fits_s: lesson.map_or((None, None), |l| l.measured_delay_s),
                learned_s: planner.delay_in_use_s(),
                error_mm: r.final_error_m * 1e3,
                sway_deg: r.residual_sway_deg,
            };
            eprintln!("seed {seed}: {m:?}");
            m
        })
        .collect()
}

/// The first moves with `count` stalls of 14, 35 and 61 ms (30 moves): how many
/// left more than 0.3° and the largest gap between a move's stage-1 and stage-3 fits
/// (stage 3 had no stall); asserts every move stops within 5 mm with both fits and
/// learns 0.17–0.25 s.
fn judged(count: u32) -> (usize, f64) {
    let moves: Vec<FirstMove> = [0.014, 0.035, 0.061]
        .into_iter()
        .flat_map(|len_s| first_moves(len_s, count))
        .collect();
    let mut swayed = 0;
    let mut gap = 0.0f64;
    for m in &moves {
        let (Some(s1), Some(s3)) = m.fits_s else {
            panic!("both fits: {m:?}");
        };
        assert!(
            m.error_mm.abs() <= 5.0 && (0.17..=0.25).contains(&m.learned_s),
            "{m:?}"
        );
        gap = gap.max((s1 - s3).abs());
        if m.sway_deg > 0.3 {
            swayed += 1;
        }
    }
    eprintln!("{count} stall(s): {swayed} of 30 over 0.3°, stage 1 ≤ {gap:.3} s from stage 3");
    (swayed, gap)
}

/// [`judged`]: no move over 0.3°, stage 1 within 25 ms of stage 3.
fn assert_unspoiled(count: u32) {
    let (swayed, gap) = judged(count);
    assert!(
        swayed == 0 && gap <= 0.025,
        "{swayed} over 0.3°, gap {gap} s"
    );
}

/// One stall of 14–61 ms (the ones measured in crane-sim's missed runs), 30 first
/// moves. Measured with arrival stamps: 0 of 30 over 0.3°, stage 1 within 19 ms of
/// stage 3. Timed by the reading cycle: one parabola 5 of 30 (0.31–0.58°, 44 ms
/// apart), with the one-age-step fit 1 of 30 (0.355°, 28 ms).
#[test]
fn a_plc_stall_in_stage_1_does_not_spoil_the_first_move() {
    assert_unspoiled(1);
}

/// Six stalls 0.41 s apart in stage 1 (crane-sim under load: five PLC cycles of
/// 16–24 ms in the stage 1 of a first move that left 0.40°). Measured with arrival
/// stamps: 0 of 30 over 0.3°, stage 1 within 16 ms of stage 3, as good as one stall.
/// Timed by the reading cycle the age moved several times: 8 of 30 with one
/// parabola (66 ms apart), 9 with the one-age-step fit, 14 with up to 4 steps.
#[test]
fn repeated_plc_stalls_in_stage_1_do_not_spoil_the_first_move() {
    assert_unspoiled(6);
}
