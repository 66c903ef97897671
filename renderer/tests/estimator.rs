//! The correction boundary's mathematics, checked by exhaustive enumeration of every draw
//! sequence, not by sampling (paper §19.4-19.8).

use datagen::rng::{SceneRng, Stream};
use renderer::Rgb;
use renderer::audit::{exact_sum, iid_risk};
use renderer::estimator::{EstimatorError, Frozen, PhysicalQueries};

/// A fixed physical answer table for the enumerations.
struct Table<'a>(&'a [bool]);
impl PhysicalQueries for Table<'_> {
    fn query(&mut self, j: usize) -> bool {
        self.0[j]
    }
}

/// Every ordered n-tuple of terms with its probability under q.
fn tuples(q: &[f64], n: usize) -> Vec<(Vec<usize>, f64)> {
    let mut out = vec![(vec![], 1.0)];
    for _ in 0..n {
        out = out
            .into_iter()
            .flat_map(|(t, p)| (0..q.len()).map(move |j| ([t.clone(), vec![j]].concat(), p * q[j])))
            .collect();
    }
    out
}

/// R1 for a given draw tuple, through the public API: a uniform inside each drawn term's
/// CDF interval selects it.
fn estimate_for(frozen: &Frozen<'_>, vis: &[bool], draws: &[usize]) -> Rgb {
    let q = frozen.proposal();
    let us: Vec<f64> = draws.iter().map(|&j| q[..j].iter().sum::<f64>() + 0.5 * q[j]).collect();
    let batch = frozen.sample(&us, &mut Table(vis));
    assert_eq!(batch.observations().iter().map(|o| o.term).collect::<Vec<_>>(), draws);
    frozen.correct(&batch)
}

struct Case {
    b: Vec<Rgb>,
    vis: Vec<bool>,
    h: Vec<Rgb>,
    w: Vec<f64>,
}

fn random_case(rng: &mut SceneRng, k: usize, scale: f64) -> Case {
    Case {
        b: (0..k)
            .map(|_| [rng.range(0.0, 1.0) * scale, rng.range(0.0, 1.0) * scale, rng.range(0.0, 1.0) * scale])
            .collect(),
        vis: (0..k).map(|_| rng.uniform() < 0.6).collect(),
        // Adversarial controls: any sign, far from the truth.
        h: (0..k)
            .map(|_| [rng.range(-3.0, 3.0) * scale, rng.range(-3.0, 3.0) * scale, rng.range(-3.0, 3.0) * scale])
            .collect(),
        // Proposals from near-degenerate to uniform.
        w: (0..k).map(|_| rng.range(1e-3, 1.0).powi(3)).collect(),
    }
}

fn f_of(c: &Case) -> Vec<Rgb> {
    c.b.iter().zip(&c.vis).map(|(b, &v)| b.map(|x| x * v as u8 as f64)).collect()
}

#[test]
fn r1_is_unbiased_for_arbitrary_controls_by_enumeration() {
    let mut rng = SceneRng::new("tests/estimator/r1", Stream::Labels);
    for trial in 0..60 {
        let scale = 10f64.powi((trial % 17) as i32 - 8); // 1e-8 .. 1e8
        let k = 2 + trial % 5;
        let c = random_case(&mut rng, k, scale);
        let frozen = Frozen::with_control(c.b.clone(), c.h.clone(), &c.w).unwrap();
        let i = exact_sum(&f_of(&c));
        for n in 1..=3 {
            let mut mean = [0.0; 3];
            for (draws, p) in tuples(frozen.proposal(), n) {
                let y = estimate_for(&frozen, &c.vis, &draws);
                (0..3).for_each(|ch| mean[ch] += p * y[ch]);
            }
            for ch in 0..3 {
                // The natural magnitude of one sampled term's weighted residual.
                let tol =
                    1e-10 * (0..k).map(|j| (c.b[j][ch].abs() + c.h[j][ch].abs()) / frozen.proposal()[j]).sum::<f64>();
                assert!((mean[ch] - i[ch]).abs() <= tol, "trial {trial} n {n}: E[Y] {} vs I {}", mean[ch], i[ch]);
            }
        }
    }
}

