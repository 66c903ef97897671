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
//! Frame 0 is cold (no memory, no facts). A scene without a schedule is seen again unchanged
//! by later frames, where memories and certificates pay off. A scene file that announces a
//! schedule ([`datagen::announced`]) moves its spheres along their keyframes and shows each
//! frame's viewport: every frame renders the announced geometry (the certificate ledger
//! advances with it before any fact is read, as in E10) over the receivers in view, with the
//! prior evaluated at that geometry. Any sphere count renders: the prior is shown the nearest
//! spheres of each segment ([`datagen::scene::nearest_prior_spheres`]) and the certificates
//! track any number ([`crate::certificate::TRACKED`]).
//!
//! Invariants: the estimate is the frame code's, untouched; the reference is the exact sum over
//! the engine's oracle at the frame's geometry; nothing here depends on the thread count (one
//! method at a time, in order); bad settings are a [`RenderError`], never a panic.

use std::sync::Arc;
use std::time::Instant;

use datagen::Scene;
use datagen::announced::{Announced, Shown};
use datagen::oracle::Sphere;

use crate::Rgb;
use crate::elimination::RiskKind;
use crate::methods::Method;
use crate::schedule::{Frame, Phase};
use crate::study::{
    FrameInput, FrameTruth, MethodState, Rendered, Sampling, Unoccluded, ViewPrior, prior_rows, render_frame,
};

/// Most frames one render may ask for (as many as a schedule may announce).
pub const MAX_FRAMES: usize = datagen::announced::MAX_FRAMES;
/// Bytes a render of several methods may hold for reuse by all of them: each epoch's prior
/// rows and audit truths ([`reuse_bytes`]). A moving scene needs one set per frame; past this
/// (or with one method, which never comes back to an epoch) they are computed again for each
/// method instead of held.
const REUSE_CACHE_BYTES: usize = 384 << 20;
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
    #[error("the scene's schedule cannot be rendered: {field}: {why}")]
    Schedule { field: String, why: String },
    #[error("{frames} frames asked of a schedule that announces {announced}")]
    PastSchedule { frames: usize, announced: usize },
}

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    /// Methods in the order they are run and reported.
    pub methods: Vec<Method>,
    /// Physical queries allowed per receiver and frame.
    pub budget: usize,
    /// Frames rendered (the first one cold): with a schedule, its first `frames`; without one,
    /// revisits of the unchanged scene.
    pub frames: usize,
    /// The scene's announced motion and views (a scene file's `[schedule]` and keyframes).
    pub schedule: Option<Arc<Announced>>,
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
    /// Receivers the frame shows (its viewport).
    pub receivers: usize,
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
    /// The method's memories after the frame's commit (every method keeps all three; its spec
    /// names the one it reads): terms with a stored fact and the fact store's heap bytes, the
    /// world memory's records and bytes, the screen history's terms and bytes.
    pub stored_facts: u64,
    pub fact_bytes: u64,
    pub world_records: u64,
    pub world_bytes: u64,
    pub screen_terms: u64,
    pub screen_bytes: u64,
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

/// One method's frames and its final estimate (the last frame's receivers, in the order of
/// [`SceneRender::shown`]).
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
    /// The exact image of the last frame, over its receivers.
    pub reference: Vec<Rgb>,
    /// The receivers the last frame shows (ids, and its window's shape for a grid).
    pub shown: Shown,
    pub methods: Vec<MethodRender>,
    /// Seconds spent evaluating the prior (outside every batch).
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
        if let Some(a) = &self.schedule {
            a.check(scene).map_err(|r| RenderError::Schedule { field: r.field, why: r.why })?;
            if self.frames > a.frames {
                return Err(RenderError::PastSchedule { frames: self.frames, announced: a.frames });
            }
        }
        if self.methods.is_empty() {
            return Err(RenderError::NoMethod);
        }
        if let Some(m) = self.methods.iter().find(|m| m.spec().counterfactual_control())
            && self.counterfactual.is_none()
        {
            return Err(RenderError::NoCounterfactualHead(m.name()));
        }
        Ok(())
    }
}

/// What frame `t` of a render shows and where its spheres are.
struct FrameScene {
    spheres: Vec<Sphere>,
    shown: Shown,
}

