//! GLB carriage (spec §12): a sequence as one glTF 2.0 binary file that any viewer opens.
//!
//! Frame i becomes mesh i, node i and scene i; the default scene is frame 0's. The mesh is the
//! frame's decoded base mesh (float positions in output units, u32 indices), so a stock viewer
//! shows the coarse surface. Node i carries the extension
//!
//! ```json
//! "extensions": { "ZTMESH_zerotree": { "frame": 7, "header": 3, "base": 4, "passes": [5, 6, 7],
//!                                      "crc32": [h, b, p0, p1, p2] } }
//! ```
//!
//! whose numbers are buffer views holding the frame header (§7.2), the base-mesh unit (§7.3) and
//! the pass units (§7.4), and the CRC-32 of each of those views, in that order (version 2 of the
//! extension; version 1 had none). The extension is listed in `extensionsUsed`, not
//! `extensionsRequired`. Truncating passes means dropping trailing entries of `passes` and
//! `crc32`.
//!
//! A view that fails its CRC is damage, reported as `.ztm` chunk damage is (spec §11.5): the
//! header's or the base mesh's makes the frame undecodable, and a pass's drops it and the
//! passes after it, so the frame still decodes from the passes before.

use super::{DemuxedFrame, Demuxer, Muxer, SequenceInfo};
use crate::bitstream::{BaseMesh, FrameParts};
use crate::error::{Error, Result, decode_error};
use serde_json::{Value, json};
use std::collections::VecDeque;
use std::io::Write;

/// The extension's name.
pub const EXTENSION: &str = "ZTMESH_zerotree";

/// The extension's version: 2 adds `crc32` to each frame's node.
pub const VERSION: u32 = 2;

/// Most pass views a frame's node may list (spec §10): as many as a frame can have, frame
/// passes 0..=[`super::ztm::MAX_PASS_INDEX`]. (It was 25, the count before the tangential
/// delay, so a GLB the muxer wrote for a frame of 26 or more passes was refused on reading.)
pub const MAX_PASSES: usize = super::ztm::MAX_PASS_INDEX as usize + 1;

/// A frame's preview geometry: its decoded base mesh as glTF POSITION (f32, output units) and
/// indices (u32) bytes, the positions' bounds, and the counts. A base mesh with a coordinate
/// beyond float32's range has no preview: glTF positions are float32, and its infinities would
/// be written as JSON `null` bounds, which is not glTF.
struct Preview {
    positions: Vec<u8>,
    indices: Vec<u8>,
    lo: [f32; 3],
    hi: [f32; 3],
    vertices: usize,
    faces: usize,
}

impl Preview {
    fn of(parts: &FrameParts) -> Result<Preview> {
        let header = parts.parse_header()?;
        let base = BaseMesh::read(&parts.base, header.bitdepth)?;
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        let mut positions = Vec::with_capacity(base.positions.len() * 12);
        for p in &base.positions {
            for k in 0..3 {
                let v = (p[k] as f64 / header.scale + header.origin[k]) as f32;
                if !v.is_finite() {
                    return Err(Error::Limit(format!(
                        "glb: a base-mesh coordinate ({:e}) is beyond float32's range, which the carriage's preview positions are; write .ztm instead",
                        p[k] as f64 / header.scale + header.origin[k]
                    )));
                }
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
                positions.extend_from_slice(&v.to_le_bytes());
            }
        }
        let indices: Vec<u8> = base.faces.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        Ok(Preview { positions, indices, lo, hi, vertices: base.positions.len(), faces: base.faces.len() })
    }
}

/// Collects frames and writes the GLB at [`Muxer::finish`] (GLB needs its total size first).
pub struct GlbMuxer<W: Write> {
    out: Option<W>,
    seq: SequenceInfo,
    frames: Vec<(u32, FrameParts)>,
    /// Each frame's preview, built when the frame is written (a frame whose preview cannot be
    /// is refused then) and used by [`Muxer::finish`].
    previews: Vec<Preview>,
    /// The frame indices written: the next must be above them (§11.5).
    order: super::FrameOrder,
    /// The frames' unit bytes so far: a GLB that would pass its limit with them alone is
    /// refused at the frame that crosses it, not after the whole sequence was held.
    unit_bytes: u64,
    /// [`MAX_GLB_BYTES`] (smaller in the tests).
    limit: u64,
}

