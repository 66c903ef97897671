//! The training loop, checkpoint choice and exact resume.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::nn::loss::BinaryCrossEntropyLossConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;
use datagen::rng::{SceneRng, Stream};
use datagen::tensorfile::{self, Tensor as FileTensor, Values};
use infer::{Checkpoint, Dense};
use model::{PriorConfig, VisibilityPrior};
use serde::{Deserialize, Serialize};

use crate::config::{Backend, TrainConfig};
use crate::data::{PreparedSplit, TrainingData};

/// Why training stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The requested backend is not compiled into this build.
    #[error("backend '{0}' is not available in this build (rebuild with `--features wgpu`)")]
    BackendUnavailable(&'static str),
    /// A configuration value is out of range.
    #[error("invalid training configuration: {0}")]
    Config(String),
    /// Resume state exists but was written by a different configuration.
    #[error("{dir} holds a run with a different configuration; use a new --out or --force to start over")]
    ResumeMismatch { dir: PathBuf },
    /// Resume state is unreadable or inconsistent.
    #[error("resume state in {dir} is unusable: {why}")]
    ResumeCorrupt { dir: PathBuf, why: String },
    /// Training diverged (a non-finite training or validation loss).
    #[error("training diverged: non-finite loss at epoch {epoch}")]
    Diverged { epoch: usize },
    #[error(transparent)]
    Checkpoint(#[from] infer::CheckpointError),
    #[error(transparent)]
    File(#[from] datagen::DatagenError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// One epoch of the curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based.
    pub epoch: usize,
    /// Mean training BCE over the epoch's batches (weights changing during the epoch).
    pub train_bce: f64,
    /// Validation BCE and Brier of the weights at the end of the epoch.
    pub val_bce: f64,
    pub val_brier: f64,
    /// Wall time of the epoch (not part of any checkpoint).
    pub seconds: f64,
}

/// A finished run.
#[derive(Debug)]
pub struct RunOutcome {
    pub checkpoint: Checkpoint,
    pub curve: Vec<EpochRecord>,
    pub selected_epoch: usize,
    /// Sum of epoch wall times, including epochs before a resume.
    pub train_seconds: f64,
    /// Epochs this process ran (the rest came from resume state).
    pub epochs_run_here: usize,
}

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

/// Logits of a prepared split under `model`, evaluated without autodiff in chunks.
fn logits(model: &VisibilityPrior, split: &PreparedSplit, device: &Device) -> Vec<f32> {
    logits_of(model, &split.x, 16, device)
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

/// Everything needed to continue after a completed epoch.
struct ResumeState {
    epochs_done: usize,
    current: Vec<Dense>,
    best: Vec<Dense>,
    best_epoch: usize,
    best_val_bce: f64,
    curve: Vec<EpochRecord>,
}

const STATE_FILE: &str = "state.safetensors";

fn optimizer_file(epoch: usize) -> String {
    format!("optimizer-epoch{epoch:04}.bpk")
}

impl ResumeState {
    fn save(&self, dir: &Path, config_json: &str) -> Result<(), TrainError> {
        let mut named = Vec::new();
        for (prefix, layers) in [("current", &self.current), ("best", &self.best)] {
            for (k, d) in layers.iter().enumerate() {
                named.push((format!("{prefix}.{k}.weight"), format!("{prefix}.{k}.bias"), d));
            }
        }
        let tensors: Vec<FileTensor> = named
            .iter()
            .flat_map(|(w, b, d)| {
                [
                    FileTensor { name: w, shape: vec![d.outputs, d.inputs], data: Values::F32(&d.weight) },
                    FileTensor { name: b, shape: vec![d.outputs], data: Values::F32(&d.bias) },
                ]
            })
            .collect();
        let mut meta = BTreeMap::new();
        meta.insert("config".into(), config_json.to_string());
        meta.insert("epochs_done".into(), self.epochs_done.to_string());
        meta.insert("best_epoch".into(), self.best_epoch.to_string());
        // Exact f64 bits, so a resumed run compares against the same best.
        meta.insert("best_val_bce_bits".into(), self.best_val_bce.to_bits().to_string());
        meta.insert("curve".into(), serde_json::to_string(&self.curve).expect("records serialise"));
        tensorfile::write_atomic(&dir.join(STATE_FILE), &tensorfile::encode(&tensors, &meta), true)?;
        Ok(())
    }

    /// The state in `dir`, validated against the run that resumes it: same configuration, every
    /// layer of the configured shape and dtype, `1 <= best_epoch <= epochs_done <= epochs`, one
    /// curve record per finished epoch and the recorded best equal to its curve entry. Anything
    /// else is [`TrainError::ResumeCorrupt`], never a panic.
    fn load(
        dir: &Path,
        config_json: &str,
        shapes: &[(usize, usize)],
        epochs: usize,
    ) -> Result<Option<Self>, TrainError> {
        let path = dir.join(STATE_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let bytes = tensorfile::read_bounded(&path, 64 << 20)?;
        Self::from_bytes(dir, &bytes, config_json, shapes, epochs).map(Some)
    }

    /// [`ResumeState::load`] on bytes already read (`dir` labels errors).
    fn from_bytes(
        dir: &Path,
        bytes: &[u8],
        config_json: &str,
        shapes: &[(usize, usize)],
        epochs: usize,
    ) -> Result<Self, TrainError> {
        let path = dir.join(STATE_FILE);
        let corrupt = |why: String| TrainError::ResumeCorrupt { dir: dir.into(), why };
        let (st, meta) = tensorfile::parse_verified(&path, bytes)?;
        if meta.get("config").map(String::as_str) != Some(config_json) {
            return Err(TrainError::ResumeMismatch { dir: dir.into() });
        }
        if st.len() != 4 * shapes.len() {
            return Err(corrupt(format!("{} tensors, expected {}", st.len(), 4 * shapes.len())));
        }
        let num =
            |k: &str| meta.get(k).and_then(|v| v.parse::<u64>().ok()).ok_or_else(|| corrupt(format!("bad '{k}'")));
        let read_layers = |prefix: &str| -> Result<Vec<Dense>, TrainError> {
            let mut out = Vec::new();
            for (k, &(outputs, inputs)) in shapes.iter().enumerate() {
                let get = |name: String, shape: &[usize]| -> Result<Vec<f32>, TrainError> {
                    let t = st.tensor(&name).map_err(|_| corrupt(format!("missing {name}")))?;
                    if t.dtype() != safetensors::Dtype::F32 || t.shape() != shape {
                        return Err(corrupt(format!(
                            "{name}: {:?} {:?}, expected F32 {shape:?}",
                            t.dtype(),
                            t.shape()
                        )));
                    }
                    Ok(t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
                };
                let weight = get(format!("{prefix}.{k}.weight"), &[outputs, inputs])?;
                let bias = get(format!("{prefix}.{k}.bias"), &[outputs])?;
                if weight.iter().chain(&bias).any(|x| !x.is_finite()) {
                    return Err(corrupt(format!("{prefix}.{k}: non-finite parameters")));
                }
                out.push(Dense { outputs, inputs, weight, bias });
            }
            Ok(out)
        };
        let epochs_done = num("epochs_done")? as usize;
        let best_epoch = num("best_epoch")? as usize;
        let best_val_bce = f64::from_bits(num("best_val_bce_bits")?);
        let curve: Vec<EpochRecord> = serde_json::from_str(meta.get("curve").map(String::as_str).unwrap_or(""))
            .map_err(|e| corrupt(format!("curve: {e}")))?;
        if !(1..=epochs).contains(&epochs_done) || !(1..=epochs_done).contains(&best_epoch) {
            return Err(corrupt(format!(
                "epochs_done {epochs_done}, best_epoch {best_epoch} for a run of {epochs} epochs"
            )));
        }
        if curve.len() != epochs_done || curve.iter().enumerate().any(|(k, r)| r.epoch != k + 1) {
            return Err(corrupt(format!("the curve has {} records for {epochs_done} epochs", curve.len())));
        }
        if curve[best_epoch - 1].val_bce.to_bits() != best_val_bce.to_bits() || !best_val_bce.is_finite() {
            return Err(corrupt("the recorded best does not match its curve entry".into()));
        }
        Ok(ResumeState {
            epochs_done,
            best_epoch,
            best_val_bce,
            curve,
            current: read_layers("current")?,
            best: read_layers("best")?,
        })
    }
}

/// The resume-state file of a run directory (`state.safetensors`).
pub const RESUME_STATE_FILE: &str = STATE_FILE;

/// Validate resume-state bytes as `cfg`'s run would before resuming: the number of finished
/// epochs, or the typed reason it would refuse. Never panics (fuzzed in `tests/fuzz.rs`).
pub fn check_resume_state(bytes: &[u8], cfg: &TrainConfig) -> Result<usize, TrainError> {
    let config_json = serde_json::to_string(cfg).expect("config serialises");
    let shapes: Vec<(usize, usize)> = PriorConfig { inputs: 16, hidden: cfg.hidden.clone() }
        .init_dense(cfg.seed)
        .iter()
        .map(|d| (d.outputs, d.inputs))
        .collect();
    ResumeState::from_bytes(Path::new("<resume state>"), bytes, &config_json, &shapes, cfg.epochs)
        .map(|s| s.epochs_done)
}

/// The checkpoint of the selected epoch, with the metadata a user needs to trust it.
fn make_checkpoint(
    cfg: &TrainConfig,
    data: &TrainingData,
    best: Vec<Dense>,
    best_epoch: usize,
    curve: &[EpochRecord],
) -> Result<Checkpoint, TrainError> {
    let rec = &curve[best_epoch - 1];
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| m.insert(k.to_string(), v);
    put("head", "visibility-prior".into());
    put("activation", "relu hidden layers, one logit, sigmoid output".into());
    put("family", data.family.name().into());
    put("generator_version", data.family.generator_version().into());
    put("feature_names", serde_json::to_string(&datagen::scene::FEATURE_NAMES).expect("strings"));
    put("sphere_order", datagen::dataset::sphere_order(data.family).into());
    put(
        "standardization",
        "z = (float32(x) - input.mean) / input.std, statistics of the unaugmented training split".into(),
    );
    put("train_scene_ids", cfg.train_ids.to_string());
    put("val_scene_ids", cfg.val_ids.to_string());
    put("train_dataset_sha256", data.train.dataset_sha256.clone());
    put("val_dataset_sha256", data.val.dataset_sha256.clone());
    put("train_mean_visibility", format!("{:.17}", data.train_mean_visibility));
    put("selected_epoch", best_epoch.to_string());
    put("epochs", cfg.epochs.to_string());
    put("selection", "lowest validation BCE (first on ties)".into());
    put("validation_bce", format!("{:.9}", rec.val_bce));
    put("validation_brier", format!("{:.9}", rec.val_brier));
    put("seed", cfg.seed.to_string());
    put("backend", cfg.backend.name().into());
    put("preset", cfg.preset.clone());
    put("config", serde_json::to_string(cfg).expect("config serialises"));
    put("command", cfg.command());
    Ok(Checkpoint::new(best, data.mean.clone(), data.std.clone(), m)?)
}

/// Train per `cfg`. With `state_dir`, state is committed after every epoch and an existing
/// state of the same configuration is resumed. `on_epoch` sees each finished epoch;
/// `stop_after` ends the process's work after that many total epochs (tests of resume).
pub fn train(
    cfg: &TrainConfig,
    data: &TrainingData,
    state_dir: Option<&Path>,
    stop_after: Option<usize>,
    mut on_epoch: impl FnMut(&EpochRecord, usize),
) -> Result<Option<RunOutcome>, TrainError> {
    if cfg.epochs == 0 || cfg.batch_size == 0 || !(cfg.learning_rate > 0.0 && cfg.learning_rate.is_finite()) {
        return Err(TrainError::Config("epochs, batch size and learning rate must be positive".into()));
    }
    if cfg.hidden.is_empty() || cfg.hidden.contains(&0) {
        return Err(TrainError::Config("hidden widths must be positive".into()));
    }
    let base = device(cfg.backend)?;
    let ad = base.clone().autodiff();
    let config_json = serde_json::to_string(cfg).expect("config serialises");
    let prior_cfg = PriorConfig { inputs: 16, hidden: cfg.hidden.clone() };

    let shapes: Vec<(usize, usize)> = prior_cfg.init_dense(cfg.seed).iter().map(|d| (d.outputs, d.inputs)).collect();
    let resumed = match state_dir {
        Some(d) => ResumeState::load(d, &config_json, &shapes, cfg.epochs)?,
        None => None,
    };
    let mut optim: ModuleOptimizer = AdamConfig::new().with_epsilon(cfg.adam_epsilon).init();
    let (mut model, mut state) = match resumed {
        Some(s) => {
            let dir = state_dir.expect("resume implies a directory");
            let p = dir.join(optimizer_file(s.epochs_done));
            let bytes = tensorfile::read_bounded(&p, 64 << 20)?;
            optim = optim
                .from_bytes(Bytes::from_bytes_vec(bytes))
                .map_err(|e| TrainError::ResumeCorrupt { dir: dir.into(), why: format!("optimizer state: {e:?}") })?;
            (VisibilityPrior::from_dense(&s.current, &ad), s)
        }
        None => {
            let init = prior_cfg.init_dense(cfg.seed);
            let m = VisibilityPrior::from_dense(&init, &ad);
            (
                m,
                ResumeState {
                    epochs_done: 0,
                    current: init.clone(),
                    best: init,
                    best_epoch: 0,
                    best_val_bce: f64::INFINITY,
                    curve: vec![],
                },
            )
        }
    };

    let loss_fn = BinaryCrossEntropyLossConfig::new().with_logits(true).init(&ad);
    let n = data.train.rows();
    let last = stop_after.unwrap_or(cfg.epochs).min(cfg.epochs);
    let first = state.epochs_done + 1;
    let mut xb = Vec::with_capacity(cfg.batch_size * 16);
    let mut yb: Vec<i64> = Vec::with_capacity(cfg.batch_size);
    for epoch in first..=last {
        let t0 = Instant::now();
        let order = epoch_order(cfg.seed, epoch, n);
        let mut loss_sum = 0.0f64;
        for batch in order.chunks(cfg.batch_size) {
            xb.clear();
            yb.clear();
            for &r in batch {
                let r = r as usize;
                xb.extend_from_slice(&data.train.x[r * 16..r * 16 + 16]);
                yb.push(data.train.y[r] as i64);
            }
            let b = batch.len();
            let x = Tensor::<2>::from_data(TensorData::new(xb.clone(), [b, 16]), &ad);
            let y = Tensor::<2, Int>::from_data(TensorData::new(yb.clone(), [b, 1]), &ad);
            let loss = loss_fn.forward(model.forward(x), y);
            loss_sum += loss.clone().into_scalar::<f32>() as f64 * b as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(cfg.learning_rate, model, grads);
        }
        let train_bce = loss_sum / n as f64;
        if !train_bce.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        let valid = model.valid();
        let (val_bce, val_brier) = scores(&logits(&valid, &data.val, &base), &data.val.y);
        if !val_bce.is_finite() {
            // A NaN would never be "lower", leave no selected epoch, and serialise as null.
            return Err(TrainError::Diverged { epoch });
        }
        let rec = EpochRecord { epoch, train_bce, val_bce, val_brier, seconds: t0.elapsed().as_secs_f64() };
        state.current = valid.to_dense();
        if val_bce < state.best_val_bce {
            state.best_val_bce = val_bce;
            state.best_epoch = epoch;
            state.best = state.current.clone();
        }
        state.curve.push(rec.clone());
        state.epochs_done = epoch;
        if let Some(dir) = state_dir {
            // Optimizer first under an epoch-stamped name, then the state file that points at it
            // (the commit); a crash between the two leaves the previous epoch's pair intact.
            let p = dir.join(optimizer_file(epoch));
            let bytes =
                optim.into_bytes().map_err(|e| TrainError::ResumeCorrupt { dir: dir.into(), why: format!("{e:?}") })?;
            tensorfile::write_atomic(&p, &bytes, true)?;
            state.save(dir, &config_json)?;
            if epoch > 1 {
                let _ = std::fs::remove_file(dir.join(optimizer_file(epoch - 1)));
            }
        }
        on_epoch(&rec, state.best_epoch);
    }
    if state.epochs_done < cfg.epochs {
        return Ok(None); // stopped early on request; state is on disk
    }
    let checkpoint = make_checkpoint(cfg, data, state.best.clone(), state.best_epoch, &state.curve)?;
    Ok(Some(RunOutcome {
        checkpoint,
        train_seconds: state.curve.iter().map(|r| r.seconds).sum(),
        epochs_run_here: cfg.epochs + 1 - first,
        selected_epoch: state.best_epoch,
        curve: state.curve,
    }))
}
