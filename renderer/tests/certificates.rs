//! Certificates and estimators over certified support (§19.9 C1-C3, C5), against an
//! independent intersection oracle and by exhaustive enumeration.

use datagen::oracle::{Sphere, clearance};
/// Independent: does the trimmed segment meet the closed ball? (The audit oracle.)
use datagen::quadratic::blocked_by as blocked_by_quadratic;
use datagen::rng::{SceneRng, Stream};
use glam::DVec3;
use renderer::Rgb;
use renderer::certificate::{Ledger, Rule, lifetime};
use renderer::elimination::{Certified, Draws, risk, two_draw_risk};
use renderer::estimator::PhysicalQueries;

const RULES: [Rule; 3] = [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot];

fn independent_visible(p: DVec3, l: DVec3, spheres: &[Sphere]) -> bool {
    !spheres.iter().any(|s| blocked_by_quadratic(p, l, s))
}

fn v3(rng: &mut SceneRng, lo: f64, hi: f64) -> DVec3 {
    DVec3::new(rng.range(lo, hi), rng.range(lo, hi), rng.range(lo, hi))
}

/// Random motions (small steps, jumps, returns) at scales 1e-6..1e6: every fact any rule
/// accepts is the true answer of its (possibly moved) segment at the current geometry.
#[test]
fn no_rule_ever_accepts_a_false_fact() {
    let mut rng = SceneRng::new("tests/certificates/soundness", Stream::Motion);
    let (mut accepted, mut checked) = ([0usize; 3], 0usize);
    for trial in 0..300 {
        let scale = 10f64.powi(trial % 13 - 6);
        let mut spheres: Vec<Sphere> = (0..3)
            .map(|_| Sphere { center: v3(&mut rng, -2.0, 2.0) * scale, radius: rng.range(0.3, 1.2) * scale })
            .collect();
        let start = spheres.clone();
        let mut ledger = Ledger::new(&spheres).unwrap().with_guard(1e-9 * scale);
        let mut facts = Vec::new();
        for frame in 0..24 {
            // Motion: mostly small steps, sometimes a jump, and at frame 16 a return to the start.
            if frame > 0 {
                if frame == 16 {
                    spheres = start.clone();
                } else {
                    let big = rng.uniform() < 0.1;
                    for s in &mut spheres {
                        s.center +=
                            rng.unit_vector() * scale * if big { rng.range(0.3, 1.0) } else { rng.range(0.0, 0.02) };
                        s.radius = (s.radius + scale * rng.range(-0.005, 0.005)).max(0.05 * scale);
                    }
                }
                ledger.advance(&spheres).unwrap();
            }
            for _ in 0..10 {
                let p = v3(&mut rng, -4.0, 4.0) * scale;
                let l = v3(&mut rng, -4.0, 4.0) * scale;
                facts.push((p, l, ledger.record(p, l)));
            }
            for (p, l, f) in &facts {
                // Endpoint displacement: sometimes the same segment, sometimes moved by <= eta.
                let eta = if rng.uniform() < 0.5 { 0.0 } else { rng.range(0.0, 0.05) * scale };
                let dp = rng.unit_vector() * eta * rng.uniform();
                let dl = rng.unit_vector() * eta * rng.uniform();
                let (p2, l2) = (*p + dp, *l + dl);
                let truth = datagen::oracle::visible(p2, l2, &spheres);
                let band = 1e-12 * scale * 8.0;
                let d_now = clearance(p2, l2, &spheres);
                checked += 1;
                for (k, rule) in RULES.iter().enumerate() {
                    if ledger.valid(f, eta, *rule) {
                        accepted[k] += 1;
                        assert_eq!(
                            f.visible, truth,
                            "false certificate: rule {rule:?}, scale {scale:e}, frame {frame}"
                        );
                        if d_now.abs() > band {
                            assert_eq!(
                                f.visible,
                                independent_visible(p2, l2, &spheres),
                                "independent oracle disagrees"
                            );
                        }
                    }
                }
            }
        }
    }
    assert!(accepted.iter().all(|&a| a > checked / 20), "rules accept real work: {accepted:?} of {checked}");
}

