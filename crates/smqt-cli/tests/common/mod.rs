//! Helpers shared by the CLI's integration tests (each test file is its own crate and uses
//! some of them).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use assert_cmd::Command;

/// The `smqt` binary built for the tests.
pub fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

/// Runs `cmd`: (exit code, stdout, stderr).
pub fn run(cmd: &mut Command) -> (i32, String, String) {
    let o = cmd.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Writes `text` to `dir/name`.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A small design problem: the design-optimisation tests' slice (S3QT, rotational symmetry,
/// radius and half-angle free, six task directions) with 40 evaluations (under a second).
pub fn small_design() -> String {
    include_str!("../../../../tests/data/designs/s3qt-slice.toml")
        .replace("seed = 7", "seed = 3")
        .replace("budget = 150", "budget = 40")
}

/// `smqt design --optimize FILE --plot-dir PLOTS` (plus `extra` arguments).
pub fn optimize_with_plots(file: &Path, plots: &Path, extra: &[&str]) -> (i32, String, String) {
    run(smqt()
        .args(["design", "--optimize"])
        .arg(file)
        .arg("--plot-dir")
        .arg(plots)
        .args(extra))
}
