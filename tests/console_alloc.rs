//! The console's feed on the control thread allocates nothing per cycle: the
//! real loop body ([`ControlLoop::cycle`]) with a console [`Publisher`]
//! attached, through a whole move and its settle window, counted by a
//! counting allocator (`allocation-counter`, per thread). The one allowed
//! allocation is the hand-over of the finished move (its trace copy), once,
//! in the cycle the record closes.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use crane_planner::config::Config;
use crane_planner::control::task::{ControlLoop, LoopContext};
use crane_planner::registers::{RegisterBank, RegisterMap, SharedImage};
use crane_planner::server::ServerStats;
use crane_planner::systemd::Notifier;

fn f32_words(v: f32) -> [u16; 2] {
    let b = v.to_bits();
    [(b >> 16) as u16, b as u16]
}

#[test]
fn the_console_feed_allocates_only_once_per_finished_move() {
    let cfg = Config::default();
    let image = SharedImage::new(RegisterMap::from_config(&cfg));
    let addr = |name: &str| image.map().field(name).unwrap().address;
    let (console, publisher) = crane_planner::http::console(&cfg, Arc::new(ServerStats::default()));
    let ctx = LoopContext {
        image: Arc::clone(&image),
        connections: Box::new(|| 1),
        shutdown: Arc::new(AtomicBool::new(false)),
        on_first_cycle: Box::new(|| {}),
        notifier: Notifier::from_env(),
        console: Some(publisher),
        restore: vec![None; cfg.axes.len()],
        state_writer: None,
    };
    let period = cfg.control.cycle;
    let t0 = Instant::now();
    let mut l = ControlLoop::new(&cfg, ctx);
    let trolley = cfg.axes.iter().position(|a| a.name == "trolley").unwrap();
    let mut pos = [3.0f32, 5.0];
    let mut heartbeat = 0u16;
    let mut allocating_cycles = Vec::new();
    let mut arrived_at = None;
    for k in 1..=6000u32 {
        heartbeat = heartbeat.wrapping_add(1);
        image.write(addr("plc.heartbeat"), &[heartbeat]).unwrap();
        image
            .write(addr("hoist.rope_length"), &f32_words(4.0))
            .unwrap();
        for (i, a) in cfg.axes.iter().enumerate() {
            image
                .write(addr(&format!("{}.position", a.name)), &f32_words(pos[i]))
                .unwrap();
        }
        if k == 50 {
            image
                .write(addr("trolley.target"), &f32_words(12.0))
                .unwrap();
            image.write(addr("trolley.command"), &[1, 1]).unwrap();
        }
        let woke = t0 + period * k;
        let info = allocation_counter::measure(|| {
            assert!(l.cycle(woke).is_none());
        });
        if k > 1 && info.count_total > 0 {
            allocating_cycles.push((k, info.count_total));
        }
        let out = l.outputs();
        for (i, a) in out.axes.iter().enumerate() {
            pos[i] += a.speed_ref_mps * period.as_secs_f32();
        }
        if out.axes[trolley].stage == 6 && arrived_at.is_none() && k > 50 {
            arrived_at = Some(k);
        }
    }
    let arrived_at = arrived_at.expect("the move never arrived");
    eprintln!(
        "with the console: allocating cycles {allocating_cycles:?} of 2..=6000 (arrived at cycle {arrived_at})"
    );
    // The move's record closes 1.5 s (150 cycles) after the motion ended.
    assert_eq!(
        allocating_cycles.len(),
        1,
        "allocations in cycles {allocating_cycles:?} (arrived at {arrived_at})"
    );
    let (k, n) = allocating_cycles[0];
    assert!(
        k > arrived_at && k <= arrived_at + 200,
        "{k} vs {arrived_at}"
    );
    assert!(n <= 3, "{n} allocations to hand the move over");
    drop(console);
}
