//! The `ztmesh` command line: parses arguments and calls the library.

mod cli;
use cli::decode::frames_of;
use cli::{out, partial_path, read, write};

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use ztmesh::codec::{info, sequence};
use ztmesh::container::truncate;
use ztmesh::container::{ContainerFormat, RateNote, RateTarget};
use ztmesh::io::frames;
use ztmesh::metrics;
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{DecodeOptions, EncoderConfig, Error, Result, decode_frame, mesh};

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
    },
    /// Decode a stream into meshes (.ply, .obj or .glb by extension); a sequence needs a pattern
    /// such as out_%04d.ply.
    Decode(cli::decode::DecodeArgs),
    /// Print a stream's sequence header, its frames, and one frame's per-pass statistics.
    Info {
        /// A .ztm or GLB stream, or a bare frame; `-` reads one from standard input (at most
        /// 1 GiB, as the whole stream is read first).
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
    Truncate(cli::truncate::TruncateArgs),
    /// Check every CRC and report, per frame, what decodes. Exits non-zero on any damage.
    Verify {
        /// A .ztm or GLB stream; `-` reads a .ztm stream from standard input, reporting each
        /// frame as it arrives.
        input: PathBuf,
    },
    /// Write one frame's quantized coefficients, parent edges and base faces as NumPy .npz.
    DumpCoeffs {
        /// A stream (its frame --index is decoded), or a mesh (run through the encoder's front end).
        input: PathBuf,
        /// The NumPy archive to write (.npz).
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
        /// The reference mesh (the input frame): its bounding box gives the default peak.
        reference: PathBuf,
        /// The mesh measured against it (a decoded frame, for instance).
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
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Bjøntegaard delta rate and PSNR of TEST against ANCHOR (CSV files with a rate column
    /// and d1_psnr / d2_psnr / psnr columns).
    Bdrate {
        /// The anchor's RD points (CSV).
        anchor: PathBuf,
        /// The tested codec's RD points (CSV); a negative BD-rate means it needs fewer bits.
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
    Serve(cli::serve::ServeArgs),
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
        Command::Decode(a) => cli::decode::run(a)?,
        Command::Info { input, frame, json } => {
            let (seq, frames, stream_issues) = match input == Path::new("-") {
                true => cli::decode::frames_in(cli::read_stdin()?, "standard input")?,
                false => frames_of(&input)?,
            };
            let input = if input == Path::new("-") { PathBuf::from("standard input") } else { input };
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
        Command::Truncate(a) => cli::truncate::run(a)?,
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
        Command::Verify { input } => cli::verify::run(input)?,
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
        Command::Serve(a) => cli::serve::run(a, matches.as_ref())?,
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

    /// Every argument of every subcommand says what it is in `--help` (an argument without a
    /// doc comment shows a bare name there, as `metrics` and `bdrate` showed their files).
    #[test]
    fn every_argument_has_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id != "help" && id != "version" && arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&<super::Cli as clap::CommandFactory>::command(), "ztmesh", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:?}");
    }
}
