//! [`ScenarioError`]: input a user wrote that cannot be used, and where it is.

use std::fmt;
use std::path::PathBuf;

/// The longest key path kept in a [`ScenarioError`], in bytes: a longer one (a 1 MB key) is cut.
pub const MAX_KEY_LEN: usize = 120;
/// The longest message kept in a [`ScenarioError`], in bytes.
pub const MAX_MESSAGE_LEN: usize = 400;

/// Where a scenario problem is: a place in the file, or a `--set` argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// In the file: 1-based line and column (0, 0 when the problem has no place in the file).
    File {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// In an override, `--set KEY=VALUE` (the argument as the user gave it, cut if long).
    Override(String),
}

/// A scenario that could not be used: what is wrong, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0 when the problem has no place in the file, or is in an override).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The key path, e.g. `vehicle.mass` or `plan.phase[2].law.accel` (empty for syntax errors).
    /// At most [`MAX_KEY_LEN`] bytes.
    pub key: String,
    /// What is wrong and what was expected. At most [`MAX_MESSAGE_LEN`] bytes.
    pub message: String,
    /// The `--set` argument the problem comes from, if any.
    pub argument: Option<String>,
}

/// `text` cut to at most `max` bytes on a character boundary, with an ellipsis when cut.
#[must_use]
pub fn shorten(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max.saturating_sub(3);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes)", &text[..end], text.len())
}

impl ScenarioError {
    /// An error at a place in the file; the key and message are cut to their bounds.
    #[must_use]
    pub fn new(file: PathBuf, origin: Origin, key: &str, message: &str) -> Self {
        let (line, column, argument) = match origin {
            Origin::File { line, column } => (line, column, None),
            Origin::Override(argument) => (0, 0, Some(shorten(&argument, MAX_KEY_LEN))),
        };
        Self {
            file,
            line,
            column,
            key: shorten(key, MAX_KEY_LEN),
            message: shorten(message, MAX_MESSAGE_LEN),
            argument,
        }
    }

    /// Where the problem is.
    #[must_use]
    pub fn origin(&self) -> Origin {
        match &self.argument {
            Some(argument) => Origin::Override(argument.clone()),
            None => Origin::File {
                line: self.line,
                column: self.column,
            },
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.argument {
            Some(argument) => write!(f, "{}: --set {argument}: ", self.file.display())?,
            None if self.line == 0 => write!(f, "{}: ", self.file.display())?,
            None => write!(f, "{}:{}:{}: ", self.file.display(), self.line, self.column)?,
        }
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ScenarioError {}
