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
        let damaged = self.resynchronised + self.chunks_damaged + self.skipped_records > 0
            || self.crc_mismatches > 0;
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
        if self.summary_definitions > 0 && damaged {
            write!(
                f,
                "; {} taken from the summary section",
                plural(self.summary_definitions, "schema and channel record"),
            )?;
        }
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

/// Why a scan stopped short of a report.
#[derive(Debug)]
enum Failure {
    /// Reading the input failed.
    Read {
        /// Where, bytes from the start.
        offset: u64,
        /// The error.
        source: io::Error,
    },
    /// The input is not an MCAP file.
    NotMcap(&'static str),
    /// Writing the output failed.
    Write(McapError),
}

impl From<McapError> for Failure {
    fn from(error: McapError) -> Self {
        Self::Write(error)
    }
}

/// What the scan of the input found, besides what it handed to the [`Rewrite`].
#[derive(Debug, Default)]
struct Scan {
    complete: bool,
    resynchronised: u64,
    skipped_bytes: u64,
    chunks_complete: u64,
    chunks_incomplete: u64,
    chunks_damaged: u64,
    crc_mismatches: u64,
    skipped_records: u64,
    tail_bytes: u64,
    tail_messages: u64,
    tail_discarded_decoded_bytes: u64,
}

/// Reads an MCAP from `input` record by record and hands what it keeps to `out`.
///
/// `input_len` (the file's size, if known) lets a record that runs past the end be skipped
/// without reading it; without it such a record is read to the end of the input first.
fn scan<R: Read + Seek, W: Write + Seek>(
    input: &mut R,
    input_len: Option<u64>,
    out: &mut Rewrite<W>,
) -> Result<Scan, Failure> {
    let mut source = Counted {
        inner: input,
        position: 0,
    };
    let mut scan = Scan::default();
    let mut magic = [0u8; 8];
    match source.fill(&mut magic)? {
        0 => return Err(Failure::NotMcap("the file is empty")),
        n if n < magic.len() || magic != mcap::MAGIC => {
            return Err(Failure::NotMcap(
                "it does not start with the MCAP magic bytes",
            ));
        }
        _ => {}
    }
    let mut body = Vec::new();
    let mut first = true;
    let mut in_summary = false;
    loop {
        let start = source.position;
        let mut head = [0u8; 9];
        let got = source.fill(&mut head)?;
        if got == 0 {
            break;
        }
        if got < head.len() {
            scan.tail_bytes = got as u64;
            break;
        }
        let [opcode, length @ ..] = head;
        let length = u64::from_le_bytes(length);
        // Only a chunk cut short is worth reading: its complete messages can be salvaged. A
        // record larger than any reader accepts is damage, found before anything is allocated.
        let cap = if opcode == op::CHUNK {
            MAX_CHUNK_BYTES.saturating_add(1024)
        } else {
            MAX_RECORD_BYTES
        };
        // An unfinished chunk (a killed run's) declares a placeholder length: read what there
        // is, up to the cap.
        let unfinished = opcode == op::CHUNK && length == PLACEHOLDER;
        let damaged = !(op::HEADER..=op::DATA_END).contains(&opcode)
            || (length > cap && !unfinished)
            || input_len.is_some_and(|len| {
                opcode != op::CHUNK && length > len.saturating_sub(source.position)
            });
        if damaged {
            // Resynchronise on the next plausible record, or end with what is left as a tail.
            let next = match input_len {
                Some(len) if !in_summary => {
                    crate::resync::next_record(source.inner, start + 1, len).map_err(|source| {
                        Failure::Read {
                            offset: start,
                            source,
                        }
                    })?
                }
                _ => None,
            };
            let Some(next) = next else {
                scan.tail_bytes = input_len.map_or(9, |len| len.saturating_sub(start));
                break;
            };
            source
                .inner
                .seek(io::SeekFrom::Start(next))
                .map_err(|source| Failure::Read {
                    offset: next,
                    source,
                })?;
            source.position = next;
            scan.resynchronised += 1;
            scan.skipped_bytes += next - start;
            first = false;
            continue;
        }
        body.clear();
        let offset = source.position;
        let read = (&mut source)
            .take(length.min(cap))
            .read_to_end(&mut body)
            .map_err(|source| Failure::Read { offset, source })?;
        if (read as u64) < length {
            scan.tail_bytes = source.position.saturating_sub(start);
            if opcode == op::CHUNK && !in_summary {
                let before = out.written.messages;
                let decoded = truncated_chunk(&body, out)?;
                scan.tail_messages = out.written.messages.saturating_sub(before);
                if let Some(decoded) = decoded {
                    scan.chunks_incomplete = 1;
                    scan.tail_discarded_decoded_bytes = decoded.discarded;
                    scan.skipped_records += decoded.skipped;
                }
            }
            break;
        }
        let is_first = std::mem::replace(&mut first, false);
        if opcode == op::FOOTER {
            let mut end = [0u8; 9];
            let got = source.fill(&mut end)?;
            scan.complete = got == mcap::MAGIC.len() && end.starts_with(mcap::MAGIC);
            if !scan.complete {
                scan.tail_bytes = got as u64;
            }
            break;
        }
        if in_summary {
            continue;
        }
        match opcode {
            op::HEADER if is_first => match parse_header(&body) {
                Some(header) => out.header = Some(header),
                None => scan.skipped_records += 1,
            },
            op::CHUNK => complete_chunk(&body, out, &mut scan)?,
            op::DATA_END => in_summary = true,
            _ => {
                if !out.record(opcode, &body)? {
                    scan.skipped_records += 1;
                }
            }
        }
    }
    Ok(scan)
}

/// A chunk whose whole record is in the file.
fn complete_chunk<W: Write + Seek>(
    body: &[u8],
    out: &mut Rewrite<W>,
    scan: &mut Scan,
) -> Result<(), Failure> {
    let Some((header, rest)) = parse_chunk_header(body) else {
        scan.chunks_damaged += 1;
        return Ok(());
    };
    out.chunk_started(&header.compression)?;
    let declared = usize::try_from(header.compressed_size)
        .ok()
        .and_then(|size| rest.get(..size));
    let data = declared.unwrap_or(rest);
    let decoded = decode_chunk(&header.compression, data, header.uncompressed_size, out)?;
    scan.skipped_records += decoded.skipped;
    let whole = declared.is_some()
        && decoded.clean
        && decoded.discarded == 0
        && decoded.bytes == header.uncompressed_size;
    let crc_matches = header.uncompressed_crc == 0 || decoded.crc == header.uncompressed_crc;
    if whole && !crc_matches {
        scan.crc_mismatches += 1;
    }
    if whole && crc_matches {
        scan.chunks_complete += 1;
    } else {
        scan.chunks_damaged += 1;
    }
    Ok(())
}

/// The chunk cut short by the end of the file: its header (if complete) and as much data as
/// there is. `None` if not even the header is there.
fn truncated_chunk<W: Write + Seek>(
    body: &[u8],
    out: &mut Rewrite<W>,
) -> Result<Option<Decoded>, Failure> {
    let Some((header, rest)) = parse_chunk_header(body) else {
        return Ok(None);
    };
    out.chunk_started(&header.compression)?;
    // A finished chunk cut by a truncation has its real sizes; an unfinished one placeholders.
    let data = usize::try_from(header.compressed_size)
        .ok()
        .and_then(|size| rest.get(..size))
        .unwrap_or(rest);
    decode_chunk(&header.compression, data, header.uncompressed_size, out).map(Some)
}

/// How far a chunk's data decoded (the default: not at all).
#[derive(Debug, Default)]
struct Decoded {
    /// Decompressed bytes consumed by complete records.
    bytes: u64,
    /// Decompressed bytes after the last complete record.
    discarded: u64,
    /// No decoder error, no record cut short, a known compression.
    clean: bool,
    /// CRC-32 of the decompressed bytes read.
    crc: u32,
    /// Records inside that could not be parsed.
    skipped: u64,
}

/// Streams the records out of a chunk's data, handing each complete one to `out`; stops at the
/// first decoder error or the first record cut short, keeping everything before it.
fn decode_chunk<W: Write + Seek>(
    compression: &str,
    data: &[u8],
    uncompressed_size: u64,
    out: &mut Rewrite<W>,
) -> Result<Decoded, Failure> {
    // An unfinished chunk's placeholder size reads what there is, up to the cap; a finished
    // chunk declaring more than the cap is damaged (a decompression bomb).
    if uncompressed_size != PLACEHOLDER && uncompressed_size > MAX_CHUNK_BYTES {
        return Ok(Decoded::default());
    }
    let uncompressed_size = uncompressed_size.min(MAX_CHUNK_BYTES);
    let decoder: Box<dyn Read + '_> = match compression {
        "" => Box::new(data),
        "zstd" => match zstd::stream::read::Decoder::with_buffer(data) {
            Ok(mut decoder) => {
                if decoder
                    .window_log_max(crate::mcap_read::ZSTD_WINDOW_LOG_MAX)
                    .is_err()
                {
                    return Ok(Decoded::default());
                }
                Box::new(decoder)
            }
            Err(_) => return Ok(Decoded::default()),
        },
        "lz4" => match lz4::Decoder::new(data) {
            Ok(decoder) => Box::new(decoder),
            Err(_) => return Ok(Decoded::default()),
        },
        _ => return Ok(Decoded::default()),
    };
    let mut reader = BufReader::with_capacity(
        DECODE_BUFFER_SIZE,
        Crc {
            inner: decoder.take(uncompressed_size),
            hasher: crc32fast::Hasher::new(),
        },
    );
    let mut decoded = Decoded::default();
    let mut body = Vec::new();
    let clean = loop {
        let mut head = [0u8; 9];
        let got = match fill(&mut reader, &mut head) {
            Ok(got) => got,
            Err(_) => break false,
        };
        if got == 0 {
            break true;
        }
        if got < head.len() {
            decoded.discarded = got as u64;
            break false;
        }
        let [opcode, length @ ..] = head;
        let length = u64::from_le_bytes(length);
        if length > MAX_RECORD_BYTES {
            decoded.discarded = 9;
            break false;
        }
        body.clear();
        let read = (&mut reader).take(length).read_to_end(&mut body);
        match read {
            Ok(read) if read as u64 == length => {}
            // A decoder error inside a record loses that record like a cut does.
            Ok(_) | Err(_) => {
                decoded.discarded = 9 + body.len() as u64;
                break false;
            }
        }
        decoded.bytes = decoded.bytes.saturating_add(9 + length);
        if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) && !out.record(opcode, &body)? {
            decoded.skipped += 1;
        }
    };
    decoded.clean = clean;
    decoded.crc = reader.into_inner().hasher.finalize();
    Ok(decoded)
}

