//! Raw frames over a plain TcpStream, one test per tokio-modbus 0.17.0 server
//! defect the guard must keep the daemon from inheriting.

use std::time::{Duration, Instant};

use crane_testkit::server::{
    adu, assert_reads, closed_within, config, read_adu, read_pdu, request, TestServer,
};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

async fn still_serving(srv: &TestServer) {
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    assert_reads(&mut s, 1, 1, 4, 4).await;
}

#[tokio::test]
async fn malformed_fc15_answers_01_and_the_connection_stays_usable() {
    let (srv, mut s) = TestServer::connected(config()).await;
    // quantity 0xFFFF with one data byte: panics tokio-modbus's decoder
    let fc15 = [0x0F, 0, 0, 0xFF, 0xFF, 1, 0xFF];
    assert_eq!(request(&mut s, 0x0101, 255, &fc15).await, [0x8F, 0x01]);
    assert_eq!(
        request(&mut s, 0x0102, 255, &read_pdu(2, 2)).await,
        [3, 4, 0, 2, 0, 3]
    );
    assert_eq!(srv.stats.snapshot().frames_rejected, 1);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn fc16_and_fc23_quantity_0x8000_answer_03() {
    let (srv, mut s) = TestServer::connected(config()).await;
    let fc16 = [0x10, 0, 0, 0x80, 0x00, 0x00];
    assert_eq!(request(&mut s, 1, 1, &fc16).await, [0x90, 0x03]);
    let fc23 = [0x17, 0, 0, 0, 1, 0, 0, 0x80, 0x00, 0x00];
    assert_eq!(request(&mut s, 2, 1, &fc23).await, [0x97, 0x03]);
    // byte count not matching quantity, and data shorter than the byte count
    assert_eq!(
        request(&mut s, 3, 1, &[0x10, 0, 0, 0, 2, 2, 0, 1]).await,
        [0x90, 0x03]
    );
    assert_eq!(
        request(&mut s, 4, 1, &[0x10, 0, 0, 0, 2, 4, 0, 1]).await,
        [0x90, 0x03]
    );
    // FC16 with 124 words (one over the limit) and a consistent byte count
    let mut fc16 = vec![0x10, 0, 0, 0, 124, 248];
    fc16.extend(std::iter::repeat_n(0xAA, 246)); // the PDU cap leaves 246 data bytes
    assert_eq!(request(&mut s, 6, 1, &fc16).await, [0x90, 0x03]);
    assert_eq!(srv.bank.get(0), 0);
    assert_eq!(srv.bank.get(1), 1);
    assert_reads(&mut s, 5, 1, 1, 1).await;
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn truncated_pdu_inside_a_valid_frame_answers_03() {
    let (srv, mut s) = TestServer::connected(config()).await;
    assert_eq!(request(&mut s, 9, 0, &[0x03, 0, 0]).await, [0x83, 0x03]);
    assert_eq!(request(&mut s, 10, 0, &[0x06, 0, 0, 0]).await, [0x86, 0x03]);
    assert_eq!(
        request(&mut s, 11, 0, &[0x03, 0, 0, 0, 1, 0xAA]).await,
        [0x83, 0x03]
    );
    // an unknown function code with arbitrary payload
    assert_eq!(request(&mut s, 12, 0, &[0x41, 1, 2, 3]).await, [0xC1, 0x01]);
    assert_reads(&mut s, 13, 0, 0, 0).await;
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn garbage_header_closes_and_the_server_keeps_accepting() {
    let (srv, mut s) = TestServer::connected(config()).await;
    // protocol id 1 is not Modbus
    s.write_all(&[0, 1, 0, 1, 0, 6, 1, 3, 0, 0, 0, 1])
        .await
        .unwrap();
    assert!(closed_within(&mut s, Duration::from_secs(1)).await);
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    s.write_all(b"GET / HTTP/1.1\r\n\r\n").await.unwrap();
    assert!(closed_within(&mut s, Duration::from_secs(1)).await);
    // a stream ending inside a frame
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    s.write_all(&adu(1, 1, &read_pdu(0, 1))[..9]).await.unwrap();
    s.shutdown().await.unwrap();
    assert!(closed_within(&mut s, Duration::from_secs(1)).await);
    still_serving(&srv).await;
    assert_eq!(srv.stats.snapshot().frames_rejected, 2);
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn mbap_length_0xffff_closes_without_buffering() {
    let (srv, mut s) = TestServer::connected(config()).await;
    let t0 = Instant::now();
    // only the header and a few bytes: tokio-modbus alone would wait for 64 KiB
    s.write_all(&[0, 1, 0, 0, 0xFF, 0xFF, 1, 3, 0, 0])
        .await
        .unwrap();
    assert!(closed_within(&mut s, Duration::from_millis(500)).await);
    assert!(t0.elapsed() < Duration::from_millis(500));
    // 255 is one over the spec's maximum (1 + 253 + 1)
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    s.write_all(&[0, 1, 0, 0, 0, 255, 1]).await.unwrap();
    assert!(closed_within(&mut s, Duration::from_millis(500)).await);
    still_serving(&srv).await;
    srv.shutdown().await.unwrap();
}

/// A server with `idle_timeout` = `idle` and a connection that was answered once.
async fn served_once(idle: Duration) -> (TestServer, TcpStream) {
    let mut cfg = config();
    cfg.idle_timeout = idle;
    let (srv, mut s) = TestServer::connected(cfg).await;
    assert_reads(&mut s, 1, 1, 0, 0).await;
    (srv, s)
}

#[tokio::test]
async fn idle_connection_is_closed_after_idle_timeout() {
    let (srv, mut s) = served_once(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    assert!(closed_within(&mut s, Duration::from_secs(2)).await);
    let idle = t0.elapsed();
    assert!(idle >= Duration::from_millis(250), "closed after {idle:?}");
    // a partial frame counts too: the rest must come within the frame timeout
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    s.write_all(&[0, 1, 0]).await.unwrap();
    assert!(closed_within(&mut s, Duration::from_secs(2)).await);
    // activity keeps a connection open past the timeout
    let mut s = TcpStream::connect(srv.addr).await.unwrap();
    for tid in 0..6 {
        tokio::time::sleep(Duration::from_millis(150)).await;
        assert_reads(&mut s, tid, 1, 0, 0).await;
    }
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_frame_left_half_sent_closes_after_the_2_s_frame_timeout_not_the_idle_one() {
    let (srv, mut s) = served_once(Duration::from_secs(60)).await;
    // the first bytes of a frame, then nothing (slow loris)
    s.write_all(&[0, 2, 0]).await.unwrap();
    let t0 = Instant::now();
    assert!(closed_within(&mut s, Duration::from_secs(30)).await);
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_millis(1900),
        "closed after {waited:?}"
    );
    // an idle connection beside it stays open (its deadline is 60 s away)
    let mut idle = TcpStream::connect(srv.addr).await.unwrap();
    assert!(!closed_within(&mut idle, Duration::from_millis(300)).await);
    assert_reads(&mut idle, 2, 1, 0, 0).await;
    still_serving(&srv).await;
    srv.shutdown().await.unwrap();
}

#[tokio::test]
async fn pipelined_requests_are_answered_one_at_a_time_in_order() {
    let (srv, mut s) = TestServer::connected(config()).await;
    let mut burst = Vec::new();
    for tid in 0..5u16 {
        burst.extend(adu(tid, 1, &read_pdu(tid, 1)));
    }
    burst.extend(adu(5, 1, &[0x01, 0, 0, 0, 1])); // FC1 → 01, in sequence
    s.write_all(&burst).await.unwrap();
    for tid in 0..5u16 {
        let r = read_adu(&mut s).await;
        assert_eq!(u16::from_be_bytes([r[0], r[1]]), tid);
        assert_eq!(r[7..], [3, 2, 0, tid as u8]);
    }
    assert_eq!(read_adu(&mut s).await[7..], [0x81, 0x01]);
    srv.shutdown().await.unwrap();
}
