//! The HEVC anchor: quantized displacements packed into a video frame the way V-DMC TM v4 packs
//! them (REFERENCE.md, "HEVC packing of displacements"), coded with `x265 --lossless`.
//!
//! Packing, per component, into a 256-pixel-wide, 10-bit luma region:
//! - each sample is `512 + q` (a value outside 10 bits cannot be packed: [`pack`] says so);
//! - vertex v goes to linear index `W·H − 1 − v` (reverse order: LoD 0 sits last);
//! - linear index i is in 16×16 block `i / 256`, blocks in raster order, and at Morton position
//!   `i % 256` inside its block;
//! - components are stacked vertically in the Y plane of a 4:2:0 picture; U and V are 512.
//!
//! Every frame of a sequence is one picture, padded to the tallest frame's height (and to at
//! least 64 rows, one CTU) with 512.
//! [`x265_bits`] codes them all-intra (`--keyint 1`, as the CTC's AI condition) and returns the
//! bitstream's size. The anchor is for measurement only; nothing in the codec depends on it.

use crate::error::{Error, Result};
use crate::quant::Coefficients;
use std::path::Path;

/// Picture width (pixels).
pub const WIDTH: usize = 256;
const BLOCK: usize = 16;

/// One packed picture: the luma plane, `WIDTH × height`, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Rows.
    pub height: usize,
    /// The luma samples, row by row.
    pub luma: Vec<u16>,
}

/// (x, y) of linear index `i` in a region `WIDTH` wide: block raster order, Morton inside.
pub fn position(i: usize) -> (usize, usize) {
    let (block, m) = (i / (BLOCK * BLOCK), i % (BLOCK * BLOCK));
    let per_row = WIDTH / BLOCK;
    let (bx, by) = (block % per_row, block / per_row);
    let (mut x, mut y) = (0, 0);
    for bit in 0..4 {
        x |= ((m >> (2 * bit)) & 1) << bit;
        y |= ((m >> (2 * bit + 1)) & 1) << bit;
    }
    (bx * BLOCK + x, by * BLOCK + y)
}

/// Rows one component of `n` values needs: whole 16-row block rows.
pub fn component_rows(n: usize) -> usize {
    n.div_ceil(WIDTH * BLOCK).max(1) * BLOCK
}

/// Packs one frame's coefficients (every component) into a picture.
pub fn pack(c: &Coefficients) -> Result<Picture> {
    let rows: Vec<usize> = c.comps.iter().map(|v| component_rows(v.len())).collect();
    let height = rows.iter().sum::<usize>().max(BLOCK);
    let mut luma = vec![512u16; WIDTH * height];
    let mut top = 0;
    for (values, &h) in c.comps.iter().zip(&rows) {
        let last = WIDTH * h - 1;
        for (v, &q) in values.iter().enumerate() {
            let s = 512 + q;
            if !(0..1024).contains(&s) {
                return Err(Error::Config(format!("HEVC anchor: coefficient {q} does not fit 10 bits around 512")));
            }
            let (x, y) = position(last - v);
            luma[(top + y) * WIDTH + x] = s as u16;
        }
        top += h;
    }
    Ok(Picture { height, luma })
}

/// Writes the pictures as one 10-bit little-endian 4:2:0 YUV file, each padded to `height`.
pub fn write_yuv(pictures: &[Picture], height: usize, path: &Path) -> Result<()> {
    let mut out = Vec::with_capacity(pictures.len() * WIDTH * height * 3);
    for p in pictures {
        for &s in &p.luma {
            out.extend_from_slice(&s.to_le_bytes());
        }
        for _ in p.luma.len()..WIDTH * height {
            out.extend_from_slice(&512u16.to_le_bytes());
        }
        for _ in 0..2 * (WIDTH / 2) * (height / 2) {
            out.extend_from_slice(&512u16.to_le_bytes());
        }
    }
    std::fs::write(path, out).map_err(|e| Error::io(path, e))
}

