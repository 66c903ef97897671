//! The forward kernel: standardise, then dense layers with ReLU, one logit, sigmoid.
//!
//! A register-blocked micro-kernel computes [`ROWS`] rows x 16 outputs (AVX2) or x 48 outputs
//! (AVX-512) at a time from the transposed weight `[in, out]`, so each weight vector loaded
//! serves four rows and the accumulators stay in registers. Every output is summed in the same
//! order (bias, then inputs 0, 1, 2, ...) whatever the blocking and whatever the instruction
//! set, and no FMA is used: results are bit-identical on every x86-64 CPU, with AVX-512, AVX2
//! or neither (detected at run time), so study records do not depend on the machine.

use crate::checkpoint::Checkpoint;

/// Rows per micro-kernel call.
const ROWS: usize = 4;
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

/// Outputs `[from, from + L * k)` of one dense layer for `ROWS` rows, `L` outputs at a time;
/// returns where it stopped. `srcs[r]` are the rows' inputs, `w` is `[in, out]`.
#[inline(always)]
fn dense_lanes<const L: usize>(
    srcs: [&[f32]; ROWS],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    no: usize,
    from: usize,
    relu: bool,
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
                    a[k] += x * wv[k];
                }
            }
        }
        for (r, a) in acc.iter().enumerate() {
            let d = &mut dst[r * width + ob..r * width + ob + L];
            for k in 0..L {
                d[k] = if relu { a[k].max(0.0) } else { a[k] };
            }
        }
        ob += L;
    }
    ob
}

/// One dense layer for `ROWS` rows: `dst[r] = relu?(bias + src[r] · W)`, rows `width` apart.
/// Portable path: blocks of 8 outputs, then single outputs.
#[inline(always)]
fn dense_block(src: &[f32], dst: &mut [f32], width: usize, w: &[f32], bias: &[f32], ni: usize, no: usize, relu: bool) {
    let srcs: [&[f32]; ROWS] = std::array::from_fn(|r| &src[r * width..r * width + ni]);
    let o = dense_lanes::<8>(srcs, dst, width, w, bias, no, 0, relu);
    dense_tail(srcs, dst, width, w, bias, no, o, relu);
}

/// Outputs `from..no` one at a time (same summation order as the blocked paths).
#[inline(always)]
fn dense_tail(
    srcs: [&[f32]; ROWS],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    no: usize,
    from: usize,
    relu: bool,
) {
    let ni = srcs[0].len();
    for o in from..no {
        // The rows' sums are independent chains, interleaved so they overlap in the pipeline
        // (one row's chain of dependent adds is latency-bound); each is still bias first, then
        // inputs in order.
        let mut s = [bias[o]; ROWS];
        for i in 0..ni {
            let wv = w[i * no + o];
            for r in 0..ROWS {
                s[r] += srcs[r][i] * wv;
            }
        }
        for r in 0..ROWS {
            dst[r * width + o] = if relu { s[r].max(0.0) } else { s[r] };
        }
    }
}

/// AVX2 path: 4 rows x 16 outputs in eight 256-bit accumulators, `acc = acc + x * w` as a
/// separate multiply and add (never FMA), so every output is the same f32 computation, in the
/// same order, as on the portable path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_block_avx2(
    src: &[f32],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    ni: usize,
    no: usize,
    relu: bool,
) {
    use std::arch::x86_64::*;
    let srcs: [&[f32]; ROWS] = std::array::from_fn(|r| &src[r * width..r * width + ni]);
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
                    acc[r][0] = _mm256_add_ps(acc[r][0], _mm256_mul_ps(x, w0));
                    acc[r][1] = _mm256_add_ps(acc[r][1], _mm256_mul_ps(x, w1));
                }
            }
            for (r, a) in acc.iter().enumerate() {
                let (mut a0, mut a1) = (a[0], a[1]);
                if relu {
                    // max(a, 0) with a non-NaN: the same value as f32::max(a, 0.0).
                    a0 = _mm256_max_ps(a0, zero);
                    a1 = _mm256_max_ps(a1, zero);
                }
                let dp = dst.as_mut_ptr().add(r * width + ob);
                _mm256_storeu_ps(dp, a0);
                _mm256_storeu_ps(dp.add(8), a1);
            }
            ob += 16;
        }
    }
    let o = dense_lanes::<8>(srcs, dst, width, w, bias, no, ob, relu);
    dense_tail(srcs, dst, width, w, bias, no, o, relu);
}

/// AVX-512 path: 4 rows x 48 outputs in twelve 512-bit accumulators, then 16 at a time; the
/// same multiply-then-add (never FMA), in the same order, as the portable path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn dense_block_avx512(
    src: &[f32],
    dst: &mut [f32],
    width: usize,
    w: &[f32],
    bias: &[f32],
    ni: usize,
    no: usize,
    relu: bool,
) {
    use std::arch::x86_64::*;
    let srcs: [&[f32]; ROWS] = std::array::from_fn(|r| &src[r * width..r * width + ni]);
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
            relu: bool,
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
                            acc[r][k] = _mm512_add_ps(acc[r][k], _mm512_mul_ps(x, wv[k]));
                        }
                    }
                }
                for (r, a) in acc.iter().enumerate() {
                    for (k, &v) in a.iter().enumerate() {
                        // max(a, 0) with a non-NaN: the same value as f32::max(a, 0.0).
                        let v = if relu { _mm512_max_ps(v, zero) } else { v };
                        _mm512_storeu_ps(dst.as_mut_ptr().add(r * width + ob + 16 * k), v);
                    }
                }
            }
        }
        while ob + 48 <= no {
            block::<3>(&srcs, dst, width, w, bias, no, ob, relu);
            ob += 48;
        }
        while ob + 16 <= no {
            block::<1>(&srcs, dst, width, w, bias, no, ob, relu);
            ob += 16;
        }
    }
    let o = dense_lanes::<8>(srcs, dst, width, w, bias, no, ob, relu);
    dense_tail(srcs, dst, width, w, bias, no, o, relu);
}

