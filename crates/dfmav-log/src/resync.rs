//! Finding one's way in a damaged MCAP file: the schema and channel definitions of its summary
//! section (when its footer survived), and the next plausible record after damage, so that
//! `dfmav log recover` resynchronises instead of stopping at the first bad byte.

use std::io::{self, Read, Seek, SeekFrom};

use mcap::records::op;

use crate::mcap_read::{Fields, MAX_CHUNK_BYTES, MAX_RECORD_BYTES, fill};

/// Bytes of the footer record (opcode, length, summary start, summary offset start, CRC) and
/// the closing magic.
const FOOTER_AND_MAGIC: u64 = 9 + 20 + 8;

/// Bytes read at a time while looking for the next record.
const WINDOW: usize = 64 << 10;

/// The schema and channel records of the file's summary section, as `(opcode, body)`, when the
/// file ends with an intact footer and magic; empty otherwise. Read within `len` (the file's
/// size) and the record cap; the reader is left at an unspecified position.
///
/// # Errors
/// Reading or seeking failed.
pub(crate) fn summary_definitions<R: Read + Seek>(
    input: &mut R,
    len: u64,
) -> io::Result<Vec<(u8, Vec<u8>)>> {
    let mut out = Vec::new();
    let Some(footer_at) = len.checked_sub(FOOTER_AND_MAGIC) else {
        return Ok(out);
    };
    input.seek(SeekFrom::Start(footer_at))?;
    let mut tail = [0_u8; FOOTER_AND_MAGIC as usize];
    if fill(input, &mut tail)? < tail.len() {
        return Ok(out);
    }
    let (record, magic) = tail.split_at(9 + 20);
    let mut fields = Fields(record);
    let (Some([opcode]), Some(length), Some(summary_start)) =
        (fields.array::<1>(), fields.u64(), fields.u64())
    else {
        return Ok(out);
    };
    if opcode != op::FOOTER || length != 20 || magic != mcap::MAGIC || summary_start == 0 {
        return Ok(out);
    }
    if summary_start < 8 || summary_start >= footer_at {
        return Ok(out);
    }
    input.seek(SeekFrom::Start(summary_start))?;
    let mut at = summary_start;
    let mut body = Vec::new();
    while at + 9 <= footer_at {
        let mut head = [0_u8; 9];
        if fill(input, &mut head)? < head.len() {
            break;
        }
        let [opcode, length @ ..] = head;
        let length = u64::from_le_bytes(length);
        if length > MAX_RECORD_BYTES || at + 9 + length > footer_at {
            break;
        }
        body.clear();
        if (&mut *input).take(length).read_to_end(&mut body)? as u64 != length {
            break;
        }
        if matches!(opcode, op::SCHEMA | op::CHANNEL) {
            out.push((opcode, body.clone()));
        }
        at += 9 + length;
    }
    Ok(out)
}

/// The offset of the first plausible record at or after `from` in a file of `len` bytes: a
/// chunk whose header parses (a known compression, sizes that fit the record and the caps), a
/// metadata record that parses, the data end record or the footer. `None` when there is none.
/// The reader is left at an unspecified position.
///
/// # Errors
/// Reading or seeking failed.
pub(crate) fn next_record<R: Read + Seek>(
    input: &mut R,
    from: u64,
    len: u64,
) -> io::Result<Option<u64>> {
    let mut window = vec![0_u8; WINDOW];
    let mut start = from;
    while start + 9 <= len {
        input.seek(SeekFrom::Start(start))?;
        let got = fill(input, &mut window)?;
        if got < 9 {
            return Ok(None);
        }
        // Candidates whose opcode and length fit; each is then read in full to be checked.
        let mut candidates = Vec::new();
        for i in 0..=got - 9 {
            let Some(&opcode) = window.get(i) else { break };
            let Some(length) = window
                .get(i + 1..i + 9)
                .and_then(|b| <[u8; 8]>::try_from(b).ok())
                .map(u64::from_le_bytes)
            else {
                break;
            };
            let at = start + i as u64;
            let fits = at + 9 + length <= len;
            let plausible = match opcode {
                op::CHUNK => fits && (40..=MAX_CHUNK_BYTES + 1024).contains(&length),
                op::METADATA => fits && (8..=MAX_RECORD_BYTES).contains(&length),
                op::DATA_END => length == 4 && fits,
                op::FOOTER => length == 20 && fits,
                _ => false,
            };
            if plausible {
                candidates.push((at, opcode, length));
            }
        }
        for (at, opcode, length) in candidates {
            if verified(input, at, opcode, length)? {
                return Ok(Some(at));
            }
        }
        // The next window overlaps this one by a record head.
        start += (got - 8) as u64;
    }
    Ok(None)
}

/// Whether the record at `at` is what its opcode and length claim.
fn verified<R: Read + Seek>(input: &mut R, at: u64, opcode: u8, length: u64) -> io::Result<bool> {
    input.seek(SeekFrom::Start(at + 9))?;
    match opcode {
        op::CHUNK => {
            // The fixed fields, the compression's length and name, the compressed size.
            let mut head = [0_u8; 28 + 4 + 4 + 8];
            let got = fill(input, &mut head)?;
            let mut fields = Fields(head.get(..got).unwrap_or_default());
            let (Some(_), Some(_), Some(uncompressed), Some(_), Some(name_len)) = (
                fields.u64(),
                fields.u64(),
                fields.u64(),
                fields.u32(),
                fields.u32(),
            ) else {
                return Ok(false);
            };
            let (name, header_len): (&[u8], u64) = match name_len {
                0 => (b"", 28 + 4 + 8),
                3 => (fields.bytes(3).unwrap_or_default(), 28 + 4 + 3 + 8),
                4 => (fields.bytes(4).unwrap_or_default(), 28 + 4 + 4 + 8),
                _ => return Ok(false),
            };
            if !matches!(name, b"" | b"lz4" | b"zstd") {
                return Ok(false);
            }
            // After the name: its compressed size (for a 4-byte name it is past `head`).
            input.seek(SeekFrom::Start(at + 9 + header_len - 8))?;
            let mut size = [0_u8; 8];
            if fill(input, &mut size)? < 8 {
                return Ok(false);
            }
            let compressed = u64::from_le_bytes(size);
            Ok(uncompressed <= MAX_CHUNK_BYTES && compressed <= length.saturating_sub(header_len))
        }
        op::METADATA => {
            let mut body = Vec::new();
            if input.take(length).read_to_end(&mut body)? as u64 != length {
                return Ok(false);
            }
            let mut fields = Fields(&body);
            Ok(fields.str().is_some() && fields.string_map().is_some() && fields.0.is_empty())
        }
        op::DATA_END | op::FOOTER => Ok(true),
        _ => Ok(false),
    }
}
