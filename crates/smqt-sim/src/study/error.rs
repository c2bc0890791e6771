//! A study file's errors, located: [`StudyError`] prints `file:line:column: key.path: message`.
//!
//! The `toml` crate reports a byte span for its own errors (syntax, unknown keys, wrong types);
//! everything found later (an empty axis, a bad distribution, a value the scenario rejects) names
//! a key path of the study file (`axis[1].values[2]`), which [`SpanIndex`] maps back to the text,
//! as the CLI does for scenario files.

use std::fmt;
use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// An invalid study: where, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StudyError {
    /// The study file (as given) or the origin of the text.
    pub file: String,
    /// 1-based line and column (in characters) of the offending text, when known.
    pub location: Option<(usize, usize)>,
    /// The study key path (`axis[0].values[3]`, `study.base`), when known.
    pub path: Option<String>,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl fmt::Display for StudyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some((l, c)) = self.location {
            write!(f, ":{l}:{c}")?;
        }
        write!(f, ": ")?;
        if let Some(p) = &self.path {
            write!(f, "{p}: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for StudyError {}

/// The study text and its key spans, to locate errors.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    pub file: String,
    pub text: String,
    index: Vec<(String, Range<usize>)>,
}

impl Source {
    pub fn new(file: &str, text: &str) -> Self {
        let mut index = Vec::new();
        if let Ok(table) = DeTable::parse(text) {
            walk_table(&mut index, "", table.get_ref());
        }
        Self {
            file: file.to_owned(),
            text: text.to_owned(),
            index,
        }
    }

    /// An error at the study key `path` (located at its value, or the nearest enclosing key
    /// present in the text).
    pub fn at(&self, path: &str, message: impl Into<String>) -> StudyError {
        let mut p = path.to_owned();
        let span = loop {
            if let Some((_, s)) = self.index.iter().find(|(q, _)| *q == p) {
                break Some(s.clone());
            }
            match p.rfind(['.', '[']) {
                Some(cut) => p.truncate(cut),
                None => break None,
            }
        };
        StudyError {
            file: self.file.clone(),
            location: span.map(|s| line_col(&self.text, s.start)),
            path: Some(path.to_owned()),
            message: message.into(),
        }
    }

    /// A `toml` parse or deserialisation error, located by its span.
    pub fn toml_error(&self, e: &toml::de::Error) -> StudyError {
        let span = e.span();
        let path = span.as_ref().and_then(|s| {
            self.index
                .iter()
                .filter(|(_, r)| r.start <= s.start && s.start < r.end.max(r.start + 1))
                .min_by_key(|(_, r)| r.end - r.start)
                .map(|(p, _)| p.clone())
        });
        StudyError {
            file: self.file.clone(),
            location: span.map(|s| line_col(&self.text, s.start)),
            path,
            message: crate::scenario::diagnostic::shorten_numbers(e.message().trim()),
        }
    }
}

fn walk_table(index: &mut Vec<(String, Range<usize>)>, prefix: &str, table: &DeTable<'_>) {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        index.push((path.clone(), v.span()));
        walk_value(index, &path, v.get_ref());
    }
}

fn walk_value(index: &mut Vec<(String, Range<usize>)>, path: &str, v: &DeValue<'_>) {
    match v {
        DeValue::Table(t) => walk_table(index, path, t),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                let p = format!("{path}[{i}]");
                index.push((p.clone(), item.span()));
                walk_value(index, &p, item.get_ref());
            }
        }
        _ => {}
    }
}

/// (1-based line, 1-based column in characters) of byte offset `pos`.
fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = &text[..pos];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..pos].chars().count() + 1)
}

/// `x` for a message: the shortest text that reads back as `x`, in scientific notation outside
/// [1e-4, 1e15) (`smqt_core::shown::Num`, the one number rule of every message).
pub fn number(x: f64) -> String {
    smqt_core::shown::Num(x).to_string()
}

/// Levenshtein distance, for "did you mean" hints.
pub(crate) fn closest<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1; b.len() + 1];
            for (j, cb) in b.iter().enumerate() {
                cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                    .min(prev[j + 1] + 1)
                    .min(cur[j] + 1);
            }
            prev = cur;
        }
        prev[b.len()]
    }
    candidates
        .into_iter()
        .map(|c| (distance(word, c), c))
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_map_to_lines_and_columns() {
        let text = "[study]\nbase = \"x\"\n[[axis]]\nkey = \"seed\"\nvalues = [1, 2]\n";
        let s = Source::new("s.toml", text);
        let e = s.at("axis[0].values[1]", "bad");
        assert_eq!(e.to_string(), "s.toml:5:14: axis[0].values[1]: bad");
        // a missing key is located at its nearest enclosing key
        let e = s.at("axis[0].linspace", "bad");
        assert_eq!(e.location, Some((3, 1)));
        assert_eq!(closest("tip_rsm", ["tip_rms", "tip_max"]), Some("tip_rms"));
    }
}
