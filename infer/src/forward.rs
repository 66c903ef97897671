//! The forward kernel: standardise, then dense layers with ReLU, one logit, sigmoid.
//!
//! **The canonical computation** (every path below computes exactly this, bit for bit):
//! - a hidden unit is `relu(fma(x[n-1], w[n-1], ... fma(x[1], w[1], fma(x[0], w[0], bias))))`:
//!   the bias, then each input in order, every step one fused multiply-add (one rounding);
//! - the output unit sums its inputs in [`LANES`] interleaved partial sums, lane `k` taking
//!   inputs `k, k + 16, k + 32, ...` by fused multiply-add from zero (inputs padded with zeros to
//!   a multiple of 16), then halves the lanes in a fixed tree (`k + 8`, `k + 4`, `k + 2`,
//!   `k + 1`) and adds the bias last. One chain of 48 dependent adds per row was the kernel's
//!   latency floor; sixteen short chains are not.
//!
//! A register-blocked micro-kernel computes [`ROWS`] rows x 16 outputs (AVX2) or x 48 outputs
//! (AVX-512) of a hidden layer at a time from the transposed weight `[in, out]`, so each weight
//! vector loaded serves four rows and the accumulators stay in registers.
//!
//! Because every operation is a correctly rounded IEEE one in a fixed order, results are the
//! same on every CPU: with AVX-512, AVX2 or neither (detected at run time), and on a CPU without
//! FMA instructions, where [`fma_soft`] computes each fused step exactly in f64 arithmetic (the
//! same bits, ~70x slower than the portable kernel with the instruction; tested here against
//! it). Study records therefore do not depend on the machine.

use crate::checkpoint::Checkpoint;

/// Rows per micro-kernel call.
const ROWS: usize = 4;
/// Partial sums of the output unit (the canonical order above).
const LANES: usize = 16;

/// `z = (x - mean) / std` in f32: the exact standardisation training uses, so both see
/// bit-identical inputs.
#[inline]
pub fn standardize_into(x: &[f64], mean: &[f32], std: &[f32], out: &mut [f32]) {
    for k in 0..out.len() {
        out[k] = (x[k] as f32 - mean[k]) / std[k];
    }
}