/// The frames of a render: frame 0 cold; later ones moving where the announced geometry
/// differs from the previous frame's, warm revisits otherwise. `epochs[t]` numbers the distinct
/// (geometry, view) pairs in a row, so frames that share their prior inputs share its rows.
struct Plan {
    frames: Vec<Frame>,
    epochs: Vec<usize>,
    /// Terms in view per epoch.
    epoch_terms: Vec<usize>,
}

fn frame_scene(scene: &Scene, schedule: &Announced, t: usize) -> FrameScene {
    FrameScene { spheres: schedule.spheres_at(&scene.spheres, t), shown: schedule.shown(&scene.receivers, t) }
}

/// What holding every epoch's prior rows and audit truths costs: per term, the prior's
/// probability and residual scale (12 B) and a visibility in each of the two truth tables;
/// per table, a copy of the geometry, lights and receivers it was computed for (which is what
/// grows with a many-sphere scene's frames).
fn reuse_bytes(plan: &Plan, scene: &Scene) -> usize {
    let tables = 2usize;
    let geometry =
        scene.spheres.len() * std::mem::size_of::<Sphere>() + scene.emitters.len() * std::mem::size_of::<glam::DVec3>();
    let emitters = scene.emitters.len();
    plan.epoch_terms.iter().fold(0usize, |sum, &terms| {
        let receivers = terms.checked_div(emitters).unwrap_or(0);
        let epoch = terms * (std::mem::size_of::<f32>() + std::mem::size_of::<f64>() + tables)
            + tables * (geometry + receivers * std::mem::size_of::<usize>());
        sum.saturating_add(epoch)
    })
}

/// Whether a render holds every epoch's prior rows and truths (else only the current
/// epoch's): when a later method reads them and they fit in [`REUSE_CACHE_BYTES`].
fn keeps_every_epoch(methods: usize, plan: &Plan, scene: &Scene) -> bool {
    methods > 1 && reuse_bytes(plan, scene) <= REUSE_CACHE_BYTES
}

fn plan(scene: &Scene, schedule: &Announced, n: usize) -> Plan {
    let mut out = Plan { frames: Vec::with_capacity(n), epochs: Vec::with_capacity(n), epoch_terms: Vec::new() };
    let mut prev: Option<FrameScene> = None;
    for t in 0..n {
        let now = frame_scene(scene, schedule, t);
        let (moved, same_prior) = match &prev {
            None => (false, false),
            Some(p) => (p.spheres != now.spheres, p.spheres == now.spheres && p.shown == now.shown),
        };
        let phase = if t == 0 {
            Phase::Cold
        } else if moved {
            Phase::Moving
        } else {
            Phase::Warm
        };
        let step = out.frames.last().filter(|f: &&Frame| f.phase == phase).map_or(0, |f| f.step + 1);
        out.frames.push(Frame { index: t, phase, column: 0, first_of_phase: step == 0, step, after_gap: false });
        if !same_prior {
            out.epoch_terms.push(now.shown.ids.len() * scene.emitters.len());
        }
        out.epochs.push(out.epoch_terms.len() - 1);
        prev = Some(now);
    }
    out
}

/// Render `scene` with every method of `cfg`; `tick` is called once per (method, frame).
pub fn render(
    scene: &Scene,
    cfg: &RenderConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    tick: impl Fn(),
) -> Result<SceneRender, RenderError> {
    render_with(scene, cfg, prior, p_const, tick, |input, m, state| render_frame(input, m, state, true))
}

/// One frame's online batch on a pool of a given size ([`time_thread_counts`]).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ThreadTiming {
    pub method: Method,
    pub frame: usize,
    /// Threads of the pool that ran it.
    pub threads: usize,
    pub batch_us: f64,
    /// Physical queries the batch made (the frame's own, [`FrameSummary::queries`]).
    pub queries: u64,
}

