//! The simulator's side of the link: the handshake, then one sensor frame per evaluation and
//! a wait for the actuator frame with the same counter, with retries.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use dfmav_control::{Config, EstimateReport, SensorFrame, Telemetry};
use dfmav_link::upload::{RECORD_MAX, record_count, write_record};
use dfmav_link::{
    DecodeError, EncodeError, Frame, FrameReader, Hello, LinkKey, MAX_WIRE_LEN, Received, Refusal,
    SensorMessage, Signature, Signer, UploadMessage, UploadStatus, VERSION, WireReal, encode,
    encode_signed, narrow_frame, parameter_hash, plan_hash, widen_estimate, widen_telemetry,
};

use dfmav_sim::{
    LinkEvent, LinkEventKind, LinkFailure, LinkStats, MAX_LINK_EVENTS_PER_SECOND, MAX_PHASES,
    RemoteComputer, UploadStats,
};

use crate::{LinkError, Transport};

/// How long to wait for an answer and how often to ask again (`docs/hil.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RetryPolicy {
    /// Wait for the actuator frame this long after each send of a sensor frame. Default
    /// 50 ms: three orders of magnitude above a loopback round trip, short beside a human.
    pub timeout: Duration,
    /// Send the same sensor frame (same counter) again this many times before the run ends
    /// `link_timeout`. Default 10, so a flight computer that stops answering ends the run
    /// after 0.55 s.
    pub retries: u32,
    /// Give up the handshake after this long. Default 10 s (a spawned `dfmav fc` starts in
    /// well under a second, a board may need to boot).
    pub handshake_timeout: Duration,
    /// Send the `Hello` again this often until answered. Default 100 ms.
    pub handshake_interval: Duration,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self {
            timeout: Duration::from_millis(50),
            retries: 10,
            handshake_timeout: Duration::from_secs(10),
            handshake_interval: Duration::from_millis(100),
        }
    }
}

/// Every kind of link event, in the order of [`LinkClient`]'s suppressed counts.
const KINDS: [LinkEventKind; 5] = [
    LinkEventKind::Retry,
    LinkEventKind::Corrupted,
    LinkEventKind::Stale,
    LinkEventKind::Unexpected,
    LinkEventKind::Foreign,
];

/// The least wait for an upload record's answer: a record is a few hundred bytes, which a
/// 115 200 baud UART carries in about 25 ms.
const UPLOAD_MIN_TIMEOUT: Duration = Duration::from_millis(200);

/// Why a handshake did not open a session.
enum Handshake {
    /// Refused, for this reason (and the message that says so).
    Refused(Refusal, String),
    /// Anything else.
    Failed(LinkError),
}

impl Handshake {
    fn error(self) -> LinkError {
        match self {
            Self::Refused(_, message) => LinkError::Refused(message),
            Self::Failed(error) => error,
        }
    }
}

/// Round-trip time buckets: 1 us wide up to this many us, then one overflow bucket.
const HISTOGRAM_MICROS: usize = 20_000;

/// The simulator's side of a link to a flight computer of precision `T`.
pub struct LinkClient<T> {
    transport: Box<dyn Transport>,
    policy: RetryPolicy,
    reader: FrameReader,
    received: VecDeque<Result<Received<T>, DecodeError>>,
    /// With a link key: signs every frame sent, checks every frame received.
    signer: Option<Signer>,
    /// The session id of the accepted `Hello`, carried by every later frame.
    session: u32,
    counter: u32,
    events: Vec<LinkEvent>,
    /// The second of simulated time events are being counted in, and how many were reported.
    window: i64,
    reported: u32,
    /// Events counted but not reported in this window, by kind.
    suppressed: [u64; KINDS.len()],
    stats: LinkStats,
    histogram: Vec<u64>,
    overflow_max: Duration,
    closed: bool,
    /// The estimate report of the last answer (a computer that estimates, full telemetry).
    estimate: Option<EstimateReport<f64>>,
}

