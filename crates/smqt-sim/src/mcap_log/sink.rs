//! [`CommitFile`]: the file under an MCAP writer, written only in whole pieces ending in a valid
//! footer, so that a process killed at any moment leaves a file every standard reader opens.
//!
//! The `mcap` writer (in its non-seeking, buffered-chunk mode) hands this sink whole records: a
//! chunk arrives as one `write` once it is complete, followed by its message indexes. Nothing
//! reaches the disk until [`Write::flush`] (the writer's `flush()`, called at every chunk
//! boundary, and after metadata) *commits* what was handed over: one positioned write of the
//! pending bytes followed by a provisional `Footer` record (summary offsets 0 = "no summary
//! section") and the closing magic. The next commit starts where that provisional footer starts
//! and overwrites it. So between commits the file on disk is always
//!
//! ```text
//! magic, header, [chunk, message indexes | metadata]*, footer(0, 0, 0), magic
//! ```
//!
//! a valid MCAP file without a summary section: a seeking reader finds the footer, sees that
//! there is no summary, and reads the data section linearly (the Python `mcap` package's
//! `make_reader` does exactly this), and a streaming reader reads up to the footer. The only
//! window in which the file does not end in a footer is a commit itself (one `write` of one chunk,
//! ≤ the chunk size); a file cut inside that window still holds every earlier chunk whole, and
//! [`recover`](super::recover) finishes it.
//!
//! [`CommitFile::finish`] commits the final bytes (data end, summary section, real footer)
//! without the provisional footer and trims the file to its length.
//!
//! A target that is not a regular file (`/dev/null`, a character device, a FIFO a reader
//! waits on) cannot be positioned or trimmed: it is written as a **stream**, each commit's bytes
//! appended in order and no provisional footer (a reader of a stream sees the file grow and the
//! real footer at the end). A FIFO is opened only when a process reads it (probed with
//! `O_NONBLOCK`, which fails at once with `ENXIO` otherwise): a run never waits for a reader
//! that may never come.

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The provisional footer written after every commit: opcode 0x02, record length 20, summary
/// start 0, summary offset start 0, summary CRC 0, then the MCAP magic.
pub(super) const PROVISIONAL_FOOTER: [u8; 37] = {
    let mut f = [0u8; 37];
    f[0] = 0x02;
    f[1] = 20;
    let magic = [0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];
    let mut i = 0;
    while i < 8 {
        f[29 + i] = magic[i];
        i += 1;
    }
    f
};

/// A file written in commits (see the module doc). `Seek` only reports the position
/// (`SeekFrom::Current(0)`), which is all the non-seeking MCAP writer asks for.
pub(super) struct CommitFile {
    file: File,
    path: PathBuf,
    /// Bytes handed over since the last commit, with room for the provisional footer.
    pending: Vec<u8>,
    /// Length of the committed data (where the provisional footer starts).
    committed: u64,
    /// Bytes on disk (committed data + provisional footer).
    on_disk: u64,
    /// Not a regular file: written in order, no provisional footer, never trimmed.
    stream: bool,
}

impl CommitFile {
    /// Creates (truncates) the file at `path`.
    pub(super) fn create(path: &Path) -> io::Result<Self> {
        let (file, stream) = crate::output_file::open_for_writing(path)
            .map_err(|e| with_path(e, "cannot create", path))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            pending: Vec::with_capacity(1 << 16),
            committed: 0,
            on_disk: 0,
            stream,
        })
    }

    fn write_at(&mut self, offset: u64, bytes: &[u8]) -> io::Result<()> {
        let written = if self.stream {
            // a stream is only ever appended to: `offset` is where it stands
            self.file.write_all(bytes)
        } else {
            self.file
                .seek(SeekFrom::Start(offset))
                .and_then(|_| self.file.write_all(bytes))
        };
        written.map_err(|e| with_path(e, "cannot write", &self.path))
    }

    /// Writes the pending bytes and a provisional footer over the previous provisional footer.
    fn commit(&mut self) -> io::Result<()> {
        if self.pending.is_empty() && self.on_disk > 0 {
            return Ok(());
        }
        let data = self.pending.len() as u64;
        if self.stream {
            let pending = std::mem::take(&mut self.pending);
            let written = self.write_at(self.committed, &pending);
            self.pending = pending;
            self.pending.clear();
            written?;
            self.committed += data;
            self.on_disk = self.committed;
            return Ok(());
        }
        self.pending.extend_from_slice(&PROVISIONAL_FOOTER);
        let pending = std::mem::take(&mut self.pending);
        let written = self.write_at(self.committed, &pending);
        self.pending = pending;
        self.pending.clear();
        written?;
        self.committed += data;
        self.on_disk = self
            .on_disk
            .max(self.committed + PROVISIONAL_FOOTER.len() as u64);
        Ok(())
    }

    /// Writes the pending bytes (the end of the file: summary section and footer) without a
    /// provisional footer, trims the file to its length and closes it.
    pub(super) fn finish(mut self) -> io::Result<u64> {
        let pending = std::mem::take(&mut self.pending);
        self.write_at(self.committed, &pending)?;
        self.committed += pending.len() as u64;
        if self.on_disk > self.committed {
            self.file
                .set_len(self.committed)
                .map_err(|e| with_path(e, "cannot write", &self.path))?;
        }
        // no fsync: the data is safe from a crash of this process (the OS has it), and a 10-s
        // run should not wait for the disk
        Ok(self.committed)
    }
}

