//! Certificate pinning: a rustls verifier that accepts exactly one server
//! certificate, named by the SHA-256 of its DER, and the quinn client
//! configuration built on it (ALPN `crumple/1`).
//!
//! Signatures in the handshake are still verified against the pinned
//! certificate's key, so a peer must hold the private key. Skipping the pin
//! ([`Pin::Insecure`]) exists only for an explicit `--insecure` flag.

use std::sync::Arc;
use std::time::Duration;

use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::crypto::{verify_tls12_signature, verify_tls13_signature, CryptoProvider};
use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use rustls::{DigitallySignedStruct, SignatureScheme};
use sha2::{Digest, Sha256};

/// The ALPN protocol id of this protocol version.
pub const ALPN: &[u8] = b"crumple/1";

/// How the client checks the server's certificate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pin {
    /// Accept only the certificate whose DER has this SHA-256.
    Sha256([u8; 32]),
    /// Accept any certificate (only behind `--insecure`).
    Insecure,
}

/// Why a pin or client configuration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PinError {
    /// The fingerprint is not 64 hex digits.
    #[error("certificate fingerprint must be 64 hex digits")]
    BadFingerprint,
    /// rustls refused the configuration.
    #[error("tls: {0}")]
    Rustls(#[from] rustls::Error),
    /// quinn refused the rustls configuration.
    #[error("quic crypto: {0}")]
    Quic(String),
}

impl Pin {
    /// Parses a hex fingerprint (colons and surrounding space allowed).
    pub fn from_hex(hex_fp: &str) -> Result<Self, PinError> {
        let clean: String = hex_fp.trim().chars().filter(|c| *c != ':').collect();
        let bytes = hex::decode(clean).map_err(|_| PinError::BadFingerprint)?;
        let fp: [u8; 32] = bytes.try_into().map_err(|_| PinError::BadFingerprint)?;
        Ok(Self::Sha256(fp))
    }
}

/// The verifier behind [`Pin`].
#[derive(Debug)]
pub struct PinnedVerifier {
    pin: Pin,
    provider: Arc<CryptoProvider>,
}

impl PinnedVerifier {
    /// A verifier for `pin` using the ring provider's signature algorithms.
    pub fn new(pin: Pin) -> Self {
        Self {
            pin,
            provider: crypto_provider(),
        }
    }
}

impl ServerCertVerifier for PinnedVerifier {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _server_name: &ServerName<'_>,
        _ocsp_response: &[u8],
        _now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        match self.pin {
            Pin::Insecure => Ok(ServerCertVerified::assertion()),
            Pin::Sha256(want) => {
                let got: [u8; 32] = Sha256::digest(end_entity.as_ref()).into();
                if got == want {
                    Ok(ServerCertVerified::assertion())
                } else {
                    Err(rustls::Error::InvalidCertificate(
                        rustls::CertificateError::ApplicationVerificationFailure,
                    ))
                }
            }
        }
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls12_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls13_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.provider
            .signature_verification_algorithms
            .supported_schemes()
    }
}

/// The ring crypto provider (rustls deprecates it only for lacking
/// post-quantum key exchange; it builds without extra toolchains).
#[allow(deprecated)]
pub fn crypto_provider() -> Arc<CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// The quinn client configuration for `pin`: TLS 1.3, ALPN [`ALPN`],
/// keep-alives, a 10 s idle timeout.
pub fn client_config(pin: Pin) -> Result<quinn::ClientConfig, PinError> {
    let mut tls = rustls::ClientConfig::builder_with_provider(crypto_provider())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .dangerous()
        .with_custom_certificate_verifier(Arc::new(PinnedVerifier::new(pin)))
        .with_no_client_auth();
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let crypto = quinn::crypto::rustls::QuicClientConfig::try_from(tls)
        .map_err(|e| PinError::Quic(e.to_string()))?;
    let mut cfg = quinn::ClientConfig::new(Arc::new(crypto));
    let mut t = quinn::TransportConfig::default();
    t.keep_alive_interval(Some(Duration::from_secs(1)))
        .datagram_receive_buffer_size(Some(1024 * 1024))
        .stream_receive_window((8u32 * 1024 * 1024).into())
        .receive_window((16u32 * 1024 * 1024).into());
    if let Ok(idle) = quinn::IdleTimeout::try_from(Duration::from_secs(10)) {
        t.max_idle_timeout(Some(idle));
    }
    cfg.transport_config(Arc::new(t));
    Ok(cfg)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn pin_parses_hex() {
        let hex64 = "ab".repeat(32);
        assert_eq!(Pin::from_hex(&hex64).unwrap(), Pin::Sha256([0xab; 32]));
        let colons = vec!["AB"; 32].join(":");
        assert_eq!(Pin::from_hex(&colons).unwrap(), Pin::Sha256([0xab; 32]));
        assert!(Pin::from_hex("abcd").is_err());
        assert!(Pin::from_hex(&"zz".repeat(32)).is_err());
    }
}
