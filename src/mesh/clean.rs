//! Mesh cleaning: what makes a capture frame codable.
//!
//! Volumetric captures are dirty: seam vertices duplicated at identical positions, faces with a
//! repeated index, the same triangle twice, edges shared by three or more faces, bow-tie vertices,
//! and vertices no face uses. The edge hierarchy (spec §9.2) needs every edge to bound at most two
//! faces, and the local frame needs consistent winding, so [`clean`] does, in order:
//!
//! 1. rejects non-finite coordinates on referenced vertices (an error, never a silent drop);
//! 2. welds vertices with bit-identical positions (optional; on for input meshes);
//! 3. drops faces with a repeated index and duplicate faces (same three vertices, any order);
//! 4. *splits* non-manifold configurations instead of dropping faces: two faces are joined across
//!    an edge only if exactly two faces use it, with opposite winding. Around each vertex the
//!    faces joined that way form fans; every fan after the first gets its own copy of the vertex.
//!    This resolves non-manifold edges, bow-tie vertices and winding flips in one rule;
//! 5. as a last guarantee, drops any face that would still make an edge bound a third face
//!    (counted in [`CleanReport::dropped_nonmanifold`]; zero on all shared data);
//! 6. drops unreferenced vertices, keeping the others in their original order.

use super::Mesh;
use crate::error::{Error, Result};
use std::collections::HashMap;

/// What [`clean`] changed, for logs and reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CleanReport {
    /// Vertices merged into an earlier one at the same position (step 2).
    pub welded: usize,
    /// Faces dropped for a repeated vertex, after welding (step 3).
    pub degenerate_faces: usize,
    /// Faces dropped as a copy of another (step 3).
    pub duplicate_faces: usize,
    /// Vertex copies made to split non-manifold fans (step 4).
    pub split_vertices: usize,
    /// Faces dropped that would still make an edge non-manifold (step 5).
    pub dropped_nonmanifold: usize,
    /// Vertices dropped because no face used them (step 6).
    pub unreferenced: usize,
}

impl std::fmt::Display for CleanReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "welded {}, degenerate faces {}, duplicate faces {}, split vertices {}, \
             non-manifold faces dropped {}, unreferenced vertices {}",
            self.welded,
            self.degenerate_faces,
            self.duplicate_faces,
            self.split_vertices,
            self.dropped_nonmanifold,
            self.unreferenced
        )
    }
}

/// Cleans a mesh (see the module docs). `weld` merges bit-identical positions first.
///
/// Every lookup is a sort of flat keys rather than a hash map: one capture frame has ~60k edges,
/// and sorting them is several times faster than hashing them (this runs on every frame).
pub fn clean(mesh: &Mesh, weld: bool) -> Result<(Mesh, CleanReport)> {
    mesh.validate_indices().map_err(Error::Mesh)?;
    let mut report = CleanReport::default();
    for f in &mesh.faces {
        for &v in f {
            if !mesh.positions[v as usize].is_finite() {
                return Err(Error::Mesh(format!("vertex {v} has a non-finite coordinate")));
            }
        }
    }
    // 2. Weld: every vertex maps to the first vertex with its exact position.
    let mut remap: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    if weld {
        // +0.0 and -0.0 are the same point.
        let keys: Vec<[u64; 3]> =
            mesh.positions.iter().map(|p| (*p + glam::DVec3::ZERO).to_array().map(f64::to_bits)).collect();
        remap = first_copies(&keys);
        report.welded = remap.iter().enumerate().filter(|&(i, &f)| f as usize != i).count();
    }
    // 3. Degenerate and duplicate faces (the first of equal vertex sets is kept).
    let mut candidates: Vec<([u32; 3], u32)> = Vec::with_capacity(mesh.faces.len());
    for (i, f) in mesh.faces.iter().enumerate() {
        let g = f.map(|v| remap[v as usize]);
        if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
            report.degenerate_faces += 1;
            continue;
        }
        let mut key = g;
        key.sort_unstable();
        candidates.push((key, i as u32));
    }
    let candidates = bucket_sort(candidates, mesh.positions.len(), |c| c.0[0]);
    let mut keep = vec![false; mesh.faces.len()];
    for (w, c) in candidates.iter().enumerate() {
        if w > 0 && candidates[w - 1].0 == c.0 {
            report.duplicate_faces += 1;
        } else {
            keep[c.1 as usize] = true;
        }
    }
    let mut faces: Vec<[u32; 3]> =
        (mesh.faces.iter().zip(&keep)).filter(|(_, k)| **k).map(|(f, _)| f.map(|v| remap[v as usize])).collect();
    let mut positions = mesh.positions.clone();
    // 4. Split into manifold fans.
    let (split, crowded) = split_fans(&mut positions, &mut faces);
    report.split_vertices = split;
    // 5. Guarantee at most two faces per edge (face order decides which face goes). Splitting
    // only ever separates faces, so an edge can have a third face only if one did before.
    let before = faces.len();
    if crowded && directed_edges(&faces).chunk_by(|a, b| a.0 == b.0).any(|uses| uses.len() > 2) {
        let mut uses: HashMap<u64, u8> = HashMap::with_capacity(faces.len() * 3 / 2);
        faces.retain(|f| {
            let keys = [0, 1, 2].map(|k| edge_key(f[k], f[(k + 1) % 3]));
            if keys.iter().any(|k| uses.get(k).copied().unwrap_or(0) >= 2) {
                return false;
            }
            for k in keys {
                *uses.entry(k).or_insert(0) += 1;
            }
            true
        });
    }
    report.dropped_nonmanifold = before - faces.len();
    // 6. Compact.
    let mut used = vec![false; positions.len()];
    for f in &faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    let mut new_index = vec![u32::MAX; positions.len()];
    let mut out_pos = Vec::with_capacity(positions.len());
    for (i, p) in positions.iter().enumerate() {
        if used[i] {
            new_index[i] = out_pos.len() as u32;
            out_pos.push(*p);
        }
    }
    // Vertices that welding merged away are not "unreferenced" in the user's sense.
    report.unreferenced = positions.len() - out_pos.len() - report.welded;
    let faces = faces.iter().map(|f| f.map(|v| new_index[v as usize])).collect();
    Ok((Mesh::new(out_pos, faces), report))
}

