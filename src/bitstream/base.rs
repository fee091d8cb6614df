//! The base-mesh unit (spec §7.3): quantized positions and connectivity, packed simply.
//!
//! ```text
//! base_mesh_unit()
//!   num_vertices                    uv
//!   num_faces                       uv
//!   for v, for axis: position       u(bitdepth)
//!   for f, for corner: index        u(index_bits)   index_bits = max(1, ceil(log2 num_vertices))
//!   alignment                       zero bits to a byte boundary
//! ```
//! The order of vertices in this unit is the canonical order of the hierarchy (§9.1). A later
//! base-mesh coder replaces this unit; the header's version will say so.

use super::reader::{ByteReader, put_uv};
use crate::entropy::{BitReader, BitWriter};
use crate::error::{Result, decode_error, limit_error};
use crate::limits::{MAX_BASE_FACES, MAX_BASE_VERTICES};

/// A base mesh on the integer grid.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BaseMesh {
    pub positions: Vec<[u32; 3]>,
    pub faces: Vec<[u32; 3]>,
}

fn index_bits(n: usize) -> u32 {
    (usize::BITS - n.saturating_sub(1).leading_zeros()).max(1)
}

impl BaseMesh {
    pub fn write(&self, bitdepth: u8, out: &mut Vec<u8>) {
        put_uv(out, self.positions.len() as u64);
        put_uv(out, self.faces.len() as u64);
        let mut w = BitWriter::new();
        for p in &self.positions {
            for &c in p {
                w.put(c, bitdepth as u32);
            }
        }
        let ib = index_bits(self.positions.len());
        for f in &self.faces {
            for &i in f {
                w.put(i, ib);
            }
        }
        out.extend_from_slice(&w.finish());
    }

    pub fn read(data: &[u8], bitdepth: u8) -> Result<BaseMesh> {
        let mut r = ByteReader::new(data);
        let nv = r.uv("base: num_vertices")? as u64;
        let nf = r.uv("base: num_faces")? as u64;
        if nv > MAX_BASE_VERTICES || nf > MAX_BASE_FACES {
            return limit_error(format!(
                "base: {nv} vertices / {nf} faces exceed {MAX_BASE_VERTICES} / {MAX_BASE_FACES}"
            ));
        }
        if nf > 0 && nv < 3 {
            return decode_error("base: faces need at least 3 vertices");
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_round_trip_and_rejects() {
        let m = BaseMesh {
            positions: vec![[0, 1, 2], [4095, 7, 9], [3, 3, 3], [1, 2, 3]],
            faces: vec![[0, 1, 2], [2, 1, 3]],
        };
        let mut b = Vec::new();
        m.write(12, &mut b);
        assert_eq!(BaseMesh::read(&b, 12).unwrap(), m);
        assert!(BaseMesh::read(&b[..b.len() - 1], 12).is_err());
        let mut bad = b.clone();
        bad.push(0);
        assert!(BaseMesh::read(&bad, 12).is_err(), "trailing bytes");
    }
}
