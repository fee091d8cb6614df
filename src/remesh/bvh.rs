//! Exact closest point on a triangle mesh, over a bounding-volume hierarchy and a cell grid.
//!
//! The BVH is built once per input frame by median splits on the longest axis (leaves of up to
//! `LEAF_SIZE` (4) triangles, nodes in one flat array, depth-first, for cache locality). A query
//! descends nearer child first and prunes boxes farther than the best distance found so far.
//!
//! Queries with a hint (closest point) or a seed (line) first try the cell grid of
//! [`super::cells`]: the hint's distance bounds a ball, and only the triangles listed in the
//! cells that ball overlaps can be nearer, so a local query skips the BVH's descent. A ball that
//! spans too many cells goes to the BVH; either way the answer is exact, and exact ties go to
//! the first triangle in storage order ([`Closest`]), so the answer does not depend on which
//! path ran or on the hint. On a basketball_player frame this halves the front end's
//! closest-point queries (75,782 level-3 points: 63 → 29 ms; per query 1.6 cells, 16 triangle
//! boxes and 6 exact distances) and the normal-line queries with them (55 → 20 ms).
//!
//! Measured on a basketball_player frame before the grid (75,782 level-3 points, about 0.8 µs per
//! query: 26 nodes and 9 triangles visited, close to the floor of a root-to-leaf descent) and not
//! kept: f32 node boxes rounded outwards (32-byte nodes, half the traffic: no faster, so the cost
//! is the work per node, not memory), and starting each subdivided vertex from the nearer of its
//! two parents' triangles instead of the previous point's (1% faster), and a hinted query that
//! starts at the hint's leaf and climbs to the root, searching the siblings the bound still
//! reaches (66.1 against 65.9 ms for the 75,782 points: the sphere around a point reaches
//! several leaves anyway, and in a BVH, unlike a grid, no box's region is its own).
//!
//! Also measured and not kept (twenty-eighth session): for a normal displacement, the line
//! first (to `NORMAL_REACH` times the hint's distance, which bounds the closest distance from
//! above), then only a test that no triangle lies within the hit's distance over
//! `NORMAL_REACH`, where the closest-point query searches the larger ball of the closest
//! distance. The same vectors for all 75,782 points of a basketball_player frame, and the test
//! let 99% of the hits through, but 85.6–88.5 ms against 62.8–64.5 ms for
//! [`Bvh::closest_and_line`] (seven alternating runs): the line query without the closest
//! query's box distances of the home cell, over a longer segment, costs more than the
//! closest-point query it saves.
//!
//! This work is based on: C. Ericson, *Real-Time Collision Detection*, §5.1.5 (closest point on
//! a triangle, Voronoi-region tests).

use super::cells::{CellGrid, MAX_CELLS_PER_QUERY};
use crate::mesh::Mesh;
use glam::DVec3;

const LEAF_SIZE: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle in `order`; inner: index of the right child (left is next).
    index: u32,
    /// Leaf: triangle count; inner: 0.
    count: u32,
}

/// A BVH over a mesh's triangles.
pub struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<[DVec3; 3]>,
    /// The input face index of each stored triangle.
    order: Vec<u32>,
    /// Each stored triangle's bounding box.
    boxes: Vec<[DVec3; 2]>,
    /// The same triangles binned into cells, for hinted queries (see [`super::cells`]).
    cells: Option<CellGrid>,
}

/// The result of a closest-point query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// The closest point on the surface.
    pub point: DVec3,
    /// Its squared distance from the query point.
    pub dist2: f64,
    /// The triangle's position in the BVH's storage order (see [`Bvh::triangle_order`]).
    pub triangle: u32,
}

impl Closest {
    /// Whether triangle `t` at squared distance `d2` is the better answer: nearer, or as near
    /// and earlier in storage order. Exact ties are common (a closest point on a vertex or an
    /// edge is as near on every triangle around it), and breaking them by index makes the
    /// answer, the triangle included, the same whatever the search visits first: the BVH, the
    /// cells, any hint. (D2 PSNR takes that triangle's normal.)
    #[inline]
    fn beaten_by(&self, d2: f64, t: u32) -> bool {
        d2 < self.dist2 || (d2 == self.dist2 && t < self.triangle)
    }
}

