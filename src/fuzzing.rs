//! Fuzz harnesses, kept in the library so that the fuzz targets stay a few lines each and the
//! same checks run in the test suite on the committed corpus.
//!
//! Each harness takes arbitrary bytes and asserts what must hold for *any* input: no panic, and
//! when a parser succeeds, its output is internally consistent.

use crate::bitstream::BaseMesh;
use crate::bitstream::base::cutborder;
use crate::bitstream::reader::ByteReader;
use crate::entropy::{AdaptiveModel, BitReader, RangeDecoder, RangeEncoder, SymbolWriter, rlgr};
use crate::limits::{MAX_BASE_FACES, MAX_BASE_VERTICES};
use crate::mesh::{self, MeshFormat};
use crate::{DecodeOptions, decode_frame};

/// The frame decoder: any bytes, any pass limit and level.
pub fn decode_frame_bytes(data: &[u8]) {
    let (opts, body) = match data.split_first() {
        Some((&b, rest)) => (
            DecodeOptions {
                max_passes: (b & 0x80 != 0).then_some((b & 0x0F) as u32),
                level: (b & 0x40 != 0).then_some((b >> 4) & 3),
            },
            rest,
        ),
        None => (DecodeOptions::default(), data),
    };
    if let Ok(d) = decode_frame(body, &opts) {
        let n = d.mesh.positions.len() as u32;
        assert!(d.mesh.faces.iter().flatten().all(|&v| v < n), "decoded face index out of range");
        assert!(d.passes <= d.total_passes);
    }
}

/// The base-mesh unit parser; the first byte picks the bit depth. When its high bit is set, a
/// cut-border unit is also decoded with its position order on a second thread (which `read`
/// does only for large meshes), and must give the same mesh or the same error. Only half the
/// inputs do so: a thread start per input is costly under the fuzzer's AddressSanitizer.
pub fn base_mesh_unit(data: &[u8]) {
    let Some((&b, rest)) = data.split_first() else { return };
    let bitdepth = 6 + b % 11;
    let read = BaseMesh::read(rest, bitdepth);
    if let Ok(m) = &read {
        let n = m.positions.len() as u32;
        assert!(m.faces.iter().flatten().all(|&v| v < n));
        assert!(m.positions.iter().flatten().all(|&c| c < 1 << bitdepth));
    }
    if b < 0x80 {
        return;
    }
    let mut r = ByteReader::new(rest);
    let (Ok(nv), Ok(nf), Ok(1)) = (r.uv(""), r.uv(""), r.u8("")) else { return };
    if nv as u64 > MAX_BASE_VERTICES || nf as u64 > MAX_BASE_FACES || (nf > 0 && nv < 3) {
        return;
    }
    let body = &rest[rest.len() - r.remaining()..];
    let two = cutborder::decode_with(body, nv as usize, nf as usize, bitdepth, true);
    assert_eq!(read.map_err(|e| e.to_string()), two.map_err(|e| e.to_string()));
}

/// The mesh readers; the first byte picks the format. Parsed meshes must be cleanable.
pub fn mesh_parsers(data: &[u8]) {
    let Some((&b, rest)) = data.split_first() else { return };
    let format = [MeshFormat::Obj, MeshFormat::Ply, MeshFormat::Glb][b as usize % 3];
    if let Ok(m) = mesh::parse(rest, format) {
        assert!(m.validate_indices().is_ok(), "parser returned out-of-range indices");
        let _ = mesh::clean(&m, true);
    }
}

/// The CSV readers of the evaluation tools (`bdrate`'s curves, `eval`'s rate points) and the
/// table parser under them: any text. Where the table parses, its records' lines rise, and the
/// records written back with [`crate::io::csv::field`] read back the same.
pub fn tables(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = crate::metrics::bdrate::read_curve(text);
    let _ = crate::eval::rate_points::parse(text);
    let Ok(t) = crate::io::csv::parse(text, "fuzz") else { return };
    assert!(t.rows.windows(2).all(|w| w[0].line < w[1].line), "record lines must rise");
    // Written back: a header of plain names, then the records (a record of one empty field is
    // a blank line, which reading skips, so those are left out).
    let rows: Vec<&Vec<String>> =
        t.rows.iter().map(|r| &r.cells).filter(|c| !(c.len() == 1 && c[0].is_empty())).collect();
    let mut again = String::from("h\n");
    for r in &rows {
        again += &r.iter().map(|c| crate::io::csv::field(c)).collect::<Vec<_>>().join(",");
        again.push('\n');
    }
    let back = crate::io::csv::parse(&again, "fuzz").expect("written records parse");
    assert_eq!(back.rows.iter().map(|r| &r.cells).collect::<Vec<_>>(), rows, "written records read back");
}

/// The .npz reader.
pub fn npz(data: &[u8]) {
    let _ = crate::io::npz::read(data);
}

