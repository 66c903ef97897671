//! Online batch time per method: one 320-receiver frame (freeze control and proposal, draw,
//! trace, correct, commit), one core, audit excluded, prior evaluation excluded (done before
//! the batch). E8/E9 methods render the first revisit frame after the cold and warm phases;
//! E10 methods render smooth-motion frame 44 (the ninth smooth frame) from the state the
//! schedule left. Each timed batch starts from a fresh copy of that state (copied outside the
//! timed region), so every iteration does the same work. Criterion reports the median; a
//! second pass of 2,000 timed batches per method prints median and p99, and the E10 pass
//! repeats at budgets 1, 2, 4, 8 for the matched-time comparison.
//! Run with `taskset -c 1 cargo bench --bench batch`. `BATCH_ROUNDS=K` sets the second pass's
//! rounds (default 2,000): an instruction count under callgrind needs only a few.
//!
//! The second pass also times a reference workload in every round ([`reference_work`], the
//! same values read in new orders, [`ReferenceData`]) and prints each method's median over
//! the reference's (`per ref`). On a shared VM all methods of one run move together, by up to
//! 1.6x between runs minutes apart, and the reference only partly with them: over nine runs of
//! three builds the reference of then (the same order every round) cut one build's spread from
//! 1.40-1.59x to 1.12-1.15x and widened a quiet build's from 1.01-1.03x to 1.07-1.10x
//! (docs/trials/2026-12-22-spilled-sums/). Compare builds by both, over alternated runs; a
//! method's ratio to an unchanged method of the same run is the firmest comparison.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use renderer::methods::Method;
use renderer::study::{BatchBench, Schedule};
use std::time::Instant;

const E10_FRAME: usize = 44;

fn benches() -> Vec<(Method, Schedule, usize)> {
    let e8 = [
        Method::RawImportance,
        Method::NeuralCv,
        Method::ScreenCv,
        Method::WorldCv,
        Method::ActiveWorldCv,
        Method::GuardedActive,
        Method::WorldPlugIn,
    ];
    let mut out: Vec<_> = e8.iter().map(|&m| (m, Schedule::UnannouncedChange, 28)).collect();
    out.extend(Method::E10.iter().map(|&m| (m, Schedule::AnnouncedMotion, E10_FRAME)));
    out
}

fn label(m: Method, s: Schedule, budget: usize) -> String {
    match s {
        Schedule::UnannouncedChange => format!("e8/{}", m.name()),
        Schedule::AnnouncedMotion => format!("e10/{}/n{budget}", m.name()),
    }
}

/// The substring filter criterion was given (`cargo bench --bench batch -- e10/`), applied to
/// the percentile pass and to the warm-up too.
fn wanted(label: &str) -> bool {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    filter.is_none_or(|f| label.contains(&f))
}

