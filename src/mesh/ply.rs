//! Stanford PLY: ASCII, binary little endian and binary big endian.
//!
//! Reads `vertex` (x, y, z of any scalar type; other properties skipped) and `face`
//! (`vertex_indices` or `vertex_index` lists; polygons fan-triangulated). Other elements are
//! parsed and skipped. Counts in the header are checked against the bytes present before any
//! allocation, so a hostile header cannot make the reader allocate more than the file's size.
//!
//! Binary files take two fast paths, for vertex records of scalars only (one record size,
//! coordinates at known offsets) and for faces of one `uchar`-counted `int`/`uint` list (what
//! capture tools write). They stop at the first record they would refuse and leave it to the
//! property-by-property loop, so results and errors are the same either way (tested, cut at
//! every byte). A basketball_player frame parses in 0.46 ms instead of 2.0.

use super::{Mesh, ParseError};
use glam::DVec3;
use std::fmt::Write;

/// How a PLY body is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// `format ascii 1.0`.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { name: String, count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
    body_start: usize,
}

fn parse_header(bytes: &[u8]) -> Result<Header, ParseError> {
    if !bytes.starts_with(b"ply") {
        return Err(ParseError::new("line 1", "ply: missing 'ply' magic"));
    }
    let end = find(bytes, b"end_header").ok_or_else(|| ParseError::new("header", "ply: no 'end_header' line"))?;
    let mut body_start = end + b"end_header".len();
    // The header ends with "end_header\n" (or "\r\n").
    if bytes.get(body_start) == Some(&b'\r') {
        body_start += 1;
    }
    if bytes.get(body_start) == Some(&b'\n') {
        body_start += 1;
    }
    let text = std::str::from_utf8(&bytes[..end]).map_err(|_| ParseError::new("header", "ply: header is not ASCII"))?;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = || format!("line {}", i + 1);
        let mut t = line.split_ascii_whitespace();
        match t.next() {
            Some("format") => {
                encoding = Some(match t.next() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::BinaryLittleEndian,
                    Some("binary_big_endian") => Encoding::BinaryBigEndian,
                    other => {
                        return Err(ParseError::new(at(), format!("ply: unknown format {other:?}")));
                    }
                });
            }
            Some("element") => {
                let name = t.next().ok_or_else(|| ParseError::new(at(), "ply: element name"))?;
                let count = t
                    .next()
                    .and_then(|c| c.parse::<u64>().ok())
                    .ok_or_else(|| ParseError::new(at(), "ply: element count"))?;
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            Some("property") => {
                let el =
                    elements.last_mut().ok_or_else(|| ParseError::new(at(), "ply: property before any element"))?;
                let bad = || ParseError::new(at(), format!("ply: bad property line {line:?}"));
                let first = t.next().ok_or_else(bad)?;
                if first == "list" {
                    let count = t.next().and_then(Scalar::parse).ok_or_else(bad)?;
                    let item = t.next().and_then(Scalar::parse).ok_or_else(bad)?;
                    let name = t.next().ok_or_else(bad)?.to_string();
                    el.props.push(Property::List { name, count, item });
                } else {
                    let ty = Scalar::parse(first).ok_or_else(bad)?;
                    let name = t.next().ok_or_else(bad)?.to_string();
                    el.props.push(Property::Scalar { name, ty });
                }
            }
            _ => {}
        }
    }
    let encoding = encoding.ok_or_else(|| ParseError::new("header", "ply: no format line"))?;
    Ok(Header { encoding, elements, body_start })
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// A cursor over the body that yields numbers as f64, whatever the encoding.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    encoding: Encoding,
    line: usize,
}

