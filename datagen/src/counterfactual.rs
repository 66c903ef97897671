//! The counterfactual head's data (paper §12, eq. 13; PROTOCOL §5.1).
//!
//! At a snapshot (t = 0) one camera path observes the E11 anchor grid (16 x 32 receivers, all
//! 36 emitters) and freezes it. Queries come from other paths: any receiver of the fine 32 x 64
//! grid, at a known time t ∈ {0, 0.25, 0.5, 0.75, 1} along an affine sphere path
//! `c_s(t) = c_s + t w_s`. Several branches (paths `w`) are replayed per snapshot and the loss
//! averages over all of them (eq. 13). A query's input is its 16 prior features at its own time
//! plus the evidence the frozen memory holds for the same emitter at the nearest anchor: the
//! stored visibility, its signed clearance, the query-anchor endpoint displacement and the
//! geometry motion since the record (the global-ledger motion `max_s |t w_s|`). Target: the
//! exact visibility of the query.

use glam::DVec3;

use crate::oracle::Sphere;
use crate::rng::{SceneRng, Stream};
use crate::scene::{
    COLS, EMITTERS, FEATURE_NAMES, PRIOR_FEATURES, RECEIVERS, ROWS, SPHERES, Scene, prior_features, prior_spheres,
    receiver_position,
};
use crate::splits::SceneRange;

/// The prescribed query times.
pub const TIMES: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
/// Inputs: the 16 prior features, then stored visibility, clearance, displacement, motion.
pub const CF_FEATURES: usize = PRIOR_FEATURES + 4;
/// Branches (affine paths) replayed per training snapshot.
pub const BRANCHES: usize = 4;
/// Rows per training scene (spread over its branches).
pub const ROWS_PER_SCENE: usize = 1536;

pub fn cf_names() -> Vec<String> {
    let mut n: Vec<String> = FEATURE_NAMES.iter().map(|s| s.to_string()).collect();
    n.extend(["anchor_visible", "anchor_clearance", "endpoint_displacement", "geometry_motion"].map(String::from));
    n
}

/// Anchor of a fine-grid receiver: its own cell rounded down to even row and column.
pub fn anchor_of(receiver: usize) -> usize {
    let (r, c) = (receiver / COLS, receiver % COLS);
    (r - r % 2) * COLS + (c - c % 2)
}

/// The anchor receivers (16 x 32).
pub fn anchors() -> Vec<usize> {
    (0..ROWS).step_by(2).flat_map(|r| (0..COLS).step_by(2).map(move |c| r * COLS + c)).collect()
}

/// An announced affine path `w_s` per sphere, |w_s| ~ U(0.05, 0.2), uniform direction; a
/// velocity that would sink a sphere into the floor by t = 1 has its vertical part flipped.
/// `tag` names the path (E11 uses its own; training branches use `cf-branch/k`).
pub fn velocities(scene: &Scene, tag: &str) -> Vec<DVec3> {
    let mut rng =
        SceneRng::new(&format!("{}/scene/{}/{tag}", crate::scene::GENERATOR_VERSION, scene.id), Stream::Motion);
    scene
        .spheres
        .iter()
        .map(|s| {
            let w = rng.unit_vector() * rng.range(0.05, 0.2);
            if s.center.z + w.z < s.radius { DVec3::new(w.x, w.y, -w.z) } else { w }
        })
        .collect()
}

/// Geometry at time t along the path.
pub fn geometry_at(scene: &Scene, w: &[DVec3], t: f64) -> Vec<Sphere> {
    scene.spheres.iter().zip(w).map(|(s, w)| Sphere { center: s.center + t * *w, ..*s }).collect()
}

/// Global-ledger motion since t = 0: `max_s |t w_s|`.
pub fn motion_since_snapshot(w: &[DVec3], t: f64) -> f64 {
    w.iter().map(|w| (t * *w).length()).fold(0.0, f64::max)
}

/// What the frozen memory says about a query term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evidence {
    pub visible: bool,
    pub clearance: f64,
    pub displacement: f64,
    pub motion: f64,
}

/// The head's input for query (receiver, emitter) at geometry `now`.
///
/// # Panics
/// If `now` does not hold [`SPHERES`] spheres (the heads read the prior's features; callers
/// refuse other scenes at their border with [`prior_spheres`]).
pub fn cf_features(receiver: usize, emitter: DVec3, now: &[Sphere], e: &Evidence) -> [f64; CF_FEATURES] {
    let canonical = prior_spheres(now).unwrap_or_else(|e| panic!("counterfactual features: {e}"));
    cf_features_sorted(receiver_position(receiver), emitter, &canonical, e)
}

/// As [`cf_features`] with the geometry already in canonical order (sort once per frame).
pub fn cf_features_sorted(
    receiver: DVec3,
    emitter: DVec3,
    canonical: &[Sphere; SPHERES],
    e: &Evidence,
) -> [f64; CF_FEATURES] {
    let mut out = [0.0; CF_FEATURES];
    out[..PRIOR_FEATURES].copy_from_slice(&prior_features(receiver, emitter, canonical));
    out[PRIOR_FEATURES..].copy_from_slice(&[e.visible as u8 as f64, e.clearance, e.displacement, e.motion]);
    out
}

/// The evidence for (receiver, emitter) from anchor facts recorded at the snapshot geometry.
pub fn evidence(scene: &Scene, receiver: usize, emitter: usize, motion: f64) -> Evidence {
    let a = anchor_of(receiver);
    let d = crate::oracle::clearance(receiver_position(a), scene.emitters[emitter].position, &scene.spheres);
    Evidence {
        visible: crate::oracle::visible_from_clearance(d),
        clearance: d,
        displacement: (receiver_position(receiver) - receiver_position(a)).length(),
        motion,
    }
}

/// Training rows of the counterfactual head over a scene range.
#[derive(Clone, Debug)]
pub struct CfRows {
    pub scenes: SceneRange,
    pub x: Vec<[f64; CF_FEATURES]>,
    pub label: Vec<bool>,
}

impl CfRows {
    /// `ROWS_PER_SCENE` rows per scene over `BRANCHES` branches: receiver, emitter and time
    /// uniform (the scene's Labels stream).
    pub fn generate(scenes: SceneRange) -> Self {
        let mut out = CfRows { scenes, x: Vec::new(), label: Vec::new() };
        for id in scenes.ids() {
            let scene = Scene::generate(id);
            let mut rng =
                SceneRng::new(&format!("{}/scene/{id}/cf-rows", crate::scene::GENERATOR_VERSION), Stream::Labels);
            for b in 0..BRANCHES {
                let w = velocities(&scene, &format!("cf-branch/{b}"));
                for _ in 0..ROWS_PER_SCENE / BRANCHES {
                    let t = TIMES[rng.below(TIMES.len() as u64) as usize];
                    let i = rng.below(RECEIVERS as u64) as usize;
                    let j = rng.below(EMITTERS as u64) as usize;
                    let g = geometry_at(&scene, &w, t);
                    let ev = evidence(&scene, i, j, motion_since_snapshot(&w, t));
                    out.x.push(cf_features(i, scene.emitters[j].position, &g, &ev));
                    out.label.push(crate::oracle::visible(receiver_position(i), scene.emitters[j].position, &g));
                }
            }
        }
        out
    }
}
