//! The object-store interface of a shared tube cache: named immutable objects with get,
//! put-if-absent, list and delete. A backend is a local directory ([`DirStore`]) or object
//! storage (`verify::remote`, S3, GCS, Azure, HTTP/WebDAV through the `object_store` crate);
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

/// Named immutable objects.
pub trait Store: Send + Sync + Debug {
    /// The object's bytes; `None` when there is no object of that name.
    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError>;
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

/// The store test-suite every backend passes (an empty store in): objects round-trip, a second
/// `put_if_absent` keeps the first object, list and delete see what was written, concurrent
/// writers of one name leave exactly one complete object.
pub fn suite(store: &dyn Store) {
    assert_eq!(store.get("a.zst").expect("get of a missing object"), None);
    assert!(store.put_if_absent("a.zst", b"first".to_vec()).expect("put"));
    assert!(!store.put_if_absent("a.zst", b"second".to_vec()).expect("second put"), "the object existed");
    assert_eq!(
        store.get("a.zst").expect("get").as_deref(),
        Some(&b"first"[..]),
        "put-if-absent keeps the first"
    );
    let big: Vec<u8> = (0..3_000_000u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect();
    assert!(store.put_if_absent("b.zst", big.clone()).expect("put big"));
    assert_eq!(store.get("b.zst").expect("get big").as_deref(), Some(&big[..]));
    assert_eq!(
        store.list().expect("list"),
        vec![("a.zst".to_string(), 5), ("b.zst".to_string(), big.len() as u64)]
    );
    store.delete("a.zst").expect("delete");
    store.delete("a.zst").expect("delete of a missing object");
    assert_eq!(store.get("a.zst").expect("get after delete"), None);
    assert_eq!(store.list().expect("list").len(), 1);
    // Concurrent writers of one name: each either writes or finds it written; one object,
    // one writer's complete bytes.
    let written: Vec<bool> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..4u8)
            .map(|i| s.spawn(move || store.put_if_absent("c.zst", vec![i; 100_000]).expect("concurrent put")))
            .collect();
        hs.into_iter().map(|h| h.join().expect("writer")).collect()
    });
    assert!(written.iter().filter(|&&w| w).count() >= 1);
    let c = store.get("c.zst").expect("get").expect("one object");
    assert_eq!(c.len(), 100_000);
    assert!(c.iter().all(|&b| b == c[0]), "one writer's bytes, not a mix");
    for (name, _) in store.list().expect("list") {
        store.delete(&name).expect("clean up");
    }
    assert!(store.list().expect("list").is_empty());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_store_passes_the_suite_and_refuses_paths_as_names() {
        let tmp = tempfile::tempdir().unwrap();
        let s = DirStore::open(tmp.path().join("store")).unwrap();
        suite(&s);
        for bad in ["", "../x", "a/b", ".hidden"] {
            assert!(s.get(bad).is_err(), "{bad}");
        }
    }
}
