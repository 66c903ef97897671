//! The matched-time front of a render (docs/BENCHMARKS.md, issue 15 item 5): for each method
//! and budget of an `aureole render --budget 1,2,4,...` directory, the mean expected MSE and
//! the median online batch time over the frames from `--from` on (default 1: the cold frame
//! excluded), as `pareto.csv`, a markdown table on stdout and `pareto.png` (log-log, one line
//! per method through its budgets).
//!
//! ```bash
//! benches/pareto.sh target/pareto      # renders benches/scenes/grid-256x256-motion.toml, then this
//! cargo run --release --example pareto_figure -- target/pareto [--from 1]
//! ```

#[path = "../src/figures.rs"]
#[allow(dead_code)]
mod figures;

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};

#[derive(serde::Deserialize)]
struct FrameRow {
    method: String,
    budget: usize,
    frame: usize,
    expected_mse: f64,
}

#[derive(serde::Deserialize)]
struct TimingRow {
    method: String,
    budget: usize,
    frame: usize,
    batch_us: f64,
}

#[derive(serde::Serialize)]
struct Point {
    method: String,
    budget: usize,
    frames: usize,
    mean_expected_mse: f64,
    median_batch_ms: f64,
}

fn read<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<Vec<T>> {
    csv::Reader::from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?
        .deserialize()
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: not the columns `aureole render` writes", path.display()))
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().context("usage: pareto_figure RENDER_DIR [--from FRAME]")?);
    let from: usize = match (args.next().as_deref(), args.next()) {
        (None, _) => 1,
        (Some("--from"), Some(f)) => f.parse().context("--from takes a frame index")?,
        _ => bail!("usage: pareto_figure RENDER_DIR [--from FRAME]"),
    };
    let frames: Vec<FrameRow> = read(&dir.join("frames.csv"))?;
    let timings: Vec<TimingRow> = read(&dir.join("timings.csv"))?;
    // (method order of the file, budget) -> (mse values, batch times)
    let mut order: Vec<String> = Vec::new();
    let mut cells: BTreeMap<(usize, usize), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    let index = |order: &mut Vec<String>, m: &str| match order.iter().position(|x| x == m) {
        Some(k) => k,
        None => {
            order.push(m.to_string());
            order.len() - 1
        }
    };
    for r in frames.iter().filter(|r| r.frame >= from) {
        let k = index(&mut order, &r.method);
        cells.entry((k, r.budget)).or_default().0.push(r.expected_mse);
    }
    for t in timings.iter().filter(|t| t.frame >= from) {
        let k = index(&mut order, &t.method);
        cells.entry((k, t.budget)).or_default().1.push(t.batch_us / 1e3);
    }
    if cells.is_empty() {
        bail!("{}: no frames from {from} on", dir.display());
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
    };
    let points: Vec<Point> = cells
        .into_iter()
        .map(|((k, budget), (mse, ms))| Point {
            method: order[k].clone(),
            budget,
            frames: mse.len(),
            mean_expected_mse: mse.iter().sum::<f64>() / mse.len() as f64,
            median_batch_ms: median(ms),
        })
        .collect();
    let mut csv = csv::Writer::from_path(dir.join("pareto.csv"))?;
    println!("| method | budget | frames | mean expected MSE | median batch ms |\n|---|---|---|---|---|");
    for p in &points {
        csv.serialize(p)?;
        println!(
            "| {} | {} | {} | {:.3e} | {:.2} |",
            p.method, p.budget, p.frames, p.mean_expected_mse, p.median_batch_ms
        );
    }
    csv.flush()?;
    let series: Vec<figures::Series> = order
        .iter()
        .enumerate()
        .map(|(k, m)| figures::Series {
            name: m,
            points: points
                .iter()
                .filter(|p| p.method == *m)
                .map(|p| (p.median_batch_ms.log10(), p.mean_expected_mse.max(1e-300).log10()))
                .collect(),
            color: figures::colour(k),
        })
        .collect();
    let png = dir.join("pareto.png");
    figures::line_chart(
        &png,
        "Matched time: expected MSE against batch time (each line: budgets 1, 2, 4, 8)",
        "log10 median batch ms per frame",
        "log10 mean expected MSE",
        &series,
        None,
        true,
    )?;
    eprintln!("wrote {} and {}", dir.join("pareto.csv").display(), png.display());
    Ok(())
}
