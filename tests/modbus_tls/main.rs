//! Modbus/TCP Security (issue 23) against the real daemon over loopback:
//! certificates made here with rcgen (the role extension, OID
//! 1.3.6.1.4.1.50316.802.1), clients no one here wrote (pymodbus's TLS client,
//! `openssl s_client`) beside a rustls one, and crane-sim driving a whole
//! move over TLS.
//!
//! pymodbus (≥ 3.8) and openssl are installed by `.ci/run`; without them the
//! tests that use them are skipped with a note, except under `CI`, where a
//! missing tool fails.
//!
//! Here: what a role may do. Beside: who gets in (`refusals`), what a flood
//! of clients or handshakes costs the PLC (`limits`), certificate rotation
//! and crane-sim over TLS (`rotation`), pymodbus as the client (`pymodbus`).

mod fixture;
mod limits;
mod pymodbus;
mod refusals;
mod rotation;

use std::time::Duration;

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::server::read_pdu;
use fixture::{ask, fc16, fc23, fc6, word, Fixture, BIN, PLC_AT_127_0_0_2};

#[test]
fn writer_writes_reader_reads_and_gets_01_unknown_role_gets_01_for_everything() {
    let fx = Fixture::new("", "");
    let map = daemon::Map::from_binary(BIN, Some(&fx.config));
    let hb = map.addr("plc.heartbeat");
    let ctl = map.addr("controller.heartbeat");
    let (d, addr) = fx.start(&["--http", "127.0.0.1:0"]);
    let http = crane_testkit::tls::wait_addr(&d, "console at http://", '/');
    let plc = fx.plc();
    let monitor = fx.monitor();
    let guest = fx.client("guest", Some("guest"));
    daemon::rt().block_on(async {
        let mut w = fx.session(addr, &plc).await;
        assert_eq!(
            ask(&mut w, 1, &fc16(hb, 4711)).await,
            [0x10, (hb >> 8) as u8, hb as u8, 0, 1]
        );
        assert_eq!(word(&ask(&mut w, 2, &read_pdu(hb, 1)).await), 4711);
        let mut r = fx.session(addr, &monitor).await;
        assert_eq!(
            word(&ask(&mut r, 1, &read_pdu(hb, 1)).await),
            4711,
            "the reader reads the PLC block"
        );
        let c0 = word(&ask(&mut r, 2, &read_pdu(ctl, 1)).await);
        tokio::time::sleep(Duration::from_millis(50)).await;
        let c1 = word(&ask(&mut r, 3, &read_pdu(ctl, 1)).await);
        assert_ne!(c0, c1, "and the controller block (the heartbeat moves)");
        for (tid, pdu) in [(4, fc6(hb, 1)), (5, fc16(hb, 2)), (6, fc23(hb, 3))] {
            let f = pdu[0];
            assert_eq!(
                ask(&mut r, tid, &pdu).await,
                [f | 0x80, 0x01],
                "a reader's FC{f} answers exception 01"
            );
        }
        assert_eq!(
            word(&ask(&mut w, 3, &read_pdu(hb, 1)).await),
            4711,
            "nothing changed"
        );
        // A role in neither list: through the handshake, then 01 for everything.
        let mut g = fx.session(addr, &guest).await;
        assert_eq!(ask(&mut g, 1, &read_pdu(hb, 1)).await, [0x83, 0x01]);
        assert_eq!(ask(&mut g, 2, &fc16(hb, 9)).await, [0x90, 0x01]);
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
fn server_writers_still_applies_a_writer_role_from_another_address_is_a_reader() {
    // The PLC is 127.0.0.2; 127.0.0.1 may connect but not write.
    let (fx, _d, addr) = Fixture::started(PLC_AT_127_0_0_2, "");
    let plc = fx.plc();
    daemon::rt().block_on(async {
        let mut elsewhere = fx.session_from([127, 0, 0, 1], addr, &plc).await;
        ask(&mut elsewhere, 1, &read_pdu(0, 1)).await;
        assert_eq!(
            ask(&mut elsewhere, 2, &fc16(0, 5)).await,
            [0x90, 0x01],
            "the PLC's certificate from another address may not write"
        );
        let mut at_home = fx.session_from([127, 0, 0, 2], addr, &plc).await;
        assert_eq!(ask(&mut at_home, 1, &fc16(0, 5)).await[0], 0x10);
    });
}

#[test]
fn without_require_role_a_certificate_without_role_is_a_reader() {
    let (fx, _d, addr) = Fixture::started("", "require_role = false");
    let no_role = fx.client("norole", None);
    daemon::rt().block_on(async {
        let mut s = fx.session(addr, &no_role).await;
        ask(&mut s, 1, &read_pdu(0, 1)).await;
        assert_eq!(ask(&mut s, 2, &fc6(0, 1)).await, [0x86, 0x01]);
    });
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
    let plc = fx.plc();
    daemon::rt().block_on(async {
        let mut s = fx.session(d.addr, &plc).await;
        ask(&mut s, 1, &fc16(0, 7)).await;
    });
}
