//! The cut-border base-mesh coder (spec §7.3.2, decoding process §9.10).
//!
//! Connectivity is coded by a cut-border traversal in the manner of Gumhold and Straßer's
//! cut-border machine (and Rossignac's EdgeBreaker). A stack of *cut borders*, cyclic lists of
//! directed edges between the coded and the uncoded part of the mesh, grows one triangle at a
//! time, always across the *gate* edge of the top border. Each step is one operation:
//!
//! | op | the triangle across the gate (a, b) has third vertex t … | border update |
//! |---|---|---|
//! | `C` | a new vertex (its position follows) | a → t → b |
//! | `L` | the vertex after b, and the edge b → t is open | b leaves the border |
//! | `R` | the vertex before a, and the edge t → a is open | a leaves the border |
//! | `E` | both, on a border of three edges | the border closes |
//! | `S(d)` | the vertex d steps after b on this border | the border splits in two |
//! | `M(k, j)` | vertex j of the border k below the top | the two borders merge (a handle) |
//! | `B` | there is no triangle: the gate is a mesh boundary | the edge is closed |
//!
//! A border with no open edge is finished. When the stack is empty a new component starts
//! with its first triangle's three vertices. Coding stops as soon as every face is coded:
//! the edges still open are then boundaries, with no `B` needed.
//!
//! The operation's context is the previous operation and how many faces the gate's vertices
//! already have: a vertex's fan tends to close at its valence, so `L` becomes near-certain.
//!
//! Positions follow the connectivity, over the corner table the traversal builds, in
//! *prediction-degree order*: the next vertex is always one with the most complete
//! parallelograms (`x + y − u` across an edge whose other three vertices are known). With two
//! to four the encoder picks the subset whose mean costs least and sends it, as Draco's
//! constrained multi-parallelogram does. Residuals are range coded: a magnitude class with
//! context (prediction kind, axis, the previous class), then the sign and the bits below the
//! leading one, the first of them modelled and the rest bypass coded.
//!
//! The order depends on the connectivity alone: steps 1 and 4 of §9.10.3 never read a
//! position, and neither does the choice of which parallelograms are complete. So the decoder
//! of a mesh of [`PIPELINE_MIN_VERTICES`] or more computes both on a second thread
//! (`PredictionOrder`) while the first decodes the positions in that order (`code_in_order`);
//! the two take about the same time, and overlap. The output is the same on one thread.
//!
//! The decoder's work is linear in the unit: borders are linked lists, so every operation is
//! O(1) except the walks of `S`, `M` and `B`, whose total is bounded by spec §9.10.2
//! ([`work_limit`]); the encoder falls back to raw coding for a mesh that would exceed it.
//!
//! This work is based on: S. Gumhold and W. Straßer, "Real time compression of triangle mesh
//! connectivity", SIGGRAPH 1998; J. Rossignac, "Edgebreaker: connectivity compression for
//! triangle meshes", IEEE TVCG 1999; C. Touma and C. Gotsman, "Triangle mesh compression",
//! Graphics Interface 1998 (parallelogram prediction); Draco's prediction-degree traversal and
//! constrained multi-parallelogram prediction (google/draco, read for the idea, not the code).

use super::BaseMesh;
use crate::entropy::{AdaptiveModel, RangeDecoder, RangeEncoder, SymbolWriter};
use crate::error::{Result, decode_error};
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The operations, in symbol order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Op {
    C = 0,
    L = 1,
    R = 2,
    E = 3,
    S = 4,
    M = 5,
    B = 6,
}

const OPS: [Op; 7] = [Op::C, Op::L, Op::R, Op::E, Op::S, Op::M, Op::B];

/// The most border-walk steps a unit may need: 16 per face plus 4096 (spec §9.10.2).
pub fn work_limit(num_faces: usize) -> u64 {
    16 * num_faces as u64 + 4096
}

/// A body of n bytes may declare at most `64·n + 4096` faces (spec §9.10): real meshes need
/// several bits per face, and the bound keeps a few hostile bytes from claiming, and making
/// the decoder build, millions of faces out of highly probable symbols.
pub fn face_limit(body_len: usize) -> u64 {
    64 * body_len as u64 + 4096
}

/// Bytes the range decoder may read past the body before the data counts as truncated.
const OVERRUN_SLACK: usize = 8;

const NONE: u32 = u32::MAX;

/// One directed border edge, `from` → the next node's `from`, with `opp`, the corner opposite
/// it in its coded triangle (corner 3f + k is corner k of output face f).
#[derive(Clone, Copy, Debug)]
struct Node {
    from: u32,
    opp: u32,
    closed: bool,
    next: u32,
    prev: u32,
}

#[derive(Clone, Copy, Debug)]
struct Border {
    gate: u32,
    len: u32,
    open: u32,
}

/// The traversal state shared, step for step, by the encoder and the decoder.
struct Machine {
    nodes: Vec<Node>,
    stack: Vec<Border>,
    faces: Vec<[u32; 3]>,
    /// For each corner, the corner opposite it across its opposite edge (NONE on a boundary):
    /// the corner table the positions are predicted over (§9.10.3).
    opposite: Vec<u32>,
    /// Faces decoded so far around each vertex: the operation context (§9.10.2).
    degree: Vec<u32>,
    work: u64,
}

impl Machine {
    /// A machine with room for a mesh of `nv` vertices and `nf` faces as meshes usually are (at
    /// most one vertex per face, a split or merge for one face in eight), so that its tables do
    /// not grow while it runs; past that they grow as they fill.
    fn with_capacity(nv: usize, nf: usize) -> Machine {
        let nv = nv.min(nf + 2);
        Machine {
            // One node per vertex, plus one per split or merge.
            nodes: Vec::with_capacity(nv + nf / 8),
            stack: Vec::new(),
            faces: Vec::with_capacity(nf),
            opposite: Vec::with_capacity(3 * nf),
            degree: vec![0; nv],
            work: 0,
        }
    }

    fn node(&mut self, from: u32, opp: u32) -> u32 {
        self.nodes.push(Node { from, opp, closed: false, next: NONE, prev: NONE });
        (self.nodes.len() - 1) as u32
    }

    fn link(&mut self, a: u32, b: u32) {
        self.nodes[a as usize].next = b;
        self.nodes[b as usize].prev = a;
    }

    fn next(&self, n: u32) -> u32 {
        self.nodes[n as usize].next
    }

    fn prev(&self, n: u32) -> u32 {
        self.nodes[n as usize].prev
    }

    fn from(&self, n: u32) -> u32 {
        self.nodes[n as usize].from
    }

    fn top(&self) -> Border {
        *self.stack.last().expect("an active border")
    }

    fn top_mut(&mut self) -> &mut Border {
        self.stack.last_mut().expect("an active border")
    }

    /// The gate's (a, b, opposite corner).
    fn gate(&self) -> (u32, u32, u32) {
        let g = self.top().gate;
        (self.from(g), self.from(self.next(g)), self.nodes[g as usize].opp)
    }

    fn seed(&mut self, v: [u32; 3]) {
        let c = 3 * self.faces.len() as u32;
        let n: Vec<u32> = (0..3).map(|i| self.node(v[i], c + (i as u32 + 2) % 3)).collect();
        self.opposite.extend([NONE; 3]);
        for i in 0..3 {
            self.link(n[i], n[(i + 1) % 3]);
        }
        self.stack.push(Border { gate: n[0], len: 3, open: 3 });
        self.faces.push(v);
        self.count_face(v);
    }

    // Once per face: inline, with the table's growth (for a mesh with more vertices than
    // `with_capacity` expected) out of the way.
    #[inline]
    fn count_face(&mut self, f: [u32; 3]) {
        let top = f[0].max(f[1]).max(f[2]) as usize;
        if top >= self.degree.len() {
            self.grow_degree(top + 1);
        }
        for v in f {
            self.degree[v as usize] += 1;
        }
    }

