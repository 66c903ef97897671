//! `aureole study sphere-counts`: the neural-vs-constant prior ablation over sphere counts
//! (`renderer::sphere_counts` runs and summarises it; this writes the files).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use datagen::{SceneRange, Split, SplitPlan};
use renderer::sphere_counts::{BUDGET, COUNTS, Record, Row, run, summarise};

use crate::figures;

#[derive(clap::Args)]
pub struct Args {
    /// Output directory (default studies/sphere-counts).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Score this prior (labelled by its file stem) instead of the two shipped ones.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Replace existing results.
    #[arg(long)]
    force: bool,
}

pub fn run_study(a: Args) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| "studies/sphere-counts".into());
    if out.join("records.csv").exists() && !a.force {
        bail!("{} already holds sphere-count results (pass --force to replace them)", out.display());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let priors: Vec<(String, infer::Checkpoint)> = match &a.checkpoint {
        Some(p) => {
            let label = p.file_stem().map_or("custom".into(), |s| s.to_string_lossy().into_owned());
            vec![(label, super::checkpoint(Some(p))?)]
        }
        None => {
            vec![("floor36".into(), crate::embedded::prior()?), ("varied".into(), crate::embedded::varied_prior()?)]
        }
    };
    let scenes: SceneRange = SplitPlan::default().range(Split::Test);
    let t0 = Instant::now();
    let pb = super::progress((priors.len() * COUNTS.len()) as u64 * scenes.len() as u64, "scenes");
    let mut records: Vec<Record> = Vec::new();
    for (label, ck) in &priors {
        let p_const = ck.train_mean_visibility()?;
        records.extend(run(label, ck, p_const, scenes, &COUNTS, || pb.inc(1))?);
    }
    pb.finish_and_clear();
    let rows = summarise(&records);
    super::write_csv(&out.join("records.csv"), &records)?;
    datagen::tensorfile::write_atomic(
        &out.join("summary.json"),
        (serde_json::to_string_pretty(&serde_json::to_value(&rows)?)? + "\n").as_bytes(),
        true,
    )?;
    let md = table(&rows, scenes, &priors);
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    print!("{md}");
    figure(&out, &rows, &priors)?;
    println!(
        "wrote {}/ (records.csv, summary.json, table.md, figures) in {:.1} s",
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn pct(i: &renderer::stats::Interval) -> String {
    format!("{:.1}% [{:.1}%, {:.1}%]", 100.0 * i.point, 100.0 * i.lo, 100.0 * i.hi)
}

fn table(rows: &[Row], scenes: SceneRange, priors: &[(String, infer::Checkpoint)]) -> String {
    let mut md = format!(
        "Neural vs constant prior by sphere count: varied-family scenes with the count fixed, test ids {scenes} ({} scenes per count), {} labelled rays per scene; renderer: certificate elimination's cold frame at budget {BUDGET}, neural prior vs constant (`constant_prior_certificates`). Intervals: 95% scene bootstrap.\n\nPriors: {}.\n\n",
        scenes.len(),
        datagen::dataset::RAYS_PER_SCENE,
        priors
            .iter()
            .map(|(l, ck)| format!(
                "`{l}` (trained on {} scenes {}, content sha256 {}...)",
                ck.metadata().get("family").map_or("?", |s| s),
                ck.metadata().get("train_scene_ids").map_or("?", |s| s),
                &ck.content_sha256()[..12]
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    md += "| prior | spheres | Brier neural | Brier constant | Brier reduction | E[MSE] neural | E[MSE] constant | MSE reduction |\n|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        md += &format!(
            "| {} | {} | {:.4} [{:.4}, {:.4}] | {:.4} | {} | {:.3e} | {:.3e} | {} |\n",
            r.prior,
            r.spheres,
            r.brier_neural.point,
            r.brier_neural.lo,
            r.brier_neural.hi,
            r.brier_constant.point,
            pct(&r.brier_reduction),
            r.mse_neural.point,
            r.mse_constant.point,
            pct(&r.mse_reduction)
        );
    }
    md
}

fn figure(out: &std::path::Path, rows: &[Row], priors: &[(String, infer::Checkpoint)]) -> Result<()> {
    let groups: Vec<String> = COUNTS.iter().map(|n| format!("{n} sphere{}", if *n == 1 { "" } else { "s" })).collect();
    let groups: Vec<&str> = groups.iter().map(String::as_str).collect();
    let names: Vec<String> = priors.iter().flat_map(|(l, _)| [format!("{l} prior"), format!("{l} constant")]).collect();
    let items: Vec<(&str, plotters::style::RGBColor)> =
        names.iter().enumerate().map(|(k, n)| (n.as_str(), figures::colour(k))).collect();
    for (file, what, neural, constant) in [
        (
            "brier.png",
            "log10 test Brier",
            (|r: &Row| r.brier_neural) as fn(&Row) -> _,
            (|r: &Row| r.brier_constant) as fn(&Row) -> _,
        ),
        ("mse.png", "log10 expected MSE", |r: &Row| r.mse_neural, |r: &Row| r.mse_constant),
    ] {
        let values: Vec<Vec<figures::Estimate>> = COUNTS
            .iter()
            .map(|&n| {
                priors
                    .iter()
                    .flat_map(|(l, _)| {
                        let r = rows.iter().find(|r| r.prior == *l && r.spheres == n).expect("every pair");
                        [neural(r), constant(r)].map(|i| figures::Estimate { mean: i.point, lo: i.lo, hi: i.hi })
                    })
                    .collect()
            })
            .collect();
        figures::interval_panels(
            &out.join(file),
            &format!("Neural vs constant prior by sphere count ({what}), 95% scene-bootstrap intervals"),
            what,
            &groups,
            &items,
            &values,
            true,
        )?;
    }
    Ok(())
}
