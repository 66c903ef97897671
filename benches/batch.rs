//! Online batch time per E8/E9 method: one 320-receiver frame (freeze control and proposal,
//! draw 2 rays per receiver, trace, correct, commit), after the cold and warm phases, one core,
//! audit excluded, prior evaluation excluded (done at scene preparation). Criterion reports
//! the median; a second pass of 3,000 timed batches per method prints median and p99.
//! Run with `taskset -c 1 cargo bench --bench batch`.

use criterion::{Criterion, criterion_group, criterion_main};
use renderer::methods::Method;
use renderer::study::BatchBench;
use std::time::Instant;

fn bench(c: &mut Criterion) {
    let ck = infer::Checkpoint::load(std::path::Path::new("checkpoints/prior.safetensors")).unwrap();
    let p_const: f64 = ck.metadata()["train_mean_visibility"].parse().unwrap();
    let methods = [
        Method::RawImportance,
        Method::NeuralCv,
        Method::ScreenCv,
        Method::WorldCv,
        Method::ActiveWorldCv,
        Method::GuardedActive,
        Method::WorldPlugIn,
    ];
    let mut g = c.benchmark_group("batch_320_receivers");
    g.sample_size(50);
    for m in methods {
        let mut b = BatchBench::warmed(m, &ck, p_const, 100);
        g.bench_function(m.name(), |bench| bench.iter(|| b.batch()));
    }
    g.finish();
    println!("\nper-batch percentiles over 3,000 batches (one core):");
    for m in methods {
        let mut b = BatchBench::warmed(m, &ck, p_const, 100);
        let mut t: Vec<f64> = (0..3000)
            .map(|_| {
                let t0 = Instant::now();
                std::hint::black_box(b.batch());
                t0.elapsed().as_secs_f64() * 1e6
            })
            .collect();
        t.sort_by(f64::total_cmp);
        println!("  {:<18} median {:>7.1} us   p99 {:>7.1} us", m.name(), t[t.len() / 2], t[t.len() * 99 / 100]);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