#[test]
fn r2_matches_brute_force_enumeration() {
    let mut rng = SceneRng::new("tests/estimator/r2", Stream::Labels);
    for trial in 0..60 {
        let scale = 10f64.powi((trial % 9) as i32 - 4);
        let c = random_case(&mut rng, 2 + trial % 5, scale);
        let frozen = Frozen::with_control(c.b.clone(), c.h.clone(), &c.w).unwrap();
        let f = f_of(&c);
        let i = exact_sum(&f);
        for n in 1..=3 {
            let mut mse = 0.0;
            for (draws, p) in tuples(frozen.proposal(), n) {
                let y = estimate_for(&frozen, &c.vis, &draws);
                mse += p * (0..3).map(|ch| (y[ch] - i[ch]).powi(2)).sum::<f64>() / 3.0;
            }
            let r2 = iid_risk(&frozen, &f, n);
            assert!(
                (r2 - mse).abs() <= 1e-9 * mse.max(1e-300) + 1e-300,
                "trial {trial} n {n}: R2 {r2:e} vs enumerated {mse:e}"
            );
        }
    }
}

#[test]
fn r2_centred_form_survives_a_nearly_exact_control() {
    // h = f + tiny noise at a large scale: S - R^2 would cancel to garbage; the centred form
    // keeps relative accuracy (checked against enumeration in the same precision).
    let b = vec![[1e8, 2e8, 3e8], [4e8, 5e8, 6e8], [7e8, 8e8, 9e8]];
    let vis = [true, false, true];
    let f: Vec<Rgb> = b.iter().zip(&vis).map(|(b, &v)| b.map(|x| x * v as u8 as f64)).collect();
    let h: Vec<Rgb> = f.iter().enumerate().map(|(j, x)| x.map(|v| v + 1e-3 * (j as f64 + 1.0))).collect();
    let frozen = Frozen::with_control(b, h, &[0.2, 0.3, 0.5]).unwrap();
    let r2 = iid_risk(&frozen, &f, 1);
    let mut mse = 0.0;
    for (draws, p) in tuples(frozen.proposal(), 1) {
        let y = estimate_for(&frozen, &vis, &draws);
        let i = exact_sum(&f);
        mse += p * (0..3).map(|ch| (y[ch] - i[ch]).powi(2)).sum::<f64>() / 3.0;
    }
    assert!(r2 > 0.0 && (r2 - mse).abs() < 1e-3 * mse, "R2 {r2:e} vs enumerated {mse:e}");
}

#[test]
fn refitting_on_the_same_batch_halves_the_mean() {
    // §19.4: f = (1, 1), uniform q, one draw. Fitting the sampled term exactly and zeroing the
    // other makes the residual vanish; the output is f_J = 1 always: half of I = 2.
    let b = vec![[1.0; 3], [1.0; 3]];
    let vis = [true, true];
    let honest = Frozen::new(b.clone(), &[0.0, 0.0], &[1.0, 1.0]).unwrap();
    let (mut honest_mean, mut refit_mean) = (0.0, 0.0);
    for (draws, p) in tuples(honest.proposal(), 1) {
        honest_mean += p * estimate_for(&honest, &vis, &draws)[0];
        // The forbidden move: a control built after seeing this batch.
        let mut vhat = [0.0, 0.0];
        vhat[draws[0]] = 1.0;
        let refit = Frozen::new(b.clone(), &vhat, &[1.0, 1.0]).unwrap();
        refit_mean += p * estimate_for(&refit, &vis, &draws)[0];
    }
    assert!((honest_mean - 2.0).abs() < 1e-12);
    assert!((refit_mean - 1.0).abs() < 1e-12, "refit mean {refit_mean}");
}

