//! The lifting transform on the subdivision hierarchy (spec §9.8).
//!
//! Forward, finest level first: for every vertex v of level k with parent edge (p, q),
//! predict `w_v = d_v − ½(d_p + d_q)`; then update `d_p += u·w_v`, `d_q += u·w_v`. The inverse
//! runs coarse to fine and undoes the update, then the prediction. V-DMC's default is
//! `u = 0.125`; `u = 0` gives the pure prediction (interpolating) wavelet.

use crate::remesh::Hierarchy;
use glam::DVec3;

/// V-DMC's default update weight.
pub const DEFAULT_UPDATE_WEIGHT: f32 = 0.125;

/// Forward lifting, in place: vertex values become wavelet coefficients (levels ≥ 1) and
/// low-pass values (level 0).
pub fn forward(h: &Hierarchy, d: &mut [DVec3], u: f64) {
    for k in (1..=h.levels as usize).rev() {
        let range = h.level_range(k);
        let parents = &h.parents[range.start - h.base_vertices()..range.end - h.base_vertices()];
        for (v, [p, q]) in range.clone().zip(parents) {
            d[v] -= (d[*p as usize] + d[*q as usize]) * 0.5;
        }
        if u != 0.0 {
            for (v, [p, q]) in range.zip(parents) {
                let w = d[v] * u;
                d[*p as usize] += w;
                d[*q as usize] += w;
            }
        }
    }
}

/// Inverse lifting, in place; `inverse(forward(d)) == d` up to rounding.
pub fn inverse(h: &Hierarchy, d: &mut [DVec3], u: f64) {
    for k in 1..=h.levels as usize {
        let range = h.level_range(k);
        let parents = &h.parents[range.start - h.base_vertices()..range.end - h.base_vertices()];
        if u != 0.0 {
            for (v, [p, q]) in range.clone().zip(parents).rev() {
                let w = d[v] * u;
                d[*p as usize] -= w;
                d[*q as usize] -= w;
            }
        }
        for (v, [p, q]) in range.zip(parents) {
            d[v] += (d[*p as usize] + d[*q as usize]) * 0.5;
        }
    }
}
