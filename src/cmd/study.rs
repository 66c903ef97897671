//! `aureole study …`: the paper's experiments as commands that write raw records, a summary,
//! a markdown table and figures.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use datagen::{Split, SplitPlan};
use train::TrainConfig;
use train::config::SelectionArm;

use super::train::run_into;
use crate::figures::{self, Marker, Series};

#[derive(clap::Subcommand)]
pub enum Study {
    /// E1 (paper §29.1-29.2, P8): atlas persistence after a 500-frame diversion.
    ///
    /// A 64 x 160 atlas seen through a 64 x 48 viewport, 1/8 of visible cells observed per frame
    /// (noise variance 0.0144), prior N(0.5, 0.09), lighting 0.72 then 1.18 on return, 24 visit +
    /// 500 diversion + 24 return frames, 24 noise seeds. Frame, screen (previous frame only),
    /// world (canonical memory) and versioned memories on shared masks and noise. Writes
    /// summary.json, records.csv, table.md, return-mse.png, revisit.png. About a second.
    E1(super::witness::AtlasArgs),
    /// E2 (paper §29.1-29.2): E1 with a hidden material change; stale vs versioned memory.
    ///
    /// The material of columns 0..80 changes to 1 - a at diversion frame 250, unseen by every
    /// method; the versioned memory receives the authoritative change event and resets those
    /// cells, the stale world does not. Same outputs as E1.
    E2(super::witness::AtlasArgs),
    /// E3 (paper §29.2, P5): known-model sample allocation, exact and Monte Carlo.
    E3(super::witness::WitnessArgs),
    /// E4 (paper §19.1, §29.2, P9): task-weighted rank-four transform coding.
    ///
    /// Eq. 25's predicted distortion vs 100,000 draws through the optimal code, against the
    /// W-blind code (leading eigenvectors of Σ) and 1,000 random orthonormal transforms, and the
    /// distortion against rank. Writes e4.json, by-rank.csv, table.md, distortion.png.
    E4(super::witness::WitnessArgs),
    /// E5 (paper §29.2, P3/P4): nuisance state, query synergy, double counting, the future bit.
    ///
    /// All exact. Writes e5.json, table.md, nuisance.csv, double-counting.csv, nuisance.png and
    /// double-counting.png.
    E5(super::witness::WitnessArgs),
    /// E6 (paper §15, §29.2): correlated weak signals, correct vs independence-assumed updates.
    ///
    /// Two weak signals of one scalar with correlated noise, assimilated jointly, as if
    /// independent, and by the §15 decorrelated sequential update; predicted vs 150,000-draw
    /// measured risk. Writes e6.json, risk.csv, table.md, risk.png.
    E6(super::witness::WitnessArgs),
    E7(E7Args),
    E8(super::physical::PhysicalArgs),
    E9(super::physical::PhysicalArgs),
    /// E10 (paper §29.7): certificates under announced known motion.
    ///
    /// 72 frames per scene on scenes 400-411: the E8 schedule up to relight, then 16 frames of
    /// smooth known motion (circular arcs, <= 0.02 per frame), a jump of every sphere by
    /// U(0.6, 1.0) (8 frames) and a return to the pre-jump positions (12 frames), all announced.
    /// Methods: raw importance, the v2 guard (guarded active), global reset, certificate iid,
    /// certificate elimination (global path ledger), constant-prior certificates, the unsafe
    /// elimination negative control, and certificate elimination with the per-sphere ledger,
    /// with the snapshot-distance rule, and with the (embedded) counterfactual head as the
    /// control of expired terms. The prior is re-evaluated for each frame's announced
    /// geometry (timed apart from batches). Every served-exact term is audited offline against
    /// the independent quadratic oracle (false accepts). The per-receiver budget is swept
    /// (--budgets, default 2,1,4,8; 2 is the protocol's and the tables') for the matched-time
    /// Pareto fronts. Writes records.csv, timings.csv, pareto.csv, summary.json, table.md and
    /// figures mse-intervals.png, known-motion.png (Figure 11), queries.png, pareto-time.png,
    /// pareto-queries.png, previews.png. About two minutes on 2 cores (one budget: 30 s).
    E10(super::physical::PhysicalArgs),
    E11(super::transfer::E11Args),
    /// The future-teacher head (paper §11, P3; PROTOCOL §5.1).
    ///
    /// Trains (or reuses, from --out; --retrain to force) a privileged teacher on exact future labels, a causal
    /// student distilled from the teacher's probabilities and a causal student trained on hard
    /// future labels, on motion sequences of the prior's splits (train 0-47, val 48-55), then
    /// scores constant, the prior at the stale geometry, both students and the teacher on the
    /// test scenes 56-63 per horizon (1, 2, 4, 8 frames). Writes the three checkpoints with
    /// their curves, table.md, table.csv, brier-by-horizon.png, and the renderer ablation ahead.csv
    /// (controls prepared at t, corrected by fresh rays at t + tau). About 4 minutes with training.
    Ft(HeadStudyArgs),
    /// The counterfactual head (paper §12, eq. 13; PROTOCOL §5.1).
    ///
    /// Trains (or reuses, from --out; --retrain to force) the head on snapshots of scenes 0-47
    /// (validation 48-55): the E11 anchor grid frozen at t = 0, queries from the fine grid at the
    /// E11 times along 4 affine branches per snapshot; inputs are the query's prior features and
    /// the nearest anchor's evidence (stored bit, clearance, endpoint displacement, motion). Scores
    /// it against the constant, the anchor's stored bit and the plain prior on test snapshots
    /// 56-63, then runs the budgeted E11 on scenes 600-607 (n = 1, 2, 4, 8 residual queries per
    /// receiver with the constant, the prior or the head as control). Writes the checkpoint,
    /// table.md, budgeted-e11.csv and budgeted-e11.png. About 2 minutes with training.
    Cf(HeadStudyArgs),
    /// Issue 14's ablation: neural vs constant prior on scenes with 1, 3, 10 and 30 spheres
    /// (the varied family's generator with the count fixed, test ids 56-63), for the shipped
    /// floor36 prior and the prior trained on the varied family (1-12 spheres): test Brier and
    /// the renderer's cold-frame expected MSE (certificate elimination at budget 2), with 95%
    /// scene-bootstrap intervals. Writes records.csv, summary.json, table.md, brier.png and
    /// mse.png to studies/sphere-counts. About 45 s on 2 cores.
    SphereCounts(super::sphere_counts::Args),
    Merge(MergeArgs),
}

