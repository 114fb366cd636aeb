//! The object-store interface of a shared tube cache: named immutable objects with get,
//! put-if-absent, list and delete. A backend is a local directory ([`DirStore`]) or object
//! storage (`cache::remote`, S3, GCS, Azure, HTTP/WebDAV through the `object_store` crate);
//! every backend passes the same [`suite`].
//!
//! Objects are content-addressed entries (the tube cache's key is in the name), so they are
//! never changed once written: `put_if_absent` of a name that exists leaves the stored object
//! as it is, which is what makes two concurrent writers of one key safe. A damaged object is
//! deleted by its reader (the entry's checksum is checked after every download) and written
//! again by the next writer.

use std::fmt::Debug;
use std::io;
use std::path::{Path, PathBuf};

/// The environment variable naming the remote cache when `--cache` does not.
pub const URL_ENV: &str = "ISLC_CACHE_URL";

/// Whether `text` names a remote store rather than a local directory: a URL (`s3://`, `gs://`,
/// `az://`, `abfs://`, `https://`, `file://`, `memory://`, …).
pub fn is_url(text: &str) -> bool {
    text.split_once("://").is_some_and(|(scheme, _)| {
        !scheme.is_empty()
            && scheme.chars().all(|c| c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.')
    })
}

/// A failure of the store itself (unreachable, refused, timed out): the cache turns it into a
/// warning and goes on without the store.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct StoreError(pub String);

/// Why [`Store::get_into`] failed: the store, or the sink the object was streamed into.
#[derive(Debug, thiserror::Error)]
pub enum GetError {
    #[error("{0}")]
    Store(StoreError),
    #[error("{0}")]
    Sink(io::Error),
}

/// Named immutable objects.
pub trait Store: Send + Sync + Debug {
    /// The object's bytes; `None` when there is no object of that name.
    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError>;
    /// Stream the object into `sink` as it arrives; its size, or `None` when there is no object
    /// of that name. On an error `sink` holds part of the object. The default reads it whole.
    fn get_into(&self, name: &str, sink: &mut (dyn io::Write + Send)) -> Result<Option<u64>, GetError> {
        match self.get(name).map_err(GetError::Store)? {
            None => Ok(None),
            Some(b) => {
                sink.write_all(&b).map_err(GetError::Sink)?;
                Ok(Some(b.len() as u64))
            }
        }
    }
    /// Store `bytes` under `name` unless an object of that name exists: `true` when written,
    /// `false` when one was already there (it is left unchanged).
    fn put_if_absent(&self, name: &str, bytes: Vec<u8>) -> Result<bool, StoreError>;
    /// Every object's name and size, in name order.
    fn list(&self) -> Result<Vec<(String, u64)>, StoreError>;
    /// Delete the object (no error when there is none).
    fn delete(&self, name: &str) -> Result<(), StoreError>;
    /// Where the store is, for messages (`s3://bucket/prefix`, a directory).
    fn location(&self) -> String;
}

/// A store in a local (or network-mounted) directory: one file per object, written to a
/// temporary file and linked into place without replacing (`put_if_absent` is atomic).
#[derive(Debug, Clone)]
pub struct DirStore {
    dir: PathBuf,
}

impl DirStore {
    pub fn open(dir: impl Into<PathBuf>) -> Result<DirStore, StoreError> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir)
            .map_err(|e| StoreError(format!("cannot create `{}`: {e}", dir.display())))?;
        Ok(DirStore { dir })
    }

    fn path(&self, name: &str) -> Result<PathBuf, StoreError> {
        if name.is_empty() || name.starts_with('.') || name.contains(['/', '\\']) {
            return Err(StoreError(format!("invalid object name `{name}`")));
        }
        Ok(self.dir.join(name))
    }
}

fn io_err(path: &Path, what: &str, e: io::Error) -> StoreError {
    StoreError(format!("cannot {what} `{}`: {e}", path.display()))
}

impl Store for DirStore {
    fn get_into(&self, name: &str, sink: &mut (dyn io::Write + Send)) -> Result<Option<u64>, GetError> {
        let path = self.path(name).map_err(GetError::Store)?;
        let mut f = match std::fs::File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(GetError::Store(io_err(&path, "cannot read", e))),
        };
        // A read failure is the store's, a write failure the sink's.
        let mut buf = vec![0u8; 1 << 20];
        let mut n = 0u64;
        loop {
            let k = match io::Read::read(&mut f, &mut buf) {
                Ok(0) => return Ok(Some(n)),
                Ok(k) => k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(GetError::Store(io_err(&path, "cannot read", e))),
            };
            sink.write_all(&buf[..k]).map_err(GetError::Sink)?;
            n += k as u64;
        }
    }

    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
        let p = self.path(name)?;
        match std::fs::metadata(&p) {
            Ok(md) if md.is_file() => {}
            Ok(_) => return Err(StoreError(format!("`{}` is not a regular file", p.display()))),
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io_err(&p, "examine", e)),
        }
        match std::fs::read(&p) {
            Ok(b) => Ok(Some(b)),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_err(&p, "read", e)),
        }
    }

    fn put_if_absent(&self, name: &str, bytes: Vec<u8>) -> Result<bool, StoreError> {
        use std::io::Write;
        let p = self.path(name)?;
        if p.exists() {
            return Ok(false);
        }
        let mut tmp = tempfile::Builder::new()
            .prefix(".tmp-")
            .tempfile_in(&self.dir)
            .map_err(|e| io_err(&self.dir, "write in", e))?;
        tmp.write_all(&bytes)
            .and_then(|_| tmp.as_file().sync_all())
            .map_err(|e| io_err(tmp.path(), "write", e))?;
        match tmp.persist_noclobber(&p) {
            Ok(_) => Ok(true),
            Err(e) if e.error.kind() == io::ErrorKind::AlreadyExists => Ok(false),
            Err(e) => Err(io_err(&p, "write", e.error)),
        }
    }

    fn list(&self) -> Result<Vec<(String, u64)>, StoreError> {
        let rd = std::fs::read_dir(&self.dir).map_err(|e| io_err(&self.dir, "list", e))?;
        let mut out: Vec<(String, u64)> = rd
            .filter_map(Result::ok)
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let md = e.metadata().ok()?;
                (md.is_file() && !name.starts_with('.')).then_some((name, md.len()))
            })
            .collect();
        out.sort();
        Ok(out)
    }

    fn delete(&self, name: &str) -> Result<(), StoreError> {
        let p = self.path(name)?;
        match std::fs::remove_file(&p) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io_err(&p, "delete", e)),
        }
    }

    fn location(&self) -> String {
        self.dir.display().to_string()
    }
}