/// Codes `pictures` with `x265 --lossless` (all-intra) in `work` and returns the bitstream bits.
/// An error if x265 is not installed (`apt-get install x265`) or fails.
pub fn x265_bits(pictures: &[Picture], work: &Path) -> Result<u64> {
    // x265 needs at least one 64×64 CTU: short pictures are padded with 512 (a flat area costs
    // x265 almost nothing in lossless mode).
    let height = pictures.iter().map(|p| p.height).max().unwrap_or(BLOCK).max(64);
    let yuv = work.join("anchor.yuv");
    let hevc = work.join("anchor.hevc");
    write_yuv(pictures, height, &yuv)?;
    let out = std::process::Command::new("x265")
        .args(["--input", &yuv.to_string_lossy(), "--input-res", &format!("{WIDTH}x{height}")])
        .args(["--input-depth", "10", "--output-depth", "10", "--input-csp", "i420", "--fps", "30"])
        .args(["--lossless", "--keyint", "1", "--preset", "medium", "--log-level", "error", "--no-info"])
        .args(["--frames", &pictures.len().to_string(), "-o", &hevc.to_string_lossy()])
        .output()
        .map_err(|e| {
            Error::Config(format!("HEVC anchor: cannot run x265 ({e}); install it with apt-get install x265"))
        })?;
    if !out.status.success() {
        return Err(Error::Config(format!("HEVC anchor: x265 failed: {}", String::from_utf8_lossy(&out.stderr))));
    }
    let bytes = std::fs::metadata(&hevc).map_err(|e| Error::io(&hevc, e))?.len();
    Ok(bytes * 8)
}

/// The order-0 entropy of the coefficients in bits: per component, `Σ −log2 p(q)` with `p` the
/// component's own histogram (a memoryless coder's floor, its table not counted). The terms are
/// summed in the order of the values (a `BTreeMap`), so the figure is the same in every run:
/// a `HashMap`'s order changes with its random seed, and with it the float sum's rounding.
pub fn order0_bits(c: &Coefficients) -> f64 {
    let mut bits = 0.0;
    for values in &c.comps {
        let mut hist = std::collections::BTreeMap::new();
        for &q in values {
            *hist.entry(q).or_insert(0u64) += 1;
        }
        let n = values.len() as f64;
        bits += hist.values().map(|&k| -(k as f64) * (k as f64 / n).log2()).sum::<f64>();
    }
    bits
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_morton_and_block_order() {
        assert_eq!(position(0), (0, 0));
        assert_eq!(position(1), (1, 0));
        assert_eq!(position(2), (0, 1));
        assert_eq!(position(3), (1, 1));
        assert_eq!(position(4), (2, 0));
        assert_eq!(position(255), (15, 15));
        // The second block is to the right of the first; the 17th starts the next block row.
        assert_eq!(position(256), (16, 0));
        assert_eq!(position(16 * 256), (0, 16));
        // Every index of a 256 × 32 region lands on its own pixel.
        let mut seen = vec![false; WIDTH * 32];
        for i in 0..WIDTH * 32 {
            let (x, y) = position(i);
            assert!(!seen[y * WIDTH + x]);
            seen[y * WIDTH + x] = true;
        }
    }

    #[test]
    fn verify_reverse_packing_and_stacking() {
        let c = Coefficients { comps: vec![vec![7, -3, 0, 1], vec![5]] };
        let p = pack(&c).unwrap();
        assert_eq!(p.height, 32);
        // Vertex 0 of component 0 is the region's last index: block 15 of row 0, Morton 255.
        assert_eq!(p.luma[15 * WIDTH + 255], 519);
        let (x, y) = position(WIDTH * 16 - 2);
        assert_eq!(p.luma[y * WIDTH + x], 509);
        // Component 1 starts 16 rows down.
        assert_eq!(p.luma[(16 + 15) * WIDTH + 255], 517);
        assert_eq!(p.luma.iter().filter(|&&s| s != 512).count(), 4, "q = 0 packs as 512");
        assert!(pack(&Coefficients { comps: vec![vec![600]] }).is_err());
    }

    #[test]
    fn verify_order0() {
        let c = Coefficients { comps: vec![vec![0, 0, 1, 1]] };
        assert!((order0_bits(&c) - 4.0).abs() < 1e-12);
        assert_eq!(order0_bits(&Coefficients { comps: vec![vec![3; 10]] }), 0.0);
    }

    /// The same coefficients give the same bits, to the last bit of the float, however often
    /// they are measured: many distinct values with unequal counts, whose sum rounds
    /// differently in different orders.
    #[test]
    fn verify_order0_is_deterministic() {
        let values: Vec<i32> =
            (0..20_000u32).map(|i| ((i.wrapping_mul(2_654_435_761) >> 20) % 3000) as i32 - 1500).collect();
        let c = Coefficients { comps: vec![values] };
        let first = order0_bits(&c);
        for _ in 0..20 {
            assert_eq!(order0_bits(&c).to_bits(), first.to_bits());
        }
    }
}
