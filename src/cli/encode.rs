//! `ztmesh encode`: meshes in, one stream out, a progress line per frame.

use super::codec_args::CodecArgs;
use super::partial_path;
use clap::Args;
use std::path::{Path, PathBuf};
use ztmesh::codec::sequence;
use ztmesh::container::{ContainerFormat, RateNote, RateTarget};
use ztmesh::io::frames;
use ztmesh::{Error, Result};

/// `ztmesh encode`'s arguments.
#[derive(Args)]
pub struct EncodeArgs {
    /// A mesh (.obj, .ply, .gltf or .glb), a directory of numbered frame files, or a
    /// printf pattern such as frame_%04d.ply.
    input: PathBuf,
    /// The stream to write: .ztm, or .glb for the GLB carriage (written under
    /// OUTPUT.partial and renamed once every frame is in).
    #[arg(short, long)]
    output: PathBuf,
    /// Frame rate stored in the sequence header (1..=1000).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=1000))]
    fps: u32,
    /// Rate control: pick each frame's QP and passes for at most N container bytes (--qp
    /// and --passes are then ignored).
    #[arg(long, conflicts_with = "target_psnr")]
    target_bytes: Option<u64>,
    /// Rate control: pick each frame's QP and passes for at least this D1 PSNR (dB) against
    /// the input, in the fewest bytes (--qp and --passes are then ignored).
    #[arg(long)]
    target_psnr: Option<f64>,
    #[command(flatten)]
    codec: CodecArgs,
}

/// Runs `encode`.
pub fn run(a: EncodeArgs) -> Result<()> {
    let EncodeArgs { input, output, fps, target_bytes, target_psnr, codec } = a;
    let mut cfg = codec.config()?;
    let target = match (target_bytes, target_psnr) {
        (Some(n), _) => Some(RateTarget::Bytes(n)),
        (_, Some(p)) => Some(RateTarget::D1Psnr(p)),
        _ => None,
    };
    // Checked once here, so the error is not reported as the first frame's.
    if let Some(t) = target {
        ztmesh::codec::rate::validate_target(t)?;
    }
    let files = frames::expand_inputs(&input)?;
    if codec.frame_threads.is_none() {
        // Frames are coded one per core; cores left over go to each frame's queries.
        let cores = ztmesh::parallel::default_workers(usize::MAX);
        cfg.frame_threads = (cores / files.len().max(1)).max(1);
    }
    let format = output_format(&output)?;
    // The rename at the end would fail on a directory: said now, not after the whole encode.
    if output.is_dir() {
        return Err(Error::Config(format!("{}: is a directory; give the stream's file name", output.display())));
    }
    let seq = sequence::sequence_info(&cfg, files.len() as u32, (fps, 1));
    // Written under `OUTPUT.partial` and renamed when every frame is in, so the output
    // name never holds a stream with frames missing. A run that fails removes it: the
    // error names the frame, and nothing half-made is left to mistake for a result.
    let tmp = partial_path(&output);
    let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&output, e))?;
    let removing_on_error = |e: Error| {
        let _ = std::fs::remove_file(&tmp);
        e
    };
    let mut mux = format.muxer(std::io::BufWriter::new(file), &seq).map_err(removing_on_error)?;
    let n = files.len();
    let mut total = 0usize;
    let coded = sequence::encode_files_to(&files, &cfg, target, mux.as_mut(), |i, path, enc, note| {
        let r = &enc.report;
        total += enc.bytes.len();
        let fit = r.fit.map_or("no fit".to_string(), |f| {
            format!("fit {:.2} -> {:.2} rms, {} held", f.rms_first, f.rms_last, f.reverted)
        });
        let rate = note.map_or(String::new(), |n| format!("; rate control: {}", rate_line(n)));
        eprintln!(
            "[{}/{n}] {}: {} vertices, {} faces (cleaned: {}) -> base {} faces ({fit}); \
                 {} along the normal, {} to the closest point; {} passes, {} bytes ({:.0} + {:.0} ms){rate}",
            i + 1,
            path.display(),
            r.input_vertices,
            r.input_faces,
            r.clean,
            r.base_faces,
            r.displace.along_normal,
            r.displace.closest,
            enc.stats.len(),
            enc.bytes.len(),
            r.front_end_ms,
            r.zerotree_ms
        );
    });
    drop(mux);
    coded.map_err(removing_on_error)?;
    std::fs::rename(&tmp, &output).map_err(|e| removing_on_error(Error::io(&output, e)))?;
    eprintln!("{}: {n} frames, {total} bytes of frame data", output.display());
    Ok(())
}

fn output_format(output: &Path) -> Result<ContainerFormat> {
    ContainerFormat::from_path(output)
        .ok_or_else(|| Error::Config(format!("{}: the output must be .ztm or .glb", output.display())))
}

/// A rate-control note in one line: target, landing, and the choice.
fn rate_line(n: &RateNote) -> String {
    let landed = match n.target {
        RateTarget::Bytes(b) => format!("{} of {b} bytes ({:+.1}%)", n.achieved, 100.0 * ztmesh::eval::relative(n)),
        RateTarget::D1Psnr(p) => format!("D1 {:.2} dB for {p} dB ({:+.2} dB)", n.achieved, n.achieved - p),
    };
    format!("{landed}, {} at QP {} with {} passes", if n.met { "met" } else { "MISSED" }, n.qp, n.passes)
}