impl<T> std::fmt::Debug for LinkClient<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkClient")
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl<T: WireReal> LinkClient<T> {
    /// Opens a session: sends the `Hello` of `config` (its precision, period, plan and
    /// parameter hashes) until the flight computer answers, and checks the answer. With
    /// `full_telemetry` every answer carries the whole telemetry (the log then equals the
    /// in-process one); without it, only the command, mode, phase, faults and phase changes
    /// (the run and its events are the same, the logged references and errors are zero).
    /// With a `key`, every frame is signed and only frames signed with it, each later than the
    /// last, are accepted (`docs/hil.md`, "Authentication"). With `upload`, a flight computer
    /// that refuses the plan, parameters or period is sent `config` (`docs/hil.md`,
    /// "Uploading the configuration") and asked again.
    ///
    /// # Errors
    /// No answer within the policy's handshake timeout, a refusal (with what differs), a
    /// refused upload (with the field), another protocol version, or a transport error.
    pub fn connect(
        transport: Box<dyn Transport>,
        address: &str,
        config: &Config<T, MAX_PHASES>,
        policy: RetryPolicy,
        full_telemetry: bool,
        key: Option<LinkKey>,
        upload: bool,
    ) -> Result<Self, LinkError> {
        let hello = Hello {
            precision: T::PRECISION,
            session: session_id(),
            period_nanos: config.period_nanos,
            plan_hash: plan_hash(&config.plan),
            parameter_hash: parameter_hash(config),
            telemetry: full_telemetry,
        };
        let mut client = Self {
            transport,
            policy,
            reader: FrameReader::new(),
            received: VecDeque::new(),
            signer: key.map(Signer::new),
            session: hello.session,
            counter: 0,
            events: Vec::new(),
            window: 0,
            reported: 0,
            suppressed: [0; KINDS.len()],
            stats: LinkStats {
                address: address.to_owned(),
                precision: T::PRECISION.name(),
                ..LinkStats::default()
            },
            histogram: vec![0; HISTOGRAM_MICROS + 1],
            overflow_max: Duration::ZERO,
            closed: false,
            estimate: None,
        };
        match client.handshake(&hello, address) {
            Err(Handshake::Refused(refusal, _))
                if upload
                    && matches!(
                        refusal,
                        Refusal::Plan | Refusal::Parameters | Refusal::Period
                    ) =>
            {
                client.upload(config, address)?;
                client
                    .handshake(&hello, address)
                    .map_err(Handshake::error)?;
            }
            other => other.map_err(Handshake::error)?,
        }
        Ok(client)
    }

    /// Sends `config` record by record, each until acknowledged (`docs/hil.md`).
    fn upload(&mut self, config: &Config<T, MAX_PHASES>, address: &str) -> Result<(), LinkError> {
        let io = |context: &str| {
            let context = format!("{context} {address}");
            move |source| LinkError::Io { context, source }
        };
        let count = record_count(config);
        let count_byte = u8::try_from(count)
            .map_err(|_| LinkError::UploadRefused(format!("{count} records is too many")))?;
        let start = Instant::now();
        let mut stats = UploadStats::default();
        let mut wire = [0_u8; MAX_WIRE_LEN];
        for index in 0..count {
            let mut body = [0_u8; RECORD_MAX];
            let len = write_record(config, index, &mut body).ok_or_else(|| {
                LinkError::UploadRefused(format!(
                    "record {index} of the configuration does not fit a frame (a phase name over 32 bytes?)"
                ))
            })?;
            let message = UploadMessage {
                session: self.session,
                index: u8::try_from(index).unwrap_or(u8::MAX),
                count: count_byte,
                len: u8::try_from(len).unwrap_or(u8::MAX),
                body,
            };
            let mut attempts = 0;
            let ack = 'answered: loop {
                if attempts > self.policy.retries {
                    return Err(LinkError::NoAnswer {
                        address: address.to_owned(),
                        seconds: start.elapsed().as_secs_f64(),
                        keyed: self.signer.is_some(),
                    });
                }
                if attempts > 0 {
                    stats.retries += 1;
                }
                attempts += 1;
                let len = self
                    .encode(&Frame::Upload(message), &mut wire)
                    .map_err(|e| {
                        LinkError::UploadRefused(format!("cannot encode a record: {e}"))
                    })?;
                self.transport
                    .send(&wire[..len])
                    .map_err(io("cannot send the configuration to"))?;
                if attempts == 1 {
                    stats.records += 1;
                    stats.bytes += len as u64;
                }
                let deadline = Instant::now() + self.policy.timeout.max(UPLOAD_MIN_TIMEOUT);
                while let Some(result) = self
                    .next_frame(deadline)
                    .map_err(io("the link failed during the upload to"))?
                {
                    let Ok(received) = result else { continue };
                    if let Ok(Frame::UploadAck(ack)) = self.authenticate(received)
                        && ack.session == self.session
                        && ack.index == message.index
                    {
                        break 'answered ack;
                    }
                }
            };
            match ack.status {
                UploadStatus::Stored if index + 1 < count => {}
                UploadStatus::Accepted if index + 1 == count => {}
                UploadStatus::Stored | UploadStatus::Accepted => {
                    return Err(LinkError::UploadRefused(format!(
                        "record {index} of {count} answered {:?}",
                        ack.status
                    )));
                }
                UploadStatus::Refused | UploadStatus::Busy | UploadStatus::OutOfOrder => {
                    return Err(LinkError::UploadRefused(ack.text.as_str().to_owned()));
                }
            }
        }
        stats.seconds = start.elapsed().as_secs_f64();
        self.stats.upload = Some(stats);
        Ok(())
    }

    fn handshake(&mut self, hello: &Hello, address: &str) -> Result<(), Handshake> {
        let io = |context: &str| {
            let context = format!("{context} {address}");
            move |source| Handshake::Failed(LinkError::Io { context, source })
        };
        let mut wire = [0_u8; MAX_WIRE_LEN];
        let start = Instant::now();
        while start.elapsed() < self.policy.handshake_timeout {
            // Signed afresh each time: a keyed flight computer takes each timestamp once.
            let len = self.encode(&Frame::Hello(*hello), &mut wire).unwrap_or(0);
            self.transport
                .send(&wire[..len])
                .map_err(io("cannot send the handshake to"))?;
            let deadline = Instant::now() + self.policy.handshake_interval;
            while let Some(result) = self
                .next_frame(deadline)
                .map_err(io("the link failed during the handshake with"))?
            {
                // The one answer heeded whatever its signature (an unsigned one at a keyed side,
                // a signed one an unkeyed side cannot check): that the other side's key setting
                // differs, for this session.
                if let Ok(Received {
                    frame: Frame::HelloReply(reply),
                    ..
                }) = &result
                    && reply.session == hello.session
                    && reply.refusal == Some(Refusal::Authentication)
                {
                    return Err(Handshake::Failed(self.key_mismatch()));
                }
                let result = match result {
                    Ok(received) => match self.authenticate(received) {
                        Ok(frame) => Ok(frame),
                        Err(_) => continue,
                    },
                    Err(DecodeError::Signature) => continue,
                    Err(e) => Err(e),
                };
                match result {
                    Ok(Frame::HelloReply(reply)) if reply.session == hello.session => {
                        let Some(refusal) = reply.refusal else {
                            return Ok(());
                        };
                        // The same hashes refused: the flight computer holds a configuration
                        // it does not fly (part of a refused or abandoned upload).
                        let unflown = refusal == Refusal::Parameters
                            && (reply.period_nanos, reply.plan_hash, reply.parameter_hash)
                                == (hello.period_nanos, hello.plan_hash, hello.parameter_hash);
                        let what = if unflown {
                            "it flies no configuration until a whole upload validates (an earlier upload was refused or abandoned)"
                                .to_owned()
                        } else {
                            format!("its {} differs from this run's", refusal.describe())
                        };
                        return Err(Handshake::Refused(
                            refusal,
                            format!(
                                "{what} (flight computer: {} precision, tick {} ns, plan hash {:#018x}, parameter hash {:#018x}; simulator: {} precision, tick {} ns, plan hash {:#018x}, parameter hash {:#018x}){}",
                                reply.precision,
                                reply.period_nanos,
                                reply.plan_hash,
                                reply.parameter_hash,
                                hello.precision,
                                hello.period_nanos,
                                hello.plan_hash,
                                hello.parameter_hash,
                                match refusal {
                                    Refusal::Precision =>
                                        ": set run.controller_precision to the flight computer's",
                                    _ if unflown =>
                                        ": run with the configuration upload (the default; not --hil-no-upload)",
                                    _ =>
                                        ": run with the configuration upload (the default; not --hil-no-upload), or start `dfmav fc` with the same scenario, overrides and run.controller_precision",
                                },
                            ),
                        ));
                    }
                    Ok(Frame::HelloReply(reply)) if reply.refusal.is_some() => {
                        // A refusal in another version carries no session of ours.
                        return Err(Handshake::Failed(LinkError::Refused(format!(
                            "its {} differs",
                            reply.refusal.map_or("configuration", |r| r.describe())
                        ))));
                    }
                    Err(DecodeError::Version { version, .. }) => {
                        return Err(Handshake::Failed(LinkError::Version {
                            theirs: version,
                            ours: VERSION,
                        }));
                    }
                    _ => {}
                }
            }
        }
        Err(Handshake::Failed(LinkError::NoAnswer {
            address: address.to_owned(),
            seconds: self.policy.handshake_timeout.as_secs_f64(),
            keyed: self.signer.is_some(),
        }))
    }

    /// Why a flight computer answered `link key`, from this side's setting.
    fn key_mismatch(&self) -> LinkError {
        LinkError::Refused(if self.signer.is_some() {
            "it has no link key and this run has one: start `dfmav fc` with the same --key-file, or run without --hil-key-file".to_owned()
        } else {
            "it requires a link key: give this run the flight computer's key with --hil-key-file"
                .to_owned()
        })
    }

    /// `frame` on the wire into `out`, signed with a fresh timestamp if the link has a key.
    fn encode(&mut self, frame: &Frame<T>, out: &mut [u8]) -> Result<usize, EncodeError> {
        match self.signer.as_mut() {
            Some(signer) => {
                let timestamp = signer.next_timestamp(now_micros());
                encode_signed(frame, signer.key(), timestamp, out)
            }
            None => encode(frame, out),
        }
    }

    /// The signature rule: with a key, a frame signed with it and later than the last one
    /// accepted; without, an unsigned frame.
    fn authenticate(&mut self, received: Received<T>) -> Result<Frame<T>, DecodeError> {
        match (received.signature, self.signer.as_mut()) {
            (Signature::Unsigned, None) => Ok(received.frame),
            (Signature::Verified(timestamp), Some(signer)) => {
                signer.accept(timestamp).map(|()| received.frame)
            }
            (Signature::Unsigned, Some(_)) => Err(DecodeError::Unsigned),
            (_, None) | (Signature::Unchecked, Some(_)) => Err(DecodeError::Signed),
        }
    }

    /// The next frame (or rejected bytes) before `deadline`; `None` at the deadline.
    fn next_frame(
        &mut self,
        deadline: Instant,
    ) -> std::io::Result<Option<Result<Received<T>, DecodeError>>> {
        let mut buffer = [0_u8; 4 * MAX_WIRE_LEN];
        loop {
            if let Some(result) = self.received.pop_front() {
                return Ok(Some(result));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let n = self.transport.receive(&mut buffer, deadline - now)?;
            let key = self.signer.as_ref().map(Signer::key);
            for &byte in &buffer[..n] {
                if let Some(result) = self.reader.push_with::<T>(byte, key) {
                    self.received.push_back(result);
                }
            }
        }
    }

    /// Counts an event and reports it, unless this second's budget is spent (then it is
    /// summarised when the second ends): `None` for a counted, unreported event.
    fn note(&mut self, time_nanos: i64, kind: LinkEventKind) -> Option<&mut LinkEvent> {
        match kind {
            LinkEventKind::Retry => self.stats.retries += 1,
            LinkEventKind::Corrupted => self.stats.corrupted += 1,
            LinkEventKind::Stale => self.stats.stale += 1,
            LinkEventKind::Unexpected => self.stats.unexpected += 1,
            LinkEventKind::Foreign => self.stats.foreign += 1,
        }
        self.roll(time_nanos);
        if self.reported >= MAX_LINK_EVENTS_PER_SECOND {
            if let Some(count) = KINDS
                .iter()
                .position(|k| *k == kind)
                .and_then(|i| self.suppressed.get_mut(i))
            {
                *count += 1;
            }
            return None;
        }
        self.reported += 1;
        self.events.push(LinkEvent {
            time_nanos,
            counter: self.counter,
            kind,
            reason: None,
            stale_counter: None,
            suppressed: 0,
        });
        self.events.last_mut()
    }

    /// Starts the second of `time_nanos` if it is a new one, reporting the last one's
    /// suppressed events as one summary per kind.
    fn roll(&mut self, time_nanos: i64) {
        let window = time_nanos.div_euclid(1_000_000_000);
        if window != self.window {
            self.flush_suppressed(time_nanos);
            self.window = window;
            self.reported = 0;
        }
    }

    fn flush_suppressed(&mut self, time_nanos: i64) {
        for (kind, count) in KINDS.iter().zip(&mut self.suppressed) {
            if *count > 0 {
                self.events.push(LinkEvent {
                    time_nanos,
                    counter: self.counter,
                    kind: *kind,
                    reason: None,
                    stale_counter: None,
                    suppressed: std::mem::take(count),
                });
            }
        }
    }

    fn record_round_trip(&mut self, round_trip: Duration) {
        let micros = usize::try_from(round_trip.as_micros()).unwrap_or(usize::MAX);
        let bucket = micros.min(HISTOGRAM_MICROS);
        self.histogram[bucket] += 1;
        if bucket == HISTOGRAM_MICROS {
            self.overflow_max = self.overflow_max.max(round_trip);
        }
    }

    fn percentile(&self, fraction: f64) -> Option<f64> {
        let total: u64 = self.histogram.iter().sum();
        if total == 0 {
            return None;
        }
        let rank = ((total as f64 * fraction).ceil() as u64).clamp(1, total);
        let mut seen = 0;
        for (micros, count) in self.histogram.iter().enumerate() {
            seen += count;
            if seen >= rank {
                return Some(if micros == HISTOGRAM_MICROS {
                    self.overflow_max.as_secs_f64() * 1e6
                } else {
                    micros as f64 + 0.5
                });
            }
        }
        None
    }
}