/// For each key, the index of the first key equal to it: its own index for a first copy. The
/// weld (on positions with −0 made +0) and the metrics' grid samples (bit for bit) both drop
/// repeated points with it.
///
/// Keys are sorted by a 64-bit hash, with their index below it, as one `u128` each: integers
/// sort faster than the keys themselves, and far faster than indices compared through the
/// keys, which loads two keys from anywhere per comparison (that sort was a quarter of
/// `ztmesh metrics` on a capture frame). Equal keys have equal hashes, so a run of one hash
/// holds every copy of its keys, in index order; in a run, a key is compared with the distinct
/// keys found before it (one for a run of copies, however long; more only where different
/// keys share a 64-bit hash).
pub(crate) fn first_copies(keys: &[[u64; 3]]) -> Vec<u32> {
    first_copies_with(keys, hash)
}

/// [`first_copies`] with the hash given (the tests force collisions with a poor one).
fn first_copies_with(keys: &[[u64; 3]], hash: fn([u64; 3]) -> u64) -> Vec<u32> {
    assert!(keys.len() <= u32::MAX as usize, "more keys than u32 indices");
    let mut order: Vec<u128> = keys.iter().enumerate().map(|(i, k)| (u128::from(hash(*k)) << 32) | i as u128).collect();
    order.sort_unstable();
    let mut first: Vec<u32> = (0..keys.len() as u32).collect();
    let mut found: Vec<([u64; 3], u32)> = Vec::new();
    for (k, &e) in order.iter().enumerate() {
        if k == 0 || order[k - 1] >> 32 != e >> 32 {
            found.clear();
        }
        let i = e as u32;
        match found.iter().find(|f| f.0 == keys[i as usize]) {
            Some(f) => first[i as usize] = f.1,
            None => found.push((keys[i as usize], i)),
        }
    }
    first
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

/// The undirected edge `{a, b}` as one sortable key.
fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (lo as u64) << 32 | hi as u64
}

/// Every face corner `3f + k` with the key of the edge from corner k to corner k+1, sorted by
/// key: the uses of one edge are adjacent, in corner order.
fn directed_edges(faces: &[[u32; 3]]) -> Vec<(u64, u32)> {
    let mut edges: Vec<(u64, u32)> = Vec::with_capacity(faces.len() * 3);
    let mut n = 0;
    for (fi, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let key = edge_key(f[k], f[(k + 1) % 3]);
            n = n.max((key >> 32) as usize + 1);
            edges.push((key, fi as u32 * 3 + k as u32));
        }
    }
    bucket_sort(edges, n, |e| (e.0 >> 32) as u32)
}

