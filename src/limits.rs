//! Decoder limits (spec §10).
//!
//! Every size the decoder reads from a stream is checked against these bounds *before* anything
//! is allocated, so a hostile stream can make the decoder allocate at most what a legitimate
//! stream of these bounds would.

/// Most vertices a base mesh may have. Spec §10.
pub const MAX_BASE_VERTICES: u64 = 1 << 22;
/// Most faces a base mesh may have. Spec §10.
pub const MAX_BASE_FACES: u64 = 1 << 23;
/// Most subdivision levels. Spec §10.
pub const MAX_LEVELS: u8 = 6;
/// Most faces of the fully subdivided mesh (base faces × 4^levels). Spec §10.
pub const MAX_SUBDIVIDED_FACES: u64 = 1 << 24;
/// Largest zerotree start exponent: T0 = 2^k0 with k0 ≤ this. Spec §10.
pub const MAX_T0_EXPONENT: u8 = 24;
/// Largest pass delay of a component (`delay[c]`, spec §8.1): 3 bits of `component_flags`.
pub const MAX_PASS_DELAY: u8 = 7;
/// Largest magnitude of a quantized coefficient (LoD 0 included). Spec §10.
pub const MAX_COEFF_MAGNITUDE: u32 = (1 << (MAX_T0_EXPONENT as u32 + 1)) - 1;
/// Range of the position bit depth. Spec §8.1.
pub const BITDEPTH_RANGE: std::ops::RangeInclusive<u8> = 6..=16;
/// Range of the quantization parameter. Spec §8.1.
pub const QP_RANGE: std::ops::RangeInclusive<i32> = 0..=51;
