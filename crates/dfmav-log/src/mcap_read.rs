//! The one low-level reader of MCAP files, for files nobody vouches for.
//!
//! Records are streamed from any [`Read`]; nothing is read whole. Every size a record declares
//! (its length, a chunk's compressed and uncompressed sizes, every field inside) is checked
//! against what is left of the file and against a stated cap ([`MAX_RECORD_BYTES`],
//! [`MAX_CHUNK_BYTES`]) before anything is allocated for it, and a chunk is decompressed as a
//! stream whose output is cut at its declared size. The first damaged record ends reading with
//! where and why ([`Stopped`]); no byte of any input panics or aborts.
//!
//! Record layouts are those of the MCAP specification (<https://mcap.dev/spec>); fields
//! appended by a later version of the format are ignored, as the specification asks.

use std::collections::BTreeMap;
use std::fmt;
use std::io::{self, BufReader, Read};

use mcap::records::op;

/// The largest record (outside a chunk, or inside one) this reader accepts, bytes: 64 MiB.
/// dfmav's largest is the metadata record, which holds the scenario text (at most 16 MiB).
pub const MAX_RECORD_BYTES: u64 = 64 << 20;

/// The largest chunk, compressed or decompressed, this reader accepts, bytes: 64 MiB (dfmav
/// writes chunks of 1 MiB, `crate::CHUNK_SIZE`, plus at most one record).
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// zstd windows above 2^25 bytes (32 MiB) are refused, so a frame cannot make the decoder
/// allocate more than that (a dfmav chunk needs at most 2 MiB).
pub(crate) const ZSTD_WINDOW_LOG_MAX: u32 = 25;

/// A record the readers of this crate use; the others are skipped.
#[derive(Debug)]
pub(crate) enum Record<'a> {
    /// A schema: its id, name and data (a protobuf `FileDescriptorSet` for dfmav's).
    Schema {
        /// Schema id.
        id: u16,
        /// Its name (`state.State`).
        name: &'a str,
        /// Its data.
        data: &'a [u8],
    },
    /// A channel.
    Channel {
        /// Channel id.
        id: u16,
        /// The schema its messages use.
        schema_id: u16,
        /// Its topic.
        topic: &'a str,
    },
    /// A message.
    Message {
        /// The channel it was published on.
        channel_id: u16,
        /// Log time, ns.
        log_time: u64,
        /// The encoded message.
        data: &'a [u8],
    },
    /// A metadata record.
    Metadata {
        /// Its name (`dfmav` for the run's).
        name: &'a str,
        /// Its entries.
        entries: BTreeMap<String, String>,
    },
}

/// Where and why reading stopped before the end of a complete file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Stopped {
    /// The offset of the damaged record (or of the end of the file), bytes.
    pub offset: u64,
    /// What is wrong there.
    pub why: String,
}

impl fmt::Display for Stopped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "stopped at byte {}: {}", self.offset, self.why)
    }
}

/// Why a file cannot be read at all.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// It does not start with the MCAP magic.
    NotMcap,
    /// Reading failed.
    Io(io::Error),
}

impl From<io::Error> for ReadError {
    fn from(e: io::Error) -> Self {
        Self::Io(e)
    }
}

/// A reader that counts the bytes read through it.
struct Counted<R> {
    inner: R,
    position: u64,
}

impl<R: Read> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.position += n as u64;
        Ok(n)
    }
}

