//! Rate control (issue 8, item 3): `--target-bytes` and `--target-psnr` choose QP and passes per
//! frame, the choice lands where the note says, and the note travels in the container.
mod common;

use ztmesh::codec::rate::{container_bytes, encode_to_target};
use ztmesh::container::{self, RateNote, RateTarget};
use ztmesh::mesh::synth;
use ztmesh::metrics::{MetricsConfig, compare};
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame};

fn small() -> EncoderConfig {
    EncoderConfig { levels: 2, base: ztmesh::remesh::BaseTarget::Faces(120), ..Default::default() }
}

/// A coarser metric grid than eval's 1024 keeps the debug build quick; the rule is the same.
fn metric() -> MetricsConfig {
    MetricsConfig { sampling: ztmesh::metrics::Sampling::Grid(256), ..Default::default() }
}

#[test]
fn byte_target_is_kept_and_reported_exactly() {
    let m = synth::remeshed_blob(3, 1);
    let mut sizes = Vec::new();
    for target in [600u64, 1500, 4000] {
        let (enc, note) = encode_to_target(&m, &small(), RateTarget::Bytes(target), 0, &metric()).unwrap();
        let bytes = container_bytes(&enc, 0).unwrap();
        assert!(note.met, "{target}: {note:?}");
        assert!(bytes <= target, "{target}: {bytes} bytes");
        assert_eq!(note.achieved, bytes as f64, "the note says what was written");
        assert_eq!(enc.stats.len(), note.passes as usize);
        assert_eq!(enc.header.qp[0], note.qp as i32);
        // The frame decodes, to the encoder's reconstruction.
        let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
        assert_eq!(dec.mesh, enc.reconstruction());
        sizes.push((bytes, compare(&m, &dec.mesh, &metric()).expect("metrics").d1_psnr));
    }
    // More bytes buy quality until the front end's own error is all that is left (the blob at
    // these settings tops out near 57.6 dB at about 1.8 kB).
    assert!(sizes[0].1 < sizes[1].1 && sizes[1].1 <= sizes[2].1 + 0.05, "{sizes:?}");
    assert!(sizes[1].0 as f64 > 0.8 * 1500.0, "a budget below the top is mostly used: {sizes:?}");
}

#[test]
fn impossible_byte_target_sends_the_smallest_frame_and_says_so() {
    let m = synth::remeshed_blob(3, 2);
    let (enc, note) = encode_to_target(&m, &small(), RateTarget::Bytes(10), 0, &metric()).unwrap();
    assert!(!note.met);
    assert_eq!(note.passes, 0, "base mesh only");
    assert_eq!(note.achieved, container_bytes(&enc, 0).unwrap() as f64);
    assert!(encode_to_target(&m, &small(), RateTarget::Bytes(0), 0, &metric()).is_err());
    assert!(encode_to_target(&m, &small(), RateTarget::D1Psnr(f64::NAN), 0, &metric()).is_err());
}

#[test]
fn psnr_target_is_reached_with_the_metric_eval_uses() {
    let m = synth::remeshed_blob(3, 3);
    let mut last_bytes = 0;
    for target in [50.0, 56.0] {
        let (enc, note) = encode_to_target(&m, &small(), RateTarget::D1Psnr(target), 0, &metric()).unwrap();
        let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
        let d1 = compare(&m, &dec.mesh, &metric()).expect("metrics").d1_psnr;
        assert!(note.met && d1 >= target, "{target}: D1 {d1}, {note:?}");
        assert!((note.achieved - d1).abs() < 1e-9, "the note is the decoded frame's D1");
        let bytes = container_bytes(&enc, 0).unwrap();
        assert!(bytes > last_bytes, "a higher target costs more bytes");
        last_bytes = bytes;
    }
    // Out of reach at these settings: the finest frame, reported as missed.
    let (enc, note) = encode_to_target(&m, &small(), RateTarget::D1Psnr(80.0), 0, &metric()).unwrap();
    assert!(!note.met && note.achieved < 80.0, "{note:?}");
    assert!(container_bytes(&enc, 0).unwrap() >= last_bytes);
}

