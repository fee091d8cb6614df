//! Displacement coordinates: global x/y/z, or V-DMC's local normal/tangent/bitangent frame
//! (spec §9.7).
//!
//! The local frame at each subdivided vertex is computed on the fully subdivided base mesh
//! *before* displacement, which the decoder has too:
//! - `n` is the normalised sum of the unnormalised normals of the vertex's faces;
//! - `t = normalize(e − (n·e)·n)`, `e` the coordinate axis with the smallest `|n·e|` (ties go to
//!   x, then y);
//! - `b = n × t`.
//!
//! The coded vector is `(d·n, d·t, d·b)`. In 1-D mode ([`DisplacementFrame::Normal`]) only `d·n`
//! is coded. A vertex whose normal sum vanishes uses the global axes.

use glam::DVec3;

/// Which coordinates the displacements are coded in. Default: [`DisplacementFrame::Local`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DisplacementFrame {
    /// Global x, y, z: three components.
    Global,
    /// Local normal, tangent, bitangent: three components.
    #[default]
    Local,
    /// V-DMC's 1-D mode: the normal component only.
    Normal,
}

impl DisplacementFrame {
    /// How many components are coded.
    pub fn components(self) -> usize {
        match self {
            DisplacementFrame::Normal => 1,
            _ => 3,
        }
    }

    /// The `frame_mode` code (spec §8.1).
    pub fn code(self) -> u8 {
        match self {
            DisplacementFrame::Global => 0,
            DisplacementFrame::Local => 1,
            DisplacementFrame::Normal => 2,
        }
    }

    /// The mode of a `frame_mode` code, `None` for a reserved one.
    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            0 => DisplacementFrame::Global,
            1 => DisplacementFrame::Local,
            2 => DisplacementFrame::Normal,
            _ => return None,
        })
    }
}

/// Per-vertex orthonormal frames `[n, t, b]`.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalFrames(pub Vec<[DVec3; 3]>);

impl LocalFrames {
    /// The frames of a mesh given by positions and triangles.
    pub fn compute(positions: &[DVec3], faces: &[[u32; 3]]) -> LocalFrames {
        let mut normals = vec![DVec3::ZERO; positions.len()];
        for f in faces {
            let [a, b, c] = f.map(|v| positions[v as usize]);
            let n = (b - a).cross(c - a);
            for &v in f {
                normals[v as usize] += n;
            }
        }
        LocalFrames(normals.into_iter().map(frame_of).collect())
    }

    /// Expresses displacements in the frame's coordinates (in place).
    pub fn to_local(&self, mode: DisplacementFrame, d: &mut [DVec3]) {
        match mode {
            DisplacementFrame::Global => {}
            DisplacementFrame::Local => {
                for (x, [n, t, b]) in d.iter_mut().zip(&self.0) {
                    *x = DVec3::new(x.dot(*n), x.dot(*t), x.dot(*b));
                }
            }
            DisplacementFrame::Normal => {
                for (x, [n, _, _]) in d.iter_mut().zip(&self.0) {
                    *x = DVec3::new(x.dot(*n), 0.0, 0.0);
                }
            }
        }
    }

    /// Back to global coordinates (in place); the inverse of [`Self::to_local`].
    pub fn to_global(&self, mode: DisplacementFrame, d: &mut [DVec3]) {
        match mode {
            DisplacementFrame::Global => {}
            DisplacementFrame::Local => {
                for (x, [n, t, b]) in d.iter_mut().zip(&self.0) {
                    *x = *n * x.x + *t * x.y + *b * x.z;
                }
            }
            DisplacementFrame::Normal => {
                for (x, [n, _, _]) in d.iter_mut().zip(&self.0) {
                    *x = *n * x.x;
                }
            }
        }
    }
}

fn frame_of(sum: DVec3) -> [DVec3; 3] {
    let len = sum.length();
    if len <= 0.0 || !len.is_finite() {
        return [DVec3::X, DVec3::Y, DVec3::Z];
    }
    let n = sum / len;
    let a = n.abs();
    let e = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let t = (e - n * n.dot(e)).normalize();
    let b = n.cross(t);
    [n, t, b]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_frame_is_orthonormal_and_invertible() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.3, 0.2, 1.0)];
        let f = vec![[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]];
        let frames = LocalFrames::compute(&p, &f);
        for [n, t, b] in &frames.0 {
            assert!((n.length() - 1.0).abs() < 1e-12 && n.dot(*t).abs() < 1e-12 && n.dot(*b).abs() < 1e-12);
            assert!((n.cross(*t) - *b).length() < 1e-12);
        }
        let orig = vec![DVec3::new(1.0, -2.0, 0.5); 4];
        let mut d = orig.clone();
        frames.to_local(DisplacementFrame::Local, &mut d);
        frames.to_global(DisplacementFrame::Local, &mut d);
        for (a, b) in d.iter().zip(&orig) {
            assert!((*a - *b).length() < 1e-12);
        }
    }

    #[test]
    fn verify_tangent_axis_choice() {
        // n = z: smallest |n·e| ties between x and y, and goes to x.
        let [n, t, b] = frame_of(DVec3::Z * 3.0);
        assert_eq!((n, t, b), (DVec3::Z, DVec3::X, DVec3::Y));
    }
}
