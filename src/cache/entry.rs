//! The format of one cache entry on disk (version [`FORMAT_VERSION`]), its writer and its
//! verifying reader.
//!
//! One file per entry, named `<key>.v<FORMAT_VERSION>.tube` in the cache directory, so an islc
//! with another format version simply never sees an entry of this one (a miss, not an error):
//!
//! ```text
//! offset  size  content
//! 0       8     magic  b"ISLCTUBE"
//! 8       4     format version, u32 little-endian (must equal FORMAT_VERSION)
//! 12      4     header length H, u32 little-endian
//! 16      H     header: UTF-8 JSON {"key", "dtype": "<f4", "shape": [n_times, n_1, ...],
//!               "payload_bytes", "meta": <caller's JSON>}, padded with spaces so that
//!               16 + H is a multiple of 4096 (readers accept any H)
//! 16+H    P     payload: the tube's values, f32 little-endian, C (row-major) order
//! 16+H+P  32    BLAKE3 of every byte before it (magic, version, header, payload)
//! ```
//!
//! Version 1 had the same layout with a SHA-256 checksum; its entries (`*.v1.tube`) are
//! misses for this version and `islc cache list` marks them "format version 1 (this islc
//! reads 2)"; the size limit evicts them like any other entry. BLAKE3 hashes at several GB/s
//! (a writer hashes on all threads, the `rayon` feature; a reader hashes one piece of the
//! payload while the next is read), where SHA-256 over the 2.8 GB of the reference scenario's
//! entries dominated a second run's cache reads.
//!
//! # Reading in place
//! On Linux an entry of at least [`crate::mapped::MIN_BYTES`] whose payload starts at a multiple
//! of 4 (every entry this islc writes: the header is padded to a page) is not read but mapped
//! ([`crate::mapped::Mapping`]): private, copy-on-write, populated from the page cache in
//! 2 MiB pages. The checksum and the finiteness scan run over the mapping, and only once both
//! passed does the mapping become the tube's `Vec` (the global allocator unmaps it when the
//! tube is dropped). On the reference scenario's second run this takes the 3.3 GB of entries
//! from 2.2–3.5 s of reading to 0.7–0.9 s (bench/RESULTS.md). An entry written by an older
//! islc (payload at an odd offset), a small one, or a file system that cannot map is read as
//! before. islc never
//! changes an entry in place (it writes a temporary file and renames it), which is what makes
//! a mapping safe; another program truncating an entry in place while islc runs would crash it
//! (`SIGBUS`).
//!
//! A file whose checksum, length, magic, version, header, dtype, shape or key does not match is
//! reported as [`CacheLookup::Corrupt`] and never returned as data; the caller warns
//! ([`crate::diagnostic::Code::W0501`], see [`corrupt_entry_warning`]) and recomputes, and its
//! [`Cache::put`] then replaces the bad file.
//!

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};

use blake3::Hasher;
use ndarray::{ArrayD, ArrayViewD, IxDyn};
use serde::{Deserialize, Serialize};

use super::CachedTube;

/// Version of the on-disk entry format. Bump it whenever the layout above, the meaning of the
/// values, or anything the key does not cover but the tube depends on changes: old entries
/// then become invisible (their file names carry the old version).
pub const FORMAT_VERSION: u32 = 2;

pub(super) const MAGIC: &[u8; 8] = b"ISLCTUBE";
pub(super) const CHECKSUM_LEN: usize = 32;
/// The writer pads the header so that the payload starts at a multiple of this many bytes: a
/// page, so that a reader can use the mapped file's bytes as the values in place, and put two
/// entries' payloads together page by page ([`crate::mapped::stitch`]).
pub(super) const PAYLOAD_ALIGN: usize = 4096;
/// Largest accepted header; guards against allocating for a garbage length field.
pub(super) const MAX_HEADER: u32 = 1 << 24;
/// Values are streamed through a buffer of this many bytes when writing (large enough for the
/// multi-threaded hash to split it across threads); reads use [`READ_CHUNK`].
pub(super) const CHUNK: usize = 8 << 20;

/// The header stored in every entry (see the module docs).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct Header {
    pub(super) key: String,
    pub(super) dtype: String,
    pub(super) shape: Vec<usize>,
    pub(super) payload_bytes: u64,
    pub(super) meta: serde_json::Value,
}

pub(super) const DTYPE: &str = "<f4";

/// Why [`write`] failed.
pub(super) enum WriteError {
    Io(io::Error),
    MetadataTooLarge,
}

impl From<io::Error> for WriteError {
    fn from(e: io::Error) -> WriteError {
        WriteError::Io(e)
    }
}

