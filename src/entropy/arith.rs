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
    /// Every symbol's count before any is coded (spec §9.5.1).
    pub const INIT: u32 = 4;
    /// What coding a symbol adds to its count.
    pub const INCREMENT: u32 = 32;
    /// The total above which every count is halved, rounding up.
    pub const LIMIT: u32 = 1 << 16;

    /// A model with every count at [`Self::INIT`].
    pub fn new() -> Self {
        AdaptiveModel { freq: [Self::INIT; N], total: Self::INIT * N as u32 }
    }

    /// Cumulative count below `s` and the count of `s`.
    #[inline]
    fn interval(&self, s: usize) -> (u32, u32) {
        let cum = self.freq[..s].iter().sum();
        (cum, self.freq[s])
    }

    // Every coded symbol runs this, so the common path is forced inline (LLVM had kept the
    // whole function out of line in the base-mesh decoder: a call per symbol), and the
    // halving, at most once per 1,024 symbols of a model, is the call instead.
    #[inline(always)]
    fn update(&mut self, s: usize) {
        self.freq[s] += Self::INCREMENT;
        self.total += Self::INCREMENT;
        if self.total > Self::LIMIT {
            self.halve();
        }
    }

    #[cold]
    #[inline(never)]
    fn halve(&mut self) {
        self.total = 0;
        for f in &mut self.freq {
            *f = f.div_ceil(2);
            self.total += *f;
        }
    }

    /// The model's current estimate of the cost of `s`, in bits.
    pub fn cost(&self, s: usize) -> f64 {
        -(self.freq[s] as f64 / self.total as f64).log2()
    }
}

/// An adaptive binary model (spec §9.5.3): a 15-bit estimate of the probability of a 0 that
/// moves by 1/2^s of the way towards each coded bit, with a rate that starts fast and settles.
/// The shift s follows the count n of bits coded so far, `s = ceil(log2(n + 3))` up to 6: the
/// Laplace estimator's rate 1/(n + 3), rounded down to a power of two, until it reaches 1/64.
/// So a context learns its first bits almost as fast as a count would, and a long run settles
/// as a slow fixed-rate estimator does. Coding a bit with it needs no division.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BitModel {
    p: u16,
    /// min(bits coded, [`BitModel::SETTLED`]).
    n: u8,
}

impl Default for BitModel {
    fn default() -> Self {
        BitModel { p: 1 << 14, n: 0 }
    }
}

/// For each count n: the shift s (low 3 bits) and the next count (high 5 bits), so that an
/// update reads one byte.
const RATE: [u8; BitModel::SETTLED as usize + 1] = {
    let mut t = [0u8; BitModel::SETTLED as usize + 1];
    let mut n = 0;
    while n <= BitModel::SETTLED as usize {
        let shift = 32 - (n as u32 + 2).leading_zeros(); // ceil(log2(n + 3))
        let next = if n < BitModel::SETTLED as usize { n + 1 } else { n };
        t[n] = (shift | (next as u32) << 3) as u8;
        n += 1;
    }
    t
};
// The packing above: a count in 5 bits, a shift in 3.
const _: () = assert!(BitModel::SETTLED < 32 && RATE[BitModel::SETTLED as usize] & 7 == 6);

impl BitModel {
    /// The count from which the shift stays at its largest, 6: ceil(log2(30 + 3)) = 6.
    pub const SETTLED: u8 = 30;

    /// P(0) in 15-bit fixed point, in [1, 2^15 − 1]. The spec's clamp to that range is never
    /// needed: with every shift ≥ 2, an update that would take p or 2^15 − p below 3 moves it
    /// by 0, so p stays in [3, 2^15 − 3].
    #[inline]
    fn p0(&self) -> u32 {
        let p = self.p as u32;
        debug_assert!((1..1 << 15).contains(&p));
        p
    }

    #[inline]
    fn update(&mut self, bit: bool) {
        let r = RATE[self.n as usize];
        let shift = r & 7;
        self.n = r >> 3;
        if bit {
            self.p -= self.p >> shift;
        } else {
            self.p += ((1 << 15) - self.p) >> shift;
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
    /// An encoder with nothing written.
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
    /// Bits counted so far.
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
    /// A decoder over `data`, its first bytes read into the code register (§9.5.2).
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

    /// The binary model follows spec §9.5.3 exactly: p moves by 2^−s with
    /// s = ceil(log2(n + 3)) capped at 6, written here from the formula, not from the table.
    #[test]
    fn verify_bit_model_follows_the_spec_schedule() {
        let mut m = BitModel::default();
        let (mut p, mut n) = (1u32 << 14, 0u32);
        let mut x = 99u32;
        for i in 0..400 {
            x = x.wrapping_mul(1103515245).wrapping_add(12345);
            // Skewed at first, then flat, then skewed the other way.
            let bit = match i {
                0..100 => (x >> 16).is_multiple_of(10),
                100..250 => (x >> 16).is_multiple_of(2),
                _ => !(x >> 16).is_multiple_of(10),
            };
            m.update(bit);
            let shift = ((n + 3) as f64).log2().ceil().min(6.0) as u32;
            if bit {
                p -= p >> shift;
            } else {
                p += ((1 << 15) - p) >> shift;
            }
            n = (n + 1).min(30);
            assert_eq!(m.p0(), p, "after bit {i}");
        }
    }

    /// A fresh context learns fast: after 8 zeros P(0) is above 0.8 (a fixed rate of 1/16
    /// would give 0.70, version 3's two-rate mean 0.62), and after a long run of zeros it is
    /// within 1/64 of 1.
    #[test]
    fn verify_bit_model_learns_fast_then_settles() {
        let mut m = BitModel::default();
        for _ in 0..8 {
            m.update(false);
        }
        assert!(m.p0() as f64 / 32768.0 > 0.8, "P(0) after 8 zeros: {}", m.p0() as f64 / 32768.0);
        for _ in 0..1000 {
            m.update(false);
        }
        assert!(m.p0() >= (1 << 15) - 64, "P(0) after 1008 zeros: {}", m.p0());
        // Settled: one 1 moves p by 1/64 of the way, not more.
        let before = m.p0();
        m.update(true);
        assert_eq!(m.p0(), before - (before >> 6));
    }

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
