//! Certificate soundness at every finite input (issue 12): adversarial geometry against exact
//! rational arithmetic, with no caller-chosen scale (the ledger's only margin is the rigorous
//! error bound of `datagen::oracle::clearance_error_bound`).
//!
//! Ground truth: every f64 is a dyadic rational, so the exact visibility of the segment trimmed
//! to `[f64(1e-4), f64(1 - 1e-4)]` against a closed ball is decided without rounding: with
//! `w = c - p`, `d = l - p`, `N = w·d`, `D = d·d`, the unclamped closest parameter is `N / D`
//! and the squared distance there is `|w|² - N²/D`; at a clamped parameter `T` it is
//! `|w - T d|²`. Both are compared with `r²` in exact integer arithmetic (no division).
//!
//! Trials (`trial`): scene sizes 1e-6..1e6, offsets up to 1e8 sizes from the origin, 1-4 spheres
//! placed at clearances 1e-13..1e-2 of the size on either side of the segment, one to three
//! motion steps moving every sphere toward the unsafe side by up to `1 - 1e-12` of the fact's
//! margin (sometimes with a radius change and an endpoint displacement `eta`, the E11 transfer
//! use), all three rules. Any accepted fact whose stored bit differs from the exact answer
//! fails the test.

use datagen::oracle::{SEGMENT_TRIM, Sphere, segment_distance};
use datagen::rng::{SceneRng, Stream};
use glam::DVec3;
use num_bigint::BigInt;
use num_traits::Zero;
use rayon::prelude::*;
use renderer::certificate::{Fact, Ledger, Rule, displacement_bound};

const RULES: [Rule; 3] = [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot];

/// An exact dyadic rational `m · 2^e`. Written here again on purpose, not taken from
/// `datagen::exact`: the oracle's exact near-tangency path must be checked by separate code.
#[derive(Clone, Debug)]
struct Dyadic {
    m: BigInt,
    e: i64,
}

