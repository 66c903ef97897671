//! The prior's training run: the crate's fit loop (the private `fit::fit`) driven with exact resume state
//! and the prior's checkpoint metadata.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::Bytes;
use datagen::dataset::FEATURES;
use datagen::tensorfile::{self, Tensor as FileTensor, Values};
use infer::{Checkpoint, Dense};
use model::{PriorConfig, VisibilityPrior};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::data::TrainingData;
use crate::fit::{FitMetadata, FitRows, Progress, Steps, Targets, check_recipe, device, fit};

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

const STATE_FILE: &str = "state.safetensors";

fn optimizer_file(epoch: usize) -> String {
    format!("optimizer-epoch{epoch:04}.bpk")
}

/// Resume state: a run's [`Progress`] on disk, committed once per epoch.
impl Progress {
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

    /// [`Progress::load`] on bytes already read (`dir` labels errors).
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
        Ok(Progress {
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
    let shapes: Vec<(usize, usize)> = PriorConfig { inputs: FEATURES, hidden: cfg.hidden.clone() }
        .init_dense(cfg.seed)
        .iter()
        .map(|d| (d.outputs, d.inputs))
        .collect();
    Progress::from_bytes(Path::new("<resume state>"), bytes, &config_json, &shapes, cfg.epochs).map(|s| s.epochs_done)
}

/// The checkpoint of the selected epoch, with the metadata a user needs to trust it.
fn make_checkpoint(cfg: &TrainConfig, data: &TrainingData, progress: &Progress) -> Result<Checkpoint, TrainError> {
    let mut m = BTreeMap::new();
    FitMetadata {
        head: "visibility-prior",
        family: (data.family.name(), data.family.generator_version()),
        feature_names_json: serde_json::to_string(&datagen::scene::FEATURE_NAMES).expect("strings"),
        standardization: "z = (float32(x) - input.mean) / input.std, statistics of the unaugmented training split",
        selection: "lowest validation BCE (first on ties)",
        epochs: cfg.epochs,
        seed: cfg.seed,
        backend: cfg.backend,
        config_json: serde_json::to_string(cfg).expect("config serialises"),
    }
    .put(&mut m, progress);
    let mut put = |k: &str, v: String| m.insert(k.to_string(), v);
    put("sphere_order", datagen::dataset::sphere_order(data.family).into());
    put("train_scene_ids", cfg.train_ids.to_string());
    put("val_scene_ids", cfg.val_ids.to_string());
    put("train_dataset_sha256", data.train.dataset_sha256.clone());
    put("val_dataset_sha256", data.val.dataset_sha256.clone());
    put("train_mean_visibility", format!("{:.17}", data.train_mean_visibility));
    put("preset", cfg.preset.clone());
    put("command", cfg.command());
    Ok(Checkpoint::new(progress.best.clone(), data.mean.clone(), data.std.clone(), m)?)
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
    check_recipe(cfg.epochs, cfg.batch_size, cfg.learning_rate, &cfg.hidden)?;
    let base = device(cfg.backend)?;
    let ad = base.clone().autodiff();
    let config_json = serde_json::to_string(cfg).expect("config serialises");
    let prior_cfg = PriorConfig { inputs: FEATURES, hidden: cfg.hidden.clone() };

    let shapes: Vec<(usize, usize)> = prior_cfg.init_dense(cfg.seed).iter().map(|d| (d.outputs, d.inputs)).collect();
    let resumed = match state_dir {
        Some(d) => Progress::load(d, &config_json, &shapes, cfg.epochs)?,
        None => None,
    };
    let mut optim: ModuleOptimizer = AdamConfig::new().with_epsilon(cfg.adam_epsilon).init();
    let (model, mut state) = match resumed {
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
            (VisibilityPrior::from_dense(&init, &ad), Progress::start(init))
        }
    };

    let last = stop_after.unwrap_or(cfg.epochs).min(cfg.epochs);
    let first = state.epochs_done + 1;
    let rows = FitRows {
        width: FEATURES,
        x_train: &data.train.x,
        targets: Targets::Labels(&data.train.y),
        x_val: &data.val.x,
        y_val: &data.val.y,
    };
    let steps = Steps { seed: cfg.seed, batch_size: cfg.batch_size, learning_rate: cfg.learning_rate };
    fit(&rows, &steps, model, &mut optim, &mut state, last, (&base, &ad), |state, optim| {
        let epoch = state.epochs_done;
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
        on_epoch(state.curve.last().expect("an epoch finished"), state.best_epoch);
        Ok(())
    })?;
    if state.epochs_done < cfg.epochs {
        return Ok(None); // stopped early on request; state is on disk
    }
    let checkpoint = make_checkpoint(cfg, data, &state)?;
    Ok(Some(state.outcome(checkpoint, cfg.epochs + 1 - first)))
}
