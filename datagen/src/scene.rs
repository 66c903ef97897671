//! The scene family `floor36` (PROTOCOL §1): a Lambertian floor of 2,048 canonical receivers,
//! 36 jittered isotropic point emitters and 3 opaque spheres.
//!
//! A scene is a pure function of `(family, id)`: [`Scene::generate`] draws from counter-based
//! ChaCha streams keyed by `floor36/v1/scene/{id}`, so the same id gives bit-identical scenes on
//! every machine. Geometry, albedo and intensities are engine-owned inputs; nothing here is
//! learned. [`Scene::validate`] guards every other way of building a scene (moved spheres,
//! hand-edited JSON) so the oracle never sees an invalid one.

use glam::DVec3;
use std::f64::consts::PI;

use crate::error::SceneError;
use crate::oracle::{self, Sphere};
pub use crate::receivers::{Grid, MAX_RECEIVERS, Points, Receivers};
use crate::rng::{SceneRng, Stream};

/// The shape of a family's scenes: the receiver grid, the emitters and the spheres, and what
/// follows from them (receivers, terms, the prior's input width). floor36's is [`FLOOR36`];
/// every floor36 size the crates read (the constants below) is derived from it, so the
/// scene's shape is written once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneLayout {
    /// Receiver grid rows (along x) and columns (along y), PROTOCOL §1.
    pub rows: usize,
    pub cols: usize,
    pub emitters: usize,
    pub spheres: usize,
}

impl SceneLayout {
    pub const fn receivers(&self) -> usize {
        self.rows * self.cols
    }
    /// Every (receiver, emitter) pair is one term of the direct-light sum.
    pub const fn terms(&self) -> usize {
        self.receivers() * self.emitters
    }
    /// The prior's input width for scenes of this layout: receiver x, y and emitter x, y, then
    /// `cx, cy, cz, r` of each sphere in canonical order ([`FEATURE_NAMES`] for floor36).
    pub const fn prior_features(&self) -> usize {
        4 + 4 * self.spheres
    }
}

/// floor36 (PROTOCOL §1): 32 x 64 receivers, 36 emitters, 3 spheres.
pub const FLOOR36: SceneLayout = SceneLayout { rows: 32, cols: 64, emitters: 36, spheres: 3 };

pub const ROWS: usize = FLOOR36.rows;
pub const COLS: usize = FLOOR36.cols;
pub const RECEIVERS: usize = FLOOR36.receivers();
/// Emitters of a floor36 (and varied-family) scene. A scene loaded from a file has any count
/// in `1..=`[`MAX_EMITTERS`]; code that serves every scene reads `scene.emitters.len()`.
pub const EMITTERS: usize = FLOOR36.emitters;
/// Most emitters one scene may hold (a render bounds receivers x emitters again:
/// `renderer::render::MAX_RENDER_TERMS`).
pub const MAX_EMITTERS: usize = 10_000;
/// Spheres per floor36 scene, and the spheres the prior's features describe
/// ([`prior_spheres`] refuses any other count).
pub const SPHERES: usize = FLOOR36.spheres;
/// The prior's input width ([`SceneLayout::prior_features`] of [`FLOOR36`]).
pub const PRIOR_FEATURES: usize = FLOOR36.prior_features();
/// A floor36 scene's term count ([`Scene::terms`] for any scene).
pub const TERMS: usize = FLOOR36.terms();
pub const FLOOR_X: (f64, f64) = (-2.0, 2.0);
pub const FLOOR_Y: (f64, f64) = (-4.0, 4.0);
pub const EMITTER_HEIGHT: f64 = 4.0;
/// The mean unoccluded receiver radiance (over receivers and channels) every scene is scaled to.
pub const TARGET_MEAN_RADIANCE: f64 = 0.5;
/// Bumped whenever a generator change would alter any scene's bytes.
pub const GENERATOR_VERSION: &str = "floor36/v1";
pub const FAMILY: &str = "floor36";

/// Rec. 709 luminance weights.
pub const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

pub type Rgb = [f64; 3];

/// An isotropic point emitter.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Emitter {
    pub position: DVec3,
    pub intensity: Rgb,
}

