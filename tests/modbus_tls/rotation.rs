//! Certificate rotation by SIGHUP (established sessions keep theirs, a broken
//! file keeps the last good set), and crane-sim driving a whole move over TLS
//! through a rotation.

use std::process::Command;
use std::time::Duration;

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::server::read_pdu;
use crane_testkit::tls::{self, Ca};

use crate::fixture::{ask, fc16, hup, refused, wait_log, Fixture, BIN, UNIT};

#[test]
fn sighup_rotates_the_certificates_and_a_broken_file_keeps_the_old_set() {
    let (fx, d, addr) = Fixture::started("", "");
    let plc1 = fx.client("plc1", Some("plc"));
    // The new chain: another CA, server certificate and PLC certificate.
    let next = tempfile::tempdir().unwrap();
    let ca2 = Ca::new("crane test CA 2026");
    let server2 = ca2.server(next.path(), "server");
    let plc2 = ca2.client_with_role(next.path(), "plc2", Some("plc"));
    let cfg2 = tls::client_config(&[ca2.der()], Some(&plc2), None);
    let pid = d.child.id();
    daemon::rt().block_on(async {
        let mut old = fx.session(addr, &plc1).await;
        ask(&mut old, 1, &fc16(0, 1)).await;
        assert!(
            refused(addr, cfg2.clone()).await,
            "the new chain before SIGHUP"
        );
        std::fs::write(&fx.server.cert, &server2.cert_pem).unwrap();
        std::fs::write(&fx.server.key, &server2.key_pem).unwrap();
        std::fs::write(&fx.ca_path, ca2.pem()).unwrap();
        assert!(hup(pid).success());
        wait_log(&d, "TLS certificate, key and client CA re-read");
        tls::request(&mut old, 2, UNIT, &fc16(0, 2))
            .await
            .expect("the established connection keeps its session");
        let mut new = tls::connect(addr, cfg2.clone()).await.unwrap();
        ask(&mut new, 1, &fc16(0, 3)).await;
        let old_chain = tls::client_config(&[ca2.der()], Some(&plc1), None);
        assert!(
            refused(addr, old_chain).await,
            "a client of the old CA after SIGHUP"
        );
        // A broken key: logged, the set of the last good load stays.
        std::fs::write(&fx.server.key, "not a key\n").unwrap();
        assert!(hup(pid).success());
        let line = wait_log(&d, "TLS files not reloaded");
        assert!(line.contains("server.tls.key"), "{line}");
        let mut again = tls::connect(addr, cfg2.clone()).await.unwrap();
        ask(&mut again, 1, &read_pdu(0, 1)).await;
        ask(&mut old, 3, &read_pdu(0, 1)).await;
    });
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
    let plc = fx.plc();
    let addr = d.addr.to_string();
    // Rotation during the move (the same files re-read): the PLC's
    // established session is not disturbed.
    let pid = d.child.id();
    let rotation = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(4));
        hup(pid)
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
    assert!(rotation.join().unwrap().success());
    wait_log(&d, "TLS certificate, key and client CA re-read");
    assert_eq!(
        crane_testkit::sim::u(&r, "connects"),
        1,
        "the PLC's TLS connection was never re-made: {text}"
    );
}