impl Bvh {
    /// A BVH over `mesh`'s triangles, and the cell grid for hinted queries where one helps.
    pub fn build(mesh: &Mesh) -> Bvh {
        let tris: Vec<[DVec3; 3]> = mesh.faces.iter().map(|f| f.map(|v| mesh.positions[v as usize])).collect();
        let mut ids: Vec<u32> = (0..tris.len() as u32).collect();
        let centroids: Vec<DVec3> = tris.iter().map(|t| (t[0] + t[1] + t[2]) / 3.0).collect();
        let input = BuildInput {
            boxes: tris.iter().map(triangle_box).collect(),
            keys: std::array::from_fn(|axis| centroids.iter().map(|c| total_order_key(c[axis])).collect()),
            centroids,
        };
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_SIZE + 1);
        if !tris.is_empty() {
            build_node(&input, &mut ids, 0, &mut nodes);
        }
        // Store triangles in leaf order so a leaf's triangles are contiguous.
        let tris: Vec<[DVec3; 3]> = ids.iter().map(|&i| tris[i as usize]).collect();
        let boxes: Vec<[DVec3; 2]> = tris.iter().map(triangle_box).collect();
        let edges: f64 =
            tris.iter().map(|t| (t[1] - t[0]).length() + (t[2] - t[1]).length() + (t[0] - t[2]).length()).sum();
        let cells = CellGrid::build(&boxes, edges / (3 * tris.len()).max(1) as f64);
        Bvh { nodes, tris, order: ids, boxes, cells }
    }

    /// Maps [`Closest::triangle`] (the BVH's storage order) to the input face index.
    pub fn triangle_order(&self) -> &[u32] {
        &self.order
    }

    /// The closest point of the mesh to `p`; `None` for an empty mesh.
    pub fn closest(&self, p: DVec3) -> Option<Closest> {
        self.closest_hinted(p, None)
    }

    /// [`Bvh::closest`], starting from the distance to triangle `hint` (an index into this
    /// BVH's order, as [`Closest::triangle`] gives): a near guess, such as the answer for a
    /// neighbouring point, bounds the search from the start and prunes most of the tree. The
    /// answer is the same with any hint or none: the nearest triangle, and among triangles at
    /// exactly the same distance the first in storage order.
    pub fn closest_hinted(&self, p: DVec3, hint: Option<u32>) -> Option<Closest> {
        self.closest_keeping(p, hint, &mut HomeBoxes::default())
    }

    /// [`Bvh::closest_hinted`], keeping the box distances of the point's own cell in `home`
    /// where the cell grid answered (for [`Bvh::closest_and_line`]).
    fn closest_keeping(&self, p: DVec3, hint: Option<u32>, home: &mut HomeBoxes) -> Option<Closest> {
        home.len = None;
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = Closest { point: DVec3::ZERO, dist2: f64::INFINITY, triangle: 0 };
        if let Some(t) = hint.and_then(|h| self.tris.get(h as usize).map(|t| (h, t))) {
            let q = closest_on_triangle(p, t.1[0], t.1[1], t.1[2]);
            best = Closest { point: q, dist2: (q - p).length_squared(), triangle: t.0 };
            if let Some(found) = self.closest_in_cells(p, best, home) {
                return Some(found);
            }
        }
        // Each entry carries its box distance, computed once when it was pushed.
        let mut stack: [(u32, f64); 64] = [(0, 0.0); 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (at, d2) = stack[sp];
            if d2 > best.dist2 {
                continue;
            }
            let node = &self.nodes[at as usize];
            if node.count > 0 {
                let first = node.index as usize;
                for (k, t) in self.tris[first..first + node.count as usize].iter().enumerate() {
                    let q = closest_on_triangle(p, t[0], t[1], t[2]);
                    let d2 = (q - p).length_squared();
                    if best.beaten_by(d2, (first + k) as u32) {
                        best = Closest { point: q, dist2: d2, triangle: (first + k) as u32 };
                    }
                }
            } else {
                let (left, right) = (at + 1, node.index);
                let (dl, dr) = (box_dist2(&self.nodes[left as usize], p), box_dist2(&self.nodes[right as usize], p));
                // Push the farther child first so the nearer one is popped next; a child already
                // out of reach is not pushed at all.
                let (near, far) = if dl <= dr { ((left, dl), (right, dr)) } else { ((right, dr), (left, dl)) };
                if sp + 2 <= stack.len() {
                    if far.1 <= best.dist2 {
                        stack[sp] = far;
                        sp += 1;
                    }
                    if near.1 <= best.dist2 {
                        stack[sp] = near;
                        sp += 1;
                    }
                }
            }
        }
        Some(best)
    }
}

