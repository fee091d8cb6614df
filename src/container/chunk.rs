//! Chunk framing of the `.ztm` stream (spec §11.2).
//!
//! ```text
//! chunk()
//!   sync            f(32) = A5 5A 54 43 ("\xA5ZTC")
//!   chunk_type      u8          bit 7: ancillary (a decoder may ignore it)
//!   frame_index     uv
//!   pass_index      uv
//!   payload_size    uv          ≤ MAX_PAYLOAD
//!   payload         bytes(payload_size)
//!   crc             u32 (LE)    CRC-32 (ISO-HDLC) of chunk_type .. payload
//! ```
//! [`parse`] is push-style and does no I/O: given the bytes at hand it returns a whole chunk, asks
//! for more, or reports corruption and how far to skip before looking for the next sync marker.
//! The CRC is what makes resync safe: a sync pattern that occurs by chance inside a payload does
//! not start a chunk whose CRC matches (odds 2^-32).

use crate::bitstream::put_uv;

/// The file signature, before the first chunk (spec §11.1).
pub const SIGNATURE: [u8; 8] = [0x8A, b'Z', b'T', b'M', 0x0D, 0x0A, 0x1A, 0x0A];
/// The sync marker that starts every chunk.
pub const SYNC: [u8; 4] = [0xA5, b'Z', b'T', b'C'];
/// Largest payload a decoder accepts (spec §10).
pub const MAX_PAYLOAD: u32 = 1 << 26;
/// Largest frame index (spec §10).
pub const MAX_FRAME_INDEX: u32 = (1 << 31) - 1;
/// Bit 7 of `chunk_type`: the chunk is ancillary.
pub const ANCILLARY: u8 = 0x80;
/// When CRC checks are skipped: never in normal builds, always under `cfg(fuzzing)` so the fuzzer
/// can reach the code behind the CRC.
pub const CHECKSUM_DISABLED: bool = cfg!(fuzzing);

/// Chunk types (spec §11.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ChunkType {
    /// 0x01: the sequence header (§11.4).
    SequenceHeader,
    /// 0x02: a frame's `frame_header()`.
    FrameHeader,
    /// 0x03: a frame's `base_mesh_unit()`.
    BaseMesh,
    /// 0x04: a frame's `pass_unit(n)`.
    Pass,
    /// 0x05: how many pass chunks the muxer wrote for the frame.
    FrameEnd,
    /// 0x81: the trailing index of frame offsets (§11.6, ancillary).
    Index,
    /// 0x82: the offset of the INDEX chunk (ancillary).
    IndexPointer,
    /// Informative rate-control note of a frame (ancillary).
    RateControl,
    /// A reserved code: skipped, and reported when critical (bit 7 clear).
    Unknown(u8),
}

impl ChunkType {
    /// The `chunk_type` byte.
    pub fn code(self) -> u8 {
        match self {
            ChunkType::SequenceHeader => 0x01,
            ChunkType::FrameHeader => 0x02,
            ChunkType::BaseMesh => 0x03,
            ChunkType::Pass => 0x04,
            ChunkType::FrameEnd => 0x05,
            ChunkType::Index => 0x81,
            ChunkType::IndexPointer => 0x82,
            ChunkType::RateControl => 0x83,
            ChunkType::Unknown(c) => c,
        }
    }

    /// The type of a `chunk_type` byte; unknown codes are kept as [`ChunkType::Unknown`].
    pub fn from_code(c: u8) -> ChunkType {
        match c {
            0x01 => ChunkType::SequenceHeader,
            0x02 => ChunkType::FrameHeader,
            0x03 => ChunkType::BaseMesh,
            0x04 => ChunkType::Pass,
            0x05 => ChunkType::FrameEnd,
            0x81 => ChunkType::Index,
            0x82 => ChunkType::IndexPointer,
            0x83 => ChunkType::RateControl,
            c => ChunkType::Unknown(c),
        }
    }

    /// Whether a decoder may ignore the chunk without loss (bit 7 set).
    pub fn is_ancillary(self) -> bool {
        self.code() & ANCILLARY != 0
    }
}

/// A parsed chunk, borrowing its payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chunk<'a> {
    /// What the payload is.
    pub kind: ChunkType,
    /// The frame it belongs to (0 for stream-level chunks).
    pub frame: u32,
    /// The pass number of a PASS chunk (0 otherwise).
    pub pass: u32,
    /// The payload, CRC-checked.
    pub payload: &'a [u8],
}

/// Appends one chunk.
pub fn write(out: &mut Vec<u8>, kind: ChunkType, frame: u32, pass: u32, payload: &[u8]) {
    out.extend_from_slice(&SYNC);
    let start = out.len();
    out.push(kind.code());
    put_uv(out, frame as u64);
    put_uv(out, pass as u64);
    put_uv(out, payload.len() as u64);
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// The size of a chunk with this header and payload size.
pub fn encoded_len(frame: u32, pass: u32, payload: usize) -> usize {
    let uv = |v: u64| (64 - v.max(1).leading_zeros() as usize).div_ceil(7);
    4 + 1 + uv(frame as u64) + uv(pass as u64) + uv(payload as u64) + payload + 4
}

/// What [`parse`] found at the start of a buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Parsed<'a> {
    /// A whole, CRC-checked chunk of `len` bytes.
    Chunk {
        /// The chunk.
        chunk: Chunk<'a>,
        /// Its size in the buffer, CRC included.
        len: usize,
    },
    /// The buffer ends inside what may be a chunk: more bytes are needed.
    Incomplete,
    /// No valid chunk starts here: skip `skip` bytes (≥ 1) and look for the next sync marker.
    Corrupt {
        /// Bytes to skip.
        skip: usize,
        /// What was wrong.
        what: String,
    },
}

