//! The online planner against the non-ideal plant (delay, lag, slip, noise, chatter,
//! brake slide), configured as on a crane: braking table and drive delay measured by
//! the commissioning helpers at the table rope length. The learning tests (issue 9)
//! configure the planner wrongly on purpose and let it learn the crane.

use crane_core::planner::{MotionProfile, Planner, PlannerParams};
use crane_sim::plant::commissioning::measure_braking_table;
use crane_sim::plant::PlantParams;
use crane_sim::runner::{PlcLink, RunOptions};

use crane_testkit::closed_loop;
use crane_testkit::closed_loop::{drive, jittered, one_move, planner_with_table, run_with};
use crane_testkit::envelope::{envelope, print_envelope, worse};

/// Drive variants spanning the brief: (dead time s, lag s, slip fraction, seed).
const DRIVES: [(f64, f64, f64, u64); 3] = [
    (0.10, 0.08, 0.01, 11),
    (0.15, 0.12, 0.02, 22),
    (0.20, 0.15, 0.03, 33),
];

fn plant_params(dead_s: f64, lag_s: f64, slip: f64, seed: u64, chatter: bool) -> PlantParams {
    PlantParams {
        chatter_amplitude_mps: if chatter {
            PlantParams::default().chatter_amplitude_mps
        } else {
            0.0
        },
        ..drive(dead_s, lag_s, slip, seed)
    }
}

/// Commission the planner (paper profile) on the plant: measured table and delay.
fn commission(pp: &PlantParams) -> (PlannerParams, f64) {
    closed_loop::commission(pp, MotionProfile::Paper)
}

const MOVES: [(f64, f64); 10] = [
    (0.0, 0.5),
    (3.0, 2.5),
    (1.0, 3.0),
    (8.0, 6.0),
    (0.0, 8.0),
    (10.0, 2.0),
    (0.0, 20.0),
    (25.0, 5.0),
    (0.0, 40.0),
    (40.0, 0.0),
];

/// Runs the grid; returns the worst |error| and residual sway.
fn grid(chatter: bool, max_error_m: f64) -> (f64, f64) {
    let (mut worst_err, mut worst_sway) = (0.0f64, 0.0f64);
    for (i, &(dead, lag, slip, seed)) in DRIVES.iter().enumerate() {
        let pp = plant_params(dead, lag, slip, seed, chatter);
        let (params, delay) = commission(&pp);
        eprintln!(
            "drive {i}: τ {dead} lag {lag} slip {slip} → measured delay {delay:.4} s, table {:?}",
            params.braking_table().points()
        );
        // One planner per drive, as on the crane (it keeps its slip estimate between
        // moves). Every drive sees every rope length; the moves rotate over the grid.
        let mut planner = Planner::new(params.clone());
        for (j, rope) in [2.0, 4.0, 7.0, 10.0].into_iter().enumerate() {
            for (m, &(from, to)) in MOVES.iter().enumerate() {
                if (m + i + j) % 3 != 0 && !(i == 1 && j == 1) {
                    continue;
                }
                let r = one_move(&mut planner, &pp, from, to, rope, seed + m as u64);
                let case = format!("drive {i} rope {rope} {from}->{to}");
                assert!(r.arrived, "not arrived: {case}");
                worst_err = worst_err.max(r.final_error_m.abs());
                worst_sway = worst_sway.max(r.residual_sway_deg);
                let e = r.final_error_m;
                assert!(e.abs() <= max_error_m, "{case}: error {e}");
                let sway = r.residual_sway_deg;
                assert!(sway <= 0.5, "{case}: sway {sway}°");
            }
        }
    }
    eprintln!("worst: error {worst_err:.4} m, residual sway {worst_sway:.3}°");
    (worst_err, worst_sway)
}

/// The brief's figures on the plant with everything but the low-speed chatter.
#[test]
fn stops_within_5mm_and_half_a_degree_across_ropes_and_moves() {
    grid(false, 0.005);
}

/// With the plant's default chatter (stick-slip of 0.02 m/s at 2.5 Hz while the
/// delayed reference is inside (0, 0.08) m/s) the brake ramp crosses the band
/// after the last laser-based switch; the stop still holds 5 mm (measured worst
/// 3.9 mm, 0.26°).
#[test]
fn chattering_plant_still_stops_within_5mm() {
    grid(true, 0.005);
}

