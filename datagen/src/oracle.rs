//! The physical oracle: signed clearance of a trimmed segment against opaque spheres (§19.9 C3).
//!
//! This is the single source of truth for labels, exact references and renderer queries.
//! `d(p, l, G) = min_s (dist(c_s, S(p, l)) - r_s)` with `S` the segment trimmed to
//! `u ∈ [SEGMENT_TRIM, 1 - SEGMENT_TRIM]`. Visible iff `d > 0`: tangency (`d == 0`) is blocked
//! and carries no positive margin.
//!
//! Numerics: the closest point is computed directly (`p + u*(l-p)`, then a vector norm) rather
//! than through `|w|² - (w·d)²/|d|²`, which cancels catastrophically for grazing segments far
//! from the origin. The result is therefore accurate to a few ulps of the scene scale, which
//! `datagen/tests/oracle.rs` checks against an independent quadratic formulation at scales 1e-6..1e6.

use glam::DVec3;

pub mod batch;
pub mod bvh;
pub use batch::SegmentBatch;
pub use bvh::SphereBvh;

/// From this many spheres the per-segment paths that look for a segment's nearest spheres (the
/// prior's features, a certificate's margins, the renderer's physical queries) go through a
/// [`SphereBvh`] instead of a scan; the one-query crossover measured in docs/BENCHMARKS.md
/// ("Many spheres") is about 30.
pub const HIERARCHY_SPHERES: usize = 64;

/// The segment parameter is clamped to `[SEGMENT_TRIM, 1 - SEGMENT_TRIM]` (PROTOCOL §1), so an
/// endpoint lying on a surface (a receiver on the floor, a sphere resting on it) does not count
/// as its own occluder by accident of rounding.
pub const SEGMENT_TRIM: f64 = 1e-4;

/// An opaque sphere.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sphere {
    pub center: DVec3,
    pub radius: f64,
}

/// A trimmed segment `p → l` with its direction and `1/|l-p|²` computed once, so testing it
/// against many spheres costs one dot product, one clamp and one norm per sphere.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    p: DVec3,
    l: DVec3,
    dir: DVec3,
    inv_len2: f64,
    /// `2^-45 x + 2^-499` with `x` (at least) the endpoints' largest coordinate magnitude: with
    /// `NEAR_REL * r` added, a clearance at most this far from 0 may have the wrong sign
    /// (see [`Segment::clearance`]); `x` is bounded by the sum of the coordinate magnitudes.
    near_zero: f64,
}

/// `2^-44`: the radius part of the near-tangency trigger.
const NEAR_REL: f64 = 1.0 / (1u64 << 44) as f64;

impl Segment {
    #[inline]
    pub fn new(p: DVec3, l: DVec3) -> Self {
        let dir = l - p;
        let len2 = dir.length_squared();
        // A degenerate segment (|l - p|² zero or subnormal, so |l - p| < 1.5e-154) is its own
        // endpoint: every u lands on p, which is within |l - p| of the segment, an error
        // [`clearance_error_bound`]'s absolute floor covers. An overflowing |l - p|² is NaN:
        // blocked and never certified, never "visible at distance 0".
        let inv_len2 = if len2 < f64::MIN_POSITIVE {
            0.0
        } else if len2 < f64::INFINITY {
            1.0 / len2
        } else {
            f64::NAN
        };
        // The sum of the endpoints' coordinate magnitudes bounds their largest one, costs no
        // branch and no NaN fix-up (a NaN makes the clearance NaN anyway), and only enlarges
        // the trigger, which is always safe.
        let x = (p.abs() + l.abs()).element_sum();
        let near_zero = 2.0 * CLEARANCE_REL * x + 2.0 * CLEARANCE_FLOOR;
        Segment { p, l, dir, inv_len2, near_zero }
    }