/// The instruction set a forward pass uses (all give bit-identical results).
pub use datagen::simd::Kernel;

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
        self.forward_with(features, out, probabilities, Kernel::detect())
    }

    /// [`Checkpoint::predict_into`] with a chosen kernel; `kernel` must be one of
    /// [`Kernel::available`] (others fall back to the portable path). Bit-identical for every
    /// kernel.
    pub fn predict_with(&self, features: &[f64], out: &mut [f32], kernel: Kernel) {
        assert_eq!(features.len(), out.len() * self.inputs(), "features must hold {} values per row", self.inputs());
        let kernel = kernel.or_portable();
        self.forward_with(features, out, true, kernel)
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

    /// [`Self::standardize_block`] eight inputs at a time: f64 -> f32 conversion (round to
    /// nearest, as `as f32`), subtraction and division are the same IEEE operations in vector
    /// lanes, so the values are the same.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn standardize_block_avx512(&self, chunk: &[f64], rows: usize, a: &mut [f32], width: usize) {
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
                    let xf = _mm512_cvtpd_ps(_mm512_loadu_pd(x.as_ptr().add(k)));
                    let z = _mm256_div_ps(
                        _mm256_sub_ps(xf, _mm256_loadu_ps(mean.as_ptr().add(k))),
                        _mm256_loadu_ps(std.as_ptr().add(k)),
                    );
                    _mm256_storeu_ps(out.as_mut_ptr().add(k), z);
                    k += 8;
                }
            }
            standardize_into(&x[k..], &mean[k..], &std[k..], &mut out[k..]);
        }
    }

    fn forward_with(&self, features: &[f64], out: &mut [f32], probabilities: bool, kernel: Kernel) {
        let n_in = self.inputs();
        // Activations of one block of ROWS rows, `width` lanes each; allocated once per call.
        let width = self.layers.iter().map(|l| l.outputs.max(l.inputs)).max().unwrap_or(0);
        let mut a = vec![0.0f32; ROWS * width];
        let mut b = vec![0.0f32; ROWS * width];
        let last = self.layers.len() - 1;
        for (chunk, outs) in features.chunks(ROWS * n_in).zip(out.chunks_mut(ROWS)) {
            let rows = outs.len();
            match kernel {
                // SAFETY: as below, the kernel is one this CPU supports.
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx512 => unsafe { self.standardize_block_avx512(chunk, rows, &mut a, width) },
                _ => self.standardize_block(chunk, rows, &mut a, width),
            }
            for (k, layer) in self.layers.iter().enumerate() {
                let (w, bias, ni, no, relu) =
                    (&self.transposed[k][..], &layer.bias[..], layer.inputs, layer.outputs, k < last);
                match kernel {
                    // SAFETY: `Kernel::Avx512` / `Avx2` are only chosen when the CPU supports
                    // them (`detect`, `available`).
                    #[cfg(target_arch = "x86_64")]
                    Kernel::Avx512 => unsafe { dense_block_avx512(&a, &mut b, width, w, bias, ni, no, relu) },
                    #[cfg(target_arch = "x86_64")]
                    Kernel::Avx2 => unsafe { dense_block_avx2(&a, &mut b, width, w, bias, ni, no, relu) },
                    _ => dense_block(&a, &mut b, width, w, bias, ni, no, relu),
                }
                std::mem::swap(&mut a, &mut b);
            }
            for r in 0..rows {
                let z = a[r * width];
                outs[r] = if probabilities { sigmoid(z) } else { z };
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

    /// The plainest possible f32 forward: one row, outputs summed bias-first in input order.
    fn naive(ck: &Checkpoint, x: &[f64]) -> f32 {
        let mut a = vec![0.0f32; ck.inputs()];
        standardize_into(x, ck.input_mean(), ck.input_std(), &mut a);
        for (k, l) in ck.layers().iter().enumerate() {
            a = (0..l.outputs)
                .map(|o| {
                    let mut s = l.bias[o];
                    for i in 0..l.inputs {
                        s += a[i] * l.weight[o * l.inputs + i];
                    }
                    if k + 1 < ck.layers().len() { s.max(0.0) } else { s }
                })
                .collect();
        }
        sigmoid(a[0])
    }

    #[test]
    fn blocked_kernel_is_bit_identical_to_the_naive_forward() {
        for widths in [
            vec![16, 48, 48, 1],
            vec![16, 12, 5, 1],
            vec![16, 8, 8, 1],
            vec![16, 96, 96, 1],
            vec![16, 64, 20, 1],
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
                for r in 0..rows {
                    let want = naive(&ck, &x[r * ck.inputs()..(r + 1) * ck.inputs()]);
                    assert_eq!(fast[r].to_bits(), want.to_bits(), "{widths:?} row {r} of {rows}");
                    for (k, o) in kernels.iter().zip(&by_kernel) {
                        assert_eq!(o[r].to_bits(), want.to_bits(), "{k:?} kernel, {widths:?} row {r}");
                    }
                }
            }
        }
    }
}
