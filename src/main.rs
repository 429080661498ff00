//! The `dfmav` command-line interface: run and check scenario files, recover logs.
//!
//! Exit codes: 0 success, 1 a run that ended in a fault (controller fault, plant failure, a HIL
//! link lost or timed out), 2 invalid input (scenario, arguments, files, a refused HIL
//! handshake), 130 / 143 a run stopped by SIGINT / SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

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

/// `--set KEY=VALUE`, shared by the commands that read a scenario.
#[derive(Args)]
struct Overrides {
    /// Override a scenario key by its dotted path (repeatable), e.g.
    /// `--set vehicle.wall_position=5.1 --set run.fidelity=rigid`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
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
        /// Replace existing output files (atomically). Without it an existing file is never
        /// overwritten.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        overrides: Overrides,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
        /// Serve the run live to the Foxglove app (WebSocket, default 127.0.0.1:8765), paced
        /// to real time.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = dfmav_log::DEFAULT_ADDRESS)]
        live: Option<String>,
        /// With `--live`: simulated seconds per wall-clock second.
        #[arg(long, default_value_t = 1.0, requires = "live")]
        speed: f64,
        /// Hardware in the loop: drive the flight computer at the other end of this link
        /// (`udp://HOST:PORT`, `tcp://HOST:PORT`, `serial:/dev/ttyX[@BAUD]`) in lockstep
        /// (`docs/hil.md`).
        #[arg(long, value_name = "LINK", conflicts_with_all = ["hil_spawn", "live"])]
        hil: Option<String>,
        /// Hardware in the loop with a `dfmav fc` this command starts itself on a free loopback
        /// port (`udp`, the default, or `tcp`) or on pipes (`stdio`), or with the firmware
        /// image booted in QEMU's mps2-an386 over its UART (`qemu`: the paper plan in f32 at
        /// 1 kHz only, `docs/firmware.md`), and reaps at the end.
        #[arg(long, value_name = "KIND", num_args = 0..=1, default_missing_value = "udp", conflicts_with = "live")]
        hil_spawn: Option<String>,
        /// With a link: wait this long for each answer before sending the frame again, ms
        /// (default 50).
        #[arg(long, value_name = "MS")]
        hil_timeout: Option<u64>,
        /// With a link: send a frame again at most this many times before the run ends
        /// `link_timeout` (default 10).
        #[arg(long, value_name = "N")]
        hil_retries: Option<u32>,
        /// With a link: ask for the short actuator frame (command, mode, phase, faults: 39
        /// bytes in f64, 31 in f32) instead of the full telemetry (291 / 171), for slow serial
        /// links. The run and its events are the same; the log's references and errors are 0.
        #[arg(long)]
        hil_short: bool,
        /// With a link: sign every frame with the 128-bit key in FILE (32 hex digits, mode
        /// 600) and accept only frames signed with it (`docs/hil.md`, "Authentication"). A
        /// spawned `dfmav fc` gets the same key.
        #[arg(long, value_name = "FILE")]
        hil_key_file: Option<PathBuf>,
    },
    /// Run the scenario's flight computer as a stand-alone process behind a link, for
    /// `dfmav run --hil` (`docs/hil.md`): the firmware's serving loop, configured from the
    /// scenario (plan, gains, parameters, `run.controller_precision`).
    Fc {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Where to serve: `udp://HOST:PORT` (port 0: a free one), `tcp://HOST:PORT`, `stdio`,
        /// `serial:/dev/ttyX[@BAUD]`. Prints `dfmav fc: listening on ...` on stderr.
        #[arg(long, value_name = "LINK")]
        link: String,
        #[command(flatten)]
        overrides: Overrides,
        /// Exit (code 1) after this many seconds without a valid frame of the session (noise
        /// and strangers' frames do not count); 0: wait for ever. Default 30, at most 86400.
        #[arg(long, value_name = "SECONDS")]
        idle_timeout: Option<f64>,
        /// Accept only frames signed with the 128-bit key in FILE (32 hex digits, mode 600),
        /// and sign every answer (`docs/hil.md`, "Authentication").
        #[arg(long, value_name = "FILE")]
        key_file: Option<PathBuf>,
    },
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
        /// The sweep file (TOML).
        sweep: Option<PathBuf>,
        /// Worker threads (default: one per core).
        #[arg(short = 'j', long = "jobs", default_value_t = 0)]
        jobs: usize,
        /// The results CSV (default: `out/<sweep name>.csv`).
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// Run only the K-th of N disjoint slices (runs i with i mod N = K - 1).
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Replace an existing results file (atomically).
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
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
    Plot {
        /// The results CSV of `dfmav sweep` (`.csv`) or the log of `dfmav run` (`.mcap`).
        input: PathBuf,
        /// The column on the horizontal axis (results CSV).
        #[arg(long)]
        x: Option<String>,
        /// The column on the vertical axis (results CSV).
        #[arg(long)]
        y: Option<String>,
        /// The horizontal axis's title, with its unit (default: the column name).
        #[arg(long)]
        x_label: Option<String>,
        /// The vertical axis's title, with its unit (default: the column name).
        #[arg(long)]
        y_label: Option<String>,
        /// Only the rows whose column KEY holds VALUE (e.g. `plan.builtin=robust`).
        #[arg(long = "where", value_name = "KEY=VALUE")]
        filter: Option<String>,
        /// Draw the SPEC 5.2 docking boundary of this scenario's vehicle (x: contact speed,
        /// y: push acceleration).
        #[arg(long, value_name = "SCENARIO")]
        envelope: Option<PathBuf>,
        /// The folder to write the figures into.
        #[arg(short = 'o', long = "output", required = true)]
        output: PathBuf,
        /// Replace existing figures (atomically).
        #[arg(long)]
        force: bool,
    },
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
    match cli.command {
        Command::Check {
            scenario,
            overrides,
        } => dfmav::check_command(&scenario, &overrides.set),
        Command::Run {
            scenario,
            output,
            no_log,
            summary_json,
            force,
            overrides,
            quiet,
            live,
            speed,
            hil,
            hil_spawn,
            hil_timeout,
            hil_retries,
            hil_short,
            hil_key_file,
        } => dfmav::run_command(&dfmav::RunArgs {
            scenario,
            output,
            no_log,
            summary_json,
            force,
            set: overrides.set,
            quiet,
            live,
            speed,
            hil: dfmav::HilArgs {
                link: hil,
                spawn: hil_spawn,
                timeout_ms: hil_timeout,
                retries: hil_retries,
                short: hil_short,
                key_file: hil_key_file,
            },
        }),
        Command::Fc {
            scenario,
            link,
            overrides,
            idle_timeout,
            key_file,
        } => dfmav::fc_command(&dfmav::FcArgs {
            scenario,
            link,
            set: overrides.set,
            idle_timeout,
            key_file,
        }),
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
            sweep,
            jobs,
            output,
            shard,
            force,
            quiet,
        } => {
            let Some(sweep) = sweep else {
                eprintln!(
                    "error: name a sweep file: dfmav sweep SWEEP.toml (or dfmav sweep merge)"
                );
                return ExitCode::from(2);
            };
            dfmav::sweep_command(&dfmav::SweepArgs {
                sweep,
                jobs,
                output,
                shard,
                force,
                quiet,
            })
        }
        Command::Plot {
            input,
            x,
            y,
            x_label,
            y_label,
            filter,
            envelope,
            output,
            force,
        } => dfmav::plot::plot_command(&dfmav::plot::PlotArgs {
            input,
            x,
            y,
            x_label,
            y_label,
            filter,
            envelope,
            output,
            force,
        }),
        Command::Info { log, json } => dfmav::info_command(&log, json),
        Command::Log {
            command:
                LogCommand::Recover {
                    input,
                    output,
                    force,
                },
        } => dfmav::recover_command(&input, output, force),
    }
}
