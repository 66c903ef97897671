//! The heads' studies on the test split (`aureole study ft|cf`): which predictors each scores,
//! on which rows, with the constant baseline from the training split. Scoring reads the chosen
//! checkpoints only; nothing here trains.

use datagen::counterfactual::CfRows;
use datagen::motion::{HORIZONS, HeadRows};
use datagen::scene::PRIOR_FEATURES;
use infer::Checkpoint;
use infer::metrics::{Scores, score};

use crate::heads::{FutureHead, counterfactual_rows};

/// What the ft study scores against the exact future labels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FuturePredictor {
    /// The training split's mean future visibility.
    Constant,
    /// The plain prior at frame t's (stale) geometry.
    StalePrior,
    HardStudent,
    DistilledStudent,
    /// The privileged teacher: a reference, not a method.
    Teacher,
}

impl serde::Serialize for FuturePredictor {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.key())
    }
}

impl FuturePredictor {
    /// Table order.
    pub const ALL: [FuturePredictor; 5] = [
        FuturePredictor::Constant,
        FuturePredictor::StalePrior,
        FuturePredictor::HardStudent,
        FuturePredictor::DistilledStudent,
        FuturePredictor::Teacher,
    ];

    /// Its name in `table.csv` and `table.md` (frozen: the published records' key).
    pub fn key(self) -> &'static str {
        match self {
            FuturePredictor::Constant => "constant",
            FuturePredictor::StalePrior => "prior at stale geometry t",
            FuturePredictor::HardStudent => "student, hard future labels",
            FuturePredictor::DistilledStudent => "student, distilled from the teacher",
            FuturePredictor::Teacher => "teacher (privileged future state)",
        }
    }
}

/// The fitted future networks, by role.
#[derive(Clone, Copy)]
pub struct FutureNetworks<'a> {
    pub prior: &'a Checkpoint,
    pub teacher: &'a Checkpoint,
    pub distilled_student: &'a Checkpoint,
    pub hard_student: &'a Checkpoint,
}

/// One (horizon, predictor) row of the ft table (`table.csv`, stable keys).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HorizonScore {
    pub horizon: usize,
    pub predictor: FuturePredictor,
    pub rows: usize,
    pub brier: f64,
    pub bce: f64,
}

/// Score every [`FuturePredictor`] on `test` per horizon ([`HORIZONS`] order, then
/// [`FuturePredictor::ALL`] order); `p_const` is the constant's value.
pub fn score_future_predictors(test: &HeadRows, p_const: f64, nets: &FutureNetworks<'_>) -> Vec<HorizonScore> {
    let y: Vec<u8> = test.privileged.iter().map(|p| p.label as u8).collect();
    let predict = |p: FuturePredictor| -> Vec<f32> {
        match p {
            FuturePredictor::Constant => vec![p_const as f32; test.rows()],
            FuturePredictor::StalePrior => {
                nets.prior.predict(&test.stale_prior_features.iter().flat_map(|f| *f).collect::<Vec<f64>>())
            }
            FuturePredictor::HardStudent => nets.hard_student.predict(&FutureHead::HardStudent.rows(test)),
            FuturePredictor::DistilledStudent => {
                nets.distilled_student.predict(&FutureHead::DistilledStudent.rows(test))
            }
            FuturePredictor::Teacher => nets.teacher.predict(&FutureHead::Teacher.rows(test)),
        }
    };
    let preds: Vec<(FuturePredictor, Vec<f32>)> = FuturePredictor::ALL.iter().map(|&p| (p, predict(p))).collect();
    let mut out = Vec::new();
    for &tau in HORIZONS.iter() {
        let idx: Vec<usize> = (0..test.rows()).filter(|&k| test.horizon(k) == tau).collect();
        let yk: Vec<u8> = idx.iter().map(|&k| y[k]).collect();
        for (predictor, p) in &preds {
            let pk: Vec<f32> = idx.iter().map(|&k| p[k]).collect();
            let s = score(&pk, &yk);
            out.push(HorizonScore { horizon: tau, predictor: *predictor, rows: s.rows, brier: s.brier, bce: s.bce });
        }
    }
    out
}

/// What the cf study scores against the exact visibility of counterfactual queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CounterfactualPredictor {
    /// The training split's mean label.
    Constant,
    /// The nearest anchor's stored bit, as it is.
    NearestAnchor,
    /// The plain prior at the query's geometry (no evidence).
    PlainPrior,
    CounterfactualHead,
}

impl CounterfactualPredictor {
    /// Table order.
    pub const ALL: [CounterfactualPredictor; 4] = [
        CounterfactualPredictor::Constant,
        CounterfactualPredictor::NearestAnchor,
        CounterfactualPredictor::PlainPrior,
        CounterfactualPredictor::CounterfactualHead,
    ];

    /// Its name in `table.md`.
    pub fn key(self) -> &'static str {
        match self {
            CounterfactualPredictor::Constant => "constant",
            CounterfactualPredictor::NearestAnchor => "nearest anchor's stored visibility",
            CounterfactualPredictor::PlainPrior => "plain prior at the query geometry",
            CounterfactualPredictor::CounterfactualHead => "counterfactual head",
        }
    }
}

/// Score every [`CounterfactualPredictor`] on `test`, [`CounterfactualPredictor::ALL`] order.
pub fn score_counterfactual_predictors(
    test: &CfRows,
    p_const: f64,
    prior: &Checkpoint,
    head: &Checkpoint,
) -> Vec<(CounterfactualPredictor, Scores)> {
    let y: Vec<u8> = test.label.iter().map(|&l| l as u8).collect();
    CounterfactualPredictor::ALL
        .iter()
        .map(|&p| {
            let guess = match p {
                CounterfactualPredictor::Constant => vec![p_const as f32; y.len()],
                // The first column after the prior's features is the anchor's stored bit.
                CounterfactualPredictor::NearestAnchor => test.x.iter().map(|x| x[PRIOR_FEATURES] as f32).collect(),
                CounterfactualPredictor::PlainPrior => {
                    prior.predict(&test.x.iter().flat_map(|x| x[..PRIOR_FEATURES].to_vec()).collect::<Vec<f64>>())
                }
                CounterfactualPredictor::CounterfactualHead => head.predict(&counterfactual_rows(test)),
            };
            (p, score(&guess, &y))
        })
        .collect()
}
