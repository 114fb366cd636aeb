//! A shared remote tube cache: object storage (S3, GCS, Azure Blob, HTTP/WebDAV, or a
//! `file://` directory, through the `object_store` crate) behind the local cache directory.
//!
//! - [`ObjectStoreBackend`] is a [`Store`] over `object_store`; credentials come from each
//!   provider's standard environment (`AWS_*`, `GOOGLE_*`, `AZURE_*`), never from a `.isl` file.
//!   Requests time out (5 s to connect, 120 s a request) and are retried twice, so a remote
//!   that is gone costs seconds, not minutes.
//! - [`RemoteTier`] is the cache's [`Tier`]: an entry is stored as one zstd frame (with its
//!   content checksum) of the local entry file, under the entry's file name plus `.zst`. A
//!   download is decompressed into the local directory and read there, so the entry's own
//!   BLAKE3 checksum is checked as for any local entry; a damaged object is deleted (W0508)
//!   and the tube recomputed and uploaded again. An unreachable or refusing remote is W0507
//!   once: the run goes on locally, and entries it could not upload are remembered in the
//!   local directory (`.pending-upload/`) and uploaded by the next run that reaches it.

use super::cache::Tier;
use super::store::{Store, StoreError};
use crate::diagnostic::{Code, Diagnostic};
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, ObjectStoreScheme, PutMode, PutOptions, PutPayload};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

pub use super::store::{URL_ENV, is_url};

/// A [`Store`] in object storage.
pub struct ObjectStoreBackend {
    store: Arc<dyn ObjectStore>,
    prefix: ObjectPath,
    url: String,
    rt: tokio::runtime::Runtime,
}

impl std::fmt::Debug for ObjectStoreBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectStoreBackend").field("url", &self.url).finish()
    }
}

fn err(e: impl std::fmt::Display) -> StoreError {
    StoreError(e.to_string())
}

impl ObjectStoreBackend {
    /// The store a URL names, configured from the provider's environment.
    pub fn from_url(url: &str) -> Result<ObjectStoreBackend, StoreError> {
        use object_store::{BackoffConfig, ClientOptions, RetryConfig};
        let parsed = url::Url::parse(url).map_err(|e| StoreError(format!("`{url}` is not a URL: {e}")))?;
        let (scheme, path) =
            ObjectStoreScheme::parse(&parsed).map_err(|e| StoreError(format!("`{url}`: {e}")))?;
        let retry = RetryConfig {
            backoff: BackoffConfig::default(),
            max_retries: 2,
            retry_timeout: Duration::from_secs(20),
        };
        let client = || {
            ClientOptions::new()
                .with_connect_timeout(Duration::from_secs(5))
                .with_timeout(Duration::from_secs(120))
                .with_allow_http(std::env::var("AWS_ALLOW_HTTP").is_ok_and(|v| v == "true"))
        };
        let store: Arc<dyn ObjectStore> = match scheme {
            ObjectStoreScheme::AmazonS3 => Arc::new(
                object_store::aws::AmazonS3Builder::from_env()
                    .with_url(url)
                    .with_retry(retry)
                    .with_client_options(client())
                    .build()
                    .map_err(err)?,
            ),
            ObjectStoreScheme::GoogleCloudStorage => Arc::new(
                object_store::gcp::GoogleCloudStorageBuilder::from_env()
                    .with_url(url)
                    .with_retry(retry)
                    .with_client_options(client())
                    .build()
                    .map_err(err)?,
            ),
            ObjectStoreScheme::MicrosoftAzure => Arc::new(
                object_store::azure::MicrosoftAzureBuilder::from_env()
                    .with_url(url)
                    .with_retry(retry)
                    .with_client_options(client())
                    .build()
                    .map_err(err)?,
            ),
            ObjectStoreScheme::Http => Arc::new(
                object_store::http::HttpBuilder::new()
                    .with_url(&parsed[..url::Position::BeforePath])
                    .with_retry(retry)
                    .with_client_options(client())
                    .build()
                    .map_err(err)?,
            ),
            ObjectStoreScheme::Local => {
                let dir =
                    parsed.to_file_path().map_err(|_| StoreError(format!("`{url}` is not a local path")))?;
                std::fs::create_dir_all(&dir)
                    .map_err(|e| StoreError(format!("cannot create `{}`: {e}", dir.display())))?;
                let fs = object_store::local::LocalFileSystem::new_with_prefix(&dir).map_err(err)?;
                let rt = runtime()?;
                return Ok(ObjectStoreBackend {
                    store: Arc::new(fs),
                    prefix: ObjectPath::default(),
                    url: url.into(),
                    rt,
                });
            }
            ObjectStoreScheme::Memory => Arc::new(object_store::memory::InMemory::new()),
            other => return Err(StoreError(format!("`{url}`: {other:?} stores are not supported"))),
        };
        Ok(ObjectStoreBackend {
            store,
            prefix: ObjectPath::from(path.as_ref()),
            url: url.into(),
            rt: runtime()?,
        })
    }

