//! A flight computer's whole configuration as link records (`docs/hil.md`, "Uploading the
//! configuration"): what the simulator sends a flight computer whose handshake refused its
//! plan or parameters, so that one image or one `dfmav fc` flies any scenario.
//!
//! The configuration travels as [`record_count`] records of at most [`RECORD_MAX`] bytes, in
//! order: the vehicle (period, latency, phase count, nominal parameters), the controller
//! (intervals, gains, limits, the plan's special phases and settings), the estimator, then one
//! record per phase. Each record is one [`crate::Frame::Upload`], each acknowledged; the
//! receiver decodes a record into its staging configuration as it arrives, so it holds no
//! buffer of the whole upload. Every real is in the flight computer's precision, rounded by
//! the sender (`Config::cast`), so the receiver derives nothing.
//!
//! Decoding never panics and checks every tag, flag, length and name; a record it cannot read
//! is named ([`UploadError`], `plan.phase[3].law: ...`). The values themselves are checked
//! once the last record is in, by the same [`Config::validate`] as the simulator's
//! ([`describe_config_error`] names what it refused).

use dfmav_control::{
    Config, ConfigError, ContactGains, EstimatorConfig, FaultKind, FreeFlightGains, Goal,
    MAX_TRIGGERS, MeasurementLimits, Next, Phase, PlanErrorKind, Primitive, Shape, Source, Trigger,
    known_phase_name,
};
use dfmav_model::IntervalErrorKind;
use dfmav_model::{Intervals, ParamErrorKind, Params};

use crate::WireReal;
use crate::canonical;
use crate::wire::{Reader, Writer};

/// The most bytes of one record.
pub const RECORD_MAX: usize = 255;
/// Records before the phases: the vehicle, the controller, the estimator.
pub const HEADER_RECORDS: usize = 3;
/// The longest phase name on the wire.
pub const MAX_PHASE_NAME: usize = 32;

/// How many records carry `config`: [`HEADER_RECORDS`] and one per phase.
#[must_use]
pub fn record_count<T: Copy, const N: usize>(config: &Config<T, N>) -> usize {
    HEADER_RECORDS + config.plan.len()
}

/// A record that could not be read: where, and what is wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UploadError {
    /// The phase the field is in (`plan.phase[k]`), `None` outside the phases.
    pub phase: Option<u8>,
    /// The field, as a scenario file names it (`law`, `estimator`, `vehicle`).
    pub field: &'static str,
    /// What is wrong.
    pub problem: &'static str,
}

impl UploadError {
    const fn at(field: &'static str, problem: &'static str) -> Self {
        Self {
            phase: None,
            field,
            problem,
        }
    }

    /// The error in words, into `text`: `plan.phase[3].law: unknown time law`.
    pub fn describe(&self, text: &mut Text) {
        if let Some(phase) = self.phase {
            text.push("plan.phase[");
            text.decimal(u32::from(phase));
            text.push("].");
        }
        text.push(self.field);
        text.push(": ");
        text.push(self.problem);
    }
}

impl core::fmt::Display for UploadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut text = Text::new();
        self.describe(&mut text);
        f.write_str(text.as_str())
    }
}

/// The most bytes of a [`Text`].
pub const TEXT_MAX: usize = 120;

/// A short message built without `core::fmt` (which a flight image does not link): pieces
/// and decimals appended up to [`TEXT_MAX`] bytes, the rest cut.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Text {
    bytes: [u8; TEXT_MAX],
    len: usize,
}

impl Default for Text {
    fn default() -> Self {
        Self::new()
    }
}

