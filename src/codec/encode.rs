//! The encoder: mesh → clean → base → subdivide → displace → frame → lift → quantize → passes.

use super::{Geometry, reconstruct};
use crate::bitstream::base::BaseCoding;
use crate::bitstream::{BaseMesh, FrameHeader, pass, put_uv};
use crate::error::{Result, config_error};
use crate::mesh::{CleanReport, Mesh, clean};
use crate::quant::{Coefficients, check_qp, quantize};
use crate::remesh::bvh::Bvh;
use crate::remesh::displace::{DisplaceStats, displacements_with};
use crate::remesh::{BaseTarget, DisplacementMethod, FitConfig, FitReport, GridTransform, decimate, fit};
use crate::wavelet::{DisplacementFrame, lifting};
use crate::zerotree::{PassStats, Profile, ZerotreeEncoder};
use std::time::Instant;

/// Encoder settings. `Default` gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct EncoderConfig {
    /// Subdivision levels L, in [0, 6]. Default: 3.
    pub levels: u8,
    /// Position bit depth, in [6, 16]. Default: 12.
    pub bitdepth: u8,
    /// QP per component (normal/tangent/bitangent or x/y/z), in [0, 51]. Default: 16 each.
    pub qp: [i32; 3],
    /// Base-mesh size. Default: 6% of the input faces.
    pub base: BaseTarget,
    /// Stop after this many passes. Default: all (lossless w.r.t. the quantized coefficients).
    pub max_passes: Option<u32>,
    /// Lifting update weight u in [0, 1]; 0 disables the update step. Default: 0.125 (V-DMC).
    pub update_weight: f32,
    /// Displacement coordinates. Default: local.
    pub frame: DisplacementFrame,
    /// In the local frame with profile `ctx`: how many passes the tangent and bitangent
    /// components run behind the normal one (spec §8.1 `delay`), 0..=7. A stream cut after a
    /// pass then holds them 2^N times coarser than the normal component, which spends the early
    /// passes where D1/D2 PSNR gains most: a tangential error moves a vertex along the surface.
    /// The lossless point is the same. Default: [`DEFAULT_TANGENT_DELAY`].
    pub tangent_delay: u8,
    /// The zerotree profile. Default: `ctx`.
    pub profile: Profile,
    /// Base-mesh fitting (encoder only). Default: [`FitConfig::default`].
    pub fit: FitConfig,
    /// How subdivided vertices find the input surface (encoder only). Default: along the normal.
    pub displacement: DisplacementMethod,
    /// Threads that one frame's surface queries (fitting and displacements) may use
    /// ([`crate::remesh::displace::displacements_with`]); 0 is taken as 1. With more than one,
    /// the input's BVH is also built beside the decimation, and rate control measures D1's two
    /// directions at once ([`crate::metrics::compare_with`]). The output is the
    /// same for any number. Default: 1, as the speed goals are measured and as frames coded in
    /// parallel want it; the CLI's `encode` gives a lone mesh every core.
    pub frame_threads: usize,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        EncoderConfig {
            levels: 3,
            bitdepth: 12,
            qp: [16; 3],
            base: BaseTarget::default(),
            max_passes: None,
            update_weight: lifting::DEFAULT_UPDATE_WEIGHT,
            frame: DisplacementFrame::default(),
            tangent_delay: DEFAULT_TANGENT_DELAY,
            profile: Profile::default(),
            fit: FitConfig::default(),
            displacement: DisplacementMethod::default(),
            frame_threads: 1,
        }
    }
}

/// The default [`EncoderConfig::tangent_delay`]: of delays 0..4, 2 gave the best sum of the
/// BD-rates of the four pass-by-pass curves against the HEVC anchor (README, "Pass-by-pass").
pub const DEFAULT_TANGENT_DELAY: u8 = 2;

impl EncoderConfig {
    /// Each coded component's pass delay (spec §8.1): the tangential ones of a local frame in
    /// `ctx` by [`EncoderConfig::tangent_delay`], none otherwise.
    pub fn pass_delays(&self) -> [u8; 3] {
        match (self.frame, self.profile) {
            (DisplacementFrame::Local, Profile::Ctx) => [0, self.tangent_delay, self.tangent_delay],
            _ => [0; 3],
        }
    }

