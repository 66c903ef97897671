//! The E8/E9 physical studies: scenes, replicates and methods over the camera schedule, with
//! common random numbers, online estimates, and offline audits.

use std::time::Instant;

use datagen::Scene;
use datagen::rng::{SceneRng, Stream};
use datagen::scene::EMITTERS;
use rayon::prelude::*;

use crate::Rgb;
use crate::audit;
use crate::estimator::{Frozen, PhysicalQueries};
use crate::memory::{ScreenHistory, WorldMemory, key};
use crate::methods::{Method, OnlineState, control, proposal};
use crate::schedule::{Frame, Phase, e8_schedule, hidden_change, relight, viewport};

/// Physical queries against the scene's *current* geometry, counted.
struct Oracle<'a> {
    scene: &'a Scene,
    receiver: usize,
    queries: u64,
}

impl PhysicalQueries for Oracle<'_> {
    fn query(&mut self, j: usize) -> bool {
        self.queries += 1;
        self.scene.visible(self.receiver, j)
    }
}

/// One (scene, replicate, frame, method) record: means over the viewport's receivers and the
/// three channels.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FrameRecord {
    pub scene: u32,
    pub replicate: u32,
    pub frame: usize,
    pub phase: Phase,
    pub method: Method,
    /// Conditional expected linear-RGB MSE given the frozen control and proposal (R2; plug-in:
    /// squared bias).
    pub expected_mse: f64,
    /// Squared error of the actual estimate against the exact reference.
    pub observed_se: f64,
    pub queries: u64,
    pub memory_records: usize,
    pub trust_epoch: u32,
}

/// Settings of one study run.
#[derive(Clone, Debug)]
pub struct StudyConfig {
    pub name: String,
    pub scenes: Vec<u32>,
    pub replicates: u32,
    pub methods: Vec<Method>,
    /// Keys the common random numbers (E9 uses new sampling seeds).
    pub sampling_seed: String,
    pub rays_per_receiver: usize,
    /// (scene, replicate) whose per-receiver estimates are kept at [`PREVIEW_FRAMES`].
    pub preview: Option<(u32, u32)>,
}

/// Frames kept for previews: the last revisit frame, the first and the last hidden-change frame.
pub const PREVIEW_FRAMES: [usize; 3] = [27, 36, 43];

/// One method's actual estimates over the viewport at one frame, with the exact reference
/// (Figure 8). Row-major 16 x 20.
#[derive(Clone, Debug)]
pub struct Preview {
    pub method: Method,
    pub frame: usize,
    pub estimates: Vec<Rgb>,
    pub reference: Vec<Rgb>,
}

/// Results of a study: records in (scene, replicate, method, frame) order, and timings.
pub struct StudyOutput {
    pub records: Vec<FrameRecord>,
    /// Seconds spent evaluating the prior at scene preparation (reported separately).
    pub prior_seconds: f64,
    /// Seconds in online batches (freeze, draw, correct, commit), per method, summed.
    pub batch_seconds: Vec<(Method, f64, usize)>,
    pub previews: Vec<Preview>,
}

/// Prior visibility of a receiver's 36 terms at the scene's initial geometry.
fn prior_row(
    prior: &infer::Checkpoint,
    scene: &Scene,
    canonical: &[datagen::oracle::Sphere],
    receiver: usize,
) -> [f32; EMITTERS] {
    let feats: Vec<f64> = (0..EMITTERS).flat_map(|j| scene.features(receiver, j, canonical)).collect();
    let mut out = [0.0f32; EMITTERS];
    prior.predict_into(&feats, &mut out);
    out
}

/// Scene preparation: the prior evaluated once, on `scene`'s geometry, for every receiver the
/// camera schedule touches (a hidden change is hidden from it too).
fn prepare_priors(
    prior: &infer::Checkpoint,
    scene: &Scene,
    schedule: &[Frame],
) -> std::collections::HashMap<usize, [f32; EMITTERS]> {
    let canonical = scene.canonical_spheres();
    let touched: std::collections::BTreeSet<usize> = schedule.iter().flat_map(|f| viewport(f.column)).collect();
    touched.iter().map(|&i| (i, prior_row(prior, scene, &canonical, i))).collect()
}

