//! An independent intersection oracle for offline audits: the classic ray-sphere quadratic.
//!
//! It shares nothing with [`crate::oracle`] but the trim convention (a closed ball meets the
//! segment trimmed to `u ∈ [SEGMENT_TRIM, 1 - SEGMENT_TRIM]`), so a certificate audited against
//! it is checked by a second formulation, not by the code that made the certificate. Roots use
//! the cancellation-free form `q = -(b + sign(b) sqrt(disc))`, `u0 = q / a`, `u1 = c / q`, and the
//! discriminant is computed from the perpendicular offset rather than `b² - ac`. Near tangency
//! the two oracles may differ in the last ulps of the scene scale; audits report such
//! disagreements separately instead of calling them false certificates.

use glam::DVec3;

use crate::oracle::{SEGMENT_TRIM, Sphere};

/// Does the trimmed segment `p → l` meet the closed ball `s`?
// `!(x >= y)` is true for NaN, which these tests must catch (`x < y` is not).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn blocked_by(p: DVec3, l: DVec3, s: &Sphere) -> bool {
    let d = l - p;
    let f = p - s.center;
    let a = d.dot(d);
    if !(a >= f64::MIN_POSITIVE) {
        // A degenerate (or NaN) segment is its endpoint p; NaN anywhere is blocked.
        return !(f.dot(f) > s.radius * s.radius);
    }
    let b = f.dot(d);
    let cc = f.dot(f) - s.radius * s.radius;
    let perp = f - (b / a) * d;
    let disc = a * (s.radius * s.radius - perp.dot(perp));
    if disc < 0.0 {
        return false; // a NaN discriminant falls through to NaN roots: blocked
    }
    let q = -(b + b.signum() * disc.sqrt());
    let (mut u0, mut u1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, cc / q) };
    if u0 > u1 {
        std::mem::swap(&mut u0, &mut u1);
    }
    // Written as "not clearly outside" so a NaN root (overflow) counts as blocked.
    !(u0 > 1.0 - SEGMENT_TRIM || u1 < SEGMENT_TRIM)
}

/// Visibility of the segment against all spheres, by the quadratic.
pub fn visible(p: DVec3, l: DVec3, spheres: &[Sphere]) -> bool {
    !spheres.iter().any(|s| blocked_by(p, l, s))
}
