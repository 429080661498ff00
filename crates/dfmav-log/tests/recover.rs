//! `dfmav log recover`: logs cut short as a SIGKILL leaves them, at many points of the writing,
//! with zstd, lz4 and uncompressed chunks.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Cursor, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use dfmav_log::output::OutputError;
use dfmav_log::recover::{
    RecoverError, RecoverOptions, RecoverReport, default_output, recover, recover_with,
};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

/// The file on disk while the writer runs. Every write lands at once (the simulator's buffered
/// writer after a flush), so a copy at any moment is what a SIGKILL would leave.
#[derive(Clone, Default)]
struct Disk(Arc<Mutex<Cursor<Vec<u8>>>>);

impl Disk {
    fn copy(&self) -> Vec<u8> {
        self.0.lock().unwrap().get_ref().clone()
    }
}

impl Write for Disk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.lock().unwrap().write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Disk {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.0.lock().unwrap().seek(pos)
    }
}

/// One message as written.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Sent {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// The file on disk at one moment of the writing.
struct Kill {
    bytes: Vec<u8>,
    /// Messages written by then.
    written: usize,
}

/// A log written to the end, and copies of it taken while it was being written.
struct Log {
    complete: Vec<u8>,
    kills: Vec<Kill>,
    messages: Vec<Sent>,
    metadata: Metadata,
    compression: &'static str,
}

/// A seeded generator, so the logs are the same on every run.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

const TOPICS: [(&str, &str); 4] = [
    ("/vehicle/state", "dfmav.State"),
    ("/controller/command", "dfmav.Command"),
    ("/events", "dfmav.Event"),
    ("/scene/vehicle", "foxglove.SceneUpdate"),
];

/// Writes `count` messages as the simulator does (JSON on four channels with JSON schemas, one
/// metadata record, chunks of `chunk_size`), copying the disk every `kill_every` messages.
fn write_log(
    compression: Option<Compression>,
    chunk_size: u64,
    count: usize,
    kill_every: usize,
) -> Log {
    let disk = Disk::default();
    let mut writer = WriteOptions::new()
        .profile("")
        .library("dfmav test")
        .compression(compression)
        .compression_level(1)
        .compression_threads(0)
        .chunk_size(Some(chunk_size))
        .create(disk.clone())
        .unwrap();
    let mut channels = Vec::new();
    for (topic, schema_name) in TOPICS {
        let schema = format!(
            "{{\"title\": \"{schema_name}\", \"type\": \"object\", \"properties\": {{\"t\": {{\"type\": \"number\"}}}}}}"
        );
        let schema = writer
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .unwrap();
        let metadata = BTreeMap::from([("frame".to_owned(), "world".to_owned())]);
        channels.push((
            topic,
            writer
                .add_channel(schema, topic, "json", &metadata)
                .unwrap(),
        ));
    }
    let metadata = Metadata {
        name: "dfmav".into(),
        metadata: BTreeMap::from([
            ("program".to_owned(), "dfmav".to_owned()),
            ("scenario".to_owned(), "[vehicle]\nmass = 1.2\n".repeat(20)),
        ]),
    };
    writer.write_metadata(&metadata).unwrap();
    let mut random = Lcg(7);
    let mut sequences = [0u32; TOPICS.len()];
    let mut messages = Vec::with_capacity(count);
    let mut kills = Vec::new();
    for n in 0..count {
        // The state on every tick, the command on every other, the rest now and then.
        let slot = match n % 8 {
            0 | 2 | 4 | 6 => 0,
            1 | 5 => 1,
            3 => 2,
            _ => 3,
        };
        let (topic, channel_id) = channels[slot];
        let t = n as f64 * 1e-3;
        let values: Vec<String> = (0..4 + slot * 3)
            .map(|_| format!("{:.7}", random.next() * 20.0 - 10.0))
            .collect();
        let data = format!(
            "{{\"t\": {t:.6}, \"topic\": \"{topic}\", \"values\": [{}]}}",
            values.join(", ")
        )
        .into_bytes();
        let log_time = n as u64 * 1_000_000;
        let header = MessageHeader {
            channel_id,
            sequence: sequences[slot],
            log_time,
            publish_time: log_time + 17,
        };
        sequences[slot] += 1;
        writer.write_to_known_channel(&header, &data).unwrap();
        messages.push(Sent {
            topic: topic.to_owned(),
            sequence: header.sequence,
            log_time: header.log_time,
            publish_time: header.publish_time,
            data,
        });
        if (n + 1) % kill_every == 0 {
            kills.push(Kill {
                bytes: disk.copy(),
                written: n + 1,
            });
        }
    }
    writer.finish().unwrap();
    drop(writer);
    Log {
        complete: disk.copy(),
        kills,
        messages,
        metadata,
        compression: match compression {
            Some(Compression::Zstd) => "zstd",
            Some(Compression::Lz4) => "lz4",
            None => "",
        },
    }
}