/// Scenes of 1, 3, 30 and 300 moving spheres (issue 14): facts track at most
/// [`TRACKED`](renderer::certificate::TRACKED) spheres by name and the rest by one margin, and
/// no rule accepts a fact the independent quadratic oracle contradicts; past `TRACKED` spheres
/// the rules still accept real work, and a fact's size does not depend on the scene.
#[test]
fn facts_stay_sound_and_bounded_with_many_moving_spheres() {
    use renderer::certificate::{Fact, NO_SPHERE, TRACKED};
    let mut rng = SceneRng::new("tests/certificates/many-spheres", Stream::Motion);
    for n in [1usize, 3, 30, 300] {
        let (mut accepted, mut checked, mut false_accepts) = ([0usize; 3], 0usize, 0usize);
        // Radii shrink with the count so that a segment is neither always clear nor always blocked.
        let radius = 1.2 / (n as f64).sqrt();
        for trial in 0..6i32 {
            let scale = 10f64.powi(2 * trial - 6);
            let mut spheres: Vec<Sphere> = (0..n)
                .map(|_| Sphere {
                    center: v3(&mut rng, -3.0, 3.0) * scale,
                    radius: rng.range(0.2, 1.0) * radius * scale,
                })
                .collect();
            let mut ledger = Ledger::new(&spheres).unwrap().with_guard(1e-9 * scale);
            let mut facts: Vec<(DVec3, DVec3, Fact)> = Vec::new();
            for frame in 0..8 {
                if frame > 0 {
                    for s in &mut spheres {
                        s.center += rng.unit_vector() * scale * rng.range(0.0, 0.01);
                    }
                    // One sphere jumps, tracked by a fact or not: the rest margin must notice.
                    let k = rng.below(n as u64) as usize;
                    spheres[k].center += rng.unit_vector() * scale * rng.range(0.3, 1.5);
                    ledger.advance(&spheres).unwrap();
                }
                for _ in 0..40 {
                    let p = v3(&mut rng, -4.0, 4.0) * scale;
                    let l = v3(&mut rng, -4.0, 4.0) * scale;
                    let f = ledger.record(p, l);
                    let tracked = f.sphere_expiry.spheres.iter().filter(|&&s| s != NO_SPHERE).count();
                    assert_eq!(tracked, n.min(TRACKED), "a fact names min(n, TRACKED) spheres");
                    assert_eq!(f.sphere_expiry.spheres, f.margins.spheres);
                    if n <= TRACKED {
                        assert!(f.sphere_expiry.spheres[..n].iter().enumerate().all(|(k, &s)| s as usize == k));
                    }
                    facts.push((p, l, f));
                }
                for (p, l, f) in &facts {
                    let truth = !spheres.iter().any(|s| blocked_by_quadratic(*p, *l, s));
                    let d_now = clearance(*p, *l, &spheres);
                    checked += 1;
                    for (k, rule) in RULES.iter().enumerate() {
                        if ledger.valid(f, 0.0, *rule) {
                            accepted[k] += 1;
                            // The quadratic oracle is trusted away from tangency only.
                            if d_now.abs() > 1e-9 * scale && f.visible != truth {
                                false_accepts += 1;
                            }
                            assert_eq!(f.visible, datagen::oracle::visible(*p, *l, &spheres), "{rule:?}, n {n}");
                        }
                    }
                }
            }
        }
        assert_eq!(false_accepts, 0, "n = {n}: false certificates against the quadratic oracle");
        assert!(
            accepted.iter().all(|&a| a > checked / 8),
            "n = {n}: rules accept real work: {accepted:?} of {checked}"
        );
    }
    assert!(std::mem::size_of::<Fact>() <= 160, "a fact is a fixed, small record");
}

#[test]
fn grazing_facts_are_never_certified_after_motion_but_identical_geometry_reuses_them() {
    for scale in [1e-6, 1.0, 1e6] {
        let s = Sphere { center: DVec3::new(1.0, 0.0, 2.0) * scale, radius: scale };
        let (p, l) = (DVec3::ZERO, DVec3::new(0.0, 0.0, 4.0) * scale);
        let near = Sphere { center: s.center + DVec3::new(1e-13, 0.0, 0.0) * scale, ..s };
        let mut ledger = Ledger::new(&[near]).unwrap().with_guard(1e-9 * scale);
        let f = ledger.record(p, l);
        assert!(ledger.valid(&f, 0.0, Rule::GlobalLedger), "same geometry and endpoints: direct reuse");
        assert!(!ledger.valid(&f, 1e-15 * scale, Rule::GlobalLedger), "moved endpoints, margin below the guard");
        let moved = Sphere { center: near.center + DVec3::new(0.0, 1e-14, 0.0) * scale, ..near };
        ledger.advance(&[moved]).unwrap();
        for rule in RULES {
            assert!(!ledger.valid(&f, 0.0, rule), "{rule:?} certified a grazing fact after motion at scale {scale:e}");
        }
    }
}