/// One scene: a floor36 one ([`Scene::generate`]), another family's, or a user's file.
///
/// Its JSON form (`serde_json`, pinned by `tests/datasets.rs` for scene 0) omits floor36's
/// receivers, so generated scenes serialise as they did before receivers were data.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scene {
    pub id: u32,
    /// Where the receivers are (floor36's grid for every generated scene).
    #[serde(skip_serializing_if = "Receivers::is_floor36")]
    pub receivers: Receivers,
    /// Per-receiver albedo in `[0, 1]` (`[0.05, 0.95]` for generated scenes), engine-known.
    pub albedo: Vec<Rgb>,
    pub emitters: Vec<Emitter>,
    /// Spheres in draw order. Indices are identities (the motion ledger follows them);
    /// the prior's canonical feature order is [`Scene::canonical_spheres`].
    pub spheres: Vec<Sphere>,
}

/// Position of floor36 receiver `id = r * 64 + c`: the centre of its cell. (A scene with
/// its own receivers: [`Scene::receiver`].)
#[inline]
pub fn receiver_position(id: usize) -> DVec3 {
    Grid::FLOOR36.position(id)
}

/// `b_c = albedo_c / π · I_c · cos / d²` at floor point `p`, `cos = (l.z - p.z) / d`.
/// An emitter at or below the horizon of `p` contributes an exact zero.
#[inline]
pub fn unoccluded_at(p: DVec3, albedo: Rgb, e: &Emitter) -> Rgb {
    let v = e.position - p;
    let d2 = v.length_squared();
    lambertian(albedo, e, v.z / d2.sqrt(), d2)
}

/// [`unoccluded_at`] for a receiver facing `normal` (any finite non-zero length):
/// `cos = (l - p)·n / (d |n|)`.
#[inline]
pub fn unoccluded_facing(p: DVec3, normal: DVec3, albedo: Rgb, e: &Emitter) -> Rgb {
    let v = e.position - p;
    let d2 = v.length_squared();
    let cos = v.dot(normal) / (d2.sqrt() * normal.length());
    // NaN (a zero-length normal, refused by validation anyway) contributes nothing.
    lambertian(albedo, e, if cos.is_nan() { 0.0 } else { cos }, d2)
}

/// `albedo_c / π · I_c · cos / d²`; an emitter at or below the horizon (`cos <= 0`) gives an
/// exact zero.
#[inline(always)]
fn lambertian(albedo: Rgb, e: &Emitter, cos: f64, d2: f64) -> Rgb {
    if cos <= 0.0 {
        return [0.0; 3];
    }
    let g = cos / (PI * d2);
    [albedo[0] * e.intensity[0] * g, albedo[1] * e.intensity[1] * g, albedo[2] * e.intensity[2] * g]
}

/// Luminance of an RGB triple.
#[inline]
pub fn luminance(c: Rgb) -> f64 {
    LUMA[0] * c[0] + LUMA[1] * c[1] + LUMA[2] * c[2]
}

impl Scene {
    /// The scene `id` of the floor36 family.
    pub fn generate(id: u32) -> Scene {
        let tag = format!("{GENERATOR_VERSION}/scene/{id}");
        // Spheres (PROTOCOL §1 ranges); z keeps every sphere clear of the floor.
        let spheres = place_spheres(&mut SceneRng::new(&tag, Stream::Spheres), SPHERES, 1.0);
        Scene::lit(id, &tag, spheres)
    }

