//! The machine's own two-core speedup, measured beside issue 15's frames (item 5): a fixed
//! amount of in-register arithmetic on one thread, then the same total split over two, in
//! alternation. No memory traffic, no allocation, no shared data, so a pair's ratio is what the
//! machine gives two busy threads at that moment, the ceiling for any code's speedup then.
//!
//! Two kinds of work, because a VM's two vCPUs may share a core's execution units:
//! - `latency`: one dependent chain of `x * m + c` a thread (few of a core's units busy);
//! - `throughput`: eight independent AVX2 fused multiply-add chains a thread, enough to keep a
//!   core's vector pipes full, as the renderer's AVX2 tiles try to (skipped, and said so, on a
//!   CPU without AVX2 and FMA).
//!
//! ```bash
//! cargo run --release --example two_core_control -- [ROUNDS] [--header]
//! ```
//!
//! Prints CSV: `kind,round,one_thread_ms,two_threads_ms,speedup` (with `--header` first, its
//! header line). `benches/sitting.sh` runs it after every pair of frame renders.

use std::hint::black_box;
use std::time::Instant;

/// Work per round: ~0.2-0.4 s on one thread of the 2-vCPU VMs of docs/BENCHMARKS.md.
const LATENCY_STEPS: u64 = 200_000_000;
const THROUGHPUT_STEPS: u64 = 2_000_000_000;

#[derive(Clone, Copy)]
enum Kind {
    Latency,
    Throughput,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Latency => "latency",
            Kind::Throughput => "throughput",
        }
    }
    fn available(self) -> bool {
        match self {
            Kind::Latency => true,
            #[cfg(target_arch = "x86_64")]
            Kind::Throughput => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(not(target_arch = "x86_64"))]
            Kind::Throughput => false,
        }
    }
    /// `steps` steps of this kind's work; returns a value that depends on every step.
    fn run(self, steps: u64) -> f64 {
        match self {
            Kind::Latency => {
                let (m, c) = (black_box(1.000_000_1), black_box(1e-9));
                let mut x = 1.0f64;
                for _ in 0..steps {
                    x = x * m + c;
                }
                x
            }
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `available` found AVX2 and FMA before any round runs this kind.
            Kind::Throughput => unsafe { fma_chains(steps) },
            #[cfg(not(target_arch = "x86_64"))]
            Kind::Throughput => unreachable!("not available"),
        }
    }
}

/// Eight independent chains of 4-lane fused multiply-adds, `steps` in all.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_chains(steps: u64) -> f64 {
    use std::arch::x86_64::*;
    let mut a = [_mm256_set1_pd(1.0); 8];
    for (i, v) in a.iter_mut().enumerate() {
        *v = _mm256_set1_pd(1.0 + i as f64 * 1e-3);
    }
    let (m, c) = (_mm256_set1_pd(black_box(0.999_999_9)), _mm256_set1_pd(black_box(1e-9)));
    for _ in 0..steps / 8 {
        for v in a.iter_mut() {
            *v = _mm256_fmadd_pd(*v, m, c);
        }
    }
    let mut s = 0.0;
    for v in a {
        let mut lanes = [0.0f64; 4];
        // SAFETY: `lanes` holds four f64, the unaligned store's width.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), v) };
        s += lanes[0];
    }
    s
}

/// Wall milliseconds for `steps` of `kind` split evenly over `threads` threads.
fn timed(kind: Kind, steps: u64, threads: u64) -> f64 {
    let start = Instant::now();
    let sum: f64 = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(move || kind.run(steps / threads))).collect();
        handles.into_iter().map(|h| h.join().expect("a control thread panicked")).sum()
    });
    let ms = start.elapsed().as_secs_f64() * 1e3;
    black_box(sum);
    ms
}

fn main() {
    let mut rounds = 3u32;
    let mut header = false;
    for arg in std::env::args().skip(1) {
        match arg.as_str() {
            "--header" => header = true,
            "-h" | "--help" => {
                println!(
                    "usage: two_core_control [ROUNDS] [--header]   (CSV: kind,round,one_thread_ms,two_threads_ms,speedup)"
                );
                return;
            }
            n => match n.parse() {
                Ok(r) if (1..=1000).contains(&r) => rounds = r,
                _ => {
                    eprintln!("two_core_control: ROUNDS must be a whole number from 1 to 1000, not {n:?}");
                    std::process::exit(2);
                }
            },
        }
    }
    if header {
        println!("kind,round,one_thread_ms,two_threads_ms,speedup");
    }
    for kind in [Kind::Latency, Kind::Throughput] {
        if !kind.available() {
            eprintln!("two_core_control: {} skipped (this CPU lacks AVX2 or FMA)", kind.name());
            continue;
        }
        let steps = match kind {
            Kind::Latency => LATENCY_STEPS,
            Kind::Throughput => THROUGHPUT_STEPS,
        };
        for round in 1..=rounds {
            let one = timed(kind, steps, 1);
            let two = timed(kind, steps, 2);
            println!("{},{round},{one:.1},{two:.1},{:.3}", kind.name(), one / two);
        }
    }
}
