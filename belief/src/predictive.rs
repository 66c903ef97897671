//! P1 (paper §5.1): the coarsest predictive quotient, made executable for a finite controlled
//! hidden-state model.
//!
//! A history `h` is a sequence of (action, observation) pairs. For a test
//! `τ = (u₁, o₁) … (u_k, o_k)` the prediction `K(h, τ) = P(o₁ … o_k | h, do u₁ … u_k)` is linear
//! in the hidden-state posterior `b_h`: `K(h, τ) = b_hᵀ v_τ`, with `v_∅ = 1` and
//! `v_{(u,o)τ} = T_u diag(E_u[·, o]) v_τ`. Two histories are predictively equivalent exactly when
//! `b_h - b_h'` is orthogonal to every `v_τ`, so the quotient class of `h` is the projection
//! `Uᵀ b_h` onto the span of all test vectors ([`crate::invariant_span`] of `1` under the maps
//! `T_u diag(E_u[·, o])`). That statistic is coarser than the posterior itself whenever some
//! hidden states cannot be told apart by any experiment, and it is recursive: equal classes stay
//! equal after the same feasible extension.

use nalgebra::{DMatrix, DVector};

use crate::BeliefError;

/// A finite controlled hidden-state model: per action `u`, a row-stochastic transition `T_u`
/// (`s × s'`) and an emission `E_u` (`s' × o`, row-stochastic: the observation after moving).
#[derive(Clone, Debug)]
pub struct Finite {
    pub transition: Vec<DMatrix<f64>>,
    pub emission: Vec<DMatrix<f64>>,
    pub prior: DVector<f64>,
}

/// Predictions agree to this tolerance when two histories are called equivalent.
pub const TOLERANCE: f64 = 1e-9;

fn stochastic_rows(m: &DMatrix<f64>, what: &str) -> Result<(), BeliefError> {
    for (i, row) in m.row_iter().enumerate() {
        if row.iter().any(|v| !v.is_finite() || *v < 0.0) || (row.sum() - 1.0).abs() > 1e-9 {
            return Err(BeliefError::Parameter(format!("{what} row {i} is not a probability distribution")));
        }
    }
    Ok(())
}

impl Finite {
    /// Checks shapes and that every row and the prior are probability distributions.
    pub fn new(
        transition: Vec<DMatrix<f64>>,
        emission: Vec<DMatrix<f64>>,
        prior: DVector<f64>,
    ) -> Result<Self, BeliefError> {
        let s = prior.len();
        if transition.is_empty() || transition.len() != emission.len() {
            return Err(BeliefError::Shape(format!(
                "{} transition and {} emission matrices (one of each per action)",
                transition.len(),
                emission.len()
            )));
        }
        let outcomes = emission[0].ncols();
        for (u, (t, e)) in transition.iter().zip(&emission).enumerate() {
            if t.shape() != (s, s) || e.nrows() != s || e.ncols() != outcomes {
                return Err(BeliefError::Shape(format!(
                    "action {u}: T {:?}, E {:?} for {s} states",
                    t.shape(),
                    e.shape()
                )));
            }
            stochastic_rows(t, "transition")?;
            stochastic_rows(e, "emission")?;
        }
        stochastic_rows(&DMatrix::from_row_slice(1, s, prior.as_slice()), "prior")?;
        Ok(Finite { transition, emission, prior })
    }

    pub fn actions(&self) -> usize {
        self.transition.len()
    }
    pub fn outcomes(&self) -> usize {
        self.emission[0].ncols()
    }

    /// Refuses steps naming an action or outcome the model does not have.
    fn check(&self, steps: &[(usize, usize)]) -> Result<(), BeliefError> {
        match steps.iter().find(|&&(u, o)| u >= self.actions() || o >= self.outcomes()) {
            Some((u, o)) => Err(BeliefError::Parameter(format!(
                "step (action {u}, outcome {o}) outside the model's {} actions and {} outcomes",
                self.actions(),
                self.outcomes()
            ))),
            None => Ok(()),
        }
    }

    fn check_belief(&self, b: &DVector<f64>) -> Result<(), BeliefError> {
        if b.len() != self.prior.len() {
            return Err(BeliefError::Shape(format!(
                "a belief over {} states for a {}-state model",
                b.len(),
                self.prior.len()
            )));
        }
        Ok(())
    }

    /// `T_u diag(E_u[·, o])`: maps a test vector to the vector of the test prefixed by `(u, o)`.
    fn step(&self, u: usize, o: usize) -> DMatrix<f64> {
        &self.transition[u] * DMatrix::from_diagonal(&self.emission[u].column(o).into_owned())
    }

