//! glTF 2.0: read `.gltf` (with embedded data URIs or external `.bin` files) and `.glb`; write GLB.
//!
//! Every triangle primitive (lists, strips and fans) of every mesh in the default scene is read,
//! with its node's world transform applied, and merged into one [`Mesh`]; point and line
//! primitives carry no surface and are passed over. A node whose transform mirrors (negative
//! determinant) has its triangles' winding reversed, as glTF §3.7.2.1 says, so that they face
//! out like the rest. Buffer, view and accessor extents are checked against the bytes actually
//! present before reading, so a lying file gives an error, not a panic.

use super::{Mesh, ParseError};
use glam::{DMat4, DVec3};
use std::path::Path;

fn err(what: impl Into<String>) -> ParseError {
    ParseError::new("json", what)
}

/// Parses glTF or GLB bytes. `base` resolves external buffer URIs (`None`: only GLB and data URIs).
pub fn parse(bytes: &[u8], base: Option<&Path>) -> Result<Mesh, ParseError> {
    // GLB framing is split here, with checked lengths: the gltf crate's own splitter underflows
    // on a header length below 12 (found by fuzzing).
    let (json, blob) = if bytes.starts_with(b"glTF") { split_glb(bytes)? } else { (bytes, None) };
    // The gltf crate's own validation indexes arrays with unchecked indices and its wrappers
    // unwrap unvalidated enums (both found by fuzzing), so parse without it and check every
    // index and enum this reader touches first.
    // JSON only: gltf's own from_slice would take a JSON chunk starting "glTF" for a GLB again
    // and reach the splitter that underflows.
    let root: gltf::json::Root = gltf::json::deserialize::from_slice(json).map_err(|e| err(format!("gltf: {e}")))?;
    check_document(&root)?;
    let doc = gltf::Document::from_json_without_validation(root);
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buf in doc.buffers() {
        let data = match buf.source() {
            gltf::buffer::Source::Bin => {
                blob.ok_or_else(|| err("gltf: buffer refers to a missing GLB BIN chunk"))?.to_vec()
            }
            gltf::buffer::Source::Uri(uri) => load_uri(uri, base)?,
        };
        if data.len() < buf.length() {
            return Err(err(format!(
                "gltf: buffer {} declares {} bytes but holds {}",
                buf.index(),
                buf.length(),
                data.len()
            )));
        }
        buffers.push(data);
    }
    let mut mesh = Mesh::default();
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(scene) => {
            let mut visits = 0;
            for node in scene.nodes() {
                walk(&node, DMat4::IDENTITY, &buffers, &mut mesh, 0, &mut visits)?;
            }
        }
        None => {
            for m in doc.meshes() {
                add_mesh(&m, DMat4::IDENTITY, &buffers, &mut mesh)?;
            }
        }
    }
    Ok(mesh)
}

