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

/// §13.4: outside the separable model greedy one-step selection is not optimal. Candidates
/// h1 = (1, 1), h2 = (0, 1) and a weak direct probe h3 = (0.4, 0), P = I, W = diag(1, 0),
/// r = 0.1, two queries: greedy takes h3 twice; the synergistic pair h1 + h2 is better.
#[test]
fn greedy_fails_when_queries_are_synergistic() {
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]));
    let cands =
        [DVector::from_vec(vec![1.0, 1.0]), DVector::from_vec(vec![0.0, 1.0]), DVector::from_vec(vec![0.4, 0.0])];
    let loss = |p: &DMatrix<f64>| (&w * p).trace();
    let mut p = DMatrix::identity(2, 2);
    let mut picks = vec![];
    for _ in 0..2 {
        let best = (0..3)
            .max_by(|&a, &b| query_value(&p, &w, &cands[a], 0.1).total_cmp(&query_value(&p, &w, &cands[b], 0.1)))
            .unwrap();
        p = after_query(&p, &cands[best], 0.1);
        picks.push(best);
    }
    let greedy = loss(&p);
    let exhaustive = (0..3)
        .flat_map(|a| (0..3).map(move |b| (a, b)))
        .map(|(a, b)| loss(&after_query(&after_query(&DMatrix::identity(2, 2), &cands[a], 0.1), &cands[b], 0.1)))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(picks, vec![2, 2]);
    assert!(greedy > 1.4 * exhaustive, "greedy {greedy} vs optimum {exhaustive}");
}

// ---------------------------------------------------------------------------------------
// P1: the finite predictive quotient.

fn p1_model(prior: [f64; 4]) -> belief::predictive::Finite {
    // Four hidden states, two actions, two outcomes. States 2 and 3 move and emit identically
    // under both actions: no experiment separates them. Action 0 (the "render" action) lands
    // every state with the same mass on {0, 1} and emits the same for 0 and 1, so its output
    // never sees how the mass splits between 0 and 1; action 1 does.
    let t0 = DMatrix::from_row_slice(
        4,
        4,
        &[0.1, 0.5, 0.2, 0.2, 0.5, 0.1, 0.1, 0.3, 0.4, 0.2, 0.1, 0.3, 0.4, 0.2, 0.1, 0.3],
    );
    let t1 = DMatrix::from_row_slice(
        4,
        4,
        &[0.7, 0.0, 0.3, 0.0, 0.0, 0.7, 0.0, 0.3, 0.5, 0.2, 0.15, 0.15, 0.5, 0.2, 0.15, 0.15],
    );
    let e0 = DMatrix::from_row_slice(4, 2, &[0.9, 0.1, 0.9, 0.1, 0.2, 0.8, 0.2, 0.8]);
    let e1 = DMatrix::from_row_slice(4, 2, &[0.9, 0.1, 0.1, 0.9, 0.5, 0.5, 0.5, 0.5]);
    // Action 2 re-prepares the predictive state from anywhere but keeps the {2, 3} split of
    // where it started: distinct histories (and posteriors) then share a class.
    let t2 = DMatrix::from_row_slice(
        4,
        4,
        &[0.3, 0.3, 0.4, 0.0, 0.3, 0.3, 0.0, 0.4, 0.3, 0.3, 0.2, 0.2, 0.3, 0.3, 0.2, 0.2],
    );
    let e2 = DMatrix::from_row_slice(4, 2, &[0.6, 0.4, 0.3, 0.7, 0.5, 0.5, 0.5, 0.5]);
    belief::predictive::Finite::new(vec![t0, t1, t2], vec![e0, e1, e2], DVector::from_vec(prior.to_vec())).unwrap()
}