    /// A scene with the floor36 receivers, emitters and albedo drawn from the streams of `tag`,
    /// and the given spheres; intensities normalised as floor36's.
    pub(crate) fn lit(id: u32, tag: &str, spheres: Vec<Sphere>) -> Scene {
        // Emitters: 6 x 6 grid over x in [-2.5, 2.5], y in [-4.5, 4.5], jittered by U(-0.2, 0.2).
        let mut rng = SceneRng::new(tag, Stream::Emitters);
        let base = [rng.range(0.6, 1.0), rng.range(0.6, 1.0), rng.range(0.6, 1.0)];
        let mut emitters = Vec::with_capacity(EMITTERS);
        for ix in 0..6 {
            for iy in 0..6 {
                let x = -2.5 + ix as f64 + rng.range(-0.2, 0.2);
                let y = -4.5 + 1.8 * iy as f64 + rng.range(-0.2, 0.2);
                let k = rng.range(0.5, 1.5);
                emitters.push(Emitter { position: DVec3::new(x, y, EMITTER_HEIGHT), intensity: base.map(|b| b * k) });
            }
        }

        let albedo = albedo_texture(&mut SceneRng::new(tag, Stream::Appearance));
        let mut scene = Scene { id, receivers: Receivers::FLOOR36, albedo, emitters, spheres };
        scene.normalise_intensity();
        scene
    }

    /// Scale all intensities so the mean unoccluded radiance is [`TARGET_MEAN_RADIANCE`].
    fn normalise_intensity(&mut self) {
        let mut total = 0.0;
        for i in 0..self.receivers.len() {
            for j in 0..self.emitters.len() {
                total += self.unoccluded(i, j).iter().sum::<f64>();
            }
        }
        let scale = TARGET_MEAN_RADIANCE / (total / (3 * self.receivers.len()) as f64);
        for e in &mut self.emitters {
            e.intensity = e.intensity.map(|v| v * scale);
        }
    }

    /// Unoccluded contribution `b_ijc` of emitter `j` at receiver `i` (PROTOCOL §1).
    #[inline]
    pub fn unoccluded(&self, i: usize, j: usize) -> Rgb {
        match &self.receivers {
            Receivers::Grid(g) => unoccluded_at(g.position(i), self.albedo[i], &self.emitters[j]),
            Receivers::Points(p) => unoccluded_facing(p.positions[i], p.normals[i], self.albedo[i], &self.emitters[j]),
        }
    }

    /// Position of receiver `i`.
    #[inline]
    pub fn receiver(&self, i: usize) -> DVec3 {
        self.receivers.position(i)
    }

    /// Signed clearance of the shadow ray from receiver `i` to emitter `j`.
    #[inline]
    pub fn clearance(&self, i: usize, j: usize) -> f64 {
        oracle::clearance(self.receiver(i), self.emitters[j].position, &self.spheres)
    }

    /// Exact visibility of term (i, j).
    #[inline]
    pub fn visible(&self, i: usize, j: usize) -> bool {
        oracle::visible_from_clearance(self.clearance(i, j))
    }

    /// Number of terms: receivers x emitters. Term `t` is `(t / emitters, t % emitters)`.
    pub fn terms(&self) -> usize {
        self.receivers.len() * self.emitters.len()
    }

    /// Receiver and emitter of term `t` ([`Scene::terms`]).
    #[inline]
    pub fn term(&self, t: usize) -> (usize, usize) {
        (t / self.emitters.len(), t % self.emitters.len())
    }

    /// Signed clearance of each of `terms` (`i * emitters + j`), in order: [`Scene::clearance`]
    /// bit for bit, through the structure-of-arrays batch oracle
    /// ([`oracle::SegmentBatch`]), several times faster when many terms are asked at once.
    pub fn clearances_of(&self, terms: impl IntoIterator<Item = usize>) -> Vec<f64> {
        let terms = terms.into_iter();
        let mut batch = oracle::SegmentBatch::with_capacity(terms.size_hint().0);
        for t in terms {
            let (i, j) = self.term(t);
            batch.push(self.receiver(i), self.emitters[j].position);
        }
        batch.clearances(&self.spheres)
    }

    /// Exact visibility of every term, indexed `i * emitters + j`: in blocks of 2^16 terms, in
    /// parallel (a block's values are the oracle's whatever its size), so a frame of a million
    /// receivers never holds all its segments at once.
    pub fn visibility(&self) -> Vec<bool> {
        use rayon::prelude::*;
        const BLOCK: usize = 1 << 16;
        let mut out = vec![false; self.terms()];
        out.par_chunks_mut(BLOCK).enumerate().for_each(|(k, block)| {
            let (start, len) = (k * BLOCK, block.len());
            for (v, d) in block.iter_mut().zip(self.clearances_of(start..start + len)) {
                *v = oracle::visible_from_clearance(d);
            }
        });
        out
    }

