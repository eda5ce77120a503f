//! A reader flood never costs the PLC its link (issue 13): the real daemon
//! over loopback with `max_connections = 4` and `writers` = the PLC's address
//! (127.0.0.2); six read-only clients on 127.0.0.1 reconnect in a loop for
//! 10 s while the trolley moves. The PLC's connection is never closed (any
//! failed request panics the rig), its heartbeat stays alive, no axis faults,
//! and the move arrives.

use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

use crane_testkit::daemon;
use crane_testkit::daemon::Daemon;
use crane_testkit::rig::{modbus_from, Rig, STATUS_PLC_ALIVE, TROLLEY};
use tokio_modbus::prelude::*;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const PLC: [u8; 4] = [127, 0, 0, 2];
const READER: [u8; 4] = [127, 0, 0, 1];
const FLOOD: Duration = Duration::from_secs(10);
const READERS: usize = 6;

#[derive(Debug, Default, Clone, Copy)]
struct ReaderTally {
    connects: u32,
    reads: u32,
    /// Connections that ended under the reader (displaced by another reader).
    cut: u32,
}

/// One reader: connect, up to five reads 2 ms apart, close; again until `end`.
async fn reader(addr: SocketAddr, lo: u16, n: u16, end: Instant) -> ReaderTally {
    let mut t = ReaderTally::default();
    while Instant::now() < end {
        let Ok(mut ctx) = modbus_from(IpAddr::from(READER), addr).await else {
            tokio::time::sleep(Duration::from_millis(5)).await;
            continue;
        };
        t.connects += 1;
        for _ in 0..5 {
            let read = ctx.read_holding_registers(lo, n);
            match tokio::time::timeout(Duration::from_secs(1), read).await {
                Ok(Ok(Ok(_))) => t.reads += 1,
                _ => {
                    t.cut += 1;
                    break;
                }
            }
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
    }
    t
}

#[test]
fn six_readers_reconnecting_for_10_s_never_displace_the_plc() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = daemon::config_file(
        &dir,
        "[server]\nmax_connections = 4\nwriters = [\"127.0.0.2\"]\n",
    );
    let d = Daemon::start(BIN, &["--config", cfg.to_str().unwrap()]);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut r = Rig::from(BIN, IpAddr::from(PLC), d.addr).await;
        let (result, _, _) = r.command(TROLLEY, 1, 12.0).await;
        assert_eq!(result, 0, "move refused");
        let (lo, hi) = r.map.span();
        let end = Instant::now() + FLOOD;
        let readers: Vec<_> = (0..READERS)
            .map(|_| tokio::spawn(reader(d.addr, lo, hi - lo, end)))
            .collect();
        let mut plc_cycles = 0u32;
        let mut max_connections_seen = 0u16;
        while Instant::now() < end {
            r.tick().await; // panics if the PLC's connection was closed
            plc_cycles += 1;
            assert_ne!(
                r.u16("controller.status") & STATUS_PLC_ALIVE,
                0,
                "PLC heartbeat lost at cycle {plc_cycles}"
            );
            assert_eq!((r.fault(0), r.fault(TROLLEY)), (0, 0), "axis fault");
            max_connections_seen = max_connections_seen.max(r.u16("controller.connections"));
        }
        let mut total = ReaderTally::default();
        for h in readers {
            let t = h.await.unwrap();
            total.connects += t.connects;
            total.reads += t.reads;
            total.cut += t.cut;
        }
        eprintln!(
            "reader flood: {READERS} readers, {} connections, {} reads, {} cut by displacement; \
             PLC {plc_cycles} cycles, never closed; controller.connections max {max_connections_seen} \
             (counts displaced connections until their tasks end)",
            total.connects, total.reads, total.cut
        );
        // The flood really filled the table and made readers give way.
        assert!(total.connects > 100, "{total:?}");
        assert!(total.cut > 0, "no reader was ever displaced: {total:?}");
        assert!(plc_cycles > 200, "PLC starved: {plc_cycles} cycles in 10 s");
        // Nothing left moving: the move arrives, no fault.
        assert!(
            r.until_stage(6, Duration::from_secs(40)).await,
            "did not arrive"
        );
        r.assert_still(20, "after arrival").await;
        assert_eq!(r.fault(TROLLEY), 0);
        assert!((r.pos[TROLLEY] - 12.0).abs() < 0.03, "at {}", r.pos[TROLLEY]);
    });
}
