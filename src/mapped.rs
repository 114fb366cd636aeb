//! File-backed `Vec<f32>`: a cache entry's payload mapped from the page cache instead of read
//! into fresh memory. The second of the two modules of islc with `unsafe` code (the other is
//! [`crate::hj::dispatch`]); Linux only.
//!
//! # Why
//! Reading a 468 MB tube costs ≈ 0.15 s of page faults on fresh anonymous memory (114 Ki 4 KiB
//! pages, each zeroed by the kernel) plus ≈ 0.08 s of copying out of the page cache, before
//! the checksum is even computed. The page cache already holds the file, and on this kernel in
//! 2 MiB folios: a private mapping of the whole file, at an address aligned like the file's
//! offsets, is populated with one page-table entry per 2 MiB (≈ 0.5 ms per entry instead of
//! 0.2 s), and hashing it reads the page cache in place. The mapping is populated read-only
//! (a writable private mapping is populated 4 KiB at a time) and then made writable: a write
//! copies only the 4 KiB page it touches (copy-on-write), so the value stays an ordinary mutable
//! `Vec<f32>` and the file is never changed.
//!
//! # How a mapping becomes a `Vec`
//! [`Mapping::into_vec`] hands the payload's pointer to `Vec::from_raw_parts` after recording
//! the mapping in a small table. islc's global allocator ([`Allocator`], the system allocator
//! otherwise) looks every deallocation or reallocation of [`MIN_BYTES`] or more up in that
//! table: a mapped block is unmapped (or, to grow or shrink it, copied into a block of the
//! system allocator first), any other goes to the system allocator. The library does not install
//! that allocator (an embedder keeps its own): a program opts in with
//! `#[global_allocator] static A: islc::mapped::Allocator = islc::mapped::Allocator;`, and where
//! it has not ([`installed`]), nothing is mapped. So the `Vec` may be dropped,
//! grown, shrunk or turned into an `ndarray` array like any other; only where it lives differs.
//!
//! [`stitch`] puts a cached online segment over a cached offline tube the same way: the
//! segment's pages are moved (`mremap`) in front of a fresh mapping of the offline entry's
//! tail, which is compared with the offline tube in memory before it is used, and only the one
//! page where the two meet is copied. (Copying instead costs a whole tube's page faults.)
//!
//! # Safety
//! - Every pointer in the table is the start of a payload inside a live mapping that this
//!   module created; it is removed from the table in the same critical section that unmaps it,
//!   so a block is unmapped at most once, and never handed to the system allocator.
//! - The allocator itself never allocates (the table is a fixed array behind a `Mutex`), so it
//!   cannot re-enter itself.
//! - The mapping is private: writes through the `Vec` never reach the file, and the file's
//!   replacement by the cache's writer (a rename onto the entry's name) leaves the mapped inode
//!   as it was. What no mapping can guard against is another program *truncating* an entry
//!   in place while islc runs (the next access to a vanished page is `SIGBUS`) or writing into
//!   it in place (pages not yet copied would show the new bytes after the checksum was checked).
//!   islc itself never does either (its entries are written once, to a temporary file, and
//!   renamed); a shared cache directory must be written only by islc.

#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::fs::File;
use std::io;
use std::os::fd::AsRawFd;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Smallest payload mapped (a smaller one is read). Allocations below it are never looked up.
pub const MIN_BYTES: usize = 1 << 20;
/// Mapped blocks alive at once (a verify run holds a dozen); beyond it, payloads are read.
const SLOTS: usize = 256;
/// The page-table granularity the mapping is aligned to (a PMD: 2 MiB on x86-64 and arm64).
const HUGE: usize = 2 << 20;

#[derive(Clone, Copy)]
struct Region {
    /// The payload's address (what the `Vec` holds); 0 = free slot.
    ptr: usize,
    /// The mapping's start and length.
    base: usize,
    len: usize,
    /// The mapped file (open, so that [`stitch`] can map more of it), or -1. The file is mapped
    /// from offset 0 at `base`.
    fd: i32,
}

const FREE: Region = Region { ptr: 0, base: 0, len: 0, fd: -1 };

static REGIONS: Mutex<[Region; SLOTS]> = Mutex::new([FREE; SLOTS]);
/// Number of occupied slots: lets a large deallocation skip the lock while nothing is mapped.
static LIVE: AtomicUsize = AtomicUsize::new(0);

