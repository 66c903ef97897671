//! The physical oracle against an independent formulation, and at its extremes.
//!
//! The oracle computes a signed clearance from the closest point of the trimmed segment. The
//! independent formulation here never computes a distance: it solves the ray-sphere quadratic
//! `|p + uD - c|² = r²` with the cancellation-free discriminant `Δ = a (r² - |f⊥|²)` (pbrt-v4,
//! `f⊥` the component of `p - c` orthogonal to `D`) and the stable root pair `q/a`, `cc/q`, and
//! asks whether the root interval meets `[ε, 1 - ε]`. The two must agree on visibility
//! everywhere outside a band `|d| <= BAND · scale` around tangency, `scale` being the largest
//! coordinate magnitude of the configuration.

use datagen::oracle::{SEGMENT_TRIM, Sphere, clearance, segment_distance, visible, visible_from_clearance};
/// Independent: does the trimmed segment meet the closed ball? (The audit oracle.)
use datagen::quadratic::blocked_by as blocked_by_quadratic;
use datagen::rng::{SceneRng, Stream};
use glam::DVec3;

/// Relative half-width of the tangency band in which the two formulations may disagree.
const BAND: f64 = 1e-12;

fn scale_of(p: DVec3, l: DVec3, spheres: &[Sphere]) -> f64 {
    spheres
        .iter()
        .map(|s| s.center.abs().max_element().max(s.radius))
        .fold(p.abs().max_element().max(l.abs().max_element()), f64::max)
}

/// Returns (checked, disagreements outside the band, largest |d|/scale among all disagreements).
fn compare(p: DVec3, l: DVec3, spheres: &[Sphere]) -> (bool, f64) {
    let d = clearance(p, l, spheres);
    let independent = !spheres.iter().any(|s| blocked_by_quadratic(p, l, s));
    let scale = scale_of(p, l, spheres);
    if visible_from_clearance(d) == independent { (true, 0.0) } else { (d.abs() <= BAND * scale, d.abs() / scale) }
}

fn rand_vec(rng: &mut SceneRng, lo: f64, hi: f64) -> DVec3 {
    DVec3::new(rng.range(lo, hi), rng.range(lo, hi), rng.range(lo, hi))
}

#[test]
fn agrees_with_quadratic_on_two_million_random_segments() {
    let mut rng = SceneRng::new("tests/oracle/random", Stream::Labels);
    let (mut worst, mut mismatches) = (0.0f64, 0);
    for k in 0..2_000_000 {
        // Sweep scene scales 1e-6 .. 1e6 (a new decade every 1/13 of the run).
        let scale = 10f64.powi(k % 13 - 6);
        let p = rand_vec(&mut rng, -4.0, 4.0) * scale;
        let l = rand_vec(&mut rng, -4.0, 4.0) * scale;
        let spheres: Vec<Sphere> = (0..3)
            .map(|_| Sphere { center: rand_vec(&mut rng, -4.0, 4.0) * scale, radius: rng.range(0.05, 2.0) * scale })
            .collect();
        let (ok, rel) = compare(p, l, &spheres);
        assert!(ok, "disagreement outside the band: p {p} l {l} spheres {spheres:?}");
        if rel > 0.0 {
            mismatches += 1;
            worst = worst.max(rel);
        }
    }
    // Random segments essentially never land inside the band.
    assert!(mismatches < 5, "{mismatches} in-band disagreements (worst {worst:e})");
}

/// A sphere placed at exactly `r + delta` from the segment's interior closest point.
fn tangent_config(rng: &mut SceneRng, scale: f64, delta_rel: f64) -> (DVec3, DVec3, Sphere, f64) {
    let p = rand_vec(rng, -4.0, 4.0) * scale;
    let l = p + rng.unit_vector() * rng.range(0.5, 6.0) * scale;
    let u = rng.range(0.05, 0.95);
    let dir = (l - p).normalize();
    let n = (rng.unit_vector() - dir * rng.unit_vector().dot(dir)).normalize_or_zero();
    let n = if n == DVec3::ZERO { dir.any_orthonormal_vector() } else { (n - dir * n.dot(dir)).normalize() };
    let r = rng.range(0.1, 2.0) * scale;
    let delta = delta_rel * scale;
    let c = p + u * (l - p) + n * (r + delta);
    (p, l, Sphere { center: c, radius: r }, delta)
}

