//! The belief layer: Kalman forms against each other and brute force, P4 against exact
//! conditioning, P5 optimality by exhaustive search and its failure outside the separable
//! model, and the closed-form witnesses E3 and E5 computed (not stored) to the printed digits.

use belief::witness::{e3, e3_model, e5};
use belief::{BeliefError, Gaussian, Separable, after_query, query_value};
use datagen::rng::{SceneRng, Stream};
use nalgebra::{DMatrix, DVector};

fn random_spd(rng: &mut SceneRng, n: usize) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0));
    &a * a.transpose() + DMatrix::identity(n, n) * 0.1
}

#[test]
fn joseph_and_information_forms_agree_and_stay_symmetric() {
    let mut rng = SceneRng::new("tests/belief/forms", Stream::Labels);
    for trial in 0..200 {
        let (n, k) = (2 + trial % 5, 1 + trial % 3);
        let g = Gaussian::new(DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0)), random_spd(&mut rng, n)).unwrap();
        let h = DMatrix::from_fn(k, n, |_, _| rng.range(-1.0, 1.0));
        let r = random_spd(&mut rng, k);
        let o = DVector::from_fn(k, |_, _| rng.range(-2.0, 2.0));
        let a = g.update(&h, &r, &o).unwrap();
        let b = g.information().unwrap().update(&h, &r, &o).unwrap().gaussian().unwrap();
        assert!((&a.m - &b.m).amax() < 1e-9 && (&a.p - &b.p).amax() < 1e-9, "trial {trial}");
        assert_eq!(a.p, a.p.transpose());
        assert!(a.p.clone().symmetric_eigen().eigenvalues.min() > -1e-12, "PSD");
    }
}

#[test]
fn bad_inputs_are_errors() {
    let g = Gaussian::new(DVector::zeros(2), DMatrix::identity(2, 2)).unwrap();
    let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    assert!(matches!(g.update(&h, &DMatrix::identity(1, 1), &DVector::zeros(1)), Err(BeliefError::Shape(_))));
    let h = DMatrix::from_row_slice(1, 2, &[f64::NAN, 0.0]);
    assert!(matches!(g.update(&h, &DMatrix::identity(1, 1), &DVector::zeros(1)), Err(BeliefError::NonFinite(_))));
    let h = DMatrix::from_row_slice(1, 2, &[0.0, 0.0]);
    let zero = DMatrix::zeros(1, 1);
    assert!(matches!(g.update(&h, &zero, &DVector::zeros(1)), Err(BeliefError::NotPositiveDefinite(_))));
    let singular =
        Gaussian::new(DVector::zeros(2), DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]))).unwrap();
    assert!(singular.information().is_err(), "information form needs a positive definite covariance");
}

/// P4, eq. 16: the one-query value equals tr(W P) - tr(W P⁺) of exact conditioning.
#[test]
fn p4_query_value_equals_the_exact_risk_reduction() {
    let mut rng = SceneRng::new("tests/belief/p4", Stream::Labels);
    for _ in 0..200 {
        let n = 4;
        let p = random_spd(&mut rng, n);
        let w = random_spd(&mut rng, n);
        let h = DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0));
        let r = rng.range(0.01, 2.0);
        let g = Gaussian::new(DVector::zeros(n), p.clone()).unwrap();
        let post = g
            .update(&DMatrix::from_row_slice(1, n, h.as_slice()), &DMatrix::from_element(1, 1, r), &DVector::zeros(1))
            .unwrap();
        let exact = (&w * &p).trace() - (&w * &post.p).trace();
        let v = query_value(&p, &w, &h, r);
        assert!((v - exact).abs() < 1e-9 * (1.0 + exact.abs()) && v >= -1e-12);
    }
}

/// P5: in the separable model the greedy allocation is optimal, checked against every
/// allocation of the budget on small instances.
#[test]
fn p5_greedy_is_optimal_in_the_separable_model() {
    let mut rng = SceneRng::new("tests/belief/p5", Stream::Labels);
    for _ in 0..40 {
        let m = Separable {
            p: (0..4).map(|_| rng.range(0.2, 2.0)).collect(),
            r: rng.range(0.05, 1.0),
            w: (0..4).map(|_| rng.range(0.0, 5.0)).collect(),
        };
        let budget = 7;
        let greedy = m.loss(m.greedy(budget).last().unwrap());
        let mut best = f64::INFINITY;
        for a in 0..=budget {
            for b in 0..=budget - a {
                for c in 0..=budget - a - b {
                    best = best.min(m.loss(&[a, b, c, budget - a - b - c]));
                }
            }
        }
        assert!(greedy <= best + 1e-12, "greedy {greedy} vs optimum {best}");
    }
}

/// Outside the separable model (§13.4): the value of h2 is zero alone and 0.36350 after h1, so
/// query values are not diminishing and the generic greedy (1 - 1/e) guarantee does not apply.
#[test]
fn synergy_breaks_diminishing_returns() {
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]));
    let p = DMatrix::identity(2, 2);
    let (h1, h2) = (DVector::from_vec(vec![1.0, 1.0]), DVector::from_vec(vec![0.0, 1.0]));
    let alone = query_value(&p, &w, &h2, 0.1);
    let after = query_value(&after_query(&p, &h1, 0.1), &w, &h2, 0.1);
    assert!(alone.abs() < 1e-15 && after > alone + 0.3, "submodularity would need {after} <= {alone}");
}

/// E3 and E5 reproduce the paper's printed closed forms, computed by the code.
#[test]
fn e3_and_e5_closed_forms_reproduce_the_printed_digits() {
    let r = e3(2000);
    assert_eq!(format!("{:.6}", r.uniform_loss), "3.415583");
    assert_eq!(format!("{:.6}", r.uncertainty_loss), "3.415583");
    assert_eq!(r.uncertainty_allocation, vec![3; 12], "uncertainty-only spreads evenly here");
    assert_eq!(format!("{:.6}", r.future_loss_loss), "1.584705");
    assert_eq!(format!("{:.2}", 100.0 * r.reduction), "53.60");
    let (mean, lo, hi) = r.monte_carlo;
    assert!(lo < r.future_loss_loss && r.future_loss_loss < hi, "MC {mean} [{lo}, {hi}] must cover the exact loss");
    assert_eq!(e3_model().p.len(), 12);
    let e = e5();
    assert_eq!(format!("{:.5}", e.task_variance_nuisance_known), "0.09091");
    assert_eq!(format!("{:.5}", e.task_variance_nuisance_deleted), "0.52381");
    assert_eq!(format!("{:.6}", e.variance_counted_twenty_times), "0.004975");
    assert_eq!(format!("{:.5}", e.second_query_after_first), "0.36350");
    assert_eq!((e.teacher_mse, e.causal_mse), (0.0, 1.0));
}