#[derive(clap::Args)]
pub struct HeadStudyArgs {
    /// Output directory (default studies/ft or studies/cf).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The prior scored at stale geometry (default: the embedded prior).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Replace existing tables and figures.
    #[arg(long)]
    force: bool,
    /// Retrain the heads even if --out holds them (otherwise they are reused).
    #[arg(long)]
    retrain: bool,
}

pub fn run(s: Study) -> Result<()> {
    match s {
        Study::E7(a) => e7(a),
        Study::E8(a) => super::physical::run(a, renderer::studies::PhysicalStudy::E8),
        Study::E9(a) => super::physical::run(a, renderer::studies::PhysicalStudy::E9),
        Study::E10(a) => super::physical::run(a, renderer::studies::PhysicalStudy::E10),
        Study::E11(a) => super::transfer::run(a),
        Study::Merge(a) => super::physical::merge(&a.out, &a.shards, a.force),
        Study::SphereCounts(a) => super::sphere_counts::run_study(a),
        Study::E1(a) => super::witness::atlas(a, false),
        Study::E2(a) => super::witness::atlas(a, true),
        Study::E3(a) => super::witness::e3(a),
        Study::E4(a) => super::witness::e4(a),
        Study::E5(a) => super::witness::e5(a),
        Study::E6(a) => super::witness::e6(a),
        Study::Cf(a) => super::heads::study_cf(
            &a.out.clone().unwrap_or_else(|| "studies/cf".into()),
            a.force,
            a.retrain,
            &super::checkpoint(a.checkpoint.as_deref())?,
        ),
        Study::Ft(a) => super::heads::study(
            &a.out.clone().unwrap_or_else(|| "studies/ft".into()),
            a.force,
            a.retrain,
            &super::checkpoint(a.checkpoint.as_deref())?,
        ),
    }
}

/// Merge the shards of an E8, E9 or E10 run (`--shard i/n`) into the whole study.
///
/// Checks that the shard directories are one split of one run (same study, scenes, replicates,
/// budgets and prior; every index once), puts their records in the single run's order and
/// writes what the single run writes: records.csv (byte-identical), timings.csv, summary.json,
/// table.md and figures. Timing fields sum or pool the shards' own.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Output directory of the whole study.
    #[arg(long)]
    out: PathBuf,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
    /// The shard directories (any order).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