impl<T: WireReal> RemoteComputer for LinkClient<T> {
    fn evaluate(
        &mut self,
        frame: &SensorFrame<f64>,
        interrupt: bool,
    ) -> Result<Telemetry<f64>, LinkFailure> {
        if self.closed {
            return Err(LinkFailure::Lost);
        }
        self.roll(frame.time_nanos);
        let message = Frame::<T>::Sensor(SensorMessage {
            session: self.session,
            counter: self.counter,
            interrupt,
            frame: narrow_frame(frame),
        });
        let mut wire = [0_u8; MAX_WIRE_LEN];
        self.stats.requests += 1;
        let start = Instant::now();
        for attempt in 0..=self.policy.retries {
            if attempt > 0 {
                self.note(frame.time_nanos, LinkEventKind::Retry);
            }
            // The same counter, signed afresh for a retry.
            let len = self
                .encode(&message, &mut wire)
                .map_err(|_| LinkFailure::Lost)?;
            self.transport
                .send(&wire[..len])
                .map_err(|_| LinkFailure::Lost)?;
            let deadline = Instant::now() + self.policy.timeout;
            while let Some(result) = self.next_frame(deadline).map_err(|_| LinkFailure::Lost)? {
                let result = match result.map(|received| self.authenticate(received)) {
                    Ok(Ok(frame)) => Ok(frame),
                    // Not of this run's flight computer: unsigned, another key, played back.
                    Ok(Err(reason))
                    | Err(
                        reason @ (DecodeError::Signature
                        | DecodeError::Signed
                        | DecodeError::Unsigned),
                    ) => {
                        if let Some(event) = self.note(frame.time_nanos, LinkEventKind::Foreign) {
                            event.reason = Some(reason);
                        }
                        continue;
                    }
                    Err(reason) => Err(reason),
                };
                match result {
                    Ok(Frame::Actuator(answer)) if answer.session != self.session => {
                        self.note(frame.time_nanos, LinkEventKind::Foreign);
                    }
                    Ok(Frame::Actuator(answer)) if answer.counter == self.counter => {
                        self.record_round_trip(start.elapsed());
                        self.stats.answered += 1;
                        self.counter = self.counter.wrapping_add(1);
                        self.estimate = answer.estimate.as_ref().map(widen_estimate);
                        return Ok(widen_telemetry(&answer.telemetry));
                    }
                    Ok(Frame::Actuator(answer)) => {
                        if let Some(event) = self.note(frame.time_nanos, LinkEventKind::Stale) {
                            event.stale_counter = Some(answer.counter);
                        }
                    }
                    Ok(_) => {
                        self.note(frame.time_nanos, LinkEventKind::Unexpected);
                    }
                    Err(reason) => {
                        if let Some(event) = self.note(frame.time_nanos, LinkEventKind::Corrupted) {
                            event.reason = Some(reason);
                        }
                    }
                }
            }
        }
        Err(LinkFailure::Timeout)
    }

