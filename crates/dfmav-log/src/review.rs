//! Reading a run's log back: [`read_log`], the one reader of logs (`dfmav info` and the run
//! figures of `dfmav plot` both use it), and [`review`] (`dfmav info`) on it: the `dfmav`
//! metadata, the channels with their message counts and rates, the event timeline, the
//! termination, the largest tracking errors of each phase visit and whether the inputs stayed in
//! the box.
//!
//! Messages are decoded by the protobuf schemas embedded in the log itself (`prost-reflect`), so
//! a log of any version is read by its own field layout. Finished, failed and interrupted logs
//! and logs rewritten by `dfmav log recover` are complete MCAP files; a file cut short (a run
//! killed by SIGKILL) is read up to the damage, and the review says where it stopped.

use std::collections::BTreeMap;
use std::path::Path;

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage as _};
use serde::Serialize;

/// A message decoded by its schema, as [`read_log`] hands it over, and its field values.
pub use prost_reflect::{DynamicMessage as LoggedMessage, Value};

use dfmav_model::Params;

use crate::mcap_read::{ReadError, Record, read_records};

/// One channel of the log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelStats {
    /// Topic.
    pub topic: String,
    /// Schema name (`state.State`).
    pub schema: String,
    /// Messages.
    pub messages: u64,
    /// Mean rate between the first and the last message, Hz (0 with fewer than two).
    pub rate_hz: f64,
}

/// One event of `/dfmav/events`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventLine {
    /// Time, s.
    pub t: f64,
    /// Kind (`impact`, `release`, `phase_change`, `fault`, `termination`, ...).
    pub kind: String,
    /// Stable name.
    pub name: String,
    /// Description.
    pub description: String,
}

/// One visit of a phase, from `/dfmav/state`, with its largest tracking errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseErrors {
    /// Phase index.
    pub phase: u32,
    /// Phase name (from `/dfmav/supervisor`), or `phase <n>`.
    pub name: String,
    /// First state in the visit, s.
    pub start: f64,
    /// Last state in the visit, s.
    pub end: f64,
    /// Largest `|x - x*|`, m.
    pub max_error_x: f64,
    /// Largest `|z - z*|`, m.
    pub max_error_z: f64,
    /// Largest `|theta - theta*|`, rad.
    pub max_error_theta: f64,
    /// Largest `|beta - beta*|`, m.
    pub max_error_beta: f64,
    /// Largest change of `theta*` between consecutive `/dfmav/state` messages of the visit
    /// (one tick when every tick is logged; the change into the visit's first message
    /// included), rad.
    pub max_step_theta_ref: f64,
}

/// What a log says about its run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LogReview {
    /// The `dfmav` metadata record (name, hash, version, fidelity, rebound, duration,
    /// scenario, overrides, file).
    pub metadata: BTreeMap<String, String>,
    /// Channels in the order the log declares them.
    pub channels: Vec<ChannelStats>,
    /// Events in time order.
    pub events: Vec<EventLine>,
    /// The termination event's description, if the log has one.
    pub termination: Option<String>,
    /// Phase visits with their largest tracking errors.
    pub phases: Vec<PhaseErrors>,
    /// Every applied input (`thrust`, `flap` of `/dfmav/state`) inside the box of the scenario in
    /// the metadata; `None` when the scenario cannot be rebuilt from it.
    pub inputs_in_box: Option<bool>,
    /// Time of the last `/dfmav/state`, s.
    pub last_state_time: Option<f64>,
    /// How well the flight computer's estimator followed the true state (`/dfmav/estimate`
    /// against `/dfmav/state`); `None` for a run without an estimator.
    pub estimation: Option<EstimationStats>,
    /// `None` for a log read to its end; otherwise why reading stopped early.
    pub damage: Option<String>,
}