fn bench(c: &mut Criterion) {
    let ck = infer::Checkpoint::load(std::path::Path::new("checkpoints/prior.safetensors")).unwrap();
    let p_const: f64 = ck.metadata()["train_mean_visibility"].parse().unwrap();
    let cf = std::sync::Arc::new(
        infer::Checkpoint::load(std::path::Path::new("checkpoints/heads/counterfactual.safetensors")).unwrap(),
    );
    let mut g = c.benchmark_group("batch_320_receivers");
    g.sample_size(50);
    for (m, s, frame) in benches() {
        if !wanted(&label(m, s, 2)) {
            continue;
        }
        let b = BatchBench::warmed(
            m,
            s,
            frame,
            2,
            &ck,
            p_const,
            if s == Schedule::UnannouncedChange { 100 } else { 400 },
            Some(cf.clone()),
        );
        g.bench_function(label(m, s, 2), |bench| {
            bench.iter_batched_ref(|| b.state(), |st| b.batch(st), BatchSize::SmallInput)
        });
    }
    g.finish();
    // Percentiles, interleaved: one batch of every method in turn, 2,000 rounds, so machine
    // drift (this is a shared VM) hits all methods alike and their ratios stay comparable.
    let rounds: usize = match std::env::var("BATCH_ROUNDS") {
        Ok(v) => v.parse().ok().filter(|&k| k > 0).expect("BATCH_ROUNDS is a positive whole number"),
        Err(_) => 2000,
    };
    println!("\nper-batch percentiles over {rounds} interleaved rounds (one core):");
    let mut reference_input = ReferenceData::new();
    let mut order = Vec::new();
    let groups: Vec<(Schedule, usize)> = vec![
        (Schedule::UnannouncedChange, 2),
        (Schedule::AnnouncedMotion, 1),
        (Schedule::AnnouncedMotion, 2),
        (Schedule::AnnouncedMotion, 4),
        (Schedule::AnnouncedMotion, 8),
    ];
    for (sched, n) in groups {
        let warmed: Vec<(String, BatchBench)> = benches()
            .into_iter()
            .filter(|&(m, s, _)| s == sched && wanted(&label(m, s, n)))
            .map(|(m, s, frame)| {
                (
                    label(m, s, n),
                    BatchBench::warmed(
                        m,
                        s,
                        frame,
                        n,
                        &ck,
                        p_const,
                        if s == Schedule::UnannouncedChange { 100 } else { 400 },
                        Some(cf.clone()),
                    ),
                )
            })
            .collect();
        if warmed.is_empty() {
            continue;
        }
        let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds); warmed.len()];
        let mut reference = Vec::with_capacity(rounds);
        for _ in 0..rounds {
            for (k, (_, b)) in warmed.iter().enumerate() {
                let mut st = b.state();
                let t0 = Instant::now();
                std::hint::black_box(b.batch(&mut st));
                times[k].push(t0.elapsed().as_secs_f64() * 1e6);
            }
            reference_input.next_order(&mut order);
            let t0 = Instant::now();
            std::hint::black_box(reference_work(
                std::hint::black_box(&reference_input.xs),
                std::hint::black_box(&order),
            ));
            reference.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        reference.sort_by(f64::total_cmp);
        let ref_median = reference[reference.len() / 2];
        for ((name, _), mut t) in warmed.iter().zip(times) {
            t.sort_by(f64::total_cmp);
            let median = t[t.len() / 2];
            println!(
                "  {:<48} median {:>7.1} us   p99 {:>7.1} us   per ref {:.3}",
                name,
                median,
                t[t.len() * 99 / 100],
                median / ref_median
            );
        }
        println!("  {:<48} median {:>7.1} us", format!("reference (n{n} rounds)"), ref_median);
    }
}

/// The reference: a chain of dependent scalar operations with data-dependent branches and
/// loads, the kind of work a batch is made of, over fixed values in the round's order. Its
/// code is not the renderer's, so a change to the renderer does not change it.
fn reference_work(xs: &[f64], order: &[u32]) -> f64 {
    let mut acc = 0.0;
    for &i in order {
        let x = xs[i as usize];
        acc = if x < acc { acc - 0.5 * x } else { acc + x / 3.0 };
    }
    acc
}

/// The reference's data: 262,144 values in [0, 1) (2 MiB, past the per-core caches, as a
/// batch's state is), and each round 20,000 new indices into them, all from one fixed linear
/// congruential sequence (so every run of the same filter times the same rounds).
///
/// New indices every round: over the same indices every round, a branch predictor learned the
/// reference's branch, and its time then depended on what ran between its rounds (15-29 us
/// where the batches committed nothing, 133-175 us otherwise;
/// docs/trials/2026-12-24-stage-knockouts/).
struct ReferenceData {
    xs: Vec<f64>,
    state: u64,
}

impl ReferenceData {
    fn new() -> Self {
        let mut r = ReferenceData { xs: Vec::new(), state: 0x2545_f491_4f6c_dd1d };
        r.xs = (0..1 << 18).map(|_| r.next() as f64 / (1u64 << 53) as f64).collect();
        r
    }
    fn next(&mut self) -> u64 {
        self.state = self.state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        self.state >> 11
    }
    /// The next round's indices, into `order`.
    fn next_order(&mut self, order: &mut Vec<u32>) {
        order.clear();
        order.extend((0..20_000).map(|_| (self.next() % (1 << 18)) as u32));
    }
}

criterion_group!(benches_group, bench);
criterion_main!(benches_group);
