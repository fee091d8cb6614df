//! A frame's parts (spec §7.1): the header, the base-mesh unit and the pass units, as byte
//! ranges. Containers carry the parts in separate chunks and join them back for the decoder.

use super::header::FrameHeader;
use super::reader::{ByteReader, put_uv};
use crate::error::Result;

/// The parts of a frame bitstream.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FrameParts {
    /// `frame_header()` (§7.2).
    pub header: Vec<u8>,
    /// `base_mesh_unit()` (§7.3), without its size prefix.
    pub base: Vec<u8>,
    /// `pass_unit(n)` for n = 0.. (§7.4), without size prefixes.
    pub passes: Vec<Vec<u8>>,
}

impl FrameParts {
    /// Splits a frame bitstream. A trailing incomplete pass unit is dropped.
    pub fn split(bytes: &[u8]) -> Result<FrameParts> {
        let mut r = ByteReader::new(bytes);
        FrameHeader::read(&mut r)?;
        let header = bytes[..r.pos()].to_vec();
        let base = r.sized("frame: base_mesh_unit")?.to_vec();
        let mut passes = Vec::new();
        while !r.is_empty() {
            match r.sized("frame: pass_unit") {
                Ok(p) => passes.push(p.to_vec()),
                Err(_) => break,
            }
        }
        Ok(FrameParts { header, base, passes })
    }

    /// Joins the parts, with the first `passes` pass units, into a frame bitstream.
    pub fn join(&self, passes: usize) -> Vec<u8> {
        let n = passes.min(self.passes.len());
        let size =
            self.header.len() + self.base.len() + self.passes[..n].iter().map(|p| p.len() + 5).sum::<usize>() + 5;
        let mut out = Vec::with_capacity(size);
        out.extend_from_slice(&self.header);
        put_uv(&mut out, self.base.len() as u64);
        out.extend_from_slice(&self.base);
        for p in &self.passes[..n] {
            put_uv(&mut out, p.len() as u64);
            out.extend_from_slice(p);
        }
        out
    }

    /// The units in stream order: the header, the base-mesh unit, then each pass unit (what a
    /// container carries one chunk or buffer view each).
    pub fn units(&self) -> impl Iterator<Item = &[u8]> {
        [&self.header[..], &self.base[..]].into_iter().chain(self.passes.iter().map(Vec::as_slice))
    }

    /// Parses the header part.
    pub fn parse_header(&self) -> Result<FrameHeader> {
        FrameHeader::read(&mut ByteReader::new(&self.header))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EncoderConfig, encode_frame, mesh::synth};

    #[test]
    fn verify_split_join() {
        let enc = encode_frame(&synth::blob(2, 0.0), &EncoderConfig::default()).unwrap();
        let parts = FrameParts::split(&enc.bytes).unwrap();
        assert_eq!(parts.passes.len(), enc.pass_ends.len() - 1);
        assert_eq!(parts.join(usize::MAX), enc.bytes);
        for k in 0..=parts.passes.len() {
            assert_eq!(parts.join(k), enc.truncated(k));
        }
    }
}
