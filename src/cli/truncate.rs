//! `ztmesh truncate`: drop passes per frame without re-encoding. From a file the whole stream
//! is cut at once; from standard input (`-`, a `.ztm` stream) each frame is cut and written as
//! soon as it is in, so a relay's live stream can be thinned in a pipeline
//! (`curl -N …/live | ztmesh truncate - -o - --passes 2 | …`). `-o -` writes standard output.

use super::{partial_path, read, write};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};
use ztmesh::codec::sequence::{self, TruncateEvent};
use ztmesh::container::ContainerFormat;
use ztmesh::container::truncate::{Budget, BudgetRequest};
use ztmesh::{Error, Result};

#[derive(Args)]
pub struct TruncateArgs {
    /// A .ztm or GLB stream; `-` reads a .ztm stream from standard input, cutting each frame
    /// as it arrives.
    input: PathBuf,
    /// The output (.ztm or .glb); `-` writes a .ztm stream to standard output.
    #[arg(short, long)]
    output: PathBuf,
    /// Keep at most K passes per frame.
    #[arg(long, conflicts_with_all = ["bytes_per_frame", "kbps"])]
    passes: Option<u32>,
    /// Keep at most B container bytes per frame (header and base mesh always stay).
    #[arg(long, conflicts_with = "kbps")]
    bytes_per_frame: Option<u64>,
    /// Keep what fits R kbit/s at --fps frames per second.
    #[arg(long, value_parser = super::non_negative_finite)]
    kbps: Option<f64>,
    /// The frame rate for --kbps (default: the one the stream's sequence header records).
    #[arg(long, requires = "kbps", value_parser = super::positive_finite)]
    fps: Option<f64>,
}

/// Runs `truncate`.
pub fn run(a: TruncateArgs) -> Result<()> {
    let TruncateArgs { input, output, passes, bytes_per_frame, kbps, fps } = a;
    let request = match (passes, bytes_per_frame, kbps) {
        (Some(k), _, _) => BudgetRequest::Budget(Budget::Passes(k)),
        (_, Some(b), _) => BudgetRequest::Budget(Budget::BytesPerFrame(b)),
        (_, _, Some(kbps)) => BudgetRequest::Rate { kbps, fps },
        _ => return Err(Error::Config("truncate needs --passes, --bytes-per-frame or --kbps".into())),
    };
    let to_stdout = output == Path::new("-");
    let format = match to_stdout {
        true => ContainerFormat::Ztm,
        false => ContainerFormat::from_path(&output)
            .ok_or_else(|| Error::Config(format!("{}: the output must be .ztm or .glb", output.display())))?,
    };
    let name = if to_stdout { "standard output".to_string() } else { output.display().to_string() };
    if input == Path::new("-") {
        if format != ContainerFormat::Ztm {
            return Err(Error::Config(format!(
                "{name}: a stream read from standard input is cut to .ztm (GLB puts its offsets first)"
            )));
        }
        return truncate_stream(request, &output, &name);
    }
    // Named as `frames_of` names the file for the other commands.
    let (bytes, report) = sequence::truncate_container(read(&input)?, request, format).map_err(|e| match e {
        Error::Decode(m) => Error::Decode(format!("{}: {m}", input.display())),
        e => e.in_file(&input),
    })?;
    if to_stdout {
        write_stdout(&bytes)?;
    } else {
        write(&output, &bytes)?;
    }
    let mut over = Vec::new();
    for &(index, kept, sections, had, b) in &report.frames {
        print_frame(index, kept, sections, had, b);
        if let Some(Budget::BytesPerFrame(limit)) = report.budget
            && b > limit
        {
            over.push(index);
        }
    }
    for l in &report.lost {
        eprintln!("warning: {l}");
    }
    warn_over_budget(report.budget, over.len(), &over, report.frames.len());
    eprintln!("{name}: {} frames, {} bytes", report.frames.len(), bytes.len());
    Ok(())
}