    /// True linear radiance `I_ic = Σ_j b_ijc v_ij` of receiver `i`.
    pub fn radiance(&self, i: usize) -> Rgb {
        let mut out = [0.0; 3];
        for j in 0..self.emitters.len() {
            if self.visible(i, j) {
                let b = self.unoccluded(i, j);
                for c in 0..3 {
                    out[c] += b[c];
                }
            }
        }
        out
    }

    /// Spheres in the prior's canonical order: ascending centre x, ties broken by y, z, radius.
    /// Sorting makes the feature vector a function of the sphere *set*, so the prior never has
    /// to learn that slot order is arbitrary.
    pub fn canonical_spheres(&self) -> Result<[Sphere; SPHERES], SceneError> {
        prior_spheres(&self.spheres)
    }

    /// The 16 prior features of term (i, j) (PROTOCOL §2): receiver (x, y), emitter (x, y), then
    /// (cx, cy, cz, r) of each sphere in canonical order.
    pub fn features(&self, i: usize, j: usize, canonical: &[Sphere; SPHERES]) -> [f64; PRIOR_FEATURES] {
        prior_features(self.receiver(i), self.emitters[j].position, canonical)
    }

    /// Refuse a scene the oracle and the estimators cannot treat soundly.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |what: String| Err(SceneError::Invalid { id: self.id, what });
        if let Err(why) = self.receivers.check() {
            return bad(format!("receivers: {why}"));
        }
        if self.albedo.len() != self.receivers.len() {
            return bad(format!("{} albedo entries for {} receivers", self.albedo.len(), self.receivers.len()));
        }
        // A grid is a floor: emitters above it, spheres not through it. Point receivers carry
        // no floor.
        let floor = self.receivers.grid().map(|g| g.z);
        if self.emitters.is_empty() || self.emitters.len() > MAX_EMITTERS {
            return bad(format!("{} emitters, expected 1..={MAX_EMITTERS}", self.emitters.len()));
        }
        if let Some(i) = self.albedo.iter().position(|a| a.iter().any(|&v| !(0.0..=1.0).contains(&v))) {
            return bad(format!("albedo of receiver {i} is outside [0, 1] or not a number"));
        }
        for (j, e) in self.emitters.iter().enumerate() {
            if !e.position.is_finite() || floor.is_some_and(|z| e.position.z <= z) {
                return bad(format!("emitter {j} is not finite or not above the floor"));
            }
            if e.intensity.iter().any(|&v| !v.is_finite() || v < 0.0) {
                return bad(format!("emitter {j} has a negative or non-finite intensity"));
            }
        }
        for (s, sp) in self.spheres.iter().enumerate() {
            if !sp.center.is_finite() || !sp.radius.is_finite() || sp.radius <= 0.0 {
                return bad(format!("sphere {s} is not finite or has a non-positive radius"));
            }
            if let Some(z) = floor
                && sp.center.z - z < sp.radius
            {
                return bad(format!("sphere {s} penetrates the floor (height {} < r {})", sp.center.z - z, sp.radius));
            }
        }
        Ok(())
    }
}

pub use crate::symmetry::canonical_order;

/// The spheres the prior's features describe, in canonical order. The array type is the
/// contract: a geometry with another count is an error here, so no feature vector is ever
/// built from truncated or zero-padded spheres.
pub fn prior_spheres(spheres: &[Sphere]) -> Result<[Sphere; SPHERES], SceneError> {
    let sorted = canonical_order(spheres);
    <[Sphere; SPHERES]>::try_from(sorted.as_slice()).map_err(|_| SceneError::PriorSphereCount { found: spheres.len() })
}

