//! Helpers shared by integration tests.

use datagen::oracle::{SEGMENT_TRIM, Sphere};
use glam::DVec3;

/// Independent: does the trimmed segment meet the closed ball?
pub fn blocked_by_quadratic(p: DVec3, l: DVec3, s: &Sphere) -> bool {
    let d = l - p;
    let f = p - s.center;
    let a = d.dot(d);
    let b = f.dot(d);
    let cc = f.dot(f) - s.radius * s.radius;
    let perp = f - (b / a) * d;
    let disc = a * (s.radius * s.radius - perp.dot(perp));
    if disc < 0.0 {
        return false;
    }
    let q = -(b + b.signum() * disc.sqrt());
    let (mut u0, mut u1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, cc / q) };
    if u0 > u1 {
        std::mem::swap(&mut u0, &mut u1);
    }
    u0 <= 1.0 - SEGMENT_TRIM && u1 >= SEGMENT_TRIM
}
