//! The physical studies E8, E9 (unannounced change) and E10 (announced known motion): scenes,
//! replicates and methods over a camera schedule, with common random numbers, online
//! estimates, and offline audits.
//!
//! Online and offline are separated in time, not only in code: a frame's online pass (freeze,
//! draw, correct, commit) runs for all its receivers and is timed; only then does the audit
//! read the exact reference and the independent quadratic oracle.

use std::borrow::Cow;
use std::ops::Range;
use std::time::Instant;

use datagen::Scene;
use datagen::oracle::Sphere;
use datagen::rng::{SceneRng, Stream};
use datagen::scene::{PriorView, luminance};
use rayon::prelude::*;

use crate::Rgb;
use crate::audit;
use crate::certificate::{Ledger, Rule, Snapshots};
use crate::elimination::{Certified, Draws, RiskKind, contributes, risk, unresolved_terms};
use crate::estimator::{Batch, Frozen, PhysicalQueries};
use crate::memory::{FactBlock, FactStore, PendingFacts, ScreenHistory, TermKey, TileFacts, WorldMemory, key};
use crate::methods::{
    ControlSource, Memory, Method, MethodSpec, OnlineState, Support, control_into, proposal_into, residual_scale,
};
use crate::schedule::{
    Frame, KnownMotion, Phase, announced_motion_schedule, hidden_change, relight, unannounced_change_schedule, viewport,
};
use datagen::simd::Kernel;

/// Which camera schedule and scene changes a study runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// The E8/E9 studies' 44 frames: relight, then an unannounced (hidden) change; the prior
    /// sees the initial geometry.
    UnannouncedChange,
    /// The E10 study's 72 frames: relight, then announced smooth motion, a jump and a return;
    /// the prior is re-evaluated for each frame's announced geometry.
    AnnouncedMotion,
}

impl Schedule {
    pub fn frames(self) -> Vec<Frame> {
        match self {
            Schedule::UnannouncedChange => unannounced_change_schedule(),
            Schedule::AnnouncedMotion => announced_motion_schedule(),
        }
    }
}

/// Physical queries against the scene's *current* geometry, counted.
struct Oracle<'a> {
    scene: &'a Visibility<'a>,
    receiver: usize,
    /// The receiver's position, found at its first query (as [`FactOracle`]'s).
    position: Option<glam::DVec3>,
    queries: u64,
}

impl PhysicalQueries for Oracle<'_> {
    #[inline(always)]
    fn query(&mut self, j: usize) -> bool {
        self.queries += 1;
        let (scene, i) = (self.scene.scene, self.receiver);
        let p = *self.position.get_or_insert_with(|| scene.receiver(i));
        self.scene.visible_from(p, j)
    }
}

/// The engine's exact visibility of a frame's terms: [`Scene::visible`], through the frame's
/// bounding-sphere hierarchy when the scene has at least
/// [`datagen::oracle::HIERARCHY_SPHERES`] spheres (bit for bit the same answers, without a
/// scan of every sphere per segment).
struct Visibility<'a> {
    scene: &'a Scene,
    hierarchy: Option<std::sync::Arc<datagen::oracle::SphereBvh>>,
}

impl<'a> Visibility<'a> {
    fn of(scene: &'a Scene) -> Self {
        let hierarchy = (scene.spheres.len() >= datagen::oracle::HIERARCHY_SPHERES)
            .then(|| datagen::oracle::SphereBvh::build(&scene.spheres).ok().map(std::sync::Arc::new))
            .flatten();
        Visibility { scene, hierarchy }
    }
    #[inline(always)]
    fn visible(&self, i: usize, j: usize) -> bool {
        self.visible_from(self.scene.receiver(i), j)
    }
    /// [`Visibility::visible`] of the term whose receiver sits at `p` (that receiver's
    /// position, so the same answer).
    #[inline(always)]
    fn visible_from(&self, p: glam::DVec3, j: usize) -> bool {
        let l = self.scene.emitters[j].position;
        match &self.hierarchy {
            Some(h) => datagen::oracle::visible_from_clearance(h.clearance(p, l)),
            None => datagen::oracle::visible(p, l, &self.scene.spheres),
        }
    }
}

/// The exact visibility of a frame's terms (slot-major: `slot * emitters + j`), computed once
/// and shared by every method's audit of that frame: the engine's oracle (the truth every
/// estimate is scored against) and, where a certified method asks, the independent quadratic
/// oracle that checks served facts. Each table is kept with the spheres, lights and receivers
/// it was computed for, and an input that differs gets a table computed for itself, so sharing
/// can never hand a method another frame's truth. (The audits computed the same truth once per
/// method: with ten E10 methods it was a third of the study's time, measured with `perf`.)
#[derive(Default)]
pub(crate) struct FrameTruth {
    engine: std::sync::OnceLock<TruthTable>,
    independent: std::sync::OnceLock<TruthTable>,
}

/// One oracle's visibilities of a frame and what they were computed for.
struct TruthTable {
    spheres: Vec<Sphere>,
    lights: Vec<glam::DVec3>,
    receivers: Vec<usize>,
    visible: Vec<bool>,
}

impl TruthTable {
    fn of(input: &FrameInput<'_>, visible: impl Fn(usize, usize) -> bool + Sync) -> Self {
        let (scene, emitters) = (input.scene, input.scene.emitters.len());
        let mut out = vec![false; input.receivers.len() * emitters];
        // Receivers in parallel (each slot's row written by one task): the same table for any
        // thread count. (`max(1)`: a chunk size of 0 panics; without emitters `out` is empty.)
        out.par_chunks_mut(emitters.max(1)).zip(input.receivers.par_iter()).for_each(|(row, &i)| {
            row.iter_mut().enumerate().for_each(|(j, v)| *v = visible(i, j));
        });
        TruthTable {
            spheres: scene.spheres.clone(),
            lights: scene.emitters.iter().map(|e| e.position).collect(),
            receivers: input.receivers.to_vec(),
            visible: out,
        }
    }
    fn is_for(&self, input: &FrameInput<'_>) -> bool {
        self.spheres == input.scene.spheres
            && self.receivers == input.receivers
            && self.lights.len() == input.scene.emitters.len()
            && self.lights.iter().zip(&input.scene.emitters).all(|(l, e)| *l == e.position)
    }
}

impl FrameTruth {
    /// The stored table when it is `input`'s, else one computed (and stored if none was); the
    /// oracle is made only when a table is computed.
    fn table<'t, F: Fn(usize, usize) -> bool + Sync>(
        cell: &'t std::sync::OnceLock<TruthTable>,
        input: &FrameInput<'_>,
        oracle: impl Fn() -> F,
    ) -> Cow<'t, [bool]> {
        let stored = cell.get_or_init(|| TruthTable::of(input, oracle()));
        if stored.is_for(input) {
            Cow::Borrowed(&stored.visible)
        } else {
            Cow::Owned(TruthTable::of(input, oracle()).visible)
        }
    }
    /// The engine's visibilities ([`Visibility`]) of `input`'s terms.
    fn engine(&self, input: &FrameInput<'_>) -> Cow<'_, [bool]> {
        Self::table(&self.engine, input, || {
            let engine = Visibility::of(input.scene);
            move |i, j| engine.visible(i, j)
        })
    }
    /// The independent quadratic oracle's visibilities of `input`'s terms.
    fn independent(&self, input: &FrameInput<'_>) -> Cow<'_, [bool]> {
        let scene = input.scene;
        Self::table(&self.independent, input, || {
            |i, j| datagen::quadratic::visible(scene.receiver(i), scene.emitters[j].position, &scene.spheres)
        })
    }
}

/// A certified method's physical query: traces the segment *and* records the fact (its
/// clearances and ledger entry), the extra clearance arithmetic a certificate query pays.
struct FactOracle<'a> {
    ledger: &'a Ledger,
    scene: &'a Scene,
    receiver: usize,
    /// The receiver's position, found at its first query (a grid cell's centre costs two
    /// divisions, and a receiver queries up to its budget of times).
    position: Option<glam::DVec3>,
    /// New facts of the frame (only what the store keeps), committed after every estimate
    /// exists.
    pending: &'a mut PendingFacts,
}

impl PhysicalQueries for FactOracle<'_> {
    #[inline(always)]
    fn query(&mut self, j: usize) -> bool {
        let (scene, i) = (self.scene, self.receiver);
        let p = *self.position.get_or_insert_with(|| scene.receiver(i));
        self.pending.record(self.ledger, key(i, j), p, scene.emitters[j].position)
    }
}

/// One (scene, replicate, frame, method) record: sums or means over the viewport's receivers
/// and the three channels.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct FrameRecord {
    pub scene: u32,
    pub replicate: u32,
    pub frame: usize,
    pub phase: Phase,
    pub method: Method,
    /// Physical queries allowed per receiver.
    pub budget: usize,
    /// Conditional expected linear-RGB MSE given the frozen control and proposal (R2 / C2;
    /// plug-in: squared bias; wrong certificates add their squared bias).
    pub expected_mse: f64,
    /// How `expected_mse` was obtained (exact, or the C2 path estimate for budgets > 2).
    pub risk: RiskKind,
    /// Squared error of the actual estimate against the exact reference.
    pub observed_se: f64,
    /// Physical queries made (unused budget is savings, never reassigned).
    pub queries: u64,
    /// Terms served exact from stored facts (certified methods), summed over receivers.
    pub certified_terms: u64,
    /// Served-exact terms that disagree with the independent quadratic oracle.
    pub false_accepts: u64,
    /// Served-exact terms that disagree with the engine's own oracle.
    pub false_accepts_engine: u64,
    pub memory_records: usize,
    pub trust_epoch: u32,
}

