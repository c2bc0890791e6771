//! Replays every input of `fuzz/regressions/<target>/` (crashes found by the fuzz targets, kept
//! after the fix) and of the committed corpora `fuzz/corpus/<target>/` through the same property
//! functions the cargo-fuzz targets run (`fuzz/src/checks.rs`, compiled here), so they stay in
//! `cargo test` without nightly. A property violation is a panic, which fails the test and names
//! the file.

#[path = "../fuzz/src/checks.rs"]
mod checks;

use std::path::Path;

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
            assert!(r.is_ok(), "{}: the property failed (see the panic above)", f.display());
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