/// Checks every index, enum and nesting this reader relies on (glTF 2.0 §3.x "index" rules).
fn check_document(root: &gltf::json::Root) -> Result<(), ParseError> {
    use gltf::json::accessor::{ComponentType, GenericComponentType, Type};
    use gltf::json::validation::Checked;
    let bad = |what: String| Err(err(format!("gltf: {what}")));
    let (na, nv, nb, nm, nn, ns) = (
        root.accessors.len(),
        root.buffer_views.len(),
        root.buffers.len(),
        root.meshes.len(),
        root.nodes.len(),
        root.scenes.len(),
    );
    if root.scene.is_some_and(|s| s.value() >= ns) {
        return bad("default scene out of range".into());
    }
    for (i, s) in root.scenes.iter().enumerate() {
        if s.nodes.iter().any(|n| n.value() >= nn) {
            return bad(format!("scene {i} names a missing node"));
        }
    }
    for (i, n) in root.nodes.iter().enumerate() {
        if n.mesh.is_some_and(|m| m.value() >= nm) || n.children.iter().flatten().any(|c| c.value() >= nn) {
            return bad(format!("node {i} names a missing mesh or child"));
        }
    }
    for (i, m) in root.meshes.iter().enumerate() {
        for p in &m.primitives {
            if !matches!(p.mode, Checked::Valid(_)) {
                return bad(format!("mesh {i}: invalid primitive mode"));
            }
            if p.attributes.values().chain(p.indices.iter()).any(|a| a.value() >= na) {
                return bad(format!("mesh {i} names a missing accessor"));
            }
            if let Some(a) = p.attributes.get(&Checked::Valid(gltf::Semantic::Positions)) {
                let acc = &root.accessors[a.value()];
                let f32_vec3 = matches!(acc.component_type, Checked::Valid(GenericComponentType(ComponentType::F32)))
                    && matches!(acc.type_, Checked::Valid(Type::Vec3));
                if !f32_vec3 {
                    return bad(format!("mesh {i}: POSITION must be float VEC3"));
                }
            }
            if let Some(a) = p.indices {
                let acc = &root.accessors[a.value()];
                let ok_type = matches!(
                    acc.component_type,
                    Checked::Valid(GenericComponentType(ComponentType::U8 | ComponentType::U16 | ComponentType::U32))
                );
                if !ok_type || !matches!(acc.type_, Checked::Valid(Type::Scalar)) {
                    return bad(format!("mesh {i}: indices must be unsigned SCALAR"));
                }
            }
        }
    }
    for (i, a) in root.accessors.iter().enumerate() {
        if a.buffer_view.is_some_and(|v| v.value() >= nv)
            || !matches!(a.component_type, Checked::Valid(_))
            || !matches!(a.type_, Checked::Valid(_))
        {
            return bad(format!("accessor {i} is invalid"));
        }
    }
    for (i, v) in root.buffer_views.iter().enumerate() {
        if v.buffer.value() >= nb {
            return bad(format!("buffer view {i} names a missing buffer"));
        }
    }
    Ok(())
}

/// Splits a GLB (glTF 2.0 §4.4) into its JSON chunk and optional BIN chunk.
pub(crate) fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), ParseError> {
    let at = |p: usize| ParseError::new(format!("byte {p}"), "gltf: truncated or inconsistent GLB container");
    let u32_at = |p: usize| -> Result<usize, ParseError> {
        bytes.get(p..p + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize).ok_or_else(|| at(p))
    };
    let version = u32_at(4)?;
    if version != 2 {
        return Err(ParseError::new("byte 4", format!("gltf: GLB version {version} (expected 2)")));
    }
    let total = u32_at(8)?.min(bytes.len());
    let mut pos = 12;
    let mut chunks: Vec<(&[u8], usize)> = Vec::new();
    while pos + 8 <= total {
        let len = u32_at(pos)?;
        let kind = u32_at(pos + 4)?;
        let end = (pos + 8).checked_add(len).ok_or_else(|| at(pos))?;
        chunks.push((bytes.get(pos + 8..end).ok_or_else(|| at(pos))?, kind));
        pos = end.next_multiple_of(4);
    }
    let json = match chunks.first() {
        Some(&(b, 0x4E4F_534A)) => b,
        _ => return Err(ParseError::new("byte 12", "gltf: the first GLB chunk is not JSON")),
    };
    let bin = chunks.get(1).filter(|c| c.1 == 0x004E_4942).map(|c| c.0);
    Ok((json, bin))
}

/// Most node visits while walking a scene: nodes may be shared, so paths can multiply.
const MAX_NODE_VISITS: usize = 1 << 16;
/// Most vertices read from one file (instancing can repeat a mesh many times).
const MAX_VERTICES: usize = 1 << 24;

fn walk(
    node: &gltf::Node,
    parent: DMat4,
    buffers: &[Vec<u8>],
    out: &mut Mesh,
    depth: usize,
    visits: &mut usize,
) -> Result<(), ParseError> {
    *visits += 1;
    if depth > 64 || *visits > MAX_NODE_VISITS {
        return Err(err("gltf: node hierarchy too deep or too large (cycle?)"));
    }
    let local = node.transform().matrix();
    let local = DMat4::from_cols_array_2d(&local.map(|c| c.map(|v| v as f64)));
    let world = parent * local;
    if let Some(m) = node.mesh() {
        add_mesh(&m, world, buffers, out)?;
    }
    for child in node.children() {
        walk(&child, world, buffers, out, depth + 1, visits)?;
    }
    Ok(())
}

