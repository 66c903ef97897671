//! P6 (paper §14.2): the realizable area-mixture inner family.
//!
//! Independently shaded patches with channel operators `T_k` tiling a footprint with area
//! fractions `α_k` (non-negative, summing to one) respond as `T_eff = Σ_k α_k T_k` (eq. 20).
//! Eq. 19's necessary conditions (non-negativity, passivity `1ᵀ T ≤ 1ᵀ`, matched-basis
//! reciprocity `T = Tᵀ`) are linear or convex, so the mixture keeps each one its constituents
//! all have. Weights outside the simplex are refused: they are not a tiling.

use nalgebra::DMatrix;

use crate::BeliefError;

/// Tolerance of the property checks (rounding in sums of products).
pub const TOLERANCE: f64 = 1e-12;

/// Which of eq. 19's conditions an operator satisfies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Properties {
    pub nonnegative: bool,
    pub passive: bool,
    pub reciprocal: bool,
}

/// Checks eq. 19 on a square operator in a power-normalised matched basis.
pub fn properties(t: &DMatrix<f64>) -> Properties {
    Properties {
        nonnegative: t.iter().all(|&v| v >= -TOLERANCE),
        passive: t.column_iter().all(|c| c.sum() <= 1.0 + TOLERANCE),
        reciprocal: t.nrows() == t.ncols() && (t - t.transpose()).amax() <= TOLERANCE,
    }
}

/// Eq. 20 over `(α_k, T_k)`.
pub fn area_mixture(patches: &[(f64, &DMatrix<f64>)]) -> Result<DMatrix<f64>, BeliefError> {
    let Some((_, first)) = patches.first() else {
        return Err(BeliefError::Parameter("a footprint needs at least one patch".into()));
    };
    let shape = first.shape();
    let mut total = 0.0;
    let mut t = DMatrix::zeros(shape.0, shape.1);
    for (k, (a, tk)) in patches.iter().enumerate() {
        if !(a.is_finite() && *a >= 0.0) {
            return Err(BeliefError::Parameter(format!("patch {k} has area fraction {a}")));
        }
        if tk.shape() != shape {
            return Err(BeliefError::Shape(format!("patch {k} is {:?}, patch 0 {:?}", tk.shape(), shape)));
        }
        if tk.iter().any(|v| !v.is_finite()) {
            return Err(BeliefError::NonFinite("patch operator"));
        }
        total += a;
        t += *tk * *a;
    }
    if (total - 1.0).abs() > 1e-12 {
        return Err(BeliefError::Parameter(format!("area fractions sum to {total}, not 1")));
    }
    Ok(t)
}
