//! The edge hierarchy as zerotrees (spec §9.2).
//!
//! Every edge of the level-k mesh (k < L) carries the coefficient of the vertex inserted at its
//! midpoint, so tree nodes are the vertices of levels 1..L, indexed `v − n0`. The roots are the
//! level-1 vertices, one per base edge. An edge's children are the four level-(k+1) edges of the
//! same orientation: its two halves and, in each adjacent sub-divided face, the interior edge
//! parallel to it (three on a boundary). For level-k face t = (a, b, c) with midpoints
//! (m_ab, m_bc, m_ca), centre face t and corner faces c0 = (a, m_ab, m_ca), c1 = (m_ab, b, m_bc),
//! c2 = (m_ca, m_bc, c) one level finer:
//!
//! | edge | halves | parallel interior edge |
//! |---|---|---|
//! | ab | c0 edge 0, c1 edge 0 | centre edge 1 (m_bc → m_ca) |
//! | bc | c1 edge 1, c2 edge 1 | centre edge 2 (m_ca → m_ab) |
//! | ca | c2 edge 2, c0 edge 2 | centre edge 0 (m_ab → m_bc) |
//!
//! Child order: the two halves as seen from the edge's first face (lowest index), then the
//! interior edges in face-index order. Every node at levels ≥ 2 has exactly one parent.

use crate::remesh::Hierarchy;

/// Zerotrees over the edge hierarchy: children lists in CSR form.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EdgeTree {
    /// `level_start[k − 1]..level_start[k]` are the nodes of level k (k = 1..=L).
    pub level_start: Vec<usize>,
    child_start: Vec<u32>,
    children: Vec<u32>,
    /// Each node's parent in the low 28 bits (all ones for a root) and min(level − 1, 3) in
    /// the top 4: the two things a `ctx` context needs, in one load.
    parent_level: Vec<u32>,
    /// Same-level mesh neighbours in CSR form (spec §9.2.1): `neighbours[neighbour_start[i]..
    /// neighbour_start[i + 1]]`.
    neighbour_start: Vec<u32>,
    neighbours: Vec<u32>,
    /// The same lists padded to four with [`EdgeTree::len`] (a slot past the nodes), when no
    /// node has more than four (always so on an edge-manifold hierarchy, where a node lies in at
    /// most two faces): the `ctx` coder updates them without a branch or a length lookup.
    neighbour_quads: Vec<[u32; 4]>,
}

const NO_PARENT: u32 = (1 << 28) - 1;

