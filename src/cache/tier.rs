//! The remote tier of the cache: a shared [`Store`] behind the local directory.
//!
//! - **Format.** An entry is stored as one zstd frame (with its content checksum) of the local
//!   entry file, under the entry's file name plus `.zst`.
//! - **Reading.** A download is streamed: decompressed into a temporary file of the local
//!   directory as its bytes arrive, then renamed into place and read there like any local
//!   entry, so its BLAKE3 checksum is checked as for every local read. A damaged object (not a
//!   complete zstd frame, or an entry that fails its checks) is deleted from the store (W0508)
//!   and the tube recomputed and uploaded again.
//! - **Prefetching.** A run names the entries it will read before it reads the first
//!   ([`Tier::prefetch`]: every key of the plan is known from its content before any solve).
//!   [`PREFETCHERS`] threads download them in that order while the run works; a read of an
//!   entry that is on its way waits for it, one still queued is downloaded at once by the
//!   reader. So the transfer of vehicle 2's tubes overlaps the work on vehicle 1's.
//! - **Writing.** An entry written locally is uploaded by a background thread
//!   ([`Tier::offer`] returns at once): compressed and put if absent. Its name is first
//!   remembered in the local directory (`.pending-upload/`) and forgotten once the store has
//!   it, so an upload that a killed process or an unreachable remote left undone is sent by
//!   the next run that reaches the store. [`Tier::flush`] waits for the uploads (a `verify`
//!   run calls it before its report).
//! - **Failure.** An unreachable or refusing store is W0507 once: the tier turns itself off
//!   for the rest of the run, which goes on locally.

use super::Tier;
use super::store::{GetError, Store};
use crate::diagnostic::{Code, Diagnostic};
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Downloads running ahead of the reader at once. Two keep a 2-core machine's decompression
/// and the network busy while the run reads what came first.
pub const PREFETCHERS: usize = 2;

/// What a [`RemoteTier`] did in a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Transfers {
    /// Local misses read from the store, and local misses it did not have either (an entry
    /// asked ahead and never read counts as neither).
    pub hits: u64,
    pub misses: u64,
    /// Compressed bytes downloaded, also of entries asked ahead and never read.
    pub downloaded: u64,
    /// Hits that were downloaded ahead of their read ([`Tier::prefetch`]).
    pub prefetched: u64,
    pub uploads: u64,
    pub uploaded: u64,
    /// Entries another writer had already put.
    pub already: u64,
    /// Bytes of the local entries uploaded (before compression).
    pub raw_uploaded: u64,
}

/// The remote tier of a [`super::Cache`] (see the module docs).
#[derive(Debug)]
pub struct RemoteTier {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    store: Box<dyn Store>,
    level: i32,
    local: PathBuf,
    pending: PathBuf,
    off: AtomicBool,
    transfers: Mutex<Transfers>,
    warnings: Mutex<Vec<Diagnostic>>,
    work: Mutex<Work>,
    /// Signalled whenever a download ends or the upload queue drains.
    changed: Condvar,
}

/// The background threads' work, under one lock.
#[derive(Debug, Default)]
struct Work {
    /// Entries to download ahead of their read, first first.
    queue: VecDeque<String>,
    /// Every entry asked ahead of its read and not yet read.
    downloads: HashMap<String, Download>,
    prefetchers: usize,
    /// Local entries to upload (entry name, file).
    uploads: VecDeque<(String, PathBuf)>,
    uploader: bool,
}

#[derive(Debug)]
enum Download {
    Queued,
    Running,
    /// Downloaded, waiting for its reader.
    Done(Got),
}

/// What a download found.
#[derive(Debug)]
enum Got {
    Entry(tempfile::NamedTempFile),
    /// The store has no such object.
    Absent,
    /// The store failed (W0507) or the object was damaged (W0508).
    Failed,
}

impl Got {
    fn entry(self) -> Option<tempfile::NamedTempFile> {
        match self {
            Got::Entry(t) => Some(t),
            Got::Absent | Got::Failed => None,
        }
    }
}

