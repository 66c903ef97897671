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

impl Augment {
    /// A reader's name of the recipe, for tables.
    pub fn describe(self) -> &'static str {
        match self {
            Augment::None => "paper (no augmentation)",
            Augment::Reflections => "reflections",
            Augment::Symmetries => "symmetries (reflections x slot orders)",
        }
    }
}

/// What a run of the prior-selection study (E7, paper §29.4 and beyond) varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SelectionArm {
    /// The paper protocol and the improved recipe on the same 48 scenes: their curves are
    /// drawn.
    Recipe,
    /// The paper recipe on more training scenes (nested ranges from id 1000).
    DataScaling,
    /// The improved recipe with other hidden widths.
    Width,
}

/// One run of the prior-selection study: a directory name, what it varies, its recipe.
#[derive(Clone, Debug)]
pub struct SelectionRun {
    pub name: &'static str,
    pub arm: SelectionArm,
    pub config: TrainConfig,
}

/// The prior-selection study's runs in order: the paper protocol and the improved recipe,
/// then (with `sweeps`) the data-scaling curve on 48, 192 and 768 training scenes (ids
/// 1000-1047, 1000-1191, 1000-1767, nested) and the width sweep of the improved recipe with 8,
/// 16 and 96 hidden units per layer (48 is the improved run itself).
pub fn selection_plan(sweeps: bool) -> Vec<SelectionRun> {
    let run = |name, arm, config| SelectionRun { name, arm, config };
    let scaled =
        |n: u32| TrainConfig { train_ids: SceneRange { first: 1000, last: 1000 + n - 1 }, ..TrainConfig::paper() };
    let wide = |h: usize| TrainConfig { hidden: vec![h, h], ..TrainConfig::improved() };
    let mut plan = vec![
        run("paper", SelectionArm::Recipe, TrainConfig::paper()),
        run("improved", SelectionArm::Recipe, TrainConfig::improved()),
    ];
    if sweeps {
        plan.extend([
            run("scale-48", SelectionArm::DataScaling, scaled(48)),
            run("scale-192", SelectionArm::DataScaling, scaled(192)),
            run("scale-768", SelectionArm::DataScaling, scaled(768)),
            run("width-8", SelectionArm::Width, wide(8)),
            run("width-16", SelectionArm::Width, wide(16)),
            run("width-96", SelectionArm::Width, wide(96)),
        ]);
    }
    plan
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan's runs are distinct, nested where they scale, and every arm is what it says.
    #[test]
    fn the_selection_plan_varies_one_thing_per_arm() {
        let plan = selection_plan(true);
        assert_eq!(selection_plan(false).len(), 2);
        let names: std::collections::BTreeSet<_> = plan.iter().map(|r| r.name).collect();
        assert_eq!(names.len(), plan.len(), "run names are unique (they are directories)");
        for r in &plan {
            let base = if r.config.augment == Augment::None { TrainConfig::paper() } else { TrainConfig::improved() };
            match r.arm {
                SelectionArm::Recipe => {
                    assert!(r.config == TrainConfig::paper() || r.config == TrainConfig::improved())
                }
                SelectionArm::DataScaling => {
                    assert_eq!(r.config.train_ids.first, 1000, "{}", r.name);
                    assert_eq!(TrainConfig { train_ids: base.train_ids, ..r.config.clone() }, base, "{}", r.name);
                }
                SelectionArm::Width => {
                    assert_ne!(r.config.hidden, base.hidden, "{}", r.name);
                    assert_eq!(TrainConfig { hidden: base.hidden.clone(), ..r.config.clone() }, base, "{}", r.name);
                }
            }
        }
    }
}
