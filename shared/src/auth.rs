//! Signed connection tokens: HMAC-SHA256 over a subject and an expiry time,
//! under one of several secrets named by key id.
//!
//! What it does: [`mint`] makes a token `SUBJECT.EXPIRES.MAC` (MAC is the hex
//! HMAC-SHA256 of `crumple-token-v1|SUBJECT.EXPIRES` under the secret);
//! [`mint_with_key`] makes `KID.SUBJECT.EXPIRES.MAC` (the MAC of
//! `crumple-token-v2|KID.SUBJECT.EXPIRES`), which a [`Keyring`] verifies
//! with the secret of that key id, so a new secret can be added beside the
//! old one and the old one removed once its tokens have expired. [`verify`]
//! and [`Keyring::verify`] parse a token, check its MAC in constant time and
//! its expiry against a time the caller passes in; the subject of a valid
//! token is the player's identity.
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
/// Longest key id, bytes.
pub const MAX_KEY_ID_LEN: usize = 16;
/// Domain separation for the MAC, so a token cannot be a MAC of anything else.
const DOMAIN: &[u8] = b"crumple-token-v1|";
/// Domain of tokens that name their key.
const DOMAIN_V2: &[u8] = b"crumple-token-v2|";

type HmacSha256 = Hmac<Sha256>;

/// What a valid token says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Claims {
    /// Who the token was minted for (`[A-Za-z0-9_-]`, 1 to 64 bytes): the
    /// player's identity.
    pub subject: String,
    /// Unix seconds after which the token is no longer valid.
    pub expires_at: u64,
    /// The key id the token names (`None`: a token without one).
    pub key_id: Option<String>,
}

/// Why a token could not be minted or was rejected, or a keyring not built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// The secret is empty.
    #[error("empty token secret")]
    EmptySecret,
    /// The keyring text holds no secret at all.
    #[error("no token secret given")]
    NoSecret,
    /// Two secrets of a keyring have the same key id (or both have none).
    #[error("key id {0:?} given twice")]
    DuplicateKeyId(Option<String>),
    /// The token is longer than [`MAX_TOKEN_LEN`].
    #[error("token longer than {MAX_TOKEN_LEN} bytes")]
    TooLong,
    /// The token is not `[KID.]SUBJECT.EXPIRES.MAC` with a decimal expiry and a hex MAC.
    #[error("malformed token")]
    Malformed,
    /// The subject is empty, too long or has characters outside `[A-Za-z0-9_-]`.
    #[error("invalid token subject")]
    BadSubject,
    /// The key id is empty, too long or has characters outside `[A-Za-z0-9_-]`.
    #[error("invalid key id")]
    BadKeyId,
    /// No secret of the keyring has the token's key id.
    #[error("unknown key id {0:?}")]
    UnknownKeyId(Option<String>),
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
/// (unix seconds), without a key id.
pub fn mint(secret: &[u8], subject: &str, expires_at: u64) -> Result<String, AuthError> {
    check_name(subject, MAX_SUBJECT_LEN).map_err(|()| AuthError::BadSubject)?;
    let body = format!("{subject}.{expires_at}");
    let mac = hex::encode(mac_of(secret, DOMAIN, &body)?.finalize().into_bytes());
    Ok(format!("{body}.{mac}"))
}

/// Mints a token naming key `key_id` (see [`Keyring`]).
pub fn mint_with_key(
    key_id: &str,
    secret: &[u8],
    subject: &str,
    expires_at: u64,
) -> Result<String, AuthError> {
    check_name(key_id, MAX_KEY_ID_LEN).map_err(|()| AuthError::BadKeyId)?;
    check_name(subject, MAX_SUBJECT_LEN).map_err(|()| AuthError::BadSubject)?;
    let body = format!("{key_id}.{subject}.{expires_at}");
    let mac = hex::encode(mac_of(secret, DOMAIN_V2, &body)?.finalize().into_bytes());
    Ok(format!("{body}.{mac}"))
}

/// Verifies a token without a key id under `secret` at time `now` (unix
/// seconds). A token naming a key is [`AuthError::UnknownKeyId`] here; use a
/// [`Keyring`].
pub fn verify(secret: &[u8], token: &str, now: u64) -> Result<Claims, AuthError> {
    let parsed = parse(token)?;
    if parsed.key_id.is_some() {
        return Err(AuthError::UnknownKeyId(parsed.key_id.map(str::to_owned)));
    }
    parsed.check(secret, now)
}

