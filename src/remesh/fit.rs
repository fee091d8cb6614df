//! Base-mesh fitting: move the base vertices so that their subdivided surface follows the input.
//!
//! Decimation leaves base vertices *on* the input, but the mid-point subdivision of a base
//! triangle is flat, so every displacement carries the input's curvature between base vertices.
//! V-DMC's encoder (REFERENCE.md, "Fitting") moves the subdivided vertices onto the input and then
//! solves least squares for the base positions through the subdivision operator. ztmesh does the
//! same, in `iterations` rounds of:
//!
//! 1. subdivide the current base `level` times (`P = S·B`, `S` the mid-point operator: every new
//!    vertex is its parent edge's midpoint, so `S` is sparse with entries that are powers of ½);
//! 2. take each subdivided vertex's target `T`, the closest point of the input surface;
//! 3. solve `min ‖S·B − T‖²` by conjugate gradients on the normal equations `SᵀS·B = SᵀT`,
//!    warm-started at the current base. `SᵀS` is positive definite because `S`'s first rows are
//!    the identity (base vertices are level-0 vertices). `SᵀT` is computed matrix-free, by
//!    sending each vertex's value back to its parents, half to each; `SᵀS` is assembled once
//!    per fit (`NormalMatrix`: base neighbours only, exact entries), since CG applies it
//!    32 times a round;
//! 4. keep the result only where no base triangle turns over: vertices of a face whose normal
//!    flips (or collapses) go back to their previous position.
//!
//! The base mesh's connectivity is never changed, and fitting happens before quantization, so the
//! decoder is unaffected: it is sent the fitted, quantized base like any other.

use super::Hierarchy;
use super::bvh::Bvh;
use super::displace::{DisplacementMethod, displacements_with};
use crate::error::Result;
use glam::DVec3;

/// Fitting settings. `Default` gives the documented defaults.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FitConfig {
    /// Rounds of target search and least squares; 0 disables fitting. Default: 2.
    pub iterations: u8,
    /// Subdivision level the fit is measured on, capped by the stream's levels. Default: 2 (the
    /// level-3 points add 4× the queries and move the solution little).
    pub level: u8,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig { iterations: 2, level: 2 }
    }
}

impl FitConfig {
    /// No fitting.
    pub const OFF: FitConfig = FitConfig { iterations: 0, level: 0 };
}

/// What fitting did: the RMS distance (grid units) from the level-`level` subdivided surface's
/// vertices to their targets at the first round (the decimated base) and at the last round (after
/// all solves but the last; measuring after the last solve would cost one more search).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FitReport {
    /// Rounds run (searches and solves).
    pub iterations: u8,
    /// RMS distance at the first round, grid units.
    pub rms_first: f64,
    /// RMS distance at the last round, grid units.
    pub rms_last: f64,
    /// Vertex moves undone because a base face would have turned over.
    pub reverted: usize,
}

/// Conjugate-gradient iterations per round: the system is well conditioned (the identity rows
/// dominate), and 32 bring the relative residual below 1e-8 on every shared sequence.
const CG_ITERATIONS: usize = 32;

/// Fits base positions `base` (grid units) with triangles `faces` to `surface` (see the module
/// docs). Returns the fitted positions and a report; `levels` is the stream's subdivision depth.
/// The target searches run on up to `workers` threads, with the same result for any number.
pub fn fit_base(
    base: &[DVec3],
    faces: &[[u32; 3]],
    levels: u8,
    surface: &Bvh,
    cfg: FitConfig,
    workers: usize,
) -> Result<(Vec<DVec3>, FitReport)> {
    let level = cfg.level.min(levels).max(1);
    let h = Hierarchy::build(base.len(), faces, level)?;
    let ata = NormalMatrix::build(&h, faces);
    let mut b = base.to_vec();
    let mut report = FitReport { iterations: cfg.iterations, ..Default::default() };
    let mut targets = vec![DVec3::ZERO; h.total_vertices()];
    for round in 0..cfg.iterations {
        let rms = surface_targets(&h, &b, surface, &mut targets, workers);
        if round == 0 {
            report.rms_first = rms;
        }
        report.rms_last = rms;
        let solved = least_squares(&h, &ata, &targets, &b);
        let (kept, held) = keep_orientation(faces, &b, solved);
        b = kept;
        report.reverted += held;
    }
    Ok((b, report))
}

