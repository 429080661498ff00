//! The commands of the `dfmav` CLI, as functions that return the process exit code.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dfmav_log::LiveServer;
use dfmav_log::output::{PartialFile, check_outputs, create_parents, is_failed_name_of};
use dfmav_scenario::error::shorten;
use dfmav_scenario::{RunError, RunOptions};
use dfmav_sim::{Signal, Termination};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::common::{CliError, CommandResult, Outcome, Overrides, load, signals};

/// The range of `--speed`: slower than a thousandth of real time would take hours a second.
const MIN_SPEED: f64 = 1e-3;
/// Faster than a million times real time is no longer a live view.
const MAX_SPEED: f64 = 1e6;

/// The arguments of `dfmav run` (its command-line parser, and its library call).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct RunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// The MCAP log to write (default: `out/<scenario name>.mcap`).
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Do not write a log.
    #[arg(long, conflicts_with = "output")]
    pub no_log: bool,
    /// Write the machine-readable summary here.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Replace existing output files (atomically). Without it an existing file is never
    /// overwritten.
    #[arg(long)]
    pub force: bool,
    /// `--set KEY=VALUE`.
    #[command(flatten)]
    pub overrides: Overrides,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    /// Serve the run live to the Foxglove app (WebSocket, default 127.0.0.1:8765), paced
    /// to real time.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = dfmav_log::DEFAULT_ADDRESS)]
    pub live: Option<String>,
    /// With `--live`: simulated seconds per wall-clock second.
    #[arg(long, default_value_t = 1.0, requires = "live", value_parser = speed_factor)]
    pub speed: f64,
    /// Hardware in the loop.
    #[command(flatten)]
    pub hil: crate::hil_cli::HilArgs,
}

/// `--speed`: a factor in [`MIN_SPEED`, `MAX_SPEED`].
fn check_speed(speed: f64) -> Result<f64, String> {
    if speed.is_finite() && (MIN_SPEED..=MAX_SPEED).contains(&speed) {
        Ok(speed)
    } else {
        Err(format!(
            "--speed {speed}: expected a factor in [{MIN_SPEED}, {MAX_SPEED}]"
        ))
    }
}

/// `--speed`'s parser.
fn speed_factor(text: &str) -> Result<f64, String> {
    let speed = text
        .parse()
        .map_err(|e: std::num::ParseFloatError| e.to_string())?;
    check_speed(speed).map_err(|_| format!("expected a factor in [{MIN_SPEED}, {MAX_SPEED}]"))
}

/// `dfmav check`.
pub fn check_command(path: &Path, set: &[String]) -> CommandResult {
    let s = load(path, set)?;
    println!(
        "{}: ok ({} phases, {} s at h = {} s, tick {} s, {:?} fidelity, hash {})",
        path.display(),
        s.phase_names.len(),
        s.spec.run.duration,
        s.spec.run.step,
        s.spec.run.tick,
        s.spec.run.fidelity,
        s.hash()
    );
    Ok(Outcome::Success)
}

/// The default log of a scenario file: `out/<stem>.mcap`.
#[must_use]
pub fn default_log(scenario: &Path) -> PathBuf {
    let stem = scenario
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(format!("{stem}.mcap"))
}

/// A progress bar that appears only when stderr is a terminal and the run looks like it will
/// take more than about 2 s of wall time.
fn progress(quiet: bool) -> Option<dfmav_sim::Progress> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::hidden());
    let style = ProgressStyle::with_template("[{bar:24}] {msg}, ETA {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message("starting");
    let start = Instant::now();
    let mut shown = false;
    Some(Box::new(move |done: i64, total: i64| {
        let elapsed = start.elapsed();
        let fraction = if total > 0 {
            done as f64 / total as f64
        } else {
            1.0
        };
        if !shown && elapsed > Duration::from_millis(300) && fraction > 0.0 {
            let expected = elapsed.as_secs_f64() / fraction;
            if expected > 2.0 {
                bar.set_draw_target(ProgressDrawTarget::stderr());
                shown = true;
            }
        }
        if shown {
            let rate = done as f64 * 1e-9 / elapsed.as_secs_f64().max(1e-9);
            bar.set_position((fraction * 1000.0) as u64);
            bar.set_message(format!(
                "{:.0} / {:.0} s simulated, {rate:.0}x real time",
                done as f64 * 1e-9,
                total as f64 * 1e-9
            ));
            if done >= total {
                bar.finish_and_clear();
            }
        }
    }))
}