/// The 2-core speedup of a render's frames, measured in one process (issue 15, item 5): the
/// render's own frames run on the pool `two`, and beside them one more state per method goes
/// through the same frames on the pool `one` (online batch only, no audit), made with the
/// render's empty state at the method's first frame. Of each frame, the extra state's run
/// comes first on even frames and after the render's on odd ones, so the two runs compared are
/// seconds apart and neither always goes first. `before_frame(method, frame)` runs just before
/// each frame's pair (a caller's own measurement of the machine in the same seconds:
/// `examples/frame_speedup.rs`). The render returned is [`render`]'s, bit for bit, and its
/// [`Timing`]s are the runs on `two`.
///
/// Why (docs/BENCHMARKS.md): pairs of whole `aureole render` processes, one thread then two,
/// compare frames minutes apart, and on the 2-vCPU VMs of the sittings one process's frame
/// varied 433-883 ms from one run to the next, more than the speedup being measured. Why only
/// one extra state (docs/trials/2026-12-25-frame-speedup/): copies of one state per run were
/// tried first, then one state per pool beside the render's own, and at 1,048,576 receivers
/// every further state held at once went with slower two-thread frames.
pub fn time_thread_counts(
    scene: &Scene,
    cfg: &RenderConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    one: &rayon::ThreadPool,
    two: &rayon::ThreadPool,
    mut before_frame: impl FnMut(Method, usize),
) -> Result<(SceneRender, Vec<ThreadTiming>), RenderError> {
    let mut timings = Vec::new();
    // The extra state of the method being rendered.
    let mut extra: Option<MethodState> = None;
    let rendered = render_with(
        scene,
        cfg,
        prior,
        p_const,
        || {},
        |input, m, state| {
            let frame = input.frame.index;
            if frame == 0 {
                // A method's first frame: its state is still the empty one it starts from.
                extra = Some(state.clone());
            }
            let own = extra.as_mut().expect("made at the method's first frame");
            let timing = |pool: &rayon::ThreadPool, out: &Rendered| ThreadTiming {
                method: m,
                frame,
                threads: pool.current_num_threads(),
                batch_us: out.online_seconds * 1e6,
                queries: out.record.queries,
            };
            before_frame(m, frame);
            let mut beside = || {
                let out = one.install(|| render_frame(input, m, own, false));
                timing(one, &out)
            };
            if frame % 2 == 0 {
                timings.push(beside());
            }
            let out = two.install(|| render_frame(input, m, state, true));
            timings.push(timing(two, &out));
            if frame % 2 == 1 {
                timings.push(beside());
            }
            out
        },
    )?;
    Ok((rendered, timings))
}