#[test]
fn the_snapshot_rule_restores_certificates_after_a_return() {
    let a = vec![
        Sphere { center: DVec3::new(0.0, 1.5, 2.0), radius: 0.8 },
        Sphere { center: DVec3::new(0.5, -2.0, 1.5), radius: 0.7 },
    ];
    let mut ledger = Ledger::new(&a).unwrap();
    let fact = ledger.record(DVec3::new(-1.0, 0.0, 0.0), DVec3::new(-1.0, 0.5, 4.0));
    assert!(fact.visible && fact.clearance > 0.1);
    let jumped: Vec<Sphere> = a.iter().map(|s| Sphere { center: s.center + DVec3::new(0.9, 0.0, 0.0), ..*s }).collect();
    ledger.advance(&jumped).unwrap();
    ledger.advance(&a).unwrap(); // return
    assert!(ledger.valid(&fact, 0.0, Rule::Snapshot), "back at the recorded geometry");
    assert!(!ledger.valid(&fact, 0.0, Rule::GlobalLedger), "the path ledger remembers the 1.8 travelled");
    assert!(!ledger.valid(&fact, 0.0, Rule::PerSphere));
    assert!(lifetime(0.5, 0.1) < 5.0 && lifetime(0.5, 0.1) > 4.999);
}

struct Truth<'a>(&'a [bool], u64);
impl PhysicalQueries for Truth<'_> {
    fn query(&mut self, j: usize) -> bool {
        self.1 += 1;
        self.0[j]
    }
}

fn random_certified(rng: &mut SceneRng, k: usize, certified: usize) -> (Certified<'static>, Vec<bool>) {
    let truth: Vec<bool> = (0..k).map(|_| rng.uniform() < 0.6).collect();
    let c = Certified {
        b: (0..k).map(|_| [rng.range(0.01, 1.0), rng.range(0.01, 1.0), rng.range(0.01, 1.0)]).collect(),
        known: (0..k).map(|j| if j < certified { Some(truth[j]) } else { None }).collect(),
        vhat: (0..k).map(|_| rng.range(-0.5, 1.5)).collect(),
        weights: (0..k).map(|_| rng.range(0.05, 1.0)).collect(),
    };
    (c, truth)
}

fn exact(c: &Certified, truth: &[bool]) -> Rgb {
    (0..c.b.len()).fold([0.0; 3], |mut a, j| {
        (0..3).for_each(|ch| a[ch] += c.b[j][ch] * truth[j] as u8 as f64);
        a
    })
}

/// Midpoint uniforms selecting term `j` among `open` under the restricted proposal.
fn u_for(c: &Certified, open: &[usize], j: usize) -> f64 {
    let total: f64 = open.iter().map(|&k| c.weights[k]).sum();
    let before: f64 = open.iter().take_while(|&&k| k != j).map(|&k| c.weights[k] / total).sum();
    before + 0.5 * c.weights[j] / total
}

#[test]
fn c2_two_draw_risk_matches_enumeration_of_all_ordered_pairs_and_is_unbiased() {
    let mut rng = SceneRng::new("tests/certificates/c2", Stream::Labels);
    for trial in 0..80 {
        let k = 3 + trial % 6;
        let (c, truth) = random_certified(&mut rng, k, trial % 3);
        let i = exact(&c, &truth);
        let open: Vec<usize> = (0..k).filter(|&j| c.known[j].is_none()).collect();
        let total: f64 = open.iter().map(|&j| c.weights[j]).sum();
        let (mut mean, mut mse) = ([0.0; 3], 0.0);
        for &j1 in &open {
            let p1 = c.weights[j1] / total;
            let rest: Vec<usize> = open.iter().copied().filter(|&x| x != j1).collect();
            let rest_total: f64 = rest.iter().map(|&j| c.weights[j]).sum();
            for &j2 in &rest {
                let p2 = c.weights[j2] / rest_total;
                let us = [u_for(&c, &open, j1), u_for(&c, &rest, j2)];
                let out = c.sequential(&us, &mut Truth(&truth, 0));
                assert_eq!(out.traced.iter().map(|t| t.0).collect::<Vec<_>>(), vec![j1, j2]);
                (0..3).for_each(|ch| mean[ch] += p1 * p2 * out.estimate[ch]);
                mse += p1 * p2 * (0..3).map(|ch| (out.estimate[ch] - i[ch]).powi(2)).sum::<f64>() / 3.0;
            }
        }
        if open.len() > 2 {
            for ch in 0..3 {
                assert!((mean[ch] - i[ch]).abs() < 1e-9, "trial {trial}: biased ({} vs {})", mean[ch], i[ch]);
            }
            let r = two_draw_risk(&c, &truth);
            assert!((r - mse).abs() <= 1e-9 * mse.max(1e-12), "trial {trial}: formula {r:e} vs enumeration {mse:e}");
            // The paper's closed form E V2 = S(1 - Σq²) - A - R² + 2RT, V1 = S - R², per channel.
            let q: Vec<f64> = open.iter().map(|&j| c.weights[j] / total).collect();
            let closed: f64 = (0..3)
                .map(|ch| {
                    let rr: Vec<f64> = open.iter().map(|&j| c.b[j][ch] * (truth[j] as u8 as f64 - c.vhat[j])).collect();
                    let (s, rsum, a, t) = (
                        rr.iter().zip(&q).map(|(r, q)| r * r / q).sum::<f64>(),
                        rr.iter().sum::<f64>(),
                        rr.iter().map(|r| r * r).sum::<f64>(),
                        rr.iter().zip(&q).map(|(r, q)| r * q).sum::<f64>(),
                    );
                    let q2: f64 = q.iter().map(|x| x * x).sum();
                    ((s - rsum * rsum) + (s * (1.0 - q2) - a - rsum * rsum + 2.0 * rsum * t)) / 4.0
                })
                .sum::<f64>()
                / 3.0;
            assert!((closed - r).abs() <= 1e-8 * r.max(1e-12), "closed form {closed:e} vs {r:e}");
        }
    }
}

