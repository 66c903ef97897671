//! `aureole study e8|e9`: the physical studies' outputs (records, summary, table, figures).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use datagen::SceneRange;
use renderer::methods::Method;
use renderer::schedule::Phase;
use renderer::stats::reduction_interval;
use renderer::study::{FrameRecord, StudyConfig};

use super::study::PhysicalArgs;
use crate::figures::{self, Series};

#[derive(Clone, Copy, PartialEq)]
pub enum Which {
    E8,
    E9,
}

/// (A, B, phase): "A vs B" reductions the paper reports.
fn comparisons(w: Which) -> Vec<(Method, Method, Phase)> {
    use Method::*;
    match w {
        Which::E8 => vec![
            (WorldCv, ScreenCv, Phase::Revisit),
            (WorldCv, RawImportance, Phase::Revisit),
            (ActiveWorldCv, WorldCv, Phase::HiddenChange),
            (WorldCv, ScreenCv, Phase::HiddenChange),
            (WorldCv, ConstantWorldCv, Phase::Revisit),
            (NeuralCv, RawImportance, Phase::Cold),
        ],
        Which::E9 => vec![
            (GuardedActive, ActiveWorldCv, Phase::HiddenChange),
            (GuardedActive, WorldCv, Phase::HiddenChange),
            (GuardedActive, RawImportance, Phase::HiddenChange),
            (GuardedActive, ScreenCv, Phase::HiddenChange),
        ],
    }
}

