//! The on-disk copies of stdlib modules for go-to-definition; `file:` URIs <-> paths are
//! [`crate::diagnostic::uri`]'s (re-exported here).

use std::path::PathBuf;

pub use crate::diagnostic::uri::{from_path, to_path};

/// Write the stdlib module shown as `<stdlib/models/x.isl>` to
/// `$TMPDIR/islc-stdlib-<version>/models/x.isl` (if not already there with this text).
pub fn materialize_stdlib(name: &str, text: &str) -> std::io::Result<PathBuf> {
    let rel = name.trim_start_matches("<stdlib/").trim_end_matches('>');
    if rel.split('/').any(|c| c == ".." || c.is_empty()) {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a stdlib module name"));
    }
    let dir = std::env::temp_dir().join(format!("islc-stdlib-{}", env!("CARGO_PKG_VERSION")));
    let path = dir.join(rel);
    // Bounded read of regular files only: a FIFO planted at this path must not hang the server.
    if crate::fsread::read_regular(&path, text.len() as u64).is_ok_and(|t| t == text.as_bytes()) {
        return Ok(path);
    }
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let tmp = path.with_extension(format!("isl.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}
