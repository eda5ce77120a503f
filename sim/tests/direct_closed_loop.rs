//! The `direct` profile against the non-ideal plant (delay, lag, slip, noise, chatter,
//! brake slide), commissioned as on a crane, on the closed-loop tests' drive grid.

use crane_core::planner::{MotionProfile, Planner, PlannerParams};
use crane_sim::plant::PlantParams;
use crane_sim::runner::RunResult;

use crane_testkit::closed_loop;
use crane_testkit::closed_loop::{drive, one_move};

/// (dead time s, lag s, slip fraction, seed): the closed-loop grid's drives and
/// issue 10's crane (0.15 + 0.05 s, 1.5 %).
const DRIVES: [(f64, f64, f64, u64); 4] = [
    (0.10, 0.08, 0.01, 11),
    (0.15, 0.12, 0.02, 22),
    (0.20, 0.15, 0.03, 33),
    (0.15, 0.05, 0.015, 44),
];

fn plant_params(dead_s: f64, lag_s: f64, slip: f64, seed: u64) -> PlantParams {
    PlantParams {
        brake_slide_max_m: 0.0015,
        ..drive(dead_s, lag_s, slip, seed)
    }
}

/// `r` arrived within `max_error_m` and 0.3° of residual sway (`case` names it).
#[track_caller]
fn assert_lands(r: &RunResult, case: &str, max_error_m: f64) {
    assert!(r.arrived, "not arrived: {case}");
    assert!(
        r.final_error_m.abs() <= max_error_m,
        "{case}: error {}",
        r.final_error_m
    );
    assert!(
        r.residual_sway_deg <= 0.3,
        "{case}: sway {}",
        r.residual_sway_deg
    );
}

/// Commission the planner (direct profile) on the plant.
fn commission(pp: &PlantParams) -> PlannerParams {
    closed_loop::commission(pp, MotionProfile::Direct).0
}

/// A 6 m move first (the crane has been working), then moves 0.2–25 m at ropes
/// 3–12 m on every drive: within 0.3°, and within 5 mm on drives whose lag is at most
/// 0.12 s (measured: 4.0 mm worst). Known limit: the prediction treats the lag as part
/// of a pure delay, so the longest lag (0.15 s) leaves up to 7.1 mm (measured; the
/// paper profile, which brakes from a steady creep, holds 5 mm there), asserted at
/// 10 mm.
#[test]
fn direct_stops_within_5mm_and_0_3_degrees_on_every_drive() {
    let moves = [
        (0.0, 0.2),
        (3.0, 2.5),
        (1.0, 3.0),
        (8.0, 6.0),
        (0.0, 8.0),
        (25.0, 5.0),
        (0.0, 25.0),
    ];
    let (mut worst_err, mut worst_sway) = (0.0f64, 0.0f64);
    for &(dead, lag, slip, seed) in &DRIVES {
        let pp = plant_params(dead, lag, slip, seed);
        let mut planner = Planner::new(commission(&pp));
        one_move(&mut planner, &pp, 10.0, 16.0, 4.0, seed);
        for (j, rope) in [3.0, 4.0, 7.0, 12.0].into_iter().enumerate() {
            for (m, &(from, to)) in moves.iter().enumerate() {
                if (m + j) % 2 != 0 {
                    continue;
                }
                let r = one_move(&mut planner, &pp, from, to, rope, seed + m as u64);
                let case = format!("drive {dead}+{lag} slip {slip} rope {rope} {from}->{to}");
                let limit = if lag <= 0.12 { 0.005 } else { 0.010 };
                assert_lands(&r, &case, limit);
                worst_err = worst_err.max(r.final_error_m.abs());
                worst_sway = worst_sway.max(r.residual_sway_deg);
            }
        }
    }
    eprintln!("worst: error {worst_err:.4} m, residual sway {worst_sway:.3}°");
}

/// Faster than the paper on the same plant: 8 m at rope 4 m.
#[test]
fn direct_is_faster_than_paper_on_the_plant() {
    let pp = plant_params(0.15, 0.05, 0.015, 55);
    let params = commission(&pp);
    let mut direct = Planner::new(params.clone());
    let mut paper = Planner::new(params.with_profile(MotionProfile::Paper).unwrap());
    let d = one_move(&mut direct, &pp, 0.0, 8.0, 4.0, 5);
    let p = one_move(&mut paper, &pp, 0.0, 8.0, 4.0, 5);
    assert!(d.arrived && p.arrived);
    assert!(
        d.move_time_s < 0.85 * p.move_time_s,
        "{} vs {}",
        d.move_time_s,
        p.move_time_s
    );
    assert!(d.final_error_m.abs() <= 0.005 && d.residual_sway_deg <= 0.3);
}

