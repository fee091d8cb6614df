//! The native `.ztm` stream (spec §11): a signature, then chunks.
//!
//! ```text
//! ztm_stream()
//!   signature                      f(64)   8A 5A 54 4D 0D 0A 1A 0A
//!   chunk(SEQUENCE_HEADER)
//!   for each frame f:
//!     chunk(FRAME_HEADER, f)       frame_header()      §7.2
//!     chunk(BASE_MESH, f)          base_mesh_unit()    §7.3
//!     chunk(PASS, f, n)            pass_unit(n)        §7.4, n = 0, 1, …
//!     chunk(FRAME_END, f)          uv passes written
//!   [chunk(INDEX)]                 ancillary: (frame, offset) pairs
//!   [chunk(INDEX_POINTER)]         ancillary: u64 offset of INDEX; the last 20 bytes
//! ```
//! The stream needs no index to be read front to back, so it can be written live and cut
//! anywhere; a finished file gets the index so a player can seek.

use super::chunk::{self, ChunkType, Parsed, SIGNATURE};
use super::{DemuxedFrame, Demuxer, Muxer, RateNote, SequenceInfo};
use crate::bitstream::{ByteReader, FrameParts, put_uv};
use crate::error::{Error, Result, decode_error};
use std::collections::VecDeque;
use std::io::{Read, Seek, SeekFrom, Write};

/// Largest pass index a frame can have: k0 ≤ 24 and a delay ≤ 7 give passes 0..=31 (spec §10).
pub const MAX_PASS_INDEX: u32 = crate::limits::MAX_T0_EXPONENT as u32 + crate::limits::MAX_PASS_DELAY as u32;
/// Byte size of the INDEX_POINTER chunk that ends an indexed file.
pub const INDEX_POINTER_LEN: usize = 20;

/// The sequence header's `container_version` (spec §11.4).
pub const CONTAINER_VERSION: u8 = 1;

/// Serializes a sequence header payload (spec §11.4).
pub fn sequence_payload(seq: &SequenceInfo) -> Vec<u8> {
    let mut p = vec![CONTAINER_VERSION];
    put_uv(&mut p, seq.frame_count as u64);
    put_uv(&mut p, seq.fps_num as u64);
    put_uv(&mut p, seq.fps_den as u64);
    p.extend_from_slice(&[seq.profile, seq.levels, seq.bitdepth, seq.frame_mode, seq.qp.len().min(3) as u8]);
    p.extend(seq.qp.iter().take(3));
    p
}

/// Parses a sequence header payload (spec §11.4).
pub fn parse_sequence(p: &[u8]) -> Result<SequenceInfo> {
    let mut r = ByteReader::new(p);
    let version = r.u8("sequence: version")?;
    if version != CONTAINER_VERSION {
        return Err(Error::Unsupported(format!("sequence: container version {version}")));
    }
    let frame_count = r.uv("sequence: frame_count")?;
    let fps_num = r.uv("sequence: fps_num")?;
    let fps_den = r.uv("sequence: fps_den")?;
    let b = r.bytes(5, "sequence: codec parameters")?;
    let (profile, levels, bitdepth, frame_mode, nqp) = (b[0], b[1], b[2], b[3], b[4]);
    if nqp > 3 {
        return decode_error(format!("sequence: {nqp} QPs (at most 3)"));
    }
    let qp = r.bytes(nqp as usize, "sequence: qp")?.to_vec();
    Ok(SequenceInfo { frame_count, fps_num, fps_den, profile, levels, bitdepth, frame_mode, qp })
}

/// Writes a `.ztm` stream.
pub struct ZtmMuxer<W: Write> {
    out: W,
    pos: u64,
    with_index: bool,
    /// Each frame's index and offset, for the trailing index; kept only `with_index`, so that
    /// a live stream's muxer holds nothing per frame.
    index: Vec<(u32, u64)>,
    /// The frame indices written: the next must be above them (§11.5).
    order: super::FrameOrder,
    buf: Vec<u8>,
    finished: bool,
}

impl<W: Write> ZtmMuxer<W> {
    /// Starts a stream: signature and sequence header. `with_index` adds the trailing index at
    /// [`Muxer::finish`] (leave it off for live streams that never finish).
    pub fn new(out: W, seq: &SequenceInfo, with_index: bool) -> Result<Self> {
        let mut m = ZtmMuxer {
            out,
            pos: 0,
            with_index,
            index: Vec::new(),
            order: Default::default(),
            buf: Vec::new(),
            finished: false,
        };
        m.buf.extend_from_slice(&SIGNATURE);
        chunk::write(&mut m.buf, ChunkType::SequenceHeader, 0, 0, &sequence_payload(seq));
        m.flush_buf()?;
        Ok(m)
    }

