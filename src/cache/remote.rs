//! Object storage as a [`Store`]: S3, GCS, Azure Blob, HTTP/WebDAV, or a `file://` directory,
//! through the `object_store` crate ([`ObjectStoreBackend`]), and [`open`], the remote tier
//! (`super::tier`) over one of them.
//!
//! Credentials come from each provider's standard environment (`AWS_*`, `GOOGLE_*`, `AZURE_*`,
//! the Azure emulator with `AZURE_STORAGE_USE_EMULATOR=true`), never from a `.isl` file.
//! Requests time out (5 s to connect, 30 s without a byte, 30 minutes in all, each unless the
//! provider's environment sets it: `AWS_TIMEOUT`, `AZURE_READ_TIMEOUT`, ...) and are retried
//! twice, so a remote that is gone or stalls costs seconds, not minutes, and a large entry on a
//! slow link is not cut. Downloads are streamed ([`Store::get_into`]); an upload
//! is one request (`PutMode::Create`, the provider's conditional write).

use super::store::{GetError, Store, StoreError};
use super::tier::RemoteTier;
use crate::diagnostic::{Code, Diagnostic};
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, ObjectStoreScheme, PutMode, PutOptions, PutPayload};
use std::path::Path;
use std::sync::Arc;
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

/// islc's timeouts, each with the variable (after the provider's prefix: `AWS_TIMEOUT`, ...)
/// that overrides it: 5 s to connect, 30 s without a byte read (a stalled transfer), 30 minutes a
/// request (object_store's default of 30 s a request would cut a large entry's download on a
/// slow link).
const TIMEOUTS: [(object_store::ClientConfigKey, &str, &str); 3] = [
    (object_store::ClientConfigKey::ConnectTimeout, "CONNECT_TIMEOUT", "5s"),
    (object_store::ClientConfigKey::ReadTimeout, "READ_TIMEOUT", "30s"),
    (object_store::ClientConfigKey::Timeout, "TIMEOUT", "30m"),
];

/// [`TIMEOUTS`] on a provider's builder, each unless `$is_set(variable)` (the provider's
/// environment sets it); every other client option the environment sets (a proxy, plain HTTP on
/// loopback) is kept. `$client` is the provider's config key for client options
/// (`AmazonS3ConfigKey::Client`, ...).
macro_rules! with_default_timeouts {
    ($builder:expr, $client:path, $is_set:expr) => {{
        let mut b = $builder;
        for (key, var, value) in TIMEOUTS {
            if !$is_set(var) {
                b = b.with_config($client(key), value);
            }
        }
        b
    }};
}

/// Whether the environment variable `<provider>_<var>` is set.
fn env_set(provider: &'static str) -> impl Fn(&str) -> bool {
    move |var| std::env::var_os(format!("{provider}_{var}")).is_some()
}

impl ObjectStoreBackend {
    /// The store a URL names, configured from the provider's environment.
    pub fn from_url(url: &str) -> Result<ObjectStoreBackend, StoreError> {
        use object_store::{BackoffConfig, ClientOptions, RetryConfig, aws, azure, gcp};
        let parsed = url::Url::parse(url).map_err(|e| StoreError(format!("`{url}` is not a URL: {e}")))?;
        let (scheme, path) =
            ObjectStoreScheme::parse(&parsed).map_err(|e| StoreError(format!("`{url}`: {e}")))?;
        let retry = RetryConfig {
            backoff: BackoffConfig::default(),
            max_retries: 2,
            retry_timeout: Duration::from_secs(20),
        };
        // A provider's builder from its environment, with islc's timeouts, retries and URL.
        macro_rules! cloud {
            ($builder:ty, $client:path, $env:literal) => {{
                Arc::new(
                    with_default_timeouts!(<$builder>::from_env(), $client, env_set($env))
                        .with_url(url)
                        .with_retry(retry)
                        .build()
                        .map_err(err)?,
                )
            }};
        }
        let store: Arc<dyn ObjectStore> = match scheme {
            ObjectStoreScheme::AmazonS3 => {
                cloud!(aws::AmazonS3Builder, aws::AmazonS3ConfigKey::Client, "AWS")
            }
            ObjectStoreScheme::GoogleCloudStorage => {
                cloud!(gcp::GoogleCloudStorageBuilder, gcp::GoogleConfigKey::Client, "GOOGLE")
            }
            ObjectStoreScheme::MicrosoftAzure => {
                cloud!(azure::MicrosoftAzureBuilder, azure::AzureConfigKey::Client, "AZURE")
            }
            ObjectStoreScheme::Http => Arc::new(
                object_store::http::HttpBuilder::new()
                    .with_url(&parsed[..url::Position::BeforePath])
                    .with_retry(retry)
                    .with_client_options(
                        TIMEOUTS
                            .iter()
                            .fold(ClientOptions::new(), |o, &(key, _, value)| o.with_config(key, value))
                            .with_allow_http(parsed.scheme() == "http"),
                    )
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

    fn get_into(&self, name: &str, sink: &mut (dyn std::io::Write + Send)) -> Result<Option<u64>, GetError> {
        use futures_util::StreamExt;
        let path = self.path(name);
        // The body is consumed on the calling thread as it arrives (the runtime's threads
        // do the I/O): a download is written, decompressed, while the rest is on the way.
        self.block_on(async {
            let got = match self.store.get(&path).await {
                Ok(r) => r,
                Err(object_store::Error::NotFound { .. }) => return Ok(None),
                Err(e) => return Err(GetError::Store(err(e))),
            };
            let mut stream = got.into_stream();
            let mut n = 0u64;
            while let Some(chunk) = stream.next().await {
                let chunk = chunk.map_err(|e| GetError::Store(err(e)))?;
                sink.write_all(&chunk).map_err(GetError::Sink)?;
                n += chunk.len() as u64;
            }
            Ok(Some(n))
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
        crate::cache::store::suite(&mem).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let url = url::Url::from_directory_path(tmp.path().join("bucket")).unwrap().to_string();
        let fs = ObjectStoreBackend::from_url(&url).unwrap();
        crate::cache::store::suite(&fs).unwrap();
    }

    #[test]
    fn the_environment_s_timeouts_win_over_islc_s_and_its_other_options_are_kept() {
        use object_store::ClientConfigKey::{AllowHttp, ConnectTimeout, ReadTimeout, Timeout};
        use object_store::aws::{AmazonS3Builder, AmazonS3ConfigKey::Client};
        let none = |_: &str| false;
        let b = with_default_timeouts!(AmazonS3Builder::new(), Client, none);
        assert_eq!(b.get_config_value(&Client(Timeout)).as_deref(), Some("30m"));
        assert_eq!(b.get_config_value(&Client(ReadTimeout)).as_deref(), Some("30s"));
        assert_eq!(b.get_config_value(&Client(ConnectTimeout)).as_deref(), Some("5s"));
        // The values parse (the client is built).
        assert!(b.with_bucket_name("b").with_region("us-east-1").build().is_ok());
        // `AWS_TIMEOUT=7s` and `AWS_ALLOW_HTTP=true` in the environment (what `from_env` reads).
        let given =
            AmazonS3Builder::new().with_config(Client(Timeout), "7s").with_config(Client(AllowHttp), "true");
        let b = with_default_timeouts!(given, Client, |v: &str| v == "TIMEOUT");
        assert_eq!(b.get_config_value(&Client(Timeout)).as_deref(), Some("7s"));
        assert_eq!(b.get_config_value(&Client(ConnectTimeout)).as_deref(), Some("5s"));
        assert_eq!(b.get_config_value(&Client(AllowHttp)).as_deref(), Some("true"));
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