    /// Checks every setting against its range, with an error that names it.
    pub fn validate(&self) -> Result<()> {
        if self.levels > crate::limits::MAX_LEVELS {
            return config_error(format!("levels {} is outside [0, {}]", self.levels, crate::limits::MAX_LEVELS));
        }
        if !crate::limits::BITDEPTH_RANGE.contains(&self.bitdepth) {
            return config_error(format!("bit depth {} is outside {:?}", self.bitdepth, crate::limits::BITDEPTH_RANGE));
        }
        for &q in &self.qp {
            check_qp(q)?;
        }
        if self.tangent_delay > crate::limits::MAX_PASS_DELAY {
            return config_error(format!(
                "tangent delay {} is outside [0, {}]",
                self.tangent_delay,
                crate::limits::MAX_PASS_DELAY
            ));
        }
        if !(0.0..=1.0).contains(&self.update_weight) {
            return config_error(format!("update weight {} is outside [0, 1]", self.update_weight));
        }
        // Checked per frame too, but a command or daemon should refuse it before any frame.
        self.base.validate()
    }
}

/// What the encoder did, for logs and `info`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EncodeReport {
    /// What cleaning the input welded, split and dropped.
    pub clean: CleanReport,
    /// The input mesh's vertex count, before cleaning.
    pub input_vertices: usize,
    /// The input mesh's face count, before cleaning.
    pub input_faces: usize,
    /// The base mesh's vertex count.
    pub base_vertices: usize,
    /// The base mesh's face count.
    pub base_faces: usize,
    /// How the base-mesh unit was coded (raw is the fallback for meshes the cut-border coder
    /// does not take).
    pub base_coding: Option<BaseCoding>,
    /// Vertices of the subdivided mesh at the finest level.
    pub subdivided_vertices: usize,
    /// Base-mesh fitting, when on.
    pub fit: Option<FitReport>,
    /// Which rule displaced how many vertices.
    pub displace: DisplaceStats,
    /// Milliseconds in the front end (clean, decimate, fit, subdivide, displace, lift, quantize).
    pub front_end_ms: f64,
    /// Milliseconds in zerotree coding.
    pub zerotree_ms: f64,
}

/// The front end's result: everything up to the quantized coefficients.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The frame header the passes will be written under.
    pub header: FrameHeader,
    /// The base mesh as the decoder decodes it (the displacements are measured from it).
    pub base: BaseMesh,
    /// The coded base-mesh unit that decodes to `base`.
    pub base_unit: Vec<u8>,
    /// The base mesh's hierarchy, trees and frames.
    pub geometry: Geometry,
    /// The quantized coefficients, per component and vertex.
    pub coefficients: Coefficients,
    /// What the front end did.
    pub report: EncodeReport,
}

/// An encoded frame, with what the encoder knows about it.
#[derive(Clone, Debug)]
pub struct EncodedFrame {
    /// The coded frame (spec §7.1): header, base-mesh unit, pass units.
    pub bytes: Vec<u8>,
    /// Its frame header.
    pub header: FrameHeader,
    /// `pass_ends[k]`: the byte length of the frame cut after k passes (k = 0: no pass).
    pub pass_ends: Vec<usize>,
    /// The exact quantized coefficients, per component and vertex.
    pub coefficients: Coefficients,
    /// The coefficients as the decoder has them after these bytes (all of `coefficients` when
    /// every pass was coded); [`EncodedFrame::reconstruction`] builds the mesh from them.
    pub decoded: Coefficients,
    /// Per pass, per component.
    pub stats: Vec<Vec<PassStats>>,
    /// The base mesh's hierarchy, trees and frames.
    pub geometry: Geometry,
    /// The base mesh as the decoder decodes it.
    pub base: BaseMesh,
    /// What the encoder did.
    pub report: EncodeReport,
}

impl EncodedFrame {
    /// The decoder's output for these bytes, computed by the encoder. It is built on request
    /// (dequantization, inverse lifting and a mesh of the finest level, about a millisecond
    /// for a capture frame) because only rate control and checks need it, not a plain encode.
    pub fn reconstruction(&self) -> Mesh {
        reconstruct(&self.geometry, &self.header, &self.decoded, None)
    }

