//! `dfmav log recover`: rebuilds a valid, indexed MCAP from a log cut short.
//!
//! A run killed by SIGKILL (or a power loss) leaves an MCAP without summary or footer, and its
//! last chunk is unfinished: the `mcap` writer streams each chunk behind a placeholder header
//! (length, sizes and CRC all `0xFF..`) that it patches only when the chunk ends, so readers that
//! trust the record length (the official Python reader raises `RecordLengthLimitExceeded`) stop
//! there. [`recover`] reads the file record by record and keeps every header, schema, channel,
//! metadata, attachment and complete message, including those inside complete chunks (zstd, lz4
//! or uncompressed) and inside the unfinished last chunk, which it stream-decompresses as far as
//! the bytes go, keeping each message record that is complete. It writes them, with their
//! times, sequence numbers, schema and channel ids, to a new chunked, indexed MCAP with the
//! input's chunk compression, through [`PartialFile`], so the output appears atomically and
//! nothing is left behind on error.
//!
//! Damage other than a cut end is survived: a record that does not parse is skipped, a chunk
//! that fails to decompress keeps the messages decoded before the failure, and a CRC mismatch is
//! reported (the contents are kept). Where the framing itself is damaged (an unknown opcode, a
//! length past the end of the file or past the caps), reading resynchronises on the next
//! plausible record (a chunk whose header parses, a metadata record, the data end or the
//! footer) and goes on. When the file still ends with its footer, the schemas and channels of
//! its summary section are kept first, so a damaged first chunk does not lose every channel.
//! Every size is checked against the file and a cap before anything is allocated
//! ([`crate::mcap_read`]). No input makes it panic.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{
    self, AttachmentHeader, ChunkHeader, MessageHeader, Metadata, SchemaHeader, op,
};
use mcap::{Compression, McapError, WriteOptions, Writer};

use crate::mcap_read::{Fields, MAX_CHUNK_BYTES, MAX_RECORD_BYTES, fill};
use crate::output::{OutputError, PartialFile, check_outputs, destination_of_partial};

mod parse;
mod rewrite;
mod scan;

use parse::{
    parse_attachment, parse_channel, parse_chunk_header, parse_header, parse_message,
    parse_metadata, parse_schema,
};
use rewrite::Rewrite;
use scan::{Failure, scan};

/// Size of the read and write buffers, bytes.
const BUFFER_SIZE: usize = 1 << 20;

/// Size of the buffer that decoded chunk data is read through, bytes.
const DECODE_BUFFER_SIZE: usize = 64 << 10;

/// The placeholder the `mcap` writer puts in an unfinished chunk's length and size fields.
const PLACEHOLDER: u64 = u64::MAX;

/// Options of [`recover_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecoverOptions {
    /// Replace an existing output file (atomically). Without it an existing output is refused.
    pub force: bool,
}

/// What [`recover`] kept and what it had to leave.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct RecoverReport {
    /// The file read.
    pub input: PathBuf,
    /// The file written.
    pub output: PathBuf,
    /// The input was already a complete MCAP (it ended with a footer and the magic bytes); it was
    /// rewritten all the same.
    pub input_complete: bool,
    /// Messages kept.
    pub messages: u64,
    /// Messages kept per topic.
    pub topics: BTreeMap<String, u64>,
    /// Schemas kept.
    pub schemas: u64,
    /// Channels kept.
    pub channels: u64,
    /// Metadata records kept.
    pub metadata: u64,
    /// Attachments kept.
    pub attachments: u64,
    /// Chunks decoded whole, with a matching (or absent) CRC.
    pub chunks_complete: u64,
    /// Chunks cut short by the end of the file (the one being written when the run was killed):
    /// 0 or 1.
    pub chunks_incomplete: u64,
    /// Other chunks that could not be decoded whole (bad data, unknown compression, a CRC
    /// mismatch); the messages decoded before the damage are kept.
    pub chunks_damaged: u64,
    /// Chunks and attachments whose CRC did not match their contents, which were kept.
    pub crc_mismatches: u64,
    /// Records that could not be parsed, or named a schema or channel that was never defined
    /// (or was defined twice, differently), and were skipped.
    pub skipped_records: u64,
    /// Bytes at the end of the input that did not form a complete record (an unfinished chunk,
    /// or the start of a record), bytes.
    pub tail_bytes: u64,
    /// Messages salvaged from the unfinished chunk among [`Self::tail_bytes`].
    pub tail_messages: u64,
    /// Decompressed bytes of the unfinished chunk after its last complete record (the start of
    /// a record that was being written), bytes.
    pub tail_discarded_decoded_bytes: u64,
    /// Compression of the output's chunks: `"zstd"`, `"lz4"` or `""` (none), as in the input's
    /// first chunk.
    pub compression: &'static str,
    /// Times reading skipped damaged bytes to the next plausible record.
    pub resynchronised: u64,
    /// Bytes skipped that way.
    pub skipped_bytes: u64,
    /// Schemas and channels taken from the summary section (before the data section's own).
    pub summary_definitions: u64,
}

