//! Bounded reading of user files: only regular files, never more than a size limit.
//!
//! A FIFO, a character device (`/dev/zero`), a socket or a directory given as a source would hang
//! or grow memory without bound if read with `fs::read`; every source read (`check`, `fmt`,
//! `verify`, `tlt`, `use "file.isl"`, the language server's files on disk) goes through
//! [`read_source_text`] instead. The type is checked with `stat` *before* the file is opened
//! (opening a FIFO for reading blocks until a writer appears), and again on the open handle.
//! The size limit is [`DEFAULT_MAX_SOURCE_BYTES`], or `ISLC_MAX_SOURCE_BYTES` (bytes) when set.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

/// 16 MiB: far above any hand-written scenario, far below what hurts.
pub const DEFAULT_MAX_SOURCE_BYTES: u64 = 16 * 1024 * 1024;

/// Environment variable overriding [`DEFAULT_MAX_SOURCE_BYTES`] (a byte count).
pub const MAX_SOURCE_ENV: &str = "ISLC_MAX_SOURCE_BYTES";

/// The source size limit in bytes: `ISLC_MAX_SOURCE_BYTES` when it is a positive integer, else
/// the default (an unparsable value is ignored rather than lifting the limit).
pub fn max_source_bytes() -> u64 {
    std::env::var(MAX_SOURCE_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .filter(|&n| n > 0)
        .unwrap_or(DEFAULT_MAX_SOURCE_BYTES)
}

/// Why a file could not be read, in words a user can act on.
#[derive(Debug)]
pub enum ReadError {
    Io { path: PathBuf, source: std::io::Error },
    Directory { path: PathBuf },
    NotRegular { path: PathBuf, kind: &'static str },
    TooLarge { path: PathBuf, limit: u64 },
    NotUtf8 { path: PathBuf, offset: usize },
}

impl ReadError {
    /// The message without the path (for a label that already points at the path).
    pub fn reason(&self) -> String {
        match self {
            ReadError::Io { source, .. } => source.to_string(),
            ReadError::Directory { .. } => "it is a directory, not an .isl file".to_string(),
            ReadError::NotRegular { kind, .. } => format!("it is a {kind}, not a regular file"),
            ReadError::TooLarge { limit, .. } => {
                format!("it is larger than the limit of {limit} bytes (set {MAX_SOURCE_ENV} to raise it)")
            }
            ReadError::NotUtf8 { offset, .. } => {
                format!("it is not valid UTF-8 (invalid byte at offset {offset})")
            }
        }
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::Io { path, source } => write!(f, "cannot read `{}`: {source}", path.display()),
            ReadError::Directory { path } => {
                write!(f, "`{}` is a directory, not an .isl file", path.display())
            }
            ReadError::NotRegular { path, kind } => {
                write!(f, "`{}` is a {kind}, not a regular file; only regular files are read", path.display())
            }
            ReadError::TooLarge { path, limit } => write!(
                f,
                "`{}` is larger than the limit of {limit} bytes (set {MAX_SOURCE_ENV} to raise it)",
                path.display()
            ),
            ReadError::NotUtf8 { path, offset } => {
                write!(f, "`{}` is not valid UTF-8 (invalid byte at offset {offset})", path.display())
            }
        }
    }
}

impl std::error::Error for ReadError {}

fn kind_of(ft: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "FIFO (named pipe)";
        }
        if ft.is_char_device() {
            return "character device";
        }
        if ft.is_block_device() {
            return "block device";
        }
        if ft.is_socket() {
            return "socket";
        }
    }
    if ft.is_dir() { "directory" } else { "special file" }
}

fn check_type(path: &Path, meta: &std::fs::Metadata, limit: u64) -> Result<(), ReadError> {
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(ReadError::Directory { path: path.to_path_buf() });
    }
    if !ft.is_file() {
        return Err(ReadError::NotRegular { path: path.to_path_buf(), kind: kind_of(ft) });
    }
    if meta.len() > limit {
        return Err(ReadError::TooLarge { path: path.to_path_buf(), limit });
    }
    Ok(())
}

/// The bytes of a regular file of at most `limit` bytes (symbolic links are followed).
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io { path: path.to_path_buf(), source };
    // `stat` does not open: a FIFO is refused before an `open` could block on it.
    let meta = std::fs::metadata(path).map_err(io)?;
    check_type(path, &meta, limit)?;
    let file = std::fs::File::open(path).map_err(io)?;
    // The path may have been replaced between `stat` and `open`: check the handle itself.
    let meta = file.metadata().map_err(io)?;
    check_type(path, &meta, limit)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // A file that grows while it is read still stops at the limit.
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { path: path.to_path_buf(), limit });
    }
    Ok(bytes)
}

/// A source file as UTF-8 text, within [`max_source_bytes`].
pub fn read_source_text(path: &Path) -> Result<String, ReadError> {
    let bytes = read_regular(path, max_source_bytes())?;
    String::from_utf8(bytes)
        .map_err(|e| ReadError::NotUtf8 { path: path.to_path_buf(), offset: e.utf8_error().valid_up_to() })
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn refuses_fifo_device_directory_and_oversized_files_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.isl");
        let status = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(status.success());
        let e = read_regular(&fifo, 100).unwrap_err();
        assert!(matches!(e, ReadError::NotRegular { kind: "FIFO (named pipe)", .. }), "{e}");
        let e = read_regular(Path::new("/dev/zero"), 100).unwrap_err();
        assert!(matches!(e, ReadError::NotRegular { kind: "character device", .. }), "{e}");
        assert!(matches!(read_regular(dir.path(), 100), Err(ReadError::Directory { .. })));
        let big = dir.path().join("big.isl");
        std::fs::write(&big, vec![b' '; 101]).unwrap();
        let e = read_regular(&big, 100).unwrap_err();
        assert!(matches!(e, ReadError::TooLarge { limit: 100, .. }), "{e}");
        assert_eq!(read_regular(&big, 101).unwrap().len(), 101);
        let bad = dir.path().join("bad.isl");
        std::fs::write(&bad, b"ab\xffc").unwrap();
        assert!(matches!(read_source_text(&bad), Err(ReadError::NotUtf8 { offset: 2, .. })));
    }
}
