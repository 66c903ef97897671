//! E1/E2 (paper §29.1): atlas persistence and a hidden material change.
//!
//! A 64 x 160 canonical atlas of scalar material responses `a` is seen through a 64 x 48
//! orthographic viewport. Each frame observes a random one-eighth of the visible cells as
//! `o = L a + e`, `e ~ N(0, 0.0144)`, with known lighting `L`; every method shares the masks and
//! the noise and runs the same per-cell Gaussian update (eq. 9, scalar) from the prior
//! `N(0.5, 0.09)`, and differs only in what it retains:
//!
//! - **frame**: nothing (the current frame's observations only);
//! - **screen**: perfect reprojection, but only cells visible in the immediately previous frame;
//! - **world**: every canonical cell's evidence, forever;
//! - **versioned**: world, plus an authoritative material-change event that resets the cells
//!   it names.
//!
//! Our camera path and texture (the paper prints neither): the 24 visit frames look at atlas
//! columns 0..48 under `L = 0.72`; 500 diversion frames ping-pong the viewport's first column
//! over 80..=112 (never overlapping the visit), still at 0.72; the 24 return frames look at
//! columns 0..48 again under `L = 1.18`. With `pan`, the visit instead pans the first column from
//! 0 to 23 (so the return's low columns were seen in only a few visit frames): the
//! thin-evidence variant. E2 changes the material of every cell in columns 0..80 to
//! `1 - a` at diversion frame 250, unseen by every method; only **versioned** is told. Errors
//! are the output (radiance `L a`) MSE over the viewport after each return frame's update.

use crate::Normal;

pub const ROWS: usize = 64;
pub const COLS: usize = 160;
pub const VIEW_COLS: usize = 48;
pub const NOISE_VAR: f64 = 0.0144;
pub const PRIOR_MEAN: f64 = 0.5;
pub const PRIOR_VAR: f64 = 0.09;
pub const LIGHT_AWAY: f64 = 0.72;
pub const LIGHT_RETURN: f64 = 1.18;
pub const VISIT: usize = 24;
pub const DIVERSION: usize = 500;
pub const RETURN: usize = 24;
pub const FRAMES: usize = VISIT + DIVERSION + RETURN;
pub const SEEDS: usize = 24;
/// Diversion frame at which E2's hidden change happens, and the columns it changes.
pub const CHANGE_FRAME: usize = VISIT + 250;
pub const CHANGED_COLS: usize = 80;
const DIVERSION_FIRST_COL: usize = 80;
const DIVERSION_SWEEP: usize = 32;

/// The fixed scene's material response: a smooth pattern plus an 8 x 8 checker, in [0.2, 0.8].
pub fn albedo(row: usize, col: usize) -> f64 {
    let (r, c) = (row as f64, col as f64);
    let smooth = 0.14 * (std::f64::consts::TAU * c / 20.0).sin() * (std::f64::consts::TAU * r / 16.0).sin();
    let checker = if (row / 8 + col / 8).is_multiple_of(2) { 0.09 } else { -0.09 };
    0.5 + smooth + checker
}

/// The material at `frame` in E1 (`changed = false`) or E2.
pub fn material(row: usize, col: usize, frame: usize, changed: bool) -> f64 {
    let a = albedo(row, col);
    if changed && frame >= CHANGE_FRAME && col < CHANGED_COLS { 1.0 - a } else { a }
}

/// The viewport's first atlas column and the known lighting at `frame`.
pub fn camera(frame: usize, pan: bool) -> (usize, f64) {
    if frame < VISIT {
        (if pan { frame } else { 0 }, LIGHT_AWAY)
    } else if frame < VISIT + DIVERSION {
        let k = (frame - VISIT) % (2 * DIVERSION_SWEEP);
        (DIVERSION_FIRST_COL + if k <= DIVERSION_SWEEP { k } else { 2 * DIVERSION_SWEEP - k }, LIGHT_AWAY)
    } else {
        (0, LIGHT_RETURN)
    }
}

/// What a method retains between frames (serde: its [`Method::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Frame,
    Screen,
    World,
    Versioned,
}

pub const METHODS: [Method; 4] = [Method::Frame, Method::Screen, Method::World, Method::Versioned];

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Frame => "frame",
            Method::Screen => "screen",
            Method::World => "world",
            Method::Versioned => "versioned",
        }
    }
}

