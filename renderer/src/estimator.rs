//! The per-receiver estimator behind the fixed correction boundary (paper §19.4, P11/R1).
//!
//! For one receiver, a control `h_j` (RGB, per term) and a full-support proposal `q_j` are
//! **frozen** in a [`Frozen`] before any draw. Term indices are then drawn from `q` by inverse
//! CDF of caller-supplied uniforms (common random numbers across methods); only those terms are
//! traced, through a [`PhysicalQueries`] that pays for each query; and the output is
//!
//! `Y = H + (1/n) Σ_k (f_{J_k} - h_{J_k}) / q_{J_k}`,  `H = Σ_j h_j`   (R1)
//!
//! unbiased for `I = Σ_j f_j` whatever `h` is. The types enforce the contract:
//! - `Frozen` has no mutators, so the control cannot be refitted on its own batch
//!   ([`Frozen::refreeze`] consumes a problem to freeze the next one in its buffers: the old
//!   problem is gone, as if dropped);
//! - a [`Batch`] can only come from [`Frozen::sample`] (which queries) and is consumed by
//!   [`Frozen::correct`]; its observations are handed back for memory commits only after;
//! - construction refuses zero or non-finite proposal mass on any term with nonzero `b`
//!   (an unresolved term without support would make R1 biased); a receiver none of whose
//!   terms can contribute (all `b` and `h` zero) is exact at `Y = 0` and draws nothing;
//! - exact references never enter here: risk audits ([`crate::audit`]) take them separately.

use std::borrow::Cow;

use crate::Rgb;
use crate::elimination::contributes;

/// Why a frozen problem was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EstimatorError {
    /// A term that can contribute has no proposal mass.
    #[error("term {term} has nonzero contribution but proposal mass {mass}: every unresolved term needs support")]
    NoSupport { term: usize, mass: f64 },
    /// Controls, contributions or proposal weights are not finite.
    #[error("non-finite control or proposal at term {term}")]
    NonFinite { term: usize },
    /// No term can be drawn at all.
    #[error("empty proposal")]
    Empty,
}

/// The fresh physical answers an estimator may use: one exact visibility per query, paid for.
pub trait PhysicalQueries {
    /// Exact visibility of term `j` of the current receiver (a shadow ray).
    fn query(&mut self, j: usize) -> bool;
}

/// Control and proposal of one receiver, frozen before the draws they correct. `b` is borrowed
/// where the caller has a table of it (a frame's batch keeps every receiver's problem until
/// its audit, and copying `b` per receiver was an allocation and 864 bytes each).
#[derive(Clone, Debug)]
pub struct Frozen<'a> {
    b: Cow<'a, [Rgb]>,
    h: Vec<Rgb>,
    q: Vec<f64>,
    cdf: Vec<f64>,
    sum_h: Rgb,
}

/// One exact observation of a term: its index and visibility.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    pub term: usize,
    pub visible: bool,
}

/// Draws made from one [`Frozen`] problem; only [`Frozen::correct`] can read their values.
#[derive(Debug, Default)]
pub struct Batch {
    draws: Vec<Observation>,
}

impl Batch {
    /// The observations, for memory commits after the estimate was formed.
    pub fn observations(&self) -> &[Observation] {
        &self.draws
    }
}

