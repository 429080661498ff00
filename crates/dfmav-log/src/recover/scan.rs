//! Reading the damaged input record by record: what is kept goes to the [`super::rewrite::Rewrite`].

#[allow(clippy::wildcard_imports)]
use super::*;

/// Why a scan stopped short of a report.
#[derive(Debug)]
pub(super) enum Failure {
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
pub(super) struct Scan {
    pub(super) complete: bool,
    pub(super) resynchronised: u64,
    pub(super) skipped_bytes: u64,
    pub(super) chunks_complete: u64,
    pub(super) chunks_incomplete: u64,
    pub(super) chunks_damaged: u64,
    pub(super) crc_mismatches: u64,
    pub(super) skipped_records: u64,
    pub(super) tail_bytes: u64,
    pub(super) tail_messages: u64,
    pub(super) tail_discarded_decoded_bytes: u64,
}

/// Reads an MCAP from `input` record by record and hands what it keeps to `out`.
///
/// `input_len` (the file's size, if known) lets a record that runs past the end be skipped
/// without reading it; without it such a record is read to the end of the input first.
pub(super) fn scan<R: Read + Seek, W: Write + Seek>(
    input: &mut R,
    input_len: Option<u64>,
    out: &mut Rewrite<W>,
) -> Result<Scan, Failure> {
    let mut source = Counted {
        inner: input,
        position: 0,
    };
    let mut scan = Scan::default();
    source.check_magic()?;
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
        let cap = record_cap(opcode);
        if is_damaged(opcode, length, input_len, source.position) {
            // Resynchronise on the next plausible record, or end with what is left as a tail.
            let next = if in_summary {
                None
            } else {
                source.resynchronise(start, input_len)?
            };
            let Some(next) = next else {
                scan.tail_bytes = input_len.map_or(9, |len| len.saturating_sub(start));
                break;
            };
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
                salvage_tail(&body, out, &mut scan)?;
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

/// The most of a record of `opcode` that is read, bytes. Only a chunk cut short is worth
/// reading: its complete messages can be salvaged. A record larger than any reader accepts is
/// damage, found before anything is allocated.
fn record_cap(opcode: u8) -> u64 {
    if opcode == op::CHUNK {
        MAX_CHUNK_BYTES.saturating_add(1024)
    } else {
        MAX_RECORD_BYTES
    }
}

/// Whether a record of `opcode` declaring `length` bytes, its body at `position` of an input of
/// `input_len` bytes (if known), is damage: an unknown opcode, a record over its cap, or a
/// record other than a chunk that runs past the end.
fn is_damaged(opcode: u8, length: u64, input_len: Option<u64>, position: u64) -> bool {
    // An unfinished chunk (a killed run's) declares a placeholder length: read what there is,
    // up to the cap.
    let unfinished = opcode == op::CHUNK && length == PLACEHOLDER;
    !(op::HEADER..=op::DATA_END).contains(&opcode)
        || (length > record_cap(opcode) && !unfinished)
        || input_len.is_some_and(|len| opcode != op::CHUNK && length > len.saturating_sub(position))
}

/// The chunk cut short by the end of the input, `body` as much of it as there is: its complete
/// messages go to `out`, and `scan` counts them, the chunk and what was discarded.
fn salvage_tail<W: Write + Seek>(
    body: &[u8],
    out: &mut Rewrite<W>,
    scan: &mut Scan,
) -> Result<(), Failure> {
    let before = out.written.messages;
    let decoded = truncated_chunk(body, out)?;
    scan.tail_messages = out.written.messages.saturating_sub(before);
    if let Some(decoded) = decoded {
        scan.chunks_incomplete = 1;
        scan.tail_discarded_decoded_bytes = decoded.discarded;
        scan.skipped_records += decoded.skipped;
    }
    Ok(())
}

/// A chunk whose whole record is in the file.
pub(super) fn complete_chunk<W: Write + Seek>(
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
pub(super) fn truncated_chunk<W: Write + Seek>(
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
pub(super) struct Decoded {
    /// Decompressed bytes consumed by complete records.
    pub(super) bytes: u64,
    /// Decompressed bytes after the last complete record.
    pub(super) discarded: u64,
    /// No decoder error, no record cut short, a known compression.
    pub(super) clean: bool,
    /// CRC-32 of the decompressed bytes read.
    pub(super) crc: u32,
    /// Records inside that could not be parsed.
    pub(super) skipped: u64,
}

/// Streams the records out of a chunk's data, handing each complete one to `out`; stops at the
/// first decoder error or the first record cut short, keeping everything before it.
pub(super) fn decode_chunk<W: Write + Seek>(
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
pub(super) struct Counted<'a, R> {
    pub(super) inner: &'a mut R,
    pub(super) position: u64,
}

impl<R: Read> Counted<'_, R> {
    /// Reads until `buf` is full or the input ends; returns how many bytes were read.
    pub(super) fn fill(&mut self, buf: &mut [u8]) -> Result<usize, Failure> {
        let offset = self.position;
        fill(self, buf).map_err(|source| Failure::Read { offset, source })
    }

    /// Reads the MCAP magic the input must start with.
    fn check_magic(&mut self) -> Result<(), Failure> {
        let mut magic = [0u8; 8];
        match self.fill(&mut magic)? {
            0 => Err(Failure::NotMcap("the file is empty")),
            n if n < magic.len() || magic != mcap::MAGIC => Err(Failure::NotMcap(
                "it does not start with the MCAP magic bytes",
            )),
            _ => Ok(()),
        }
    }
}

impl<R: Read + Seek> Counted<'_, R> {
    /// Moves to the next plausible record after the damaged one at `start` of an input of
    /// `input_len` bytes; returns its offset, or `None` when there is none (or the length of
    /// the input is not known).
    fn resynchronise(
        &mut self,
        start: u64,
        input_len: Option<u64>,
    ) -> Result<Option<u64>, Failure> {
        let Some(len) = input_len else {
            return Ok(None);
        };
        let next = crate::resync::next_record(self.inner, start + 1, len).map_err(|source| {
            Failure::Read {
                offset: start,
                source,
            }
        })?;
        let Some(next) = next else {
            return Ok(None);
        };
        self.inner
            .seek(io::SeekFrom::Start(next))
            .map_err(|source| Failure::Read {
                offset: next,
                source,
            })?;
        self.position = next;
        Ok(Some(next))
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
pub(super) struct Crc<R> {
    pub(super) inner: R,
    pub(super) hasher: crc32fast::Hasher,
}

impl<R: Read> Read for Crc<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let read = self.inner.read(buf)?;
        self.hasher.update(buf.get(..read).unwrap_or_default());
        Ok(read)
    }
}
