//! Containers: how frames travel in a sequence (spec §11, §12).
//!
//! A [`Muxer`] takes whole frames ([`FrameParts`]); a [`Demuxer`] gives them back, each with the
//! passes that arrived whole and a list of what went wrong. The CLI and the daemon use only these
//! traits; [`ContainerFormat`] picks the implementation by file extension or by probing the
//! first bytes:
//!
//! | format | module | what it is |
//! |---|---|---|
//! | `.ztm` | [`ztm`] | the native stream: signature, then CRC-checked chunks with sync markers; streamable, optional trailing index |
//! | `.glb` | [`glb`] | glTF carriage: each frame's base mesh as plain glTF geometry, the passes in buffer views named by the `ZTMESH_zerotree` extension |

pub mod chunk;
pub mod glb;
pub mod truncate;
pub mod ztm;

use crate::bitstream::FrameParts;
use crate::error::{Error, Result};
use std::path::Path;

/// Stream-level facts written at the start of a sequence (spec §11.4). Frame headers stay
/// authoritative for decoding; this is for players and tools.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct SequenceInfo {
    /// Frames in the sequence; 0 when unknown (a live stream).
    pub frame_count: u32,
    /// The frame rate's numerator: the rate is `fps_num / fps_den`, 0/0 when unknown.
    pub fps_num: u32,
    /// The frame rate's denominator (0 when unknown).
    pub fps_den: u32,
    /// The encoder's settings, for display (decoding never needs them): its profile code
    /// (§8.1), and in the fields below its levels, bit depth, frame mode and QPs.
    pub profile: u8,
    /// Subdivision levels.
    pub levels: u8,
    /// Bits per base-mesh coordinate.
    pub bitdepth: u8,
    /// `frame_mode` (§8.1): 0 global, 1 local, 2 normal.
    pub frame_mode: u8,
    /// One QP per component.
    pub qp: Vec<u8>,
}

impl SequenceInfo {
    /// The frame rate in frames per second; `None` when the stream records none.
    pub fn frame_rate(&self) -> Option<f64> {
        (self.fps_num > 0 && self.fps_den > 0).then(|| self.fps_num as f64 / self.fps_den as f64)
    }
}

/// What rate control was asked for a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateTarget {
    /// At most this many container bytes for the frame.
    Bytes(u64),
    /// At least this D1 PSNR (dB) against the input frame.
    D1Psnr(f64),
}

/// What rate control aimed at and reached for one frame: the RATE_CONTROL chunk (spec §11.3).
/// Informative: decoding never needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateNote {
    /// What rate control aimed at.
    pub target: RateTarget,
    /// The frame's container bytes (a byte target) or its D1 PSNR in dB (a PSNR target), as
    /// encoded.
    pub achieved: f64,
    /// The QP chosen.
    pub qp: u8,
    /// Passes the encoder kept.
    pub passes: u32,
    /// Whether the target was reached.
    pub met: bool,
}

impl RateNote {
    /// The chunk payload: `kind` u8 (1 bytes, 2 D1 PSNR), `met` u8, `qp` u8, `passes` uv,
    /// `target` f64 LE, `achieved` f64 LE.
    pub fn to_bytes(&self) -> Vec<u8> {
        let (kind, target) = match self.target {
            RateTarget::Bytes(n) => (1u8, n as f64),
            RateTarget::D1Psnr(p) => (2u8, p),
        };
        let mut out = vec![kind, self.met as u8, self.qp];
        crate::bitstream::put_uv(&mut out, self.passes as u64);
        out.extend_from_slice(&target.to_le_bytes());
        out.extend_from_slice(&self.achieved.to_le_bytes());
        out
    }

    /// Reads a RATE_CONTROL payload (§11.8); a malformed one is an error saying why.
    pub fn parse(p: &[u8]) -> Result<RateNote> {
        let bad = |what: &str| Error::Decode(format!("rate-control chunk: {what}"));
        let mut r = crate::bitstream::ByteReader::new(p);
        let kind = r.u8("kind")?;
        let met = r.u8("met")?;
        let qp = r.u8("qp")?;
        let passes = r.uv("passes")?;
        let target = r.f64("target")?;
        let achieved = r.f64("achieved")?;
        if !r.is_empty() {
            return Err(bad("trailing bytes"));
        }
        if met > 1 || qp > 51 || !target.is_finite() || !achieved.is_finite() {
            return Err(bad("field out of range"));
        }
        let target = match kind {
            1 if target >= 0.0 && target <= u64::MAX as f64 => RateTarget::Bytes(target as u64),
            2 => RateTarget::D1Psnr(target),
            _ => return Err(bad("unknown target kind")),
        };
        Ok(RateNote { target, achieved, qp, passes, met: met == 1 })
    }
}

/// A frame as a demuxer delivers it.
#[derive(Clone, Debug, PartialEq)]
pub struct DemuxedFrame {
    /// The frame's index in the stream.
    pub index: u32,
    /// The frame's parts, with the passes that arrived whole and in order; `None` when the header
    /// or the base mesh was lost, so the frame cannot be decoded at all.
    pub parts: Option<FrameParts>,
    /// The pass count the muxer declared for this frame (from the frame-end chunk), if seen.
    pub declared_passes: Option<u32>,
    /// What was wrong with this frame's chunks (CRC failures, gaps, strays).
    pub issues: Vec<String>,
    /// The rate-control note, if the encoder wrote one.
    pub rate: Option<RateNote>,
    /// Whether the container checked the frame's bytes against CRCs (`.ztm` chunks, GLB
    /// buffer views from version 2 of the extension); damage in an unchecked frame is found only
    /// where it stops the decode.
    pub checked: bool,
}