    #[cold]
    fn grow_degree(&mut self, len: usize) {
        self.degree.resize(len, 0);
    }

    /// The operation model's context: the previous operation and how many faces the gate's
    /// two vertices already have (a vertex's fan tends to close at its valence).
    fn op_context(&self, prev: Op) -> usize {
        let (a, b, _) = self.gate();
        let d = |v: u32| self.degree.get(v as usize).map_or(0, |&d| d.min(7) as usize);
        (prev as usize * 8 + d(b)) * 2 + d(a).min(1)
    }

    /// Emits the face (b, a, t) across the gate and returns its first corner c: corners c, c + 1,
    /// c + 2 are b, a, t. The corner of t faces the gate's opposite corner.
    fn face(&mut self, b: u32, a: u32, t: u32) -> Result<u32> {
        if t == a || t == b {
            return decode_error("base: cut-border triangle repeats a vertex");
        }
        let c = 3 * self.faces.len() as u32;
        self.faces.push([b, a, t]);
        self.opposite.extend([NONE; 3]);
        self.count_face([b, a, t]);
        let g = self.nodes[self.top().gate as usize].opp;
        self.pair(c + 2, g);
        Ok(c)
    }

    fn pair(&mut self, c: u32, d: u32) {
        self.opposite[c as usize] = d;
        self.opposite[d as usize] = c;
    }

    /// `C`: t is new.
    fn new_vertex(&mut self, t: u32) -> Result<()> {
        let (a, b, _) = self.gate();
        let c = self.face(b, a, t)?;
        let g = self.top().gate;
        let h = self.next(g);
        let x = self.node(t, c + 1);
        self.nodes[g as usize].opp = c;
        self.link(g, x);
        self.link(x, h);
        let top = self.top_mut();
        top.len += 1;
        top.open += 1;
        top.gate = x;
        Ok(())
    }

    /// Whether `L` applies: t is the vertex after b over an open edge.
    fn can_connect_forward(&self, t: u32) -> bool {
        let top = self.top();
        let h = self.next(top.gate);
        top.len >= 3 && !self.nodes[h as usize].closed && self.from(self.next(h)) == t
    }

    /// Whether `R` applies: t is the vertex before a over an open edge.
    fn can_connect_backward(&self, t: u32) -> bool {
        let top = self.top();
        let p = self.prev(top.gate);
        top.len >= 3 && !self.nodes[p as usize].closed && self.from(p) == t
    }

    /// `L`.
    fn connect_forward(&mut self) -> Result<()> {
        let g = self.top().gate;
        let h = self.next(g);
        let t = self.from(self.next(h));
        if !self.can_connect_forward(t) {
            return decode_error("base: L without an open edge after the gate");
        }
        let (a, b, _) = self.gate();
        let c = self.face(b, a, t)?;
        self.pair(c + 1, self.nodes[h as usize].opp);
        self.nodes[g as usize].opp = c;
        let i = self.next(h);
        self.link(g, i);
        let top = self.top_mut();
        top.len -= 1;
        top.open -= 1;
        self.settle();
        Ok(())
    }

    /// `R`.
    fn connect_backward(&mut self) -> Result<()> {
        let g = self.top().gate;
        let p = self.prev(g);
        let t = self.from(p);
        if !self.can_connect_backward(t) {
            return decode_error("base: R without an open edge before the gate");
        }
        let (a, b, _) = self.gate();
        let c = self.face(b, a, t)?;
        self.pair(c, self.nodes[p as usize].opp);
        self.nodes[p as usize].opp = c + 1;
        let h = self.next(g);
        self.link(p, h);
        let top = self.top_mut();
        top.len -= 1;
        top.open -= 1;
        top.gate = p;
        self.settle();
        Ok(())
    }

    /// `E`.
    fn close(&mut self) -> Result<()> {
        let top = self.top();
        let t = self.from(self.prev(top.gate));
        if top.len != 3 || !self.can_connect_forward(t) || !self.can_connect_backward(t) {
            return decode_error("base: E on a border that is not an open triangle");
        }
        let (a, b, _) = self.gate();
        let c = self.face(b, a, t)?;
        let (h, p) = (self.next(top.gate), self.prev(top.gate));
        self.pair(c + 1, self.nodes[h as usize].opp);
        self.pair(c, self.nodes[p as usize].opp);
        self.stack.pop();
        Ok(())
    }

    /// `S(d)`: t is d steps after b, 1 ≤ d ≤ len − 2.
    fn split(&mut self, d: u64) -> Result<()> {
        let top = self.top();
        if d == 0 || d + 2 > top.len as u64 {
            return decode_error(format!("base: split offset {d} outside [1, {}]", top.len.saturating_sub(2)));
        }
        self.work += d;
        let g = top.gate;
        let h = self.next(g);
        let (mut j, mut open_b) = (h, 0u32);
        for _ in 0..d {
            open_b += !self.nodes[j as usize].closed as u32;
            j = self.next(j);
        }
        let (a, b, _) = self.gate();
        let t = self.from(j);
        let c = self.face(b, a, t)?;
        let pj = self.prev(j);
        let z = self.node(t, c + 1);
        self.nodes[g as usize].opp = c;
        self.link(g, j);
        self.link(pj, z);
        self.link(z, h);
        let len_b = d as u32 + 1;
        let top = self.top_mut();
        *top = Border { gate: g, len: top.len + 1 - len_b, open: top.open - open_b };
        self.stack.push(Border { gate: z, len: len_b, open: open_b + 1 });
        self.settle_below();
        self.settle();
        Ok(())
    }

    /// `M(k, j)`: t is vertex j (steps from its gate) of the border k places below the top.
    fn merge(&mut self, k: u64, j: u64) -> Result<()> {
        let depth = self.stack.len() as u64;
        if k + 2 > depth {
            return decode_error(format!("base: merge border {k} with only {} below", depth - 1));
        }
        let mi = (depth - 2 - k) as usize;
        let m = self.stack[mi];
        if j >= m.len as u64 {
            return decode_error(format!("base: merge vertex {j} on a border of {}", m.len));
        }
        self.work += j;
        let mut jn = m.gate;
        for _ in 0..j {
            jn = self.next(jn);
        }
        let (a, b, _) = self.gate();
        let t = self.from(jn);
        let c = self.face(b, a, t)?;
        let top = self.top();
        let g = top.gate;
        let h = self.next(g);
        let pj = self.prev(jn);
        let z = self.node(t, c + 1);
        self.nodes[g as usize].opp = c;
        self.link(g, jn);
        self.link(pj, z);
        self.link(z, h);
        self.stack.remove(mi);
        let top = self.top_mut();
        top.len += m.len + 1;
        top.open += m.open + 1;
        Ok(())
    }

    /// `B`: the gate is a boundary edge.
    fn border(&mut self) {
        let top = self.top();
        self.nodes[top.gate as usize].closed = true;
        self.top_mut().open -= 1;
        if self.top().open == 0 {
            self.stack.pop();
            return;
        }
        let mut g = self.next(top.gate);
        self.work += 1;
        while self.nodes[g as usize].closed {
            g = self.next(g);
            self.work += 1;
        }
        self.top_mut().gate = g;
    }

    /// Pops finished borders.
    fn settle(&mut self) {
        while self.stack.last().is_some_and(|b| b.open == 0) {
            self.stack.pop();
        }
    }

    /// A split can leave the lower part with no open edge: drop it.
    fn settle_below(&mut self) {
        let n = self.stack.len();
        if n >= 2 && self.stack[n - 2].open == 0 {
            self.stack.remove(n - 2);
        }
    }

