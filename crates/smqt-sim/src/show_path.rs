//! [`show`]: a path as every smqt message prints it, with control characters escaped.
//!
//! A file name may hold any byte but `/` and NUL: a newline, an escape sequence that recolours
//! or clears the terminal, a bidirectional override that makes `gpj.exe` read as `exe.jpg`, or
//! bytes that are not UTF-8. Printed raw, such a name forges lines of output or commands to the
//! terminal. [`show`] keeps ordinary names as they are (spaces and non-ASCII letters included)
//! and writes each control or direction-changing character as a Rust escape (`\n`, `\t`,
//! `\u{1b}`, `\u{202e}`) and each byte that is not UTF-8 as `\xNN`.

use std::fmt;
use std::path::Path;

/// `path`, displayable with control characters escaped (see the module doc).
pub fn show(path: &Path) -> Shown<'_> {
    Shown(path)
}

/// `text` (a name, a value, a line of a file: anything from the user that a message quotes),
/// displayable with control characters escaped as [`show`] escapes them in paths.
pub fn text(text: &str) -> ShownText<'_> {
    ShownText(text)
}

/// A text shown with [`text`].
#[derive(Clone, Copy, Debug)]
pub struct ShownText<'a>(&'a str);

impl fmt::Display for ShownText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in self.0.chars() {
            if needs_escape(c) {
                write!(f, "{}", c.escape_debug())?;
            } else {
                write!(f, "{c}")?;
            }
        }
        Ok(())
    }
}

/// A path shown with [`show`].
#[derive(Clone, Copy, Debug)]
pub struct Shown<'a>(&'a Path);

/// Characters that change what a terminal shows beyond their own glyph: C0/C1 controls and
/// DEL, the bidirectional embeddings, overrides and isolates, and the zero-width marks.
fn needs_escape(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{feff}')
}

impl fmt::Display for Shown<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let bytes = self.0.as_os_str().as_encoded_bytes();
        for chunk in bytes.utf8_chunks() {
            write!(f, "{}", text(chunk.valid()))?;
            for b in chunk.invalid() {
                write!(f, "\\x{b:02x}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_names_are_unchanged() {
        for p in [
            "out/run 1.mcap",
            "/tmp/été/x.toml",
            "a\\b.toml",
            "\"q\".toml",
        ] {
            assert_eq!(show(Path::new(p)).to_string(), p);
        }
    }

    #[test]
    fn controls_bidi_and_bad_bytes_are_escaped() {
        assert_eq!(show(Path::new("a\nb.toml")).to_string(), "a\\nb.toml");
        assert_eq!(
            show(Path::new("\u{1b}[2Jx.mcap")).to_string(),
            "\\u{1b}[2Jx.mcap"
        );
        assert_eq!(
            show(Path::new("gpj\u{202e}.exe")).to_string(),
            "gpj\\u{202e}.exe"
        );
        assert_eq!(show(Path::new("t\tr\r")).to_string(), "t\\tr\\r");
        #[cfg(unix)]
        {
            use std::os::unix::ffi::OsStrExt;
            let p = Path::new(std::ffi::OsStr::from_bytes(b"x\xff\xfe.toml"));
            assert_eq!(show(p).to_string(), "x\\xff\\xfe.toml");
        }
        // nothing printed holds a control character
        let s = show(Path::new("\u{7}\u{0}\u{9b}z")).to_string();
        assert!(!s.chars().any(char::is_control), "{s:?}");
    }
}