#[test]
fn clipping_negative_outputs_changes_the_mean() {
    // §19.4: f = (0, 1), h = (1, 0), q = (1/2, 1/2): outputs -1 and 3, mean 1; clipped 1.5.
    let frozen = Frozen::with_control(vec![[1.0; 3], [1.0; 3]], vec![[1.0; 3], [0.0; 3]], &[1.0, 1.0]).unwrap();
    let vis = [false, true];
    let (mut mean, mut clipped) = (0.0, 0.0);
    let mut outcomes = vec![];
    for (draws, p) in tuples(frozen.proposal(), 1) {
        let y = estimate_for(&frozen, &vis, &draws)[0];
        outcomes.push(y);
        mean += p * y;
        clipped += p * y.max(0.0);
    }
    outcomes.sort_by(f64::total_cmp);
    assert_eq!(outcomes, vec![-1.0, 3.0]);
    assert_eq!(mean, 1.0);
    assert_eq!(clipped, 1.5);
}

#[test]
fn r3_an_unrelated_integral_biases_by_its_error_whatever_n() {
    let mut rng = SceneRng::new("tests/estimator/r3", Stream::Labels);
    let c = random_case(&mut rng, 4, 1.0);
    let frozen = Frozen::with_control(c.b.clone(), c.h.clone(), &c.w).unwrap();
    let i = exact_sum(&f_of(&c));
    let h_tilde = [frozen.control_sum()[0] + 0.37, frozen.control_sum()[1] - 1.1, frozen.control_sum()[2]];
    for n in 1..=3 {
        let mut mean = [0.0; 3];
        for (draws, p) in tuples(frozen.proposal(), n) {
            let y = estimate_for(&frozen, &c.vis, &draws);
            // Replace the exact integrated control H by a learned H~.
            (0..3).for_each(|ch| mean[ch] += p * (y[ch] - frozen.control_sum()[ch] + h_tilde[ch]));
        }
        for ch in 0..3 {
            let bias = mean[ch] - i[ch];
            assert!((bias - (h_tilde[ch] - frozen.control_sum()[ch])).abs() < 1e-9, "n {n}: bias {bias}");
        }
    }
}

#[test]
fn p13_controls_differing_by_q_times_a_give_identical_outputs_pathwise() {
    let mut rng = SceneRng::new("tests/estimator/p13", Stream::Labels);
    let c = random_case(&mut rng, 5, 1.0);
    let frozen = Frozen::with_control(c.b.clone(), c.h.clone(), &c.w).unwrap();
    let a = [0.7, -2.0, 5.5];
    let shifted: Vec<Rgb> =
        c.h.iter().zip(frozen.proposal()).map(|(h, &q)| [h[0] + q * a[0], h[1] + q * a[1], h[2] + q * a[2]]).collect();
    let other = Frozen::with_control(c.b.clone(), shifted, &c.w).unwrap();
    // Not of the form q_j a: changes some path.
    let mut bumped = c.h.clone();
    bumped[2][0] += 0.1;
    let third = Frozen::with_control(c.b.clone(), bumped, &c.w).unwrap();
    let mut some_path_differs = false;
    for (draws, _) in tuples(frozen.proposal(), 2) {
        let (y, y2, y3) = (
            estimate_for(&frozen, &c.vis, &draws),
            estimate_for(&other, &c.vis, &draws),
            estimate_for(&third, &c.vis, &draws),
        );
        for ch in 0..3 {
            assert!((y[ch] - y2[ch]).abs() < 1e-12, "R7 shift changed a path");
        }
        some_path_differs |= (y[0] - y3[0]).abs() > 1e-9;
    }
    assert!(some_path_differs, "a control change outside the quotient must change some output");
    // R8: the zero-sum representative.
    let h0: Vec<Rgb> =
        c.h.iter()
            .zip(frozen.proposal())
            .map(|(h, &q)| [0, 1, 2].map(|ch| h[ch] - q * frozen.control_sum()[ch]))
            .collect();
    assert!(exact_sum(&h0).iter().all(|s| s.abs() < 1e-12));
}