impl EdgeTree {
    /// The edge trees of a hierarchy (spec §9.2): every base edge a root, each edge's
    /// children the edges of the same orientation one level finer.
    pub fn build(h: &Hierarchy) -> EdgeTree {
        let n0 = h.base_vertices();
        let nodes = h.total_vertices() - n0;
        let levels = h.levels as usize;
        let level_start: Vec<usize> = (1..=levels + 1).map(|k| h.level_start[k] - n0).collect();
        let mut level_start_full = vec![0];
        level_start_full.extend_from_slice(&level_start[1..]);
        let mut incidences = vec![0u32; nodes];
        for k in 0..levels.saturating_sub(1) {
            for mids in &h.face_mids[k] {
                for &m in mids {
                    incidences[m as usize - n0] += 1;
                }
            }
        }
        let mut child_start = vec![0u32; nodes + 1];
        for i in 0..nodes {
            let n = if incidences[i] > 0 { 2 + incidences[i] } else { 0 };
            child_start[i + 1] = child_start[i] + n;
        }
        let mut children = vec![0u32; child_start[nodes] as usize];
        let mut fill: Vec<u32> = child_start[..nodes].to_vec();
        for k in 0..levels.saturating_sub(1) {
            let fk = h.faces[k].len();
            let finer = &h.face_mids[k + 1];
            for (t, mids) in h.face_mids[k].iter().enumerate() {
                let c = [fk + 3 * t, fk + 3 * t + 1, fk + 3 * t + 2];
                // (half 1 face, edge), (half 2 face, edge), centre edge — the table above.
                let table = [((c[0], 0), (c[1], 0), 1), ((c[1], 1), (c[2], 1), 2), ((c[2], 2), (c[0], 2), 0)];
                for (j, &((f1, e1), (f2, e2), ei)) in table.iter().enumerate() {
                    let node = mids[j] as usize - n0;
                    let at = &mut fill[node];
                    if *at == child_start[node] {
                        children[*at as usize] = finer[f1][e1] - n0 as u32;
                        children[*at as usize + 1] = finer[f2][e2] - n0 as u32;
                        *at += 2;
                    }
                    children[*at as usize] = finer[t][ei] - n0 as u32;
                    *at += 1;
                }
            }
        }
        // Node counts are bounded by the limits (2^24 level-L faces), far below 2^28.
        let mut parent_level = vec![NO_PARENT; nodes];
        for i in 0..nodes {
            for &c in &children[child_start[i] as usize..child_start[i + 1] as usize] {
                parent_level[c as usize] = i as u32;
            }
        }
        for k in 0..levels {
            let end = level_start_full.get(k + 1).copied().unwrap_or(nodes).min(nodes);
            for pl in &mut parent_level[level_start_full[k].min(end)..end] {
                *pl |= (k.min(3) as u32) << 28;
            }
        }
        // §9.2.1: for each level-(k−1) face, its three midpoints are each other's neighbours,
        // listed in face order.
        let mut neighbour_start = vec![0u32; nodes + 1];
        for mids in h.face_mids.iter().flatten() {
            for &m in mids {
                neighbour_start[m as usize - n0 + 1] += 2;
            }
        }
        for i in 0..nodes {
            neighbour_start[i + 1] += neighbour_start[i];
        }
        let mut neighbours = vec![0u32; neighbour_start[nodes] as usize];
        let mut fill: Vec<u32> = neighbour_start[..nodes].to_vec();
        for mids in h.face_mids.iter().flatten() {
            for j in 0..3 {
                let node = mids[j] as usize - n0;
                for other in [mids[(j + 1) % 3], mids[(j + 2) % 3]] {
                    neighbours[fill[node] as usize] = other - n0 as u32;
                    fill[node] += 1;
                }
            }
        }
        let pad = nodes as u32;
        let neighbour_quads = if (0..nodes).all(|i| neighbour_start[i + 1] - neighbour_start[i] <= 4) {
            (0..nodes)
                .map(|i| {
                    let mut q = [pad; 4];
                    let list = &neighbours[neighbour_start[i] as usize..neighbour_start[i + 1] as usize];
                    q[..list.len()].copy_from_slice(list);
                    q
                })
                .collect()
        } else {
            Vec::new()
        };
        EdgeTree {
            level_start: level_start_full,
            child_start,
            children,
            parent_level,
            neighbour_start,
            neighbours,
            neighbour_quads,
        }
    }