impl Dyadic {
    fn from_f64(x: f64) -> Dyadic {
        assert!(x.is_finite());
        if x == 0.0 {
            return Dyadic { m: BigInt::zero(), e: 0 };
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        let (mant, e) = if exp == 0 { (frac, -1074) } else { (frac | (1u64 << 52), exp - 1075) };
        let m = BigInt::from(mant);
        Dyadic { m: if x < 0.0 { -m } else { m }, e }
    }
    fn mul(&self, o: &Dyadic) -> Dyadic {
        Dyadic { m: &self.m * &o.m, e: self.e + o.e }
    }
    fn add(&self, o: &Dyadic) -> Dyadic {
        let e = self.e.min(o.e);
        Dyadic { m: (&self.m << (self.e - e) as usize) + (&o.m << (o.e - e) as usize), e }
    }
    fn neg(&self) -> Dyadic {
        Dyadic { m: -&self.m, e: self.e }
    }
    fn sub(&self, o: &Dyadic) -> Dyadic {
        self.add(&o.neg())
    }
    fn cmp(&self, o: &Dyadic) -> std::cmp::Ordering {
        let d = self.sub(o);
        d.m.sign().cmp(&num_bigint::Sign::NoSign).then(std::cmp::Ordering::Equal)
    }
}

type V = [Dyadic; 3];
fn v(x: DVec3) -> V {
    [Dyadic::from_f64(x.x), Dyadic::from_f64(x.y), Dyadic::from_f64(x.z)]
}
fn vsub(a: &V, b: &V) -> V {
    [a[0].sub(&b[0]), a[1].sub(&b[1]), a[2].sub(&b[2])]
}
fn dot(a: &V, b: &V) -> Dyadic {
    a[0].mul(&b[0]).add(&a[1].mul(&b[1])).add(&a[2].mul(&b[2]))
}
fn scale(t: &Dyadic, a: &V) -> V {
    [t.mul(&a[0]), t.mul(&a[1]), t.mul(&a[2])]
}

/// Does the exact trimmed segment `p → l` meet the closed ball `s`?
fn exact_blocked(p: DVec3, l: DVec3, s: &Sphere) -> bool {
    use std::cmp::Ordering::*;
    let (p, l, c, r) = (v(p), v(l), v(s.center), Dyadic::from_f64(s.radius));
    let (d, w) = (vsub(&l, &p), vsub(&c, &p));
    let r2 = r.mul(&r);
    let (n, dd) = (dot(&w, &d), dot(&d, &d));
    let (t0, t1) = (Dyadic::from_f64(SEGMENT_TRIM), Dyadic::from_f64(1.0 - SEGMENT_TRIM));
    let at = |t: &Dyadic| {
        let e = vsub(&w, &scale(t, &d));
        dot(&e, &e).cmp(&r2) != Greater
    };
    if dd.m.is_zero() {
        return dot(&w, &w).cmp(&r2) != Greater;
    }
    if n.cmp(&t0.mul(&dd)) == Less {
        at(&t0)
    } else if n.cmp(&t1.mul(&dd)) == Greater {
        at(&t1)
    } else {
        // (|w|² - r²) D <= N²
        dot(&w, &w).sub(&r2).mul(&dd).cmp(&n.mul(&n)) != Greater
    }
}

fn exact_visible(p: DVec3, l: DVec3, spheres: &[Sphere]) -> bool {
    !spheres.iter().any(|s| exact_blocked(p, l, s))
}

/// What a batch of trials found.
#[derive(Clone, Debug, Default)]
struct Tally {
    trials: u64,
    /// Per rule: facts accepted after motion, and accepted facts that were false.
    accepted: [u64; 3],
    false_accepts: [u64; 3],
    /// Ordinary scale (size 1, no offset), motion below `1 - 1e-6` of the computed margin and
    /// the fact true under exact arithmetic: how many such facts, and how many each rule kept.
    ordinary_keepable: u64,
    ordinary_kept: [u64; 3],
    /// The oracle's bit against exact arithmetic at record time (issue 12, part 3): the
    /// oracle as shipped (exact near tangency) and the plain f64 formula without that step, by
    /// decade of offset / size (index 0: no offset).
    label_checked: u64,
    label_disagreements: u64,
    plain_checked: [u64; 9],
    plain_disagreements: [u64; 9],
}

impl Tally {
    fn merge(mut self, o: Tally) -> Tally {
        self.trials += o.trials;
        self.ordinary_keepable += o.ordinary_keepable;
        self.label_checked += o.label_checked;
        self.label_disagreements += o.label_disagreements;
        for k in 0..9 {
            self.plain_checked[k] += o.plain_checked[k];
            self.plain_disagreements[k] += o.plain_disagreements[k];
        }
        for k in 0..3 {
            self.accepted[k] += o.accepted[k];
            self.false_accepts[k] += o.false_accepts[k];
            self.ordinary_kept[k] += o.ordinary_kept[k];
        }
        self
    }
}

fn cube(rng: &mut SceneRng) -> DVec3 {
    DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
}

/// The fact's margin as the global rule charges it: `expiry - B_k` (what motion may use).
fn global_margin(ledger: &Ledger, f: &Fact) -> f64 {
    f.expiry - ledger.global_at(f.geometry)
}

/// One adversarial trial with `lo..lo + count` spheres near the segment.
// `!(m > 0.0)` is true for a NaN margin, which must count as "nothing to certify".
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn trial(rng: &mut SceneRng, t: &mut Tally, (lo, count): (usize, u64)) {
    t.trials += 1;
    let ordinary = rng.uniform() < 0.2;
    let size = if ordinary { 1.0 } else { 10f64.powf(rng.range(-6.0, 6.0)) };
    let decades = if ordinary || rng.uniform() < 0.1 { None } else { Some(rng.range(0.0, 8.0)) };
    let offset = decades.map_or(DVec3::ZERO, |e| rng.unit_vector() * size * 10f64.powf(e));
    let p = offset + cube(rng) * size;
    let l = p + rng.unit_vector() * size * rng.range(0.2, 2.0);
    let dir = (l - p).normalize();
    let n = lo + rng.below(count) as usize;
    let spheres: Vec<Sphere> = (0..n)
        .map(|_| {
            // A sphere at clearance ±10^[-13, -2] size from a point of the segment's interior.
            let q = p + (l - p) * rng.range(0.05, 0.95);
            let side = rng.unit_vector();
            let normal = (side - dir * side.dot(dir)).normalize();
            let radius = size * rng.range(0.05, 1.0);
            let gap = size * 10f64.powf(rng.range(-13.0, -2.0)) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
            Sphere { center: q + normal * (radius + gap), radius }
        })
        .collect();
    let Ok(mut ledger) = Ledger::new(&spheres) else { panic!("finite adversarial geometry is in the domain") };
    let fact = ledger.record(p, l);
    let truth0 = exact_visible(p, l, &spheres);
    t.label_checked += 1;
    t.label_disagreements += (truth0 != fact.visible) as u64;
    let plain = spheres.iter().map(|s| segment_distance(p, l, s.center) - s.radius).fold(f64::INFINITY, f64::min) > 0.0;
    let bucket = decades.map_or(0, |e| 1 + e as usize);
    t.plain_checked[bucket] += 1;
    t.plain_disagreements[bucket] += (plain != truth0) as u64;
    let margin = global_margin(&ledger, &fact);
    if !(margin > 0.0) {
        return; // nothing any rule could certify after motion
    }
    // How much of the margin motion and eta use together.
    let used = match rng.below(3) {
        0 => 1.0 - 1e-12,
        1 => 1.0 - 10f64.powf(rng.range(-12.0, -6.0)),
        _ => rng.range(0.0, 1.0 - 1e-6),
    };
    let eta_share = if rng.uniform() < 0.3 { rng.range(0.0, 1.0) } else { 0.0 };
    let steps = 1 + rng.below(3) as usize;
    let radius_share = if rng.uniform() < 0.3 { rng.range(0.0, 1.0) } else { 0.0 };
    let budget = margin * used * (1.0 - eta_share) / steps as f64;
    let mut now = spheres.clone();
    // With many spheres, sometimes one sphere alone moves past its own clearance toward the
    // segment (or away from it): the fact must fall, tracked sphere or not.
    if count > 4 && rng.uniform() < 0.5 {
        let k = rng.below(n as u64) as usize;
        let s = &mut now[k];
        let q = p + (l - p) * ((s.center - p).dot(l - p) / (l - p).length_squared()).clamp(0.0, 1.0);
        let away = (s.center - q).normalize_or(rng.unit_vector());
        let gap = (s.center - q).length() - s.radius;
        s.center -= away * gap * rng.range(1.0, 3.0);
        ledger.advance(&now).expect("adversarial motion stays in the domain");
    }
    for _ in 0..steps {
        for s in &mut now {
            // Toward the unsafe side: a clear segment sees the sphere approach and grow, a
            // blocked one sees it recede and shrink.
            let q = p + (l - p) * ((s.center - p).dot(l - p) / (l - p).length_squared()).clamp(0.0, 1.0);
            let away = (s.center - q).normalize_or(rng.unit_vector());
            let sign = if fact.visible { -1.0 } else { 1.0 };
            s.center += away * sign * budget * (1.0 - radius_share);
            s.radius = (s.radius - sign * budget * radius_share).max(0.0);
        }
        ledger.advance(&now).expect("adversarial motion stays in the domain");
    }
    // Endpoint displacement within eta (measured rigorously after rounding).
    let (p2, l2, eta) = if eta_share > 0.0 {
        let e = margin * used * eta_share;
        let (p2, l2) = (p + rng.unit_vector() * e, l + rng.unit_vector() * e);
        (p2, l2, displacement_bound(p, p2).max(displacement_bound(l, l2)))
    } else {
        (p, l, 0.0)
    };
    let truth = exact_visible(p2, l2, &now);
    let keepable = ordinary && used < 1.0 - 1e-6 && truth == truth0 && truth0 == fact.visible;
    t.ordinary_keepable += keepable as u64;
    for (k, rule) in RULES.iter().enumerate() {
        if ledger.valid(&fact, eta, *rule) {
            t.accepted[k] += 1;
            t.ordinary_kept[k] += keepable as u64;
            if fact.visible != truth {
                t.false_accepts[k] += 1;
                eprintln!(
                    "false accept: {rule:?} size {size:e} offset {offset:?} p {p:?} l {l:?} spheres {spheres:?} now {now:?} eta {eta:e}"
                );
            }
        }
    }
}

/// 1-4 spheres per segment (the issue-12 suite; its figures are in docs/RELIABILITY.md).
const FEW: (usize, u64) = (1, 4);
/// 5-16 spheres per segment, all within 1e-2 sizes of it: more than a fact tracks by name
/// (`TRACKED`), so the rest margin carries part of every clear fact.
const MANY: (usize, u64) = (5, 12);

fn run(trials: u64, tag: &str, spheres: (usize, u64)) -> Tally {
    const CHUNK: u64 = 10_000;
    let chunks = trials.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = SceneRng::new(&format!("tests/adversarial/{tag}/{c}"), Stream::Motion);
            let mut t = Tally::default();
            for _ in 0..CHUNK.min(trials - c * CHUNK) {
                trial(&mut rng, &mut t, spheres);
            }
            t
        })
        .reduce(Tally::default, Tally::merge)
}

