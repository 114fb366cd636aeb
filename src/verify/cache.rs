//! The tube cache: offline reach-avoid tubes and corridors on disk, addressed by content.
//!
//! The executor computes a key for every offline tube and every corridor: a hex SHA-256 over
//! everything that determines the tube (model and parameters, grid, sets, horizon, samples,
//! scheme, precision; for a corridor also its windows, the clearance and, through its danger
//! set, the chain of higher-priority corridors: see `verify::run::corridor_cache_key`).
//! This module stores and finds tubes under that key; it never interprets it, except to check
//! that it is a plain hex string (so it is safe as a file name).
//!
//! # Entry format (version [`FORMAT_VERSION`])
//!
//! One file per entry, named `<key>.v<FORMAT_VERSION>.tube` in the cache directory, so an islc
//! with another format version simply never sees an entry of this one (a miss, not an error):
//!
//! ```text
//! offset  size  content
//! 0       8     magic  b"ISLCTUBE"
//! 8       4     format version, u32 little-endian (must equal FORMAT_VERSION)
//! 12      4     header length H, u32 little-endian
//! 16      H     header: UTF-8 JSON {"key", "dtype": "<f4", "shape": [n_times, n_1, ...],
//!               "payload_bytes", "meta": <caller's JSON>}, padded with spaces so that
//!               16 + H is a multiple of 4096 (readers accept any H)
//! 16+H    P     payload: the tube's values, f32 little-endian, C (row-major) order
//! 16+H+P  32    BLAKE3 of every byte before it (magic, version, header, payload)
//! ```
//!
//! Version 1 had the same layout with a SHA-256 checksum; its entries (`*.v1.tube`) are
//! misses for this version and `islc cache list` marks them "format version 1 (this islc
//! reads 2)"; the size limit evicts them like any other entry. BLAKE3 hashes at several GB/s
//! (a writer hashes on all threads, the `rayon` feature; a reader hashes one piece of the
//! payload while the next is read), where SHA-256 over the 2.8 GB of the reference scenario's
//! entries dominated a second run's cache reads.
//!
//! # Reading in place
//! On Linux an entry of at least [`crate::mapped::MIN_BYTES`] whose payload starts at a multiple
//! of 4 (every entry this islc writes: the header is padded to a page) is not read but mapped
//! ([`crate::mapped::Mapping`]): private, copy-on-write, populated from the page cache in
//! 2 MiB pages. The checksum and the finiteness scan run over the mapping, and only once both
//! passed does the mapping become the tube's `Vec` (the global allocator unmaps it when the
//! tube is dropped). On the reference scenario's second run this takes the 3.3 GB of entries
//! from 2.2–3.5 s of reading to 0.7–0.9 s (bench/RESULTS.md). An entry written by an older
//! islc (payload at an odd offset), a small one, or a file system that cannot map is read as
//! before. islc never
//! changes an entry in place (it writes a temporary file and renames it), which is what makes
//! a mapping safe; another program truncating an entry in place while islc runs would crash it
//! (`SIGBUS`).
//!
//! A file whose checksum, length, magic, version, header, dtype, shape or key does not match is
//! reported as [`CacheLookup::Corrupt`] and never returned as data; the caller warns
//! ([`crate::diagnostic::Code::W0501`], see [`corrupt_entry_warning`]) and recomputes, and its
//! [`Cache::put`] then replaces the bad file.
//!
//! # Atomicity and concurrency
//!
//! [`Cache::put`] writes the whole entry into a temporary file in the cache directory, flushes
//! it to disk and renames it onto the final name. A rename within one directory is atomic, so
//! a reader sees either no entry, the previous complete entry or the new complete entry, never
//! a partial one. Two processes writing the same key each write their own temporary file; the
//! last rename wins, and both contents are complete and (being the same content-addressed
//! computation) equivalent. Temporary files are named `.tmp-*` and deleted on failure; one
//! left behind by a killed writer is removed by the next [`Cache::open`] once it is older than
//! [`STALE_TMP_SECS`] (a live writer keeps its file's modification time fresh).
//!
//! # Hostile or damaged directories
//!
//! An entry is opened only if it is a regular file (a FIFO would block the reader, a device
//! would never end); anything else in its place, an unreadable file, a payload larger than
//! the machine's memory, or a tube with a non-finite value is [`CacheLookup::Corrupt`]: the
//! caller warns and recomputes, and [`Cache::put`] replaces whatever was there (a directory
//! included). Entries are written with mode 0644, so one cache can be shared.
//!
//! # Size limit
//!
//! After each [`Cache::put`] the directory is trimmed to [`Cache::max_bytes`] (`ISLC_CACHE_MAX`,
//! default [`DEFAULT_MAX_BYTES`]) by deleting the least recently used entries; a hit refreshes
//! its entry's modification time, which is what "used" means here. `islc cache gc` does the
//! same on demand.

use std::fs::{self, File};
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use blake3::Hasher;
use ndarray::{ArrayD, ArrayViewD, IxDyn};
use serde::{Deserialize, Serialize};

use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};

/// Version of the on-disk entry format. Bump it whenever the layout above, the meaning of the
/// values, or anything the key does not cover but the tube depends on changes: old entries
/// then become invisible (their file names carry the old version).
pub const FORMAT_VERSION: u32 = 2;

const MAGIC: &[u8; 8] = b"ISLCTUBE";
const CHECKSUM_LEN: usize = 32;
/// The writer pads the header so that the payload starts at a multiple of this many bytes: a
/// page, so that a reader can use the mapped file's bytes as the values in place, and put two
/// entries' payloads together page by page ([`crate::mapped::stitch`]).
const PAYLOAD_ALIGN: usize = 4096;
/// Largest accepted header; guards against allocating for a garbage length field.
const MAX_HEADER: u32 = 1 << 24;
/// Longest accepted key (a SHA-512 in hex is 128 characters).
const MAX_KEY_LEN: usize = 128;
/// Values are streamed through a buffer of this many bytes when writing (large enough for the
/// multi-threaded hash to split it across threads); reads use [`READ_CHUNK`].
const CHUNK: usize = 8 << 20;
/// Age in seconds after which a `.tmp-*` file is a leftover of a killed writer.
pub const STALE_TMP_SECS: u64 = 15 * 60;
/// Default size limit of a cache directory (10 GiB).
pub const DEFAULT_MAX_BYTES: u64 = 10 << 30;
/// Environment variable with the size limit (`512M`, `20G`, bytes).
pub const MAX_ENV: &str = "ISLC_CACHE_MAX";

/// An open cache directory, with a shared remote tier behind it when one is configured.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
    max_bytes: u64,
    remote: Option<Arc<dyn Tier>>,
}

/// A second tier behind the local directory (a shared remote cache, `verify::remote`): asked on
/// every local miss, offered every entry written. It never fails a run: what goes wrong is a
/// warning it keeps ([`Tier::take_warnings`]), and the run goes on as without it.
pub trait Tier: Send + Sync + std::fmt::Debug {
    /// Download `name`'s entry to a temporary file in `dir` (the local directory); `None` when
    /// the tier has none or cannot be reached.
    fn fetch(&self, name: &str, dir: &Path) -> Option<tempfile::NamedTempFile>;
    /// Upload the complete local entry `path` as `name`, unless the tier has it.
    fn offer(&self, name: &str, path: &Path);
    /// `name`'s downloaded entry failed its checks (`reason`): delete the tier's copy.
    fn damaged(&self, name: &str, reason: &str);
    /// The warnings kept since the last call.
    fn take_warnings(&self) -> Vec<Diagnostic>;
    /// What the tier did so far (the report's `cache.remote`).
    fn info(&self) -> crate::results::RemoteInfo;
}

/// The size limit from `ISLC_CACHE_MAX`, else [`DEFAULT_MAX_BYTES`]; an unparsable value is
/// ignored (with the default kept) rather than lifting the limit.
pub fn max_bytes_from_env() -> u64 {
    std::env::var(MAX_ENV)
        .ok()
        .and_then(|v| crate::hj::memory::parse_bytes(&v).ok())
        .unwrap_or(DEFAULT_MAX_BYTES)
}

/// What [`Cache::gc`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Collected {
    /// Entries deleted (least recently used first) to get under the limit.
    pub evicted: usize,
    pub evicted_bytes: u64,
    /// Leftover temporary files and non-file objects in place of entries removed.
    pub stale: usize,
    /// Bytes of entries kept.
    pub kept_bytes: u64,
    pub limit: u64,
}

