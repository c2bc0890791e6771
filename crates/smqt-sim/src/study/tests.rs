//! Study tests that need the crate's internals (the public API is tested in `tests/study_*.rs`).
