//! The first move's delay estimate when the PLC's cycle stalls (issue 9): a stall
//! resumes the PLC's cycle at a new phase against the controller's, so the laser
//! value's age, as the controller stamps it, steps by up to a cycle in the middle of
//! stage 1's fit window. One parabola fitted across that step reads the vertex 20–60 ms
//! off (crane-sim's first moves that missed 0.3° each had such a stall). In-process,
//! simulated time, fixed seeds: deterministic.

use crane_core::planner::{MotionProfile, Planner};
use crane_sim::plant::PlantParams;
use crane_sim::runner::{PlcLink, PlcStall, RunOptions};

#[path = "common/closed_loop.rs"]
mod closed_loop;
use closed_loop::{drive, jittered, run_with, table_params};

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
/// delivery, reference read at the scans) that stalls `len_s` once at
/// 1.6–3.6 s (spread over the seeds); seeds 0..10.
fn first_moves(len_s: f64) -> Vec<FirstMove> {
    let pp: PlantParams = drive(0.15, 0.05, 0.015, 94);
    let configured = {
        let mut p = Planner::new(table_params(&pp, 0.15, MotionProfile::Paper));
        p.set_learning_enabled(true);
        p
    };
    (0..10u64)
        .map(|seed| {
            let mut planner = configured.clone();
            let stall = PlcStall {
                at_s: 1.6 + 0.2 * seed as f64 + 0.0013 * seed as f64,
                len_s,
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

/// Stalls of 14–61 ms (the ones measured in crane-sim's missed runs), 30 first moves:
/// each stops within 5 mm and learns 0.17–0.25 s, its stage-1 fit agrees with its
/// stage-3 fit (no stall there) within 35 ms, and at most 1 leaves more than 0.3°.
/// Measured: 1 of 30 over 0.3° (0.355°: a step the fit did not take), stage 1 within
/// 28 ms of stage 3. One parabola (before the age-step fit): 5 of 30 over 0.3°
/// (0.31–0.58°), 44 ms apart.
#[test]
fn a_plc_stall_in_stage_1_does_not_spoil_the_first_move() {
    let mut bad = Vec::new();
    let mut swayed = 0;
    for len_s in [0.014, 0.035, 0.061] {
        for m in first_moves(len_s) {
            let agree = match m.fits_s {
                (Some(s1), Some(s3)) => (s1 - s3).abs() <= 0.035,
                _ => false,
            };
            if m.sway_deg > 0.3 {
                swayed += 1;
            }
            if !(agree && m.error_mm.abs() <= 5.0 && (0.17..=0.25).contains(&m.learned_s)) {
                bad.push(m);
            }
        }
    }
    assert!(bad.is_empty(), "{} of 30 missed: {bad:#?}", bad.len());
    assert!(swayed <= 1, "{swayed} of 30 first moves left > 0.3°");
}