    /// Bayes conditioning of a posterior on one `(u, o)`: the new posterior and the
    /// probability of `o`; `None` when `o` is impossible.
    pub fn condition(&self, b: &DVector<f64>, u: usize, o: usize) -> Result<Option<(DVector<f64>, f64)>, BeliefError> {
        self.check(&[(u, o)])?;
        self.check_belief(b)?;
        let joint = (self.transition[u].transpose() * b).component_mul(&self.emission[u].column(o));
        let p = joint.sum();
        Ok((p > 0.0).then(|| (joint / p, p)))
    }

    /// The posterior after a history; `None` if the history has probability zero.
    pub fn posterior(&self, history: &[(usize, usize)]) -> Result<Option<DVector<f64>>, BeliefError> {
        self.check(history)?;
        let mut b = self.prior.clone();
        for &(u, o) in history {
            match self.condition(&b, u, o)? {
                Some((next, _)) => b = next,
                None => return Ok(None),
            }
        }
        Ok(Some(b))
    }

    /// The test vector `v_τ(s) = P(o₁ … o_k | s, do u₁ … u_k)`.
    pub fn test_vector(&self, test: &[(usize, usize)]) -> Result<DVector<f64>, BeliefError> {
        self.check(test)?;
        Ok(test.iter().rev().fold(DVector::from_element(self.prior.len(), 1.0), |v, &(u, o)| self.step(u, o) * v))
    }

    /// `K(h, τ)` from a posterior.
    pub fn predict(&self, b: &DVector<f64>, test: &[(usize, usize)]) -> Result<f64, BeliefError> {
        self.check_belief(b)?;
        Ok(b.dot(&self.test_vector(test)?))
    }

    /// Orthonormal basis of the span of every test vector (all lengths).
    pub fn test_span(&self) -> DMatrix<f64> {
        let maps: Vec<DMatrix<f64>> = (0..self.actions())
            .flat_map(|u| (0..self.outcomes()).map(move |o| (u, o)))
            .map(|(u, o)| self.step(u, o))
            .collect();
        crate::invariant_span(&DMatrix::from_element(self.prior.len(), 1, 1.0), &maps, 1e-12)
    }

    /// The quotient statistic of a posterior: its coordinates in the test span. Two
    /// histories are predictively equivalent iff these agree.
    pub fn class(&self, span: &DMatrix<f64>, b: &DVector<f64>) -> Result<DVector<f64>, BeliefError> {
        self.check_belief(b)?;
        if span.nrows() != b.len() {
            return Err(BeliefError::Shape(format!(
                "a span over {} states for a {}-state belief",
                span.nrows(),
                b.len()
            )));
        }
        Ok(span.transpose() * b)
    }
}

/// Every history of exactly `len` steps with positive probability.
pub fn histories(model: &Finite, len: usize) -> Vec<Vec<(usize, usize)>> {
    let mut out = vec![vec![]];
    for _ in 0..len {
        out = out
            .into_iter()
            .flat_map(|h| {
                (0..model.actions())
                    .flat_map(|u| (0..model.outcomes()).map(move |o| (u, o)))
                    .map(move |step| [h.clone(), vec![step]].concat())
            })
            .filter(|h| matches!(model.posterior(h), Ok(Some(_))))
            .collect();
    }
    out
}

/// Every test of length at most `len` (the empty test included).
pub fn tests(model: &Finite, len: usize) -> Vec<Vec<(usize, usize)>> {
    let mut all = vec![vec![]];
    let mut frontier = vec![vec![]];
    for _ in 0..len {
        frontier = frontier
            .iter()
            .flat_map(|t: &Vec<(usize, usize)>| {
                (0..model.actions())
                    .flat_map(|u| (0..model.outcomes()).map(move |o| (u, o)))
                    .map(move |step| [t.clone(), vec![step]].concat())
            })
            .collect();
        all.extend(frontier.iter().cloned());
    }
    all
}

/// Group items into classes by a key vector, with [`TOLERANCE`] per coordinate.
pub fn partition(keys: &[DVector<f64>]) -> Vec<usize> {
    let mut reps: Vec<&DVector<f64>> = Vec::new();
    keys.iter()
        .map(|k| match reps.iter().position(|r| (*r - k).amax() <= TOLERANCE) {
            Some(i) => i,
            None => {
                reps.push(k);
                reps.len() - 1
            }
        })
        .collect()
}
