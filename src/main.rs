//! The `ztmesh` command line: parses arguments and calls the library.

mod cli;
use cli::out;

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use ztmesh::bitstream::FrameParts;
use ztmesh::codec::{info, sequence};
use ztmesh::container::truncate::{self, Budget};
use ztmesh::container::{self, ContainerFormat, DemuxedFrame, Demuxer, RateNote, RateTarget, SequenceInfo};
use ztmesh::io::frames;
use ztmesh::metrics;
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{DecodeOptions, EncoderConfig, Error, Result, decode_frame, mesh};

/// The longest `--segment-seconds` accepted (about 115 days).
const MAX_SEGMENT_SECONDS: f64 = 1e7;

#[derive(Parser)]
#[command(name = "ztmesh", version, about = "Zerotree codec for dynamic meshes (subdivision-wavelet displacements)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Encode a mesh, a directory of numbered frames or a printf pattern (frame_%04d.ply) into
    /// one stream (.ztm, or .glb carriage).
    Encode {
        input: PathBuf,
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
    },
    /// Decode a stream into meshes (.ply, .obj or .glb by extension); a sequence needs a pattern
    /// such as out_%04d.ply.
    Decode {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Decode only the first K passes.
        #[arg(long)]
        passes: Option<u32>,
        /// Output the level-J mesh (J ≤ the stream's levels).
        #[arg(long)]
        level: Option<u8>,
    },
    /// Print a stream's sequence header, its frames, and one frame's per-pass statistics.
    Info {
        input: PathBuf,
        /// The frame whose passes to detail (default: the first); one the stream does not
        /// hold is an error.
        #[arg(long)]
        frame: Option<u32>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Drop passes per frame without re-encoding.
    Truncate {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Keep at most K passes per frame.
        #[arg(long, conflicts_with_all = ["bytes_per_frame", "kbps"])]
        passes: Option<u32>,
        /// Keep at most B container bytes per frame (header and base mesh always stay).
        #[arg(long, conflicts_with = "kbps")]
        bytes_per_frame: Option<u64>,
        /// Keep what fits R kbit/s at --fps frames per second.
        #[arg(long, requires = "fps", value_parser = cli::non_negative_finite)]
        kbps: Option<f64>,
        #[arg(long, value_parser = cli::positive_finite)]
        fps: Option<f64>,
    },
    /// Check every CRC and report, per frame, what decodes. Exits non-zero on any damage.
    Verify { input: PathBuf },
    /// Write one frame's quantized coefficients, parent edges and base faces as NumPy .npz.
    DumpCoeffs {
        /// A stream (its frame --index is decoded), or a mesh (run through the encoder's front end).
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Which frame of a stream (its index, as `info` lists them). Not `--frame`, which is
        /// the encoder's displacement coordinates here as in `encode`.
        #[arg(long, default_value_t = 0)]
        index: u32,
        #[command(flatten)]
        codec: CodecArgs,
    },
    /// D1/D2 PSNR and Hausdorff distance between a reference mesh and a distorted one.
    Metrics {
        reference: PathBuf,
        distorted: PathBuf,
        /// Grid steps over the largest bounding-box side (mpeg-pcc-mmetric sampling, 2..=4096).
        #[arg(long, default_value_t = 1024, conflicts_with = "vertices",
              value_parser = clap::value_parser!(u32).range(cli::GRID_SIZES))]
        grid: u32,
        /// Sample the mesh vertices instead of the grid.
        #[arg(long)]
        vertices: bool,
        /// Measure to the exact closest point of the other surface, not its nearest sample.
        #[arg(long)]
        exact: bool,
        /// PSNR peak (default: the reference's largest bounding-box side).
        #[arg(long, value_parser = cli::positive_finite)]
        peak: Option<f64>,
        /// Threads: 2 or more measure the two directions at once (the same numbers; more than
        /// 2 are not used). Default: one per core.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
        threads: Option<u16>,
        #[arg(long)]
        json: bool,
    },
    /// Bjøntegaard delta rate and PSNR of TEST against ANCHOR (CSV files with a rate column
    /// and d1_psnr / d2_psnr / psnr columns).
    Bdrate {
        anchor: PathBuf,
        test: PathBuf,
        /// Curve fit: the original cubic (4+ points) or piecewise cubic Hermite (2+ points).
        #[arg(long, value_enum, default_value = "pchip")]
        fit: FitArg,
    },
    /// Rate-distortion evaluation: encode every frame at each rate point, decode after every
    /// pass, measure D1/D2 PSNR; writes rd.csv, rd.json, rd.svg and rd.png.
    Eval(cli::eval::EvalArgs),
    /// Draw RD curves (SVG or PNG) from rd.csv files or other codecs' CSV.
    Plot(cli::eval::PlotArgs),
    /// Render a decoded frame after several pass counts, plus a contact sheet (headless).
    Render(cli::eval::RenderArgs),
    /// Send frame files to a daemon's TCP ingest (`serve --tcp`), each kept until the daemon
    /// says it is stored in a closed segment or rejected; after a broken connection the ones
    /// with no receipt are sent again. Exits non-zero unless every frame is stored
    Send {
        /// The daemon's TCP ingest address (HOST:PORT).
        addr: String,
        /// A directory of numbered frames, a printf pattern (frame_%04d.ply) or one mesh file.
        input: PathBuf,
        /// Give up after this many seconds with no progress (no connection, no receipt).
        #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86400))]
        wait_secs: u64,
    },
    /// Run the transcoder daemon: ingest frames, code them, write rolling segments, relay live.
    Serve {
        /// Watch this directory for numbered frame files (OBJ, PLY, GLB).
        #[arg(long)]
        watch: Option<PathBuf>,
        /// Accept length-prefixed frames (4-byte big-endian length, then a mesh file) on this address. A connection that opens with the 4 bytes ZTR1 gets a receipt line per frame: `stored N SEGMENT INDEX` once it is in a closed segment, or `rejected N REASON`
        #[arg(long)]
        tcp: Option<std::net::SocketAddr>,
        /// Read length-prefixed frames from stdin.
        #[arg(long)]
        stdin: bool,
        /// Where rolling .ztm segments are written (required, here or in --config).
        #[arg(long)]
        out: Option<PathBuf>,
        /// HTTP address for /live, /segments and /metrics (port 0 picks one).
        #[arg(long, default_value = "127.0.0.1:8930")]
        listen: std::net::SocketAddr,
        /// Close a segment after this many frames.
        #[arg(long, default_value_t = 300)]
        segment_frames: u32,
        /// Close a segment after this many seconds.
        #[arg(long)]
        segment_seconds: Option<f64>,
        /// Frames in flight per CPU stage (default: the number of cores).
        #[arg(long)]
        in_flight: Option<usize>,
        /// Capacity of each queue between stages.
        #[arg(long, default_value_t = 4)]
        queue: usize,
        /// A watched file must stay unchanged this long before it is taken.
        #[arg(long, default_value_t = 200)]
        settle_ms: u64,
        /// Frames the relay keeps for slow clients.
        #[arg(long, default_value_t = 32)]
        relay_buffer: usize,
        /// Live clients served at once; one more is answered 503.
        #[arg(long, default_value_t = 256)]
        max_clients: usize,
        /// TCP ingest connections read at once; one more is closed at once.
        #[arg(long, default_value_t = 16)]
        max_ingest_connections: usize,
        /// The largest frame taken from any source, in MiB (1..=256); a larger one is counted
        /// as failed.
        #[arg(long, default_value_t = 256)]
        max_frame_mib: u32,
        /// Seconds (1..=3600) a relay HTTP connection may wait for a request (the first, or the
        /// next on a kept-alive connection), or have its client take none of a response, before
        /// it is closed.
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
        http_timeout_secs: u64,
        #[arg(long, default_value_t = 30)]
        fps: u32,
        /// A TOML file with any of these settings (same names, `-` or `_`); flags given on the
        /// command line override it.
        #[arg(long)]
        config: Option<PathBuf>,
        #[command(flatten)]
        codec: CodecArgs,
    },
    /// Encode and decode a generated animated surface, pass by pass, and write the results.
    Demo {
        /// Where to write the demo's files.
        #[arg(short, long, default_value = "ztmesh-demo")]
        output: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum FitArg {
    Cubic,
    Pchip,
}

#[derive(Clone, Copy, ValueEnum)]
enum FrameArg {
    Global,
    Local,
    Normal,
}

#[derive(Args)]
struct CodecArgs {
    /// Subdivision levels [0, 6].
    #[arg(long, default_value_t = 3)]
    levels: u8,
    /// QP, one value or three comma-separated (normal,tangent,bitangent or x,y,z) [0, 51].
    #[arg(long, default_value = "16", value_delimiter = ',')]
    qp: Vec<i32>,
    /// Position bit depth [6, 16].
    #[arg(long, default_value_t = 12)]
    bitdepth: u8,
    /// Base mesh size as a fraction of the input faces, in (0, 1].
    #[arg(long, conflicts_with = "base_faces")]
    base_ratio: Option<f64>,
    /// Base mesh size as a face count.
    #[arg(long)]
    base_faces: Option<usize>,
    /// Stop after this many passes (default: all, lossless).
    #[arg(long)]
    passes: Option<u32>,
    /// Lifting update weight in [0, 1] (0 disables the update step).
    #[arg(long, default_value_t = 0.125)]
    update_weight: f32,
    /// Displacement coordinates.
    #[arg(long, value_enum, default_value = "local")]
    frame: FrameArg,
    /// Local frame, profile ctx: how many passes the tangent and bitangent components run
    /// behind the normal one, in [0, 7] (a cut stream holds them 2^N times coarser; the
    /// lossless point is the same).
    #[arg(long, default_value_t = ztmesh::codec::encode::DEFAULT_TANGENT_DELAY,
          value_parser = clap::value_parser!(u8).range(0..=ztmesh::limits::MAX_PASS_DELAY as i64))]
    tangent_delay: u8,
    /// Zerotree coding profile: context-modelled (ctx) or the paper's plain coder.
    #[arg(long, value_enum, default_value = "ctx")]
    profile: ProfileArg,
    /// Base-mesh fitting rounds (0: no fitting; the base stays where decimation put it).
    #[arg(long, default_value_t = 2)]
    fit_iterations: u8,
    /// Subdivision level the fit measures the surface on, in [1, 6], capped by --levels (2: a
    /// quarter of the level-3 queries; 3 fits a little closer at L = 3 for more time).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=6))]
    fit_level: u8,
    /// How subdivided vertices find the input surface: along their normal (falling back to the
    /// closest point), or the closest point.
    #[arg(long, value_enum, default_value = "normal")]
    displace: DisplaceArg,
    /// Threads for one frame's surface queries, and for rate control's D1 measurements (the
    /// output is the same for any number).
    /// Default: `encode` gives each frame the cores left over when its frames are coded one
    /// per core (a lone mesh gets them all); elsewhere 1.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    frame_threads: Option<u16>,
}