fn regions() -> std::sync::MutexGuard<'static, [Region; SLOTS]> {
    // Nothing panics while the lock is held; a poisoned lock still holds a consistent table.
    REGIONS.lock().unwrap_or_else(|e| e.into_inner())
}

/// islc's global allocator: the system allocator, except for blocks [`Mapping::into_vec`]
/// created (see the module documentation).
pub struct Allocator;

/// Large allocations (of [`MIN_BYTES`] or more) that [`Allocator`] has served: it counts them
/// only when it is the program's global allocator.
static SERVED: AtomicUsize = AtomicUsize::new(0);

/// Whether [`Allocator`] is the program's global allocator, so that a mapped block handed out
/// as a `Vec` will be unmapped rather than given to the system allocator. The library does not
/// install it: a program does (`islc`'s binary and its Python extension do), and in any other
/// program [`Mapping::map`] refuses, so cache entries are read into memory instead. Found once,
/// by one large allocation that only this allocator would count.
pub fn installed() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        let before = SERVED.load(Ordering::Acquire);
        let probe: Vec<u8> = std::hint::black_box(Vec::with_capacity(MIN_BYTES));
        drop(probe);
        SERVED.load(Ordering::Acquire) > before
    })
}

// SAFETY: every block not in the table is passed to `System` with the layout it was allocated
// with; a block in the table is a mapping of at least its layout's size (see `into_vec`).
unsafe impl GlobalAlloc for Allocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() >= MIN_BYTES {
            SERVED.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is `System`'s.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() >= MIN_BYTES {
            SERVED.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if layout.size() >= MIN_BYTES && LIVE.load(Ordering::Acquire) > 0 {
            let mut table = regions();
            if let Some(slot) = table.iter_mut().find(|r| r.ptr == ptr as usize) {
                let r = std::mem::replace(slot, FREE);
                LIVE.fetch_sub(1, Ordering::Release);
                drop(table);
                // SAFETY: `r` is a live mapping of ours (module doc); it was just removed from
                // the table, so no one else unmaps it.
                unsafe { release(r) };
                return;
            }
        }
        // SAFETY: not ours, so `System` allocated it with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if layout.size() >= MIN_BYTES && LIVE.load(Ordering::Acquire) > 0 {
            let mapped = regions().iter().any(|r| r.ptr == ptr as usize);
            if mapped {
                let Ok(new_layout) = Layout::from_size_align(new_size, layout.align()) else {
                    return std::ptr::null_mut();
                };
                // SAFETY: a fresh block of `System`; `new_size` is nonzero (the caller's contract).
                let new = unsafe { System.alloc(new_layout) };
                if !new.is_null() {
                    // SAFETY: both blocks hold at least the smaller size and do not overlap;
                    // `dealloc` then unmaps the old one (it is in the table).
                    unsafe {
                        std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                }
                return new;
            }
        }
        // SAFETY: not ours, so `System` allocated it with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Reserves `len` bytes of address space (no access, no memory behind it) and returns its start;
/// the caller maps into it with `MAP_FIXED` and unmaps what it does not use.
fn reserve_space(len: usize) -> io::Result<usize> {
    // SAFETY: a fresh anonymous mapping somewhere the kernel chooses.
    let r = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_NONE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS | libc::MAP_NORESERVE,
            -1,
            0,
        )
    };
    if r == libc::MAP_FAILED { Err(io::Error::last_os_error()) } else { Ok(r as usize) }
}

/// Unmaps a region taken out of the table and closes its file.
///
/// # Safety
/// As for [`unmap`]; `r.fd` is ours to close.
unsafe fn release(r: Region) {
    // SAFETY: the caller's contract.
    unsafe {
        unmap(r.base, r.len);
        if r.fd >= 0 {
            libc::close(r.fd);
        }
    }
}

/// Unmaps `len` bytes at `base`.
///
/// # Safety
/// `base..base + len` is a mapping of this module that nothing refers to any more.
unsafe fn unmap(base: usize, len: usize) {
    // SAFETY: the caller's contract; munmap of our own mapping cannot fail but for bad
    // arguments, which would be a bug here, not a state to recover from.
    let rc = unsafe { libc::munmap(base as *mut libc::c_void, len) };
    debug_assert_eq!(rc, 0, "munmap of a mapping of ours failed");
}

/// A whole file mapped privately, populated, and writable copy-on-write.
pub struct Mapping {
    base: *mut u8,
    len: usize,
    /// The file, kept open for [`stitch`].
    file: Option<File>,
}

// SAFETY: the mapping is plain memory owned by this value alone.
unsafe impl Send for Mapping {}

