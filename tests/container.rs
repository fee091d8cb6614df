//! The container: round trips, any prefix decodes, corruption is detected and contained, resync,
//! unknown chunks, the index, truncation, and the GLB carriage.

mod common;

use proptest::prelude::*;
use std::io::Cursor;
use ztmesh::bitstream::FrameParts;
use ztmesh::codec::sequence::{self, SharedBuf};
use ztmesh::container::chunk::{self, ChunkType};
use ztmesh::container::truncate::{self, Budget};
use ztmesh::container::ztm::{self, ZtmDemuxer, ZtmMuxer};
use ztmesh::container::{self, ContainerFormat, Demuxer, Muxer};
use ztmesh::{DecodeOptions, EncoderConfig, Mesh, decode_frame, encode_frame, mesh::synth};

fn small_cfg() -> EncoderConfig {
    EncoderConfig { levels: 2, base: ztmesh::remesh::BaseTarget::Faces(80), ..Default::default() }
}

/// Frames of the generated surface, encoded.
fn generated_frames(n: u32) -> Vec<FrameParts> {
    (0..n)
        .map(|i| FrameParts::split(&encode_frame(&synth::remeshed_blob(3, i), &small_cfg()).unwrap().bytes).unwrap())
        .collect()
}

fn mux(frames: &[FrameParts], format: ContainerFormat) -> Vec<u8> {
    let out = SharedBuf::default();
    let seq = sequence::sequence_info(&small_cfg(), frames.len() as u32, (30, 1));
    let mut m = format.muxer(out.clone(), &seq).unwrap();
    for (i, f) in frames.iter().enumerate() {
        m.write_frame(i as u32, f).unwrap();
    }
    m.finish().unwrap();
    drop(m);
    out.take()
}

/// (end offset, kind, frame, pass) of every chunk of an undamaged .ztm.
fn layout(bytes: &[u8]) -> Vec<(usize, ChunkType, u32, u32)> {
    let spans = ztm::chunk_layout(bytes);
    assert_eq!(spans.last().map_or(0, |s| s.end), bytes.len(), "undamaged stream parses to its end");
    spans.iter().map(|s| (s.end, s.kind, s.frame, s.pass)).collect()
}

#[test]
fn ztm_and_glb_round_trip() {
    let frames = generated_frames(4);
    for format in [ContainerFormat::Ztm, ContainerFormat::Glb] {
        let (seq, got, issues) = container::read_all(mux(&frames, format)).unwrap();
        assert!(issues.is_empty(), "{issues:?}");
        assert_eq!(seq.unwrap().frame_count, 4);
        assert_eq!(got.len(), 4);
        for (i, f) in got.iter().enumerate() {
            assert_eq!(f.index, i as u32);
            assert!(f.issues.is_empty(), "{:?}", f.issues);
            assert_eq!(f.parts.as_ref().unwrap(), &frames[i], "{format:?} frame {i}");
        }
    }
}

/// What a prefix of `cut` bytes must yield, per frame: None (absent), Some(None) (header only:
/// undecodable), Some(Some(k)) (decodes with k passes).
fn expected_for_cut(lay: &[(usize, ChunkType, u32, u32)], cut: usize, nframes: u32) -> Vec<Option<Option<usize>>> {
    (0..nframes)
        .map(|f| {
            let done = |k: ChunkType| lay.iter().any(|&(end, kind, fr, _)| kind == k && fr == f && end <= cut);
            if !done(ChunkType::FrameHeader) {
                return None;
            }
            if !done(ChunkType::BaseMesh) {
                return Some(None);
            }
            Some(Some(
                lay.iter().filter(|&&(end, kind, fr, _)| kind == ChunkType::Pass && fr == f && end <= cut).count(),
            ))
        })
        .collect()
}