    /// Distance from `c` to the trimmed segment.
    #[inline]
    pub fn distance(&self, c: DVec3) -> f64 {
        let u = ((c - self.p).dot(self.dir) * self.inv_len2).clamp(SEGMENT_TRIM, 1.0 - SEGMENT_TRIM);
        (self.p + u * self.dir - c).length()
    }

    /// Signed clearance against `spheres`: positive means visible, by at least that margin (C3).
    /// With no spheres the segment is unobstructed: `+∞`. A NaN anywhere propagates (`f64::min`
    /// would silently drop it and call broken geometry visible), and so does an infinite radius
    /// or a clearance of `-∞`: blocked, never certified. (A sphere whose distance overflows to
    /// `+∞` is farther than 1e154 and reads as clear; the certificate ledger never sees one,
    /// since it refuses magnitudes above [`MAX_MAGNITUDE`].)
    ///
    /// **The sign is exact** for inputs within [`MAX_MAGNITUDE`]: a sphere's computed clearance
    /// `d̂` can have the wrong sign only if `|d̂| <= E` ([`clearance_error_bound`]). Since the
    /// centre of a sphere that nearly touches the segment is within `r + |d|` of it,
    /// `E <= 2^-46 (x + 2r + |d̂| + E) + 2^-500`, so `|d̂| > 2^-45 (x + 2r) + 2^-499` implies
    /// `|d̂| > E`. Below that threshold (near tangency, almost never) the sign is decided by
    /// [`crate::exact::blocked`] in integer arithmetic: a sign that was wrong becomes `0.0`
    /// (blocked, no margin) or `f64::MIN_POSITIVE` (visible, no usable margin).
    #[inline]
    pub fn clearance(&self, spheres: &[Sphere]) -> f64 {
        // The f64 clearance, branch-free over the spheres, and the sum of the radii (a bound on
        // the largest): the sign of the minimum can be wrong only if
        // |min| <= 2^-45 (x + 2 r_max) + 2^-499 (see above), so one test after the loop decides
        // whether the exact refinement runs (almost never; an infinite radius also takes it).
        let (mut acc, mut r_sum) = (f64::INFINITY, 0.0f64);
        for s in spheres {
            let d = self.distance(s.center) - s.radius;
            acc = if d < acc || d.is_nan() { d } else { acc };
            r_sum += s.radius.abs();
        }
        self.settle(acc, r_sum, spheres)
    }

    /// The f64 clearance without the exact-sign step near tangency: **not** the oracle (a
    /// sign within rounding of zero may be wrong), with its NaN rules. It exists so the
    /// benchmark can state what exact signs cost the one-segment path, in the same sitting.
    #[doc(hidden)]
    #[inline]
    pub fn clearance_unrefined(&self, spheres: &[Sphere]) -> f64 {
        let mut acc = f64::INFINITY;
        for s in spheres {
            let d = self.distance(s.center) - s.radius;
            acc = if d < acc || d.is_nan() { d } else { acc };
        }
        acc
    }

    /// [`Segment::clearance`] for a caller that has already computed every sphere's
    /// `distance(c) - r` (e.g. to keep per-sphere margins) and keeps `radius_sum(spheres)` for
    /// its geometry (so a query against many spheres does not walk them all again for it):
    /// `min` must be their minimum in `spheres` order with a NaN propagating (`if d < min ||
    /// d.is_nan() { d } else { min }`) and `radius_sum` exactly [`radius_sum`] (a smaller sum
    /// could skip the exact-sign step); the result is then the oracle's, bit for bit, exact
    /// sign included.
    #[inline]
    pub fn clearance_from_min_summed(&self, min: f64, radius_sum: f64, spheres: &[Sphere]) -> f64 {
        debug_assert_eq!(radius_sum.to_bits(), self::radius_sum(spheres).to_bits(), "the spheres' own radius sum");
        self.settle(min, radius_sum, spheres)
    }

