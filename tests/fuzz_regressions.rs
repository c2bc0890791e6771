//! Replays every input of `fuzz/regressions/<target>/` (crashes found by the fuzz targets, kept
//! after the fix) and of the committed corpora `fuzz/corpus/<target>/` through the same property
//! functions the cargo-fuzz targets run (`fuzz/src/checks.rs`, compiled here), so they stay in
//! `cargo test` without nightly. A property violation is a panic, which fails the test and names
//! the file.

#[path = "../fuzz/src/checks.rs"]
mod checks;
#[path = "../fuzz/src/flight_check.rs"]
mod flight_check;
#[path = "../fuzz/src/study_check.rs"]
mod study_check;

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

fn replay(target: &str, dirs: &[&str], check: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut n = 0;
    for dir in dirs {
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
    replay("scenario", &["regressions", "corpus"], checks::scenario);
}

#[test]
fn study_inputs() {
    replay("study", &["regressions", "corpus"], study_check::study);
}

#[test]
fn allocator_inputs() {
    replay("allocator", &["regressions", "corpus"], checks::allocator);
}

// flight files (`smqt fly`, issue #24): fuzz/corpus/flight/ holds the flight files of the docs
// and tests and hostile ones
#[test]
fn flight_inputs() {
    replay("flight", &["regressions", "corpus"], flight_check::flight);
}

#[test]
fn log_reader_inputs() {
    // the regressions abort the process (see below): they are replayed in child processes
    replay("log_reader", &["corpus"], checks::log_reader);
}

/// The reader must not ask for memory the input cannot hold. Found by the `log_reader` target
/// (`fuzz/regressions/log_reader/`): `mcap-header-string-length-4gb`, a 64-byte file whose MCAP
/// header claims a 4 GB string (the `mcap` crate reserves 4,278,190,078 bytes before reading:
/// libFuzzer's out-of-memory), and `mcap-chunk-uncompressed-size-6.7e15`, a chunk claiming
/// 6.7e15 uncompressed bytes (`mcap`'s `decompress_inner` reserves them: the allocation fails and
/// the process aborts, so each file is replayed in a child process); and
/// `mcap-linear-reader-543-add-overflow` (a cut last record claiming nearly 2^64 bytes: the reader
/// adds it to its header size), fixed by `guard.rs` bounding a cut record too; and
/// `mcap-cut-chunk-uncompressed-size-2.6e13` and `mcap-capacity-overflow-panic` (a record inside
/// a cut last chunk's decompressed prefix claiming 2.6e13 or 1.5e19 bytes, which the reader
/// reserves), fixed by the guard walking the records of that prefix. Bound per allocation: 64 MiB or 16 × the input, whichever is larger; a
/// panic in the child fails it as well.
#[test]
fn log_reader_allocations_are_bounded_by_the_input() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/log_reader");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|f| f.is_file() && !f.ends_with(".gitkeep"))
        .collect();
    files.sort();
    let mut failures = Vec::new();
    for f in &files {
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "log_reader_child",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("SMQT_FUZZ_REPLAY", f)
            .output()
            .unwrap();
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stdout).into_owned()
                + &String::from_utf8_lossy(&out.stderr);
            let why = err
                .lines()
                .find(|l| l.contains("asked for") || l.contains("memory allocation"))
                .unwrap_or("the child failed");
            failures.push(format!("{} ({}): {why}", f.display(), out.status));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The child of [`log_reader_allocations_are_bounded_by_the_input`] (a no-op without
/// `SMQT_FUZZ_REPLAY`).
#[test]
fn log_reader_child() {
    let Some(path) = std::env::var_os("SMQT_FUZZ_REPLAY") else {
        return;
    };
    let data = std::fs::read(path).unwrap();
    LARGEST.store(0, Ordering::Relaxed);
    let _ = std::hint::black_box(smqt_sim::mcap_log::read_log_bytes(&data));
    let largest = LARGEST.load(Ordering::Relaxed);
    let bound = (64 << 20).max(16 * data.len());
    assert!(
        largest <= bound,
        "asked for {largest} bytes (bound {bound})"
    );
}
