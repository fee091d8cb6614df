//! The decoder: bytes → header → base → hierarchy → passes → coefficients → mesh (spec §9).

use super::{Geometry, reconstruct};
use crate::bitstream::base::BaseCoding;
use crate::bitstream::{BaseMesh, ByteReader, FrameHeader, pass};
use crate::error::{Result, config_error, decode_error};
use crate::mesh::Mesh;
use crate::quant::Coefficients;
use crate::zerotree::{PassStats, ZerotreeDecoder};

/// Decoder settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecodeOptions {
    /// Decode at most this many passes. Default: all present.
    pub max_passes: Option<u32>,
    /// Output the level-j mesh, j ≤ L. Default: L.
    pub level: Option<u8>,
}

/// A decoded frame.
#[derive(Clone, Debug)]
pub struct DecodedFrame {
    /// The output mesh, in world coordinates, at the level asked for.
    pub mesh: Mesh,
    /// The frame header as decoded.
    pub header: FrameHeader,
    /// The decoded base mesh, on the grid.
    pub base: BaseMesh,
    /// How the base-mesh unit was coded.
    pub base_coding: BaseCoding,
    /// The base-mesh unit's size in bytes.
    pub base_bytes: usize,
    /// The base mesh's hierarchy, trees and frames.
    pub geometry: Geometry,
    /// The reconstructed coefficients (exact when every pass was decoded).
    pub coefficients: Coefficients,
    /// Passes decoded, the last one partial when [`DecodedFrame::partial`].
    pub passes: u32,
    /// Passes the frame has in all (§8.1), whether or not they were all present.
    pub total_passes: u32,
    /// The last pass decoded was a sub-pass cut (spec §7.4.1): only its first sections.
    pub partial: bool,
    /// Per decoded pass, per component.
    pub stats: Vec<Vec<PassStats>>,
    /// Bytes of an incomplete final pass unit that were ignored.
    pub truncated_bytes: usize,
}

/// Decodes one frame (spec §9). A trailing incomplete pass unit is ignored and reported in
/// [`DecodedFrame::truncated_bytes`]; anything else malformed is an error.
pub fn decode_frame(bytes: &[u8], opts: &DecodeOptions) -> Result<DecodedFrame> {
    let mut r = ByteReader::new(bytes);
    let header = FrameHeader::read(&mut r)?;
    if let Some(j) = opts.level {
        if j > header.levels {
            return config_error(format!("level {j} is outside [0, {}] for this frame", header.levels));
        }
    }
    let base_unit = r.sized("frame: base_mesh_unit")?;
    let (base, base_coding) = BaseMesh::read_with_coding(base_unit, header.bitdepth)?;
    let geometry = Geometry::build(&base, header.levels, header.frame)?;
    let n0 = geometry.hierarchy.base_vertices();
    let mut zt = ZerotreeDecoder::new(&geometry.tree, &header.plans, n0, header.profile);
    let total_passes = zt.total_passes();
    let limit = opts.max_passes.unwrap_or(u32::MAX);
    let mut stats = Vec::new();
    let mut truncated_bytes = 0;
    while !r.is_empty() && zt.passes_done() < limit {
        let start = r.pos();
        let Ok(payload) = r.sized("frame: pass_unit") else {
            truncated_bytes = bytes.len() - start;
            break;
        };
        let n = zt.passes_done();
        if n >= total_passes {
            return decode_error(format!("frame: data after the last pass ({total_passes})"));
        }
        let unit = pass::read(payload, n, &header.plans)?;
        stats.push(zt.decode_pass(&unit)?);
    }
    let coefficients = zt.reconstruction();
    let mesh = reconstruct(&geometry, &header, &coefficients, opts.level);
    Ok(DecodedFrame {
        mesh,
        header,
        base,
        base_coding,
        base_bytes: base_unit.len(),
        passes: zt.passes_done(),
        total_passes,
        partial: zt.ended_partial(),
        geometry,
        coefficients,
        stats,
        truncated_bytes,
    })
}
