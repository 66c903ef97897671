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
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use infer::Checkpoint;
use model::{PriorConfig, VisibilityPrior};

use crate::config::Backend;
use crate::data::standardisation_of;
use crate::run::{EpochRecord, RunOutcome, TrainError, device, epoch_order, logits_of, scores};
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
    let bad = |why: String| Err(TrainError::Config(why));
    if spec.epochs == 0 || spec.batch_size == 0 || !(spec.learning_rate > 0.0 && spec.learning_rate.is_finite()) {
        return bad("epochs, batch size and learning rate must be positive".into());
    }
    if spec.hidden.is_empty() || spec.hidden.contains(&0) {
        return bad("hidden widths must be positive".into());
    }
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
    let cfg = PriorConfig { inputs: width, hidden: spec.hidden.clone() };
    let mut model = VisibilityPrior::from_dense(&cfg.init_dense(spec.seed), &ad);
    let mut optim: ModuleOptimizer = AdamConfig::new().init();
    let n = data.y_train.len();
    let (mut best, mut best_epoch, mut best_bce) = (model.valid().to_dense(), 0, f64::INFINITY);
    let mut curve = Vec::new();
    let (mut xb, mut yb) = (Vec::with_capacity(spec.batch_size * width), Vec::with_capacity(spec.batch_size));
    for epoch in 1..=spec.epochs {
        let t0 = Instant::now();
        let mut loss_sum = 0.0f64;
        for batch in epoch_order(spec.seed, epoch, n).chunks(spec.batch_size) {
            xb.clear();
            yb.clear();
            for &r in batch {
                let r = r as usize;
                xb.extend_from_slice(&xt[r * width..(r + 1) * width]);
                yb.push(data.y_train[r]);
            }
            let b = batch.len();
            let x = Tensor::<2>::from_data(TensorData::new(xb.clone(), [b, width]), &ad);
            let y = Tensor::<2>::from_data(TensorData::new(yb.clone(), [b, 1]), &ad);
            let z = model.forward(x);
            // Soft BCE with logits, stable for any |z|.
            let loss = (z.clone().clamp_min(0.0) - z.clone() * y + z.abs().neg().exp().log1p()).mean();
            loss_sum += loss.clone().into_scalar::<f32>() as f64 * b as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(spec.learning_rate, model, grads);
        }
        let train_bce = loss_sum / n as f64;
        if !train_bce.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        let valid = model.valid();
        let (val_bce, val_brier) = scores(&logits_of(&valid, &xv, width, &base), data.y_val);
        if !val_bce.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        if val_bce < best_bce {
            (best, best_epoch, best_bce) = (valid.to_dense(), epoch, val_bce);
        }
        curve.push(EpochRecord { epoch, train_bce, val_bce, val_brier, seconds: t0.elapsed().as_secs_f64() });
    }
    let rec = &curve[best_epoch - 1];
    let mut m = spec.provenance.clone();
    let mut put = |k: &str, v: String| m.insert(k.to_string(), v);
    put("head", spec.head.clone());
    put("activation", "relu hidden layers, one logit, sigmoid output".into());
    put("family", datagen::scene::FAMILY.into());
    put("generator_version", datagen::scene::GENERATOR_VERSION.into());
    put("feature_names", serde_json::to_string(&spec.feature_names).expect("strings"));
    put("standardization", "z = (float32(x) - input.mean) / input.std, statistics of the training rows".into());
    put("selected_epoch", best_epoch.to_string());
    put("epochs", spec.epochs.to_string());
    put("selection", "lowest validation BCE against exact labels (first on ties)".into());
    put("validation_bce", format!("{:.9}", rec.val_bce));
    put("validation_brier", format!("{:.9}", rec.val_brier));
    put("seed", spec.seed.to_string());
    put("backend", spec.backend.name().into());
    put("config", serde_json::to_string(spec).expect("spec serialises"));
    let checkpoint = Checkpoint::new(best, mean, std, m)?;
    Ok(RunOutcome {
        checkpoint,
        train_seconds: curve.iter().map(|r| r.seconds).sum(),
        epochs_run_here: spec.epochs,
        selected_epoch: best_epoch,
        curve,
    })
}
