//! Base-mesh decimation: quadric-error edge collapse that keeps the mesh's topology.
//!
//! V-DMC's encoder decimates with QEM edge collapses (REFERENCE.md, "Decimation"); so does
//! ztmesh, with the checks that make the result a base the edge hierarchy takes *as is*:
//!
//! - **Quadrics** are area-weighted face planes (Garland–Heckbert). Every boundary edge adds a
//!   plane through it, perpendicular to its face, weighted [`BOUNDARY_WEIGHT`] times, so
//!   boundaries keep their shape.
//! - **Position**: the cheapest of the two end points, their midpoint and the quadric's optimum
//!   (as the TM does). A boundary vertex joined by an interior edge stays where it is.
//! - **Topology** (a collapse is refused if it would change it):
//!   - the *link condition*: the end points' common neighbours are exactly the vertices opposite
//!     the edge, and the edge is not one side of a tetrahedron;
//!   - an interior edge between two boundary vertices would pinch the surface: refused;
//!   - a boundary edge of a triangle whose other two edges are boundary too would close a hole
//!     or remove a component: refused.
//!
//!   So every component and every boundary loop of the input survives, small components
//!   included (they stop shrinking when no collapse is legal), and the result is manifold and
//!   consistently oriented when the input is (the cleaned input always is).
//! - **Geometry**: a collapse that turns any remaining face by more than ~78° or collapses it to
//!   a sliver is refused, so the base has no flipped or degenerate faces.
//!
//! Collapses come from a priority queue by cost ([`super::radix_heap`]). An entry remembers its end points' versions and is
//! skipped when either has changed since (a fresh entry was pushed then); stale entries are also
//! swept out in bulk whenever they may outnumber the live ones. When the heap runs dry
//! before the target, it is refilled from the surviving edges, whose neighbourhoods have changed,
//! until a pass makes no progress.
//!
//! The queue is a radix heap ([`super::radix_heap`]), which pops exactly what the binary heap
//! it replaced did, and drops stale entries when it sorts out their bucket instead of moving
//! them: decimation of a basketball_player frame 38.1–38.2 → 34.1–34.5 ms, igea_134k 538 →
//! 458 ms (best of 15 and of 3 runs, alternating builds), the same bases.
//!
//! Measured and dropped (basketball_player and mitch, 3% and 6%, L = 2 and 3):
//! - cost-sorted passes with locked end points, as meshoptimizer runs them: 20% faster, but the
//!   bases cost up to 6.5% more coded bits, from stale costs late in a pass;
//! - such passes down to 4× the target, then the heap: 59 instead of 79 ms on a basketball_player
//!   frame and half the time on igea_134k, bits within ±1.2%, but fitting then no longer beat no
//!   fitting on every row (+1.4% BD-rate on mitch at 3%, L = 2);
//! - a lazy heap that keeps old costs as lower bounds: no faster (the re-pushes at pop cost what
//!   the saved pushes did);
//! - a 4-ary heap (half the levels per pop), with entries as one 128-bit key: no faster, or
//!   slower (the cost is the unpredictable comparisons, not the cache misses);
//! - with the radix heap, no bulk sweeps of stale entries (they are dropped as their buckets
//!   are sorted out anyway): 4–8% slower, the buckets grow.
//!
//! This work is based on: M. Garland and P. Heckbert, *Surface Simplification Using Quadric
//! Error Metrics*, SIGGRAPH 1997; T. Dey et al., *Topology Preserving Edge Contraction*, 1999;
//! R. Ahuja, K. Mehlhorn, J. Orlin and R. Tarjan, *Faster Algorithms for the Shortest Path
//! Problem*, JACM 1990 (the radix heap).

use super::radix_heap::RadixHeap;
use crate::mesh::Mesh;
use glam::{DMat3, DVec3};

/// Weight of a boundary edge's constraint plane, relative to a face plane of the same area.
pub const BOUNDARY_WEIGHT: f64 = 100.0;

/// Smallest allowed cosine between a face's normal before and after a collapse.
const MIN_NORMAL_COS: f64 = 0.2;

/// A symmetric 4×4 quadric `[A b; bᵀ c]`, stored as its 10 distinct entries.
#[derive(Clone, Copy, Debug, Default)]
struct Quadric {
    a: [f64; 6], // xx xy xz yy yz zz
    b: [f64; 3],
    c: f64,
}