/// Online time of one frame-method batch (kept apart from the deterministic records).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Timing {
    pub scene: u32,
    pub replicate: u32,
    pub frame: usize,
    pub phase: Phase,
    pub method: Method,
    pub budget: usize,
    pub batch_us: f64,
}

/// Settings of one study run.
#[derive(Clone, Debug)]
pub struct StudyConfig {
    pub name: String,
    pub schedule: Schedule,
    pub scenes: Vec<u32>,
    pub replicates: u32,
    pub methods: Vec<Method>,
    /// Keys the common random numbers (E9 uses new sampling seeds).
    pub sampling_seed: String,
    pub rays_per_receiver: usize,
    /// (scene, replicate) whose per-receiver estimates are kept at `preview_frames`.
    pub preview: Option<(u32, u32)>,
    pub preview_frames: Vec<usize>,
    /// The counterfactual head, for [`Method::CertificateEliminationCf`].
    pub counterfactual: Option<std::sync::Arc<infer::Checkpoint>>,
    /// The scenes of `scenes` when a user brings them (scene files, found by id); None: the
    /// floor36 scenes of those ids. The schedule's relight, hidden change and announced motion
    /// are drawn per scene id and sphere, so they apply to any scene.
    pub scene_files: Option<std::sync::Arc<Vec<Scene>>>,
}

/// E8/E9 frames kept for previews: the last revisit frame, the first and the last
/// hidden-change frame.
pub const PREVIEW_FRAMES: [usize; 3] = [27, 36, 43];
/// E10 frames kept for previews: the last smooth frame, the first jump and the first return frame.
pub const E10_PREVIEW_FRAMES: [usize; 3] = [51, 52, 60];

/// One method's actual estimates over the viewport at one frame, with the exact reference
/// (Figure 8). Row-major 16 x 20.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Preview {
    pub method: Method,
    pub frame: usize,
    pub estimates: Vec<Rgb>,
    pub reference: Vec<Rgb>,
}

/// Results of a study: records in (scene, replicate, method, frame) order, and timings.
pub struct StudyOutput {
    pub records: Vec<FrameRecord>,
    pub timings: Vec<Timing>,
    /// Seconds spent evaluating the prior (reported separately from batch time).
    pub prior_seconds: f64,
    pub previews: Vec<Preview>,
}

/// The prior's visibility for each term of each viewport receiver (slot order), with the
/// proposal shape it induces (`residual_scale(p)`, computed with the prior, not per batch);
/// one row of `emitters` terms per slot.
pub(crate) struct ViewPrior {
    emitters: usize,
    p: Vec<f32>,
    shape: Vec<f64>,
}

impl ViewPrior {
    /// The proposal shape of slot `slot`'s terms.
    pub(crate) fn shape(&self, slot: usize) -> &[f64] {
        &self.shape[slot * self.emitters..(slot + 1) * self.emitters]
    }
}

impl std::ops::Index<usize> for ViewPrior {
    type Output = [f32];
    fn index(&self, slot: usize) -> &[f32] {
        &self.p[slot * self.emitters..(slot + 1) * self.emitters]
    }
}

/// Receivers per block of [`prior_rows`]: a block's features are built and evaluated together
/// (18 MiB of features at 36 emitters), so a million-receiver frame never holds all of them.
const PRIOR_BLOCK_RECEIVERS: usize = 4096;

/// Prior rows of `receivers` at geometry `spheres`, evaluated in blocks of receivers, in
/// parallel (each row's value is independent of its block: `infer`'s contract, so the result
/// is the same for any block size and thread count).
pub(crate) fn prior_rows(
    prior: &infer::Checkpoint,
    scene: &Scene,
    spheres: &[Sphere],
    receivers: &[usize],
) -> ViewPrior {
    let emitters = scene.emitters.len();
    let mut p = vec![0.0f32; receivers.len() * emitters];
    if spheres.is_empty() {
        // Nothing occludes: visibility is exactly 1 and no model is asked.
        p.fill(1.0);
    } else {
        // floor36's canonical spheres once per geometry; other counts per segment (nearest).
        use rayon::prelude::*;
        let view = PriorView::new(spheres);
        p.par_chunks_mut(PRIOR_BLOCK_RECEIVERS * emitters).zip(receivers.par_chunks(PRIOR_BLOCK_RECEIVERS)).for_each(
            |(out, block)| {
                let mut feats = Vec::with_capacity(out.len() * datagen::scene::FEATURE_NAMES.len());
                for &i in block {
                    let p = scene.receiver(i);
                    for e in &scene.emitters {
                        let seen = view.spheres_for(p, e.position).expect("at least one sphere");
                        feats.extend_from_slice(&datagen::scene::prior_features(p, e.position, &seen));
                    }
                }
                prior.predict_into(&feats, out);
            },
        );
    }
    let shape = p.iter().map(|&v| residual_scale(v as f64)).collect();
    ViewPrior { emitters, p, shape }
}

/// The scene state a frame is rendered at: E8 applies relight and the hidden change in place;
/// E10 relights and sets the announced geometry of the frame.
struct World {
    initial: Scene,
    motion: KnownMotion,
    schedule: Schedule,
}

impl World {
    fn new(scene_id: u32, schedule: Schedule, files: Option<&[Scene]>) -> Self {
        let initial = match files {
            Some(f) => f.iter().find(|s| s.id == scene_id).expect("the study's scenes are its files").clone(),
            None => Scene::generate(scene_id),
        };
        let motion = KnownMotion::of(&initial);
        World { initial, motion, schedule }
    }
    fn apply(&self, scene: &mut Scene, f: &Frame) {
        if f.first_of_phase && f.phase == Phase::Relight {
            relight(scene);
        }
        match self.schedule {
            Schedule::UnannouncedChange if f.first_of_phase && f.phase == Phase::HiddenChange => hidden_change(scene),
            Schedule::UnannouncedChange => {}
            Schedule::AnnouncedMotion => scene.spheres = self.motion.spheres(&self.initial.spheres, f),
        }
    }
    /// The geometry the prior is evaluated at for frame `f`: the initial one in E8 (a hidden
    /// change is hidden from it too), the announced one in E10.
    fn prior_geometry(&self, f: &Frame) -> Vec<Sphere> {
        match self.schedule {
            Schedule::UnannouncedChange => self.initial.spheres.clone(),
            Schedule::AnnouncedMotion => self.motion.spheres(&self.initial.spheres, f),
        }
    }
}

/// One method's walk through a schedule: the scene as each frame sees it, the method's online
/// state and the unoccluded contributions. Studies and the batch bench step it the same way.
struct Walk<'w> {
    world: &'w World,
    scene: Scene,
    state: MethodState,
    unoccluded: Unoccluded,
}

impl<'w> Walk<'w> {
    fn new(world: &'w World, method: Method) -> Self {
        let scene = world.initial.clone();
        let state = MethodState::new(&scene, method);
        let unoccluded = Unoccluded::of(&scene);
        Walk { world, scene, state, unoccluded }
    }

    /// Moves to frame `f` (relight, hidden change or announced motion; the screen cache is
    /// emptied after a gap) and returns the receivers the frame's viewport shows.
    fn enter(&mut self, f: &Frame) -> Vec<usize> {
        self.world.apply(&mut self.scene, f);
        self.unoccluded.refresh(&self.scene);
        if f.after_gap {
            self.state.screen.clear();
        }
        viewport(f.column)
    }

    /// Enters frame `f` and renders it (`audit_on`: with the audit against `truth`).
    fn render(&mut self, f: &Frame, frame: FrameContext<'_>, m: Method, audit_on: bool) -> Rendered {
        let receivers = self.enter(f);
        let input = FrameInput {
            sampling: frame.sampling,
            scene: &self.scene,
            receivers: &receivers,
            unoccluded: &self.unoccluded,
            frame: f,
            prior: frame.prior,
            p_const: frame.p_const,
            replicate: frame.replicate,
            truth: frame.truth,
        };
        render_frame(&input, m, &mut self.state, audit_on)
    }
}

/// What a frame's input takes from its study rather than from the walk through the scene.
#[derive(Clone, Copy)]
struct FrameContext<'a> {
    sampling: &'a Sampling<'a>,
    prior: &'a ViewPrior,
    p_const: f64,
    replicate: u32,
    truth: &'a FrameTruth,
}

/// Prior rows per frame, evaluated once per distinct (geometry, viewport) and shared by every
/// method (prior evaluation time is reported apart from batch time).
fn frame_priors(prior: &infer::Checkpoint, world: &World, schedule: &[Frame]) -> Vec<std::sync::Arc<ViewPrior>> {
    let mut cache: Vec<(Vec<Sphere>, usize, std::sync::Arc<ViewPrior>)> = Vec::new();
    schedule
        .iter()
        .map(|f| {
            let g = world.prior_geometry(f);
            if let Some((_, _, p)) = cache.iter().find(|(cg, col, _)| *col == f.column && *cg == g) {
                return p.clone();
            }
            let p = std::sync::Arc::new(prior_rows(prior, &world.initial, &g, &viewport(f.column)));
            cache.push((g, f.column, p.clone()));
            p
        })
        .collect()
}