    fn flush_buf(&mut self) -> Result<()> {
        self.out.write_all(&self.buf).map_err(|e| Error::io("<ztm output>", e))?;
        self.pos += self.buf.len() as u64;
        self.buf.clear();
        Ok(())
    }

    /// The chunks of one frame, as bytes (also what a relay sends per frame).
    pub fn frame_chunks(index: u32, frame: &FrameParts, out: &mut Vec<u8>) {
        Self::frame_chunks_noted(index, frame, None, out)
    }

    /// [`ZtmMuxer::frame_chunks`] with a rate-control note, right after the frame header.
    pub fn frame_chunks_noted(index: u32, frame: &FrameParts, note: Option<&RateNote>, out: &mut Vec<u8>) {
        chunk::write(out, ChunkType::FrameHeader, index, 0, &frame.header);
        if let Some(n) = note {
            chunk::write(out, ChunkType::RateControl, index, 0, &n.to_bytes());
        }
        chunk::write(out, ChunkType::BaseMesh, index, 0, &frame.base);
        for (n, p) in frame.passes.iter().enumerate() {
            chunk::write(out, ChunkType::Pass, index, n as u32, p);
        }
        let mut end = Vec::new();
        put_uv(&mut end, frame.passes.len() as u64);
        chunk::write(out, ChunkType::FrameEnd, index, 0, &end);
    }

    /// Bytes written so far.
    pub fn position(&self) -> u64 {
        self.pos
    }

    /// The writer, taken back (after [`Muxer::finish`] it holds the whole stream).
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> Muxer for ZtmMuxer<W> {
    fn write_frame(&mut self, index: u32, frame: &FrameParts) -> Result<()> {
        self.write_frame_noted(index, frame, None)
    }

    fn write_frame_noted(&mut self, index: u32, frame: &FrameParts, note: Option<&RateNote>) -> Result<()> {
        if self.finished {
            return Err(Error::Config("ztm: write_frame after finish".into()));
        }
        // A chunk the demuxer would refuse (§11.2) is not written: the stream stays readable.
        if index > chunk::MAX_FRAME_INDEX {
            return Err(Error::Limit(format!("ztm: frame index {index} exceeds {}", chunk::MAX_FRAME_INDEX)));
        }
        if let Some(at) = frame.units().position(|u| u.len() > chunk::MAX_PAYLOAD as usize) {
            let what = match at {
                0 => "header".to_string(),
                1 => "base mesh unit".to_string(),
                n => format!("pass {}", n - 2),
            };
            return Err(Error::Limit(format!(
                "ztm: frame {index}'s {what} is more than a chunk holds ({} bytes)",
                chunk::MAX_PAYLOAD
            )));
        }
        self.order.admit_to_write(index)?;
        if self.with_index {
            self.index.push((index, self.pos));
        }
        Self::frame_chunks_noted(index, frame, note, &mut self.buf);
        self.flush_buf()
    }

    fn finish(&mut self) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        if self.with_index {
            let at = self.pos;
            let mut p = Vec::with_capacity(self.index.len() * 12 + 5);
            put_uv(&mut p, self.index.len() as u64);
            for &(f, off) in &self.index {
                put_uv(&mut p, f as u64);
                p.extend_from_slice(&off.to_le_bytes());
            }
            // The index is optional (§11.1): one longer than a chunk holds (about 5 million
            // frames) is left out, where writing it would make a whole stream read as damaged.
            if p.len() <= chunk::MAX_PAYLOAD as usize {
                chunk::write(&mut self.buf, ChunkType::Index, 0, 0, &p);
                chunk::write(&mut self.buf, ChunkType::IndexPointer, 0, 0, &at.to_le_bytes());
            }
        }
        self.flush_buf()?;
        self.out.flush().map_err(|e| Error::io("<ztm output>", e))
    }
}

/// One entry of the trailing index: a frame and the offset of its FRAME_HEADER chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndexEntry {
    /// The frame's index.
    pub frame: u32,
    /// The byte offset of its FRAME_HEADER chunk from the stream's start.
    pub offset: u64,
}

