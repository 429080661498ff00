//! The `dfmav` command-line interface: run and check scenario files, recover logs.
//!
//! Exit codes: 0 success, 1 a run that ended in a fault (controller fault, plant failure, a HIL
//! link lost or timed out), 2 invalid input (scenario, arguments, files, a refused HIL
//! handshake), 130 / 143 a run stopped by SIGINT / SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dfmav::common::Overrides;
use dfmav::plot::PlotArgs;
use dfmav::{FcArgs, ParamArgs, RunArgs, SweepArgs};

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
    Run(RunArgs),
    /// Run the scenario's flight computer as a stand-alone process behind a link, for
    /// `dfmav run --hil` (`docs/hil.md`): the firmware's serving loop, configured from the
    /// scenario (plan, gains, parameters, `run.controller_precision`).
    Fc(FcArgs),
    /// Read and set the parameters of an idle flight computer over its link (`dfmav fc` or
    /// the firmware): `list`, `get NAME`, `set NAME VALUE` (`docs/hil.md`, "Parameters").
    Param(ParamArgs),
    /// Check a scenario file without running it.
    Check {
        /// The scenario file (TOML).
        scenario: PathBuf,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Run a sweep: many runs of a scenario with keys varied by dotted path, one CSV row per
    /// run, success rates with 95 % intervals (`docs/sweeps.md`).
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        command: Option<SweepCommand>,
        #[command(flatten)]
        args: SweepArgs,
    },
    /// Review a run's log: scenario, channels, events, termination, tracking errors, inputs.
    Info {
        /// The MCAP log (finished, failed, interrupted or recovered).
        log: PathBuf,
        /// Print the same facts as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Draw figures (PNG and SVG): the outcome map of a sweep's results CSV over two columns, or
    /// the figures of a run's MCAP log (path, tracking, inputs, impact windows).
    Plot(PlotArgs),
    /// Work on MCAP logs.
    Log {
        #[command(subcommand)]
        command: LogCommand,
    },
}

#[derive(Subcommand)]
enum LogCommand {
    /// Rewrite every complete message of a log cut short (SIGKILL, power loss) into a valid,
    /// indexed MCAP.
    Recover {
        /// The damaged log (or a run's leftover `.partial` file).
        input: PathBuf,
        /// The log to write (default: `<stem>.recovered.mcap` beside the input).
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// Replace an existing output file (atomically).
        #[arg(long)]
        force: bool,
    },
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the CSVs of the shards of one sweep (rows in run order: the unsharded CSV).
    Merge {
        /// The shards' CSVs.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The merged CSV.
        #[arg(short = 'o', long = "output", required = true)]
        output: PathBuf,
        /// Replace an existing output file (atomically).
        #[arg(long)]
        force: bool,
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
    dfmav::common::exit_code(match cli.command {
        Command::Check {
            scenario,
            overrides,
        } => dfmav::check_command(&scenario, &overrides.set),
        Command::Run(args) => dfmav::run_command(&args),
        Command::Fc(args) => dfmav::fc_command(&args),
        Command::Param(args) => dfmav::param_command(&args),
        Command::Sweep {
            command:
                Some(SweepCommand::Merge {
                    inputs,
                    output,
                    force,
                }),
            ..
        } => dfmav::merge_command(&inputs, &output, force),
        Command::Sweep {
            command: None,
            args,
        } => dfmav::sweep_command(&args),
        Command::Plot(args) => dfmav::plot::plot_command(&args),
        Command::Info { log, json } => dfmav::info_command(&log, json),
        Command::Log {
            command:
                LogCommand::Recover {
                    input,
                    output,
                    force,
                },
        } => dfmav::recover_command(&input, output, force),
    })
}