/// An entry's file name (its name in a remote tier too).
fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Remove whatever sits at `path` (a file, a link, a FIFO, a directory tree).
fn remove_any(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(md) if md.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

fn age_secs(md: &fs::Metadata) -> Option<u64> {
    md.modified().ok().and_then(|t| t.elapsed().ok()).map(|d| d.as_secs())
}

/// A tube found in the cache, with the JSON the writer stored beside it.
#[derive(Clone, Debug, PartialEq)]
pub struct CachedTube {
    /// The tube, shape `[n_times, n_1, ..., n_d]`, exactly as written.
    pub values: ArrayD<f32>,
    /// The caller's metadata given to [`Cache::put`].
    pub meta: serde_json::Value,
}

/// Result of a lookup.
#[derive(Clone, Debug, PartialEq)]
pub enum CacheLookup {
    /// A complete entry whose checksum verified.
    Hit(CachedTube),
    /// No entry for this key (in this format version).
    Miss,
    /// An entry exists but cannot be trusted; the string says why (for the W0501 warning).
    Corrupt(String),
}

/// Failures of the cache itself (not of an entry: a bad entry is [`CacheLookup::Corrupt`]).
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("cannot create or open cache directory `{}`: {source}", dir.display())]
    Dir { dir: PathBuf, source: io::Error },
    #[error("`{}` exists but is not a directory", dir.display())]
    NotADirectory { dir: PathBuf },
    #[error("invalid cache key `{key}`: keys are 1 to 128 lowercase hex digits")]
    InvalidKey { key: String },
    #[error("cannot write cache entry `{}`: {source}", path.display())]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot read cache entry `{}`: {source}", path.display())]
    Read { path: PathBuf, source: io::Error },
    #[error("cannot store a tube of shape {shape:?}: {reason}")]
    BadTube { shape: Vec<usize>, reason: String },
}

impl IntoDiagnostic for CacheError {
    fn into_diagnostic(self) -> Diagnostic {
        let help = match &self {
            CacheError::Dir { .. } | CacheError::NotADirectory { .. } => {
                "choose another directory with `--cache DIR`, or run with `--no-cache`"
            }
            CacheError::InvalidKey { .. } | CacheError::BadTube { .. } => {
                "this is a bug in islc; please report it with the input that triggered it"
            }
            CacheError::Write { .. } | CacheError::Read { .. } => {
                "check the cache directory's permissions and free space, or run with `--no-cache`"
            }
        };
        Diagnostic::error(Code::E0501, "tube cache failed").with_note(self.to_string()).with_help(help)
    }
}

/// The warning the caller emits when [`Cache::get`] returns [`CacheLookup::Corrupt`]; the tube
/// is then recomputed and the entry rewritten.
pub fn corrupt_entry_warning(path: &Path, reason: &str) -> Diagnostic {
    Diagnostic::warning(Code::W0501, "corrupt cache entry ignored")
        .with_note(format!("entry `{}`: {reason}", path.display()))
        .with_note("the tube is recomputed and the entry rewritten")
}

/// The warning the caller emits when the cache cannot be opened (e.g. the default location is
/// not writable) and the run goes on without it; `--cache DIR` given explicitly should instead
/// be an error ([`CacheError::into_diagnostic`]).
pub fn cache_unavailable_warning(err: &CacheError) -> Diagnostic {
    Diagnostic::warning(Code::W0502, "tube cache unavailable; continuing without it")
        .with_note(err.to_string())
        .with_note("every offline tube is computed and none is stored")
        .with_help("choose a writable directory with `--cache DIR`, or silence this with `--no-cache`")
}

/// The header stored in every entry (see the module docs).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Header {
    key: String,
    dtype: String,
    shape: Vec<usize>,
    payload_bytes: u64,
    meta: serde_json::Value,
}

const DTYPE: &str = "<f4";

impl Cache {
    /// Opens (creating it and its parents if needed) a cache directory.
    pub fn open(dir: impl Into<PathBuf>) -> Result<Cache, CacheError> {
        let dir = dir.into();
        if dir.exists() && !dir.is_dir() {
            return Err(CacheError::NotADirectory { dir });
        }
        fs::create_dir_all(&dir).map_err(|source| CacheError::Dir { dir: dir.clone(), source })?;
        let cache = Cache { dir, max_bytes: max_bytes_from_env(), remote: None };
        // Best effort: a leftover that cannot be removed now is tried again next time.
        let _ = cache.remove_stale_temporaries(STALE_TMP_SECS);
        Ok(cache)
    }

    /// The same cache with another size limit.
    pub fn with_max_bytes(mut self, max_bytes: u64) -> Cache {
        self.max_bytes = max_bytes;
        self
    }

    /// This cache with `tier` behind its directory.
    pub fn with_remote(mut self, tier: Arc<dyn Tier>) -> Cache {
        self.remote = Some(tier);
        self
    }

    /// The remote tier, if any.
    pub fn remote(&self) -> Option<&Arc<dyn Tier>> {
        self.remote.as_ref()
    }

    /// The remote tier's warnings since the last call (none without one).
    pub fn take_warnings(&self) -> Vec<Diagnostic> {
        self.remote.as_ref().map(|r| r.take_warnings()).unwrap_or_default()
    }

    /// The size limit the directory is trimmed to after each write.
    pub fn max_bytes(&self) -> u64 {
        self.max_bytes
    }

    /// Delete `.tmp-*` files (of killed writers) not modified for `older_than` seconds.
    pub fn remove_stale_temporaries(&self, older_than: u64) -> io::Result<usize> {
        let mut n = 0;
        for e in fs::read_dir(&self.dir)? {
            let e = e?;
            if !e.file_name().to_string_lossy().starts_with(".tmp-") {
                continue;
            }
            let Ok(md) = fs::symlink_metadata(e.path()) else { continue };
            if age_secs(&md).is_some_and(|a| a >= older_than) && remove_any(&e.path()).is_ok() {
                n += 1;
            }
        }
        Ok(n)
    }

    /// Trim the directory to `max_bytes` by deleting least recently used entries (oldest
    /// modification time first; a hit refreshes it), never `keep`; also removes stale
    /// temporaries and anything that is not a regular file in place of an entry.
    pub fn gc(&self, keep: Option<&Path>) -> Result<Collected, CacheError> {
        let read_err = |source| CacheError::Read { path: self.dir.clone(), source };
        let mut out = Collected { limit: self.max_bytes, ..Collected::default() };
        out.stale = self.remove_stale_temporaries(STALE_TMP_SECS).map_err(read_err)?;
        let mut entries = Vec::new();
        for e in fs::read_dir(&self.dir).map_err(read_err)? {
            let e = e.map_err(read_err)?;
            let name = e.file_name().to_string_lossy().into_owned();
            if parse_entry_name(&name).is_none() {
                continue;
            }
            let Ok(md) = fs::symlink_metadata(e.path()) else { continue };
            if !md.is_file() {
                if remove_any(&e.path()).is_ok() {
                    out.stale += 1;
                }
                continue;
            }
            entries.push((md.modified().ok(), name, e.path(), md.len()));
        }
        entries.sort();
        let mut total: u64 = entries.iter().map(|e| e.3).sum();
        for (_, _, path, bytes) in &entries {
            if total <= self.max_bytes {
                break;
            }
            if keep == Some(path.as_path()) {
                continue;
            }
            match fs::remove_file(path) {
                Ok(()) => {
                    total -= bytes;
                    out.evicted += 1;
                    out.evicted_bytes += bytes;
                }
                Err(e) if e.kind() == io::ErrorKind::NotFound => total -= bytes,
                Err(source) => return Err(CacheError::Write { path: path.clone(), source }),
            }
        }
        out.kept_bytes = total;
        Ok(out)
    }

    /// The default cache location: `$ISLC_CACHE_DIR`, else `$XDG_CACHE_HOME/islc`, else
    /// `$HOME/.cache/islc`, else `.islc-cache` in the working directory. Empty variables
    /// count as unset.
    pub fn default_dir() -> PathBuf {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
        default_dir_from(var("ISLC_CACHE_DIR"), var("XDG_CACHE_HOME"), var("HOME"))
    }

    /// The directory this cache lives in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file an entry for `key` has (whether or not it exists).
    pub fn entry_path(&self, key: &str) -> Result<PathBuf, CacheError> {
        check_key(key)?;
        Ok(self.dir.join(format!("{key}.v{FORMAT_VERSION}.tube")))
    }

    /// Looks `key` up. I/O errors other than "not found" while reading an existing entry are
    /// reported as [`CacheLookup::Corrupt`] too: the entry cannot be used either way.
    pub fn get(&self, key: &str) -> Result<CacheLookup, CacheError> {
        let found = self.get_local(key)?;
        let Some(tier) = self.remote.as_ref().filter(|_| matches!(found, CacheLookup::Miss)) else {
            return Ok(found);
        };
        let path = self.entry_path(key)?;
        let name = file_name(&path);
        let Some(tmp) = tier.fetch(&name, &self.dir) else { return Ok(CacheLookup::Miss) };
        if let Err(e) = tmp.persist(&path) {
            // A concurrent writer put the entry in place meanwhile: read that one.
            if !path.is_file() {
                return Err(CacheError::Write { path, source: e.error });
            }
        }
        Ok(match self.get_local(key)? {
            CacheLookup::Corrupt(reason) => {
                tier.damaged(&name, &reason);
                let _ = fs::remove_file(&path);
                CacheLookup::Miss
            }
            found => {
                let _ = self.gc(Some(&path));
                found
            }
        })
    }

