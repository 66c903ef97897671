//! Rendering a user's scene: every receiver of one static scene, a few frames in a row, with
//! each chosen method, beside the exact reference (what `aureole render --scene FILE` runs).
//!
//! A study runs a schedule of viewports over generated scenes and keeps records for statistics;
//! this runs the same frame code ([`study`](crate::study)'s `render_frame`, the one the studies
//! use) over the whole receiver set of a scene the caller brings, and keeps what a person asks
//! of their own scene: per frame, the batch time, the queries per receiver, the expected MSE
//! (exact R2, or C2's path estimate for budgets above 2, as the record says) and the largest
//! error against the exact reference, and the final frame's estimate as an image.
//!
//! Frame 0 is cold (no memory, no facts); later frames see the same scene again, so memories
//! and certificates pay off there. The scene does not move: the announced-motion schedule of a
//! user scene is issue 14's later part. Any sphere count renders: the prior is shown the
//! nearest spheres of each segment ([`datagen::scene::nearest_prior_spheres`]) and the
//! certificates track any number ([`crate::certificate::TRACKED`]).
//!
//! Invariants: the estimate is the frame code's, untouched; the reference is the exact sum over
//! the engine's oracle; nothing here depends on the thread count (one method at a time, in
//! order); bad settings are a [`RenderError`], never a panic.

use std::sync::Arc;
use std::time::Instant;

use datagen::Scene;

use crate::Rgb;
use crate::elimination::RiskKind;
use crate::methods::Method;
use crate::schedule::{Frame, Phase};
use crate::study::{FrameInput, MethodState, Sampling, Unoccluded, prior_rows, render_frame};

/// Most frames one render may ask for.
pub const MAX_FRAMES: usize = 1_000;
/// Most physical queries per receiver and frame one render may ask for. A frame holds its
/// uniforms for every receiver at once (8 bytes per ray: 16 MiB for 2,048 receivers at this
/// cap), and 1,024 rays per receiver is far past where a floor36 receiver's 36-term sum needs sampling.
pub const MAX_BUDGET: usize = 1 << 10;
/// Most terms one render holds: 2^26 (67,108,864, e.g. a 1,024 x 1,024 grid lit by 64
/// emitters). Each term keeps its unoccluded RGB, the prior, the truth and, per certified
/// method, its facts: tens of bytes a term, so this bounds a render to a few GiB.
pub const MAX_RENDER_TERMS: usize = 1 << 26;
/// Most rays one frame draws (receivers x budget): its uniforms are held at once, 8 bytes a
/// ray, so 2^26 of them is 512 MiB.
pub const MAX_FRAME_RAYS: usize = 1 << 26;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("invalid scene: {0}")]
    Scene(#[from] datagen::error::SceneError),
    #[error(transparent)]
    Data(#[from] datagen::DatagenError),
    #[error("the certificate ledger cannot track this scene: {0}")]
    Geometry(#[from] crate::certificate::GeometryError),
    #[error("budget {0} rays per receiver is out of range (1..={MAX_BUDGET})")]
    Budget(usize),
    #[error("{0} frames is out of range (1..={MAX_FRAMES})")]
    Frames(usize),
    #[error("no method chosen")]
    NoMethod,
    #[error(
        "{terms} terms (receivers x emitters) is more than a render holds ({MAX_RENDER_TERMS}: a few words of memory per term and method)"
    )]
    TooManyTerms { terms: usize },
    #[error("{receivers} receivers x {budget} rays is more than one frame draws ({MAX_FRAME_RAYS}); lower --budget")]
    TooManyRays { receivers: usize, budget: usize },
    #[error("{0} needs the counterfactual head, and none was given")]
    NoCounterfactualHead(&'static str),
}

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    /// Methods in the order they are run and reported.
    pub methods: Vec<Method>,
    /// Physical queries allowed per receiver and frame.
    pub budget: usize,
    /// Frames in a row over the unchanged scene (the first one cold).
    pub frames: usize,
    /// Keys the common random numbers (every method sees the same uniforms per frame).
    pub sampling_seed: String,
    /// The counterfactual head, needed by [`Method::CertificateEliminationCf`] only.
    pub counterfactual: Option<Arc<infer::Checkpoint>>,
}

