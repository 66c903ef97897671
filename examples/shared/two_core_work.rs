//! The machine's own two-core speedup on in-register arithmetic, the ceiling for any code's
//! speedup at that moment: the work of `examples/two_core_control.rs`, shared with
//! `examples/frame_speedup.rs`, which measures it beside every round of its frames.
//! No memory traffic, no allocation, no shared data.
//!
//! Two kinds of work, because a VM's two vCPUs may share a core's execution units:
//! - `latency`: one dependent chain of `x * m + c` a thread (few of a core's units busy);
//! - `throughput`: eight independent AVX2 fused multiply-add chains a thread, enough to keep a
//!   core's vector pipes full, as the renderer's AVX2 tiles try to (not available, and said so,
//!   on a CPU without AVX2 and FMA).

use std::hint::black_box;
use std::time::Instant;

/// Work per round: ~0.2-0.4 s on one thread of the 2-vCPU VMs of docs/BENCHMARKS.md.
pub const LATENCY_STEPS: u64 = 200_000_000;
pub const THROUGHPUT_STEPS: u64 = 2_000_000_000;

#[derive(Clone, Copy)]
pub enum Kind {
    Latency,
    Throughput,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Latency => "latency",
            Kind::Throughput => "throughput",
        }
    }
    pub fn available(self) -> bool {
        match self {
            Kind::Latency => true,
            #[cfg(target_arch = "x86_64")]
            Kind::Throughput => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(not(target_arch = "x86_64"))]
            Kind::Throughput => false,
        }
    }
    /// `steps` steps of this kind's work; returns a value that depends on every step.
    pub fn run(self, steps: u64) -> f64 {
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
pub fn timed(kind: Kind, steps: u64, threads: u64) -> f64 {
    let start = Instant::now();
    let sum: f64 = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(move || kind.run(steps / threads))).collect();
        handles.into_iter().map(|h| h.join().expect("a control thread panicked")).sum()
    });
    let ms = start.elapsed().as_secs_f64() * 1e3;
    black_box(sum);
    ms
}