#[test]
fn grazing_and_tangent_segments_have_the_constructed_clearance() {
    let mut rng = SceneRng::new("tests/oracle/tangent", Stream::Labels);
    for k in 0..200_000 {
        let scale = 10f64.powi((k % 13) as i32 - 6);
        let delta_rel = [0.0, 1e-15, -1e-15, 1e-11, -1e-11, 1e-6, -1e-6, 1e-3, -1e-3][k % 9];
        let (p, l, s, delta) = tangent_config(&mut rng, scale, delta_rel);
        let d = clearance(p, l, &[s]);
        // Clearance is accurate to a few ulps of the configuration's scale.
        let tol = 64.0 * f64::EPSILON * scale_of(p, l, &[s]);
        assert!((d - delta).abs() <= tol, "clearance {d:e} vs constructed {delta:e} (tol {tol:e})");
        let (ok, _) = compare(p, l, &[s]);
        assert!(ok, "disagreement outside band at constructed delta {delta:e}");
        if delta.abs() > tol {
            assert_eq!(visible(p, l, &[s]), delta > 0.0, "sign of a clear grazing case");
        }
    }
}

#[test]
fn exact_tangency_is_blocked_and_has_no_positive_margin() {
    // Axis-aligned so every quantity is exact in binary floating point.
    for scale in [2f64.powi(-20), 0.5, 1.0, 8.0, 2f64.powi(20)] {
        let p = DVec3::new(0.0, 0.0, 0.0) * scale;
        let l = DVec3::new(0.0, 0.0, 4.0) * scale;
        let s = Sphere { center: DVec3::new(1.0, 0.0, 2.0) * scale, radius: scale };
        assert_eq!(clearance(p, l, &[s]), 0.0);
        assert!(!visible(p, l, &[s]), "tangency must be blocked");
        assert!(blocked_by_quadratic(p, l, &s), "closed-ball convention in the independent oracle too");
    }
}

#[test]
fn sphere_resting_on_the_floor_blocks_the_receiver_beneath_it() {
    let mut rng = SceneRng::new("tests/oracle/floor", Stream::Labels);
    for _ in 0..10_000 {
        let r = rng.range(0.6, 1.2);
        let c = DVec3::new(rng.range(-1.6, 1.6), rng.range(-3.4, 3.4), r); // touching z = 0
        let p = DVec3::new(c.x, c.y, 0.0);
        let l = DVec3::new(rng.range(-2.7, 2.7), rng.range(-4.7, 4.7), 4.0);
        let s = Sphere { center: c, radius: r };
        assert!(!visible(p, l, &[s]), "receiver at the contact point must be shadowed");
        assert!(blocked_by_quadratic(p, l, &s));
    }
}

#[test]
fn receiver_directly_below_an_emitter() {
    let p = DVec3::new(0.25, -1.5, 0.0);
    let l = DVec3::new(0.25, -1.5, 4.0);
    for (offset, want_visible) in [(0.5 + 1e-9, true), (0.5 - 1e-9, false), (0.5, false), (2.0, true)] {
        let s = Sphere { center: DVec3::new(0.25 + offset, -1.5, 2.0), radius: 0.5 };
        assert_eq!(visible(p, l, &[s]), want_visible, "offset {offset}");
        assert!((clearance(p, l, &[s]) - (offset - 0.5)).abs() < 1e-15);
        assert_eq!(!blocked_by_quadratic(p, l, &s), want_visible);
    }
}

#[test]
fn trimming_ignores_spheres_touching_only_the_endpoints() {
    // A sphere that contains only a sliver of the segment below u = 1e-4 does not block.
    let p = DVec3::ZERO;
    let l = DVec3::new(0.0, 0.0, 4.0);
    let s = Sphere { center: DVec3::new(0.0, 0.0, -1.0), radius: 1.0 + 2e-4 }; // reaches u = 5e-5
    assert!(visible(p, l, &[s]));
    assert!(!blocked_by_quadratic(p, l, &s));
    // Distance is measured to the trimmed segment, not to the line.
    assert!((segment_distance(p, l, DVec3::new(0.0, 0.0, 10.0)) - (10.0 - 4.0 * (1.0 - SEGMENT_TRIM))).abs() < 1e-12);
}

