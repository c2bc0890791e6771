//! Fuzz target: `smqt_fuzz::checks::scenario` (the property is documented there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| smqt_fuzz::checks::scenario(data));