impl DemuxedFrame {
    /// The frame bitstream with every pass that arrived.
    pub fn bitstream(&self) -> Option<Vec<u8>> {
        self.parts.as_ref().map(|p| p.join(usize::MAX))
    }
}

/// Writes frames into a container.
pub trait Muxer {
    /// Appends frame `index` with all of its passes.
    fn write_frame(&mut self, index: u32, frame: &FrameParts) -> Result<()>;
    /// [`Muxer::write_frame`] with a rate-control note; a format without a place for notes
    /// (GLB) drops it.
    fn write_frame_noted(&mut self, index: u32, frame: &FrameParts, note: Option<&RateNote>) -> Result<()> {
        let _ = note;
        self.write_frame(index, frame)
    }
    /// Completes the container (index, trailer, flush). No frame may follow.
    fn finish(&mut self) -> Result<()>;
}

/// §11.5 rule 5 for whatever writes frames out (a muxer, `decode`, `truncate`): frame indices
/// increase, so each frame taken must be above every one taken before.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameOrder {
    highest: Option<u32>,
}

impl FrameOrder {
    /// Takes `index` where it is above every index taken before; otherwise `Err` with the
    /// highest one, and `index` is not taken.
    pub fn admit(&mut self, index: u32) -> std::result::Result<(), u32> {
        match self.highest {
            Some(h) if index <= h => Err(h),
            _ => {
                self.highest = Some(index);
                Ok(())
            }
        }
    }

    /// [`FrameOrder::admit`] for a muxer, which refuses such a frame with an error.
    pub fn admit_to_write(&mut self, index: u32) -> Result<()> {
        self.admit(index).map_err(|h| {
            Error::Config(format!("frame index {index} after frame {h}: a stream's frame indices must increase"))
        })
    }
}

/// Reads frames out of a container.
///
/// Recovery: damage inside one frame's chunks is reported in that frame's
/// [`DemuxedFrame::issues`] and never ends the stream; `Ok(None)` means the input is exhausted.
/// `Err` is reserved for I/O errors and for inputs that are not this container at all.
pub trait Demuxer {
    /// The sequence header, once read (`None` if it was lost or has not arrived).
    fn sequence(&self) -> Option<&SequenceInfo>;
    /// The next frame in stream order.
    fn next_frame(&mut self) -> Result<Option<DemuxedFrame>>;
    /// Damage not attributable to any frame (corrupt bytes between frames, a damaged tail).
    fn stream_issues(&self) -> &[String];
}

/// The container formats ztmesh reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContainerFormat {
    /// The `.ztm` chunk stream (spec §11).
    Ztm,
    /// The GLB carriage (spec §12).
    Glb,
}

impl ContainerFormat {
    /// The format an output path's extension names (`.ztm`, `.glb`), if any.
    pub fn from_path(path: &Path) -> Option<ContainerFormat> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "ztm" => Some(ContainerFormat::Ztm),
            "glb" => Some(ContainerFormat::Glb),
            _ => None,
        }
    }

    /// Recognises a container by its first bytes.
    pub fn probe(head: &[u8]) -> Option<ContainerFormat> {
        if head.starts_with(&chunk::SIGNATURE) {
            Some(ContainerFormat::Ztm)
        } else if head.starts_with(b"glTF") {
            Some(ContainerFormat::Glb)
        } else {
            None
        }
    }

    /// A muxer writing to `out`.
    pub fn muxer<W: std::io::Write + 'static>(self, out: W, seq: &SequenceInfo) -> Result<Box<dyn Muxer>> {
        Ok(match self {
            ContainerFormat::Ztm => Box::new(ztm::ZtmMuxer::new(out, seq, true)?),
            ContainerFormat::Glb => Box::new(glb::GlbMuxer::new(out, seq)),
        })
    }
}

/// A demuxer over bytes in memory, chosen by probing them.
pub fn demuxer(bytes: Vec<u8>) -> Result<Box<dyn Demuxer>> {
    match ContainerFormat::probe(&bytes) {
        Some(ContainerFormat::Ztm) => Ok(Box::new(ztm::ZtmDemuxer::new(std::io::Cursor::new(bytes)))),
        Some(ContainerFormat::Glb) => Ok(Box::new(glb::GlbDemuxer::new(&bytes)?)),
        None => Err(Error::Decode("container: not a ztmesh stream (.ztm signature or GLB)".into())),
    }
}

/// Reads every frame of a container in memory.
pub fn read_all(bytes: Vec<u8>) -> Result<(Option<SequenceInfo>, Vec<DemuxedFrame>, Vec<String>)> {
    let mut d = demuxer(bytes)?;
    let mut frames = Vec::new();
    while let Some(f) = d.next_frame()? {
        frames.push(f);
    }
    Ok((d.sequence().cloned(), frames, d.stream_issues().to_vec()))
}
