//! # renderer: fallible controls behind the fixed correction boundary
//!
//! **Invariants**
//! - A control and a proposal are frozen ([`estimator::Frozen`]) before the draws they correct;
//!   nothing refits on its own batch, and memory is committed only after the estimates that
//!   could read it (a certified tile stores a receiver's facts in that receiver's own block
//!   once its estimate exists: [`memory::FactStore::split_for_tiles`]).
//! - The estimator reads only physical answers it paid a query for ([`estimator::PhysicalQueries`]);
//!   exact references and risks live on the audit path ([`audit`]), never online.
//! - Every term that can contribute has proposal mass, so the corrected linear output is
//!   unbiased however wrong the control (the prior, the memory) is. The one exception is
//!   deliberate: a term leaves the support only when a C3 certificate (or identical geometry)
//!   makes its stored value exact ([`certificate`], [`elimination`]); the unsafe negative
//!   control, which breaks this, exists to be measured, and its bias is in its risk.
//! - Which branch an estimator takes (the exact sum, the number of draws) is decided by
//!   support size and budget, never by observed values.
//! - State grows with what is touched: memories are sparse per touched receiver; the ledger
//!   grows only when the geometry changes; unoccluded contributions are the engine's and are
//!   never stored.
//! - A fact is recorded with only the fields its store keeps ([`certificate::FactFields`]); a
//!   field left out is NaN, which no rule certifies, so a lighter fact is never a weaker one.
//! - The audit's exact visibility of a frame is computed once and shared by the methods that
//!   render it, but only for the spheres, lights and receivers it was computed for.
//! - float64 throughout; risks use cancellation-free centred forms.
//! - No burn: priors arrive as `infer` checkpoints.

pub mod ahead;
pub mod audit;
pub mod certificate;
pub mod elimination;
pub mod estimator;

/// Linear RGB.
pub type Rgb = [f64; 3];
pub mod memory;
pub mod methods;
pub mod render;
pub mod schedule;
pub mod sphere_counts;
/// The scene bootstrap lives in `datagen::stats` (the belief layer's studies use it too).
pub use datagen::stats;
pub mod studies;
pub mod study;
pub mod transfer;
