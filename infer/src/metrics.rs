//! Scoring probabilistic visibility predictions against exact 0/1 labels.

/// BCE, Brier, accuracy and reliability of predictions `p` for labels `y`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    pub rows: usize,
    /// Binary cross-entropy in nats, with `p` clamped to `[1e-7, 1 - 1e-7]`.
    pub bce: f64,
    pub brier: f64,
    /// Fraction with `(p > 0.5) == y`.
    pub accuracy: f64,
    /// Reliability bins of width 0.1: (mean predicted, observed frequency, count).
    pub reliability: Vec<(f64, f64, usize)>,
    /// Expected calibration error over those bins.
    pub ece: f64,
}

/// Score `p` against `y` (both one value per row).
pub fn score(p: &[f32], y: &[u8]) -> Scores {
    assert_eq!(p.len(), y.len(), "one prediction per label");
    let n = p.len().max(1) as f64;
    let (mut bce, mut brier, mut correct) = (0.0, 0.0, 0usize);
    let mut bins = vec![(0.0f64, 0.0f64, 0usize); 10];
    for (&p, &y) in p.iter().zip(y) {
        let (p, t) = (p as f64, y as f64);
        let pc = p.clamp(1e-7, 1.0 - 1e-7);
        bce -= t * pc.ln() + (1.0 - t) * (1.0 - pc).ln();
        brier += (p - t).powi(2);
        correct += ((p > 0.5) == (y == 1)) as usize;
        let b = &mut bins[((p * 10.0) as usize).min(9)];
        b.0 += p;
        b.1 += t;
        b.2 += 1;
    }
    let reliability: Vec<(f64, f64, usize)> =
        bins.iter().map(|&(sp, sy, c)| if c > 0 { (sp / c as f64, sy / c as f64, c) } else { (0.0, 0.0, 0) }).collect();
    let ece = reliability.iter().map(|&(mp, fy, c)| (c as f64 / n) * (mp - fy).abs()).sum();
    Scores { rows: p.len(), bce: bce / n, brier: brier / n, accuracy: correct as f64 / n, reliability, ece }
}
