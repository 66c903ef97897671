//! Labelled ray datasets (PROTOCOL §2): per scene, `rays_per_scene` distinct (receiver, emitter)
//! pairs drawn uniformly without replacement, each with its 16 prior features and its exact
//! oracle label.
//!
//! File layout (safetensors, see `docs/DATASETS.md`): `features` F64 `[N, 16]`, `label` U8 `[N]`
//! (1 = visible), `clearance` F64 `[N]`, `scene_id` / `receiver_id` / `emitter_id` U32 `[N]`.
//! Metadata records family, split, scene range, rays per scene, generator version and a content
//! checksum; [`RayDataset::load`] refuses a file in which any of them disagrees.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::Dtype;

use crate::error::{DatagenError, Result};
use crate::family::Family;
use crate::rng::{SceneRng, Stream};
use crate::scene::{self, MAX_EMITTERS, TERMS};
use crate::splits::{SceneRange, Split};
use crate::tensorfile::{self, Tensor, Values};

pub const FORMAT: &str = "aureole-ray-dataset";
pub const FORMAT_VERSION: &str = "1";
/// PROTOCOL §2: 1,536 labelled rays per scene.
pub const RAYS_PER_SCENE: usize = 1536;
/// Features per row: the prior's ([`crate::scene::PRIOR_FEATURES`]).
pub const FEATURES: usize = crate::scene::PRIOR_FEATURES;

/// A labelled ray dataset of one split, in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct RayDataset {
    /// The generator the scenes came from.
    pub family: Family,
    pub split: String,
    pub scenes: SceneRange,
    pub rays_per_scene: usize,
    /// Row-major [rows, 16].
    pub features: Vec<f64>,
    pub label: Vec<u8>,
    pub clearance: Vec<f64>,
    pub scene_id: Vec<u32>,
    pub receiver_id: Vec<u32>,
    pub emitter_id: Vec<u32>,
}

/// The file a split's dataset has inside a dataset directory: `<family>-<split>.safetensors`
/// (e.g. `floor36-train.safetensors`).
pub fn dataset_path(dir: &Path, family: Family, split: Split) -> std::path::PathBuf {
    dir.join(format!("{family}-{split}.safetensors"))
}

/// Most rows a dataset may have (about 5 GB in memory at 149 bytes a row): larger requests
/// are refused before anything is allocated.
pub const MAX_ROWS: usize = 1 << 25;
/// Largest dataset file read: `MAX_ROWS` rows plus header room.
pub const MAX_FILE_BYTES: u64 = (MAX_ROWS as u64) * 160 + (1 << 20);

/// Most terms a scene of `family` has in a dataset: floor36's 73,728 for the generators; for
/// [`Family::Files`] as many as a `u32` term id holds (each file scene is checked against its
/// own count).
pub fn max_terms(family: Family) -> usize {
    match family {
        Family::Floor36 | Family::Varied => TERMS,
        Family::Files => u32::MAX as usize,
    }
}

/// Most (receivers, emitters) a scene of `family` has: the ids a dataset row may carry.
fn max_ids(family: Family) -> (usize, usize) {
    match family {
        Family::Floor36 | Family::Varied => (scene::RECEIVERS, scene::EMITTERS),
        Family::Files => (scene::MAX_RECEIVERS, MAX_EMITTERS),
    }
}

/// Rows of `scenes` x `rays_per_scene`, or why that is not a dataset this build makes.
pub fn checked_rows(family: Family, scenes: SceneRange, rays_per_scene: usize) -> std::result::Result<usize, String> {
    let terms = max_terms(family);
    if rays_per_scene == 0 || rays_per_scene > terms {
        return Err(format!(
            "rays per scene must be 1..={terms} (a {family} scene has at most {terms} distinct terms), got {rays_per_scene}"
        ));
    }
    match scenes.len().checked_mul(rays_per_scene) {
        Some(rows) if rows <= MAX_ROWS => Ok(rows),
        _ => Err(format!(
            "{} scenes x {rays_per_scene} rays is more than the {MAX_ROWS} rows a dataset may have",
            scenes.len()
        )),
    }
}

