//! Surface sampling for the metrics.
//!
//! [`grid_sample`] follows mpeg-pcc-mmetric's grid sampling: a grid of `grid_size` steps over the
//! largest side of the bounding box (`step = range / (grid_size − 1)`); every triangle casts rays
//! along the coordinate axis closest to its normal through the grid points its projection
//! covers, and each hit is a sample with the face normal. Duplicate points are dropped.

use crate::error::{Result, limit_error};
use crate::mesh::Mesh;
use glam::DVec3;

/// Most samples [`grid_sample`] makes of one mesh (about 6 GiB with their normals): more than
/// a closed surface of the largest grid, 4096 steps, needs. A mesh that would make more
/// (layers of large faces over one another) is refused instead of filling memory.
pub const MAX_GRID_SAMPLES: usize = 1 << 27;

/// A sampled point cloud with per-point normals.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    pub points: Vec<DVec3>,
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
    let keep = first_of_each(&out.points);
    let mut k = keep.iter();
    out.points.retain(|_| *k.next().expect("same length"));
    let mut k = keep.iter();
    out.normals.retain(|_| *k.next().expect("same length"));
    Ok(out)
}

/// For each point, whether no earlier point has exactly its coordinates (bit for bit).
///
/// Points are sorted by a 64-bit hash of their bits, with their index below it, as one `u128`
/// each: integers sort several times faster than the points' keys, and far faster than indices
/// compared through the points (which loads two points from anywhere in the cloud per
/// comparison: that sort was a quarter of `ztmesh metrics` on a capture frame). Equal points
/// have equal hashes, so each run of one hash holds every copy of its points, in index order;
/// in a run, a point is compared with the distinct points kept before it (one for a run of
/// copies, however long; more only where different points share a 64-bit hash).
fn first_of_each(points: &[DVec3]) -> Vec<bool> {
    first_of_each_with(points, hash)
}

/// [`first_of_each`] with the hash given (the tests force collisions with a poor one).
fn first_of_each_with(points: &[DVec3], hash: fn([u64; 3]) -> u64) -> Vec<bool> {
    let bits = |q: &DVec3| q.to_array().map(f64::to_bits);
    let mut order: Vec<u128> =
        points.iter().enumerate().map(|(i, q)| (u128::from(hash(bits(q))) << 32) | i as u128).collect();
    order.sort_unstable();
    let mut keep = vec![true; points.len()];
    let mut kept: Vec<[u64; 3]> = Vec::new();
    for (k, &e) in order.iter().enumerate() {
        if k == 0 || order[k - 1] >> 32 != e >> 32 {
            kept.clear();
        }
        let b = bits(&points[(e as u32) as usize]);
        if kept.contains(&b) {
            keep[(e as u32) as usize] = false;
        } else {
            kept.push(b);
        }
    }
    keep
}

/// A 64-bit mix of three words (splitmix64's finaliser, chained).
fn hash(k: [u64; 3]) -> u64 {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    mix(k[2] ^ mix(k[1] ^ mix(k[0])))
}

/// Every vertex as a sample, with area-weighted vertex normals (for meshes finer than the grid).
pub fn vertex_samples(mesh: &Mesh) -> Samples {
    Samples { points: mesh.positions.clone(), normals: mesh.vertex_normals() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first copy of each point is kept and every later one dropped, exactly as a plain
    /// search of the earlier points decides, with real hashes and with hashes that collide.
    #[test]
    fn first_of_each_keeps_exactly_the_first_copies() {
        let mut s = 7u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        // Few distinct values per axis, so that copies are common; -0.0 and 0.0 differ in bits.
        let values = [0.0, -0.0, 1.5, 2.25, 1e-300, 7.0];
        let points: Vec<DVec3> = (0..3000)
            .map(|_| DVec3::new(values[next() as usize % 6], values[next() as usize % 6], values[next() as usize % 3]))
            .collect();
        let plain: Vec<bool> = points
            .iter()
            .enumerate()
            .map(|(i, p)| !points[..i].iter().any(|q| q.to_array().map(f64::to_bits) == p.to_array().map(f64::to_bits)))
            .collect();
        assert!(plain.iter().filter(|&&k| !k).count() > 2000, "the test must have copies");
        assert_eq!(first_of_each(&points), plain);
        assert_eq!(first_of_each_with(&points, |k| k[0] & 1), plain, "with colliding hashes");
        assert_eq!(first_of_each_with(&points, |_| 0), plain, "with one hash for all");
    }
}