#[test]
fn p15_hoeffding_radius_covers_with_the_stated_probability() {
    let mut rng = SceneRng::new("tests/estimator/p15", Stream::Labels);
    for trial in 0..20 {
        let c = random_case(&mut rng, 3, 1.0);
        let frozen = Frozen::with_control(c.b.clone(), c.h.clone(), &c.w).unwrap();
        let q = frozen.proposal();
        let i = exact_sum(&f_of(&c));
        let n = 4;
        let delta: f64 = 0.2;
        // R9/R10 from the known bounds 0 <= f <= b.
        let radius: Vec<f64> = (0..3)
            .map(|ch| {
                let lo = (0..3).map(|j| -c.h[j][ch] / q[j]).fold(f64::INFINITY, f64::min);
                let hi = (0..3).map(|j| (c.b[j][ch] - c.h[j][ch]) / q[j]).fold(f64::NEG_INFINITY, f64::max);
                (hi - lo) * ((2.0 * 3.0 / delta).ln() / (2.0 * n as f64)).sqrt()
            })
            .collect();
        let mut covered = 0.0;
        for (draws, p) in tuples(q, n) {
            let y = estimate_for(&frozen, &c.vis, &draws);
            if (0..3).all(|ch| (y[ch] - i[ch]).abs() <= radius[ch]) {
                covered += p;
            }
        }
        assert!(covered >= 1.0 - delta - 1e-12, "trial {trial}: coverage {covered}");
    }
}

#[test]
fn the_sampler_draws_each_term_with_its_proposal_probability() {
    let frozen = Frozen::new(vec![[1.0; 3]; 4], &[0.5; 4], &[0.1, 0.0, 0.6, 0.3]).unwrap_err();
    assert!(matches!(frozen, EstimatorError::NoSupport { term: 1, .. }), "zero mass on a contributing term is refused");
    let frozen = Frozen::new(vec![[1.0; 3], [0.0; 3], [1.0; 3], [1.0; 3]], &[0.5; 4], &[0.1, 0.0, 0.6, 0.3]).unwrap();
    let grid = 100_000;
    let mut counts = [0usize; 4];
    for k in 0..grid {
        counts[frozen.term_for((k as f64 + 0.5) / grid as f64)] += 1;
    }
    for (j, &q) in frozen.proposal().iter().enumerate() {
        assert!((counts[j] as f64 / grid as f64 - q).abs() < 2.0 / grid as f64, "term {j}: {} vs {q}", counts[j]);
    }
    assert_eq!(frozen.term_for(0.999_999_999_999), 3);
    assert!(Frozen::new(vec![[1.0; 3]], &[0.5], &[f64::NAN]).is_err());
}

/// C6 (paper §19.9): with f_j = a q_j raw importance sampling is exact on every draw, and any
/// control with nonconstant h_j / q_j has positive variance: no memory-based control can
/// promise variance dominance over raw importance sampling for every scene.
#[test]
fn c6_raw_importance_sampling_beats_any_nonproportional_control_on_proportional_scenes() {
    let mut rng = SceneRng::new("tests/estimator/c6", Stream::Labels);
    for trial in 0..50 {
        let k = 2 + trial % 5;
        let w: Vec<f64> = (0..k).map(|_| rng.range(0.05, 1.0)).collect();
        let q: Vec<f64> = w.iter().map(|x| x / w.iter().sum::<f64>()).collect();
        let a = rng.range(0.1, 10.0);
        let b: Vec<Rgb> = q.iter().map(|&qj| [a * qj; 3]).collect();
        let vis = vec![true; k];
        let raw = Frozen::with_control(b.clone(), vec![[0.0; 3]; k], &w).unwrap();
        let h: Vec<Rgb> = (0..k).map(|_| [rng.range(0.0, 2.0) * a / k as f64; 3]).collect();
        let ratios: Vec<f64> = h.iter().zip(&q).map(|(h, q)| h[0] / q).collect();
        assert!(ratios.iter().any(|r| (r - ratios[0]).abs() > 1e-6), "the control is not proportional to q");
        let control = Frozen::with_control(b.clone(), h, &w).unwrap();
        for j in 0..k {
            let y = estimate_for(&raw, &vis, &[j]);
            assert!((y[0] - a).abs() <= 1e-12 * a, "raw importance sampling is exact on every draw");
        }
        let var = tuples(control.proposal(), 1)
            .iter()
            .map(|(d, p)| p * (estimate_for(&control, &vis, d)[0] - a).powi(2))
            .sum::<f64>();
        assert!(var > 1e-12 * a * a, "trial {trial}: the control's variance {var:e} is positive");
        assert!(iid_risk(&raw, &b, 1) <= 1e-24 * a * a, "R2 agrees: zero up to rounding");
    }
}

