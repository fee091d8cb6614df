//! Geometry metrics, MPEG style: D1 (point-to-point) and D2 (point-to-plane) PSNR and the
//! Hausdorff distance between two meshes.
//!
//! Both meshes are sampled ([`sample`]); each direction A→B measures every sample of A against
//! B, either against B's nearest *sample* (as mpeg-pcc-mmetric / pc_error do) or against the exact
//! closest point of B's *surface*. D1 is the squared distance; D2 is the squared projection of
//! the error on B's normal there. (On the surface, where the closest point is on an edge or a
//! vertex, several triangles are exactly as near and "the normal there" is a choice: D2 takes
//! the normal of the first of them in the BVH's storage order, whatever the search visits
//! first. On a basketball_player frame against its decode, exact-mode D2 moved by 0.35 dB
//! between tie rules, D1 not at all.) The symmetric MSE is the worse of the two directions, and
//! `PSNR = 10·log10(3·p² / MSE)`, p the largest side of the reference's bounding box unless
//! given, clipped at 99.99 dB as the CTC tools do.

pub mod bdrate;
pub mod kdtree;
pub mod sample;

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::remesh::bvh::Bvh;
use glam::DVec3;
use kdtree::KdTree;
use sample::Samples;

/// The PSNR reported for zero error (the CTC tools' clip).
pub const PSNR_CLIP: f64 = 99.99;

/// How the surfaces are sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// mmetric's grid sampling with this many grid steps over the largest side. Default: 1024.
    Grid(u32),
    /// The mesh vertices themselves.
    Vertices,
}

/// What each sample is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The other mesh's nearest sample (mmetric, pc_error). Default.
    NearestSample,
    /// The exact closest point of the other mesh's surface.
    Surface,
}

/// Metric settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricsConfig {
    /// Where the points measured come from.
    pub sampling: Sampling,
    /// What each point is measured to.
    pub target: Target,
    /// The PSNR peak p; default: the largest side of the reference's bounding box.
    pub peak: Option<f64>,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        MetricsConfig { sampling: Sampling::Grid(1024), target: Target::NearestSample, peak: None }
    }
}

/// One direction's errors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Directional {
    /// Points measured.
    pub samples: usize,
    /// Mean squared point-to-point distance.
    pub d1_mse: f64,
    /// Mean squared point-to-plane distance.
    pub d2_mse: f64,
    /// Largest point distance (the one-sided Hausdorff distance).
    pub max_distance: f64,
}

/// The symmetric result of [`compare`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// The reference's samples measured against the distorted mesh.
    pub a_to_b: Directional,
    /// The distorted mesh's samples measured against the reference.
    pub b_to_a: Directional,
    /// The PSNR peak p used.
    pub peak: f64,
    /// The larger (worse) D1 MSE of the two directions.
    pub d1_mse: f64,
    /// The larger D2 MSE of the two directions.
    pub d2_mse: f64,
    /// [`psnr`] of `d1_mse`, dB.
    pub d1_psnr: f64,
    /// [`psnr`] of `d2_mse`, dB.
    pub d2_psnr: f64,
    /// The symmetric Hausdorff distance: the larger of the two directions' largest distances.
    pub hausdorff: f64,
}

/// `10·log10(3·p² / mse)`, clipped at [`PSNR_CLIP`].
pub fn psnr(mse: f64, peak: f64) -> f64 {
    if mse <= 0.0 {
        return PSNR_CLIP;
    }
    (10.0 * (3.0 * peak * peak / mse).log10()).min(PSNR_CLIP)
}

/// A sequence's figures as the MPEG CTC report them: each PSNR is the mean of the frames'
/// PSNRs (not the PSNR of a pooled MSE), each frame with its own peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SequenceMetrics {
    /// Frames measured.
    pub frames: usize,
    /// Mean of the frames' D1 PSNRs, dB.
    pub d1_psnr: f64,
    /// Mean of the frames' D2 PSNRs, dB.
    pub d2_psnr: f64,
    /// The largest of the frames' Hausdorff distances.
    pub hausdorff: f64,
    /// Which frame (its place in the list, from 0) has the lowest D1 PSNR; the first such.
    pub worst_d1: usize,
}

