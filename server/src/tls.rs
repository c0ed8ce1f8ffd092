//! TLS for the server: a self-signed certificate generated at start (rcgen)
//! or loaded from PEM files, its SHA-256 fingerprint, and the quinn server
//! configuration (ALPN `crumple/1`, transport limits).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer};
use sha2::{Digest, Sha256};

/// The ALPN protocol id of this protocol version.
pub const ALPN: &[u8] = b"crumple/1";

/// Why the certificate or the QUIC configuration could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A PEM file could not be read or parsed.
    #[error("{path}: {source}")]
    Pem {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: rustls::pki_types::pem::Error,
    },
    /// The certificate file holds no certificate.
    #[error("{0}: no certificate in file")]
    NoCertificate(PathBuf),
    /// Generating the self-signed certificate failed.
    #[error("generating certificate: {0}")]
    Generate(#[from] rcgen::Error),
    /// Writing the certificate out failed.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// Only one of `cert.pem` and `key.pem` is in the `--cert-out` directory.
    #[error("{0} is missing beside its pair (remove both to generate a new certificate)")]
    Incomplete(PathBuf),
    /// rustls rejected the certificate, key or protocol set.
    #[error("tls: {0}")]
    Rustls(#[from] rustls::Error),
    /// quinn rejected the rustls configuration.
    #[error("quic crypto: {0}")]
    Quic(String),
}

/// A certificate chain, its key and the end-entity fingerprint.
#[derive(Debug)]
pub struct ServerIdentity {
    /// End-entity certificate first.
    pub chain: Vec<CertificateDer<'static>>,
    /// The private key.
    pub key: PrivateKeyDer<'static>,
    /// Lower-case hex SHA-256 of the end-entity certificate's DER.
    pub fingerprint: String,
}

/// Lower-case hex SHA-256 of a DER certificate (what clients pin).
pub fn fingerprint(der: &[u8]) -> String {
    hex::encode(Sha256::digest(der))
}

impl ServerIdentity {
    /// A fresh self-signed certificate for `localhost`, `127.0.0.1` and `::1`.
    pub fn generate() -> Result<Self, TlsError> {
        let ck = rcgen::generate_simple_self_signed(vec![
            "localhost".to_owned(),
            "127.0.0.1".to_owned(),
            "::1".to_owned(),
        ])?;
        let der = ck.cert.der().clone();
        let key = PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(ck.key_pair.serialize_der()));
        Ok(Self {
            fingerprint: fingerprint(&der),
            chain: vec![der],
            key,
        })
    }

    /// Loads a PEM certificate chain and key.
    pub fn load(cert: &Path, key: &Path) -> Result<Self, TlsError> {
        fn pem(path: &Path) -> impl Fn(rustls::pki_types::pem::Error) -> TlsError + '_ {
            move |source| TlsError::Pem {
                path: path.to_owned(),
                source,
            }
        }
        let chain = CertificateDer::pem_file_iter(cert)
            .map_err(pem(cert))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(pem(cert))?;
        let first = chain
            .first()
            .ok_or_else(|| TlsError::NoCertificate(cert.to_owned()))?;
        let fingerprint = fingerprint(first);
        let key = PrivateKeyDer::from_pem_file(key).map_err(pem(key))?;
        Ok(Self {
            chain,
            key,
            fingerprint,
        })
    }

    /// The certificate kept in `dir`: `cert.pem` and `key.pem` there are
    /// loaded when both exist (the fingerprint stays the same across
    /// restarts); otherwise a new one is generated and written. Either way
    /// `cert.sha256` is (re)written and `key.pem` made readable by its owner
    /// only. One of the two files without the other is an error (a half-
    /// written or half-deleted identity is not silently replaced).
    pub fn load_or_generate(dir: &Path) -> Result<Self, TlsError> {
        let (cert, key) = (dir.join("cert.pem"), dir.join("key.pem"));
        let id = match (cert.exists(), key.exists()) {
            (true, true) => Self::load(&cert, &key)?,
            (false, false) => {
                let id = Self::generate()?;
                id.write_to(dir)?;
                return Ok(id);
            }
            (true, false) => return Err(TlsError::Incomplete(key)),
            (false, true) => return Err(TlsError::Incomplete(cert)),
        };
        restrict(&key)?;
        write_file(
            &dir.join("cert.sha256"),
            format!("{}\n", id.fingerprint).as_bytes(),
            false,
        )?;
        Ok(id)
    }

    /// Writes `cert.pem`, `key.pem` (mode 0600) and `cert.sha256` (the
    /// fingerprint and a newline) into `dir`, creating it. Each file is
    /// written beside its place and renamed into it, so a crash leaves the
    /// old file or the new one.
    pub fn write_to(&self, dir: &Path) -> Result<(), TlsError> {
        std::fs::create_dir_all(dir).map_err(|source| TlsError::Write {
            path: dir.to_owned(),
            source,
        })?;
        let mut cert_pem = String::new();
        for c in &self.chain {
            cert_pem.push_str(&pem_block("CERTIFICATE", c));
        }
        write_file(
            &dir.join("key.pem"),
            pem_block("PRIVATE KEY", self.key.secret_der()).as_bytes(),
            true,
        )?;
        write_file(&dir.join("cert.pem"), cert_pem.as_bytes(), false)?;
        write_file(
            &dir.join("cert.sha256"),
            format!("{}\n", self.fingerprint).as_bytes(),
            false,
        )
    }

    /// The quinn server configuration: TLS 1.3, ALPN [`ALPN`], one
    /// bidirectional stream per client, no unidirectional streams, bounded
    /// datagram buffers, a 10 s idle timeout.
    pub fn server_config(&self) -> Result<quinn::ServerConfig, TlsError> {
        let mut tls = rustls::ServerConfig::builder_with_provider(crypto_provider())
            .with_protocol_versions(&[&rustls::version::TLS13])?
            .with_no_client_auth()
            .with_single_cert(self.chain.clone(), self.key.clone_key())?;
        tls.alpn_protocols = vec![ALPN.to_vec()];
        let crypto = quinn::crypto::rustls::QuicServerConfig::try_from(tls)
            .map_err(|e| TlsError::Quic(e.to_string()))?;
        let mut cfg = quinn::ServerConfig::with_crypto(Arc::new(crypto));
        cfg.transport_config(Arc::new(transport_config()));
        Ok(cfg)
    }
}

