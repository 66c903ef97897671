//! The checkpoint file format (documented for users in `checkpoints/README.md`).
//!
//! Tensors, all F32, in PyTorch's layout so `torch.nn.Sequential(Linear, ReLU, ..., Linear)`
//! loads them as its state dict: `net.{2k}.weight` `[out, in]` and `net.{2k}.bias` `[out]` for
//! layer k, then `input.mean` and `input.std` `[inputs]` (standardisation from the training
//! split). The output is one logit; probabilities are its sigmoid.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datagen::tensorfile::{self, Tensor, Values};
use safetensors::Dtype;

pub const FORMAT: &str = "aureole-prior-checkpoint";
pub const FORMAT_VERSION: &str = "1";
/// Largest checkpoint file read (a 16-48-48-1 prior is 13 KB; a 4096-wide one ~70 MB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;
/// Largest JSON header read (checked before parsing: a hostile header is not parsed at all).
pub const MAX_HEADER_BYTES: u64 = 1 << 20;
/// Most dense layers a checkpoint may have (bounds the tensor count and the name checks).
pub const MAX_LAYERS: usize = 64;
/// Widest layer accepted (inputs or outputs).
pub const MAX_WIDTH: usize = 1 << 16;
/// Largest weight or bias magnitude accepted (shipped networks stay below 10).
pub const MAX_PARAMETER: f32 = 1e4;
/// Standardisation must keep `|input.mean| <= 1e3` and `input.std` in `[1e-3, 1e3]`.
const MAX_MEAN: f32 = 1e3;
const STD_RANGE: (f32, f32) = (1e-3, 1e3);
/// The standardised-input magnitude within which a loaded network provably cannot overflow
/// f32 (see [`Checkpoint::new`]'s activation bound).
pub const MAX_STANDARDIZED_INPUT: f64 = 1e6;
/// Metadata a checkpoint must carry to be trusted.
const REQUIRED_META: [&str; 6] =
    ["format", "format_version", "architecture", "head", "feature_names", "generator_version"];

/// Why a checkpoint was refused.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// Not a parseable safetensors file, or its content checksum does not match.
    #[error("{0}")]
    File(#[from] datagen::DatagenError),
    /// A tensor is missing, unexpected, or of the wrong dtype or shape.
    #[error("{path}: tensor '{name}': {why}")]
    Tensor { path: PathBuf, name: String, why: String },
    /// A weight, bias or standardisation value is NaN or infinite, or a scale is not positive.
    #[error("{path}: tensor '{name}' has an invalid value at index {index} ({value})")]
    Value { path: PathBuf, name: String, index: usize, value: f32 },
    /// Metadata is missing or inconsistent with the tensors.
    #[error("{path}: metadata '{key}': {why}")]
    Metadata { path: PathBuf, key: String, why: String },
    /// Not a regular file, larger than [`MAX_FILE_BYTES`], or a header over [`MAX_HEADER_BYTES`].
    #[error("{path}: {why}")]
    Refused { path: PathBuf, why: String },
    /// A valid checkpoint of another head than the command needs.
    #[error("{path}: this is a {found} checkpoint, but {needed}")]
    WrongHead { path: PathBuf, found: String, needed: String },
}

/// What a checkpoint's network predicts: its `head` metadata.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Head {
    /// The 16-input visibility prior of the renderer (PROTOCOL §2).
    VisibilityPrior,
    /// The privileged future teacher (§11).
    FutureTeacher,
    /// The causal future students.
    FutureStudentDistilled,
    FutureStudentHard,
    /// The counterfactual head (PROTOCOL §5.1).
    Counterfactual,
}