impl SequenceMetrics {
    /// The summary of `frames`' results, in frame order; `None` for no frames.
    pub fn of(frames: &[Metrics]) -> Option<SequenceMetrics> {
        let n = frames.len();
        let worst_d1 = (0..n).reduce(|w, i| if frames[i].d1_psnr < frames[w].d1_psnr { i } else { w })?;
        let mean = |g: fn(&Metrics) -> f64| frames.iter().map(g).sum::<f64>() / n as f64;
        Some(SequenceMetrics {
            frames: n,
            d1_psnr: mean(|m| m.d1_psnr),
            d2_psnr: mean(|m| m.d2_psnr),
            hausdorff: frames.iter().map(|m| m.hausdorff).fold(0.0, f64::max),
            worst_d1,
        })
    }
}

/// `what`'s samples; none is an error: a mesh with no samples would have no error to measure,
/// and its PSNR would read as perfect.
fn samples(m: &Mesh, what: &str, cfg: &MetricsConfig, origin: DVec3, step: f64) -> Result<Samples> {
    let s = match cfg.sampling {
        Sampling::Grid(_) => sample::grid_sample(m, origin, step)?,
        Sampling::Vertices => sample::vertex_samples(m),
    };
    if s.points.is_empty() {
        return Err(metric_error(format!(
            "the {what} mesh has no grid samples: its faces are too small for the grid or have no area"
        )));
    }
    Ok(s)
}

fn metric_error(what: String) -> Error {
    Error::Mesh(format!("metrics: {what}"))
}

/// `m` without its vertices that are not finite and that no face uses, or an error for a face
/// that uses one. Such a vertex is no part of the surface, and `encode` drops it too
/// (`mesh::clean` drops unreferenced vertices); kept, it would make the bounding box NaN and the
/// comparison an error. A face's non-finite vertex is an error: the bounding box alone would
/// not tell (`min` and `max` pass over NaN), and the face would be sampled as if absent. Finite
/// unreferenced vertices stay: the bounding box, and so the default peak, has always included
/// them.
fn usable_vertices<'m>(m: &'m Mesh, what: &str) -> Result<std::borrow::Cow<'m, Mesh>> {
    if m.positions.iter().all(|p| p.is_finite()) {
        return Ok(std::borrow::Cow::Borrowed(m));
    }
    let mut used = vec![false; m.positions.len()];
    for &v in m.faces.iter().flatten() {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    // Old index to new, for the vertices kept (`u32::MAX` for the others, which no face uses).
    let mut renumber = vec![u32::MAX; m.positions.len()];
    let mut positions = Vec::with_capacity(m.positions.len());
    for (v, &p) in m.positions.iter().enumerate() {
        match (p.is_finite(), used[v]) {
            (false, true) => {
                return Err(metric_error(format!("the {what} mesh has a face with a non-finite vertex coordinate")));
            }
            (false, false) => {}
            (true, _) => {
                renumber[v] = positions.len() as u32;
                positions.push(p);
            }
        }
    }
    // An index out of range is left as it is, for the sampler's own check to refuse.
    let faces = m.faces.iter().map(|f| f.map(|v| renumber.get(v as usize).copied().unwrap_or(v))).collect();
    Ok(std::borrow::Cow::Owned(Mesh { positions, faces }))
}

/// A mesh's bounding box, which must exist and be finite, and its faces, which must exist (the
/// samples' normals and the exact distances come from them).
fn checked_bounds(m: &Mesh, what: &str) -> Result<(DVec3, DVec3)> {
    let (lo, hi) = m.bounds().ok_or_else(|| metric_error(format!("the {what} mesh has no vertices")))?;
    if !(hi - lo).is_finite() {
        return Err(metric_error(format!(
            "the {what} mesh's bounding box is not finite (a coordinate is not finite, or they span more than a double holds)"
        )));
    }
    if m.faces.is_empty() {
        return Err(metric_error(format!("the {what} mesh has no faces")));
    }
    Ok((lo, hi))
}

