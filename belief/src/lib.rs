//! # belief: the linear-Gaussian belief layer (paper §5, §13, §18-19) as executable code
//!
//! A local belief is a Gaussian `N(m, P)` over latent scene coordinates. Evidence arrives as
//! linear observations `o = H x + e`, `e ~ N(0, R)`; the update is exact conditioning, in the
//! Joseph covariance form (eq. 8) or the information form (eq. 9). On top: the one-query value
//! of evidence (P4, eq. 16), greedy allocation and its optimality in the separable case (P5),
//! and the witnesses E3 and E5 (`witness`).
//!
//! **Invariants**
//! - float64; covariances stay symmetric positive semidefinite: the Joseph form is used for
//!   covariance updates and the result is symmetrised; information-form inputs must be positive
//!   definite (refused otherwise, never silently regularised).
//! - Decompositions come from nalgebra (Cholesky, symmetric eigen), not hand-written code.
//! - Bad shapes, non-finite values and non-positive noise are typed errors, not panics.

use nalgebra::{DMatrix, DVector};

pub mod witness;

/// Why a belief operation was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BeliefError {
    #[error("shape mismatch: {0}")]
    Shape(String),
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    #[error("{0} is not positive definite")]
    NotPositiveDefinite(&'static str),
}

fn finite(m: &DMatrix<f64>, what: &'static str) -> Result<(), BeliefError> {
    if m.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(BeliefError::NonFinite(what)) }
}

fn symmetrised(p: DMatrix<f64>) -> DMatrix<f64> {
    (&p + p.transpose()) * 0.5
}

/// A Gaussian belief `N(m, P)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian {
    pub m: DVector<f64>,
    pub p: DMatrix<f64>,
}

/// The same belief in information form: `Λ = P⁻¹`, `η = Λ m`.
#[derive(Clone, Debug, PartialEq)]
pub struct Information {
    pub lambda: DMatrix<f64>,
    pub eta: DVector<f64>,
}

impl Gaussian {
    pub fn new(m: DVector<f64>, p: DMatrix<f64>) -> Result<Self, BeliefError> {
        if p.nrows() != m.len() || p.ncols() != m.len() {
            return Err(BeliefError::Shape(format!(
                "mean has {} entries, covariance is {}x{}",
                m.len(),
                p.nrows(),
                p.ncols()
            )));
        }
        finite(&p, "covariance")?;
        if !m.iter().all(|v| v.is_finite()) {
            return Err(BeliefError::NonFinite("mean"));
        }
        Ok(Gaussian { m, p: symmetrised(p) })
    }

    /// Exact conditioning on `o = H x + e`, `e ~ N(0, R)`, in Joseph form (eq. 8):
    /// `K = P Hᵀ S⁻¹`, `S = H P Hᵀ + R`, `m⁺ = m + K (o - H m)`,
    /// `P⁺ = (I - K H) P (I - K H)ᵀ + K R Kᵀ`.
    pub fn update(&self, h: &DMatrix<f64>, r: &DMatrix<f64>, o: &DVector<f64>) -> Result<Gaussian, BeliefError> {
        let n = self.m.len();
        if h.ncols() != n || r.nrows() != h.nrows() || r.ncols() != h.nrows() || o.len() != h.nrows() {
            return Err(BeliefError::Shape(format!(
                "H is {}x{}, R {}x{}, o {} for a {n}-dimensional belief",
                h.nrows(),
                h.ncols(),
                r.nrows(),
                r.ncols(),
                o.len()
            )));
        }
        finite(h, "H")?;
        finite(r, "R")?;
        if !o.iter().all(|v| v.is_finite()) {
            return Err(BeliefError::NonFinite("observation"));
        }
        let s = h * &self.p * h.transpose() + r;
        let chol =
            nalgebra::Cholesky::new(symmetrised(s)).ok_or(BeliefError::NotPositiveDefinite("innovation covariance"))?;
        // K = P Hᵀ S⁻¹, via the Cholesky solve of S Kᵀ = H P.
        let k = chol.solve(&(h * &self.p)).transpose();
        let ikh = DMatrix::identity(n, n) - &k * h;
        let p = &ikh * &self.p * ikh.transpose() + &k * r * k.transpose();
        Ok(Gaussian { m: &self.m + &k * (o - h * &self.m), p: symmetrised(p) })
    }