#[test]
fn dead_time_20_percent_off_stays_within_8mm() {
    let pp = plant_params(0.15, 0.12, 0.02, 44, true);
    let (params, delay) = commission(&pp);
    let (mut worst, mut worst_sway) = (0.0f64, 0.0f64);
    for factor in [0.8, 1.2] {
        let mut planner = Planner::new(params.clone().with_dead_time_s(delay * factor).unwrap());
        let moves = [(0.0, 8.0), (25.0, 5.0), (3.0, 2.5), (1.0, 3.0)];
        for (m, &(from, to)) in moves.iter().enumerate() {
            for rope in [2.0, 10.0] {
                let r = one_move(&mut planner, &pp, from, to, rope, 100 + m as u64);
                assert!(r.arrived);
                worst = worst.max(r.final_error_m.abs());
                worst_sway = worst_sway.max(r.residual_sway_deg);
                let e = r.final_error_m;
                assert!(e.abs() <= 0.008, "×{factor} rope {rope} {from}->{to}: {e}");
            }
        }
    }
    eprintln!("dead time ±20 %: worst error {worst:.4} m, residual sway {worst_sway:.3}°");
}

/// Paper Table 2 and the PID comparison on the same plant: the offline planner
/// misses by centimetres, the PID sways, the online planner does neither.
#[test]
fn baselines_on_the_plant() {
    use crane_core::planner::{OfflinePlanner, PidController, PidGains};
    let pp = plant_params(0.15, 0.12, 0.02, 55, true);
    let (params, _) = commission(&pp);
    let mut online = Planner::new(params);
    for d in [6.0, 8.0] {
        let on = one_move(&mut online, &pp, 0.0, d, 4.0, 7);
        let mut offline = OfflinePlanner::new(1.0);
        let off = run_with(&mut offline, &pp, (0.0, d), 4.0, 7, &RunOptions::default());
        eprintln!(
            "{d} m: online {:+.4} m, offline {:+.4} m",
            on.final_error_m, off.final_error_m
        );
        assert!(on.final_error_m.abs() <= 0.010);
        assert!(off.final_error_m.abs() >= 0.05, "{}", off.final_error_m);
    }
    let on = one_move(&mut online, &pp, 0.0, 4.0, 4.0, 8);
    let mut pid = PidController::new(1.0, PidGains::default());
    let p = run_with(&mut pid, &pp, (0.0, 4.0), 4.0, 8, &RunOptions::default());
    eprintln!(
        "4 m: online {:.1} s {:.3}°, PID {:.1} s {:.3}° (arrived {})",
        on.move_time_s, on.residual_sway_deg, p.move_time_s, p.residual_sway_deg, p.arrived
    );
    assert!(p.residual_sway_deg > 3.0 * on.residual_sway_deg);
}

/// The paper's 8 m move at l = 4 m on the plant's ideal variant (nonlinear pendulum,
/// no delay/slip/noise): the profile itself leaves no sway.
#[test]
fn paper_move_on_the_ideal_plant() {
    let pp = PlantParams::ideal(4.0);
    let (params, delay) = commission(&pp);
    let mut planner = Planner::new(params);
    let r = one_move(&mut planner, &pp, 0.0, 8.0, 4.0, 1);
    eprintln!(
        "ideal plant: delay {delay:.4} s, error {:+.5} m, residual {:.4}°",
        r.final_error_m, r.residual_sway_deg
    );
    assert!(r.residual_sway_deg < 0.05, "{}", r.residual_sway_deg);
    assert!(r.final_error_m.abs() < 0.002);
}

// ---- Learning the crane (issue 9) ----

/// The embedded default's axis (the paper's Table 1, dead time 0.15 s).
fn paper_default_planner(learning: bool) -> Planner {
    let cfg = crane_core::config::Config::default();
    let axis = cfg.axes.iter().find(|a| a.name == "trolley").unwrap();
    assert_eq!(axis.planner.profile(), MotionProfile::Paper);
    let mut p = Planner::new(axis.planner.clone());
    p.set_learning_enabled(learning);
    p
}

