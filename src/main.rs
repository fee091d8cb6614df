//! The `ztmesh` command line: parses arguments and calls the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use ztmesh::codec::info;
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{DecodeOptions, EncoderConfig, Error, Result, decode_frame, encode_frame, mesh};

#[derive(Parser)]
#[command(name = "ztmesh", version, about = "Zerotree codec for dynamic meshes (subdivision-wavelet displacements)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Encode a mesh (OBJ, PLY, glTF/GLB) into a ztmesh frame stream.
    Encode {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        codec: CodecArgs,
    },
    /// Decode a stream into a mesh (.ply, .obj or .glb by extension).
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
    /// Print a stream's header and per-pass statistics.
    Info {
        input: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the quantized coefficients, parent edges and base faces as NumPy .npz.
    DumpCoeffs {
        /// A .ztm stream (decoded), or a mesh (run through the encoder's front end).
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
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
        let cfg = EncoderConfig {
            levels: self.levels,
            bitdepth: self.bitdepth,
            qp,
            base,
            max_passes: self.passes,
            update_weight: self.update_weight,
            frame,
            ..EncoderConfig::default()
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Encode { input, output, codec } => {
            let cfg = codec.config()?;
            let m = mesh::load(&input)?;
            let enc = encode_frame(&m, &cfg)?;
            write(&output, &enc.bytes)?;
            let r = &enc.report;
            eprintln!(
                "{}: {} vertices, {} faces (cleaned: {}) -> base {} faces, {} subdivided vertices; {} passes, {} bytes ({:.1} + {:.1} ms)",
                input.display(),
                r.input_vertices,
                r.input_faces,
                r.clean,
                r.base_faces,
                r.subdivided_vertices,
                enc.stats.len(),
                enc.bytes.len(),
                r.front_end_ms,
                r.zerotree_ms
            );
        }
        Command::Decode { input, output, passes, level } => {
            let bytes = read(&input)?;
            let dec = decode_frame(&bytes, &DecodeOptions { max_passes: passes, level })?;
            if dec.truncated_bytes > 0 {
                eprintln!("warning: ignored {} bytes of an incomplete final pass", dec.truncated_bytes);
            }
            mesh::save(&dec.mesh, &output)?;
            eprintln!(
                "{}: {} of {} passes -> {} vertices, {} faces",
                output.display(),
                dec.passes,
                dec.total_passes,
                dec.mesh.positions.len(),
                dec.mesh.faces.len()
            );
        }
        Command::Info { input, json } => {
            let bytes = read(&input)?;
            let dec = decode_frame(&bytes, &DecodeOptions::default())?;
            let v = info::describe(&dec, bytes.len());
            if json {
                println!("{}", serde_json::to_string_pretty(&v).expect("json"));
            } else {
                print_info(&v);
            }
        }
        Command::DumpCoeffs { input, output, codec } => {
            let arrays = if input.extension().is_some_and(|e| e == "ztm") {
                let dec = decode_frame(&read(&input)?, &DecodeOptions::default())?;
                if dec.passes < dec.total_passes {
                    eprintln!(
                        "warning: stream has {} of {} passes; dumping reconstructed values",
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
                let a = ztmesh::codec::analyze(&mesh::load(&input)?, &codec.config()?)?;
                info::coefficient_arrays(&a.geometry.hierarchy, &a.coefficients, &a.base.positions, &a.header.qp)
            };
            write(&output, &ztmesh::io::npz::write(&arrays))?;
            eprintln!("{}: {} arrays", output.display(), arrays.len());
        }
        Command::Demo { output } => {
            let table = ztmesh::demo::run(&output)?;
            println!("{table}");
        }
    }
    Ok(())
}

fn print_info(v: &serde_json::Value) {
    // serde_json's Display ignores width, so render each value to a string first.
    let s = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    println!(
        "ztmesh frame: {} bytes, profile {}, levels {}, bitdepth {}, frame {}, update weight {}",
        s(&v["bytes"]),
        s(&v["profile"]),
        s(&v["levels"]),
        s(&v["bitdepth"]),
        s(&v["frame"]),
        s(&v["update_weight"])
    );
    println!(
        "base mesh: {} vertices, {} faces; subdivided: {} vertices, {} faces",
        s(&v["base_vertices"]),
        s(&v["base_faces"]),
        s(&v["subdivided_vertices"]),
        s(&v["subdivided_faces"])
    );
    for c in v["components"].as_array().into_iter().flatten() {
        println!(
            "component {}: qp {}, lod0 coded {}, T0 {}",
            s(&c["name"]),
            s(&c["qp"]),
            s(&c["lod0_coded"]),
            s(&c["t0"])
        );
    }
    let tail = if v["truncated_bytes"].as_u64().unwrap_or(0) > 0 { " (incomplete final pass ignored)" } else { "" };
    println!("passes: {} of {}{tail}", s(&v["passes_present"]), s(&v["passes_total"]));
    println!(
        "{:>4} {:>4} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>5}",
        "pass", "comp", "bytes", "lod0", "POS", "NEG", "ZTR", "IZ", "refine", "RLGR"
    );
    for p in v["passes"].as_array().into_iter().flatten() {
        for c in p["components"].as_array().into_iter().flatten() {
            let rlgr = if c["rlgr"].as_bool().unwrap_or(false) { "yes" } else { "no" };
            println!(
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
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ztmesh: {e}");
            ExitCode::FAILURE
        }
    }
}
