//! `dfmav fc` (the flight computer as a stand-alone process) and the simulator's side of
//! `dfmav run --hil LINK` / `--hil-spawn` (`docs/hil.md`).

use std::path::Path;
use std::time::Duration;

use dfmav_hil::RemoteComputer;
use dfmav_hil::firmware::{DEFAULT_IDLE, ServeTimeouts, serve};
use dfmav_hil::spawn::{FcChild, SPAWN_KINDS, spawn};
use dfmav_hil::{LISTENING, LinkAddress, LinkClient, LinkError, RetryPolicy, Transport};
use dfmav_link::Precision;
use dfmav_scenario::Scenario;

use crate::common::{CliError, CommandResult, Outcome, Overrides, load};

/// The longest `--idle-timeout`, s (a day).
const MAX_IDLE_SECONDS: f64 = 86_400.0;

/// The arguments of `dfmav fc` (its command-line parser, and its library call).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct FcArgs {
    /// The scenario file (TOML).
    pub scenario: std::path::PathBuf,
    /// Where to serve: `udp://HOST:PORT` (port 0: a free one), `tcp://HOST:PORT`, `stdio`,
    /// `serial:/dev/ttyX[@BAUD]`. Prints `dfmav fc: listening on ...` on stderr.
    #[arg(long, value_name = "LINK")]
    pub link: String,
    /// `--set KEY=VALUE`.
    #[command(flatten)]
    pub overrides: Overrides,
    /// Exit (code 1) after this many seconds without a valid frame of the session (noise
    /// and strangers' frames do not count); 0: wait for ever. Default 30, at most 86400.
    #[arg(long, value_name = "SECONDS", value_parser = idle_seconds)]
    pub idle_timeout: Option<f64>,
    /// Accept only frames signed with the 128-bit key in FILE (32 hex digits, mode 600),
    /// and sign every answer (`docs/hil.md`, "Authentication").
    #[arg(long, value_name = "FILE")]
    pub key_file: Option<std::path::PathBuf>,
}

/// The idle timeout of `--idle-timeout SECONDS`: seconds in (0, 86400], or 0 for none.
fn idle_duration(seconds: f64) -> Result<Option<Duration>, String> {
    if seconds == 0.0 {
        Ok(None)
    } else if seconds > 0.0 && seconds <= MAX_IDLE_SECONDS {
        Ok(Some(Duration::from_secs_f64(seconds)))
    } else {
        Err(format!(
            "--idle-timeout {seconds}: expected seconds in (0, {MAX_IDLE_SECONDS}], or 0 to wait for ever"
        ))
    }
}

/// `--idle-timeout`'s parser: a number [`idle_duration`] takes.
fn idle_seconds(text: &str) -> Result<f64, String> {
    let seconds = text.parse::<f64>().map_err(|e| e.to_string())?;
    idle_duration(seconds)
        .map(|_| seconds)
        .map_err(|_| format!("expected seconds in (0, {MAX_IDLE_SECONDS}], or 0 to wait for ever"))
}

/// The answer timeout of `--hil-timeout MS`: a positive number of milliseconds.
fn answer_timeout(ms: u64) -> Result<Duration, String> {
    if ms == 0 {
        Err("--hil-timeout 0: expected a positive number of milliseconds".into())
    } else {
        Ok(Duration::from_millis(ms))
    }
}

/// `--hil-timeout`'s parser: a number [`answer_timeout`] takes.
fn positive_millis(text: &str) -> Result<u64, String> {
    let ms = text.parse::<u64>().map_err(|e| e.to_string())?;
    answer_timeout(ms)
        .map(|_| ms)
        .map_err(|_| "expected a positive number of milliseconds".to_owned())
}