    /// [`Cache::get`] in the local directory only.
    fn get_local(&self, key: &str) -> Result<CacheLookup, CacheError> {
        let path = self.entry_path(key)?;
        // `stat` first: opening a FIFO planted under an entry's name would block forever.
        match fs::metadata(&path) {
            Ok(md) if md.is_file() => {}
            Ok(md) => {
                let what = if md.is_dir() { "a directory" } else { "not a regular file" };
                return Ok(CacheLookup::Corrupt(format!("{what} is in place of the entry")));
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                // A dangling symbolic link is in the way of the rewrite; anything else is a miss
                // (also a file a concurrent writer renamed into place just now).
                let dangling = fs::symlink_metadata(&path).is_ok_and(|md| md.file_type().is_symlink());
                return Ok(if dangling {
                    CacheLookup::Corrupt("a dangling symbolic link is in place of the entry".into())
                } else {
                    CacheLookup::Miss
                });
            }
            Err(e) => return Ok(CacheLookup::Corrupt(format!("cannot be examined: {e}"))),
        }
        let file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(CacheLookup::Miss),
            // Unreadable (permissions, I/O error): not this run's failure, a recompute.
            Err(e) => return Ok(CacheLookup::Corrupt(format!("cannot be read: {e}"))),
        };
        Ok(match read_entry(file, key) {
            Ok(tube) => {
                // Least recently *used*: a hit counts as a use for the size limit's eviction.
                if let Ok(f) = fs::OpenOptions::new().append(true).open(&path) {
                    let _ = f.set_modified(std::time::SystemTime::now());
                }
                CacheLookup::Hit(tube)
            }
            Err(EntryError::Invalid(reason)) => CacheLookup::Corrupt(reason),
            Err(EntryError::Io(e)) if e.kind() == io::ErrorKind::UnexpectedEof => {
                CacheLookup::Corrupt("the file is truncated".into())
            }
            Err(EntryError::Io(e)) => CacheLookup::Corrupt(format!("read failed: {e}")),
        })
    }

    /// Stores `values` (shape `[n_times, n_1, ..., n_d]`, any memory layout) under `key`,
    /// atomically replacing any previous entry. `meta` is stored alongside (e.g. what the key
    /// was computed from, for humans inspecting the cache).
    pub fn put(
        &self,
        key: &str,
        values: &ArrayViewD<f32>,
        meta: &serde_json::Value,
    ) -> Result<(), CacheError> {
        let path = self.entry_path(key)?;
        let shape = values.shape().to_vec();
        if shape.is_empty() {
            return Err(CacheError::BadTube { shape, reason: "a tube has at least a time axis".into() });
        }
        let payload_bytes = (values.len() as u64) * 4;
        let header =
            Header { key: key.to_string(), dtype: DTYPE.into(), shape, payload_bytes, meta: meta.clone() };
        let mut header = serde_json::to_vec(&header).expect("invariant: a header always serializes");
        // Pad the JSON with spaces so that the payload starts at a multiple of PAYLOAD_ALIGN.
        header.resize((16 + header.len()).next_multiple_of(PAYLOAD_ALIGN) - 16, b' ');
        let header_len = u32::try_from(header.len()).ok().filter(|&n| n <= MAX_HEADER).ok_or_else(|| {
            CacheError::BadTube { shape: values.shape().to_vec(), reason: "metadata too large".into() }
        })?;
        let write_err = |source| CacheError::Write { path: path.clone(), source };

        let mut tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(&self.dir).map_err(write_err)?;
        // Everything before the payload: magic, format version, header length, header.
        let mut prefix = Vec::with_capacity(16 + header.len());
        prefix.extend_from_slice(MAGIC);
        prefix.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        prefix.extend_from_slice(&header_len.to_le_bytes());
        prefix.extend_from_slice(&header);
        // Contiguous values on a little-endian Unix machine: their memory is the payload,
        // written on all threads; otherwise the values are streamed in order.
        #[cfg(all(unix, target_endian = "little"))]
        let written = match values.as_slice() {
            Some(v) => {
                write_entry_parallel(tmp.as_file(), &prefix, bytemuck::cast_slice(v)).map_err(write_err)?;
                true
            }
            None => false,
        };
        #[cfg(not(all(unix, target_endian = "little")))]
        let written = false;
        if !written {
            let mut w = HashingWriter {
                inner: BufWriter::with_capacity(CHUNK, tmp.as_file_mut()),
                hash: Hasher::new(),
            };
            w.write_all(&prefix).map_err(write_err)?;
            let mut buf = Vec::with_capacity(CHUNK);
            for &v in values.iter() {
                buf.extend_from_slice(&v.to_le_bytes());
                if buf.len() >= CHUNK {
                    w.write_all(&buf).map_err(write_err)?;
                    buf.clear();
                }
            }
            w.write_all(&buf).map_err(write_err)?;
            let digest = w.hash.finalize();
            w.inner.write_all(digest.as_bytes()).map_err(write_err)?;
            w.inner.flush().map_err(write_err)?;
        }
        #[cfg(unix)]
        {
            // Readable by everyone (tempfile creates 0600): a cache can be shared.
            use std::os::unix::fs::PermissionsExt;
            tmp.as_file().set_permissions(fs::Permissions::from_mode(0o644)).map_err(write_err)?;
        }
        tmp.as_file().sync_all().map_err(write_err)?;
        // A directory, FIFO or link in place of the entry would make the rename fail or the
        // next read hang: remove it first.
        if fs::symlink_metadata(&path).is_ok_and(|md| !md.is_file()) {
            remove_any(&path).map_err(write_err)?;
        }
        match tmp.persist(&path) {
            Ok(_) => {}
            // On platforms where renaming onto an open file fails, a concurrent writer of the
            // same key has just put an equivalent complete entry there: that is success.
            Err(_) if path.is_file() => {}
            Err(e) => return Err(write_err(e.error)),
        }
        if let Some(tier) = &self.remote {
            tier.offer(&file_name(&path), &path);
        }
        // Keep the directory within its size limit; the entry just written stays.
        self.gc(Some(&path))?;
        Ok(())
    }

    /// Deletes the entry for `key`, if any.
    pub fn remove(&self, key: &str) -> Result<(), CacheError> {
        let path = self.entry_path(key)?;
        match fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(CacheError::Write { path, source }),
        }
    }
}

/// One entry of a cache directory, as [`Cache::list`] reads it from its header (the payload's
/// checksum is verified only when the entry is used).
#[derive(Clone, Debug, Serialize)]
pub struct EntryInfo {
    /// The file name.
    pub file: String,
    pub key: String,
    /// The file's size in bytes.
    pub bytes: u64,
    /// Seconds since the Unix epoch of the last write, when the file system knows it.
    pub modified: Option<u64>,
    /// The tube's shape `[n_times, n_1, ...]` (`None` when the header cannot be read).
    pub shape: Option<Vec<usize>>,
    /// What the writer stored beside the tube (`kind`, `vehicle`, `scheme`, `grid`, ...).
    pub meta: serde_json::Value,
    /// Why the entry cannot be used as it is (another format version, an unreadable header);
    /// `None` for an entry of this version with a readable header.
    pub problem: Option<String>,
}

/// What [`Cache::clear`] removed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Cleared {
    pub files: usize,
    pub bytes: u64,
}

/// `<key>.v<N>.tube` → `(key, N)`, for a plain-hex key; `None` for other names.
fn parse_entry_name(name: &str) -> Option<(&str, u32)> {
    let (key, version) = name.strip_suffix(".tube")?.rsplit_once(".v")?;
    check_key(key).ok()?;
    Some((key, version.parse().ok()?))
}