impl Mapping {
    /// Maps the first `len` bytes of `file` (its length when it was opened; `len > 0`).
    ///
    /// The address is aligned to [`HUGE`], so the page cache's 2 MiB folios are mapped whole;
    /// every page is mapped before this returns (`MAP_POPULATE`), read-only, and the mapping
    /// is then made writable (copy-on-write, so the file never changes).
    pub fn map(file: &File, len: usize) -> io::Result<Mapping> {
        if !installed() {
            return Err(io::Error::other("islc's allocator is not the program's global allocator"));
        }
        if len == 0 {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, "an empty file is not mapped"));
        }
        let reserve = len.checked_add(HUGE).ok_or_else(|| io::Error::other("file too large to map"))?;
        // SAFETY: a fresh anonymous reservation (no access); only our own ranges are changed
        // below, and on every error path what was mapped is unmapped again.
        unsafe {
            let start = reserve_space(reserve)?;
            let aligned = start.next_multiple_of(HUGE);
            let page = page_size();
            let end = (aligned + len).next_multiple_of(page);
            // Give back the reservation's unused head and tail; the file mapping replaces the rest.
            if aligned > start {
                unmap(start, aligned - start);
            }
            if start + reserve > end {
                unmap(end, start + reserve - end);
            }
            let m = libc::mmap(
                aligned as *mut libc::c_void,
                len,
                libc::PROT_READ,
                libc::MAP_PRIVATE | libc::MAP_FIXED | libc::MAP_POPULATE,
                file.as_raw_fd(),
                0,
            );
            if m == libc::MAP_FAILED {
                let e = io::Error::last_os_error();
                unmap(aligned, end - aligned);
                return Err(e);
            }
            let mapping = Mapping { base: m.cast(), len, file: file.try_clone().ok() };
            if libc::mprotect(m, len, libc::PROT_READ | libc::PROT_WRITE) != 0 {
                return Err(io::Error::last_os_error());
            }
            Ok(mapping)
        }
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        // SAFETY: `len` bytes are mapped at `base` for as long as `self` lives.
        unsafe { std::slice::from_raw_parts(self.base, self.len) }
    }

    /// The `count` f32 values at byte `offset` as a `Vec`, which from now on owns the mapping
    /// (module doc). `Err(self)` when they do not fit, `offset` is not a multiple of 4, the
    /// values are fewer than [`MIN_BYTES`] or the table is full: the caller then reads them.
    pub fn into_vec(self, offset: usize, count: usize) -> Result<Vec<f32>, Mapping> {
        let bytes = count.checked_mul(4);
        let fits =
            bytes.is_some_and(|b| b >= MIN_BYTES && offset.checked_add(b).is_some_and(|e| e <= self.len));
        if !fits || !offset.is_multiple_of(4) {
            return Err(self);
        }
        let ptr = self.base.wrapping_add(offset);
        let mut table = regions();
        let Some(slot) = table.iter_mut().find(|r| r.ptr == 0) else { return Err(self) };
        let mut this = std::mem::ManuallyDrop::new(self);
        let fd = this.file.take().map_or(-1, std::os::fd::IntoRawFd::into_raw_fd);
        *slot = Region { ptr: ptr as usize, base: this.base as usize, len: this.len, fd };
        LIVE.fetch_add(1, Ordering::Release);
        drop(table);
        // SAFETY: `ptr` is 4-aligned, `count` f32 fit in the writable mapping, and the block is
        // in the table, so the global allocator unmaps it when the `Vec` frees it with the
        // layout of `count` f32 (at least MIN_BYTES, so it is looked up).
        Ok(unsafe { Vec::from_raw_parts(ptr.cast::<f32>(), count, count) })
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: ours, and not in the table (`into_vec` does not drop `self`); the file
        // closes itself.
        unsafe { unmap(self.base as usize, self.len) };
    }
}