impl fmt::Display for RecoverReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let input = self.input.display();
        let damaged = self.damaged();
        if self.input_complete && !damaged {
            write!(
                f,
                "{input} was already a complete MCAP file; rewrote it anyway: "
            )?;
        } else if self.input_complete {
            write!(f, "{input} ends with its footer but is damaged inside: ")?;
        } else {
            write!(f, "{input} ends without a summary or footer: ")?;
        }
        self.write_recovered(f)?;
        self.write_losses(f)?;
        let compression = match self.compression {
            "" => "uncompressed",
            other => other,
        };
        write!(
            f,
            ". Wrote {} ({compression} chunks, indexed).",
            self.output.display()
        )
    }
}

impl RecoverReport {
    /// Whether the input was damaged inside: framing resynchronised, chunks damaged, records
    /// skipped or CRCs that did not match.
    fn damaged(&self) -> bool {
        self.resynchronised + self.chunks_damaged + self.skipped_records > 0
            || self.crc_mismatches > 0
    }

    /// What was recovered: the messages by topic, the other records kept, and the chunks they
    /// came from.
    fn write_recovered(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "recovered {}", plural(self.messages, "message"))?;
        if !self.topics.is_empty() {
            let topics: Vec<String> = self
                .topics
                .iter()
                .map(|(topic, count)| format!("{topic} {count}"))
                .collect();
            write!(f, " ({})", topics.join(", "))?;
        }
        let mut kept = vec![
            plural(self.schemas, "schema"),
            plural(self.channels, "channel"),
            plural(self.metadata, "metadata record"),
        ];
        if self.attachments > 0 {
            kept.push(plural(self.attachments, "attachment"));
        }
        let last = kept.pop().unwrap_or_default();
        write!(
            f,
            ", {} and {last}, from {}",
            kept.join(", "),
            plural(self.chunks_complete, "complete chunk"),
        )?;
        if self.chunks_incomplete > 0 {
            write!(
                f,
                " and {} cut short ({} salvaged from it)",
                plural(self.chunks_incomplete, "unfinished chunk"),
                plural(self.tail_messages, "message"),
            )?;
        }
        Ok(())
    }

    /// What was lost or is in doubt: the tail that formed no record, damaged chunks, failed
    /// CRCs, skipped records and bytes, and the definitions the summary section supplied.
    fn write_losses(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.tail_bytes > 0 {
            write!(
                f,
                "; the last {} did not form a complete record",
                plural(self.tail_bytes, "byte")
            )?;
            if self.tail_discarded_decoded_bytes > 0 {
                write!(
                    f,
                    " ({} decompressed bytes of an unfinished record were discarded)",
                    self.tail_discarded_decoded_bytes
                )?;
            }
        }
        if self.chunks_damaged > 0 {
            write!(
                f,
                "; {} could not be decoded whole (the messages before the damage are kept)",
                plural(self.chunks_damaged, "damaged chunk"),
            )?;
        }
        if self.crc_mismatches > 0 {
            write!(
                f,
                "; {} failed its CRC check (contents kept, possibly damaged)",
                plural(self.crc_mismatches, "record"),
            )?;
        }
        if self.skipped_records > 0 {
            write!(
                f,
                "; {} could not be read and were skipped",
                plural(self.skipped_records, "record")
            )?;
        }
        if self.resynchronised > 0 {
            write!(
                f,
                "; damaged framing: {} skipped in {} (reading resynchronised on the next record)",
                plural(self.skipped_bytes, "byte"),
                plural(self.resynchronised, "place"),
            )?;
        }
        if self.summary_definitions > 0 && self.damaged() {
            write!(
                f,
                "; {} taken from the summary section",
                plural(self.summary_definitions, "schema and channel record"),
            )?;
        }
        Ok(())
    }
}

