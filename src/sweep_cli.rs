//! `dfmav sweep` and `dfmav sweep merge`.

use std::fs::File;
use std::io::{BufWriter, IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use dfmav_log::output::{PartialFile, check_outputs, create_parents};
use dfmav_sim::Signal;
use dfmav_sweep::{self as sweep, Shard, Sweep, SweepOptions, SweepReport};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::common::{CliError, CommandResult, Outcome, signals};

/// The arguments of `dfmav sweep` (its command-line parser, and its library call).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct SweepArgs {
    /// The sweep file (TOML).
    pub sweep: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(short = 'j', long = "jobs", default_value_t = 0)]
    pub jobs: usize,
    /// The results CSV (default: `out/<sweep name>.csv`).
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Run only the K-th of N disjoint slices (runs i with i mod N = K - 1).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Replace an existing results file (atomically).
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The default results file of a sweep: `out/<stem>.csv`, or `out/<stem>.shard-K-of-N.csv`.
#[must_use]
pub fn default_results(sweep: &Path, shard: Shard) -> PathBuf {
    let stem = sweep
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    let name = if shard.count > 1 {
        format!("{stem}.shard-{}-of-{}.csv", shard.index + 1, shard.count)
    } else {
        format!("{stem}.csv")
    };
    PathBuf::from("out").join(name)
}

fn progress_bar(quiet: bool) -> Option<Box<dyn Fn(u64, u64) + Send>> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template(
        "[{bar:30}] {pos}/{len} runs, {per_sec}, {elapsed} elapsed, ETA {eta}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    Some(Box::new(move |done: u64, total: u64| {
        bar.set_length(total);
        bar.set_position(done);
        if done >= total {
            bar.finish_and_clear();
        }
    }))
}

/// `dfmav sweep`: 0 when every run of the slice finished (whatever their outcomes), 2 invalid
/// input, 130 / 143 interrupted (the finished rows are kept).
pub fn sweep_command(args: &SweepArgs) -> CommandResult {
    let Some(sweep_file) = args.sweep.as_deref() else {
        return Err(CliError::invalid(
            "name a sweep file: dfmav sweep SWEEP.toml (or dfmav sweep merge)",
        ));
    };
    let shard = match args.shard.as_deref().map(Shard::parse).transpose() {
        Ok(shard) => shard.unwrap_or_default(),
        Err(e) => return Err(CliError::invalid(e)),
    };
    let sweep = match Sweep::load(sweep_file) {
        Ok(sweep) => sweep,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| default_results(sweep_file, shard));
    let inputs = [sweep_file, sweep.base.file.as_path()];
    // Directories created here are removed again if nothing is written into them.
    let _created = match check_outputs(&inputs, &[&output], args.force)
        .and_then(|()| create_parents(&[&output]))
    {
        Ok(created) => created,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let (partial, file) = match PartialFile::create(&output, args.force) {
        Ok(created) => created,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let stop = signals();
    let options = SweepOptions {
        jobs: args.jobs,
        shard,
        stop: stop.clone(),
        progress: progress_bar(args.quiet),
        keep_rows: false,
    };
    let start = Instant::now();
    let mut buffered = BufWriter::new(file);
    let result = sweep::run_sweep(&sweep, options, &mut buffered, partial.path());
    let elapsed = start.elapsed().as_secs_f64();
    let report =
        match result.and_then(|report| sync_results(buffered, partial.path()).map(|()| report)) {
            Ok(report) => report,
            // A results file the disk does not take (issue 18: "the first failed write stops the
            // sweep at once, with exit 2"): the sweep's one product cannot be kept.
            Err(e @ sweep::SweepError::Write { .. }) => return Err(CliError::invalid(e)),
            Err(e) => return Err(CliError::failed(e)),
        };
    // The rows are kept on every ending, an interrupted sweep's too.
    let written = match partial.commit() {
        Ok(path) => path,
        Err(e) => return Err(CliError::failed(e)),
    };
    print_summary(&sweep, shard, &report, elapsed, &written);
    Ok(ending(&report, stop.as_deref()))
}

/// Flushes the rows written through `buffered` and syncs them to the disk; a failure is a
/// write error of the temporary file `partial`, as a row that could not be written is.
fn sync_results(buffered: BufWriter<File>, partial: &Path) -> Result<(), sweep::SweepError> {
    let file = buffered
        .into_inner()
        .map_err(|e| sweep::SweepError::Write {
            file: partial.to_path_buf(),
            message: e.error().to_string(),
        })?;
    file.sync_all().map_err(|e| sweep::SweepError::Write {
        file: partial.to_path_buf(),
        message: e.to_string(),
    })
}

/// Prints a sweep's summary on stdout: the runs finished in `elapsed` (s) and their pace, the
/// success rates of all runs and of each varied value, and the results file `written`.
fn print_summary(sweep: &Sweep, shard: Shard, report: &SweepReport, elapsed: f64, written: &Path) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "{}: {} of {} runs{} in {elapsed:.1} s ({:.0} runs/s)",
        sweep.name,
        report.finished,
        report.planned,
        if shard.count > 1 {
            format!(
                " (shard {}/{} of {})",
                shard.index + 1,
                shard.count,
                sweep.len()
            )
        } else {
            String::new()
        },
        report.finished as f64 / elapsed.max(1e-9)
    );
    let _ = writeln!(
        out,
        "{:<40} {:<40} docked on first contact",
        "", "succeeded (goal reached: mission_complete)"
    );
    for (label, ok, docked) in &report.rates {
        let _ = writeln!(out, "{label:<40} {:<40} {docked}", ok.to_string());
    }
    let _ = writeln!(out, "results: {}", written.display());
}

/// How a sweep that kept its rows ended: interrupted by the signal whose number `stop` holds
/// (said on stderr, with the rows kept), or a success.
fn ending(report: &SweepReport, stop: Option<&AtomicUsize>) -> Outcome {
    if report.interrupted {
        let signal = stop
            .and_then(|s| Signal::from_number(s.load(Ordering::Relaxed)))
            .unwrap_or(Signal::Interrupt);
        eprintln!(
            "sweep interrupted by {}: {} of {} rows kept",
            signal.name(),
            report.finished,
            report.planned
        );
        return Outcome::Interrupted(signal);
    }
    Outcome::Success
}

/// `dfmav sweep merge`.
pub fn merge_command(inputs: &[PathBuf], output: &Path, force: bool) -> CommandResult {
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let _created =
        match check_outputs(&inputs, &[output], force).and_then(|()| create_parents(&[output])) {
            Ok(created) => created,
            Err(e) => return Err(CliError::invalid(e)),
        };
    let (partial, file) = match PartialFile::create(output, force) {
        Ok(created) => created,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let mut buffered = BufWriter::new(file);
    let rows = match sweep::merge(&inputs, &mut buffered, partial.path()) {
        Ok(rows) => rows,
        Err(e) => return Err(CliError::invalid(e)),
    };
    if let Err(e) = buffered.flush() {
        return Err(CliError::failed(format!(
            "cannot write {}: {e}",
            partial.path().display()
        )));
    }
    drop(buffered);
    match partial.commit() {
        Ok(path) => {
            println!(
                "{rows} rows from {} files: {}",
                inputs.len(),
                path.display()
            );
            Ok(Outcome::Success)
        }
        Err(e) => Err(CliError::failed(e)),
    }
}