/// The messages the `mcap` crate's own reader gets out of a cut file before it stops: those
/// of the complete chunks.
fn readable_by_mcap(bytes: &[u8]) -> usize {
    let Ok(stream) =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
    else {
        return 0;
    };
    stream.take_while(Result::is_ok).count()
}

/// Checks that `recovered` is a valid, indexed MCAP holding the first messages of `log`, byte
/// for byte, with its schemas, channels and metadata; returns how many messages it holds.
fn check_recovered(recovered: &[u8], log: &Log) -> usize {
    let summary = mcap::Summary::read(recovered)
        .unwrap()
        .expect("a summary section");
    let kept = summary.stats.as_ref().unwrap().message_count as usize;
    let mut indexed = 0;
    for index in &summary.chunk_indexes {
        assert_eq!(index.compression, log.compression);
        indexed += summary
            .stream_chunk(recovered, index)
            .unwrap()
            .map(Result::unwrap)
            .count();
    }
    assert_eq!(
        indexed, kept,
        "every message is reachable through the index"
    );
    let messages: Vec<Sent> = mcap::MessageStream::new(recovered)
        .unwrap()
        .map(|message| {
            let message = message.unwrap();
            Sent {
                topic: message.channel.topic.clone(),
                sequence: message.sequence,
                log_time: message.log_time,
                publish_time: message.publish_time,
                data: message.data.into_owned(),
            }
        })
        .collect();
    assert_eq!(messages.len(), kept);
    assert!(
        messages == log.messages[..kept],
        "the kept messages are the first ones written, unchanged"
    );
    let original = mcap::Summary::read(&log.complete).unwrap().unwrap();
    assert_eq!(
        summary.channels, original.channels,
        "same channels, ids and schemas"
    );
    assert_eq!(summary.schemas, original.schemas);
    assert_eq!(summary.metadata_indexes.len(), 1);
    let metadata = mcap::read::metadata(recovered, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(metadata, log.metadata);
    kept
}

fn recover_bytes(
    directory: &Path,
    name: &str,
    bytes: &[u8],
) -> Result<(RecoverReport, Vec<u8>), RecoverError> {
    let input = directory.join(name);
    fs::write(&input, bytes).unwrap();
    let output = default_output(&input);
    let report = recover_with(&input, &output, &RecoverOptions { force: true })?;
    assert_eq!(report.output, output);
    Ok((report, fs::read(&output).unwrap()))
}

fn leftovers(directory: &Path) -> Vec<PathBuf> {
    fs::read_dir(directory)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.to_string_lossy().contains(".partial-"))
        .collect()
}