/// P1: grouping histories by their predictions on every test (brute force, tests up to length
/// 4) gives exactly the quotient by the test span; it is strictly coarser than the posterior,
/// closed under every feasible extension, and a one-step output statistic is not sufficient.
#[test]
fn p1_quotient_is_the_coarsest_recursive_predictive_statistic() {
    use belief::predictive::{histories, partition, tests};
    let model = p1_model([0.4, 0.1, 0.3, 0.2]);
    let span = model.test_span();
    let all_tests = tests(&model, 4);
    // Independent check of the span: the rank of every test vector up to length 4.
    let stacked = DMatrix::from_columns(&all_tests.iter().map(|t| model.test_vector(t).unwrap()).collect::<Vec<_>>());
    assert_eq!(belief::orthonormal_span(&stacked, 1e-10).ncols(), span.ncols());
    assert_eq!(span.ncols(), 3, "states 2 and 3 are indistinguishable");
    let hs: Vec<_> = (0..=3).flat_map(|l| histories(&model, l)).collect();
    let posts: Vec<DVector<f64>> = hs.iter().map(|h| model.posterior(h).unwrap().unwrap()).collect();
    let brute: Vec<DVector<f64>> = posts
        .iter()
        .map(|b| DVector::from_iterator(all_tests.len(), all_tests.iter().map(|t| model.predict(b, t).unwrap())))
        .collect();
    let by_predictions = partition(&brute);
    let by_quotient = partition(&posts.iter().map(|b| model.class(&span, b).unwrap()).collect::<Vec<_>>());
    assert_eq!(by_predictions, by_quotient, "the quotient is exactly predictive equivalence");
    // Coarser than the posterior: a start that splits {2, 3} differently is a different
    // posterior with the same class, and agrees with this one on every test after every history.
    let other = p1_model([0.4, 0.1, 0.1, 0.4]);
    assert!((&model.prior - &other.prior).amax() > 0.1);
    for h in &hs {
        let (a, b) = (model.posterior(h).unwrap().unwrap(), other.posterior(h).unwrap().unwrap());
        assert!((model.class(&span, &a).unwrap() - model.class(&span, &b).unwrap()).amax() < 1e-12);
        assert!(
            all_tests.iter().all(|t| (model.predict(&a, t).unwrap() - model.predict(&b, t).unwrap()).abs() < 1e-12)
        );
    }
    // Recursive: equal classes stay equal after the same feasible extension.
    let mut pairs = 0;
    for i in 0..hs.len() {
        for j in i + 1..hs.len() {
            if by_quotient[i] != by_quotient[j] {
                continue;
            }
            for u in 0..model.actions() {
                for o in 0..model.outcomes() {
                    let (a, b) = (model.condition(&posts[i], u, o).unwrap(), model.condition(&posts[j], u, o).unwrap());
                    assert_eq!(a.is_some(), b.is_some());
                    if let (Some((a, pa)), Some((b, pb))) = (a, b) {
                        assert!((pa - pb).abs() < 1e-12);
                        assert!((model.class(&span, &a).unwrap() - model.class(&span, &b).unwrap()).amax() < 1e-9);
                        pairs += 1;
                    }
                }
            }
        }
    }
    assert!(pairs > 0, "some distinct histories share a class");
    let distinct_posteriors = partition(&posts).iter().max().unwrap() + 1;
    assert!(by_quotient.iter().max().unwrap() + 1 < distinct_posteriors, "fewer classes than posteriors");
    // A static output-only statistic (the current output: action 0's one-step predictions) is
    // not sufficient: histories agreeing on it differ in the class (and on action 1's future).
    let one_step = [vec![(0, 0)], vec![(0, 1)]];
    let key = |b: &DVector<f64>, ts: &[Vec<(usize, usize)>]| {
        DVector::from_iterator(ts.len(), ts.iter().map(|t| model.predict(b, t).unwrap()))
    };
    let by_output = partition(&posts.iter().map(|b| key(b, &one_step)).collect::<Vec<_>>());
    let confused = (0..hs.len())
        .any(|i| (i + 1..hs.len()).any(|j| by_output[i] == by_output[j] && by_quotient[i] != by_quotient[j]));
    assert!(confused, "the one-step statistic merges predictively different histories");
}

#[test]
fn p1_model_refuses_non_stochastic_rows() {
    let mut m = p1_model([0.25; 4]);
    m.transition[0][(0, 0)] = 0.5;
    assert!(matches!(
        belief::predictive::Finite::new(m.transition, m.emission, m.prior),
        Err(BeliefError::Parameter(_))
    ));
}

// ---------------------------------------------------------------------------------------
// P2: the linear query-closure quotient.

fn random_orthogonal(rng: &mut SceneRng, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0)).qr().q()
}

/// A 6-state family whose last two coordinates (before a random rotation) are invisible:
/// they never feed the visible ones and no channel reads them.
fn p2_family(rng: &mut SceneRng) -> (belief::closure::LinearFamily, DMatrix<f64>, DMatrix<f64>) {
    let (n, vis) = (6, 4);
    let rot = random_orthogonal(rng, n);
    let block = |rng: &mut SceneRng| {
        let mut a = DMatrix::from_fn(n, n, |_, _| rng.range(-0.6, 0.6));
        for r in 0..vis {
            for c in vis..n {
                a[(r, c)] = 0.0;
            }
        }
        &rot * a * rot.transpose()
    };
    let rows = |rng: &mut SceneRng, k: usize| {
        let mut m = DMatrix::from_fn(k, n, |_, _| rng.range(-1.0, 1.0));
        m.columns_mut(vis, n - vis).fill(0.0);
        m * rot.transpose()
    };
    let a = vec![block(rng), block(rng)];
    let b = vec![DVector::from_fn(n, |_, _| rng.range(-0.2, 0.2)), DVector::from_fn(n, |_, _| rng.range(-0.2, 0.2))];
    let q = vec![random_spd(rng, n) * 0.05, random_spd(rng, n) * 0.05];
    let (c, h) = (rows(rng, 1), rows(rng, 2));
    let stacked = DMatrix::from_rows(&c.row_iter().chain(h.row_iter()).map(|r| r.into_owned()).collect::<Vec<_>>());
    (belief::closure::LinearFamily::new(a, b, q, stacked).unwrap(), c, h)
}

