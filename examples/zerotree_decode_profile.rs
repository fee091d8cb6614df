//! Decodes one frame's zerotree passes repeatedly, for profiling: `perf record` on this.
//! `cargo run --release --example zerotree_decode_profile -- MESH.ply [LEVELS] [REPS]`
use ztmesh::codec::analyze;
use ztmesh::zerotree::{ZerotreeDecoder, ZerotreeEncoder};
use ztmesh::{EncoderConfig, mesh};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: zerotree_decode_profile MESH [LEVELS (3)] [REPS (50)]");
        std::process::exit(2);
    };
    let m = mesh::load(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
    let levels: u8 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(3);
    let reps: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(50);
    let cfg = EncoderConfig { levels, ..Default::default() };
    let a = analyze(&m, &cfg).expect("analyze");
    let tree = &a.geometry.tree;
    let n0 = a.geometry.hierarchy.base_vertices();
    let mut zt = ZerotreeEncoder::new(tree, &a.coefficients, n0, a.header.profile);
    let mut units = Vec::new();
    while let Some((u, _)) = zt.encode_pass() {
        units.push(u);
    }
    let plans = zt.plans().to_vec();
    // Best of `reps`: the least disturbed run on a shared machine.
    let mut s = f64::INFINITY;
    let mut symbols = 0u64;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let mut zt = ZerotreeDecoder::new(tree, &plans, n0, a.header.profile);
        symbols = 0;
        for u in &units {
            for st in zt.decode_pass(u).expect("decode pass") {
                symbols += st.symbols.iter().map(|&c| c as u64).sum::<u64>();
            }
        }
        std::hint::black_box(&zt);
        s = s.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{symbols} symbols, {:.3} ms per decode (best of the runs), {:.1} Msym/s",
        s * 1e3,
        symbols as f64 / s / 1e6
    );
}