/// Reads the trailing index of a seekable `.ztm` (spec §11.6); `Ok(None)` if it has none.
pub fn read_index<R: Read + Seek>(r: &mut R) -> Result<Option<Vec<IndexEntry>>> {
    let io = |e| Error::io("<ztm input>", e);
    let len = r.seek(SeekFrom::End(0)).map_err(io)?;
    if len < (SIGNATURE.len() + INDEX_POINTER_LEN) as u64 {
        return Ok(None);
    }
    let mut tail = [0u8; INDEX_POINTER_LEN];
    r.seek(SeekFrom::Start(len - INDEX_POINTER_LEN as u64)).map_err(io)?;
    r.read_exact(&mut tail).map_err(io)?;
    let Parsed::Chunk { chunk, .. } = chunk::parse(&tail) else { return Ok(None) };
    if chunk.kind != ChunkType::IndexPointer || chunk.payload.len() != 8 {
        return Ok(None);
    }
    let at = u64::from_le_bytes(chunk.payload.try_into().expect("8 bytes"));
    let index_len = len - INDEX_POINTER_LEN as u64;
    if at >= index_len || index_len - at > chunk::MAX_PAYLOAD as u64 + 32 {
        return decode_error("ztm: index pointer out of range");
    }
    let mut buf = vec![0u8; (index_len - at) as usize];
    r.seek(SeekFrom::Start(at)).map_err(io)?;
    r.read_exact(&mut buf).map_err(io)?;
    let Parsed::Chunk { chunk, .. } = chunk::parse(&buf) else { return decode_error("ztm: index chunk is damaged") };
    if chunk.kind != ChunkType::Index {
        return decode_error("ztm: index pointer does not point at an index");
    }
    let mut p = ByteReader::new(chunk.payload);
    let n = p.uv("index: count")? as usize;
    if n > p.remaining() / 9 {
        return decode_error("index: count exceeds the chunk");
    }
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let frame = p.uv("index: frame")?;
        let off = u64::from_le_bytes(p.bytes(8, "index: offset")?.try_into().expect("8 bytes"));
        if off >= at {
            return decode_error("index: offset past the index");
        }
        out.push(IndexEntry { frame, offset: off });
    }
    Ok(Some(out))
}

/// Where one chunk of a stream lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChunkSpan {
    /// Its first byte's offset.
    pub start: usize,
    /// The offset just past its last byte.
    pub end: usize,
    /// Its type.
    pub kind: ChunkType,
    /// Its frame number.
    pub frame: u32,
    /// Its pass number.
    pub pass: u32,
}

/// The chunks of an in-memory `.ztm`, in order, up to the first damaged or incomplete one.
pub fn chunk_layout(bytes: &[u8]) -> Vec<ChunkSpan> {
    let mut out = Vec::new();
    if !bytes.starts_with(&SIGNATURE) {
        return out;
    }
    let mut pos = SIGNATURE.len();
    while let Parsed::Chunk { chunk, len } = chunk::parse(&bytes[pos..]) {
        out.push(ChunkSpan { start: pos, end: pos + len, kind: chunk.kind, frame: chunk.frame, pass: chunk.pass });
        pos += len;
    }
    out
}

/// A frame being assembled from its chunks.
struct Assembly {
    index: u32,
    header: Vec<u8>,
    base: Option<Vec<u8>>,
    passes: Vec<Vec<u8>>,
    declared: Option<u32>,
    /// A pass was lost: later passes of this frame cannot be used.
    broken: bool,
    issues: Vec<String>,
    rate: Option<RateNote>,
    /// Payload bytes held: header, base mesh and passes.
    held: usize,
}

impl Assembly {
    fn finish(self) -> DemuxedFrame {
        let mut issues = self.issues;
        let parts = match self.base {
            Some(base) => Some(FrameParts { header: self.header, base, passes: self.passes }),
            None => {
                issues.push(format!("frame {}: base mesh lost; the frame cannot be decoded", self.index));
                None
            }
        };
        DemuxedFrame {
            index: self.index,
            parts,
            declared_passes: self.declared,
            issues,
            rate: self.rate,
            checked: true,
        }
    }
}

/// Reads a `.ztm` stream front to back, from any `Read` (a file, a socket, a byte slice).
pub struct ZtmDemuxer<R: Read> {
    src: R,
    buf: Vec<u8>,
    pos: usize,
    eof: bool,
    expect_signature: bool,
    seq: Option<SequenceInfo>,
    current: Option<Assembly>,
    lost: Option<u32>,
    /// The index of the last FRAME_HEADER read: the next must be above it (§11.5).
    last_index: Option<u32>,
    ready: VecDeque<DemuxedFrame>,
    issues: Vec<String>,
    /// While damage is being skipped: what the first damaged chunk was, and the bytes skipped
    /// so far. One issue per damaged stretch, not one per false start: a damaged pass used to
    /// give a "no sync marker" line for every 0xA5 byte in it.
    skipping: Option<(String, usize)>,
    /// The most payload bytes one frame may hold ([`ZtmDemuxer::with_frame_limit`]).
    frame_limit: usize,
}

