use super::dir::*;
use super::entry::*;
use super::*;
use blake3::Hasher;
use ndarray::{Array, ArrayD, IxDyn};
use serde_json::json;
use std::io::Read;

const KEY: &str = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

fn tube() -> ArrayD<f32> {
    Array::from_shape_fn(IxDyn(&[5, 7, 6, 3]), |ix| {
        (ix[0] as f32) * 0.5 - (ix[1] as f32) + (ix[2] as f32) * 0.25 + ix[3] as f32 * 1e-3
    })
}

fn put_sample(cache: &Cache) -> ArrayD<f32> {
    let t = tube();
    cache.put(KEY, &t.view(), &json!({"model": "bicycle", "n": 3})).unwrap();
    t
}

#[test]
fn round_trip_keeps_values_shape_and_meta() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path().join("nested/cache")).unwrap();
    let t = put_sample(&cache);
    match cache.get(KEY).unwrap() {
        CacheLookup::Hit(hit) => {
            assert_eq!(hit.values, t);
            assert_eq!(hit.meta, json!({"model": "bicycle", "n": 3}));
        }
        other => panic!("expected a hit, got {other:?}"),
    }
}

#[test]
fn non_standard_layout_is_stored_in_logical_order() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let t = tube();
    let permuted = t.view().permuted_axes(IxDyn(&[0, 2, 1, 3]));
    cache.put(KEY, &permuted, &json!(null)).unwrap();
    let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
    assert_eq!(hit.values, permuted);
}

#[test]
fn missing_key_is_a_miss_and_bad_keys_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
    for bad in ["", "../etc/passwd", "ABCDEF", "12 34", &"a".repeat(129)] {
        assert!(matches!(cache.get(bad), Err(CacheError::InvalidKey { .. })), "{bad}");
    }
}

#[test]
fn every_corrupted_byte_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let t = tube();
    cache.put(KEY, &t.view(), &json!({})).unwrap();
    let path = cache.entry_path(KEY).unwrap();
    let good = fs::read(&path).unwrap();
    // Flip one bit at positions spread over magic, version, header, payload and checksum.
    let step = (good.len() / 97).max(1);
    for pos in (0..good.len()).step_by(step).chain([good.len() - 1, 9, 13]) {
        let mut bad = good.clone();
        bad[pos] ^= 0x10;
        fs::write(&path, &bad).unwrap();
        match cache.get(KEY).unwrap() {
            CacheLookup::Corrupt(reason) => assert!(!reason.is_empty()),
            other => panic!("byte {pos} flipped but got {other:?}"),
        }
    }
    fs::write(&path, &good).unwrap();
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)));
}

#[test]
fn truncated_and_extended_files_are_detected() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    put_sample(&cache);
    let path = cache.entry_path(KEY).unwrap();
    let good = fs::read(&path).unwrap();
    for len in [0, 5, 16, 40, good.len() / 2, good.len() - 1] {
        fs::write(&path, &good[..len]).unwrap();
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)), "length {len}");
    }
    let mut longer = good.clone();
    longer.push(0);
    fs::write(&path, &longer).unwrap();
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)));
}

#[test]
fn corrupt_entry_is_replaced_by_put() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    put_sample(&cache);
    let path = cache.entry_path(KEY).unwrap();
    fs::write(&path, b"garbage").unwrap();
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Corrupt(_)));
    let t = put_sample(&cache);
    let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
    assert_eq!(hit.values, t);
    let w = corrupt_entry_warning(&path, "checksum mismatch");
    assert_eq!(w.code, Code::W0501);
    assert!(w.notes[0].contains("checksum mismatch"));
}