/// Kills during the writing of a log with 1 MiB chunks (larger than zstd's 128 KiB blocks, so
/// an unfinished chunk holds whole compressed blocks), for one compression.
fn killed_logs_recover(compression: Option<Compression>) {
    let log = write_log(compression, 1 << 20, 24_000, 1_500);
    let directory = tempfile::tempdir().unwrap();
    let mut salvaged = 0;
    for kill in &log.kills {
        let complete_chunks = readable_by_mcap(&kill.bytes);
        let (report, recovered) = recover_bytes(directory.path(), "run.mcap", &kill.bytes).unwrap();
        let kept = check_recovered(&recovered, &log);
        assert_eq!(report.messages as usize, kept);
        assert_eq!(report.topics.values().sum::<u64>() as usize, kept);
        assert!(!report.input_complete);
        assert!(
            complete_chunks <= kept && kept <= kill.written,
            "{complete_chunks} <= {kept} <= {}",
            kill.written
        );
        if compression.is_none() {
            // Nothing is held back by a compressor: every message written is on disk.
            assert_eq!(kept, kill.written);
        }
        if kept > complete_chunks {
            assert_eq!(report.chunks_incomplete, 1);
            assert_eq!(report.tail_messages as usize, kept - complete_chunks);
            salvaged += 1;
        }
        assert_eq!(
            report.chunks_damaged + report.skipped_records + report.crc_mismatches,
            0
        );
        assert_eq!(
            (report.schemas, report.channels, report.metadata),
            (4, 4, 1)
        );
        assert_eq!(report.compression, log.compression);
        let text = report.to_string();
        assert!(text.contains("ends without a summary or footer"), "{text}");
        assert!(
            text.contains(&format!("recovered {kept} messages")),
            "{text}"
        );
    }
    // The unfinished chunk is decoded, not dropped: most kills salvage messages from it.
    assert!(
        salvaged * 2 > log.kills.len(),
        "{salvaged} of {} kills salvaged messages from the unfinished chunk",
        log.kills.len()
    );
    assert!(leftovers(directory.path()).is_empty());
}

#[test]
fn killed_zstd_logs_recover() {
    killed_logs_recover(Some(Compression::Zstd));
}

#[test]
fn killed_lz4_logs_recover() {
    killed_logs_recover(Some(Compression::Lz4));
}

#[test]
fn killed_uncompressed_logs_recover() {
    killed_logs_recover(None);
}

#[test]
fn a_complete_log_is_rewritten_and_says_so() {
    let log = write_log(Some(Compression::Zstd), 256 << 10, 6_000, usize::MAX);
    let directory = tempfile::tempdir().unwrap();
    let (report, recovered) = recover_bytes(directory.path(), "run.mcap", &log.complete).unwrap();
    assert!(report.input_complete);
    assert_eq!(check_recovered(&recovered, &log), log.messages.len());
    assert_eq!((report.chunks_incomplete, report.tail_bytes), (0, 0));
    assert!(report.chunks_complete > 3);
    assert!(report.to_string().contains("already a complete MCAP file"));
}

/// Truncations of a finished log (its chunk headers are real) and of a killed one (its last
/// chunk header is a placeholder) at many offsets: recovery never panics, and whatever it
/// keeps is a valid MCAP holding the first messages, unchanged.
#[test]
fn truncations_anywhere_recover_or_fail_cleanly() {
    let directory = tempfile::tempdir().unwrap();
    for compression in [Some(Compression::Zstd), Some(Compression::Lz4), None] {
        let log = write_log(compression, 64 << 10, 1_500, 1_000);
        let killed = &log.kills[0].bytes;
        for bytes in [&log.complete, killed] {
            // Every byte of the magic, header and first records, then evenly spread cuts.
            let len = bytes.len();
            let offsets = (0..100).chain((0..100).map(|k| 100 + k * (len - 100) / 100));
            let mut recovered_any = false;
            for offset in offsets {
                match recover_bytes(directory.path(), "cut.mcap", &bytes[..offset]) {
                    Ok((report, recovered)) => {
                        let kept = check_recovered_prefix(&recovered, &log);
                        assert_eq!(report.messages as usize, kept);
                        // Every offset is short of the end: no cut file is complete.
                        assert!(!report.input_complete, "cut at {offset}");
                        recovered_any = true;
                    }
                    Err(RecoverError::NotMcap { .. }) => assert!(offset < 8, "cut at {offset}"),
                    // Cut before the first channel: nothing is written (a file without
                    // channels is not a log). A longer prefix never has less.
                    Err(RecoverError::NothingToRecover { .. }) => {
                        assert!(!recovered_any, "cut at {offset}");
                    }
                    Err(error) => panic!("cut at {offset}: {error}"),
                }
            }
        }
    }
    assert!(leftovers(directory.path()).is_empty());
}

