//! Adaptive multi-symbol range coder (spec §9.5).
//!
//! A 32-bit range coder with byte-wise carry propagation (the LZMA `ShiftLow` scheme): `low` is
//! kept in 64 bits, the pending byte and a run of 0xFF bytes are held back until a carry can no
//! longer reach them. Two details keep short streams short, which matters because every pass of
//! every component is a separately terminated stream:
//! - the always-zero first byte of the LZMA scheme is not written;
//! - the final flush picks the value in `[low, low + range)` with the most trailing zero bytes,
//!   and trailing zero bytes are dropped: the decoder reads zeros past the end.
//!
//! Models are adaptive frequency tables ([`AdaptiveModel`]): counts start at
//! [`AdaptiveModel::INIT`], grow by [`AdaptiveModel::INCREMENT`] per coded symbol and are halved
//! when their total passes [`AdaptiveModel::LIMIT`].
//!
//! This work is based on: G. N. N. Martin, "Range encoding: an algorithm for removing redundancy
//! from a digitised message", 1979; I. Pavlov, LZMA SDK range coder.

use crate::error::{Result, decode_error};

const TOP: u32 = 1 << 24;

/// An adaptive frequency model over `N` symbols.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdaptiveModel<const N: usize> {
    freq: [u32; N],
    total: u32,
}

impl<const N: usize> Default for AdaptiveModel<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> AdaptiveModel<N> {
    pub const INIT: u32 = 4;
    pub const INCREMENT: u32 = 32;
    pub const LIMIT: u32 = 1 << 16;

    pub fn new() -> Self {
        AdaptiveModel { freq: [Self::INIT; N], total: Self::INIT * N as u32 }
    }

    /// Cumulative count below `s` and the count of `s`.
    #[inline]
    fn interval(&self, s: usize) -> (u32, u32) {
        let cum = self.freq[..s].iter().sum();
        (cum, self.freq[s])
    }

    #[inline]
    fn update(&mut self, s: usize) {
        self.freq[s] += Self::INCREMENT;
        self.total += Self::INCREMENT;
        if self.total > Self::LIMIT {
            self.total = 0;
            for f in &mut self.freq {
                *f = f.div_ceil(2);
                self.total += *f;
            }
        }
    }

    /// The model's current estimate of the cost of `s`, in bits.
    pub fn cost(&self, s: usize) -> f64 {
        -(self.freq[s] as f64 / self.total as f64).log2()
    }
}

/// An adaptive binary model with a two-rate estimator (spec §9.5.3): the probability of a 0 is
/// the mean of a fast estimate (adapting by 1/16 per bit) and a slow one (1/128), each in 15-bit
/// fixed point. The fast half learns a short stream quickly; the slow half settles precisely on
/// a long one. Coding a bit with it needs no division.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BitModel {
    fast: u16,
    slow: u16,
}

impl Default for BitModel {
    fn default() -> Self {
        BitModel { fast: 1 << 14, slow: 1 << 14 }
    }
}

impl BitModel {
    const FAST: u32 = 4;
    const SLOW: u32 = 7;

    /// P(0) in 15-bit fixed point, in [1, 2^15 − 1]. The spec's clamp to that range is never
    /// needed: an update moves an estimate by at least 1 only while it is 16 (fast) or 128
    /// (slow) away from 0 or 2^15, so fast stays in [15, 2^15 − 15] and slow in
    /// [127, 2^15 − 127], and the mean is always inside.
    #[inline]
    fn p0(&self) -> u32 {
        let p = (self.fast as u32 + self.slow as u32) >> 1;
        debug_assert!((1..1 << 15).contains(&p));
        p
    }

    #[inline]
    fn update(&mut self, bit: bool) {
        if bit {
            self.fast -= self.fast >> Self::FAST;
            self.slow -= self.slow >> Self::SLOW;
        } else {
            self.fast += ((1 << 15) - self.fast) >> Self::FAST;
            self.slow += ((1 << 15) - self.slow) >> Self::SLOW;
        }
    }

    /// The model's current estimate of the cost of `bit`, in bits.
    pub fn cost(&self, bit: bool) -> f64 {
        let p0 = self.p0() as f64 / 32768.0;
        -(if bit { 1.0 - p0 } else { p0 }).log2()
    }
}

