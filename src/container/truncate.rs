//! Dropping passes without re-encoding (spec §11.7): the per-frame budget rules that
//! `ztmesh truncate` and the relay share.

use super::chunk;
use crate::bitstream::FrameParts;

/// How much of each frame to keep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// At most this many passes per frame.
    Passes(u32),
    /// At most this many container bytes per frame (its chunks, frame header to frame end). The
    /// header and base mesh are always kept, even when they alone exceed the budget.
    BytesPerFrame(u64),
}

impl Budget {
    /// The byte budget for a bit rate in kbit/s at a frame rate.
    pub fn from_rate(kbps: f64, fps: f64) -> Budget {
        Budget::BytesPerFrame((kbps * 1000.0 / 8.0 / fps).max(0.0) as u64)
    }
}

/// Container bytes of a frame with its first `k` passes.
pub fn frame_bytes(index: u32, parts: &FrameParts, k: usize) -> u64 {
    let mut n = chunk::encoded_len(index, 0, parts.header.len()) + chunk::encoded_len(index, 0, parts.base.len());
    for (i, p) in parts.passes.iter().take(k).enumerate() {
        n += chunk::encoded_len(index, i as u32, p.len());
    }
    (n + chunk::encoded_len(index, 0, 1)) as u64
}

/// How many of the frame's passes fit the budget.
pub fn passes_to_keep(index: u32, parts: &FrameParts, budget: Budget) -> usize {
    match budget {
        Budget::Passes(k) => (k as usize).min(parts.passes.len()),
        Budget::BytesPerFrame(b) => {
            let mut k = 0;
            while k < parts.passes.len() && frame_bytes(index, parts, k + 1) <= b {
                k += 1;
            }
            k
        }
    }
}

/// The frame cut to its first `k` passes.
pub fn cut(parts: &FrameParts, k: usize) -> FrameParts {
    FrameParts {
        header: parts.header.clone(),
        base: parts.base.clone(),
        passes: parts.passes[..k.min(parts.passes.len())].to_vec(),
    }
}