fn check_prefix(bytes: &[u8], frames: &[FrameParts], lay: &[(usize, ChunkType, u32, u32)], cut: usize) {
    let want = expected_for_cut(lay, cut, frames.len() as u32);
    let mut d = ZtmDemuxer::new(Cursor::new(bytes[..cut].to_vec()));
    let mut got = Vec::new();
    if cut < chunk::SIGNATURE.len() {
        assert!(d.next_frame().is_err(), "a cut inside the signature is not a stream");
        return;
    }
    while let Some(f) = d.next_frame().unwrap() {
        got.push(f);
    }
    let present: Vec<_> = want.iter().enumerate().filter(|(_, w)| w.is_some()).collect();
    assert_eq!(got.len(), present.len(), "cut {cut}: frames");
    for (f, (i, w)) in got.iter().zip(present) {
        assert_eq!(f.index, i as u32);
        match w.expect("present") {
            None => assert!(f.parts.is_none(), "cut {cut}: frame {i} has no base mesh yet"),
            Some(k) => {
                let parts = f.parts.as_ref().unwrap_or_else(|| panic!("cut {cut}: frame {i} lost"));
                assert_eq!(parts.passes.len(), k, "cut {cut}: frame {i} passes");
                let dec = decode_frame(&parts.join(k), &DecodeOptions::default()).unwrap();
                let reference = decode_frame(&frames[i].join(k), &DecodeOptions::default()).unwrap();
                assert_eq!(dec.mesh, reference.mesh, "cut {cut}: frame {i}");
            }
        }
    }
}

#[test]
fn every_prefix_decodes_each_frame_to_its_whole_passes() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    // Every chunk boundary, one byte either side of it, and a stride through the rest.
    let mut cuts: Vec<usize> = lay.iter().flat_map(|&(e, ..)| [e.saturating_sub(1), e, e + 1]).collect();
    cuts.extend((0..bytes.len()).step_by(97));
    cuts.retain(|&c| c <= bytes.len());
    for cut in cuts {
        check_prefix(&bytes, &frames, &lay, cut);
    }
}

#[test]
fn corrupted_pass_is_reported_its_frame_keeps_earlier_passes_and_decoding_resumes() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    // Frame 1, pass 2: flip one bit in the middle of its payload.
    let i = lay.iter().position(|&(_, k, f, p)| k == ChunkType::Pass && f == 1 && p == 2).unwrap();
    let (start, end) = (lay[i - 1].0, lay[i].0);
    let mut bad = bytes.clone();
    bad[(start + end) / 2] ^= 0x10;
    let v = sequence::verify(bad.clone()).unwrap();
    assert!(!v.is_clean());
    let f1 = &v.frames[1];
    assert!(f1.issues.iter().any(|s| s.contains("CRC mismatch")), "{:?}", f1.issues);
    // One issue for the damaged chunk, with what was skipped to the next one: not one per
    // false sync marker inside it.
    let container: Vec<_> = f1.issues.iter().filter(|s| s.starts_with("container:")).collect();
    let skipped = format!("; {} bytes skipped to the next chunk", end - start);
    assert!(container.len() == 1 && container[0].ends_with(&skipped), "{:?}", f1.issues);
    assert_eq!(f1.passes, 2, "frame 1 decodes from the passes before the damaged one");
    assert!(f1.decodes);
    assert_eq!(v.frames[2].passes as usize, frames[2].passes.len(), "frame 2 is untouched");
    assert!(v.frames[2].issues.is_empty());
    assert_eq!(v.frames[0].passes as usize, frames[0].passes.len());
}

/// A stream cut inside a chunk reports that once, as the cut, and not the rest of the chunk's
/// bytes as damage as well (it used to add "no sync marker; N bytes skipped" for them).
#[test]
fn a_stream_cut_inside_a_chunk_reports_the_cut_once() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    // Inside a pass chunk whose kept part holds an A5 byte after its sync (where damage would
    // resume): its last 10 bytes are missing.
    let k = (1..lay.len())
        .filter(|&k| lay[k].1 == ChunkType::Pass && lay[k].0 - lay[k - 1].0 > 20)
        .find(|&k| bytes[lay[k - 1].0 + 4..lay[k].0 - 10].contains(&chunk::SYNC[0]))
        .expect("a pass chunk with an A5 byte in it");
    let (start, end) = (lay[k - 1].0, lay[k].0);
    let cut = end - 10;
    let mut d = ZtmDemuxer::new(Cursor::new(bytes[..cut].to_vec()));
    let mut issues = Vec::new();
    while let Some(f) = d.next_frame().unwrap() {
        issues.extend(f.issues);
    }
    issues.extend(d.stream_issues().iter().cloned());
    assert_eq!(issues.len(), 1, "{issues:?}");
    assert_eq!(issues[0], format!("stream ends inside a chunk: {} bytes of an incomplete chunk ignored", cut - start));
}

