//! The extra heads of PROTOCOL §5.1: the future-teacher head and its causal students (paper
//! §11, P3; `aureole train --head future-teacher`, `aureole study ft`) and the counterfactual
//! head (eq. 13; `aureole train --head counterfactual`, `aureole study cf`).
//!
//! The heads' definitions and fits are `train::heads`; here they are loaded or saved, scored on
//! the test split, used as renderer controls, and formatted (tables, CSV, figures).

use std::path::Path;

use anyhow::{Context, Result, bail};
use datagen::motion::{CAUSAL_FEATURES, HORIZONS, HeadRows, PRIVILEGED_FEATURES};
use datagen::scene::PRIOR_FEATURES;
use infer::Checkpoint;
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
/// receiver at t + tau (R1, q ∝ lum(b), equal queries for every control); exact expected MSE
/// per test scene, and scene-bootstrap reductions of the distilled student's control.
fn ahead_ablation(
    out: &Path,
    prior: &Checkpoint,
    hard: &Checkpoint,
    distilled: &Checkpoint,
    teacher: &Checkpoint,
    p_const: f64,
) -> Result<String> {
    use renderer::ahead::{FRAMES_T, run};
    use renderer::methods::ControlSource;
    let sources = [
        ("constant", ControlSource::Constant),
        ("stale prior", ControlSource::Prior(prior)),
        ("hard student", ControlSource::Student(hard)),
        ("distilled student", ControlSource::Student(distilled)),
        ("teacher (privileged reference)", ControlSource::Teacher(teacher)),
    ];
    let scenes: Vec<u32> = TEST.ids().collect();
    let recs = run(&scenes, &sources, p_const, 2)?;
    super::write_csv(&out.join("ahead.csv"), &recs)?;
    let per_scene = |control: &str, tau: usize| -> Vec<f64> {
        super::scene_means(
            &scenes,
            &recs,
            |r| r.scene,
            |r| (r.horizon == tau && r.control == control).then_some(r.expected_mse),
        )
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mut md = format!(
        "\n### Renderer use: controls prepared at t for frame t + tau, corrected by 2 fresh rays per receiver at t + tau\n\nExact expected MSE of R1 (q ∝ lum(b), equal queries), 320 receivers, t in {FRAMES_T:?}, test scenes {TEST}; `ahead.csv`. Reductions are 95% scene-bootstrap intervals (10,000 resamples).\n\n| horizon | constant | stale prior | hard student | distilled student | teacher (reference) | distilled vs stale prior | distilled vs constant | distilled vs hard |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for tau in HORIZONS {
        md += &format!("| {tau} |");
        for (name, _) in &sources {
            md += &format!(" {:.6} |", mean(&per_scene(name, tau)));
        }
        md += &reduction_cells(
            &|c| per_scene(c, tau),
            "distilled student",
            &["stale prior", "constant", "hard student"],
            &format!("aureole/ft/ahead/{tau}"),
        );
        md += "\n";
    }
    Ok(md)
}

#[derive(serde::Serialize)]
struct Row {
    horizon: usize,
    predictor: &'static str,
    rows: usize,
    brier: f64,
    bce: f64,
}

/// `aureole study ft`: train (or reuse) the heads in --out, then score every predictor per
/// horizon on the test scenes.
pub fn study(out: &Path, force: bool, retrain: bool, prior: &Checkpoint) -> Result<()> {
    if out.join("table.md").exists() && !force {
        bail!("{} already holds ft results (pass --force to replace them)", out.display());
    }
    let [(teacher, te, ts), (distilled, de, ds), (hard, he, hs)] = train_future(out, retrain, false)?;
    let test = HeadRows::generate(TEST);
    let train_rows = HeadRows::generate(TRAIN);
    let p_const = train::heads::future_mean_visibility(&train_rows);
    let y: Vec<u8> = test.privileged.iter().map(|p| p.label as u8).collect();
    let stale: Vec<f64> = test.stale_prior_features.iter().flat_map(|f| *f).collect();
    let preds: Vec<(&'static str, Vec<f32>)> = vec![
        ("constant", vec![p_const as f32; test.rows()]),
        ("prior at stale geometry t", prior.predict(&stale)),
        ("student, hard future labels", hard.predict(&FutureHead::HardStudent.rows(&test))),
        ("student, distilled from the teacher", distilled.predict(&FutureHead::DistilledStudent.rows(&test))),
        ("teacher (privileged future state)", teacher.predict(&FutureHead::Teacher.rows(&test))),
    ];
    let mut rows = Vec::new();
    let mut md = format!(
        "Future-teacher head (PROTOCOL §5.1): test scenes {TEST}, {} rows ({} causal features, {} privileged). Selected epochs: teacher {te}, distilled {de}, hard {he} (of 40; training {:.1} s, {:.1} s, {:.1} s). Constant = training mean future visibility {p_const:.4}.\n\n| horizon | predictor | rows | Brier | BCE |\n|---|---|---|---|---|\n",
        test.rows(),
        CAUSAL_FEATURES,
        PRIVILEGED_FEATURES,
        ts,
        ds,
        hs
    );
    for &tau in HORIZONS.iter() {
        let idx: Vec<usize> = (0..test.rows()).filter(|&k| test.horizon(k) == tau).collect();
        for (name, p) in &preds {
            let pk: Vec<f32> = idx.iter().map(|&k| p[k]).collect();
            let yk: Vec<u8> = idx.iter().map(|&k| y[k]).collect();
            let s = infer::metrics::score(&pk, &yk);
            md += &format!("| {tau} | {name} | {} | {:.5} | {:.5} |\n", s.rows, s.brier, s.bce);
            rows.push(Row { horizon: tau, predictor: name, rows: s.rows, brier: s.brier, bce: s.bce });
        }
    }
    super::write_csv(&out.join("table.csv"), &rows)?;
    md += &ahead_ablation(out, prior, &hard, &distilled, &teacher, p_const)?;
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    let colours = [figures::GREY, figures::PURPLE, figures::ORANGE, figures::BLUE, figures::GREEN];
    let series: Vec<Series> = preds
        .iter()
        .zip(colours)
        .map(|((name, _), color)| Series {
            name,
            points: rows
                .iter()
                .filter(|r| r.predictor == *name)
                .map(|r| ((r.horizon as f64).log2(), r.brier))
                .collect(),
            color,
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
/// stored bit and the constant on test snapshots, then the budgeted E11 (scenes 600-607).
pub fn study_cf(out: &Path, force: bool, retrain: bool, prior: &Checkpoint) -> Result<()> {
    use datagen::counterfactual::CfRows;
    use renderer::methods::ControlSource;
    use renderer::transfer::budgeted;
    if out.join("table.md").exists() && !force {
        bail!("{} already holds cf results (pass --force to replace them)", out.display());
    }
    let (cf, epoch) = train_counterfactual(out, retrain, false)?;
    let test = CfRows::generate(TEST);
    let train_rows = CfRows::generate(TRAIN);
    let p_const = train::heads::counterfactual_mean_visibility(&train_rows);
    let y: Vec<u8> = test.label.iter().map(|&l| l as u8).collect();
    let x = train::heads::counterfactual_rows(&test);
    let plain: Vec<f64> = test.x.iter().flat_map(|x| x[..PRIOR_FEATURES].to_vec()).collect();
    let preds: Vec<(&str, Vec<f32>)> = vec![
        ("constant", vec![p_const as f32; y.len()]),
        ("nearest anchor's stored visibility", test.x.iter().map(|x| x[PRIOR_FEATURES] as f32).collect()),
        ("plain prior at the query geometry", prior.predict(&plain)),
        ("counterfactual head", cf.predict(&x)),
    ];
    let mut md = format!(
        "Counterfactual head (PROTOCOL §5.1, eq. 13): test snapshots {TEST}, {} queries over 4 branches each, selected epoch {epoch} of 40.\n\n| predictor | Brier | BCE | accuracy |\n|---|---|---|---|\n",
        y.len()
    );
    for (name, p) in &preds {
        let s = infer::metrics::score(p, &y);
        md += &format!("| {name} | {:.5} | {:.5} | {:.4} |\n", s.brier, s.bce, s.accuracy);
    }
    let scenes: Vec<u32> = (600..=607).collect();
    let budgets = [1, 2, 4, 8];
    let sources = [
        ("constant", ControlSource::Constant),
        ("plain prior", ControlSource::Prior(prior)),
        ("counterfactual head", ControlSource::Counterfactual(&cf)),
    ];
    let recs = budgeted(&scenes, &sources, p_const, &budgets)?;
    super::write_csv(&out.join("budgeted-e11.csv"), &recs)?;
    let per_scene = |c: &str, n: usize| -> Vec<f64> {
        super::scene_means(&scenes, &recs, |r| r.scene, |r| (r.control == c && r.budget == n).then_some(r.expected_mse))
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let init = renderer::transfer::INIT_QUERIES_PER_SCENE * scenes.len() as u64;
    md += &format!(
        "\n### Budgeted E11 (scenes 600-607, global ledger): n residual queries per receiver over the unresolved terms (C2) instead of tracing them all\n\nExpected linear-RGB MSE of the base readout, mean over receivers, times and scenes (`budgeted-e11.csv`); total queries include the {init} initialisation queries. Tracing every unresolved term (E11) is exact. Reductions: 95% scene-bootstrap intervals.\n\n| n | total queries | constant | plain prior | counterfactual head | head vs plain prior | head vs constant |\n|---|---|---|---|---|---|---|\n"
    );
    for n in budgets {
        let q: u64 = recs
            .iter()
            .filter(|r| r.control == "counterfactual head" && r.budget == n)
            .map(|r| r.residual_queries)
            .sum();
        md += &format!("| {n} | {} |", init + q);
        for (c, _) in &sources {
            md += &format!(" {:.3e} |", mean(&per_scene(c, n)));
        }
        md += &reduction_cells(
            &|c| per_scene(c, n),
            "counterfactual head",
            &["plain prior", "constant"],
            &format!("aureole/cf/budgeted/{n}"),
        );
        md += "\n";
    }
    let colours = [figures::GREY, figures::PURPLE, figures::BLUE];
    let series: Vec<Series> = sources
        .iter()
        .zip(colours)
        .map(|((c, _), color)| Series {
            name: c,
            points: budgets
                .iter()
                .map(|&n| {
                    let q: u64 =
                        recs.iter().filter(|r| r.control == *c && r.budget == n).map(|r| r.residual_queries).sum();
                    ((init + q) as f64, mean(&per_scene(c, n)).log10())
                })
                .collect(),
            color,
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

/// Table cells `| x% [lo, hi] |`: the scene-bootstrap reduction of `of` against each of
/// `others` (per-scene values from `per_scene`), the bootstrap seeded by `tag/other`.
fn reduction_cells(per_scene: &dyn Fn(&str) -> Vec<f64>, of: &str, others: &[&str], tag: &str) -> String {
    others
        .iter()
        .map(|other| {
            let (p, lo, hi) = renderer::stats::reduction_interval(
                &per_scene(of),
                &per_scene(other),
                renderer::stats::RESAMPLES,
                &format!("{tag}/{other}"),
            );
            format!(" {:.1}% [{:.1}, {:.1}] |", 100.0 * p, 100.0 * lo, 100.0 * hi)
        })
        .collect()
}