/// [`render`], each frame rendered by `frame(input, method, state)`, which returns
/// `render_frame(input, method, state, true)`'s result (and may do more around it).
fn render_with(
    scene: &Scene,
    cfg: &RenderConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    tick: impl Fn(),
    mut frame: impl FnMut(&FrameInput<'_>, Method, &mut MethodState) -> Rendered,
) -> Result<SceneRender, RenderError> {
    cfg.check(scene)?;
    let still = Announced::still(cfg.frames);
    let schedule = cfg.schedule.as_deref().unwrap_or(&still);
    let plan = plan(scene, schedule, cfg.frames);
    let keep_all = keeps_every_epoch(cfg.methods.len(), &plan, scene);
    let mut priors: Vec<Option<Arc<ViewPrior>>> = vec![None; plan.epoch_terms.len()];
    let mut prior_seconds = 0.0;
    let unoccluded = Unoccluded::of(scene);
    let sampling = Sampling {
        seed: &cfg.sampling_seed,
        rays_per_receiver: cfg.budget,
        counterfactual: cfg.counterfactual.as_deref(),
    };
    // The audit's truth per epoch (one geometry), shared by the methods, held like the priors.
    let mut truths: Vec<FrameTruth> = (0..plan.epoch_terms.len()).map(|_| FrameTruth::default()).collect();
    let mut methods = Vec::with_capacity(cfg.methods.len());
    for &m in &cfg.methods {
        let mut state = MethodState::for_scene(scene, m)?;
        let mut summaries = Vec::with_capacity(plan.frames.len());
        let mut timings = Vec::with_capacity(plan.frames.len());
        let mut estimate = Vec::new();
        // The scene as this frame sees it (only the spheres change).
        let mut at = scene.clone();
        for (f, &epoch) in plan.frames.iter().zip(&plan.epochs) {
            let FrameScene { spheres, shown } = frame_scene(scene, schedule, f.index);
            at.spheres = spheres;
            let view_prior = match &priors[epoch] {
                Some(p) => p.clone(),
                None => {
                    let t0 = Instant::now();
                    let p = Arc::new(prior_rows(prior, &at, &at.spheres, &shown.ids));
                    prior_seconds += t0.elapsed().as_secs_f64();
                    if !keep_all {
                        priors.iter_mut().for_each(|p| *p = None);
                        truths.iter_mut().for_each(|t| *t = FrameTruth::default());
                    }
                    priors[epoch] = Some(p.clone());
                    p
                }
            };
            let input = FrameInput {
                sampling: &sampling,
                scene: &at,
                receivers: &shown.ids,
                unoccluded: &unoccluded,
                frame: f,
                prior: &view_prior,
                p_const,
                replicate: 0,
                truth: &truths[epoch],
            };
            let out = frame(&input, m, &mut state);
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
                receivers: shown.ids.len(),
                queries: r.queries,
                certified_terms: r.certified_terms,
                // The record holds per-receiver means already.
                expected_mse: r.expected_mse,
                risk: r.risk,
                observed_se: r.observed_se,
                max_abs_error,
                false_accepts: r.false_accepts,
                stored_facts: state.facts.len() as u64,
                fact_bytes: state.facts.heap_bytes() as u64,
                world_records: state.memory.len() as u64,
                world_bytes: state.memory.heap_bytes() as u64,
                screen_terms: state.screen.len() as u64,
                screen_bytes: state.screen.heap_bytes() as u64,
            });
            timings.push(Timing { method: m, budget: cfg.budget, frame: f.index, batch_us: out.online_seconds * 1e6 });
            debug_assert_eq!(out.shown.len(), shown.ids.len());
            estimate = out.shown.into_iter().map(|(y, _)| y).collect();
            tick();
        }
        methods.push(MethodRender { method: m, frames: summaries, timings, estimate });
    }
    // The last frame's exact image, from the oracle at its geometry.
    let last = frame_scene(scene, schedule, cfg.frames - 1);
    let mut at = scene.clone();
    at.spheres = last.spheres;
    let truth = at.visibility();
    let emitters = scene.emitters.len();
    let reference: Vec<Rgb> = last
        .shown
        .ids
        .iter()
        .map(|&i| {
            let mut sum = [0.0; 3];
            for j in (0..emitters).filter(|&j| truth[i * emitters + j]) {
                let b = unoccluded.row(i)[j];
                (0..3).for_each(|c| sum[c] += b[c]);
            }
            sum
        })
        .collect();
    Ok(SceneRender { reference, shown: last.shown, methods, prior_seconds })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(methods: Vec<Method>) -> RenderConfig {
        RenderConfig {
            methods,
            budget: 2,
            frames: 2,
            sampling_seed: "test".into(),
            counterfactual: None,
            schedule: None,
        }
    }

    #[test]
    fn frames_are_cold_then_warm_revisits_or_moving_where_the_geometry_moves() {
        let scene = Scene::generate(100);
        let p = plan(&scene, &Announced::still(3), 3);
        assert_eq!(p.frames.iter().map(|f| f.phase).collect::<Vec<_>>(), [Phase::Cold, Phase::Warm, Phase::Warm]);
        assert!(p.frames[0].first_of_phase && p.frames[1].first_of_phase && !p.frames[2].first_of_phase);
        assert_eq!((p.epochs, p.epoch_terms), (vec![0, 0, 0], vec![2048 * 36]), "one prior for a still scene");
        // Sphere 0 moves until frame 2, then stays; the view changes at frame 3.
        let mut a = Announced::still(5);
        let c = scene.spheres[0].center + glam::DVec3::new(0.0, 0.1, 0.0);
        a.tracks = vec![vec![datagen::announced::Keyframe {
            frame: 2,
            center: c,
            radius: scene.spheres[0].radius,
            path: datagen::announced::Path::Line,
        }]];
        let w = datagen::announced::Window::Cells { rows: [0, 4], cols: [0, 4] };
        a.views = vec![
            datagen::announced::View {
                from: 0,
                window: datagen::announced::Window::Cells { rows: [0, 32], cols: [0, 64] },
                pan: [0, 0],
            },
            datagen::announced::View { from: 3, window: w, pan: [0, 0] },
        ];
        let p = plan(&scene, &a, 5);
        use Phase::*;
        assert_eq!(p.frames.iter().map(|f| f.phase).collect::<Vec<_>>(), [Cold, Moving, Moving, Warm, Warm]);
        assert_eq!(p.epochs, [0, 1, 2, 3, 3]);
        assert_eq!(p.epoch_terms[3], 16 * 36);
    }

    /// A render holds every epoch's priors and truths only for a later method, and only while
    /// they fit, counting the geometry copy each truth table keeps: a long moving scene of many
    /// spheres holds one epoch at a time (it held ~0.3 MB a frame per table at 10,000 spheres).
    #[test]
    fn every_epoch_is_held_only_for_a_later_method_and_only_while_it_fits() {
        let scene = Scene::generate(100);
        let frames = |epochs: usize, receivers: usize| Plan {
            frames: Vec::new(),
            epochs: (0..epochs).collect(),
            epoch_terms: vec![receivers * scene.emitters.len(); epochs],
        };
        let short = frames(3, 2048);
        assert!(keeps_every_epoch(2, &short, &scene));
        assert!(!keeps_every_epoch(1, &short, &scene), "one method never comes back to an epoch");
        let terms = REUSE_CACHE_BYTES / 14;
        assert!(!keeps_every_epoch(2, &frames(1, terms / 36 + 1), &scene), "a frame past the cache");
        let mut many = scene.clone();
        many.spheres = vec![scene.spheres[0]; 10_000];
        let per_epoch_geometry = 2 * 10_000 * std::mem::size_of::<Sphere>();
        let long = frames(REUSE_CACHE_BYTES / per_epoch_geometry + 1, 16);
        assert!(keeps_every_epoch(2, &long, &scene), "three spheres: every frame fits");
        assert!(!keeps_every_epoch(2, &long, &many), "10,000 spheres: the geometry copies do not");
        assert!(reuse_bytes(&long, &many) > long.epoch_terms.len() * per_epoch_geometry);
    }

    /// Timing the thread counts leaves the render bit for bit as it was (its own batches are
    /// the two-thread runs), and each timed batch made the frame's own queries, on the pool it
    /// names, in alternating order.
    #[test]
    fn timing_thread_counts_renders_the_same_frames() {
        let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
        let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors")).unwrap();
        let p_const = prior.train_mean_visibility().unwrap();
        let scene = Scene::generate(100);
        let c = cfg(vec![Method::CertificateElimination, Method::GuardedActive]);
        let plain = render(&scene, &c, &prior, p_const, || {}).unwrap();
        let [one, two] = [1, 2].map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap());
        let mut frames = Vec::new();
        let (timed, timings) =
            time_thread_counts(&scene, &c, &prior, p_const, &one, &two, |m, f| frames.push((m, f))).unwrap();
        assert_eq!(plain.reference, timed.reference);
        for (a, b) in plain.methods.iter().zip(&timed.methods) {
            assert_eq!(a.estimate, b.estimate);
            assert_eq!(serde_json::to_string(&a.frames).unwrap(), serde_json::to_string(&b.frames).unwrap());
            // The render's own batches are the runs on the two-thread pool.
            let on_two: Vec<f64> =
                timings.iter().filter(|t| t.method == b.method && t.threads == 2).map(|t| t.batch_us).collect();
            assert_eq!(on_two, b.timings.iter().map(|t| t.batch_us).collect::<Vec<_>>());
        }
        let each: Vec<_> = timings.iter().step_by(2).map(|t| (t.method, t.frame)).collect();
        assert_eq!(frames, each, "before_frame runs once before each frame's pair");
        assert_eq!(timings.len(), 2 * 2 * 2, "methods x frames x pools");
        for (k, t) in timings.iter().enumerate() {
            let m = plain.methods.iter().find(|r| r.method == t.method).unwrap();
            assert_eq!(t.queries, m.frames[t.frame].queries, "{t:?}");
            assert!(t.batch_us > 0.0);
            // The one-thread run first on even frames, second on odd ones.
            let expect = if t.frame % 2 == 0 { [1, 2][k % 2] } else { [2, 1][k % 2] };
            assert_eq!(t.threads, expect, "{t:?}");
        }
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