/// Everything one method carries from frame to frame.
#[derive(Clone)]
pub(crate) struct MethodState {
    pub(crate) memory: WorldMemory,
    pub(crate) screen: ScreenHistory,
    /// Certified methods: the facts of each (receiver, emitter) term ever traced.
    pub(crate) facts: FactStore,
    ledger: Ledger,
}

impl MethodState {
    fn new(scene: &Scene, m: Method) -> Self {
        Self::for_scene(scene, m).expect("floor36 geometry is finite and small")
    }
    /// A method's empty state on `scene`; refused when the ledger cannot track its geometry.
    pub(crate) fn for_scene(scene: &Scene, m: Method) -> Result<Self, crate::certificate::GeometryError> {
        Ok(MethodState {
            memory: WorldMemory::sized_for(scene.emitters.len()),
            screen: ScreenHistory::default(),
            facts: {
                let spec = m.spec();
                let rule = match spec.support() {
                    Some(Support::Certificates(rule)) => Some(rule),
                    _ => None,
                };
                let store =
                    if spec.counterfactual_control() { FactStore::with_margins(rule) } else { FactStore::new(rule) };
                let mut store = store.sized_for(scene.emitters.len());
                // Blocks up front for the methods that keep facts (`FactStore::reserve`); the
                // global reset clears its store whenever the geometry moves, so it does not.
                if matches!(spec.support(), Some(Support::Certificates(_) | Support::Unsafe)) {
                    store.reserve(scene.receivers.len());
                }
                store
            },
            // Only the snapshot rule reads past geometry; every other method keeps the current
            // one (a long many-sphere render would otherwise hold every frame's spheres).
            ledger: Ledger::new(&scene.spheres)?.with_guard(crate::certificate::FLOOR36_GUARD).keeping(
                if m.spec().support() == Some(Support::Certificates(Rule::Snapshot)) {
                    Snapshots::Every
                } else {
                    Snapshots::CurrentOnly
                },
            ),
        })
    }
}

/// How a run draws its rays: what keys the common random numbers, the per-receiver budget,
/// and the counterfactual head (for [`Method::CertificateEliminationCf`]).
pub(crate) struct Sampling<'a> {
    pub(crate) seed: &'a str,
    pub(crate) rays_per_receiver: usize,
    pub(crate) counterfactual: Option<&'a infer::Checkpoint>,
}

impl StudyConfig {
    fn sampling(&self) -> Sampling<'_> {
        Sampling {
            seed: &self.sampling_seed,
            rays_per_receiver: self.rays_per_receiver,
            counterfactual: self.counterfactual.as_deref(),
        }
    }
}

/// What one frame renders with, shared by every receiver.
pub(crate) struct FrameInput<'a> {
    pub(crate) sampling: &'a Sampling<'a>,
    pub(crate) scene: &'a Scene,
    /// The receivers this frame renders (a study's viewport, or every receiver), in slot order.
    pub(crate) receivers: &'a [usize],
    /// The scene's unoccluded contributions, prepared per lighting (not per frame).
    pub(crate) unoccluded: &'a Unoccluded,
    pub(crate) frame: &'a Frame,
    pub(crate) prior: &'a ViewPrior,
    pub(crate) p_const: f64,
    pub(crate) replicate: u32,
    /// The frame's exact visibilities for the audit, shared by the methods rendering it.
    pub(crate) truth: &'a FrameTruth,
}

/// Every receiver's unoccluded contributions `b_ij` (they depend on the receiver, its albedo
/// and the emitters, never on the spheres), computed once per lighting instead of once per
/// frame: a relight is the only schedule event that changes them, and [`Unoccluded::refresh`]
/// compares the lighting itself rather than trusting a schedule flag.
#[derive(Clone)]
pub(crate) struct Unoccluded {
    emitters: Vec<datagen::scene::Emitter>,
    albedo: Vec<Rgb>,
    /// `b[i * emitters + j]`.
    b: Vec<Rgb>,
    /// `contributes(b)` of each term, in the same order: a certified batch reads it for every
    /// term of every frame to find the draws' support (a byte where `b` is 24).
    lit: Vec<bool>,
}

impl Unoccluded {
    pub(crate) fn of(scene: &Scene) -> Self {
        let emitters = scene.emitters.len();
        // Sized up front: a million-receiver frame's table is 24 bytes a term, and a growing
        // collect could leave it with twice that.
        let mut b = Vec::with_capacity(scene.terms());
        for i in 0..scene.receivers.len() {
            b.extend((0..emitters).map(|j| scene.unoccluded(i, j)));
        }
        let lit = b.iter().map(|&b| contributes(b)).collect();
        Unoccluded { emitters: scene.emitters.clone(), albedo: scene.albedo.clone(), b, lit }
    }
    /// Recompute if the scene's lighting (emitters or albedo) is not the one tabulated.
    fn refresh(&mut self, scene: &Scene) {
        if scene.emitters != self.emitters || scene.albedo != self.albedo {
            *self = Unoccluded::of(scene);
        }
    }
    /// Receiver `i`'s contributions, one per emitter.
    pub(crate) fn row(&self, i: usize) -> &[Rgb] {
        let n = self.emitters.len();
        &self.b[i * n..(i + 1) * n]
    }
    /// Which of receiver `i`'s terms can contribute ([`contributes`] of its row).
    fn lit_row(&self, i: usize) -> &[bool] {
        let n = self.emitters.len();
        &self.lit[i * n..(i + 1) * n]
    }
}

/// A frame's result: the record, the online seconds, and with the audit each receiver's
/// (estimate, exact reference).
pub(crate) struct Rendered {
    pub(crate) record: FrameRecord,
    pub(crate) online_seconds: f64,
    pub(crate) shown: Vec<(Rgb, Rgb)>,
}

fn run_one(
    cfg: &StudyConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    scene_id: u32,
    replicate: u32,
) -> (Vec<FrameRecord>, Vec<Timing>, f64, Vec<Preview>) {
    let schedule = cfg.schedule.frames();
    let world = World::new(scene_id, cfg.schedule, cfg.scene_files.as_deref().map(Vec::as_slice));
    let t0 = Instant::now();
    let priors = frame_priors(prior, &world, &schedule);
    let prior_seconds = t0.elapsed().as_secs_f64();

    let mut records = Vec::new();
    let mut timings = Vec::new();
    let mut previews = Vec::new();
    let keep = cfg.preview == Some((scene_id, replicate));
    let sampling = cfg.sampling();
    // One truth per frame, computed by the first method's audit and read by the others'.
    let truths: Vec<FrameTruth> = schedule.iter().map(|_| FrameTruth::default()).collect();
    for &m in &cfg.methods {
        let mut walk = Walk::new(&world, m);
        for f in &schedule {
            let context = FrameContext {
                sampling: &sampling,
                prior: &priors[f.index],
                p_const,
                replicate,
                truth: &truths[f.index],
            };
            let out = walk.render(f, context, m, true);
            timings.push(Timing {
                scene: scene_id,
                replicate,
                frame: f.index,
                phase: f.phase,
                method: m,
                budget: cfg.rays_per_receiver,
                batch_us: out.online_seconds * 1e6,
            });
            records.push(out.record);
            if keep && cfg.preview_frames.contains(&f.index) {
                let (estimates, reference) = out.shown.into_iter().unzip();
                previews.push(Preview { method: m, frame: f.index, estimates, reference });
            }
        }
    }
    (records, timings, prior_seconds, previews)
}

/// The most receivers a tile of a frame's online batch holds. A frame of more than one tile
/// runs its tiles in parallel ([`tile_ranges`]).
const BATCH_TILE: usize = 4096;
/// Frames of at most this many receivers are one tile, run inline on the caller's thread: a
/// study's 320-receiver viewport (the studies are parallel over scenes already), whose batch is
/// a few hundred microseconds.
const ONE_TILE: usize = 1024;
/// The fewest receivers a tile of a frame of more than [`ONE_TILE`] holds: a frame of 2,048 or
/// 4,096 receivers was one tile of 4,096, so a second thread had nothing to do (issue 15,
/// item 5).
const MIN_TILE: usize = 256;
/// How many tiles a frame of more than [`ONE_TILE`] is cut into where [`MIN_TILE`] and
/// [`BATCH_TILE`] allow (a 65,536-receiver frame: 16 tiles of 4,096, as before the cut).
const TILES: usize = 16;

/// A frame's online pass over its receiver slots, cut into `ranges` ([`tile_ranges`]):
/// `batch.tile` renders a range of slots, reading state frozen for the frame and changing only
/// its own entry of `contexts` (one per range: a certified tile's receivers' fact blocks), and returns
/// what it made. Tiles run in parallel (when there is more than one) and come back in slot
/// order, so the frame's estimates and the facts or observations it commits are the same, in
/// the same order, for any thread count. (A large cold frame's facts are hundreds of megabytes:
/// what waits for a commit stays in its tile rather than being copied into one vector, which
/// cost a second at a million receivers.) `kernel` is the instruction set the tiles are
/// compiled for ([`run_tile`]).
fn over_tiles<B: TileBatch>(
    ranges: Vec<Range<usize>>,
    batch: &B,
    contexts: Vec<B::Context>,
    kernel: Kernel,
) -> Vec<B::Tile> {
    assert_eq!(ranges.len(), contexts.len(), "one context per tile");
    if ranges.len() == 1 {
        let (range, context) = ranges.into_iter().zip(contexts).next().expect("one tile");
        return vec![run_tile(batch, range, context, kernel)];
    }
    ranges.into_par_iter().zip(contexts).map(|(range, context)| run_tile(batch, range, context, kernel)).collect()
}