/// The HIL options of `dfmav run`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct HilArgs {
    /// Hardware in the loop: drive the flight computer at the other end of this link
    /// (`udp://HOST:PORT`, `tcp://HOST:PORT`, `serial:/dev/ttyX[@BAUD]`) in lockstep
    /// (`docs/hil.md`).
    #[arg(id = "hil", long = "hil", value_name = "LINK", conflicts_with_all = ["hil_spawn", "live"])]
    pub link: Option<String>,
    /// Hardware in the loop with a `dfmav fc` this command starts itself on a free loopback
    /// port (`udp`, the default, or `tcp`) or on pipes (`stdio`), or with the firmware
    /// image booted in QEMU's mps2-an386 over its UART (`qemu`: the paper plan in f32 at
    /// 1 kHz only, `docs/firmware.md`; `qemu-semihosting` on semihosting pipes) or the
    /// STM32F405 image in QEMU's netduinoplus2 over its USART1 (`qemu-stm32`), and reaps at the
    /// end.
    #[arg(id = "hil_spawn", long = "hil-spawn", value_name = "KIND", num_args = 0..=1, default_missing_value = "udp", conflicts_with = "live")]
    pub spawn: Option<String>,
    /// With a link: wait this long for each answer before sending the frame again, ms
    /// (default 50).
    #[arg(long = "hil-timeout", value_name = "MS", value_parser = positive_millis)]
    pub timeout_ms: Option<u64>,
    /// With a link: send a frame again at most this many times before the run ends
    /// `link_timeout` (default 10).
    #[arg(long = "hil-retries", value_name = "N")]
    pub retries: Option<u32>,
    /// With a link: ask for the short actuator frame (command, mode, phase, faults: 39
    /// bytes in f64, 31 in f32) instead of the full telemetry (291 / 171), for slow serial
    /// links. The run and its events are the same; the log's references and errors are 0.
    #[arg(long = "hil-short")]
    pub short: bool,
    /// With a link: sign every frame with the 128-bit key in FILE (32 hex digits, mode
    /// 600) and accept only frames signed with it (`docs/hil.md`, "Authentication"). A
    /// spawned `dfmav fc` gets the same key.
    #[arg(long = "hil-key-file", value_name = "FILE")]
    pub key_file: Option<std::path::PathBuf>,
    /// With a link: do not send this run's configuration to a flight computer that refuses
    /// its plan, parameters or period (by default it is uploaded, validated there and flown;
    /// `docs/hil.md`, "Uploading the configuration"); refuse instead.
    #[arg(long = "hil-no-upload")]
    pub no_upload: bool,
}

impl HilArgs {
    /// `true` when the run goes over a link.
    #[must_use]
    pub fn enabled(&self) -> bool {
        self.link.is_some() || self.spawn.is_some()
    }
}