#[inline]
fn sigmoid(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

/// `a * b + c` with one rounding, without an FMA instruction: the product of two f32 is exact
/// in f64 (24 + 24 significant bits), the sum is rounded to odd in f64 (round to nearest, then,
/// if inexact and the last bit is even, one step towards the exact value), and rounding that
/// to f32 is then correct: 53 >= 24 + 2 bits, so no double rounding can occur.
#[inline(always)]
fn fma_soft(a: f32, b: f32, c: f32) -> f32 {
    let (p, c) = (a as f64 * b as f64, c as f64);
    let s = p + c;
    if !s.is_finite() {
        return s as f32;
    }
    // The sum's rounding error, exactly (Knuth's two-sum).
    let v = s - p;
    let e = (p - (s - v)) + (c - v);
    let bits = s.to_bits();
    let odd = if e != 0.0 && bits & 1 == 0 {
        // Away from zero when the exact sum is further from zero than s, else towards it.
        if (e > 0.0) == (s > 0.0) { f64::from_bits(bits + 1) } else { f64::from_bits(bits - 1) }
    } else {
        s
    };
    odd as f32
}

/// How the portable code performs one fused step.
trait Fused {
    fn fma(a: f32, b: f32, c: f32) -> f32;
}

/// The instruction (`f32::mul_add` where the target or the enclosing function has FMA).
struct Instruction;
impl Fused for Instruction {
    #[inline(always)]
    fn fma(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

/// [`fma_soft`], for CPUs without the instruction.
struct Soft;
impl Fused for Soft {
    #[inline(always)]
    fn fma(a: f32, b: f32, c: f32) -> f32 {
        fma_soft(a, b, c)
    }
}

/// Outputs `[from, from + L * k)` of one dense layer for `ROWS` rows, `L` outputs at a time;
/// returns where it stopped. `srcs[r]` are the rows' inputs, `w` is `[in, out]`.
#[inline(always)]
fn dense_lanes<const L: usize, F: Fused>(
    srcs: [&[f32]; ROWS],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    no: usize,
    from: usize,
) -> usize {
    let ni = srcs[0].len();
    let mut ob = from;
    while ob + L <= no {
        let mut acc = [[0.0f32; L]; ROWS];
        for a in acc.iter_mut() {
            a.copy_from_slice(&bias[ob..ob + L]);
        }
        for i in 0..ni {
            let wv: &[f32; L] = w[i * no + ob..i * no + ob + L].try_into().expect("L lanes");
            let xs = [srcs[0][i], srcs[1][i], srcs[2][i], srcs[3][i]];
            for (a, &x) in acc.iter_mut().zip(&xs) {
                for k in 0..L {
                    a[k] = F::fma(x, wv[k], a[k]);
                }
            }
        }
        for (r, a) in acc.iter().enumerate() {
            let d = &mut dst[r * width + ob..r * width + ob + L];
            for k in 0..L {
                d[k] = a[k].max(0.0);
            }
        }
        ob += L;
    }
    ob
}

/// The `ROWS` rows of a block of activations (`width` apart), `ni` inputs each. A loop, not
/// `std::array::from_fn`: inside the vector kernels (functions with target features) the
/// closure was not inlined, and its calls were ~3% of the AVX2 path's profile; the loop made
/// the AVX2 and AVX-512 kernels ~3% and ~7% faster (docs/trials/2026-12-25-avx2-prior/).
#[inline(always)]
fn block_rows(src: &[f32], width: usize, ni: usize) -> [&[f32]; ROWS] {
    let mut rows = [&src[..0]; ROWS];
    for (r, row) in rows.iter_mut().enumerate() {
        *row = &src[r * width..r * width + ni];
    }
    rows
}

/// One hidden layer for `ROWS` rows: `dst[r] = relu(bias + src[r] · W)`, rows `width` apart.
/// Portable path: blocks of 8 outputs, then single outputs.
#[inline(always)]
fn dense_block<F: Fused>(src: &[f32], dst: &mut [f32], width: usize, w: &[f32], bias: &[f32], ni: usize, no: usize) {
    let srcs = block_rows(src, width, ni);
    dense_from::<F>(srcs, dst, width, w, bias, no, 0);
}

/// Outputs `from..no` of a hidden layer: blocks of 8, then single outputs (the vector kernels'
/// remainder, and the whole layer on the portable path).
#[inline(always)]
fn dense_from<F: Fused>(
    srcs: [&[f32]; ROWS],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    no: usize,
    from: usize,
) {
    let o = dense_lanes::<8, F>(srcs, dst, width, w, bias, no, from);
    dense_tail::<F>(srcs, dst, width, w, bias, no, o);
}

/// Outputs `from..no` one at a time (the same fused steps, in the same order, as the blocks).
#[inline(always)]
fn dense_tail<F: Fused>(
    srcs: [&[f32]; ROWS],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    no: usize,
    from: usize,
) {
    let ni = srcs[0].len();
    for o in from..no {
        // The rows' sums are independent chains, interleaved so they overlap in the pipeline.
        let mut s = [bias[o]; ROWS];
        for i in 0..ni {
            let wv = w[i * no + o];
            for r in 0..ROWS {
                s[r] = F::fma(srcs[r][i], wv, s[r]);
            }
        }
        for r in 0..ROWS {
            dst[r * width + o] = s[r].max(0.0);
        }
    }
}

/// The output unit of `ROWS` rows (inputs `x[r * width..][..ni]`, weights `w[..ni]`) in the
/// canonical lane order. Portable path.
#[inline(always)]
fn output_block<F: Fused>(x: &[f32], width: usize, w: &[f32], bias: f32, ni: usize, out: &mut [f32; ROWS]) {
    for (r, o) in out.iter_mut().enumerate() {
        let x = &x[r * width..r * width + ni];
        let mut p = [0.0f32; LANES];
        for (xc, wc) in x.chunks(LANES).zip(w[..ni].chunks(LANES)) {
            // A short last chunk is padded with zero terms: fma(0, 0, p) = p + 0, as a masked
            // vector load of zeros computes it.
            for k in 0..LANES {
                let (xv, wv) = if k < xc.len() { (xc[k], wc[k]) } else { (0.0, 0.0) };
                p[k] = F::fma(xv, wv, p[k]);
            }
        }
        *o = reduce_lanes(p) + bias;
    }
}

/// The canonical tree over the output unit's partial sums: lanes `k + 8`, `k + 4`, `k + 2`,
/// `k + 1`.
#[inline(always)]
fn reduce_lanes(mut p: [f32; LANES]) -> f32 {
    for half in [8, 4, 2, 1] {
        for k in 0..half {
            p[k] += p[k + half];
        }
    }
    p[0]
}

/// The portable layer and output bodies compiled with FMA instructions, for x86-64 CPUs that
/// have them but not AVX2 (without the target feature `mul_add` would be a library call).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn dense_block_fma(src: &[f32], dst: &mut [f32], width: usize, w: &[f32], bias: &[f32], ni: usize, no: usize) {
    dense_block::<Instruction>(src, dst, width, w, bias, ni, no)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn output_block_fma(x: &[f32], width: usize, w: &[f32], bias: f32, ni: usize, out: &mut [f32; ROWS]) {
    output_block::<Instruction>(x, width, w, bias, ni, out)
}

/// AVX2 path: 4 rows x 16 outputs in eight 256-bit accumulators, `acc = fma(x, w, acc)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dense_block_avx2(src: &[f32], dst: &mut [f32], width: usize, w: &[f32], bias: &[f32], ni: usize, no: usize) {
    use std::arch::x86_64::*;
    let srcs = block_rows(src, width, ni);
    assert!(w.len() >= ni * no && bias.len() >= no && dst.len() >= (ROWS - 1) * width + no);
    let mut ob = 0;
    // SAFETY: every load and store below stays inside `w`, `bias` and `dst` (asserted lengths;
    // `ob + 16 <= no`), and unaligned loads/stores are used throughout.
    unsafe {
        let zero = _mm256_setzero_ps();
        while ob + 16 <= no {
            let (b0, b1) = (_mm256_loadu_ps(bias.as_ptr().add(ob)), _mm256_loadu_ps(bias.as_ptr().add(ob + 8)));
            let mut acc = [[b0, b1]; ROWS];
            for i in 0..ni {
                let wp = w.as_ptr().add(i * no + ob);
                let (w0, w1) = (_mm256_loadu_ps(wp), _mm256_loadu_ps(wp.add(8)));
                for r in 0..ROWS {
                    let x = _mm256_set1_ps(*srcs[r].get_unchecked(i));
                    acc[r][0] = _mm256_fmadd_ps(x, w0, acc[r][0]);
                    acc[r][1] = _mm256_fmadd_ps(x, w1, acc[r][1]);
                }
            }
            for (r, a) in acc.iter().enumerate() {
                // max(a, 0) with a non-NaN: the same value as f32::max(a, 0.0).
                let dp = dst.as_mut_ptr().add(r * width + ob);
                _mm256_storeu_ps(dp, _mm256_max_ps(a[0], zero));
                _mm256_storeu_ps(dp.add(8), _mm256_max_ps(a[1], zero));
            }
            ob += 16;
        }
    }
    dense_from::<Instruction>(srcs, dst, width, w, bias, no, ob);
}

/// The output unit of `ROWS` rows with AVX2: lanes 0-7 and 8-15 of the canonical sum in two
/// 256-bit accumulators a row.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn output_block_avx2(x: &[f32], width: usize, w: &[f32], bias: f32, ni: usize, out: &mut [f32; ROWS]) {
    use std::arch::x86_64::*;
    assert!(w.len() >= ni && x.len() >= (ROWS - 1) * width + ni);
    // SAFETY: full chunks load `[j, j + 16)` with `j + 16 <= ni`; a short last chunk is copied
    // into zero-padded stack buffers first.
    unsafe {
        let mut lo = [_mm256_setzero_ps(); ROWS];
        let mut hi = [_mm256_setzero_ps(); ROWS];
        // Only the last chunk can be short, so its padding is zero past `n` once filled.
        let (mut wpad, mut xpad) = ([0.0f32; LANES], [[0.0f32; LANES]; ROWS]);
        let mut j = 0;
        while j < ni {
            let (wp, xp): (*const f32, [*const f32; ROWS]) = if j + LANES <= ni {
                (w.as_ptr().add(j), std::array::from_fn(|r| x.as_ptr().add(r * width + j)))
            } else {
                let n = ni - j;
                wpad[..n].copy_from_slice(&w[j..ni]);
                for r in 0..ROWS {
                    xpad[r][..n].copy_from_slice(&x[r * width + j..r * width + ni]);
                }
                (wpad.as_ptr(), std::array::from_fn(|r| xpad[r].as_ptr()))
            };
            let (w0, w1) = (_mm256_loadu_ps(wp), _mm256_loadu_ps(wp.add(8)));
            for r in 0..ROWS {
                lo[r] = _mm256_fmadd_ps(_mm256_loadu_ps(xp[r]), w0, lo[r]);
                hi[r] = _mm256_fmadd_ps(_mm256_loadu_ps(xp[r].add(8)), w1, hi[r]);
            }
            j += LANES;
        }
        for r in 0..ROWS {
            out[r] = reduce8(_mm256_add_ps(lo[r], hi[r])) + bias;
        }
    }
}

/// Lanes `k + 4`, `k + 2`, `k + 1` of eight partial sums (the tail of [`reduce_lanes`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn reduce8(s8: std::arch::x86_64::__m256) -> f32 {
    use std::arch::x86_64::*;
    let s4 = _mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps(s8, 1));
    let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
    _mm_cvtss_f32(_mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1)))
}