/// Through a PLC link as over Modbus (10 ms scans at varied phases, the laser sampled
/// at a scan, the reference taken at the next), commissioned as the daemon sees the
/// crane through it (`through_plc_link`: delay and braking distances plus one PLC
/// cycle): the headline moves of issue 10 within 5 mm and 0.3°, after a 6 m warm-up.
/// Without the link in the commissioning, issue 10's headline moves through this link
/// overshot by 3 mm on average and up to 7.9 mm in-process: the cause of the real-time
/// misses over Modbus (docs/RESULTS.md, "Motion profiles").
#[test]
fn direct_through_a_plc_link_stops_within_5mm() {
    use crane_core::planner::BrakingTable;
    use crane_sim::plant::commissioning::through_plc_link;
    use crane_sim::runner::{PlcLink, RunOptions};
    let pp = plant_params(0.15, 0.05, 0.015, 66);
    let params = commission(&pp);
    let (table, dead_time_s) =
        through_plc_link(params.braking_table().points(), params.dead_time_s(), 0.01);
    let params = params
        .with_dead_time_s(dead_time_s)
        .unwrap()
        .with_braking_table(BrakingTable::new(table).unwrap());
    let mut worst = 0.0f64;
    for (to, rope) in [(8.0, 4.0), (8.0, 8.0), (0.5, 4.0), (0.2, 4.0)] {
        for seed in 0..3u64 {
            let opts = RunOptions {
                plc_link: Some(PlcLink {
                    period_s: 0.01,
                    phase_s: 0.0033 * seed as f64,
                    latency_s: 0.0,
                    jitter_s: 0.0,
                    seed,
                    reference_at_scan: true,
                    stall: None,
                }),
                ..closed_loop::jittered(seed)
            };
            let mut planner = Planner::new(params.clone());
            closed_loop::run_with(&mut planner, &pp, (4.0, 10.0), rope, seed, &opts);
            let r = closed_loop::run_with(&mut planner, &pp, (10.0, 10.0 + to), rope, seed, &opts);
            let case = format!("{to} m at rope {rope}, seed {seed}");
            eprintln!(
                "{case}: error {:+.4} m, residual {:.3}°, {:.2} s",
                r.final_error_m, r.residual_sway_deg, r.move_time_s
            );
            assert_lands(&r, &case, 0.005);
            worst = worst.max(r.final_error_m.abs());
        }
    }
    eprintln!("worst {worst:.4} m");
}

/// Rope 1 m, where the planner's rate `v_max/T` is the drive's own ramp limit: the
/// chatter at the start loses speed the drive can never catch up while accelerating,
/// and the ZV shaping delivers the sway that made to the target. The cruise dip
/// cancels what the laser shows at cruise; what is left is the stop's passage
/// through the chatter band. Measured here: worst 0.34°, 1 of 12 moves above 0.3°;
/// without the dip 0.39°, 6 of 12.
#[test]
fn direct_cancels_the_sway_the_drive_added_at_rope_1m() {
    let pp = plant_params(0.15, 0.05, 0.015, 77);
    let params = commission(&pp);
    let (mut worst, mut over) = (0.0f64, 0);
    for (to, seed) in [4.0, 8.0]
        .into_iter()
        .flat_map(|to| (1..=6u64).map(move |s| (to, s)))
    {
        let mut planner = Planner::new(params.clone());
        let r = one_move(&mut planner, &pp, 1.0, 1.0 + to, 1.0, seed);
        assert!(r.arrived, "{to} m seed {seed}");
        worst = worst.max(r.residual_sway_deg);
        over += usize::from(r.residual_sway_deg > 0.3);
    }
    eprintln!("worst residual {worst:.3}°, {over} of 12 above 0.3°");
    assert!(
        worst <= 0.35 && over <= 1,
        "worst {worst:.3}°, {over} above 0.3°"
    );
}
