//! The extra heads of PROTOCOL §5.1 as training pipelines: which rows, targets, seeds and
//! splits each network is fitted on. The binary only loads or saves the results and formats
//! the studies (`aureole train --head`, `aureole study ft|cf`).
//!
//! Three future networks on the prior's disjoint scene splits (train 0-47, validation 48-55,
//! test 56-63): a privileged *teacher* (causal inputs plus the sphere state at t + tau) trained
//! on exact future labels; a causal *distilled student* trained on the teacher's probabilities
//! (soft BCE); and, for comparison, a causal *hard-label student* trained on the exact future
//! labels. The students' fits receive only causal rows and their targets. The counterfactual
//! head (eq. 13) learns the exact visibility of counterfactual queries from a snapshot's
//! evidence. Training rows get the 24 exact symmetry variants (the prior's improved recipe);
//! validation rows stay as they are.

use datagen::SceneRange;
use datagen::counterfactual::{BRANCHES, CF_FEATURES, CfRows, cf_names};
use datagen::motion::{CAUSAL_FEATURES, HORIZONS, HeadRows, causal_names, teacher_names};
use datagen::scene::PRIOR_FEATURES;
use infer::Head;

use crate::head::{HeadData, HeadSpec, augment_rows, fit_head};
use crate::run::{RunOutcome, TrainError};

/// The heads' scene splits (disjoint, the prior's first 64 ids).
pub const TRAIN: SceneRange = SceneRange { first: 0, last: 47 };
pub const VAL: SceneRange = SceneRange { first: 48, last: 55 };
pub const TEST: SceneRange = SceneRange { first: 56, last: 63 };

/// The variants [`augment_rows`] makes of every training row.
const VARIANTS: usize = 24;

/// The three future networks, in training order (the distilled student needs the teacher).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FutureHead {
    Teacher,
    DistilledStudent,
    HardStudent,
}

impl FutureHead {
    pub const ALL: [FutureHead; 3] = [FutureHead::Teacher, FutureHead::DistilledStudent, FutureHead::HardStudent];

    /// The checkpoint's `head`.
    pub fn head(self) -> Head {
        match self {
            FutureHead::Teacher => Head::FutureTeacher,
            FutureHead::DistilledStudent => Head::FutureStudentDistilled,
            FutureHead::HardStudent => Head::FutureStudentHard,
        }
    }

    /// The checkpoint's file name.
    pub fn file(self) -> &'static str {
        match self {
            FutureHead::Teacher => "future-teacher.safetensors",
            FutureHead::DistilledStudent => "future-student-distilled.safetensors",
            FutureHead::HardStudent => "future-student-hard.safetensors",
        }
    }

    /// Its input features: the teacher's are causal then privileged.
    pub fn feature_names(self) -> Vec<String> {
        match self {
            FutureHead::Teacher => teacher_names(),
            FutureHead::DistilledStudent | FutureHead::HardStudent => causal_names(),
        }
    }

    /// Its rows of `r`, in [`FutureHead::feature_names`] order.
    pub fn rows(self, r: &HeadRows) -> Vec<f64> {
        match self {
            FutureHead::Teacher => {
                r.causal.iter().zip(&r.privileged).flat_map(|(c, p)| c.0.into_iter().chain(p.future)).collect()
            }
            FutureHead::DistilledStudent | FutureHead::HardStudent => r.causal.iter().flat_map(|c| c.0).collect(),
        }
    }

    /// The first column of every 4-wide per-sphere block of its rows: the prior's spheres, the
    /// displacements, and (the teacher's) the future states.
    fn blocks(self) -> &'static [usize] {
        match self {
            FutureHead::Teacher => &[4, PRIOR_FEATURES, CAUSAL_FEATURES],
            FutureHead::DistilledStudent | FutureHead::HardStudent => &[4, PRIOR_FEATURES],
        }
    }

    fn seed(self) -> u64 {
        match self {
            FutureHead::Teacher => 11,
            FutureHead::DistilledStudent => 12,
            FutureHead::HardStudent => 13,
        }
    }

    fn targets(self) -> &'static str {
        match self {
            FutureHead::Teacher | FutureHead::HardStudent => "exact future labels",
            FutureHead::DistilledStudent => "teacher probabilities (soft BCE)",
        }
    }
}

/// Exact future labels of `r`, as targets.
pub fn future_labels(r: &HeadRows) -> Vec<f32> {
    r.privileged.iter().map(|p| p.label as u8 as f32).collect()
}

/// The constant predictor of future visibility: the training split's mean label.
pub fn future_mean_visibility(train: &HeadRows) -> f64 {
    train.privileged.iter().filter(|p| p.label).count() as f64 / train.rows() as f64
}