/// Subdivides `base`, writes each vertex's closest surface point into `targets`, and returns the
/// RMS distance. (Targets found along the normals instead, as the displacements may be, fitted
/// no better: −25.5% against −25.4% BD-rate on basketball_player at 0.06, L = 2, for 1.3× the
/// time, so fitting always uses closest points.)
fn surface_targets(h: &Hierarchy, base: &[DVec3], surface: &Bvh, targets: &mut [DVec3], workers: usize) -> f64 {
    let p = h.subdivide_positions(base);
    let (d, _) = displacements_with(surface, &p, None, DisplacementMethod::Closest, workers);
    let mut sum = 0.0;
    for ((t, x), d) in targets.iter_mut().zip(&p).zip(&d) {
        *t = *x + *d;
        sum += d.length_squared();
    }
    (sum / p.len().max(1) as f64).sqrt()
}

/// `Sᵀ·y`: every vertex from the finest back sends half its value to each parent.
fn transpose_apply(h: &Hierarchy, y: &mut [DVec3]) {
    let n0 = h.base_vertices();
    for v in (n0..y.len()).rev() {
        let [p, q] = h.parents[v - n0];
        let half = y[v] * 0.5;
        y[p as usize] += half;
        y[q as usize] += half;
    }
}

/// `SᵀS`, assembled: the normal equations' matrix, over the base vertices.
///
/// Every subdivided vertex is a fixed combination of the (at most three) vertices of one base
/// triangle, with weights that are multiples of 2^−level, so `SᵀS = Σ_v w(v)·w(v)ᵀ` has
/// nonzeros only between base neighbours, and its entries are exact. Applying it costs one
/// pass over the base mesh's ~7 entries per row, where applying `S` and then `Sᵀ` costs two
/// passes over every subdivided vertex (16× as many at level 2): conjugate gradients apply it
/// 32 times per round.
struct NormalMatrix {
    /// Row i's entries are `cols[start[i]..start[i + 1]]` (increasing) and the same in `vals`.
    start: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

impl NormalMatrix {
    /// Assembles `SᵀS` for hierarchy `h` over base triangles `faces`.
    fn build(h: &Hierarchy, faces: &[[u32; 3]]) -> NormalMatrix {
        let n0 = h.base_vertices();
        // Pattern: each base vertex and its neighbours, sorted.
        let mut pairs: Vec<(u32, u32)> = (0..n0 as u32).map(|v| (v, v)).collect();
        for f in faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut start = vec![0u32; n0 + 1];
        for &(i, _) in &pairs {
            start[i as usize + 1] += 1;
        }
        for i in 0..n0 {
            start[i + 1] += start[i];
        }
        let cols: Vec<u32> = pairs.iter().map(|&(_, j)| j).collect();
        let mut vals = vec![0.0; cols.len()];
        // Each vertex's weights over the base, from its parents': up to three base vertices.
        let mut weights: Vec<Support> = (0..n0 as u32).map(Support::single).collect();
        for &[p, q] in &h.parents {
            let w = Support::midpoint(&weights[p as usize], &weights[q as usize]);
            weights.push(w);
        }
        for w in &weights {
            for &(i, wi) in w.terms() {
                let row = start[i as usize] as usize..start[i as usize + 1] as usize;
                for &(j, wj) in w.terms() {
                    let k = row.start + cols[row.clone()].partition_point(|&c| c < j);
                    vals[k] += wi * wj;
                }
            }
        }
        NormalMatrix { start, cols, vals }
    }

    /// `SᵀS·x`, into `out`.
    fn apply(&self, x: &[DVec3], out: &mut [DVec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            let row = self.start[i] as usize..self.start[i + 1] as usize;
            *o = self.cols[row.clone()]
                .iter()
                .zip(&self.vals[row])
                .fold(DVec3::ZERO, |s, (&j, &a)| s + x[j as usize] * a);
        }
    }
}

/// A subdivided vertex as a combination of base vertices: (vertex, weight), at most three.
#[derive(Clone, Copy)]
struct Support {
    terms: [(u32, f64); 3],
    len: usize,
}

impl Support {
    fn single(v: u32) -> Support {
        Support { terms: [(v, 1.0); 3], len: 1 }
    }

