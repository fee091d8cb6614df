//! `ztmesh dump-coeffs`: one frame's quantized coefficients as NumPy arrays.

use super::codec_args::CodecArgs;
use super::decode::{frames_in, is_stream, pick_frame};
use super::{read, write};
use clap::Args;
use std::path::{Path, PathBuf};
use ztmesh::codec::{info, sequence};
use ztmesh::{DecodeOptions, Error, Result, mesh};

/// `ztmesh dump-coeffs`'s arguments.
#[derive(Args)]
pub struct DumpCoeffsArgs {
    /// A stream (its frame --index is decoded), or a mesh (run through the encoder's front
    /// end); `-` reads a stream from standard input (at most 1 GiB, read whole).
    input: PathBuf,
    /// The NumPy archive to write (.npz).
    #[arg(short, long)]
    output: PathBuf,
    /// Which frame of a stream (its index, as `info` lists them; default: the first). Not
    /// `--frame`, which is the encoder's displacement coordinates here as in `encode`.
    #[arg(long)]
    index: Option<u32>,
    #[command(flatten)]
    codec: CodecArgs,
}

/// Runs `dump-coeffs`.
pub fn run(a: DumpCoeffsArgs) -> Result<()> {
    let DumpCoeffsArgs { input, output, index: frame, codec } = a;
    // Read once: the bytes tell a stream from a mesh (a `.glb` may be either).
    let stdin = input == Path::new("-");
    let bytes = if stdin { super::read_stdin()? } else { read(&input)? };
    let is_stream = is_stream(&bytes);
    let name = if stdin { "standard input".to_string() } else { input.display().to_string() };
    let arrays = if is_stream {
        let (_, frames, _) = frames_in(bytes, &name)?;
        let f = pick_frame(&frames, frame, &name)?;
        let frame = f.index;
        let dec = sequence::decode_demuxed(f, &DecodeOptions::default())?
            .ok_or_else(|| Error::Decode(format!("frame {frame} cannot be decoded")))?;
        if dec.passes < dec.total_passes {
            eprintln!("warning: frame has {} of {} passes; dumping reconstructed values", dec.passes, dec.total_passes);
        }
        info::coefficient_arrays(&dec.geometry.hierarchy, &dec.coefficients, &dec.base.positions, &dec.header.qp)
    } else if stdin {
        return Err(Error::Config(
            "dump-coeffs: standard input is not a ztmesh stream (a mesh is read from a file, whose extension gives its format)"
                .into(),
        ));
    } else if let Some(n) = frame {
        return Err(Error::Config(format!(
            "dump-coeffs: --index {n} picks a frame of a stream, and {name} is a mesh (its one frame is coded as it is)"
        )));
    } else {
        let cfg = codec.config()?;
        let a = ztmesh::codec::analyze(&mesh::parse_file(&bytes, &input)?, &cfg).map_err(|e| e.in_file(&input))?;
        info::coefficient_arrays(&a.geometry.hierarchy, &a.coefficients, &a.base.positions, &a.header.qp)
    };
    write(&output, &ztmesh::io::npz::write(&arrays))?;
    eprintln!("{}: {} arrays", output.display(), arrays.len());
    Ok(())
}