    /// The gate of a border that continues after `settle` pointed at a closed edge? Never:
    /// every operation leaves the top gate on an open edge. Checked in debug builds.
    fn check(&self) {
        if let Some(top) = self.stack.last() {
            debug_assert!(!self.nodes[top.gate as usize].closed, "gate on a closed edge");
        }
    }
}

/// What the encoder spent, estimated from the models' probabilities as it coded (bypass bits
/// exact).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Connectivity: the operations and their arguments.
    pub connectivity_bits: f64,
    /// Geometry: the position residuals.
    pub geometry_bits: f64,
    /// Operation counts, in `C L R E S M B` order.
    pub ops: [u32; 7],
    /// Border-walk steps (spec §9.10.2's work count).
    pub work: u64,
}

/// The range-coder models.
struct Models {
    ops: Vec<AdaptiveModel<7>>,
    /// The first bit below a residual's leading one, per class.
    mantissa_top: [AdaptiveModel<2>; 17],
    /// The largest residual class of the previous position: axis 0's context.
    last_class: usize,
    /// Which of 2, 3 or 4 parallelograms predict a vertex (mask − 1), by count.
    subset: [AdaptiveModel<15>; 3],
    class: Vec<AdaptiveModel<17>>,
    split: AdaptiveModel<33>,
    merge_k: AdaptiveModel<33>,
    merge_j: AdaptiveModel<33>,
}

impl Models {
    fn new() -> Models {
        Models {
            ops: vec![AdaptiveModel::new(); 7 * 8 * 2],
            mantissa_top: Default::default(),
            last_class: 0,
            subset: Default::default(),
            class: vec![AdaptiveModel::new(); 4 * 3 * 4],
            split: AdaptiveModel::new(),
            merge_k: AdaptiveModel::new(),
            merge_j: AdaptiveModel::new(),
        }
    }
}

fn class_of(m: u64) -> usize {
    (64 - m.leading_zeros()) as usize
}

/// Per axis, the class of the spread (max − min) of the parallelograms predicting a vertex of
/// kind 3, bucketed (§9.10.3); 0 for other kinds. Where the parallelograms disagree the surface
/// is not locally flat and the residual is likely large: on the shared meshes this context
/// predicts the residual class better than the previous position's does.
fn spread_buckets(quads: &[[i64; 3]]) -> [usize; 3] {
    if quads.len() < 2 {
        return [0; 3];
    }
    std::array::from_fn(|ax| {
        let (lo, hi) = quads.iter().fold((i64::MAX, i64::MIN), |(lo, hi), q| (lo.min(q[ax]), hi.max(q[ax])));
        match class_of((hi - lo) as u64) {
            0..=2 => 0,
            3..=4 => 1,
            5..=6 => 2,
            _ => 3,
        }
    })
}

/// The residual-class model of axis `ax` (§9.10.3): by kind and axis, then by the spread bucket
/// for kind 3 and by the previous class's bucket for the others.
fn class_ctx(kind: usize, ax: usize, prev_class: usize, spread: [usize; 3]) -> usize {
    (kind * 3 + ax) * 4 + if kind == 3 { spread[ax] } else { bucket(prev_class) }
}

fn bucket(class: usize) -> usize {
    match class {
        0 => 0,
        1..=2 => 1,
        3..=4 => 2,
        _ => 3,
    }
}

fn put_mantissa(enc: &mut RangeEncoder, v: u64, bits: u32) {
    let mut left = bits;
    while left > 0 {
        let n = left.min(16);
        left -= n;
        enc.put_bits(((v >> left) & ((1 << n) - 1)) as u32, n);
    }
}

fn get_mantissa(dec: &mut RangeDecoder<'_>, bits: u32) -> Result<u64> {
    let (mut v, mut left) = (0u64, bits);
    while left > 0 {
        let n = left.min(16);
        left -= n;
        v = (v << n) | dec.get_bits(n)? as u64;
    }
    Ok(v)
}

/// An unsigned value ≥ 0: the class of v + 1, then its bits below the leading one.
fn put_count(enc: &mut RangeEncoder, model: &mut AdaptiveModel<33>, v: u64) -> f64 {
    let c = class_of(v + 1);
    let bits = model.cost(c) + (c - 1) as f64;
    enc.put(model, c);
    put_mantissa(enc, v + 1 - (1 << (c - 1)), c as u32 - 1);
    bits
}

fn get_count(dec: &mut RangeDecoder<'_>, model: &mut AdaptiveModel<33>) -> Result<u64> {
    let c = dec.get(model)?;
    if c == 0 {
        return decode_error("base: count class 0");
    }
    Ok((1u64 << (c - 1)) + get_mantissa(dec, c as u32 - 1)? - 1)
}

/// At most this many parallelograms predict a vertex (the first in corner order).
const MAX_PARALLELOGRAMS: usize = 4;

/// The mean of the parallelograms selected by `mask` (bit i: parallelogram i), rounded and
/// clamped like every prediction.
fn subset_mean(quads: &[[i64; 3]], mask: usize, max: u32) -> [u32; 3] {
    let (mut sum, mut n) = ([0i64; 3], 0i64);
    for (i, q) in quads.iter().enumerate() {
        if mask >> i & 1 == 1 {
            for ax in 0..3 {
                sum[ax] += q[ax];
            }
            n += 1;
        }
    }
    rounded_mean(sum, n, max)
}

/// `floor((Σ + n div 2) / n)` per axis, clamped to the grid (§9.10.3); n = 0 gives the sum.
#[inline]
fn rounded_mean(sum: [i64; 3], n: i64, max: u32) -> [u32; 3] {
    // The common divisors by shifts and a constant division (the same floors as `div_euclid`):
    // about 2% of the decoder's time went to one 64-bit division per axis per vertex.
    let mean = |s: i64| match n {
        ..=1 => s,
        2 => (s + 1) >> 1,
        3 => (s + 1).div_euclid(3),
        4 => (s + 2) >> 2,
        _ => (s + n / 2).div_euclid(n),
    };
    sum.map(|s| mean(s).clamp(0, max as i64) as u32)
}