/// `e` with what was done and the path in its message (`cannot write x.mcap: No space left on
/// device (os error 28)`), keeping its kind.
pub(super) fn with_path(e: io::Error, what: &str, path: &Path) -> io::Error {
    io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
}

impl Write for CommitFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.pending.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.pending.extend_from_slice(buf);
        Ok(())
    }
    /// Commits (see the module doc).
    fn flush(&mut self) -> io::Result<()> {
        self.commit()
    }
}

impl Seek for CommitFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match pos {
            SeekFrom::Current(0) => Ok(self.committed + self.pending.len() as u64),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the MCAP sink only appends",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn provisional_footer_is_a_footer_record() {
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend_from_slice(&PROVISIONAL_FOOTER);
        let footer = mcap::read::footer(&bytes).unwrap();
        assert_eq!(footer.summary_start, 0);
        assert_eq!(footer.summary_offset_start, 0);
        assert_eq!(&PROVISIONAL_FOOTER[29..], mcap::MAGIC);
    }

    #[test]
    fn commits_overwrite_the_provisional_footer() {
        let dir = std::env::temp_dir().join(format!("smqt-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.bin");
        let mut f = CommitFile::create(&path).unwrap();
        f.write_all(b"abc").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"");
        assert_eq!(f.stream_position().unwrap(), 3);
        f.flush().unwrap();
        let mut expected = b"abc".to_vec();
        expected.extend_from_slice(&PROVISIONAL_FOOTER);
        assert_eq!(std::fs::read(&path).unwrap(), expected);
        f.write_all(b"defg").unwrap();
        f.flush().unwrap();
        let mut expected = b"abcdefg".to_vec();
        expected.extend_from_slice(&PROVISIONAL_FOOTER);
        assert_eq!(std::fs::read(&path).unwrap(), expected);
        f.write_all(b"h").unwrap();
        assert_eq!(f.finish().unwrap(), 8);
        assert_eq!(std::fs::read(&path).unwrap(), b"abcdefgh");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_full_disk_names_the_cause_and_the_path() {
        let Ok(mut f) = CommitFile::create(Path::new("/dev/full")) else {
            return; // no /dev/full on this system
        };
        f.write_all(b"abc").unwrap();
        let e = f.flush().unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("/dev/full"), "{msg}");
        assert!(msg.to_lowercase().contains("no space"), "{msg}");
    }

    /// A FIFO is written as a stream: the reader gets the bytes in order and no provisional
    /// footer; without a reader the open fails at once (no wait) and says why.
    #[test]
    fn a_fifo_is_written_as_a_stream_and_only_with_a_reader() {
        let dir = std::env::temp_dir().join(format!("smqt-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("f");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            return; // no mkfifo on this system
        }
        let e = CommitFile::create(&fifo).err().unwrap();
        assert!(e.to_string().contains("no process reads"), "{e}");
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(&fifo).unwrap())
        };
        // the reader's open returns once a writer opens; retry until it is waiting
        let mut f = loop {
            match CommitFile::create(&fifo) {
                Ok(f) => break f,
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(5)),
            }
        };
        f.write_all(b"abc").unwrap();
        f.flush().unwrap();
        f.write_all(b"defg").unwrap();
        f.flush().unwrap();
        f.write_all(b"h").unwrap();
        assert_eq!(f.finish().unwrap(), 8);
        assert_eq!(reader.join().unwrap(), b"abcdefgh");
        std::fs::remove_dir_all(&dir).ok();
    }
}
