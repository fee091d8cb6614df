//! Whole-frame encode and decode: the pipeline's stages called in order, with no I/O.
//!
//! Both directions share [`Geometry`] (the hierarchy and the undisplaced subdivided surface,
//! built from the decoded base mesh alone) and [`reconstruct`], so the encoder's reconstruction
//! and the decoder's output are computed by the same code and agree bit for bit.

pub mod decode;
pub mod encode;
pub mod info;
pub mod rate;
pub mod sequence;

pub use decode::{DecodeOptions, DecodedFrame, decode_frame};
pub use encode::{EncodeReport, EncodedFrame, EncoderConfig, analyze, encode_frame};

use crate::bitstream::{BaseMesh, FrameHeader};
use crate::error::Result;
use crate::mesh::Mesh;
use crate::quant::{Coefficients, dequantize};
use crate::remesh::Hierarchy;
use crate::wavelet::{DisplacementFrame, LocalFrames, lifting};
use crate::zerotree::EdgeTree;
use glam::DVec3;

/// What encoder and decoder derive from the base mesh alone (spec §9.1, §9.2, §9.7).
#[derive(Clone, Debug)]
pub struct Geometry {
    /// Vertex levels, parent edges and faces per level (§9.1).
    pub hierarchy: Hierarchy,
    /// The edge trees the zerotree passes walk (§9.2).
    pub tree: EdgeTree,
    /// Undisplaced subdivided positions, in grid units.
    pub positions: Vec<DVec3>,
    /// Local frames at the finest level (`None` in global mode).
    pub frames: Option<LocalFrames>,
}

impl Geometry {
    /// Subdivides `base` `levels` times and builds its trees, and in the local and normal
    /// modes its frames: what the encoder and the decoder both derive before any pass.
    pub fn build(base: &BaseMesh, levels: u8, mode: DisplacementFrame) -> Result<Geometry> {
        let hierarchy = Hierarchy::build(base.positions.len(), &base.faces, levels)?;
        let grid: Vec<DVec3> =
            base.positions.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect();
        let positions = hierarchy.subdivide_positions(&grid);
        let frames = (mode != DisplacementFrame::Global)
            .then(|| LocalFrames::compute(&positions, hierarchy.faces.last().expect("level L exists")));
        let tree = EdgeTree::build(&hierarchy);
        Ok(Geometry { hierarchy, tree, positions, frames })
    }
}

/// Reconstructs the mesh from (reconstructed) coefficients: dequantize (§9.6), inverse lifting
/// (§9.8), back to global coordinates (§9.7), add to the subdivided surface, map to world units.
/// `level` selects the level-j mesh (default: the finest).
pub fn reconstruct(g: &Geometry, header: &FrameHeader, q: &Coefficients, level: Option<u8>) -> Mesh {
    let h = &g.hierarchy;
    let mut d = dequantize(h, q, header.bitdepth, &header.qp);
    lifting::inverse(h, &mut d, header.update_weight as f64);
    if let Some(f) = &g.frames {
        f.to_global(header.frame, &mut d);
    }
    let j = level.unwrap_or(h.levels).min(h.levels) as usize;
    let n = h.level_start[j + 1];
    let positions = (0..n).map(|v| (g.positions[v] + d[v]) / header.scale + header.origin).collect();
    Mesh::new(positions, h.faces[j].clone())
}