/// The tiles of a frame of `slots` receiver slots, in order: one for a frame of at most
/// [`ONE_TILE`] (even an empty one), else consecutive ranges of [`tile_len`]. The cut depends on
/// the frame alone, never on the thread count, and a frame's bits do not depend on it either
/// (`a_frame_is_the_same_bits_for_any_tiling`).
fn tile_ranges(slots: usize) -> Vec<Range<usize>> {
    tile_ranges_of(slots, tile_len(slots))
}

/// Receivers per tile of a frame of `slots`: [`TILES`] tiles, each between [`MIN_TILE`] and
/// [`BATCH_TILE`] receivers (the last may hold fewer), or the whole frame up to [`ONE_TILE`].
fn tile_len(slots: usize) -> usize {
    if slots <= ONE_TILE { slots.max(1) } else { slots.div_ceil(TILES).clamp(MIN_TILE, BATCH_TILE) }
}

/// Consecutive ranges of `len` slots (the last may be shorter) covering `0..slots`; one empty
/// range for an empty frame.
fn tile_ranges_of(slots: usize, len: usize) -> Vec<Range<usize>> {
    if slots <= len {
        return std::iter::once(0..slots).collect();
    }
    (0..slots.div_ceil(len)).map(|t| t * len..((t + 1) * len).min(slots)).collect()
}

/// A frame's online batch, one tile of receiver slots at a time ([`over_tiles`]).
trait TileBatch: Sync {
    type Tile: Send;
    /// What one tile may change besides what it returns (its receivers' fact blocks).
    type Context: Send;
    /// Render `slots`. Implementations are `#[inline(always)]`, so [`run_tile`] compiles them
    /// into its AVX2 kernel.
    fn tile(&self, slots: Range<usize>, context: Self::Context) -> Self::Tile;
}

/// One tile, compiled for AVX2 when `kernel` is AVX2 or more and the CPU has it (see
/// [`tile_avx2`]), portable otherwise.
#[inline(always)]
fn run_tile<B: TileBatch>(batch: &B, slots: Range<usize>, context: B::Context, kernel: Kernel) -> B::Tile {
    #[cfg(target_arch = "x86_64")]
    if kernel.or_portable() != Kernel::Portable {
        // SAFETY: `or_portable` keeps a kernel only where the CPU runs it, and AVX-512 implies AVX2.
        return unsafe { tile_avx2(batch, slots, context) };
    }
    batch.tile(slots, context)
}

/// [`TileBatch::tile`] and what it inlines, encoded for AVX2: three-operand instructions and
/// wider vectors where the compiler finds them. The results are the portable build's, bit for
/// bit: Rust never fuses `a * b + c` into one rounding and keeps every operation's order, so
/// only the encoding changes (the study records are the same on either path:
/// `tests/renderer.rs`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tile_avx2<B: TileBatch>(batch: &B, slots: Range<usize>, context: B::Context) -> B::Tile {
    batch.tile(slots, context)
}

/// Every slot of a frame's tiles, in slot order, as (tile, slot within it): how the audit walks
/// the problems a frame kept. `slots` says how many a tile holds.
fn tile_slots<T>(tiles: &[T], slots: impl Fn(&T) -> usize) -> Vec<(&T, usize)> {
    tiles.iter().flat_map(|t| (0..slots(t)).map(move |k| (t, k))).collect()
}

/// Common random numbers: the same uniforms for every method, per receiver slot and draw
/// (`rays_per_receiver` a slot, slot after slot), keyed by the frame. Each tile draws its own
/// slots' uniforms when it starts ([`FrameUniforms::fill`]), from a copy of the frame's stream
/// skipped to its first slot: the same uniforms, bit for bit, as one run over the frame.
///
/// Why per tile (issue 15, item 5): drawn for the whole frame before the tiles, they were a
/// frame-sized buffer (1 MB at 65,536 receivers, 16 MB at 1,048,576) allocated and faulted in
/// every frame, and a pass of ~1 ms at 65,536 receivers that two threads ran only 1.3-1.7x
/// faster, in front of the parallel tiles (docs/trials/2026-12-25-tile-uniforms/). In the tiles
/// they run in parallel with everything else, in a tile-sized buffer.
struct FrameUniforms {
    crn: SceneRng,
    per_slot: usize,
}

impl FrameUniforms {
    fn of(input: &FrameInput<'_>) -> Self {
        let key = format!(
            "{}/scene/{}/replicate/{}/frame/{}",
            input.sampling.seed, input.scene.id, input.replicate, input.frame.index
        );
        Self::keyed(&key, input.sampling.rays_per_receiver)
    }
    fn keyed(key: &str, per_slot: usize) -> Self {
        FrameUniforms { crn: SceneRng::new(key, Stream::Labels), per_slot }
    }
    /// The uniforms of frame slots `slots`, into `out` (replacing what it held): slot `s`'s are
    /// `out[(s - slots.start) * n..][..n]`.
    fn fill(&self, slots: Range<usize>, out: &mut Vec<f64>) {
        out.clear();
        out.resize(slots.len() * self.per_slot, 0.0);
        let mut rng = self.crn.clone();
        rng.skip_uniforms((slots.start * self.per_slot) as u64);
        rng.fill_uniforms(out);
    }
}

pub(crate) fn render_frame(input: &FrameInput<'_>, m: Method, state: &mut MethodState, audit_on: bool) -> Rendered {
    let tiles = tile_ranges(input.receivers.len());
    render_frame_on(input, m, state, audit_on, Kernel::detect(), tiles)
}

/// [`render_frame`] with its tiles compiled for `kernel` (the same bits on every kernel).
fn render_frame_on(
    input: &FrameInput<'_>,
    m: Method,
    state: &mut MethodState,
    audit_on: bool,
    kernel: Kernel,
    tiles: Vec<Range<usize>>,
) -> Rendered {
    match m.spec().memory {
        Memory::Facts(support) => certified_frame(input, m, support, state, audit_on, kernel, tiles),
        Memory::None | Memory::Screen | Memory::World { .. } => memory_frame(input, m, state, audit_on, kernel, tiles),
    }
}

/// Sums over a frame's receivers, turned into a record.
#[derive(Default)]
struct Tally {
    expected: f64,
    observed: f64,
    queries: u64,
    certified: u64,
    false_accepts: u64,
    false_engine: u64,
    path_risk: bool,
    shown: Vec<(Rgb, Rgb)>,
}

impl Tally {
    fn record(
        self,
        input: &FrameInput<'_>,
        m: Method,
        state: &MethodState,
        receivers: usize,
    ) -> (FrameRecord, Vec<(Rgb, Rgb)>) {
        let n = receivers as f64;
        let memory_records = if m.spec().support().is_some() { state.facts.len() } else { state.memory.len() };
        let record = FrameRecord {
            scene: input.scene.id,
            replicate: input.replicate,
            frame: input.frame.index,
            phase: input.frame.phase,
            method: m,
            budget: input.sampling.rays_per_receiver,
            expected_mse: self.expected / n,
            risk: if self.path_risk { RiskKind::Path } else { RiskKind::Exact },
            observed_se: self.observed / n,
            queries: self.queries,
            certified_terms: self.certified,
            false_accepts: self.false_accepts,
            false_accepts_engine: self.false_engine,
            memory_records,
            trust_epoch: state.memory.epoch(),
        };
        (record, self.shown)
    }
}

/// What every tile of a frame shares, whatever the method: the frame's input, the state frozen
/// for the frame, its emitters and budget, and its common random numbers.
#[derive(Clone, Copy)]
struct FrameShared<'a, 'f> {
    input: &'f FrameInput<'a>,
    state: &'f MethodState,
    emitters: usize,
    n: usize,
    uniforms: &'f FrameUniforms,
}

/// What a memory method's tiles share: the frame's, the method and the frame's oracle.
struct MemoryBatch<'a, 'f> {
    frame: FrameShared<'a, 'f>,
    spec: MethodSpec,
    engine: &'f Visibility<'f>,
}

