//! Displacements from the subdivided base mesh to the input surface.
//!
//! Every subdivided vertex gets a vector to a point of the input surface, by one of two rules
//! ([`DisplacementMethod`]). Both meshes are in grid units, and the input's BVH is built once per
//! frame by the caller ([`super::bvh`]) and shared with base-mesh fitting.

use super::bvh::Bvh;
use super::morton::morton_order;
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
    /// The method's name, as `--displace` takes it.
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

/// Below this many points per worker, [`displacements_with`] does not split the work: a
/// thread's start costs about what a few hundred queries do.
pub const MIN_POINTS_PER_WORKER: usize = 4096;

/// [`displacements`] on up to `workers` threads.
///
/// The queries run in Z-order ([`morton_order`]), which keeps each one's cells and triangles
/// in cache for the next, and each worker takes one contiguous run of that order. The result
/// is the same, bit for bit, for any `workers` and any order: a point's only link to the one
/// before is the hint, that point's closest triangle, and a closest-point answer does not
/// depend on its own hint ([`Bvh::closest_hinted`]). So each run starts from the closest
/// triangle of the point before it, found by one extra query, and every query then runs as it
/// would in one thread.
pub fn displacements_with(
    surface: &Bvh,
    points: &[DVec3],
    normals: Option<&[DVec3]>,
    method: DisplacementMethod,
    workers: usize,
) -> (Vec<DVec3>, DisplaceStats) {
    let order = morton_order(points);
    let workers = workers.clamp(1, (points.len() / MIN_POINTS_PER_WORKER).max(1));
    let run = order.len().div_ceil(workers).max(1);
    let query = |run: &[u32], hint: Option<u32>| displacements_in(surface, points, normals, method, run, hint);
    let parts: Vec<(Vec<DVec3>, DisplaceStats)> = if workers == 1 {
        vec![query(&order, None)]
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = order
                .chunks(run)
                .enumerate()
                .map(|(w, part)| {
                    let hint = match w * run {
                        0 => None,
                        k => surface.closest(points[order[k - 1] as usize]).map(|c| c.triangle),
                    };
                    scope.spawn(move || query(part, hint))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a displacement worker panicked")).collect()
        })
    };
    let mut out = vec![DVec3::ZERO; points.len()];
    let mut stats = DisplaceStats::default();
    for ((d, s), part) in parts.into_iter().zip(order.chunks(run)) {
        for (&v, d) in part.iter().zip(d) {
            out[v as usize] = d;
        }
        stats.along_normal += s.along_normal;
        stats.closest += s.closest;
    }
    (out, stats)
}

/// The displacement of each of `points` to `surface`. `normals` (one per point, any length, zero
/// for "none") are needed by [`DisplacementMethod::Normal`]; without them it acts as `Closest`.
pub fn displacements(
    surface: &Bvh,
    points: &[DVec3],
    normals: Option<&[DVec3]>,
    method: DisplacementMethod,
) -> (Vec<DVec3>, DisplaceStats) {
    displacements_with(surface, points, normals, method, 1)
}

/// The displacements of the points `run` lists (indices into `points`), in that order, the
/// first point's query hinted with triangle `hint`.
fn displacements_in(
    surface: &Bvh,
    points: &[DVec3],
    normals: Option<&[DVec3]>,
    method: DisplacementMethod,
    run: &[u32],
    mut hint: Option<u32>,
) -> (Vec<DVec3>, DisplaceStats) {
    let mut stats = DisplaceStats::default();
    // Consecutive points of the run are neighbours, so the previous answer is a close first
    // guess that prunes most of the search.
    let mut scratch = super::bvh::QueryScratch::default();
    let out = run
        .iter()
        .map(|&v| {
            let (v, p) = (v as usize, points[v as usize]);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::synth::{blob, remeshed_blob};

    /// Splitting the points over threads changes nothing: every run's vectors and counts are
    /// the one-thread result's, bit for bit, whatever the number of runs.
    #[test]
    fn verify_threads_give_the_one_thread_result() {
        let surface = Bvh::build(&blob(5, 0.0));
        let points = remeshed_blob(6, 3).positions;
        assert!(points.len() >= 5 * MIN_POINTS_PER_WORKER, "the test must split into 5 runs");
        // Radial normals, with every 97th missing (those take the closest point).
        let normals: Vec<DVec3> =
            points.iter().enumerate().map(|(i, p)| if i % 97 == 0 { DVec3::ZERO } else { *p }).collect();
        for method in [DisplacementMethod::Normal, DisplacementMethod::Closest] {
            let one = displacements(&surface, &points, Some(&normals), method);
            assert!(one.1.closest > 0, "the test must take the fallback");
            if method == DisplacementMethod::Normal {
                assert!(one.1.along_normal > points.len() / 2, "{:?}", one.1);
            }
            for workers in [2, 3, 5] {
                let many = displacements_with(&surface, &points, Some(&normals), method, workers);
                assert_eq!(many.1, one.1, "{method:?}, {workers} workers");
                assert!(many.0 == one.0, "{method:?}, {workers} workers: the vectors differ");
            }
        }
    }

    /// The Z-order and its hints change no answer: each vector is what a query for that point
    /// alone, with no hint, gives.
    #[test]
    fn verify_each_vector_is_its_own_unhinted_query() {
        let surface = Bvh::build(&blob(5, 0.0));
        let points = remeshed_blob(5, 3).positions;
        let normals: Vec<DVec3> =
            points.iter().enumerate().map(|(i, p)| if i % 89 == 0 { DVec3::ZERO } else { *p }).collect();
        for method in [DisplacementMethod::Normal, DisplacementMethod::Closest] {
            let (got, stats) = displacements(&surface, &points, Some(&normals), method);
            let mut along = 0;
            for (v, &p) in points.iter().enumerate() {
                let n = if method == DisplacementMethod::Normal { normals[v].normalize_or_zero() } else { DVec3::ZERO };
                let (c, hit) = surface.closest_and_line(p, None, n, NORMAL_REACH).expect("a surface");
                along += hit.is_some() as usize;
                let want = hit.map_or(c.point - p, |h| n * h.t);
                assert!(got[v] == want, "{method:?}, point {v}: {} against {want}", got[v]);
            }
            assert_eq!(stats.along_normal, along, "{method:?}");
            assert_eq!(stats.closest, points.len() - along, "{method:?}");
        }
    }
}
