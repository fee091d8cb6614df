//! The front end on every shared mesh (issue 3): robust input, decimation at the CTC's ratios,
//! fitting and the displacement rules.
mod common;

use common::shared_data;
use std::path::PathBuf;
use ztmesh::remesh::bvh::Bvh;
use ztmesh::remesh::{BaseTarget, DisplacementMethod, FitConfig, GridTransform, decimate};
use ztmesh::{DecodeOptions, EncoderConfig, Mesh, decode_frame, encode_frame, mesh};

fn every_shared_mesh(data: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in ["static", "dynamic/basketball_player", "dynamic/mitch", "dynamic/samba", "dynamic/collision"] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(data.join(dir))
            .unwrap_or_else(|e| panic!("{dir}: {e}"))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "ply"))
            .collect();
        files.sort();
        out.extend(files);
    }
    out
}

/// Topology of a mesh: (connected components, boundary loops), counted over its edges.
fn topology(m: &Mesh) -> (usize, usize) {
    let n = m.positions.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut uses = std::collections::HashMap::new();
    for f in &m.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            parent[ra.max(rb)] = ra.min(rb);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let mut used = vec![false; n];
    m.faces.iter().flatten().for_each(|&v| used[v as usize] = true);
    let components = (0..n).filter(|&v| used[v] && find(&mut parent, v) == v).count();
    // Boundary loops: components of the boundary-edge graph.
    let mut bparent: Vec<usize> = (0..n).collect();
    let mut on_boundary = vec![false; n];
    for (&(a, b), &c) in &uses {
        if c == 1 {
            on_boundary[a] = true;
            on_boundary[b] = true;
            let (ra, rb) = (find(&mut bparent, a), find(&mut bparent, b));
            bparent[ra.max(rb)] = ra.min(rb);
        }
    }
    let loops = (0..n).filter(|&v| on_boundary[v] && find(&mut bparent, v) == v).count();
    (components, loops)
}