/// A reader that counts the bytes read through it.
struct Counted<'a, R> {
    inner: &'a mut R,
    position: u64,
}

impl<R: Read> Counted<'_, R> {
    /// Reads until `buf` is full or the input ends; returns how many bytes were read.
    fn fill(&mut self, buf: &mut [u8]) -> Result<usize, Failure> {
        let offset = self.position;
        fill(self, buf).map_err(|source| Failure::Read { offset, source })
    }
}

impl<R: Read> Read for Counted<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let read = self.inner.read(buf)?;
        self.position = self.position.saturating_add(read as u64);
        Ok(read)
    }
}

/// A reader that computes the CRC-32 of the bytes read through it.
struct Crc<R> {
    inner: R,
    hasher: crc32fast::Hasher,
}

impl<R: Read> Read for Crc<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let read = self.inner.read(buf)?;
        self.hasher.update(buf.get(..read).unwrap_or_default());
        Ok(read)
    }
}

/// What the rewrite kept.
#[derive(Debug, Default)]
struct Written {
    messages: u64,
    topics: BTreeMap<String, u64>,
    schemas: u64,
    channels: u64,
    metadata: u64,
    attachments: u64,
    crc_mismatches: u64,
    skipped_records: u64,
    compression: &'static str,
}

/// A record kept before the output's writer exists (its compression is not known until the
/// first chunk or message).
enum Pending {
    Schema(SchemaHeader, Vec<u8>),
    Channel(records::Channel),
    Metadata(Metadata),
    Attachment(AttachmentHeader, Vec<u8>),
}

