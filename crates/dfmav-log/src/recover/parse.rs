//! The bodies of the records recovery keeps, parsed with the `mcap` crate's record types.

#[allow(clippy::wildcard_imports)]
use super::*;

pub(super) fn parse_header(body: &[u8]) -> Option<records::Header> {
    let mut fields = Fields(body);
    Some(records::Header {
        profile: fields.string()?,
        library: fields.string()?,
    })
}

pub(super) fn parse_schema(body: &[u8]) -> Option<(SchemaHeader, &[u8])> {
    let mut fields = Fields(body);
    let header = SchemaHeader {
        id: fields.u16()?,
        name: fields.string()?,
        encoding: fields.string()?,
    };
    Some((header, fields.prefixed(false)?))
}

pub(super) fn parse_channel(body: &[u8]) -> Option<records::Channel> {
    let mut fields = Fields(body);
    Some(records::Channel {
        id: fields.u16()?,
        schema_id: fields.u16()?,
        topic: fields.string()?,
        message_encoding: fields.string()?,
        metadata: fields.string_map()?,
    })
}

pub(super) fn parse_message(body: &[u8]) -> Option<(MessageHeader, &[u8])> {
    let mut fields = Fields(body);
    let header = MessageHeader {
        channel_id: fields.u16()?,
        sequence: fields.u32()?,
        log_time: fields.u64()?,
        publish_time: fields.u64()?,
    };
    Some((header, fields.0))
}

pub(super) fn parse_metadata(body: &[u8]) -> Option<Metadata> {
    let mut fields = Fields(body);
    Some(Metadata {
        name: fields.string()?,
        metadata: fields.string_map()?,
    })
}

/// An attachment, its data, and whether its CRC (over everything before the CRC) matches or is
/// absent (zero).
pub(super) fn parse_attachment(body: &[u8]) -> Option<(AttachmentHeader, &[u8], bool)> {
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
pub(super) fn parse_chunk_header(body: &[u8]) -> Option<(ChunkHeader, &[u8])> {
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