#[derive(Clone, Copy, ValueEnum)]
enum DisplaceArg {
    Normal,
    Closest,
}

#[derive(Clone, Copy, ValueEnum)]
enum ProfileArg {
    Ctx,
    Paper,
}

impl CodecArgs {
    fn config(&self) -> Result<EncoderConfig> {
        let qp = match self.qp.as_slice() {
            [q] => [*q; 3],
            [a, b, c] => [*a, *b, *c],
            other => return Err(Error::Config(format!("--qp takes 1 or 3 values, got {}", other.len()))),
        };
        let base = match (self.base_ratio, self.base_faces) {
            (_, Some(n)) => BaseTarget::Faces(n),
            (Some(r), None) => BaseTarget::Ratio(r),
            (None, None) => BaseTarget::default(),
        };
        let frame = match self.frame {
            FrameArg::Global => DisplacementFrame::Global,
            FrameArg::Local => DisplacementFrame::Local,
            FrameArg::Normal => DisplacementFrame::Normal,
        };
        // Normal mode codes one component: a second and third QP that differ from the first
        // would be dropped unread.
        if frame == DisplacementFrame::Normal && qp.iter().any(|&q| q != qp[0]) {
            return Err(Error::Config(format!(
                "--qp {}: --frame normal codes the normal component only; give one QP",
                self.qp.iter().map(|q| q.to_string()).collect::<Vec<_>>().join(",")
            )));
        }
        let cfg = EncoderConfig {
            levels: self.levels,
            bitdepth: self.bitdepth,
            qp,
            base,
            max_passes: self.passes,
            update_weight: self.update_weight,
            frame,
            tangent_delay: self.tangent_delay,
            profile: match self.profile {
                ProfileArg::Ctx => ztmesh::zerotree::Profile::Ctx,
                ProfileArg::Paper => ztmesh::zerotree::Profile::Paper,
            },
            fit: ztmesh::remesh::FitConfig { iterations: self.fit_iterations, level: self.fit_level },
            displacement: match self.displace {
                DisplaceArg::Normal => ztmesh::remesh::DisplacementMethod::Normal,
                DisplaceArg::Closest => ztmesh::remesh::DisplacementMethod::Closest,
            },
            frame_threads: self.frame_threads.map_or(1, usize::from),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// `OUTPUT.partial` beside `OUTPUT` (`out.ztm` → `out.ztm.partial`): the name an output is
/// written under until it is complete.
fn partial_path(output: &Path) -> PathBuf {
    let mut name = output.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    output.with_file_name(name)
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` by way of [`partial_path`] and a rename, so that `path` holds its
/// old contents or the new ones, never a part: `truncate s.ztm -o s.ztm` on a full disk must
/// not lose the stream it is cutting.
fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = partial_path(path);
    // Errors name the output asked for: the temporary name is ours, not the user's.
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| Error::io(path, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `decode - -o OUT`: a `.ztm` stream read from standard input as it arrives, such as a relay's
/// live stream piped in (`curl -N …/live | ztmesh decode - -o live_%06d.ply`). Each frame is
/// decoded and written as soon as its frame-end chunk is in, one at a time, so memory is one
/// frame's whatever the stream's length, and a live stream is followed until it ends. The rules
/// are `decode`'s: a frame that does not decode is reported and the rest are still written, and
/// the command fails if any did not, or if none could be.
fn decode_stream(src: impl std::io::Read, output: &Path, opts: &DecodeOptions) -> Result<()> {
    let stdin_error = |e: Error| match e {
        Error::Decode(m) => {
            Error::Decode(format!("standard input: {m} (GLB and bare frames are read from files only)"))
        }
        e => e,
    };
    let mut demux = container::ztm::ZtmDemuxer::new(src);
    let (mut frames, mut written, mut failed) = (0usize, 0usize, 0usize);
    while let Some(f) = demux.next_frame().map_err(stdin_error)? {
        // The sequence header comes first, so it is known by the first frame (unless lost).
        if frames == 0
            && let (Some(j), Some(seq)) = (opts.level, demux.sequence())
            && j > seq.levels
        {
            return Err(Error::Config(format!(
                "--level {j}: the stream has {} subdivision levels (0..={})",
                seq.levels, seq.levels
            )));
        }
        frames += 1;
        if frames > 1 && !frames::is_pattern(output) {
            return Err(Error::Config(
                "standard input holds more than one frame: give an output pattern such as out_%04d.ply".into(),
            ));
        }
        for issue in &f.issues {
            eprintln!("warning: {issue}");
        }
        match decode_and_write(&f, opts, output)? {
            FrameOutcome::Written(line) => {
                eprintln!("{line}");
                written += 1;
            }
            FrameOutcome::Lost => {}
            FrameOutcome::Failed(why) => {
                eprintln!("error: {why}");
                failed += 1;
            }
        }
    }
    for issue in demux.stream_issues() {
        eprintln!("warning: {issue}");
    }
    if failed > 0 {
        return Err(Error::Decode(format!(
            "standard input: {failed} of {frames} frames did not decode (the others were written)"
        )));
    }
    if written == 0 {
        return Err(Error::Decode(match frames {
            0 => "standard input: the stream holds no frame".into(),
            n => format!("standard input: none of its {n} frames can be decoded (see the warnings)"),
        }));
    }
    Ok(())
}

/// What `decode` did with one frame: wrote it (the report line), found nothing to decode (its
/// header or base was lost; its issues say why), or could not decode it.
enum FrameOutcome {
    Written(String),
    Lost,
    Failed(String),
}

/// A stream on disk: a container (.ztm or ztmesh GLB), or one bare frame bitstream.
/// Decodes one demuxed frame and writes it to `output` (a pattern is filled in with its index).
/// Only a write that fails is an `Err`; a frame that does not decode is an outcome.
fn decode_and_write(f: &DemuxedFrame, opts: &DecodeOptions, output: &Path) -> Result<FrameOutcome> {
    let dec = match sequence::decode_demuxed(f, opts) {
        Ok(Some(dec)) => dec,
        Ok(None) => return Ok(FrameOutcome::Lost),
        Err(e) => return Ok(FrameOutcome::Failed(format!("frame {}: {e}", f.index))),
    };
    let path = frames::format_pattern(output, f.index)?;
    mesh::save(&dec.mesh, &path)?;
    Ok(FrameOutcome::Written(format!(
        "{}: frame {}, {} of {} passes -> {} vertices, {} faces",
        path.display(),
        f.index,
        dec.passes,
        dec.total_passes,
        dec.mesh.positions.len(),
        dec.mesh.faces.len()
    )))
}

fn frames_of(input: &Path) -> Result<(Option<SequenceInfo>, Vec<DemuxedFrame>, Vec<String>)> {
    let bytes = read(input)?;
    if bytes.starts_with(&ztmesh::bitstream::header::MAGIC) {
        let parts = FrameParts::split(&bytes)?;
        let n = parts.passes.len() as u32;
        let f = DemuxedFrame {
            index: 0,
            parts: Some(parts),
            declared_passes: Some(n),
            issues: Vec::new(),
            rate: None,
            checked: false,
        };
        return Ok((None, vec![f], Vec::new()));
    }
    container::read_all(bytes).map_err(|e| match e {
        Error::Decode(m) => Error::Decode(format!("{}: {m}", input.display())),
        e => e,
    })
}

fn output_format(output: &Path) -> Result<ContainerFormat> {
    ContainerFormat::from_path(output)
        .ok_or_else(|| Error::Config(format!("{}: the output must be .ztm or .glb", output.display())))
}

fn run(cli: Cli, matches: Option<clap::ArgMatches>) -> Result<()> {
    let matches = matches.and_then(|m| m.subcommand_matches("serve").cloned());
    match cli.command {
        Command::Encode { input, output, fps, target_bytes, target_psnr, codec } => {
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
        }
        Command::Decode { input, output, passes, level } if input == Path::new("-") => {
            decode_stream(std::io::stdin().lock(), &output, &DecodeOptions { max_passes: passes, level })?;
        }
        Command::Decode { input, output, passes, level } => {
            let (seq, frames, stream_issues) = frames_of(&input)?;
            // A level the stream does not have is the command's mistake, not the frames': said
            // once, before anything is decoded (each frame would otherwise "not decode").
            if let (Some(j), Some(seq)) = (level, &seq)
                && j > seq.levels
            {
                return Err(Error::Config(format!(
                    "--level {j}: {} has {} subdivision levels (0..={})",
                    input.display(),
                    seq.levels,
                    seq.levels
                )));
            }
            if frames.len() > 1 && !frames::is_pattern(&output) {
                return Err(Error::Config(format!(
                    "{} holds {} frames: give an output pattern such as out_%04d.ply",
                    input.display(),
                    frames.len()
                )));
            }
            for issue in &stream_issues {
                eprintln!("warning: {issue}");
            }
            let opts = DecodeOptions { max_passes: passes, level };
            // Frames are independent: decoded and written on one thread per core, reported in
            // order. A frame that does not decode is reported and the others are still written;
            // the command then fails, naming how many. Writing a file that fails stops the run.
            // A stream in which no frame decodes at all (cut before its first base mesh, say)
            // fails too: a run that writes nothing is not a success.
            let (mut result, mut failed, mut written) = (Ok(()), 0usize, 0usize);
            ztmesh::parallel::run_jobs_in_order(
                frames.len(),
                ztmesh::parallel::default_workers(frames.len()),
                |i| decode_and_write(&frames[i], &opts, &output),
                |i, r| {
                    for issue in &frames[i].issues {
                        eprintln!("warning: {issue}");
                    }
                    match r {
                        Ok(FrameOutcome::Written(line)) => {
                            eprintln!("{line}");
                            written += 1;
                        }
                        Ok(FrameOutcome::Lost) => {}
                        Ok(FrameOutcome::Failed(why)) => {
                            eprintln!("error: {why}");
                            failed += 1;
                        }
                        Err(e) => {
                            result = Err(e);
                            return std::ops::ControlFlow::Break(());
                        }
                    }
                    std::ops::ControlFlow::Continue(())
                },
            );
            result?;
            if failed > 0 {
                return Err(Error::Decode(format!(
                    "{}: {failed} of {} frames did not decode (the others were written)",
                    input.display(),
                    frames.len()
                )));
            }
            if written == 0 {
                return Err(Error::Decode(match frames.len() {
                    0 => format!("{}: the stream holds no frame", input.display()),
                    1 => format!(
                        "{}: its one frame cannot be decoded (it lost its base mesh or header: see the warnings)",
                        input.display()
                    ),
                    n => format!(
                        "{}: none of its {n} frames can be decoded (each lost its base mesh or header: see the warnings)",
                        input.display()
                    ),
                }));
            }
        }
        Command::Info { input, frame, json } => {
            let (seq, frames, stream_issues) = frames_of(&input)?;
            let list: Vec<serde_json::Value> = frames
                .iter()
                .map(|f| {
                    let bytes = f.parts.as_ref().map_or(0, |p| truncate::frame_bytes(f.index, p, p.passes.len()));
                    serde_json::json!({"frame": f.index, "passes": f.parts.as_ref().map(|p| p.passes.len()),
                        "declared_passes": f.declared_passes, "bytes": bytes, "issues": f.issues,
                        "rate_control": f.rate.as_ref().map(ztmesh::eval::rate_json)})
                })
                .collect();
            if let Some(n) = frame
                && !frames.iter().any(|f| f.index == n)
            {
                return Err(Error::Config(format!(
                    "{}: no frame {n} ({} in the stream)",
                    input.display(),
                    frames.len()
                )));
            }
            let frame = frame.unwrap_or(0);
            let chosen = frames.iter().find(|f| f.index == frame);
            // The chosen frame's pass detail; where it has none (its base mesh lost, or a unit
            // that does not decode), why, so that the listing above still comes out.
            let (detail, no_detail) = match chosen.map(|f| f.bitstream()) {
                Some(Some(b)) => match decode_frame(&b, &DecodeOptions::default()) {
                    Ok(d) => (Some(info::describe(&d, b.len())), None),
                    Err(e) => (None, Some(format!("frame {frame} does not decode: {e}"))),
                },
                Some(None) => (None, Some(format!("frame {frame} cannot be decoded (see its issues)"))),
                None => (None, None),
            };
            let v = serde_json::json!({
                "sequence": seq.as_ref().map(|s| serde_json::json!({"frame_count": s.frame_count, "fps": [s.fps_num, s.fps_den],
                    "profile": s.profile, "levels": s.levels, "bitdepth": s.bitdepth, "frame_mode": s.frame_mode, "qp": s.qp})),
                "frames": list,
                "stream_issues": stream_issues,
                "frame_detail": detail,
                "frame_detail_missing": no_detail,
            });
            if json {
                out!("{}", serde_json::to_string_pretty(&v).expect("json"));
            } else {
                print_info(&v);
            }
        }
        Command::Truncate { input, output, passes, bytes_per_frame, kbps, fps } => {
            let budget = match (passes, bytes_per_frame, kbps, fps) {
                (Some(k), _, _, _) => Budget::Passes(k),
                (_, Some(b), _, _) => Budget::BytesPerFrame(b),
                (_, _, Some(r), Some(f)) => Budget::from_rate(r, f),
                _ => {
                    return Err(Error::Config(
                        "truncate needs --passes, --bytes-per-frame, or --kbps with --fps > 0".into(),
                    ));
                }
            };
            let (bytes, report) = sequence::truncate_container(read(&input)?, budget, output_format(&output)?)?;
            write(&output, &bytes)?;
            for (index, kept, sections, had, b) in &report.frames {
                let sub = if *sections > 0 {
                    format!(" and {sections} sections of pass {}", kept + 1)
                } else {
                    String::new()
                };
                eprintln!("frame {index}: {kept} of {had} passes{sub}, {b} bytes");
            }
            for l in &report.lost {
                eprintln!("warning: {l}");
            }
            // A frame's header and base mesh are kept whatever the budget: say where that alone
            // was more than asked for, rather than let the sizes above be the only sign.
            if let Budget::BytesPerFrame(limit) = budget {
                let over: Vec<String> = report.frames.iter().filter(|f| f.4 > limit).map(|f| f.0.to_string()).collect();
                if !over.is_empty() {
                    eprintln!(
                        "warning: {} of {} frames are over the {limit}-byte budget with no pass: a frame's header and base mesh are always kept (frames {})",
                        over.len(),
                        report.frames.len(),
                        if over.len() > 10 { format!("{}, …", over[..10].join(", ")) } else { over.join(", ") }
                    );
                }
            }
            eprintln!("{}: {} frames, {} bytes", output.display(), report.frames.len(), bytes.len());
        }
        Command::Send { addr, input, wait_secs } => {
            use ztmesh::daemon::send::{Outcome, Progress, send_frames};
            let files = frames::expand_inputs(&input)?;
            let r = send_frames(&addr, &files, std::time::Duration::from_secs(wait_secs), |p| match p {
                Progress::Connected { n, pending } if n > 1 => {
                    eprintln!("ztmesh send: connected again ({n}), sending the {pending} frames with no receipt")
                }
                Progress::Connected { .. } => {}
                Progress::Sent { waiting } if waiting > 0 => eprintln!(
                    "ztmesh send: all sent; waiting for {waiting} receipts (a frame's comes when its segment closes)"
                ),
                Progress::Sent { .. } => {}
                Progress::Outcome(i, Outcome::Stored { segment, index }) => {
                    out!("{}: stored, frame {index} of {segment}", files[i].display())
                }
                Progress::Outcome(i, Outcome::Rejected { reason }) => {
                    out!("{}: REJECTED: {reason}", files[i].display())
                }
            })?;
            for (i, o) in r.outcomes.iter().enumerate() {
                if o.is_none() {
                    out!("{}: unconfirmed", files[i].display());
                }
            }
            out!(
                "{} frames: {} stored, {} rejected, {} unconfirmed ({} connections)",
                files.len(),
                r.stored(),
                r.rejected(),
                r.unconfirmed(),
                r.connections
            );
            if let Some(status) = &r.http_answer {
                return Err(Error::Config(format!(
                    "send: {addr} answered as an HTTP server ({status:?}): that is the relay's --listen address, not the daemon's TCP ingest (--tcp)"
                )));
            }
            if r.connections == 0 {
                let why = r.connect_error.as_deref().unwrap_or("no address to try");
                return Err(Error::Config(format!(
                    "send: no connection to {addr} in {wait_secs} s ({why}): nothing was sent"
                )));
            }
            if r.unconfirmed() > 0 {
                // Not lost, perhaps: in a segment still open, or the daemon out of reach.
                eprintln!(
                    "ztmesh send: {} frames have no receipt after {wait_secs} s without progress: their segment is still open (the daemon closes it after --segment-frames frames, --segment-seconds or at shutdown), or the daemon is out of reach; send them again to be sure",
                    r.unconfirmed()
                );
            }
            if r.stored() < files.len() {
                return Err(Error::Config(format!(
                    "send: {} of {} frames not stored ({} rejected, {} unconfirmed)",
                    files.len() - r.stored(),
                    files.len(),
                    r.rejected(),
                    r.unconfirmed()
                )));
            }
        }
        Command::Verify { input } => {
            let bytes = read(&input)?;
            // Named as `frames_of` names the file for the other commands.
            let v = sequence::verify(bytes).map_err(|e| match e {
                Error::Decode(m) => Error::Decode(format!("{}: {m}", input.display())),
                e => e,
            })?;
            for f in &v.frames {
                let status = if f.decodes { "decodes" } else { "DOES NOT DECODE" };
                let total = f.total_passes.map_or("?".to_string(), |t| t.to_string());
                out!("frame {}: {status}, {} of {total} passes, {} bytes", f.index, f.passes, f.bytes);
                for i in &f.issues {
                    out!("  {i}");
                }
            }
            for i in &v.stream_issues {
                out!("stream: {i}");
            }
            let bad = v.frames.iter().filter(|f| !f.issues.is_empty() || !f.decodes).count();
            out!("{} frames, {bad} with damage, {} stream issues", v.frames.len(), v.stream_issues.len());
            let unchecked = v.frames.iter().filter(|f| !f.checked).count();
            if unchecked > 0 {
                // Not a clean bill of health: there was nothing to check those bytes against.
                out!(
                    "note: {unchecked} frames carry no CRCs (a GLB from before version 2 of its extension, spec §12): only damage that stops a frame decoding is found in them"
                );
            }
            if !v.is_clean() {
                return Err(Error::Decode(format!("{}: damaged", input.display())));
            }
        }
        Command::DumpCoeffs { input, output, index: frame, codec } => {
            let is_stream = ContainerFormat::from_path(&input).is_some()
                || read(&input)?.starts_with(&ztmesh::bitstream::header::MAGIC);
            let arrays = if is_stream {
                let (_, frames, _) = frames_of(&input)?;
                let f = frames.iter().find(|f| f.index == frame).ok_or_else(|| {
                    Error::Config(format!("{}: no frame {frame} ({} in the stream)", input.display(), frames.len()))
                })?;
                let dec = sequence::decode_demuxed(f, &DecodeOptions::default())?
                    .ok_or_else(|| Error::Decode(format!("frame {frame} cannot be decoded")))?;
                if dec.passes < dec.total_passes {
                    eprintln!(
                        "warning: frame has {} of {} passes; dumping reconstructed values",
                        dec.passes, dec.total_passes
                    );
                }
                info::coefficient_arrays(
                    &dec.geometry.hierarchy,
                    &dec.coefficients,
                    &dec.base.positions,
                    &dec.header.qp,
                )
            } else {
                let cfg = codec.config()?;
                let a = ztmesh::codec::analyze(&mesh::load(&input)?, &cfg).map_err(|e| e.in_file(&input))?;
                info::coefficient_arrays(&a.geometry.hierarchy, &a.coefficients, &a.base.positions, &a.header.qp)
            };
            write(&output, &ztmesh::io::npz::write(&arrays))?;
            eprintln!("{}: {} arrays", output.display(), arrays.len());
        }
        Command::Metrics { reference, distorted, grid, vertices, exact, peak, threads, json } => {
            let cfg = metrics::MetricsConfig {
                sampling: if vertices { metrics::Sampling::Vertices } else { metrics::Sampling::Grid(grid) },
                target: if exact { metrics::Target::Surface } else { metrics::Target::NearestSample },
                peak,
            };
            let threads = threads.map_or_else(|| ztmesh::parallel::default_workers(2), usize::from);
            let r = metrics::compare_with(&mesh::load(&reference)?, &mesh::load(&distorted)?, &cfg, threads)?;
            let v = serde_json::json!({
                "d1_psnr": r.d1_psnr, "d2_psnr": r.d2_psnr, "d1_mse": r.d1_mse, "d2_mse": r.d2_mse,
                "hausdorff": r.hausdorff, "peak": r.peak,
                "a_to_b": {"samples": r.a_to_b.samples, "d1_mse": r.a_to_b.d1_mse, "d2_mse": r.a_to_b.d2_mse, "max": r.a_to_b.max_distance},
                "b_to_a": {"samples": r.b_to_a.samples, "d1_mse": r.b_to_a.d1_mse, "d2_mse": r.b_to_a.d2_mse, "max": r.b_to_a.max_distance},
            });
            if json {
                out!("{}", serde_json::to_string_pretty(&v).expect("json"));
            } else {
                out!(
                    "D1 PSNR {:.4} dB   D2 PSNR {:.4} dB   Hausdorff {:.6}   (peak {}, symmetric: worse direction)",
                    r.d1_psnr,
                    r.d2_psnr,
                    r.hausdorff,
                    r.peak
                );
                out!(
                    "A->B: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}",
                    r.a_to_b.samples,
                    r.a_to_b.d1_mse,
                    r.a_to_b.d2_mse
                );
                out!(
                    "B->A: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}",
                    r.b_to_a.samples,
                    r.b_to_a.d1_mse,
                    r.b_to_a.d2_mse
                );
            }
        }
        Command::Serve {
            watch,
            tcp,
            stdin,
            out,
            listen,
            segment_frames,
            segment_seconds,
            in_flight,
            queue,
            settle_ms,
            relay_buffer,
            max_clients,
            max_ingest_connections,
            max_frame_mib,
            http_timeout_secs,
            fps,
            config,
            codec,
        } => {
            let (mut watch, mut tcp, mut stdin, mut out, mut listen) = (watch, tcp, stdin, out, listen);
            let (mut segment_frames, mut segment_seconds, mut in_flight, mut queue) =
                (segment_frames, segment_seconds, in_flight, queue);
            let (mut settle_ms, mut relay_buffer, mut fps, mut codec) = (settle_ms, relay_buffer, fps, codec);
            let (mut max_clients, mut max_ingest_connections) = (max_clients, max_ingest_connections);
            let (mut max_frame_mib, mut http_timeout_secs) = (max_frame_mib, http_timeout_secs);
            if let Some(path) = &config {
                let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
                let table: toml::Table = text.parse().map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
                let explicit = |id: &str| {
                    matches.as_ref().is_some_and(|m| m.value_source(id) == Some(clap::parser::ValueSource::CommandLine))
                };
                let bad =
                    |k: &str, v: &toml::Value| Error::Config(format!("{}: bad value for {k}: {v}", path.display()));
                for (key, v) in &table {
                    let k = key.replace('-', "_");
                    if explicit(&k) {
                        continue;
                    }
                    let s = || v.as_str().map(str::to_string).ok_or_else(|| bad(&k, v));
                    let n = || v.as_integer().filter(|n| *n >= 0).ok_or_else(|| bad(&k, v));
                    let f = || v.as_float().or(v.as_integer().map(|i| i as f64)).ok_or_else(|| bad(&k, v));
                    match k.as_str() {
                        "watch" => watch = Some(PathBuf::from(s()?)),
                        "tcp" => tcp = Some(s()?.parse().map_err(|_| bad(&k, v))?),
                        "stdin" => stdin = v.as_bool().ok_or_else(|| bad(&k, v))?,
                        "out" => out = Some(PathBuf::from(s()?)),
                        "listen" => listen = s()?.parse().map_err(|_| bad(&k, v))?,
                        "segment_frames" => segment_frames = n()? as u32,
                        "segment_seconds" => segment_seconds = Some(f()?),
                        "in_flight" => in_flight = Some(n()? as usize),
                        "queue" => queue = n()? as usize,
                        "settle_ms" => settle_ms = n()? as u64,
                        "relay_buffer" => relay_buffer = n()? as usize,
                        "max_clients" => max_clients = n()? as usize,
                        "max_ingest_connections" => max_ingest_connections = n()? as usize,
                        "max_frame_mib" => max_frame_mib = n()?.min(u32::MAX as i64) as u32,
                        "http_timeout_secs" => http_timeout_secs = n()? as u64,
                        "fps" => fps = n()? as u32,
                        "levels" => codec.levels = n()? as u8,
                        "bitdepth" => codec.bitdepth = n()? as u8,
                        "qp" => {
                            codec.qp = match v {
                                toml::Value::Array(a) => a
                                    .iter()
                                    .map(|q| q.as_integer().map(|q| q as i32).ok_or_else(|| bad(&k, v)))
                                    .collect::<Result<_>>()?,
                                _ => vec![n()? as i32],
                            }
                        }
                        "base_ratio" => codec.base_ratio = Some(f()?),
                        "base_faces" => codec.base_faces = Some(n()? as usize),
                        "passes" => codec.passes = Some(n()? as u32),
                        "update_weight" => codec.update_weight = f()? as f32,
                        "fit_iterations" => codec.fit_iterations = n()? as u8,
                        "tangent_delay" => match n()? {
                            d if d <= ztmesh::limits::MAX_PASS_DELAY as i64 => codec.tangent_delay = d as u8,
                            _ => return Err(bad(&k, v)),
                        },
                        "frame_threads" => match n()? {
                            t @ 1..=256 => codec.frame_threads = Some(t as u16),
                            _ => return Err(bad(&k, v)),
                        },
                        "fit_level" => match n()? {
                            l @ 1..=6 => codec.fit_level = l as u8,
                            _ => return Err(bad(&k, v)),
                        },
                        "displace" => {
                            codec.displace = match s()?.as_str() {
                                "normal" => DisplaceArg::Normal,
                                "closest" => DisplaceArg::Closest,
                                _ => return Err(bad(&k, v)),
                            }
                        }
                        "frame" => {
                            codec.frame = match s()?.as_str() {
                                "global" => FrameArg::Global,
                                "local" => FrameArg::Local,
                                "normal" => FrameArg::Normal,
                                _ => return Err(bad(&k, v)),
                            }
                        }
                        _ => return Err(Error::Config(format!("{}: unknown setting {key:?}", path.display()))),
                    }
                }
            }
            let out =
                out.ok_or_else(|| Error::Config("serve needs --out DIR (or out = \"DIR\" in --config)".into()))?;
            if watch.is_none() && tcp.is_none() && !stdin {
                return Err(Error::Config("serve needs a source: --watch DIR, --tcp ADDR or --stdin".into()));
            }
            tracing_subscriber::fmt()
                .with_env_filter(
                    tracing_subscriber::EnvFilter::try_from_default_env()
                        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
                )
                .with_writer(std::io::stderr)
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .init();
            let mut cfg = ztmesh::daemon::ServeConfig::new(out, listen);
            cfg.watch = watch;
            cfg.tcp_ingest = tcp;
            cfg.stdin = stdin;
            cfg.segments.frames = segment_frames;
            // Checked here, where it is still seconds: a Duration from 1e30 or infinity panics.
            cfg.segments.max_age = match segment_seconds {
                None => None,
                Some(t) if t > 0.0 && t <= MAX_SEGMENT_SECONDS => Some(std::time::Duration::from_secs_f64(t)),
                Some(t) => {
                    return Err(Error::Config(format!(
                        "serve: segment-seconds {t} is outside (0, {MAX_SEGMENT_SECONDS}]"
                    )));
                }
            };
            cfg.in_flight = in_flight.unwrap_or(cfg.in_flight);
            cfg.queue = queue;
            cfg.settle = std::time::Duration::from_millis(settle_ms);
            cfg.relay_buffer = relay_buffer;
            cfg.max_clients = max_clients;
            cfg.max_ingest_connections = max_ingest_connections;
            let most = ztmesh::daemon::ingest::MAX_FRAME_BYTES >> 20;
            if !(1..=most).contains(&max_frame_mib) {
                return Err(Error::Config(format!("serve: max-frame-mib {max_frame_mib} is outside [1, {most}]")));
            }
            cfg.max_frame_bytes = max_frame_mib << 20;
            cfg.http_timeout = std::time::Duration::from_secs(http_timeout_secs);
            cfg.fps = fps;
            cfg.encoder = codec.config()?;
            let rt = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()
                .map_err(|e| Error::io("tokio runtime", e))?;
            let report = rt.block_on(async { ztmesh::daemon::run(cfg, shutdown_signal()?).await });
            // The daemon has drained and closed its segments. A read of stdin still pending
            // cannot be cancelled (tokio reads it on a blocking thread), and dropping the
            // runtime would wait for it, so an idle stdin kept the process alive after SIGTERM.
            rt.shutdown_background();
            let report = report?;
            eprintln!(
                "ztmesh serve: {} frames in, {} coded, {} failed, {} segments",
                report.frames_in,
                report.frames_coded,
                report.frames_failed,
                report.segments.len()
            );
        }
        Command::Bdrate { anchor, test, fit } => {
            use ztmesh::metrics::bdrate::{self, Fit};
            let fit = match fit {
                FitArg::Cubic => Fit::Cubic,
                FitArg::Pchip => Fit::Pchip,
            };
            let load = |p: &PathBuf| -> Result<bdrate::Curve> {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                bdrate::read_curve(&text).map_err(|e| Error::Config(format!("{}: {e}", p.display())))
            };
            let (a, t) = (load(&anchor)?, load(&test)?);
            let mut any = false;
            for (name, ap) in &a.psnr {
                let Some((_, tp)) = t.psnr.iter().find(|(n, _)| n == name) else { continue };
                any = true;
                let rate = bdrate::bd_rate(&a.rate, ap, &t.rate, tp, fit).map_err(|e| Error::Config(e.to_string()))?;
                let psnr = bdrate::bd_psnr(&a.rate, ap, &t.rate, tp, fit).map_err(|e| Error::Config(e.to_string()))?;
                out!("{name}: BD-rate {:+.2}%, BD-PSNR {psnr:+.3} dB", 100.0 * rate);
            }
            if !any {
                return Err(Error::Config("bdrate: the two CSV files share no PSNR column".into()));
            }
        }
        Command::Eval(a) => cli::eval::run_eval(a)?,
        Command::Plot(a) => cli::eval::run_plot(a)?,
        Command::Render(a) => cli::eval::run_render(a)?,
        Command::Demo { output } => {
            let table = ztmesh::demo::run(&output)?;
            out!("{table}");
        }
    }
    Ok(())
}

/// A rate-control note in one line: target, landing, and the choice.
fn rate_line(n: &RateNote) -> String {
    let landed = match n.target {
        RateTarget::Bytes(b) => format!("{} of {b} bytes ({:+.1}%)", n.achieved, 100.0 * ztmesh::eval::relative(n)),
        RateTarget::D1Psnr(p) => format!("D1 {:.2} dB for {p} dB ({:+.2} dB)", n.achieved, n.achieved - p),
    };
    format!("{landed}, {} at QP {} with {} passes", if n.met { "met" } else { "MISSED" }, n.qp, n.passes)
}

fn print_info(v: &serde_json::Value) {
    if let Some(seq) = v["sequence"].as_object() {
        out!("sequence: {}", serde_json::Value::Object(seq.clone()));
    }
    let frames = v["frames"].as_array().cloned().unwrap_or_default();
    out!("{} frames", frames.len());
    out!("{:>6} {:>7} {:>9} {:>9}", "frame", "passes", "declared", "bytes");
    for f in &frames {
        let s = |k: &str| f[k].to_string();
        out!("{:>6} {:>7} {:>9} {:>9}", s("frame"), s("passes"), s("declared_passes"), s("bytes"));
        for i in f["issues"].as_array().into_iter().flatten() {
            out!("       {}", i.as_str().unwrap_or("?"));
        }
        if let Some(r) = f["rate_control"].as_object() {
            let g = |k: &str| r.get(k).cloned().unwrap_or_default();
            let relative = g("relative").as_f64().unwrap_or(0.0);
            out!(
                "       rate control: {} target {}, achieved {} ({:+.2}%), {} at QP {} with {} passes",
                g("target").as_str().unwrap_or("?"),
                g("value"),
                g("achieved"),
                100.0 * relative,
                if g("met").as_bool() == Some(true) { "met" } else { "missed" },
                g("qp"),
                g("passes")
            );
        }
    }
    for i in v["stream_issues"].as_array().into_iter().flatten() {
        out!("stream: {}", i.as_str().unwrap_or("?"));
    }
    if !v["frame_detail"].is_null() {
        out!();
        print_frame(&v["frame_detail"]);
    } else if let Some(why) = v["frame_detail_missing"].as_str() {
        out!();
        out!("no pass detail: {why}");
    }
}

fn print_frame(v: &serde_json::Value) {
    // serde_json's Display ignores width, so render each value to a string first.
    let s = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    out!(
        "ztmesh frame: {} bytes, profile {}, levels {}, bitdepth {}, frame {}, update weight {}",
        s(&v["bytes"]),
        s(&v["profile"]),
        s(&v["levels"]),
        s(&v["bitdepth"]),
        s(&v["frame"]),
        s(&v["update_weight"])
    );
    out!(
        "base mesh: {} vertices, {} faces ({}, {} bytes); subdivided: {} vertices, {} faces",
        s(&v["base_vertices"]),
        s(&v["base_faces"]),
        s(&v["base_coding"]),
        s(&v["base_bytes"]),
        s(&v["subdivided_vertices"]),
        s(&v["subdivided_faces"])
    );
    for c in v["components"].as_array().into_iter().flatten() {
        out!(
            "component {}: qp {}, LoD 0 {}, T0 {}, first pass {}, delay {}",
            s(&c["name"]),
            s(&c["qp"]),
            s(&c["lod0"]),
            s(&c["t0"]),
            s(&c["first_pass"]),
            s(&c["delay"])
        );
    }
    let mut tail = if v["truncated_bytes"].as_u64().unwrap_or(0) > 0 { " (incomplete final pass ignored)" } else { "" };
    if v["last_pass_partial"].as_bool().unwrap_or(false) {
        tail = " (the last one partial: a sub-pass cut)";
    }
    out!("passes: {} of {}{tail}", s(&v["passes_present"]), s(&v["passes_total"]));
    out!(
        "{:>4} {:>4} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>5}",
        "pass",
        "comp",
        "bytes",
        "lod0",
        "POS",
        "NEG",
        "ZTR",
        "IZ",
        "refine",
        "RLGR"
    );
    for p in v["passes"].as_array().into_iter().flatten() {
        for c in p["components"].as_array().into_iter().flatten() {
            let rlgr = if c["rlgr"].as_bool().unwrap_or(false) { "yes" } else { "no" };
            out!(
                "{:>4} {:>4} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>5}",
                s(&p["pass"]),
                s(&c["component"]),
                s(&c["bytes"]),
                s(&c["lod0_bytes"]),
                s(&c["pos"]),
                s(&c["neg"]),
                s(&c["ztr"]),
                s(&c["iz"]),
                s(&c["refinement_bits"]),
                rlgr
            );
        }
    }
}

/// Resolves on SIGINT or SIGTERM.
/// Installs the SIGINT and SIGTERM handlers now (inside the runtime, before the daemon says it
/// is listening: a signal that arrived before them would kill the process outright) and
/// returns a future that resolves at the first of them, which starts the drain. A second one
/// while the daemon drains ends the process at once, with status 1: the operator's way out of
/// a long drain. The open segment is then left as its `.partial` file, as after a crash.
fn shutdown_signal() -> Result<impl std::future::Future<Output = ()> + Send + 'static> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).map_err(|e| Error::io("SIGTERM handler", e))?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| Error::io("SIGINT handler", e))?;
        Ok(async move {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
            tokio::spawn(async move {
                tokio::select! {
                    _ = int.recv() => {}
                    _ = term.recv() => {}
                }
                eprintln!("ztmesh serve: second signal: exiting without draining");
                std::process::exit(1);
            });
        })
    }
    #[cfg(not(unix))]
    Ok(async {
        let _ = tokio::signal::ctrl_c().await;
    })
}

fn main() -> ExitCode {
    // Before any thread starts: freed frame buffers stay in the heap for the next frame.
    cli::memory::keep_freed_memory();
    let matches = <Cli as clap::CommandFactory>::command().get_matches();
    let cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    match run(cli, Some(matches)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ztmesh: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    /// clap's own consistency checks over every subcommand: two arguments with one id or one
    /// flag (as `dump-coeffs` had, its frame index and the encoder's `--frame` both named
    /// `frame`, which made every `dump-coeffs` run fail), a bad default, and so on.
    #[test]
    fn command_line_definition_is_consistent() {
        <super::Cli as clap::CommandFactory>::command().debug_assert();
    }
}
