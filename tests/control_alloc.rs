//! The control thread allocates nothing per cycle: the real loop body
//! ([`ControlLoop::cycle`]) over the real register image, through a whole move
//! (command accepted, every stage, arrival) and with the PLC writing every
//! cycle (positions stamped with their arrival, as the server writes them), counted
//! by a counting allocator (`allocation-counter`, per thread).
//! Time is simulated (no sleeping), so the tests are fast and deterministic.
//! With the console attached, the one allowed allocation is the hand-over of
//! the finished move (its trace copy), once, in the cycle the record closes.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use allocation_counter::AllocationInfo;
use crane_core::config::Config;
use crane_core::registers::{RegisterBank, RegisterMap, SharedImage};
use crane_planner::control::task::{ControlLoop, LoopContext};
use crane_planner::server::ServerStats;
use crane_planner::systemd::Notifier;

fn f32_words(v: f32) -> [u16; 2] {
    let b = v.to_bits();
    [(b >> 16) as u16, b as u16]
}

/// What one simulated 6000-cycle run with a trolley move from 5 m to `target_m` measured.
struct Run {
    /// Per cycle 2..=6000 that allocated: (cycle, what it allocated).
    allocating: Vec<(u32, AllocationInfo)>,
    arrived_at: u32,
    stages_seen: u32,
    trolley_m: f32,
}

/// Drives the real loop body as an ideal PLC + crane would, counting each cycle.
fn run_move(console: Option<crane_planner::http::publish::Publisher>, target_m: f32) -> Run {
    let cfg = Config::default();
    let image = SharedImage::new(RegisterMap::from_config(&cfg));
    let addr = |name: &str| image.map().field(name).unwrap().address;
    let ctx = LoopContext {
        image: Arc::clone(&image),
        connections: Box::new(|| 1),
        shutdown: Arc::new(AtomicBool::new(false)),
        on_first_cycle: Box::new(|| {}),
        notifier: Notifier::from_env(),
        console,
        restore: vec![None; cfg.axes.len()],
        state_writer: None,
    };
    let period = cfg.control.cycle;
    let t0 = Instant::now();
    let mut l = ControlLoop::new(&cfg, ctx);
    let trolley = cfg.axes.iter().position(|a| a.name == "trolley").unwrap();
    let mut pos = [3.0f32, 5.0];
    let mut heartbeat = 0u16;
    let mut allocating = Vec::new();
    let (mut stages_seen, mut arrived_at) = (0u32, None);
    for k in 1..=6000u32 {
        // The PLC: heartbeat, rope, positions (an ideal crane).
        heartbeat = heartbeat.wrapping_add(1);
        image.write(addr("plc.heartbeat"), &[heartbeat]).unwrap();
        image
            .write(addr("hoist.rope_length"), &f32_words(4.0))
            .unwrap();
        // The positions as the server writes them: stamped with their arrival, a
        // little before the cycle wakes (the stamped path the daemon takes).
        let woke = t0 + period * k;
        for (i, a) in cfg.axes.iter().enumerate() {
            let arrived = woke - Duration::from_millis(3);
            image
                .write_stamped(
                    addr(&format!("{}.position", a.name)),
                    &f32_words(pos[i]),
                    arrived,
                )
                .unwrap();
        }
        if k == 50 {
            image
                .write(addr("trolley.target"), &f32_words(target_m))
                .unwrap();
            image.write(addr("trolley.command"), &[1, 1]).unwrap();
        }
        let info = allocation_counter::measure(|| {
            assert!(l.cycle(woke).is_none());
        });
        // Only the first cycle may size a buffer.
        if k > 1 && info.count_total > 0 {
            eprintln!("cycle {k}: {info:?}");
            allocating.push((k, info));
        }
        let out = l.outputs();
        for (i, a) in out.axes.iter().enumerate() {
            pos[i] += a.speed_ref_mps * period.as_secs_f32();
        }
        let stage = out.axes[trolley].stage;
        stages_seen |= 1 << stage;
        assert_eq!(out.axes[trolley].fault, 0, "fault at cycle {k}");
        if stage == 6 && arrived_at.is_none() && k > 50 {
            arrived_at = Some(k);
        }
    }
    Run {
        allocating,
        arrived_at: arrived_at.expect("the move never arrived"),
        stages_seen,
        trolley_m: pos[trolley],
    }
}

#[test]
fn a_whole_move_allocates_nothing_on_the_control_thread() {
    let run = run_move(None, 12.0);
    let mut measured = AllocationInfo::default();
    for (_, info) in &run.allocating {
        measured += *info;
    }
    eprintln!(
        "control cycle: {} allocations, {} bytes over cycles 2..=6000 (arrived at cycle {}, \
         stages seen {:#b})",
        measured.count_total, measured.bytes_total, run.arrived_at, run.stages_seen
    );
    assert!((run.trolley_m - 12.0).abs() < 0.03, "at {}", run.trolley_m);
    // Accelerate, cruise, decelerate, arrive: the whole move was counted.
    for s in [1u32, 2, 3, 6] {
        assert_ne!(run.stages_seen & (1 << s), 0, "stage {s} not seen");
    }
    assert_eq!(measured.count_total, 0, "{measured:?}");
}

/// The short moves' own paths allocate nothing either: 0.3 m (the short profile:
/// the brake decision at its peak) and 0.6 m (creep-only: the creep slope fit for
/// its 4→5 switch), each a first move (its brake lesson waits for a speed ratio).
#[test]
fn short_and_creep_only_moves_allocate_nothing_on_the_control_thread() {
    for target_m in [5.3f32, 5.6] {
        let run = run_move(None, target_m);
        let mut measured = AllocationInfo::default();
        for (_, info) in &run.allocating {
            measured += *info;
        }
        eprintln!(
            "5 → {target_m} m: {} allocations (arrived at cycle {}, stages seen {:#b})",
            measured.count_total, run.arrived_at, run.stages_seen
        );
        assert!(
            (run.trolley_m - target_m).abs() < 0.03,
            "at {}",
            run.trolley_m
        );
        // 0.3 m: accelerate, brake, arrive; 0.6 m: its creep too.
        let creep = target_m > 5.5;
        for s in [1u32, 5, 6] {
            assert_ne!(
                run.stages_seen & (1 << s),
                0,
                "{target_m} m: stage {s} not seen"
            );
        }
        assert_eq!(
            run.stages_seen & 0b1_1100,
            if creep { 0b1_0000 } else { 0 },
            "{target_m} m"
        );
        assert_eq!(measured.count_total, 0, "{target_m} m: {measured:?}");
    }
}

#[test]
fn the_console_feed_allocates_only_once_per_finished_move() {
    let cfg = Config::default();
    let (console, publisher) = crane_planner::http::console(&cfg, Arc::new(ServerStats::default()));
    let run = run_move(Some(publisher), 12.0);
    let (allocating, arrived_at) = (&run.allocating, run.arrived_at);
    eprintln!(
        "with the console: allocating cycles {:?} of 2..=6000 (arrived at cycle {arrived_at})",
        allocating
            .iter()
            .map(|(k, i)| (k, i.count_total))
            .collect::<Vec<_>>()
    );
    // The move's record closes 1.5 s (150 cycles) after the motion ended.
    assert_eq!(
        allocating.len(),
        1,
        "allocations in cycles {allocating:?} (arrived at {arrived_at})"
    );
    let (k, info) = allocating[0];
    assert!(
        k > arrived_at && k <= arrived_at + 200,
        "{k} vs {arrived_at}"
    );
    assert!(
        info.count_total <= 3,
        "{} allocations to hand the move over",
        info.count_total
    );
    drop(console);
}
