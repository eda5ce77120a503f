//! Modbus/TCP Security for the simulated PLC (`--tls-cert/--tls-key/--tls-ca`):
//! a rustls client (ring provider, TLS 1.2/1.3) that presents the PLC's
//! certificate, as an S7-1500's MB_CLIENT does over `TCON_IP_V4_SEC`.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context as _;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName};
use tokio_rustls::rustls;

/// The client's TLS setup: its certificate and key, and the CA the daemon's
/// certificate must chain to.
#[derive(Clone)]
pub struct TlsClient {
    pub(crate) config: Arc<rustls::ClientConfig>,
}

impl std::fmt::Debug for TlsClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsClient").finish_non_exhaustive()
    }
}

impl TlsClient {
    /// Load the PEM files.
    pub fn from_files(cert: &Path, key: &Path, ca: &Path) -> anyhow::Result<Self> {
        let chain = CertificateDer::pem_file_iter(cert)
            .and_then(Iterator::collect::<Result<Vec<_>, _>>)
            .with_context(|| format!("--tls-cert {}", cert.display()))?;
        let key = PrivateKeyDer::from_pem_file(key)
            .with_context(|| format!("--tls-key {}", key.display()))?;
        let mut roots = rustls::RootCertStore::empty();
        for c in CertificateDer::pem_file_iter(ca)
            .and_then(Iterator::collect::<Result<Vec<_>, _>>)
            .with_context(|| format!("--tls-ca {}", ca.display()))?
        {
            roots
                .add(c)
                .with_context(|| format!("--tls-ca {}", ca.display()))?;
        }
        #[allow(deprecated)] // ring: no aws-lc-rs build; as the daemon
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let config = rustls::ClientConfig::builder_with_provider(provider)
            .with_protocol_versions(&[&rustls::version::TLS13, &rustls::version::TLS12])?
            .with_root_certificates(roots)
            .with_client_auth_cert(chain, key)
            .context("--tls-cert/--tls-key")?;
        Ok(Self {
            config: Arc::new(config),
        })
    }

    /// TLS over `tcp` to the daemon at `addr` (its certificate must name the
    /// IP address).
    pub(crate) async fn connect(
        &self,
        tcp: tokio::net::TcpStream,
        addr: std::net::SocketAddr,
    ) -> std::io::Result<tokio_rustls::client::TlsStream<tokio::net::TcpStream>> {
        let name = ServerName::IpAddress(addr.ip().into());
        tokio_rustls::TlsConnector::from(Arc::clone(&self.config))
            .connect(name, tcp)
            .await
    }
}
