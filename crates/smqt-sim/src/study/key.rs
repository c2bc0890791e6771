//! Scenario key paths (`disturbances.wind.gusts[0].peak[1]`, `model.attachments[*].phi_deg`) and
//! setting a value at one in a scenario's TOML tree.
//!
//! A path is dot-separated keys, each optionally followed by `[i]` (one array element) or `[*]`
//! (every element). Setting walks the tree: a missing table on the way is created (so that a key
//! the base leaves at its default, or a section it leaves out, can be set), a missing array or an
//! index past the end is an error, and the leaf is inserted or replaced. Whether the key exists
//! and the value is in range is for the scenario's own deserialisation and compile step to say
//! (unknown keys are rejected there, with the valid keys listed).

use std::fmt;

/// One step of a key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// One array element.
    Index(usize),
    /// Every array element (`[*]`).
    All,
}

/// A parsed scenario key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyPath {
    text: String,
    segments: Vec<Segment>,
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl KeyPath {
    /// Parses `a.b[2].c[*]`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut segments = Vec::new();
        if text.trim().is_empty() {
            return Err("empty key path".into());
        }
        for part in text.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
            if name.is_empty() || !name.chars().all(valid) {
                return Err(format!(
                    "`{text}`: `{part}` is not a key (keys are letters, digits, `_`, `-`; \
                     elements are `key[0]` or `key[*]`)"
                ));
            }
            segments.push(Segment::Key(name.to_owned()));
            while !rest.is_empty() {
                let close = rest
                    .find(']')
                    .ok_or_else(|| format!("`{text}`: unclosed `[` in `{part}`"))?;
                let inner = &rest[1..close];
                segments.push(if inner == "*" {
                    Segment::All
                } else {
                    Segment::Index(inner.parse().map_err(|_| {
                        format!("`{text}`: `[{inner}]` is not an index (a number ≥ 0 or `*`)")
                    })?)
                });
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return Err(format!("`{text}`: unexpected `{rest}` after `]`"));
                }
            }
        }
        Ok(Self {
            text: text.to_owned(),
            segments,
        })
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Sets `value` at this path in `tree` (see the module doc).
    pub fn set(&self, tree: &mut toml::Table, value: &toml::Value) -> Result<(), String> {
        let mut root = toml::Value::Table(std::mem::take(tree));
        let r = set_in(&mut root, &self.segments, value, &mut String::new());
        if let toml::Value::Table(t) = root {
            *tree = t;
        }
        r
    }
}

fn set_in(
    node: &mut toml::Value,
    path: &[Segment],
    value: &toml::Value,
    at: &mut String,
) -> Result<(), String> {
    let Some((first, rest)) = path.split_first() else {
        *node = value.clone();
        return Ok(());
    };
    match first {
        Segment::Key(k) => {
            let toml::Value::Table(t) = node else {
                return Err(format!("`{at}` is not a table, so it has no key `{k}`"));
            };
            let here = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            if !t.contains_key(k) {
                match rest.first() {
                    None => {}
                    Some(Segment::Key(_)) => {
                        t.insert(k.clone(), toml::Value::Table(toml::Table::new()));
                    }
                    Some(_) => {
                        return Err(format!(
                            "`{here}` is not in the base scenario, so it has no elements to set"
                        ))
                    }
                }
            }
            if rest.is_empty() {
                t.insert(k.clone(), value.clone());
                return Ok(());
            }
            let child = t.get_mut(k).ok_or_else(|| format!("no key `{here}`"))?;
            *at = here;
            set_in(child, rest, value, at)
        }
        Segment::Index(i) => {
            let toml::Value::Array(a) = node else {
                return Err(format!("`{at}` is not an array"));
            };
            let len = a.len();
            let child = a.get_mut(*i).ok_or_else(|| {
                format!("`{at}[{i}]`: index out of range (the base scenario has {len})")
            })?;
            *at = format!("{at}[{i}]");
            set_in(child, rest, value, at)
        }
        Segment::All => {
            let toml::Value::Array(a) = node else {
                return Err(format!("`{at}` is not an array"));
            };
            if a.is_empty() {
                return Err(format!("`{at}[*]`: the base scenario's array is empty"));
            }
            let base = at.clone();
            for (i, child) in a.iter_mut().enumerate() {
                *at = format!("{base}[{i}]");
                set_in(child, rest, value, at)?;
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_set() {
        let mut t: toml::Table =
            toml::from_str("a = 1\n[b]\nc = [[1, 2], [3, 4]]\n[[d]]\nx = 1\n[[d]]\nx = 2\n")
                .unwrap();
        let v = toml::Value::Float(9.5);
        KeyPath::parse("b.c[1][0]")
            .unwrap()
            .set(&mut t, &v)
            .unwrap();
        KeyPath::parse("d[*].x").unwrap().set(&mut t, &v).unwrap();
        KeyPath::parse("e.f").unwrap().set(&mut t, &v).unwrap();
        let expect: toml::Table = toml::from_str(
            "a = 1\n[b]\nc = [[1, 2], [9.5, 4]]\n[[d]]\nx = 9.5\n[[d]]\nx = 9.5\n[e]\nf = 9.5\n",
        )
        .unwrap();
        assert_eq!(t, expect);
        let e = KeyPath::parse("b.c[5]")
            .unwrap()
            .set(&mut t, &v)
            .unwrap_err();
        assert!(e.contains("out of range (the base scenario has 2)"), "{e}");
        let e = KeyPath::parse("a.z").unwrap().set(&mut t, &v).unwrap_err();
        assert!(e.contains("`a` is not a table"), "{e}");
        for bad in ["", "a..b", "a[x]", "a[1", "a[1]b"] {
            assert!(KeyPath::parse(bad).is_err(), "{bad}");
        }
    }
}