/// Entropy coders: the bytes are a message; coding then decoding it must give it back, and
/// decoding the raw bytes as a stream must not panic.
pub fn entropy_round_trip(data: &[u8]) {
    let mut enc = RangeEncoder::new();
    let mut m = AdaptiveModel::<4>::new();
    for &b in data {
        enc.put(&mut m, (b & 3) as usize);
    }
    let bytes = enc.finish();
    let mut dec = RangeDecoder::new(&bytes);
    let mut m = AdaptiveModel::<4>::new();
    for &b in data {
        assert_eq!(dec.get(&mut m).expect("own stream decodes"), (b & 3) as usize);
    }
    let values: Vec<i32> = data.chunks(2).map(|c| (c[0] as i8 as i32) * (*c.get(1).unwrap_or(&1) as i32)).collect();
    let coded = rlgr::encode_to_bytes(&values);
    assert_eq!(rlgr::decode(&mut BitReader::new(&coded), values.len(), 1 << 16).expect("own RLGR decodes"), values);
    let _ = rlgr::decode(&mut BitReader::new(data), data.len() * 2, 1 << 24);
}

/// The container demuxers (.ztm, resumed mid-stream, GLB, and the GLB preview check of
/// `verify`), the frame decoder on whatever frames come out, and `truncate` (whole and as it arrives).
/// Under `cfg(fuzzing)` chunk CRCs are not checked, so mutations reach the code behind them.
pub fn demux(data: &[u8]) {
    use crate::container::{self, Demuxer, ztm::ZtmDemuxer};
    let drain = |d: &mut dyn Demuxer| {
        let mut n = 0;
        while let Ok(Some(f)) = d.next_frame() {
            if let Some(b) = f.bitstream() {
                let _ = decode_frame(&b, &DecodeOptions::default());
            }
            n += 1;
            assert!(n <= data.len() + 1, "more frames than input bytes");
        }
    };
    if let Ok(mut d) = container::demuxer(data.to_vec()) {
        drain(d.as_mut());
    }
    drain(&mut ZtmDemuxer::resume(std::io::Cursor::new(data)));
    // With a frame limit from the input's length, as `decode -` reads (its passes past the
    // limit dropped).
    drain(&mut ZtmDemuxer::new(std::io::Cursor::new(data)).with_frame_limit(data.len() / 2));
    let _ = container::glb::preview_issues(data);
    // `dump-coeffs` tells the GLB carriage from a plain glTF mesh with `is_ztmesh`: a GLB it
    // calls a mesh must be one the demuxer refuses, or a stream would be parsed as a mesh.
    if !container::glb::is_ztmesh(data) {
        assert!(container::glb::GlbDemuxer::new(data).is_err(), "is_ztmesh said no to a GLB the demuxer reads");
    }
    // For the inputs whose last byte is odd (a stream's first byte is its signature's):
    // truncation demuxes the input twice more and its output twice, which cut the target's
    // executions to about a third when it ran on all.
    if data.last().is_some_and(|b| b & 1 == 1) {
        truncate(data);
    }
}

/// `truncate` of any stream, whole (`truncate FILE`) and as it arrives (`truncate -`), to a
/// byte budget from the last byte (sub-pass cuts read the hostile pass units' sections): no
/// panic; what is written demuxes with every frame whole; and a `.ztm` stream gives the same
/// frames both ways, or an error both ways. The bytes are the same too where the two sequence
/// headers are: the stream's is the one known at its first frame, and a damaged stream's first
/// whole sequence header may come only after that (the whole stream's is the first whole one).
fn truncate(data: &[u8]) {
    use crate::codec::sequence;
    use crate::container::{self, ContainerFormat, truncate::Budget};
    let budget = Budget::BytesPerFrame(data.last().map_or(0, |&b| (b >> 1) as u64 * 32));
    let whole = sequence::truncate_container(data.to_vec(), budget, ContainerFormat::Ztm);
    if let Ok((out, report)) = &whole {
        let (_, frames, issues) = container::read_all(out.clone()).expect("truncate output demuxes");
        assert!(issues.is_empty(), "truncate output has stream damage: {issues:?}");
        assert_eq!(frames.len(), report.frames.len(), "truncate output frame count");
        assert!(frames.iter().all(|f| f.parts.is_some() && f.issues.is_empty()), "truncate output frame damage");
    }
    if !data.starts_with(&container::chunk::SIGNATURE) {
        return;
    }
    let mut out = Vec::new();
    let streamed = sequence::truncate_stream(std::io::Cursor::new(data), budget, &mut out, true, usize::MAX, |_| {});
    match (&whole, &streamed) {
        (Ok((w, _)), Ok(_)) => {
            let (a, b) = (container::read_all(w.clone()), container::read_all(out.clone()));
            let ((seq_a, frames_a, _), (seq_b, frames_b, _)) = (a.expect("demuxes"), b.expect("demuxes"));
            assert!(frames_a == frames_b, "truncate - and truncate FILE give different frames");
            assert!(seq_a != seq_b || *w == out, "truncate - and truncate FILE differ");
        }
        (Err(_), Err(_)) => {}
        _ => panic!("truncate FILE and truncate - disagree: {:?} against {:?}", whole.is_ok(), streamed.is_ok()),
    }
}
