//! `ztmesh decode`: a stream's frames to mesh files, from a file (frames in parallel) or from
//! standard input as the stream arrives.

use super::read;
use clap::Args;
use std::path::{Path, PathBuf};
use ztmesh::bitstream::FrameParts;
use ztmesh::codec::sequence;
use ztmesh::container::{self, DemuxedFrame, Demuxer, SequenceInfo};
use ztmesh::io::frames;
use ztmesh::{DecodeOptions, Error, Result, mesh};

#[derive(Args)]
pub struct DecodeArgs {
    /// A .ztm or GLB stream, or a bare frame; `-` reads a .ztm stream from standard input,
    /// writing each frame as it arrives.
    input: PathBuf,
    /// The mesh to write (.ply, .obj or .glb by extension); for a stream of several frames a
    /// printf pattern such as out_%04d.ply, given each frame's index.
    #[arg(short, long)]
    output: PathBuf,
    /// Decode only the first K passes.
    #[arg(long)]
    passes: Option<u32>,
    /// Output the level-J mesh (J ≤ the stream's levels).
    #[arg(long)]
    level: Option<u8>,
}

/// Runs `decode`.
pub fn run(a: DecodeArgs) -> Result<()> {
    let DecodeArgs { input, output, passes, level } = a;
    if input == Path::new("-") {
        return decode_stream(std::io::stdin().lock(), &output, &DecodeOptions { max_passes: passes, level });
    }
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
    // A frame whose index is not above every one before is not written: its file could be an
    // earlier frame's (two streams joined, say; §11.5 wants indices to increase).
    let mut order = container::FrameOrder::default();
    let held_back: Vec<Option<u32>> = frames.iter().map(|f| order.admit(f.index).err()).collect();
    // Frames are independent: decoded and written on one thread per core, reported in
    // order. A frame that does not decode is reported and the others are still written;
    // the command then fails, naming how many. Writing a file that fails stops the run.
    // A stream in which no frame decodes at all (cut before its first base mesh, say)
    // fails too: a run that writes nothing is not a success.
    let (mut result, mut failed, mut written) = (Ok(()), 0usize, 0usize);
    ztmesh::parallel::run_jobs_in_order(
        frames.len(),
        ztmesh::parallel::default_workers(frames.len()),
        |i| match held_back[i] {
            Some(last) => Ok(not_increasing(frames[i].index, last)),
            None => decode_and_write(&frames[i], &opts, &output),
        },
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
    outcome(&input.display().to_string(), frames.len(), written, failed)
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
    let mut demux = container::ztm::ZtmDemuxer::new(src).with_frame_limit(super::STREAM_FRAME_LIMIT);
    let (mut frames, mut written, mut failed) = (0usize, 0usize, 0usize);
    let mut order = container::FrameOrder::default();
    while let Some(f) = demux.next_frame().map_err(stdin_error)? {
        // The sequence header comes first, so it is known by the first frame (unless lost).
        if frames == 0
            && let Some(seq) = demux.sequence()
        {
            if let Some(j) = opts.level.filter(|&j| j > seq.levels) {
                return Err(Error::Config(format!(
                    "--level {j}: the stream has {} subdivision levels (0..={})",
                    seq.levels, seq.levels
                )));
            }
            // A stream that says how many frames it holds is refused before any is written,
            // as a file is; a live one (count 0, unknown) only at its second frame.
            if seq.frame_count > 1 && !frames::is_pattern(output) {
                return Err(Error::Config(format!(
                    "standard input holds {} frames: give an output pattern such as out_%04d.ply",
                    seq.frame_count
                )));
            }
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
        let outcome = match order.admit(f.index) {
            Err(l) => not_increasing(f.index, l),
            Ok(()) => decode_and_write(&f, opts, output)?,
        };
        match outcome {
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
    outcome("standard input", frames, written, failed)
}

/// The end of a decode of `source` (a file's name, or standard input): it fails if any frame
/// did not decode, naming how many (the others were written), or if none could be decoded at
/// all (cut before its first base mesh, say): a run that writes nothing is not a success.
fn outcome(source: &str, frames: usize, written: usize, failed: usize) -> Result<()> {
    if failed > 0 {
        return Err(Error::Decode(format!(
            "{source}: {failed} of {frames} frames did not decode (the others were written)"
        )));
    }
    if written == 0 {
        return Err(Error::Decode(match frames {
            0 => format!("{source}: the stream holds no frame"),
            1 => {
                format!("{source}: its one frame cannot be decoded (it lost its base mesh or header: see the warnings)")
            }
            n => format!(
                "{source}: none of its {n} frames can be decoded (each lost its base mesh or header: see the warnings)"
            ),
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

/// The outcome of a frame held back because its index is not above `last`, the highest before.
fn not_increasing(index: u32, last: u32) -> FrameOutcome {
    FrameOutcome::Failed(format!(
        "frame {index} follows frame {last}: frame indices must increase, and its file could overwrite an earlier frame's; not written"
    ))
}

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

pub fn frames_of(input: &Path) -> Result<(Option<SequenceInfo>, Vec<DemuxedFrame>, Vec<String>)> {
    frames_in(read(input)?, &input.display().to_string())
}

/// Whether `bytes` are something [`frames_in`] reads: a bare frame, a `.ztm` stream or the GLB
/// carriage (a plain glTF `.glb` mesh is not, though it shares the container).
pub fn is_stream(bytes: &[u8]) -> bool {
    bytes.starts_with(&ztmesh::bitstream::header::MAGIC)
        || container::ContainerFormat::probe(bytes) == Some(container::ContainerFormat::Ztm)
        || container::glb::is_ztmesh(bytes)
}

/// The frame with index `wanted` (the first of that index), or without one the stream's first:
/// not frame 0, which a daemon's segments after the first do not hold (their indices go on
/// from the segment before). Where there is no such frame, an error that says which indices
/// the stream holds.
pub fn pick_frame<'a>(frames: &'a [DemuxedFrame], wanted: Option<u32>, name: &str) -> Result<&'a DemuxedFrame> {
    let found = match wanted {
        Some(n) => frames.iter().find(|f| f.index == n),
        None => frames.first(),
    };
    found.ok_or_else(|| {
        Error::Config(match (wanted, frames.first(), frames.last()) {
            (Some(n), Some(a), Some(b)) => {
                format!("{name}: no frame {n} ({} in the stream, frames {} to {})", frames.len(), a.index, b.index)
            }
            (Some(n), ..) => format!("{name}: no frame {n} (the stream holds no frame)"),
            (None, ..) => format!("{name}: the stream holds no frame"),
        })
    })
}

/// [`frames_of`] for a stream already read, `name` naming it in errors.
pub fn frames_in(bytes: Vec<u8>, name: &str) -> Result<(Option<SequenceInfo>, Vec<DemuxedFrame>, Vec<String>)> {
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
        Error::Decode(m) => Error::Decode(format!("{name}: {m}")),
        e => e,
    })
}