/// The pairs labelled in one scene of `family` with `terms` terms (receivers x emitters): `n`
/// distinct term indices `i * emitters + j` in draw order (a partial Fisher-Yates shuffle over
/// all of them; floor36: 73,728). The pool is sparse (only the swapped slots are stored), so a
/// scene of a billion terms costs memory in `n`, not in `terms`; the draws are the dense
/// shuffle's, term for term.
pub fn labelled_terms(family: Family, scene_id: u32, terms: usize, n: usize) -> Vec<u32> {
    assert!(n <= terms && terms <= u32::MAX as usize, "a scene has only {terms} distinct terms");
    let mut rng = SceneRng::new(&format!("{}/scene/{scene_id}", family.generator_version()), Stream::Labels);
    // pool[k] is `moved[k]` if slot k was swapped, else k.
    let mut moved: std::collections::HashMap<usize, u32> = std::collections::HashMap::with_capacity(2 * n);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let pick = k + rng.below((terms - k) as u64) as usize;
        let at_k = moved.get(&k).copied().unwrap_or(k as u32);
        let at_pick = moved.get(&pick).copied().unwrap_or(pick as u32);
        moved.insert(pick, at_k);
        out.push(at_pick);
    }
    out
}

/// One scene's labelled rows (term order of [`labelled_terms`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneRows {
    /// Term indices `i * emitters + j`.
    pub terms: Vec<u32>,
    /// Row-major [rows, 16].
    pub features: Vec<f64>,
    pub label: Vec<u8>,
    pub clearance: Vec<f64>,
}

/// The labelled rows of `scene` as `family`'s datasets make them: `rays_per_scene` distinct
/// terms drawn from the family's label stream, each with its 16 prior features (floor36: the
/// scene's canonical spheres; other families: the 3 nearest the segment,
/// [`scene::nearest_prior_spheres`], the same on a 3-sphere scene), its exact label and its
/// signed clearance. A scene without spheres has no prior features: an error.
pub fn scene_rows(family: Family, scene: &scene::Scene, rays_per_scene: usize) -> Result<SceneRows> {
    scene.validate()?;
    if scene.terms() > u32::MAX as usize {
        return Err(DatagenError::BadSize {
            why: format!(
                "scene {} has {} terms (receivers x emitters); a dataset's term ids are 32-bit, so at most {}",
                scene.id,
                scene.terms(),
                u32::MAX
            ),
        });
    }
    if rays_per_scene > scene.terms() {
        return Err(DatagenError::BadSize {
            why: format!("rays per scene must be at most {}, the terms of scene {}", scene.terms(), scene.id),
        });
    }
    if family.is_floor36() {
        scene.canonical_spheres()?; // floor36 rows describe exactly its 3 spheres
    }
    if scene.spheres.is_empty() {
        return Err(crate::SceneError::Invalid {
            id: scene.id,
            what: "it has no spheres: every ray is visible, so there is nothing for a prior to learn \
                   (rendering takes it; datasets need at least one sphere)"
                .into(),
        }
        .into());
    }
    let terms = labelled_terms(family, scene.id, scene.terms(), rays_per_scene);
    let clearance = scene.clearances_of(terms.iter().map(|&t| t as usize));
    let view = scene::PriorView::new(&scene.spheres);
    let mut features = Vec::with_capacity(terms.len() * FEATURES);
    for &t in &terms {
        let (i, j) = scene.term(t as usize);
        let (p, l) = (scene.receiver(i), scene.emitters[j].position);
        let spheres = view.spheres_for(p, l).expect("at least one sphere");
        features.extend_from_slice(&scene::prior_features(p, l, &spheres));
    }
    let label = clearance.iter().map(|&m| crate::oracle::visible_from_clearance(m) as u8).collect();
    Ok(SceneRows { terms, features, label, clearance })
}

/// What the `sphere_order` metadata says about a family's feature rows.
pub fn sphere_order(family: Family) -> &'static str {
    match family {
        Family::Floor36 => "ascending centre x, ties by y, z, radius",
        Family::Varied | Family::Files => {
            "the 3 spheres nearest the segment (fewer: the nearest repeated), ascending centre x, ties by y, z, radius"
        }
    }
}

impl RayDataset {
    pub fn rows(&self) -> usize {
        self.label.len()
    }

    /// Mean exact visibility of the rows.
    pub fn mean_visibility(&self) -> f64 {
        self.label.iter().map(|&v| v as f64).sum::<f64>() / self.rows().max(1) as f64
    }

    /// Generate the floor36 dataset of `scenes`; `tick` is called once per finished scene.
    pub fn generate(split: &str, scenes: SceneRange, rays_per_scene: usize, tick: impl FnMut()) -> Result<Self> {
        Self::generate_family(Family::Floor36, split, scenes, rays_per_scene, tick)
    }

