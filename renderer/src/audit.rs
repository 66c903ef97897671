//! The offline audit path: exact conditional risks given a frozen control and proposal, and
//! the exact reference. Nothing online reads from here (the study runner calls it after each
//! estimate is formed).

use crate::Rgb;
use crate::estimator::Frozen;

/// R2: exact conditional expected MSE (mean over channels) of R1 with `n` iid draws, given the
/// exact contributions `f_j = b_j v_j`. Uses the centred form `Σ_j q_j (g_j - R)^2 / n` with
/// `g_j = r_j / q_j`, `R = Σ r_j`, which has no cancellation (`S - R²` can lose all digits
/// when the control is nearly exact).
pub fn iid_risk(frozen: &Frozen<'_>, f: &[Rgb], n: usize) -> f64 {
    let (h, q) = (frozen.control(), frozen.proposal());
    let mut total = 0.0;
    for c in 0..3 {
        let r_sum: f64 = f.iter().zip(h).map(|(f, h)| f[c] - h[c]).sum();
        let mut v = 0.0;
        for j in 0..f.len() {
            let r = f[j][c] - h[j][c];
            if q[j] > 0.0 {
                let g = r / q[j];
                v += q[j] * (g - r_sum) * (g - r_sum);
            }
        }
        total += v / n as f64;
    }
    total / 3.0
}

/// Squared bias (mean over channels) of the plug-in `H`: its exact MSE, since it is
/// deterministic.
pub fn plug_in_risk(frozen: &Frozen<'_>, f: &[Rgb]) -> f64 {
    let h = frozen.control_sum();
    let i = exact_sum(f);
    (0..3).map(|c| (h[c] - i[c]).powi(2)).sum::<f64>() / 3.0
}

/// `I = Σ_j f_j`.
pub fn exact_sum(f: &[Rgb]) -> Rgb {
    f.iter().fold([0.0; 3], |s, x| [s[0] + x[0], s[1] + x[1], s[2] + x[2]])
}

/// Observed squared error (mean over channels) of an estimate.
pub fn squared_error(y: Rgb, i: Rgb) -> f64 {
    (0..3).map(|c| (y[c] - i[c]).powi(2)).sum::<f64>() / 3.0
}