/// A demuxer with a frame limit keeps each frame's passes while they fit and drops the rest, as
/// a lost pass is dropped, reporting it; the frame decodes with the passes it kept.
#[test]
fn a_frame_limit_drops_the_passes_past_it() {
    let frames = generated_frames(2);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let f = &frames[1];
    // Room for the header, the base mesh and the first two passes.
    let limit = f.header.len() + f.base.len() + f.passes[0].len() + f.passes[1].len();
    assert!(f.passes.len() > 3);
    let mut d = ZtmDemuxer::new(Cursor::new(bytes.clone())).with_frame_limit(limit);
    let mut got = Vec::new();
    while let Some(fr) = d.next_frame().unwrap() {
        got.push(fr);
    }
    let g = &got[1];
    assert_eq!(g.parts.as_ref().unwrap().passes.len(), 2, "{:?}", g.issues);
    assert!(g.issues.iter().any(|i| i.contains("pass 2 would take the frame past")), "{:?}", g.issues);
    let dec = sequence::decode_demuxed(g, &DecodeOptions::default()).unwrap().unwrap();
    assert_eq!(dec.passes, 2);
    // Without a limit nothing is dropped.
    let (_, all, _) = container::read_all(bytes).unwrap();
    assert_eq!(all[1].parts.as_ref().unwrap().passes.len(), f.passes.len());
}

#[test]
fn damaged_header_loses_only_its_frame() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    let i = lay.iter().position(|&(_, k, f, _)| k == ChunkType::FrameHeader && f == 1).unwrap();
    let mut bad = bytes.clone();
    bad[lay[i - 1].0 + 8] ^= 0xFF;
    let v = sequence::verify(bad).unwrap();
    let idx: Vec<u32> = v.frames.iter().map(|f| f.index).collect();
    assert_eq!(idx, [0, 1, 2], "the lost frame is still reported");
    assert!(!v.frames[1].decodes && !v.frames[1].issues.is_empty());
    assert!(v.frames[0].decodes && v.frames[2].decodes && v.frames[2].issues.is_empty());
}

#[test]
fn garbage_between_chunks_is_skipped_by_resync() {
    let frames = generated_frames(2);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    let split = lay.iter().find(|&&(_, k, f, _)| k == ChunkType::FrameEnd && f == 0).unwrap().0;
    // Garbage that even contains a fake sync marker.
    let mut bad = bytes[..split].to_vec();
    bad.extend_from_slice(b"\x00\x01noise\xA5ZTC\x04\x01\x00\x05hello\x00\x00\x00\x00more noise");
    bad.extend_from_slice(&bytes[split..]);
    let (_, got, issues) = container::read_all(bad).unwrap();
    assert_eq!(got.len(), 2);
    assert!(got.iter().all(|f| f.parts.is_some()));
    assert_eq!(got[1].parts.as_ref().unwrap(), &frames[1]);
    assert!(!issues.is_empty(), "the garbage is reported");
}

#[test]
fn unknown_chunks_are_skipped() {
    let frames = generated_frames(2);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    let split = lay.iter().find(|&&(_, k, f, _)| k == ChunkType::Pass && f == 0).unwrap().0;
    let mut grown = bytes[..split].to_vec();
    chunk::write(&mut grown, ChunkType::Unknown(0x9A), 0, 0, b"future ancillary data");
    chunk::write(&mut grown, ChunkType::Unknown(0x33), 0, 0, b"future critical data");
    grown.extend_from_slice(&bytes[split..]);
    let (_, got, _) = container::read_all(grown).unwrap();
    assert_eq!(got[0].parts.as_ref().unwrap(), &frames[0]);
    assert_eq!(got[1].parts.as_ref().unwrap(), &frames[1]);
    assert_eq!(got[0].issues.len(), 1, "only the unknown critical chunk is reported: {:?}", got[0].issues);
}