impl Text {
    /// Empty.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            bytes: [0; TEXT_MAX],
            len: 0,
        }
    }

    /// `bytes` (at most [`TEXT_MAX`] of them), as received.
    #[must_use]
    pub fn from_bytes(bytes: &[u8]) -> Self {
        let mut text = Self::new();
        text.push_bytes(bytes);
        text
    }

    /// Appends `piece`, cut at the capacity.
    pub fn push(&mut self, piece: &str) {
        self.push_bytes(piece.as_bytes());
    }

    fn push_bytes(&mut self, piece: &[u8]) {
        for &b in piece {
            let Some(slot) = self.bytes.get_mut(self.len) else {
                return;
            };
            *slot = b;
            self.len += 1;
        }
    }

    /// Appends `value` in decimal.
    pub fn decimal(&mut self, mut value: u32) {
        let mut digits = [0_u8; 10];
        let mut n = 0;
        for slot in &mut digits {
            // The last digit first; `value % 10` is a digit.
            *slot = b'0' + u8::try_from(value % 10).unwrap_or(0);
            value /= 10;
            n += 1;
            if value == 0 {
                break;
            }
        }
        for i in (0..n).rev() {
            if let Some(&d) = digits.get(i) {
                self.push_bytes(&[d]);
            }
        }
    }

    /// The bytes.
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or_default()
    }

    /// The text (what was received may not be UTF-8: then up to its first invalid byte).
    #[must_use]
    pub fn as_str(&self) -> &str {
        match core::str::from_utf8(self.as_bytes()) {
            Ok(text) => text,
            Err(e) => {
                core::str::from_utf8(self.as_bytes().get(..e.valid_up_to()).unwrap_or_default())
                    .unwrap_or_default()
            }
        }
    }
}

/// What [`Config::validate`] refused, in words naming the field: `plan.phase[3]: the time
/// law is infeasible`, `params.mass: must be greater than 0`.
pub fn describe_config_error(error: &ConfigError, text: &mut Text) {
    match error {
        ConfigError::Params(e) => {
            text.push("params.");
            text.push(e.field);
            text.push(": must ");
            let (requirement, other) = match e.kind {
                ParamErrorKind::NotFinite => ("be a finite number", ""),
                ParamErrorKind::NotPositive => ("be greater than 0", ""),
                ParamErrorKind::Negative => ("not be negative", ""),
                ParamErrorKind::AngleOutsideQuarter => {
                    ("be an angle strictly between 0 and pi/2 rad", "")
                }
                ParamErrorKind::NotAFraction => ("lie in (0, 1]", ""),
                ParamErrorKind::NotAbove(other) => ("be greater than ", other),
                ParamErrorKind::NotBelow(other) => ("not be less than ", other),
                ParamErrorKind::Exceeds(other) => ("not exceed ", other),
                ParamErrorKind::CannotHover => ("exceed the weight mass * gravity", ""),
                _ => ("hold", " its rule"),
            };
            text.push(requirement);
            text.push(other);
        }
        ConfigError::Intervals(e) => {
            text.push("intervals.");
            text.push(e.name);
            text.push(match e.kind {
                IntervalErrorKind::NotFinite => ": must be finite",
                IntervalErrorKind::Reversed => ": the lower end exceeds the upper end",
                IntervalErrorKind::MissesNominal => ": must hold the nominal value",
                IntervalErrorKind::NotPositive => ": must stay above 0",
                _ => ": is refused",
            });
        }
        ConfigError::Plan(e) => {
            match e.phase.and_then(|k| u32::try_from(k).ok()) {
                Some(k) => {
                    text.push("plan.phase[");
                    text.decimal(k);
                    text.push("]: ");
                }
                None => text.push("plan: "),
            }
            match e.kind {
                PlanErrorKind::Empty => text.push("the plan has no phase"),
                PlanErrorKind::TooManyPhases => {
                    text.push("more phases than this flight computer holds");
                }
                PlanErrorKind::TooManyTriggers => text.push("more than 4 exit triggers"),
                PlanErrorKind::UnknownSpecial(name) => {
                    text.push(name);
                    text.push(": no such phase");
                }
                PlanErrorKind::SpecialShape(what) => text.push(what),
                PlanErrorKind::UnknownTarget(id) => {
                    text.push("a trigger goes to phase ");
                    text.decimal(u32::from(id));
                    text.push(", which does not exist");
                }
                PlanErrorKind::NotFinite => text.push("a given value is not finite"),
                PlanErrorKind::NegativeTime => text.push("a time is negative"),
                PlanErrorKind::InvalidLaw => text.push("law: the time law is infeasible"),
                PlanErrorKind::KeepAtStart => text.push("the start phase cannot keep values"),
                PlanErrorKind::ZeroRebounds => text.push("max_rebounds must be at least 1"),
                _ => text.push("refused"),
            }
        }
        ConfigError::Gain(which) => {
            text.push("gains.");
            text.push(which);
            text.push(": must be finite and positive");
        }
        ConfigError::Period => text.push("run.tick: must be positive"),
        ConfigError::Limits => text.push("limits: must be finite and positive"),
        ConfigError::Latency(ticks) => {
            text.push("latency_ticks: ");
            text.decimal(*ticks);
            text.push(" exceeds what the flight computer compensates");
        }
        ConfigError::Estimator(which) => {
            text.push("estimator.");
            text.push(which);
            text.push(": out of its domain");
        }
        _ => text.push("the configuration is refused"),
    }
}

