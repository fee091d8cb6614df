//! Surface sampling for the metrics.
//!
//! [`grid_sample`] follows mpeg-pcc-mmetric's grid sampling: a grid of `grid_size` steps over the
//! largest side of the bounding box (`step = range / (grid_size − 1)`); every triangle casts rays
//! along the coordinate axis closest to its normal through the grid points its projection
//! covers, and each hit is a sample with the face normal. Duplicate points are dropped.

use crate::error::{Result, limit_error};
use crate::mesh::Mesh;
use crate::mesh::clean::first_copies;
use glam::DVec3;

/// Most samples [`grid_sample`] makes of one mesh (about 6 GiB with their normals): more than
/// a closed surface of the largest grid, 4096 steps, needs. A mesh that would make more
/// (layers of large faces over one another) is refused instead of filling memory.
pub const MAX_GRID_SAMPLES: usize = 1 << 27;

/// A sampled point cloud with per-point normals.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    /// The sample points.
    pub points: Vec<DVec3>,
    /// Each point's unit normal: its face's for grid samples, the area-weighted vertex normal
    /// for vertex samples.
    pub normals: Vec<DVec3>,
}

/// Grid sampling (see the module docs). `origin` and `step` fix the grid, so two meshes sampled
/// with the same values share grid lines. More than [`MAX_GRID_SAMPLES`] is an error.
pub fn grid_sample(mesh: &Mesh, origin: DVec3, step: f64) -> Result<Samples> {
    let mut out = Samples::default();
    for f in &mesh.faces {
        let [a, b, c] = f.map(|v| mesh.positions[v as usize]);
        let n = (b - a).cross(c - a);
        let len = n.length();
        if len <= 0.0 || !len.is_finite() {
            continue;
        }
        let nn = n / len;
        let an = n.abs();
        // Ray axis k: the one closest to the normal; (u, v) the other two.
        let k = if an.x >= an.y && an.x >= an.z {
            0
        } else if an.y >= an.z {
            1
        } else {
            2
        };
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        let p = [a, b, c].map(|q| ((q[u] - origin[u]) / step, (q[v] - origin[v]) / step));
        let (umin, umax) = (
            p.iter().map(|q| q.0).fold(f64::INFINITY, f64::min),
            p.iter().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max),
        );
        let (vmin, vmax) = (
            p.iter().map(|q| q.1).fold(f64::INFINITY, f64::min),
            p.iter().map(|q| q.1).fold(f64::NEG_INFINITY, f64::max),
        );
        let area2 = (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[2].0 - p[0].0) * (p[1].1 - p[0].1);
        if area2 == 0.0 {
            continue;
        }
        for i in umin.ceil() as i64..=umax.floor() as i64 {
            if out.points.len() > MAX_GRID_SAMPLES {
                return limit_error(format!(
                    "metrics: grid sampling makes more than {MAX_GRID_SAMPLES} samples of one mesh (use a coarser --grid)"
                ));
            }
            for j in vmin.ceil() as i64..=vmax.floor() as i64 {
                let (x, y) = (i as f64, j as f64);
                // Barycentric coordinates in the projection; inclusive edges.
                let w0 = ((p[1].0 - x) * (p[2].1 - y) - (p[2].0 - x) * (p[1].1 - y)) / area2;
                let w1 = ((p[2].0 - x) * (p[0].1 - y) - (p[0].0 - x) * (p[2].1 - y)) / area2;
                let w2 = 1.0 - w0 - w1;
                if w0 < -1e-12 || w1 < -1e-12 || w2 < -1e-12 {
                    continue;
                }
                let mut q = a * w0 + b * w1 + c * w2;
                q[u] = origin[u] + x * step;
                q[v] = origin[v] + y * step;
                out.points.push(q);
                out.normals.push(nn);
            }
        }
    }
    // Drop repeated points (a grid point on an edge shared by two faces), keeping the first.
    let keys: Vec<[u64; 3]> = out.points.iter().map(|q| q.to_array().map(f64::to_bits)).collect();
    let keep: Vec<bool> = first_copies(&keys).iter().enumerate().map(|(i, &f)| f as usize == i).collect();
    let mut k = keep.iter();
    out.points.retain(|_| *k.next().expect("same length"));
    let mut k = keep.iter();
    out.normals.retain(|_| *k.next().expect("same length"));
    Ok(out)
}

/// Every vertex as a sample, with area-weighted vertex normals (for meshes finer than the grid).
pub fn vertex_samples(mesh: &Mesh) -> Samples {
    Samples { points: mesh.positions.clone(), normals: mesh.vertex_normals() }
}
