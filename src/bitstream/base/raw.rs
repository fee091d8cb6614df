//! The raw base-mesh coding (spec §7.3.1): positions and indices bit-packed. The fallback for
//! meshes the cut-border coder does not take (non-manifold, unoriented, unreferenced vertices).

use super::BaseMesh;
use crate::bitstream::reader::ByteReader;
use crate::entropy::{BitReader, BitWriter};
use crate::error::{Result, decode_error};

fn index_bits(n: usize) -> u32 {
    (usize::BITS - n.saturating_sub(1).leading_zeros()).max(1)
}

/// Appends the raw body (after the counts).
pub fn write(m: &BaseMesh, bitdepth: u8, out: &mut Vec<u8>) {
    let mut w = BitWriter::new();
    for p in &m.positions {
        for &c in p {
            w.put(c, bitdepth as u32);
        }
    }
    let ib = index_bits(m.positions.len());
    for f in &m.faces {
        for &i in f {
            w.put(i, ib);
        }
    }
    out.extend_from_slice(&w.finish());
}

/// Reads the raw body of a unit with `nv` vertices and `nf` faces (counts already checked
/// against the limits).
pub fn read(r: &mut ByteReader<'_>, nv: u64, nf: u64, bitdepth: u8) -> Result<BaseMesh> {
    let ib = index_bits(nv as usize) as u64;
    let need = nv * 3 * bitdepth as u64 + nf * 3 * ib;
    let have = r.remaining() as u64 * 8;
    if need > have {
        return decode_error(format!("base: needs {need} bits, unit has {have}"));
    }
    if need.div_ceil(8) != r.remaining() as u64 {
        return decode_error("base: unit size does not match its counts");
    }
    let mut bits = BitReader::new(r.bytes(r.remaining(), "base")?);
    let mut positions = Vec::with_capacity(nv as usize);
    for _ in 0..nv {
        positions.push([bits.get(bitdepth as u32)?, bits.get(bitdepth as u32)?, bits.get(bitdepth as u32)?]);
    }
    let mut faces = Vec::with_capacity(nf as usize);
    for i in 0..nf {
        let f = [bits.get(ib as u32)?, bits.get(ib as u32)?, bits.get(ib as u32)?];
        if f.iter().any(|&v| v as u64 >= nv) {
            return decode_error(format!("base: face {i} index out of range"));
        }
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            return decode_error(format!("base: face {i} repeats a vertex"));
        }
        faces.push(f);
    }
    Ok(BaseMesh { positions, faces })
}
