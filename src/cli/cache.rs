//! `islc cache [list|clear|gc [--max SIZE]|test-store] [--cache DIR|URL] [--format human|json]`:
//! what the tube cache of `islc verify` holds (offline tubes and corridors), emptying it,
//! trimming it to its size limit (`ISLC_CACHE_MAX`, default 10 GiB; least recently used entries
//! go first), and checking that a store works as a shared cache.
//! Exit codes: 0 done; 1 the directory cannot be read or an entry cannot be deleted.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK};
use crate::cache::{Cache, EntryInfo};
use crate::diagnostic::{IntoDiagnostic, render};
use crate::source::SourceMap;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CacheArgs {
    #[command(subcommand)]
    pub action: Option<CacheAction>,
    /// The cache directory [default: $ISLC_CACHE_DIR, $XDG_CACHE_HOME/islc or ~/.cache/islc],
    /// or a remote cache's URL (`s3://bucket/prefix`, …: `list` and `clear` its objects)
    #[arg(long, global = true)]
    pub cache: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "human", global = true)]
    pub format: CacheFormat,
    #[arg(long, value_enum, default_value = "auto", global = true)]
    pub color: ColorChoice,
}

#[derive(clap::Subcommand, Debug, Clone, PartialEq, Eq)]
pub enum CacheAction {
    /// List the entries (the default): kind, vehicle, shape, size, age
    List,
    /// Delete every entry (and stale temporary files); nothing else in the directory
    Clear,
    /// Delete least recently used entries until the cache fits its size limit, and leftovers of
    /// killed writers
    Gc {
        /// The size limit (e.g. `2G`, `500M`) [default: $ISLC_CACHE_MAX or 10G]
        #[arg(long, value_parser = crate::hj::memory::parse_bytes)]
        max: Option<u64>,
    },
    /// Check that the store works as a shared cache (objects round-trip, also streamed;
    /// put-if-absent keeps the first writer's object; list and delete; concurrent writers),
    /// under a scratch prefix that is deleted afterwards
    TestStore,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CacheFormat {
    Human,
    Json,
}

pub fn run(a: &CacheArgs) -> i32 {
    if a.action == Some(CacheAction::TestStore) {
        return test_store(a);
    }
    if let Some(url) =
        a.cache.as_ref().map(|c| c.to_string_lossy().into_owned()).filter(|u| crate::cache::store::is_url(u))
    {
        return run_remote(a, &url);
    }
    let dir = a.cache.clone().unwrap_or_else(Cache::default_dir);
    let fail = |e: crate::cache::CacheError| {
        eprint!("{}", render::human(&SourceMap::new(), &[e.into_diagnostic()], a.color.enabled()));
        EXIT_ERRORS
    };
    match a.action.clone().unwrap_or(CacheAction::List) {
        CacheAction::List => {
            let entries = match Cache::list(&dir) {
                Ok(e) => e,
                Err(e) => return fail(e),
            };
            let total: u64 = entries.iter().map(|e| e.bytes).sum();
            match a.format {
                CacheFormat::Json => {
                    let doc = serde_json::json!({
                        "dir": dir.display().to_string(), "entries": entries, "total_bytes": total,
                    });
                    println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
                }
                CacheFormat::Human => {
                    // Oldest first: the order in which they would be worth deleting.
                    let mut entries = entries;
                    entries.sort_by(|a, b| (a.modified, &a.file).cmp(&(b.modified, &b.file)));
                    print!("{}", human_list(&dir.display().to_string(), &entries, now()))
                }
            }
            EXIT_OK
        }
        CacheAction::Gc { max } => {
            if !dir.is_dir() {
                // Nothing to collect; do not create the directory just to trim it.
                println!("cache {}: no such directory, nothing to do", dir.display());
                return EXIT_OK;
            }
            let cache = match Cache::open(&dir) {
                Ok(c) => c,
                Err(e) => return fail(e),
            };
            let cache = match max {
                Some(m) => cache.with_max_bytes(m),
                None => cache,
            };
            match cache.gc(None) {
                Ok(c) => {
                    match a.format {
                        CacheFormat::Json => {
                            println!("{}", serde_json::to_string_pretty(&c).unwrap_or_default())
                        }
                        CacheFormat::Human => println!(
                            "cache {}: evicted {} least recently used entries ({}), removed {} stale files; {} kept (limit {})",
                            dir.display(),
                            c.evicted,
                            size(c.evicted_bytes),
                            c.stale,
                            size(c.kept_bytes),
                            size(c.limit)
                        ),
                    }
                    EXIT_OK
                }
                Err(e) => fail(e),
            }
        }
        CacheAction::TestStore => test_store(a),
        CacheAction::Clear => match Cache::clear(&dir) {
            Ok(c) => {
                match a.format {
                    CacheFormat::Json => println!("{}", serde_json::to_string_pretty(&c).unwrap_or_default()),
                    CacheFormat::Human => {
                        println!("removed {} files ({}) from {}", c.files, size(c.bytes), dir.display())
                    }
                }
                EXIT_OK
            }
            Err(e) => fail(e),
        },
    }
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
}

use crate::results::human_bytes as size;

/// `12 s`, `5 min`, `3 h`, `2 d` ago.
fn age(modified: Option<u64>, now: u64) -> String {
    let Some(m) = modified else { return "-".into() };
    let s = now.saturating_sub(m);
    match s {
        0..60 => format!("{s} s ago"),
        60..3600 => format!("{} min ago", s / 60),
        3600..86400 => format!("{} h ago", s / 3600),
        _ => format!("{} d ago", s / 86400),
    }
}

/// The human listing: a header line and one row per entry, in the order given.
fn human_list(dir: &str, entries: &[EntryInfo], now: u64) -> String {
    use std::fmt::Write as _;
    let total: u64 = entries.iter().map(|e| e.bytes).sum();
    let mut out = String::new();
    let plural = if entries.len() == 1 { "entry" } else { "entries" };
    let _ = writeln!(out, "cache {dir}: {} {plural}, {}", entries.len(), size(total));
    if entries.is_empty() {
        return out;
    }
    let rows: Vec<[String; 6]> = entries
        .iter()
        .map(|e| {
            let text = |k: &str| e.meta.get(k).and_then(|v| v.as_str()).unwrap_or("-").to_string();
            // Offline entries written before corridors were cached carry no `kind`.
            let kind = if e.problem.is_some() {
                "unusable".to_string()
            } else {
                e.meta.get("kind").and_then(|v| v.as_str()).unwrap_or("offline").to_string()
            };
            let shape = e
                .shape
                .as_ref()
                .map_or("-".to_string(), |s| s.iter().map(ToString::to_string).collect::<Vec<_>>().join("×"));
            let key = format!("{}…", &e.key[..e.key.len().min(12)]);
            [kind, text("vehicle"), shape, size(e.bytes), age(e.modified, now), key]
        })
        .collect();
    let head = ["kind", "vehicle", "shape", "size", "written", "key"];
    let width: Vec<usize> = (0..6)
        .map(|i| rows.iter().map(|r| r[i].chars().count()).chain([head[i].len()]).max().unwrap_or(0))
        .collect();
    let line = |cells: &[&str]| {
        let mut l = String::from(" ");
        for (i, c) in cells.iter().enumerate() {
            let pad = width[i].saturating_sub(c.chars().count());
            l.push(' ');
            l.push_str(c);
            if i + 1 < cells.len() {
                l.push_str(&" ".repeat(pad + 1));
            }
        }
        l
    };
    let _ = writeln!(out, "{}", line(&head));
    for (r, e) in rows.iter().zip(entries) {
        let cells: Vec<&str> = r.iter().map(String::as_str).collect();
        let _ = writeln!(out, "{}", line(&cells));
        if let Some(p) = &e.problem {
            let _ = writeln!(out, "      {p}: `islc verify` ignores it; `islc cache clear` removes it");
        }
    }
    out
}

/// `islc cache list|clear --cache URL`: the remote cache's objects. A remote is not trimmed by
/// islc (`gc`): its provider's lifecycle rules (e.g. an S3 expiration rule) do that.
fn run_remote(a: &CacheArgs, url: &str) -> i32 {
    use crate::cache::store::Store;
    let store = match crate::cache::remote::ObjectStoreBackend::from_url(url) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("islc: error[E0501]: cannot open the remote cache `{url}`: {e}");
            return EXIT_ERRORS;
        }
    };
    let objects = match store.list() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("islc: error[E0501]: cannot list the remote cache `{url}`: {e}");
            return EXIT_ERRORS;
        }
    };
    match a.action.clone().unwrap_or(CacheAction::List) {
        CacheAction::List => {
            let total: u64 = objects.iter().map(|o| o.1).sum();
            match a.format {
                CacheFormat::Json => {
                    let list: Vec<_> =
                        objects.iter().map(|(n, b)| serde_json::json!({ "object": n, "bytes": b })).collect();
                    println!("{}", serde_json::json!({ "url": url, "objects": list, "total_bytes": total }));
                }
                CacheFormat::Human => {
                    for (n, b) in &objects {
                        println!("{:>10}  {n}", crate::results::human_bytes(*b));
                    }
                    println!(
                        "{} objects, {} (compressed) in {url}",
                        objects.len(),
                        crate::results::human_bytes(total)
                    );
                }
            }
            EXIT_OK
        }
        CacheAction::Clear => {
            for (n, _) in &objects {
                if let Err(e) = store.delete(n) {
                    eprintln!("islc: error[E0501]: cannot delete `{n}` from `{url}`: {e}");
                    return EXIT_ERRORS;
                }
            }
            println!("deleted {} objects from {url}", objects.len());
            EXIT_OK
        }
        CacheAction::TestStore => test_store(a),
        CacheAction::Gc { .. } => {
            eprintln!(
                "islc: error: `islc cache gc` trims a local directory; a remote cache is trimmed by its provider's lifecycle rules (e.g. an S3 expiration rule on the prefix)"
            );
            super::EXIT_USAGE
        }
    }
}