/// P2: the quotient has the observable dimension (checked by brute force over action words),
/// its complement is invariant, and Kalman filtering in the quotient reproduces every output
/// and query prediction of the full filter along random action/observation sequences.
#[test]
fn p2_quotient_filters_exactly_and_is_minimal() {
    let mut rng = SceneRng::new("tests/belief/p2", Stream::Labels);
    for trial in 0..20 {
        let (fam, c, h) = p2_family(&mut rng);
        let quo = fam.quotient();
        // Brute force: rank of the rows times every action word up to length 6.
        let mut blocks = vec![fam.rows.clone()];
        let mut frontier = vec![fam.rows.clone()];
        for _ in 0..6 {
            frontier = frontier.iter().flat_map(|m| fam.a.iter().map(move |a| m * a)).collect();
            blocks.extend(frontier.iter().cloned());
        }
        let obs =
            DMatrix::from_rows(&blocks.iter().flat_map(|m| m.row_iter().map(|r| r.into_owned())).collect::<Vec<_>>());
        assert_eq!(quo.dim(), belief::orthonormal_span(&obs.transpose(), 1e-10).ncols(), "trial {trial}");
        assert_eq!(quo.dim(), 4, "trial {trial}: the invisible pair is removed, nothing else");
        let proj = DMatrix::identity(6, 6) - &quo.u * quo.u.transpose();
        for a in &fam.a {
            assert!((quo.u.transpose() * a * &proj).amax() < 1e-10, "trial {trial}: 𝒩 is invariant");
        }
        // Filter both ways along one random path.
        let mut full =
            Gaussian::new(DVector::from_fn(6, |_, _| rng.range(-1.0, 1.0)), random_spd(&mut rng, 6)).unwrap();
        let mut small = quo.belief(&full).unwrap();
        let (cz, hz) = (quo.rows(&c).unwrap(), quo.rows(&h).unwrap());
        let r = DMatrix::identity(2, 2) * 0.3;
        for _ in 0..10 {
            let u = rng.below(2) as usize;
            full = full.predict(&fam.a[u], &fam.b[u], &fam.q[u]).unwrap();
            let (az, bz, qz) = quo.dynamics(&fam.a[u], &fam.b[u], &fam.q[u]).unwrap();
            small = small.predict(&az, &bz, &qz).unwrap();
            for (rows, rz) in [(&c, &cz), (&h, &hz)] {
                assert!((rows * &full.m - rz * &small.m).amax() < 1e-9, "trial {trial}: predicted means");
                assert!((rows * &full.p * rows.transpose() - rz * &small.p * rz.transpose()).amax() < 1e-9);
            }
            let o = DVector::from_fn(2, |_, _| rng.range(-1.0, 1.0));
            full = full.update(&h, &r, &o).unwrap();
            small = small.update(&hz, &r, &o).unwrap();
        }
    }
}

/// §5.3 through P2: closing only the output row x1 drops the nuisance x2, which the later
/// query y = x1 + x2 reads; keeping the query row restores it (E5's 0.52381 vs 0.09091).
#[test]
fn p2_output_only_closure_misses_the_query_nuisance() {
    let id = DMatrix::identity(2, 2);
    let fam = |rows: DMatrix<f64>| {
        belief::closure::LinearFamily::new(vec![id.clone()], vec![DVector::zeros(2)], vec![DMatrix::zeros(2, 2)], rows)
            .unwrap()
    };
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    let h = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let output_only = fam(c.clone()).quotient();
    assert_eq!(output_only.dim(), 1);
    assert!((&h - &h * &output_only.u * output_only.u.transpose()).amax() > 0.5, "the query leaves the quotient");
    let both = fam(DMatrix::from_rows(&[c.row(0).into_owned(), h.row(0).into_owned()])).quotient();
    assert_eq!(both.dim(), 2);
}

// ---------------------------------------------------------------------------------------
// P6, P7, P8, eq. 21, §15.

fn random_passive_reciprocal(rng: &mut SceneRng, n: usize) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| rng.range(0.0, 1.0));
    let s = &a + a.transpose();
    let max_col = s.column_iter().map(|c| c.sum()).fold(0.0, f64::max);
    s * (rng.range(0.3, 1.0) / max_col)
}

/// P6: area mixtures keep eq. 19's properties; a footprint integrated point by point gives the
/// same operator; weights outside the simplex are refused (and would break passivity).
#[test]
fn p6_area_mixtures_are_realizable_and_keep_eq19() {
    use belief::optics::{area_mixture, properties};
    let mut rng = SceneRng::new("tests/belief/p6", Stream::Labels);
    let all = belief::optics::Properties { nonnegative: true, passive: true, reciprocal: true };
    for _ in 0..100 {
        let k = 2 + rng.below(4) as usize;
        let ts: Vec<DMatrix<f64>> = (0..k).map(|_| random_passive_reciprocal(&mut rng, 5)).collect();
        let raw: Vec<f64> = (0..k).map(|_| rng.range(0.01, 1.0)).collect();
        let alpha: Vec<f64> = raw.iter().map(|a| a / raw.iter().sum::<f64>()).collect();
        let parts: Vec<(f64, &DMatrix<f64>)> = alpha.iter().cloned().zip(&ts).collect();
        let mix = area_mixture(&parts).unwrap();
        assert!(ts.iter().all(|t| properties(t) == all));
        assert_eq!(properties(&mix), all);
        // Footprint quadrature: patch k covers [Σ_{i<k} α_i, Σ_{i≤k} α_i) of the unit interval.
        let m = 20_000;
        let mut quad = DMatrix::zeros(5, 5);
        for i in 0..m {
            let x = (i as f64 + 0.5) / m as f64;
            let mut acc = 0.0;
            let patch = alpha.iter().position(|a| {
                acc += a;
                x < acc
            });
            quad += &ts[patch.unwrap_or(k - 1)] / m as f64;
        }
        assert!((&quad - &mix).amax() < 1e-3 * k as f64);
    }
    let t = random_passive_reciprocal(&mut rng, 5) * 0.0 + DMatrix::identity(5, 5) * 0.9;
    let z = DMatrix::zeros(5, 5);
    assert!(area_mixture(&[(1.5, &t), (-0.5, &z)]).is_err(), "not a tiling");
    assert!(!properties(&(&t * 1.5 - &z * 0.5)).passive, "the affine combination is not passive");
    assert!(area_mixture(&[(0.5, &t), (0.4, &z)]).is_err(), "fractions must sum to one");
}