impl TileBatch for MemoryBatch<'_, '_> {
    type Tile = MemoryTile;
    type Context = ();
    #[inline(always)]
    fn tile(&self, slots: Range<usize>, (): ()) -> MemoryTile {
        let MemoryBatch { frame: FrameShared { input, state, emitters, n, uniforms }, spec, engine } = *self;
        let receivers = input.receivers;
        let mut us_tile = Vec::new();
        if spec.draws_rays() {
            uniforms.fill(slots.clone(), &mut us_tile);
        }
        let mut t = MemoryTile::with_capacity(slots.len(), n);
        // One control, proposal and frozen problem, refilled for every receiver.
        let (mut vhat, mut w) = (Vec::with_capacity(emitters), Vec::with_capacity(emitters));
        let mut scratch: Option<Frozen> = None;
        let mut batch = Batch::default();
        for slot in slots.clone() {
            let i = receivers[slot];
            let b: &[Rgb] = input.unoccluded.row(i);
            memory_controls(spec, input, state, slot, &mut vhat, &mut w);
            let frozen = match scratch.take() {
                Some(old) => old.refreeze(b, &vhat, &w),
                None => Frozen::new(b, &vhat, &w),
            }
            .expect("every method keeps full support");
            let k = slot - slots.start;
            let us = if spec.draws_rays() { &us_tile[k * n..(k + 1) * n] } else { &[][..] };
            let mut oracle = Oracle { scene: engine, receiver: i, position: None, queries: 0 };
            frozen.sample_into(us, &mut oracle, &mut batch);
            t.estimates.push(frozen.correct(&batch));
            t.queries += oracle.queries;
            t.observations.extend(batch.observations().iter().map(|o| (key(i, o.term), o.visible)));
            scratch = Some(frozen);
        }
        t
    }
}

/// A memory method's control and proposal weights of frame slot `slot` (into `vhat` and `w`,
/// cleared first): a pure function of the frame's input and the state frozen for the frame, so
/// the audit, which runs before the frame's observations are committed, freezes each slot's
/// problem again, bit for bit, instead of the batch keeping 16 bytes a term for it.
#[inline(always)]
fn memory_controls(
    spec: MethodSpec,
    input: &FrameInput<'_>,
    state: &MethodState,
    slot: usize,
    vhat: &mut Vec<f64>,
    w: &mut Vec<f64>,
) {
    let i = input.receivers[slot];
    let s =
        OnlineState { memory: &state.memory, screen: &state.screen, prior: &input.prior[slot], p_const: input.p_const };
    control_into(spec, i, &s, vhat);
    proposal_into(spec, i, input.unoccluded.row(i), &s, w);
}

/// E8/E9 methods and E10's v2 guard: every term stays in the sampling problem.
fn memory_frame(
    input: &FrameInput<'_>,
    m: Method,
    state: &mut MethodState,
    audit_on: bool,
    kernel: Kernel,
    ranges: Vec<Range<usize>>,
) -> Rendered {
    let (scene, n) = (input.scene, input.sampling.rays_per_receiver);
    let (receivers, spec) = (input.receivers, m.spec());
    let t0 = Instant::now();
    let engine = Visibility::of(scene);
    let uniforms = FrameUniforms::of(input);
    let state_now: &MethodState = state;
    let emitters = scene.emitters.len();
    let frame = FrameShared { input, state: state_now, emitters, n, uniforms: &uniforms };
    let batch = MemoryBatch { frame, spec, engine: &engine };
    let contexts = vec![(); ranges.len()];
    let mut tiles = over_tiles(ranges, &batch, contexts, kernel);
    let queries = tiles.iter().map(|t| t.queries).sum();
    let observed: Vec<Vec<(TermKey, bool)>> = tiles.iter_mut().map(|t| std::mem::take(&mut t.observations)).collect();
    let batch_seconds = t0.elapsed().as_secs_f64();

    // Offline audit, before the commit (it freezes every slot's problem again from the state the
    // batch read; not timed): exact contributions of the current scene. Receivers in parallel,
    // summed in receiver order (the same bytes for any thread count).
    let mut t = Tally { queries, ..Tally::default() };
    if audit_on {
        let slots = tile_slots(&tiles, |t| t.estimates.len());
        let truth = input.truth.engine(input);
        let audited: Vec<(f64, Rgb)> = receivers
            .par_iter()
            .zip(&slots)
            .enumerate()
            .map(|(slot, (&i, _))| {
                let truth = &truth[slot * emitters..(slot + 1) * emitters];
                let (mut vhat, mut w) = (Vec::with_capacity(emitters), Vec::with_capacity(emitters));
                memory_controls(spec, input, state_now, slot, &mut vhat, &mut w);
                let frozen = Frozen::new(input.unoccluded.row(i), &vhat, &w).expect("it froze online");
                let exact: Vec<Rgb> =
                    (0..emitters).map(|j| frozen.contributions()[j].map(|x| x * truth[j] as u8 as f64)).collect();
                let r = if spec.draws_rays() {
                    audit::iid_risk(&frozen, &exact, n)
                } else {
                    audit::plug_in_risk(&frozen, &exact)
                };
                (r, audit::exact_sum(&exact))
            })
            .collect();
        for ((r, reference), &(tile, k)) in audited.into_iter().zip(&slots) {
            let y = tile.estimates[k];
            t.expected += r;
            t.observed += audit::squared_error(y, reference);
            t.shown.push((y, reference));
        }
    } else {
        std::hint::black_box(&tiles);
    }

    let t1 = Instant::now();
    // Commit after every estimate of the frame exists. The guard checks trusted facts first.
    // The observations stay in their tiles, in slot order (joining them would be a serial copy
    // of every one); a large frame's check and world-memory commit run over tiles in parallel:
    // the same answer and the same memory as in order.
    let contradicts = |tile: &Vec<(TermKey, bool)>| tile.iter().any(|&(k, v)| state.memory.contradicts(k, v));
    let contradicted = || {
        if observed.len() > 1 { observed.par_iter().any(contradicts) } else { observed.iter().any(contradicts) }
    };
    if spec.guarded() && contradicted() {
        state.memory.revoke();
    }
    // Only a screen-space method reads the history; keeping it for the others would cost a
    // hash insert per observation in the frame's serial part and read nothing.
    if spec.uses_screen_history() {
        for &(k, v) in observed.iter().flatten() {
            state.screen.record(k, v);
        }
        state.screen.end_frame();
    }
    if spec.uses_world_memory() {
        state.memory.commit_all(observed);
    }
    // The batch and the commit; the audit between them is not online work.
    let online_seconds = batch_seconds + t1.elapsed().as_secs_f64();
    let (record, shown) = t.record(input, m, state, receivers.len());
    Rendered { record, online_seconds, shown }
}

/// One tile of a memory method's frame: its estimates, queries and observations (the audit
/// freezes each slot's problem again: [`memory_controls`]).
struct MemoryTile {
    estimates: Vec<Rgb>,
    queries: u64,
    observations: Vec<(TermKey, bool)>,
}

impl MemoryTile {
    fn with_capacity(slots: usize, budget: usize) -> Self {
        MemoryTile {
            estimates: Vec::with_capacity(slots),
            queries: 0,
            observations: Vec::with_capacity(slots * budget),
        }
    }
}

/// Every receiver slot's sampling problem of one tile of a certified frame, as far as the audit
/// cannot freeze it again: the certified terms of every slot (`known`, a byte a term: the
/// receiver's own commits change what its block certifies), and the control and proposal
/// weights only where they read the fact store as it was before those commits (the
/// counterfactual control, `keep`). Every other method's control and weights are a pure function
/// of the frame's input and `known` ([`Freeze`]), so the tile holds one slot's, reused, and the
/// audit freezes them again: 16 of 17 bytes a term neither written nor read back (38 MB a frame
/// at 65,536 receivers, 604 MB at 1,048,576).
struct Problems {
    emitters: usize,
    known: Vec<Option<bool>>,
    /// Every slot's control and weights are kept (else only the slot being drawn's).
    keep: bool,
    vhat: Vec<f64>,
    weights: Vec<f64>,
}

impl Problems {
    /// Where the next slot's control and weights go (after every kept slot's, or at the start
    /// of the one slot's buffers).
    fn next_controls(&mut self) -> usize {
        if !self.keep {
            self.vhat.clear();
            self.weights.clear();
        }
        self.vhat.len()
    }
    /// The slot being drawn's problem (the last slot whose terms were certified), its control
    /// and weights at `at` ([`Problems::next_controls`]).
    fn current<'t>(&'t self, at: usize, b: &'t [Rgb]) -> Certified<'t> {
        let known = &self.known[self.known.len() - self.emitters..];
        let r = at..at + self.emitters;
        Certified {
            b: Cow::Borrowed(b),
            known: Cow::Borrowed(known),
            vhat: Cow::Borrowed(&self.vhat[r.clone()]),
            weights: Cow::Borrowed(&self.weights[r]),
        }
    }
    /// Slot `k`'s problem (tile slot `k`, frame slot `slot`), over the receiver's unoccluded
    /// contributions `b`: kept, or frozen again as the batch froze it.
    fn problem<'t>(&'t self, k: usize, slot: usize, b: &'t [Rgb], freeze: &Freeze<'_>) -> Certified<'t> {
        let r = k * self.emitters..(k + 1) * self.emitters;
        let known = &self.known[r.clone()];
        let (vhat, weights) = if self.keep {
            (Cow::Borrowed(&self.vhat[r.clone()]), Cow::Borrowed(&self.weights[r]))
        } else {
            let (mut vhat, mut weights) = (Vec::with_capacity(self.emitters), Vec::with_capacity(self.emitters));
            freeze.controls(slot, b, known, &mut vhat, &mut weights);
            (Cow::Owned(vhat), Cow::Owned(weights))
        };
        Certified { b: Cow::Borrowed(b), known: Cow::Borrowed(known), vhat, weights }
    }
}