fn check_accessor(acc: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<(), ParseError> {
    let view = acc.view().ok_or_else(|| err("gltf: sparse or view-less accessors are not supported"))?;
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem);
    let need = if acc.count() == 0 { 0 } else { (acc.count() - 1) as u128 * stride as u128 + elem as u128 };
    if acc.offset() as u128 + need > view.length() as u128 {
        return Err(err(format!("gltf: accessor {} overruns its buffer view", acc.index())));
    }
    let buf = &buffers[view.buffer().index()];
    if view.offset() as u128 + view.length() as u128 > buf.len() as u128 {
        return Err(err(format!("gltf: buffer view {} overruns its buffer", view.index())));
    }
    Ok(())
}

fn add_mesh(m: &gltf::Mesh, world: DMat4, buffers: &[Vec<u8>], out: &mut Mesh) -> Result<(), ParseError> {
    use gltf::mesh::Mode;
    let mirrored = world.determinant() < 0.0;
    for prim in m.primitives() {
        let mode = prim.mode();
        if matches!(mode, Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip) {
            continue;
        }
        let pos_acc = prim.get(&gltf::Semantic::Positions).ok_or_else(|| err("gltf: primitive without POSITION"))?;
        check_accessor(&pos_acc, buffers)?;
        let index_acc = prim.indices();
        if let Some(ix) = &index_acc {
            check_accessor(ix, buffers)?;
        }
        if out.positions.len() + pos_acc.count() > MAX_VERTICES {
            return Err(err(format!("gltf: more than {MAX_VERTICES} vertices")));
        }
        // An accessor of no elements is read here, not by the crate: its reader computes the
        // last element's end as `count − 1` strides, which underflows (a panic with debug
        // assertions, and in release a wrapped length that only happened to come out right).
        let index_count = index_acc.as_ref().map(|ix| ix.count());
        if pos_acc.count() == 0 {
            if index_count.is_some_and(|n| n > 0) {
                return Err(err("gltf: indices into a primitive with no vertices"));
            }
            continue;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
        let base = out.positions.len() as u32;
        let positions = reader.read_positions().ok_or_else(|| err("gltf: unreadable POSITION"))?;
        let mut n = 0u32;
        for p in positions {
            let p = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            out.positions.push(world.transform_point3(p));
            n += 1;
        }
        let indices: Vec<u32> = match index_count {
            None => (0..n).collect(),
            Some(0) => Vec::new(),
            // The accessor was checked against its view and buffer above; a reader that still
            // cannot read it must not be taken for a primitive without indices.
            Some(_) => reader.read_indices().ok_or_else(|| err("gltf: unreadable indices"))?.into_u32().collect(),
        };
        if let Some(&i) = indices.iter().find(|&&i| i >= n) {
            return Err(err(format!("gltf: index {i} out of range (primitive has {n} vertices)")));
        }
        let before = out.faces.len();
        triangles(mode, &indices, |t| out.faces.push(t.map(|i| base + i)))?;
        if mirrored {
            for f in &mut out.faces[before..] {
                f.swap(1, 2);
            }
        }
    }
    Ok(())
}

/// The triangles of a triangle-list, -strip or -fan primitive's vertex sequence `v` (glTF
/// §3.7.2.1): a list's `(v0, v1, v2), (v3, v4, v5), …`; a strip's `(v_i, v_{i+1+i%2},
/// v_{i+2−i%2})`, every second one flipped so that all wind the same way; a fan's `(v_{i+1},
/// v_{i+2}, v0)`. A strip's stitching triangles, with a repeated vertex, come out as they
/// are: cleaning drops them.
fn triangles(mode: gltf::mesh::Mode, v: &[u32], mut emit: impl FnMut([u32; 3])) -> Result<(), ParseError> {
    use gltf::mesh::Mode;
    match mode {
        Mode::Triangles => {
            if !v.len().is_multiple_of(3) {
                return Err(err("gltf: index count is not a multiple of 3"));
            }
            v.chunks_exact(3).for_each(|t| emit([t[0], t[1], t[2]]));
        }
        Mode::TriangleStrip => {
            for i in 0..v.len().saturating_sub(2) {
                emit([v[i], v[i + 1 + i % 2], v[i + 2 - i % 2]]);
            }
        }
        Mode::TriangleFan => {
            for i in 0..v.len().saturating_sub(2) {
                emit([v[i + 1], v[i + 2], v[0]]);
            }
        }
        _ => {}
    }
    Ok(())
}

fn load_uri(uri: &str, base: Option<&Path>) -> Result<Vec<u8>, ParseError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest.split_once(";base64,").ok_or_else(|| err("gltf: only base64 data URIs are supported"))?;
        return base64_decode(data).ok_or_else(|| err("gltf: bad base64 in data URI"));
    }
    let base = base.ok_or_else(|| err(format!("gltf: external buffer {uri:?} needs a file path")))?;
    if uri.contains("..") || uri.starts_with('/') || uri.contains(':') {
        return Err(err(format!("gltf: refusing buffer URI {uri:?} outside the file's folder")));
    }
    std::fs::read(base.join(uri)).map_err(|e| err(format!("gltf: buffer {uri:?}: {e}")))
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=' && !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let n = match chunk.len() {
            4 => 3,
            3 => 2,
            2 => 1,
            _ => return None,
        };
        out.extend_from_slice(&acc.to_be_bytes()[1..1 + n]);
    }
    Some(out)
}

