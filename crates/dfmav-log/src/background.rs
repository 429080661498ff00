//! [`LogRecorder`]: the log as a [`Recorder`]. The simulation thread decimates and encodes
//! each message into a batch (protobuf encoding is cheap, about 80 ns a tick); the logging
//! thread writes the batches into the MCAP file, whose chunking and lz4 compression are the
//! expensive part, and forwards them to the live view. Messages are written in the order they
//! were recorded, so the file is a function of the run alone.

use std::io::{Seek, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use dfmav_model::Params;
use foxglove::Encode;

use super::channels::{
    Channel, ESTIMATE, EVENTS, LINK, SCENE_VEHICLE, STATE, SUPERVISOR, TF, Typed,
};
use super::live::LiveServer;
use super::messages::{Estimate, Event, State, Supervisor};
use super::writer::{McapLog, frame_transform, vehicle_scene};
use dfmav_sim::{Recorder, SimError, SimEvent, TickSample};

use crate::settings::LogSettings;

/// Records per batch: one wake-up of the logging thread per batch.
const BATCH: usize = 512;
/// Batches in flight between the threads: the bound on the log's memory (about 1 MB).
const QUEUE: usize = 16;

/// Encoded messages crossing to the logging thread.
#[derive(Default)]
struct Batch {
    bytes: Vec<u8>,
    records: Vec<(Channel, u64, usize)>,
}

impl Batch {
    fn with_capacity() -> Self {
        Self {
            bytes: Vec::with_capacity(BATCH * 256),
            records: Vec::with_capacity(BATCH),
        }
    }
}

/// Real-time pacing of a live run.
#[derive(Clone, Copy, Debug)]
struct Pacing {
    start: Instant,
    speed: f64,
}

/// The log of a run, as a [`Recorder`] (see the module docs).
pub struct LogRecorder<W: Write + Seek + Send + 'static> {
    sender: Option<SyncSender<Batch>>,
    spares: Receiver<Batch>,
    worker: Option<JoinHandle<Result<McapLog<W>, SimError>>>,
    batch: Batch,
    settings: LogSettings,
    params: Params<f64>,
    phase_names: Vec<String>,
    ticks: u64,
    contact: Option<bool>,
    phase: Option<u8>,
    pacing: Option<Pacing>,
    flushed_nanos: i64,
    stop: Option<Arc<AtomicUsize>>,
}

impl<W: Write + Seek + Send + 'static> LogRecorder<W> {
    /// Starts the logging thread over `log`, forwarding to `live` if given (then the run is
    /// paced to real time, sped up by `speed`).
    ///
    /// # Errors
    /// The thread cannot be started.
    pub fn spawn(
        log: McapLog<W>,
        settings: LogSettings,
        params: Params<f64>,
        phase_names: Vec<String>,
        live: Option<(LiveServer, f64)>,
    ) -> Result<Self, SimError> {
        let (sender, receiver) = sync_channel::<Batch>(QUEUE);
        let (give_back, spares) = sync_channel::<Batch>(QUEUE + 2);
        let pacing = live.as_ref().map(|(_, speed)| Pacing {
            start: Instant::now(),
            speed: *speed,
        });
        let server = live.map(|(server, _)| server);
        let worker = std::thread::Builder::new()
            .name("dfmav-log".into())
            .spawn(move || {
                let mut log = log;
                for mut batch in receiver {
                    let mut start = 0;
                    for &(channel, nanos, length) in &batch.records {
                        let end = start + length;
                        let data = batch.bytes.get(start..end).unwrap_or(&[]);
                        log.write_encoded(channel, nanos, data)?;
                        if let Some(server) = &server {
                            server.send(channel, nanos, data);
                        }
                        start = end;
                    }
                    batch.bytes.clear();
                    batch.records.clear();
                    let _ = give_back.try_send(batch);
                }
                if let Some(server) = server {
                    server.stop();
                }
                Ok(log)
            })
            .map_err(|e| SimError::Log(format!("cannot start the logging thread: {e}")))?;
        Ok(Self {
            sender: Some(sender),
            spares,
            worker: Some(worker),
            batch: Batch::with_capacity(),
            settings,
            params,
            phase_names,
            ticks: 0,
            contact: None,
            phase: None,
            pacing,
            flushed_nanos: 0,
            stop: None,
        })
    }

    /// Ends a live run's real-time wait as soon as `flag` holds a signal number (the flag the
    /// simulation stops on, [`dfmav_sim::Simulation::with_stop`]).
    #[must_use]
    pub fn with_stop(mut self, flag: Arc<AtomicUsize>) -> Self {
        self.stop = Some(flag);
        self
    }

    fn push<M: Encode>(&mut self, to: Typed<M>, nanos: u64, message: &M) -> Result<(), SimError> {
        let before = self.batch.bytes.len();
        message
            .encode(&mut self.batch.bytes)
            .map_err(|e| SimError::Log(format!("cannot encode a message: {e}")))?;
        self.record(to, nanos, before)
    }

    /// Files the message encoded into the batch from `before` on.
    fn record<M: Encode>(
        &mut self,
        to: Typed<M>,
        nanos: u64,
        before: usize,
    ) -> Result<(), SimError> {
        let length = self.batch.bytes.len() - before;
        self.batch.records.push((to.channel, nanos, length));
        if self.batch.records.len() >= BATCH {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), SimError> {
        if self.batch.records.is_empty() {
            return Ok(());
        }
        let spare = self
            .spares
            .try_recv()
            .unwrap_or_else(|_| Batch::with_capacity());
        let batch = std::mem::replace(&mut self.batch, spare);
        let sent = self.sender.as_ref().is_some_and(|s| s.send(batch).is_ok());
        if sent {
            Ok(())
        } else {
            // The thread stopped on an error; `finish` reports it.
            Err(SimError::Log("the logging thread stopped".into()))
        }
    }

    fn phase_name(&self, phase: u8) -> String {
        self.phase_names
            .get(usize::from(phase))
            .cloned()
            .unwrap_or_else(|| format!("phase {phase}"))
    }

    /// Sends what is left, waits for the thread, then finishes the file ([`McapLog::finish`]).
    ///
    /// # Errors
    /// The first error of the logging thread, or of finishing the file.
    pub fn finish(mut self) -> Result<W, SimError> {
        // A failed send means the thread stopped on an error, which the join below reports.
        let _ = self.flush();
        drop(self.sender.take());
        let worker = self
            .worker
            .take()
            .ok_or_else(|| SimError::Log("the logging thread is gone".into()))?;
        let log = worker
            .join()
            .map_err(|_| SimError::Log("the logging thread panicked".into()))??;
        log.finish()
    }

    fn pace(&mut self, time_nanos: i64) -> Result<(), SimError> {
        let Some(pacing) = self.pacing else {
            return Ok(());
        };
        // A live view gets its messages within 20 ms of simulated time.
        if time_nanos - self.flushed_nanos >= 20_000_000 {
            self.flush()?;
            self.flushed_nanos = time_nanos;
        }
        let due = Duration::try_from_secs_f64((time_nanos as f64 * 1e-9 / pacing.speed).max(0.0))
            .unwrap_or(Duration::MAX);
        // In slices of at most 50 ms, so that a stop request ends the wait.
        loop {
            let elapsed = pacing.start.elapsed();
            let stopped = self
                .stop
                .as_ref()
                .is_some_and(|flag| flag.load(Ordering::Relaxed) != 0);
            if due <= elapsed || stopped {
                break;
            }
            std::thread::sleep((due - elapsed).min(Duration::from_millis(50)));
        }
        Ok(())
    }
}