impl Bvh {
    /// The closest point to `p` among the triangles in the cells that the ball of `best`'s
    /// distance overlaps, starting from `best`; `None` when there is no grid or the ball spans
    /// too many cells. Every triangle nearer than `best` has a point in that ball, so in one of
    /// those cells: the answer is exact. Where it answers from its batch of the home cell,
    /// that cell's box distances are left in `keep`; otherwise `keep.len` is untouched.
    fn closest_in_cells(&self, p: DVec3, mut best: Closest, keep: &mut HomeBoxes) -> Option<Closest> {
        let cells = self.cells.as_ref()?;
        // `best` always holds a triangle's exact distance here (the hint's, to begin with), so
        // a triangle that is `best` already is skipped: its distance again would change
        // nothing. (The hint is usually in the point's own cell.)
        let consider = |t: u32, best: &mut Closest| {
            let b = &self.boxes[t as usize];
            if box_dist2_of(b[0], b[1], p) <= best.dist2 && t != best.triangle {
                self.exact(p, t, best);
            }
        };
        // The point's own cell first: its triangles usually shrink the ball to inside it. The
        // one whose box is nearest goes first, as it is usually the answer; after it most
        // boxes are out of reach and need no exact distance. (The answer does not depend on
        // the order, see [`Closest`].)
        let home = cells.cell_of(p);
        let own = cells.triangles(home);
        let batched = own.len() <= HOME_BATCH;
        if batched {
            let near = &mut keep.near;
            let (mut first, mut least) = (usize::MAX, f64::INFINITY);
            for (k, &t) in own.iter().enumerate() {
                let b = &self.boxes[t as usize];
                near[k] = box_dist2_of(b[0], b[1], p);
                if near[k] < least {
                    (first, least) = (k, near[k]);
                }
            }
            if first != usize::MAX && least <= best.dist2 && own[first] != best.triangle {
                self.exact(p, own[first], &mut best);
            }
            for (k, &t) in own.iter().enumerate() {
                if k != first && near[k] <= best.dist2 && t != best.triangle {
                    self.exact(p, t, &mut best);
                }
            }
        } else {
            for &t in own {
                consider(t, &mut best);
            }
        }
        for &t in cells.oversized() {
            consider(t, &mut best);
        }
        // Widened a little so that rounding in p ± r never excludes a cell.
        let r = best.dist2.sqrt() * (1.0 + 1e-9) + 1e-12;
        let range = cells.range(p - r, p + r);
        if range.len() > MAX_CELLS_PER_QUERY {
            return None;
        }
        cells.for_each_triangle_except(range, Some(home), |t| consider(t, &mut best));
        if batched {
            (keep.cell, keep.len) = (home, Some(own.len()));
        }
        Some(best)
    }
}

/// The largest home cell whose box distances [`Bvh::closest_in_cells`] keeps on the stack.
const HOME_BATCH: usize = 64;

/// The squared box distances from a query point to the triangles of its own cell, as a
/// closest-point query computed them (`near[k]` for the cell's k-th triangle); `len` is `None`
/// when the query did not go through the cell grid's batch.
struct HomeBoxes {
    cell: usize,
    len: Option<usize>,
    near: [f64; HOME_BATCH],
}

/// Scratch space for [`Bvh::closest_and_line_with`]; what it holds between queries is never
/// read (each query sets what it uses).
#[derive(Default)]
pub struct QueryScratch {
    home: HomeBoxes,
}

impl Default for HomeBoxes {
    fn default() -> Self {
        HomeBoxes { cell: 0, len: None, near: [0.0; HOME_BATCH] }
    }
}

impl Bvh {
    /// The exact distance from `p` to triangle `t`, into `best` if it is the better answer.
    #[inline]
    fn exact(&self, p: DVec3, t: u32, best: &mut Closest) {
        let [a, b, c] = self.tris[t as usize];
        let q = closest_on_triangle(p, a, b, c);
        let d2 = (q - p).length_squared();
        if best.beaten_by(d2, t) {
            *best = Closest { point: q, dist2: d2, triangle: t };
        }
    }
}

/// The result of a line query: the hit nearest the origin along `o + t·dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineHit {
    /// Signed line parameter (in units of `dir`'s length): the hit is at `o + t·dir`.
    pub t: f64,
    /// The triangle hit, in the BVH's storage order.
    pub triangle: u32,
}

impl Bvh {
    /// The intersection of the line `o + t·dir` with the mesh that has the smallest `|t|`, among
    /// `|t| ≤ t_max`; both directions count (a displacement along the normal may point in or out).
    /// Triangles are two-sided. `None` when nothing is hit within `t_max`.
    pub fn nearest_on_line(&self, o: DVec3, dir: DVec3, t_max: f64) -> Option<LineHit> {
        self.nearest_on_line_seeded(o, dir, t_max, None)
    }

    /// [`Bvh::nearest_on_line`], first trying triangle `seed` (an index into this BVH's order,
    /// such as the point's closest triangle): a hit there shortens the segment the traversal
    /// has to cover. The hit found is the same, up to ties.
    pub fn nearest_on_line_seeded(&self, o: DVec3, dir: DVec3, t_max: f64, seed: Option<u32>) -> Option<LineHit> {
        self.nearest_on_line_from(o, dir, t_max, seed, None)
    }

