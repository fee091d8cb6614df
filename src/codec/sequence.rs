//! Sequences: frames in, container out, and back; `verify` and `truncate` over containers.

use crate::bitstream::FrameParts;
use crate::container::{
    self, ContainerFormat, DemuxedFrame, Demuxer, Muxer, RateNote, RateTarget, SequenceInfo, truncate,
};
use crate::error::{Error, Result, decode_error};
use crate::{DecodeOptions, EncodedFrame, EncoderConfig, Mesh, decode_frame, encode_frame, mesh};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// Why `bytes` cannot be taken as a frame's mesh, if they are a ztmesh stream in the GLB
/// carriage: its glTF mesh is only the base-mesh preview that plain viewers show (spec §12), so
/// coding or measuring it as the frame would silently use that coarse mesh.
pub fn carriage_refusal(bytes: &[u8]) -> Option<String> {
    container::glb::is_ztmesh(bytes).then(|| {
        "a ztmesh stream (the GLB carriage), whose glTF mesh is only its base-mesh preview; decode it to a mesh first (ztmesh decode)".to_string()
    })
}

/// The mesh in the file at `path`, as a frame to code or measure: [`mesh::load`], except that
/// a ztmesh stream in the GLB carriage is refused ([`carriage_refusal`]), and a `.ztm` file is
/// named as a stream to decode rather than as an unknown mesh extension.
pub fn load_frame(path: &Path) -> Result<Mesh> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ztm")) {
        return Err(
            Error::Mesh("a ztmesh stream, not a mesh; decode it to a mesh first (ztmesh decode)".into()).in_file(path)
        );
    }
    if mesh::MeshFormat::from_path(path) != Some(mesh::MeshFormat::Glb) {
        return mesh::load(path);
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if let Some(why) = carriage_refusal(&bytes) {
        return Err(Error::Mesh(why).in_file(path));
    }
    mesh::parse_file(&bytes, path)
}

/// The sequence header an encoder configuration implies.
pub fn sequence_info(cfg: &EncoderConfig, frame_count: u32, fps: (u32, u32)) -> SequenceInfo {
    let n = cfg.frame.components();
    SequenceInfo {
        frame_count,
        fps_num: fps.0,
        fps_den: fps.1,
        profile: cfg.profile.code(),
        levels: cfg.levels,
        bitdepth: cfg.bitdepth,
        frame_mode: cfg.frame.code(),
        qp: cfg.qp[..n].iter().map(|&q| q as u8).collect(),
    }
}

/// Encodes mesh files as frames 0, 1, … into a muxer; `progress` sees each encoded frame.
///
/// Frames are independent, so they are encoded on one worker thread per core (at most one per
/// file); the muxer still receives them in order. The first error stops the run.
pub fn encode_files(
    files: &[PathBuf],
    cfg: &EncoderConfig,
    mux: &mut dyn Muxer,
    mut progress: impl FnMut(usize, &PathBuf, &EncodedFrame),
) -> Result<()> {
    encode_files_to(files, cfg, None, mux, |i, p, e, _| progress(i, p, e))
}

/// [`encode_files`] with rate control: with a `target`, each frame's QP and passes are chosen
/// by [`super::rate::encode_to_target`], and its note goes into the container beside it.
pub fn encode_files_to(
    files: &[PathBuf],
    cfg: &EncoderConfig,
    target: Option<RateTarget>,
    mux: &mut dyn Muxer,
    mut progress: impl FnMut(usize, &PathBuf, &EncodedFrame, Option<&RateNote>),
) -> Result<()> {
    let mut result = Ok(());
    // In file order, with a bounded window: a slow frame holds back at most a few encoded
    // frames (each with its geometry), not every frame after it.
    crate::parallel::run_jobs_in_order(
        files.len(),
        crate::parallel::default_workers(files.len()),
        |i| {
            let m = load_frame(&files[i])?;
            match target {
                None => encode_frame(&m, cfg).map(|e| (e, None)),
                Some(t) => {
                    super::rate::encode_to_target(&m, cfg, t, i as u32, &Default::default()).map(|(e, n)| (e, Some(n)))
                }
            }
            .map_err(|e| e.in_file(&files[i]))
        },
        |i, r| {
            let step = r.and_then(|(enc, note)| {
                mux.write_frame_noted(i as u32, &FrameParts::split(&enc.bytes)?, note.as_ref())?;
                progress(i, &files[i], &enc, note.as_ref());
                Ok(())
            });
            match step {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    result = Err(e);
                    ControlFlow::Break(())
                }
            }
        },
    );
    result?;
    mux.finish()
}

