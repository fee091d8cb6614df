//! MSB-first bit packing.

use crate::error::{Result, decode_error};

/// Writes bits MSB first into bytes.
#[derive(Clone, Debug, Default)]
pub struct BitWriter {
    bytes: Vec<u8>,
    acc: u64,
    nbits: u32,
}

impl BitWriter {
    /// A writer with nothing written.
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes the low `n` bits of `value` (n ≤ 32).
    pub fn put(&mut self, value: u32, n: u32) {
        debug_assert!(n <= 32);
        if n == 0 {
            return;
        }
        self.acc = (self.acc << n) | (value as u64 & ((1u64 << n) - 1));
        self.nbits += n;
        while self.nbits >= 8 {
            self.nbits -= 8;
            self.bytes.push((self.acc >> self.nbits) as u8);
        }
    }

    /// Appends one bit, MSB first within each byte.
    pub fn put_bit(&mut self, bit: bool) {
        self.put(bit as u32, 1);
    }

    /// `n` one-bits (for unary codes of any length).
    pub fn put_ones(&mut self, mut n: u64) {
        while n >= 32 {
            self.put(u32::MAX, 32);
            n -= 32;
        }
        self.put((1u32 << n) - 1, n as u32);
    }

    /// Bits written so far.
    pub fn bit_len(&self) -> u64 {
        self.bytes.len() as u64 * 8 + self.nbits as u64
    }

    /// Pads with zero bits to a byte boundary and returns the bytes.
    pub fn finish(mut self) -> Vec<u8> {
        if self.nbits > 0 {
            self.bytes.push((self.acc << (8 - self.nbits)) as u8);
        }
        self.bytes
    }
}

/// Reads bits MSB first; reading past the end is an error, never a panic or a silent zero.
#[derive(Clone, Debug)]
pub struct BitReader<'a> {
    data: &'a [u8],
    pos: u64,
}

impl<'a> BitReader<'a> {
    /// A reader at the first bit of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        BitReader { data, pos: 0 }
    }

    /// Bits left to read.
    pub fn bits_left(&self) -> u64 {
        self.data.len() as u64 * 8 - self.pos
    }

    /// The next bit; an error past the end.
    pub fn bit(&mut self) -> Result<bool> {
        if self.pos >= self.data.len() as u64 * 8 {
            return decode_error("bits: read past the end of the unit");
        }
        let b = self.data[(self.pos >> 3) as usize] >> (7 - (self.pos & 7)) & 1;
        self.pos += 1;
        Ok(b == 1)
    }

    /// Reads `n` bits (n ≤ 32) as an unsigned value.
    pub fn get(&mut self, n: u32) -> Result<u32> {
        debug_assert!(n <= 32);
        if (n as u64) > self.bits_left() {
            return decode_error("bits: read past the end of the unit");
        }
        let mut v = 0u64;
        for _ in 0..n {
            let b = self.data[(self.pos >> 3) as usize] >> (7 - (self.pos & 7)) & 1;
            v = (v << 1) | b as u64;
            self.pos += 1;
        }
        Ok(v as u32)
    }

    /// Counts one-bits up to the terminating zero (a unary code), at most `max` of them.
    pub fn unary(&mut self, max: u64) -> Result<u64> {
        let mut n = 0;
        while self.bit()? {
            n += 1;
            if n > max {
                return decode_error("bits: unary code longer than any valid value");
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_msb_first() {
        let mut w = BitWriter::new();
        w.put(0b101, 3);
        w.put(0b1_1110_0001, 9);
        assert_eq!(w.bit_len(), 12);
        let bytes = w.finish();
        assert_eq!(bytes, vec![0b1011_1110, 0b0001_0000]);
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.get(3).unwrap(), 0b101);
        assert_eq!(r.get(9).unwrap(), 0b1_1110_0001);
        assert_eq!(r.get(4).unwrap(), 0);
        assert!(r.bit().is_err());
    }
}