/// Writes record `index` of `config` into `out`; returns its length, `None` for an index past
/// [`record_count`] or an `out` too short ([`RECORD_MAX`] always suffices).
#[must_use]
pub fn write_record<T: WireReal, const N: usize>(
    config: &Config<T, N>,
    index: usize,
    out: &mut [u8],
) -> Option<usize> {
    let mut w = Writer::new(out);
    match index {
        0 => {
            w.u8(u8::try_from(config.plan.len()).ok()?);
            w.i64(config.period_nanos);
            w.u32(config.latency_ticks);
            for v in config.params.to_array() {
                w.real(v);
            }
        }
        1 => write_controller(&mut w, config),
        2 => match &config.estimator {
            None => w.u8(0),
            Some(e) => {
                w.u8(1);
                w.u32(e.fix_every);
                w.u32(e.fix_latency);
                for v in e.reals() {
                    w.real(v);
                }
                w.u32(e.max_rejections);
            }
        },
        _ => {
            let id = u8::try_from(index - HEADER_RECORDS).ok()?;
            write_phase(&mut w, config.plan.phase(id)?)?;
        }
    }
    w.finish().filter(|&len| len <= RECORD_MAX)
}

fn write_controller<T: WireReal, const N: usize>(w: &mut Writer<'_>, config: &Config<T, N>) {
    for v in config.intervals.to_array() {
        w.real(v);
    }
    for v in config.free_flight.to_array() {
        w.real(v);
    }
    for v in config.contact.to_array() {
        w.real(v);
    }
    for v in config.limits.to_array() {
        w.real(v);
    }
    canonical::plan_settings(w, &config.plan);
}

fn write_phase<T: WireReal>(w: &mut Writer<'_>, phase: &Phase<T>) -> Option<()> {
    let name = phase.name.as_bytes();
    if name.len() > MAX_PHASE_NAME {
        return None;
    }
    w.u8(u8::try_from(name.len()).ok()?);
    w.bytes(name);
    canonical::shape(w, phase.shape);
    canonical::source(w, phase.value);
    canonical::source(w, phase.rate);
    canonical::law(w, phase.law);
    for slot in &phase.triggers {
        let Some((trigger, next)) = slot else {
            w.u8(0);
            continue;
        };
        w.u8(1);
        canonical::trigger(w, *trigger);
        match *next {
            Next::Phase(id) => {
                w.u8(0);
                w.u8(id);
            }
            Next::Fault(kind) => {
                w.u8(1);
                w.u8(u8::try_from(FaultKind::ALL.iter().position(|k| *k == kind)?).ok()?);
            }
        }
    }
    Some(())
}

