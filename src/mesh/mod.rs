//! The triangle-mesh model, file I/O and cleaning.
//!
//! A [`Mesh`] is positions (`glam::DVec3`, f64 so that float64 sources such as fandisk and the
//! integer grid of the codec are exact) and triangles of `u32` indices. Readers: OBJ, PLY (ASCII,
//! binary little and big endian) and glTF 2.0 (.gltf, .glb). Writers: OBJ, PLY and GLB.

pub mod clean;
pub mod gltf;
pub mod obj;
pub mod ply;
pub mod synth;

use crate::error::{Error, Result};
use glam::DVec3;
use std::path::Path;

pub use clean::{CleanReport, clean};

/// A triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// A mesh of these positions and faces, taken as they are (see [`clean()`] for checks).
    pub fn new(positions: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Self {
        Mesh { positions, faces }
    }

    /// Area-weighted vertex normals (zero for a vertex with no face of non-zero area).
    pub fn vertex_normals(&self) -> Vec<DVec3> {
        let mut n = vec![DVec3::ZERO; self.positions.len()];
        for f in &self.faces {
            let [a, b, c] = f.map(|v| self.positions[v as usize]);
            let fnormal = (b - a).cross(c - a);
            for &v in f {
                n[v as usize] += fnormal;
            }
        }
        n.iter().map(|v| v.normalize_or_zero()).collect()
    }

    /// Axis-aligned bounding box of the referenced and unreferenced vertices, `None` if empty.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
    }

    /// Checks that every face index is in range.
    pub fn validate_indices(&self) -> std::result::Result<(), String> {
        let n = self.positions.len() as u64;
        for (i, f) in self.faces.iter().enumerate() {
            if let Some(bad) = f.iter().find(|&&v| v as u64 >= n) {
                return Err(format!("face {i} references vertex {bad}, but there are {n} vertices"));
            }
        }
        Ok(())
    }
}

/// A position in a file where parsing stopped, with the reason; [`load`] adds the file name.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// Where: `"line 12"`, `"byte 4096"`, `"header"`.
    pub at: String,
    /// What was wrong.
    pub what: String,
}

impl ParseError {
    /// An error at `at` (a line, a byte offset, the header) saying `what`.
    pub fn new(at: impl Into<String>, what: impl Into<String>) -> Self {
        ParseError { at: at.into(), what: what.into() }
    }
    fn with_path(self, path: &Path) -> Error {
        Error::Format { path: path.to_path_buf(), at: self.at, what: self.what }
    }
}

/// Mesh file formats that ztmesh reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// Stanford PLY (`.ply`), ASCII or binary.
    Ply,
    /// glTF 2.0 JSON (`.gltf`), its buffers as data URIs or files beside it.
    Gltf,
    /// Binary glTF (`.glb`).
    Glb,
}

impl MeshFormat {
    /// The format named by a file's extension.
    pub fn from_path(path: &Path) -> Option<MeshFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Some(MeshFormat::Obj),
            "ply" => Some(MeshFormat::Ply),
            "gltf" => Some(MeshFormat::Gltf),
            "glb" => Some(MeshFormat::Glb),
            _ => None,
        }
    }
}

/// Parses a mesh from bytes in the given format. `.gltf` files with external buffers need
/// [`load`], which can resolve them relative to the file.
pub fn parse(bytes: &[u8], format: MeshFormat) -> std::result::Result<Mesh, ParseError> {
    match format {
        MeshFormat::Obj => obj::parse(bytes),
        MeshFormat::Ply => ply::parse(bytes),
        MeshFormat::Gltf | MeshFormat::Glb => gltf::parse(bytes, None),
    }
}

/// Reads a mesh file, choosing the format by extension. Errors name the file and the place.
pub fn load(path: &Path) -> Result<Mesh> {
    // The extension is checked before the file is read.
    let format = format_of(path)?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_as(&bytes, path, format)
}

/// Parses `bytes` read from the file at `path`, as [`load`] does: the format by the extension,
/// errors naming the file, a `.gltf`'s external buffers resolved beside it.
pub fn parse_file(bytes: &[u8], path: &Path) -> Result<Mesh> {
    parse_as(bytes, path, format_of(path)?)
}

fn parse_as(bytes: &[u8], path: &Path, format: MeshFormat) -> Result<Mesh> {
    let mesh = match format {
        MeshFormat::Gltf => gltf::parse(bytes, path.parent()),
        _ => parse(bytes, format),
    }
    .map_err(|e| e.with_path(path))?;
    Ok(mesh)
}

fn format_of(path: &Path) -> Result<MeshFormat> {
    MeshFormat::from_path(path).ok_or_else(|| Error::Format {
        path: path.to_path_buf(),
        at: "file name".into(),
        what: "unknown mesh extension (expected .obj, .ply, .gltf or .glb)".into(),
    })
}

/// Encodes a mesh in the given format (`Gltf` is written as GLB bytes).
///
/// # Panics
///
/// As GLB, for a mesh too large for one (4 GiB, [`gltf::glb_container`]); [`save`] refuses it
/// with an error instead.
pub fn to_bytes(mesh: &Mesh, format: MeshFormat) -> Vec<u8> {
    match format {
        MeshFormat::Obj => obj::write(mesh),
        MeshFormat::Ply => ply::write(mesh, ply::Encoding::BinaryLittleEndian),
        MeshFormat::Gltf | MeshFormat::Glb => gltf::write_glb(mesh),
    }
}

/// A coordinate as text files hold it: the shortest decimal that reads back as the same double,
/// in exponent form (`1e300`, `2.5e-9`) where plain digits would run long (Rust writes `1e300`
/// as 301 digits and `1e-300` with 300 zeros).
pub(crate) fn coord_text(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) { format!("{v}") } else { format!("{v:e}") }
}

/// Whether every coordinate of `mesh` is within float32's finite range (so float32 files hold
/// it, rounded, rather than infinities).
pub fn fits_f32(mesh: &Mesh) -> bool {
    // A coordinate that is not finite is the same in either width.
    mesh.positions.iter().flat_map(|p| p.to_array()).all(|c| !c.is_finite() || c.abs() <= f32::MAX as f64)
}

/// Writes a mesh file, choosing the format by extension. A mesh with a coordinate beyond
/// float32's range is refused as glTF, whose positions are float32 (PLY then stores float64
/// coordinates, and OBJ writes decimals).
pub fn save(mesh: &Mesh, path: &Path) -> Result<()> {
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        Error::Config(format!("{}: unknown output extension (expected .obj, .ply or .glb)", path.display()))
    })?;
    if matches!(format, MeshFormat::Gltf | MeshFormat::Glb) {
        if !fits_f32(mesh) {
            return Err(Error::Mesh(
                "a coordinate is beyond float32's range, which glTF positions are: write .ply or .obj".into(),
            )
            .in_file(path));
        }
        // The JSON is a few hundred bytes; the BIN is 12 bytes a vertex and a face.
        let bin = 12 * (mesh.positions.len() + mesh.faces.len());
        if gltf::glb_len(1024, bin) > u32::MAX as u64 {
            return Err(Error::Mesh("too large for one GLB (4 GiB): write .ply or .obj".into()).in_file(path));
        }
    }
    std::fs::write(path, to_bytes(mesh, format)).map_err(|e| Error::io(path, e))
}
