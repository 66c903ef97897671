//! Prior evaluation throughput on one core: every term of one floor36 scene (2,048 x 36 =
//! 73,728 rows), through the burn-free `infer` kernel and through burn's own forward (flex and
//! ndarray), from the same f64 features. Run with `taskset -c 1 cargo bench --bench prior`.
//! Every `infer` row gives the same bits (the kernels compute one canonical sequence).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use datagen::Scene;
use datagen::scene::{EMITTERS, RECEIVERS};
use std::hint::black_box;

fn features() -> Vec<f64> {
    let s = Scene::generate(100);
    let c = s.canonical_spheres().unwrap();
    (0..RECEIVERS).flat_map(|i| (0..EMITTERS).map(move |j| (i, j))).flat_map(|(i, j)| s.features(i, j, &c)).collect()
}

#[allow(deprecated)]
fn bench(c: &mut Criterion) {
    let ck = infer::Checkpoint::load(std::path::Path::new("checkpoints/prior.safetensors")).unwrap();
    let x = features();
    let rows = x.len() / 16;
    let mut g = c.benchmark_group("prior_73728_terms");
    g.throughput(Throughput::Elements(rows as u64));
    g.sample_size(30);
    let mut out = vec![0.0f32; rows];
    g.bench_function("infer", |b| b.iter(|| ck.predict_into(black_box(&x), &mut out)));
    // Each kernel this CPU has (bit-identical outputs; `infer` above uses the fastest).
    for k in infer::Kernel::available() {
        g.bench_function(format!("infer_{k:?}").to_lowercase(), |b| {
            b.iter(|| ck.predict_with(black_box(&x), &mut out, k))
        });
    }
    // The path of a CPU without FMA instructions (every fused step in software, `fma_soft`).
    g.sample_size(10);
    g.bench_function("infer_without_fma_instructions", |b| {
        b.iter(|| ck.predict_without_fma_instructions(black_box(&x), &mut out))
    });
    g.sample_size(30);
    for (name, device) in
        [("burn_flex", burn::tensor::Device::flex()), ("burn_ndarray", burn::tensor::Device::ndarray())]
    {
        let net = model::VisibilityPrior::from_dense(ck.layers(), &device);
        g.bench_function(name, |b| {
            b.iter(|| {
                // Same work as `infer`: standardise the f64 features, forward, sigmoid, read back.
                let mut z = vec![0.0f32; x.len()];
                for (row, o) in x.chunks_exact(16).zip(z.chunks_exact_mut(16)) {
                    infer::standardize_into(row, ck.input_mean(), ck.input_std(), o);
                }
                let t = burn::tensor::Tensor::<2>::from_data(burn::tensor::TensorData::new(z, [rows, 16]), &device);
                burn::tensor::activation::sigmoid(net.forward(t)).into_data()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
