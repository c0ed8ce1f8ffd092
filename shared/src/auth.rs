//! Signed connection tokens: HMAC-SHA256 over a subject and an expiry time.
//!
//! What it does: [`mint`] makes a token `SUBJECT.EXPIRES.MAC` (MAC is the hex
//! HMAC-SHA256 of `crumple-token-v1|SUBJECT.EXPIRES` under the secret) and
//! [`verify`] parses one, checks its MAC in constant time and its expiry
//! against a time the caller passes in.
//!
//! What it does not do: no clock (time is unix seconds passed in, like every
//! other time in `shared`), no secret storage, no revocation, no encryption
//! (the subject is readable by anyone holding the token).

use hmac::{Hmac, Mac};
use sha2::Sha256;

/// Longest token accepted, bytes (bounds parsing of untrusted input).
pub const MAX_TOKEN_LEN: usize = 256;
/// Longest subject, bytes.
pub const MAX_SUBJECT_LEN: usize = 64;
/// Domain separation for the MAC, so a token cannot be a MAC of anything else.
const DOMAIN: &[u8] = b"crumple-token-v1|";

type HmacSha256 = Hmac<Sha256>;

/// What a valid token says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Claims {
    /// Who the token was minted for (`[A-Za-z0-9_-]`, 1 to 64 bytes).
    pub subject: String,
    /// Unix seconds after which the token is no longer valid.
    pub expires_at: u64,
}

/// Why a token could not be minted or was rejected.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// The secret is empty.
    #[error("empty token secret")]
    EmptySecret,
    /// The token is longer than [`MAX_TOKEN_LEN`].
    #[error("token longer than {MAX_TOKEN_LEN} bytes")]
    TooLong,
    /// The token is not `SUBJECT.EXPIRES.MAC` with a decimal expiry and a hex MAC.
    #[error("malformed token")]
    Malformed,
    /// The subject is empty, too long or has characters outside `[A-Za-z0-9_-]`.
    #[error("invalid token subject")]
    BadSubject,
    /// The MAC does not match (tampered token or another secret).
    #[error("bad token signature")]
    BadSignature,
    /// The token expired.
    #[error("token expired at {expires_at} (now {now})")]
    Expired {
        /// When it expired, unix seconds.
        expires_at: u64,
        /// The time it was checked at, unix seconds.
        now: u64,
    },
}

/// Mints a token for `subject` that is valid up to and including `expires_at`
/// (unix seconds).
pub fn mint(secret: &[u8], subject: &str, expires_at: u64) -> Result<String, AuthError> {
    check_subject(subject)?;
    let body = format!("{subject}.{expires_at}");
    let mac = hex::encode(mac_of(secret, &body)?.finalize().into_bytes());
    Ok(format!("{body}.{mac}"))
}

/// Verifies `token` under `secret` at time `now` (unix seconds).
pub fn verify(secret: &[u8], token: &str, now: u64) -> Result<Claims, AuthError> {
    if token.len() > MAX_TOKEN_LEN {
        return Err(AuthError::TooLong);
    }
    let (body, mac_hex) = token.rsplit_once('.').ok_or(AuthError::Malformed)?;
    let (subject, expires) = body.split_once('.').ok_or(AuthError::Malformed)?;
    check_subject(subject)?;
    if expires.is_empty() || !expires.bytes().all(|b| b.is_ascii_digit()) {
        return Err(AuthError::Malformed);
    }
    let expires_at: u64 = expires.parse().map_err(|_| AuthError::Malformed)?;
    let mac = hex::decode(mac_hex).map_err(|_| AuthError::Malformed)?;
    mac_of(secret, body)?
        .verify_slice(&mac)
        .map_err(|_| AuthError::BadSignature)?;
    if now > expires_at {
        return Err(AuthError::Expired { expires_at, now });
    }
    Ok(Claims {
        subject: subject.to_owned(),
        expires_at,
    })
}

fn mac_of(secret: &[u8], body: &str) -> Result<HmacSha256, AuthError> {
    if secret.is_empty() {
        return Err(AuthError::EmptySecret);
    }
    let mut mac = HmacSha256::new_from_slice(secret).map_err(|_| AuthError::EmptySecret)?;
    mac.update(DOMAIN);
    mac.update(body.as_bytes());
    Ok(mac)
}

fn check_subject(subject: &str) -> Result<(), AuthError> {
    let ok = !subject.is_empty()
        && subject.len() <= MAX_SUBJECT_LEN
        && subject
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(AuthError::BadSubject)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const SECRET: &[u8] = b"correct horse battery staple";

    #[test]
    fn auth_valid_token_verifies() {
        let t = mint(SECRET, "bot-1", 1_000).unwrap();
        let c = verify(SECRET, &t, 999).unwrap();
        assert_eq!(c.subject, "bot-1");
        assert_eq!(c.expires_at, 1_000);
        // Valid up to and including the expiry second.
        assert!(verify(SECRET, &t, 1_000).is_ok());
    }

    #[test]
    fn auth_expired_token_is_rejected() {
        let t = mint(SECRET, "bot", 1_000).unwrap();
        assert_eq!(
            verify(SECRET, &t, 1_001),
            Err(AuthError::Expired {
                expires_at: 1_000,
                now: 1_001
            })
        );
    }

    #[test]
    fn auth_tampered_token_is_rejected() {
        let t = mint(SECRET, "bot", 1_000).unwrap();
        // Extend the expiry without re-signing.
        let forged = t.replacen("1000", "9000", 1);
        assert_eq!(verify(SECRET, &forged, 0), Err(AuthError::BadSignature));
        // Another subject.
        let forged = t.replacen("bot", "bob", 1);
        assert_eq!(verify(SECRET, &forged, 0), Err(AuthError::BadSignature));
        // Flip one MAC digit.
        let mut bytes = t.into_bytes();
        let last = bytes.len() - 1;
        bytes[last] = if bytes[last] == b'0' { b'1' } else { b'0' };
        let flipped = String::from_utf8(bytes).unwrap();
        assert_eq!(verify(SECRET, &flipped, 0), Err(AuthError::BadSignature));
    }

    #[test]
    fn auth_wrong_secret_is_rejected() {
        let t = mint(SECRET, "bot", 1_000).unwrap();
        assert_eq!(verify(b"other", &t, 0), Err(AuthError::BadSignature));
        assert_eq!(verify(b"", &t, 0), Err(AuthError::EmptySecret));
        assert_eq!(mint(b"", "bot", 1), Err(AuthError::EmptySecret));
    }

    #[test]
    fn auth_malformed_tokens_are_rejected() {
        for t in [
            "", "a", "a.b", "a.1", "a..00", "a.x.00", "a.1.zz", "a.-1.00", "a.1.0",
        ] {
            let r = verify(SECRET, t, 0);
            assert!(
                matches!(
                    r,
                    Err(AuthError::Malformed | AuthError::BadSubject | AuthError::BadSignature)
                ),
                "{t:?}: {r:?}"
            );
        }
        assert_eq!(verify(SECRET, &"a".repeat(300), 0), Err(AuthError::TooLong));
        assert_eq!(mint(SECRET, "no spaces", 1), Err(AuthError::BadSubject));
        assert_eq!(mint(SECRET, "", 1), Err(AuthError::BadSubject));
        assert_eq!(mint(SECRET, "é", 1), Err(AuthError::BadSubject));
        let t = mint(SECRET, "x", 5).unwrap();
        assert_eq!(
            verify(SECRET, &format!("{t}.extra"), 0),
            Err(AuthError::Malformed)
        );
    }
}