/// The output being written: the `mcap` writer, created at the first chunk (with that chunk's
/// compression) or the first message outside chunks (uncompressed chunks), and the ids it knows.
struct Rewrite<W: Write + Seek> {
    sink: Option<W>,
    writer: Option<Writer<W>>,
    header: Option<records::Header>,
    pending: Vec<Pending>,
    /// Topic of each channel id the writer accepted.
    channels: BTreeMap<u16, String>,
    schemas: BTreeSet<u16>,
    written: Written,
}

impl<W: Write + Seek> Rewrite<W> {
    fn new(sink: W) -> Self {
        Self {
            sink: Some(sink),
            writer: None,
            header: None,
            pending: Vec::new(),
            channels: BTreeMap::new(),
            schemas: BTreeSet::new(),
            written: Written::default(),
        }
    }

    /// A chunk begins; the first one decides the output's compression.
    fn chunk_started(&mut self, compression: &str) -> Result<(), McapError> {
        if self.writer.is_some() {
            return Ok(());
        }
        let (compression, name) = match compression {
            "" => (None, ""),
            "lz4" => (Some(Compression::Lz4), "lz4"),
            // zstd, and what cannot be decoded anyway: the simulator's choice.
            _ => (Some(Compression::Zstd), "zstd"),
        };
        self.start(compression, name)
    }