#[test]
fn other_format_versions_are_invisible_or_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    put_sample(&cache);
    let path = cache.entry_path(KEY).unwrap();
    let good = fs::read(&path).unwrap();
    // An entry of another version, under its own name, is simply not found.
    fs::rename(&path, dir.path().join(format!("{KEY}.v{}.tube", FORMAT_VERSION + 1))).unwrap();
    assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
    // So is an entry of version 1 (SHA-256 checksums), and `cache list` says why it is unused.
    fs::write(dir.path().join(format!("{KEY}.v1.tube")), &good).unwrap();
    assert_eq!(cache.get(KEY).unwrap(), CacheLookup::Miss);
    let listed = Cache::list(dir.path()).unwrap();
    let v1 = listed.iter().find(|e| e.file == format!("{KEY}.v1.tube")).unwrap();
    assert_eq!(v1.problem.as_deref(), Some("format version 1 (this islc reads 2)"));
    fs::remove_file(dir.path().join(format!("{KEY}.v1.tube"))).unwrap();
    // A file named for this version with another version inside (even with a recomputed
    // checksum) is rejected, not trusted.
    let mut other = good.clone();
    other[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let n = other.len() - CHECKSUM_LEN;
    let digest = blake3::hash(&other[..n]);
    other[n..].copy_from_slice(digest.as_bytes());
    fs::write(&path, &other).unwrap();
    match cache.get(KEY).unwrap() {
        CacheLookup::Corrupt(reason) => assert!(reason.contains("format version"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_entry_under_the_wrong_name_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    put_sample(&cache);
    let other_key = "ff";
    fs::copy(cache.entry_path(KEY).unwrap(), cache.entry_path(other_key).unwrap()).unwrap();
    assert!(matches!(cache.get(other_key).unwrap(), CacheLookup::Corrupt(r) if r.contains("holds key")));
}

#[test]
fn writes_leave_no_partial_file_under_the_final_name() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let big = Array::from_shape_fn(IxDyn(&[8, 64, 64, 16]), |ix| ix[1] as f32 - ix[2] as f32);
    let path = cache.entry_path(KEY).unwrap();
    std::thread::scope(|s| {
        let writer = s.spawn(|| {
            for _ in 0..4 {
                cache.put(KEY, &big.view(), &json!({})).unwrap();
            }
        });
        // While the writer runs, the final name is either absent or a complete entry.
        while !writer.is_finished() {
            match cache.get(KEY).unwrap() {
                CacheLookup::Miss => {}
                CacheLookup::Hit(hit) => assert_eq!(hit.values, big),
                CacheLookup::Corrupt(r) => panic!("a reader saw a partial entry: {r}"),
            }
        }
        writer.join().unwrap();
    });
    assert!(path.is_file());
    let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "temporary files left behind: {names:?}");
}

#[test]
fn concurrent_writers_of_one_key_leave_one_complete_entry() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let t = tube();
    std::thread::scope(|s| {
        for _ in 0..6 {
            s.spawn(|| cache.put(KEY, &t.view(), &json!({})).unwrap());
        }
    });
    let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
    assert_eq!(hit.values, t);
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
}

// ---- the pipelined payload read -----------------------------------------------------

/// A tube of several read pieces ([`READ_CHUNK`]), more than one mapped piece
/// ([`MAPPED_PIECE`]) and a partial one of each.
fn multi_piece_tube() -> ArrayD<f32> {
    let n = (MAPPED_PIECE + 2 * READ_CHUNK + READ_CHUNK / 2 + 12) / 4;
    Array::from_shape_fn(IxDyn(&[n / 3, 3]), |ix| (ix[0] as f32).sin() * 1e3 + ix[1] as f32)
}

/// How an entry is laid out on disk, so that both ways of reading it are tested.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Layout {
    /// As this islc writes it: the payload at a multiple of [`PAYLOAD_ALIGN`] (mapped on
    /// Linux).
    Written,
    /// As an older islc wrote it: the payload at an odd offset (always read).
    OddOffset,
}

/// Rewrites the entry at `path` with one more space in its header (so its payload starts
/// one byte later) and a checksum that matches again.
fn shift_payload_by_one(path: &Path) {
    let old = fs::read(path).unwrap();
    let h = u32::from_le_bytes(old[12..16].try_into().unwrap()) as usize;
    let mut new = old[..12].to_vec();
    new.extend_from_slice(&(h as u32 + 1).to_le_bytes());
    new.extend_from_slice(&old[16..16 + h]);
    new.push(b' ');
    new.extend_from_slice(&old[16 + h..old.len() - CHECKSUM_LEN]);
    let digest = blake3::hash(&new);
    new.extend_from_slice(digest.as_bytes());
    fs::write(path, new).unwrap();
}

