//! The motion ledger's per-frame cost: one `Ledger::advance` to a moved geometry, after a
//! scene has already advanced `entries` times, for 36 spheres (floor36) and 1,000 and 10,000
//! spheres (a user's animated scene). Every certified method advances its ledger once a frame
//! before any fact is read, so this is serial work in every frame of an announced schedule.
//! Each timed advance starts from a fresh copy of the ledger (copied outside the timed region).
//! Run with `taskset -c 1 cargo bench --bench ledger`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use datagen::oracle::Sphere;
use glam::DVec3;
use renderer::certificate::Ledger;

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
}

criterion_group!(benches_group, bench);
criterion_main!(benches_group);
