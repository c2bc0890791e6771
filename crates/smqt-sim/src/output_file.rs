//! Opening an output in place: the one rule by which a log, a recovered copy or a figure is
//! written to a target that is not a regular file.
//!
//! A regular file is created or truncated. An existing device (`/dev/null`, `/dev/full`) is
//! opened for writing as it is: it cannot be renamed onto (that would replace the device node),
//! positioned or trimmed, so the caller writes it as a stream. A FIFO is opened only when a
//! process reads it: the open is probed with `O_NONBLOCK`, which fails at once with `ENXIO`
//! when no reader is there — a blocking open would wait for a reader that may never come,
//! deaf to Ctrl-C.

use std::fs::File;
use std::io;
use std::path::Path;

/// True when `path` is written as a folder: it ends in `/`, `/.` or `/..`, or is `.` or `..`.
/// `Path` drops such endings (`new/.` has the file name `new`), so a target written as a folder
/// would be run into and then fail at the rename; every output refuses it before any work.
pub fn names_a_folder(path: &Path) -> bool {
    let text = path.as_os_str().as_encoded_bytes();
    text.ends_with(b"/")
        || text.ends_with(b"/.")
        || text.ends_with(b"/..")
        || text == b"."
        || text == b".."
}

/// Opens `path` for writing: a regular file created or truncated; an existing device or FIFO
/// written in place (a FIFO only when a process reads it; module doc). Returns the file and
/// whether it is a stream.
pub fn open_for_writing(path: &Path) -> io::Result<(File, bool)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
        if let Ok(m) = std::fs::metadata(path) {
            if m.file_type().is_fifo() {
                // held open while the blocking handle opens, which then returns at once
                let _probe = std::fs::OpenOptions::new()
                    .write(true)
                    .custom_flags(libc::O_NONBLOCK)
                    .open(path)
                    .map_err(|e| match e.raw_os_error() {
                        Some(libc::ENXIO) => io::Error::new(
                            io::ErrorKind::NotConnected,
                            "it is a FIFO that no process reads (start the reader first)",
                        ),
                        _ => e,
                    })?;
                let f = std::fs::OpenOptions::new().write(true).open(path)?;
                return Ok((f, true));
            }
            if !m.is_file() && !m.is_dir() {
                let f = std::fs::OpenOptions::new().write(true).open(path)?;
                return Ok((f, true));
            }
        }
    }
    Ok((File::create(path)?, false))
}
