//! The paper's foundational witnesses (§29.1-29.2) other than the atlas ([`crate::atlas`]):
//! E3 (allocation), E4 (transform coding), E5 (nuisance state, query synergy, double counting,
//! the causal future bit) and E6 (correlated weak signals). Every number is computed here from
//! the model, never stored; Monte Carlo draws come from fixed, named streams.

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
    let mut rng = crate::Normal::new("aureole/e3/monte-carlo");
    let mut normal = move || rng.draw();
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
    /// 0, the best causal point predictor (E\[B\] = 0) has MSE 1.
    pub teacher_mse: f64,
    pub causal_mse: f64,
    /// Posterior task variance against the nuisance variance the state retained (0 = known,
    /// 1 = deleted back to its prior): what deleting nuisance statistics costs.
    pub nuisance_curve: Vec<(f64, f64)>,
    /// One ray counted k = 1..=20 times as independent: (k, reported variance, actual MSE of
    /// that posterior mean under the true single-observation model).
    pub double_counting: Vec<(usize, f64, f64)>,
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
    // The teacher sees B and predicts it; the causal predictor can only predict E[B].
    let teacher_prediction = |b: f64| b;
    let teacher = bits.iter().map(|&b| 0.5 * (b - teacher_prediction(b)).powi(2)).sum();
    E5 {
        task_variance_nuisance_known: task_var(0.0),
        task_variance_nuisance_deleted: task_var(1.0),
        variance_counted_twenty_times: twenty,
        second_query_alone: query_value(&p, &w, &h2, 0.1),
        second_query_after_first: query_value(&after, &w, &h2, 0.1),
        first_query_value: query_value(&p, &w, &h1, 0.1),
        teacher_mse: teacher,
        causal_mse: causal,
        nuisance_curve: (0..=20).map(|i| i as f64 / 20.0).map(|v| (v, task_var(v))).collect(),
        double_counting: (1..=20)
            .map(|k| {
                // Reported: precision 1 + k / 0.1. Actual: the mean K o with K = (k/0.1)/(1 + k/0.1)
                // errs by (1 - K) x - K e, whose variance is (1 - K)² + K² 0.1.
                let reported = {
                    let mut p = DMatrix::from_element(1, 1, 1.0);
                    for _ in 0..k {
                        p = after_query(&p, &DVector::from_element(1, 1.0), 0.1);
                    }
                    p[(0, 0)]
                };
                let gain = 1.0 - reported;
                (k, reported, (1.0 - gain).powi(2) + gain * gain * 0.1)
            })
            .collect(),
    }
}

/// E4's source (ours; the paper does not print its Σ and W): eight coordinates with variances
/// evenly from 0.5 to 2.0 and correlation `0.6^|i-j|`, task weights (4, 3, 2, 1, 1, 0.5, 0.5,
/// 0.25), rank four.
pub fn e4_source() -> crate::coding::Source {
    let d = 8;
    let var: Vec<f64> = (0..d).map(|i| 0.5 + 1.5 * i as f64 / (d - 1) as f64).collect();
    let sigma = DMatrix::from_fn(d, d, |i, j| (var[i] * var[j]).sqrt() * 0.6f64.powi((i as i32 - j as i32).abs()));
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 3.0, 2.0, 1.0, 1.0, 0.5, 0.5, 0.25]));
    crate::coding::Source::new(DVector::zeros(d), &sigma, &w).expect("E4's source is valid")
}

/// E4's outcome (P9).
#[derive(Clone, Debug, serde::Serialize)]
pub struct E4 {
    pub rank: usize,
    pub draws: usize,
    /// Eq. 25: the trailing eigenvalues of K.
    pub predicted: f64,
    /// Monte Carlo weighted error of the optimal code.
    pub measured: f64,
    /// The W-blind code: leading eigenvectors of Σ (whitened coordinates' PCA of Σ^{1/2}).
    pub unweighted_predicted: f64,
    pub unweighted_measured: f64,
    /// Exact distortion of random orthonormal rank-r transforms: min, mean, max.
    pub random: (f64, f64, f64),
    pub random_transforms: usize,
    /// Distortion against rank 0..=d.
    pub by_rank: Vec<RankDistortion>,
}

/// Expected weighted distortion of the three codes at one rank.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RankDistortion {
    pub rank: usize,
    pub optimal: f64,
    pub unweighted: f64,
    pub random_mean: f64,
}

/// A random orthonormal d x r basis: Gram-Schmidt (QR) of a Gaussian matrix.
fn random_basis(normal: &mut crate::Normal, d: usize, r: usize) -> DMatrix<f64> {
    let g = DMatrix::from_fn(d, r, |_, _| normal.draw());
    g.qr().q().columns(0, r).into_owned()
}

