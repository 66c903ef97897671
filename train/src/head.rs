//! Training the extra heads (paper §11 future teacher and students, §12 counterfactual): any
//! input width, soft or hard targets, the same Adam, batch order and validation-based choice as
//! the prior.
//!
//! Soft targets use `BCE(z, y) = max(z, 0) - z y + log(1 + e^{-|z|})`, which for a teacher
//! probability `y` is the KL divergence to the teacher up to a constant (P3): minimising it
//! over causal students gives the teacher's conditional average. Validation always scores
//! against the *exact* labels, so a distilled student is chosen for what it predicts, not for
//! how well it imitates.

use std::collections::BTreeMap;

use burn::optim::{AdamConfig, ModuleOptimizer};
use infer::Checkpoint;
use model::{PriorConfig, VisibilityPrior};

use crate::config::Backend;
use crate::data::standardisation_of;
use crate::fit::{FitMetadata, FitRows, Progress, Steps, Targets, check_recipe, device, fit};
use crate::run::{RunOutcome, TrainError};
use datagen::scene::SPHERES;
use datagen::symmetry::{REFLECTIONS, canonical_slots, sphere_orders};

/// What defines a head run (all of it goes into the checkpoint's metadata).
#[derive(Clone, Debug, serde::Serialize)]
pub struct HeadSpec {
    /// `head` metadata, e.g. `future-teacher`, `future-student-distilled`.
    pub head: String,
    pub feature_names: Vec<String>,
    pub seed: u64,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub hidden: Vec<usize>,
    pub backend: Backend,
    /// Free-form provenance: scene ranges, targets, the command.
    pub provenance: BTreeMap<String, String>,
}

impl HeadSpec {
    /// The prior's recipe (40 epochs, batch 256, Adam 1e-3, 48-48) for a head.
    pub fn standard(head: &str, feature_names: Vec<String>, seed: u64) -> Self {
        HeadSpec {
            head: head.into(),
            feature_names,
            seed,
            epochs: 40,
            batch_size: 256,
            learning_rate: 1e-3,
            hidden: vec![48, 48],
            backend: Backend::Flex,
            provenance: BTreeMap::new(),
        }
    }
}

/// Raw rows (f64, `width` per row) and targets in [0, 1]; validation targets are exact labels.
pub struct HeadData<'a> {
    pub x_train: &'a [f64],
    pub y_train: &'a [f32],
    pub x_val: &'a [f64],
    pub y_val: &'a [f32],
}

/// The 24 exact symmetry variants of head rows (as [`crate::Augment::Symmetries`] for the
/// prior): x and/or y reflections of the floor plane, then every order of the sphere slots.
///
/// A row starts with the prior's 16 features (receiver x, y; emitter x, y; 3 sphere blocks
/// `cx, cy, cz, r` from column 4); `blocks` lists the first column of every 4-wide per-sphere
/// block (the prior's at 4, then e.g. displacements and future states), whose first two entries
/// are x and y components. Reflections negate every x (or y) component; the slots are re-sorted
/// into canonical order by the prior block, then permuted, all blocks together. Labels are
/// invariant: negation and permutation are exact in floating point and the oracle is
/// symmetric. Returns the variants, variant-major (the identity first).
pub fn augment_rows(x: &[f64], width: usize, blocks: &[usize]) -> Vec<f64> {
    let rows = x.len() / width;
    let orders = sphere_orders(SPHERES);
    let variants = REFLECTIONS.len() * orders.len();
    let mut out = Vec::with_capacity(x.len() * variants);
    for &(sx, sy) in &REFLECTIONS {
        for order in &orders {
            for r in x.chunks_exact(width) {
                let mut v = r.to_vec();
                for c in [0, 2] {
                    v[c] *= sx;
                }
                for c in [1, 3] {
                    v[c] *= sy;
                }
                for &b in blocks {
                    for k in 0..SPHERES {
                        v[b + 4 * k] *= sx;
                        v[b + 4 * k + 1] *= sy;
                    }
                }
                // Canonical order of the reflected spheres (prior block), then the given order.
                let slots = canonical_slots(&v[4..4 + 4 * SPHERES]);
                let perm: Vec<usize> = order.iter().map(|&k| slots[k]).collect();
                let src = v.clone();
                for &b in blocks {
                    for (dst, &from) in perm.iter().enumerate() {
                        v[b + 4 * dst..b + 4 * dst + 4].copy_from_slice(&src[b + 4 * from..b + 4 * from + 4]);
                    }
                }
                out.extend_from_slice(&v);
            }
        }
    }
    debug_assert_eq!(out.len(), rows * width * variants);
    out
}

/// Rows standardised with the training statistics (`infer`'s formula, the one inference uses).
fn standardise(x: &[f64], mean: &[f32], std: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0f32; x.len()];
    for (r, o) in x.chunks_exact(mean.len()).zip(out.chunks_exact_mut(mean.len())) {
        infer::standardize_into(r, mean, std, o);
    }
    out
}

/// Train a head and keep the epoch with the lowest validation BCE (first on ties).
pub fn fit_head(spec: &HeadSpec, data: &HeadData<'_>) -> Result<RunOutcome, TrainError> {
    let width = spec.feature_names.len();
    check_recipe(spec.epochs, spec.batch_size, spec.learning_rate, &spec.hidden)?;
    let bad = |why: String| Err(TrainError::Config(why));
    if data.x_train.len() != data.y_train.len() * width || data.x_val.len() != data.y_val.len() * width {
        return bad(format!("rows must have {width} features, one target each"));
    }
    if data.y_train.is_empty() || data.y_val.is_empty() {
        return bad("empty training or validation rows".into());
    }
    if data.x_train.iter().chain(data.x_val).any(|v| !v.is_finite())
        || data.y_train.iter().chain(data.y_val).any(|y| !(0.0..=1.0).contains(y))
    {
        return bad("features must be finite and targets in [0, 1]".into());
    }
    let base = device(spec.backend)?;
    let ad = base.clone().autodiff();
    let (mean, std) = standardisation_of(data.x_train, width);
    let (xt, xv) = (standardise(data.x_train, &mean, &std), standardise(data.x_val, &mean, &std));
    let init = PriorConfig { inputs: width, hidden: spec.hidden.clone() }.init_dense(spec.seed);
    let model = VisibilityPrior::from_dense(&init, &ad);
    let mut optim: ModuleOptimizer = AdamConfig::new().init();
    let mut progress = Progress::start(init);
    let rows = FitRows { width, x_train: &xt, targets: Targets::Soft(data.y_train), x_val: &xv, y_val: data.y_val };
    let steps = Steps { seed: spec.seed, batch_size: spec.batch_size, learning_rate: spec.learning_rate };
    fit(&rows, &steps, model, &mut optim, &mut progress, spec.epochs, (&base, &ad), |_, _| Ok(()))?;
    let mut m = spec.provenance.clone();
    FitMetadata {
        head: &spec.head,
        family: (datagen::scene::FAMILY, datagen::scene::GENERATOR_VERSION),
        feature_names_json: serde_json::to_string(&spec.feature_names).expect("strings"),
        standardization: "z = (float32(x) - input.mean) / input.std, statistics of the training rows",
        selection: "lowest validation BCE against exact labels (first on ties)",
        epochs: spec.epochs,
        seed: spec.seed,
        backend: spec.backend,
        config_json: serde_json::to_string(spec).expect("spec serialises"),
    }
    .put(&mut m, &progress);
    let checkpoint = Checkpoint::new(progress.best.clone(), mean, std, m)?;
    Ok(progress.outcome(checkpoint, spec.epochs))
}
