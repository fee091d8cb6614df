//! Full round trips on real data: every pass decoded gives the encoder's integer coefficients
//! exactly, and the decoded mesh equals the encoder's reconstruction bit for bit.

mod common;

use common::*;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame, encode_frame};

fn round_trip(rel: &str, cfg: &EncoderConfig) {
    let Some(m) = load(rel) else { return };
    let enc = encode_frame(&m, cfg).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
    assert_eq!(dec.passes, dec.total_passes, "{rel}: all passes present");
    assert_eq!(dec.coefficients, enc.coefficients, "{rel}: coefficients exact");
    assert_eq!(dec.mesh, enc.reconstruction(), "{rel}: bit-exact reconstruction");
    assert_eq!(dec.mesh.faces.len(), enc.base.faces.len() << (2 * cfg.levels as usize));
    // The coefficients are not trivially zero: the test would catch a coder that drops them.
    let nonzero: usize = enc.coefficients.comps.iter().map(|c| c.iter().filter(|&&v| v != 0).count()).sum();
    assert!(nonzero > 100, "{rel}: only {nonzero} non-zero coefficients");
    // And the lossless reconstruction is close to the input surface: under 1% of the diagonal.
    let (lo, hi) = m.bounds().unwrap();
    let (rms, _) = ztmesh::demo::vertex_to_surface_error(&dec.mesh, &m);
    assert!(rms < 0.01 * (hi - lo).length(), "{rel}: rms {rms}");
}

#[test]
fn capture_frame_basketball_player() {
    round_trip(BASKETBALL, &EncoderConfig::default());
}

#[test]
fn closed_scan_bunny() {
    round_trip(BUNNY_CLOSED, &EncoderConfig { frame: DisplacementFrame::Global, ..Default::default() });
}

#[test]
fn scan_with_boundaries_and_unreferenced_vertices() {
    round_trip(BUNNY_HOLES, &EncoderConfig { frame: DisplacementFrame::Normal, levels: 2, ..Default::default() });
}

#[test]
fn range_map_with_many_components() {
    round_trip(RANGEMAP, &EncoderConfig { update_weight: 0.0, qp: [10, 20, 20], ..Default::default() });
}

#[test]
fn capture_frame_mitch_with_nonmanifold_input() {
    round_trip(MITCH, &EncoderConfig { levels: 2, bitdepth: 11, ..Default::default() });
}

/// Both profiles code the same coefficients losslessly; `ctx` (the default) in fewer bytes, and
/// `paper` still decodes as the paper's coder.
#[test]
fn both_profiles_on_a_capture_frame() {
    use ztmesh::zerotree::Profile;
    let Some(m) = load(MITCH) else { return };
    let mut sizes = Vec::new();
    for profile in [Profile::Paper, Profile::Ctx] {
        let cfg = EncoderConfig { profile, qp: [22; 3], ..Default::default() };
        round_trip(MITCH, &cfg);
        let enc = encode_frame(&m, &cfg).unwrap();
        let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
        assert_eq!(dec.header.profile, profile);
        sizes.push((enc.bytes.len(), enc.coefficients));
    }
    assert_eq!(sizes[0].1, sizes[1].1, "the profile changes only the entropy coding");
    assert!(sizes[1].0 * 100 < sizes[0].0 * 95, "ctx {} bytes vs paper {}", sizes[1].0, sizes[0].0);
    assert_eq!(EncoderConfig::default().profile, Profile::Ctx);
}