pub fn run(a: PhysicalArgs, w: Which) -> Result<()> {
    let (name, default_scenes, methods, seed) = match w {
        Which::E8 => ("e8", "100-107", Method::E8.to_vec(), "aureole/e8/sampling"),
        Which::E9 => ("e9", "300-307", Method::E9.to_vec(), "aureole/e9/sampling"),
    };
    let out = a.out.clone().unwrap_or_else(|| Path::new("studies").join(name));
    if out.join("records.csv").exists() && !a.force {
        bail!("{} already holds {name} results (pass --force to replace them)", out.display());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let scenes: SceneRange = a.scenes.as_deref().unwrap_or(default_scenes).parse()?;
    let ck = super::checkpoint(a.checkpoint.as_deref())?;
    let p_const: f64 = ck
        .metadata()
        .get("train_mean_visibility")
        .and_then(|v| v.parse().ok())
        .context("checkpoint lacks train_mean_visibility")?;
    let cfg = StudyConfig {
        name: name.into(),
        scenes: scenes.ids().collect(),
        replicates: a.replicates,
        methods: methods.clone(),
        sampling_seed: seed.into(),
        rays_per_receiver: 2,
        preview: Some((scenes.first, 0)),
    };
    let pb = super::progress((scenes.len() as u32 * a.replicates) as u64, name);
    let t0 = Instant::now();
    let res = renderer::study::run(&cfg, &ck, p_const, || pb.inc(1));
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();

    let mut csv = csv::Writer::from_writer(Vec::new());
    for r in &res.records {
        csv.serialize(r)?;
    }
    datagen::tensorfile::write_atomic(&out.join("records.csv"), &csv.into_inner()?, true)?;

    // method -> phase -> per-scene mean expected MSE
    let mut per_scene: BTreeMap<(Method, Phase), BTreeMap<u32, (f64, usize)>> = BTreeMap::new();
    for r in &res.records {
        let e = per_scene.entry((r.method, r.phase)).or_default().entry(r.scene).or_insert((0.0, 0));
        e.0 += r.expected_mse;
        e.1 += 1;
    }
    let means = |m: Method, p: Phase| -> Vec<f64> { per_scene[&(m, p)].values().map(|(s, n)| s / *n as f64).collect() };
    let overall = |m: Method, p: Phase| -> f64 {
        let v = means(m, p);
        v.iter().sum::<f64>() / v.len() as f64
    };

    let mut md = format!(
        "Expected linear-RGB MSE per method and phase (mean over receivers, channels, frames, {} replicates, scenes {}), prior {} (selected epoch {}).\n\n| method |",
        a.replicates,
        scenes,
        ck.metadata()["architecture"],
        ck.metadata().get("selected_epoch").map_or("?", |s| s)
    );
    for p in Phase::ALL {
        md += &format!(" {} |", p.name());
    }
    md += "\n|---|";
    md += &"---|".repeat(Phase::ALL.len());
    md += "\n";
    let mut table = serde_json::Map::new();
    for &m in &methods {
        md += &format!("| {} |", m.name());
        let mut row = serde_json::Map::new();
        for p in Phase::ALL {
            let v = overall(m, p);
            md += &format!(" {v:.6} |");
            row.insert(p.name().into(), v.into());
        }
        md += "\n";
        table.insert(m.name().into(), row.into());
    }
    md += "\n| comparison | expected MSE reduction | 95% scene-bootstrap interval |\n|---|---|---|\n";
    let mut reductions = Vec::new();
    for (x, y, p) in comparisons(w) {
        let (point, lo, hi) = reduction_interval(
            &means(x, p),
            &means(y, p),
            10_000,
            &format!("aureole/{name}/bootstrap/{}/{}/{}", x.name(), y.name(), p.name()),
        );
        md += &format!(
            "| {} vs {}, {} | {:.2}% | [{:.2}%, {:.2}%] |\n",
            x.name(),
            y.name(),
            p.name(),
            100.0 * point,
            100.0 * lo,
            100.0 * hi
        );
        reductions.push(
            serde_json::json!({"a": x.name(), "b": y.name(), "phase": p.name(), "reduction": point, "ci95": [lo, hi]}),
        );
    }
    let frames_per_method = res.batch_seconds.first().map_or(0, |b| b.2);
    let timing: Vec<_> = res
        .batch_seconds
        .iter()
        .map(|(m, s, n)| serde_json::json!({"method": m.name(), "mean_batch_us": 1e6 * s / *n as f64}))
        .collect();
    md += &format!(
        "\nPrior evaluation at scene preparation: {:.1} ms in all ({} scene-replicates). Mean online batch (320 receivers: freeze, draw, correct, commit; audit excluded) per method: {}. Wall time {wall:.1} s on 2 cores.\n",
        res.prior_seconds * 1e3,
        scenes.len() as u32 * a.replicates,
        res.batch_seconds
            .iter()
            .map(|(m, s, n)| format!("{} {:.0} us", m.name(), 1e6 * s / *n as f64))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let summary = serde_json::json!({
        "study": name, "scenes": scenes.to_string(), "replicates": a.replicates,
        "checkpoint_sha256": ck.metadata().get("content_sha256"), "p_const": p_const,
        "expected_mse": table, "reductions": reductions,
        "online_queries": res.records.iter().map(|r| r.queries).sum::<u64>(),
        "frame_method_records": res.records.len(),
        "timing": {"prior_seconds": res.prior_seconds, "batches_per_method": frames_per_method, "per_method": timing, "wall_seconds": wall},
    });
    datagen::tensorfile::write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
        true,
    )?;
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    print!("{md}");
    figures_for(&out, &res.records, &methods, &overall)?;
    previews(&out, &res.previews, &methods)?;
    let groups: Vec<&str> = Phase::ALL.iter().map(|p| p.name()).collect();
    let items: Vec<(&str, plotters::style::RGBColor)> =
        methods.iter().zip(PALETTE).map(|(m, c)| (m.name(), c)).collect();
    let values: Vec<Vec<figures::Estimate>> = Phase::ALL
        .iter()
        .map(|&p| {
            methods
                .iter()
                .map(|&m| {
                    let v = means(m, p);
                    let (mean, lo, hi) = renderer::stats::mean_interval(
                        &v,
                        10_000,
                        &format!("aureole/{name}/bootstrap/mean/{}/{}", m.name(), p.name()),
                    );
                    figures::Estimate { mean, lo, hi }
                })
                .collect()
        })
        .collect();
    figures::interval_panels(
        &out.join("mse-intervals.png"),
        &format!("{}: expected MSE per method and phase, 95% scene-bootstrap intervals", name.to_uppercase()),
        &groups,
        &items,
        &values,
        true,
    )?;
    println!(
        "wrote {}/{{records.csv, summary.json, table.md, mse-by-phase.png, mse-intervals.png, hidden-change.png, previews.png}}",
        out.display()
    );
    Ok(())
}

const PALETTE: [plotters::style::RGBColor; 8] = [
    figures::GREY,
    figures::PURPLE,
    figures::GREEN,
    figures::ORANGE,
    figures::BLUE,
    figures::RED,
    plotters::style::RGBColor(23, 190, 207),
    plotters::style::RGBColor(188, 189, 34),
];

fn figures_for(
    out: &Path,
    records: &[FrameRecord],
    methods: &[Method],
    overall: &dyn Fn(Method, Phase) -> f64,
) -> Result<()> {
    let series: Vec<Series> = methods
        .iter()
        .zip(PALETTE)
        .map(|(&m, color)| Series {
            name: m.name(),
            points: Phase::ALL.iter().enumerate().map(|(k, &p)| (k as f64, overall(m, p).log10())).collect(),
            color,
        })
        .collect();
    figures::line_chart(
        &out.join("mse-by-phase.png"),
        "Expected MSE by phase (0 cold, 1 warm, 2 revisit, 3 relight, 4 hidden change)",
        "phase",
        "log10 expected MSE",
        &series,
        None,
        true,
    )?;
    // Per-frame response around the unannounced change (Figure 10).
    let first_hidden = records.iter().filter(|r| r.phase == Phase::HiddenChange).map(|r| r.frame).min().unwrap_or(0);
    let series: Vec<Series> = methods
        .iter()
        .zip(PALETTE)
        .filter(|(m, _)| m.draws_rays())
        .map(|(&m, color)| {
            let mut by_frame: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
            for r in records.iter().filter(|r| r.method == m && r.frame + 4 >= first_hidden) {
                let e = by_frame.entry(r.frame).or_insert((0.0, 0));
                e.0 += r.expected_mse;
                e.1 += 1;
            }
            Series {
                name: m.name(),
                points: by_frame.iter().map(|(&f, &(s, n))| (f as f64 - first_hidden as f64, s / n as f64)).collect(),
                color,
            }
        })
        .collect();
    figures::line_chart(
        &out.join("hidden-change.png"),
        "Response to the unannounced geometry change (frame 0 = change)",
        "frames since the change",
        "expected MSE",
        &series,
        None,
        true,
    )?;
    Ok(())
}

/// Figure 8: the first scene's replicate-0 estimates, one column per preview frame, rows the
/// exact reference then each method in table order. Display clips negatives and applies the
/// sRGB curve; every metric is computed on the unclipped linear values.
fn previews(out: &Path, previews: &[renderer::study::Preview], methods: &[Method]) -> Result<()> {
    use datagen::image::{contact_sheet, from_grid};
    let (rows, cols) = (16, 20);
    let mut tiles = Vec::new();
    let frames = renderer::study::PREVIEW_FRAMES;
    let find = |m: Method, f: usize| previews.iter().find(|p| p.method == m && p.frame == f);
    for &f in &frames {
        let Some(any) = find(methods[0], f) else { return Ok(()) };
        tiles.push(from_grid(&any.reference, rows, cols, 6));
    }
    for &m in methods {
        for &f in &frames {
            let p = find(m, f).context("preview frame missing")?;
            tiles.push(from_grid(&p.estimates, rows, cols, 6));
        }
    }
    let sheet = contact_sheet(&tiles, frames.len(), 4);
    datagen::tensorfile::write_atomic(&out.join("previews.png"), &sheet.to_png()?, true)?;
    let mut legend = format!(
        "previews.png (Figure 8): columns are frames {frames:?} (last revisit, first and last hidden-change frame) of scene's replicate 0; rows top to bottom: exact reference"
    );
    for m in methods {
        legend += &format!(", {}", m.name());
    }
    legend += ". Display only: negatives clip to black, sRGB curve; metrics use unclipped linear RGB.\n";
    let mut md = std::fs::read_to_string(out.join("table.md"))?;
    md += &format!("\n{legend}");
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    Ok(())
}