/// The most bytes a GLB can hold: its header's length field is a u32 (glTF 2.0 §4.4.3). A
/// longer sequence goes to `.ztm`, which has no such bound and needs no memory for it.
pub const MAX_GLB_BYTES: u64 = u32::MAX as u64;

fn too_long(bytes: u64, limit: u64) -> Error {
    Error::Limit(format!(
        "glb: the carriage would be {bytes} bytes, more than a GLB holds ({limit}); write .ztm instead"
    ))
}

impl<W: Write> GlbMuxer<W> {
    /// A muxer that writes the GLB to `out` at [`Muxer::finish`].
    pub fn new(out: W, seq: &SequenceInfo) -> Self {
        GlbMuxer {
            out: Some(out),
            seq: seq.clone(),
            frames: Vec::new(),
            previews: Vec::new(),
            order: Default::default(),
            unit_bytes: 0,
            limit: MAX_GLB_BYTES,
        }
    }
}

/// The GLB bytes for a sequence of frames; more than [`MAX_GLB_BYTES`] is an error.
pub fn build(seq: &SequenceInfo, frames: &[(u32, FrameParts)]) -> Result<Vec<u8>> {
    build_within(seq, frames, MAX_GLB_BYTES)
}

/// [`build`], refusing a GLB of more than `limit` bytes.
fn build_within(seq: &SequenceInfo, frames: &[(u32, FrameParts)], limit: u64) -> Result<Vec<u8>> {
    let previews = frames.iter().map(|(_, parts)| Preview::of(parts)).collect::<Result<Vec<_>>>()?;
    assemble(seq, frames, &previews, limit)
}

/// The GLB of `frames`, each with its preview, refusing more than `limit` bytes.
fn assemble(seq: &SequenceInfo, frames: &[(u32, FrameParts)], previews: &[Preview], limit: u64) -> Result<Vec<u8>> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<Value> = Vec::new();
    let mut view = |bin: &mut Vec<u8>, data: &[u8], target: Option<u32>| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        bin.extend_from_slice(data);
        views.push(v);
        views.len() - 1
    };
    let (mut accessors, mut meshes, mut nodes, mut scenes) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, ((index, parts), preview)) in frames.iter().zip(previews).enumerate() {
        let Preview { positions: pos, indices: idx, lo, hi, vertices, faces } = preview;
        let pv = view(&mut bin, pos, Some(34962));
        let iv = view(&mut bin, idx, Some(34963));
        let hv = view(&mut bin, &parts.header, None);
        let bv = view(&mut bin, &parts.base, None);
        let passes: Vec<usize> = parts.passes.iter().map(|p| view(&mut bin, p, None)).collect();
        let crcs: Vec<u32> = parts.units().map(crc32fast::hash).collect();
        accessors.push(
            json!({"bufferView": pv, "componentType": 5126, "count": vertices, "type": "VEC3", "min": lo, "max": hi}),
        );
        accessors.push(json!({"bufferView": iv, "componentType": 5125, "count": faces * 3, "type": "SCALAR"}));
        meshes.push(json!({"name": format!("frame {index} base mesh"), "primitives": [{"attributes": {"POSITION": 2 * i}, "indices": 2 * i + 1, "mode": 4}]}));
        nodes.push(json!({"name": format!("frame {index}"), "mesh": i,
            "extensions": {EXTENSION: {"frame": index, "header": hv, "base": bv, "passes": passes, "crc32": crcs}}}));
        scenes.push(json!({"name": format!("frame {index}"), "nodes": [i]}));
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "ztmesh"},
        "extensionsUsed": [EXTENSION],
        "extensions": {EXTENSION: {"version": VERSION, "frame_count": seq.frame_count, "fps": [seq.fps_num, seq.fps_den],
            "profile": seq.profile, "levels": seq.levels, "bitdepth": seq.bitdepth, "frame_mode": seq.frame_mode, "qp": seq.qp}},
        "scene": 0,
        "scenes": scenes,
        "nodes": nodes,
        "meshes": meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let json = doc.to_string().into_bytes();
    let total = crate::mesh::gltf::glb_len(json.len(), bin.len());
    if total > limit {
        return Err(too_long(total, limit));
    }
    Ok(crate::mesh::gltf::glb_container(json, bin))
}