/// Whether certified tiles keep every slot's control and weights whatever the method: only the
/// test that the audit's refrozen problems are the batch's sets it.
#[cfg(test)]
static KEEP_EVERY_PROBLEM: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[inline(always)]
fn keep_every_problem() -> bool {
    #[cfg(test)]
    return KEEP_EVERY_PROBLEM.load(std::sync::atomic::Ordering::Relaxed);
    #[cfg(not(test))]
    false
}

/// How a certified method freezes a slot's control and proposal weights from the frame's input
/// and the slot's certified terms (the counterfactual head's corrections come after, from the
/// fact store): the batch and the audit both call it, so the audit's problem is the batch's,
/// bit for bit.
#[derive(Clone, Copy)]
struct Freeze<'f> {
    prior: &'f ViewPrior,
    /// The constant prior's value and proposal shape, where the method's control is constant.
    constant: Option<(f64, &'f [f64])>,
}

impl Freeze<'_> {
    /// Append slot `slot`'s control to `vhat` and its proposal weights to `weights` (certified
    /// terms leave the sampling problem: their weight is never read, and is 0).
    #[inline(always)]
    fn controls(&self, slot: usize, b: &[Rgb], known: &[Option<bool>], vhat: &mut Vec<f64>, weights: &mut Vec<f64>) {
        let shape: &[f64] = match self.constant {
            Some((p, shape)) => {
                vhat.resize(vhat.len() + known.len(), p);
                shape
            }
            None => {
                vhat.extend(self.prior[slot].iter().map(|&p| p as f64));
                self.prior.shape(slot)
            }
        };
        weights.extend(known.iter().zip(b).zip(shape).map(|((&k, &b), &shape)| {
            let w = luminance(b) * shape;
            if k.is_none() { w } else { 0.0 }
        }));
    }
}

/// Frames of more receivers than this have each certified tile ask for a receiver's fact
/// block [`PREFETCH_AHEAD`] receivers before it checks it ([`FactBlock::prefetch`]). A large
/// frame's blocks do not fit in the caches, and each is its own allocation, so the hardware's
/// stride prefetcher does not find them: at 65,536 receivers the warm frames' batch was
/// ~14% faster on one thread and ~22% on two. At 320 receivers, where the blocks are
/// cached, prefetching the next receiver's block made the batch ~5% slower
/// (docs/trials/2026-12-24-guard-passes/). Values are unchanged either way: a prefetch is a hint.
const PREFETCH_FROM: usize = 16_384;
/// How many receivers ahead a large frame's tile prefetches (see [`PREFETCH_FROM`]).
const PREFETCH_AHEAD: usize = 2;

/// One tile of a certified frame: its problems and outcomes, and its new facts until the commit.
struct CertifiedTile {
    problems: Problems,
    estimates: Vec<Rgb>,
    /// Terms traced, every slot's in order; slot `k`'s end at `traced_end[k]`.
    traced: Vec<(usize, bool)>,
    traced_end: Vec<usize>,
    /// New facts not yet stored (those of a tile that does not own its receivers' blocks).
    pending: PendingFacts,
    /// Physical queries made.
    queries: usize,
    /// Terms the tile's own commits added to the store.
    added: usize,
}

impl CertifiedTile {
    fn with_capacity(slots: usize, emitters: usize, budget: usize, keep: bool, pending: PendingFacts) -> Self {
        let terms = slots * emitters;
        let controls = if keep { terms } else { emitters };
        CertifiedTile {
            problems: Problems {
                emitters,
                known: Vec::with_capacity(terms),
                keep,
                vhat: Vec::with_capacity(controls),
                weights: Vec::with_capacity(controls),
            },
            estimates: Vec::with_capacity(slots),
            traced: Vec::with_capacity(slots * budget),
            traced_end: Vec::with_capacity(slots),
            pending,
            queries: 0,
            added: 0,
        }
    }
    /// The terms slot `k` traced, in order.
    fn traced(&self, k: usize) -> &[(usize, bool)] {
        let start = if k == 0 { 0 } else { self.traced_end[k - 1] };
        &self.traced[start..self.traced_end[k]]
    }
}

/// What a certified frame's tiles share: the frame's input, ledger, emitters, budget and
/// common random numbers, and the method's support rule, control and draws. (Not
/// [`FrameShared`]: the fact store is not shared; each tile gets its part of it.)
struct CertifiedBatch<'a, 'f> {
    input: &'f FrameInput<'a>,
    ledger: &'f Ledger,
    emitters: usize,
    n: usize,
    uniforms: &'f FrameUniforms,
    support: Support,
    freeze: Freeze<'f>,
    cf_view: Option<&'f PriorView<'f>>,
    unoccluded: &'a Unoccluded,
    draws: Draws,
}

impl<'f> TileBatch for CertifiedBatch<'_, 'f> {
    type Tile = CertifiedTile;
    type Context = TileFacts<'f>;
    #[inline(always)]
    fn tile(&self, slots: Range<usize>, mut facts: TileFacts<'f>) -> CertifiedTile {
        let CertifiedBatch { input, ledger, emitters, n, uniforms, support, freeze, cf_view, unoccluded, draws } =
            *self;
        let (scene, receivers) = (input.scene, input.receivers);
        // A tile that owns its receivers' blocks stores each receiver's facts when it is done:
        // its buffer holds one receiver's.
        let pending = if matches!(facts, TileFacts::Own(_)) { n } else { slots.len() * n };
        let keep = cf_view.is_some() || keep_every_problem();
        let mut t = CertifiedTile::with_capacity(slots.len(), emitters, n, keep, facts.pending(pending));
        let mut open = Vec::with_capacity(emitters);
        let mut us_tile = Vec::new();
        uniforms.fill(slots.clone(), &mut us_tile);
        let ahead = receivers.len() > PREFETCH_FROM; // (a hint: no value depends on it)
        for slot in slots.clone() {
            let i = receivers[slot];
            if ahead
                && slot + PREFETCH_AHEAD < slots.end
                && let Some(block) = facts.receiver(receivers[slot + PREFETCH_AHEAD])
            {
                block.prefetch();
            }
            let b: &[Rgb] = unoccluded.row(i);
            let base = t.problems.known.len();
            match (facts.receiver(i), support) {
                (None, _) => t.problems.known.resize(base + emitters, None),
                (Some(block), Support::Certificates(rule)) => {
                    block.certify_into(ledger, rule, emitters, &mut t.problems.known)
                }
                (Some(block), Support::Reset | Support::Unsafe) => {
                    t.problems.known.extend((0..emitters).map(|j| block.newest_visible(j)))
                }
            }
            let at = t.problems.next_controls();
            let problems = &mut t.problems;
            freeze.controls(slot, b, &problems.known[base..], &mut problems.vhat, &mut problems.weights);
            debug_assert_eq!(t.problems.weights.len(), at + emitters, "one weight per emitter");
            // The draws' support reads the contributes table, not `b` again.
            unresolved_terms(&t.problems.known[base..], unoccluded.lit_row(i).iter().copied(), &mut open);
            if let Some(view) = &cf_view {
                let (vhat, weights) = (&mut t.problems.vhat[at..], &mut t.problems.weights[at..]);
                counterfactual_controls(
                    input,
                    ledger,
                    facts.receiver(i),
                    view,
                    i,
                    &t.problems.known[base..],
                    b,
                    vhat,
                    weights,
                );
            }
            let c = t.problems.current(at, b);
            let before = t.pending.len();
            let mut oracle = FactOracle { ledger, scene, receiver: i, position: None, pending: &mut t.pending };
            let k = slot - slots.start;
            let us = &us_tile[k * n..(k + 1) * n];
            let (estimate, _) = c.draw_over(draws, us, &mut oracle, &mut open, &mut t.traced);
            t.estimates.push(estimate);
            t.traced_end.push(t.traced.len());
            t.queries += t.pending.len() - before;
            facts.commit(&mut t.pending);
        }
        t.added = facts.added();
        t
    }
}