/// Something symbols can be coded into: a range encoder, or a bit counter.
pub trait SymbolWriter {
    /// Codes symbol `s` with `model` and adapts the model.
    fn put<const N: usize>(&mut self, model: &mut AdaptiveModel<N>, s: usize);
}

/// The range encoder.
#[derive(Clone, Debug)]
pub struct RangeEncoder {
    low: u64,
    range: u32,
    cache: u8,
    cache_size: u64,
    out: Vec<u8>,
}

impl Default for RangeEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl RangeEncoder {
    pub fn new() -> Self {
        RangeEncoder { low: 0, range: u32::MAX, cache: 0, cache_size: 1, out: Vec::new() }
    }

    #[inline]
    fn encode(&mut self, cum: u32, freq: u32, total: u32) {
        let r = self.range / total;
        self.low += r as u64 * cum as u64;
        self.range = r * freq;
        while self.range < TOP {
            self.range <<= 8;
            self.shift_low();
        }
    }

    #[inline]
    fn shift_low(&mut self) {
        if (self.low as u32) < 0xFF00_0000 || (self.low >> 32) != 0 {
            let carry = (self.low >> 32) as u8;
            let mut temp = self.cache;
            loop {
                self.out.push(temp.wrapping_add(carry));
                temp = 0xFF;
                self.cache_size -= 1;
                if self.cache_size == 0 {
                    break;
                }
            }
            self.cache = (self.low >> 24) as u8;
        }
        self.cache_size += 1;
        self.low = (self.low & 0x00FF_FFFF) << 8;
    }

    /// Codes the low `n` bits of `v` (n ≤ 16) at one bit each, with no model (bypass).
    #[inline]
    pub fn put_bits(&mut self, v: u32, n: u32) {
        debug_assert!(n <= 16 && (n == 16 || v < 1 << n));
        if n > 0 {
            self.encode(v & ((1 << n) - 1), 1, 1 << n);
        }
    }

    /// Codes one bit with an adaptive [`BitModel`] and adapts it (no division).
    #[inline]
    pub fn put_bit(&mut self, m: &mut BitModel, bit: bool) {
        let bound = (self.range >> 15) * m.p0();
        if bit {
            self.low += bound as u64;
            self.range -= bound;
        } else {
            self.range = bound;
        }
        m.update(bit);
        while self.range < TOP {
            self.range <<= 8;
            self.shift_low();
        }
    }

    /// Codes the low `n` bits of `v` (n ≤ 32), most significant first, at exactly one bit each
    /// (no model, no division).
    #[inline]
    pub fn put_direct(&mut self, v: u32, n: u32) {
        for i in (0..n).rev() {
            self.range >>= 1;
            if (v >> i) & 1 == 1 {
                self.low += self.range as u64;
            }
            while self.range < TOP {
                self.range <<= 8;
                self.shift_low();
            }
        }
    }

    /// Terminates the stream and returns its bytes.
    pub fn finish(mut self) -> Vec<u8> {
        let end = self.low + self.range as u64;
        for mask in [u32::MAX as u64, 0xFF_FFFF, 0xFFFF, 0xFF, 0] {
            let v = (self.low + mask) & !mask;
            if v < end {
                self.low = v;
                break;
            }
        }
        for _ in 0..5 {
            self.shift_low();
        }
        // The first byte of this scheme is always zero; the decoder assumes it.
        let mut out = self.out.split_off(1);
        while out.last() == Some(&0) {
            out.pop();
        }
        out
    }
}

impl SymbolWriter for RangeEncoder {
    #[inline]
    fn put<const N: usize>(&mut self, model: &mut AdaptiveModel<N>, s: usize) {
        let (cum, freq) = model.interval(s);
        self.encode(cum, freq, model.total);
        model.update(s);
    }
}

/// Counts the bits symbols would cost, adapting the models exactly as the encoder would.
#[derive(Clone, Copy, Debug, Default)]
pub struct BitCounter {
    pub bits: f64,
}

impl SymbolWriter for BitCounter {
    fn put<const N: usize>(&mut self, model: &mut AdaptiveModel<N>, s: usize) {
        self.bits += model.cost(s);
        model.update(s);
    }
}