fn plural(count: u64, noun: &str) -> String {
    if count == 1 {
        format!("1 {noun}")
    } else {
        format!("{count} {noun}s")
    }
}

/// Why a log could not be recovered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecoverError {
    /// The output was refused (it is the input, exists, is a device, ...) or could not be put in
    /// place.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The input could not be opened.
    #[error("{}: cannot open the log: {source}", path.display())]
    Open {
        /// The input.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// Reading the input failed (an I/O error, not damaged contents).
    #[error("{}: cannot read at byte {offset}: {source}", path.display())]
    Read {
        /// The input.
        path: PathBuf,
        /// Where, bytes from the start.
        offset: u64,
        /// The error.
        source: io::Error,
    },
    /// The input is not an MCAP file at all.
    #[error("{}: not an MCAP file: {reason}", path.display())]
    NotMcap {
        /// The input.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
    },
    /// Nothing before the damage makes a log: no channel was declared, so a rewrite would be a
    /// file `dfmav info` rejects. Nothing is written.
    #[error(
        "{}: nothing to recover: no channel is declared before the damage ({tail_bytes} bytes at the end were unreadable)", path.display()
    )]
    NothingToRecover {
        /// The input.
        path: PathBuf,
        /// Bytes at the end that could not be read as records.
        tail_bytes: u64,
    },
    /// Writing the recovered log failed.
    #[error("{}: cannot write the recovered log: {source}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// The error.
        source: McapError,
    },
}

/// The output [`recover`] writes when none is given: `<stem>.recovered.mcap` beside the input
/// (`logs/run.failed.mcap` -> `logs/run.failed.recovered.mcap`). A run's leftover temporary file
/// (`logs/.run.mcap.partial-<pid>-<n>`) is named after the log it was for
/// (`logs/run.recovered.mcap`).
#[must_use]
pub fn default_output(input: &Path) -> PathBuf {
    let base = destination_of_partial(input).unwrap_or_else(|| input.to_path_buf());
    let mut name = base
        .file_stem()
        .map_or_else(|| "recovered".into(), ToOwned::to_owned);
    name.push(".recovered.mcap");
    input.with_file_name(name)
}

/// Recovers `input` into `output`, which must not exist (see [`recover_with`] to replace it).
///
/// # Errors
/// See [`recover_with`].
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    recover_with(input, output, &RecoverOptions::default())
}

