//! Modbus/TCP Security (`[server.tls]`): TLS 1.2/1.3 by rustls (ring, no
//! OpenSSL), a client certificate required and verified against
//! `client_ca` (chain, validity, key usage: rustls-webpki), and the client's
//! role read from its certificate's extension
//! [`ROLE_OID`] (an ASN.1 UTF8String, as the Modbus/TCP Security spec has it).
//!
//! - A certificate without a valid role (no extension, two of them, not a
//!   non-empty UTF8String) is refused **at the handshake** (alert
//!   `access_denied`) when `require_role = true`; with `false` it is a reader.
//! - A role in neither `writer_roles` nor `reader_roles` gets through the
//!   handshake, and every request it sends answers exception 01.
//! - [`TlsServer::reload`] (SIGHUP) re-reads cert, key and CA and swaps the
//!   acceptor: new connections use the new set, established ones keep theirs;
//!   a file that does not load leaves the old set in use.
//!
//! The handshake happens before the connection is registered (its role
//! decides whether it is a writer); it is bounded by `handshake_timeout` and
//! by the number of handshakes in flight ([`super::Shared`]).

use std::path::Path;
use std::pin::Pin;
use std::sync::{Arc, PoisonError, RwLock};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;

use rustls::client::danger::HandshakeSignatureValid;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, UnixTime};
use rustls::server::danger::{ClientCertVerified, ClientCertVerifier};
use rustls::server::WebPkiClientVerifier;
use rustls::{CertificateError, DigitallySignedStruct, DistinguishedName, RootCertStore};
use rustls::{Error as RustlsError, SignatureScheme};
use tokio_rustls::TlsAcceptor;

use crane_core::config::TlsConfig;

/// The Modbus/TCP Security role extension: 1.3.6.1.4.1.50316.802.1.
pub const ROLE_OID: &str = "1.3.6.1.4.1.50316.802.1";

/// The TCP stream under a TLS session. Handshakes run on a thread of their
/// own (`modbus-tls`), so their public-key work never delays the PLC's
/// requests on the Modbus thread; a finished session moves there: its
/// socket is taken out ([`Relocatable::take`]), deregistered, and put back
/// registered with the Modbus runtime's reactor ([`Relocatable::put`]).
#[derive(Debug)]
pub(crate) struct Relocatable(Option<TcpStream>);

impl Relocatable {
    pub(crate) fn new(tcp: TcpStream) -> Self {
        Self(Some(tcp))
    }

    /// The socket, out of the runtime it was registered with.
    pub(crate) fn take(&mut self) -> std::io::Result<std::net::TcpStream> {
        self.0
            .take()
            .ok_or_else(|| std::io::ErrorKind::NotConnected.into())
            .and_then(TcpStream::into_std)
    }

    /// Register `tcp` with the current runtime (call on the Modbus thread).
    pub(crate) fn put(&mut self, tcp: std::net::TcpStream) -> std::io::Result<()> {
        self.0 = Some(TcpStream::from_std(tcp)?);
        Ok(())
    }

    fn inner(&mut self) -> std::io::Result<Pin<&mut TcpStream>> {
        self.0
            .as_mut()
            .map(Pin::new)
            .ok_or_else(|| std::io::ErrorKind::NotConnected.into())
    }
}

impl AsyncRead for Relocatable {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        match self.get_mut().inner() {
            Ok(s) => s.poll_read(cx, buf),
            Err(e) => Poll::Ready(Err(e)),
        }
    }
}

impl AsyncWrite for Relocatable {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        match self.get_mut().inner() {
            Ok(s) => s.poll_write(cx, buf),
            Err(e) => Poll::Ready(Err(e)),
        }
    }
    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        match self.get_mut().inner() {
            Ok(s) => s.poll_flush(cx),
            Err(e) => Poll::Ready(Err(e)),
        }
    }
    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        match self.get_mut().inner() {
            Ok(s) => s.poll_shutdown(cx),
            Err(e) => Poll::Ready(Err(e)),
        }
    }
}

/// A TLS session the Modbus thread serves.
pub(crate) type TlsConn = tokio_rustls::server::TlsStream<Relocatable>;

/// A finished handshake on its way to the Modbus thread: the session, its
/// socket (out of the handshake thread's reactor), and what it may do.
pub(crate) struct Handshaken {
    pub(crate) session: TlsConn,
    pub(crate) tcp: std::net::TcpStream,
    pub(crate) peer: std::net::SocketAddr,
    pub(crate) permission: super::Permission,
    pub(crate) role: Role,
}

/// Why the TLS files could not be made into an acceptor.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("server.tls.cert {path}: {why}")]
    Cert { path: String, why: String },
    #[error("server.tls.key {path}: {why}")]
    Key { path: String, why: String },
    #[error("server.tls.client_ca {path}: {why}")]
    Ca { path: String, why: String },
    #[error("server.tls: {0}")]
    Config(String),
}