/// Above `ENUMERATED_SECOND_DRAW` open terms the C2 two-draw risk takes the linear-time form;
/// it must be the enumerated quantity (to rounding) on problems of every size, including ones
/// with near-perfect controls (small variance against a large sum: where cancellation would
/// show), and the whole risk must stay the paper's closed form there.
#[test]
fn c2_linear_time_second_draw_risk_equals_the_enumerated_one() {
    use renderer::elimination::{ENUMERATED_SECOND_DRAW, second_draw_forms};
    let mut rng = SceneRng::new("tests/certificates/c2-linear", Stream::Labels);
    let mut worst = 0.0f64;
    for (trial, k) in [3usize, 5, 10, 36, 65, 200, 1000].into_iter().cycle().take(28).enumerate() {
        let (mut c, truth) = random_certified(&mut rng, k, trial % 3);
        if trial % 4 == 3 {
            // Nearly exact controls: residuals tiny against the contributions.
            for (v, &t) in c.vhat.to_mut().iter_mut().zip(&truth) {
                *v = t as u8 as f64 + rng.range(-1e-3, 1e-3);
            }
        }
        if c.unresolved().len() <= 2 {
            continue; // budget 2 resolves these exactly; `risk` never asks for a second draw
        }
        for ch in 0..3 {
            let (enumerated, linear) = second_draw_forms(&c, &truth, ch);
            let rel = (enumerated - linear).abs() / enumerated.abs().max(1e-300);
            worst = worst.max(rel);
            assert!(rel <= 1e-9, "k {k}, trial {trial}, channel {ch}: enumerated {enumerated:e} vs linear {linear:e}");
        }
    }
    eprintln!("worst relative gap between the two second-draw forms: {worst:.2e}");
    // Through `risk`: a problem past the threshold uses the linear form and still matches the
    // closed form of the paper.
    let (c, truth) = random_certified(&mut rng, 4 * ENUMERATED_SECOND_DRAW, 5);
    let r = two_draw_risk(&c, &truth);
    let open: Vec<usize> = (0..c.b.len()).filter(|&j| c.known[j].is_none()).collect();
    let total: f64 = open.iter().map(|&j| c.weights[j]).sum();
    let q: Vec<f64> = open.iter().map(|&j| c.weights[j] / total).collect();
    let closed: f64 = (0..3)
        .map(|ch| {
            let rr: Vec<f64> = open.iter().map(|&j| c.b[j][ch] * (truth[j] as u8 as f64 - c.vhat[j])).collect();
            let s: f64 = rr.iter().zip(&q).map(|(r, q)| r * r / q).sum();
            let rsum: f64 = rr.iter().sum();
            let a: f64 = rr.iter().map(|r| r * r).sum();
            let t: f64 = rr.iter().zip(&q).map(|(r, q)| r * q).sum();
            let q2: f64 = q.iter().map(|x| x * x).sum();
            ((s - rsum * rsum) + (s * (1.0 - q2) - a - rsum * rsum + 2.0 * rsum * t)) / 4.0
        })
        .sum::<f64>()
        / 3.0;
    assert!((closed - r).abs() <= 1e-8 * r, "closed form {closed:e} vs linear-time risk {r:e}");
}

#[test]
fn c2_exact_branch_is_chosen_by_support_size_alone() {
    let mut rng = SceneRng::new("tests/certificates/exact", Stream::Labels);
    for _ in 0..50 {
        let (c, truth) = random_certified(&mut rng, 6, 4); // 2 unresolved, budget 2
        let mut o = Truth(&truth, 0);
        let out = c.sequential(&[0.3, 0.7], &mut o);
        assert!(out.exact && o.1 == 2);
        assert_eq!(out.estimate, exact(&c, &truth));
        let (c, truth) = random_certified(&mut rng, 6, 6); // nothing unresolved: no queries
        let mut o = Truth(&truth, 0);
        let out = c.sequential(&[0.3, 0.7], &mut o);
        assert!(out.exact && o.1 == 0 && out.estimate == exact(&c, &truth));
    }
}

