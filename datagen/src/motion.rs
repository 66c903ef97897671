//! Motion sequences and the future-teacher head's data (paper §11, PROTOCOL §5.1).
//!
//! Each sphere of a floor36 scene moves with its own smooth velocity (horizontal, speed
//! U(0.01, 0.04) per frame, direction turning by U(-0.1, 0.1) rad per frame) and, with
//! probability 0.05 per frame, jumps by U(0.3, 0.8) in a random horizontal direction, unknown
//! in advance. A row is a term (receiver, emitter) at frame t with horizon tau ∈ {1, 2, 4, 8};
//! its target is the exact visibility at t + tau.
//!
//! **The causal/privileged split is structural.** [`CausalInput`] is built by
//! [`causal_features`] from the geometry at t - 1 and t and the horizon, and nothing else: it
//! has no argument through which the future could enter. What only the teacher may see (the
//! sphere state at t + tau) and the exact future label live in [`Privileged`], a separate
//! value that a student trainer never receives. `tests/heads.rs` checks that two sequences
//! that agree up to t and differ after it give identical causal rows.

use glam::DVec3;

use crate::oracle::Sphere;
use crate::rng::{SceneRng, Stream};
use crate::scene::{
    EMITTERS, FEATURE_NAMES, PRIOR_FEATURES, RECEIVERS, SPHERES, Scene, canonical_order, prior_features, prior_spheres,
    receiver_position,
};
use crate::splits::SceneRange;

/// Frames per sequence (0..=FRAMES).
pub const FRAMES: usize = 24;
/// The horizons a head is trained and evaluated for.
pub const HORIZONS: [usize; 4] = [1, 2, 4, 8];
/// Causal inputs: 16 prior features at t, 12 displacements t-1 -> t, the horizon.
pub const CAUSAL_FEATURES: usize = PRIOR_FEATURES + 4 * SPHERES + 1;
/// Privileged inputs: the sphere state (cx, cy, cz, r) at t + tau, in the canonical order at t.
pub const PRIVILEGED_FEATURES: usize = 4 * SPHERES;
/// Rows per scene (as for the prior's datasets).
pub const ROWS_PER_SCENE: usize = 1536;

/// Names of the causal features, in order.
pub fn causal_names() -> Vec<String> {
    let mut n: Vec<String> = FEATURE_NAMES.iter().map(|s| s.to_string()).collect();
    for s in 0..SPHERES {
        for c in ["dcx", "dcy", "dcz", "dr"] {
            n.push(format!("sphere{s}_{c}"));
        }
    }
    n.push("horizon".into());
    n
}

/// Names of the teacher's features: the causal ones, then the privileged future state.
pub fn teacher_names() -> Vec<String> {
    let mut n = causal_names();
    for s in 0..SPHERES {
        for c in ["cx", "cy", "cz", "r"] {
            n.push(format!("future_sphere{s}_{c}"));
        }
    }
    n
}

/// The sphere geometry of one scene at every frame of its motion sequence.
#[derive(Clone, Debug)]
pub struct MotionSequence {
    pub scene: Scene,
    /// `frames[t]`: spheres at frame t (same identities as `scene.spheres`).
    pub frames: Vec<Vec<Sphere>>,
}

impl MotionSequence {
    /// The sequence of scene `id` (a pure function of the id).
    pub fn generate(id: u32) -> Self {
        let scene = Scene::generate(id);
        let mut rng =
            SceneRng::new(&format!("{}/scene/{id}/ft-motion", crate::scene::GENERATOR_VERSION), Stream::Motion);
        let mut spheres = scene.spheres.clone();
        let mut heading: Vec<f64> = spheres.iter().map(|_| rng.range(0.0, std::f64::consts::TAU)).collect();
        let speed: Vec<f64> = spheres.iter().map(|_| rng.range(0.01, 0.04)).collect();
        let mut frames = vec![spheres.clone()];
        for _ in 0..FRAMES {
            for (k, s) in spheres.iter_mut().enumerate() {
                heading[k] += rng.range(-0.1, 0.1);
                let mut d = DVec3::new(heading[k].cos(), heading[k].sin(), 0.0) * speed[k];
                if rng.uniform() < 0.05 {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    d += DVec3::new(a.cos(), a.sin(), 0.0) * rng.range(0.3, 0.8);
                }
                s.center += d;
            }
            frames.push(spheres.clone());
        }
        MotionSequence { scene, frames }
    }

    /// Exact visibility of term (i, j) at frame t.
    pub fn visible(&self, t: usize, i: usize, j: usize) -> bool {
        crate::oracle::visible(receiver_position(i), self.scene.emitters[j].position, &self.frames[t])
    }
}

/// The student's input for one term: everything known at frame t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CausalInput(pub [f64; CAUSAL_FEATURES]);

/// What only the teacher (and the loss) may see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Privileged {
    /// Sphere state at t + tau in the canonical order of frame t.
    pub future: [f64; PRIVILEGED_FEATURES],
    /// Exact visibility at t + tau.
    pub label: bool,
}