/// Run E4: `draws` source draws through the optimal and W-blind rank-four codes, and
/// `transforms` random rank-four transforms (exact distortion).
pub fn e4(draws: usize, transforms: usize) -> E4 {
    let src = e4_source();
    let d = src.m.len();
    let rank = 4;
    let mut normal = crate::Normal::new("aureole/e4/monte-carlo");
    // The W-blind code keeps the leading eigenvectors of Σ (the optimum for W = I), used as a
    // basis for the whitened innovation (Σ^{1/2} has the same eigenvectors).
    let plain =
        crate::coding::Source::new(src.m.clone(), &(&src.sigma_half * &src.sigma_half), &DMatrix::identity(d, d))
            .expect("valid");
    let blind = |r: usize| plain.optimal_basis(r);
    let (opt, unw) = (src.optimal_basis(rank), blind(rank));
    let (mut e_opt, mut e_unw) = (0.0, 0.0);
    for _ in 0..draws {
        let s = normal.gaussian(&src.m, &src.sigma_half);
        for (u, acc) in [(&opt, &mut e_opt), (&unw, &mut e_unw)] {
            let err = &s - src.reconstruct(u, &s).expect("orthonormal basis of the source's size");
            *acc += (err.transpose() * &src.w * &err)[(0, 0)];
        }
    }
    let random_at = |normal: &mut crate::Normal, r: usize| -> Vec<f64> {
        (0..transforms).map(|_| src.distortion(&random_basis(normal, d, r)).expect("orthonormal")).collect()
    };
    let rand4 = random_at(&mut normal, rank);
    let by_rank = (0..=d)
        .map(|r| {
            let rs = if r == 0 { vec![src.k.trace()] } else { random_at(&mut normal, r) };
            RankDistortion {
                rank: r,
                optimal: src.optimal_distortion(r),
                unweighted: src.distortion(&blind(r)).expect("orthonormal"),
                random_mean: rs.iter().sum::<f64>() / rs.len() as f64,
            }
        })
        .collect();
    E4 {
        rank,
        draws,
        predicted: src.optimal_distortion(rank),
        measured: e_opt / draws as f64,
        unweighted_predicted: src.distortion(&unw).expect("orthonormal"),
        unweighted_measured: e_unw / draws as f64,
        random: (
            rand4.iter().cloned().fold(f64::INFINITY, f64::min),
            rand4.iter().sum::<f64>() / rand4.len() as f64,
            rand4.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ),
        random_transforms: transforms,
        by_rank,
    }
}

/// E6's model (ours; the paper prints only its outcome): a scalar `x ~ N(0, 1)` and two weak
/// signals `s_i = x + ε_i`, `Var ε_i = 8`, noise correlation 0.5.
pub const E6_NOISE_VAR: f64 = 8.0;
pub const E6_CORRELATION: f64 = 0.5;

/// E6's outcome: predicted (model) and measured (Monte Carlo) posterior risk of the correct
/// joint update, of the update that assumes independent noise, and of the §15 decorrelated
/// sequential update.
#[derive(Clone, Debug, serde::Serialize)]
pub struct E6 {
    pub draws: usize,
    pub correct_predicted: f64,
    pub correct_measured: f64,
    pub independent_predicted: f64,
    pub independent_measured: f64,
    /// The independence estimator's exact risk under the true noise (what it should have
    /// reported).
    pub independent_exact: f64,
    pub decorrelated_predicted: f64,
    pub decorrelated_measured: f64,
    /// `independent_measured / independent_predicted - 1`.
    pub understatement: f64,
}

pub fn e6(draws: usize) -> E6 {
    use crate::Gaussian;
    let (v, rho) = (E6_NOISE_VAR, E6_CORRELATION);
    let prior = Gaussian::new(DVector::zeros(1), DMatrix::identity(1, 1)).expect("valid");
    let h = DMatrix::from_element(2, 1, 1.0);
    let r_true = DMatrix::from_row_slice(2, 2, &[v, rho * v, rho * v, v]);
    let r_indep = DMatrix::from_diagonal(&DVector::from_vec(vec![v, v]));
    let r_half = crate::sqrt_psd(&r_true);
    let gain = |r: &DMatrix<f64>| -> (DMatrix<f64>, f64) {
        let post = prior.update(&h, r, &DVector::zeros(2)).expect("valid");
        let s = &h * &prior.p * h.transpose() + r;
        (&prior.p * h.transpose() * s.try_inverse().expect("positive definite"), post.p[(0, 0)])
    };
    let (k_true, p_true) = gain(&r_true);
    let (k_ind, p_ind) = gain(&r_indep);
    let one = DMatrix::from_element(1, 1, 1.0);
    let (s1, s2) = (DMatrix::from_element(1, 1, 1.0), DMatrix::from_element(1, 1, rho * v));
    let decorrelated_update = |o: &DVector<f64>| -> Gaussian {
        let first =
            prior.update(&one, &DMatrix::from_element(1, 1, v), &DVector::from_element(1, o[0])).expect("valid");
        let d = crate::evidence::decorrelate(
            &DVector::from_element(1, o[0]),
            &s1,
            &DMatrix::from_element(1, 1, v),
            &DVector::from_element(1, o[1]),
            &one,
            &DMatrix::from_element(1, 1, v),
            &s2,
        )
        .expect("valid");
        first.update(&d.h, &d.r, &d.s).expect("valid")
    };
    let p_dec = decorrelated_update(&DVector::zeros(2)).p[(0, 0)];
    let mut normal = crate::Normal::new("aureole/e6/monte-carlo");
    let (mut e_true, mut e_ind, mut e_dec) = (0.0, 0.0, 0.0);
    for _ in 0..draws {
        let x = normal.draw();
        let o = DVector::from_element(2, x) + normal.gaussian(&DVector::zeros(2), &r_half);
        e_true += (x - (&k_true * &o)[0]).powi(2);
        e_ind += (x - (&k_ind * &o)[0]).powi(2);
        e_dec += (x - decorrelated_update(&o).m[0]).powi(2);
    }
    let n = draws as f64;
    // x - K s = (1 - K 1) x - K ε.
    let bias = 1.0 - (&k_ind * &h)[(0, 0)];
    let independent_exact = bias * bias + (&k_ind * &r_true * k_ind.transpose())[(0, 0)];
    E6 {
        draws,
        correct_predicted: p_true,
        correct_measured: e_true / n,
        independent_predicted: p_ind,
        independent_measured: e_ind / n,
        independent_exact,
        decorrelated_predicted: p_dec,
        decorrelated_measured: e_dec / n,
        understatement: e_ind / n / p_ind - 1.0,
    }
}