/// A head's recipe: the prior's (40 epochs, batch 256, Adam 1e-3, 48-48) with its provenance.
fn spec(head: Head, names: Vec<String>, seed: u64, targets: &str) -> HeadSpec {
    let mut s = HeadSpec::standard(head.name(), names, seed);
    for (k, v) in [
        ("train_scene_ids", TRAIN.to_string()),
        ("val_scene_ids", VAL.to_string()),
        ("targets", targets.to_string()),
        ("horizons", format!("{HORIZONS:?}")),
        (
            "augmentation",
            "24 exact symmetry variants of every training row (x/y reflections x sphere-slot orders)".to_string(),
        ),
        ("command", "aureole train --head future-teacher".to_string()),
    ] {
        s.provenance.insert(k.into(), v);
    }
    s
}

/// Fit the teacher and both students, in [`FutureHead::ALL`] order; `on_fit` hears each one
/// before it starts (the rows are generated first).
pub fn train_future_heads(mut on_fit: impl FnMut(FutureHead)) -> Result<[RunOutcome; 3], TrainError> {
    let (tr, va) = (HeadRows::generate(TRAIN), HeadRows::generate(VAL));
    let (yt, yv) = (future_labels(&tr), future_labels(&va));
    let yt_augmented: Vec<f32> = (0..VARIANTS).flat_map(|_| yt.iter().copied()).collect();
    let augmented = |h: FutureHead| augment_rows(&h.rows(&tr), h.feature_names().len(), h.blocks());
    let fit = |h: FutureHead, x: &[f64], y: &[f32]| {
        let spec = spec(h.head(), h.feature_names(), h.seed(), h.targets());
        fit_head(&spec, &HeadData { x_train: x, y_train: y, x_val: &h.rows(&va), y_val: &yv })
    };
    on_fit(FutureHead::Teacher);
    let teacher_train = augmented(FutureHead::Teacher);
    let teacher = fit(FutureHead::Teacher, &teacher_train, &yt_augmented)?;
    // The distilled student learns the teacher's probabilities on the same (augmented) rows;
    // the students' causal rows are one array, so both see the same inputs.
    let soft = teacher.checkpoint.predict(&teacher_train);
    drop(teacher_train);
    let causal_train = augmented(FutureHead::DistilledStudent);
    on_fit(FutureHead::DistilledStudent);
    let distilled = fit(FutureHead::DistilledStudent, &causal_train, &soft)?;
    on_fit(FutureHead::HardStudent);
    let hard = fit(FutureHead::HardStudent, &causal_train, &yt_augmented)?;
    Ok([teacher, distilled, hard])
}

/// The counterfactual head's checkpoint file.
pub const COUNTERFACTUAL_FILE: &str = "counterfactual.safetensors";

/// Exact labels of counterfactual queries, as targets.
pub fn counterfactual_labels(r: &CfRows) -> Vec<f32> {
    r.label.iter().map(|&l| l as u8 as f32).collect()
}

/// Flat rows of counterfactual queries, [`cf_names`] order.
pub fn counterfactual_rows(r: &CfRows) -> Vec<f64> {
    r.x.iter().flat_map(|x| *x).collect()
}

/// The constant predictor of a counterfactual query: the training split's mean label.
pub fn counterfactual_mean_visibility(train: &CfRows) -> f64 {
    train.label.iter().filter(|&&l| l).count() as f64 / train.label.len() as f64
}

/// Fit the counterfactual head (PROTOCOL §5.1, eq. 13) on snapshots of [`TRAIN`], validated on
/// [`VAL`], all [`BRANCHES`] branches each.
pub fn train_counterfactual_head() -> Result<RunOutcome, TrainError> {
    let (tr, va) = (CfRows::generate(TRAIN), CfRows::generate(VAL));
    // The evidence columns are scalars, invariant under the floor's reflections and slot orders.
    let xt = augment_rows(&counterfactual_rows(&tr), CF_FEATURES, &[4]);
    let yt: Vec<f32> = (0..VARIANTS).flat_map(|_| counterfactual_labels(&tr)).collect();
    let mut s =
        spec(Head::Counterfactual, cf_names(), 14, "exact visibility of counterfactual queries, all branches (eq. 13)");
    s.provenance.insert("command".into(), "aureole train --head counterfactual".into());
    s.provenance.insert("branches_per_snapshot".into(), BRANCHES.to_string());
    s.provenance.remove("horizons");
    let (xv, yv) = (counterfactual_rows(&va), counterfactual_labels(&va));
    fit_head(&s, &HeadData { x_train: &xt, y_train: &yt, x_val: &xv, y_val: &yv })
}