/// Reads until `buf` is full or the input ends; the number of bytes read.
pub(crate) fn fill(reader: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while let Some(rest) = buf.get_mut(filled..) {
        if rest.is_empty() {
            break;
        }
        match reader.read(rest) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Reads exactly `length` bytes into `body` (cleared first), growing it only as bytes arrive.
/// `false` if the input ended first.
fn read_body(reader: &mut impl Read, length: u64, body: &mut Vec<u8>) -> io::Result<bool> {
    body.clear();
    let read = reader.take(length).read_to_end(body)?;
    Ok(read as u64 == length)
}

/// Streams the records of the MCAP file `input` (of `file_len` bytes, when known) to `visit`,
/// in file order: the data section's records and those inside its chunks, up to the data end
/// record. Returns `None` for a file read to its footer, or where and why reading stopped.
///
/// # Errors
/// The input does not start with the MCAP magic, or reading it failed.
pub(crate) fn read_records<R: Read>(
    input: R,
    file_len: Option<u64>,
    mut visit: impl FnMut(Record<'_>),
) -> Result<Option<Stopped>, ReadError> {
    let mut source = Counted {
        inner: input,
        position: 0,
    };
    let mut magic = [0u8; 8];
    if fill(&mut source, &mut magic)? < magic.len() || magic != *mcap::MAGIC {
        return Err(ReadError::NotMcap);
    }
    let mut body = Vec::new();
    let mut inner = Vec::new();
    loop {
        let offset = source.position;
        let stop = |why: String| Ok(Some(Stopped { offset, why }));
        let mut head = [0u8; 9];
        match fill(&mut source, &mut head)? {
            0 => return stop("the file ends without a footer (cut short?)".into()),
            9 => {}
            n => {
                return stop(format!(
                    "the file ends {n} bytes into a record's opcode and length"
                ));
            }
        }
        let [opcode, length @ ..] = head;
        let length = u64::from_le_bytes(length);
        let left = file_len.map(|len| len.saturating_sub(source.position));
        let cap = if opcode == op::CHUNK {
            MAX_CHUNK_BYTES.saturating_add(1024)
        } else {
            MAX_RECORD_BYTES
        };
        // An unfinished chunk (a killed run's) declares a placeholder length: it is read up to
        // the end of the file or the cap, whichever comes first.
        let unfinished = opcode == op::CHUNK && length == u64::MAX;
        if length > cap && !unfinished {
            return stop(format!(
                "a record (opcode {opcode:#04x}) declares {length} bytes, more than the {cap} this reader accepts"
            ));
        }
        if opcode == op::CHUNK {
            match read_chunk(&mut source, length.min(cap), &mut inner, &mut visit)? {
                Ok(()) => continue,
                Err(why) => return stop(why),
            }
        }
        if let Some(left) = left
            && length > left
        {
            return stop(format!(
                "a record (opcode {opcode:#04x}) declares {length} bytes, but only {left} are left in the file (cut short?)"
            ));
        }
        if !read_body(&mut source, length, &mut body)? {
            return stop(format!(
                "the file ends inside a record (opcode {opcode:#04x}) of {length} bytes (cut short?)"
            ));
        }
        match opcode {
            op::FOOTER | op::DATA_END => return Ok(None),
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA => {
                if let Err(why) = parse(opcode, &body, &mut visit) {
                    return stop(why);
                }
            }
            _ => {}
        }
    }
}

/// Parses a record body and hands it to `visit`; why it is damaged otherwise.
fn parse(opcode: u8, body: &[u8], visit: &mut impl FnMut(Record<'_>)) -> Result<(), String> {
    let record = match opcode {
        op::SCHEMA => parse_schema(body),
        op::CHANNEL => parse_channel(body),
        op::MESSAGE => parse_message(body),
        op::METADATA => parse_metadata(body),
        _ => return Ok(()),
    };
    match record {
        Some(record) => {
            visit(record);
            Ok(())
        }
        None => Err(format!(
            "a record (opcode {opcode:#04x}) of {} bytes does not parse",
            body.len()
        )),
    }
}

/// Reads a chunk record of `length` bytes from `source` and streams the records inside it to
/// `visit`. `Ok(Err(why))` for a damaged chunk (the records before the damage were visited).
fn read_chunk<R: Read>(
    source: &mut Counted<R>,
    length: u64,
    inner: &mut Vec<u8>,
    visit: &mut impl FnMut(Record<'_>),
) -> io::Result<Result<(), String>> {
    let mut record = source.take(length);
    // message_start_time, message_end_time, uncompressed_size, uncompressed_crc.
    let mut fixed = [0u8; 28];
    if fill(&mut record, &mut fixed)? < fixed.len() {
        return Ok(Err(
            "the file ends inside a chunk's header (cut short?)".into()
        ));
    }
    let mut fields = Fields(&fixed);
    let (_, _, Some(uncompressed), Some(_crc)) =
        (fields.u64(), fields.u64(), fields.u64(), fields.u32())
    else {
        return Ok(Err("a chunk's header does not parse".into()));
    };
    let mut name_len = [0u8; 4];
    if fill(&mut record, &mut name_len)? < name_len.len() {
        return Ok(Err(
            "the file ends inside a chunk's header (cut short?)".into()
        ));
    }
    let name_len = u32::from_le_bytes(name_len);
    if name_len > 64 {
        return Ok(Err(format!(
            "a chunk names a compression of {name_len} bytes (at most 64)"
        )));
    }
    let mut name = vec![0u8; name_len as usize];
    let mut size = [0u8; 8];
    if fill(&mut record, &mut name)? < name.len() || fill(&mut record, &mut size)? < size.len() {
        return Ok(Err(
            "the file ends inside a chunk's header (cut short?)".into()
        ));
    }
    let header_len = 28 + 4 + u64::from(name_len) + 8;
    // An unfinished chunk (a killed run's) has placeholder sizes: read what there is.
    let unfinished = uncompressed == u64::MAX;
    let mut compressed = u64::from_le_bytes(size);
    if unfinished {
        compressed = compressed.min(length.saturating_sub(header_len));
    }
    if compressed > length.saturating_sub(header_len) {
        return Ok(Err(format!(
            "a chunk declares {compressed} compressed bytes in a record of {length}"
        )));
    }
    if !unfinished && uncompressed > MAX_CHUNK_BYTES {
        return Ok(Err(format!(
            "a chunk declares {uncompressed} bytes uncompressed, more than the {MAX_CHUNK_BYTES} this reader accepts"
        )));
    }
    let limit = if unfinished {
        MAX_CHUNK_BYTES
    } else {
        uncompressed
    };
    let data = (&mut record).take(compressed);
    let result = match name.as_slice() {
        b"" => read_inner(data.take(limit), inner, visit),
        b"zstd" => match zstd::stream::read::Decoder::new(data) {
            Ok(mut decoder) => match decoder.window_log_max(ZSTD_WINDOW_LOG_MAX) {
                Ok(()) => read_inner(decoder.take(limit), inner, visit),
                Err(e) => Err(format!("a zstd chunk's decoder: {e}")),
            },
            Err(e) => Err(format!("a zstd chunk's decoder: {e}")),
        },
        b"lz4" => match lz4::Decoder::new(data) {
            Ok(decoder) => read_inner(decoder.take(limit), inner, visit),
            Err(e) => Err(format!("an lz4 chunk does not decode: {e}")),
        },
        other => Err(format!(
            "a chunk uses the unknown compression {:?}",
            String::from_utf8_lossy(other)
        )),
    };
    // Skip what is left of the record (the rest of the compressed data; the specification
    // allows a chunk record longer than its fields).
    io::copy(&mut record, &mut io::sink())?;
    Ok(result)
}

/// Streams the records of a chunk's decompressed data to `visit`.
fn read_inner(
    data: impl Read,
    body: &mut Vec<u8>,
    visit: &mut impl FnMut(Record<'_>),
) -> Result<(), String> {
    let mut data = BufReader::with_capacity(64 << 10, data);
    let mut at = 0_u64;
    loop {
        let mut head = [0u8; 9];
        match fill(&mut data, &mut head) {
            Ok(0) => return Ok(()),
            Ok(9) => {}
            Ok(_) => {
                return Err(format!(
                    "a chunk's data ends {at} bytes in, inside a record's header"
                ));
            }
            Err(e) => return Err(format!("a chunk's data does not decode {at} bytes in: {e}")),
        }
        let [opcode, length @ ..] = head;
        let length = u64::from_le_bytes(length);
        if length > MAX_RECORD_BYTES {
            return Err(format!(
                "a record {at} bytes into a chunk declares {length} bytes, more than the {MAX_RECORD_BYTES} this reader accepts"
            ));
        }
        match read_body(&mut data, length, body) {
            Ok(true) => {}
            Ok(false) => {
                return Err(format!(
                    "a chunk's data ends inside a record of {length} bytes, {at} bytes in"
                ));
            }
            Err(e) => return Err(format!("a chunk's data does not decode {at} bytes in: {e}")),
        }
        parse(opcode, body, visit).map_err(|why| format!("{why}, {at} bytes into a chunk"))?;
        at = at.saturating_add(9 + length);
    }
}

/// Fields of a record body, read front to back, every read bounds-checked.
pub(crate) struct Fields<'a>(pub(crate) &'a [u8]);

impl<'a> Fields<'a> {
    pub(crate) fn bytes(&mut self, len: usize) -> Option<&'a [u8]> {
        let (head, rest) = self.0.split_at_checked(len)?;
        self.0 = rest;
        Some(head)
    }

    pub(crate) fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.bytes(N)?.try_into().ok()
    }

    pub(crate) fn u16(&mut self) -> Option<u16> {
        self.array().map(u16::from_le_bytes)
    }

    pub(crate) fn u32(&mut self) -> Option<u32> {
        self.array().map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self) -> Option<u64> {
        self.array().map(u64::from_le_bytes)
    }

    /// A byte string prefixed by its length as a u32 (`prefix_u64` false) or u64.
    pub(crate) fn prefixed(&mut self, prefix_u64: bool) -> Option<&'a [u8]> {
        let len = if prefix_u64 {
            self.u64()?
        } else {
            u64::from(self.u32()?)
        };
        self.bytes(usize::try_from(len).ok()?)
    }

    pub(crate) fn str(&mut self) -> Option<&'a str> {
        std::str::from_utf8(self.prefixed(false)?).ok()
    }

    pub(crate) fn string(&mut self) -> Option<String> {
        self.str().map(ToOwned::to_owned)
    }

    /// A map of strings prefixed by its length in bytes (u32); duplicate keys are damage.
    pub(crate) fn string_map(&mut self) -> Option<BTreeMap<String, String>> {
        let mut entries = Fields(self.prefixed(false)?);
        let mut map = BTreeMap::new();
        while !entries.0.is_empty() {
            let key = entries.string()?;
            let value = entries.string()?;
            if map.insert(key, value).is_some() {
                return None;
            }
        }
        Some(map)
    }
}

fn parse_schema(body: &[u8]) -> Option<Record<'_>> {
    let mut fields = Fields(body);
    let id = fields.u16()?;
    let name = fields.str()?;
    let _encoding = fields.str()?;
    Some(Record::Schema {
        id,
        name,
        data: fields.prefixed(false)?,
    })
}

fn parse_channel(body: &[u8]) -> Option<Record<'_>> {
    let mut fields = Fields(body);
    let id = fields.u16()?;
    let schema_id = fields.u16()?;
    let topic = fields.str()?;
    let _encoding = fields.str()?;
    let _metadata = fields.string_map()?;
    Some(Record::Channel {
        id,
        schema_id,
        topic,
    })
}

fn parse_message(body: &[u8]) -> Option<Record<'_>> {
    let mut fields = Fields(body);
    let channel_id = fields.u16()?;
    let _sequence = fields.u32()?;
    let log_time = fields.u64()?;
    let _publish_time = fields.u64()?;
    Some(Record::Message {
        channel_id,
        log_time,
        data: fields.0,
    })
}

fn parse_metadata(body: &[u8]) -> Option<Record<'_>> {
    let mut fields = Fields(body);
    Some(Record::Metadata {
        name: fields.str()?,
        entries: fields.string_map()?,
    })
}
