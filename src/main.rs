/// The system allocator, which also frees the cache's file-backed tubes (`islc::mapped`): cache
/// entries are then mapped from the page cache instead of read.
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

fn main() {
    islc::cli::main();
}
