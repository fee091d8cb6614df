//! Stanford PLY: ASCII, binary little endian and binary big endian.
//!
//! Reads `vertex` (x, y, z of any scalar type; other properties skipped) and `face`
//! (`vertex_indices` or `vertex_index` lists; polygons fan-triangulated). Other elements are
//! parsed and skipped. Counts in the header are checked against the bytes present before any
//! allocation, so a hostile header cannot make the reader allocate more than the file's size.

use super::{Mesh, ParseError};
use glam::DVec3;
use std::fmt::Write;

/// How a PLY body is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Ascii,
    BinaryLittleEndian,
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
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(&self.bytes[self.pos..self.pos + n]);
        if self.encoding == Encoding::BinaryBigEndian {
            b[..n].reverse();
        }
        self.pos += n;
        Ok(match ty {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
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

pub fn parse(bytes: &[u8]) -> Result<Mesh, ParseError> {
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
        for _ in 0..el.count {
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
                            for j in 1..corners.len() - 1 {
                                mesh.faces.push([corners[0], corners[j], corners[j + 1]]);
                            }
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
pub fn write(mesh: &Mesh, encoding: Encoding) -> Vec<u8> {
    let fmt = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::BinaryLittleEndian => "binary_little_endian",
        Encoding::BinaryBigEndian => "binary_big_endian",
    };
    let coord = if encoding == Encoding::Ascii { "double" } else { "float" };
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
                let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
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
                    let v = c as f32;
                    out.extend_from_slice(&if be { v.to_be_bytes() } else { v.to_le_bytes() });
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

    #[test]
    fn verify_extra_properties_and_elements_are_skipped() {
        let text = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float y\nproperty uchar red\nproperty float x\nproperty float z\nelement face 1\nproperty uchar flags\nproperty list uchar uint vertex_index\nelement edge 1\nproperty int a\nend_header\n1 9 2 3\n4 9 5 6\n7 9 8 9\n0 3 0 1 2\n5\n";
        let m = parse(text).unwrap();
        assert_eq!(m.positions[1], DVec3::new(5.0, 4.0, 6.0));
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }
}