/// E7: train and select the prior (paper §29.4), then beyond the paper.
///
/// Runs, each a full `aureole train` run in its own subdirectory of --out (finished runs are
/// reused, interrupted ones resume): the paper protocol; the improved recipe (exact symmetry
/// augmentation, the shipped default); a data-scaling curve with the paper recipe on 48, 192
/// and 768 training scenes (ids 1000-1047, 1000-1191, 1000-1767, nested); and a width sweep of
/// the improved recipe with 8, 16, 48 and 96 hidden units per layer, recording test Brier,
/// parameter count and single-core inference throughput. Writes e7.csv (one row per run),
/// e7.json, e7.md and figures e7-curves.png, e7-scaling.png, e7-width.png. About 6 minutes on
/// 2 cores.
#[derive(clap::Args)]
pub struct E7Args {
    /// Output directory.
    #[arg(long, default_value = "studies/e7")]
    out: PathBuf,
    /// Retrain runs that already finished.
    #[arg(long)]
    force: bool,
    /// Only the paper and improved runs (skip scaling and width sweep).
    #[arg(long)]
    quick: bool,
}

#[derive(serde::Serialize)]
struct Row {
    run: String,
    /// Not a column: e7.csv's columns are what they were.
    #[serde(skip)]
    arm: SelectionArm,
    recipe: String,
    train_scenes: usize,
    train_ids: String,
    hidden: String,
    parameters: usize,
    selected_epoch: usize,
    epochs: usize,
    val_bce: f64,
    test_bce: f64,
    test_brier: f64,
    constant_test_bce: f64,
    constant_test_brier: f64,
    brier_reduction_vs_constant: f64,
    train_seconds: f64,
    /// Median single-thread evaluations per second of the test split through `infer`.
    infer_evals_per_second: f64,
}