/// What `verify` found for one frame.
#[derive(Clone, Debug)]
pub struct FrameCheck {
    /// The frame's index in the stream.
    pub index: u32,
    /// Passes that arrived whole and decode.
    pub passes: u32,
    /// Passes the encoder produced (from the frame header), if the header was readable.
    pub total_passes: Option<u32>,
    /// Passes the muxer declared for this frame (after any truncation), if seen.
    pub declared_passes: Option<u32>,
    /// Container bytes of the frame's whole chunks.
    pub bytes: u64,
    /// Whether the frame decodes to a mesh.
    pub decodes: bool,
    /// Everything that went wrong, chunk level and decode level.
    pub issues: Vec<String>,
    /// Whether the container checked the frame's bytes against CRCs ([`DemuxedFrame::checked`]).
    pub checked: bool,
}

/// The result of checking a whole container.
#[derive(Clone, Debug)]
pub struct Verification {
    /// The sequence header, if one was found.
    pub sequence: Option<SequenceInfo>,
    /// One check per frame found, in stream order.
    pub frames: Vec<FrameCheck>,
    /// What was wrong outside any frame (a damaged sequence header or index, stray bytes).
    pub stream_issues: Vec<String>,
}

impl Verification {
    /// No CRC failure, no lost chunk, every frame decodes with every pass it declared.
    pub fn is_clean(&self) -> bool {
        self.stream_issues.is_empty() && self.frames.iter().all(FrameCheck::is_clean)
    }
}

impl FrameCheck {
    /// No issue, and the frame decodes with every pass it declared.
    pub fn is_clean(&self) -> bool {
        self.issues.is_empty() && self.decodes && self.declared_passes.is_none_or(|d| d == self.passes)
    }
}

/// Checks one demuxed frame as [`verify`] does (its chunk issues, then a decode of all its
/// passes); `extra` issues are added to its own (a GLB's preview damage).
pub fn check_frame(f: &DemuxedFrame, extra: impl IntoIterator<Item = String>) -> FrameCheck {
    let mut issues = f.issues.clone();
    issues.extend(extra);
    let bytes = f.parts.as_ref().map_or(0, |p| truncate::frame_bytes(f.index, p, p.passes.len()));
    let (passes, total_passes, decodes) = match decode_demuxed(f, &DecodeOptions::default()) {
        Ok(Some(d)) => (d.passes, Some(d.total_passes), true),
        Ok(None) => (0, None, false),
        Err(e) => {
            issues.push(format!("frame {}: {e}", f.index));
            (0, None, false)
        }
    };
    FrameCheck {
        index: f.index,
        passes,
        total_passes,
        declared_passes: f.declared_passes,
        bytes,
        decodes,
        issues,
        checked: f.checked,
    }
}

/// Decodes one demuxed frame (all passes present); `None` when it cannot be decoded.
pub fn decode_demuxed(f: &DemuxedFrame, opts: &DecodeOptions) -> Result<Option<crate::DecodedFrame>> {
    match f.bitstream() {
        Some(b) => decode_frame(&b, opts).map(Some),
        None => Ok(None),
    }
}

/// Checks every CRC of a container and decodes every frame (on one thread per core: frames
/// are independent).
pub fn verify(bytes: Vec<u8>) -> Result<Verification> {
    // A GLB's preview geometry is outside what decoders read: checked against the coded base
    // mesh here, so that damage a plain viewer would show is found too.
    let previews = if bytes.starts_with(b"glTF") {
        container::glb::preview_issues(&bytes).unwrap_or_default()
    } else {
        Vec::new()
    };
    let (sequence, frames, stream_issues) = container::read_all(bytes)?;
    let mut out = Vec::with_capacity(frames.len());
    let check =
        |f: &DemuxedFrame| check_frame(f, previews.iter().filter(|(i, _)| *i == f.index).map(|(_, what)| what.clone()));
    crate::parallel::run_jobs_in_order(
        frames.len(),
        crate::parallel::default_workers(frames.len()),
        |i| check(&frames[i]),
        |_, c| {
            out.push(c);
            ControlFlow::Continue(())
        },
    );
    Ok(Verification { sequence, frames: out, stream_issues })
}

/// A frame a truncate carried over: (index, whole passes kept, sections kept of the next pass
/// (a sub-pass cut, 0 for none), passes before, bytes after).
pub type TruncatedFrame = (u32, usize, usize, usize, u64);

