//! Quantization of lifted displacements, as V-DMC TM v4 (spec §9.6).
//!
//! Level 0 uses the scale `s = 2^(16 − bitdepth + (4 − QP)/6)`; each finer level halves it (the
//! step doubles). `q = sign(c)·floor(|c|·s + 1/3)` and `c' = q / s`. The fractional power of two
//! comes from a table of exact constants, not `powf`, so every platform gets the same scale.

use crate::error::{Result, config_error, limit_error};
use crate::limits::{MAX_COEFF_MAGNITUDE, QP_RANGE};
use crate::remesh::Hierarchy;
use glam::DVec3;

/// 2^(k/6) for k = 0..5.
const SIXTH_ROOTS: [f64; 6] = [
    1.0,
    1.122_462_048_309_373,
    1.259_921_049_894_873_2,
    std::f64::consts::SQRT_2,
    1.587_401_051_968_199_5,
    1.781_797_436_280_678_6,
];

/// The quantizer scale of a subdivision level: `2^(16 − bitdepth + (4 − qp)/6 − level)`.
///
/// ```
/// // QP 28 at 12 bits is a unit step at LoD 0; each finer level doubles the step.
/// assert_eq!(ztmesh::quant::level_scale(12, 28, 0), 1.0);
/// assert_eq!(ztmesh::quant::level_scale(12, 28, 2), 0.25);
/// ```
pub fn level_scale(bitdepth: u8, qp: i32, level: usize) -> f64 {
    let e6 = 6 * (16 - bitdepth as i64) + (4 - qp as i64) - 6 * level as i64;
    let (whole, frac) = (e6.div_euclid(6), e6.rem_euclid(6));
    SIXTH_ROOTS[frac as usize] * 2f64.powi(whole as i32)
}

/// Checks a QP against [`QP_RANGE`].
pub fn check_qp(qp: i32) -> Result<()> {
    if QP_RANGE.contains(&qp) { Ok(()) } else { config_error(format!("QP {qp} is outside {QP_RANGE:?}")) }
}

/// Quantized coefficients: `comps[c][v]` for component c and vertex v (all levels, LoD 0 first).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Coefficients {
    /// `comps[c][v]`: component c's coefficient of vertex v.
    pub comps: Vec<Vec<i32>>,
}

/// Quantizes the first `ncomp` components of lifted displacements.
pub fn quantize(h: &Hierarchy, d: &[DVec3], ncomp: usize, bitdepth: u8, qp: &[i32]) -> Result<Coefficients> {
    let mut comps = vec![Vec::with_capacity(d.len()); ncomp];
    for k in 0..=h.levels as usize {
        let range = if k == 0 { 0..h.base_vertices() } else { h.level_range(k) };
        for (c, out) in comps.iter_mut().enumerate() {
            let s = level_scale(bitdepth, qp[c], k);
            for v in range.clone() {
                let x = d[v][c];
                let m = (x.abs() * s + 1.0 / 3.0).floor();
                if m.is_nan() || m > MAX_COEFF_MAGNITUDE as f64 {
                    return limit_error(format!(
                        "quantize: coefficient {x} at vertex {v} exceeds magnitude {MAX_COEFF_MAGNITUDE} (raise QP)"
                    ));
                }
                out.push(if x < 0.0 { -(m as i32) } else { m as i32 });
            }
        }
    }
    Ok(Coefficients { comps })
}

/// Dequantizes into displacement vectors (components beyond `comps.len()` are zero).
pub fn dequantize(h: &Hierarchy, coeffs: &Coefficients, bitdepth: u8, qp: &[i32]) -> Vec<DVec3> {
    let mut d = vec![DVec3::ZERO; h.total_vertices()];
    for k in 0..=h.levels as usize {
        let range = if k == 0 { 0..h.base_vertices() } else { h.level_range(k) };
        for (c, vals) in coeffs.comps.iter().enumerate() {
            let s = level_scale(bitdepth, qp[c], k);
            for v in range.clone() {
                d[v][c] = vals[v] as f64 / s;
            }
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_scale_matches_formula() {
        for qp in 0..=51 {
            for level in 0..4 {
                let want = 2f64.powf(16.0 - 12.0 + (4.0 - qp as f64) / 6.0 - level as f64);
                let got = level_scale(12, qp, level);
                assert!((got / want - 1.0).abs() < 1e-14, "qp {qp} level {level}: {got} vs {want}");
            }
        }
        assert_eq!(level_scale(12, 28, 0), 1.0);
        assert_eq!(level_scale(12, 4, 1), 8.0);
    }

    #[test]
    fn verify_dead_zone_rounding() {
        let h = Hierarchy::build(3, &[[0, 1, 2]], 0).unwrap();
        // s = 1 at QP 28, bit depth 12: 0.66 -> floor(0.99) = 0, 0.67 -> 1, -1.7 -> -2.
        let d = vec![DVec3::new(0.66, 0.0, 0.0), DVec3::new(0.67, 0.0, 0.0), DVec3::new(-1.7, 0.0, 0.0)];
        let q = quantize(&h, &d, 1, 12, &[28]).unwrap();
        assert_eq!(q.comps[0], vec![0, 1, -2]);
    }
}