/// What a connection's certificate says it may do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Role {
    /// In `writer_roles`: reads and writes the PLC fields (if its address is
    /// in `server.writers` too).
    Writer(String),
    /// In `reader_roles`: reads only.
    Reader(String),
    /// No role in the certificate, `require_role = false`: reads only.
    NoRole,
    /// A role in neither list: every request answers exception 01.
    Unknown(String),
}

impl Role {
    /// The `role` label of `crane_modbus_denied_total`: the configured role's
    /// name, `none` (no role) or `other` (a role not configured: the label
    /// set stays bounded whatever the certificates say).
    #[must_use]
    pub fn label(&self) -> &str {
        match self {
            Self::Writer(r) | Self::Reader(r) => r,
            Self::NoRole => "none",
            Self::Unknown(_) => "other",
        }
    }
}

/// The role strings of one certificate's extension, `Err` if invalid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RoleError {
    Missing,
    Duplicated,
    NotUtf8String,
    NotX509,
}

impl std::fmt::Display for RoleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Missing => "no role extension (OID 1.3.6.1.4.1.50316.802.1)",
            Self::Duplicated => "the role extension appears more than once",
            Self::NotUtf8String => "the role extension is not a non-empty ASN.1 UTF8String",
            Self::NotX509 => "not an X.509 certificate",
        })
    }
}

/// The role in `cert` (DER): the value of the [`ROLE_OID`] extension, a
/// DER UTF8String.
pub fn role_of(cert: &[u8]) -> Result<String, RoleError> {
    let (_, parsed) = x509_parser::parse_x509_certificate(cert).map_err(|_| RoleError::NotX509)?;
    let mut found = None;
    for ext in parsed.extensions() {
        if ext.oid.to_id_string() == ROLE_OID {
            if found.is_some() {
                return Err(RoleError::Duplicated);
            }
            found = Some(utf8_string(ext.value).ok_or(RoleError::NotUtf8String)?);
        }
    }
    found.ok_or(RoleError::Missing)
}

/// A whole DER UTF8String (tag 0x0C), non-empty.
fn utf8_string(der: &[u8]) -> Option<String> {
    let (&tag, rest) = der.split_first()?;
    if tag != 0x0C {
        return None;
    }
    let (&len0, rest) = rest.split_first()?;
    let (len, body) = if len0 < 0x80 {
        (usize::from(len0), rest)
    } else {
        let n = usize::from(len0 & 0x7f);
        if n == 0 || n > 2 || rest.len() < n {
            return None;
        }
        let (bytes, body) = rest.split_at(n);
        let len = bytes.iter().fold(0usize, |a, &b| (a << 8) | usize::from(b));
        (len, body)
    };
    if len == 0 || body.len() != len {
        return None;
    }
    String::from_utf8(body.to_vec()).ok()
}

/// The webpki verifier, and the role check when `require_role`.
#[derive(Debug)]
struct RoleVerifier {
    inner: Arc<dyn ClientCertVerifier>,
    require_role: bool,
}

impl ClientCertVerifier for RoleVerifier {
    fn offer_client_auth(&self) -> bool {
        true
    }
    fn client_auth_mandatory(&self) -> bool {
        true
    }
    fn root_hint_subjects(&self) -> &[DistinguishedName] {
        self.inner.root_hint_subjects()
    }
    fn verify_client_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        intermediates: &[CertificateDer<'_>],
        now: UnixTime,
    ) -> Result<ClientCertVerified, RustlsError> {
        let verified = self
            .inner
            .verify_client_cert(end_entity, intermediates, now)?;
        if self.require_role {
            if let Err(e) = role_of(end_entity) {
                tracing::debug!(reason = %e, "client certificate refused: no valid role");
                // Sent as the alert access_denied.
                return Err(RustlsError::InvalidCertificate(
                    CertificateError::ApplicationVerificationFailure,
                ));
            }
        }
        Ok(verified)
    }
    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, RustlsError> {
        self.inner.verify_tls12_signature(message, cert, dss)
    }
    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, RustlsError> {
        self.inner.verify_tls13_signature(message, cert, dss)
    }
    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.inner.supported_verify_schemes()
    }
}

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read: {e}"))
}

fn certs(path: &Path) -> Result<Vec<CertificateDer<'static>>, String> {
    let text = read(path)?;
    let certs = CertificateDer::pem_slice_iter(&text)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("not a PEM certificate file: {e}"))?;
    if certs.is_empty() {
        return Err("holds no PEM certificate".into());
    }
    for c in &certs {
        x509_parser::parse_x509_certificate(c)
            .map_err(|e| format!("a certificate does not parse as X.509: {e}"))?;
    }
    Ok(certs)
}