impl Cache {
    /// The entries of the cache directory `dir` (of every format version), sorted by file
    /// name; a directory that does not exist has none. Files that are not entries are ignored.
    pub fn list(dir: &Path) -> Result<Vec<EntryInfo>, CacheError> {
        if dir.exists() && !dir.is_dir() {
            return Err(CacheError::NotADirectory { dir: dir.to_path_buf() });
        }
        let read_err = |source| CacheError::Read { path: dir.to_path_buf(), source };
        let rd = match fs::read_dir(dir) {
            Ok(rd) => rd,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(vec![]),
            Err(e) => return Err(read_err(e)),
        };
        let mut out = Vec::new();
        for e in rd {
            let e = e.map_err(read_err)?;
            let name = e.file_name().to_string_lossy().into_owned();
            let Some((key, version)) = parse_entry_name(&name) else { continue };
            let Ok(md) = fs::metadata(e.path()) else { continue };
            let modified = md
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map(|d| d.as_secs());
            let mut info = EntryInfo {
                file: name.clone(),
                key: key.to_string(),
                bytes: md.len(),
                modified,
                shape: None,
                meta: serde_json::Value::Null,
                problem: None,
            };
            if !md.is_file() {
                info.bytes = 0;
                info.problem = Some("not a regular file (`islc cache clear` or `gc` removes it)".into());
            } else if version != FORMAT_VERSION {
                info.problem = Some(format!("format version {version} (this islc reads {FORMAT_VERSION})"));
            } else {
                let header = File::open(e.path())
                    .map_err(EntryError::Io)
                    .and_then(|f| read_header(&mut BufReader::new(f), md.len(), &mut Hasher::new()));
                match header {
                    Ok((h, header_len)) if h.key == key => {
                        info.problem = size_problem(&h, header_len, md.len());
                        info.shape = Some(h.shape);
                        info.meta = h.meta;
                    }
                    Ok((h, _)) => info.problem = Some(format!("the entry holds key `{}`", h.key)),
                    Err(EntryError::Invalid(why)) => info.problem = Some(why),
                    Err(EntryError::Io(e)) => info.problem = Some(format!("unreadable: {e}")),
                }
            }
            out.push(info);
        }
        out.sort_by(|a, b| a.file.cmp(&b.file));
        Ok(out)
    }

    /// Deletes every entry of the cache directory `dir` (of every format version) and any
    /// temporary file a writer left behind; nothing else in the directory is touched.
    pub fn clear(dir: &Path) -> Result<Cleared, CacheError> {
        if dir.exists() && !dir.is_dir() {
            return Err(CacheError::NotADirectory { dir: dir.to_path_buf() });
        }
        let rd = match fs::read_dir(dir) {
            Ok(rd) => rd,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Cleared::default()),
            Err(source) => return Err(CacheError::Read { path: dir.to_path_buf(), source }),
        };
        let mut cleared = Cleared::default();
        for e in rd {
            let e = e.map_err(|source| CacheError::Read { path: dir.to_path_buf(), source })?;
            let name = e.file_name().to_string_lossy().into_owned();
            if parse_entry_name(&name).is_none() && !name.starts_with(".tmp-") {
                continue;
            }
            let Ok(md) = fs::symlink_metadata(e.path()) else { continue };
            match remove_any(&e.path()) {
                Ok(()) => {
                    cleared.files += 1;
                    cleared.bytes += md.len();
                }
                Err(x) if x.kind() == io::ErrorKind::NotFound => {}
                Err(source) => return Err(CacheError::Write { path: e.path(), source }),
            }
        }
        Ok(cleared)
    }
}

fn default_dir_from(islc: Option<PathBuf>, xdg: Option<PathBuf>, home: Option<PathBuf>) -> PathBuf {
    if let Some(d) = islc {
        d
    } else if let Some(x) = xdg {
        x.join("islc")
    } else if let Some(h) = home {
        h.join(".cache").join("islc")
    } else {
        PathBuf::from(".islc-cache")
    }
}

fn check_key(key: &str) -> Result<(), CacheError> {
    let ok = !key.is_empty()
        && key.len() <= MAX_KEY_LEN
        && key.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    if ok { Ok(()) } else { Err(CacheError::InvalidKey { key: key.to_string() }) }
}

struct HashingWriter<W: Write> {
    inner: W,
    hash: Hasher,
}

/// Feed `buf` to the hash, on all threads when it is large (BLAKE3's tree mode gives the same
/// digest however the input is split).
fn hash_update(hash: &mut Hasher, buf: &[u8]) {
    if buf.len() >= 1 << 20 {
        hash.update_rayon(buf);
    } else {
        hash.update(buf);
    }
}

/// Writes an entry (`prefix`, `payload`, then the BLAKE3 digest of both) into the empty file
/// `file`: the payload hashed and written on all threads at once, each thread writing whole
/// [`CHUNK`]s at their offsets (`pwrite`), so neither the hash nor the page-cache copy of a
/// large tube waits for the other or runs on one core. The bytes are those of the streamed
/// writer, digest included (BLAKE3's tree mode gives the same digest however the input is
/// split).
#[cfg(all(unix, target_endian = "little"))]
fn write_entry_parallel(file: &File, prefix: &[u8], payload: &[u8]) -> io::Result<()> {
    use rayon::prelude::*;
    use std::os::unix::fs::FileExt;
    let base = prefix.len() as u64;
    let (digest, written) = rayon::join(
        || {
            let mut hash = Hasher::new();
            hash.update(prefix);
            hash_update(&mut hash, payload);
            hash.finalize()
        },
        || {
            payload
                .par_chunks(CHUNK)
                .enumerate()
                .try_for_each(|(i, c)| file.write_all_at(c, base + (i * CHUNK) as u64))
        },
    );
    written?;
    file.write_all_at(prefix, 0)?;
    file.write_all_at(digest.as_bytes(), base + payload.len() as u64)
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        hash_update(&mut self.hash, &buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

enum EntryError {
    Invalid(String),
    Io(io::Error),
}

impl From<io::Error> for EntryError {
    fn from(e: io::Error) -> EntryError {
        EntryError::Io(e)
    }
}

fn invalid<T>(reason: impl Into<String>) -> Result<T, EntryError> {
    Err(EntryError::Invalid(reason.into()))
}

/// Reads the fixed part and the header of an entry of `file_len` bytes, feeding every byte
/// read to `hash`; checks magic, version, header and that the shape matches the payload size.
/// Returns the header and its length.
fn read_header(r: &mut impl Read, file_len: u64, hash: &mut Hasher) -> Result<(Header, u32), EntryError> {
    let mut read_hashed = |r: &mut dyn Read, buf: &mut [u8]| -> io::Result<()> {
        r.read_exact(buf)?;
        hash.update(&*buf);
        Ok(())
    };
    let mut fixed = [0u8; 16];
    read_hashed(r, &mut fixed)?;
    if &fixed[..8] != MAGIC {
        return invalid("not an islc tube cache entry (bad magic bytes)");
    }
    let version = u32::from_le_bytes(fixed[8..12].try_into().expect("invariant: 4 bytes"));
    if version != FORMAT_VERSION {
        return invalid(format!("format version {version} in a file named for version {FORMAT_VERSION}"));
    }
    let header_len = u32::from_le_bytes(fixed[12..16].try_into().expect("invariant: 4 bytes"));
    if header_len > MAX_HEADER || 16 + u64::from(header_len) > file_len {
        return invalid(format!("header length {header_len} does not fit the file ({file_len} bytes)"));
    }
    let mut header = vec![0u8; header_len as usize];
    read_hashed(r, &mut header)?;
    let header: Header = match serde_json::from_slice(&header) {
        Ok(h) => h,
        Err(e) => return invalid(format!("unreadable header: {e}")),
    };
    if header.dtype != DTYPE {
        return invalid(format!("dtype `{}`, expected `{DTYPE}`", header.dtype));
    }
    let count = header.shape.iter().try_fold(1u64, |acc, &n| acc.checked_mul(n as u64));
    if header.shape.is_empty() || count.and_then(|c| c.checked_mul(4)) != Some(header.payload_bytes) {
        return invalid(format!(
            "shape {:?} does not match the payload size {} bytes",
            header.shape, header.payload_bytes
        ));
    }
    Ok((header, header_len))
}

/// Why an entry's sizes cannot be right: the file length does not match the header, or the
/// payload is larger than this machine's memory (a sparse file can claim 100 GB cheaply).
fn size_problem(header: &Header, header_len: u32, file_len: u64) -> Option<String> {
    let expected_len = (16 + u64::from(header_len) + CHECKSUM_LEN as u64).checked_add(header.payload_bytes);
    if expected_len != Some(file_len) {
        return Some(format!(
            "the file has {file_len} bytes, expected {} (truncated or extended)",
            expected_len.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string())
        ));
    }
    let memory = crate::hj::memory::physical_memory().unwrap_or(u64::MAX);
    if header.payload_bytes > memory {
        return Some(format!(
            "a payload of {} is larger than this machine's memory ({})",
            crate::hj::memory::human_bytes(header.payload_bytes),
            crate::hj::memory::human_bytes(memory)
        ));
    }
    None
}

/// Bytes of the payload read (on one thread) while the previous ones are hashed and checked
/// for finite values (on the other): small enough to stay in cache between the two.
const READ_CHUNK: usize = 1 << 20;

/// Reads and verifies one entry; the values are returned only once the checksum matched.
///
/// The values' buffer comes from the allocator zeroed ([`bytemuck::try_zeroed_vec`]: fresh
/// pages of the operating system, not written by islc), and the payload is read into it in
/// [`READ_CHUNK`] pieces while the previous piece is fed to the hash and scanned for non-finite
/// values ([`read_payload`]): one pass over the payload instead of four (zeroing, reading,
/// hashing, scanning). Nothing leaves this function before the checksum over every byte
/// matched.
fn read_entry(file: File, key: &str) -> Result<CachedTube, EntryError> {
    let file_len = file.metadata()?.len();
    let mut r = BufReader::with_capacity(1 << 16, file);
    let mut hash = Hasher::new();
    let (header, header_len) = read_header(&mut r, file_len, &mut hash)?;
    if header.key != key {
        return invalid(format!("entry holds key `{}`", header.key));
    }
    if let Some(problem) = size_problem(&header, header_len, file_len) {
        return invalid(problem);
    }
    let count = (header.payload_bytes / 4) as usize;
    let offset = 16 + header_len as usize;
    #[cfg(all(target_os = "linux", target_endian = "little"))]
    if offset.is_multiple_of(4) && header.payload_bytes >= crate::mapped::MIN_BYTES as u64 {
        // The usual case for an entry written by this islc (its payload starts at a multiple
        // of 64); a failed mapping (a file system without mmap) falls back to reading.
        if let Ok(mapping) = crate::mapped::Mapping::map(r.get_ref(), file_len as usize) {
            return verify_mapped(mapping, header, offset, count, hash);
        }
    }
    // The header was read through the buffer; the payload is read straight from the file.
    r.seek(io::SeekFrom::Start(offset as u64))?;
    let mut file = r.into_inner();
    let Ok(mut values) = bytemuck::try_zeroed_vec::<f32>(count) else {
        return invalid(format!("a payload of {} bytes cannot be allocated", header.payload_bytes));
    };
    let finite = read_payload(&mut file, bytemuck::cast_slice_mut(&mut values), &mut hash)?;
    let mut stored = [0u8; CHECKSUM_LEN];
    file.read_exact(&mut stored)?;
    if hash.finalize() != blake3::Hash::from_bytes(stored) {
        return invalid("checksum mismatch (the entry was modified or damaged)");
    }
    if cfg!(target_endian = "big") {
        values.iter_mut().for_each(|v| *v = f32::from_bits(u32::from_le(v.to_bits())));
    }
    // A well-checksummed entry can still hold garbage (written by something else, or by a bug):
    // a NaN value function would silently turn every verdict.
    if !finite && let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return invalid(format!("value {i} of the tube is not finite ({})", values[i]));
    }
    let values = ArrayD::from_shape_vec(IxDyn(&header.shape), values)
        .map_err(|e| EntryError::Invalid(format!("shape error: {e}")))?;
    Ok(CachedTube { values, meta: header.meta })
}