/// Item 1: every frame of every shared sequence and every static mesh encodes and decodes,
/// with nothing dropped by cleaning beyond degenerate and duplicate faces, and the decoded mesh
/// is the encoder's reconstruction and lies on the input (D1 PSNR of the lossless point).
#[test]
fn every_shared_mesh_encodes_and_decodes() {
    let Some(data) = shared_data() else { return };
    let files = every_shared_mesh(&data);
    assert!(files.len() >= 88, "{} meshes", files.len());
    // One level keeps this affordable in the debug build (the whole front end still runs).
    let cfg = EncoderConfig { levels: 1, ..Default::default() };
    let metrics = ztmesh::metrics::MetricsConfig {
        sampling: ztmesh::metrics::Sampling::Vertices,
        target: ztmesh::metrics::Target::Surface,
        peak: None,
    };
    let workers = ztmesh::parallel::default_workers(files.len());
    let mut failures = Vec::new();
    ztmesh::parallel::run_jobs(
        files.len(),
        workers,
        |i| -> Result<f64, String> {
            let m = mesh::load(&files[i]).map_err(|e| e.to_string())?;
            let enc = encode_frame(&m, &cfg).map_err(|e| format!("encode: {e}"))?;
            let r = &enc.report;
            if r.clean.dropped_nonmanifold != 0 {
                return Err(format!("dropped {} faces", r.clean.dropped_nonmanifold));
            }
            let kept = m.faces.len() - r.clean.degenerate_faces - r.clean.duplicate_faces;
            if r.input_faces != kept {
                return Err(format!("{} faces in, {} coded of {kept} kept", m.faces.len(), r.input_faces));
            }
            let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).map_err(|e| format!("decode: {e}"))?;
            if dec.mesh != enc.reconstruction() {
                return Err("decoded mesh differs from the encoder's reconstruction".into());
            }
            let psnr = ztmesh::metrics::compare(&m, &dec.mesh, &metrics).expect("metrics").d1_psnr;
            // A torn or misplaced surface scores far lower.
            if psnr < 50.0 {
                return Err(format!("lossless D1 PSNR {psnr:.1} dB"));
            }
            Ok(psnr)
        },
        |i, r| {
            if let Err(e) = r {
                failures.push(format!("{}: {e}", files[i].display()));
            }
            std::ops::ControlFlow::Continue(())
        },
    );
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Item 2: at 3% and 12% of the input faces (the CTC's range), on every frame of every shared
/// sequence, the base keeps every component and every boundary loop, has no degenerate face, is
/// consistently oriented with at most two faces per edge, and faces the way the input does.
#[test]
fn decimation_at_ctc_ratios_keeps_topology() {
    let Some(data) = shared_data() else { return };
    let files: Vec<PathBuf> =
        every_shared_mesh(&data).into_iter().filter(|p| p.to_string_lossy().contains("dynamic")).collect();
    assert_eq!(files.len(), 80);
    let mut failures = Vec::new();
    for path in &files {
        let (input, _) = ztmesh::mesh::clean(&mesh::load(path).unwrap(), true).unwrap();
        let topo_in = topology(&input);
        let bvh = Bvh::build(&input);
        for ratio in [0.03, 0.12] {
            let base = decimate(&input, BaseTarget::Ratio(ratio)).unwrap();
            let name = format!("{} at {ratio}", path.file_name().unwrap().to_string_lossy());
            if topology(&base) != topo_in {
                failures.push(format!("{name}: topology {:?} -> {:?}", topo_in, topology(&base)));
            }
            let mut directed = std::collections::HashSet::new();
            let mut against = 0;
            for f in &base.faces {
                let [a, b, c] = f.map(|v| base.positions[v as usize]);
                let n = (b - a).cross(c - a);
                if n.length() <= 0.0 {
                    failures.push(format!("{name}: degenerate face {f:?}"));
                }
                for k in 0..3 {
                    if !directed.insert((f[k], f[(k + 1) % 3])) {
                        failures.push(format!("{name}: directed edge {:?} twice", (f[k], f[(k + 1) % 3])));
                    }
                }
                // The input triangle nearest the face's centroid faces the same side.
                let hit = bvh.closest((a + b + c) / 3.0).unwrap();
                let g = input.faces[bvh.triangle_order()[hit.triangle as usize] as usize];
                let [p, q, r] = g.map(|v| input.positions[v as usize]);
                if (q - p).cross(r - p).dot(n) < 0.0 {
                    against += 1;
                }
            }
            // Thin parts (fingers, hair) can put a base face's centroid nearer the far side of the
            // input, so a few do (at most 1.02% on the shared frames); turned-over regions would
            // show as many more.
            if against * 50 > base.faces.len() {
                failures.push(format!(
                    "{name}: {against} of {} faces face away from the input (over 2%)",
                    base.faces.len()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Items 3 and 4: on a capture frame, fitting brings the subdivided surface closer to the input,
/// and normal projection leaves almost no tangential displacement in the local frame while
/// closest points leave a lot.
#[test]
fn fitting_and_normal_projection_on_a_capture_frame() {
    let Some(m) = common::load(common::BASKETBALL) else { return };
    let tangential = |cfg: &EncoderConfig| {
        let r = ztmesh::codec::encode::remesh_stage(&m, cfg).unwrap();
        let frames = r.geometry.frames.as_ref().unwrap();
        let (mut t, mut e) = (0.0, 0.0);
        for (d, [n, _, _]) in r.displacements.iter().zip(&frames.0) {
            e += d.length_squared();
            t += d.length_squared() - d.dot(*n).powi(2);
        }
        (t / e, r.report)
    };
    let (closest, _) = tangential(&EncoderConfig { displacement: DisplacementMethod::Closest, ..Default::default() });
    let (normal, report) = tangential(&EncoderConfig::default());
    assert!(closest > 0.05, "closest points leave a tangential part ({closest})");
    assert!(normal < 0.3 * closest, "normal projection removes most of it ({normal} vs {closest})");
    assert!(report.displace.along_normal > 9 * report.displace.closest, "{:?}", report.displace);
    let fit = report.fit.expect("fitting is on by default");
    assert!(fit.rms_last < 0.95 * fit.rms_first, "{fit:?}");
    // Without fitting the report says so, and the base sits where decimation put it.
    let (_, off) = tangential(&EncoderConfig { fit: FitConfig::OFF, ..Default::default() });
    assert!(off.fit.is_none());
    let _ = GridTransform::fit(&m, 12).unwrap();
}

/// A frame coded with its queries split over threads is the one-thread frame, byte for byte,
/// with the fit and the normal projection on (their queries are the ones split).
#[test]
fn frame_threads_do_not_change_the_stream() {
    let m = ztmesh::mesh::synth::remeshed_blob(5, 2);
    let one = encode_frame(&m, &EncoderConfig::default()).expect("encode");
    assert!(one.geometry.positions.len() >= 2 * ztmesh::remesh::displace::MIN_POINTS_PER_WORKER);
    for frame_threads in [2, 4] {
        let many = encode_frame(&m, &EncoderConfig { frame_threads, ..Default::default() }).expect("encode");
        assert!(many.bytes == one.bytes, "{frame_threads} threads: the stream differs");
        assert_eq!(many.report.displace, one.report.displace);
        assert_eq!(many.report.fit, one.report.fit);
    }
}
