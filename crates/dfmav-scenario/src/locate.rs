//! Where a problem is: byte offsets and key paths turned into line, column and key, and keys set
//! by `--set` arguments reported as those arguments.

use std::ops::Range;
use std::path::Path;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::overrides::Override;
use crate::error::{Origin, ScenarioError};

/// Turns byte offsets and key paths into places for messages.
pub(crate) struct Locator<'a> {
    pub(crate) text: &'a str,
    pub(crate) file: &'a Path,
    pub(crate) table: Option<&'a DeTable<'a>>,
    pub(crate) overrides: &'a [Override],
}

impl<'a> Locator<'a> {
    /// A locator for the text alone (no table parsed yet, no overrides).
    pub(crate) fn bare(text: &'a str, file: &'a Path) -> Self {
        Self {
            text,
            file,
            table: None,
            overrides: &[],
        }
    }

    pub(crate) fn line_column(&self, offset: usize) -> (usize, usize) {
        line_column(self.text, offset)
    }

    /// An error at a byte range of the file.
    pub(crate) fn at_span(
        &self,
        span: Option<Range<usize>>,
        key: &str,
        message: &str,
    ) -> ScenarioError {
        let (line, column) = span.map_or((0, 0), |s| self.line_column(s.start));
        ScenarioError::new(
            self.file.to_path_buf(),
            Origin::File { line, column },
            key,
            message,
        )
    }

    /// An error at a key: the `--set` argument that set it (or one of its parents), else the
    /// key's place in the file (or its deepest ancestor's).
    pub(crate) fn at_key(&self, key: &str, message: &str) -> ScenarioError {
        if let Some(o) = self.override_of(key) {
            return ScenarioError::new(
                self.file.to_path_buf(),
                Origin::Override(o.argument.clone()),
                key,
                message,
            );
        }
        let span = self.table.and_then(|t| span_of(t, key).0);
        self.at_span(span, key, message)
    }

    /// The last override that set `key` or one of its ancestors.
    pub(crate) fn override_of(&self, key: &str) -> Option<&Override> {
        self.overrides.iter().rev().find(|o| {
            key == o.key
                || key
                    .strip_prefix(o.key.as_str())
                    .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
        })
    }

    /// `true` when the user wrote `key`, or something inside it (in the file, or with `--set`).
    pub(crate) fn written(&self, key: &str) -> bool {
        let inside = |o: &Override| {
            o.key
                .strip_prefix(key)
                .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
        };
        self.override_of(key).is_some() || self.overrides.iter().any(inside) || self.in_file(key)
    }

    /// `true` when the file has `key`.
    pub(crate) fn in_file(&self, key: &str) -> bool {
        self.table.is_some_and(|t| span_of(t, key).1)
    }

    /// A TOML error (syntax or type) as a scenario error, with its key path when the table is
    /// known, and the key named for duplicates.
    pub(crate) fn toml_error(&self, error: &toml::de::Error) -> ScenarioError {
        let span = error.span();
        let message = error.message().trim();
        let key = match (self.table, &span) {
            (Some(table), Some(span)) => key_at(table, span.start, String::new()),
            (None, Some(span)) if message.starts_with("duplicate key") => {
                duplicate_key(self.text, span.clone())
            }
            _ => String::new(),
        };
        if key.is_empty() || !message.starts_with("duplicate key") {
            return self.at_span(span, &key, message);
        }
        let message = format!("duplicate key: `{key}` is set more than once");
        self.at_span(span, &key, &message)
    }
}

/// 1-based line and column of a byte offset (columns count characters).
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |nl| nl + 1);
    (line, before[start..].chars().count() + 1)
}

/// The full key path of a duplicated key: the enclosing `[table]` header and the key itself.
fn duplicate_key(text: &str, span: Range<usize>) -> String {
    let name = text
        .get(span.clone())
        .unwrap_or("")
        .trim()
        .trim_matches('"');
    let before = text.get(..span.start).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |nl| nl + 1);
    // A duplicated header (`[b]` twice) is its own path.
    if before[line_start..].trim_start().starts_with('[') {
        return name.to_owned();
    }
    let header = before[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| {
            l.trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_owned()
        });
    match header {
        Some(h) if !h.is_empty() => format!("{h}.{name}"),
        _ => name.to_owned(),
    }
}

/// The deepest key path whose key or value contains `offset`.
pub(crate) fn key_at(table: &DeTable<'_>, offset: usize, prefix: String) -> String {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        if key.span().contains(&offset) {
            return path;
        }
        let span = value.span();
        let within = span.contains(&offset) || (span.is_empty() && span.start == offset);
        match value.get_ref() {
            DeValue::Table(inner) => {
                let deeper = key_at(inner, offset, path.clone());
                if deeper != path || within {
                    return deeper;
                }
            }
            DeValue::Array(items) => {
                for (k, item) in items.iter().enumerate() {
                    let indexed = format!("{path}[{k}]");
                    if let DeValue::Table(inner) = item.get_ref() {
                        let deeper = key_at(inner, offset, indexed.clone());
                        if deeper != indexed || item.span().contains(&offset) {
                            return deeper;
                        }
                    } else if item.span().contains(&offset) {
                        return indexed;
                    }
                }
                if within {
                    return path;
                }
            }
            _ if within => return path,
            _ => {}
        }
    }
    prefix
}

/// The span of the value at a key path (`a.b[2].c`), or of its deepest existing ancestor, and
/// whether the whole path exists.
pub(crate) fn span_of(table: &DeTable<'_>, key: &str) -> (Option<Range<usize>>, bool) {
    let mut current: &DeTable<'_> = table;
    let mut best: Option<Range<usize>> = None;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let last = n + 1 == parts.len();
        let (name, index) = match part.split_once('[') {
            Some((name, rest)) => (name, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (*part, None),
        };
        let Some((found_key, value)) = current.get_key_value(name) else {
            return (best, false);
        };
        let value: &Spanned<DeValue<'_>> = value;
        best = Some(found_key.span());
        let value = match (value.get_ref(), index) {
            (DeValue::Array(items), Some(i)) => match items.get(i) {
                Some(item) => {
                    best = Some(item.span());
                    item
                }
                None => return (best, false),
            },
            _ => value,
        };
        match value.get_ref() {
            DeValue::Table(inner) if !last => current = inner,
            DeValue::Table(_) => return (best, true),
            _ if last => return (Some(value.span()), true),
            _ => return (Some(value.span()), false),
        }
    }
    (best, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_characters() {
        assert_eq!(line_column("a\nbé = 1", 5), (2, 3));
        assert_eq!(line_column("abc", 99), (1, 4));
    }

    #[test]
    fn duplicates_are_named_with_their_table() {
        let text = "[vehicle]\nmass = 1\nmass = 2\n";
        assert_eq!(duplicate_key(text, 19..23), "vehicle.mass");
        let text = "a = 1\n[b]\nc = 1\n[b]\n";
        assert_eq!(duplicate_key(text, 17..18), "b");
    }

    #[test]
    fn spans_know_whether_the_key_exists() {
        let text = "[vehicle]\nmass = 2.0\n[[plan.phase]]\nname = \"a\"\nlaw = { accel = 1.0 }\n";
        let table = DeTable::parse(text).unwrap();
        let table = table.get_ref();
        assert!(span_of(table, "vehicle.mass").1);
        assert!(!span_of(table, "vehicle.gravity").1);
        let (span, exists) = span_of(table, "plan.phase[0].law.accel");
        assert!(exists);
        assert_eq!(&text[span.unwrap()], "1.0");
        assert!(!span_of(table, "plan.phase[1].law").1);
    }
}