    fn path(&self, name: &str) -> ObjectPath {
        self.prefix.clone().join(name)
    }

    /// Run `f` to completion on this backend's runtime, also from a thread that is itself in a
    /// Tokio runtime (the manager's), where blocking on another runtime is not allowed.
    fn block_on<T: Send>(&self, f: impl std::future::Future<Output = T> + Send) -> T {
        if tokio::runtime::Handle::try_current().is_ok() {
            std::thread::scope(|s| {
                s.spawn(|| self.rt.block_on(f)).join().expect("invariant: the request does not panic")
            })
        } else {
            self.rt.block_on(f)
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, StoreError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("islc-remote-cache")
        .enable_all()
        .build()
        .map_err(|e| StoreError(format!("cannot start the remote cache's I/O threads: {e}")))
}

impl Store for ObjectStoreBackend {
    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
        let path = self.path(name);
        self.block_on(async {
            match self.store.get(&path).await {
                Ok(r) => r.bytes().await.map(|b| Some(b.to_vec())).map_err(err),
                Err(object_store::Error::NotFound { .. }) => Ok(None),
                Err(e) => Err(err(e)),
            }
        })
    }

    fn put_if_absent(&self, name: &str, bytes: Vec<u8>) -> Result<bool, StoreError> {
        let path = self.path(name);
        // A payload is shared buffers: cloning it copies no bytes.
        let payload = PutPayload::from(bytes);
        self.block_on(async {
            let opts = PutOptions { mode: PutMode::Create, ..Default::default() };
            match self.store.put_opts(&path, payload.clone(), opts).await {
                Ok(_) => Ok(true),
                Err(object_store::Error::AlreadyExists { .. }) => Ok(false),
                // A store without conditional writes (HTTP/WebDAV): look first. Two writers may
                // then both write; both write the same content-addressed entry.
                Err(object_store::Error::NotImplemented { .. }) => match self.store.head(&path).await {
                    Ok(_) => Ok(false),
                    Err(object_store::Error::NotFound { .. }) => {
                        self.store.put(&path, payload).await.map(|_| true).map_err(err)
                    }
                    Err(e) => Err(err(e)),
                },
                Err(e) => Err(err(e)),
            }
        })
    }

    fn list(&self) -> Result<Vec<(String, u64)>, StoreError> {
        let prefix = (!self.prefix.as_ref().is_empty()).then_some(&self.prefix);
        let listed = self.block_on(self.store.list_with_delimiter(prefix)).map_err(err)?;
        let mut out: Vec<(String, u64)> = listed
            .objects
            .into_iter()
            .filter_map(|o| o.location.filename().map(|f| (f.to_string(), o.size)))
            .collect();
        out.sort();
        Ok(out)
    }

    fn delete(&self, name: &str) -> Result<(), StoreError> {
        let path = self.path(name);
        self.block_on(async {
            match self.store.delete(&path).await {
                Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
                Err(e) => Err(err(e)),
            }
        })
    }

    fn location(&self) -> String {
        self.url.clone()
    }
}

/// What a [`RemoteTier`] did in a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Transfers {
    pub hits: u64,
    pub misses: u64,
    pub downloaded: u64,
    pub uploads: u64,
    pub uploaded: u64,
    /// Entries another writer had already put.
    pub already: u64,
    /// Bytes of the local entries uploaded (before compression).
    pub raw_uploaded: u64,
}