/// AVX-512 path: 4 rows x 48 outputs in twelve 512-bit accumulators, then 16 at a time;
/// `acc = fma(x, w, acc)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn dense_block_avx512(
    src: &[f32],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    ni: usize,
    no: usize,
) {
    use std::arch::x86_64::*;
    let srcs = block_rows(src, width, ni);
    assert!(w.len() >= ni * no && bias.len() >= no && dst.len() >= (ROWS - 1) * width + no);
    let mut ob = 0;
    // SAFETY: every load and store below stays inside `w`, `bias` and `dst` (asserted lengths;
    // `ob + V * 16 <= no`), and unaligned loads/stores are used throughout.
    unsafe {
        #[inline(always)]
        unsafe fn block<const V: usize>(
            srcs: &[&[f32]; ROWS],
            dst: &mut [f32],
            width: usize,
            w: &[f32],
            bias: &[f32],
            no: usize,
            ob: usize,
        ) {
            unsafe {
                let zero = _mm512_setzero_ps();
                let b: [__m512; V] = std::array::from_fn(|k| _mm512_loadu_ps(bias.as_ptr().add(ob + 16 * k)));
                let mut acc = [b; ROWS];
                for i in 0..srcs[0].len() {
                    let wp = w.as_ptr().add(i * no + ob);
                    let wv: [__m512; V] = std::array::from_fn(|k| _mm512_loadu_ps(wp.add(16 * k)));
                    for r in 0..ROWS {
                        let x = _mm512_set1_ps(*srcs[r].get_unchecked(i));
                        for k in 0..V {
                            acc[r][k] = _mm512_fmadd_ps(x, wv[k], acc[r][k]);
                        }
                    }
                }
                for (r, a) in acc.iter().enumerate() {
                    for (k, &v) in a.iter().enumerate() {
                        // max(a, 0) with a non-NaN: the same value as f32::max(a, 0.0).
                        _mm512_storeu_ps(dst.as_mut_ptr().add(r * width + ob + 16 * k), _mm512_max_ps(v, zero));
                    }
                }
            }
        }
        while ob + 48 <= no {
            block::<3>(&srcs, dst, width, w, bias, no, ob);
            ob += 48;
        }
        while ob + 16 <= no {
            block::<1>(&srcs, dst, width, w, bias, no, ob);
            ob += 16;
        }
    }
    dense_from::<Instruction>(srcs, dst, width, w, bias, no, ob);
}

