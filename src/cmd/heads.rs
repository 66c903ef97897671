//! The extra heads of PROTOCOL §5.1: the future-teacher head and its causal students (paper
//! §11, P3; `aureole train --head future-teacher`, `aureole study ft`) and the counterfactual
//! head (eq. 13; `aureole train --head counterfactual`, `aureole study cf`).
//!
//! The heads' definitions and fits are `train::heads`; here they are loaded or saved, scored on
//! the test split, used as renderer controls, and formatted (tables, CSV, figures).

use std::path::Path;

use anyhow::{Context, Result, bail};
use datagen::motion::{CAUSAL_FEATURES, HeadRows, PRIVILEGED_FEATURES};
use infer::Checkpoint;
use renderer::ahead::{AheadArm, AheadNetworks, FRAMES_T};
use train::head_scores::{FutureNetworks, FuturePredictor, score_counterfactual_predictors, score_future_predictors};
use train::heads::{COUNTERFACTUAL_FILE, FutureHead, TEST, TRAIN, VAL};

use crate::figures::{self, Series};

/// A fitted head's selected epoch and training seconds, read back from a run directory.
fn load_head(path: &Path, head: infer::Head, width: usize) -> Result<(Checkpoint, usize)> {
    let ck = Checkpoint::load(path)?.expect_head(path, head, width)?;
    let e = ck.selected_epoch().with_context(|| format!("{}: no selected_epoch", path.display()))?;
    Ok((ck, e))
}

/// Save a fitted head and its curve beside it, and say what was chosen.
fn save_head(run: &train::RunOutcome, path: &Path, quiet: bool) -> Result<()> {
    run.checkpoint.save(path, true)?;
    super::write_csv(&path.with_extension("curve.csv"), &run.curve)?;
    if !quiet {
        eprintln!(
            "{}: epoch {} of {} selected, validation BCE {:.4}, {:.1} s",
            path.display(),
            run.selected_epoch,
            run.curve.len(),
            run.curve[run.selected_epoch - 1].val_bce,
            run.train_seconds
        );
    }
    Ok(())
}

