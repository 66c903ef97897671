//! Estimators over certified support (§19.9 C1, C2, C5).
//!
//! Terms with a valid certificate are exact: their contribution is added as is and they leave
//! the sampling problem. The proposal is restricted to the unresolved complement and
//! renormalised (C1). Sequential elimination (C2) makes each queried term exact and removes it
//! from the support before the next draw; once the number of unresolved terms is at most the
//! budget, every one is traced and the output is the exact sum. That branch is decided by the
//! support size, never by observed values.

use crate::Rgb;
use crate::estimator::PhysicalQueries;

/// A receiver's terms split into exact (certified) ones and the unresolved rest, with the
/// frozen control and base proposal weights of the unresolved ones.
#[derive(Clone, Debug)]
pub struct Certified {
    /// Unoccluded contributions of all terms.
    pub b: Vec<Rgb>,
    /// `Some(v)` for certified terms.
    pub known: Vec<Option<bool>>,
    /// Control guesses `vhat` for unresolved terms (ignored for certified ones).
    pub vhat: Vec<f64>,
    /// Proposal weights (positive on every unresolved, contributing term).
    pub weights: Vec<f64>,
}

/// The outcome of one receiver's sequential batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Eliminated {
    pub estimate: Rgb,
    /// Terms traced, in order, with their visibility (to commit as new facts).
    pub traced: Vec<(usize, bool)>,
    /// True when every unresolved term was traced (exact output).
    pub exact: bool,
}

fn add(a: &mut Rgb, b: Rgb, w: f64) {
    (0..3).for_each(|c| a[c] += w * b[c]);
}

impl Certified {
    fn unresolved(&self) -> Vec<usize> {
        (0..self.b.len()).filter(|&j| self.known[j].is_none() && self.b[j].iter().any(|&x| x != 0.0)).collect()
    }

    /// C5: deterministic enclosure of the true radiance from the certified facts alone.
    pub fn enclosure(&self) -> (Rgb, Rgb) {
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for j in 0..self.b.len() {
            match self.known[j] {
                Some(v) => {
                    add(&mut lo, self.b[j], v as u8 as f64);
                    add(&mut hi, self.b[j], v as u8 as f64);
                }
                None => add(&mut hi, self.b[j], 1.0),
            }
        }
        (lo, hi)
    }

    /// C2 with `n` draws from uniforms `us` (one per draw, common random numbers).
    pub fn sequential(&self, us: &[f64], oracle: &mut impl PhysicalQueries) -> Eliminated {
        let n = us.len();
        let mut open = self.unresolved();
        let mut known = self.known.clone();
        let mut traced = Vec::new();
        if open.len() <= n {
            // Support size alone decides: trace everything left, output the exact sum.
            for &j in &open {
                let v = oracle.query(j);
                known[j] = Some(v);
                traced.push((j, v));
            }
            let estimate = (0..self.b.len()).fold([0.0; 3], |mut acc, j| {
                add(&mut acc, self.b[j], known[j].map_or(0.0, |v| v as u8 as f64));
                acc
            });
            return Eliminated { estimate, traced, exact: true };
        }
        let mut estimate = [0.0; 3];
        for &u in us {
            // Control: exact where known, b * vhat elsewhere; proposal restricted to `open`.
            let mut y = [0.0; 3];
            for j in 0..self.b.len() {
                add(&mut y, self.b[j], known[j].map_or(self.vhat[j], |v| v as u8 as f64));
            }
            let total: f64 = open.iter().map(|&j| self.weights[j]).sum();
            let mut acc = 0.0;
            let mut pick = *open.last().expect("open is non-empty");
            for &j in &open {
                acc += self.weights[j] / total;
                if u < acc {
                    pick = j;
                    break;
                }
            }
            let q = self.weights[pick] / total;
            let v = oracle.query(pick);
            add(&mut y, self.b[pick], (v as u8 as f64 - self.vhat[pick]) / q);
            add(&mut estimate, y, 1.0 / n as f64);
            known[pick] = Some(v);
            traced.push((pick, v));
            open.retain(|&j| j != pick);
        }
        Eliminated { estimate, traced, exact: false }
    }
}

/// Exact expected MSE (mean over channels) of [`Certified::sequential`] with two draws, given
/// the exact visibilities `truth`: `(V1 + E V2) / 4`, with `V1` the one-draw risk over the
/// unresolved terms and `E V2` the expected risk of the second draw after the first term became
/// exact, both in centred form (the C2 two-sample audit, enumerated over the first draw).
pub fn two_draw_risk(c: &Certified, truth: &[bool]) -> f64 {
    let open = c.unresolved();
    if open.len() <= 2 {
        return 0.0;
    }
    let r = |j: usize, ch: usize| c.b[j][ch] * (truth[j] as u8 as f64 - c.vhat[j]);
    let total: f64 = open.iter().map(|&j| c.weights[j]).sum();
    let q = |j: usize| c.weights[j] / total;
    let one_draw = |set: &[usize], mass: f64, ch: usize| -> f64 {
        let rs: f64 = set.iter().map(|&j| r(j, ch)).sum();
        set.iter().map(|&j| (q(j) / mass) * (r(j, ch) / (q(j) / mass) - rs).powi(2)).sum()
    };
    let mut out = 0.0;
    for ch in 0..3 {
        let v1 = one_draw(&open, 1.0, ch);
        let ev2: f64 = open
            .iter()
            .map(|&j| {
                let rest: Vec<usize> = open.iter().copied().filter(|&k| k != j).collect();
                q(j) * one_draw(&rest, 1.0 - q(j), ch)
            })
            .sum();
        out += (v1 + ev2) / 4.0;
    }
    out / 3.0
}