impl<W: Write> Muxer for GlbMuxer<W> {
    fn write_frame(&mut self, index: u32, frame: &FrameParts) -> Result<()> {
        self.order.admit_to_write(index)?;
        self.unit_bytes += frame.units().map(|u| u.len() as u64).sum::<u64>();
        if self.unit_bytes > self.limit {
            return Err(too_long(self.unit_bytes, self.limit));
        }
        // Built now, so that a frame whose preview cannot be is refused at its frame.
        let preview = Preview::of(frame).map_err(|e| e.during(format!("frame {index}")))?;
        self.frames.push((index, frame.clone()));
        self.previews.push(preview);
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        let Some(mut out) = self.out.take() else { return Ok(()) };
        let bytes = assemble(&self.seq, &self.frames, &self.previews, self.limit)?;
        out.write_all(&bytes).and_then(|_| out.flush()).map_err(|e| Error::io("<glb output>", e))
    }
}

/// Whether `bytes` are a ztmesh GLB (a GLB whose JSON has the [`EXTENSION`] object), as
/// opposed to a plain glTF mesh, which shares the container and the `.glb` extension.
pub fn is_ztmesh(bytes: &[u8]) -> bool {
    let Ok((json, _)) = crate::mesh::gltf::split_glb(bytes) else { return false };
    serde_json::from_slice::<Value>(json).is_ok_and(|doc| doc.pointer(&format!("/extensions/{EXTENSION}")).is_some())
}

/// Reads the frames of a ztmesh GLB.
pub struct GlbDemuxer {
    seq: Option<SequenceInfo>,
    frames: VecDeque<DemuxedFrame>,
    /// Frame indices that do not increase from node to node (§11.5's rule, as in `.ztm`).
    issues: Vec<String>,
}

