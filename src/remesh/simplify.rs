//! Base-mesh decimation with meshoptimizer's QEM simplifier.
//!
//! meshoptimizer collapses edges only where topology is preserved, so components are not merged
//! or torn. Components that cannot shrink further keep their faces (no `Prune`): nothing is
//! silently dropped. The result is cleaned again ([`crate::mesh::clean`], no welding) so the
//! base mesh always satisfies the edge hierarchy's two-faces-per-edge rule.

use crate::error::{Error, Result, config_error};
use crate::mesh::{Mesh, clean};

/// How small the base mesh should be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BaseTarget {
    /// A fraction of the input faces, in (0, 1]. Default: 0.06 (the middle of the V-DMC CTC's
    /// 0.03–0.12 range).
    Ratio(f64),
    /// An absolute face count (at least 1).
    Faces(usize),
}

impl Default for BaseTarget {
    fn default() -> Self {
        BaseTarget::Ratio(0.06)
    }
}

impl BaseTarget {
    /// The target face count for an input of `faces` faces.
    pub fn faces_for(self, faces: usize) -> Result<usize> {
        match self {
            BaseTarget::Ratio(r) if r > 0.0 && r <= 1.0 => Ok(((faces as f64 * r).round() as usize).max(1)),
            BaseTarget::Ratio(r) => config_error(format!("base ratio {r} is outside (0, 1]")),
            BaseTarget::Faces(0) => config_error("base face count 0 is outside [1, inf)"),
            BaseTarget::Faces(n) => Ok(n),
        }
    }
}

/// Decimates a clean mesh to about the target face count. The result has no unreferenced
/// vertices and at most two faces per edge.
pub fn decimate(mesh: &Mesh, target: BaseTarget) -> Result<Mesh> {
    let want = target.faces_for(mesh.faces.len())?;
    if want >= mesh.faces.len() {
        return Ok(mesh.clone());
    }
    let verts: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.as_vec3().to_array()).collect();
    let bytes: &[u8] = meshopt::typed_to_bytes(&verts);
    let adapter = meshopt::VertexDataAdapter::new(bytes, 12, 0).map_err(|e| Error::Mesh(format!("simplify: {e}")))?;
    let indices: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    // Error bound 1.0 (relative to the mesh extent) lets the face count decide.
    let out = meshopt::simplify(&indices, &adapter, want * 3, 1.0, meshopt::SimplifyOptions::None, None);
    let faces: Vec<[u32; 3]> = out.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let (base, _) = clean(&Mesh::new(mesh.positions.clone(), faces), false)?;
    if base.faces.is_empty() {
        return Err(Error::Mesh("simplify: the base mesh has no faces left".into()));
    }
    Ok(base)
}
