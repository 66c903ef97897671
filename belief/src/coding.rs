//! P9 (paper §19.1): task-weighted rank-r transform coding of an accessible Gaussian source.
//!
//! The sender knows `s ~ N(m, Σ)`, `Σ ≻ 0`, and sends `r` exact linear coordinates `Uᵀ e` of
//! the whitened innovation `e = Σ^{-1/2}(s - m)`; the receiver reconstructs
//! `ŝ = m + Σ^{1/2} U Uᵀ e`. The expected `W`-weighted error is `tr K - tr(Uᵀ K U)` with
//! `K = Σ^{1/2} W Σ^{1/2}`, minimised (eq. 25) by the leading `r` eigenvectors of `K`, where it
//! equals the sum of the trailing eigenvalues.

use nalgebra::{DMatrix, DVector};

use crate::{BeliefError, sqrt_psd};

/// A source, a task metric and the matrices derived from them.
#[derive(Clone, Debug)]
pub struct Source {
    pub m: DVector<f64>,
    pub sigma_half: DMatrix<f64>,
    pub sigma_half_inv: DMatrix<f64>,
    pub w: DMatrix<f64>,
    /// `K = Σ^{1/2} W Σ^{1/2}`.
    pub k: DMatrix<f64>,
}

impl Source {
    pub fn new(m: DVector<f64>, sigma: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<Self, BeliefError> {
        let d = m.len();
        if sigma.shape() != (d, d) || w.shape() != (d, d) {
            return Err(BeliefError::Shape(format!(
                "Σ {:?}, W {:?} for a {d}-dimensional source",
                sigma.shape(),
                w.shape()
            )));
        }
        if sigma.iter().chain(w.iter()).chain(m.iter()).any(|v| !v.is_finite()) {
            return Err(BeliefError::NonFinite("source"));
        }
        let chol = nalgebra::Cholesky::new(sigma.clone()).ok_or(BeliefError::NotPositiveDefinite("Σ"))?;
        if w.clone().symmetric_eigen().eigenvalues.min() < -1e-12 {
            return Err(BeliefError::Parameter("W must be positive semidefinite".into()));
        }
        let sigma_half = sqrt_psd(sigma);
        let sigma_half_inv = sqrt_psd(&chol.inverse());
        let k = &sigma_half * w * &sigma_half;
        Ok(Source { m, sigma_half, sigma_half_inv, k, w: w.clone() })
    }

    /// Eigenvalues of `K`, largest first, with their eigenvectors as columns.
    fn spectrum(&self) -> (Vec<f64>, DMatrix<f64>) {
        let e = self.k.clone().symmetric_eigen();
        let mut order: Vec<usize> = (0..e.eigenvalues.len()).collect();
        order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
        let vals = order.iter().map(|&i| e.eigenvalues[i]).collect();
        let vecs =
            DMatrix::from_columns(&order.iter().map(|&i| e.eigenvectors.column(i).into_owned()).collect::<Vec<_>>());
        (vals, vecs)
    }

    /// The optimal rank-`r` basis: the leading `r` eigenvectors of `K`.
    pub fn optimal_basis(&self, r: usize) -> DMatrix<f64> {
        let (_, vecs) = self.spectrum();
        vecs.columns(0, r.min(vecs.ncols())).into_owned()
    }

    /// Eq. 25's minimum: the sum of the trailing `d - r` eigenvalues of `K`.
    pub fn optimal_distortion(&self, r: usize) -> f64 {
        self.spectrum().0.iter().skip(r).sum()
    }

    /// Refuses a basis of the wrong height or with non-orthonormal columns (eq. 25 and the
    /// reconstruction both assume `Uᵀ U = I`).
    fn check_basis(&self, u: &DMatrix<f64>) -> Result<(), BeliefError> {
        if u.nrows() != self.m.len() {
            return Err(BeliefError::Shape(format!(
                "a basis of height {} for a {}-dimensional source",
                u.nrows(),
                self.m.len()
            )));
        }
        if (u.transpose() * u - DMatrix::identity(u.ncols(), u.ncols())).amax() > 1e-9 {
            return Err(BeliefError::Parameter("the basis columns are not orthonormal".into()));
        }
        Ok(())
    }

    /// Expected weighted error of any orthonormal basis `U`: `tr K - tr(Uᵀ K U)`.
    pub fn distortion(&self, u: &DMatrix<f64>) -> Result<f64, BeliefError> {
        self.check_basis(u)?;
        Ok(self.k.trace() - (u.transpose() * &self.k * u).trace())
    }

    /// Encode (`Uᵀ e`) and decode in one step: `ŝ = m + Σ^{1/2} U Uᵀ Σ^{-1/2} (s - m)`.
    pub fn reconstruct(&self, u: &DMatrix<f64>, s: &DVector<f64>) -> Result<DVector<f64>, BeliefError> {
        self.check_basis(u)?;
        if s.len() != self.m.len() {
            return Err(BeliefError::Shape(format!("a {}-vector for a {}-dimensional source", s.len(), self.m.len())));
        }
        let e = &self.sigma_half_inv * (s - &self.m);
        Ok(&self.m + &self.sigma_half * (u * (u.transpose() * e)))
    }
}