impl GlbDemuxer {
    /// Parses a whole GLB; one that is not a ztmesh GLB is an error.
    pub fn new(bytes: &[u8]) -> Result<GlbDemuxer> {
        let (json, bin) = crate::mesh::gltf::split_glb(bytes).map_err(|e| Error::Decode(e.what))?;
        let bin = bin.unwrap_or(&[]);
        let doc: Value = serde_json::from_slice(json).map_err(|e| Error::Decode(format!("glb: {e}")))?;
        let Some(ext) = doc.pointer(&format!("/extensions/{EXTENSION}")) else {
            return decode_error(format!("glb: no {EXTENSION} extension: a plain glTF file, not a ztmesh stream"));
        };
        let u8_of = |k: &str| ext.get(k).and_then(Value::as_u64).unwrap_or(0).min(255) as u8;
        let u32_of = |v: Option<&Value>| v.and_then(Value::as_u64).unwrap_or(0).min(u32::MAX as u64) as u32;
        let seq = SequenceInfo {
            frame_count: u32_of(ext.get("frame_count")),
            fps_num: u32_of(ext.pointer("/fps/0")),
            fps_den: u32_of(ext.pointer("/fps/1")),
            profile: u8_of("profile"),
            levels: u8_of("levels"),
            bitdepth: u8_of("bitdepth"),
            frame_mode: u8_of("frame_mode"),
            qp: ext
                .get("qp")
                .and_then(Value::as_array)
                .map_or(Vec::new(), |a| a.iter().take(3).map(|q| q.as_u64().unwrap_or(0).min(255) as u8).collect()),
        };
        let views = Views::of(&doc, bin);
        let slice = |i: &Value| views.get(i);
        let mut frames: VecDeque<DemuxedFrame> = VecDeque::new();
        let mut order_issues = Vec::new();
        for (n, node) in doc.get("nodes").and_then(Value::as_array).into_iter().flatten().enumerate() {
            let Some(e) = node.pointer(&format!("/extensions/{EXTENSION}")) else { continue };
            let index = u32_of(e.get("frame"));
            if let Some(last) = frames.back().map(|f| f.index).filter(|&l| index <= l) {
                order_issues
                    .push(format!("frame {index} follows frame {last}: frame indices do not increase (node {n})"));
            }
            let mut issues = Vec::new();
            let has_crcs = e.get("crc32").is_some();
            let parts = (|| -> std::result::Result<(FrameParts, Option<Vec<u32>>), String> {
                let header = slice(e.get("header").ok_or("no header view")?)?;
                let base = slice(e.get("base").ok_or("no base view")?)?;
                let passes = e.get("passes").and_then(Value::as_array).ok_or("no passes list")?;
                if passes.len() > MAX_PASSES {
                    return Err(format!("{} passes (at most {MAX_PASSES})", passes.len()));
                }
                let passes = passes.iter().map(&slice).collect::<std::result::Result<Vec<_>, _>>()?;
                let crcs = e.get("crc32").map(|v| crc_list(v, 2 + passes.len())).transpose()?;
                Ok((FrameParts { header, base, passes }, crcs))
            })();
            let (parts, declared) = match parts {
                Ok((p, crcs)) => {
                    let n = p.passes.len() as u32;
                    let parts = match crcs {
                        Some(c) => checked_parts(p, &c, index, &mut issues),
                        None => Some(p),
                    };
                    (parts, Some(n))
                }
                Err(what) => {
                    issues.push(format!("frame {index} (node {n}): {what}"));
                    (None, None)
                }
            };
            frames.push_back(DemuxedFrame {
                index,
                parts,
                declared_passes: declared,
                issues,
                rate: None,
                checked: has_crcs,
            });
        }
        Ok(GlbDemuxer { seq: Some(seq), frames, issues: order_issues })
    }
}

/// A GLB document's buffer views, read out of its BIN chunk.
struct Views<'a> {
    views: Vec<Value>,
    bin: &'a [u8],
}

