//! The metrics on cases whose answer is known in closed form: identical meshes, a translated
//! plane, a scaled sphere; in both grid / nearest-sample and exact-surface modes.

use glam::DVec3;
use ztmesh::Mesh;
use ztmesh::mesh::synth;
use ztmesh::metrics::{MetricsConfig, PSNR_CLIP, Sampling, Target, compare, compare_with, psnr};

/// A square grid of `n × n` quads over [0, 1]² at height z.
fn plane(n: u32, z: f64) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            m.positions.push(DVec3::new(i as f64 / n as f64, j as f64 / n as f64, z));
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            m.faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            m.faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

fn configs() -> [MetricsConfig; 3] {
    [
        MetricsConfig::default(),
        MetricsConfig { target: Target::Surface, ..Default::default() },
        MetricsConfig { sampling: Sampling::Vertices, target: Target::Surface, peak: None },
    ]
}

#[test]
fn identical_meshes_have_zero_error() {
    let m = synth::blob(3, 0.4);
    for cfg in configs() {
        let r = compare(&m, &m, &cfg).expect("metrics");
        // Exact closest points carry rounding (~1e-33); grid samples coincide exactly.
        assert!(r.d1_mse < 1e-24, "{cfg:?}: {}", r.d1_mse);
        assert!(r.d2_mse < 1e-24);
        assert!(r.hausdorff < 1e-12);
        assert_eq!(r.d1_psnr, PSNR_CLIP);
        assert!(r.a_to_b.samples > 500, "{cfg:?}: {} samples", r.a_to_b.samples);
    }
}

#[test]
fn translated_plane_has_the_translation_as_error() {
    // Moved along its normal by d: every point is exactly d from the other surface, and grid
    // samples of the two planes lie on the same rays, so the nearest sample is d away too.
    let d = 0.0005;
    let (a, b) = (plane(20, 0.0), plane(20, d));
    for cfg in configs() {
        let r = compare(&a, &b, &cfg).expect("metrics");
        let want = psnr(d * d, 1.0);
        assert!((r.d1_mse - d * d).abs() < 1e-15, "{cfg:?}: {}", r.d1_mse);
        assert!((r.d2_mse - d * d).abs() < 1e-15, "{cfg:?}: D2 {}", r.d2_mse);
        assert!((r.d1_psnr - want).abs() < 1e-6, "{cfg:?}: {} vs {want}", r.d1_psnr);
        assert!((r.hausdorff - d).abs() < 1e-12);
        assert_eq!(r.peak, 1.0, "p is the reference's largest bounding-box side");
    }
    // Sideways within the plane the surfaces coincide: D2 (point-to-plane) sees no error.
    let mut c = plane(20, 0.0);
    for p in &mut c.positions {
        p.x += 0.01;
    }
    let r = compare(&a, &c, &MetricsConfig { target: Target::Surface, ..Default::default() }).expect("metrics");
    assert!(r.d2_mse < 1e-20, "{}", r.d2_mse);
}

#[test]
fn scaled_sphere_error_is_the_radius_difference() {
    // Unit sphere against the same sphere scaled by 1.01: distance 0.01 everywhere, up to the
    // tessellation's sag (detail 6: about 5e-5, 0.5% of 0.01).
    let a = synth::icosphere(6);
    let mut b = a.clone();
    for p in &mut b.positions {
        *p *= 1.01;
    }
    let want = psnr(0.01f64.powi(2), 2.0);
    for (cfg, tol) in [(configs()[1], 0.05), (configs()[2], 0.05), (configs()[0], 0.3)] {
        let r = compare(&a, &b, &cfg).expect("metrics");
        assert!((r.d1_psnr - want).abs() < tol, "{cfg:?}: D1 {} vs {want}", r.d1_psnr);
        assert!((r.d2_psnr - want).abs() < tol + 0.05, "{cfg:?}: D2 {} vs {want}", r.d2_psnr);
        assert!((r.hausdorff - 0.01).abs() < 0.002, "{cfg:?}: {}", r.hausdorff);
    }
}

#[test]
fn worse_direction_wins() {
    // B covers only half of A: B→A is exact, A→B sees the missing half.
    let a = plane(20, 0.0);
    let mut half = plane(20, 0.0);
    half.faces.truncate(half.faces.len() / 2);
    let r = compare(&a, &half, &MetricsConfig { target: Target::Surface, ..Default::default() }).expect("metrics");
    assert!(r.b_to_a.d1_mse < 1e-20);
    assert!(r.a_to_b.d1_mse > 1e-3);
    assert_eq!(r.d1_mse, r.a_to_b.d1_mse);
    assert!((r.hausdorff - 0.5).abs() < 0.03, "{}", r.hausdorff);
}

/// Where a metric would mean nothing it is an error, never a perfect score: a distorted mesh
/// collapsed to a point (no grid samples: it once scored 99.99 dB), one with no faces, a
/// bounding box beyond what a double holds, and a reference with no extent and no peak given.
#[test]
fn meaningless_comparisons_are_errors() {
    let a = plane(4, 0.0);
    let mut point = a.clone();
    point.positions.iter_mut().for_each(|p| *p = DVec3::splat(0.5));
    let mut no_faces = a.clone();
    no_faces.faces.clear();
    let mut huge = a.clone();
    huge.positions[0].x = -1e308;
    huge.positions[1].x = 1e308;
    let cfg = MetricsConfig::default();
    for (b, want) in [(&point, "no grid samples"), (&no_faces, "no faces"), (&huge, "not finite")] {
        let e = compare(&a, b, &cfg).expect_err(want).to_string();
        assert!(e.contains("distorted") && e.contains(want), "{e}");
    }
    let e = compare(&point, &a, &cfg).expect_err("a point as reference").to_string();
    assert!(e.contains("peak"), "{e}");
    // With a peak given, the point (0.5, 0.5, 0.5) as reference is measured: the plane's 5 × 5
    // vertices are on average 0.125 + 0.125 + 0.25 (squared) from it, its corners √0.75.
    let r = compare(&point, &a, &MetricsConfig { peak: Some(1.0), sampling: Sampling::Vertices, ..cfg }).unwrap();
    assert!((r.b_to_a.d1_mse - 0.5).abs() < 1e-12 && (r.hausdorff - 0.75f64.sqrt()).abs() < 1e-12, "{r:?}");
    assert!((r.d1_psnr - psnr(0.5, 1.0)).abs() < 1e-9, "{r:?}");
}

