//! What defines a training run. Everything here goes into the checkpoint's metadata.

use datagen::SceneRange;
use serde::{Deserialize, Serialize};

/// Augmentation by exact symmetries of the oracle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Augment {
    /// The paper's protocol: the labelled rays as they are.
    None,
    /// Every row also reflected in x, in y, and in both. Visibility is exactly invariant under
    /// reflections of the floor plane (negation is exact in floating point, so the oracle
    /// returns the same bits), and the floor36 domain is symmetric, so reflected rows are
    /// exact, in-distribution labels: 4x the data at no oracle cost. Sphere-slot permutations
    /// need no augmentation: features are in canonical (sorted) order.
    Reflections,
    /// Reflections and all 6 orders of the sphere slots: 24 exact variants of every row. The
    /// network then sees every sphere in every slot (with canonical order alone, slot 0 only
    /// ever holds the leftmost sphere), which teaches one occlusion test shared by the slots.
    /// Inference still feeds canonical order, one of the orders seen in training.
    Symmetries,
}

/// Which burn backend trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// burn's pure-Rust CPU backend; the default (2x faster than ndarray here).
    Flex,
    /// burn-ndarray (deprecated upstream in 0.22, kept selectable).
    Ndarray,
    /// burn-wgpu (cargo feature `wgpu`); lavapipe without a GPU.
    Wgpu,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
            Backend::Wgpu => "wgpu",
        }
    }
}

/// A complete, reproducible description of one training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// A short name of the recipe (`paper`, `improved`, or a user's label).
    pub preset: String,
    pub seed: u64,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Adam's epsilon; PyTorch's 1e-8 rather than burn's default 1e-5.
    pub adam_epsilon: f32,
    pub hidden: Vec<usize>,
    pub augment: Augment,
    pub backend: Backend,
    pub train_ids: SceneRange,
    pub val_ids: SceneRange,
    pub rays_per_scene: usize,
    /// The scene family of the datasets (floor36 unless said; omitted from files then, so
    /// floor36 runs' records are what they were).
    #[serde(default, skip_serializing_if = "datagen::Family::is_floor36")]
    pub family: datagen::Family,
}

impl TrainConfig {
    /// E7 as published: 48 scenes, no extras, 40 epochs.
    pub fn paper() -> Self {
        TrainConfig {
            preset: "paper".into(),
            seed: 1,
            epochs: 40,
            batch_size: 256,
            learning_rate: 1e-3,
            adam_epsilon: 1e-8,
            hidden: vec![48, 48],
            augment: Augment::None,
            backend: Backend::Flex,
            train_ids: SceneRange { first: 0, last: 47 },
            val_ids: SceneRange { first: 48, last: 55 },
            rays_per_scene: datagen::dataset::RAYS_PER_SCENE,
            family: datagen::Family::Floor36,
        }
    }

    /// The shipped default: the same 48 scenes and labels, with exact symmetry augmentation
    /// (24x the rows, so batches of 1,024 keep an epoch at ~1 s on flex).
    pub fn improved() -> Self {
        TrainConfig { preset: "improved".into(), augment: Augment::Symmetries, batch_size: 1024, ..Self::paper() }
    }

    /// The `aureole train` invocation that reproduces this run (no paths: they do not change
    /// the checkpoint).
    pub fn command(&self) -> String {
        let hidden: Vec<String> = self.hidden.iter().map(|h| h.to_string()).collect();
        let family = if self.family.is_floor36() { String::new() } else { format!(" --family {}", self.family) };
        format!(
            "aureole train{family} --preset {} --seed {} --epochs {} --batch-size {} --learning-rate {} --hidden {} --augment {} --backend {} --train-ids {} --val-ids {} --rays-per-scene {}",
            self.preset,
            self.seed,
            self.epochs,
            self.batch_size,
            self.learning_rate,
            hidden.join(","),
            serde_json::to_value(self.augment).expect("enum").as_str().expect("string"),
            self.backend.name(),
            self.train_ids,
            self.val_ids,
            self.rays_per_scene
        )
    }
}
