//! Front-end stage times for one mesh, best of N runs each, for profiling and for comparing
//! variants within one run: `cargo run --release --example frontend_profile -- MESH [N]`.
use std::time::Instant;
use ztmesh::EncoderConfig;
use ztmesh::codec::encode::{remesh_stage, wavelet_stage};
use ztmesh::remesh::bvh::Bvh;

fn best<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = None;
    let mut best = f64::INFINITY;
    for _ in 0..n {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        out = Some(r);
    }
    (best, out.expect("n >= 1"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: frontend_profile MESH [RUNS (5)]");
        std::process::exit(2);
    };
    let m = ztmesh::mesh::load(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
    let n: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5);
    let cfg = EncoderConfig::default();
    let (t_clean, (clean, _)) = best(n, || ztmesh::mesh::clean(&m, true).expect("clean"));
    let (t_remesh, r) = best(n, || remesh_stage(&m, &cfg).expect("remesh"));
    let grid = ztmesh::remesh::GridTransform::fit(&clean, cfg.bitdepth).expect("grid");
    let surface = grid.mesh_to_grid(&clean);
    let points = &r.geometry.positions;
    let (t_bvh, bvh) = best(n, || Bvh::build(&surface));
    let (t_plain, _) = best(n, || points.iter().filter_map(|&p| bvh.closest(p)).count());
    let (t_hinted, _) = best(n, || {
        let mut hint = None;
        points
            .iter()
            .filter_map(|&p| {
                let c = bvh.closest_hinted(p, hint);
                hint = c.map(|c| c.triangle);
                c
            })
            .count()
    });
    let (t_decimate, base) = best(n, || ztmesh::remesh::decimate(&clean, cfg.base).expect("decimate"));
    let base_grid: Vec<_> = base.positions.iter().map(|&p| grid.to_grid(p)).collect();
    let (t_fit, _) = best(n, || {
        ztmesh::remesh::fit::fit_base(&base_grid, &base.faces, cfg.levels, &bvh, cfg.fit, cfg.frame_threads)
            .expect("fit")
    });
    let normals: Vec<_> = match &r.geometry.frames {
        Some(f) => f.0.iter().map(|b| b[0]).collect(),
        None => vec![glam::DVec3::ZERO; points.len()],
    };
    let (t_displace, _) =
        best(n, || ztmesh::remesh::displace::displacements(&bvh, points, Some(&normals), cfg.displacement));
    let (t_wavelet, _) = best(n, || wavelet_stage(r.clone(), &cfg).expect("wavelet"));
    println!("| stage | ms (best of {n}) |\n|---|---:|");
    for (name, t) in [
        ("clean", t_clean),
        ("remesh stage (all)", t_remesh),
        ("  decimate", t_decimate),
        ("  BVH build", t_bvh),
        ("  fit", t_fit),
        (&format!("  displacements x{} ({})", points.len(), cfg.displacement.name()), t_displace),
        (&format!("  closest point x{} (no hint)", points.len()), t_plain),
        ("  closest point (previous answer as hint)", t_hinted),
        ("wavelet stage", t_wavelet),
    ] {
        println!("| {name} | {t:.1} |");
    }
}