#[test]
fn powers_of_two_scale_clearance_exactly() {
    let mut rng = SceneRng::new("tests/oracle/scale", Stream::Labels);
    for _ in 0..100_000 {
        let p = rand_vec(&mut rng, -4.0, 4.0);
        let l = rand_vec(&mut rng, -4.0, 4.0);
        let spheres: Vec<Sphere> =
            (0..3).map(|_| Sphere { center: rand_vec(&mut rng, -4.0, 4.0), radius: rng.range(0.1, 2.0) }).collect();
        let d = clearance(p, l, &spheres);
        for e in [-20, -7, 7, 20] {
            let k = 2f64.powi(e);
            let scaled: Vec<Sphere> =
                spheres.iter().map(|s| Sphere { center: s.center * k, radius: s.radius * k }).collect();
            assert_eq!(clearance(p * k, l * k, &scaled), d * k);
        }
    }
}

#[test]
fn degenerate_and_non_finite_inputs_never_claim_visibility() {
    let s = Sphere { center: DVec3::new(0.0, 0.0, 2.0), radius: 0.5 };
    // A zero-length segment is a point: visible iff the point is outside every sphere.
    assert!(visible(DVec3::ZERO, DVec3::ZERO, &[s]));
    assert!(!visible(DVec3::new(0.0, 0.0, 2.0), DVec3::new(0.0, 0.0, 2.0), &[s]));
    let nan = DVec3::new(f64::NAN, 0.0, 0.0);
    assert!(!visible(nan, DVec3::new(0.0, 0.0, 4.0), &[s]), "NaN geometry is blocked, never visible");
    assert_eq!(clearance(DVec3::ZERO, DVec3::ONE, &[]), f64::INFINITY);
}

/// Issue 12: degenerate and overflowing segments, and non-finite geometry, are blocked (NaN)
/// in the oracle and handled without division by zero in the independent quadratic.
#[test]
fn degenerate_and_overflowing_segments_are_never_called_visible_by_accident() {
    use datagen::oracle::{Sphere, clearance, visible};
    let s = [Sphere { center: DVec3::new(0.0, 0.0, 1e-3), radius: 0.5 }];
    let far = DVec3::new(1e300, 1e300, 1e300);
    assert!(clearance(-far, far, &s).is_nan(), "an overflowing |l - p|² is NaN, not visible");
    assert!(!visible(-far, far, &s));
    // A zero-length segment is its endpoint, in both oracles.
    let inside = DVec3::new(0.0, 0.0, 0.2);
    assert!(!visible(inside, inside, &s));
    assert!(datagen::quadratic::blocked_by(inside, inside, &s[0]));
    let outside = DVec3::new(0.0, 3.0, 0.0);
    assert!(visible(outside, outside, &s));
    assert!(!datagen::quadratic::blocked_by(outside, outside, &s[0]));
    // Non-finite geometry is blocked.
    let nan = [Sphere { center: DVec3::new(f64::NAN, 0.0, 0.0), radius: 0.1 }];
    assert!(!visible(outside, DVec3::new(0.0, -3.0, 0.0), &nan));
    let inf = [Sphere { center: DVec3::ZERO, radius: f64::INFINITY }];
    assert!(clearance(outside, DVec3::new(0.0, -3.0, 0.0), &inf).is_nan());
}

/// Issue 12, part 3: near tangency the sign is decided exactly (integer arithmetic), at every
/// offset from the origin; the f64 formula alone gets some of these wrong.
#[test]
fn near_tangent_signs_are_exact_at_large_offsets() {
    use datagen::oracle::{Sphere, visible};
    for offset in [0.0, 1e4, 1e8, 1e12] {
        let o = DVec3::new(offset, -offset, offset);
        let (p, l) = (o, o + DVec3::new(0.0, 0.0, 4.0));
        let c = o + DVec3::new(1.0, 0.0, 2.0);
        // Radii one ulp either side of tangency (distance exactly 1 only when 1.0 is exact).
        for (r, want_visible) in [(1.0f64.next_down(), true), (1.0, false), (1.0f64.next_up(), false)] {
            let s = [Sphere { center: c, radius: r }];
            let exact = datagen::exact::blocked(p, l, &s[0]);
            assert_eq!(visible(p, l, &s), !exact, "offset {offset:e} radius {r}");
            if offset == 0.0 {
                assert_eq!(!exact, want_visible, "the tangent case itself at the origin");
            }
        }
    }
}