/// `head` followed by `full[head.len()..]`, as one `Vec` of `full.len()` values, built from
/// mappings instead of copies where both are mapped cache payloads: `head`'s pages are moved
/// (`mremap`, so whatever was written to them stays), `full`'s tail is mapped again from its
/// file and compared with `full` (so a tube written to since it was read is never replaced by
/// the file's bytes), and only the one page where the two meet is copied. `Err(head)`, with
/// `head` unchanged, where that does not apply (either is not mapped, their payloads do not
/// start at the same offset within a page, `head` is longer, the tail differs from its file,
/// or a system call fails): the caller then copies.
pub fn stitch(head: Vec<f32>, full: &[f32]) -> Result<Vec<f32>, Vec<f32>> {
    let page = page_size();
    let find = |p: usize| regions().iter().find(|r| r.ptr == p).copied();
    let (Some(h), Some(f)) = (find(head.as_ptr() as usize), find(full.as_ptr() as usize)) else {
        return Err(head);
    };
    let (o_h, o_f) = (h.ptr - h.base, f.ptr - f.base);
    if f.fd < 0 || o_h % page != o_f % page || head.len() > full.len() || head.len() != head.capacity() {
        return Err(head);
    }
    let r = o_h % page;
    let (head_bytes, full_bytes) = (head.len() * 4, full.len() * 4);
    // The new mapping starts at S, where payload byte i lies at S + r + i: bytes [0, k) of it
    // are `head`'s pages, [k, k + page) the meeting page when `head` ends inside one, the rest
    // `full`'s file.
    let total = (r + full_bytes).next_multiple_of(page);
    let k = (r + head_bytes) / page * page;
    let tail_at = if (r + head_bytes).is_multiple_of(page) { k } else { k + page };
    let Some(reserve) = total.checked_add(HUGE) else { return Err(head) };
    // SAFETY: every range changed below is either inside the fresh reservation or `head`'s
    // own mapping, which this function owns (it holds the `Vec`); on every failure before
    // `head`'s pages move, only the reservation is unmapped and `head` is returned intact.
    unsafe {
        let Ok(start) = reserve_space(reserve) else { return Err(head) };
        // S ≡ the head's page-aligned file offset (mod 2 MiB), so 2 MiB folios stay whole.
        let want = (o_h - r) % HUGE;
        let s_addr = start + (want + HUGE - start % HUGE) % HUGE;
        let fail = |head: Vec<f32>| {
            unmap(start, reserve);
            Err(head)
        };
        // The tail, from `full`'s file, compared with `full` before anything else changes.
        if tail_at < total {
            let m = libc::mmap(
                (s_addr + tail_at) as *mut libc::c_void,
                total - tail_at,
                libc::PROT_READ,
                libc::MAP_PRIVATE | libc::MAP_FIXED | libc::MAP_POPULATE,
                f.fd,
                (o_f - r + tail_at) as libc::off_t,
            );
            if m == libc::MAP_FAILED {
                return fail(head);
            }
            let mapped = std::slice::from_raw_parts(m as *const u8, full_bytes + r - tail_at);
            let wanted = &bytemuck_bytes(full)[tail_at - r..];
            if mapped != wanted {
                return fail(head);
            }
        }
        // The meeting page: `head`'s last bytes, then `full`'s.
        if tail_at > k {
            let m = libc::mmap(
                (s_addr + k) as *mut libc::c_void,
                page,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS | libc::MAP_FIXED,
                -1,
                0,
            );
            if m == libc::MAP_FAILED {
                return fail(head);
            }
            let dst = std::slice::from_raw_parts_mut(m as *mut u8, page);
            let from = k - r; // payload index of the page's first byte (k ≥ page > r)
            let split = head_bytes - from;
            dst[..split].copy_from_slice(&bytemuck_bytes(&head)[from..]);
            let end = (from + page).min(full_bytes);
            dst[split..end - from].copy_from_slice(&bytemuck_bytes(full)[head_bytes..end]);
        }
        // `head`'s pages move into place; from here on `head`'s old mapping is released.
        if k > 0 {
            let old = h.base + o_h - r;
            let m = libc::mremap(
                old as *mut libc::c_void,
                k,
                k,
                libc::MREMAP_MAYMOVE | libc::MREMAP_FIXED,
                s_addr as *mut libc::c_void,
            );
            if m == libc::MAP_FAILED {
                return fail(head);
            }
        }
        if libc::mprotect(s_addr as *mut libc::c_void, total, libc::PROT_READ | libc::PROT_WRITE) != 0 {
            // The head's pages are here now: give them back to a Vec by copying out.
            let mut out = full.to_vec();
            out[..head.len()]
                .copy_from_slice(std::slice::from_raw_parts((s_addr + r) as *const f32, head.len()));
            forget_region(head);
            unmap(start, reserve);
            return Ok(out);
        }
        // The reservation's head and tail beyond [S, S + total) go back.
        if s_addr > start {
            unmap(start, s_addr - start);
        }
        if start + reserve > s_addr + total {
            unmap(s_addr + total, start + reserve - s_addr - total);
        }
        let ptr = s_addr + r;
        forget_region(head);
        let mut table = regions();
        match table.iter_mut().find(|x| x.ptr == 0) {
            Some(slot) => {
                *slot = Region { ptr, base: s_addr, len: total, fd: -1 };
                LIVE.fetch_add(1, Ordering::Release);
                drop(table);
                Ok(Vec::from_raw_parts(ptr as *mut f32, full.len(), full.len()))
            }
            None => {
                // Cannot happen (`head`'s slot was just freed), but stay correct: copy out.
                drop(table);
                let out = std::slice::from_raw_parts(ptr as *const f32, full.len()).to_vec();
                unmap(s_addr, total);
                Ok(out)
            }
        }
    }
}