/// `islc cache test-store [--cache DIR|URL]`: the store test-suite every backend passes
/// (`cache::store::suite`), run against the user's store under a scratch prefix of its own:
/// what to run once to know that a bucket, its credentials and its conditional writes work.
fn test_store(a: &CacheArgs) -> i32 {
    use crate::cache::store::{DirStore, Store, StoreError, is_url};
    let base = a.cache.as_ref().map(|c| c.to_string_lossy().into_owned());
    let scratch = format!(
        "islc-test-store-{}-{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos())
    );
    // A directory store's scratch directory, removed afterwards.
    let (location, scratch_dir, store): (String, Option<PathBuf>, Result<Box<dyn Store>, StoreError>) =
        match base {
            Some(url) if is_url(&url) => {
                let at = format!("{}/{scratch}", url.trim_end_matches('/'));
                let store = crate::cache::remote::ObjectStoreBackend::from_url(&at)
                    .map(|s| Box::new(s) as Box<dyn Store>);
                (url, None, store)
            }
            dir => {
                let dir = dir.map(PathBuf::from).unwrap_or_else(Cache::default_dir);
                let at = dir.join(format!(".{scratch}"));
                let store = DirStore::open(&at).map(|s| Box::new(s) as Box<dyn Store>);
                (dir.display().to_string(), Some(at), store)
            }
        };
    let started = std::time::Instant::now();
    let outcome = store.map_err(|e| format!("cannot open it: {e}")).and_then(|s| {
        let r = crate::cache::store::suite(s.as_ref());
        if r.is_err() {
            // Best effort: leave nothing behind under the scratch prefix.
            for (n, _) in s.list().unwrap_or_default() {
                let _ = s.delete(&n);
            }
        }
        r
    });
    let seconds = started.elapsed().as_secs_f64();
    if let Some(d) = scratch_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    match a.format {
        CacheFormat::Json => println!(
            "{}",
            serde_json::json!({
                "store": location, "ok": outcome.is_ok(), "error": outcome.as_ref().err(), "seconds": seconds,
            })
        ),
        CacheFormat::Human => match &outcome {
            Ok(()) => println!(
                "store {location}: every check passed (round trips, streamed reads, put-if-absent, list, delete, concurrent writers) in {seconds:.1} s"
            ),
            Err(e) => eprintln!(
                "islc: error[E0501]: the store `{location}` cannot serve as a shared cache: {e}\n  = help: check the URL, the network and the credentials in the provider's environment (AWS_*, GOOGLE_*, AZURE_*)"
            ),
        },
    }
    if outcome.is_ok() { EXIT_OK } else { EXIT_ERRORS }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_ages_read_naturally() {
        // One formatter for every size islc prints (binary units, as `--max` reads them).
        assert_eq!(size(512), "512 bytes");
        assert_eq!(size(468_000_000), "446.3 MiB");
        assert_eq!(size(2_810_000_000), "2.6 GiB");
        assert_eq!(size(crate::hj::memory::parse_bytes("2G").expect("2G")), "2.0 GiB");
        assert_eq!(age(Some(100), 112), "12 s ago");
        assert_eq!(age(Some(0), 7200), "2 h ago");
        assert_eq!(age(None, 5), "-");
    }

    #[test]
    fn listing_names_kind_vehicle_and_problems() {
        let entry = |kind: Option<&str>, problem: Option<&str>| EntryInfo {
            file: "ab.v1.tube".into(),
            key: "abcdef0123456789".into(),
            bytes: 468_000_000,
            modified: Some(1000),
            shape: problem.is_none().then(|| vec![51, 31, 31]),
            meta: match kind {
                Some(k) => serde_json::json!({ "kind": k, "vehicle": "V2" }),
                None => serde_json::json!({ "vehicle": "V1" }),
            },
            problem: problem.map(str::to_string),
        };
        let text = human_list(
            "/c",
            &[entry(None, None), entry(Some("corridor"), None), entry(None, Some("format version 0"))],
            1000 + 300,
        );
        insta::assert_snapshot!(text);
        assert_eq!(human_list("/c", &[], 0), "cache /c: 0 entries, 0 bytes\n");
    }
}
