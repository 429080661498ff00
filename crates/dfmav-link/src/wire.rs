//! Little-endian cursors over byte slices that never panic: a write past the end or a read
//! past the end is remembered and reported once, at the end.

use crate::WireReal;

impl crate::canonical::Sink for Writer<'_> {
    fn u8(&mut self, value: u8) {
        Writer::u8(self, value);
    }
    fn i64(&mut self, value: i64) {
        Writer::i64(self, value);
    }
    fn real<T: WireReal>(&mut self, value: T) {
        Writer::real(self, value);
    }
}

/// Writes fields one after another.
pub(crate) struct Writer<'a> {
    out: &'a mut [u8],
    at: usize,
    overflow: bool,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(out: &'a mut [u8]) -> Self {
        Self {
            out,
            at: 0,
            overflow: false,
        }
    }

    pub(crate) fn bytes(&mut self, bytes: &[u8]) {
        // `checked_add`, not `saturating_add`: the slot is then exactly `bytes.len()` long,
        // which lets the compiler drop `copy_from_slice`'s length-mismatch panic (firmware
        // images are checked to contain no panic path).
        match self
            .at
            .checked_add(bytes.len())
            .and_then(|end| Some((end, self.out.get_mut(self.at..end)?)))
        {
            Some((end, slot)) => {
                slot.copy_from_slice(bytes);
                self.at = end;
            }
            None => self.overflow = true,
        }
    }

    pub(crate) fn u8(&mut self, value: u8) {
        self.bytes(&[value]);
    }
    pub(crate) fn u16(&mut self, value: u16) {
        self.bytes(&value.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, value: u32) {
        self.bytes(&value.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, value: u64) {
        self.bytes(&value.to_le_bytes());
    }
    pub(crate) fn i64(&mut self, value: i64) {
        self.bytes(&value.to_le_bytes());
    }
    pub(crate) fn real<T: WireReal>(&mut self, value: T) {
        let mut buffer = [0_u8; 8];
        match (value.write_le(&mut buffer), buffer.get(..T::SIZE)) {
            (Some(()), Some(bytes)) => self.bytes(bytes),
            _ => self.overflow = true,
        }
    }

    /// Bytes written, `None` if anything did not fit.
    pub(crate) fn finish(self) -> Option<usize> {
        (!self.overflow).then_some(self.at)
    }
}

/// Reads fields one after another; reading past the end yields zeros and marks the reader.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    short: bool,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            at: 0,
            short: false,
        }
    }

    fn take<const K: usize>(&mut self) -> [u8; K] {
        let end = self.at.saturating_add(K);
        match self
            .bytes
            .get(self.at..end)
            .and_then(|b| <[u8; K]>::try_from(b).ok())
        {
            Some(array) => {
                self.at = end;
                array
            }
            None => {
                self.short = true;
                [0; K]
            }
        }
    }

    pub(crate) fn u8(&mut self) -> u8 {
        let [b] = self.take::<1>();
        b
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub(crate) fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take())
    }
    pub(crate) fn real<T: WireReal>(&mut self) -> T {
        let end = self.at.saturating_add(T::SIZE);
        match self.bytes.get(self.at..end).and_then(T::read_le) {
            Some(value) => {
                self.at = end;
                value
            }
            None => {
                self.short = true;
                T::ZERO
            }
        }
    }

    /// `true` if every byte was read.
    pub(crate) fn at_end(&self) -> bool {
        self.at == self.bytes.len()
    }

    /// `true` if every read was inside the bytes.
    pub(crate) fn complete(&self) -> bool {
        !self.short
    }
}
