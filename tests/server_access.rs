//! Access control and connection limits over loopback: clients, writers,
//! displacement of the least recently active connection.

use std::time::Duration;

use crane_testkit::server::{
    assert_reads, closed_within, config, connect_from, read_pdu, request, TestServer,
};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

#[tokio::test]
async fn a_non_writer_gets_01_on_every_write_and_reads_fine() {
    let srv = TestServer::start(config()).await;
    let mut s = connect_from([127, 0, 0, 2], srv.addr).await;
    assert_eq!(
        request(&mut s, 1, 1, &[0x06, 0, 5, 0x12, 0x34]).await,
        [0x86, 0x01]
    );
    assert_eq!(
        request(&mut s, 2, 1, &[0x10, 0, 5, 0, 1, 2, 0x12, 0x34]).await,
        [0x90, 0x01]
    );
    assert_eq!(
        request(&mut s, 3, 1, &[0x17, 0, 5, 0, 1, 0, 5, 0, 1, 2, 0x12, 0x34]).await,
        [0x97, 0x01]
    );
    assert_eq!(srv.bank.get(5), 5, "nothing changed");
    assert_reads(&mut s, 4, 1, 5, 5).await;
    assert_eq!(
        request(&mut s, 5, 1, &[0x04, 0, 5, 0, 1]).await,
        [4, 2, 0, 5]
    );
    // the writer (127.0.0.1) may write
    let mut w = connect_from([127, 0, 0, 1], srv.addr).await;
    assert_eq!(
        request(&mut w, 6, 1, &[0x06, 0, 5, 0x12, 0x34]).await,
        [0x06, 0, 5, 0x12, 0x34]
    );
    assert_eq!(srv.bank.get(5), 0x1234);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_peer_outside_clients_is_closed_at_accept() {
    let mut cfg = config();
    cfg.clients = vec!["127.0.0.1/32".parse().unwrap()];
    let srv = TestServer::start(cfg).await;
    let mut s = connect_from([127, 0, 0, 2], srv.addr).await;
    let _ = s
        .write_all(&crane_testkit::server::adu(1, 1, &read_pdu(0, 1)))
        .await;
    assert!(closed_within(&mut s, Duration::from_secs(1)).await);
    let snap = srv.stats.snapshot();
    assert_eq!(snap.connections_refused, 1);
    assert_eq!(snap.requests_answered, 0);
    let mut ok = connect_from([127, 0, 0, 1], srv.addr).await;
    assert_reads(&mut ok, 1, 1, 0, 0).await;
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn ninth_connection_displaces_the_least_recently_active() {
    let srv = TestServer::start(config()).await; // max_connections = 8
    let mut conns = Vec::new();
    for i in 0..8u16 {
        let mut s = TcpStream::connect(srv.addr).await.unwrap();
        assert_reads(&mut s, i, 1, i, i).await;
        conns.push(s);
    }
    // everyone but #3 is active again; #3 is now the least recently active
    tokio::time::sleep(Duration::from_millis(20)).await;
    for (i, s) in conns.iter_mut().enumerate() {
        if i != 3 {
            assert_reads(s, 100, 1, 0, 0).await;
        }
    }
    let mut ninth = TcpStream::connect(srv.addr).await.unwrap();
    assert_reads(&mut ninth, 9, 1, 9, 9).await;
    assert!(closed_within(&mut conns[3], Duration::from_secs(1)).await);
    for (i, s) in conns.iter_mut().enumerate() {
        if i != 3 {
            assert_eq!(
                request(s, 200, 1, &read_pdu(1, 1)).await,
                [3, 2, 0, 1],
                "#{i}"
            );
        }
    }
    let snap = srv.stats.snapshot();
    assert_eq!(snap.connections_displaced, 1);
    assert_eq!(snap.connections, 8);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_rebooted_plc_is_served_while_its_old_connection_is_still_open() {
    let (srv, mut old) = TestServer::connected(config()).await;
    assert_reads(&mut old, 1, 255, 0, 0).await;
    // the PLC reboots: the old socket stays open (half-open on the server)
    let mut new = TcpStream::connect(srv.addr).await.unwrap();
    assert_reads(&mut new, 1, 255, 1, 1).await;
    assert_eq!(srv.stats.snapshot().connections, 2);
    srv.shutdown().await.unwrap();

    // with max_connections = 1 the newcomer displaces the old connection
    let mut cfg = config();
    cfg.max_connections = 1;
    let (srv, mut old) = TestServer::connected(cfg).await;
    assert_reads(&mut old, 1, 255, 0, 0).await;
    let mut new = TcpStream::connect(srv.addr).await.unwrap();
    assert_reads(&mut new, 2, 255, 2, 2).await;
    assert!(closed_within(&mut old, Duration::from_secs(1)).await);
    assert_reads(&mut new, 3, 255, 3, 3).await;
    srv.shutdown().await.unwrap();
}

/// `max_connections = 3`, reserve 1, writer 127.0.0.1: readers (127.0.0.2) get
/// at most two slots and only ever displace each other; the idle writer keeps
/// its connection; with only writers open a reader is closed at once.
#[tokio::test]
async fn readers_never_displace_the_writer() {
    let mut cfg = config();
    cfg.max_connections = 3;
    let srv = TestServer::start(cfg).await;
    let mut plc = connect_from([127, 0, 0, 1], srv.addr).await;
    assert_reads(&mut plc, 1, 1, 0, 0).await;
    // The PLC is now the least recently active connection, and stays so.
    tokio::time::sleep(Duration::from_millis(20)).await;
    let mut readers = Vec::new();
    for i in 0..6u16 {
        let mut r = connect_from([127, 0, 0, 2], srv.addr).await;
        assert_reads(&mut r, i, 1, i, i).await;
        readers.push(r);
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    // Readers 0..=3 were displaced by the ones after them; 4 and 5 are open.
    for (i, r) in readers.iter_mut().enumerate().take(4) {
        assert!(
            closed_within(r, Duration::from_secs(1)).await,
            "reader {i} open"
        );
    }
    assert_reads(&mut plc, 2, 1, 1, 1).await;
    assert_reads(&mut readers[5], 9, 1, 2, 2).await;
    assert_eq!(srv.stats.snapshot().connections_displaced, 4);
    drop(readers);
    // Two more writers fill the table; a reader then finds no slot.
    let mut w2 = connect_from([127, 0, 0, 1], srv.addr).await;
    let mut w3 = connect_from([127, 0, 0, 1], srv.addr).await;
    assert_reads(&mut w2, 1, 1, 0, 0).await;
    assert_reads(&mut w3, 1, 1, 0, 0).await;
    let mut late = connect_from([127, 0, 0, 2], srv.addr).await;
    let _ = late
        .write_all(&crane_testkit::server::adu(1, 1, &read_pdu(0, 1)))
        .await;
    assert!(closed_within(&mut late, Duration::from_secs(1)).await);
    assert_eq!(srv.stats.snapshot().connections_refused, 1);
    assert_reads(&mut plc, 3, 1, 0, 0).await;
    srv.shutdown().await.unwrap();
}
