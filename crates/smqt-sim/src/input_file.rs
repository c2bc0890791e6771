//! Reading an input file whole, with a size bound: the one way smqt reads a scenario, study,
//! flight file, model (design input), signing key or log.
//!
//! [`read_bytes`] / [`read_text`] never read more than the bound plus one byte, so `/dev/zero`,
//! a 10-GB file or an endless pipe ends at once in [`InputError::TooLarge`] (naming the path,
//! the bound and how to raise it) instead of exhausting memory or running forever. A regular
//! file larger than the bound is refused from its size, before anything is read.
//!
//! A FIFO is opened without blocking (a FIFO nobody writes to would otherwise block the open
//! forever) and then read normally: with no writer it reads as empty, which is said. Directories
//! are refused by name.
//!
//! The bounds ([`Kind::bound`]) are defaults a user can raise with an environment variable:
//! `SMQT_MAX_INPUT_BYTES` for text inputs, `SMQT_MAX_LOG_BYTES` for logs.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::show_path::show;

/// What is read: it decides the size bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A scenario, study, flight file, model or key: text of a few kB.
    Text,
    /// An MCAP log: read whole into memory by `mcap_log::read_log` and `recover`.
    Log,
}

/// Default bound of a text input (bytes): 16 MiB. The largest inputs smqt reads are studies
/// with explicit value lists; 1e5 values are ≈ 2 MB, and a study of more runs is refused by its
/// own run-count bound long before.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 16 << 20;
/// Default bound of a log (bytes): 2 GiB. A log grows ≈ 170 kB per simulated second (1 MB for
/// the built-in 6-s rectangle), so this is over three hours of simulation; a log is read whole
/// into memory, so the bound is also the memory it may take.
pub const DEFAULT_MAX_LOG_BYTES: u64 = 2 << 30;
/// Environment variable raising (or lowering) the bound of text inputs, in bytes.
pub const ENV_MAX_INPUT_BYTES: &str = "SMQT_MAX_INPUT_BYTES";
/// Environment variable raising (or lowering) the bound of logs, in bytes.
pub const ENV_MAX_LOG_BYTES: &str = "SMQT_MAX_LOG_BYTES";

impl Kind {
    /// The environment variable that sets this kind's bound.
    pub fn env(self) -> &'static str {
        match self {
            Kind::Text => ENV_MAX_INPUT_BYTES,
            Kind::Log => ENV_MAX_LOG_BYTES,
        }
    }

    /// The bound (bytes): the environment variable's value when it is a positive integer, else
    /// the default.
    pub fn bound(self) -> u64 {
        let default = match self {
            Kind::Text => DEFAULT_MAX_INPUT_BYTES,
            Kind::Log => DEFAULT_MAX_LOG_BYTES,
        };
        std::env::var(self.env())
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok())
            .filter(|&n| n > 0)
            .unwrap_or(default)
    }
}

/// Why an input file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("cannot read {}: {source}", show(path))]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The file is a directory.
    #[error("cannot read {}: it is a directory, not a file", show(path))]
    Directory {
        /// the directory
        path: PathBuf,
    },
    /// More bytes than the bound.
    #[error(
        "{} is too large: more than {bound} bytes (the bound for {what}; set the environment variable {env} to a larger number of bytes to raise it)",
        show(path)
    )]
    TooLarge {
        /// the file
        path: PathBuf,
        /// the bound (bytes)
        bound: u64,
        /// what it was read as
        what: &'static str,
        /// the variable that raises it
        env: &'static str,
    },
    /// A text input that is not UTF-8.
    #[error(
        "cannot read {}: it is not UTF-8 text (byte {at} is not valid UTF-8)",
        show(path)
    )]
    NotUtf8 {
        /// the file
        path: PathBuf,
        /// offset of the first invalid byte
        at: usize,
    },
    /// A FIFO nobody was writing to.
    #[error(
        "cannot read {}: it is a FIFO with no writer (nothing to read)",
        show(path)
    )]
    NoWriter {
        /// the FIFO
        path: PathBuf,
    },
}

/// Opens `path` for reading; a FIFO in non-blocking mode (its open would otherwise wait for a
/// writer forever). Returns the file and whether it is a FIFO.
fn open(path: &Path) -> std::io::Result<(std::fs::File, bool)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
        if std::fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo()) {
            let f = std::fs::OpenOptions::new()
                .read(true)
                .custom_flags(libc::O_NONBLOCK)
                .open(path)?;
            return Ok((f, true));
        }
    }
    Ok((std::fs::File::open(path)?, false))
}

/// How long a read of a FIFO whose writer has not written yet waits before trying again (s).
const FIFO_POLL: std::time::Duration = std::time::Duration::from_millis(10);

/// Reads `path` whole, at most `kind`'s bound ([`Kind::bound`]).
pub fn read_bytes(path: &Path, kind: Kind) -> Result<Vec<u8>, InputError> {
    read_bytes_if(path, kind, b"")
}

