//! A static 3-D k-d tree for nearest-neighbour queries over sample points.
//!
//! Built by median splits on the widest axis into one flat array (the points themselves,
//! reordered), so a query walks contiguous memory. Exact: it returns the true nearest point.

use glam::DVec3;

const LEAF: usize = 8;

/// Nearest-neighbour index over a point set.
pub struct KdTree {
    points: Vec<DVec3>,
    /// Original index of each stored point.
    ids: Vec<u32>,
    nodes: Vec<Node>,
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
    pub fn build(points: &[DVec3]) -> KdTree {
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF + 1);
        if !points.is_empty() {
            build(points, &mut order, 0, &mut nodes);
        }
        KdTree { points: order.iter().map(|&i| points[i as usize]).collect(), ids: order, nodes }
    }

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

    fn search(&self, n: usize, q: DVec3, best: &mut (u32, f64)) {
        let node = self.nodes[n];
        if node.right == u32::MAX {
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
            self.search(far, q, best);
        }
    }
}

fn build(points: &[DVec3], ids: &mut [u32], offset: usize, nodes: &mut Vec<Node>) -> usize {
    let me = nodes.len();
    let end = (offset + ids.len()) as u32;
    if ids.len() <= LEAF {
        nodes.push(Node { split: 0.0, start: offset as u32, end, axis: 0, right: u32::MAX });
        return me;
    }
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in ids.iter() {
        lo = lo.min(points[i as usize]);
        hi = hi.max(points[i as usize]);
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
    ids.select_nth_unstable_by(mid, |&a, &b| points[a as usize][axis].total_cmp(&points[b as usize][axis]));
    let split = points[ids[mid] as usize][axis];
    nodes.push(Node { split, start: offset as u32, end, axis: axis as u8, right: 0 });
    let (l, r) = ids.split_at_mut(mid);
    build(points, l, offset, nodes);
    let right = build(points, r, offset + mid, nodes);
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
        for _ in 0..300 {
            let q = DVec3::new(r(), r(), r()) * 1.2 - 0.1;
            let (_, d) = t.nearest(q).unwrap();
            let want = pts.iter().map(|p| (*p - q).length_squared()).fold(f64::INFINITY, f64::min);
            assert_eq!(d, want);
        }
    }
}