/// The spheres the prior is shown for the segment `p → l` of a scene with any sphere count
/// (issue 14: one prior for any count), in canonical order:
/// - exactly [`SPHERES`]: all of them ([`prior_spheres`], so floor36 features are unchanged);
/// - more: the `SPHERES` nearest the segment (smallest clearance `dist - r`, ties by index),
///   the ones that decide whether it is blocked;
/// - fewer (but some): all of them, the nearest repeated. A duplicate sphere occludes exactly
///   what the original does, so the features still describe a scene with the same visibility,
///   not a zero-padded one;
/// - none: `None`. Nothing can occlude, visibility is 1 and no model is needed.
pub fn nearest_prior_spheres(p: DVec3, l: DVec3, spheres: &[Sphere]) -> Option<[Sphere; SPHERES]> {
    if spheres.len() == SPHERES {
        return prior_spheres(spheres).ok();
    }
    let seg = crate::oracle::Segment::new(p, l);
    // The SPHERES smallest (clearance, index), kept sorted; no allocation.
    let mut best: [(f64, usize); SPHERES] = [(f64::INFINITY, usize::MAX); SPHERES];
    for (k, s) in spheres.iter().enumerate() {
        insert_nearest(&mut best, seg.distance(s.center) - s.radius, k);
    }
    let found = spheres.len().min(SPHERES);
    if found == 0 {
        return None;
    }
    Some(canonical_nearest(spheres, &best, found))
}

/// [`nearest_prior_spheres`] for many segments of one geometry: the canonical spheres of a
/// 3-sphere geometry are sorted once, not per segment, and a geometry of at least
/// [`crate::oracle::HIERARCHY_SPHERES`] spheres is indexed once, so each segment visits only
/// the spheres that can be among its nearest (the same spheres as the scan, ties by index).
#[derive(Clone, Debug)]
pub struct PriorView<'a> {
    spheres: &'a [Sphere],
    fixed: Option<[Sphere; SPHERES]>,
    hierarchy: Option<crate::oracle::SphereBvh>,
}

impl<'a> PriorView<'a> {
    pub fn new(spheres: &'a [Sphere]) -> Self {
        let fixed = (spheres.len() == SPHERES).then(|| prior_spheres(spheres).ok()).flatten();
        let hierarchy = (spheres.len() >= crate::oracle::HIERARCHY_SPHERES)
            .then(|| crate::oracle::SphereBvh::build(spheres).ok())
            .flatten();
        PriorView { spheres, fixed, hierarchy }
    }
    /// The spheres the prior sees for `p → l` (None: the geometry has no sphere).
    #[inline]
    pub fn spheres_for(&self, p: DVec3, l: DVec3) -> Option<[Sphere; SPHERES]> {
        if self.fixed.is_some() {
            return self.fixed;
        }
        let x = crate::oracle::max_abs(p).max(crate::oracle::max_abs(l));
        match &self.hierarchy {
            Some(h) if x <= crate::oracle::MAX_MAGNITUDE => {
                let seg = crate::oracle::Segment::new(p, l);
                let mut best: [(f64, usize); SPHERES] = [(f64::INFINITY, usize::MAX); SPHERES];
                let mut nan = false;
                h.for_each_within(&seg, x, f64::INFINITY, |k, d| {
                    nan |= d.is_nan();
                    insert_nearest(&mut best, d, k);
                    best[SPHERES - 1].0
                });
                if nan {
                    return nearest_prior_spheres(p, l, self.spheres);
                }
                Some(canonical_nearest(self.spheres, &best, SPHERES))
            }
            _ => nearest_prior_spheres(p, l, self.spheres),
        }
    }
}

