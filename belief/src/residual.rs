//! P12 (paper §19.5): the residual-risk metric of a physically corrected estimator.
//!
//! Scalar responses `x_j` give vector contributions `f_j = c_j x_j`; the control uses the
//! posterior means, so `f_j - h_j = c_j (x_j - m_j)`. For `n` iid draws from `q` and output
//! metric `Q`, the posterior-averaged risk of the corrected estimate is `tr(G P)` with
//! `G = (1/n) [diag(c_jᵀ Q c_j / q_j) - Cᵀ Q C]` (R4), not the plug-in metric `Cᵀ Q C`. Under
//! declared linear future dynamics the part of future risk the current state controls uses
//! `G_future = Σ_τ w_τ Φ_τᵀ G_τ Φ_τ` (R5), and a scalar query's value is R6 =
//! [`crate::query_value`]`(P, G_future, a, r)`.

use nalgebra::DMatrix;

use crate::BeliefError;

/// R4. `c` holds the contribution directions `c_j` as columns (output dimension × terms).
pub fn residual_metric(
    c: &DMatrix<f64>,
    q: &[f64],
    metric: &DMatrix<f64>,
    n: usize,
) -> Result<DMatrix<f64>, BeliefError> {
    let (dim, k) = c.shape();
    if q.len() != k || metric.shape() != (dim, dim) || n == 0 {
        return Err(BeliefError::Shape(format!(
            "C {:?}, {} proposal masses, Q {:?}, n {n}",
            c.shape(),
            q.len(),
            metric.shape()
        )));
    }
    if let Some(j) = q.iter().position(|&v| !(v > 0.0 && v.is_finite())) {
        return Err(BeliefError::Parameter(format!("term {j} has proposal mass {}: R4 needs full support", q[j])));
    }
    let ctqc = c.transpose() * metric * c;
    let diag = DMatrix::from_fn(k, k, |i, j| if i == j { ctqc[(i, i)] / q[i] } else { 0.0 });
    Ok((diag - ctqc) / n as f64)
}

/// R5: `Σ_τ w_τ Φ_τᵀ G_τ Φ_τ` over a declared horizon of `(w_τ, Φ_τ, G_τ)`.
pub fn future_metric(horizon: &[(f64, DMatrix<f64>, DMatrix<f64>)]) -> Result<DMatrix<f64>, BeliefError> {
    let Some((_, phi0, _)) = horizon.first() else {
        return Err(BeliefError::Parameter("an empty horizon has no metric".into()));
    };
    let n = phi0.ncols();
    horizon.iter().try_fold(DMatrix::zeros(n, n), |acc, (w, phi, g)| {
        if phi.ncols() != n || g.shape() != (phi.nrows(), phi.nrows()) {
            return Err(BeliefError::Shape(format!("Φ {:?} with G {:?}", phi.shape(), g.shape())));
        }
        Ok(acc + phi.transpose() * g * phi * *w)
    })
}