/// Recovers `input` into `output`: see the [module docs](self).
///
/// The output is checked with [`check_outputs`] first (it may not be the input, by any path or
/// link, nor a directory or device, nor an existing file unless [`RecoverOptions::force`]), then
/// written to a [`PartialFile`] and committed.
///
/// # Errors
/// A refused output, an input that cannot be read or is not an MCAP file, or a failed write.
/// Damaged contents are not an error: they are counted in the report.
pub fn recover_with(
    input: &Path,
    output: &Path,
    options: &RecoverOptions,
) -> Result<RecoverReport, RecoverError> {
    check_outputs(&[input], &[output], options.force)?;
    let file = File::open(input).map_err(|source| RecoverError::Open {
        path: input.to_path_buf(),
        source,
    })?;
    let input_len = file
        .metadata()
        .ok()
        .filter(std::fs::Metadata::is_file)
        .map(|metadata| metadata.len());
    let (partial, out_file) = PartialFile::create(output, options.force)?;
    let write_error = |source| RecoverError::Write {
        path: output.to_path_buf(),
        source,
    };
    let mut rewrite = Rewrite::new(BufWriter::with_capacity(BUFFER_SIZE, out_file));
    let mut reader = BufReader::with_capacity(BUFFER_SIZE, file);
    let read_error = |offset| {
        move |source| RecoverError::Read {
            path: input.to_path_buf(),
            offset,
            source,
        }
    };
    let mut summary_definitions = 0;
    if let Some(len) = input_len {
        for (opcode, body) in
            crate::resync::summary_definitions(&mut reader, len).map_err(read_error(len))?
        {
            if rewrite.record(opcode, &body).map_err(write_error)? {
                summary_definitions += 1;
            }
        }
        reader.seek(io::SeekFrom::Start(0)).map_err(read_error(0))?;
    }
    let scan = scan(&mut reader, input_len, &mut rewrite).map_err(|failure| match failure {
        Failure::Read { offset, source } => RecoverError::Read {
            path: input.to_path_buf(),
            offset,
            source,
        },
        Failure::NotMcap(reason) => RecoverError::NotMcap {
            path: input.to_path_buf(),
            reason,
        },
        Failure::Write(source) => write_error(source),
    })?;
    if rewrite.written.channels == 0 {
        // Dropping `partial` removes the temporary file.
        return Err(RecoverError::NothingToRecover {
            path: input.to_path_buf(),
            tail_bytes: scan.tail_bytes,
        });
    }
    let (sink, written) = rewrite.finish().map_err(write_error)?;
    let out_file = sink
        .into_inner()
        .map_err(|error| write_error(error.into_error().into()))?;
    drop(out_file);
    let output = partial.commit()?;
    Ok(RecoverReport {
        input: input.to_path_buf(),
        output,
        input_complete: scan.complete,
        messages: written.messages,
        topics: written.topics,
        schemas: written.schemas,
        channels: written.channels,
        metadata: written.metadata,
        attachments: written.attachments,
        chunks_complete: scan.chunks_complete,
        chunks_incomplete: scan.chunks_incomplete,
        chunks_damaged: scan.chunks_damaged,
        crc_mismatches: scan.crc_mismatches + written.crc_mismatches,
        skipped_records: scan.skipped_records + written.skipped_records,
        tail_bytes: scan.tail_bytes,
        tail_messages: scan.tail_messages,
        tail_discarded_decoded_bytes: scan.tail_discarded_decoded_bytes,
        compression: written.compression,
        resynchronised: scan.resynchronised,
        skipped_bytes: scan.skipped_bytes,
        summary_definitions,
    })
}

#[cfg(test)]
mod tests {
    use std::borrow::Cow;
    use std::io::Cursor;

    use proptest::prelude::*;

    use super::rewrite::Written;
    use super::scan::Scan;
    use super::*;