/// Reads record `index` of an upload into `config`, the receiver's staging configuration.
/// Record 0 empties its plan; a phase record appends its phase, so the phases must come in
/// order after record 0 (the server's [`Upload`] keeps that order). Returns the number of
/// phases record 0 announces (0 for the other records).
///
/// # Errors
/// A field that is not one (a tag, flag, name or length), or a record longer or shorter than
/// its fields; `config` may then be partly written.
pub fn read_record<T: WireReal, const N: usize>(
    config: &mut Config<T, N>,
    index: usize,
    body: &[u8],
) -> Result<u8, UploadError> {
    let mut r = Reader::new(body);
    let mut phases = 0;
    let field = match index {
        0 => {
            phases = r.u8();
            if usize::from(phases) > N {
                return Err(UploadError::at(
                    "plan",
                    "more phases than this flight computer holds",
                ));
            }
            config.period_nanos = r.i64();
            config.latency_ticks = r.u32();
            config.params = Params::from_array(reals(&mut r));
            config.plan.clear();
            "vehicle"
        }
        1 => {
            read_controller(&mut r, config)?;
            "controller"
        }
        2 => {
            config.estimator = match r.u8() {
                0 => None,
                1 => Some(read_estimator(&mut r)),
                _ => {
                    return Err(UploadError::at(
                        "estimator",
                        "its presence flag is not 0 or 1",
                    ));
                }
            };
            "estimator"
        }
        _ => {
            let k = u8::try_from(index - HEADER_RECORDS).unwrap_or(u8::MAX);
            let in_phase = |e: UploadError| UploadError {
                phase: Some(k),
                ..e
            };
            if usize::from(k) != config.plan.len() {
                return Err(in_phase(UploadError::at("record", "out of order")));
            }
            let phase = read_phase(&mut r).map_err(in_phase)?;
            if !r.complete() || !r.at_end() {
                return Err(in_phase(UploadError::at(
                    "record",
                    "its length does not match its fields",
                )));
            }
            config
                .plan
                .try_push(phase)
                .map_err(|_| in_phase(UploadError::at("plan", "more phases than it holds")))?;
            return Ok(0);
        }
    };
    if r.complete() && r.at_end() {
        Ok(phases)
    } else {
        Err(UploadError::at(
            field,
            "the record's length does not match its fields",
        ))
    }
}

fn flag(r: &mut Reader<'_>, field: &'static str) -> Result<bool, UploadError> {
    match r.u8() {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(UploadError::at(field, "a flag that is not 0 or 1")),
    }
}

fn read_controller<T: WireReal, const N: usize>(
    r: &mut Reader<'_>,
    config: &mut Config<T, N>,
) -> Result<(), UploadError> {
    config.intervals = Intervals::from_array(reals(r));
    config.free_flight = FreeFlightGains::from_array(reals(r));
    config.contact = ContactGains::from_array(reals(r));
    config.limits = MeasurementLimits::from_array(reals(r));
    let plan = &mut config.plan;
    plan.start = r.u8();
    plan.recovery = r.u8();
    plan.safe_free_flight = r.u8();
    plan.safe_contact = r.u8();
    plan.docked = flag(r, "plan.docked")?.then(|| r.u8());
    plan.min_dwell_nanos = r.i64();
    plan.max_rebounds = r.u8();
    plan.goal = match r.u8() {
        0 => Goal::Duration,
        1 => Goal::Phase {
            phase: r.u8(),
            after_release: flag(r, "plan.goal")?,
        },
        _ => return Err(UploadError::at("plan.goal", "unknown goal")),
    };
    plan.max_jerk = flag(r, "plan.max_jerk")?.then(|| r.real());
    Ok(())
}

/// `K` reals in order.
fn reals<T: WireReal, const K: usize>(r: &mut Reader<'_>) -> [T; K] {
    let mut values = [T::ZERO; K];
    for v in &mut values {
        *v = r.real();
    }
    values
}

