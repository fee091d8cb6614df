//! Displacements from the subdivided base mesh to the input surface.
//!
//! Every subdivided vertex gets the vector to the closest point of the input surface (exact
//! point–triangle distance, [`super::bvh`]). Both meshes are in grid units.

use super::bvh::Bvh;
use crate::mesh::Mesh;
use glam::DVec3;

/// The displacement of each of `points` to the closest point of `surface`.
pub fn closest_point_displacements(surface: &Mesh, points: &[DVec3]) -> Vec<DVec3> {
    let bvh = Bvh::build(surface);
    points.iter().map(|&p| bvh.closest(p).map_or(DVec3::ZERO, |c| c.point - p)).collect()
}