    /// The exact-sign step: a minimum within the near-tangency trigger is recomputed with
    /// exact signs (almost never).
    #[inline(always)]
    fn settle(&self, acc: f64, r_sum: f64, spheres: &[Sphere]) -> f64 {
        if acc.abs() <= self.near_zero + NEAR_REL * r_sum {
            let (p, l) = (self.p, self.l);
            return Segment::refined(p.x, p.y, p.z, l.x, l.y, l.z, spheres);
        }
        acc
    }

    /// [`Segment::clearance`] with every near-tangent sphere's sign decided exactly. Takes the
    /// endpoints, not `&self`, so the hot path's segment never has its address taken (with
    /// `&self` the compiler kept the segment in memory and halved the oracle's throughput).
    /// (Scalars, not two `DVec3`s: they travel in registers, so the hot path stores nothing.)
    #[cold]
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    // `!(x < y)` is true for NaN, which this test must catch (`x >= y` is not).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn refined(px: f64, py: f64, pz: f64, lx: f64, ly: f64, lz: f64, spheres: &[Sphere]) -> f64 {
        let (p, l) = (DVec3::new(px, py, pz), DVec3::new(lx, ly, lz));
        let seg = Segment::new(p, l);
        let in_domain = max_abs(p).max(max_abs(l)) <= MAX_MAGNITUDE;
        spheres.iter().fold(f64::INFINITY, |acc, s| {
            let mut d = seg.distance(s.center) - s.radius;
            if !(d.abs() < f64::INFINITY) {
                return f64::NAN;
            }
            if in_domain && d.abs() <= seg.near_zero + NEAR_REL * s.radius.abs() {
                d = exact_sign(p, l, d, s);
            }
            if acc.is_nan() || d >= acc { acc } else { d }
        })
    }
}

/// `d` with the exact sign of the clearance of `p → l` against `s` (see [`Segment::clearance`]).
fn exact_sign(p: DVec3, l: DVec3, d: f64, s: &Sphere) -> f64 {
    if !(s.center.is_finite() && s.radius.is_finite()) {
        return f64::NAN;
    }
    match crate::exact::blocked(p, l, s) {
        true if d > 0.0 => 0.0,
        false if d <= 0.0 => f64::MIN_POSITIVE,
        _ => d,
    }
}

/// The sum of `spheres`' radius magnitudes, in slice order: a bound on the largest radius for
/// the near-tangency trigger of [`Segment::clearance`] (which sums them as it goes).
#[inline]
pub fn radius_sum(spheres: &[Sphere]) -> f64 {
    spheres.iter().fold(0.0f64, |a, s| a + s.radius.abs())
}

/// The largest coordinate magnitude geometry may have for [`clearance_error_bound`] to hold:
/// `2^500` (≈ 3.3e150). Below it no product or square in the clearance overflows.
pub const MAX_MAGNITUDE: f64 = f64::from_bits((1023u64 + 500) << 52);

/// The largest coordinate magnitude of a point (NaN if any coordinate is NaN).
#[inline]
pub fn max_abs(v: DVec3) -> f64 {
    let a = v.abs();
    // Past the NaN test a plain comparison is `f64::max` (no NaN to ignore; the magnitudes
    // are never -0) in one instruction instead of its NaN-handling sequence.
    let larger = |x: f64, y: f64| if x > y { x } else { y };
    if v.is_nan() { f64::NAN } else { larger(larger(a.x, a.y), a.z) }
}

/// Relative coefficient of [`clearance_error_bound`]: `2^-46 = 128 u` (the derivation needs `66.5 u`).
const CLEARANCE_REL: f64 = 1.0 / (1u64 << 46) as f64;
/// Absolute floor of [`clearance_error_bound`]: `2^-500`.
const CLEARANCE_FLOOR: f64 = f64::from_bits((1023u64 - 500) << 52);