    /// [`Bvh::nearest_on_line_seeded`], with `home`, the box distances of `o`'s own cell that
    /// a closest-point query from `o` kept (see [`Bvh::closest_and_line`]).
    fn nearest_on_line_from(
        &self,
        o: DVec3,
        dir: DVec3,
        t_max: f64,
        seed: Option<u32>,
        home: Option<&HomeBoxes>,
    ) -> Option<LineHit> {
        if self.nodes.is_empty() || t_max.is_nan() || t_max <= 0.0 || dir == DVec3::ZERO {
            return None;
        }
        let inv = dir.recip();
        let mut best: Option<LineHit> = None;
        let mut reach = t_max;
        if let Some((k, t)) = seed.and_then(|k| self.tris.get(k as usize).map(|t| (k, t)))
            && let Some(s) = line_triangle(o, dir, t[0], t[1], t[2])
            && s.abs() <= reach
        {
            best = Some(LineHit { t: s, triangle: k });
            reach = s.abs();
        }
        if let Some(found) = self.nearest_on_line_in_cells(o, dir, inv, reach, best, home) {
            return found;
        }
        let mut stack: [u32; 64] = [0; 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let at = stack[sp];
            let node = &self.nodes[at as usize];
            if !slab_overlaps(node, o, inv, reach) {
                continue;
            }
            if node.count > 0 {
                let first = node.index as usize;
                for (k, t) in self.tris[first..first + node.count as usize].iter().enumerate() {
                    if let Some(s) = line_triangle(o, dir, t[0], t[1], t[2])
                        && s.abs() <= reach
                        && best.is_none_or(|b| s.abs() < b.t.abs())
                    {
                        best = Some(LineHit { t: s, triangle: (first + k) as u32 });
                        reach = s.abs();
                    }
                }
            } else if sp + 2 <= stack.len() {
                stack[sp] = node.index;
                stack[sp + 1] = at + 1;
                sp += 2;
            }
        }
        best
    }
}

impl Bvh {
    /// The closest point to `p` and, for a non-zero `dir`, the hit [`Bvh::nearest_on_line_seeded`]
    /// gives along `p + t·dir` within `reach_factor` times the closest distance, seeded with the
    /// closest triangle: the two queries of a normal displacement, with the same answers as
    /// running them one after the other.
    ///
    /// The line's segment lies mostly in the point's own cell, whose triangles' box distances
    /// the closest-point query has just computed. A triangle whose box is farther from `p` than
    /// the segment reaches cannot meet it, so only the few near ones are looked at. Where the
    /// grid cannot answer, the ordinary line query runs.
    pub fn closest_and_line(
        &self,
        p: DVec3,
        hint: Option<u32>,
        dir: DVec3,
        reach_factor: f64,
    ) -> Option<(Closest, Option<LineHit>)> {
        self.closest_and_line_with(&mut QueryScratch::default(), p, hint, dir, reach_factor)
    }

    /// [`Bvh::closest_and_line`] with the caller's scratch space, for a loop of queries (it
    /// saves clearing half a kilobyte per query).
    pub fn closest_and_line_with(
        &self,
        scratch: &mut QueryScratch,
        p: DVec3,
        hint: Option<u32>,
        dir: DVec3,
        reach_factor: f64,
    ) -> Option<(Closest, Option<LineHit>)> {
        let home = &mut scratch.home;
        let c = self.closest_keeping(p, hint, home)?;
        if dir == DVec3::ZERO {
            return Some((c, None));
        }
        let t_max = reach_factor * c.dist2.sqrt();
        Some((c, self.nearest_on_line_from(p, dir, t_max, Some(c.triangle), Some(home))))
    }

    /// [`Bvh::nearest_on_line_seeded`] over the cells that the segment `|t| ≤ reach` overlaps,
    /// from `best` (the seed's hit); `None` when there is no grid or the segment's box spans too
    /// many cells. Every hit within reach is on a triangle listed in one of those cells.
    ///
    /// With `home` (box distances from `o` to its own cell's triangles), that cell's triangles
    /// whose box is farther from `o` than the segment reaches are skipped: they cannot meet it.
    /// The others get the same tests in the same order.
    fn nearest_on_line_in_cells(
        &self,
        o: DVec3,
        dir: DVec3,
        inv: DVec3,
        mut reach: f64,
        mut best: Option<LineHit>,
        home: Option<&HomeBoxes>,
    ) -> Option<Option<LineHit>> {
        let cells = self.cells.as_ref()?;
        if !reach.is_finite() {
            return None;
        }
        let half = (dir * reach).abs() * (1.0 + 1e-9) + DVec3::splat(1e-12);
        let range = cells.range(o - half, o + half);
        if range.len() > MAX_CELLS_PER_QUERY {
            return None;
        }
        let (seg_lo, seg_hi) = (o - half, o + half);
        let reach_at_start = reach;
        // The seed's hit, if it had one, is `best` already: tested again it would change
        // nothing, so it is skipped.
        let seed = best.map(|h| h.triangle);
        let mut consider = |t: u32| {
            if Some(t) == seed {
                return;
            }
            let b = &self.boxes[t as usize];
            // The segment's box first (most of a cell's triangles are outside it), then the
            // slab test at the current reach.
            if !(b[0].cmple(seg_hi) & b[1].cmpge(seg_lo)).all() || !slab_overlaps_box(b[0], b[1], o, inv, reach) {
                return;
            }
            let [a, b, c] = self.tris[t as usize];
            if let Some(s) = line_triangle(o, dir, a, b, c)
                && s.abs() <= reach
                && best.is_none_or(|h| s.abs() < h.t.abs())
            {
                best = Some(LineHit { t: s, triangle: t });
                reach = s.abs();
            }
        };
        // A box that meets the segment's box is within |half| of o (widened against rounding).
        let bound = half.length_squared() * (1.0 + 1e-6) + 1e-300;
        let near = home.and_then(|h| Some((h.cell, &h.near[..h.len?])));
        // A hit at o + t·dir is on a triangle listed in the cell that contains that point, so
        // a cell of the range that the segment does not pass through is skipped whole.
        cells.for_each_cell_box(range, |c, lo, hi| match near {
            Some((cell, near)) if c == cell => {
                for (&t, &d) in cells.triangles(c).iter().zip(near) {
                    if d <= bound {
                        consider(t);
                    }
                }
            }
            _ => {
                if slab_overlaps_box(lo, hi, o, inv, reach_at_start) {
                    cells.triangles(c).iter().for_each(|&t| consider(t));
                }
            }
        });
        for &t in cells.oversized() {
            consider(t);
        }
        Some(best)
    }
}