fn direction(from: &Samples, to: &Samples, to_mesh: &Mesh, target: Target) -> Directional {
    let mut d = Directional { samples: from.points.len(), ..Default::default() };
    if from.points.is_empty() {
        return d;
    }
    let (mut s1, mut s2) = (0.0, 0.0);
    match target {
        Target::NearestSample => {
            let tree = KdTree::build(&to.points);
            // Samples come face by face, so the previous answer is a close first bound.
            let mut hint: Option<u32> = None;
            for p in &from.points {
                let bound = hint.map(|h| (h, (*p - to.points[h as usize]).length_squared()));
                let Some((j, d2)) = tree.nearest_hinted(*p, bound) else { break };
                hint = Some(j);
                let e = *p - to.points[j as usize];
                s1 += d2;
                s2 += e.dot(to.normals[j as usize]).powi(2);
                d.max_distance = d.max_distance.max(d2.sqrt());
            }
        }
        Target::Surface => {
            let bvh = Bvh::build(to_mesh);
            let tri_normals: Vec<DVec3> = to_mesh
                .faces
                .iter()
                .map(|f| {
                    let [a, b, c] = f.map(|v| to_mesh.positions[v as usize]);
                    (b - a).cross(c - a).normalize_or_zero()
                })
                .collect();
            let order = bvh.triangle_order();
            let mut hint = None;
            for p in &from.points {
                let Some(c) = bvh.closest_hinted(*p, hint) else { break };
                hint = Some(c.triangle);
                let e = *p - c.point;
                s1 += c.dist2;
                s2 += e.dot(tri_normals[order[c.triangle as usize] as usize]).powi(2);
                d.max_distance = d.max_distance.max(c.dist2.sqrt());
            }
        }
    }
    d.d1_mse = s1 / from.points.len() as f64;
    d.d2_mse = s2 / from.points.len() as f64;
    d
}

/// `(f(), g())`: with 2 or more `workers`, `f` on a second thread while `g` runs on this one.
fn both<F: Send, G>(workers: usize, f: impl FnOnce() -> F + Send, g: impl FnOnce() -> G) -> (F, G) {
    if workers < 2 {
        return (f(), g());
    }
    std::thread::scope(|scope| {
        let other = scope.spawn(f);
        let here = g();
        (other.join().expect("a metrics worker panicked"), here)
    })
}

/// Compares `b` (distorted) with `a` (reference), symmetrically.
///
/// Where the answer would mean nothing it is an error, never a perfect score: a mesh with no
/// vertices, no faces or no grid samples (a reconstruction collapsed to a point once scored
/// 99.99 dB), a bounding box that is not finite, a peak that is not positive and finite (a
/// reference that is a single point needs a given peak), or more than
/// [`sample::MAX_GRID_SAMPLES`] samples.
pub fn compare(a: &Mesh, b: &Mesh, cfg: &MetricsConfig) -> Result<Metrics> {
    compare_with(a, b, cfg, 1)
}

/// [`compare`] on up to `workers` threads, with the same result bit for bit: at 2 or more the
/// two meshes are sampled at once, and then the two directions are measured at once (each
/// direction is one thread's work, in sample order, so every sum and tie is as in [`compare`]).
/// The two directions' search structures are then held at once.
pub fn compare_with(a: &Mesh, b: &Mesh, cfg: &MetricsConfig, workers: usize) -> Result<Metrics> {
    let a = usable_vertices(a, "reference")?;
    let (alo, ahi) = checked_bounds(&a, "reference")?;
    let b = usable_vertices(b, "distorted")?;
    let (blo, bhi) = checked_bounds(&b, "distorted")?;
    let (a, b) = (a.as_ref(), b.as_ref());
    let (lo, hi) = (alo.min(blo), ahi.max(bhi));
    let range = (hi - lo).max_element();
    if !range.is_finite() {
        return Err(metric_error("the two meshes together span more than a double holds".into()));
    }
    let range = range.max(f64::MIN_POSITIVE);
    let peak = cfg.peak.unwrap_or_else(|| (ahi - alo).max_element());
    if !(peak.is_finite() && peak > 0.0) {
        return Err(metric_error(format!(
            "the PSNR peak {peak} is not positive and finite (a reference with no extent needs a given peak)"
        )));
    }
    let grid = match cfg.sampling {
        Sampling::Grid(n) => n.max(2),
        Sampling::Vertices => 1024,
    };
    let step = range / (grid - 1) as f64;
    let (sa, sb) = both(workers, || samples(a, "reference", cfg, lo, step), || samples(b, "distorted", cfg, lo, step));
    let (sa, sb) = (sa?, sb?);
    let (a_to_b, b_to_a) = both(workers, || direction(&sa, &sb, b, cfg.target), || direction(&sb, &sa, a, cfg.target));
    let d1_mse = a_to_b.d1_mse.max(b_to_a.d1_mse);
    let d2_mse = a_to_b.d2_mse.max(b_to_a.d2_mse);
    Ok(Metrics {
        a_to_b,
        b_to_a,
        peak,
        d1_mse,
        d2_mse,
        d1_psnr: psnr(d1_mse, peak),
        d2_psnr: psnr(d2_mse, peak),
        hausdorff: a_to_b.max_distance.max(b_to_a.max_distance),
    })
}