impl<W: Write + Seek + Send + 'static> Recorder for LogRecorder<W> {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), SimError> {
        let index = self.ticks;
        self.ticks += 1;
        let nanos = u64::try_from(sample.time_nanos).unwrap_or(0);
        let settings = self.settings;
        if index.is_multiple_of(u64::from(settings.every)) {
            let message = State::of(sample, &self.params);
            let before = self.batch.bytes.len();
            message.encode_into(&mut self.batch.bytes);
            self.record(STATE, nanos, before)?;
            if settings.estimate
                && let Some(estimate) = Estimate::of(sample)
            {
                let before = self.batch.bytes.len();
                estimate.encode_into(&mut self.batch.bytes);
                self.record(ESTIMATE, nanos, before)?;
            }
        }
        if index.is_multiple_of(u64::from(settings.view_every)) {
            let t = &sample.truth;
            self.push(TF, nanos, &frame_transform(nanos, t.x, t.z, t.theta))?;
        }
        // The vehicle entity is frame-locked to `body`, so /tf moves it; the scene itself is
        // re-sent when the mode (its colour) changes and every `scene_every` ticks for players
        // that seek.
        if index.is_multiple_of(u64::from(settings.scene_every))
            || self.contact != Some(sample.in_contact)
        {
            self.contact = Some(sample.in_contact);
            let scene = vehicle_scene(&self.params, nanos, sample.in_contact);
            self.push(SCENE_VEHICLE, nanos, &scene)?;
        }
        let tel = sample.telemetry;
        if index.is_multiple_of(u64::from(settings.status_every)) || self.phase != Some(tel.phase) {
            self.phase = Some(tel.phase);
            let status = Supervisor {
                t: sample.time_nanos as f64 * 1e-9,
                phase: u32::from(tel.phase),
                phase_name: self.phase_name(tel.phase),
                phase_entered: tel.phase_entered_nanos as f64 * 1e-9,
                faults: tel.faults.iter().map(|f| f.name().to_owned()).collect(),
                safe_command: tel.safe_command,
            };
            self.push(SUPERVISOR, nanos, &status)?;
        }
        self.pace(sample.time_nanos)
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        if let SimEvent::Link { t, event } = event {
            let message = super::messages::Link::of(*t, event);
            let nanos = (t * 1e9).round().max(0.0) as u64;
            return self.push(LINK, nanos, &message);
        }
        let message = Event::of(event, &|p| self.phase_name(p));
        let nanos = (message.t * 1e9).round().max(0.0) as u64;
        self.push(EVENTS, nanos, &message)
    }
}
