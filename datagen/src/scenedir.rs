//! A directory of scene files as the splits of [`Family::Files`](crate::Family::Files):
//! `DIR/train/*.toml`, `DIR/val/*.toml` and `DIR/test/*.toml`, one scene per file
//! ([`crate::scenefile`]).
//!
//! Invariants (each refused with the path and the reason, before any dataset is made):
//! - all three folders exist and each holds at least one scene file;
//! - a split's scene ids form one contiguous range (datasets and checkpoints record splits as
//!   ranges, as for the generated families), and the three ranges are disjoint from each other
//!   and from the study and reserved ranges ([`SplitPlan::new`]);
//! - no scene appears twice, in the same split or across splits, under the same id or another:
//!   identity is the id *and* the content (receivers, emitters, spheres), so a renamed copy of
//!   a training scene cannot sit in the test split;
//! - at most [`MAX_SCENES_PER_SPLIT`] files per split.
//!
//! A file's announced schedule (motion, views) is kept beside its scene: a dataset labels the
//! scene as written (its frame 0), and the physical studies, which run schedules of their own,
//! refuse a file that announces one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::{DatagenError, Result};
use crate::scene::Scene;
use crate::splits::{SceneRange, Split, SplitPlan};

/// Most scene files one split may hold.
pub const MAX_SCENES_PER_SPLIT: usize = 100_000;

/// The scenes of one split, in id order, with the files they came from.
#[derive(Clone, Debug)]
pub struct SplitScenes {
    pub range: SceneRange,
    pub scenes: Vec<Scene>,
    pub files: Vec<PathBuf>,
    /// Per scene, whether its file announces a schedule ([`crate::announced`]).
    pub scheduled: Vec<bool>,
}

/// A loaded scene directory: its three splits and their plan.
#[derive(Clone, Debug)]
pub struct SceneDir {
    pub root: PathBuf,
    pub plan: SplitPlan,
    splits: BTreeMap<Split, SplitScenes>,
}

impl SceneDir {
    pub fn split(&self, s: Split) -> &SplitScenes {
        &self.splits[&s]
    }
}

/// SHA-256 of everything a scene holds but its id (every f64 by its bits).
fn content_digest(s: &Scene) -> [u8; 32] {
    let mut h = Sha256::new();
    let mut put = |xs: &[f64]| xs.iter().for_each(|x| h.update(x.to_bits().to_le_bytes()));
    let count = |n: usize| f64::from_bits(n as u64);
    match &s.receivers {
        crate::scene::Receivers::Grid(g) => {
            put(&[count(0), count(g.rows), count(g.cols), g.x.0, g.x.1, g.y.0, g.y.1, g.z])
        }
        crate::scene::Receivers::Points(p) => {
            put(&[count(1), count(p.positions.len())]);
            for (q, n) in p.positions.iter().zip(&p.normals) {
                put(&q.to_array());
                put(&n.to_array());
            }
        }
    }
    for a in &s.albedo {
        put(a);
    }
    put(&[f64::from_bits(s.emitters.len() as u64)]);
    for e in &s.emitters {
        put(&e.position.to_array());
        put(&e.intensity);
    }
    put(&[f64::from_bits(s.spheres.len() as u64)]);
    for sp in &s.spheres {
        put(&sp.center.to_array());
        put(&[sp.radius]);
    }
    h.finalize().into()
}

/// Ids and contents already taken (by the file that took them).
#[derive(Default)]
struct Taken {
    ids: BTreeMap<u32, PathBuf>,
    contents: BTreeMap<[u8; 32], PathBuf>,
}

fn bad(path: &Path, why: String) -> DatagenError {
    DatagenError::SceneDir { path: path.into(), why }
}

/// Load `files` as one set of scenes: unique ids and contents (also against `taken`), ids
/// contiguous; `label` names the set in errors.
fn load_set(files: Vec<PathBuf>, label: &Path, taken: &mut Taken) -> Result<SplitScenes> {
    if files.is_empty() {
        return Err(bad(label, "holds no scene files (*.toml)".into()));
    }
    if files.len() > MAX_SCENES_PER_SPLIT {
        return Err(bad(label, format!("more than {MAX_SCENES_PER_SPLIT} scene files")));
    }
    let mut loaded: Vec<(Scene, PathBuf, bool)> = Vec::with_capacity(files.len());
    for f in files {
        let crate::scenefile::SceneFile { scene, schedule } = crate::scenefile::load(&f)?;
        if let Some(other) = taken.ids.insert(scene.id, f.clone()) {
            return Err(bad(&f, format!("scene id {} is also the id of {}", scene.id, other.display())));
        }
        if let Some(other) = taken.contents.insert(content_digest(&scene), f.clone()) {
            return Err(bad(
                &f,
                format!("the same scene as {} (a scene may be in one file, one split)", other.display()),
            ));
        }
        loaded.push((scene, f, schedule.is_some()));
    }
    loaded.sort_by_key(|(sc, _, _)| sc.id);
    let range = SceneRange::new(loaded[0].0.id, loaded[loaded.len() - 1].0.id)?;
    if range.len() != loaded.len() {
        let missing = range.ids().find(|id| !loaded.iter().any(|(sc, _, _)| sc.id == *id)).expect("a gap");
        return Err(bad(
            label,
            format!(
                "scene ids {range} have a gap (no scene {missing}): the ids of one split (or of one study's scene files) must be contiguous"
            ),
        ));
    }
    let mut out = SplitScenes { range, scenes: Vec::new(), files: Vec::new(), scheduled: Vec::new() };
    for (scene, file, scheduled) in loaded {
        out.scenes.push(scene);
        out.files.push(file);
        out.scheduled.push(scheduled);
    }
    Ok(out)
}

/// Load scene files given one by one (a study's `--scenes-file`) under the same rules as one
/// split of a directory: unique ids and contents, ids contiguous.
pub fn load_files(files: &[PathBuf]) -> Result<SplitScenes> {
    let label = files.first().and_then(|f| f.parent()).unwrap_or(Path::new("."));
    load_set(files.to_vec(), label, &mut Taken::default())
}

/// Load and check a scene directory (module docs).
pub fn load(root: &Path) -> Result<SceneDir> {
    let mut splits = BTreeMap::new();
    let mut taken = Taken::default();
    for s in Split::ALL {
        let dir = root.join(s.name());
        let entries = std::fs::read_dir(&dir).map_err(|e| {
            bad(&dir, format!("cannot read the {s} folder ({e}); a scene directory holds train/, val/ and test/"))
        })?;
        let mut files: Vec<PathBuf> = Vec::new();
        for e in entries {
            let p = e.map_err(|source| DatagenError::Io { path: dir.clone(), source })?.path();
            if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
            if files.len() > MAX_SCENES_PER_SPLIT {
                return Err(bad(&dir, format!("more than {MAX_SCENES_PER_SPLIT} scene files")));
            }
        }
        splits.insert(s, load_set(files, &dir, &mut taken)?);
    }
    let plan = SplitPlan::new(splits[&Split::Train].range, splits[&Split::Val].range, splits[&Split::Test].range)?;
    Ok(SceneDir { root: root.into(), plan, splits })
}