/// Whether the segment `o + t·dir`, `t ∈ [−reach, reach]`, meets the node's box (slab test;
/// `inv` is `1/dir` componentwise, infinite for a zero component).
fn slab_overlaps(n: &Node, o: DVec3, inv: DVec3, reach: f64) -> bool {
    slab_overlaps_box(n.lo, n.hi, o, inv, reach)
}

#[inline]
fn slab_overlaps_box(blo: DVec3, bhi: DVec3, o: DVec3, inv: DVec3, reach: f64) -> bool {
    let (mut lo, mut hi) = (-reach, reach);
    for k in 0..3 {
        if inv[k].is_infinite() {
            if o[k] < blo[k] || o[k] > bhi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((blo[k] - o[k]) * inv[k], (bhi[k] - o[k]) * inv[k]);
        lo = max(lo, min(a, b));
        hi = min(hi, max(a, b));
    }
    lo <= hi
}

/// `a.max(b)` and `a.min(b)` for values that are never NaN (coordinates are finite, and the
/// slab test handles infinite `1/dir` apart), as one `maxsd`/`minsd` each: `f64::max`'s NaN
/// handling takes seven instructions, and the box tests of the queries are made of these.
/// Where the two differ (±0), every use squares the result or only compares it.
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

#[inline(always)]
fn vmax(a: DVec3, b: DVec3) -> DVec3 {
    DVec3::new(max(a.x, b.x), max(a.y, b.y), max(a.z, b.z))
}

#[inline(always)]
fn vmin(a: DVec3, b: DVec3) -> DVec3 {
    DVec3::new(min(a.x, b.x), min(a.y, b.y), min(a.z, b.z))
}

fn triangle_box(t: &[DVec3; 3]) -> [DVec3; 2] {
    [vmin(vmin(t[0], t[1]), t[2]), vmax(vmax(t[0], t[1]), t[2])]
}

/// Line–triangle intersection (Möller–Trumbore, two-sided): the parameter `t` with
/// `o + t·dir` on the triangle, or `None` if the line misses it or lies in its plane.
// Forced inline, as `closest_on_triangle` is: see there.
#[inline(always)]
pub fn line_triangle(o: DVec3, dir: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let pv = dir.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-12 * e1.length_squared().max(e2.length_squared()) * dir.length() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(pv) * inv;
    if !(-1e-12..=1.0 + 1e-12).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < -1e-12 || u + v > 1.0 + 1e-12 {
        return None;
    }
    Some(e2.dot(q) * inv)
}

fn box_dist2(n: &Node, p: DVec3) -> f64 {
    box_dist2_of(n.lo, n.hi, p)
}

#[inline]
fn box_dist2_of(lo: DVec3, hi: DVec3, p: DVec3) -> f64 {
    let d = vmax(vmax(lo - p, DVec3::ZERO), p - hi);
    d.length_squared()
}

/// What [`build_node`] reads per input triangle: its box and centroid, and each axis of the
/// centroids on its own, so that the median split's comparisons read one array of keys (as
/// [`total_order_key`]s: one integer comparison each).
struct BuildInput {
    boxes: Vec<[DVec3; 2]>,
    centroids: Vec<DVec3>,
    keys: [Vec<i64>; 3],
}

/// `x` as an integer that orders as [`f64::total_cmp`] orders the floats: the transform it
/// makes on every comparison, made once per key.
pub(crate) fn total_order_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ (((bits >> 63) as u64) >> 1) as i64
}

