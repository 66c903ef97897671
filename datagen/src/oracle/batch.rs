//! Many segments against one set of spheres at once: the same clearance as
//! [`Segment::clearance`], bit for bit, computed eight (AVX-512) or four (AVX2) segments per
//! instruction.
//!
//! Why it exists: labelling a dataset, an exact reference frame or a visibility matrix asks
//! the oracle about every (receiver, emitter) term of a scene, and one segment at a time the
//! work is a short chain of dependent operations per sphere. Laid out as structure-of-arrays,
//! the segments of a block are independent lanes.
//!
//! Why the values are identical: every lane performs the scalar path's IEEE operations in the
//! same order (`(c - p)·dir` left to right, the same clamp, `p + u dir - c`, `√(e·e)`, `- r`),
//! Rust never contracts `a * b + c` into a fused multiply-add, and a vector square root is
//! correctly rounded like the scalar one. The NaN rules are the scalar ones (a NaN clearance
//! propagates; the clamp keeps a NaN parameter). Lanes whose clearance falls under the
//! near-tangency trigger go through the scalar exact-sign path, so signs are exact here too.
//! `datagen/tests/oracle.rs` checks equality of the bits on every kernel this CPU has, on floor36
//! and on adversarial scales.

use super::{NEAR_REL, SEGMENT_TRIM, Segment, Sphere};
pub use crate::simd::Kernel;
use glam::DVec3;

/// Segments per block: the block's arrays (8 of them) stay in the first-level cache while every
/// sphere passes over them.
const BLOCK: usize = 256;

/// Trimmed segments in structure-of-arrays form, each prepared exactly as [`Segment::new`]
/// prepares one.
#[derive(Clone, Debug, Default)]
pub struct SegmentBatch {
    p: [Vec<f64>; 3],
    dir: [Vec<f64>; 3],
    l: [Vec<f64>; 3],
    inv_len2: Vec<f64>,
    near_zero: Vec<f64>,
    /// Per block of [`BLOCK`] segments, the largest `near_zero`: a NaN one is ignored, which
    /// is safe because a NaN `near_zero` comes only with a NaN clearance, never refined.
    near_max: Vec<f64>,
}

