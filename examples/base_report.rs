//! Base-mesh coder measurements: bits per vertex (connectivity, geometry, total) and speed of
//! the cut-border coder against the raw unit, on the static meshes and on the base meshes the
//! front end makes from basketball_player and mitch.
//!
//! `cargo run --release --example base_report [-- --frames N] [--alone]`. Dynamic rows sum over
//! the frames: bits per vertex over all of them, the worst single frame against Draco, and
//! speeds from the frames' summed times. Decoders are timed in rotation over a row's frames (and
//! over the static meshes at one bit depth), never one mesh twice in a row; `--alone` times each
//! mesh's runs back to back instead, which the branch predictor rewards on small meshes (see
//! [`time_in_rotation`]).

use std::path::Path;
use std::time::Instant;
use ztmesh::bitstream::base::{BaseMesh, cutborder};
use ztmesh::mesh::{self, clean};
use ztmesh::remesh::{BaseTarget, GridTransform, decimate};

/// Timed decodes per mesh, for ours and Draco's alike: about 200 k vertices' worth, but at
/// least 5 (with one or two, as the largest scans had, the best run was often a cold one).
fn decode_runs(nv: usize) -> usize {
    (200_000 / nv.max(1)).clamp(5, 50)
}

fn quantized(m: &ztmesh::Mesh, bitdepth: u8) -> BaseMesh {
    let grid = GridTransform::fit(m, bitdepth).expect("grid");
    BaseMesh { positions: m.positions.iter().map(|&p| grid.quantize(p)).collect(), faces: m.faces.clone() }
}

/// Draco on the same quantized mesh: positions as floats equal to the grid integers, quantized
/// by Draco to the same bit depth, at compression levels 10 and 6 (speed 0 and 4; the crate
/// finds speed 4 smallest on many meshes), keeping the smaller.
fn draco(base: &BaseMesh, bitdepth: u8) -> Option<Vec<u8>> {
    use draco_core::{DataType, EncoderBuffer, EncoderOptions, FaceIndex, GeometryAttributeType};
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
    best
}

/// Decodes a Draco stream (for [`time_in_rotation`]).
fn draco_decode(bytes: &[u8]) {
    let mut buffer = draco_core::DecoderBuffer::new(bytes);
    let mut m = draco_core::Mesh::new();
    draco_core::MeshDecoder::new().decode(&mut buffer, &mut m).expect("Draco decodes its own stream");
    std::hint::black_box(m);
}

/// A mesh coded both ways, to be timed.
struct Coded {
    body: Vec<u8>,
    nv: usize,
    nf: usize,
    bitdepth: u8,
    draco: Option<Vec<u8>>,
}

/// Each mesh's decode time, ours on one thread, ours with the position order on a second, and
/// Draco's: the best of [`decode_runs`] runs, the least disturbed one on a shared machine.
///
/// The runs go round the whole set, one decode of each mesh per round, never the same mesh
/// twice in a row: the branch predictor learns a small mesh decoded over and over, which
/// made the front end's bases (450-2,400 vertices) look up to 1.7× faster than they decode
/// once each, as a decoder meets them (`ztmesh decode` of a sequence), and Draco's alike.
fn time_in_rotation(set: &[Coded]) -> Vec<[f64; 3]> {
    let mut best = vec![[f64::INFINITY; 3]; set.len()];
    let rounds = set.iter().map(|c| decode_runs(c.nv)).max().unwrap_or(0);
    for round in 0..rounds {
        for (c, best) in set.iter().zip(&mut best) {
            if round >= decode_runs(c.nv) {
                continue;
            }
            for (k, pipeline) in [false, true].into_iter().enumerate() {
                let t = Instant::now();
                std::hint::black_box(
                    cutborder::decode_with(&c.body, c.nv, c.nf, c.bitdepth, pipeline).expect("decodes"),
                );
                best[k] = best[k].min(t.elapsed().as_secs_f64());
            }
            if let Some(d) = &c.draco {
                let t = Instant::now();
                draco_decode(d);
                best[2] = best[2].min(t.elapsed().as_secs_f64());
            }
        }
    }
    best
}

/// One mesh's figures (bits are totals, speeds in vertices per second).
#[derive(Clone, Copy, Default)]
struct Row {
    meshes: usize,
    v: usize,
    f: usize,
    conn_bits: f64,
    geom_bits: f64,
    unit_bits: f64,
    raw_bits: f64,
    draco_bits: f64,
    worst_ratio: f64,
    enc_s: f64,
    dec_s: f64,
    /// With the position order on a second thread ([`cutborder::decode_with`]).
    dec2_s: f64,
    draco_dec_s: f64,
    fallbacks: usize,
}

impl Row {
    fn add(&mut self, o: &Row) {
        self.meshes += o.meshes;
        self.v += o.v;
        self.f += o.f;
        self.conn_bits += o.conn_bits;
        self.geom_bits += o.geom_bits;
        self.unit_bits += o.unit_bits;
        self.raw_bits += o.raw_bits;
        self.draco_bits += o.draco_bits;
        self.worst_ratio = self.worst_ratio.max(o.worst_ratio);
        self.enc_s += o.enc_s;
        self.dec_s += o.dec_s;
        self.dec2_s += o.dec2_s;
        self.draco_dec_s += o.draco_dec_s;
        self.fallbacks += o.fallbacks;
    }

