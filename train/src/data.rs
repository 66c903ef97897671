//! From ray datasets to network inputs: standardisation (training-split statistics) and
//! exact-symmetry augmentation.

use datagen::dataset::FEATURES;
use datagen::oracle::Sphere;
use datagen::scene::{SPHERES, prior_features, prior_spheres};
use datagen::symmetry::{REFLECTIONS, sphere_orders};
use datagen::{RayDataset, SceneRange};
use symmetry::transform;

use crate::config::Augment;

/// One split ready for a network: standardised f32 rows and 0/1 labels.
#[derive(Clone, Debug)]
pub struct PreparedSplit {
    pub scenes: SceneRange,
    /// Row-major `[rows, 16]`, standardised.
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    /// `content_sha256` of the dataset the rows came from.
    pub dataset_sha256: String,
}

impl PreparedSplit {
    pub fn rows(&self) -> usize {
        self.y.len()
    }
}

/// Training and validation inputs plus the standardisation that produced them.
#[derive(Clone, Debug)]
pub struct TrainingData {
    /// The scene family of both splits.
    pub family: datagen::Family,
    pub train: PreparedSplit,
    pub val: PreparedSplit,
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    /// Mean visibility of the (unaugmented) training split: the constant predictor.
    pub train_mean_visibility: f64,
}

/// Per-feature mean and standard deviation (population) of the training split, in f64, then
/// rounded to f32 ([`standardisation_of`]).
pub fn standardisation(train: &RayDataset) -> (Vec<f32>, Vec<f32>) {
    standardisation_of(&train.features, FEATURES)
}

/// Per-feature mean and population standard deviation of rows of `width` features (f64, then
/// rounded to f32), the one computation the prior and the heads standardise with. A constant
/// feature gets scale 1 so standardisation never divides by zero.
pub fn standardisation_of(x: &[f64], width: usize) -> (Vec<f32>, Vec<f32>) {
    let n = (x.len() / width) as f64;
    let mut mean = vec![0.0f64; width];
    for row in x.chunks_exact(width) {
        row.iter().zip(&mut mean).for_each(|(v, m)| *m += v);
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0.0f64; width];
    for row in x.chunks_exact(width) {
        for k in 0..width {
            var[k] += (row[k] - mean[k]).powi(2);
        }
    }
    let std = var.iter().map(|v| (v / n).sqrt()).map(|s| if s > 0.0 { s as f32 } else { 1.0 }).collect();
    (mean.iter().map(|&m| m as f32).collect(), std)
}

mod symmetry {
    //! Exact symmetries of a feature row: the floor plane's x and/or y axis negated for the
    //! receiver, the emitter and every sphere centre; spheres then in canonical order, or in a
    //! given slot order.
    use super::*;

    pub fn transform(row: &[f64], sx: f64, sy: f64, order: Option<&[usize]>) -> [f64; FEATURES] {
        let reflected: [Sphere; SPHERES] = std::array::from_fn(|k| {
            let s = &row[4 + 4 * k..8 + 4 * k];
            Sphere { center: glam::DVec3::new(sx * s[0], sy * s[1], s[2]), radius: s[3] }
        });
        let mut spheres = prior_spheres(&reflected).expect("a row holds SPHERES spheres");
        if let Some(o) = order {
            spheres = std::array::from_fn(|slot| spheres[o[slot]]);
        }
        prior_features(
            glam::DVec3::new(sx * row[0], sy * row[1], 0.0),
            glam::DVec3::new(sx * row[2], sy * row[3], 0.0),
            &spheres,
        )
    }
}

/// Rows of `d` (optionally augmented), standardised with `mean`/`std`.
pub fn prepare(d: &RayDataset, augment: Augment, mean: &[f32], std: &[f32], sha: String) -> PreparedSplit {
    let orders = sphere_orders(SPHERES);
    let variants: Vec<(f64, f64, Option<&[usize]>)> = match augment {
        Augment::None => vec![(1.0, 1.0, None)],
        Augment::Reflections => REFLECTIONS.iter().map(|&(sx, sy)| (sx, sy, None)).collect(),
        Augment::Symmetries => {
            REFLECTIONS.iter().flat_map(|&(sx, sy)| orders.iter().map(move |o| (sx, sy, Some(o.as_slice())))).collect()
        }
    };
    let mut x = Vec::with_capacity(d.rows() * variants.len() * FEATURES);
    let mut y = Vec::with_capacity(d.rows() * variants.len());
    let mut z = [0.0f32; FEATURES];
    for &(sx, sy, order) in &variants {
        for (row, &label) in d.features.chunks_exact(FEATURES).zip(&d.label) {
            let r = if (sx, sy, order) == (1.0, 1.0, None) {
                row.try_into().expect("chunks of FEATURES")
            } else {
                transform(row, sx, sy, order)
            };
            infer::standardize_into(&r, mean, std, &mut z);
            x.extend_from_slice(&z);
            y.push(label as f32);
        }
    }
    PreparedSplit { scenes: d.scenes, x, y, dataset_sha256: sha }
}

impl TrainingData {
    /// Standardise with training statistics; augment the training split only.
    ///
    /// # Panics
    /// If the splits come from different families (loaders check this at the border).
    pub fn new(train: &RayDataset, val: &RayDataset, augment: Augment) -> Self {
        assert_eq!(train.family, val.family, "training and validation splits of one family");
        let (mean, std) = standardisation(train);
        TrainingData {
            family: train.family,
            train: prepare(train, augment, &mean, &std, train.checksum()),
            val: prepare(val, Augment::None, &mean, &std, val.checksum()),
            train_mean_visibility: train.mean_visibility(),
            mean,
            std,
        }
    }
}