impl<'a> Views<'a> {
    fn of(doc: &Value, bin: &'a [u8]) -> Views<'a> {
        Views { views: doc.get("bufferViews").and_then(Value::as_array).cloned().unwrap_or_default(), bin }
    }

    /// The bytes of view `i` (a JSON number).
    fn get(&self, i: &Value) -> std::result::Result<Vec<u8>, String> {
        let i = i.as_u64().ok_or("buffer view index is not a number")? as usize;
        let v = self.views.get(i).ok_or(format!("buffer view {i} missing"))?;
        let off = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let len = v.get("byteLength").and_then(Value::as_u64).ok_or("buffer view without byteLength")? as usize;
        let end = off.checked_add(len).ok_or("buffer view overflows")?;
        self.bin.get(off..end).map(|s| s.to_vec()).ok_or(format!("buffer view {i} outside the BIN chunk"))
    }
}

/// What is wrong with each frame's preview geometry: the base mesh that plain glTF viewers
/// show (spec §12). Decoders never read it, so no CRC covers it; instead it must be exactly
/// what [`build`] writes for the frame's header and base views, which this recomputes (so it
/// also finds a preview that was edited to show something the stream does not hold). Frames
/// whose header or base mesh cannot be read are left to the demuxer, which reports them.
pub fn preview_issues(bytes: &[u8]) -> Result<Vec<(u32, String)>> {
    let (json, bin) = crate::mesh::gltf::split_glb(bytes).map_err(|e| Error::Decode(e.what))?;
    let doc: Value = serde_json::from_slice(json).map_err(|e| Error::Decode(format!("glb: {e}")))?;
    let views = Views::of(&doc, bin.unwrap_or(&[]));
    let mut out = Vec::new();
    for node in doc.get("nodes").and_then(Value::as_array).into_iter().flatten() {
        let Some(e) = node.pointer(&format!("/extensions/{EXTENSION}")) else { continue };
        let index = e.get("frame").and_then(Value::as_u64).unwrap_or(0).min(u32::MAX as u64) as u32;
        let coded = (|| {
            let header = views.get(e.get("header")?).ok()?;
            let base = views.get(e.get("base")?).ok()?;
            Preview::of(&FrameParts { header, base, passes: Vec::new() }).ok()
        })();
        let Some(want) = coded else { continue };
        let accessor = |path: &str| -> std::result::Result<(Vec<u8>, u64, u64), String> {
            let mesh = node.get("mesh").ok_or("the node has no mesh")?;
            let m = doc.pointer(&format!("/meshes/{}", mesh.as_u64().ok_or("mesh index is not a number")?));
            let a = m.and_then(|m| m.pointer(&format!("/primitives/0/{path}"))).ok_or(format!("no {path}"))?;
            let a = doc.pointer(&format!("/accessors/{}", a.as_u64().ok_or("accessor index is not a number")?));
            let a = a.ok_or("accessor missing")?;
            if a.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) != 0 {
                return Err("an accessor byteOffset".into());
            }
            let bytes = views.get(a.get("bufferView").ok_or("accessor without a buffer view")?)?;
            let field = |k: &str| a.get(k).and_then(Value::as_u64).unwrap_or(u64::MAX);
            Ok((bytes, field("count"), field("componentType")))
        };
        let checks = [
            ("attributes/POSITION", "positions", want.positions, want.vertices as u64, 5126),
            ("indices", "indices", want.indices, want.faces as u64 * 3, 5125),
        ];
        for (path, what, bytes, count, component) in checks {
            let problem = match accessor(path) {
                Err(e) => Some(e),
                Ok(got) if got != (bytes, count, component) => Some(format!("its {what} differ")),
                Ok(_) => None,
            };
            if let Some(p) = problem {
                out.push((
                    index,
                    format!(
                        "frame {index}: the preview geometry (the base mesh plain viewers show) is not the coded base mesh: {p}"
                    ),
                ));
            }
        }
    }
    Ok(out)
}

/// A node's `crc32` list: `len` numbers, each a u32.
fn crc_list(v: &Value, len: usize) -> std::result::Result<Vec<u32>, String> {
    let list = v.as_array().ok_or("crc32 is not a list")?;
    if list.len() != len {
        return Err(format!("crc32 lists {} CRCs for {len} views", list.len()));
    }
    list.iter()
        .map(|c| c.as_u64().and_then(|c| u32::try_from(c).ok()).ok_or_else(|| format!("crc32 entry {c} is not a u32")))
        .collect()
}

/// The frame's views checked against their CRCs (header, base, passes): `None` when the header
/// or the base mesh fails; otherwise the passes before the first that fails.
fn checked_parts(mut p: FrameParts, crcs: &[u32], index: u32, issues: &mut Vec<String>) -> Option<FrameParts> {
    for (what, view, crc) in [("frame header", &p.header, crcs[0]), ("base mesh", &p.base, crcs[1])] {
        if crc32fast::hash(view) != crc {
            issues.push(format!("frame {index}: {what} view fails its CRC-32: the frame cannot be decoded"));
            return None;
        }
    }
    if let Some(k) = p.passes.iter().zip(&crcs[2..]).position(|(v, &c)| crc32fast::hash(v) != c) {
        issues
            .push(format!("frame {index}: pass {k} view fails its CRC-32: passes {k}..{} dropped", p.passes.len() - 1));
        p.passes.truncate(k);
    }
    Some(p)
}

impl Demuxer for GlbDemuxer {
    fn sequence(&self) -> Option<&SequenceInfo> {
        self.seq.as_ref()
    }

    fn next_frame(&mut self) -> Result<Option<DemuxedFrame>> {
        Ok(self.frames.pop_front())
    }

