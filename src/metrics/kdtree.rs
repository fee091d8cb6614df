//! A static 3-D k-d tree for nearest-neighbour queries over sample points.
//!
//! Built by median splits on the widest axis into one flat array (the points themselves,
//! reordered), so a query walks contiguous memory. Exact: it returns the true nearest point.

use crate::remesh::bvh::total_order_key;
use glam::DVec3;

const LEAF: usize = 8;

/// Nearest-neighbour index over a point set.
pub struct KdTree {
    points: Vec<DVec3>,
    /// Original index of each stored point.
    ids: Vec<u32>,
    nodes: Vec<Node>,
    /// Each node's bounding box (of its points), apart from the nodes: only a far child that
    /// the split plane does not prune reads its box.
    boxes: Vec<[DVec3; 2]>,
    /// Leaves searched so far, for the tests of pruning.
    #[cfg(test)]
    leaves: std::cell::Cell<usize>,
}

#[derive(Clone, Copy)]
struct Node {
    /// Leaf: range start; inner: split value.
    split: f64,
    start: u32,
    end: u32,
    axis: u8,
    /// Inner: index of the right child (left is next); leaf: u32::MAX.
    right: u32,
}

impl KdTree {
    /// A tree over `points` (indices into that slice).
    pub fn build(points: &[DVec3]) -> KdTree {
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF + 1);
        let mut boxes = Vec::with_capacity(nodes.capacity());
        if !points.is_empty() {
            let keys = std::array::from_fn(|axis| points.iter().map(|p| total_order_key(p[axis])).collect());
            build(points, &keys, &mut order, 0, &mut nodes, &mut boxes);
        }
        KdTree {
            points: order.iter().map(|&i| points[i as usize]).collect(),
            ids: order,
            nodes,
            boxes,
            #[cfg(test)]
            leaves: Default::default(),
        }
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `q`: (its index in the input, squared distance).
    pub fn nearest(&self, q: DVec3) -> Option<(u32, f64)> {
        self.nearest_hinted(q, None)
    }

    /// [`KdTree::nearest`], starting from a known point: `hint` is (id, squared distance to
    /// `q`), such as the answer for a neighbouring query, which bounds the search from the start.
    /// The distance found is the same; among points at exactly that distance the hint wins.
    pub fn nearest_hinted(&self, q: DVec3, hint: Option<(u32, f64)>) -> Option<(u32, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = hint.unwrap_or((0u32, f64::INFINITY));
        self.search(0, q, &mut best);
        Some(best)
    }

    /// Searches node `n`: the nearer side of the split first, then the farther one where both
    /// the split plane and the farther child's bounding box are nearer than the best so far.
    ///
    /// The plane alone, as this tested before, prunes almost nothing for a query far from the
    /// cloud: a mesh compared with a misplaced one (bunny_3k against stanford_bunny_36k, which
    /// is ten times smaller and inside it) took 260 s, and takes 5.0 s with the box. The plane
    /// comes first because it needs no memory, and for a query near the cloud it prunes as
    /// well: with the box alone, the pair took 2.7 s but capture-frame queries 13% longer. Either distance is
    /// summed as `length_squared` sums a point's, from per-axis gaps no larger than that
    /// point's, so a child is pruned only where none of its points can be strictly nearer: the
    /// answer, ties included, is what the plane test alone found.
    fn search(&self, n: usize, q: DVec3, best: &mut (u32, f64)) {
        let node = self.nodes[n];
        if node.right == u32::MAX {
            #[cfg(test)]
            self.leaves.set(self.leaves.get() + 1);
            for i in node.start as usize..node.end as usize {
                let d = (self.points[i] - q).length_squared();
                if d < best.1 {
                    *best = (self.ids[i], d);
                }
            }
            return;
        }
        let delta = q[node.axis as usize] - node.split;
        let (near, far) = if delta < 0.0 { (n + 1, node.right as usize) } else { (node.right as usize, n + 1) };
        self.search(near, q, best);
        if delta * delta < best.1 {
            let [lo, hi] = self.boxes[far];
            if (lo - q).max(q - hi).max(DVec3::ZERO).length_squared() < best.1 {
                self.search(far, q, best);
            }
        }
    }
}

/// Builds the subtree over `ids`. `keys[axis][i]` is point i's coordinate as an integer that
/// orders as `f64::total_cmp` does: the median split compares those, one flat array per axis,
/// where comparing through the points loaded two of them from anywhere in the cloud for every
/// comparison (the build was a third of `ztmesh metrics` on a capture frame). The comparisons
/// come out the same, so the tree is the same.
fn build(
    points: &[DVec3],
    keys: &[Vec<i64>; 3],
    ids: &mut [u32],
    offset: usize,
    nodes: &mut Vec<Node>,
    boxes: &mut Vec<[DVec3; 2]>,
) -> usize {
    let me = nodes.len();
    let end = (offset + ids.len()) as u32;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in ids.iter() {
        lo = lo.min(points[i as usize]);
        hi = hi.max(points[i as usize]);
    }
    if ids.len() <= LEAF {
        nodes.push(Node { split: 0.0, start: offset as u32, end, axis: 0, right: u32::MAX });
        boxes.push([lo, hi]);
        return me;
    }
    let ext = hi - lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = ids.len() / 2;
    let keys_of_axis = &keys[axis];
    ids.select_nth_unstable_by_key(mid, |&a| keys_of_axis[a as usize]);
    let split = points[ids[mid] as usize][axis];
    nodes.push(Node { split, start: offset as u32, end, axis: axis as u8, right: 0 });
    boxes.push([lo, hi]);
    let (l, r) = ids.split_at_mut(mid);
    build(points, keys, l, offset, nodes, boxes);
    let right = build(points, keys, r, offset + mid, nodes, boxes);
    nodes[me].right = right as u32;
    me
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_against_brute_force() {
        let mut s = 99u64;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<DVec3> = (0..2000).map(|_| DVec3::new(r(), r(), r())).collect();
        let t = KdTree::build(&pts);
        // Queries in and around the cloud, and far from it.
        for scale in [1.2, 30.0] {
            for _ in 0..300 {
                let q = (DVec3::new(r(), r(), r()) - 0.5) * scale + 0.5;
                let (_, d) = t.nearest(q).unwrap();
                let want = pts.iter().map(|p| (*p - q).length_squared()).fold(f64::INFINITY, f64::min);
                assert_eq!(d, want);
            }
        }
    }

    /// A query far from the cloud searches a few leaves, not most of them: the split planes
    /// alone cannot prune there (every plane is nearer than the cloud), the boxes do.
    #[test]
    fn far_queries_search_few_leaves() {
        // A 100 × 100 grid of points in the plane z = 0, and queries 50 grid widths above it.
        let pts: Vec<DVec3> = (0..10_000).map(|i| DVec3::new((i % 100) as f64, (i / 100) as f64, 0.0)).collect();
        let t = KdTree::build(&pts);
        let leaves = t.nodes.iter().filter(|n| n.right == u32::MAX).count();
        for q in [DVec3::new(50.3, 49.6, 50.0), DVec3::new(-20.0, 130.0, -40.0)] {
            t.leaves.set(0);
            let (i, d) = t.nearest(q).unwrap();
            let want = pts.iter().map(|p| (*p - q).length_squared()).fold(f64::INFINITY, f64::min);
            assert_eq!(((pts[i as usize] - q).length_squared(), d), (want, want));
            assert!(t.leaves.get() < leaves / 20, "{q}: {} of {leaves} leaves searched", t.leaves.get());
        }
    }
}