impl<R: Read> ZtmDemuxer<R> {
    /// A demuxer for a whole stream, starting at its signature.
    pub fn new(src: R) -> Self {
        Self::with_signature(src, true)
    }

    /// A demuxer that starts mid-stream at a chunk boundary (after a seek, or a live join): no
    /// signature expected.
    pub fn resume(src: R) -> Self {
        Self::with_signature(src, false)
    }

    fn with_signature(src: R, expect_signature: bool) -> Self {
        ZtmDemuxer {
            src,
            buf: Vec::new(),
            pos: 0,
            eof: false,
            expect_signature,
            seq: None,
            current: None,
            lost: None,
            last_index: None,
            ready: VecDeque::new(),
            issues: Vec::new(),
            skipping: None,
            frame_limit: usize::MAX,
        }
    }

    /// Holds at most `bytes` of one frame's payloads (header, base mesh and passes): a pass
    /// that would pass it is dropped with the frame's later passes, as a lost pass is, and
    /// reported. Without it a frame may hold up to [`MAX_PASS_INDEX`] + 1 passes of
    /// [`chunk::MAX_PAYLOAD`] bytes each (about 2 GiB), which only a stream read as it arrives
    /// (standard input, a socket), rather than a file already in memory, needs to bound.
    pub fn with_frame_limit(mut self, bytes: usize) -> Self {
        self.frame_limit = bytes;
        self
    }

