//! The base-mesh unit (spec §7.3): the quantized base mesh, lossless.
//!
//! ```text
//! base_mesh_unit()
//!   num_vertices                    uv
//!   num_faces                       uv
//!   coding                          u8     0: raw (§7.3.1), 1: cut-border (§7.3.2, §9.10)
//!   body                            the rest of the unit
//! ```
//!
//! The encoder uses the cut-border coder ([`cutborder`]: connectivity by a cut-border
//! traversal, positions by parallelogram prediction, both range coded) whenever the mesh is an
//! oriented edge-manifold with no unreferenced vertex and no vertex shared by separate fans,
//! and checks its own output by decoding it. Anything else falls back to raw bit-packing
//! ([`raw`]), so every mesh the front end produces has a valid unit.
//!
//! The decoder's vertex order and face order are canonical: the subdivision hierarchy and the
//! zerotrees are built on the decoded base mesh (§9.1), and the encoder computes displacements
//! against it, as V-DMC does.

pub mod cutborder;
pub mod raw;

use super::reader::{ByteReader, put_uv};
use crate::error::{Result, decode_error, limit_error};
use crate::limits::{MAX_BASE_FACES, MAX_BASE_VERTICES};

/// A base mesh on the integer grid.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BaseMesh {
    /// Grid positions, each coordinate in [0, 2^bitdepth − 1].
    pub positions: Vec<[u32; 3]>,
    /// Triangles as indices into `positions`, three distinct corners each.
    pub faces: Vec<[u32; 3]>,
}

/// How a base-mesh unit's body is coded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseCoding {
    /// `base_coding` 0: positions and indices bit-packed (spec §7.3.1).
    Raw = 0,
    /// `base_coding` 1: the cut-border coder (spec §7.3.2, §9.10).
    CutBorder = 1,
}

impl BaseMesh {
    /// Writes the unit: cut-border coded where the mesh allows it, raw otherwise.
    pub fn write(&self, bitdepth: u8, out: &mut Vec<u8>) -> BaseCoding {
        match cutborder::encode(self, bitdepth) {
            Some(body) => {
                self.write_with(BaseCoding::CutBorder, &body, out);
                BaseCoding::CutBorder
            }
            None => {
                let mut body = Vec::new();
                raw::write(self, bitdepth, &mut body);
                self.write_with(BaseCoding::Raw, &body, out);
                BaseCoding::Raw
            }
        }
    }

    /// Writes the unit with the raw coding, whatever the mesh.
    pub fn write_raw(&self, bitdepth: u8, out: &mut Vec<u8>) {
        let mut body = Vec::new();
        raw::write(self, bitdepth, &mut body);
        self.write_with(BaseCoding::Raw, &body, out);
    }

    fn write_with(&self, coding: BaseCoding, body: &[u8], out: &mut Vec<u8>) {
        put_uv(out, self.positions.len() as u64);
        put_uv(out, self.faces.len() as u64);
        out.push(coding as u8);
        out.extend_from_slice(body);
    }

    /// Reads a unit. The decoded vertex order is canonical (§7.3.2).
    pub fn read(data: &[u8], bitdepth: u8) -> Result<BaseMesh> {
        Ok(Self::read_with_coding(data, bitdepth)?.0)
    }

    /// Reads a unit and says how it was coded.
    pub fn read_with_coding(data: &[u8], bitdepth: u8) -> Result<(BaseMesh, BaseCoding)> {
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
        let coding = r.u8("base: coding")?;
        match coding {
            0 => Ok((raw::read(&mut r, nv, nf, bitdepth)?, BaseCoding::Raw)),
            1 => {
                let body = r.bytes(r.remaining(), "base")?;
                Ok((cutborder::decode(body, nv as usize, nf as usize, bitdepth)?, BaseCoding::CutBorder))
            }
            c => decode_error(format!("base: unknown coding {c}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_raw_round_trip_and_rejects() {
        let m = BaseMesh {
            positions: vec![[0, 1, 2], [4095, 7, 9], [3, 3, 3], [1, 2, 3]],
            faces: vec![[0, 1, 2], [2, 1, 3]],
        };
        let mut b = Vec::new();
        m.write_raw(12, &mut b);
        assert_eq!(BaseMesh::read_with_coding(&b, 12).unwrap(), (m.clone(), BaseCoding::Raw));
        assert!(BaseMesh::read(&b[..b.len() - 1], 12).is_err());
        let mut bad = b.clone();
        bad.push(0);
        assert!(BaseMesh::read(&bad, 12).is_err(), "trailing bytes");
        let mut unknown = b.clone();
        unknown[2] = 7;
        assert!(BaseMesh::read(&unknown, 12).unwrap_err().to_string().contains("unknown coding 7"));
    }
}
