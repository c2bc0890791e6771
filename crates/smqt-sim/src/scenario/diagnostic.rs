//! Located errors of scenario text: `file:line:column`, the key path, the source line with a
//! caret and a hint ("did you mean `phi_deg`?"). What `smqt check` prints after `error: ` and
//! what Python's `ConfigError` says for a scenario file are this one rendering
//! ([`super::Scenario::from_toml_source`]).
//!
//! The `toml` crate reports a byte span for every parse and deserialisation error (unknown keys,
//! wrong types). Values that parse but are out of range are found later, by validation, which
//! names a key path (`model.attachments[1].phi_deg`); [`SpanIndex`] maps between the two so that
//! both kinds of error point at the offending text.

use std::fmt;
use std::ops::Range;

use toml::de::{DeTable, DeValue};

use super::ScenarioError;

/// One located input error, printed as
///
/// ```text
/// error: scenarios/x.toml:12:1: controller.kp: unknown field `kp`
///    |
/// 12 | kp = 3.0
///    | ^^
///    = hint: did you mean `k_p`?
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// File name as given on the command line.
    pub file: String,
    /// 1-based line, when the location is known.
    pub line: Option<usize>,
    /// 1-based column (in characters), when the location is known.
    pub column: Option<usize>,
    /// Dotted key path (`a.b[2].c`), when known.
    pub key_path: Option<String>,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub hint: Option<String>,
    /// The source line and a caret marker under the span.
    pub excerpt: Option<(String, usize, usize)>,
}

impl Diagnostic {
    /// A diagnostic located at `span` in `text`.
    pub fn at(
        file: &str,
        text: &str,
        span: Option<Range<usize>>,
        message: impl Into<String>,
    ) -> Self {
        let mut d = Diagnostic {
            file: file.to_owned(),
            line: None,
            column: None,
            key_path: None,
            message: message.into(),
            hint: None,
            excerpt: None,
        };
        if let Some(span) = span {
            let (line, col, src_line) = line_col(text, span.start);
            let width = text[span.start.min(text.len())..span.end.min(text.len())]
                .lines()
                .next()
                .map(|s| s.chars().count())
                .unwrap_or(1)
                .max(1);
            d.line = Some(line);
            d.column = Some(col);
            d.excerpt = Some((src_line.to_owned(), col, width));
        }
        d
    }

    /// Sets the key path.
    pub fn with_path(mut self, path: Option<String>) -> Self {
        self.key_path = path;
        self
    }

