//! Scene-bootstrap intervals (PROTOCOL §6): resample whole scenes (with their replicates),
//! 10,000 resamples, fixed seed; a reduction of A vs B is `1 - mean(A) / mean(B)`.

use crate::rng::{SceneRng, Stream};

/// PROTOCOL §6's resample count: every study interval uses it (one place to read it from).
pub const RESAMPLES: usize = 10_000;

/// A point estimate with its 95% scene-bootstrap interval (what typed study summaries carry).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    pub point: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// [`mean_interval`] with [`RESAMPLES`] resamples.
    pub fn mean(a: &[f64], seed: &str) -> Self {
        let (point, lo, hi) = mean_interval(a, RESAMPLES, seed);
        Interval { point, lo, hi }
    }
    /// [`reduction_interval`] with [`RESAMPLES`] resamples.
    pub fn reduction(a: &[f64], b: &[f64], seed: &str) -> Self {
        let (point, lo, hi) = reduction_interval(a, b, RESAMPLES, seed);
        Interval { point, lo, hi }
    }
}

/// Per-scene means of the values `value` selects (None: record not selected), in `scenes`
/// order: the unit the scene bootstrap resamples.
pub fn scene_means<R>(
    scenes: &[u32],
    records: &[R],
    scene: impl Fn(&R) -> u32,
    value: impl Fn(&R) -> Option<f64>,
) -> Vec<f64> {
    scenes
        .iter()
        .map(|&s| {
            let v: Vec<f64> = records.iter().filter(|r| scene(r) == s).filter_map(&value).collect();
            v.iter().sum::<f64>() / v.len() as f64
        })
        .collect()
}

/// The mean of per-scene means (a table's point value).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Mean of per-scene values and its 95% percentile scene-bootstrap interval.
pub fn mean_interval(a: &[f64], resamples: usize, seed: &str) -> (f64, f64, f64) {
    bootstrap(a, a, resamples, seed, |sa, _, n| sa / n as f64)
}

/// Point estimate and 95% percentile interval of `1 - mean(a)/mean(b)` over paired per-scene
/// means `a[s]`, `b[s]`.
pub fn reduction_interval(a: &[f64], b: &[f64], resamples: usize, seed: &str) -> (f64, f64, f64) {
    bootstrap(a, b, resamples, seed, |sa, sb, _| 1.0 - sa / sb)
}

/// Resample scene indices; `stat(sum_a, sum_b, n)` of each resample; point estimate on the
/// original sample and the 2.5% / 97.5% percentiles.
fn bootstrap(
    a: &[f64],
    b: &[f64],
    resamples: usize,
    seed: &str,
    stat: impl Fn(f64, f64, usize) -> f64,
) -> (f64, f64, f64) {
    assert_eq!(a.len(), b.len());
    let n = a.len();
    let point = stat(a.iter().sum(), b.iter().sum(), n);
    let mut rng = SceneRng::new(seed, Stream::Labels);
    let mut r: Vec<f64> = (0..resamples)
        .map(|_| {
            let (mut sa, mut sb) = (0.0, 0.0);
            for _ in 0..n {
                let s = rng.below(n as u64) as usize;
                sa += a[s];
                sb += b[s];
            }
            stat(sa, sb, n)
        })
        .collect();
    r.sort_by(f64::total_cmp);
    let q = |p: f64| r[((p * (resamples - 1) as f64).round() as usize).min(resamples - 1)];
    (point, q(0.025), q(0.975))
}
