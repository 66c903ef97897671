//! P10 (paper §19.2): bounded propagation of memory error under a contractive update.
//!
//! If both estimators follow maps with Lipschitz constant `ρ < 1` and the approximate one adds
//! at most `ε_t` per step, the discrepancy obeys eq. 26,
//! `e_{t+n} ≤ ρⁿ e_t + Σ_{i<n} ρ^{n-1-i} ε_{t+i}`; a decoder with error `δ` and Lipschitz
//! constant `L_D` turns it into an output bound `L_D e + δ`, asymptotically
//! `L_D ε / (1 - ρ) + δ`. The bound is conditional: for `ρ ≥ 1` there is none, and the
//! functions refuse it.

use crate::BeliefError;

fn contractive(rho: f64) -> Result<(), BeliefError> {
    if (0.0..1.0).contains(&rho) {
        Ok(())
    } else {
        Err(BeliefError::Parameter(format!("ρ = {rho}: the bound needs a contraction, 0 ≤ ρ < 1")))
    }
}

/// Eq. 26 after each step: element `n` bounds `e_{t+n}` (element 0 is `e_t`).
pub fn state_bound(rho: f64, e0: f64, eps: &[f64]) -> Result<Vec<f64>, BeliefError> {
    contractive(rho)?;
    let mut out = Vec::with_capacity(eps.len() + 1);
    out.push(e0);
    let mut e = e0;
    for &x in eps {
        e = rho * e + x;
        out.push(e);
    }
    Ok(out)
}

/// The asymptotic output bound `L_D ε / (1 - ρ) + δ` for `ε_t ≤ ε`.
pub fn asymptotic_output_bound(rho: f64, eps: f64, lipschitz: f64, delta: f64) -> Result<f64, BeliefError> {
    contractive(rho)?;
    Ok(lipschitz * eps / (1.0 - rho) + delta)
}
