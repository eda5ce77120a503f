//! Modbus/TCP Security throughput (issue 23): the real daemon serving plain
//! Modbus/TCP and TLS side by side (one process, one config), FC3 × 48
//! registers flat out over 1 and 4 connections whose handshakes are done
//! before measuring. Criterion reports requests/s per `plain/N` and `tls/N`;
//! a last interleaved pass prints the TLS / plain ratio per connection count
//! (goal ≥ 0.7).
//!
//! `cargo bench --bench modbus_tls` (env `TLS_BENCH_REQUESTS`: requests per
//! round of the ratio pass, default 20000).

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::tls::{self, Ca};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

const BIN: crane_testkit::Bin = crane_testkit::bin!();
const UNIT_ID: u8 = 1;
const QUANTITY: u16 = 48;

/// One FC3 round trip on any stream; panics on a wrong answer.
async fn fc3<S: AsyncRead + AsyncWrite + Unpin>(s: &mut S, tid: u16, buf: &mut [u8; 260]) {
    let [t0, t1] = tid.to_be_bytes();
    let [q0, q1] = QUANTITY.to_be_bytes();
    s.write_all(&[t0, t1, 0, 0, 0, 6, UNIT_ID, 3, 0, 0, q0, q1])
        .await
        .unwrap();
    s.flush().await.unwrap();
    let want = 7 + 2 + 2 * usize::from(QUANTITY);
    s.read_exact(&mut buf[..want]).await.unwrap();
    assert_eq!(&buf[..2], &[t0, t1], "transaction id");
    assert_eq!(buf[7], 3, "function (an exception?)");
}

enum Conn {
    Plain(tokio::net::TcpStream),
    Tls(Box<tokio_rustls::client::TlsStream<tokio::net::TcpStream>>),
}

impl Conn {
    async fn fc3(&mut self, tid: u16, buf: &mut [u8; 260]) {
        match self {
            Self::Plain(s) => fc3(s, tid, buf).await,
            Self::Tls(s) => fc3(s.as_mut(), tid, buf).await,
        }
    }
}

/// `requests` round trips spread over `conns` (all at once); the time taken.
async fn round(conns: &mut [Conn], requests: u64) -> Duration {
    let per = requests.div_ceil(conns.len() as u64);
    let t = Instant::now();
    let tasks = conns.iter_mut().map(|c| async move {
        let mut buf = [0u8; 260];
        for i in 0..per {
            c.fc3(i as u16, &mut buf).await;
        }
    });
    futures_util::future::join_all(tasks).await;
    t.elapsed()
}

struct Setup {
    _dir: tempfile::TempDir,
    _daemon: Daemon,
    plain: SocketAddr,
    tls: SocketAddr,
    client: std::sync::Arc<tokio_rustls::rustls::ClientConfig>,
}

fn setup() -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let ca = Ca::new("bench CA");
    let ca_path = ca.write(dir.path(), "ca.pem");
    let server = ca.server(dir.path(), "server");
    let plc = ca.client_with_role(dir.path(), "plc", Some("plc"));
    let config = daemon::config_file(
        &dir,
        &format!(
            "[server]\nmax_connections = 16\n[http]\nlisten = \"\"\n[learning]\nstate_dir = \"\"\n{}",
            tls::server_tls_toml(&server, &ca_path, "")
        ),
    );
    let d = Daemon::start(BIN, &["--config", config.to_str().unwrap()]);
    let tls_addr = tls::tls_addr(&d);
    Setup {
        plain: d.addr,
        tls: tls_addr,
        client: tls::client_config(&[ca.der()], Some(&plc), None),
        _dir: dir,
        _daemon: d,
    }
}

async fn open(s: &Setup, tls: bool, n: usize) -> Vec<Conn> {
    let mut out = Vec::new();
    for _ in 0..n {
        out.push(if tls {
            Conn::Tls(Box::new(
                tls::connect(s.tls, s.client.clone()).await.unwrap(),
            ))
        } else {
            let c = tokio::net::TcpStream::connect(s.plain).await.unwrap();
            c.set_nodelay(true).unwrap();
            Conn::Plain(c)
        });
    }
    out
}

fn benches(c: &mut Criterion) {
    let s = setup();
    let rt = daemon::rt();
    let mut g = c.benchmark_group("modbus_fc3x48");
    g.throughput(Throughput::Elements(1));
    g.measurement_time(Duration::from_secs(4));
    g.warm_up_time(Duration::from_secs(1));
    for n in [1usize, 4] {
        for (kind, tls) in [("plain", false), ("tls", true)] {
            let mut conns = rt.block_on(open(&s, tls, n));
            g.bench_function(format!("{kind}/{n}"), |b| {
                b.iter_custom(|iters| rt.block_on(round(&mut conns, iters)));
            });
        }
    }
    g.finish();

    // Interleaved rounds: plain, TLS, plain, TLS, … (a shared machine's
    // drift hits both alike); the median of each.
    let requests: u64 = std::env::var("TLS_BENCH_REQUESTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    for n in [1usize, 4] {
        let (mut plain, mut tls) =
            rt.block_on(async { (open(&s, false, n).await, open(&s, true, n).await) });
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            p.push(requests as f64 / rt.block_on(round(&mut plain, requests)).as_secs_f64());
            t.push(requests as f64 / rt.block_on(round(&mut tls, requests)).as_secs_f64());
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (p, t) = (median(&mut p), median(&mut t));
        println!(
            "FC3x48, {n} connection(s): plain {p:.0} req/s, TLS {t:.0} req/s, TLS/plain = {:.2}",
            t / p
        );
    }
}

criterion_group!(tls_benches, benches);
criterion_main!(tls_benches);
