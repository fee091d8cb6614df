//! Byte-level reading with bounds checks, and the `uv` descriptor (spec §6.2).
//!
//! `uv` is an unsigned LEB128 varint: 7 bits per byte, least significant group first, the high
//! bit set on every byte but the last. The decoder accepts at most 5 bytes (values < 2^35) and
//! rejects values above 2^32 − 1.

use crate::error::{Result, decode_error};

/// Appends `v` as `uv`.
pub fn put_uv(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let b = (v & 0x7F) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

/// A cursor over untrusted bytes; every read is bounds-checked.
#[derive(Clone, Debug)]
pub struct ByteReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> ByteReader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        ByteReader { data, pos: 0 }
    }

    /// Bytes read so far.
    pub fn pos(&self) -> usize {
        self.pos
    }

    /// Bytes left to read.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.remaining() == 0
    }

    /// The next `n` bytes; an error naming `what` if fewer are left.
    pub fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if n > self.remaining() {
            return decode_error(format!("{what}: needs {n} bytes, {} left", self.remaining()));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// One byte (`u8`, §6.2).
    pub fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.bytes(1, what)?[0])
    }

    /// A little-endian `f32` (§6.2).
    pub fn f32(&mut self, what: &str) -> Result<f32> {
        let b = self.bytes(4, what)?;
        Ok(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A little-endian `f64` (§6.2).
    pub fn f64(&mut self, what: &str) -> Result<f64> {
        let b = self.bytes(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    /// Reads a `uv` value (≤ 2^32 − 1).
    pub fn uv(&mut self, what: &str) -> Result<u32> {
        let mut v: u64 = 0;
        for i in 0..5 {
            let b = self.u8(what)?;
            v |= ((b & 0x7F) as u64) << (7 * i);
            if b & 0x80 == 0 {
                if v > u32::MAX as u64 {
                    return decode_error(format!("{what}: value {v} exceeds 2^32 - 1"));
                }
                return Ok(v as u32);
            }
        }
        decode_error(format!("{what}: uv longer than 5 bytes"))
    }

    /// Reads a `uv` length and then that many bytes.
    pub fn sized(&mut self, what: &str) -> Result<&'a [u8]> {
        let n = self.uv(what)? as usize;
        self.bytes(n, what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_uv() {
        for v in [0u64, 1, 127, 128, 300, 16383, 16384, u32::MAX as u64] {
            let mut b = Vec::new();
            put_uv(&mut b, v);
            assert_eq!(ByteReader::new(&b).uv("t").unwrap() as u64, v);
        }
        let mut b = Vec::new();
        put_uv(&mut b, 1 << 33);
        assert!(ByteReader::new(&b).uv("t").is_err());
        assert!(ByteReader::new(&[0x80, 0x80]).uv("t").is_err());
    }
}
