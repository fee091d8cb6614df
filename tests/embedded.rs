//! Embeddedness: for every k, decoding k passes of the full stream equals decoding a stream
//! encoded with at most k passes, which is a byte prefix of the full one; and the error against
//! the lossless reconstruction does not grow with the pass count.

mod common;

use common::*;
use ztmesh::{DecodeOptions, EncoderConfig, Mesh, decode_frame, encode_frame, mesh::synth};

fn check_embedded(m: &Mesh, cfg: &EncoderConfig, name: &str) {
    let full = encode_frame(m, cfg).unwrap();
    let passes = full.pass_ends.len() - 1;
    assert!(passes >= 4, "{name}: only {passes} passes");
    for k in 0..=passes {
        let short = encode_frame(m, &EncoderConfig { max_passes: Some(k as u32), ..cfg.clone() }).unwrap();
        assert!(full.bytes.starts_with(&short.bytes), "{name}: {k}-pass stream is not a prefix");
        assert_eq!(short.bytes.len(), full.pass_ends[k], "{name}: pass_ends[{k}]");
        let a = decode_frame(&full.bytes, &DecodeOptions { max_passes: Some(k as u32), level: None }).unwrap();
        let b = decode_frame(&short.bytes, &DecodeOptions::default()).unwrap();
        assert_eq!(a.passes, k as u32);
        assert_eq!(a.mesh, b.mesh, "{name}: k = {k}");
        assert_eq!(b.mesh, short.reconstruction(), "{name}: encoder reconstruction after {k} passes");
        // A complete mesh at every k: same vertex and face counts.
        assert_eq!(b.mesh.positions.len(), full.reconstruction().positions.len());
        assert_eq!(b.mesh.faces, full.reconstruction().faces);
    }
}

/// The error to the full reconstruction never rises from one refinement pass to the next, and
/// the last pass is exact. The step from no pass to pass 1 is not checked: pass 1 carries LoD 0,
/// and with a fitted base (vertices moved off the input so the subdivided surface straddles it)
/// the finer levels predicted from LoD 0 alone can land slightly farther from the final mesh than
/// the undisplaced base does (seen: +2.5% on bunny_36k at QP 8, +0.9% on a mitch frame).
fn check_monotone(m: &Mesh, cfg: &EncoderConfig, name: &str) {
    let enc = encode_frame(m, cfg).unwrap();
    let mut prev = f64::INFINITY;
    let mut errs = Vec::new();
    for k in 0..enc.pass_ends.len() {
        let dec = decode_frame(enc.truncated(k), &DecodeOptions::default()).unwrap();
        let e = mse(&dec.mesh, &enc.reconstruction());
        errs.push(e);
        if k >= 2 {
            assert!(e <= prev, "{name}: error rose from {prev} to {e} at pass {k}: {errs:?}");
        }
        prev = e;
    }
    assert!(errs.len() >= 3, "{name}: at least two passes ({errs:?})");
    assert_eq!(prev, 0.0, "{name}: all passes are lossless");
}

#[test]
fn embedded_on_generated_surface() {
    check_embedded(&synth::blob(4, 0.3), &EncoderConfig::default(), "blob");
}

#[test]
fn embedded_on_capture_frame() {
    let Some(m) = load(BASKETBALL) else { return };
    check_embedded(&m, &EncoderConfig { levels: 2, ..Default::default() }, "basketball_player");
}

#[test]
fn error_non_increasing_on_real_data() {
    for (rel, cfg) in [
        (BASKETBALL, EncoderConfig::default()),
        (MITCH, EncoderConfig { frame: ztmesh::wavelet::DisplacementFrame::Global, ..Default::default() }),
        (BUNNY_HOLES, EncoderConfig { levels: 2, qp: [8; 3], ..Default::default() }),
    ] {
        let Some(m) = load(rel) else { return };
        check_monotone(&m, &cfg, rel);
    }
}

#[test]
fn resolution_scalability() {
    let m = synth::blob(4, 0.1);
    let enc = encode_frame(&m, &EncoderConfig::default()).unwrap();
    let full = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
    for j in 0..=3u8 {
        let d = decode_frame(&enc.bytes, &DecodeOptions { max_passes: None, level: Some(j) }).unwrap();
        let h = &full.geometry.hierarchy;
        assert_eq!(d.mesh.positions.len(), h.level_start[j as usize + 1]);
        assert_eq!(d.mesh.faces, h.faces[j as usize]);
        // Level-j vertices sit where they sit in the full mesh.
        assert_eq!(d.mesh.positions[..], full.mesh.positions[..d.mesh.positions.len()]);
    }
    assert!(decode_frame(&enc.bytes, &DecodeOptions { max_passes: None, level: Some(4) }).is_err());
}

