//! The `dfmav` umbrella package: the CLI's run command and shared helpers for the benchmarks.

pub mod bench_frames;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `dfmav run`: returns the process exit code (0 success, 1 fault, 2 invalid input).
#[must_use]
pub fn run_command(
    scenario_path: &Path,
    output: Option<PathBuf>,
    no_log: bool,
    summary_json: Option<&Path>,
) -> ExitCode {
    let scenario = match dfmav_sim::scenario::load(scenario_path) {
        Ok(scenario) => scenario,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(2);
        }
    };
    let log = if no_log {
        None
    } else {
        Some(output.unwrap_or_else(|| {
            let stem = scenario_path
                .file_stem()
                .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("out").join(format!("{stem}.mcap"))
        }))
    };
    if let Some(parent) = log.as_deref().and_then(Path::parent) {
        if !parent.as_os_str().is_empty() {
            if let Err(error) = std::fs::create_dir_all(parent) {
                eprintln!("error: cannot create {}: {error}", parent.display());
                return ExitCode::from(2);
            }
        }
    }
    let report = match dfmav_sim::run(&scenario, log.as_deref()) {
        Ok(report) => report,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(1);
        }
    };
    println!(
        "{} ({} s, {:?} fidelity)",
        scenario.spec.name.as_deref().unwrap_or("scenario"),
        scenario.spec.run.duration,
        scenario.spec.run.fidelity
    );
    print!("{}", report.summary.timeline());
    if let Some(path) = &report.log {
        println!("log: {}", path.display());
    }
    if let Some(path) = summary_json {
        let text = match serde_json::to_string_pretty(&report.summary) {
            Ok(text) => text,
            Err(error) => {
                eprintln!("error: cannot encode the summary: {error}");
                return ExitCode::from(1);
            }
        };
        if let Err(error) = std::fs::write(path, text + "\n") {
            eprintln!("error: cannot write {}: {error}", path.display());
            return ExitCode::from(2);
        }
    }
    if report.summary.succeeded() {
        ExitCode::SUCCESS
    } else {
        if report.summary.termination == "completed" {
            let faults: Vec<&str> = report.summary.faults.iter().map(|f| f.kind).collect();
            eprintln!(
                "run ended in a fault: controller faults {}",
                faults.join(", ")
            );
        } else {
            eprintln!(
                "run ended in a fault: {}",
                report.outcome.termination.describe()
            );
        }
        ExitCode::from(1)
    }
}