/// One method's frame: what the user trades (deterministic; the batch time is kept apart in
/// [`Timing`], as the studies keep it).
#[derive(Clone, Debug, serde::Serialize)]
pub struct FrameSummary {
    pub method: Method,
    /// Physical queries allowed per receiver and frame.
    pub budget: usize,
    pub frame: usize,
    pub phase: Phase,
    /// Physical queries made, over every receiver.
    pub queries: u64,
    /// Terms served exact from stored facts (certified methods).
    pub certified_terms: u64,
    /// Mean over receivers of the conditional expected linear-RGB MSE.
    pub expected_mse: f64,
    /// How `expected_mse` was obtained.
    pub risk: RiskKind,
    /// Mean over receivers of the actual squared error against the reference.
    pub observed_se: f64,
    /// Largest |estimate - reference| over receivers and channels.
    pub max_abs_error: f64,
    /// Served-exact terms the independent quadratic oracle disagrees with.
    pub false_accepts: u64,
}

/// Online time of one method's frame: the batch (freeze, draw, correct, commit), in
/// microseconds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Timing {
    pub method: Method,
    pub budget: usize,
    pub frame: usize,
    pub batch_us: f64,
}

/// One method's frames and its final estimate (receiver order).
#[derive(Clone, Debug)]
pub struct MethodRender {
    pub method: Method,
    pub frames: Vec<FrameSummary>,
    pub timings: Vec<Timing>,
    pub estimate: Vec<Rgb>,
}

/// A rendered scene: the exact reference, each method, and the prior's evaluation time
/// (outside every batch, as in the studies).
#[derive(Clone, Debug)]
pub struct SceneRender {
    pub reference: Vec<Rgb>,
    pub methods: Vec<MethodRender>,
    pub prior_seconds: f64,
}

impl RenderConfig {
    fn check(&self, scene: &Scene) -> Result<(), RenderError> {
        scene.validate()?;
        if scene.terms() > MAX_RENDER_TERMS {
            return Err(RenderError::TooManyTerms { terms: scene.terms() });
        }
        if !(1..=MAX_BUDGET).contains(&self.budget) {
            return Err(RenderError::Budget(self.budget));
        }
        if scene.receivers.len().saturating_mul(self.budget) > MAX_FRAME_RAYS {
            return Err(RenderError::TooManyRays { receivers: scene.receivers.len(), budget: self.budget });
        }
        if !(1..=MAX_FRAMES).contains(&self.frames) {
            return Err(RenderError::Frames(self.frames));
        }
        if self.methods.is_empty() {
            return Err(RenderError::NoMethod);
        }
        if let Some(m) = self.methods.iter().find(|m| m.counterfactual_control())
            && self.counterfactual.is_none()
        {
            return Err(RenderError::NoCounterfactualHead(m.name()));
        }
        Ok(())
    }
}

/// The frames of a render: frame 0 cold, the rest warm revisits of the same scene.
fn frames(n: usize) -> Vec<Frame> {
    (0..n)
        .map(|k| {
            let phase = if k == 0 { Phase::Cold } else { Phase::Warm };
            let step = k.saturating_sub(1);
            Frame { index: k, phase, column: 0, first_of_phase: step == 0, step, after_gap: false }
        })
        .collect()
}