    fn drain_events(&mut self, into: &mut Vec<LinkEvent>) {
        into.append(&mut self.events);
    }

    fn stats(&self) -> LinkStats {
        let max = self.histogram.iter().rposition(|c| *c > 0).map(|micros| {
            if micros == HISTOGRAM_MICROS {
                self.overflow_max.as_secs_f64() * 1e6
            } else {
                micros as f64 + 1.0
            }
        });
        LinkStats {
            round_trip_p50_us: self.percentile(0.5),
            round_trip_p99_us: self.percentile(0.99),
            round_trip_max_us: max,
            ..self.stats.clone()
        }
    }

    fn estimate(&self) -> Option<EstimateReport<f64>> {
        self.estimate
    }

    fn close(&mut self) {
        if !self.closed {
            self.closed = true;
            let last = self.window.saturating_mul(1_000_000_000);
            self.flush_suppressed(last);
            let mut wire = [0_u8; MAX_WIRE_LEN];
            let bye = Frame::<T>::Bye {
                session: self.session,
            };
            if let Ok(len) = self.encode(&bye, &mut wire) {
                // Best effort: the run is over either way.
                let _ = self.transport.send(&wire[..len]);
            }
        }
    }
}

/// Microseconds since 1970 (a signed frame's timestamp; 0 if the clock is before 1970).
pub(crate) fn now_micros() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
}

