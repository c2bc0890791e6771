//! The properties the fuzz targets check (see [`checks`]), and the allocation bound the targets
//! run under ([`BoundedAllocator`]).
pub mod checks;
#[cfg(feature = "flight")]
pub mod flight_check;
#[cfg(feature = "study")]
pub mod study_check;

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest single allocation an input may ask for: max(64 MiB, 16 × the input's length), the
/// bound `tests/fuzz_regressions.rs` checks on the `log_reader` regressions. 0: no bound (outside
/// [`run_bounded`]).
static LIMIT: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, aborting (a crash for libFuzzer, which keeps the input) on a single
/// request above the current input's bound. `scripts/fuzz.sh` builds without AddressSanitizer
/// (`--sanitizer none`), and without a sanitizer runtime libFuzzer has no malloc hooks, so its own
/// `-malloc_limit_mb` does nothing: this allocator is what finds a reader that reserves what a
/// length field claims (the 4 GB MCAP header string of `fuzz/regressions/log_reader/`).
pub struct BoundedAllocator;

impl BoundedAllocator {
    #[inline]
    fn check(size: usize) {
        let limit = LIMIT.load(Ordering::Relaxed);
        if limit != 0 && size > limit {
            // no allocation here: formatting integers into stderr (unbuffered) allocates nothing
            let _ = writeln!(
                std::io::stderr(),
                "smqt-fuzz: one allocation of {size} bytes, above the input's bound of {limit} \
                 bytes (max(64 MiB, 16 x input))"
            );
            std::process::abort();
        }
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; `check` only reads an atomic
// and may abort the process.
unsafe impl GlobalAlloc for BoundedAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::check(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::check(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::check(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `check` on `data` with the allocation bound of `data` in force (for the fuzz targets,
/// whose global allocator is [`BoundedAllocator`]).
pub fn run_bounded(data: &[u8], check: fn(&[u8])) {
    LIMIT.store((64 << 20).max(16 * data.len()), Ordering::Relaxed);
    check(data);
    LIMIT.store(0, Ordering::Relaxed);
}
