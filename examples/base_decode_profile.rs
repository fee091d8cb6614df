//! Decodes one cut-border base mesh repeatedly, for profiling: `perf record` on this.
//! `cargo run --release --example base_decode_profile -- MESH.ply [BITDEPTH] [REPS] [one|two]`:
//! the decoder on one thread and with its position order on a second, alternating. With
//! `BASE_RATIO=R` in the environment the mesh is first decimated to that ratio, as the front end
//! makes a frame's base (base_report's dynamic rows). It decodes one mesh back to back, which the
//! branch predictor learns on a small mesh (a 450-vertex base decodes about 1.7× faster so than
//! in turn with other frames' bases, as `base_report` now times them): compare builds with it,
//! not speeds with base_report's.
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
    let m = match std::env::var("BASE_RATIO").ok().and_then(|r| r.parse::<f64>().ok()) {
        Some(r) => ztmesh::remesh::decimate(&m, ztmesh::remesh::BaseTarget::Ratio(r)).expect("decimate"),
        None => m,
    };
    let bd: u8 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(12);
    let reps: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(20);
    // `one` or `two` times only that way (for callgrind); both by default.
    let ways: &[bool] = match args.get(4).map(String::as_str) {
        Some("one") => &[false],
        Some("two") => &[true],
        _ => &[false, true],
    };
    let grid = GridTransform::fit(&m, bd).expect("grid");
    let base = BaseMesh { positions: m.positions.iter().map(|&p| grid.quantize(p)).collect(), faces: m.faces.clone() };
    let body = cutborder::encode(&base, bd).expect("cut-border");
    // Best of `reps` for each way, alternating: the least disturbed run on a shared machine.
    let mut best = [f64::INFINITY; 2];
    for _ in 0..reps {
        for &pipeline in ways {
            let k = pipeline as usize;
            let t = std::time::Instant::now();
            std::hint::black_box(
                cutborder::decode_with(&body, base.positions.len(), base.faces.len(), bd, pipeline).unwrap(),
            );
            best[k] = best[k].min(t.elapsed().as_secs_f64());
        }
    }
    let nv = base.positions.len();
    for (name, s) in [("one thread", best[0]), ("order on a second thread", best[1])] {
        if s.is_infinite() {
            continue;
        }
        println!(
            "{nv} vertices, {name}: {:.2} ms per decode (best of the runs), {:.2} Mv/s",
            s * 1e3,
            nv as f64 / s / 1e6
        );
    }
}
