//! The scenario a log was run from, rebuilt from the log's `dfmav` metadata, and `dfmav info`'s
//! review with the input-box check it allows.

use std::collections::BTreeMap;
use std::path::Path;

use dfmav_log::review::{LogReview, ReviewError};

use crate::{Override, Scenario};

/// The scenario a log's metadata describes, rebuilt from its text and overrides (`None` when
/// the metadata lacks it or it no longer parses).
#[must_use]
pub fn scenario_of(metadata: &BTreeMap<String, String>) -> Option<Scenario> {
    let text = metadata.get("scenario")?;
    let overrides = metadata
        .get("overrides")
        .map(|o| {
            o.lines()
                .filter(|l| !l.is_empty())
                .map(Override::parse)
                .collect::<Result<Vec<_>, _>>()
        })
        .transpose()
        .ok()??;
    let file = metadata.get("file").map_or("scenario.toml", String::as_str);
    crate::parse_with(text, file.as_ref(), &overrides).ok()
}

/// [`dfmav_log::review::review`] of the log at `path`, its inputs checked against the box of
/// the scenario its metadata describes.
///
/// # Errors
/// The file cannot be read, or is not an MCAP log.
pub fn review(path: &Path) -> Result<LogReview, ReviewError> {
    dfmav_log::review::review(path, |metadata| {
        scenario_of(metadata).map(|s| s.config.truth)
    })
}
