//! Modbus/TCP Security (issue 23) against the real daemon over loopback:
//! certificates made here with rcgen (the role extension, OID
//! 1.3.6.1.4.1.50316.802.1), clients no one here wrote (pymodbus's TLS client,
//! `openssl s_client`) beside a rustls one, and crane-sim driving a whole
//! move over TLS.
//!
//! pymodbus (≥ 3.8) and openssl are installed by `.ci/run`; without them the
//! tests that use them are skipped with a note, except under `CI`, where a
//! missing tool fails.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::server::read_pdu;
use crane_testkit::tls::{self, Ca, ClientOpts, Issued};
use tokio::io::AsyncReadExt;
use tokio_rustls::rustls;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();
/// The unit id an S7 MB_CLIENT sends.
const UNIT: u8 = 255;

/// A PKI and a config with `[server.tls]` in a temporary directory.
struct Fixture {
    dir: tempfile::TempDir,
    ca: Ca,
    ca_path: PathBuf,
    server: Issued,
    config: PathBuf,
}

impl Fixture {
    /// `tls_extra`: more `[server.tls]` keys; `toml`: more config before it.
    fn new(toml: &str, tls_extra: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let ca = Ca::new("crane test CA");
        let ca_path = ca.write(dir.path(), "ca.pem");
        let server = ca.server(dir.path(), "server");
        let text = format!(
            "{toml}\n{}",
            tls::server_tls_toml(&server, &ca_path, tls_extra)
        );
        let config = daemon::config_file(&dir, &text);
        Self {
            dir,
            ca,
            ca_path,
            server,
            config,
        }
    }

    fn client(&self, name: &str, role: Option<&str>) -> Issued {
        self.ca.client(
            self.dir.path(),
            name,
            ClientOpts {
                role,
                ..ClientOpts::default()
            },
        )
    }

    fn client_config(&self, c: Option<&Issued>) -> std::sync::Arc<rustls::ClientConfig> {
        tls::client_config(&[self.ca.der()], c, None)
    }

    /// The daemon on this config (plain Modbus on 127.0.0.1:0 too) and its
    /// TLS address.
    fn start(&self, extra: &[&str]) -> (Daemon, SocketAddr) {
        let mut args = vec!["--config", self.config.to_str().unwrap()];
        args.extend_from_slice(extra);
        let d = Daemon::start(BIN, &args);
        let addr = tls::tls_addr(&d);
        (d, addr)
    }
}

/// Whether the server refused: the handshake failed, or (TLS 1.3 sends a
/// refused client certificate's alert after the client finished) the first
/// request did.
async fn refused(addr: SocketAddr, config: std::sync::Arc<rustls::ClientConfig>) -> bool {
    match tls::connect(addr, config).await {
        Err(_) => true,
        Ok(mut s) => tls::request(&mut s, 1, UNIT, &read_pdu(0, 1))
            .await
            .is_err(),
    }
}

fn fc6(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x06, a0, a1, v0, v1]
}

fn fc16(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x10, a0, a1, 0, 1, 2, v0, v1]
}

fn fc23(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x17, a0, a1, 0, 1, a0, a1, 0, 1, 2, v0, v1]
}

/// The value a read of one register answered.
fn word(pdu: &[u8]) -> u16 {
    assert_eq!(pdu.len(), 4, "a one-register read answer: {pdu:02x?}");
    u16::from_be_bytes([pdu[2], pdu[3]])
}

/// The next log line containing `needle` within 10 s.
fn wait_log(d: &Daemon, needle: &str) -> String {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = d
            .stderr
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("daemon never logged {needle:?}"));
        if line.contains(needle) {
            return line;
        }
    }
}

