//! Clearance tests per second on one core: every (receiver, emitter) term of a floor36 scene,
//! 73,728 segments x 3 spheres, through the oracle the renderer and the labels use, one
//! segment at a time and as a structure-of-arrays batch on each kernel this CPU has.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use datagen::Scene;
use datagen::oracle::batch::{Kernel, SegmentBatch};
use datagen::oracle::{Segment, clearance};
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
    // The same loop without exact signs near tangency: what exactness costs one segment.
    g.bench_function("clearance_all_terms_floor36_unrefined", |b| {
        b.iter(|| {
            let mut visible = 0usize;
            for &(p, l) in &segs {
                let seg = Segment::new(black_box(p), black_box(l));
                visible += (seg.clearance_unrefined(&scene.spheres) > 0.0) as usize;
            }
            visible
        })
    });
    let mut batch = SegmentBatch::with_capacity(segs.len());
    for &(p, l) in &segs {
        batch.push(p, l);
    }
    let mut out = vec![0.0; segs.len()];
    for kernel in Kernel::available() {
        g.bench_function(format!("batch_all_terms_floor36/{kernel:?}"), |b| {
            b.iter(|| {
                black_box(&batch).clearances_into(&scene.spheres, &mut out, kernel);
                out.iter().filter(|&&d| d > 0.0).count()
            })
        });
        // The same kernel without exact signs near tangency: what exactness costs.
        g.bench_function(format!("batch_all_terms_floor36_unrefined/{kernel:?}"), |b| {
            b.iter(|| {
                black_box(&batch).clearances_unrefined_into(&scene.spheres, &mut out, kernel);
                out.iter().filter(|&&d| d > 0.0).count()
            })
        });
    }
    g.finish();
    interleaved(&segs, &batch, &scene.spheres);
}

/// What exact signs cost, measured so machine drift (a shared VM) hits both sides alike: each
/// round times the exact and the unrefined pass back to back (order alternating), and the
/// median of the per-round ratios is reported beside each side's median.
fn interleaved(segs: &[(glam::DVec3, glam::DVec3)], batch: &SegmentBatch, spheres: &[datagen::oracle::Sphere]) {
    use std::time::Instant;
    const ROUNDS: usize = 301;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut out = vec![0.0; segs.len()];
    let mut time = |f: &mut dyn FnMut(&mut [f64]) -> usize| {
        let t = Instant::now();
        black_box(f(&mut out));
        t.elapsed().as_secs_f64()
    };
    let tests = (segs.len() * spheres.len()) as f64;
    println!(
        "\nexact signs' cost, {ROUNDS} interleaved rounds (one core): exact / unrefined ({} segments x {} spheres a pass)",
        segs.len(),
        spheres.len()
    );
    // One timed pass: fills the buffer it is given, returns the visible count.
    type Pass<'a> = Box<dyn FnMut(&mut [f64]) -> usize + 'a>;
    let mut sides: Vec<(String, Pass, Pass)> = vec![(
        "one segment at a time".into(),
        Box::new(|_: &mut [f64]| segs.iter().filter(|&&(p, l)| clearance(black_box(p), l, spheres) > 0.0).count()),
        Box::new(|_: &mut [f64]| {
            segs.iter().filter(|&&(p, l)| Segment::new(black_box(p), l).clearance_unrefined(spheres) > 0.0).count()
        }),
    )];
    for kernel in Kernel::available() {
        sides.push((
            format!("batch {kernel:?}"),
            Box::new(move |o: &mut [f64]| {
                black_box(batch).clearances_into(spheres, o, kernel);
                o.iter().filter(|&&d| d > 0.0).count()
            }),
            Box::new(move |o: &mut [f64]| {
                black_box(batch).clearances_unrefined_into(spheres, o, kernel);
                o.iter().filter(|&&d| d > 0.0).count()
            }),
        ));
    }
    for (name, exact, unrefined) in &mut sides {
        let (mut a, mut b, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        for round in 0..ROUNDS {
            let (ta, tb) = if round % 2 == 0 {
                let ta = time(exact.as_mut());
                (ta, time(unrefined.as_mut()))
            } else {
                let tb = time(unrefined.as_mut());
                (time(exact.as_mut()), tb)
            };
            a.push(ta);
            b.push(tb);
            ratio.push(ta / tb);
        }
        let exact = median(&mut a);
        println!(
            "  {name:<24} exact {:>8.1} us   unrefined {:>8.1} us   ratio (median of rounds) {:.3}   exact: {:.3e} sphere tests/s",
            exact * 1e6,
            median(&mut b) * 1e6,
            median(&mut ratio),
            tests / exact
        );
    }
}

criterion_group!(benches, bench, many_spheres);
criterion_main!(benches);

/// Segments per second against clouds of 3, 30, 300 and 3,000 spheres: brute force one segment
/// at a time, brute force as a batch, and the bounding-sphere hierarchy; where the hierarchy
/// starts to pay is the crossover docs/BENCHMARKS.md reports.
fn many_spheres(c: &mut Criterion) {
    use datagen::oracle::{Sphere, SphereBvh};
    use datagen::rng::{SceneRng, Stream};
    use glam::DVec3;
    let scene = Scene::generate(100);
    // 4,096 floor36 shadow rays, every 18th term.
    let segs: Vec<_> = (0..RECEIVERS * EMITTERS)
        .step_by(18)
        .map(|t| (receiver_position(t / EMITTERS), scene.emitters[t % EMITTERS].position))
        .collect();
    let mut batch = SegmentBatch::with_capacity(segs.len());
    for &(p, l) in &segs {
        batch.push(p, l);
    }
    let mut out = vec![0.0; segs.len()];
    let mut g = c.benchmark_group("occluders");
    g.throughput(Throughput::Elements(segs.len() as u64));
    g.sample_size(20);
    for n in [3usize, 30, 300, 3000] {
        // Spheres over the floor (x in [-2, 2], y in [-4, 4], z in [0.2, 3.8]), radii shrinking
        // with the count so a similar share of rays gets through.
        let mut rng = SceneRng::new(&format!("benches/occluders/{n}"), Stream::Labels);
        let r = 1.0 / (n as f64).cbrt();
        let spheres: Vec<Sphere> = (0..n)
            .map(|_| Sphere {
                center: DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(0.2, 3.8)),
                radius: rng.range(0.3, 1.0) * r,
            })
            .collect();
        let bvh = SphereBvh::build(&spheres).expect("finite spheres");
        if n <= 300 {
            g.bench_function(format!("brute_scalar/{n}"), |b| {
                b.iter(|| segs.iter().filter(|&&(p, l)| clearance(black_box(p), l, &spheres) > 0.0).count())
            });
        }
        g.bench_function(format!("brute_batch/{n}"), |b| {
            b.iter(|| {
                black_box(&batch).clearances_into(&spheres, &mut out, Kernel::detect());
                out.iter().filter(|&&d| d > 0.0).count()
            })
        });
        g.bench_function(format!("hierarchy/{n}"), |b| {
            b.iter(|| segs.iter().filter(|&&(p, l)| bvh.clearance(black_box(p), l) > 0.0).count())
        });
    }
    g.finish();
}
