//! Decodes one cut-border base mesh repeatedly, for profiling: `perf record` on this.
//! `cargo run --release --example base_decode_profile -- MESH.ply [BITDEPTH] [REPS]`
use ztmesh::bitstream::base::{BaseMesh, cutborder};
use ztmesh::remesh::GridTransform;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: base_decode_profile MESH [BITDEPTH (12)] [REPS (20)]");
        std::process::exit(2);
    };
    let m = ztmesh::mesh::load(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
    let (m, _) = ztmesh::mesh::clean(&m, true).expect("clean");
    let bd: u8 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(12);
    let reps: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(20);
    let grid = GridTransform::fit(&m, bd).expect("grid");
    let base = BaseMesh { positions: m.positions.iter().map(|&p| grid.quantize(p)).collect(), faces: m.faces.clone() };
    let body = cutborder::encode(&base, bd).expect("cut-border");
    // Best of `reps`: the least disturbed run on a shared machine.
    let mut s = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        std::hint::black_box(cutborder::decode(&body, base.positions.len(), base.faces.len(), bd).unwrap());
        s = s.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{} vertices, {:.2} ms per decode (best of the runs), {:.2} Mv/s",
        base.positions.len(),
        s * 1e3,
        base.positions.len() as f64 / s / 1e6
    );
}
