//! Base-mesh coder measurements: bits per vertex (connectivity, geometry, total) and speed of
//! the cut-border coder against the raw unit, on the static meshes and on the base meshes the
//! front end makes from basketball_player and mitch.
//!
//! `cargo run --release --example base_report [-- --frames N]`

use std::path::Path;
use std::time::Instant;
use ztmesh::bitstream::base::{BaseMesh, cutborder};
use ztmesh::mesh::{self, clean};
use ztmesh::remesh::{BaseTarget, GridTransform, decimate};

fn quantized(m: &ztmesh::Mesh, bitdepth: u8) -> BaseMesh {
    let grid = GridTransform::fit(m, bitdepth).expect("grid");
    BaseMesh { positions: m.positions.iter().map(|&p| grid.quantize(p)).collect(), faces: m.faces.clone() }
}

/// Draco on the same quantized mesh: positions as floats equal to the grid integers, quantized
/// by Draco to the same bit depth, at compression levels 10 and 6 (speed 0 and 4; the crate
/// finds speed 4 smallest on many meshes), keeping the smaller. Returns (bytes, decode Mv/s).
fn draco(base: &BaseMesh, bitdepth: u8) -> Option<(usize, f64)> {
    use draco_core::{DataType, DecoderBuffer, EncoderBuffer, EncoderOptions, FaceIndex, GeometryAttributeType};
    let nv = base.positions.len();
    let mut mesh = draco_core::Mesh::new();
    let mut pos = draco_core::PointAttribute::new();
    pos.init(GeometryAttributeType::Position, 3, DataType::Float32, false, nv);
    for (i, p) in base.positions.iter().enumerate() {
        let bytes: Vec<u8> = p.iter().flat_map(|&c| (c as f32).to_le_bytes()).collect();
        pos.buffer_mut().write(i * 12, &bytes);
    }
    mesh.add_attribute(pos);
    mesh.set_num_faces(base.faces.len());
    for (i, f) in base.faces.iter().enumerate() {
        mesh.set_face(FaceIndex(i as u32), f.map(|v| v.into()));
    }
    let mut best: Option<Vec<u8>> = None;
    for level in [10, 6] {
        let mut enc = draco_core::MeshEncoder::new();
        enc.set_mesh(mesh.clone());
        let mut options = EncoderOptions::new();
        options.set_compression_level(level);
        options.set_attribute_int(0, "quantization_bits", bitdepth as i32);
        let mut out = EncoderBuffer::new();
        if enc.encode(&options, &mut out).is_ok() && best.as_ref().is_none_or(|b| out.data().len() < b.len()) {
            best = Some(out.data().to_vec());
        }
    }
    let best = best?;
    let reps = (200_000 / nv.max(1)).clamp(1, 50);
    let t = Instant::now();
    for _ in 0..reps {
        let mut buffer = DecoderBuffer::new(&best);
        let mut m = draco_core::Mesh::new();
        draco_core::MeshDecoder::new().decode(&mut buffer, &mut m).ok()?;
        std::hint::black_box(m);
    }
    let dec_s = t.elapsed().as_secs_f64() / reps as f64;
    Some((best.len(), nv as f64 / dec_s / 1e6))
}

fn row(name: &str, setting: &str, base: &BaseMesh, bitdepth: u8) {
    if std::env::var("DRACO_CONN").is_ok() {
        // Draco's connectivity alone, roughly: positions quantized to 1 bit cost almost nothing.
        let one = BaseMesh {
            positions: base.positions.iter().map(|p| p.map(|c| c >> (bitdepth - 1))).collect(),
            faces: base.faces.clone(),
        };
        if let Some((b, _)) = draco(&one, 1) {
            eprintln!(
                "{name} {setting}: Draco with 1-bit positions {:.2} bpv",
                b as f64 * 8.0 / base.positions.len() as f64
            );
        }
    }
    let (nv, nf) = (base.positions.len(), base.faces.len());
    let mut raw = Vec::new();
    base.write_raw(bitdepth, &mut raw);
    let t = Instant::now();
    let Some((body, stats)) = cutborder::encode_with_stats(base, bitdepth) else {
        println!(
            "| {name} | {setting} | {nv} | {nf} | raw (fallback) | | | {:.2} | {:.2} | | |",
            raw.len() as f64 * 8.0 / nv as f64,
            raw.len() as f64 * 8.0 / nv as f64
        );
        return;
    };
    let enc_ms = t.elapsed().as_secs_f64() * 1e3;
    let reps = (200_000 / nv.max(1)).clamp(1, 50);
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(cutborder::decode(&body, nv, nf, bitdepth).expect("decodes"));
    }
    let dec_s = t.elapsed().as_secs_f64() / reps as f64;
    let bpv = |b: f64| b / nv as f64;
    let (dbytes, dspeed) = draco(base, bitdepth).unwrap_or((0, 0.0));
    // The unit: counts and the coding byte, then the body.
    let mut unit = Vec::new();
    base.write(bitdepth, &mut unit);
    println!(
        "| {name} | {setting} | {nv} | {nf} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.1} | {:.1} | {:.1} |",
        bpv(stats.connectivity_bits),
        bpv(stats.geometry_bits),
        bpv(unit.len() as f64 * 8.0),
        bpv(raw.len() as f64 * 8.0),
        bpv(dbytes as f64 * 8.0),
        unit.len() as f64 / dbytes as f64,
        enc_ms,
        nv as f64 / dec_s / 1e6,
        dspeed
    );
}

fn main() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let frames: usize =
        std::env::args().skip_while(|a| a != "--frames").nth(1).and_then(|v| v.parse().ok()).unwrap_or(10);
    println!(
        "| mesh | setting | V | F | coding | conn bpv | geom bpv | total bpv | raw bpv | encode ms | decode Mv/s |"
    );
    println!("|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|");
    let mut statics: Vec<_> =
        std::fs::read_dir(data.join("static")).expect("../shared/data/static").flatten().map(|e| e.path()).collect();
    statics.sort();
    for p in statics.iter().filter(|p| p.extension().is_some_and(|e| e == "ply")) {
        let m = mesh::load(p).expect("load");
        let (c, _) = clean(&m, true).expect("clean");
        let name = p.file_stem().unwrap().to_string_lossy();
        for bd in [10u8, 11, 12, 14] {
            row(&name, &format!("{bd} bits"), &quantized(&c, bd), bd);
        }
    }
    for seq in ["basketball_player", "mitch"] {
        let mut files: Vec<_> = std::fs::read_dir(data.join("dynamic").join(seq))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "ply"))
            .collect();
        files.sort();
        for f in files.iter().take(frames) {
            let m = mesh::load(f).expect("load");
            let (c, _) = clean(&m, true).expect("clean");
            for ratio in [0.03, 0.06, 0.12] {
                let base = decimate(&c, BaseTarget::Ratio(ratio)).expect("decimate");
                for bd in [10u8, 11, 12, 14] {
                    let name = f.file_stem().unwrap().to_string_lossy();
                    row(&name, &format!("{ratio}, {bd} bits"), &quantized(&base, bd), bd);
                }
            }
        }
    }
}
