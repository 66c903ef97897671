//! A bounding-sphere hierarchy over the occluders, for scenes with many spheres: the same
//! clearance as [`super::clearance`] over every sphere, bit for bit, visiting only the spheres
//! that can hold the minimum.
//!
//! **Why bounding spheres, not boxes.** Pruning must never skip a sphere whose computed
//! clearance could be the minimum, or the result would differ from the brute-force oracle. A
//! node's bound is a ball `(m, R)` containing every member ball, so for each member `s` and any
//! point set `S` (the triangle inequality, exactly):
//! `dist(S, c_s) - r_s >= dist(S, m) - |c_s - m| - r_s >= dist(S, m) - R`.
//! The node's lower bound is therefore the oracle's own computation, `Segment::distance(m) - R`,
//! whose rounding is bounded by [`super::clearance_error_bound`]. A node is skipped only if
//! `D̂_m > best + R + 3E`, with `E` the error bound at the largest magnitude of the segment and
//! the scene and the largest radius: then every member's computed clearance exceeds the best
//! computed so far, so the minimum is the brute force's minimum (ties are equal bits): two `E`
//! for the node's and the member's rounding, the third for the rounding of the comparison's
//! right side (below `2^-49 x`).
//!
//! **Where the exact value comes from.** After traversal the near-tangency trigger is the
//! scalar oracle's (the same `near_zero`, the radius sum in the scene's order), and a triggered
//! segment is refined over every sphere in the scene's order, exactly as
//! [`super::Segment::clearance`] does. Segments outside [`super::MAX_MAGNITUDE`] or not finite
//! take the brute-force path itself. Spheres must be finite, with radius `>= 0`, within
//! [`super::MAX_MAGNITUDE`] ([`SphereBvh::build`] refuses others).

use super::{MAX_MAGNITUDE, NEAR_REL, Segment, Sphere, clearance_error_bound, max_abs};
use glam::DVec3;

/// Spheres per leaf: a leaf's tests are cheap next to a node's bound.
const LEAF: usize = 8;
/// Traversal stack entries: the tree's depth is at most `log2(n / LEAF) + 1` (median splits)
/// and each level holds at most one pending sibling, so 40 covers any `n < 2^38`.
const STACK: usize = 40;

/// Why a sphere set cannot be indexed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BvhError {
    #[error("sphere {index}: {why}")]
    Sphere { index: usize, why: &'static str },
    #[error("{0} spheres is more than the hierarchy indexes (at most 2^32 - 1)")]
    TooMany(usize),
}

#[derive(Clone, Copy, Debug)]
struct Node {
    /// Centre and radius of a ball containing every member ball.
    center: DVec3,
    radius: f64,
    /// A leaf's spheres are `order[start..start + count]`; an internal node (`count == 0`) has
    /// children `start` and `start + 1`.
    start: u32,
    count: u32,
}

/// A bounding-sphere hierarchy over a fixed set of spheres.
#[derive(Clone, Debug)]
pub struct SphereBvh {
    nodes: Vec<Node>,
    /// The spheres in leaf order, and their indices in the caller's order.
    order: Vec<Sphere>,
    order_index: Vec<u32>,
    /// The spheres in the caller's order (for the exact refinement, which must see them as the
    /// scalar oracle does).
    spheres: Vec<Sphere>,
    /// `Σ |r|` in the caller's order: the radius part of the scalar oracle's trigger.
    r_sum: f64,
    /// The largest centre coordinate magnitude and the largest radius.
    extent: f64,
    r_max: f64,
}

impl SphereBvh {
    /// Index `spheres` (any number, including none).
    pub fn build(spheres: &[Sphere]) -> Result<SphereBvh, BvhError> {
        if u32::try_from(spheres.len()).is_err() {
            return Err(BvhError::TooMany(spheres.len()));
        }
        for (index, s) in spheres.iter().enumerate() {
            let bad = |why| Err(BvhError::Sphere { index, why });
            if !(s.center.is_finite() && s.radius.is_finite()) {
                return bad("centre and radius must be finite");
            }
            if s.radius < 0.0 {
                return bad("radius must be >= 0");
            }
            if max_abs(s.center).max(s.radius) > MAX_MAGNITUDE {
                return bad("magnitude above oracle::MAX_MAGNITUDE (2^500)");
            }
        }
        let mut idx: Vec<usize> = (0..spheres.len()).collect();
        let mut nodes = vec![Node { center: DVec3::ZERO, radius: 0.0, start: 0, count: 0 }];
        if !spheres.is_empty() {
            split(spheres, &mut idx, 0, 0, &mut nodes);
        }
        Ok(SphereBvh {
            nodes,
            order: idx.iter().map(|&i| spheres[i]).collect(),
            order_index: idx.iter().map(|&i| i as u32).collect(),
            spheres: spheres.to_vec(),
            r_sum: super::radius_sum(spheres),
            extent: spheres.iter().fold(0.0f64, |a, s| a.max(max_abs(s.center))),
            r_max: spheres.iter().fold(0.0f64, |a, s| a.max(s.radius)),
        })
    }

