//! Why a frame was rejected, why one could not be written.

use core::fmt;

/// Why received bytes are not a valid frame. Every byte sequence decodes to a frame or to one
/// of these; nothing panics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// An empty frame (two delimiters in a row): line noise or a resynchronisation.
    Empty,
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// More bytes before the delimiter than the largest frame has (the rest was skipped).
    Overlong,
    /// Fewer bytes than the frame's header, its kind's layout or its CRC need.
    Truncated {
        /// Bytes received (after COBS decoding).
        length: usize,
        /// Bytes the frame needs.
        expected: usize,
    },
    /// More bytes than the frame's kind has.
    TrailingBytes {
        /// Bytes received (after COBS decoding).
        length: usize,
        /// Bytes the frame has.
        expected: usize,
    },
    /// The CRC-32 over the frame does not match: the frame was corrupted.
    Crc {
        /// The CRC in the frame.
        received: u32,
        /// The CRC of the bytes received.
        computed: u32,
    },
    /// The first byte is not [`crate::MAGIC`]: not a dfmav frame.
    Magic(u8),
    /// Another protocol version than this crate's [`crate::VERSION`] (with a valid CRC).
    Version {
        /// The frame's version byte.
        version: u8,
        /// The frame's kind byte (a refused `Hello` is answered in this side's version).
        kind: u8,
    },
    /// An unknown frame kind byte.
    Kind(u8),
    /// An unknown precision byte, or not the precision this side runs.
    Precision(u8),
    /// A field holds a value outside its range (a mode, a fault index, a flag bit).
    Field(&'static str),
    /// A signed frame where this side has no key to check it.
    Signed,
    /// An unsigned frame where this side accepts only frames signed with its key.
    Unsigned,
    /// The tag does not check with this side's key: another key, or the frame was altered.
    Signature,
    /// A signed frame whose timestamp is not after the last one accepted from this peer: a
    /// recorded frame played back.
    Replayed {
        /// The frame's timestamp.
        timestamp: u64,
        /// The last timestamp accepted.
        last: u64,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => f.write_str("empty frame"),
            Self::Cobs => f.write_str("invalid COBS byte stuffing"),
            Self::Overlong => f.write_str("frame longer than the largest frame"),
            Self::Truncated { length, expected } => {
                write!(f, "truncated frame: {length} bytes, {expected} expected")
            }
            Self::TrailingBytes { length, expected } => {
                write!(f, "frame too long: {length} bytes, {expected} expected")
            }
            Self::Crc { received, computed } => write!(
                f,
                "CRC mismatch: frame says {received:#010x}, bytes give {computed:#010x}"
            ),
            Self::Magic(byte) => write!(f, "not a dfmav frame (first byte {byte:#04x})"),
            Self::Version { version, .. } => write!(
                f,
                "protocol version {version}, this side speaks version {}",
                crate::VERSION
            ),
            Self::Kind(kind) => write!(f, "unknown frame kind {kind}"),
            Self::Precision(byte) => write!(f, "unexpected precision byte {byte}"),
            Self::Field(name) => write!(f, "field `{name}` out of range"),
            Self::Signed => f.write_str("a signed frame, and this side has no link key"),
            Self::Unsigned => f.write_str("an unsigned frame, and this side requires signed ones"),
            Self::Signature => f.write_str("the signature does not match this side's link key"),
            Self::Replayed { timestamp, last } => write!(
                f,
                "replayed frame: timestamp {timestamp}, not after the last accepted {last}"
            ),
        }
    }
}

/// Why a frame could not be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is shorter than the encoded frame ([`crate::MAX_WIRE_LEN`] always
    /// suffices).
    BufferTooSmall,
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BufferTooSmall => f.write_str("output buffer too small for the frame"),
        }
    }
}
