//! Modbus/TCP Security in the tests: a throw-away PKI made with rcgen (a CA,
//! the daemon's certificate for 127.0.0.1/localhost, client certificates with
//! the role extension), written as PEM files into a temporary directory, the
//! `[server.tls]` table naming them, and a rustls client.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, CustomExtension, DnType,
    ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose,
};
use tokio::net::TcpStream;
use tokio_rustls::client::TlsStream;
use tokio_rustls::rustls;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName};

/// The role extension's OID (Modbus/TCP Security).
pub const ROLE_OID: &[u64] = &[1, 3, 6, 1, 4, 1, 50316, 802, 1];

/// The role extension with `role` as a DER UTF8String.
pub fn role_extension(role: &str) -> CustomExtension {
    let mut der = vec![0x0C];
    let len = role.len();
    if len < 0x80 {
        der.push(len as u8);
    } else {
        der.extend_from_slice(&[0x82, (len >> 8) as u8, len as u8]);
    }
    der.extend_from_slice(role.as_bytes());
    CustomExtension::from_oid_content(ROLE_OID, der)
}

/// A CA that signs server and client certificates.
pub struct Ca {
    issuer: CertifiedIssuer<'static, KeyPair>,
}

/// A certificate and its key, in PEM, and where they were written.
#[derive(Clone)]
pub struct Issued {
    pub cert_pem: String,
    pub key_pem: String,
    pub cert: PathBuf,
    pub key: PathBuf,
}

/// How a client certificate differs from a good one.
#[derive(Clone, Copy, Default)]
pub struct ClientOpts<'a> {
    /// The role extension's value (`None`: no extension).
    pub role: Option<&'a str>,
    /// Valid 2020-01-01..2021-01-01 only.
    pub expired: bool,
}

impl Ca {
    pub fn new(name: &str) -> Self {
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.distinguished_name.push(DnType::CommonName, name);
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let issuer = CertifiedIssuer::self_signed(params, KeyPair::generate().unwrap()).unwrap();
        Self { issuer }
    }

    pub fn pem(&self) -> String {
        self.issuer.pem()
    }

    pub fn der(&self) -> CertificateDer<'static> {
        self.issuer.der().clone()
    }

    /// Write the CA certificate to `dir/name`.
    pub fn write(&self, dir: &Path, name: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, self.pem()).unwrap();
        p
    }

    /// The daemon's certificate (127.0.0.1, ::1, localhost), written to
    /// `dir/<name>.pem` and `dir/<name>.key`.
    pub fn server(&self, dir: &Path, name: &str) -> Issued {
        let mut params =
            CertificateParams::new(vec!["localhost".into(), "127.0.0.1".into(), "::1".into()])
                .unwrap();
        params
            .distinguished_name
            .push(DnType::CommonName, "crane-planner");
        params.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth];
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        self.issue(params, dir, name)
    }

    /// A client certificate (EKU clientAuth) per `opts`.
    pub fn client(&self, dir: &Path, name: &str, opts: ClientOpts<'_>) -> Issued {
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.distinguished_name.push(DnType::CommonName, name);
        params.extended_key_usages = vec![ExtendedKeyUsagePurpose::ClientAuth];
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        if let Some(role) = opts.role {
            params.custom_extensions.push(role_extension(role));
        }
        if opts.expired {
            params.not_before = rcgen::date_time_ymd(2020, 1, 1);
            params.not_after = rcgen::date_time_ymd(2021, 1, 1);
        }
        self.issue(params, dir, name)
    }

    /// A valid client certificate with `role` in the role extension (none:
    /// no extension).
    pub fn client_with_role(&self, dir: &Path, name: &str, role: Option<&str>) -> Issued {
        self.client(
            dir,
            name,
            ClientOpts {
                role,
                ..ClientOpts::default()
            },
        )
    }

    fn issue(&self, params: CertificateParams, dir: &Path, name: &str) -> Issued {
        let key = KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        let issued = Issued {
            cert_pem: cert.pem(),
            key_pem: key.serialize_pem(),
            cert: dir.join(format!("{name}.pem")),
            key: dir.join(format!("{name}.key")),
        };
        std::fs::write(&issued.cert, &issued.cert_pem).unwrap();
        std::fs::write(&issued.key, &issued.key_pem).unwrap();
        issued
    }
}