fn run_one(
    cfg: &StudyConfig,
    prior: &infer::Checkpoint,
    p_const: f64,
    scene_id: u32,
    replicate: u32,
) -> (Vec<FrameRecord>, f64, Vec<f64>, Vec<Preview>) {
    let schedule = e8_schedule();
    let initial = Scene::generate(scene_id);
    let t0 = Instant::now();
    let priors = prepare_priors(prior, &initial, &schedule);
    let prior_seconds = t0.elapsed().as_secs_f64();

    let mut records = Vec::new();
    let mut previews = Vec::new();
    let keep = cfg.preview == Some((scene_id, replicate));
    let mut batch_seconds = vec![0.0; cfg.methods.len()];
    for (mi, &m) in cfg.methods.iter().enumerate() {
        let mut scene = initial.clone();
        let mut memory = WorldMemory::default();
        let mut screen = ScreenHistory::default();
        for f in &schedule {
            apply_changes(&mut scene, f);
            if f.after_gap {
                screen.clear();
            }
            let t = Instant::now();
            let (rec, audit_s, shown) =
                render_frame(cfg, m, &scene, f, &priors, p_const, &mut memory, &mut screen, replicate, true);
            batch_seconds[mi] += t.elapsed().as_secs_f64() - audit_s;
            records.push(rec);
            if keep && PREVIEW_FRAMES.contains(&f.index) {
                let (estimates, reference) = shown.into_iter().unzip();
                previews.push(Preview { method: m, frame: f.index, estimates, reference });
            }
        }
    }
    (records, prior_seconds, batch_seconds, previews)
}

fn apply_changes(scene: &mut Scene, f: &Frame) {
    if f.first_of_phase && f.phase == Phase::Relight {
        relight(scene);
    }
    if f.first_of_phase && f.phase == Phase::HiddenChange {
        hidden_change(scene);
    }
}

/// One frame of one method; returns the record, the seconds spent on the offline audit
/// (excluded from batch time), and with the audit each receiver's (estimate, exact reference).
#[allow(clippy::too_many_arguments)]
fn render_frame(
    cfg: &StudyConfig,
    m: Method,
    scene: &Scene,
    f: &Frame,
    priors: &std::collections::HashMap<usize, [f32; EMITTERS]>,
    p_const: f64,
    memory: &mut WorldMemory,
    screen: &mut ScreenHistory,
    replicate: u32,
    audit_on: bool,
) -> (FrameRecord, f64, Vec<(Rgb, Rgb)>) {
    let receivers = viewport(f.column);
    // Common random numbers: the same uniforms for every method, per receiver slot and draw.
    let mut crn = SceneRng::new(
        &format!("{}/scene/{}/replicate/{replicate}/frame/{}", cfg.sampling_seed, scene.id, f.index),
        Stream::Labels,
    );
    let uniforms: Vec<f64> = (0..receivers.len() * cfg.rays_per_receiver).map(|_| crn.uniform()).collect();
    let mut observations = Vec::new();
    let mut shown = Vec::new();
    let (mut exp_sum, mut obs_sum, mut queries, mut audit_s) = (0.0, 0.0, 0u64, 0.0);
    for (slot, &i) in receivers.iter().enumerate() {
        let b: Vec<Rgb> = (0..EMITTERS).map(|j| scene.unoccluded(i, j)).collect();
        let state = OnlineState { memory, screen, prior: &priors[&i], p_const };
        let vhat = control(m, i, &state);
        let w = proposal(m, i, &b, &state);
        let frozen = Frozen::new(b, &vhat, &w).expect("every method keeps full support");
        let us = if m.draws_rays() {
            &uniforms[slot * cfg.rays_per_receiver..(slot + 1) * cfg.rays_per_receiver]
        } else {
            &[][..]
        };
        let mut oracle = Oracle { scene, receiver: i, queries: 0 };
        let batch = frozen.sample(us, &mut oracle);
        let y = frozen.correct(&batch);
        queries += oracle.queries;
        observations.extend(batch.observations().iter().map(|o| (key(i, o.term), o.visible)));
        if !audit_on {
            std::hint::black_box(y);
            continue;
        }
        // Offline audit, after the estimate exists: exact contributions of the current scene.
        let ta = Instant::now();
        let exact: Vec<Rgb> =
            (0..EMITTERS).map(|j| frozen.contributions()[j].map(|x| x * scene.visible(i, j) as u8 as f64)).collect();
        exp_sum += if m.draws_rays() {
            audit::iid_risk(&frozen, &exact, cfg.rays_per_receiver)
        } else {
            audit::plug_in_risk(&frozen, &exact)
        };
        let reference = audit::exact_sum(&exact);
        obs_sum += audit::squared_error(y, reference);
        shown.push((y, reference));
        audit_s += ta.elapsed().as_secs_f64();
    }
    // Commit after every estimate of the frame exists. The guard checks trusted facts first.
    if m.guarded() && observations.iter().any(|&(k, v)| memory.contradicts(k, v)) {
        memory.revoke();
    }
    for &(k, v) in &observations {
        if m.uses_world_memory() {
            memory.commit(k, v);
        }
        screen.record(k, v);
    }
    screen.end_frame();
    let n = receivers.len() as f64;
    let rec = FrameRecord {
        scene: scene.id,
        replicate,
        frame: f.index,
        phase: f.phase,
        method: m,
        expected_mse: exp_sum / n,
        observed_se: obs_sum / n,
        queries,
        memory_records: memory.len(),
        trust_epoch: memory.epoch(),
    };
    (rec, audit_s, shown)
}

