//! The CLI's output files (logs of `smqt run`, figures of `smqt plot`, copies of `smqt recover`),
//! written so that a half-written file never stands under the name asked for, and the default
//! log name derived from a scenario's name.
//!
//! ## Atomic replacement
//! An [`Output`] writes to a temporary file **beside the target** (same folder, so the same file
//! system), named `NAME.XXXXXX.partial` (`XXXXXX` random, the file created with `O_EXCL`, so
//! two concurrent writers never share one), and [`Output::commit`] renames it onto the target
//! once the file is complete. `rename(2)` within one file system is atomic: a reader of the
//! target sees the old file or the new whole one, never a mix; of two concurrent runs writing
//! one path the last to finish wins and the file is one whole log; an existing file is replaced
//! only by a finished one. An [`Output`] dropped without `commit` (a run refused at start, a
//! failed write) removes its temporary file and leaves the target as it was.
//!
//! A process killed outright (SIGKILL, power loss of the process) leaves its `.partial` file;
//! for a log, `smqt recover NAME.XXXXXX.partial -o NAME.mcap` turns it into a finished log.
//! There is no `fsync`: the rename is atomic for other processes and for a crash of this one,
//! not a durability guarantee against a crash of the machine (a 10-s run should not wait for
//! the disk).
//!
//! Special cases, each decided before anything runs:
//! - a target that exists and is not a regular file (`/dev/null`, `/dev/full`, a FIFO) is
//!   written in place — renaming onto it would replace the device node;
//! - a symbolic link is followed: the file it points to is replaced, the link stays;
//! - a target that is a directory is refused;
//! - missing parent folders are created (as `smqt run -o a/b/x.mcap` always did); a folder that
//!   cannot be created or written (read-only file system, a path under a regular file) is
//!   refused with the cause and the path (exit 2, before the run).
//!
//! ## Default log name
//! [`default_log_name`]: the scenario name with every run of characters outside
//! `[A-Za-z0-9._-]` replaced by one `_`, leading `.`, `_` and `-` removed (no hidden file, no
//! name that reads as an option), trailing `.` and `_` removed, cut to 100 bytes, `smqt-run`
//! if nothing is left; then `.mcap`. It has no `/`, so the log is always a plain file in the
//! current directory: `../escaped` → `escaped.mcap`, `/tmp/x` → `tmp_x.mcap`, `""` →
//! `smqt-run.mcap`, `"a\nb"` → `a_b.mcap`.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::failure::Failure;

/// The file extension of a `what` ("log" → "mcap"), for the example in a message.
fn extension(what: &str) -> &'static str {
    match what {
        "figure" => "png",
        _ => "mcap",
    }
}

/// The cause of an I/O error as a short lower-case phrase with the OS code, e.g.
/// `no space left on device (os error 28)`.
pub fn cause(e: &std::io::Error) -> String {
    let s = e.to_string();
    let mut c = s.chars();
    match c.next() {
        Some(first) => first.to_lowercase().chain(c).collect(),
        None => "unknown I/O error".into(),
    }
}

/// A file being written: where to write now ([`Output::write_path`]) and the name it gets
/// when finished ([`Output::target`]). See the module doc.
#[derive(Debug)]
pub struct Output {
    target: PathBuf,
    /// `None`: the target is written in place (a device or FIFO).
    temp: Option<tempfile::TempPath>,
    /// A target written in place, held open from [`Output::prepare`] to [`Output::commit`]: a
    /// FIFO's reader would see end-of-file if its last writer closed before the log's own
    /// handle opened.
    _held: Option<std::fs::File>,
}