/// Puts `t` under [`KEY`] in `layout`.
fn put_as(cache: &Cache, t: &ArrayD<f32>, layout: Layout) {
    cache.put(KEY, &t.view(), &json!({"n": 1})).unwrap();
    let path = cache.entry_path(KEY).unwrap();
    let header = u32::from_le_bytes(fs::read(&path).unwrap()[12..16].try_into().unwrap()) as usize;
    assert_eq!((16 + header) % PAYLOAD_ALIGN, 0, "the writer aligns the payload");
    if layout == Layout::OddOffset {
        shift_payload_by_one(&path);
    }
}

/// Whether `values` lives in a mapping of the entry (rather than in memory it was read into).
fn mapped(values: &ArrayD<f32>) -> bool {
    #[cfg(all(target_os = "linux", target_endian = "little"))]
    return crate::mapped::is_mapped(values.as_ptr());
    #[cfg(not(all(target_os = "linux", target_endian = "little")))]
    return false;
}

#[test]
fn a_multi_piece_entry_round_trips_and_a_flip_in_any_piece_is_caught() {
    for layout in [Layout::Written, Layout::OddOffset] {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let t = multi_piece_tube();
        put_as(&cache, &t, layout);
        let CacheLookup::Hit(hit) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
        assert_eq!(hit.values, t);
        assert_eq!(hit.meta, json!({"n": 1}));
        let in_place = cfg!(all(target_os = "linux", target_endian = "little")) && layout == Layout::Written;
        assert_eq!(mapped(&hit.values), in_place, "{layout:?}");
        // The tube is an ordinary array: written to, grown, dropped.
        let mut values = hit.values.into_raw_vec_and_offset().0;
        values[0] = -0.0;
        values.extend_from_slice(&[1.0; 1000]);
        assert_eq!(values.len(), t.len() + 1000);
        drop(values);
        let path = cache.entry_path(KEY).unwrap();
        let good = fs::read(&path).unwrap();
        let CacheLookup::Hit(again) = cache.get(KEY).unwrap() else { panic!("expected a hit") };
        assert_eq!(again.values, t, "writing to a mapped tube never reaches the file");
        let payload_at = good.len() - CHECKSUM_LEN - t.len() * 4;
        // The first and last byte of every piece of either reader, one inside the partial
        // piece, the checksum.
        let mut at: Vec<usize> = (0..10).flat_map(|p| [p * READ_CHUNK, (p + 1) * READ_CHUNK - 1]).collect();
        at.extend([MAPPED_PIECE - 1, MAPPED_PIECE, t.len() * 4 - 1, 2 * READ_CHUNK + 77]);
        at.retain(|&o| o < t.len() * 4);
        for off in at.into_iter().map(|o| payload_at + o).chain([good.len() - 1, payload_at - 1]) {
            let mut bad = good.clone();
            bad[off] ^= 0x10;
            fs::write(&path, &bad).unwrap();
            let why = corrupt(cache.get(KEY).unwrap());
            // A flip in the header's padding is a checksum mismatch too, or (where it turns a
            // space into a `0`) an unreadable header.
            assert!(why.contains("checksum") || why.contains("header"), "{layout:?}: flip at {off}: {why}");
        }
        // Cut inside the second piece: a length mismatch, caught before any read.
        fs::write(&path, &good[..payload_at + READ_CHUNK + 5]).unwrap();
        assert!(corrupt(cache.get(KEY).unwrap()).contains("truncated"));
    }
}

#[test]
fn a_non_finite_value_in_a_late_piece_is_found_after_the_checksum() {
    for layout in [Layout::Written, Layout::OddOffset] {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        let mut t = multi_piece_tube();
        // In the last mapped piece and in the first (of both readers).
        for i in [t.len() - 3, 5] {
            for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::from_bits(0xffc0_0001)] {
                let mut u = t.clone();
                *u.iter_mut().nth(i).unwrap() = bad;
                put_as(&cache, &u, layout);
                let why = corrupt(cache.get(KEY).unwrap());
                assert!(why.contains(&format!("value {i} of the tube is not finite")), "{layout:?}: {why}");
            }
        }
        // Extremes that are finite pass.
        t.iter_mut()
            .take(4)
            .zip([f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::from_bits(1)])
            .for_each(|(a, b)| *a = b);
        put_as(&cache, &t, layout);
        assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(h) if h.values == t));
    }
}