/// Verifies an entry mapped whole ([`crate::mapped`]): its payload of `count` values at byte
/// `offset` is fed to `hash` (which has seen every byte before it) and scanned for non-finite
/// values in [`MAPPED_PIECE`] pieces, each hashed on all threads and then scanned while it is
/// still in the cache; the stored checksum is compared; only then does the mapping become the
/// tube's values.
#[cfg(all(target_os = "linux", target_endian = "little"))]
fn verify_mapped(
    mapping: crate::mapped::Mapping,
    header: Header,
    offset: usize,
    count: usize,
    mut hash: Hasher,
) -> Result<CachedTube, EntryError> {
    use rayon::prelude::*;
    let bytes = mapping.bytes();
    let payload = &bytes[offset..offset + count * 4];
    let mut finite = true;
    for piece in payload.chunks(MAPPED_PIECE) {
        hash.update_rayon(piece);
        finite &= piece.par_chunks(1 << 16).map(all_finite).reduce(|| true, |a, b| a & b);
    }
    let stored = &bytes[offset + count * 4..];
    if stored.len() != CHECKSUM_LEN
        || hash.finalize() != blake3::Hash::from_bytes(stored.try_into().expect("32 bytes"))
    {
        return invalid("checksum mismatch (the entry was modified or damaged)");
    }
    if !finite {
        let values: &[f32] = bytemuck::cast_slice(payload);
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return invalid(format!("value {i} of the tube is not finite ({})", values[i]));
        }
    }
    // More mapped tubes alive than the allocator's table holds: copy this one out.
    let values = mapping.into_vec(offset, count).unwrap_or_else(|mapping| {
        bytemuck::cast_slice(&mapping.bytes()[offset..offset + count * 4]).to_vec()
    });
    let values = ArrayD::from_shape_vec(IxDyn(&header.shape), values)
        .map_err(|e| EntryError::Invalid(format!("shape error: {e}")))?;
    Ok(CachedTube { values, meta: header.meta })
}

/// Bytes of a mapped payload hashed, then scanned for finite values, at a time: small enough
/// to be scanned from the last-level cache after the hash read it, large enough for the hash
/// to split across threads.
#[cfg_attr(not(all(target_os = "linux", target_endian = "little")), allow(dead_code))]
const MAPPED_PIECE: usize = 8 << 20;

/// Fills `payload` from `r` and feeds it, in order, to `hash`; returns whether every value
/// (little-endian f32) is finite. Piece `i + 1` is read while piece `i` is hashed and scanned
/// (two threads of the rayon pool), so the read (the copy out of the page cache, and the page
/// faults of a fresh buffer) overlaps the hash. On an error the payload is partly filled and
/// `hash` incomplete: the caller discards both.
fn read_payload(r: &mut (impl Read + Send), payload: &mut [u8], hash: &mut Hasher) -> io::Result<bool> {
    let mut pieces = payload.chunks_mut(READ_CHUNK);
    let Some(mut current) = pieces.next() else { return Ok(true) };
    r.read_exact(current)?;
    let mut finite = true;
    loop {
        let next = pieces.next();
        let (read, ()) = rayon::join(
            || next.map(|n| r.read_exact(n).map(|()| n)).transpose(),
            || {
                hash.update(current);
                finite &= all_finite(current);
            },
        );
        match read? {
            Some(n) => current = n,
            None => return Ok(finite),
        }
    }
}