/// Compressed rows: `items[start[i]..start[i + 1]]` for each i.
struct Rows {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Rows {
    /// Rows for `n` keys from (key, item) pairs, items in the order given.
    fn new(n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Rows {
        let mut start = vec![0u32; n + 1];
        for (k, _) in pairs.clone() {
            start[k as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[n] as usize];
        for (k, it) in pairs {
            items[fill[k as usize] as usize] = it;
            fill[k as usize] += 1;
        }
        Rows { start, items }
    }

    fn row(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// The corner table both halves of the position traversal read: each corner's vertex, its
/// opposite corner, and each vertex's corners in face order.
struct CornerTable<'a> {
    flat: &'a [u32],
    opposite: &'a [u32],
    rows: Rows,
    /// Whether `opposite` pairs corners: the opposite of a corner's opposite is that corner.
    /// The cut-border machine always pairs them; [`PredictionOrder`] relies on it for a
    /// shortcut, and checks it instead of assuming it.
    paired: bool,
}

impl CornerTable<'_> {
    fn new<'a>(nv: usize, faces: &'a [[u32; 3]], opposite: &'a [u32]) -> CornerTable<'a> {
        let flat = faces.as_flattened();
        let rows = Rows::new(nv, flat.iter().enumerate().map(|(c, &v)| (v, c as u32)));
        let paired =
            opposite.iter().enumerate().all(|(c, &o)| o == NONE || opposite.get(o as usize) == Some(&(c as u32)));
        CornerTable { flat, opposite, rows, paired }
    }

    #[inline]
    fn vertex(&self, c: u32) -> usize {
        self.flat[c as usize] as usize
    }

    #[inline]
    fn next(c: u32) -> u32 {
        if c % 3 == 2 { c - 2 } else { c + 1 }
    }

    #[inline]
    fn prev(c: u32) -> u32 {
        if c.is_multiple_of(3) { c + 2 } else { c - 1 }
    }
}

/// Below this many vertices the positions are decoded on one thread: a second one costs about
/// what it saves. (`base_report`, the front end's bases, ten frames each, timed in rotation,
/// four runs: two threads gave 0.70–0.94× the one-thread speed at 450–600 vertices,
/// 0.84–1.09× at 900–1,200, 1.04–1.17× at 1,800 and 1.07–1.27× at 2,400, as the README
/// reports.)
pub const PIPELINE_MIN_VERTICES: usize = 2048;

/// The complete parallelograms that predict a vertex (§9.10.3 step 2): for each, the vertices
/// x, y and u of `P_x + P_y − P_u`, the first [`MAX_PARALLELOGRAMS`] in corner order.
#[derive(Clone, Copy, Debug, Default)]
struct Parallelograms {
    n: u8,
    xyu: [[u32; 3]; MAX_PARALLELOGRAMS],
}

impl Parallelograms {
    /// Those of `v`'s corners, `known` holding the vertices decoded before v. Which ones are
    /// complete depends on the order alone, never on a position.
    #[inline]
    fn of(t: &CornerTable<'_>, v: usize, known: impl Fn(usize) -> bool) -> Parallelograms {
        let mut p = Parallelograms::default();
        for &c in t.rows.row(v) {
            let o = t.opposite[c as usize];
            if o == NONE {
                continue;
            }
            let (x, y, u) = (t.vertex(CornerTable::next(c)), t.vertex(CornerTable::prev(c)), t.vertex(o));
            if known(x) && known(y) && known(u) {
                p.xyu[p.n as usize] = [x as u32, y as u32, u as u32];
                p.n += 1;
                if p.n as usize == MAX_PARALLELOGRAMS {
                    break;
                }
            }
        }
        p
    }
}

/// Vertices per message from the order's thread to the positions' (see [`traverse_positions`]).
const ORDER_BATCH: usize = 256;

/// A message from the order's thread: the next vertices in order, and either all their
/// parallelograms or none (left to the positions' thread to find). Without them a vertex costs
/// 4 bytes, not 56: where the order is the slower half, the positions' thread finds them all.
#[derive(Default)]
struct OrderBatch {
    vertices: Vec<u32>,
    parallelograms: Vec<Parallelograms>,
}
/// Messages in flight at most: what the order's thread may run ahead is bounded, whatever the
/// mesh (about 0.9 MB).
const ORDER_BATCHES_IN_FLIGHT: usize = 64;
/// The order's thread finds the parallelograms of a batch itself while at least this many of
/// its batches wait to be decoded, and leaves them to the positions' thread otherwise.
const AHEAD_TO_HELP: usize = 2;

/// Codes (or decodes) every position in *prediction-degree order* (§9.10.3): next is always a
/// vertex with the most parallelograms whose three other vertices are known, so most vertices
/// are predicted from several. `code(v, kind, prediction, parallelograms)` returns v's position.
///
/// The order and which parallelograms are complete (steps 1, 2 and 4, [`PredictionOrder`])
/// depend on the connectivity alone, so they can run ahead of the positions ([`code_in_order`],
/// steps 2 and 3). With `pipeline` they do, on a second thread that sends the vertices in
/// batches, and the two overlap; the result is the same either way.
///
/// Which thread finds the parallelograms balances itself: the order's thread does while it is
/// ahead (batches are waiting), the positions' thread where it would otherwise wait. Where the
/// positions are costly (koala_50k, 14.6 bits a vertex) the order's thread, which had taken
/// 4 ms to the positions' 10, takes most of them; where they are cheap (face_rangemap_86k,
/// 4.8 bits) the order is the longer half and keeps few.
fn traverse_positions(
    nv: usize,
    faces: &[[u32; 3]],
    opposite: &[u32],
    max: u32,
    pipeline: bool,
    code: impl FnMut(usize, usize, [u32; 3], &[[i64; 3]]) -> Result<[u32; 3]>,
) -> Result<Vec<[u32; 3]>> {
    let table = CornerTable::new(nv, faces, opposite);
    let one_thread = |code| {
        let mut order = PredictionOrder::new(&table, nv);
        let mut found = Vec::with_capacity(1);
        // It holds one vertex per step of `code_in_order`'s, so it never runs out.
        let next = |_| match (order.step(Some(&mut found)), found.pop()) {
            (Some(v), p @ Some(_)) => Ok((v, p)),
            _ => decode_error("base: the position order ended early"),
        };
        code_in_order(&table, nv, max, next, code)
    };
    if !pipeline {
        return one_thread(code);
    }
    let (send, receive) = std::sync::mpsc::sync_channel::<OrderBatch>(ORDER_BATCHES_IN_FLIGHT);
    // Batches sent and batches taken: their difference is how far the order's thread is ahead.
    let (sent, taken) = (AtomicUsize::new(0), AtomicUsize::new(0));
    std::thread::scope(|scope| {
        let producer = std::thread::Builder::new().name("ztmesh-base-order".into()).spawn_scoped(scope, || {
            let mut batch = OrderBatch::default();
            let mut order = PredictionOrder::new(&table, nv);
            let mut find = false;
            while let Some(v) = order.step(find.then_some(&mut batch.parallelograms)) {
                batch.vertices.push(v);
                if batch.vertices.len() == ORDER_BATCH {
                    // A closed channel: the positions failed, so the rest is not needed.
                    if send.send(std::mem::take(&mut batch)).is_err() {
                        return;
                    }
                    // Set for a whole batch, so a batch has every step's parallelograms or none.
                    let sent = sent.fetch_add(1, Ordering::Relaxed) + 1;
                    find = sent - taken.load(Ordering::Relaxed) >= AHEAD_TO_HELP;
                }
            }
            if !batch.vertices.is_empty() {
                let _ = send.send(batch);
            }
        });
        // No thread to be had (a process at its thread limit): the same work on this one.
        let Ok(producer) = producer else { return one_thread(code) };
        let (mut batch, mut at) = (OrderBatch::default(), 0);
        let order = |_| loop {
            if let Some(&v) = batch.vertices.get(at) {
                let p = batch.parallelograms.get(at).copied();
                at += 1;
                return Ok((v, p));
            }
            match next_batch(&receive) {
                Some(next) => {
                    taken.fetch_add(1, Ordering::Relaxed);
                    (batch, at) = (next, 0);
                }
                None => return decode_error("base: the position order ended early"),
            }
        };
        let out = code_in_order(&table, nv, max, order, code);
        // Closing the channel stops the order's thread at its next batch if it is still busy.
        drop(receive);
        // Joined by hand, not by the scope: the scope's implicit join returns once the closure
        // is done, before the thread's thread-local destructors have run (rust-lang/rust#116179;
        // an explicit join waits for them), and LeakSanitizer in the fuzz builds then reported
        // the thread's exit bookkeeping as a leak.
        if let Err(panic) = producer.join() {
            std::panic::resume_unwind(panic);
        }
        out
    })
}

/// The next batch from the order's thread, `None` once it has stopped. Where the order is the
/// slower half the positions' thread waits at every batch, so it spins, then yields, before it
/// sleeps, as the thread waiting for the next vertex did before batches: a sleeping thread
/// wakes up to tens of microseconds late, at each of the hundreds of batches of a large mesh.
/// (`base_decode_profile`, two threads, best of four alternating rounds against `recv` alone:
/// face_rangemap_86k 23.6 → 23.0 ms, koala_50k 15.2 → 14.3 ms.)
fn next_batch(receive: &std::sync::mpsc::Receiver<OrderBatch>) -> Option<OrderBatch> {
    for spins in 0..4096u32 {
        match receive.try_recv() {
            Ok(batch) => return Some(batch),
            Err(std::sync::mpsc::TryRecvError::Disconnected) => return None,
            Err(std::sync::mpsc::TryRecvError::Empty) if spins < 256 => std::hint::spin_loop(),
            Err(std::sync::mpsc::TryRecvError::Empty) => std::thread::yield_now(),
        }
    }
    receive.recv().ok()
}

/// §9.10.3 steps 1 and 4, and which parallelograms step 2 takes: the vertices in
/// prediction-degree order, each with its complete parallelograms. It reads only the
/// connectivity.
struct PredictionOrder<'t, 'a> {
    t: &'t CornerTable<'a>,
    /// Per vertex, in one byte: [`KNOWN`], [`TOUCHED`], and in the low two bits its degree
    /// class, min(degree, 3) (§9.10.3). One load tells a stack entry's validity (the byte
    /// equals the stack's class: not known, that class) and a neighbour's state, where three
    /// arrays took up to three.
    state: Vec<u8>,
    /// Per corner with a parallelogram, how many of its three other vertices are still unknown.
    missing: Vec<u8>,
    buckets: [Vec<u32>; 4],
    next_seed: usize,
    left: usize,
}

/// [`PredictionOrder::state`]: the vertex is known.
const KNOWN: u8 = 8;
/// [`PredictionOrder::state`]: the vertex is touched.
const TOUCHED: u8 = 4;
/// [`PredictionOrder::state`]: the degree class bits.
const CLASS: u8 = 3;

impl<'t, 'a> PredictionOrder<'t, 'a> {
    fn new(t: &'t CornerTable<'a>, nv: usize) -> Self {
        PredictionOrder {
            t,
            state: vec![0; nv],
            missing: t.opposite.iter().map(|&o| if o == NONE { u8::MAX } else { 3 }).collect(),
            buckets: Default::default(),
            next_seed: 0,
            left: nv,
        }
    }
}

/// [`Parallelograms::of`] v, from the counters of [`PredictionOrder`]: with paired opposite
/// corners, `missing[c]` is how many of corner c's x, y and u are unknown while c's own vertex
/// is (each vertex, once known, counts down each of the slots it fills exactly once: x through
/// the corner after c, y through the one before, u through c's opposite, whose opposite is c),
/// so a corner of v has a complete parallelogram exactly where it is 0. The same answer
/// without three lookups a corner.
#[inline]
fn counted_parallelograms(t: &CornerTable<'_>, missing: &[u8], v: usize) -> Parallelograms {
    let mut p = Parallelograms::default();
    for &c in t.rows.row(v) {
        if missing[c as usize] == 0 {
            let (x, y) = (t.vertex(CornerTable::next(c)), t.vertex(CornerTable::prev(c)));
            p.xyu[p.n as usize] = [x as u32, y as u32, t.vertex(t.opposite[c as usize]) as u32];
            p.n += 1;
            if p.n as usize == MAX_PARALLELOGRAMS {
                break;
            }
        }
    }
    p
}

impl PredictionOrder<'_, '_> {
    /// The next vertex in order (`None` after the last), its parallelograms pushed onto
    /// `parallelograms` where given (left to find otherwise).
    fn step(&mut self, parallelograms: Option<&mut Vec<Parallelograms>>) -> Option<u32> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        // The tables, borrowed apart as plain slices, so that the compiler knows they do not
        // overlap.
        let PredictionOrder { t, state, missing, buckets, next_seed, .. } = self;
        let t: &CornerTable<'_> = t;
        let (state, missing) = (&mut state[..], &mut missing[..]);
        // The highest non-empty stack's most recent entry that is still current (not known, and
        // of that class: its state byte is the class); else a seed.
        let mut pick = None;
        'find: for b in (0..4).rev() {
            while let Some(v) = buckets[b].pop() {
                if state[v as usize] & (KNOWN | CLASS) == b as u8 {
                    pick = Some(v as usize);
                    break 'find;
                }
            }
        }
        let v = match pick {
            Some(v) => v,
            None => {
                // An unknown vertex is left: `left` counts them.
                while state[*next_seed] & KNOWN != 0 {
                    *next_seed += 1;
                }
                *next_seed
            }
        };
        if let Some(out) = parallelograms {
            out.push(if t.paired {
                counted_parallelograms(t, missing, v)
            } else {
                Parallelograms::of(t, v, |w| state[w] & KNOWN != 0)
            });
        }
        state[v] |= KNOWN;
        // Corner k's parallelogram lost one unknown vertex; where it is now complete, w's
        // degree grows and w goes on the stack of its new class.
        let count_down = |missing: &mut [u8], buckets: &mut [Vec<u32>; 4], k: u32, w: usize, s: u8| {
            let m = &mut missing[k as usize];
            if *m == u8::MAX {
                return s;
            }
            *m -= 1;
            if *m != 0 {
                return s;
            }
            let s = if s & CLASS < 3 { s + 1 } else { s };
            buckets[(s & CLASS) as usize].push(w as u32);
            s
        };
        // Parallelograms v takes part in: those of the other two corners of v's faces (v is one
        // of their x, y; their vertices become touched) and of the corners opposite v's (v is
        // their u).
        for &c in t.rows.row(v) {
            for k in [CornerTable::next(c), CornerTable::prev(c)] {
                let w = t.vertex(k);
                let mut s = state[w];
                if s & KNOWN != 0 {
                    continue;
                }
                if s & TOUCHED == 0 {
                    s |= TOUCHED;
                    buckets[(s & CLASS) as usize].push(w as u32);
                }
                state[w] = count_down(missing, buckets, k, w, s);
            }
            let o = t.opposite[c as usize];
            if o != NONE {
                let w = t.vertex(o);
                let s = state[w];
                if s & KNOWN == 0 {
                    state[w] = count_down(missing, buckets, o, w, s);
                }
            }
        }
        Some(v as u32)
    }
}

/// §9.10.3 steps 2 and 3 for the vertices `order(0), order(1), …`, each with its complete
/// parallelograms where the order found them (found here otherwise): the prediction from the
/// positions already known, then `code`. Kind: 3 for two or more complete parallelograms, 2 for
/// one, 1 for the mean of known vertices sharing a face with v, 0 for a vertex with no known
/// neighbour (the previous position, or the grid centre).
///
/// The parallelogram of corner c (vertex v, with x and y the other corners of its face) is
/// `P_x + P_y − P_u`, u the vertex of the opposite corner.
fn code_in_order(
    t: &CornerTable<'_>,
    nv: usize,
    max: u32,
    mut order: impl FnMut(usize) -> Result<(u32, Option<Parallelograms>)>,
    mut code: impl FnMut(usize, usize, [u32; 3], &[[i64; 3]]) -> Result<[u32; 3]>,
) -> Result<Vec<[u32; 3]>> {
    let mut pos = vec![[0u32; 3]; nv];
    let mut known = vec![false; nv];
    let mut last = [max.div_ceil(2); 3];
    for i in 0..nv {
        let (v, found) = order(i)?;
        let v = v as usize;
        // `known` holds exactly the vertices before v in the order, as the order's did.
        let par = found.unwrap_or_else(|| Parallelograms::of(t, v, |w| known[w]));
        let mut quads = [[0i64; 3]; MAX_PARALLELOGRAMS];
        let nq = par.n as usize;
        for (q, &[x, y, u]) in quads.iter_mut().zip(&par.xyu[..nq]) {
            let (px, py, pu) = (pos[x as usize], pos[y as usize], pos[u as usize]);
            *q = [0, 1, 2].map(|ax| px[ax] as i64 + py[ax] as i64 - pu[ax] as i64);
        }
        let (mut sum, mut n) = ([0i64; 3], 0i64);
        if nq == 0 {
            for &c in t.rows.row(v) {
                for u in [t.vertex(CornerTable::next(c)), t.vertex(CornerTable::prev(c))] {
                    if known[u] {
                        for ax in 0..3 {
                            sum[ax] += pos[u][ax] as i64;
                        }
                        n += 1;
                    }
                }
            }
        }
        let kind = match (nq, n) {
            (2.., _) => 3,
            (1, _) => 2,
            (0, 1..) => 1,
            _ => 0,
        };
        let pred = match kind {
            0 => last,
            1 => rounded_mean(sum, n, max),
            _ => [0; 3], // unused: the parallelograms predict
        };
        pos[v] = code(v, kind, pred, &quads[..nq])?;
        last = pos[v];
        known[v] = true;
    }
    Ok(pos)
}

fn put_position(
    enc: &mut RangeEncoder,
    m: &mut Models,
    kind: usize,
    spread: [usize; 3],
    pred: [u32; 3],
    pos: [u32; 3],
) -> f64 {
    let mut prev_class = m.last_class;
    let mut largest = 0;
    let mut bits = 0.0;
    for ax in 0..3 {
        let r = pos[ax] as i64 - pred[ax] as i64;
        let c = class_of(r.unsigned_abs());
        largest = largest.max(c);
        let model = &mut m.class[class_ctx(kind, ax, prev_class, spread)];
        bits += model.cost(c);
        enc.put(model, c);
        if c > 0 {
            bits += 1.0;
            enc.put_bits((r < 0) as u32, 1);
            let w = r.unsigned_abs() - (1 << (c - 1));
            if c >= 2 {
                // The first bit below the leading one is skewed towards 0 (Laplacian residuals).
                let top = (w >> (c - 2)) as usize & 1;
                bits += m.mantissa_top[c].cost(top) + (c - 2) as f64;
                enc.put(&mut m.mantissa_top[c], top);
                put_mantissa(enc, w & ((1 << (c - 2)) - 1), c as u32 - 2);
            }
        }
        prev_class = c;
    }
    m.last_class = largest;
    bits
}

/// What [`put_position`] would spend, without coding or adapting.
fn position_cost(m: &Models, kind: usize, spread: [usize; 3], pred: [u32; 3], pos: [u32; 3]) -> f64 {
    let mut prev_class = m.last_class;
    let mut bits = 0.0;
    for ax in 0..3 {
        let r = pos[ax] as i64 - pred[ax] as i64;
        let c = class_of(r.unsigned_abs());
        bits += m.class[class_ctx(kind, ax, prev_class, spread)].cost(c);
        if c > 0 {
            bits += 1.0;
            if c >= 2 {
                let top = ((r.unsigned_abs() - (1 << (c - 1))) >> (c - 2)) as usize & 1;
                bits += m.mantissa_top[c].cost(top) + (c - 2) as f64;
            }
        }
        prev_class = c;
    }
    bits
}

fn get_position(
    dec: &mut RangeDecoder<'_>,
    m: &mut Models,
    kind: usize,
    spread: [usize; 3],
    pred: [u32; 3],
    max: u32,
) -> Result<[u32; 3]> {
    let mut out = [0u32; 3];
    let mut prev_class = m.last_class;
    let mut largest = 0;
    for ax in 0..3 {
        let c = dec.get(&mut m.class[class_ctx(kind, ax, prev_class, spread)])?;
        largest = largest.max(c);
        let mut r = 0i64;
        if c > 0 {
            let neg = dec.get_bits(1)? == 1;
            let mut w = 0i64;
            if c >= 2 {
                let top = dec.get(&mut m.mantissa_top[c])? as i64;
                w = (top << (c - 2)) | get_mantissa(dec, c as u32 - 2)? as i64;
            }
            let mag = (1i64 << (c - 1)) + w;
            r = if neg { -mag } else { mag };
        }
        let v = pred[ax] as i64 + r;
        if !(0..=max as i64).contains(&v) {
            return decode_error(format!("base: position {v} outside the {max} grid"));
        }
        out[ax] = v as u32;
        prev_class = c;
    }
    m.last_class = largest;
    Ok(out)
}

/// Encodes a mesh, or returns `None` when it is not one the cut-border coder takes (the caller
/// then codes it raw): not an oriented edge-manifold, a vertex shared by separate fans, an
/// unreferenced vertex, over the work limit, or (a defect) a body that does not decode back.
pub fn encode(m: &BaseMesh, bitdepth: u8) -> Option<Vec<u8>> {
    encode_with_stats(m, bitdepth).map(|(b, _)| b)
}

/// [`encode`], with what the bits went to.
pub fn encode_with_stats(m: &BaseMesh, bitdepth: u8) -> Option<(Vec<u8>, Stats)> {
    let (nv, nf) = (m.positions.len(), m.faces.len());
    if nf == 0 || nv > u32::MAX as usize / 2 {
        return None;
    }
    let max = (1u32 << bitdepth) - 1;
    if m.positions.iter().flatten().any(|&c| c > max) {
        return None;
    }
    let mut across: HashMap<(u32, u32), u32> = HashMap::with_capacity(nf * 3);
    let mut referenced = vec![false; nv];
    for (i, f) in m.faces.iter().enumerate() {
        if f.iter().any(|&v| v as usize >= nv) || f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            return None;
        }
        for k in 0..3 {
            referenced[f[k] as usize] = true;
            if across.insert((f[k], f[(k + 1) % 3]), i as u32).is_some() {
                return None; // a directed edge twice: unoriented or non-manifold
            }
        }
    }
    if referenced.iter().any(|r| !r) {
        return None;
    }
    let mut new_id = vec![NONE; nv];
    let mut order: Vec<u32> = Vec::with_capacity(nv);
    let mut visited = vec![false; nf];
    let mut mach = Machine::with_capacity(nv, nf);
    let mut models = Models::new();
    let mut enc = RangeEncoder::new();
    let mut prev_op = Op::C;
    let mut stats = Stats::default();
    let put_op = |enc: &mut RangeEncoder, models: &mut Models, ctx: usize, op: Op, stats: &mut Stats| {
        let model = &mut models.ops[ctx];
        stats.connectivity_bits += model.cost(op as usize);
        stats.ops[op as usize] += 1;
        enc.put(model, op as usize);
    };
    let mut next_seed = 0;
    let mut add_vertex = |v: u32, new_id: &mut Vec<u32>| {
        new_id[v as usize] = order.len() as u32;
        order.push(v);
    };
    while mach.faces.len() < nf {
        if mach.stack.is_empty() {
            while visited[next_seed] {
                next_seed += 1;
            }
            let f = m.faces[next_seed];
            if f.iter().any(|&v| new_id[v as usize] != NONE) {
                return None; // a vertex shared with a finished part: non-manifold vertex
            }
            for &v in &f {
                add_vertex(v, &mut new_id);
            }
            visited[next_seed] = true;
            mach.seed(f);
            continue;
        }
        let (a, b, _) = mach.gate();
        let ctx = mach.op_context(prev_op);
        let op = match across.get(&(b, a)) {
            None => {
                mach.border();
                Op::B
            }
            Some(&fi) => {
                if visited[fi as usize] {
                    return None;
                }
                visited[fi as usize] = true;
                let f = m.faces[fi as usize];
                let t = f.into_iter().find(|&v| v != a && v != b)?;
                if new_id[t as usize] == NONE {
                    put_op(&mut enc, &mut models, ctx, Op::C, &mut stats);
                    add_vertex(t, &mut new_id);
                    mach.new_vertex(t).ok()?;
                    prev_op = Op::C;
                    mach.check();
                    continue;
                }
                let (l, r) = (mach.can_connect_forward(t), mach.can_connect_backward(t));
                if l && r && mach.top().len == 3 {
                    mach.close().ok()?;
                    Op::E
                } else if l {
                    mach.connect_forward().ok()?;
                    Op::L
                } else if r {
                    mach.connect_backward().ok()?;
                    Op::R
                } else if let Some(d) = find_on_top(&mach, t) {
                    put_op(&mut enc, &mut models, ctx, Op::S, &mut stats);
                    stats.connectivity_bits += put_count(&mut enc, &mut models.split, d - 1);
                    mach.split(d).ok()?;
                    prev_op = Op::S;
                    mach.check();
                    continue;
                } else if let Some((k, j)) = find_below(&mach, t) {
                    put_op(&mut enc, &mut models, ctx, Op::M, &mut stats);
                    stats.connectivity_bits += put_count(&mut enc, &mut models.merge_k, k);
                    stats.connectivity_bits += put_count(&mut enc, &mut models.merge_j, j);
                    mach.merge(k, j).ok()?;
                    prev_op = Op::M;
                    mach.check();
                    continue;
                } else {
                    return None; // t is on no border: a non-manifold vertex
                }
            }
        };
        put_op(&mut enc, &mut models, ctx, op, &mut stats);
        prev_op = op;
        mach.check();
        if mach.work > work_limit(nf) {
            return None;
        }
    }
    if order.len() != nv || mach.work > work_limit(nf) {
        return None;
    }
    // Positions, in decoding order, once the whole connectivity is known.
    let renumber = |v: u32| new_id[v as usize];
    let expect = BaseMesh {
        positions: order.iter().map(|&v| m.positions[v as usize]).collect(),
        faces: mach.faces.iter().map(|f| f.map(renumber)).collect(),
    };
    traverse_positions(nv, &expect.faces, &mach.opposite, max, false, |v, kind, pred, quads| {
        let target = expect.positions[v];
        let spread = spread_buckets(quads);
        let pred = match quads.len() {
            0 => pred,
            1 => subset_mean(quads, 1, max),
            k => {
                // The subset of parallelograms whose mean costs least, side information included.
                let model = &models.subset[k - 2];
                let best = (1..1usize << k)
                    .map(|mask| {
                        let p = subset_mean(quads, mask, max);
                        (model.cost(mask - 1) + position_cost(&models, kind, spread, p, target), mask)
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map_or(1, |(_, m)| m);
                stats.geometry_bits += models.subset[k - 2].cost(best - 1);
                enc.put(&mut models.subset[k - 2], best - 1);
                subset_mean(quads, best, max)
            }
        };
        stats.geometry_bits += put_position(&mut enc, &mut models, kind, spread, pred, target);
        Ok(target)
    })
    .ok()?;
    let body = enc.finish();
    stats.work = mach.work;
    if nf as u64 > face_limit(body.len()) {
        return None;
    }
    match decode(&body, nv, nf, bitdepth) {
        Ok(d) if d == expect => Some((body, stats)),
        _ => None,
    }
}

/// The split offset of t on the top border, the first match after b.
fn find_on_top(mach: &Machine, t: u32) -> Option<u64> {
    let top = mach.top();
    let mut n = mach.next(mach.next(top.gate));
    for d in 1..top.len.saturating_sub(1) as u64 {
        if mach.from(n) == t {
            return Some(d);
        }
        n = mach.next(n);
    }
    None
}

/// The border below the top holding t, and t's position from that border's gate.
fn find_below(mach: &Machine, t: u32) -> Option<(u64, u64)> {
    for (k, b) in mach.stack.iter().rev().skip(1).enumerate() {
        let mut n = b.gate;
        for j in 0..b.len as u64 {
            if mach.from(n) == t {
                return Some((k as u64, j));
            }
            n = mach.next(n);
        }
    }
    None
}

/// Decodes a cut-border body into a mesh of `nv` vertices and `nf` faces, in canonical order.
///
/// A mesh of [`PIPELINE_MIN_VERTICES`] or more, on a machine with more than one core, has its
/// position order computed on a second thread while this one decodes the positions.
pub fn decode(data: &[u8], nv: usize, nf: usize, bitdepth: u8) -> Result<BaseMesh> {
    decode_with(data, nv, nf, bitdepth, nv >= PIPELINE_MIN_VERTICES && cores() > 1)
}

fn cores() -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// [`decode`], with the second thread or without it.
pub fn decode_with(data: &[u8], nv: usize, nf: usize, bitdepth: u8, pipeline: bool) -> Result<BaseMesh> {
    let max = (1u32 << bitdepth) - 1;
    if nf as u64 > face_limit(data.len()) {
        return decode_error(format!("base: {nf} faces from {} bytes of cut-border data", data.len()));
    }
    let mut dec = RangeDecoder::new(data);
    let mut models = Models::new();
    // Room for the declared mesh, but no more than its data could plausibly hold: a real unit
    // spends at least a bit per face (1.7 on face_rangemap_86k, the least of the shared
    // meshes), so 8 per byte. A hostile unit thus reserves under 0.5 KB per byte of data,
    // less than the 64 faces per byte (§9.10.2) it may make the decoder build.
    let mut mach = Machine::with_capacity(nv, nf.min(8 * data.len() + 64));
    let mut vertices = 0usize;
    let mut prev_op = Op::C;
    let limit = work_limit(nf);
    while mach.faces.len() < nf {
        if dec.overrun() > OVERRUN_SLACK {
            return decode_error("base: cut-border data ends early");
        }
        if mach.work > limit {
            return decode_error(format!("base: cut-border traversal exceeds its work limit {limit}"));
        }
        if mach.stack.is_empty() {
            if vertices + 3 > nv {
                return decode_error(format!("base: a new component needs 3 vertices, {nv} declared"));
            }
            let n0 = vertices as u32;
            vertices += 3;
            mach.seed([n0, n0 + 1, n0 + 2]);
            continue;
        }
        let op = OPS[dec.get(&mut models.ops[mach.op_context(prev_op)])?];
        match op {
            Op::C => {
                if vertices >= nv {
                    return decode_error(format!("base: more than the {nv} declared vertices"));
                }
                mach.new_vertex(vertices as u32)?;
                vertices += 1;
            }
            Op::L => mach.connect_forward()?,
            Op::R => mach.connect_backward()?,
            Op::E => mach.close()?,
            Op::S => {
                let d = get_count(&mut dec, &mut models.split)? + 1;
                mach.split(d)?;
            }
            Op::M => {
                let k = get_count(&mut dec, &mut models.merge_k)?;
                let j = get_count(&mut dec, &mut models.merge_j)?;
                mach.merge(k, j)?;
            }
            Op::B => mach.border(),
        }
        prev_op = op;
    }
    if mach.work > limit {
        return decode_error(format!("base: cut-border traversal exceeds its work limit {limit}"));
    }
    if vertices != nv {
        return decode_error(format!("base: decoded {vertices} vertices, {nv} declared"));
    }
    let positions = traverse_positions(nv, &mach.faces, &mach.opposite, max, pipeline, |_, kind, pred, quads| {
        let spread = spread_buckets(quads);
        let pred = match quads.len() {
            0 => pred,
            1 => subset_mean(quads, 1, max),
            k => subset_mean(quads, dec.get(&mut models.subset[k - 2])? + 1, max),
        };
        let p = get_position(&mut dec, &mut models, kind, spread, pred, max)?;
        if dec.overrun() > OVERRUN_SLACK {
            return decode_error("base: cut-border data ends early");
        }
        Ok(p)
    })?;
    Ok(BaseMesh { positions, faces: mach.faces })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A w × h grid of quads split into triangles, optionally with quads removed (holes).
    fn grid(w: u32, h: u32, hole: impl Fn(u32, u32) -> bool) -> BaseMesh {
        let positions = (0..=h).flat_map(|y| (0..=w).map(move |x| [x * 7, y * 5, (x * y) % 13])).collect();
        let id = |x: u32, y: u32| y * (w + 1) + x;
        let mut faces = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if !hole(x, y) {
                    faces.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                    faces.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
                }
            }
        }
        let mut m = BaseMesh { positions, faces };
        drop_unreferenced(&mut m);
        m
    }

