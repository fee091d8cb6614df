//! The base-mesh coder (spec §7.3): property tests on random meshes of every kind the front end
//! can hand it (grids with holes, several components, genus > 0, shuffled vertex and face
//! order, random winding per component), the fallback, and hostile units.

use proptest::prelude::*;
use ztmesh::bitstream::base::{BaseCoding, BaseMesh, cutborder};

/// A w × h grid (optionally periodic in x and y: a cylinder or a torus) with quads removed.
fn grid(w: u32, h: u32, wrap_x: bool, wrap_y: bool, holes: &[(u32, u32)], z: &[u32]) -> (Vec<[u32; 3]>, Vec<[u32; 3]>) {
    let (vx, vy) = (if wrap_x { w } else { w + 1 }, if wrap_y { h } else { h + 1 });
    let id = |x: u32, y: u32| (y % vy) * vx + (x % vx);
    let positions = (0..vy)
        .flat_map(|y| (0..vx).map(move |x| (x, y)))
        .enumerate()
        .map(|(i, (x, y))| [x * 40 + y * 3, y * 37, z[i % z.len()]])
        .collect();
    let mut faces = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if holes.contains(&(x, y)) {
                continue;
            }
            faces.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
            faces.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
        }
    }
    (positions, faces)
}

/// Keeps referenced vertices only, renumbered.
fn compact(positions: &[[u32; 3]], faces: &[[u32; 3]]) -> BaseMesh {
    let mut map = vec![u32::MAX; positions.len()];
    let mut pos = Vec::new();
    let faces = faces
        .iter()
        .map(|f| {
            f.map(|v| {
                if map[v as usize] == u32::MAX {
                    map[v as usize] = pos.len() as u32;
                    pos.push(positions[v as usize]);
                }
                map[v as usize]
            })
        })
        .collect();
    BaseMesh { positions: pos, faces }
}

/// Faces as position triples, rotated to start at the smallest, sorted: the mesh up to
/// renumbering.
fn canonical(m: &BaseMesh) -> Vec<[[u32; 3]; 3]> {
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
}