/// Returns at most 7 bytes a call (short reads), or fails after `fail_after` bytes.
struct Trickle<'a> {
    data: &'a [u8],
    at: usize,
    fail_after: usize,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.at >= self.fail_after {
            return Err(io::Error::other("device gone"));
        }
        let n = buf.len().min(7).min(self.data.len() - self.at).min(self.fail_after - self.at);
        buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

#[test]
fn read_payload_hashes_every_byte_in_order_on_one_or_two_threads() {
    let data: Vec<u8> = (0..2 * READ_CHUNK + 4 * 1000).map(|i| (i % 251) as u8).collect();
    for len in [0, 4, READ_CHUNK, READ_CHUNK + 4, 2 * READ_CHUNK, data.len()] {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut out = vec![0u8; len];
            let mut hash = Hasher::new();
            hash.update(b"header");
            let mut r = Trickle { data: &data, at: 0, fail_after: usize::MAX };
            let finite = pool.install(|| read_payload(&mut r, &mut out, &mut hash)).unwrap();
            assert_eq!(out, data[..len], "len {len}, {threads} threads");
            let mut want = Hasher::new();
            want.update(b"header");
            want.update(&data[..len]);
            assert_eq!(hash.finalize(), want.finalize(), "len {len}, {threads} threads");
            let want_finite =
                data[..len].chunks_exact(4).all(|b| f32::from_le_bytes(b.try_into().unwrap()).is_finite());
            assert_eq!(finite, want_finite, "len {len}");
        }
    }
    // A read error in any piece is returned, not a partial success.
    for fail_after in [3, READ_CHUNK + 1, 2 * READ_CHUNK + 9] {
        let mut out = vec![0u8; data.len()];
        let mut r = Trickle { data: &data, at: 0, fail_after };
        assert!(read_payload(&mut r, &mut out, &mut Hasher::new()).is_err(), "fail after {fail_after}");
    }
    // A payload longer than the input is an unexpected end.
    let mut out = vec![0u8; data.len() + 4];
    let mut r = Trickle { data: &data, at: 0, fail_after: usize::MAX };
    let e = read_payload(&mut r, &mut out, &mut Hasher::new()).unwrap_err();
    assert_eq!(e.kind(), io::ErrorKind::UnexpectedEof);
}

