//! What `ztmesh info` and `ztmesh dump-coeffs` report about a frame.

use super::DecodedFrame;
use crate::io::npz::Array;
use crate::quant::Coefficients;
use crate::remesh::Hierarchy;
use crate::zerotree::{Profile, Symbol};
use serde_json::{Value, json};

/// Component names for a displacement frame mode.
pub fn component_names(mode: crate::wavelet::DisplacementFrame) -> &'static [&'static str] {
    match mode {
        crate::wavelet::DisplacementFrame::Global => &["x", "y", "z"],
        crate::wavelet::DisplacementFrame::Local => &["n", "t", "b"],
        crate::wavelet::DisplacementFrame::Normal => &["n"],
    }
}

/// The header fields and per-pass, per-component statistics of a decoded frame, as JSON.
pub fn describe(frame: &DecodedFrame, total_bytes: usize) -> Value {
    let h = &frame.header;
    let names = component_names(h.frame);
    let comps: Vec<Value> = h
        .plans
        .iter()
        .zip(&h.qp)
        .zip(names)
        .map(|((p, qp), name)| {
            // Where LoD 0 is: its own section in pass 0 (paper), inside the passes (ctx), or all 0.
            let lod0 = match (h.profile, p.lod0) {
                (_, true) => "section",
                (Profile::Ctx, false) if p.k0.is_some() => "in passes",
                _ => "zero",
            };
            json!({
                "name": name, "qp": qp, "lod0": lod0, "k0": p.k0, "t0": p.k0.map(|k| 1u32 << k),
                "first_pass": p.k0.map(|_| p.start), "delay": p.delay,
            })
        })
        .collect();
    let passes: Vec<Value> = frame
        .stats
        .iter()
        .enumerate()
        .map(|(n, comps)| {
            let per: Vec<Value> = comps
                .iter()
                .zip(names)
                .map(|(s, name)| {
                    json!({
                        "component": name,
                        "bytes": s.lod0_bytes + s.dominant_bytes + s.subordinate_bytes,
                        "lod0_bytes": s.lod0_bytes,
                        "dominant_bytes": s.dominant_bytes,
                        "subordinate_bytes": s.subordinate_bytes,
                        "pos": s.symbols[Symbol::Pos as usize],
                        "neg": s.symbols[Symbol::Neg as usize],
                        "ztr": s.symbols[Symbol::Ztr as usize],
                        "iz": s.symbols[Symbol::Iz as usize],
                        "refinement_bits": s.refinement_bits,
                        "rlgr": s.rlgr,
                    })
                })
                .collect();
            let partial = frame.partial && n + 1 == frame.stats.len();
            json!({"pass": n, "partial": partial, "components": per})
        })
        .collect();
    let hier = &frame.geometry.hierarchy;
    json!({
        "bytes": total_bytes,
        "profile": format!("{:?}", h.profile).to_lowercase(),
        "levels": h.levels,
        "bitdepth": h.bitdepth,
        "frame": format!("{:?}", h.frame).to_lowercase(),
        "update_weight": h.update_weight,
        "origin": h.origin.to_array(),
        "scale": h.scale,
        "base_vertices": frame.base.positions.len(),
        "base_faces": frame.base.faces.len(),
        "base_coding": match frame.base_coding {
            crate::bitstream::base::BaseCoding::Raw => "raw",
            crate::bitstream::base::BaseCoding::CutBorder => "cut-border",
        },
        "base_bytes": frame.base_bytes,
        "subdivided_vertices": hier.total_vertices(),
        "subdivided_faces": hier.faces.last().map_or(0, |f| f.len()),
        "components": comps,
        "passes_present": frame.passes,
        "passes_total": frame.total_passes,
        "last_pass_partial": frame.partial,
        "truncated_bytes": frame.truncated_bytes,
        "passes": passes,
    })
}

/// The arrays of a coefficient dump (keys documented in the README):
/// `lod0` (n0, C), `level{k}` (n_k, C), `level{k}_parents` (n_k, 2), `base_faces` (F0, 3),
/// `base_positions` (n0, 3), `qp` (C,). With one component (normal mode) the coefficient arrays
/// are 1-D, `(n,)`, as in the V-DMC TM anchor files.
pub fn coefficient_arrays(h: &Hierarchy, q: &Coefficients, base_positions: &[[u32; 3]], qp: &[i32]) -> Vec<Array> {
    let c = q.comps.len();
    let take = |range: std::ops::Range<usize>| -> (Vec<usize>, Vec<i32>) {
        let mut data = Vec::with_capacity(range.len() * c);
        for v in range.clone() {
            for comp in &q.comps {
                data.push(comp[v]);
            }
        }
        let shape = if c == 1 { vec![range.len()] } else { vec![range.len(), c] };
        (shape, data)
    };
    let mut out = Vec::new();
    let (shape, data) = take(0..h.base_vertices());
    out.push(Array::new("lod0", shape, data));
    for k in 1..=h.levels as usize {
        let range = h.level_range(k);
        let (shape, data) = take(range.clone());
        out.push(Array::new(format!("level{k}"), shape, data));
        let parents: Vec<i32> = range.clone().flat_map(|v| h.parent(v).map(|p| p as i32)).collect();
        out.push(Array::new(format!("level{k}_parents"), vec![range.len(), 2], parents));
    }
    let faces: Vec<i32> = h.faces[0].iter().flatten().map(|&v| v as i32).collect();
    out.push(Array::new("base_faces", vec![h.faces[0].len(), 3], faces));
    let pos: Vec<i32> = base_positions.iter().flatten().map(|&v| v as i32).collect();
    out.push(Array::new("base_positions", vec![base_positions.len(), 3], pos));
    out.push(Array::new("qp", vec![qp.len()], qp.to_vec()));
    out
}