/// The remote tier of a [`super::cache::Cache`] (see the module docs).
#[derive(Debug)]
pub struct RemoteTier {
    store: Box<dyn Store>,
    level: i32,
    pending: PathBuf,
    off: AtomicBool,
    transfers: Mutex<Transfers>,
    warnings: Mutex<Vec<Diagnostic>>,
}

/// The object name of an entry file.
fn object_name(entry: &str) -> String {
    format!("{entry}.zst")
}

impl RemoteTier {
    /// The tier over `store` for the local directory `local` (where uploads that failed are
    /// remembered). Entries a previous run could not upload are uploaded now.
    pub fn new(store: Box<dyn Store>, local: &Path) -> RemoteTier {
        let tier = RemoteTier {
            store,
            level: 3,
            pending: local.join(".pending-upload"),
            off: AtomicBool::new(false),
            transfers: Mutex::new(Transfers::default()),
            warnings: Mutex::new(Vec::new()),
        };
        tier.upload_pending(local);
        tier
    }

    /// What was transferred so far.
    pub fn transfers(&self) -> Transfers {
        *self.transfers.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn count(&self, f: impl FnOnce(&mut Transfers)) {
        f(&mut self.transfers.lock().unwrap_or_else(|p| p.into_inner()));
    }

    fn warn(&self, d: Diagnostic) {
        self.warnings.lock().unwrap_or_else(|p| p.into_inner()).push(d);
    }

    /// The first failure of a run turns the tier off for the rest of it (one warning, no
    /// more waiting on timeouts).
    fn unavailable(&self, what: &str, e: &StoreError) {
        if !self.off.swap(true, Ordering::SeqCst) {
            self.warn(
                Diagnostic::warning(Code::W0507, "remote tube cache unavailable; continuing with the local cache")
                    .with_note(format!("{what} `{}`: {e}", self.store.location()))
                    .with_note("tubes missing locally are computed; entries written now are uploaded by a later run that reaches it")
                    .with_help("check the URL, the network and the credentials in the provider's environment (AWS_*, GOOGLE_*, AZURE_*)"),
            );
        }
    }

    fn remember(&self, entry: &str) {
        if std::fs::create_dir_all(&self.pending).is_ok() {
            let _ = std::fs::write(self.pending.join(entry), b"");
        }
    }

    fn upload_pending(&self, local: &Path) {
        let Ok(rd) = std::fs::read_dir(&self.pending) else { return };
        for e in rd.filter_map(Result::ok) {
            let entry = e.file_name().to_string_lossy().into_owned();
            let path = local.join(&entry);
            if !path.is_file() {
                let _ = std::fs::remove_file(e.path());
                continue;
            }
            if self.upload(&entry, &path) {
                let _ = std::fs::remove_file(e.path());
            } else {
                return;
            }
        }
    }

    /// Upload one local entry; `false` when the remote failed.
    fn upload(&self, entry: &str, path: &Path) -> bool {
        if self.off.load(Ordering::SeqCst) {
            return false;
        }
        let compressed = match std::fs::File::open(path).and_then(|f| {
            let raw = f.metadata()?.len();
            let mut enc = zstd::stream::Encoder::new(Vec::new(), self.level)?;
            enc.include_checksum(true)?;
            enc.multithread(std::thread::available_parallelism().map_or(1, |n| n.get()) as u32)?;
            std::io::copy(&mut std::io::BufReader::new(f), &mut enc)?;
            Ok((raw, enc.finish()?))
        }) {
            Ok(c) => c,
            // The local entry went away (evicted): nothing to upload.
            Err(_) => return true,
        };
        let (raw, bytes) = compressed;
        let n = bytes.len() as u64;
        match self.store.put_if_absent(&object_name(entry), bytes) {
            Ok(true) => {
                self.count(|t| {
                    t.uploads += 1;
                    t.uploaded += n;
                    t.raw_uploaded += raw;
                });
                true
            }
            Ok(false) => {
                self.count(|t| t.already += 1);
                true
            }
            Err(e) => {
                self.unavailable("cannot upload to", &e);
                false
            }
        }
    }
}

impl Tier for RemoteTier {
    fn fetch(&self, name: &str, dir: &Path) -> Option<tempfile::NamedTempFile> {
        if self.off.load(Ordering::SeqCst) {
            return None;
        }
        let bytes = match self.store.get(&object_name(name)) {
            Ok(Some(b)) => b,
            Ok(None) => {
                self.count(|t| t.misses += 1);
                return None;
            }
            Err(e) => {
                self.unavailable("cannot read from", &e);
                return None;
            }
        };
        self.count(|t| {
            t.hits += 1;
            t.downloaded += bytes.len() as u64;
        });
        let mut tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(dir).ok()?;
        // No fsync: a downloaded entry is checked on every read (its checksum), so one that a
        // crash left incomplete on disk is a corrupt entry, recomputed, never a wrong tube.
        let decoded = {
            use std::io::Write;
            let mut w = std::io::BufWriter::with_capacity(8 << 20, tmp.as_file_mut());
            zstd::stream::copy_decode(&bytes[..], &mut w).and_then(|_| w.flush())
        };
        if let Err(e) = decoded {
            self.damaged(name, &format!("not a complete zstd frame: {e}"));
            return None;
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        Some(tmp)
    }

    fn offer(&self, name: &str, path: &Path) {
        if !self.upload(name, path) {
            self.remember(name);
        }
    }

    fn damaged(&self, name: &str, reason: &str) {
        let deleted = self.store.delete(&object_name(name));
        self.warn(
            Diagnostic::warning(Code::W0508, "damaged remote cache entry ignored")
                .with_note(format!("`{}` in `{}`: {reason}", object_name(name), self.store.location()))
                .with_note(match deleted {
                    Ok(()) => "it was deleted; the tube is recomputed and uploaded again".to_string(),
                    Err(e) => format!("it could not be deleted ({e}); the tube is recomputed"),
                }),
        );
    }

    fn take_warnings(&self) -> Vec<Diagnostic> {
        std::mem::take(&mut *self.warnings.lock().unwrap_or_else(|p| p.into_inner()))
    }

    fn info(&self) -> crate::results::RemoteInfo {
        let t = self.transfers();
        crate::results::RemoteInfo {
            url: self.store.location(),
            hits: t.hits,
            downloaded_bytes: t.downloaded,
            misses: t.misses,
            uploads: t.uploads,
            uploaded_bytes: t.uploaded,
            uploaded_raw_bytes: t.raw_uploaded,
            already_there: t.already,
            unavailable: self.off.load(Ordering::SeqCst),
        }
    }
}

/// The tier for `url` over the local directory `local`: `Err` is W0507 (the run goes on with
/// the local cache only).
pub fn open(url: &str, local: &Path) -> Result<Arc<RemoteTier>, Box<Diagnostic>> {
    match ObjectStoreBackend::from_url(url) {
        Ok(b) => Ok(Arc::new(RemoteTier::new(Box::new(b), local))),
        Err(e) => Err(Box::new(
            Diagnostic::warning(Code::W0507, "remote tube cache unavailable; continuing with the local cache")
                .with_note(format!("`{url}`: {e}"))
                .with_help("give a URL such as s3://bucket/prefix, gs://bucket/prefix, az://container/prefix or file:///path"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_store_backends_pass_the_store_suite() {
        let mem = ObjectStoreBackend::from_url("memory:///").unwrap();
        super::super::store::suite(&mem);
        let tmp = tempfile::tempdir().unwrap();
        let url = url::Url::from_directory_path(tmp.path().join("bucket")).unwrap().to_string();
        let fs = ObjectStoreBackend::from_url(&url).unwrap();
        super::super::store::suite(&fs);
    }

    /// Two tiers over one store (two machines sharing a bucket).
    #[derive(Debug)]
    struct Shared(Arc<ObjectStoreBackend>);

    impl Store for Shared {
        fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
            self.0.get(name)
        }
        fn put_if_absent(&self, name: &str, bytes: Vec<u8>) -> Result<bool, StoreError> {
            self.0.put_if_absent(name, bytes)
        }
        fn list(&self) -> Result<Vec<(String, u64)>, StoreError> {
            self.0.list()
        }
        fn delete(&self, name: &str) -> Result<(), StoreError> {
            self.0.delete(name)
        }
        fn location(&self) -> String {
            self.0.location()
        }
    }

    #[test]
    fn a_download_whose_entry_fails_its_checksum_is_deleted_recomputed_and_uploaded_again() {
        use crate::verify::cache::{Cache, CacheLookup};
        let bucket = Arc::new(ObjectStoreBackend::from_url("memory:///").unwrap());
        let tmp = tempfile::tempdir().unwrap();
        let machine = |n: &str| {
            let dir = tmp.path().join(n);
            let c = Cache::open(&dir).unwrap();
            let tier = Arc::new(RemoteTier::new(Box::new(Shared(bucket.clone())), &dir));
            (c.with_remote(tier.clone()), tier)
        };
        let tube = ndarray::Array::from_shape_fn(ndarray::IxDyn(&[3, 40, 50]), |ix| {
            (ix[0] * 7 + ix[1] + 3 * ix[2]) as f32 * 0.01 - 1.0
        });
        let (one, t1) = machine("one");
        one.put("ab12", &tube.view(), &serde_json::json!({"who": "one"})).unwrap();
        let objects = bucket.list().unwrap();
        assert_eq!(objects.len(), 1);
        assert_eq!(t1.transfers().uploads, 1);
        assert!(t1.transfers().raw_uploaded > t1.transfers().uploaded, "compressed");

        // A valid zstd frame of an entry with one payload byte changed: only BLAKE3 can tell.
        let entry = one.entry_path("ab12").unwrap();
        let mut bytes = std::fs::read(&entry).unwrap();
        let at = bytes.len() - 100;
        bytes[at] ^= 1;
        let name = objects[0].0.clone();
        bucket.delete(&name).unwrap();
        assert!(bucket.put_if_absent(&name, zstd::encode_all(&bytes[..], 3).unwrap()).unwrap());

        let (two, _) = machine("two");
        assert_eq!(two.get("ab12").unwrap(), CacheLookup::Miss, "a damaged entry is never a tube");
        let w = two.take_warnings();
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].code, Code::W0508);
        assert!(bucket.list().unwrap().is_empty(), "the damaged object is deleted");
        assert!(!two.entry_path("ab12").unwrap().exists(), "and not kept locally");
        two.put("ab12", &tube.view(), &serde_json::json!({"who": "two"})).unwrap();

        let (three, t3) = machine("three");
        match three.get("ab12").unwrap() {
            CacheLookup::Hit(t) => assert_eq!(t.values, tube),
            other => panic!("expected a hit, got {other:?}"),
        }
        assert_eq!(t3.transfers().hits, 1);
        assert!(three.take_warnings().is_empty());
    }

    #[test]
    fn urls_and_paths_are_told_apart() {
        for u in ["s3://b/p", "gs://b", "az://c/p", "file:///tmp/x", "https://h/p", "memory://"] {
            assert!(is_url(u), "{u}");
        }
        for p in ["/tmp/cache", "cache", "C:/x", "./a://b"] {
            assert!(!is_url(p), "{p}");
        }
        assert!(ObjectStoreBackend::from_url("ftp://x/y").is_err());
    }
}