/// `truncate - -o OUT`: each frame of the stream on standard input cut and written as it
/// arrives, to standard output or to `OUT.partial`, renamed to `OUT` at the end (removed if
/// the run fails).
fn truncate_stream(request: BudgetRequest, output: &Path, name: &str) -> Result<()> {
    let src = std::io::stdin().lock();
    let mut each = |e: TruncateEvent| match e {
        TruncateEvent::Frame((index, kept, sections, had, b)) => print_frame(index, kept, sections, had, b),
        TruncateEvent::Lost(why) => eprintln!("warning: {why}"),
    };
    let named = |r: Result<sequence::TruncateSummary>| {
        r.map_err(|e| match e {
            Error::Decode(m) => Error::Decode(format!("standard input: {m}")),
            e => e,
        })
    };
    let summary = if output == Path::new("-") {
        // Each frame goes out whole as soon as it is cut: a reader down the pipe sees it then.
        let out = FlushEachWrite(std::io::stdout().lock());
        match named(sequence::truncate_stream(src, request, out, false, super::STREAM_FRAME_LIMIT, &mut each)) {
            // A reader that closes early ends the command quietly, as `info | head` does.
            Err(Error::Io { path, source })
                if path == Path::new("<ztm output>") && source.kind() == std::io::ErrorKind::BrokenPipe =>
            {
                std::process::exit(0)
            }
            r => r?,
        }
    } else {
        let tmp = partial_path(output);
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(output, e))?;
        let out = std::io::BufWriter::new(file);
        let done = named(sequence::truncate_stream(src, request, out, true, super::STREAM_FRAME_LIMIT, &mut each))
            .and_then(|s| std::fs::rename(&tmp, output).map(|()| s).map_err(|e| Error::io(output, e)));
        if done.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        // The muxer names its output generically: name the file asked for.
        done.map_err(|e| match e {
            Error::Io { path, source } if path == Path::new("<ztm output>") => Error::io(output, source),
            e => e,
        })?
    };
    for i in &summary.stream_issues {
        eprintln!("warning: {i}");
    }
    // Counted as the frames went by: a live stream's frames are not kept.
    warn_over_budget(summary.budget, summary.over_budget, &summary.over_budget_first, summary.frames);
    eprintln!("{name}: {} frames, {} bytes", summary.frames, summary.bytes);
    Ok(())
}

fn print_frame(index: u32, kept: usize, sections: usize, had: usize, bytes: u64) {
    let sub = if sections > 0 { format!(" and {sections} sections of pass {}", kept + 1) } else { String::new() };
    eprintln!("frame {index}: {kept} of {had} passes{sub}, {bytes} bytes");
}

/// A frame's header and base mesh are kept whatever the budget: says where that alone was more
/// than asked for, rather than let the sizes be the only sign.
/// `over` frames were (the first of them `first`, at least ten where there are).
fn warn_over_budget(budget: Option<Budget>, over: usize, first: &[u32], frames: usize) {
    let Some(Budget::BytesPerFrame(limit)) = budget else { return };
    if over == 0 {
        return;
    }
    let list: Vec<String> = first.iter().take(10).map(u32::to_string).collect();
    eprintln!(
        "warning: {over} of {frames} frames are over the {limit}-byte budget with no pass: a frame's header and base mesh are always kept (frames {}{})",
        list.join(", "),
        if over > 10 { ", …" } else { "" }
    );
}

/// A whole stream to standard output; a reader that closes early ends the command quietly.
fn write_stdout(bytes: &[u8]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(bytes).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        r => r.map_err(|e| Error::io("standard output", e)),
    }
}

/// Flushes after every write: the muxer writes each frame in one call.
struct FlushEachWrite<W: Write>(W);

impl<W: Write> Write for FlushEachWrite<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write_all(buf)?;
        self.0.flush()?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}