/// The ring crypto provider (the backend that builds without a C toolchain
/// beyond cc; rustls deprecates it only for lacking post-quantum key exchange).
#[allow(deprecated)]
pub fn crypto_provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Writes `path` through a temporary file and a rename; `secret`: mode 0600
/// from its creation on (Unix).
fn write_file(path: &Path, bytes: &[u8], secret: bool) -> Result<(), TlsError> {
    use std::io::Write as _;
    let err = |source| TlsError::Write {
        path: path.to_owned(),
        source,
    };
    let mut tmp_name = path.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = PathBuf::from(tmp_name);
    let _ = std::fs::remove_file(&tmp);
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        opts.mode(if secret { 0o600 } else { 0o644 });
    }
    #[cfg(not(unix))]
    let _ = secret;
    let mut f = opts.open(&tmp).map_err(err)?;
    f.write_all(bytes).map_err(err)?;
    f.sync_all().map_err(err)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(err)
}

/// Makes `path` readable and writable by its owner only (Unix).
fn restrict(path: &Path) -> Result<(), TlsError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(
            |source| TlsError::Write {
                path: path.to_owned(),
                source,
            },
        )?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// Transport limits shared by every connection.
fn transport_config() -> quinn::TransportConfig {
    let mut t = quinn::TransportConfig::default();
    t.max_concurrent_bidi_streams(1u32.into())
        .max_concurrent_uni_streams(0u32.into())
        .stream_receive_window((256u32 * 1024).into())
        .receive_window((512u32 * 1024).into())
        .datagram_receive_buffer_size(Some(64 * 1024))
        .datagram_send_buffer_size(256 * 1024)
        .keep_alive_interval(Some(Duration::from_secs(1)));
    if let Ok(idle) = quinn::IdleTimeout::try_from(Duration::from_secs(10)) {
        t.max_idle_timeout(Some(idle));
    }
    t
}

fn pem_block(label: &str, der: &[u8]) -> String {
    const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut b64 = String::with_capacity(der.len() * 4 / 3 + 4);
    for chunk in der.chunks(3) {
        let n = chunk.len();
        let v = (u32::from(chunk[0]) << 16)
            | (u32::from(*chunk.get(1).unwrap_or(&0)) << 8)
            | u32::from(*chunk.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= n {
                b64.push(char::from(B64[((v >> (18 - 6 * i)) & 63) as usize]));
            } else {
                b64.push('=');
            }
        }
    }
    let mut out = format!("-----BEGIN {label}-----\n");
    for line in b64.as_bytes().chunks(64) {
        out.push_str(&String::from_utf8_lossy(line));
        out.push('\n');
    }
    out.push_str(&format!("-----END {label}-----\n"));
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn tls_generated_cert_round_trips_through_pem_files() {
        let id = ServerIdentity::generate().unwrap();
        assert_eq!(id.fingerprint.len(), 64);
        let dir = tempfile::tempdir().unwrap();
        id.write_to(dir.path()).unwrap();
        let back = ServerIdentity::load(&dir.path().join("cert.pem"), &dir.path().join("key.pem"))
            .unwrap();
        assert_eq!(back.fingerprint, id.fingerprint);
        assert_eq!(back.chain, id.chain);
        let pinned = std::fs::read_to_string(dir.path().join("cert.sha256")).unwrap();
        assert_eq!(pinned.trim(), id.fingerprint);
        back.server_config().unwrap();
    }

    #[test]
    fn tls_missing_or_empty_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let empty = dir.path().join("empty.pem");
        std::fs::write(&empty, "").unwrap();
        assert!(ServerIdentity::load(&empty, &empty).is_err());
        assert!(ServerIdentity::load(&dir.path().join("none"), &empty).is_err());
    }

    #[test]
    fn tls_cert_out_is_reused_across_restarts_and_the_key_is_private() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("tls");
        let first = ServerIdentity::load_or_generate(&out).unwrap();
        let second = ServerIdentity::load_or_generate(&out).unwrap();
        assert_eq!(first.fingerprint, second.fingerprint);
        let pinned = std::fs::read_to_string(out.join("cert.sha256")).unwrap();
        assert_eq!(pinned.trim(), first.fingerprint);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(out.join("key.pem"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "{mode:o}");
            // A key made readable by others is tightened on the next start.
            std::fs::set_permissions(out.join("key.pem"), std::fs::Permissions::from_mode(0o644))
                .unwrap();
            ServerIdentity::load_or_generate(&out).unwrap();
            let mode = std::fs::metadata(out.join("key.pem"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "{mode:o}");
        }
        // Half an identity is an error, not a silent new certificate.
        std::fs::remove_file(out.join("key.pem")).unwrap();
        assert!(matches!(
            ServerIdentity::load_or_generate(&out),
            Err(TlsError::Incomplete(_))
        ));
    }
}