#[test]
fn all_finite_is_false_exactly_for_an_exponent_of_all_ones() {
    let le = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    assert!(all_finite(&[]));
    assert!(all_finite(&le(&[0.0, -0.0, 1.0, f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::from_bits(1)])));
    for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -f32::NAN, f32::from_bits(0x7f80_0001)] {
        for at in 0..5 {
            let mut v = vec![1.5f32; 5];
            v[at] = bad;
            assert!(!all_finite(&le(&v)), "{bad} at {at}");
        }
    }
    // Every exponent: only 0xff is non-finite.
    for e in 0u32..=255 {
        let x = f32::from_bits((e << 23) | 0x1234);
        assert_eq!(all_finite(&le(&[x])), x.is_finite(), "exponent {e}");
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

    /// Any shape and any finite f32 bit pattern (subnormals, signed zeros) comes back bit
    /// for bit; flipping any one bit of the file is detected. (Non-finite values are
    /// refused on load: `a_non_finite_tube_with_a_valid_checksum_is_corrupt`.)
    #[test]
    fn round_trip_is_bit_exact_and_any_flip_is_caught(
        shape in proptest::collection::vec(1usize..5, 1..5),
        seed in proptest::prelude::any::<u64>(),
        flip in proptest::prelude::any::<proptest::sample::Index>(),
        bit in 0u8..8,
    ) {
        let n: usize = shape.iter().product();
        let mut state = seed | 1;
        let bits: Vec<u32> = (0..n).map(|_| {
            state ^= state << 13; state ^= state >> 7; state ^= state << 17;
            // An exponent of all ones (NaN, infinity) loses its second-highest bit.
            let b = state as u32;
            if f32::from_bits(b).is_finite() { b } else { b & !0x4000_0000 }
        }).collect();
        let values = ArrayD::from_shape_vec(IxDyn(&shape), bits.iter().map(|&b| f32::from_bits(b)).collect()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        cache.put("ab12", &values.view(), &json!({"seed": seed})).unwrap();
        let CacheLookup::Hit(hit) = cache.get("ab12").unwrap() else { panic!("expected a hit") };
        let back: Vec<u32> = hit.values.iter().map(|v| v.to_bits()).collect();
        proptest::prop_assert_eq!(hit.values.shape(), &shape[..]);
        proptest::prop_assert_eq!(back, bits);
        let path = cache.entry_path("ab12").unwrap();
        let mut bytes = fs::read(&path).unwrap();
        let pos = flip.index(bytes.len());
        bytes[pos] ^= 1 << bit;
        fs::write(&path, &bytes).unwrap();
        proptest::prop_assert!(matches!(cache.get("ab12").unwrap(), CacheLookup::Corrupt(_)), "flip at {}", pos);
    }
}

/// A contiguous tube is written on all threads, chunk by chunk at its offsets; any other
/// view is streamed value by value. Both give the same file, byte for byte, and it reads
/// back: here with a payload of several chunks and a partial last one.
#[test]
fn parallel_and_streamed_writes_give_the_same_entry() {
    let n = 2 * CHUNK / 4 + 12_345;
    let values: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 1e3).collect();
    let a = ArrayD::from_shape_vec(IxDyn(&[n / 5, 5]), values[..n / 5 * 5].to_vec()).unwrap();
    // The same values in Fortran order: a transposed view of it is `a` again, but not
    // contiguous in C order.
    let f = a.t().as_standard_layout().into_owned();
    let v = f.t();
    assert!(v.as_slice().is_none());
    assert_eq!(v, a.view());
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (c1, c2) = (Cache::open(d1.path()).unwrap(), Cache::open(d2.path()).unwrap());
    c1.put("cd34", &a.view(), &json!({"k": 1})).unwrap();
    c2.put("cd34", &v.into_dyn(), &json!({"k": 1})).unwrap();
    let (b1, b2) = (
        fs::read(c1.entry_path("cd34").unwrap()).unwrap(),
        fs::read(c2.entry_path("cd34").unwrap()).unwrap(),
    );
    assert_eq!(b1.len(), b2.len());
    assert!(b1 == b2, "the two writers' entries differ");
    let CacheLookup::Hit(hit) = c1.get("cd34").unwrap() else { panic!("expected a hit") };
    assert_eq!(hit.values, a);
}

#[test]
fn default_dir_follows_the_documented_order() {
    let p = |s: &str| Some(PathBuf::from(s));
    assert_eq!(default_dir_from(p("/c"), p("/x"), p("/h")), PathBuf::from("/c"));
    assert_eq!(default_dir_from(None, p("/x"), p("/h")), PathBuf::from("/x/islc"));
    assert_eq!(default_dir_from(None, None, p("/h")), PathBuf::from("/h/.cache/islc"));
    assert_eq!(default_dir_from(None, None, None), PathBuf::from(".islc-cache"));
}

#[test]
fn a_file_in_place_of_the_directory_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("file");
    fs::write(&f, b"x").unwrap();
    let err = Cache::open(&f).unwrap_err();
    assert!(matches!(err, CacheError::NotADirectory { .. }));
    assert_eq!(err.into_diagnostic().code, Code::E0501);
}