fn read_estimator<T: WireReal>(r: &mut Reader<'_>) -> EstimatorConfig<T> {
    let fix_every = r.u32();
    let fix_latency = r.u32();
    let values = reals(r);
    let max_rejections = r.u32();
    EstimatorConfig {
        max_rejections,
        ..EstimatorConfig::standard(fix_every, fix_latency)
    }
    .with_reals(values)
}

fn read_source<T: WireReal>(
    r: &mut Reader<'_>,
    field: &'static str,
) -> Result<Source<T>, UploadError> {
    match r.u8() {
        0 => Ok(Source::Keep),
        1 => Ok(Source::Measured),
        2 => Ok(Source::Given(r.real())),
        _ => Err(UploadError::at(
            field,
            "unknown source (not keep, measured or a value)",
        )),
    }
}

fn read_phase<T: WireReal>(r: &mut Reader<'_>) -> Result<Phase<T>, UploadError> {
    let len = usize::from(r.u8());
    let mut name = [0_u8; MAX_PHASE_NAME];
    let bytes = name
        .get_mut(..len)
        .ok_or(UploadError::at("name", "longer than 32 bytes"))?;
    for b in bytes.iter_mut() {
        *b = r.u8();
    }
    let name = known_phase_name(bytes).ok_or(UploadError::at(
        "name",
        "not a phase name this flight computer knows (dfmav_control::PHASE_NAMES)",
    ))?;
    let shape_tag = r.u8();
    let constant = read_source(r, "constant")?;
    let shape = match shape_tag {
        0 => Shape::Lateral { height: constant },
        1 => Shape::Slide { pitch: constant },
        2 => Shape::Rotate { height: constant },
        _ => return Err(UploadError::at("shape", "unknown shape")),
    };
    let value = read_source(r, "value")?;
    let rate = read_source(r, "rate")?;
    let law = match r.u8() {
        0 => Primitive::Coast,
        1 => Primitive::Accelerate {
            accel: r.real(),
            until_rate: flag(r, "law.until_rate")?.then(|| r.real()),
        },
        2 => Primitive::Exponential {
            gain: r.real(),
            until_rate: r.real(),
        },
        3 => Primitive::Trapezoid {
            peak_rate: r.real(),
            accel: r.real(),
            duration: r.real(),
        },
        _ => return Err(UploadError::at("law", "unknown time law")),
    };
    let mut phase = Phase::new(name, shape, value, rate, law);
    for slot in phase.triggers.iter_mut().take(MAX_TRIGGERS) {
        if !flag(r, "triggers")? {
            continue;
        }
        let trigger = match r.u8() {
            0 => Trigger::Elapsed(r.i64()),
            1 => Trigger::AtTime(r.i64()),
            2 => Trigger::ContactMade,
            3 => Trigger::Docked,
            4 => Trigger::Rebound,
            5 => Trigger::ContactLost,
            6 => Trigger::WallDistanceBelow(r.real()),
            7 => Trigger::ValueBelow(r.real()),
            8 => Trigger::ValueAbove(r.real()),
            _ => return Err(UploadError::at("triggers", "unknown condition")),
        };
        let next = match r.u8() {
            0 => Next::Phase(r.u8()),
            1 => Next::Fault(
                *FaultKind::ALL
                    .get(usize::from(r.u8()))
                    .ok_or(UploadError::at("triggers", "unknown fault"))?,
            ),
            _ => return Err(UploadError::at("triggers", "unknown target kind")),
        };
        *slot = Some((trigger, next));
    }
    Ok(phase)
}

/// An upload in progress at the receiver: whose, and how far.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Upload {
    /// The session of the simulator sending it.
    pub session: u32,
    /// Records it has, in order.
    pub received: usize,
    /// Records it announced ([`record_count`] of its configuration).
    pub count: usize,
    /// The whole was validated and is flown (later records answer as retries).
    pub accepted: bool,
}
