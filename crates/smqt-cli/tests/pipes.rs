//! Issue #11: a closed stdout (`smqt check FILE | head -1`) is a quiet end of the output, never a
//! panic (`println!` panicked with "failed printing to stdout: Broken pipe", exit 101). Each
//! command gets a stdout pipe whose read end is closed before it starts, so its first write fails
//! with EPIPE (the Rust runtime ignores SIGPIPE); it must exit with its own code (see the crate
//! doc of `main.rs`) and print nothing but its own messages on stderr.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// (exit code, stderr) of `smqt ARGS` with stdout a pipe nobody reads (closed read end).
fn with_closed_stdout(args: &[&str]) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_smqt"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_quiet(args: &[&str], code: i32) {
    let (got, err) = with_closed_stdout(args);
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(!err.contains("Broken pipe"), "{args:?}: {err}");
    assert_eq!(got, Some(code), "{args:?}: {err}");
}

#[test]
fn check_into_a_closed_pipe_exits_0_without_a_panic() {
    let f = repo("scenarios/s2qt-rectangle.toml");
    assert_quiet(&["check", f.to_str().unwrap()], 0);
}

#[test]
fn scenarios_into_a_closed_pipe_exits_0_without_a_panic() {
    assert_quiet(&["scenarios"], 0);
    assert_quiet(&["scenarios", "--json"], 0);
    assert_quiet(&["scenarios", "--toml", "s3qt-pose"], 0);
}

#[test]
fn design_into_a_closed_pipe_exits_0_without_a_panic() {
    assert_quiet(
        &["design", "--preset", "s2qt-prototype", "--tilt-steps", "3"],
        0,
    );
    assert_quiet(
        &[
            "design",
            "--preset",
            "s2qt-prototype",
            "--tilt-steps",
            "3",
            "--json",
        ],
        0,
    );
}

#[test]
fn run_json_into_a_closed_pipe_exits_with_the_runs_code() {
    assert_quiet(
        &[
            "run",
            "--builtin",
            "s2qt-rectangle",
            "--no-log",
            "--json",
            "--duration",
            "0.05",
        ],
        0,
    );
}

/// The error of a bad file still goes to stderr with its exit code when stdout is closed.
#[test]
fn a_bad_file_still_reports_on_stderr() {
    let f = repo("tests/data/bad/typo-phi.toml");
    let (code, err) = with_closed_stdout(&["check", f.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `--help` (printed by clap) into a closed pipe: no panic either.
#[test]
fn help_into_a_closed_pipe_does_not_panic() {
    let (code, err) = with_closed_stdout(&["--help"]);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(code, Some(0), "{err}");
}

/// A stdout that fails for another reason than a closed pipe is not quiet: `> /dev/full` is
/// reported and exits 2 (unwritable output).
#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_is_an_error() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_smqt"))
        .arg("scenarios")
        .stdout(full)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("error: writing to stdout failed"), "{err}");
}

#[test]
fn summary_into_a_closed_pipe_exits_with_the_logs_code() {
    let dir = tempfile::tempdir().unwrap();
    // the runs' own codes, seeded: the rectangle's criteria (from t = 0) pass in 0.5 s (tip RMS
    // < 1 mm of 10); s3qt-pose's apply from t = 22 s, so no frame is evaluated and they fail
    for (builtin, code) in [("s2qt-rectangle", 0), ("s3qt-pose", 1)] {
        let log = dir.path().join(format!("{builtin}.mcap"));
        let run = Command::new(env!("CARGO_BIN_EXE_smqt"))
            .args(["run", "--builtin", builtin, "--duration", "0.5", "-q", "-o"])
            .arg(&log)
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(code), "{run:?}");
        let l = log.to_str().unwrap();
        assert_quiet(&["summary", l], code);
        assert_quiet(&["summary", l, "--json"], code);
    }
}