#[test]
fn c5_enclosures_always_contain_the_exact_radiance() {
    let mut rng = SceneRng::new("tests/certificates/c5", Stream::Labels);
    for trial in 0..500 {
        let (c, truth) = random_certified(&mut rng, 36, trial % 37);
        let (lo, hi) = c.enclosure();
        let i = exact(&c, &truth);
        for ch in 0..3 {
            assert!(lo[ch] <= i[ch] + 1e-12 && i[ch] <= hi[ch] + 1e-12, "trial {trial}");
        }
    }
}

/// C1: restricting the same control and proposal to the unresolved complement contracts the
/// one-sample covariance: (1 - a) Σ - Σ' is positive semidefinite (all principal minors >= 0).
#[test]
fn c1_covariance_contraction_on_random_instances() {
    let mut rng = SceneRng::new("tests/certificates/c1", Stream::Labels);
    let cov = |r: &[Rgb], q: &[f64]| -> [[f64; 3]; 3] {
        let rs: Rgb = (0..3).map(|c| r.iter().map(|x| x[c]).sum::<f64>()).collect::<Vec<_>>().try_into().unwrap();
        let mut m = [[0.0; 3]; 3];
        for (x, &qj) in r.iter().zip(q) {
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] += (x[a] / qj - rs[a]) * (x[b] / qj - rs[b]) * qj;
                }
            }
        }
        m
    };
    for trial in 0..2000 {
        let k = 3 + trial % 10;
        let r: Vec<Rgb> = (0..k).map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)]).collect();
        let w: Vec<f64> = (0..k).map(|_| rng.range(0.01, 1.0)).collect();
        let tw: f64 = w.iter().sum();
        let q: Vec<f64> = w.iter().map(|x| x / tw).collect();
        let exact_set: Vec<bool> = (0..k).map(|j| j == 0 || rng.uniform() < 0.3).collect();
        if exact_set.iter().all(|&e| e) {
            continue;
        }
        let a: f64 = (0..k).filter(|&j| exact_set[j]).map(|j| q[j]).sum();
        let sigma = cov(&r, &q);
        let (ru, qu): (Vec<Rgb>, Vec<f64>) =
            (0..k).filter(|&j| !exact_set[j]).map(|j| (r[j], q[j] / (1.0 - a))).unzip();
        let sigma_u = cov(&ru, &qu);
        let d: Vec<Vec<f64>> =
            (0..3).map(|x| (0..3).map(|y| (1.0 - a) * sigma[x][y] - sigma_u[x][y]).collect()).collect();
        let tol = 1e-9 * (1.0 + sigma.iter().flatten().map(|v| v.abs()).sum::<f64>()).powi(3);
        let minor2 = |i: usize, j: usize| d[i][i] * d[j][j] - d[i][j] * d[j][i];
        let det3 = d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1])
            - d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0])
            + d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
        assert!(
            (0..3).all(|i| d[i][i] >= -tol)
                && minor2(0, 1) >= -tol
                && minor2(0, 2) >= -tol
                && minor2(1, 2) >= -tol
                && det3 >= -tol,
            "trial {trial}: not PSD: {d:?}"
        );
    }
}

/// Probability-weighted enumeration of every ordered draw sequence of `n` sequential draws
/// (or `n` iid draws) from the restricted proposal: returns (mean estimate, exact MSE,
/// probability-weighted mean of the recorded path risk).
fn enumerate(c: &Certified, truth: &[bool], n: usize, sequential: bool) -> (Rgb, f64, f64) {
    let i = exact(c, truth);
    let open: Vec<usize> = (0..c.b.len()).filter(|&j| c.known[j].is_none()).collect();
    let mut acc = ([0.0; 3], 0.0, 0.0);
    #[allow(clippy::too_many_arguments)]
    fn walk(
        c: &Certified,
        truth: &[bool],
        open: &[usize],
        left: &[usize],
        us: &mut Vec<f64>,
        p: f64,
        n: usize,
        sequential: bool,
        i: Rgb,
        acc: &mut (Rgb, f64, f64),
    ) {
        if us.len() == n {
            let out = if sequential { c.sequential(us, &mut Truth(truth, 0)) } else { c.iid(us, &mut Truth(truth, 0)) };
            (0..3).for_each(|ch| acc.0[ch] += p * out.estimate[ch]);
            acc.1 += p * (0..3).map(|ch| (out.estimate[ch] - i[ch]).powi(2)).sum::<f64>() / 3.0;
            acc.2 += p * risk(c, truth, n, sequential, &out.traced).0;
            return;
        }
        let support = if sequential { left } else { open };
        let total: f64 = support.iter().map(|&j| c.weights[j]).sum();
        for &j in support {
            us.push(u_for(c, support, j));
            let rest: Vec<usize> = left.iter().copied().filter(|&x| x != j).collect();
            walk(c, truth, open, &rest, us, p * c.weights[j] / total, n, sequential, i, acc);
            us.pop();
        }
    }
    walk(c, truth, &open, &open, &mut Vec::new(), 1.0, n, sequential, i, &mut acc);
    acc
}