/// The secrets a server accepts tokens under, each named by an optional
/// key id.
#[derive(Clone, PartialEq, Eq)]
pub struct Keyring {
    keys: Vec<(Option<String>, Vec<u8>)>,
}

impl std::fmt::Debug for Keyring {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the secrets themselves.
        let ids: Vec<_> = self.keys.iter().map(|(id, _)| id).collect();
        f.debug_struct("Keyring").field("key_ids", &ids).finish()
    }
}

impl Keyring {
    /// A keyring of one secret without a key id.
    pub fn single(secret: &[u8]) -> Result<Self, AuthError> {
        if secret.is_empty() {
            return Err(AuthError::EmptySecret);
        }
        Ok(Self {
            keys: vec![(None, secret.to_vec())],
        })
    }

    /// Parses secrets: entries separated by newlines or commas, each
    /// `KID:SECRET` (KID `[A-Za-z0-9_-]`, 1 to 16 bytes) or a bare `SECRET`
    /// (no key id: it verifies tokens without one). Blank entries and lines
    /// starting with `#` are skipped; surrounding whitespace is trimmed. An
    /// empty secret, a key id given twice, or no secret at all is an error.
    pub fn parse(text: &str) -> Result<Self, AuthError> {
        let mut keys: Vec<(Option<String>, Vec<u8>)> = Vec::new();
        for entry in text.lines().flat_map(|l| l.split(',')) {
            let entry = entry.trim();
            if entry.is_empty() || entry.starts_with('#') {
                continue;
            }
            let (id, secret) = match entry.split_once(':') {
                Some((id, secret)) if check_name(id, MAX_KEY_ID_LEN).is_ok() => {
                    (Some(id.to_owned()), secret.trim())
                }
                _ => (None, entry),
            };
            if secret.is_empty() {
                return Err(AuthError::EmptySecret);
            }
            if keys.iter().any(|(k, _)| *k == id) {
                return Err(AuthError::DuplicateKeyId(id));
            }
            keys.push((id, secret.as_bytes().to_vec()));
        }
        if keys.is_empty() {
            return Err(AuthError::NoSecret);
        }
        Ok(Self { keys })
    }

    /// The key ids, in the order given (`None`: the secret without one).
    pub fn key_ids(&self) -> Vec<Option<&str>> {
        self.keys.iter().map(|(id, _)| id.as_deref()).collect()
    }

    /// Verifies `token` with the secret of the key it names, at `now`.
    pub fn verify(&self, token: &str, now: u64) -> Result<Claims, AuthError> {
        let parsed = parse(token)?;
        let Some((_, secret)) = self
            .keys
            .iter()
            .find(|(id, _)| id.as_deref() == parsed.key_id)
        else {
            return Err(AuthError::UnknownKeyId(parsed.key_id.map(str::to_owned)));
        };
        parsed.check(secret, now)
    }
}

/// A token split into its parts, not yet checked.
struct Parsed<'a> {
    key_id: Option<&'a str>,
    subject: &'a str,
    expires_at: u64,
    body: &'a str,
    mac: Vec<u8>,
}

fn parse(token: &str) -> Result<Parsed<'_>, AuthError> {
    if token.len() > MAX_TOKEN_LEN {
        return Err(AuthError::TooLong);
    }
    let (body, mac_hex) = token.rsplit_once('.').ok_or(AuthError::Malformed)?;
    let (head, expires) = body.rsplit_once('.').ok_or(AuthError::Malformed)?;
    let (key_id, subject) = match head.split_once('.') {
        Some((k, s)) => (Some(k), s),
        None => (None, head),
    };
    if let Some(k) = key_id {
        check_name(k, MAX_KEY_ID_LEN).map_err(|()| AuthError::BadKeyId)?;
    }
    check_name(subject, MAX_SUBJECT_LEN).map_err(|()| AuthError::BadSubject)?;
    if expires.is_empty() || !expires.bytes().all(|b| b.is_ascii_digit()) {
        return Err(AuthError::Malformed);
    }
    let expires_at: u64 = expires.parse().map_err(|_| AuthError::Malformed)?;
    let mac = hex::decode(mac_hex).map_err(|_| AuthError::Malformed)?;
    Ok(Parsed {
        key_id,
        subject,
        expires_at,
        body,
        mac,
    })
}