/// 0.15 s dead time + 0.05 s lag + 1.5 % slip: 0.20 s effective delay.
fn lagging_crane(seed: u64) -> PlantParams {
    drive(0.15, 0.05, 0.015, seed)
}

#[test]
fn learning_gets_the_first_move_right_on_a_drive_with_unlisted_lag() {
    let pp = lagging_crane(91);
    for learning in [false, true] {
        let mut planner = planner_with_table(&pp, 0.15, learning);
        let r = one_move(&mut planner, &pp, 0.0, 8.0, 4.0, 5);
        let lesson = planner.take_lesson();
        eprintln!(
            "learning {learning}: delay in use {:.4} s, lesson {lesson:?}",
            planner.delay_in_use_s()
        );
        assert!(r.arrived);
        if learning {
            assert!(r.residual_sway_deg <= 0.3, "{}°", r.residual_sway_deg);
            assert!(r.final_error_m.abs() <= 0.005, "{}", r.final_error_m);
            let d = planner.delay_in_use_s();
            assert!((0.17..=0.25).contains(&d), "learned {d}");
            let lesson = lesson.expect("the move taught");
            assert_eq!(lesson.moves, 1);
            assert!(lesson.measured_braking_m.is_some());
        } else {
            // Today's: the creep is short by the unlisted lag.
            assert!(r.residual_sway_deg > 0.5, "{}°", r.residual_sway_deg);
        }
    }
}

#[test]
fn learning_converges_from_the_paper_table_on_a_crane_braking_twice_as_far() {
    let pp = lagging_crane(92);
    let real = measure_braking_table(&pp, &[0.1], 4.0, 1.0).unwrap()[0].1;
    eprintln!("real d_b(0.1) = {real:.4} m vs the table's 0.020 m");
    assert!((1.7..=2.5).contains(&(real / 0.020)), "{real}");
    let mut planner = paper_default_planner(true);
    let mut from = 0.5;
    for m in 0..6 {
        let to = if from == 0.5 { 8.5 } else { 0.5 };
        let r = one_move(&mut planner, &pp, from, to, 4.0, 200 + m);
        let lesson = planner.take_lesson();
        eprintln!("move {}: lesson {lesson:?}", m + 1);
        assert!(r.arrived);
        if m >= 2 {
            assert!(
                r.final_error_m.abs() <= 0.005,
                "move {}: {}",
                m + 1,
                r.final_error_m
            );
            assert!(
                r.residual_sway_deg <= 0.3,
                "move {}: {}°",
                m + 1,
                r.residual_sway_deg
            );
        }
        from = to;
    }
}

/// A sample of the envelope (every 7th crane, four ropes, four moves), learning on
/// against learning off (today's planner) on the same plants. Asserted: every move
/// arrives and **no move is worse than today's** ([`worse`]: by error beyond 5 mm and
/// today's + 1 mm, or by sway beyond 0.3° and today's + 0.05°), at every rope,
/// including 1 m, where a0 = v_max/t1 meets the drive's 0.5 m/s² ramp limit and 5 ms
/// of delay error are 0.15° (the delay weighting of `estimate::delay` keeps a right
/// config there); and the mean sway at 1 m is lower with learning.
#[test]
fn learning_is_never_worse_than_today_across_a_sample_of_the_envelope() {
    let cases = envelope(7, &[1.0, 2.0, 4.0, 12.0], &[0.3, 2.0, 8.0, 25.0], 0);
    let (_, _, m_on, m_off) = print_envelope(&cases);
    for (c, rows) in &cases {
        for (rope, d, on, off) in rows {
            assert!(
                on.arrived && !worse(on, off),
                "{c:?} rope {rope} d {d}: on {on:?} off {off:?}"
            );
        }
    }
    assert!(m_on <= m_off, "{m_on} vs {m_off}");
}

/// The first-move figure with the laser delivered as over Modbus: a PLC sampling every
/// 10 ms at its own phase, each value arriving 5–25 ms later (so the planner now and
/// then sees one twice or skips one).
#[test]
fn learning_gets_the_first_move_right_through_a_jittery_plc_link() {
    // 5–25 ms random delivery, 10 ms PLC cycle.
    first_moves_through_a_link(0.01, 0.005, 0.02, 0.3);
}

