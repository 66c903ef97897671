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
//! `tests/oracle.rs` checks against an independent quadratic formulation at scales 1e-6..1e6.

use glam::DVec3;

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
    dir: DVec3,
    inv_len2: f64,
}

impl Segment {
    #[inline]
    pub fn new(p: DVec3, l: DVec3) -> Self {
        let dir = l - p;
        let len2 = dir.length_squared();
        // A degenerate segment is its own endpoint; the trim interval still applies.
        Segment { p, dir, inv_len2: if len2 > 0.0 { 1.0 / len2 } else { 0.0 } }
    }

    /// Distance from `c` to the trimmed segment.
    #[inline]
    pub fn distance(&self, c: DVec3) -> f64 {
        let u = ((c - self.p).dot(self.dir) * self.inv_len2).clamp(SEGMENT_TRIM, 1.0 - SEGMENT_TRIM);
        (self.p + u * self.dir - c).length()
    }

    /// Signed clearance against `spheres`: positive means visible, by at least that margin (C3).
    /// With no spheres the segment is unobstructed: `+∞`. A NaN anywhere propagates (`f64::min`
    /// would silently drop it and call broken geometry visible).
    #[inline]
    pub fn clearance(&self, spheres: &[Sphere]) -> f64 {
        spheres
            .iter()
            .map(|s| self.distance(s.center) - s.radius)
            .fold(f64::INFINITY, |acc, d| if d < acc || d.is_nan() { d } else { acc })
    }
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