impl Parsed<'_> {
    fn check(self, secret: &[u8], now: u64) -> Result<Claims, AuthError> {
        let domain = if self.key_id.is_some() {
            DOMAIN_V2
        } else {
            DOMAIN
        };
        mac_of(secret, domain, self.body)?
            .verify_slice(&self.mac)
            .map_err(|_| AuthError::BadSignature)?;
        if now > self.expires_at {
            return Err(AuthError::Expired {
                expires_at: self.expires_at,
                now,
            });
        }
        Ok(Claims {
            subject: self.subject.to_owned(),
            expires_at: self.expires_at,
            key_id: self.key_id.map(str::to_owned),
        })
    }
}

fn mac_of(secret: &[u8], domain: &[u8], body: &str) -> Result<HmacSha256, AuthError> {
    if secret.is_empty() {
        return Err(AuthError::EmptySecret);
    }
    let mut mac = HmacSha256::new_from_slice(secret).map_err(|_| AuthError::EmptySecret)?;
    mac.update(domain);
    mac.update(body.as_bytes());
    Ok(mac)
}

/// A subject or key id: `[A-Za-z0-9_-]`, 1 to `max` bytes.
fn check_name(name: &str, max: usize) -> Result<(), ()> {
    let ok = !name.is_empty()
        && name.len() <= max
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(())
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
        assert_eq!(c.key_id, None);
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

    #[test]
    fn auth_keyring_verifies_each_key_by_its_id() {
        let ring = Keyring::parse("# rotation\nold:first secret\nnew:second, legacy").unwrap();
        assert_eq!(ring.key_ids(), [Some("old"), Some("new"), None]);
        let t_old = mint_with_key("old", b"first secret", "ann", 100).unwrap();
        let t_new = mint_with_key("new", b"second", "bob", 100).unwrap();
        let t_legacy = mint(b"legacy", "cy", 100).unwrap();
        assert_eq!(ring.verify(&t_old, 5).unwrap().subject, "ann");
        let c = ring.verify(&t_new, 5).unwrap();
        assert_eq!(
            (c.subject.as_str(), c.key_id.as_deref()),
            ("bob", Some("new"))
        );
        assert_eq!(ring.verify(&t_legacy, 5).unwrap().key_id, None);
        // Signed with one key, naming another.
        let wrong = mint_with_key("new", b"first secret", "ann", 100).unwrap();
        assert_eq!(ring.verify(&wrong, 5), Err(AuthError::BadSignature));
        // A key that was removed.
        let gone = mint_with_key("older", b"x", "ann", 100).unwrap();
        assert_eq!(
            ring.verify(&gone, 5),
            Err(AuthError::UnknownKeyId(Some("older".into())))
        );
        // A v2 token is not a v1 token of another subject.
        assert!(verify(b"second", &t_new, 5).is_err());
        // Only the key ids show in Debug.
        assert!(!format!("{ring:?}").contains("second"));
    }

    #[test]
    fn auth_keyring_refuses_empty_and_duplicate_secrets() {
        assert_eq!(Keyring::parse(""), Err(AuthError::NoSecret));
        assert_eq!(
            Keyring::parse("\n# only a comment\n"),
            Err(AuthError::NoSecret)
        );
        assert_eq!(Keyring::parse("k1:"), Err(AuthError::EmptySecret));
        assert_eq!(Keyring::parse("k1:  "), Err(AuthError::EmptySecret));
        assert_eq!(
            Keyring::parse("k1:a\nk1:b"),
            Err(AuthError::DuplicateKeyId(Some("k1".into())))
        );
        assert_eq!(Keyring::parse("a,b"), Err(AuthError::DuplicateKeyId(None)));
        assert_eq!(Keyring::single(b""), Err(AuthError::EmptySecret));
        assert_eq!(mint_with_key("", b"s", "a", 1), Err(AuthError::BadKeyId));
        assert_eq!(mint_with_key("k.1", b"s", "a", 1), Err(AuthError::BadKeyId));
    }
}
