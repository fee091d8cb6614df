//! The frame bitstream (spec §7): header, base-mesh unit, pass units.
//!
//! ```text
//! frame()            §7.1
//!   frame_header()   §7.2
//!   base_unit_size   uv
//!   base_mesh_unit() §7.3
//!   while (more data)
//!     pass_size      uv
//!     pass_unit()    §7.4
//! ```
//! Cutting a frame after any whole pass unit leaves a valid frame (the stream is embedded).

pub mod base;
pub mod frame;
pub mod header;
pub mod pass;
pub mod reader;

pub use base::BaseMesh;
pub use frame::FrameParts;
pub use header::FrameHeader;
pub use reader::{ByteReader, put_uv};