    fn stream_issues(&self) -> &[String] {
        &self.issues
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::sequence::{SharedBuf, sequence_info};

    fn frame() -> FrameParts {
        let cfg = crate::EncoderConfig { levels: 1, ..Default::default() };
        FrameParts::split(&crate::encode_frame(&crate::mesh::synth::blob(2, 0.0), &cfg).unwrap().bytes).unwrap()
    }

    /// A GLB is at most 4 GiB (its length field is a u32): the muxer refuses the frame whose
    /// units alone cross its limit, before holding more, and the whole carriage where its
    /// previews and JSON take it over. (The length was written modulo 2^32 before.)
    #[test]
    fn a_carriage_longer_than_a_glb_holds_is_refused() {
        assert_eq!(crate::mesh::gltf::glb_len(5, 0), 12 + 8 + 8);
        assert_eq!(crate::mesh::gltf::glb_len(u32::MAX as usize - 36, 8), 1 << 32, "JSON padded to 4, BIN too");
        let f = frame();
        let seq = sequence_info(&crate::EncoderConfig::default(), 3, (30, 1));
        let exact = build(&seq, &[(0, f.clone())]).unwrap().len() as u64;
        assert_eq!(
            u32::from_le_bytes(build(&seq, &[(0, f.clone())]).unwrap()[8..12].try_into().unwrap()) as u64,
            exact
        );
        assert!(build_within(&seq, &[(0, f.clone())], exact).is_ok());
        let e = build_within(&seq, &[(0, f.clone())], exact - 1).unwrap_err().to_string();
        assert!(e.contains("more than a GLB holds") && e.contains(".ztm"), "{e}");
        let units: u64 = f.units().map(|u| u.len() as u64).sum();
        let mut m = GlbMuxer::new(SharedBuf::default(), &seq);
        m.limit = 2 * units + units / 2;
        m.write_frame(0, &f).unwrap();
        m.write_frame(1, &f).unwrap();
        assert!(m.write_frame(2, &f).unwrap_err().to_string().contains("more than a GLB holds"));
        assert_eq!(m.frames.len(), 2, "the frame over the limit is not held");
    }

    /// A frame whose base mesh leaves float32's range is refused by name when it is written
    /// (its preview bounds were JSON `null`s, which no glTF reader takes), and `.ztm` takes it.
    #[test]
    fn a_base_beyond_float32_is_refused_at_its_frame() {
        let mut m = crate::mesh::synth::blob(2, 0.0);
        for p in &mut m.positions {
            *p *= 1e300;
        }
        let cfg = crate::EncoderConfig { levels: 1, ..Default::default() };
        let huge = FrameParts::split(&crate::encode_frame(&m, &cfg).unwrap().bytes).unwrap();
        let seq = sequence_info(&crate::EncoderConfig::default(), 2, (30, 1));
        let mut glb = GlbMuxer::new(SharedBuf::default(), &seq);
        glb.write_frame(0, &frame()).unwrap();
        let e = glb.write_frame(1, &huge).unwrap_err().to_string();
        assert!(e.contains("frame 1") && e.contains("float32") && e.contains(".ztm"), "{e}");
        assert_eq!(glb.frames.len(), 1);
        let mut ztm = crate::container::ztm::ZtmMuxer::new(SharedBuf::default(), &seq, true).unwrap();
        ztm.write_frame(0, &huge).unwrap();
    }

    /// The GLB muxer refuses a frame index that does not increase, and the demuxer tells one
    /// that a carriage holds (written here past the muxer) as a stream issue.
    #[test]
    fn frame_indices_must_increase() {
        let f = frame();
        let seq = sequence_info(&crate::EncoderConfig::default(), 2, (30, 1));
        let mut m = GlbMuxer::new(SharedBuf::default(), &seq);
        m.write_frame(5, &f).unwrap();
        assert!(m.write_frame(5, &f).unwrap_err().to_string().contains("must increase"));
        let glb = build(&seq, &[(5, f.clone()), (2, f)]).unwrap();
        let d = GlbDemuxer::new(&glb).unwrap();
        assert_eq!(d.frames.iter().map(|f| f.index).collect::<Vec<_>>(), [5, 2]);
        assert_eq!(d.stream_issues().len(), 1);
        assert!(d.stream_issues()[0].starts_with("frame 2 follows frame 5"), "{:?}", d.stream_issues());
    }
}
