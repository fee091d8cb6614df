//! Mid-point subdivision and the vertex hierarchy (spec §9.1), in V-DMC TM v4 order.
//!
//! Vertices are stored coarse to fine. For each level, walk `v0 = 0..N−1`; take `v0`'s
//! neighbours in the order they first appear over `v0`'s incident triangles (triangle-index
//! order, and within a triangle in corner order); for each neighbour `v1 > v0` append the
//! midpoint vertex with parents `(v0, v1)`. Triangle `t = (a, b, c)` becomes the centre triangle
//! `(m_ab, m_bc, m_ca)`, kept at index `t`, and the corner triangles `(a, m_ab, m_ca)`,
//! `(m_ab, b, m_bc)`, `(m_ca, m_bc, c)` are appended at `F + 3t`, `F + 3t + 1`, `F + 3t + 2`.
//! The order depends on the base mesh alone, so the decoder rebuilds it exactly.

use crate::error::{Result, limit_error};
use crate::limits::{MAX_LEVELS, MAX_SUBDIVIDED_FACES};
use glam::DVec3;

/// The subdivision hierarchy of a base mesh: vertex levels, parent edges, faces per level.
#[derive(Clone, Debug, PartialEq)]
pub struct Hierarchy {
    /// Subdivision levels L.
    pub levels: u8,
    /// `level_start[k]` is the first vertex of level k (level 0 is the base); the last entry is
    /// the total vertex count. Length `levels + 2`.
    pub level_start: Vec<usize>,
    /// Parent edge `(p, q)`, `p < q`, of every vertex `v ≥ n0`, at `parents[v − n0]`.
    pub parents: Vec<[u32; 2]>,
    /// `faces[k]`: the triangles of the level-k mesh, `k = 0..=levels`.
    pub faces: Vec<Vec<[u32; 3]>>,
    /// `face_mids[k][t]`: the midpoints of level-k triangle t's edges (ab, bc, ca), `k < levels`.
    pub face_mids: Vec<Vec<[u32; 3]>>,
}

impl Hierarchy {
    /// Subdivides `base_faces` (over `base_vertices` vertices) `levels` times.
    pub fn build(base_vertices: usize, base_faces: &[[u32; 3]], levels: u8) -> Result<Hierarchy> {
        if levels > MAX_LEVELS {
            return limit_error(format!("subdivide: {levels} levels (at most {MAX_LEVELS})"));
        }
        let total_faces = (base_faces.len() as u64).checked_mul(1u64 << (2 * levels as u32));
        if total_faces.is_none_or(|f| f > MAX_SUBDIVIDED_FACES) {
            return limit_error(format!(
                "subdivide: {} base faces at {levels} levels exceed {MAX_SUBDIVIDED_FACES} faces",
                base_faces.len()
            ));
        }
        let mut h = Hierarchy {
            levels,
            level_start: vec![0, base_vertices],
            parents: Vec::new(),
            faces: vec![base_faces.to_vec()],
            face_mids: Vec::new(),
        };
        let mut n = base_vertices;
        for _ in 0..levels {
            let faces = h.faces.last().expect("level 0 exists");
            let s = subdivide_once(n, faces);
            n += s.parents.len();
            h.parents.extend_from_slice(&s.parents);
            h.level_start.push(n);
            h.face_mids.push(s.mids);
            h.faces.push(s.faces);
        }
        Ok(h)
    }

    /// Vertices of the base mesh (level 0).
    pub fn base_vertices(&self) -> usize {
        self.level_start[1]
    }

    /// Vertices of all levels together: the finest mesh's.
    pub fn total_vertices(&self) -> usize {
        *self.level_start.last().expect("non-empty")
    }

    /// Vertices of level k (`k ≥ 1`: the ones inserted by the k-th subdivision).
    pub fn level_range(&self, k: usize) -> std::ops::Range<usize> {
        self.level_start[k]..self.level_start[k + 1]
    }

    /// The parent edge of vertex `v ≥ n0`.
    pub fn parent(&self, v: usize) -> [u32; 2] {
        self.parents[v - self.base_vertices()]
    }

