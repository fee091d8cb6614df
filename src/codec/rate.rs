//! Rate control: pick each frame's QP and truncation point for a byte budget or a quality target.
//!
//! The front end (clean, decimate, fit, displace) does not depend on the QP, so it runs once.
//! Then, for candidate QPs, the zerotree encoder runs pass by pass; after each pass the encoder
//! knows the frame's container bytes so far and its own reconstruction, whose distance to the
//! front end's target points (the subdivided surface plus the unquantized displacements) gives a
//! fast PSNR estimate. Candidates are every 4th QP over [0, 51], then the neighbours of the best
//! one, so 19 zerotree runs at most.
//!
//! - [`RateTarget::Bytes`]: the candidate with the best estimate among those whose frame fits
//!   (container bytes, as `truncate --bytes-per-frame` counts them). When nothing fits, the
//!   smallest frame there is (the coarsest QP, base mesh only) and `met` is false.
//! - [`RateTarget::D1Psnr`]: the smallest frame whose D1 PSNR against the input reaches the
//!   target, measured with the given metric (`eval`'s, by default grid sampling). The estimate
//!   alone is blind to the front end's own error (the target points are not the input surface),
//!   so the finest candidate is measured first: its D1 is the ceiling, and the front end's error
//!   implied by it is added to every estimate (`mse ≈ mse_front_end + mse_quantization`). A
//!   target above the ceiling gets the finest candidate, not met. Otherwise the candidate the
//!   corrected estimate picks is measured, and while it falls short the next larger one is
//!   (at most [`MAX_CHECKS`] measurements in all).
//!
//! The result is a normal frame; what was asked and what was reached travel beside it in the
//! container as a RATE_CONTROL chunk (spec §11.3), which `info` shows.

use super::encode::{
    EncodedFrame, EncoderConfig, encode_analysis, lifted_displacements, quantized, remesh_stage, wavelet_stage,
};
use super::reconstruct;
use crate::bitstream::{FrameParts, pass};
use crate::container::truncate::frame_bytes;
use crate::container::{RateNote, RateTarget};
use crate::error::{Result, config_error};
use crate::mesh::Mesh;
use crate::metrics::{self, MetricsConfig};
use crate::zerotree::ZerotreeEncoder;

/// Real D1 measurements allowed per frame for a PSNR target.
pub const MAX_CHECKS: usize = 4;

/// One (QP, passes) candidate.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    qp: i32,
    passes: usize,
    bytes: u64,
    /// Estimated PSNR, once the closure `to_psnr` in [`encode_to_target`] has converted it: the runs store
    /// the quantization MSE here first.
    estimate: f64,
}

/// Checks a rate target before any frame is coded: at least one byte, or a positive finite
/// PSNR.
pub fn validate_target(target: RateTarget) -> Result<()> {
    match target {
        RateTarget::Bytes(0) => config_error("target bytes must be at least 1"),
        RateTarget::D1Psnr(p) if !p.is_finite() || p <= 0.0 => {
            config_error(format!("target PSNR {p} dB is not a positive finite number"))
        }
        _ => Ok(()),
    }
}

