//! Who may change reservations: a bearer token for the mutating endpoints.
//!
//! With a token, `POST /requests` and `DELETE /reservations/{id}` must carry
//! `Authorization: Bearer <token>` (RFC 6750); any other request of them is answered 401
//! `unauthorized` with a `WWW-Authenticate: Bearer` header, before its body is read. The `GET`
//! endpoints stay open: they change nothing, and a viewer or a monitor reads them without a
//! secret. The token is kept as its SHA-256 digest, and a presented token is compared digest to
//! digest in constant time (`subtle`), so neither its bytes nor its length leak through timing.
//!
//! Without a token the manager listens on loopback only: `islc serve` refuses a non-loopback
//! `--listen` without one (E0803).

use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// The shortest token accepted (characters): 16 random base64 characters are 96 bits.
pub const MIN_LEN: usize = 16;

/// Longest token accepted (bytes).
pub const MAX_LEN: usize = 4096;

/// The environment variable a token may come from (`--token-file` wins over it).
pub const ENV: &str = "ISLC_TOKEN";

/// A bearer token, held as its digest.
#[derive(Clone)]
pub struct Token {
    digest: [u8; 32],
}

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(..)")
    }
}

fn digest(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

impl Token {
    /// A token from its text (a file's content or an environment variable): surrounding
    /// whitespace is dropped; what is left must be at least [`MIN_LEN`] characters of RFC 6750's
    /// `b64token` alphabet (letters, digits, `-._~+/`, trailing `=`), so that any HTTP client can
    /// send it in a header as it is.
    pub fn new(text: &str) -> Result<Token, String> {
        let t = text.trim();
        if t.len() > MAX_LEN {
            return Err(format!("the token is longer than {MAX_LEN} bytes"));
        }
        let body = t.trim_end_matches('=');
        if let Some(c) = body.chars().find(|c| !(c.is_ascii_alphanumeric() || "-._~+/".contains(*c))) {
            return Err(format!(
                "the token holds {c:?}: use letters, digits and `-._~+/` (e.g. `openssl rand -base64 32`)"
            ));
        }
        if t.len() < MIN_LEN {
            return Err(format!(
                "the token has {} characters, fewer than {MIN_LEN}: use a random one (e.g. `openssl rand -base64 32`)",
                t.len()
            ));
        }
        Ok(Token { digest: digest(t.as_bytes()) })
    }

    /// Whether an `Authorization` header's value presents this token (`Bearer`, any case, then
    /// the token).
    pub fn accepts(&self, authorization: Option<&[u8]>) -> bool {
        let Some(value) = authorization else { return false };
        let Some(presented) = bearer(value) else { return false };
        bool::from(digest(presented).ct_eq(&self.digest))
    }
}

/// The credentials of a `Bearer` authorization value.
fn bearer(value: &[u8]) -> Option<&[u8]> {
    let value = value.trim_ascii();
    let (scheme, rest) = value.split_at(value.iter().position(|&b| b == b' ')?);
    scheme.eq_ignore_ascii_case(b"bearer").then(|| rest.trim_ascii())
}

/// Read a token file: a regular file of at most [`MAX_LEN`] bytes (a FIFO or a device would
/// block or never end).
pub fn read_file(path: &std::path::Path) -> Result<Token, String> {
    let text = read_text(path)?;
    Token::new(&text).map_err(|e| format!("token file `{}`: {e}", path.display()))
}

fn read_text(path: &std::path::Path) -> Result<String, String> {
    let what = |e: &dyn std::fmt::Display| format!("token file `{}`: {e}", path.display());
    let meta = std::fs::metadata(path).map_err(|e| what(&e))?;
    if !meta.is_file() {
        return Err(what(&"not a regular file"));
    }
    if meta.len() > MAX_LEN as u64 + 64 {
        return Err(what(&format!("larger than {MAX_LEN} bytes")));
    }
    std::fs::read_to_string(path).map_err(|e| what(&e))
}

/// The token text of `--token-file`, else of `ISLC_TOKEN`, else none; checked as [`Token::new`]
/// checks it, without its surrounding whitespace (what a client sends).
pub fn configured_text(file: Option<&std::path::Path>) -> Result<Option<String>, String> {
    let (text, from) = match file {
        Some(p) => (read_text(p)?, format!("token file `{}`", p.display())),
        None => match std::env::var(ENV) {
            Ok(v) => (v, ENV.to_string()),
            Err(std::env::VarError::NotPresent) => return Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => return Err(format!("{ENV} is not UTF-8")),
        },
    };
    Token::new(&text).map_err(|e| format!("{from}: {e}"))?;
    Ok(Some(text.trim().to_string()))
}

/// The token of `--token-file`, else of `ISLC_TOKEN`, else none.
pub fn configured(file: Option<&std::path::Path>) -> Result<Option<Token>, String> {
    Ok(configured_text(file)?.map(|t| Token { digest: digest(t.as_bytes()) }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "s3cr3t-t0ken_with.enough~chars+/==";

    #[test]
    fn the_token_is_accepted_only_as_a_bearer_credential() {
        let t = Token::new(&format!("  {GOOD}\n")).expect("a good token");
        assert!(t.accepts(Some(format!("Bearer {GOOD}").as_bytes())));
        assert!(t.accepts(Some(format!("bearer   {GOOD} ").as_bytes())));
        assert!(!t.accepts(None));
        assert!(!t.accepts(Some(GOOD.as_bytes())), "no scheme");
        assert!(!t.accepts(Some(format!("Basic {GOOD}").as_bytes())));
        assert!(!t.accepts(Some(format!("Bearer {GOOD}x").as_bytes())));
        assert!(!t.accepts(Some(format!("Bearer {}", &GOOD[1..]).as_bytes())));
        assert!(!t.accepts(Some(b"Bearer ")));
        assert!(!t.accepts(Some(b"Bearer")));
    }

    #[test]
    fn weak_or_unsendable_tokens_are_refused() {
        assert!(Token::new("short").unwrap_err().contains("fewer than 16"));
        assert!(Token::new("").is_err());
        assert!(Token::new("with a space in the middle!").unwrap_err().contains("' '"));
        assert!(Token::new("line\nbreak-inside-the-token").is_err());
        assert!(Token::new(&"a".repeat(MAX_LEN + 1)).is_err());
        assert!(Token::new(&"a".repeat(MIN_LEN)).is_ok());
        assert!(format!("{:?}", Token::new(GOOD).expect("good")) == "Token(..)", "never printed");
    }

    #[test]
    fn a_token_file_must_be_a_small_regular_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("token");
        std::fs::write(&p, format!("{GOOD}\n")).expect("write");
        assert!(read_file(&p).expect("read").accepts(Some(format!("Bearer {GOOD}").as_bytes())));
        assert!(read_file(dir.path()).unwrap_err().contains("not a regular file"));
        assert!(read_file(&dir.path().join("missing")).is_err());
        std::fs::write(&p, "a".repeat(MAX_LEN * 2)).expect("write");
        assert!(read_file(&p).unwrap_err().contains("larger than"));
    }
}