/// The crypto provider: rustls's *ring* one (no aws-lc-rs C/cmake build on
/// the controller). rustls 0.23.48 deprecated it for lacking post-quantum key
/// exchange, which no PLC's TLS stack offers today; X25519 and the NIST
/// curves are what PLC TLS stacks offer.
#[must_use]
#[allow(deprecated)]
pub fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Build the rustls server config from the files `cfg` names.
pub fn server_config(cfg: &TlsConfig) -> Result<Arc<rustls::ServerConfig>, TlsError> {
    let p = |path: &Path| path.display().to_string();
    let chain = certs(&cfg.cert).map_err(|why| TlsError::Cert {
        path: p(&cfg.cert),
        why,
    })?;
    let key = read(&cfg.key)
        .and_then(|text| {
            PrivateKeyDer::from_pem_slice(&text).map_err(|e| format!("no PEM private key: {e}"))
        })
        .map_err(|why| TlsError::Key {
            path: p(&cfg.key),
            why,
        })?;
    let ca_err = |why: String| TlsError::Ca {
        path: p(&cfg.client_ca),
        why,
    };
    let mut roots = RootCertStore::empty();
    for ca in certs(&cfg.client_ca).map_err(ca_err)? {
        roots
            .add(ca)
            .map_err(|e| ca_err(format!("not a usable CA certificate: {e}")))?;
    }
    let provider = provider();
    let webpki = WebPkiClientVerifier::builder_with_provider(Arc::new(roots), provider.clone())
        .build()
        .map_err(|e| ca_err(e.to_string()))?;
    let verifier = Arc::new(RoleVerifier {
        inner: webpki,
        require_role: cfg.require_role,
    });
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13, &rustls::version::TLS12])
        .map_err(|e| TlsError::Config(e.to_string()))?
        .with_client_cert_verifier(verifier)
        .with_single_cert(chain, key)
        .map_err(|e| match e {
            RustlsError::InconsistentKeys(_) => TlsError::Key {
                path: p(&cfg.key),
                why: format!("does not belong to the certificate in {}", p(&cfg.cert)),
            },
            e => TlsError::Key {
                path: p(&cfg.key),
                why: e.to_string(),
            },
        })?;
    Ok(Arc::new(config))
}

/// The TLS side of the server: the acceptor (swapped on reload) and the role
/// lists.
pub struct TlsServer {
    cfg: TlsConfig,
    acceptor: RwLock<TlsAcceptor>,
}

impl std::fmt::Debug for TlsServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsServer")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

impl TlsServer {
    /// Load the files; an error names the file and why.
    pub fn new(cfg: TlsConfig) -> Result<Self, TlsError> {
        let acceptor = TlsAcceptor::from(server_config(&cfg)?);
        Ok(Self {
            cfg,
            acceptor: RwLock::new(acceptor),
        })
    }

    /// Re-read cert, key and CA: new connections use them from now on. On an
    /// error the old set stays in use.
    pub fn reload(&self) -> Result<(), TlsError> {
        let acceptor = TlsAcceptor::from(server_config(&self.cfg)?);
        *self
            .acceptor
            .write()
            .unwrap_or_else(PoisonError::into_inner) = acceptor;
        Ok(())
    }

    pub(crate) fn acceptor(&self) -> TlsAcceptor {
        self.acceptor
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    #[must_use]
    pub fn handshake_timeout(&self) -> Duration {
        self.cfg.handshake_timeout
    }

    #[must_use]
    pub fn config(&self) -> &TlsConfig {
        &self.cfg
    }

    /// The role of a verified client certificate (leaf, DER).
    #[must_use]
    pub fn classify(&self, leaf: Option<&CertificateDer<'_>>) -> Role {
        match leaf.map(|c| role_of(c)) {
            Some(Ok(r)) if self.cfg.writer_roles.contains(&r) => Role::Writer(r),
            Some(Ok(r)) if self.cfg.reader_roles.contains(&r) => Role::Reader(r),
            Some(Ok(r)) => Role::Unknown(r),
            // The verifier refused these when require_role.
            _ => Role::NoRole,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utf8_string_is_read_whole() {
        assert_eq!(
            utf8_string(&[0x0C, 3, b'p', b'l', b'c']).as_deref(),
            Some("plc")
        );
        assert_eq!(utf8_string(&[0x0C, 0x81, 1, b'x']).as_deref(), Some("x"));
        assert_eq!(utf8_string(&[0x0C, 0]), None, "empty");
        assert_eq!(
            utf8_string(&[0x13, 3, b'p', b'l', b'c']),
            None,
            "PrintableString"
        );
        assert_eq!(utf8_string(&[0x0C, 4, b'p', b'l', b'c']), None, "short");
        assert_eq!(utf8_string(&[0x0C, 2, b'p', b'l', b'c']), None, "trailing");
        assert_eq!(utf8_string(&[0x0C, 1, 0xff]), None, "not UTF-8");
        assert_eq!(utf8_string(&[]), None);
    }
}
