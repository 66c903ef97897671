//! The camera schedules of E8/E9 and E10 (PROTOCOL §3) and the scene changes they carry.

use datagen::Scene;
use datagen::oracle::Sphere;
use datagen::rng::{SceneRng, Stream};
use datagen::scene::{COLS, ROWS};

/// Phases of the E8/E9 and E10 schedules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Cold,
    Warm,
    Revisit,
    Relight,
    HiddenChange,
    /// E10: announced smooth known paths, per-frame centre displacement <= 0.02.
    Smooth,
    /// E10: announced jump of every centre by U(0.6, 1.0) at the first frame, then static.
    Jump,
    /// E10: announced return to the pre-jump positions at the first frame, then static.
    Return,
    /// A user scene's frame whose announced geometry differs from the previous frame's
    /// (`aureole render` of a scene file with keyframes).
    Moving,
}

impl Phase {
    pub const E8: [Phase; 5] = [Phase::Cold, Phase::Warm, Phase::Revisit, Phase::Relight, Phase::HiddenChange];
    pub const E10: [Phase; 7] =
        [Phase::Cold, Phase::Warm, Phase::Revisit, Phase::Relight, Phase::Smooth, Phase::Jump, Phase::Return];
    pub fn name(self) -> &'static str {
        match self {
            Phase::Cold => "cold",
            Phase::Warm => "warm",
            Phase::Revisit => "revisit",
            Phase::Relight => "relight",
            Phase::HiddenChange => "hidden_change",
            Phase::Smooth => "smooth",
            Phase::Jump => "jump",
            Phase::Return => "return",
            Phase::Moving => "moving",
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
    /// Position within its phase (0 for the first frame).
    pub step: usize,
    /// A 500-tick gap without observations precedes this frame.
    pub after_gap: bool,
}

pub const VIEW_ROWS: std::ops::Range<usize> = 8..24;
pub const VIEW_COLS: usize = 20;

fn build(phases: &[(Phase, Vec<usize>, bool)]) -> Vec<Frame> {
    let mut out = Vec::new();
    for (phase, cols, after_gap) in phases {
        for (step, &column) in cols.iter().enumerate() {
            out.push(Frame {
                index: out.len(),
                phase: *phase,
                column,
                first_of_phase: step == 0,
                step,
                after_gap: *after_gap && step == 0,
            });
        }
    }
    out
}

/// Offsets 0, 2, ..., 2(n-1).
fn sweep(n: usize) -> Vec<usize> {
    (0..n).map(|k| 2 * k).collect()
}

/// E8/E9: cold 4 (k = 0), warm 16 (k = 0, 2, ..., 30), 500-tick gap, revisit 8, relight 8,
/// hidden change 8 (k = 0, 2, ..., 14): 44 frames.
pub fn unannounced_change_schedule() -> Vec<Frame> {
    build(&[
        (Phase::Cold, vec![0; 4], false),
        (Phase::Warm, sweep(16), false),
        (Phase::Revisit, sweep(8), true),
        (Phase::Relight, sweep(8), false),
        (Phase::HiddenChange, sweep(8), false),
    ])
}

/// E10: as E8/E9 up to relight, then smooth 16 (k = 0, ..., 30), jump 8 (k = 0, ..., 14) and
/// return 12 (k = 0, ..., 22): 72 frames. Every geometry change is announced.
pub fn announced_motion_schedule() -> Vec<Frame> {
    build(&[
        (Phase::Cold, vec![0; 4], false),
        (Phase::Warm, sweep(16), false),
        (Phase::Revisit, sweep(8), true),
        (Phase::Relight, sweep(8), false),
        (Phase::Smooth, sweep(16), false),
        (Phase::Jump, sweep(8), false),
        (Phase::Return, sweep(12), false),
    ])
}

/// E10's announced motion of one scene: a horizontal circular arc per sphere (radius
/// U(0.1, 0.3), per-frame chord U(0.01, 0.02), random phase and sense) during the smooth phase,
/// and one jump vector per sphere (length U(0.6, 1.0), uniform direction; a jump that would
/// sink a sphere into the floor has its vertical component flipped).
///
/// Arcs rather than straight lines make the path ledger (the sum of steps) exceed the
/// distance actually travelled, which is what separates the ledger rules.
#[derive(Clone, Debug)]
pub struct KnownMotion {
    arcs: Vec<(f64, f64, f64)>,
    jumps: Vec<glam::DVec3>,
}

/// Frames in E10's smooth phase.
pub const SMOOTH_FRAMES: usize = 16;

impl KnownMotion {
    pub fn of(scene: &Scene) -> Self {
        let mut rng = SceneRng::new(
            &format!("{}/scene/{}/e10-motion", datagen::scene::GENERATOR_VERSION, scene.id),
            Stream::Motion,
        );
        let arcs = scene
            .spheres
            .iter()
            .map(|_| {
                let radius = rng.range(0.1, 0.3);
                let chord = rng.range(0.01, 0.02);
                let sense = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                (radius, rng.range(0.0, std::f64::consts::TAU), sense * 2.0 * (chord / (2.0 * radius)).asin())
            })
            .collect();
        let jumps = scene.spheres.iter().map(|_| rng.unit_vector() * rng.range(0.6, 1.0)).collect();
        KnownMotion { arcs, jumps }
    }

    /// Sphere geometry after `steps` smooth-phase frames (0 = the initial geometry).
    fn smooth(&self, initial: &[Sphere], steps: usize) -> Vec<Sphere> {
        initial
            .iter()
            .zip(&self.arcs)
            .map(|(s, &(rho, phi, omega))| {
                let a = phi + omega * steps as f64;
                let d = glam::DVec3::new(rho * (a.cos() - phi.cos()), rho * (a.sin() - phi.sin()), 0.0);
                Sphere { center: s.center + d, ..*s }
            })
            .collect()
    }

    /// The announced geometry of E10 frame `f`, from the scene's initial spheres.
    pub fn spheres(&self, initial: &[Sphere], f: &Frame) -> Vec<Sphere> {
        match f.phase {
            Phase::Smooth => self.smooth(initial, f.step + 1),
            Phase::Jump => self
                .smooth(initial, SMOOTH_FRAMES)
                .into_iter()
                .zip(&self.jumps)
                .map(|(s, &j)| {
                    let j = if s.center.z + j.z < s.radius { glam::DVec3::new(j.x, j.y, -j.z) } else { j };
                    Sphere { center: s.center + j, ..s }
                })
                .collect(),
            Phase::Return => self.smooth(initial, SMOOTH_FRAMES),
            _ => initial.to_vec(),
        }
    }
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