/// The output unit of `ROWS` rows with AVX-512: the sixteen partial sums are one register a
/// row; a short last chunk is a masked load, whose zeroed lanes are the canonical padding.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn output_block_avx512(x: &[f32], width: usize, w: &[f32], bias: f32, ni: usize, out: &mut [f32; ROWS]) {
    use std::arch::x86_64::*;
    assert!(w.len() >= ni && x.len() >= (ROWS - 1) * width + ni);
    // SAFETY: each load covers `[j, j + 16)` of a row or of `w` with the lanes at or past `ni`
    // masked off (masked-off lanes are not read).
    unsafe {
        let mut p = [_mm512_setzero_ps(); ROWS];
        let mut j = 0;
        while j < ni {
            let m: __mmask16 = if ni - j >= LANES { 0xffff } else { ((1u32 << (ni - j)) - 1) as u16 };
            let wv = _mm512_maskz_loadu_ps(m, w.as_ptr().add(j));
            for (r, pr) in p.iter_mut().enumerate() {
                *pr = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, x.as_ptr().add(r * width + j)), wv, *pr);
            }
            j += LANES;
        }
        for r in 0..ROWS {
            let v = p[r];
            let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1));
            out[r] = reduce8(_mm256_add_ps(_mm512_castps512_ps256(v), hi)) + bias;
        }
    }
}

