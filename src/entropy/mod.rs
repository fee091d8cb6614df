//! Entropy coding: bit packing ([`bits`]), the adaptive range coder ([`arith`]) and RLGR
//! ([`rlgr`]).
//!
//! Symbol coding goes through the [`SymbolWriter`] trait so that the zerotree passes can code
//! into bytes ([`arith::RangeEncoder`]) or only count bits ([`arith::BitCounter`]), and so that
//! context selection stays outside the coder: a profile picks the [`AdaptiveModel`], the coder
//! codes with it.

pub mod arith;
pub mod bits;
pub mod rlgr;

pub use arith::{AdaptiveModel, BitCounter, RangeDecoder, RangeEncoder, SymbolWriter};
pub use bits::{BitReader, BitWriter};