/// P7, eq. 23: pooling every group's information never increases any PSD-weighted risk
/// relative to one group; the scalar M x n example; broadcasting closes the gap.
#[test]
fn p7_shared_evidence_dominates_each_group() {
    use belief::evidence::pooled_covariance;
    let mut rng = SceneRng::new("tests/belief/p7", Stream::Labels);
    for _ in 0..100 {
        let n = 4;
        let lambda0 = random_spd(&mut rng, n);
        let infos: Vec<DMatrix<f64>> = (0..3)
            .map(|_| {
                let h = DMatrix::from_fn(1 + rng.below(2) as usize, n, |_, _| rng.range(-1.0, 1.0));
                h.transpose() * h / rng.range(0.1, 2.0)
            })
            .collect();
        let refs: Vec<&DMatrix<f64>> = infos.iter().collect();
        let shared = pooled_covariance(&lambda0, &refs).unwrap();
        for g in &infos {
            let own = pooled_covariance(&lambda0, &[g]).unwrap();
            assert!((&own - &shared).symmetric_eigen().eigenvalues.min() > -1e-10, "P_shared ⪯ P_i");
            let w = random_spd(&mut rng, n);
            assert!((&w * &shared).trace() <= (&w * &own).trace() + 1e-10);
        }
    }
    // Scalar: M = 8 groups of n = 5 measurements (σ² = 2) under a nearly flat prior.
    let (m, n, s2) = (8.0, 5.0, 2.0);
    let flat = DMatrix::from_element(1, 1, 1e-12);
    let group = DMatrix::from_element(1, 1, n / s2);
    let groups = vec![&group; 8];
    let shared = pooled_covariance(&flat, &groups).unwrap()[(0, 0)];
    let own = pooled_covariance(&flat, &[&group]).unwrap()[(0, 0)];
    assert!((shared - s2 / (m * n)).abs() < 1e-9 && (own - s2 / n).abs() < 1e-9);
    // A "separate" estimator that is broadcast all M n samples is the shared one.
    let broadcast = DMatrix::from_element(1, 1, m * n / s2);
    assert!((pooled_covariance(&flat, &[&broadcast]).unwrap()[(0, 0)] - shared).abs() < 1e-12);
}

/// P8, eq. 24: the formula equals n sequential updates; the sample requirement is exactly
/// minimal (including at exact integers); memory reduces it but not below zero; a gap adds
/// g q whatever the history (the floor); discarding old observations never helps.
#[test]
fn p8_persistence_requirement_and_floor() {
    use belief::evidence::{after_gap, persistence_variance, required_observations, still_required};
    let mut rng = SceneRng::new("tests/belief/p8", Stream::Labels);
    for _ in 0..500 {
        let (p0, s2) = (rng.range(0.05, 2.0), rng.range(0.01, 1.0));
        let n = rng.below(50);
        let mut p = DMatrix::from_element(1, 1, p0);
        for _ in 0..n {
            p = after_query(&p, &DVector::from_element(1, 1.0), s2);
        }
        assert!((p[(0, 0)] - persistence_variance(p0, s2, n).unwrap()).abs() < 1e-12);
        let eps = rng.range(0.001, 1.0) * p0;
        let k = required_observations(p0, s2, eps).unwrap();
        assert!(persistence_variance(p0, s2, k).unwrap() <= eps);
        assert!(k == 0 || persistence_variance(p0, s2, k - 1).unwrap() > eps, "minimal");
        let old = rng.below(2 * k + 2);
        assert_eq!(still_required(p0, s2, eps, old).unwrap(), k.saturating_sub(old));
        // Discarding the older half of n observations leaves a larger variance.
        assert!(persistence_variance(p0, s2, n / 2).unwrap() >= persistence_variance(p0, s2, n).unwrap());
    }
    // Exact integer boundary: p0 = 1, σ² = 1, ε = 1/4 needs exactly 3.
    assert_eq!(required_observations(1.0, 1.0, 0.25).unwrap(), 3);
    assert!(required_observations(1.0, 0.0, 0.25).is_err());
    // The floor: after a gap of g steps of a random walk, the variance is at least g q
    // however many observations came before (checked with the filter's predict step).
    let (q, g) = (0.01, 30);
    for n in [0, 10, 1_000, 1_000_000] {
        let mut b = Gaussian::new(
            DVector::zeros(1),
            DMatrix::from_element(1, 1, persistence_variance(0.09, 0.0144, n).unwrap()),
        )
        .unwrap();
        for _ in 0..g {
            b = b.predict(&DMatrix::identity(1, 1), &DVector::zeros(1), &DMatrix::from_element(1, 1, q)).unwrap();
        }
        assert!((b.p[(0, 0)] - after_gap(persistence_variance(0.09, 0.0144, n).unwrap(), q, g).unwrap()).abs() < 1e-12);
        assert!(b.p[(0, 0)] >= g as f64 * q);
    }
}

