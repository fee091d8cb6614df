//! Mesh I/O: every reader and writer round-trips, and broken files name the file and the place.
//! What `mesh::to_bytes` writes in each format reads back as the same mesh, for any mesh
//! (positions exactly where the format holds float64 or decimals, rounded once to float32 where
//! it holds float32), and a coordinate beyond float32's range is neither written as an infinity
//! nor silently lost.

mod common;

use glam::DVec3;
use proptest::prelude::*;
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

/// What a format holds of a coordinate.
fn stored(format: MeshFormat, wide: bool, c: f64) -> f64 {
    match format {
        MeshFormat::Obj => c,
        MeshFormat::Ply if wide => c,
        _ => c as f32 as f64,
    }
}

fn check_round_trip(m: &Mesh) -> Result<(), TestCaseError> {
    let wide = !mesh::fits_f32(m);
    for format in [MeshFormat::Obj, MeshFormat::Ply, MeshFormat::Glb] {
        if format == MeshFormat::Glb && wide {
            continue;
        }
        let back = mesh::parse(&mesh::to_bytes(m, format), format)
            .map_err(|e| TestCaseError::fail(format!("{format:?}: {e:?}")))?;
        prop_assert_eq!(&back.faces, &m.faces, "{:?}", format);
        // Equal as numbers: the glTF reader applies the node's transform, so −0 reads back as 0.
        let want: Vec<[f64; 3]> = m.positions.iter().map(|p| p.to_array().map(|c| stored(format, wide, c))).collect();
        let got: Vec<[f64; 3]> = back.positions.iter().map(|p| p.to_array()).collect();
        prop_assert_eq!(got, want, "{:?}", format);
    }
    // ASCII PLY holds decimals.
    let back = mesh::parse(&ply::write(m, ply::Encoding::Ascii), MeshFormat::Ply).unwrap();
    prop_assert_eq!(&back.positions, &m.positions);
    Ok(())
}

/// A coordinate of any sign and magnitude a double holds, or a plain one.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e4f64..1e4,
        1 => (any::<bool>(), -300i32..300, 1.0f64..10.0).prop_map(|(neg, e, m)| {
            let v = m * 10f64.powi(e);
            if neg { -v } else { v }
        }),
        1 => Just(0.0),
        1 => Just(-0.0),
    ]
}

fn any_mesh() -> impl Strategy<Value = Mesh> {
    (1usize..40).prop_flat_map(|n| {
        (
            prop::collection::vec((coordinate(), coordinate(), coordinate()), n),
            prop::collection::vec(prop::array::uniform3(0..n as u32), 0..60),
        )
            .prop_map(|(p, f)| Mesh::new(p.into_iter().map(|(x, y, z)| DVec3::new(x, y, z)).collect(), f))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Every writer's output reads back as its mesh, in every format.
    #[test]
    fn what_a_writer_writes_its_reader_reads_back(m in any_mesh()) {
        check_round_trip(&m)?;
    }
}

/// A coordinate beyond float32's range: binary PLY stores float64 and reads back exactly
/// (float32 would have made it an infinity); glTF, whose positions are float32, is refused by
/// `mesh::save` with a message that says what to write instead. A mesh within range still gets
/// float32 PLY coordinates (12 bytes a vertex).
#[test]
fn coordinates_beyond_float32_are_kept_or_refused() {
    let huge = Mesh::new(vec![DVec3::ZERO, DVec3::new(1e300, 0.0, 0.0), DVec3::new(0.0, -4e38, 1.0)], vec![[0, 1, 2]]);
    assert!(!mesh::fits_f32(&huge));
    check_round_trip(&huge).unwrap();
    let bytes = mesh::to_bytes(&huge, MeshFormat::Ply);
    assert!(String::from_utf8_lossy(&bytes).contains("property double x"));
    let glb = tmp("huge.glb");
    let err = mesh::save(&huge, &glb).unwrap_err().to_string();
    assert!(err.contains("huge.glb") && err.contains("float32") && err.contains(".ply"), "{err}");
    assert!(!glb.exists(), "nothing is written");
    mesh::save(&huge, &tmp("huge.ply")).unwrap();
    assert_eq!(mesh::load(&tmp("huge.ply")).unwrap().positions, huge.positions);

    let plain = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::new(0.0, 3.4e38, 0.0)], vec![[0, 1, 2]]);
    assert!(mesh::fits_f32(&plain));
    let bytes = mesh::to_bytes(&plain, MeshFormat::Ply);
    assert!(String::from_utf8_lossy(&bytes).contains("property float x"));
    check_round_trip(&plain).unwrap();
}

/// Accessors of no elements: a mesh with vertices and no faces, and one with nothing at all,
/// read back as written from GLB. (The glTF crate's reader computes an accessor's end from
/// `count − 1` strides, which underflowed on an empty index list: a panic with debug
/// assertions, as `cargo test` builds, found by the proptest above in CI.)
#[test]
fn empty_accessors_read_back_from_glb() {
    for m in [Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![]), Mesh::new(vec![], vec![])] {
        let back = mesh::parse(&mesh::to_bytes(&m, MeshFormat::Glb), MeshFormat::Glb).unwrap();
        assert_eq!(back, m);
    }
}