/// A rigorous bound on `|d̂ - d|`, the error of one sphere's computed clearance
/// `d̂ = Segment::new(p, l).distance(c) - r` against the exact clearance `d` of the same f64
/// inputs, where `x` is the largest coordinate magnitude of `p`, `l` and `c` and all
/// magnitudes are at most [`MAX_MAGNITUDE`]: `E = 2^-46 (x + |r|) + 2^-500`.
///
/// Derivation (`u = 2^-53`, `fl(a ∘ b) = (a ∘ b)(1 + δ)`, `|δ| <= u`; `A = √3 x` bounds every
/// point's norm; `y = p + û (l - p)` is the exact point at the computed, clamped parameter `û`,
/// which lies in the f64 trim interval, so `|y_i| <= x`):
/// 1. The computed point `x̂ = fl(p + fl(û · fl(l - p)))` is within `5u x (1 + 2u)` of `y` per
///    component, so `|x̂ - y| <= 5 u A (1 + 2u)`.
/// 2. `ê = fl(x̂ - c)` is within `u |x̂ - c|` of `x̂ - c`; the norm `D̂ = fl(√fl(ê·ê))` is within
///    `2.51 u |ê|` of `|ê|` (γ₃ for the dot product, one rounding for the root), and
///    `|x̂ - c| <= 2A (1 + 5u)`. Together `|D̂ - |y - c|| <= 12.1 u A`.
/// 3. Upper side: `d <= |y - c| - r` because `y` is on the trimmed segment.
/// 4. Lower side: `d = g(u*) - r` with `g(t) = |p + t (l - p) - c|` convex and `L`-Lipschitz
///    (`L = |l - p|`) and `u* = clamp(t*)`, `t* = (c - p)·(l - p) / L²`. Clamping is
///    1-Lipschitz, so `g(û) - g(u*) <= L |t̂ - t*|`; the dot product is within `5.01 u S L`
///    (`S = |c - p| <= 2A`), `1/fl(|l - p|²)` within `6.03 u` relative and the product one more
///    rounding, so `L |t̂ - t*| <= 12.1 u S <= 24.2 u A`. When `|l - p|²` is subnormal the
///    segment is treated as its endpoint (`inv_len2 = 0`) and `L |t̂ - t*| <= L < 1.5e-154`.
/// 5. The final `fl(D̂ - r)` adds `u (2A + |r|)(1 + 13u)`.
///
/// Sum: `|d̂ - d| <= 38.4 u A + u |r| + O(u²) <= 66.5 u x + u |r|` plus, for underflow in the
/// squares and products (absolute error `2^-1075` each), less than `1e-150`; the constants
/// used (`128 u`, `2^-500 ≈ 3e-151`) cover both with a factor of almost 2 to spare, which also
/// covers the rounding of the bound's own evaluation (rounded up once more). A margin below
/// `E` certifies nothing; at floor36's scale (`x + r ≈ 12`) `E ≈ 1.7e-13`.
#[inline]
pub fn clearance_error_bound(x: f64, r: f64) -> f64 {
    (CLEARANCE_REL * (x + r.abs())).next_up() + CLEARANCE_FLOOR
}

/// Distance from `c` to the trimmed segment `p → l`.
#[inline]
pub fn segment_distance(p: DVec3, l: DVec3, c: DVec3) -> f64 {
    Segment::new(p, l).distance(c)
}

/// Signed clearance `d(p, l, G)` of the trimmed segment `p → l` (see [`Segment::clearance`]).
#[inline]
pub fn clearance(p: DVec3, l: DVec3, spheres: &[Sphere]) -> f64 {
    Segment::new(p, l).clearance(spheres)
}

/// Visibility implied by a clearance: strictly positive only. NaN is blocked, never visible.
#[inline]
pub fn visible_from_clearance(d: f64) -> bool {
    d > 0.0
}

/// Exact visibility of the segment `p → l`.
#[inline]
pub fn visible(p: DVec3, l: DVec3, spheres: &[Sphere]) -> bool {
    visible_from_clearance(clearance(p, l, spheres))
}
