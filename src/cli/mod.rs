//! Command implementations that are too long for `main.rs`'s match; binary-only (progress bars
//! and terminal output live here, never in the library).

pub mod eval;