    /// The frame cut after `k` passes (all of them if k is larger).
    pub fn truncated(&self, k: usize) -> &[u8] {
        &self.bytes[..self.pass_ends[k.min(self.pass_ends.len() - 1)]]
    }
}

/// The remesh stage's result: the base mesh, its hierarchy and the raw displacements.
#[derive(Clone, Debug)]
pub struct Remeshed {
    /// The input's world-to-grid mapping.
    pub grid: GridTransform,
    /// The base mesh as the decoder decodes it.
    pub base: BaseMesh,
    /// The coded base-mesh unit that decodes to `base`.
    pub base_unit: Vec<u8>,
    /// The base mesh's hierarchy, trees and frames.
    pub geometry: Geometry,
    /// Displacements to the input surface, global coordinates, grid units, one per vertex.
    pub displacements: Vec<glam::DVec3>,
    /// What the stage did so far.
    pub report: EncodeReport,
    started: Instant,
}

/// The remesh stage: clean, fit the grid, decimate, fit the base to the input, quantize the base
/// (and continue from it as the decoder decodes it), subdivide, displace to the input surface.
pub fn remesh_stage(mesh: &Mesh, cfg: &EncoderConfig) -> Result<Remeshed> {
    cfg.validate()?;
    let started = Instant::now();
    let (input, clean_report) = clean(mesh, true)?;
    if input.faces.is_empty() {
        return Err(crate::Error::Mesh("no faces left after cleaning".into()));
    }
    let grid = GridTransform::fit(&input, cfg.bitdepth)?;
    // Decimation and the input's BVH both read only the cleaned input: with a second frame
    // thread the BVH is built beside the decimation (same result, ~5% of a frame's wall time).
    let (base_float, surface) = if cfg.frame_threads > 1 {
        let (base, bvh) = std::thread::scope(|s| {
            let bvh = s.spawn(|| Bvh::build(&grid.mesh_to_grid(&input)));
            (decimate(&input, cfg.base), bvh.join().expect("BVH build"))
        });
        (base?, bvh)
    } else {
        (decimate(&input, cfg.base)?, Bvh::build(&grid.mesh_to_grid(&input)))
    };
    let mut base_grid: Vec<glam::DVec3> = base_float.positions.iter().map(|&p| grid.to_grid(p)).collect();
    let mut fit_report = None;
    if cfg.fit.iterations > 0 && cfg.levels > 0 {
        let (fitted, r) =
            fit::fit_base(&base_grid, &base_float.faces, cfg.levels, &surface, cfg.fit, cfg.frame_threads)?;
        base_grid = fitted;
        fit_report = Some(r);
    }
    let base = BaseMesh {
        positions: base_grid.iter().map(|&g| grid.quantize_grid(g)).collect(),
        faces: base_float.faces.clone(),
    };
    // The decoder's base mesh is canonical (spec §7.3, §9.1): the cut-border coder renumbers
    // vertices and faces, so everything after this point works on the decoded base.
    let mut base_unit = Vec::new();
    let base_coding = base.write(cfg.bitdepth, &mut base_unit);
    let base = BaseMesh::read(&base_unit, cfg.bitdepth)?;
    let geometry = Geometry::build(&base, cfg.levels, cfg.frame)?;
    // The normal line of each vertex is the local frame's n (spec §9.7), so in the local frame a
    // normal displacement has no tangential part.
    let normals: Option<Vec<glam::DVec3>> = match (cfg.displacement, &geometry.frames) {
        (DisplacementMethod::Closest, _) => None,
        (DisplacementMethod::Normal, Some(f)) => Some(f.0.iter().map(|b| b[0]).collect()),
        (DisplacementMethod::Normal, None) => {
            let h = &geometry.hierarchy;
            let frames = crate::wavelet::LocalFrames::compute(&geometry.positions, h.faces.last().expect("level L"));
            Some(frames.0.iter().map(|b| b[0]).collect())
        }
    };
    let (displacements, displace_stats) =
        displacements_with(&surface, &geometry.positions, normals.as_deref(), cfg.displacement, cfg.frame_threads);
    let report = EncodeReport {
        clean: clean_report,
        input_vertices: input.positions.len(),
        input_faces: input.faces.len(),
        base_vertices: base.positions.len(),
        base_faces: base.faces.len(),
        base_coding: Some(base_coding),
        subdivided_vertices: geometry.hierarchy.total_vertices(),
        fit: fit_report,
        displace: displace_stats,
        front_end_ms: 0.0,
        zerotree_ms: 0.0,
    };
    Ok(Remeshed { grid, base, base_unit, geometry, displacements, report, started })
}