/// Train (or load, when `out` already holds them and not `retrain`) the teacher and both
/// students (`train::heads::train_future_heads`); returns them with their selected epochs and
/// training seconds.
pub fn train_future(out: &Path, retrain: bool, quiet: bool) -> Result<[(Checkpoint, usize, f64); 3]> {
    let paths = FutureHead::ALL.map(|h| out.join(h.file()));
    if paths.iter().all(|p| p.exists()) && !retrain {
        let load = |h: FutureHead, p: &Path| -> Result<(Checkpoint, usize, f64)> {
            let (ck, e) = load_head(p, h.head(), h.feature_names().len())?;
            // Training time is not part of the checkpoint bytes; it is in the curve beside it.
            let mut secs = 0.0;
            for r in csv::Reader::from_path(p.with_extension("curve.csv"))?.deserialize::<train::EpochRecord>() {
                secs += r?.seconds;
            }
            Ok((ck, e, secs))
        };
        let [a, b, c] = FutureHead::ALL;
        return Ok([load(a, &paths[0])?, load(b, &paths[1])?, load(c, &paths[2])?]);
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    if !quiet {
        eprintln!("future-teacher: generating motion sequences and rows (train {TRAIN}, val {VAL})");
    }
    let pb = super::progress(3, "heads");
    if quiet {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut started = 0;
    let runs = train::heads::train_future_heads(|_| {
        pb.set_position(started);
        started += 1;
    })?;
    pb.finish_and_clear();
    let mut done = Vec::new();
    for (run, path) in runs.into_iter().zip(&paths) {
        save_head(&run, path, quiet)?;
        done.push((run.checkpoint, run.selected_epoch, run.train_seconds));
    }
    done.try_into().map_err(|_| anyhow::anyhow!("three runs"))
}

/// Renderer use: controls for frame t + tau prepared at t, corrected by 2 fresh rays per
/// receiver at t + tau (`renderer::ahead`); the table of its summary.
fn ahead_ablation(out: &Path, nets: &AheadNetworks<'_>, p_const: f64) -> Result<String> {
    let scenes: Vec<u32> = TEST.ids().collect();
    let sources = AheadArm::ALL.map(|a| (a, a.source(nets)));
    let recs = renderer::ahead::run(&scenes, &sources, p_const, renderer::ahead::DRAWS)?;
    super::write_csv(&out.join("ahead.csv"), &recs)?;
    let mut md = format!(
        "\n### Renderer use: controls prepared at t for frame t + tau, corrected by {} fresh rays per receiver at t + tau\n\nExact expected MSE of R1 (q ∝ lum(b), equal queries), {} receivers, t in {FRAMES_T:?}, test scenes {TEST}; `ahead.csv`. Reductions are 95% scene-bootstrap intervals ({} resamples).\n\n| horizon | constant | stale prior | hard student | distilled student | teacher (reference) | distilled vs stale prior | distilled vs constant | distilled vs hard |\n|---|---|---|---|---|---|---|---|---|\n",
        renderer::ahead::DRAWS,
        renderer::studies::VIEWPORT_RECEIVERS,
        crate::report::thousands(renderer::stats::RESAMPLES as i64),
    );
    for row in renderer::ahead::summarise(&scenes, &recs) {
        md += &format!("| {} |", row.horizon);
        for (_, m) in &row.mean {
            md += &format!(" {m:.6} |");
        }
        md += &reduction_cells(&row.reductions);
        md += "\n";
    }
    Ok(md)
}

/// `aureole study ft`: train (or reuse) the heads in --out, then score every predictor per
/// horizon on the test scenes.
pub fn study(out: &Path, force: bool, retrain: bool, prior: &Checkpoint) -> Result<()> {
    if out.join("table.md").exists() && !force {
        bail!("{} already holds ft results (pass --force to replace them)", out.display());
    }
    let [(teacher, te, ts), (distilled, de, ds), (hard, he, hs)] = train_future(out, retrain, false)?;
    let test = HeadRows::generate(TEST);
    let p_const = train::heads::future_mean_visibility(&HeadRows::generate(TRAIN));
    let nets = FutureNetworks { prior, teacher: &teacher, distilled_student: &distilled, hard_student: &hard };
    let rows = score_future_predictors(&test, p_const, &nets);
    let mut md = format!(
        "Future-teacher head (PROTOCOL §5.1): test scenes {TEST}, {} rows ({} causal features, {} privileged). Selected epochs: teacher {te}, distilled {de}, hard {he} (of 40; training {:.1} s, {:.1} s, {:.1} s). Constant = training mean future visibility {p_const:.4}.\n\n| horizon | predictor | rows | Brier | BCE |\n|---|---|---|---|---|\n",
        test.rows(),
        CAUSAL_FEATURES,
        PRIVILEGED_FEATURES,
        ts,
        ds,
        hs
    );
    for r in &rows {
        md += &format!("| {} | {} | {} | {:.5} | {:.5} |\n", r.horizon, r.predictor.key(), r.rows, r.brier, r.bce);
    }
    super::write_csv(&out.join("table.csv"), &rows)?;
    let ahead = AheadNetworks { prior, hard_student: &hard, distilled_student: &distilled, teacher: &teacher };
    md += &ahead_ablation(out, &ahead, p_const)?;
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    let colour = |p: FuturePredictor| match p {
        FuturePredictor::Constant => figures::GREY,
        FuturePredictor::StalePrior => figures::PURPLE,
        FuturePredictor::HardStudent => figures::ORANGE,
        FuturePredictor::DistilledStudent => figures::BLUE,
        FuturePredictor::Teacher => figures::GREEN,
    };
    let series: Vec<Series> = FuturePredictor::ALL
        .iter()
        .map(|&p| Series {
            name: p.key(),
            points: rows.iter().filter(|r| r.predictor == p).map(|r| ((r.horizon as f64).log2(), r.brier)).collect(),
            color: colour(p),
        })
        .collect();
    figures::line_chart(
        &out.join("brier-by-horizon.png"),
        "Future visibility: test Brier per horizon (log2 tau: 0 = 1 frame, 3 = 8 frames)",
        "log2 horizon (frames)",
        "test Brier",
        &series,
        None,
        true,
    )?;
    print!("{md}");
    println!("wrote {}/ (checkpoints, curves, table.md, table.csv, brier-by-horizon.png)", out.display());
    Ok(())
}

/// Train (or load, unless `retrain`) the counterfactual head (PROTOCOL §5.1, eq. 13) into `out`.
pub fn train_counterfactual(out: &Path, retrain: bool, quiet: bool) -> Result<(Checkpoint, usize)> {
    use datagen::counterfactual::{BRANCHES, cf_names};
    let path = out.join(COUNTERFACTUAL_FILE);
    if path.exists() && !retrain {
        return load_head(&path, infer::Head::Counterfactual, cf_names().len());
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    if !quiet {
        eprintln!("counterfactual: snapshots of scenes {TRAIN} (train) and {VAL} (val), {BRANCHES} branches each");
    }
    let run = train::heads::train_counterfactual_head()?;
    save_head(&run, &path, quiet)?;
    Ok((run.checkpoint, run.selected_epoch))
}

/// `aureole study cf`: the counterfactual head against the plain prior, the nearest anchor's
/// stored bit and the constant on test snapshots, then the budgeted E11 (E11's scenes).
pub fn study_cf(out: &Path, force: bool, retrain: bool, prior: &Checkpoint) -> Result<()> {
    use datagen::counterfactual::{BRANCHES, CfRows};
    use renderer::transfer::{BUDGETS, BudgetArm, STUDY_SCENES, budgeted, summarise_budgeted};
    if out.join("table.md").exists() && !force {
        bail!("{} already holds cf results (pass --force to replace them)", out.display());
    }
    let (cf, epoch) = train_counterfactual(out, retrain, false)?;
    let test = CfRows::generate(TEST);
    let p_const = train::heads::counterfactual_mean_visibility(&CfRows::generate(TRAIN));
    let mut md = format!(
        "Counterfactual head (PROTOCOL §5.1, eq. 13): test snapshots {TEST}, {} queries over {BRANCHES} branches each, selected epoch {epoch} of 40.\n\n| predictor | Brier | BCE | accuracy |\n|---|---|---|---|\n",
        test.label.len()
    );
    for (p, s) in score_counterfactual_predictors(&test, p_const, prior, &cf) {
        md += &format!("| {} | {:.5} | {:.5} | {:.4} |\n", p.key(), s.brier, s.bce, s.accuracy);
    }
    let scenes: Vec<u32> = STUDY_SCENES.ids().collect();
    let sources = BudgetArm::ALL.map(|a| (a, a.source(prior, &cf)));
    let recs = budgeted(&scenes, &sources, p_const, &BUDGETS)?;
    super::write_csv(&out.join("budgeted-e11.csv"), &recs)?;
    let init = renderer::transfer::INIT_QUERIES_PER_SCENE * scenes.len() as u64;
    md += &format!(
        "\n### Budgeted E11 (scenes {STUDY_SCENES}, global ledger): n residual queries per receiver over the unresolved terms (C2) instead of tracing them all\n\nExpected linear-RGB MSE of the base readout, mean over receivers, times and scenes (`budgeted-e11.csv`); total queries include the {init} initialisation queries. Tracing every unresolved term (E11) is exact. Reductions: 95% scene-bootstrap intervals.\n\n| n | total queries | constant | plain prior | counterfactual head | head vs plain prior | head vs constant |\n|---|---|---|---|---|---|---|\n"
    );
    let table = summarise_budgeted(&scenes, &BUDGETS, &recs);
    for row in &table {
        let head = row.cells.iter().find(|c| c.arm == BudgetArm::COMPARED).expect("every arm has a cell");
        md += &format!("| {} | {} |", row.budget, head.total_queries);
        for c in &row.cells {
            md += &format!(" {:.3e} |", c.expected_mse);
        }
        md += &reduction_cells(&row.reductions);
        md += "\n";
    }
    let colour = |a: BudgetArm| match a {
        BudgetArm::Constant => figures::GREY,
        BudgetArm::PlainPrior => figures::PURPLE,
        BudgetArm::CounterfactualHead => figures::BLUE,
    };
    let series: Vec<Series> = BudgetArm::ALL
        .iter()
        .map(|&a| Series {
            name: a.key(),
            points: table
                .iter()
                .flat_map(|row| row.cells.iter().filter(|c| c.arm == a))
                .map(|c| (c.total_queries as f64, c.expected_mse.log10()))
                .collect(),
            color: colour(a),
        })
        .collect();
    figures::line_chart(
        &out.join("budgeted-e11.png"),
        "Budgeted E11: error vs total queries (budgets 1, 2, 4, 8 per receiver)",
        "total queries (8 scenes, incl. initialisation)",
        "log10 expected MSE",
        &series,
        None,
        true,
    )?;
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    print!("{md}");
    println!(
        "wrote {}/ (counterfactual.safetensors, curve, table.md, budgeted-e11.csv, budgeted-e11.png)",
        out.display()
    );
    Ok(())
}

/// Table cells `| x% [lo, hi] |` of reduction intervals.
fn reduction_cells<A>(reductions: &[(A, renderer::stats::Interval)]) -> String {
    reductions
        .iter()
        .map(|(_, i)| format!(" {:.1}% [{:.1}, {:.1}] |", 100.0 * i.point, 100.0 * i.lo, 100.0 * i.hi))
        .collect()
}