    /// Node `i`'s same-level mesh neighbours (spec §9.2.1).
    #[inline]
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.neighbours[self.neighbour_start[i] as usize..self.neighbour_start[i + 1] as usize]
    }

    /// Node `i`'s neighbours padded to four with [`EdgeTree::len`], or `None` when some node
    /// of the tree has more than four (a non-manifold hierarchy).
    #[inline]
    pub fn neighbour_quad(&self, i: usize) -> Option<&[u32; 4]> {
        self.neighbour_quads.get(i)
    }

    /// Node `i`'s parent, or `None` for a root.
    #[inline]
    pub fn parent(&self, i: usize) -> Option<usize> {
        let p = self.parent_level[i] & NO_PARENT;
        (p != NO_PARENT).then_some(p as usize)
    }

    /// min(level − 1, 3) of node `i` (0 for the roots).
    #[inline]
    pub fn level_class(&self, i: usize) -> usize {
        (self.parent_level[i] >> 28) as usize
    }

    /// Number of nodes (coefficients of levels 1..L).
    pub fn len(&self) -> usize {
        self.child_start.len() - 1
    }

    /// Whether there is no node (L = 0).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The children of node `i`.
    #[inline]
    pub fn children(&self, i: usize) -> &[u32] {
        &self.children[self.child_start[i] as usize..self.child_start[i + 1] as usize]
    }

    /// Number of levels L (the roots are level 1).
    pub fn levels(&self) -> usize {
        self.level_start.len() - 1
    }

    /// Number of nodes with children: levels 1..L − 1, which come first (0 when L ≤ 1).
    pub fn inner_nodes(&self) -> usize {
        match self.levels() {
            0 => 0,
            l => self.level_start[l - 1],
        }
    }

    /// Number of roots (= unique base edges).
    pub fn roots(&self) -> usize {
        self.level_start.get(1).copied().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_two_triangle_tree() {
        // ABC, BDC: 5 base edges; the shared edge BC has 4 children, the others 3.
        let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 2).unwrap();
        let t = EdgeTree::build(&h);
        assert_eq!(t.roots(), 5);
        assert_eq!(t.len(), 5 + 16);
        // Node 2 is vertex 6 = mid(B, C), the shared edge.
        assert_eq!(h.parent(6), [1, 2]);
        let sizes: Vec<usize> = (0..5).map(|i| t.children(i).len()).collect();
        assert_eq!(sizes, vec![3, 3, 4, 3, 3]);
        let mut all: Vec<u32> = (0..5).flat_map(|i| t.children(i).to_vec()).collect();
        all.sort_unstable();
        assert_eq!(all, (5..21).collect::<Vec<u32>>(), "every level-2 node has exactly one parent");
        for i in 5..21 {
            assert!(t.children(i).is_empty(), "level-L nodes are leaves");
        }
        assert_eq!(t.levels(), 2);
        for i in 0..t.len() {
            let last_level = i >= t.level_start[t.levels() - 1];
            assert_eq!(last_level, t.children(i).is_empty(), "node {i}: leaves are exactly level L");
        }
    }

    #[test]
    fn verify_neighbours_share_a_face_and_a_level() {
        let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 3).unwrap();
        let t = EdgeTree::build(&h);
        let n0 = 4;
        for i in 0..t.len() {
            let nb = t.neighbours(i);
            let [p, q] = h.parent(i + n0);
            // Interior edges lie in two faces of the coarser level, boundary edges in one.
            let faces = h.faces[h.level_of(i + n0) - 1].iter().filter(|f| f.contains(&p) && f.contains(&q)).count();
            assert_eq!(nb.len(), 2 * faces, "node {i}");
            for &j in nb {
                let j = j as usize;
                assert_ne!(i, j);
                assert_eq!(h.level_of(j + n0), h.level_of(i + n0), "same level");
                assert!(t.neighbours(j).contains(&(i as u32)), "symmetric: {i} {j}");
                // Mid-points of two edges of one face share that face's corner.
                let [a, b] = h.parent(j + n0);
                assert!([a, b].iter().any(|v| *v == p || *v == q), "{i} and {j} share a corner");
            }
        }
    }

    #[test]
    fn verify_children_are_halves_and_parallel_edges() {
        let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 2).unwrap();
        let t = EdgeTree::build(&h);
        let n0 = 4;
        // Geometric check: with A, B, C, D placed in the plane, every child edge is parallel to
        // its parent edge and half as long.
        let base = [
            glam::DVec3::new(0.0, 0.0, 0.0),
            glam::DVec3::new(4.0, 0.0, 0.0),
            glam::DVec3::new(1.0, 3.0, 0.0),
            glam::DVec3::new(5.0, 3.5, 0.0),
        ];
        let pos = h.subdivide_positions(&base);
        for node in 0..t.roots() {
            let [p, q] = h.parent(node + n0);
            let e = pos[q as usize] - pos[p as usize];
            for &c in t.children(node) {
                let [a, b] = h.parent(c as usize + n0);
                let f = pos[b as usize] - pos[a as usize];
                assert!(e.cross(f).length() < 1e-9, "child {c} not parallel");
                assert!((f.length() * 2.0 - e.length()).abs() < 1e-9);
            }
        }
    }
}