    pub fn len(&self) -> usize {
        self.spheres.len()
    }

    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }

    /// The spheres, in the order given to [`SphereBvh::build`].
    pub fn spheres(&self) -> &[Sphere] {
        &self.spheres
    }

    /// Signed clearance of the trimmed segment `p → l`: `oracle::clearance(p, l, spheres)` bit
    /// for bit.
    pub fn clearance(&self, p: DVec3, l: DVec3) -> f64 {
        let (xp, xl) = (max_abs(p), max_abs(l));
        // NaN, infinite or out-of-domain segments: the brute-force oracle itself.
        if !(xp <= MAX_MAGNITUDE && xl <= MAX_MAGNITUDE) || self.spheres.is_empty() {
            return super::clearance(p, l, &self.spheres);
        }
        let seg = Segment::new(p, l);
        // The minimum is the threshold: a node is skipped only if every member's computed
        // value exceeds the best so far (the bound is [`SphereBvh::for_each_within`]'s).
        let mut best = f64::INFINITY;
        self.for_each_within(&seg, xp.max(xl), f64::INFINITY, |_, d| {
            if d < best {
                best = d;
            }
            best
        });
        if best.abs() <= seg.near_zero + NEAR_REL * self.r_sum {
            return Segment::refined(p.x, p.y, p.z, l.x, l.y, l.z, &self.spheres);
        }
        best
    }
}

impl SphereBvh {
    /// Visit every sphere whose computed `seg.distance(c) - r` could be at most the caller's
    /// threshold: `visit(index, d)` gets the sphere's index in the caller's order and that
    /// value (the oracle's own computation, bit for bit) and returns the threshold from then
    /// on (it may only fall). A skipped sphere's computed value exceeds the threshold in force
    /// when its node was skipped, by the same rigorous bound as [`SphereBvh::clearance`], so a
    /// caller that keeps "the k smallest" (or anything monotone in the value) sees every
    /// sphere it could keep. `x` is the largest endpoint magnitude of the segment; segments
    /// outside [`MAX_MAGNITUDE`] are the caller's to handle by brute force.
    pub fn for_each_within(&self, seg: &Segment, x: f64, threshold: f64, mut visit: impl FnMut(usize, f64) -> f64) {
        if self.spheres.is_empty() {
            return;
        }
        // 2E covers the node's and the member's rounding; the third E covers the rounding of
        // `limit + R + slack` itself (below 2^-49 x) with room to spare.
        let slack = 3.0 * clearance_error_bound(x.max(self.extent), self.r_max);
        let mut limit = threshold;
        let (mut nodes, mut dists) = ([0u32; STACK], [f64::NEG_INFINITY; STACK]);
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let (at, d_m) = (nodes[top], dists[top]);
            let node = self.nodes[at as usize];
            if d_m > limit + node.radius + slack {
                continue;
            }
            if node.count > 0 {
                let range = node.start as usize..(node.start + node.count) as usize;
                for (s, &index) in self.order[range.clone()].iter().zip(&self.order_index[range]) {
                    let d = seg.distance(s.center) - s.radius;
                    if d <= limit + slack || d.is_nan() {
                        limit = visit(index as usize, d).min(limit);
                    }
                }
                continue;
            }
            let (a, b) = (node.start as usize, node.start as usize + 1);
            let (da, db) = (seg.distance(self.nodes[a].center), seg.distance(self.nodes[b].center));
            let (near, far) = if da - self.nodes[a].radius <= db - self.nodes[b].radius {
                ((a, da), (b, db))
            } else {
                ((b, db), (a, da))
            };
            (nodes[top], dists[top]) = (far.0 as u32, far.1);
            (nodes[top + 1], dists[top + 1]) = (near.0 as u32, near.1);
            top += 2;
        }
    }

    /// The largest centre coordinate magnitude and the largest radius of the indexed spheres.
    pub fn extent(&self) -> (f64, f64) {
        (self.extent, self.r_max)
    }
}

/// Build the subtree of `idx` (the sphere indices of node `at`): a leaf of at most [`LEAF`]
/// spheres, or a median split along the longest axis of the centres, children adjacent.
/// Depth is at most `log2(n / LEAF) + 1`, so the traversal stack ([`STACK`]) never overflows.
fn split(spheres: &[Sphere], idx: &mut [usize], offset: usize, at: usize, nodes: &mut Vec<Node>) {
    let (lo, hi) = idx.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &i| {
        let s = &spheres[i];
        (lo.min(s.center - s.radius), hi.max(s.center + s.radius))
    });
    let center = (lo * 0.5) + (hi * 0.5);
    // Rounded up: |c - m| + r computed in f64 is within a few ulps; a relative 2^-40 and an
    // absolute 2^-500 cover that (and a zero-radius leaf).
    let radius = idx.iter().fold(0.0f64, |a, &i| a.max((spheres[i].center - center).length() + spheres[i].radius));
    let radius = radius * (1.0 + 1.0 / (1u64 << 40) as f64) + f64::from_bits((1023u64 - 500) << 52);
    if idx.len() <= LEAF {
        nodes[at] = Node { center, radius, start: offset as u32, count: idx.len() as u32 };
        return;
    }
    let ext = {
        let (clo, chi) = idx.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &i| {
            (lo.min(spheres[i].center), hi.max(spheres[i].center))
        });
        chi - clo
    };
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = idx.len() / 2;
    // Ties broken by index, so the tree (and its traversal) is a function of the input alone.
    idx.select_nth_unstable_by(mid, |&a, &b| {
        spheres[a].center[axis].total_cmp(&spheres[b].center[axis]).then(a.cmp(&b))
    });
    let first = nodes.len();
    nodes.push(Node { center: DVec3::ZERO, radius: 0.0, start: 0, count: 0 });
    nodes.push(Node { center: DVec3::ZERO, radius: 0.0, start: 0, count: 0 });
    nodes[at] = Node { center, radius, start: first as u32, count: 0 };
    let (left, right) = idx.split_at_mut(mid);
    split(spheres, left, offset, first, nodes);
    split(spheres, right, offset + mid, first + 1, nodes);
}
