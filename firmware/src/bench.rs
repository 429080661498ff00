//! The bench feed loop: frames from the host file `feed.bin`, one timed tick each, commands and
//! counts to `result.bin` (format in `feed`).

use dfmav_control::{
    ActuatorCommand, Config, ConfigError, EstimatorConfig, FlightComputer, PAPER_PHASES,
    PAPER_PLAN_F32, SensorFrame,
};

use crate::board::TickTimer;
use crate::feed::{self, FEED_HEADER, FRAME_BYTES, FeedHeader, RECORD_BYTES, Record, Trailer};
use crate::semihosting::{HostFile, Mode};
use crate::stack;

/// The computer the feed drives: the paper plan in single precision.
pub type Computer = FlightComputer<f32, PAPER_PHASES>;

/// Stack painted below the loop before it measures: far more than a tick may use (1 KB).
const PAINT_DEPTH: usize = 16 * 1024;
/// Records written to the host at once.
const BATCH: usize = 128;

/// Why the feed stopped.
#[derive(Clone, Copy, Debug)]
pub enum BenchError {
    /// `feed.bin` could not be opened.
    OpenFeed,
    /// `result.bin` could not be created.
    OpenResult,
    /// The header is not a bench feed's.
    Header,
    /// The file ended before its frame count.
    Truncated,
    /// A frame's contact flag is not 0 or 1.
    Frame,
    /// The host refused a write.
    Write,
    /// The configuration was rejected.
    Config,
}

impl BenchError {
    /// What went wrong, for the UART.
    pub fn message(self) -> &'static str {
        match self {
            Self::OpenFeed => "cannot open feed.bin in the emulator's working directory",
            Self::OpenResult => "cannot create result.bin in the emulator's working directory",
            Self::Header => "feed.bin: not a bench feed (wrong magic)",
            Self::Truncated => "feed.bin: shorter than its frame count",
            Self::Frame => "feed.bin: a frame's contact flag is not 0 or 1",
            Self::Write => "result.bin: the host refused a write",
            Self::Config => "the flight computer's configuration was rejected",
        }
    }
}

/// The measured tick: one symbol, so the image check can walk the calls made from it.
#[unsafe(no_mangle)]
#[inline(never)]
pub fn dfmav_firmware_tick(
    computer: &mut Computer,
    frame: &SensorFrame<f32>,
) -> ActuatorCommand<f32> {
    computer.tick(frame)
}

#[inline(never)]
fn build(config: &Config<f32, PAPER_PHASES>) -> Result<Computer, ConfigError> {
    FlightComputer::new(config)
}

/// Runs the whole feed; returns the ticks run.
pub fn run<C: TickTimer>(timer: &C) -> Result<u32, BenchError> {
    let mut input = HostFile::open(b"feed.bin\0", Mode::Read).ok_or(BenchError::OpenFeed)?;
    let mut header = [0_u8; FEED_HEADER];
    if !input.read_exact(&mut header) {
        return Err(BenchError::Header);
    }
    let header = FeedHeader::decode(&header).ok_or(BenchError::Header)?;
    let mut output = HostFile::open(b"result.bin\0", Mode::Write).ok_or(BenchError::OpenResult)?;

    let config = Config {
        estimator: header.estimator.map(|(every, latency)| {
            EstimatorConfig::standard(u32::from(every), u32::from(latency))
        }),
        ..Config::standard(PAPER_PLAN_F32, header.period_nanos)
    };
    let painted = stack::paint(stack::pointer(), PAINT_DEPTH);
    let mut computer = build(&config).map_err(|_| BenchError::Config)?;
    let stack_new = painted.used();
    let total_new = stack::top().saturating_sub(painted.start()) + stack_new;

    let painted = stack::paint(stack::pointer(), PAINT_DEPTH);
    let mut frame_bytes = [0_u8; FRAME_BYTES];
    let mut batch = [0_u8; BATCH * RECORD_BYTES];
    let mut filled = 0;
    for _ in 0..header.count {
        if !input.read_exact(&mut frame_bytes) {
            return Err(BenchError::Truncated);
        }
        let frame = feed::decode_frame(&frame_bytes).ok_or(BenchError::Frame)?;
        let start = timer.counts();
        let command = dfmav_firmware_tick(&mut computer, &frame);
        let counts = timer.elapsed(start);
        let slot = batch
            .get_mut(filled * RECORD_BYTES..)
            .ok_or(BenchError::Write)?;
        Record { command, counts }
            .encode(slot)
            .ok_or(BenchError::Write)?;
        filled += 1;
        if filled == BATCH {
            if !output.write_all(&batch) {
                return Err(BenchError::Write);
            }
            filled = 0;
        }
    }
    let stack_tick = painted.used();
    let total_tick = stack::top().saturating_sub(painted.start()) + stack_tick;
    let rest = batch.get(..filled * RECORD_BYTES).unwrap_or_default();
    let mut trailer = [0_u8; feed::TRAILER_BYTES];
    Trailer {
        ticks: header.count,
        stack_tick: stack_tick as u32,
        stack_new: stack_new as u32,
        stack_total: total_new.max(total_tick) as u32,
    }
    .encode(&mut trailer)
    .ok_or(BenchError::Write)?;
    if !output.write_all(rest) || !output.write_all(&trailer) {
        return Err(BenchError::Write);
    }
    Ok(header.count)
}
