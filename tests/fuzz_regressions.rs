//! Replays every input of `fuzz/regressions/<target>/` (crashes found by the fuzz targets, kept
//! after the fix) and of the committed corpora `fuzz/corpus/<target>/` through the same property
//! functions the cargo-fuzz targets run (`fuzz/src/checks.rs`, compiled here), so they stay in
//! `cargo test` without nightly. A property violation is a panic, which fails the test and names
//! the file.

#[path = "../fuzz/src/checks.rs"]
mod checks;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// libFuzzer reports an allocation above its limit (`-malloc_limit_mb`, default = the RSS limit)
/// as a crash ("out-of-memory (malloc(4278190078))"); the normal test harness has no such limit,
/// so the replay records the largest single allocation request itself.
struct LargestAllocation;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only records the size.
unsafe impl GlobalAlloc for LargestAllocation {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: LargestAllocation = LargestAllocation;

fn replay(target: &str, check: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut n = 0;
    for dir in ["regressions", "corpus"] {
        let Ok(entries) = std::fs::read_dir(root.join(dir).join(target)) else {
            continue;
        };
        let mut files: Vec<_> = entries.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        files.sort();
        for f in files.iter().filter(|f| f.is_file()) {
            let data = std::fs::read(f).unwrap();
            let r = std::panic::catch_unwind(|| check(&data));
            assert!(
                r.is_ok(),
                "{}: the property failed (see the panic above)",
                f.display()
            );
            n += 1;
        }
    }
    assert!(n > 0, "no inputs for {target}");
}

#[test]
fn scenario_inputs() {
    replay("scenario", checks::scenario);
}

#[test]
fn allocator_inputs() {
    replay("allocator", checks::allocator);
}

#[test]
fn log_reader_inputs() {
    replay("log_reader", checks::log_reader);
}

/// The reader must not ask for memory the input cannot hold: a 64-byte file whose MCAP header
/// claims a 4 GB string (`fuzz/regressions/log_reader/mcap-header-string-length-4gb`, found by
/// the `log_reader` target as an out-of-memory) made the `mcap` crate reserve 4,278,190,078 bytes
/// before reading. Bound: 64 MiB, or 16 × the input, whichever is larger (a zstd chunk of a real
/// log decompresses to at most its recorded uncompressed size, which the writer keeps ≈ 1 MiB).
#[test]
fn log_reader_allocations_are_bounded_by_the_input() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/log_reader");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .collect();
    files.sort();
    let mut failures = Vec::new();
    for f in files
        .iter()
        .filter(|f| f.is_file() && !f.ends_with(".gitkeep"))
    {
        let data = std::fs::read(f).unwrap();
        LARGEST.store(0, Ordering::Relaxed);
        let _ = std::hint::black_box(smqt_sim::mcap_log::read_log_bytes(&data));
        let largest = LARGEST.load(Ordering::Relaxed);
        let bound = (64 << 20).max(16 * data.len());
        if largest > bound {
            failures.push(format!(
                "{}: asked for {largest} bytes (bound {bound})",
                f.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
