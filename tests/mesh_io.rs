//! Mesh I/O: every reader and writer round-trips, and broken files name the file and the place.

mod common;

use ztmesh::Error;
use ztmesh::mesh::{self, Mesh, MeshFormat, ply, synth};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ztmesh-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn all_formats_round_trip_through_files() {
    // f32-exact coordinates so the binary PLY and GLB (float32) round-trip exactly too.
    let mut m = synth::blob(2, 0.5);
    for p in &mut m.positions {
        *p = p.as_vec3().as_dvec3();
    }
    for name in ["a.obj", "a.ply", "a.glb"] {
        let p = tmp(name);
        mesh::save(&m, &p).unwrap();
        assert_eq!(mesh::load(&p).unwrap(), m, "{name}");
    }
    for enc in [ply::Encoding::Ascii, ply::Encoding::BinaryBigEndian, ply::Encoding::BinaryLittleEndian] {
        let p = tmp("b.ply");
        std::fs::write(&p, ply::write(&m, enc)).unwrap();
        assert_eq!(mesh::load(&p).unwrap(), m, "{enc:?}");
    }
}

#[test]
fn obj_keeps_f64_exactly() {
    let m = Mesh::new(
        vec![glam::DVec3::new(0.1, 1e-300, -123456.78901234567), glam::DVec3::X, glam::DVec3::Y],
        vec![[0, 1, 2]],
    );
    let p = tmp("exact.obj");
    mesh::save(&m, &p).unwrap();
    assert_eq!(mesh::load(&p).unwrap(), m);
}

fn format_error(path: &std::path::Path) -> (String, String) {
    match mesh::load(path) {
        Err(Error::Format { path: p, at, what }) => {
            assert_eq!(p, path, "the error names the file");
            (at, what)
        }
        other => panic!("expected a format error, got {other:?}"),
    }
}

#[test]
fn broken_files_name_file_and_place() {
    let m = synth::blob(1, 0.0);
    let p = tmp("trunc.ply");
    let bytes = ply::write(&m, ply::Encoding::BinaryLittleEndian);
    std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
    let (at, what) = format_error(&p);
    assert!(at.starts_with("byte "), "{at}");
    assert!(what.contains("end of file"), "{what}");

    let p = tmp("bad.obj");
    std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n").unwrap();
    assert_eq!(format_error(&p).0, "line 4");

    let p = tmp("bad.glb");
    std::fs::write(&p, b"glTF\x02\x00\x00\x00garbage").unwrap();
    assert!(format_error(&p).1.starts_with("gltf:"));

    let p = tmp("empty.ply");
    std::fs::write(&p, b"").unwrap();
    assert!(format_error(&p).1.contains("magic"));

    let p = tmp("mesh.xyz");
    std::fs::write(&p, b"").unwrap();
    assert!(matches!(mesh::load(&p), Err(Error::Format { .. })));
}

#[test]
fn shared_meshes_all_load() {
    let Some(root) = common::shared_data() else { return };
    let mut n = 0;
    for dir in ["static", "dynamic/basketball_player", "dynamic/mitch", "dynamic/samba", "dynamic/collision"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if MeshFormat::from_path(&p) == Some(MeshFormat::Ply) {
                let m = mesh::load(&p).unwrap();
                assert!(!m.faces.is_empty(), "{}", p.display());
                n += 1;
            }
        }
    }
    assert!(n >= 8 + 10 + 10 + 30 + 30, "{n} meshes");
}

#[test]
fn capture_cleaning_resolves_nonmanifold_edges() {
    let Some(m) = common::load(common::MITCH) else { return };
    let (c, r) = mesh::clean(&m, true).unwrap();
    assert!(r.welded > 1000, "{r}");
    assert!(r.degenerate_faces > 0, "{r}");
    let mut uses = std::collections::HashMap::new();
    for f in &c.faces {
        for k in 0..3 {
            let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
            *uses.entry((a, b)).or_insert(0) += 1;
        }
    }
    assert!(uses.values().all(|&n| n <= 2), "an edge still bounds 3 faces");
    assert_eq!(r.dropped_nonmanifold, 0, "resolved by splitting, not dropping");
}