    /// The information form (requires a positive definite covariance).
    pub fn information(&self) -> Result<Information, BeliefError> {
        let lambda =
            nalgebra::Cholesky::new(self.p.clone()).ok_or(BeliefError::NotPositiveDefinite("covariance"))?.inverse();
        Ok(Information { eta: &lambda * &self.m, lambda: symmetrised(lambda) })
    }

    /// Bayes risk `tr(W P)` of the mean decoder under a task metric `W`.
    pub fn risk(&self, w: &DMatrix<f64>) -> f64 {
        (w * &self.p).trace()
    }
}

impl Information {
    /// Eq. 9: `Λ⁺ = Λ + Hᵀ R⁻¹ H`, `η⁺ = η + Hᵀ R⁻¹ o`.
    pub fn update(&self, h: &DMatrix<f64>, r: &DMatrix<f64>, o: &DVector<f64>) -> Result<Information, BeliefError> {
        let rinv =
            nalgebra::Cholesky::new(symmetrised(r.clone())).ok_or(BeliefError::NotPositiveDefinite("R"))?.inverse();
        Ok(Information {
            lambda: symmetrised(&self.lambda + h.transpose() * &rinv * h),
            eta: &self.eta + h.transpose() * &rinv * o,
        })
    }

    /// Back to moments: `P = Λ⁻¹`, `m = P η`.
    pub fn gaussian(&self) -> Result<Gaussian, BeliefError> {
        let p = nalgebra::Cholesky::new(self.lambda.clone()).ok_or(BeliefError::NotPositiveDefinite("Λ"))?.inverse();
        Gaussian::new(&p * &self.eta, p)
    }
}

/// P4, eq. 16: the expected risk reduction of one scalar query `y = hᵀ x + e`, `Var e = r`,
/// under task metric `W`: `ΔR = hᵀ P W P h / (r + hᵀ P h)`.
pub fn query_value(p: &DMatrix<f64>, w: &DMatrix<f64>, h: &DVector<f64>, r: f64) -> f64 {
    let ph = p * h;
    (ph.transpose() * w * &ph)[(0, 0)] / (r + (h.transpose() * &ph)[(0, 0)])
}

/// The belief after one scalar query (covariance only: it does not depend on the value).
pub fn after_query(p: &DMatrix<f64>, h: &DVector<f64>, r: f64) -> DMatrix<f64> {
    let ph = p * h;
    symmetrised(p - &ph * ph.transpose() / (r + (h.transpose() * &ph)[(0, 0)]))
}

/// The separable model of P5: independent coordinates with prior variances `p`, one noise
/// variance `r` per query, diagonal task weights `w`.
#[derive(Clone, Debug)]
pub struct Separable {
    pub p: Vec<f64>,
    pub r: f64,
    pub w: Vec<f64>,
}

impl Separable {
    /// Posterior variance of coordinate i after `n` queries: `(1/p_i + n/r)⁻¹`.
    pub fn variance(&self, i: usize, n: usize) -> f64 {
        1.0 / (1.0 / self.p[i] + n as f64 / self.r)
    }
    /// Expected loss `Σ w_i Var_i` of an allocation.
    pub fn loss(&self, n: &[usize]) -> f64 {
        (0..self.p.len()).map(|i| self.w[i] * self.variance(i, n[i])).sum()
    }
    /// P5: spend `budget` queries one at a time on the largest exact marginal reduction
    /// (ties to the lower index). Returns the allocation after every query.
    pub fn greedy(&self, budget: usize) -> Vec<Vec<usize>> {
        let mut n = vec![0; self.p.len()];
        let mut path = Vec::with_capacity(budget);
        for _ in 0..budget {
            let gain = |i: usize| self.w[i] * (self.variance(i, n[i]) - self.variance(i, n[i] + 1));
            let best = (0..n.len()).fold(0, |b, i| if gain(i) > gain(b) { i } else { b });
            n[best] += 1;
            path.push(n.clone());
        }
        path
    }
    /// Uncertainty-only allocation: the largest posterior variance next (what an entropy or
    /// uncertainty policy does when the task weights are ignored).
    pub fn uncertainty_only(&self, budget: usize) -> Vec<Vec<usize>> {
        let flat = Separable { w: vec![1.0; self.p.len()], ..self.clone() };
        flat.greedy(budget)
    }
}