impl Body<'_> {
    fn at(&self) -> String {
        match self.encoding {
            Encoding::Ascii => format!("line {}", self.line),
            _ => format!("byte {}", self.pos),
        }
    }

    fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    fn next(&mut self, ty: Scalar) -> Result<f64, ParseError> {
        match self.encoding {
            Encoding::Ascii => self.next_ascii(),
            _ => self.next_binary(ty),
        }
    }

    fn next_ascii(&mut self) -> Result<f64, ParseError> {
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
            if self.bytes[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(ParseError::new(self.at(), "ply: unexpected end of file"));
        }
        let tok = std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or("?");
        tok.parse::<f64>().map_err(|_| ParseError::new(self.at(), format!("ply: bad number {tok:?}")))
    }

    fn next_binary(&mut self, ty: Scalar) -> Result<f64, ParseError> {
        let n = ty.size();
        if self.remaining() < n {
            return Err(ParseError::new(self.at(), "ply: unexpected end of file"));
        }
        let v = binary_scalar(ty, &self.bytes[self.pos..self.pos + n], self.encoding == Encoding::BinaryBigEndian);
        self.pos += n;
        Ok(v)
    }

    /// Binary vertex records whose properties are all scalars have one size, so whole records
    /// are read at known offsets instead of property by property (most of the parse time of a
    /// capture frame). Takes as many of `count` records as the bytes hold and returns how many;
    /// the record loop of [`parse`] does the rest, and reports a short file as it always has.
    fn fixed_vertices(&mut self, el: &Element, xyz: [usize; 3], count: u64, out: &mut Vec<DVec3>) -> u64 {
        let mut offsets = Vec::with_capacity(el.props.len());
        let mut size = 0;
        for prop in &el.props {
            let Property::Scalar { ty, .. } = prop else { return 0 };
            offsets.push((size, *ty));
            size += ty.size();
        }
        let big = self.encoding == Encoding::BinaryBigEndian;
        let take = count.min((self.remaining() / size) as u64);
        let [x, y, z] = xyz.map(|k| offsets[k]);
        let records = self.bytes[self.pos..self.pos + take as usize * size].chunks_exact(size);
        if [x, y, z].iter().all(|a| a.1 == Scalar::F32) {
            // The usual layout, float coordinates, without a type dispatch per value.
            let at = |r: &[u8], o: usize| {
                let b: [u8; 4] = r[o..o + 4].try_into().expect("4 bytes");
                (if big { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }) as f64
            };
            out.extend(records.map(|r| DVec3::new(at(r, x.0), at(r, y.0), at(r, z.0))));
        } else {
            let at = |r: &[u8], (o, ty): (usize, Scalar)| binary_scalar(ty, &r[o..o + ty.size()], big);
            out.extend(records.map(|r| DVec3::new(at(r, x), at(r, y), at(r, z))));
        }
        self.pos += take as usize * size;
        take
    }

    /// Binary face records of one list of vertex indices, counted by a `uchar` and stored as
    /// `int` or `uint` (what capture tools write): each record read in one step. Stops at the
    /// first record it would have to refuse (fewer than three corners, a negative index, a
    /// short file) and returns how many it took; the record loop of [`parse`] goes on from there
    /// with the same state, so errors read as before.
    fn simple_faces(&mut self, item: Scalar, count: u64, faces: &mut Vec<[u32; 3]>) -> u64 {
        let big = self.encoding == Encoding::BinaryBigEndian;
        // An `int` index is refused when negative, its top bit; a `uint` never is.
        let sign = if item == Scalar::I32 { 1u32 << 31 } else { 0 };
        // A triangle record takes 13 bytes: room for what the file can hold, no more.
        faces.reserve(count.min(self.remaining() as u64 / 13) as usize);
        let mut corners = [0u32; 255];
        for done in 0..count {
            let Some(&n) = self.bytes.get(self.pos) else { return done };
            let n = n as usize;
            let end = self.pos + 1 + 4 * n;
            if n < 3 || end > self.bytes.len() {
                return done;
            }
            let mut negative = 0;
            for (c, b) in corners.iter_mut().zip(self.bytes[self.pos + 1..end].chunks_exact(4)) {
                let b: [u8; 4] = b.try_into().expect("chunks of 4");
                *c = if big { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) };
                negative |= *c & sign;
            }
            if negative != 0 {
                return done;
            }
            push_fan(faces, &corners[..n]);
            self.pos = end;
        }
        count
    }
}

/// A polygon of at least three corners as a fan of triangles around its first corner.
fn push_fan(faces: &mut Vec<[u32; 3]>, corners: &[u32]) {
    for j in 1..corners.len() - 1 {
        faces.push([corners[0], corners[j], corners[j + 1]]);
    }
}