/// Eq. 21: Δ* minimises J on a fine grid; a simulated periodic-refresh cost per unit time
/// (age-growing risk tr(W(P₀ + aQ))) equals J(Δ) + λ tr(W P₀); the legal tick choice is the
/// brute-force best legal interval; α = 0 gives no periodic refresh.
#[test]
fn eq21_update_interval_minimises_the_age_cost() {
    use belief::evidence::UpdateInterval;
    let mut rng = SceneRng::new("tests/belief/eq21", Stream::Labels);
    for _ in 0..50 {
        let (w, q, p0) = (random_spd(&mut rng, 3), random_spd(&mut rng, 3) * 0.01, random_spd(&mut rng, 3));
        let (refresh_cost, lambda) = (rng.range(0.1, 5.0), rng.range(0.1, 3.0));
        let rule = UpdateInterval::new(refresh_cost, lambda, UpdateInterval::alpha(&w, &q)).unwrap();
        let star = rule.optimum().unwrap();
        let grid_best = (1..20_000)
            .map(|i| i as f64 * star * 4.0 / 20_000.0)
            .min_by(|a, b| rule.objective(*a).total_cmp(&rule.objective(*b)))
            .unwrap();
        assert!((grid_best - star).abs() <= star * 4.0 / 20_000.0 + 1e-12);
        // Simulate 200 periods at Δ = 0.7 Δ* with 1,000 steps each (midpoint rule in age).
        let delta = 0.7 * star;
        let steps = 1000;
        let mut cost = 0.0;
        for _ in 0..200 {
            cost += refresh_cost;
            for s in 0..steps {
                let age = (s as f64 + 0.5) * delta / steps as f64;
                cost += lambda * (&w * (&p0 + &q * age)).trace() * delta / steps as f64;
            }
        }
        let per_time = cost / (200.0 * delta);
        let predicted = rule.objective(delta) + lambda * (&w * &p0).trace();
        assert!((per_time - predicted).abs() < 1e-9 * predicted.abs().max(1.0), "{per_time} vs {predicted}");
        let (tick, deadline) = (star / rng.range(1.5, 6.0), star * rng.range(0.5, 3.0));
        let legal = rule.legal_optimum(tick, deadline).unwrap().unwrap();
        let brute = (1..=((deadline / tick).floor().max(1.0) as usize))
            .map(|k| k as f64 * tick)
            .min_by(|a, b| rule.objective(*a).total_cmp(&rule.objective(*b)))
            .unwrap();
        assert!((rule.objective(legal) - rule.objective(brute)).abs() < 1e-12);
    }
    assert_eq!(UpdateInterval::new(1.0, 1.0, 0.0).unwrap().optimum(), None);
}

/// §15: updating with the decorrelated added channel after the base channel equals the joint
/// update; treating the correlated channel as independent double counts (too small P).
#[test]
fn decorrelated_channel_equals_the_joint_update() {
    use belief::evidence::decorrelate;
    let mut rng = SceneRng::new("tests/belief/decorrelate", Stream::Labels);
    for _ in 0..100 {
        let n = 3;
        let g = Gaussian::new(DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0)), random_spd(&mut rng, n)).unwrap();
        let (ko, ks) = (2, 1 + rng.below(2) as usize);
        let (ho, hs) = (
            DMatrix::from_fn(ko, n, |_, _| rng.range(-1.0, 1.0)),
            DMatrix::from_fn(ks, n, |_, _| rng.range(-1.0, 1.0)),
        );
        let r = random_spd(&mut rng, ko + ks);
        let (o, s) =
            (DVector::from_fn(ko, |_, _| rng.range(-1.0, 1.0)), DVector::from_fn(ks, |_, _| rng.range(-1.0, 1.0)));
        let h = DMatrix::from_rows(&ho.row_iter().chain(hs.row_iter()).map(|x| x.into_owned()).collect::<Vec<_>>());
        let joint = g.update(&h, &r, &DVector::from_iterator(ko + ks, o.iter().chain(s.iter()).cloned())).unwrap();
        let (roo, rss, rso) = (
            r.view((0, 0), (ko, ko)).into_owned(),
            r.view((ko, ko), (ks, ks)).into_owned(),
            r.view((ko, 0), (ks, ko)).into_owned(),
        );
        let first = g.update(&ho, &roo, &o).unwrap();
        let d = decorrelate(&o, &ho, &roo, &s, &hs, &rss, &rso).unwrap();
        let seq = first.update(&d.h, &d.r, &d.s).unwrap();
        assert!((&joint.m - &seq.m).amax() < 1e-9 && (&joint.p - &seq.p).amax() < 1e-9);
        let naive = first.update(&hs, &rss, &s).unwrap();
        let w = DMatrix::identity(n, n);
        // Naive treats correlated noise as fresh: its reported risk is not the joint one.
        assert!((naive.risk(&w) - joint.risk(&w)).abs() > 1e-6 || rso.amax() < 1e-3);
    }
}

// ---------------------------------------------------------------------------------------
// P9, P10, P12 (R4-R6).