/// §19.5: no sample-by-sample monotonicity. f = (1, 1) under uniform sampling: the control
/// h = (0, 0) already has zero variance; learning the first term exactly, h = (1, 0), raises
/// the one-sample variance to 1.
#[test]
fn a_more_accurate_control_can_have_more_variance() {
    let b = vec![[1.0; 3], [1.0; 3]];
    let vis = [true, true];
    let variance = |h: Vec<Rgb>| {
        let frozen = Frozen::with_control(b.clone(), h, &[1.0, 1.0]).unwrap();
        tuples(frozen.proposal(), 1)
            .iter()
            .map(|(d, p)| p * (estimate_for(&frozen, &vis, d)[0] - 2.0).powi(2))
            .sum::<f64>()
    };
    assert_eq!(variance(vec![[0.0; 3], [0.0; 3]]), 0.0);
    assert!((variance(vec![[1.0; 3], [0.0; 3]]) - 1.0).abs() < 1e-12);
}

/// Refreezing a problem in another's buffers is freezing it anew, bit for bit, whatever the
/// buffers held before: over random problems of varying size (capacity grows and shrinks), a
/// dark receiver, and a refused problem (the error is the same, and the next refreeze from
/// fresh buffers still works).
#[test]
fn refreezing_in_old_buffers_is_freezing_anew() {
    let mut rng = SceneRng::new("estimator/refreeze", Stream::Labels);
    let mut scratch: Option<Frozen<'static>> = None;
    for trial in 0..500 {
        let k = 1 + (rng.below(40) as usize);
        let b: Vec<Rgb> = (0..k).map(|_| [rng.uniform(), rng.uniform(), rng.uniform()]).collect();
        let vhat: Vec<f64> = (0..k).map(|_| rng.uniform()).collect();
        let mut w: Vec<f64> = (0..k).map(|_| 0.01 + rng.uniform()).collect();
        let dark = trial % 50 == 7;
        let b = if dark { vec![[0.0; 3]; k] } else { b };
        if dark {
            w.iter_mut().for_each(|x| *x = 0.0);
        }
        let refused = trial % 50 == 13;
        if refused {
            w[k / 2] = 0.0;
        }
        let fresh = Frozen::new(b.clone(), &vhat, &w);
        let again = match scratch.take() {
            Some(old) => old.refreeze(b.clone(), &vhat, &w),
            None => Frozen::new(b.clone(), &vhat, &w),
        };
        match (fresh, again) {
            (Ok(f), Ok(g)) => {
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(f.proposal()), bits(g.proposal()), "trial {trial}");
                assert_eq!(format!("{f:?}"), format!("{g:?}"), "trial {trial}");
                let us: Vec<f64> = (0..3).map(|_| rng.uniform()).collect();
                let vis: Vec<bool> = (0..k).map(|j| j % 3 != 0).collect();
                let (bf, bg) = (f.sample(&us, &mut Table(&vis)), g.sample(&us, &mut Table(&vis)));
                assert_eq!(f.correct(&bf).map(f64::to_bits), g.correct(&bg).map(f64::to_bits), "trial {trial}");
                scratch = Some(g);
            }
            (Err(e), Err(f)) => {
                assert!(refused, "trial {trial}: {e}");
                assert_eq!(e, f, "trial {trial}");
            }
            (f, g) => panic!("trial {trial}: {f:?} vs {g:?}"),
        }
    }
}

