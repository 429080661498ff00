//! The host side of the firmware's bench feed (`docs/firmware.md`, `scripts/firmware-bench.sh`):
//!
//! - `firmware_feed write FEED [imu]`: simulates the paper scenario (`benches/common`) and writes
//!   the sensor frames of its periodic ticks, in single precision, as a bench feed file; with
//!   `imu`, the scenario with `[sensors] kind = "imu"` for a computer with the estimator.
//! - `firmware_feed check FEED RESULT [SYSTICK_HZ]`: replays the same frames through
//!   `FlightComputer<f32, _>` here, checks that every command in the firmware's `RESULT` has the
//!   same bits, and prints the firmware's instructions per tick (SysTick counts at
//!   `SYSTICK_HZ`, 25 MHz by default: the MPS2's 40 instructions a count, exact under
//!   `qemu-system-arm -icount shift=0`; 168000000 for the STM32F405) for FF, VI and the whole plan, and the stack
//!   depths. FF is the frames before the first contact less the last 50, VI the frames from the
//!   first contact to the release, the windows of `benches/controller.rs`.
//!
//! The file format is the firmware's own `firmware/src/feed.rs`, included here.

use std::process::ExitCode;

#[path = "../benches/common/mod.rs"]
mod common;
#[allow(
    dead_code,
    unreachable_pub,
    reason = "the firmware half of the format is unused on the host"
)]
#[path = "../firmware/src/feed.rs"]
mod feed;

use dfmav_control::{Config, EstimatorConfig, FlightComputer, PAPER_PLAN_F32, SensorFrame};
use feed::{FEED_HEADER, FRAME_BYTES, FeedHeader, RECORD_BYTES, Record, TRAILER_BYTES, Trailer};

/// SysTick's rate on the MPS2 (25 MHz): at `-icount shift=0` (1 ns per instruction) one count
/// is 40 instructions. The STM32F405's is QEMU's 168 MHz core clock (`check`'s third argument).
const MPS2_COUNTS_PER_SECOND: u64 = 25_000_000;

/// Instructions of `counts` SysTick counts at `counts_per_second`, at 1 ns per instruction.
fn instructions(counts: u32, counts_per_second: u64) -> u64 {
    (u64::from(counts) * 1_000_000_000 + counts_per_second / 2) / counts_per_second.max(1)
}

/// The estimator's fix schedule of the `imu` feed (`benches/common`'s).
const IMU_SCHEDULE: (u16, u16) = (10, 10);

fn write(path: &str, imu: bool) -> Result<(), String> {
    let (set, estimator) = if imu {
        (
            common::imu_recording().estimated::<f32>(),
            Some(IMU_SCHEDULE),
        )
    } else {
        (common::paper_recording().supervisor::<f32>(), None)
    };
    let period = set.computer.period_nanos();
    let count = u32::try_from(set.frames.len()).map_err(|_| "too many frames".to_owned())?;
    let mut bytes = vec![0_u8; FEED_HEADER + FRAME_BYTES * set.frames.len()];
    FeedHeader {
        period_nanos: period,
        count,
        estimator,
    }
    .encode(&mut bytes)
    .ok_or("header")?;
    for (frame, slot) in set
        .frames
        .iter()
        .zip(bytes[FEED_HEADER..].chunks_exact_mut(FRAME_BYTES))
    {
        feed::encode_frame(frame, slot).ok_or("frame")?;
    }
    std::fs::write(path, &bytes).map_err(|e| format!("{path}: {e}"))
}