/// P9, eq. 25: the leading eigenvectors of K attain the trailing-spectrum distortion; no
/// random orthonormal basis does better; the distortion formula matches Monte Carlo for any
/// basis; full rank is lossless.
#[test]
fn p9_transform_coding_optimum_is_the_trailing_spectrum() {
    use belief::coding::Source;
    let mut rng = SceneRng::new("tests/belief/p9", Stream::Labels);
    let mut normal = belief::Normal::new("tests/belief/p9/draws");
    for trial in 0..20 {
        let d = 6;
        let src = Source::new(
            DVector::from_fn(d, |_, _| rng.range(-1.0, 1.0)),
            &random_spd(&mut rng, d),
            &random_spd(&mut rng, d),
        )
        .unwrap();
        for r in 0..=d {
            let u = src.optimal_basis(r);
            assert!((src.distortion(&u).unwrap() - src.optimal_distortion(r)).abs() < 1e-9, "trial {trial} r {r}");
            for _ in 0..50 {
                let g = DMatrix::from_fn(d, r.max(1), |_, _| rng.range(-1.0, 1.0)).qr().q().columns(0, r).into_owned();
                assert!(src.distortion(&g).unwrap() >= src.optimal_distortion(r) - 1e-9);
            }
        }
        assert!(src.optimal_distortion(d).abs() < 1e-9);
        // Monte Carlo of a random rank-2 basis against its formula.
        let u = DMatrix::from_fn(d, 2, |_, _| rng.range(-1.0, 1.0)).qr().q().columns(0, 2).into_owned();
        let draws = 20_000;
        let errs: Vec<f64> = (0..draws)
            .map(|_| {
                let s = normal.gaussian(&src.m, &src.sigma_half);
                let e = &s - src.reconstruct(&u, &s).unwrap();
                (e.transpose() * &src.w * &e)[(0, 0)]
            })
            .collect();
        let mean = errs.iter().sum::<f64>() / draws as f64;
        let sd = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
        assert!((mean - src.distortion(&u).unwrap()).abs() < 4.0 * sd / (draws as f64).sqrt(), "trial {trial}");
    }
    let bad = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.0]));
    assert!(Source::new(DVector::zeros(2), &bad, &DMatrix::identity(2, 2)).is_err(), "Σ must be positive definite");
}

/// P10, eq. 26: along random contractive affine updates with bounded injected errors the
/// discrepancy stays under the bound; the bound is attained in the aligned scalar case; the
/// output bound follows through a Lipschitz decoder; an expanding update escapes any bound
/// and is refused.
#[test]
fn p10_propagation_bound_holds_is_tight_and_needs_contraction() {
    use belief::contraction::{asymptotic_output_bound, state_bound};
    let mut rng = SceneRng::new("tests/belief/p10", Stream::Labels);
    for _ in 0..100 {
        let (n, steps) = (3, 40);
        let rho = rng.range(0.0, 0.99);
        let rot = random_orthogonal(&mut rng, n);
        let eps: Vec<f64> = (0..steps).map(|_| rng.range(0.0, 0.1)).collect();
        let (mut z, mut zt) =
            (DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0)), DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0)));
        let bound = state_bound(rho, (&z - &zt).norm(), &eps).unwrap();
        let (lip, delta) = (rng.range(0.5, 2.0), rng.range(0.0, 0.05));
        for t in 0..steps {
            let b = DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0));
            z = &rot * &z * rho + &b;
            let dir = DVector::from_fn(n, |_, _| rng.range(-1.0, 1.0)).normalize();
            zt = &rot * &zt * rho + &b + dir * eps[t];
            let e = (&z - &zt).norm();
            assert!(e <= bound[t + 1] + 1e-12);
            // Decoder D(z) = lip * sin(z₀) with error δ: |D̃(z̃) - D(z)| ≤ lip e + δ.
            let out = ((lip * zt[0].sin() + delta) - lip * z[0].sin()).abs();
            assert!(out <= lip * e + delta + 1e-12);
        }
        assert!(
            bound[steps]
                <= asymptotic_output_bound(rho, 0.1, 1.0, 0.0).unwrap() + rho.powi(steps as i32) * bound[0] + 1e-12
        );
    }
    // Tight: scalar F(z) = ρ z, errors ε always pushing the discrepancy outward.
    let (rho, eps, e0) = (0.8, 0.05, 1.0);
    let bound = state_bound(rho, e0, &[eps; 30]).unwrap();
    let mut e = e0;
    for b in bound.iter().skip(1) {
        e = rho * e + eps;
        assert!((e - b).abs() < 1e-12);
    }
    // ρ ≥ 1: no bound; an expanding mode amplifies a tiny error without limit.
    assert!(state_bound(1.1, 0.0, &[0.01]).is_err() && asymptotic_output_bound(1.0, 0.1, 1.0, 0.0).is_err());
    let grown = (0..100).fold(0.0, |e, _| 1.1 * e + 0.001);
    assert!(grown > 100.0 * 0.001 / (1.0 - 0.9), "{grown}");
}

/// All ordered n-tuples of term indices with their probability under q.
fn draw_tuples(q: &[f64], n: usize) -> Vec<(Vec<usize>, f64)> {
    (0..n).fold(vec![(vec![], 1.0)], |acc, _| {
        acc.into_iter()
            .flat_map(|(t, p)| (0..q.len()).map(move |j| ([t.clone(), vec![j]].concat(), p * q[j])))
            .collect()
    })
}