/// The two-thread comparison is the one-thread comparison, bit for bit, in every mode: each
/// direction's numbers stay with their direction (the two meshes differ, and so do their
/// directions), and its errors are the same errors.
#[test]
fn threaded_compare_is_the_serial_one() {
    // A blob against the same blob shrunk by 1% and moved a little (a distorted copy), and
    // sampled more coarsely than the default (the test's time).
    let a = synth::blob(3, 0.4);
    let mut b = a.clone();
    for p in &mut b.positions {
        *p = *p * 0.99 + DVec3::new(0.002, -0.001, 0.003);
    }
    let coarse = |cfg: MetricsConfig| match cfg.sampling {
        Sampling::Grid(_) => MetricsConfig { sampling: Sampling::Grid(256), ..cfg },
        Sampling::Vertices => cfg,
    };
    for cfg in configs().map(coarse) {
        let one = compare_with(&a, &b, &cfg, 1).expect("metrics");
        let two = compare_with(&a, &b, &cfg, 2).expect("metrics");
        assert_eq!(one, two, "{cfg:?}");
        assert_eq!(one, compare(&a, &b, &cfg).expect("metrics"));
        assert_ne!(one.a_to_b, one.b_to_a, "{cfg:?}: the directions should differ");
    }
    let mut point = a.clone();
    point.positions.iter_mut().for_each(|p| *p = DVec3::splat(0.1));
    let cfg = MetricsConfig::default();
    let (e1, e2) = (compare_with(&a, &point, &cfg, 1).unwrap_err(), compare_with(&a, &point, &cfg, 2).unwrap_err());
    assert_eq!(e1.to_string(), e2.to_string());
    assert!(e2.to_string().contains("distorted"), "{e2}");
}

/// A sequence's figures are the CTC's: the mean of the frames' PSNRs (not the PSNR of their
/// pooled MSE), the largest Hausdorff distance, and the first frame with the lowest D1.
#[test]
fn sequence_figures_average_the_frames_psnrs() {
    use ztmesh::metrics::{Metrics, SequenceMetrics};
    assert_eq!(SequenceMetrics::of(&[]), None);
    let frame = |d1: f64, d2: f64, h: f64| Metrics { d1_psnr: d1, d2_psnr: d2, hausdorff: h, ..Default::default() };
    let s = SequenceMetrics::of(&[
        frame(60.0, 70.0, 0.5),
        frame(50.0, 64.0, 2.0),
        frame(70.0, 76.0, 1.0),
        frame(50.0, 62.0, 0.1),
    ])
    .expect("four frames");
    assert_eq!(s.frames, 4);
    assert_eq!(s.d1_psnr, 57.5);
    assert_eq!(s.d2_psnr, 68.0);
    assert_eq!(s.hausdorff, 2.0);
    assert_eq!(s.worst_d1, 1, "the first of the two 50 dB frames");
    let one = SequenceMetrics::of(&[frame(40.0, 41.0, 3.0)]).expect("one frame");
    assert_eq!((one.d1_psnr, one.d2_psnr, one.hausdorff, one.worst_d1), (40.0, 41.0, 3.0, 0));
}

/// A non-finite vertex that no face uses is no part of the surface (and `encode` drops it):
/// the comparison is the one without it, bit for bit, in every mode. It made the bounding box
/// non-finite and the comparison an error before. A face's non-finite vertex is an error: the
/// bounding box passed over a NaN, and its face was sampled as if it were not there.
#[test]
fn stray_non_finite_vertices_are_not_part_of_the_surface() {
    let m = synth::blob(3, 0.4);
    let moved = Mesh { positions: m.positions.iter().map(|p| *p * 1.01).collect(), faces: m.faces.clone() };
    let mut stray = moved.clone();
    // At the front, so that every face's indices move down by one.
    stray.positions.insert(0, DVec3::new(f64::NAN, 0.0, f64::INFINITY));
    stray.faces.iter_mut().for_each(|f| *f = f.map(|v| v + 1));
    let grid = |target| MetricsConfig { sampling: Sampling::Grid(256), target, peak: None };
    let vertices = MetricsConfig { sampling: Sampling::Vertices, target: Target::Surface, peak: None };
    for cfg in [grid(Target::NearestSample), grid(Target::Surface), vertices] {
        let want = compare(&m, &moved, &cfg).expect("metrics");
        assert_eq!(compare(&m, &stray, &cfg).expect("a stray NaN vertex"), want, "{cfg:?}");
        let mut reference = m.clone();
        reference.positions.push(DVec3::splat(f64::NAN));
        assert_eq!(compare(&reference, &moved, &cfg).expect("a stray NaN vertex"), want, "{cfg:?}");
    }
    let mut used = moved.clone();
    used.positions[used.faces[0][0] as usize].x = f64::NAN;
    for cfg in [grid(Target::NearestSample), vertices] {
        let e = compare(&m, &used, &cfg).expect_err("a face's NaN vertex").to_string();
        assert!(e.contains("non-finite"), "{e}");
    }
}