#[test]
fn index_seeks_to_any_frame() {
    let frames = generated_frames(4);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let mut cur = Cursor::new(bytes.clone());
    let index = ztm::read_index(&mut cur).unwrap().expect("finished files carry an index");
    assert_eq!(index.len(), 4);
    for e in index.iter().rev() {
        let mut d = ZtmDemuxer::resume(Cursor::new(bytes[e.offset as usize..].to_vec()));
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(f.index, e.frame);
        assert_eq!(f.parts.unwrap(), frames[e.frame as usize]);
    }
    // A live stream (no index) reads front to back all the same.
    let out = SharedBuf::default();
    let mut m = ZtmMuxer::new(out.clone(), &Default::default(), false).unwrap();
    m.write_frame(0, &frames[0]).unwrap();
    m.finish().unwrap();
    let live = out.take();
    assert!(ztm::read_index(&mut Cursor::new(live.clone())).unwrap().is_none());
    assert_eq!(container::read_all(live).unwrap().1.len(), 1);
}

#[test]
fn truncate_keeps_whole_passes_within_budget() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    for k in 0..5 {
        let (out, _) = sequence::truncate_container(bytes.clone(), Budget::Passes(k), ContainerFormat::Ztm).unwrap();
        let (_, got, _) = container::read_all(out).unwrap();
        for (f, orig) in got.iter().zip(&frames) {
            let p = f.parts.as_ref().unwrap();
            assert_eq!(p, &truncate::cut(orig, k as usize), "the kept units are byte-identical");
            assert_eq!(f.declared_passes, Some(p.passes.len() as u32));
        }
    }
    for budget in [0u64, 4000, 6000, 9000, 1 << 20] {
        let (out, report) =
            sequence::truncate_container(bytes.clone(), Budget::BytesPerFrame(budget), ContainerFormat::Ztm).unwrap();
        for &(index, kept, sections, had, b) in &report.frames {
            let orig = &frames[index as usize];
            assert!(b <= budget || (kept == 0 && sections == 0), "frame {index}: {b} > {budget}");
            if kept < had {
                assert!(truncate::frame_bytes(index, orig, kept + 1) > budget, "one more pass would have fit");
            }
        }
        let v = sequence::verify(out).unwrap();
        assert!(v.is_clean(), "{budget}: {:?}", v.frames.iter().map(|f| &f.issues).collect::<Vec<_>>());
    }
}

/// A frame whose header is lost cannot be carried over: `truncate` leaves it out and says so,
/// and where that leaves no frame at all it is an error naming why, not an empty stream
/// (which it used to write, as if it had succeeded).
#[test]
fn truncate_reports_lost_frames_and_refuses_a_stream_with_none_left() {
    let frames = generated_frames(3);
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    let damage_header = |bad: &mut Vec<u8>, frame: u32| {
        let i = lay.iter().position(|&(_, k, f, _)| k == ChunkType::FrameHeader && f == frame).unwrap();
        bad[lay[i - 1].0 + 8] ^= 0xFF;
    };
    let mut one = bytes.clone();
    damage_header(&mut one, 1);
    let (out, report) = sequence::truncate_container(one, Budget::Passes(2), ContainerFormat::Ztm).unwrap();
    let kept: Vec<u32> = report.frames.iter().map(|f| f.0).collect();
    assert_eq!(kept, [0, 2]);
    assert!(!report.lost.is_empty(), "the lost frame is reported");
    assert!(sequence::verify(out).unwrap().is_clean());

    let mut all = bytes.clone();
    for f in 0..3 {
        damage_header(&mut all, f);
    }
    let err = sequence::truncate_container(all, Budget::Passes(2), ContainerFormat::Ztm).unwrap_err();
    assert!(matches!(err, ztmesh::Error::Decode(_)), "{err}");
    assert!(err.to_string().contains("no frame of the stream can be carried over"), "{err}");
}

/// `glb::is_ztmesh` tells the carriage from a plain glTF mesh, which shares its container: the
/// carriage, and no prefix of it short of the whole JSON chunk, nor a mesh written as GLB.
#[test]
fn is_ztmesh_tells_the_glb_carriage_from_a_plain_mesh() {
    use ztmesh::container::glb::is_ztmesh;
    let bytes = mux(&generated_frames(2), ContainerFormat::Glb);
    assert!(is_ztmesh(&bytes));
    let plain = ztmesh::mesh::to_bytes(&synth::blob(2, 0.0), ztmesh::mesh::MeshFormat::Glb);
    assert!(!is_ztmesh(&plain), "a plain glTF mesh");
    assert!(!is_ztmesh(&bytes[..40]), "a cut inside the JSON chunk");
    assert!(!is_ztmesh(b"glTF garbage"));
    assert!(!is_ztmesh(&[]));
}