    fn drop_unreferenced(m: &mut BaseMesh) {
        let mut map = vec![NONE; m.positions.len()];
        let mut pos = Vec::new();
        for f in &mut m.faces {
            for v in f.iter_mut() {
                if map[*v as usize] == NONE {
                    map[*v as usize] = pos.len() as u32;
                    pos.push(m.positions[*v as usize]);
                }
                *v = map[*v as usize];
            }
        }
        m.positions = pos;
    }

    /// The same mesh up to vertex renumbering and face rotation, face order ignored.
    fn same_mesh(a: &BaseMesh, b: &BaseMesh) -> bool {
        let canon = |m: &BaseMesh| {
            let mut fs: Vec<[[u32; 3]; 3]> = m
                .faces
                .iter()
                .map(|f| {
                    let p = f.map(|v| m.positions[v as usize]);
                    let k = (0..3).min_by_key(|&k| p[k]).unwrap();
                    [p[k], p[(k + 1) % 3], p[(k + 2) % 3]]
                })
                .collect();
            fs.sort();
            fs
        };
        a.positions.len() == b.positions.len() && canon(a) == canon(b)
    }

    fn round_trip(m: &BaseMesh) -> BaseMesh {
        let body = encode(m, 12).expect("cut-border takes this mesh");
        let d = decode(&body, m.positions.len(), m.faces.len(), 12).unwrap();
        assert!(same_mesh(m, &d));
        d
    }