/// Writes the summary JSON into its partial file and claims it atomically.
fn write_summary(
    partial: PartialFile,
    mut file: std::fs::File,
    text: &str,
) -> Result<PathBuf, String> {
    use std::io::Write as _;
    file.write_all(text.as_bytes())
        .and_then(|()| file.write_all(b"\n"))
        .and_then(|()| file.sync_all())
        .map_err(|e| format!("cannot write {}: {e}", partial.path().display()))?;
    drop(file);
    partial.commit().map_err(|e| e.to_string())
}

/// `dfmav run`: returns the process exit code (0 success, 1 fault, 2 invalid input, 130 / 143
/// interrupted).
pub fn run_command(args: &RunArgs) -> CommandResult {
    let scenario = load(&args.scenario, &args.overrides.set)?;
    let log = (!args.no_log).then(|| {
        args.output
            .clone()
            .unwrap_or_else(|| default_log(&args.scenario))
    });
    if log.is_some()
        && let Err(e) = dfmav_scenario::run::check_log_size(&scenario)
    {
        return Err(CliError::invalid(e));
    }
    // Nothing runs and nothing is written unless every output is safe to write.
    let outputs: Vec<&Path> = log
        .iter()
        .chain(&args.summary_json)
        .map(PathBuf::as_path)
        .collect();
    if let Err(e) = check_outputs(&[&args.scenario], &outputs, args.force) {
        return Err(CliError::invalid(e));
    }
    if let (Some(log), Some(summary)) = (&log, &args.summary_json)
        && is_failed_name_of(summary, log)
    {
        return Err(CliError::invalid(format!(
            "--summary-json {}: a failed run keeps its log under that name; choose another",
            summary.display()
        )));
    }
    if let Err(e) = check_speed(args.speed) {
        return Err(CliError::invalid(e));
    }
    let name = shorten(scenario.spec.name.as_deref().unwrap_or("scenario"), 200);
    // The live server binds before anything is created, so a bad address leaves nothing.
    let live = match &args.live {
        Some(address) => match LiveServer::start(address, &name) {
            Ok(server) => {
                eprintln!(
                    "live view: ws://{}:{} (Foxglove: open a connection to it)",
                    address.rsplit_once(':').map_or("127.0.0.1", |(h, _)| h),
                    server.port()
                );
                Some((server, args.speed))
            }
            Err(e) => return Err(CliError::invalid(e)),
        },
        None => None,
    };
    // Removed again at the end if nothing was written into them.
    let _created = match create_parents(&outputs) {
        Ok(created) => created,
        Err(e) => return Err(CliError::invalid(e)),
    };
    // The summary's file is claimed before the run, so a summary that cannot be written stops
    // the run before it starts; it is filled in and committed at the end.
    let summary_file = match &args.summary_json {
        Some(path) => match PartialFile::create(path, args.force) {
            Ok(created) => Some(created),
            Err(e) => return Err(CliError::invalid(e)),
        },
        None => None,
    };
    // The link opens last, once every input and output has been checked: a spawned flight
    // computer then starts only for a run that will happen.
    if !args.hil.enabled()
        && (args.hil.timeout_ms.is_some()
            || args.hil.retries.is_some()
            || args.hil.short
            || args.hil.key_file.is_some())
    {
        return Err(CliError::invalid(
            "--hil-timeout, --hil-retries, --hil-short and --hil-key-file need a link: --hil LINK or --hil-spawn",
        ));
    }
    let (remote, _child) = if args.hil.enabled() {
        match crate::hil_cli::connect(&scenario, &args.scenario, &args.overrides.set, &args.hil) {
            Ok(connected) => (Some(connected.remote), connected.child),
            Err(e) => return Err(e),
        }
    } else {
        (None, None)
    };
    let options = RunOptions {
        log,
        remote,
        force: args.force,
        stop: signals(),
        progress: if live.is_some() {
            None
        } else {
            progress(args.quiet)
        },
        live,
    };
    let report = match dfmav_scenario::run_with(&scenario, options) {
        Ok(report) => report,
        Err(e @ RunError::Output(_)) => return Err(CliError::invalid(e)),
        Err(e) => return Err(CliError::failed(e)),
    };
    println!(
        "{} ({} s, {:?} fidelity)",
        name, scenario.spec.run.duration, scenario.spec.run.fidelity
    );
    print!("{}", report.summary.timeline());
    if let Some(link) = &report.summary.link {
        let us = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.0} us"));
        println!(
            "link {} ({}): {} requests, {} answered, {} retries, {} corrupted, {} stale, {} unexpected; round trip p50 {}, p99 {}, max {}",
            link.address,
            link.precision,
            link.requests,
            link.answered,
            link.retries,
            link.corrupted,
            link.stale,
            link.unexpected,
            us(link.round_trip_p50_us),
            us(link.round_trip_p99_us),
            us(link.round_trip_max_us)
        );
    }
    if let Some(path) = &report.log {
        println!("log: {}", path.display());
    }
    if let Some((partial, file)) = summary_file {
        let text = match serde_json::to_string_pretty(&report.summary) {
            Ok(text) => text,
            Err(e) => {
                return Err(CliError::failed(format!("cannot encode the summary: {e}")));
            }
        };
        // The run happened: a summary the disk did not take is a failed output (1), like a
        // log that could not be written, not invalid input (2).
        if let Err(e) = write_summary(partial, file, &text) {
            return Err(CliError::failed(e));
        }
    }
    let summary = &report.summary;
    match summary.termination {
        Termination::Interrupted(signal) => {
            eprintln!(
                "run interrupted by {} at {:.3} s",
                signal.name(),
                summary.end_time
            );
            Ok(Outcome::Interrupted(signal))
        }
        _ if summary.succeeded() => Ok(Outcome::Success),
        Termination::Completed => {
            let faults: Vec<&str> = summary.faults.iter().map(|f| f.kind).collect();
            eprintln!(
                "run ended in a fault: controller faults {}",
                faults.join(", ")
            );
            Ok(Outcome::Fault)
        }
        termination => {
            eprintln!("run ended in a fault: {}", termination.describe());
            Ok(Outcome::Fault)
        }
    }
}

