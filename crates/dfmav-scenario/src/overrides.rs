//! Overrides of scenario keys by dotted path, `--set KEY=VALUE`: the CLI's `--set`, the sweep
//! engine's variations and Python's `with_overrides` all use this one mechanism. They are
//! applied to the file's TOML before the scenario is deserialised and validated, so an override
//! is checked exactly as if the file said it, and a problem it causes names the argument.

use std::fmt;

use crate::error::{MAX_KEY_LEN, shorten};

/// One part of a key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathPart {
    /// A table key.
    Key(String),
    /// An index into an array (`plan.phase[2]`).
    Index(usize),
}

/// A parsed override: a key path and a TOML value.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// The argument as given (`vehicle.wall_position=5.1`), for messages.
    pub argument: String,
    /// The key path as written in messages (`plan.phase[2].law.accel`).
    pub key: String,
    /// The parsed path.
    pub path: Vec<PathPart>,
    /// The value.
    pub value: toml::Value,
}

/// An override that cannot be parsed or applied.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("--set {argument}: {message}")]
pub struct OverrideError {
    /// The argument (cut if long).
    pub argument: String,
    /// What is wrong.
    pub message: String,
}

impl OverrideError {
    fn new(argument: &str, message: impl Into<String>) -> Self {
        Self {
            argument: shorten(argument, MAX_KEY_LEN),
            message: shorten(&message.into(), 400),
        }
    }
}

fn parse_path(key: &str) -> Result<Vec<PathPart>, String> {
    if key.is_empty() {
        return Err("the key is empty: expected KEY=VALUE, e.g. vehicle.wall_position=5.1".into());
    }
    let mut path = Vec::new();
    for segment in key.split('.') {
        let (name, mut rest) = match segment.find('[') {
            Some(at) => (&segment[..at], &segment[at..]),
            None => (segment, ""),
        };
        let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if name.is_empty() || !name.chars().all(valid) {
            return Err(format!(
                "`{}` is not a key: keys are dotted names with optional [index], e.g. plan.phase[2].law.accel",
                shorten(segment, 60)
            ));
        }
        path.push(PathPart::Key(name.to_owned()));
        while !rest.is_empty() {
            let Some(close) = rest.find(']') else {
                return Err(format!("`{}`: unclosed `[`", shorten(segment, 60)));
            };
            let index = rest
                .get(1..close)
                .and_then(|i| i.parse::<usize>().ok())
                .ok_or_else(|| {
                    format!(
                        "`{}`: expected a whole number inside `[]`",
                        shorten(segment, 60)
                    )
                })?;
            path.push(PathPart::Index(index));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!(
                    "`{}`: unexpected text after `]`",
                    shorten(segment, 60)
                ));
            }
        }
    }
    Ok(path)
}

/// Parses `VALUE` as a TOML value (`5.1`, `true`, `"text"`, `[1, 2]`, `{ x = 1 }`); anything
/// that is not TOML is taken as a string, so `run.fidelity=rigid` works unquoted.
fn parse_value(text: &str) -> toml::Value {
    let document = format!("value = {text}");
    toml::from_str::<toml::Table>(&document)
        .ok()
        .and_then(|mut t| t.remove("value"))
        .unwrap_or_else(|| toml::Value::String(text.to_owned()))
}

impl Override {
    /// Parses `KEY=VALUE`.
    ///
    /// # Errors
    /// No `=`, or a key that is not a dotted path.
    ///
    /// # Example
    /// ```
    /// use dfmav_scenario::Override;
    /// let o = Override::parse("plan.phase[2].law.accel=0.3").unwrap();
    /// assert_eq!(o.key, "plan.phase[2].law.accel");
    /// assert_eq!(o.value, toml::Value::Float(0.3));
    /// assert_eq!(Override::parse("run.fidelity=rigid").unwrap().value, toml::Value::String("rigid".into()));
    /// ```
    pub fn parse(argument: &str) -> Result<Self, OverrideError> {
        let Some((key, value)) = argument.split_once('=') else {
            return Err(OverrideError::new(
                argument,
                "expected KEY=VALUE, e.g. vehicle.wall_position=5.1",
            ));
        };
        let mut parsed = Self::new(key.trim(), parse_value(value.trim())).map_err(|mut e| {
            e.argument = shorten(argument, MAX_KEY_LEN);
            e
        })?;
        parsed.argument = argument.to_owned();
        Ok(parsed)
    }

    /// An override of `key` (a dotted path) with a TOML value.
    ///
    /// # Errors
    /// A key that is not a dotted path.
    pub fn new(key: &str, value: toml::Value) -> Result<Self, OverrideError> {
        let argument = format!("{key}={}", display_value(&value));
        let path = parse_path(key).map_err(|m| OverrideError::new(&argument, m))?;
        Ok(Self {
            argument,
            key: key.to_owned(),
            path,
            value,
        })
    }