    /// The subdivision level of vertex `v` (0 for base vertices).
    pub fn level_of(&self, v: usize) -> usize {
        self.level_start[1..].partition_point(|&s| s <= v)
    }

    /// Positions of all vertices from the base positions: every new vertex is its parents' midpoint.
    pub fn subdivide_positions(&self, base: &[DVec3]) -> Vec<DVec3> {
        let mut pos = Vec::with_capacity(self.total_vertices());
        pos.extend_from_slice(base);
        for [p, q] in &self.parents {
            let m = (pos[*p as usize] + pos[*q as usize]) * 0.5;
            pos.push(m);
        }
        pos
    }
}

/// One round of mid-point subdivision.
struct Subdivided {
    faces: Vec<[u32; 3]>,
    /// Per coarse face, the midpoints of its edges.
    mids: Vec<[u32; 3]>,
    /// The new vertices' parent edges.
    parents: Vec<[u32; 2]>,
}

fn subdivide_once(n: usize, faces: &[[u32; 3]]) -> Subdivided {
    // Incident triangles of each vertex, in triangle-index order (CSR).
    let mut start = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    // Corners rather than triangles: corner 3t + i is vertex i of triangle t.
    let mut incident = vec![0u32; faces.len() * 3];
    for (t, f) in faces.iter().enumerate() {
        for (i, &v) in f.iter().enumerate() {
            incident[fill[v as usize] as usize] = (3 * t + i) as u32;
            fill[v as usize] += 1;
        }
    }
    // Walk v0 in order, appending midpoints of edges to higher neighbours; `edges` holds
    // (v1, midpoint) for the current v0. Every edge of a triangle is met here, from its lower
    // end, so the walk also fills in each triangle's midpoints (edge k joins corners k, k + 1).
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(16);
    let mut parents: Vec<[u32; 2]> = Vec::with_capacity(faces.len() * 3 / 2 + 8);
    let mut mids = vec![[0u32; 3]; faces.len()];
    for v0 in 0..n {
        edges.clear();
        for &c in &incident[start[v0] as usize..start[v0 + 1] as usize] {
            let (t, i) = (c as usize / 3, c as usize % 3);
            for (j, &v1) in faces[t].iter().enumerate() {
                if (v1 as usize) <= v0 {
                    continue;
                }
                let m = match edges.iter().find(|e| e.0 == v1) {
                    Some(e) => e.1,
                    None => {
                        let m = (n + parents.len()) as u32;
                        edges.push((v1, m));
                        parents.push([v0 as u32, v1]);
                        m
                    }
                };
                mids[t][if j == (i + 1) % 3 { i } else { j }] = m;
            }
        }
    }
    // Centre triangles (the midpoints, in order) at t, then the corners at F + 3t + k.
    let mut next = Vec::with_capacity(4 * faces.len());
    next.extend_from_slice(&mids);
    for (&[a, b, c], &[ab, bc, ca]) in faces.iter().zip(&mids) {
        next.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c]]);
    }
    Subdivided { faces: next, mids, parents }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_two_triangles() {
        // ABC, BDC (the paper's Fig. 5): A=0, B=1, C=2, D=3.
        let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 1).unwrap();
        // v0=0: neighbours 1, 2 -> m01=4, m02=5; v0=1: 2 (from t0), 3 (from t1) -> m12=6, m13=7;
        // v0=2: 3 -> m23=8.
        assert_eq!(h.parents, vec![[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]);
        assert_eq!(h.faces[1].len(), 8);
        assert_eq!(h.faces[1][0], [4, 6, 5]);
        assert_eq!(h.faces[1][2], [0, 4, 5]);
        assert_eq!(h.level_of(3), 0);
        assert_eq!(h.level_of(4), 1);
        assert_eq!(h.level_range(1), 4..9);
    }

    #[test]
    fn verify_limits() {
        assert!(Hierarchy::build(3, &[[0, 1, 2]], MAX_LEVELS + 1).is_err());
        let many = vec![[0u32, 1, 2]; (1 << 12) + 1];
        assert!(Hierarchy::build(3, &many, 6).is_err());
    }
}
