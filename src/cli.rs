//! The commands of the `dfmav` CLI, as functions that return the process exit code.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dfmav_log::LiveServer;
use dfmav_log::output::{PartialFile, check_outputs, create_parents, is_failed_name_of};
use dfmav_scenario::error::shorten;
use dfmav_scenario::{RunError, RunOptions, RunReport, Scenario};
use dfmav_sim::{Signal, Summary, Termination};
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
    let log = checked_log(args, &scenario)?;
    let outputs: Vec<&Path> = log
        .iter()
        .chain(&args.summary_json)
        .map(PathBuf::as_path)
        .collect();
    let name = shorten(scenario.spec.name.as_deref().unwrap_or("scenario"), 200);
    // The live server binds before anything is created, so a bad address leaves nothing.
    let live = start_live(args, &name)?;
    // Removed again at the end if nothing was written into them.
    let _created = create_parents(&outputs).map_err(CliError::invalid)?;
    // The summary's file is claimed before the run, so a summary that cannot be written stops
    // the run before it starts; it is filled in and committed at the end.
    let summary_file = args
        .summary_json
        .as_ref()
        .map(|path| PartialFile::create(path, args.force))
        .transpose()
        .map_err(CliError::invalid)?;
    // The link opens last, once every input and output has been checked: a spawned flight
    // computer then starts only for a run that will happen.
    let (remote, _child) = if args.hil.enabled() {
        let connected =
            crate::hil_cli::connect(&scenario, &args.scenario, &args.overrides.set, &args.hil)?;
        (Some(connected.remote), connected.child)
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
    print_report(&name, &scenario, &report);
    if let Some((partial, file)) = summary_file {
        let text = serde_json::to_string_pretty(&report.summary)
            .map_err(|e| CliError::failed(format!("cannot encode the summary: {e}")))?;
        // The run happened: a summary the disk did not take is a failed output (1), like a
        // log that could not be written, not invalid input (2).
        write_summary(partial, file, &text).map_err(CliError::failed)?;
    }
    Ok(outcome_of(&report.summary))
}

/// The log `dfmav run` writes (`None` with `--no-log`), once every check that needs no file
/// created has passed: the log's size, the outputs against the inputs and each other, the
/// summary against the failed run's names, `--speed`, and link options without a link.
fn checked_log(args: &RunArgs, scenario: &Scenario) -> Result<Option<PathBuf>, CliError> {
    let log = (!args.no_log).then(|| {
        args.output
            .clone()
            .unwrap_or_else(|| default_log(&args.scenario))
    });
    if log.is_some() {
        dfmav_scenario::run::check_log_size(scenario).map_err(CliError::invalid)?;
    }
    // Nothing runs and nothing is written unless every output is safe to write.
    let outputs: Vec<&Path> = log
        .iter()
        .chain(&args.summary_json)
        .map(PathBuf::as_path)
        .collect();
    check_outputs(&[&args.scenario], &outputs, args.force).map_err(CliError::invalid)?;
    if let (Some(log), Some(summary)) = (&log, &args.summary_json)
        && is_failed_name_of(summary, log)
    {
        return Err(CliError::invalid(format!(
            "--summary-json {}: a failed run keeps its log under that name; choose another",
            summary.display()
        )));
    }
    check_speed(args.speed).map_err(CliError::invalid)?;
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
    Ok(log)
}

/// The live server of `--live`, bound, and the pace.
fn start_live(args: &RunArgs, name: &str) -> Result<Option<(LiveServer, f64)>, CliError> {
    let Some(address) = &args.live else {
        return Ok(None);
    };
    let server = LiveServer::start(address, name).map_err(CliError::invalid)?;
    eprintln!(
        "live view: ws://{}:{} (Foxglove: open a connection to it)",
        address.rsplit_once(':').map_or("127.0.0.1", |(h, _)| h),
        server.port()
    );
    Ok(Some((server, args.speed)))
}

/// The run's report on stdout: its name, the timeline, the link's counts, the log's path.
fn print_report(name: &str, scenario: &Scenario, report: &RunReport) {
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
}

/// How a run ended, said on stderr when it is not a success.
fn outcome_of(summary: &Summary) -> Outcome {
    match summary.termination {
        Termination::Interrupted(signal) => {
            eprintln!(
                "run interrupted by {} at {:.3} s",
                signal.name(),
                summary.end_time
            );
            Outcome::Interrupted(signal)
        }
        _ if summary.succeeded() => Outcome::Success,
        Termination::TimedOut(_) => {
            eprintln!(
                "run timed out: the duration ended in phase `{}` before the plan reached its goal",
                summary.final_phase
            );
            Outcome::TimedOut
        }
        Termination::Fault(kind) => {
            let faults: Vec<&str> = summary.faults.iter().map(|f| f.kind).collect();
            eprintln!(
                "run ended in a fault: {} ({kind}); controller faults {}",
                kind.name(),
                faults.join(", ")
            );
            Outcome::Fault
        }
        termination => {
            eprintln!("run ended in a fault: {}", termination.describe());
            Outcome::Fault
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