impl SegmentBatch {
    pub fn with_capacity(n: usize) -> Self {
        let v = || [Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n)];
        SegmentBatch {
            p: v(),
            dir: v(),
            l: v(),
            inv_len2: Vec::with_capacity(n),
            near_zero: Vec::with_capacity(n),
            near_max: Vec::new(),
        }
    }

    /// Add the trimmed segment `p → l`.
    pub fn push(&mut self, p: DVec3, l: DVec3) {
        let s = Segment::new(p, l);
        for k in 0..3 {
            self.p[k].push(s.p[k]);
            self.dir[k].push(s.dir[k]);
            self.l[k].push(s.l[k]);
        }
        self.inv_len2.push(s.inv_len2);
        self.near_zero.push(s.near_zero);
        if self.len() % BLOCK == 1 {
            self.near_max.push(s.near_zero);
        } else if let Some(m) = self.near_max.last_mut() {
            *m = m.max(s.near_zero);
        }
    }

    pub fn len(&self) -> usize {
        self.inv_len2.len()
    }

    pub fn is_empty(&self) -> bool {
        self.inv_len2.is_empty()
    }

    /// The clearance of every segment against `spheres`, in push order: `out[k]` is
    /// `Segment::new(p_k, l_k).clearance(spheres)`, bit for bit.
    pub fn clearances(&self, spheres: &[Sphere]) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        self.clearances_into(spheres, &mut out, Kernel::detect());
        out
    }

    /// [`SegmentBatch::clearances`] into a caller's buffer (`out.len() == self.len()`) with a
    /// chosen kernel; one this CPU lacks falls back to the portable path.
    pub fn clearances_into(&self, spheres: &[Sphere], out: &mut [f64], kernel: Kernel) {
        self.dispatch::<true>(spheres, out, kernel)
    }

    /// The f64 clearances without the exact-sign refinement near tangency: **not** the
    /// oracle (a sign within rounding of zero may be wrong). It exists so the benchmark can
    /// state what exact signs cost, in the same sitting.
    #[doc(hidden)]
    pub fn clearances_unrefined_into(&self, spheres: &[Sphere], out: &mut [f64], kernel: Kernel) {
        self.dispatch::<false>(spheres, out, kernel)
    }

    fn dispatch<const EXACT: bool>(&self, spheres: &[Sphere], out: &mut [f64], kernel: Kernel) {
        assert_eq!(out.len(), self.len(), "one output per segment");
        match kernel.or_portable() {
            // SAFETY: `Kernel::or_portable` confirmed the CPU has the instruction set.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { self.run_avx512::<EXACT>(spheres, out) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { self.run_avx2::<EXACT>(spheres, out) },
            _ => self.run::<EXACT>(spheres, out),
        }
    }

    /// Visibility of every segment (clearance strictly positive), in push order.
    pub fn visible(&self, spheres: &[Sphere]) -> Vec<bool> {
        self.clearances(spheres).into_iter().map(super::visible_from_clearance).collect()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn run_avx512<const EXACT: bool>(&self, spheres: &[Sphere], out: &mut [f64]) {
        self.run::<EXACT>(spheres, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<const EXACT: bool>(&self, spheres: &[Sphere], out: &mut [f64]) {
        self.run::<EXACT>(spheres, out)
    }

    /// The kernel, written once; inlined into each `target_feature` wrapper, which is what lets
    /// the compiler vectorise it for that instruction set.
    #[inline(always)]
    fn run<const EXACT: bool>(&self, spheres: &[Sphere], out: &mut [f64]) {
        // The radius part of the trigger, summed in the scalar path's order.
        let slack = NEAR_REL * super::radius_sum(spheres);
        let mut start = 0;
        while start < self.len() {
            let end = (start + BLOCK).min(self.len());
            let acc = &mut out[start..end];
            let near_tangent = block::<EXACT>(
                [&self.p[0][start..end], &self.p[1][start..end], &self.p[2][start..end]],
                [&self.dir[0][start..end], &self.dir[1][start..end], &self.dir[2][start..end]],
                &self.inv_len2[start..end],
                self.near_max[start / BLOCK],
                slack,
                spheres,
                acc,
            );
            if EXACT && near_tangent {
                for (k, (a, &nz)) in acc.iter_mut().zip(&self.near_zero[start..end]).enumerate() {
                    if a.abs() <= nz + slack {
                        let i = start + k;
                        let (p, l) = (&self.p, &self.l);
                        *a = Segment::refined(p[0][i], p[1][i], p[2][i], l[0][i], l[1][i], l[2][i], spheres);
                    }
                }
            }
            start = end;
        }
    }
}

/// Lanes of a register tile: a block's segments are taken this many at a time, and a tile's
/// running minima stay in registers while a group of spheres passes over them.
const LANES: usize = 8;

/// Spheres per pass over a block's tiles: their centres and radii stay in the first-level
/// cache while every tile of the block reads them.
const SPHERE_GROUP: usize = 16;

/// The f64 clearance of one block of segments: lane by lane, the scalar path's operations in
/// its order, spheres in order. Returns whether any lane's clearance is under the
/// near-tangency trigger `near_zero + slack`, found as the smallest `|clearance|` of each of
/// eight lane positions (abs and min per lane, one comparison per block).
///
/// Why tiles of [`LANES`] segments and groups of [`SPHERE_GROUP`] spheres, not one pass over
/// the whole block per sphere: such a pass stores every lane's running minimum once per
/// sphere, and the lanes it reads next sit at addresses whose low 12 bits match those of
/// stores still in flight whenever its input arrays lie a little below `out` modulo 4 KiB,
/// which the allocator decides (the batch's arrays grow by `push`). A CPU may then hold the
/// loads as if they depended on the stores (4K aliasing), the likely reason why on an AMD
/// EPYC (Zen 3) the same binary's AVX2 pass measured 540-1,520 us for floor36's 73,728
/// segments from one run to the next, with the arrays 32-192 bytes below `out` modulo 4 KiB
/// in a probe (docs/trials/2026-12-21-oracle-tiles/). A tile loads its inputs with no store
/// in between and stores once per sphere group: 440-540 us there, and ~3x faster with 30 to
/// 3,000 spheres.
#[inline(always)]
// Indexing eight parallel arrays by lane is the shape the compiler vectorises.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn block<const EXACT: bool>(
    p: [&[f64]; 3],
    dir: [&[f64]; 3],
    inv_len2: &[f64],
    near_max: f64,
    slack: f64,
    spheres: &[Sphere],
    acc: &mut [f64],
) -> bool {
    let n = acc.len();
    let (px, py, pz) = (&p[0][..n], &p[1][..n], &p[2][..n]);
    let (dx, dy, dz) = (&dir[0][..n], &dir[1][..n], &dir[2][..n]);
    let inv = &inv_len2[..n];
    // One threshold for the block, at least every lane's: a superset of the lanes the scalar
    // path refines, which the caller narrows to exactly those. A NaN clearance never counts,
    // as the scalar path never refines one.
    let trigger = near_max + slack;
    // One lane's clearance against one sphere, from the lane's prepared segment.
    #[inline(always)]
    fn clear(p: [f64; 3], d: [f64; 3], inv: f64, s: &Sphere) -> f64 {
        let (cx, cy, cz, r) = (s.center.x, s.center.y, s.center.z, s.radius);
        let t = ((cx - p[0]) * d[0] + (cy - p[1]) * d[1] + (cz - p[2]) * d[2]) * inv;
        let u = t.clamp(SEGMENT_TRIM, 1.0 - SEGMENT_TRIM);
        let (ex, ey, ez) = (p[0] + u * d[0] - cx, p[1] + u * d[1] - cy, p[2] + u * d[2] - cz);
        (ex * ex + ey * ey + ez * ez).sqrt() - r
    }
    // The scalar path's running minimum: a NaN clearance propagates.
    #[inline(always)]
    fn keep(d: f64, a: f64) -> f64 {
        if d < a || d.is_nan() { d } else { a }
    }
    acc.fill(f64::INFINITY);
    if spheres.is_empty() {
        return false;
    }
    let tiles = n / LANES;
    let tile = |v: &[f64], o: usize| -> [f64; LANES] { v[o..o + LANES].try_into().expect("one tile") };
    for group in spheres.chunks(SPHERE_GROUP) {
        for t in 0..tiles {
            let o = t * LANES;
            let (tpx, tpy, tpz) = (tile(px, o), tile(py, o), tile(pz, o));
            let (tdx, tdy, tdz, tinv) = (tile(dx, o), tile(dy, o), tile(dz, o), tile(inv, o));
            let mut a = tile(acc, o);
            for s in group {
                for l in 0..LANES {
                    a[l] = keep(clear([tpx[l], tpy[l], tpz[l]], [tdx[l], tdy[l], tdz[l]], tinv[l], s), a[l]);
                }
            }
            acc[o..o + LANES].copy_from_slice(&a);
        }
        for i in tiles * LANES..n {
            let (q, d) = ([px[i], py[i], pz[i]], [dx[i], dy[i], dz[i]]);
            acc[i] = group.iter().fold(acc[i], |a, s| keep(clear(q, d, inv[i], s), a));
        }
    }
    if !EXACT {
        return false;
    }
    let mut low = [f64::INFINITY; 8];
    let groups = acc.chunks_exact(8);
    for &m in groups.remainder() {
        low[0] = if m.abs() < low[0] { m.abs() } else { low[0] };
    }
    for g in groups {
        for j in 0..8 {
            let m = g[j].abs();
            low[j] = if m < low[j] { m } else { low[j] };
        }
    }
    low.iter().any(|&m| m <= trigger)
}