/// C2 with n = 3 and C1 iid with duplicates: unbiased by enumeration; the recorded risk is
/// exact for iid, and for sequential n > 2 the path risk averages to the exact MSE.
#[test]
fn c2_path_risk_and_c1_iid_risk_match_enumeration() {
    let mut rng = SceneRng::new("tests/certificates/path", Stream::Labels);
    for trial in 0..40 {
        let k = 5 + trial % 3;
        let (c, truth) = random_certified(&mut rng, k, trial % 2);
        let i = exact(&c, &truth);
        for (n, sequential) in [(3, true), (2, false), (3, false)] {
            let (mean, mse, path) = enumerate(&c, &truth, n, sequential);
            for ch in 0..3 {
                assert!((mean[ch] - i[ch]).abs() < 1e-9, "trial {trial} n {n} seq {sequential}: biased");
            }
            assert!((path - mse).abs() <= 1e-9 * mse.max(1e-12), "trial {trial} n {n}: risk {path:e} vs {mse:e}");
            if !sequential {
                let fixed = risk(&c, &truth, n, false, &[]).0;
                assert!((fixed - mse).abs() <= 1e-9 * mse.max(1e-12), "iid risk {fixed:e} vs {mse:e}");
            }
        }
    }
}

/// Wrong "certificates" (the unsafe control) make the estimator biased, and the recorded risk
/// includes that squared bias exactly.
#[test]
fn false_certificates_add_their_squared_bias_to_the_risk() {
    let mut rng = SceneRng::new("tests/certificates/bias", Stream::Labels);
    for trial in 0..40 {
        let (mut c, truth) = random_certified(&mut rng, 6, 2);
        c.known.to_mut()[0] = Some(!truth[0]);
        let (mean, mse, _) = enumerate(&c, &truth, 2, true);
        let i = exact(&c, &truth);
        let bias: f64 = (0..3).map(|ch| (mean[ch] - i[ch]).powi(2)).sum::<f64>() / 3.0;
        assert!(bias > 1e-6, "trial {trial}: a wrong fact must bias the output");
        let r = risk(&c, &truth, 2, true, &[]).0;
        assert!((r - mse).abs() <= 1e-9 * mse, "trial {trial}: risk {r:e} vs enumerated {mse:e}");
    }
}

/// C4: with a fixed domain of M terms (no births), a sequential certificate renderer makes at
/// most M + D_T queries, D_T counting certified -> uncertified transitions, over the real E10
/// motion of a scene; it never queries a term that is currently certified.
#[test]
fn c4_queries_are_bounded_by_domain_plus_invalidations() {
    use datagen::Scene;
    use renderer::certificate::FactSlot;
    use renderer::schedule::{KnownMotion, announced_motion_schedule};
    let scene = Scene::generate(401);
    let motion = KnownMotion::of(&scene);
    let receivers: Vec<usize> = (0..48).map(|k| 8 * 64 + 3 * k % 64 + (k / 22) * 64).collect();
    let mut ledger = Ledger::new(&scene.spheres).unwrap().with_guard(renderer::certificate::FLOOR36_GUARD);
    let mut slots: Vec<Vec<Option<FactSlot>>> = vec![vec![None; 36]; receivers.len()];
    let mut was_certified = vec![vec![false; 36]; receivers.len()];
    let (mut queries, mut invalidations) = (0usize, 0usize);
    let mut rng = SceneRng::new("tests/certificates/c4", Stream::Labels);
    let mut frames = 0;
    for f in announced_motion_schedule() {
        let spheres = motion.spheres(&scene.spheres, &f);
        ledger.advance(&spheres).unwrap();
        frames += 1;
        for (r, &i) in receivers.iter().enumerate() {
            let p = datagen::scene::receiver_position(i);
            let known: Vec<Option<bool>> =
                (0..36).map(|j| slots[r][j].and_then(|s| s.certified(&ledger, 0.0, Rule::GlobalLedger))).collect();
            for j in 0..36 {
                invalidations += (was_certified[r][j] && known[j].is_none()) as usize;
                was_certified[r][j] = known[j].is_some();
            }
            let c = Certified {
                b: (0..36).map(|_| [1.0, 1.0, 1.0]).collect(),
                known: known.clone().into(),
                vhat: vec![0.5; 36].into(),
                weights: vec![1.0; 36].into(),
            };
            struct Trace<'a>(&'a Ledger, glam::DVec3, &'a Scene, Vec<(usize, renderer::certificate::Fact)>);
            impl PhysicalQueries for Trace<'_> {
                fn query(&mut self, j: usize) -> bool {
                    let f = self.0.record(self.1, self.2.emitters[j].position);
                    self.3.push((j, f));
                    f.visible
                }
            }
            let mut t = Trace(&ledger, p, &scene, Vec::new());
            c.sequential(&[rng.uniform(), rng.uniform()], &mut t);
            for (j, fact) in t.3 {
                assert!(known[j].is_none(), "queried a certified term");
                queries += 1;
                match &mut slots[r][j] {
                    Some(s) => s.push(fact),
                    None => slots[r][j] = Some(FactSlot::new(fact)),
                }
                was_certified[r][j] = true;
            }
        }
    }
    let m = receivers.len() * 36;
    assert!(queries <= m + invalidations, "C4: {queries} > {m} + {invalidations}");
    assert!(queries < frames * 2 * receivers.len(), "certificates saved queries");
}

