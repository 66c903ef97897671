//! `aureole study e11`: one frozen anchor state serving the fine grid, known times and three
//! appearance readouts (paper §29.8).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use datagen::SceneRange;
use renderer::certificate::Rule;
use renderer::transfer::{FRESH_QUERIES_PER_SCENE, PREVIEW_TIMES, Readout, RuleSummary, TIMES, TransferRecord};

use crate::figures::{self, Series};

/// E11 (paper §29.8): one frozen state for spatial, temporal and appearance queries.
///
/// Scenes 600-607. A 16 x 32 anchor grid (rows 0, 2, ..., 30; columns 0, 2, ..., 62) is traced
/// completely at t = 0 (512 x 36 queries per scene) and frozen. The 32 x 64 grid is queried at
/// t = 0, 0.25, 0.5, 0.75, 1 along announced affine sphere paths (|w| ~ U(0.05, 0.2)): a term
/// takes its nearest anchor's fact iff C3 certifies it for the endpoint displacement plus the
/// geometry motion, else it is traced. Each visibility field serves three readouts (base,
/// relit, irradiance). Run for the paper's global path ledger and for our per-sphere and
/// snapshot rules. Reports initialisation and residual queries, savings against fresh shared
/// visibility (2,048 x 36 x 5 per scene) with and without initialisation, max |output -
/// independent reference| (quadratic oracle) and false accepted certificates. Writes
/// records.csv, summary.json, table.md, queries.png and total.png (Figure 12) and
/// readouts.png (Figure 13). A few seconds.
#[derive(clap::Args)]
pub struct E11Args {
    /// Output directory.
    #[arg(long, default_value = "studies/e11")]
    out: PathBuf,
    /// Scene ids.
    #[arg(long, default_value_t = renderer::transfer::STUDY_SCENES)]
    scenes: SceneRange,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
}