/// The instruction set a forward pass uses (all give bit-identical results).
pub use datagen::simd::Kernel;

/// The code a forward pass runs: a [`Kernel`] resolved against this CPU's FMA support.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    /// Portable code, every fused step [`fma_soft`] (a CPU without FMA instructions).
    Soft,
    /// Portable code with `f32::mul_add` (targets other than x86-64, which have the
    /// instruction or a correctly rounded library call).
    #[cfg(not(target_arch = "x86_64"))]
    Instruction,
    /// Portable code compiled with FMA instructions.
    #[cfg(target_arch = "x86_64")]
    Fma,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Path {
    fn of(kernel: Kernel) -> Path {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("fma") {
                return match kernel.or_portable() {
                    Kernel::Avx512 => Path::Avx512,
                    Kernel::Avx2 => Path::Avx2,
                    Kernel::Portable => Path::Fma,
                };
            }
        }
        let _ = kernel;
        #[cfg(target_arch = "x86_64")]
        return Path::Soft;
        #[cfg(not(target_arch = "x86_64"))]
        return Path::Instruction;
    }
}

impl Checkpoint {
    /// Visibility probabilities of row-major feature rows (`features.len()` a multiple of
    /// [`Checkpoint::inputs`]).
    pub fn predict(&self, features: &[f64]) -> Vec<f32> {
        let mut out = vec![0.0; features.len() / self.inputs()];
        self.predict_into(features, &mut out);
        out
    }

    /// Logits (pre-sigmoid) of feature rows.
    pub fn logits(&self, features: &[f64]) -> Vec<f32> {
        let mut out = vec![0.0; features.len() / self.inputs()];
        self.forward_into(features, &mut out, false);
        out
    }

    /// [`Checkpoint::predict`] into a caller's buffer, one value per row.
    pub fn predict_into(&self, features: &[f64], out: &mut [f32]) {
        self.forward_into(features, out, true);
    }

    fn forward_into(&self, features: &[f64], out: &mut [f32], probabilities: bool) {
        assert_eq!(
            features.len(),
            out.len() * self.inputs(),
            "features must hold {} values per output row",
            self.inputs()
        );
        self.forward_with(features, out, probabilities, Path::of(Kernel::detect()))
    }

    /// [`Checkpoint::predict_into`] with a chosen kernel; `kernel` must be one of
    /// [`Kernel::available`] (others fall back to the portable path). Bit-identical for every
    /// kernel.
    pub fn predict_with(&self, features: &[f64], out: &mut [f32], kernel: Kernel) {
        assert_eq!(features.len(), out.len() * self.inputs(), "features must hold {} values per row", self.inputs());
        self.forward_with(features, out, true, Path::of(kernel))
    }

    /// [`Checkpoint::predict_into`] on the path a CPU without FMA instructions takes (portable
    /// code, every fused multiply-add by the module's software `fma_soft`): slower, and bit-identical to the others.
    /// For checks of the determinism contract.
    pub fn predict_without_fma_instructions(&self, features: &[f64], out: &mut [f32]) {
        assert_eq!(features.len(), out.len() * self.inputs(), "features must hold {} values per row", self.inputs());
        self.forward_with(features, out, true, Path::Soft)
    }