/// Issue 15: the structure-of-arrays batch returns the scalar oracle's clearance bit for bit,
/// on every kernel this CPU has: floor36 terms, near-tangent configurations at every scale and
/// offset (so the exact refinement runs inside batches), degenerate and non-finite segments,
/// no spheres and many, and batch lengths that are not a multiple of the block.
#[test]
fn batch_clearances_are_the_scalar_oracle_bit_for_bit() {
    use datagen::oracle::batch::{Kernel, SegmentBatch};
    use datagen::scene::{EMITTERS, RECEIVERS, receiver_position};
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    let check = |segs: &[(DVec3, DVec3)], spheres: &[Sphere], what: &str| {
        let mut batch = SegmentBatch::with_capacity(segs.len());
        for &(p, l) in segs {
            batch.push(p, l);
        }
        for kernel in Kernel::available() {
            let mut out = vec![0.0; segs.len()];
            batch.clearances_into(spheres, &mut out, kernel);
            for (k, (&(p, l), &d)) in segs.iter().zip(&out).enumerate() {
                let want = clearance(p, l, spheres);
                assert!(same(d, want), "{what}, {kernel:?}, segment {k}: batch {d:e}, scalar {want:e}");
            }
        }
    };
    // floor36: every term of three scenes.
    for id in [0u32, 100, 4321] {
        let scene = datagen::Scene::generate(id);
        let segs: Vec<_> = (0..RECEIVERS)
            .flat_map(|i| (0..EMITTERS).map(move |j| (i, j)))
            .map(|(i, j)| (receiver_position(i), scene.emitters[j].position))
            .collect();
        check(&segs, &scene.spheres, &format!("floor36 scene {id}"));
    }
    // Near tangency at scales 1e-6..1e6 and offsets up to 1e12: one tangent sphere per
    // segment plus two random ones, so the minimum is sometimes the tangent one.
    let mut rng = SceneRng::new("tests/oracle/batch", Stream::Labels);
    let (mut refined, mut segs, mut all) = (0usize, Vec::new(), Vec::new());
    for k in 0..6_000 {
        let scale = 10f64.powi((k % 13) as i32 - 6);
        let offset = DVec3::splat([0.0, 1e4, 1e8, 1e12][k % 4] * scale);
        let delta_rel = [0.0, 1e-15, -1e-15, 1e-13, -1e-13, 1e-3][k % 6];
        let (p, l, s, _) = tangent_config(&mut rng, scale, delta_rel);
        let s = Sphere { center: s.center + offset, ..s };
        segs.push((p + offset, l + offset));
        all.push(s);
        refined += (clearance(p + offset, l + offset, &[s]).abs() < 1e-9 * scale) as usize;
        if segs.len() == 300 {
            // The spheres of a batch are shared, so test each segment's own sphere in a batch
            // of its own scale and offset: 300 segments, 3 spheres.
            let spheres = [all[0], all[150], all[299]];
            check(&segs, &spheres, "near-tangent batch");
            for (j, &(p, l)) in segs.iter().enumerate() {
                check(&[(p, l)], &[all[j]], "near-tangent single");
            }
            segs.clear();
            all.clear();
        }
    }
    assert!(refined > 1_000, "the set exercises near tangency ({refined} near-zero clearances)");
    // Degenerate and non-finite segments and spheres.
    let far = DVec3::splat(1e300);
    let odd = [
        (DVec3::ZERO, DVec3::ZERO),
        (-far, far),
        (DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ONE),
        (DVec3::ZERO, DVec3::splat(f64::INFINITY)),
        (DVec3::new(0.0, 3.0, 0.0), DVec3::new(0.0, -3.0, 0.0)),
    ];
    let sphere_sets: [Vec<Sphere>; 4] = [
        vec![],
        vec![Sphere { center: DVec3::new(0.0, 0.0, 1e-3), radius: 0.5 }],
        vec![Sphere { center: DVec3::ZERO, radius: f64::INFINITY }, Sphere { center: DVec3::ONE, radius: 0.1 }],
        vec![Sphere { center: DVec3::new(f64::NAN, 0.0, 0.0), radius: 0.1 }; 2],
    ];
    for spheres in &sphere_sets {
        check(&odd, spheres, "degenerate");
    }
    // Many spheres, and a length that is not a multiple of the block.
    let spheres: Vec<Sphere> =
        (0..40).map(|_| Sphere { center: rand_vec(&mut rng, -4.0, 4.0), radius: rng.range(0.05, 0.6) }).collect();
    let segs: Vec<_> = (0..777).map(|_| (rand_vec(&mut rng, -4.0, 4.0), rand_vec(&mut rng, -4.0, 4.0))).collect();
    check(&segs, &spheres, "40 spheres");
}

