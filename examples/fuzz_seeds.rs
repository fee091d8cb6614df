//! Writes the fuzz seed corpus (`fuzz/corpus/<target>/`) from real encodes.
//!
//! `cargo run --example fuzz_seeds` — frames of generated surfaces (never of the shared data,
//! whose licences forbid copying it into the repository) at several settings and truncations;
//! base-mesh units; small OBJ, PLY and GLB files; coefficient dumps.

use std::path::Path;
use ztmesh::bitstream::FrameParts;
use ztmesh::bitstream::{BaseMesh, ByteReader, FrameHeader};
use ztmesh::codec::info::coefficient_arrays;
use ztmesh::codec::rate::encode_to_target;
use ztmesh::codec::sequence::{SharedBuf, sequence_info};
use ztmesh::container::{ContainerFormat, RateTarget};
use ztmesh::mesh::{self, MeshFormat, ply, synth};
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{EncoderConfig, encode_frame};

fn put(target: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target);
    std::fs::create_dir_all(&dir).expect("corpus dir");
    std::fs::write(dir.join(name), bytes).expect("write seed");
}

fn main() {
    let meshes = [("blob", synth::blob(2, 0.2)), ("remeshed", synth::remeshed_blob(3, 7))];
    for (name, m) in &meshes {
        for (tag, frame, levels) in [
            ("g1", DisplacementFrame::Global, 1),
            ("l2", DisplacementFrame::Local, 2),
            ("n2", DisplacementFrame::Normal, 2),
            ("c2", DisplacementFrame::Local, 2),
        ] {
            let mut cfg = EncoderConfig { frame, levels, base: BaseTarget::Faces(40), ..Default::default() };
            if tag == "c2" {
                // Closest-point displacements have tangential components, so the tangential
                // components are delayed (spec §8.1 `delay`).
                cfg.displacement = ztmesh::remesh::DisplacementMethod::Closest;
            }
            let enc = encode_frame(m, &cfg).expect("encode");
            // The decode_frame harness reads a first options byte; 0 = defaults.
            let with_opts = |b: &[u8]| [&[0u8][..], b].concat();
            put("decode_frame", &format!("{name}_{tag}_full"), &with_opts(&enc.bytes));
            put("decode_frame", &format!("{name}_{tag}_pass1"), &with_opts(enc.truncated(1)));
            // A sub-pass cut (spec §7.4.1): pass 1 and the first section of pass 2.
            let parts = FrameParts::split(&enc.bytes).expect("split");
            if parts.passes.len() > 2 {
                let plans = parts.parse_header().expect("header").plans;
                let ends = ztmesh::bitstream::pass::section_ends(&parts.passes[1], 1, &plans).expect("sections");
                let mut cut = ztmesh::container::truncate::cut(&parts, 1);
                cut.passes.push(parts.passes[1][..ends[0]].to_vec());
                put("decode_frame", &format!("{name}_{tag}_subpass"), &with_opts(&cut.join(usize::MAX)));
            }
            let mut r = ByteReader::new(&enc.bytes);
            let header = FrameHeader::read(&mut r).expect("header");
            if tag == "c2" {
                assert!(header.plans.iter().any(|p| p.delay > 0), "{name}: a delayed component");
            }
            let unit = r.sized("base").expect("base unit");
            put("base_mesh", &format!("{name}_{tag}"), &[&[header.bitdepth - 6][..], unit].concat());
            let arrays =
                coefficient_arrays(&enc.geometry.hierarchy, &enc.coefficients, &enc.base.positions, &header.qp);
            put("npz", &format!("{name}_{tag}"), &ztmesh::io::npz::write(&arrays));
            let _ = BaseMesh::read(unit, header.bitdepth).expect("own base unit");
        }
    }
    // Containers: a three-frame .ztm (with index), a truncated copy, and the GLB carriage.
    let cfg = EncoderConfig { levels: 2, base: BaseTarget::Faces(40), ..Default::default() };
    let parts: Vec<FrameParts> = (0..3)
        .map(|i| {
            FrameParts::split(&encode_frame(&synth::remeshed_blob(2, i), &cfg).expect("encode").bytes).expect("split")
        })
        .collect();
    for (name, format) in [("seq.ztm", ContainerFormat::Ztm), ("seq.glb", ContainerFormat::Glb)] {
        let out = SharedBuf::default();
        let mut mux = format.muxer(out.clone(), &sequence_info(&cfg, 3, (30, 1))).expect("muxer");
        for (i, p) in parts.iter().enumerate() {
            mux.write_frame(i as u32, p).expect("write");
        }
        mux.finish().expect("finish");
        drop(mux);
        let bytes = out.take();
        if format == ContainerFormat::Ztm {
            put("demux", "seq_cut.ztm", &bytes[..bytes.len() * 2 / 3]);
        }
        put("demux", name, &bytes);
    }
    // A .ztm with rate-control notes (the RATE_CONTROL chunk, spec §11.8).
    let out = SharedBuf::default();
    let mut mux = ContainerFormat::Ztm.muxer(out.clone(), &sequence_info(&cfg, 2, (30, 1))).expect("muxer");
    for (i, target) in [RateTarget::Bytes(900), RateTarget::D1Psnr(50.0)].into_iter().enumerate() {
        let (enc, note) =
            encode_to_target(&synth::remeshed_blob(2, i as u32), &cfg, target, i as u32, &Default::default())
                .expect("rate control");
        mux.write_frame_noted(i as u32, &FrameParts::split(&enc.bytes).expect("split"), Some(&note)).expect("write");
    }
    mux.finish().expect("finish");
    drop(mux);
    put("demux", "rate.ztm", &out.take());
    let small = synth::blob(1, 0.0);
    put("mesh_parsers", "obj", &[&[0u8][..], &mesh::to_bytes(&small, MeshFormat::Obj)].concat());
    put("mesh_parsers", "ply_ascii", &[&[1u8][..], &ply::write(&small, ply::Encoding::Ascii)].concat());
    put("mesh_parsers", "ply_be", &[&[1u8][..], &ply::write(&small, ply::Encoding::BinaryBigEndian)].concat());
    put("mesh_parsers", "ply_le", &[&[1u8][..], &ply::write(&small, ply::Encoding::BinaryLittleEndian)].concat());
    put("mesh_parsers", "glb", &[&[2u8][..], &mesh::to_bytes(&small, MeshFormat::Glb)].concat());
    put("entropy", "text", b"zerotree coding of subdivision wavelet coefficients \x00\x00\x00\xff\xff");
    println!("seeds written to fuzz/corpus/");
}