    /// Generate the dataset of `family`'s `scenes`. Floor36 rows carry each scene's canonical
    /// spheres; other families' rows the 3 spheres nearest each segment
    /// ([`scene::nearest_prior_spheres`]: the same on a 3-sphere scene). [`Family::Files`] has
    /// no generator: [`RayDataset::from_scenes`] makes its datasets.
    pub fn generate_family(
        family: Family,
        split: &str,
        scenes: SceneRange,
        rays_per_scene: usize,
        tick: impl FnMut(),
    ) -> Result<Self> {
        checked_rows(family, scenes, rays_per_scene).map_err(|why| DatagenError::BadSize { why })?;
        if !family.has_generator() {
            return Err(DatagenError::NoGenerator { family: family.name().into() });
        }
        let generated = scenes.ids().map(move |id| family.generate(id).expect("the family has a generator"));
        Self::from_scenes(family, split, scenes, generated, rays_per_scene, tick)
    }

    /// The dataset of `scenes` (the scenes of the ids of `range`, in id order: checked), as
    /// `family`'s datasets make them.
    pub fn from_scenes(
        family: Family,
        split: &str,
        range: SceneRange,
        scenes: impl IntoIterator<Item = scene::Scene>,
        rays_per_scene: usize,
        mut tick: impl FnMut(),
    ) -> Result<Self> {
        let rows = checked_rows(family, range, rays_per_scene).map_err(|why| DatagenError::BadSize { why })?;
        let mut d = RayDataset {
            family,
            split: split.into(),
            scenes: range,
            rays_per_scene,
            features: Vec::with_capacity(rows * FEATURES),
            label: Vec::with_capacity(rows),
            clearance: Vec::with_capacity(rows),
            scene_id: Vec::with_capacity(rows),
            receiver_id: Vec::with_capacity(rows),
            emitter_id: Vec::with_capacity(rows),
        };
        let mut ids = range.ids();
        for scene in scenes {
            let Some(id) = ids.next().filter(|&id| id == scene.id) else {
                return Err(DatagenError::BadSize {
                    why: format!("scene {} is not the next id of {range} (scenes must cover it in order)", scene.id),
                });
            };
            let rows = scene_rows(family, &scene, rays_per_scene)?;
            for (&t, &label) in rows.terms.iter().zip(&rows.label) {
                let (i, j) = scene.term(t as usize);
                d.label.push(label);
                d.scene_id.push(id);
                d.receiver_id.push(i as u32);
                d.emitter_id.push(j as u32);
            }
            d.features.extend(rows.features);
            d.clearance.extend(rows.clearance);
            tick();
        }
        if let Some(missing) = ids.next() {
            return Err(DatagenError::BadSize { why: format!("no scene for id {missing} of {range}") });
        }
        Ok(d)
    }