/// A binary scalar of type `ty` from its `ty.size()` bytes.
#[inline]
fn binary_scalar(ty: Scalar, bytes: &[u8], big_endian: bool) -> f64 {
    let mut b = [0u8; 8];
    let n = ty.size();
    b[..n].copy_from_slice(&bytes[..n]);
    if big_endian {
        b[..n].reverse();
    }
    match ty {
        Scalar::I8 => b[0] as i8 as f64,
        Scalar::U8 => b[0] as f64,
        Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::F64 => f64::from_le_bytes(b),
    }
}

/// Smallest number of body bytes one record of `el` can take; bounds the header's counts.
fn min_record_bytes(el: &Element, encoding: Encoding) -> usize {
    let per_prop: usize = el
        .props
        .iter()
        .map(|p| match (encoding, p) {
            (Encoding::Ascii, _) => 2,
            (_, Property::Scalar { ty, .. }) => ty.size(),
            (_, Property::List { count, .. }) => count.size(),
        })
        .sum();
    per_prop.max(1)
}

/// Parses a PLY file's `vertex` (x, y, z) and `face` (vertex index lists) elements;
/// polygons are fan-triangulated and other elements and properties are skipped.
pub fn parse(bytes: &[u8]) -> Result<Mesh, ParseError> {
    parse_with(bytes, true)
}

/// [`parse`], with or without the binary fast paths (the tests compare the two).
fn parse_with(bytes: &[u8], fast: bool) -> Result<Mesh, ParseError> {
    let header = parse_header(bytes)?;
    let mut body = Body { bytes, pos: header.body_start, encoding: header.encoding, line: 0 };
    if header.encoding == Encoding::Ascii {
        body.line = bytes[..header.body_start].iter().filter(|&&b| b == b'\n').count() + 1;
    }
    let mut mesh = Mesh::default();
    let mut corners: Vec<u32> = Vec::new();
    for el in &header.elements {
        // A record takes at least min_record_bytes, so the count cannot exceed what is left.
        let need = (el.count as u128) * min_record_bytes(el, header.encoding) as u128;
        if need > body.remaining() as u128 + 1 && !el.props.is_empty() {
            return Err(ParseError::new(
                "header",
                format!("ply: {} {} records cannot fit in {} bytes", el.count, el.name, body.remaining()),
            ));
        }
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        if el.props.is_empty() && !is_vertex && !is_face {
            // Records without properties take no bytes: nothing to read, whatever the count says
            // (a count of 4·10^16 used to loop for ever; found by fuzzing).
            continue;
        }
        let xyz: Vec<Option<usize>> = ["x", "y", "z"]
            .iter()
            .map(|n| el.props.iter().position(|p| matches!(p, Property::Scalar { name, .. } if name == n)))
            .collect();
        if is_vertex && xyz.iter().any(|i| i.is_none()) {
            return Err(ParseError::new("header", "ply: vertex element lacks x, y or z"));
        }
        if is_vertex {
            mesh.positions.reserve(el.count as usize);
        }
        let face_list = el.props.iter().position(
            |p| matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index"),
        );
        if is_face && face_list.is_none() {
            return Err(ParseError::new("header", "ply: face element lacks vertex_indices"));
        }
        // The binary fast paths take the records they can; the loop below does the rest.
        let mut done = 0;
        if fast && header.encoding != Encoding::Ascii {
            if is_vertex {
                let xyz = [0, 1, 2].map(|a| xyz[a].expect("checked above"));
                done = body.fixed_vertices(el, xyz, el.count, &mut mesh.positions);
            } else if is_face
                && face_list == Some(0)
                && let [Property::List { count: Scalar::U8, item: item @ (Scalar::I32 | Scalar::U32), .. }] =
                    &el.props[..]
            {
                done = body.simple_faces(*item, el.count, &mut mesh.faces);
            }
        }
        for _ in done..el.count {
            let mut p = [0.0f64; 3];
            for (k, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar { ty, .. } => {
                        let v = body.next(*ty)?;
                        if is_vertex {
                            for (axis, idx) in xyz.iter().enumerate() {
                                if *idx == Some(k) {
                                    p[axis] = v;
                                }
                            }
                        }
                    }
                    Property::List { count, item, .. } => {
                        let n = body.next(*count)?;
                        if !(0.0..=1e6).contains(&n) || n.fract() != 0.0 {
                            return Err(ParseError::new(body.at(), format!("ply: bad list length {n}")));
                        }
                        let take = is_face && face_list == Some(k);
                        corners.clear();
                        for _ in 0..n as usize {
                            let v = body.next(*item)?;
                            if take {
                                if v < 0.0 || v.fract() != 0.0 || v > u32::MAX as f64 {
                                    return Err(ParseError::new(body.at(), format!("ply: bad vertex index {v}")));
                                }
                                corners.push(v as u32);
                            }
                        }
                        if take {
                            if corners.len() < 3 {
                                return Err(ParseError::new(body.at(), "ply: face with fewer than 3 corners"));
                            }
                            push_fan(&mut mesh.faces, &corners);
                        }
                    }
                }
            }
            if is_vertex {
                mesh.positions.push(DVec3::from_array(p));
            }
        }
    }
    mesh.validate_indices().map_err(|e| ParseError::new("face list", format!("ply: {e}")))?;
    Ok(mesh)
}

