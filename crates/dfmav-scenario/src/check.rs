//! The [`Checker`]: every validation of a scenario value goes through it, so every message has
//! the same shape and names the key the user wrote.

use super::locate::Locator;
use super::ranges::{KeyRange, number, range_of};
use crate::error::ScenarioError;

/// Checks values against their documented ranges and builds located errors.
pub(crate) struct Checker<'a> {
    pub(crate) locate: Locator<'a>,
}

fn describe(r: &KeyRange) -> String {
    format!("[{}, {}] {}", number(r.min), number(r.max), r.unit)
}

impl Checker<'_> {
    /// An error at `key`.
    pub(crate) fn error(&self, key: &str, message: impl AsRef<str>) -> ScenarioError {
        self.locate.at_key(key, message.as_ref())
    }

    /// An error blamed on the first of `keys` that an override sets, else the first that the
    /// file sets (a derived value that fails names what the user wrote, not a default): `keys`
    /// lists the keys the value depends on, most specific first.
    pub(crate) fn blame(&self, keys: &[&str], message: impl AsRef<str>) -> ScenarioError {
        // An override is the newest change: blame it before the file.
        let key = keys
            .iter()
            .find(|k| self.locate.override_of(k).is_some())
            .or_else(|| keys.iter().find(|k| self.locate.written(k)))
            .or(keys.first())
            .copied()
            .unwrap_or("");
        self.error(key, message)
    }

    /// `true` when the user wrote `key`.
    pub(crate) fn written(&self, key: &str) -> bool {
        self.locate.written(key)
    }

    /// A finite number inside the key's range ([`super::ranges::KEY_RANGES`]).
    pub(crate) fn number(&self, key: &str, value: f64) -> Result<f64, ScenarioError> {
        let Some(range) = range_of(key) else {
            // Every numeric key has a range (a unit test walks the default scenario).
            return self.finite(key, value);
        };
        if !value.is_finite() {
            return Err(self.error(
                key,
                format!(
                    "expected a finite number in {}, found {}",
                    describe(range),
                    number(value)
                ),
            ));
        }
        if value < range.min || value > range.max {
            return Err(self.error(
                key,
                format!(
                    "expected a value in {}, found {}",
                    describe(range),
                    number(value)
                ),
            ));
        }
        Ok(value)
    }

    /// An integer inside the key's range.
    pub(crate) fn count(&self, key: &str, value: u64) -> Result<u64, ScenarioError> {
        if let Some(range) = range_of(key) {
            let v = value as f64;
            if v < range.min || v > range.max {
                return Err(self.error(
                    key,
                    format!(
                        "expected a whole number in {}, found {value}",
                        describe(range)
                    ),
                ));
            }
        }
        Ok(value)
    }

    /// A list length inside the key's range.
    pub(crate) fn length(&self, key: &str, length: usize) -> Result<(), ScenarioError> {
        if let Some(range) = range_of(key) {
            let v = length as f64;
            if v < range.min || v > range.max {
                return Err(self.error(
                    key,
                    format!(
                        "expected between {} and {} {}, found {length}",
                        number(range.min),
                        number(range.max),
                        range.unit
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A finite number.
    pub(crate) fn finite(&self, key: &str, value: f64) -> Result<f64, ScenarioError> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.error(key, format!("expected a finite number, found {value}")))
        }
    }

    /// An optional number inside its range.
    pub(crate) fn optional(
        &self,
        key: &str,
        value: Option<f64>,
    ) -> Result<Option<f64>, ScenarioError> {
        value.map(|v| self.number(key, v)).transpose()
    }

    /// A time in seconds inside the key's range, as whole nanoseconds.
    pub(crate) fn nanos(&self, key: &str, value: f64) -> Result<i64, ScenarioError> {
        let value = self.number(key, value)?;
        Ok((value * 1e9).round() as i64)
    }
}
