//! The default prior, compiled into the binary so `aureole demo` needs no files.

use std::path::Path;

/// `checkpoints/prior.safetensors` at build time.
static PRIOR: &[u8] = include_bytes!("../checkpoints/prior.safetensors");

/// The embedded default prior, validated like any file.
pub fn prior() -> Result<infer::Checkpoint, infer::CheckpointError> {
    infer::Checkpoint::from_bytes(Path::new("<embedded checkpoints/prior.safetensors>"), PRIOR)
}

/// `checkpoints/heads/counterfactual.safetensors` at build time (E10's counterfactual control).
static COUNTERFACTUAL: &[u8] = include_bytes!("../checkpoints/heads/counterfactual.safetensors");

/// The embedded counterfactual head, validated like any file.
pub fn counterfactual() -> Result<infer::Checkpoint, infer::CheckpointError> {
    infer::Checkpoint::from_bytes(Path::new("<embedded checkpoints/heads/counterfactual.safetensors>"), COUNTERFACTUAL)
}

/// `checkpoints/prior-varied.safetensors` at build time: the prior trained on the varied family
/// (1-12 spheres), for the sphere-count ablation.
static VARIED_PRIOR: &[u8] = include_bytes!("../checkpoints/prior-varied.safetensors");

/// The embedded varied-family prior, validated like any file.
pub fn varied_prior() -> Result<infer::Checkpoint, infer::CheckpointError> {
    infer::Checkpoint::from_bytes(Path::new("<embedded checkpoints/prior-varied.safetensors>"), VARIED_PRIOR)
}
