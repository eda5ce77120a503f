//! `[server.tls]` (Modbus/TCP Security): the keys checked into a
//! [`TlsConfig`]. The PEM files are read here, so a missing file, a file
//! that is not PEM of the right kind (certificates, a private key) or an
//! empty one is a problem of the config; that the key belongs to the
//! certificate and the certificates parse as X.509 is checked by the daemon
//! when it builds its TLS acceptor (`crane-planner check-config` does both).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer};

use super::error::Problems;
use super::raw::RawTls;
use super::TlsConfig;

/// `Some(None)`: TLS off (`listen = ""`); `Some(Some(_))`: valid; `None`: a
/// problem was pushed.
pub(super) fn validate_tls(
    p: &mut Problems,
    raw: &RawTls,
    plain: Option<SocketAddr>,
    http: Option<SocketAddr>,
) -> Option<Option<TlsConfig>> {
    let before = p.0.len();
    let listen = match raw.listen.trim() {
        "" => return Some(None),
        text => match text.parse::<SocketAddr>() {
            Ok(a) if a.port() != 0 && plain == Some(a) => {
                p.push("server.tls.listen", format!("{a} is server.listen already"));
                None
            }
            Ok(a) if a.port() != 0 && http == Some(a) => {
                p.push("server.tls.listen", format!("{a} is http.listen already"));
                None
            }
            Ok(a) => Some(a),
            Err(_) => {
                p.push(
                    "server.tls.listen",
                    format!(
                        "must be IP:port (e.g. 0.0.0.0:802), or \"\" to turn Modbus/TCP Security off, got {:?}",
                        raw.listen
                    ),
                );
                None
            }
        },
    };
    let cert = pem_file(p, "server.tls.cert", &raw.cert, Pem::Certificates);
    let key = pem_file(p, "server.tls.key", &raw.key, Pem::PrivateKey);
    let client_ca = pem_file(p, "server.tls.client_ca", &raw.client_ca, Pem::Certificates);
    let writer_roles = roles(p, "server.tls.writer_roles", &raw.writer_roles);
    let reader_roles = roles(p, "server.tls.reader_roles", &raw.reader_roles);
    if let Some(both) = raw
        .reader_roles
        .iter()
        .find(|r| raw.writer_roles.contains(r))
    {
        p.push(
            "server.tls.reader_roles",
            format!("{both:?} is in writer_roles too; a role is one or the other"),
        );
    }
    if writer_roles.as_ref().is_some_and(Vec::is_empty) {
        p.push(
            "server.tls.writer_roles",
            "must not be empty (the PLC could not command the crane over TLS)",
        );
    }
    let handshake_ms: Option<u64> = p.int(
        "server.tls.handshake_timeout_ms",
        raw.handshake_timeout_ms,
        1..=60_000,
    );
    if p.0.len() > before {
        return None;
    }
    Some(Some(TlsConfig {
        listen: listen?,
        cert: cert?,
        key: key?,
        client_ca: client_ca?,
        writer_roles: writer_roles?,
        reader_roles: reader_roles?,
        require_role: raw.require_role,
        handshake_timeout: Duration::from_millis(handshake_ms?),
    }))
}

#[derive(Clone, Copy)]
enum Pem {
    Certificates,
    PrivateKey,
}

/// The path, if it names a readable PEM file of the expected kind.
fn pem_file(p: &mut Problems, key: &str, path: &str, kind: Pem) -> Option<PathBuf> {
    if path.trim().is_empty() {
        p.push(key, "must name a PEM file when server.tls.listen is set");
        return None;
    }
    let path = PathBuf::from(path);
    match check_pem(&path, kind) {
        Ok(()) => Some(path),
        Err(why) => {
            p.push(key, format!("{}: {why}", path.display()));
            None
        }
    }
}