/// P12, R4: G is PSD and equals, entry by entry, the quadratic form of the corrected
/// estimator's error enumerated over every draw tuple, so tr(G P) is the posterior-averaged
/// risk for every P; it is not the plug-in metric Cᵀ Q C, and the best query under R6 can
/// differ from the best under the plug-in metric. R5: G_future prices the future risk of a
/// query through the dynamics exactly.
#[test]
fn p12_residual_metric_prices_the_corrected_risk() {
    use belief::residual::{future_metric, residual_metric};
    let mut rng = SceneRng::new("tests/belief/p12", Stream::Labels);
    for _ in 0..30 {
        let (dim, k) = (3, 4);
        let c = DMatrix::from_fn(dim, k, |_, _| rng.range(-1.0, 1.0));
        let raw: Vec<f64> = (0..k).map(|_| rng.range(0.05, 1.0)).collect();
        let q: Vec<f64> = raw.iter().map(|x| x / raw.iter().sum::<f64>()).collect();
        let qm = random_spd(&mut rng, dim);
        for n in 1..=2 {
            let g = residual_metric(&c, &q, &qm, n).unwrap();
            assert!(g.clone().symmetric_eigen().eigenvalues.min() > -1e-10, "G ⪰ 0");
            // Y - I = B d with d = x - m; enumerate B over every tuple.
            let mut m = DMatrix::zeros(k, k);
            for (t, p) in draw_tuples(&q, n) {
                let mut b = -c.clone();
                for &j in &t {
                    let mut col = b.column_mut(j);
                    col += c.column(j) / (q[j] * n as f64);
                }
                m += b.transpose() * &qm * &b * p;
            }
            assert!((&m - &g).amax() < 1e-9, "R4 is the enumerated quadratic form");
        }
        // R5 / R6 through the dynamics.
        let p = random_spd(&mut rng, k);
        let horizon: Vec<(f64, DMatrix<f64>, DMatrix<f64>)> = (0..3)
            .map(|_| {
                (
                    rng.range(0.1, 1.0),
                    DMatrix::from_fn(k, k, |_, _| rng.range(-0.5, 0.5)),
                    residual_metric(&c, &q, &qm, 2).unwrap(),
                )
            })
            .collect();
        let gf = future_metric(&horizon).unwrap();
        let a = DVector::from_fn(k, |_, _| rng.range(-1.0, 1.0));
        let r = rng.range(0.05, 1.0);
        let prior = Gaussian::new(DVector::zeros(k), p.clone()).unwrap();
        let post = Gaussian::new(DVector::zeros(k), after_query(&p, &a, r)).unwrap();
        let noise = random_spd(&mut rng, k) * 0.1;
        let future_risk = |b: &Gaussian| -> f64 {
            horizon
                .iter()
                .map(|(w, phi, g)| w * (g * b.predict(phi, &DVector::zeros(k), &noise).unwrap().p).trace())
                .sum()
        };
        let direct = future_risk(&prior) - future_risk(&post);
        assert!((query_value(&p, &gf, &a, r) - direct).abs() < 1e-9 * direct.abs().max(1.0), "R6");
    }
    // The output contract decides the best query: two unit terms, q = (0.9, 0.1), P = diag(2, 1).
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let g = residual_metric(&c, &[0.9, 0.1], &DMatrix::identity(1, 1), 1).unwrap();
    let plug_in = c.transpose() * &c;
    let p = DMatrix::from_diagonal(&DVector::from_vec(vec![2.0, 1.0]));
    let (e1, e2) = (DVector::from_vec(vec![1.0, 0.0]), DVector::from_vec(vec![0.0, 1.0]));
    assert!(query_value(&p, &plug_in, &e1, 0.1) > query_value(&p, &plug_in, &e2, 0.1), "plug-in prefers term 1");
    assert!(query_value(&p, &g, &e2, 0.1) > query_value(&p, &g, &e1, 0.1), "the corrected estimator needs term 2");
    assert!(residual_metric(&c, &[1.0, 0.0], &DMatrix::identity(1, 1), 1).is_err(), "full support");
}

// ---------------------------------------------------------------------------------------
// The witnesses E1, E2, E4, E6 (structure, not the paper's numbers).

/// E1/E2 on three seeds: frame = screen on the first return (no overlap with the diversion);
/// world = versioned when nothing changed and is better than screen over the return; after
/// the hidden change the stale world is several times worse and versioned = screen exactly.
#[test]
fn e1_e2_persistence_helps_and_stale_memory_hurts() {
    use belief::atlas::{METHODS, Method, simulate};
    let at = |m: Method| METHODS.iter().position(|&x| x == m).unwrap();
    for seed in 0..3 {
        let (e1, _) = simulate(seed, false, false);
        let (e2, _) = simulate(seed, true, false);
        let mean = |r: &belief::atlas::Run, m: Method| {
            r.return_mse[at(m)].iter().sum::<f64>() / r.return_mse[at(m)].len() as f64
        };
        assert_eq!(e1.return_mse[at(Method::Frame)][0], e1.return_mse[at(Method::Screen)][0]);
        assert_eq!(e1.return_mse[at(Method::World)], e1.return_mse[at(Method::Versioned)]);
        assert!(mean(&e1, Method::World) < 0.9 * mean(&e1, Method::Screen));
        assert!(e1.return_mse[at(Method::World)][0] < e1.return_mse[at(Method::Screen)][0]);
        assert_eq!(e2.return_mse[at(Method::Versioned)], e2.return_mse[at(Method::Screen)]);
        assert!(e2.return_mse[at(Method::World)][0] > 2.0 * e2.return_mse[at(Method::Screen)][0]);
        assert!(
            METHODS.iter().all(|&m| e1.return_mse[at(m)].len() == belief::atlas::RETURN),
            "one error per return frame"
        );
    }
}