    fn fill(&mut self) -> Result<()> {
        if self.pos > 0 && self.pos * 2 >= self.buf.len() {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        let old = self.buf.len();
        self.buf.resize(old + 64 * 1024, 0);
        let n = loop {
            match self.src.read(&mut self.buf[old..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(Error::io("<ztm input>", e)),
            }
        };
        self.buf.truncate(old + n);
        if n == 0 {
            self.eof = true;
        }
        Ok(())
    }

    /// Reports the damaged stretch being skipped, if any, as one issue.
    fn end_skip(&mut self) {
        if let Some((what, n)) = self.skipping.take() {
            self.note(format!("{what}; {n} bytes skipped to the next chunk"));
        }
    }

    fn note(&mut self, what: String) {
        match &mut self.current {
            Some(a) => a.issues.push(what),
            None => self.issues.push(what),
        }
    }

    fn finish_current(&mut self) {
        if let Some(a) = self.current.take() {
            self.ready.push_back(a.finish());
        }
    }

    /// A chunk that belongs to no frame being assembled: its frame's header was lost.
    fn stray(&mut self, frame: u32, what: &str) {
        if self.current.as_ref().is_some_and(|a| a.index == frame) {
            return;
        }
        if self.lost != Some(frame) {
            self.finish_current();
            self.lost = Some(frame);
            self.ready.push_back(DemuxedFrame {
                index: frame,
                parts: None,
                declared_passes: None,
                issues: vec![format!("frame {frame}: {what} chunk without its frame header (header lost)")],
                rate: None,
                checked: true,
            });
        }
    }

    fn handle(&mut self, c: chunk::Chunk<'_>) {
        match c.kind {
            ChunkType::SequenceHeader => match parse_sequence(c.payload) {
                Ok(s) => {
                    if self.seq.is_none() {
                        self.seq = Some(s);
                    }
                }
                Err(e) => self.issues.push(format!("sequence header: {e}")),
            },
            ChunkType::FrameHeader => {
                self.finish_current();
                self.lost = None;
                // Indices increase through a stream; one that does not (two streams joined,
                // say) is told, and the frame is still delivered.
                if let Some(last) = self.last_index.filter(|&l| c.frame <= l) {
                    self.issues.push(format!(
                        "frame {} follows frame {last}: frame indices do not increase (streams joined?)",
                        c.frame
                    ));
                }
                self.last_index = Some(c.frame);
                self.current = Some(Assembly {
                    held: c.payload.len(),
                    index: c.frame,
                    header: c.payload.to_vec(),
                    base: None,
                    passes: Vec::new(),
                    declared: None,
                    broken: false,
                    issues: Vec::new(),
                    rate: None,
                });
            }
            ChunkType::BaseMesh => match &mut self.current {
                Some(a) if a.index == c.frame && a.base.is_none() => {
                    a.held += c.payload.len();
                    a.base = Some(c.payload.to_vec())
                }
                Some(a) if a.index == c.frame => {
                    a.issues.push(format!("frame {}: second base-mesh chunk ignored", c.frame))
                }
                _ => self.stray(c.frame, "base-mesh"),
            },
            ChunkType::Pass => match &mut self.current {
                Some(a) if a.index == c.frame => {
                    if c.pass > MAX_PASS_INDEX {
                        a.broken = true;
                        a.issues.push(format!("frame {}: pass index {} exceeds {MAX_PASS_INDEX}", c.frame, c.pass));
                    } else if a.broken {
                        a.issues
                            .push(format!("frame {}: pass {} dropped (an earlier pass is missing)", c.frame, c.pass));
                    } else if a.base.is_none() {
                        a.broken = true;
                        a.issues.push(format!("frame {}: pass {} before the base mesh", c.frame, c.pass));
                    } else if a.held.saturating_add(c.payload.len()) > self.frame_limit {
                        a.broken = true;
                        a.issues.push(format!(
                            "frame {}: pass {} would take the frame past {} bytes; it and later passes dropped",
                            c.frame, c.pass, self.frame_limit
                        ));
                    } else if c.pass as usize == a.passes.len() {
                        a.held += c.payload.len();
                        a.passes.push(c.payload.to_vec());
                    } else {
                        a.broken = true;
                        a.issues.push(format!(
                            "frame {}: pass {} arrived where pass {} was expected; later passes dropped",
                            c.frame,
                            c.pass,
                            a.passes.len()
                        ));
                    }
                }
                _ => self.stray(c.frame, "pass"),
            },
            ChunkType::FrameEnd => match &mut self.current {
                Some(a) if a.index == c.frame => {
                    a.declared = ByteReader::new(c.payload).uv("frame end").ok();
                    self.finish_current();
                }
                _ => self.stray(c.frame, "frame-end"),
            },
            ChunkType::RateControl => match &mut self.current {
                Some(a) if a.index == c.frame => match RateNote::parse(c.payload) {
                    Ok(n) => a.rate = Some(n),
                    Err(e) => a.issues.push(format!("frame {}: {e}", c.frame)),
                },
                // Ancillary: a stray note is dropped without a word.
                _ => {}
            },
            ChunkType::Index | ChunkType::IndexPointer => {}
            ChunkType::Unknown(code) => {
                if !c.kind.is_ancillary() {
                    self.note(format!("unknown critical chunk type 0x{code:02x} skipped"));
                }
            }
        }
    }

    /// Parses one step; returns false when the input is exhausted.
    fn step(&mut self) -> Result<bool> {
        if self.expect_signature {
            while self.buf.len() - self.pos < SIGNATURE.len() && !self.eof {
                self.fill()?;
            }
            if !self.buf[self.pos..].starts_with(&SIGNATURE) {
                return Err(Error::Decode("ztm: missing .ztm signature".into()));
            }
            self.pos += SIGNATURE.len();
            self.expect_signature = false;
        }
        if self.pos == self.buf.len() {
            if self.eof {
                self.end_skip();
                return Ok(false);
            }
            self.fill()?;
            return Ok(true);
        }
        let (consumed, outcome) = match chunk::parse(&self.buf[self.pos..]) {
            Parsed::Chunk { chunk, len } => {
                // Copy out of the buffer borrow before handling.
                let owned = (chunk.kind, chunk.frame, chunk.pass, chunk.payload.to_vec());
                (len, Some(owned))
            }
            Parsed::Incomplete if !self.eof => {
                self.fill()?;
                return Ok(true);
            }
            Parsed::Incomplete => {
                self.end_skip();
                // Up to the next whole sync pattern: a chunk can start nowhere else, so resuming
                // at every A5 byte of the cut chunk's payload (as damage does, §11.5) would find
                // nothing and only report the rest of it a second time, as damage.
                let rest = self.buf.len() - self.pos;
                let skip = self.buf[self.pos + 1..]
                    .windows(chunk::SYNC.len())
                    .position(|w| w == chunk::SYNC)
                    .map_or(rest, |p| p + 1);
                self.note(format!("stream ends inside a chunk: {skip} bytes of an incomplete chunk ignored"));
                (skip, None)
            }
            Parsed::Corrupt { skip, what } => {
                match &mut self.skipping {
                    Some((_, n)) => *n += skip,
                    None => self.skipping = Some((what, skip)),
                }
                (skip, None)
            }
        };
        self.pos += consumed;
        if let Some((kind, frame, pass, payload)) = outcome {
            self.end_skip();
            self.handle(chunk::Chunk { kind, frame, pass, payload: &payload });
        }
        Ok(true)
    }
}

impl<R: Read> Demuxer for ZtmDemuxer<R> {
    fn sequence(&self) -> Option<&SequenceInfo> {
        self.seq.as_ref()
    }

    fn next_frame(&mut self) -> Result<Option<DemuxedFrame>> {
        loop {
            if let Some(f) = self.ready.pop_front() {
                return Ok(Some(f));
            }
            if !self.step()? {
                self.finish_current();
                return Ok(self.ready.pop_front());
            }
        }
    }

    fn stream_issues(&self) -> &[String] {
        &self.issues
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::sequence::{SharedBuf, sequence_info};

    /// An index longer than a chunk holds is left out, and the stream still reads clean (it
    /// was written, and the demuxer then reported a chunk over its size limit).
    #[test]
    fn an_index_longer_than_a_chunk_is_left_out() {
        let seq = sequence_info(&crate::EncoderConfig::default(), 0, (30, 1));
        let out = SharedBuf::default();
        let mut m = ZtmMuxer::new(out.clone(), &seq, true).unwrap();
        // No frames, only index entries: 6 million of about 12 bytes each.
        m.index = (0..6_000_000u32).map(|f| (f, u64::from(f) << 20)).collect();
        m.finish().unwrap();
        drop(m);
        let bytes = out.take();
        let kinds: Vec<ChunkType> = chunk_layout(&bytes).iter().map(|c| c.kind).collect();
        assert_eq!(kinds, [ChunkType::SequenceHeader], "no index chunk");
        let (_, frames, issues) = crate::container::read_all(bytes).unwrap();
        assert!(frames.is_empty() && issues.is_empty(), "{issues:?}");
        // A short index is written as before.
        let out = SharedBuf::default();
        let mut m = ZtmMuxer::new(out.clone(), &seq, true).unwrap();
        m.index = vec![(0, 8)];
        m.finish().unwrap();
        drop(m);
        let kinds: Vec<ChunkType> = chunk_layout(&out.take()).iter().map(|c| c.kind).collect();
        assert_eq!(kinds, [ChunkType::SequenceHeader, ChunkType::Index, ChunkType::IndexPointer]);
    }

    fn frame() -> FrameParts {
        let cfg = crate::EncoderConfig { levels: 1, ..Default::default() };
        FrameParts::split(&crate::encode_frame(&crate::mesh::synth::blob(2, 0.0), &cfg).unwrap().bytes).unwrap()
    }

    /// §11.5: frame indices increase. The muxer refuses one that does not (and stays usable);
    /// a live muxer (no index) holds nothing per frame; and two streams joined byte for byte
    /// demux to every frame, with the non-increasing one told as a stream issue.
    #[test]
    fn frame_indices_must_increase() {
        let seq = sequence_info(&crate::EncoderConfig::default(), 0, (30, 1));
        let f = frame();
        let out = SharedBuf::default();
        let mut m = ZtmMuxer::new(out.clone(), &seq, false).unwrap();
        m.write_frame(3, &f).unwrap();
        for back in [3, 1] {
            let e = m.write_frame(back, &f).unwrap_err().to_string();
            assert!(e.contains(&format!("frame index {back} after frame 3")) && e.contains("increase"), "{e}");
        }
        m.write_frame(7, &f).unwrap();
        assert!(m.index.is_empty(), "a live muxer keeps no index entries");
        m.finish().unwrap();
        drop(m);
        let one = out.take();
        let (_, frames, issues) = crate::container::read_all(one.clone()).unwrap();
        assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), [3, 7]);
        assert!(issues.is_empty(), "{issues:?}");
        let (_, frames, issues) = crate::container::read_all([one.clone(), one].concat()).unwrap();
        assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), [3, 7, 3, 7]);
        assert!(frames.iter().all(|f| f.parts.is_some()), "every frame is delivered");
        let order: Vec<&String> = issues.iter().filter(|i| i.contains("do not increase")).collect();
        assert_eq!(order.len(), 1, "{issues:?}");
        assert!(order[0].starts_with("frame 3 follows frame 7"), "{issues:?}");
    }
}