/// Why `path` is not a PEM file of `kind` .
fn check_pem(path: &Path, kind: Pem) -> Result<(), String> {
    let text = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    match kind {
        Pem::Certificates => {
            let mut n = 0usize;
            for c in CertificateDer::pem_slice_iter(&text) {
                c.map_err(|e| format!("not a PEM certificate file: {e}"))?;
                n += 1;
            }
            if n == 0 {
                return Err("holds no PEM certificate (-----BEGIN CERTIFICATE-----)".into());
            }
            Ok(())
        }
        Pem::PrivateKey => PrivateKeyDer::from_pem_slice(&text).map(drop).map_err(|e| {
            format!(
                "holds no PEM private key (PKCS#8 -----BEGIN PRIVATE KEY-----, PKCS#1 RSA or SEC1 EC): {e}"
            )
        }),
    }
}

fn roles(p: &mut Problems, key: &str, list: &[String]) -> Option<Vec<String>> {
    let mut out: Vec<String> = Vec::with_capacity(list.len());
    for r in list {
        if r.trim().is_empty() || r.trim() != r {
            p.push(
                key,
                format!("a role must be a non-empty word without surrounding blanks, got {r:?}"),
            );
            return None;
        }
        if !out.contains(r) {
            out.push(r.clone());
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use crate::config::from_toml_str;

    const CERT: &str = "-----BEGIN CERTIFICATE-----\nMIIB\n-----END CERTIFICATE-----\n";
    const KEY: &str = "-----BEGIN PRIVATE KEY-----\nMIIB\n-----END PRIVATE KEY-----\n";

    fn files() -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in [("s.pem", CERT), ("s.key", KEY), ("ca.pem", CERT)] {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        let p = |n: &str| dir.path().join(n).display().to_string();
        let toml = format!(
            "[server.tls]\nlisten = \"0.0.0.0:802\"\ncert = {:?}\nkey = {:?}\nclient_ca = {:?}\n",
            p("s.pem"),
            p("s.key"),
            p("ca.pem")
        );
        (dir, toml)
    }

    #[test]
    fn off_by_default_and_the_defaults_of_the_contract() {
        assert_eq!(from_toml_str("").unwrap().server.tls, None);
        let (_dir, toml) = files();
        let tls = from_toml_str(&toml).unwrap().server.tls.unwrap();
        assert_eq!(tls.listen, "0.0.0.0:802".parse().unwrap());
        assert_eq!(tls.writer_roles, ["plc"]);
        assert_eq!(tls.reader_roles, ["monitor"]);
        assert!(tls.require_role);
        assert_eq!(tls.handshake_timeout.as_millis(), 2000);
    }

    #[test]
    fn plain_off_with_tls_on_and_nothing_at_all() {
        let (_dir, toml) = files();
        let c = from_toml_str(&format!("[server]\nlisten = \"\"\n{toml}")).unwrap();
        assert_eq!(c.server.listen, None);
        let e = from_toml_str("[server]\nlisten = \"\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("nothing would serve the PLC"), "{e}");
    }

    #[test]
    fn every_bad_value_is_named() {
        let e = from_toml_str(
            "[server.tls]\nlisten = \"802\"\ncert = \"/nonexistent/c.pem\"\nwriter_roles = []\nreader_roles = [\" x\"]\nhandshake_timeout_ms = 0\n",
        )
        .unwrap_err()
        .to_string();
        for key in [
            "server.tls.listen",
            "server.tls.cert",
            "server.tls.key",
            "server.tls.client_ca",
            "server.tls.writer_roles",
            "server.tls.reader_roles",
            "server.tls.handshake_timeout_ms",
        ] {
            assert!(e.contains(key), "{key} not named:\n{e}");
        }
        assert!(e.contains("cannot read"), "{e}");
        let (dir, toml) = files();
        // A certificate where the key should be, and the reverse.
        let swapped = toml
            .replace("s.key", "TMP")
            .replace("s.pem", "s.key")
            .replace("TMP", "s.pem");
        let e = from_toml_str(&swapped).unwrap_err().to_string();
        assert!(
            e.contains("no PEM certificate") && e.contains("no PEM private key"),
            "{e}"
        );
        let e = from_toml_str(&format!("{toml}reader_roles = [\"plc\"]\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("writer_roles too"), "{e}");
        let e = from_toml_str(&format!("{toml}colour = 1\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("colour"), "{e}");
        drop(dir);
    }
}