#[test]
fn truncated_final_pass_is_ignored_and_reported() {
    let enc = encode_frame(&synth::blob(3, 0.0), &EncoderConfig::default()).unwrap();
    let cut = enc.pass_ends[2] + 3;
    let d = decode_frame(&enc.bytes[..cut], &DecodeOptions::default()).unwrap();
    assert_eq!(d.passes, 2);
    assert_eq!(d.truncated_bytes, 3);
    let two = decode_frame(enc.truncated(2), &DecodeOptions::default()).unwrap();
    assert_eq!(d.mesh, two.mesh);
}

/// Two triangles subdivided 3 times, and one component per scale of the same fixed wave: the
/// tree, the LoD-0 count and the components (LoD 0 first), for the pass-schedule tests.
fn two_triangle_components(scales: [i32; 3]) -> (ztmesh::zerotree::EdgeTree, usize, Vec<Vec<i32>>) {
    let n0 = 4;
    let h = ztmesh::remesh::Hierarchy::build(n0, &[[0, 1, 2], [1, 3, 2]], 3).unwrap();
    let tree = ztmesh::zerotree::EdgeTree::build(&h);
    let len = n0 + tree.len();
    let wave = |scale: i32, j: usize| [3, -1, 0, 2, -5, 1, 0, -2, 7, 0][(j * 13) % 10] * scale / 4;
    let comps = scales.iter().map(|&s| (0..len).map(|j| wave(s, j)).collect()).collect();
    (tree, n0, comps)
}

/// Components of very different size (a local frame's normal against its tangents): in `ctx`
/// every component's passes end at the frame's last pass (spec §8.1 `start`), so after frame
/// pass n every value of every component is within the one threshold 2^(K − n), and a small
/// component has no section before its first pass. `paper` starts every component at pass 0,
/// so its small components are exact long before the large one.
#[test]
fn ctx_components_share_each_pass_threshold() {
    use ztmesh::quant::Coefficients;
    use ztmesh::zerotree::{Profile, ZerotreeDecoder, ZerotreeEncoder};
    let (tree, n0, comps) = two_triangle_components([300, 9, 4]);
    let coeffs = Coefficients { comps: comps.clone() };
    for profile in [Profile::Ctx, Profile::Paper] {
        let mut enc = ZerotreeEncoder::new(&tree, &coeffs, n0, profile);
        let plans = enc.plans().to_vec();
        let k: Vec<u32> = plans.iter().map(|p| p.k0.expect("non-zero component") as u32).collect();
        let top = *k.iter().max().unwrap();
        assert!(k[1] + 2 <= top && k[2] + 2 <= top, "the test needs small components: {k:?}");
        let mut dec = ZerotreeDecoder::new(&tree, &plans, n0, profile);
        let mut n = 0u32;
        while let Some((unit, _)) = enc.encode_pass() {
            dec.decode_pass(&unit).unwrap();
            let rec = dec.reconstruction();
            for c in 0..3 {
                let first = if profile == Profile::Ctx { top - k[c] } else { 0 };
                assert_eq!(plans[c].start as u32, first, "{profile:?} component {c}");
                assert_eq!(unit.comps[c].dominant.is_some(), n >= first && n <= first + k[c], "pass {n}, {c}");
                let worst = rec.comps[c].iter().zip(&comps[c]).map(|(a, b)| (a - b).unsigned_abs()).max().unwrap();
                let bound = 1u32 << (top - n);
                if profile == Profile::Ctx {
                    assert!(worst < bound, "ctx pass {n} component {c}: error {worst} vs threshold {bound}");
                } else if c > 0 && n >= k[c] {
                    assert_eq!(worst, 0, "paper: a small component is exact after its own passes");
                }
            }
            n += 1;
        }
        assert_eq!(n, top + 1);
        assert_eq!(dec.reconstruction().comps, comps, "{profile:?} is lossless");
    }
}

