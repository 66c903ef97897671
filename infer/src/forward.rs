//! The forward kernel: standardise, then dense layers with ReLU, one logit, sigmoid.
//!
//! Rows are processed in blocks of [`BLOCK`]. For each block the activations live in a small
//! buffer allocated once per call, and each layer's inner loop runs over a contiguous row of the transposed weight
//! `[in, out]`, which the compiler vectorises (no gathers, no allocation per row).

use crate::checkpoint::Checkpoint;

const BLOCK: usize = 8;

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
        let n_in = self.inputs();
        assert_eq!(features.len(), out.len() * n_in, "features must hold {n_in} values per output row");
        // Activations of one block, `BLOCK` rows of `width` lanes; allocated once per call.
        let width = self.layers.iter().map(|l| l.outputs.max(l.inputs)).max().unwrap_or(0);
        let mut a = vec![0.0f32; BLOCK * width];
        let mut b = vec![0.0f32; BLOCK * width];
        let last = self.layers.len() - 1;
        for (chunk, outs) in features.chunks(BLOCK * n_in).zip(out.chunks_mut(BLOCK)) {
            let rows = outs.len();
            for r in 0..rows {
                let x = &chunk[r * n_in..(r + 1) * n_in];
                standardize_into(x, &self.input_mean, &self.input_std, &mut a[r * width..r * width + n_in]);
            }
            for (k, layer) in self.layers.iter().enumerate() {
                let w = &self.transposed[k];
                let (ni, no) = (layer.inputs, layer.outputs);
                for r in 0..rows {
                    let src = &a[r * width..r * width + ni];
                    let dst = &mut b[r * width..r * width + no];
                    dst.copy_from_slice(&layer.bias);
                    for (i, &x) in src.iter().enumerate() {
                        for (d, &wv) in dst.iter_mut().zip(&w[i * no..(i + 1) * no]) {
                            *d += x * wv;
                        }
                    }
                    if k < last {
                        dst.iter_mut().for_each(|v| *v = v.max(0.0));
                    }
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
