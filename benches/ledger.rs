//! The motion ledger's per-frame cost: one `Ledger::advance` to a moved geometry, after a
//! scene has already advanced `entries` times, for 36 spheres (floor36) and 1,000 and 10,000
//! spheres (a user's animated scene). Every certified method advances its ledger once a frame
//! before any fact is read, so this is serial work in every frame of an announced schedule.
//! Each timed advance starts from a fresh copy of the ledger (copied outside the timed region).
//! Then the cost of recording a fact (`Ledger::record_fields`) beside the bare oracle.
//! Run with `taskset -c 1 cargo bench --bench ledger`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use datagen::oracle::Sphere;
use glam::DVec3;
use renderer::certificate::{FactFields, Ledger};

/// Spheres on a jittered grid (deterministic: no RNG crate needed for a layout).
fn spheres(n: usize) -> Vec<Sphere> {
    let side = (n as f64).cbrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
            let jitter = ((i as f64) * 0.618_033_988_75).fract() * 0.2;
            Sphere { center: DVec3::new(x as f64 + jitter, y as f64, z as f64 + 0.5 * jitter), radius: 0.3 }
        })
        .collect()
}

/// Frame `t`'s geometry: every sphere drifted a little along x (E10-style small motion).
fn moved(base: &[Sphere], t: usize) -> Vec<Sphere> {
    base.iter()
        .enumerate()
        .map(|(i, s)| {
            let dx = 1e-3 * t as f64 * (1.0 + (i % 7) as f64 / 7.0);
            Sphere { center: s.center + DVec3::new(dx, 0.0, 0.0), ..*s }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("ledger_advance");
    g.sample_size(20);
    for (n, entries) in [(3, 100), (3, 1000), (1000, 100), (10_000, 100)] {
        let base = spheres(n);
        let mut ledger = Ledger::new(&base).unwrap();
        for t in 1..entries {
            ledger.advance(&moved(&base, t)).unwrap();
        }
        let next = moved(&base, entries);
        g.bench_function(format!("{n}_spheres/{entries}_entries"), |b| {
            b.iter_batched_ref(|| ledger.clone(), |l| l.advance(&next).unwrap(), BatchSize::LargeInput)
        });
    }
    g.finish();
    // Recording a fact: what every certified query pays on top of the oracle. floor36 scene
    // 100's 3 spheres and its 2,048 x 36 segments, the global ledger's fields (what
    // certificate elimination stores, as the 16-byte `LedgerFact` it keeps and inside a full
    // `Fact`) and every field (the per-sphere and snapshot rules'),
    // beside the bare oracle on the same segments.
    let scene = datagen::Scene::generate(100);
    let segments: Vec<(DVec3, DVec3)> = (0..scene.receivers.len())
        .flat_map(|i| scene.emitters.iter().map(move |e| (i, e.position)))
        .map(|(i, l)| (scene.receiver(i), l))
        .step_by(7)
        .take(4096)
        .collect();
    let ledger = Ledger::new(&scene.spheres).unwrap().with_guard(renderer::certificate::FLOOR36_GUARD);
    let mut g = c.benchmark_group("ledger_record_4096_floor36_segments");
    g.sample_size(30);
    g.bench_function("oracle_clearance", |b| {
        b.iter(|| segments.iter().map(|&(p, l)| datagen::oracle::clearance(p, l, &scene.spheres)).sum::<f64>())
    });
    g.bench_function("ledger_fact", |b| {
        b.iter(|| segments.iter().map(|&(p, l)| ledger.record_ledger(p, l).expiry).sum::<f64>())
    });
    for (name, fields) in [("global_ledger_fields", FactFields::GlobalLedger), ("all_fields", FactFields::All)] {
        g.bench_function(name, |b| {
            b.iter(|| segments.iter().map(|&(p, l)| ledger.record_fields(p, l, fields).expiry).sum::<f64>())
        });
    }
    g.finish();
    // Interleaved: each of 301 rounds times every variant once, back to back, so this VM's
    // drift hits all alike; the ratio to the oracle in the same round is the figure to quote.
    let variants: [(&str, &dyn Fn() -> f64); 4] = [
        ("oracle_clearance", &|| segments.iter().map(|&(p, l)| datagen::oracle::clearance(p, l, &scene.spheres)).sum()),
        ("ledger_fact", &|| segments.iter().map(|&(p, l)| ledger.record_ledger(p, l).expiry).sum()),
        ("global_ledger_fields", &|| {
            segments.iter().map(|&(p, l)| ledger.record_fields(p, l, FactFields::GlobalLedger).expiry).sum()
        }),
        ("all_fields", &|| segments.iter().map(|&(p, l)| ledger.record_fields(p, l, FactFields::All).expiry).sum()),
    ];
    let mut times = vec![Vec::new(); variants.len()];
    for _ in 0..301 {
        for (k, (_, f)) in variants.iter().enumerate() {
            let t0 = std::time::Instant::now();
            std::hint::black_box(f());
            times[k].push(t0.elapsed().as_secs_f64() * 1e9 / segments.len() as f64);
        }
    }
    let ratios: Vec<Vec<f64>> = times.iter().map(|t| t.iter().zip(&times[0]).map(|(a, b)| a / b).collect()).collect();
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!("\nrecording a fact, 301 interleaved rounds of 4,096 floor36 segments (one core):");
    for (k, (name, _)) in variants.iter().enumerate() {
        println!("  {name:<22} median {:>6.1} ns a segment   {:.2}x the oracle", median(&times[k]), median(&ratios[k]));
    }
}

criterion_group!(benches_group, bench);
criterion_main!(benches_group);