    /// Standardised inputs of one block of `ROWS` rows into `a` (rows `width` apart). A short
    /// final block repeats its last row; the extra results are discarded.
    #[inline(always)]
    fn standardize_block(&self, chunk: &[f64], rows: usize, a: &mut [f32], width: usize) {
        let n_in = self.inputs();
        for r in 0..ROWS {
            let x = &chunk[r.min(rows - 1) * n_in..(r.min(rows - 1) + 1) * n_in];
            standardize_into(x, &self.input_mean, &self.input_std, &mut a[r * width..r * width + n_in]);
        }
    }

    /// [`Self::standardize_block`] eight inputs at a time, on the AVX-512 and AVX2 paths: f64 ->
    /// f32 conversion (round to nearest, as `as f32`), subtraction and division are the same
    /// IEEE operations in vector lanes, so the values are the same. 256-bit steps serve both:
    /// the AVX2 path's sixteen scalar divisions a row cost it ~5% (the median of 16 pairs), and
    /// the AVX-512 path's 512-bit conversion was no faster (docs/trials/2026-12-25-avx2-prior/).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn standardize_block_avx(&self, chunk: &[f64], rows: usize, a: &mut [f32], width: usize) {
        use std::arch::x86_64::*;
        let n_in = self.inputs();
        let (mean, std) = (&self.input_mean[..n_in], &self.input_std[..n_in]);
        for r in 0..ROWS {
            let x = &chunk[r.min(rows - 1) * n_in..(r.min(rows - 1) + 1) * n_in];
            let out = &mut a[r * width..r * width + n_in];
            let mut k = 0;
            // SAFETY: `k + 8 <= n_in`, the length of `x`, `mean`, `std` and `out`.
            unsafe {
                while k + 8 <= n_in {
                    let lo = _mm256_cvtpd_ps(_mm256_loadu_pd(x.as_ptr().add(k)));
                    let hi = _mm256_cvtpd_ps(_mm256_loadu_pd(x.as_ptr().add(k + 4)));
                    let z = _mm256_div_ps(
                        _mm256_sub_ps(_mm256_set_m128(hi, lo), _mm256_loadu_ps(mean.as_ptr().add(k))),
                        _mm256_loadu_ps(std.as_ptr().add(k)),
                    );
                    _mm256_storeu_ps(out.as_mut_ptr().add(k), z);
                    k += 8;
                }
            }
            standardize_into(&x[k..], &mean[k..], &std[k..], &mut out[k..]);
        }
    }

    fn forward_with(&self, features: &[f64], out: &mut [f32], probabilities: bool, path: Path) {
        let n_in = self.inputs();
        // Activations of one block of ROWS rows, `width` lanes each; allocated once per call.
        let width = self.layers.iter().map(|l| l.outputs.max(l.inputs)).max().unwrap_or(0);
        let mut a = vec![0.0f32; ROWS * width];
        let mut b = vec![0.0f32; ROWS * width];
        let (hidden, output) = self.layers.split_at(self.layers.len() - 1);
        let output = &output[0];
        for (chunk, outs) in features.chunks(ROWS * n_in).zip(out.chunks_mut(ROWS)) {
            let rows = outs.len();
            match path {
                // SAFETY: as below, the path is one this CPU supports (both have AVX).
                #[cfg(target_arch = "x86_64")]
                Path::Avx512 | Path::Avx2 => unsafe { self.standardize_block_avx(chunk, rows, &mut a, width) },
                _ => self.standardize_block(chunk, rows, &mut a, width),
            }
            for (k, layer) in hidden.iter().enumerate() {
                let (w, bias, ni, no) = (&self.transposed[k][..], &layer.bias[..], layer.inputs, layer.outputs);
                match path {
                    // SAFETY: `Path::Avx512` / `Avx2` / `Fma` are only chosen when the CPU
                    // supports them (`Path::of`).
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx512 => unsafe { dense_block_avx512(&a, &mut b, width, w, bias, ni, no) },
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx2 => unsafe { dense_block_avx2(&a, &mut b, width, w, bias, ni, no) },
                    #[cfg(target_arch = "x86_64")]
                    Path::Fma => unsafe { dense_block_fma(&a, &mut b, width, w, bias, ni, no) },
                    Path::Soft => dense_block::<Soft>(&a, &mut b, width, w, bias, ni, no),
                    #[cfg(not(target_arch = "x86_64"))]
                    Path::Instruction => dense_block::<Instruction>(&a, &mut b, width, w, bias, ni, no),
                }
                std::mem::swap(&mut a, &mut b);
            }
            let (w, bias, ni) = (&output.weight[..], output.bias[0], output.inputs);
            let mut z = [0.0f32; ROWS];
            match path {
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                Path::Avx512 => unsafe { output_block_avx512(&a, width, w, bias, ni, &mut z) },
                #[cfg(target_arch = "x86_64")]
                Path::Avx2 => unsafe { output_block_avx2(&a, width, w, bias, ni, &mut z) },
                #[cfg(target_arch = "x86_64")]
                Path::Fma => unsafe { output_block_fma(&a, width, w, bias, ni, &mut z) },
                Path::Soft => output_block::<Soft>(&a, width, w, bias, ni, &mut z),
                #[cfg(not(target_arch = "x86_64"))]
                Path::Instruction => output_block::<Instruction>(&a, width, w, bias, ni, &mut z),
            }
            for (o, &z) in outs.iter_mut().zip(&z) {
                *o = if probabilities { sigmoid(z) } else { z };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Dense;
    use datagen::rng::{SceneRng, Stream};
    use std::collections::BTreeMap;

    fn random_checkpoint(widths: &[usize], seed: &str) -> Checkpoint {
        let mut rng = SceneRng::new(seed, Stream::Labels);
        let layers = widths
            .windows(2)
            .map(|w| Dense {
                inputs: w[0],
                outputs: w[1],
                weight: (0..w[0] * w[1]).map(|_| rng.range(-1.0, 1.0) as f32).collect(),
                bias: (0..w[1]).map(|_| rng.range(-0.5, 0.5) as f32).collect(),
            })
            .collect();
        let mean = (0..widths[0]).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let std = (0..widths[0]).map(|_| rng.range(0.5, 2.0) as f32).collect();
        let mut m = BTreeMap::new();
        m.insert("head".into(), "test".into());
        m.insert("generator_version".into(), "test".into());
        m.insert("feature_names".into(), serde_json::to_string(&vec!["f"; widths[0]]).unwrap());
        Checkpoint::new(layers, mean, std, m).unwrap()
    }

    /// The canonical computation written as plainly as possible: one row; each hidden unit
    /// bias-first, inputs in order, one fused multiply-add a step; the output unit in sixteen
    /// interleaved partial sums, halved in a tree, bias last.
    fn naive(ck: &Checkpoint, x: &[f64]) -> f32 {
        let mut a = vec![0.0f32; ck.inputs()];
        standardize_into(x, ck.input_mean(), ck.input_std(), &mut a);
        let (hidden, output) = ck.layers().split_at(ck.layers().len() - 1);
        for l in hidden {
            assert_eq!(a.len(), l.inputs, "one activation per input");
            a = (0..l.outputs)
                .map(|o| {
                    let mut s = l.bias[o];
                    for (x, w) in a.iter().zip(&l.weight[o * l.inputs..(o + 1) * l.inputs]) {
                        s = x.mul_add(*w, s);
                    }
                    s.max(0.0)
                })
                .collect();
        }
        let l = &output[0];
        let mut p = [0.0f32; 16];
        for j in 0..l.inputs.div_ceil(16) * 16 {
            let (x, w) = if j < l.inputs { (a[j], l.weight[j]) } else { (0.0, 0.0) };
            p[j % 16] = x.mul_add(w, p[j % 16]);
        }
        let mut n = 16;
        while n > 1 {
            n /= 2;
            for k in 0..n {
                p[k] += p[k + n];
            }
        }
        sigmoid(p[0] + l.bias[0])
    }

    /// `fma_soft` against `f32::mul_add` (the instruction on this CPU, or the library's correctly
    /// rounded `fmaf`): cases where rounding the f64 sum to nearest and then to f32 would round
    /// twice wrongly, signed zeros, subnormal results, overflow, and 2^21 random triples over
    /// every exponent range the kernel sees and beyond.
    #[test]
    fn software_fma_is_the_correctly_rounded_fma() {
        let e = |k: i32| 2f32.powi(k);
        let mut cases = vec![
            // Exact sum 1 + 2^-23 + 2^-24 - 2^-70: just below a tie, so 1 + 2^-23. Rounding the
            // f64 sum to nearest first gives the tie, then even: 1 + 2^-22 (wrong).
            (1.0 + e(-23), e(-24) * (1.0 - e(-23)), 1.0 + e(-23)),
            (1.0 + e(-23), e(-24) * (1.0 - e(-23)), -(1.0 + e(-23))),
            (-(1.0 + e(-23)), e(-24) * (1.0 - e(-23)), 1.0 + e(-23)),
            (1.0 + e(-23), e(-24) * (1.0 + e(-23)), 1.0),
            (1.0 + e(-23), 1.0 - e(-23), -1.0),
            (0.0, 5.0, -0.0),
            (-0.0, 5.0, -0.0),
            (-0.0, 5.0, 0.0),
            (1.0, -1.0, 1.0),
            (e(-70), e(-70), 0.0),
            (e(-70), e(-70), -e(-149)),
            (e(-63), e(-63), e(-126)),
            (f32::MAX, 2.0, -f32::MAX),
            (f32::MAX, 1.5, 0.0),
            (f32::MIN_POSITIVE, -0.5, e(-149)),
        ];
        let mut rng = datagen::rng::SceneRng::new("fma", datagen::rng::Stream::Labels);
        let mut draw = |span: f64| {
            let m = rng.range(-2.0, 2.0) as f32;
            m * 2f32.powi(rng.range(-span, span) as i32)
        };
        for k in 0..1 << 21 {
            let span = [4.0, 30.0, 126.0][k % 3];
            let (a, b) = (draw(span), draw(span));
            // c near -a * b half the time: cancellation, where the rounding error is largest.
            let c = if k % 2 == 0 { draw(span) } else { -(a * b) * (1.0 + draw(2.0) * e(-20)) };
            cases.push((a, b, c));
        }
        for (a, b, c) in cases {
            let (got, want) = (fma_soft(a, b, c), a.mul_add(b, c));
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "fma({a:e}, {b:e}, {c:e}): {got:e} vs {want:e}"
            );
        }
    }

    #[test]
    fn blocked_kernel_is_bit_identical_to_the_naive_forward() {
        for widths in [
            vec![16, 48, 48, 1],
            vec![16, 12, 5, 1],
            vec![16, 8, 8, 1],
            vec![16, 96, 96, 1],
            vec![16, 64, 20, 1],
            vec![16, 48, 33, 1],
            vec![16, 7, 1],
            // Inputs past a multiple of 8: the vector standardisation's scalar tail.
            vec![21, 9, 1],
            vec![3, 1],
        ] {
            let ck = random_checkpoint(&widths, &format!("{widths:?}"));
            let mut rng = SceneRng::new("rows", Stream::Labels);
            for rows in [1, 3, 4, 5, 37] {
                let x: Vec<f64> = (0..rows * ck.inputs()).map(|_| rng.range(-4.0, 4.0)).collect();
                let fast = ck.predict(&x);
                let kernels = Kernel::available();
                let by_kernel: Vec<Vec<f32>> = kernels
                    .iter()
                    .map(|&k| {
                        let mut o = vec![0.0; rows];
                        ck.predict_with(&x, &mut o, k);
                        o
                    })
                    .collect();
                let mut soft = vec![0.0; rows];
                ck.predict_without_fma_instructions(&x, &mut soft);
                for r in 0..rows {
                    let want = naive(&ck, &x[r * ck.inputs()..(r + 1) * ck.inputs()]);
                    assert_eq!(fast[r].to_bits(), want.to_bits(), "{widths:?} row {r} of {rows}");
                    assert_eq!(soft[r].to_bits(), want.to_bits(), "software fma path, {widths:?} row {r}");
                    for (k, o) in kernels.iter().zip(&by_kernel) {
                        assert_eq!(o[r].to_bits(), want.to_bits(), "{k:?} kernel, {widths:?} row {r}");
                    }
                }
            }
        }
    }
}