    /// The parallelograms come out the same whichever thread finds them: the order's (every
    /// step), the positions' (none), or a mix of the two, as the balancing in
    /// [`traverse_positions`] makes; and the order's counters give what three known vertices a
    /// corner do. Each vertex gets the same kind, prediction and parallelograms, so the same
    /// position.
    #[test]
    fn parallelograms_found_by_either_thread_agree() {
        let m = round_trip(&grid(12, 9, |x, y| (x, y) == (5, 4) || (x == 2 && y > 5) || x == 9));
        let nv = m.positions.len();
        let mut opposite = vec![NONE; 3 * m.faces.len()];
        // The opposite corners of the decoded faces, paired by their shared edge.
        let mut edges = HashMap::new();
        for (c, _) in m.faces.as_flattened().iter().enumerate() {
            let f = &m.faces[c / 3];
            let (a, b) = (f[(c + 1) % 3], f[(c + 2) % 3]);
            match edges.remove(&(b, a)) {
                Some(d) => {
                    opposite[c] = d;
                    opposite[d as usize] = c as u32;
                }
                None => {
                    edges.insert((a, b), c as u32);
                }
            }
        }
        let table = CornerTable::new(nv, &m.faces, &opposite);
        assert!(table.paired);
        let mut unpaired = CornerTable::new(nv, &m.faces, &opposite);
        unpaired.paired = false;
        let steps_over = |table: &CornerTable<'_>, find: &dyn Fn(usize) -> bool| {
            let mut order = PredictionOrder::new(table, nv);
            let mut out = Vec::new();
            for i in 0..nv {
                let mut found = Vec::new();
                let v = order.step(find(i).then_some(&mut found)).expect("one step per vertex");
                out.push((v, found.pop()));
            }
            assert!(order.step(None).is_none());
            out
        };
        let steps = |find: &dyn Fn(usize) -> bool| steps_over(&table, find);
        let coded = |steps: Vec<(u32, Option<Parallelograms>)>| {
            let mut seen = Vec::new();
            code_in_order(
                &table,
                nv,
                4095,
                |i| Ok(steps[i]),
                |v, kind, pred, quads| {
                    seen.push((v, kind, pred, quads.to_vec()));
                    Ok(m.positions[v])
                },
            )
            .unwrap();
            seen
        };
        let all = steps(&|_| true);
        // Every kind of step: none, one and several parallelograms.
        let count =
            |k: std::ops::RangeInclusive<u8>| all.iter().filter(|s| s.1.is_some_and(|p| k.contains(&p.n))).count();
        assert!(count(0..=0) > 0 && count(1..=1) > 0 && count(2..=4) > nv / 3, "{nv} vertices");
        let want = coded(all);
        assert_eq!(coded(steps(&|_| false)), want);
        assert_eq!(coded(steps(&|i| i % 7 < 3)), want);
        assert_eq!(coded(steps_over(&unpaired, &|_| true)), want);
    }

    #[test]
    fn grids_with_and_without_holes() {
        round_trip(&grid(6, 4, |_, _| false));
        round_trip(&grid(9, 9, |x, y| (x, y) == (4, 4) || (x == 2 && y > 5)));
        // Two components.
        let d = round_trip(&grid(8, 3, |x, _| x == 4));
        assert_eq!(d.faces.len(), 2 * 7 * 3);
    }

    #[test]
    fn closed_surfaces_of_genus_zero_and_one() {
        round_trip(&BaseMesh {
            positions: vec![[0, 0, 0], [9, 0, 0], [0, 9, 0], [0, 0, 9]],
            faces: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        });
        // A torus: a periodic grid.
        let (w, h) = (7u32, 5u32);
        let id = |x: u32, y: u32| (y % h) * w + (x % w);
        let positions = (0..h).flat_map(|y| (0..w).map(move |x| [x * 11 + y, y * 13, x * y])).collect();
        let mut faces = Vec::new();
        for y in 0..h {
            for x in 0..w {
                faces.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                faces.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
        round_trip(&BaseMesh { positions, faces });
    }

    #[test]
    fn re_encoding_the_decoded_mesh_is_idempotent() {
        let m = grid(9, 9, |x, y| (x, y) == (4, 4));
        let d = round_trip(&m);
        let body = encode(&d, 12).unwrap();
        assert_eq!(decode(&body, d.positions.len(), d.faces.len(), 12).unwrap(), d);
    }

    #[test]
    fn refuses_what_it_cannot_code() {
        let mut m = grid(3, 3, |_, _| false);
        m.faces[0].swap(1, 2); // one face flipped: unoriented
        assert!(encode(&m, 12).is_none());
        let mut m = grid(3, 3, |_, _| false);
        m.positions.push([1, 1, 1]); // unreferenced
        assert!(encode(&m, 12).is_none());
        // Two fans sharing one vertex (a bow-tie).
        let bow = BaseMesh {
            positions: vec![[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 0], [3, 2, 0]],
            faces: vec![[0, 1, 2], [0, 3, 4]],
        };
        assert!(encode(&bow, 12).is_none());
    }

    #[test]
    fn hostile_bodies_fail_cleanly() {
        let m = grid(6, 6, |x, y| (x, y) == (2, 3) || (x, y) == (4, 1));
        let body = encode(&m, 12).unwrap();
        let (nv, nf) = (m.positions.len(), m.faces.len());
        for cut in 0..body.len() {
            let _ = decode(&body[..cut], nv, nf, 12);
        }
        for i in 0..body.len() * 8 {
            let mut b = body.clone();
            b[i / 8] ^= 1 << (i % 8);
            let _ = decode(&b, nv, nf, 12);
        }
        assert!(decode(&body, nv + 1, nf, 12).is_err());
        assert!(decode(&[], 1 << 20, 1 << 21, 12).is_err(), "zeros cannot fill a huge mesh");
    }
}
