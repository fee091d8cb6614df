//! Prints the container measurements in the README: prefixes and bit flips tried on the real
//! sequences, and container overhead. `cargo run --release --example container_report`
//! (needs `../shared/data`).

use std::io::Cursor;
use std::path::Path;
use ztmesh::bitstream::FrameParts;
use ztmesh::codec::sequence::{self, SharedBuf, sequence_info};
use ztmesh::container::chunk::ChunkType;
use ztmesh::container::ztm::{ZtmDemuxer, chunk_layout};
use ztmesh::container::{ContainerFormat, Demuxer};
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame, encode_frame, mesh};

fn rng(s: &mut u64) -> u64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    *s
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dynamic");
    if !root.exists() {
        eprintln!("../shared/data is absent");
        return;
    }
    let cfg = EncoderConfig::default();
    println!(
        "| sequence | frames | prefixes tried | decoded as specified | bit flips tried | detected | undetected, all frames whole | undetected and damaging |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut overhead_rows = Vec::new();
    for name in ["basketball_player", "mitch"] {
        let mut files: Vec<_> = std::fs::read_dir(root.join(name))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "ply"))
            .collect();
        files.sort();
        let frames: Vec<FrameParts> = files
            .iter()
            .map(|p| FrameParts::split(&encode_frame(&mesh::load(p).unwrap(), &cfg).unwrap().bytes).unwrap())
            .collect();
        let out = SharedBuf::default();
        let mut mux =
            ContainerFormat::Ztm.muxer(out.clone(), &sequence_info(&cfg, frames.len() as u32, (30, 1))).unwrap();
        for (i, f) in frames.iter().enumerate() {
            mux.write_frame(i as u32, f).unwrap();
        }
        mux.finish().unwrap();
        drop(mux);
        let bytes = out.take();
        let spans = chunk_layout(&bytes);
        // Prefixes: what each frame must decode to, from the chunk layout (spec §11.5).
        let mut seed = 0x2545F4914F6CDD1Du64;
        let (mut tried, mut ok) = (0, 0);
        for _ in 0..400 {
            let cut = (rng(&mut seed) % (bytes.len() as u64 + 1)) as usize;
            tried += 1;
            let mut d = ZtmDemuxer::new(Cursor::new(bytes[..cut].to_vec()));
            let mut good = true;
            let mut seen = 0;
            loop {
                match d.next_frame() {
                    Ok(Some(f)) => {
                        seen += 1;
                        let done =
                            |k: ChunkType| spans.iter().any(|s| s.kind == k && s.frame == f.index && s.end <= cut);
                        let want_passes = spans
                            .iter()
                            .filter(|s| s.kind == ChunkType::Pass && s.frame == f.index && s.end <= cut)
                            .count();
                        good &= done(ChunkType::FrameHeader);
                        match &f.parts {
                            Some(p) => {
                                good &= done(ChunkType::BaseMesh) && p.passes.len() == want_passes;
                                let a = decode_frame(&p.join(usize::MAX), &DecodeOptions::default()).map(|d| d.mesh);
                                let b = decode_frame(
                                    &frames[f.index as usize].join(want_passes),
                                    &DecodeOptions::default(),
                                )
                                .map(|d| d.mesh);
                                good &= matches!((a, b), (Ok(x), Ok(y)) if x == y);
                            }
                            None => good &= !done(ChunkType::BaseMesh),
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {
                        good &= cut < 8;
                        break;
                    }
                }
            }
            let headers = spans.iter().filter(|s| s.kind == ChunkType::FrameHeader && s.end <= cut).count();
            good &= cut < 8 || seen == headers;
            ok += good as usize;
        }
        // Single-bit flips.
        let (mut flips, mut detected, mut harmless, mut harmful) = (0, 0, 0, 0);
        for _ in 0..1000 {
            let mut b = bytes.clone();
            let i = (rng(&mut seed) % b.len() as u64) as usize;
            b[i] ^= 1 << (rng(&mut seed) % 8);
            flips += 1;
            match sequence::verify(b) {
                Err(_) => detected += 1,
                Ok(v) if !v.is_clean() => detected += 1,
                Ok(v) => {
                    let whole =
                        v.frames.iter().zip(&frames).all(|(f, o)| f.decodes && f.passes as usize == o.passes.len());
                    if whole { harmless += 1 } else { harmful += 1 }
                }
            }
        }
        println!("| {name} | {} | {tried} | {ok} | {flips} | {detected} | {harmless} | {harmful} |", frames.len());
        // Overhead: container bytes against the raw units (header, base, passes).
        let payload: usize =
            frames.iter().map(|f| f.header.len() + f.base.len() + f.passes.iter().map(Vec::len).sum::<usize>()).sum();
        let passes: usize = frames.iter().map(|f| f.passes.len()).sum();
        let pass_framing: usize =
            spans.iter().filter(|s| s.kind == ChunkType::Pass).map(|s| s.end - s.start).sum::<usize>()
                - frames.iter().map(|f| f.passes.iter().map(Vec::len).sum::<usize>()).sum::<usize>();
        let frame_framing: usize = spans
            .iter()
            .filter(|s| matches!(s.kind, ChunkType::FrameHeader | ChunkType::BaseMesh | ChunkType::FrameEnd))
            .map(|s| s.end - s.start)
            .sum::<usize>()
            - frames.iter().map(|f| f.header.len() + f.base.len()).sum::<usize>();
        let stream: usize = bytes.len() - payload - pass_framing - frame_framing;
        overhead_rows.push(format!(
            "| {name} | {payload} | {} | {:.1} | {:.1} | {stream} | {:.2}% |",
            bytes.len(),
            frame_framing as f64 / frames.len() as f64,
            pass_framing as f64 / passes as f64,
            100.0 * (bytes.len() - payload) as f64 / payload as f64
        ));
    }
    println!();
    println!(
        "| sequence | raw unit bytes | .ztm bytes | framing per frame (header, base, end chunks) | framing per pass | signature, sequence header, index | overhead |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in overhead_rows {
        println!("{r}");
    }
}
