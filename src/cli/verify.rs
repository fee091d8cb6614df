//! `ztmesh verify`: every CRC checked and every frame decoded, a line per frame. From a file the
//! frames are checked in parallel; from standard input (`-`, a `.ztm` stream) each frame is
//! checked and reported as soon as it is in, so a relay's live stream can be watched.

use super::read;
use std::path::{Path, PathBuf};
use ztmesh::codec::sequence::{self, FrameCheck};
use ztmesh::container::{Demuxer, ztm::ZtmDemuxer};
use ztmesh::{Error, Result};

/// Runs `verify` on `input` (a file, or `-` for standard input).
pub fn run(input: PathBuf) -> Result<()> {
    if input == Path::new("-") {
        return verify_stream(std::io::stdin().lock());
    }
    let bytes = read(&input)?;
    // Named as `frames_of` names the file for the other commands.
    let v = sequence::verify(bytes).map_err(|e| match e {
        Error::Decode(m) => Error::Decode(format!("{}: {m}", input.display())),
        e => e,
    })?;
    v.frames.iter().for_each(print_frame);
    for i in &v.stream_issues {
        out!("stream: {i}");
    }
    Tally::of(&v.frames).print(v.stream_issues.len());
    if !v.is_clean() {
        return Err(Error::Decode(format!("{}: damaged", input.display())));
    }
    Ok(())
}

/// `verify -`: the frames of a `.ztm` stream on standard input, each checked and reported once
/// its frame-end chunk is in. Only counts are kept, so a live stream can be followed for days.
fn verify_stream(src: impl std::io::Read) -> Result<()> {
    let mut demux = ZtmDemuxer::new(src).with_frame_limit(super::STREAM_FRAME_LIMIT);
    let mut tally = Tally::default();
    while let Some(f) = demux.next_frame().map_err(|e| match e {
        Error::Decode(m) => Error::Decode(format!("standard input: {m} (GLB is verified from files only)")),
        e => e,
    })? {
        let c = sequence::check_frame(&f, []);
        print_frame(&c);
        tally.add(&c);
    }
    for i in demux.stream_issues() {
        out!("stream: {i}");
    }
    tally.print(demux.stream_issues().len());
    if !demux.stream_issues().is_empty() || tally.dirty {
        return Err(Error::Decode("standard input: damaged".into()));
    }
    Ok(())
}

fn print_frame(f: &FrameCheck) {
    let status = if f.decodes { "decodes" } else { "DOES NOT DECODE" };
    let total = f.total_passes.map_or("?".to_string(), |t| t.to_string());
    out!("frame {}: {status}, {} of {total} passes, {} bytes", f.index, f.passes, f.bytes);
    for i in &f.issues {
        out!("  {i}");
    }
}

/// What the closing line counts.
#[derive(Default)]
struct Tally {
    frames: usize,
    damaged: usize,
    unchecked: usize,
    /// Some frame is not [`FrameCheck::is_clean`].
    dirty: bool,
}

impl Tally {
    fn of(frames: &[FrameCheck]) -> Tally {
        let mut t = Tally::default();
        frames.iter().for_each(|f| t.add(f));
        t
    }

    fn add(&mut self, f: &FrameCheck) {
        self.frames += 1;
        self.damaged += usize::from(!f.issues.is_empty() || !f.decodes);
        self.unchecked += usize::from(!f.checked);
        self.dirty |= !f.is_clean();
    }

    fn print(&self, stream_issues: usize) {
        out!("{} frames, {} with damage, {stream_issues} stream issues", self.frames, self.damaged);
        if self.unchecked > 0 {
            // Not a clean bill of health: there was nothing to check those bytes against.
            out!(
                "note: {} frames carry no CRCs (a GLB from before version 2 of its extension, spec §12): only damage that stops a frame decoding is found in them",
                self.unchecked
            );
        }
    }
}
