//! # ztmesh
//!
//! A codec for dynamic (time-varying) triangle meshes: each frame is decimated to a base mesh,
//! subdivided back up by mid-point subdivision, and the displacements from the subdivided
//! surface to the input are lifting-transformed, quantized and coded with **zerotrees on the
//! edge hierarchy** in embedded passes.
//!
//! The modules follow the pipeline, data flowing one way:
//!
//! | stage | module | what it does |
//! |---|---|---|
//! | mesh | [`mesh`] | model, OBJ/PLY/glTF I/O, cleaning |
//! | remesh | [`remesh`] | decimation, grid quantization, subdivision hierarchy, displacements |
//! | wavelet | [`wavelet`] | local frames, lifting |
//! | quantize | [`quant`] | V-DMC TM v4 quantization |
//! | zerotree | [`zerotree`] | edge trees, dominant and subordinate passes |
//! | entropy | [`entropy`] | range coder, RLGR, bit packing |
//! | bitstream | [`bitstream`] | frame header, base-mesh unit, pass units (spec §7) |
//! | codec | [`codec`] | whole-frame encode and decode |
//! | container | [`container`] | `.ztm` chunks and the GLB carriage (spec §11–12) |
//!
//! Around the pipeline: `daemon` (`ztmesh serve`), [`metrics`] (D1/D2 PSNR, BD-rate) and
//! [`eval`] (rate-distortion runs, plots, renders), all calling the same stage functions.
//!
//! # Features
//!
//! All on by default. Without them (`default-features = false`) the crate is the codec alone,
//! every module above but `daemon`, with 24 packages in its dependency tree instead of 111
//! (`cargo tree -e normal,build`, this crate included).
//! - `daemon`: the `daemon` module (tokio, axum);
//! - `plots`: `eval::plot` and `eval::render` (plotters, png);
//! - `cli`: the `ztmesh` binary; implies both.
//!
//! The bitstream is specified in `spec/bitstream.md`; section numbers (§) in the code refer to it.
//!
//! # Example
//!
//! ```
//! use ztmesh::{DecodeOptions, EncoderConfig, decode_frame, encode_frame, mesh::synth};
//!
//! let input = synth::blob(3, 0.0); // a generated 1,280-face surface
//! let frame = encode_frame(&input, &EncoderConfig::default())?;
//! // All passes: lossless with respect to the quantized displacements.
//! let full = decode_frame(&frame.bytes, &DecodeOptions::default())?;
//! assert_eq!(full.mesh, frame.reconstruction());
//! // Any pass prefix decodes to a complete, coarser mesh.
//! let coarse = decode_frame(frame.truncated(2), &DecodeOptions::default())?;
//! assert_eq!(coarse.mesh.faces, full.mesh.faces);
//! # Ok::<(), ztmesh::Error>(())
//! ```

#![forbid(unsafe_code)]
// Every public item says what it is: the daemon, the CLI, tests and benchmarks all call the
// library, and so may anyone else.
#![warn(missing_docs)]

pub mod bitstream;
pub mod codec;
pub mod container;
#[cfg(feature = "daemon")]
pub mod daemon;
pub mod demo;
pub mod entropy;
pub mod error;
pub mod eval;
#[doc(hidden)]
pub mod fuzzing;
pub mod io;
pub mod limits;
pub mod mesh;
pub mod metrics;
pub mod parallel;
pub mod quant;
pub mod remesh;
pub mod wavelet;
pub mod zerotree;

pub use codec::{DecodeOptions, DecodedFrame, EncodedFrame, EncoderConfig, decode_frame, encode_frame};
pub use error::{Error, Result};
pub use mesh::Mesh;
