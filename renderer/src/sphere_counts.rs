//! The sphere-count ablation (issue 14, "one prior for any sphere count"): on scenes with 1, 3,
//! 10 and 30 spheres, does a neural prior beat the constant one, as a classifier (test Brier
//! on labelled rays) and as the renderer's control (the cold frame's expected MSE at the
//! protocol's budget)?
//!
//! The scenes are the varied family's generator with the count fixed
//! ([`datagen::Family::varied_with_count`]) over the test split's ids; rays are labelled as the
//! varied family's datasets label them ([`datagen::dataset::scene_rows`]: features from the 3
//! spheres nearest each ray). Per scene and prior, the neural and constant predictors are
//! scored on the same rays, and the renderer runs certificate elimination with the neural
//! prior and with the constant (`ConstantPriorCertificates`) on the same uniforms: one cold
//! frame, so only the control differs. The constant is each checkpoint's own training mean.
//!
//! Invariants: records are a pure function of the priors and the scene ids (no thread count,
//! no timing); intervals are scene-bootstrap intervals with seeds derived from the prior's
//! label, the count and the quantity, never from display order.

use datagen::{Family, SceneRange};

use crate::methods::Method;
use crate::render::{RenderConfig, RenderError, render};
use crate::stats::Interval;

/// The sphere counts the ablation runs.
pub const COUNTS: [usize; 4] = [1, 3, 10, 30];
/// Physical queries per receiver (the protocol's budget).
pub const BUDGET: usize = 2;

/// One (prior, sphere count, scene) result.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    /// The prior's label (e.g. `floor36`, `varied`).
    pub prior: String,
    pub spheres: usize,
    pub scene: u32,
    pub rays: usize,
    pub brier_neural: f64,
    pub brier_constant: f64,
    /// Mean conditional expected linear-RGB MSE of the cold frame over every receiver.
    pub mse_neural: f64,
    pub mse_constant: f64,
}

/// The ablation of one prior: every count, every scene.
pub fn run(
    label: &str,
    prior: &infer::Checkpoint,
    p_const: f64,
    scenes: SceneRange,
    counts: &[usize],
    mut tick: impl FnMut(),
) -> Result<Vec<Record>, RenderError> {
    let cfg = RenderConfig {
        methods: vec![Method::CertificateElimination, Method::ConstantPriorCertificates],
        budget: BUDGET,
        frames: 1,
        sampling_seed: "aureole/sphere-counts/sampling".into(),
        counterfactual: None,
        schedule: None,
    };
    let mut out = Vec::new();
    for &n in counts {
        for id in scenes.ids() {
            let scene = Family::varied_with_count(id, n);
            let rows = datagen::dataset::scene_rows(Family::Varied, &scene, datagen::dataset::RAYS_PER_SCENE)?;
            let p = prior.predict(&rows.features);
            let neural = infer::metrics::score(&p, &rows.label);
            let constant = infer::metrics::score(&vec![p_const as f32; p.len()], &rows.label);
            let r = render(&scene, &cfg, prior, p_const, || {})?;
            out.push(Record {
                prior: label.into(),
                spheres: n,
                scene: id,
                rays: rows.label.len(),
                brier_neural: neural.brier,
                brier_constant: constant.brier,
                mse_neural: r.methods[0].frames[0].expected_mse,
                mse_constant: r.methods[1].frames[0].expected_mse,
            });
            tick();
        }
    }
    Ok(out)
}

/// One (prior, count) row of the summary.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Row {
    pub prior: String,
    pub spheres: usize,
    pub scenes: usize,
    pub brier_neural: Interval,
    pub brier_constant: Interval,
    /// `1 - Brier(neural) / Brier(constant)`.
    pub brier_reduction: Interval,
    pub mse_neural: Interval,
    pub mse_constant: Interval,
    /// `1 - MSE(neural) / MSE(constant)`: what the neural control saves the renderer.
    pub mse_reduction: Interval,
}

/// Per (prior, count) means and reductions with scene-bootstrap intervals, in record order.
pub fn summarise(records: &[Record]) -> Vec<Row> {
    let mut keys: Vec<(String, usize)> = Vec::new();
    for r in records {
        if !keys.iter().any(|(p, n)| *p == r.prior && *n == r.spheres) {
            keys.push((r.prior.clone(), r.spheres));
        }
    }
    keys.into_iter()
        .map(|(prior, n)| {
            let of = |f: fn(&Record) -> f64| -> Vec<f64> {
                records.iter().filter(|r| r.prior == prior && r.spheres == n).map(f).collect()
            };
            let (bn, bc, mn, mc) =
                (of(|r| r.brier_neural), of(|r| r.brier_constant), of(|r| r.mse_neural), of(|r| r.mse_constant));
            let seed = |what: &str| format!("aureole/sphere-counts/bootstrap/{prior}/{n}/{what}");
            Row {
                scenes: bn.len(),
                brier_neural: Interval::mean(&bn, &seed("brier-neural")),
                brier_constant: Interval::mean(&bc, &seed("brier-constant")),
                brier_reduction: Interval::reduction(&bn, &bc, &seed("brier-reduction")),
                mse_neural: Interval::mean(&mn, &seed("mse-neural")),
                mse_constant: Interval::mean(&mc, &seed("mse-constant")),
                mse_reduction: Interval::reduction(&mn, &mc, &seed("mse-reduction")),
                prior,
                spheres: n,
            }
        })
        .collect()
}
