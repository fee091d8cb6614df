//! Wavefront OBJ: `v` and `f` records; everything else (vt, vn, groups, materials) is ignored.
//!
//! Faces may use `v`, `v/vt`, `v//vn` or `v/vt/vn` references and negative (relative) indices.
//! Polygons with more than three corners are split into a triangle fan. A line ending in a
//! backslash continues on the next, as the format allows (errors name the record's first line).

use super::{Mesh, ParseError};
use glam::DVec3;
use std::fmt::Write;

/// Parses an OBJ file's `v` and `f` lines; polygons are fan-triangulated and other
/// statements are ignored.
pub fn parse(bytes: &[u8]) -> Result<Mesh, ParseError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        ParseError::new(format!("line {line}"), "obj: not UTF-8 text")
    })?;
    let mut mesh = Mesh::default();
    let mut corners: Vec<u32> = Vec::new();
    // A record continued over several lines (`\` at the end of each but the last), joined;
    // empty unless one is being read, so other records are parsed in place.
    let (mut joined, mut first) = (String::new(), 0usize);
    let mut lines = text.lines().enumerate().peekable();
    while let Some((n, raw)) = lines.next() {
        let own = raw.split('#').next().unwrap_or("");
        if let Some(head) = own.trim_end().strip_suffix('\\') {
            if joined.is_empty() {
                first = n;
            }
            joined.push_str(head);
            joined.push(' ');
            if lines.peek().is_some() {
                continue;
            }
        } else if !joined.is_empty() {
            joined.push_str(own);
        }
        let (i, line) = if joined.is_empty() { (n, own) } else { (first, joined.as_str()) };
        let at = || format!("line {}", i + 1);
        let line = line.trim();
        let mut tok = line.split_ascii_whitespace();
        match tok.next() {
            Some("v") => {
                let mut c = [0.0f64; 3];
                for v in c.iter_mut() {
                    let t = tok.next().ok_or_else(|| ParseError::new(at(), "obj: vertex needs 3 coordinates"))?;
                    *v = t.parse().map_err(|_| ParseError::new(at(), format!("obj: bad coordinate {t:?}")))?;
                }
                mesh.positions.push(DVec3::from_array(c));
            }
            Some("f") => {
                corners.clear();
                for t in tok {
                    let idx = t.split('/').next().unwrap_or("");
                    let k: i64 =
                        idx.parse().map_err(|_| ParseError::new(at(), format!("obj: bad face index {t:?}")))?;
                    let n = mesh.positions.len() as i64;
                    let abs = if k > 0 { k - 1 } else { n + k };
                    if k == 0 || abs < 0 || abs >= n {
                        return Err(ParseError::new(
                            at(),
                            format!("obj: face index {k} out of range (1..={n} so far)"),
                        ));
                    }
                    corners.push(abs as u32);
                }
                if corners.len() < 3 {
                    return Err(ParseError::new(at(), "obj: face needs at least 3 corners"));
                }
                for j in 1..corners.len() - 1 {
                    mesh.faces.push([corners[0], corners[j], corners[j + 1]]);
                }
            }
            _ => {}
        }
        joined.clear();
    }
    Ok(mesh)
}

/// Writes `v` and `f` records; coordinates use Rust's shortest round-trip formatting, so the
/// f64 values read back exactly.
pub fn write(mesh: &Mesh) -> Vec<u8> {
    let mut s = String::with_capacity(mesh.positions.len() * 40 + mesh.faces.len() * 24);
    s.push_str("# written by ztmesh\n");
    for p in &mesh.positions {
        let [x, y, z] = p.to_array().map(super::coord_text);
        let _ = writeln!(s, "v {x} {y} {z}");
    }
    for f in &mesh.faces {
        let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Coordinates are written as the shortest decimals that read back exactly, with an
    /// exponent where plain digits would run to hundreds of characters.
    #[test]
    fn verify_coordinates_are_short_and_exact() {
        let coords = [1e300, -1e-300, 0.1, -0.0, 123456789.125, 2.5e-9, 1e16, f64::MAX, 5e-324];
        let m = Mesh {
            positions: coords.chunks(3).map(|c| glam::DVec3::new(c[0], c[1], c[2])).collect(),
            faces: vec![[0, 1, 2]],
        };
        let text = String::from_utf8(write(&m)).unwrap();
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("v ")).collect();
        assert_eq!(lines, ["v 1e300 -1e-300 0.1", "v -0 123456789.125 2.5e-9", "v 1e16 1.7976931348623157e308 5e-324"]);
        let back = parse(text.as_bytes()).unwrap();
        for (a, b) in back.positions.iter().zip(&m.positions) {
            assert_eq!(a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits));
        }
    }

    #[test]
    fn verify_polygon_fan_and_relative_indices() {
        let m = parse(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2//2 3/3/3 -1\n").unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    /// A backslash at the end of a line continues the record (a long face, say); an error in
    /// the joined record names its first line.
    #[test]
    fn verify_continued_lines_join() {
        let m = parse(b"v 0 0 0\nv 1 \\\n 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 \\\n3 \\\n  4\nf 1 3 4\n").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
        let e = parse(b"v 0 0 0\nf 1 \\\n 2 x\n").unwrap_err();
        assert_eq!(e.at, "line 2", "{e:?}");
        // A continuation on the last line ends the record there.
        assert_eq!(parse(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 \\").unwrap().faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn verify_error_names_line() {
        let e = parse(b"v 0 0 0\nv 1 0\n").unwrap_err();
        assert_eq!(e.at, "line 2");
        let e = parse(b"v 0 0 0\nf 1 2 3\n").unwrap_err();
        assert!(e.what.contains("out of range"), "{e:?}");
    }
}