fn report(t: &Tally) {
    eprintln!("adversarial certificate trials: {}", t.trials);
    for (k, rule) in RULES.iter().enumerate() {
        eprintln!(
            "  {rule:?}: accepted {} false {}; ordinary scale kept {} of {} keepable ({:.6})",
            t.accepted[k],
            t.false_accepts[k],
            t.ordinary_kept[k],
            t.ordinary_keepable,
            t.ordinary_kept[k] as f64 / t.ordinary_keepable.max(1) as f64
        );
    }
    eprintln!("  oracle vs exact at record time: {} of {} differ", t.label_disagreements, t.label_checked);
    for k in 0..9 {
        let what = if k == 0 { "no offset".to_string() } else { format!("offset 1e{}..1e{} sizes", k - 1, k) };
        eprintln!(
            "  plain f64 formula vs exact, {what}: {} of {} differ ({:.2e})",
            t.plain_disagreements[k],
            t.plain_checked[k],
            t.plain_disagreements[k] as f64 / t.plain_checked[k].max(1) as f64
        );
    }
}

/// Zero false accepts and exact labels, with the tally showing the run was not vacuous.
fn assert_sound_and_useful(t: &Tally, min_accepted_share: f64, ordinary: bool) {
    assert_eq!(t.false_accepts, [0; 3], "false accepts against exact arithmetic");
    assert_eq!(t.label_disagreements, 0, "the oracle's labels are exact");
    assert!(!ordinary || t.ordinary_keepable > 0, "no trial at ordinary scale: {t:?}");
    for k in 0..3 {
        assert!(t.accepted[k] as f64 > min_accepted_share * t.trials as f64, "rule {k} accepts real work: {t:?}");
        // At ordinary scale each rule keeps nearly all of what exact arithmetic would.
        assert!(
            !ordinary || t.ordinary_kept[k] as f64 >= 0.999 * t.ordinary_keepable as f64,
            "rounding costs more than it should at ordinary scale: {t:?}"
        );
    }
}