/// Per-cell scalar information state (eq. 9): precision and information mean.
#[derive(Clone)]
struct Cells {
    lambda: Vec<f64>,
    eta: Vec<f64>,
}

impl Cells {
    fn prior() -> Self {
        Cells { lambda: vec![1.0 / PRIOR_VAR; ROWS * COLS], eta: vec![PRIOR_MEAN / PRIOR_VAR; ROWS * COLS] }
    }
    fn reset(&mut self, i: usize) {
        self.lambda[i] = 1.0 / PRIOR_VAR;
        self.eta[i] = PRIOR_MEAN / PRIOR_VAR;
    }
    fn observe(&mut self, i: usize, light: f64, o: f64) {
        self.lambda[i] += light * light / NOISE_VAR;
        self.eta[i] += light * o / NOISE_VAR;
    }
    fn mean(&self, i: usize) -> f64 {
        self.eta[i] / self.lambda[i]
    }
}

/// One seed's outcome: per method, the output MSE after each return frame.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Run {
    /// `return_mse[method][k]` for return frame `k`.
    pub return_mse: Vec<Vec<f64>>,
    /// Fraction of the first return viewport's cells that no frame had observed before.
    pub never_observed: f64,
}

/// The first return frame's images (row-major 64 x 48 radiance): the truth, then each method.
#[derive(Clone, Debug)]
pub struct Revisit {
    pub truth: Vec<f64>,
    pub estimates: Vec<Vec<f64>>,
}

fn visible(first_col: usize, i: usize) -> bool {
    let c = i % COLS;
    c >= first_col && c < first_col + VIEW_COLS
}

/// Simulate one noise seed of E1 (`changed = false`) or E2, every method on the same masks and
/// noise. Returns the per-frame errors and the first return frame's images.
pub fn simulate(seed: usize, changed: bool, pan: bool) -> (Run, Revisit) {
    // The masks and noise depend on the seed only, so E1 and E2 share them too.
    let mut rng = Normal::new(&format!("aureole/e1-e2/seed/{seed}"));
    let mut states = vec![Cells::prior(); METHODS.len()];
    let mut seen = vec![false; ROWS * COLS];
    let mut return_mse = vec![Vec::with_capacity(RETURN); METHODS.len()];
    let (mut never_observed, mut revisit) = (0.0, None);
    let view = ROWS * VIEW_COLS;
    let mut order: Vec<usize> = (0..view).collect();
    let mut prev_first = None;
    for frame in 0..FRAMES {
        let (first, light) = camera(frame, pan);
        let cell = |k: usize| (k / VIEW_COLS) * COLS + first + k % VIEW_COLS;
        for (m, s) in METHODS.iter().zip(states.iter_mut()) {
            match m {
                Method::Frame => (0..view).for_each(|k| s.reset(cell(k))),
                Method::Screen => {
                    (0..view).map(cell).filter(|&i| prev_first.is_none_or(|p| !visible(p, i))).for_each(|i| s.reset(i))
                }
                Method::Versioned if changed && frame == CHANGE_FRAME => {
                    (0..ROWS * COLS).filter(|i| i % COLS < CHANGED_COLS).for_each(|i| s.reset(i))
                }
                _ => {}
            }
        }
        if frame == VISIT + DIVERSION {
            never_observed = (0..view).filter(|&k| !seen[cell(k)]).count() as f64 / view as f64;
        }
        // A random one-eighth of the visible cells (partial Fisher-Yates on the viewport).
        for k in 0..view / 8 {
            let j = k + rng.uniforms().below((view - k) as u64) as usize;
            order.swap(k, j);
            let i = cell(order[k]);
            let o = light * material(i / COLS, i % COLS, frame, changed) + NOISE_VAR.sqrt() * rng.draw();
            states.iter_mut().for_each(|s| s.observe(i, light, o));
            seen[i] = true;
        }
        if frame >= VISIT + DIVERSION {
            let truth: Vec<f64> =
                (0..view).map(cell).map(|i| light * material(i / COLS, i % COLS, frame, changed)).collect();
            let estimates: Vec<Vec<f64>> =
                states.iter().map(|s| (0..view).map(|k| light * s.mean(cell(k))).collect()).collect();
            for (m, est) in estimates.iter().enumerate() {
                return_mse[m].push(est.iter().zip(&truth).map(|(e, t)| (e - t).powi(2)).sum::<f64>() / view as f64);
            }
            if revisit.is_none() {
                revisit = Some(Revisit { truth, estimates });
            }
        }
        prev_first = Some(first);
    }
    (Run { return_mse, never_observed }, revisit.expect("return frames exist"))
}

