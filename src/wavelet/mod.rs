//! The wavelet stage: displacement coordinates ([`frame`]) and the lifting transform ([`lifting`]).

pub mod frame;
pub mod lifting;

pub use frame::{DisplacementFrame, LocalFrames};