/// The PLC's clock drifts 0.1 % against the controller's (two independent clocks): the
/// value's age, timed by the reading cycle, swept across a control-cycle boundary during
/// stage 1, a one-cycle step that biased stage 1's vertex by up to ~25 ms (worst
/// 0.22–0.36° over session 5's changes). Timed by their landing (arrival stamps), the
/// values keep their time: measured 10/10 learned, worst 0.169°.
#[test]
fn learning_gets_the_first_move_right_with_a_drifting_plc_clock() {
    first_moves_through_a_link(0.01001, 0.003, 0.0, 0.3);
}
/// A PLC link sampling every `period_s` at a seeded phase, each value `latency_s` +
/// U(0, `jitter_s`) late, the reference taken at once, no stall.
fn plc_link(period_s: f64, latency_s: f64, jitter_s: f64, seed: u64) -> PlcLink {
    PlcLink {
        period_s,
        phase_s: 0.0037 * seed as f64 % 0.01,
        latency_s,
        jitter_s,
        seed,
        reference_at_scan: false,
        stall: None,
    }
}

fn first_moves_through_a_link(period_s: f64, latency_s: f64, jitter_s: f64, max_sway: f64) {
    let pp = lagging_crane(93);
    let table = planner_with_table(&pp, 0.15, true);
    let (mut learned, mut worst_err, mut worst_sway) = (0, 0.0f64, 0.0f64);
    for seed in 0..10u64 {
        let mut planner = table.clone();
        let opts = RunOptions {
            plc_link: Some(plc_link(period_s, latency_s, jitter_s, seed)),
            ..jittered(seed)
        };
        let r = run_with(&mut planner, &pp, (0.0, 8.0), 4.0, 300 + seed, &opts);
        let d = planner.delay_in_use_s();
        eprintln!(
            "seed {seed}: err {:+.4} m residual {:.3}° delay {d:.4} s",
            r.final_error_m, r.residual_sway_deg
        );
        if (0.17..=0.25).contains(&d) {
            learned += 1;
        }
        worst_err = worst_err.max(r.final_error_m.abs());
        worst_sway = worst_sway.max(r.residual_sway_deg);
    }
    eprintln!("learned {learned}/10, worst {worst_err:.4} m {worst_sway:.3}°");
    assert!(learned >= 9, "learned the delay in {learned}/10");
    assert!(
        worst_err <= 0.005 && worst_sway <= max_sway,
        "{worst_err} {worst_sway}"
    );
}

/// At rope 1 m the planner's a0 = v_max/t1 = 0.4985 m/s² meets the drive's 0.5 m/s²
/// ramp limit: speed lost in the chatter band at the start of stage 1 is not made up
/// before the cruise, so stage 1 reads the delay long (20–45 ms on some moves). The
/// lesson takes stage 3's delay, and the next move uses it: on a drive whose
/// configured dead time is 0.05 s short, the second move at 1 m leaves what a right
/// configuration leaves, where today's planner leaves > 1.5°.
#[test]
fn at_the_drive_ramp_limit_the_delay_comes_from_stage_3() {
    let pp = drive(0.25, 0.05, 0.015, 41);
    let mut on = planner_with_table(&pp, 0.25, true);
    let mut off = planner_with_table(&pp, 0.25, false);
    let mut stage1_long = 0;
    for (m, (from, to)) in [(0.0, 8.0), (8.0, 0.0), (0.0, 8.0), (8.0, 0.0)]
        .into_iter()
        .enumerate()
    {
        let r_on = one_move(&mut on, &pp, from, to, 1.0, 40 + m as u64);
        let r_off = one_move(&mut off, &pp, from, to, 1.0, 40 + m as u64);
        let lesson = on.take_lesson().expect("the move taught");
        eprintln!("move {}: {lesson:?}", m + 1);
        assert!(r_on.arrived && r_on.final_error_m.abs() <= 0.005);
        let (stage1, stage3) = lesson.measured_delay_s;
        let stage3 = stage3.expect("a stage-3 fit");
        assert!((0.29..=0.32).contains(&stage3), "stage 3 read {stage3}");
        if stage1.is_some_and(|d| d > stage3 + 0.01) {
            stage1_long += 1;
        }
        // In use from the next move on: stage 3's fits, not stage 1's.
        assert!((0.29..=0.32).contains(&on.delay_in_use_s()));
        if m > 0 {
            assert!(r_on.residual_sway_deg <= 0.5, "{}°", r_on.residual_sway_deg);
            assert!(
                r_off.residual_sway_deg > 1.5,
                "{}°",
                r_off.residual_sway_deg
            );
        }
    }
    assert!(
        stage1_long > 0,
        "stage 1 never read long: the case is not covered"
    );
}

