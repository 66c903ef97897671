//! The log-log figure of `benches/frames.sh` (docs/BENCHMARKS.md, issue 15 item 5): batch time
//! per frame against the frame's terms (receivers x emitters), one line per method and frame
//! (cold, warm), with the slope-1 line through the smallest guard frame for reference.
//!
//! ```bash
//! benches/frames.sh target/frames          # writes target/frames/scaling.csv
//! cargo run --release --example frames_figure -- target/frames/scaling.csv target/frames/scaling.png
//! ```

#[path = "../src/figures.rs"]
#[allow(dead_code)]
mod figures;

use anyhow::{Context, Result, bail};

#[derive(serde::Deserialize)]
struct Row {
    terms: u64,
    method: String,
    cold_ms: f64,
    warm_ms: f64,
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [csv_path, png_path] = args.as_slice() else {
        bail!("usage: frames_figure SCALING.csv OUT.png (benches/frames.sh writes the CSV)");
    };
    let rows: Vec<Row> = csv::Reader::from_path(csv_path)
        .with_context(|| format!("cannot read {csv_path}"))?
        .deserialize()
        .collect::<Result<_, _>>()
        .with_context(|| format!("{csv_path}: expected the columns benches/frames.sh writes"))?;
    if rows.is_empty() {
        bail!("{csv_path} has no rows");
    }
    let mut methods: Vec<&str> = Vec::new();
    for r in &rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let mut names = Vec::new();
    let mut points = Vec::new();
    for m in &methods {
        for (frame, pick) in [("cold", (|r: &Row| r.cold_ms) as fn(&Row) -> f64), ("warm", |r: &Row| r.warm_ms)] {
            names.push(format!("{m}, {frame} frame"));
            points.push(
                rows.iter()
                    .filter(|r| r.method == *m)
                    .map(|r| ((r.terms as f64).log10(), pick(r).log10()))
                    .collect::<Vec<_>>(),
            );
        }
    }
    // Linear scaling through the first row of the first method's cold frame.
    let (x0, y0) = points[0][0];
    let x1 = rows.iter().map(|r| (r.terms as f64).log10()).fold(f64::NEG_INFINITY, f64::max);
    names.push("linear in terms (slope 1)".into());
    points.push(vec![(x0, y0), (x1, y0 + (x1 - x0))]);
    let series: Vec<figures::Series> = names
        .iter()
        .zip(points)
        .enumerate()
        .map(|(k, (name, points))| figures::Series {
            name,
            points,
            color: if k + 1 == names.len() { figures::GREY } else { figures::colour(k) },
        })
        .collect();
    figures::line_chart(
        std::path::Path::new(png_path),
        "Frames of any size: online batch time against receivers x emitters",
        "log10 terms (receivers x 36 emitters)",
        "log10 batch ms per frame",
        &series,
        None,
        true,
    )?;
    println!("wrote {png_path}");
    Ok(())
}
