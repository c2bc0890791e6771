//! Fuzz target: `smqt_fuzz::study_check::study` (the property is documented there), every
//! single allocation bounded by max(64 MiB, 16 × input) (`smqt_fuzz::BoundedAllocator`). Needs
//! the fuzz crate's `study` feature: `cargo +nightly fuzz run --features study study`.
#![no_main]

#[global_allocator]
static ALLOCATOR: smqt_fuzz::BoundedAllocator = smqt_fuzz::BoundedAllocator;

libfuzzer_sys::fuzz_target!(|data: &[u8]| smqt_fuzz::run_bounded(
    data,
    smqt_fuzz::study_check::study
));