/// Canonical order of the spheres at frame t, as indices into the scene's sphere list.
fn canonical_indices(now: &[Sphere]) -> Vec<usize> {
    let sorted = canonical_order(now);
    sorted.iter().map(|c| now.iter().position(|s| s == c).expect("a permutation")).collect()
}

/// The causal input of term (i, j) at frame t from the geometry at t - 1 and t only.
///
/// # Panics
/// If the geometry does not hold [`SPHERES`] spheres (the heads read the prior's features;
/// motion sequences are floor36 scenes).
pub fn causal_features(
    before: &[Sphere],
    now: &[Sphere],
    emitter: DVec3,
    receiver: usize,
    horizon: usize,
) -> CausalInput {
    let order = canonical_indices(now);
    let sorted = prior_spheres(now).unwrap_or_else(|e| panic!("causal features: {e}"));
    let mut out = [0.0; CAUSAL_FEATURES];
    out[..PRIOR_FEATURES].copy_from_slice(&prior_features(receiver_position(receiver), emitter, &sorted));
    for (slot, &k) in order.iter().enumerate() {
        let d = now[k].center - before[k].center;
        out[PRIOR_FEATURES + 4 * slot..PRIOR_FEATURES + 4 * slot + 4].copy_from_slice(&[
            d.x,
            d.y,
            d.z,
            now[k].radius - before[k].radius,
        ]);
    }
    out[CAUSAL_FEATURES - 1] = horizon as f64;
    CausalInput(out)
}

/// The privileged part of a row: the future state in frame t's canonical order, and the label.
pub fn privileged(seq: &MotionSequence, t: usize, horizon: usize, receiver: usize, emitter: usize) -> Privileged {
    let order = canonical_indices(&seq.frames[t]);
    let future = &seq.frames[t + horizon];
    let mut f = [0.0; PRIVILEGED_FEATURES];
    for (slot, &k) in order.iter().enumerate() {
        let s = future[k];
        f[4 * slot..4 * slot + 4].copy_from_slice(&[s.center.x, s.center.y, s.center.z, s.radius]);
    }
    Privileged { future: f, label: seq.visible(t + horizon, receiver, emitter) }
}

/// Rows of the future-teacher head over a scene range, with the causal and privileged parts in
/// separate vectors (row k of each belongs together).
#[derive(Clone, Debug)]
pub struct HeadRows {
    pub scenes: SceneRange,
    pub causal: Vec<CausalInput>,
    pub privileged: Vec<Privileged>,
    /// Visibility of the same term at frame t (the stale-geometry baseline's label, for scoring).
    pub stale_label: Vec<bool>,
    /// Prior features of the term at frame t (for the stale-geometry prior baseline).
    pub stale_prior_features: Vec<[f64; crate::scene::PRIOR_FEATURES]>,
}

impl HeadRows {
    /// `ROWS_PER_SCENE` rows per scene: frame t uniform in 1..=FRAMES-8, horizon uniform over
    /// [`HORIZONS`], receiver and emitter uniform (draws from the scene's Labels stream).
    pub fn generate(scenes: SceneRange) -> Self {
        let seqs: Vec<MotionSequence> = scenes.ids().map(MotionSequence::generate).collect();
        Self::of_sequences(scenes, &seqs)
    }

    /// The rows of given sequences (one per scene of `scenes`, in order); the row draws depend
    /// on the scene id only, so sequences that share their history give the same causal rows.
    pub fn of_sequences(scenes: SceneRange, seqs: &[MotionSequence]) -> Self {
        let mut out = HeadRows {
            scenes,
            causal: Vec::new(),
            privileged: Vec::new(),
            stale_label: Vec::new(),
            stale_prior_features: Vec::new(),
        };
        for seq in seqs {
            let id = seq.scene.id;
            let mut rng =
                SceneRng::new(&format!("{}/scene/{id}/ft-rows", crate::scene::GENERATOR_VERSION), Stream::Labels);
            for _ in 0..ROWS_PER_SCENE {
                let t = 1 + rng.below((FRAMES - 8) as u64) as usize;
                let tau = HORIZONS[rng.below(HORIZONS.len() as u64) as usize];
                let i = rng.below(RECEIVERS as u64) as usize;
                let j = rng.below(EMITTERS as u64) as usize;
                let e = seq.scene.emitters[j].position;
                let c = causal_features(&seq.frames[t - 1], &seq.frames[t], e, i, tau);
                out.stale_prior_features.push(c.0[..PRIOR_FEATURES].try_into().expect("the prior's features lead"));
                out.causal.push(c);
                out.privileged.push(privileged(seq, t, tau, i, j));
                out.stale_label.push(seq.visible(t, i, j));
            }
        }
        out
    }

    pub fn rows(&self) -> usize {
        self.causal.len()
    }
    /// Horizon of row k.
    pub fn horizon(&self, k: usize) -> usize {
        self.causal[k].0[CAUSAL_FEATURES - 1] as usize
    }
}
