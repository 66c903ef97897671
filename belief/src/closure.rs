//! P2 (paper §5.2): the linear query-closure quotient.
//!
//! For linear dynamics `x_{t+1} = A_u x_t + b_u + ξ_t` and legal linear channels (output rows
//! `C`, query rows `H_q`), the invisible subspace `𝒩` is the intersection of the kernels of
//! `C A_w` and `H_q A_w` over all action words `w`. Its orthogonal complement is the smallest
//! subspace containing the channel rows and invariant under every `A_uᵀ`
//! ([`crate::invariant_span`]); with orthonormal columns `U` spanning it, the projected state
//! `z = Uᵀ x` obeys eq. 6 and Gaussian filtering closes in `z` exactly.

use nalgebra::{DMatrix, DVector};

use crate::{BeliefError, Gaussian};

/// Rank tolerance of the span iteration (relative to the largest singular value).
pub const RANK_TOLERANCE: f64 = 1e-10;

/// A declared linear experiment family: dynamics per action and every legal channel row.
#[derive(Clone, Debug)]
pub struct LinearFamily {
    pub a: Vec<DMatrix<f64>>,
    pub b: Vec<DVector<f64>>,
    pub q: Vec<DMatrix<f64>>,
    /// Output rows `C` and query rows `H_q`, stacked (only their span matters).
    pub rows: DMatrix<f64>,
}

/// One action's dynamics in quotient coordinates: `(Uᵀ A U, Uᵀ b, Uᵀ Q U)`.
pub type Dynamics = (DMatrix<f64>, DVector<f64>, DMatrix<f64>);

/// The quotient: `U` (orthonormal columns spanning `𝒩^⊥`) and the projected family of eq. 6.
#[derive(Clone, Debug)]
pub struct Quotient {
    pub u: DMatrix<f64>,
}

impl LinearFamily {
    pub fn new(
        a: Vec<DMatrix<f64>>,
        b: Vec<DVector<f64>>,
        q: Vec<DMatrix<f64>>,
        rows: DMatrix<f64>,
    ) -> Result<Self, BeliefError> {
        let n = rows.ncols();
        if a.is_empty() || a.len() != b.len() || a.len() != q.len() {
            return Err(BeliefError::Shape(format!(
                "{} A, {} b, {} Q (one each per action)",
                a.len(),
                b.len(),
                q.len()
            )));
        }
        for (u, ((a, b), q)) in a.iter().zip(&b).zip(&q).enumerate() {
            if a.shape() != (n, n) || b.len() != n || q.shape() != (n, n) {
                return Err(BeliefError::Shape(format!("action {u} does not act on the {n}-dimensional state")));
            }
            if a.iter().chain(b.iter()).chain(q.iter()).any(|v| !v.is_finite()) {
                return Err(BeliefError::NonFinite("dynamics"));
            }
        }
        if rows.iter().any(|v| !v.is_finite()) {
            return Err(BeliefError::NonFinite("channel rows"));
        }
        Ok(LinearFamily { a, b, q, rows })
    }

    /// The iterated span of `Cᵀ, H_qᵀ` under every `A_uᵀ`.
    pub fn quotient(&self) -> Quotient {
        let maps: Vec<DMatrix<f64>> = self.a.iter().map(|a| a.transpose()).collect();
        Quotient { u: crate::invariant_span(&self.rows.transpose(), &maps, RANK_TOLERANCE) }
    }
}

impl Quotient {
    /// Dimension of the sufficient state.
    pub fn dim(&self) -> usize {
        self.u.ncols()
    }
    fn check(&self, what: &str, len: usize) -> Result<(), BeliefError> {
        if len != self.u.nrows() {
            return Err(BeliefError::Shape(format!(
                "{what} acts on {len} coordinates, the family's state has {}",
                self.u.nrows()
            )));
        }
        Ok(())
    }
    /// Eq. 6 for one action: `(Uᵀ A U, Uᵀ b, Uᵀ Q U)`.
    pub fn dynamics(&self, a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>) -> Result<Dynamics, BeliefError> {
        for (what, rows, cols) in [("A", a.nrows(), a.ncols()), ("Q", q.nrows(), q.ncols())] {
            self.check(what, rows)?;
            self.check(what, cols)?;
        }
        self.check("b", b.len())?;
        let ut = self.u.transpose();
        Ok((&ut * a * &self.u, &ut * b, &ut * q * &self.u))
    }
    /// A channel's rows in quotient coordinates: `C U`.
    pub fn rows(&self, c: &DMatrix<f64>) -> Result<DMatrix<f64>, BeliefError> {
        self.check("the channel", c.ncols())?;
        Ok(c * &self.u)
    }
    /// A belief over `x` as a belief over `z = Uᵀ x`.
    pub fn belief(&self, g: &Gaussian) -> Result<Gaussian, BeliefError> {
        self.check("the belief", g.m.len())?;
        let ut = self.u.transpose();
        Gaussian::new(&ut * &g.m, &ut * &g.p * &self.u)
    }
}
