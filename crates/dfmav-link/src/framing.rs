//! COBS byte-stream framing: a frame on the wire is its COBS-stuffed bytes and a `0x00`
//! delimiter, so a reader that starts mid-stream, or loses bytes, resynchronises at the next
//! delimiter.

use crate::WireReal;
use crate::error::{DecodeError, EncodeError};
use crate::frame::{Frame, MAX_FRAME_LEN, MAX_WIRE_LEN, Reading, Received};
use crate::sign::LinkKey;

/// `frame` as it goes on the wire (COBS, then the `0x00` delimiter) into `out`; returns the
/// length. [`MAX_WIRE_LEN`] bytes always suffice.
///
/// # Errors
/// [`EncodeError::BufferTooSmall`] if `out` is shorter than the encoded frame.
pub fn encode<T: WireReal>(frame: &Frame<T>, out: &mut [u8]) -> Result<usize, EncodeError> {
    stuff(frame, None, out)
}

/// [`encode`] or [`encode_signed`] on the flight computer's side: only the frames it answers
/// with ([`Frame::write`]).
pub(crate) fn encode_answer<T: WireReal>(
    frame: &Frame<T>,
    signature: Option<(&LinkKey, u64)>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = frame
        .write_answer(&mut raw, signature)
        .ok_or(EncodeError::BufferTooSmall)?;
    stuff_raw(raw.get(..len).ok_or(EncodeError::BufferTooSmall)?, out)
}

/// `frame` signed with `key` at `timestamp` ([`Frame::write_signed`]) as it goes on the wire
/// into `out`; returns the length. [`MAX_WIRE_LEN`] bytes always suffice.
///
/// # Errors
/// [`EncodeError::BufferTooSmall`] if `out` is shorter than the encoded frame.
pub fn encode_signed<T: WireReal>(
    frame: &Frame<T>,
    key: &LinkKey,
    timestamp: u64,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    stuff(frame, Some((key, timestamp)), out)
}

fn stuff<T: WireReal>(
    frame: &Frame<T>,
    signature: Option<(&LinkKey, u64)>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let mut raw = [0_u8; MAX_FRAME_LEN];
    let len = frame
        .write(&mut raw, signature)
        .ok_or(EncodeError::BufferTooSmall)?;
    stuff_raw(raw.get(..len).ok_or(EncodeError::BufferTooSmall)?, out)
}

/// A frame's raw bytes (before COBS) as they go on the wire into `out`; returns the length.
pub(crate) fn stuff_raw(raw: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    let stuffed = cobs::try_encode(raw, out).map_err(|_| EncodeError::BufferTooSmall)?;
    *out.get_mut(stuffed).ok_or(EncodeError::BufferTooSmall)? = 0;
    Ok(stuffed + 1)
}

/// Decodes one unsigned frame from its wire bytes (COBS, with or without the delimiter).
///
/// # Errors
/// Why the bytes are not an unsigned frame ([`DecodeError::Signed`] for a signed one).
pub fn decode<T: WireReal>(wire: &[u8]) -> Result<Frame<T>, DecodeError> {
    let received = decode_with(wire, None)?;
    match received.signature {
        crate::Signature::Unsigned => Ok(received.frame),
        _ => Err(DecodeError::Signed),
    }
}

/// Decodes one frame from its wire bytes (COBS, with or without the delimiter), checking its
/// signature with `key` ([`Frame::open`]).
///
/// # Errors
/// Why the bytes are not a frame, or a tag that does not check with `key`.
pub fn decode_with<T: WireReal>(
    wire: &[u8],
    key: Option<&LinkKey>,
) -> Result<Received<T>, DecodeError> {
    decode_as(wire, key, Reading::Any)
}

/// [`decode_with`] of the kinds `reading` takes ([`Frame::open_as`]).
fn decode_as<T: WireReal>(
    wire: &[u8],
    key: Option<&LinkKey>,
    reading: Reading,
) -> Result<Received<T>, DecodeError> {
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
    Frame::open_as(
        raw.get(..report.frame_size()).ok_or(DecodeError::Cobs)?,
        key,
        reading,
    )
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

    /// Takes one byte. At a delimiter, returns the unsigned frame decoded from the bytes since
    /// the previous one (or why they are not one); `None` otherwise.
    pub fn push<T: WireReal>(&mut self, byte: u8) -> Option<Result<Frame<T>, DecodeError>> {
        let result = self.push_with(byte, None)?;
        Some(result.and_then(|received| match received.signature {
            crate::Signature::Unsigned => Ok(received.frame),
            _ => Err(DecodeError::Signed),
        }))
    }

    /// Takes one byte. At a delimiter, returns the frame decoded from the bytes since the
    /// previous one with its signature checked with `key` ([`decode_with`]), or why they are
    /// not a frame; `None` otherwise.
    pub fn push_with<T: WireReal>(
        &mut self,
        byte: u8,
        key: Option<&LinkKey>,
    ) -> Option<Result<Received<T>, DecodeError>> {
        self.push_as(byte, key, Reading::Any)
    }

    /// [`FrameReader::push_with`] decoding only what a flight computer receives: any other
    /// kind is [`DecodeError::Kind`].
    pub(crate) fn push_to_computer<T: WireReal>(
        &mut self,
        byte: u8,
        key: Option<&LinkKey>,
    ) -> Option<Result<Received<T>, DecodeError>> {
        self.push_as(byte, key, Reading::ToComputer)
    }

    fn push_as<T: WireReal>(
        &mut self,
        byte: u8,
        key: Option<&LinkKey>,
        reading: Reading,
    ) -> Option<Result<Received<T>, DecodeError>> {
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
            decode_as(
                self.buffer.get(..self.len).unwrap_or_default(),
                key,
                reading,
            )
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
