//! The two-core speedup of a scene's frames, measured inside one process (issue 15, item 5):
//! `aureole render`'s frames run on a two-thread pool, and one more state per method goes
//! through the same frames on a one-thread pool, its run before the render's on even frames and
//! after it on odd ones, so the two runs of a frame are seconds apart
//! (`renderer::render::time_thread_counts`). Methods: certificate elimination and the v2 guard,
//! budget 2, as `benches/frames.sh` renders them. Just before each frame's pair, the machine's
//! own two-core speedup on in-register AVX2 work (`examples/two_core_control.rs`'s `throughput`
//! kind, a fifth of its work: ~60 ms on one thread), so each frame's speedup has the ceiling the
//! machine gave in the same second beside it (the latency kind where the CPU lacks AVX2 and
//! FMA).
//!
//! ```bash
//! cargo run --release --example frame_speedup -- SCENE.toml [FRAMES] [--header]
//! ```
//!
//! Prints CSV: `receivers,method,frame,one_thread_ms,two_threads_ms,speedup,control_speedup`
//! (with `--header` first, its header line); FRAMES defaults to 4. `benches/sitting.sh` runs it
//! on each of frames.sh's grids after every pair of frame renders.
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
    const USAGE: &str = "usage: frame_speedup SCENE.toml [FRAMES] [--header]   (CSV: receivers,method,frame,one_thread_ms,two_threads_ms,speedup,control_speedup)";
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    let header = args.iter().any(|a| a == "--header");
    let rest: Vec<&String> = args.iter().filter(|a| *a != "--header").collect();
    let Some(path) = rest.first() else {
        bail!("{USAGE}");
    };
    // The render checks the count against its own limit (`render::MAX_FRAMES`).
    let frames = match rest.get(1) {
        None => 4,
        Some(s) => s.parse::<usize>().with_context(|| format!("FRAMES {s:?}: a whole number"))?,
    };
    if rest.len() > 2 {
        bail!("{USAGE}");
    }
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
    let [one, two] = [1, 2].map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build());
    let (one, two) = (one.context("a one-thread pool")?, two.context("a two-thread pool")?);
    let (kind, steps) = if Kind::Throughput.available() {
        (Kind::Throughput, THROUGHPUT_STEPS / 5)
    } else {
        (Kind::Latency, LATENCY_STEPS / 5)
    };
    eprintln!("frame_speedup: {path}, {frames} frames; the control is the {} kind", kind.name());
    // (method, frame) -> the machine's two-core speedup just before that frame's pair.
    let mut control: BTreeMap<(Method, usize), f64> = BTreeMap::new();
    let before_frame = |m: Method, frame: usize| {
        let (one, two) = (timed(kind, steps, 1), timed(kind, steps, 2));
        control.insert((m, frame), one / two);
    };
    let (render, timings) = time_thread_counts(&file.scene, &cfg, &prior, p_const, &one, &two, before_frame)?;
    let receivers = render.shown.ids.len();
    // (method's place, frame) -> (method, [one thread, two threads] in microseconds).
    let mut pairs: BTreeMap<(usize, usize), (Method, [f64; 2])> = BTreeMap::new();
    let order = |m: Method| cfg.methods.iter().position(|&x| x == m).expect("a rendered method");
    for t in &timings {
        let entry = pairs.entry((order(t.method), t.frame)).or_insert((t.method, [f64::NAN; 2]));
        entry.1[t.threads - 1] = t.batch_us;
    }
    if header {
        println!("receivers,method,frame,one_thread_ms,two_threads_ms,speedup,control_speedup");
    }
    for ((_, frame), (method, [one, two])) in pairs {
        let name = serde_json::to_value(method)?.as_str().map(str::to_owned).unwrap_or_default();
        let c = control.get(&(method, frame)).copied().unwrap_or(f64::NAN);
        println!("{receivers},{name},{frame},{:.3},{:.3},{:.3},{c:.3}", one / 1e3, two / 1e3, one / two);
    }
    Ok(())
}
