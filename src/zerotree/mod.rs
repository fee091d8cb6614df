//! Zerotree coding of the wavelet coefficients on the edge hierarchy (spec §9.2–9.3).
//!
//! - [`tree`]: the [`EdgeTree`], one tree per base edge;
//! - [`component`]: the per-component EZW state, dominant and subordinate passes, encoder and
//!   decoder side by side so that they visibly mirror each other;
//! - [`frame`]: all components of a frame, pass by pass, with LoD 0 in its own section of the
//!   first pass (`paper`) or inside the passes (`ctx`).
//!
//! This work is based on: J. M. Shapiro, "Embedded image coding using zerotrees of wavelet
//! coefficients", IEEE TSP 1993; and "Zerotree Coding of Subdivision Wavelet Coefficients in
//! Dynamic Time-Varying Meshes" (the paper this crate implements as profile `paper`).

pub mod component;
pub mod frame;
pub mod tree;

pub use component::{PassStats, Symbol};
pub use frame::{ComponentPass, ComponentPlan, PassUnit, ZerotreeDecoder, ZerotreeEncoder, plan, plan_delayed};
pub use tree::EdgeTree;

/// The coding profile (spec §8.1 `profile`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Profile {
    /// The paper's coder: one adaptive 4-symbol model per component, raw or RLGR refinement.
    Paper,
    /// Context modelling (spec §9.3.5, §9.3.6): the dominant symbol is binarised and each
    /// decision has adaptive binary models chosen by the parent's state, the level, the
    /// siblings and (for the sign) the neighbours' signs; refinement bits are range coded by
    /// age and level. The default.
    #[default]
    Ctx,
}

impl Profile {
    /// The `profile` code (spec §8.1).
    pub fn code(self) -> u8 {
        match self {
            Profile::Paper => 0,
            Profile::Ctx => 1,
        }
    }
    /// The profile of a `profile` code, `None` for a reserved one.
    pub fn from_code(c: u8) -> Option<Profile> {
        match c {
            0 => Some(Profile::Paper),
            1 => Some(Profile::Ctx),
            _ => None,
        }
    }
}