fn read_feed(path: &str) -> Result<(FeedHeader, Vec<SensorFrame<f32>>), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let header = bytes
        .get(..FEED_HEADER)
        .and_then(FeedHeader::decode)
        .ok_or_else(|| format!("{path}: not a bench feed"))?;
    let frames = bytes[FEED_HEADER..]
        .chunks_exact(FRAME_BYTES)
        .enumerate()
        .map(|(index, chunk)| {
            feed::decode_frame(chunk).ok_or_else(|| format!("{path}: frame {index} is invalid"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if frames.len() != header.count as usize {
        return Err(format!(
            "{path}: {} frames, the header says {}",
            frames.len(),
            header.count
        ));
    }
    Ok((header, frames))
}

fn read_result(path: &str) -> Result<(Vec<Record>, Trailer), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let split = bytes
        .len()
        .checked_sub(TRAILER_BYTES)
        .ok_or_else(|| format!("{path}: too short for a result"))?;
    let trailer = Trailer::decode(&bytes[split..])
        .ok_or_else(|| format!("{path}: no result trailer (the firmware stopped early?)"))?;
    if split % RECORD_BYTES != 0 {
        return Err(format!("{path}: not a whole number of records"));
    }
    let records = bytes[..split]
        .chunks_exact(RECORD_BYTES)
        .filter_map(Record::decode)
        .collect();
    Ok((records, trailer))
}

/// Mean (rounded) and max instructions of the ticks in `window`.
fn stats(
    records: &[Record],
    window: std::ops::Range<usize>,
    counts_per_second: u64,
) -> Result<(u64, u64), String> {
    let counts: Vec<u64> = records
        .get(window.clone())
        .ok_or_else(|| format!("window {window:?} is outside the {} ticks", records.len()))?
        .iter()
        .map(|r| instructions(r.counts, counts_per_second))
        .collect();
    let n = counts.len().max(1) as u64;
    let sum: u64 = counts.iter().sum();
    Ok(((sum + n / 2) / n, counts.iter().copied().max().unwrap_or(0)))
}

fn check(feed_path: &str, result_path: &str, counts_per_second: u64) -> Result<(), String> {
    let (header, frames) = read_feed(feed_path)?;
    let (records, trailer) = read_result(result_path)?;
    if records.len() != frames.len() || trailer.ticks as usize != frames.len() {
        return Err(format!(
            "{result_path}: {} records (trailer {}), the feed has {} frames",
            records.len(),
            trailer.ticks,
            frames.len()
        ));
    }
    let config = Config {
        estimator: header.estimator.map(|(every, latency)| {
            EstimatorConfig::standard(u32::from(every), u32::from(latency))
        }),
        ..Config::standard(PAPER_PLAN_F32, header.period_nanos)
    };
    let mut computer = FlightComputer::new(&config).map_err(|e| format!("configuration: {e}"))?;
    let mut mismatches = 0_usize;
    let (mut thrust_difference, mut flap_difference) = (0.0_f32, 0.0_f32);
    for (index, (frame, record)) in frames.iter().zip(&records).enumerate() {
        let host = computer.tick(frame);
        let same = host.thrust.to_bits() == record.command.thrust.to_bits()
            && host.flap.to_bits() == record.command.flap.to_bits();
        if !same {
            if mismatches < 5 {
                eprintln!(
                    "tick {index} (t = {} ns): host ({:e}, {:e}), firmware ({:e}, {:e})",
                    frame.time_nanos,
                    host.thrust,
                    host.flap,
                    record.command.thrust,
                    record.command.flap
                );
            }
            mismatches += 1;
            thrust_difference = thrust_difference.max((host.thrust - record.command.thrust).abs());
            flap_difference = flap_difference.max((host.flap - record.command.flap).abs());
        }
    }
    if mismatches > 0 {
        return Err(format!(
            "{mismatches} of {} commands differ between the firmware and the host (largest \
             differences: thrust {thrust_difference:e} N, flap {flap_difference:e} rad)",
            frames.len()
        ));
    }
    eprintln!(
        "firmware_feed: {} commands bit-identical to the host's f32 ticks",
        frames.len()
    );
    let first_contact = frames
        .iter()
        .position(|f| f.contact)
        .unwrap_or(frames.len());
    let release = frames
        .iter()
        .skip(first_contact)
        .position(|f| !f.contact)
        .map_or(frames.len(), |p| p + first_contact);
    let (ff_mean, ff_max) = stats(
        &records,
        0..first_contact.saturating_sub(50),
        counts_per_second,
    )?;
    let (vi_mean, vi_max) = stats(&records, first_contact..release, counts_per_second)?;
    let (plan_mean, plan_max) = stats(&records, 0..records.len(), counts_per_second)?;
    // The estimator's feed reports under its own name (its budgets are its own).
    let name = if header.estimator.is_some() {
        "firmware_instructions_per_tick_estimated"
    } else {
        "firmware_instructions_per_tick"
    };
    println!(
        "{name} ff_mean={ff_mean} ff_max={ff_max} vi_mean={vi_mean} vi_max={vi_max} plan_mean={plan_mean} plan_max={plan_max}"
    );
    // Every tick's count, for a profile (`DFMAV_FEED_COUNTS=FILE`: "tick instructions" lines).
    if let Some(path) = std::env::var_os("DFMAV_FEED_COUNTS") {
        let text: String = records
            .iter()
            .enumerate()
            .map(|(index, r)| format!("{index} {}\n", instructions(r.counts, counts_per_second)))
            .collect();
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.to_string_lossy()))?;
    }
    // Where the longest tick is, to find what it did.
    let longest = records
        .iter()
        .enumerate()
        .max_by_key(|(index, r)| (r.counts, std::cmp::Reverse(*index)))
        .map_or(0, |(index, _)| index);
    eprintln!(
        "firmware_feed: plan_max={plan_max} at tick {longest} stack_new={} (instructions are SysTick counts at {counts_per_second} Hz, 1 ns each: +-{} each)",
        trailer.stack_new,
        instructions(1, counts_per_second)
    );
    println!("stack_tick={}", trailer.stack_tick);
    println!("stack_total={}", trailer.stack_total);
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let outcome = match args.iter().map(String::as_str).collect::<Vec<_>>()[1..] {
        ["write", feed] => write(feed, false),
        ["write", feed, "imu"] => write(feed, true),
        ["check", feed, result] => check(feed, result, MPS2_COUNTS_PER_SECOND),
        ["check", feed, result, rate] => match rate.parse::<u64>() {
            Ok(rate) if rate > 0 => check(feed, result, rate),
            _ => Err(format!("{rate}: not a SysTick rate in Hz")),
        },
        _ => Err(
            "usage: firmware_feed write FEED [imu] | firmware_feed check FEED RESULT [SYSTICK_HZ]"
                .to_owned(),
        ),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("firmware_feed: {message}");
            ExitCode::FAILURE
        }
    }
}