/// Writes a PLY with float32 coordinates (binary) or shortest round-trip decimals (ASCII).
/// A binary file takes float64 coordinates instead where a coordinate is beyond float32's range
/// (it would be written as an infinity, and the file would no longer be the mesh).
pub fn write(mesh: &Mesh, encoding: Encoding) -> Vec<u8> {
    let fmt = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::BinaryLittleEndian => "binary_little_endian",
        Encoding::BinaryBigEndian => "binary_big_endian",
    };
    let wide = encoding != Encoding::Ascii && !super::fits_f32(mesh);
    let coord = if encoding == Encoding::Ascii || wide { "double" } else { "float" };
    let mut out = format!(
        "ply\nformat {fmt} 1.0\ncomment written by ztmesh\nelement vertex {}\n\
         property {coord} x\nproperty {coord} y\nproperty {coord} z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.faces.len()
    )
    .into_bytes();
    match encoding {
        Encoding::Ascii => {
            let mut s = String::new();
            for p in &mesh.positions {
                let [x, y, z] = p.to_array().map(super::coord_text);
                let _ = writeln!(s, "{x} {y} {z}");
            }
            for f in &mesh.faces {
                let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
            }
            out.extend_from_slice(s.as_bytes());
        }
        _ => {
            let be = encoding == Encoding::BinaryBigEndian;
            out.reserve(mesh.positions.len() * 12 + mesh.faces.len() * 13);
            for p in &mesh.positions {
                for c in p.to_array() {
                    if wide {
                        out.extend_from_slice(&if be { c.to_be_bytes() } else { c.to_le_bytes() });
                    } else {
                        let v = c as f32;
                        out.extend_from_slice(&if be { v.to_be_bytes() } else { v.to_le_bytes() });
                    }
                }
            }
            for f in &mesh.faces {
                out.push(3);
                for &i in f {
                    let v = i as i32;
                    out.extend_from_slice(&if be { v.to_be_bytes() } else { v.to_le_bytes() });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Mesh {
        Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.5), DVec3::Y], vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn verify_all_encodings_round_trip() {
        for enc in [Encoding::Ascii, Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian] {
            let bytes = write(&quad(), enc);
            assert_eq!(parse(&bytes).unwrap(), quad(), "{enc:?}");
        }
    }

    #[test]
    fn verify_truncated_binary_names_byte() {
        let bytes = write(&quad(), Encoding::BinaryLittleEndian);
        let e = parse(&bytes[..bytes.len() - 3]).unwrap_err();
        assert!(e.at.starts_with("byte "), "{e:?}");
        assert!(e.what.contains("end of file"), "{e:?}");
    }

    #[test]
    fn verify_hostile_count_is_rejected_before_allocation() {
        let bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        let e = parse(bytes).unwrap_err();
        assert!(e.what.contains("cannot fit"), "{e:?}");
    }

    #[test]
    fn verify_huge_count_of_empty_records_is_instant() {
        let bytes = b"ply\nformat binary_big_endian 1.0\nelement junk 42927795507988091\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        assert_eq!(parse(bytes).unwrap(), Mesh::default());
        let bytes = b"ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n";
        assert!(parse(bytes).is_err(), "a vertex element without x, y, z");
    }

    /// A binary PLY with vertex properties y (float), red (uchar), x (double), z (float), and
    /// faces as `list uchar <item> vertex_indices` (`extra`: a leading uchar flag property,
    /// which the face fast path does not take).
    fn mixed_ply(big: bool, item: &str, extra: bool, faces: &[Vec<i64>]) -> Vec<u8> {
        let n = 6;
        let fmt = if big { "binary_big_endian" } else { "binary_little_endian" };
        let flag = if extra { "property uchar flags\n" } else { "" };
        let mut out = format!(
            "ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float y\nproperty uchar red\nproperty double x\nproperty float z\nelement face {}\n{flag}property list uchar {item} vertex_indices\nend_header\n",
            faces.len()
        )
        .into_bytes();
        let put = |out: &mut Vec<u8>, le: &[u8]| {
            let mut b = le.to_vec();
            if big {
                b.reverse();
            }
            out.extend_from_slice(&b);
        };
        for v in 0..n {
            put(&mut out, &(v as f32 * 0.5 - 1.0).to_le_bytes());
            out.push(200);
            put(&mut out, &(v as f64 / 3.0).to_le_bytes());
            put(&mut out, &(-(v as f32) * 0.25).to_le_bytes());
        }
        for f in faces {
            if extra {
                out.push(7);
            }
            out.push(f.len() as u8);
            for &i in f {
                match item {
                    "int" => put(&mut out, &(i as i32).to_le_bytes()),
                    "uint" => put(&mut out, &(i as u32).to_le_bytes()),
                    _ => put(&mut out, &(i as u16).to_le_bytes()),
                }
            }
        }
        out
    }

    /// The binary fast paths read what the record loop reads, and fail where and how it fails:
    /// mixed property types in both byte orders, polygons, a face of two corners, a negative
    /// index, and the file cut at every byte of its body.
    #[test]
    fn verify_fast_paths_match_the_record_loop() {
        let good = vec![vec![0, 1, 2], vec![2, 3, 4, 5], vec![5, 4, 3, 1, 0]];
        let mut cases = Vec::new();
        for big in [false, true] {
            for item in ["int", "uint", "ushort"] {
                for extra in [false, true] {
                    cases.push(mixed_ply(big, item, extra, &good));
                    cases.push(mixed_ply(big, item, extra, &[vec![0, 1, 2], vec![3, 4], vec![1, 2, 3]]));
                    cases.push(mixed_ply(big, item, extra, &[vec![0, 1, 2], vec![3, -4, 5]]));
                }
            }
        }
        // And the writer's own layout (float coordinates, int indices), the usual one.
        let written = [Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian].map(|e| write(&quad(), e));
        cases.extend(written);
        let shown = |r: Result<Mesh, ParseError>| format!("{r:?}");
        let mut parsed = 0;
        for bytes in &cases {
            let body = find(bytes, b"end_header\n").unwrap() + 11;
            for cut in (body..=bytes.len()).rev() {
                let fast = parse_with(&bytes[..cut], true);
                parsed += (cut == bytes.len() && fast.is_ok()) as usize;
                assert_eq!(shown(fast), shown(parse_with(&bytes[..cut], false)), "cut at {cut} of {}", bytes.len());
            }
        }
        // Only the files of good faces parse whole (-4 as an unsigned index is out of range).
        assert_eq!(parsed, 12 + 2, "{parsed} files parsed whole");
        let m = parse(&mixed_ply(true, "int", false, &good)).unwrap();
        assert_eq!(m.positions[4], DVec3::new(4.0 / 3.0, 1.0, -1.0));
        assert_eq!(m.faces.len(), 1 + 2 + 3);
    }

    #[test]
    fn verify_extra_properties_and_elements_are_skipped() {
        let text = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float y\nproperty uchar red\nproperty float x\nproperty float z\nelement face 1\nproperty uchar flags\nproperty list uchar uint vertex_index\nelement edge 1\nproperty int a\nend_header\n1 9 2 3\n4 9 5 6\n7 9 8 9\n0 3 0 1 2\n5\n";
        let m = parse(text).unwrap();
        assert_eq!(m.positions[1], DVec3::new(5.0, 4.0, 6.0));
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }
}
