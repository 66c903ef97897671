//! Typed errors of the datagen crate. Every message names the file, the field and what was
//! expected, so a user can act on it without reading the source.

use std::path::PathBuf;

/// A scene that the oracle and estimators must not be given.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SceneError {
    /// A field is out of its physical domain (non-finite, negative intensity, sphere through the
    /// floor, wrong counts).
    #[error("scene {id} is invalid: {what}")]
    Invalid { id: u32, what: String },
    /// The prior's features describe exactly [`crate::scene::SPHERES`] spheres; another count is
    /// refused, never truncated or padded.
    #[error(
        "{found} spheres; datasets and the canonical feature order take exactly {} (rendering takes any count through `nearest_prior_spheres`; datasets of other counts: issue 14)",
        crate::scene::SPHERES
    )]
    PriorSphereCount { found: usize },
}

/// Errors from scene ranges, dataset files and images.
#[derive(Debug, thiserror::Error)]
pub enum DatagenError {
    /// A scene file that is malformed or describes a scene this version cannot hold.
    #[error("{path}{}: {field}: {why}", line.map_or(String::new(), |l| format!(":{l}")))]
    SceneFile { path: PathBuf, line: Option<usize>, field: String, why: String },
    /// A directory of scene files that is not a family's splits (missing folders, an id twice,
    /// the same scene in two files, ids with gaps).
    #[error("{path}: {why}")]
    SceneDir { path: PathBuf, why: String },
    /// A family without a generator asked to generate scenes.
    #[error(
        "the {family} family has no generator: make its datasets from scene files (`aureole datagen --scenes-dir DIR`)"
    )]
    NoGenerator { family: String },
    /// An I/O failure, with the path it concerned.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// Refusing to replace a file the user already has.
    #[error("{path} already exists (pass --force to replace it)")]
    Exists { path: PathBuf },
    /// A scene-id range that cannot be parsed or is empty.
    #[error("invalid scene-id range '{text}': {why}")]
    BadRange { text: String, why: String },
    /// A `--shard` that cannot be parsed or is out of range.
    #[error("invalid shard '{text}': {why}")]
    BadShard { text: String, why: String },
    /// Shards that do not merge into one dataset (different splits or rays, gaps, overlaps).
    #[error("cannot merge: {why}")]
    Merge { why: String },
    /// Two uses of scene ids overlap: training on evaluation scenes would leak.
    #[error("scene ids {a} ({a_use}) and {b} ({b_use}) overlap; splits must be disjoint")]
    Overlap { a: String, a_use: String, b: String, b_use: String },
    /// A requested dataset size out of range (rays per scene, rows).
    #[error("{why}")]
    BadSize { why: String },
    /// An unknown split name.
    #[error("unknown split '{0}' (expected train, val, test or all)")]
    UnknownSplit(String),
    /// Not a regular file, or larger than the loader reads (checked before reading).
    #[error("{path}: {why}")]
    Refused { path: PathBuf, why: String },
    /// The file is not a well-formed safetensors file.
    #[error("{path}: not a valid safetensors file: {why}")]
    Malformed { path: PathBuf, why: String },
    /// A tensor is missing, extra, or of the wrong dtype or shape.
    #[error("{path}: tensor '{name}': {why}")]
    Tensor { path: PathBuf, name: String, why: String },
    /// A metadata entry is missing or differs from what the loader requires.
    #[error("{path}: metadata '{key}' is {found:?}, expected {expected:?}")]
    Metadata { path: PathBuf, key: String, expected: String, found: Option<String> },
    /// The content does not hash to the recorded checksum: truncated or edited.
    #[error(
        "{path}: content checksum mismatch (recorded {recorded}, computed {computed}); the file was edited or corrupted"
    )]
    Checksum { path: PathBuf, recorded: String, computed: String },
    /// Values that violate the dataset's invariants (non-finite features, labels not 0/1,
    /// label disagreeing with the clearance sign, ids out of range).
    #[error("{path}: {why}")]
    Content { path: PathBuf, why: String },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("PNG encoding failed: {0}")]
    Png(String),
}

pub type Result<T, E = DatagenError> = std::result::Result<T, E>;