/// `dfmav fc`: serves the scenario's flight computer over `--link` until the simulator ends
/// the session. Exit 0 after a session, 2 for invalid input or a refused simulator, 1 when
/// the link fails.
pub fn fc_command(args: &FcArgs) -> CommandResult {
    let scenario = load(&args.scenario, &args.overrides.set)?;
    let address = match LinkAddress::parse(&args.link) {
        Ok(address) => address,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let idle = match args
        .idle_timeout
        .map_or(Ok(Some(DEFAULT_IDLE)), idle_duration)
    {
        Ok(idle) => idle,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let key = match args
        .key_file
        .as_deref()
        .map(dfmav_hil::read_key_file)
        .transpose()
    {
        Ok(key) => key,
        Err(e) => return Err(CliError::invalid(e)),
    };
    let mut transport = match dfmav_hil::open_server(&address) {
        Ok((transport, listening)) => {
            if let Some(local) = listening {
                eprintln!("{LISTENING}{local}");
            }
            transport
        }
        Err(e) => return Err(CliError::failed(e)),
    };
    let precision = scenario.config.controller_precision;
    let config = scenario.config.controller_config();
    match serve(
        &config,
        precision,
        transport.as_mut(),
        ServeTimeouts { idle },
        key,
    ) {
        Ok(report) => {
            let s = report.stats;
            if let Some(refusal) = report.refused {
                return Err(CliError::invalid(format!(
                    "dfmav fc: refused a simulator whose {} differs from {}'s (and no configuration upload followed)",
                    refusal.describe(),
                    args.scenario.display()
                )));
            }
            eprintln!(
                "dfmav fc: session ended ({precision}{}): {} evaluated, {} repeated, {} out of sequence, {} rejected, {} of other sessions, {} unauthenticated, {} replayed, {} datagrams from other peers",
                if key.is_some() { ", signed" } else { "" },
                s.evaluated,
                s.repeated,
                s.out_of_sequence,
                s.rejected,
                s.foreign,
                s.unauthenticated,
                s.replayed,
                report.dropped_datagrams
            );
            Ok(Outcome::Success)
        }
        Err(e) => Err(CliError::failed(format!("dfmav fc: {e}"))),
    }
}

/// A connected flight computer, and the child process serving it (for `--hil-spawn`).
pub struct Connected {
    /// The link's client, handshake done.
    pub remote: Box<dyn RemoteComputer>,
    /// The spawned `dfmav fc`, reaped when dropped.
    pub child: Option<FcChild>,
}

/// Connects to the flight computer of `scenario` as `hil` says: spawning it first for
/// `--hil-spawn`. The child, if any, is reaped when the returned guard drops.
///
/// # Errors
/// A message for the user and the exit code.
pub fn connect(
    scenario: &Scenario,
    scenario_path: &Path,
    set: &[String],
    hil: &HilArgs,
) -> Result<Connected, CliError> {
    let mut policy = RetryPolicy::default();
    if matches!(
        hil.spawn.as_deref(),
        Some("qemu" | "qemu-semihosting" | "qemu-stm32")
    ) {
        policy.timeout = dfmav_hil::qemu::ANSWER_TIMEOUT;
    }
    if let Some(ms) = hil.timeout_ms {
        policy.timeout = answer_timeout(ms).map_err(CliError::invalid)?;
    }
    if let Some(retries) = hil.retries {
        policy.retries = retries;
    }
    // A refusal, another version, a transport this build lacks or a bad key file is the
    // user's input; anything else is the link failing.
    let code = |e: &LinkError| match e {
        LinkError::Refused(_)
        | LinkError::UploadRefused(_)
        | LinkError::Param(_)
        | LinkError::Version { .. }
        | LinkError::Unsupported(_)
        | LinkError::Key(_) => CliError::invalid(e),
        _ => CliError::failed(e),
    };
    // Read before anything is spawned: a bad key file is the user's input.
    let key = hil
        .key_file
        .as_deref()
        .map(dfmav_hil::read_key_file)
        .transpose()
        .map_err(|e| code(&e))?;
    let (child, address, opened, label) = match (&hil.spawn, &hil.link) {
        (Some(kind), None) => {
            if !SPAWN_KINDS.contains(&kind.as_str()) {
                return Err(CliError::invalid(format!(
                    "--hil-spawn={kind}: expected one of {}",
                    SPAWN_KINDS.join(", ")
                )));
            }
            let program = std::env::current_exe().map_err(|e| {
                CliError::failed(format!("cannot find this program to spawn `dfmav fc`: {e}"))
            })?;
            let spawned = spawn(&program, scenario_path, set, kind, hil.key_file.as_deref())
                .map_err(CliError::failed)?;
            (
                Some(spawned.child),
                spawned.address,
                spawned.transport,
                spawned.label,
            )
        }
        (None, Some(link)) => (
            None,
            LinkAddress::parse(link).map_err(CliError::invalid)?,
            None,
            None,
        ),
        _ => return Err(CliError::invalid("use one of --hil LINK and --hil-spawn")),
    };
    let transport: Box<dyn Transport> = match opened {
        Some(transport) => transport,
        None => dfmav_hil::open_client(&address, policy.handshake_timeout).map_err(|e| code(&e))?,
    };
    let config = scenario.config.controller_config();
    let name = label.unwrap_or_else(|| address.to_string());
    fn client<T: dfmav_link::WireReal + 'static>(
        transport: Box<dyn Transport>,
        name: &str,
        config: &dfmav_control::Config<f64, { dfmav_sim::MAX_PHASES }>,
        policy: RetryPolicy,
        full: bool,
        key: Option<dfmav_link::LinkKey>,
        upload: bool,
    ) -> Result<Box<dyn RemoteComputer>, LinkError> {
        LinkClient::<T>::connect(transport, name, &config.cast(), policy, full, key, upload)
            .map(|client| Box::new(client) as Box<dyn RemoteComputer>)
    }
    let connect = match scenario.config.controller_precision {
        Precision::F64 => client::<f64>,
        Precision::F32 => client::<f32>,
    };
    let remote = connect(
        transport,
        &name,
        &config,
        policy,
        !hil.short,
        key,
        !hil.no_upload,
    )
    .map_err(|e| code(&e))?;
    Ok(Connected { remote, child })
}

/// `dfmav param`: the flight computer's parameters between flights (`docs/hil.md`,
/// "Parameters").
#[derive(Clone, Debug, clap::Args)]
pub struct ParamArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: ParamAction,
    /// Milliseconds to wait for each answer (default 500).
    #[arg(long = "timeout", value_name = "MS", value_parser = positive_millis, global = true)]
    pub timeout_ms: Option<u64>,
    /// Sign with the 128-bit key in FILE, as the flight computer's `--key-file`.
    #[arg(long = "key-file", value_name = "FILE", global = true)]
    pub key_file: Option<std::path::PathBuf>,
}