    /// Sets the value in a parsed document.
    ///
    /// # Errors
    /// A path through something that is not a table, or an index past the end of an array.
    pub fn apply(&self, document: &mut toml::Table) -> Result<(), OverrideError> {
        let fail = |m: String| OverrideError::new(&self.argument, m);
        let mut walked = String::new();
        let mut current = Slot::Table(document);
        for (n, part) in self.path.iter().enumerate() {
            let last = n + 1 == self.path.len();
            match part {
                PathPart::Key(name) => {
                    if !walked.is_empty() {
                        walked.push('.');
                    }
                    walked.push_str(name);
                    let Slot::Table(table) = current else {
                        return Err(fail(format!("`{walked}`: its parent is not a table")));
                    };
                    if last {
                        table.insert(name.clone(), self.value.clone());
                        return Ok(());
                    }
                    let next_is_index = matches!(self.path.get(n + 1), Some(PathPart::Index(_)));
                    if next_is_index && !table.contains_key(name) {
                        return Err(fail(format!(
                            "`{walked}` has no entries (an override can change entries, not add them)"
                        )));
                    }
                    let entry = table
                        .entry(name.clone())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                    current = match entry {
                        toml::Value::Table(t) if !next_is_index => Slot::Table(t),
                        toml::Value::Array(a) if next_is_index => Slot::Array(a),
                        _ if next_is_index => {
                            return Err(fail(format!("`{walked}` is not an array")));
                        }
                        _ => return Err(fail(format!("`{walked}` is not a table"))),
                    };
                }
                PathPart::Index(index) => {
                    walked.push_str(&format!("[{index}]"));
                    let Slot::Array(array) = current else {
                        return Err(fail(format!("`{walked}`: not an array")));
                    };
                    let length = array.len();
                    let Some(item) = array.get_mut(*index) else {
                        return Err(fail(format!(
                            "`{walked}`: index {index} is past the end (the array has {length} entries; an override can change entries, not add them)"
                        )));
                    };
                    if last {
                        *item = self.value.clone();
                        return Ok(());
                    }
                    let next_is_index = matches!(self.path.get(n + 1), Some(PathPart::Index(_)));
                    current = match item {
                        toml::Value::Table(t) if !next_is_index => Slot::Table(t),
                        toml::Value::Array(a) if next_is_index => Slot::Array(a),
                        _ => return Err(fail(format!("`{walked}` is not a table"))),
                    };
                }
            }
        }
        Ok(())
    }
}

/// A value as TOML text (`5.1`, `"rigid"`), for messages.
fn display_value(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(display_value).collect::<Vec<_>>().join(", ")
        ),
        toml::Value::Table(t) => format!(
            "{{ {} }}",
            t.iter()
                .map(|(k, v)| format!("{k} = {}", display_value(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

enum Slot<'a> {
    Table(&'a mut toml::Table),
    Array(&'a mut Vec<toml::Value>),
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.argument)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn sets_existing_and_new_keys() {
        let mut d = doc("[vehicle]\nmass = 1.5\n");
        Override::parse("vehicle.mass=2")
            .unwrap()
            .apply(&mut d)
            .unwrap();
        Override::parse("wind.x=-0.5")
            .unwrap()
            .apply(&mut d)
            .unwrap();
        assert_eq!(d["vehicle"]["mass"].as_integer(), Some(2));
        assert_eq!(d["wind"]["x"].as_float(), Some(-0.5));
    }

    #[test]
    fn indexes_arrays_of_tables() {
        let mut d = doc("[[plan.phase]]\nname = \"a\"\n[[plan.phase]]\nname = \"b\"\n");
        Override::parse("plan.phase[1].law.accel=0.3")
            .unwrap()
            .apply(&mut d)
            .unwrap();
        assert_eq!(d["plan"]["phase"][1]["law"]["accel"].as_float(), Some(0.3));
        let e = Override::parse("plan.phase[5].name=x")
            .unwrap()
            .apply(&mut d)
            .unwrap_err();
        assert!(e.message.contains("past the end"), "{e}");
    }

    #[test]
    fn bad_arguments_say_what_is_expected() {
        assert!(
            Override::parse("vehicle.mass")
                .unwrap_err()
                .message
                .contains("KEY=VALUE")
        );
        assert!(Override::parse("=1").unwrap_err().message.contains("empty"));
        assert!(
            Override::parse("a..b=1")
                .unwrap_err()
                .message
                .contains("not a key")
        );
        assert!(
            Override::parse("a[x]=1")
                .unwrap_err()
                .message
                .contains("whole number")
        );
        let mut d = doc("[vehicle]\nmass = 1.5\n");
        let e = Override::parse("vehicle.mass.value=1")
            .unwrap()
            .apply(&mut d)
            .unwrap_err();
        assert!(e.message.contains("not a table"), "{e}");
    }

    #[test]
    fn a_huge_key_is_cut_in_messages() {
        let key = "k".repeat(1 << 20);
        let e = Override::parse(&key).unwrap_err();
        assert!(e.to_string().len() < 1000);
    }
}
