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

#[path = "shared/two_core_work.rs"]
mod two_core_work;

use two_core_work::{Kind, LATENCY_STEPS, THROUGHPUT_STEPS, timed};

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
