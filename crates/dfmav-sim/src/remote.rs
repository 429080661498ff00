//! The seam to a flight computer at the other end of a link (`dfmav-hil` implements it): the
//! trait the loop ticks, how a link run can fail, and what the link reports. Pure data: no
//! transport lives here.

use dfmav_control::{EstimateReport, SensorFrame, Telemetry};
use dfmav_link::DecodeError;
use serde::Serialize;

/// Why a link run stopped before its end (a termination cause).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkFailure {
    /// The transport failed or closed (the flight computer's process ended, the port went
    /// away).
    Lost,
    /// No valid answer within the retry policy.
    Timeout,
    /// The flight computer commanded something no flight computer may: a non-finite input,
    /// or one outside the actuators' box (a broken or hostile peer).
    InvalidCommand,
}

impl LinkFailure {
    /// `link_lost` or `link_timeout`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Lost => "link_lost",
            Self::Timeout => "link_timeout",
            Self::InvalidCommand => "invalid_command",
        }
    }

    /// A one-line description.
    #[must_use]
    pub const fn describe(self) -> &'static str {
        match self {
            Self::Lost => "the link to the flight computer was lost",
            Self::Timeout => "the flight computer did not answer within the retry policy",
            Self::InvalidCommand => {
                "the flight computer commanded a non-finite input or one outside the actuators' box"
            }
        }
    }
}

/// What the client noticed on the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkEventKind {
    /// No answer within the timeout: the sensor frame was sent again (a request or its
    /// answer was lost, or is late).
    Retry,
    /// Bytes that are not a valid frame (CRC, COBS, length, fields) were dropped.
    Corrupted,
    /// An answer to an earlier counter (a duplicate, or the late answer to a retried
    /// request) was dropped.
    Stale,
    /// A frame of a kind the simulator does not expect here was dropped.
    Unexpected,
    /// An answer of another session (not this run's flight computer) was dropped.
    Foreign,
}

impl LinkEventKind {
    /// `retry`, `corrupted`, `stale`, `unexpected` or `foreign`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Retry => "retry",
            Self::Corrupted => "corrupted",
            Self::Stale => "stale",
            Self::Unexpected => "unexpected",
            Self::Foreign => "foreign",
        }
    }
}

/// One thing the client noticed, at the evaluation it happened in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkEvent {
    /// The evaluation's controller time, ns.
    pub time_nanos: i64,
    /// The counter of the sensor frame being answered.
    pub counter: u32,
    /// What happened.
    pub kind: LinkEventKind,
    /// For [`LinkEventKind::Corrupted`], why the frame was rejected; for
    /// [`LinkEventKind::Stale`], the stale answer's counter in `stale_counter`.
    pub reason: Option<DecodeError>,
    /// The counter of a stale answer.
    pub stale_counter: Option<u32>,
    /// A summary rather than one event: this many events of `kind` in the second that ended
    /// were counted but not reported one by one (a link that misbehaves faster than
    /// [`MAX_LINK_EVENTS_PER_SECOND`]). 0 for a single event.
    pub suppressed: u64,
}

/// The most link events reported one by one per second of simulated time; past it they are
/// counted and reported as one summary event per kind and second ([`LinkEvent::suppressed`]),
/// so that no peer can make the log grow faster than the states do. The counts of
/// [`LinkStats`] stay exact.
pub const MAX_LINK_EVENTS_PER_SECOND: u32 = 100;

/// Counts of a link run, for the summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LinkStats {
    /// The link, as given.
    pub address: String,
    /// The flight computer's precision.
    pub precision: &'static str,
    /// Evaluations requested (sensor frames with a new counter).
    pub requests: u64,
    /// Of them, answered.
    pub answered: u64,
    /// Sensor frames sent again after a timeout.
    pub retries: u64,
    /// Frames rejected by the decoder (CRC, COBS, length, fields).
    pub corrupted: u64,
    /// Answers to earlier counters (duplicates, late answers) dropped.
    pub stale: u64,
    /// Frames of an unexpected kind dropped.
    pub unexpected: u64,
    /// Answers of another session dropped.
    pub foreign: u64,
    /// Median round trip (send of the first attempt to the valid answer), us.
    pub round_trip_p50_us: Option<f64>,
    /// 99th percentile round trip, us.
    pub round_trip_p99_us: Option<f64>,
    /// Largest round trip, us.
    pub round_trip_max_us: Option<f64>,
    /// The configuration upload the handshake needed, if it needed one.
    pub upload: Option<UploadStats>,
}

/// A configuration sent to the flight computer before the run (`docs/hil.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct UploadStats {
    /// Records (frames) sent, retries not counted.
    pub records: u64,
    /// Their bytes on the wire (COBS-stuffed and delimited).
    pub bytes: u64,
    /// Records sent again after a timeout.
    pub retries: u64,
    /// From the first record to the acceptance, s.
    pub seconds: f64,
}

/// A flight computer at the other end of a link, as the simulation ticks it.
pub trait RemoteComputer: Send {
    /// One evaluation: a tick, or the contact-sensor interrupt. Returns the flight
    /// computer's telemetry in `f64` (its command is [`Telemetry::command`]).
    ///
    /// # Errors
    /// The link is lost, or the retry policy is exhausted.
    fn evaluate(
        &mut self,
        frame: &SensorFrame<f64>,
        interrupt: bool,
    ) -> Result<Telemetry<f64>, LinkFailure>;
    /// Moves the events noticed since the last call into `into`.
    fn drain_events(&mut self, into: &mut Vec<LinkEvent>);
    /// The counts so far.
    fn stats(&self) -> LinkStats;
    /// The estimate report of the last evaluation, when the flight computer estimates its
    /// state and sends it (full telemetry); `None` otherwise.
    fn estimate(&self) -> Option<EstimateReport<f64>> {
        None
    }
    /// Ends the session (`Bye`); later evaluations fail.
    fn close(&mut self);
}