/// The length of a GLB of a `json`-byte JSON chunk and a `bin`-byte BIN chunk (none if empty),
/// each padded to 4 bytes: the header's length field, which must fit a u32.
pub fn glb_len(json: usize, bin: usize) -> u64 {
    let pad = |n: usize| (n as u64).next_multiple_of(4);
    12 + 8 + pad(json) + if bin == 0 { 0 } else { 8 + pad(bin) }
}

/// Writes a GLB with one mesh, one node and f32 positions with u32 indices.
pub fn write_glb(mesh: &Mesh) -> Vec<u8> {
    if mesh.positions.is_empty() {
        // Nothing to store: a scene with no node (a buffer may not be empty, and without the
        // BIN chunk a declared one would be missing).
        let json = serde_json::json!({
            "asset": {"version": "2.0", "generator": "ztmesh"}, "scene": 0, "scenes": [{"nodes": []}]
        });
        return glb_container(json.to_string().into_bytes(), Vec::new());
    }
    let mut bin = Vec::with_capacity(mesh.positions.len() * 12 + mesh.faces.len() * 12);
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in &mesh.positions {
        for (k, c) in p.to_array().into_iter().enumerate() {
            let v = c as f32;
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let pos_len = bin.len();
    for f in &mesh.faces {
        for &i in f {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let idx_len = bin.len() - pos_len;
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "ztmesh"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962},
            {"buffer": 0, "byteOffset": pos_len, "byteLength": idx_len, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": mesh.positions.len(), "type": "VEC3",
             "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": mesh.faces.len() * 3, "type": "SCALAR"}
        ]
    });
    glb_container(json.to_string().into_bytes(), bin)
}