/// What `truncate` did.
#[derive(Clone, Debug, Default)]
pub struct TruncateReport {
    /// Per kept frame, in stream order.
    pub frames: Vec<TruncatedFrame>,
    /// Frames that could not be carried over (lost header or base, or an index not above the
    /// one before), with the reasons.
    pub lost: Vec<String>,
    /// The budget applied: a bit rate given without a frame rate is at the stream's.
    pub budget: Option<truncate::Budget>,
}

/// Drops passes per frame to fit `budget`, without re-encoding; writes `format`. A bit rate
/// with no frame rate is at the one the stream's sequence header records (a
/// [`crate::Error::Config`] when it records none).
///
/// Frames whose header or base mesh is lost are left out and listed in
/// [`TruncateReport::lost`]; when that leaves no frame at all, though the input had some,
/// this is an [`crate::Error::Decode`] naming why, not an empty stream.
pub fn truncate_container(
    bytes: Vec<u8>,
    budget: impl Into<truncate::BudgetRequest>,
    format: ContainerFormat,
) -> Result<(Vec<u8>, TruncateReport)> {
    let (seq, frames, _) = container::read_all(bytes)?;
    let seq = seq.unwrap_or_default();
    let budget = resolve_budget(budget.into(), &seq)?;
    let mut report = TruncateReport { budget: Some(budget), ..Default::default() };
    let out = SharedBuf::default();
    let mut mux = format.muxer(out.clone(), &seq)?;
    let mut order = container::FrameOrder::default();
    for f in frames {
        match carry_over(f, budget, mux.as_mut(), &mut order)? {
            Ok(kept) => report.frames.push(kept),
            Err(issues) => report.lost.extend(issues),
        }
    }
    if report.frames.is_empty() && !report.lost.is_empty() {
        return nothing_carried_over(&report.lost);
    }
    mux.finish()?;
    drop(mux);
    Ok((out.take(), report))
}

/// The budget for a stream with sequence header `seq`.
fn resolve_budget(request: truncate::BudgetRequest, seq: &SequenceInfo) -> Result<truncate::Budget> {
    request.resolve(seq.frame_rate()).map_err(|e| crate::Error::Config(format!("truncate: {e}")))
}

/// One frame of a truncate: cut to `budget` and written, giving its [`TruncatedFrame`], or,
/// where its header or base mesh was lost, left out, giving its issues. A frame whose index is
/// not above those written (`order`: two streams joined, say) is left out too, since a
/// stream's indices increase (§11.5).
fn carry_over(
    f: DemuxedFrame,
    budget: truncate::Budget,
    mux: &mut dyn Muxer,
    order: &mut container::FrameOrder,
) -> Result<std::result::Result<TruncatedFrame, Vec<String>>> {
    let Some(parts) = &f.parts else { return Ok(Err(f.issues)) };
    if let Err(l) = order.admit(f.index) {
        return Ok(Err(vec![format!(
            "frame {} follows frame {l}: frame indices must increase; left out (streams joined?)",
            f.index
        )]));
    }
    let cut = truncate::cut_to_budget(f.index, parts, budget);
    // The rate note says what the encoder chose; it goes along unchanged.
    mux.write_frame_noted(f.index, &cut.parts, f.rate.as_ref())?;
    let bytes = truncate::frame_bytes(f.index, &cut.parts, cut.parts.passes.len());
    Ok(Ok((f.index, cut.passes, cut.sections, parts.passes.len(), bytes)))
}

/// The error of a truncate that could carry over none of the stream's frames.
fn nothing_carried_over<T>(lost: &[String]) -> Result<T> {
    let n = lost.len();
    let shown = lost.iter().take(3).cloned().collect::<Vec<_>>().join("; ");
    let more = if n > 3 { format!("; and {} more", n - 3) } else { String::new() };
    decode_error(format!("truncate: no frame of the stream can be carried over ({shown}{more})"))
}

/// What [`truncate_stream`] did, in all (each frame is told to its caller as it goes).
#[derive(Clone, Debug, Default)]
pub struct TruncateSummary {
    /// Frames carried over.
    pub frames: usize,
    /// Frames left out: their header or base mesh was lost, or their index did not increase.
    pub lost: usize,
    /// Bytes written.
    pub bytes: u64,
    /// The budget applied.
    pub budget: Option<truncate::Budget>,
    /// Frames over a byte budget with no pass (their header and base mesh alone exceed it).
    pub over_budget: usize,
    /// The indices of the first ten of them.
    pub over_budget_first: Vec<u32>,
    /// Damage not attributable to any frame (the demuxer's stream issues).
    pub stream_issues: Vec<String>,
}

