//! A uniform grid of cells over a mesh's triangles, for *local* queries.
//!
//! A closest-point query that already has a near answer (the previous point's triangle, as the
//! front end's coherent queries do) only has to look inside the ball that answer bounds. The BVH
//! ([`super::bvh`]) must still descend from its root to reach that ball (about 26 nodes per
//! query on a capture frame, each with unpredictable branches); the grid reaches it directly:
//! the cells that the ball's box overlaps, usually one to eight, each listing the triangles whose
//! bounding box overlaps the cell.
//!
//! Limits (a query outside them goes to the BVH, so the answer never depends on the grid):
//! - the grid has at most [`CELLS_PER_TRIANGLE`] cells per triangle, and a triangle is listed
//!   in at most [`MAX_CELLS_PER_TRIANGLE`] cells, so its memory is linear in the mesh (at most
//!   about 290 bytes per triangle, typically under 50);
//! - a triangle whose box overlaps more than [`MAX_CELLS_PER_TRIANGLE`] cells is not listed in
//!   cells but on one *oversized* list that every query scans; when that list is longer than
//!   [`MAX_OVERSIZED`], there is no grid;
//! - a query whose box overlaps more than [`MAX_CELLS_PER_QUERY`] cells is not a local query.

use glam::DVec3;

/// The grid is sized for at most this many cells per triangle.
pub const CELLS_PER_TRIANGLE: usize = 8;
/// A triangle overlapping more cells than this goes on the oversized list.
pub const MAX_CELLS_PER_TRIANGLE: usize = 64;
/// More oversized triangles than this and the mesh gets no grid.
pub const MAX_OVERSIZED: usize = 32;
/// A query box overlapping more cells than this is left to the BVH.
pub const MAX_CELLS_PER_QUERY: usize = 27;

/// An inclusive range of cells, per axis.
#[derive(Clone, Copy, Debug)]
pub struct CellRange {
    lo: [u32; 3],
    hi: [u32; 3],
}

/// Triangles (by index into the caller's list) binned into uniform cells, CSR.
pub struct CellGrid {
    origin: DVec3,
    /// 1 / cell side.
    inv_side: f64,
    side: f64,
    dims: [u32; 3],
    /// Cell `c`'s triangles are `items[start[c]..start[c + 1]]`, in increasing order.
    start: Vec<u32>,
    items: Vec<u32>,
    oversized: Vec<u32>,
}

impl CellGrid {
    /// Bins `boxes` (each triangle's `[lo, hi]`), or `None` when a grid would not help (no
    /// triangles, a degenerate extent, too many oversized triangles).
    pub fn build(boxes: &[[DVec3; 2]], mean_edge: f64) -> Option<CellGrid> {
        if boxes.is_empty() || boxes.len() > u32::MAX as usize / (2 * MAX_CELLS_PER_TRIANGLE) {
            return None;
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for b in boxes {
            lo = lo.min(b[0]);
            hi = hi.max(b[1]);
        }
        let extent = hi - lo;
        if !extent.is_finite() || extent.max_element() <= 0.0 {
            return None;
        }
        // Cells about one mean edge wide hold a handful of triangles each; a larger side keeps the
        // count of cells linear in the triangles (a surface fills few of a volume's cells).
        let budget = (CELLS_PER_TRIANGLE * boxes.len()).max(64) as f64;
        let mut side = (1.0 * mean_edge).max(extent.max_element() / 4096.0);
        let cells = |side: f64| (extent / side).floor() + DVec3::ONE;
        while cells(side).element_product() > budget {
            side *= 1.25;
        }
        let d = cells(side);
        let dims = [d.x as u32, d.y as u32, d.z as u32];
        let mut grid = CellGrid {
            origin: lo,
            inv_side: 1.0 / side,
            side,
            dims,
            start: Vec::new(),
            items: Vec::new(),
            oversized: Vec::new(),
        };
        let n_cells = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut count = vec![0u32; n_cells + 1];
        let mut placed = Vec::with_capacity(boxes.len());
        for (t, b) in boxes.iter().enumerate() {
            let r = grid.range(b[0], b[1]);
            if r.len() > MAX_CELLS_PER_TRIANGLE {
                grid.oversized.push(t as u32);
                if grid.oversized.len() > MAX_OVERSIZED {
                    return None;
                }
                placed.push(None);
                continue;
            }
            grid.for_each_cell(r, |c| count[c + 1] += 1);
            placed.push(Some(r));
        }
        for c in 0..n_cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[n_cells] as usize];
        for (t, r) in placed.iter().enumerate() {
            if let Some(r) = r {
                grid.for_each_cell(*r, |c| {
                    items[fill[c] as usize] = t as u32;
                    fill[c] += 1;
                });
            }
        }
        grid.start = count;
        grid.items = items;
        Some(grid)
    }

