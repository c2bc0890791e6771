//! Printing without panicking: `println!` panics when stdout is a closed pipe
//! (`smqt check FILE | head -1`: "failed printing to stdout: Broken pipe", exit 101).
//!
//! A closed stdout (EPIPE) is a quiet end of the output: the rest of it is dropped and the
//! command finishes and exits as it would have (0, 1, 2, 3 or 130). That keeps a run's outcome
//! and its log intact when its table goes to a `head` that stopped reading, and under
//! `set -o pipefail` the pipeline's status is the command's verdict rather than 141. (Resetting
//! SIGPIPE to its default instead would kill the process by signal 13 in the middle of writing a
//! log, and needs `unsafe`, which the crate forbids.) Any other stdout error (a full disk,
//! `> /dev/full`) is not quiet: [`stdout_error`] reports it and `main` exits with code 2
//! (unwritable output) if the command would have exited 0. Writes to stderr ignore errors (there
//! is nowhere left to report them).

use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Stdout was closed by the reader (EPIPE): nothing more is written to it.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
/// The first stdout error other than EPIPE.
static STDOUT_ERROR: Mutex<Option<String>> = Mutex::new(None);

/// Writes `text` to stdout and flushes; a closed pipe ends the output quietly (see the module
/// doc), any other error is kept for [`stdout_error`].
pub fn write_stdout(text: &str) {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != io::ErrorKind::BrokenPipe {
            if let Ok(mut slot) = STDOUT_ERROR.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }
    }
}

/// [`write_stdout`] with a newline.
pub fn println(line: &str) {
    write_stdout(&format!("{line}\n"));
}

/// Writes `line` and a newline to stderr, ignoring errors (a closed stderr is not a panic).
pub fn eprintln(line: &str) {
    let mut err = io::stderr().lock();
    let _ = writeln!(err, "{line}");
}

/// The first stdout error that was not a closed pipe, if any.
pub fn stdout_error() -> Option<String> {
    STDOUT_ERROR.lock().ok().and_then(|s| s.clone())
}