impl<'a> Frozen<'a> {
    /// Freeze the control `h_j = b_j * vhat_j` (`vhat` in [0, 1], a fallible guess of
    /// visibility) and the proposal `q ∝ weights` over the receiver's terms. `b` are the
    /// engine's current unoccluded contributions.
    pub fn new(b: impl Into<Cow<'a, [Rgb]>>, vhat: &[f64], weights: &[f64]) -> Result<Self, EstimatorError> {
        let n = weights.len();
        Frozen::refill(b.into(), vhat, weights, Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n))
    }

    /// [`Frozen::new`] for the next receiver, in this problem's buffers: the same problem, bit
    /// for bit, without allocating (a frame freezes one problem per receiver, and allocating
    /// three vectors each was a large part of what kept a large frame's tiles from scaling
    /// across cores). `self` is consumed: the old problem, and any batch still to be corrected
    /// by it, are gone.
    #[inline(always)]
    pub fn refreeze<'b>(
        self,
        b: impl Into<Cow<'b, [Rgb]>>,
        vhat: &[f64],
        weights: &[f64],
    ) -> Result<Frozen<'b>, EstimatorError> {
        let Frozen { h, q, cdf, .. } = self;
        Frozen::refill(b.into(), vhat, weights, h, q, cdf)
    }

    /// [`Frozen::new`] in the given buffers (their contents are discarded).
    #[inline(always)]
    fn refill(
        b: Cow<'a, [Rgb]>,
        vhat: &[f64],
        weights: &[f64],
        mut h: Vec<Rgb>,
        mut q: Vec<f64>,
        mut cdf: Vec<f64>,
    ) -> Result<Self, EstimatorError> {
        h.clear();
        h.extend(b.iter().zip(vhat).map(|(b, &v)| b.map(|x| x * v)));
        q.clear();
        cdf.clear();
        Frozen::build(b, h, weights, q, cdf)
    }

    /// As [`Frozen::new`] with an arbitrary RGB control (adversarial controls included).
    pub fn with_control(b: impl Into<Cow<'a, [Rgb]>>, h: Vec<Rgb>, weights: &[f64]) -> Result<Self, EstimatorError> {
        let n = weights.len();
        Frozen::build(b.into(), h, weights, Vec::with_capacity(n), Vec::with_capacity(n))
    }

    /// The checks and the proposal of [`Frozen::with_control`], written into `q` and `cdf`
    /// (empty, with whatever capacity the caller has).
    #[inline(always)]
    fn build(
        b: Cow<'a, [Rgb]>,
        h: Vec<Rgb>,
        weights: &[f64],
        mut q: Vec<f64>,
        mut cdf: Vec<f64>,
    ) -> Result<Self, EstimatorError> {
        assert_eq!(b.len(), h.len(), "one control per term");
        assert_eq!(b.len(), weights.len(), "one proposal weight per term");
        let total: f64 = weights.iter().sum();
        if !total.is_finite() || total < 0.0 {
            return Err(EstimatorError::Empty);
        }
        if total == 0.0 {
            // A dark receiver (e.g. one facing away from every emitter): if no term can
            // contribute, `I = H = 0` exactly and nothing is drawn; a term that can contribute
            // without proposal mass is refused as below.
            return match (0..b.len()).find(|&j| b[j].iter().chain(&h[j]).any(|&x| x != 0.0)) {
                Some(term) => Err(EstimatorError::NoSupport { term, mass: 0.0 }),
                None if b.is_empty() => Err(EstimatorError::Empty),
                None => {
                    let n = b.len();
                    q.resize(n, 0.0);
                    cdf.resize(n, 0.0);
                    Ok(Frozen { b, h, q, cdf, sum_h: [0.0; 3] })
                }
            };
        }
        // Every term's tests folded into one flag, and the proposal written into place, in a
        // pass with no exit per term; the running sum of the cdf in a pass of its own, reading
        // the quotients back (the same values). Measured on the guard's batch, which freezes
        // one problem a receiver: the early exit per term and the division inside the sum's
        // chain cost more than the second pass (docs/trials/2026-12-24-guard-passes/). A
        // refused problem finds its first refused term again, in order ([`Frozen::refusal`]).
        // Each test is one expression of all its operands (`&`, `|`), not short-circuiting
        // iterators: the same verdicts without a branch per channel (the chained `any`s cost
        // the guard's batch 7% of its instructions).
        let finite = |c: &Rgb| c[0].is_finite() & c[1].is_finite() & c[2].is_finite();
        q.resize(weights.len(), 0.0);
        cdf.resize(weights.len(), 0.0);
        let mut refused = false;
        for (j, (&w, qj)) in weights.iter().zip(q.iter_mut()).enumerate() {
            // A term with b == 0 contributes exactly zero (never sampled, never stored); any
            // other term, resolved or not, must be reachable by the proposal.
            let needs_mass = contributes(b[j]) | contributes(h[j]);
            let ok = w.is_finite() & (w >= 0.0) & finite(&h[j]) & finite(&b[j]) & !(needs_mass & (w == 0.0));
            refused |= !ok;
            *qj = w / total;
        }
        if refused {
            return Err(Frozen::refusal(&b, &h, weights));
        }
        let mut acc = 0.0;
        for (&qj, cj) in q.iter().zip(cdf.iter_mut()) {
            acc += qj;
            *cj = acc;
        }
        let sum_h = h.iter().fold([0.0; 3], |s, x| [s[0] + x[0], s[1] + x[1], s[2] + x[2]]);
        Ok(Frozen { b, h, q, cdf, sum_h })
    }

    /// Why [`Frozen::build`] refuses a problem: the first term, in order, that fails its tests
    /// (a non-finite input before a missing mass).
    #[cold]
    #[inline(never)]
    fn refusal(b: &[Rgb], h: &[Rgb], weights: &[f64]) -> EstimatorError {
        let finite = |c: &Rgb| c.iter().all(|x| x.is_finite());
        for (j, &w) in weights.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0 && finite(&h[j]) && finite(&b[j])) {
                return EstimatorError::NonFinite { term: j };
            }
            if (contributes(b[j]) || contributes(h[j])) && w == 0.0 {
                return EstimatorError::NoSupport { term: j, mass: w };
            }
        }
        unreachable!("build refuses a problem only when some term fails its tests")
    }

    /// `H = Σ h_j`: the plug-in output of this control.
    pub fn control_sum(&self) -> Rgb {
        self.sum_h
    }
    pub fn proposal(&self) -> &[f64] {
        &self.q
    }
    pub fn control(&self) -> &[Rgb] {
        &self.h
    }
    pub fn contributions(&self) -> &[Rgb] {
        &self.b
    }

    /// The term a uniform `u ∈ [0, 1)` selects (inverse CDF; terms with q = 0 are never hit).
    pub fn term_for(&self, u: f64) -> usize {
        let k = self.cdf.partition_point(|&c| c <= u);
        // Rounding can leave the last cdf entry a hair below 1: fall back to the last term
        // with mass.
        let k = k.min(self.cdf.len() - 1);
        if self.q[k] > 0.0 { k } else { (0..=k).rev().find(|&j| self.q[j] > 0.0).expect("some mass") }
    }

    /// Draw one term per uniform and query its exact visibility (iid draws from the frozen q).
    /// A dark receiver (no proposal mass: no term can contribute) draws nothing.
    #[inline(always)]
    pub fn sample(&self, uniforms: &[f64], oracle: &mut impl PhysicalQueries) -> Batch {
        let mut batch = Batch::default();
        self.sample_into(uniforms, oracle, &mut batch);
        batch
    }

    /// [`Frozen::sample`] into a batch whose draws are discarded first (a frame's tile reuses
    /// one batch for every receiver instead of allocating its two draws each).
    #[inline(always)]
    pub fn sample_into(&self, uniforms: &[f64], oracle: &mut impl PhysicalQueries, batch: &mut Batch) {
        batch.draws.clear();
        if self.cdf.last().is_none_or(|&c| c == 0.0) {
            return;
        }
        batch.draws.extend(uniforms.iter().map(|&u| {
            let term = self.term_for(u);
            Observation { term, visible: oracle.query(term) }
        }));
    }

    /// R1: `H + mean_k (f_J - h_J) / q_J`, with `f_J = b_J v_J` from the batch's fresh queries.
    /// With an empty batch this is the plug-in `H`.
    #[inline(always)]
    pub fn correct(&self, batch: &Batch) -> Rgb {
        let mut y = self.sum_h;
        let n = batch.draws.len() as f64;
        for o in &batch.draws {
            let (b, h, q) = (self.b[o.term], self.h[o.term], self.q[o.term]);
            let v = o.visible as u8 as f64;
            for c in 0..3 {
                y[c] += (b[c] * v - h[c]) / (q * n);
            }
        }
        y
    }
}