fn arb_mesh() -> impl Strategy<Value = BaseMesh> {
    let part = (
        1u32..9,
        1u32..7,
        any::<bool>(),
        any::<bool>(),
        prop::collection::vec((0u32..9, 0u32..7), 0..6),
        prop::collection::vec(0u32..4096, 1..20),
        any::<bool>(),
    );
    (prop::collection::vec(part, 1..4), any::<u64>()).prop_map(|(parts, seed)| {
        let (mut positions, mut faces) = (Vec::new(), Vec::new());
        for (i, (w, h, wx, wy, holes, z, flip)) in parts.into_iter().enumerate() {
            // A periodic direction needs 3 columns to stay a simple surface.
            let (wx, wy) = (wx && w >= 3, wy && h >= 3);
            let (p, f) = grid(w, h, wx, wy, &holes, &z);
            let base = positions.len() as u32;
            // Components apart in x, so positions stay distinct across components.
            positions.extend(p.into_iter().map(|[x, y, z]| [(x + 400 * i as u32) % 4096, y, z]));
            faces.extend(f.into_iter().map(|t| {
                let t = t.map(|v| v + base);
                if flip { [t[0], t[2], t[1]] } else { t }
            }));
        }
        // Shuffle the face order with a little LCG.
        let mut s = seed | 1;
        for i in (1..faces.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            faces.swap(i, (s >> 33) as usize % (i + 1));
        }
        compact(&positions, &faces)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Every random mesh round-trips through the unit: the cut-border coder where it applies
    /// (it must for grids without bow-ties), otherwise the raw fallback; either way the decoded
    /// mesh is the input renumbered, and decoding it again is stable.
    #[test]
    fn units_round_trip_random_meshes(m in arb_mesh(), bitdepth in 12u8..=14) {
        let mut unit = Vec::new();
        let coding = m.clone().write(bitdepth, &mut unit);
        let (d, read_coding) = BaseMesh::read_with_coding(&unit, bitdepth).unwrap();
        prop_assert_eq!(coding, read_coding);
        prop_assert_eq!(d.positions.len(), m.positions.len());
        prop_assert_eq!(canonical(&d), canonical(&m));
        if coding == BaseCoding::CutBorder {
            // The decoded order is canonical: coding it again gives the same mesh.
            let body = cutborder::encode(&d, bitdepth).unwrap();
            let (nv, nf) = (d.positions.len(), d.faces.len());
            prop_assert_eq!(cutborder::decode(&body, nv, nf, bitdepth).unwrap(), d.clone());
            // The position order on a second thread decodes the same mesh (the mesh here is
            // below the size where `decode` starts one by itself).
            prop_assert_eq!(cutborder::decode_with(&body, nv, nf, bitdepth, true).unwrap(), d);
        }
    }

    #[test]
    fn cut_border_decoder_survives_any_bytes(
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        nv in 0usize..5000,
        nf in 0usize..10000,
    ) {
        let one = cutborder::decode_with(&bytes, nv, nf, 12, false);
        let two = cutborder::decode_with(&bytes, nv, nf, 12, true);
        // The same mesh or the same error, whichever thread finds it.
        prop_assert_eq!(one.map_err(|e| e.to_string()), two.map_err(|e| e.to_string()));
    }

    #[test]
    fn unit_reader_survives_corruption(m in arb_mesh(), flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4)) {
        let mut unit = Vec::new();
        m.write(12, &mut unit);
        for (i, x) in flips {
            let i = i.index(unit.len());
            unit[i] ^= x | 1;
        }
        let _ = BaseMesh::read(&unit, 12);
    }
}

#[test]
fn grids_without_bow_ties_take_the_cut_border_coder() {
    // Holes and periodic directions of every kind; none of these has a non-manifold vertex.
    for (w, h, wx, wy, holes) in [
        (6, 4, false, false, vec![]),
        (8, 8, false, false, vec![(3, 3), (5, 1)]),
        (7, 5, true, false, vec![(2, 2)]),
        (7, 5, true, true, vec![]),
        (9, 6, true, true, vec![(4, 3)]),
    ] {
        let (p, f) = grid(w, h, wx, wy, &holes, &[5, 900, 17]);
        let m = compact(&p, &f);
        let mut unit = Vec::new();
        assert_eq!(m.write(12, &mut unit), BaseCoding::CutBorder, "{w}x{h} wrap {wx}/{wy} holes {holes:?}");
        let raw_len = {
            let mut r = Vec::new();
            m.write_raw(12, &mut r);
            r.len()
        };
        assert!(unit.len() * 2 < raw_len, "cut-border {} vs raw {raw_len} bytes", unit.len());
    }
}

#[test]
fn decoder_is_bounded_on_a_huge_claim() {
    // A unit that claims the largest allowed mesh but holds a few bytes must fail fast.
    let mut unit = Vec::new();
    ztmesh::bitstream::put_uv(&mut unit, 1 << 22);
    ztmesh::bitstream::put_uv(&mut unit, 1 << 23);
    unit.push(1);
    unit.extend_from_slice(&[0; 16]);
    // Zeros decode as the likeliest symbols at a tiny fraction of a bit each; the faces-per-byte
    // bound refuses the claim before any of that is built.
    let err = BaseMesh::read(&unit, 12).unwrap_err().to_string();
    assert!(err.contains("faces from 16 bytes"), "{err}");
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The units' bytes are pinned: a change to the coder that is meant to keep the format (a
/// faster decoder, say) must leave them as they are, and one that changes the format must
/// change the spec (§7.3.2, §9.10) and these digests together. The meshes are integers from
/// end to end (no floating point, no libm), so the bytes are the same on every machine.
#[test]
fn cut_border_units_are_byte_for_byte_pinned() {
    // Bumpy heights from an integer hash, so that every prediction kind and residual class occurs.
    let z: Vec<u32> = (0..97u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 20) % 700).collect();
    let cases = [
        ((12, 9, false, false, vec![(3, 3), (7, 2), (8, 2)]), 12u8),
        ((10, 8, true, true, vec![(4, 4)]), 12),
        ((9, 7, true, false, vec![]), 10),
    ];
    let mut got = Vec::new();
    for ((w, h, wx, wy, holes), bits) in cases {
        let (p, f) = grid(w, h, wx, wy, &holes, &z);
        let m = compact(&p, &f);
        let mut unit = Vec::new();
        assert_eq!(m.write(bits, &mut unit), BaseCoding::CutBorder);
        got.push((unit.len(), fnv1a(&unit)));
    }
    // Set at b8dcf71, and the same at afd1280, before its decoder change.
    let pinned =
        [(170, 14_885_195_981_123_350_063), (186, 6_187_181_527_921_292_701), (143, 10_777_867_935_469_325_881)];
    assert_eq!(got, pinned, "the cut-border unit's bytes changed: a format change needs the spec and these updated");
}

/// A mesh above the size where `decode` computes the position order on a second thread: the
/// same mesh as on one thread, and a body cut short in its positions gives the same error either way
/// (the consumer stops while the producer is still running).
#[test]
fn large_meshes_decode_the_same_with_the_order_on_a_second_thread() {
    let z: Vec<u32> = (0..211u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 20) % 900).collect();
    let (p, f) = grid(140, 130, false, false, &[(20, 30), (70, 71), (71, 71)], &z);
    let m = compact(&p, &f);
    let (nv, nf) = (m.positions.len(), m.faces.len());
    assert!(nv >= 16_384, "{nv} vertices");
    let body = cutborder::encode(&m, 14).expect("cut-border");
    let one = cutborder::decode_with(&body, nv, nf, 14, false).unwrap();
    assert_eq!(cutborder::decode(&body, nv, nf, 14).unwrap(), one);
    assert_eq!(cutborder::decode_with(&body, nv, nf, 14, true).unwrap(), one);
    assert_eq!(canonical(&one), canonical(&m));
    // (The grid is wider than 12 bits.) The connectivity comes first in the body; its last
    // quarter is positions.
    for cut in [body.len() * 3 / 4, body.len() * 9 / 10] {
        let bad = &body[..cut];
        let a = cutborder::decode_with(bad, nv, nf, 14, false).map_err(|e| e.to_string());
        let b = cutborder::decode_with(bad, nv, nf, 14, true).map_err(|e| e.to_string());
        assert!(a.is_err(), "cut at {cut} of {} bytes", body.len());
        assert_eq!(a, b);
    }
}