/// Issue 14: the bounding-sphere hierarchy returns the brute-force oracle's clearance bit for
/// bit with 0 to 3,000 spheres: random segments through the cloud, segments grazing a member
/// (so the exact refinement runs), segments far from the origin, and non-finite or
/// out-of-domain segments (which take the brute-force path).
#[test]
fn sphere_hierarchy_is_the_brute_force_oracle_bit_for_bit() {
    use datagen::oracle::SphereBvh;
    let mut rng = SceneRng::new("tests/oracle/bvh", Stream::Labels);
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    let mut grazing = 0usize;
    for &(n, offset) in &[(0usize, 0.0), (1, 0.0), (3, 0.0), (30, 1e6), (300, 0.0), (3000, 0.0), (300, 1e10)] {
        // A cloud of n spheres in a 16-unit cube, radii shrinking with n so rays get through.
        let o = DVec3::splat(offset);
        let r_scale = 2.0 / (n.max(1) as f64).cbrt();
        let spheres: Vec<Sphere> = (0..n)
            .map(|_| Sphere { center: o + rand_vec(&mut rng, -8.0, 8.0), radius: rng.range(0.05, 1.0) * r_scale })
            .collect();
        let bvh = SphereBvh::build(&spheres).unwrap();
        let trials = if n >= 3000 { 1_500 } else { 6_000 };
        for k in 0..trials {
            let (p, l) = if k % 3 == 0 && n > 0 {
                // Grazing one member: its surface point nearest a random direction, +/- a hair.
                let s = spheres[k % n];
                let dir = rng.unit_vector();
                let side = dir.any_orthonormal_vector();
                let hair = [0.0, 1e-14, -1e-14, 1e-9][k % 4] * s.radius;
                let touch = s.center + side * (s.radius + hair);
                grazing += 1;
                (touch - dir * 20.0, touch + dir * 20.0)
            } else {
                (o + rand_vec(&mut rng, -12.0, 12.0), o + rand_vec(&mut rng, -12.0, 12.0))
            };
            let (got, want) = (bvh.clearance(p, l), clearance(p, l, &spheres));
            assert!(same(got, want), "{n} spheres, trial {k}: hierarchy {got:e}, brute force {want:e}");
        }
        for (p, l) in [
            (DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ONE),
            (DVec3::ZERO, DVec3::splat(f64::INFINITY)),
            (-DVec3::splat(1e300), DVec3::splat(1e300)),
            (o, o),
        ] {
            assert!(same(bvh.clearance(p, l), clearance(p, l, &spheres)), "{n} spheres, odd segment {p} {l}");
        }
    }
    assert!(grazing > 10_000, "{grazing} grazing segments");
    // Spheres the oracle's bound does not cover are refused, with the index named.
    let bad =
        [Sphere { center: DVec3::ZERO, radius: 1.0 }, Sphere { center: DVec3::new(f64::NAN, 0.0, 0.0), radius: 1.0 }];
    assert_eq!(SphereBvh::build(&bad).unwrap_err().to_string(), "sphere 1: centre and radius must be finite");
    let neg = [Sphere { center: DVec3::ZERO, radius: -1.0 }];
    assert!(SphereBvh::build(&neg).unwrap_err().to_string().contains("radius must be >= 0"));
}