/// Reads a `uv` from `buf` at `*pos`: `Ok(None)` if the buffer ends first, `Err` if malformed.
fn uv(buf: &[u8], pos: &mut usize) -> Result<Option<u32>, String> {
    let mut v: u64 = 0;
    for i in 0..5 {
        let Some(&b) = buf.get(*pos) else { return Ok(None) };
        *pos += 1;
        v |= ((b & 0x7F) as u64) << (7 * i);
        if b & 0x80 == 0 {
            return u32::try_from(v).map(Some).map_err(|_| "uv exceeds 2^32 - 1".to_string());
        }
    }
    Err("uv longer than 5 bytes".into())
}

/// Distance from the start of `buf` (after its first byte) to the next possible sync marker.
fn next_sync(buf: &[u8]) -> usize {
    buf.iter().skip(1).position(|&b| b == SYNC[0]).map_or(buf.len().max(1), |p| p + 1)
}

/// Parses the chunk at the start of `buf` (spec §11.2, §11.5).
pub fn parse(buf: &[u8]) -> Parsed<'_> {
    let corrupt = |what: String| Parsed::Corrupt { skip: next_sync(buf), what };
    let n = buf.len().min(4);
    if buf[..n] != SYNC[..n] {
        return corrupt("container: no sync marker".into());
    }
    if buf.len() < 5 {
        return Parsed::Incomplete;
    }
    let kind = ChunkType::from_code(buf[4]);
    let mut pos = 5;
    let mut fields = [0u32; 3];
    for f in &mut fields {
        match uv(buf, &mut pos) {
            Ok(Some(v)) => *f = v,
            Ok(None) => return Parsed::Incomplete,
            Err(e) => return corrupt(format!("container: chunk header: {e}")),
        }
    }
    let [frame, pass, size] = fields;
    if size > MAX_PAYLOAD || frame > MAX_FRAME_INDEX {
        return corrupt(format!(
            "container: chunk claims {size} payload bytes / frame {frame} (limits {MAX_PAYLOAD} / {MAX_FRAME_INDEX})"
        ));
    }
    // Checked: pos ≤ 20 and size ≤ 2^26, so this cannot overflow, but keep it explicit.
    let Some(end) = pos.checked_add(size as usize) else { return corrupt("container: size overflow".into()) };
    let Some(total) = end.checked_add(4) else { return corrupt("container: size overflow".into()) };
    if buf.len() < total {
        return Parsed::Incomplete;
    }
    let stored = u32::from_le_bytes([buf[end], buf[end + 1], buf[end + 2], buf[end + 3]]);
    let computed = crc32fast::hash(&buf[4..end]);
    if stored != computed && !CHECKSUM_DISABLED {
        return corrupt(format!(
            "container: CRC mismatch in {:?} chunk claiming frame {frame} pass {pass} (stored {stored:08x}, computed {computed:08x})",
            kind
        ));
    }
    Parsed::Chunk { chunk: Chunk { kind, frame, pass, payload: &buf[pos..end] }, len: total }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_round_trip_and_len() {
        let mut b = Vec::new();
        write(&mut b, ChunkType::Pass, 300, 7, b"hello");
        assert_eq!(b.len(), encoded_len(300, 7, 5));
        match parse(&b) {
            Parsed::Chunk { chunk, len } => {
                assert_eq!(len, b.len());
                assert_eq!(chunk, Chunk { kind: ChunkType::Pass, frame: 300, pass: 7, payload: b"hello" });
            }
            other => panic!("{other:?}"),
        }
        for cut in 0..b.len() {
            assert_eq!(parse(&b[..cut]), Parsed::Incomplete, "prefix {cut}");
        }
    }

    #[test]
    fn verify_corruption_is_detected_and_skippable() {
        let mut b = Vec::new();
        write(&mut b, ChunkType::BaseMesh, 1, 0, &[1, 2, 3, 4, 5, 6]);
        for i in 4..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                match parse(&c) {
                    Parsed::Corrupt { skip, .. } => assert!(skip >= 1),
                    Parsed::Incomplete => {} // a size field grown past the buffer
                    Parsed::Chunk { .. } => panic!("flip at byte {i} bit {bit} not detected"),
                }
            }
        }
        assert!(matches!(parse(b"garbage"), Parsed::Corrupt { .. }));
    }

    #[test]
    fn verify_ancillary_bit() {
        assert!(ChunkType::Index.is_ancillary());
        assert!(!ChunkType::Pass.is_ancillary());
        assert!(ChunkType::from_code(0x9F).is_ancillary());
    }
}