#[test]
fn writer_writes_reader_reads_and_gets_01_unknown_role_gets_01_for_everything() {
    let fx = Fixture::new("", "");
    let map = daemon::Map::from_binary(BIN, Some(&fx.config));
    let hb = map.addr("plc.heartbeat");
    let ctl = map.addr("controller.heartbeat");
    let (d, addr) = fx.start(&["--http", "127.0.0.1:0"]);
    let http = tls::wait_addr(&d, "console at http://", '/');
    let plc = fx.client("plc", Some("plc"));
    let monitor = fx.client("monitor", Some("monitor"));
    let guest = fx.client("guest", Some("guest"));
    daemon::rt().block_on(async {
        let mut w = tls::connect(addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        assert_eq!(
            tls::request(&mut w, 1, UNIT, &fc16(hb, 4711))
                .await
                .unwrap(),
            [0x10, (hb >> 8) as u8, hb as u8, 0, 1]
        );
        assert_eq!(
            word(
                &tls::request(&mut w, 2, UNIT, &read_pdu(hb, 1))
                    .await
                    .unwrap()
            ),
            4711
        );
        let mut r = tls::connect(addr, fx.client_config(Some(&monitor)))
            .await
            .unwrap();
        assert_eq!(
            word(
                &tls::request(&mut r, 1, UNIT, &read_pdu(hb, 1))
                    .await
                    .unwrap()
            ),
            4711,
            "the reader reads the PLC block"
        );
        let c0 = word(
            &tls::request(&mut r, 2, UNIT, &read_pdu(ctl, 1))
                .await
                .unwrap(),
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
        let c1 = word(
            &tls::request(&mut r, 3, UNIT, &read_pdu(ctl, 1))
                .await
                .unwrap(),
        );
        assert_ne!(c0, c1, "and the controller block (the heartbeat moves)");
        for (tid, pdu) in [(4, fc6(hb, 1)), (5, fc16(hb, 2)), (6, fc23(hb, 3))] {
            let f = pdu[0];
            assert_eq!(
                tls::request(&mut r, tid, UNIT, &pdu).await.unwrap(),
                [f | 0x80, 0x01],
                "a reader's FC{f} answers exception 01"
            );
        }
        assert_eq!(
            word(
                &tls::request(&mut w, 3, UNIT, &read_pdu(hb, 1))
                    .await
                    .unwrap()
            ),
            4711,
            "nothing changed"
        );
        // A role in neither list: through the handshake, then 01 for everything.
        let mut g = tls::connect(addr, fx.client_config(Some(&guest)))
            .await
            .unwrap();
        assert_eq!(
            tls::request(&mut g, 1, UNIT, &read_pdu(hb, 1))
                .await
                .unwrap(),
            [0x83, 0x01]
        );
        assert_eq!(
            tls::request(&mut g, 2, UNIT, &fc16(hb, 9)).await.unwrap(),
            [0x90, 0x01]
        );
    });
    let (status, metrics) = crane_testkit::console::request(http, "GET", "/metrics");
    assert_eq!(status, 200);
    for series in [
        r#"crane_modbus_denied_total{role="monitor",function="6"} 1"#,
        r#"crane_modbus_denied_total{role="monitor",function="16"} 1"#,
        r#"crane_modbus_denied_total{role="monitor",function="23"} 1"#,
        r#"crane_modbus_denied_total{role="other",function="3"} 1"#,
        r#"crane_modbus_denied_total{role="other",function="16"} 1"#,
    ] {
        assert!(metrics.contains(series), "{series} missing:\n{metrics}");
    }
    let log = d.log_lines().join("\n");
    assert!(log.contains("request denied"), "denial not logged:\n{log}");
}

#[test]
fn no_certificate_another_ca_expired_no_role_and_tls_1_1_are_refused() {
    let fx = Fixture::new("", "");
    let (d, addr) = fx.start(&[]);
    let other_ca = Ca::new("someone else's CA");
    let stranger = other_ca.client(
        fx.dir.path(),
        "stranger",
        ClientOpts {
            role: Some("plc"),
            ..ClientOpts::default()
        },
    );
    let expired = fx.ca.client(
        fx.dir.path(),
        "expired",
        ClientOpts {
            role: Some("plc"),
            expired: true,
        },
    );
    let no_role = fx.client("norole", None);
    let good = fx.client("plc", Some("plc"));
    daemon::rt().block_on(async {
        assert!(
            refused(addr, fx.client_config(None)).await,
            "no certificate"
        );
        assert!(
            refused(addr, fx.client_config(Some(&stranger))).await,
            "another CA"
        );
        assert!(
            refused(addr, fx.client_config(Some(&expired))).await,
            "expired"
        );
        assert!(
            refused(addr, fx.client_config(Some(&no_role))).await,
            "no role"
        );
        // Both versions the contract allows work.
        for v in [&rustls::version::TLS12, &rustls::version::TLS13] {
            let cfg = tls::client_config(&[fx.ca.der()], Some(&good), Some(&[v]));
            let mut s = tls::connect(addr, cfg).await.unwrap();
            tls::request(&mut s, 1, UNIT, &read_pdu(0, 1))
                .await
                .unwrap();
        }
    });
    let log = d.log_lines().join("\n");
    assert!(
        log.contains("TLS handshake failed"),
        "refusals not logged:\n{log}"
    );
    // openssl: TLS 1.1 (allowed at security level 0 on the client side, so
    // the refusal is the daemon's), then a TLS 1.2 client without a
    // certificate, then the good one, as a control.
    let Some(openssl) = tool("openssl", &["version"]) else {
        return;
    };
    let s_client = |args: &[&str]| -> (bool, String) {
        let out = Command::new(&openssl)
            .args(["s_client", "-connect", &addr.to_string(), "-CAfile"])
            .arg(&fx.ca_path)
            .args(args)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let established = text.contains("Verify return code: 0 (ok)")
            && !text.contains("alert")
            && out.status.success();
        (established, text)
    };
    let cert = good.cert.to_str().unwrap();
    let key = good.key.to_str().unwrap();
    let (ok, text) = s_client(&[
        "-tls1_1",
        "-cipher",
        "DEFAULT@SECLEVEL=0",
        "-cert",
        cert,
        "-key",
        key,
    ]);
    assert!(!ok, "TLS 1.1 was accepted:\n{text}");
    assert!(
        text.contains("alert"),
        "TLS 1.1 not refused by the daemon:\n{text}"
    );
    // The same client, ciphers and certificate at TLS 1.2 get in: the version
    // was the reason.
    let (ok, text) = s_client(&[
        "-tls1_2",
        "-cipher",
        "DEFAULT@SECLEVEL=0",
        "-cert",
        cert,
        "-key",
        key,
    ]);
    assert!(
        ok,
        "openssl s_client at TLS 1.2, security level 0, failed:\n{text}"
    );
    let (ok, text) = s_client(&["-tls1_2"]);
    assert!(
        !ok,
        "a TLS 1.2 client without certificate was accepted:\n{text}"
    );
    let (ok, text) = s_client(&["-tls1_2", "-cert", cert, "-key", key]);
    assert!(
        ok,
        "openssl s_client with the PLC's certificate failed:\n{text}"
    );
}

#[test]
fn server_writers_still_applies_a_writer_role_from_another_address_is_a_reader() {
    // The PLC is 127.0.0.2; 127.0.0.1 may connect but not write.
    let fx = Fixture::new(
        "[server]\nclients = [\"127.0.0.0/8\"]\nwriters = [\"127.0.0.2/32\"]\n",
        "",
    );
    let (_d, addr) = fx.start(&[]);
    let plc = fx.client("plc", Some("plc"));
    daemon::rt().block_on(async {
        let tcp = crane_testkit::server::connect_from([127, 0, 0, 1], addr).await;
        let mut elsewhere = tls::over(tcp, addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        tls::request(&mut elsewhere, 1, UNIT, &read_pdu(0, 1))
            .await
            .unwrap();
        assert_eq!(
            tls::request(&mut elsewhere, 2, UNIT, &fc16(0, 5))
                .await
                .unwrap(),
            [0x90, 0x01],
            "the PLC's certificate from another address may not write"
        );
        let tcp = crane_testkit::server::connect_from([127, 0, 0, 2], addr).await;
        let mut at_home = tls::over(tcp, addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        assert_eq!(
            tls::request(&mut at_home, 1, UNIT, &fc16(0, 5))
                .await
                .unwrap()[0],
            0x10
        );
    });
}

#[test]
fn without_require_role_a_certificate_without_role_is_a_reader() {
    let fx = Fixture::new("", "require_role = false");
    let (_d, addr) = fx.start(&[]);
    let no_role = fx.client("norole", None);
    daemon::rt().block_on(async {
        let mut s = tls::connect(addr, fx.client_config(Some(&no_role)))
            .await
            .unwrap();
        tls::request(&mut s, 1, UNIT, &read_pdu(0, 1))
            .await
            .unwrap();
        assert_eq!(
            tls::request(&mut s, 2, UNIT, &fc6(0, 1)).await.unwrap(),
            [0x86, 0x01]
        );
    });
}

#[test]
fn a_silent_client_is_closed_after_the_handshake_timeout_and_handshakes_are_bounded() {
    // max_connections 2: 2 handshakes in flight, + 1 for peers in writers.
    let fx = Fixture::new(
        "[server]\nmax_connections = 2\nreserved_for_writers = 1\n",
        "handshake_timeout_ms = 400",
    );
    let (_d, addr) = fx.start(&[]);
    let plc = fx.client("plc", Some("plc"));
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
        let mut s = tls::connect(addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        tls::request(&mut s, 1, UNIT, &read_pdu(0, 1))
            .await
            .unwrap();
    });
}

#[test]
fn a_reader_flood_over_tls_never_displaces_the_writer() {
    let fx = Fixture::new(
        "[server]\nmax_connections = 3\nreserved_for_writers = 1\n",
        "",
    );
    let (_d, addr) = fx.start(&[]);
    let plc = fx.client("plc", Some("plc"));
    let monitor = fx.client("monitor", Some("monitor"));
    daemon::rt().block_on(async {
        let mut w = tls::connect(addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        tls::request(&mut w, 1, UNIT, &fc16(0, 1)).await.unwrap();
        let mut readers = Vec::new();
        for i in 0..12u16 {
            let mut r = tls::connect(addr, fx.client_config(Some(&monitor)))
                .await
                .unwrap();
            tls::request(&mut r, i, UNIT, &read_pdu(0, 1))
                .await
                .unwrap();
            readers.push(r);
            // The writer is never the one that gives way.
            assert_eq!(
                tls::request(&mut w, i + 2, UNIT, &fc16(0, i + 2))
                    .await
                    .unwrap()[0],
                0x10
            );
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
    let fx = Fixture::new(
        "[server]\nmax_connections = 4\nreserved_for_writers = 1\nclients = [\"127.0.0.0/8\"]\nwriters = [\"127.0.0.2/32\"]\n",
        "handshake_timeout_ms = 300",
    );
    let (d, addr) = fx.start(&[]);
    let plc = fx.client("plc", Some("plc"));
    let monitor = fx.client("monitor", Some("monitor"));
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
        let tcp = crane_testkit::server::connect_from([127, 0, 0, 2], addr).await;
        let mut w = tls::over(tcp, addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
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

#[test]
fn sighup_rotates_the_certificates_and_a_broken_file_keeps_the_old_set() {
    let fx = Fixture::new("", "");
    let (d, addr) = fx.start(&[]);
    let plc1 = fx.client("plc1", Some("plc"));
    // The new chain: another CA, server certificate and PLC certificate.
    let next = tempfile::tempdir().unwrap();
    let ca2 = Ca::new("crane test CA 2026");
    let server2 = ca2.server(next.path(), "server");
    let plc2 = ca2.client(
        next.path(),
        "plc2",
        ClientOpts {
            role: Some("plc"),
            ..ClientOpts::default()
        },
    );
    let cfg2 = tls::client_config(&[ca2.der()], Some(&plc2), None);
    let pid = d.child.id().to_string();
    let hup = || {
        assert!(Command::new("kill")
            .args(["-HUP", &pid])
            .status()
            .unwrap()
            .success());
    };
    daemon::rt().block_on(async {
        let mut old = tls::connect(addr, fx.client_config(Some(&plc1)))
            .await
            .unwrap();
        tls::request(&mut old, 1, UNIT, &fc16(0, 1)).await.unwrap();
        assert!(
            refused(addr, cfg2.clone()).await,
            "the new chain before SIGHUP"
        );
        std::fs::write(&fx.server.cert, &server2.cert_pem).unwrap();
        std::fs::write(&fx.server.key, &server2.key_pem).unwrap();
        std::fs::write(&fx.ca_path, ca2.pem()).unwrap();
        hup();
        wait_log(&d, "TLS certificate, key and client CA re-read");
        tls::request(&mut old, 2, UNIT, &fc16(0, 2))
            .await
            .expect("the established connection keeps its session");
        let mut new = tls::connect(addr, cfg2.clone()).await.unwrap();
        tls::request(&mut new, 1, UNIT, &fc16(0, 3)).await.unwrap();
        let old_chain = tls::client_config(&[ca2.der()], Some(&plc1), None);
        assert!(
            refused(addr, old_chain).await,
            "a client of the old CA after SIGHUP"
        );
        // A broken key: logged, the set of the last good load stays.
        std::fs::write(&fx.server.key, "not a key\n").unwrap();
        hup();
        let line = wait_log(&d, "TLS files not reloaded");
        assert!(line.contains("server.tls.key"), "{line}");
        let mut again = tls::connect(addr, cfg2.clone()).await.unwrap();
        tls::request(&mut again, 1, UNIT, &read_pdu(0, 1))
            .await
            .unwrap();
        tls::request(&mut old, 3, UNIT, &read_pdu(0, 1))
            .await
            .unwrap();
    });
}

#[test]
fn bad_tls_files_are_config_errors_and_the_daemon_does_not_start() {
    let fx = Fixture::new("", "");
    let other = Ca::new("other").server(fx.dir.path(), "other");
    let check = |text: &str| -> (bool, String) {
        let p = fx.dir.path().join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let out = Command::new(BIN)
            .arg("check-config")
            .arg(&p)
            .output()
            .unwrap();
        (
            out.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        )
    };
    let base = |cert: &Path, key: &Path, ca: &Path| {
        format!(
            "[server.tls]\nlisten = \"127.0.0.1:0\"\ncert = {cert:?}\nkey = {key:?}\nclient_ca = {ca:?}\n"
        )
    };
    let (ok, text) = check(&base(&fx.server.cert, &fx.server.key, &fx.ca_path));
    assert!(ok, "{text}");
    assert!(text.contains("TLS 127.0.0.1:0"), "{text}");
    let missing = fx.dir.path().join("missing.pem");
    let (ok, text) = check(&base(&missing, &fx.server.key, &fx.ca_path));
    assert!(
        !ok && text.contains("server.tls.cert") && text.contains("cannot read"),
        "{text}"
    );
    // A key where the certificate should be, and the reverse.
    let (ok, text) = check(&base(&fx.server.key, &fx.server.key, &fx.ca_path));
    assert!(
        !ok && text.contains("server.tls.cert") && text.contains("no PEM certificate"),
        "{text}"
    );
    let (ok, text) = check(&base(&fx.server.cert, &fx.server.cert, &fx.ca_path));
    assert!(
        !ok && text.contains("server.tls.key") && text.contains("private key"),
        "{text}"
    );
    // A key that is not the certificate's.
    let (ok, text) = check(&base(&fx.server.cert, &other.key, &fx.ca_path));
    assert!(
        !ok && text.contains("does not belong to the certificate"),
        "{text}"
    );
    let (ok, text) = check("[server.tls]\nlisten = \"127.0.0.1:0\"\n");
    assert!(!ok && text.contains("server.tls.client_ca"), "{text}");
    let (ok, text) = check(&format!(
        "{}handshake_timeout_ms = 0\nreader_roles = [\"plc\"]\n",
        base(&fx.server.cert, &fx.server.key, &fx.ca_path)
    ));
    assert!(
        !ok && text.contains("handshake_timeout_ms") && text.contains("writer_roles too"),
        "{text}"
    );
    let (ok, text) = check("[server]\nlisten = \"\"\n");
    assert!(
        !ok && text.contains("nothing would serve the PLC"),
        "{text}"
    );
    // The daemon refuses to start on a key that is not the certificate's.
    let p = fx.dir.path().join("bad.toml");
    std::fs::write(&p, base(&fx.server.cert, &other.key, &fx.ca_path)).unwrap();
    let out = Command::new(BIN)
        .args([
            "run",
            "--listen",
            "127.0.0.1:0",
            "--http",
            "",
            "--state-dir",
            "",
            "--config",
        ])
        .arg(&p)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("does not belong to the certificate"), "{err}");
}

#[test]
fn tls_only_daemon_with_plain_modbus_off() {
    let fx = Fixture::new("", "");
    let d = Daemon::start(
        BIN,
        &[
            "--config",
            fx.config.to_str().unwrap(),
            "--listen",
            "",
            "--tls-listen",
            "127.0.0.1:0",
        ],
    );
    // "listening on" names the TLS listener when plain Modbus is off.
    let addr = d.addr;
    let plc = fx.client("plc", Some("plc"));
    daemon::rt().block_on(async {
        let mut s = tls::connect(addr, fx.client_config(Some(&plc)))
            .await
            .unwrap();
        tls::request(&mut s, 1, UNIT, &fc16(0, 7)).await.unwrap();
    });
}

/// `name` if it runs (`args` exits 0); `None` with a note when absent, a
/// panic under `CI`.
fn tool(name: &str, args: &[&str]) -> Option<String> {
    crane_testkit::tool::external(name, args, name).map(|_| name.to_string())
}

const PYMODBUS_CLIENT: &str = r#"
import json, ssl, sys
import pymodbus
from pymodbus.client import ModbusTlsClient

host, port, ca, cert, key, hb = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], int(sys.argv[6])
ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
ctx.load_verify_locations(ca)
# pymodbus's sync TLS client wraps the socket without server_hostname; the
# chain is still verified (CERT_REQUIRED) against the test's CA.
ctx.check_hostname = False
if cert:
    ctx.load_cert_chain(cert, key)
client = ModbusTlsClient(host, port=port, sslctx=ctx, timeout=2, retries=0)
out = {"version": pymodbus.__version__, "connected": bool(client.connect())}

def unit(call, *args, **kw):
    # pymodbus 3.10 renamed `slave` to `device_id`
    try:
        return call(*args, device_id=255, **kw)
    except TypeError:
        return call(*args, slave=255, **kw)

def outcome(rr):
    if rr.isError():
        return {"error": True, "exception_code": getattr(rr, "exception_code", None)}
    return {"error": False, "registers": list(getattr(rr, "registers", []) or [])}

try:
    out["read"] = outcome(unit(client.read_holding_registers, hb, count=20))
    out["write"] = outcome(unit(client.write_register, hb, 4242))
    out["write_multiple"] = outcome(unit(client.write_registers, hb, [4343]))
    out["read_after"] = outcome(unit(client.read_holding_registers, hb, count=1))
except Exception as e:
    out["exception"] = repr(e)
client.close()
print(json.dumps(out))
"#;

#[test]
fn pymodbus_tls_client_writer_writes_reader_gets_01_and_no_certificate_is_refused() {
    let Some(python) = tool("python3", &["-c", "import pymodbus"]) else {
        return;
    };
    let fx = Fixture::new("", "");
    let map = daemon::Map::from_binary(BIN, Some(&fx.config));
    let hb = map.addr("plc.heartbeat").to_string();
    let (_d, addr) = fx.start(&[]);
    let script = fx.dir.path().join("client.py");
    std::fs::write(&script, PYMODBUS_CLIENT).unwrap();
    let run = |c: Option<&Issued>| -> serde_json::Value {
        let (cert, key) = c.map_or((String::new(), String::new()), |c| {
            (c.cert.display().to_string(), c.key.display().to_string())
        });
        let out = Command::new(&python)
            .arg(&script)
            .args(["127.0.0.1", &addr.port().to_string()])
            .arg(&fx.ca_path)
            .args([&cert, &key, &hb])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(text.trim())
            .unwrap_or_else(|e| panic!("{e}: {text}{}", String::from_utf8_lossy(&out.stderr)))
    };
    let plc = run(Some(&fx.client("plc", Some("plc"))));
    assert_eq!(plc["connected"], true, "{plc}");
    assert_eq!(plc["read"]["error"], false, "{plc}");
    assert_eq!(plc["write"]["error"], false, "{plc}");
    assert_eq!(plc["write_multiple"]["error"], false, "{plc}");
    assert_eq!(plc["read_after"]["registers"][0], 4343, "{plc}");

    let monitor = run(Some(&fx.client("monitor", Some("monitor"))));
    assert_eq!(monitor["read"]["error"], false, "{monitor}");
    assert_eq!(
        monitor["read"]["registers"].as_array().map(Vec::len),
        Some(20),
        "{monitor}"
    );
    assert_eq!(monitor["write"]["exception_code"], 1, "{monitor}");
    assert_eq!(monitor["write_multiple"]["exception_code"], 1, "{monitor}");
    assert_eq!(
        monitor["read_after"]["registers"][0], 4343,
        "nothing changed: {monitor}"
    );

    let anonymous = run(None);
    assert!(
        anonymous["connected"] == false
            || anonymous.get("exception").is_some()
            || anonymous["read"]["error"] == true,
        "a pymodbus client without certificate was served: {anonymous}"
    );
    assert!(anonymous["read"].get("registers").is_none(), "{anonymous}");
}

#[test]
fn crane_sim_drives_a_whole_move_over_tls() {
    let fx = Fixture::new("", "");
    // A commissioned config (as the operator's workflow), with [server.tls].
    let cfg = fx.dir.path().join("crane.toml");
    let out = Command::new(BIN.sim())
        .args(["commission", "--scenario"])
        .arg(crane_testkit::sim::scenario("short_move"))
        .arg("--out")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        crane_testkit::sim::describe(&out)
    );
    let mut text = std::fs::read_to_string(&cfg).unwrap();
    text += "\n";
    text += &tls::server_tls_toml(&fx.server, &fx.ca_path, "");
    std::fs::write(&cfg, text).unwrap();
    // TLS only: plain Modbus off.
    let d = Daemon::start(BIN, &["--config", cfg.to_str().unwrap(), "--listen", ""]);
    let plc = fx.client("plc", Some("plc"));
    let addr = d.addr.to_string();
    // Rotation during the move (the same files re-read): the PLC's
    // established session is not disturbed.
    let pid = d.child.id().to_string();
    let hup = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(4));
        Command::new("kill").args(["-HUP", &pid]).status().unwrap()
    });
    let out = Command::new(BIN.sim())
        .args(["run", "--quiet", "--json", "--connect", &addr, "--config"])
        .arg(&cfg)
        .arg("--scenario")
        .arg(crane_testkit::sim::scenario("short_move"))
        .arg("--tls-cert")
        .arg(&plc.cert)
        .arg("--tls-key")
        .arg(&plc.key)
        .arg("--tls-ca")
        .arg(&fx.ca_path)
        .output()
        .unwrap();
    let text = crane_testkit::sim::describe(&out);
    let r: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let trolley = crane_testkit::sim::axis(&r, "trolley");
    eprintln!(
        "over TLS: trolley final_error_mm = {}",
        crane_testkit::sim::f(trolley, "final_error_mm")
    );
    assert!(
        crane_testkit::sim::f(trolley, "final_error_mm") <= 5.0,
        "{text}"
    );
    assert!(out.status.success(), "{text}");
    assert!(hup.join().unwrap().success());
    wait_log(&d, "TLS certificate, key and client CA re-read");
    assert_eq!(
        crane_testkit::sim::u(&r, "connects"),
        1,
        "the PLC's TLS connection was never re-made: {text}"
    );
}
