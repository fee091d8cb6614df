//! The base-mesh target and the decimation entry point.
//!
//! [`decimate`] runs ztmesh's own topology-preserving QEM collapse ([`super::decimate`](mod@super::decimate)):
//! components are never merged, torn or dropped, boundary loops are kept, and components that
//! cannot shrink further keep their faces. (meshoptimizer's simplifier, used before, could leave
//! edges with three faces and bow-ties; the clean after it then split them, which tore basketball_player
//! frames into up to 11 components with new boundary loops, so the decoded surface had seams.)
//! The result is cleaned again ([`crate::mesh::clean`](fn@crate::mesh::clean), no welding) as a last guarantee of the
//! edge hierarchy's two-faces-per-edge rule; on every shared mesh that changes nothing.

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
    /// Checks the target's range, with an error that names it: a ratio in (0, 1], a count of
    /// at least 1.
    pub fn validate(self) -> Result<()> {
        match self {
            BaseTarget::Ratio(r) if r > 0.0 && r <= 1.0 => Ok(()),
            BaseTarget::Ratio(r) => config_error(format!("base ratio {r} is outside (0, 1]")),
            BaseTarget::Faces(0) => config_error("base face count 0 is outside [1, inf)"),
            BaseTarget::Faces(_) => Ok(()),
        }
    }

    /// The target face count for an input of `faces` faces.
    pub fn faces_for(self, faces: usize) -> Result<usize> {
        self.validate()?;
        match self {
            BaseTarget::Ratio(r) => Ok(((faces as f64 * r).round() as usize).max(1)),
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
    let decimated = super::decimate::collapse_to(mesh, want);
    let (base, _) = clean(&decimated, false)?;
    if base.faces.is_empty() {
        return Err(Error::Mesh("simplify: the base mesh has no faces left".into()));
    }
    Ok(base)
}