#[test]
fn identical_geometry_adds_no_ledger_entry_and_a_revived_fact_needs_a_return() {
    use renderer::certificate::FactSlot;
    let a = vec![Sphere { center: DVec3::new(0.0, 1.5, 2.0), radius: 0.8 }];
    let mut ledger = Ledger::new(&a).unwrap();
    assert!(!ledger.advance(&a).unwrap(), "no motion, no entry");
    let (p, l) = (DVec3::new(-1.0, 0.0, 0.0), DVec3::new(-1.0, 0.5, 4.0));
    let mut slot = FactSlot::new(ledger.record(p, l));
    let moved = vec![Sphere { center: DVec3::new(0.9, 1.5, 2.0), radius: 0.8 }];
    assert!(ledger.advance(&moved).unwrap());
    slot.push(ledger.record(p, l)); // re-traced after the jump
    assert!(slot.previous.is_some(), "the pre-jump fact is kept");
    ledger.advance(&a).unwrap();
    assert_eq!(slot.certified(&ledger, 0.0, Rule::Snapshot), Some(slot.previous.unwrap().visible));
    assert!(!ledger.valid(&slot.previous.unwrap(), 0.0, Rule::GlobalLedger), "the path ledger cannot revive it");
}

/// Issue 12: geometry outside the proven domain is a typed error, a broken endpoint or `eta`
/// never certifies, and "unmoved" is entry identity, not equal ledger values.
#[test]
fn the_ledger_refuses_geometry_outside_its_domain() {
    use renderer::certificate::GeometryError;
    let ok = Sphere { center: DVec3::new(0.0, 1.5, 2.0), radius: 0.8 };
    let bad = [
        (Sphere { center: DVec3::new(f64::NAN, 0.0, 0.0), ..ok }, "not finite"),
        (Sphere { radius: f64::INFINITY, ..ok }, "not finite"),
        (Sphere { center: DVec3::new(1e200, 0.0, 0.0), ..ok }, "exceeds the largest magnitude"),
        (Sphere { radius: -0.5, ..ok }, "negative"),
    ];
    for (s, want) in bad {
        let e = Ledger::new(&[s]).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
        let mut ledger = Ledger::new(&[ok]).unwrap();
        let f = ledger.record(DVec3::new(-1.0, 0.0, 0.0), DVec3::new(-1.0, 0.5, 4.0));
        let e = ledger.advance(&[s]).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
        assert_eq!(ledger.current(), &[ok], "a refused advance leaves the ledger as it was");
        assert!(ledger.valid(&f, 0.0, Rule::GlobalLedger));
    }
    let mut ledger = Ledger::new(&[ok]).unwrap();
    assert_eq!(ledger.advance(&[ok, ok]).unwrap_err(), GeometryError::SphereCount { expected: 1, found: 2 });
    let (p, l) = (DVec3::new(-1.0, 0.0, 0.0), DVec3::new(-1.0, 0.5, 4.0));
    let f = ledger.record(p, l);
    for eta in [-1e-9, f64::NAN, f64::INFINITY] {
        for rule in RULES {
            assert!(!ledger.valid(&f, eta, rule), "eta {eta} under {rule:?}");
        }
    }
    for (p, l) in [(DVec3::new(f64::NAN, 0.0, 0.0), l), (p, DVec3::new(1e300, 0.0, 0.0))] {
        let broken = ledger.record(p, l);
        assert!(!broken.visible || broken.expiry.is_nan());
        ledger.advance(&[Sphere { radius: 0.81, ..ok }]).unwrap();
        for rule in RULES {
            assert!(!ledger.valid(&broken, 0.0, rule), "a broken endpoint certified under {rule:?}");
        }
    }
}