/// E10's certified methods: facts valid under the method's support rule are exact and leave
/// the sampling problem; the rest is sampled (C1 iid or C2 sequential) with the prior control.
fn certified_frame<'a>(
    input: &FrameInput<'a>,
    m: Method,
    support: Support,
    state: &mut MethodState,
    audit_on: bool,
    kernel: Kernel,
    ranges: Vec<Range<usize>>,
) -> Rendered {
    let (scene, n) = (input.scene, input.sampling.rays_per_receiver);
    let (receivers, spec) = (input.receivers, m.spec());
    let t0 = Instant::now();
    // The announced geometry reaches the ledger before any fact is read.
    let moved = state.ledger.advance(&scene.spheres).expect("announced floor36 motion stays finite and small");
    if moved && support == Support::Reset {
        state.facts.clear();
    }
    let uniforms = FrameUniforms::of(input);
    let emitters = scene.emitters.len();
    let const_shape = vec![residual_scale(input.p_const); emitters];
    // The counterfactual head's features see the nearest spheres: one view per frame.
    let cf_view = (spec.counterfactual_control() && !scene.spheres.is_empty()).then(|| PriorView::new(&scene.spheres));
    // The problems borrow `b` from the frame's table (they live until the audit).
    let unoccluded: &'a Unoccluded = input.unoccluded;
    let freeze = Freeze {
        prior: input.prior,
        constant: (spec.control == ControlSource::Constant).then_some((input.p_const, &const_shape[..])),
    };
    let draws = if spec.sequential() { Draws::Sequential } else { Draws::Iid };
    // Each tile reads the ledger and its own part of the fact store, and stores its receivers'
    // new facts as it goes where it owns their blocks.
    let MethodState { facts, ledger, .. } = &mut *state;
    let views = facts.split_for_tiles(receivers, &ranges);
    let batch = CertifiedBatch {
        input,
        ledger,
        emitters,
        n,
        uniforms: &uniforms,
        support,
        freeze,
        cf_view: cf_view.as_ref(),
        unoccluded,
        draws,
    };
    let mut tiles = over_tiles(ranges, &batch, views, kernel);
    let queries = tiles.iter().map(|t| t.queries).sum::<usize>() as u64;
    state.facts.count_committed(tiles.iter().map(|t| t.added).sum());
    // What waits in the tiles' buffers, tiles in slot order: the same store as one commit of
    // every fact in order.
    state.facts.commit_pending(tiles.iter_mut().map(|t| std::mem::take(&mut t.pending)).collect());
    let online_seconds = t0.elapsed().as_secs_f64();

    let mut t = Tally { queries, ..Tally::default() };
    if audit_on {
        let slots = tile_slots(&tiles, |t| t.estimates.len());
        let truth = input.truth.engine(input);
        // The independent oracle checks served terms only: a frame that served none skips it.
        let served = tiles.iter().any(|t| t.problems.known.iter().any(Option::is_some));
        let independent = if served { input.truth.independent(input) } else { Cow::Borrowed(&truth[..]) };
        // Receivers in parallel, summed in receiver order (the same bytes for any thread count).
        let audited: Vec<(f64, RiskKind, [u64; 3], Rgb)> = receivers
            .par_iter()
            .zip(&slots)
            .enumerate()
            .map(|(slot, (&i, &(tile, k)))| {
                let row = slot * emitters..(slot + 1) * emitters;
                let (truth, independent) = (&truth[row.clone()], &independent[row]);
                let c = tile.problems.problem(k, slot, unoccluded.row(i), &freeze);
                let (r, kind) = risk(&c, truth, n, spec.sequential(), tile.traced(k));
                // (certified, false against the engine's oracle, false against the independent one)
                let mut counts = [0u64; 3];
                for (j, k) in c.known.iter().enumerate() {
                    if let Some(v) = *k {
                        counts[0] += 1;
                        counts[1] += (v != truth[j]) as u64;
                        counts[2] += (v != independent[j]) as u64;
                    }
                }
                let exact: Vec<Rgb> = (0..emitters).map(|j| c.b[j].map(|x| x * truth[j] as u8 as f64)).collect();
                (r, kind, counts, audit::exact_sum(&exact))
            })
            .collect();
        for ((r, kind, counts, reference), &(tile, k)) in audited.into_iter().zip(&slots) {
            t.expected += r;
            t.path_risk |= kind == RiskKind::Path;
            t.certified += counts[0];
            t.false_engine += counts[1];
            t.false_accepts += counts[2];
            t.observed += audit::squared_error(tile.estimates[k], reference);
            t.shown.push((tile.estimates[k], reference));
        }
    } else {
        std::hint::black_box(&tiles);
    }
    let (record, shown) = t.record(input, m, state, receivers.len());
    Rendered { record, online_seconds, shown }
}

/// The counterfactual control of a receiver's unresolved terms that have an expired fact: the
/// head sees the term's prior features at the current geometry and its fact (bit, clearance,
/// endpoint displacement 0, global-ledger motion since the record). Evaluated online (it
/// depends on memory), so its cost is part of the batch.
#[allow(clippy::too_many_arguments)]
fn counterfactual_controls(
    input: &FrameInput<'_>,
    ledger: &Ledger,
    block: Option<&FactBlock>,
    view: &PriorView<'_>,
    i: usize,
    known: &[Option<bool>],
    b: &[Rgb],
    vhat: &mut [f64],
    weights: &mut [f64],
) {
    let (Some(cf), Some(block)) = (input.sampling.counterfactual, block) else { return };
    let mut terms = Vec::new();
    let mut feats = Vec::new();
    for j in (0..known.len()).filter(|&j| known[j].is_none()) {
        if let Some((v, clearance, geometry)) = block.newest_evidence(j) {
            let e = datagen::counterfactual::Evidence {
                visible: v,
                clearance,
                displacement: 0.0,
                motion: ledger.global() - ledger.global_at(geometry),
            };
            terms.push(j);
            let l = input.scene.emitters[j].position;
            let p = input.scene.receiver(i);
            let seen = view.spheres_for(p, l).expect("at least one sphere");
            feats.extend(datagen::counterfactual::cf_features_sorted(p, l, &seen, &e));
        }
    }
    if terms.is_empty() {
        return;
    }
    let p = cf.predict(&feats);
    for (&j, &pj) in terms.iter().zip(&p) {
        vhat[j] = pj as f64;
        weights[j] = crate::methods::shaped_weight(b[j], vhat[j]);
    }
}

/// Run a study, parallel over (scene, replicate); records do not depend on the thread count.
pub fn run(cfg: &StudyConfig, prior: &infer::Checkpoint, p_const: f64, tick: impl Fn() + Sync) -> StudyOutput {
    let jobs: Vec<(u32, u32)> = cfg.scenes.iter().flat_map(|&s| (0..cfg.replicates).map(move |r| (s, r))).collect();
    let parts: Vec<_> = jobs
        .par_iter()
        .map(|&(s, r)| {
            let out = run_one(cfg, prior, p_const, s, r);
            tick();
            out
        })
        .collect();
    let mut out = StudyOutput { records: Vec::new(), timings: Vec::new(), prior_seconds: 0.0, previews: Vec::new() };
    for (r, t, p, v) in parts {
        out.records.extend(r);
        out.timings.extend(t);
        out.previews.extend(v);
        out.prior_seconds += p;
    }
    out
}

/// One method's online state just before a chosen frame of a scene, for timing batches
/// (`benches/batch.rs`): each [`BatchBench::batch`] renders that frame's 320 receivers (freeze,
/// draw, correct, commit) from a fresh copy of the state, without the audit.
pub struct BatchBench {
    cfg: StudyConfig,
    method: Method,
    scene: Scene,
    unoccluded: Unoccluded,
    frame: Frame,
    receivers: Vec<usize>,
    prior: std::sync::Arc<ViewPrior>,
    p_const: f64,
    state: MethodState,
}

/// A method's state, ready for one timed batch.
#[derive(Clone)]
pub struct BenchState(MethodState);

impl BatchBench {
    /// The state of `method` on `scene_id` after every frame before `frame` of `schedule`
    /// (`counterfactual`: the head for the counterfactual-control method).
    #[allow(clippy::too_many_arguments)]
    pub fn warmed(
        method: Method,
        schedule: Schedule,
        frame: usize,
        budget: usize,
        prior: &infer::Checkpoint,
        p_const: f64,
        scene_id: u32,
        counterfactual: Option<std::sync::Arc<infer::Checkpoint>>,
    ) -> Self {
        let cfg = StudyConfig {
            name: "bench".into(),
            schedule,
            scenes: vec![scene_id],
            replicates: 1,
            methods: vec![method],
            sampling_seed: "aureole/bench".into(),
            rays_per_receiver: budget,
            preview: None,
            preview_frames: Vec::new(),
            counterfactual,
            scene_files: None,
        };
        let frames = schedule.frames();
        let world = World::new(scene_id, schedule, None);
        let priors = frame_priors(prior, &world, &frames);
        let mut walk = Walk::new(&world, method);
        let (sampling, truth) = (cfg.sampling(), FrameTruth::default());
        for f in &frames[..frame] {
            let context =
                FrameContext { sampling: &sampling, prior: &priors[f.index], p_const, replicate: 0, truth: &truth };
            walk.render(f, context, method, false);
        }
        let target = frames[frame];
        let receivers = walk.enter(&target);
        let Walk { scene, state, unoccluded, .. } = walk;
        BatchBench {
            cfg,
            method,
            scene,
            unoccluded,
            frame: target,
            receivers,
            prior: priors[frame].clone(),
            p_const,
            state,
        }
    }

    /// A fresh copy of the warmed state (clone outside the timed region).
    pub fn state(&self) -> BenchState {
        BenchState(self.state.clone())
    }

    /// One online batch from `state`; returns the number of queries made.
    pub fn batch(&self, state: &mut BenchState) -> u64 {
        let (sampling, truth) = (self.cfg.sampling(), FrameTruth::default());
        render_frame(&self.input(&sampling, &truth), self.method, &mut state.0, false).record.queries
    }