/// The normal run: 1e6 trials, what fits the CI budget (see docs/RELIABILITY.md for the long
/// run).
#[test]
fn slow_certificates_never_accept_a_false_fact_on_adversarial_geometry() {
    let t = run(1_000_000, "normal", FEW);
    report(&t);
    assert_sound_and_useful(&t, 0.1, true);
    assert!(t.plain_disagreements.iter().sum::<u64>() > 0, "the adversarial set does reach the f64 formula's limits");
}

/// The fast tier's sample of the same trials.
#[test]
fn certificates_never_accept_a_false_fact_on_a_quick_adversarial_sample() {
    let t = run(40_000, "quick", FEW);
    report(&t);
    assert_sound_and_useful(&t, 0.1, true);
}

/// Scenes with more spheres than a fact tracks by name (issue 14): the same adversarial
/// motion, every sphere pushed toward the unsafe side, zero false accepts.
#[test]
fn slow_certificates_with_untracked_spheres_never_accept_a_false_fact() {
    let t = run(200_000, "many", MANY);
    report(&t);
    assert_sound_and_useful(&t, 0.05, false);
}

/// The fast tier's sample with untracked spheres.
#[test]
fn certificates_with_untracked_spheres_never_accept_a_false_fact_on_a_quick_sample() {
    let t = run(8_000, "many-quick", MANY);
    report(&t);
    assert_sound_and_useful(&t, 0.05, false);
}

/// The long run (`cargo test --release --test adversarial -- --ignored`; trials from
/// `AUREOLE_ADVERSARIAL_TRIALS`, default 1e8). Its figures are recorded in docs/RELIABILITY.md.
#[test]
#[ignore]
fn long_run_certificates_never_accept_a_false_fact() {
    let trials = std::env::var("AUREOLE_ADVERSARIAL_TRIALS").ok().and_then(|s| s.parse().ok()).unwrap_or(100_000_000);
    let t = run(trials, "long", FEW);
    report(&t);
    assert_eq!(t.false_accepts, [0; 3]);
    assert_eq!(t.label_disagreements, 0);
}

/// The exact ground truth itself, on cases decided by hand.
#[test]
fn exact_visibility_decides_hand_cases() {
    let s = Sphere { center: DVec3::new(1.0, 0.0, 2.0), radius: 1.0 };
    let (p, l) = (DVec3::ZERO, DVec3::new(0.0, 0.0, 4.0));
    assert!(exact_blocked(p, l, &s), "tangent is blocked");
    assert!(!exact_blocked(p, l, &Sphere { center: DVec3::new(1.0 + 2f64.powi(-52), 0.0, 2.0), ..s }));
    assert!(exact_blocked(p, l, &Sphere { center: DVec3::new(1.0 - 2f64.powi(-52), 0.0, 2.0), ..s }));
    // Beyond the trimmed end: a sphere touching only the last 1e-4 of the segment is not met.
    assert!(!exact_blocked(p, l, &Sphere { center: DVec3::new(0.0, 0.0, 4.0 + 0.5), radius: 0.5 }));
    assert!(exact_blocked(p, l, &Sphere { center: DVec3::new(0.0, 0.0, 4.0 + 0.49), radius: 0.5 }));
    assert!(exact_blocked(p, p, &Sphere { center: DVec3::new(0.5, 0.0, 0.0), radius: 0.5 }), "a point segment");
}
