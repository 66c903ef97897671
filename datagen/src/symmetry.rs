//! The exact symmetries of a floor36 term, in one place for datagen, the prior's training and
//! the heads: the floor plane's x and/or y axis negated ([`REFLECTIONS`]), the sphere slots
//! permuted ([`sphere_orders`], generated from the sphere count), and the canonical order the
//! prior's features list spheres in ([`canonical_order`], [`canonical_slots`]).
//!
//! Negation and permutation are exact in floating point and the oracle is symmetric under both,
//! so a transformed row keeps its label bit for bit.

use std::cmp::Ordering;

use crate::oracle::Sphere;

/// Sign of (x, y) under each reflection of the floor plane; the identity first.
pub const REFLECTIONS: [(f64, f64); 4] = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

/// Every order of `n` sphere slots, lexicographic (the identity first): `n!` permutations.
pub fn sphere_orders(n: usize) -> Vec<Vec<usize>> {
    fn extend(prefix: &mut Vec<usize>, left: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if left.is_empty() {
            out.push(prefix.clone());
            return;
        }
        for k in 0..left.len() {
            let s = left.remove(k);
            prefix.push(s);
            extend(prefix, left, out);
            prefix.pop();
            left.insert(k, s);
        }
    }
    let mut out = Vec::new();
    extend(&mut Vec::with_capacity(n), &mut (0..n).collect(), &mut out);
    out
}

/// The canonical comparison of two spheres given as `[cx, cy, cz, r]`: ascending centre x,
/// ties broken by y, z, radius.
///
/// # Panics
/// On a NaN (validated scenes and datasets are finite).
pub fn canonical_cmp(a: &[f64], b: &[f64]) -> Ordering {
    a[..4].partial_cmp(&b[..4]).expect("finite sphere features")
}

/// Spheres in canonical order ([`canonical_cmp`]; stable). Sorting makes the prior's feature
/// vector a function of the sphere *set*, so the prior never has to learn that slot order is
/// arbitrary.
pub fn canonical_order(spheres: &[Sphere]) -> Vec<Sphere> {
    let key = |s: &Sphere| [s.center.x, s.center.y, s.center.z, s.radius];
    let mut s = spheres.to_vec();
    s.sort_by(|a, b| canonical_cmp(&key(a), &key(b)));
    s
}

/// The slots of 4-wide sphere blocks `[cx, cy, cz, r, cx, ...]` in canonical order: the
/// `k`-th canonical sphere is block `canonical_slots(..)[k]`.
pub fn canonical_slots(blocks: &[f64]) -> Vec<usize> {
    let mut slots: Vec<usize> = (0..blocks.len() / 4).collect();
    slots.sort_by(|&a, &b| canonical_cmp(&blocks[4 * a..4 * a + 4], &blocks[4 * b..4 * b + 4]));
    slots
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_are_every_permutation_once_identity_first() {
        for n in 0..=5 {
            let o = sphere_orders(n);
            assert_eq!(o.len(), (1..=n).product::<usize>());
            assert_eq!(o[0], (0..n).collect::<Vec<_>>());
            let mut sorted = o.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted, o, "lexicographic and distinct");
            assert!(o.iter().all(|p| {
                let mut q = p.clone();
                q.sort();
                q == (0..n).collect::<Vec<_>>()
            }));
        }
        assert_eq!(sphere_orders(3), [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]]);
    }

    #[test]
    fn canonical_slots_agree_with_canonical_order() {
        let s = |x: f64, y: f64, r: f64| Sphere { center: glam::DVec3::new(x, y, 1.0), radius: r };
        let spheres = [s(0.5, 0.0, 0.3), s(-1.0, 2.0, 0.2), s(0.5, -1.0, 0.4), s(-1.0, 2.0, 0.1)];
        let blocks: Vec<f64> = spheres.iter().flat_map(|s| [s.center.x, s.center.y, s.center.z, s.radius]).collect();
        let via_slots: Vec<Sphere> = canonical_slots(&blocks).iter().map(|&k| spheres[k]).collect();
        assert_eq!(via_slots, canonical_order(&spheres));
        assert_eq!(canonical_slots(&blocks), [3, 1, 2, 0]);
    }
}
