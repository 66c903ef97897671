//! Scene families: generators that turn a scene id into a [`Scene`], and what a dataset or a
//! checkpoint records about where its scenes came from.
//!
//! - [`Family::Floor36`]: the paper's family (PROTOCOL §1): 3 spheres, 36 emitters, the
//!   32 x 64 floor grid. Its scenes, datasets and checkpoints are what the studies use.
//! - [`Family::Varied`]: the same floor, lights and albedo, with 1 to [`VARIED_MAX_SPHERES`]
//!   spheres (uniform count), radii scaled by `sqrt(3 / n)` so that the shadowed area stays
//!   comparable to floor36's. It exists to train one prior for any sphere count (issue 14):
//!   its features show the 3 spheres nearest each segment ([`crate::scene::nearest_prior_spheres`]),
//!   which on a 3-sphere scene are floor36's canonical features.
//! - [`Family::Files`]: scenes a user brings as scene files ([`crate::scenedir`]: a directory
//!   with `train/`, `val/` and `test/` folders), any sphere and emitter count. It has no
//!   generator: its datasets are made from the files and its scene ids are the files' ids.
//!
//! Invariants: a scene is a pure function of `(family, id)`; families draw from streams keyed
//! by their own generator version, so scene `k` of one family shares nothing random with
//! scene `k` of another except by design (Varied reuses floor36's lighting code, not its
//! draws); split ranges are disjoint within a family ([`crate::SplitPlan`]).

use crate::oracle::Sphere;
use crate::rng::{SceneRng, Stream};
use crate::scene::{self, SPHERES, Scene};

/// Most spheres a [`Family::Varied`] scene has.
pub const VARIED_MAX_SPHERES: usize = 12;

/// A scene generator (a closed set: each one's files and checkpoints name it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// The paper's family: 3 spheres, 36 emitters, the 32 x 64 floor grid.
    #[default]
    Floor36,
    /// floor36's floor and lights with 1-12 spheres (radii scaled by sqrt(3/n)).
    Varied,
    /// Scene files a user brings (no generator; datasets are made from the files).
    Files,
}

impl Family {
    pub const ALL: [Family; 3] = [Family::Floor36, Family::Varied, Family::Files];

    /// The name files carry (`family` metadata, file names).
    pub fn name(self) -> &'static str {
        match self {
            Family::Floor36 => scene::FAMILY,
            Family::Varied => "varied",
            Family::Files => "files",
        }
    }

    /// The generator version files carry; it also keys the family's random streams.
    pub fn generator_version(self) -> &'static str {
        match self {
            Family::Floor36 => scene::GENERATOR_VERSION,
            Family::Varied => "varied/v1",
            // Keys the label draws of a file scene by its id, as a generator version would.
            Family::Files => "files/v1",
        }
    }

    pub fn is_floor36(&self) -> bool {
        *self == Family::Floor36
    }

    /// Whether [`Family::generate`] makes scenes (every family but [`Family::Files`]).
    pub fn has_generator(self) -> bool {
        self != Family::Files
    }

    /// The family's scene `id`; None for [`Family::Files`], which has no generator.
    pub fn generate(self, id: u32) -> Option<Scene> {
        Some(match self {
            Family::Floor36 => Scene::generate(id),
            Family::Varied => {
                let tag = format!("{}/scene/{id}", self.generator_version());
                let mut rng = SceneRng::new(&tag, Stream::Spheres);
                let n = 1 + rng.below(VARIED_MAX_SPHERES as u64) as usize;
                varied_scene(id, &tag, n, &mut rng)
            }
            Family::Files => return None,
        })
    }

    /// Scene `id` of the varied family's generator with exactly `n` spheres (the ablation's
    /// fixed-count test scenes; keyed by `n`, so each count has its own scenes).
    pub fn varied_with_count(id: u32, n: usize) -> Scene {
        let tag = format!("{}/scene/{id}/spheres-{n}", Family::Varied.generator_version());
        varied_scene(id, &tag, n, &mut SceneRng::new(&tag, Stream::Spheres))
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| format!("unknown family {s:?} (known: {})", Family::ALL.map(Family::name).join(", ")))
    }
}

fn varied_scene(id: u32, tag: &str, n: usize, rng: &mut SceneRng) -> Scene {
    // sqrt, not a libm power: IEEE-exact, so scenes are bit-identical everywhere.
    let scale = (SPHERES as f64 / n.max(1) as f64).sqrt();
    let spheres: Vec<Sphere> = scene::place_spheres(rng, n, scale);
    Scene::lit(id, tag, spheres)
}