/// A parameter command.
#[derive(Clone, Debug, clap::Subcommand)]
pub enum ParamAction {
    /// Print every parameter (`name = value`) and the parameter hash.
    List {
        /// The flight computer's link: `udp://HOST:PORT`, `tcp://HOST:PORT`,
        /// `serial:/dev/ttyX[@BAUD]`.
        link: String,
    },
    /// Print one parameter.
    Get {
        /// The flight computer's link.
        link: String,
        /// Its name: `params.mass`, `limits.speed` (`dfmav param list` names them all).
        name: String,
    },
    /// Set one parameter (refused during a flight, or if the configuration with it does not
    /// validate); prints the old and new values and hashes.
    Set {
        /// The flight computer's link.
        link: String,
        /// Its name.
        name: String,
        /// The new value.
        #[arg(allow_negative_numbers = true)]
        value: f64,
    },
}

/// `dfmav param list|get|set`.
///
/// # Errors
/// A link that cannot be opened or does not answer (exit 1); an unknown name, a refused value
/// or a flight in progress (exit 2).
pub fn param_command(args: &ParamArgs) -> CommandResult {
    let link = match &args.action {
        ParamAction::List { link }
        | ParamAction::Get { link, .. }
        | ParamAction::Set { link, .. } => link,
    };
    let address = LinkAddress::parse(link).map_err(CliError::invalid)?;
    let key = args
        .key_file
        .as_deref()
        .map(dfmav_hil::read_key_file)
        .transpose()
        .map_err(CliError::invalid)?;
    let timeout = Duration::from_millis(args.timeout_ms.unwrap_or(500));
    let transport = dfmav_hil::open_client(&address, timeout).map_err(CliError::failed)?;
    let mut client = dfmav_hil::param::ParamClient::new(transport, link, key, timeout);
    let fail = |e: LinkError| match e {
        LinkError::Param(_) => CliError::invalid(format!("dfmav param: {e}")),
        other => CliError::failed(format!("dfmav param: {other}")),
    };
    match &args.action {
        ParamAction::List { .. } => {
            let (all, answer) = client.list().map_err(fail)?;
            for p in &all {
                println!("{} = {}", p.name, p.value);
            }
            println!(
                "{} parameters ({}), parameter hash {:#018x}",
                all.len(),
                answer.precision,
                answer.parameter_hash
            );
        }
        ParamAction::Get { name, .. } => {
            let answer = client.get(name).map_err(fail)?;
            if let Some(p) = answer.parameter {
                println!("{} = {}", p.name, p.value);
            }
        }
        ParamAction::Set { name, value, .. } => {
            let before = client.get(name).map_err(fail)?;
            let after = client.set(name, *value).map_err(fail)?;
            let old = before.parameter.map_or(f64::NAN, |p| p.value);
            let new = after.parameter.map_or(f64::NAN, |p| p.value);
            println!(
                "{name}: {old} -> {new}; parameter hash {:#018x} -> {:#018x}",
                before.parameter_hash, after.parameter_hash
            );
        }
    }
    Ok(Outcome::Success)
}