    /// A small log as the simulator writes it: three channels, metadata, several chunks.
    fn sample_log(compression: Option<Compression>) -> (Vec<u8>, u64) {
        let mut writer = WriteOptions::new()
            .profile("")
            .compression(compression)
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(8 << 10))
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let mut channels = Vec::new();
        for topic in ["/state", "/control", "/events"] {
            let schema = writer
                .add_schema(&format!("{topic}.schema"), "jsonschema", b"{}")
                .unwrap();
            channels.push(
                writer
                    .add_channel(schema, topic, "json", &BTreeMap::new())
                    .unwrap(),
            );
        }
        writer
            .write_metadata(&Metadata {
                name: "dfmav".into(),
                metadata: BTreeMap::from([("scenario".into(), "x = 1".into())]),
            })
            .unwrap();
        writer
            .attach(&mcap::Attachment {
                log_time: 1,
                create_time: 2,
                name: "notes.txt".into(),
                media_type: "text/plain".into(),
                data: Cow::Borrowed(b"hello"),
            })
            .unwrap();
        let count = 600_u32;
        for sequence in 0..count {
            let channel_id = channels[(sequence % 3) as usize];
            let data = format!(
                "{{\"t\": {sequence}, \"x\": {}}}",
                f64::from(sequence).sin()
            );
            writer
                .write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        sequence,
                        log_time: u64::from(sequence) * 1000,
                        publish_time: u64::from(sequence) * 1000 + 1,
                    },
                    data.as_bytes(),
                )
                .unwrap();
        }
        writer.finish().unwrap();
        (writer.into_inner().into_inner(), u64::from(count))
    }

    fn recover_bytes(input: &[u8]) -> Result<(Vec<u8>, Scan, Written), Failure> {
        let mut rewrite = Rewrite::new(Cursor::new(Vec::new()));
        let scan = scan(
            &mut Cursor::new(input),
            Some(input.len() as u64),
            &mut rewrite,
        )?;
        let (sink, written) = rewrite.finish()?;
        Ok((sink.into_inner(), scan, written))
    }

    fn assert_valid(output: &[u8], messages: u64) {
        let summary = mcap::Summary::read(output).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, messages);
        assert_eq!(
            mcap::MessageStream::new(output).unwrap().count() as u64,
            messages
        );
    }

    #[test]
    fn a_complete_log_is_rewritten_whole() {
        for compression in [None, Some(Compression::Zstd), Some(Compression::Lz4)] {
            let (log, count) = sample_log(compression);
            let (output, scan, written) = recover_bytes(&log).unwrap();
            assert!(scan.complete);
            assert_eq!(written.messages, count);
            assert_eq!((written.schemas, written.channels), (3, 3));
            assert_eq!((written.metadata, written.attachments), (1, 1));
            assert_eq!(
                scan.chunks_damaged + scan.skipped_records + scan.crc_mismatches,
                0
            );
            assert_valid(&output, count);
        }
    }

    #[test]
    fn an_empty_or_foreign_file_is_not_mcap() {
        assert!(matches!(recover_bytes(b""), Err(Failure::NotMcap(_))));
        assert!(matches!(
            recover_bytes(b"PK\x03\x04 zip"),
            Err(Failure::NotMcap(_))
        ));
    }

    #[test]
    fn a_corrupt_attachment_body_does_not_panic() {
        // Header fields and a data length that leave fewer than four bytes for the CRC.
        let mut body = Vec::new();
        body.extend_from_slice(&1u64.to_le_bytes());
        body.extend_from_slice(&2u64.to_le_bytes());
        body.extend_from_slice(&[0; 8]);
        body.extend_from_slice(&1u64.to_le_bytes());
        body.push(7);
        assert!(parse_attachment(&body).is_none());
    }

    #[test]
    fn a_placeholder_chunk_header_has_no_crc() {
        let mut body = Vec::new();
        for field in [0u64, 0, PLACEHOLDER] {
            body.extend_from_slice(&field.to_le_bytes());
        }
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        body.extend_from_slice(&4u32.to_le_bytes());
        body.extend_from_slice(b"zstd");
        body.extend_from_slice(&PLACEHOLDER.to_le_bytes());
        body.extend_from_slice(b"data");
        let (header, rest) = parse_chunk_header(&body).unwrap();
        assert_eq!(header.uncompressed_crc, 0);
        assert_eq!(header.compression, "zstd");
        assert_eq!(rest, b"data");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

        /// Flipped bytes never panic, and what comes out is a valid MCAP.
        #[test]
        fn flipped_bytes_recover_or_fail_cleanly(
            compression in prop_oneof![Just(None), Just(Some(Compression::Zstd)), Just(Some(Compression::Lz4))],
            flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8),
            cut in any::<prop::sample::Index>(),
            truncate in any::<bool>(),
        ) {
            let (mut log, count) = sample_log(compression);
            for (index, mask) in flips {
                let at = index.index(log.len());
                log[at] ^= mask;
            }
            if truncate {
                log.truncate(cut.index(log.len()));
            }
            if let Ok((output, _, written)) = recover_bytes(&log) {
                prop_assert!(written.messages <= count + 8);
                assert_valid(&output, written.messages);
            }
        }
    }
}