/// Render `scene` with every method of `cfg`; `tick` is called once per (method, frame).
pub fn render(
    scene: &Scene,
    cfg: &RenderConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    tick: impl Fn(),
) -> Result<SceneRender, RenderError> {
    cfg.check(scene)?;
    let receivers: Vec<usize> = (0..scene.receivers.len()).collect();
    let t0 = Instant::now();
    let view_prior = prior_rows(prior, scene, &scene.spheres, &receivers);
    let prior_seconds = t0.elapsed().as_secs_f64();
    let unoccluded = Unoccluded::of(scene);
    let sampling = Sampling {
        seed: &cfg.sampling_seed,
        rays_per_receiver: cfg.budget,
        counterfactual: cfg.counterfactual.as_deref(),
    };
    let truth = scene.visibility();
    let emitters = scene.emitters.len();
    let reference: Vec<Rgb> = (0..scene.receivers.len())
        .map(|i| {
            let mut sum = [0.0; 3];
            for j in (0..emitters).filter(|&j| truth[i * emitters + j]) {
                let b = unoccluded.row(i)[j];
                (0..3).for_each(|c| sum[c] += b[c]);
            }
            sum
        })
        .collect();
    let schedule = frames(cfg.frames);
    let mut methods = Vec::with_capacity(cfg.methods.len());
    for &m in &cfg.methods {
        let mut state = MethodState::for_scene(scene, m)?;
        let mut summaries = Vec::with_capacity(schedule.len());
        let mut timings = Vec::with_capacity(schedule.len());
        let mut estimate = Vec::new();
        for f in &schedule {
            let input = FrameInput {
                sampling: &sampling,
                scene,
                receivers: &receivers,
                unoccluded: &unoccluded,
                frame: f,
                prior: &view_prior,
                p_const,
                replicate: 0,
            };
            let out = render_frame(&input, m, &mut state, true);
            // NaN-propagating: a NaN estimate must show, not be skipped by `f64::max`.
            let max_abs_error = out
                .shown
                .iter()
                .flat_map(|(y, r)| (0..3).map(move |c| (y[c] - r[c]).abs()))
                .fold(0.0, |a, d| if d > a || d.is_nan() { d } else { a });
            let r = &out.record;
            summaries.push(FrameSummary {
                method: m,
                budget: cfg.budget,
                frame: f.index,
                phase: f.phase,
                queries: r.queries,
                certified_terms: r.certified_terms,
                // The record holds per-receiver means already.
                expected_mse: r.expected_mse,
                risk: r.risk,
                observed_se: r.observed_se,
                max_abs_error,
                false_accepts: r.false_accepts,
            });
            timings.push(Timing { method: m, budget: cfg.budget, frame: f.index, batch_us: out.online_seconds * 1e6 });
            debug_assert_eq!(out.shown.len(), receivers.len());
            estimate = out.shown.into_iter().map(|(y, _)| y).collect();
            tick();
        }
        methods.push(MethodRender { method: m, frames: summaries, timings, estimate });
    }
    Ok(SceneRender { reference, methods, prior_seconds })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(methods: Vec<Method>) -> RenderConfig {
        RenderConfig { methods, budget: 2, frames: 2, sampling_seed: "test".into(), counterfactual: None }
    }

    #[test]
    fn frames_are_one_cold_then_warm_revisits() {
        let f = frames(3);
        assert_eq!(f.iter().map(|f| f.phase).collect::<Vec<_>>(), [Phase::Cold, Phase::Warm, Phase::Warm]);
        assert!(f[0].first_of_phase && f[1].first_of_phase && !f[2].first_of_phase);
    }

    #[test]
    fn bad_settings_are_typed_errors() {
        let scene = Scene::generate(100);
        let mut c = cfg(vec![Method::CertificateElimination]);
        c.budget = 0;
        assert!(matches!(c.check(&scene), Err(RenderError::Budget(0))));
        c.budget = MAX_BUDGET + 1;
        assert!(matches!(c.check(&scene), Err(RenderError::Budget(_))));
        c.budget = 2;
        c.frames = 0;
        assert!(matches!(c.check(&scene), Err(RenderError::Frames(0))));
        c.frames = 1;
        assert!(c.check(&scene).is_ok());
        assert!(matches!(cfg(vec![]).check(&scene), Err(RenderError::NoMethod)));
        assert!(matches!(
            cfg(vec![Method::CertificateEliminationCf]).check(&scene),
            Err(RenderError::NoCounterfactualHead("certificate_elimination_cf"))
        ));
        // A frame too large to hold: refused before anything is allocated, saying what to lower.
        let mut big = scene.clone();
        let grid = datagen::scene::Grid { rows: 1024, cols: 1024, x: (-2.0, 2.0), y: (-4.0, 4.0), z: 0.0 };
        big.receivers = datagen::scene::Receivers::Grid(grid);
        big.albedo = vec![[0.5; 3]; 1 << 20];
        assert!(c.check(&big).is_ok(), "a million receivers x 36 emitters fits");
        let mut lit = big.clone();
        lit.emitters = (0..100).map(|k| lit.emitters[k % 36]).collect();
        assert!(matches!(c.check(&lit), Err(RenderError::TooManyTerms { terms }) if terms == 100 << 20));
        c.budget = 128;
        assert!(matches!(c.check(&big), Err(RenderError::TooManyRays { receivers: 1048576, budget: 128 })));
        c.budget = 2;
        // Any sphere count renders (the prior sees the nearest per segment).
        for n in [0, 2] {
            let mut fewer = scene.clone();
            fewer.spheres.truncate(n);
            assert!(c.check(&fewer).is_ok(), "{n} spheres");
        }
        let mut bad = scene;
        bad.spheres[0].radius = f64::NAN;
        assert!(matches!(c.check(&bad), Err(RenderError::Scene(_))));
    }
}