    /// Sets the hint.
    pub fn with_hint(mut self, hint: Option<String>) -> Self {
        self.hint = hint;
        self
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let (Some(l), Some(c)) = (self.line, self.column) {
            write!(f, ":{l}:{c}")?;
        }
        write!(f, ": ")?;
        // what the file holds is shown with its control characters escaped (a raw escape
        // sequence or newline in a key, a value or the excerpt would forge the terminal's output)
        let shown = |t: &str| crate::show_path::text(t).to_string();
        if let Some(p) = &self.key_path {
            write!(f, "{}: ", shown(p))?;
        }
        write!(f, "{}", shown(&self.message))?;
        if let (Some((src, col, width)), Some(line)) = (&self.excerpt, self.line) {
            let gutter = line.to_string().len();
            // the caret under the escaped text: columns counted in shown characters
            let before: String = src.chars().take(col - 1).collect();
            let span: String = src.chars().skip(col - 1).take(*width).collect();
            let pad = shown(&before).chars().count();
            let under = shown(&span).chars().count().max(1);
            write!(
                f,
                "\n{:gutter$} |\n{line} | {}\n{:gutter$} | {}{}",
                "",
                shown(src),
                "",
                " ".repeat(pad),
                "^".repeat(under)
            )?;
        }
        if let Some(h) = &self.hint {
            write!(f, "\n  = hint: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostic {}

/// (1-based line, 1-based column in chars, the line's text) of byte offset `pos`.
pub fn line_col(text: &str, pos: usize) -> (usize, usize, &str) {
    let pos = pos.min(text.len());
    let before = &text[..pos];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line_end = text[line_start..]
        .find('\n')
        .map(|i| line_start + i)
        .unwrap_or(text.len());
    let col = text[line_start..pos].chars().count() + 1;
    (line, col, text[line_start..line_end].trim_end_matches('\r'))
}

/// Every key of a TOML document with its key span and value span.
#[derive(Clone, Debug, Default)]
pub struct SpanIndex {
    entries: Vec<Entry>,
}

#[derive(Clone, Debug)]
struct Entry {
    path: String,
    key: Option<Range<usize>>,
    value: Range<usize>,
}

impl SpanIndex {
    /// Indexes `text` (which must parse as TOML; otherwise the index is empty).
    pub fn new(text: &str) -> Self {
        let mut idx = SpanIndex::default();
        if let Ok(table) = DeTable::parse(text) {
            idx.walk_table("", table.get_ref());
        }
        idx
    }

    fn walk_table(&mut self, prefix: &str, table: &DeTable<'_>) {
        for (k, v) in table.iter() {
            let path = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            self.entries.push(Entry {
                path: path.clone(),
                key: Some(k.span()),
                value: v.span(),
            });
            self.walk_value(&path, v.get_ref());
        }
    }

    fn walk_value(&mut self, path: &str, v: &DeValue<'_>) {
        match v {
            DeValue::Table(t) => self.walk_table(path, t),
            DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    self.entries.push(Entry {
                        path: p.clone(),
                        key: None,
                        value: item.span(),
                    });
                    self.walk_value(&p, item.get_ref());
                }
            }
            _ => {}
        }
    }

    /// The innermost key path whose key or value span contains `span.start`.
    pub fn path_at(&self, span: &Range<usize>) -> Option<String> {
        let pos = span.start;
        let mut best: Option<(&Entry, usize)> = None;
        for e in &self.entries {
            for r in e.key.iter().chain(std::iter::once(&e.value)) {
                let contains =
                    r.start <= pos && (pos < r.end || (r.start == r.end && pos == r.start));
                if contains {
                    let w = r.end - r.start;
                    if best.is_none_or(|(_, bw)| w < bw) {
                        best = Some((e, w));
                    }
                }
            }
        }
        best.map(|(e, _)| e.path.clone())
    }

    /// The span of the value at `path` (or of its key, `key = true`), if present in the file.
    pub fn span_of(&self, path: &str, key: bool) -> Option<Range<usize>> {
        let e = self.entries.iter().find(|e| e.path == path)?;
        if key {
            e.key.clone().or(Some(e.value.clone()))
        } else {
            Some(e.value.clone())
        }
    }

    /// The longest prefix of `path` present in the file (for errors about missing keys).
    pub fn nearest(&self, path: &str) -> Option<(String, Range<usize>)> {
        let mut p = path.to_owned();
        loop {
            if let Some(s) = self.span_of(&p, true) {
                return Some((p, s));
            }
            let cut = p.rfind(['.', '['])?;
            p.truncate(cut);
        }
    }
}

/// Levenshtein distance (for "did you mean" hints).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest of `candidates` to `word`, if reasonably close, ranked (case-insensitively):
/// 1. the word itself;
/// 2. a candidate that starts with the word (`phi` → `phi_deg`; the shortest such), or that the
///    word starts with (`physics_hz` → `physics`; the longest such, at least 3 characters);
/// 3. a candidate that contains the word (`thrust_max` → `rotor_thrust_max`; at least 3
///    characters; the shortest such);
/// 4. the smallest edit distance, at most a third of the longer length (and at least 2).
///
/// Prefixes come before edit distance because a truncated key is the common typo: `phi` is one
/// edit from `p` but a prefix of `phi_deg`.
pub fn closest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let candidates: Vec<&'a str> = candidates.into_iter().collect();
    let w = word.to_lowercase();
    let lower = |c: &str| c.to_lowercase();
    if let Some(c) = candidates.iter().copied().find(|c| lower(c) == w) {
        return Some(c);
    }
    let starts = candidates
        .iter()
        .copied()
        .filter(|c| !w.is_empty() && lower(c).starts_with(&w))
        .min_by_key(|c| c.len());
    let started = candidates
        .iter()
        .copied()
        .filter(|c| c.len() >= 3 && w.starts_with(&lower(c)))
        .max_by_key(|c| c.len());
    if let Some(c) = starts.or(started) {
        return Some(c);
    }
    if w.chars().count() >= 3 {
        if let Some(c) = candidates
            .iter()
            .copied()
            .filter(|c| lower(c).contains(&w))
            .min_by_key(|c| c.len())
        {
            return Some(c);
        }
    }
    candidates
        .into_iter()
        .map(|c| (edit_distance(&w, &lower(c)), c))
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Hint for a serde/toml error message: "did you mean" for unknown fields and variants, the
/// expected list otherwise.
pub fn hint_for_message(message: &str) -> Option<String> {
    // serde: "unknown field `kp`, expected one of `k_p`, `k_v`" / "expected `a` or `b`"
    for what in ["unknown field `", "unknown variant `"] {
        if let Some(rest) = message.split(what).nth(1) {
            let word = rest.split('`').next().unwrap_or("");
            let expected: Vec<&str> = rest
                .split("expected")
                .nth(1)
                .map(|e| e.split('`').skip(1).step_by(2).collect())
                .unwrap_or_default();
            if let Some(c) = closest(word, expected.iter().copied()) {
                return Some(format!("did you mean `{c}`?"));
            }
            if !expected.is_empty() {
                let kind = if what.contains("field") {
                    "keys"
                } else {
                    "values"
                };
                return Some(format!("valid {kind} here: {}", expected.join(", ")));
            }
            if message.contains("there are no fields") {
                return Some("this table takes no keys".into());
            }
        }
    }
    if message.starts_with("invalid type") {
        return Some(
            "check the value's type (numbers: 1.0 for a float; strings need quotes; vectors are [x, y, z])"
                .into(),
        );
    }
    if message.starts_with("missing field") {
        return Some("add the key (see scenarios/README.md for every key and its default)".into());
    }
    None
}

/// Turns a `toml` error into a located [`Diagnostic`] (key path, line, column, hint).
/// `text` with every number of more than 20 digits (a float serde quotes in full: ``invalid
/// type: floating point `1000…0`, expected u64`` for `1e300`) rewritten by the one number rule
/// (`smqt_core::shown::Num`: `1e300`). Shorter numbers, and digits inside a word (a key named
/// `pa444…4ss` is quoted as written), are left alone.
pub fn shorten_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        let tail = &rest[start..];
        let end = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(tail.len());
        let digits = &tail[..end];
        let word = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
        let in_word = word(rest[..start].chars().next_back()) || word(tail[end..].chars().next());
        out.push_str(&rest[..start]);
        match digits.parse::<f64>() {
            Ok(x) if digits.len() > 20 && !in_word => {
                out.push_str(&smqt_core::shown::Num(x).to_string())
            }
            _ => out.push_str(digits),
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

pub fn from_toml_error(file: &str, text: &str, err: &toml::de::Error) -> Diagnostic {
    let span = err.span();
    let index = SpanIndex::new(text);
    let path = span.as_ref().and_then(|s| index.path_at(s));
    let message = shorten_numbers(err.message().trim());
    let hint = hint_for_message(&message);
    Diagnostic::at(file, text, span, message)
        .with_path(path)
        .with_hint(hint)
}

/// A hint for a validation message.
pub fn hint_for_validation(path: &str, message: &str) -> Option<String> {
    let section = path.split(['.', '[']).next().unwrap_or(path);
    let doc =
        format!("see scenarios/README.md, `[{section}]`, for the allowed values and defaults");
    if message.contains("divide the physics rate") {
        return Some(format!(
            "choose rates so that rates.physics is a whole multiple of this rate; {doc}"
        ));
    }
    if message.contains("required") || message.contains("give a `preset`") {
        return Some(format!("add the key; {doc}"));
    }
    Some(doc)
}

/// A validation error located in `text` (at the key's value, or the nearest enclosing key when
/// the value came from a default or a preset).
pub fn locate_validation(
    file: &str,
    text: &str,
    err: &ScenarioError,
    prefix_to_strip: &str,
) -> Diagnostic {
    let index = SpanIndex::new(text);
    let path = err.path.strip_prefix(prefix_to_strip).unwrap_or(&err.path);
    let (span, shown_path) = match index.span_of(path, false) {
        Some(s) => (Some(s), err.path.clone()),
        None => match index.nearest(path) {
            Some((_, s)) => (Some(s), err.path.clone()),
            None => (None, err.path.clone()),
        },
    };
    let mut message = err.message.clone();
    if span.is_some() && index.span_of(path, false).is_none() {
        message.push_str(" (the value comes from a default or the preset)");
    }
    Diagnostic::at(file, text, span, message)
        .with_path(Some(shown_path))
        .with_hint(hint_for_validation(&err.path, &err.message))
}

/// A `toml` error as a located [`Diagnostic`] (see [`from_toml_error`]), with one
/// refinement: serde buffers an internally tagged table (`[reference]`, tagged by `kind`)
/// before it deserialises the variant, so `toml` can only point at the table for a wrong array
/// length inside it ("invalid length 2, expected an array of length 3"). Then the diagnostic
/// points at the first array of that length below the table (the key, e.g. `reference.tip`).
pub fn toml_diagnostic(file: &str, text: &str, err: &toml::de::Error) -> Diagnostic {
    let d = from_toml_error(file, text, err);
    let length = err
        .message()
        .strip_prefix("invalid length ")
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.trim().parse::<usize>().ok());
    let (Some(length), Some(table)) = (length, d.key_path.clone()) else {
        return d;
    };
    let Ok(doc) = DeTable::parse(text) else {
        return d;
    };
    let mut arrays = Vec::new();
    arrays_in_table("", doc.get_ref(), &mut arrays);
    let below =
        |p: &str| p.starts_with(&format!("{table}.")) || p.starts_with(&format!("{table}["));
    match arrays
        .into_iter()
        .find(|(p, n, _)| *n == length && below(p))
    {
        Some((path, _, span)) => Diagnostic::at(file, text, Some(span), d.message.clone())
            .with_path(Some(path))
            .with_hint(d.hint.clone()),
        None => d,
    }
}

/// Every array below `table` as (key path, length, value span), in file order.
fn arrays_in_table(
    prefix: &str,
    table: &DeTable<'_>,
    out: &mut Vec<(String, usize, Range<usize>)>,
) {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        arrays_in_value(&path, v.get_ref(), v.span(), out);
    }
}

fn arrays_in_value(
    path: &str,
    v: &DeValue<'_>,
    span: Range<usize>,
    out: &mut Vec<(String, usize, Range<usize>)>,
) {
    match v {
        DeValue::Table(t) => arrays_in_table(path, t, out),
        DeValue::Array(a) => {
            out.push((path.to_owned(), a.len(), span));
            for (i, item) in a.iter().enumerate() {
                arrays_in_value(&format!("{path}[{i}]"), item.get_ref(), item.span(), out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str =
        "name = \"x\"\n[model]\nmass = 1.0\n[[model.quad]]\nk = [1, 2]\n[[model.quad]]\nk = 3\n";

    /// serde's full-length float is shortened; a digit run inside a word (a key the user named)
    /// and short numbers are quoted as written (the fuzz target `study` found the word case).
    /// Issue #24's trial: a raw escape sequence in a scenario string came back raw in the
    /// excerpt (and would recolour or clear the terminal); it is escaped, and the caret still
    /// sits under the span.
    #[test]
    fn control_characters_in_the_excerpt_are_escaped_under_the_caret() {
        let text = "name = \"a\u{1b}[2J\"\nbad = 1\n";
        let at = text.find("bad").unwrap();
        let d = Diagnostic::at("f.toml", text, Some(at..at + 3), "unknown field `bad`");
        assert!(!d.to_string().contains('\u{1b}'));
        let text = "name = \"a\u{1b}[2J\" x = \u{202e}1\n";
        let at = text.find('x').unwrap();
        let d = Diagnostic::at("f.toml", text, Some(at..at + 1), "`x\u{1b}`: no such key");
        let shown = d.to_string();
        assert!(
            !shown.contains('\u{1b}') && !shown.contains('\u{202e}'),
            "{shown}"
        );
        let lines: Vec<&str> = shown.lines().collect();
        assert!(lines[0].ends_with("`x\\u{1b}`: no such key"), "{shown}");
        // the caret under `x` in the escaped line
        let src = lines[2];
        let caret = lines[3];
        assert_eq!(
            src.find(" x ").unwrap() + 1,
            caret.find('^').unwrap(),
            "{shown}"
        );
    }

    #[test]
    fn long_numbers_are_shortened_but_words_are_not() {
        let big = format!("{}", 1e300);
        let m = format!("invalid type: floating point `{big}`, expected u32");
        assert_eq!(
            shorten_numbers(&m),
            "invalid type: floating point `1e300`, expected u32"
        );
        let key = format!("unknown field `pa{}ss`, expected `pass`", "4".repeat(46));
        assert_eq!(shorten_numbers(&key), key);
        assert_eq!(
            shorten_numbers("got 0.025 at line 12"),
            "got 0.025 at line 12"
        );
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 4), (2, 2, "cd"));
        assert_eq!(line_col("ab\ncd", 0), (1, 1, "ab"));
    }

    #[test]
    fn index_maps_paths_and_spans() {
        let idx = SpanIndex::new(DOC);
        let s = idx.span_of("model.mass", false).unwrap();
        assert_eq!(&DOC[s.clone()], "1.0");
        assert_eq!(idx.path_at(&s).as_deref(), Some("model.mass"));
        let s = idx.span_of("model.quad[1].k", false).unwrap();
        assert_eq!(&DOC[s.clone()], "3");
        assert_eq!(idx.path_at(&s).as_deref(), Some("model.quad[1].k"));
        let s = idx.span_of("model.quad[0].k[1]", false).unwrap();
        assert_eq!(&DOC[s], "2");
        assert_eq!(idx.nearest("model.quad[1].zzz").unwrap().0, "model.quad[1]");
    }

    #[test]
    fn hints() {
        let m = "unknown field `kp`, expected one of `k_p`, `k_v`";
        assert_eq!(hint_for_message(m).unwrap(), "did you mean `k_p`?");
        let m = "unknown field `zzzzzz`, expected `k_p` or `k_v`";
        assert!(hint_for_message(m).unwrap().contains("k_p, k_v"));
    }

    #[test]
    fn suggestions_prefer_prefixes_and_substrings_to_edit_distance() {
        let att = ["r", "p", "phi_deg"];
        assert_eq!(closest("phi", att), Some("phi_deg"));
        assert_eq!(closest("Phi_Deg", att), Some("phi_deg"));
        assert_eq!(closest("p", att), Some("p"));
        assert_eq!(
            closest("physics_hz", ["physics", "attitude"]),
            Some("physics")
        );
        let quad = [
            "mass",
            "arm_length",
            "rotor_thrust_max",
            "rotor_thrust_coefficient",
        ];
        assert_eq!(closest("thrust_max", quad), Some("rotor_thrust_max"));
        assert_eq!(closest("physiks", ["physics", "control"]), Some("physics"));
        assert_eq!(closest("kp", ["k_p", "k_v"]), Some("k_p"));
        assert_eq!(closest("zzzzzz", ["k_p", "k_v"]), None);
        let m = "unknown field `phi`, expected one of `r`, `p`, `phi_deg`";
        assert_eq!(hint_for_message(m).unwrap(), "did you mean `phi_deg`?");
    }

    const GOOD: &str = "duration = 2.0\n[model]\npreset = \"s3qt\"\n[reference]\nkind = \"hold\"\ntip = [0.0, 0.0, -1.0]\n";

    fn source_error(text: &str) -> String {
        crate::scenario::Scenario::from_toml_source("t.toml", text)
            .unwrap_err()
            .to_string()
    }

    /// Issue #11 item 6, in the library entry Python uses: a wrong-length `tip` in the tagged
    /// `[reference]` table is located at its key (line 6, column 7), not the header (line 4).
    #[test]
    fn source_error_locates_a_wrong_length_tip_at_its_key() {
        let e = source_error(&GOOD.replace("tip = [0.0, 0.0, -1.0]", "tip = [0.0, -1.0]"));
        assert!(
            e.starts_with(
                "t.toml:6:7: reference.tip: invalid length 2, expected an array of length 3"
            ),
            "{e}"
        );
    }

    /// Issue #11 item 6: the typo `phi` is offered `phi_deg` (not `p`), with its location.
    #[test]
    fn source_error_offers_phi_deg_for_phi() {
        let e = source_error(&GOOD.replace(
            "preset = \"s3qt\"",
            "preset = \"s3qt\"\n[[model.attachments]]\nr = [0.3, 0.0, 0.0]\np = [0.0, 0.0, -1.0]\nphi = 30.0",
        ));
        assert!(
            e.starts_with("t.toml:7:1: model.attachments[0].phi: unknown field `phi`"),
            "{e}"
        );
        assert!(e.ends_with("= hint: did you mean `phi_deg`?"), "{e}");
    }

    /// A validation error (no parse error) is located at the value, with a hint.
    #[test]
    fn source_error_locates_validation_at_the_value() {
        let e = source_error(&GOOD.replace("duration = 2.0", "duration = -2.0"));
        assert!(e.starts_with("t.toml:1:12: duration: "), "{e}");
        assert!(e.contains("= hint: "), "{e}");
    }

    #[test]
    fn renders_location() {
        let d =
            Diagnostic::at("f.toml", DOC, Some(19..23), "bad").with_path(Some("model.mass".into()));
        let s = d.to_string();
        assert!(s.starts_with("f.toml:3:1: model.mass: bad"), "{s}");
        assert!(s.contains("3 | mass = 1.0"), "{s}");
    }
}
