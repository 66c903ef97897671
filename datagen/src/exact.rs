//! Exact visibility of a trimmed segment against a closed ball, in integer arithmetic.
//!
//! Every finite f64 is a dyadic rational `m · 2^e`, so the question "does the segment `p → l`
//! trimmed to `u ∈ [SEGMENT_TRIM, 1 - SEGMENT_TRIM]` (those two f64 values exactly) meet the
//! closed ball `(c, r)`?" has an exact answer computable without rounding. With `w = c - p`,
//! `d = l - p`, `N = w·d` and `D = d·d`, the closest parameter of the infinite line is `N / D`;
//! if it lies inside the trim interval the squared distance is `|w|² - N²/D`, so the ball is met
//! iff `(|w|² - r²) D <= N²`; otherwise the closest point is at the nearer trim end `T` and the
//! ball is met iff `|w - T d|² <= r²`. All of these are polynomials in the inputs, evaluated here
//! on big integers. The oracle calls this only where its f64 clearance is within its rigorous
//! error bound of zero (near tangency), so the cost is paid almost never.

use glam::DVec3;
use num_bigint::BigInt;
use std::cmp::Ordering;

use crate::oracle::{SEGMENT_TRIM, Sphere};

/// An exact dyadic rational `m · 2^e`.
#[derive(Clone, Debug)]
struct Dyadic {
    m: BigInt,
    e: i64,
}

impl Dyadic {
    /// The exact value of a finite f64.
    fn of(x: f64) -> Dyadic {
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        let (mant, e) = if exp == 0 { (frac, -1074) } else { (frac | (1u64 << 52), exp - 1075) };
        let m = BigInt::from(mant);
        Dyadic { m: if x.is_sign_negative() { -m } else { m }, e }
    }
    fn mul(&self, o: &Dyadic) -> Dyadic {
        Dyadic { m: &self.m * &o.m, e: self.e + o.e }
    }
    fn add(&self, o: &Dyadic) -> Dyadic {
        let e = self.e.min(o.e);
        Dyadic { m: (&self.m << (self.e - e) as u64) + (&o.m << (o.e - e) as u64), e }
    }
    fn sub(&self, o: &Dyadic) -> Dyadic {
        self.add(&Dyadic { m: -&o.m, e: o.e })
    }
    fn cmp(&self, o: &Dyadic) -> Ordering {
        self.sub(o).m.sign().cmp(&num_bigint::Sign::NoSign)
    }
}

type V3 = [Dyadic; 3];

fn v3(x: DVec3) -> V3 {
    [Dyadic::of(x.x), Dyadic::of(x.y), Dyadic::of(x.z)]
}
fn sub(a: &V3, b: &V3) -> V3 {
    [a[0].sub(&b[0]), a[1].sub(&b[1]), a[2].sub(&b[2])]
}
fn dot(a: &V3, b: &V3) -> Dyadic {
    a[0].mul(&b[0]).add(&a[1].mul(&b[1])).add(&a[2].mul(&b[2]))
}

/// Does the exact trimmed segment `p → l` meet the closed ball `s`? All inputs must be finite
/// (the caller checks); tangency counts as met, as in the oracle.
pub fn blocked(p: DVec3, l: DVec3, s: &Sphere) -> bool {
    let (p, l, c, r) = (v3(p), v3(l), v3(s.center), Dyadic::of(s.radius));
    let (d, w) = (sub(&l, &p), sub(&c, &p));
    let r2 = r.mul(&r);
    let (n, dd) = (dot(&w, &d), dot(&d, &d));
    let met_at = |t: f64| {
        let t = Dyadic::of(t);
        let e = [w[0].sub(&t.mul(&d[0])), w[1].sub(&t.mul(&d[1])), w[2].sub(&t.mul(&d[2]))];
        dot(&e, &e).cmp(&r2) != Ordering::Greater
    };
    if dd.m.sign() == num_bigint::Sign::NoSign {
        return dot(&w, &w).cmp(&r2) != Ordering::Greater; // a point segment
    }
    let (lo, hi) = (SEGMENT_TRIM, 1.0 - SEGMENT_TRIM);
    if n.cmp(&Dyadic::of(lo).mul(&dd)) == Ordering::Less {
        met_at(lo)
    } else if n.cmp(&Dyadic::of(hi).mul(&dd)) == Ordering::Greater {
        met_at(hi)
    } else {
        dot(&w, &w).sub(&r2).mul(&dd).cmp(&n.mul(&n)) != Ordering::Greater
    }
}