/// Like [`check_recovered`] for a cut that may fall before the schemas, channels or metadata.
fn check_recovered_prefix(recovered: &[u8], log: &Log) -> usize {
    let summary = mcap::Summary::read(recovered)
        .unwrap()
        .expect("a summary section");
    let kept = summary.stats.as_ref().unwrap().message_count as usize;
    let messages: Vec<(String, u32, Vec<u8>)> = mcap::MessageStream::new(recovered)
        .unwrap()
        .map(|message| {
            let message = message.unwrap();
            (
                message.channel.topic.clone(),
                message.sequence,
                message.data.into_owned(),
            )
        })
        .collect();
    assert_eq!(messages.len(), kept);
    for (got, sent) in messages.iter().zip(&log.messages) {
        assert_eq!(got, &(sent.topic.clone(), sent.sequence, sent.data.clone()));
    }
    kept
}

#[test]
fn the_output_may_not_be_the_input() {
    let log = write_log(Some(Compression::Zstd), 64 << 10, 500, 300);
    let directory = tempfile::tempdir().unwrap();
    let input = directory.path().join("run.mcap");
    fs::write(&input, &log.kills[0].bytes).unwrap();
    let hard_link = directory.path().join("link.mcap");
    fs::hard_link(&input, &hard_link).unwrap();
    for output in [&input, &hard_link] {
        for force in [false, true] {
            let error = recover_with(&input, output, &RecoverOptions { force }).unwrap_err();
            assert!(
                matches!(error, RecoverError::Output(OutputError::SameAsInput { .. })),
                "{error}"
            );
        }
    }
    assert_eq!(fs::read(&input).unwrap(), log.kills[0].bytes);
    // An existing output needs force; the default output sits beside the input.
    let output = default_output(&input);
    assert_eq!(output, directory.path().join("run.recovered.mcap"));
    recover(&input, &output).unwrap();
    let error = recover(&input, &output).unwrap_err();
    assert!(
        matches!(error, RecoverError::Output(OutputError::Exists { .. })),
        "{error}"
    );
    recover_with(&input, &output, &RecoverOptions { force: true }).unwrap();
    assert!(leftovers(directory.path()).is_empty());
}

#[test]
fn a_file_that_is_not_mcap_is_refused_and_leaves_nothing() {
    let directory = tempfile::tempdir().unwrap();
    for (name, bytes) in [
        ("empty.mcap", &b""[..]),
        ("notes.mcap", b"not an MCAP file at all"),
    ] {
        let input = directory.path().join(name);
        fs::write(&input, bytes).unwrap();
        let output = default_output(&input);
        let error = recover(&input, &output).unwrap_err();
        assert!(matches!(error, RecoverError::NotMcap { .. }), "{error}");
        assert!(
            error
                .to_string()
                .starts_with(&format!("{}: not an MCAP file", input.display()))
        );
        assert!(!output.exists());
    }
    let missing = directory.path().join("missing.mcap");
    let error = recover(&missing, &default_output(&missing)).unwrap_err();
    assert!(matches!(error, RecoverError::Open { .. }), "{error}");
    assert!(leftovers(directory.path()).is_empty());
    assert_eq!(fs::read_dir(directory.path()).unwrap().count(), 2);
}

#[test]
fn default_outputs_sit_beside_the_input() {
    assert_eq!(
        default_output(Path::new("logs/run.failed.mcap")),
        Path::new("logs/run.failed.recovered.mcap")
    );
    assert_eq!(
        default_output(Path::new("run")),
        Path::new("run.recovered.mcap")
    );
    // A run's leftover temporary file is named after the log it was for.
    assert_eq!(
        default_output(Path::new("logs/.run.mcap.partial-4242-0")),
        Path::new("logs/run.recovered.mcap")
    );
}
