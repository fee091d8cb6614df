//! A small software rasterizer for headless renders of decoded meshes (the paper's Fig. 12).
//!
//! Perspective camera, depth buffer, smooth shading from area-weighted vertex normals, two
//! lights, 2×2 supersampling. No GPU, no windowing system: the output is an RGB buffer and a
//! PNG file. The camera is fixed by the caller so that renders of the same frame after 1, 2, 3…
//! passes line up pixel for pixel.

use crate::mesh::Mesh;
use glam::DVec3;

/// An 8-bit RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The pixels, 3 bytes each, row by row from the top.
    pub rgb: Vec<u8>,
}

impl Image {
    /// An image of one colour.
    pub fn filled(width: u32, height: u32, color: [u8; 3]) -> Image {
        Image { width, height, rgb: color.repeat(width as usize * height as usize) }
    }

    /// The colour at (x, y), (0, 0) at the top left; panics outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Copies `src` with its top-left corner at (x, y), clipped to this image.
    pub fn blit(&mut self, src: &Image, x: u32, y: u32) {
        for row in 0..src.height.min(self.height.saturating_sub(y)) {
            let n = src.width.min(self.width.saturating_sub(x)) as usize * 3;
            let d = ((y + row) as usize * self.width as usize + x as usize) * 3;
            let s = row as usize * src.width as usize * 3;
            self.rgb[d..d + n].copy_from_slice(&src.rgb[s..s + n]);
        }
    }
}

/// Encodes an image as an 8-bit RGB PNG.
pub fn encode_png(img: &Image) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, img.width, img.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| format!("png: {e}"))?;
    w.write_image_data(&img.rgb).map_err(|e| format!("png: {e}"))?;
    w.finish().map_err(|e| format!("png: {e}"))?;
    Ok(out)
}

/// A perspective camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Where the camera is.
    pub eye: DVec3,
    /// The point it looks at.
    pub target: DVec3,
    /// Which way is up in the picture.
    pub up: DVec3,
    /// Vertical field of view, radians.
    pub fov_y: f64,
}

impl Camera {
    /// A camera that frames the box `(lo, hi)`: looking at its centre from the direction given
    /// by azimuth (about `up`, 0 = from +Z for Y up) and elevation, in degrees, far enough that
    /// the bounding sphere fits the vertical field of view with a small margin.
    pub fn framing(lo: DVec3, hi: DVec3, up: DVec3, azimuth_deg: f64, elevation_deg: f64) -> Camera {
        let up = up.normalize_or(DVec3::Y);
        // A forward axis perpendicular to up: +Z for Y up, -Y for Z up.
        let ref_fwd = if up.dot(DVec3::Z).abs() > 0.9 { DVec3::NEG_Y } else { DVec3::Z };
        let front = (ref_fwd - up * ref_fwd.dot(up)).normalize();
        let side = up.cross(front);
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let dir = (front * az.cos() + side * az.sin()) * el.cos() + up * el.sin();
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-9);
        let fov_y = 30f64.to_radians();
        let dist = radius / (fov_y * 0.5).sin() * 1.05;
        Camera { eye: center + dir * dist, target: center, up, fov_y }
    }
}

/// Render settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// Samples per pixel side (2 = 4 samples per pixel).
    pub supersample: u32,
    /// The background's colour.
    pub background: [u8; 3],
    /// The surface's base colour, RGB in [0, 1].
    pub color: [f64; 3],
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 480,
            height: 640,
            supersample: 2,
            background: [255, 255, 255],
            color: [0.82, 0.78, 0.72],
        }
    }
}

