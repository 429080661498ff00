//! Optional authentication of a link that leaves the machine, after MAVLink 2's message
//! signing: both sides hold a shared 128-bit key; every frame then carries, after its CRC, a
//! 64-bit timestamp and a 64-bit tag, the keyed SipHash-2-4 of everything before the tag.
//!
//! A signed frame has [`SIGNED`] set in its kind byte. A side with a key accepts only frames
//! signed with it whose timestamp is later than every timestamp it accepted before from its
//! peer (so a recorded frame cannot be played back), and signs every frame it sends with a
//! timestamp later than the last it sent. SipHash-2-4 is a pseudorandom function built for
//! short inputs: about a hundred 32-bit operations per 8 bytes, so a frame costs the M4F a few
//! thousand instructions (`BENCHMARKS.md`), where SHA-256 would cost tens of thousands. It is
//! written here as a loop over one round (a few hundred bytes of flash, where an unrolled one
//! takes 1.3 KB) and checked against the `siphasher` crate and the paper's vectors.

use core::fmt;

/// The kind byte's flag of a signed frame.
pub const SIGNED: u8 = 0x80;
/// Bytes a signature adds after the CRC: the timestamp (`u64`) and the tag (`u64`), both
/// little-endian.
pub const SIGNATURE_LEN: usize = 16;
/// Bytes of a key.
pub const KEY_LEN: usize = 16;

/// A link's shared secret. Its `Debug` form does not show the key.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct LinkKey([u8; KEY_LEN]);

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LinkKey(..)")
    }
}

impl LinkKey {
    /// The key of these bytes.
    #[must_use]
    pub const fn new(bytes: [u8; KEY_LEN]) -> Self {
        Self(bytes)
    }

    /// The key written as 32 hexadecimal digits (either case), with surrounding ASCII
    /// whitespace (a key file's final newline) ignored; `None` for anything else.
    #[must_use]
    pub fn from_hex(text: &[u8]) -> Option<Self> {
        let text = text.trim_ascii();
        if text.len() != 2 * KEY_LEN {
            return None;
        }
        let mut bytes = [0_u8; KEY_LEN];
        for (byte, pair) in bytes.iter_mut().zip(text.chunks_exact(2)) {
            let (&high, &low) = (pair.first()?, pair.get(1)?);
            *byte = (digit(high)? << 4) | digit(low)?;
        }
        Some(Self(bytes))
    }

    /// The tag of `bytes`: keyed SipHash-2-4 (Aumasson and Bernstein, 2012).
    #[must_use]
    pub fn tag(&self, bytes: &[u8]) -> u64 {
        let word = |b: &[u8]| {
            let mut w = [0_u8; 8];
            for (to, from) in w.iter_mut().zip(b) {
                *to = *from;
            }
            u64::from_le_bytes(w)
        };
        let (k0, k1) = (word(&self.0), word(self.0.get(8..).unwrap_or_default()));
        let mut v = [
            k0 ^ 0x736f_6d65_7073_6575,
            k1 ^ 0x646f_7261_6e64_6f6d,
            k0 ^ 0x6c79_6765_6e65_7261,
            k1 ^ 0x7465_6462_7974_6573,
        ];
        let mut chunks = bytes.chunks_exact(8);
        for chunk in &mut chunks {
            compress(&mut v, word(chunk));
        }
        // The last word: the remaining bytes, and the length's low byte on top.
        let last = word(chunks.remainder()) | ((bytes.len() as u64) << 56);
        compress(&mut v, last);
        v[2] ^= 0xff;
        for _ in 0..4 {
            round(&mut v);
        }
        v[0] ^ v[1] ^ v[2] ^ v[3]
    }
}

/// Two rounds over the message word `m` (the "2" of SipHash-2-4).
fn compress(v: &mut [u64; 4], m: u64) {
    v[3] ^= m;
    round(v);
    round(v);
    v[0] ^= m;
}

/// One SipRound.
#[inline(never)]
fn round(v: &mut [u64; 4]) {
    let [v0, v1, v2, v3] = v;
    *v0 = v0.wrapping_add(*v1);
    *v1 = v1.rotate_left(13) ^ *v0;
    *v0 = v0.rotate_left(32);
    *v2 = v2.wrapping_add(*v3);
    *v3 = v3.rotate_left(16) ^ *v2;
    *v0 = v0.wrapping_add(*v3);
    *v3 = v3.rotate_left(21) ^ *v0;
    *v2 = v2.wrapping_add(*v1);
    *v1 = v1.rotate_left(17) ^ *v2;
    *v2 = v2.rotate_left(32);
}

/// Signs a signed frame's raw bytes (`raw`, written by [`crate::Frame::write_signed`]) again at
/// `timestamp`: a retransmission. `None` if `raw` is shorter than a signature.
pub(crate) fn restamp(raw: &mut [u8], key: &LinkKey, timestamp: u64) -> Option<()> {
    let tag_at = raw.len().checked_sub(8)?;
    let stamp_at = tag_at.checked_sub(8)?;
    raw.get_mut(stamp_at..tag_at)?
        .copy_from_slice(&timestamp.to_le_bytes());
    let tag = key.tag(raw.get(..tag_at)?);
    raw.get_mut(tag_at..)?.copy_from_slice(&tag.to_le_bytes());
    Some(())
}

