//! The one fit loop, for the prior and every head: Adam steps over seeded batches, validation
//! BCE and Brier after each epoch, and the epoch with the lowest validation BCE kept (first on
//! ties). `run` adds resume state and the prior's metadata; `head` adds any input width and soft
//! targets. Both train through [`fit`], so a change to the loop changes both.

use std::collections::BTreeMap;
use std::time::Instant;

use burn::nn::loss::BinaryCrossEntropyLossConfig;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use datagen::rng::{SceneRng, Stream};
use infer::{Checkpoint, Dense};
use model::VisibilityPrior;

use crate::config::Backend;
use crate::run::{EpochRecord, RunOutcome, TrainError};

#[allow(deprecated)] // burn-ndarray is deprecated in 0.22 but users asked to keep it
pub(crate) fn device(backend: Backend) -> Result<Device, TrainError> {
    match backend {
        Backend::Flex => Ok(Device::flex()),
        Backend::Ndarray => Ok(Device::ndarray()),
        #[cfg(feature = "wgpu")]
        Backend::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(not(feature = "wgpu"))]
        Backend::Wgpu => Err(TrainError::BackendUnavailable("wgpu")),
    }
}

/// The recipe checks every fit shares: positive epochs, batch size, step and widths.
pub(crate) fn check_recipe(
    epochs: usize,
    batch_size: usize,
    learning_rate: f64,
    hidden: &[usize],
) -> Result<(), TrainError> {
    if epochs == 0 || batch_size == 0 || !(learning_rate > 0.0 && learning_rate.is_finite()) {
        return Err(TrainError::Config("epochs, batch size and learning rate must be positive".into()));
    }
    if hidden.is_empty() || hidden.contains(&0) {
        return Err(TrainError::Config("hidden widths must be positive".into()));
    }
    Ok(())
}

/// Numerically stable BCE and Brier of logits `z` against 0/1 labels, in f64.
pub fn scores(z: &[f32], y: &[f32]) -> (f64, f64) {
    let (mut bce, mut brier) = (0.0, 0.0);
    for (&z, &y) in z.iter().zip(y) {
        let (z, y) = (z as f64, y as f64);
        bce += z.max(0.0) - z * y + (-z.abs()).exp().ln_1p();
        let p = 1.0 / (1.0 + (-z).exp());
        brier += (p - y).powi(2);
    }
    let n = y.len().max(1) as f64;
    (bce / n, brier / n)
}

/// Logits of standardised rows `x` (`width` per row), without autodiff, in chunks.
pub(crate) fn logits_of(model: &VisibilityPrior, x: &[f32], width: usize, device: &Device) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len() / width);
    for chunk in x.chunks(width * 16384) {
        let x = Tensor::<2>::from_data(TensorData::new(chunk.to_vec(), [chunk.len() / width, width]), device);
        let z = model.forward(x).into_data();
        out.extend_from_slice(z.as_slice::<f32>().expect("f32 logits"));
    }
    out
}

/// Batch order of epoch `e` (1-based): a Fisher-Yates permutation from the run's seed.
pub(crate) fn epoch_order(seed: u64, epoch: usize, n: usize) -> Vec<u32> {
    let mut rng = SceneRng::new(&format!("aureole/train/seed/{seed}/epoch/{epoch}"), Stream::Labels);
    let mut idx: Vec<u32> = (0..n as u32).collect();
    for k in (1..n).rev() {
        idx.swap(k, rng.below(k as u64 + 1) as usize);
    }
    idx
}

/// What a fit's loss compares the logits with.
#[derive(Clone, Copy)]
pub(crate) enum Targets<'a> {
    /// Exact 0/1 labels: burn's BCE with logits (the prior).
    Labels(&'a [f32]),
    /// Probabilities in [0, 1] (a teacher's, for distillation): the soft BCE
    /// `max(z, 0) - z y + log(1 + e^{-|z|})`, stable for any |z| (the heads).
    Soft(&'a [f32]),
}

impl Targets<'_> {
    fn len(&self) -> usize {
        match self {
            Targets::Labels(y) | Targets::Soft(y) => y.len(),
        }
    }
}

/// Standardised rows a fit trains and validates on; validation is always against exact labels.
pub(crate) struct FitRows<'a> {
    pub width: usize,
    pub x_train: &'a [f32],
    pub targets: Targets<'a>,
    pub x_val: &'a [f32],
    pub y_val: &'a [f32],
}

/// The part of a recipe the loop reads.
pub(crate) struct Steps {
    pub seed: u64,
    pub batch_size: usize,
    pub learning_rate: f64,
}

/// A fit after its last finished epoch: what resume state holds, and what a checkpoint is made
/// from.
pub(crate) struct Progress {
    pub epochs_done: usize,
    pub current: Vec<Dense>,
    pub best: Vec<Dense>,
    pub best_epoch: usize,
    pub best_val_bce: f64,
    pub curve: Vec<EpochRecord>,
}

impl Progress {
    /// Before the first epoch, from the initial weights.
    pub fn start(init: Vec<Dense>) -> Self {
        Progress {
            epochs_done: 0,
            current: init.clone(),
            best: init,
            best_epoch: 0,
            best_val_bce: f64::INFINITY,
            curve: vec![],
        }
    }