/// Releases a mapped `Vec`'s table entry and mapping without touching ranges that were moved
/// out of it (unmapping a hole is a no-op).
///
/// # Safety
/// `v` is a mapped block (in the table).
unsafe fn forget_region(v: Vec<f32>) {
    let v = std::mem::ManuallyDrop::new(v);
    let p = v.as_ptr() as usize;
    let mut table = regions();
    if let Some(slot) = table.iter_mut().find(|r| r.ptr == p) {
        let r = std::mem::replace(slot, FREE);
        LIVE.fetch_sub(1, Ordering::Release);
        drop(table);
        // SAFETY: the caller's contract; what was moved out is no longer mapped here.
        unsafe { release(r) };
    }
}

fn bytemuck_bytes(v: &[f32]) -> &[u8] {
    bytemuck::cast_slice(v)
}

fn page_size() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    usize::try_from(n).ok().filter(|&n| n > 0).unwrap_or(4096)
}

/// Whether `ptr` is the start of a mapped block (a `Vec` from [`Mapping::into_vec`]).
pub fn is_mapped(ptr: *const f32) -> bool {
    LIVE.load(Ordering::Acquire) > 0 && regions().iter().any(|r| r.ptr == ptr as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn file_with(values: &[f32], offset: usize) -> File {
        let mut f = tempfile::tempfile().unwrap();
        f.write_all(&vec![7u8; offset]).unwrap();
        for v in values {
            f.write_all(&v.to_le_bytes()).unwrap();
        }
        f.write_all(b"tail").unwrap();
        f.flush().unwrap();
        f
    }

    #[test]
    fn a_mapped_vec_holds_the_file_and_is_freed_grown_and_written_like_any_other() {
        let n = (3 << 20) / 4 + 5; // more than MIN_BYTES, not a whole number of pages
        let values: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 7.0).collect();
        let f = file_with(&values, 64);
        let len = f.metadata().unwrap().len() as usize;
        let m = Mapping::map(&f, len).unwrap();
        assert_eq!(m.base as usize % HUGE, 0, "aligned to the folio size");
        assert_eq!(&m.bytes()[..64], &[7u8; 64][..]);
        let mut v = m.into_vec(64, n).unwrap_or_else(|_| panic!("maps"));
        let first = v.as_ptr();
        assert!(is_mapped(first));
        assert_eq!(v, values);
        // Copy-on-write: the Vec changes, the file does not.
        v[0] = 42.0;
        v[n - 1] = -1.0;
        let again = Mapping::map(&f, len).unwrap();
        assert_eq!(&again.bytes()[64..68], &values[0].to_le_bytes());
        drop(again);
        // Growing copies into the system allocator's memory and unmaps the mapping.
        v.push(9.0);
        assert!(!is_mapped(first) && !is_mapped(v.as_ptr()), "grown into the system allocator's memory");
        assert_eq!(v.len(), n + 1);
        assert_eq!((v[0], v[1], v[n - 1], v[n]), (42.0, values[1], -1.0, 9.0));
        let w = Mapping::map(&f, len).unwrap().into_vec(64, n).unwrap_or_else(|_| panic!("maps"));
        let mut shrunk = w;
        let second = shrunk.as_ptr();
        shrunk.truncate(10);
        shrunk.shrink_to_fit();
        assert!(!is_mapped(second));
        assert_eq!(shrunk, values[..10]);
        drop((v, shrunk));
        let a = ndarray::Array1::from_vec(
            Mapping::map(&f, len).unwrap().into_vec(64, n).unwrap_or_else(|_| panic!("maps")),
        );
        let third = a.as_ptr();
        assert!(is_mapped(third));
        assert_eq!(a[n - 1], values[n - 1]);
        drop(a);
        assert!(!is_mapped(third), "dropping the array unmapped it");
    }

    /// `values` written at byte `offset` of a file, mapped and adopted.
    fn mapped_vec(values: &[f32], offset: usize) -> Vec<f32> {
        let f = file_with(values, offset);
        let len = f.metadata().unwrap().len() as usize;
        Mapping::map(&f, len).unwrap().into_vec(offset, values.len()).unwrap_or_else(|_| panic!("maps"))
    }

    fn reference(head: &[f32], full: &[f32]) -> Vec<f32> {
        let mut want = full.to_vec();
        want[..head.len()].copy_from_slice(head);
        want
    }

    #[test]
    fn stitching_puts_a_head_over_a_tube_exactly_for_every_end_of_the_head() {
        let page = page_size();
        let n = (3 << 20) / 4 + 123;
        let full: Vec<f32> = (0..n).map(|i| i as f32).collect();
        for offset in [4096, 4096 + 64] {
            let full_m = mapped_vec(&full, offset);
            // Heads ending on a page boundary, one value before and after it, and mid-page.
            let on_page = ((2 << 20) + 3 * page - offset % page) / 4;
            for len in [on_page, on_page - 1, on_page + 1, on_page + 517, n - 1, n, MIN_BYTES / 4] {
                let head: Vec<f32> = (0..len).map(|i| -(i as f32) - 0.5).collect();
                let mut head_m = mapped_vec(&head, offset);
                // A write to the head before stitching is kept (its pages move, they are not
                // mapped again from the file), at its start and in its last page.
                head_m[0] = 1e9;
                head_m[len - 1] = 2e9;
                let mut want_head = head.clone();
                want_head[0] = 1e9;
                want_head[len - 1] = 2e9;
                let got = stitch(head_m, &full_m)
                    .unwrap_or_else(|_| panic!("stitches: offset {offset}, len {len}"));
                assert!(is_mapped(got.as_ptr()));
                assert_eq!(got, reference(&want_head, &full), "offset {offset}, len {len}");
                let mut got = got;
                got[n - 1] = 5.0; // copy-on-write, the file and `full_m` stay
                assert_eq!(full_m[n - 1], full[n - 1]);
                got.push(1.0);
                assert_eq!(got[n], 1.0);
            }
            assert_eq!(full_m, full);
        }
    }

    #[test]
    fn stitching_refuses_what_it_cannot_do_exactly_and_hands_the_head_back() {
        let n = (3 << 20) / 4;
        let full: Vec<f32> = (0..n).map(|i| i as f32).collect();
        let head: Vec<f32> = vec![-1.0; n / 2];
        // The tube's tail was written to since it was read: its file no longer holds it.
        let mut full_m = mapped_vec(&full, 4096);
        full_m[n - 10] = 0.25;
        let back = stitch(mapped_vec(&head, 4096), &full_m).expect_err("tail differs from its file");
        assert!(is_mapped(back.as_ptr()) && back == head);
        // ... but a write inside the head's part does not matter.
        full_m[n - 10] = full[n - 10];
        full_m[3] = 0.25;
        let got = stitch(back, &full_m).unwrap_or_else(|_| panic!("stitches"));
        assert_eq!(got, reference(&head, &full));
        // Payloads at different offsets within a page, an unmapped tube, a longer head.
        let back = stitch(mapped_vec(&head, 4096 + 64), &mapped_vec(&full, 4096)).expect_err("offsets");
        assert_eq!(back, head);
        let back = stitch(back, &full).expect_err("tube not mapped");
        assert_eq!(back, head);
        let back = stitch(head.clone(), &mapped_vec(&full, 4096)).expect_err("head not mapped");
        assert_eq!(back, head);
        let long = mapped_vec(&full, 4096);
        let short = mapped_vec(&head, 4096);
        let back = stitch(long, &short).expect_err("head longer than the tube");
        assert_eq!(back, full);
    }

    #[test]
    fn a_payload_that_does_not_fit_is_handed_back() {
        let n = (2 << 20) / 4;
        let values = vec![1.0f32; n];
        let f = file_with(&values, 8);
        let len = f.metadata().unwrap().len() as usize;
        let m = Mapping::map(&f, len).unwrap();
        let m = m.into_vec(6, n).expect_err("misaligned offset");
        let m = m.into_vec(8, n + 2).expect_err("beyond the file");
        let m = m.into_vec(8, 16).expect_err("too small to map");
        assert!(m.into_vec(8, n).is_ok());
        assert!(Mapping::map(&tempfile::tempfile().unwrap(), 0).is_err());
    }
}