impl Output {
    /// Prepares `target` for writing a `what` (e.g. "log", "figure"): checks the path, creates
    /// missing folders and the temporary file. Errors (exit 2) name the path and the cause.
    pub fn prepare(target: &Path, what: &str) -> Result<Self, Failure> {
        let refuse = |why: String| {
            Failure::input(format!(
                "cannot create the {what} {}: {why}",
                smqt_sim::show_path::show(target)
            ))
        };
        if target.as_os_str().is_empty() {
            return Err(refuse("the path is empty".into()));
        }
        if smqt_sim::output_file::names_a_folder(target) {
            return Err(refuse(format!(
                "the path names a folder; give a file name in it, e.g. {}",
                smqt_sim::show_path::show(&target.join(format!("run.{}", extension(what))))
            )));
        }
        let mut real = target.to_path_buf();
        if let Ok(meta) = std::fs::symlink_metadata(target) {
            if meta.file_type().is_symlink() {
                // replace the file the link points to, keep the link
                if let Ok(p) = std::fs::canonicalize(target) {
                    real = p;
                }
            }
        }
        match std::fs::metadata(&real) {
            Ok(m) if m.is_dir() => return Err(refuse("it is a directory".into())),
            Ok(m) if !m.is_file() => {
                // a device or a FIFO: written in place (opened here so that an unwritable one,
                // or a FIFO nobody reads, fails now; smqt_sim::output_file)
                let (held, _) = smqt_sim::output_file::open_for_writing(&real)
                    .map_err(|e| refuse(cause(&e)))?;
                return Ok(Self {
                    target: target.to_path_buf(),
                    temp: None,
                    _held: Some(held),
                });
            }
            _ => {}
        }
        let file_name = real
            .file_name()
            .ok_or_else(|| refuse("the path names no file".into()))?
            .to_owned();
        let dir = match real.parent().filter(|d| !d.as_os_str().is_empty()) {
            Some(d) => {
                // a path under a regular file: say so (create_dir_all says "file exists")
                if let Some(file) = d.ancestors().find(|a| a.is_file()) {
                    return Err(refuse(format!(
                        "{} is a file, not a folder",
                        smqt_sim::show_path::show(file)
                    )));
                }
                std::fs::create_dir_all(d).map_err(|e| {
                    refuse(format!(
                        "cannot create folder {}: {}",
                        smqt_sim::show_path::show(d),
                        cause(&e)
                    ))
                })?;
                d.to_path_buf()
            }
            None => PathBuf::from("."),
        };
        let mut prefix = file_name;
        prefix.push(".");
        let temp = tempfile::Builder::new()
            .prefix(&prefix)
            .suffix(".partial")
            .rand_bytes(6)
            .permissions(
                <std::fs::Permissions as std::os::unix::fs::PermissionsExt>::from_mode(0o666),
            )
            .tempfile_in(&dir)
            .map_err(|e| {
                refuse(format!(
                    "cannot write in folder {}: {}",
                    smqt_sim::show_path::show(&dir),
                    cause(&e)
                ))
            })?
            .into_temp_path();
        Ok(Self {
            target: real,
            temp: Some(temp),
            _held: None,
        })
    }

    /// Where the content goes now: the temporary file, or the target itself (device, FIFO).
    pub fn write_path(&self) -> &Path {
        match &self.temp {
            Some(t) => t,
            None => &self.target,
        }
    }

    /// True when the content is written to a temporary file that [`Output::commit`] renames.
    pub fn is_replaced_atomically(&self) -> bool {
        self.temp.is_some()
    }

    /// Renames the finished temporary file onto the target (exit 3 on failure, the temporary
    /// file then removed).
    pub fn commit(self) -> Result<(), Failure> {
        let Some(temp) = self.temp else {
            return Ok(());
        };
        temp.persist(&self.target).map_err(|e| {
            // `e.path` is dropped here, which removes the temporary file
            Failure::run(format!(
                "cannot move the finished file into place as {}: {}",
                smqt_sim::show_path::show(&self.target),
                cause(&e.error)
            ))
        })
    }
}

/// Writes `bytes` to `target` atomically (see the module doc); errors name the path and cause.
/// (The commands prepare their output before their work and write it with
/// [`Output::write_all`]; this one-step form serves the tests.)
#[cfg(test)]
pub fn write_file(target: &Path, what: &str, bytes: &[u8]) -> Result<(), Failure> {
    Output::prepare(target, what)?.write_all(what, bytes)
}

impl Output {
    /// Writes `bytes` as the whole content of this prepared output and finishes it
    /// ([`Output::commit`]); a target written in place is written through the handle held
    /// since [`Output::prepare`], so a FIFO's reader gets every byte and then end-of-file.
    /// Errors name the path and cause (exit 3).
    pub fn write_all(mut self, what: &str, bytes: &[u8]) -> Result<(), Failure> {
        let written = match self._held.take() {
            Some(mut held) => held.write_all(bytes).and_then(|()| held.flush()),
            None => std::fs::OpenOptions::new()
                .write(true)
                .truncate(true)
                .open(self.write_path())
                .and_then(|mut f| {
                    f.write_all(bytes)?;
                    f.flush()
                }),
        };
        if let Err(e) = written {
            let tail = if self.is_replaced_atomically() {
                "; nothing was written under that name"
            } else {
                ""
            };
            return Err(Failure::run(format!(
                "writing the {what} {} failed: {}{tail}",
                smqt_sim::show_path::show(&self.target),
                cause(&e)
            )));
        }
        self.commit()
    }
}

/// Longest default file stem (bytes).
pub const MAX_STEM: usize = 100;