    /// The chosen frame's input (`sampling`: the bench's own, `cfg.sampling()`).
    fn input<'s>(&'s self, sampling: &'s Sampling<'s>, truth: &'s FrameTruth) -> FrameInput<'s> {
        FrameInput {
            sampling,
            scene: &self.scene,
            receivers: &self.receivers,
            unoccluded: &self.unoccluded,
            frame: &self.frame,
            prior: &self.prior,
            p_const: self.p_const,
            replicate: 0,
            truth,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every E8 and E10 method warmed to the frame its tests render (E8 frame 28 of scene 100,
    /// E10 frame 44 of scene 400, budget 2).
    fn warmed_cases() -> Vec<(Method, BatchBench)> {
        let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
        let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors")).unwrap();
        let cf = std::sync::Arc::new(
            infer::Checkpoint::load(&root.join("checkpoints/heads/counterfactual.safetensors")).unwrap(),
        );
        let p_const: f64 = prior.metadata()["train_mean_visibility"].parse().unwrap();
        let mut cases: Vec<(Method, Schedule, usize, u32)> =
            Method::E8.iter().map(|&m| (m, Schedule::UnannouncedChange, 28, 100)).collect();
        cases.extend(Method::E10.iter().map(|&m| (m, Schedule::AnnouncedMotion, 44, 400)));
        cases
            .into_iter()
            .map(|(m, schedule, frame, scene)| {
                (m, BatchBench::warmed(m, schedule, frame, 2, &prior, p_const, scene, Some(cf.clone())))
            })
            .collect()
    }

    /// A warmed frame rendered with its tiles compiled for `kernel` and cut into `tiles`: its
    /// record, the bits of its estimates and exact references, and the record of the next frame
    /// rendered from the state it left (portable, the default tiles).
    fn frame_bits(m: Method, b: &BatchBench, kernel: Kernel, tiles: Vec<Range<usize>>) -> (String, Vec<u64>, String) {
        let (sampling, truth) = (b.cfg.sampling(), FrameTruth::default());
        let input = b.input(&sampling, &truth);
        let mut state = b.state.clone();
        let out = render_frame_on(&input, m, &mut state, true, kernel, tiles);
        let bits: Vec<u64> = out.shown.iter().flat_map(|(e, r)| e.iter().chain(r).map(|x| x.to_bits())).collect();
        let next = render_frame_on(&input, m, &mut state, true, Kernel::Portable, tile_ranges(b.receivers.len()));
        (format!("{:?}", out.record), bits, format!("{:?}", next.record))
    }

    /// A frame renders to the same bits whichever kernel its tiles are compiled for: every E8
    /// and E10 method's frame (record, estimates, exact references, and the state it leaves),
    /// portable against AVX2 where this CPU has it. (Where it does not, only one kernel runs
    /// and the test checks nothing beyond that frame rendering.)
    #[test]
    fn a_frame_is_the_same_bits_on_every_kernel() {
        let kernels = Kernel::available();
        for (m, b) in warmed_cases() {
            let tiles = || tile_ranges(b.receivers.len());
            let portable = frame_bits(m, &b, Kernel::Portable, tiles());
            assert!(portable.0.contains("queries"), "{m:?}: a record");
            for &k in &kernels[1..] {
                assert_eq!(frame_bits(m, &b, k, tiles()), portable, "{m:?} on {k:?}");
            }
        }
    }

    /// A frame renders to the same bits however its receivers are cut into tiles (one tile,
    /// tiles of 64, of 100 with a short last one, of 7): every E8 and E10 method's record,
    /// estimates and exact references, and the state it leaves (its facts or observations),
    /// so [`tile_len`] may cut a frame for speed alone.
    #[test]
    fn a_frame_is_the_same_bits_for_any_tiling() {
        for (m, b) in warmed_cases() {
            let slots = b.receivers.len();
            assert_eq!(tile_ranges(slots).len(), 1, "a study viewport is one tile");
            let one = frame_bits(m, &b, Kernel::detect(), tile_ranges(slots));
            for len in [64, 100, 7] {
                let cut = tile_ranges_of(slots, len);
                assert!(cut.len() > 1);
                assert_eq!(frame_bits(m, &b, Kernel::detect(), cut), one, "{m:?} in tiles of {len}");
            }
        }
    }

    /// The audit's problems, frozen again after the batch, are the ones the batch drew from: every
    /// certified E10 method's frame (record, estimates, exact references, and the state it
    /// leaves) is the same bits with every slot's control and weights kept. (Other tests of this
    /// binary may run while the switch is on; it changes what a tile keeps, not what it computes.)
    #[test]
    fn the_audits_refrozen_problems_are_the_batchs() {
        use std::sync::atomic::Ordering::Relaxed;
        let mut checked = 0;
        for (m, b) in warmed_cases().into_iter().filter(|(m, _)| m.spec().support().is_some()) {
            let tiles = || tile_ranges_of(b.receivers.len(), 100);
            let refrozen = frame_bits(m, &b, Kernel::detect(), tiles());
            KEEP_EVERY_PROBLEM.store(true, Relaxed);
            let kept = frame_bits(m, &b, Kernel::detect(), tiles());
            KEEP_EVERY_PROBLEM.store(false, Relaxed);
            assert_eq!(refrozen, kept, "{m:?}");
            checked += 1;
        }
        assert!(checked >= 8, "every certified E10 method: {checked}");
    }

    /// A tile's uniforms are its slots' part of one serial run of the frame's stream, for any
    /// cut of the slots (ChaCha block boundaries inside and across tiles, one-slot tiles, an
    /// empty one) and budget.
    #[test]
    fn a_tiles_uniforms_are_its_part_of_the_frames() {
        for per_slot in [1, 2, 3, 8] {
            let key = format!("tests/uniforms/{per_slot}");
            let uniforms = FrameUniforms::keyed(&key, per_slot);
            let mut serial = SceneRng::new(&key, Stream::Labels);
            let slots = 700;
            let frame: Vec<u64> = (0..slots * per_slot).map(|_| serial.uniform().to_bits()).collect();
            let mut out = vec![0.5; 3]; // what a reused buffer held before
            for cut in [0..0, 0..1, 0..slots, 5..6, 3..67, 64..128, 411..700, 699..700] {
                uniforms.fill(cut.clone(), &mut out);
                let bits: Vec<u64> = out.iter().map(|u| u.to_bits()).collect();
                assert_eq!(bits, frame[cut.start * per_slot..cut.end * per_slot], "{cut:?}, {per_slot} a slot");
            }
        }
    }

    /// Tiles cover a frame's slots in order, one for a small frame, at least two for a frame
    /// past [`ONE_TILE`], and never more than [`BATCH_TILE`] receivers.
    #[test]
    fn tiles_cover_a_frame_in_order() {
        for slots in [0, 1, 320, ONE_TILE, ONE_TILE + 1, 2048, 4096, 9216, 65_536, 1 << 20, 1_000_003] {
            let t = tile_ranges(slots);
            assert_eq!(t.first().unwrap().start, 0);
            assert_eq!(t.last().unwrap().end, slots);
            assert!(t.windows(2).all(|w| w[0].end == w[1].start));
            assert!(t.iter().all(|r| r.len() <= BATCH_TILE));
            assert_eq!(t.len() == 1, slots <= ONE_TILE, "{slots}");
            if slots > ONE_TILE {
                assert!(t.iter().all(|r| !r.is_empty()) && t.len() <= slots.div_ceil(MIN_TILE), "{slots}");
            }
        }
    }

    /// A frame's shared truth is the oracles' answers for the input it is asked about: the
    /// first input's table is kept, and an input with other spheres, lights or receivers gets
    /// its own answers, never the kept ones (nor does it replace them).
    #[test]
    fn a_frames_truth_is_always_the_asked_inputs() {
        let a = Scene::generate(100);
        let mut moved = a.clone();
        moved.spheres[0].center.x += 0.7;
        moved.spheres[1].radius *= 1.5;
        let mut relit = a.clone();
        relit.emitters.swap(0, 5);
        let all: Vec<usize> = (0..a.receivers.len()).collect();
        let some: Vec<usize> = (0..a.receivers.len()).rev().step_by(3).collect();
        let unoccluded = Unoccluded::of(&a);
        let sampling = Sampling { seed: "tests/truth", rays_per_receiver: 2, counterfactual: None };
        let frame = Frame { index: 0, phase: Phase::Cold, column: 0, first_of_phase: true, step: 0, after_gap: false };
        let prior = ViewPrior { emitters: a.emitters.len(), p: Vec::new(), shape: Vec::new() };
        let truth = FrameTruth::default();
        let input = |scene, receivers| FrameInput {
            sampling: &sampling,
            scene,
            receivers,
            unoccluded: &unoccluded,
            frame: &frame,
            prior: &prior,
            p_const: 0.5,
            replicate: 0,
            truth: &truth,
        };
        let brute = |scene: &Scene, receivers: &[usize], independent: bool| -> Vec<bool> {
            receivers
                .iter()
                .flat_map(|&i| {
                    (0..scene.emitters.len()).map(move |j| {
                        let (p, l) = (scene.receiver(i), scene.emitters[j].position);
                        if independent {
                            datagen::quadratic::visible(p, l, &scene.spheres)
                        } else {
                            scene.visible(i, j)
                        }
                    })
                })
                .collect()
        };
        for (scene, receivers) in [(&a, &all[..]), (&moved, &all), (&relit, &all), (&a, &some), (&a, &all)] {
            let i = input(scene, receivers);
            assert_eq!(truth.engine(&i).as_ref(), brute(scene, receivers, false));
            assert_eq!(truth.independent(&i).as_ref(), brute(scene, receivers, true));
        }
        assert!(brute(&a, &all, false) != brute(&moved, &all, false), "the moved spheres change some answers");
        assert!(brute(&a, &all, false) != brute(&relit, &all, false), "the swapped lights change some answers");
        assert!(matches!(truth.engine(&input(&a, &all)), Cow::Borrowed(_)), "the first input's table is kept");
    }
}