/// Removes this process's partial files and exits 128 + N at the first stopping signal: for
/// commands that have no step loop to stop at (`dfmav log recover`).
fn exit_on_signal() {
    let Some(flag) = signals() else {
        return;
    };
    let watcher = std::thread::Builder::new()
        .name("dfmav-signals".into())
        .spawn(move || {
            loop {
                if let Some(signal) =
                    Signal::from_number(flag.load(std::sync::atomic::Ordering::Relaxed))
                {
                    dfmav_log::output::remove_partials_of_this_process();
                    eprintln!("stopped by {}", signal.name());
                    std::process::exit(i32::from(signal.exit_code()));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        });
    drop(watcher);
}

/// `dfmav log recover`.
pub fn recover_command(input: &Path, output: Option<PathBuf>, force: bool) -> CommandResult {
    if !std::fs::metadata(input).is_ok_and(|m| m.is_file()) {
        return Err(CliError::invalid(format!(
            "{}: not a regular file (missing, a directory, FIFO or device)",
            input.display()
        )));
    }
    exit_on_signal();
    let output = output.unwrap_or_else(|| dfmav_log::recover::default_output(input));
    let options = dfmav_log::recover::RecoverOptions { force };
    match dfmav_log::recover::recover_with(input, &output, &options) {
        Ok(report) => {
            println!("{report}");
            Ok(Outcome::Success)
        }
        Err(e) => Err(CliError::invalid(e)),
    }
}