/// Median evaluations/s of `ck` on `features` (one thread, 15 repetitions).
fn throughput(ck: &infer::Checkpoint, features: &[f64]) -> f64 {
    let rows = features.len() / datagen::scene::PRIOR_FEATURES;
    let mut out = vec![0.0f32; rows];
    let mut t: Vec<f64> = (0..15)
        .map(|_| {
            let t0 = Instant::now();
            ck.predict_into(features, &mut out);
            std::hint::black_box(&out);
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    rows as f64 / t[t.len() / 2]
}

fn e7(a: E7Args) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let test_ids = SplitPlan::default().range(Split::Test);
    let test = datagen::RayDataset::generate("test", test_ids, datagen::dataset::RAYS_PER_SCENE, || {})?;
    let plan = train::config::selection_plan(!a.quick);
    let mut rows = Vec::new();
    let mut curves = Vec::new();
    for (k, run) in plan.iter().enumerate() {
        let (name, cfg) = (run.name, &run.config);
        let dir = a.out.join(name);
        eprintln!("[{}/{}] {name}: {}", k + 1, plan.len(), cfg.command());
        let finished = dir.join("checkpoint.safetensors").exists() && !a.force;
        if !finished {
            run_into(cfg, test_ids, None, &dir, a.force, None, false)?;
        }
        rows.push(summarise(name, run.arm, cfg, &dir, &test)?);
        if run.arm == SelectionArm::Recipe {
            curves.push((name.to_string(), read_curve(&dir)?));
        }
    }
    write_outputs(&a.out, &rows, &curves)
}

fn read_curve(dir: &Path) -> Result<Vec<(f64, f64, bool)>> {
    Ok(super::train::read_curve(dir)?.iter().map(|r| (r.epoch as f64, r.val_bce, r.selected == 1)).collect())
}

fn summarise(name: &str, arm: SelectionArm, cfg: &TrainConfig, dir: &Path, test: &datagen::RayDataset) -> Result<Row> {
    let run = super::train::RunReport::read(dir)?;
    let ck = super::checkpoint(Some(&dir.join("checkpoint.safetensors")))?;
    let recipe = cfg.augment.describe();
    let (tb, cb) = (run.test.brier, run.test_constant.brier);
    Ok(Row {
        run: name.into(),
        arm,
        recipe: recipe.into(),
        train_scenes: cfg.train_ids.len(),
        train_ids: cfg.train_ids.to_string(),
        hidden: cfg.hidden.iter().map(|h| h.to_string()).collect::<Vec<_>>().join("-"),
        parameters: ck.parameters(),
        selected_epoch: run.selected_epoch,
        epochs: cfg.epochs,
        val_bce: run.validation.bce,
        test_bce: run.test.bce,
        test_brier: tb,
        constant_test_bce: run.test_constant.bce,
        constant_test_brier: cb,
        brier_reduction_vs_constant: 1.0 - tb / cb,
        train_seconds: run.train_seconds,
        infer_evals_per_second: throughput(&ck, &test.features),
    })
}

/// A run's name and its validation curve: (epoch, validation BCE, whether that epoch was selected).
type Curve = (String, Vec<(f64, f64, bool)>);

fn write_outputs(out: &Path, rows: &[Row], curves: &[Curve]) -> Result<()> {
    super::write_csv(&out.join("e7.csv"), rows)?;
    datagen::tensorfile::write_atomic(&out.join("e7.json"), serde_json::to_string_pretty(&rows)?.as_bytes(), true)?;

    let mut md = String::from(
        "| run | recipe | train scenes | hidden | params | selected epoch | test BCE | test Brier | constant Brier | Brier reduction | train s | infer evals/s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        md += &format!(
            "| {} | {} | {} ({}) | {} | {} | {} of {} | {:.4} | {:.4} | {:.4} | {:.1}% | {:.1} | {:.2e} |\n",
            r.run,
            r.recipe,
            r.train_scenes,
            r.train_ids,
            r.hidden,
            r.parameters,
            r.selected_epoch,
            r.epochs,
            r.test_bce,
            r.test_brier,
            r.constant_test_brier,
            100.0 * r.brier_reduction_vs_constant,
            r.train_seconds,
            r.infer_evals_per_second
        );
    }
    datagen::tensorfile::write_atomic(&out.join("e7.md"), md.as_bytes(), true)?;
    println!("{md}");

    let colors = [figures::BLUE, figures::ORANGE];
    let series: Vec<Series> = curves
        .iter()
        .zip(colors)
        .map(|((n, c), color)| Series { name: n, points: c.iter().map(|p| (p.0, p.1)).collect(), color })
        .collect();
    let sel = curves.iter().find(|c| c.0 == "paper").and_then(|c| c.1.iter().find(|p| p.2)).map(|p| p.0);
    figures::line_chart(
        &out.join("e7-curves.png"),
        "E7: validation BCE per epoch (paper protocol vs symmetry augmentation)",
        "epoch",
        "validation BCE (nats)",
        &series,
        sel.map(|x| Marker { x, label: "paper protocol: selected epoch" }),
        true,
    )?;
    let scale: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.arm == SelectionArm::DataScaling)
        .map(|r| ((r.train_scenes as f64).log2(), r.test_brier))
        .collect();
    if !scale.is_empty() {
        let constant = rows[0].constant_test_brier;
        figures::line_chart(
            &out.join("e7-scaling.png"),
            "E7: test Brier vs training scenes (paper recipe)",
            "log2(training scenes)",
            "test Brier",
            &[
                Series { name: "prior, paper recipe", points: scale.clone(), color: figures::BLUE },
                Series {
                    name: "constant predictor",
                    points: scale.iter().map(|p| (p.0, constant)).collect(),
                    color: figures::GREY,
                },
                Series {
                    name: "improved recipe, 48 scenes",
                    points: scale
                        .iter()
                        .map(|p| (p.0, rows.iter().find(|r| r.run == "improved").map_or(f64::NAN, |r| r.test_brier)))
                        .collect(),
                    color: figures::GREEN,
                },
            ],
            None,
            true,
        )?;
    }
    let mut width: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.arm == SelectionArm::Width || r.run == "improved")
        .map(|r| ((r.parameters as f64).log2(), r.test_brier))
        .collect();
    width.sort_by(|a, b| a.0.total_cmp(&b.0));
    if width.len() > 1 {
        figures::line_chart(
            &out.join("e7-width.png"),
            "E7: test Brier vs parameters (improved recipe, widths 8/16/48/96)",
            "log2(parameters)",
            "test Brier",
            &[Series { name: "improved recipe", points: width, color: figures::RED }],
            None,
            true,
        )?;
    }
    Ok(())
}