/// A delayed component (spec §8.1 `delay`) runs its own passes `delay` frame passes late: after
/// frame pass n its values are within 2^(K + delay − n), its first section is at pass
/// K − k0 + delay, the frame has K + max delay + 1 passes, and it still ends lossless.
#[test]
fn ctx_delayed_components_run_behind_the_shared_threshold() {
    use ztmesh::quant::Coefficients;
    use ztmesh::zerotree::{Profile, ZerotreeDecoder, ZerotreeEncoder, plan_delayed};
    let (tree, n0, comps) = two_triangle_components([300, 9, 40]);
    let len = comps[0].len();
    let coeffs = Coefficients { comps: comps.clone() };
    let delays = [0u8, 3, 1];
    let plans = plan_delayed(&coeffs, n0, Profile::Ctx, &delays);
    let k: Vec<u32> = plans.iter().map(|p| p.k0.expect("non-zero component") as u32).collect();
    let top = *k.iter().max().unwrap();
    let mut enc = ZerotreeEncoder::with_plans(&tree, &coeffs, n0, Profile::Ctx, plans.clone());
    assert_eq!(enc.total_passes(), top + 3 + 1);
    let mut dec = ZerotreeDecoder::new(&tree, &plans, n0, Profile::Ctx);
    let mut n = 0u32;
    while let Some((unit, _)) = enc.encode_pass() {
        dec.decode_pass(&unit).unwrap();
        let rec = dec.reconstruction();
        for c in 0..3 {
            let d = delays[c] as u32;
            let first = top - k[c] + d;
            assert_eq!((plans[c].delay as u32, plans[c].start as u32), (d, first), "component {c}");
            assert_eq!(unit.comps[c].dominant.is_some(), n >= first && n <= first + k[c], "pass {n}, {c}");
            let worst = rec.comps[c].iter().zip(&comps[c]).map(|(a, b)| (a - b).unsigned_abs()).max().unwrap();
            let bound = 1u64 << (top + d).saturating_sub(n);
            assert!((worst as u64) < bound, "pass {n} component {c}: error {worst} vs threshold {bound}");
            if n < first {
                assert_eq!(rec.comps[c], vec![0; len], "pass {n}: component {c} has not started");
            }
        }
        n += 1;
    }
    assert_eq!(n, top + 4);
    assert_eq!(dec.reconstruction().comps, comps, "lossless with delays");
    // `paper` ignores delays.
    assert!(plan_delayed(&coeffs, n0, Profile::Paper, &delays).iter().all(|p| p.delay == 0 && p.start == 0));
}

/// The encoder delays a local frame's tangential components by `tangent_delay` passes: the
/// header carries the delays, the frame gains that many passes, the stream stays embedded, and
/// the lossless point is the same as without the delay; global frames are not delayed.
#[test]
fn tangent_delay_moves_passes_not_the_lossless_point() {
    // A capture frame: the generated surfaces are displaced along their normals, so their
    // tangential components quantize to zero and have nothing to delay.
    let Some(m) = load(BASKETBALL) else { return };
    let cfg = EncoderConfig { levels: 2, ..Default::default() };
    let plain = encode_frame(&m, &EncoderConfig { tangent_delay: 0, ..cfg.clone() }).unwrap();
    let delayed = encode_frame(&m, &EncoderConfig { tangent_delay: 2, ..cfg.clone() }).unwrap();
    let header = |f: &ztmesh::EncodedFrame| {
        let mut r = ztmesh::bitstream::ByteReader::new(&f.bytes);
        ztmesh::bitstream::FrameHeader::read(&mut r).unwrap()
    };
    let (p0, p2) = (plain.pass_ends.len() - 1, delayed.pass_ends.len() - 1);
    assert_eq!(p2, p0 + 2, "two more passes");
    assert_eq!(plain.reconstruction(), delayed.reconstruction(), "same lossless point");
    let delays: Vec<u8> = header(&delayed).plans.iter().map(|p| p.delay).collect();
    assert_eq!(delays, [0, 2, 2]);
    assert!(header(&plain).plans.iter().all(|p| p.delay == 0));
    check_embedded(&m, &EncoderConfig { tangent_delay: 3, ..cfg.clone() }, "basketball_player, delay 3");
    let global = EncoderConfig { frame: ztmesh::wavelet::DisplacementFrame::Global, ..cfg };
    assert!(header(&encode_frame(&m, &global).unwrap()).plans.iter().all(|p| p.delay == 0));
    assert!(EncoderConfig { tangent_delay: 8, ..Default::default() }.validate().is_err());
}