/// The range decoder. Bytes past the end of its slice read as zero (see the module docs).
#[derive(Clone, Debug)]
pub struct RangeDecoder<'a> {
    data: &'a [u8],
    pos: usize,
    range: u32,
    code: u32,
}

impl<'a> RangeDecoder<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        let mut d = RangeDecoder { data, pos: 0, range: u32::MAX, code: 0 };
        for _ in 0..4 {
            d.code = (d.code << 8) | d.next_byte() as u32;
        }
        d
    }

    #[inline]
    fn next_byte(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos = self.pos.saturating_add(1);
        b
    }

    /// Decodes `n` bypass bits (n ≤ 16), the inverse of [`RangeEncoder::put_bits`].
    #[inline]
    pub fn get_bits(&mut self, n: u32) -> Result<u32> {
        if n == 0 {
            return Ok(0);
        }
        let r = self.range >> n;
        // One bit (signs) needs no division: `code / r` is 0 or 1 below `2r`.
        let v = if n == 1 { (self.code >= r) as u32 + (self.code >= 2 * r) as u32 * 2 } else { self.code / r };
        if v >> n != 0 {
            return decode_error("arith: bypass value out of range (corrupt data)");
        }
        self.code -= r * v;
        self.range = r;
        while self.range < TOP {
            self.code = (self.code << 8) | self.next_byte() as u32;
            self.range <<= 8;
        }
        Ok(v)
    }

    /// Decodes one bit with an adaptive [`BitModel`], the inverse of [`RangeEncoder::put_bit`].
    #[inline]
    pub fn get_bit(&mut self, m: &mut BitModel) -> bool {
        let bound = (self.range >> 15) * m.p0();
        let bit = self.code >= bound;
        if bit {
            self.code -= bound;
            self.range -= bound;
        } else {
            self.range = bound;
        }
        m.update(bit);
        while self.range < TOP {
            self.code = (self.code << 8) | self.next_byte() as u32;
            self.range <<= 8;
        }
        bit
    }

    /// Decodes `n` direct bits (n ≤ 32), the inverse of [`RangeEncoder::put_direct`]. A code
    /// value that no encoder can produce (corrupt data) saturates instead of failing.
    #[inline]
    pub fn get_direct(&mut self, n: u32) -> u32 {
        let mut v = 0u32;
        for _ in 0..n {
            self.range >>= 1;
            let bit = self.code >= self.range;
            if bit {
                self.code -= self.range;
            }
            v = (v << 1) | bit as u32;
            while self.range < TOP {
                self.code = (self.code << 8) | self.next_byte() as u32;
                self.range <<= 8;
            }
        }
        v
    }

    /// Bytes read past the end of the data (zeros supplied by the decoder). A little is normal
    /// (the encoder drops trailing zeros); much more means the data ended early.
    pub fn overrun(&self) -> usize {
        self.pos.saturating_sub(self.data.len())
    }

    /// Decodes one symbol with `model` and adapts the model.
    #[inline]
    pub fn get<const N: usize>(&mut self, model: &mut AdaptiveModel<N>) -> Result<usize> {
        let r = self.range / model.total;
        // `code / r` compared with a cumulative count c is `code >= r·c` (c ≤ total, and
        // r·total ≤ range fits in 32 bits), so the symbol search needs no second division.
        if self.code >= r * model.total {
            return decode_error("arith: code value outside the model's range (corrupt pass data)");
        }
        let mut s = 0;
        let mut low = 0u32;
        while s + 1 < N {
            let high = low + r * model.freq[s];
            if high > self.code {
                break;
            }
            low = high;
            s += 1;
        }
        self.code -= low;
        self.range = r * model.freq[s];
        while self.range < TOP {
            self.code = (self.code << 8) | self.next_byte() as u32;
            self.range <<= 8;
        }
        model.update(s);
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_round_trip_skewed_and_flat() {
        let mut seq = Vec::new();
        let mut s = 7u32;
        for i in 0..20000 {
            s = s.wrapping_mul(1103515245).wrapping_add(12345);
            seq.push(if i < 10000 { ((s >> 16) % 4) as usize } else { ((s >> 16).is_multiple_of(23)) as usize * 3 });
        }
        let mut enc = RangeEncoder::new();
        let mut m = AdaptiveModel::<4>::new();
        for &x in &seq {
            enc.put(&mut m, x);
        }
        let bytes = enc.finish();
        let mut dec = RangeDecoder::new(&bytes);
        let mut m = AdaptiveModel::<4>::new();
        for &x in &seq {
            assert_eq!(dec.get(&mut m).unwrap(), x);
        }
    }

    #[test]
    fn verify_bypass_bits_interleave_with_models() {
        let mut enc = RangeEncoder::new();
        let mut m = AdaptiveModel::<3>::new();
        for i in 0..3000u32 {
            enc.put(&mut m, (i % 3) as usize);
            enc.put_bits(i.wrapping_mul(2654435761) >> 16, 16);
            enc.put_bits(i % 5, 3);
        }
        let bytes = enc.finish();
        assert!(bytes.len() > 3000 * 19 / 8, "bypass bits cost one bit each");
        let mut dec = RangeDecoder::new(&bytes);
        let mut m = AdaptiveModel::<3>::new();
        for i in 0..3000u32 {
            assert_eq!(dec.get(&mut m).unwrap(), (i % 3) as usize);
            assert_eq!(dec.get_bits(16).unwrap(), i.wrapping_mul(2654435761) >> 16);
            assert_eq!(dec.get_bits(3).unwrap(), i % 5);
        }
        assert!(dec.overrun() <= 8);
    }

    #[test]
    fn verify_bits_and_direct_bits_mix_with_symbols() {
        let mut enc = RangeEncoder::new();
        let (mut m, mut b) = (AdaptiveModel::<5>::new(), [BitModel::default(); 3]);
        let mut s = 12345u32;
        let mut script = Vec::new();
        for i in 0..20000u32 {
            s = s.wrapping_mul(1103515245).wrapping_add(12345);
            let bit = (s >> 16) % 10 < 2; // skewed
            let sym = (s >> 20) as usize % 5;
            let direct = s >> 7 & 0x1FFF;
            script.push((bit, sym, direct, (i % 3) as usize));
        }
        for &(bit, sym, direct, k) in &script {
            enc.put_bit(&mut b[k], bit);
            enc.put(&mut m, sym);
            enc.put_direct(direct, 13);
        }
        let bytes = enc.finish();
        let mut dec = RangeDecoder::new(&bytes);
        let (mut m, mut b) = (AdaptiveModel::<5>::new(), [BitModel::default(); 3]);
        for &(bit, sym, direct, k) in &script {
            assert_eq!(dec.get_bit(&mut b[k]), bit);
            assert_eq!(dec.get(&mut m).unwrap(), sym);
            assert_eq!(dec.get_direct(13), direct);
        }
        // A skewed bit costs well under one bit once the model has adapted.
        let mut enc = RangeEncoder::new();
        let mut bm = BitModel::default();
        for i in 0..10000 {
            enc.put_bit(&mut bm, i % 20 == 0);
        }
        assert!(enc.finish().len() < 10000 / 8 / 2);
        assert!(bm.cost(false) < 0.2 && bm.cost(true) > 3.0);
    }

    #[test]
    fn verify_all_first_symbol_costs_no_bytes() {
        let mut enc = RangeEncoder::new();
        let mut m = AdaptiveModel::<4>::new();
        for _ in 0..100 {
            enc.put(&mut m, 0);
        }
        assert!(enc.finish().len() <= 1);
    }

    #[test]
    fn verify_counter_matches_encoder_size() {
        let mut enc = RangeEncoder::new();
        let mut cnt = BitCounter::default();
        let (mut m1, mut m2) = (AdaptiveModel::<4>::new(), AdaptiveModel::<4>::new());
        for i in 0..5000usize {
            let s = (i * 7 % 11 % 4) & 3;
            enc.put(&mut m1, s);
            cnt.put(&mut m2, s);
        }
        let bytes = enc.finish().len() as f64 * 8.0;
        assert!((bytes - cnt.bits).abs() < 40.0, "{bytes} vs {}", cnt.bits);
    }
}
