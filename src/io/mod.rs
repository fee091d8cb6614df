//! File formats around the codec that are not meshes: NumPy `.npz` for coefficient dumps, and
//! the CSV tables of the evaluation tools.

pub mod csv;
pub mod frames;
pub mod npz;
