//! # model: the visibility prior as a burn `Module`
//!
//! A `16 → 48 → 48 → 1` MLP (ReLU, one logit; probabilities are its sigmoid), 3,217
//! parameters by default, with hidden widths and depth configurable for sweeps
//! ([`PriorConfig`]). Standardisation is not a layer: its statistics come from the training
//! split and travel in the checkpoint (`infer::Checkpoint`), and inputs are standardised by
//! `infer::standardize_into` on both the training and the inference path.
//!
//! **Invariants**
//! - Parameter ids are fixed (`ParamId` 2k for layer k's weight, 2k+1 for its bias), so an
//!   optimiser state saved by one process restores onto a model rebuilt by another (resume).
//! - Initial weights come from our own ChaCha stream keyed by the seed, not from burn's
//!   process-global RNG: identical on every backend, and tests cannot race on burn's seed.
//! - [`VisibilityPrior::to_dense`] / [`VisibilityPrior::from_dense`] convert exactly (f32 bits)
//!   between burn's `[in, out]` layout and the checkpoint's PyTorch `[out, in]` layout.

use burn::module::{Param, ParamId};
use burn::nn::{Linear, Relu};
use burn::prelude::*;
use datagen::rng::{SceneRng, Stream};
use infer::Dense;

/// Shape of a prior. 16-48-48-1 is the default and the one shipped.
#[derive(Config, Debug, PartialEq)]
pub struct PriorConfig {
    /// Input features (PROTOCOL §2: 16).
    #[config(default = 16)]
    pub inputs: usize,
    /// Widths of the hidden ReLU layers.
    #[config(default = "vec![48, 48]")]
    pub hidden: Vec<usize>,
}

impl PriorConfig {
    /// `inputs-h1-...-1`.
    pub fn architecture(&self) -> String {
        let mut d = vec![self.inputs];
        d.extend(&self.hidden);
        d.push(1);
        d.iter().map(|x| x.to_string()).collect::<Vec<_>>().join("-")
    }

    /// Dense layers with PyTorch's default `Linear` initialisation, `U(-1/√in, 1/√in)` for
    /// weights and biases, drawn from a ChaCha stream keyed by `seed`.
    pub fn init_dense(&self, seed: u64) -> Vec<Dense> {
        let mut rng = SceneRng::new(&format!("aureole/prior-init/seed/{seed}"), Stream::Spheres);
        let mut dims = vec![self.inputs];
        dims.extend(&self.hidden);
        dims.push(1);
        dims.windows(2)
            .map(|w| {
                let (inputs, outputs) = (w[0], w[1]);
                let k = 1.0 / (inputs as f64).sqrt();
                let weight = (0..inputs * outputs).map(|_| rng.range(-k, k) as f32).collect();
                let bias = (0..outputs).map(|_| rng.range(-k, k) as f32).collect();
                Dense { inputs, outputs, weight, bias }
            })
            .collect()
    }
}

/// The visibility prior.
#[derive(Module, Debug)]
pub struct VisibilityPrior {
    layers: Vec<Linear>,
    activation: Relu,
}

impl VisibilityPrior {
    /// Build on `device` from dense layers (PyTorch layout `[out, in]`).
    pub fn from_dense(layers: &[Dense], device: &Device) -> Self {
        let layers = layers
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let mut w_in_out = vec![0.0f32; d.weight.len()];
                for o in 0..d.outputs {
                    for i in 0..d.inputs {
                        w_in_out[i * d.outputs + o] = d.weight[o * d.inputs + i];
                    }
                }
                let w = Tensor::<2>::from_data(TensorData::new(w_in_out, [d.inputs, d.outputs]), device);
                let b = Tensor::<1>::from_data(TensorData::new(d.bias.clone(), [d.outputs]), device);
                let mut weight = Param::from_tensor(w);
                weight.id = ParamId::from(2 * k as u64);
                let mut bias = Param::from_tensor(b);
                bias.id = ParamId::from(2 * k as u64 + 1);
                Linear { weight, bias: Some(bias) }
            })
            .collect();
        VisibilityPrior { layers, activation: Relu }
    }

    /// A freshly initialised prior (see [`PriorConfig::init_dense`]).
    pub fn init(config: &PriorConfig, seed: u64, device: &Device) -> Self {
        Self::from_dense(&config.init_dense(seed), device)
    }

    /// Logits of standardised inputs.
    ///
    /// # Shapes
    /// - `x`: `[batch, inputs]`
    /// - output: `[batch, 1]`
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut h = x;
        for (k, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h); // [batch, width_k]
            if k < last {
                h = self.activation.forward(h);
            }
        }
        h
    }

    /// The weights as dense layers in PyTorch layout, bit-exact.
    pub fn to_dense(&self) -> Vec<Dense> {
        self.layers
            .iter()
            .map(|l| {
                let w = l.weight.val().into_data();
                let [inputs, outputs] = [w.shape()[0], w.shape()[1]];
                let w_in_out = w.as_slice::<f32>().expect("prior weights are f32").to_vec();
                let mut weight = vec![0.0f32; w_in_out.len()];
                for i in 0..inputs {
                    for o in 0..outputs {
                        weight[o * inputs + i] = w_in_out[i * outputs + o];
                    }
                }
                let bias = l.bias.as_ref().expect("prior layers have biases").val().into_data();
                let bias = bias.as_slice::<f32>().expect("f32").to_vec();
                Dense { inputs, outputs, weight, bias }
            })
            .collect()
    }
}