    fn start(
        &mut self,
        compression: Option<Compression>,
        name: &'static str,
    ) -> Result<(), McapError> {
        let Some(sink) = self.sink.take() else {
            return Ok(());
        };
        let header = self.header.take().unwrap_or(records::Header {
            profile: String::new(),
            library: String::new(),
        });
        let writer = WriteOptions::new()
            .profile(header.profile)
            .library(header.library)
            .compression(compression)
            .compression_level(1)
            // One compression thread: the output is then a function of the input alone.
            .compression_threads(0)
            // The simulator's chunks, so a recovered log reads like one that was not killed.
            .chunk_size(Some(crate::CHUNK_SIZE))
            .create(sink)?;
        self.writer = Some(writer);
        self.written.compression = name;
        for pending in std::mem::take(&mut self.pending) {
            match pending {
                Pending::Schema(header, data) => self.schema(header, data)?,
                Pending::Channel(channel) => self.channel(channel)?,
                Pending::Metadata(metadata) => self.metadata(metadata)?,
                Pending::Attachment(header, data) => self.attachment(header, data)?,
            }
        }
        Ok(())
    }

    /// Handles a schema, channel, message, metadata or attachment record (others are ignored);
    /// `false` if it could not be parsed.
    fn record(&mut self, opcode: u8, body: &[u8]) -> Result<bool, McapError> {
        match opcode {
            op::SCHEMA => match parse_schema(body) {
                Some((header, data)) => self.schema(header, data.to_vec())?,
                None => return Ok(false),
            },
            op::CHANNEL => match parse_channel(body) {
                Some(channel) => self.channel(channel)?,
                None => return Ok(false),
            },
            op::MESSAGE => match parse_message(body) {
                Some((header, data)) => self.message(&header, data)?,
                None => return Ok(false),
            },
            op::METADATA => match parse_metadata(body) {
                Some(metadata) => self.metadata(metadata)?,
                None => return Ok(false),
            },
            op::ATTACHMENT => match parse_attachment(body) {
                Some((header, data, crc_matches)) => {
                    if !crc_matches {
                        self.written.crc_mismatches += 1;
                    }
                    self.attachment(header, data.to_vec())?;
                }
                None => return Ok(false),
            },
            _ => {}
        }
        Ok(true)
    }

    /// Counts a record the writer refused for its contents; passes on any other error.
    fn refused(&mut self, result: Result<u16, McapError>) -> Result<Option<u16>, McapError> {
        match result {
            Ok(id) => Ok(Some(id)),
            Err(
                McapError::ConflictingSchemas(_)
                | McapError::ConflictingChannels(_)
                | McapError::InvalidSchemaId
                | McapError::UnknownSchema(..),
            ) => {
                self.written.skipped_records += 1;
                Ok(None)
            }
            Err(error) => Err(error),
        }
    }