/// Writes the entry of `values` (shape `[n_times, n_1, ...]`, at least one axis: the caller
/// checks) under `key` into the empty file `file`, checksum included; not synced.
pub(super) fn write(
    file: &mut File,
    key: &str,
    values: &ArrayViewD<f32>,
    meta: &serde_json::Value,
) -> Result<(), WriteError> {
    let shape = values.shape().to_vec();
    let payload_bytes = (values.len() as u64) * 4;
    let header =
        Header { key: key.to_string(), dtype: DTYPE.into(), shape, payload_bytes, meta: meta.clone() };
    let mut header = serde_json::to_vec(&header).expect("invariant: a header always serializes");
    // Pad the JSON with spaces so that the payload starts at a multiple of PAYLOAD_ALIGN.
    header.resize((16 + header.len()).next_multiple_of(PAYLOAD_ALIGN) - 16, b' ');
    let header_len =
        u32::try_from(header.len()).ok().filter(|&n| n <= MAX_HEADER).ok_or(WriteError::MetadataTooLarge)?;

    // Everything before the payload: magic, format version, header length, header.
    let mut prefix = Vec::with_capacity(16 + header.len());
    prefix.extend_from_slice(MAGIC);
    prefix.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    prefix.extend_from_slice(&header_len.to_le_bytes());
    prefix.extend_from_slice(&header);
    // Contiguous values on a little-endian Unix machine: their memory is the payload,
    // written on all threads; otherwise the values are streamed in order.
    #[cfg(all(unix, target_endian = "little"))]
    let written = match values.as_slice() {
        Some(v) => {
            write_entry_parallel(file, &prefix, bytemuck::cast_slice(v))?;
            true
        }
        None => false,
    };
    #[cfg(not(all(unix, target_endian = "little")))]
    let written = false;
    if !written {
        let mut w = HashingWriter { inner: BufWriter::with_capacity(CHUNK, &mut *file), hash: Hasher::new() };
        w.write_all(&prefix)?;
        let mut buf = Vec::with_capacity(CHUNK);
        for &v in values.iter() {
            buf.extend_from_slice(&v.to_le_bytes());
            if buf.len() >= CHUNK {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        w.write_all(&buf)?;
        let digest = w.hash.finalize();
        w.inner.write_all(digest.as_bytes())?;
        w.inner.flush()?;
    }
    Ok(())
}

pub(super) struct HashingWriter<W: Write> {
    inner: W,
    hash: Hasher,
}

/// Feed `buf` to the hash, on all threads when it is large (BLAKE3's tree mode gives the same
/// digest however the input is split).
pub(super) fn hash_update(hash: &mut Hasher, buf: &[u8]) {
    if buf.len() >= 1 << 20 {
        hash.update_rayon(buf);
    } else {
        hash.update(buf);
    }
}

/// Writes an entry (`prefix`, `payload`, then the BLAKE3 digest of both) into the empty file
/// `file`: the payload hashed and written on all threads at once, each thread writing whole
/// [`CHUNK`]s at their offsets (`pwrite`), so neither the hash nor the page-cache copy of a
/// large tube waits for the other or runs on one core. The bytes are those of the streamed
/// writer, digest included (BLAKE3's tree mode gives the same digest however the input is
/// split).
#[cfg(all(unix, target_endian = "little"))]
pub(super) fn write_entry_parallel(file: &File, prefix: &[u8], payload: &[u8]) -> io::Result<()> {
    use rayon::prelude::*;
    use std::os::unix::fs::FileExt;
    let base = prefix.len() as u64;
    let (digest, written) = rayon::join(
        || {
            let mut hash = Hasher::new();
            hash.update(prefix);
            hash_update(&mut hash, payload);
            hash.finalize()
        },
        || {
            payload
                .par_chunks(CHUNK)
                .enumerate()
                .try_for_each(|(i, c)| file.write_all_at(c, base + (i * CHUNK) as u64))
        },
    );
    written?;
    file.write_all_at(prefix, 0)?;
    file.write_all_at(digest.as_bytes(), base + payload.len() as u64)
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        hash_update(&mut self.hash, &buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

pub(super) enum EntryError {
    Invalid(String),
    Io(io::Error),
}

impl From<io::Error> for EntryError {
    fn from(e: io::Error) -> EntryError {
        EntryError::Io(e)
    }
}

pub(super) fn invalid<T>(reason: impl Into<String>) -> Result<T, EntryError> {
    Err(EntryError::Invalid(reason.into()))
}

/// Reads the fixed part and the header of an entry of `file_len` bytes, feeding every byte
/// read to `hash`; checks magic, version, header and that the shape matches the payload size.
/// Returns the header and its length.
pub(super) fn read_header(
    r: &mut impl Read,
    file_len: u64,
    hash: &mut Hasher,
) -> Result<(Header, u32), EntryError> {
    let mut read_hashed = |r: &mut dyn Read, buf: &mut [u8]| -> io::Result<()> {
        r.read_exact(buf)?;
        hash.update(&*buf);
        Ok(())
    };
    let mut fixed = [0u8; 16];
    read_hashed(r, &mut fixed)?;
    if &fixed[..8] != MAGIC {
        return invalid("not an islc tube cache entry (bad magic bytes)");
    }
    let version = u32::from_le_bytes(fixed[8..12].try_into().expect("invariant: 4 bytes"));
    if version != FORMAT_VERSION {
        return invalid(format!("format version {version} in a file named for version {FORMAT_VERSION}"));
    }
    let header_len = u32::from_le_bytes(fixed[12..16].try_into().expect("invariant: 4 bytes"));
    if header_len > MAX_HEADER || 16 + u64::from(header_len) > file_len {
        return invalid(format!("header length {header_len} does not fit the file ({file_len} bytes)"));
    }
    let mut header = vec![0u8; header_len as usize];
    read_hashed(r, &mut header)?;
    let header: Header = match serde_json::from_slice(&header) {
        Ok(h) => h,
        Err(e) => return invalid(format!("unreadable header: {e}")),
    };
    if header.dtype != DTYPE {
        return invalid(format!("dtype `{}`, expected `{DTYPE}`", header.dtype));
    }
    let count = header.shape.iter().try_fold(1u64, |acc, &n| acc.checked_mul(n as u64));
    if header.shape.is_empty() || count.and_then(|c| c.checked_mul(4)) != Some(header.payload_bytes) {
        return invalid(format!(
            "shape {:?} does not match the payload size {} bytes",
            header.shape, header.payload_bytes
        ));
    }
    Ok((header, header_len))
}

/// Why an entry's sizes cannot be right: the file length does not match the header, or the
/// payload is larger than this machine's memory (a sparse file can claim 100 GB cheaply).
pub(super) fn size_problem(header: &Header, header_len: u32, file_len: u64) -> Option<String> {
    let expected_len = (16 + u64::from(header_len) + CHECKSUM_LEN as u64).checked_add(header.payload_bytes);
    if expected_len != Some(file_len) {
        return Some(format!(
            "the file has {file_len} bytes, expected {} (truncated or extended)",
            expected_len.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string())
        ));
    }
    let memory = crate::hj::memory::physical_memory().unwrap_or(u64::MAX);
    if header.payload_bytes > memory {
        return Some(format!(
            "a payload of {} is larger than this machine's memory ({})",
            crate::hj::memory::human_bytes(header.payload_bytes),
            crate::hj::memory::human_bytes(memory)
        ));
    }
    None
}

/// Bytes of the payload read (on one thread) while the previous ones are hashed and checked
/// for finite values (on the other): small enough to stay in cache between the two.
pub(super) const READ_CHUNK: usize = 1 << 20;

/// Reads and verifies one entry; the values are returned only once the checksum matched.
///
/// The values' buffer comes from the allocator zeroed ([`bytemuck::try_zeroed_vec`]: fresh
/// pages of the operating system, not written by islc), and the payload is read into it in
/// [`READ_CHUNK`] pieces while the previous piece is fed to the hash and scanned for non-finite
/// values ([`read_payload`]): one pass over the payload instead of four (zeroing, reading,
/// hashing, scanning). Nothing leaves this function before the checksum over every byte
/// matched.
pub(super) fn read_entry(file: File, key: &str) -> Result<CachedTube, EntryError> {
    let file_len = file.metadata()?.len();
    let mut r = BufReader::with_capacity(1 << 16, file);
    let mut hash = Hasher::new();
    let (header, header_len) = read_header(&mut r, file_len, &mut hash)?;
    if header.key != key {
        return invalid(format!("entry holds key `{}`", header.key));
    }
    if let Some(problem) = size_problem(&header, header_len, file_len) {
        return invalid(problem);
    }
    let count = (header.payload_bytes / 4) as usize;
    let offset = 16 + header_len as usize;
    #[cfg(all(target_os = "linux", target_endian = "little"))]
    if offset.is_multiple_of(4) && header.payload_bytes >= crate::mapped::MIN_BYTES as u64 {
        // The usual case for an entry written by this islc (its payload starts at a multiple
        // of 64); a failed mapping (a file system without mmap) falls back to reading.
        if let Ok(mapping) = crate::mapped::Mapping::map(r.get_ref(), file_len as usize) {
            return verify_mapped(mapping, header, offset, count, hash);
        }
    }
    // The header was read through the buffer; the payload is read straight from the file.
    r.seek(io::SeekFrom::Start(offset as u64))?;
    let mut file = r.into_inner();
    let Ok(mut values) = bytemuck::try_zeroed_vec::<f32>(count) else {
        return invalid(format!("a payload of {} bytes cannot be allocated", header.payload_bytes));
    };
    let finite = read_payload(&mut file, bytemuck::cast_slice_mut(&mut values), &mut hash)?;
    let mut stored = [0u8; CHECKSUM_LEN];
    file.read_exact(&mut stored)?;
    if hash.finalize() != blake3::Hash::from_bytes(stored) {
        return invalid("checksum mismatch (the entry was modified or damaged)");
    }
    if cfg!(target_endian = "big") {
        values.iter_mut().for_each(|v| *v = f32::from_bits(u32::from_le(v.to_bits())));
    }
    // A well-checksummed entry can still hold garbage (written by something else, or by a bug):
    // a NaN value function would silently turn every verdict.
    if !finite && let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return invalid(format!("value {i} of the tube is not finite ({})", values[i]));
    }
    let values = ArrayD::from_shape_vec(IxDyn(&header.shape), values)
        .map_err(|e| EntryError::Invalid(format!("shape error: {e}")))?;
    Ok(CachedTube { values, meta: header.meta })
}

/// Verifies an entry mapped whole ([`crate::mapped`]): its payload of `count` values at byte
/// `offset` is fed to `hash` (which has seen every byte before it) and scanned for non-finite
/// values in [`MAPPED_PIECE`] pieces, each hashed on all threads and then scanned while it is
/// still in the cache; the stored checksum is compared; only then does the mapping become the
/// tube's values.
#[cfg(all(target_os = "linux", target_endian = "little"))]
pub(super) fn verify_mapped(
    mapping: crate::mapped::Mapping,
    header: Header,
    offset: usize,
    count: usize,
    mut hash: Hasher,
) -> Result<CachedTube, EntryError> {
    use rayon::prelude::*;
    let bytes = mapping.bytes();
    let payload = &bytes[offset..offset + count * 4];
    let mut finite = true;
    for piece in payload.chunks(MAPPED_PIECE) {
        hash.update_rayon(piece);
        finite &= piece.par_chunks(1 << 16).map(all_finite).reduce(|| true, |a, b| a & b);
    }
    let stored = &bytes[offset + count * 4..];
    if stored.len() != CHECKSUM_LEN
        || hash.finalize() != blake3::Hash::from_bytes(stored.try_into().expect("32 bytes"))
    {
        return invalid("checksum mismatch (the entry was modified or damaged)");
    }
    if !finite {
        let values: &[f32] = bytemuck::cast_slice(payload);
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return invalid(format!("value {i} of the tube is not finite ({})", values[i]));
        }
    }
    // More mapped tubes alive than the allocator's table holds: copy this one out.
    let values = mapping.into_vec(offset, count).unwrap_or_else(|mapping| {
        bytemuck::cast_slice(&mapping.bytes()[offset..offset + count * 4]).to_vec()
    });
    let values = ArrayD::from_shape_vec(IxDyn(&header.shape), values)
        .map_err(|e| EntryError::Invalid(format!("shape error: {e}")))?;
    Ok(CachedTube { values, meta: header.meta })
}

/// Bytes of a mapped payload hashed, then scanned for finite values, at a time: small enough
/// to be scanned from the last-level cache after the hash read it, large enough for the hash
/// to split across threads.
#[cfg_attr(not(all(target_os = "linux", target_endian = "little")), allow(dead_code))]
pub(super) const MAPPED_PIECE: usize = 8 << 20;

/// Fills `payload` from `r` and feeds it, in order, to `hash`; returns whether every value
/// (little-endian f32) is finite. Piece `i + 1` is read while piece `i` is hashed and scanned
/// (two threads of the rayon pool), so the read (the copy out of the page cache, and the page
/// faults of a fresh buffer) overlaps the hash. On an error the payload is partly filled and
/// `hash` incomplete: the caller discards both.
pub(super) fn read_payload(
    r: &mut (impl Read + Send),
    payload: &mut [u8],
    hash: &mut Hasher,
) -> io::Result<bool> {
    let mut pieces = payload.chunks_mut(READ_CHUNK);
    let Some(mut current) = pieces.next() else { return Ok(true) };
    r.read_exact(current)?;
    let mut finite = true;
    loop {
        let next = pieces.next();
        let (read, ()) = rayon::join(
            || next.map(|n| r.read_exact(n).map(|()| n)).transpose(),
            || {
                hash.update(current);
                finite &= all_finite(current);
            },
        );
        match read? {
            Some(n) => current = n,
            None => return Ok(finite),
        }
    }
}

/// Whether every little-endian f32 in `bytes` (a whole number of values) is finite: its
/// exponent bits are not all ones. Branch-free, so the scan vectorises.
pub(super) fn all_finite(bytes: &[u8]) -> bool {
    const EXPONENT: u32 = 0x7f80_0000;
    bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) & EXPONENT)
        .fold(true, |ok, e| ok & (e != EXPONENT))
}
