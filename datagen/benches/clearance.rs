//! Clearance tests per second on one core: every (receiver, emitter) term of a floor36 scene,
//! 73,728 segments x 3 spheres, through the oracle the renderer and the labels use.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use datagen::Scene;
use datagen::oracle::clearance;
use datagen::scene::{EMITTERS, RECEIVERS, receiver_position};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let scene = Scene::generate(100);
    let segs: Vec<_> = (0..RECEIVERS)
        .flat_map(|i| (0..EMITTERS).map(move |j| (i, j)))
        .map(|(i, j)| (receiver_position(i), scene.emitters[j].position))
        .collect();
    let mut g = c.benchmark_group("oracle");
    g.throughput(Throughput::Elements((segs.len() * scene.spheres.len()) as u64));
    g.bench_function("clearance_all_terms_floor36", |b| {
        b.iter(|| {
            let mut visible = 0usize;
            for &(p, l) in &segs {
                visible += (clearance(black_box(p), black_box(l), &scene.spheres) > 0.0) as usize;
            }
            visible
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