    fn schema(&mut self, header: SchemaHeader, data: Vec<u8>) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Schema(header, data));
            return Ok(());
        };
        let added = writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data);
        if let Some(id) = self.refused(added)?
            && self.schemas.insert(id)
        {
            self.written.schemas += 1;
        }
        Ok(())
    }

    fn channel(&mut self, channel: records::Channel) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Channel(channel));
            return Ok(());
        };
        let added = writer.add_channel_with_id(
            channel.id,
            channel.schema_id,
            &channel.topic,
            &channel.message_encoding,
            &channel.metadata,
        );
        if let Some(id) = self.refused(added)?
            && self.channels.insert(id, channel.topic).is_none()
        {
            self.written.channels += 1;
        }
        Ok(())
    }

    fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), McapError> {
        let Some(topic) = self.channels.get(&header.channel_id) else {
            // No writer yet means no channel yet either: an orphan.
            self.written.skipped_records += 1;
            return Ok(());
        };
        let topic = topic.clone();
        let writer = match self.writer.as_mut() {
            Some(writer) => writer,
            None => {
                self.start(None, "")?;
                let Some(writer) = self.writer.as_mut() else {
                    return Ok(());
                };
                writer
            }
        };
        writer.write_to_known_channel(header, data)?;
        self.written.messages += 1;
        *self.written.topics.entry(topic).or_default() += 1;
        Ok(())
    }

    fn metadata(&mut self, metadata: Metadata) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Metadata(metadata));
            return Ok(());
        };
        writer.write_metadata(&metadata)?;
        self.written.metadata += 1;
        Ok(())
    }

    fn attachment(&mut self, header: AttachmentHeader, data: Vec<u8>) -> Result<(), McapError> {
        let Some(writer) = self.writer.as_mut() else {
            self.pending.push(Pending::Attachment(header, data));
            return Ok(());
        };
        writer.attach(&mcap::Attachment {
            log_time: header.log_time,
            create_time: header.create_time,
            name: header.name,
            media_type: header.media_type,
            data: data.into(),
        })?;
        self.written.attachments += 1;
        Ok(())
    }

    /// Writes the summary and footer; hands back the sink and what was kept.
    fn finish(mut self) -> Result<(W, Written), McapError> {
        if self.writer.is_none() {
            self.start(None, "")?;
        }
        let Some(mut writer) = self.writer.take() else {
            return Err(McapError::Io(io::Error::other(
                "the MCAP writer was not started",
            )));
        };
        writer.finish()?;
        Ok((writer.into_inner(), self.written))
    }
}

// Record layouts from the MCAP specification (https://mcap.dev/spec). Fields appended by a
// later version of the format are ignored, as the specification asks.

fn parse_header(body: &[u8]) -> Option<records::Header> {
    let mut fields = Fields(body);
    Some(records::Header {
        profile: fields.string()?,
        library: fields.string()?,
    })
}

fn parse_schema(body: &[u8]) -> Option<(SchemaHeader, &[u8])> {
    let mut fields = Fields(body);
    let header = SchemaHeader {
        id: fields.u16()?,
        name: fields.string()?,
        encoding: fields.string()?,
    };
    Some((header, fields.prefixed(false)?))
}

fn parse_channel(body: &[u8]) -> Option<records::Channel> {
    let mut fields = Fields(body);
    Some(records::Channel {
        id: fields.u16()?,
        schema_id: fields.u16()?,
        topic: fields.string()?,
        message_encoding: fields.string()?,
        metadata: fields.string_map()?,
    })
}

fn parse_message(body: &[u8]) -> Option<(MessageHeader, &[u8])> {
    let mut fields = Fields(body);
    let header = MessageHeader {
        channel_id: fields.u16()?,
        sequence: fields.u32()?,
        log_time: fields.u64()?,
        publish_time: fields.u64()?,
    };
    Some((header, fields.0))
}

fn parse_metadata(body: &[u8]) -> Option<Metadata> {
    let mut fields = Fields(body);
    Some(Metadata {
        name: fields.string()?,
        metadata: fields.string_map()?,
    })
}

/// An attachment, its data, and whether its CRC (over everything before the CRC) matches or is
/// absent (zero).
fn parse_attachment(body: &[u8]) -> Option<(AttachmentHeader, &[u8], bool)> {
    let mut fields = Fields(body);
    let header = AttachmentHeader {
        log_time: fields.u64()?,
        create_time: fields.u64()?,
        name: fields.string()?,
        media_type: fields.string()?,
    };
    let data = fields.prefixed(true)?;
    let covered = body.get(..body.len().checked_sub(fields.0.len())?)?;
    let crc = fields.u32()?;
    Some((header, data, crc == 0 || crc == crc32fast::hash(covered)))
}

/// A chunk's header and the bytes after it (its compressed records, possibly cut or longer).
fn parse_chunk_header(body: &[u8]) -> Option<(ChunkHeader, &[u8])> {
    let mut fields = Fields(body);
    let header = ChunkHeader {
        message_start_time: fields.u64()?,
        message_end_time: fields.u64()?,
        uncompressed_size: fields.u64()?,
        uncompressed_crc: fields.u32()?,
        compression: fields.string()?,
        compressed_size: fields.u64()?,
    };
    if header.uncompressed_size == PLACEHOLDER {
        // An unfinished chunk: its CRC is a placeholder too.
        return Some((
            ChunkHeader {
                uncompressed_crc: 0,
                ..header
            },
            fields.0,
        ));
    }
    Some((header, fields.0))
}

#[cfg(test)]
mod tests {
    use std::borrow::Cow;
    use std::io::Cursor;

    use proptest::prelude::*;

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