/// The object name of an entry file.
fn object_name(entry: &str) -> String {
    format!("{entry}.zst")
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl RemoteTier {
    /// The tier over `store` for the local directory `local` (where uploads that failed are
    /// remembered). Entries a previous run could not upload are queued for upload now.
    pub fn new(store: Box<dyn Store>, local: &Path) -> RemoteTier {
        let inner = Arc::new(Inner {
            store,
            level: 3,
            local: local.to_path_buf(),
            pending: local.join(".pending-upload"),
            off: AtomicBool::new(false),
            transfers: Mutex::new(Transfers::default()),
            warnings: Mutex::new(Vec::new()),
            work: Mutex::new(Work::default()),
            changed: Condvar::new(),
        });
        let tier = RemoteTier { inner };
        tier.queue_pending();
        tier
    }

    /// What was transferred so far.
    pub fn transfers(&self) -> Transfers {
        *lock(&self.inner.transfers)
    }

    fn queue_pending(&self) {
        let Ok(rd) = std::fs::read_dir(&self.inner.pending) else { return };
        let mut names: Vec<String> =
            rd.filter_map(Result::ok).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        for entry in names {
            let path = self.inner.local.join(&entry);
            if path.is_file() {
                self.queue_upload(entry, path);
            } else {
                let _ = std::fs::remove_file(self.inner.pending.join(&entry));
            }
        }
    }

    fn queue_upload(&self, entry: String, path: PathBuf) {
        let mut w = lock(&self.inner.work);
        if w.uploads.iter().any(|(e, _)| *e == entry) {
            return;
        }
        w.uploads.push_back((entry, path));
        if !w.uploader {
            w.uploader = true;
            let inner = self.inner.clone();
            let spawned = std::thread::Builder::new()
                .name("islc-cache-upload".into())
                .spawn(move || inner.upload_loop());
            if spawned.is_err() {
                // No thread: the markers stay, and a later run uploads them.
                w.uploader = false;
                w.uploads.clear();
            }
        }
    }
}

impl Inner {
    fn count(&self, f: impl FnOnce(&mut Transfers)) {
        f(&mut lock(&self.transfers));
    }

    fn warn(&self, d: Diagnostic) {
        lock(&self.warnings).push(d);
    }

    /// The first failure of a run turns the tier off for the rest of it (one warning, no
    /// more waiting on timeouts).
    fn unavailable(&self, what: &str, e: &dyn std::fmt::Display) {
        if !self.off.swap(true, Ordering::SeqCst) {
            self.warn(
                Diagnostic::warning(Code::W0507, "remote tube cache unavailable; continuing with the local cache")
                    .with_note(format!("{what} `{}`: {e}", self.store.location()))
                    .with_note("tubes missing locally are computed; entries written now are uploaded by a later run that reaches it")
                    .with_help("check the URL, the network and the credentials in the provider's environment (AWS_*, GOOGLE_*, AZURE_*); `islc cache test-store --cache URL` checks a store"),
            );
        }
    }

    fn remember(&self, entry: &str) {
        if std::fs::create_dir_all(&self.pending).is_ok() {
            let _ = std::fs::write(self.pending.join(entry), b"");
        }
    }

    fn forget(&self, entry: &str) {
        let _ = std::fs::remove_file(self.pending.join(entry));
    }

    /// The upload thread: uploads queued entries until none is left.
    fn upload_loop(&self) {
        loop {
            let next = {
                let mut w = lock(&self.work);
                match w.uploads.pop_front() {
                    Some(n) => n,
                    None => {
                        w.uploader = false;
                        self.changed.notify_all();
                        return;
                    }
                }
            };
            let (entry, path) = next;
            // An upload that fails keeps its marker; the tier is then off, and the rest of
            // the queue is left for a later run.
            if self.upload(&entry, &path) {
                self.forget(&entry);
            }
        }
    }

    /// Upload one local entry; `false` when the remote failed.
    fn upload(&self, entry: &str, path: &Path) -> bool {
        if self.off.load(Ordering::SeqCst) {
            return false;
        }
        let compressed = std::fs::File::open(path).and_then(|f| {
            let raw = f.metadata()?.len();
            let mut enc = zstd::stream::Encoder::new(Vec::new(), self.level)?;
            enc.include_checksum(true)?;
            enc.multithread(std::thread::available_parallelism().map_or(1, |n| n.get()) as u32)?;
            std::io::copy(&mut std::io::BufReader::new(f), &mut enc)?;
            Ok((raw, enc.finish()?))
        });
        // The local entry went away (evicted): nothing to upload.
        let Ok((raw, bytes)) = compressed else { return true };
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

    /// A prefetch thread: downloads queued entries until none is left.
    fn prefetch_loop(&self) {
        loop {
            let name = {
                let mut w = lock(&self.work);
                let next = loop {
                    match w.queue.pop_front() {
                        // A reader took it meanwhile, or it is no longer wanted.
                        Some(n) if !matches!(w.downloads.get(&n), Some(Download::Queued)) => continue,
                        other => break other,
                    }
                };
                match next {
                    Some(n) => {
                        w.downloads.insert(n.clone(), Download::Running);
                        n
                    }
                    None => {
                        w.prefetchers -= 1;
                        self.changed.notify_all();
                        return;
                    }
                }
            };
            let got = self.download(&name);
            let mut w = lock(&self.work);
            if let Some(d) = w.downloads.get_mut(&name) {
                *d = Download::Done(got);
            }
            self.changed.notify_all();
        }
    }

    /// Download `name`'s entry into a temporary file of the local directory, decompressing it
    /// as it arrives.
    fn download(&self, name: &str) -> Got {
        if self.off.load(Ordering::SeqCst) {
            return Got::Failed;
        }
        let Ok(mut tmp) = tempfile::Builder::new().prefix(".tmp-").tempfile_in(&self.local) else {
            return Got::Failed;
        };
        // No fsync: a downloaded entry is checked on every read (its checksum), so one that a
        // crash left incomplete on disk is a corrupt entry, recomputed, never a wrong tube.
        let got = {
            let w = std::io::BufWriter::with_capacity(8 << 20, tmp.as_file_mut());
            match zstd::stream::write::Decoder::new(w) {
                Err(e) => Err(GetError::Sink(e)),
                Ok(mut dec) => match self.store.get_into(&object_name(name), &mut dec) {
                    // `finish` fails on an incomplete frame; then the buffer is flushed.
                    Ok(Some(n)) => dec
                        .finish()
                        .and_then(|mut w| std::io::Write::flush(&mut w))
                        .map(|()| Some(n))
                        .map_err(GetError::Sink),
                    other => other,
                },
            }
        };
        let n = match got {
            Ok(Some(n)) => n,
            Ok(None) => return Got::Absent,
            Err(GetError::Store(e)) => {
                self.unavailable("cannot read from", &e);
                return Got::Failed;
            }
            Err(GetError::Sink(e)) => {
                self.damaged(name, &format!("not a complete zstd frame: {e}"));
                return Got::Failed;
            }
        };
        self.count(|t| t.downloaded += n);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        Got::Entry(tmp)
    }

    /// A read's download: counted as a hit (`prefetched` when it came ahead) or a miss.
    fn read(&self, got: Got, ahead: bool) -> Option<tempfile::NamedTempFile> {
        self.count(|t| match &got {
            Got::Entry(_) => {
                t.hits += 1;
                t.prefetched += u64::from(ahead);
            }
            Got::Absent => t.misses += 1,
            Got::Failed => {}
        });
        got.entry()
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
}

impl Tier for RemoteTier {
    fn prefetch(&self, names: &[String]) {
        if self.inner.off.load(Ordering::SeqCst) {
            return;
        }
        let mut w = lock(&self.inner.work);
        for n in names {
            if !w.downloads.contains_key(n) {
                w.downloads.insert(n.clone(), Download::Queued);
                w.queue.push_back(n.clone());
            }
        }
        while w.prefetchers < PREFETCHERS && w.prefetchers < w.queue.len() {
            let inner = self.inner.clone();
            let spawned = std::thread::Builder::new()
                .name("islc-cache-prefetch".into())
                .spawn(move || inner.prefetch_loop());
            if spawned.is_err() {
                break;
            }
            w.prefetchers += 1;
        }
    }

    fn fetch(&self, name: &str) -> Option<tempfile::NamedTempFile> {
        let mut w = lock(&self.inner.work);
        loop {
            match w.downloads.remove(name) {
                Some(Download::Running) => {
                    w.downloads.insert(name.to_string(), Download::Running);
                    w = self.inner.changed.wait(w).unwrap_or_else(|p| p.into_inner());
                }
                Some(Download::Done(got)) => return self.inner.read(got, true),
                // Still queued (the prefetch thread skips it now) or never asked: download it.
                Some(Download::Queued) | None => {
                    drop(w);
                    return self.inner.read(self.inner.download(name), false);
                }
            }
        }
    }

    fn offer(&self, name: &str, path: &Path) {
        self.inner.remember(name);
        if self.inner.off.load(Ordering::SeqCst) {
            return;
        }
        self.queue_upload(name.to_string(), path.to_path_buf());
    }

    fn damaged(&self, name: &str, reason: &str) {
        self.inner.damaged(name, reason);
    }

    fn flush(&self) {
        let mut w = lock(&self.inner.work);
        // Downloads nobody read are not waited for past the one in progress.
        w.queue.clear();
        w.downloads.retain(|_, d| matches!(d, Download::Running));
        while w.uploader || w.prefetchers > 0 {
            w = self.inner.changed.wait(w).unwrap_or_else(|p| p.into_inner());
        }
        w.downloads.clear();
    }

    fn take_warnings(&self) -> Vec<Diagnostic> {
        std::mem::take(&mut *lock(&self.inner.warnings))
    }

    fn info(&self) -> crate::results::RemoteInfo {
        let t = self.transfers();
        crate::results::RemoteInfo {
            url: self.inner.store.location(),
            hits: t.hits,
            prefetched: t.prefetched,
            downloaded_bytes: t.downloaded,
            misses: t.misses,
            uploads: t.uploads,
            uploaded_bytes: t.uploaded,
            uploaded_raw_bytes: t.raw_uploaded,
            already_there: t.already,
            unavailable: self.inner.off.load(Ordering::SeqCst),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cache::remote::ObjectStoreBackend;
    use crate::cache::store::StoreError;
    use crate::cache::{Cache, CacheLookup};

    /// Two tiers over one store (two machines sharing a bucket).
    #[derive(Debug)]
    struct Shared(Arc<ObjectStoreBackend>);

    impl Store for Shared {
        fn get(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
            self.0.get(name)
        }
        fn get_into(
            &self,
            name: &str,
            sink: &mut (dyn std::io::Write + Send),
        ) -> Result<Option<u64>, GetError> {
            self.0.get_into(name, sink)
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
        one.flush();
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
        two.flush();

        let (three, t3) = machine("three");
        match three.get("ab12").unwrap() {
            CacheLookup::Hit(t) => assert_eq!(t.values, tube),
            other => panic!("expected a hit, got {other:?}"),
        }
        assert_eq!(t3.transfers().hits, 1);
        assert!(three.take_warnings().is_empty());
    }

    fn tube(k: usize) -> ndarray::ArrayD<f32> {
        ndarray::Array::from_shape_fn(ndarray::IxDyn(&[3, 40, 50]), |ix| {
            (ix[0] * 7 + ix[1] * k + 3 * ix[2]) as f32 * 0.01 - 1.0
        })
    }

    #[test]
    fn entries_asked_ahead_are_downloaded_while_the_run_works_and_read_from_there() {
        let bucket = Arc::new(ObjectStoreBackend::from_url("memory:///").unwrap());
        let tmp = tempfile::tempdir().unwrap();
        let machine = |n: &str| {
            let dir = tmp.path().join(n);
            let tier = Arc::new(RemoteTier::new(Box::new(Shared(bucket.clone())), &dir));
            (Cache::open(&dir).unwrap().with_remote(tier.clone()), tier)
        };
        let keys: Vec<String> = ["a1", "b2", "c3"].map(String::from).to_vec();
        let (one, _) = machine("one");
        for (i, k) in keys.iter().enumerate() {
            one.put(k, &tube(i + 1).view(), &serde_json::json!({})).unwrap();
        }
        one.flush();
        let stored: u64 = bucket.list().unwrap().iter().map(|o| o.1).sum();
        assert_eq!(bucket.list().unwrap().len(), 3, "flush waited for the uploads");

        let (two, t2) = machine("two");
        let mut asked = keys.clone();
        asked.push("d4".into()); // not in the bucket
        two.prefetch(&asked);
        let started = std::time::Instant::now();
        while t2.transfers().downloaded < stored {
            assert!(
                started.elapsed().as_secs() < 60,
                "the prefetch threads did not finish: {:?}",
                t2.transfers()
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        for (i, k) in keys.iter().enumerate() {
            match two.get(k).unwrap() {
                CacheLookup::Hit(t) => assert_eq!(t.values, tube(i + 1)),
                other => panic!("{k}: expected a hit, got {other:?}"),
            }
        }
        assert_eq!(two.get("d4").unwrap(), CacheLookup::Miss);
        let t = t2.transfers();
        assert_eq!((t.hits, t.prefetched, t.misses, t.downloaded), (3, 3, 1, stored), "{t:?}");
        // Read once, the entries are local: asking again downloads nothing.
        two.prefetch(&keys);
        two.flush();
        assert_eq!(t2.transfers().downloaded, stored);
        assert!(two.take_warnings().is_empty());
    }

    /// A store that refuses everything (unreachable).
    #[derive(Debug)]
    struct Gone;

    impl Store for Gone {
        fn get(&self, _: &str) -> Result<Option<Vec<u8>>, StoreError> {
            Err(StoreError("connection refused".into()))
        }
        fn put_if_absent(&self, _: &str, _: Vec<u8>) -> Result<bool, StoreError> {
            Err(StoreError("connection refused".into()))
        }
        fn list(&self) -> Result<Vec<(String, u64)>, StoreError> {
            Err(StoreError("connection refused".into()))
        }
        fn delete(&self, _: &str) -> Result<(), StoreError> {
            Err(StoreError("connection refused".into()))
        }
        fn location(&self) -> String {
            "s3://gone/p".into()
        }
    }

    #[test]
    fn an_upload_the_remote_refused_is_pending_and_sent_by_the_next_tier_that_reaches_it() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("m");
        let tier = Arc::new(RemoteTier::new(Box::new(Gone), &dir));
        let c = Cache::open(&dir).unwrap().with_remote(tier.clone());
        c.put("e5", &tube(2).view(), &serde_json::json!({})).unwrap();
        c.put("f6", &tube(3).view(), &serde_json::json!({})).unwrap();
        c.flush();
        let w = c.take_warnings();
        assert_eq!(w.iter().map(|d| d.code).collect::<Vec<_>>(), vec![Code::W0507], "one warning");
        let pending: Vec<_> = std::fs::read_dir(dir.join(".pending-upload")).unwrap().collect();
        assert_eq!(pending.len(), 2, "both entries are remembered");
        assert!(
            matches!(c.get("e5").unwrap(), CacheLookup::Hit(t) if t.values == tube(2)),
            "the local directory works on"
        );

        let bucket = Arc::new(ObjectStoreBackend::from_url("memory:///").unwrap());
        let back = RemoteTier::new(Box::new(Shared(bucket.clone())), &dir);
        back.flush();
        assert_eq!(back.transfers().uploads, 2);
        assert_eq!(bucket.list().unwrap().len(), 2);
        assert_eq!(std::fs::read_dir(dir.join(".pending-upload")).unwrap().count(), 0, "nothing pending");
    }
}
