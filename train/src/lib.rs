//! # train: fitting priors with burn
//!
//! Adam on binary cross-entropy with logits, seeded shuffling, validation BCE and Brier after
//! every epoch, and the checkpoint of the epoch with the lowest validation BCE. The test split
//! is never an input here: it is scored afterwards by `infer`, on the chosen checkpoint only.
//!
//! **Invariants**
//! - Checkpoint choice reads the validation split only.
//! - Same config, seed and backend give a byte-identical checkpoint: initial weights and batch
//!   order come from our own ChaCha streams; checkpoint metadata holds no clock or path.
//! - A run interrupted after epoch k resumes at epoch k + 1 with the weights, the Adam state and
//!   the best-so-far of epoch k, so the resumed run equals the uninterrupted one, bit for bit.
//!   State is committed atomically once per epoch.

pub mod config;
pub mod data;
mod fit;
pub mod head;
pub mod head_scores;
pub mod heads;
pub mod run;

pub use config::{Augment, Backend, TrainConfig};
pub use data::{PreparedSplit, TrainingData};
pub use fit::scores;
pub use run::{EpochRecord, RESUME_STATE_FILE, RunOutcome, TrainError, check_resume_state, train};