fn build_node(input: &BuildInput, ids: &mut [u32], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let (mut clo, mut chi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in ids.iter() {
        clo = vmin(clo, input.centroids[i as usize]);
        chi = vmax(chi, input.centroids[i as usize]);
    }
    let me = nodes.len() as u32;
    let (lo, hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    nodes.push(Node { lo, hi, index: offset as u32, count: ids.len() as u32 });
    let ext = chi - clo;
    // Depth is bounded by ~log2(n) thanks to median splits, far below the 64-entry query stack.
    if ids.len() <= LEAF_SIZE || ext.max_element() <= 0.0 {
        // A leaf's box from its triangles'; an inner node's, below, from its children's.
        for &i in ids.iter() {
            let b = &input.boxes[i as usize];
            let n = &mut nodes[me as usize];
            (n.lo, n.hi) = (vmin(n.lo, b[0]), vmax(n.hi, b[1]));
        }
        return me;
    }
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = ids.len() / 2;
    let keys = &input.keys[axis];
    ids.select_nth_unstable_by_key(mid, |&a| keys[a as usize]);
    let (left, right) = ids.split_at_mut(mid);
    build_node(input, left, offset, nodes);
    let r = build_node(input, right, offset + mid, nodes);
    let (l, rn) = (nodes[me as usize + 1], nodes[r as usize]);
    let n = &mut nodes[me as usize];
    (n.lo, n.hi, n.index, n.count) = (vmin(l.lo, rn.lo), vmax(l.hi, rn.hi), r, 0);
    me
}

/// Closest point to `p` on triangle `abc` (Ericson §5.1.5). Degenerate triangles work too.
// Forced inline: LLVM kept it out of line, called through the GOT from another codegen unit,
// and every call spilled the query's live floats (every xmm register is caller-saved).
// Inlined, the remesh stage of a basketball_player frame runs 1.3% fewer instructions and
// 2–4% faster (same streams); plain `#[inline]` was not enough to make LLVM inline it.
#[inline(always)]
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        // Degenerate (collinear) triangle: fall back to the closest of its edges.
        let cands = [seg(p, a, b), seg(p, b, c), seg(p, c, a)];
        return cands
            .into_iter()
            .min_by(|x, y| (*x - p).length_squared().total_cmp(&(*y - p).length_squared()))
            .unwrap_or(a);
    }
    let v = vb / denom;
    let w = vc / denom;
    a + ab * v + ac * w
}