/// Renders `mesh` as seen by `cam`. Faces with an index out of range are skipped.
pub fn render(mesh: &Mesh, cam: &Camera, opts: &RenderOptions) -> Image {
    let ss = opts.supersample.max(1);
    let (w, h) = (opts.width.max(1) * ss, opts.height.max(1) * ss);
    let fwd = (cam.target - cam.eye).normalize_or(DVec3::NEG_Z);
    let right = fwd.cross(cam.up).normalize_or(DVec3::X);
    let up = right.cross(fwd);
    let f = 1.0 / (cam.fov_y * 0.5).tan();
    let aspect = w as f64 / h as f64;
    let near = 1e-6 * (cam.target - cam.eye).length().max(1e-9);
    // Screen-space x, y and view depth z per vertex.
    let screen: Vec<DVec3> = mesh
        .positions
        .iter()
        .map(|&p| {
            let d = p - cam.eye;
            let z = d.dot(fwd);
            let (x, y) = (d.dot(right) * f / (z * aspect), d.dot(up) * f / z);
            DVec3::new((x + 1.0) * 0.5 * w as f64, (1.0 - y) * 0.5 * h as f64, z)
        })
        .collect();
    let normals = mesh.vertex_normals();
    let mut depth = vec![f64::INFINITY; w as usize * h as usize];
    let mut color = vec![DVec3::from_array(opts.background.map(|c| c as f64 / 255.0)); w as usize * h as usize];
    // Lights in view space: a key light from the upper left and a fill from the camera.
    let key = (up * 0.6 - right * 0.5 - fwd).normalize();
    let base = DVec3::from_array(opts.color);
    let nv = mesh.positions.len();
    for tri in &mesh.faces {
        if tri.iter().any(|&v| v as usize >= nv) {
            continue;
        }
        let [s0, s1, s2] = tri.map(|v| screen[v as usize]);
        if s0.z <= near || s1.z <= near || s2.z <= near {
            continue;
        }
        let area = (s1.x - s0.x) * (s2.y - s0.y) - (s1.y - s0.y) * (s2.x - s0.x);
        if area.abs() < 1e-12 || !area.is_finite() {
            continue;
        }
        let xmin = s0.x.min(s1.x).min(s2.x).floor().max(0.0) as u32;
        let xmax = (s0.x.max(s1.x).max(s2.x).ceil().min(w as f64 - 1.0)).max(-1.0) as i64;
        let ymin = s0.y.min(s1.y).min(s2.y).floor().max(0.0) as u32;
        let ymax = (s0.y.max(s1.y).max(s2.y).ceil().min(h as f64 - 1.0)).max(-1.0) as i64;
        let [n0, n1, n2] = tri.map(|v| normals[v as usize]);
        let inv_z = [1.0 / s0.z, 1.0 / s1.z, 1.0 / s2.z];
        for py in ymin as i64..=ymax {
            let y = py as f64 + 0.5;
            for px in xmin as i64..=xmax {
                let x = px as f64 + 0.5;
                // Barycentric coordinates from the edge functions; the sign of `area` makes
                // both windings inside (the renders are two-sided).
                let b0 = ((s1.x - x) * (s2.y - y) - (s1.y - y) * (s2.x - x)) / area;
                let b1 = ((s2.x - x) * (s0.y - y) - (s2.y - y) * (s0.x - x)) / area;
                let b2 = 1.0 - b0 - b1;
                if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                    continue;
                }
                // 1/z is affine in screen space: depth and perspective-correct weights.
                let iz = b0 * inv_z[0] + b1 * inv_z[1] + b2 * inv_z[2];
                let z = 1.0 / iz;
                let i = py as usize * w as usize + px as usize;
                if z >= depth[i] {
                    continue;
                }
                depth[i] = z;
                let (w0, w1, w2) = (b0 * inv_z[0] * z, b1 * inv_z[1] * z, b2 * inv_z[2] * z);
                let mut n = (n0 * w0 + n1 * w1 + n2 * w2).normalize_or(DVec3::Z);
                if n.dot(fwd) > 0.0 {
                    n = -n; // face the camera
                }
                let diffuse = 0.62 * n.dot(key).max(0.0) + 0.28 * (-n.dot(fwd)).max(0.0);
                let spec = 0.18 * n.dot((key - fwd).normalize()).max(0.0).powi(24);
                color[i] = base * (0.16 + diffuse) + DVec3::splat(spec);
            }
        }
    }
    // Box-filter the supersamples down.
    let mut rgb = Vec::with_capacity(opts.width as usize * opts.height as usize * 3);
    for y in 0..opts.height.max(1) {
        for x in 0..opts.width.max(1) {
            let mut acc = DVec3::ZERO;
            for sy in 0..ss {
                for sx in 0..ss {
                    acc += color[((y * ss + sy) * w + x * ss + sx) as usize];
                }
            }
            let c = acc / (ss * ss) as f64;
            rgb.extend(c.to_array().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
        }
    }
    Image { width: opts.width.max(1), height: opts.height.max(1), rgb }
}