#[test]
fn list_reads_headers_and_clear_removes_only_entries() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    assert!(Cache::list(&dir.path().join("none")).unwrap().is_empty(), "a missing directory is empty");
    put_sample(&cache);
    let other = "ab".repeat(32);
    cache.put(&other, &tube().view(), &json!({"kind": "corridor", "vehicle": "V2"})).unwrap();
    // A damaged header, an entry of another format version, a stale temporary file, and
    // files that are not entries.
    let bad = "cd".repeat(32);
    std::fs::write(cache.entry_path(&bad).unwrap(), b"ISLCTUBE\x01\0\0\0garbage").unwrap();
    std::fs::write(dir.path().join(format!("{KEY}.v0.tube")), b"old").unwrap();
    std::fs::write(dir.path().join(".tmp-abc"), b"partial").unwrap();
    std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
    std::fs::write(dir.path().join("XYZ.v1.tube"), b"not a key").unwrap();

    let l = Cache::list(dir.path()).unwrap();
    let names: Vec<&str> = l.iter().map(|e| e.file.as_str()).collect();
    let mut want = vec![
        format!("{KEY}.v0.tube"),
        format!("{KEY}.v{FORMAT_VERSION}.tube"),
        format!("{other}.v{FORMAT_VERSION}.tube"),
        format!("{bad}.v{FORMAT_VERSION}.tube"),
    ];
    want.sort();
    assert_eq!(names, want);
    let by = |f: &str| l.iter().find(|e| e.file == f).unwrap();
    let ok = by(&format!("{KEY}.v{FORMAT_VERSION}.tube"));
    assert_eq!((ok.shape.clone(), ok.problem.clone()), (Some(vec![5, 7, 6, 3]), None));
    assert_eq!(ok.meta, json!({"model": "bicycle", "n": 3}));
    assert_eq!(ok.bytes, std::fs::metadata(cache.entry_path(KEY).unwrap()).unwrap().len());
    assert_eq!(by(&format!("{other}.v{FORMAT_VERSION}.tube")).meta["kind"], "corridor");
    assert!(by(&format!("{KEY}.v0.tube")).problem.as_deref().unwrap().contains("format version 0"));
    assert!(
        by(&format!("{bad}.v{FORMAT_VERSION}.tube")).problem.is_some()
            && by(&format!("{bad}.v{FORMAT_VERSION}.tube")).shape.is_none()
    );

    let c = Cache::clear(dir.path()).unwrap();
    assert_eq!(c.files, 5, "four entries and the temporary file");
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(left, ["XYZ.v1.tube", "notes.txt"]);
    assert!(Cache::list(dir.path()).unwrap().is_empty());
    assert_eq!(Cache::clear(&dir.path().join("none")).unwrap(), Cleared::default());
    let file = dir.path().join("notes.txt");
    assert!(matches!(Cache::list(&file), Err(CacheError::NotADirectory { .. })));
    assert!(matches!(Cache::clear(&file), Err(CacheError::NotADirectory { .. })));
}

// ---- hostile directories (issue 14) -----------------------------------------------------

fn corrupt(l: CacheLookup) -> String {
    match l {
        CacheLookup::Corrupt(why) => why,
        other => panic!("expected a corrupt entry, got {other:?}"),
    }
}

#[cfg(unix)]
#[test]
fn a_fifo_or_directory_in_place_of_an_entry_is_corrupt_and_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let path = cache.entry_path(KEY).unwrap();
    assert!(std::process::Command::new("mkfifo").arg(&path).status().unwrap().success());
    // Returns at once (opening the FIFO would block until a writer appears).
    assert!(corrupt(cache.get(KEY).unwrap()).contains("not a regular file"));
    let t = put_sample(&cache);
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(h) if h.values == t));
    fs::remove_file(&path).unwrap();
    fs::create_dir(&path).unwrap();
    fs::write(path.join("inside"), b"x").unwrap();
    assert!(corrupt(cache.get(KEY).unwrap()).contains("directory"));
    let listed = Cache::list(dir.path()).unwrap();
    assert!(listed[0].problem.as_deref().unwrap().contains("not a regular file"));
    put_sample(&cache);
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)), "the directory was replaced");
    fs::remove_file(&path).unwrap();
    fs::create_dir(&path).unwrap();
    assert_eq!(Cache::clear(dir.path()).unwrap().files, 1, "clear removes a directory entry");
    assert!(!path.exists());
}

#[cfg(unix)]
#[test]
fn an_unreadable_entry_is_a_recompute_not_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let path = cache.entry_path(KEY).unwrap();
    // A symbolic link to itself cannot be opened (ELOOP), whoever runs the test.
    std::os::unix::fs::symlink(&path, &path).unwrap();
    assert!(corrupt(cache.get(KEY).unwrap()).contains("cannot be examined"));
    put_sample(&cache);
    assert!(matches!(cache.get(KEY).unwrap(), CacheLookup::Hit(_)));
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o644, "shareable");
}

