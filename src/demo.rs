//! `ztmesh demo`: the whole intra-frame path on a surface the crate generates.
//!
//! Generates the animated blob ([`crate::mesh::synth::blob`], 20,480 faces), encodes it with the
//! default settings, decodes every pass prefix of the stream, writes the input, the stream and
//! each decoded mesh into a folder, and returns a table of bytes and error per pass.

use crate::error::{Error, Result};
use crate::mesh::{self, Mesh};
use crate::remesh::bvh::Bvh;
use crate::{DecodeOptions, EncoderConfig, decode_frame, encode_frame};
use std::fmt::Write;
use std::path::Path;

/// Root-mean-square and maximum distance from `a`'s vertices to the surface of `b`.
pub fn vertex_to_surface_error(a: &Mesh, b: &Mesh) -> (f64, f64) {
    let bvh = Bvh::build(b);
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for p in &a.positions {
        let d2 = bvh.closest(*p).map_or(0.0, |c| c.dist2);
        sum += d2;
        max = max.max(d2);
    }
    ((sum / a.positions.len().max(1) as f64).sqrt(), max.sqrt())
}

/// Runs the demo, writing files into `dir`; returns the report table.
pub fn run(dir: &Path) -> Result<String> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let input = mesh::synth::blob(5, 0.7);
    mesh::save(&input, &dir.join("input.ply"))?;
    let cfg = EncoderConfig::default();
    let enc = encode_frame(&input, &cfg)?;
    let stream = dir.join("blob.ztm");
    let seq = crate::codec::sequence::sequence_info(&cfg, 1, (30, 1));
    let file = std::fs::File::create(&stream).map_err(|e| Error::io(&stream, e))?;
    let mut mux = crate::container::ztm::ZtmMuxer::new(std::io::BufWriter::new(file), &seq, true)?;
    crate::container::Muxer::write_frame(&mut mux, 0, &crate::bitstream::FrameParts::split(&enc.bytes)?)?;
    crate::container::Muxer::finish(&mut mux)?;
    let (lo, hi) = input.bounds().expect("the blob is not empty");
    let diag = (hi - lo).length();
    let r = &enc.report;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "input: generated blob, {} vertices, {} faces; base {} faces; L = {}, {} subdivided vertices\n",
        r.input_vertices, r.input_faces, r.base_faces, cfg.levels, r.subdivided_vertices
    );
    let _ = writeln!(out, "| passes | bytes | bits/input vertex | RMS error (% diag) | max error (% diag) |");
    let _ = writeln!(out, "|---:|---:|---:|---:|---:|");
    for k in 0..enc.pass_ends.len() {
        let bytes = enc.truncated(k);
        let dec = decode_frame(bytes, &DecodeOptions::default())?;
        mesh::save(&dec.mesh, &dir.join(format!("decoded_pass{k}.ply")))?;
        let (rms, max) = vertex_to_surface_error(&dec.mesh, &input);
        let _ = writeln!(
            out,
            "| {k} | {} | {:.2} | {:.4} | {:.4} |",
            bytes.len(),
            bytes.len() as f64 * 8.0 / r.input_vertices as f64,
            100.0 * rms / diag,
            100.0 * max / diag
        );
    }
    let full = decode_frame(&enc.bytes, &DecodeOptions::default())?;
    let lossless = full.coefficients == enc.coefficients && full.mesh == enc.reconstruction();
    let _ = writeln!(
        out,
        "\nall passes decode to the encoder's coefficients and reconstruction exactly: {}\nfiles in {}",
        if lossless { "yes" } else { "NO" },
        dir.display()
    );
    if !lossless {
        return Err(Error::Decode("demo: full decode differs from the encoder's reconstruction".into()));
    }
    Ok(out)
}
