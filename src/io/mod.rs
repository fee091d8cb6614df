//! File formats around the codec that are not meshes: NumPy `.npz` for coefficient dumps.

pub mod frames;
pub mod npz;