impl Head {
    pub const ALL: [Head; 5] = [
        Head::VisibilityPrior,
        Head::FutureTeacher,
        Head::FutureStudentDistilled,
        Head::FutureStudentHard,
        Head::Counterfactual,
    ];
    /// The `head` metadata value.
    pub fn name(self) -> &'static str {
        match self {
            Head::VisibilityPrior => "visibility-prior",
            Head::FutureTeacher => "future-teacher",
            Head::FutureStudentDistilled => "future-student-distilled",
            Head::FutureStudentHard => "future-student-hard",
            Head::Counterfactual => "counterfactual",
        }
    }
    fn describe(self) -> &'static str {
        match self {
            Head::VisibilityPrior => "the command needs a visibility prior (a checkpoint from `aureole train`)",
            Head::FutureTeacher => "the command needs a future-teacher head",
            Head::FutureStudentDistilled | Head::FutureStudentHard => "the command needs a future-student head",
            Head::Counterfactual => "the command needs a counterfactual head (`aureole train --head counterfactual`)",
        }
    }
}

/// One dense layer: `y = W x + b`, `W` row-major `[out, in]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// A validated MLP prior: ReLU hidden layers, one logit out.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    pub(crate) layers: Vec<Dense>,
    pub(crate) input_mean: Vec<f32>,
    pub(crate) input_std: Vec<f32>,
    pub(crate) metadata: BTreeMap<String, String>,
    /// `W` transposed to `[in, out]` per hidden layer, for the forward kernel's contiguous inner
    /// loop (the output unit reads its row of `W` as stored).
    pub(crate) transposed: Vec<Vec<f32>>,
}

fn t_err(path: &Path, name: &str, why: String) -> CheckpointError {
    CheckpointError::Tensor { path: path.into(), name: name.into(), why }
}

fn check_finite(path: &Path, name: &str, v: &[f32], positive: bool) -> Result<(), CheckpointError> {
    match v.iter().position(|x| !x.is_finite() || (positive && *x <= 0.0)) {
        Some(index) => Err(CheckpointError::Value { path: path.into(), name: name.into(), index, value: v[index] }),
        None => Ok(()),
    }
}

impl Checkpoint {
    /// Build and validate a checkpoint from its parts. `path` only labels errors.
    pub fn new(
        layers: Vec<Dense>,
        input_mean: Vec<f32>,
        input_std: Vec<f32>,
        mut metadata: BTreeMap<String, String>,
    ) -> Result<Self, CheckpointError> {
        let path = Path::new("<checkpoint>");
        metadata.insert("format".into(), FORMAT.into());
        metadata.insert("format_version".into(), FORMAT_VERSION.into());
        metadata.insert("architecture".into(), architecture(&layers));
        Self::validated(path, layers, input_mean, input_std, metadata)
    }

