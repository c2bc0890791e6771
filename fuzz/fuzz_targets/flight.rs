//! Fuzz target: `smqt_fuzz::flight_check::flight` (flight files; the property is documented there;
//! feature `flight`),
//! every single allocation bounded by max(64 MiB, 16 × input) (`smqt_fuzz::BoundedAllocator`).
#![no_main]

#[global_allocator]
static ALLOCATOR: smqt_fuzz::BoundedAllocator = smqt_fuzz::BoundedAllocator;

libfuzzer_sys::fuzz_target!(|data: &[u8]| smqt_fuzz::run_bounded(
    data,
    smqt_fuzz::flight_check::flight
));