impl Quadric {
    /// `w·(n·x + d)²` for the plane `n·x + d = 0` (n unit).
    fn plane(n: DVec3, d: f64, w: f64) -> Quadric {
        Quadric {
            a: [n.x * n.x, n.x * n.y, n.x * n.z, n.y * n.y, n.y * n.z, n.z * n.z].map(|v| v * w),
            b: [n.x * d, n.y * d, n.z * d].map(|v| v * w),
            c: d * d * w,
        }
    }

    fn add(&mut self, o: &Quadric) {
        for k in 0..6 {
            self.a[k] += o.a[k];
        }
        for k in 0..3 {
            self.b[k] += o.b[k];
        }
        self.c += o.c;
    }

    fn matrix(&self) -> DMat3 {
        let a = self.a;
        DMat3::from_cols_array(&[a[0], a[1], a[2], a[1], a[3], a[4], a[2], a[4], a[5]])
    }

    fn error(&self, p: DVec3) -> f64 {
        let b = DVec3::from_array(self.b);
        (p.dot(self.matrix() * p) + 2.0 * b.dot(p) + self.c).max(0.0)
    }

    /// The minimiser, when the quadric is well enough conditioned to have one.
    fn optimum(&self) -> Option<DVec3> {
        let m = self.matrix();
        let det = m.determinant();
        let scale = self.a[0] + self.a[3] + self.a[5];
        (det.abs() > 1e-9 * scale * scale * scale).then(|| -(m.inverse() * DVec3::from_array(self.b)))
    }
}

/// `√x ≤ √y`, the comparison of two lengths from their squares, without the square roots
/// where `x ≤ y` already decides it (the square root is monotone); where it does not, two
/// squares can still round to equal roots, so those are compared.
#[inline]
fn within(x: f64, y: f64) -> bool {
    x <= y || x.sqrt() <= y.sqrt()
}

/// A vertex's neighbours, each with how many live faces use the edge to it.
type Neighbours = Vec<(u32, u8)>;

/// Per vertex, the [`Collapser::neighbours_into`] call that last listed it and its place in
/// that list.
struct Marks {
    seen: Vec<(u32, u32)>,
    call: u32,
}

impl Marks {
    fn new(n: usize) -> Marks {
        Marks { seen: vec![(0, 0); n], call: 0 }
    }

    /// A number no vertex is marked with.
    fn next_call(&mut self) -> u32 {
        self.call = self.call.wrapping_add(1);
        if self.call == 0 {
            self.seen.fill((0, 0));
            self.call = 1;
        }
        self.call
    }
}

/// Every vertex's list of faces in one flat array, each list in a slot with room to grow (a
/// list that outgrows its slot moves to the end with twice the room): a vector per vertex
/// scattered the lists over the heap, and a collapse reads a dozen of them.
struct FaceLists {
    start: Vec<u32>,
    len: Vec<u32>,
    room: Vec<u32>,
    items: Vec<u32>,
}

