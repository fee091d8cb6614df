//! RLGR1: adaptive run-length / Golomb-Rice coding (spec §9.4).
//!
//! The rules of MS-RDPRFX 3.1.8.1.7.3 in mode RLGR1 (Malvar 2006): state `kp = krp = 8`, both
//! clamped to [0, 80], `k = kp >> 3`, `kR = krp >> 3`, bits MSB first.
//! - GR(u): `p = u >> kR` one-bits, a zero, the low kR bits of u; then `krp −= 2` if p = 0,
//!   unchanged if p = 1, `krp += p` if p > 1.
//! - Run mode (k > 0): for the zero run r before the next non-zero x: while r ≥ 2^k write 0,
//!   `r −= 2^k`, `kp += 4`; then write 1, r in k bits, the sign of x (1 = negative) and
//!   GR(|x| − 1); then `kp −= 6`.
//! - No-run mode (k = 0): u = 2x (x ≥ 0) or −2x − 1 (x < 0); GR(u); `kp += 3` if u = 0, else
//!   `kp −= 3`.
//! - End of input (our convention, spec §9.4, "End convention"): the decoder knows the value
//!   count n. A run that reaches the end is written as its full-run zeros, then, if r > 0, a 1
//!   and r in k bits, with no sign and no GR part. The decoder stops as soon as it has n values.
//!
//! This work is based on: H. S. Malvar, "Adaptive Run-Length/Golomb-Rice Encoding of Quantized
//! Generalized Gaussian Sources with Unknown Statistics", DCC 2006.

use super::bits::{BitReader, BitWriter};
use crate::error::{Result, decode_error};

const K_MAX: u32 = 80;
/// Largest GR value the decoder accepts: values are bounded (spec §10), and so are unary prefixes.
const MAX_U: u64 = 1 << 40;

struct State {
    kp: u32,
    krp: u32,
}

impl State {
    fn new() -> Self {
        State { kp: 8, krp: 8 }
    }
    fn k(&self) -> u32 {
        self.kp >> 3
    }
    fn kr(&self) -> u32 {
        self.krp >> 3
    }
    fn kp_add(&mut self, d: i32) {
        self.kp = (self.kp as i32 + d).clamp(0, K_MAX as i32) as u32;
    }
    fn krp_after(&mut self, p: u64) {
        match p {
            0 => self.krp = self.krp.saturating_sub(2),
            1 => {}
            _ => self.krp = (self.krp as u64 + p).min(K_MAX as u64) as u32,
        }
    }
}

fn put_gr(w: &mut BitWriter, st: &mut State, u: u64) {
    let kr = st.kr();
    let p = u >> kr;
    w.put_ones(p);
    w.put_bit(false);
    if kr > 0 {
        // kR ≤ 10, so the low bits fit in 32.
        w.put((u & ((1u64 << kr) - 1)) as u32, kr);
    }
    st.krp_after(p);
}

fn get_gr(r: &mut BitReader, st: &mut State) -> Result<u64> {
    let kr = st.kr();
    let p = r.unary(MAX_U >> kr)?;
    let low = if kr > 0 { r.get(kr)? as u64 } else { 0 };
    st.krp_after(p);
    Ok((p << kr) | low)
}

/// RLGR1-codes `values` into `w`.
pub fn encode(values: &[i32], w: &mut BitWriter) {
    let mut st = State::new();
    let mut i = 0;
    while i < values.len() {
        let k = st.k();
        if k == 0 {
            let x = values[i] as i64;
            i += 1;
            let u = if x >= 0 { 2 * x } else { -2 * x - 1 } as u64;
            put_gr(w, &mut st, u);
            st.kp_add(if u == 0 { 3 } else { -3 });
            continue;
        }
        let mut r: u64 = 0;
        while i < values.len() && values[i] == 0 {
            r += 1;
            i += 1;
        }
        while r >= 1u64 << st.k() {
            w.put_bit(false);
            r -= 1u64 << st.k();
            st.kp_add(4);
        }
        let k = st.k();
        if i == values.len() {
            if r > 0 {
                w.put_bit(true);
                w.put(r as u32, k);
            }
            break;
        }
        let x = values[i] as i64;
        i += 1;
        w.put_bit(true);
        w.put(r as u32, k);
        w.put_bit(x < 0);
        put_gr(w, &mut st, x.unsigned_abs() - 1);
        st.kp_add(-6);
    }
}

/// Encodes into a fresh byte vector.
pub fn encode_to_bytes(values: &[i32]) -> Vec<u8> {
    let mut w = BitWriter::new();
    encode(values, &mut w);
    w.finish()
}

/// Decodes exactly `n` values; `max_abs` bounds every magnitude (spec §10).
pub fn decode(r: &mut BitReader, n: usize, max_abs: u32) -> Result<Vec<i32>> {
    let mut out = Vec::with_capacity(n);
    let mut st = State::new();
    let check = |m: u64| -> Result<i32> {
        if m > max_abs as u64 {
            return decode_error(format!("rlgr: magnitude {m} exceeds {max_abs}"));
        }
        Ok(m as i32)
    };
    while out.len() < n {
        let k = st.k();
        if k == 0 {
            let u = get_gr(r, &mut st)?;
            let x = if u & 1 == 0 { check(u >> 1)? } else { -check((u >> 1) + 1)? };
            out.push(x);
            st.kp_add(if u == 0 { 3 } else { -3 });
            continue;
        }
        if !r.bit()? {
            let run = 1usize << k;
            if out.len() + run > n {
                return decode_error("rlgr: zero run passes the end of the values");
            }
            out.resize(out.len() + run, 0);
            st.kp_add(4);
            continue;
        }
        let run = r.get(k)? as usize;
        if out.len() + run > n {
            return decode_error("rlgr: zero run passes the end of the values");
        }
        out.resize(out.len() + run, 0);
        if out.len() == n {
            break;
        }
        let neg = r.bit()?;
        let m = check(get_gr(r, &mut st)? + 1)?;
        out.push(if neg { -m } else { m });
        st.kp_add(-6);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(v: &[i32]) {
        let bytes = encode_to_bytes(v);
        let got = decode(&mut BitReader::new(&bytes), v.len(), u32::MAX >> 1).unwrap();
        assert_eq!(got, v);
    }

    #[test]
    fn verify_edge_cases() {
        round_trip(&[]);
        round_trip(&[0]);
        round_trip(&[0; 1000]);
        round_trip(&[5]);
        round_trip(&[0, 0, 0, -3]);
        round_trip(&[1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
        round_trip(&[-16777215, 16777215, 0, 1, -1]);
    }

    #[test]
    fn verify_no_run_mode_bits() {
        // kp = 8 -> k = 1: run mode. A single 0 at the end: "1" + r=1 in 1 bit = "11".
        let mut w = BitWriter::new();
        encode(&[0], &mut w);
        assert_eq!(w.bit_len(), 2);
        // A lone 1: "1", r = 0 in 1 bit, sign 0, GR(0) with kR = 1: "0" + "0" -> 5 bits.
        let mut w = BitWriter::new();
        encode(&[1], &mut w);
        assert_eq!(w.bit_len(), 5);
    }

    #[test]
    fn verify_zero_heavy_data_adapts_to_runs() {
        let v: Vec<i32> = (0..4096).map(|i| if i % 97 == 0 { 1 } else { 0 }).collect();
        let bits = encode_to_bytes(&v).len() * 8;
        assert!(bits < 4096 / 8, "{bits} bits for 43 ones in 4096 values");
        round_trip(&v);
    }
}
