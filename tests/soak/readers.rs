//! The readers polling the whole map (reader 0 also watches acks, faults and
//! the learned registers).

use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crane_testkit::daemon::{words_f32, Map};
use tokio_modbus::prelude::*;

use crate::{AXES, LOCAL, READER_PERIOD};

#[derive(Debug, Default, Clone, Copy)]
pub struct ReaderTally {
    pub reads: u64,
    pub errors: u64,
    pub connects: u64,
}

/// What reader 0 watches in every read.
#[derive(Debug, Default)]
pub struct Monitor {
    /// First change of a `command_ack`: the scenario's first command.
    pub t0: Option<Instant>,
    pub acks: Option<[u16; 2]>,
    pub learned_moves: [u16; 2],
    pub learned_delay_s: [f32; 2],
    /// A `learned_moves` that went down (learned state lost while running).
    pub decreases: Vec<String>,
    pub faults: [u16; 2],
    /// Fault onsets as the reader saw them: (wall, axis, code).
    pub onsets: Vec<(Instant, usize, u16)>,
}

pub struct Fields {
    pub lo: u16,
    pub n: u16,
    pub ack: [u16; 2],
    pub fault: [u16; 2],
    pub moves: [u16; 2],
    pub delay: [u16; 2],
}

impl Fields {
    pub fn new(map: &Map) -> Fields {
        let (lo, hi) = map.span();
        assert!(hi - lo <= 125, "the map does not fit one FC3");
        let a = |f: &str| AXES.map(|x| map.addr(&format!("{x}.{f}")) - lo);
        Fields {
            lo,
            n: hi - lo,
            ack: a("command_ack"),
            fault: a("fault"),
            moves: a("learned_moves"),
            delay: a("learned_delay_s"),
        }
    }
}

pub fn observe(m: &mut Monitor, f: &Fields, w: &[u16]) {
    let now = Instant::now();
    let acks = f.ack.map(|i| w[usize::from(i)]);
    match m.acks {
        None => m.acks = Some(acks),
        Some(a) if a != acks && m.t0.is_none() => m.t0 = Some(now),
        _ => {}
    }
    for i in 0..2 {
        let moves = w[usize::from(f.moves[i])];
        if moves < m.learned_moves[i] {
            m.decreases.push(format!(
                "{}: learned_moves {} → {moves}",
                AXES[i], m.learned_moves[i]
            ));
        }
        m.learned_moves[i] = moves;
        let d = usize::from(f.delay[i]);
        m.learned_delay_s[i] = words_f32(&w[d..d + 2]);
        let fault = w[usize::from(f.fault[i])];
        if fault != 0 && fault != m.faults[i] {
            m.onsets.push((now, i, fault));
        }
        m.faults[i] = fault;
    }
}

pub async fn reader(
    daemon: SocketAddr,
    f: Arc<Fields>,
    monitor: Option<Arc<Mutex<Monitor>>>,
    stop: Arc<AtomicBool>,
) -> ReaderTally {
    let mut t = ReaderTally::default();
    let mut ctx = None;
    let mut tick = tokio::time::interval(READER_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    while !stop.load(Ordering::Relaxed) {
        tick.tick().await;
        if ctx.is_none() {
            let c = tokio::time::timeout(
                Duration::from_secs(1),
                crane_testkit::rig::modbus_from(IpAddr::from(LOCAL), daemon),
            )
            .await;
            match c {
                Ok(Ok(c)) => {
                    t.connects += 1;
                    ctx = Some(c);
                }
                _ => {
                    t.errors += 1;
                    continue;
                }
            }
        }
        let Some(c) = ctx.as_mut() else { continue };
        let r = tokio::time::timeout(Duration::from_secs(1), c.read_holding_registers(f.lo, f.n));
        match r.await {
            Ok(Ok(Ok(words))) => {
                t.reads += 1;
                if let Some(m) = &monitor {
                    observe(&mut m.lock().unwrap(), &f, &words);
                }
            }
            _ => {
                t.errors += 1;
                ctx = None;
            }
        }
    }
    t
}

/// The learned registers of a daemon (one FC3 from 127.0.0.1).
pub async fn learned(addr: SocketAddr, f: &Fields) -> ([u16; 2], [f32; 2]) {
    let mut ctx = crane_testkit::rig::modbus_from(IpAddr::from(LOCAL), addr)
        .await
        .unwrap();
    let w = ctx
        .read_holding_registers(f.lo, f.n)
        .await
        .unwrap()
        .unwrap();
    let d = |i: usize| {
        let a = usize::from(f.delay[i]);
        words_f32(&w[a..a + 2])
    };
    (f.moves.map(|i| w[usize::from(i)]), [d(0), d(1)])
}
