//! Property tests: the entropy coders round-trip any input, lifting inverts, the frame decoder
//! survives any bytes, and the front end's surface queries are exact.

use glam::DVec3;
use proptest::prelude::*;
use ztmesh::entropy::{AdaptiveModel, BitReader, BitWriter, RangeDecoder, RangeEncoder, SymbolWriter, rlgr};
use ztmesh::remesh::Hierarchy;
use ztmesh::wavelet::lifting;
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame, encode_frame, mesh::synth};

fn round_trip_symbols<const N: usize>(syms: &[usize]) {
    let mut enc = RangeEncoder::new();
    let mut m = AdaptiveModel::<N>::new();
    for &s in syms {
        enc.put(&mut m, s % N);
    }
    let bytes = enc.finish();
    let mut dec = RangeDecoder::new(&bytes);
    let mut m = AdaptiveModel::<N>::new();
    for &s in syms {
        assert_eq!(dec.get(&mut m).unwrap(), s % N);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arith_round_trips_any_symbols(syms in prop::collection::vec(0usize..64, 0..3000)) {
        round_trip_symbols::<4>(&syms);
        round_trip_symbols::<2>(&syms);
        round_trip_symbols::<17>(&syms);
    }

    #[test]
    fn arith_round_trips_skewed_runs(runs in prop::collection::vec((0usize..4, 1usize..500), 0..40)) {
        let syms: Vec<usize> = runs.iter().flat_map(|&(s, n)| std::iter::repeat_n(s, n)).collect();
        round_trip_symbols::<4>(&syms);
    }

    #[test]
    fn rlgr_round_trips_any_values(v in prop::collection::vec(prop_oneof![
        4 => Just(0i32), 3 => -3i32..=3, 1 => -(1 << 24)..=(1 << 24)], 0..2000)) {
        let bytes = rlgr::encode_to_bytes(&v);
        let got = rlgr::decode(&mut BitReader::new(&bytes), v.len(), 1 << 24).unwrap();
        prop_assert_eq!(got, v);
    }

    #[test]
    fn raw_bits_round_trip(fields in prop::collection::vec((any::<u32>(), 0u32..=32), 0..500)) {
        let mut w = BitWriter::new();
        for &(v, n) in &fields {
            w.put(v, n);
        }
        let bytes = w.finish();
        let mut r = BitReader::new(&bytes);
        for &(v, n) in &fields {
            let mask = if n == 32 { u32::MAX } else { (1u32 << n) - 1 };
            prop_assert_eq!(r.get(n).unwrap(), v & mask);
        }
    }

    #[test]
    fn rlgr_decoder_survives_any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200), n in 0usize..500) {
        let _ = rlgr::decode(&mut BitReader::new(&bytes), n, 1 << 24);
    }

    #[test]
    fn arith_decoder_survives_any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut d = RangeDecoder::new(&bytes);
        let mut m = AdaptiveModel::<4>::new();
        for _ in 0..1000 {
            if d.get(&mut m).is_err() { break; }
        }
    }

    #[test]
    fn lifting_inverse_of_forward_is_identity(
        detail in 0u32..2, levels in 0u8..4, u in prop_oneof![Just(0.0f64), Just(0.125), 0.0f64..1.0],
        seed in any::<u64>(),
    ) {
        let base = synth::icosphere(detail);
        let h = Hierarchy::build(base.positions.len(), &base.faces, levels).unwrap();
        let mut s = seed | 1;
        let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 11) as f64 / (1u64 << 53) as f64 * 200.0 - 100.0 };
        let orig: Vec<DVec3> = (0..h.total_vertices()).map(|_| DVec3::new(rnd(), rnd(), rnd())).collect();
        let mut d = orig.clone();
        lifting::forward(&h, &mut d, u);
        lifting::inverse(&h, &mut d, u);
        for (a, b) in d.iter().zip(&orig) {
            prop_assert!((*a - *b).abs().max_element() < 1e-9, "{} vs {}", a, b);
        }
    }
}

/// One valid frame to mutate.
fn sample_frame() -> Vec<u8> {
    let cfg = EncoderConfig { levels: 2, base: ztmesh::remesh::BaseTarget::Faces(60), ..Default::default() };
    encode_frame(&synth::blob(2, 0.4), &cfg).unwrap().bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn frame_decoder_survives_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_frame(&bytes, &DecodeOptions::default());
    }

    #[test]
    fn frame_decoder_survives_corrupted_frames(flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        let mut bytes = sample_frame();
        for (i, x) in flips {
            let i = i.index(bytes.len());
            bytes[i] ^= x | 1;
        }
        // An error or a mesh, never a panic; a mesh always has the header's face count.
        if let Ok(d) = decode_frame(&bytes, &DecodeOptions::default()) {
            prop_assert_eq!(d.mesh.faces.len(), d.base.faces.len() << (2 * d.header.levels as usize));
        }
    }

    #[test]
    fn every_prefix_decodes_or_fails_cleanly(cut in any::<prop::sample::Index>()) {
        let bytes = sample_frame();
        let cut = cut.index(bytes.len() + 1);
        let _ = decode_frame(&bytes[..cut], &DecodeOptions::default());
    }
}

