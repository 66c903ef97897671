//! Evidence accounting: shared evidence (P7, §18.1), persistence and its process-noise floor
//! (P8, §18.2), the update-interval rule (eq. 21, §16) and the decorrelation of an added
//! channel before it is assimilated (§15, the model behind E6).

use nalgebra::{DMatrix, DVector};

use crate::BeliefError;

fn inverse_pd(m: &DMatrix<f64>, what: &'static str) -> Result<DMatrix<f64>, BeliefError> {
    Ok(nalgebra::Cholesky::new(m.clone()).ok_or(BeliefError::NotPositiveDefinite(what))?.inverse())
}

/// P7, eq. 23: the covariance from a common prior precision `Λ₀ ≻ 0` and the information
/// matrices of the chosen observation groups, `(Λ₀ + Σ_j 𝓘_j)⁻¹`. Shared inference passes
/// every group; a group-restricted estimator passes only its own.
pub fn pooled_covariance(lambda0: &DMatrix<f64>, groups: &[&DMatrix<f64>]) -> Result<DMatrix<f64>, BeliefError> {
    let n = lambda0.nrows();
    let mut lambda = lambda0.clone();
    for g in groups {
        if g.shape() != (n, n) {
            return Err(BeliefError::Shape(format!("information {:?} for a {n}-dimensional state", g.shape())));
        }
        lambda += *g;
    }
    inverse_pd(&lambda, "prior plus evidence precision")
}

fn positive(values: &[(&str, f64)]) -> Result<(), BeliefError> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        Some((name, v)) => Err(BeliefError::Parameter(format!("{name} = {v} must be positive and finite"))),
        None => Ok(()),
    }
}

/// P8, eq. 24: posterior variance of a static scalar after `n` independent observations,
/// `(1/p₀ + n/σ²)⁻¹`.
pub fn persistence_variance(p0: f64, sigma2: f64, n: u64) -> Result<f64, BeliefError> {
    positive(&[("p0", p0), ("sigma2", sigma2)])?;
    Ok(eq24(p0, sigma2, n))
}

fn eq24(p0: f64, sigma2: f64, n: u64) -> f64 {
    1.0 / (1.0 / p0 + n as f64 / sigma2)
}

/// P8: the fewest observations with `p_n ≤ ε`: `⌈σ² (1/ε - 1/p₀)⌉`, corrected against eq. 24
/// itself so floating-point rounding at an exact integer can neither over- nor under-count.
pub fn required_observations(p0: f64, sigma2: f64, eps: f64) -> Result<u64, BeliefError> {
    positive(&[("p0", p0), ("sigma2", sigma2), ("eps", eps)])?;
    let mut n = (sigma2 * (1.0 / eps - 1.0 / p0)).ceil().max(0.0) as u64;
    while eq24(p0, sigma2, n) > eps {
        n += 1;
    }
    while n > 0 && eq24(p0, sigma2, n - 1) <= eps {
        n -= 1;
    }
    Ok(n)
}

/// P8: observations still needed when `remembered` valid ones are kept: never below zero.
pub fn still_required(p0: f64, sigma2: f64, eps: f64, remembered: u64) -> Result<u64, BeliefError> {
    Ok(required_observations(p0, sigma2, eps)?.saturating_sub(remembered))
}

/// P8's floor: a random walk with per-step process variance `q`, unobserved for `gap` steps.
pub fn after_gap(p: f64, q: f64, gap: u64) -> Result<f64, BeliefError> {
    if !(p.is_finite() && p >= 0.0 && q.is_finite() && q >= 0.0) {
        return Err(BeliefError::Parameter(format!("variance {p} and process variance {q} must be non-negative")));
    }
    Ok(p + gap as f64 * q)
}

/// Eq. 21: a block whose stale risk grows as `tr(W P₀) + a α` with age `a`, refreshed every `Δ`
/// at cost `c`, traded at rate `λ` against risk.
#[derive(Clone, Copy, Debug)]
pub struct UpdateInterval {
    cost: f64,
    lambda: f64,
    /// `α = tr(W Q)`.
    alpha: f64,
}

impl UpdateInterval {
    /// Refuses non-positive cost or trade rate and negative `α`.
    pub fn new(cost: f64, lambda: f64, alpha: f64) -> Result<Self, BeliefError> {
        positive(&[("cost", cost), ("lambda", lambda)])?;
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(BeliefError::Parameter(format!("alpha = tr(WQ) = {alpha} must be non-negative")));
        }
        Ok(UpdateInterval { cost, lambda, alpha })
    }
    /// `α = tr(W Q)` of a task metric and a per-unit-time process covariance.
    pub fn alpha(w: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
        (w * q).trace()
    }
    /// `J(Δ) = c/Δ + λ α Δ / 2`.
    pub fn objective(&self, delta: f64) -> f64 {
        self.cost / delta + self.lambda * self.alpha * delta / 2.0
    }
    /// `Δ* = √(2c / (λ α))`; `None` when `α = 0` (periodic refresh has no benefit: rely on
    /// events).
    pub fn optimum(&self) -> Option<f64> {
        (self.alpha > 0.0).then(|| (2.0 * self.cost / (self.lambda * self.alpha)).sqrt())
    }
    /// The legal interval: a whole number of `tick`s between one tick and `deadline`. `J` is
    /// convex, so the best legal interval is one of the ticks bracketing `Δ*` (or a bound).
    pub fn legal_optimum(&self, tick: f64, deadline: f64) -> Result<Option<f64>, BeliefError> {
        positive(&[("tick", tick), ("deadline", deadline)])?;
        let Some(star) = self.optimum() else { return Ok(None) };
        let max_ticks = (deadline / tick).floor().max(1.0);
        let lo = (star / tick).floor().clamp(1.0, max_ticks);
        let hi = (star / tick).ceil().clamp(1.0, max_ticks);
        let (a, b) = (lo * tick, hi * tick);
        Ok(Some(if self.objective(a) <= self.objective(b) { a } else { b }))
    }
}

/// §15: an added channel `s = H_s x + ε_s` whose noise correlates with a base channel
/// `o = H_o x + ε_o` (`Cov(ε_s, ε_o) = R_so`). Returns the transformed channel
/// `(s', H_s', R_s')` with `s' = s - R_so R_oo⁻¹ o`, `H_s' = H_s - R_so R_oo⁻¹ H_o`,
/// `R_s' = R_ss - R_so R_oo⁻¹ R_os`, whose noise is independent of `ε_o`: updating the state
/// already conditioned on `o` with it is exact and counts nothing twice.
pub struct Decorrelated {
    pub s: DVector<f64>,
    pub h: DMatrix<f64>,
    pub r: DMatrix<f64>,
}

pub fn decorrelate(
    o: &DVector<f64>,
    h_o: &DMatrix<f64>,
    r_oo: &DMatrix<f64>,
    s: &DVector<f64>,
    h_s: &DMatrix<f64>,
    r_ss: &DMatrix<f64>,
    r_so: &DMatrix<f64>,
) -> Result<Decorrelated, BeliefError> {
    let (ko, ks) = (o.len(), s.len());
    if r_so.shape() != (ks, ko)
        || r_oo.shape() != (ko, ko)
        || r_ss.shape() != (ks, ks)
        || h_o.nrows() != ko
        || h_s.nrows() != ks
        || h_o.ncols() != h_s.ncols()
    {
        return Err(BeliefError::Shape("base and added channel shapes disagree".into()));
    }
    let g = r_so * inverse_pd(r_oo, "R_oo")?;
    Ok(Decorrelated { s: s - &g * o, h: h_s - &g * h_o, r: r_ss - &g * r_so.transpose() })
}
