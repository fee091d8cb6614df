//! Procedural meshes that the repository generates, so demos and tests run anywhere.
//!
//! [`blob`] is a closed genus-0 surface: an icosphere refined `detail` times, pushed radially by
//! a sum of low-frequency waves whose phase moves with time `t`, so consecutive `t` give an
//! animated surface. [`remeshed_blob`] also rotates the sampling pattern per frame, so that no
//! vertex position repeats between frames (connectivity is that of the icosphere).

use super::Mesh;
use glam::DVec3;
use std::collections::HashMap;

/// An icosphere with `detail` rounds of 1-to-4 splitting: 20·4^detail faces.
pub fn icosphere(detail: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..detail {
        let mut mids: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mids.entry(key).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) * 0.5).normalize());
                (pos.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (mid(a, b, &mut pos), mid(b, c, &mut pos), mid(c, a, &mut pos));
            next.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        faces = next;
    }
    Mesh::new(pos, faces)
}

/// Radial displacement of the unit sphere at direction `n` and time `t`.
fn bumps(n: DVec3, t: f64) -> f64 {
    1.0 + 0.12 * (3.0 * n.x + 1.3 * t).sin() * (2.0 * n.y - 0.7 * t).cos()
        + 0.06 * (7.0 * n.z + 2.1 * t).sin()
        + 0.025 * (13.0 * n.x + 11.0 * n.y - 5.0 * n.z + 3.0 * t).sin()
}

/// The animated blob at time `t` on a fixed triangulation (20·4^detail faces).
pub fn blob(detail: u32, t: f64) -> Mesh {
    let mut m = icosphere(detail);
    for p in &mut m.positions {
        *p *= bumps(*p, t);
    }
    m
}

/// The blob at frame `frame`, sampled by an icosphere rotated by a frame-dependent angle, so the
/// vertices land on different surface points every frame.
pub fn remeshed_blob(detail: u32, frame: u32) -> Mesh {
    let mut m = icosphere(detail);
    let angle = 0.37 * frame as f64;
    let rot = glam::DMat3::from_axis_angle(DVec3::new(0.3, 1.0, 0.2).normalize(), angle);
    let t = frame as f64 / 10.0;
    for p in &mut m.positions {
        let q = rot * *p;
        *p = q * bumps(q, t);
    }
    m
}
