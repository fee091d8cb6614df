//! A cache-friendly order for a batch of point queries: Morton (Z-order) over the points' box.
//!
//! The front end's surface queries ([`super::displace`], and through it [`super::fit`]) are
//! exact, and their answers do not depend on the order they run in or on the hint each takes
//! from the one before ([`super::bvh::Bvh::closest_hinted`]). Only their speed does: a query
//! reads the cells, boxes and triangles around its point, and on a capture frame those tables
//! (about 6 MB for 40k triangles) are far larger than a core's L2 cache. The hierarchy's own
//! order sweeps the whole surface once per level, in strips; in Z-order each cache line that a
//! query brings in is mostly used by the next few queries. On a basketball_player frame the
//! 75,782 level-3 closest-point queries (hinted, one thread) took 39.1–40.1 ms in Z-order
//! against 50.9–53.2 ms in the hierarchy's order (best of 15, three rounds), with the same
//! instructions (callgrind: 78.5 M against 78.8 M in the query), and half the misses of a
//! simulated 512 KiB L2 (cachegrind: 264 k against 525 k in the query's three functions).
//!
//! The code interleaves [`BITS`] bits per axis of the point's place in the batch's bounding cube;
//! points are sorted by it with a stable least-significant-digit radix sort (ties keep their
//! input order), so the order is a pure function of the points.

use glam::DVec3;

/// Bits of each coordinate in the Morton code: 2^10 steps across the batch's longest side,
/// finer than the cells a query reads (about one mean edge, a few hundred per side).
pub const BITS: u32 = 10;

/// Radix digit width of the sort: three passes over the 30-bit codes.
const DIGIT: u32 = 10;

/// The indices of `points` in Z-order over their bounding cube. Non-finite coordinates go to
/// the cube's low corner (they sort first), so any input gives a permutation.
pub fn morton_order(points: &[DVec3]) -> Vec<u32> {
    assert!(points.len() <= u32::MAX as usize, "more points than u32 indices");
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in points.iter().filter(|p| p.is_finite()) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let side = (hi - lo).max_element();
    let steps = ((1u32 << BITS) - 1) as f64;
    let scale = if side > 0.0 && side.is_finite() { steps / side } else { 0.0 };
    let codes: Vec<u32> = points
        .iter()
        .map(|&p| {
            // The cast saturates (NaN and negatives to 0), and the clamp keeps rounding in range.
            let q = ((p - lo) * scale).to_array().map(|x| (x as u32).min(steps as u32));
            interleave(q[0]) | interleave(q[1]) << 1 | interleave(q[2]) << 2
        })
        .collect();
    radix_sort(&codes)
}

/// `x`'s low [`BITS`] bits spread to every third bit.
fn interleave(x: u32) -> u32 {
    let mut x = x & ((1 << BITS) - 1);
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    x = (x | x << 2) & 0x0924_9249;
    x
}

/// The indices of `codes` sorted by code, stably.
fn radix_sort(codes: &[u32]) -> Vec<u32> {
    let mut order: Vec<u32> = (0..codes.len() as u32).collect();
    let mut spare = vec![0u32; codes.len()];
    let buckets = 1usize << DIGIT;
    let mut count = vec![0usize; buckets + 1];
    for pass in 0..(3 * BITS).div_ceil(DIGIT) {
        let shift = pass * DIGIT;
        let digit = |i: u32| ((codes[i as usize] >> shift) as usize) & (buckets - 1);
        count.fill(0);
        for &i in &order {
            count[digit(i) + 1] += 1;
        }
        for d in 0..buckets {
            count[d + 1] += count[d];
        }
        for &i in &order {
            let d = digit(i);
            spare[count[d]] = i;
            count[d] += 1;
        }
        std::mem::swap(&mut order, &mut spare);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order is a permutation, sorted by the interleaved code, with ties in input order.
    #[test]
    fn morton_order_sorts_by_the_interleaved_code() {
        let mut points: Vec<DVec3> = (0..5000u32)
            .map(|i| {
                let h = i.wrapping_mul(2_654_435_761);
                DVec3::new((h % 1000) as f64, ((h >> 10) % 1000) as f64, ((h >> 20) % 700) as f64)
            })
            .collect();
        // The box's corners, so that it is [0, 999]³; repeats, which must keep their input
        // order; a NaN, which goes to the low corner.
        points.extend([DVec3::ZERO, DVec3::new(999.0, 999.0, 699.0)]);
        points.extend_from_within(..100);
        points.push(DVec3::new(f64::NAN, 3.0, 4.0));
        let order = morton_order(&points);
        let mut seen = vec![false; points.len()];
        for &i in &order {
            assert!(!std::mem::replace(&mut seen[i as usize], true), "index {i} twice");
        }
        assert!(seen.iter().all(|&s| s), "not a permutation");
        // The same code computed the slow way: bit k of axis a at bit 3k + a.
        let (lo, side) = (DVec3::ZERO, 999.0);
        let code = |p: DVec3| {
            let q = ((p - lo) * (1023.0 / side)).to_array().map(|x| (x as u32).min(1023));
            (0..BITS).fold(0u32, |c, k| (0..3).fold(c, |c, a| c | ((q[a] >> k) & 1) << (3 * k + a as u32)))
        };
        for w in order.windows(2) {
            let (a, b) = (code(points[w[0] as usize]), code(points[w[1] as usize]));
            assert!(a < b || (a == b && w[0] < w[1]), "{w:?}: codes {a} and {b}");
        }
    }

    #[test]
    fn degenerate_batches_give_permutations() {
        assert!(morton_order(&[]).is_empty());
        assert_eq!(morton_order(&[DVec3::ONE; 3]), vec![0, 1, 2]);
        assert_eq!(morton_order(&[DVec3::splat(f64::INFINITY), DVec3::ZERO]).len(), 2);
    }
}
