//! Dropping passes without re-encoding (spec §11.7): the per-frame budget rules that
//! `ztmesh truncate` and the relay share. `truncate` also cuts inside a pass, at its sub-pass
//! boundaries (§7.4.1), where a byte budget ends mid-pass; the relay forwards whole passes.

use super::chunk;
use crate::bitstream::{FrameParts, pass};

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

/// A budget as a user asks for it: a bit rate may leave the frame rate to the stream, whose
/// sequence header records the rate it was captured at (§11.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BudgetRequest {
    /// A budget given directly.
    Budget(Budget),
    /// `kbps` kbit/s at `fps` frames per second, or at the stream's frame rate where `None`.
    Rate {
        /// The rate, in kbit/s.
        kbps: f64,
        /// Frames per second; `None` for the stream's own.
        fps: Option<f64>,
    },
}

impl From<Budget> for BudgetRequest {
    fn from(b: Budget) -> Self {
        BudgetRequest::Budget(b)
    }
}

impl BudgetRequest {
    /// The budget, for a stream whose frame rate is `stream_fps`; an error where a bit rate
    /// has no positive frame rate to go with.
    pub fn resolve(self, stream_fps: Option<f64>) -> Result<Budget, String> {
        match self {
            BudgetRequest::Budget(b) => Ok(b),
            BudgetRequest::Rate { kbps, fps: Some(f) } if f > 0.0 && f.is_finite() => Ok(Budget::from_rate(kbps, f)),
            BudgetRequest::Rate { fps: Some(f), .. } => Err(format!("a bit rate needs a frame rate above 0, not {f}")),
            BudgetRequest::Rate { kbps, fps: None } => match stream_fps.filter(|f| *f > 0.0 && f.is_finite()) {
                Some(f) => Ok(Budget::from_rate(kbps, f)),
                None => Err("the stream records no frame rate: give one with the bit rate".into()),
            },
        }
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

/// A frame cut to a budget: whole passes, then possibly a prefix of the next one.
#[derive(Clone, Debug, PartialEq)]
pub struct Cut {
    /// The frame's parts, cut.
    pub parts: FrameParts,
    /// Whole passes kept.
    pub passes: usize,
    /// Sections (sub-passes, §7.4.1) kept of the next pass; 0 when it is dropped whole.
    pub sections: usize,
}

/// The frame cut to `budget`: the passes [`passes_to_keep`] allows and, for a byte budget, as
/// many leading sections of the next pass as still fit (a sub-pass cut, §7.4.1). A frame whose
/// header or next pass does not parse is cut at the pass boundary.
pub fn cut_to_budget(index: u32, parts: &FrameParts, budget: Budget) -> Cut {
    let k = passes_to_keep(index, parts, budget);
    let whole = Cut { parts: cut(parts, k), passes: k, sections: 0 };
    let Budget::BytesPerFrame(b) = budget else { return whole };
    let Some(next) = parts.passes.get(k) else { return whole };
    let Ok(header) = parts.parse_header() else { return whole };
    let Ok(ends) = pass::section_ends(next, k as u32, &header.plans) else { return whole };
    let used = frame_bytes(index, parts, k);
    // The last end is the whole pass, which did not fit.
    let fits = ends[..ends.len().saturating_sub(1)]
        .iter()
        .rposition(|&e| used + chunk::encoded_len(index, k as u32, e) as u64 <= b);
    match fits {
        Some(i) => {
            let mut out = whole.parts;
            out.passes.push(next[..ends[i]].to_vec());
            Cut { parts: out, passes: k, sections: i + 1 }
        }
        None => whole,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_a_bit_rate_takes_the_given_or_the_streams_frame_rate() {
        let rate = |fps| BudgetRequest::Rate { kbps: 800.0, fps };
        assert_eq!(rate(Some(10.0)).resolve(Some(25.0)), Ok(Budget::BytesPerFrame(10_000)));
        assert_eq!(rate(None).resolve(Some(25.0)), Ok(Budget::BytesPerFrame(4_000)));
        assert!(rate(None).resolve(None).unwrap_err().contains("no frame rate"));
        assert!(rate(None).resolve(Some(0.0)).is_err());
        assert!(rate(Some(0.0)).resolve(Some(25.0)).is_err());
        assert!(rate(Some(f64::NAN)).resolve(Some(25.0)).is_err());
        assert_eq!(BudgetRequest::from(Budget::Passes(2)).resolve(None), Ok(Budget::Passes(2)));
    }
}
