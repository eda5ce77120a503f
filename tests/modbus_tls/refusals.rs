//! Who gets through the handshake: a certificate of this CA with a role, at
//! TLS 1.2 or 1.3; and TLS files that do not load are config errors.

use std::path::Path;
use std::process::Command;

use crane_testkit::daemon;
use crane_testkit::server::read_pdu;
use crane_testkit::tls::{self, Ca, ClientOpts};
use tokio_rustls::rustls;

use crate::fixture::{ask, refused, tool, Fixture, BIN};

#[test]
fn no_certificate_another_ca_expired_no_role_and_tls_1_1_are_refused() {
    let (fx, d, addr) = Fixture::started("", "");
    let other_ca = Ca::new("someone else's CA");
    let stranger = other_ca.client_with_role(fx.dir.path(), "stranger", Some("plc"));
    let expired = fx.ca.client(
        fx.dir.path(),
        "expired",
        ClientOpts {
            role: Some("plc"),
            expired: true,
        },
    );
    let no_role = fx.client("norole", None);
    let good = fx.plc();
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
            ask(&mut s, 1, &read_pdu(0, 1)).await;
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
    // `version`: `-tls1_1` or `-tls1_2`; `seclevel0`: allow the old ciphers
    // on the client side; `certified`: present the PLC's certificate.
    let s_client = |version: &str, seclevel0: bool, certified: bool| -> (bool, String) {
        let mut cmd = Command::new(&openssl);
        cmd.args([
            "s_client",
            "-connect",
            &addr.to_string(),
            version,
            "-CAfile",
        ])
        .arg(&fx.ca_path);
        if seclevel0 {
            cmd.args(["-cipher", "DEFAULT@SECLEVEL=0"]);
        }
        if certified {
            cmd.arg("-cert").arg(&good.cert).arg("-key").arg(&good.key);
        }
        let out = cmd.stdin(std::process::Stdio::null()).output().unwrap();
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
    let (ok, text) = s_client("-tls1_1", true, true);
    assert!(!ok, "TLS 1.1 was accepted:\n{text}");
    assert!(
        text.contains("alert"),
        "TLS 1.1 not refused by the daemon:\n{text}"
    );
    // The same client, ciphers and certificate at TLS 1.2 get in: the version
    // was the reason.
    let (ok, text) = s_client("-tls1_2", true, true);
    assert!(
        ok,
        "openssl s_client at TLS 1.2, security level 0, failed:\n{text}"
    );
    let (ok, text) = s_client("-tls1_2", false, false);
    assert!(
        !ok,
        "a TLS 1.2 client without certificate was accepted:\n{text}"
    );
    let (ok, text) = s_client("-tls1_2", false, true);
    assert!(
        ok,
        "openssl s_client with the PLC's certificate failed:\n{text}"
    );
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