/// Whether every little-endian f32 in `bytes` (a whole number of values) is finite: its
/// exponent bits are not all ones. Branch-free, so the scan vectorises.
fn all_finite(bytes: &[u8]) -> bool {
    const EXPONENT: u32 = 0x7f80_0000;
    bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) & EXPONENT)
        .fold(true, |ok, e| ok & (e != EXPONENT))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array, ArrayD, IxDyn};
    use serde_json::json;

    const KEY: &str = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

    fn tube() -> ArrayD<f32> {
        Array::from_shape_fn(IxDyn(&[5, 7, 6, 3]), |ix| {
            (ix[0] as f32) * 0.5 - (ix[1] as f32) + (ix[2] as f32) * 0.25 + ix[3] as f32 * 1e-3
        })
    }

    fn put_sample(cache: &Cache) -> ArrayD<f32> {
        let t = tube();
        cache.put(KEY, &t.view(), &json!({"model": "bicycle", "n": 3})).unwrap();
        t
    }

    #[test]
    fn round_trip_keeps_values_shape_and_meta() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path().join("nested/cache")).unwrap();
        let t = put_sample(&cache);
        match cache.get(KEY).unwrap() {
            CacheLookup::Hit(hit) => {
                assert_eq!(hit.values, t);
                assert_eq!(hit.meta, json!({"model": "bicycle", "n": 3}));
            }
            other => panic!("expected a hit, got {other:?}"),
        }
    }

    #[test]
    fn non_standard_layout_is_stored_in_logical_order() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let t = tube();
        let permuted = t.view().permuted_axes(IxDyn(&[0, 2, 1, 3]));
        cache.put(KEY, &permuted, &json!(null)).unwrap();
        let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
        assert_eq!(hit.values, permuted);
    }

    #[test]
    fn missing_key_is_a_miss_and_bad_keys_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
        for bad in ["", "../etc/passwd", "ABCDEF", "12 34", &"a".repeat(129)] {
            assert!(matches!(cache.get(bad), Err(CacheError::InvalidKey { .. })), "{bad}");
        }
    }

    #[test]
    fn every_corrupted_byte_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let t = tube();
        cache.put(KEY, &t.view(), &json!({})).unwrap();
        let path = cache.entry_path(KEY).unwrap();
        let good = fs::read(&path).unwrap();
        // Flip one bit at positions spread over magic, version, header, payload and checksum.
        let step = (good.len() / 97).max(1);
        for pos in (0..good.len()).step_by(step).chain([good.len() - 1, 9, 13]) {
            let mut bad = good.clone();
            bad[pos] ^= 0x10;
            fs::write(&path, &bad).unwrap();
            match cache.get(KEY).unwrap() {
                CacheLookup::Corrupt(reason) => assert!(!reason.is_empty()),
                other => panic!("byte {pos} flipped but got {other:?}"),
            }
        }
        fs::write(&path, &good).unwrap();
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)));
    }

    #[test]
    fn truncated_and_extended_files_are_detected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        put_sample(&cache);
        let path = cache.entry_path(KEY).unwrap();
        let good = fs::read(&path).unwrap();
        for len in [0, 5, 16, 40, good.len() / 2, good.len() - 1] {
            fs::write(&path, &good[..len]).unwrap();
            assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)), "length {len}");
        }
        let mut longer = good.clone();
        longer.push(0);
        fs::write(&path, &longer).unwrap();
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)));
    }

    #[test]
    fn corrupt_entry_is_replaced_by_put() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        put_sample(&cache);
        let path = cache.entry_path(KEY).unwrap();
        fs::write(&path, b"garbage").unwrap();
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)));
        let t = put_sample(&cache);
        let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
        assert_eq!(hit.values, t);
        let w = corrupt_entry_warning(&path, "checksum mismatch");
        assert_eq!(w.code, Code::W0501);
        assert!(w.notes[0].contains("checksum mismatch"));
    }

    #[test]
    fn other_format_versions_are_invisible_or_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        put_sample(&cache);
        let path = cache.entry_path(KEY).unwrap();
        let good = fs::read(&path).unwrap();
        // An entry of another version, under its own name, is simply not found.
        fs::rename(&path, dir.path().join(format!("{KEY}.v{}.tube", FORMAT_VERSION + 1))).unwrap();
        assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
        // So is an entry of version 1 (SHA-256 checksums), and `cache list` says why it is unused.
        fs::write(dir.path().join(format!("{KEY}.v1.tube")), &good).unwrap();
        assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
        let listed = Cache::list(dir.path()).unwrap();
        let v1 = listed.iter().find(|e| e.file == format!("{KEY}.v1.tube")).unwrap();
        assert_eq!(v1.problem.as_deref(), Some("format version 1 (this islc reads 2)"));
        fs::remove_file(dir.path().join(format!("{KEY}.v1.tube"))).unwrap();
        // A file named for this version with another version inside (even with a recomputed
        // checksum) is rejected, not trusted.
        let mut other = good.clone();
        other[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        let n = other.len() - CHECKSUM_LEN;
        let digest = blake3::hash(&other[..n]);
        other[n..].copy_from_slice(digest.as_bytes());
        fs::write(&path, &other).unwrap();
        match cache.get(KEY).unwrap() {
            CacheLookup::Corrupt(reason) => assert!(reason.contains("format version"), "{reason}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_entry_under_the_wrong_name_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        put_sample(&cache);
        let other_key = "ff";
        fs::copy(cache.entry_path(KEY).unwrap(), cache.entry_path(other_key).unwrap()).unwrap();
        assert!(matches!(cache.get(other_key).unwrap(), CacheLookup::Corrupt(r) if r.contains("holds key")));
    }

    #[test]
    fn writes_leave_no_partial_file_under_the_final_name() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let big = Array::from_shape_fn(IxDyn(&[8, 64, 64, 16]), |ix| ix[1] as f32 - ix[2] as f32);
        let path = cache.entry_path(KEY).unwrap();
        std::thread::scope(|s| {
            let writer = s.spawn(|| {
                for _ in 0..4 {
                    cache.put(KEY, &big.view(), &json!({})).unwrap();
                }
            });
            // While the writer runs, the final name is either absent or a complete entry.
            while !writer.is_finished() {
                match cache.get(KEY).unwrap() {
                    CacheLookup::Miss => {}
                    CacheLookup::Hit(hit) => assert_eq!(hit.values, big),
                    CacheLookup::Corrupt(r) => panic!("a reader saw a partial entry: {r}"),
                }
            }
            writer.join().unwrap();
        });
        assert!(path.is_file());
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "temporary files left behind: {names:?}");
    }

    #[test]
    fn concurrent_writers_of_one_key_leave_one_complete_entry() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let t = tube();
        std::thread::scope(|s| {
            for _ in 0..6 {
                s.spawn(|| cache.put(KEY, &t.view(), &json!({})).unwrap());
            }
        });
        let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
        assert_eq!(hit.values, t);
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    // ---- the pipelined payload read -----------------------------------------------------

    /// A tube of several read pieces ([`READ_CHUNK`]), more than one mapped piece
    /// ([`MAPPED_PIECE`]) and a partial one of each.
    fn multi_piece_tube() -> ArrayD<f32> {
        let n = (MAPPED_PIECE + 2 * READ_CHUNK + READ_CHUNK / 2 + 12) / 4;
        Array::from_shape_fn(IxDyn(&[n / 3, 3]), |ix| (ix[0] as f32).sin() * 1e3 + ix[1] as f32)
    }

    /// How an entry is laid out on disk, so that both ways of reading it are tested.
    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Layout {
        /// As this islc writes it: the payload at a multiple of [`PAYLOAD_ALIGN`] (mapped on
        /// Linux).
        Written,
        /// As an older islc wrote it: the payload at an odd offset (always read).
        OddOffset,
    }

    /// Rewrites the entry at `path` with one more space in its header (so its payload starts
    /// one byte later) and a checksum that matches again.
    fn shift_payload_by_one(path: &Path) {
        let old = fs::read(path).unwrap();
        let h = u32::from_le_bytes(old[12..16].try_into().unwrap()) as usize;
        let mut new = old[..12].to_vec();
        new.extend_from_slice(&(h as u32 + 1).to_le_bytes());
        new.extend_from_slice(&old[16..16 + h]);
        new.push(b' ');
        new.extend_from_slice(&old[16 + h..old.len() - CHECKSUM_LEN]);
        let digest = blake3::hash(&new);
        new.extend_from_slice(digest.as_bytes());
        fs::write(path, new).unwrap();
    }

    /// Puts `t` under [`KEY`] in `layout`.
    fn put_as(cache: &Cache, t: &ArrayD<f32>, layout: Layout) {
        cache.put(KEY, &t.view(), &json!({"n": 1})).unwrap();
        let path = cache.entry_path(KEY).unwrap();
        let header = u32::from_le_bytes(fs::read(&path).unwrap()[12..16].try_into().unwrap()) as usize;
        assert_eq!((16 + header) % PAYLOAD_ALIGN, 0, "the writer aligns the payload");
        if layout == Layout::OddOffset {
            shift_payload_by_one(&path);
        }
    }

    /// Whether `values` lives in a mapping of the entry (rather than in memory it was read into).
    fn mapped(values: &ArrayD<f32>) -> bool {
        #[cfg(all(target_os = "linux", target_endian = "little"))]
        return crate::mapped::is_mapped(values.as_ptr());
        #[cfg(not(all(target_os = "linux", target_endian = "little")))]
        return false;
    }

    #[test]
    fn a_multi_piece_entry_round_trips_and_a_flip_in_any_piece_is_caught() {
        for layout in [Layout::Written, Layout::OddOffset] {
            let dir = tempfile::tempdir().unwrap();
            let cache = Cache::open(dir.path()).unwrap();
            let t = multi_piece_tube();
            put_as(&cache, &t, layout);
            let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
            assert_eq!(hit.values, t);
            assert_eq!(hit.meta, json!({"n": 1}));
            let in_place =
                cfg!(all(target_os = "linux", target_endian = "little")) && layout == Layout::Written;
            assert_eq!(mapped(&hit.values), in_place, "{layout:?}");
            // The tube is an ordinary array: written to, grown, dropped.
            let mut values = hit.values.into_raw_vec_and_offset().0;
            values[0] = -0.0;
            values.extend_from_slice(&[1.0; 1000]);
            assert_eq!(values.len(), t.len() + 1000);
            drop(values);
            let path = cache.entry_path(KEY).unwrap();
            let good = fs::read(&path).unwrap();
            let CacheLookup::Hit(again) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
            assert_eq!(again.values, t, "writing to a mapped tube never reaches the file");
            let payload_at = good.len() - CHECKSUM_LEN - t.len() * 4;
            // The first and last byte of every piece of either reader, one inside the partial
            // piece, the checksum.
            let mut at: Vec<usize> =
                (0..10).flat_map(|p| [p * READ_CHUNK, (p + 1) * READ_CHUNK - 1]).collect();
            at.extend([MAPPED_PIECE - 1, MAPPED_PIECE, t.len() * 4 - 1, 2 * READ_CHUNK + 77]);
            at.retain(|&o| o < t.len() * 4);
            for off in at.into_iter().map(|o| payload_at + o).chain([good.len() - 1, payload_at - 1]) {
                let mut bad = good.clone();
                bad[off] ^= 0x10;
                fs::write(&path, &bad).unwrap();
                let why = corrupt(cache.get(KEY).unwrap());
                // A flip in the header's padding is a checksum mismatch too, or (where it turns a
                // space into a `0`) an unreadable header.
                assert!(
                    why.contains("checksum") || why.contains("header"),
                    "{layout:?}: flip at {off}: {why}"
                );
            }
            // Cut inside the second piece: a length mismatch, caught before any read.
            fs::write(&path, &good[..payload_at + READ_CHUNK + 5]).unwrap();
            assert!(corrupt(cache.get(KEY).unwrap()).contains("truncated"));
        }
    }

    #[test]
    fn a_non_finite_value_in_a_late_piece_is_found_after_the_checksum() {
        for layout in [Layout::Written, Layout::OddOffset] {
            let dir = tempfile::tempdir().unwrap();
            let cache = Cache::open(dir.path()).unwrap();
            let mut t = multi_piece_tube();
            // In the last mapped piece and in the first (of both readers).
            for i in [t.len() - 3, 5] {
                for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::from_bits(0xffc0_0001)] {
                    let mut u = t.clone();
                    *u.iter_mut().nth(i).unwrap() = bad;
                    put_as(&cache, &u, layout);
                    let why = corrupt(cache.get(KEY).unwrap());
                    assert!(
                        why.contains(&format!("value {i} of the tube is not finite")),
                        "{layout:?}: {why}"
                    );
                }
            }
            // Extremes that are finite pass.
            t.iter_mut()
                .take(4)
                .zip([f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::from_bits(1)])
                .for_each(|(a, b)| *a = b);
            put_as(&cache, &t, layout);
            assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(h) if h.values == t));
        }
    }

    /// Returns at most 7 bytes a call (short reads), or fails after `fail_after` bytes.
    struct Trickle<'a> {
        data: &'a [u8],
        at: usize,
        fail_after: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.at >= self.fail_after {
                return Err(io::Error::other("device gone"));
            }
            let n = buf.len().min(7).min(self.data.len() - self.at).min(self.fail_after - self.at);
            buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    #[test]
    fn read_payload_hashes_every_byte_in_order_on_one_or_two_threads() {
        let data: Vec<u8> = (0..2 * READ_CHUNK + 4 * 1000).map(|i| (i % 251) as u8).collect();
        for len in [0, 4, READ_CHUNK, READ_CHUNK + 4, 2 * READ_CHUNK, data.len()] {
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut out = vec![0u8; len];
                let mut hash = Hasher::new();
                hash.update(b"header");
                let mut r = Trickle { data: &data, at: 0, fail_after: usize::MAX };
                let finite = pool.install(|| read_payload(&mut r, &mut out, &mut hash)).unwrap();
                assert_eq!(out, data[..len], "len {len}, {threads} threads");
                let mut want = Hasher::new();
                want.update(b"header");
                want.update(&data[..len]);
                assert_eq!(hash.finalize(), want.finalize(), "len {len}, {threads} threads");
                let want_finite = data[..len]
                    .chunks_exact(4)
                    .all(|b| f32::from_le_bytes(b.try_into().unwrap()).is_finite());
                assert_eq!(finite, want_finite, "len {len}");
            }
        }
        // A read error in any piece is returned, not a partial success.
        for fail_after in [3, READ_CHUNK + 1, 2 * READ_CHUNK + 9] {
            let mut out = vec![0u8; data.len()];
            let mut r = Trickle { data: &data, at: 0, fail_after };
            assert!(read_payload(&mut r, &mut out, &mut Hasher::new()).is_err(), "fail after {fail_after}");
        }
        // A payload longer than the input is an unexpected end.
        let mut out = vec![0u8; data.len() + 4];
        let mut r = Trickle { data: &data, at: 0, fail_after: usize::MAX };
        let e = read_payload(&mut r, &mut out, &mut Hasher::new()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::UnexpectedEof);
    }

    #[test]
    fn all_finite_is_false_exactly_for_an_exponent_of_all_ones() {
        let le = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        assert!(all_finite(&[]));
        assert!(all_finite(&le(&[0.0, -0.0, 1.0, f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::from_bits(1)])));
        for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -f32::NAN, f32::from_bits(0x7f80_0001)] {
            for at in 0..5 {
                let mut v = vec![1.5f32; 5];
                v[at] = bad;
                assert!(!all_finite(&le(&v)), "{bad} at {at}");
            }
        }
        // Every exponent: only 0xff is non-finite.
        for e in 0u32..=255 {
            let x = f32::from_bits((e << 23) | 0x1234);
            assert_eq!(all_finite(&le(&[x])), x.is_finite(), "exponent {e}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// Any shape and any finite f32 bit pattern (subnormals, signed zeros) comes back bit
        /// for bit; flipping any one bit of the file is detected. (Non-finite values are
        /// refused on load: `a_non_finite_tube_with_a_valid_checksum_is_corrupt`.)
        #[test]
        fn round_trip_is_bit_exact_and_any_flip_is_caught(
            shape in proptest::collection::vec(1usize..5, 1..5),
            seed in proptest::prelude::any::<u64>(),
            flip in proptest::prelude::any::<proptest::sample::Index>(),
            bit in 0u8..8,
        ) {
            let n: usize = shape.iter().product();
            let mut state = seed | 1;
            let bits: Vec<u32> = (0..n).map(|_| {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                // An exponent of all ones (NaN, infinity) loses its second-highest bit.
                let b = state as u32;
                if f32::from_bits(b).is_finite() { b } else { b & !0x4000_0000 }
            }).collect();
            let values = ArrayD::from_shape_vec(IxDyn(&shape), bits.iter().map(|&b| f32::from_bits(b)).collect()).unwrap();
            let dir = tempfile::tempdir().unwrap();
            let cache = Cache::open(dir.path()).unwrap();
            cache.put("ab12", &values.view(), &json!({"seed": seed})).unwrap();
            let CacheLookup::Hit(hit) = cache.get("ab12").unwrap() else { panic!("expected a hit") };
            let back: Vec<u32> = hit.values.iter().map(|v| v.to_bits()).collect();
            proptest::prop_assert_eq!(hit.values.shape(), &shape[..]);
            proptest::prop_assert_eq!(back, bits);
            let path = cache.entry_path("ab12").unwrap();
            let mut bytes = fs::read(&path).unwrap();
            let pos = flip.index(bytes.len());
            bytes[pos] ^= 1 << bit;
            fs::write(&path, &bytes).unwrap();
            proptest::prop_assert!(matches!(cache.get("ab12").unwrap(), CacheLookup::Corrupt(_)), "flip at {}", pos);
        }
    }

    /// A contiguous tube is written on all threads, chunk by chunk at its offsets; any other
    /// view is streamed value by value. Both give the same file, byte for byte, and it reads
    /// back: here with a payload of several chunks and a partial last one.
    #[test]
    fn parallel_and_streamed_writes_give_the_same_entry() {
        let n = 2 * CHUNK / 4 + 12_345;
        let values: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 1e3).collect();
        let a = ArrayD::from_shape_vec(IxDyn(&[n / 5, 5]), values[..n / 5 * 5].to_vec()).unwrap();
        // The same values in Fortran order: a transposed view of it is `a` again, but not
        // contiguous in C order.
        let f = a.t().as_standard_layout().into_owned();
        let v = f.t();
        assert!(v.as_slice().is_none());
        assert_eq!(v, a.view());
        let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (c1, c2) = (Cache::open(d1.path()).unwrap(), Cache::open(d2.path()).unwrap());
        c1.put("cd34", &a.view(), &json!({"k": 1})).unwrap();
        c2.put("cd34", &v.into_dyn(), &json!({"k": 1})).unwrap();
        let (b1, b2) = (
            fs::read(c1.entry_path("cd34").unwrap()).unwrap(),
            fs::read(c2.entry_path("cd34").unwrap()).unwrap(),
        );
        assert_eq!(b1.len(), b2.len());
        assert!(b1 == b2, "the two writers' entries differ");
        let CacheLookup::Hit(hit) = c1.get("cd34").unwrap() else { panic!("expected a hit") };
        assert_eq!(hit.values, a);
    }

    #[test]
    fn default_dir_follows_the_documented_order() {
        let p = |s: &str| Some(PathBuf::from(s));
        assert_eq!(default_dir_from(p("/c"), p("/x"), p("/h")), PathBuf::from("/c"));
        assert_eq!(default_dir_from(None, p("/x"), p("/h")), PathBuf::from("/x/islc"));
        assert_eq!(default_dir_from(None, None, p("/h")), PathBuf::from("/h/.cache/islc"));
        assert_eq!(default_dir_from(None, None, None), PathBuf::from(".islc-cache"));
    }

    #[test]
    fn a_file_in_place_of_the_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("file");
        fs::write(&f, b"x").unwrap();
        let err = Cache::open(&f).unwrap_err();
        assert!(matches!(err, CacheError::NotADirectory { .. }));
        assert_eq!(err.into_diagnostic().code, Code::E0501);
    }

    #[test]
    fn list_reads_headers_and_clear_removes_only_entries() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        assert!(Cache::list(&dir.path().join("none")).unwrap().is_empty(), "a missing directory is empty");
        put_sample(&cache);
        let other = "ab".repeat(32);
        cache.put(&other, &tube().view(), &json!({"kind": "corridor", "vehicle": "V2"})).unwrap();
        // A damaged header, an entry of another format version, a stale temporary file, and
        // files that are not entries.
        let bad = "cd".repeat(32);
        std::fs::write(cache.entry_path(&bad).unwrap(), b"ISLCTUBE\x01\0\0\0garbage").unwrap();
        std::fs::write(dir.path().join(format!("{KEY}.v0.tube")), b"old").unwrap();
        std::fs::write(dir.path().join(".tmp-abc"), b"partial").unwrap();
        std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
        std::fs::write(dir.path().join("XYZ.v1.tube"), b"not a key").unwrap();

        let l = Cache::list(dir.path()).unwrap();
        let names: Vec<&str> = l.iter().map(|e| e.file.as_str()).collect();
        let mut want = vec![
            format!("{KEY}.v0.tube"),
            format!("{KEY}.v{FORMAT_VERSION}.tube"),
            format!("{other}.v{FORMAT_VERSION}.tube"),
            format!("{bad}.v{FORMAT_VERSION}.tube"),
        ];
        want.sort();
        assert_eq!(names, want);
        let by = |f: &str| l.iter().find(|e| e.file == f).unwrap();
        let ok = by(&format!("{KEY}.v{FORMAT_VERSION}.tube"));
        assert_eq!((ok.shape.clone(), ok.problem.clone()), (Some(vec![5, 7, 6, 3]), None));
        assert_eq!(ok.meta, json!({"model": "bicycle", "n": 3}));
        assert_eq!(ok.bytes, std::fs::metadata(cache.entry_path(KEY).unwrap()).unwrap().len());
        assert_eq!(by(&format!("{other}.v{FORMAT_VERSION}.tube")).meta["kind"], "corridor");
        assert!(by(&format!("{KEY}.v0.tube")).problem.as_deref().unwrap().contains("format version 0"));
        assert!(
            by(&format!("{bad}.v{FORMAT_VERSION}.tube")).problem.is_some()
                && by(&format!("{bad}.v{FORMAT_VERSION}.tube")).shape.is_none()
        );

        let c = Cache::clear(dir.path()).unwrap();
        assert_eq!(c.files, 5, "four entries and the temporary file");
        let mut left: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        assert_eq!(left, ["XYZ.v1.tube", "notes.txt"]);
        assert!(Cache::list(dir.path()).unwrap().is_empty());
        assert_eq!(Cache::clear(&dir.path().join("none")).unwrap(), Cleared::default());
        let file = dir.path().join("notes.txt");
        assert!(matches!(Cache::list(&file), Err(CacheError::NotADirectory { .. })));
        assert!(matches!(Cache::clear(&file), Err(CacheError::NotADirectory { .. })));
    }

    // ---- hostile directories (issue 14) -----------------------------------------------------

    fn corrupt(l: CacheLookup) -> String {
        match l {
            CacheLookup::Corrupt(why) => why,
            other => panic!("expected a corrupt entry, got {other:?}"),
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_or_directory_in_place_of_an_entry_is_corrupt_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let path = cache.entry_path(KEY).unwrap();
        assert!(std::process::Command::new("mkfifo").arg(&path).status().unwrap().success());
        // Returns at once (opening the FIFO would block until a writer appears).
        assert!(corrupt(cache.get(KEY).unwrap()).contains("not a regular file"));
        let t = put_sample(&cache);
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(h) if h.values == t));
        fs::remove_file(&path).unwrap();
        fs::create_dir(&path).unwrap();
        fs::write(path.join("inside"), b"x").unwrap();
        assert!(corrupt(cache.get(KEY).unwrap()).contains("directory"));
        let listed = Cache::list(dir.path()).unwrap();
        assert!(listed[0].problem.as_deref().unwrap().contains("not a regular file"));
        put_sample(&cache);
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)), "the directory was replaced");
        fs::remove_file(&path).unwrap();
        fs::create_dir(&path).unwrap();
        assert_eq!(Cache::clear(dir.path()).unwrap().files, 1, "clear removes a directory entry");
        assert!(!path.exists());
    }

    #[cfg(unix)]
    #[test]
    fn an_unreadable_entry_is_a_recompute_not_a_failure() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let path = cache.entry_path(KEY).unwrap();
        // A symbolic link to itself cannot be opened (ELOOP), whoever runs the test.
        std::os::unix::fs::symlink(&path, &path).unwrap();
        assert!(corrupt(cache.get(KEY).unwrap()).contains("cannot be examined"));
        put_sample(&cache);
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)));
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o644, "shareable");
    }

    #[test]
    fn a_huge_claimed_payload_is_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let header = Header {
            key: KEY.into(),
            dtype: DTYPE.into(),
            shape: vec![25_000, 1_000_000],
            payload_bytes: 100_000_000_000,
            meta: json!({}),
        };
        let h = serde_json::to_vec(&header).unwrap();
        let mut bytes = MAGIC.to_vec();
        bytes.extend(FORMAT_VERSION.to_le_bytes());
        bytes.extend((h.len() as u32).to_le_bytes());
        bytes.extend(&h);
        let path = cache.entry_path(KEY).unwrap();
        fs::write(&path, &bytes).unwrap();
        // A sparse file of exactly the claimed length (100 GB, no disk used).
        let f = fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(bytes.len() as u64 + 100_000_000_000 + CHECKSUM_LEN as u64).unwrap();
        drop(f);
        let why = corrupt(cache.get(KEY).unwrap());
        let memory = crate::hj::memory::physical_memory().unwrap_or(u64::MAX);
        if memory < 100_000_000_000 {
            assert!(why.contains("larger than this machine's memory"), "{why}");
            let listed = Cache::list(dir.path()).unwrap();
            assert!(
                listed[0].problem.as_deref().unwrap().contains("memory"),
                "cache list must not call it healthy"
            );
        }
    }

    #[test]
    fn a_non_finite_tube_with_a_valid_checksum_is_corrupt() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let mut t = tube();
        t.fill(f32::NAN);
        cache.put(KEY, &t.view(), &json!({})).unwrap();
        assert!(corrupt(cache.get(KEY).unwrap()).contains("not finite"));
    }

    #[test]
    fn stale_temporaries_are_reclaimed_and_fresh_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let old = dir.path().join(".tmp-killed");
        let fresh = dir.path().join(".tmp-live");
        fs::write(&old, b"partial").unwrap();
        fs::write(&fresh, b"partial").unwrap();
        let an_hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        File::options().write(true).open(&old).unwrap().set_modified(an_hour_ago).unwrap();
        Cache::open(dir.path()).unwrap();
        assert!(!old.exists(), "a killed writer's file is removed on open");
        assert!(fresh.exists(), "a live writer's file is kept");
    }

    #[test]
    fn the_size_limit_evicts_least_recently_used_entries() {
        let dir = tempfile::tempdir().unwrap();
        let keys = ["aa", "bb", "cc"];
        let cache = Cache::open(dir.path()).unwrap().with_max_bytes(u64::MAX);
        let t = tube();
        for (i, k) in keys.iter().enumerate() {
            cache.put(k, &t.view(), &json!({})).unwrap();
            let when = std::time::SystemTime::now() - std::time::Duration::from_secs(1000 - 100 * i as u64);
            File::options()
                .write(true)
                .open(cache.entry_path(k).unwrap())
                .unwrap()
                .set_modified(when)
                .unwrap();
        }
        let one = fs::metadata(cache.entry_path("aa").unwrap()).unwrap().len();
        // Using `aa` makes `bb` the least recently used.
        assert!(matches!(cache.get("aa").unwrap(), CacheLookup::Hit(_)));
        let c = cache.clone().with_max_bytes(2 * one).gc(None).unwrap();
        assert_eq!((c.evicted, c.kept_bytes), (1, 2 * one));
        assert!(!cache.entry_path("bb").unwrap().exists());
        assert!(cache.entry_path("aa").unwrap().exists() && cache.entry_path("cc").unwrap().exists());
        // A put beyond the limit keeps the new entry and evicts the oldest other one.
        let small = cache.with_max_bytes(one);
        small.put("dd", &t.view(), &json!({})).unwrap();
        let left: Vec<_> = Cache::list(dir.path()).unwrap().into_iter().map(|e| e.key).collect();
        assert_eq!(left, ["dd"]);
    }
}