    fn index(&self, x: f64, axis: usize) -> u32 {
        // Monotone in x, so a box and a point inside it always share a cell. The cast
        // saturates: negatives and NaN go to 0, and above 0 it truncates, which is the floor
        // (no libm call, and no `f64::max`, whose NaN handling costs seven instructions).
        let i = (x - self.origin[axis]) * self.inv_side;
        (i as u32).min(self.dims[axis] - 1)
    }

    /// The cells that the box `[lo, hi]` overlaps, clamped to the grid.
    pub fn range(&self, lo: DVec3, hi: DVec3) -> CellRange {
        CellRange {
            lo: [self.index(lo.x, 0), self.index(lo.y, 1), self.index(lo.z, 2)],
            hi: [self.index(hi.x, 0), self.index(hi.y, 1), self.index(hi.z, 2)],
        }
    }

    /// Calls `f` with each cell of `r`, in storage order (x fastest, then y, then z).
    pub(crate) fn for_each_cell(&self, r: CellRange, mut f: impl FnMut(usize)) {
        self.for_each_cell_at(r, |c, _| f(c));
    }

    /// [`CellGrid::for_each_cell`], with each cell's box, widened by 1% of a side on every
    /// face. A point that [`CellGrid::range`] puts in a cell lies in that box, whatever the
    /// rounding (its error is some ulps of the coordinates, far below 1% of a side).
    pub(crate) fn for_each_cell_box(&self, r: CellRange, mut f: impl FnMut(usize, DVec3, DVec3)) {
        let margin = DVec3::splat(0.01 * self.side);
        self.for_each_cell_at(r, |c, [x, y, z]| {
            let lo = self.origin + DVec3::new(x as f64, y as f64, z as f64) * self.side;
            f(c, lo - margin, lo + self.side + margin);
        });
    }

    /// Calls `f` with each cell of `r` and its coordinates, in storage order.
    #[inline(always)]
    fn for_each_cell_at(&self, r: CellRange, mut f: impl FnMut(usize, [u32; 3])) {
        let (nx, ny) = (self.dims[0] as usize, self.dims[1] as usize);
        for z in r.lo[2]..=r.hi[2] {
            for y in r.lo[1]..=r.hi[1] {
                let row = (z as usize * ny + y as usize) * nx;
                for x in r.lo[0]..=r.hi[0] {
                    f(row + x as usize, [x, y, z]);
                }
            }
        }
    }

    /// The triangles listed in cell `c`.
    #[inline]
    pub fn triangles(&self, c: usize) -> &[u32] {
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// The triangles too large to list in cells, which every query must also look at.
    pub fn oversized(&self) -> &[u32] {
        &self.oversized
    }

    /// The cell containing `p` (clamped to the grid).
    pub fn cell_of(&self, p: DVec3) -> usize {
        let r = self.range(p, p);
        (r.lo[2] as usize * self.dims[1] as usize + r.lo[1] as usize) * self.dims[0] as usize + r.lo[0] as usize
    }

    /// Calls `f` with every triangle listed in the cells of `r`, other than cell `skip` if given
    /// (a triangle in several cells, several times). Oversized triangles are not included.
    #[inline]
    pub fn for_each_triangle_except(&self, r: CellRange, skip: Option<usize>, mut f: impl FnMut(u32)) {
        self.for_each_cell(r, |c| {
            if Some(c) != skip {
                for &t in self.triangles(c) {
                    f(t);
                }
            }
        });
    }
}

impl CellRange {
    /// How many cells the range covers.
    pub fn len(&self) -> usize {
        (0..3).map(|k| (self.hi[k] - self.lo[k] + 1) as usize).product()
    }

    /// Never: a range covers at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }
}