/// Insert `(d, k)` into the sorted `best` (total order, ties by index: callers insert in index
/// order, or the index breaks the tie).
#[inline]
fn insert_nearest(best: &mut [(f64, usize); SPHERES], d: f64, k: usize) {
    let before = |a: (f64, usize), b: (f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt();
    let mut slot = SPHERES;
    while slot > 0 && before((d, k), best[slot - 1]) {
        slot -= 1;
    }
    if slot < SPHERES {
        best.copy_within(slot..SPHERES - 1, slot + 1);
        best[slot] = (d, k);
    }
}

/// The chosen nearest spheres (`found` of them, the nearest repeated to fill), canonical order.
fn canonical_nearest(spheres: &[Sphere], best: &[(f64, usize); SPHERES], found: usize) -> [Sphere; SPHERES] {
    let mut chosen: [Sphere; SPHERES] = std::array::from_fn(|k| spheres[best[if k < found { k } else { 0 }].1]);
    let key = |s: &Sphere| [s.center.x, s.center.y, s.center.z, s.radius];
    chosen.sort_by(|a, b| crate::symmetry::canonical_cmp(&key(a), &key(b)));
    chosen
}

/// The prior's feature vector from raw geometry; `canonical` must already be sorted
/// ([`prior_spheres`]).
pub fn prior_features(p: DVec3, l: DVec3, canonical: &[Sphere; SPHERES]) -> [f64; PRIOR_FEATURES] {
    let mut f = [0.0; PRIOR_FEATURES];
    f[..4].copy_from_slice(&[p.x, p.y, l.x, l.y]);
    for (k, s) in canonical.iter().enumerate() {
        f[4 + 4 * k..8 + 4 * k].copy_from_slice(&[s.center.x, s.center.y, s.center.z, s.radius]);
    }
    f
}

/// Names of the prior features, in order; they travel in dataset and checkpoint metadata.
pub const FEATURE_NAMES: [&str; PRIOR_FEATURES] = [
    "receiver_x",
    "receiver_y",
    "emitter_x",
    "emitter_y",
    "sphere0_cx",
    "sphere0_cy",
    "sphere0_cz",
    "sphere0_r",
    "sphere1_cx",
    "sphere1_cy",
    "sphere1_cz",
    "sphere1_r",
    "sphere2_cx",
    "sphere2_cy",
    "sphere2_cz",
    "sphere2_r",
];

/// `n` spheres in PROTOCOL §1's ranges (floor36: `radius_scale` 1), radii scaled by
/// `radius_scale`; z keeps every sphere clear of the floor. The draw order (r, x, y, z per
/// sphere) is floor36's, so floor36 scenes are unchanged.
pub(crate) fn place_spheres(rng: &mut SceneRng, n: usize, radius_scale: f64) -> Vec<Sphere> {
    (0..n)
        .map(|_| {
            let r = rng.range(0.6, 1.2) * radius_scale;
            let x = rng.range(-1.6, 1.6);
            let y = rng.range(-3.4, 3.4);
            let z = rng.range(f64::max(0.9, r + 0.05), f64::max(1.8, r + 0.1));
            Sphere { center: DVec3::new(x, y, z), radius: r }
        })
        .collect()
}

/// Only IEEE-exact operations (+, -, *, /, sqrt) are used in generation, so scenes are
/// bit-identical on every platform.
///
/// Albedo: a 2-cell checker (high frequency) modulated by a per-scene colour gradient along a
/// random direction, mapped into `[0.05, 0.95]`.
fn albedo_texture(rng: &mut SceneRng) -> Vec<Rgb> {
    let a = [rng.range(0.3, 1.0), rng.range(0.3, 1.0), rng.range(0.3, 1.0)];
    let b = [rng.range(0.3, 1.0), rng.range(0.3, 1.0), rng.range(0.3, 1.0)];
    // Direction by rejection sampling and sqrt only: IEEE-exact everywhere, unlike libm's
    // sin/cos/hypot, which may differ in the last bit between platforms.
    let (c, s) = loop {
        let (x, y) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let n2 = x * x + y * y;
        if n2 > 1e-6 && n2 <= 1.0 {
            break (x / n2.sqrt(), y / n2.sqrt());
        }
    };
    let reach = (FLOOR_X.1 * FLOOR_X.1 + FLOOR_Y.1 * FLOOR_Y.1).sqrt();
    (0..RECEIVERS)
        .map(|i| {
            let p = receiver_position(i);
            let t = (0.5 + 0.5 * (p.x * c + p.y * s) / reach).clamp(0.0, 1.0);
            let (r, col) = (i / COLS, i % COLS);
            let level = if (r / 2 + col / 2) % 2 == 0 { 1.0 } else { 0.35 };
            std::array::from_fn(|k| 0.05 + 0.9 * level * (a[k] + (b[k] - a[k]) * t))
        })
        .collect()
}
