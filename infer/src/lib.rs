//! # infer: prior checkpoints without burn
//!
//! Loads, validates and evaluates the MLP priors that `train` writes. The renderer evaluates
//! 2,048 x 36 terms per scene (more per frame under motion), so evaluation is a fused, blocked
//! f32 kernel rather than a tensor library call.
//!
//! **Invariants**
//! - No burn dependency: a checkpoint is usable wherever this crate builds.
//! - A [`Checkpoint`] in memory is always valid: names, shapes, dtypes, finiteness, positive
//!   standardisation scales and required metadata were checked when it was built or loaded,
//!   and a file whose content checksum does not match is refused.
//! - The standardisation here ([`standardize_into`]) is the one training uses, so burn and
//!   `infer` see bit-identical network inputs; they differ in summation order and fusing, each
//!   inside the rigorous f32 forward-error bound of the f64 reference (`tests/training.rs`).
//! - Every kernel computes one canonical sequence of correctly rounded f32 operations (fused
//!   multiply-adds in a fixed order, `forward.rs`), so a checkpoint's outputs are the same bits
//!   on every CPU, with or without AVX2, AVX-512 or FMA instructions.
//!
//! ```no_run
//! let ck = infer::Checkpoint::load(std::path::Path::new("checkpoints/prior.safetensors")).unwrap();
//! let features = vec![0.0f64; 16]; // one row of prior features (PROTOCOL §2)
//! let p = ck.predict(&features);   // visibility probabilities
//! assert_eq!(p.len(), 1);
//! ```

mod checkpoint;
mod forward;
pub mod metrics;

pub use checkpoint::{
    Checkpoint, CheckpointError, Dense, FORMAT, FORMAT_VERSION, Head, MAX_FILE_BYTES, MAX_HEADER_BYTES, MAX_LAYERS,
    MAX_WIDTH,
};
pub use forward::{Kernel, standardize_into};