/// What [`truncate_stream`] tells its caller as it goes.
#[derive(Clone, Debug, PartialEq)]
pub enum TruncateEvent {
    /// A frame carried over.
    Frame(TruncatedFrame),
    /// What was wrong with a frame left out (its header or base mesh was lost, or its index did not increase).
    Lost(String),
}

/// [`truncate_container`] for a `.ztm` stream read as it arrives (standard input, a relay's
/// live stream): each frame is cut and written to `out` as soon as its frame-end chunk is in,
/// and told to `each`, so memory is one frame's (at most `frame_limit` bytes of chunks, as
/// [`container::ztm::ZtmDemuxer::with_frame_limit`]) and a live stream is followed until it
/// ends. The output is a `.ztm` stream with the input's sequence header, the one known when the
/// first frame is in (none known, as in a damaged stream whose first whole header comes later:
/// an empty one, where [`truncate_container`] takes that later one); a bit rate without a
/// frame rate is at that header's; `index` adds the trailing index (§11.6) at the end (it
/// holds 12 bytes a frame until then: leave it off for a stream that may never end). As for a
/// whole stream, one in which no frame can be carried over is an error.
pub fn truncate_stream<R: std::io::Read, W: std::io::Write>(
    src: R,
    budget: impl Into<truncate::BudgetRequest>,
    out: W,
    index: bool,
    frame_limit: usize,
    mut each: impl FnMut(TruncateEvent),
) -> Result<TruncateSummary> {
    let request = budget.into();
    // A budget that does not wait for the stream's frame rate is checked before any byte.
    let mut budget = match request {
        truncate::BudgetRequest::Rate { fps: None, .. } => None,
        r => Some(resolve_budget(r, &SequenceInfo::default())?),
    };
    let mut demux = container::ztm::ZtmDemuxer::new(src).with_frame_limit(frame_limit);
    let mut mux: Option<container::ztm::ZtmMuxer<W>> = None;
    let mut out = Some(out);
    let mut summary = TruncateSummary::default();
    let mut lost = Vec::new();
    let mut order = container::FrameOrder::default();
    loop {
        let f = demux.next_frame()?;
        // The sequence header comes first, so it is known by the first frame (or never).
        if mux.is_none() {
            let seq = demux.sequence().cloned().unwrap_or_default();
            if budget.is_none() {
                budget = Some(resolve_budget(request, &seq)?);
            }
            mux = Some(container::ztm::ZtmMuxer::new(out.take().expect("once"), &seq, index)?);
        }
        let (Some(f), Some(m), Some(b)) = (f, mux.as_mut(), budget) else { break };
        match carry_over(f, b, m, &mut order)? {
            Ok(kept) => {
                summary.frames += 1;
                if let truncate::Budget::BytesPerFrame(limit) = b
                    && kept.4 > limit
                {
                    summary.over_budget += 1;
                    if summary.over_budget_first.len() < 10 {
                        summary.over_budget_first.push(kept.0);
                    }
                }
                each(TruncateEvent::Frame(kept));
            }
            Err(issues) => {
                summary.lost += 1;
                for i in &issues {
                    each(TruncateEvent::Lost(i.clone()));
                }
                // Kept for the error below only while no frame has been carried over.
                if summary.frames == 0 && lost.len() < 3 {
                    lost.extend(issues);
                }
            }
        }
    }
    summary.stream_issues = demux.stream_issues().to_vec();
    summary.budget = budget;
    if summary.frames == 0 && summary.lost > 0 {
        return nothing_carried_over(&lost);
    }
    let mut mux = mux.expect("made at the first frame or the end");
    mux.finish()?;
    summary.bytes = mux.position();
    Ok(summary)
}

/// A `Write` into a shared buffer, so a boxed muxer's output can be taken back.
#[derive(Clone, Default)]
pub struct SharedBuf(std::rc::Rc<std::cell::RefCell<Vec<u8>>>);

impl SharedBuf {
    /// Everything written so far, leaving the buffer empty.
    pub fn take(&self) -> Vec<u8> {
        std::mem::take(&mut self.0.borrow_mut())
    }
}

impl std::io::Write for SharedBuf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