/// Why a log cannot be reviewed at all.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReviewError {
    /// The file cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The log.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not an MCAP log of a run.
    #[error("{}: {message}", path.display())]
    NotALog {
        /// The log.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A channel being read: its statistics so far, the descriptor its messages are decoded by
/// (`None`: counted only), and the log times of its first and last messages, ns.
struct ChannelReader {
    stats: ChannelStats,
    descriptor: Option<MessageDescriptor>,
    first: Option<u64>,
    last: u64,
}

/// The field numbers of the message type `message` (its short or full name) of a protobuf
/// `FileDescriptorSet`, by field name; `None` when the set does not decode or has no such
/// message. Crafted bytes cannot make it panic.
#[must_use]
pub fn schema_fields(schema: &[u8], message: &str) -> Option<Vec<(String, u32)>> {
    install_quiet_hook();
    let pool = guarded(|| DescriptorPool::decode(schema).ok())?;
    let descriptor = pool
        .all_messages()
        .find(|m| m.name() == message || m.full_name() == message)?;
    Some(
        descriptor
            .fields()
            .map(|f| (f.name().to_owned(), f.number()))
            .collect(),
    )
}

/// A numeric field of a decoded message as `f64` (`None` when absent or not a number).
#[must_use]
pub fn number(message: &DynamicMessage, field: &str) -> Option<f64> {
    match message.get_field_by_name(field)?.as_ref() {
        Value::F32(v) => Some(f64::from(*v)),
        Value::F64(v) => Some(*v),
        Value::U32(v) => Some(f64::from(*v)),
        Value::I32(v) => Some(f64::from(*v)),
        Value::U64(v) => Some(*v as f64),
        Value::I64(v) => Some(*v as f64),
        _ => None,
    }
}

/// A boolean field of a decoded message (`None` when absent or not a boolean).
#[must_use]
pub fn flag(message: &DynamicMessage, field: &str) -> Option<bool> {
    match message.get_field_by_name(field)?.as_ref() {
        Value::Bool(v) => Some(*v),
        _ => None,
    }
}

/// A text field of a decoded message; an enum field gives its value's name in snake case
/// (`PHASE_CHANGE` -> `phase_change`). Empty when absent.
#[must_use]
pub fn text(message: &DynamicMessage, field: &str) -> String {
    let Some(value) = message.get_field_by_name(field) else {
        return String::new();
    };
    match value.as_ref() {
        Value::String(s) => s.clone(),
        Value::EnumNumber(n) => message
            .descriptor()
            .get_field_by_name(field)
            .and_then(|f| f.kind().as_enum().cloned())
            .and_then(|e| e.get_value(*n))
            .map_or_else(|| n.to_string(), |v| snake_case(v.name())),
        _ => String::new(),
    }
}

/// A sub-message field of a decoded message.
#[must_use]
pub fn nested(message: &DynamicMessage, field: &str) -> Option<DynamicMessage> {
    match message.get_field_by_name(field)?.as_ref() {
        Value::Message(m) => Some(m.clone()),
        _ => None,
    }
}

/// `PhaseChange` or `PHASE_CHANGE` -> `phase_change`.
fn snake_case(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    let mut previous_lower = false;
    for c in name.chars() {
        if c.is_ascii_uppercase() && previous_lower {
            out.push('_');
        }
        previous_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// What every read of a log gives, whatever its messages are used for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogContents {
    /// The `dfmav` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// Channels in the order the log declares them, with their message counts and rates.
    pub channels: Vec<ChannelStats>,
    /// `None` for a log read to its end; otherwise why reading stopped early.
    pub damage: Option<String>,
}

/// Runs a decoder of `prost-reflect` on bytes nobody vouches for, turning a panic inside it (a
/// crafted descriptor can index out of bounds there) into `None`. The panic's message is kept
/// off the terminal: the caller reports the damage in its own words.
fn guarded<T>(decode: impl FnOnce() -> Option<T>) -> Option<T> {
    QUIET_PANICS.with(|quiet| quiet.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode));
    QUIET_PANICS.with(|quiet| quiet.set(false));
    result.ok().flatten()
}

thread_local! {
    /// Set while [`guarded`] runs: the panic hook stays silent for this thread.
    static QUIET_PANICS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Installs (once per process) a panic hook that is silent while [`guarded`] runs on the
/// panicking thread and otherwise hands over to the hook it replaced.
fn install_quiet_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET_PANICS.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
}

/// Reads a log, decoding the messages of `topics` by the log's own embedded schemas and handing
/// each to `visit` (with its topic) in file order; the messages of other topics are only counted.
/// This is the one reader of logs: [`review`] (`dfmav info`), the run figures of `dfmav plot`
/// and the Python bindings all go through it.
///
/// The file is streamed, never read whole, and every size it declares is checked before
/// anything is allocated for it ([`crate::mcap_read`]): a file cut short or damaged is read up
/// to the damage, which [`LogContents::damage`] describes (`stopped at byte N: why`). A schema
/// that does not decode leaves its channel's messages undecoded (counted, not visited).
///
/// # Errors
/// The file cannot be opened or read, is not a regular file, or is not an MCAP log of a run (no
/// MCAP magic, no channels).
pub fn read_log(
    path: &Path,
    topics: &[&str],
    mut visit: impl FnMut(&str, &DynamicMessage),
) -> Result<LogContents, ReviewError> {
    let io = |source| ReviewError::Io {
        path: path.to_path_buf(),
        source,
    };
    let not_a_log = |message: String| ReviewError::NotALog {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let metadata = file.metadata().map_err(io)?;
    if !metadata.is_file() {
        return Err(not_a_log(
            "not a regular file (a log is a file that dfmav run wrote)".into(),
        ));
    }
    install_quiet_hook();
    let mut contents = LogContents::default();
    let mut catalogue = Catalogue::default();
    let reader = std::io::BufReader::with_capacity(1 << 16, file);
    let stopped = read_records(reader, Some(metadata.len()), |record| match record {
        Record::Schema { id, name, data } => catalogue.add_schema(id, name, data),
        Record::Channel {
            id,
            schema_id,
            topic,
        } => catalogue.add_channel(id, schema_id, topic, topics.contains(&topic)),
        Record::Metadata {
            name: "dfmav",
            entries,
        } => contents.metadata = entries,
        Record::Metadata { .. } => {}
        Record::Message {
            channel_id,
            log_time,
            data,
        } => {
            if let Some((topic, message)) = catalogue.message(channel_id, log_time, data) {
                visit(topic, &message);
            }
        }
    })
    .map_err(|e| match e {
        ReadError::NotMcap => {
            not_a_log("not an MCAP file (it does not start with the MCAP magic)".into())
        }
        ReadError::Io(source) => io(source),
    })?;
    contents.damage = stopped.map(|s| s.to_string());
    if catalogue.channels.is_empty() {
        return Err(not_a_log(match &contents.damage {
            Some(damage) => format!("no channels before the damage ({damage}): not a log of a run"),
            None => "no channels: not a log of a run".into(),
        }));
    }
    contents.channels = catalogue.into_stats();
    Ok(contents)
}

/// The schemas and channels of a log as [`read_log`] meets them.
#[derive(Default)]
struct Catalogue {
    /// Each schema's name and its descriptors (`None`: its data does not decode), by id.
    schemas: BTreeMap<u16, (String, Option<DescriptorPool>)>,
    /// Each channel, by id.
    channels: BTreeMap<u16, ChannelReader>,
    /// The channel ids in the order their channels appear in the file.
    order: Vec<u16>,
}

impl Catalogue {
    /// A schema record: its name, and its data decoded as a `FileDescriptorSet`.
    fn add_schema(&mut self, id: u16, name: &str, data: &[u8]) {
        let pool = guarded(|| DescriptorPool::decode(data).ok());
        self.schemas.insert(id, (name.to_owned(), pool));
    }

    /// A channel record (the first of its id counts): its schema's name, and when `wanted` the
    /// descriptor its messages are decoded by.
    fn add_channel(&mut self, id: u16, schema_id: u16, topic: &str, wanted: bool) {
        if self.channels.contains_key(&id) {
            return;
        }
        let (schema, descriptor) = self.schemas.get(&schema_id).map_or_else(
            || (String::new(), None),
            |(name, pool)| {
                let descriptor = pool
                    .as_ref()
                    .filter(|_| wanted)
                    .and_then(|p| guarded(|| p.get_message_by_name(name)));
                (name.clone(), descriptor)
            },
        );
        self.order.push(id);
        self.channels.insert(
            id,
            ChannelReader {
                stats: ChannelStats {
                    topic: topic.to_owned(),
                    schema,
                    messages: 0,
                    rate_hz: 0.0,
                },
                descriptor,
                first: None,
                last: 0,
            },
        );
    }

    /// A message record, counted on its channel; its topic and the message decoded when its
    /// channel is decoded and the bytes decode (`None` too for an unknown channel).
    fn message(
        &mut self,
        channel_id: u16,
        log_time: u64,
        data: &[u8],
    ) -> Option<(&str, DynamicMessage)> {
        let channel = self.channels.get_mut(&channel_id)?;
        channel.stats.messages += 1;
        channel.first.get_or_insert(log_time);
        channel.last = log_time;
        let message = channel
            .descriptor
            .as_ref()
            .and_then(|d| guarded(|| DynamicMessage::decode(d.clone(), data).ok()))?;
        Some((&channel.stats.topic, message))
    }

    /// Each channel's statistics, in file order, with its mean message rate.
    fn into_stats(mut self) -> Vec<ChannelStats> {
        let mut stats = Vec::new();
        for id in self.order {
            if let Some(mut channel) = self.channels.remove(&id) {
                if let Some(first) = channel.first
                    && channel.stats.messages > 1
                    && channel.last > first
                {
                    channel.stats.rate_hz = (channel.stats.messages - 1) as f64
                        / ((channel.last - first) as f64 * 1e-9);
                }
                stats.push(channel.stats);
            }
        }
        stats
    }
}

/// The estimate against the truth over a run's ticks whose estimate is valid (`/dfmav/estimate`
/// beside `/dfmav/state` at the same time).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EstimationStats {
    /// Ticks with a valid estimate.
    pub ticks_valid: u64,
    /// Ticks without one (before the first fix, after a divergence).
    pub ticks_waiting: u64,
    /// Ticks at which the filter diverged.
    pub divergences: u64,
    /// RMS of the position error `|(x, z) - (x, z)_true|`, m.
    pub rms_position: f64,
    /// RMS of the velocity error, m/s.
    pub rms_velocity: f64,
    /// RMS of the pitch error, rad.
    pub rms_theta: f64,
    /// Largest position error, m, and when.
    pub max_position: f64,
    /// When the largest position error was, s.
    pub max_position_at: f64,
    /// Share of valid ticks whose `x`, `z` and `theta` errors are within three of the filter's
    /// standard deviations (at its horizon; 0.997 for a consistent Gaussian filter).
    pub within_3_sigma: [f64; 3],
    /// Fixes fused, rejected by the gate, and skipped, over the run.
    pub fixes: [u64; 3],
    /// The estimated gyro and accelerometer (`x`, `z`) biases at the end, rad/s and m/s^2.
    pub biases: [f64; 3],
    /// The wall position the computer used at the end, m.
    pub wall: f64,
    /// That less the true wall's (the scenario in the metadata), m; `None` when the scenario
    /// cannot be rebuilt.
    pub wall_error: Option<f64>,
}

/// Accumulates [`EstimationStats`] as the messages come.
#[derive(Default)]
struct Estimation {
    stats: EstimationStats,
    /// The last `/dfmav/state`: its time and `(x, z, xdot, zdot, theta)`.
    truth: Option<(f64, [f64; 5])>,
    squares: [f64; 3],
    within: [u64; 3],
    seen: bool,
}

impl Estimation {
    fn state(&mut self, t: f64, message: &DynamicMessage) {
        let get = |f: &str| number(message, f).unwrap_or(f64::NAN);
        self.truth = Some((
            t,
            [get("x"), get("z"), get("xdot"), get("zdot"), get("theta")],
        ));
    }

    fn estimate(&mut self, message: &DynamicMessage) {
        self.seen = true;
        let get = |f: &str| number(message, f).unwrap_or(f64::NAN);
        let s = &mut self.stats;
        s.fixes = [get("fused"), get("rejections"), get("skipped")].map(|v| v as u64);
        s.biases = [get("bias_gyro"), get("bias_accel_x"), get("bias_accel_z")];
        s.wall = get("wall");
        let status = text(message, "status");
        if status == "diverged" {
            s.divergences += 1;
        }
        let t = get("t");
        let Some((_, truth)) = self.truth.filter(|(at, _)| *at == t) else {
            return;
        };
        if status != "valid" {
            s.ticks_waiting += 1;
            return;
        }
        let [x, z, xdot, zdot, theta] = truth;
        let (ex, ez) = (get("x") - x, get("z") - z);
        let (evx, evz) = (get("xdot") - xdot, get("zdot") - zdot);
        let et = get("theta") - theta;
        let position = ex.hypot(ez);
        s.ticks_valid += 1;
        self.squares[0] += position * position;
        self.squares[1] += evx * evx + evz * evz;
        self.squares[2] += et * et;
        if position > s.max_position {
            s.max_position = position;
            s.max_position_at = t;
        }
        for ((count, error), variance) in self.within.iter_mut().zip([ex, ez, et]).zip([
            get("var_x"),
            get("var_z"),
            get("var_theta"),
        ]) {
            *count += u64::from(error * error <= 9.0 * variance);
        }
    }

    fn finish(self, wall: Option<f64>) -> Option<EstimationStats> {
        let mut s = self.stats;
        if !self.seen {
            return None;
        }
        let n = s.ticks_valid.max(1) as f64;
        [s.rms_position, s.rms_velocity, s.rms_theta] = self.squares.map(|q| (q / n).sqrt());
        s.within_3_sigma = self.within.map(|k| k as f64 / n);
        s.wall_error = wall.map(|w| s.wall - w);
        Some(s)
    }
}

/// The phase visits of `/dfmav/state`, as the messages come.
#[derive(Default)]
struct Visits {
    done: Vec<PhaseErrors>,
    current: Option<PhaseErrors>,
    /// `theta*` of the last message.
    last_theta_ref: Option<f64>,
}

impl Visits {
    /// One `/dfmav/state` message at `t`: a new visit when its phase changes, and the visit's
    /// largest errors and `theta*` step.
    fn state(&mut self, t: f64, message: &DynamicMessage) {
        let phase = number(message, "phase").unwrap_or(0.0) as u32;
        let error = |f: &str| number(message, f).map_or(0.0, f64::abs);
        let current = match &mut self.current {
            Some(v) if v.phase == phase => v,
            _ => {
                if let Some(done) = self.current.take() {
                    self.done.push(done);
                }
                self.current.insert(PhaseErrors {
                    phase,
                    name: String::new(),
                    start: t,
                    end: t,
                    max_error_x: 0.0,
                    max_error_z: 0.0,
                    max_error_theta: 0.0,
                    max_error_beta: 0.0,
                    max_step_theta_ref: 0.0,
                })
            }
        };
        current.end = t;
        current.max_error_x = current.max_error_x.max(error("x_err"));
        current.max_error_z = current.max_error_z.max(error("z_err"));
        current.max_error_theta = current.max_error_theta.max(error("theta_err"));
        current.max_error_beta = current.max_error_beta.max(error("beta_err"));
        if let Some(theta_ref) = number(message, "theta_ref") {
            if let Some(last) = self.last_theta_ref {
                current.max_step_theta_ref =
                    current.max_step_theta_ref.max((theta_ref - last).abs());
            }
            self.last_theta_ref = Some(theta_ref);
        }
    }

    /// Every visit, in time order.
    fn finish(mut self) -> Vec<PhaseErrors> {
        self.done.extend(self.current);
        self.done
    }
}

/// Reads a log ([`read_log`]) and reviews it; `params_of` gives the vehicle parameters of the
/// run its metadata describes (`dfmav_scenario::review` rebuilds them from the scenario text),
/// for the input-box check (`None`: not checked).
///
/// # Errors
/// The file cannot be read, or is not an MCAP log.
pub fn review(
    path: &Path,
    params_of: impl FnOnce(&BTreeMap<String, String>) -> Option<Params<f64>>,
) -> Result<LogReview, ReviewError> {
    let mut review = LogReview::default();
    let mut phase_names: BTreeMap<u32, String> = BTreeMap::new();
    let mut visits = Visits::default();
    let mut applied = Vec::new();
    let mut estimation = Estimation::default();
    let contents = read_log(
        path,
        &[
            "/dfmav/state",
            "/dfmav/events",
            "/dfmav/supervisor",
            "/dfmav/estimate",
        ],
        |topic, message| match topic {
            "/dfmav/state" => {
                let t = number(message, "t").unwrap_or(f64::NAN);
                visits.state(t, message);
                estimation.state(t, message);
                review.last_state_time = Some(t);
                if let (Some(thrust), Some(flap)) =
                    (number(message, "thrust"), number(message, "flap"))
                {
                    applied.push((thrust, flap));
                }
            }
            "/dfmav/events" => {
                let line = EventLine {
                    t: number(message, "t").unwrap_or(f64::NAN),
                    kind: text(message, "kind"),
                    name: text(message, "name"),
                    description: text(message, "description"),
                };
                if line.kind == "termination" {
                    review.termination = Some(line.description.clone());
                }
                review.events.push(line);
            }
            "/dfmav/estimate" => estimation.estimate(message),
            _ => {
                let phase = number(message, "phase").unwrap_or(0.0) as u32;
                phase_names
                    .entry(phase)
                    .or_insert_with(|| text(message, "phase_name"));
            }
        },
    )?;
    let mut visits = visits.finish();
    for v in &mut visits {
        v.name = phase_names
            .get(&v.phase)
            .cloned()
            .unwrap_or_else(|| format!("phase {}", v.phase));
    }
    review.phases = visits;
    review.events.sort_by(|a, b| a.t.total_cmp(&b.t));
    review.metadata = contents.metadata;
    review.channels = contents.channels;
    review.damage = contents.damage;
    let params = params_of(&review.metadata);
    review.estimation = estimation.finish(params.as_ref().map(|p| p.wall_position));
    review.inputs_in_box = params.map(|p| {
        // The log keeps inputs as f32: compare with the limits rounded the same way.
        let (low, high, flap) = (
            f64::from(p.thrust_min as f32),
            f64::from(p.thrust_max as f32),
            f64::from(p.flap_max as f32),
        );
        applied
            .iter()
            .all(|&(u, f)| (low..=high).contains(&u) && f.abs() <= flap)
    });
    Ok(review)
}
