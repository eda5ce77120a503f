//! An `accept()` error (EMFILE here) must not end the server: tokio-modbus's
//! `serve()` returns on it, and `server::serve` logs, backs off and serves
//! again. Runs in its own test binary because it lowers the process's soft
//! RLIMIT_NOFILE (restored at the end).
#![cfg(target_os = "linux")]

use std::time::{Duration, Instant};

use crane_testkit::server::{assert_reads, closed_within, config, TestServer};
use rustix::process::{getrlimit, setrlimit, Resource, Rlimit};
use tokio::net::TcpStream;

#[tokio::test]
async fn emfile_on_accept_restarts_the_listener_instead_of_ending_it() {
    let (srv, mut old) = TestServer::connected(config()).await;
    assert_reads(&mut old, 1, 1, 0, 0).await;

    // Exhaust the file descriptors, then free exactly one for the client socket:
    // the server's accept() of that connection fails with EMFILE.
    let saved = getrlimit(Resource::Nofile);
    let in_use = std::fs::read_dir("/proc/self/fd").unwrap().count() as u64;
    setrlimit(
        Resource::Nofile,
        Rlimit {
            current: Some(in_use + 32),
            maximum: saved.maximum,
        },
    )
    .unwrap();
    let mut hogs = Vec::new();
    while let Ok(f) = std::fs::File::open("/dev/null") {
        hogs.push(f);
    }
    hogs.pop();
    let mut pending = TcpStream::connect(srv.addr).await.unwrap();
    let t0 = Instant::now();
    while srv.stats.snapshot().accept_errors == 0 && t0.elapsed() < Duration::from_secs(2) {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let errors = srv.stats.snapshot().accept_errors;
    assert!(errors >= 1, "accept error not seen");
    // Documented consequence: tokio-modbus cancelled its connection tasks,
    // so the open connection was closed.
    assert!(closed_within(&mut old, Duration::from_secs(1)).await);

    // Free the descriptors: the connection waiting in the backlog is served.
    drop(hogs);
    setrlimit(Resource::Nofile, saved).unwrap();
    assert_reads(&mut pending, 2, 1, 3, 3).await;
    let mut fresh = TcpStream::connect(srv.addr).await.unwrap();
    assert_reads(&mut fresh, 3, 1, 4, 4).await;
    // backoff keeps the retry rate low while EMFILE lasted (≤ ~10/s)
    let elapsed_s = t0.elapsed().as_secs_f64();
    let total = srv.stats.snapshot().accept_errors;
    assert!(
        (total as f64) <= 2.0 + elapsed_s * 12.0,
        "{total} accept errors in {elapsed_s:.2} s"
    );
    srv.shutdown().await.unwrap();
}