/// The wavelet stage: displacement frame, forward lifting, quantization.
pub fn wavelet_stage(r: Remeshed, cfg: &EncoderConfig) -> Result<Analysis> {
    let lifted = lifted_displacements(&r, cfg);
    let (header, coefficients) = quantized(&r, &lifted, cfg)?;
    let Remeshed { base, base_unit, geometry, mut report, started, .. } = r;
    report.front_end_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(Analysis { header, base, base_unit, geometry, coefficients, report })
}

/// The QP-independent half of [`wavelet_stage`]: the displacements in the coded frame (§9.7),
/// forward lifted (§9.8). Rate control computes it once for all its candidate QPs.
pub fn lifted_displacements(r: &Remeshed, cfg: &EncoderConfig) -> Vec<glam::DVec3> {
    let mut d = r.displacements.clone();
    if let Some(f) = &r.geometry.frames {
        f.to_local(cfg.frame, &mut d);
    }
    lifting::forward(&r.geometry.hierarchy, &mut d, cfg.update_weight as f64);
    d
}

/// The QP-dependent half of [`wavelet_stage`]: quantization (§9.6), the zerotree plans and the
/// frame header, for `cfg.qp`.
pub fn quantized(r: &Remeshed, lifted: &[glam::DVec3], cfg: &EncoderConfig) -> Result<(FrameHeader, Coefficients)> {
    let h = &r.geometry.hierarchy;
    let ncomp = cfg.frame.components();
    let coefficients = quantize(h, lifted, ncomp, cfg.bitdepth, &cfg.qp[..ncomp])?;
    let plans = crate::zerotree::plan_delayed(&coefficients, h.base_vertices(), cfg.profile, &cfg.pass_delays());
    let header = FrameHeader {
        profile: cfg.profile,
        levels: cfg.levels,
        bitdepth: cfg.bitdepth,
        frame: cfg.frame,
        update_weight: cfg.update_weight,
        origin: r.grid.origin,
        scale: r.grid.scale,
        qp: cfg.qp[..ncomp].to_vec(),
        plans,
    };
    Ok((header, coefficients))
}

/// Runs the front end: [`remesh_stage`] then [`wavelet_stage`].
pub fn analyze(mesh: &Mesh, cfg: &EncoderConfig) -> Result<Analysis> {
    wavelet_stage(remesh_stage(mesh, cfg)?, cfg)
}

/// Encodes one frame (spec §7.1).
pub fn encode_frame(mesh: &Mesh, cfg: &EncoderConfig) -> Result<EncodedFrame> {
    let a = analyze(mesh, cfg)?;
    encode_analysis(a, cfg.max_passes)
}

/// Codes an [`Analysis`] into a frame, up to `max_passes` passes.
pub fn encode_analysis(a: Analysis, max_passes: Option<u32>) -> Result<EncodedFrame> {
    let Analysis { header, base, base_unit: unit, geometry, coefficients, mut report } = a;
    let t0 = Instant::now();
    let mut bytes = Vec::new();
    header.write(&mut bytes);
    put_uv(&mut bytes, unit.len() as u64);
    bytes.extend_from_slice(&unit);
    let mut pass_ends = vec![bytes.len()];
    let mut stats = Vec::new();
    let mut zt = ZerotreeEncoder::with_plans(
        &geometry.tree,
        &coefficients,
        geometry.hierarchy.base_vertices(),
        header.profile,
        header.plans.clone(),
    );
    let limit = max_passes.unwrap_or(u32::MAX);
    while zt.passes_done() < limit {
        let Some((unit, s)) = zt.encode_pass() else { break };
        let mut payload = Vec::new();
        pass::write(&unit, &mut payload);
        put_uv(&mut bytes, payload.len() as u64);
        bytes.extend_from_slice(&payload);
        pass_ends.push(bytes.len());
        stats.push(s);
    }
    let decoded = zt.reconstruction();
    report.zerotree_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok(EncodedFrame { bytes, header, pass_ends, coefficients, decoded, stats, geometry, base, report })
}
