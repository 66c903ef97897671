//! # belief: the linear-Gaussian belief layer (paper §5, §13, §18-19) as executable code
//!
//! A local belief is a Gaussian `N(m, P)` over latent scene coordinates. Evidence arrives as
//! linear observations `o = H x + e`, `e ~ N(0, R)`; the update is exact conditioning, in the
//! Joseph covariance form (eq. 8) or the information form (eq. 9). On top:
//!
//! | module | results |
//! |---|---|
//! | here | eq. 8-9 (predict, Joseph and information updates), P4's query value (eq. 16), P5's separable allocation |
//! | [`predictive`] | P1: the coarsest predictive quotient of a finite controlled hidden-state model |
//! | [`closure`] | P2: the linear query-closure quotient (iterated span of output and query rows) |
//! | [`optics`] | P6: the realizable area-mixture family of passive reciprocal operators |
//! | [`evidence`] | P7 shared evidence, P8 persistence and its process-noise floor, eq. 21 update interval, §15 decorrelation of an added channel |
//! | [`coding`] | P9: task-weighted rank-r transform coding |
//! | [`contraction`] | P10: bounded propagation of memory error |
//! | [`residual`] | P12: the residual-risk metric R4, its future form R5 (R6 is [`query_value`] with it) |
//! | [`witness`], [`atlas`] | the witnesses E1-E6 |
//!
//! **Invariants**
//! - float64; covariances stay symmetric positive semidefinite: the Joseph form is used for
//!   covariance updates and the result is symmetrised; information-form inputs must be positive
//!   definite (refused otherwise, never silently regularised).
//! - Decompositions come from nalgebra (Cholesky, symmetric eigen, SVD, QR), not hand-written
//!   code; rank decisions (the quotients' spans) use one relative singular-value tolerance.
//! - Bad shapes, non-finite values, non-positive noise, non-stochastic rows and weights
//!   outside their domain are typed errors, not panics; bounds that need a contraction refuse
//!   `ρ ≥ 1` rather than return a meaningless number.
//! - Every Monte Carlo draw comes from a named, platform-independent stream ([`Normal`]), so
//!   the witnesses are the same bytes on every machine.

use nalgebra::{DMatrix, DVector};

pub mod atlas;
pub mod closure;
pub mod coding;
pub mod contraction;
pub mod evidence;
pub mod optics;
pub mod predictive;
pub mod residual;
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
    #[error("invalid parameter: {0}")]
    Parameter(String),
}

fn finite(m: &DMatrix<f64>, what: &'static str) -> Result<(), BeliefError> {
    if m.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(BeliefError::NonFinite(what)) }
}

fn symmetrised(p: DMatrix<f64>) -> DMatrix<f64> {
    (&p + p.transpose()) * 0.5
}

/// The symmetric square root of a symmetric positive semidefinite matrix (negative rounding
/// noise in its eigenvalues clamps to zero).
pub fn sqrt_psd(s: &DMatrix<f64>) -> DMatrix<f64> {
    let e = symmetrised(s.clone()).symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
    symmetrised(&e.eigenvectors * d * e.eigenvectors.transpose())
}

/// An orthonormal basis (columns) of the column span of `m`: left singular vectors whose
/// singular value exceeds `tol * max(1, σ_max)`.
pub fn orthonormal_span(m: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    if m.ncols() == 0 {
        return DMatrix::zeros(m.nrows(), 0);
    }
    let svd = m.clone().svd(true, false);
    let u = svd.u.expect("requested");
    let cut = tol * svd.singular_values.max().max(1.0);
    let keep: Vec<usize> = (0..svd.singular_values.len()).filter(|&i| svd.singular_values[i] > cut).collect();
    DMatrix::from_fn(m.nrows(), keep.len(), |r, c| u[(r, keep[c])])
}

/// The smallest subspace containing the columns of `generators` and invariant under every map
/// in `maps` (P1's test span and P2's query closure are both this): the span is enlarged by the
/// image of every map until its dimension stops growing, which takes at most `n` rounds.
/// Returns an orthonormal basis as columns.
pub fn invariant_span(generators: &DMatrix<f64>, maps: &[DMatrix<f64>], tol: f64) -> DMatrix<f64> {
    let mut basis = orthonormal_span(generators, tol);
    loop {
        let mut cols = vec![basis.clone()];
        cols.extend(maps.iter().map(|a| a * &basis));
        let stacked = DMatrix::from_columns(
            &cols.iter().flat_map(|m| m.column_iter().map(|c| c.into_owned())).collect::<Vec<_>>(),
        );
        let next = orthonormal_span(&stacked, tol);
        if next.ncols() == basis.ncols() {
            return basis;
        }
        basis = next;
    }
}

/// Standard normal draws (Box-Muller) on the platform-independent uniforms of
/// [`datagen::rng::SceneRng`], so every Monte Carlo witness is the same on every machine.
pub struct Normal(datagen::rng::SceneRng);

impl Normal {
    pub fn new(tag: &str) -> Self {
        Normal(datagen::rng::SceneRng::new(tag, datagen::rng::Stream::Labels))
    }
    pub fn draw(&mut self) -> f64 {
        let (u1, u2) = (self.0.uniform().max(f64::MIN_POSITIVE), self.0.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
    /// A draw from `N(m, S)` through the symmetric root `s_half = S^{1/2}`.
    pub fn gaussian(&mut self, m: &DVector<f64>, s_half: &DMatrix<f64>) -> DVector<f64> {
        let z = DVector::from_fn(m.len(), |_, _| self.draw());
        m + s_half * z
    }
    /// The underlying uniform stream (for masks and other discrete draws).
    pub fn uniforms(&mut self) -> &mut datagen::rng::SceneRng {
        &mut self.0
    }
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

    /// The prediction step of eq. 8: `m⁻ = A m + b`, `P⁻ = A P Aᵀ + Q`.
    pub fn predict(&self, a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>) -> Result<Gaussian, BeliefError> {
        let n = self.m.len();
        if a.shape() != (n, n) || b.len() != n || q.shape() != (n, n) {
            return Err(BeliefError::Shape(format!(
                "A {:?}, b {}, Q {:?} for a {n}-dimensional belief",
                a.shape(),
                b.len(),
                q.shape()
            )));
        }
        finite(a, "A")?;
        finite(q, "Q")?;
        Gaussian::new(a * &self.m + b, a * &self.p * a.transpose() + q)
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
