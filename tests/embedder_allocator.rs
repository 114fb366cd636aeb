//! An embedder that keeps its own global allocator (this test binary installs none): the library
//! installs no allocator of its own, so `islc::mapped` finds it is not the program's, maps
//! nothing, and cache entries are read into memory with the same values.
#![cfg(all(target_os = "linux", target_endian = "little"))]

use islc::cache::{Cache, CacheLookup};
use islc::mapped::{MIN_BYTES, Mapping, installed, is_mapped};
use ndarray::{Array, IxDyn};

#[test]
fn without_islcs_allocator_cache_entries_are_read_not_mapped() {
    assert!(!installed(), "the library installed a global allocator");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("block");
    std::fs::write(&path, vec![0u8; MIN_BYTES]).expect("write");
    let f = std::fs::File::open(&path).expect("open");
    assert!(Mapping::map(&f, MIN_BYTES).is_err(), "a mapping the system allocator would free");
    let cache = Cache::open(dir.path().join("cache")).expect("cache");
    let t =
        Array::from_shape_fn(IxDyn(&[3, 512, 257]), |ix| (ix[0] * 1000 + ix[1]) as f32 - ix[2] as f32 * 0.5);
    assert!(t.len() * 4 >= MIN_BYTES, "large enough to be mapped where the allocator is installed");
    cache.put("00bb", &t.view(), &serde_json::json!({})).expect("put");
    let CacheLookup::Hit(hit) = cache.get("00bb").expect("get") else { panic!("expected a hit") };
    assert_eq!(hit.values, t);
    assert!(!is_mapped(hit.values.as_ptr()));
}