const fn digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// What a received frame says of its signature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signature {
    /// No signature.
    Unsigned,
    /// Signed, and the tag checks with this side's key; the frame's timestamp.
    Verified(u64),
    /// Signed, and this side has no key to check it with.
    Unchecked,
}

/// A side's signing state: the key, the last timestamp it accepted from its peer and the last
/// it sent.
#[derive(Clone, Copy, Debug)]
pub struct Signer {
    key: LinkKey,
    accepted: u64,
    sent: u64,
}

impl Signer {
    /// Signing with `key`, having accepted and sent nothing.
    #[must_use]
    pub const fn new(key: LinkKey) -> Self {
        Self {
            key,
            accepted: 0,
            sent: 0,
        }
    }

    /// The key.
    #[must_use]
    pub const fn key(&self) -> &LinkKey {
        &self.key
    }

    /// Accepts no timestamp at or before `floor` from now on (a process with a clock sets it
    /// a little before its start, so that frames recorded before it are refused).
    pub fn refuse_until(&mut self, floor: u64) {
        self.accepted = self.accepted.max(floor);
    }

    /// Whether a verified frame of `timestamp` is new: later than every one accepted before.
    /// A new one becomes the last accepted.
    ///
    /// # Errors
    /// [`crate::DecodeError::Replayed`] for a timestamp at or before the last accepted.
    pub fn accept(&mut self, timestamp: u64) -> Result<(), crate::DecodeError> {
        if timestamp <= self.accepted {
            return Err(crate::DecodeError::Replayed {
                timestamp,
                last: self.accepted,
            });
        }
        self.accepted = timestamp;
        Ok(())
    }

    /// The timestamp of the next frame sent: `now` (this side's clock, 0 without one), but
    /// always later than the last one sent and not before the peer's last.
    pub fn next_timestamp(&mut self, now: u64) -> u64 {
        let next = now.max(self.accepted).max(self.sent.saturating_add(1));
        self.sent = next;
        next
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::format;

    use super::*;

    #[test]
    fn the_tag_is_siphash_2_4_of_the_reference_vectors() {
        // Appendix A of Aumasson and Bernstein, "SipHash: a fast short-input PRF" (2012): key
        // 00 01 .. 0f, message 00 01 .. 0e, tag a129ca6149be45e5.
        let mut key = [0_u8; 16];
        for (i, b) in key.iter_mut().enumerate() {
            *b = i as u8;
        }
        let message: [u8; 15] = core::array::from_fn(|i| i as u8);
        let tag = LinkKey::new(key).tag(&message);
        assert_eq!(tag, 0xa129_ca61_49be_45e5);
        // The empty message of the same key (the first of the 64 vectors).
        assert_eq!(LinkKey::new(key).tag(&[]), 0x726f_db47_dd0e_0e31);
    }

    #[test]
    fn the_tag_is_the_siphasher_crates_on_every_length_and_key() {
        use core::hash::Hasher as _;
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for len in 0..=400 {
            let key: [u8; 16] = core::array::from_fn(|_| next() as u8);
            let message: std::vec::Vec<u8> = (0..len).map(|_| next() as u8).collect();
            let mut reference = siphasher::sip::SipHasher24::new_with_key(&key);
            reference.write(&message);
            assert_eq!(
                LinkKey::new(key).tag(&message),
                reference.finish(),
                "length {len}"
            );
        }
    }

    #[test]
    fn a_key_is_read_from_32_hex_digits_and_nothing_else() {
        let key = LinkKey::from_hex(b"000102030405060708090a0B0c0D0e0F\n").unwrap();
        assert_eq!(key, LinkKey::new(core::array::from_fn(|i| i as u8)));
        for bad in [
            &b""[..],
            b"000102030405060708090a0b0c0d0e0",
            b"000102030405060708090a0b0c0d0e0f0",
            b"000102030405060708090a0b0c0d0e0g",
            b"0001020304050607 08090a0b0c0d0e0f",
            b"+0102030405060708090a0b0c0d0e0f",
        ] {
            assert_eq!(LinkKey::from_hex(bad), None, "{bad:?}");
        }
        assert_eq!(format!("{key:?}"), "LinkKey(..)");
    }

    #[test]
    fn timestamps_only_go_forward() {
        let mut signer = Signer::new(LinkKey::new([7; 16]));
        assert_eq!(signer.next_timestamp(0), 1);
        assert_eq!(signer.next_timestamp(0), 2);
        assert_eq!(signer.next_timestamp(100), 100);
        assert_eq!(signer.next_timestamp(50), 101);
        signer.accept(500).unwrap();
        assert!(signer.accept(500).is_err());
        assert!(signer.accept(499).is_err());
        assert_eq!(signer.next_timestamp(0), 500);
        signer.refuse_until(1000);
        assert!(signer.accept(1000).is_err());
        signer.accept(1001).unwrap();
    }
}