/// One (seed, method, return frame) record of E1/E2 (`records.csv`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AtlasRecord {
    pub seed: usize,
    pub method: Method,
    pub return_frame: usize,
    pub mse: f64,
}

/// One method's summary over seeds: mean and 95% seed-bootstrap interval, as
/// `(point, lo, hi)` (the published `summary.json`'s shape).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MethodSummary {
    pub method: Method,
    pub first_return: (f64, f64, f64),
    pub all_return: (f64, f64, f64),
}

/// E1's or E2's records and aggregates, from the runs of seeds `0..runs.len()`.
#[derive(Clone, Debug, PartialEq)]
pub struct AtlasSummary {
    pub records: Vec<AtlasRecord>,
    /// [`METHODS`] order.
    pub methods: Vec<MethodSummary>,
    /// World vs screen: `1 - mean(world) / mean(screen)` with its interval, on the first
    /// return frame and over all return frames.
    pub world_vs_screen_first_return: (f64, f64, f64),
    pub world_vs_screen_all_return: (f64, f64, f64),
    /// Mean over seeds of [`Run::never_observed`].
    pub never_observed: f64,
    /// `mean_return_mse[method][k]`: the mean over seeds of each method's MSE on return frame `k`.
    pub mean_return_mse: Vec<Vec<f64>>,
}

impl AtlasSummary {
    /// Aggregate `runs` (seed `s` at index `s`). Every interval resamples seeds
    /// ([`datagen::stats::RESAMPLES`]) keyed `aureole/{study}/bootstrap`.
    pub fn of(study: &str, runs: &[Run]) -> Self {
        use datagen::stats::{RESAMPLES, mean_interval, reduction_interval};
        let records = runs
            .iter()
            .enumerate()
            .flat_map(|(seed, run)| {
                METHODS.iter().enumerate().flat_map(move |(m, &method)| {
                    run.return_mse[m].iter().enumerate().map(move |(k, &mse)| AtlasRecord {
                        seed,
                        method,
                        return_frame: k,
                        mse,
                    })
                })
            })
            .collect();
        let per_seed = |m: usize, all: bool| -> Vec<f64> {
            runs.iter()
                .map(|r| {
                    if all {
                        r.return_mse[m].iter().sum::<f64>() / r.return_mse[m].len() as f64
                    } else {
                        r.return_mse[m][0]
                    }
                })
                .collect()
        };
        let tag = format!("aureole/{study}/bootstrap");
        let methods = METHODS
            .iter()
            .enumerate()
            .map(|(m, &method)| MethodSummary {
                method,
                first_return: mean_interval(&per_seed(m, false), RESAMPLES, &tag),
                all_return: mean_interval(&per_seed(m, true), RESAMPLES, &tag),
            })
            .collect();
        let at = |m: Method| METHODS.iter().position(|&x| x == m).expect("every method is listed");
        let (screen, world) = (at(Method::Screen), at(Method::World));
        let reduction = |all: bool| reduction_interval(&per_seed(world, all), &per_seed(screen, all), RESAMPLES, &tag);
        AtlasSummary {
            records,
            methods,
            world_vs_screen_first_return: reduction(false),
            world_vs_screen_all_return: reduction(true),
            never_observed: runs.iter().map(|r| r.never_observed).sum::<f64>() / runs.len() as f64,
            mean_return_mse: (0..METHODS.len())
                .map(|m| {
                    (0..RETURN)
                        .map(|k| runs.iter().map(|r| r.return_mse[m][k]).sum::<f64>() / runs.len() as f64)
                        .collect()
                })
                .collect(),
        }
    }

    /// Method `m`'s summary.
    pub fn method(&self, m: Method) -> &MethodSummary {
        self.methods.iter().find(|s| s.method == m).expect("every method is summarised")
    }
}