#[test]
fn a_huge_claimed_payload_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let header = Header {
        key: KEY.into(),
        dtype: DTYPE.into(),
        shape: vec![25_000, 1_000_000],
        payload_bytes: 100_000_000_000,
        meta: json!({}),
    };
    let h = serde_json::to_vec(&header).unwrap();
    let mut bytes = MAGIC.to_vec();
    bytes.extend(FORMAT_VERSION.to_le_bytes());
    bytes.extend((h.len() as u32).to_le_bytes());
    bytes.extend(&h);
    let path = cache.entry_path(KEY).unwrap();
    fs::write(&path, &bytes).unwrap();
    // A sparse file of exactly the claimed length (100 GB, no disk used).
    let f = fs::OpenOptions::new().write(true).open(&path).unwrap();
    f.set_len(bytes.len() as u64 + 100_000_000_000 + CHECKSUM_LEN as u64).unwrap();
    drop(f);
    let why = corrupt(cache.get(KEY).unwrap());
    let memory = crate::hj::memory::physical_memory().unwrap_or(u64::MAX);
    if memory < 100_000_000_000 {
        assert!(why.contains("larger than this machine's memory"), "{why}");
        let listed = Cache::list(dir.path()).unwrap();
        assert!(
            listed[0].problem.as_deref().unwrap().contains("memory"),
            "cache list must not call it healthy"
        );
    }
}

#[test]
fn a_non_finite_tube_with_a_valid_checksum_is_corrupt() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::open(dir.path()).unwrap();
    let mut t = tube();
    t.fill(f32::NAN);
    cache.put(KEY, &t.view(), &json!({})).unwrap();
    assert!(corrupt(cache.get(KEY).unwrap()).contains("not finite"));
}

#[test]
fn stale_temporaries_are_reclaimed_and_fresh_ones_kept() {
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join(".tmp-killed");
    let fresh = dir.path().join(".tmp-live");
    fs::write(&old, b"partial").unwrap();
    fs::write(&fresh, b"partial").unwrap();
    let an_hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    File::options().write(true).open(&old).unwrap().set_modified(an_hour_ago).unwrap();
    Cache::open(dir.path()).unwrap();
    assert!(!old.exists(), "a killed writer's file is removed on open");
    assert!(fresh.exists(), "a live writer's file is kept");
}

#[test]
fn the_size_limit_evicts_least_recently_used_entries() {
    let dir = tempfile::tempdir().unwrap();
    let keys = ["aa", "bb", "cc"];
    let cache = Cache::open(dir.path()).unwrap().with_max_bytes(u64::MAX);
    let t = tube();
    for (i, k) in keys.iter().enumerate() {
        cache.put(k, &t.view(), &json!({})).unwrap();
        let when = std::time::SystemTime::now() - std::time::Duration::from_secs(1000 - 100 * i as u64);
        File::options().write(true).open(cache.entry_path(k).unwrap()).unwrap().set_modified(when).unwrap();
    }
    let one = fs::metadata(cache.entry_path("aa").unwrap()).unwrap().len();
    // Using `aa` makes `bb` the least recently used.
    assert!(matches!(cache.get("aa").unwrap(), CacheLookup::Hit(_)));
    let c = cache.clone().with_max_bytes(2 * one).gc(None).unwrap();
    assert_eq!((c.evicted, c.kept_bytes), (1, 2 * one));
    assert!(!cache.entry_path("bb").unwrap().exists());
    assert!(cache.entry_path("aa").unwrap().exists() && cache.entry_path("cc").unwrap().exists());
    // A put beyond the limit keeps the new entry and evicts the oldest other one.
    let small = cache.with_max_bytes(one);
    small.put("dd", &t.view(), &json!({})).unwrap();
    let left: Vec<_> = Cache::list(dir.path()).unwrap().into_iter().map(|e| e.key).collect();
    assert_eq!(left, ["dd"]);
}