    /// The finished run: the chosen epoch's checkpoint and the curve.
    pub fn outcome(self, checkpoint: Checkpoint, epochs_run_here: usize) -> RunOutcome {
        RunOutcome {
            checkpoint,
            train_seconds: self.curve.iter().map(|r| r.seconds).sum(),
            epochs_run_here,
            selected_epoch: self.best_epoch,
            curve: self.curve,
        }
    }
}

/// Run epochs `progress.epochs_done + 1 ..= last` on `model` (autodiff device `ad`, validation
/// on `base`), updating `progress` after each and then calling `after_epoch` (the prior commits
/// its resume state there and reports the epoch). A non-finite training or validation loss is
/// [`TrainError::Diverged`]: a NaN would never be "lower", leave no selected epoch, and
/// serialise as null.
#[allow(clippy::too_many_arguments)] // the loop's inputs, each distinct; a struct would only rename them
pub(crate) fn fit(
    rows: &FitRows<'_>,
    steps: &Steps,
    mut model: VisibilityPrior,
    optim: &mut ModuleOptimizer,
    progress: &mut Progress,
    last: usize,
    (base, ad): (&Device, &Device),
    mut after_epoch: impl FnMut(&Progress, &ModuleOptimizer) -> Result<(), TrainError>,
) -> Result<(), TrainError> {
    let width = rows.width;
    let n = rows.targets.len();
    let hard_loss = BinaryCrossEntropyLossConfig::new().with_logits(true).init(ad);
    let mut xb = Vec::with_capacity(steps.batch_size * width);
    for epoch in progress.epochs_done + 1..=last {
        let t0 = Instant::now();
        let mut loss_sum = 0.0f64;
        for batch in epoch_order(steps.seed, epoch, n).chunks(steps.batch_size) {
            xb.clear();
            for &r in batch {
                let r = r as usize;
                xb.extend_from_slice(&rows.x_train[r * width..(r + 1) * width]);
            }
            let b = batch.len();
            let x = Tensor::<2>::from_data(TensorData::new(xb.clone(), [b, width]), ad);
            let loss = match rows.targets {
                Targets::Labels(y) => {
                    let yb: Vec<i64> = batch.iter().map(|&r| y[r as usize] as i64).collect();
                    let y = Tensor::<2, Int>::from_data(TensorData::new(yb, [b, 1]), ad);
                    hard_loss.forward(model.forward(x), y)
                }
                Targets::Soft(y) => {
                    let yb: Vec<f32> = batch.iter().map(|&r| y[r as usize]).collect();
                    let y = Tensor::<2>::from_data(TensorData::new(yb, [b, 1]), ad);
                    let z = model.forward(x);
                    (z.clone().clamp_min(0.0) - z.clone() * y + z.abs().neg().exp().log1p()).mean()
                }
            };
            loss_sum += loss.clone().into_scalar::<f32>() as f64 * b as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(steps.learning_rate, model, grads);
        }
        let train_bce = loss_sum / n as f64;
        if !train_bce.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        let valid = model.valid();
        let (val_bce, val_brier) = scores(&logits_of(&valid, rows.x_val, width, base), rows.y_val);
        if !val_bce.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        let rec = EpochRecord { epoch, train_bce, val_bce, val_brier, seconds: t0.elapsed().as_secs_f64() };
        progress.current = valid.to_dense();
        if val_bce < progress.best_val_bce {
            progress.best_val_bce = val_bce;
            progress.best_epoch = epoch;
            progress.best = progress.current.clone();
        }
        progress.curve.push(rec);
        progress.epochs_done = epoch;
        after_epoch(progress, optim)?;
    }
    Ok(())
}

/// What a fitted network's checkpoint says about itself, prior and heads alike.
pub(crate) struct FitMetadata<'a> {
    pub head: &'a str,
    /// `(family name, generator version)` of the scenes it was trained on.
    pub family: (&'a str, &'a str),
    pub feature_names_json: String,
    pub standardization: &'a str,
    pub selection: &'a str,
    pub epochs: usize,
    pub seed: u64,
    pub backend: Backend,
    pub config_json: String,
}

impl FitMetadata<'_> {
    /// Insert the shared keys into `m` (a caller adds its own before or after; keys are
    /// disjoint).
    pub fn put(self, m: &mut BTreeMap<String, String>, progress: &Progress) {
        let rec = &progress.curve[progress.best_epoch - 1];
        let mut put = |k: &str, v: String| m.insert(k.to_string(), v);
        put("head", self.head.into());
        put("activation", "relu hidden layers, one logit, sigmoid output".into());
        put("family", self.family.0.into());
        put("generator_version", self.family.1.into());
        put("feature_names", self.feature_names_json);
        put("standardization", self.standardization.into());
        put("selected_epoch", progress.best_epoch.to_string());
        put("epochs", self.epochs.to_string());
        put("selection", self.selection.into());
        put("validation_bce", format!("{:.9}", rec.val_bce));
        put("validation_brier", format!("{:.9}", rec.val_brier));
        put("seed", self.seed.to_string());
        put("backend", self.backend.name().into());
        put("config", self.config_json);
    }
}