/// Frames a JSON chunk and a BIN chunk as GLB (glTF 2.0 §4.4), padding each to 4 bytes.
///
/// # Panics
///
/// If the GLB would be longer than its u32 length field holds ([`glb_len`] above
/// `u32::MAX`): callers check first, as the carriage's muxer and [`super::save`] do.
pub fn glb_container(mut json: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    let total = glb_len(json.len(), bin.len());
    assert!(total <= u32::MAX as u64, "glb: {total} bytes do not fit a GLB's length field");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = total as usize;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_glb_round_trip() {
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::new(0.5, 2.0, -1.0)], vec![[0, 1, 2]]);
        assert_eq!(parse(&write_glb(&m), None).unwrap(), m);
    }

    #[test]
    fn verify_base64() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGk").unwrap(), b"hi");
    }

    #[test]
    fn verify_gltf_with_data_uri_and_node_transform() {
        let mut bin = Vec::new();
        for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        let uri = format!("data:application/octet-stream;base64,{}", {
            // Minimal base64 encoder for the test.
            const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
            let mut s = String::new();
            for c in bin.chunks(3) {
                let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
                for i in 0..=c.len() {
                    s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
                }
            }
            s
        });
        let json = serde_json::json!({
            "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "translation": [10.0, 0.0, 0.0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "buffers": [{"byteLength": 36, "uri": uri}],
            "bufferViews": [{"buffer": 0, "byteLength": 36}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                           "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}]
        });
        let m = parse(json.to_string().as_bytes(), None).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2]]);
        assert_eq!(m.positions[1], DVec3::new(11.0, 0.0, 0.0));
    }

    /// A square as a strip and as a fan, a mirrored node, and a line primitive beside them,
    /// through the whole loader: strips alternate as the spec says, so both of a quad's
    /// triangles face the same way; the mirror reverses the winding; the lines add nothing.
    #[test]
    fn verify_strips_fans_mirrors_and_lines() {
        use gltf::mesh::Mode;
        let mut got = Vec::new();
        triangles(Mode::TriangleStrip, &[0, 1, 2, 3, 4], |t| got.push(t)).unwrap();
        assert_eq!(got, vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]);
        got.clear();
        triangles(Mode::TriangleFan, &[0, 1, 2, 3], |t| got.push(t)).unwrap();
        assert_eq!(got, vec![[1, 2, 0], [2, 3, 0]]);
        assert!(triangles(Mode::Triangles, &[0, 1], |_| {}).is_err());

        // The unit square (0,0) (1,0) (0,1) (1,1) in z = 0: as a strip, both triangles face +z.
        let mut bin = Vec::new();
        for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0., 1., 1., 0.] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        let glb = |mode: u32, scale: [f64; 3]| {
            let json = serde_json::json!({
                "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0, "scale": scale}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": mode},
                                           {"attributes": {"POSITION": 0}, "mode": 1}]}],
                "buffers": [{"byteLength": 48}],
                "bufferViews": [{"buffer": 0, "byteLength": 48}],
                "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                               "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}]
            });
            let mut j = json.to_string().into_bytes();
            while !j.len().is_multiple_of(4) {
                j.push(b' ');
            }
            let mut out = Vec::new();
            out.extend_from_slice(b"glTF");
            out.extend_from_slice(&2u32.to_le_bytes());
            out.extend_from_slice(&((12 + 8 + j.len() + 8 + bin.len()) as u32).to_le_bytes());
            out.extend_from_slice(&(j.len() as u32).to_le_bytes());
            out.extend_from_slice(b"JSON");
            out.extend_from_slice(&j);
            out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(&bin);
            parse(&out, None).unwrap()
        };
        let normal_z = |m: &Mesh, f: [u32; 3]| {
            let [a, b, c] = f.map(|v| m.positions[v as usize]);
            (b - a).cross(c - a).z
        };
        let strip = glb(5, [1.0, 1.0, 1.0]);
        assert_eq!(strip.faces.len(), 2, "the line primitive adds no face");
        assert!(strip.faces.iter().all(|&f| normal_z(&strip, f) > 0.0), "{:?}", strip.faces);
        let fan = glb(6, [1.0, 1.0, 1.0]);
        assert_eq!(fan.faces.len(), 2);
        // Mirrored in x: the positions flip, and so does the winding, so the faces still face +z.
        let mirrored = glb(5, [-1.0, 1.0, 1.0]);
        assert_eq!(mirrored.positions[1], DVec3::new(-1.0, 0.0, 0.0));
        assert!(mirrored.faces.iter().all(|&f| normal_z(&mirrored, f) > 0.0), "{:?}", mirrored.faces);
    }
}