/// Encodes frame `index` of a sequence to `target`; `cfg.qp` and `cfg.max_passes` are replaced
/// by the choice. Returns the frame and the note saying how close it landed.
pub fn encode_to_target(
    mesh: &Mesh,
    cfg: &EncoderConfig,
    target: RateTarget,
    index: u32,
    metrics_cfg: &MetricsConfig,
) -> Result<(EncodedFrame, RateNote)> {
    validate_target(target)?;
    let remeshed = remesh_stage(mesh, cfg)?;
    let peak = mesh.bounds().map_or(1.0, |(lo, hi)| (hi - lo).max_element().max(f64::MIN_POSITIVE));
    let scale = remeshed.grid.scale;
    // Target points, grid units: where an infinitely fine quantizer would put every vertex.
    let targets: Vec<glam::DVec3> =
        remeshed.geometry.positions.iter().zip(&remeshed.displacements).map(|(p, d)| *p + *d).collect();
    // Local frame and lifting do not depend on the QP: once for every candidate.
    let lifted = lifted_displacements(&remeshed, cfg);
    let mut cands: Vec<Candidate> = Vec::new();
    let mut tried = [false; 52];
    let mut run = |qp: i32, cands: &mut Vec<Candidate>| -> Result<()> {
        if !(0..=51).contains(&qp) || tried[qp as usize] {
            return Ok(());
        }
        tried[qp as usize] = true;
        let (header, coefficients) = quantized(&remeshed, &lifted, &EncoderConfig { qp: [qp; 3], ..cfg.clone() })?;
        let geometry = &remeshed.geometry;
        let mut bytes = Vec::new();
        header.write(&mut bytes);
        let mut parts = FrameParts { header: bytes, base: remeshed.base_unit.clone(), passes: Vec::new() };
        let n0 = geometry.hierarchy.base_vertices();
        let mut zt =
            ZerotreeEncoder::with_plans(&geometry.tree, &coefficients, n0, header.profile, header.plans.clone());
        loop {
            let rec = reconstruct(geometry, &header, &zt.reconstruction(), None);
            let mse: f64 = (rec.positions.iter().zip(&targets))
                .map(|(r, t)| ((*r - header.origin) * scale - *t).length_squared())
                .sum::<f64>()
                / targets.len().max(1) as f64;
            let k = parts.passes.len();
            cands.push(Candidate {
                qp,
                passes: k,
                bytes: frame_bytes(index, &parts, k),
                estimate: mse / (scale * scale),
            });
            let Some((unit, _)) = zt.encode_pass() else { break };
            let mut payload = Vec::new();
            pass::write(&unit, &mut payload);
            parts.passes.push(payload);
        }
        Ok(())
    };
    for qp in (0..=51).step_by(4) {
        run(qp, &mut cands)?;
    }
    let encode = |c: &Candidate| -> Result<EncodedFrame> {
        let cfg_c = EncoderConfig { qp: [c.qp; 3], max_passes: Some(c.passes as u32), ..cfg.clone() };
        encode_analysis(wavelet_stage(remeshed.clone(), &cfg_c)?, cfg_c.max_passes)
    };
    // The front end's own error, from the finest candidate's real D1 (PSNR targets only).
    let mut ceiling = None;
    let mut front_mse = 0.0;
    if let RateTarget::D1Psnr(_) = target {
        let finest = *cands.iter().min_by(|a, b| a.estimate.total_cmp(&b.estimate)).expect("QP 0..51 ran");
        let enc = encode(&finest)?;
        let d1 = metrics::compare_with(mesh, &enc.reconstruction(), metrics_cfg, cfg.frame_threads)?.d1_psnr;
        front_mse = (3.0 * peak * peak / 10f64.powf(d1 / 10.0) - finest.estimate).max(0.0);
        ceiling = Some((finest, enc, d1));
    }
    let to_psnr = |mse: f64| metrics::psnr(mse + front_mse, peak);
    for c in &mut cands {
        c.estimate = to_psnr(c.estimate);
    }
    let pick = |cands: &[Candidate]| -> Option<Candidate> {
        match target {
            RateTarget::Bytes(n) => cands
                .iter()
                .filter(|c| c.bytes <= n)
                .max_by(|a, b| a.estimate.total_cmp(&b.estimate).then(b.bytes.cmp(&a.bytes)))
                .copied(),
            RateTarget::D1Psnr(p) => cands
                .iter()
                .filter(|c| c.estimate >= p)
                .min_by(|a, b| a.bytes.cmp(&b.bytes).then(b.estimate.total_cmp(&a.estimate)))
                .copied(),
        }
    };
    if let Some(best) = pick(&cands) {
        let before = cands.len();
        for d in [-3, -2, -1, 1, 2, 3] {
            run(best.qp + d, &mut cands)?;
        }
        for c in &mut cands[before..] {
            c.estimate = to_psnr(c.estimate);
        }
    }
    let smallest = *cands.iter().min_by_key(|c| c.bytes).expect("QP 0..51 ran");
    let note = |c: &Candidate, achieved: f64, met: bool| RateNote {
        target,
        achieved,
        qp: c.qp as u8,
        passes: c.passes as u32,
        met,
    };
    match target {
        RateTarget::Bytes(n) => {
            let (c, met) = match pick(&cands) {
                Some(c) => (c, true),
                None => (smallest, smallest.bytes <= n),
            };
            Ok((encode(&c)?, note(&c, c.bytes as f64, met)))
        }
        RateTarget::D1Psnr(p) => {
            let (finest, finest_enc, finest_d1) = ceiling.expect("measured above");
            if finest_d1 < p {
                // Out of reach at these settings (levels, base ratio, bit depth): the best there is.
                return Ok((finest_enc, note(&finest, finest_d1, false)));
            }
            // Candidates by size, from the estimate's pick upwards; the real metric decides.
            let mut order: Vec<Candidate> = cands.clone();
            order.sort_by(|a, b| a.bytes.cmp(&b.bytes).then(b.estimate.total_cmp(&a.estimate)));
            let start = pick(&cands)
                .and_then(|c| order.iter().position(|o| o.qp == c.qp && o.passes == c.passes))
                .unwrap_or(order.len() - 1);
            // One measurement went to the ceiling.
            let smaller = order[start..].iter().filter(|c| c.estimate >= p - 0.5 && c.bytes < finest.bytes);
            for c in smaller.take(MAX_CHECKS - 1) {
                let enc = encode(c)?;
                let d1 = metrics::compare_with(mesh, &enc.reconstruction(), metrics_cfg, cfg.frame_threads)?.d1_psnr;
                if d1 >= p {
                    return Ok((enc, note(c, d1, true)));
                }
            }
            // The finest candidate reaches the target (checked first).
            Ok((finest_enc, note(&finest, finest_d1, true)))
        }
    }
}

/// The byte size the note's frame has in a `.ztm` (for checks and reports).
pub fn container_bytes(enc: &EncodedFrame, index: u32) -> Result<u64> {
    let parts = FrameParts::split(&enc.bytes)?;
    Ok(frame_bytes(index, &parts, parts.passes.len()))
}