/// [`read_bytes`], but a file that does not start with `magic` is read no further than its
/// first `magic.len()` bytes (returned as they are: the caller says what is wrong), so that
/// `/dev/zero` given as a log costs 8 bytes, not the log bound.
pub fn read_bytes_if(path: &Path, kind: Kind, magic: &[u8]) -> Result<Vec<u8>, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bound = kind.bound();
    let too_large = || InputError::TooLarge {
        path: path.to_path_buf(),
        bound,
        what: match kind {
            Kind::Text => "an input file",
            Kind::Log => "a log",
        },
        env: kind.env(),
    };
    let (file, fifo) = open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(InputError::Directory {
            path: path.to_path_buf(),
        });
    }
    if meta.is_file() && meta.len() > bound {
        return Err(too_large());
    }
    let mut buf = Vec::new();
    let mut file = file;
    read_upto(&mut file, &mut buf, magic.len().max(1) as u64).map_err(io)?;
    if fifo && buf.is_empty() {
        return Err(InputError::NoWriter {
            path: path.to_path_buf(),
        });
    }
    if !buf.starts_with(magic) {
        return Ok(buf);
    }
    // one byte past the bound tells a file of exactly `bound` bytes from a larger one
    read_upto(&mut file, &mut buf, bound.saturating_add(1)).map_err(io)?;
    if buf.len() as u64 > bound {
        return Err(too_large());
    }
    Ok(buf)
}

/// Reads from `file` into `buf` until `buf` holds `upto` bytes or the file ends.
fn read_upto(file: &mut std::fs::File, buf: &mut Vec<u8>, upto: u64) -> std::io::Result<()> {
    loop {
        let left = upto.saturating_sub(buf.len() as u64);
        if left == 0 {
            return Ok(());
        }
        match Read::take(&mut *file, left).read_to_end(buf) {
            Ok(_) => return Ok(()),
            // a FIFO's writer has not written yet (what was read is kept in `buf`); a user's
            // Ctrl-C ends the wait (no handler is installed while inputs are read)
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(FIFO_POLL),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

/// [`read_text`] of a text input ([`Kind::Text`]): scenario, study, flight file, model.
pub fn text(path: &Path) -> Result<String, InputError> {
    read_text(path, Kind::Text)
}

/// [`read_bytes`] of a text input ([`Kind::Text`]): a signing key.
pub fn bytes(path: &Path) -> Result<Vec<u8>, InputError> {
    read_bytes(path, Kind::Text)
}

/// [`read_bytes`] as UTF-8 text.
pub fn read_text(path: &Path, kind: Kind) -> Result<String, InputError> {
    let bytes = read_bytes(path, kind)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        path: path.to_path_buf(),
        at: e.utf8_error().valid_up_to(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("smqt-input-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn dev_zero_ends_at_the_bound() {
        let t = std::time::Instant::now();
        let e = read_bytes(Path::new("/dev/zero"), Kind::Text).unwrap_err();
        assert!(matches!(e, InputError::TooLarge { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("/dev/zero") && msg.contains(ENV_MAX_INPUT_BYTES),
            "{msg}"
        );
        assert!(msg.contains(&DEFAULT_MAX_INPUT_BYTES.to_string()), "{msg}");
        assert!(t.elapsed().as_secs() < 20);
    }

    #[test]
    fn a_sparse_huge_file_is_refused_from_its_size() {
        let d = dir("huge");
        let p = d.join("big.toml");
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(10 << 30).unwrap(); // 10 GB, sparse
        let t = std::time::Instant::now();
        let e = read_bytes(&p, Kind::Log).unwrap_err();
        assert!(matches!(e, InputError::TooLarge { .. }), "{e}");
        assert!(t.elapsed().as_secs() < 2);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn exactly_the_bound_reads_and_one_more_byte_does_not() {
        let d = dir("bound");
        let p = d.join("a.toml");
        std::fs::write(&p, vec![b'a'; DEFAULT_MAX_INPUT_BYTES as usize]).unwrap();
        assert_eq!(
            read_text(&p, Kind::Text).unwrap().len() as u64,
            DEFAULT_MAX_INPUT_BYTES
        );
        std::fs::write(&p, vec![b'a'; DEFAULT_MAX_INPUT_BYTES as usize + 1]).unwrap();
        assert!(matches!(
            read_text(&p, Kind::Text),
            Err(InputError::TooLarge { .. })
        ));
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn directories_fifos_and_bad_utf8_are_said() {
        let d = dir("odd");
        let e = read_text(&d, Kind::Text).unwrap_err();
        assert!(matches!(e, InputError::Directory { .. }), "{e}");
        let p = d.join("bin.toml");
        std::fs::write(&p, b"a = 1\n\xff\xfe").unwrap();
        let e = read_text(&p, Kind::Text).unwrap_err();
        assert!(e.to_string().contains("byte 6"), "{e}");
        let fifo = d.join("f");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            return; // no mkfifo here
        }
        // no writer: returns at once
        let t = std::time::Instant::now();
        let e = read_text(&fifo, Kind::Text).unwrap_err();
        assert!(matches!(e, InputError::NoWriter { .. }), "{e}");
        assert!(t.elapsed().as_secs() < 2);
        std::fs::remove_dir_all(&d).ok();
    }
}