fn seg(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let d = b - a;
    let l = d.length_squared();
    if l <= 0.0 {
        return a;
    }
    a + d * ((p - a).dot(d) / l).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::synth::icosphere;

    /// A seeded source of values uniform in [−1, 1) (an LCG: the tests need no crate for it).
    fn uniform(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// The squared distance from `p` to the mesh, by brute force.
    fn brute_closest(m: &Mesh, p: DVec3) -> f64 {
        m.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|v| m.positions[v as usize]);
                (closest_on_triangle(p, a, b, c) - p).length_squared()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The smallest `|t|` of the line's hits with `|t| ≤ reach`, by brute force.
    fn brute_line(m: &Mesh, o: DVec3, dir: DVec3, reach: f64) -> Option<f64> {
        m.faces
            .iter()
            .filter_map(|f| {
                let [a, b, c] = f.map(|v| m.positions[v as usize]);
                line_triangle(o, dir, a, b, c)
            })
            .map(f64::abs)
            .filter(|t| *t <= reach)
            .min_by(f64::total_cmp)
    }

    #[test]
    fn verify_against_brute_force() {
        let m = icosphere(3);
        let bvh = Bvh::build(&m);
        let mut rnd = uniform(12345);
        for k in 0..200u32 {
            let p = DVec3::new(rnd(), rnd(), rnd()) * 2.0;
            let got = bvh.closest(p).unwrap();
            let want = brute_closest(&m, p);
            assert!((got.dist2 - want).abs() < 1e-12, "{} vs {}", got.dist2, want);
            // Any hint, near or far, gives the same distance.
            let hinted = bvh.closest_hinted(p, Some(k * 7919 % m.faces.len() as u32)).unwrap();
            assert!((hinted.dist2 - want).abs() < 1e-12, "hinted {} vs {}", hinted.dist2, want);
            assert!((hinted.point - p).length_squared() - hinted.dist2 < 1e-12);
        }
        assert!(bvh.closest_hinted(DVec3::ZERO, Some(u32::MAX)).is_some(), "a bad hint is ignored");
    }

    #[test]
    fn verify_line_against_brute_force() {
        let m = icosphere(3);
        let bvh = Bvh::build(&m);
        let mut rnd = uniform(99);
        let mut hits = 0;
        for _ in 0..300 {
            let o = DVec3::new(rnd(), rnd(), rnd()) * 1.5;
            let dir = DVec3::new(rnd(), rnd(), rnd()).normalize_or(DVec3::Z);
            let t_max = 0.2 + rnd().abs();
            let want = brute_line(&m, o, dir, t_max);
            let got = bvh.nearest_on_line(o, dir, t_max).map(|h| h.t);
            let seeded = bvh.nearest_on_line_seeded(o, dir, t_max, Some(hits as u32 * 31 % 320)).map(|h| h.t.abs());
            assert_eq!(seeded.is_some(), got.is_some());
            if let (Some(a), Some(b)) = (seeded, got) {
                assert!((a - b.abs()).abs() < 1e-12, "seeded {a} vs {b}");
            }
            match (got, want) {
                (Some(g), Some(w)) => {
                    assert!((g.abs() - w).abs() < 1e-12, "{g} vs {w}");
                    hits += 1;
                }
                (None, None) => {}
                other => panic!("{other:?} at {o} along {dir}"),
            }
        }
        assert!(hits > 50, "the test must exercise hits ({hits})");
        // A point inside the unit sphere hits it at distance ~1 - |o| along any direction.
        let h = bvh.nearest_on_line(DVec3::ZERO, DVec3::X, 2.0).unwrap();
        assert!((h.t.abs() - 1.0).abs() < 0.05, "{}", h.t);
        assert!(bvh.nearest_on_line(DVec3::ZERO, DVec3::X, 0.5).is_none());
    }

    /// A fine sphere with one large triangle through it, which is too big for the cells and
    /// goes on the oversized list.
    fn sphere_with_a_big_triangle() -> Mesh {
        let mut m = icosphere(4);
        let n = m.positions.len() as u32;
        m.positions.extend([DVec3::new(-3.0, -3.0, 0.1), DVec3::new(3.0, -3.0, 0.1), DVec3::new(0.0, 3.0, 0.1)]);
        m.faces.push([n, n + 1, n + 2]);
        m
    }

    /// The cell path (a near hint, as the front end's coherent queries have) gives the exact
    /// closest distance, oversized triangles included, and is taken for such queries.
    #[test]
    fn verify_cell_queries_against_brute_force() {
        let m = sphere_with_a_big_triangle();
        let bvh = Bvh::build(&m);
        assert!(bvh.cells.as_ref().is_some_and(|c| c.oversized().len() == 1), "the big triangle is oversized");
        let mut rnd = uniform(7);
        let (mut in_cells, mut hint) = (0, None);
        for _ in 0..400 {
            let dir = DVec3::new(rnd(), rnd(), rnd()).normalize_or(DVec3::X);
            let p = dir * (1.0 + 0.05 * rnd());
            let want = brute_closest(&m, p);
            let got = bvh.closest_hinted(p, hint).unwrap();
            assert!((got.dist2 - want).abs() < 1e-12, "{} vs {want}", got.dist2);
            if let Some(h) = hint {
                let t = bvh.tris[h as usize];
                let q = closest_on_triangle(p, t[0], t[1], t[2]);
                let start = Closest { point: q, dist2: (q - p).length_squared(), triangle: h };
                if let Some(c) = bvh.closest_in_cells(p, start, &mut HomeBoxes::default()) {
                    assert!((c.dist2 - want).abs() < 1e-12, "cells {} vs {want}", c.dist2);
                    in_cells += 1;
                }
            }
            // The hint for the next point is this point's answer: next points are nearby.
            hint = Some(got.triangle);
            if rnd() < -0.9 {
                hint = None;
            }
        }
        assert!(in_cells > 50, "the cell path must be exercised ({in_cells})");
        // Points on the big triangle's plane far outside the sphere find the big triangle.
        let c = bvh.closest_hinted(DVec3::new(2.0, -2.5, 0.3), Some(0)).unwrap();
        assert!((c.dist2 - 0.04).abs() < 1e-12, "{}", c.dist2);
    }

    /// Points straight out from a vertex of a convex mesh are exactly as near every triangle
    /// around that vertex. Whatever the search visits first (the BVH, the cells, any of those
    /// triangles as the hint), the answer is the tied triangle first in storage order.
    #[test]
    fn verify_exact_ties_go_to_the_first_triangle() {
        let m = icosphere(3);
        let bvh = Bvh::build(&m);
        let mut tied_somewhere = 0;
        for v in 0..m.positions.len() {
            let p = m.positions[v] * 1.2;
            let d2: Vec<f64> =
                bvh.tris.iter().map(|t| (closest_on_triangle(p, t[0], t[1], t[2]) - p).length_squared()).collect();
            let min = d2.iter().copied().fold(f64::INFINITY, f64::min);
            let tied: Vec<u32> = (0..d2.len() as u32).filter(|&t| d2[t as usize] == min).collect();
            tied_somewhere += (tied.len() > 1) as usize;
            let want = tied[0];
            assert_eq!(bvh.closest(p).unwrap().triangle, want, "vertex {v}, no hint");
            for &h in tied.iter().chain([0, 7, 300].iter()) {
                assert_eq!(bvh.closest_hinted(p, Some(h)).unwrap().triangle, want, "vertex {v}, hint {h}");
                let t = bvh.tris[h as usize];
                let q = closest_on_triangle(p, t[0], t[1], t[2]);
                let start = Closest { point: q, dist2: (q - p).length_squared(), triangle: h };
                if let Some(c) = bvh.closest_in_cells(p, start, &mut HomeBoxes::default()) {
                    assert_eq!(c.triangle, want, "vertex {v}, cells from hint {h}");
                }
            }
        }
        assert!(tied_somewhere > 100, "the test must meet ties ({tied_somewhere})");
    }

    /// The fused query gives what the closest-point query and then the seeded line query give,
    /// exactly, and mostly through the point's own cell.
    #[test]
    fn verify_closest_and_line_match_the_two_queries() {
        for m in [sphere_with_a_big_triangle(), icosphere(4)] {
            let bvh = Bvh::build(&m);
            let mut rnd = uniform(11);
            let (mut hint, mut hits, mut in_home) = (None, 0, 0);
            // One scratch for all the queries, as a loop of them uses it; every 13th query has
            // no hint (it then takes the BVH, and must not use the last query's cell).
            let mut scratch = QueryScratch::default();
            for i in 0..600 {
                if i % 13 == 0 {
                    hint = None;
                }
                // Points near the surface, coherent in runs (as subdivided vertices are).
                // Every other point farther off, with a steeper line: there the nearest hit is
                // more often on another triangle than the closest one.
                let (off, tilt) = if i % 2 == 0 { (0.02, 0.4) } else { (0.1, 1.5) };
                let o = DVec3::new(rnd(), rnd(), rnd()).normalize_or(DVec3::X) * (1.0 + off * rnd());
                let dir = match i % 7 {
                    0 => DVec3::ZERO,
                    _ => (o.normalize() + tilt * DVec3::new(rnd(), rnd(), rnd())).normalize_or(DVec3::Z),
                };
                let c = bvh.closest_hinted(o, hint).unwrap();
                let want = (dir != DVec3::ZERO)
                    .then(|| bvh.nearest_on_line_seeded(o, dir, 2.0 * c.dist2.sqrt(), Some(c.triangle)))
                    .flatten();
                assert_eq!(bvh.closest_and_line(o, hint, dir, 2.0), Some((c, want)), "point {i}");
                assert_eq!(bvh.closest_and_line_with(&mut scratch, o, hint, dir, 2.0), Some((c, want)), "point {i}");
                // A query without a hint went through the BVH: the line query must not be
                // given the previous query's cell.
                assert!(hint.is_some() || scratch.home.len.is_none(), "point {i}: stale home cell");
                let mut home = HomeBoxes::default();
                bvh.closest_keeping(o, hint, &mut home);
                if dir != DVec3::ZERO && home.len.is_some() {
                    in_home += 1;
                }
                hits += want.is_some() as usize;
                hint = Some(c.triangle);
            }
            assert!(hits > 200 && in_home > 300, "hits {hits}, through the home cell {in_home}");
        }
    }

    #[test]
    fn verify_cell_line_queries_against_brute_force() {
        let m = sphere_with_a_big_triangle();
        let bvh = Bvh::build(&m);
        let mut rnd = uniform(3);
        let (mut hits, mut in_cells) = (0, 0);
        for _ in 0..400 {
            let o = DVec3::new(rnd(), rnd(), rnd()).normalize_or(DVec3::X) * (1.0 + 0.1 * rnd());
            let dir = (o.normalize() + 0.3 * DVec3::new(rnd(), rnd(), rnd())).normalize_or(DVec3::Z);
            let reach = 0.05 + 0.1 * rnd().abs();
            let want = brute_line(&m, o, dir, reach);
            let got = bvh.nearest_on_line(o, dir, reach).map(|h| h.t.abs());
            assert_eq!(got.is_some(), want.is_some(), "{got:?} vs {want:?}");
            if let (Some(g), Some(w)) = (got, want) {
                assert!((g - w).abs() < 1e-12, "{g} vs {w}");
                hits += 1;
            }
            if let Some(c) = bvh.nearest_on_line_in_cells(o, dir, dir.recip(), reach, None, None) {
                assert_eq!(c.map(|h| h.t.abs()).is_some(), want.is_some());
                in_cells += 1;
            }
        }
        assert!(hits > 100 && in_cells > 100, "hits {hits}, cell queries {in_cells}");
    }

    /// The split keys order as `f64::total_cmp` does, signed zeros and NaNs included.
    #[test]
    fn verify_total_order_keys() {
        let xs = [
            f64::NEG_INFINITY,
            -1e300,
            -1.0,
            -f64::MIN_POSITIVE,
            -0.0,
            0.0,
            5e-324,
            1.0,
            1e300,
            f64::INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for a in xs {
            for b in xs {
                assert_eq!(total_order_key(a).cmp(&total_order_key(b)), a.total_cmp(&b), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn verify_triangle_regions() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let q = closest_on_triangle(DVec3::new(0.2, 0.2, 5.0), a, b, c);
        assert!((q - DVec3::new(0.2, 0.2, 0.0)).length() < 1e-15, "{q}");
        assert_eq!(closest_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c), a);
        assert_eq!(closest_on_triangle(DVec3::new(0.5, -1.0, 0.0), a, b, c), DVec3::new(0.5, 0.0, 0.0));
    }
}
