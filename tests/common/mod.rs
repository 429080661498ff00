//! Helpers of the workspace integration tests.

#![allow(dead_code, unreachable_pub)]

use std::path::PathBuf;

use dfmav_sim::{RunReport, Scenario};

/// A file of the repository.
pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Loads a scenario of `scenarios/`.
pub fn scenario(name: &str) -> Scenario {
    dfmav_sim::scenario::load(&repo(&format!("scenarios/{name}"))).expect("scenario parses")
}

/// Parses scenario text (errors report `test.toml`).
pub fn parse(text: &str) -> Result<Scenario, dfmav_sim::ScenarioError> {
    dfmav_sim::scenario::parse(text, "test.toml".as_ref())
}

/// Runs without a log.
pub fn run(scenario: &Scenario) -> RunReport {
    dfmav_sim::run(scenario, None).expect("run")
}

/// The paper scenario's text with `[run]` settings replaced.
pub fn paper_with_run(run: &str) -> String {
    let text = std::fs::read_to_string(repo("scenarios/paper_dock_undock.toml")).unwrap();
    let start = text.find("[run]").unwrap();
    let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
    format!("{}[run]\n{run}\n{}", &text[..start], &text[end..])
}