    fn terms(&self) -> &[(u32, f64)] {
        &self.terms[..self.len]
    }

    /// The midpoint of `a` and `b`. Both lie in one base triangle (every edge of a level lies
    /// in a face of the level above), so together they use at most its three vertices.
    fn midpoint(a: &Support, b: &Support) -> Support {
        let mut out = Support { terms: [(0, 0.0); 3], len: 0 };
        for &(v, w) in a.terms().iter().chain(b.terms()) {
            match out.terms[..out.len].iter_mut().find(|t| t.0 == v) {
                Some(t) => t.1 += 0.5 * w,
                None => {
                    assert!(out.len < 3, "a subdivided vertex outside one base triangle");
                    out.terms[out.len] = (v, 0.5 * w);
                    out.len += 1;
                }
            }
        }
        out
    }
}

fn dot3(a: &[DVec3], b: &[DVec3]) -> DVec3 {
    a.iter().zip(b).fold(DVec3::ZERO, |s, (x, y)| s + *x * *y)
}

/// Solves `SᵀS·B = Sᵀ·T` by conjugate gradients from `start`, the three coordinates at once
/// (each its own CG: the step sizes are per component).
fn least_squares(h: &Hierarchy, ata: &NormalMatrix, targets: &[DVec3], start: &[DVec3]) -> Vec<DVec3> {
    let n0 = start.len();
    let mut rhs = targets.to_vec();
    transpose_apply(h, &mut rhs);
    rhs.truncate(n0);
    let mut x = start.to_vec();
    let mut ap = vec![DVec3::ZERO; n0];
    ata.apply(&x, &mut ap);
    let mut r: Vec<DVec3> = rhs.iter().zip(&ap).map(|(b, a)| *b - *a).collect();
    let mut p = r.clone();
    let mut rr = dot3(&r, &r);
    let floor = dot3(&rhs, &rhs) * 1e-20;
    for _ in 0..CG_ITERATIONS {
        if rr.cmple(floor).all() {
            break;
        }
        ata.apply(&p, &mut ap);
        let pap = dot3(&p, &ap);
        // A converged component has rr ≈ 0 and pAp ≈ 0: give it a zero step, not NaN.
        let alpha = DVec3::select(pap.cmpgt(DVec3::ZERO), rr / pap, DVec3::ZERO);
        for ((xi, ri), (pi, ai)) in x.iter_mut().zip(r.iter_mut()).zip(p.iter().zip(&ap)) {
            *xi += alpha * *pi;
            *ri -= alpha * *ai;
        }
        let rr_new = dot3(&r, &r);
        let beta = DVec3::select(rr.cmpgt(DVec3::ZERO), rr_new / rr, DVec3::ZERO);
        for (pi, ri) in p.iter_mut().zip(&r) {
            *pi = *ri + beta * *pi;
        }
        rr = rr_new;
    }
    x
}

/// `new`, except that vertices of faces that would turn over or collapse stay at `old`; with the
/// count of vertices held back.
fn keep_orientation(faces: &[[u32; 3]], old: &[DVec3], new: Vec<DVec3>) -> (Vec<DVec3>, usize) {
    let normal = |p: &[DVec3], f: &[u32; 3]| {
        let [a, b, c] = f.map(|v| p[v as usize]);
        (b - a).cross(c - a)
    };
    let old_normals: Vec<DVec3> = faces.iter().map(|f| normal(old, f)).collect();
    let mut cand = new;
    let mut held = vec![false; old.len()];
    // Each round holds back at least one more vertex or stops, so this ends.
    loop {
        let mut changed = false;
        for (f, n_old) in faces.iter().zip(&old_normals) {
            let n_new = normal(&cand, f);
            let (lo, ln) = (n_old.length(), n_new.length());
            // Turned by more than ~78° (over, or on edge), or shrunk to a sliver.
            if n_new.dot(*n_old) <= 0.2 * lo * ln || ln < 0.05 * lo {
                for &v in f {
                    if !held[v as usize] && cand[v as usize] != old[v as usize] {
                        held[v as usize] = true;
                        cand[v as usize] = old[v as usize];
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    let count = held.iter().filter(|&&h| h).count();
    (cand, count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::synth::icosphere;

    /// `transpose_apply` is the adjoint of subdivision: ⟨S·x, y⟩ = ⟨x, Sᵀ·y⟩.
    #[test]
    fn verify_transpose_is_adjoint() {
        let m = icosphere(1);
        let h = Hierarchy::build(m.positions.len(), &m.faces, 2).unwrap();
        let x: Vec<DVec3> = (0..m.positions.len()).map(|i| DVec3::new(i as f64, 1.0, -(i as f64) * 0.5)).collect();
        let y: Vec<DVec3> = (0..h.total_vertices()).map(|i| DVec3::new((i % 7) as f64, (i % 3) as f64, 2.0)).collect();
        let sx = h.subdivide_positions(&x);
        let mut sty = y.clone();
        transpose_apply(&h, &mut sty);
        let lhs: f64 = sx.iter().zip(&y).map(|(a, b)| a.dot(*b)).sum();
        let rhs: f64 = x.iter().zip(&sty).map(|(a, b)| a.dot(*b)).sum();
        assert!((lhs - rhs).abs() < 1e-9 * lhs.abs(), "{lhs} vs {rhs}");
    }

    /// The assembled `SᵀS` is subdividing and then sending back (`Sᵀ·S·x`), on a closed mesh and
    /// on one with a boundary, at levels 1 to 3.
    #[test]
    fn verify_normal_matrix_is_st_s() {
        let sphere = icosphere(1);
        let mut open = icosphere(2);
        open.faces.truncate(open.faces.len() / 2);
        for m in [&sphere, &open] {
            for level in 1..=3 {
                let h = Hierarchy::build(m.positions.len(), &m.faces, level).unwrap();
                let x: Vec<DVec3> = (0..m.positions.len())
                    .map(|i| DVec3::new((i * 7 % 11) as f64 - 5.0, (i % 3) as f64, 1.0 / (1 + i) as f64))
                    .collect();
                let mut want = h.subdivide_positions(&x);
                transpose_apply(&h, &mut want);
                let mut got = vec![DVec3::ZERO; x.len()];
                NormalMatrix::build(&h, &m.faces).apply(&x, &mut got);
                for (g, w) in got.iter().zip(&want) {
                    assert!((*g - *w).length() <= 1e-12 * (1.0 + w.length()), "level {level}: {g} vs {w}");
                }
            }
        }
    }

    /// Targets that are exactly some base's subdivision are fitted back to that base.
    #[test]
    fn verify_least_squares_recovers_an_exact_base() {
        let m = icosphere(1);
        let h = Hierarchy::build(m.positions.len(), &m.faces, 2).unwrap();
        let truth: Vec<DVec3> = m.positions.iter().map(|p| *p * 1.3 + DVec3::new(0.1, -0.2, 0.3)).collect();
        let targets = h.subdivide_positions(&truth);
        let got = least_squares(&h, &NormalMatrix::build(&h, &m.faces), &targets, &m.positions);
        for (g, t) in got.iter().zip(&truth) {
            assert!((*g - *t).length() < 1e-6, "{g} vs {t}");
        }
    }

    /// Fitting a coarse sphere to a fine one brings the subdivided surface closer, and an
    /// inflated base is pulled back, not flipped.
    #[test]
    fn verify_fit_reduces_distance() {
        let fine = icosphere(4);
        let coarse = icosphere(1);
        let bvh = Bvh::build(&fine);
        let (fitted, r) = fit_base(&coarse.positions, &coarse.faces, 3, &bvh, FitConfig::default(), 1).unwrap();
        assert!(r.rms_last < 0.5 * r.rms_first, "{r:?}");
        // The flat subdivided triangles of an inscribed base sit inside the sphere; the fit
        // pushes the base vertices outwards so the surface straddles it.
        let mean_radius: f64 = fitted.iter().map(|p| p.length()).sum::<f64>() / fitted.len() as f64;
        assert!(mean_radius > 1.0, "{mean_radius}");
        assert_eq!(r.reverted, 0);
    }

    #[test]
    fn verify_no_face_turns_over() {
        let old = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        // The new position of vertex 2 flips the triangle.
        let new = vec![DVec3::ZERO, DVec3::X, DVec3::new(0.5, -1.0, 0.0)];
        assert_eq!(keep_orientation(&[[0, 1, 2]], &old, new), (old.clone(), 1));
    }
}