/// The safe file stem of a scenario name (see the module doc for the rule).
pub fn safe_stem(name: &str) -> String {
    let mut s = String::with_capacity(name.len());
    let mut replaced = false;
    for c in name.chars() {
        if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
            s.push(c);
            replaced = false;
        } else if !replaced {
            s.push('_');
            replaced = true;
        }
    }
    let s = s.trim_start_matches(['.', '_', '-']);
    let mut s = s.trim_end_matches(['.', '_']).to_owned();
    if s.len() > MAX_STEM {
        // ASCII only, so any byte index is a char boundary
        s.truncate(MAX_STEM);
        s = s.trim_end_matches(['.', '_']).to_owned();
    }
    if s.is_empty() {
        "smqt-run".into()
    } else {
        s
    }
}

/// The default log path of a scenario named `name`: `STEM.mcap` in the current directory.
pub fn default_log_name(name: &str) -> PathBuf {
    PathBuf::from(format!("{}.mcap", safe_stem(name)))
}

/// Prints to stdout without panicking when stdout is gone (a closed pipe, a hung-up terminal
/// after SIGHUP): the run's outcome and exit code matter more than its table
/// ([`crate::print::write_stdout`]).
pub fn print_stdout(text: &str) {
    crate::print::write_stdout(text);
}

/// As [`print_stdout`], for stderr, with a newline ([`crate::print::eprintln`]).
pub fn print_stderr(line: &str) {
    crate::print::eprintln(line);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_stems() {
        let cases = [
            ("s2qt-rectangle", "s2qt-rectangle"),
            ("../escaped", "escaped"),
            ("/etc/passwd", "etc_passwd"),
            ("/tmp/x", "tmp_x"),
            ("", "smqt-run"),
            ("...", "smqt-run"),
            ("/", "smqt-run"),
            (".hidden", "hidden"),
            ("-rf", "rf"),
            ("a\nb", "a_b"),
            ("a\u{7}\u{1b}[31mb", "a_31mb"),
            ("two  words", "two_words"),
            ("tab\there", "tab_here"),
            ("ünïcode", "n_code"),
            ("x.", "x"),
            ("a/../../b", "a_.._.._b"),
            ("C:\\win\\path", "C_win_path"),
        ];
        for (name, want) in cases {
            assert_eq!(safe_stem(name), want, "{name:?}");
        }
        let long = "a".repeat(500);
        assert_eq!(safe_stem(&long).len(), MAX_STEM);
        // every stem is one plain, visible file name
        for (name, _) in cases {
            let p = default_log_name(name);
            assert_eq!(p.components().count(), 1, "{name:?}");
            let s = p.to_str().unwrap();
            assert!(!s.starts_with(['.', '-']), "{name:?}");
            assert!(s.ends_with(".mcap"));
            assert!(s
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c)));
        }
    }

    #[test]
    fn commit_replaces_only_when_finished() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("x.log");
        std::fs::write(&target, b"old").unwrap();
        // dropped without commit: the old file stays, the temporary file is gone
        let out = Output::prepare(&target, "log").unwrap();
        std::fs::write(out.write_path(), b"half").unwrap();
        let temp = out.write_path().to_path_buf();
        assert!(temp.to_str().unwrap().ends_with(".partial"));
        assert_eq!(temp.parent(), target.parent());
        drop(out);
        assert!(!temp.exists());
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        // committed: replaced whole
        write_file(&target, "log", b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn refusals_name_the_path_and_cause() {
        let dir = tempfile::tempdir().unwrap();
        let e = Output::prepare(dir.path(), "log").unwrap_err();
        assert_eq!(e.code, 2);
        assert!(e.message.contains("it is a directory"), "{}", e.message);
        // a folder under a regular file cannot be created, even as root
        let file = dir.path().join("f");
        std::fs::write(&file, b"").unwrap();
        let under = file.join("x.mcap");
        let e = Output::prepare(&under, "log").unwrap_err();
        assert_eq!(e.code, 2);
        assert!(e.message.contains(&under.display().to_string()));
        assert!(
            e.message.contains("is a file, not a folder"),
            "{}",
            e.message
        );
    }

    #[test]
    fn devices_are_written_in_place() {
        let out = Output::prepare(Path::new("/dev/null"), "log").unwrap();
        assert_eq!(out.write_path(), Path::new("/dev/null"));
        assert!(!out.is_replaced_atomically());
        out.commit().unwrap();
        let e = write_file(Path::new("/dev/full"), "figure", &[0u8; 100]).unwrap_err();
        assert_eq!(e.code, 3);
        assert!(
            e.message.contains("no space left on device"),
            "{}",
            e.message
        );
        assert!(e.message.contains("/dev/full"));
    }

    #[test]
    fn a_symlink_is_followed() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.svg");
        std::fs::write(&real, b"old").unwrap();
        let link = dir.path().join("link.svg");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_file(&link, "figure", b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
    }
}
