//! The local cache directory's housekeeping: its size limit and least-recently-used eviction,
//! leftovers of killed writers, and what `islc cache list` and `clear` read and delete.

use std::fs::{self, File};
use std::io::{self, BufReader};
use std::path::Path;

use blake3::Hasher;
use serde::Serialize;

use super::entry::{EntryError, FORMAT_VERSION, read_header, size_problem};
use super::{Cache, CacheError, check_key};

/// Age in seconds after which a `.tmp-*` file is a leftover of a killed writer.
pub const STALE_TMP_SECS: u64 = 15 * 60;
/// Default size limit of a cache directory (10 GiB).
pub const DEFAULT_MAX_BYTES: u64 = 10 << 30;
/// Environment variable with the size limit (`512M`, `20G`, bytes).
pub const MAX_ENV: &str = "ISLC_CACHE_MAX";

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

/// Remove whatever sits at `path` (a file, a link, a FIFO, a directory tree).
pub(super) fn remove_any(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(md) if md.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

pub(super) fn age_secs(md: &fs::Metadata) -> Option<u64> {
    md.modified().ok().and_then(|t| t.elapsed().ok()).map(|d| d.as_secs())
}

impl Cache {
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
pub(super) fn parse_entry_name(name: &str) -> Option<(&str, u32)> {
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