/// Images side by side on one sheet, each with a caption above it, drawn with the bundled font.
pub fn contact_sheet(images: &[(Image, String)], background: [u8; 3]) -> Result<Image, String> {
    use plotters::prelude::*;
    const CAPTION: u32 = 34;
    const GAP: u32 = 8;
    let width = images.iter().map(|(i, _)| i.width + GAP).sum::<u32>() + GAP;
    let height = images.iter().map(|(i, _)| i.height).max().unwrap_or(1) + CAPTION + GAP;
    let mut sheet = Image::filled(width, height, background);
    let mut x = GAP;
    for (img, _) in images {
        sheet.blit(img, x, CAPTION);
        x += img.width + GAP;
    }
    super::plot::register_font();
    {
        let root = BitMapBackend::with_buffer(&mut sheet.rgb, (width, height)).into_drawing_area();
        let mut x = GAP as i32;
        for (img, caption) in images {
            let style = ("sans-serif", 20).into_font().color(&BLACK);
            root.draw(&Text::new(caption.clone(), (x + 4, 7), style)).map_err(|e| format!("contact sheet: {e}"))?;
            x += (img.width + GAP) as i32;
        }
        root.present().map_err(|e| format!("contact sheet: {e}"))?;
    }
    Ok(sheet)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::synth;

    fn opts(w: u32, h: u32) -> RenderOptions {
        RenderOptions { width: w, height: h, ..Default::default() }
    }

    #[test]
    fn sphere_fills_the_middle_and_not_the_corners() {
        let m = synth::icosphere(3);
        let (lo, hi) = m.bounds().unwrap();
        let cam = Camera::framing(lo, hi, DVec3::Y, 0.0, 0.0);
        let img = render(&m, &cam, &opts(64, 64));
        assert_eq!(img.pixel(0, 0), [255, 255, 255]);
        assert_eq!(img.pixel(63, 63), [255, 255, 255]);
        let c = img.pixel(32, 32);
        assert_ne!(c, [255, 255, 255]);
        // Lit from the upper left: the upper-left of the disc is brighter than the lower right.
        let lum = |p: [u8; 3]| p.iter().map(|&v| v as u32).sum::<u32>();
        assert!(lum(img.pixel(24, 24)) > lum(img.pixel(42, 42)));
    }

    #[test]
    fn nearer_triangle_wins_whatever_the_order() {
        // A small square facing the camera in front of a large tilted one: they shade
        // differently, and the middle pixel must show the near one whichever is drawn last.
        let near = [(-0.5, -0.5, 1.0), (0.5, -0.5, 1.0), (0.5, 0.5, 1.0), (-0.5, 0.5, 1.0)];
        let far = [(-2.0, -2.0, -2.0), (2.0, -2.0, 0.0), (2.0, 2.0, 0.0), (-2.0, 2.0, -2.0)];
        let positions: Vec<DVec3> = near.iter().chain(&far).map(|&(x, y, z)| DVec3::new(x, y, z)).collect();
        let (nf, ff) = ([[0, 1, 2], [0, 2, 3]], [[4, 5, 6], [4, 6, 7]]);
        let mesh = |faces: Vec<[u32; 3]>| Mesh::new(positions.clone(), faces);
        let cam = Camera { eye: DVec3::new(0.0, 0.0, 5.0), target: DVec3::ZERO, up: DVec3::Y, fov_y: 0.9 };
        let o = opts(32, 32);
        let centre = |m: &Mesh| render(m, &cam, &o).pixel(16, 16);
        let near_only = centre(&mesh(nf.to_vec()));
        let far_only = centre(&mesh(ff.to_vec()));
        assert_ne!(near_only, far_only, "the test needs the two to shade differently");
        assert_eq!(centre(&mesh(nf.iter().chain(&ff).copied().collect())), near_only);
        assert_eq!(centre(&mesh(ff.iter().chain(&nf).copied().collect())), near_only);
    }

    #[test]
    fn sheet_places_and_captions() {
        let red = Image::filled(20, 30, [200, 0, 0]);
        let sheet = contact_sheet(&[(red.clone(), "1".into()), (red, "2 passes".into())], [255, 255, 255]).unwrap();
        assert_eq!((sheet.width, sheet.height), (8 + 28 + 28, 30 + 34 + 8));
        assert_eq!(sheet.pixel(8, 34), [200, 0, 0]);
        assert_eq!(sheet.pixel(36, 40), [200, 0, 0]);
        assert_eq!(sheet.pixel(30, 50), [255, 255, 255]);
        // The captions put dark pixels in the top strip.
        let dark =
            (0..sheet.width).flat_map(|x| (0..34).map(move |y| (x, y))).filter(|&(x, y)| sheet.pixel(x, y)[0] < 100);
        assert!(dark.count() > 10);
        let png = encode_png(&sheet).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
