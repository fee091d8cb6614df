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
    // Consecutive points are neighbours (the hierarchy inserts a vertex's edge midpoints in
    // turn), so the previous answer is a close first guess that prunes most of the search.
    let mut hint = None;
    points
        .iter()
        .map(|&p| match bvh.closest_hinted(p, hint) {
            Some(c) => {
                hint = Some(c.triangle);
                c.point - p
            }
            None => DVec3::ZERO,
        })
        .collect()
}
