//! The tube cache: offline reach-avoid tubes and corridors on disk, addressed by content.
//!
//! The executor computes a key for every offline tube and every corridor: a hex SHA-256 over
//! everything that determines the tube (model and parameters, grid, sets, horizon, samples,
//! scheme, precision; for a corridor also its windows, the clearance and, through its danger
//! set, the chain of higher-priority corridors: see `verify::run::corridor_cache_key`).
//! This module stores and finds tubes under that key; it never interprets it, except to check
//! that it is a plain hex string (so it is safe as a file name).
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
//!
//! # Parts
//!
//! - [`entry`]: the entry file format, its writer and its verifying reader;
//! - [`dir`]: the local directory's size limit, eviction, `list` and `clear`;
//! - [`store`]: the interface of a shared store (get, put-if-absent, list, delete) and its
//!   local-directory backend, with the test-suite every backend passes;
//! - `remote` (feature `remote-cache`): object storage behind that interface, and the remote
//!   tier that reads through the local directory (prefetching, uploading in the background).

use std::fs::{self, File};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ndarray::{ArrayD, ArrayViewD};

use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};

pub mod dir;
pub mod entry;
#[cfg(feature = "remote-cache")]
pub mod remote;
pub mod store;
#[cfg(feature = "remote-cache")]
pub mod tier;

use dir::remove_any;
pub use dir::{Cleared, Collected, DEFAULT_MAX_BYTES, EntryInfo, MAX_ENV, STALE_TMP_SECS};
pub use entry::FORMAT_VERSION;
use entry::{EntryError, read_entry};

/// Longest accepted key (a SHA-512 in hex is 128 characters).
const MAX_KEY_LEN: usize = 128;

/// An open cache directory, with a shared remote tier behind it when one is configured.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
    max_bytes: u64,
    remote: Option<Arc<dyn Tier>>,
}

/// A second tier behind the local directory (a shared remote cache, `cache::remote`): asked on
/// every local miss, offered every entry written. It never fails a run: what goes wrong is a
/// warning it keeps ([`Tier::take_warnings`]), and the run goes on as without it.
pub trait Tier: Send + Sync + std::fmt::Debug {
    /// The entries `names` will be read soon, first first: start downloading them.
    fn prefetch(&self, _names: &[String]) {}
    /// Download `name`'s entry to a temporary file in the local directory (the one the tier
    /// was opened over); `None` when the tier has none or cannot be reached.
    fn fetch(&self, name: &str) -> Option<tempfile::NamedTempFile>;
    /// Upload the complete local entry `path` as `name`, unless the tier has it (possibly
    /// later: [`Tier::flush`] waits).
    fn offer(&self, name: &str, path: &Path);
    /// Wait for the uploads offered so far; downloads asked ahead and not read are dropped.
    fn flush(&self) {}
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

/// An entry's file name (its name in a remote tier too).
fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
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

    /// The entries of `keys` will be read soon, first first: a remote tier starts downloading
    /// those missing locally.
    pub fn prefetch(&self, keys: &[String]) {
        let Some(tier) = &self.remote else { return };
        let names: Vec<String> = keys
            .iter()
            .filter_map(|k| self.entry_path(k).ok())
            .filter(|p| !p.is_file())
            .map(|p| file_name(&p))
            .collect();
        if !names.is_empty() {
            tier.prefetch(&names);
        }
    }

    /// Wait for the remote tier's uploads (none without one).
    pub fn flush(&self) {
        if let Some(tier) = &self.remote {
            tier.flush();
        }
    }

    /// The remote tier's warnings since the last call (none without one).
    pub fn take_warnings(&self) -> Vec<Diagnostic> {
        self.remote.as_ref().map(|r| r.take_warnings()).unwrap_or_default()
    }

    /// The size limit the directory is trimmed to after each write.
    pub fn max_bytes(&self) -> u64 {
        self.max_bytes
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
        let Some(tmp) = tier.fetch(&name) else { return Ok(CacheLookup::Miss) };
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
        let write_err = |source| CacheError::Write { path: path.clone(), source };
        let mut tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(&self.dir).map_err(write_err)?;
        entry::write(tmp.as_file_mut(), key, values, meta).map_err(|e| match e {
            entry::WriteError::Io(source) => CacheError::Write { path: path.clone(), source },
            entry::WriteError::MetadataTooLarge => {
                CacheError::BadTube { shape: values.shape().to_vec(), reason: "metadata too large".into() }
            }
        })?;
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

#[cfg(test)]
mod tests;
