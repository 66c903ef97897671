//! The paper's foundational witnesses whose numbers are closed forms (§29.1-29.2): E3
//! (allocation) and E5 (nuisance state, query synergy, double counting, the causal future bit).
//! Every number is computed here from the model, never stored.

use nalgebra::{DMatrix, DVector};

use crate::{Separable, after_query, query_value};

/// E3's model: twelve independent coordinates, prior variances evenly from 0.6 to 1.4,
/// observation noise 0.25, weights (24, 12, 6, 3, 0.15 x 8), 36 equal-cost scalar queries.
pub fn e3_model() -> Separable {
    let p = (0..12).map(|k| 0.6 + 0.8 * k as f64 / 11.0).collect();
    let mut w = vec![24.0, 12.0, 6.0, 3.0];
    w.extend([0.15; 8]);
    Separable { p, r: 0.25, w }
}

/// E3's outcome.
#[derive(Clone, Debug, serde::Serialize)]
pub struct E3 {
    pub budget: usize,
    pub uniform_allocation: Vec<usize>,
    pub uniform_loss: f64,
    pub uncertainty_allocation: Vec<usize>,
    pub uncertainty_loss: f64,
    pub future_loss_allocation: Vec<usize>,
    pub future_loss_loss: f64,
    /// `1 - future / uniform`.
    pub reduction: f64,
    /// Loss after each query, per policy (the loss curves of Figure 5).
    pub uniform_curve: Vec<f64>,
    pub uncertainty_curve: Vec<f64>,
    pub future_loss_curve: Vec<f64>,
    /// Monte Carlo check of the future-loss policy: mean realised loss and its 95% interval.
    pub monte_carlo: (f64, f64, f64),
    pub monte_carlo_draws: usize,
}

/// Round-robin allocation of `budget` queries (the uniform policy).
fn uniform(n: usize, budget: usize) -> Vec<Vec<usize>> {
    let mut a = vec![0; n];
    (0..budget)
        .map(|k| {
            a[k % n] += 1;
            a.clone()
        })
        .collect()
}

/// Run E3: exact losses of the three policies, and `draws` Monte Carlo realisations of the
/// future-loss policy (latent draw, noisy queries, posterior mean, weighted squared error).
pub fn e3(draws: usize) -> E3 {
    let m = e3_model();
    let budget = 36;
    let (uni, unc, fut) = (uniform(12, budget), m.uncertainty_only(budget), m.greedy(budget));
    let curve = |path: &[Vec<usize>]| -> Vec<f64> {
        std::iter::once(m.loss(&[0; 12])).chain(path.iter().map(|n| m.loss(n))).collect()
    };
    let alloc = fut.last().expect("36 queries").clone();
    let mut rng = datagen::rng::SceneRng::new("aureole/e3/monte-carlo", datagen::rng::Stream::Labels);
    let mut normal = move || {
        // Box-Muller on our deterministic uniforms.
        let (u1, u2) = (rng.uniform().max(f64::MIN_POSITIVE), rng.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let losses: Vec<f64> = (0..draws)
        .map(|_| {
            (0..12)
                .map(|i| {
                    let x = m.p[i].sqrt() * normal();
                    let sum: f64 = (0..alloc[i]).map(|_| x + m.r.sqrt() * normal()).sum();
                    let post = m.variance(i, alloc[i]);
                    let mean = post * sum / m.r;
                    m.w[i] * (x - mean).powi(2)
                })
                .sum()
        })
        .collect();
    let mean = losses.iter().sum::<f64>() / draws as f64;
    let sd = (losses.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
    let half = 1.96 * sd / (draws as f64).sqrt();
    let (ul, cl, fl) = (m.loss(uni.last().unwrap()), m.loss(unc.last().unwrap()), m.loss(&alloc));
    E3 {
        budget,
        uniform_allocation: uni.last().unwrap().clone(),
        uniform_loss: ul,
        uncertainty_allocation: unc.last().unwrap().clone(),
        uncertainty_loss: cl,
        future_loss_allocation: alloc,
        future_loss_loss: fl,
        reduction: 1.0 - fl / ul,
        uniform_curve: curve(&uni),
        uncertainty_curve: curve(&unc),
        future_loss_curve: curve(&fut),
        monte_carlo: (mean, mean - half, mean + half),
        monte_carlo_draws: draws,
    }
}

/// E5's outcomes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct E5 {
    /// Posterior variance of x1 after `y = x1 + x2 + e` (Var x1 = 1, Var e = 0.1) when the
    /// nuisance x2 was already known (variance 0) ...
    pub task_variance_nuisance_known: f64,
    /// ... and when it was deleted from the state (variance 1).
    pub task_variance_nuisance_deleted: f64,
    /// One ray counted twenty times as independent evidence (prior 1, noise 0.1).
    pub variance_counted_twenty_times: f64,
    /// P = I, W = diag(1, 0), r = 0.1: the value of h2 = (0, 1) alone ...
    pub second_query_alone: f64,
    /// ... and after h1 = (1, 1): synergy, so diminishing returns (submodularity) fails.
    pub second_query_after_first: f64,
    /// Greedy by one-step value with budget 2 picks h1 first (its value), then h2; the
    /// values of both orders.
    pub first_query_value: f64,
    /// The causal future bit: B = ±1 independent of history; the teacher that sees B has MSE
    /// 0, the best causal point predictor (E[B] = 0) has MSE 1.
    pub teacher_mse: f64,
    pub causal_mse: f64,
}

pub fn e5() -> E5 {
    use crate::Gaussian;
    let task_var = |nuisance: f64| -> f64 {
        let g = Gaussian::new(DVector::zeros(2), DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, nuisance])))
            .expect("valid");
        let h = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let post = g.update(&h, &DMatrix::from_element(1, 1, 0.1), &DVector::zeros(1)).expect("valid");
        post.p[(0, 0)]
    };
    // Twenty copies of one ray as if independent: information 1 + 20 / 0.1.
    let twenty = {
        let mut p = DMatrix::from_element(1, 1, 1.0);
        for _ in 0..20 {
            p = after_query(&p, &DVector::from_element(1, 1.0), 0.1);
        }
        p[(0, 0)]
    };
    let p = DMatrix::identity(2, 2);
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]));
    let (h1, h2) = (DVector::from_vec(vec![1.0, 1.0]), DVector::from_vec(vec![0.0, 1.0]));
    let after = after_query(&p, &h1, 0.1);
    // The future bit: exact expectations over B ∈ {-1, 1}, each with probability 1/2.
    let bits = [-1.0f64, 1.0];
    let causal = bits.iter().map(|b| 0.5 * (b - 0.0).powi(2)).sum();
    let teacher = bits.iter().map(|b| 0.5 * (b - b).powi(2)).sum();
    E5 {
        task_variance_nuisance_known: task_var(0.0),
        task_variance_nuisance_deleted: task_var(1.0),
        variance_counted_twenty_times: twenty,
        second_query_alone: query_value(&p, &w, &h2, 0.1),
        second_query_after_first: query_value(&after, &w, &h2, 0.1),
        first_query_value: query_value(&p, &w, &h1, 0.1),
        teacher_mse: teacher,
        causal_mse: causal,
    }
}