/// Freezing refuses exactly the problems the plain per-term reading refuses, naming the same
/// first term (a non-finite input before a missing mass), and otherwise keeps the plain
/// proposal's bits (`q_j = w_j / total`, the cdf as running sums of `w_j / total`), over
/// controls with NaN, infinite, negative and zero entries at random places.
#[test]
fn freezing_refuses_the_first_refused_term_and_keeps_the_plain_proposal() {
    let reference = |b: &[Rgb], h: &[Rgb], w: &[f64]| -> Result<(Vec<f64>, Vec<f64>), EstimatorError> {
        let total: f64 = w.iter().sum();
        if !total.is_finite() || total < 0.0 {
            return Err(EstimatorError::Empty);
        }
        let (mut q, mut cdf, mut acc) = (Vec::new(), Vec::new(), 0.0);
        for j in 0..w.len() {
            let finite = |c: &Rgb| c.iter().all(|x| x.is_finite());
            if !(w[j].is_finite() && w[j] >= 0.0 && finite(&h[j]) && finite(&b[j])) {
                return Err(EstimatorError::NonFinite { term: j });
            }
            let contributes = |c: &Rgb| c.iter().any(|&x| x != 0.0);
            if (contributes(&b[j]) || contributes(&h[j])) && w[j] == 0.0 {
                return Err(EstimatorError::NoSupport { term: j, mass: w[j] });
            }
            q.push(w[j] / total);
            acc += w[j] / total;
            cdf.push(acc);
        }
        Ok((q, cdf))
    };
    let mut rng = SceneRng::new("estimator/refusals", Stream::Labels);
    let odd = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.5, 0.0, -0.0];
    let (mut refused, mut frozen) = ([0usize; 2], 0);
    for trial in 0..3_000 {
        let k = 1 + rng.below(40) as usize;
        let mut b: Vec<Rgb> = (0..k).map(|_| [rng.uniform(), rng.uniform(), rng.uniform()]).collect();
        let mut h: Vec<Rgb> = (0..k).map(|_| [rng.uniform(), rng.uniform(), rng.uniform()]).collect();
        let mut w: Vec<f64> = (0..k).map(|_| 0.01 + rng.uniform()).collect();
        // A few entries made odd (or a term made dark), at random places.
        for _ in 0..rng.below(4) {
            let (j, x) = (rng.below(k as u64) as usize, odd[rng.below(odd.len() as u64) as usize]);
            match rng.below(4) {
                0 => b[j][rng.below(3) as usize] = x,
                1 => h[j][rng.below(3) as usize] = x,
                2 => w[j] = x,
                _ => (b[j], h[j], w[j]) = ([0.0; 3], [0.0; 3], 0.0),
            }
        }
        if w.iter().sum::<f64>() == 0.0 {
            continue; // the dark-receiver rule, tested with the sampler
        }
        match (Frozen::with_control(b.clone(), h.clone(), &w), reference(&b, &h, &w)) {
            (Ok(f), Ok((q, cdf))) => {
                frozen += 1;
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(f.proposal()), bits(&q), "trial {trial}");
                for step in 0..200 {
                    let u = (step as f64 + 0.5) / 200.0;
                    let k = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
                    let want = (0..=k).rev().find(|&j| q[j] > 0.0).unwrap();
                    assert_eq!(f.term_for(u), want, "trial {trial}, u = {u}");
                }
            }
            (Err(e), Err(r)) => {
                assert_eq!(format!("{e:?}"), format!("{r:?}"), "trial {trial}");
                refused[matches!(e, EstimatorError::NoSupport { .. }) as usize] += 1;
            }
            (f, r) => panic!("trial {trial}: {f:?} against the plain reading's {r:?}"),
        }
    }
    assert!(refused[0] > 100 && refused[1] > 100 && frozen > 500, "{refused:?} refused, {frozen} frozen");
}