/// A random session number (the standard library's per-process hash keys come from the
/// operating system's random source), mixed with the time: a flight computer that served an
/// earlier run resets for this one, and a stranger cannot guess it.
pub(crate) fn session_id() -> u32 {
    use std::hash::{BuildHasher as _, Hasher as _};
    let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    hasher.write_u128(nanos);
    hasher.write_u32(std::process::id());
    let bits = hasher.finish();
    (bits ^ (bits >> 32)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfmav_link::{HelloReply, MAX_FRAME_LEN, Precision, Refusal};

    /// Answers every send with the next scripted datagram.
    struct Scripted {
        replies: VecDeque<Vec<u8>>,
        ready: Option<Vec<u8>>,
    }

    impl Transport for Scripted {
        fn send(&mut self, _bytes: &[u8]) -> std::io::Result<()> {
            self.ready = self.replies.pop_front();
            Ok(())
        }
        fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
            match self.ready.take() {
                Some(reply) => {
                    buffer[..reply.len()].copy_from_slice(&reply);
                    Ok(reply.len())
                }
                None => {
                    std::thread::sleep(timeout);
                    Ok(0)
                }
            }
        }
    }

    fn config() -> Config<f64, MAX_PHASES> {
        let scenario = dfmav_scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenarios/paper_dock_undock.toml"),
        )
        .unwrap();
        scenario.config.controller_config()
    }

    fn connect(
        transport: impl Transport + 'static,
        full: bool,
    ) -> Result<LinkClient<f64>, LinkError> {
        LinkClient::connect(
            Box::new(transport),
            "test",
            &config(),
            policy(),
            full,
            None,
            true,
        )
    }

    fn policy() -> RetryPolicy {
        RetryPolicy {
            handshake_timeout: Duration::from_millis(300),
            handshake_interval: Duration::from_millis(20),
            ..RetryPolicy::default()
        }
    }

    fn stuffed(raw: &[u8]) -> Vec<u8> {
        let mut out = vec![0_u8; MAX_WIRE_LEN];
        let n = cobs::encode(raw, &mut out);
        out.truncate(n);
        out.push(0);
        out
    }

    #[test]
    fn a_flight_computer_of_another_protocol_version_is_refused_with_both_versions() {
        let reply = Frame::<f64>::HelloReply(HelloReply {
            precision: Precision::F64,
            refusal: Some(Refusal::Version),
            session: 0,
            period_nanos: 1_000_000,
            plan_hash: 1,
            parameter_hash: 2,
        });
        let mut raw = [0_u8; MAX_FRAME_LEN];
        let len = reply.write_raw(&mut raw).unwrap();
        raw[1] = VERSION + 1;
        let crc = crc32fast::hash(&raw[..len - 4]);
        raw[len - 4..len].copy_from_slice(&crc.to_le_bytes());
        let transport = Scripted {
            replies: [stuffed(&raw[..len])].into(),
            ready: None,
        };
        let error = connect(transport, true).unwrap_err();
        assert!(
            matches!(error, LinkError::Version { theirs, ours } if theirs == VERSION + 1 && ours == VERSION),
            "{error}"
        );
        let theirs = format!("protocol version {}", VERSION + 1);
        assert!(error.to_string().contains(&theirs), "{error}");
    }

    #[test]
    fn silence_is_no_answer_after_the_handshake_timeout() {
        let transport = Scripted {
            replies: VecDeque::new(),
            ready: None,
        };
        let start = Instant::now();
        let error = connect(transport, true).unwrap_err();
        assert!(matches!(error, LinkError::NoAnswer { .. }), "{error}");
        assert!(start.elapsed() < Duration::from_secs(2));
    }

    /// Answers every sensor frame with `garbage` corrupted frames, then the right answer.
    struct Flooding {
        garbage: usize,
        queue: VecDeque<Vec<u8>>,
        reader: FrameReader,
    }

    impl Transport for Flooding {
        fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
            for &byte in bytes {
                if let Some(Ok(frame)) = self.reader.push::<f64>(byte) {
                    let reply = match frame {
                        Frame::Hello(hello) => Frame::<f64>::HelloReply(HelloReply {
                            precision: Precision::F64,
                            refusal: None,
                            session: hello.session,
                            period_nanos: hello.period_nanos,
                            plan_hash: hello.plan_hash,
                            parameter_hash: hello.parameter_hash,
                        }),
                        Frame::Sensor(m) => {
                            for _ in 0..self.garbage {
                                self.queue.push_back(vec![0x02, 0x00]);
                            }
                            Frame::Actuator(dfmav_link::ActuatorMessage {
                                session: m.session,
                                counter: m.counter,
                                full: false,
                                estimate: None,
                                telemetry: Telemetry::default(),
                            })
                        }
                        _ => continue,
                    };
                    let mut wire = [0_u8; MAX_WIRE_LEN];
                    let len = encode(&reply, &mut wire).unwrap();
                    self.queue.push_back(wire[..len].to_vec());
                }
            }
            Ok(())
        }
        fn receive(&mut self, buffer: &mut [u8], _timeout: Duration) -> std::io::Result<usize> {
            let Some(chunk) = self.queue.pop_front() else {
                return Ok(0);
            };
            buffer[..chunk.len()].copy_from_slice(&chunk);
            Ok(chunk.len())
        }
    }

    #[test]
    fn a_flood_of_garbage_is_counted_exactly_and_reported_at_a_bounded_rate() {
        // Issue 18, item 6: a peer answering garbage as fast as it can made one log message
        // per corrupted frame (11 GB in a minute).
        let transport = Flooding {
            garbage: 50,
            queue: VecDeque::new(),
            reader: FrameReader::new(),
        };
        let mut client = connect(transport, false).unwrap();
        let mut events = Vec::new();
        let ticks = 2500_u32;
        for k in 0..ticks {
            let frame = SensorFrame {
                time_nanos: i64::from(k) * 1_000_000,
                ..SensorFrame::default()
            };
            client.evaluate(&frame, false).unwrap();
            client.drain_events(&mut events);
        }
        client.close();
        client.drain_events(&mut events);
        let corrupted = client.stats().corrupted;
        assert_eq!(corrupted, u64::from(ticks) * 50);
        // 2.5 simulated seconds: at most the budget of each started second one by one, and
        // one summary per second after it.
        let single = events.iter().filter(|e| e.suppressed == 0).count() as u64;
        let summaries = events.iter().filter(|e| e.suppressed > 0).count() as u64;
        assert_eq!(single, 3 * u64::from(MAX_LINK_EVENTS_PER_SECOND));
        assert_eq!(summaries, 3);
        let summarised: u64 = events.iter().map(|e| e.suppressed).sum();
        assert_eq!(single + summarised, corrupted);
    }
}
