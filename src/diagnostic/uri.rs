//! `file:` URIs <-> paths (SARIF's artifact locations and the language server's documents).

use std::path::{Path, PathBuf};

/// `file:///a/b%20c.isl` -> `/a/b c.isl`; `None` for other schemes.
pub fn to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file://")?;
    let rest = rest.strip_prefix("localhost").unwrap_or(rest);
    let b = rest.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Ok(v) = u8::from_str_radix(rest.get(i + 1..i + 3).unwrap_or("zz"), 16)
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8(out).ok().map(PathBuf::from)
}

/// An absolute path as a `file:` URI (percent-encoding everything but unreserved bytes and `/`).
pub fn from_path(p: &Path) -> String {
    let s = p.to_string_lossy();
    let mut out = String::from("file://");
    for &c in s.as_bytes() {
        if c.is_ascii_alphanumeric() || b"-._~/".contains(&c) {
            out.push(c as char);
        } else {
            out.push_str(&format!("%{c:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_round_trip() {
        let p = Path::new("/tmp/a b/ü,x.isl");
        let u = from_path(p);
        assert_eq!(u, "file:///tmp/a%20b/%C3%BC%2Cx.isl");
        assert_eq!(to_path(&u).as_deref(), Some(p));
        assert_eq!(to_path("untitled:1"), None);
        assert_eq!(to_path("file:///x%2").as_deref(), Some(Path::new("/x%2")));
    }
}