impl FaceLists {
    /// Each vertex's faces, in face order, with room for as many again.
    fn new(n: usize, faces: &[[u32; 3]]) -> FaceLists {
        let mut len = vec![0u32; n];
        for f in faces {
            for &v in f {
                len[v as usize] += 1;
            }
        }
        let room: Vec<u32> = len.iter().map(|&l| 2 * l).collect();
        let mut start = Vec::with_capacity(n);
        let mut at = 0u32;
        for &r in &room {
            start.push(at);
            at += r;
        }
        let mut items = vec![0u32; at as usize];
        let mut fill = vec![0u32; n];
        for (t, f) in faces.iter().enumerate() {
            for &v in f {
                items[(start[v as usize] + fill[v as usize]) as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        FaceLists { start, len, room, items }
    }

    fn of(&self, v: u32) -> &[u32] {
        let s = self.start[v as usize] as usize;
        &self.items[s..s + self.len[v as usize] as usize]
    }

    fn clear(&mut self, v: u32) {
        self.len[v as usize] = 0;
    }

    /// Takes face `t` out of `v`'s list, keeping the order of the rest.
    fn remove(&mut self, v: u32, t: u32) {
        let (s, n) = (self.start[v as usize] as usize, self.len[v as usize] as usize);
        let list = &mut self.items[s..s + n];
        if let Some(k) = list.iter().position(|&x| x == t) {
            list.copy_within(k + 1.., k);
            self.len[v as usize] -= 1;
        }
    }

    /// Replaces `v`'s list.
    fn set(&mut self, v: u32, list: &[u32]) {
        let v = v as usize;
        if list.len() > self.room[v] as usize {
            self.start[v] = self.items.len() as u32;
            self.room[v] = 2 * list.len() as u32;
            self.items.resize(self.items.len() + 2 * list.len(), 0);
        }
        let s = self.start[v] as usize;
        self.items[s..s + list.len()].copy_from_slice(list);
        self.len[v] = list.len() as u32;
    }
}

struct Collapser {
    pos: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    alive: Vec<bool>,
    /// Faces around each vertex, live ones only (see [`Collapser::live_around`]).
    around: FaceLists,
    quadric: Vec<Quadric>,
    /// Bumped when a vertex moves; `u32::MAX` once it is collapsed away.
    version: Vec<u32>,
    /// Whether each vertex has a boundary edge (kept up to date for collapse targets).
    boundary: Vec<bool>,
    /// Neighbour buffers reused by [`Collapser::plan`].
    scratch: std::cell::RefCell<(Neighbours, Neighbours, Vec<RingFace>)>,
    marks: std::cell::RefCell<Marks>,
    /// Scratch for [`Collapser::apply`]'s merged face list.
    merged: Vec<u32>,
    live_faces: usize,
}

/// A face around a collapsing edge but not on it, as [`Collapser::keeps_faces`] checks it: its
/// corners, which corner moves, and its normal (unnormalised) and that normal's length now.
struct RingFace {
    corners: [DVec3; 3],
    moving: usize,
    normal: DVec3,
    length: f64,
}

/// A legal collapse of `from` into `into`, to `to`.
struct Plan {
    from: u32,
    into: u32,
    to: DVec3,
    cost: f64,
    /// The edge's live faces (`shared[..ns]`), which the collapse removes.
    shared: [u32; 2],
    ns: usize,
}

impl Collapser {
    /// The collapser for `mesh`, and its edges `(v, w)`, `v < w` (the heap's first fill).
    fn new(mesh: &Mesh) -> (Collapser, Vec<(u32, u32)>) {
        let n = mesh.positions.len();
        let around = FaceLists::new(n, &mesh.faces);
        let mut quadric = vec![Quadric::default(); n];
        for f in &mesh.faces {
            let [a, b, c] = f.map(|v| mesh.positions[v as usize]);
            let cross = (b - a).cross(c - a);
            let area = 0.5 * cross.length();
            if area > 0.0 {
                let nrm = cross / (2.0 * area);
                let q = Quadric::plane(nrm, -nrm.dot(a), area);
                for &v in f {
                    quadric[v as usize].add(&q);
                }
            }
        }
        let mut c = Collapser {
            pos: mesh.positions.clone(),
            faces: mesh.faces.clone(),
            alive: vec![true; mesh.faces.len()],
            around,
            quadric,
            version: vec![0; n],
            boundary: vec![false; n],
            scratch: Default::default(),
            marks: std::cell::RefCell::new(Marks::new(n)),
            merged: Vec::new(),
            live_faces: mesh.faces.len(),
        };
        let mut nb = Neighbours::new();
        let mut edges = Vec::with_capacity(mesh.faces.len() * 3 / 2);
        for v in 0..n as u32 {
            c.neighbours_into(v, &mut nb);
            c.boundary[v as usize] = Self::on_boundary(&nb);
            edges.extend(nb.iter().filter(|e| v < e.0).map(|e| (v, e.0)));
        }
        // Boundary constraint planes.
        for t in 0..c.faces.len() {
            let f = c.faces[t];
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                if c.edge_faces(a, b).1 == 1 {
                    let (pa, pb, pc) = (c.pos[a as usize], c.pos[b as usize], c.pos[f[(k + 2) % 3] as usize]);
                    let fnrm = (pb - pa).cross(pc - pa);
                    let side = (pb - pa).cross(fnrm).normalize_or_zero();
                    if side != DVec3::ZERO {
                        let w = BOUNDARY_WEIGHT * 0.5 * fnrm.length();
                        let q = Quadric::plane(side, -side.dot(pa), w);
                        c.quadric[a as usize].add(&q);
                        c.quadric[b as usize].add(&q);
                    }
                }
            }
        }
        (c, edges)
    }

    /// The faces around `v`: every list holds live faces only ([`Collapser::apply`] takes a
    /// removed face out of its third corner's list), so no list needs filtering on use.
    fn live_around(&self, v: u32) -> impl Iterator<Item = u32> + '_ {
        self.around.of(v).iter().copied()
    }

    /// Up to three live faces on edge `{a, b}` (a third means non-manifold), without allocating.
    fn edge_faces(&self, a: u32, b: u32) -> ([u32; 3], usize) {
        // Which faces around `a` hold `b` is a coin toss to the branch predictor, so each face
        // is written to the next slot and the count moves past it only when it holds `b`;
        // slot 3 takes the faces after a third.
        let mut out = [0u32; 4];
        let mut n = 0;
        for t in self.live_around(a) {
            out[n.min(3)] = t;
            let f = &self.faces[t as usize];
            n += ((f[0] == b) | (f[1] == b) | (f[2] == b)) as usize;
        }
        ([out[0], out[1], out[2]], n.min(3))
    }

    /// The neighbours of `v` into `out`, in order of first appearance, with how many live faces
    /// use the edge to each (the hot path: two per collapse tried, one per collapse made).
    /// Returns the call's mark: afterwards exactly the vertices of `out` are marked with it.
    fn neighbours_into(&self, v: u32, out: &mut Vec<(u32, u8)>) -> u32 {
        // The other two corners of each face, in corner order, found by index arithmetic:
        // where v sits in a face is a coin toss to the branch predictor. (A clean mesh's faces
        // have three distinct vertices, and collapses keep it so.)
        const OTHERS: [[usize; 2]; 3] = [[1, 2], [0, 2], [0, 1]];
        // Whether a corner's vertex is new or already listed is a coin toss too, so instead of
        // searching the list, each vertex remembers the call that last listed it and where,
        // and its slot is picked without a branch.
        let mut marks = self.marks.borrow_mut();
        let call = marks.next_call();
        // Room for two new neighbours per face, cut to those found.
        out.clear();
        out.resize(2 * self.around.of(v).len(), (0, 0));
        let mut len = 0u32;
        for t in self.live_around(v) {
            let f = &self.faces[t as usize];
            let at = (f[1] == v) as usize + 2 * (f[2] == v) as usize;
            for k in OTHERS[at] {
                let w = f[k];
                let (seen_in, at) = marks.seen[w as usize];
                let fresh = seen_in != call;
                let slot = if fresh { len } else { at };
                marks.seen[w as usize] = (call, slot);
                let e = &mut out[slot as usize];
                *e = (w, e.1 + 1);
                len += fresh as u32;
            }
        }
        out.truncate(len as usize);
        call
    }

    fn on_boundary(nb: &[(u32, u8)]) -> bool {
        nb.iter().any(|e| e.1 == 1)
    }

    /// The candidate positions of a collapse of `{a, b}`: (from, into, to).
    #[inline(always)]
    fn candidates(&self, a: u32, b: u32, q: &Quadric, a_bnd: bool, b_bnd: bool) -> ([(u32, u32, DVec3); 4], usize) {
        let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
        let mut out = [(a, b, pa); 4];
        if a_bnd && !b_bnd {
            out[0] = (b, a, pa);
            return (out, 1);
        }
        if b_bnd && !a_bnd {
            out[0] = (a, b, pb);
            return (out, 1);
        }
        out[0] = (b, a, pa);
        out[1] = (a, b, pb);
        out[2] = (a, b, (pa + pb) * 0.5);
        // The optimum may lie far away on nearly flat or degenerate quadrics; keep it only near
        // the edge.
        match q.optimum() {
            Some(o) if within((o - (pa + pb) * 0.5).length_squared(), (pb - pa).length_squared()) => {
                out[3] = (a, b, o);
                (out, 4)
            }
            _ => (out, 3),
        }
    }

    /// The cost of collapsing `{a, b}` at its cheapest candidate, legal or not: the heap's key,
    /// checked by [`Collapser::plan`] when the entry comes out.
    fn estimate(&self, a: u32, b: u32) -> f64 {
        let mut q = self.quadric[a as usize];
        q.add(&self.quadric[b as usize]);
        let (c, n) = self.candidates(a, b, &q, self.boundary[a as usize], self.boundary[b as usize]);
        c[..n].iter().map(|x| q.error(x.2)).fold(f64::INFINITY, f64::min)
    }

    /// The best legal collapse of edge `{a, b}`, if any (see the module docs).
    fn plan(&self, a: u32, b: u32) -> Option<Plan> {
        let (shared_arr, ns) = self.edge_faces(a, b);
        if ns == 0 || ns > 2 {
            return None;
        }
        let shared = &shared_arr[..ns];
        let boundary_edge = ns == 1;
        let mut scratch = self.scratch.borrow_mut();
        let (na, nb, ring) = &mut *scratch;
        self.neighbours_into(a, na);
        let marked_b = self.neighbours_into(b, nb);
        let (a_bnd, b_bnd) = (Self::on_boundary(na), Self::on_boundary(nb));
        if !boundary_edge && a_bnd && b_bnd {
            return None;
        }
        // The vertex of a shared face that is neither end point: the face's three vertices
        // are distinct, so it is what their exclusive or leaves of a and b.
        let mut opposite = [0u32; 2];
        for (o, &t) in opposite.iter_mut().zip(shared) {
            let f = self.faces[t as usize];
            *o = f[0] ^ f[1] ^ f[2] ^ a ^ b;
        }
        let opposite = &opposite[..ns];
        // Link condition: the common neighbours are exactly the opposite vertices. A neighbour
        // of a is one of b's when `neighbours_into(b)` marked it last; counted without a branch.
        // (The opposite vertices are common neighbours, so a stray one also makes the count
        // differ, except where both shared faces have the same opposite vertex.)
        let (mut common, mut stray) = (0, false);
        {
            let marks = self.marks.borrow();
            for x in na.iter() {
                let is_common = marks.seen[x.0 as usize].0 == marked_b;
                let is_opposite = (x.0 == opposite[0]) | (ns == 2 && x.0 == opposite[ns - 1]);
                common += is_common as usize;
                stray |= is_common & !is_opposite;
            }
        }
        if stray || common != ns {
            return None;
        }
        if let [c, d] = *opposite {
            // A tetrahedron side: faces (a, c, d) and (b, c, d) both exist.
            let has = |v: u32| {
                self.live_around(v).any(|t| self.faces[t as usize].contains(&c) && self.faces[t as usize].contains(&d))
            };
            if has(a) && has(b) {
                return None;
            }
        }
        if boundary_edge {
            let c = opposite[0];
            let uses = |n: &[(u32, u8)]| n.iter().find(|e| e.0 == c).map_or(0, |e| e.1);
            if uses(na) == 1 && uses(nb) == 1 {
                return None;
            }
        }
        // The faces around the edge, set up once for all the candidate positions.
        ring.clear();
        for v in [a, b] {
            for t in self.live_around(v) {
                if shared.contains(&t) {
                    continue;
                }
                let f = self.faces[t as usize];
                let corners = f.map(|w| self.pos[w as usize]);
                // The one corner that is a or b (a face with both is one of `shared`), found
                // by arithmetic: which corner it is, is a coin toss to the branch predictor.
                let is_end = |w: u32| (w == a) | (w == b);
                let moving = is_end(f[1]) as usize + 2 * is_end(f[2]) as usize;
                let normal = (corners[1] - corners[0]).cross(corners[2] - corners[0]);
                ring.push(RingFace { corners, moving, normal, length: normal.length() });
            }
        }
        let mut q = self.quadric[a as usize];
        q.add(&self.quadric[b as usize]);
        let (cands, n) = self.candidates(a, b, &q, a_bnd, b_bnd);
        // The cheapest candidate that keeps the ring's faces (the first of equal costs): try
        // them in order of cost, so that usually only the first needs the ring checked.
        let mut order: [(f64, usize); 4] = [(0.0, 0); 4];
        for (k, c) in cands[..n].iter().enumerate() {
            order[k] = (q.error(c.2), k);
        }
        let order = &mut order[..n];
        order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        // A face that turns over for one candidate usually does for the next too (a fan that
        // folds whichever way the edge goes), so it is checked first: a refused collapse then
        // costs one pass over the ring, not one per candidate. Same answer: the check is pure.
        let mut first = 0;
        order.iter().find(|&&(_, k)| Self::keeps_faces(ring, cands[k].2, &mut first)).map(|&(cost, k)| {
            let (from, into, to) = cands[k];
            Plan { from, into, to, cost, shared: [shared_arr[0], shared_arr[1]], ns }
        })
    }

    /// Whether moving the edge's end points to `to` keeps every other face around them (`ring`)
    /// facing the same way and of non-zero area. The faces are checked from `first` on (it must
    /// be a ring index, or 0); where one fails, `first` is left pointing at it.
    fn keeps_faces(ring: &[RingFace], to: DVec3, first: &mut usize) -> bool {
        let keeps = |r: &RingFace| {
            let mut q = r.corners;
            q[r.moving] = to;
            let n1 = (q[1] - q[0]).cross(q[2] - q[0]);
            let (l0, l1) = (r.length, n1.length());
            !(l1 <= 1e-3 * l0 || r.normal.dot(n1) < MIN_NORMAL_COS * l0 * l1)
        };
        // One pass over the ring, starting at `first` and wrapping round: each face once.
        let (head, tail) = ring.split_at(*first);
        match tail.iter().chain(head).position(|r| !keeps(r)) {
            Some(k) => {
                *first = (*first + k) % ring.len();
                false
            }
            None => true,
        }
    }

    /// Collapses `p.from` into `p.into` and puts `p.into`'s neighbours afterwards into `around`
    /// (their edges need new costs), with its boundary flag brought up to date from them.
    fn apply(&mut self, p: &Plan, around: &mut Neighbours) {
        let (from, into) = (p.from, p.into);
        for &t in &p.shared[..p.ns] {
            self.alive[t as usize] = false;
            self.live_faces -= 1;
            // The face's third corner keeps the other lists free of dead faces.
            let f = self.faces[t as usize];
            self.around.remove(f[0] ^ f[1] ^ f[2] ^ from ^ into, t);
        }
        // `into`'s faces afterwards: its own live ones, then `from`'s live ones, renamed.
        let mut merged = std::mem::take(&mut self.merged);
        merged.clear();
        merged.extend(self.around.of(into).iter().copied().filter(|&t| self.alive[t as usize]));
        for &t in self.around.of(from) {
            if self.alive[t as usize] {
                for w in self.faces[t as usize].iter_mut() {
                    if *w == from {
                        *w = into;
                    }
                }
                merged.push(t);
            }
        }
        self.around.clear(from);
        self.around.set(into, &merged);
        self.merged = merged;
        self.pos[into as usize] = p.to;
        let qf = self.quadric[from as usize];
        self.quadric[into as usize].add(&qf);
        self.version[from as usize] = u32::MAX;
        self.version[into as usize] += 1;
        self.neighbours_into(into, around);
        self.boundary[into as usize] = Self::on_boundary(around);
    }
}

/// A queued collapse: its edge `(a, b)` and their versions when it was queued, keyed by its
/// cost's bits (non-negative floats order as their bit patterns).
type Entry = (u32, u32, u32, u32);
type Queue = RadixHeap<Entry>;

/// Whether a queued entry's end points are unchanged since it was pushed.
fn is_current(c: &Collapser, &(a, b, va, vb): &Entry) -> bool {
    c.version[a as usize] == va && c.version[b as usize] == vb
}

fn push_edge(c: &Collapser, heap: &mut Queue, a: u32, b: u32, cost: f64) {
    heap.push(cost.to_bits(), (a, b, c.version[a as usize], c.version[b as usize]));
}

/// Heap refills when it runs dry before the target (each re-checks every surviving edge).
const MAX_REFILLS: usize = 4;

/// Collapses edges of a clean mesh until it has at most `target` faces or no collapse is legal.
/// The result keeps the input's components, boundary loops and orientation, and has no
/// unreferenced vertices (vertices keep their relative order).
pub fn collapse_to(mesh: &Mesh, target: usize) -> Mesh {
    let (mut c, first) = Collapser::new(mesh);
    let mut heap = Queue::new();
    let mut around = Neighbours::new();
    let mut first = Some(first);
    for _ in 0..MAX_REFILLS {
        let before = c.live_faces;
        heap.clear();
        // The first fill takes the edges `Collapser::new` listed; a refill lists the surviving
        // ones. (The pops do not depend on the order of the pushes: entries are ordered by
        // their whole key.)
        if let Some(edges) = first.take() {
            for (v, w) in edges {
                push_edge(&c, &mut heap, v, w, c.estimate(v, w));
            }
        } else {
            for v in 0..c.pos.len() as u32 {
                if c.version[v as usize] == u32::MAX {
                    continue;
                }
                c.neighbours_into(v, &mut around);
                for &(w, _) in &around {
                    if v < w {
                        push_edge(&c, &mut heap, v, w, c.estimate(v, w));
                    }
                }
            }
        }
        let mut wait_for = 0;
        while c.live_faces > target {
            // Most entries go stale before they come out (an end point moved since): about nine
            // in ten on a capture frame. When the heap holds more than two entries per face
            // (there are about 1.5 edges per face), the stale ones are dropped at once instead
            // of popped one by one, which leaves the pop order of the live ones as it was: on a
            // basketball_player frame 37 k pops instead of 178 k, and 82 → 65 ms. Where that
            // drops under a quarter of them (a mesh with more live edges than that: up to three
            // per face), the next drop waits until the heap has doubled, which keeps the cost
            // amortised linear.
            if heap.len() > (2 * c.live_faces + 1024).max(wait_for) {
                let before = heap.len();
                heap.retain(|_, e| is_current(&c, e));
                wait_for = if 4 * heap.len() > 3 * before { 2 * heap.len() } else { 0 };
            }
            // Stale entries met on the way are dropped (an entry never becomes current again).
            let Some((key, (a, b, _, _))) = heap.pop_live(|e| is_current(&c, e)) else { break };
            let Some(plan) = c.plan(a, b) else { continue };
            // The cheapest candidate was illegal: the edge goes back at its legal cost.
            if plan.cost > f64::from_bits(key) * (1.0 + 1e-9) + 1e-300 {
                push_edge(&c, &mut heap, a, b, plan.cost);
                continue;
            }
            let v = plan.into;
            c.apply(&plan, &mut around);
            for &(w, _) in &around {
                let (x, y) = if v < w { (v, w) } else { (w, v) };
                push_edge(&c, &mut heap, x, y, c.estimate(x, y));
            }
        }
        if c.live_faces <= target || c.live_faces == before {
            break;
        }
    }
    // Compact: live faces in their order, used vertices in theirs.
    let faces: Vec<[u32; 3]> = (0..c.faces.len()).filter(|&t| c.alive[t]).map(|t| c.faces[t]).collect();
    let mut index = vec![u32::MAX; c.pos.len()];
    for f in &faces {
        for &v in f {
            index[v as usize] = 0;
        }
    }
    let mut positions = Vec::new();
    for (v, slot) in index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = positions.len() as u32;
            positions.push(c.pos[v]);
        }
    }
    Mesh::new(positions, faces.iter().map(|f| f.map(|v| index[v as usize])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::synth::icosphere;

    #[test]
    fn verify_sphere_decimates_to_target_and_stays_closed() {
        let m = icosphere(4); // 5120 faces
        let d = collapse_to(&m, 200);
        assert!(d.faces.len() <= 200 && d.faces.len() >= 150, "{}", d.faces.len());
        // Closed genus 0: V − E + F = 2, every edge used twice with opposite directions.
        let mut directed = std::collections::HashSet::new();
        for f in &d.faces {
            for k in 0..3 {
                assert!(directed.insert((f[k], f[(k + 1) % 3])), "directed edge twice");
            }
        }
        for &(a, b) in &directed {
            assert!(directed.contains(&(b, a)), "open edge {a}-{b}");
        }
        let e = directed.len() / 2;
        assert_eq!(d.positions.len() as i64 - e as i64 + d.faces.len() as i64, 2);
        // Still a sphere: every vertex near radius 1.
        assert!(d.positions.iter().all(|p| (p.length() - 1.0).abs() < 0.05));
    }

    /// Neighbour lists and edge faces as plain searches give them, in the same order.
    fn plain_neighbours(c: &Collapser, v: u32) -> Neighbours {
        let mut out: Neighbours = Vec::new();
        for t in plain_live_around(c, v) {
            for &w in c.faces[t as usize].iter().filter(|&&w| w != v) {
                match out.iter_mut().find(|e| e.0 == w) {
                    Some(e) => e.1 += 1,
                    None => out.push((w, 1)),
                }
            }
        }
        out
    }

    /// The live faces around `v`, by filtering its list (which should hold no dead face).
    fn plain_live_around(c: &Collapser, v: u32) -> Vec<u32> {
        c.around.of(v).iter().copied().filter(|&t| c.alive[t as usize]).collect()
    }

    /// The branch-free neighbour lists, edge faces and link test agree with plain searches
    /// while a mesh with a boundary is collapsed, every list holds live faces only, and all
    /// of it across the wrap of the mark counter.
    #[test]
    fn verify_neighbour_lists_match_plain_searches() {
        let mut m = icosphere(3);
        m.faces.retain(|f| f.iter().all(|&v| m.positions[v as usize].z < 0.7));
        let (mut c, _) = Collapser::new(&m);
        c.marks.borrow_mut().call = u32::MAX - 40;
        let (mut nb, mut around) = (Neighbours::new(), Neighbours::new());
        let (mut collapsed, mut refused) = (0, 0);
        for step in 0..400u32 {
            let v = (step * 7919) % c.pos.len() as u32;
            if c.version[v as usize] == u32::MAX {
                continue;
            }
            for u in (0..c.pos.len() as u32).filter(|&u| c.version[u as usize] != u32::MAX) {
                assert_eq!(c.around.of(u), plain_live_around(&c, u), "vertex {u}'s faces, step {step}");
            }
            let mark = c.neighbours_into(v, &mut nb);
            assert_eq!(nb, plain_neighbours(&c, v), "vertex {v}, step {step}");
            let marks = c.marks.borrow();
            for (w, seen) in marks.seen.iter().enumerate() {
                assert_eq!(seen.0 == mark, nb.iter().any(|e| e.0 == w as u32), "mark of {w}");
            }
            drop(marks);
            for &(w, n) in &nb {
                let (faces, k) = c.edge_faces(v, w);
                let plain: Vec<u32> =
                    plain_live_around(&c, v).into_iter().filter(|&t| c.faces[t as usize].contains(&w)).collect();
                assert_eq!((&faces[..k], k), (&plain[..plain.len().min(3)], n as usize));
                // The link condition by plain searches: an edge whose end points share a
                // neighbour that is not opposite it on a shared face is never collapsed.
                let of_w = plain_neighbours(&c, w);
                let opposite: Vec<u32> =
                    plain.iter().flat_map(|&t| c.faces[t as usize]).filter(|&x| x != v && x != w).collect();
                let stray = nb.iter().any(|x| of_w.iter().any(|y| y.0 == x.0) && !opposite.contains(&x.0));
                if stray {
                    assert!(c.plan(v, w).is_none(), "{v}-{w} breaks the link condition");
                    refused += 1;
                }
            }
            // Collapse the first edge that is legal, as the heap would.
            if let Some(p) = nb.clone().iter().find_map(|&(w, _)| c.plan(v, w)) {
                c.apply(&p, &mut around);
                assert_eq!(around, plain_neighbours(&c, p.into));
                collapsed += 1;
            }
        }
        assert!(collapsed > 100 && refused > 0, "{collapsed} collapses, {refused} refused");
    }

    /// The flat face lists behave as one vector per vertex, through lists that outgrow their
    /// room and move, and lists cleared and refilled.
    #[test]
    fn verify_face_lists_match_vectors() {
        let faces: Vec<[u32; 3]> = (0..40u32).map(|t| [t % 7, (t * 3 + 1) % 7, (t * 5 + 2) % 7]).collect();
        let mut flat = FaceLists::new(7, &faces);
        let mut plain: Vec<Vec<u32>> = vec![Vec::new(); 7];
        for (t, f) in faces.iter().enumerate() {
            for &v in f {
                plain[v as usize].push(t as u32);
            }
        }
        let mut x = 7u32;
        for step in 0..500 {
            x = x.wrapping_mul(1103515245).wrapping_add(12345);
            let (v, w) = ((x >> 8) % 7, (x >> 16) % 7);
            if step % 5 == 0 {
                flat.clear(v);
                plain[v as usize].clear();
            } else {
                // v takes w's list after its own, as a collapse does.
                let mut merged = plain[v as usize].clone();
                merged.extend_from_slice(&plain[w as usize]);
                merged.truncate(200);
                flat.set(v, &merged);
                plain[v as usize] = merged;
            }
            for u in 0..7 {
                assert_eq!(flat.of(u), &plain[u as usize][..], "vertex {u} after step {step}");
            }
        }
    }

    #[test]
    fn verify_a_tetrahedron_is_kept() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let m = Mesh::new(p, vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]);
        assert_eq!(collapse_to(&m, 1).faces.len(), 4);
    }

    #[test]
    fn verify_a_lone_triangle_and_a_square_keep_their_boundary() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)];
        assert_eq!(collapse_to(&Mesh::new(p.clone(), vec![[0, 1, 2]]), 0).faces.len(), 1);
        // A square of two triangles: its diagonal joins two boundary vertices and may not go,
        // but a side may, leaving one triangle: still a disk with one boundary loop.
        let d = collapse_to(&Mesh::new(p, vec![[0, 1, 3], [0, 3, 2]]), 1);
        assert_eq!(d.faces.len(), 1);
        assert_eq!(d.positions.len(), 3);
    }
}
