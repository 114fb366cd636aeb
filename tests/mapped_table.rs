//! The global allocator's table of mapped blocks (`islc::mapped`), filled up: cache reads fall
//! back to copying and lose nothing, and a freed slot is used again. In its own test binary,
//! because it takes every slot of the process's table for a moment.
#![cfg(all(target_os = "linux", target_endian = "little"))]

/// As the `islc` binary: cache entries are mapped from the page cache (`islc::mapped`).
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

use islc::cache::{Cache, CacheLookup};
use islc::mapped::{MIN_BYTES, Mapping, is_mapped};
use ndarray::{Array, IxDyn};
use std::io::Write;

const KEY: &str = "00aa";

#[test]
fn a_full_table_of_mapped_blocks_makes_reads_copy_and_loses_nothing() {
    assert!(islc::mapped::installed(), "this binary installs islc's allocator");
    let dir = tempfile::tempdir().unwrap();
    // A file of exactly the smallest mapped payload, mapped again and again.
    let n = MIN_BYTES / 4;
    let path = dir.path().join("block");
    let mut f = std::fs::File::create(&path).unwrap();
    for i in 0..n {
        f.write_all(&(i as f32).to_le_bytes()).unwrap();
    }
    drop(f);
    let f = std::fs::File::open(&path).unwrap();
    let mut held = Vec::new();
    let back = loop {
        let m = Mapping::map(&f, MIN_BYTES).unwrap();
        match m.into_vec(0, n) {
            Ok(v) => held.push(v),
            Err(m) => break m,
        }
        assert!(held.len() <= 4096, "the table never fills");
    };
    assert!(!held.is_empty());
    assert!(held.iter().all(|v| is_mapped(v.as_ptr()) && v[n - 1] == (n - 1) as f32));
    drop(back);

    // A cache hit now copies the payload instead of mapping it: same values.
    let cache = Cache::open(dir.path().join("cache")).unwrap();
    let t =
        Array::from_shape_fn(IxDyn(&[3, 512, 257]), |ix| (ix[0] * 1000 + ix[1]) as f32 - ix[2] as f32 * 0.5);
    cache.put(KEY, &t.view(), &serde_json::json!({})).unwrap();
    let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
    assert_eq!(hit.values, t);
    assert!(!is_mapped(hit.values.as_ptr()), "copied: no slot was free");

    // One slot freed: the next hit is mapped again.
    drop(held.pop());
    let CacheLookup::Hit(again) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
    assert_eq!(again.values, t);
    assert!(is_mapped(again.values.as_ptr()));
    drop(held);
    drop(again);
    drop(hit);
}