pub fn run(a: E11Args) -> Result<()> {
    if a.out.join("records.csv").exists() && !a.force {
        bail!("{} already holds e11 results (pass --force to replace them)", a.out.display());
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let scenes = a.scenes;
    let ids: Vec<u32> = scenes.ids().collect();
    let pb = super::progress(ids.len() as u64, "e11");
    let t0 = Instant::now();
    let res = renderer::transfer::run(&ids, &Rule::ALL, &PREVIEW_TIMES, || pb.inc(1));
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();

    super::write_csv(&a.out.join("records.csv"), &res.records)?;

    let fresh = FRESH_QUERIES_PER_SCENE * ids.len() as u64;
    let mut md = format!(
        "E11: scenes {scenes}; anchors 16 x 32 traced at t = 0 and frozen; fine grid 32 x 64 at t = {TIMES:?}; 3 readouts per field. Fresh shared visibility would trace {fresh} terms.\n\n| rule | init queries | residual queries | total | savings incl. init | savings after init | transferred terms | false accepts (quadratic / engine) | max abs output diff |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut rows = serde_json::Map::new();
    for rule in Rule::ALL {
        let s = RuleSummary::of(&res.records, rule, ids.len());
        md += &format!(
            "| {} | {} | {} | {} | {:.2}% | {:.2}% | {} | {} / {} | {:e} |\n",
            rule.name(),
            s.init_queries,
            s.residual_queries,
            s.total_queries,
            100.0 * s.savings_including_init,
            100.0 * s.savings_after_init,
            s.transferred_terms,
            s.false_accepts,
            s.false_accepts_engine,
            s.max_abs_output_diff
        );
        // A JSON object, keys sorted as serde_json's map sorts them (the shipped bytes).
        rows.insert(rule.name().into(), serde_json::to_value(&s)?);
    }
    md += "\nResidual queries per time (all scenes):\n\n| rule |";
    for t in TIMES {
        md += &format!(" t = {t} |");
    }
    md += "\n|---|";
    md += &"---|".repeat(TIMES.len());
    md += "\n";
    for rule in Rule::ALL {
        md += &format!("| {} |", rule.name());
        for t in TIMES {
            md += &format!(" {} |", RuleSummary::residual_at(&res.records, rule, t));
        }
        md += "\n";
    }
    md += &format!("\nWall time {wall:.1} s on {} threads (audits included).\n", rayon::current_num_threads());
    let summary = serde_json::json!({"study": "e11", "scenes": scenes.to_string(), "times": TIMES,
        "fresh_shared_queries": fresh, "rules": rows, "wall_seconds": wall});
    datagen::tensorfile::write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
        true,
    )?;
    md += "\nFigures: queries.png (residual queries per time and rule, fresh visibility for scale), total.png (cumulative queries including initialisation), readouts.png (first scene, global-ledger rule: rows base, relit, irradiance; columns t = 0, 0.5, 1).\n";
    datagen::tensorfile::write_atomic(&a.out.join("table.md"), md.as_bytes(), true)?;
    print!("{md}");
    figures_for(&a.out, &res.records, ids.len() as u64)?;
    readouts(&a.out, &res.previews)?;
    println!("wrote {}/ (records.csv, summary.json, table.md, queries.png, total.png, readouts.png)", a.out.display());
    Ok(())
}

fn figures_for(out: &Path, records: &[TransferRecord], scenes: u64) -> Result<()> {
    let colours = [figures::BLUE, figures::ORANGE, figures::GREEN];
    let per_time = FRESH_QUERIES_PER_SCENE / TIMES.len() as u64 * scenes;
    let residual = |rule: Rule, t: f64| RuleSummary::residual_at(records, rule, t) as f64;
    let mut series: Vec<Series> = Rule::ALL
        .iter()
        .zip(colours)
        .map(|(&rule, color)| Series {
            name: rule.name(),
            points: TIMES.iter().map(|&t| (t, residual(rule, t))).collect(),
            color,
        })
        .collect();
    series.push(Series {
        name: "fresh shared visibility",
        points: TIMES.iter().map(|&t| (t, per_time as f64)).collect(),
        color: figures::GREY,
    });
    figures::line_chart(
        &out.join("queries.png"),
        "E11 (Figure 12, left): residual queries per known time",
        "time t along the affine path",
        "queries (all scenes)",
        &series,
        None,
        true,
    )?;
    let init = |rule: Rule| RuleSummary::of(records, rule, scenes as usize).init_queries as f64;
    let mut series: Vec<Series> = Rule::ALL
        .iter()
        .zip(colours)
        .map(|(&rule, color)| {
            let mut acc = init(rule);
            Series {
                name: rule.name(),
                points: TIMES
                    .iter()
                    .map(|&t| {
                        acc += residual(rule, t);
                        (t, acc)
                    })
                    .collect(),
                color,
            }
        })
        .collect();
    series.push(Series {
        name: "fresh shared visibility",
        points: TIMES.iter().enumerate().map(|(k, &t)| (t, ((k + 1) as u64 * per_time) as f64)).collect(),
        color: figures::GREY,
    });
    figures::line_chart(
        &out.join("total.png"),
        "E11 (Figure 12, right): cumulative queries including initialisation",
        "time t along the affine path",
        "cumulative queries (all scenes)",
        &series,
        None,
        true,
    )
}

/// Figure 13: rows are the readouts, columns the preview times (display: sRGB, clipped).
fn readouts(out: &Path, previews: &[renderer::transfer::TransferPreview]) -> Result<()> {
    use datagen::image::from_grid;
    let mut tiles = Vec::new();
    for r in Readout::ALL {
        for t in PREVIEW_TIMES {
            let p = previews.iter().find(|p| p.readout == r && p.time == t).context("preview missing")?;
            // Irradiance is ~3x brighter than radiance: scale it for display only.
            let scale = if r == Readout::Irradiance { 0.35 } else { 1.0 };
            let img: Vec<renderer::Rgb> = p.image.iter().map(|c| c.map(|x| x * scale)).collect();
            tiles.push(from_grid(&img, datagen::scene::ROWS, datagen::scene::COLS, 4));
        }
    }
    let columns: Vec<String> = PREVIEW_TIMES.iter().map(|t| format!("t = {t}")).collect();
    let rows: Vec<String> = Readout::ALL
        .iter()
        .map(|&r| if r == Readout::Irradiance { format!("{} (x0.35)", r.name()) } else { r.name().to_string() })
        .collect();
    crate::figures::labelled_sheet(
        &out.join("readouts.png"),
        "E11 (Figure 13): the three readouts of the first scene from one frozen state",
        &columns,
        &rows,
        &tiles,
    )?;
    Ok(())
}