/// A sphere's motion that overflows a naive ledger is refused, and equal ledger values after
/// motion never read as "unmoved".
#[test]
fn motion_bounds_are_rigorous_and_unmoved_means_the_same_entry() {
    use renderer::certificate::{displacement_bound, motion_bound};
    let a = Sphere { center: DVec3::new(0.1, 0.2, 0.3), radius: 0.7 };
    let b = Sphere { center: DVec3::new(0.1f64.next_up().next_up(), 0.2, 0.3), radius: 0.7 };
    assert_eq!(motion_bound(&a, &a), 0.0);
    // Two ulps of 0.1, exactly (Sterbenz: the subtraction is exact).
    assert!(motion_bound(&a, &b) >= 0.1f64.next_up().next_up() - 0.1);
    let tiny = DVec3::new(1e-200, 0.0, 0.0);
    assert!(displacement_bound(DVec3::ZERO, tiny) >= 1e-200, "underflow in the norm is covered");
    // Move away and back: the path rules must not reuse the old fact by identity.
    let mut ledger = Ledger::new(&[a]).unwrap();
    let (p, l) = (DVec3::new(0.1, 0.2 - 0.7, -2.0), DVec3::new(0.1, 0.2 - 0.7, 4.0)); // grazing
    assert!(ledger.record(p, l).clearance.abs() < 1e-15);
    let f = ledger.record(p, l);
    ledger.advance(&[b]).unwrap();
    ledger.advance(&[a]).unwrap();
    for rule in [Rule::GlobalLedger, Rule::PerSphere] {
        assert!(!ledger.valid(&f, 0.0, rule), "{rule:?} reused a grazing fact after motion");
    }
    assert!(ledger.valid(&f, 0.0, Rule::Snapshot), "the snapshot rule sees the identical geometry");
}

/// The block check of the global-ledger rule (a branch-free bitmask over a receiver's 36
/// terms) gives what the per-term check gives, for every rule, on facts made at several
/// geometries of a moving scene, some far from every sphere and some grazing.
#[test]
fn block_certificate_checks_equal_the_per_term_checks() {
    use datagen::scene::{EMITTERS, receiver_position};
    use renderer::certificate::{Ledger, Rule};
    use renderer::memory::{FactStore, key};
    let scene = datagen::Scene::generate(400);
    for rule in [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot] {
        let (mut certified, mut refused) = (0usize, 0usize);
        let mut ledger = Ledger::new(&scene.spheres).unwrap();
        let mut store = FactStore::new(Some(rule));
        let mut spheres = scene.spheres.clone();
        for frame in 0..12u32 {
            // Record a third of the terms of receivers 0..40 at this geometry.
            for i in 0..40usize {
                for j in (0..EMITTERS).filter(|j| (i + *j + frame as usize).is_multiple_of(3)) {
                    store.commit(key(i, j), ledger.record(receiver_position(i), scene.emitters[j].position));
                }
            }
            // Move (frames 5 and 6 return to an earlier geometry, frame 8 stands still).
            let step = match frame {
                5 => -0.03,
                8 => 0.0,
                _ => 0.015,
            };
            for s in &mut spheres {
                s.center.x += step;
            }
            ledger.advance(&spheres).unwrap();
            for i in 0..40 {
                let block = store.receiver(i).expect("receiver has facts");
                let all = block.certify_all(&ledger, rule, EMITTERS);
                for (j, got) in all.iter().enumerate() {
                    assert_eq!(*got, block.certified(j, &ledger, rule), "{rule:?}, frame {frame}, term ({i}, {j})");
                    certified += got.is_some() as usize;
                    refused += (got.is_none() && block.newest_visible(j).is_some()) as usize;
                }
            }
        }
        assert!(certified > 1_000 && refused > 100, "{rule:?}: {certified} certified, {refused} stored but refused");
    }
}

/// The frame's batch runs every receiver through `Certified::draw_over` with buffers reused
/// from the receiver before: the open set refilled with the unresolved terms and a traced list
/// that already holds another receiver's terms must give exactly what the allocating forms
/// give, appended.
#[test]
fn batch_forms_with_reused_buffers_equal_the_allocating_forms() {
    let mut rng = SceneRng::new("tests/certificates/into", Stream::Labels);
    let (mut open, mut traced) = (vec![7usize, 3, 99], vec![(5usize, true), (1, false)]);
    for trial in 0..300 {
        let k = 1 + trial % 12;
        let (c, truth) = random_certified(&mut rng, k, trial % 4);
        let us: Vec<f64> = (0..1 + trial % 5).map(|_| rng.uniform()).collect();
        for draws in [Draws::Sequential, Draws::Iid] {
            let fresh = if draws == Draws::Sequential {
                c.sequential(&us, &mut Truth(&truth, 0))
            } else {
                c.iid(&us, &mut Truth(&truth, 0))
            };
            let start = traced.len();
            open.clear();
            open.extend(c.unresolved());
            let (estimate, exact) = c.draw_over(draws, &us, &mut Truth(&truth, 0), &mut open, &mut traced);
            assert_eq!((estimate, exact), (fresh.estimate, fresh.exact), "trial {trial}, {draws:?}");
            assert_eq!(&traced[start..], &fresh.traced[..], "trial {trial}, {draws:?}");
        }
    }
}
