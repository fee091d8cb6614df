//! Remeshing: from an input mesh to a base mesh, its subdivision hierarchy and displacements.
//!
//! - [`simplify`]: the base-mesh target and [`decimate`](fn@decimate);
//! - [`decimate`](mod@decimate): topology-preserving QEM edge collapse, its queue a
//!   [`radix_heap`];
//! - [`grid`]: position quantization onto the integer grid the codec works in (V-DMC style);
//! - [`subdivide`]: mid-point subdivision in V-DMC TM order and the vertex hierarchy (spec §9.1);
//! - [`bvh`]: exact closest point and nearest line hit on a triangle mesh;
//! - [`fit`]: base-mesh fitting, least squares through the subdivision operator (V-DMC style);
//! - [`displace`]: displacements from the subdivided base to the input surface (closest point or
//!   along the normal).

pub mod bvh;
pub mod cells;
pub mod decimate;
pub mod displace;
pub mod fit;
pub mod grid;
pub mod morton;
pub mod radix_heap;
pub mod simplify;
pub mod subdivide;

pub use displace::DisplacementMethod;
pub use fit::{FitConfig, FitReport};
pub use grid::GridTransform;
pub use simplify::{BaseTarget, decimate};
pub use subdivide::Hierarchy;