/// E4: the Monte Carlo distortion of the optimal code lies within its sampling error of eq. 25;
/// the optimal code beats the W-blind code, which beats the mean random transform.
#[test]
fn e4_optimal_code_matches_eq25_and_beats_the_comparators() {
    let r = belief::witness::e4(20_000, 200);
    assert!((r.measured - r.predicted).abs() < 0.03 * r.predicted, "{} vs {}", r.measured, r.predicted);
    assert!(r.predicted < r.unweighted_predicted && r.unweighted_predicted < r.random.1);
    assert!(r.random.0 >= r.predicted);
    assert!((r.predicted - belief::witness::e4_source().optimal_distortion(4)).abs() < 1e-12);
}

/// E6: the correct and decorrelated updates report the same risk, which Monte Carlo confirms;
/// the independence assumption reports less than its exact realised risk, which Monte Carlo
/// confirms too.
#[test]
fn e6_independence_assumption_understates_its_risk() {
    let r = belief::witness::e6(50_000);
    assert!((r.correct_predicted - r.decorrelated_predicted).abs() < 1e-12);
    let se = 2.0 * 0.9 / (50_000f64).sqrt() * 4.0;
    assert!((r.correct_measured - r.correct_predicted).abs() < se);
    assert!((r.independent_measured - r.independent_exact).abs() < se);
    assert!(r.independent_exact > 1.05 * r.independent_predicted && r.understatement > 0.05);
}

/// E5's double counting: one ray (noise 0.1) counted twenty times reports variance 0.004975,
/// but the estimate it produces errs by far more than the correct single-ray posterior
/// variance 1/11: the report understates the actual error about twentyfold.
#[test]
fn double_counting_one_ray_understates_the_error() {
    let e = e5();
    let correct = 1.0 / (1.0 + 1.0 / 0.1);
    let (k, reported, actual) = *e.double_counting.last().unwrap();
    assert_eq!(k, 20);
    assert!((reported - e.variance_counted_twenty_times).abs() < 1e-15);
    assert!(actual > correct && actual > 19.0 * reported, "reported {reported}, actual {actual}");
    // Monte Carlo of that estimator confirms its actual error.
    let mut normal = belief::Normal::new("tests/belief/double-counting");
    let gain = 1.0 - reported;
    let draws = 100_000;
    let mse = (0..draws)
        .map(|_| {
            let x = normal.draw();
            let o = x + 0.1f64.sqrt() * normal.draw();
            (x - gain * o).powi(2)
        })
        .sum::<f64>()
        / draws as f64;
    assert!((mse - actual).abs() < 0.01 * actual, "{mse} vs {actual}");
    // Counting it once is exact.
    assert!((e.double_counting[0].1 - correct).abs() < 1e-15 && (e.double_counting[0].2 - correct).abs() < 1e-12);
}

/// Every belief-layer constructor and operation refuses bad input with a typed error.
#[test]
fn belief_layer_bad_inputs_are_typed_errors() {
    use belief::evidence::{UpdateInterval, after_gap, decorrelate, persistence_variance, required_observations};
    let model = p1_model([0.25; 4]);
    assert!(matches!(model.condition(&model.prior, 7, 0), Err(BeliefError::Parameter(_))));
    assert!(matches!(model.predict(&DVector::zeros(3), &[]), Err(BeliefError::Shape(_))));
    assert!(model.posterior(&[(0, 5)]).is_err() && model.test_vector(&[(3, 0)]).is_err());
    let id = DMatrix::identity(2, 2);
    let fam =
        belief::closure::LinearFamily::new(vec![id.clone()], vec![DVector::zeros(2)], vec![id.clone()], id.clone());
    let quo = fam.unwrap().quotient();
    assert!(quo.dynamics(&DMatrix::identity(3, 3), &DVector::zeros(2), &id).is_err());
    assert!(quo.rows(&DMatrix::zeros(1, 3)).is_err());
    let nan = DMatrix::from_element(2, 2, f64::NAN);
    assert!(
        belief::closure::LinearFamily::new(vec![nan], vec![DVector::zeros(2)], vec![id.clone()], id.clone()).is_err()
    );
    let src = belief::coding::Source::new(DVector::zeros(2), &id, &id).unwrap();
    assert!(
        matches!(src.distortion(&DMatrix::from_element(2, 1, 1.0)), Err(BeliefError::Parameter(_))),
        "not orthonormal"
    );
    assert!(src.reconstruct(&DMatrix::identity(3, 1), &DVector::zeros(3)).is_err());
    assert!(belief::coding::Source::new(DVector::zeros(2), &id, &(-&id)).is_err(), "W must be PSD");
    assert!(persistence_variance(0.0, 1.0, 3).is_err() && persistence_variance(1.0, f64::INFINITY, 3).is_err());
    assert!(required_observations(1.0, 1.0, -0.5).is_err() && after_gap(-1.0, 0.1, 3).is_err());
    assert!(UpdateInterval::new(0.0, 1.0, 1.0).is_err() && UpdateInterval::new(1.0, 1.0, -1.0).is_err());
    assert!(UpdateInterval::new(1.0, 1.0, 1.0).unwrap().legal_optimum(0.0, 1.0).is_err());
    let one = DMatrix::identity(1, 1);
    let v = DVector::zeros(1);
    assert!(decorrelate(&v, &one, &id, &v, &one, &one, &one).is_err(), "R_oo of the wrong size");
    assert!(belief::residual::future_metric(&[]).is_err());
    assert!(belief::optics::area_mixture(&[]).is_err());
    assert!(belief::contraction::state_bound(f64::NAN, 0.0, &[]).is_err());
}
