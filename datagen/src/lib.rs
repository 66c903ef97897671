//! # datagen: scenes, the physical oracle, and labelled ray datasets
//!
//! The upstream end of AUREOLE-R's one-way data flow: scene → oracle/labels → training →
//! checkpoint → infer → renderer → records → report.
//!
//! **Invariants**
//! - A scene is a pure function of `(family, id)`: [`Scene::generate`] is bit-identical on every
//!   machine (ChaCha20 streams keyed by SHA-256 of a tag, our own float mapping).
//! - [`oracle::clearance`] is the single source of truth for visibility: labels, references
//!   and renderer queries all call it. Visible iff the signed clearance is `> 0`; tangency is
//!   blocked. The sign is exact for inputs within [`oracle::MAX_MAGNITUDE`] (near tangency it
//!   is decided in integer arithmetic, [`exact`]); non-finite geometry is NaN, i.e. blocked.
//! - Loaders read only regular files of bounded size and check every size from a header or a
//!   flag before allocating.
//! - Split scene-id ranges are disjoint by construction ([`SplitPlan::new`] refuses overlaps,
//!   also with the study and reserved ranges).
//! - Files are deterministic (same inputs, same bytes), written atomically, never replaced
//!   without `overwrite`, and verified on load (checksum, metadata, dtypes, shapes, content;
//!   a user's points file written by another tool may carry no checksum, [`pointsfile`]).
//! - No network, no training: this crate depends on neither.
//!
//! ```
//! use datagen::{Scene, oracle};
//! let scene = Scene::generate(7);
//! scene.validate().unwrap();
//! let d = scene.clearance(0, 0); // signed clearance of receiver 0 → emitter 0
//! assert_eq!(scene.visible(0, 0), oracle::visible_from_clearance(d));
//! ```

pub mod announced;
pub mod counterfactual;
pub mod dataset;
pub mod error;
pub mod exact;
pub mod family;
pub mod image;
pub mod motion;
pub mod oracle;
pub mod pointsfile;
pub mod quadratic;
pub mod receivers;
pub mod rng;
pub mod scene;
pub mod scenedir;
pub mod scenefile;
pub mod simd;
pub mod splits;
pub mod stats;
pub mod symmetry;
pub mod tensorfile;

pub use dataset::{RayDataset, dataset_path};
pub use error::{DatagenError, SceneError};
pub use family::Family;
pub use scene::Scene;
pub use splits::{SceneRange, Shard, Split, SplitPlan};