/// The `[server.tls]` table for `server` and `client_ca` on 127.0.0.1:0 (the
/// daemon logs the port: [`tls_addr`]).
pub fn server_tls_toml(server: &Issued, client_ca: &Path, extra: &str) -> String {
    format!(
        "[server.tls]\nlisten = \"127.0.0.1:0\"\ncert = {:?}\nkey = {:?}\nclient_ca = {:?}\n{extra}\n",
        server.cert, server.key, client_ca
    )
}

/// Where the daemon's TLS listener is, from its log line
/// `Modbus/TCP Security (TLS) on ADDR` (after [`crate::daemon::Daemon::start`]).
pub fn tls_addr(d: &crate::daemon::Daemon) -> SocketAddr {
    wait_addr(d, "Modbus/TCP Security (TLS) on ", ' ')
}

/// The address after `marker` (up to `end` or a blank) in the next log line
/// that has it, within 10 s; the lines before it are consumed.
pub fn wait_addr(d: &crate::daemon::Daemon, marker: &str, end: char) -> SocketAddr {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        let line = d
            .stderr
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("daemon did not log {marker:?}"));
        if let Some(rest) = line.split(marker).nth(1) {
            let token: String = rest
                .chars()
                .take_while(|c| *c != end && !c.is_whitespace())
                .collect();
            return token.parse().unwrap();
        }
    }
}

/// A rustls client config trusting `ca` (DER), presenting `client` if given,
/// with these protocol versions (default TLS 1.3 and 1.2).
pub fn client_config(
    ca: &[CertificateDer<'static>],
    client: Option<&Issued>,
    versions: Option<&[&'static rustls::SupportedProtocolVersion]>,
) -> Arc<rustls::ClientConfig> {
    use rustls::pki_types::pem::PemObject;
    let mut roots = rustls::RootCertStore::empty();
    for c in ca {
        roots.add(c.clone()).unwrap();
    }
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let builder = rustls::ClientConfig::builder_with_provider(provider)
        .with_protocol_versions(
            versions.unwrap_or(&[&rustls::version::TLS13, &rustls::version::TLS12]),
        )
        .unwrap()
        .with_root_certificates(roots);
    let config = match client {
        Some(c) => {
            let chain = vec![CertificateDer::from_pem_slice(c.cert_pem.as_bytes()).unwrap()];
            let key = PrivateKeyDer::from_pem_slice(c.key_pem.as_bytes()).unwrap();
            builder.with_client_auth_cert(chain, key).unwrap()
        }
        None => builder.with_no_client_auth(),
    };
    Arc::new(config)
}

/// TLS to `addr` (server name 127.0.0.1) with `config`; the handshake's
/// outcome, including what the server says after it (TLS 1.3 sends a refused
/// client certificate's alert after the client's Finished: a first read
/// shows it).
pub async fn connect(
    addr: SocketAddr,
    config: Arc<rustls::ClientConfig>,
) -> std::io::Result<TlsStream<TcpStream>> {
    let tcp = TcpStream::connect(addr).await?;
    over(tcp, addr, config).await
}

/// TLS over an open `tcp` connection to `addr` (e.g. one from another
/// loopback source address, [`crate::server::connect_from`]).
pub async fn over(
    tcp: TcpStream,
    addr: SocketAddr,
    config: Arc<rustls::ClientConfig>,
) -> std::io::Result<TlsStream<TcpStream>> {
    tcp.set_nodelay(true)?;
    tokio_rustls::TlsConnector::from(config)
        .connect(ServerName::IpAddress(addr.ip().into()), tcp)
        .await
}

/// One Modbus request over any stream; the response PDU (an error if the
/// stream failed or closed).
pub async fn request<S>(s: &mut S, tid: u16, unit: u8, pdu: &[u8]) -> std::io::Result<Vec<u8>>
where
    S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin,
{
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let adu = crate::server::adu(tid, unit, pdu);
    s.write_all(&adu).await?;
    s.flush().await?;
    let mut head = [0u8; 7];
    tokio::time::timeout(std::time::Duration::from_secs(5), s.read_exact(&mut head))
        .await
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::TimedOut))??;
    assert_eq!(
        u16::from_be_bytes([head[0], head[1]]),
        tid,
        "transaction id"
    );
    let len = usize::from(u16::from_be_bytes([head[4], head[5]]));
    let mut body = vec![0u8; len.saturating_sub(1)];
    s.read_exact(&mut body).await?;
    Ok(body)
}