#[test]
fn glb_carriage_shows_base_mesh_to_a_plain_gltf_reader() {
    let frames = generated_frames(2);
    let bytes = mux(&frames, ContainerFormat::Glb);
    let plain: Mesh = ztmesh::mesh::parse(&bytes, ztmesh::mesh::MeshFormat::Glb).unwrap();
    let header = frames[0].parse_header().unwrap();
    let base = ztmesh::bitstream::BaseMesh::read(&frames[0].base, header.bitdepth).unwrap();
    assert_eq!(plain.faces, base.faces, "the default scene is frame 0's base mesh");
    assert_eq!(plain.positions.len(), base.positions.len());
    let full = decode_frame(&frames[0].join(usize::MAX), &DecodeOptions::default()).unwrap();
    let (lo, hi) = full.mesh.bounds().unwrap();
    for p in &plain.positions {
        assert!(p.cmpge(lo - 0.05).all() && p.cmple(hi + 0.05).all(), "base positions are in output units");
    }
}

#[test]
fn real_sequences_survive_prefixes() {
    let Some(root) = common::shared_data() else { return };
    let mut files: Vec<_> = std::fs::read_dir(root.join("dynamic/mitch"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply"))
        .collect();
    files.sort();
    let cfg = EncoderConfig { levels: 2, ..Default::default() };
    let frames: Vec<FrameParts> = files[..4]
        .iter()
        .map(|p| FrameParts::split(&encode_frame(&ztmesh::mesh::load(p).unwrap(), &cfg).unwrap().bytes).unwrap())
        .collect();
    let bytes = mux(&frames, ContainerFormat::Ztm);
    let lay = layout(&bytes);
    for cut in (0..=bytes.len()).step_by(bytes.len() / 150) {
        check_prefix(&bytes, &frames, &lay, cut);
    }
}

fn sample_stream() -> (Vec<u8>, Vec<FrameParts>) {
    thread_local!(static S: (Vec<u8>, Vec<FrameParts>) = {
        let frames = generated_frames(2);
        (mux(&frames, ContainerFormat::Ztm), frames)
    });
    S.with(|s| s.clone())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// A single-bit flip anywhere is detected (reported) or leaves every frame decodable.
    #[test]
    fn any_single_bit_flip_is_detected_or_harmless(pos in any::<prop::sample::Index>(), bit in 0u8..8) {
        let (mut bytes, frames) = sample_stream();
        let i = pos.index(bytes.len());
        bytes[i] ^= 1 << bit;
        match sequence::verify(bytes) {
            Err(_) => prop_assert!(i < chunk::SIGNATURE.len(), "only a damaged signature rejects the stream"),
            Ok(v) => {
                let detected = !v.is_clean();
                if !detected {
                    // Undetected: every frame must come out whole.
                    for (f, orig) in v.frames.iter().zip(&frames) {
                        prop_assert!(f.decodes);
                        prop_assert_eq!(f.passes as usize, orig.passes.len());
                    }
                }
                for f in &v.frames {
                    // Whatever happened, frames that decode have all their vertices and faces.
                    if f.decodes { prop_assert!(f.passes <= f.total_passes.unwrap_or(0)); }
                }
            }
        }
    }

    /// Any byte prefix decodes every frame it holds to the passes that arrived whole.
    #[test]
    fn any_prefix_decodes_as_specified(cut in any::<prop::sample::Index>()) {
        let (bytes, frames) = sample_stream();
        let lay = layout(&bytes);
        check_prefix(&bytes, &frames, &lay, cut.index(bytes.len() + 1));
    }

    /// Whatever frames a muxer takes, its demuxer gives back as they were, in both containers:
    /// any number of passes a frame may have (0 to 32), with any bytes in them (the container
    /// does not read a pass unit), and any frame indices in increasing order. (The GLB reader
    /// refused the frames of more than 25 passes that its writer wrote.)
    #[test]
    fn what_a_muxer_writes_its_demuxer_reads_back(
        frames in prop::collection::vec(
            (0u32..3, prop::collection::vec(prop::collection::vec(any::<u8>(), 0..40), 0..=32)),
            1..4,
        ),
    ) {
        let (_, real) = sample_stream();
        let mut index = 0u32;
        let parts: Vec<(u32, FrameParts)> = frames
            .into_iter()
            .map(|(gap, passes)| {
                index += gap;
                let f = FrameParts { passes, ..real[index as usize % real.len()].clone() };
                let out = (index, f);
                index += 1;
                out
            })
            .collect();
        for format in [ContainerFormat::Ztm, ContainerFormat::Glb] {
            let out = SharedBuf::default();
            let seq = sequence::sequence_info(&small_cfg(), parts.len() as u32, (30, 1));
            let mut m = format.muxer(out.clone(), &seq).unwrap();
            for (i, f) in &parts {
                m.write_frame(*i, f).unwrap();
            }
            m.finish().unwrap();
            drop(m);
            let (_, got, issues) = container::read_all(out.take()).unwrap();
            prop_assert!(issues.is_empty(), "{:?}: {:?}", format, issues);
            prop_assert_eq!(got.len(), parts.len());
            for (g, (i, f)) in got.iter().zip(&parts) {
                prop_assert!(g.issues.is_empty(), "{:?}: {:?}", format, g.issues);
                prop_assert_eq!(g.index, *i);
                prop_assert_eq!(g.parts.as_ref(), Some(f), "{:?}", format);
            }
        }
    }

    #[test]
    fn demuxer_survives_arbitrary_bytes(tail in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut bytes = chunk::SIGNATURE.to_vec();
        bytes.extend_from_slice(&tail);
        let mut d = ZtmDemuxer::new(Cursor::new(bytes));
        while let Ok(Some(_)) = d.next_frame() {}
        let _ = container::demuxer(tail.clone()).map(|mut d| while let Ok(Some(_)) = d.next_frame() {});
    }
}

#[test]
fn parallel_encode_files_keeps_frame_order() {
    let d = std::env::temp_dir().join(format!("ztmesh-order-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    // Frames of very different sizes, so workers finish out of order.
    let meshes: Vec<Mesh> = (0..6u32).map(|i| synth::remeshed_blob(if i % 2 == 0 { 4 } else { 2 }, i)).collect();
    let files: Vec<std::path::PathBuf> = meshes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let p = d.join(format!("f_{i}.ply"));
            ztmesh::mesh::save(m, &p).unwrap();
            p
        })
        .collect();
    let out = SharedBuf::default();
    let mut mux = ContainerFormat::Ztm.muxer(out.clone(), &Default::default()).unwrap();
    let mut seen = Vec::new();
    sequence::encode_files(&files, &small_cfg(), mux.as_mut(), |i, _, _| seen.push(i)).unwrap();
    drop(mux);
    assert_eq!(seen, (0..6).collect::<Vec<_>>(), "progress in frame order");
    let (_, got, _) = container::read_all(out.take()).unwrap();
    for (i, f) in got.iter().enumerate() {
        let m = ztmesh::mesh::load(&files[i]).unwrap();
        let want = FrameParts::split(&encode_frame(&m, &small_cfg()).unwrap().bytes).unwrap();
        assert_eq!(f.index, i as u32);
        assert_eq!(f.parts.as_ref().unwrap(), &want, "frame {i} is the frame of file {i}");
    }
}

/// A GLB's JSON document and where its BIN chunk's data begins.
fn glb_json(bytes: &[u8]) -> (serde_json::Value, usize) {
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    (serde_json::from_slice(&bytes[20..20 + len]).unwrap(), 28 + len)
}

/// Where view `kind` ("header", "base", or pass n as "passes/n") of frame node `node` lies in
/// the GLB's bytes.
fn glb_view_at(bytes: &[u8], node: usize, kind: &str) -> usize {
    let (doc, bin) = glb_json(bytes);
    let view = doc.pointer(&format!("/nodes/{node}/extensions/ZTMESH_zerotree/{kind}")).unwrap().as_u64().unwrap();
    bin + doc["bufferViews"][view as usize]["byteOffset"].as_u64().unwrap() as usize
}

/// `verify` also checks a GLB's preview geometry (the base mesh plain viewers show, which no
/// decoder reads and no CRC covers) against the coded base mesh: a flipped bit in a frame's
/// POSITION or indices view, or a vertex count edited in its accessor, is reported for that
/// frame, which still decodes; an intact GLB has no such issue.
#[test]
fn verify_finds_damage_in_a_glb_preview() {
    let frames = generated_frames(2);
    let clean = mux(&frames, ContainerFormat::Glb);
    let v = sequence::verify(clean.clone()).unwrap();
    assert!(v.is_clean(), "{:?}", v.frames.iter().map(|f| &f.issues).collect::<Vec<_>>());
    let (doc, bin) = glb_json(&clean);
    let view_of = |accessor: &serde_json::Value| {
        let view = doc["accessors"][accessor.as_u64().unwrap() as usize]["bufferView"].as_u64().unwrap() as usize;
        bin + doc["bufferViews"][view]["byteOffset"].as_u64().unwrap() as usize
    };
    let prim = &doc["meshes"][1]["primitives"][0];
    for (what, at) in
        [("positions", view_of(&prim["attributes"]["POSITION"]) + 5), ("indices", view_of(&prim["indices"]))]
    {
        let mut bytes = clean.clone();
        bytes[at] ^= 0x01;
        let v = sequence::verify(bytes).unwrap();
        assert!(!v.is_clean(), "{what}");
        assert!(v.frames[0].issues.is_empty(), "{what}: frame 0 is intact");
        let issue = format!(
            "the preview geometry (the base mesh plain viewers show) is not the coded base mesh: its {what} differ"
        );
        assert!(v.frames[1].issues.iter().any(|i| i.contains(&issue)), "{what}: {:?}", v.frames[1].issues);
        assert!(v.frames[1].decodes, "{what}: decoders never read the preview");
    }
    let mut edited = doc.clone();
    let n = edited["accessors"][0]["count"].as_u64().unwrap();
    edited["accessors"][0]["count"] = serde_json::json!(n - 1);
    let bytes = ztmesh::mesh::gltf::glb_container(edited.to_string().into_bytes(), clean[bin..].to_vec());
    let v = sequence::verify(bytes).unwrap();
    assert!(v.frames[0].issues.iter().any(|i| i.contains("its positions differ")), "{:?}", v.frames[0].issues);
}

/// Version 2 of the GLB carriage (spec §12) checks every unit's view against its CRC-32, as
/// `.ztm` checks its chunks: a flipped bit in a pass drops that pass and the later ones (the
/// frame still decodes from the earlier), one in the header or the base mesh loses the frame,
/// and either is reported. Before, a GLB had no CRCs, and such a flip either broke the decode
/// or went unseen. A GLB without the CRCs (version 1) still reads, unchecked.
#[test]
fn glb_views_are_checked_by_their_crcs() {
    let frames = generated_frames(2);
    let clean = mux(&frames, ContainerFormat::Glb);
    let (_, got, _) = container::read_all(clean.clone()).unwrap();
    assert!(got.iter().all(|f| f.checked && f.issues.is_empty()));

    let mut bytes = clean.clone();
    bytes[glb_view_at(&clean, 1, "passes/1") + 3] ^= 0x10;
    let (_, got, _) = container::read_all(bytes.clone()).unwrap();
    assert!(got[0].issues.is_empty() && got[0].parts.as_ref() == Some(&frames[0]));
    assert!(got[1].issues.iter().any(|i| i.contains("pass 1 view fails its CRC-32")), "{:?}", got[1].issues);
    let kept = got[1].parts.as_ref().unwrap();
    assert_eq!(kept.passes, frames[1].passes[..1], "the passes before the damaged one");
    let decoded = sequence::decode_demuxed(&got[1], &DecodeOptions::default()).unwrap().expect("decodes");
    assert_eq!(decoded.passes, 1);
    assert!(!sequence::verify(bytes).unwrap().is_clean());

    for kind in ["header", "base"] {
        let mut bytes = clean.clone();
        bytes[glb_view_at(&clean, 0, kind) + 1] ^= 0x01;
        let (_, got, _) = container::read_all(bytes).unwrap();
        assert!(got[0].parts.is_none(), "{kind}: the frame is lost");
        assert!(got[0].issues.iter().any(|i| i.contains("view fails its CRC-32")), "{kind}: {:?}", got[0].issues);
        assert!(got[1].issues.is_empty() && got[1].parts.as_ref() == Some(&frames[1]), "{kind}: frame 1 intact");
    }

    // Without the CRCs (a version-1 file): the same frames, marked unchecked. With a list of
    // the wrong length: the frame is refused, by name.
    let (mut doc, bin_at) = glb_json(&clean);
    let bin = clean[bin_at..].to_vec();
    for node in doc["nodes"].as_array_mut().unwrap() {
        node["extensions"]["ZTMESH_zerotree"].as_object_mut().unwrap().remove("crc32");
    }
    let old = ztmesh::mesh::gltf::glb_container(doc.to_string().into_bytes(), bin.clone());
    let (_, got, _) = container::read_all(old).unwrap();
    assert!(got.iter().all(|f| !f.checked && f.issues.is_empty()));
    assert_eq!(got.iter().map(|f| f.parts.clone().unwrap()).collect::<Vec<_>>(), frames);
    doc["nodes"][1]["extensions"]["ZTMESH_zerotree"]["crc32"] = serde_json::json!([1, 2]);
    let (_, got, _) =
        container::read_all(ztmesh::mesh::gltf::glb_container(doc.to_string().into_bytes(), bin)).unwrap();
    assert!(
        got[1].parts.is_none() && got[1].issues.iter().any(|i| i.contains("crc32 lists 2 CRCs")),
        "{:?}",
        got[1].issues
    );
}

/// The most passes a frame can have (spec §8.1: k0 = 24, and a tangential component 7 passes
/// late, frame passes 0..=31, the pass index limit of §11.2) travel in both carriages and
/// decode whole. (The GLB reader refused more than 25, the count before delays existed.)
#[test]
fn a_frame_of_32_passes_travels_in_both_carriages() {
    use ztmesh::codec::encode::{analyze, encode_analysis};
    let cfg =
        EncoderConfig { tangent_delay: 7, displacement: ztmesh::remesh::DisplacementMethod::Closest, ..small_cfg() };
    let mut a = analyze(&synth::remeshed_blob(3, 0), &cfg).unwrap();
    let n0 = a.geometry.hierarchy.base_vertices();
    // The largest coefficient the limits allow (2^25 − 1) gives k0 = 24.
    a.coefficients.comps[0][n0 + 3] = (1 << 25) - 1;
    assert!(a.coefficients.comps[1].iter().any(|&q| q != 0), "the tangent component is coded");
    a.header.plans = ztmesh::zerotree::plan_delayed(&a.coefficients, n0, cfg.profile, &cfg.pass_delays());
    let frame = encode_analysis(a, None).unwrap();
    let parts = FrameParts::split(&frame.bytes).unwrap();
    assert_eq!(parts.passes.len(), 32);
    let want = decode_frame(&frame.bytes, &DecodeOptions::default()).unwrap();
    assert_eq!(want.coefficients.comps, frame.coefficients.comps, "lossless with all 32 passes");
    for format in [ContainerFormat::Ztm, ContainerFormat::Glb] {
        let (_, got, issues) = container::read_all(mux(std::slice::from_ref(&parts), format)).unwrap();
        assert!(issues.is_empty(), "{format:?}: {issues:?}");
        assert!(got[0].issues.is_empty(), "{format:?}: {:?}", got[0].issues);
        assert_eq!(got[0].parts.as_ref(), Some(&parts), "{format:?}");
    }
}

/// A unit longer than a chunk holds (§11.2: 2^26 bytes) is refused by the muxer, naming it,
/// instead of written as a chunk every demuxer refuses; the frames before it stay readable.
#[test]
fn a_unit_longer_than_a_chunk_holds_is_refused() {
    let frames = generated_frames(1);
    let out = SharedBuf::default();
    let seq = sequence::sequence_info(&small_cfg(), 2, (30, 1));
    let mut m = ContainerFormat::Ztm.muxer(out.clone(), &seq).unwrap();
    m.write_frame(0, &frames[0]).unwrap();
    let mut big = frames[0].clone();
    big.passes.push(vec![0; chunk::MAX_PAYLOAD as usize + 1]);
    let e = m.write_frame(1, &big).unwrap_err().to_string();
    assert!(e.contains("frame 1's pass") && e.contains("more than a chunk holds"), "{e}");
    m.finish().unwrap();
    drop(m);
    let (_, got, issues) = container::read_all(out.take()).unwrap();
    assert!(issues.is_empty(), "{issues:?}");
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].parts.as_ref(), Some(&frames[0]));
}