    fn print(&self, name: &str, setting: &str) {
        let n = self.meshes.max(1);
        let bpv = |b: f64| b / self.v.max(1) as f64;
        println!(
            "| {name} | {setting} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.2} | {:.1} | {:.1} | {:.1} |{}",
            self.v / n,
            self.f / n,
            bpv(self.conn_bits),
            bpv(self.geom_bits),
            bpv(self.unit_bits),
            bpv(self.raw_bits),
            bpv(self.draco_bits),
            self.unit_bits / self.draco_bits,
            self.worst_ratio,
            self.enc_s * 1e3 / n as f64,
            self.v as f64 / self.dec_s / 1e6,
            self.v as f64 / self.dec2_s / 1e6,
            self.v as f64 / self.draco_dec_s / 1e6,
            if self.fallbacks > 0 { format!(" {} raw fallbacks", self.fallbacks) } else { String::new() }
        );
    }
}

/// A mesh's bits and encode time, and its streams for [`time_in_rotation`] (none where the
/// cut-border coder fell back to the raw unit).
fn measure(base: &BaseMesh, bitdepth: u8) -> (Row, Option<Coded>) {
    let (nv, nf) = (base.positions.len(), base.faces.len());
    let mut raw = Vec::new();
    base.write_raw(bitdepth, &mut raw);
    let t = Instant::now();
    let Some((body, stats)) = cutborder::encode_with_stats(base, bitdepth) else {
        return (
            Row { meshes: 1, v: nv, f: nf, raw_bits: raw.len() as f64 * 8.0, fallbacks: 1, ..Row::default() },
            None,
        );
    };
    let enc_s = t.elapsed().as_secs_f64();
    let draco = draco(base, bitdepth);
    // The unit: counts and the coding byte, then the body.
    let mut unit = Vec::new();
    base.write(bitdepth, &mut unit);
    let unit_bits = unit.len() as f64 * 8.0;
    let draco_bits = draco.as_ref().map_or(0.0, |d| d.len() as f64 * 8.0);
    let row = Row {
        meshes: 1,
        v: nv,
        f: nf,
        conn_bits: stats.connectivity_bits,
        geom_bits: stats.geometry_bits,
        unit_bits,
        raw_bits: raw.len() as f64 * 8.0,
        draco_bits,
        worst_ratio: unit_bits / draco_bits,
        enc_s,
        ..Row::default()
    };
    (row, Some(Coded { body, nv, nf, bitdepth, draco }))
}

/// Measures a set of meshes and times their decoders in rotation ([`time_in_rotation`]), or
/// with `alone`, each mesh's runs one after the other (as this report did before).
fn measure_set(bases: &[BaseMesh], bitdepth: u8, alone: bool) -> Vec<Row> {
    let (mut rows, coded): (Vec<Row>, Vec<Option<Coded>>) = bases.iter().map(|b| measure(b, bitdepth)).unzip();
    let timed: Vec<Coded> = coded.into_iter().flatten().collect();
    let times = if alone {
        timed.iter().map(|c| time_in_rotation(std::slice::from_ref(c))[0]).collect()
    } else {
        time_in_rotation(&timed)
    };
    let mut times = times.into_iter();
    for row in rows.iter_mut().filter(|r| r.fallbacks == 0) {
        [row.dec_s, row.dec2_s, row.draco_dec_s] = times.next().expect("one time per coded mesh");
    }
    rows
}

fn main() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let frames: usize =
        std::env::args().skip_while(|a| a != "--frames").nth(1).and_then(|v| v.parse().ok()).unwrap_or(10);
    let alone = std::env::args().any(|a| a == "--alone");
    println!(
        "| mesh | setting | V | F | conn bpv | geom bpv | total bpv | raw bpv | Draco bpv | × Draco | worst × Draco | encode ms | decode Mv/s | 2-thread decode Mv/s | Draco decode Mv/s |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut statics: Vec<_> =
        std::fs::read_dir(data.join("static")).expect("../shared/data/static").flatten().map(|e| e.path()).collect();
    statics.sort();
    statics.retain(|p| p.extension().is_some_and(|e| e == "ply"));
    let cleaned: Vec<_> =
        statics.iter().map(|p| clean(&mesh::load(p).expect("load"), true).expect("clean").0).collect();
    // The static meshes are timed in rotation at each bit depth, the rows then printed by mesh.
    let depths = [10u8, 11, 12, 14];
    let by_depth: Vec<Vec<Row>> = depths
        .iter()
        .map(|&bd| measure_set(&cleaned.iter().map(|c| quantized(c, bd)).collect::<Vec<_>>(), bd, alone))
        .collect();
    for (i, p) in statics.iter().enumerate() {
        let name = p.file_stem().unwrap().to_string_lossy();
        for (rows, bd) in by_depth.iter().zip(depths) {
            rows[i].print(&name, &format!("{bd} bits"));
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
        files.truncate(frames);
        let cleaned: Vec<_> =
            files.iter().map(|f| clean(&mesh::load(f).expect("load"), true).expect("clean").0).collect();
        for ratio in [0.03, 0.06, 0.12] {
            let bases: Vec<_> =
                cleaned.iter().map(|c| decimate(c, BaseTarget::Ratio(ratio)).expect("decimate")).collect();
            for bd in [10u8, 11, 12, 14] {
                let mut total = Row::default();
                for r in measure_set(&bases.iter().map(|b| quantized(b, bd)).collect::<Vec<_>>(), bd, alone) {
                    total.add(&r);
                }
                total.print(&format!("{seq} ({} frames)", files.len()), &format!("base {ratio}, {bd} bits"));
            }
        }
    }
}