    /// Merge datasets of contiguous, disjoint scene ranges of one split (e.g. the shards of an
    /// array job) into the dataset of their union. Rows are per scene and generated
    /// independently, so the result is byte for byte the single run over the union.
    pub fn merge(mut parts: Vec<RayDataset>) -> Result<Self> {
        let merge_err = |why: String| DatagenError::Merge { why };
        parts.sort_by_key(|d| d.scenes.first);
        let Some(first) = parts.first() else { return Err(merge_err("no datasets given".into())) };
        let (family, split, rays) = (first.family, first.split.clone(), first.rays_per_scene);
        for w in parts.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if b.family != family {
                return Err(merge_err(format!("a {} and a {} dataset cannot merge", a.family, b.family)));
            }
            if b.split != split || b.rays_per_scene != rays {
                return Err(merge_err(format!(
                    "{} ({} rays per scene) and {} ({} rays per scene) differ",
                    a.split, a.rays_per_scene, b.split, b.rays_per_scene
                )));
            }
            if b.scenes.first != a.scenes.last + 1 {
                return Err(merge_err(format!(
                    "scenes {} and {} are not contiguous (a missing or overlapping shard)",
                    a.scenes, b.scenes
                )));
            }
        }
        let scenes = SceneRange::new(first.scenes.first, parts.last().expect("non-empty").scenes.last)?;
        checked_rows(family, scenes, rays).map_err(merge_err)?;
        let mut out = RayDataset {
            family,
            split,
            scenes,
            rays_per_scene: rays,
            features: Vec::new(),
            label: Vec::new(),
            clearance: Vec::new(),
            scene_id: Vec::new(),
            receiver_id: Vec::new(),
            emitter_id: Vec::new(),
        };
        for p in parts {
            out.features.extend(p.features);
            out.label.extend(p.label);
            out.clearance.extend(p.clearance);
            out.scene_id.extend(p.scene_id);
            out.receiver_id.extend(p.receiver_id);
            out.emitter_id.extend(p.emitter_id);
        }
        Ok(out)
    }

    /// The metadata this dataset's file carries (without the checksum, which encoding adds).
    fn metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| m.insert(k.to_string(), v);
        put("format", FORMAT.into());
        put("format_version", FORMAT_VERSION.into());
        put("family", self.family.name().into());
        put("generator_version", self.family.generator_version().into());
        put("split", self.split.clone());
        put("scene_ids", self.scenes.to_string());
        put("rays_per_scene", self.rays_per_scene.to_string());
        put("rows", self.rows().to_string());
        put("feature_names", serde_json::to_string(&scene::FEATURE_NAMES).expect("strings"));
        put("sphere_order", sphere_order(self.family).into());
        put("label", "1 = visible (signed clearance > 0), tangency blocked".into());
        m
    }

    /// Encode as safetensors bytes (deterministic).
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.rows();
        tensorfile::encode(
            &[
                Tensor { name: "features", shape: vec![n, FEATURES], data: Values::F64(&self.features) },
                Tensor { name: "clearance", shape: vec![n], data: Values::F64(&self.clearance) },
                Tensor { name: "label", shape: vec![n], data: Values::U8(&self.label) },
                Tensor { name: "scene_id", shape: vec![n], data: Values::U32(&self.scene_id) },
                Tensor { name: "receiver_id", shape: vec![n], data: Values::U32(&self.receiver_id) },
                Tensor { name: "emitter_id", shape: vec![n], data: Values::U32(&self.emitter_id) },
            ],
            &self.metadata(),
        )
    }

    /// The `content_sha256` this dataset's file carries.
    pub fn checksum(&self) -> String {
        let bytes = self.to_bytes();
        let (_, meta) = tensorfile::parse_verified(Path::new("<memory>"), &bytes).expect("our own encoding parses");
        meta["content_sha256"].clone()
    }

    /// Write atomically; refuses to replace an existing file unless `overwrite`.
    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        tensorfile::write_atomic(path, &self.to_bytes(), overwrite)
    }

    /// Load and verify a dataset file. With `expect_split`, the file must be of that split.
    pub fn load(path: &Path, expect_split: Option<Split>) -> Result<Self> {
        let bytes = tensorfile::read_bounded(path, MAX_FILE_BYTES)?;
        Self::from_bytes(path, &bytes, expect_split)
    }

    /// Verify and decode bytes read from `path` (the path only labels errors).
    pub fn from_bytes(path: &Path, bytes: &[u8], expect_split: Option<Split>) -> Result<Self> {
        let (st, meta) = tensorfile::parse_verified(path, bytes)?;
        let get = |k: &str| meta.get(k).cloned();
        let require = |k: &str, want: &str| -> Result<()> {
            match get(k) {
                Some(v) if v == want => Ok(()),
                found => Err(DatagenError::Metadata { path: path.into(), key: k.into(), expected: want.into(), found }),
            }
        };
        require("format", FORMAT)?;
        require("format_version", FORMAT_VERSION)?;
        let family: Family = get("family").and_then(|f| f.parse().ok()).ok_or_else(|| DatagenError::Metadata {
            path: path.into(),
            key: "family".into(),
            expected: Family::ALL.map(Family::name).join(" or "),
            found: get("family"),
        })?;
        require("generator_version", family.generator_version())?;
        let split = get("split").unwrap_or_default();
        if let Some(s) = expect_split {
            require("split", s.name())?;
        }
        let meta_err = |k: &str, expected: &str| DatagenError::Metadata {
            path: path.into(),
            key: k.into(),
            expected: expected.into(),
            found: get(k),
        };
        let scenes: SceneRange =
            get("scene_ids").and_then(|s| s.parse().ok()).ok_or_else(|| meta_err("scene_ids", "a range a-b"))?;
        let rays_per_scene: usize = get("rays_per_scene")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| meta_err("rays_per_scene", "a positive integer"))?;
        let rows = checked_rows(family, scenes, rays_per_scene)
            .map_err(|why| DatagenError::Content { path: path.into(), why })?;
        require("rows", &rows.to_string())?;

        let expected: [(&str, Dtype, Vec<usize>); 6] = [
            ("features", Dtype::F64, vec![rows, FEATURES]),
            ("clearance", Dtype::F64, vec![rows]),
            ("label", Dtype::U8, vec![rows]),
            ("scene_id", Dtype::U32, vec![rows]),
            ("receiver_id", Dtype::U32, vec![rows]),
            ("emitter_id", Dtype::U32, vec![rows]),
        ];
        let tensor_err = |name: &str, why: String| DatagenError::Tensor { path: path.into(), name: name.into(), why };
        let mut names: Vec<&str> = st.names();
        names.sort();
        for n in &names {
            if !expected.iter().any(|(e, ..)| e == n) {
                return Err(tensor_err(n, "unexpected tensor in a ray dataset".into()));
            }
        }
        let mut raw: BTreeMap<&str, &[u8]> = BTreeMap::new();
        for (name, dtype, shape) in &expected {
            let v = st.tensor(name).map_err(|_| tensor_err(name, "missing".into()))?;
            if v.dtype() != *dtype {
                return Err(tensor_err(name, format!("dtype {:?}, expected {dtype:?}", v.dtype())));
            }
            if v.shape() != shape.as_slice() {
                return Err(tensor_err(name, format!("shape {:?}, expected {shape:?}", v.shape())));
            }
            raw.insert(name, v.data());
        }
        let f64s = |b: &[u8]| b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect::<Vec<_>>();
        let u32s = |b: &[u8]| b.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect::<Vec<_>>();
        let d = RayDataset {
            family,
            split,
            scenes,
            rays_per_scene,
            features: f64s(raw["features"]),
            label: raw["label"].to_vec(),
            clearance: f64s(raw["clearance"]),
            scene_id: u32s(raw["scene_id"]),
            receiver_id: u32s(raw["receiver_id"]),
            emitter_id: u32s(raw["emitter_id"]),
        };
        d.check_content(path)?;
        Ok(d)
    }

    /// Invariants a checksum cannot vouch for (a file re-hashed after editing, or one written by
    /// another tool): finite values, binary labels that agree with the clearance sign, ids in range.
    fn check_content(&self, path: &Path) -> Result<()> {
        let bad = |why: String| Err(DatagenError::Content { path: path.into(), why });
        if let Some(k) = self.features.iter().position(|v| !v.is_finite()) {
            return bad(format!("feature value at row {} is not finite", k / FEATURES));
        }
        for r in 0..self.rows() {
            let (l, m) = (self.label[r], self.clearance[r]);
            if l > 1 {
                return bad(format!("label {l} at row {r} is not 0 or 1"));
            }
            if m.is_nan() || (l == 1) != crate::oracle::visible_from_clearance(m) {
                return bad(format!("label {l} at row {r} disagrees with its clearance {m}"));
            }
            if !self.scenes.contains(self.scene_id[r]) {
                return bad(format!("scene id {} at row {r} is outside {}", self.scene_id[r], self.scenes));
            }
            let (receivers, emitters) = max_ids(self.family);
            if self.receiver_id[r] as usize >= receivers || self.emitter_id[r] as usize >= emitters {
                return bad(format!("receiver or emitter id at row {r} is out of range"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sparse shuffle draws what the dense partial Fisher-Yates over the whole pool drew
    /// (the algorithm every shipped dataset was made with), term for term.
    #[test]
    fn the_sparse_label_shuffle_is_the_dense_one_term_for_term() {
        let dense = |family: Family, id: u32, terms: usize, n: usize| {
            let mut rng = SceneRng::new(&format!("{}/scene/{id}", family.generator_version()), Stream::Labels);
            let mut pool: Vec<u32> = (0..terms as u32).collect();
            for k in 0..n {
                let pick = k + rng.below((terms - k) as u64) as usize;
                pool.swap(k, pick);
            }
            pool.truncate(n);
            pool
        };
        for (family, id, terms, n) in [
            (Family::Floor36, 100, TERMS, 512),
            (Family::Varied, 7, TERMS, 4096),
            (Family::Files, 3, 50, 50),
            (Family::Files, 4, 1, 1),
            (Family::Files, 5, 10_000, 9_999),
        ] {
            assert_eq!(labelled_terms(family, id, terms, n), dense(family, id, terms, n), "{family:?} {id}");
        }
        // A billion-term scene costs memory in n only.
        let big = labelled_terms(Family::Files, 9, 1 << 30, 1000);
        assert_eq!(big.iter().collect::<std::collections::HashSet<_>>().len(), 1000);
    }
}
