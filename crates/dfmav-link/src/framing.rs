//! COBS byte-stream framing: a frame on the wire is its COBS-stuffed bytes and a `0x00`
//! delimiter, so a reader that starts mid-stream, or loses bytes, resynchronises at the next
//! delimiter.

use crate::WireReal;
use crate::error::{DecodeError, EncodeError};
use crate::frame::{Frame, MAX_FRAME_LEN, MAX_WIRE_LEN};

/// `frame` as it goes on the wire (COBS, then the `0x00` delimiter) into `out`; returns the
/// length. [`MAX_WIRE_LEN`] bytes always suffice.
///
/// # Errors
/// [`EncodeError::BufferTooSmall`] if `out` is shorter than the encoded frame.
pub fn encode<T: WireReal>(frame: &Frame<T>, out: &mut [u8]) -> Result<usize, EncodeError> {
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = frame
        .write_raw(&mut raw)
        .ok_or(EncodeError::BufferTooSmall)?;
    let raw = raw.get(..len).ok_or(EncodeError::BufferTooSmall)?;
    let stuffed = cobs::try_encode(raw, out).map_err(|_| EncodeError::BufferTooSmall)?;
    *out.get_mut(stuffed).ok_or(EncodeError::BufferTooSmall)? = 0;
    Ok(stuffed + 1)
}

/// Decodes one frame from its wire bytes (COBS, with or without the delimiter).
///
/// # Errors
/// Why the bytes are not a frame.
pub fn decode<T: WireReal>(wire: &[u8]) -> Result<Frame<T>, DecodeError> {
    let wire = match wire.split_last() {
        Some((0, rest)) => rest,
        _ => wire,
    };
    if wire.is_empty() {
        return Err(DecodeError::Empty);
    }
    if wire.len() > MAX_WIRE_LEN {
        return Err(DecodeError::Overlong);
    }
    let mut raw = [0_u8; MAX_WIRE_LEN];
    let report = cobs::decode(wire, &mut raw).map_err(|_| DecodeError::Cobs)?;
    if report.parsed_size() != wire.len() {
        // A delimiter inside the bytes: two frames, or a frame and noise.
        return Err(DecodeError::Cobs);
    }
    Frame::decode(raw.get(..report.frame_size()).ok_or(DecodeError::Cobs)?)
}

/// Collects bytes from a stream up to each delimiter. Fixed capacity, no allocation.
#[derive(Clone, Debug)]
pub struct FrameReader {
    buffer: [u8; MAX_WIRE_LEN],
    len: usize,
    overlong: bool,
}

impl Default for FrameReader {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameReader {
    /// An empty reader.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            buffer: [0; MAX_WIRE_LEN],
            len: 0,
            overlong: false,
        }
    }

    /// Takes one byte. At a delimiter, returns the frame decoded from the bytes since the
    /// previous one (or why they are not a frame); `None` otherwise.
    pub fn push<T: WireReal>(&mut self, byte: u8) -> Option<Result<Frame<T>, DecodeError>> {
        if byte != 0 {
            match self.buffer.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overlong = true,
            }
            return None;
        }
        let result = if self.overlong {
            Err(DecodeError::Overlong)
        } else {
            decode(self.buffer.get(..self.len).unwrap_or_default())
        };
        self.clear();
        Some(result)
    }

    /// Forgets the bytes of the frame under way (after a timeout, say).
    pub fn clear(&mut self) {
        self.len = 0;
        self.overlong = false;
    }

    /// Bytes of the frame under way.
    #[must_use]
    pub const fn pending(&self) -> usize {
        self.len
    }
}