/// Run a study, parallel over (scene, replicate); results do not depend on the thread count.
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
    let mut records = Vec::new();
    let mut previews = Vec::new();
    let mut prior_seconds = 0.0;
    let mut batch = vec![0.0; cfg.methods.len()];
    for (r, p, b, v) in parts {
        records.extend(r);
        previews.extend(v);
        prior_seconds += p;
        batch.iter_mut().zip(b).for_each(|(a, x)| *a += x);
    }
    let frames = jobs.len() * e8_schedule().len();
    StudyOutput {
        records,
        prior_seconds,
        batch_seconds: cfg.methods.iter().zip(batch).map(|(&m, s)| (m, s, frames)).collect(),
        previews,
    }
}

/// One method's online state after the cold and warm phases of a scene, for timing batches
/// (`benches/batch.rs`): each [`BatchBench::batch`] renders the first revisit frame's 320
/// receivers (freeze, draw, correct, commit) without the audit.
pub struct BatchBench {
    cfg: StudyConfig,
    method: Method,
    scene: Scene,
    frame: Frame,
    priors: std::collections::HashMap<usize, [f32; EMITTERS]>,
    p_const: f64,
    memory: WorldMemory,
    screen: ScreenHistory,
}

impl BatchBench {
    pub fn warmed(method: Method, prior: &infer::Checkpoint, p_const: f64, scene_id: u32) -> Self {
        let cfg = StudyConfig {
            name: "bench".into(),
            scenes: vec![scene_id],
            replicates: 1,
            methods: vec![method],
            sampling_seed: "aureole/bench".into(),
            rays_per_receiver: 2,
            preview: None,
        };
        let schedule = e8_schedule();
        let mut scene = Scene::generate(scene_id);
        let priors = prepare_priors(prior, &scene, &schedule);
        let (mut memory, mut screen) = (WorldMemory::default(), ScreenHistory::default());
        let revisit = *schedule.iter().find(|f| f.phase == Phase::Revisit).expect("schedule has a revisit");
        for f in schedule.iter().take_while(|f| f.phase != Phase::Revisit) {
            apply_changes(&mut scene, f);
            render_frame(&cfg, method, &scene, f, &priors, p_const, &mut memory, &mut screen, 0, false);
        }
        BatchBench { cfg, method, scene, frame: revisit, priors, p_const, memory, screen }
    }

    /// One online batch; returns the number of queries made.
    pub fn batch(&mut self) -> u64 {
        let (rec, ..) = render_frame(
            &self.cfg,
            self.method,
            &self.scene,
            &self.frame,
            &self.priors,
            self.p_const,
            &mut self.memory,
            &mut self.screen,
            0,
            false,
        );
        rec.queries
    }
}
