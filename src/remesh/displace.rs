//! Displacements from the subdivided base mesh to the input surface.
//!
//! Every subdivided vertex gets a vector to a point of the input surface, by one of two rules
//! ([`DisplacementMethod`]). Both meshes are in grid units, and the input's BVH is built once per
//! frame by the caller ([`super::bvh`]) and shared with base-mesh fitting.

use super::bvh::Bvh;
use glam::DVec3;

/// How a subdivided vertex finds its point on the input surface. Encoder-side only: the decoder
/// adds whatever vectors it is sent, so this changes no bitstream syntax.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DisplacementMethod {
    /// The closest point of the input surface (exact point–triangle distance).
    Closest,
    /// The nearest intersection of the vertex's normal line with the input surface, as V-DMC
    /// projects. In the local frame the displacement then has no tangential part at all. Falls
    /// back to the closest point where the line misses, or meets the surface farther than
    /// [`NORMAL_REACH`] times the closest distance (another layer of a thin part, say).
    #[default]
    Normal,
}

/// How much farther than the closest point a normal hit may be and still be taken: at 2 the
/// normal may lean up to 60° from the surface's before the closest point wins.
pub const NORMAL_REACH: f64 = 2.0;

impl DisplacementMethod {
    pub fn name(self) -> &'static str {
        match self {
            DisplacementMethod::Closest => "closest",
            DisplacementMethod::Normal => "normal",
        }
    }
}

/// How many points took which rule, for the encoder's report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DisplaceStats {
    /// Points displaced along their normal.
    pub along_normal: usize,
    /// Points displaced to their closest point (all of them with [`DisplacementMethod::Closest`]).
    pub closest: usize,
}

/// The displacement of each of `points` to `surface`. `normals` (one per point, any length, zero
/// for "none") are needed by [`DisplacementMethod::Normal`]; without them it acts as `Closest`.
pub fn displacements(
    surface: &Bvh,
    points: &[DVec3],
    normals: Option<&[DVec3]>,
    method: DisplacementMethod,
) -> (Vec<DVec3>, DisplaceStats) {
    let mut stats = DisplaceStats::default();
    // Consecutive points are neighbours (the hierarchy inserts a vertex's edge midpoints in
    // turn), so the previous answer is a close first guess that prunes most of the search.
    let mut hint = None;
    let mut scratch = super::bvh::QueryScratch::default();
    let out = points
        .iter()
        .enumerate()
        .map(|(v, &p)| {
            let n = match (method, normals) {
                (DisplacementMethod::Normal, Some(ns)) => ns[v].normalize_or_zero(),
                _ => DVec3::ZERO,
            };
            // The closest point, and the normal line's nearest hit within NORMAL_REACH times
            // its distance, seeded with its triangle (one query: see `Bvh::closest_and_line`).
            let Some((c, hit)) = surface.closest_and_line_with(&mut scratch, p, hint, n, NORMAL_REACH) else {
                return DVec3::ZERO;
            };
            hint = Some(c.triangle);
            if let Some(h) = hit {
                stats.along_normal += 1;
                return n * h.t;
            }
            stats.closest += 1;
            c.point - p
        })
        .collect();
    (out, stats)
}
