//! The camera schedule shared by E8 and E9 (PROTOCOL §3) and the scene changes it carries.

use datagen::Scene;
use datagen::rng::{SceneRng, Stream};
use datagen::scene::{COLS, ROWS};

/// Phases of the E8/E9 schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Cold,
    Warm,
    Revisit,
    Relight,
    HiddenChange,
}

impl Phase {
    pub const ALL: [Phase; 5] = [Phase::Cold, Phase::Warm, Phase::Revisit, Phase::Relight, Phase::HiddenChange];
    pub fn name(self) -> &'static str {
        match self {
            Phase::Cold => "cold",
            Phase::Warm => "warm",
            Phase::Revisit => "revisit",
            Phase::Relight => "relight",
            Phase::HiddenChange => "hidden_change",
        }
    }
}

/// One rendered frame of the schedule.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub index: usize,
    pub phase: Phase,
    /// Viewport column offset `k`: receivers rows 8-23, columns k..k+19.
    pub column: usize,
    /// First frame of its phase.
    pub first_of_phase: bool,
    /// A 500-tick gap without observations precedes this frame.
    pub after_gap: bool,
}

pub const VIEW_ROWS: std::ops::Range<usize> = 8..24;
pub const VIEW_COLS: usize = 20;

/// E8/E9: cold 4 (k = 0), warm 16 (k = 0, 2, ..., 30), 500-tick gap, revisit 8, relight 8,
/// hidden change 8 (k = 0, 2, ..., 14): 44 frames.
pub fn e8_schedule() -> Vec<Frame> {
    let mut out = Vec::new();
    let mut push = |phase, cols: Vec<usize>, after_gap| {
        for (n, column) in cols.into_iter().enumerate() {
            out.push(Frame { index: out.len(), phase, column, first_of_phase: n == 0, after_gap: after_gap && n == 0 });
        }
    };
    push(Phase::Cold, vec![0; 4], false);
    push(Phase::Warm, (0..16).map(|k| 2 * k).collect(), false);
    push(Phase::Revisit, (0..8).map(|k| 2 * k).collect(), true);
    push(Phase::Relight, (0..8).map(|k| 2 * k).collect(), false);
    push(Phase::HiddenChange, (0..8).map(|k| 2 * k).collect(), false);
    out
}

/// Receivers of the viewport at column offset `k`.
pub fn viewport(k: usize) -> Vec<usize> {
    assert!(k + VIEW_COLS <= COLS && VIEW_ROWS.end <= ROWS);
    VIEW_ROWS.flat_map(|r| (k..k + VIEW_COLS).map(move |c| r * COLS + c)).collect()
}

/// Relight (engine-known): every emitter intensity x U(0.5, 2.0) and an albedo hue shift
/// (each channel mixed 70/30 with the next), visibility unchanged.
pub fn relight(scene: &mut Scene) {
    let mut rng = SceneRng::new(&format!("{}/scene/{}", datagen::scene::GENERATOR_VERSION, scene.id), Stream::Relight);
    for e in &mut scene.emitters {
        let k = rng.range(0.5, 2.0);
        e.intensity = e.intensity.map(|v| v * k);
    }
    for a in &mut scene.albedo {
        *a = [0.7 * a[0] + 0.3 * a[1], 0.7 * a[1] + 0.3 * a[2], 0.7 * a[2] + 0.3 * a[0]];
    }
}

/// The unannounced change: every sphere centre moves by a random vector of length
/// U(0.3, 0.6) (direction uniform on the sphere; a move that would sink a sphere into the floor
/// has its vertical component flipped).
pub fn hidden_change(scene: &mut Scene) {
    let mut rng = SceneRng::new(&format!("{}/scene/{}", datagen::scene::GENERATOR_VERSION, scene.id), Stream::Motion);
    for s in &mut scene.spheres {
        let mut d = rng.unit_vector() * rng.range(0.3, 0.6);
        if s.center.z + d.z < s.radius {
            d.z = -d.z;
        }
        s.center += d;
    }
}