    // `!(x <= y)` is true for NaN, which the bound test must catch (`x > y` is not).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn validated(
        path: &Path,
        layers: Vec<Dense>,
        input_mean: Vec<f32>,
        input_std: Vec<f32>,
        mut metadata: BTreeMap<String, String>,
    ) -> Result<Self, CheckpointError> {
        metadata.remove("content_sha256");
        if layers.is_empty() {
            return Err(t_err(path, "net.0.weight", "missing".into()));
        }
        if layers.len() > MAX_LAYERS {
            return Err(t_err(path, "net.0.weight", format!("{} layers, at most {MAX_LAYERS} are read", layers.len())));
        }
        let inputs = layers[0].inputs;
        for (k, l) in layers.iter().enumerate() {
            let (w, b) = (format!("net.{}.weight", 2 * k), format!("net.{}.bias", 2 * k));
            if l.inputs == 0 || l.outputs == 0 || l.inputs > MAX_WIDTH || l.outputs > MAX_WIDTH {
                return Err(t_err(
                    path,
                    &w,
                    format!("shape [{}, {}]: every width must be 1..={MAX_WIDTH}", l.outputs, l.inputs),
                ));
            }
            if l.weight.len() != l.inputs * l.outputs {
                return Err(t_err(
                    path,
                    &w,
                    format!("{} values for shape [{}, {}]", l.weight.len(), l.outputs, l.inputs),
                ));
            }
            if l.bias.len() != l.outputs {
                return Err(t_err(path, &b, format!("shape [{}], expected [{}]", l.bias.len(), l.outputs)));
            }
            if k > 0 && l.inputs != layers[k - 1].outputs {
                return Err(t_err(
                    path,
                    &w,
                    format!("takes {} inputs but layer {} gives {}", l.inputs, k - 1, layers[k - 1].outputs),
                ));
            }
            check_finite(path, &w, &l.weight, false)?;
            check_finite(path, &b, &l.bias, false)?;
        }
        let last = layers.last().expect("non-empty");
        if last.outputs != 1 {
            return Err(t_err(
                path,
                &format!("net.{}.weight", 2 * (layers.len() - 1)),
                format!("{} outputs, a prior has 1 logit", last.outputs),
            ));
        }
        if input_mean.len() != inputs || input_std.len() != inputs {
            return Err(t_err(
                path,
                "input.mean",
                format!("standardisation has {} / {} entries for {inputs} inputs", input_mean.len(), input_std.len()),
            ));
        }
        check_finite(path, "input.mean", &input_mean, false)?;
        check_finite(path, "input.std", &input_std, true)?;
        // Absurd magnitudes: finite values that would overflow f32 in the forward pass.
        let out_of = |name: &str, v: &[f32], ok: &dyn Fn(f32) -> bool| match v.iter().position(|&x| !ok(x)) {
            Some(index) => Err(CheckpointError::Value { path: path.into(), name: name.into(), index, value: v[index] }),
            None => Ok(()),
        };
        for (k, l) in layers.iter().enumerate() {
            out_of(&format!("net.{}.weight", 2 * k), &l.weight, &|x| x.abs() <= MAX_PARAMETER)?;
            out_of(&format!("net.{}.bias", 2 * k), &l.bias, &|x| x.abs() <= MAX_PARAMETER)?;
        }
        out_of("input.mean", &input_mean, &|x| x.abs() <= MAX_MEAN)?;
        out_of("input.std", &input_std, &|x| (STD_RANGE.0..=STD_RANGE.1).contains(&x))?;
        // A rigorous bound on every activation for standardised inputs within
        // MAX_STANDARDIZED_INPUT: |a_{k+1}| <= max_o (Σ_i |W_oi| |a_k| + |b_o|). Below 1e30 no
        // f32 sum or product of the forward pass can overflow (f32::MAX is 3.4e38).
        let mut bound = MAX_STANDARDIZED_INPUT;
        for (k, l) in layers.iter().enumerate() {
            bound = (0..l.outputs)
                .map(|o| {
                    let row = &l.weight[o * l.inputs..(o + 1) * l.inputs];
                    row.iter().map(|w| w.abs() as f64).sum::<f64>() * bound + l.bias[o].abs() as f64
                })
                .fold(0.0, f64::max);
            if !(bound <= 1e30) {
                return Err(t_err(
                    path,
                    &format!("net.{}.weight", 2 * k),
                    format!("activations can reach {bound:e}, past what f32 evaluates safely (1e30)"),
                ));
            }
        }
        let meta_err = |key: &str, why: String| CheckpointError::Metadata { path: path.into(), key: key.into(), why };
        for key in REQUIRED_META {
            if !metadata.contains_key(key) {
                return Err(meta_err(key, "missing".into()));
            }
        }
        if metadata["format"] != FORMAT {
            return Err(meta_err("format", format!("'{}', expected '{FORMAT}'", metadata["format"])));
        }
        if metadata["format_version"] != FORMAT_VERSION {
            return Err(meta_err(
                "format_version",
                format!("'{}', this build reads '{FORMAT_VERSION}'", metadata["format_version"]),
            ));
        }
        if metadata["architecture"] != architecture(&layers) {
            return Err(meta_err(
                "architecture",
                format!("says '{}' but the tensors are {}", metadata["architecture"], architecture(&layers)),
            ));
        }
        let names: Vec<String> = serde_json::from_str(&metadata["feature_names"])
            .map_err(|e| meta_err("feature_names", format!("not a JSON list of strings: {e}")))?;
        if names.len() != inputs {
            return Err(meta_err("feature_names", format!("{} names for {inputs} inputs", names.len())));
        }
        let transposed = layers[..layers.len() - 1]
            .iter()
            .map(|l| {
                let mut t = vec![0.0f32; l.weight.len()];
                for o in 0..l.outputs {
                    for i in 0..l.inputs {
                        t[i * l.outputs + o] = l.weight[o * l.inputs + i];
                    }
                }
                t
            })
            .collect();
        Ok(Checkpoint { layers, input_mean, input_std, metadata, transposed })
    }

    pub fn layers(&self) -> &[Dense] {
        &self.layers
    }
    pub fn inputs(&self) -> usize {
        self.layers[0].inputs
    }
    pub fn input_mean(&self) -> &[f32] {
        &self.input_mean
    }
    pub fn input_std(&self) -> &[f32] {
        &self.input_std
    }
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }
    /// The head this checkpoint declares, if it is one this build knows.
    pub fn head(&self) -> Option<Head> {
        Head::ALL.into_iter().find(|h| h.name() == self.metadata["head"])
    }
    /// This checkpoint if it is a `needed` head with `inputs` inputs, else a typed error that
    /// says what it is (e.g. a counterfactual head handed to a command that needs a prior).
    pub fn expect_head(self, path: &Path, needed: Head, inputs: usize) -> Result<Self, CheckpointError> {
        if self.head() != Some(needed) {
            return Err(CheckpointError::WrongHead {
                path: path.into(),
                found: format!("'{}'", self.metadata["head"]),
                needed: needed.describe().into(),
            });
        }
        if self.inputs() != inputs {
            return Err(t_err(
                path,
                "net.0.weight",
                format!("takes {} inputs, a {} takes {inputs}", self.inputs(), needed.name()),
            ));
        }
        Ok(self)
    }
    /// The training split's mean visibility (`train_mean_visibility` metadata): the constant
    /// predictor every prior is compared with. A typed error if it is missing or not in [0, 1].
    pub fn train_mean_visibility(&self) -> Result<f64, CheckpointError> {
        let key = "train_mean_visibility";
        match self.metadata.get(key).map(|v| v.parse::<f64>()) {
            Some(Ok(p)) if (0.0..=1.0).contains(&p) => Ok(p),
            found => Err(CheckpointError::Metadata {
                path: "<checkpoint>".into(),
                key: key.into(),
                why: match found {
                    None => "missing, so there is no constant predictor to compare with".into(),
                    Some(_) => format!("'{}' is not a probability", self.metadata[key]),
                },
            }),
        }
    }
    /// The epoch validation chose (`selected_epoch` metadata), if recorded.
    pub fn selected_epoch(&self) -> Option<usize> {
        self.metadata.get("selected_epoch").and_then(|v| v.parse().ok())
    }
    /// Number of trainable parameters (3,217 for 16-48-48-1).
    pub fn parameters(&self) -> usize {
        self.layers.iter().map(|l| l.weight.len() + l.bias.len()).sum()
    }

    /// Deterministic safetensors bytes (same checkpoint, same bytes).
    pub fn to_bytes(&self) -> Vec<u8> {
        self.with_tensors(|t| tensorfile::encode(t, &self.metadata))
    }

    /// The SHA-256 of the weights and standardisation (the file's `content_sha256`): what
    /// records cite to say which checkpoint produced them.
    pub fn content_sha256(&self) -> String {
        self.with_tensors(tensorfile::content_sha256)
    }

    fn with_tensors<T>(&self, f: impl FnOnce(&[Tensor<'_>]) -> T) -> T {
        let names: Vec<(String, String)> =
            (0..self.layers.len()).map(|k| (format!("net.{}.weight", 2 * k), format!("net.{}.bias", 2 * k))).collect();
        let mut tensors = Vec::new();
        for (l, (w, b)) in self.layers.iter().zip(&names) {
            tensors.push(Tensor { name: w, shape: vec![l.outputs, l.inputs], data: Values::F32(&l.weight) });
            tensors.push(Tensor { name: b, shape: vec![l.outputs], data: Values::F32(&l.bias) });
        }
        let n = self.inputs();
        tensors.push(Tensor { name: "input.mean", shape: vec![n], data: Values::F32(&self.input_mean) });
        tensors.push(Tensor { name: "input.std", shape: vec![n], data: Values::F32(&self.input_std) });
        f(&tensors)
    }

    /// Write atomically; an existing file is replaced only with `overwrite`.
    pub fn save(&self, path: &Path, overwrite: bool) -> Result<(), CheckpointError> {
        Ok(tensorfile::write_atomic(path, &self.to_bytes(), overwrite)?)
    }

    /// Read and validate a checkpoint file. Only a regular file of at most [`MAX_FILE_BYTES`] is
    /// read (`/dev/zero`, a directory or a FIFO is refused before reading).
    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = datagen::tensorfile::read_bounded(path, MAX_FILE_BYTES).map_err(|e| match e {
            datagen::DatagenError::Io { path, source } => CheckpointError::Io { path, source },
            datagen::DatagenError::Refused { path, why } => CheckpointError::Refused { path, why },
            other => CheckpointError::File(other),
        })?;
        Self::from_bytes(path, &bytes)
    }

    /// Parse and validate checkpoint bytes; `path` labels errors.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, CheckpointError> {
        let refuse = |why: String| CheckpointError::Refused { path: path.into(), why };
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(refuse(format!("{} bytes, a checkpoint is at most {MAX_FILE_BYTES}", bytes.len())));
        }
        if bytes.len() >= 8 {
            let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
            if n > MAX_HEADER_BYTES {
                return Err(refuse(format!("header of {n} bytes, a checkpoint's is at most {MAX_HEADER_BYTES}")));
            }
        }
        let (st, metadata) = tensorfile::parse_verified(path, bytes)?;
        // At most MAX_LAYERS layers plus the standardisation: refuse more before any name check.
        if st.len() > 2 * MAX_LAYERS + 2 {
            return Err(refuse(format!("{} tensors, a checkpoint has at most {}", st.len(), 2 * MAX_LAYERS + 2)));
        }
        let read = |name: &str| -> Result<(Vec<usize>, Vec<f32>), CheckpointError> {
            let v = st.tensor(name).map_err(|_| t_err(path, name, "missing".into()))?;
            if v.dtype() != Dtype::F32 {
                return Err(t_err(path, name, format!("dtype {:?}, expected F32", v.dtype())));
            }
            let vals = v.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
            Ok((v.shape().to_vec(), vals))
        };
        let mut layers = Vec::new();
        let mut expected = vec!["input.mean".to_string(), "input.std".to_string()];
        while layers.len() < MAX_LAYERS && st.tensor(&format!("net.{}.weight", 2 * layers.len())).is_ok() {
            let k = layers.len();
            let (wn, bn) = (format!("net.{}.weight", 2 * k), format!("net.{}.bias", 2 * k));
            let (ws, weight) = read(&wn)?;
            let (bs, bias) = read(&bn)?;
            if ws.len() != 2 {
                return Err(t_err(path, &wn, format!("shape {ws:?}, expected [out, in]")));
            }
            if bs != [ws[0]] {
                return Err(t_err(path, &bn, format!("shape {bs:?}, expected [{}]", ws[0])));
            }
            layers.push(Dense { outputs: ws[0], inputs: ws[1], weight, bias });
            expected.extend([wn, bn]);
        }
        for name in st.names() {
            if !expected.iter().any(|e| e == name) {
                return Err(t_err(
                    path,
                    name,
                    "unexpected tensor (names are net.{2k}.weight/bias, input.mean, input.std)".into(),
                ));
            }
        }
        let (ms, mean) = read("input.mean")?;
        let (ss, std) = read("input.std")?;
        if ms.len() != 1 || ss.len() != 1 || ms != ss {
            return Err(t_err(path, "input.mean", "standardisation tensors are 1-D".into()));
        }
        Self::validated(path, layers, mean, std, metadata)
    }
}

/// `16-48-48-1` style architecture string.
fn architecture(layers: &[Dense]) -> String {
    let mut dims = vec![layers.first().map_or(0, |l| l.inputs)];
    dims.extend(layers.iter().map(|l| l.outputs));
    dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("-")
}