/// A triangle soup: small triangles scattered in a box, a few of them large (which the cell
/// grid must list as oversized or in many cells), some degenerate.
fn soup() -> impl Strategy<Value = ztmesh::Mesh> {
    let tri = (
        (-10.0f64..10.0, -10.0f64..10.0, -4.0f64..4.0),
        prop::array::uniform3((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)),
        prop_oneof![12 => Just(0.5f64), 1 => Just(12.0), 1 => Just(0.0)],
    );
    prop::collection::vec(tri, 1..150).prop_map(|tris| {
        let mut positions = Vec::new();
        let mut faces = Vec::new();
        for ((cx, cy, cz), offs, scale) in tris {
            let c = DVec3::new(cx, cy, cz);
            let n = positions.len() as u32;
            positions.extend(offs.iter().map(|&(x, y, z)| c + DVec3::new(x, y, z) * scale));
            faces.push([n, n + 1, n + 2]);
        }
        ztmesh::Mesh::new(positions, faces)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// Closest-point queries with any hint (the previous answer, a random triangle, a bad
    /// index, none) give the brute-force minimum distance, and among exact ties the first
    /// triangle in storage order, through the BVH and the cell grid alike.
    #[test]
    fn closest_point_matches_brute_force(m in soup(), queries in prop::collection::vec(
        (0usize..1000, (-1.5f64..1.5, -1.5f64..1.5, -1.5f64..1.5), 0u32..5, 0u32..2000), 1..40)) {
        use ztmesh::remesh::bvh::{Bvh, closest_on_triangle};
        let bvh = Bvh::build(&m);
        let order = bvh.triangle_order();
        let tri = |k: usize| m.faces[order[k] as usize].map(|v| m.positions[v as usize]);
        let mut prev = None;
        let mut storage = vec![0u32; order.len()];
        for (k, &f) in order.iter().enumerate() {
            storage[f as usize] = k as u32;
        }
        for (at, (dx, dy, dz), how, any) in queries {
            // Near a vertex of some triangle; with that triangle as the hint the query is local
            // and goes through the cells.
            let v = at % m.positions.len();
            let near = if how == 0 || how == 4 { 0.1 } else { 1.0 };
            let p = m.positions[v] + DVec3::new(dx, dy, dz) * near;
            let hint = match how {
                0 | 4 => Some(storage[v / 3]),
                1 => prev.or(Some(any % order.len() as u32)),
                2 => Some(any + 5000),
                _ => None,
            };
            let got = bvh.closest_hinted(p, hint).unwrap();
            let d2: Vec<f64> = (0..order.len()).map(|k| { let [a, b, c] = tri(k); (closest_on_triangle(p, a, b, c) - p).length_squared() }).collect();
            let min = d2.iter().copied().fold(f64::INFINITY, f64::min);
            prop_assert_eq!(got.dist2, min);
            prop_assert_eq!(got.triangle as usize, d2.iter().position(|&d| d == min).unwrap());
            prev = Some(got.triangle);
        }
    }

    /// Line queries with any seed give the brute-force nearest hit within reach.
    #[test]
    fn line_hits_match_brute_force(m in soup(), queries in prop::collection::vec(
        (0usize..1000, (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 0.01f64..3.0, 0u32..2000), 1..40)) {
        use ztmesh::remesh::bvh::{Bvh, line_triangle};
        let bvh = Bvh::build(&m);
        let order = bvh.triangle_order();
        for (at, (dx, dy, dz), (ux, uy, uz), reach, seed) in queries {
            let o = m.positions[at % m.positions.len()] + DVec3::new(dx, dy, dz);
            let dir = DVec3::new(ux, uy, uz);
            if dir.length() < 1e-3 {
                continue;
            }
            let want = (0..order.len())
                .filter_map(|k| {
                    let [a, b, c] = m.faces[order[k] as usize].map(|v| m.positions[v as usize]);
                    line_triangle(o, dir, a, b, c)
                })
                .map(f64::abs)
                .filter(|t| *t <= reach)
                .min_by(f64::total_cmp);
            let got = bvh.nearest_on_line_seeded(o, dir, reach, Some(seed % order.len() as u32)).map(|h| h.t.abs());
            prop_assert_eq!(got, want);
        }
    }
}
