//! The integer position grid (V-DMC geometry quantization).
//!
//! The codec works in grid units: positions are mapped onto `[0, 2^bitdepth − 1]` with one
//! uniform scale over the bounding box's largest side, and base vertices are rounded to integer
//! grid points. Displacements and their quantization (V-DMC's `s = 2^(16 − bitdepth + …)`) are in
//! the same units, which is what makes the TM's QP scale meaningful.

use crate::error::{Result, config_error};
use crate::limits::BITDEPTH_RANGE;
use crate::mesh::Mesh;
use glam::DVec3;

/// Maps world coordinates to grid coordinates: `grid = (world − origin) · scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridTransform {
    /// The world position of grid point (0, 0, 0).
    pub origin: DVec3,
    /// Grid units per world unit.
    pub scale: f64,
    /// Bits per grid coordinate.
    pub bitdepth: u8,
}

impl GridTransform {
    /// The grid of `bitdepth` bits over the mesh's bounding box.
    pub fn fit(mesh: &Mesh, bitdepth: u8) -> Result<GridTransform> {
        if !BITDEPTH_RANGE.contains(&bitdepth) {
            return config_error(format!("bit depth {bitdepth} is outside {BITDEPTH_RANGE:?}"));
        }
        let Some((lo, hi)) = mesh.bounds() else {
            return config_error("cannot fit a grid to an empty mesh");
        };
        let side = (hi - lo).max_element();
        let max = ((1u32 << bitdepth) - 1) as f64;
        let scale = if side > 0.0 { max / side } else { 1.0 };
        // Finite coordinates can still span more than a double holds (±1e308), or so little
        // that the scale overflows; either would turn every grid position into NaN.
        if !(side.is_finite() && scale.is_finite()) {
            return Err(crate::Error::Mesh(format!(
                "the bounding box (largest side {side:e}) cannot be mapped to a {bitdepth}-bit grid"
            )));
        }
        Ok(GridTransform { origin: lo, scale, bitdepth })
    }

    /// The largest grid coordinate, 2^bitdepth − 1.
    pub fn max_coord(&self) -> u32 {
        (1u32 << self.bitdepth) - 1
    }

    /// World to grid coordinates (not rounded).
    pub fn to_grid(&self, p: DVec3) -> DVec3 {
        (p - self.origin) * self.scale
    }

    /// Grid to world coordinates.
    pub fn to_world(&self, g: DVec3) -> DVec3 {
        g / self.scale + self.origin
    }

    /// Rounds a world position to its (clamped) integer grid point.
    pub fn quantize(&self, p: DVec3) -> [u32; 3] {
        self.quantize_grid(self.to_grid(p))
    }

    /// Rounds a grid position to its integer grid point, clamped into the grid (a fitted base
    /// vertex may lie just outside the input's bounding box).
    pub fn quantize_grid(&self, g: DVec3) -> [u32; 3] {
        let m = self.max_coord() as f64;
        g.round().to_array().map(|c| c.clamp(0.0, m) as u32)
    }

    /// The mesh in grid coordinates (not rounded).
    pub fn mesh_to_grid(&self, mesh: &Mesh) -> Mesh {
        Mesh::new(mesh.positions.iter().map(|&p| self.to_grid(p)).collect(), mesh.faces.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Coordinates that are finite but span more than a double holds, or a span so small that
    /// the scale overflows, are refused by name; before, every grid position was NaN and the
    /// error came from the quantizer ("coefficient NaN … raise QP").
    #[test]
    fn boxes_that_cannot_map_to_the_grid_are_refused() {
        let tri = |a: f64, b: f64| Mesh {
            positions: vec![DVec3::new(a, 0.0, 0.0), DVec3::new(b, 0.0, 0.0), DVec3::new(0.0, b, 0.0)],
            faces: vec![[0, 1, 2]],
        };
        for m in [tri(-1e308, 1e308), tri(0.0, 1e-320)] {
            let e = GridTransform::fit(&m, 12).expect_err("refused").to_string();
            assert!(e.contains("cannot be mapped"), "{e}");
        }
        let g = GridTransform::fit(&tri(-1.0, 1.0), 12).unwrap();
        assert_eq!(g.to_grid(DVec3::new(1.0, 0.0, 0.0)).x, 4095.0);
    }
}