/// The default-config chain through a jittery PLC link (10 ms cycle, 5–25 ms delivery)
/// whose cycle stalls 35 ms twice in move 1's stage 3: move 1's two fits scatter (in
/// real time, before arrival stamps, 2 of 4 runs read move 1's stage 3 at
/// 0.227–0.229 s against 0.212–0.215 s; with arrival stamps the stalls no longer step
/// the values' age, and the fits here scatter by the link's jitter, up to 10.5 ms
/// apart). The lesson weighs the two by their standard errors: the learned delay lies
/// between them (a scattered fit does not move it by its whole error; measured:
/// 0.2323 s from 0.2250 / 0.2336 s, whose stage 3 had the smaller standard error),
/// move 2 on it adds < 0.4° (measured worst 0.307°), and moves 3–5 meet the issue's
/// ≤ 5 mm and ≤ 0.3°.
#[test]
fn a_scattered_first_lesson_does_not_carry_its_whole_error_into_move_2() {
    use crane_sim::runner::PlcStall;
    let pp = lagging_crane(95);
    let (mut worst_gap, mut worst_move2) = (0.0f64, 0.0f64);
    for seed in 0..6u64 {
        let mut planner = paper_default_planner(true);
        let mut from = 0.5;
        for m in 0..5u64 {
            let to = if from == 0.5 { 8.5 } else { 0.5 };
            let stall = (m == 0).then_some(PlcStall {
                at_s: 8.6 + 0.37 * seed as f64,
                len_s: 0.035,
                count: 2,
                every_s: 0.83,
            });
            let opts = RunOptions {
                plc_link: Some(PlcLink {
                    stall,
                    seed: seed * 10 + m,
                    ..plc_link(0.01, 0.005, 0.02, seed)
                }),
                ..jittered(seed * 10 + m)
            };
            let r = run_with(
                &mut planner,
                &pp,
                (from, to),
                4.0,
                500 + seed * 10 + m,
                &opts,
            );
            let lesson = planner.take_lesson();
            assert!(r.arrived, "seed {seed} move {}", m + 1);
            if m == 0 {
                let l = lesson.expect("move 1 taught");
                let (Some(s1), Some(s3)) = l.measured_delay_s else {
                    panic!("seed {seed}: move 1 without both fits: {l:?}");
                };
                let learned = planner.delay_in_use_s();
                eprintln!("seed {seed}: move 1 fits {s1:.4} / {s3:.4} s → learned {learned:.4} s");
                let (lo, hi) = (s1.min(s3), s1.max(s3));
                assert!(
                    (lo - 0.001..=hi + 0.001).contains(&learned),
                    "seed {seed}: {learned} outside the fits {s1} / {s3}"
                );
                worst_gap = worst_gap.max(hi - lo);
            }
            let added = r.residual_sway_deg;
            eprintln!(
                "seed {seed} move {}: {:+.4} m, {:.3}°, delay in use after {:.4} s",
                m + 1,
                r.final_error_m,
                added,
                planner.delay_in_use_s()
            );
            if m == 1 {
                worst_move2 = worst_move2.max(added);
                assert!(added < 0.4, "seed {seed} move 2: {added}°");
            }
            if m >= 2 {
                assert!(r.final_error_m.abs() <= 0.005, "seed {seed} move {}", m + 1);
                assert!(added <= 0.3, "seed {seed} move {}: {added}°", m + 1);
            }
            from = to;
        }
    }
    eprintln!(
        "move 1's fits up to {:.1} ms apart; move 2 worst {worst_move2:.3}°",
        1e3 * worst_gap
    );
}