/// The store test-suite every backend passes, on an empty store: objects round-trip (also
/// streamed), a second `put_if_absent` keeps the first object, list and delete see what was
/// written, concurrent writers of one name leave exactly one complete object. `Err` says which
/// check failed; the store is left empty when every check passed.
pub fn suite(store: &dyn Store) -> Result<(), String> {
    macro_rules! check {
        ($cond:expr, $($what:tt)+) => {
            if !$cond {
                return Err(format!($($what)+));
            }
        };
    }
    let op = |what: &str, e: StoreError| format!("{what} failed: {e}");
    check!(store.list().map_err(|e| op("list", e))?.is_empty(), "the store is not empty");
    check!(
        store.get("a.zst").map_err(|e| op("get of a missing object", e))?.is_none(),
        "a missing object was found"
    );
    check!(
        store.put_if_absent("a.zst", b"first".to_vec()).map_err(|e| op("put", e))?,
        "the first put wrote nothing"
    );
    check!(
        !store.put_if_absent("a.zst", b"second".to_vec()).map_err(|e| op("second put", e))?,
        "a second put-if-absent of one name wrote (the store has no conditional writes)"
    );
    check!(
        store.get("a.zst").map_err(|e| op("get", e))?.as_deref() == Some(&b"first"[..]),
        "put-if-absent did not keep the first object"
    );
    let big: Vec<u8> = (0..3_000_000u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect();
    check!(
        store.put_if_absent("b.zst", big.clone()).map_err(|e| op("put of 3 MB", e))?,
        "the 3 MB put wrote nothing"
    );
    check!(
        store.get("b.zst").map_err(|e| op("get of 3 MB", e))?.as_deref() == Some(&big[..]),
        "3 MB did not round-trip"
    );
    let mut streamed = Vec::new();
    let n = store.get_into("b.zst", &mut streamed).map_err(|e| format!("streamed get failed: {e}"))?;
    check!(n == Some(big.len() as u64) && streamed == big, "3 MB did not round-trip streamed");
    let mut none = Vec::new();
    check!(
        store
            .get_into("none.zst", &mut none)
            .map_err(|e| format!("streamed get of a missing object failed: {e}"))?
            .is_none(),
        "a missing object was streamed"
    );
    let listed = store.list().map_err(|e| op("list", e))?;
    check!(
        listed == vec![("a.zst".to_string(), 5), ("b.zst".to_string(), big.len() as u64)],
        "list gave {listed:?}"
    );
    store.delete("a.zst").map_err(|e| op("delete", e))?;
    store.delete("a.zst").map_err(|e| op("delete of a missing object", e))?;
    check!(
        store.get("a.zst").map_err(|e| op("get after delete", e))?.is_none(),
        "a deleted object was found"
    );
    check!(store.list().map_err(|e| op("list", e))?.len() == 1, "list after delete");
    // Concurrent writers of one name: each either writes or finds it written; one object,
    // one writer's complete bytes.
    let written: Vec<Result<bool, StoreError>> = std::thread::scope(|s| {
        let hs: Vec<_> =
            (0..4u8).map(|i| s.spawn(move || store.put_if_absent("c.zst", vec![i; 100_000]))).collect();
        hs.into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(StoreError("a writer panicked".into()))))
            .collect()
    });
    let mut wrote = 0;
    for w in written {
        wrote += usize::from(w.map_err(|e| op("concurrent put", e))?);
    }
    check!(wrote >= 1, "no concurrent writer wrote");
    let c = store.get("c.zst").map_err(|e| op("get", e))?;
    check!(
        c.as_ref().is_some_and(|c| c.len() == 100_000 && c.iter().all(|&b| b == c[0])),
        "concurrent writers left no object or a mix of their bytes"
    );
    for (name, _) in store.list().map_err(|e| op("list", e))? {
        store.delete(&name).map_err(|e| op("clean-up delete", e))?;
    }
    check!(
        store.list().map_err(|e| op("list", e))?.is_empty(),
        "the store is not empty after deleting everything"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_store_passes_the_suite_and_refuses_paths_as_names() {
        let tmp = tempfile::tempdir().unwrap();
        let s = DirStore::open(tmp.path().join("store")).unwrap();
        suite(&s).unwrap();
        for bad in ["", "../x", "a/b", ".hidden"] {
            assert!(s.get(bad).is_err(), "{bad}");
        }
    }
}