#[test]
fn note_round_trips_and_rejects_garbage() {
    for n in [
        RateNote { target: RateTarget::Bytes(12345), achieved: 12000.0, qp: 28, passes: 4, met: true },
        RateNote { target: RateTarget::D1Psnr(70.5), achieved: 69.9, qp: 51, passes: 0, met: false },
    ] {
        let b = n.to_bytes();
        assert_eq!(RateNote::parse(&b).unwrap(), n);
        for cut in 0..b.len() {
            assert!(RateNote::parse(&b[..cut]).is_err(), "a cut at {cut} is an error");
        }
        let mut bad = b.clone();
        bad[0] = 9;
        assert!(RateNote::parse(&bad).is_err(), "unknown kind");
        let mut bad = b.clone();
        bad[2] = 52;
        assert!(RateNote::parse(&bad).is_err(), "QP out of range");
        let mut long = b.clone();
        long.push(0);
        assert!(RateNote::parse(&long).is_err(), "trailing bytes");
    }
}

#[test]
fn cli_encode_with_target_then_info_and_truncate_keep_the_note() {
    let d = common::fresh_dir("rate");
    std::fs::create_dir_all(d.join("in")).unwrap();
    for i in 0..2u32 {
        ztmesh::mesh::save(&synth::remeshed_blob(3, i), &d.join(format!("in/f_{i:04}.ply"))).unwrap();
    }
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let run = common::ztmesh;
    let (ok, log) =
        run(&["encode", &p("in"), "-o", &p("s.ztm"), "--levels", "2", "--base-faces", "120", "--target-bytes", "1500"]);
    assert!(ok, "{log}");
    assert!(log.contains("rate control:") && log.contains("met at QP"), "{log}");
    let (_, frames, _) = container::read_all(std::fs::read(p("s.ztm")).unwrap()).unwrap();
    assert_eq!(frames.len(), 2);
    for f in &frames {
        let n = f.rate.expect("every frame has its note");
        assert_eq!(n.target, RateTarget::Bytes(1500));
        let parts = f.parts.as_ref().unwrap();
        assert_eq!(n.achieved, container::truncate::frame_bytes(f.index, parts, parts.passes.len()) as f64);
    }
    let (ok, info) = run(&["info", &p("s.ztm"), "--json"]);
    assert!(ok, "{info}");
    let v: serde_json::Value = serde_json::from_str(&info).unwrap();
    let r = &v["frames"][1]["rate_control"];
    assert_eq!(r["target"], "bytes");
    assert_eq!(r["value"], 1500.0);
    assert!(r["relative"].as_f64().unwrap() <= 0.0, "{r}");
    let (ok, text) = run(&["info", &p("s.ztm")]);
    assert!(ok && text.contains("rate control: bytes target 1500"), "{text}");
    // Truncation keeps the note (it says what the encoder chose).
    let (ok, log) = run(&["truncate", &p("s.ztm"), "-o", &p("t.ztm"), "--passes", "1"]);
    assert!(ok, "{log}");
    let (_, frames, _) = container::read_all(std::fs::read(p("t.ztm")).unwrap()).unwrap();
    assert!(frames.iter().all(|f| f.rate.is_some()));
    // Both targets at once are refused.
    let (ok, _) = run(&["encode", &p("in"), "-o", &p("x.ztm"), "--target-bytes", "1", "--target-psnr", "60"]);
    assert!(!ok);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_reports_how_close_each_frame_landed() {
    let d = common::fresh_dir("rate-eval");
    let mut files = Vec::new();
    for i in 0..2u32 {
        let f = d.join(format!("f_{i:04}.ply"));
        ztmesh::mesh::save(&synth::remeshed_blob(3, i), &f).unwrap();
        files.push(f);
    }
    let mut cfg = ztmesh::eval::EvalConfig::new(ztmesh::eval::rate_points::preset("quick", "blob").unwrap());
    cfg.rate_points.truncate(1);
    cfg.target = Some(RateTarget::Bytes(2000));
    cfg.metrics = metric();
    let report = ztmesh::eval::run(&files, &cfg, &mut |_| {}).unwrap();
    assert!(report.results.iter().all(|f| f.rate.is_some_and(|n| n.met && n.achieved <= 2000.0)));
    let s = report.rate_summary().unwrap();
    assert_eq!((s.frames, s.met), (2, 2));
    assert!(s.mean_relative <= 0.0 && s.worst_relative <= 0.0);
    let json = report.to_json(&cfg.metrics);
    assert_eq!(json["rate_control"]["frames"], 2);
    assert!(json["per_frame"][0]["rate_control"]["achieved"].as_f64().unwrap() <= 2000.0);
    let _ = std::fs::remove_dir_all(&d);
}
