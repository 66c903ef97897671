//! The two-core speedup of a scene's frames, measured inside one process (issue 15, item 5):
//! beside `aureole render`'s frame loop, each of ROUNDS rounds renders every frame on a
//! one-thread pool and on a two-thread pool, each pool its own state through the frames, in
//! alternation (order reversed every other round), so the two runs of a round are seconds apart
//! (`renderer::render::time_thread_counts`). Methods: certificate elimination and the v2 guard,
//! budget 2, as `benches/frames.sh` renders them. Just before each round, the machine's own
//! two-core speedup on in-register AVX2 work (`examples/two_core_control.rs`'s `throughput`
//! kind, a fifth of its work: ~60 ms on one thread), so each round's frame speedup has the
//! ceiling the machine gave in the same second beside it (the latency kind where the CPU lacks
//! AVX2 and FMA).
//!
//! ```bash
//! cargo run --release --example frame_speedup -- SCENE.toml [FRAMES] [ROUNDS] [--header]
//! ```
//!
//! Prints CSV:
//! `receivers,method,frame,round,one_thread_ms,two_threads_ms,speedup,control_speedup,render_ms`
//! (with `--header` first, its header line; `render_ms`: the render's own batch of that frame,
//! on the global pool, all cores unless RAYON_NUM_THREADS says otherwise); FRAMES defaults to
//! 4, ROUNDS to 5. `benches/sitting.sh`
//! runs it on each of frames.sh's grids after the frame pairs.
//!
//! Why beside frames.sh's pairs of whole processes: those compare a frame with one rendered
//! minutes later by another process, and one process's frame varied by up to 2x from one run to
//! the next on the sittings' 2-vCPU VMs (docs/BENCHMARKS.md), more than the speedup measured.

#[path = "shared/two_core_work.rs"]
mod two_core_work;

use std::collections::BTreeMap;

use anyhow::{Context, bail};
use renderer::methods::Method;
use renderer::render::{RenderConfig, time_thread_counts};
use two_core_work::{Kind, LATENCY_STEPS, THROUGHPUT_STEPS, timed};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    const USAGE: &str = "usage: frame_speedup SCENE.toml [FRAMES] [ROUNDS] [--header]   (CSV: receivers,method,frame,round,one_thread_ms,two_threads_ms,speedup,control_speedup,render_ms)";
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    let header = args.iter().any(|a| a == "--header");
    let rest: Vec<&String> = args.iter().filter(|a| *a != "--header").collect();
    let Some(path) = rest.first() else {
        bail!("{USAGE}");
    };
    let number = |k: usize, default: usize, what: &str| -> anyhow::Result<usize> {
        let n = rest.get(k).map_or(Ok(default), |s| s.parse::<usize>().with_context(|| format!("{what} {s:?}")))?;
        // Each round holds two more states of the method (~0.6 GB each at 1,048,576 receivers).
        if !(1..=100).contains(&n) {
            bail!("{what} must be from 1 to 100, not {n}");
        }
        Ok(n)
    };
    let (frames, rounds) = (number(1, 4, "FRAMES")?, number(2, 5, "ROUNDS")?);
    let file = datagen::scenefile::load(std::path::Path::new(path.as_str()))?;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors"))?;
    let p_const = prior.train_mean_visibility()?;
    let cfg = RenderConfig {
        methods: vec![Method::CertificateElimination, Method::GuardedActive],
        budget: 2,
        frames,
        schedule: file.schedule.map(std::sync::Arc::new),
        sampling_seed: "aureole/render".into(),
        counterfactual: None,
    };
    let pools = [1, 2]
        .map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().context("a thread pool"))
        .into_iter()
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (kind, steps) = if Kind::Throughput.available() {
        (Kind::Throughput, THROUGHPUT_STEPS / 5)
    } else {
        (Kind::Latency, LATENCY_STEPS / 5)
    };
    eprintln!("frame_speedup: {path}, {frames} frames, {rounds} rounds; the control is the {} kind", kind.name());
    // (method, frame, round) -> the machine's two-core speedup just before that round.
    let mut control: BTreeMap<(Method, usize, usize), f64> = BTreeMap::new();
    let before_round = |m: Method, frame: usize, round: usize| {
        let (one, two) = (timed(kind, steps, 1), timed(kind, steps, 2));
        control.insert((m, frame, round), one / two);
    };
    let (render, timings) = time_thread_counts(&file.scene, &cfg, &prior, p_const, &pools, rounds, before_round)?;
    let receivers = render.shown.ids.len();
    // (method, frame, round) -> [one thread, two threads], in microseconds.
    let mut pairs: BTreeMap<(usize, usize, usize), (Method, [f64; 2])> = BTreeMap::new();
    let order = |m: Method| cfg.methods.iter().position(|&x| x == m).expect("a rendered method");
    for t in &timings {
        let entry = pairs.entry((order(t.method), t.frame, t.round)).or_insert((t.method, [f64::NAN; 2]));
        entry.1[t.threads - 1] = t.batch_us;
    }
    if header {
        println!("receivers,method,frame,round,one_thread_ms,two_threads_ms,speedup,control_speedup,render_ms");
    }
    for ((_, frame, round), (method, [one, two])) in pairs {
        let name = serde_json::to_value(method)?.as_str().map(str::to_owned).unwrap_or_default();
        let own = render.methods.iter().find(|r| r.method == method).and_then(|r| r.timings.get(frame));
        let own_ms = own.map_or(f64::NAN, |t| t.batch_us / 1e3);
        let c = control.get(&(method, frame, round)).copied().unwrap_or(f64::NAN);
        println!(
            "{receivers},{name},{frame},{round},{:.3},{:.3},{:.3},{c:.3},{own_ms:.3}",
            one / 1e3,
            two / 1e3,
            one / two
        );
    }
    Ok(())
}
