//! What a crowd costs the PLC: unfinished handshakes are bounded and timed
//! out, and neither a reader flood nor a handshake flood displaces the writer.

use std::time::{Duration, Instant};

use crane_testkit::daemon;
use crane_testkit::server::read_pdu;
use crane_testkit::tls;
use tokio::io::AsyncReadExt;

use crate::fixture::{ask, fc16, Fixture, PLC_AT_127_0_0_2, UNIT};

#[test]
fn a_silent_client_is_closed_after_the_handshake_timeout_and_handshakes_are_bounded() {
    // max_connections 2: 2 handshakes in flight, + 1 for peers in writers.
    let (fx, _d, addr) = Fixture::started(
        "max_connections = 2\nreserved_for_writers = 1\n",
        "handshake_timeout_ms = 400",
    );
    let plc = fx.plc();
    daemon::rt().block_on(async {
        let t0 = Instant::now();
        let mut silent = Vec::new();
        for _ in 0..3 {
            silent.push(tokio::net::TcpStream::connect(addr).await.unwrap());
        }
        // A fourth is closed at once: no handshake slot.
        let mut fourth = tokio::net::TcpStream::connect(addr).await.unwrap();
        let mut b = [0u8; 1];
        let r = tokio::time::timeout(Duration::from_millis(300), fourth.read(&mut b)).await;
        assert!(
            matches!(r, Ok(Ok(0) | Err(_))),
            "the fourth unfinished handshake was not refused at once: {r:?}"
        );
        for s in &mut silent {
            let r = tokio::time::timeout(Duration::from_secs(3), s.read(&mut b)).await;
            assert!(matches!(r, Ok(Ok(0) | Err(_))), "not closed: {r:?}");
        }
        let took = t0.elapsed();
        assert!(
            took >= Duration::from_millis(350) && took < Duration::from_millis(1500),
            "closed after {took:?}, not after handshake_timeout_ms = 400"
        );
        // The slots are free again.
        let mut s = fx.session(addr, &plc).await;
        ask(&mut s, 1, &read_pdu(0, 1)).await;
    });
}

#[test]
fn a_reader_flood_over_tls_never_displaces_the_writer() {
    let (fx, _d, addr) = Fixture::started("max_connections = 3\nreserved_for_writers = 1\n", "");
    let plc = fx.plc();
    let monitor = fx.monitor();
    daemon::rt().block_on(async {
        let mut w = fx.session(addr, &plc).await;
        ask(&mut w, 1, &fc16(0, 1)).await;
        let mut readers = Vec::new();
        for i in 0..12u16 {
            let mut r = fx.session(addr, &monitor).await;
            ask(&mut r, i, &read_pdu(0, 1)).await;
            readers.push(r);
            // The writer is never the one that gives way.
            assert_eq!(ask(&mut w, i + 2, &fc16(0, i + 2)).await[0], 0x10);
        }
    });
}

#[test]
fn a_handshake_flood_never_costs_the_writer_its_link() {
    // Readers that reconnect (a full handshake each time) and clients that
    // open TCP and never speak (more than there are handshake slots), for
    // 3 s, while the PLC (127.0.0.2, the one address in `writers`) writes its heartbeat
    // every 10 ms on one connection: every one of its requests is answered,
    // well inside the daemon's 500 ms heartbeat timeout.
    let (fx, d, addr) = Fixture::started(
        &format!("max_connections = 4\nreserved_for_writers = 1\n{PLC_AT_127_0_0_2}"),
        "handshake_timeout_ms = 300",
    );
    let plc = fx.plc();
    let monitor = fx.monitor();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (lat, handshakes) = rt.block_on(async {
        let end = Instant::now() + Duration::from_secs(3);
        let mut flood = Vec::new();
        for _ in 0..4 {
            let cfg = fx.client_config(Some(&monitor));
            flood.push(tokio::spawn(async move {
                let mut n = 0u32;
                while Instant::now() < end {
                    if let Ok(mut s) = tls::connect(addr, cfg.clone()).await {
                        if tls::request(&mut s, 1, UNIT, &read_pdu(0, 1)).await.is_ok() {
                            n += 1;
                        }
                    }
                }
                n
            }));
        }
        for _ in 0..2 {
            flood.push(tokio::spawn(async move {
                while Instant::now() < end {
                    let _silent = tokio::net::TcpStream::connect(addr).await;
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                0
            }));
        }
        // The PLC (in server.writers) has a handshake slot of its own.
        let mut w = fx.session_from([127, 0, 0, 2], addr, &plc).await;
        let mut lat = Vec::new();
        let mut hb = 0u16;
        while Instant::now() < end {
            hb = hb.wrapping_add(1);
            let t = Instant::now();
            let reply = tls::request(&mut w, hb, UNIT, &fc16(0, hb))
                .await
                .expect("the PLC's link was cut");
            lat.push(t.elapsed());
            assert_eq!(reply[0], 0x10, "{reply:02x?}");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let mut handshakes = 0;
        for f in flood {
            handshakes += f.await.unwrap();
        }
        (lat, handshakes)
    });
    let mut sorted = lat.clone();
    sorted.sort();
    let p99 = sorted[sorted.len() * 99 / 100];
    let max = *sorted.last().unwrap();
    eprintln!(
        "PLC requests {}, p50 {:?}, p99 {p99:?}, max {max:?}; reader handshakes completed {handshakes}",
        sorted.len(),
        sorted[sorted.len() / 2]
    );
    assert!(handshakes > 20, "the flood did not run: {handshakes}");
    // Under the daemon's heartbeat timeout (500 ms), with room for a loaded CI.
    assert!(
        max < Duration::from_millis(400),
        "a PLC request took {max:?}"
    );
    drop(d);
}
