//! The `dfmav` command-line interface: run and check scenario files.
//!
//! Exit codes: 0 success, 1 a run that ended in a fault (controller fault or plant failure),
//! 2 invalid input (scenario, arguments, files).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "dfmav",
    version,
    about = "Simulate a ducted-fan MAV docking with a wall"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario: print the event timeline, write an MCAP log.
    Run {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// The MCAP log to write (default: `out/<scenario name>.mcap`).
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// Do not write a log.
        #[arg(long, conflicts_with = "output")]
        no_log: bool,
        /// Write the machine-readable summary here.
        #[arg(long)]
        summary_json: Option<PathBuf>,
    },
    /// Check a scenario file without running it.
    Check {
        /// The scenario file (TOML).
        scenario: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            let code = if error.use_stderr() { 2 } else { 0 };
            let _ = error.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Check { scenario } => match dfmav_sim::scenario::load(&scenario) {
            Ok(s) => {
                println!(
                    "{}: ok ({} phases, {} s at h = {} s, tick {} s, {:?} fidelity)",
                    scenario.display(),
                    s.phase_names.len(),
                    s.spec.run.duration,
                    s.spec.run.step,
                    s.spec.run.tick,
                    s.spec.run.fidelity
                );
                ExitCode::SUCCESS
            }
            Err(error) => {
                eprintln!("error: {error}");
                ExitCode::from(2)
            }
        },
        Command::Run {
            scenario,
            output,
            no_log,
            summary_json,
        } => dfmav::run_command(&scenario, output, no_log, summary_json.as_deref()),
    }
}