/// Sorts `items` whose `bucket` (a vertex index below `n`) is their leading sort key: a counting
/// sort by bucket, then a small sort inside each bucket (a vertex has a handful of entries).
/// Linear where a comparison sort of a frame's 120k edge uses is not.
fn bucket_sort<T: Ord + Copy>(items: Vec<T>, n: usize, bucket: impl Fn(&T) -> u32) -> Vec<T> {
    let mut start = vec![0usize; n + 1];
    for it in &items {
        start[bucket(it) as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut out = items.clone();
    for it in items {
        let b = bucket(&it) as usize;
        out[fill[b]] = it;
        fill[b] += 1;
    }
    for w in start.windows(2) {
        out[w[0]..w[1]].sort_unstable();
    }
    out
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// Splits vertices into manifold fans (step 4); returns how many vertex copies were made, and
/// whether any edge had more than two faces before.
fn split_fans(positions: &mut Vec<glam::DVec3>, faces: &mut [[u32; 3]]) -> (usize, bool) {
    // Union-find over corners (face * 3 + k): corners of one vertex in faces joined across a
    // manifold, consistently wound edge belong to one fan. A set's root is always its smallest
    // corner, whatever order the unions come in.
    let mut parent: Vec<u32> = (0..faces.len() as u32 * 3).collect();
    let mut crowded = false;
    for uses in directed_edges(faces).chunk_by(|a, b| a.0 == b.0) {
        if uses.len() != 2 {
            crowded |= uses.len() > 2;
            continue;
        }
        let (f, k) = (uses[0].1 / 3, uses[0].1 % 3);
        let (g, j) = (uses[1].1 / 3, uses[1].1 % 3);
        let b = faces[f as usize][((k + 1) % 3) as usize];
        // Opposite winding: g traverses b -> a, so g's corner j holds b.
        if faces[g as usize][j as usize] != b {
            continue;
        }
        // Corner of a in f is k, in g it is j+1; corner of b in f is k+1, in g it is j.
        let pairs = [(f * 3 + k, g * 3 + (j + 1) % 3), (f * 3 + (k + 1) % 3, g * 3 + j)];
        for (x, y) in pairs {
            let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
            if rx != ry {
                parent[rx.max(ry) as usize] = rx.min(ry);
            }
        }
    }
    // The fan whose root is the vertex's first corner keeps the vertex; others get copies.
    let mut owner: Vec<u32> = vec![u32::MAX; faces.len() * 3]; // fan root corner -> vertex id
    let mut has_fan = vec![false; positions.len()];
    let mut copies = 0;
    for c in 0..faces.len() as u32 * 3 {
        let root = find(&mut parent, c);
        let (fi, k) = ((c / 3) as usize, (c % 3) as usize);
        let v = faces[fi][k];
        if owner[root as usize] == u32::MAX {
            owner[root as usize] = if !has_fan[v as usize] {
                has_fan[v as usize] = true;
                v
            } else {
                positions.push(positions[v as usize]);
                copies += 1;
                (positions.len() - 1) as u32
            };
        }
        faces[fi][k] = owner[root as usize];
    }
    (copies, crowded)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Each key maps to its first copy, exactly as a plain search of the earlier keys finds
    /// it, with real hashes and with hashes that collide.
    #[test]
    fn first_copies_are_what_a_plain_search_finds() {
        let mut s = 7u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        // Few distinct values per axis, so that copies are common; -0.0 and 0.0 differ in bits.
        let values = [0.0, -0.0, 1.5, 2.25, 1e-300, 7.0];
        let keys: Vec<[u64; 3]> = (0..3000)
            .map(|_| [values[next() as usize % 6], values[next() as usize % 6], values[next() as usize % 3]])
            .map(|p| p.map(f64::to_bits))
            .collect();
        let plain: Vec<u32> =
            (0..keys.len()).map(|i| keys[..i].iter().position(|k| *k == keys[i]).unwrap_or(i) as u32).collect();
        assert!(
            plain.iter().enumerate().filter(|&(i, &f)| f as usize != i).count() > 2000,
            "the test must have copies"
        );
        assert_eq!(first_copies(&keys), plain);
        assert_eq!(first_copies_with(&keys, |k| k[0] & 1), plain, "with colliding hashes");
        assert_eq!(first_copies_with(&keys, |_| 0), plain, "with one hash for all");
    }

    #[test]
    fn verify_weld_degenerate_duplicate() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::X, DVec3::new(5.0, 5.0, 5.0)];
        let m = Mesh::new(p, vec![[0, 1, 2], [0, 3, 2], [0, 1, 1], [2, 1, 0]]);
        let (c, r) = clean(&m, true).unwrap();
        assert_eq!(r.welded, 1);
        assert_eq!(r.degenerate_faces, 1);
        assert_eq!(r.duplicate_faces, 2);
        assert_eq!(r.unreferenced, 1);
        assert_eq!(c.faces.len(), 1);
        assert_eq!(c.positions.len(), 3);
    }

    #[test]
    fn verify_three_faces_on_an_edge_are_split() {
        // A "book" of three pages on the spine 0-1.
        let p = vec![DVec3::ZERO, DVec3::Z, DVec3::X, DVec3::Y, DVec3::NEG_X];
        let m = Mesh::new(p, vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
        let (c, r) = clean(&m, true).unwrap();
        assert_eq!(c.faces.len(), 3, "no face is dropped");
        assert_eq!(r.dropped_nonmanifold, 0);
        let mut uses: HashMap<u64, usize> = HashMap::new();
        for f in &c.faces {
            for k in 0..3 {
                *uses.entry(edge_key(f[k], f[(k + 1) % 3])).or_default() += 1;
            }
        }
        assert!(uses.values().all(|&n| n <= 2));
        assert!(r.split_vertices >= 2);
    }

    #[test]
    fn verify_bowtie_vertex_is_split() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::NEG_X, DVec3::NEG_Y];
        let m = Mesh::new(p, vec![[0, 1, 2], [0, 3, 4]]);
        let (c, r) = clean(&m, true).unwrap();
        assert_eq!(r.split_vertices, 1);
        assert_eq!(c.positions.len(), 6);
    }

    #[test]
    fn verify_nan_is_an_error() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::new(f64::NAN, 0.0, 0.0)];
        assert!(clean(&Mesh::new(p, vec![[0, 1, 2]]), true).is_err());
    }
}
